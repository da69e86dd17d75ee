"""Natively batched XLand-NS: ``N`` lifetimes stepped together on one engine state.

:class:`XLandVectorEnv` gives, step for step (observations, rewards, terminations and infos),
exactly what gymnasium's ``SyncVectorEnv`` over ``N`` :class:`~cicrl_bench.xland.env.XLandEnv`
gives with the same seeds (``reset(seed=s)`` seeds lifetime ``i`` with ``s + i``) and the same
autoreset mode. It shares the lifetime protocol of the single env (:mod:`cicrl_bench.lifetime`:
options, spaces, plans, the switch rule, info entries) in its batched form
(:class:`~cicrl_bench.lifetime.LifetimeBatch`) and needs only an
:class:`~cicrl_bench.xland.world.XLandSource` for its rulesets, no single-world env.

The world step is one batched engine call; only worlds whose inner episode or lifetime ends this
step are visited one by one, to draw their next layout and ruleset from their own generators.
Every world's ruleset is kept as rows of padded engine tables, rewritten only when its ruleset
changes, so that restarting a batch of episodes is a few array operations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._checks import check_int, is_int, show
from ..lifetime import LifetimeBatch, LifetimeEnv, LifetimePlan, LifetimeProtocol, check_render_mode, no_action
from ..options import OptionGroups
from . import engine
from .constants import GOAL_LEN, NUM_ACTIONS, RULE_LEN
from .env import XLandEnv
from .render import render_ansi, render_rgb
from .ruleset import Ruleset
from .world import XLandSource

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)

_OPTIONS = OptionGroups("XLandVectorEnv", LifetimeEnv.__init__, XLandSource.__init__)


class XLandVectorEnv(VectorEnv):
    """``num_envs`` XLand-NS lifetimes in one batched engine.

    ## Description
    The vectorised form of :class:`~cicrl_bench.xland.env.XLandEnv`: the same lifetimes, spaces,
    rewards and infos (see its docstring), batched as gymnasium's vector envs batch them.

    ## Action Space
    ``MultiDiscrete([6] * num_envs)``; ``single_action_space`` is ``XLandEnv``'s ``Discrete(6)``.

    ## Observation Space
    ``XLandEnv``'s ``Dict`` with every entry batched along a first axis of ``num_envs``; infos are
    arrays of ``num_envs`` values, each with its ``_key`` mask.

    ## Arguments
    ``num_envs`` (1), ``autoreset_mode`` (an ``AutoresetMode`` or its value: ``"NextStep"``,
    gymnasium's default, or ``"SameStep"``), and every option of ``XLandEnv``. The modes are
    honoured as gymnasium defines them: with next-step, the ``step`` after a lifetime ends resets
    that lifetime (its action is ignored; reward 0, ``terminated`` False, the reset info); with
    same-step, the ending step already returns the new lifetime's first observation and info, and
    the last ones go to ``info["final_obs"]`` / ``info["final_info"]``. Actions are an int array of
    shape ``(num_envs,)`` (``TypeError`` for other dtypes, ``ValueError`` for other shapes or
    values outside 0..5).

    ```python
    import gymnasium as gym
    import cicrl_bench  # registers the IDs

    envs = gym.make_vec("CICRL/XLand-NS-v0", num_envs=1024, episodes=25)
    obs, infos = envs.reset(seed=0)  # lifetime i is seeded with 0 + i
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    ```

    ## Version History
    * v0: the initial release.
    """

    @_OPTIONS.signature
    def __init__(self, num_envs: int = 1, *, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **options):
        n = check_int("num_envs", num_envs, minimum=1)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            valid = ", ".join(m.value for m in AUTORESET_MODES)
            raise ValueError(f"autoreset_mode must be one of {valid}, got {show(autoreset_mode)}")
        lifetime, world = _OPTIONS.split(options)
        render_mode = check_render_mode(lifetime.pop("render_mode"), XLandEnv.metadata["render_modes"])
        source = XLandSource(**world)
        self.protocol = LifetimeProtocol(source, **lifetime)
        self.num_envs = n
        self.autoreset_mode = mode
        self.metadata = {**XLandEnv.metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.episodes = self.protocol.episodes
        self.schedule = self.protocol.schedule
        self.notify = self.protocol.notify
        self.single_observation_space = self.protocol.observation_space
        self.single_action_space = self.protocol.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.layout = source.layout
        self.view_size = source.view_size
        self.max_episode_steps = source.max_episode_steps
        self._offsets = engine.view_offsets(self.view_size)
        self._no_action = int(no_action(self.single_action_space))

        self._batch = LifetimeBatch(self.protocol, n)
        self._np_randoms: list[np.random.Generator | None] = [None] * n
        self._rulesets: list[Ruleset | None] = [None] * n
        self._tables = _RulesetTables(n)
        self._state: engine.XLandState | None = None
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = np.zeros(n, dtype=bool)
        self._last_obs: dict[str, np.ndarray] | None = None

    # -- accessors for analysis, oracles and tests -------------------------------------------
    @property
    def state(self) -> engine.XLandState:
        """The batched engine state (hidden from the agents)."""
        if self._state is None:
            raise RuntimeError("no lifetimes yet: call reset() first")
        return self._state

    @property
    def rulesets(self) -> tuple[Ruleset | None, ...]:
        """The ruleset in force in every world."""
        return tuple(self._rulesets)

    @property
    def plans(self) -> tuple[LifetimePlan | None, ...]:
        """Every lifetime's plan (its phases and the dynamics made so far)."""
        return tuple(None if lifetime is None else lifetime.plan for lifetime in self._batch.lifetimes)

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        n = self.num_envs
        seeds = self._seeds(seed)
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            if not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({n},), got {show(mask)}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one environment")
        if self._state is None and not mask.all():
            raise ValueError(f"the first reset() must start all {n} lifetimes: options['reset_mask'] selects some")
        index = np.flatnonzero(mask)
        for i in index:
            if seeds[i] is not None or self._np_randoms[i] is None:
                self._np_randoms[i] = seeding.np_random(seeds[i])[0]
        self._begin_lifetimes(index)
        self._autoreset[index] = False
        obs = self._observations(
            np.full(n, self._no_action, dtype=np.int64), np.zeros(n, dtype=np.float32), np.ones(n, dtype=np.int64)
        )
        if self._last_obs is not None and not mask.all():  # worlds left alone keep their last observation
            for key, value in obs.items():
                value[~mask] = self._last_obs[key][~mask]
        self._last_obs = obs
        values = self._batch.step_infos(np.zeros(n, dtype=bool))
        infos: dict[str, np.ndarray] = {}
        for key, value in values.items():
            infos[key], infos[f"_{key}"] = np.where(mask, value, 0).astype(value.dtype), mask.copy()
        return {key: value.copy() for key, value in obs.items()}, infos

    def step(self, actions):
        if not self._started.all():
            raise RuntimeError("some lifetimes never started: call reset() first")
        n = self.num_envs
        batch = self._batch
        auto = self._autoreset.copy()
        live = ~auto
        actions = np.where(live, self._check_actions(actions, live), 0).astype(np.int64)

        reward32, done, success = engine.step(self.state, actions, self.max_episode_steps)
        rewards = np.where(live, reward32.astype(np.float64), 0.0)
        batch.record(rewards, live)
        ended = done & live

        infos: dict[str, Any] = {}
        base = batch.step_infos(ended.copy())
        end_values = batch.end_infos(ended, success) if ended.any() else None
        terminated = ended & batch.last()
        next_episode = np.flatnonzero(ended & ~terminated)
        if len(next_episode):
            self._start_episodes(next_episode, batch.advance(next_episode))
        episode_start = np.zeros(n, dtype=np.int64)
        episode_start[next_episode] = 1

        prev_action, prev_reward = actions.copy(), rewards.astype(np.float32)
        final = None
        if self.autoreset_mode == AutoresetMode.SAME_STEP and terminated.any():
            final = np.flatnonzero(terminated)
            last_obs = self._observations(prev_action, prev_reward, episode_start)
            infos["final_obs"], infos["_final_obs"] = self._final_obs(last_obs, final)
            infos["final_info"], infos["_final_info"] = self._final_info(base, end_values, final)
            restart = final
        else:
            restart = np.flatnonzero(auto)
        if len(restart):
            self._begin_lifetimes(restart)
            prev_action[restart] = self._no_action
            prev_reward[restart] = 0.0
            episode_start[restart] = 1
            fresh = batch.step_infos(np.zeros(n, dtype=bool))  # a reset's info
            for key, value in base.items():
                value[restart] = fresh[key][restart]
            if end_values is not None and final is not None:
                for value in end_values.values():
                    value[final] = 0
        every = np.ones(n, dtype=bool)
        for key, value in base.items():
            infos[key], infos[f"_{key}"] = value, every.copy()
        if end_values is not None:
            end_mask = ended.copy() if final is None else ended & ~terminated
            if end_mask.any():
                for key, value in end_values.items():
                    infos[key], infos[f"_{key}"] = value, end_mask.copy()

        obs = self._observations(prev_action, prev_reward, episode_start)
        self._last_obs = obs
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        self._autoreset = terminated.copy() if next_step else np.zeros(n, dtype=bool)
        return {key: value.copy() for key, value in obs.items()}, rewards, terminated, np.zeros(n, dtype=bool), infos

    def render(self) -> tuple | None:
        if self.render_mode is None:
            return None
        state = self.state
        return tuple(self._render_one(i, state) for i in range(self.num_envs))

    # -- internals -----------------------------------------------------------------------------
    def _seeds(self, seed: Any) -> list[int | None]:
        """One seed (or None) per world: ``seed + i``, the list given, or all None."""
        n = self.num_envs
        if seed is None:
            return [None] * n
        if is_int(seed):
            first = check_int("seed", seed, minimum=0)
            return [first + i for i in range(n)]
        if isinstance(seed, (str, bytes)) or not hasattr(seed, "__len__"):
            raise TypeError(f"seed must be None, an int or a list of {n} ints or None, got {show(seed)}")
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed must be None, an int or a list of {n} ints or None, got {len(seeds)} entries")
        return [None if s is None else check_int(f"seed[{i}]", s, minimum=0) for i, s in enumerate(seeds)]

    def _check_actions(self, actions: Any, live: np.ndarray) -> np.ndarray:
        """``actions`` as an int array of shape ``(num_envs,)``, within the action space in the worlds ``live``."""
        n = self.num_envs
        arr = np.asarray(actions)
        if arr.dtype.kind not in "iu":
            raise TypeError(f"actions must be {n} integer actions of {self.single_action_space}, got {show(actions)}")
        if arr.shape != (n,):
            raise ValueError(
                f"actions must be {n} integer actions of {self.single_action_space}, got shape {arr.shape}"
            )
        bad = live & ((arr < 0) | (arr >= NUM_ACTIONS))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"action {arr[i]!r} of env {i} is outside the action space {self.single_action_space}")
        return arr

    def _render_one(self, i: int, state: engine.XLandState):
        pos = (int(state.agent_pos[i, 0]), int(state.agent_pos[i, 1]))
        direction = int(state.agent_dir[i])
        if self.render_mode == "rgb_array":
            return render_rgb(state.grid[i], pos, direction, self.view_size)
        return render_ansi(state.grid[i], pos, direction, (int(state.pocket[i, 0]), int(state.pocket[i, 1])))

    def _begin_lifetimes(self, index: np.ndarray) -> None:
        """Start new lifetimes in worlds ``index`` (as ``LifetimeEnv.reset`` does after seeding)."""
        rulesets = self._batch.begin(index, self._np_randoms)
        self._start_episodes(index, rulesets)
        self._started[index] = True

    def _start_episodes(self, index: np.ndarray, rulesets: list[Ruleset]) -> None:
        """Start an inner episode under ``rulesets`` in worlds ``index``: tables and layouts."""
        height, width = self.layout.height, self.layout.width
        grids = np.empty((len(index), height, width, 2), dtype=np.uint8)
        keys = np.empty((len(index), height * width))
        directions = np.empty(len(index), dtype=np.int64)
        for j, (i, ruleset) in enumerate(zip(index.tolist(), rulesets)):
            if ruleset is not self._rulesets[i]:
                self._rulesets[i] = ruleset
                self._tables.put(i, ruleset)
            grids[j], keys[j], directions[j] = engine.draw_episode(self.layout, self._batch.lifetime(i).world_rng)
        fresh = engine.reset(grids, *self._tables.take(index), keys, directions)
        if self._state is None or len(index) == self.num_envs:
            self._state = fresh
        else:
            self._state.assign(index, fresh)

    def _observations(self, prev_action: np.ndarray, prev_reward: np.ndarray, episode_start: np.ndarray) -> dict:
        switch = self._batch.switch.astype(np.int64) if self.notify == "flag" else None
        return self.protocol.observation(
            engine.observe(self.state, self._offsets),
            prev_action.astype(np.int64),
            prev_reward.astype(np.float32).reshape(-1, 1),
            episode_start.astype(np.int64),
            switch,
        )

    def _final_obs(self, last_obs: dict, final: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``final_obs`` as gymnasium's same-step autoreset gives it: one single-env dict per world."""
        out = np.full(self.num_envs, None, dtype=object)
        for i in final:
            out[i] = {key: value[i].copy() if value.ndim > 1 else value[i] for key, value in last_obs.items()}
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[final] = True
        return out, mask

    def _final_info(self, base: dict, end_values: dict | None, final: np.ndarray) -> tuple[dict, np.ndarray]:
        """``final_info``: the last step's infos of the worlds ``final``, batched and masked."""
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[final] = True
        info: dict[str, np.ndarray] = {}
        for values in (base, end_values or {}):
            for key, value in values.items():
                info[key], info[f"_{key}"] = np.where(mask, value, 0).astype(value.dtype), mask.copy()
        return info, mask


class _RulesetTables:
    """Every world's ruleset as padded engine tables, rewritten only when its ruleset changes."""

    def __init__(self, num_envs: int):
        self.goals = np.zeros((num_envs, GOAL_LEN), dtype=np.uint8)
        self.rules = np.zeros((num_envs, 1, RULE_LEN), dtype=np.uint8)
        self.tiles = np.zeros((num_envs, 1, 2), dtype=np.uint8)
        self.counts = np.zeros(num_envs, dtype=np.int64)

    def put(self, i: int, ruleset: Ruleset) -> None:
        """Make world ``i``'s tables those of ``ruleset`` (widening the tables if it needs more)."""
        goal, rules, tiles, counts = engine.stack_rulesets([ruleset])
        if rules.shape[1] > self.rules.shape[1]:
            self.rules = _widen(self.rules, rules.shape[1])
        if tiles.shape[1] > self.tiles.shape[1]:
            self.tiles = _widen(self.tiles, tiles.shape[1])
        self.goals[i] = goal[0]
        self.rules[i] = 0
        self.rules[i, : rules.shape[1]] = rules[0]
        self.tiles[i] = 0
        self.tiles[i, : tiles.shape[1]] = tiles[0]
        self.counts[i] = counts[0]

    def take(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(goals, rules, tiles, tile counts)`` of worlds ``index``, as :func:`engine.reset` takes them."""
        return self.goals[index], self.rules[index], self.tiles[index], self.counts[index]


def _widen(table: np.ndarray, size: int) -> np.ndarray:
    """``table`` with axis 1 zero-padded to ``size``."""
    wider = np.zeros((table.shape[0], size, *table.shape[2:]), dtype=table.dtype)
    wider[:, : table.shape[1]] = table
    return wider
