"""Properties of XLand-NS worlds under random actions on random maps and rulesets (hypothesis).

On every step: the agent stays on the map and off walls and moves only onto walkable cells; the
pocket holds nothing or one object, and actions neither lose nor duplicate objects; cells change
only at the action's changed cell (pick up, put down, toggle) or where a triggered rule writes;
and the batched and single-world engines agree. The quick tests draw a bounded number of worlds;
the ``slow`` ones run long profiles of the same properties.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import engine
from cicrl_bench.xland import semantics as S
from cicrl_bench.xland.ruleset import Ruleset
from cicrl_bench.xland.scalar import ScalarWorld

# few kinds of object, so that rules and goals meet their objects often
OBJECTS = ((C.BALL, C.RED), (C.SQUARE, C.BLUE), (C.KEY, C.YELLOW), (C.GOAL, C.GREEN))
PRODUCTS = (*OBJECTS[:3], (C.STAR, C.PINK), S.FLOOR_PAIR)
CELLS = (
    *([S.FLOOR_PAIR] * 5),
    *OBJECTS,
    (C.WALL, C.GREY),
    (C.DOOR_CLOSED, C.RED),
    (C.DOOR_LOCKED, C.YELLOW),
    (C.DOOR_OPEN, C.BLUE),
)
POCKETS = (S.OFF_MAP, *OBJECTS[:3])
# forward, pick up and put down more often: rules and goals react to them
ACTIONS = (0, 0, 0, 1, 2, 3, 3, 4, 4, 4, 5)
OFFSETS = engine.view_offsets(3)
QUICK = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
LONG = settings(max_examples=1500, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def rules(draw) -> tuple[int, ...]:
    spec = S.RULES[draw(st.integers(1, C.NUM_RULES - 1))]
    a = draw(st.sampled_from(OBJECTS))
    b = draw(st.sampled_from(OBJECTS)) if spec.operands[1] is S.Operand.OBJECT else (0, 0)
    return (spec.kind, *a, *b, *draw(st.sampled_from(PRODUCTS)))


@st.composite
def goals(draw, height: int, width: int) -> tuple[int, ...]:
    spec = S.GOALS[draw(st.integers(0, C.NUM_GOALS - 1))]
    pairs = []
    for operand in spec.operands:
        if operand is S.Operand.OBJECT:
            pairs.append(draw(st.sampled_from(OBJECTS)))
        elif operand is S.Operand.POSITION:
            pairs.append((draw(st.integers(0, height)), draw(st.integers(0, width))))
        else:
            pairs.append((0, 0))
    return (spec.kind, *pairs[0], *pairs[1])


@dataclass
class Case:
    state: engine.XLandState
    ruleset: Ruleset
    actions: list[int]
    walled: bool


@st.composite
def cases(draw, walled: bool) -> Case:
    height, width = draw(st.integers(3, 7)), draw(st.integers(3, 7))
    cells = draw(st.lists(st.sampled_from(CELLS), min_size=height * width, max_size=height * width))
    grid = np.array(cells, dtype=np.uint8).reshape(height, width, 2)
    if walled:
        grid[[0, -1], :] = (C.WALL, C.GREY)
        grid[:, [0, -1]] = (C.WALL, C.GREY)
    lo = 1 if walled else 0
    y, x = draw(st.integers(lo, height - 1 - lo)), draw(st.integers(lo, width - 1 - lo))
    grid[y, x] = S.FLOOR_PAIR  # the agent starts on floor
    ruleset = Ruleset(goal=draw(goals(height, width)), rules=draw(st.lists(rules(), max_size=4)), init_tiles=())
    goal_arr, rule_arr, tiles, counts = engine.stack_rulesets([ruleset])
    direction = draw(st.integers(0, 3))
    state = engine.reset(grid[None], goal_arr, rule_arr, tiles, counts, np.zeros((1, height * width)), [direction])
    state.agent_pos[0] = (y, x)
    state.pocket[0] = draw(st.sampled_from(POCKETS))
    actions = draw(st.lists(st.sampled_from(ACTIONS), min_size=1, max_size=40))
    return Case(state, ruleset, actions, walled)


def _step(state: engine.XLandState, action: int) -> tuple[float, bool, bool]:
    reward, done, success = engine.step(state, np.array([action]), 30)
    return float(reward[0]), bool(done[0]), bool(success[0])


# --- both engines agree ---------------------------------------------------------------------------
def _engines_agree(case: Case) -> None:
    state = case.state
    world = ScalarWorld(*state.grid.shape[1:3], 3, 30)
    world.load(state)
    for t, action in enumerate(case.actions):
        assert world.step(action) == _step(state, action), t
        assert world.grid.tobytes() == state.grid[0].tobytes(), t
        assert world.agent_position == tuple(state.agent_pos[0].tolist()), t
        assert (world.agent_direction, world.pocket) == (int(state.agent_dir[0]), tuple(state.pocket[0].tolist())), t
        assert world.observe().tobytes() == engine.observe(state, OFFSETS)[0].tobytes(), t


@QUICK
@given(cases(walled=True) | cases(walled=False))
def test_both_engines_agree_step_by_step(case):
    _engines_agree(case)


# --- invariants on walled maps --------------------------------------------------------------------
def _pair(grid: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    return int(grid[cell][0]), int(grid[cell][1])


def _neighbours(cell: tuple[int, int]) -> list[tuple[int, int]]:
    return [(cell[0] + int(dy), cell[1] + int(dx)) for dy, dx in C.DIRECTIONS]


def _objects(grid: np.ndarray, pocket: tuple[int, int]) -> Counter:
    found = Counter(map(tuple, grid.reshape(-1, 2)[np.isin(grid.reshape(-1, 2)[:, 0], S.OBJECT_TILES)].tolist()))
    if pocket[0] in S.OBJECT_TILES:
        found[pocket] += 1
    return found


def _invariants(case: Case) -> None:
    state, rules = case.state, case.ruleset.rules
    height, width = state.grid.shape[1:3]
    hold_products = {tuple(r[5:7]) for r in rules if S.RULES[r[0]].category is S.RuleCategory.HOLD}
    for t, action in enumerate(case.actions):
        grid, pos = state.grid[0].copy(), tuple(state.agent_pos[0].tolist())
        pocket, direction = tuple(state.pocket[0].tolist()), int(state.agent_dir[0])
        dy, dx = C.DIRECTIONS[direction]
        front = (pos[0] + int(dy), pos[1] + int(dx))
        _step(state, action)
        new_grid, new_pos, new_pocket = (
            state.grid[0],
            tuple(state.agent_pos[0].tolist()),
            tuple(state.pocket[0].tolist()),
        )
        where = f"step {t}, action {C.ACTION_NAMES[action]}"
        triggered = [r for r in rules if action in S.RULES[r[0]].triggers]

        # the agent: on the map, off walls, moved only forward onto a walkable cell
        assert 0 <= new_pos[0] < height and 0 <= new_pos[1] < width, where
        assert new_grid[new_pos][0] != C.WALL, where
        if new_pos != pos:
            assert action == C.MOVE_FORWARD and new_pos == front and grid[front][0] in S.WALKABLE, where

        # the pocket: nothing, one picked object or a hold rule's product; a full one takes nothing
        assert new_pocket == S.OFF_MAP or new_pocket[0] in S.PICKABLE or new_pocket in hold_products, where
        if action == C.PICK_UP and pocket != S.OFF_MAP:
            assert np.array_equal(new_grid, grid), where
        if action == C.PUT_DOWN and pocket == S.OFF_MAP:  # an empty pocket puts nothing down
            assert _pair(new_grid, front) == _pair(grid, front) or triggered, where

        # nothing on a walled map ever reads as off the map
        assert not (new_grid[..., 0] == C.EMPTY).any(), where

        # cells change only at the action's changed cell or where a triggered rule writes
        changed = front if action in S.ACTS_ON_FRONT else new_pos
        writable = {changed} if action in S.ACTS_ON_FRONT else set()
        values = {tuple(r[5:7]) for r in triggered} | {S.FLOOR_PAIR}
        for rule in triggered:
            category = S.RULES[rule[0]].category
            writable |= set(_neighbours(new_pos)) if category is S.RuleCategory.AGENT_NEAR else set()
            writable |= {changed, *_neighbours(changed)} if category is S.RuleCategory.TILE_NEAR else set()
        for y, x in zip(*np.nonzero((new_grid != grid).any(axis=-1))):
            cell = (int(y), int(x))
            assert cell in writable, (where, cell)
            if cell != changed:  # only rules write elsewhere, and only their products
                assert _pair(new_grid, cell) in values, (where, cell)

        # without a rule firing, actions neither lose nor duplicate objects
        if not triggered:
            assert _objects(new_grid, new_pocket) == _objects(grid, pocket), where


@QUICK
@given(cases(walled=True))
def test_walled_worlds_keep_their_invariants(case):
    _invariants(case)


# --- long profiles --------------------------------------------------------------------------------
@pytest.mark.slow
@LONG
@given(cases(walled=True) | cases(walled=False))
def test_both_engines_agree_long_profile(case):
    _engines_agree(case)


@pytest.mark.slow
@LONG
@given(cases(walled=True))
def test_walled_worlds_keep_their_invariants_long_profile(case):
    _invariants(case)
