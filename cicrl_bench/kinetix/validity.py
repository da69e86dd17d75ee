"""Is a Kinetix-NS test level a valid instrument? Solvable, physics-sensitive, not won by chance.

The test split's calibration rules (the product card's "What makes a test split valid") for one
level, measured by :func:`check_level`:

* **Solvable under every physics the test split serves**: the reference solver
  (:mod:`cicrl_bench.kinetix.solver`) wins the level under every shipped test profile that
  satisfies the level's feasibility rules (its *served* profiles; at least
  :data:`MIN_SERVED` of them) and under the drift profile of every α the drift schedules
  produce (:func:`drift_alphas`); no drift profile may break a feasibility rule.
* **Sensitive to physics**: the best single fixed policy — the best of a pool of candidates:
  the stored solution and its retimed, weakened and delayed variants, the scripted
  controller where the level has one, and every plan the solver found for any served
  profile or drift α — wins at most ``solver rate − MIN_GAP`` of the served profiles.
* **Not solved by chance**: uniformly random actions, i.i.d. per step and piecewise-constant
  (held :data:`RANDOM_HOLD` steps), :data:`RANDOM_ROLLOUTS` episodes each, win at most
  :data:`MAX_RANDOM` of their episodes under the level's own physics and under the served
  profiles (rollout k under served profile k mod n); doing nothing never wins, under the
  level's physics, any served profile or any drift α.
* The stored solution wins under the level's own physics.

The results go into a per-level record (``levels/kinetix/validation/<name>.json``,
:class:`Record`): the plan that won each served profile and each drift α (so a test can replay
a sample of them in milliseconds and prove solvability deterministically), the fixed-best plan
and the measured rates. A record belongs to one level content (a digest of its physical
fields), one test-physics version and one pair of drift endpoints; a stale record is refused.
"""

from __future__ import annotations

import hashlib
import json
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cicrl_bench._checks import check_int
from cicrl_bench.kinetix.constants import ACTION_HIGH, ACTION_LOW, ACTION_SIZE
from cicrl_bench.kinetix.feasibility import violations
from cicrl_bench.kinetix.level import Level, to_dict
from cicrl_bench.kinetix.physics import DRIFT_END, DRIFT_START, PhysicsProfile, drift_physics
from cicrl_bench.kinetix.profile_set import TEST_PHYSICS_VERSION, ShippedProfile, load_test_profiles
from cicrl_bench.kinetix.solver import Outcome, Plan, play, solve, stored_plan, stored_variants
from cicrl_bench.resources import levels_dir, read_json
from cicrl_bench.schedules import ALPHA_PATTERNS, ContinuousDrift

__all__ = [
    "DRIFT_EPISODES",
    "MAX_RANDOM",
    "MIN_GAP",
    "MIN_SERVED",
    "RANDOM_HOLD",
    "RANDOM_ROLLOUTS",
    "LevelCheck",
    "Record",
    "check_level",
    "drift_alphas",
    "level_digest",
    "load_record",
    "random_wins",
    "record_path",
]

#: Least gap between the solver's and the best fixed policy's success rate over served profiles.
MIN_GAP = 0.25
#: Largest share of episodes random actions may win.
MAX_RANDOM = 0.10
#: Fewest shipped test profiles a level must be served (the sensitivity measure needs ≥ 30 draws).
MIN_SERVED = 30
#: Random-action episodes per kind (i.i.d., piecewise-constant) and physics (level's, served):
#: enough that a level whose true rate is above :data:`MAX_RANDOM` rarely passes (50 episodes have a
#: standard error of about 4 points at 10%; 400 about 1.5).
RANDOM_ROLLOUTS = 400
#: Steps each action is held by the piecewise-constant random policy.
RANDOM_HOLD = 16
#: Lifetime length whose drift α values are checked (the drift schedules' default).
DRIFT_EPISODES = 25
#: Default episodes the solver may play per profile in its random searches.
SOLVER_BUDGET = 3000
RECORD_FORMAT = "cicrl-kinetix-validation"
RECORD_VERSION = 1
_ZERO = np.zeros(ACTION_SIZE)


