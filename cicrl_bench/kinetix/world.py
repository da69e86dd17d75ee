"""The Kinetix-NS domain: levels, physics profiles and observations for the lifetime protocol.

Levels. ``split="train"``: procedural levels (:mod:`~cicrl_bench.kinetix.generator`) of size
class ``size`` (default ``"M"``); a new one at the start of every lifetime and then every
``level_every`` inner episodes (default 5: the layout changes periodically, at a period
independent of the physics schedule). ``split="test"``: the human-designed levels in
``levels/kinetix/*.json`` (optionally only those of class ``size``), one drawn per lifetime.
``levels=`` (level names in ``levels/kinetix/`` or paths to ``.json`` files) replaces the pool
of either split; train then redraws from it every ``level_every`` episodes.

Dynamics are :class:`~cicrl_bench.kinetix.physics.PhysicsProfile` objects. ``make_dynamics({})``
on ``split="train"`` samples a fresh Table 4 profile (per-object values follow from a per-profile
seed and the body index, so one profile applies to any level); on ``split="test"`` it draws,
uniformly, one of the shipped test profiles (:mod:`~cicrl_bench.kinetix.profile_set`) that
satisfy the feasibility rules of the lifetime's level, so the same physics recurs across
lifetimes; its ``dynamics_id`` names the set's version and the profile's index.
``make_dynamics({"alpha": a, "regime": r})`` is the C.2.1 drift profile at ``a``; its
``dynamics_id`` depends only on the regime ``r``, so episodes the schedule puts in the same regime
count as the same dynamics in every lifetime.

Observation: ``obs_mode="pixels"`` gives ``Box(0, 255, (image_size, image_size, 3), uint8)``;
``"symbolic"`` the bounded float32 vector of :mod:`~cicrl_bench.kinetix.render`. Actions:
``Box([-1]*4 + [0]*2, 1, (6,), float32)`` — 4 motor slots then 2 thruster slots. Rewards,
termination and blow-up handling are those of :mod:`~cicrl_bench.kinetix.simulator`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from cicrl_bench._checks import check_choice, check_float, check_int, show
from cicrl_bench.domain import Domain
from cicrl_bench.kinetix import level as level_format
from cicrl_bench.kinetix.constants import EPISODE_STEPS
from cicrl_bench.kinetix.generator import generate_level
from cicrl_bench.kinetix.physics import PhysicsProfile, drift_physics, sample_profile
from cicrl_bench.kinetix.profile_set import ShippedProfile, feasible_profiles
from cicrl_bench.kinetix.render import MAX_BODIES, PixelRenderer, SymbolicFeatures, pixel_space, symbolic_space
from cicrl_bench.kinetix.simulator import ACTION_HIGH, ACTION_LOW, MAX_SUBSTEPS, POSITION_BOUNDS, Simulation
from cicrl_bench.resources import levels_dir

__all__ = ["DEFAULT_IMAGE_SIZE", "MAX_IMAGE_SIZE", "KinetixWorld", "level_pool"]

#: Default side of pixel observations: at least Kinetix's 125 px (its 500 px screen downscaled by 4).
DEFAULT_IMAGE_SIZE = 128
#: Largest side of pixel observations and rendered frames.
MAX_IMAGE_SIZE = 1024
_SIZES = tuple(level_format.SIZE_CAPS)


def _level_path(entry: str | Path) -> Path:
    p = Path(entry)
    if p.suffix != ".json" and len(p.parts) == 1:
        p = levels_dir() / "kinetix" / f"{entry}.json"
    try:
        found = p.is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        found = False
    if not found:
        raise ValueError(f"levels must name level files, got {show(str(entry))} (no file at {show(str(p))})")
    return p


def level_pool(levels: Sequence[str | Path] | None = None, size: str | None = None) -> list[level_format.Level]:
    """Load ``levels`` (names in ``levels/kinetix/`` or paths), or every shipped level if None."""
    if size is not None:
        check_choice("size", size, _SIZES)
    if levels is None:
        folder = levels_dir() / "kinetix"
        paths = sorted(folder.glob("*.json"))
        if not paths:
            raise ValueError(f"levels: no level files in {folder}")
    else:
        if isinstance(levels, (str, Path)) or not isinstance(levels, Sequence):
            raise TypeError(f"levels must be a list of level names or paths, got {show(levels)}")
        if not levels:
            raise ValueError("levels must be a non-empty list of level names or paths, got []")
        for entry in levels:
            if not isinstance(entry, (str, Path)):
                raise TypeError(f"levels entries must be names or paths, got {show(entry)}")
        paths = [_level_path(entry) for entry in levels]
    pool = [level_format.load(p) for p in paths]
    if size is not None:
        pool = [lv for lv in pool if lv.size == size]
        if not pool:
            raise ValueError(
                f"size must be the size of a level in the pool, got {size!r} for {[str(p) for p in paths]}"
            )
    return pool


class KinetixWorld(Domain):
    """Kinetix-NS inner episodes (see the module docstring for levels, dynamics and spaces).

    A world pickles and deep-copies at any point of a lifetime; the copy's simulation is rebuilt
    from the level and profile and replays the episode's actions, so under the same actions it
    continues bit for bit like the original.
    """

    def __init__(
        self,
        *,
        split: str = "train",
        levels: Sequence[str | Path] | None = None,
        obs_mode: str = "pixels",
        image_size: int = DEFAULT_IMAGE_SIZE,
        dense_reward: float = 0.0,
        substeps: int = 2,
        max_steps: int = EPISODE_STEPS,
        size: str | None = None,
        level_every: int = 5,
        render_size: int = 256,
    ):
        self.split = check_choice("split", split, ("train", "test"))
        self.obs_mode = check_choice("obs_mode", obs_mode, ("pixels", "symbolic"))
        self.size = None if size is None else check_choice("size", size, _SIZES)
        self.image_size = check_int("image_size", image_size, minimum=16, maximum=MAX_IMAGE_SIZE)
        self.render_size = check_int("render_size", render_size, minimum=16, maximum=MAX_IMAGE_SIZE)
        self.substeps = check_int("substeps", substeps, minimum=1, maximum=MAX_SUBSTEPS)
        self.max_episode_steps = check_int("max_steps", max_steps, minimum=1)
        self.level_every = check_int("level_every", level_every, minimum=1)
        self.dense_reward = check_float("dense_reward", dense_reward, minimum=0.0)
        self.pool = level_pool(levels, size) if (levels is not None or split == "test") else None
        #: Per pool level, the shipped test profiles it may be served (test split only).
        self.served: list[list[ShippedProfile]] = []
        if split == "test" and self.pool is not None:
            self.served = [feasible_profiles(lv) for lv in self.pool]
            for lv, served in zip(self.pool, self.served):
                if not served:
                    raise ValueError(
                        f"levels: no shipped test physics profile satisfies the feasibility rules of {lv.name!r}"
                    )

        self.action_space = spaces.Box(ACTION_LOW.astype(np.float32), ACTION_HIGH.astype(np.float32), dtype=np.float32)
        self.observation_space = pixel_space(self.image_size) if obs_mode == "pixels" else symbolic_space()
        # shaping is bounded by the largest possible change of the summed green-blue distance
        span = (POSITION_BOUNDS[1] - POSITION_BOUNDS[0]) * math.sqrt(2.0)
        shaping = self.dense_reward * (MAX_BODIES // 2) ** 2 * span
        self.reward_range = (-1.0 - shaping, 1.0 + shaping)

        self.level: level_format.Level | None = None
        self._level_index = 0
        self.sim: Simulation | None = None
        self._observe: Callable[[], np.ndarray] | None = None
        self._obs: np.ndarray | None = None
        self._episode = 0
        self._viewer: PixelRenderer | None = None

    # -- levels

    def _draw_level(self, rng: np.random.Generator) -> level_format.Level:
        if self.pool is not None:
            self._level_index = int(rng.integers(len(self.pool)))
            return self.pool[self._level_index]
        return generate_level(rng, self.size or "M")

    def begin_lifetime(self, rng: np.random.Generator) -> None:
        """Draw the lifetime's first (for test: only) level."""
        self.level = self._draw_level(rng)
        self._episode = 0

    # -- dynamics

    def make_dynamics(self, params: Mapping[str, Any], rng: np.random.Generator) -> PhysicsProfile:
        """``{}`` → a Table 4 profile (test split: a shipped one); ``{"alpha": a, "regime": r}`` → drift at ``a``."""
        keys = set(params)
        if not keys:
            if self.split == "train":
                return sample_profile(rng)
            if self.level is None:
                raise RuntimeError(
                    "make_dynamics() on the test split before begin_lifetime() (profiles depend on the level)"
                )
            served = self.served[self._level_index]
            return served[int(rng.integers(len(served)))]
        if keys == {"alpha", "regime"}:
            regime = check_int("regime", params["regime"], minimum=0)
            return replace(drift_physics(params["alpha"]), regime=regime)
        raise ValueError(f"params must have no keys or exactly 'alpha' and 'regime', got {sorted(keys)}")

    def dynamics_id(self, dynamics: PhysicsProfile) -> int:
        """A stable 63-bit content hash (for drift profiles: of the regime only)."""
        if not isinstance(dynamics, PhysicsProfile):
            raise TypeError(f"dynamics must be a PhysicsProfile, got {show(dynamics)}")
        if isinstance(dynamics, ShippedProfile):
            text = f"test-physics:{dynamics.version}:{dynamics.index}"
        elif dynamics.regime is not None:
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
                *(-1.0 if v is None else v for v in (dynamics.restitution, dynamics.density_scale, dynamics.friction)),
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
        self._obs = self._watch(self.sim)()
        return self._obs

    def _watch(self, sim: Simulation) -> Callable[[], np.ndarray]:
        """Set up the observation of ``sim`` (and forget the render view of the last one)."""
        if self.obs_mode == "pixels":
            self._observe = PixelRenderer(sim, self.image_size).pixels
        else:
            self._observe = SymbolicFeatures(sim).features
        self._viewer = None
        return self._observe

    # -- copies

    def __getstate__(self) -> dict[str, Any]:
        """Everything but the pymunk scene's views: the simulation pickles as its level, profile and actions."""
        state = self.__dict__.copy()
        state["_observe"] = state["_viewer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self.sim is not None:
            self._watch(self.sim)

    def step_world(self, action):
        """One agent step; after a blow-up the last valid observation is returned."""
        if self.sim is None or self._observe is None or self._obs is None:
            raise RuntimeError("step_world() before reset_world()")
        reward, done, success, extra = self.sim.step(action)
        if extra.get("nonfinite"):
            return self._obs.copy(), reward, done, success, extra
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
