"""cicrl-bench: environments and metrics for continual in-context reinforcement learning.

Importing the package registers its gymnasium IDs (``CICRL/XLand-NS-v0``, ``CICRL/Kinetix-NS-v0``,
...); ``gymnasium.make("cicrl_bench:CICRL/XLand-NS-v0")`` works without an import. The domains
live in :mod:`cicrl_bench.xland` and :mod:`cicrl_bench.kinetix`; :class:`LifetimeEnv` and
:class:`Domain` are what a new non-stationary domain builds on (and
:func:`cicrl_bench.testing.check_lifetime_env` what it is checked with).
"""

from __future__ import annotations

__version__ = "0.2.0"

from .domain import Domain, DynamicsSource
from .evaluation import EvaluationResult, RandomAgent, evaluate
from .lifetime import LifetimeEnv
from .registration import ENV_IDS, register_envs
from .schedules import Schedule, make_schedule

register_envs()

__all__ = [
    "ENV_IDS",
    "Domain",
    "DynamicsSource",
    "EvaluationResult",
    "LifetimeEnv",
    "RandomAgent",
    "Schedule",
    "__version__",
    "evaluate",
    "make_schedule",
    "register_envs",
]
