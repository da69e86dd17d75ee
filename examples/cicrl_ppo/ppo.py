"""PPO for sequence policies on lifetime envs, CleanRL style: the hyper-parameters in one dataclass,
then one training loop that reads top to bottom.

Lifetimes run in a vector env with same-step autoreset (XLand IDs through their native vector env,
others through gymnasium's ``SyncVectorEnv``). Each update collects ``num_steps`` steps of every
env; the rollout is cut into chunks of ``bptt`` steps, and each chunk is replayed from the state
the policy had at its start (truncated backpropagation through time). The state is carried across
updates and across inner episodes, and reset only where a lifetime ends (``terminated``), never
on ``episode_start``. Rewards are bootstrapped across inner episodes: the return is that of the
lifetime.

Table 5 of the CICRL paper gives the PPO coefficients used here; its scale (8192 envs, 25,600-step
rollouts, 1e10 steps) is cut down to fit a CPU, and with it the number of minibatches.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

import cicrl_bench

from .models import BACKBONES, ActorCritic, State, as_tensors, index_state, reset_state
from .progress import Progress


@dataclass
class Args:
    """Hyper-parameters of one training run. PPO coefficients are Table 5's; scale is CPU-sized."""

    # -- environment -------------------------------------------------------------------------------
    env_id: str = field(default="CICRL/XLand-NS-v0", metadata={"help": "training env id (split='train')"})
    env_kwargs: str = field(default='{"preset": "trivial"}', metadata={"help": "JSON object of env kwargs"})
    episodes: int = field(default=25, metadata={"help": "inner episodes per lifetime"})
    # -- model -------------------------------------------------------------------------------------
    backbone: str = field(default="gru", metadata={"help": f"one of {', '.join(BACKBONES)}"})
    d_model: int = field(default=128, metadata={"help": "width (the paper: 256)"})
    layers: int = field(default=1, metadata={"help": "backbone layers (the paper: 3)"})
    heads: int = field(default=4, metadata={"help": "heads of gdn / transformer layers (the paper: 4)"})
    context: int = field(default=128, metadata={"help": "transformer context window in steps"})
    # -- PPO ---------------------------------------------------------------------------------------
    total_timesteps: int = field(default=2_000_000, metadata={"help": "env steps (Table 5: 1e10)"})
    learning_rate: float = field(default=1e-3, metadata={"help": "Adam, fixed (Table 5)"})
    num_envs: int = field(default=128, metadata={"help": "parallel lifetimes (Table 5: 8192)"})
    num_steps: int = field(default=256, metadata={"help": "rollout steps per env and update (Table 5: 25600)"})
    bptt: int = field(default=256, metadata={"help": "truncated BPTT horizon (Table 5)"})
    gamma: float = field(default=0.99, metadata={"help": "discount (Table 5)"})
    gae_lambda: float = field(default=0.95, metadata={"help": "GAE λ (Table 5)"})
    clip_coef: float = field(default=0.2, metadata={"help": "PPO clip range (Table 5)"})
    ent_coef: float = field(default=0.01, metadata={"help": "entropy coefficient (Table 5)"})
    vf_coef: float = field(default=0.5, metadata={"help": "value-loss coefficient (Table 5)"})
    max_grad_norm: float = field(default=0.5, metadata={"help": "gradient clipping (Table 5)"})
    update_epochs: int = field(default=1, metadata={"help": "epochs per update (Table 5)"})
    num_minibatches: int = field(default=16, metadata={"help": "minibatches per epoch (Table 5: 64, of 8192 envs)"})
    norm_adv: bool = field(default=True, metadata={"help": "normalise advantages per minibatch"})
    clip_vloss: bool = field(default=True, metadata={"help": "clip the value loss like the policy loss"})
    # -- run ---------------------------------------------------------------------------------------
    seed: int = field(default=0, metadata={"help": "seeds torch, the env resets and the minibatch order"})
    torch_threads: int = field(default=1, metadata={"help": "torch threads (one per worker process)"})
    out: str = field(default="runs/sequence_policy", metadata={"help": "folder for log, checkpoint, results"})
    log_interval: float = field(default=10.0, metadata={"help": "seconds between progress lines"})
    checkpoint_every: int = field(default=50, metadata={"help": "updates between checkpoints"})


