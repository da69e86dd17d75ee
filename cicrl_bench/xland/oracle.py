"""A scripted oracle for XLand-NS that reads the hidden ruleset and plans to the goal.

:class:`XLandOracle` turns the abstract plan of :mod:`cicrl_bench.xland.planner` into actions in
the real grid: for each plan step it picks cells that realise the step's local configuration
(the object approached from the right side, a put cell with the right neighbours and nothing
else around), navigates there by breadth-first search over (cell, direction) that avoids
stepping next to other objects (which could fire rules) and opens the doors on its way
(closed ones, and locked ones while it holds their key), and then touches / picks up / puts
down. Whenever the world's abstract state is not the one the plan expects (an accidental rule
firing, a new episode, a changed ruleset) it re-plans from the current state.

:class:`OracleAgent` wraps one oracle per env in the batched agent protocol of
:func:`cicrl_bench.evaluation.evaluate` (it needs env access to read the ruleset).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

from .._checks import check_int
from . import constants as C
from . import semantics as S
from .planner import PICK, PUT, TOUCH, AbstractState, Step, plan, variants

_DY = tuple(int(d) for d in C.DIRECTIONS[:, 0])
_DX = tuple(int(d) for d in C.DIRECTIONS[:, 1])
_Pose = tuple[int, int, int]  # (row, col, direction)
_Goals = dict[_Pose, int | None]  # pose -> the action completing a step there (None: being there)
# tile classes by tile id
_OBJECT = np.array(S.tile_flags(S.OBJECT_TILES))
_WALKABLE = np.array(S.tile_flags(S.WALKABLE))
_FREE = np.array(S.tile_flags(S.FREE_TO_PUT_DOWN))
#: What the oracle does when it has no plan (no way to the goal from here): turn in place.
IDLE_ACTION = C.TURN_LEFT


def abstract_state(grid: np.ndarray, pocket: tuple[int, int]) -> AbstractState:
    """The planner's view of a world: the objects on the floor and the held one."""
    tiles = grid[..., 0]
    ys, xs = np.nonzero(_OBJECT[tiles])
    floor = tuple(sorted((int(tiles[y, x]), int(grid[y, x, 1])) for y, x in zip(ys, xs)))
    return AbstractState(floor, None if pocket[0] == C.EMPTY else (int(pocket[0]), int(pocket[1])))


class _Map:
    """Per-step queries on the grid: objects, free cells, neighbourhoods, doors to open."""

    def __init__(self, grid: np.ndarray, pocket: tuple[int, int]):
        self.grid = grid
        self.h, self.w = grid.shape[:2]
        self.obj = _OBJECT[grid[..., 0]]
        self.walk = _WALKABLE[grid[..., 0]]
        self.free = _FREE[grid[..., 0]]
        # doors a toggle opens: closed ones, and locked ones of the colour of a held key
        self.opens = grid[..., 0] == C.DOOR_CLOSED
        if pocket[0] == C.KEY:
            self.opens |= (grid[..., 0] == C.DOOR_LOCKED) & (grid[..., 1] == pocket[1])

    def inside(self, y: int, x: int) -> bool:
        return 0 <= y < self.h and 0 <= x < self.w

    def objects_near(self, y: int, x: int, ignore: tuple = ()) -> bool:
        for d in range(4):
            ny, nx = y + _DY[d], x + _DX[d]
            if (ny, nx) not in ignore and self.inside(ny, nx) and self.obj[ny, nx]:
                return True
        return False

    def cells_of(self, tile: tuple[int, int]) -> list[tuple[int, int]]:
        ys, xs = np.nonzero((self.grid[..., 0] == tile[0]) & (self.grid[..., 1] == tile[1]))
        return [(int(y), int(x)) for y, x in zip(ys, xs)]

    def is_free(self, y: int, x: int) -> bool:
        return self.inside(y, x) and bool(self.free[y, x])

    def open_around(self, y: int, x: int) -> bool:
        """All four neighbours are free floor (room for later put-next-to steps)."""
        return all(self.is_free(y + _DY[d], x + _DX[d]) for d in range(4))


