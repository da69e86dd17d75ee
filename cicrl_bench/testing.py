"""A test kit for lifetime envs: does an env keep the lifetime protocol of :mod:`cicrl_bench.lifetime`?

For authors of new non-stationary domains (and for this package's own IDs)::

    import gymnasium as gym
    from cicrl_bench.testing import check_lifetime_env

    check_lifetime_env(gym.make("CICRL/XLand-NS-v0", episodes=3, max_steps=20))

:func:`check_lifetime_env` plays whole lifetimes with seeded random actions and checks, raising
:class:`LifetimeProtocolError` (an ``AssertionError``) with a message that says what is wrong and
where:

* **spaces**: a ``Dict`` observation space with the entries ``obs``, ``prev_action`` (the action
  space plus the "no action" value), ``prev_reward`` (float32, shape ``(1,)``), ``episode_start``
  (``Discrete(2)``) and optionally ``switch`` (``Discrete(2)``); every observation lies in it;
* **info keys**: ``episode_index``, ``episode_step``, ``dynamics_id``, ``switch``, ``episode_done``
  at reset and on every step; ``episode_return``, ``episode_length``, ``episode_success`` exactly
  on the steps that end an inner episode, and agreeing with the rewards and step counts;
* **switch**: ``dynamics_id`` and ``switch`` constant within an inner episode, ``switch`` True
  exactly when the dynamics id differs from the previous inner episode's (never in episode 0),
  and the ``switch`` observation entry (if any) agreeing with it;
* **in-context entries**: ``prev_action`` / ``prev_reward`` are the previous step's action and
  reward, across inner-episode boundaries too ("no action" and 0 at reset); ``episode_start`` is 1
  exactly on the first observation of every inner episode;
* **termination**: ``terminated`` exactly on the step that ends the last inner episode (the
  ``episodes``-th, when the env says how many it has), ``truncated`` never;
* **determinism**: the same seed and actions give the same lifetime, bit for bit;
* **copies**: ``copy.deepcopy`` and a ``pickle`` round trip, taken right after reset, within an
  inner episode and right after one ends, then given the same actions, behave bit for bit like
  the original (skip with ``copies=False``).
"""

from __future__ import annotations

import copy
import math
import pickle
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from ._checks import check_bool, check_int, is_bool, is_int, is_real
from .lifetime import END_INFO_KEYS, STEP_INFO_KEYS, no_action, prev_action_space

OBS_KEYS = ("obs", "prev_action", "prev_reward", "episode_start")


class LifetimeProtocolError(AssertionError):
    """The env breaks a rule of the lifetime protocol (the message says which, and where)."""


@dataclass
class _Step:
    """One transition of a played lifetime (``action`` is None for the reset)."""

    action: Any
    obs: Any
    reward: Any
    terminated: Any
    truncated: Any
    info: Any


def check_lifetime_env(
    env: Any, *, seed: int = 0, lifetimes: int = 2, max_steps: int = 100_000, copies: bool = True
) -> None:
    """Check that ``env`` keeps the lifetime protocol (see the module docstring for the rules).

    ``lifetimes`` lifetimes are played from seeds ``seed, seed + 1, ...``, each with its own
    seeded random actions; a lifetime that has not ended after ``max_steps`` steps is an error
    (make lifetimes short, e.g. ``episodes=3``, to keep the check fast). Raises
    :class:`LifetimeProtocolError` on the first rule broken.
    """
    seed = check_int("seed", seed, minimum=0)
    lifetimes = check_int("lifetimes", lifetimes, minimum=1)
    max_steps = check_int("max_steps", max_steps, minimum=1)
    copies = check_bool("copies", copies)
    _check_spaces(env)
    episodes = getattr(env.unwrapped, "episodes", None)
    traces = []
    for k in range(lifetimes):
        trace, error = _play(env, seed + k, _sampler(env, seed + k), max_steps)
        _check_trace(env, trace, episodes, f"lifetime of seed {seed + k}")  # a broken rule explains an error best
        if error:
            raise error
        traces.append(trace)
    actions = [step.action for step in traces[0][1:]]
    again, error = _play(env, seed, iter(actions), len(actions))
    _compare(traces[0], again, f"reset(seed={seed}) again with the same actions")
    if error:
        raise error
    if copies:
        _check_copies(env, seed, traces[0])


