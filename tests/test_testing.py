"""The public test kit: good lifetime envs pass it, and an env that breaks one rule fails on that rule."""

from __future__ import annotations

import sys
import types

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from support import TinyEnv, ToyBoxDomain, ToyDomain

from cicrl_bench.lifetime import LifetimeEnv
from cicrl_bench.testing import LifetimeProtocolError, check_lifetime_env

EPISODES = 4


def good_env(**kwargs) -> LifetimeEnv:
    return LifetimeEnv(ToyDomain(arms=50), episodes=EPISODES, notify="flag", **kwargs)


@pytest.mark.parametrize(
    "make",
    [
        good_env,
        lambda: LifetimeEnv(ToyDomain(arms=50), episodes=EPISODES),
        lambda: LifetimeEnv(ToyBoxDomain(), episodes=EPISODES, schedule="dr"),
        lambda: TinyEnv(schedule="fixed"),
        lambda: gym.make("CICRLTest/Tiny-v0"),
    ],
)
def test_good_envs_pass(make):
    check_lifetime_env(make(), lifetimes=3)


def fails(env, match: str, **kwargs) -> None:
    with pytest.raises(LifetimeProtocolError, match=match):
        check_lifetime_env(env, **kwargs)


class Tamper(gym.Wrapper):
    """Rewrites what the wrapped env returns: ``change(obs, reward, terminated, truncated, info, at_reset)``."""

    def __init__(self, env, change):
        super().__init__(env)
        self.change = change

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        obs, _, _, _, info = self.change(obs, None, False, False, info, True)
        return obs, info

    def step(self, action):
        return self.change(*self.env.step(action), False)


def test_spaces_rule():
    env = good_env()
    env.observation_space = spaces.Dict({**env.observation_space.spaces, "prev_action": spaces.Discrete(50)})
    fails(env, r"observation_space\['prev_action'\] must be Discrete\(51\)")


def test_observation_keys_rule():
    def drop(obs, *rest):
        return ({k: v for k, v in obs.items() if k != "episode_start"}, *rest[:-1])

    fails(Tamper(good_env(), drop), "the observation must be a dict with keys")


def test_observations_lie_in_their_spaces_rule():
    def overflow(obs, *rest):
        return ({**obs, "prev_reward": np.array([7.0], dtype=np.float32)}, *rest[:-1])

    fails(Tamper(good_env(), overflow), r"observation\['prev_reward'\] = .* is not in Box")


