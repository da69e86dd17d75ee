"""Wall time of ``evaluate`` at its default batch size against the former fixed ``num_envs=8``.

Runs the README's evaluate snippet (random agent, ``CICRL/XLand-NS-v0``, test split, small preset)
both ways in one process and checks that both give the same result::

    python benchmarks/evaluate_defaults.py --lifetimes 256
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import cicrl_bench
from cicrl_bench import RandomAgent, evaluate

ENV_ID = "CICRL/XLand-NS-v0"
ENV_KWARGS = {"split": "test", "preset": "small"}


def timed(num_envs: int | None, lifetimes: int) -> tuple[float, cicrl_bench.EvaluationResult]:
    agent = RandomAgent(gym.make(ENV_ID).action_space)
    start = time.perf_counter()
    result = evaluate(
        agent, ENV_ID, num_lifetimes=lifetimes, seed=0, env_kwargs=ENV_KWARGS, num_envs=num_envs, progress=False
    )
    return time.perf_counter() - start, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lifetimes", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=2, help="best of this many runs each")
    args = parser.parse_args()
    best: dict[str, float] = {}
    results = {}
    for _ in range(args.repeats):
        for name, num_envs in (("num_envs=8 (former default)", 8), ("default (automatic)", None)):
            seconds, results[name] = timed(num_envs, args.lifetimes)
            best[name] = min(best.get(name, float("inf")), seconds)
    reference = best["num_envs=8 (former default)"]
    print(f"{ENV_ID} {ENV_KWARGS}, random agent, {args.lifetimes} lifetimes x 25 episodes (best of {args.repeats})")
    for name, seconds in best.items():
        print(f"  {name:<30} {seconds:8.2f} s   {reference / seconds:5.2f}x")
    same = len({repr(r.records) for r in results.values()}) == 1
    print(f"  same result: {same}")
    if not same:
        raise SystemExit("the batch size changed the result")


if __name__ == "__main__":
    main()
