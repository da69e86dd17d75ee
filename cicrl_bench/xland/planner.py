"""Solvability planner for XLand-NS rulesets over abstract world states.

Abstraction
-----------
An abstract state is the multiset of objects lying on the floor plus the object in the agent's
pocket (or none). Positions are abstracted away under one assumption: **there is free floor
around every object**, so the agent can always reach a cell next to any object from any side,
and can put the held object on a free cell whose only neighbours are the ones the step names.
Walking is assumed to touch nothing on the way (the oracle routes around objects).

Each :class:`Step` is one agent interaction, simulated with the engine's rule semantics (rules
in ruleset order, each seeing the grid the previous one left, then the goal check):

* ``touch``: move forward onto a cell whose only neighbouring object is ``target``, lying in
  direction ``direction`` from the agent. Fires the forward-move rules (agent-near, agent-near
  ``direction``) and goals. Every pick-up starts like this, since the agent must walk up to the
  object before it can face it.
* ``pick``: a ``touch`` followed by turning to face the object and picking it up (hold rules,
  hold goal). Needs an empty pocket and a pickable object after the touch.
* ``put``: put the held object on a free cell in front of the agent, facing ``direction``,
  with no object next to it (fires agent-near ``direction`` rules and goals).
* ``put_next``: like ``put``, but the put cell has ``target`` as its one neighbouring object, in
  direction ``offset`` from the put cell (``offset`` is never the agent's side). Fires the
  tile-near rules and goals. Planned only when it consumes the put object or reaches the goal,
  so no two objects are ever left side by side (which would break the free-space assumption).

Directions are 0 up, 1 right, 2 down, 3 left (:data:`cicrl_bench.xland.constants.DIRECTIONS`).
Every returned plan is checked by simulating it, so :func:`plan` never claims a plan that the
abstract semantics would not execute; a ``None`` means no plan was found (a goal-directed recipe
first, then a bounded breadth-first search), which for generated rulesets means unsolvable in
practice. Goals whose success depends on the layout (on-tile, on-position) are not planned.
"""

from __future__ import annotations

from bisect import insort
from collections import deque
from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple

from . import constants as C
from .ruleset import Ruleset

TOUCH, PICK, PUT, PUT_NEXT = "touch", "pick", "put", "put_next"

_OPP = (2, 3, 0, 1)
_PICKABLE = frozenset(C.PICKABLE)
_FLOOR_CODE = C.FLOOR * 16 + C.BLACK
#: Default node budget of the breadth-first fallback search.
SEARCH_BUDGET = 4000


class AbstractState(NamedTuple):
    """Objects on the floor (sorted ``(tile, colour)`` pairs) and the pocket (``None`` if empty)."""

    floor: tuple[tuple[int, int], ...]
    pocket: tuple[int, int] | None


class Step(NamedTuple):
    """One agent interaction of a plan (see the module docstring for the exact meaning).

    ``target``: the floor object approached (touch/pick) or put next to (put_next), else None.
    ``direction``: touch/pick: direction from the agent's cell to ``target``; put/put_next: the
    agent's facing (the put cell is in front of it). ``offset``: put_next only, the direction from
    the put cell to ``target``. ``after``: the abstract state the step leads to. ``done``: the
    step achieves the goal.
    """

    kind: str
    target: tuple[int, int] | None
    direction: int
    offset: int | None
    after: AbstractState
    done: bool


def _code(tile: int, colour: int) -> int:
    return tile * 16 + colour


def _pair(code: int) -> tuple[int, int]:
    return (code >> 4, code & 15)


def _is_object(code: int) -> bool:
    return (code >> 4) > C.FLOOR  # EMPTY and FLOOR cells hold no object


