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

from dataclasses import dataclass, field

from cicrl_ppo.flags import parse_flags
from cicrl_ppo.sb3 import RecurrentPPOArgs, XLandFeaturesExtractor, train_and_evaluate


@dataclass
class Args(RecurrentPPOArgs):
    env_id: str = field(default="CICRL/XLand-NS-v0", metadata={"help": "training env id (split='train')"})
    test_env_id: str = field(default="CICRL/XLand-NS-v0", metadata={"help": "evaluation env id (split='test')"})
    env_kwargs: str = field(default='{"preset": "trivial"}', metadata={"help": "JSON object of env kwargs"})
    total_timesteps: int = field(default=200_000, metadata={"help": "env steps (Table 5: 1e10)"})
    num_envs: int = field(default=8, metadata={"help": "parallel lifetimes (Table 5: 8192)"})
    n_steps: int = field(default=256, metadata={"help": "rollout per env and update (Table 5: 25600)"})
    features_dim: int = field(default=128, metadata={"help": "TstepEncoder output width"})
    eval_num_envs: int = field(default=32, metadata={"help": "test lifetimes run at once"})
    out: str = field(default="recurrent_ppo_xland.json", metadata={"help": "evaluation result JSON"})


def main() -> None:
    train_and_evaluate(parse_flags(Args, description=__doc__.splitlines()[0]), XLandFeaturesExtractor)


if __name__ == "__main__":
    main()
