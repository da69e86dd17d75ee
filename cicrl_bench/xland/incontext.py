"""Scripted in-context agents for XLand-NS: calibration agents whose Δ signs are known in advance.

The agents read the world as the oracle does (grid, agent pose, pocket) but never the ruleset or
the dynamics id. They know only the *candidate set*, the rulesets the env can draw (for
``split="test"`` the shipped test rulesets of the env's preset), and what they observe. Per
lifetime each keeps a belief, a set of candidates consistent with the evidence, and acts with
the oracle (:class:`~cicrl_bench.xland.oracle.XLandOracle`) planning for the most plausible one.

Evidence (the same for every agent)
    * The first state of an inner episode: every world of the test split is solvable under its
      ruleset, so a candidate for which the planner finds no plan from the objects on the floor
      is refuted.
    * Every step: each candidate not yet refuted in the episode is stepped, from the same state
      and with the same action, by the engine's exact single-world stepper
      (:class:`~cicrl_bench.xland.scalar.ScalarWorld`). A candidate whose grid, pocket or success
      differs from what happened is refuted: a rule fired that it does not have, one it has did
      not fire, or the goal was (not) reached against its prediction. Under one ruleset the true
      candidate is never refuted.

Plausibility
    A prior ranks the candidates: a random permutation drawn from the lifetime seed (through
    :func:`~cicrl_bench.evaluation.agents.agent_seed`), so ties break by seed alone and the three
    agents share their prior on a lifetime. Candidates whose plan reached the goal in this lifetime
    (*solved*) rank first, in the order they were solved. The agent acts for the first ranked
    candidate of its belief that has a plan from the current state, and acts uniformly at random
    (from the same seeded generator) while it has none, or while the oracle is stuck on the layout
    (it turned a full circle in place; it plans again once the objects change).

Memory policies
    * ``forgetful`` (:class:`ForgetfulAgent`): the belief restarts from the prior at every inner
      episode, so only the current episode's evidence counts: no context use.
    * ``adaptive`` (:class:`AdaptiveAgent`): the belief is kept across inner episodes. When the
      evidence refutes every candidate left, or refutes a solved candidate still in the belief (a
      plan that succeeded before now fails), it concludes the ruleset changed and resets the belief
      to the prior, given the current episode's evidence: change detection. Solved candidates stay
      first in the ranking, so a ruleset that comes back is recalled.
    * ``stale`` (:class:`StaleAgent`): the belief is kept for the whole lifetime and never reset,
      and solved candidates are tried first whenever they have a plan, whatever was observed since:
      context taken as invariant truth, the failure mode of agents trained on static worlds. After
      a switch to a new ruleset its belief holds no candidate that fits the new world, so it can
      only explore, and recovers only when an old ruleset returns.

What the metrics must show (``scripts/xland_baselines.py`` publishes the numbers)
    * ``forgetful``: every Δ is 0 up to noise.
    * ``adaptive``: Δ_Adapt > 0, since it stops searching once it solved the ruleset; Δ_Switch
      about 0 on random switching (the new world's objects refute the old ruleset at once, and the
      new one is searched like a first encounter) and > 0 on the AB loop (returns are recalled).
    * ``stale``: the adaptive agent on a static schedule (same Δ_Adapt); after a switch nothing
      in its belief fits the new world and its switch episodes fail: Δ_Switch below adaptive's.

    R_ZS(k), the baseline of every Δ, is the agent's own mean over its first encounters of ``k``,
    and the stale agent's first encounters after a switch fail as well: its baseline is low, which
    keeps its Δ_Adapt positive on random switching and hides most of its switch deficit on the AB
    loop. Read its ZS-Return and its returns in switch episodes beside its Δs.

Decisions in one slot depend only on that slot's history and lifetime seed, so results do not
depend on batching or sharding.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, ClassVar

import numpy as np

from .._checks import check_int, show
from ..evaluation.agents import agent_seed
from ..schedules import DepthIncrease, RandomCosmetic
from . import constants as C
from . import engine
from .generator import PRESET_BY_DEPTH
from .oracle import XLandOracle, abstract_state
from .planner import AbstractState, plan
from .ruleset import Ruleset
from .scalar import ScalarWorld
from .splits import load_test_split

#: Left turns in a row after which the oracle counts as stuck (a plan's path never turns a full circle).
STUCK_TURNS = 4
#: Bound on the shared cache of which candidates have a plan from which state.
PLAN_CACHE_SIZE = 200_000


class CandidateSet:
    """The rulesets an agent considers, and the plan-existence cache that every slot shares.

    Whether a candidate has a plan from an abstract state is a pure function of the two, so sharing
    the cache never makes one slot's decisions depend on another's.
    """

    def __init__(self, rulesets: Sequence[Ruleset]):
        if isinstance(rulesets, (str, bytes)) or not isinstance(rulesets, Sequence):
            raise TypeError(f"candidates must be a sequence of Ruleset, got {show(rulesets)}")
        rulesets = tuple(rulesets)
        if not rulesets:
            raise ValueError("candidates must be a non-empty sequence of Ruleset, got an empty sequence")
        for i, rs in enumerate(rulesets):
            if not isinstance(rs, Ruleset):
                raise TypeError(f"candidates[{i}] must be a Ruleset, got {show(rs)}")
            try:
                plan(rs)
            except ValueError as exc:
                raise ValueError(f"candidates[{i}] cannot be planned for: {exc}") from None
        self.rulesets = rulesets
        self._goals, self._rules, _, _ = engine.stack_rulesets(rulesets)
        self._plannable: dict[tuple[int, AbstractState], bool] = {}
        self._feasible: dict[AbstractState, tuple[int, ...]] = {}

    def __len__(self) -> int:
        return len(self.rulesets)

    def has_plan(self, k: int, state: AbstractState) -> bool:
        """Whether the planner reaches candidate ``k``'s goal from ``state``."""
        key = (k, state)
        known = self._plannable.get(key)
        if known is None:
            if len(self._plannable) >= PLAN_CACHE_SIZE:
                self._plannable.clear()
            rs = self.rulesets[k]
            known = self._plannable[key] = plan(rs, floor=state.floor, pocket=state.pocket) is not None
        return known

    def feasible(self, state: AbstractState) -> tuple[int, ...]:
        """The candidates that have a plan from ``state``, in index order."""
        known = self._feasible.get(state)
        if known is None:
            if len(self._feasible) >= PLAN_CACHE_SIZE:
                self._feasible.clear()
            known = self._feasible[state] = tuple(k for k in range(len(self)) if self.has_plan(k, state))
        return known

    def simulators(self, ks: Sequence[int], world: Any) -> list[ScalarWorld]:
        """One engine world per candidate of ``ks``, each in ``world``'s current state under that
        candidate's ruleset (made by :func:`.engine.reset` placing no object and putting the agent
        on its own cell, the free cell given the smallest key)."""
        if not ks:
            return []
        grid = np.asarray(world.grid)
        h, w = grid.shape[:2]
        y, x = world.agent_position
        n, idx = len(ks), np.asarray(ks)
        keys = np.ones((n, h * w))
        keys[:, y * w + x] = 0.0
        state = engine.reset(
            np.broadcast_to(grid, (n, h, w, 2)),
            self._goals[idx],
            self._rules[idx],
            np.zeros((n, 1, 2), dtype=np.uint8),
            np.zeros(n, dtype=np.int64),
            keys,
            np.full(n, world.agent_direction),
        )
        if not (state.agent_pos == (y, x)).all():
            raise RuntimeError(f"the agent's cell {(y, x)} is not free floor; the simulators cannot start there")
        state.pocket[:] = world.pocket
        state.step_num[:] = world.step_count
        out = []
        for i in range(n):
            sim = ScalarWorld(h, w, world.view_size, world.max_episode_steps)
            sim.load(state, i)
            out.append(sim)
        return out


