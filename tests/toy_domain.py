"""A tiny two-armed-bandit domain used to test the lifetime protocol independently of real domains."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from cicrl_bench.domain import Domain


class ToyDomain(Domain):
    """Dynamics = which of ``arms`` pays; an inner episode lasts ``length`` steps."""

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
