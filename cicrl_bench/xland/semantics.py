"""What every XLand-NS rule and goal kind does, the tile classes, and the code of a ``(tile, colour)`` pair.

This module is the one statement of XLand-NS semantics. The batched engine (:mod:`.engine`), the
single-world engine (:mod:`.scalar`) and the planner (:mod:`.planner`) each compile their own
fast form from :data:`RULES`, :data:`GOALS` and the tile classes; :mod:`.ruleset` reads them to
validate and describe rulesets. The facts are XLand-MiniGrid's: ``core/constants.py`` (tile
classes), ``core/actions.py`` (what each action does and which cell it changes),
``core/rules.py`` and ``core/goals.py`` (the kinds).

**The changed cell.** Every action has one: the agent's cell (after the move) for forward and
the turns, the cell in front of the agent for pick up, put down and toggle (:data:`ACTS_ON_FRONT`).

**Categories** (how a kind is checked; ``a`` and ``b`` are the kind's two pairs):

* hold: the pocket holds ``a``; a rule replaces the pocket with its product.
* agent-near: ``a`` lies next to the agent in one of the directions ``dirs_a``; a rule turns every
  such neighbour into its product.
* tile-near: the changed cell holds ``a`` and ``b`` lies next to it in one of ``dirs_a``, or it
  holds ``b`` and ``a`` lies next to it in one of ``dirs_b``; a rule turns every such neighbour
  into its product and leaves ``leftover`` at the changed cell. "``b`` lies in direction ``d`` of
  ``a``" is ``dirs_a = (d,)``, ``dirs_b = (OPPOSITE[d],)``.
* on-tile (goal): the agent stands on ``a``.
* tile-on-position (goal): the cell ``b`` = ``(row, col)`` holds ``a``.
* agent-on-position (goal): the agent stands on the cell ``a`` = ``(row, col)``.
* none: never holds and never fires (kind 0, the padding of rule and goal tables).

A kind is checked only after the actions in its ``triggers``, and then whether or not the action
changed anything (a tile-near rule fires on a put down that failed, an agent-near rule on a forward
move into a wall). Rules are checked in slot order, each on the grid the previous ones left; the
goal is checked after every rule. Neighbours are read before any is written.

**The pair code.** Inside the engines a ``(tile, colour)`` pair is the integer
:func:`pair_code` ``= tile | colour << 8``: what a little-endian uint16 (:data:`PAIR_DTYPE`) read of
the two bytes ``[tile, colour]`` gives, so the batched engine reads a whole grid's codes through a
view. Public APIs (rulesets, the planner's states, accessors) speak in ``(tile, colour)`` tuples.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from . import constants as C

# --- cells ---------------------------------------------------------------------------------------
#: An empty floor cell: what a pick up leaves behind, what a firing tile-near rule leaves at the
#: changed cell, and the product that makes a rule's inputs vanish.
FLOOR_PAIR = (C.FLOOR, C.BLACK)
#: What a cell beyond the map edge reads as (the padding of XLand-MiniGrid's view and neighbours).
OFF_MAP = (C.EMPTY, C.COLOR_EMPTY)

# --- tile classes (XLand-MiniGrid's ``core/constants.py``) ---------------------------------------
#: Tiles the agent can move onto.
WALKABLE = (C.FLOOR, C.GOAL, C.DOOR_OPEN)
#: Tiles the agent can pick up.
PICKABLE = (C.BALL, C.SQUARE, C.PYRAMID, C.KEY, C.HEX, C.STAR)
#: Tiles the agent can put the held object on.
FREE_TO_PUT_DOWN = (C.FLOOR,)
#: Tiles a ruleset may name as objects and place in a world (the pickable ones and goal tiles).
OBJECT_TILES = (C.BALL, C.SQUARE, C.PYRAMID, C.GOAL, C.KEY, C.HEX, C.STAR)

#: Actions whose changed cell is the one in front of the agent (the others change the agent's cell).
ACTS_ON_FRONT = (C.PICK_UP, C.PUT_DOWN, C.TOGGLE)


def tile_flags(tiles: Iterable[int]) -> tuple[bool, ...]:
    """Membership in ``tiles`` for every tile byte ``0..255``: a table indexed by a cell's tile id."""
    members = frozenset(tiles)
    return tuple(t in members for t in range(256))


# --- the pair code -------------------------------------------------------------------------------
#: The dtype whose view of ``[tile, colour]`` uint8 pairs gives their :func:`pair_code`.
PAIR_DTYPE = np.dtype("<u2")
_TILE_BITS = 0xFF
_COLOUR_BITS = 0xFF00
_COLOUR_SHIFT = 8

_Code = TypeVar("_Code", int, np.ndarray)


def pair_code(tile: int, colour: int) -> int:
    """The code of the pair ``(tile, colour)``: ``tile | colour << 8``."""
    return tile | colour << _COLOUR_SHIFT


def pair_of(code: int) -> tuple[int, int]:
    """The ``(tile, colour)`` pair of ``code``."""
    return code & _TILE_BITS, code >> _COLOUR_SHIFT


