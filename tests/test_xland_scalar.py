"""ScalarWorld, the single-env step path, reproduces the batched engine (B=1) exactly."""

from __future__ import annotations

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import engine
from cicrl_bench.xland.generator import PRESETS, sample_ruleset
from cicrl_bench.xland.layouts import get_layout
from cicrl_bench.xland.scalar import ScalarWorld
from cicrl_bench.xland.world import XLandWorld

A = (C.SQUARE, C.BLUE)
B = (C.PYRAMID, C.GREEN)
PRODUCT = (C.STAR, C.PINK)  # never placed: seeing it means a rule fired
KEY = (C.KEY, C.YELLOW)
RED_KEY = (C.KEY, C.RED)  # opens no door of this module's worlds
FLOOR = (C.FLOOR, C.BLACK)
EMPTY = (C.EMPTY, C.EMPTY)
CELL_TILES = [FLOOR] * 6 + [
    A,
    A,
    B,
    B,
    KEY,
    (C.WALL, C.GREY),
    (C.DOOR_CLOSED, C.RED),
    (C.DOOR_LOCKED, C.YELLOW),
    (C.DOOR_OPEN, C.RED),
    (C.GOAL, C.GREEN),
    EMPTY,
]
POCKETS = [EMPTY, A, B, KEY, RED_KEY]
# pick up / put down / forward get extra weight: they are what rules and goals react to
ACTION_P = np.array([3, 1, 1, 2, 2, 1], dtype=float) / 10


def _reset_state(layout, ruleset, rng) -> engine.XLandState:
    grid, keys, direction = engine.draw_episode(layout, rng)
    goals, rules, tiles, counts = engine.stack_rulesets([ruleset])
    return engine.reset(grid[None], goals, rules, tiles, counts, keys[None], np.array([direction]))


def _twin(state: engine.XLandState, view_size: int, max_steps: int) -> ScalarWorld:
    world = ScalarWorld(state.grid.shape[1], state.grid.shape[2], view_size, max_steps)
    world.load(state)
    return world


def _assert_same(state: engine.XLandState, world: ScalarWorld, offsets, where: str) -> None:
    assert np.array_equal(world.grid, state.grid[0]), where
    assert world.agent_position == tuple(int(v) for v in state.agent_pos[0]), where
    assert world.agent_direction == int(state.agent_dir[0]), where
    assert world.pocket == tuple(int(v) for v in state.pocket[0]), where
    assert world.step_count == int(state.step_num[0]), where
    expected, view = engine.observe(state, offsets)[0], world.observe()
    assert view.dtype == expected.dtype and view.shape == expected.shape, where
    assert view.tobytes() == expected.tobytes(), where


def _step_both(state, world, action, max_steps, offsets, where):
    reward, done, success = engine.step(state, np.array([action]), max_steps)
    got = world.step(action)
    assert type(got[0]) is float and type(got[1]) is bool and type(got[2]) is bool
    assert got == (float(reward[0]), bool(done[0]), bool(success[0])), where
    assert np.float32(got[0]) == reward[0], where
    _assert_same(state, world, offsets, where)
    return got


# --- sampled rulesets on every layout --------------------------------------------------------
@pytest.mark.parametrize("preset", list(PRESETS))
def test_random_play_matches_the_engine_on_every_layout(preset):
    rng = np.random.default_rng(sorted(PRESETS).index(preset))
    steps = successes = 0
    for i, name in enumerate(("R1", "R2", "R4", "R6", "R9")):
        layout = get_layout(name)
        for j in range(3):
            view_size, max_steps = (3, 5, 7)[(i + j) % 3], 40 + 20 * j
            offsets = engine.view_offsets(view_size)
            ruleset = sample_ruleset(rng, preset)
            state = _reset_state(layout, ruleset, rng)
            world = _twin(state, view_size, max_steps)
            _assert_same(state, world, offsets, "reset")
            for t in range(200):
                action = int(rng.choice(6, p=ACTION_P))
                _, done, success = _step_both(state, world, action, max_steps, offsets, f"{name} {ruleset} t{t}")
                steps += 1
                successes += success
                if done:
                    state = _reset_state(layout, ruleset, rng)
                    world.load(state)
    assert steps == 5 * 3 * 200
    if preset == "trivial":
        assert successes > 0  # goal steps (and their rewards) were compared too


