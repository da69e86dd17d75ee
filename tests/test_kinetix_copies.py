"""KinetixWorld pickles and deep-copies at any point of a lifetime; the copy continues bit for bit."""

from __future__ import annotations

import copy
import hashlib
import pickle

import numpy as np
import pytest

from cicrl_bench.kinetix.world import KinetixWorld


def play(world, rng, steps, digest):
    """``steps`` world steps with random actions from ``rng``, starting new episodes as they end."""
    for _ in range(steps):
        if world.sim is None or world.sim.done:
            obs = world.reset_world(world.make_dynamics({}, rng), rng)
            digest.update(obs.tobytes())
        action = rng.uniform(world.action_space.low, world.action_space.high).astype(np.float32)
        obs, reward, done, success, extra = world.step_world(action)
        digest.update(obs.tobytes() + np.float64(reward).tobytes() + bytes([done, success, bool(extra)]))
    return digest


def fresh_world(obs_mode, split):
    kwargs = {"split": "test", "levels": ["car_jump", "lander", "maze"]} if split == "test" else {"size": "S"}
    return KinetixWorld(obs_mode=obs_mode, image_size=32, max_steps=60, level_every=2, **kwargs)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("obs_mode, split", [("symbolic", "test"), ("pixels", "train")])
@pytest.mark.parametrize("at", [0, 1, 37, 60, 150])
def test_a_copy_continues_bit_for_bit_like_the_original(how, obs_mode, split, at):
    world = fresh_world(obs_mode, split)
    rng = np.random.default_rng(5)
    world.begin_lifetime(rng)
    play(world, rng, at, hashlib.sha256())
    twin = pickle.loads(pickle.dumps(world)) if how == "pickle" else copy.deepcopy(world)
    twin_rng = copy.deepcopy(rng)
    if world.sim is not None:
        assert twin.sim is not world.sim and twin.sim.state == world.sim.state
        assert twin.sim.steps == world.sim.steps and twin.sim.done == world.sim.done
        assert np.array_equal(twin.render("rgb_array"), world.render("rgb_array"))
    ours = play(world, rng, 200, hashlib.sha256()).hexdigest()
    theirs = play(twin, twin_rng, 200, hashlib.sha256()).hexdigest()
    assert ours == theirs


def test_a_world_copies_before_its_first_episode():
    world = fresh_world("pixels", "test")
    assert pickle.loads(pickle.dumps(world)).sim is None
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    twin = copy.deepcopy(world)
    assert twin.level == world.level and twin.sim is None
