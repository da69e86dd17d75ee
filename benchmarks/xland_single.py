"""XLand-NS single env vs Farama Minigrid, random actions, measured in the same process.

    python benchmarks/xland_single.py [--steps 100000]

Needs the ``benchmarks`` extra (``minigrid``) for the reference; without it only XLand-NS is timed.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import cicrl_bench  # noqa: F401  (registers the IDs)
from common import best_rate, row


def stepper(env_id: str, seed: int = 0, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=1_000_003).tolist()

    def run(steps: int) -> None:
        step, reset = env.step, env.reset
        for i in range(steps):
            _, _, terminated, truncated, _ = step(actions[i % len(actions)])
            if terminated or truncated:
                reset()

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    try:
        import minigrid  # noqa: F401

        reference = best_rate(stepper("MiniGrid-Empty-8x8-v0"), args.steps)
        print(row("Farama Minigrid MiniGrid-Empty-8x8-v0", reference))
    except ImportError:
        reference = None
        print("minigrid not installed: pip install -e '.[benchmarks]' for the reference")
    for env_id in ("CICRL/XLand-NS-v0", "CICRL/XLand-Static-v0"):
        print(row(f"{env_id} (single env)", best_rate(stepper(env_id), args.steps), reference))


if __name__ == "__main__":
    main()
