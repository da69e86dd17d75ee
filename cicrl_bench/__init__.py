"""cicrl-bench: environments and metrics for continual in-context reinforcement learning.

Importing the package registers its gymnasium IDs (``CICRL/XLand-NS-v0``, ``CICRL/Kinetix-NS-v0``,
...); ``gymnasium.make("cicrl_bench:CICRL/XLand-NS-v0")`` works without an import.
"""

from __future__ import annotations

from .registration import ENV_IDS, register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["ENV_IDS", "__version__", "register_envs"]
