"""Memory growth of one environment over many steps (resident set size, from /proc).

python benchmarks/memory.py [--steps 1000000] [--env CICRL/XLand-NS-v0]
"""

from __future__ import annotations

import argparse
import gc
import resource

import gymnasium as gym

import cicrl_bench  # noqa: F401


def rss_mb() -> float:
    """Current resident set size in MB (Linux /proc; falls back to the peak RSS)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--env", default="CICRL/XLand-NS-v0")
    parser.add_argument("--env-kwargs", default="{}", help="JSON dict of make() kwargs")
    parser.add_argument("--warmup", type=int, default=100_000, help="steps before the baseline reading")
    args = parser.parse_args()
    import json

    env = gym.make(args.env, **json.loads(args.env_kwargs))
    env.reset(seed=0)
    sample = env.action_space.sample
    env.action_space.seed(0)
    for _ in range(args.warmup):
        if env.step(sample())[2]:
            env.reset()
    gc.collect()
    start = rss_mb()
    marks = []
    for i in range(1, args.steps + 1):
        if env.step(sample())[2]:
            env.reset()
        if i % (args.steps // 10) == 0:
            gc.collect()
            marks.append(rss_mb())
    print(
        f"{args.env}: RSS after {args.warmup:,} warm-up steps {start:.1f} MB; every {args.steps // 10:,} steps: "
        + ", ".join(f"{m:.1f}" for m in marks)
    )
    print(f"growth over {args.steps:,} steps: {marks[-1] - start:+.2f} MB")


if __name__ == "__main__":
    main()
