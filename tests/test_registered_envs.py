"""Every registered ID: gymnasium and SB3 env checkers, string entry points, determinism across processes."""

import hashlib
import itertools
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from support import gaps

import cicrl_bench

XLAND_IDS = [i for i in cicrl_bench.ENV_IDS if i.startswith("CICRL/XLand")]
KINETIX_IDS = [i for i in cicrl_bench.ENV_IDS if i.startswith("CICRL/Kinetix")]
CASES = [(i, {}) for i in XLAND_IDS] + [(i, {"obs_mode": mode}) for i in KINETIX_IDS for mode in ("pixels", "symbolic")]
SHORT = {"episodes": 3}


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


@pytest.mark.parametrize(
    "env_id,kwargs", [("CICRL/XLand-NS-v0", {}), ("CICRL/Kinetix-NS-v0", {"obs_mode": "symbolic"})]
)
def test_same_seed_same_lifetime_across_processes(env_id, kwargs):
    here = lifetime_digest(env_id, 5, kwargs)
    assert here == lifetime_digest(env_id, 5, kwargs)
    assert here != lifetime_digest(env_id, 6, kwargs)
    code = (
        "import sys, json; sys.path.insert(0, 'tests'); from test_registered_envs import lifetime_digest; "
        f"print(lifetime_digest({env_id!r}, 5, json.loads({json.dumps(kwargs)!r})))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == here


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
