"""A physics-aware reference solver for Kinetix-NS: it reads the true physics and plans an episode.

The solver answers "can this level be won under this physics profile?" with a witness: a
:class:`Plan` that wins an episode of the level under the profile, replayable bit for bit. It
may read everything the agent may not — the level, the profile, the simulator — and tries, in
order, until one wins:

1. the ``hints`` it is given (e.g. plans that won neighbouring profiles), then the level's
   stored solution and its retimed variants (:func:`stored_variants`);
2. for a level whose stored solution is a scripted controller, a random search over the
   controller's numeric parameters around the stored ones, restarted while half the budget
   lasts (feedback controllers are what solves unstable systems such as a pole on a cart);
3. a seeded cross-entropy planner over open-loop piecewise-constant action segments — first
   around a given warm-start plan, then from scratch with hold 16, then 8, then 32 steps per
   segment, restarted in that order while the budget lasts — each
   candidate played in the simulator; candidates are scored by success, else by how close the
   green and blue bodies came (minus a penalty for touching red).

Plans are compact: a segment plan stores only the action entries the level drives (motor
slots of its motors, thruster slots of its thrusters), each a multiple of :data:`ACTION_GRID`,
so that its JSON form (:meth:`Plan.to_json`) replays exactly the actions that were tried.
Everything is seeded: the same level, profile, seed and hints give the same plan in any process.
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cicrl_bench._checks import check_int, show
from cicrl_bench.kinetix.constants import ACTION_HIGH, ACTION_LOW, ACTION_SIZE, EPISODE_STEPS, NUM_MOTOR_SLOTS
from cicrl_bench.kinetix.controller_params import CONTROLLER_PARAMS
from cicrl_bench.kinetix.controllers import CONTROLLERS, Policy
from cicrl_bench.kinetix.level import Level
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.simulator import Simulation

__all__ = [
    "ACTION_GRID",
    "Outcome",
    "Plan",
    "SolveResult",
    "active_slots",
    "play",
    "solve",
    "stored_plan",
    "stored_variants",
]

#: Segment plan values are multiples of this (so a plan's JSON form is short and exact).
ACTION_GRID = 0.01
#: Hold lengths (steps per segment) the planner tries, in order.
PLANNER_HOLDS = (16, 8, 32)
_POPULATION = 64
_ELITES = 8
_ITERATIONS = 6
_CONTROLLER_ROUNDS = ((0.5, 0.25), (0.3, 0.12), (0.15, 0.05))  # (log-scale σ, additive σ as a share of the range)
_CONTROLLER_SAMPLES = 32
_RETIME_FACTORS = (0.6, 0.7, 0.8, 0.9, 1.1, 1.25, 1.4, 1.6, 1.8, 2.0)
_AMPLITUDES = (0.75, 0.5)


@dataclass(frozen=True, eq=True)
class Plan:
    """One way to play an episode: open-loop action segments, or a scripted controller.

    Segment plan (``controller`` None): segment ``k`` holds, for ``hold`` agent steps, the
    action whose entries ``slots`` are ``values[k]`` and whose other entries are 0; after the
    last segment the action is 0. Controller plan: the named controller of
    :mod:`cicrl_bench.kinetix.controllers` with ``params`` (every parameter given). Either way
    the first ``delay`` steps take the zero action.
    """

    hold: int = 1
    slots: tuple[int, ...] = ()
    values: tuple[tuple[float, ...], ...] = ()
    controller: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict, hash=False)
    delay: int = 0

    def policy(self) -> Policy:
        """This plan as a policy ``sim -> action``."""
        zero = np.zeros(ACTION_SIZE)
        delay = self.delay
        if self.controller is not None:
            controller = CONTROLLERS[self.controller](self.params)
            return controller if delay == 0 else (lambda sim: zero if sim.steps < delay else controller(sim))
        table = np.zeros((len(self.values), ACTION_SIZE))
        if self.values:
            table[:, list(self.slots)] = np.asarray(self.values, dtype=np.float64)
        hold = self.hold

        def replay(sim: Simulation) -> np.ndarray:
            k = (sim.steps - delay) // hold
            return table[k] if sim.steps >= delay and k < len(table) else zero

        return replay

    def to_json(self) -> dict[str, Any]:
        """The plan as a JSON object (the inverse of :meth:`from_json`)."""
        out: dict[str, Any]
        if self.controller is not None:
            out = {"controller": self.controller, "params": dict(self.params)}
        else:
            out = {"hold": self.hold, "slots": list(self.slots), "values": [list(v) for v in self.values]}
        if self.delay:
            out["delay"] = self.delay
        return out

    @classmethod
    def from_json(cls, data: Any, where: str = "plan") -> Plan:
        """Parse a plan written by :meth:`to_json`; ``ValueError`` naming ``where`` and the field if malformed."""
        if not isinstance(data, dict):
            raise ValueError(f"{where} must be an object, got {show(data)}")
        delay = _count(data.get("delay", 0), f"{where}.delay", 0, EPISODE_STEPS)
        if "controller" in data:
            _keys(data, where, {"controller", "params", "delay"})
            name = data["controller"]
            if name not in CONTROLLER_PARAMS:
                raise ValueError(f"{where}.controller must be one of {sorted(CONTROLLER_PARAMS)}, got {show(name)}")
            params = data.get("params")
            if not isinstance(params, dict) or set(params) != set(CONTROLLER_PARAMS[name]):
                raise ValueError(f"{where}.params must give every parameter of {name!r}, got {show(params)}")
            return cls(controller=name, params=dict(params), delay=delay)
        _keys(data, where, {"hold", "slots", "values", "delay"})
        hold = _count(data.get("hold"), f"{where}.hold", 1, EPISODE_STEPS)
        slots = data.get("slots")
        if (
            not isinstance(slots, list)
            or len(set(map(repr, slots))) != len(slots)
            or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < ACTION_SIZE for s in slots)
        ):
            raise ValueError(f"{where}.slots must be distinct action entries 0..{ACTION_SIZE - 1}, got {show(slots)}")
        rows = data.get("values")
        most = -(-EPISODE_STEPS // hold)  # the last segment may be cut short by the episode's end
        if not isinstance(rows, list) or len(rows) > most:
            raise ValueError(f"{where}.values must be a list of at most {most} rows, got {show(rows)}")
        values = []
        for k, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != len(slots):
                raise ValueError(f"{where}.values[{k}] must have one number per slot, got {show(row)}")
            for s, v in zip(slots, row):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not ACTION_LOW[s] <= v <= ACTION_HIGH[s]:
                    raise ValueError(
                        f"{where}.values[{k}] entry for slot {s} must be in [{ACTION_LOW[s]:g}, {ACTION_HIGH[s]:g}], "
                        f"got {show(v)}"
                    )
            values.append(tuple(float(v) for v in row))
        return cls(hold=hold, slots=tuple(slots), values=tuple(values), delay=delay)


def _count(value: Any, where: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{where} must be an integer in {lo}..{hi}, got {show(value)}")
    return value


def _keys(data: dict, where: str, allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown} (allowed: {sorted(allowed)})")


@dataclass(frozen=True)
class Outcome:
    """How one episode ended: ``success`` (green touched blue), ``hazard`` (green touched red),
    ``steps`` played and the smallest summed green–blue distance seen."""

    success: bool
    hazard: bool
    steps: int
    min_distance: float

    @property
    def score(self) -> float:
        """What the planner maximises: a win (earlier is better) beats any loss; losses rank by closeness."""
        if self.success:
            return 1000.0 - self.steps
        return -self.min_distance - (2.0 if self.hazard else 0.0)


def play(level: Level, profile: PhysicsProfile, policy: Policy, *, substeps: int = 2) -> Outcome:
    """Play one episode of ``level`` under ``profile`` with ``policy``.

    Actions pass through float32 on their way to the simulator, as they do through the
    environment's ``float32`` action space, so an episode played here is the episode the
    environment plays with the same policy.
    """
    sim = Simulation(level, profile, substeps=substeps)
    best = sim.distance()
    reward, done, success = 0.0, False, False
    while not done:
        reward, done, success, extra = sim.step(np.asarray(policy(sim), dtype=np.float32))
        if extra.get("nonfinite"):
            return Outcome(False, False, sim.steps, math.inf)
        best = min(best, sim.distance())
    return Outcome(success, reward < 0.0, sim.steps, best)


def active_slots(level: Level) -> tuple[int, ...]:
    """The action entries that drive something in ``level``: its motors' slots, then its thrusters'."""
    motors = {j.motor.slot for j in level.joints if j.motor is not None}
    thrusters = {NUM_MOTOR_SLOTS + t.slot for t in level.thrusters}
    return tuple(sorted(motors)) + tuple(sorted(thrusters))


def stored_plan(level: Level) -> Plan | None:
    """The level's stored solution as a :class:`Plan` (None if it has none)."""
    sol = level.solution
    if sol is None:
        return None
    if sol.controller is not None:
        return Plan(controller=sol.controller, params=dict(sol.params))
    slots = tuple(range(ACTION_SIZE))
    return Plan(hold=sol.repeat, slots=slots, values=tuple(tuple(a) for a in sol.actions or ()))