def tile_of(code: _Code) -> _Code:
    """The tile id of ``code`` (an int or an integer array of codes)."""
    return code & _TILE_BITS


def with_tile(code: _Code, tile: int) -> _Code:
    """``code`` with its tile replaced by ``tile`` and its colour kept (ints or integer arrays)."""
    return code & _COLOUR_BITS | tile


# --- kinds ---------------------------------------------------------------------------------------
class RuleCategory(enum.IntEnum):
    """How a rule kind is checked. The two near checks come last, so ``>= AGENT_NEAR`` selects them."""

    NONE = 0
    HOLD = 1
    AGENT_NEAR = 2
    TILE_NEAR = 3


class GoalCategory(enum.IntEnum):
    """How a goal kind is checked."""

    NONE = 0
    HOLD = 1
    ON_TILE = 2
    AGENT_NEAR = 3
    TILE_NEAR = 4
    TILE_ON_POSITION = 5
    AGENT_ON_POSITION = 6


class Operand(enum.Enum):
    """What a pair of a goal or rule encodes."""

    NONE = "none"  #: unused, ``(0, 0)``
    OBJECT = "object"  #: a ``(tile, colour)`` object of :data:`OBJECT_TILES`
    POSITION = "position"  #: a ``(row, col)`` cell


_RULE_OPERANDS = {
    RuleCategory.NONE: (Operand.NONE, Operand.NONE),
    RuleCategory.HOLD: (Operand.OBJECT, Operand.NONE),
    RuleCategory.AGENT_NEAR: (Operand.OBJECT, Operand.NONE),
    RuleCategory.TILE_NEAR: (Operand.OBJECT, Operand.OBJECT),
}
_GOAL_OPERANDS = {
    GoalCategory.NONE: (Operand.NONE, Operand.NONE),
    GoalCategory.HOLD: (Operand.OBJECT, Operand.NONE),
    GoalCategory.ON_TILE: (Operand.OBJECT, Operand.NONE),
    GoalCategory.AGENT_NEAR: (Operand.OBJECT, Operand.NONE),
    GoalCategory.TILE_NEAR: (Operand.OBJECT, Operand.OBJECT),
    GoalCategory.TILE_ON_POSITION: (Operand.OBJECT, Operand.POSITION),
    GoalCategory.AGENT_ON_POSITION: (Operand.POSITION, Operand.NONE),
}


@dataclass(frozen=True)
class RuleSpec:
    """One rule kind: ``category`` checked after the actions ``triggers`` in the directions
    ``dirs_a`` / ``dirs_b`` (see the module docstring); a firing tile-near rule leaves ``leftover``
    at the changed cell. A rule's product is an object or :data:`FLOOR_PAIR` (the inputs vanish)."""

    kind: int
    name: str
    category: RuleCategory
    triggers: tuple[int, ...]
    dirs_a: tuple[int, ...] = ()
    dirs_b: tuple[int, ...] = ()
    leftover: tuple[int, int] | None = None

    @property
    def operands(self) -> tuple[Operand, Operand]:
        """What the rule's ``a`` and ``b`` pairs hold."""
        return _RULE_OPERANDS[self.category]


@dataclass(frozen=True)
class GoalSpec:
    """One goal kind: ``category`` checked after the actions ``triggers`` in the directions
    ``dirs_a`` / ``dirs_b`` (see the module docstring)."""

    kind: int
    name: str
    category: GoalCategory
    triggers: tuple[int, ...]
    dirs_a: tuple[int, ...] = ()
    dirs_b: tuple[int, ...] = ()

    @property
    def operands(self) -> tuple[Operand, Operand]:
        """What the goal's ``a`` and ``b`` pairs hold."""
        return _GOAL_OPERANDS[self.category]

    @property
    def depends_on_layout(self) -> bool:
        """Whether success depends on where things are on the map, not only on which objects meet."""
        return self.category in (GoalCategory.ON_TILE, GoalCategory.TILE_ON_POSITION, GoalCategory.AGENT_ON_POSITION)


ALL_DIRECTIONS = (C.UP, C.RIGHT, C.DOWN, C.LEFT)
_FORWARD = (C.MOVE_FORWARD,)
_FORWARD_OR_PUT = (C.MOVE_FORWARD, C.PUT_DOWN)
_PICK = (C.PICK_UP,)
_PUT = (C.PUT_DOWN,)
_EVERY_ACTION = tuple(range(C.NUM_ACTIONS))