def drift_alphas(episodes: int = DRIFT_EPISODES) -> list[float]:
    """Every α the four drift patterns take over a lifetime of ``episodes``, plus the endpoints 0 and 1."""
    episodes = check_int("episodes", episodes, minimum=1)
    values = {0.0, 1.0}
    for pattern in ALPHA_PATTERNS.values():
        values.update(float(pattern(j / episodes)) for j in range(episodes))
    return sorted(values)


def drift_regime(alpha: float) -> int:
    """The regime (identity bin) the default drift schedules put ``alpha`` in."""
    regimes = ContinuousDrift().regimes
    return min(int(alpha * regimes), regimes - 1)


def level_digest(level: Level) -> str:
    """A digest of what a record depends on: everything in the level but its name, description and category."""
    data = {k: v for k, v in to_dict(level).items() if k not in ("name", "description", "category")}
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def _key_profile(index: int) -> str:
    return f"profile:{index}"


def _key_alpha(alpha: float) -> str:
    return f"alpha:{alpha!r}"


def _tag(plan: Plan) -> str:
    return json.dumps(plan.to_json(), sort_keys=True)


def _idle(sim) -> np.ndarray:
    return _ZERO


def _random_policy(rng: np.random.Generator, hold: int) -> Callable:
    current: list[np.ndarray] = []

    def policy(sim) -> np.ndarray:
        if sim.steps % hold == 0 or not current:
            current[:] = [rng.uniform(ACTION_LOW, ACTION_HIGH)]
        return current[0]

    return policy


@dataclass
class Record:
    """A level's stored validation record (see the module docstring)."""

    level: str
    digest: str
    test_physics_version: int
    drift_start: dict[str, float]
    drift_end: dict[str, float]
    plans: list[Plan]
    solutions: dict[str, int]  # key ("profile:<i>" / "alpha:<α>") -> index into plans
    unsolved: list[str]
    fixed_best: int | None  # index into plans
    fixed_wins: dict[str, bool]  # served profile key -> whether the fixed-best plan wins it
    summary: dict[str, Any]

    def plan_for(self, key: str) -> Plan | None:
        """The plan that won ``key``, if any."""
        index = self.solutions.get(key)
        return None if index is None else self.plans[index]

    def stale(self, level: Level) -> str | None:
        """Why this record does not describe ``level`` under the current data, or None."""
        if self.level != level.name:
            return f"record of {self.level!r}, not {level.name!r}"
        if self.digest != level_digest(level):
            return "the level changed since the record was written"
        if self.test_physics_version != TEST_PHYSICS_VERSION:
            return f"written for test physics version {self.test_physics_version}, not {TEST_PHYSICS_VERSION}"
        if self.drift_start != DRIFT_START or self.drift_end != DRIFT_END:
            return "written for other drift endpoints"
        return None

    def to_json(self) -> dict[str, Any]:
        return {
            "format": RECORD_FORMAT,
            "version": RECORD_VERSION,
            "level": self.level,
            "digest": self.digest,
            "test_physics_version": self.test_physics_version,
            "drift_start": self.drift_start,
            "drift_end": self.drift_end,
            "summary": self.summary,
            "fixed_best": self.fixed_best,
            "fixed_wins": self.fixed_wins,
            "unsolved": self.unsolved,
            "solutions": self.solutions,
            "plans": [p.to_json() for p in self.plans],
        }

    def dumps(self) -> str:
        """JSON text with one plan per line (readable diffs)."""
        data = self.to_json()
        plans = data.pop("plans")
        head = json.dumps(data, indent=1)[:-2]
        body = ",\n".join("  " + json.dumps(p, separators=(",", ":")) for p in plans)
        return f'{head},\n "plans": [\n{body}\n ]\n}}\n'

    @classmethod
    def from_json(cls, data: Any, source: str) -> Record:
        if not isinstance(data, dict) or data.get("format") != RECORD_FORMAT or data.get("version") != RECORD_VERSION:
            raise ValueError(f"{source}: not a {RECORD_FORMAT} record of version {RECORD_VERSION}")
        try:
            plans = [Plan.from_json(p, f"{source}: plans[{i}]") for i, p in enumerate(data["plans"])]
            solutions = {str(k): int(v) for k, v in data["solutions"].items()}
            fixed = data["fixed_best"]
            record = cls(
                level=str(data["level"]),
                digest=str(data["digest"]),
                test_physics_version=int(data["test_physics_version"]),
                drift_start={str(k): float(v) for k, v in data["drift_start"].items()},
                drift_end={str(k): float(v) for k, v in data["drift_end"].items()},
                plans=plans,
                solutions=solutions,
                unsolved=[str(k) for k in data["unsolved"]],
                fixed_best=None if fixed is None else int(fixed),
                fixed_wins={str(k): bool(v) for k, v in data["fixed_wins"].items()},
                summary=dict(data["summary"]),
            )
        except (KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"{source}: malformed validation record ({type(e).__name__}: {e})") from None
        bad = [k for k, v in solutions.items() if not 0 <= v < len(plans)]
        if bad or (record.fixed_best is not None and not 0 <= record.fixed_best < len(plans)):
            raise ValueError(f"{source}: a plan index is out of range")
        return record


