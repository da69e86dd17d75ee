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
  first step it is the "no action" value: ``start + n`` for ``Discrete(n, start)`` actions, zeros
  for boxes);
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

New dynamics: every new schedule phase gets dynamics whose id differs from those of every other
phase of the lifetime; the source is asked up to :data:`MAX_DYNAMICS_DRAWS` times, then
:class:`DynamicsCollisionError` is raised. A domain with few distinct dynamics (a small pool, a
long ``dr`` lifetime on a finite test set) can therefore run out of them, and near its size may do
so by chance.

The pieces here are shared by :class:`LifetimeEnv` (one lifetime, plain Python values) and native
vector envs (:class:`LifetimeBatch`, arrays): :class:`LifetimeProtocol` (options, spaces, the
action check of :mod:`cicrl_bench.actions`, observation entries), :class:`Lifetime` (streams,
plan, dynamics and the switch rule), :func:`step_info` / :func:`end_info` (the info entries).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._checks import check_choice, check_int, show
from .actions import action_check
from .domain import Domain, DynamicsSource, World
from .schedules import MAX_EPISODES, Phase, Plan, Schedule, describe_params, make_schedule, schedules_for

NOTIFY_MODES = ("hidden", "flag")

#: How often a new phase may redraw dynamics that collide with another phase's dynamics.
MAX_DYNAMICS_DRAWS = 64


class DynamicsCollisionError(RuntimeError):
    """A new schedule phase got no dynamics distinct from the other phases' within the draw budget."""


def step_info(episode_index: Any, episode_step: Any, dynamics_id: Any, switch: Any, episode_done: Any) -> dict:
    """The info entries of every step and reset (one value each in a single env, arrays in a vector env)."""
    return {
        "episode_index": episode_index,
        "episode_step": episode_step,
        "dynamics_id": dynamics_id,
        "switch": switch,
        "episode_done": episode_done,
    }


def end_info(episode_return: Any, episode_length: Any, episode_success: Any) -> dict[str, Any]:
    """The info entries added on the step that ends an inner episode."""
    return {"episode_return": episode_return, "episode_length": episode_length, "episode_success": episode_success}


STEP_INFO_KEYS: tuple[str, ...] = tuple(step_info(0, 0, 0, False, False))
END_INFO_KEYS: tuple[str, ...] = tuple(end_info(0.0, 0, False))


def lifetime_streams(np_random: np.random.Generator) -> tuple[np.random.Generator, ...]:
    """Draw a lifetime seed from ``np_random``; return (schedule, dynamics, world) generators."""
    lifetime_seed = int(np_random.integers(0, 2**63))
    children = np.random.SeedSequence(lifetime_seed).spawn(3)
    return tuple(np.random.default_rng(child) for child in children)


def no_action(action_space: spaces.Space) -> Any:
    """The ``prev_action`` value shown before the first action of a lifetime (a new object each call)."""
    if isinstance(action_space, spaces.Discrete):
        return np.int64(action_space.start + action_space.n)
    if isinstance(action_space, spaces.Box):
        return np.zeros(action_space.shape, dtype=action_space.dtype)
    raise TypeError(f"action_space must be Discrete or Box, got {show(action_space)}")


def prev_action_space(action_space: spaces.Space) -> spaces.Space:
    """The space of ``prev_action``: the action space plus the "no action" value."""
    if isinstance(action_space, spaces.Discrete):
        return spaces.Discrete(int(action_space.n) + 1, start=int(action_space.start))
    if isinstance(action_space, spaces.Box):
        low = np.minimum(action_space.low, 0)
        high = np.maximum(action_space.high, 0)
        return spaces.Box(low, high, dtype=action_space.dtype)
    raise TypeError(f"action_space must be Discrete or Box, got {show(action_space)}")


def check_render_mode(render_mode: Any, render_modes: Sequence[str]) -> str | None:
    """``render_mode`` itself if it is None or one of ``render_modes``."""
    return None if render_mode is None else check_choice("render_mode", render_mode, tuple(render_modes))


def check_schedule_fits(schedule: Schedule, source: DynamicsSource, given: Schedule | str) -> None:
    """``ValueError`` unless ``source`` makes dynamics for every kind of phase ``schedule`` has."""
    missing = schedule.phase_params - source.phase_params
    if missing:
        name = type(source).__name__
        raise ValueError(
            f"schedule {show(given)} does not fit {name}: its phases ask for dynamics with params "
            f"{describe_params(missing)}, {name} makes them with params {describe_params(source.phase_params)}; "
            f"schedules that fit: {', '.join(schedules_for(source.phase_params))}"
        )


