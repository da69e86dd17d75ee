"""Kinetix-NS calibration agents for :func:`cicrl_bench.evaluate`: the reference solver and the best fixed policy.

Both are privileged (``needs_env_access``): they read the level (and the solver also the
physics profile) in force from the environment, as XLand-NS's oracle reads the ruleset. Neither
uses its context, so their Δs are zero up to sampling noise; together with random actions they
bracket a score on the test split:

* :class:`SolverAgent` (``"solver"``, the ceiling): in every inner episode it plays the plan the
  reference solver (:mod:`cicrl_bench.kinetix.solver`) found for the level under the physics in
  force — the level's validation record holds one for every served test profile and drift α
  (:mod:`cicrl_bench.kinetix.validity`); for physics without a recorded plan (training draws,
  other levels) it runs the solver, seeded, when the episode starts.
* :class:`FixedBestAgent` (``"fixed-best"``): in every inner episode it plays the level's
  best single fixed policy from its record, whatever the physics — what an agent that
  recognises the level but never adapts to the physics achieves.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any

import numpy as np

from cicrl_bench._checks import check_int
from cicrl_bench.kinetix.constants import ACTION_SIZE
from cicrl_bench.kinetix.controllers import Policy
from cicrl_bench.kinetix.level import Level
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.profile_set import ShippedProfile
from cicrl_bench.kinetix.solver import Plan, solve, stored_plan
from cicrl_bench.kinetix.validity import SOLVER_BUDGET, Record, load_record

__all__ = ["FixedBestAgent", "SolverAgent", "physics_key"]


def physics_key(profile: PhysicsProfile) -> str | None:
    """The validation-record key of ``profile`` (a shipped test profile or a drift profile), else None."""
    if isinstance(profile, ShippedProfile):
        return f"profile:{profile.index}"
    if profile.alpha is not None and profile.object_seed is None:
        return f"alpha:{profile.alpha!r}"
    return None


class _PlanAgent(abc.ABC):
    """Plays, in every inner episode of every slot, the plan :meth:`_plan` picks for it."""

    needs_env_access = True

    def __init__(self) -> None:
        self._records: dict[str, Record | None] = {}
        self._envs: Any = None
        self._sims: list[Any] = []
        self._policies: list[Policy | None] = []

    def bind(self, envs: Any) -> None:
        self._envs = envs

    def reset(self, num_envs: int, seeds: Sequence[int] | None = None) -> None:
        self._sims = [None] * num_envs
        self._policies = [None] * num_envs

    def record(self, level: Level) -> Record | None:
        """The level's validation record if it is current, else None."""
        if level.name not in self._records:
            record = load_record(level.name)
            self._records[level.name] = None if record is None or record.stale(level) else record
        return self._records[level.name]

    @abc.abstractmethod
    def _plan(self, level: Level, profile: PhysicsProfile) -> Plan:
        """The plan to play in an episode of ``level`` under ``profile``."""

    def act(self, observations: Any) -> np.ndarray:
        if self._envs is None:
            raise RuntimeError(f"{type(self).__name__}.act called before bind(envs)")
        envs = self._envs.envs
        if len(self._sims) != len(envs):
            self.reset(len(envs))
        out = np.zeros((len(envs), ACTION_SIZE), dtype=np.float32)
        for i, env in enumerate(envs):
            world = env.unwrapped.domain
            sim = world.sim
            if sim is None:
                continue
            if sim is not self._sims[i]:
                self._sims[i] = sim
                self._policies[i] = self._plan(world.level, sim.profile).policy()
            policy = self._policies[i]
            assert policy is not None
            out[i] = policy(sim)
        return out


class SolverAgent(_PlanAgent):
    """The reference solver as an agent: reads the level and the physics in force (the ceiling)."""

    name = "solver"

    def __init__(self, *, seed: int = 0, budget: int = SOLVER_BUDGET):
        super().__init__()
        self.seed = check_int("seed", seed, minimum=0)
        self.budget = check_int("budget", budget, minimum=1)
        self._solved: dict[tuple[str, str], Plan] = {}

    def _plan(self, level: Level, profile: PhysicsProfile) -> Plan:
        key = physics_key(profile)
        record = self.record(level)
        if key is not None and record is not None:
            plan = record.plan_for(key)
            if plan is not None:
                return plan
        tag = (level.name, key or repr(profile))
        if tag not in self._solved:
            result = solve(level, profile, seed=self.seed, budget=self.budget)
            self._solved[tag] = result.plan or stored_plan(level) or Plan()
        return self._solved[tag]


class FixedBestAgent(_PlanAgent):
    """The level's best single fixed policy, played under every physics (reads only which level it is)."""

    name = "fixed-best"

    def _plan(self, level: Level, profile: PhysicsProfile) -> Plan:
        record = self.record(level)
        if record is None or record.fixed_best is None:
            raise ValueError(f"level {level.name!r} has no current validation record with a fixed-best plan")
        return record.plans[record.fixed_best]
