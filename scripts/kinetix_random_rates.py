"""Estimate how often random actions win each Kinetix-NS test level, with many more episodes than the check.

The validity check (``scripts/check_kinetix_levels.py``) gates random play on ``RANDOM_ROLLOUTS`` episodes
per policy and physics with seed 0; this script plays ``--rollouts`` episodes of the same four random cases
(i.i.d. and piecewise-constant actions, under the level's own physics and under its served test profiles)
with another seed and prints each rate with its 95% Wilson upper bound, so a level whose true rate is near
the 10% limit shows up::

    python scripts/kinetix_random_rates.py --rollouts 400 --workers 2 [--level levels/kinetix/x.json]

Run it from the checkout root (``PYTHONPATH=.`` when the package is not installed).
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from cicrl_bench.kinetix.level import load
from cicrl_bench.kinetix.profile_set import feasible_profiles
from cicrl_bench.kinetix.validity import MAX_RANDOM, random_wins
from cicrl_bench.resources import levels_dir

CASES = ("iid/nominal", "iid/served", "piecewise/nominal", "piecewise/served")


def wilson_upper(wins: int, n: int, z: float = 1.96) -> float:
    """Upper end of the Wilson score interval for a binomial rate."""
    p = wins / n
    centre = p + z * z / (2 * n)
    spread = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre + spread) / (1 + z * z / n)


def measure(path: Path, rollouts: int, seed: int) -> tuple[str, dict[str, tuple[int, int]]]:
    level = load(path)
    return level.name, random_wins(level, feasible_profiles(level), rollouts=rollouts, seed=seed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level", type=Path, action="append", help="a level file (repeatable; default: all)")
    parser.add_argument("--rollouts", type=int, default=400, help="episodes per case (default 400)")
    parser.add_argument("--seed", type=int, default=1, help="random-play seed (the check uses 0)")
    parser.add_argument("--workers", type=int, default=1, help="levels measured in parallel processes")
    args = parser.parse_args(argv)
    if args.rollouts < 1:
        parser.error(f"--rollouts must be at least 1, got {args.rollouts}")
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    paths = args.level or sorted((levels_dir() / "kinetix").glob("*.json"))
    print("| level | " + " | ".join(f"{c} % (upper)" for c in CASES) + " |")
    print("|---|" + "---|" * len(CASES))
    over = []
    with ProcessPoolExecutor(args.workers) as pool:
        jobs = [pool.submit(measure, p, args.rollouts, args.seed) for p in paths]
        for job in jobs:
            name, wins = job.result()
            cells = [f"{100 * w / n:.1f} ({100 * wilson_upper(w, n):.1f})" for w, n in (wins[c] for c in CASES)]
            print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
            if any(w / n > MAX_RANDOM for w, n in wins.values()):
                over.append(name)
    print(f"\nabove {MAX_RANDOM:.0%} in some case: {', '.join(over) or 'none'}", file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    raise SystemExit(main())
