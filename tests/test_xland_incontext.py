"""The scripted in-context agents of XLand-NS: protocol, evidence, determinism, and the Δ orderings
that calibrate the metrics (forgetful uses no context, adaptive detects change, stale trusts its
context forever)."""

from __future__ import annotations

import concurrent.futures as cf

import gymnasium as gym
import numpy as np
import pytest
from support import TINY_ID

from cicrl_bench import evaluate
from cicrl_bench.lifetime import LifetimeEnv
from cicrl_bench.metrics import compute_metrics
from cicrl_bench.xland.incontext import AGENTS, AdaptiveAgent, ForgetfulAgent, StaleAgent
from cicrl_bench.xland.splits import load_test_split
from cicrl_bench.xland.world import XLandWorld

TRIVIAL = {"split": "test", "preset": "trivial"}


def _sync(env_id: str, n: int, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kwargs)


# -- protocol ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "cls, name", [(ForgetfulAgent, "forgetful"), (AdaptiveAgent, "adaptive"), (StaleAgent, "stale")]
)
def test_agents_follow_the_env_access_protocol(cls, name):
    agent = cls()
    assert agent.name == name and AGENTS[name] is cls
    assert agent.needs_env_access is True
    envs = _sync("CICRL/XLand-NS-v0", 2, episodes=2, **TRIVIAL)
    try:
        agent.bind(envs)
        obs, _ = envs.reset(seed=5)
        agent.reset(2, [5, 6])
        for _ in range(20):
            actions = agent.act(obs)
            assert actions.shape == (2,) and envs.action_space.contains(actions)
            obs, *_ = envs.step(actions)
    finally:
        envs.close()


def test_the_train_split_is_refused_without_candidates():
    envs = _sync("CICRL/XLand-NS-v0", 1, split="train", preset="trivial")
    try:
        with pytest.raises(ValueError, match=r"split='train'.*candidates="):
            AdaptiveAgent().bind(envs)
        agent = AdaptiveAgent(candidates=load_test_split("trivial"))
        agent.bind(envs)  # an explicit candidate list is accepted
        obs, _ = envs.reset(seed=0)
        agent.reset(1, [0])
        assert envs.action_space.contains(agent.act(obs))
    finally:
        envs.close()


def test_the_cosmetic_schedule_is_refused_without_candidates():
    envs = _sync("CICRL/XLand-Cosmetic-v0", 1, **TRIVIAL)
    try:
        with pytest.raises(ValueError, match="cosmetic"):
            StaleAgent().bind(envs)
    finally:
        envs.close()


def test_bad_arguments_raise_clear_errors():
    rulesets = load_test_split("trivial")
    with pytest.raises(TypeError, match=r"candidates\[1\] must be a Ruleset"):
        ForgetfulAgent(candidates=[rulesets[0], "ruleset"])
    with pytest.raises(ValueError, match="non-empty"):
        ForgetfulAgent(candidates=[])
    with pytest.raises(TypeError, match="candidates must be a sequence"):
        ForgetfulAgent(candidates=rulesets[0])
    agent = ForgetfulAgent()
    with pytest.raises(RuntimeError, match="before bind"):
        agent.act({"episode_start": np.ones(1), "prev_reward": np.zeros((1, 1))})
    tiny = _sync(TINY_ID, 1)
    try:
        with pytest.raises(TypeError, match="XLand envs only"):
            agent.bind(tiny)
    finally:
        tiny.close()
    envs = _sync("CICRL/XLand-NS-v0", 2, **TRIVIAL)
    try:
        agent.bind(envs)
        with pytest.raises(ValueError, match="num_envs must be 2"):
            agent.reset(3, [0, 1, 2])
        with pytest.raises(ValueError, match="seeds must hold 2"):
            agent.reset(2, [0])
        envs.reset(seed=0)
        agent.reset(2, [0, 1])
        with pytest.raises(ValueError, match="slot must be"):
            agent.belief(2)
    finally:
        envs.close()


# -- evidence ---------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", [ForgetfulAgent, AdaptiveAgent, StaleAgent])
def test_the_true_ruleset_is_never_refuted_and_wrong_ones_are(cls):
    envs = _sync("CICRL/XLand-Static-v0", 3, episodes=4, **TRIVIAL)
    agent = cls()
    try:
        agent.bind(envs)
        obs, _ = envs.reset(seed=11)
        agent.reset(3, [11, 12, 13])
        sizes: dict[tuple[int, int], list[int]] = {}  # belief sizes by (slot, inner episode)
        done = np.zeros(3, dtype=bool)
        while not done.all():
            actions = agent.act(obs)
            for i, env in enumerate(envs.envs):
                if not done[i]:
                    belief = agent.belief(i)
                    assert env.unwrapped.dynamics in belief  # read here by the test only
                    sizes.setdefault((i, env.unwrapped.episode_index), []).append(len(belief))
            obs, _, terminated, _, _ = envs.step(actions)
            done |= terminated
        assert np.mean([s[-1] for s in sizes.values()]) < np.mean([s[0] for s in sizes.values()])
    finally:
        envs.close()


def test_the_agents_never_read_the_hidden_ruleset(monkeypatch):
    def hidden(self):
        raise AssertionError("the ruleset was read")

    for owner, attr in ((XLandWorld, "ruleset"), (LifetimeEnv, "dynamics"), (LifetimeEnv, "plan")):
        monkeypatch.setattr(owner, attr, property(hidden))
    for name, cls in AGENTS.items():
        kwargs = {**TRIVIAL, "episodes": 3}
        result = evaluate(cls(), "CICRL/XLand-Static-v0", num_lifetimes=2, seed=3, env_kwargs=kwargs)
        assert result.successes.mean() >= 0.5, name