class _Hypothesis:
    """A world as the oracle reads it, with a candidate ruleset in place of the hidden one."""

    def __init__(self, world: Any):
        self._world = world
        self.ruleset: Ruleset | None = None

    @property
    def grid(self) -> np.ndarray:
        return self._world.grid

    @property
    def pocket(self) -> tuple[int, int]:
        return self._world.pocket

    @property
    def agent_position(self) -> tuple[int, int]:
        return self._world.agent_position

    @property
    def agent_direction(self) -> int:
        return self._world.agent_direction

    @property
    def step_count(self) -> int:
        return self._world.step_count


class _Slot:
    """One lifetime of one env: the evidence, the belief and the acting state.

    ``episode`` maps the candidates not refuted in the current inner episode to their simulators;
    subclasses keep the lifetime belief and rank candidates (:meth:`ranked`).
    """

    def __init__(self, cands: CandidateSet, world: Any, episodes: int, seed: int):
        self.cands = cands
        self.world = world
        self.episodes_left = episodes  # inner episodes of this lifetime not yet started
        self.rng = np.random.default_rng(agent_seed(seed))
        self.prior = [int(k) for k in self.rng.permutation(len(cands))]
        self.episode: dict[int, ScalarWorld] = {}
        self.solved: list[int] = []
        self.acting: int | None = None
        self.last_action: int | None = None
        self.idle = 0  # left turns in a row from the oracle
        self.stuck: AbstractState | None = None  # the state the oracle got stuck in
        self.oracle = XLandOracle()
        self.hypothesis = _Hypothesis(world)

    # -- policy ------------------------------------------------------------------------------
    def ranked(self) -> Iterator[int]:
        """The candidates of the belief, most plausible first."""
        raise NotImplementedError

    def refute(self, refuted: set[int]) -> None:
        """Drop ``refuted`` from the episode's candidates (subclasses: and from their belief)."""
        for k in refuted:
            self.episode.pop(k, None)

    def start_episode(self, feasible: tuple[int, ...]) -> None:
        """A new inner episode begins; ``feasible`` are the candidates with a plan from its first state."""

    # -- evidence ----------------------------------------------------------------------------
    def observe(self, episode_start: bool, reward: float) -> None:
        """Take in what the last action did (``reward`` is the observation's ``prev_reward``)."""
        if self.episodes_left < 0:
            return
        if self.last_action is not None:
            self._check_step(self.last_action, episode_start, reward > 0.0)
        if episode_start:
            self.episodes_left -= 1
            if self.episodes_left < 0:
                return
            world = self.world
            state = abstract_state(np.asarray(world.grid), world.pocket)
            feasible = self.cands.feasible(state)
            self.episode = dict(zip(feasible, self.cands.simulators(feasible, world)))
            self.start_episode(feasible)
            self.stuck, self.idle = None, 0

    def _check_step(self, action: int, new_episode: bool, success: bool) -> None:
        # After an episode's last step the world shows the next episode: only success is comparable.
        grid = None if new_episode else np.asarray(self.world.grid).tobytes()
        pocket = self.world.pocket
        refuted = set()
        for k, sim in self.episode.items():
            _, _, predicted = sim.step(action)
            if predicted != success or (grid is not None and (sim.pocket != pocket or sim.grid.tobytes() != grid)):
                refuted.add(k)
        acting = self.acting
        self.refute(refuted)
        if success and acting is not None and acting in self.episode and acting not in self.solved:
            self.solved.append(acting)

    # -- acting ------------------------------------------------------------------------------
    def act(self) -> int:
        if self.episodes_left < 0:
            # the lifetime is over and the vector env went on with another in this slot, which is
            # not recorded: any valid action will do
            return int(self.rng.integers(C.NUM_ACTIONS))
        world = self.world
        state = abstract_state(np.asarray(world.grid), world.pocket)
        choice = next((k for k in self.ranked() if self.cands.has_plan(k, state)), None)
        if choice != self.acting:
            self.acting, self.idle = choice, 0
        if self.stuck is not None and self.stuck != state:
            self.stuck, self.oracle = None, XLandOracle()  # the objects moved: plan afresh
        if choice is None or self.stuck is not None:
            action = int(self.rng.integers(C.NUM_ACTIONS))
        else:
            self.hypothesis.ruleset = self.cands.rulesets[choice]
            action = self.oracle.act_world(self.hypothesis)
            self.idle = self.idle + 1 if action == C.TURN_LEFT else 0
            if self.idle == STUCK_TURNS:
                self.stuck, self.idle = state, 0
        self.last_action = action
        return action