def _navigate(m: _Map, start: _Pose, goals: _Goals, strict: bool) -> list[int] | None:
    """Shortest action list from pose ``start`` to a transition in ``goals``.

    ``goals`` maps a pose to the action that completes the step there (``None``: being in the
    pose is enough). A door that a toggle opens is passed by toggling, then moving forward (no
    rule fires on a toggle, and an opened door stays open). With ``strict``, no forward move may
    end next to an object on the way.
    """
    if start in goals and goals[start] is None:
        return []

    def path_to(pose, last: tuple[int, ...]) -> list[int]:
        out = list(last[::-1])
        while parent[pose] is not None:
            pose, acts = parent[pose]
            out.extend(acts[::-1])
        return out[::-1]

    parent: dict = {start: None}
    queue = deque([start])
    while queue:
        pose = queue.popleft()
        final = goals.get(pose, -1)
        if final is not None and final != -1:
            return path_to(pose, (final,))
        y, x, d = pose
        nexts: list[tuple[_Pose, tuple[int, ...]]] = [
            ((y, x, (d + 1) % 4), (C.TURN_RIGHT,)),
            ((y, x, (d + 3) % 4), (C.TURN_LEFT,)),
        ]
        ny, nx = y + _DY[d], x + _DX[d]
        if m.inside(ny, nx) and not (strict and m.objects_near(ny, nx)):
            if m.walk[ny, nx]:
                nexts.append(((ny, nx, d), (C.MOVE_FORWARD,)))
            elif m.opens[ny, nx]:
                nexts.append(((ny, nx, d), (C.TOGGLE, C.MOVE_FORWARD)))
        for nxt, acts in nexts:
            if nxt not in parent:
                parent[nxt] = (pose, acts)
                if goals.get(nxt, -1) is None:
                    return path_to(nxt, ())
                queue.append(nxt)
    return None


def _touch_goals(m: _Map, step: Step, strict: bool) -> _Goals:
    """Poses from which one forward action ends on the approach cell with the target beside it."""
    e = step.direction
    goals: _Goals = {}
    for ty, tx in m.cells_of(step.target) if step.target else ():
        ay, ax = ty - _DY[e], tx - _DX[e]
        if not m.is_free(ay, ax) or (strict and m.objects_near(ay, ax, ignore=((ty, tx),))):
            continue
        for g in range(4):  # arrive by moving forward from behind ...
            by, bx = ay - _DY[g], ax - _DX[g]
            if m.inside(by, bx) and m.walk[by, bx]:
                goals[(by, bx, g)] = C.MOVE_FORWARD
            fy, fx = ay + _DY[g], ax + _DX[g]  # ... or bump into something from the cell itself
            if not (m.inside(fy, fx) and m.walk[fy, fx]):
                goals[(ay, ax, g)] = C.MOVE_FORWARD
    return goals


def _put_goals(m: _Map, step: Step, strict: bool) -> _Goals:
    """Poses (agent cell, facing) from which putting down realises the step."""
    f, o = step.direction, step.offset
    goals: _Goals = {}
    spots: list[tuple[tuple[int, int], tuple[int, int] | None]]  # (put cell, the object beside it)
    if step.kind == PUT:
        spots = [((y, x), None) for y in range(m.h) for x in range(m.w) if m.free[y, x]]
    elif o is not None and step.target is not None:
        spots = [((ty - _DY[o], tx - _DX[o]), (ty, tx)) for ty, tx in m.cells_of(step.target)]
    else:
        return goals
    for (py, px), target in spots:
        ay, ax = py - _DY[f], px - _DX[f]
        if not (m.is_free(py, px) and m.is_free(ay, ax)):
            continue
        if strict and (
            m.objects_near(py, px, ignore=(target,) if target else ())
            or m.objects_near(ay, ax)
            or (target is None and not m.open_around(py, px))
        ):
            continue
        goals[(ay, ax, f)] = None
    return goals


