"""Plug a custom torch sequence policy (a tiny GRU) into cicrl-bench's evaluation protocol.

The evaluator hands an agent batched ``Dict`` observations and expects batched actions; anything
with ``act(observations)`` (plus an optional ``reset(num_envs, seeds)``) is an agent. This file
shows the three things a sequence model needs to get right:

1. memory spans the whole lifetime: the hidden state is cleared in ``reset`` (a new batch of
   lifetimes), never when ``episode_start`` is 1 (an inner episode starting);
2. the in-context inputs (previous action, previous reward, episode start) are part of the input,
   as in the paper's TstepEncoder;
3. sampling is seeded per lifetime from the seeds ``reset`` receives, so a lifetime's result does
   not depend on how lifetimes are batched or sharded.

The policy here is untrained (or loaded from ``--checkpoint``, a ``state_dict``); train it with
your own loop on the training IDs. Needs torch (the ``examples`` extra).

    python examples/sequence_policy_adapter.py --lifetimes 16 --workers 2
"""

import argparse
import concurrent.futures as cf
import math
import multiprocessing

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import cicrl_bench
from cicrl_bench.evaluation import evaluate
from cicrl_bench.evaluation.agents import agent_seed

# -- hyper-parameters ------------------------------------------------------------------------------
ENV_ID = "CICRL/XLand-NS-v0"
ENV_KWARGS = {"split": "test", "episodes": 25}
SEED = 0
EMBED_DIM = 8  # per view cell channel
HIDDEN = 64  # GRU state
LIFETIMES = 16
NUM_ENVS = 8


class GRUPolicy(nn.Module):
    """Embeds the egocentric view's (tile, colour) ids and the in-context inputs; a GRU cell
    carries the state from step to step; a linear head gives action logits."""

    def __init__(
        self, observation_space: gym.spaces.Dict, n_actions: int, embed_dim: int = EMBED_DIM, hidden: int = HIDDEN
    ):
        super().__init__()
        view = observation_space["obs"]
        self.n_actions = n_actions
        self.hidden = hidden
        self.embed = nn.Embedding(int(view.high.max()) + 1, embed_dim)
        n_prev_actions = observation_space["prev_action"].n
        in_dim = math.prod(view.shape) * embed_dim + n_prev_actions + 2  # + prev reward + episode start
        self.gru = nn.GRUCell(in_dim, hidden)
        self.head = nn.Linear(hidden, n_actions)
        self.n_prev_actions = n_prev_actions

    def forward(self, observations: dict, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        view = torch.as_tensor(np.asarray(observations["obs"]), dtype=torch.long)
        prev_action = torch.as_tensor(np.asarray(observations["prev_action"]), dtype=torch.long)
        prev_reward = torch.as_tensor(np.asarray(observations["prev_reward"]), dtype=torch.float32)
        start = torch.as_tensor(np.asarray(observations["episode_start"]), dtype=torch.float32)[:, None]
        x = torch.cat(
            [
                self.embed(view).flatten(1),
                nn.functional.one_hot(prev_action, self.n_prev_actions).float(),
                prev_reward,
                start,
            ],
            dim=1,
        )
        state = self.gru(x, state)
        return self.head(state), state


class SequencePolicyAgent:
    """The agent protocol around a recurrent torch policy: ``reset`` clears memory and seeds
    per-lifetime sampling; ``act`` steps the policy once for the whole batch."""

    name = "gru-sequence-policy"

    def __init__(self, policy: GRUPolicy, sample: bool = True):
        self.policy = policy.eval()
        self.sample = sample

    def reset(self, num_envs, seeds):
        self.state = torch.zeros(num_envs, self.policy.hidden)
        self.generators = [torch.Generator().manual_seed(agent_seed(s)) for s in seeds]

    @torch.no_grad()
    def act(self, observations):
        logits, self.state = self.policy(observations, self.state)
        if not self.sample:
            return logits.argmax(dim=1).numpy()
        probs = torch.softmax(logits, dim=1)
        return np.array(
            [int(torch.multinomial(p, 1, generator=g)) for p, g in zip(probs, self.generators)], dtype=np.int64
        )


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default=ENV_ID)
    p.add_argument("--episodes", type=int, default=ENV_KWARGS["episodes"])
    p.add_argument("--lifetimes", type=int, default=LIFETIMES)
    p.add_argument("--num-envs", type=int, default=NUM_ENVS)
    p.add_argument("--workers", type=int, default=0, help="shard lifetimes over this many processes")
    p.add_argument("--checkpoint", default=None, help="state_dict to load into the policy")
    p.add_argument("--greedy", action="store_true", help="argmax actions instead of sampling")
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--out", default="sequence_policy.json")
    return p.parse_args()


def main():
    args = parse_args()
    gym.register_envs(cicrl_bench)
    env_kwargs = {**ENV_KWARGS, "episodes": args.episodes}
    probe = gym.make(args.env, **env_kwargs)
    torch.manual_seed(args.seed)
    policy = GRUPolicy(probe.observation_space, probe.action_space.n)
    probe.close()
    if args.checkpoint:
        policy.load_state_dict(torch.load(args.checkpoint, map_location="cpu"))
    agent = SequencePolicyAgent(policy, sample=not args.greedy)

    kwargs = dict(num_lifetimes=args.lifetimes, seed=args.seed, env_kwargs=env_kwargs, num_envs=args.num_envs)
    if args.workers:
        # "spawn": fresh workers, safe with torch's thread pools; the agent is pickled into them.
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=args.workers, mp_context=ctx) as pool:
            result = evaluate(agent, args.env, executor=pool, shards=args.workers, **kwargs)
    else:
        result = evaluate(agent, args.env, **kwargs)
    print(result.table())
    print(f"wrote {result.save(args.out)}")


if __name__ == "__main__":
    main()