def record_path(name: str) -> Path:
    """Where the record of the level called ``name`` is stored."""
    return levels_dir() / "kinetix" / "validation" / f"{name}.json"


def load_record(name: str, path: str | Path | None = None) -> Record | None:
    """The stored record of level ``name`` (from ``path`` if given), or None if there is none."""
    p = Path(path) if path is not None else record_path(name)
    if not p.is_file():
        return None
    try:
        data = read_json(p)
    except OSError as e:
        raise ValueError(f"{p}: cannot read the validation record: {e}") from None
    return Record.from_json(data, str(p))


@dataclass
class LevelCheck:
    """The measured validity of one level (see the module docstring for the criteria)."""

    level: Level
    served: list[int]
    rejected: dict[int, list[str]]
    drift_violations: dict[float, list[str]]
    solutions: dict[str, Plan | None]
    alphas: list[float]
    fixed_best: Plan | None
    fixed_wins: dict[str, bool]
    random: dict[str, tuple[int, int]]  # "iid/nominal" ... -> (wins, episodes)
    do_nothing_wins: list[str]
    stored_wins_nominal: bool
    pool_size: int
    rollouts: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def solver_rate(self) -> float:
        """Share of served profiles the solver won."""
        won = sum(self.solutions.get(_key_profile(i)) is not None for i in self.served)
        return won / len(self.served) if self.served else 0.0

    @property
    def fixed_rate(self) -> float:
        """Share of served profiles the best fixed policy won."""
        return sum(self.fixed_wins.values()) / len(self.served) if self.served else 0.0

    @property
    def gap(self) -> float:
        return self.solver_rate - self.fixed_rate

    def regimes(self) -> list[tuple[int, int]]:
        """Per drift regime: (α values solved, α values)."""
        out = [[0, 0] for _ in range(ContinuousDrift().regimes)]
        for a in self.alphas:
            r = drift_regime(a)
            out[r][1] += 1
            out[r][0] += self.solutions.get(_key_alpha(a)) is not None
        return [(s, n) for s, n in out]

    def failures(self) -> list[str]:
        """Every criterion the level misses, one line each (empty: the level passes)."""
        out = []
        if len(self.served) < MIN_SERVED:
            out.append(f"served {len(self.served)} shipped test profiles, needs at least {MIN_SERVED}")
        unsolved = [k for k in self.keys() if self.solutions.get(k) is None]
        if unsolved:
            out.append(f"solver found no plan for {len(unsolved)} physics: {', '.join(unsolved[:6])}")
        for a, broken in self.drift_violations.items():
            out.append(f"drift α={a:.4g} breaks the feasibility rules: {'; '.join(broken)}")
        if self.gap < MIN_GAP - 1e-9:
            out.append(f"fixed-best policy wins {self.fixed_rate:.0%}: gap {self.gap:.0%} < {MIN_GAP:.0%}")
        for kind, (wins, n) in self.random.items():
            if wins > MAX_RANDOM * n + 1e-9:
                out.append(f"random ({kind}) wins {wins}/{n} > {MAX_RANDOM:.0%}")
        if self.do_nothing_wins:
            out.append(f"doing nothing wins under {', '.join(self.do_nothing_wins[:6])}")
        if not self.stored_wins_nominal:
            out.append("the stored solution does not win under the level's own physics")
        return out

    @property
    def passed(self) -> bool:
        return not self.failures()

    def keys(self) -> list[str]:
        """Every physics key the solver must win: served profiles, then drift α values."""
        return [_key_profile(i) for i in self.served] + [_key_alpha(a) for a in self.alphas]

    def summary(self) -> dict[str, Any]:
        """The measured numbers, as stored in the record and printed in the table."""
        return {
            "size": self.level.size,
            "category": self.level.category,
            "served": len(self.served),
            "rejected": len(self.rejected),
            "solver": round(self.solver_rate, 4),
            "fixed_best": round(self.fixed_rate, 4),
            "gap": round(self.gap, 4),
            "random": {k: list(v) for k, v in self.random.items()},
            "do_nothing_wins": len(self.do_nothing_wins),
            "drift_regimes": [list(r) for r in self.regimes()],
            "pool": self.pool_size,
            "passed": self.passed,
        }

    def to_record(self) -> Record:
        """The record that stores this check's plans and numbers."""
        plans: list[Plan] = []
        index: dict[str, int] = {}

        def add(plan: Plan) -> int:
            tag = json.dumps(plan.to_json(), sort_keys=True)
            if tag not in index:
                index[tag] = len(plans)
                plans.append(plan)
            return index[tag]

        solutions = {k: add(p) for k, p in self.solutions.items() if p is not None}
        return Record(
            level=self.level.name,
            digest=level_digest(self.level),
            test_physics_version=TEST_PHYSICS_VERSION,
            drift_start=dict(DRIFT_START),
            drift_end=dict(DRIFT_END),
            plans=plans,
            solutions=solutions,
            unsolved=[k for k in self.keys() if self.solutions.get(k) is None],
            fixed_best=None if self.fixed_best is None else add(self.fixed_best),
            fixed_wins=dict(self.fixed_wins),
            summary=self.summary(),
        )