class _Compiled:
    """A ruleset's rules split by the action that fires them, as int codes, in ruleset order."""

    __slots__ = ("dirs", "ga", "gb", "gdir", "gkind", "hold", "near", "producers", "put", "relevant")

    def __init__(self, rs: Ruleset):
        self.near: list[tuple[int, int, int]] = []  # (dir or -1, a, prod): forward-move rules
        self.hold: list[tuple[int, int]] = []  # (a, prod): pick-up rules
        self.put: list[tuple[int, int, int, int, int]] = []  # (kind, dir, a, b, prod): put-down rules
        self.producers: dict[int, list[tuple[int, ...]]] = {}
        dirs = set()
        for r in rs.rules:
            rid, a, b, p = r[0], _code(r[1], r[2]), _code(r[3], r[4]), _code(r[5], r[6])
            if rid == C.RULE_AGENT_HOLD:
                self.hold.append((a, p))
                entry = ("hold", a)
            elif rid == C.RULE_AGENT_NEAR:
                self.near.append((-1, a, p))
                entry = ("near", -1, a)
            elif rid >= C.RULE_AGENT_NEAR_UP:
                d = rid - C.RULE_AGENT_NEAR_UP
                self.near.append((d, a, p))
                self.put.append((2, d, a, 0, p))
                dirs.add(d)
                entry = ("near", d, a)
            elif rid == C.RULE_TILE_NEAR:
                self.put.append((0, -1, a, b, p))
                entry = ("tile", -1, a, b)
            else:
                d = rid - C.RULE_TILE_NEAR_UP
                self.put.append((1, d, a, b, p))
                entry = ("tile", d, a, b)
            self.producers.setdefault(p, []).append(entry)
        g = rs.goal
        gid = g[0]
        self.ga, self.gb, self.gdir = _code(g[1], g[2]), _code(g[3], g[4]), -1
        if gid in (C.GOAL_AGENT_ON_TILE, C.GOAL_TILE_ON_POSITION, C.GOAL_AGENT_ON_POSITION):
            raise ValueError(f"planner: goal id {gid} depends on the layout and cannot be planned abstractly")
        if gid == C.GOAL_EMPTY:
            self.gkind = ""
        elif gid == C.GOAL_AGENT_HOLD:
            self.gkind = "hold"
        elif gid == C.GOAL_AGENT_NEAR:
            self.gkind = "near"
        elif gid >= C.GOAL_AGENT_NEAR_UP:
            self.gkind, self.gdir = "near", gid - C.GOAL_AGENT_NEAR_UP
        elif gid == C.GOAL_TILE_NEAR:
            self.gkind = "tile"
        else:
            self.gkind, self.gdir = "tile", gid - C.GOAL_TILE_NEAR_UP
        if self.gkind == "near" and self.gdir >= 0:
            dirs.add(self.gdir)
        # directions worth trying: those some directional agent-near rule/goal names, plus one other
        spare = [d for d in range(4) if d not in dirs]
        self.dirs = tuple(sorted(dirs)) + tuple(spare[:1])
        # objects that can contribute to the goal (backward closure through the producers)
        relevant = {self.ga, self.gb} if self.gkind == "tile" else ({self.ga} if self.gkind else set())
        frontier = list(relevant)
        while frontier:
            x = frontier.pop()
            for entry in self.producers.get(x, ()):
                for y in entry[-2:] if entry[0] == "tile" else entry[-1:]:
                    if y not in relevant:
                        relevant.add(y)
                        frontier.append(y)
        self.relevant = frozenset(relevant)

    # --- one interaction, on one local configuration --------------------------------------
    def touch(self, cell: int, e: int) -> tuple[int, bool]:
        for d, a, p in self.near:
            if cell == a and (d < 0 or d == e):
                cell = p
        done = self.gkind == "near" and cell == self.ga and (self.gdir < 0 or self.gdir == e)
        return cell, done

    def pickup(self, held: int) -> tuple[int, bool]:
        for a, p in self.hold:
            if held == a:
                held = p
        return held, self.gkind == "hold" and held == self.ga

    def putdown(self, t: int, f: int, u: int, d: int) -> tuple[int, int, bool]:
        """Put ``t`` facing ``f``; ``u`` (0: none) lies in direction ``d`` of the put cell."""
        cell = t
        for kind, rd, a, b, p in self.put:
            if kind == 2:
                if rd == f and cell == a:
                    cell = p
            elif u:
                if kind == 0:
                    if (cell == a and u == b) or (cell == b and u == a):
                        u, cell = p, _FLOOR_CODE
                elif (cell == b and u == a and d == _OPP[rd]) or (cell == a and u == b and d == rd):
                    u, cell = p, 0
        gk = self.gkind
        if gk == "near":
            done = self.gdir == f and cell == self.ga
        elif gk == "tile" and u:
            ga, gb = self.ga, self.gb
            if self.gdir < 0:
                done = (cell == ga and u == gb) or (cell == gb and u == ga)
            else:
                done = (cell == gb and u == ga and d == _OPP[self.gdir]) or (cell == ga and u == gb and d == self.gdir)
        else:
            done = False
        return cell, u, done


