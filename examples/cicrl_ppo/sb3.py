"""stable-baselines3 pieces for lifetime envs: the TstepEncoder as a features extractor, progress lines,
and the train-then-evaluate body of the RecurrentPPO examples.

``MultiInputLstmPolicy`` flattens a ``Dict`` observation into floats by default, which turns XLand's
tile and colour ids into magnitudes. The extractors here undo stable-baselines3's preprocessing
(one-hot ``Discrete`` entries, images scaled to [0, 1] and moved channel-first) and hand the inputs
to the CICRL paper's TstepEncoder of :mod:`.models`: embeddings for ids, the A.2.1 CNN for pixels.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

import cicrl_bench
from cicrl_bench.evaluation import EvaluationResult, SB3Agent, evaluate

from .models import PixelTstepEncoder, XLandTstepEncoder
from .progress import Progress, duration


def _index(one_hot: torch.Tensor) -> torch.Tensor:
    """The index ``[N]`` of stable-baselines3's one-hot encoding (``[N, n]`` or ``[N, 1, n]``) of a ``Discrete``."""
    return one_hot.argmax(dim=-1).reshape(one_hot.shape[0])


class XLandFeaturesExtractor(BaseFeaturesExtractor):
    """XLand-NS ``Dict`` observations -> ``features_dim`` features: tile and colour embeddings and a
    2×2 CNN over the view, previous-action embedding, previous reward, episode-start flag."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 128):
        super().__init__(observation_space, features_dim)
        view, prev = observation_space["obs"], observation_space["prev_action"]
        if not isinstance(view, spaces.Box) or not isinstance(prev, spaces.Discrete) or view.shape[-1] != 2:
            raise ValueError(f"XLandFeaturesExtractor needs XLand observations, got {observation_space}")
        high = np.asarray(view.high).reshape(-1, 2).max(axis=0)
        self.encoder = XLandTstepEncoder(view.shape, int(high[0]) + 1, int(high[1]) + 1, int(prev.n) - 1, features_dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.encoder.features(
            observations["obs"],  # ids, as floats: XLand's id view is not an image to stable-baselines3
            _index(observations["prev_action"]),
            observations["prev_reward"],
            _index(observations["episode_start"]),
        )


class PixelFeaturesExtractor(BaseFeaturesExtractor):
    """Kinetix-NS pixel ``Dict`` observations -> ``features_dim`` features: the A.2.1 CNN (8×8 stride 4,
    4×4 stride 2), the previous action through a linear layer, previous reward, episode-start flag."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 256):
        super().__init__(observation_space, features_dim)
        image, prev = observation_space["obs"], observation_space["prev_action"]
        if not isinstance(image, spaces.Box) or not isinstance(prev, spaces.Box) or len(image.shape) != 3:
            raise ValueError(f"PixelFeaturesExtractor needs Kinetix pixel observations, got {observation_space}")
        # stable-baselines3 hands images channel-first; the encoder is built from the channel-last shape
        shape = tuple(image.shape) if image.shape[-1] == 3 else (*image.shape[1:], image.shape[0])
        self.encoder = PixelTstepEncoder(shape, int(np.prod(prev.shape)), features_dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.encoder.features(
            observations["obs"],  # [N, 3, H, W] in [0, 1] after stable-baselines3's preprocessing
            observations["prev_action"],
            observations["prev_reward"],
            _index(observations["episode_start"]),
        )


class ProgressCallback(BaseCallback):
    """One plain progress line every ``interval`` seconds: steps, steps/s, ETA, and the mean return
    and success of the inner episodes finished since the last line."""

    def __init__(self, total_timesteps: int, label: str, interval: float = 10.0):
        super().__init__()
        self.total, self.label, self.interval = total_timesteps, label, interval
        self.returns: list[float] = []
        self.successes: list[bool] = []

    def _on_training_start(self) -> None:
        self.progress = Progress(self.total, self.label, interval=self.interval)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            if info.get("episode_done") and "episode_return" in info:
                self.returns.append(float(info["episode_return"]))
                self.successes.append(bool(info["episode_success"]))
        extra = ""
        if self.returns:
            extra = f"inner-episode return {np.mean(self.returns):.3f} success {np.mean(self.successes):.2f}"
        if self.progress.update(self.num_timesteps, extra):
            self.returns.clear()
            self.successes.clear()
        return True

    def _on_training_end(self) -> None:
        self.progress.update(self.num_timesteps, force=True)


@dataclass
class RecurrentPPOArgs:
    """The flags of the RecurrentPPO examples; each example overrides the defaults of its domain."""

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


def train_and_evaluate(args: RecurrentPPOArgs, extractor: type[BaseFeaturesExtractor]) -> EvaluationResult:
    """Train RecurrentPPO with the TstepEncoder ``extractor`` on ``split="train"``, then score the
    frozen policy on ``split="test"`` with the CICRL protocol; prints progress and the metrics."""
    torch.set_num_threads(args.torch_threads)
    gym.register_envs(cicrl_bench)
    env_kwargs = {**json.loads(args.env_kwargs), "episodes": args.episodes}

    # -- training on procedural rulesets / levels --------------------------------------------------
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
            "features_extractor_class": extractor,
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

    # -- evaluation on the test split: frozen weights, memory across the whole lifetime ------------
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
    return result
