"""The shipped XLand-NS test split and its exclusion from training draws."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cicrl_bench.resources import levels_dir
from cicrl_bench.xland import planner, splits
from cicrl_bench.xland.generator import PRESETS, sample_ruleset

SEED = 20240601  # the seed scripts/make_xland_test_split.py uses


def test_levels_dir_holds_the_split_files():
    root = levels_dir()
    assert root.is_dir()
    for preset in PRESETS:
        assert (root / "xland" / f"{preset}.json").is_file()


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_split_files(preset):
    data = json.loads(splits.split_path(preset).read_text())
    assert data["version"] == splits.SPLIT_VERSION and data["preset"] == preset
    rulesets = splits.load_test_split(preset)
    assert len(rulesets) == 64 and len({rs.uid for rs in rulesets}) == 64
    assert splits.load_test_split(preset) is rulesets  # cached
    for rs in rulesets:
        assert rs.depth == PRESETS[preset].depth
        assert planner.is_solvable(rs)


def test_split_is_what_the_script_makes():
    from scripts.make_xland_test_split import make_split

    doc = make_split("small", 64, SEED)
    assert list(doc["rulesets"]) == [rs.to_dict() for rs in splits.load_test_split("small")]


def test_test_uids_cover_all_presets():
    uids = splits.test_uids()
    assert len(uids) == 64 * len(PRESETS)
    assert uids == {rs.uid for p in PRESETS for rs in splits.load_test_split(p)}


def test_exclusion_rejects_the_draw_that_made_a_test_ruleset():
    uids = splits.test_uids()
    for index, preset in enumerate(sorted(PRESETS)):
        first = splits.load_test_split(preset)[0]
        plain = sample_ruleset(np.random.default_rng([SEED, index]), preset)
        assert plain == first  # this rng state produces a test ruleset ...
        other = sample_ruleset(np.random.default_rng([SEED, index]), preset, exclude=uids)
        assert other != first and other.uid not in uids  # ... which exclusion refuses


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_training_draws_never_serve_test_rulesets(preset):
    uids = splits.test_uids()
    index = sorted(PRESETS).index(preset)
    rng = np.random.default_rng([SEED, index])
    assert all(sample_ruleset(rng, preset, exclude=uids).uid not in uids for _ in range(1000))


def test_bad_split_requests(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="valid presets"):
        splits.load_test_split("huge")
    bad = tmp_path / "xland"
    bad.mkdir()
    (bad / "small.json").write_text(json.dumps({"version": "0", "preset": "small", "rulesets": []}))
    monkeypatch.setattr(splits, "levels_dir", lambda: tmp_path)
    splits.load_test_split.cache_clear()
    try:
        with pytest.raises(ValueError, match=r"small\.json: field 'version'"):
            splits.load_test_split("small")
        (bad / "small.json").write_text(
            json.dumps({"version": splits.SPLIT_VERSION, "preset": "small", "rulesets": [{"goal": [1]}]})
        )
        with pytest.raises(ValueError, match=r"small\.json: rulesets\[0\]"):
            splits.load_test_split("small")
    finally:
        splits.load_test_split.cache_clear()


def test_levels_dir_missing(monkeypatch, tmp_path):
    from cicrl_bench import resources

    monkeypatch.setattr(resources, "_PACKAGE", tmp_path / "pkg")
    with pytest.raises(FileNotFoundError, match="levels"):
        resources.levels_dir()
