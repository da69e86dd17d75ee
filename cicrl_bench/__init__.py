"""cicrl-bench: environments and metrics for continual in-context reinforcement learning.

Importing the package registers its gymnasium IDs (``CICRL/XLand-NS-v0``, ``CICRL/Kinetix-NS-v0``,
...); ``gymnasium.make("cicrl_bench:CICRL/XLand-NS-v0")`` works without an import.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .evaluation import EvaluationResult, RandomAgent, evaluate
from .registration import ENV_IDS, register_envs

register_envs()

__all__ = ["ENV_IDS", "EvaluationResult", "RandomAgent", "__version__", "evaluate", "register_envs"]