class LifetimePlan:
    """The dynamics of one lifetime: its schedule's phases resolved into dynamics, each made on first use."""

    def __init__(self, source: DynamicsSource, schedule: Schedule, phases: Plan, rng: np.random.Generator):
        self.phases = phases
        self._source = source
        self._schedule = schedule
        self._rng = rng
        self._made: dict[tuple[int, tuple], Any] = {}
        self._key_ids: dict[int, int] = {}
        self._id_keys: dict[int, int] = {}

    def dynamics(self, episode: int) -> tuple[Any, int]:
        """Dynamics and dynamics id in force in inner episode ``episode`` (made on first use)."""
        phase = self.phases[episode]
        slot = (phase.key, phase.params)
        if slot not in self._made:
            self._made[slot] = self._make(phase, episode)
        return self._made[slot], self._key_ids[phase.key]

    def _make(self, phase: Phase, episode: int) -> Any:
        params = phase.params_dict()
        for _ in range(MAX_DYNAMICS_DRAWS):
            dynamics = self._source.make_dynamics(params, self._rng)
            dyn_id = self._source.dynamics_id(dynamics)
            if self._id_keys.setdefault(dyn_id, phase.key) == phase.key:
                break
        else:
            name = type(self._source).__name__
            raise DynamicsCollisionError(
                f"{name} gave phase {phase.key} (episode {episode}) of schedule {self._schedule!r} dynamics already "
                f"in force in another phase of this lifetime, {MAX_DYNAMICS_DRAWS} draws in a row, although every "
                f"phase is promised new dynamics: {name} has too few distinct dynamics for this lifetime. Use fewer "
                "episodes, a schedule with fewer phases (e.g. 'ab_loop' for two alternating dynamics) or a domain "
                "with more dynamics (e.g. a larger pool)."
            )
        known = self._key_ids.setdefault(phase.key, dyn_id)
        if known != dyn_id:
            raise RuntimeError(
                f"{type(self._source).__name__}.dynamics_id changed within schedule key {phase.key} "
                f"({known} then {dyn_id}); a key's dynamics must keep one id"
            )
        return dynamics


class Lifetime:
    """One lifetime: its random streams, its plan, and the inner episode it is in.

    The switch rule lives here: an inner episode is a *switch* when its dynamics id differs from
    the previous inner episode's; episode 0 never is.
    """

    __slots__ = ("dynamics", "dynamics_id", "episode", "plan", "switch", "world_rng")

    def __init__(self, source: DynamicsSource, schedule: Schedule, episodes: int, np_random: np.random.Generator):
        schedule_rng, dynamics_rng, self.world_rng = lifetime_streams(np_random)
        source.begin_lifetime(dynamics_rng)
        self.plan = LifetimePlan(source, schedule, schedule.plan(episodes, schedule_rng), dynamics_rng)
        self.episode = -1
        self.dynamics: Any = None
        self.dynamics_id = -1
        self.switch = False

    @property
    def last(self) -> bool:
        """Whether the current inner episode is the lifetime's last."""
        return self.episode + 1 == len(self.plan.phases)

    def next_episode(self) -> Any:
        """Enter the next inner episode and return its dynamics."""
        if self.last:
            raise RuntimeError(f"the lifetime's {len(self.plan.phases)} inner episodes are over")
        self.episode += 1
        dynamics, dyn_id = self.plan.dynamics(self.episode)
        self.switch = self.episode > 0 and dyn_id != self.dynamics_id
        self.dynamics, self.dynamics_id = dynamics, dyn_id
        return dynamics


