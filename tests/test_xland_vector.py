"""XLandVectorEnv reproduces N single XLand-NS lifetimes (gymnasium's SyncVectorEnv) exactly."""

from __future__ import annotations

import copy
import inspect
import pickle

import numpy as np
import pytest
from gymnasium.spaces import MultiDiscrete
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from cicrl_bench.xland.env import XLandEnv
from cicrl_bench.xland.vector import XLandVectorEnv


def assert_same(a, b, where=""):
    """Equal values, dtypes and shapes, recursively through tuples, dicts and object arrays."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, sorted(a), sorted(b))
        for key in a:
            assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape, where
        for x, y in zip(a, b):
            if x is None:
                assert y is None, where
            else:
                assert_same(x, y, f"{where}[]")
    else:
        x, y = np.asarray(a), np.asarray(b)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), (where, a, b)


def _compare(kwargs, n, steps, mode=AutoresetMode.NEXT_STEP, seed=7, reset_at=None):
    reference = SyncVectorEnv([lambda: XLandEnv(**kwargs) for _ in range(n)], autoreset_mode=mode)
    batched = XLandVectorEnv(n, autoreset_mode=mode, **kwargs)
    assert batched.metadata["autoreset_mode"] == reference.metadata["autoreset_mode"] == mode
    assert_same(reference.reset(seed=seed), batched.reset(seed=seed), "reset")
    rng = np.random.default_rng(seed)
    lifetime_ends = 0
    for t in range(steps):
        if t == reset_at:
            mask = np.arange(n) % 2 == 0
            seeds = [100 + i if i % 4 == 0 else None for i in range(n)]
            expected = reference.reset(seed=seeds, options={"reset_mask": mask.copy()})
            assert_same(expected, batched.reset(seed=seeds, options={"reset_mask": mask.copy()}), f"reset t{t}")
            continue
        actions = rng.integers(0, 6, size=n)
        expected = reference.step(actions)
        assert_same(expected, batched.step(actions), f"t{t}")
        lifetime_ends += int(expected[2].sum())
    assert lifetime_ends >= n  # every world went through lifetime ends and autoresets
    return batched


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("notify", ["hidden", "flag"])
def test_matches_sync_vector_env(mode, notify):
    kwargs = dict(episodes=3, max_steps=12, preset="small", notify=notify)
    _compare(kwargs, n=5, steps=300, mode=mode)


@pytest.mark.parametrize(
    ("schedule", "preset", "layout"),
    [("cosmetic", "medium", "R4"), ("depth", "small", "R2"), ("ab_loop", "high", "R9"), ("dr", "trivial", "R6")],
)
def test_matches_sync_vector_env_across_schedules_with_partial_resets(schedule, preset, layout):
    kwargs = dict(episodes=4, max_steps=25, schedule=schedule, preset=preset, layout=layout)
    _compare(kwargs, n=6, steps=320, seed=11, reset_at=150)


def test_matches_sync_vector_env_on_a_larger_batch_of_deep_rulesets():
    # many worlds and rule slots per step: rule chains, goals and resets of different worlds mix
    kwargs = dict(episodes=3, max_steps=20, preset="high", layout="R2")
    _compare(kwargs, n=32, steps=130)


def test_spaces_and_state_accessors():
    env = XLandVectorEnv(3, view_size=7)
    single = XLandEnv(view_size=7)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.action_space == MultiDiscrete([6, 6, 6])
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["obs"].shape == (3, 7, 7, 2)
    assert env.state.batch_size == 3 and len(env.rulesets) == 3
    assert info["dynamics_id"].tolist() == [rs.uid for rs in env.rulesets]


def test_bad_arguments_and_actions():
    with pytest.raises(ValueError, match="num_envs"):
        XLandVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        XLandVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="layout"):
        XLandVectorEnv(2, layout="R7")
    env = XLandVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.int64))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="env 1"):
        env.step(np.array([0, 6]))
    with pytest.raises(TypeError, match="2 integer actions"):
        env.step(np.array([0.0, 1.0]))
    with pytest.raises(TypeError, match="2 integer actions"):
        env.step(np.array([0, 1], dtype="m8[s]"))
    with pytest.raises(ValueError, match="2 integer actions"):
        env.step(np.array([0, 1, 2]))


def test_render_gives_one_frame_per_world():
    env = XLandVectorEnv(2, render_mode="rgb_array", layout="R2")
    env.reset(seed=1)
    frames = env.render()
    assert len(frames) == 2 and all(f.shape == (9 * 24, 9 * 24, 3) for f in frames)
    text = XLandVectorEnv(2, render_mode="ansi")
    text.reset(seed=1)
    assert all(frame.endswith("holding: nothing") for frame in text.render())


@pytest.mark.parametrize(
    ("seed", "error", "match"),
    [
        (1.5, TypeError, "seed must be None, an int or a list of 2"),
        ("7", TypeError, "seed must be None"),
        (-1, ValueError, "seed must be an int >= 0"),
        ([1, 2, 3], ValueError, "got 3 entries"),
        ([1, 2.5], TypeError, r"seed\[1\] must be an int"),
    ],
)
def test_bad_seeds_name_the_argument(seed, error, match):
    env = XLandVectorEnv(2)
    with pytest.raises(error, match=match):
        env.reset(seed=seed)
    env.reset(seed=np.int64(3))
    env.reset(seed=[None, np.int32(4)])


def test_copies_of_the_vector_env_replay_it_exactly():
    env = XLandVectorEnv(4, episodes=2, max_steps=10, notify="flag", autoreset_mode="SameStep")
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 6, size=(80, 4))
    copies, reference = {}, []
    for t, a in enumerate(actions):
        if t in (0, 9, 10, 33):
            copies[t] = (copy.deepcopy(env), pickle.loads(pickle.dumps(env)))
        reference.append(env.step(a))
    for t, twins in copies.items():
        for twin in twins:
            for a, expected in zip(actions[t:], reference[t:]):
                assert_same(expected, twin.step(a), f"copy from step {t}")


def test_the_vector_env_needs_no_single_env_and_no_single_world(monkeypatch):
    from cicrl_bench.xland import env as env_module
    from cicrl_bench.xland import world as world_module

    def refuse(*args, **kwargs):
        raise AssertionError("a single env or world was built")

    monkeypatch.setattr(env_module.XLandEnv, "__init__", refuse)
    monkeypatch.setattr(world_module.XLandWorld, "reset_world", refuse)
    monkeypatch.setattr(world_module, "ScalarWorld", refuse)
    env = XLandVectorEnv(3, episodes=2, max_steps=5)
    env.reset(seed=0)
    for _ in range(12):
        env.step(np.zeros(3, dtype=np.int64))


def test_options_are_those_of_the_single_env_plus_the_vector_ones():
    single = inspect.signature(XLandEnv).parameters
    vector = inspect.signature(XLandVectorEnv).parameters
    assert list(vector)[:2] == ["num_envs", "autoreset_mode"]
    assert [(p.name, p.default) for p in list(vector.values())[2:]] == [(p.name, p.default) for p in single.values()]
    with pytest.raises(TypeError, match=r"XLandVectorEnv got unexpected keyword argument.*'colour'.*preset"):
        XLandVectorEnv(2, colour="red")
    with pytest.raises(ValueError, match="schedule 'sinus' does not fit XLandSource"):
        XLandVectorEnv(2, schedule="sinus")


def test_a_partial_first_reset_is_refused():
    env = XLandVectorEnv(2)
    with pytest.raises(ValueError, match="first reset"):
        env.reset(options={"reset_mask": np.array([True, False])})
