"""The lifetime protocol: inner episodes, infos, in-context inputs, termination, seeding."""

import copy
import itertools
import pickle

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from support import TinyDomain, ToyBoxDomain, ToyDomain, hang_guard

from cicrl_bench.lifetime import END_INFO_KEYS, STEP_INFO_KEYS, DynamicsCollisionError, LifetimeEnv
from cicrl_bench.schedules import SCHEDULE_NAMES, ContinuousDrift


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


def test_a_phase_without_new_dynamics_raises_a_clear_error():
    # 2 arms cannot give 3 phases 3 different dynamics: the plan says so instead of repeating one
    env = LifetimeEnv(ToyDomain(arms=2), episodes=3, schedule="dr")
    with pytest.raises(DynamicsCollisionError) as caught:
        for seed in range(5):
            run_lifetime(env, seed)
    message = str(caught.value)
    assert "ToyDomain" in message and "DomainRandomization()" in message and "ab_loop" in message
    ids = [s[3]["dynamics_id"] for s in run_lifetime(LifetimeEnv(ToyDomain(arms=2), episodes=8, schedule="ab_loop"), 0)]
    assert len(set(ids)) == 2  # two alternating dynamics fit two arms


def test_a_schedule_the_domain_cannot_make_dynamics_for_fails_at_construction():
    with pytest.raises(
        ValueError, match=r"schedule 'depth' does not fit TinyDomain.*schedules that fit: static, fixed"
    ):
        LifetimeEnv(TinyDomain(), schedule="depth")
    with pytest.raises(ValueError, match="alpha and regime"):
        LifetimeEnv(TinyDomain(), schedule=ContinuousDrift("sinus"))
    LifetimeEnv(ToyDomain(), schedule="sinus")  # ToyDomain makes drift dynamics


@pytest.mark.parametrize("name", SCHEDULE_NAMES)
def test_a_huge_lifetime_starts_at_once(name):
    env = LifetimeEnv(ToyDomain(arms=10**6), episodes=10**12, schedule=name)
    with hang_guard(20):
        env.reset(seed=0)
        for _ in range(20):
            assert not env.step(0)[2]
    assert env.episodes == 10**12


@pytest.mark.parametrize(
    ("episodes", "error"), [(0, ValueError), (2**63, ValueError), (2.0, TypeError), (True, TypeError)]
)
def test_episodes_must_be_a_positive_int64(episodes, error):
    with pytest.raises(error, match="episodes must be an int >= 1"):
        LifetimeEnv(ToyDomain(), episodes=episodes)


@pytest.mark.parametrize("action", [3, np.int8(3), np.uint64(2), np.array(1), np.array(2, dtype=np.uint16)])
def test_discrete_actions_accept_ints_and_numpy_integers(action):
    env = LifetimeEnv(ToyDomain(), episodes=2)
    env.reset(seed=0)
    obs, *_ = env.step(action)
    assert obs["prev_action"] == int(action) and type(obs["prev_action"]) is np.int64


@pytest.mark.parametrize(
    ("action", "error"),
    [
        (4, ValueError),
        (-1, ValueError),
        (np.int64(2**40), ValueError),
        (np.timedelta64(1), TypeError),
        (np.array(1, dtype="m8[s]"), TypeError),
        (True, TypeError),
        (np.bool_(False), TypeError),
        (1.0, TypeError),
        (np.float32(1), TypeError),
        ("1", TypeError),
        (None, TypeError),
        (np.array([1]), TypeError),
        (1 + 0j, TypeError),
    ],
)
def test_discrete_actions_reject_everything_else_naming_the_action(action, error):
    env = LifetimeEnv(ToyDomain(), episodes=2)
    env.reset(seed=0)
    with pytest.raises(error, match="action must be"):
        env.step(action)


@pytest.mark.parametrize(
    "action", [[0.5, -0.5], (1, 0), np.array([0.25, 1.0]), np.array([1, -1], dtype=np.int8), np.float32([0, 0])]
)
def test_box_actions_accept_real_arrays_of_the_shape_in_the_box(action):
    env = LifetimeEnv(ToyBoxDomain(), episodes=2)
    env.reset(seed=0)
    obs, *_ = env.step(action)
    assert obs["prev_action"].dtype == np.float32 and np.array_equal(obs["prev_action"], np.asarray(action, np.float32))


def test_box_actions_are_copied_so_later_changes_do_not_reach_the_observation():
    env = LifetimeEnv(ToyBoxDomain(), episodes=2)
    env.reset(seed=0)
    action = np.zeros(2, dtype=np.float32)
    obs, *_ = env.step(action)
    action[0] = 1.0
    assert obs["prev_action"][0] == 0.0


@pytest.mark.parametrize(
    ("action", "error"),
    [
        (["0.5", "0"], TypeError),
        ("0.5", TypeError),
        (np.array([0.5 + 1j, 0]), TypeError),
        ([0.5 + 0j, 0], TypeError),
        ({"a": 1}, TypeError),
        (None, TypeError),
        (np.array([True, False]), TypeError),
        (np.array([1, 0], dtype="m8[s]"), TypeError),
        ([[0.1], [0.2, 0.3]], TypeError),
        ([0.5], ValueError),
        ([0.5, 0.5, 0.5], ValueError),
        ([1.5, 0], ValueError),
        ([np.nan, 0], ValueError),
        ([1e300, 0], ValueError),
    ],
)
def test_box_actions_reject_everything_else_naming_the_action(action, error):
    env = LifetimeEnv(ToyBoxDomain(), episodes=2)
    env.reset(seed=0)
    with pytest.raises(error, match="action must"):
        env.step(action)


@pytest.mark.parametrize("domain", [ToyDomain, ToyBoxDomain])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_taken_anywhere_in_a_lifetime_replay_it_exactly(domain, how):
    duplicate = copy.deepcopy if how == "deepcopy" else lambda env: pickle.loads(pickle.dumps(env))
    env = LifetimeEnv(domain(), episodes=6, notify="flag")
    space = env.action_space
    space.seed(1)
    actions = [space.sample() for _ in range(200)]
    reference = []
    env.reset(seed=9)
    copies = {}
    for t, action in enumerate(actions):
        if t % 5 == 0:
            copies[t] = duplicate(env)
        step = env.step(action)
        reference.append(step)
        if step[2]:
            break
    for t, twin in copies.items():
        for action, expected in zip(actions[t:], reference[t:]):
            got = twin.step(action)
            assert got[1:] == expected[1:] and all(np.array_equal(got[0][k], expected[0][k]) for k in expected[0])


def test_the_observation_entries_are_declared_once_for_both_notify_modes():
    hidden = LifetimeEnv(ToyDomain(), episodes=2).observation_space
    flagged = LifetimeEnv(ToyDomain(), episodes=2, notify="flag").observation_space
    assert set(hidden.spaces) == {"obs", "prev_action", "prev_reward", "episode_start"}
    assert set(flagged.spaces) == set(hidden.spaces) | {"switch"}
    assert STEP_INFO_KEYS == ("episode_index", "episode_step", "dynamics_id", "switch", "episode_done")
    assert END_INFO_KEYS == ("episode_return", "episode_length", "episode_success")


def test_a_domain_must_be_a_source_and_a_world():
    with pytest.raises(TypeError, match="domain must be a Domain"):
        LifetimeEnv(object())
