"""Gymnasium registration of every cicrl-bench environment ID (string entry points)."""

from __future__ import annotations

import gymnasium as gym

XLAND_ENTRY = "cicrl_bench.xland.env:XLandEnv"
XLAND_VECTOR_ENTRY = "cicrl_bench.xland.vector:XLandVectorEnv"
KINETIX_ENTRY = "cicrl_bench.kinetix.env:KinetixEnv"

#: env ID -> (entry point, default kwargs). Keyword arguments given to ``make`` override these.
ENV_IDS: dict[str, tuple[str, dict]] = {
    "CICRL/XLand-NS-v0": (XLAND_ENTRY, {"schedule": "random"}),
    "CICRL/XLand-Static-v0": (XLAND_ENTRY, {"schedule": "static"}),
    "CICRL/XLand-DR-v0": (XLAND_ENTRY, {"schedule": "dr"}),
    "CICRL/XLand-Depth-v0": (XLAND_ENTRY, {"schedule": "depth"}),
    "CICRL/XLand-Cosmetic-v0": (XLAND_ENTRY, {"schedule": "cosmetic"}),
    "CICRL/XLand-ABLoop-v0": (XLAND_ENTRY, {"schedule": "ab_loop"}),
    "CICRL/Kinetix-NS-v0": (KINETIX_ENTRY, {"schedule": "random"}),
    "CICRL/Kinetix-Static-v0": (KINETIX_ENTRY, {"schedule": "static"}),
    "CICRL/Kinetix-DR-v0": (KINETIX_ENTRY, {"schedule": "dr"}),
    "CICRL/Kinetix-Linear-v0": (KINETIX_ENTRY, {"schedule": "linear"}),
    "CICRL/Kinetix-Step-v0": (KINETIX_ENTRY, {"schedule": "step"}),
    "CICRL/Kinetix-Sinus-v0": (KINETIX_ENTRY, {"schedule": "sinus"}),
    "CICRL/Kinetix-Sawtooth-v0": (KINETIX_ENTRY, {"schedule": "sawtooth"}),
}


def register_envs() -> None:
    """Register every ID once (importing :mod:`cicrl_bench` does this)."""
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            vector_entry = XLAND_VECTOR_ENTRY if entry_point == XLAND_ENTRY else None
            gym.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry, kwargs=dict(kwargs))