def _fail(message: str) -> LifetimeProtocolError:
    return LifetimeProtocolError(f"check_lifetime_env: {message}")


# -- spaces -------------------------------------------------------------------------------------


def _check_spaces(env: Any) -> None:
    obs_space, action_space = env.observation_space, env.action_space
    if not isinstance(action_space, (spaces.Discrete, spaces.Box)):
        raise _fail(f"action_space must be Discrete or Box, got {action_space}")
    if not isinstance(obs_space, spaces.Dict):
        raise _fail(f"observation_space must be a Dict with entries {', '.join(OBS_KEYS)}, got {obs_space}")
    keys = set(obs_space.spaces)
    if not set(OBS_KEYS) <= keys or not keys <= {*OBS_KEYS, "switch"}:
        raise _fail(
            f"observation_space entries must be {', '.join(OBS_KEYS)} (and optionally switch), got {sorted(keys)}"
        )
    expected = {
        "prev_action": prev_action_space(action_space),
        "episode_start": spaces.Discrete(2),
        "switch": spaces.Discrete(2),
    }
    for key, space in obs_space.spaces.items():
        if key in expected and space != expected[key]:
            raise _fail(f"observation_space[{key!r}] must be {expected[key]}, got {space}")
    reward_space = obs_space["prev_reward"]
    if not (isinstance(reward_space, spaces.Box) and reward_space.shape == (1,) and reward_space.dtype == np.float32):
        raise _fail(f"observation_space['prev_reward'] must be a float32 Box of shape (1,), got {reward_space}")


# -- playing ------------------------------------------------------------------------------------


def _sampler(env: Any, seed: int):
    """Endless random actions of ``env``'s action space from a private copy seeded with ``seed``."""
    space = copy.deepcopy(env.action_space)
    space.seed(seed)
    while True:
        yield space.sample()


def _play(env: Any, seed: int, actions, max_steps: int) -> tuple[list[_Step], LifetimeProtocolError | None]:
    """The lifetime ``reset(seed=seed)`` starts, played with ``actions``, and what stopped it early (if anything)."""
    obs, info = env.reset(seed=seed)
    rest, error = _continue(env, actions, max_steps, f"lifetime of seed {seed}")
    return [_Step(None, obs, None, None, None, info), *rest], error


def _continue(env: Any, actions, max_steps: int, where: str) -> tuple[list[_Step], LifetimeProtocolError | None]:
    """Step ``env`` with ``actions`` until its lifetime ends (at most ``max_steps`` steps); an
    exception of ``env.step``, or no end, comes back as the error."""
    trace: list[_Step] = []
    for action in actions:
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except Exception as err:
            failure = _fail(f"{where}: step {len(trace) + 1} raised {type(err).__name__}: {err}")
            failure.__cause__ = err
            return trace, failure
        trace.append(_Step(action, obs, reward, terminated, truncated, info))
        if terminated or truncated or len(trace) == max_steps:
            break
    if not trace or not (trace[-1].terminated or trace[-1].truncated):
        return trace, _fail(f"{where}: the lifetime did not end within {max_steps} steps")
    return trace, None


# -- the rules ------------------------------------------------------------------------------------