def _seed(level: Level, seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(level.name.encode()), stream])


def random_wins(
    level: Level, served: Sequence[PhysicsProfile], *, rollouts: int = RANDOM_ROLLOUTS, seed: int = 0
) -> dict[str, tuple[int, int]]:
    """Episodes won by random actions: ``{"iid/nominal": (wins, rollouts), ...}``.

    Two policies (a uniform action drawn every step, and one held :data:`RANDOM_HOLD` steps), each
    under the level's own physics and under ``served`` (rollout k under ``served[k % n]``; the
    level's physics when ``served`` is empty). The same ``seed`` gives the same episodes.
    """
    rollouts = check_int("rollouts", rollouts, minimum=1)
    seed = check_int("seed", seed, minimum=0)
    nominal = PhysicsProfile(level.physics)
    out: dict[str, tuple[int, int]] = {}
    for kind, hold in (("iid", 1), ("piecewise", RANDOM_HOLD)):
        for where in ("nominal", "served"):
            rng = _seed(level, seed, 1 + 2 * (hold > 1) + (where == "served"))
            won_episodes = 0
            for episode in range(rollouts):
                profile = served[episode % len(served)] if where == "served" and served else nominal
                won_episodes += play(level, profile, _random_policy(rng, hold)).success
            out[f"{kind}/{where}"] = (won_episodes, rollouts)
    return out


