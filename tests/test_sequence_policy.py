"""The sequence-policy example package (``examples/cicrl_ppo``): backbones, memory across inner
episodes, the PPO loop's reproducibility, the evaluation adapter and the stable-baselines3 extractors."""

from __future__ import annotations

import concurrent.futures as cf
import io
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))

from cicrl_ppo import ppo  # noqa: E402
from cicrl_ppo.agent import SequencePolicyAgent  # noqa: E402
from cicrl_ppo.flags import parse_flags  # noqa: E402
from cicrl_ppo.models import (  # noqa: E402
    BACKBONES,
    ActorCritic,
    CausalAttentionLayer,
    GatedDeltaNetLayer,
    as_tensors,
    make_backbone,
    reset_state,
)
from support import ToyDomain  # noqa: E402

from cicrl_bench import evaluate  # noqa: E402
from cicrl_bench.lifetime import LifetimeEnv  # noqa: E402
from cicrl_bench.metrics import bootstrap_ci  # noqa: E402
from cicrl_bench.schedules import FixedSwitching  # noqa: E402

XLAND = "CICRL/XLand-NS-v0"


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _double_state(state):
    return tuple(s.double() if s.is_floating_point() else s for s in state)


def _resets(length: int, batch: int) -> torch.Tensor:
    """Lifetime starts mid-sequence: env 1 at step 5, env 2 at two consecutive steps."""
    resets = torch.zeros(length, batch, dtype=torch.bool)
    resets[5, 1] = True
    resets[40, 2] = resets[41, 2] = True
    return resets


def _stepwise(backbone, x, state, resets):
    initial = _double_state(backbone.initial_state(x.shape[1]))
    outputs = []
    for t in range(x.shape[0]):
        state = reset_state(state, initial, resets[t])
        y, state = backbone.step(x[t], state)
        outputs.append(y)
    return torch.stack(outputs), state


# -- backbones ---------------------------------------------------------------------------------------
def _delta_rule(q, k, v, beta, alpha):
    """The recurrence exactly as the CICRL paper writes it: S_t = S_{t-1} α_t (I − β_t k_t k_tᵀ) + β_t v_t k_tᵀ."""
    d = q.shape[-1]
    s = torch.zeros(d, d, dtype=q.dtype)
    outputs = []
    for t in range(q.shape[0]):
        kt = k[t][:, None]
        s = s @ (alpha[t] * (torch.eye(d, dtype=q.dtype) - beta[t] * kt @ kt.T)) + beta[t] * v[t][:, None] @ kt.T
        outputs.append(s @ q[t])
    return torch.stack(outputs), s


def test_delta_rule_chunk_form_is_the_papers_recurrence():
    gen = torch.Generator().manual_seed(0)
    length, d = 20, 6
    q, k, v = (torch.randn(length, d, generator=gen, dtype=torch.double) for _ in range(3))
    k = torch.nn.functional.normalize(k, dim=-1)
    beta = torch.rand(length, generator=gen, dtype=torch.double)
    alpha = 0.5 + 0.5 * torch.rand(length, generator=gen, dtype=torch.double)
    expected_o, expected_s = _delta_rule(q, k, v, beta, alpha)

    def batched(x):  # [B=1, H=1, T, ...]
        return x[None, None]

    o, s = GatedDeltaNetLayer._chunk(
        batched(q), batched(k), batched(v), batched(beta), batched(alpha.log()),
        torch.zeros(1, 1, length, dtype=torch.long), torch.zeros(1, 1, d, d, dtype=torch.double),
    )  # fmt: skip
    torch.testing.assert_close(o[0, 0], expected_o)
    torch.testing.assert_close(s[0, 0], expected_s)


@pytest.mark.parametrize("name", BACKBONES)
def test_sequence_form_agrees_with_step_form(name):
    """Across chunk boundaries (T=70 > the delta rule's 32-step chunks, > the 16-step context), with
    lifetime resets inside the sequence, from a state built by earlier steps."""
    torch.manual_seed(0)
    length, batch, d = 70, 3, 16
    backbone = make_backbone(name, d, layers=2, heads=2, context=16).double()
    state = _double_state(backbone.initial_state(batch))
    for _ in range(9):
        _, state = backbone.step(torch.randn(batch, d, dtype=torch.double), state)
    x = torch.randn(length, batch, d, dtype=torch.double)
    resets = _resets(length, batch)
    y_seq, s_seq = backbone.forward_sequence(x, state, resets)
    y_step, s_step = _stepwise(backbone, x, state, resets)
    torch.testing.assert_close(y_seq, y_step)
    for a, b in zip(s_seq, s_step):
        torch.testing.assert_close(a, b)
    # two calls carrying the state give the one-call result (truncated BPTT chunks chain up)
    y1, s1 = backbone.forward_sequence(x[:33], state, resets[:33])
    y2, _ = backbone.forward_sequence(x[33:], s1, resets[33:])
    torch.testing.assert_close(torch.cat([y1, y2]), y_seq)


