"""Write the shipped Kinetix-NS test physics ``levels/kinetix/physics/test_profiles.json`` (deterministic).

Usage: ``python scripts/make_kinetix_test_physics.py [--count 64] [--seed 20250301]``. Draws
``count`` profiles from the CICRL paper's Table 4 exactly as training does
(:func:`cicrl_bench.kinetix.physics.sample_profile`) and writes their values out for 12 body
slots. Changing the output requires bumping
:data:`cicrl_bench.kinetix.profile_set.TEST_PHYSICS_VERSION`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cicrl_bench.kinetix.physics import sample_profile
from cicrl_bench.kinetix.profile_set import TEST_PHYSICS_VERSION, profiles_to_json

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=64)
    parser.add_argument("--seed", type=int, default=20250301)
    parser.add_argument("--out", type=Path, default=ROOT / "levels" / "kinetix" / "physics" / "test_profiles.json")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    doc = profiles_to_json(
        [sample_profile(rng) for _ in range(args.count)], seed=args.seed, version=TEST_PHYSICS_VERSION
    )
    head = {k: v for k, v in doc.items() if k != "profiles"}
    lines = [json.dumps(p, separators=(",", ":")) for p in doc["profiles"]]
    text = json.dumps(head, separators=(", ", ": "))[:-1] + ', "profiles": [\n' + ",\n".join(lines) + "\n]}\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out} ({len(lines)} profiles)")


if __name__ == "__main__":
    main()