def stored_variants(level: Level) -> list[Plan]:
    """The stored solution, then variants retimed (longer or shorter holds), weakened and delayed."""
    base = stored_plan(level)
    if base is None:
        return []
    out = [base]
    if base.controller is not None:
        out += [Plan(controller=base.controller, params=base.params, delay=d) for d in (1, 2, 4, 8)]
        return out
    steps = base.hold * len(base.values)
    for factor in _RETIME_FACTORS:
        hold = max(1, round(base.hold * factor))
        if hold != base.hold and hold * len(base.values) <= EPISODE_STEPS:
            out.append(Plan(hold=hold, slots=base.slots, values=base.values))
    for amplitude in _AMPLITUDES:
        out.append(Plan(hold=base.hold, slots=base.slots, values=_scaled(base.values, base.slots, amplitude)))
    for delay in (1, 2, 4, 8, 16):
        if steps + delay <= EPISODE_STEPS:
            out.append(Plan(hold=base.hold, slots=base.slots, values=base.values, delay=delay))
    return out


def _scaled(values, slots, amplitude: float) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(_on_grid(v * amplitude, s) for v, s in zip(row, slots)) for row in values)


def _on_grid(value: float, slot: int) -> float:
    v = min(max(float(value), ACTION_LOW[slot]), ACTION_HIGH[slot])
    return round(round(v / ACTION_GRID) * ACTION_GRID, 2) + 0.0


