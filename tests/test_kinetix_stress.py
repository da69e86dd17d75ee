"""Physics stress, sampled: every shipped level under some corners of Table 4 with random actions
(the full sweep is ``scripts/kinetix_stress.py``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from cicrl_bench.kinetix import physics as ph
from cicrl_bench.resources import levels_dir

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "kinetix_stress.py"
_spec = importlib.util.spec_from_file_location("kinetix_stress", SCRIPT)
assert _spec is not None and _spec.loader is not None
kinetix_stress = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(kinetix_stress)

LEVELS = sorted((levels_dir() / "kinetix").glob("*.json"))
CORNERS = ph.corner_profiles()


def test_corner_profiles_cover_both_ends_of_every_row_together():
    assert len(CORNERS) == 2**6 + 8
    ends = {n: ph._ends(n) for n in (*ph.CORNER_GLOBALS, "density", "friction", "restitution")}

    def end(profile, name):
        value = {"density": profile.density_scale, "friction": profile.friction, "restitution": profile.restitution}
        value = value[name] if name in value else getattr(profile.globals, name)
        return ends[name].index(value)

    seen = {(a, b, end(p, a), end(p, b)) for p in CORNERS[:64] for a in ends for b in ends if a < b}
    assert len(seen) == 4 * len(ends) * (len(ends) - 1) // 2  # every pair of parameters at all four end pairs


@pytest.mark.parametrize("path", LEVELS, ids=lambda p: p.stem)
def test_shipped_level_survives_sampled_table4_corners(path):
    rng = np.random.default_rng(sum(path.stem.encode()))
    for k in rng.choice(len(CORNERS), size=3, replace=False):
        kinetix_stress.stress(path, CORNERS[int(k)], steps=400, seed=int(k))