def _check_trace(env: Any, trace: list[_Step], episodes: int | None, where: str) -> None:
    obs_space: spaces.Dict = env.observation_space
    reset = trace[0]
    _check_obs(obs_space, reset.obs, f"{where}, reset")
    _check_info(reset.info, False, f"{where}, reset")
    for key, want in (("episode_index", 0), ("episode_step", 0), ("switch", False), ("episode_done", False)):
        if reset.info[key] != want:
            raise _fail(f"{where}, reset: info[{key!r}] must be {want!r}, got {reset.info[key]!r}")
    _check_in_context(env, reset.obs, no_action(env.action_space), 0.0, 1, f"{where}, reset")

    episode, count, total = 0, 0, 0.0
    ids: list[int] = []
    switch = False
    prev_obs = reset.obs
    for t, step in enumerate(trace[1:], start=1):
        here = f"{where}, step {t} (inner episode {episode}, its step {count + 1})"
        info = step.info
        _check_obs(obs_space, step.obs, here)
        if step.truncated:
            raise _fail(
                f"{here}: truncated must never be set (the lifetime ends by termination), got {step.truncated!r}"
            )
        done = _check_info(info, None, here)
        if info["episode_index"] != episode:
            raise _fail(f"{here}: info['episode_index'] must be {episode}, got {info['episode_index']!r}")
        if info["episode_step"] != count + 1:
            raise _fail(f"{here}: info['episode_step'] must be {count + 1}, got {info['episode_step']!r}")
        dyn_id, flag = int(info["dynamics_id"]), bool(info["switch"])
        if count == 0:  # the first step of an inner episode names its dynamics
            want = episode > 0 and dyn_id != ids[-1]
            if flag != want:
                before = f"inner episode {episode - 1}'s {ids[-1]}" if episode else "nothing (episode 0)"
                raise _fail(
                    f"{here}: info['switch'] must be {want} for dynamics_id {dyn_id} after {before}, got {flag}"
                )
            if episode == 0 and dyn_id != int(reset.info["dynamics_id"]):
                raise _fail(f"{here}: dynamics_id {dyn_id} differs from the reset's {reset.info['dynamics_id']}")
            ids.append(dyn_id)
            switch = flag
        elif dyn_id != ids[-1] or flag != switch:
            raise _fail(
                f"{here}: dynamics_id and switch must hold for the whole inner episode: were "
                f"{ids[-1]}, {switch}, got {dyn_id}, {flag}"
            )
        if "switch" in prev_obs and int(prev_obs["switch"]) != int(flag):
            raise _fail(
                f"{here}: observation['switch'] before this step was {prev_obs['switch']}, "
                f"but the step's info['switch'] is {flag}"
            )
        if not is_real(step.reward) or not math.isfinite(step.reward):
            raise _fail(f"{here}: the reward must be a finite number, got {step.reward!r}")
        total += float(step.reward)
        last = done and episodes is not None and episode + 1 == episodes
        if done:
            _check_end(info, count + 1, total, here)
            if step.terminated and episodes is not None and not last:
                raise _fail(f"{here}: terminated after inner episode {episode + 1} of {episodes}")
            if last and not step.terminated:
                raise _fail(f"{here}: the last inner episode ({episodes}) ended but terminated is {step.terminated!r}")
        elif step.terminated:
            raise _fail(f"{here}: terminated on a step that does not end an inner episode")
        start = 1 if done and not step.terminated else 0
        _check_in_context(env, step.obs, step.action, float(step.reward), start, here)
        if done:
            episode, count, total = episode + 1, 0, 0.0
        else:
            count += 1
        prev_obs = step.obs


def _check_obs(obs_space: spaces.Dict, obs: Any, here: str) -> None:
    if not isinstance(obs, Mapping) or set(obs) != set(obs_space.spaces):
        shown = sorted(obs) if isinstance(obs, Mapping) else type(obs).__name__
        raise _fail(f"{here}: the observation must be a dict with keys {sorted(obs_space.spaces)}, got {shown}")
    for key, space in obs_space.spaces.items():
        if not space.contains(obs[key]):
            raise _fail(f"{here}: observation[{key!r}] = {obs[key]!r} is not in {space}")


def _check_info(info: Any, done: bool | None, here: str) -> bool:
    """The step entries' presence and types; the end entries present exactly when the episode ends."""
    if not isinstance(info, Mapping):
        raise _fail(f"{here}: info must be a dict, got {type(info).__name__}")
    missing = [key for key in STEP_INFO_KEYS if key not in info]
    if missing:
        raise _fail(f"{here}: info lacks {', '.join(missing)} (every step and reset has {', '.join(STEP_INFO_KEYS)})")
    for key in ("episode_index", "episode_step", "dynamics_id"):
        if not is_int(info[key]):
            raise _fail(f"{here}: info[{key!r}] must be an int, got {info[key]!r}")
    if not 0 <= int(info["dynamics_id"]) < 2**63:
        raise _fail(f"{here}: info['dynamics_id'] must lie in [0, 2**63), got {info['dynamics_id']!r}")
    for key in ("switch", "episode_done"):
        if not is_bool(info[key]):
            raise _fail(f"{here}: info[{key!r}] must be a bool, got {info[key]!r}")
    ended = bool(info["episode_done"]) if done is None else done
    present = [key for key in END_INFO_KEYS if key in info]
    if ended and len(present) != len(END_INFO_KEYS):
        lacking = ", ".join(key for key in END_INFO_KEYS if key not in info)
        raise _fail(f"{here}: info lacks {lacking} on the step that ends the inner episode")
    if not ended and present:
        raise _fail(f"{here}: info has {', '.join(present)} although no inner episode ends here")
    return ended