# --- hand-built worlds for every rule and goal kind ------------------------------------------
def _random_world(rng, goal, rules, *, walls: bool, size: int = 6) -> engine.XLandState:
    """A cluttered ``size x size`` world (walled or open to the map edge) around ``goal``/``rules``."""
    picks = rng.integers(len(CELL_TILES), size=(size, size))
    grid = np.array([[CELL_TILES[k] for k in row] for row in picks], dtype=np.uint8)
    if walls:
        grid[[0, -1], :] = (C.WALL, C.GREY)
        grid[:, [0, -1]] = (C.WALL, C.GREY)
    grid[1, 1] = FLOOR  # the engine needs a free cell to place the agent (moved below)
    rule_arr = np.zeros((1, max(1, len(rules)), C.RULE_LEN), dtype=np.uint8)
    for slot, rule in enumerate(rules):
        rule_arr[0, slot] = rule
    state = engine.reset(
        grid[None],
        np.array([goal], dtype=np.uint8),
        rule_arr,
        np.zeros((1, 1, 2), np.uint8),
        np.array([0]),
        np.zeros((1, size * size)),
        np.array([rng.integers(4)]),
    )
    lo, hi = (1, size - 1) if walls else (0, size)
    state.agent_pos[0] = rng.integers(lo, hi, size=2)
    state.pocket[0] = POCKETS[rng.integers(len(POCKETS))]
    return state


def _fuzz(goal, rules, rng, worlds=120, steps=8, view_size=3, max_steps=6):
    """Run random worlds through engine and scalar in lockstep; return (successes, rule firings)."""
    offsets = engine.view_offsets(view_size)
    successes = fired = 0
    for w in range(worlds):
        state = _random_world(rng, goal, rules, walls=w % 2 == 0)
        world = _twin(state, view_size, max_steps)
        _assert_same(state, world, offsets, "load")
        for t in range(steps):
            successes += _step_both(state, world, int(rng.choice(6, p=ACTION_P)), max_steps, offsets, f"w{w} t{t}")[2]
        fired += PRODUCT in map(tuple, state.grid[0].reshape(-1, 2).tolist()) or world.pocket == PRODUCT
    return successes, fired


@pytest.mark.parametrize("kind", range(1, C.NUM_RULES))
def test_every_rule_kind_matches_the_engine(kind):
    one_object = kind in (C.RULE_AGENT_HOLD, C.RULE_AGENT_NEAR) or kind >= C.RULE_AGENT_NEAR_UP
    rule = (kind, *A, *(EMPTY if one_object else B), *PRODUCT)
    _, fired = _fuzz((C.GOAL_EMPTY, 0, 0, 0, 0), [rule], np.random.default_rng(kind))
    assert fired > 0


def test_rules_chain_in_slot_order_like_the_engine():
    rules = [
        (C.RULE_AGENT_HOLD, *A, 0, 0, *B),
        (C.RULE_AGENT_HOLD, *B, 0, 0, *PRODUCT),
        (C.RULE_TILE_NEAR, *A, *B, *KEY),
        (C.RULE_TILE_NEAR_LEFT, *KEY, *A, *PRODUCT),
        (C.RULE_AGENT_NEAR_DOWN, *KEY, 0, 0, *A),
        (C.RULE_AGENT_NEAR, *B, 0, 0, *FLOOR),
    ]
    _, fired = _fuzz((C.GOAL_AGENT_HOLD, *PRODUCT, 0, 0), rules, np.random.default_rng(99))
    assert fired > 0


def test_rules_on_empty_tiles_read_off_map_cells_like_the_engine():
    # (EMPTY, EMPTY) inputs match the cells beyond the map edge, which are written at the clamped cell
    rules = [(C.RULE_AGENT_NEAR, *EMPTY, 0, 0, *PRODUCT), (C.RULE_TILE_NEAR, *FLOOR, *EMPTY, *PRODUCT)]
    _, fired = _fuzz((C.GOAL_EMPTY, 0, 0, 0, 0), rules, np.random.default_rng(5))
    assert fired > 0


GOALS = [
    (C.GOAL_AGENT_HOLD, *A, 0, 0),
    (C.GOAL_AGENT_ON_TILE, C.GOAL, C.GREEN, 0, 0),
    (C.GOAL_AGENT_NEAR, *A, 0, 0),
    (C.GOAL_TILE_NEAR, *A, *B),
    (C.GOAL_TILE_ON_POSITION, *A, 2, 3),
    (C.GOAL_AGENT_ON_POSITION, 2, 3, 0, 0),
    *[(kind, *A, *B) for kind in range(C.GOAL_TILE_NEAR_UP, C.GOAL_TILE_NEAR_LEFT + 1)],
    *[(kind, *A, 0, 0) for kind in range(C.GOAL_AGENT_NEAR_UP, C.GOAL_AGENT_NEAR_LEFT + 1)],
]


@pytest.mark.parametrize("goal", GOALS, ids=lambda g: f"goal{g[0]}")
def test_every_goal_kind_matches_the_engine(goal):
    successes, _ = _fuzz(goal, [], np.random.default_rng(100 + goal[0]))
    assert successes > 0


