"""Train a sequence policy with PPO on a lifetime env, then score it with the CICRL protocol on the test split.

The policy is the CICRL paper's architecture (appendix A.2) at CPU scale: a TstepEncoder (XLand:
tile and colour embeddings, a small CNN, previous-action embedding, previous reward; Kinetix:
the pixel CNN), one of three causal backbones (``--backbone gru | gdn | transformer``, the
middle one the gated delta rule) and actor-critic heads. Training (``cicrl_ppo.ppo``) steps
XLand through its native vector env with truncated BPTT, the state reset only where a lifetime
ends. The trained, frozen policy is then evaluated on each ``--eval-env-ids`` ID with
``split="test"`` (held-out rulesets or levels); each result is saved as JSON with its
``cicrl-bench report`` (bootstrap CIs, PNG curves) beside it.

Writes into ``--out``: ``args.json``, ``train_log.csv`` (one row per update), ``checkpoint.pt``,
``eval/<ID>.json`` and ``eval/<ID>/*.png``. Needs the ``examples`` and ``plot`` extras.

    python examples/sequence_policy_adapter.py --backbone gru --total-timesteps 2000000 \\
        --eval-env-ids CICRL/XLand-NS-v0,CICRL/XLand-Static-v0 --out runs/gru
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cicrl_ppo.agent import evaluate_policy
from cicrl_ppo.flags import parse_flags
from cicrl_ppo.ppo import Args, env_kwargs_of, train
from cicrl_ppo.progress import duration

from cicrl_bench import cli


@dataclass
class AdapterArgs(Args):
    """Training (:class:`cicrl_ppo.ppo.Args`) plus the evaluation of the trained policy."""

    eval_env_ids: str = field(default="", metadata={"help": "comma-separated test ids (default: the training id)"})
    eval_lifetimes: int = field(default=64, metadata={"help": "test lifetimes per id"})
    eval_seed: int = field(default=0, metadata={"help": "test lifetime k is reset with eval_seed + k"})
    eval_workers: int = field(default=0, metadata={"help": "shard the evaluation over this many processes"})
    report: bool = field(default=True, metadata={"help": "write the cicrl-bench report PNGs"})


def main() -> None:
    args = parse_flags(AdapterArgs, description=__doc__.splitlines()[0])
    trained = train(args)
    print(f"trained {trained.global_step:,} steps in {duration(trained.wall_s)} ({trained.steps_per_s:,.0f} steps/s)")

    out = Path(args.out) / "eval"
    for env_id in [e.strip() for e in (args.eval_env_ids or args.env_id).split(",") if e.strip()]:
        name = env_id.rsplit("/", 1)[-1]
        path = out / f"{name}.json"
        result = evaluate_policy(
            trained.policy,
            env_id,
            env_kwargs_of(args, "test"),
            lifetimes=args.eval_lifetimes,
            seed=args.eval_seed,
            name=f"{args.backbone}-ppo",
            out=path,
            workers=args.eval_workers,
        )
        print(f"{env_id} (test split): {result.num_lifetimes} lifetimes")
        print(result.table())
        print(f"wrote {path}")
        if args.report:
            cli.main(["report", str(path), "--out-dir", str(out / name)])


if __name__ == "__main__":
    main()
