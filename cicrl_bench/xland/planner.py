"""Solvability planner for XLand-NS rulesets over abstract world states.

Abstraction
-----------
An abstract state is the multiset of objects lying on the floor plus the object in the agent's
pocket (or none). Positions are abstracted away under one assumption: **there is free floor
around every object**, so the agent can always reach a cell next to any object from any side,
and can put the held object on a free cell whose only neighbours are the ones the step names.
Walking is assumed to touch nothing on the way (the oracle routes around objects).

Each :class:`Step` is one agent interaction, simulated with the rule and goal semantics of
:mod:`cicrl_bench.xland.semantics` (rules in ruleset order, each seeing the grid the previous one
left, then the goal check):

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

from .._checks import check_int
from . import constants as C
from . import semantics as S
from .ruleset import Ruleset

TOUCH, PICK, PUT, PUT_NEXT = "touch", "pick", "put", "put_next"

_OPP = C.OPPOSITE
_ALL = S.ALL_DIRECTIONS
_R, _G = S.RuleCategory, S.GoalCategory
# pair codes of the objects that can lie on the floor / be picked up (floor and empty cells are neither)
_OBJECT_CODES = frozenset(S.pair_code(t, c) for t in S.OBJECT_TILES for c in range(C.NUM_COLORS))
_PICKABLE_CODES = frozenset(S.pair_code(t, c) for t in S.PICKABLE for c in range(C.NUM_COLORS))
_is_object = _OBJECT_CODES.__contains__
_PAIR_OF = {S.pair_code(t, c): (t, c) for t in range(C.NUM_TILES) for c in range(C.NUM_COLORS)}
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


class _Producer(NamedTuple):
    """A rule as a way to make its product: by holding / touching / combining ``inputs``."""

    category: S.RuleCategory
    dirs_a: tuple[int, ...]
    dirs_b: tuple[int, ...]
    inputs: tuple[int, ...]


def _abstract(floor: tuple[int, ...], pocket: int) -> AbstractState:
    return AbstractState(tuple(sorted(map(_PAIR_OF.__getitem__, floor))), _PAIR_OF[pocket] if pocket else None)


def _unmodelled(what: str, spec: S.RuleSpec | S.GoalSpec) -> ValueError:
    actions = ", ".join(C.ACTION_NAMES[a] for a in spec.triggers)
    return ValueError(f"planner: {what} kind {spec.name!r} ({spec.category.name} on {actions}) is not modelled")


class _RuleForm(NamedTuple):
    """What one rule kind does in the planner's interactions."""

    category: S.RuleCategory
    on_pick: bool  # a hold rule, checked on pick up
    on_forward: bool  # an agent-near rule checked on forward moves
    on_put: bool  # checked on put downs (agent-near or tile-near)
    agent_near: bool
    dirs_a: tuple[int, ...]
    dirs_b: tuple[int, ...]
    leftover: int  # pair code a firing tile-near rule leaves at the put cell


def _rule_form(spec: S.RuleSpec) -> _RuleForm:
    """The planner's form of ``spec``: hold rules on pick up, agent-near rules on forward moves and
    put downs, tile-near rules on put downs, the empty kind never; any other kind raises ``ValueError``."""
    triggers, category = set(spec.triggers), spec.category
    hold = category is _R.HOLD and triggers == {C.PICK_UP}
    agent = category is _R.AGENT_NEAR and bool(triggers) and triggers <= {C.MOVE_FORWARD, C.PUT_DOWN}
    tile = category is _R.TILE_NEAR and triggers == {C.PUT_DOWN} and spec.leftover is not None
    if not (hold or agent or tile or (category is _R.NONE and not triggers)):
        raise _unmodelled("rule", spec)
    leftover = S.pair_code(*spec.leftover) if spec.leftover else 0
    on_forward, on_put = C.MOVE_FORWARD in triggers, C.PUT_DOWN in triggers
    return _RuleForm(category, hold, on_forward, on_put, agent, spec.dirs_a, spec.dirs_b, leftover)