def test_transformer_is_causal_and_windowed():
    torch.manual_seed(0)
    layer = CausalAttentionLayer(16, heads=2, context=8).double()
    x = torch.randn(30, 2, 16, dtype=torch.double)
    no_resets = torch.zeros(30, 2, dtype=torch.bool)
    state = _double_state(layer.initial_state(2))
    y, _ = layer.forward_sequence(x, state, no_resets)
    changed = x.clone()
    changed[12] += 1.0
    y2, _ = layer.forward_sequence(changed, state, no_resets)
    assert torch.equal(y[:12], y2[:12])  # no earlier output sees a later input
    assert not torch.allclose(y[12:20], y2[12:20])  # the next `context` outputs do
    assert torch.equal(y[20:], y2[20:])  # and nothing beyond the window


def test_gdn_state_forgets_at_lifetime_start():
    torch.manual_seed(0)
    layer = GatedDeltaNetLayer(16, heads=2).double()
    x = torch.randn(12, 2, 16, dtype=torch.double)
    resets = torch.zeros(12, 2, dtype=torch.bool)
    resets[6] = True
    fresh = _double_state(layer.initial_state(2))
    y, _ = layer.forward_sequence(x, fresh, resets)
    y_tail, _ = layer.forward_sequence(x[6:], fresh, torch.zeros(6, 2, dtype=torch.bool))
    torch.testing.assert_close(y[6:], y_tail)  # after a reset, nothing of the earlier steps remains


# -- memory across inner episodes, reset at the lifetime's end ---------------------------------------
def _tiny_args(tmp_path, **overrides) -> ppo.Args:
    values = dict(
        env_id=XLAND, episodes=2, num_envs=4, num_steps=32, bptt=16, num_minibatches=2,
        total_timesteps=4 * 32 * 2, d_model=16, out=str(tmp_path), log_interval=1e9,
        env_kwargs='{"preset": "trivial", "max_steps": 12}',
    )  # fmt: skip
    values.update(overrides)
    return ppo.Args(**values)


def test_rollout_resets_state_only_where_a_lifetime_ends(tmp_path):
    """Training replays each chunk from its stored state with resets at lifetime starts only; the
    replay reproduces the acting log-probabilities exactly, and resetting at inner-episode starts
    as well would not (so the state did survive them while acting)."""
    torch.manual_seed(0)
    args = _tiny_args(tmp_path, num_steps=96, bptt=32)
    envs = ppo.make_train_envs(args, args.num_envs)
    policy = ppo.make_policy(args, envs.single_observation_space, envs.single_action_space).eval()
    rollout = ppo.Rollout(envs, policy, args.num_steps, args.bptt, seed=0)
    rollout.collect(policy)
    rollout.collect(policy)  # the second rollout starts from a carried, non-initial state
    envs.close()
    starts = rollout.obs["episode_start"].bool()
    inner = starts & ~rollout.resets
    assert rollout.resets[1:].equal(rollout.dones[:-1])  # a reset exactly after each lifetime's end
    assert rollout.resets.any() and inner.any()  # both kinds of boundary occur in this rollout

    seq_obs, seq, start = rollout.sequences()
    with torch.no_grad():
        params, values, _ = policy.forward_sequence(seq_obs, start, seq["resets"])
        torch.testing.assert_close(policy.distribution(params).log_prob(seq["actions"]), seq["logprobs"])
        torch.testing.assert_close(values, seq["values"])
        wrong = seq["resets"] | seq_obs["episode_start"].bool()
        params, _, _ = policy.forward_sequence(seq_obs, start, wrong)
        logprobs = policy.distribution(params).log_prob(seq["actions"])
    after_inner = rollout.sequences(mark=inner.float())[1]["mark"].cumsum(0) > 0
    assert not torch.allclose(logprobs[after_inner], seq["logprobs"][after_inner])


