"""Every registered ID: gymnasium and SB3 env checkers, string entry points, determinism across processes."""

import inspect
import itertools
import json
import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from support import gaps, lifetime_digest

import cicrl_bench
from cicrl_bench.lifetime import LifetimeEnv
from cicrl_bench.testing import check_lifetime_env
from cicrl_bench.xland import Ruleset, XLandEnv, XLandSource
from cicrl_bench.xland import constants as C

XLAND_IDS = [i for i in cicrl_bench.ENV_IDS if i.startswith("CICRL/XLand")]
KINETIX_IDS = [i for i in cicrl_bench.ENV_IDS if i.startswith("CICRL/Kinetix")]
CASES = [(i, {}) for i in XLAND_IDS] + [(i, {"obs_mode": mode}) for i in KINETIX_IDS for mode in ("pixels", "symbolic")]
SHORT = {"episodes": 3}
KIT = {"episodes": 3, "max_steps": 20}  # short inner episodes: the kit plays whole lifetimes
ALL_IDS = list(cicrl_bench.ENV_IDS)
HOLD_BALL = Ruleset(goal=(C.GOAL_AGENT_HOLD, C.BALL, C.RED, 0, 0), rules=(), init_tiles=((C.BALL, C.RED),))


@pytest.mark.parametrize("env_id,kwargs", CASES, ids=[f"{i}-{k}" for i, k in CASES])
def test_gymnasium_check_env(env_id, kwargs):
    env = gym.make(env_id, **SHORT, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id,kwargs", CASES, ids=[f"{i}-{k}" for i, k in CASES])
def test_sb3_check_env(env_id, kwargs):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(gym.make(env_id, **SHORT, **kwargs).unwrapped, warn=False)


def test_all_ids_registered_with_string_entry_points():
    for env_id in cicrl_bench.ENV_IDS:
        spec = gym.spec(env_id)
        assert isinstance(spec.entry_point, str)


def test_make_with_module_prefix_needs_no_import():
    code = "import gymnasium as gym; e = gym.make('cicrl_bench:CICRL/XLand-NS-v0'); e.reset(seed=0); print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ok"


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_same_seed_same_lifetime_for_every_id(env_id):
    here = lifetime_digest(env_id, 5, SHORT)
    assert here == lifetime_digest(env_id, 5, SHORT)
    assert here != lifetime_digest(env_id, 6, SHORT)


@pytest.mark.slow
def test_same_seed_same_lifetime_for_every_id_across_processes_and_hash_seeds():
    here = {env_id: lifetime_digest(env_id, 5, SHORT) for env_id in ALL_IDS}
    code = (
        "import json, cicrl_bench, support; "
        f"print(json.dumps({{i: support.lifetime_digest(i, 5, {SHORT!r}) for i in cicrl_bench.ENV_IDS}}))"
    )
    for hash_seed in ("0", "4242"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
        assert json.loads(out.stdout) == here, f"PYTHONHASHSEED={hash_seed}"


@pytest.mark.parametrize("env_id,kwargs", CASES, ids=[f"{i}-{k}" for i, k in CASES])
def test_every_id_keeps_the_lifetime_protocol(env_id, kwargs):
    check_lifetime_env(gym.make(env_id, **KIT, **kwargs), copies=False)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_copies_of_every_id_replay_its_lifetime_exactly(env_id):
    kwargs = {"obs_mode": "symbolic"} if env_id in KINETIX_IDS else {}
    check_lifetime_env(gym.make(env_id, **KIT, **kwargs), lifetimes=1)


def test_the_native_vector_env_survives_copies():
    envs = gym.make_vec("CICRL/XLand-NS-v0", num_envs=3, vectorization_mode="vector_entry_point", **KIT)
    envs.reset(seed=0)
    twin = pickle.loads(pickle.dumps(envs))
    for t in range(50):
        actions = np.full(3, t % 6)
        a, b = envs.step(actions), twin.step(actions)
        assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0]) and np.array_equal(a[1], b[1])


def test_schedules_that_do_not_fit_the_domain_fail_at_make_listing_those_that_do():
    with pytest.raises(ValueError, match=r"schedule 'sinus' does not fit XLandWorld.*fit: static, .*cosmetic$"):
        gym.make("CICRL/XLand-NS-v0", schedule="sinus")
    for schedule in ("depth", "cosmetic"):
        with pytest.raises(ValueError, match=rf"schedule '{schedule}' does not fit KinetixWorld.*sawtooth$"):
            gym.make("CICRL/Kinetix-NS-v0", schedule=schedule)
    with pytest.raises(ValueError, match=r"schedule 'depth' does not fit XLandWorld"):
        gym.make("CICRL/XLand-NS-v0", schedule="depth", pool=[HOLD_BALL])


