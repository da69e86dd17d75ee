"""The lifetime protocol: one gymnasium episode is a lifetime of many inner episodes.

An inner episode ending (goal, failure or its step limit) resets the *world* but not the lifetime,
so an agent's memory carries across it. The schedule decides which dynamics are in force in each
inner episode; the agent is never told (unless ``notify="flag"``).

Termination: the step that ends the last inner episode returns ``terminated=True``; ``truncated``
is always False. The lifetime has a fixed number of inner episodes and nothing follows it, so its
end is a true terminal state (no value to bootstrap), even when the last inner episode ran out of
steps.

Observation (``Dict``):

* ``"obs"``: the domain observation;
* ``"prev_action"``: the previous action (kept across inner-episode boundaries; at the lifetime's
  first step it is the "no action" value: ``n`` for ``Discrete(n)`` actions, zeros for boxes);
* ``"prev_reward"``: the previous reward, shape ``(1,)`` float32 (0 at the lifetime's first step);
* ``"episode_start"``: 1 on the first step of every inner episode, else 0;
* ``"switch"`` (only with ``notify="flag"``): 1 throughout the first inner episode after a change.

``info`` on every step (and at reset): ``episode_index`` (inner episode the step belonged to),
``episode_step`` (steps taken in it so far), ``dynamics_id`` (stable int naming the dynamics),
``switch`` (True throughout the first inner episode after a change, never in episode 0) and
``episode_done``; on the step that ends an inner episode also ``episode_return``,
``episode_length`` and ``episode_success``. From these a third-party loop can build the return
matrix ``R[D, E]`` and dynamics matrix ``M[D, E]`` that :mod:`cicrl_bench.metrics` scores.

Seeding: ``reset(seed=s)`` seeds gymnasium's ``np_random``; each lifetime draws a 63-bit lifetime
seed from it and splits it (:func:`lifetime_streams`) into independent streams for the schedule,
the dynamics and the world, so a lifetime is a pure function of its seed.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .domain import Domain
from .schedules import Phase, Schedule, make_schedule

NOTIFY_MODES = ("hidden", "flag")

#: How often a new phase may redraw dynamics that collide with another phase's dynamics.
MAX_DYNAMICS_DRAWS = 16


def lifetime_streams(np_random: np.random.Generator) -> tuple[np.random.Generator, ...]:
    """Draw a lifetime seed from ``np_random``; return (schedule, dynamics, world) generators."""
    lifetime_seed = int(np_random.integers(0, 2**63))
    children = np.random.SeedSequence(lifetime_seed).spawn(3)
    return tuple(np.random.default_rng(child) for child in children)


def no_action(action_space: spaces.Space) -> Any:
    """The ``prev_action`` value shown before the first action of a lifetime."""
    if isinstance(action_space, spaces.Discrete):
        return np.int64(action_space.start + action_space.n)
    if isinstance(action_space, spaces.Box):
        return np.zeros(action_space.shape, dtype=action_space.dtype)
    raise TypeError(f"unsupported action space {action_space}")


def prev_action_space(action_space: spaces.Space) -> spaces.Space:
    """The space of ``prev_action``: the action space plus the "no action" value."""
    if isinstance(action_space, spaces.Discrete):
        return spaces.Discrete(action_space.n + 1, start=action_space.start)
    if isinstance(action_space, spaces.Box):
        low = np.minimum(action_space.low, 0)
        high = np.maximum(action_space.high, 0)
        return spaces.Box(low, high, dtype=action_space.dtype)
    raise TypeError(f"unsupported action space {action_space}")


class LifetimePlan:
    """The dynamics of one lifetime: the schedule's phases resolved into domain dynamics."""

    def __init__(self, domain: Domain, phases: list[Phase], rng: np.random.Generator):
        self.phases = phases
        self._domain = domain
        self._rng = rng
        self._made: dict[tuple[int, tuple], Any] = {}
        self._key_ids: dict[int, int] = {}

    def dynamics(self, episode: int) -> tuple[Any, int]:
        """Dynamics and dynamics id in force in inner episode ``episode`` (made on first use)."""
        phase = self.phases[episode]
        slot = (phase.key, phase.params)
        if slot not in self._made:
            self._made[slot] = self._make(phase)
        dynamics = self._made[slot]
        return dynamics, self._key_ids[phase.key]

    def _make(self, phase: Phase) -> Any:
        params = phase.params_dict()
        taken = {i for k, i in self._key_ids.items() if k != phase.key}
        for _ in range(MAX_DYNAMICS_DRAWS):
            dynamics = self._domain.make_dynamics(params, self._rng)
            dyn_id = self._domain.dynamics_id(dynamics)
            if dyn_id not in taken:
                break
        known = self._key_ids.setdefault(phase.key, dyn_id)
        if known != dyn_id:
            raise RuntimeError(
                f"{type(self._domain).__name__}.dynamics_id changed within schedule key {phase.key} "
                f"({known} then {dyn_id}); a key's dynamics must keep one id"
            )
        return dynamics


