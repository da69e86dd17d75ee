"""The shipped XLand-NS test split and its exclusion from training draws."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cicrl_bench.resources import levels_dir
from cicrl_bench.xland import planner, splits
from cicrl_bench.xland.generator import PRESETS, sample_ruleset
from cicrl_bench.xland.oracle import XLandOracle
from cicrl_bench.xland.world import XLandWorld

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


@pytest.mark.slow
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_the_oracle_solves_every_test_ruleset(preset):
    world = XLandWorld(preset=preset, split="test")
    unsolved = []
    for i, ruleset in enumerate(splits.load_test_split(preset)):
        rng = np.random.default_rng([0, i])
        for _ in range(10):  # a few layouts: the oracle may get stuck in one
            world.reset_world(ruleset, rng)
            oracle = XLandOracle()
            for _ in range(world.max_episode_steps):
                _, _, done, success, _ = world.step_world(oracle.act_world(world))
                if done:
                    break
            if success:
                break
        else:
            unsolved.append(i)
    assert unsolved == []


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


@pytest.fixture
def split_file(tmp_path, monkeypatch):
    """Where ``load_test_split("small")`` reads from, redirected to an empty folder (cache cleared)."""
    (tmp_path / "xland").mkdir()
    monkeypatch.setattr(splits, "levels_dir", lambda: tmp_path)
    splits.load_test_split.cache_clear()
    yield tmp_path / "xland" / "small.json"
    splits.load_test_split.cache_clear()


def _document(rulesets) -> dict:
    return {"version": splits.SPLIT_VERSION, "preset": "small", "rulesets": rulesets}


def test_bad_split_requests():
    with pytest.raises(ValueError, match="preset must be one of 'trivial', 'small', 'medium', 'high', got 'huge'"):
        splits.load_test_split("huge")
    with pytest.raises(TypeError, match="preset must be one of"):
        splits.split_path(3)


GOOD = {"goal": [1, 3, 1, 0, 0], "rules": [], "init_tiles": [[3, 1]]}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (json.dumps({"version": "0", "preset": "small", "rulesets": []}), "field 'version' is '0'"),
        (json.dumps({"version": "1", "preset": "high", "rulesets": [GOOD]}), "field 'preset' is 'high'"),
        (json.dumps(_document([])), "field 'rulesets' must be a non-empty list"),
        (json.dumps(_document([{"goal": [1]}])), r"rulesets\[0\]: .*missing field"),
        (
            json.dumps(_document([{**GOOD, "goal": [1, 3, 1.5, 0, 0]}])),
            r"rulesets\[0\]: Ruleset\.goal\[2\] must be an int",
        ),
        (
            json.dumps(_document([GOOD, {**GOOD, "rules": [[1, 3, 1, 0, 0, 4, 2**64]]}])),
            r"rulesets\[1\]: Ruleset\.rules\[0\]\[6\]",
        ),
        (json.dumps(_document([{**GOOD, "depth": 10**4000}])), None),  # a long but legal int is fine
        (
            json.dumps(_document([{**GOOD, "init_tiles": "ab"}])),
            r"rulesets\[0\]: Ruleset\.init_tiles must be a sequence",
        ),
        (json.dumps([GOOD]), "expected a JSON object at the top level, got list"),
        ("[" * 100_000 + "]" * 100_000, r"invalid JSON \(nested too deeply\)"),
        (
            json.dumps(_document([{**GOOD, "goal": []}])).replace("[]", "[" * 300 + "]" * 300),
            r"rulesets\[0\]: Ruleset\.goal\[0\] must be an int",
        ),
        ('{"version": ' + "7" * 5000 + "}", r"invalid JSON \(.*digits"),
        ("{", "invalid JSON"),
    ],
)
def test_malformed_split_files_raise_value_errors_naming_the_file(split_file, content, message):
    split_file.write_text(content, encoding="utf-8")
    if message is None:
        assert splits.load_test_split("small")[0].goal == tuple(GOOD["goal"])
        return
    with pytest.raises(ValueError, match=r"small\.json: " + message):
        splits.load_test_split("small")


def test_binary_split_file_raises_a_value_error_naming_the_file(split_file):
    split_file.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=r"small\.json: not a UTF-8 text file") as caught:
        splits.load_test_split("small")
    assert type(caught.value) is ValueError  # not the UnicodeDecodeError subclass


def test_levels_dir_missing(monkeypatch, tmp_path):
    from cicrl_bench import resources

    monkeypatch.setattr(resources, "_PACKAGE", tmp_path / "pkg")
    with pytest.raises(FileNotFoundError, match="levels"):
        resources.levels_dir()