def env_kwargs_of(args: Args, split: str) -> dict[str, Any]:
    """The env kwargs of a run on ``split`` ("train" for training, "test" for evaluation)."""
    try:
        extra = json.loads(args.env_kwargs)
    except json.JSONDecodeError as exc:
        raise ValueError(f"env_kwargs must be a JSON object, got {args.env_kwargs!r} ({exc})") from None
    if not isinstance(extra, dict):
        raise ValueError(f"env_kwargs must be a JSON object, got {args.env_kwargs!r}")
    return {**extra, "split": split, "episodes": args.episodes}


def check_args(args: Args) -> None:
    """Raise ``ValueError`` naming the first inconsistent hyper-parameter."""
    if args.backbone not in BACKBONES:
        raise ValueError(f"backbone must be one of {', '.join(BACKBONES)}, got {args.backbone!r}")
    for name in ("d_model", "layers", "heads", "context", "num_envs", "num_steps", "bptt", "update_epochs"):
        if getattr(args, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(args, name)}")
    if args.num_steps % args.bptt:
        raise ValueError(f"num_steps ({args.num_steps}) must be a multiple of bptt ({args.bptt})")
    sequences = args.num_envs * args.num_steps // args.bptt
    if args.num_minibatches < 1 or sequences % args.num_minibatches:
        raise ValueError(
            f"num_minibatches ({args.num_minibatches}) must divide the {sequences} sequences of an update "
            f"(num_envs * num_steps / bptt)"
        )
    if args.total_timesteps < args.num_envs * args.num_steps:
        raise ValueError(
            f"total_timesteps ({args.total_timesteps}) must cover one update of num_envs * num_steps = "
            f"{args.num_envs * args.num_steps} steps"
        )
    env_kwargs_of(args, "train")


def make_train_envs(args: Args, num_envs: int, split: str = "train") -> gym.vector.VectorEnv:
    """``num_envs`` lifetimes with same-step autoreset: natively batched when the id has a vector entry point."""
    gym.register_envs(cicrl_bench)
    kwargs = env_kwargs_of(args, split)
    if gym.spec(args.env_id).vector_entry_point is not None:
        return gym.make_vec(
            args.env_id, num_envs, vectorization_mode="vector_entry_point", autoreset_mode="SameStep", **kwargs
        )
    vector_kwargs = {"autoreset_mode": AutoresetMode.SAME_STEP}
    return gym.make_vec(args.env_id, num_envs, vectorization_mode="sync", vector_kwargs=vector_kwargs, **kwargs)


def make_policy(args: Args, observation_space: spaces.Space, action_space: spaces.Space) -> ActorCritic:
    return ActorCritic(
        observation_space,
        action_space,
        backbone=args.backbone,
        d_model=args.d_model,
        layers=args.layers,
        heads=args.heads,
        context=args.context,
    )


def save_checkpoint(path: Path, policy: ActorCritic, optimizer: torch.optim.Optimizer, args: Args, step: int) -> None:
    torch.save(
        {"model": policy.state_dict(), "optimizer": optimizer.state_dict(), "args": dataclasses.asdict(args),
         "global_step": step},
        path,
    )  # fmt: skip


def load_policy(path: str | Path) -> tuple[ActorCritic, Args]:
    """The policy saved in a checkpoint, with the run's arguments (the spaces come from its env)."""
    blob = torch.load(path, map_location="cpu", weights_only=False)
    args = Args(**blob["args"])
    probe = gym.make(args.env_id, **env_kwargs_of(args, "train"))
    policy = make_policy(args, probe.observation_space, probe.action_space)
    probe.close()
    policy.load_state_dict(blob["model"])
    return policy, args


