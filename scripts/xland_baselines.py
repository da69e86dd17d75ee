"""Regenerate the XLand-NS baseline table: random, oracle and the scripted in-context agents.

Usage: ``python scripts/xland_baselines.py [--lifetimes 256] [--seed 0] [--workers N] [--out DIR]``.
Every agent plays ``CICRL/XLand-NS-v0``, ``CICRL/XLand-ABLoop-v0`` and ``CICRL/XLand-Static-v0``
on the test split of the trivial and small presets; each cell of the Markdown table printed on
stdout is a metric with its 95% percentile-bootstrap interval over lifetimes. Lifetime ``k`` is
always seeded ``seed + k``, so the table does not depend on ``--workers``. With ``--out`` every
evaluation is also saved as ``DIR/<env>_<preset>_<agent>.json`` (``cicrl-bench report`` reads it).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import math
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import cicrl_bench
from cicrl_bench.evaluation import RandomAgent, evaluate
from cicrl_bench.metrics import METRIC_KEYS, bootstrap_ci
from cicrl_bench.xland.incontext import AGENTS
from cicrl_bench.xland.oracle import OracleAgent

ENVS = ("CICRL/XLand-NS-v0", "CICRL/XLand-ABLoop-v0", "CICRL/XLand-Static-v0")
PRESETS = ("trivial", "small")
AGENT_NAMES = ("random", "oracle", *AGENTS)
HEADERS = ("success", "ZS", "Seq", "Δ_In-Context", "Δ_Switch", "Δ_Adapt")


def make_agent(name: str, env_id: str, env_kwargs: dict):
    """A fresh agent called ``name`` for ``env_id``."""
    if name == "random":
        env = gym.make(env_id, **env_kwargs)
        try:
            return RandomAgent(env.action_space)
        finally:
            env.close()
    if name == "oracle":
        return OracleAgent()
    return AGENTS[name]()


def success_ci(successes: np.ndarray, n_boot: int, seed: int) -> tuple[float, float]:
    """Percentile-bootstrap 95% interval of the success rate, resampling lifetimes."""
    per_lifetime = successes.mean(axis=1)
    rng = np.random.default_rng(seed)
    means = [per_lifetime[rng.integers(0, len(per_lifetime), len(per_lifetime))].mean() for _ in range(n_boot)]
    low, high = np.quantile(means, [0.025, 0.975])
    return float(low), float(high)


def cell(value: float, ci: tuple[float, float], signed: bool) -> str:
    if not math.isfinite(value):
        return "—"
    fmt = "{:+.3f}" if signed else "{:.3f}"
    return f"{fmt.format(value)} [{fmt.format(ci[0])}, {fmt.format(ci[1])}]".replace("-", "−")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lifetimes", type=int, default=256)
    parser.add_argument("--episodes", type=int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes (1: serial)")
    parser.add_argument("--boot", type=int, default=1000, help="bootstrap replicates")
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=ENVS)
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), choices=PRESETS)
    parser.add_argument("--agents", nargs="+", default=list(AGENT_NAMES), choices=AGENT_NAMES)
    parser.add_argument("--out", type=Path, default=None, help="folder for the evaluation JSON files")
    args = parser.parse_args()
    if args.lifetimes < 1 or args.episodes < 1 or args.workers < 1 or args.boot < 1:
        parser.error("--lifetimes, --episodes, --workers and --boot must be positive")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)

    print(f"cicrl-bench {cicrl_bench.__version__}", file=sys.stderr)
    rows = []
    pool = cf.ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    start = time.monotonic()
    try:
        for env_id in args.envs:
            for preset in args.presets:
                kwargs = {"split": "test", "preset": preset, "episodes": args.episodes}
                for name in args.agents:
                    tic = time.monotonic()
                    result = evaluate(
                        make_agent(name, env_id, kwargs),
                        env_id,
                        num_lifetimes=args.lifetimes,
                        seed=args.seed,
                        env_kwargs=kwargs,
                        executor=pool,
                        progress=False,
                    )
                    took = time.monotonic() - tic
                    print(f"{env_id} {preset} {name}: {took:.1f} s", file=sys.stderr, flush=True)
                    if args.out is not None:
                        result.save(args.out / f"{env_id.split('/')[1]}_{preset}_{name}.json")
                    ci = bootstrap_ci(result.returns, result.dynamics, n_boot=args.boot, seed=args.seed)
                    cells = [
                        cell(float(result.successes.mean()), success_ci(result.successes, args.boot, args.seed), False)
                    ]
                    cells += [cell(result.metrics[k], ci[k], k.startswith("delta")) for k in METRIC_KEYS]
                    rows.append(f"| {env_id} | {preset} | {name} | " + " | ".join(cells) + " |")
    finally:
        if pool is not None:
            pool.shutdown()
    print(f"total {time.monotonic() - start:.0f} s", file=sys.stderr)
    print("| env | preset | agent | " + " | ".join(HEADERS) + " |")
    print("|---|---|---|" + "---|" * len(HEADERS))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
