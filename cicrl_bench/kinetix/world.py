"""The Kinetix-NS domain: levels, physics profiles and observations for the lifetime protocol.

Levels. ``split="train"``: procedural levels (:mod:`~cicrl_bench.kinetix.generator`) of size
class ``size`` (default ``"M"``); a new one at the start of every lifetime and then every
``level_every`` inner episodes (default 5: the layout changes periodically, at a period
independent of the physics schedule). ``split="test"``: the human-designed levels in
``levels/kinetix/*.json`` (optionally only those of class ``size``), one drawn per lifetime.
``levels=`` (level names in ``levels/kinetix/`` or paths to ``.json`` files) replaces the pool
of either split; train then redraws from it every ``level_every`` episodes.

Dynamics are :class:`~cicrl_bench.kinetix.physics.PhysicsProfile` objects. ``make_dynamics({})``
samples a fresh Table 4 profile (per-object values follow from a per-profile seed and the body
index, so one profile applies to any level). ``make_dynamics({"alpha": a, "regime": r})`` is the
C.2.1 drift profile at ``a``; its ``dynamics_id`` depends only on the regime ``r``, so episodes
the schedule puts in the same regime count as the same dynamics in every lifetime.

Observation: ``obs_mode="pixels"`` gives ``Box(0, 255, (image_size, image_size, 3), uint8)``;
``"symbolic"`` the bounded float32 vector of :mod:`~cicrl_bench.kinetix.render`. Actions:
``Box([-1]*4 + [0]*2, 1, (6,), float32)`` — 4 motor slots then 2 thruster slots. Rewards,
termination and blow-up handling are those of :mod:`~cicrl_bench.kinetix.simulator`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from cicrl_bench.domain import Domain
from cicrl_bench.kinetix import level as level_format
from cicrl_bench.kinetix.generator import generate_level
from cicrl_bench.kinetix.physics import PhysicsProfile, drift_physics, sample_profile
from cicrl_bench.kinetix.render import MAX_BODIES, PixelRenderer, SymbolicFeatures, pixel_space, symbolic_space
from cicrl_bench.kinetix.simulator import ACTION_HIGH, ACTION_LOW, POSITION_BOUNDS, Simulation
from cicrl_bench.resources import levels_dir

__all__ = ["KinetixWorld", "level_pool"]


def _check_int(name: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name}: must be an int >= {lo}, got {value!r}")
    return int(value)


def level_pool(levels: Sequence[str | Path] | None = None, size: str | None = None) -> list[level_format.Level]:
    """Load ``levels`` (names in ``levels/kinetix/`` or paths), or every shipped level if None."""
    if size is not None and size not in level_format.SIZE_CAPS:
        raise ValueError(f"size: must be None or one of 'S', 'M', 'L', got {size!r}")
    if levels is None:
        folder = levels_dir() / "kinetix"
        paths = sorted(folder.glob("*.json"))
        if not paths:
            raise ValueError(f"levels: no level files in {folder}")
    else:
        if isinstance(levels, (str, Path)) or not isinstance(levels, Sequence) or not levels:
            raise ValueError(f"levels: must be a non-empty list of level names or paths, got {levels!r}")
        paths = []
        for entry in levels:
            if not isinstance(entry, (str, Path)):
                raise ValueError(f"levels: entries must be names or paths, got {entry!r}")
            p = Path(entry)
            if p.suffix != ".json" and len(p.parts) == 1:
                p = levels_dir() / "kinetix" / f"{entry}.json"
            if not p.is_file():
                raise ValueError(f"levels: no level file for {str(entry)!r} (looked at {p})")
            paths.append(p)
    pool = [level_format.load(p) for p in paths]
    if size is not None:
        pool = [lv for lv in pool if lv.size == size]
        if not pool:
            raise ValueError(f"size: no level of size {size!r} among {[str(p) for p in paths]}")
    return pool


class KinetixWorld(Domain):
    """Kinetix-NS inner episodes (see the module docstring for levels, dynamics and spaces)."""

    #: Schedule phases it makes dynamics for: resampled profiles and the drift profiles.
    phase_params = frozenset({frozenset(), frozenset({"alpha", "regime"})})

    def __init__(
        self,
        *,
        split: str = "train",
        levels: Sequence[str | Path] | None = None,
        obs_mode: str = "pixels",
        image_size: int = 64,
        dense_reward: float = 0.0,
        substeps: int = 2,
        max_steps: int = 256,
        size: str | None = None,
        level_every: int = 5,
        render_size: int = 256,
    ):
        if split not in ("train", "test"):
            raise ValueError(f"split: must be 'train' or 'test', got {split!r}")
        if obs_mode not in ("pixels", "symbolic"):
            raise ValueError(f"obs_mode: must be 'pixels' or 'symbolic', got {obs_mode!r}")
        if size is not None and size not in level_format.SIZE_CAPS:
            raise ValueError(f"size: must be None or one of 'S', 'M', 'L', got {size!r}")
        if (
            isinstance(dense_reward, bool)
            or not isinstance(dense_reward, (int, float))
            or not math.isfinite(dense_reward)
            or dense_reward < 0
        ):
            raise ValueError(f"dense_reward: must be a finite number >= 0, got {dense_reward!r}")
        self.split = split
        self.obs_mode = obs_mode
        self.image_size = _check_int("image_size", image_size, 16)
        self.render_size = _check_int("render_size", render_size, 16)
        self.substeps = _check_int("substeps", substeps, 1)
        self.max_episode_steps = _check_int("max_steps", max_steps, 1)
        self.level_every = _check_int("level_every", level_every, 1)
        self.dense_reward = float(dense_reward)
        self.size = size
        self.pool = level_pool(levels, size) if (levels is not None or split == "test") else None

        self.action_space = spaces.Box(ACTION_LOW.astype(np.float32), ACTION_HIGH.astype(np.float32), dtype=np.float32)
        self.observation_space = pixel_space(self.image_size) if obs_mode == "pixels" else symbolic_space()
        # shaping is bounded by the largest possible change of the summed green-blue distance
        span = (POSITION_BOUNDS[1] - POSITION_BOUNDS[0]) * math.sqrt(2.0)
        shaping = self.dense_reward * (MAX_BODIES // 2) ** 2 * span
        self.reward_range = (-1.0 - shaping, 1.0 + shaping)

        self.level: level_format.Level | None = None
        self.sim: Simulation | None = None
        self._observe = None
        self._obs = None
        self._episode = 0
        self._viewer: PixelRenderer | None = None

    # -- levels

    def _draw_level(self, rng: np.random.Generator) -> level_format.Level:
        if self.pool is not None:
            return self.pool[int(rng.integers(len(self.pool)))]
        return generate_level(rng, self.size or "M")

    def begin_lifetime(self, rng: np.random.Generator) -> None:
        """Draw the lifetime's first (for test: only) level."""
        self.level = self._draw_level(rng)
        self._episode = 0

    # -- dynamics

    def make_dynamics(self, params: Mapping[str, Any], rng: np.random.Generator) -> PhysicsProfile:
        """``{}`` → a Table 4 profile; ``{"alpha": a, "regime": r}`` → the drift profile at ``a``."""
        keys = set(params)
        if not keys:
            return sample_profile(rng)
        if keys == {"alpha", "regime"}:
            regime = params["regime"]
            if isinstance(regime, bool) or not isinstance(regime, (int, np.integer)) or regime < 0:
                raise ValueError(f"regime: must be an int >= 0, got {regime!r}")
            return dataclasses.replace(drift_physics(params["alpha"]), regime=int(regime))
        raise ValueError(f"params: Kinetix dynamics take no keys or exactly 'alpha' and 'regime', got {sorted(keys)}")

    def dynamics_id(self, dynamics: PhysicsProfile) -> int:
        """A stable 63-bit content hash (for drift profiles: of the regime only)."""
        if not isinstance(dynamics, PhysicsProfile):
            raise ValueError(f"dynamics: must be a PhysicsProfile, got {type(dynamics).__name__}")
        if dynamics.regime is not None:
            text = f"drift:{dynamics.regime}"
        else:
            g = dynamics.globals
            values = (
                g.gravity,
                g.thruster_power,
                g.motor_power,
                g.motor_speed,
                g.joint_stiffness,
                g.base_friction,
                dynamics.restitution if dynamics.restitution is not None else -1.0,
            )
            text = "profile:" + ",".join(float(v).hex() for v in values) + f":{dynamics.object_seed}"
        digest = hashlib.blake2b(text.encode(), digest_size=8).digest()
        return int.from_bytes(digest, "big") & (2**63 - 1)

    # -- episodes

    def reset_world(self, dynamics: PhysicsProfile, rng: np.random.Generator):
        """Start an inner episode (a new level first when the layout period has elapsed)."""
        if self.level is None:
            raise RuntimeError("reset_world() before begin_lifetime()")
        if self.split == "train" and self._episode > 0 and self._episode % self.level_every == 0:
            self.level = self._draw_level(rng)
        self._episode += 1
        self.sim = Simulation(
            self.level,
            dynamics,
            substeps=self.substeps,
            dense_reward=self.dense_reward,
            max_steps=self.max_episode_steps,
        )
        if self.obs_mode == "pixels":
            self._observe = PixelRenderer(self.sim, self.image_size).pixels
        else:
            self._observe = SymbolicFeatures(self.sim).features
        self._viewer = None
        self._obs = self._observe()
        return self._obs

    def step_world(self, action):
        """One agent step; after a blow-up the last valid observation is returned."""
        reward, done, success, extra = self.sim.step(action)
        if not extra.get("nonfinite"):
            self._obs = self._observe()
        return self._obs, reward, done, success, extra

    def render(self, mode: str):
        """``"rgb_array"``: the current scene at ``render_size`` pixels."""
        if mode != "rgb_array":
            return super().render(mode)
        if self.sim is None:
            raise RuntimeError("render() before the first reset")
        if self._viewer is None:
            self._viewer = PixelRenderer(self.sim, self.render_size)
        return self._viewer.pixels()
