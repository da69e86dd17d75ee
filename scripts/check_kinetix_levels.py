"""Check the Kinetix-NS level files: render each first frame, replay each stored solution.

Usage (from the checkout root): ``PYTHONPATH=. python scripts/check_kinetix_levels.py OUT_DIR
[LEVEL.json ...]`` (default: every
file in ``levels/kinetix``). Writes ``OUT_DIR/<name>.png`` (first frame, 256 px) and prints
one line per level: size, steps the solution needs (or how it failed), the outcome of doing
nothing and of the solution started one step late. Exits 1 if any solution fails.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from cicrl_bench.kinetix.controllers import replay_solution, run_policy
from cicrl_bench.kinetix.level import load
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.render import PixelRenderer
from cicrl_bench.kinetix.simulator import ACTION_LOW, Simulation

LEVEL_DIR = Path(__file__).resolve().parents[1] / "levels" / "kinetix"
ZERO = np.zeros(ACTION_LOW.shape)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path, help="folder for the first-frame PNGs")
    parser.add_argument("levels", nargs="*", type=Path, help="level files (default: levels/kinetix/*.json)")
    args = parser.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    failed = 0
    print(f"{'level':18s} size  solution  idle  one-step-late")
    for path in args.levels or sorted(LEVEL_DIR.glob("*.json")):
        level = load(path)
        sim = Simulation(level, PhysicsProfile(level.physics))
        Image.fromarray(PixelRenderer(sim, 256).pixels()).save(args.out_dir / f"{level.name}.png")
        reward, ok, steps = replay_solution(level)
        idle, _, _ = run_policy(level, lambda sim: ZERO)
        late, _, late_steps = replay_solution(level, delay=1)
        failed += not ok
        shown = f"{steps} steps" if ok else f"FAIL {reward:+.0f}"
        print(f"{level.name:18s} {level.size:4s}  {shown:9s} {idle:+.0f}    {late:+.0f} ({late_steps})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
