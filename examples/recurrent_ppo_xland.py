"""RecurrentPPO on XLand-NS, then the CICRL evaluation protocol on the held-out test rulesets.

One lifetime (25 inner episodes whose ruleset changes every U{1..10} episodes, unannounced) is one
gymnasium episode, so the LSTM's memory is reset only when a lifetime ends and carries across inner
episodes: this is what lets a recurrent policy adapt in context. Training uses procedurally sampled
rulesets (``split="train"``); evaluation runs frozen weights on the shipped test split and reports
ZS-Return, Seq-Return, Δ_In-Context, Δ_Switch and Δ_Adapt (paper section 4.3).

The PPO coefficients follow the paper's Table 5 (XLand-MiniGrid column); the scale (environments,
rollout length, total steps) is cut down to run on a laptop CPU. Needs the ``examples`` extra:
``pip install 'cicrl-bench[examples]'``.

    python examples/recurrent_ppo_xland.py --total-timesteps 200000 --out results.json
"""

import argparse
import time

import gymnasium as gym
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.env_util import make_vec_env

import cicrl_bench
from cicrl_bench.evaluation import SB3Agent, evaluate

# -- hyper-parameters ------------------------------------------------------------------------------
TRAIN_ENV_ID = "CICRL/XLand-NS-v0"
TEST_ENV_ID = "CICRL/XLand-NS-v0"
EPISODES = 25  # inner episodes per lifetime
SEED = 0
TOTAL_TIMESTEPS = 200_000  # Table 5: 1e10
LEARNING_RATE = 1e-3  # Table 5
GAMMA = 0.99  # Table 5
GAE_LAMBDA = 0.95  # Table 5
CLIP_RANGE = 0.2  # Table 5
ENT_COEF = 0.01  # Table 5
VF_COEF = 0.5  # Table 5
MAX_GRAD_NORM = 0.5  # Table 5
N_EPOCHS = 1  # Table 5: update epochs
N_MINIBATCHES = 64  # Table 5
MIN_BATCH = 32
NUM_ENVS = 8  # Table 5: 8192 parallel environments
N_STEPS = 256  # rollout per env and update; Table 5: 25600 with a TBPTT horizon of 256
LSTM_HIDDEN = 128  # the paper's backbones use d_model = 256
EVAL_LIFETIMES = 32
EVAL_NUM_ENVS = 8


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--total-timesteps", type=int, default=TOTAL_TIMESTEPS)
    p.add_argument("--episodes", type=int, default=EPISODES)
    p.add_argument("--num-envs", type=int, default=NUM_ENVS)
    p.add_argument("--n-steps", type=int, default=N_STEPS)
    p.add_argument("--lstm-hidden", type=int, default=LSTM_HIDDEN)
    p.add_argument("--eval-lifetimes", type=int, default=EVAL_LIFETIMES)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--out", default="recurrent_ppo_xland.json", help="evaluation result JSON")
    return p.parse_args()


def main():
    args = parse_args()
    gym.register_envs(cicrl_bench)

    # -- training on procedural rulesets -----------------------------------------------------------
    train_envs = make_vec_env(
        TRAIN_ENV_ID,
        n_envs=args.num_envs,
        seed=args.seed,
        env_kwargs={"split": "train", "episodes": args.episodes},
    )
    rollout = args.num_envs * args.n_steps
    model = RecurrentPPO(
        "MultiInputLstmPolicy",
        train_envs,
        learning_rate=LEARNING_RATE,
        n_steps=args.n_steps,
        # Table 5's 64 minibatches, but never minibatches so small that advantage normalisation breaks.
        batch_size=min(rollout, max(MIN_BATCH, rollout // N_MINIBATCHES)),
        n_epochs=N_EPOCHS,
        gamma=GAMMA,
        gae_lambda=GAE_LAMBDA,
        clip_range=CLIP_RANGE,
        ent_coef=ENT_COEF,
        vf_coef=VF_COEF,
        max_grad_norm=MAX_GRAD_NORM,
        policy_kwargs={"lstm_hidden_size": args.lstm_hidden},
        seed=args.seed,
        device="cpu",
    )
    start = time.time()
    model.learn(total_timesteps=args.total_timesteps)
    print(f"trained {model.num_timesteps} steps in {time.time() - start:.0f} s")
    train_envs.close()

    # -- evaluation on the test rulesets: frozen weights, memory across the whole lifetime ------
    result = evaluate(
        SB3Agent(model, deterministic=True, name="RecurrentPPO"),
        TEST_ENV_ID,
        num_lifetimes=args.eval_lifetimes,
        seed=args.seed,
        env_kwargs={"split": "test", "episodes": args.episodes},
        num_envs=min(EVAL_NUM_ENVS, args.eval_lifetimes),
    )
    print(result.table())
    print(f"wrote {result.save(args.out)}")


if __name__ == "__main__":
    main()