class _EpisodeStats:
    """Inner episodes finished since the last read: returns, successes, and the returns of the
    first episode of a phase (lifetime start or switch) apart from the rest."""

    def __init__(self) -> None:
        self.returns: list[float] = []
        self.successes: list[bool] = []
        self.first: list[float] = []
        self.later: list[float] = []

    def clear(self) -> None:
        for values in (self.returns, self.successes, self.first, self.later):
            values.clear()

    def add(self, infos: dict[str, Any]) -> None:
        for src in (infos, infos.get("final_info")):
            if not src or "episode_return" not in src:
                continue
            for i in np.flatnonzero(src["_episode_return"]):
                ret = float(src["episode_return"][i])
                self.returns.append(ret)
                self.successes.append(bool(src["episode_success"][i]))
                first = int(src["episode_index"][i]) == 0 or bool(src["switch"][i])
                (self.first if first else self.later).append(ret)

    def read(self) -> dict[str, float]:
        def mean(xs: list) -> float:
            return float(np.mean(xs)) if xs else float("nan")

        row = {
            "episodes": float(len(self.returns)),
            "episode_return": mean(self.returns),
            "success": mean(self.successes),
            "return_first_in_phase": mean(self.first),
            "return_later_in_phase": mean(self.later),
        }
        self.clear()
        return row


LOG_FIELDS = (
    "update", "global_step", "wall_s", "steps_per_s", "episodes", "episode_return", "success",
    "return_first_in_phase", "return_later_in_phase", "policy_loss", "value_loss", "entropy", "approx_kl",
    "clipfrac", "explained_variance",
)  # fmt: skip