def test_info_keys_rule():
    def drop(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, terminated, truncated, {k: v for k, v in info.items() if k != "dynamics_id"}

    fails(Tamper(good_env(), drop), "info lacks dynamics_id")


def test_end_info_keys_appear_only_when_an_inner_episode_ends_rule():
    def always(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, terminated, truncated, {"episode_return": 0.0, **info}

    fails(Tamper(good_env(), always), "has episode_return although no inner episode ends here")

    def never(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, terminated, truncated, {k: v for k, v in info.items() if k != "episode_length"}

    fails(Tamper(good_env(), never), "lacks episode_length on the step that ends the inner episode")


def test_end_info_agrees_with_the_rewards_rule():
    def inflate(obs, reward, terminated, truncated, info, at_reset):
        if info.get("episode_done"):
            info = {**info, "episode_return": info["episode_return"] + 1.0}
        return obs, reward, terminated, truncated, info

    fails(Tamper(good_env(), inflate), r"info\['episode_return'\] must be .* \(the rewards' sum\)")


def test_switch_follows_the_dynamics_id_rule():
    def always(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, terminated, truncated, {**info, "switch": not at_reset}

    fails(Tamper(good_env(), always), r"info\['switch'\] must be False for dynamics_id")


def test_switch_observation_agrees_with_the_info_rule():
    def hide(obs, *rest):
        return ({**obs, "switch": 0}, *rest[:-1])

    env = LifetimeEnv(ToyDomain(arms=50), episodes=12, notify="flag", schedule="dr")
    fails(Tamper(env, hide), r"observation\['switch'\] before this step was 0")


def test_prev_action_and_reward_carry_across_inner_episodes_rule():
    def forget(obs, reward, terminated, truncated, info, at_reset):
        if obs["episode_start"]:  # the classic bug: context cleared at every inner episode
            obs = {**obs, "prev_action": np.int64(50), "prev_reward": np.zeros(1, dtype=np.float32)}
        return obs, reward, terminated, truncated, info

    fails(Tamper(good_env(), forget), r"observation\['prev_action'\] must be the last action")


def test_episode_start_rule():
    def never(obs, reward, terminated, truncated, info, at_reset):
        return ({**obs, "episode_start": int(at_reset)}, reward, terminated, truncated, info)

    fails(Tamper(good_env(), never), r"observation\['episode_start'\] must be 1")


def test_lifetime_ends_by_termination_never_truncation_rule():
    def truncate(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, False, terminated, info

    fails(Tamper(good_env(), truncate), "truncated must never be set")


def test_termination_comes_with_the_last_inner_episode_rule():
    def early(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, bool(info["episode_done"]), truncated, info

    fails(Tamper(good_env(), early), f"terminated after inner episode 1 of {EPISODES}")

    def late(obs, reward, terminated, truncated, info, at_reset):
        return obs, reward, False, truncated, info

    fails(Tamper(good_env(), late), rf"the last inner episode \({EPISODES}\) ended but terminated is False")


def test_a_lifetime_must_end_within_the_step_budget_rule():
    env = LifetimeEnv(ToyDomain(arms=50), episodes=10**6)
    del env.episodes  # the kit then cannot tell which inner episode is the last
    fails(env, "did not end within 500 steps", max_steps=500)


class UnseededDomain(ToyDomain):
    """Draws its observations from its own generator instead of the one it is given."""

    def __init__(self):
        super().__init__(arms=50)
        self.own = np.random.default_rng()

    def reset_world(self, dynamics, rng):
        super().reset_world(dynamics, rng)
        return np.array([self.own.random()], dtype=np.float32)


def test_same_seed_same_lifetime_rule():
    fails(LifetimeEnv(UnseededDomain(), episodes=EPISODES), r"reset\(seed=0\) again with the same actions")


class ClassCounterDomain(ToyDomain):
    """Keeps its step counter on the class, so that every copy shares it."""

    shared = {"t": 0}

    def reset_world(self, dynamics, rng):
        super().reset_world(dynamics, rng)
        self.shared["t"] = 0
        return np.zeros(1, dtype=np.float32)

    def step_world(self, action):
        _, reward, done, success, extra = super().step_world(action)
        self.shared["t"] += 1
        return np.array([self.shared["t"] / 8], dtype=np.float32), reward, done, success, extra


def test_copies_behave_like_the_original_rule():
    fails(LifetimeEnv(ClassCounterDomain(length=8), episodes=EPISODES), "a copy by copy.deepcopy after step 0")
    check_lifetime_env(LifetimeEnv(ClassCounterDomain(length=8), episodes=EPISODES), copies=False)


def test_bad_arguments_of_the_kit():
    with pytest.raises(ValueError, match="lifetimes must be an int >= 1"):
        check_lifetime_env(good_env(), lifetimes=0)
    with pytest.raises(TypeError, match="copies must be a bool"):
        check_lifetime_env(good_env(), copies="yes")


def test_the_new_domain_example_of_the_domain_docs_runs_and_passes_the_kit(monkeypatch):
    import cicrl_bench
    from cicrl_bench import domain

    example = domain.__doc__.split("::\n\n", 1)[1]
    code = "\n".join(line[4:] for line in example.splitlines())
    module = types.ModuleType("domain_example")  # importable, so that the kit can pickle the env
    module.__dict__.update(np=np, spaces=spaces, Domain=cicrl_bench.Domain, LifetimeEnv=cicrl_bench.LifetimeEnv)
    module.check_lifetime_env = check_lifetime_env
    monkeypatch.setitem(sys.modules, module.__name__, module)
    exec(code, module.__dict__)
