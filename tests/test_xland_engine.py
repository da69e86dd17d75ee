"""The XLand-NS engine: actions, rules, goals, view, reward, placement, layouts, batching."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import engine
from cicrl_bench.xland.layouts import DOOR_COLORS, LAYOUT_NAMES, get_layout
from cicrl_bench.xland.ruleset import Ruleset
from cicrl_bench.xland.semantics import PICKABLE

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
FWD, TR, TL, PICK, PUT, TOG = range(6)
RED_BALL = (C.BALL, C.RED)
BLUE_SQUARE = (C.SQUARE, C.BLUE)
GREEN_PYR = (C.PYRAMID, C.GREEN)
YELLOW_KEY = (C.KEY, C.YELLOW)
FLOOR = (C.FLOOR, C.BLACK)
EMPTY = (0, 0)


def make_world(pos, direction, *, goal=(0, 0, 0, 0, 0), rules=(), objects=None, pocket=EMPTY, size=7):
    """One world in a walled ``size x size`` room with hand-placed objects and agent."""
    grid = np.empty((size, size, 2), dtype=np.uint8)
    grid[...] = FLOOR
    grid[[0, -1], :] = (C.WALL, C.GREY)
    grid[:, [0, -1]] = (C.WALL, C.GREY)
    rule_arr = np.zeros((1, max(1, len(rules)), 7), dtype=np.uint8)
    for i, rule in enumerate(rules):
        rule_arr[0, i] = rule
    state = engine.reset(
        grid[None],
        np.array([goal], dtype=np.uint8),
        rule_arr,
        np.zeros((1, 1, 2), np.uint8),
        np.array([0]),
        np.zeros((1, size * size)),
        np.array([direction]),
    )
    for (y, x), tile in (objects or {}).items():
        state.grid[0, y, x] = tile
    state.agent_pos[0] = pos
    state.pocket[0] = pocket
    return state


def act(state, action, max_steps=100):
    reward, done, success = engine.step(state, np.array([action]), max_steps)
    return float(reward[0]), bool(done[0]), bool(success[0])


def cell(state, y, x):
    return tuple(int(v) for v in state.grid[0, y, x])


# --- actions ----------------------------------------------------------------------------------
def test_forward_moves_onto_walkable_cells_only():
    state = make_world(
        (3, 3), UP, objects={(1, 3): RED_BALL, (3, 4): (C.GOAL, C.GREEN), (4, 3): (C.DOOR_CLOSED, C.RED)}
    )
    act(state, FWD)
    assert tuple(state.agent_pos[0]) == (2, 3)
    act(state, FWD)  # a ball blocks
    assert tuple(state.agent_pos[0]) == (2, 3)
    state = make_world((3, 3), RIGHT, objects={(3, 4): (C.GOAL, C.GREEN), (3, 5): (C.DOOR_OPEN, C.RED)})
    act(state, FWD)
    act(state, FWD)
    assert tuple(state.agent_pos[0]) == (3, 5)  # goal tiles and open doors are walkable
    act(state, FWD)  # the outer wall blocks
    assert tuple(state.agent_pos[0]) == (3, 5)
    state = make_world((3, 3), DOWN, objects={(4, 3): (C.DOOR_CLOSED, C.RED)})
    act(state, FWD)
    assert tuple(state.agent_pos[0]) == (3, 3)


def test_turns_cycle_directions():
    state = make_world((3, 3), UP)
    seen = []
    for _ in range(4):
        act(state, TR)
        seen.append(int(state.agent_dir[0]))
    assert seen == [RIGHT, DOWN, LEFT, UP]
    act(state, TL)
    assert int(state.agent_dir[0]) == LEFT


def test_pick_up_and_put_down():
    state = make_world((3, 3), UP, objects={(2, 3): RED_BALL, (3, 4): BLUE_SQUARE})
    act(state, PICK)
    assert tuple(state.pocket[0]) == RED_BALL and cell(state, 2, 3) == FLOOR
    act(state, TR)
    act(state, PICK)  # pocket is full: the square stays
    assert tuple(state.pocket[0]) == RED_BALL and cell(state, 3, 4) == BLUE_SQUARE
    act(state, PUT)  # the front cell is taken: nothing happens
    assert tuple(state.pocket[0]) == RED_BALL
    act(state, TR)
    act(state, PUT)
    assert tuple(state.pocket[0]) == EMPTY and cell(state, 4, 3) == RED_BALL
    act(state, PUT)  # empty pocket: nothing
    assert cell(state, 4, 3) == RED_BALL


def test_unpickable_tiles_stay():
    for tile in [(C.WALL, C.GREY), (C.GOAL, C.GREEN), (C.DOOR_CLOSED, C.RED)]:
        state = make_world((3, 3), UP, objects={(2, 3): tile})
        act(state, PICK)
        assert tuple(state.pocket[0]) == EMPTY and cell(state, 2, 3) == tile


def test_toggle_doors_and_keys():
    state = make_world((3, 3), UP, objects={(2, 3): (C.DOOR_CLOSED, C.RED)})
    act(state, TOG)
    assert cell(state, 2, 3) == (C.DOOR_OPEN, C.RED)
    act(state, TOG)
    assert cell(state, 2, 3) == (C.DOOR_CLOSED, C.RED)
    locked = (C.DOOR_LOCKED, C.YELLOW)
    for pocket, opened in [(EMPTY, False), ((C.KEY, C.RED), False), (RED_BALL, False), (YELLOW_KEY, True)]:
        state = make_world((3, 3), UP, objects={(2, 3): locked}, pocket=pocket)
        act(state, TOG)
        assert cell(state, 2, 3) == ((C.DOOR_OPEN, C.YELLOW) if opened else locked)
        assert tuple(state.pocket[0]) == pocket  # the key is kept


# --- rules ------------------------------------------------------------------------------------
def test_agent_hold_rule():
    rule = (C.RULE_AGENT_HOLD, *BLUE_SQUARE, 0, 0, *RED_BALL)
    state = make_world((3, 3), UP, rules=[rule], objects={(2, 3): BLUE_SQUARE, (3, 4): GREEN_PYR})
    act(state, PICK)
    assert tuple(state.pocket[0]) == RED_BALL
    state = make_world((3, 3), RIGHT, rules=[rule], objects={(3, 4): GREEN_PYR})
    act(state, PICK)
    assert tuple(state.pocket[0]) == GREEN_PYR
    state = make_world((3, 3), UP, rules=[rule], pocket=BLUE_SQUARE)
    act(state, FWD)  # only pick up triggers it
    assert tuple(state.pocket[0]) == BLUE_SQUARE


def test_agent_near_rule_on_forward_all_sides():
    rule = (C.RULE_AGENT_NEAR, *BLUE_SQUARE, 0, 0, *RED_BALL)
    objects = {(1, 3): BLUE_SQUARE, (2, 2): BLUE_SQUARE, (2, 4): GREEN_PYR, (3, 2): BLUE_SQUARE}
    state = make_world((3, 3), UP, rules=[rule], objects=objects)
    act(state, TR)  # turning does not trigger it
    assert cell(state, 3, 2) == BLUE_SQUARE
    act(state, TL)
    act(state, FWD)  # now at (2, 3): squares above and to the left
    assert cell(state, 1, 3) == RED_BALL and cell(state, 2, 2) == RED_BALL
    assert cell(state, 2, 4) == GREEN_PYR and cell(state, 3, 2) == BLUE_SQUARE


def test_agent_near_rule_fires_even_when_blocked():
    rule = (C.RULE_AGENT_NEAR, *BLUE_SQUARE, 0, 0, *RED_BALL)
    state = make_world((3, 3), UP, rules=[rule], objects={(2, 3): BLUE_SQUARE})
    act(state, FWD)
    assert tuple(state.agent_pos[0]) == (3, 3) and cell(state, 2, 3) == RED_BALL


def test_tile_near_rule_both_orders():
    rule = (C.RULE_TILE_NEAR, *BLUE_SQUARE, *GREEN_PYR, *YELLOW_KEY)
    state = make_world((3, 3), UP, rules=[rule], objects={(2, 2): GREEN_PYR}, pocket=BLUE_SQUARE)
    act(state, PUT)  # square at (2, 3), pyramid to its left
    assert cell(state, 2, 2) == YELLOW_KEY and cell(state, 2, 3) == FLOOR
    state = make_world((3, 3), UP, rules=[rule], objects={(1, 3): BLUE_SQUARE}, pocket=GREEN_PYR)
    act(state, PUT)
    assert cell(state, 1, 3) == YELLOW_KEY and cell(state, 2, 3) == FLOOR
    state = make_world((3, 3), UP, rules=[rule], objects={(1, 1): GREEN_PYR}, pocket=BLUE_SQUARE)
    act(state, PUT)  # diagonal neighbours do not count
    assert cell(state, 2, 3) == BLUE_SQUARE and cell(state, 1, 1) == GREEN_PYR
    state = make_world((3, 3), UP, rules=[rule], objects={(2, 2): GREEN_PYR}, pocket=BLUE_SQUARE)
    act(state, FWD)  # only put down triggers it
    assert cell(state, 2, 2) == GREEN_PYR


def test_tile_near_rule_fires_on_failed_put_down_next_to_existing_pair():
    rule = (C.RULE_TILE_NEAR, *BLUE_SQUARE, *GREEN_PYR, *YELLOW_KEY)
    state = make_world((3, 3), UP, rules=[rule], objects={(2, 3): BLUE_SQUARE, (1, 3): GREEN_PYR})
    act(state, PUT)  # empty-handed, but the front tile is the square next to the pyramid
    assert cell(state, 1, 3) == YELLOW_KEY and cell(state, 2, 3) == FLOOR


DIRECTIONAL_RULES = [C.RULE_TILE_NEAR_UP, C.RULE_TILE_NEAR_RIGHT, C.RULE_TILE_NEAR_DOWN, C.RULE_TILE_NEAR_LEFT]


@pytest.mark.parametrize("d", range(4))
def test_directional_tile_near_rules(d):
    # rule: B lies in direction d of A. The agent puts into (3, 3) from (4, 3) facing up, or from
    # (3, 2) facing right where B or A would sit under it.
    rule = (DIRECTIONAL_RULES[d], *BLUE_SQUARE, *GREEN_PYR, *YELLOW_KEY)
    dy, dx = C.DIRECTIONS[d]
    put_at = (3, 3)

    def put(held, other_cell, other):
        agent, facing = ((4, 3), UP) if other_cell != (4, 3) else ((3, 2), RIGHT)
        state = make_world(agent, facing, rules=[rule], objects={other_cell: other}, pocket=held, size=9)
        act(state, PUT)
        return state

    # put A with B in direction d of it, then B with A in the opposite direction of it: the other
    # object becomes the product and the put cell floor, as in XLand-MiniGrid's rules.py
    for held, other_cell, other in [
        (BLUE_SQUARE, (put_at[0] + dy, put_at[1] + dx), GREEN_PYR),
        (GREEN_PYR, (put_at[0] - dy, put_at[1] - dx), BLUE_SQUARE),
    ]:
        state = put(held, other_cell, other)
        assert cell(state, *other_cell) == YELLOW_KEY and cell(state, *put_at) == FLOOR
        act(state, FWD)  # the floor left behind is walkable
        assert tuple(state.agent_pos[0]) == put_at
    # B on any other side of A: nothing happens
    for other in range(4):
        if other == d:
            continue
        oy, ox = C.DIRECTIONS[other]
        b_cell = (put_at[0] + oy, put_at[1] + ox)
        state = put(BLUE_SQUARE, b_cell, GREEN_PYR)
        assert cell(state, *b_cell) == GREEN_PYR and cell(state, *put_at) == BLUE_SQUARE


AGENT_DIR_RULES = [C.RULE_AGENT_NEAR_UP, C.RULE_AGENT_NEAR_RIGHT, C.RULE_AGENT_NEAR_DOWN, C.RULE_AGENT_NEAR_LEFT]


@pytest.mark.parametrize("d", range(4))
def test_directional_agent_near_rules(d):
    rule = (AGENT_DIR_RULES[d], *BLUE_SQUARE, 0, 0, *RED_BALL)
    dy, dx = C.DIRECTIONS[d]
    target = (3 + dy, 3 + dx)
    for action in (FWD, PUT):
        # facing away from the target into a wall, so forward keeps the agent in place
        facing = (d + 2) % 4
        blocker = (3 - dy, 3 - dx)
        state = make_world((3, 3), facing, rules=[rule], objects={target: BLUE_SQUARE, blocker: (C.WALL, C.GREY)})
        act(state, action)
        assert cell(state, *target) == RED_BALL
    state = make_world((3, 3), (d + 2) % 4, rules=[rule], objects={target: BLUE_SQUARE})
    act(state, TR)  # turning does not trigger it
    assert cell(state, *target) == BLUE_SQUARE
    for other in range(4):
        if other == d:
            continue
        oy, ox = C.DIRECTIONS[other]
        elsewhere = (3 + oy, 3 + ox)
        state = make_world((3, 3), UP, rules=[rule], objects={elsewhere: BLUE_SQUARE})
        act(state, PUT)
        assert cell(state, *elsewhere) == BLUE_SQUARE


def test_rules_apply_in_slot_order():
    first = (C.RULE_AGENT_HOLD, *BLUE_SQUARE, 0, 0, *RED_BALL)
    second = (C.RULE_AGENT_HOLD, *RED_BALL, 0, 0, *GREEN_PYR)
    state = make_world((3, 3), UP, rules=[first, second], objects={(2, 3): BLUE_SQUARE})
    act(state, PICK)
    assert tuple(state.pocket[0]) == GREEN_PYR  # the second rule sees the first one's product
    state = make_world((3, 3), UP, rules=[second, first], objects={(2, 3): BLUE_SQUARE})
    act(state, PICK)
    assert tuple(state.pocket[0]) == RED_BALL


def stack_worlds(worlds):
    """One batch holding copies of the single worlds ``worlds`` (of one size), rule slots padded."""
    n, cells = len(worlds), worlds[0].grid[0, ..., 0].size
    batch = engine.reset(
        np.repeat(worlds[0].grid, n, axis=0),
        np.zeros((n, 5), np.uint8),
        np.zeros((n, 1, 7), np.uint8),
        np.zeros((n, 1, 2), np.uint8),
        np.zeros(n, np.int64),
        np.zeros((n, cells)),
        np.zeros(n, np.int64),
    )
    for i, world in enumerate(worlds):
        batch.assign(np.array([i]), world)
    return batch


def test_rule_chains_within_one_step_match_single_worlds_in_a_batch():
    to_pyr = (C.RULE_AGENT_NEAR, *BLUE_SQUARE, 0, 0, *GREEN_PYR)
    to_key = (C.RULE_AGENT_NEAR, *GREEN_PYR, 0, 0, *YELLOW_KEY)
    to_ball = (C.RULE_AGENT_NEAR_UP, *YELLOW_KEY, 0, 0, *RED_BALL)
    idle = (C.RULE_AGENT_NEAR, *RED_BALL, 0, 0, *BLUE_SQUARE)
    chains = {  # rule slots -> what the square in front of the blocked agent becomes
        (to_pyr, to_key): YELLOW_KEY,  # the second slot sees the first one's product
        (to_key, to_pyr): GREEN_PYR,  # an earlier slot does not see a later one's
        (idle, to_pyr): GREEN_PYR,
        (to_pyr, to_key, to_ball): RED_BALL,
        (to_pyr, idle, to_key, idle): YELLOW_KEY,
        (idle,): BLUE_SQUARE,
    }
    worlds = [make_world((3, 3), UP, rules=list(rules), objects={(2, 3): BLUE_SQUARE}) for rules in chains]
    batch = stack_worlds(worlds)
    engine.step(batch, np.full(len(worlds), FWD), 100)
    for i, (world, expected) in enumerate(zip(worlds, chains.values())):
        act(world, FWD)
        assert tuple(batch.grid[i, 2, 3]) == cell(world, 2, 3) == expected
        assert np.array_equal(batch.grid[i], world.grid[0])


def test_assign_takes_worlds_with_fewer_or_more_rule_slots():
    to_pyr = (C.RULE_AGENT_NEAR, *BLUE_SQUARE, 0, 0, *GREEN_PYR)
    to_key = (C.RULE_AGENT_NEAR, *GREEN_PYR, 0, 0, *YELLOW_KEY)
    objects = {(2, 3): BLUE_SQUARE}
    batch = stack_worlds([make_world((3, 3), UP, rules=[to_pyr, to_key], objects=objects) for _ in range(3)])
    batch.assign(np.array([1]), make_world((3, 3), UP, rules=[to_pyr], objects=objects))
    assert batch.rules.shape[1] == 2 and not batch.rules[1, 1].any()
    wide = make_world((3, 3), UP, rules=[to_key, to_key, to_key, to_pyr], objects=objects)
    batch.assign(np.array([2]), wide)
    assert batch.rules.shape[1] == 4 and wide.rules.shape[1] == 4
    engine.step(batch, np.full(3, FWD), 100)
    assert [tuple(batch.grid[i, 2, 3]) for i in range(3)] == [YELLOW_KEY, GREEN_PYR, GREEN_PYR]


# --- goals ------------------------------------------------------------------------------------
def test_agent_hold_goal():
    goal = (C.GOAL_AGENT_HOLD, *RED_BALL, 0, 0)
    state = make_world((3, 3), UP, goal=goal, objects={(2, 3): RED_BALL})
    assert act(state, PICK)[2]
    state = make_world((3, 3), UP, goal=goal, objects={(2, 3): BLUE_SQUARE})
    assert not act(state, PICK)[2]
    state = make_world((3, 3), UP, goal=goal, pocket=RED_BALL)
    assert not act(state, FWD)[2]  # holding counts only on the pick-up step


def test_agent_on_tile_goal():
    goal = (C.GOAL_AGENT_ON_TILE, C.GOAL, C.GREEN, 0, 0)
    state = make_world((3, 3), UP, goal=goal, objects={(2, 3): (C.GOAL, C.GREEN)})
    assert act(state, FWD)[2]
    state = make_world((3, 3), UP, goal=goal, objects={(2, 3): (C.GOAL, C.RED)})
    assert not act(state, FWD)[2]


def test_agent_near_goal():
    goal = (C.GOAL_AGENT_NEAR, *RED_BALL, 0, 0)
    state = make_world((3, 3), UP, goal=goal, objects={(2, 4): RED_BALL})
    assert act(state, FWD)[2]
    state = make_world((3, 3), UP, goal=goal, objects={(1, 5): RED_BALL})
    assert not act(state, FWD)[2]
    state = make_world((3, 3), UP, goal=goal, objects={(3, 4): RED_BALL})
    assert not act(state, TR)[2]  # only forward checks it


def test_tile_near_goal():
    goal = (C.GOAL_TILE_NEAR, *BLUE_SQUARE, *GREEN_PYR)
    for put, other in [(BLUE_SQUARE, GREEN_PYR), (GREEN_PYR, BLUE_SQUARE)]:
        state = make_world((3, 3), UP, goal=goal, objects={(1, 3): other}, pocket=put)
        assert act(state, PUT)[2]
    state = make_world((3, 3), UP, goal=goal, objects={(1, 2): GREEN_PYR}, pocket=BLUE_SQUARE)
    assert not act(state, PUT)[2]


DIRECTIONAL_GOALS = [C.GOAL_TILE_NEAR_UP, C.GOAL_TILE_NEAR_RIGHT, C.GOAL_TILE_NEAR_DOWN, C.GOAL_TILE_NEAR_LEFT]


@pytest.mark.parametrize("d", range(4))
def test_directional_tile_near_goals(d):
    goal = (DIRECTIONAL_GOALS[d], *BLUE_SQUARE, *GREEN_PYR)  # B in direction d of A
    for other in range(4):
        oy, ox = C.DIRECTIONS[other]
        b_cell = (3 + oy, 3 + ox)
        agent, facing = ((4, 3), UP) if b_cell != (4, 3) else ((3, 2), RIGHT)
        state = make_world(agent, facing, goal=goal, objects={b_cell: GREEN_PYR}, pocket=BLUE_SQUARE, size=9)
        assert act(state, PUT)[2] == (other == d)
        a_cell = (3 - oy, 3 - ox)
        agent, facing = ((4, 3), UP) if a_cell != (4, 3) else ((3, 2), RIGHT)
        state = make_world(agent, facing, goal=goal, objects={a_cell: BLUE_SQUARE}, pocket=GREEN_PYR, size=9)
        assert act(state, PUT)[2] == (other == d)


AGENT_DIR_GOALS = [C.GOAL_AGENT_NEAR_UP, C.GOAL_AGENT_NEAR_RIGHT, C.GOAL_AGENT_NEAR_DOWN, C.GOAL_AGENT_NEAR_LEFT]


@pytest.mark.parametrize("d", range(4))
def test_directional_agent_near_goals(d):
    goal = (AGENT_DIR_GOALS[d], *RED_BALL, 0, 0)
    for other in range(4):
        oy, ox = C.DIRECTIONS[other]
        state = make_world((3, 3), (other + 1) % 4, goal=goal, objects={(3 + oy, 3 + ox): RED_BALL})
        assert act(state, PUT)[2] == (other == d)
    dy, dx = C.DIRECTIONS[d]
    state = make_world((3, 3), (d + 1) % 4, goal=goal, objects={(3 + dy, 3 + dx): RED_BALL})
    assert not act(state, TR)[2]


def test_position_goals_hold_on_any_action():
    state = make_world((3, 3), UP, goal=(C.GOAL_AGENT_ON_POSITION, 2, 3, 0, 0))
    assert not act(state, TR)[2]
    state = make_world((3, 3), UP, goal=(C.GOAL_AGENT_ON_POSITION, 2, 3, 0, 0))
    assert act(state, FWD)[2]
    state = make_world((3, 3), UP, goal=(C.GOAL_TILE_ON_POSITION, *RED_BALL, 2, 3), pocket=RED_BALL)
    assert act(state, PUT)[2]
    assert act(state, TR)[2]  # still there: checked on every action
    state = make_world((3, 3), UP, goal=(C.GOAL_TILE_ON_POSITION, *RED_BALL, 2, 4), pocket=RED_BALL)
    assert not act(state, PUT)[2]


def test_empty_goal_never_succeeds():
    state = make_world((3, 3), UP, objects={(2, 3): RED_BALL})
    assert not any(act(state, a)[2] for a in range(6))


# --- reward, step limit, view -----------------------------------------------------------------
def test_reward_formula_and_step_limit():
    goal = (C.GOAL_AGENT_HOLD, *RED_BALL, 0, 0)
    state = make_world((3, 3), UP, goal=goal, objects={(2, 3): RED_BALL})
    for _ in range(4):
        assert act(state, TR, max_steps=50) == (0.0, False, False)
    reward, done, success = act(state, PICK, max_steps=50)
    assert success and done
    assert reward == pytest.approx(1 - 0.9 * 5 / 50)
    assert np.float32(reward) == np.float32(1) - np.float32(0.9) * (np.float32(5) / np.float32(50))
    state = make_world((3, 3), UP, goal=goal)
    results = [act(state, TR, max_steps=3) for _ in range(3)]
    assert results == [(0.0, False, False), (0.0, False, False), (0.0, True, False)]


def test_view_orientation_all_directions():
    # markers around the agent at (4, 4) in a 9x9 room
    marks = {(3, 4): RED_BALL, (4, 5): BLUE_SQUARE, (5, 4): GREEN_PYR, (4, 3): YELLOW_KEY}
    offsets = engine.view_offsets(5)
    ahead = {UP: (3, 4), RIGHT: (4, 5), DOWN: (5, 4), LEFT: (4, 3)}
    right_of = {UP: (4, 5), RIGHT: (5, 4), DOWN: (4, 3), LEFT: (3, 4)}
    for d in range(4):
        state = make_world((4, 4), d, objects=marks, size=9)
        view = engine.observe(state, offsets)[0]
        assert view.shape == (5, 5, 2)
        assert tuple(view[4, 2]) == FLOOR  # the agent's own cell
        assert tuple(view[3, 2]) == marks[ahead[d]]
        assert tuple(view[4, 3]) == marks[right_of[d]]
        assert tuple(view[4, 1]) == marks[right_of[(d + 2) % 4]]  # left of the agent


def test_view_sees_through_walls_and_pads_outside_with_empty():
    state = make_world((1, 3), UP, objects={(2, 3): (C.WALL, C.GREY)})
    view = engine.observe(state, engine.view_offsets(5))[0]
    assert (view[:3] == 0).all()  # rows beyond the top wall are off the map
    assert tuple(view[3, 2]) == (C.WALL, C.GREY)
    state = make_world((3, 1), RIGHT, objects={(3, 2): (C.WALL, C.GREY), (3, 3): RED_BALL})
    view = engine.observe(state, engine.view_offsets(3))[0]
    assert tuple(view[1, 1]) == (C.WALL, C.GREY) and tuple(view[0, 1]) == RED_BALL


@pytest.mark.parametrize(
    ("bad", "error"), [(4, ValueError), (1, ValueError), (-3, ValueError), (5.0, TypeError), (True, TypeError)]
)
def test_bad_view_size(bad, error):
    with pytest.raises(error, match="view_size must be an odd int >= 3"):
        engine.view_offsets(bad)
    assert engine.view_offsets(np.int64(3))[0].shape == (4, 3, 3)


# --- reset ------------------------------------------------------------------------------------
def _ruleset(n_tiles: int, n_rules: int = 0, goal=(C.GOAL_AGENT_HOLD, *RED_BALL, 0, 0)) -> Ruleset:
    kinds = [C.BALL, C.SQUARE, C.PYRAMID, C.KEY, C.HEX, C.STAR]
    tiles = [(kinds[i % 6], 1 + i % 10) for i in range(n_tiles)]
    rules = [(C.RULE_AGENT_HOLD, *tiles[i % n_tiles], 0, 0, *RED_BALL) for i in range(n_rules)]
    return Ruleset(goal=goal, rules=rules, init_tiles=tiles)


def _reset(layout, rulesets, rngs):
    draws = [engine.draw_episode(layout, rng) for rng in rngs]
    goals, rules, tiles, counts = engine.stack_rulesets(rulesets)
    return engine.reset(
        np.stack([d[0] for d in draws]),
        goals,
        rules,
        tiles,
        counts,
        np.stack([d[1] for d in draws]),
        np.array([d[2] for d in draws]),
    )


def test_reset_places_every_object_and_the_agent_on_distinct_free_cells():
    layout = get_layout("R4")
    ruleset = _ruleset(6)
    for seed in range(20):
        state = _reset(layout, [ruleset], [np.random.default_rng(seed)])
        grid = state.grid[0]
        placed = sorted(map(tuple, grid[np.isin(grid[..., 0], PICKABLE)].tolist()))
        assert placed == sorted(ruleset.init_tiles)
        y, x = state.agent_pos[0]
        assert tuple(grid[y, x]) == FLOOR
        assert tuple(state.pocket[0]) == EMPTY and state.step_num[0] == 0


def test_reset_is_a_function_of_the_seed():
    layout = get_layout("R9")
    a = _reset(layout, [_ruleset(5)], [np.random.default_rng(3)])
    b = _reset(layout, [_ruleset(5)], [np.random.default_rng(3)])
    c = _reset(layout, [_ruleset(5)], [np.random.default_rng(4)])
    assert np.array_equal(a.grid, b.grid) and np.array_equal(a.agent_pos, b.agent_pos)
    assert not (np.array_equal(a.grid, c.grid) and np.array_equal(a.agent_pos, c.agent_pos))


def test_reset_rejects_too_many_objects_and_unknown_ids():
    layout = get_layout("R1")
    with pytest.raises(ValueError, match="free cells"):
        _reset(layout, [_ruleset(49)], [np.random.default_rng(0)])
    grid, keys, direction = engine.draw_episode(layout, np.random.default_rng(0))
    tiles, counts = np.zeros((1, 1, 2), np.uint8), np.array([0])
    with pytest.raises(ValueError, match="goal id 15"):
        engine.reset(
            grid[None],
            np.array([[15, 0, 0, 0, 0]], np.uint8),
            np.zeros((1, 1, 7), np.uint8),
            tiles,
            counts,
            keys[None],
            np.array([direction]),
        )
    with pytest.raises(ValueError, match="rule id 12"):
        engine.reset(
            grid[None],
            np.zeros((1, 5), np.uint8),
            np.array([[[12, 0, 0, 0, 0, 0, 0]]], np.uint8),
            tiles,
            counts,
            keys[None],
            np.array([direction]),
        )


# --- layouts ----------------------------------------------------------------------------------
def _reachable(grid: np.ndarray, start) -> set:
    passable = np.isin(grid[..., 0], (C.FLOOR, C.DOOR_CLOSED))
    seen, queue = {start}, deque([start])
    while queue:
        y, x = queue.popleft()
        for dy, dx in C.DIRECTIONS:
            n = (y + dy, x + dx)
            if passable[n] and n not in seen:
                seen.add(n)
                queue.append(n)
    return seen


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_layouts_are_walled_connected_rooms(name):
    layout = get_layout(name)
    doors_expected = {1: 0, 2: 1, 4: 4, 6: 6, 9: 12}[layout.rooms]
    for seed in range(5):
        grid = layout.generate(np.random.default_rng(seed))
        assert grid.shape == (layout.height, layout.width, 2) and grid.dtype == np.uint8
        assert (grid[[0, -1], :, 0] == C.WALL).all() and (grid[:, [0, -1], 0] == C.WALL).all()
        doors = grid[..., 0] == C.DOOR_CLOSED
        assert doors.sum() == doors_expected
        assert np.isin(grid[doors][:, 1], DOOR_COLORS).all()
        floor = list(zip(*np.nonzero(grid[..., 0] == C.FLOOR)))
        assert _reachable(grid, floor[0]) >= set(floor)


def test_layout_names_and_sizes():
    assert (get_layout("R1").height, get_layout("R6").height, get_layout("R9").height) == (9, 13, 16)
    assert get_layout("R9-25x25").width == 25
    with pytest.raises(ValueError, match="layout must be one of 'R1', 'R2', 'R4', 'R6', 'R9', 'R1-9x9'"):
        get_layout("R3")
    with pytest.raises(ValueError, match=r"got 'R1-10x10'"):
        get_layout("R1-10x10")
    with pytest.raises(TypeError, match="layout must be one of"):
        get_layout(1)


# --- batching ---------------------------------------------------------------------------------
def _rulesets_for_batching() -> list[Ruleset]:
    sq, pyr, key = BLUE_SQUARE, GREEN_PYR, YELLOW_KEY
    return [
        Ruleset(
            goal=(C.GOAL_AGENT_HOLD, *RED_BALL, 0, 0),
            rules=[(C.RULE_AGENT_HOLD, *sq, 0, 0, *RED_BALL)],
            init_tiles=[sq],
        ),
        Ruleset(
            goal=(C.GOAL_TILE_NEAR, *key, *sq), rules=[(C.RULE_TILE_NEAR, *sq, *pyr, *key)], init_tiles=[sq, pyr, sq]
        ),
        Ruleset(
            goal=(C.GOAL_AGENT_NEAR, *RED_BALL, 0, 0),
            rules=[(C.RULE_AGENT_NEAR, *pyr, 0, 0, *RED_BALL), (C.RULE_AGENT_NEAR_LEFT, *sq, 0, 0, *pyr)],
            init_tiles=[sq, sq, pyr],
        ),
        Ruleset(goal=(C.GOAL_TILE_NEAR_DOWN, *sq, *pyr), rules=[], init_tiles=[sq, pyr, RED_BALL, key]),
        Ruleset(
            goal=(C.GOAL_AGENT_NEAR_UP, *key, 0, 0),
            rules=[
                (C.RULE_TILE_NEAR_RIGHT, *sq, *pyr, *key),
                (C.RULE_TILE_NEAR_UP, *pyr, *sq, *key),
                (C.RULE_AGENT_HOLD, *RED_BALL, 0, 0, *sq),
            ],
            init_tiles=[sq, pyr, RED_BALL],
        ),
        Ruleset(
            goal=(C.GOAL_AGENT_ON_TILE, C.GOAL, C.GREEN, 0, 0),
            rules=[(C.RULE_AGENT_NEAR_DOWN, *sq, 0, 0, C.GOAL, C.GREEN)],
            init_tiles=[sq, sq, sq],
        ),
        Ruleset(
            goal=(C.GOAL_TILE_NEAR_LEFT, *sq, *RED_BALL),
            rules=[(C.RULE_TILE_NEAR_DOWN, *RED_BALL, *pyr, *sq)],
            init_tiles=[RED_BALL, pyr, pyr],
        ),
    ]


def test_batched_equals_single_worlds():
    layout = get_layout("R2")
    rulesets = _rulesets_for_batching()
    n, steps, max_steps = len(rulesets), 600, 60
    offsets = engine.view_offsets(5)
    action_rng = np.random.default_rng(123)
    actions = action_rng.integers(0, 6, size=(steps, n))

    def run_single(i):
        rng = np.random.default_rng(1000 + i)
        state = _reset(layout, [rulesets[i]], [rng])
        out = [engine.observe(state, offsets)[0]]
        for t in range(steps):
            reward, done, success = engine.step(state, actions[t, i : i + 1], max_steps)
            out.append((float(reward[0]), bool(done[0]), bool(success[0])))
            if done[0]:
                state = _reset(layout, [rulesets[i]], [rng])
            out.append(engine.observe(state, offsets)[0])
        return out

    singles = [run_single(i) for i in range(n)]
    rngs = [np.random.default_rng(1000 + i) for i in range(n)]
    state = _reset(layout, rulesets, rngs)
    batched = [[engine.observe(state, offsets)[i]] for i in range(n)]
    successes = 0
    for t in range(steps):
        reward, done, success = engine.step(state, actions[t], max_steps)
        successes += int(success.sum())
        for i in range(n):
            batched[i].append((float(reward[i]), bool(done[i]), bool(success[i])))
        idx = np.flatnonzero(done)
        if len(idx):
            state.assign(idx, _reset(layout, [rulesets[i] for i in idx], [rngs[i] for i in idx]))
        view = engine.observe(state, offsets)
        for i in range(n):
            batched[i].append(view[i])
    for single, batch in zip(singles, batched):
        for a, b in zip(single, batch):
            if isinstance(a, tuple):
                assert a == b
            else:
                assert np.array_equal(a, b)
    assert successes > 0  # the comparison covered goal steps too