class LifetimeProtocol:
    """What every lifetime of one env shares: the dynamics source, the number of inner episodes, the
    schedule and the notification mode (validated here, once), the observation space with its
    in-context entries, and the action check."""

    def __init__(self, source: DynamicsSource, *, episodes: int, schedule: Schedule | str, notify: str):
        if not isinstance(source, DynamicsSource):
            raise TypeError(f"source must be a DynamicsSource, got {show(source)}")
        self.source = source
        self.episodes = check_int("episodes", episodes, minimum=1, maximum=MAX_EPISODES)
        self.schedule = make_schedule(schedule)
        check_schedule_fits(self.schedule, source, schedule)
        self.notify = check_choice("notify", notify, NOTIFY_MODES)
        self.action_space = source.action_space
        self.check_action = action_check(source.action_space).check
        low, high = source.reward_range
        entries = {
            "obs": source.observation_space,
            "prev_action": prev_action_space(source.action_space),
            "prev_reward": spaces.Box(np.float32(low), np.float32(high), shape=(1,), dtype=np.float32),
            "episode_start": spaces.Discrete(2),
        }
        if self.notify == "flag":
            entries["switch"] = spaces.Discrete(2)
        self.observation_space = spaces.Dict(entries)

    def begin(self, np_random: np.random.Generator, source: DynamicsSource | None = None) -> Lifetime:
        """A new lifetime seeded from ``np_random``, its dynamics made by ``source`` (default: the protocol's)."""
        return Lifetime(self.source if source is None else source, self.schedule, self.episodes, np_random)

    def observation(self, domain_obs: Any, prev_action: Any, prev_reward: Any, episode_start: Any, switch: Any) -> dict:
        """The observation entries (``prev_reward`` already shaped; ``switch`` shown only with ``notify="flag"``)."""
        if self.notify == "flag":
            return {
                "obs": domain_obs,
                "prev_action": prev_action,
                "prev_reward": prev_reward,
                "episode_start": episode_start,
                "switch": switch,
            }
        return {
            "obs": domain_obs,
            "prev_action": prev_action,
            "prev_reward": prev_reward,
            "episode_start": episode_start,
        }


class LifetimeEnv(gym.Env):
    """A lifetime of ``episodes`` inner episodes of ``domain`` whose dynamics follow ``schedule``.

    Domain environments subclass this with their own docstring and options; see the module
    docstring for spaces, infos and termination. ``notify`` is ``"hidden"`` (default, as in the
    CICRL paper) or ``"flag"`` (an observation entry marks the first inner episode after a change).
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
        if not isinstance(domain, World):
            raise TypeError(f"domain must be a Domain (a DynamicsSource and a World), got {show(domain)}")
        self.protocol = LifetimeProtocol(domain, episodes=episodes, schedule=schedule, notify=notify)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.domain = domain
        self.episodes = self.protocol.episodes
        self.schedule = self.protocol.schedule
        self.notify = self.protocol.notify
        self.action_space = self.protocol.action_space
        self.observation_space = self.protocol.observation_space
        self._check_action = self.protocol.check_action
        self._observation = self.protocol.observation
        self._max_steps = domain.max_episode_steps
        self._lifetime: Lifetime | None = None
        self._done = True
        self._ep_return = 0.0
        self._ep_step = 0
        self._switch_obs = 0
        self._info: dict[str, Any] = {}

    # -- accessors for analysis, oracles and tests -------------------------------------------
    @property
    def lifetime(self) -> Lifetime:
        """The current lifetime (its plan, inner episode, dynamics and switch state)."""
        if self._lifetime is None:
            raise RuntimeError("no lifetime yet: call reset() first")
        return self._lifetime

    @property
    def plan(self) -> LifetimePlan:
        """The current lifetime's plan (its phases and the dynamics made so far)."""
        return self.lifetime.plan

    @property
    def dynamics(self) -> Any:
        """The dynamics in force in the current inner episode (hidden from the agent)."""
        return None if self._lifetime is None else self._lifetime.dynamics

    @property
    def episode_index(self) -> int:
        return 0 if self._lifetime is None else max(self._lifetime.episode, 0)

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        lifetime = self._lifetime = self.protocol.begin(self.np_random)
        domain_obs = self._start_episode(lifetime)
        self._done = False
        prev_reward = np.zeros(1, dtype=np.float32)
        obs = self._observation(domain_obs, no_action(self.action_space), prev_reward, 1, self._switch_obs)
        return obs, self._info.copy()

    def step(self, action):
        if self._done:
            raise RuntimeError("the lifetime is over (or never started): call reset() first")
        action = self._check_action(action)
        domain_obs, reward, done, success, extra = self.domain.step_world(action)
        reward = float(reward)
        self._ep_return += reward
        self._ep_step = steps = self._ep_step + 1
        lifetime: Lifetime = self._lifetime  # type: ignore[assignment]
        info = self._info.copy()  # the entries that hold for the whole inner episode
        info["episode_step"] = steps
        if extra:
            info.update(extra)
        episode_start = 0
        terminated = False
        if done or steps >= self._max_steps:
            info["episode_done"] = True
            info.update(end_info(self._ep_return, steps, bool(success)))
            if lifetime.last:
                terminated = self._done = True
            else:
                domain_obs = self._start_episode(lifetime)
                episode_start = 1
        prev_reward = np.array([reward], dtype=np.float32)
        obs = self._observation(domain_obs, action, prev_reward, episode_start, self._switch_obs)
        return obs, reward, terminated, False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make()")
            return None
        return self.domain.render(self.render_mode)

    def close(self):
        self.domain.close()

    # -- internals -----------------------------------------------------------------------------
    def _start_episode(self, lifetime: Lifetime) -> Any:
        dynamics = lifetime.next_episode()
        self._info = step_info(lifetime.episode, 0, lifetime.dynamics_id, lifetime.switch, False)
        self._switch_obs = int(lifetime.switch)
        self._ep_return = 0.0
        self._ep_step = 0
        return self.domain.reset_world(dynamics, lifetime.world_rng)


