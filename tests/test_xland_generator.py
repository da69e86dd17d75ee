"""XLand-NS rulesets, the generator and the planner."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import planner
from cicrl_bench.xland.generator import PRESET_BY_DEPTH, PRESETS, sample_ruleset
from cicrl_bench.xland.ruleset import OBJECT_COLORS, OBJECT_TILES, Ruleset, random_color_permutation
from cicrl_bench.xland.semantics import pair_code

GOAL_IDS = {1, 3, 4, 7, 8, 9, 10, 11, 12, 13, 14}
# red ball next to blue key; picking a green square makes a yellow star; pyramid + star -> key
HAND = Ruleset(
    goal=(C.GOAL_TILE_NEAR, C.BALL, C.RED, C.KEY, C.BLUE),
    rules=(
        (C.RULE_AGENT_HOLD, C.SQUARE, C.GREEN, 0, 0, C.STAR, C.YELLOW),
        (C.RULE_TILE_NEAR, C.PYRAMID, C.PURPLE, C.STAR, C.YELLOW, C.KEY, C.BLUE),
    ),
    init_tiles=((C.BALL, C.RED), (C.SQUARE, C.GREEN), (C.PYRAMID, C.PURPLE)),
    depth=1,
)


def _draw(preset: str, n: int, seed: int) -> list[Ruleset]:
    rng = np.random.default_rng(seed)
    return [sample_ruleset(rng, preset) for _ in range(n)]


@pytest.fixture(scope="module", params=sorted(PRESETS))
def drawn(request):
    return request.param, _draw(request.param, 2000, 11)


def test_presets_match_the_benchmarks():
    assert {p: PRESETS[p].depth for p in PRESETS} == {"trivial": 0, "small": 1, "medium": 2, "high": 3}
    assert [PRESETS[p].prune_prob for p in ("small", "medium", "high")] == [0.3, 0.1, 0.1]
    assert [PRESETS[p].num_distractor_rules for p in ("trivial", "small", "medium", "high")] == [0, 2, 3, 4]
    assert [PRESETS[p].num_distractor_objects for p in ("trivial", "small", "medium", "high")] == [3, 2, 2, 1]
    assert dict(PRESET_BY_DEPTH) == {0: "trivial", 1: "small", 2: "medium", 3: "high"}


def test_sampled_rulesets_are_solvable_and_well_formed(drawn):
    preset, rulesets = drawn
    cfg = PRESETS[preset]
    max_main = sum(2 ** (k + 1) for k in range(cfg.depth))
    for rs in rulesets:
        assert rs.depth == cfg.depth
        steps = planner.plan(rs)
        assert steps is not None and steps[-1].done and not any(s.done for s in steps[:-1])
        assert rs.goal[0] in GOAL_IDS
        assert len(rs.rules) <= max_main + cfg.num_distractor_rules
        for t, c in rs.init_tiles:
            assert t in OBJECT_TILES and c in OBJECT_COLORS
        for r in rs.rules:
            assert 1 <= r[0] < C.NUM_RULES
        if preset == "trivial":
            assert rs.rules == ()
            n_goal = 2 if rs.goal[0] in (4, 7, 8, 9, 10) else 1
            assert len(rs.init_tiles) == n_goal + cfg.num_distractor_objects
    kinds = {rs.goal[0] for rs in rulesets}
    assert kinds == GOAL_IDS  # every goal kind is drawn
    if cfg.depth:
        assert {r[0] for rs in rulesets for r in rs.rules} == set(range(1, C.NUM_RULES))


def test_same_seed_same_rulesets():
    for preset in PRESETS:
        assert _draw(preset, 50, 3) == _draw(preset, 50, 3)
        assert _draw(preset, 50, 3) != _draw(preset, 50, 4)


def test_uids_are_stable():
    # computed once; a change here breaks every stored dynamics_id and the test split
    assert HAND.uid == 8370157184517006906
    assert Ruleset(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=((3, 1),)).uid == 4234697621284328611
    assert sample_ruleset(np.random.default_rng(0), "small").uid == 3755628768821305404
    assert sample_ruleset(np.random.default_rng(0), "high").uid == 484525885506833926


def test_uid_ignores_depth_but_not_content():
    same = Ruleset(goal=HAND.goal, rules=HAND.rules, init_tiles=HAND.init_tiles, depth=3)
    assert same.uid == HAND.uid and same == HAND
    other = Ruleset(goal=HAND.goal, rules=HAND.rules, init_tiles=HAND.init_tiles[::-1])
    assert other.uid != HAND.uid
    assert 0 <= HAND.uid < 2**63


def test_json_round_trip():
    for rs in [HAND, *_draw("high", 30, 5), *_draw("trivial", 5, 5)]:
        back = Ruleset.from_json(rs.to_json())
        assert back == rs and back.depth == rs.depth and back.uid == rs.uid
        assert Ruleset.from_dict(json.loads(json.dumps(rs.to_dict()))) == rs


def test_arrays():
    assert HAND.goal_array.dtype == np.uint8 and HAND.goal_array.shape == (5,)
    assert HAND.rules_array.shape == (2, 7) and HAND.rules_array[1, 5] == C.KEY
    assert HAND.init_tiles_array.tolist() == [[C.BALL, C.RED], [C.SQUARE, C.GREEN], [C.PYRAMID, C.PURPLE]]
    empty = Ruleset(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=())
    assert empty.rules_array.shape == (0, 7) and empty.init_tiles_array.shape == (0, 2)
    with pytest.raises(ValueError):
        HAND.rules_array[0, 0] = 5


def test_describe_names_goal_and_rules():
    text = HAND.describe()
    assert "Goal: put the red ball next to the blue key." in text
    assert "picking up a green square turns it into a yellow star" in text
    assert "putting a purple pyramid next to a yellow star turns them into a blue key" in text


def test_recolor_keeps_solvability_and_changes_uid():
    rng = np.random.default_rng(2)
    for rs in _draw("medium", 100, 9):
        perm = random_color_permutation(rng)
        new = rs.recolor(perm)
        assert planner.is_solvable(new)
        assert new.goal[0] == rs.goal[0] and [r[0] for r in new.rules] == [r[0] for r in rs.rules]
        used = {c for t, c in rs.init_tiles} | {rs.goal[2]}
        if any(perm[c] != c for c in used):
            assert new.uid != rs.uid
    identity = tuple(range(C.NUM_COLORS))
    assert HAND.recolor(identity) == HAND
    vanish = Ruleset(goal=(3, 3, 1, 0, 0), rules=((1, 4, 2, 0, 0, C.FLOOR, C.BLACK),), init_tiles=((3, 1),))
    swap = list(identity)
    swap[C.RED], swap[C.GREEN] = C.GREEN, C.RED
    moved = vanish.recolor(swap)
    assert moved.goal == (3, 3, C.GREEN, 0, 0) and moved.rules[0] == (1, 4, C.RED, 0, 0, C.FLOOR, C.BLACK)


def test_bad_recolor_perm():
    with pytest.raises(ValueError, match="permutation"):
        HAND.recolor([0] * C.NUM_COLORS)
    with pytest.raises(ValueError, match="EMPTY"):
        HAND.recolor([1, 0, *range(2, C.NUM_COLORS)])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(goal=(4, 3, 1, 7), rules=(), init_tiles=()), "goal"),
        (dict(goal=(99, 3, 1, 0, 0), rules=(), init_tiles=()), "goal id"),
        (dict(goal=(1, 3, 1, 4, 2), rules=(), init_tiles=()), r"goal\[3:5\]"),
        (dict(goal=(1, C.WALL, 1, 0, 0), rules=(), init_tiles=()), r"goal\[1:3\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=((0, 0, 0, 0, 0, 0, 0),), init_tiles=()), r"rules\[0\] id"),
        (dict(goal=(1, 3, 1, 0, 0), rules=((1, 3, 1, 0, 0, 4),), init_tiles=()), r"rules\[0\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=((3, 3, 1, 0, 0, 4, 2),), init_tiles=()), r"rules\[0\]\[3:5\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=((1, 3, 1, 0, 0, 4, 99),), init_tiles=()), r"rules\[0\]\[5:7\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=((3, 0),)), r"init_tiles\[0\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=((3, 1, 1),)), r"init_tiles\[0\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=(), depth=-1), "depth"),
        (dict(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=((3, 256),)), r"init_tiles\[0\]\[1\] must be an int"),
    ],
)
def test_bad_ruleset_fields(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Ruleset(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(goal=(1, 3.5, 1, 0, 0), rules=(), init_tiles=()), r"Ruleset\.goal\[1\] must be an int"),
        (dict(goal="13100", rules=(), init_tiles=()), r"Ruleset\.goal must be a sequence"),
        (dict(goal=(1, 3, 1, 0, 0), rules=5, init_tiles=()), r"Ruleset\.rules must be a sequence"),
        (dict(goal=(1, 3, 1, 0, 0), rules=((1, 3, 1, 0, 0, 4, [2]),), init_tiles=()), r"rules\[0\]\[6\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=((3, True),)), r"init_tiles\[0\]\[1\]"),
        (dict(goal=(1, 3, 1, 0, 0), rules=(), init_tiles=(), depth=1.0), "Ruleset.depth must be an int"),
    ],
)
def test_wrongly_typed_ruleset_fields(kwargs, field):
    with pytest.raises(TypeError, match=field):
        Ruleset(**kwargs)


def test_ruleset_fields_take_numpy_ints():
    as_numpy = Ruleset(
        goal=np.array(HAND.goal, dtype=np.uint8), rules=HAND.rules_array, init_tiles=HAND.init_tiles_array
    )
    assert as_numpy == HAND and type(as_numpy.goal[1]) is int


def test_bad_dict_and_json():
    with pytest.raises(ValueError, match="unknown field"):
        Ruleset.from_dict({**HAND.to_dict(), "colour": 1})
    with pytest.raises(ValueError, match="missing field"):
        Ruleset.from_dict({"goal": [1, 3, 1, 0, 0]})
    with pytest.raises(ValueError, match="invalid JSON"):
        Ruleset.from_json("{")
    with pytest.raises(ValueError, match="invalid JSON"):
        Ruleset.from_json("[" * 100_000)
    with pytest.raises(ValueError, match="invalid JSON"):
        Ruleset.from_json('{"goal": [1, ' + "9" * 5000 + "]}")
    with pytest.raises(TypeError, match="mapping"):
        Ruleset.from_json("[1, 2]")


def test_bad_sampler_inputs():
    with pytest.raises(ValueError, match="preset must be one of 'trivial', 'small', 'medium', 'high', got 'huge'"):
        sample_ruleset(np.random.default_rng(0), "huge")
    with pytest.raises(TypeError, match="preset must be one of"):
        sample_ruleset(np.random.default_rng(0), 1)
    with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator"):
        sample_ruleset(0, "small")


def test_planner_on_hand_built_rulesets():
    steps = planner.plan(HAND)
    assert [s.kind for s in steps] == ["pick", "put_next", "pick", "put_next"]
    assert steps[0].after == planner.AbstractState(((C.BALL, C.RED), (C.PYRAMID, C.PURPLE)), (C.STAR, C.YELLOW))
    assert steps[1].after == planner.AbstractState(((C.BALL, C.RED), (C.KEY, C.BLUE)), None)
    # holding the goal object turns it into something else: unsolvable
    cursed = Ruleset(goal=(1, 3, 1, 0, 0), rules=((1, 3, 1, 0, 0, 4, 2),), init_tiles=((3, 1),))
    assert not planner.is_solvable(cursed)
    # walking up to the ball destroys it; directional goal needs the ball below the agent...
    near = Ruleset(goal=(13, 3, 1, 0, 0), rules=((2, 3, 1, 0, 0, C.FLOOR, C.BLACK),), init_tiles=((3, 1),))
    assert not planner.is_solvable(near)
    # ... unless the rule only fires from another side
    side = Ruleset(goal=(13, 3, 1, 0, 0), rules=((8, 3, 1, 0, 0, C.FLOOR, C.BLACK),), init_tiles=((3, 1),))
    (step,) = planner.plan(side)
    assert step.kind == "touch" and step.direction == C.DOWN and step.done
    # a directional tile-near goal puts the held object on the required side
    up = Ruleset(goal=(7, C.GOAL, 1, 3, 2), rules=(), init_tiles=((C.GOAL, 1), (3, 2)))
    steps = planner.plan(up)
    assert steps[-1].kind == "put_next" and steps[-1].offset == C.DOWN and steps[-1].target == (C.GOAL, 1)
    assert not planner.is_solvable(Ruleset(goal=(0, 0, 0, 0, 0), rules=(), init_tiles=()))
    with pytest.raises(ValueError, match="layout"):
        planner.plan(Ruleset(goal=(6, 2, 3, 0, 0), rules=(), init_tiles=()))


def test_planner_replans_from_a_given_state():
    steps = planner.plan(HAND, floor=[(C.BALL, C.RED), (C.PYRAMID, C.PURPLE)], pocket=(C.STAR, C.YELLOW))
    assert [s.kind for s in steps] == ["put_next", "pick", "put_next"]
    assert planner.plan(HAND, floor=[(C.SQUARE, C.GREEN), (C.PYRAMID, C.PURPLE)]) is None  # no red ball


@pytest.mark.parametrize("preset", ["small", "medium"])
def test_recipe_and_exhaustive_search_agree(preset):
    from cicrl_bench.xland.generator import _candidate, _Uniform

    u = _Uniform(np.random.default_rng(21))
    for _ in range(150):
        rs = _candidate(PRESETS[preset], u)
        c = planner._compile(rs)
        start = tuple(sorted(pair_code(t, col) for t, col in rs.init_tiles))
        recipe = planner._Recipe(c, start, 0).run()
        search = planner._search(c, start, 0, 50_000)
        assert (recipe is None) == (search is None), rs.describe()
