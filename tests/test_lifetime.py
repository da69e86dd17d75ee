"""The lifetime protocol: inner episodes, infos, in-context inputs, termination, seeding."""

import itertools

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from support import ToyDomain

from cicrl_bench.lifetime import LifetimeEnv


def run_lifetime(env, seed, policy=None):
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    steps = [(obs, 0.0, False, info)]
    done = False
    while not done:
        action = policy(obs) if policy else int(rng.integers(env.action_space.n))
        obs, reward, terminated, truncated, info = env.step(action)
        assert not truncated
        done = terminated
        steps.append((obs, reward, terminated, info))
    return steps


def test_check_env_passes():
    check_env(LifetimeEnv(ToyDomain(), episodes=5), skip_render_check=True)
    check_env(LifetimeEnv(ToyDomain(), episodes=5, notify="flag"), skip_render_check=True)


def test_lifetime_is_episodes_inner_episodes_with_infos():
    env = LifetimeEnv(ToyDomain(arms=20), episodes=7, schedule="dr")
    steps = run_lifetime(env, seed=3)
    ends = [s for s in steps[1:] if s[3]["episode_done"]]
    assert [s[3]["episode_index"] for s in ends] == list(range(7))
    assert steps[-1][2] and not any(s[2] for s in steps[:-1])
    for _obs, reward, _, info in steps[1:]:
        assert {"episode_index", "episode_step", "dynamics_id", "switch", "episode_done"} <= set(info)
        if info["episode_done"]:
            assert info["episode_length"] == info["episode_step"]
            assert info["episode_success"] == (reward > 0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)


def test_episode_start_prev_action_and_reward_carry_across_episodes():
    env = LifetimeEnv(ToyDomain(length=2), episodes=3, schedule="static")
    obs, _ = env.reset(seed=0)
    assert obs["episode_start"] == 1 and obs["prev_action"] == 4 and obs["prev_reward"][0] == 0.0
    good = env.dynamics
    obs, reward, *_ = env.step(good)  # success ends the inner episode at once
    assert reward == 1.0 and obs["episode_start"] == 1
    assert obs["prev_action"] == good and obs["prev_reward"][0] == 1.0
    obs, *_ = env.step((good + 1) % 4)
    assert obs["episode_start"] == 0 and obs["prev_reward"][0] == 0.0


def test_episode_return_sums_rewards_and_step_limit_ends_episode():
    env = LifetimeEnv(ToyDomain(length=3), episodes=2, schedule="static")
    env.reset(seed=1)
    bad = (env.dynamics + 1) % 4
    infos = [env.step(bad)[4] for _ in range(3)]
    assert [i["episode_done"] for i in infos] == [False, False, True]
    assert infos[-1]["episode_return"] == 0.0 and infos[-1]["episode_success"] is False


def test_switch_flag_marks_whole_first_episode_after_change_and_never_episode_zero():
    env = LifetimeEnv(ToyDomain(arms=50), episodes=30, schedule="random", notify="flag")
    for seed in range(5):
        steps = run_lifetime(env, seed)
        by_episode = {}
        for _obs, _, _, info in steps:
            by_episode.setdefault(info["episode_index"], set()).add((info["dynamics_id"], info["switch"]))
        ids = []
        for j in range(30):
            ((dyn, switch),) = by_episode[j]  # one id and one flag for the whole episode
            assert switch == (j > 0 and dyn != ids[-1])
            ids.append(dyn)
        # the observation flag agrees with the info (obs of step t belongs to the next step's episode)
        for (obs, _, _, _info), (_, _, _, next_info) in itertools.pairwise(steps):
            assert obs["switch"] == int(next_info["switch"])


def test_new_phase_never_reuses_dynamics_of_another_phase():
    env = LifetimeEnv(ToyDomain(arms=3), episodes=3, schedule="dr")
    for seed in range(20):
        steps = run_lifetime(env, seed)
        ids = {s[3]["episode_index"]: s[3]["dynamics_id"] for s in steps}
        assert len(set(ids.values())) == 3


def test_ab_loop_alternates_two_ids():
    env = LifetimeEnv(ToyDomain(arms=10), episodes=12, schedule="ab_loop")
    steps = run_lifetime(env, 4)
    ids = [s[3]["dynamics_id"] for s in steps[1:] if s[3]["episode_done"]]
    a, b = ids[0], ids[3]
    assert a != b and ids == [a] * 3 + [b] * 3 + [a] * 3 + [b] * 3


def test_same_seed_same_lifetime_and_different_seed_differs():
    env1 = LifetimeEnv(ToyDomain(arms=20), episodes=10)
    env2 = LifetimeEnv(ToyDomain(arms=20), episodes=10)
    a, b = run_lifetime(env1, 11), run_lifetime(env2, 11)
    assert len(a) == len(b)
    for (o1, r1, t1, i1), (o2, r2, t2, i2) in zip(a, b):
        assert i1 == i2 and r1 == r2 and t1 == t2
        assert all(np.array_equal(o1[k], o2[k]) for k in o1)
    c = run_lifetime(env1, 12)
    assert [s[3] for s in a] != [s[3] for s in c]


def test_bad_actions_and_arguments_raise_clear_errors():
    env = LifetimeEnv(ToyDomain(), episodes=2)
    env.reset(seed=0)
    for bad in (4, -1):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    for bad in (1.5, "0", True):
        with pytest.raises(TypeError, match="action"):
            env.step(bad)
    env.step(np.int32(1))
    with pytest.raises(ValueError, match="episodes"):
        LifetimeEnv(ToyDomain(), episodes=0)
    with pytest.raises(ValueError, match="notify"):
        LifetimeEnv(ToyDomain(), notify="loud")
    with pytest.raises(ValueError, match="unknown schedule 'sometimes'"):
        LifetimeEnv(ToyDomain(), schedule="sometimes")
