"""An XLand-NS ruleset: the goal, the production rules and the objects placed in every episode.

A ruleset is the *dynamics* of XLand-NS: the lifetime's schedule swaps rulesets, the layout is
re-drawn every inner episode. Encodings follow :mod:`cicrl_bench.xland.constants`:

* ``goal``: ``(goal_id, a_tile, a_colour, b_tile, b_colour)``; one-object goals leave ``b`` at
  ``(0, 0)``; the target cell ``(row, col)`` of the on-position goals is in ``b`` for
  tile-on-position and in ``a`` for agent-on-position (as XLand-MiniGrid encodes them).
* each rule: ``(rule_id, a_tile, a_colour, b_tile, b_colour, prod_tile, prod_colour)``; the
  product is always in the last pair, one-object rules (hold, agent-near) leave ``b`` at
  ``(0, 0)``. A product ``(FLOOR, BLACK)`` makes its input vanish.
* ``init_tiles``: the ``(tile, colour)`` objects put on free cells of each new layout.

:attr:`Ruleset.uid` names a ruleset by content (goal, rules, initial tiles), identically in every
process; it is the ``dynamics_id`` of XLand-NS.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from . import constants as C

#: Tiles that may be placed as objects (the generator's object kinds).
OBJECT_TILES = (C.BALL, C.SQUARE, C.PYRAMID, C.GOAL, C.KEY, C.HEX, C.STAR)
#: Object colours the generator draws from (and that :func:`random_color_permutation` shuffles).
OBJECT_COLORS = (C.RED, C.GREEN, C.BLUE, C.PURPLE, C.YELLOW, C.GREY, C.WHITE, C.BROWN, C.PINK, C.ORANGE)

_ONE_OBJECT_GOALS = frozenset(
    (
        C.GOAL_AGENT_HOLD,
        C.GOAL_AGENT_ON_TILE,
        C.GOAL_AGENT_NEAR,
        C.GOAL_AGENT_NEAR_UP,
        C.GOAL_AGENT_NEAR_RIGHT,
        C.GOAL_AGENT_NEAR_DOWN,
        C.GOAL_AGENT_NEAR_LEFT,
    )
)
_TWO_OBJECT_GOALS = frozenset(
    (C.GOAL_TILE_NEAR, C.GOAL_TILE_NEAR_UP, C.GOAL_TILE_NEAR_RIGHT, C.GOAL_TILE_NEAR_DOWN, C.GOAL_TILE_NEAR_LEFT)
)
_ONE_OBJECT_RULES = frozenset(
    (
        C.RULE_AGENT_HOLD,
        C.RULE_AGENT_NEAR,
        C.RULE_AGENT_NEAR_UP,
        C.RULE_AGENT_NEAR_RIGHT,
        C.RULE_AGENT_NEAR_DOWN,
        C.RULE_AGENT_NEAR_LEFT,
    )
)
_FIELDS = ("goal", "rules", "init_tiles", "depth")

_SIDE_PHRASE = ("directly above", "directly to the right of", "directly below", "directly to the left of")


def _int_tuple(value: Any, name: str, length: int | None) -> tuple[int, ...]:
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"Ruleset.{name} must be a sequence of ints, got {value!r}") from None
    out = []
    for v in items:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"Ruleset.{name} must hold ints, got {v!r} in {items!r}")
        if not 0 <= int(v) <= 255:
            raise ValueError(f"Ruleset.{name} values must be in [0, 255], got {int(v)} in {items!r}")
        out.append(int(v))
    if length is not None and len(out) != length:
        raise ValueError(f"Ruleset.{name} must have length {length}, got {len(out)}: {tuple(out)!r}")
    return tuple(out)


def _check_object(tile: int, colour: int, name: str, *, product: bool = False) -> None:
    if product and (tile, colour) == (C.FLOOR, C.BLACK):
        return
    if tile not in OBJECT_TILES:
        allowed = "an object tile or (FLOOR, BLACK)" if product else "an object tile"
        raise ValueError(f"Ruleset.{name} tile must be {allowed} {OBJECT_TILES}, got tile {tile}")
    if not 0 < colour < C.NUM_COLORS:
        raise ValueError(f"Ruleset.{name} colour must be in [1, {C.NUM_COLORS - 1}], got {colour}")


def _name(tile: int, colour: int) -> str:
    return f"{C.COLOR_NAMES[colour]} {C.TILE_NAMES[tile]}"


@dataclass(frozen=True)
class Ruleset:
    """One XLand-NS task: ``goal`` (5 ints), ``rules`` (7 ints each, possibly none) and
    ``init_tiles`` (``(tile, colour)`` pairs); ``depth`` is the generator's chain depth (metadata:
    it takes no part in equality or :attr:`uid`). Sequences and numpy ints are normalised to
    tuples of Python ints; invalid content raises ``ValueError`` naming the field.
    """

    goal: tuple[int, ...]
    rules: tuple[tuple[int, ...], ...]
    init_tiles: tuple[tuple[int, int], ...]
    depth: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        goal = _int_tuple(self.goal, "goal", C.GOAL_LEN)
        gid = goal[0]
        if gid >= C.NUM_GOALS:
            raise ValueError(f"Ruleset.goal id must be in [0, {C.NUM_GOALS - 1}], got {gid}")
        if gid == C.GOAL_EMPTY and any(goal):
            raise ValueError(f"Ruleset.goal: the empty goal must be all zeros, got {goal!r}")
        if gid in _ONE_OBJECT_GOALS or gid in _TWO_OBJECT_GOALS or gid == C.GOAL_TILE_ON_POSITION:
            _check_object(goal[1], goal[2], "goal[1:3]")
        if gid in _TWO_OBJECT_GOALS:
            _check_object(goal[3], goal[4], "goal[3:5]")
        elif gid in _ONE_OBJECT_GOALS and goal[3:] != (0, 0):
            raise ValueError(f"Ruleset.goal[3:5] must be (0, 0) for goal id {gid}, got {goal[3:]!r}")
        if gid == C.GOAL_AGENT_ON_POSITION and goal[3:5] != (0, 0):
            raise ValueError(f"Ruleset.goal[3:5] must be (0, 0) for goal id {gid}, got {goal[3:5]!r}")

        try:
            raw_rules = tuple(self.rules)
        except TypeError:
            raise ValueError(f"Ruleset.rules must be a sequence of rules, got {self.rules!r}") from None
        rules = []
        for i, raw in enumerate(raw_rules):
            rule = _int_tuple(raw, f"rules[{i}]", C.RULE_LEN)
            rid = rule[0]
            if not 0 < rid < C.NUM_RULES:
                raise ValueError(f"Ruleset.rules[{i}] id must be in [1, {C.NUM_RULES - 1}] (no empty rules), got {rid}")
            _check_object(rule[1], rule[2], f"rules[{i}][1:3]")
            if rid in _ONE_OBJECT_RULES:
                if rule[3:5] != (0, 0):
                    raise ValueError(f"Ruleset.rules[{i}][3:5] must be (0, 0) for rule id {rid}, got {rule[3:5]!r}")
            else:
                _check_object(rule[3], rule[4], f"rules[{i}][3:5]")
            _check_object(rule[5], rule[6], f"rules[{i}][5:7]", product=True)
            rules.append(rule)

        try:
            raw_tiles = tuple(self.init_tiles)
        except TypeError:
            raise ValueError(f"Ruleset.init_tiles must be a sequence of pairs, got {self.init_tiles!r}") from None
        tiles = []
        for i, raw in enumerate(raw_tiles):
            pair = _int_tuple(raw, f"init_tiles[{i}]", 2)
            _check_object(pair[0], pair[1], f"init_tiles[{i}]")
            tiles.append(pair)

        if isinstance(self.depth, bool) or not isinstance(self.depth, (int, np.integer)) or self.depth < 0:
            raise ValueError(f"Ruleset.depth must be a non-negative int, got {self.depth!r}")

        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "rules", tuple(rules))
        object.__setattr__(self, "init_tiles", tuple(tiles))
        object.__setattr__(self, "depth", int(self.depth))

    # --- arrays ---------------------------------------------------------------------------
    @cached_property
    def goal_array(self) -> np.ndarray:
        """The goal as read-only uint8 ``(5,)``."""
        return _frozen(np.array(self.goal, dtype=np.uint8))

    @cached_property
    def rules_array(self) -> np.ndarray:
        """The rules as read-only uint8 ``(R, 7)`` (``R`` may be 0)."""
        return _frozen(np.array(self.rules, dtype=np.uint8).reshape(len(self.rules), C.RULE_LEN))

    @cached_property
    def init_tiles_array(self) -> np.ndarray:
        """The initial objects as read-only uint8 ``(T, 2)``."""
        return _frozen(np.array(self.init_tiles, dtype=np.uint8).reshape(len(self.init_tiles), 2))

    # --- identity and serialisation -------------------------------------------------------
    @cached_property
    def uid(self) -> int:
        """Stable 63-bit content hash: sha256 of the canonical JSON of goal, rules and init tiles."""
        canon = json.dumps(
            {"goal": self.goal, "rules": self.rules, "init_tiles": self.init_tiles},
            sort_keys=True,
            separators=(",", ":"),
        )
        digest = hashlib.sha256(canon.encode("ascii")).digest()
        return int.from_bytes(digest[:8], "big") & ((1 << 63) - 1)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict with lists of ints; :meth:`from_dict` inverts it exactly."""
        return {
            "goal": list(self.goal),
            "rules": [list(r) for r in self.rules],
            "init_tiles": [list(t) for t in self.init_tiles],
            "depth": self.depth,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Ruleset:
        """Build from :meth:`to_dict` output; missing or unknown keys raise ``ValueError``."""
        if not isinstance(data, Mapping):
            raise ValueError(f"Ruleset.from_dict expects a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_FIELDS))
        if unknown:
            raise ValueError(f"Ruleset.from_dict: unknown field(s) {unknown}; valid fields are {list(_FIELDS)}")
        missing = [k for k in ("goal", "rules", "init_tiles") if k not in data]
        if missing:
            raise ValueError(f"Ruleset.from_dict: missing field(s) {missing}")
        return cls(goal=data["goal"], rules=data["rules"], init_tiles=data["init_tiles"], depth=data.get("depth", 0))

    def to_json(self) -> str:
        """Compact JSON of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> Ruleset:
        """Inverse of :meth:`to_json`."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"Ruleset.from_json: invalid JSON ({exc})") from None
        return cls.from_dict(data)

    # --- transformations ------------------------------------------------------------------
    def recolor(self, perm: Sequence[int]) -> Ruleset:
        """Apply the colour permutation ``perm`` (``perm[c]`` is the new colour of ``c``) to every
        object in goal, rules and initial tiles. ``perm`` must permute ``range(NUM_COLORS)`` and fix
        EMPTY; the vanishing product ``(FLOOR, BLACK)`` and goal positions are left alone, so the
        result is the same task up to renaming and stays solvable.
        """
        p = _int_tuple(perm, "recolor perm", C.NUM_COLORS)
        if sorted(p) != list(range(C.NUM_COLORS)):
            raise ValueError(f"recolor perm must be a permutation of range({C.NUM_COLORS}), got {p!r}")
        if p[C.COLOR_EMPTY] != C.COLOR_EMPTY:
            raise ValueError(f"recolor perm must map EMPTY (0) to itself, got perm[0] = {p[0]}")

        def obj(tile: int, colour: int) -> tuple[int, int]:
            return (tile, p[colour]) if tile in OBJECT_TILES else (tile, colour)

        g = self.goal
        if g[0] == C.GOAL_AGENT_ON_POSITION:
            goal = g
        elif g[0] == C.GOAL_TILE_ON_POSITION:
            goal = (g[0], *obj(g[1], g[2]), *g[3:])
        else:
            goal = (g[0], *obj(g[1], g[2]), *obj(g[3], g[4]))
        rules = tuple((r[0], *obj(r[1], r[2]), *obj(r[3], r[4]), *obj(r[5], r[6])) for r in self.rules)
        tiles = tuple(obj(t, c) for t, c in self.init_tiles)
        return Ruleset(goal=goal, rules=rules, init_tiles=tiles, depth=self.depth)

    # --- text -----------------------------------------------------------------------------
    def describe(self) -> str:
        """Readable English: the goal, then every rule, then the objects placed."""
        g = self.goal
        gid = g[0]
        a = _name(g[1], g[2]) if g[1] and gid != C.GOAL_AGENT_ON_POSITION else ""
        b = _name(g[3], g[4]) if g[3] and gid != C.GOAL_TILE_ON_POSITION else ""
        if gid == C.GOAL_EMPTY:
            goal = "none (it can never be achieved)"
        elif gid == C.GOAL_AGENT_HOLD:
            goal = f"pick up the {a}"
        elif gid == C.GOAL_AGENT_ON_TILE:
            goal = f"step onto the {a}"
        elif gid == C.GOAL_AGENT_NEAR:
            goal = f"go next to the {a}"
        elif gid == C.GOAL_TILE_NEAR:
            goal = f"put the {a} next to the {b}"
        elif gid == C.GOAL_TILE_ON_POSITION:
            goal = f"put the {a} on cell (row {g[3]}, col {g[4]})"
        elif gid == C.GOAL_AGENT_ON_POSITION:
            goal = f"go to cell (row {g[1]}, col {g[2]})"
        elif gid <= C.GOAL_TILE_NEAR_LEFT:
            goal = f"put the {b} {_SIDE_PHRASE[gid - C.GOAL_TILE_NEAR_UP]} the {a}"
        else:
            goal = f"stand so that the {a} is {_SIDE_PHRASE[gid - C.GOAL_AGENT_NEAR_UP]} you"
        parts = [f"Goal: {goal}."]
        if self.rules:
            parts.append("Rules: " + "; ".join(_describe_rule(r) for r in self.rules) + ".")
        else:
            parts.append("Rules: none.")
        objects = ", ".join(_name(t, c) for t, c in self.init_tiles) or "none"
        parts.append(f"Objects: {objects}.")
        return " ".join(parts)


def _an(name: str) -> str:
    return ("an " if name[0] in "aeiou" else "a ") + name


def _describe_rule(r: tuple[int, ...]) -> str:
    rid, a = r[0], _an(_name(r[1], r[2]))
    vanish = (r[5], r[6]) == (C.FLOOR, C.BLACK)
    if rid in _ONE_OBJECT_RULES:
        result = "makes it vanish" if vanish else f"turns it into {_an(_name(r[5], r[6]))}"
        if rid == C.RULE_AGENT_HOLD:
            return f"picking up {a} {result}"
        if rid == C.RULE_AGENT_NEAR:
            return f"going next to {a} {result}"
        return f"standing so that {a} is {_SIDE_PHRASE[rid - C.RULE_AGENT_NEAR_UP]} you {result}"
    b = _an(_name(r[3], r[4]))
    result = "makes them vanish" if vanish else f"turns them into {_an(_name(r[5], r[6]))}"
    if rid == C.RULE_TILE_NEAR:
        return f"putting {a} next to {b} {result}"
    return f"putting {b} {_SIDE_PHRASE[rid - C.RULE_TILE_NEAR_UP]} {a} {result}"


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def random_color_permutation(rng: np.random.Generator) -> tuple[int, ...]:
    """A colour permutation for :meth:`Ruleset.recolor` that shuffles :data:`OBJECT_COLORS` among
    themselves and fixes every other colour."""
    perm = list(range(C.NUM_COLORS))
    shuffled = rng.permutation(len(OBJECT_COLORS))
    for src, k in zip(OBJECT_COLORS, shuffled):
        perm[src] = OBJECT_COLORS[int(k)]
    return tuple(perm)