#: The planner's form of every rule kind, by id (a kind it cannot model fails here, at import).
_RULE_FORMS = tuple(_rule_form(spec) for spec in S.RULES)


_MODELLED_GOALS = {
    _G.NONE: ((),),
    _G.HOLD: ((C.PICK_UP,),),
    _G.AGENT_NEAR: ((C.MOVE_FORWARD,), (C.PUT_DOWN,), (C.MOVE_FORWARD, C.PUT_DOWN)),
    _G.TILE_NEAR: ((C.PUT_DOWN,),),
}


def _check_goal(spec: S.GoalSpec) -> None:
    """``ValueError`` unless the planner models ``spec`` (hold, agent-near, tile-near goals)."""
    if spec.depends_on_layout:
        raise ValueError(f"planner: goal id {spec.kind} depends on the layout and cannot be planned abstractly")
    if tuple(sorted(spec.triggers)) not in _MODELLED_GOALS.get(spec.category, ()):
        raise _unmodelled("goal", spec)


class _Compiled:
    """A ruleset compiled from :mod:`.semantics` for the planner's interactions, as pair codes.

    The planner models hold rules on pick up, agent-near rules on forward moves and put downs, and
    tile-near rules on put downs (every rule kind of :data:`.semantics.RULES`); compiling a kind
    triggered otherwise raises ``ValueError``. Each list keeps ruleset order.
    """

    __slots__ = (
        "dirs",
        "forward",
        "ga",
        "gb",
        "goal",
        "hold",
        "hold_goal",
        "producers",
        "put",
        "put_goal_dirs",
        "relevant",
        "tile_goal",
        "touch_goal_dirs",
    )

    def __init__(self, rs: Ruleset):
        self.forward: list[tuple[tuple[int, ...], int, int]] = []  # (dirs, a, prod): on a forward move
        self.hold: list[tuple[int, int]] = []  # (a, prod): on a pick up
        # (agent-near?, dirs_a, dirs_b, a, b, prod, leftover): on a put down
        self.put: list[tuple[bool, tuple[int, ...], tuple[int, ...], int, int, int, int]] = []
        self.producers: dict[int, list[_Producer]] = {}
        dirs: set[int] = set()
        pair_code, ra, rb, rp = S.pair_code, C.RULE_A, C.RULE_B, C.RULE_PRODUCT
        for r in rs.rules:  # a Ruleset holds known, non-empty kinds only
            form = _RULE_FORMS[r[0]]
            a, b, p = pair_code(r[ra], r[ra + 1]), pair_code(r[rb], r[rb + 1]), pair_code(r[rp], r[rp + 1])
            inputs: tuple[int, ...] = (a, b) if form.category is _R.TILE_NEAR else (a,)
            if form.on_pick:
                self.hold.append((a, p))
            if form.on_forward:
                self.forward.append((form.dirs_a, a, p))
            if form.on_put:
                self.put.append((form.agent_near, form.dirs_a, form.dirs_b, a, b, p, form.leftover))
            if form.agent_near and form.dirs_a != _ALL:
                dirs.update(form.dirs_a)
            self.producers.setdefault(p, []).append(_Producer(form.category, form.dirs_a, form.dirs_b, inputs))
        g = rs.goal
        self.goal = goal = S.goal_spec(g[0])
        _check_goal(goal)
        self.ga, self.gb = pair_code(g[C.GOAL_A], g[C.GOAL_A + 1]), pair_code(g[C.GOAL_B], g[C.GOAL_B + 1])
        near_goal = goal.category is _G.AGENT_NEAR
        if near_goal and goal.dirs_a != _ALL:
            dirs.update(goal.dirs_a)
        # the goal as the interactions check it: directions of a touch / a put that reach it
        self.touch_goal_dirs = goal.dirs_a if near_goal and C.MOVE_FORWARD in goal.triggers else ()
        self.put_goal_dirs = goal.dirs_a if near_goal and C.PUT_DOWN in goal.triggers else ()
        self.hold_goal = goal.category is _G.HOLD
        self.tile_goal = (goal.dirs_a, goal.dirs_b) if goal.category is _G.TILE_NEAR else None
        # directions worth trying: those some directional agent-near rule/goal names, plus one other
        spare = [d for d in _ALL if d not in dirs]
        self.dirs = tuple(sorted(dirs)) + tuple(spare[:1])
        # objects that can contribute to the goal (backward closure through the producers)
        if goal.category is _G.TILE_NEAR:
            relevant = {self.ga, self.gb}
        else:
            relevant = {self.ga} if goal.category is not _G.NONE else set()
        frontier = list(relevant)
        while frontier:
            x = frontier.pop()
            for producer in self.producers.get(x, ()):
                for y in producer.inputs:
                    if y not in relevant:
                        relevant.add(y)
                        frontier.append(y)
        self.relevant = frozenset(relevant)

    def sides(self, dirs: tuple[int, ...]) -> tuple[int, ...]:
        """The directions worth trying for a check in ``dirs``: all of :attr:`dirs` if it is undirected."""
        return self.dirs if dirs == _ALL else dirs

    # --- one interaction, on one local configuration --------------------------------------
    def touch(self, cell: int, e: int) -> tuple[int, bool]:
        """Walk up to ``cell``, which then lies in direction ``e`` of the agent."""
        for dirs, a, p in self.forward:
            if cell == a and e in dirs:
                cell = p
        return cell, cell == self.ga and e in self.touch_goal_dirs

    def pickup(self, held: int) -> tuple[int, bool]:
        for a, p in self.hold:
            if held == a:
                held = p
        return held, self.hold_goal and held == self.ga

    def putdown(self, t: int, f: int, u: int, d: int) -> tuple[int, int, bool]:
        """Put ``t`` facing ``f``; ``u`` (0: none) lies in direction ``d`` of the put cell.

        The agent's only neighbouring object is then the put one, in direction ``f``."""
        cell = t
        for agent_near, dirs_a, dirs_b, a, b, p, left in self.put:
            if agent_near:
                if cell == a and f in dirs_a:
                    cell = p
            elif u and ((cell == a and u == b and d in dirs_a) or (cell == b and u == a and d in dirs_b)):
                u, cell = p, left
        if self.put_goal_dirs:
            return cell, u, cell == self.ga and f in self.put_goal_dirs
        if self.tile_goal is not None and u:
            (dirs_a, dirs_b), ga, gb = self.tile_goal, self.ga, self.gb
            return cell, u, (cell == ga and u == gb and d in dirs_a) or (cell == gb and u == ga and d in dirs_b)
        return cell, u, False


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
        if cell not in _PICKABLE_CODES:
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
        self.c, self.floor, self.pocket = c, floor, pocket
        self.steps: list[_Internal] = []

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
        if self.first(((PUT, 0, f, None) for f in _ALL), lambda fl, p: fl.count(held) > self.floor.count(held)):
            return True
        return self.first(((PUT, 0, f, None) for f in _ALL), lambda fl, p: True)

    def make_floor(self, x: int, reserved: dict[int, int], stack: frozenset[int]) -> bool:
        if self.available(x, reserved):
            return True
        if x in stack:
            return False
        stack = stack | {x}
        for producer in self.c.producers.get(x, ()):
            snap = self.snapshot()
            if self.by_rule(producer, x, reserved, stack):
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

    def by_rule(self, producer: _Producer, x: int, reserved: dict[int, int], stack: frozenset[int]) -> bool:
        if producer.category is _R.HOLD:
            (y,) = producer.inputs
            if not (self.make_floor(y, reserved, stack) and self.empty_hand()):
                return False
            if not self.first(((PICK, y, e, None) for e in self.c.dirs), lambda fl, p: p == x):
                return False
            n = self.floor.count(x)
            return self.first(((PUT, 0, f, None) for f in _ALL), lambda fl, p: fl.count(x) > n)
        if producer.category is _R.AGENT_NEAR:
            (y,) = producer.inputs
            if not self.make_floor(y, reserved, stack):
                return False
            n = self.floor.count(x)
            sides = self.c.sides(producer.dirs_a)
            return self.first(((TOUCH, y, e, None) for e in sides), lambda fl, p: fl.count(x) > n)
        a, b = producer.inputs
        n = self.floor.count(x)
        return self.combine(a, b, producer.dirs_a, producer.dirs_b, reserved, stack, lambda fl, p: fl.count(x) > n)

    def combine(self, a: int, b: int, dirs_a, dirs_b, reserved, stack, accept) -> bool:
        """Put ``a`` next to ``b`` (``b`` in one of ``dirs_a`` of it) or ``b`` next to ``a`` (``a`` in
        one of ``dirs_b`` of it) so that ``accept`` holds afterwards."""
        orders = [(b, a), (a, b)] if a != b else [(a, a)]
        for held, other in orders:
            if held not in _PICKABLE_CODES:
                continue
            snap = self.snapshot()
            offsets = dirs_b if held == b else dirs_a
            more = dict(reserved)
            more[other] = more.get(other, 0) + 1
            if (
                self.make_floor(other, reserved, stack)
                and self.make_held(held, more, stack)
                and self.available(other, reserved)
                and self.first(((PUT_NEXT, other, f, o) for o in offsets for f in _ALL if f != _OPP[o]), accept)
            ):
                return True
            self.restore(snap)
        return False

    def run(self) -> list[_Internal] | None:
        c, goal = self.c, self.c.goal
        try:
            if goal.category is _G.HOLD:
                if self.pocket == c.ga:
                    self.empty_hand()
                self.make_held(c.ga, {}, frozenset())
            elif goal.category is _G.AGENT_NEAR:
                if self.make_floor(c.ga, {}, frozenset()):
                    sides = c.sides(goal.dirs_a)
                    self.first(((TOUCH, c.ga, e, None) for e in sides), lambda fl, p: False)
            elif goal.category is _G.TILE_NEAR:
                self.combine(c.ga, c.gb, goal.dirs_a, goal.dirs_b, {}, frozenset(), lambda fl, p: False)
        except _Reached:
            return self.steps
        return None


