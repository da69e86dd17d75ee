"""Kinetix-NS overhead: KinetixWorld steps/s per obs mode versus the same scene in raw pymunk.

Run: ``python benchmarks/kinetix_overhead.py [--steps N] [--level NAME]``. Random actions; inner
episodes that end are restarted (restarts are part of the env's cost). The raw baseline builds
the same bodies and joints with the same substeps and only calls ``Space.step``.
"""

from __future__ import annotations

import argparse

import numpy as np

from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.simulator import DT, build_space
from cicrl_bench.kinetix.world import KinetixWorld
from common import best_rate, row


def world_steps_per_second(level: str, obs_mode: str, steps: int, substeps: int) -> float:
    world = KinetixWorld(split="test", levels=[level], obs_mode=obs_mode, substeps=substeps)
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    profile = PhysicsProfile(world.level.physics)
    world.reset_world(profile, rng)
    actions = rng.uniform(world.action_space.low, world.action_space.high, (steps, 6)).astype(np.float32)

    def run(n: int) -> None:
        for a in actions[:n]:
            if world.step_world(a)[2]:
                world.reset_world(profile, rng)

    return best_rate(run, steps)


def raw_steps_per_second(level: str, steps: int, substeps: int) -> float:
    world = KinetixWorld(split="test", levels=[level], obs_mode="symbolic")
    world.begin_lifetime(np.random.default_rng(0))
    space = build_space(world.level, PhysicsProfile(world.level.physics)).space

    def run(n: int) -> None:
        for _ in range(n * substeps):
            space.step(DT)

    return best_rate(run, steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--level", default="example_car")
    parser.add_argument("--substeps", type=int, default=2)
    args = parser.parse_args()
    raw = raw_steps_per_second(args.level, args.steps, args.substeps)
    print(f"level {args.level}, {args.substeps} substeps of 1/60 s per agent step, random actions")
    print(row("raw pymunk (same scene, Space.step only)", raw))
    for mode in ("symbolic", "pixels"):
        sps = world_steps_per_second(args.level, mode, args.steps, args.substeps)
        print(row(f"KinetixWorld obs_mode={mode}", sps, raw) + f"  (overhead x{raw / sps:.1f})")

if __name__ == "__main__":
    main()