class Rollout:
    """``length`` steps of every env of ``envs``, collected by a sequence policy, kept across updates.

    ``resets[t]`` marks the envs whose lifetime starts at step ``t`` (the previous step terminated):
    the policy's state is reset there and nowhere else. ``chunk_states[c]`` is the state just before
    step ``c * horizon``, from which :meth:`sequences` lets training replay every chunk exactly as it
    was acted.
    """

    def __init__(self, envs: gym.vector.VectorEnv, policy: ActorCritic, length: int, horizon: int, seed: int):
        self.envs, self.length, self.horizon = envs, length, horizon
        n = self.num_envs = envs.num_envs
        obs, _ = envs.reset(seed=seed)
        self.next_obs = as_tensors(obs)
        self.next_start = torch.ones(n, dtype=torch.bool)  # the next step begins a lifetime
        self.initial = policy.initial_state(n)
        self.state = self.initial
        space = envs.single_action_space
        self.bounds = (space.low, space.high) if isinstance(space, spaces.Box) else None
        action_shape = tuple(space.shape) if isinstance(space, spaces.Box) else ()
        self.obs = {k: torch.zeros((length, *v.shape), dtype=v.dtype) for k, v in self.next_obs.items()}
        self.actions = torch.zeros((length, n, *action_shape), dtype=torch.float32 if action_shape else torch.long)
        self.logprobs, self.rewards, self.values = (torch.zeros(length, n) for _ in range(3))
        self.dones, self.resets = (torch.zeros(length, n, dtype=torch.bool) for _ in range(2))
        self.chunk_states: list[State] = []
        self.next_value = torch.zeros(n)

    @torch.no_grad()
    def collect(self, policy: ActorCritic, stats: _EpisodeStats | None = None) -> None:
        """Fill the buffer with the next ``length`` steps (sampling actions from torch's generator)."""
        self.chunk_states = []
        for t in range(self.length):
            if t % self.horizon == 0:
                self.chunk_states.append(self.state)
            for key, value in self.next_obs.items():
                self.obs[key][t] = value
            self.resets[t] = self.next_start
            state = reset_state(self.state, self.initial, self.next_start)
            params, value, self.state = policy.step(self.next_obs, state)
            dist = policy.distribution(params)
            action = dist.sample()
            self.actions[t], self.logprobs[t], self.values[t] = action, dist.log_prob(action), value
            env_action = action.numpy() if self.bounds is None else np.clip(action.numpy(), *self.bounds)
            obs, reward, terminated, truncated, infos = self.envs.step(env_action)
            self.rewards[t] = torch.as_tensor(reward, dtype=torch.float32)
            self.dones[t] = torch.as_tensor(terminated | truncated)
            self.next_obs, self.next_start = as_tensors(obs), self.dones[t].clone()
            if stats is not None:
                stats.add(infos)
        _, self.next_value, _ = policy.step(self.next_obs, reset_state(self.state, self.initial, self.next_start))

    def advantages(self, gamma: float, gae_lambda: float) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE advantages and returns over the whole rollout; bootstrapped across inner episodes,
        cut where a lifetime ends."""
        advantages = torch.zeros(self.length, self.num_envs)
        last = torch.zeros(self.num_envs)
        for t in reversed(range(self.length)):
            following = self.next_value if t == self.length - 1 else self.values[t + 1]
            nonterminal = (~self.dones[t]).float()
            delta = self.rewards[t] + gamma * following * nonterminal - self.values[t]
            last = delta + gamma * gae_lambda * nonterminal * last
            advantages[t] = last
        return advantages, advantages + self.values

    def sequences(self, **extra: torch.Tensor) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor], State]:
        """The rollout as ``chunks * num_envs`` sequences of ``horizon`` steps (sequence ``c * n + b``
        is env ``b``'s chunk ``c``): observations, per-step tensors (``extra`` too), start states."""
        chunks, n = self.length // self.horizon, self.num_envs

        def chunked(x: torch.Tensor) -> torch.Tensor:
            x = x.reshape(chunks, self.horizon, n, *x.shape[2:]).transpose(0, 1)
            return x.reshape(self.horizon, chunks * n, *x.shape[3:])

        steps = dict(actions=self.actions, logprobs=self.logprobs, values=self.values, resets=self.resets, **extra)
        start = tuple(torch.cat([cs[i] for cs in self.chunk_states]) for i in range(len(self.initial)))
        return {k: chunked(v) for k, v in self.obs.items()}, {k: chunked(v) for k, v in steps.items()}, start


@dataclass
class Trained:
    """What :func:`train` returns: the policy, its arguments, one log row per update, the timing."""

    policy: ActorCritic
    args: Args
    history: list[dict[str, float]]
    global_step: int
    wall_s: float

    @property
    def steps_per_s(self) -> float:
        return self.global_step / self.wall_s if self.wall_s > 0 else float("nan")


def train(args: Args, stream: TextIO | None = None) -> Trained:
    """Train a sequence policy with PPO as ``args`` say; log, checkpoint and return it."""
    check_args(args)
    stream = stream if stream is not None else sys.stdout
    torch.set_num_threads(args.torch_threads)
    torch.manual_seed(args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "args.json").write_text(json.dumps(dataclasses.asdict(args), indent=2) + "\n")

    envs = make_train_envs(args, args.num_envs)
    policy = make_policy(args, envs.single_observation_space, envs.single_action_space)
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.learning_rate, eps=1e-5)
    rollout = Rollout(envs, policy, args.num_steps, args.bptt, args.seed)
    steps_per_update = args.num_envs * args.num_steps
    num_updates = args.total_timesteps // steps_per_update
    stats = _EpisodeStats()
    history: list[dict[str, float]] = []
    progress = Progress(num_updates * steps_per_update, f"train {args.backbone} {args.env_id}",
                        interval=args.log_interval, stream=stream)  # fmt: skip
    pending: list[dict[str, float]] = []  # rows since the last progress line
    log_file = (out / "train_log.csv").open("w", newline="")
    writer = csv.DictWriter(log_file, fieldnames=LOG_FIELDS)
    writer.writeheader()
    start = time.monotonic()
    try:
        for update in range(1, num_updates + 1):
            policy.eval()
            rollout.collect(policy, stats)
            advantages, returns = rollout.advantages(args.gamma, args.gae_lambda)
            seq_obs, seq, seq_state = rollout.sequences(advantages=advantages, returns=returns)

            # -- PPO on chunks of `bptt` steps, each replayed from its stored start state -------
            policy.train()
            sequences = seq["resets"].shape[1]
            per_batch = sequences // args.num_minibatches
            clipfracs, kls = [], []
            for _ in range(args.update_epochs):
                order = torch.randperm(sequences)
                for m in range(args.num_minibatches):
                    idx = order[m * per_batch : (m + 1) * per_batch]
                    params, new_value, _ = policy.forward_sequence(
                        {k: v[:, idx] for k, v in seq_obs.items()}, index_state(seq_state, idx), seq["resets"][:, idx]
                    )
                    dist = policy.distribution(params)
                    new_logprob = dist.log_prob(seq["actions"][:, idx])
                    entropy = dist.entropy().mean()
                    log_ratio = new_logprob - seq["logprobs"][:, idx]
                    ratio = log_ratio.exp()
                    with torch.no_grad():
                        kls.append(float(((ratio - 1) - log_ratio).mean()))
                        clipfracs.append(float(((ratio - 1.0).abs() > args.clip_coef).float().mean()))
                    adv = seq["advantages"][:, idx]
                    if args.norm_adv:
                        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                    pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                    ret, old_value = seq["returns"][:, idx], seq["values"][:, idx]
                    if args.clip_vloss:
                        clipped = old_value + (new_value - old_value).clamp(-args.clip_coef, args.clip_coef)
                        v_loss = 0.5 * torch.max((new_value - ret) ** 2, (clipped - ret) ** 2).mean()
                    else:
                        v_loss = 0.5 * ((new_value - ret) ** 2).mean()
                    loss = pg_loss - args.ent_coef * entropy + args.vf_coef * v_loss
                    optimizer.zero_grad()
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(policy.parameters(), args.max_grad_norm)
                    optimizer.step()

            # -- log ------------------------------------------------------------------------------
            global_step = update * steps_per_update
            wall = time.monotonic() - start
            var = returns.var()
            row = {
                "update": float(update),
                "global_step": float(global_step),
                "wall_s": wall,
                "steps_per_s": global_step / wall,
                **stats.read(),
                "policy_loss": pg_loss.item(),
                "value_loss": v_loss.item(),
                "entropy": entropy.item(),
                "approx_kl": float(np.mean(kls)),
                "clipfrac": float(np.mean(clipfracs)),
                "explained_variance": float(1 - (returns - rollout.values).var() / var) if var > 0 else float("nan"),
            }
            history.append(row)
            pending.append(row)
            writer.writerow(row)
            log_file.flush()
            if progress.update(global_step, _summary(pending), force=update == num_updates):
                pending = []
            if update % args.checkpoint_every == 0 or update == num_updates:
                save_checkpoint(out / "checkpoint.pt", policy, optimizer, args, global_step)
    finally:
        log_file.close()
        envs.close()
    return Trained(policy.eval(), args, history, num_updates * steps_per_update, time.monotonic() - start)


def _summary(rows: list[dict[str, float]]) -> str:
    """The progress line's tail: inner-episode return and success over ``rows``, weighted by episodes."""
    weights = np.array([r["episodes"] for r in rows])
    if weights.sum() == 0:
        return f"entropy {rows[-1]['entropy']:.2f}"

    def mean(key: str) -> float:
        values = np.array([r[key] for r in rows])
        ok = np.isfinite(values) & (weights > 0)
        return float(np.average(values[ok], weights=weights[ok])) if ok.any() else float("nan")

    return (
        f"return {mean('episode_return'):.3f} success {mean('success'):.2f} (first in phase "
        f"{mean('return_first_in_phase'):.3f}, later {mean('return_later_in_phase'):.3f}) "
        f"entropy {rows[-1]['entropy']:.2f}"
    )
