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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .._checks import check_int, show
from . import constants as C
from . import semantics as S
from .semantics import OBJECT_TILES

#: Object colours the generator draws from (and that :func:`random_color_permutation` shuffles).
OBJECT_COLORS = (C.RED, C.GREEN, C.BLUE, C.PURPLE, C.YELLOW, C.GREY, C.WHITE, C.BROWN, C.PINK, C.ORANGE)

_FIELDS = ("goal", "rules", "init_tiles", "depth")
_OBJECT_TILES = frozenset(OBJECT_TILES)
_NO_PAIR = (0, 0)
_SIDE_PHRASE = ("directly above", "directly to the right of", "directly below", "directly to the left of")


def _int_tuple(value: Any, name: str, length: int | None) -> tuple[int, ...]:
    """``value`` as a tuple of ints in ``0..255`` (a uint8 table row)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise TypeError(f"{name} must be a sequence of ints, got {show(value)}")
    out = tuple(value)
    if not all(type(v) is int and 0 <= v <= 255 for v in out):  # plain in-range ints need no conversion
        out = tuple(check_int(f"{name}[{i}]", v, minimum=0, maximum=255) for i, v in enumerate(out))
    if length is not None and len(out) != length:
        raise ValueError(f"{name} must have {length} values, got {len(out)}: {show(out)}")
    return out


def _is_object(pair: tuple[int, ...]) -> bool:
    return pair[0] in _OBJECT_TILES and 0 < pair[1] < C.NUM_COLORS


def _check_object(pair: tuple[int, ...], name: str, *, product: bool = False) -> None:
    tile, colour = pair
    if _is_object(pair) or (product and pair == S.FLOOR_PAIR):
        return
    if tile not in OBJECT_TILES:
        allowed = "an object tile or (FLOOR, BLACK)" if product else "an object tile"
        raise ValueError(f"{name} tile must be {allowed} {OBJECT_TILES}, got tile {tile}")
    if not 0 < colour < C.NUM_COLORS:
        raise ValueError(f"{name} colour must be in [1, {C.NUM_COLORS - 1}], got {colour}")


def _check_operands(row: tuple[int, ...], operands: tuple[S.Operand, S.Operand], name: str, kind: str) -> None:
    """Check the ``a`` and ``b`` pairs (at 1:3 and 3:5) of a goal or rule ``row`` against its spec."""
    for operand, first in zip(operands, (1, 3)):
        pair = row[first : first + 2]
        if operand is S.Operand.OBJECT:
            if not _is_object(pair):
                _check_object(pair, f"{name}[{first}:{first + 2}]")
        elif operand is S.Operand.NONE and pair != _NO_PAIR:
            raise ValueError(f"{name}[{first}:{first + 2}] must be (0, 0) for {kind}, got {pair!r}")


def _name(tile: int, colour: int) -> str:
    return f"{C.COLOR_NAMES[colour]} {C.TILE_NAMES[tile]}"


@dataclass(frozen=True)
class Ruleset:
    """One XLand-NS task: ``goal`` (5 ints), ``rules`` (7 ints each, possibly none) and
    ``init_tiles`` (``(tile, colour)`` pairs); ``depth`` is the generator's chain depth (metadata:
    it takes no part in equality or :attr:`uid`). Sequences and numpy ints are normalised to
    tuples of Python ints. A field of the wrong type raises ``TypeError``, a wrong value (an id,
    object or length that :mod:`.semantics` does not allow) ``ValueError``; both name the field.
    Copies and pickles carry the fields only (the cached arrays are rebuilt, read-only).
    """

    goal: tuple[int, ...]
    rules: tuple[tuple[int, ...], ...]
    init_tiles: tuple[tuple[int, int], ...]
    depth: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        goal = _int_tuple(self.goal, "Ruleset.goal", C.GOAL_LEN)
        gid = goal[0]
        if gid >= len(S.GOALS):
            raise ValueError(f"Ruleset.goal id must be in [0, {len(S.GOALS) - 1}], got {gid}")
        if gid == C.GOAL_EMPTY and any(goal):
            raise ValueError(f"Ruleset.goal: the empty goal must be all zeros, got {goal!r}")
        _check_operands(goal, S.GOALS[gid].operands, "Ruleset.goal", f"goal id {gid}")

        if isinstance(self.rules, (str, bytes)) or not isinstance(self.rules, Iterable):
            raise TypeError(f"Ruleset.rules must be a sequence of rules, got {show(self.rules)}")
        rules = []
        for i, raw in enumerate(self.rules):
            name = f"Ruleset.rules[{i}]"
            rule = _int_tuple(raw, name, C.RULE_LEN)
            rid = rule[0]
            if not 0 < rid < len(S.RULES):
                raise ValueError(f"{name} id must be in [1, {len(S.RULES) - 1}] (no empty rules), got {rid}")
            _check_operands(rule, S.RULES[rid].operands, name, f"rule id {rid}")
            _check_object(rule[C.RULE_PRODUCT :], f"{name}[5:7]", product=True)
            rules.append(rule)

        if isinstance(self.init_tiles, (str, bytes)) or not isinstance(self.init_tiles, Iterable):
            raise TypeError(f"Ruleset.init_tiles must be a sequence of pairs, got {show(self.init_tiles)}")
        tiles = []
        for i, raw in enumerate(self.init_tiles):
            pair = _int_tuple(raw, f"Ruleset.init_tiles[{i}]", 2)
            _check_object(pair, f"Ruleset.init_tiles[{i}]")
            tiles.append(pair)

        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "rules", tuple(rules))
        object.__setattr__(self, "init_tiles", tuple(tiles))
        object.__setattr__(self, "depth", check_int("Ruleset.depth", self.depth, minimum=0))

    def __getstate__(self) -> dict[str, Any]:
        return {name: self.__dict__[name] for name in _FIELDS}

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
        """Build from :meth:`to_dict` output; missing or unknown keys raise ``ValueError``, bad
        fields as the constructor does."""
        if not isinstance(data, Mapping):
            raise TypeError(f"Ruleset.from_dict data must be a mapping, got {type(data).__name__}")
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
        """Inverse of :meth:`to_json`; text that is not JSON within Python's limits (nesting
        depth, integer digits) raises ``ValueError``."""
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:  # JSONDecodeError, too many digits; deep nesting
            raise ValueError(f"Ruleset.from_json: invalid JSON ({show(str(exc))})") from None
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

        goal = list(self.goal)
        for operand, first in zip(S.GOALS[goal[0]].operands, (C.GOAL_A, C.GOAL_B)):
            if operand is S.Operand.OBJECT:
                goal[first : first + 2] = obj(goal[first], goal[first + 1])
        rules = tuple((r[0], *obj(r[1], r[2]), *obj(r[3], r[4]), *obj(r[5], r[6])) for r in self.rules)
        tiles = tuple(obj(t, c) for t, c in self.init_tiles)
        return Ruleset(goal=tuple(goal), rules=rules, init_tiles=tiles, depth=self.depth)

    # --- text -----------------------------------------------------------------------------
    def describe(self) -> str:
        """Readable English: the goal, then every rule, then the objects placed."""
        parts = [f"Goal: {_describe_goal(self.goal)}."]
        if self.rules:
            parts.append("Rules: " + "; ".join(_describe_rule(r) for r in self.rules) + ".")
        else:
            parts.append("Rules: none.")
        objects = ", ".join(_name(t, c) for t, c in self.init_tiles) or "none"
        parts.append(f"Objects: {objects}.")
        return " ".join(parts)


def _an(name: str) -> str:
    return ("an " if name[0] in "aeiou" else "a ") + name


def _sides(dirs: tuple[int, ...]) -> str:
    """``"directly above"`` etc. for the directions ``dirs`` of a near check (not all four)."""
    return " or ".join(_SIDE_PHRASE[d] for d in dirs)


def _describe_goal(g: tuple[int, ...]) -> str:
    spec = S.GOALS[g[0]]
    category, everywhere = spec.category, spec.dirs_a == S.ALL_DIRECTIONS
    a = _name(g[1], g[2]) if spec.operands[0] is S.Operand.OBJECT else ""
    b = _name(g[3], g[4]) if spec.operands[1] is S.Operand.OBJECT else ""
    if category is S.GoalCategory.HOLD:
        return f"pick up the {a}"
    if category is S.GoalCategory.ON_TILE:
        return f"step onto the {a}"
    if category is S.GoalCategory.AGENT_NEAR:
        return f"go next to the {a}" if everywhere else f"stand so that the {a} is {_sides(spec.dirs_a)} you"
    if category is S.GoalCategory.TILE_NEAR:
        return f"put the {a} next to the {b}" if everywhere else f"put the {b} {_sides(spec.dirs_a)} the {a}"
    if category is S.GoalCategory.TILE_ON_POSITION:
        return f"put the {a} on cell (row {g[3]}, col {g[4]})"
    if category is S.GoalCategory.AGENT_ON_POSITION:
        return f"go to cell (row {g[1]}, col {g[2]})"
    return "none (it can never be achieved)"


def _describe_rule(r: tuple[int, ...]) -> str:
    spec = S.RULES[r[0]]
    a, everywhere = _an(_name(r[1], r[2])), spec.dirs_a == S.ALL_DIRECTIONS
    product = r[C.RULE_PRODUCT :]
    vanish = product == S.FLOOR_PAIR
    if spec.category is not S.RuleCategory.TILE_NEAR:
        result = "makes it vanish" if vanish else f"turns it into {_an(_name(*product))}"
        if spec.category is S.RuleCategory.HOLD:
            return f"picking up {a} {result}"
        if everywhere:
            return f"going next to {a} {result}"
        return f"standing so that {a} is {_sides(spec.dirs_a)} you {result}"
    b = _an(_name(r[3], r[4]))
    result = "makes them vanish" if vanish else f"turns them into {_an(_name(*product))}"
    if everywhere:
        return f"putting {a} next to {b} {result}"
    return f"putting {b} {_sides(spec.dirs_a)} {a} {result}"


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
