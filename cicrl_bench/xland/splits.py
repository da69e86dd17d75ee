"""The shipped, versioned XLand-NS test split: fixed rulesets per preset, never used for training.

``levels/xland/<preset>.json`` holds ``{"version": SPLIT_VERSION, "preset": <preset>,
"rulesets": [Ruleset.to_dict(), ...]}``; ``scripts/make_xland_test_split.py`` regenerates it.
Training samplers pass ``exclude=test_uids()`` to :func:`~cicrl_bench.xland.generator.sample_ruleset`.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from .._checks import check_choice, show
from ..resources import levels_dir, read_json
from .generator import PRESETS
from .ruleset import Ruleset

SPLIT_VERSION = "1"


def split_path(preset: str) -> Path:
    """Where the test split of ``preset`` lives."""
    return levels_dir() / "xland" / f"{check_choice('preset', preset, PRESETS)}.json"


@cache
def load_test_split(preset: str) -> tuple[Ruleset, ...]:
    """The test rulesets of ``preset`` (read once, then cached). A malformed file raises
    ``ValueError`` naming the file and the bad field."""
    path = split_path(preset)
    data = read_json(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object at the top level, got {type(data).__name__}")
    if data.get("version") != SPLIT_VERSION:
        raise ValueError(f"{path}: field 'version' is {show(data.get('version'))}, expected {SPLIT_VERSION!r}")
    if data.get("preset") != preset:
        raise ValueError(f"{path}: field 'preset' is {show(data.get('preset'))}, expected {preset!r}")
    items = data.get("rulesets")
    if not isinstance(items, list) or not items:
        raise ValueError(f"{path}: field 'rulesets' must be a non-empty list, got {show(items)}")
    out = []
    for i, item in enumerate(items):
        try:
            out.append(Ruleset.from_dict(item))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: rulesets[{i}]: {exc}") from None
    return tuple(out)


@cache
def test_uids() -> frozenset[int]:
    """The uids of every preset's test rulesets."""
    return frozenset(rs.uid for preset in PRESETS for rs in load_test_split(preset))
