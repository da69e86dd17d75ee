"""evaluate(), the agent adapters and EvaluationResult, on a tiny lifetime env defined here.

The tiny env lives in ``support.py`` (importable as ``support:CICRLTest/Tiny-v0`` by workers).
"""

import concurrent.futures as cf
import json
import math
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from support import TINY_EPISODES, TINY_ID, TinyEnv, TinyOracle, context_policy

import cicrl_bench
from cicrl_bench import progress as progress_module
from cicrl_bench.evaluation import (
    CallableAgent,
    EvaluationResult,
    RandomAgent,
    SB3Agent,
    evaluate,
    runner,
)
from cicrl_bench.evaluation.agents import agent_seed
from cicrl_bench.evaluation.result import SCHEMA_PATH, ResultError
from cicrl_bench.evaluation.runner import BATCH_MEMORY_BUDGET, MAX_NATIVE_BATCH, SYNC_BATCH, auto_num_envs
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
    with pytest.raises(ValueError, match=r"lifetime 0 has episodes \[0, 1, 2, 4, 5\], expected 0..5"):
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


@pytest.mark.slow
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


# -- loading hostile or broken results files ------------------------------------------------------
@pytest.fixture(scope="module")
def saved_doc():
    result = evaluate(RandomAgent(spaces.Discrete(3)), TINY_ID, num_lifetimes=2, seed=0, progress=False)
    return result.to_json_dict()


def _write(path, doc):
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"[" * 100_000, "nested too deeply"),
        (b'{"format": ' + b"7" * 5000 + b"}", "not valid JSON"),
        (bytes(range(256)) * 4, "not UTF-8"),
        (b'{"format": NaN}', "not valid JSON"),
        (b'{"format": 1, "format": 2}', "duplicate key"),
    ],
)
def test_load_refuses_malformed_files_with_its_own_error_naming_the_file(tmp_path, content, match):
    bad = tmp_path / "bad.json"
    bad.write_bytes(content)
    with pytest.raises(ResultError, match=rf"bad\.json.*{match}"):
        EvaluationResult.load(bad)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d["records"][0].__setitem__(2, 2**63), "dynamics_id"),
        (lambda d: d["records"][0].__setitem__(4, 10**400), "episode_return"),
        (lambda d: d["records"][0].__setitem__(5, 0), "length"),
        (lambda d: d["records"][0].__setitem__(0, -1), "lifetime -1"),
        (lambda d: d["metadata"].__setitem__("num_lifetimes", 10**9), "only 12 episode records"),
        (lambda d: d["metadata"].__setitem__("seed", "0"), "seed"),
        (lambda d: d["metadata"].pop("env_id"), "env_id"),
        (lambda d: d["metadata"].__setitem__("label", 3), "label"),
        (lambda d: d["metrics"].__setitem__("delta_adapt", 0.123), "delta_adapt.*disagrees"),
        (lambda d: d["metrics"].__setitem__("seq_return", None), "seq_return.*disagrees"),
        (lambda d: d["metrics"].__setitem__("zs_return", "high"), "zs_return"),
        (lambda d: d.__setitem__("format_version", True), "format_version"),
        (lambda d: d.__setitem__("records", {"a": 1}), "records"),
    ],
)
def test_load_validates_every_field_and_recomputes_the_metrics(tmp_path, saved_doc, edit, match):
    doc = json.loads(json.dumps(saved_doc))
    edit(doc)
    with pytest.raises(ResultError, match=rf"bad\.json: .*{match}"):
        EvaluationResult.load(_write(tmp_path / "bad.json", doc))


def test_load_of_a_directory_or_missing_file_is_an_os_error_naming_it(tmp_path):
    with pytest.raises(IsADirectoryError, match=str(tmp_path)):
        EvaluationResult.load(tmp_path)
    with pytest.raises(FileNotFoundError, match="missing"):
        EvaluationResult.load(tmp_path / "missing.json")


