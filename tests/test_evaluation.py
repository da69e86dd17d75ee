"""evaluate(), the agent adapters and EvaluationResult, on a tiny lifetime env defined here.

The tiny env lives in ``support.py`` (importable as ``support:CICRLTest/Tiny-v0`` by workers).
"""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from support import TINY_EPISODES, TINY_ID, TinyEnv, TinyOracle, context_policy

import cicrl_bench
from cicrl_bench.evaluation import (
    CallableAgent,
    EvaluationResult,
    RandomAgent,
    SB3Agent,
    evaluate,
)
from cicrl_bench.metrics import compute_metrics


def manual_returns(env_id, seed, num_lifetimes, policy):
    """Returns matrix from a plain single-env loop: lifetime k reset with seed + k."""
    env = gym.make(env_id)
    rows = []
    for k in range(num_lifetimes):
        obs, _ = env.reset(seed=seed + k)
        row, terminated = [], False
        while not terminated:
            batched = {key: np.asarray(v)[None] for key, v in obs.items()}
            obs, _, terminated, _, info = env.step(int(policy(batched)[0]))
            if info["episode_done"]:
                row.append(info["episode_return"])
        rows.append(row)
    return np.array(rows)


def test_result_shapes_metadata_and_records():
    result = evaluate(RandomAgent(spaces.Discrete(3)), TINY_ID, num_lifetimes=5, seed=3, progress=False)
    assert result.returns.shape == (5, TINY_EPISODES)
    assert result.returns.dtype == np.float64 and result.dynamics.dtype == np.int64
    assert result.switch_mask.dtype == bool and result.successes.dtype == bool
    assert result.lengths.min() >= 1 and result.lengths.max() <= 3
    assert not result.switch_mask[:, 0].any()
    assert result.metadata == {
        "env_id": TINY_ID,
        "env_kwargs": {},
        "seed": 3,
        "num_lifetimes": 5,
        "agent": "random",
        "cicrl_bench_version": cicrl_bench.__version__,
    }
    assert len(result.records) == 5 * TINY_EPISODES
    rec = result.records[TINY_EPISODES + 2]
    assert (rec.lifetime, rec.episode) == (1, 2)
    assert rec.episode_return == result.returns[1, 2] and rec.dynamics_id == result.dynamics[1, 2]
    assert result.metrics == compute_metrics(result.returns, result.dynamics)
    # The switch info agrees with the dynamics matrix (new keys always get new dynamics here).
    np.testing.assert_array_equal(result.switch_mask[:, 1:], result.dynamics[:, 1:] != result.dynamics[:, :-1])


def test_lifetime_k_is_the_lifetime_seeded_seed_plus_k():
    agent = CallableAgent(context_policy)
    result = evaluate(agent, TINY_ID, num_lifetimes=7, seed=11, num_envs=3, progress=False)
    np.testing.assert_array_equal(result.returns, manual_returns(TINY_ID, 11, 7, context_policy))


@pytest.mark.parametrize(
    "agent_factory", [lambda: RandomAgent(spaces.Discrete(3)), lambda: CallableAgent(context_policy)]
)
def test_same_seed_same_result_whatever_the_batching(agent_factory):
    runs = [
        evaluate(agent_factory(), TINY_ID, num_lifetimes=7, seed=5, num_envs=n, progress=False) for n in (None, 1, 3, 7)
    ]
    for other in runs[1:]:
        assert other == runs[0]
        np.testing.assert_array_equal(other.returns, runs[0].returns)
    different = evaluate(agent_factory(), TINY_ID, num_lifetimes=7, seed=6, progress=False)
    assert not np.array_equal(different.dynamics, runs[0].dynamics)


def test_env_kwargs_reach_the_env_and_the_metadata():
    result = evaluate(
        RandomAgent(spaces.Discrete(3)),
        TINY_ID,
        num_lifetimes=2,
        seed=0,
        env_kwargs={"episodes": 4, "schedule": "static"},
        progress=False,
    )
    assert result.returns.shape == (2, 4)
    assert (result.dynamics == result.dynamics[:, :1]).all()
    assert math.isnan(result.metrics["delta_switch"])
    assert result.metadata["env_kwargs"] == {"episodes": 4, "schedule": "static"}