class LifetimeBatch:
    """``n`` lifetimes of one protocol held as arrays: the bookkeeping of a native vector env.

    The per-step counters are arrays updated by array operations (:meth:`record`); the
    :class:`Lifetime` objects (plan, dynamics, switch rule) are visited only in slots where an inner
    episode or a lifetime begins (:meth:`begin`, :meth:`advance`). Each slot has its own shallow
    copy of the source, for the per-lifetime state :meth:`DynamicsSource.begin_lifetime` may keep.
    """

    def __init__(self, protocol: LifetimeProtocol, n: int):
        self.protocol = protocol
        self.sources = [protocol.source] + [copy.copy(protocol.source) for _ in range(n - 1)]
        self.lifetimes: list[Lifetime | None] = [None] * n
        self.episode = np.zeros(n, dtype=np.int64)
        self.episode_step = np.zeros(n, dtype=np.int64)
        self.episode_return = np.zeros(n, dtype=np.float64)
        self.dynamics_id = np.zeros(n, dtype=np.int64)
        self.switch = np.zeros(n, dtype=bool)

    def lifetime(self, i: int) -> Lifetime:
        """The lifetime in slot ``i``."""
        lifetime = self.lifetimes[i]
        if lifetime is None:
            raise RuntimeError(f"no lifetime in slot {i} yet: reset first")
        return lifetime

    def begin(self, index: np.ndarray, np_randoms: Sequence[np.random.Generator | None]) -> list[Any]:
        """Start new lifetimes in slots ``index`` (slot ``i`` seeded from ``np_randoms[i]``); return
        the dynamics of their first inner episodes."""
        for i in index.tolist():
            np_random = np_randoms[i]
            if np_random is None:
                raise RuntimeError(f"slot {i} has no random generator to start a lifetime from")
            self.lifetimes[i] = self.protocol.begin(np_random, self.sources[i])
        return self.advance(index)

    def advance(self, index: np.ndarray) -> list[Any]:
        """Enter the next inner episode in slots ``index``; return the dynamics of each."""
        lifetimes = [self.lifetime(i) for i in index.tolist()]
        made = [lifetime.next_episode() for lifetime in lifetimes]
        self.episode[index] = [lifetime.episode for lifetime in lifetimes]
        self.dynamics_id[index] = [lifetime.dynamics_id for lifetime in lifetimes]
        self.switch[index] = [lifetime.switch for lifetime in lifetimes]
        self.episode_step[index] = 0
        self.episode_return[index] = 0.0
        return made

    def record(self, rewards: np.ndarray, live: np.ndarray) -> None:
        """Count one step with ``rewards`` in the slots ``live``."""
        self.episode_return[live] += rewards[live]
        self.episode_step[live] += 1

    def last(self) -> np.ndarray:
        """Per slot: whether its current inner episode is its lifetime's last."""
        return self.episode + 1 == self.protocol.episodes

    def step_infos(self, episode_done: np.ndarray) -> dict[str, np.ndarray]:
        """The :func:`step_info` entries of every slot (new arrays)."""
        return step_info(
            self.episode.copy(), self.episode_step.copy(), self.dynamics_id.copy(), self.switch.copy(), episode_done
        )

    def end_infos(self, ended: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        """The :func:`end_info` entries of the slots ``ended`` (zeros elsewhere)."""
        return end_info(
            np.where(ended, self.episode_return, 0.0), np.where(ended, self.episode_step, 0), success & ended
        )
