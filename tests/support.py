"""Helpers shared by several test modules: toy domains, a tiny registered lifetime env, agents.

A plain module rather than fixtures because worker processes (process pools, Dask, the CLI in a
subprocess) must import the tiny env by name: ``support:CICRLTest/Tiny-v0``. ``conftest.py`` puts
this folder on the path of every worker and registers the package's IDs.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cicrl_bench.domain import Domain
from cicrl_bench.lifetime import LifetimeEnv


class ToyDomain(Domain):
    """Dynamics = which of ``arms`` pays; an inner episode lasts ``length`` steps."""

    phase_params = frozenset(
        {frozenset(), frozenset({"depth"}), frozenset({"cosmetic"}), frozenset({"alpha", "regime"})}
    )

    def __init__(self, arms: int = 4, length: int = 3):
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(arms)
        self.reward_range = (0.0, 1.0)
        self.max_episode_steps = length
        self.arms = arms
        self.lifetimes = 0

    def begin_lifetime(self, rng):
        self.lifetimes += 1

    def make_dynamics(self, params, rng):
        unknown = set(params) - {"depth", "cosmetic", "alpha", "regime"}
        if unknown:
            raise ValueError(f"unknown params {unknown}")
        if "regime" in params:
            return int(params["regime"]) % self.arms
        return int(rng.integers(self.arms))

    def dynamics_id(self, dynamics):
        return dynamics

    def reset_world(self, dynamics, rng):
        self.good = dynamics
        self.t = 0
        return np.array([rng.random()], dtype=np.float32)

    def step_world(self, action):
        self.t += 1
        reward = float(action == self.good)
        done = reward > 0 or self.t >= self.max_episode_steps
        return np.array([self.t / self.max_episode_steps], dtype=np.float32), reward, done, reward > 0, {}


class ToyBoxDomain(Domain):
    """Continuous actions in ``[-1, 1]^2``: the dynamics are a target point; reward ``-|a - target|``."""

    def __init__(self, length: int = 4):
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.reward_range = (-4.0, 0.0)
        self.max_episode_steps = length

    def make_dynamics(self, params, rng):
        return tuple(float(v) for v in rng.uniform(-1, 1, size=2).round(3))

    def dynamics_id(self, dynamics):
        x, y = (round((v + 1) * 1000) for v in dynamics)
        return x * 10_000 + y

    def reset_world(self, dynamics, rng):
        self.target = np.array(dynamics, dtype=np.float32)
        self.t = 0
        return rng.uniform(-1, 1, size=2).astype(np.float32)

    def step_world(self, action):
        self.t += 1
        reward = -float(np.abs(action - self.target).sum())
        return np.clip(action, -1, 1).astype(np.float32), reward, self.t >= self.max_episode_steps, False, {}


TINY_ID = "CICRLTest/Tiny-v0"
TINY_MODULE_ID = f"support:{TINY_ID}"
TINY_EPISODES = 6


class TinyDomain(Domain):
    """Three actions; the dynamics name the rewarded one. An inner episode lasts at most 3 steps;
    hitting the rewarded action at step ``t`` pays ``1 / t`` and ends the episode."""

    def __init__(self):
        self.observation_space = spaces.Box(0.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Discrete(3)
        self.reward_range = (0.0, 1.0)
        self.max_episode_steps = 3

    def make_dynamics(self, params, rng):
        if params:
            raise ValueError(f"unknown params {sorted(params)}")
        return int(rng.integers(0, 10**9))

    def dynamics_id(self, dynamics):
        return dynamics

    def reset_world(self, dynamics, rng):
        self._target = dynamics % 3
        self._t = 0
        self._obs = rng.random(2).astype(np.float32)
        return self._obs.copy()

    def step_world(self, action):
        self._t += 1
        hit = int(action) == self._target
        return self._obs.copy(), (1.0 / self._t if hit else 0.0), hit, hit, {}

    def render(self, mode):
        frame = np.zeros((12, 12, 3), dtype=np.uint8)
        frame[:, :, self._target] = 80 * self._t
        return frame


class TinyEnv(LifetimeEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, *, episodes=TINY_EPISODES, schedule="random", render_mode=None):
        super().__init__(TinyDomain(), episodes=episodes, schedule=schedule, render_mode=render_mode)


if TINY_ID not in gym.registry:
    gym.register(TINY_ID, entry_point=TinyEnv)
    gym.register("CICRLTest/TinyLimited-v0", entry_point=TinyEnv, max_episode_steps=4)


def context_policy(observations):
    """Repeat the previous action if it paid, else try the next one: learns from context only."""
    prev = np.asarray(observations["prev_action"]) % 4  # 3 is "no action yet"
    paid = np.asarray(observations["prev_reward"])[:, 0] > 0
    return np.where(paid, prev, (prev + 1) % 4 % 3).astype(np.int64)


class TinyOracle:
    """Privileged agent: reads the hidden target of each slot."""

    needs_env_access = True

    def bind(self, envs):
        self.envs = envs

    def act(self, observations):
        return np.array([env.unwrapped.dynamics % 3 for env in self.envs.envs])


def gaps(ks):
    """Lengths of the phases of a key sequence (the last one may be cut by the lifetime end)."""
    out, run = [], 1
    for a, b in itertools.pairwise(ks):
        if a == b:
            run += 1
        else:
            out.append(run)
            run = 1
    return out


def synthetic_result(returns, dynamics, *, successes=None, agent="agent", seed=0, env_kwargs=None, **metadata):
    """An :class:`~cicrl_bench.evaluation.EvaluationResult` built from ``R`` and ``M`` matrices directly
    (switch flags follow ``M``; every episode lasts one step)."""
    from cicrl_bench.evaluation import EvaluationResult
    from cicrl_bench.metrics import switch_mask

    r = np.asarray(returns, dtype=np.float64)
    m = np.asarray(dynamics, dtype=np.int64)
    s = np.zeros(r.shape, dtype=bool) if successes is None else np.asarray(successes, dtype=bool)
    sw = switch_mask(m)
    records = [
        (i, j, int(m[i, j]), bool(sw[i, j]), float(r[i, j]), 1, bool(s[i, j]))
        for i in range(r.shape[0])
        for j in range(r.shape[1])
    ]
    meta = {
        "env_id": TINY_ID,
        "env_kwargs": env_kwargs or {},
        "seed": seed,
        "num_lifetimes": r.shape[0],
        "agent": agent,
        "cicrl_bench_version": "test",
        **metadata,
    }
    return EvaluationResult(records, meta)


@contextlib.contextmanager
def hang_guard(seconds: float):
    """Turn a hang into a failure: ``TimeoutError`` if the block runs longer than ``seconds`` (POSIX)."""

    def expire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def lifetime_digest(env_id: str, seed: int, kwargs: dict, max_steps: int = 600) -> str:
    """A hash of the observations, rewards and infos of (the start of) one lifetime."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    for _ in range(max_steps):
        for key in sorted(obs):
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        h.update(json.dumps(info, sort_keys=True, default=str).encode())
        obs, reward, terminated, _truncated, info = env.step(env.action_space.sample())
        h.update(np.float64(reward).tobytes())
        if terminated:
            break
    return h.hexdigest()


# -- python blocks of Markdown pages (README, docs) --------------------------------------------
#: A block containing this line is not run (for snippets that need what a test machine lacks).
SKIP_MARK = "# test: skip"
ROOT = Path(__file__).resolve().parent.parent


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``(line number, code)`` of every fenced ```python block of ``text``."""
    blocks = []
    for match in re.finditer(r"^```python[ \t]*\n(.*?)^```[ \t]*$", text, flags=re.MULTILINE | re.DOTALL):
        blocks.append((text.count("\n", 0, match.start()) + 1, match.group(1)))
    return blocks


def run_snippet(code: str, where: str, cwd) -> None:
    """Run ``code`` in a fresh interpreter in ``cwd`` with this checkout's package first on the path;
    skip it if it carries :data:`SKIP_MARK`; fail naming ``where`` with the end of its stderr."""
    import pytest

    if SKIP_MARK in code:
        pytest.skip(f"{where} is marked '{SKIP_MARK}'")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"{where} failed:\n{run.stderr[-3000:]}"