# targets off the 6x6 map; (2, 10) would wrap onto cell (3, 0) of a naively indexed padded grid
@pytest.mark.parametrize(
    "goal",
    [
        (C.GOAL_TILE_ON_POSITION, *A, 6, 1),
        (C.GOAL_TILE_ON_POSITION, *A, 2, 10),
        (C.GOAL_TILE_ON_POSITION, *A, 250, 1),
        (C.GOAL_AGENT_ON_POSITION, 2, 10, 0, 0),
        (C.GOAL_AGENT_ON_POSITION, 200, 200, 0, 0),
        (C.GOAL_EMPTY, 0, 0, 0, 0),
    ],
)
def test_goals_that_cannot_hold_never_succeed(goal):
    assert _fuzz(goal, [], np.random.default_rng(7), worlds=60)[0] == 0


def test_step_limit_reward_and_later_steps_match_the_engine():
    rng = np.random.default_rng(3)
    goal = (C.GOAL_TILE_ON_POSITION, *A, 2, 2)  # checked on every action: success on many steps
    for max_steps in (1, 7, 1000, 3 * 10**7):
        state = _random_world(rng, goal, [], walls=True)
        state.grid[0, 2, 2] = A
        world = _twin(state, 5, max_steps)
        offsets = engine.view_offsets(5)
        for t in range(12):  # past the limit too: the counter keeps going, as in the engine
            _reward, done, success = _step_both(state, world, int(rng.integers(6)), max_steps, offsets, f"t{t}")
            assert success and done


# --- XLandWorld on top of it -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("preset", "layout", "view_size"), [("trivial", "R1", 5), ("high", "R9", 7), ("small", "R4-13x13", 3)]
)
def test_xland_world_steps_like_the_batched_engine(preset, layout, view_size):
    world = XLandWorld(preset=preset, layout=layout, view_size=view_size, max_steps=50)
    ref_layout, offsets = get_layout(layout), engine.view_offsets(view_size)
    rng = np.random.default_rng(11)
    world.begin_lifetime(rng)
    ruleset = world.make_dynamics({}, rng)
    world_rng, ref_rng = np.random.default_rng(12), np.random.default_rng(12)
    obs = world.reset_world(ruleset, world_rng)
    state = _reset_state(ref_layout, ruleset, ref_rng)
    assert np.array_equal(obs, engine.observe(state, offsets)[0])
    for t in range(400):
        action = np.int64(rng.choice(6, p=ACTION_P))
        previous = obs.copy()
        obs, reward, done, success, extra = world.step_world(action)
        expected = engine.step(state, np.array([action]), 50)
        assert (reward, done, success) == (float(expected[0][0]), bool(expected[1][0]), bool(expected[2][0]))
        assert extra == {} and obs.flags.c_contiguous and world.observation_space.contains(obs)
        assert obs.tobytes() == engine.observe(state, offsets)[0].tobytes(), t
        assert np.array_equal(world.grid, state.grid[0]) and world.pocket == tuple(state.pocket[0].tolist())
        assert world.agent_position == tuple(state.agent_pos[0].tolist()) and world.step_count == state.step_num[0]
        assert not np.shares_memory(obs, previous)
        if done:
            obs = world.reset_world(ruleset, world_rng)
            state = _reset_state(ref_layout, ruleset, ref_rng)


def test_grid_accessor_is_live_and_read_only():
    world = XLandWorld(layout="R1", max_steps=20)
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    world.reset_world(world.make_dynamics({}, rng), rng)
    grid = world.grid
    with pytest.raises(ValueError):
        grid[1, 1] = 0
    for _ in range(200):
        world.step_world(int(rng.integers(6)))
        assert np.array_equal(grid, world.grid)


# --- errors ----------------------------------------------------------------------------------
def test_scalar_world_rejects_bad_use():
    with pytest.raises(ValueError, match="view_size"):
        ScalarWorld(7, 7, 4, 10)
    with pytest.raises(ValueError, match="max_steps"):
        ScalarWorld(7, 7, 5, 0)
    with pytest.raises(ValueError, match="height"):
        ScalarWorld(0, 7, 5, 10)
    world = ScalarWorld(7, 7, 5, 10)
    with pytest.raises(RuntimeError, match="load"):
        world.step(0)
    state = _random_world(np.random.default_rng(0), (C.GOAL_EMPTY, 0, 0, 0, 0), [], walls=True, size=6)
    with pytest.raises(ValueError, match="grid shape"):
        world.load(state)
    state = _random_world(np.random.default_rng(0), (C.GOAL_EMPTY, 0, 0, 0, 0), [], walls=True, size=7)
    world.load(state)
    for bad in (6, -1, np.int64(6)):
        with pytest.raises(ValueError, match=f"action must be an int >= 0 and <= 5, got {bad}"):
            world.step(bad)
    for bad in (1.0, True, "1"):
        with pytest.raises(TypeError, match="action must be an int"):
            world.step(bad)
    direction = world.agent_direction
    world.step(np.uint8(C.TURN_RIGHT))  # numpy ints are ints
    assert world.agent_direction == (direction + 1) % 4
    with pytest.raises(TypeError, match="height must be an int"):
        ScalarWorld(7.0, 7, 5, 10)
    state.agent_pos[0] = (7, 0)
    with pytest.raises(ValueError, match="agent position"):
        world.load(state)