class _ForgetfulSlot(_Slot):
    def ranked(self) -> Iterator[int]:
        episode = self.episode
        return (k for k in self.prior if k in episode)


class _AdaptiveSlot(_Slot):
    def __init__(self, cands: CandidateSet, world: Any, episodes: int, seed: int):
        super().__init__(cands, world, episodes, seed)
        self.belief = set(range(len(cands)))  # candidates consistent with everything since the last reset

    def ranked(self) -> Iterator[int]:
        belief = self.belief
        yield from (k for k in self.solved if k in belief)
        yield from (k for k in self.prior if k in belief and k not in self.solved)

    def refute(self, refuted: set[int]) -> None:
        super().refute(refuted)
        lost = self.belief & refuted
        self.belief -= refuted
        if not self.belief or any(k in lost for k in self.solved):
            self.belief = set(self.episode)  # change detected: back to the prior, given this episode

    def start_episode(self, feasible: tuple[int, ...]) -> None:
        self.refute(self.belief - set(feasible))


class _StaleSlot(_Slot):
    def __init__(self, cands: CandidateSet, world: Any, episodes: int, seed: int):
        super().__init__(cands, world, episodes, seed)
        self.belief = set(range(len(cands)))  # candidates consistent with everything in the lifetime

    def ranked(self) -> Iterator[int]:
        episode, belief = self.episode, self.belief
        yield from (k for k in self.solved if k in episode)
        yield from (k for k in self.prior if k in belief and k not in self.solved)

    def refute(self, refuted: set[int]) -> None:
        super().refute(refuted)
        self.belief -= refuted

    def start_episode(self, feasible: tuple[int, ...]) -> None:
        self.refute(self.belief - set(feasible))