def _remove(floor: tuple[int, ...], x: int) -> tuple[int, ...]:
    i = floor.index(x)
    return floor[:i] + floor[i + 1 :]


def _add(floor: tuple[int, ...], x: int) -> tuple[int, ...]:
    if not _is_object(x):
        return floor
    lst = list(floor)
    insort(lst, x)
    return tuple(lst)


_Internal = tuple  # (kind, target code, direction, offset)


def _apply(c: _Compiled, floor: tuple[int, ...], pocket: int, step: _Internal):
    """Simulate ``step``; return ``(floor, pocket, done)`` or ``None`` if it does not apply (or,
    for put_next, neither consumes the put object nor reaches the goal)."""
    kind, target, direction, offset = step
    if kind in (TOUCH, PICK):
        if target not in floor or (kind == PICK and pocket):
            return None
        cell, done = c.touch(target, direction)
        rest = _remove(floor, target)
        if done or kind == TOUCH:
            return _add(rest, cell), pocket, done
        if (cell >> 4) not in _PICKABLE:
            return None
        held, done = c.pickup(cell)
        return rest, held, done
    if not pocket:
        return None
    if kind == PUT:
        cell, _, done = c.putdown(pocket, direction, 0, -1)
        return _add(floor, cell), 0, done
    if target not in floor or direction == _OPP[offset]:
        return None
    cell, u, done = c.putdown(pocket, direction, target, offset)
    if not done and _is_object(cell):
        return None
    return _add(_add(_remove(floor, target), u), cell), 0, done


class _Reached(Exception):
    """Raised by the recipe when a simulated step reaches the goal."""