_R = RuleCategory
#: Every rule kind, indexed by its id.
RULES = (
    RuleSpec(C.RULE_EMPTY, "empty", _R.NONE, ()),
    RuleSpec(C.RULE_AGENT_HOLD, "agent_hold", _R.HOLD, _PICK),
    RuleSpec(C.RULE_AGENT_NEAR, "agent_near", _R.AGENT_NEAR, _FORWARD, ALL_DIRECTIONS),
    RuleSpec(C.RULE_TILE_NEAR, "tile_near", _R.TILE_NEAR, _PUT, ALL_DIRECTIONS, ALL_DIRECTIONS, FLOOR_PAIR),
    # b lies in the named direction of a
    RuleSpec(C.RULE_TILE_NEAR_UP, "tile_near_up", _R.TILE_NEAR, _PUT, (C.UP,), (C.DOWN,), FLOOR_PAIR),
    RuleSpec(C.RULE_TILE_NEAR_RIGHT, "tile_near_right", _R.TILE_NEAR, _PUT, (C.RIGHT,), (C.LEFT,), FLOOR_PAIR),
    RuleSpec(C.RULE_TILE_NEAR_DOWN, "tile_near_down", _R.TILE_NEAR, _PUT, (C.DOWN,), (C.UP,), FLOOR_PAIR),
    RuleSpec(C.RULE_TILE_NEAR_LEFT, "tile_near_left", _R.TILE_NEAR, _PUT, (C.LEFT,), (C.RIGHT,), FLOOR_PAIR),
    # a lies in the named direction of the agent
    RuleSpec(C.RULE_AGENT_NEAR_UP, "agent_near_up", _R.AGENT_NEAR, _FORWARD_OR_PUT, (C.UP,)),
    RuleSpec(C.RULE_AGENT_NEAR_RIGHT, "agent_near_right", _R.AGENT_NEAR, _FORWARD_OR_PUT, (C.RIGHT,)),
    RuleSpec(C.RULE_AGENT_NEAR_DOWN, "agent_near_down", _R.AGENT_NEAR, _FORWARD_OR_PUT, (C.DOWN,)),
    RuleSpec(C.RULE_AGENT_NEAR_LEFT, "agent_near_left", _R.AGENT_NEAR, _FORWARD_OR_PUT, (C.LEFT,)),
)

_G = GoalCategory
#: Every goal kind, indexed by its id.
GOALS = (
    GoalSpec(C.GOAL_EMPTY, "empty", _G.NONE, ()),
    GoalSpec(C.GOAL_AGENT_HOLD, "agent_hold", _G.HOLD, _PICK),
    GoalSpec(C.GOAL_AGENT_ON_TILE, "agent_on_tile", _G.ON_TILE, _FORWARD),
    GoalSpec(C.GOAL_AGENT_NEAR, "agent_near", _G.AGENT_NEAR, _FORWARD, ALL_DIRECTIONS),
    GoalSpec(C.GOAL_TILE_NEAR, "tile_near", _G.TILE_NEAR, _PUT, ALL_DIRECTIONS, ALL_DIRECTIONS),
    GoalSpec(C.GOAL_TILE_ON_POSITION, "tile_on_position", _G.TILE_ON_POSITION, _EVERY_ACTION),
    GoalSpec(C.GOAL_AGENT_ON_POSITION, "agent_on_position", _G.AGENT_ON_POSITION, _EVERY_ACTION),
    # b lies in the named direction of a
    GoalSpec(C.GOAL_TILE_NEAR_UP, "tile_near_up", _G.TILE_NEAR, _PUT, (C.UP,), (C.DOWN,)),
    GoalSpec(C.GOAL_TILE_NEAR_RIGHT, "tile_near_right", _G.TILE_NEAR, _PUT, (C.RIGHT,), (C.LEFT,)),
    GoalSpec(C.GOAL_TILE_NEAR_DOWN, "tile_near_down", _G.TILE_NEAR, _PUT, (C.DOWN,), (C.UP,)),
    GoalSpec(C.GOAL_TILE_NEAR_LEFT, "tile_near_left", _G.TILE_NEAR, _PUT, (C.LEFT,), (C.RIGHT,)),
    # a lies in the named direction of the agent
    GoalSpec(C.GOAL_AGENT_NEAR_UP, "agent_near_up", _G.AGENT_NEAR, _FORWARD_OR_PUT, (C.UP,)),
    GoalSpec(C.GOAL_AGENT_NEAR_RIGHT, "agent_near_right", _G.AGENT_NEAR, _FORWARD_OR_PUT, (C.RIGHT,)),
    GoalSpec(C.GOAL_AGENT_NEAR_DOWN, "agent_near_down", _G.AGENT_NEAR, _FORWARD_OR_PUT, (C.DOWN,)),
    GoalSpec(C.GOAL_AGENT_NEAR_LEFT, "agent_near_left", _G.AGENT_NEAR, _FORWARD_OR_PUT, (C.LEFT,)),
)


def rule_spec(kind: int) -> RuleSpec:
    """The spec of rule id ``kind``; ``ValueError`` for an unknown id."""
    if not 0 <= kind < len(RULES):
        raise ValueError(f"rule id must be in 0..{len(RULES) - 1}, got {kind}")
    return RULES[kind]


def goal_spec(kind: int) -> GoalSpec:
    """The spec of goal id ``kind``; ``ValueError`` for an unknown id."""
    if not 0 <= kind < len(GOALS):
        raise ValueError(f"goal id must be in 0..{len(GOALS) - 1}, got {kind}")
    return GOALS[kind]