class XLandOracle:
    """Acts in one :class:`~cicrl_bench.xland.world.XLandWorld` by executing planner plans."""

    def __init__(self) -> None:
        self._ruleset = None
        self._steps: list[Step] | None = None
        self._planned_for: AbstractState | None = None
        self._index = 0  # the plan step being executed
        self._queue: list[int] = []  # its remaining actions
        self._tail = 0  # how many of the last queued actions act on the world (not navigation)
        self._queue_start: AbstractState | None = None
        self._active = False  # a queue was made for step ``_index`` and not yet checked
        self._last_t = -1
        self._relocate: tuple[int, int] | None = None  # object to move into the open, then re-plan

    def _replan(self, ruleset, state: AbstractState) -> None:
        self._ruleset, self._planned_for = ruleset, state
        self._steps = plan(ruleset, floor=state.floor, pocket=state.pocket)
        self._index, self._queue, self._active, self._relocate = 0, [], False, None

    def act_world(self, world) -> int:
        """The next action for ``world`` (reads its ruleset, grid, agent pose and pocket)."""
        grid = np.asarray(world.grid)
        state = abstract_state(grid, world.pocket)
        ruleset, t = world.ruleset, world.step_count
        if ruleset is not self._ruleset or t <= self._last_t:  # new ruleset or new inner episode
            self._replan(ruleset, state)
        self._last_t = t
        if self._queue:
            # while navigating, the world must stay as it was when the queue was made
            if len(self._queue) <= self._tail or state == self._queue_start:
                return self._queue.pop(0)
            self._replan(ruleset, state)
        elif self._relocate is not None:
            return self._detour(grid, world, state)
        elif self._active:
            self._active = False
            if (
                self._steps is not None
                and state == self._steps[self._index].after
                and self._index + 1 < len(self._steps)
            ):
                self._index += 1
            else:
                self._replan(ruleset, state)
        if self._steps is None:
            if state != self._planned_for:
                self._replan(ruleset, state)
            if self._steps is None:
                return IDLE_ACTION
        step = self._steps[self._index]
        m = _Map(grid, world.pocket)
        for option in variants(ruleset, state, step):
            queue, tail = _actions_for(m, world, option)
            if queue:
                break
        if not queue:
            # the layout does not fit the step (e.g. its object is against a wall): move that
            # object into the open first, then re-plan
            if step.target is None or step.target[0] not in S.PICKABLE:
                return IDLE_ACTION
            self._relocate = step.target
            return self._detour(grid, world, state)
        return self._start(queue, tail, state)

    def _start(self, queue: list[int], tail: int, state: AbstractState) -> int:
        self._queue, self._tail, self._queue_start, self._active = queue, tail, state, True
        return self._queue.pop(0)

    def _detour(self, grid: np.ndarray, world, state: AbstractState) -> int:
        """Put down what is held, pick up the object to relocate, put it in the open, re-plan."""
        m = _Map(grid, world.pocket)
        if state.pocket is None and self._relocate is not None and self._relocate in state.floor:
            step = Step(PICK, self._relocate, 0, None, state, False)
            self._relocate = (0, 0)  # picked next; then only the put-down remains
            for e in range(4):
                queue, tail = _actions_for(m, world, step._replace(direction=e))
                if queue:
                    return self._start(queue, tail, state)
        elif state.pocket is not None:
            if self._relocate == (0, 0):
                self._relocate = None  # the last leg: afterwards the plan is re-made
            queue, tail = _actions_for(m, world, Step(PUT, None, world.agent_direction, None, state, False))
            if queue:
                self._steps = None if self._relocate is None else self._steps
                self._planned_for = None
                return self._start(queue, tail, state)
        self._relocate = None
        self._replan(self._ruleset, state)
        return IDLE_ACTION


def _actions_for(m: _Map, world, step: Step) -> tuple[list[int], int]:
    """Actions executing ``step`` from the agent's pose, and how many of them (at the end) act.

    Tries clean cells reached without passing next to objects, then clean cells by any route,
    then any cells that realise the step.
    """
    y, x = world.agent_position
    start = (y, x, world.agent_direction)
    for clean, careful in ((True, True), (True, False), (False, False)):
        if step.kind in (TOUCH, PICK):
            path = _navigate(m, start, _touch_goals(m, step, clean), careful)
            if path is None:
                continue
            tail = []
            if step.kind == PICK:  # on the approach cell: face the object and pick it up
                tail = [*_turns(_final_direction(start[2], path), step.direction), C.PICK_UP]
            return path + tail, len(tail) + 1
        path = _navigate(m, start, _put_goals(m, step, clean), careful)
        if path is not None:
            return [*path, C.PUT_DOWN], 1
    return [], 0


def _final_direction(d: int, actions: Sequence[int]) -> int:
    for a in actions:
        if a == C.TURN_RIGHT:
            d = (d + 1) % 4
        elif a == C.TURN_LEFT:
            d = (d + 3) % 4
    return d


def _turns(frm: int, to: int) -> list[int]:
    k = (to - frm) % 4
    return {0: [], 1: [C.TURN_RIGHT], 2: [C.TURN_RIGHT, C.TURN_RIGHT], 3: [C.TURN_LEFT]}[k]


class OracleAgent:
    """Batched agent protocol around one :class:`XLandOracle` per env (privileged: reads the
    hidden ruleset through ``envs.envs[i].unwrapped.domain``)."""

    needs_env_access = True
    name = "xland-oracle"

    def __init__(self) -> None:
        self._worlds: list = []
        self._oracles: list[XLandOracle] = []

    def bind(self, envs) -> None:
        """Receive the (synchronous) vector env whose worlds the oracles read."""
        self._worlds = [env.unwrapped.domain for env in envs.envs]

    def reset(self, num_envs: int, seeds: Sequence[int] | None = None) -> None:
        """Start fresh oracles for ``num_envs`` lifetimes."""
        num_envs = check_int("num_envs", num_envs, minimum=0)
        if num_envs != len(self._worlds):
            raise ValueError(f"num_envs must be the {len(self._worlds)} envs bind() received, got {num_envs}")
        self._oracles = [XLandOracle() for _ in range(num_envs)]

    def act(self, observations) -> np.ndarray:
        """One action per env, from that env's world."""
        return np.array([o.act_world(w) for o, w in zip(self._oracles, self._worlds)], dtype=np.int64)