class _Recipe:
    """Goal-directed plan construction: make each needed object by a rule that produces it,
    recursively, simulating every step (so interference from other rules is caught)."""

    def __init__(self, c: _Compiled, floor: tuple[int, ...], pocket: int):
        self.c, self.floor, self.pocket, self.steps = c, floor, pocket, []

    def snapshot(self):
        return self.floor, self.pocket, len(self.steps)

    def restore(self, snap) -> None:
        self.floor, self.pocket, n = snap
        del self.steps[n:]

    def first(self, candidates, accept) -> bool:
        """Commit the first candidate step whose outcome ``accept(floor, pocket)`` likes."""
        for step in candidates:
            out = _apply(self.c, self.floor, self.pocket, step)
            if out is None:
                continue
            floor, pocket, done = out
            if done or accept(floor, pocket):
                self.floor, self.pocket = floor, pocket
                self.steps.append(step)
                if done:
                    raise _Reached
                return True
        return False

    def available(self, x: int, reserved: dict[int, int]) -> bool:
        return self.floor.count(x) > reserved.get(x, 0)

    def empty_hand(self) -> bool:
        if not self.pocket:
            return True
        held = self.pocket
        if self.first(((PUT, 0, f, None) for f in range(4)), lambda fl, p: fl.count(held) > self.floor.count(held)):
            return True
        return self.first(((PUT, 0, f, None) for f in range(4)), lambda fl, p: True)

    def make_floor(self, x: int, reserved: dict[int, int], stack: frozenset[int]) -> bool:
        if self.available(x, reserved):
            return True
        if x in stack:
            return False
        stack = stack | {x}
        for entry in self.c.producers.get(x, ()):
            snap = self.snapshot()
            if self.by_rule(entry, x, reserved, stack):
                return True
            self.restore(snap)
        return False

    def make_held(self, x: int, reserved: dict[int, int], stack: frozenset[int]) -> bool:
        if self.pocket == x:
            return True
        via_hold = [a for a, p in self.c.hold if p == x and a != x and a not in stack]
        sources = [x, *via_hold] if self.available(x, reserved) else [*via_hold, x]
        for y in sources:
            snap = self.snapshot()
            inner = stack if y == x else stack | {x}
            if (
                self.make_floor(y, reserved, inner)
                and self.empty_hand()
                and self.available(y, reserved)
                and self.first(((PICK, y, e, None) for e in self.c.dirs), lambda fl, p: p == x)
            ):
                return True
            self.restore(snap)
        return False

    def by_rule(self, entry: tuple, x: int, reserved: dict[int, int], stack: frozenset[int]) -> bool:
        kind = entry[0]
        if kind == "hold":
            y = entry[1]
            if not (self.make_floor(y, reserved, stack) and self.empty_hand()):
                return False
            if not self.first(((PICK, y, e, None) for e in self.c.dirs), lambda fl, p: p == x):
                return False
            n = self.floor.count(x)
            return self.first(((PUT, 0, f, None) for f in range(4)), lambda fl, p: fl.count(x) > n)
        if kind == "near":
            d, y = entry[1], entry[2]
            if not self.make_floor(y, reserved, stack):
                return False
            n = self.floor.count(x)
            sides = self.c.dirs if d < 0 else (d,)
            return self.first(((TOUCH, y, e, None) for e in sides), lambda fl, p: fl.count(x) > n)
        _, d, a, b = entry
        n = self.floor.count(x)
        return self.combine(a, b, d, reserved, stack, lambda fl, p: fl.count(x) > n)

    def combine(self, a: int, b: int, d: int, reserved, stack, accept) -> bool:
        """Put ``a`` next to ``b`` or ``b`` next to ``a`` (``b`` in direction ``d`` of ``a`` if
        ``d >= 0``) so that ``accept`` holds afterwards."""
        orders = [(b, a), (a, b)] if a != b else [(a, a)]
        for held, other in orders:
            if (held >> 4) not in _PICKABLE:
                continue
            snap = self.snapshot()
            offsets = range(4) if d < 0 else (_OPP[d],) if held == b else (d,)
            more = dict(reserved)
            more[other] = more.get(other, 0) + 1
            if (
                self.make_floor(other, reserved, stack)
                and self.make_held(held, more, stack)
                and self.available(other, reserved)
                and self.first(((PUT_NEXT, other, f, o) for o in offsets for f in range(4) if f != _OPP[o]), accept)
            ):
                return True
            self.restore(snap)
        return False

    def run(self) -> list[_Internal] | None:
        c = self.c
        try:
            if c.gkind == "hold":
                if self.pocket == c.ga:
                    self.empty_hand()
                self.make_held(c.ga, {}, frozenset())
            elif c.gkind == "near":
                if self.make_floor(c.ga, {}, frozenset()):
                    sides = c.dirs if c.gdir < 0 else (c.gdir,)
                    self.first(((TOUCH, c.ga, e, None) for e in sides), lambda fl, p: False)
            elif c.gkind == "tile":
                self.combine(c.ga, c.gb, c.gdir, {}, frozenset(), lambda fl, p: False)
        except _Reached:
            return self.steps
        return None


def _successors(c: _Compiled, floor: tuple[int, ...], pocket: int):
    rel = c.relevant
    targets = sorted({x for x in floor if x in rel})
    if not pocket:
        for x in targets:
            for e in c.dirs:
                yield (TOUCH, x, e, None)
                yield (PICK, x, e, None)
        return
    for f in range(4):
        yield (PUT, 0, f, None)
    for x in targets:
        for o in range(4):
            for f in range(4):
                if f != _OPP[o]:
                    yield (PUT_NEXT, x, f, o)


