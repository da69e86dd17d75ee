"""XLand-NS semantics: the specs are XLand-MiniGrid's, and every fast form derived from them agrees with them."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import engine, generator, oracle, planner, scalar
from cicrl_bench.xland import semantics as S
from cicrl_bench.xland.ruleset import Ruleset

UP, RIGHT, DOWN, LEFT = C.UP, C.RIGHT, C.DOWN, C.LEFT
FWD, PICK, PUT = C.MOVE_FORWARD, C.PICK_UP, C.PUT_DOWN
ALL = {UP, RIGHT, DOWN, LEFT}
FLOOR = (C.FLOOR, C.BLACK)

# XLand-MiniGrid 0.9.3, read from its source: rule id -> (category, triggering actions, directions
# of b from a (tile-near) or of a from the agent (agent-near), what a tile-near rule leaves at the
# changed cell). core/rules.py: AgentHoldRule checks on action 3, AgentNear(Up/...)Rule on 0 (and
# 4 for the directional ones), TileNear(Up/...)Rule on 4; every TileNear*Rule sets the changed
# cell to TILES_REGISTRY[FLOOR, BLACK].
XLAND_MINIGRID_RULES = {
    0: ("none", set(), set(), None),
    1: ("hold", {PICK}, set(), None),
    2: ("agent_near", {FWD}, ALL, None),
    3: ("tile_near", {PUT}, ALL, FLOOR),
    4: ("tile_near", {PUT}, {UP}, FLOOR),
    5: ("tile_near", {PUT}, {RIGHT}, FLOOR),
    6: ("tile_near", {PUT}, {DOWN}, FLOOR),
    7: ("tile_near", {PUT}, {LEFT}, FLOOR),
    8: ("agent_near", {FWD, PUT}, {UP}, None),
    9: ("agent_near", {FWD, PUT}, {RIGHT}, None),
    10: ("agent_near", {FWD, PUT}, {DOWN}, None),
    11: ("agent_near", {FWD, PUT}, {LEFT}, None),
}
# core/goals.py: goal id -> (category, triggering actions, directions as above)
XLAND_MINIGRID_GOALS = {
    0: ("none", set(), set()),
    1: ("hold", {PICK}, set()),
    2: ("on_tile", {FWD}, set()),
    3: ("agent_near", {FWD}, ALL),
    4: ("tile_near", {PUT}, ALL),
    5: ("tile_on_position", set(range(6)), set()),
    6: ("agent_on_position", set(range(6)), set()),
    7: ("tile_near", {PUT}, {UP}),
    8: ("tile_near", {PUT}, {RIGHT}),
    9: ("tile_near", {PUT}, {DOWN}),
    10: ("tile_near", {PUT}, {LEFT}),
    11: ("agent_near", {FWD, PUT}, {UP}),
    12: ("agent_near", {FWD, PUT}, {RIGHT}),
    13: ("agent_near", {FWD, PUT}, {DOWN}),
    14: ("agent_near", {FWD, PUT}, {LEFT}),
}


def _b_side(dirs_a: set[int]) -> set[int]:
    """Where ``a`` lies seen from ``b`` when ``b`` lies in ``dirs_a`` of ``a``."""
    return {C.OPPOSITE[d] for d in dirs_a}


# --- the specs are XLand-MiniGrid's ----------------------------------------------------------------
def test_rule_specs_are_xland_minigrids():
    assert [spec.kind for spec in S.RULES] == list(range(C.NUM_RULES)) == sorted(XLAND_MINIGRID_RULES)
    for spec in S.RULES:
        category, triggers, dirs, leftover = XLAND_MINIGRID_RULES[spec.kind]
        assert spec.category.name.lower() == category, spec
        assert set(spec.triggers) == triggers and set(spec.dirs_a) == dirs and spec.leftover == leftover, spec
        assert set(spec.dirs_b) == (_b_side(dirs) if category == "tile_near" else set()), spec


def test_goal_specs_are_xland_minigrids():
    assert [spec.kind for spec in S.GOALS] == list(range(C.NUM_GOALS)) == sorted(XLAND_MINIGRID_GOALS)
    for spec in S.GOALS:
        category, triggers, dirs = XLAND_MINIGRID_GOALS[spec.kind]
        assert spec.category.name.lower() == category, spec
        assert set(spec.triggers) == triggers and set(spec.dirs_a) == dirs, spec
        assert set(spec.dirs_b) == (_b_side(dirs) if category == "tile_near" else set()), spec


def test_tile_classes_and_changed_cells_are_xland_minigrids():
    # core/constants.py WALKABLE, PICKABLE, FREE_TO_PUT_DOWN; core/actions.py: pick up, put down
    # and toggle return the front position, the others the agent's
    assert set(S.WALKABLE) == {C.FLOOR, C.GOAL, C.DOOR_OPEN}
    assert set(S.PICKABLE) == {C.BALL, C.SQUARE, C.PYRAMID, C.KEY, C.HEX, C.STAR}
    assert set(S.FREE_TO_PUT_DOWN) == {C.FLOOR}
    assert set(S.ACTS_ON_FRONT) == {C.PICK_UP, C.PUT_DOWN, C.TOGGLE}
    assert set(S.OBJECT_TILES) == set(S.PICKABLE) | {C.GOAL}


def test_names_are_unique_and_lookups_check_ids():
    assert len({s.name for s in S.RULES}) == len(S.RULES) and len({s.name for s in S.GOALS}) == len(S.GOALS)
    assert S.rule_spec(C.RULE_TILE_NEAR_UP) is S.RULES[C.RULE_TILE_NEAR_UP]
    with pytest.raises(ValueError, match=r"rule id must be in 0\.\.11, got 12"):
        S.rule_spec(12)
    with pytest.raises(ValueError, match=r"goal id must be in 0\.\.14, got 15"):
        S.goal_spec(15)


def test_the_pair_code_is_the_uint16_view_of_tile_and_colour():
    pairs = np.array(list(itertools.product(range(256), range(256))), dtype=np.uint8)
    codes = pairs.view(S.PAIR_DTYPE)[:, 0].astype(np.int64)
    assert codes.tolist() == [S.pair_code(t, c) for t, c in pairs.tolist()]
    assert [S.pair_of(code) for code in codes[::97].tolist()] == [tuple(p) for p in pairs[::97].tolist()]
    assert np.array_equal(S.tile_of(codes), pairs[:, 0])
    assert np.array_equal(S.with_tile(codes, C.KEY), pairs[:, 1].astype(np.int64) << 8 | C.KEY)
    assert S.with_tile(S.pair_code(C.DOOR_LOCKED, C.RED), C.DOOR_OPEN) == S.pair_code(C.DOOR_OPEN, C.RED)


# --- every fast form agrees with the specs ----------------------------------------------------------
def _flags(members, size: int) -> list[bool]:
    return [i in members for i in range(size)]


def test_batched_engine_tables_are_the_specs():
    for spec in S.RULES:
        k = spec.kind
        assert engine._RULE_CAT[k] == spec.category
        assert engine._RULE_TRIG[k].tolist() == _flags(spec.triggers, C.NUM_ACTIONS)
        assert engine._RULE_DIRS_A[k].tolist() == _flags(spec.dirs_a, 4)
        assert engine._RULE_DIRS_B[k].tolist() == _flags(spec.dirs_b, 4)
        assert tuple(engine._RULE_LEFT[k].tolist()) == (spec.leftover or S.OFF_MAP)
    for spec in S.GOALS:
        k = spec.kind
        assert engine._GOAL_CAT[k] == spec.category
        assert engine._GOAL_TRIG[k].tolist() == _flags(spec.triggers, C.NUM_ACTIONS)
        assert engine._GOAL_DIRS_A[k].tolist() == _flags(spec.dirs_a, 4)
        assert engine._GOAL_DIRS_B[k].tolist() == _flags(spec.dirs_b, 4)
    tiles = np.arange(1 << 16) & 0xFF
    assert np.array_equal(engine._WALKABLE_CODE, np.isin(tiles, S.WALKABLE))
    assert np.array_equal(engine._PICKABLE_CODE, np.isin(tiles, S.PICKABLE))
    assert np.array_equal(engine._CAN_PUT_CODE, np.isin(tiles, S.FREE_TO_PUT_DOWN))
    assert engine._AT_FRONT.tolist() == _flags(S.ACTS_ON_FRONT, C.NUM_ACTIONS)
    assert S.pair_code(*S.FLOOR_PAIR) == engine._FLOOR_CODE


def test_engine_reset_gathers_each_worlds_tables_by_kind():
    rules = np.array([[[k, 3, 1, 4, 2, 5, 3] for k in range(C.NUM_RULES)]], dtype=np.uint8)
    grid = np.ones((1, 5, 5, 2), dtype=np.uint8)
    for gid in range(C.NUM_GOALS):
        goal = np.array([[gid, 3, 1, 4, 2]], dtype=np.uint8)
        state = engine.reset(grid, goal, rules, np.zeros((1, 1, 2), np.uint8), [0], np.zeros((1, 25)), [0])
        assert state.rule_cat[0].tolist() == [s.category for s in S.RULES]
        assert state.rule_left[0].tolist() == [list(s.leftover or S.OFF_MAP) for s in S.RULES]
        assert state.goal_cat[0] == S.GOALS[gid].category
        assert state.goal_trig[0].tolist() == _flags(S.GOALS[gid].triggers, C.NUM_ACTIONS)


def test_scalar_engine_compiles_the_specs():
    assert tuple(t in S.WALKABLE for t in range(256)) == scalar._WALKABLE
    assert tuple(t in S.PICKABLE for t in range(256)) == scalar._PICKABLE
    assert tuple(t in S.FREE_TO_PUT_DOWN for t in range(256)) == scalar._FREE
    for rule in S.RULES:
        raw = bytes([rule.kind, 3, 1, 4, 2, 5, 3])
        by_action, _, _ = scalar._compile(bytes(5), raw)
        for action in range(C.NUM_ACTIONS):
            expected = []
            if action in rule.triggers:
                leftover = rule.leftover or S.OFF_MAP
                expected = [(rule.category, 3, 1, 4, 2, 5, 3, rule.dirs_a, rule.dirs_b, *leftover)]
            assert list(by_action[action]) == expected, (rule.name, action)
    for goal in S.GOALS:
        _, entry, on_action = scalar._compile(bytes([goal.kind, 3, 1, 4, 2]), b"")
        assert entry == (goal.category, 3, 1, 4, 2, goal.dirs_a, goal.dirs_b)
        assert list(on_action) == _flags(goal.triggers, C.NUM_ACTIONS)


def _one_rule_ruleset(spec: S.RuleSpec) -> Ruleset:
    b = (C.SQUARE, C.GREEN) if spec.operands[1] is S.Operand.OBJECT else (0, 0)
    return Ruleset(
        goal=(C.GOAL_AGENT_HOLD, C.KEY, C.RED, 0, 0),
        rules=((spec.kind, C.BALL, C.BLUE, *b, C.KEY, C.RED),),
        init_tiles=((C.BALL, C.BLUE), b) if b != (0, 0) else ((C.BALL, C.BLUE),),
    )


def test_planner_compiles_the_specs():
    assert {S.pair_code(t, c) for t in S.PICKABLE for c in range(C.NUM_COLORS)} == planner._PICKABLE_CODES
    assert {S.pair_code(t, c) for t in S.OBJECT_TILES for c in range(C.NUM_COLORS)} == planner._OBJECT_CODES
    for spec in S.RULES[1:]:
        compiled = planner._Compiled(_one_rule_ruleset(spec))
        a, p = S.pair_code(C.BALL, C.BLUE), S.pair_code(C.KEY, C.RED)
        assert bool(compiled.hold) == (C.PICK_UP in spec.triggers)
        assert compiled.forward == ([(spec.dirs_a, a, p)] if C.MOVE_FORWARD in spec.triggers else [])
        assert len(compiled.put) == (C.PUT_DOWN in spec.triggers)
        for agent_near, dirs_a, dirs_b, *_, leftover in compiled.put:
            assert agent_near == (spec.category is S.RuleCategory.AGENT_NEAR)
            assert (dirs_a, dirs_b) == (spec.dirs_a, spec.dirs_b)
            assert leftover == (S.pair_code(*spec.leftover) if spec.leftover else 0)
        (producer,) = compiled.producers[p]
        assert producer.category is spec.category
        assert len(producer.inputs) == sum(o is S.Operand.OBJECT for o in spec.operands)


def test_planner_refuses_kinds_it_does_not_model():
    toggled = S.RuleSpec(C.RULE_AGENT_HOLD, "agent_hold", S.RuleCategory.HOLD, (C.TOGGLE,))
    with pytest.raises(ValueError, match=r"rule kind 'agent_hold' \(HOLD on toggle\) is not modelled"):
        planner._rule_form(toggled)
    on_turns = S.GoalSpec(C.GOAL_AGENT_NEAR, "agent_near", S.GoalCategory.AGENT_NEAR, (C.TURN_LEFT,), S.ALL_DIRECTIONS)
    with pytest.raises(ValueError, match=r"goal kind 'agent_near' \(AGENT_NEAR on turn_left\) is not modelled"):
        planner._check_goal(on_turns)
    assert [form.category for form in planner._RULE_FORMS] == [spec.category for spec in S.RULES]


def test_oracle_and_generator_use_the_tile_classes():
    assert oracle._WALKABLE[: C.NUM_TILES].tolist() == _flags(S.WALKABLE, C.NUM_TILES)
    assert oracle._OBJECT[: C.NUM_TILES].tolist() == _flags(S.OBJECT_TILES, C.NUM_TILES)
    assert oracle._FREE[: C.NUM_TILES].tolist() == _flags(S.FREE_TO_PUT_DOWN, C.NUM_TILES)
    assert set(generator._PICKABLE_KINDS) == set(S.PICKABLE)
    # the generator draws every kind the planner can plan, and nothing else
    assert set(generator._GOAL_KINDS) == {g.kind for g in S.GOALS if g.category and not g.depends_on_layout}
    assert set(generator._RULE_KINDS) == {r.kind for r in S.RULES if r.category}


@pytest.mark.parametrize("spec", S.RULES[1:], ids=lambda s: s.name)
def test_rulesets_check_rule_operands_as_the_specs_say(spec):
    good = _one_rule_ruleset(spec)
    a, b = spec.operands
    assert a is S.Operand.OBJECT
    row = list(good.rules[0])
    if b is S.Operand.OBJECT:
        row[3:5] = (0, 0)  # a missing second object
        with pytest.raises(ValueError, match=r"rules\[0\]\[3:5\] tile must be an object tile"):
            Ruleset(goal=good.goal, rules=(tuple(row),), init_tiles=good.init_tiles)
    else:
        row[3:5] = (C.BALL, C.RED)  # a second object the kind does not take
        with pytest.raises(ValueError, match=r"rules\[0\]\[3:5\] must be \(0, 0\)"):
            Ruleset(goal=good.goal, rules=(tuple(row),), init_tiles=good.init_tiles)


@pytest.mark.parametrize("spec", S.GOALS, ids=lambda s: s.name)
def test_rulesets_check_goal_operands_as_the_specs_say(spec):
    pairs = {S.Operand.OBJECT: (C.BALL, C.RED), S.Operand.POSITION: (2, 200), S.Operand.NONE: (0, 0)}
    a, b = spec.operands
    goal = (spec.kind, *pairs[a], *pairs[b])
    assert Ruleset(goal=goal, rules=(), init_tiles=()).goal == goal
    for first, operand in ((1, a), (3, b)):
        bad = list(goal)
        bad[first : first + 2] = (C.WALL, C.GREY) if operand is S.Operand.OBJECT else (C.BALL, C.RED)
        if operand is S.Operand.POSITION:
            continue  # any cell is a position
        with pytest.raises(ValueError, match=rf"goal(\[{first}:{first + 2}\]| id)|empty goal"):
            Ruleset(goal=tuple(bad), rules=(), init_tiles=())