def test_agent_keeps_memory_across_inner_episodes():
    torch.manual_seed(0)
    envs = gym.make_vec(XLAND, 2, vectorization_mode="vector_entry_point", episodes=3, preset="trivial", max_steps=5)
    policy = ActorCritic(envs.single_observation_space, envs.single_action_space, d_model=16)
    agent = SequencePolicyAgent(policy, envs.single_action_space)
    obs, _ = envs.reset(seed=0)
    agent.reset(2, [0, 1])
    for _ in range(5):  # env 0's first inner episode ends within its 5-step limit
        obs, *_ = envs.step(agent.act(obs))
        if obs["episode_start"][0]:
            break
    assert obs["episode_start"][0] == 1
    before = agent.state
    agent.act(obs)
    with torch.no_grad():
        _, _, carried = policy.step(as_tensors(obs), before)
        _, _, fresh = policy.step(as_tensors(obs), policy.initial_state(2))
    for s, c in zip(agent.state, carried):
        torch.testing.assert_close(s, c)
    assert not torch.allclose(agent.state[0][0], fresh[0][0])  # env 0 did not start from a blank state
    envs.close()


# -- the PPO loop --------------------------------------------------------------------------------------
def test_fixed_seed_training_is_reproducible(tmp_path):
    small = dict(num_envs=2, num_steps=16, bptt=8, total_timesteps=2 * 16 * 3)  # three updates
    first = ppo.train(_tiny_args(tmp_path / "a", **small), stream=io.StringIO())
    again = ppo.train(_tiny_args(tmp_path / "b", **small), stream=io.StringIO())
    other = ppo.train(_tiny_args(tmp_path / "c", seed=1, **small), stream=io.StringIO())
    assert len(first.history) == 3
    keys = ("policy_loss", "value_loss", "entropy", "approx_kl", "episode_return")
    assert [[r[k] for k in keys] for r in first.history] == [[r[k] for k in keys] for r in again.history]
    for (name, a), b in zip(first.policy.state_dict().items(), again.policy.state_dict().values()):
        assert torch.equal(a, b), name
    assert not all(
        torch.equal(a, b) for a, b in zip(first.policy.state_dict().values(), other.policy.state_dict().values())
    )


def test_checkpoint_round_trip(tmp_path):
    trained = ppo.train(_tiny_args(tmp_path, backbone="gdn"), stream=io.StringIO())
    policy, args = ppo.load_policy(tmp_path / "checkpoint.pt")
    assert args == trained.args
    for a, b in zip(policy.state_dict().values(), trained.policy.state_dict().values()):
        assert torch.equal(a, b)
    log = (tmp_path / "train_log.csv").read_text().splitlines()
    assert log[0].split(",") == list(ppo.LOG_FIELDS) and len(log) == 3  # header + one row per update


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"backbone": "lstm"}, "backbone must be one of"),
        ({"num_steps": 40}, "multiple of bptt"),
        ({"num_minibatches": 3}, "must divide"),
        ({"total_timesteps": 10}, "cover one update"),
        ({"env_kwargs": "[1]"}, "JSON object"),
    ],
)
def test_bad_arguments_are_named(tmp_path, overrides, message):
    with pytest.raises(ValueError, match=message):
        ppo.check_args(_tiny_args(tmp_path, **overrides))


def test_flags_cover_every_field():
    args = parse_flags(ppo.Args, ["--backbone", "gdn", "--learning-rate", "3e-4", "--no-norm-adv", "--num-envs", "8"])
    assert (args.backbone, args.learning_rate, args.norm_adv, args.num_envs) == ("gdn", 3e-4, False, 8)
    assert parse_flags(ppo.Args, []) == ppo.Args()


# -- evaluation adapter ------------------------------------------------------------------------------
def test_agent_results_do_not_depend_on_sharding():
    torch.manual_seed(0)
    env = gym.make(XLAND, episodes=2)
    policy = ActorCritic(env.observation_space, env.action_space, d_model=16)
    agent = SequencePolicyAgent(policy, env.action_space)
    env_kwargs = {"episodes": 2, "split": "test", "max_steps": 8}
    kwargs = dict(num_lifetimes=4, seed=3, env_kwargs=env_kwargs, num_envs=2, progress=False)
    serial = evaluate(agent, XLAND, **kwargs)
    with cf.ThreadPoolExecutor(2) as pool:
        sharded = evaluate(agent, XLAND, executor=pool, shards=2, **kwargs)
    assert sharded == serial


def test_agent_runs_torch_on_one_thread_per_worker():
    env = gym.make(XLAND)
    agent = SequencePolicyAgent(ActorCritic(env.observation_space, env.action_space, d_model=16), env.action_space)
    torch.set_num_threads(2)
    agent.reset(1, [0])
    assert torch.get_num_threads() == 1