def _successors(c: _Compiled, floor: tuple[int, ...], pocket: int):
    rel = c.relevant
    targets = sorted({x for x in floor if x in rel}, key=_PAIR_OF.__getitem__)  # by (tile, colour)
    if not pocket:
        for x in targets:
            for e in c.dirs:
                yield (TOUCH, x, e, None)
                yield (PICK, x, e, None)
        return
    for f in _ALL:
        yield (PUT, 0, f, None)
    for x in targets:
        for o in _ALL:
            for f in _ALL:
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
                link = parent[node]
                while link is not None:
                    node, prev = link
                    steps.append(prev)
                    link = parent[node]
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
        kind, target, direction, offset = step
        steps.append(
            Step(kind, S.pair_of(target) if target else None, direction, offset, _abstract(floor, pocket), done)
        )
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
    budget = check_int("budget", budget, minimum=1)
    c = _compile(ruleset)
    tiles = ruleset.init_tiles if floor is None else floor
    start = tuple(sorted(S.pair_code(int(t), int(col)) for t, col in tiles))
    held = 0 if pocket is None else S.pair_code(int(pocket[0]), int(pocket[1]))
    if c.goal.category is _G.NONE:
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
    floor = tuple(sorted(S.pair_code(t, col) for t, col in before.floor))
    held = S.pair_code(*before.pocket) if before.pocket else 0
    target = S.pair_code(*step.target) if step.target else 0
    offsets: Sequence[int | None] = _ALL if step.kind == PUT_NEXT else (None,)
    out = [step]
    for o in offsets:
        for d in _ALL:
            if (d, o) == (step.direction, step.offset):
                continue
            res = _apply(c, floor, held, (step.kind, target, d, o))
            if res is None:
                continue
            if _abstract(res[0], res[1]) == step.after and res[2] == step.done:
                out.append(step._replace(direction=d, offset=o))
    return out
