"""Regenerate the XLand-NS test split ``levels/xland/<preset>.json`` (deterministic).

Usage: ``python scripts/make_xland_test_split.py [--count 64] [--seed 20240601]``. Each preset
gets ``count`` distinct solvable rulesets drawn from its own seeded stream. Changing the output
requires bumping :data:`cicrl_bench.xland.splits.SPLIT_VERSION`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cicrl_bench.xland.generator import PRESETS, sample_ruleset
from cicrl_bench.xland.splits import SPLIT_VERSION

ROOT = Path(__file__).resolve().parent.parent


def make_split(preset: str, count: int, seed: int) -> dict:
    """The split document of ``preset``: ``count`` distinct rulesets from seed ``(seed, index)``."""
    index = sorted(PRESETS).index(preset)
    rng = np.random.default_rng([seed, index])
    seen: set[int] = set()
    rulesets = []
    while len(rulesets) < count:
        rs = sample_ruleset(rng, preset, exclude=frozenset(seen))
        seen.add(rs.uid)
        rulesets.append(rs.to_dict())
    return {"version": SPLIT_VERSION, "preset": preset, "seed": seed, "rulesets": rulesets}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=64)
    parser.add_argument("--seed", type=int, default=20240601)
    parser.add_argument("--out", type=Path, default=ROOT / "levels" / "xland")
    args = parser.parse_args()
    if args.count < 1:
        parser.error(f"--count must be a positive int, got {args.count}")
    args.out.mkdir(parents=True, exist_ok=True)
    for preset in PRESETS:
        doc = make_split(preset, args.count, args.seed)
        path = args.out / f"{preset}.json"
        lines = [json.dumps(r, separators=(",", ":")) for r in doc["rulesets"]]
        head = {k: v for k, v in doc.items() if k != "rulesets"}
        text = json.dumps(head, separators=(", ", ": "))[:-1] + ', "rulesets": [\n' + ",\n".join(lines) + "\n]}\n"
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path} ({len(lines)} rulesets)")


if __name__ == "__main__":
    main()
