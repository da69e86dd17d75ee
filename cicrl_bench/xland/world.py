"""XLand-NS as a domain: :class:`XLandSource` (rulesets and spaces) and :class:`XLandWorld` (one world).

:class:`XLandSource` defines every XLand-NS option once (``XLandEnv``, ``XLandVectorEnv`` and
``XLandWorld`` take exactly its keyword arguments) and makes the rulesets schedules ask for; the
natively batched vector env needs nothing more. :class:`XLandWorld` adds one world that plays
inner episodes: they start with :func:`.engine.reset` (so placement is the batched engine's) and
are stepped by :class:`.scalar.ScalarWorld`, the engine's exact single-world counterpart in plain
Python.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from .._checks import check_choice, check_int, check_optional_int, show
from ..domain import Domain, DynamicsSource
from ..schedules import PLAIN
from . import engine
from .constants import NUM_ACTIONS, NUM_COLORS, NUM_TILES
from .generator import PRESET_BY_DEPTH, PRESETS, sample_ruleset
from .layouts import LAYOUT_NAMES, get_layout
from .render import render_ansi, render_rgb
from .ruleset import Ruleset, random_color_permutation
from .scalar import ScalarWorld
from .splits import load_test_split, test_uids

SPLITS = ("train", "test")


class XLandSource(DynamicsSource):
    """The rulesets of XLand-NS lifetimes, and the spaces and limits of their worlds.

    Options (keyword-only; every XLand-NS env takes them):

    * ``preset``: ruleset difficulty, one of ``generator.PRESETS`` ("trivial", "small", "medium",
      "high": chain depth 0..3);
    * ``split``: "train" samples procedural rulesets, never one of the shipped test rulesets;
      "test" draws uniformly from the shipped test set of the preset;
    * ``layout``: a room layout name of :mod:`cicrl_bench.xland.layouts` ("R1" = 9x9 one room);
    * ``view_size``: side of the egocentric view (odd, from 3 to ``2·max(H, W) − 1``, the view that
      shows the whole map from anywhere);
    * ``max_steps``: inner-episode step limit (default ``3 * H * W``);
    * ``pool``: optional rulesets to draw from uniformly instead of the split (depth schedules
      are then unavailable).

    Dynamics parameters (from the schedule): ``{}`` a new ruleset; ``{"depth": d}`` a new ruleset
    of depth ``d`` (preset ``PRESET_BY_DEPTH[d]``); ``{"cosmetic": k}`` the lifetime's base
    ruleset recoloured by a random colour permutation (``k == 0``: the base itself); in the train
    split a recolouring that is a test ruleset is redrawn.
    """

    def __init__(
        self,
        *,
        preset: str = "small",
        split: str = "train",
        layout: str = "R1",
        view_size: int = 5,
        max_steps: int | None = None,
        pool: Sequence[Ruleset] | None = None,
    ):
        self.preset = check_choice("preset", preset, tuple(PRESETS))
        self.split = check_choice("split", split, SPLITS)
        self.layout = get_layout(check_choice("layout", layout, LAYOUT_NAMES))
        height, width = self.layout.height, self.layout.width
        widest = 2 * max(height, width) - 1
        self.view_size = check_int("view_size", view_size, minimum=3, maximum=widest)
        if self.view_size % 2 == 0:
            raise ValueError(f"view_size must be an odd int >= 3 and <= {widest}, got {show(view_size)}")
        steps = check_optional_int("max_steps", max_steps, minimum=1)
        self.max_episode_steps = 3 * height * width if steps is None else steps
        if pool is not None:
            if isinstance(pool, (str, bytes)) or not isinstance(pool, Sequence):
                raise TypeError(f"pool must be a sequence of Ruleset, got {show(pool)}")
            pool = tuple(pool)
            if not pool or not all(isinstance(rs, Ruleset) for rs in pool):
                raise ValueError(f"pool must be a non-empty sequence of Ruleset, got {show(pool)}")
        self.pool = pool
        kinds = PLAIN | {frozenset({"cosmetic"})}
        self.phase_params = kinds if pool is not None else kinds | {frozenset({"depth"})}

        high = np.empty((self.view_size, self.view_size, 2), dtype=np.uint8)
        high[..., 0] = NUM_TILES - 1
        high[..., 1] = NUM_COLORS - 1
        self.observation_space = spaces.Box(0, high, dtype=np.uint8)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self.reward_range = (0.0, 1.0)

        self._base_seed: int | None = None
        self._base: Ruleset | None = None

    def begin_lifetime(self, rng: np.random.Generator) -> None:
        """Fix the seed of this lifetime's base ruleset (made only if a cosmetic phase needs it)."""
        self._base_seed = int(rng.integers(0, 2**63))
        self._base = None

    def _new_ruleset(self, preset: str, rng: np.random.Generator) -> Ruleset:
        if self.pool is not None:
            return self.pool[int(rng.integers(len(self.pool)))]
        if self.split == "train":
            return sample_ruleset(rng, preset, exclude=test_uids())
        tests = load_test_split(preset)
        return tests[int(rng.integers(len(tests)))]

    def make_dynamics(self, params: Mapping[str, Any], rng: np.random.Generator) -> Ruleset:
        unknown = sorted(set(params) - {"depth", "cosmetic"})
        if unknown or len(params) > 1:
            raise ValueError(f"XLand dynamics params take at most one of 'depth', 'cosmetic'; got {dict(params)!r}")
        if not params:
            return self._new_ruleset(self.preset, rng)
        if "depth" in params:
            depth = params["depth"]
            if isinstance(depth, bool) or depth not in PRESET_BY_DEPTH:
                raise ValueError(f"depth must be one of {sorted(PRESET_BY_DEPTH)}, got {depth!r}")
            if self.pool is not None:
                raise ValueError("depth params need procedural or test-split rulesets, not a pool")
            return self._new_ruleset(PRESET_BY_DEPTH[depth], rng)
        k = check_int("cosmetic", params["cosmetic"], minimum=0)
        if self._base_seed is None:
            raise RuntimeError("cosmetic dynamics need begin_lifetime() first")
        if self._base is None:
            self._base = self._new_ruleset(self.preset, np.random.default_rng(self._base_seed))
        if k == 0:
            return self._base
        recoloured = self._base.recolor(random_color_permutation(rng))
        if self.pool is None and self.split == "train":
            # a recolouring of a training ruleset may be a test ruleset: never serve it
            held_out = test_uids()
            while recoloured.uid in held_out:
                recoloured = self._base.recolor(random_color_permutation(rng))
        return recoloured

    def dynamics_id(self, dynamics: Ruleset) -> int:
        return dynamics.uid