def test_the_depth_schedule_draws_candidates_from_every_depth():
    result = evaluate(
        AdaptiveAgent(), "CICRL/XLand-Depth-v0", num_lifetimes=2, seed=0, env_kwargs={"split": "test", "episodes": 8}
    )
    assert result.successes.mean() >= 0.75


# -- determinism ------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", list(AGENTS))
def test_results_do_not_depend_on_batching_or_sharding(name):
    def run(**how):
        kwargs = {**TRIVIAL, "episodes": 5}
        return evaluate(AGENTS[name](), "CICRL/XLand-NS-v0", num_lifetimes=4, seed=7, env_kwargs=kwargs, **how)

    serial = run(num_envs=1)
    with cf.ThreadPoolExecutor(2) as pool:
        sharded = run(executor=pool, shards=2)
    assert serial.successes.any()
    np.testing.assert_array_equal(serial.returns, run(num_envs=4).returns)
    np.testing.assert_array_equal(serial.returns, sharded.returns)


# -- calibration: the Δ orderings ---------------------------------------------------------------
#: Per env: inner episodes per lifetime, and the lifetimes each agent plays (seeds 0, 1, ...), enough
#: for every interval below to clear 0 with room. Lifetime ``k`` is the same for every agent, so
#: pairs compare on the lifetimes both played.
ORDERING_RUNS = {
    "CICRL/XLand-Static-v0": (10, {"forgetful": 48, "adaptive": 48, "stale": 48}),
    "CICRL/XLand-NS-v0": (25, {"forgetful": 128, "adaptive": 128, "stale": 128}),
    "CICRL/XLand-ABLoop-v0": (25, {"forgetful": 64, "adaptive": 128, "stale": 128}),
}


@pytest.fixture(scope="module")
def calibration():
    """The returns and dynamics of every run of :data:`ORDERING_RUNS`, on the trivial test split."""
    out = {}
    with cf.ProcessPoolExecutor(2) as pool:
        for env_id, (episodes, runs) in ORDERING_RUNS.items():
            for name, lifetimes in runs.items():
                result = evaluate(
                    AGENTS[name](),
                    env_id,
                    num_lifetimes=lifetimes,
                    seed=0,
                    env_kwargs={**TRIVIAL, "episodes": episodes},
                    executor=pool,
                    progress=False,
                )
                out[env_id, name] = (result.returns, result.dynamics)
    return out


def _bootstrap(metric, rows: int, confidence: float, n_boot: int = 1000, seed: int = 0) -> tuple[float, float]:
    """Percentile interval of ``metric(lifetime indices)`` over lifetimes resampled with replacement."""
    rng = np.random.default_rng(seed)
    values = [metric(rng.integers(0, rows, rows)) for _ in range(n_boot)]
    low, high = np.quantile(values, [(1 - confidence) / 2, (1 + confidence) / 2])
    return float(low), float(high)


def single_ci(run, key: str, confidence: float = 0.95) -> tuple[float, float]:
    """Bootstrap interval of one run's metric (every metric recomputed, ``R_ZS`` included)."""
    returns, dynamics = run
    return _bootstrap(lambda r: compute_metrics(returns[r], dynamics[r])[key], len(returns), confidence)


def paired_ci(a, b, key: str, confidence: float = 0.95) -> tuple[float, float]:
    """Bootstrap interval of ``metric(a) − metric(b)`` on the lifetimes both runs played, resampled jointly."""
    rows = min(len(a[0]), len(b[0]))

    def diff(r):
        return compute_metrics(a[0][r], a[1][r])[key] - compute_metrics(b[0][r], b[1][r])[key]

    return _bootstrap(diff, rows, confidence)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(ORDERING_RUNS))
def test_adaptive_gains_within_a_phase_and_forgetful_does_not(calibration, env_id):
    adaptive, forgetful = calibration[env_id, "adaptive"], calibration[env_id, "forgetful"]
    assert single_ci(adaptive, "delta_adapt")[0] > 0
    assert paired_ci(adaptive, forgetful, "delta_adapt")[0] > 0
    low, high = single_ci(forgetful, "delta_adapt", confidence=0.99)
    assert low < 0 < high  # no context use, no gain


# On the AB loop the stale agent never learns B (its lifetime belief refuted B while A was in
# force) and exploits A at once, so its Δ_Adapt there is about half the value of knowing a ruleset
# and does not clear 0 at these sizes; it is not asserted.
@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["CICRL/XLand-Static-v0", "CICRL/XLand-NS-v0"])
def test_stale_gains_within_a_phase(calibration, env_id):
    stale, forgetful = calibration[env_id, "stale"], calibration[env_id, "forgetful"]
    assert single_ci(stale, "delta_adapt")[0] > 0
    assert paired_ci(stale, forgetful, "delta_adapt")[0] > 0


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["CICRL/XLand-NS-v0", "CICRL/XLand-ABLoop-v0"])
def test_adaptive_weathers_switches_better_than_stale(calibration, env_id):
    adaptive, stale = calibration[env_id, "adaptive"], calibration[env_id, "stale"]
    assert paired_ci(adaptive, stale, "delta_switch")[0] > 0


@pytest.mark.slow
def test_trusting_context_costs_nothing_when_nothing_changes(calibration):
    adaptive, stale = calibration["CICRL/XLand-Static-v0", "adaptive"], calibration["CICRL/XLand-Static-v0", "stale"]
    assert single_ci(adaptive, "delta_adapt")[0] > 0 and single_ci(stale, "delta_adapt")[0] > 0
    low, high = paired_ci(adaptive, stale, "delta_adapt")
    assert low <= 0 <= high
