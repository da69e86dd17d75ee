"""Kinetix-NS: 2-D rigid-body physics tasks (make green touch blue, avoid red) on pymunk.

Layers, each importing only those before it:

1. :mod:`~cicrl_bench.kinetix.constants` (world, controls, episode length) and
   :mod:`~cicrl_bench.kinetix.physics` (physics parameters, contact rules, Table 4 sampling,
   drift) — plain numpy;
2. :mod:`~cicrl_bench.kinetix.controller_params` (controller parameters as data) and
   :mod:`~cicrl_bench.kinetix.level` (the scene model and its JSON format) — pure data and
   validation, no physics engine;
3. :mod:`~cicrl_bench.kinetix.simulator` (one inner episode on pymunk);
4. :mod:`~cicrl_bench.kinetix.controllers` (stored solutions and scripted controllers),
   :mod:`~cicrl_bench.kinetix.render` (pixel and symbolic observations) and
   :mod:`~cicrl_bench.kinetix.generator` (procedural training levels);
5. :mod:`~cicrl_bench.kinetix.world` (the domain the lifetime drives) and
   :mod:`~cicrl_bench.kinetix.env` (the gymnasium environment);
6. the test split's evidence: :mod:`~cicrl_bench.kinetix.feasibility` (per-level physics rules),
   :mod:`~cicrl_bench.kinetix.profile_set` (the shipped test physics),
   :mod:`~cicrl_bench.kinetix.solver` (the physics-aware reference solver),
   :mod:`~cicrl_bench.kinetix.validity` (the per-level checks and records) and
   :mod:`~cicrl_bench.kinetix.agents` (the solver and best-fixed-policy calibration agents).

The names below are imported on first use, so ``import cicrl_bench.kinetix.level`` does not load
pymunk.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names below, for type checkers; at run time they load on first use
    from cicrl_bench.kinetix.agents import FixedBestAgent, SolverAgent
    from cicrl_bench.kinetix.env import KinetixEnv
    from cicrl_bench.kinetix.level import Level, LevelError, load, loads, save
    from cicrl_bench.kinetix.physics import TABLE4, GlobalPhysics, PhysicsProfile, drift_physics, sample_profile
    from cicrl_bench.kinetix.profile_set import load_test_profiles
    from cicrl_bench.kinetix.solver import Plan, solve
    from cicrl_bench.kinetix.world import KinetixWorld, level_pool

_EXPORTS = {
    "FixedBestAgent": "agents",
    "SolverAgent": "agents",
    "load_test_profiles": "profile_set",
    "Plan": "solver",
    "solve": "solver",
    "KinetixEnv": "env",
    "KinetixWorld": "world",
    "level_pool": "world",
    "Level": "level",
    "LevelError": "level",
    "load": "level",
    "loads": "level",
    "save": "level",
    "GlobalPhysics": "physics",
    "PhysicsProfile": "physics",
    "TABLE4": "physics",
    "drift_physics": "physics",
    "sample_profile": "physics",
}

__all__ = [
    "TABLE4",
    "FixedBestAgent",
    "GlobalPhysics",
    "KinetixEnv",
    "KinetixWorld",
    "Level",
    "LevelError",
    "PhysicsProfile",
    "Plan",
    "SolverAgent",
    "drift_physics",
    "level_pool",
    "load",
    "load_test_profiles",
    "loads",
    "sample_profile",
    "save",
    "solve",
]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
