"""Physics stress for Kinetix-NS: every shipped level under the corners of Table 4, random actions.

Usage (from the checkout root): ``PYTHONPATH=. python scripts/kinetix_stress.py [--steps 5000]
[--levels NAME ...] [--profiles K]``. For each level and each of the 72 profiles of
:func:`cicrl_bench.kinetix.physics.corner_profiles` (or the first ``K``), plays ``--steps``
world steps of uniformly random actions through :class:`~cicrl_bench.kinetix.world.KinetixWorld`
(symbolic observations; a pixel frame is drawn at the end of every inner episode), starting a
new inner episode whenever one ends. It checks that nothing raises, that every observation lies
in the observation space (so is finite) and every reward is finite, that a step flagged
``nonfinite`` ends its inner episode, and that every step not flagged leaves the state inside
the simulator's bounds. Prints one line per level (episodes, blow-ups, worst profile) and exits
1 on any failure.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path

import numpy as np

from cicrl_bench.kinetix.physics import PhysicsProfile, corner_profiles
from cicrl_bench.kinetix.render import PixelRenderer
from cicrl_bench.kinetix.simulator import ANGULAR_VELOCITY_BOUND, POSITION_BOUNDS, STATE_RECORD, VELOCITY_BOUND
from cicrl_bench.kinetix.world import KinetixWorld
from cicrl_bench.resources import levels_dir


def state_in_bounds(sim) -> bool:
    """The simulator's blow-up rule, restated: every moving body finite and inside the bounds."""
    lo, hi = POSITION_BOUNDS
    for offset, body in zip(sim.state_offset, sim.bodies):
        if body.body_type == body.STATIC:
            continue
        angle, x, y, vx, vy, w = sim.state[offset : offset + STATE_RECORD]
        if not (
            np.isfinite(angle)
            and lo <= x <= hi
            and lo <= y <= hi
            and abs(vx) <= VELOCITY_BOUND
            and abs(vy) <= VELOCITY_BOUND
            and abs(w) <= ANGULAR_VELOCITY_BOUND
        ):
            return False
    return True


def stress(path: Path | str, profile: PhysicsProfile, steps: int, seed: int = 0) -> dict[str, int]:
    """Play ``steps`` random world steps of the level at ``path`` under ``profile``; raise on a failed check."""
    world = KinetixWorld(split="test", levels=[str(path)], obs_mode="symbolic")
    rng = np.random.default_rng(seed)
    world.begin_lifetime(rng)
    space = world.observation_space
    counts = {"episodes": 0, "blowups": 0}
    done = True
    for _ in range(steps):
        if done:
            obs = world.reset_world(profile, rng)
            counts["episodes"] += 1
            assert space.contains(obs), "observation outside the space at reset"
        obs, reward, done, _success, extra = world.step_world(rng.uniform(world.action_space.low, 1.0))
        assert space.contains(obs) and np.isfinite(reward), f"non-finite observation or reward {reward!r}"
        if extra.get("nonfinite"):
            assert done, "a blow-up did not end the inner episode"
            counts["blowups"] += 1
        else:
            assert state_in_bounds(world.sim), "state outside the bounds without a blow-up flag"
        if done:
            frame = PixelRenderer(world.sim, 64).pixels()
            assert frame.shape == (64, 64, 3)
    return counts


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--levels", nargs="*", help="level names (default: every shipped level)")
    parser.add_argument("--profiles", type=int, default=None, help="only the first K corner profiles")
    args = parser.parse_args(argv)
    folder = levels_dir() / "kinetix"
    paths = [folder / f"{n}.json" for n in args.levels] if args.levels else sorted(folder.glob("*.json"))
    profiles = corner_profiles()[: args.profiles]
    failures = 0
    print(f"{len(paths)} levels x {len(profiles)} corner profiles x {args.steps} random steps")
    for path in paths:
        episodes = blowups = worst = worst_k = 0
        for k, profile in enumerate(profiles):
            try:
                counts = stress(path, profile, args.steps, seed=k)
            except Exception:
                failures += 1
                print(f"FAIL {path.stem} profile {k}: {profile}")
                traceback.print_exc()
                continue
            episodes += counts["episodes"]
            blowups += counts["blowups"]
            if counts["blowups"] > worst:
                worst, worst_k = counts["blowups"], k
        print(f"{path.stem:16s} episodes {episodes:7d}  blow-ups {blowups:6d}  (most: {worst} under profile {worst_k})")
    print("all checks passed" if not failures else f"{failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