class XLandWorld(XLandSource, Domain):
    """One XLand-MiniGrid-style world of :mod:`cicrl_bench.xland.engine`, ruleset = dynamics.

    Takes the options of :class:`XLandSource`; the world itself is made at the first
    :meth:`reset_world`.
    """

    _world: ScalarWorld | None = None
    _ruleset: Ruleset | None = None
    _tables: tuple[np.ndarray, ...] = ()

    # -- episodes ------------------------------------------------------------------------------
    def reset_world(self, dynamics: Ruleset, rng: np.random.Generator) -> np.ndarray:
        world = self._world
        if world is None:
            height, width = self.layout.height, self.layout.width
            world = self._world = ScalarWorld(height, width, self.view_size, self.max_episode_steps)
        grid, keys, direction = engine.draw_episode(self.layout, rng)
        if dynamics is not self._ruleset:  # rulesets are immutable: their tables can be kept
            self._tables = engine.stack_rulesets([dynamics])
        goals, rules, tiles, counts = self._tables
        world.load(engine.reset(grid[None], goals, rules, tiles, counts, keys[None], np.array([direction])))
        self._ruleset = dynamics
        return world.observe()

    def step_world(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        world = self._world
        if world is None:
            raise RuntimeError("step_world() before reset_world()")
        reward, done, success = world.step(int(action))
        return world.observe(), reward, done, success, {}

    # -- read-only accessors -------------------------------------------------------------------
    def _require_world(self) -> ScalarWorld:
        if self._world is None:
            raise RuntimeError("no world yet: reset_world() first")
        return self._world

    @property
    def ruleset(self) -> Ruleset | None:
        """The ruleset in force in the current inner episode."""
        return self._ruleset

    @property
    def grid(self) -> np.ndarray:
        """The current ``(H, W, 2)`` grid (a read-only view)."""
        return self._require_world().grid

    @property
    def agent_position(self) -> tuple[int, int]:
        return self._require_world().agent_position

    @property
    def agent_direction(self) -> int:
        """0 up, 1 right, 2 down, 3 left."""
        return self._require_world().agent_direction

    @property
    def pocket(self) -> tuple[int, int]:
        """The held ``(tile, colour)``; ``(0, 0)`` when empty-handed."""
        return self._require_world().pocket

    @property
    def step_count(self) -> int:
        """Steps taken in the current inner episode."""
        return self._require_world().step_count

    # -- rendering -----------------------------------------------------------------------------
    def render(self, mode: str) -> Any:
        world = self._require_world()
        if mode == "rgb_array":
            return render_rgb(world.grid, world.agent_position, world.agent_direction, self.view_size)
        if mode == "ansi":
            return render_ansi(world.grid, world.agent_position, world.agent_direction, world.pocket)
        raise ValueError(f"unknown render mode {mode!r}; valid modes: 'rgb_array', 'ansi'")