_CANDIDATE_SETS: dict[tuple[int, ...], CandidateSet] = {}


def split_candidates(rulesets: Sequence[Ruleset]) -> CandidateSet:
    """The (shared, cached) :class:`CandidateSet` of a split's rulesets."""
    key = tuple(rs.uid for rs in rulesets)
    if key not in _CANDIDATE_SETS:
        _CANDIDATE_SETS[key] = CandidateSet(rulesets)
    return _CANDIDATE_SETS[key]


class InContextAgent:
    """The batched agent protocol of :func:`cicrl_bench.evaluation.evaluate` around one belief per env.

    ``candidates`` (optional): the rulesets to consider instead of the env's split, required for
    envs that draw procedural rulesets (``split="train"``) or recolour them (the cosmetic schedule).
    Subclasses name the memory policy; see the module docstring.
    """

    needs_env_access = True
    name: ClassVar[str] = ""
    _slot_type: ClassVar[type[_Slot]] = _Slot

    def __init__(self, *, candidates: Sequence[Ruleset] | None = None):
        self._given = None if candidates is None else CandidateSet(candidates)
        self._worlds: list[Any] = []
        self._cands: list[CandidateSet] = []
        self._episodes: list[int] = []
        self._slots: list[_Slot] = []

    def bind(self, envs) -> None:
        """Receive the synchronous vector env whose worlds the agent reads (never their rulesets)."""
        from .env import XLandEnv

        worlds, cands, episodes = [], [], []
        for i, env in enumerate(envs.envs):
            base = env.unwrapped
            if not isinstance(base, XLandEnv):
                raise TypeError(f"the {self.name} agent plays XLand envs only, got envs.envs[{i}] = {show(base)}")
            worlds.append(base.domain)
            cands.append(self._candidates_for(base))
            episodes.append(base.episodes)
        self._worlds, self._cands, self._episodes, self._slots = worlds, cands, episodes, []

    def _candidates_for(self, env) -> CandidateSet:
        if self._given is not None:
            return self._given
        world = env.domain
        if world.pool is not None:
            return split_candidates(world.pool)
        if world.split != "test":
            raise ValueError(
                f"the {self.name} agent knows the candidate rulesets of split='test' only, got an env with "
                f"split={world.split!r}; pass candidates=[...] to play it"
            )
        if isinstance(env.schedule, RandomCosmetic):
            raise ValueError(
                f"the {self.name} agent cannot know the candidates of the cosmetic schedule (every recolouring "
                "of a test ruleset); pass candidates=[...] to play it"
            )
        if isinstance(env.schedule, DepthIncrease):
            presets = [PRESET_BY_DEPTH[d] for d in range(env.schedule.max_depth + 1) if d in PRESET_BY_DEPTH]
            return split_candidates([rs for preset in presets for rs in load_test_split(preset)])
        return split_candidates(load_test_split(world.preset))

    def reset(self, num_envs: int, seeds: Sequence[int]) -> None:
        """Start a fresh belief in each of ``num_envs`` slots; ``seeds[i]`` is slot ``i``'s lifetime seed."""
        if num_envs != len(self._worlds):
            raise ValueError(f"num_envs must be {len(self._worlds)} (the envs bind() received), got {show(num_envs)}")
        if len(seeds) != num_envs:
            raise ValueError(f"seeds must hold {num_envs} lifetime seeds, got {len(seeds)}")
        self._slots = [
            self._slot_type(c, w, e, int(s)) for c, w, e, s in zip(self._cands, self._worlds, self._episodes, seeds)
        ]

    def belief(self, slot: int) -> tuple[Ruleset, ...]:
        """The candidates slot ``slot`` acts on now, most plausible first (its belief, for analysis)."""
        if not self._slots:
            raise RuntimeError(f"the {self.name} agent has no belief before bind(envs) and reset(num_envs, seeds)")
        s = self._slots[check_int("slot", slot, minimum=0, maximum=len(self._slots) - 1)]
        return tuple(s.cands.rulesets[k] for k in s.ranked())

    def act(self, observations) -> np.ndarray:
        """One action per env, from that slot's belief and world."""
        if not self._slots:
            raise RuntimeError(f"the {self.name} agent acted before bind(envs) and reset(num_envs, seeds)")
        starts = np.asarray(observations["episode_start"])
        rewards = np.asarray(observations["prev_reward"])[:, 0]
        out = np.empty(len(self._slots), dtype=np.int64)
        for i, slot in enumerate(self._slots):
            slot.observe(bool(starts[i]), float(rewards[i]))
            out[i] = slot.act()
        return out


class ForgetfulAgent(InContextAgent):
    """Belief reset at every inner episode: uses no context (Δs zero up to noise)."""

    name = "forgetful"
    _slot_type = _ForgetfulSlot


class AdaptiveAgent(InContextAgent):
    """Belief kept across inner episodes and reset when the evidence shows a change."""

    name = "adaptive"
    _slot_type = _AdaptiveSlot


class StaleAgent(InContextAgent):
    """Belief kept for the whole lifetime, never reset; solved candidates always tried first."""

    name = "stale"
    _slot_type = _StaleSlot


AGENTS: dict[str, type[InContextAgent]] = {cls.name: cls for cls in (ForgetfulAgent, AdaptiveAgent, StaleAgent)}