def _check_end(info: Mapping[str, Any], length: int, total: float, here: str) -> None:
    if info["episode_length"] != length:
        raise _fail(f"{here}: info['episode_length'] must be {length} (steps taken), got {info['episode_length']!r}")
    if not math.isclose(float(info["episode_return"]), total, rel_tol=1e-9, abs_tol=1e-9):
        raise _fail(
            f"{here}: info['episode_return'] must be {total} (the rewards' sum), got {info['episode_return']!r}"
        )
    if not is_bool(info["episode_success"]):
        raise _fail(f"{here}: info['episode_success'] must be a bool, got {info['episode_success']!r}")


def _check_in_context(env: Any, obs: Mapping[str, Any], action: Any, reward: float, start: int, here: str) -> None:
    if not np.array_equal(np.asarray(obs["prev_action"]), np.asarray(action)):
        raise _fail(
            f"{here}: observation['prev_action'] must be the last action {action!r}, got {obs['prev_action']!r}"
        )
    prev_reward = np.asarray(obs["prev_reward"])
    if prev_reward.shape != (1,) or prev_reward[0] != np.float32(reward):
        raise _fail(f"{here}: observation['prev_reward'] must be [{reward!r}] (the last reward), got {prev_reward!r}")
    if int(obs["episode_start"]) != start:
        what = "starts" if start else "does not start"
        raise _fail(f"{here}: observation['episode_start'] must be {start}: an inner episode {what} with it")


# -- determinism and copies -----------------------------------------------------------------------


def _check_copies(env: Any, seed: int, trace: list[_Step]) -> None:
    """Copies taken at a few points of a lifetime, given the remaining actions, replay it exactly."""
    actions = [step.action for step in trace[1:]]
    first_end = next(t for t, step in enumerate(trace) if t and step.info["episode_done"])
    # right after reset, within the first inner episode, right after it ended (steps taken before copying)
    cuts = {t for t in (0, first_end // 2, first_end) if t < len(actions)}
    env.reset(seed=seed)
    made = []
    for t, action in enumerate(actions):
        if t in cuts:
            for how, duplicate in (("copy.deepcopy", copy.deepcopy), ("a pickle round trip", _pickled)):
                try:
                    made.append((t, how, duplicate(env)))
                except Exception as err:
                    raise _fail(f"{how} of the env after step {t} raised {type(err).__name__}: {err}") from err
        env.step(action)
    for t, how, twin in made:
        where = f"a copy by {how} after step {t} of the lifetime of seed {seed}"
        rest, error = _continue(twin, iter(actions[t:]), len(actions) - t, where)
        _compare(trace[t + 1 : t + 1 + len(rest)], rest, where, first=t + 1)
        if error:
            raise error


def _pickled(env: Any) -> Any:
    return pickle.loads(pickle.dumps(env))


def _compare(expected: list[_Step], got: list[_Step], what: str, first: int = 0) -> None:
    for t, (a, b) in enumerate(zip(expected, got), start=first):
        for field in ("obs", "reward", "terminated", "truncated", "info"):
            where = _difference(getattr(a, field), getattr(b, field), field)
            if where:
                raise _fail(f"{what}: not the same lifetime; at step {t} {where}")
    if len(expected) != len(got):
        raise _fail(f"{what}: the lifetime lasted {len(got)} steps instead of {len(expected)}")


def _difference(a: Any, b: Any, path: str) -> str | None:
    """Where ``a`` and ``b`` differ (values, dtypes, shapes, keys), or None if they are identical."""
    if isinstance(a, Mapping) or isinstance(b, Mapping):
        if not (isinstance(a, Mapping) and isinstance(b, Mapping)) or set(a) != set(b):
            return f"{path} has different keys"
        for key in a:
            where = _difference(a[key], b[key], f"{path}[{key!r}]")
            if where:
                return where
        return None
    x, y = np.asarray(a), np.asarray(b)
    if x.dtype != y.dtype or x.shape != y.shape:
        return f"{path} differs in dtype or shape ({x.dtype}{x.shape} vs {y.dtype}{y.shape})"
    if x.dtype == object:
        return None if a == b else f"{path} differs ({a!r} vs {b!r})"
    if not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
        return f"{path} differs ({_short(a)} vs {_short(b)})"
    return None


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
