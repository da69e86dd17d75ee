"""Integer encoding of XLand-NS: tiles, colours, actions, directions, goal and rule kinds.

Every id matches XLand-MiniGrid's (``core/constants.py``, ``core/rules.py``, ``core/goals.py``).
A grid cell is ``[tile_id, colour_id]`` (uint8), a goal is five uint8
``[goal_id, a_tile, a_colour, b_tile, b_colour]`` and a rule is seven uint8
``[rule_id, a_tile, a_colour, b_tile, b_colour, prod_tile, prod_colour]``. One-object goals and
rules (hold, agent-near, on-tile) leave ``b`` at ``(0, 0)``; the tile-on-position goal keeps its
target cell ``(row, col)`` in ``b``, the agent-on-position goal in ``a``. A rule's product is
always its last pair: here the layout differs from XLand-MiniGrid's, which stores the product of
a one-object rule right after its object (``[rule_id, a_tile, a_colour, prod_tile, prod_colour,
0, 0]``). What each kind does is :mod:`cicrl_bench.xland.semantics`.
"""

from __future__ import annotations

import numpy as np

# --- tiles -----------------------------------------------------------------------------------
EMPTY = 0
FLOOR = 1
WALL = 2
BALL = 3
SQUARE = 4
PYRAMID = 5
GOAL = 6
KEY = 7
DOOR_LOCKED = 8
DOOR_CLOSED = 9
DOOR_OPEN = 10
HEX = 11
STAR = 12
NUM_TILES = 13

TILE_NAMES = (
    "empty",
    "floor",
    "wall",
    "ball",
    "square",
    "pyramid",
    "goal",
    "key",
    "door_locked",
    "door_closed",
    "door_open",
    "hex",
    "star",
)

# --- colours ---------------------------------------------------------------------------------
COLOR_EMPTY = 0
RED = 1
GREEN = 2
BLUE = 3
PURPLE = 4
YELLOW = 5
GREY = 6
BLACK = 7
ORANGE = 8
WHITE = 9
BROWN = 10
PINK = 11
NUM_COLORS = 12

COLOR_NAMES = (
    "empty",
    "red",
    "green",
    "blue",
    "purple",
    "yellow",
    "grey",
    "black",
    "orange",
    "white",
    "brown",
    "pink",
)

# --- actions ---------------------------------------------------------------------------------
MOVE_FORWARD = 0
TURN_RIGHT = 1
TURN_LEFT = 2
PICK_UP = 3
PUT_DOWN = 4
TOGGLE = 5
NUM_ACTIONS = 6

ACTION_NAMES = ("forward", "turn_right", "turn_left", "pick_up", "put_down", "toggle")

# --- directions: 0 up, 1 right, 2 down, 3 left; offsets are (d_row, d_col) -------------------
UP = 0
RIGHT = 1
DOWN = 2
LEFT = 3
DIRECTIONS = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)], dtype=np.int64)
DIRECTIONS.setflags(write=False)
#: ``OPPOSITE[d]``: the direction opposite ``d``.
OPPOSITE = (DOWN, LEFT, UP, RIGHT)

# --- goal kinds ------------------------------------------------------------------------------
GOAL_EMPTY = 0
GOAL_AGENT_HOLD = 1
GOAL_AGENT_ON_TILE = 2
GOAL_AGENT_NEAR = 3
GOAL_TILE_NEAR = 4
GOAL_TILE_ON_POSITION = 5
GOAL_AGENT_ON_POSITION = 6
GOAL_TILE_NEAR_UP = 7
GOAL_TILE_NEAR_RIGHT = 8
GOAL_TILE_NEAR_DOWN = 9
GOAL_TILE_NEAR_LEFT = 10
GOAL_AGENT_NEAR_UP = 11
GOAL_AGENT_NEAR_RIGHT = 12
GOAL_AGENT_NEAR_DOWN = 13
GOAL_AGENT_NEAR_LEFT = 14
NUM_GOALS = 15
GOAL_LEN = 5
#: Offsets of a goal's ``a`` and ``b`` pairs.
GOAL_A, GOAL_B = 1, 3

# --- rule kinds ------------------------------------------------------------------------------
RULE_EMPTY = 0
RULE_AGENT_HOLD = 1
RULE_AGENT_NEAR = 2
RULE_TILE_NEAR = 3
RULE_TILE_NEAR_UP = 4
RULE_TILE_NEAR_RIGHT = 5
RULE_TILE_NEAR_DOWN = 6
RULE_TILE_NEAR_LEFT = 7
RULE_AGENT_NEAR_UP = 8
RULE_AGENT_NEAR_RIGHT = 9
RULE_AGENT_NEAR_DOWN = 10
RULE_AGENT_NEAR_LEFT = 11
NUM_RULES = 12
RULE_LEN = 7
#: Offsets of a rule's ``a``, ``b`` and product pairs.
RULE_A, RULE_B, RULE_PRODUCT = 1, 3, 5
