"""RecurrentPPO (sb3-contrib) on XLand-NS, then the CICRL evaluation protocol on the held-out test rulesets.

One lifetime (25 inner episodes whose ruleset changes every U{1..10} episodes, unannounced) is one
gymnasium episode, so the LSTM's memory is reset only when a lifetime ends and carries across inner
episodes: this is what lets a recurrent policy adapt in context. The features extractor is the
CICRL paper's XLand TstepEncoder (``cicrl_ppo.sb3.XLandFeaturesExtractor``): tile and colour ids
are embedded, not read as magnitudes. Training uses procedural rulesets (``split="train"``);
evaluation runs frozen weights on the shipped test split and reports ZS-Return, Seq-Return,
Δ_In-Context, Δ_Switch and Δ_Adapt (paper section 4.3).

Every hyper-parameter below is a command-line flag (``--help`` lists them with their defaults).
The PPO coefficients follow the paper's Table 5; the scale (environments, rollout length, total
steps) is cut down to run on a laptop CPU. Needs the ``examples`` extra.

    python examples/recurrent_ppo_xland.py --total-timesteps 200000 --out runs/recurrent_ppo_xland.json
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import torch
from cicrl_ppo.flags import parse_flags
from cicrl_ppo.progress import duration
from cicrl_ppo.sb3 import ProgressCallback, XLandFeaturesExtractor
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.env_util import make_vec_env

import cicrl_bench
from cicrl_bench.evaluation import SB3Agent, evaluate


@dataclass
class Args:
    env_id: str = field(default="CICRL/XLand-NS-v0", metadata={"help": "training env id (split='train')"})
    test_env_id: str = field(default="CICRL/XLand-NS-v0", metadata={"help": "evaluation env id (split='test')"})
    env_kwargs: str = field(default='{"preset": "trivial"}', metadata={"help": "JSON object of env kwargs"})
    episodes: int = field(default=25, metadata={"help": "inner episodes per lifetime"})
    seed: int = field(default=0, metadata={"help": "seeds training; test lifetime k is reset with seed + k"})
    total_timesteps: int = field(default=200_000, metadata={"help": "env steps (Table 5: 1e10)"})
    learning_rate: float = field(default=1e-3, metadata={"help": "Table 5"})
    gamma: float = field(default=0.99, metadata={"help": "Table 5"})
    gae_lambda: float = field(default=0.95, metadata={"help": "Table 5"})
    clip_range: float = field(default=0.2, metadata={"help": "Table 5"})
    ent_coef: float = field(default=0.01, metadata={"help": "Table 5"})
    vf_coef: float = field(default=0.5, metadata={"help": "Table 5"})
    max_grad_norm: float = field(default=0.5, metadata={"help": "Table 5"})
    n_epochs: int = field(default=1, metadata={"help": "update epochs (Table 5)"})
    n_minibatches: int = field(default=64, metadata={"help": "minibatches per update (Table 5)"})
    min_batch: int = field(default=32, metadata={"help": "smallest minibatch, in transitions"})
    num_envs: int = field(default=8, metadata={"help": "parallel lifetimes (Table 5: 8192)"})
    n_steps: int = field(default=256, metadata={"help": "rollout per env and update (Table 5: 25600)"})
    lstm_hidden: int = field(default=128, metadata={"help": "LSTM width (the paper's backbones: 256)"})
    features_dim: int = field(default=128, metadata={"help": "TstepEncoder output width"})
    eval_lifetimes: int = field(default=32, metadata={"help": "test lifetimes"})
    eval_num_envs: int = field(default=32, metadata={"help": "test lifetimes run at once"})
    deterministic: bool = field(default=True, metadata={"help": "greedy actions at evaluation"})
    torch_threads: int = field(default=1, metadata={"help": "torch threads"})
    log_interval: float = field(default=10.0, metadata={"help": "seconds between progress lines"})
    out: str = field(default="recurrent_ppo_xland.json", metadata={"help": "evaluation result JSON"})


def main() -> None:
    args = parse_flags(Args, description=__doc__.splitlines()[0])
    torch.set_num_threads(args.torch_threads)
    gym.register_envs(cicrl_bench)
    env_kwargs = {**json.loads(args.env_kwargs), "episodes": args.episodes}

    # -- training on procedural rulesets -----------------------------------------------------------
    train_envs = make_vec_env(
        args.env_id, n_envs=args.num_envs, seed=args.seed, env_kwargs={**env_kwargs, "split": "train"}
    )
    rollout = args.num_envs * args.n_steps
    model = RecurrentPPO(
        "MultiInputLstmPolicy",
        train_envs,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        # Table 5's 64 minibatches, but never minibatches so small that advantage normalisation breaks.
        batch_size=min(rollout, max(args.min_batch, rollout // args.n_minibatches)),
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        clip_range=args.clip_range,
        ent_coef=args.ent_coef,
        vf_coef=args.vf_coef,
        max_grad_norm=args.max_grad_norm,
        policy_kwargs={
            "lstm_hidden_size": args.lstm_hidden,
            "features_extractor_class": XLandFeaturesExtractor,
            "features_extractor_kwargs": {"features_dim": args.features_dim},
        },
        seed=args.seed,
        device="cpu",
    )
    callback = ProgressCallback(args.total_timesteps, f"RecurrentPPO {args.env_id}", interval=args.log_interval)
    model.learn(total_timesteps=args.total_timesteps, callback=callback)
    elapsed = callback.progress.elapsed()
    print(
        f"trained {model.num_timesteps:,} steps in {duration(elapsed)} ({model.num_timesteps / elapsed:,.0f} steps/s)"
    )
    train_envs.close()

    # -- evaluation on the test rulesets: frozen weights, memory across the whole lifetime ------
    result = evaluate(
        SB3Agent(model, deterministic=args.deterministic, name="RecurrentPPO"),
        args.test_env_id,
        num_lifetimes=args.eval_lifetimes,
        seed=args.seed,
        env_kwargs={**env_kwargs, "split": "test"},
        num_envs=min(args.eval_num_envs, args.eval_lifetimes),
    )
    print(result.table())
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    print(f"wrote {result.save(args.out)}")


if __name__ == "__main__":
    main()