def test_every_xland_option_is_reachable_from_make():
    env_options = inspect.signature(XLandEnv).parameters
    for group in (LifetimeEnv.__init__, XLandSource.__init__):
        for name, param in inspect.signature(group).parameters.items():
            if param.kind is inspect.Parameter.KEYWORD_ONLY:
                assert env_options[name].default == param.default, name
    env = gym.make("CICRL/XLand-NS-v0", pool=[HOLD_BALL], view_size=3, layout="R2", max_steps=7, episodes=4)
    world = env.unwrapped.domain
    assert world.pool == (HOLD_BALL,) and world.view_size == 3 and world.layout.name == "R2"
    assert world.max_episode_steps == 7 and env.unwrapped.episodes == 4
    env.reset(seed=0)
    assert env.unwrapped.dynamics is HOLD_BALL
    envs = gym.make_vec("CICRL/XLand-Static-v0", num_envs=2, vectorization_mode="vector_entry_point", pool=[HOLD_BALL])
    _, infos = envs.reset(seed=0)
    assert set(envs.rulesets) == {HOLD_BALL} and set(infos["dynamics_id"].tolist()) == {HOLD_BALL.uid}
    with pytest.raises(TypeError, match=r"XLandEnv got unexpected keyword argument.*'colour'"):
        gym.make("CICRL/XLand-NS-v0", colour="red")


def test_async_vector_env_rebuilds_envs_from_the_registry():
    envs = gym.make_vec("CICRL/XLand-NS-v0", num_envs=2, vectorization_mode="async", episodes=2)
    try:
        obs, _info = envs.reset(seed=0)
        assert obs["obs"].shape[0] == 2
        envs.step(np.array([0, 1]))
    finally:
        envs.close()


def test_unknown_kwargs_and_names_fail_clearly():
    with pytest.raises(ValueError, match="unknown schedule"):
        gym.make("CICRL/XLand-NS-v0", schedule="weekly")
    with pytest.raises(ValueError, match="preset"):
        gym.make("CICRL/XLand-NS-v0", preset="impossible")
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("CICRL/Kinetix-NS-v0", obs_mode="sonar")


@pytest.mark.parametrize(
    "action",
    [[2, 0, 0, 0, 0, 0], [0, 0, 0, 0, -0.1, 0], [np.nan] * 6, [0] * 5],
    ids=["motor", "thruster", "nan", "shape"],
)
def test_kinetix_actions_outside_the_box_are_rejected_not_clipped(action):
    env = gym.make("CICRL/Kinetix-NS-v0", obs_mode="symbolic", episodes=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array(action, dtype=np.float32))


def test_xland_action_outside_discrete_space_is_rejected():
    env = gym.make("CICRL/XLand-NS-v0", episodes=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be an int in"):
        env.step(6)


@pytest.mark.parametrize(
    "env_id,mode",
    [("CICRL/XLand-NS-v0", "rgb_array"), ("CICRL/XLand-NS-v0", "ansi"), ("CICRL/Kinetix-NS-v0", "rgb_array")],
)
def test_render_modes_pass_the_checker_and_render_frames(env_id, mode):
    env = gym.make(env_id, episodes=2, render_mode=mode)
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    if mode == "ansi":
        assert isinstance(frame, str) and frame.strip()
    else:
        assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 0


def switch_gaps_and_ids(env_id, lifetimes, episodes=30, **kwargs):
    """Per lifetime: the dynamics id of each inner episode (1-step episodes keep this fast)."""
    env = gym.make(env_id, episodes=episodes, max_steps=1, **kwargs)
    runs = []
    for seed in range(lifetimes):
        env.reset(seed=seed)
        ids, switches, terminated = [], [], False
        while not terminated:
            _, _, terminated, _, info = env.step(0)
            ids.append(info["dynamics_id"])
            switches.append(info["switch"])
        assert switches == [False] + [a != b for a, b in itertools.pairwise(ids)]
        runs.append(ids)
    return runs


def test_xland_schedules_have_their_switch_statistics_in_the_real_env():
    ns = switch_gaps_and_ids("CICRL/XLand-NS-v0", 120)
    seen = [g for ids in ns for g in gaps(ids)]
    assert set(seen) == set(range(1, 11))
    assert all(len(set(ids)) == len(gaps(ids)) + 1 for ids in ns)  # every phase is new dynamics
    assert all(len(set(ids)) == 1 for ids in switch_gaps_and_ids("CICRL/XLand-Static-v0", 10))
    assert all(len(set(ids)) == 30 for ids in switch_gaps_and_ids("CICRL/XLand-DR-v0", 10))
    for ids in switch_gaps_and_ids("CICRL/XLand-ABLoop-v0", 10):
        a, b = ids[0], ids[3]
        assert a != b and ids == ([a] * 3 + [b] * 3) * 5
    for ids in switch_gaps_and_ids("CICRL/XLand-NS-v0", 10, split="test"):
        assert gaps(ids) and all(1 <= g <= 10 for g in gaps(ids))


@pytest.mark.parametrize(
    "action",
    [["0", "0", "0", "0", "0", "0"], np.zeros(6, dtype=complex), [0.5j, 0, 0, 0, 0, 0], {"motor": 0}, "0"],
    ids=["strings", "complex", "complex-list", "dict", "string"],
)
def test_kinetix_refuses_actions_that_are_not_real_arrays(action):
    env = gym.make("CICRL/Kinetix-NS-v0", obs_mode="symbolic", episodes=2)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be a real array"):
        env.unwrapped.step(action)


@pytest.mark.parametrize("action", [np.timedelta64(1), np.array(2, dtype="m8[s]"), True, 1.0])
def test_xland_refuses_actions_that_are_not_integers(action):
    env = gym.make("CICRL/XLand-NS-v0", episodes=2)
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be an int"):
        env.unwrapped.step(action)