def test_context_learner_gains_within_a_phase_and_oracle_is_perfect():
    learner = evaluate(CallableAgent(context_policy), TINY_ID, num_lifetimes=16, seed=0, progress=False)
    assert learner.metrics["delta_adapt"] > 0.2
    assert learner.metrics["delta_switch"] == pytest.approx(0.0, abs=0.15)
    oracle = evaluate(TinyOracle(), TINY_ID, num_lifetimes=4, seed=0, num_envs=2, progress=False)
    assert oracle.metadata["agent"] == "TinyOracle"
    assert (oracle.returns == 1.0).all() and oracle.successes.all()


def test_json_round_trip_is_exact(tmp_path):
    result = evaluate(
        CallableAgent(context_policy),
        TINY_ID,
        num_lifetimes=4,
        seed=2,
        env_kwargs={"schedule": "static"},
        progress=False,
    )
    assert math.isnan(result.metrics["delta_switch"])
    path = result.save(tmp_path / "r.json")
    json.loads(path.read_text())  # strict JSON: NaN is stored as null
    loaded = EvaluationResult.load(path)
    assert loaded == result
    for name in ("returns", "dynamics", "switch_mask", "successes", "lengths"):
        a, b = getattr(result, name), getattr(loaded, name)
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    assert result.returns.tobytes() == loaded.returns.tobytes()
    assert math.isnan(loaded.metrics["delta_switch"])


def test_load_errors_name_the_file_and_field(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=r"bad\.json"):
        EvaluationResult.load(bad)
    result = evaluate(RandomAgent(spaces.Discrete(3)), TINY_ID, num_lifetimes=2, seed=0, progress=False)
    doc = result.to_json_dict()
    doc["records"][0][4] = "high"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"bad\.json.*episode_return"):
        EvaluationResult.load(bad)
    doc = result.to_json_dict()
    del doc["records"][3]
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="lifetime 0 has episodes"):
        EvaluationResult.load(bad)
    bad.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="format"):
        EvaluationResult.load(bad)


def test_progress_bar_goes_to_stderr(capsys):
    evaluate(RandomAgent(spaces.Discrete(3)), TINY_ID, num_lifetimes=3, seed=0, progress=True)
    captured = capsys.readouterr()
    assert "3/3 lifetimes" in captured.err and captured.out == ""


def test_bad_arguments_raise_clear_errors():
    agent = RandomAgent(spaces.Discrete(3))
    with pytest.raises(ValueError, match="num_lifetimes"):
        evaluate(agent, TINY_ID, num_lifetimes=0, seed=0)
    with pytest.raises(ValueError, match="seed"):
        evaluate(agent, TINY_ID, num_lifetimes=1, seed=-1)
    with pytest.raises(ValueError, match="num_envs"):
        evaluate(agent, TINY_ID, num_lifetimes=1, seed=0, num_envs=0)
    with pytest.raises(ValueError, match="executor"):
        evaluate(agent, TINY_ID, num_lifetimes=2, seed=0, shards=2)
    with pytest.raises(TypeError, match="act"):
        evaluate(object(), TINY_ID, num_lifetimes=1, seed=0)
    with pytest.raises(gym.error.Error, match="NoSuchEnv"):
        evaluate(agent, "CICRLTest/NoSuchEnv-v0", num_lifetimes=1, seed=0, progress=False)
    with pytest.raises(RuntimeError, match="truncated"):
        evaluate(agent, "CICRLTest/TinyLimited-v0", num_lifetimes=1, seed=0, progress=False)


def test_random_agent_is_seeded_per_lifetime():
    agent = RandomAgent(spaces.Discrete(3))
    with pytest.raises(RuntimeError, match="reset"):
        agent.act({})
    agent.reset(2, [10, 11])
    first = [agent.act({}) for _ in range(20)]
    agent.reset(1, [11])
    alone = [agent.act({}) for _ in range(20)]
    assert [a[1] for a in first] == [a[0] for a in alone]


class _RecordingModel:
    """Stands in for an SB3 model: records what predict() is handed."""

    def __init__(self):
        self.calls = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.calls.append((state, episode_start.copy(), deterministic))
        n = len(episode_start)
        return np.zeros(n, dtype=np.int64), ("h", len(self.calls))