@dataclass(frozen=True)
class SolveResult:
    """The solver's answer: the winning ``plan`` (None if none was found), where it came from
    (``"hint"``, ``"stored"``, ``"controller"``, ``"planner"``) and how many episodes were played."""

    plan: Plan | None
    source: str
    rollouts: int
    best: Outcome | None


def _seed(level: Level, key: int, seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(level.name.encode()), key])


def solve(
    level: Level,
    profile: PhysicsProfile,
    *,
    seed: int = 0,
    key: int = 0,
    hints: Iterable[Plan] = (),
    budget: int = 4000,
    substeps: int = 2,
    try_stored: bool = True,
    warm: Plan | None = None,
) -> SolveResult:
    """Find a plan that wins ``level`` under ``profile`` (see the module docstring for the order of attempts).

    ``seed`` and ``key`` (e.g. the profile's index) seed the search; ``budget`` caps the number of
    episodes played by the random searches; ``try_stored=False`` skips the stored solution and its
    variants (for a caller that tried them already); ``warm`` (a segment plan, e.g. the one that
    came closest among plans that won other physics) is where the planner searches first.
    """
    seed = check_int("seed", seed, minimum=0)
    key = check_int("key", key, minimum=0)
    budget = check_int("budget", budget, minimum=1)
    rollouts = 0
    best: Outcome | None = None

    def attempt(plan: Plan) -> Outcome:
        nonlocal rollouts, best
        rollouts += 1
        outcome = play(level, profile, plan.policy(), substeps=substeps)
        if best is None or outcome.score > best.score:
            best = outcome
        return outcome

    seen: set[str] = set()
    for source, plans in (("hint", hints), ("stored", stored_variants(level) if try_stored else [])):
        for plan in plans:
            tag = repr(plan.to_json())
            if tag in seen:
                continue
            seen.add(tag)
            if attempt(plan).success:
                return SolveResult(plan, source, rollouts, best)
    rng = _seed(level, key, seed)
    base = stored_plan(level)
    if base is not None and base.controller is not None:
        for plan in _controller_search(base, rng, attempt, lambda: rollouts < budget // 2):
            return SolveResult(plan, "controller", rollouts, best)
    for plan in _planner(level, rng, attempt, lambda: rollouts < budget, warm):
        return SolveResult(plan, "planner", rollouts, best)
    return SolveResult(None, "none", rollouts, best)


def _controller_search(base: Plan, rng: np.random.Generator, attempt, budget_left) -> Iterator[Plan]:
    """Random search over a controller's numeric parameters, re-centred on the best so far and restarted
    from the stored parameters while the budget lasts; yields a winner."""
    specs = CONTROLLER_PARAMS[base.controller or ""]
    numeric = [k for k, s in specs.items() if s.kind == "number" and s.lo is not None and s.hi is not None]
    while budget_left():
        yield from _controller_rounds(base, specs, numeric, rng, attempt)


def _controller_rounds(base: Plan, specs, numeric, rng: np.random.Generator, attempt) -> Iterator[Plan]:
    centre, centre_score = dict(base.params), -math.inf
    for log_sigma, add_sigma in _CONTROLLER_ROUNDS:
        round_best, round_score = centre, centre_score
        for _ in range(_CONTROLLER_SAMPLES):
            params = dict(centre)
            for k in numeric:
                lo, hi = float(specs[k].lo or 0.0), float(specs[k].hi or 0.0)
                v = float(centre[k])
                if hi - lo <= 5.0 or v <= 0.0:
                    v += add_sigma * (hi - lo) * rng.standard_normal()
                else:
                    v *= math.exp(log_sigma * rng.standard_normal())
                params[k] = round(min(max(v, lo), hi), 4)
            plan = Plan(controller=base.controller, params=params)
            outcome = attempt(plan)
            if outcome.success:
                yield plan
                return
            if outcome.score > round_score:
                round_best, round_score = params, outcome.score
        centre, centre_score = round_best, round_score


def _planner(level: Level, rng: np.random.Generator, attempt, budget_left, warm: Plan | None) -> Iterator[Plan]:
    """Cross-entropy search over open-loop segment plans, first around ``warm`` if given; yields the first winner."""
    slots = active_slots(level)
    if not slots:
        return
    low = np.array([ACTION_LOW[s] for s in slots])
    high = np.array([ACTION_HIGH[s] for s in slots])
    if warm is not None and warm.controller is None and warm.delay == 0 and warm.values:
        segments = math.ceil(EPISODE_STEPS / warm.hold)
        mean = np.zeros((segments, len(slots)))
        for k, row in enumerate(warm.values):
            for s, v in zip(warm.slots, row):
                if s in slots:
                    mean[k, slots.index(s)] = v
        yield from _cem(
            warm.hold, mean, np.tile(0.25 * (high - low), (segments, 1)), slots, low, high, rng, attempt, budget_left
        )
    for hold in itertools.cycle(PLANNER_HOLDS):
        if not budget_left():
            return
        segments = math.ceil(EPISODE_STEPS / hold)
        mean = np.tile((low + high) / 2.0, (segments, 1))
        std = np.tile((high - low) / 2.0, (segments, 1))
        yield from _cem(hold, mean, std, slots, low, high, rng, attempt, budget_left)


def _cem(hold, mean, std, slots, low, high, rng, attempt, budget_left) -> Iterator[Plan]:
    """:data:`_ITERATIONS` cross-entropy iterations from ``mean``/``std``; yields a winner if one is found."""
    for _ in range(_ITERATIONS):
        scored = []
        for _ in range(_POPULATION):
            if not budget_left():
                return
            x = np.clip(mean + std * rng.standard_normal(mean.shape), low, high)
            values = tuple(tuple(_on_grid(v, s) for v, s in zip(row, slots)) for row in x)
            plan = Plan(hold=hold, slots=slots, values=values)
            outcome = attempt(plan)
            if outcome.success:
                yield _trimmed(plan, outcome.steps)
                return
            scored.append((outcome.score, np.asarray(values)))
        scored.sort(key=lambda item: -item[0])
        elite = np.stack([v for _, v in scored[:_ELITES]])
        mean = elite.mean(axis=0)
        std = np.maximum(elite.std(axis=0), 0.05 * (high - low))


def _trimmed(plan: Plan, steps: int) -> Plan:
    """``plan`` without the segments that start after the episode it won had ended."""
    keep = math.ceil((steps - plan.delay) / plan.hold)
    return Plan(hold=plan.hold, slots=plan.slots, values=plan.values[:keep], delay=plan.delay)