def test_saved_results_follow_the_shipped_json_schema(tmp_path, saved_doc):
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    result = evaluate(
        CallableAgent(context_policy),
        TINY_ID,
        num_lifetimes=3,
        seed=1,
        env_kwargs={"schedule": "static"},  # Δ_Switch undefined: stored as null
        metadata={"label": "ctx"},
        progress=False,
    )
    path = result.save(tmp_path / "r.json")
    jsonschema.validate(json.loads(path.read_text()), schema)
    # Whatever the schema refuses, the loader refuses too.
    for edit in (
        lambda d: d.pop("records"),
        lambda d: d["records"][0].append(1),
        lambda d: d["records"][0].__setitem__(3, 1),
        lambda d: d["metadata"].__setitem__("num_lifetimes", 0),
        lambda d: d["metrics"].__setitem__("extra", 1.0),
        lambda d: d.__setitem__("format", "other"),
        lambda d: d.__setitem__("format_version", 2),
    ):
        doc = json.loads(json.dumps(saved_doc))
        edit(doc)
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(doc, schema)
        with pytest.raises(ResultError):
            EvaluationResult.from_json_dict(doc)


def test_save_replaces_a_file_whole_and_refuses_a_directory(tmp_path):
    result = evaluate(RandomAgent(spaces.Discrete(3)), TINY_ID, num_lifetimes=2, seed=0, progress=False)
    path = tmp_path / "r.json"
    path.write_text("old contents")
    result.save(path)
    assert EvaluationResult.load(path) == result
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary file left behind
    with pytest.raises(IsADirectoryError):
        result.save(tmp_path)


def test_extra_metadata_is_stored_and_cannot_override_the_standard_keys():
    agent = RandomAgent(spaces.Discrete(3))
    result = evaluate(agent, TINY_ID, num_lifetimes=1, seed=0, metadata={"label": "mine", "run": 2}, progress=False)
    assert result.metadata["label"] == "mine" and result.metadata["run"] == 2 and result.label == "mine"
    with pytest.raises(ValueError, match="seed"):
        evaluate(agent, TINY_ID, num_lifetimes=1, seed=0, metadata={"seed": 3}, progress=False)
    with pytest.raises(TypeError, match="label"):
        evaluate(agent, TINY_ID, num_lifetimes=1, seed=0, metadata={"label": 3}, progress=False)


# -- the agent protocol ---------------------------------------------------------------------------
class _OneArgumentReset:
    """A third-party agent written to the ``reset(num_envs)`` form of the protocol."""

    def __init__(self):
        self.resets = []

    def reset(self, num_envs):
        self.resets.append(num_envs)

    def act(self, observations):
        return context_policy(observations)


class _OptionalSeedsReset(_OneArgumentReset):
    def reset(self, num_envs, seeds=None):
        self.resets.append(list(seeds))


class _BadReset(_OneArgumentReset):
    def reset(self):
        pass


def test_both_documented_reset_forms_are_accepted():
    one = _OneArgumentReset()
    result = evaluate(one, TINY_ID, num_lifetimes=5, seed=3, num_envs=2, progress=False)
    assert one.resets == [2, 2, 1]
    reference = evaluate(CallableAgent(context_policy), TINY_ID, num_lifetimes=5, seed=3, progress=False)
    np.testing.assert_array_equal(result.returns, reference.returns)
    seeded = _OptionalSeedsReset()
    evaluate(seeded, TINY_ID, num_lifetimes=3, seed=3, num_envs=2, progress=False)
    assert seeded.resets == [[3, 4], [5]]


def test_a_reset_of_neither_form_fails_before_any_lifetime_runs():
    with pytest.raises(TypeError, match=r"_BadReset: reset\(\) must accept reset\(num_envs, seeds\)"):
        evaluate(_BadReset(), TINY_ID, num_lifetimes=1, seed=0, progress=False)


def test_random_agent_blocks_give_the_actions_of_one_sample_per_step():
    agent = RandomAgent(spaces.Discrete(5, start=2))
    agent.reset(2, [7, 8])
    got = np.array([agent.act({}) for _ in range(3 * RandomAgent.BLOCK + 5)])
    for slot, seed in enumerate([7, 8]):
        space = spaces.Discrete(5, start=2)
        space.seed(agent_seed(seed))
        np.testing.assert_array_equal(got[:, slot], [space.sample() for _ in range(len(got))])
    assert got.dtype == np.int64


def test_sb3_agent_runs_torch_on_one_thread_unless_told_otherwise():
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        SB3Agent(_RecordingModel()).reset(1, [0])
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        SB3Agent(_RecordingModel(), torch_threads=None).reset(1, [0])
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    with pytest.raises(ValueError, match="torch_threads"):
        SB3Agent(_RecordingModel(), torch_threads=0)