class LifetimeEnv(gym.Env):
    """A lifetime of ``episodes`` inner episodes of ``domain`` whose dynamics follow ``schedule``.

    Domain environments subclass this with their own constructor and docstring; see the module
    docstring for spaces, infos and termination.
    """

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 4}

    def __init__(
        self,
        domain: Domain,
        *,
        episodes: int = 25,
        schedule: Schedule | str = "random",
        notify: str = "hidden",
        render_mode: str | None = None,
    ):
        if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
            raise ValueError(f"episodes must be a positive int, got {episodes!r}")
        if notify not in NOTIFY_MODES:
            raise ValueError(f"notify must be one of {NOTIFY_MODES}, got {notify!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.domain = domain
        self.episodes = int(episodes)
        self.schedule = make_schedule(schedule)
        self.notify = notify
        self.render_mode = render_mode

        self.action_space = domain.action_space
        low, high = domain.reward_range
        obs_spaces = {
            "obs": domain.observation_space,
            "prev_action": prev_action_space(domain.action_space),
            "prev_reward": spaces.Box(np.float32(low), np.float32(high), shape=(1,), dtype=np.float32),
            "episode_start": spaces.Discrete(2),
        }
        if notify == "flag":
            obs_spaces["switch"] = spaces.Discrete(2)
        self.observation_space = spaces.Dict(obs_spaces)
        self._check_action = _action_checker(domain.action_space)
        self._plan: LifetimePlan | None = None
        self._dynamics: Any = None
        self._episode = 0
        self._done = True

    # -- accessors for analysis, oracles and tests -------------------------------------------
    @property
    def plan(self) -> LifetimePlan:
        """The current lifetime's plan (its phases and the dynamics made so far)."""
        if self._plan is None:
            raise RuntimeError("no lifetime yet: call reset() first")
        return self._plan

    @property
    def dynamics(self) -> Any:
        """The dynamics in force in the current inner episode (hidden from the agent)."""
        return self._dynamics

    @property
    def episode_index(self) -> int:
        return self._episode

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        schedule_rng, dynamics_rng, self._world_rng = lifetime_streams(self.np_random)
        self.domain.begin_lifetime(dynamics_rng)
        self._plan = LifetimePlan(self.domain, self.schedule.plan(self.episodes, schedule_rng), dynamics_rng)
        self._episode = 0
        self._prev_id: int | None = None
        domain_obs = self._start_episode()
        self._done = False
        obs = self._observation(domain_obs, no_action(self.action_space), 0.0, 1)
        info = {
            "episode_index": 0,
            "episode_step": 0,
            "dynamics_id": self._dynamics_id,
            "switch": False,
            "episode_done": False,
        }
        return obs, info

    def step(self, action):
        if self._done:
            raise RuntimeError("the lifetime is over (or never started): call reset() first")
        action = self._check_action(action)
        domain_obs, reward, done, success, extra = self.domain.step_world(action)
        reward = float(reward)
        self._ep_return += reward
        self._ep_step += 1
        info = {
            "episode_index": self._episode,
            "episode_step": self._ep_step,
            "dynamics_id": self._dynamics_id,
            "switch": self._switch,
            "episode_done": False,
        }
        if extra:
            info.update(extra)
        episode_start = 0
        terminated = False
        if done or self._ep_step >= self.domain.max_episode_steps:
            info["episode_done"] = True
            info["episode_return"] = self._ep_return
            info["episode_length"] = self._ep_step
            info["episode_success"] = bool(success)
            if self._episode + 1 == self.episodes:
                terminated = True
                self._done = True
            else:
                self._episode += 1
                domain_obs = self._start_episode()
                episode_start = 1
        obs = self._observation(domain_obs, action, reward, episode_start)
        return obs, reward, terminated, False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make()")
            return None
        return self.domain.render(self.render_mode)

    def close(self):
        self.domain.close()

    # -- internals -----------------------------------------------------------------------------
    def _start_episode(self):
        self._dynamics, self._dynamics_id = self._plan.dynamics(self._episode)
        self._switch = self._prev_id is not None and self._dynamics_id != self._prev_id
        self._prev_id = self._dynamics_id
        self._ep_return = 0.0
        self._ep_step = 0
        return self.domain.reset_world(self._dynamics, self._world_rng)

    def _observation(self, domain_obs, prev_action, prev_reward, episode_start):
        obs = {
            "obs": domain_obs,
            "prev_action": prev_action,
            "prev_reward": np.array([prev_reward], dtype=np.float32),
            "episode_start": episode_start,
        }
        if self.notify == "flag":
            obs["switch"] = int(self._switch)
        return obs


def _action_checker(space: spaces.Space):
    """A fast validator for actions of ``space``: returns the action or raises ValueError."""
    if isinstance(space, spaces.Discrete):
        low, high = int(space.start), int(space.start + space.n)

        def check(action):
            if type(action) is not int:  # the common case skips the type inspection below
                if isinstance(action, np.ndarray) and action.ndim == 0:
                    action = action.item()
                if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
                    raise ValueError(f"action {action!r} is not an integer action of {space}")
            if not low <= action < high:
                raise ValueError(f"action {action!r} is outside the action space {space}")
            return np.int64(action)

        return check
    if isinstance(space, spaces.Box):
        shape, dtype = space.shape, space.dtype
        bounds = list(zip(space.low.ravel().tolist(), space.high.ravel().tolist()))

        def check(action):
            arr = np.array(action, dtype=dtype)
            if arr.shape != shape:
                raise ValueError(f"action shape {arr.shape} does not match the action space {space}")
            # Python comparisons beat numpy reductions on a handful of values; NaN fails both.
            if not all(lo <= v <= hi for (lo, hi), v in zip(bounds, arr.ravel().tolist())):
                raise ValueError(f"action {arr.tolist()} is outside the action space {space} (NaN included)")
            return arr

        return check
    raise TypeError(f"unsupported action space {space}")
