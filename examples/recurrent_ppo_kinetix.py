"""RecurrentPPO (sb3-contrib) on Kinetix-NS pixels, then the CICRL evaluation protocol on the test levels.

One lifetime (25 inner episodes whose physics (gravity, motor and thruster power, friction, ... as
the paper's Table 4) is resampled every U{1..10} episodes, unannounced) is one gymnasium episode,
so the LSTM's memory is reset only when a lifetime ends and carries across inner episodes. The
features extractor is the CICRL paper's Kinetix TstepEncoder (``cicrl_ppo.sb3.PixelFeaturesExtractor``):
the A.2.1 pixel CNN (8×8 stride 4, then 4×4 stride 2), the previous action through a linear layer,
the previous reward. Training uses procedural levels (``split="train"``); evaluation runs frozen
weights on the shipped human-designed levels and reports ZS-Return, Seq-Return, Δ_In-Context,
Δ_Switch and Δ_Adapt. Actions are clipped to the action box (motors in [-1, 1], thrusters in
[0, 1]) before they reach the env.

Every hyper-parameter below is a command-line flag (``--help`` lists them with their defaults).
The PPO coefficients follow the paper's Table 5; the scale (environments, rollout length, total
steps) is cut down to run on a laptop CPU. Needs the ``examples`` extra.

    python examples/recurrent_ppo_kinetix.py --total-timesteps 100000 --out runs/recurrent_ppo_kinetix.json
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cicrl_ppo.flags import parse_flags
from cicrl_ppo.sb3 import PixelFeaturesExtractor, RecurrentPPOArgs, train_and_evaluate


@dataclass
class Args(RecurrentPPOArgs):
    env_id: str = field(default="CICRL/Kinetix-NS-v0", metadata={"help": "training env id (split='train')"})
    test_env_id: str = field(default="CICRL/Kinetix-NS-v0", metadata={"help": "evaluation env id (split='test')"})
    env_kwargs: str = field(default="{}", metadata={"help": "JSON object of env kwargs, e.g. image_size"})
    total_timesteps: int = field(default=100_000, metadata={"help": "env steps (Table 5: 1e9)"})
    num_envs: int = field(default=8, metadata={"help": "parallel lifetimes (Table 5: 1536)"})
    n_steps: int = field(default=256, metadata={"help": "rollout per env and update (Table 5: 12800)"})
    features_dim: int = field(default=256, metadata={"help": "TstepEncoder output width"})
    eval_num_envs: int = field(default=8, metadata={"help": "test lifetimes run at once"})
    out: str = field(default="recurrent_ppo_kinetix.json", metadata={"help": "evaluation result JSON"})


def main() -> None:
    train_and_evaluate(parse_flags(Args, description=__doc__.splitlines()[0]), PixelFeaturesExtractor)


if __name__ == "__main__":
    main()