# -- batching and progress ------------------------------------------------------------------------
def test_default_batches_fill_native_vector_envs_and_stay_bounded():
    small = spaces.Box(0, 1, (5, 5, 2), np.uint8)
    assert auto_num_envs(256, native=True, observation_space=small) == 256
    assert auto_num_envs(10**6, native=True, observation_space=small) == MAX_NATIVE_BATCH
    assert auto_num_envs(256, native=False, observation_space=small) == SYNC_BATCH
    assert auto_num_envs(3, native=False, observation_space=small) == 3
    huge = spaces.Dict({"obs": spaces.Box(0, 1, (1024, 1024, 3), np.float32)})  # 12 MiB a frame
    assert auto_num_envs(256, native=True, observation_space=huge) == BATCH_MEMORY_BUDGET // (8 * 12 * 2**20)


def test_native_ids_default_to_one_batch_of_every_lifetime(monkeypatch):
    sizes = []
    original = runner.make_envs

    def spy(env_id, num_envs, env_kwargs, needs_env_access):
        sizes.append(num_envs)
        return original(env_id, num_envs, env_kwargs, needs_env_access)

    monkeypatch.setattr(runner, "make_envs", spy)
    kwargs = {"episodes": 2, "split": "test"}
    result = evaluate(
        RandomAgent(spaces.Discrete(6)),
        "CICRL/XLand-NS-v0",
        num_lifetimes=40,
        seed=0,
        env_kwargs=kwargs,
        progress=False,
    )
    assert sizes == [1, 40]  # the probe, then all 40 lifetimes at once
    same = evaluate(
        RandomAgent(spaces.Discrete(6)),
        "CICRL/XLand-NS-v0",
        num_lifetimes=40,
        seed=0,
        env_kwargs=kwargs,
        num_envs=7,
        progress=False,
    )
    assert result == same


def test_progress_counts_inner_episodes_and_lifetimes_with_rate_and_eta(capsys, monkeypatch):
    monkeypatch.setattr(progress_module, "DEFAULT_INTERVAL", 0.0)  # a line at every update
    evaluate(RandomAgent(spaces.Discrete(3)), TINY_ID, num_lifetimes=4, seed=0, num_envs=2, progress=True)
    lines = capsys.readouterr().err.splitlines()
    assert "\r" not in "".join(lines)
    done = [int(line.split(": ")[1].split("/")[0]) for line in lines]
    assert done == sorted(done) and done[-1] == 4 * TINY_EPISODES and len(set(done)) > 4  # per episode, not per batch
    assert "4/4 lifetimes" in lines[-1] and "episodes/s" in lines[-1]
    assert any("ETA" in line for line in lines[:-1])


class _SlowContextAgent:
    """The context policy, 40 ms a step: shards last long enough for progress to arrive mid-way."""

    def act(self, observations):
        time.sleep(0.04)
        return context_policy(observations)


def test_sharded_progress_arrives_from_the_workers_as_episodes_finish(capsys, monkeypatch):
    monkeypatch.setattr(progress_module, "DEFAULT_INTERVAL", 0.0)
    monkeypatch.setattr(progress_module.Reporter, "every", 0.0)
    with cf.ThreadPoolExecutor(max_workers=2) as pool:
        result = evaluate(_SlowContextAgent(), TINY_ID, num_lifetimes=6, seed=0, executor=pool, shards=2, progress=True)
    serial = evaluate(CallableAgent(context_policy), TINY_ID, num_lifetimes=6, seed=0, progress=False)
    assert result.records == serial.records
    lines = capsys.readouterr().err.splitlines()
    done = [int(line.split(": ")[1].split("/")[0]) for line in lines]
    assert done[-1] == 6 * TINY_EPISODES and "6/6 lifetimes" in lines[-1]
    assert any(n % (3 * TINY_EPISODES) for n in done)  # counts between whole shards: reported as episodes end


def test_the_documented_example_is_a_valid_results_file(repo_root, tmp_path):
    text = (repo_root / "docs" / "results-format.md").read_text()
    example = text.split("```json\n")[1].split("```")[0]
    path = tmp_path / "example.json"
    path.write_text(example)
    result = EvaluationResult.load(path)
    assert result.returns.shape == (1, 2) and math.isnan(result.metrics["delta_switch"])
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(json.loads(example), json.loads(SCHEMA_PATH.read_text()))