def _search(c: _Compiled, floor: tuple[int, ...], pocket: int, budget: int) -> list[_Internal] | None:
    start = (floor, pocket)
    parent: dict[tuple, tuple | None] = {start: None}
    queue = deque([start])
    while queue and len(parent) < budget:
        node = queue.popleft()
        for step in _successors(c, *node):
            out = _apply(c, node[0], node[1], step)
            if out is None:
                continue
            nxt = (out[0], out[1])
            if out[2]:
                steps = [step]
                while parent[node] is not None:
                    node, prev = parent[node]
                    steps.append(prev)
                return steps[::-1]
            if nxt not in parent:
                parent[nxt] = (node, step)
                queue.append(nxt)
    return None


@lru_cache(maxsize=512)
def _compile(rs: Ruleset) -> _Compiled:
    return _Compiled(rs)


def _to_steps(c: _Compiled, floor: tuple[int, ...], pocket: int, internal: list[_Internal]) -> list[Step]:
    steps = []
    for step in internal:
        out = _apply(c, floor, pocket, step)
        if out is None:  # every internal step was simulated when it was chosen
            raise AssertionError(f"planner: step {step} does not replay")
        floor, pocket, done = out
        after = AbstractState(tuple(_pair(x) for x in floor), _pair(pocket) if pocket else None)
        kind, target, direction, offset = step
        steps.append(Step(kind, _pair(target) if target else None, direction, offset, after, done))
    if not steps or not steps[-1].done:
        raise AssertionError("planner: plan does not end at the goal")
    return steps


def plan(
    ruleset: Ruleset,
    *,
    floor: Sequence[tuple[int, int]] | None = None,
    pocket: tuple[int, int] | None = None,
    budget: int = SEARCH_BUDGET,
) -> list[Step] | None:
    """A list of :class:`Step` reaching ``ruleset``'s goal, or ``None`` if none was found.

    Starts from ``floor`` (default: ``ruleset.init_tiles``) and ``pocket`` (default empty), so an
    agent can re-plan from the state it is in. ``budget`` bounds the fallback search (states).
    Goals that depend on the layout raise ``ValueError``.
    """
    c = _compile(ruleset)
    tiles = ruleset.init_tiles if floor is None else floor
    start = tuple(sorted(_code(int(t), int(col)) for t, col in tiles))
    held = 0 if pocket is None else _code(int(pocket[0]), int(pocket[1]))
    if not c.gkind:
        return None
    internal = _Recipe(c, start, held).run()
    if internal is None:
        internal = _search(c, start, held, budget)
    if internal is None:
        return None
    return _to_steps(c, start, held, internal)


def is_solvable(ruleset: Ruleset) -> bool:
    """True if :func:`plan` finds a plan from the ruleset's initial objects."""
    return plan(ruleset) is not None


def variants(ruleset: Ruleset, before: AbstractState, step: Step) -> list[Step]:
    """``step`` and every other direction/offset of the same kind and target that leads from
    ``before`` to the same outcome (``after`` and ``done``): freedom an agent may use to fit the
    step into a concrete layout. ``step`` itself comes first."""
    c = _compile(ruleset)
    floor = tuple(sorted(_code(t, col) for t, col in before.floor))
    held = _code(*before.pocket) if before.pocket else 0
    target = _code(*step.target) if step.target else 0
    offsets = range(4) if step.kind == PUT_NEXT else (None,)
    out = [step]
    for o in offsets:
        for d in range(4):
            if (d, o) == (step.direction, step.offset):
                continue
            res = _apply(c, floor, held, (step.kind, target, d, o))
            if res is None:
                continue
            after = AbstractState(tuple(_pair(x) for x in res[0]), _pair(res[1]) if res[1] else None)
            if after == step.after and res[2] == step.done:
                out.append(step._replace(direction=d, offset=o))
    return out
