"""Natively batched XLand-NS: ``N`` lifetimes stepped together on one engine state.

:class:`XLandVectorEnv` gives, step for step (observations, rewards, terminations and infos),
exactly what gymnasium's ``SyncVectorEnv`` over ``N`` :class:`~cicrl_bench.xland.env.XLandEnv`
gives with the same seeds (``reset(seed=s)`` seeds lifetime ``i`` with ``s + i``) and the same
autoreset mode. The world step is one batched engine call; only worlds whose inner episode or
lifetime ends this step are visited one by one, to draw their next layout and ruleset from their
own generators. Every world's ruleset is kept as rows of padded engine tables, rewritten only
when its ruleset changes, so that restarting a batch of episodes is a few array operations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_empty_array

from ..lifetime import LifetimePlan, lifetime_streams
from ..schedules import Schedule
from . import engine
from .constants import GOAL_LEN, NUM_ACTIONS, RULE_LEN
from .env import XLandEnv
from .render import render_ansi, render_rgb
from .world import XLandWorld

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
_BASE_INFO_KEYS = ("episode_index", "episode_step", "dynamics_id", "switch", "episode_done")
_END_INFO_KEYS = ("episode_return", "episode_length", "episode_success")


class XLandVectorEnv(VectorEnv):
    """``num_envs`` XLand-NS lifetimes in one batched engine.

    Arguments are those of :class:`~cicrl_bench.xland.env.XLandEnv` plus ``num_envs`` and
    ``autoreset_mode`` (an ``AutoresetMode`` or its value: ``"NextStep"``, gymnasium's default, or
    ``"SameStep"``), honoured as gymnasium defines them: with next-step, the ``step`` after a
    lifetime ends resets that lifetime (its action is ignored; reward 0, ``terminated`` False, the reset info); with
    same-step, the ending step already returns the new lifetime's first observation and info,
    and the last ones go to ``info["final_obs"]`` / ``info["final_info"]``.
    """

    def __init__(
        self,
        num_envs: int = 1,
        *,
        episodes: int = 25,
        schedule: Schedule | str = "random",
        split: str = "train",
        preset: str = "small",
        layout: str = "R1",
        view_size: int = 5,
        max_steps: int | None = None,
        notify: str = "hidden",
        render_mode: str | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            valid = ", ".join(m.value for m in AUTORESET_MODES)
            raise ValueError(f"autoreset_mode must be one of {valid}, got {autoreset_mode!r}")
        world_kwargs = dict(preset=preset, split=split, layout=layout, view_size=view_size, max_steps=max_steps)
        # one single env validates every argument and defines the spaces exactly as XLandEnv does
        template = XLandEnv(
            episodes=episodes, schedule=schedule, notify=notify, render_mode=render_mode, **world_kwargs
        )
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**XLandEnv.metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.episodes = template.episodes
        self.schedule = template.schedule
        self.notify = notify
        self.single_observation_space = template.observation_space
        self.single_action_space = template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        self.worlds = [template.domain] + [XLandWorld(**world_kwargs) for _ in range(self.num_envs - 1)]
        world = self.worlds[0]
        self.layout = world.layout
        self.view_size = world.view_size
        self.max_episode_steps = world.max_episode_steps
        self._offsets = engine.view_offsets(view_size)

        n = self.num_envs
        self._np_randoms: list[np.random.Generator | None] = [None] * n
        self._world_rngs: list[np.random.Generator | None] = [None] * n
        self._plans: list[LifetimePlan | None] = [None] * n
        self._rulesets: list[Any] = [None] * n
        self._tables = _RulesetTables(n)
        self._state: engine.XLandState | None = None
        self._episode = np.zeros(n, dtype=np.int64)
        self._ep_step = np.zeros(n, dtype=np.int64)
        self._ep_return = np.zeros(n, dtype=np.float64)
        self._dyn_id = np.zeros(n, dtype=np.int64)
        self._switch = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = np.zeros(n, dtype=bool)
        self._last_obs: dict[str, np.ndarray] = create_empty_array(self.single_observation_space, n, fn=np.zeros)

    # -- accessors for analysis, oracles and tests -------------------------------------------
    @property
    def state(self) -> engine.XLandState:
        """The batched engine state (hidden from the agents)."""
        if self._state is None:
            raise RuntimeError("no lifetimes yet: call reset() first")
        return self._state

    @property
    def rulesets(self) -> tuple:
        """The ruleset in force in every world."""
        return tuple(self._rulesets)

    @property
    def plans(self) -> tuple[LifetimePlan | None, ...]:
        """Every lifetime's plan (its phases and the dynamics made so far)."""
        return tuple(self._plans)

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list must have num_envs={n} entries, got {len(seeds)}")
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            if not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({n},), got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one environment")
        index = np.flatnonzero(mask)
        for i in index:
            if seeds[i] is not None or self._np_randoms[i] is None:
                self._np_randoms[i] = seeding.np_random(seeds[i])[0]
        self._begin_lifetimes(index)
        self._autoreset[index] = False
        obs = self._observations(
            np.full(n, NUM_ACTIONS, dtype=np.int64), np.zeros(n, dtype=np.float32), np.ones(n, dtype=np.int64)
        )
        if not mask.all():  # worlds left alone keep their last observation
            for key, value in obs.items():
                value[~mask] = self._last_obs[key][~mask]
        self._last_obs = obs
        return {key: value.copy() for key, value in obs.items()}, self._base_infos(mask)

    def step(self, actions):
        if not self._started.all():
            raise RuntimeError("some lifetimes never started: call reset() first")
        n = self.num_envs
        actions = np.asarray(actions)
        if actions.shape != (n,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be {n} integer actions of {self.single_action_space}, got {actions!r}")
        auto = self._autoreset.copy()
        live = ~auto
        bad = live & ((actions < 0) | (actions >= NUM_ACTIONS))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"action {actions[i]!r} of env {i} is outside the action space {self.single_action_space}")
        actions = np.where(live, actions, 0).astype(np.int64)

        reward32, done, success = engine.step(self._state, actions, self.max_episode_steps)
        rewards = np.where(live, reward32.astype(np.float64), 0.0)
        self._ep_return[live] += rewards[live]
        self._ep_step[live] += 1
        ended = done & live

        infos: dict[str, Any] = {}
        base = {
            "episode_index": self._episode.copy(),
            "episode_step": self._ep_step.copy(),
            "dynamics_id": self._dyn_id.copy(),
            "switch": self._switch.copy(),
            "episode_done": ended.copy(),
        }
        end_values = None
        if ended.any():
            end_values = {
                "episode_return": np.where(ended, self._ep_return, 0.0),
                "episode_length": np.where(ended, self._ep_step, 0),
                "episode_success": success & ended,
            }
        terminated = ended & (self._episode + 1 == self.episodes)
        next_episode = np.flatnonzero(ended & ~terminated)
        if len(next_episode):
            self._episode[next_episode] += 1
            self._start_episodes(next_episode)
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
            prev_action[restart] = NUM_ACTIONS
            prev_reward[restart] = 0.0
            episode_start[restart] = 1
            base["episode_index"][restart] = 0
            base["episode_step"][restart] = 0
            base["dynamics_id"][restart] = self._dyn_id[restart]
            base["switch"][restart] = False
            base["episode_done"][restart] = False
            if end_values is not None and final is not None:
                for key in _END_INFO_KEYS:
                    end_values[key][final] = 0
        every = np.ones(n, dtype=bool)
        for key in _BASE_INFO_KEYS:
            infos[key], infos[f"_{key}"] = base[key], every.copy()
        if end_values is not None:
            end_mask = ended.copy() if final is None else ended & ~terminated
            if end_mask.any():
                for key in _END_INFO_KEYS:
                    infos[key], infos[f"_{key}"] = end_values[key], end_mask.copy()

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

    def close_extras(self, **kwargs: Any) -> None:
        for world in self.worlds:
            world.close()

    # -- internals -----------------------------------------------------------------------------
    def _render_one(self, i: int, state: engine.XLandState):
        pos = (int(state.agent_pos[i, 0]), int(state.agent_pos[i, 1]))
        direction = int(state.agent_dir[i])
        if self.render_mode == "rgb_array":
            return render_rgb(state.grid[i], pos, direction, self.view_size)
        return render_ansi(state.grid[i], pos, direction, (int(state.pocket[i, 0]), int(state.pocket[i, 1])))

    def _begin_lifetimes(self, index: np.ndarray) -> None:
        """Start new lifetimes in worlds ``index`` (as ``LifetimeEnv.reset`` does after seeding)."""
        for i in index:
            schedule_rng, dynamics_rng, self._world_rngs[i] = lifetime_streams(self._np_randoms[i])
            self.worlds[i].begin_lifetime(dynamics_rng)
            self._plans[i] = LifetimePlan(self.worlds[i], self.schedule.plan(self.episodes, schedule_rng), dynamics_rng)
        self._episode[index] = 0
        self._dyn_id[index] = -1  # no previous dynamics: the first episode is never a switch
        self._start_episodes(index)
        self._started[index] = True

    def _start_episodes(self, index: np.ndarray) -> None:
        """Start the current inner episode of worlds ``index``: dynamics, switch flag, layout."""
        height, width = self.layout.height, self.layout.width
        grids = np.empty((len(index), height, width, 2), dtype=np.uint8)
        keys = np.empty((len(index), height * width))
        directions = np.empty(len(index), dtype=np.int64)
        for j, i in enumerate(index.tolist()):
            ruleset, dyn_id = self._plans[i].dynamics(int(self._episode[i]))
            self._switch[i] = self._dyn_id[i] != -1 and dyn_id != self._dyn_id[i]
            self._dyn_id[i] = dyn_id
            if ruleset is not self._rulesets[i]:
                self._rulesets[i] = ruleset
                self._tables.put(i, ruleset)
            grids[j], keys[j], directions[j] = engine.draw_episode(self.layout, self._world_rngs[i])
        self._ep_return[index] = 0.0
        self._ep_step[index] = 0
        fresh = engine.reset(grids, *self._tables.take(index), keys, directions)
        if self._state is None or (len(index) == self.num_envs and np.array_equal(index, np.arange(self.num_envs))):
            self._state = fresh
        else:
            self._state.assign(index, fresh)

    def _observations(self, prev_action: np.ndarray, prev_reward: np.ndarray, episode_start: np.ndarray) -> dict:
        values = {
            "obs": engine.observe(self._state, self._offsets),
            "prev_action": prev_action.astype(np.int64),
            "prev_reward": prev_reward.astype(np.float32).reshape(-1, 1),
            "episode_start": episode_start.astype(np.int64),
        }
        if self.notify == "flag":
            values["switch"] = self._switch.astype(np.int64)
        return {key: values[key] for key in self.single_observation_space.spaces}

    def _base_infos(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The infos of a reset of worlds ``mask`` (keys and masks as gymnasium builds them)."""
        n = self.num_envs
        values = {
            "episode_index": np.zeros(n, dtype=np.int64),
            "episode_step": np.zeros(n, dtype=np.int64),
            "dynamics_id": np.where(mask, self._dyn_id, 0),
            "switch": np.zeros(n, dtype=bool),
            "episode_done": np.zeros(n, dtype=bool),
        }
        infos: dict[str, np.ndarray] = {}
        for key in _BASE_INFO_KEYS:
            infos[key], infos[f"_{key}"] = values[key], mask.copy()
        return infos

    def _final_obs(self, last_obs: dict, final: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``final_obs`` as gymnasium's same-step autoreset gives it: one single-env dict per world."""
        out = np.full(self.num_envs, None, dtype=object)
        for i in final:
            single = {
                "obs": last_obs["obs"][i],
                "prev_action": np.int64(last_obs["prev_action"][i]),
                "prev_reward": last_obs["prev_reward"][i].copy(),
                "episode_start": int(last_obs["episode_start"][i]),
            }
            if self.notify == "flag":
                single["switch"] = int(last_obs["switch"][i])
            out[i] = {key: single[key] for key in self.single_observation_space.spaces}
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[final] = True
        return out, mask

    def _final_info(self, base: dict, end_values: dict, final: np.ndarray) -> tuple[dict, np.ndarray]:
        """``final_info``: the last step's infos of the worlds ``final``, batched and masked."""
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[final] = True
        info: dict[str, np.ndarray] = {}
        for key in _BASE_INFO_KEYS:
            info[key], info[f"_{key}"] = np.where(mask, base[key], 0).astype(base[key].dtype), mask.copy()
        for key in _END_INFO_KEYS:
            values = end_values[key]
            info[key], info[f"_{key}"] = np.where(mask, values, 0).astype(values.dtype), mask.copy()
        return info, mask


class _RulesetTables:
    """Every world's ruleset as padded engine tables, rewritten only when its ruleset changes."""

    def __init__(self, num_envs: int):
        self.goals = np.zeros((num_envs, GOAL_LEN), dtype=np.uint8)
        self.rules = np.zeros((num_envs, 1, RULE_LEN), dtype=np.uint8)
        self.tiles = np.zeros((num_envs, 1, 2), dtype=np.uint8)
        self.counts = np.zeros(num_envs, dtype=np.int64)

    def put(self, i: int, ruleset: Any) -> None:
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