def test_sb3_agent_carries_state_across_inner_episodes():
    model = _RecordingModel()
    result = evaluate(SB3Agent(model), TINY_ID, num_lifetimes=2, seed=0, num_envs=2, progress=False)
    assert result.metadata["agent"] == "_RecordingModel"
    state0, starts0, det = model.calls[0]
    assert state0 is None and starts0.tolist() == [True, True] and det is True
    # Every later call gets the previous state and no start flag, even across inner episodes.
    for k, (state, starts, _) in enumerate(model.calls[1:], start=1):
        assert state == ("h", k) and not starts.any()
    assert len(model.calls) > TINY_EPISODES  # the lifetime spans several inner episodes


def test_recurrent_ppo_agent_end_to_end():
    sb3_contrib = pytest.importorskip("sb3_contrib")
    env = gym.make(TINY_ID)
    model = sb3_contrib.RecurrentPPO(
        "MultiInputLstmPolicy",
        env,
        n_steps=16,
        batch_size=16,
        seed=0,
        device="cpu",
        policy_kwargs={"lstm_hidden_size": 8, "net_arch": [8]},
    )
    results = [evaluate(SB3Agent(model), TINY_ID, num_lifetimes=2, seed=0, progress=False) for _ in range(2)]
    assert results[0].returns.shape == (2, TINY_EPISODES)
    assert results[0] == results[1]


XLAND_IDS = ("CICRL/XLand-NS-v0", "CICRL/XLand-ABLoop-v0")


@pytest.mark.parametrize("env_id", XLAND_IDS)
def test_real_xland_ids_evaluate_deterministically(env_id):
    kwargs = {"episodes": 7, "split": "test"}
    runs = [
        evaluate(
            RandomAgent(spaces.Discrete(6)),
            env_id,
            num_lifetimes=3,
            seed=0,
            env_kwargs=kwargs,
            num_envs=n,
            progress=False,
        )
        for n in (3, 2)
    ]
    assert runs[0] == runs[1]
    result = runs[0]
    assert result.returns.shape == (3, 7)
    assert ((result.returns >= 0) & (result.returns <= 1)).all()
    if env_id.endswith("ABLoop-v0"):  # A A A B B B A: A recurs without being a first encounter
        m = result.dynamics
        assert (m[:, 6] == m[:, 0]).all() and (m[:, 3] != m[:, 0]).all()
        assert result.switch_mask[:, [3, 6]].all()


def test_native_vector_entry_point_gives_the_sync_result():
    vector = pytest.importorskip("cicrl_bench.xland.vector")
    spec = gym.spec("CICRL/XLand-NS-v0")
    native = gym.envs.registration.EnvSpec(
        id=spec.id, entry_point=spec.entry_point, kwargs=dict(spec.kwargs), vector_entry_point=vector.XLandVectorEnv
    )
    kwargs = {"episodes": 4, "split": "test"}
    runs = [
        evaluate(
            RandomAgent(spaces.Discrete(6)), env, num_lifetimes=5, seed=1, env_kwargs=kwargs, num_envs=3, progress=False
        )
        for env in (native, spec.id)
    ]
    assert runs[0] == runs[1]


def test_same_step_autoreset_keeps_every_lifetimes_last_episode():
    # With same-step autoreset the ending step's info is the next lifetime's; the last episode
    # must come from final_info, not be dropped.
    kwargs = {"episodes": 3, "split": "test"}
    agent = lambda: RandomAgent(spaces.Discrete(6))  # noqa: E731
    next_step = evaluate(
        agent(), "CICRL/XLand-NS-v0", num_lifetimes=3, seed=2, env_kwargs=kwargs, num_envs=2, progress=False
    )
    same_step = evaluate(
        agent(),
        "CICRL/XLand-NS-v0",
        num_lifetimes=3,
        seed=2,
        num_envs=2,
        progress=False,
        env_kwargs={**kwargs, "autoreset_mode": "SameStep"},
    )
    assert same_step.returns.shape == (3, 3)
    assert same_step.records == next_step.records


def _disabled_autoreset_vector(num_envs, **kwargs):
    return gym.vector.SyncVectorEnv(
        [lambda: TinyEnv(**kwargs) for _ in range(num_envs)], autoreset_mode=gym.vector.AutoresetMode.DISABLED
    )


def test_unsupported_autoreset_mode_is_an_error():
    spec = gym.envs.registration.EnvSpec(id=TINY_ID, entry_point=TinyEnv, vector_entry_point=_disabled_autoreset_vector)
    with pytest.raises(ValueError, match="autoreset_mode"):
        evaluate(RandomAgent(spaces.Discrete(3)), spec, num_lifetimes=2, seed=0, num_envs=2, progress=False)