def check_level(
    level: Level,
    *,
    profiles: Sequence[ShippedProfile] | None = None,
    draws: int | None = None,
    seed: int = 0,
    budget: int = SOLVER_BUDGET,
    record: Record | None = None,
    rollouts: int = RANDOM_ROLLOUTS,
    progress: Callable[[str], None] | None = None,
) -> LevelCheck:
    """Measure the validity criteria of ``level`` (see the module docstring).

    ``profiles``: the test profiles (default: the shipped set); ``draws``: check only the first
    ``draws`` served profiles (a quick look while designing; the published numbers use all);
    ``record``: a previous record (even a stale one) whose plan for each physics is tried first
    (a rerun then mostly replays);
    ``budget``: episodes the solver may play per physics; ``progress`` receives one line per
    stage.
    """
    seed = check_int("seed", seed, minimum=0)
    rollouts = check_int("rollouts", rollouts, minimum=1)
    started = time.perf_counter()
    say = progress or (lambda line: None)
    pool_profiles = load_test_profiles() if profiles is None else tuple(profiles)
    served: list[int] = []
    rejected: dict[int, list[str]] = {}
    for p in pool_profiles:
        broken = violations(level, p)
        if broken:
            rejected[p.index] = broken
        else:
            served.append(p.index)
    if draws is not None:
        served = served[: check_int("draws", draws, minimum=1)]
    by_index = {p.index: p for p in pool_profiles}
    alphas = drift_alphas()
    drift_broken = {a: v for a in alphas if (v := violations(level, drift_physics(a)))}
    physics: dict[str, PhysicsProfile] = {_key_alpha(a): drift_physics(a) for a in alphas}
    physics.update({_key_profile(i): by_index[i] for i in served})
    order = [_key_alpha(a) for a in alphas] + [_key_profile(i) for i in served]

    cache: dict[tuple[str, str], Outcome] = {}
    count = [0]

    def outcome(plan: Plan, key: str) -> Outcome:
        tag = (json.dumps(plan.to_json(), sort_keys=True), key)
        if tag not in cache:
            count[0] += 1
            cache[tag] = play(level, physics[key], plan.policy())
        return cache[tag]

    stored = stored_variants(level)
    pool: list[Plan] = list(stored)
    pool_tags = {json.dumps(p.to_json(), sort_keys=True) for p in pool}
    solutions: dict[str, Plan | None] = {}
    for n, key in enumerate(order):
        first = [record.plan_for(key)] if record is not None and record.plan_for(key) is not None else []
        won = next((p for p in [*first, *pool] if p is not None and outcome(p, key).success), None)
        if won is None:
            # the planner starts around the plan that came closest under this physics
            tried = [p for p in pool if p.controller is None and (_tag(p), key) in cache]
            warm = max(tried, key=lambda p: cache[(_tag(p), key)].score, default=None)
            result = solve(level, physics[key], seed=seed, key=n, budget=budget, try_stored=False, warm=warm)
            count[0] += result.rollouts
            won = result.plan
            if won is not None:
                cache[(json.dumps(won.to_json(), sort_keys=True), key)] = play(level, physics[key], won.policy())
        solutions[key] = won
        if won is not None:
            tag = json.dumps(won.to_json(), sort_keys=True)
            if tag not in pool_tags:
                pool_tags.add(tag)
                pool.append(won)
        if (n + 1) % 10 == 0 or n + 1 == len(order):
            solved = sum(p is not None for p in solutions.values())
            say(f"{level.name}: solved {solved}/{n + 1} physics ({count[0]} episodes)")

    served_keys = [_key_profile(i) for i in served]
    best: Plan | None = None
    best_wins: dict[str, bool] = {}

    def known_wins(plan: Plan) -> int:
        tag = json.dumps(plan.to_json(), sort_keys=True)
        return sum(cache[(tag, k)].success for k in served_keys if (tag, k) in cache)

    # the plans that already won most are played first, so that the others can stop early
    for plan in sorted(pool, key=known_wins, reverse=True):
        # a plan stops being played once it can no longer beat the best so far
        wins: dict[str, bool] = {}
        for n, k in enumerate(served_keys):
            if best is not None and sum(wins.values()) + len(served_keys) - n <= sum(best_wins.values()):
                break
            wins[k] = outcome(plan, k).success
        else:
            if best is None or sum(wins.values()) > sum(best_wins.values()):
                best, best_wins = plan, wins
    say(f"{level.name}: fixed-best pool of {len(pool)} plans evaluated ({count[0]} episodes)")

    nominal = PhysicsProfile(level.physics)
    random = random_wins(level, [by_index[i] for i in served], rollouts=rollouts, seed=seed)
    count[0] += 4 * rollouts
    idle_physics = {"nominal": nominal, **physics}
    do_nothing = [k for k, p in idle_physics.items() if play(level, p, _idle).success]
    count[0] += len(idle_physics)
    base = stored_plan(level)
    stored_ok = base is not None and play(level, nominal, base.policy()).success
    say(f"{level.name}: random and do-nothing done ({count[0]} episodes)")
    return LevelCheck(
        level=level,
        served=served,
        rejected=rejected,
        drift_violations=drift_broken,
        solutions=solutions,
        alphas=alphas,
        fixed_best=best,
        fixed_wins=best_wins,
        random=random,
        do_nothing_wins=do_nothing,
        stored_wins_nominal=stored_ok,
        pool_size=len(pool),
        rollouts=count[0],
        seconds=time.perf_counter() - started,
    )