def test_continuous_actions_are_clipped_to_the_box():
    torch.manual_seed(0)
    env = gym.make("CICRL/Kinetix-NS-v0", episodes=1, image_size=32)
    policy = ActorCritic(env.observation_space, env.action_space, d_model=16)
    with torch.no_grad():
        policy.log_std[-1].bias.fill_(2.0)  # wide samples: many fall outside the box
    agent = SequencePolicyAgent(policy, env.action_space)
    obs, _ = env.reset(seed=0)
    batch = {k: np.asarray(v)[None] for k, v in obs.items()}
    agent.reset(1, [0])
    actions = np.concatenate([agent.act(batch) for _ in range(20)])
    assert actions.shape == (20, 6) and actions.dtype == np.float32
    assert np.all(actions >= env.action_space.low) and np.all(actions <= env.action_space.high)
    assert np.any(actions == env.action_space.low) or np.any(actions == env.action_space.high)
    env.close()


# -- stable-baselines3 features extractors ------------------------------------------------------------
def test_sb3_extractors_read_what_the_encoders_read():
    pytest.importorskip("stable_baselines3")
    from cicrl_ppo.sb3 import PixelFeaturesExtractor, XLandFeaturesExtractor
    from stable_baselines3.common.preprocessing import preprocess_obs

    for env_id, kwargs, extractor_cls in (
        (XLAND, {}, XLandFeaturesExtractor),
        ("CICRL/Kinetix-NS-v0", {"image_size": 32}, PixelFeaturesExtractor),
    ):
        env = gym.make(env_id, **kwargs)
        obs, _ = env.reset(seed=0)
        obs, *_ = env.step(env.action_space.sample())
        space = env.observation_space
        batch = {k: np.asarray(v)[None] for k, v in obs.items()}
        sb3_space, sb3_batch = space, batch
        if extractor_cls is PixelFeaturesExtractor:  # stable-baselines3 moves images channel-first
            image = space["obs"]
            chw = gym.spaces.Box(0, 255, (image.shape[2], *image.shape[:2]), np.uint8)
            sb3_space = gym.spaces.Dict({**space.spaces, "obs": chw})
            sb3_batch = {**batch, "obs": batch["obs"].transpose(0, 3, 1, 2)}
        torch.manual_seed(0)
        extractor = extractor_cls(sb3_space, features_dim=32)
        tensors = {k: torch.as_tensor(v) for k, v in sb3_batch.items()}
        if extractor_cls is XLandFeaturesExtractor:  # Discrete entries come as [N, 1] from the buffers
            tensors = {k: v.reshape(1, 1) if k in ("prev_action", "episode_start") else v for k, v in tensors.items()}
        features = extractor(preprocess_obs(tensors, sb3_space))
        expected = extractor.encoder(as_tensors(batch))
        torch.testing.assert_close(features, expected)
        env.close()


# -- in-context learning on a toy lifetime env -------------------------------------------------------
class _BanditLifetimes(LifetimeEnv):
    """Which of 4 arms pays changes every 4 inner episodes of 3 steps (3 phases, each a new arm, in a
    12-episode lifetime): memory of the last paying arm is all that helps (``split`` is accepted for
    the PPO loop and ignored)."""

    def __init__(self, *, episodes=12, schedule=None, split="train"):
        schedule = FixedSwitching(4) if schedule is None else schedule
        super().__init__(ToyDomain(arms=4, length=3), episodes=episodes, schedule=schedule)


BANDIT = "CICRLTest/BanditLifetimes-v0"
if BANDIT not in gym.registry:
    gym.register(BANDIT, entry_point=_BanditLifetimes)


@pytest.mark.slow
def test_ppo_learns_to_use_its_context(tmp_path):
    """A GRU trained on the non-stationary bandit repeats the arm that paid: later episodes of a
    phase beat its first one (Δ_Adapt) by far, which only memory across inner episodes allows.
    (γ = 0.8 keeps this env's returns, one reward every few steps, near 1.)"""
    args = _tiny_args(
        tmp_path, env_id=BANDIT, env_kwargs="{}", episodes=12, num_envs=32, num_steps=64, bptt=32,
        num_minibatches=32, total_timesteps=32 * 64 * 30, d_model=32, gamma=0.8,
    )  # fmt: skip
    trained = ppo.train(args, stream=io.StringIO())
    agent = SequencePolicyAgent(trained.policy, gym.spaces.Discrete(4))
    result = evaluate(agent, BANDIT, num_lifetimes=64, seed=0, env_kwargs={"episodes": 12}, progress=False)
    low, _ = bootstrap_ci(result.returns, result.dynamics)["delta_adapt"]
    assert low > 0.15, result.metrics
