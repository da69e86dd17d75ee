"""One XLand-NS world stepped with plain Python: the single-env fast path of :mod:`.engine`.

For a batch of one, numpy's fixed cost per call outweighs the work, so the single env steps a
Python mirror of one engine world instead. Everything that does not change within an episode is
prepared once: the grid lives in a zero-padded ``bytearray`` that a numpy array shares (the
observation is one ``take`` through a precomputed index, the ``grid`` accessor a view), every
cell knows its clamped front / neighbour cells and its view indices for each direction, and a
ruleset is compiled from the specs of :mod:`.semantics` into per-action tuples of rules and a
goal test.

The semantics are exactly those of :func:`.engine.step` and :func:`.engine.observe` for ``B = 1``
(same rewards as float32 values, done, success, grid, agent, pocket and view bytes), edge cases
included: the front cell is clamped to the map as the engine clamps it, a neighbour outside the
map reads ``(EMPTY, EMPTY)`` (the padding) and is written at its clamped cell.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from .._checks import check_int
from . import constants as C
from . import semantics as S
from .engine import XLandState, view_offsets

_WALKABLE = S.tile_flags(S.WALKABLE)
_PICKABLE = S.tile_flags(S.PICKABLE)
_FREE = S.tile_flags(S.FREE_TO_PUT_DOWN)
_FLOOR_TILE, _FLOOR_COLOUR = S.FLOOR_PAIR

# the categories the kernels branch on, as plain ints
_R_HOLD, _R_AGENT = int(S.RuleCategory.HOLD), int(S.RuleCategory.AGENT_NEAR)
_G = S.GoalCategory
_G_NONE, _G_HOLD, _G_ON_TILE = int(_G.NONE), int(_G.HOLD), int(_G.ON_TILE)
_G_AGENT, _G_TILE, _G_TILE_POS, _G_AGENT_POS = (
    int(_G.AGENT_NEAR),
    int(_G.TILE_NEAR),
    int(_G.TILE_ON_POSITION),
    int(_G.AGENT_ON_POSITION),
)

_LAST_ACTION = C.NUM_ACTIONS - 1
# what a copy takes over besides the grid bytes (everything else is derived from the map size)
_COPIED = (
    "height",
    "width",
    "view_size",
    "max_steps",
    "_loaded",
    "_agent",
    "_dir",
    "_pocket_tile",
    "_pocket_color",
    "_steps",
    "_rules",
    "_goal",
    "_goal_on",
    "_goal_cell",
)

_F1 = np.float32(1.0)
_F09 = np.float32(0.9)


@lru_cache(maxsize=256)
def _compile(goal: bytes, rules: bytes) -> tuple[tuple[tuple, ...], tuple, tuple[bool, ...]]:
    """Rules by action, the goal and its trigger flags by action, from raw uint8 tables.

    A compiled rule is ``(category, a_tile, a_colour, b_tile, b_colour, prod_tile, prod_colour,
    A-side dirs, B-side dirs, leftover_tile, leftover_colour)``; the rules of each action keep
    their slot order. The goal is ``(category, a_tile, a_colour, b_tile, b_colour, A-side dirs,
    B-side dirs)``.
    """
    by_action: list[list[tuple]] = [[] for _ in range(C.NUM_ACTIONS)]
    for slot in range(0, len(rules), C.RULE_LEN):
        kind, at, ac, bt, bc, pt, pc = rules[slot : slot + C.RULE_LEN]
        spec = S.rule_spec(kind)
        rule = (int(spec.category), at, ac, bt, bc, pt, pc, spec.dirs_a, spec.dirs_b, *(spec.leftover or S.OFF_MAP))
        for action in spec.triggers:
            by_action[action].append(rule)
    goal_kind = S.goal_spec(goal[0])
    goal_entry = (int(goal_kind.category), goal[1], goal[2], goal[3], goal[4], goal_kind.dirs_a, goal_kind.dirs_b)
    on_action = tuple(a in goal_kind.triggers for a in range(C.NUM_ACTIONS))
    return tuple(tuple(r) for r in by_action), goal_entry, on_action


class _Geometry:
    """Index tables of a ``height x width`` map padded by ``view_size - 1`` cells (shared, read-only).

    Cells are addressed by the byte offset of their tile in the padded ``(H', W', 2)`` grid (the
    colour is the next byte). For every in-map cell: the clamped neighbour in each direction and
    the ``(V, V)`` padded-cell indices of its view for each facing direction.
    """

    def __init__(self, height: int, width: int, view_size: int):
        dy, dx = view_offsets(view_size)
        self.pad = pad = view_size - 1  # the view reaches this far beyond the map; neighbours need 1
        self.row = row = width + 2 * pad  # cells per padded row
        self.size = 2 * (height + 2 * pad) * row
        self.step = tuple(2 * (int(ddy) * row + int(ddx)) for ddy, ddx in C.DIRECTIONS)
        # per padded cell (empty for cells off the map)
        self.clamped: list[tuple[int, ...]] = [()] * self.size
        self.view: list[tuple[np.ndarray, ...]] = [()] * self.size
        ys = np.arange(height)[:, None, None, None, None] + pad
        xs = np.arange(width)[None, :, None, None, None] + pad
        view_cells = (ys + dy[None, None]) * row + xs + dx[None, None]  # (H, W, 4, V, V)
        view_cells.setflags(write=False)
        for y in range(height):
            for x in range(width):
                k = self.offset(y, x)
                self.clamped[k] = tuple(
                    self.offset(min(max(y + int(ddy), 0), height - 1), min(max(x + int(ddx), 0), width - 1))
                    for ddy, ddx in C.DIRECTIONS
                )
                self.view[k] = tuple(view_cells[y, x])

    def offset(self, y: int, x: int) -> int:
        return 2 * ((y + self.pad) * self.row + x + self.pad)


@lru_cache(maxsize=32)
def _geometry(height: int, width: int, view_size: int) -> _Geometry:
    return _Geometry(height, width, view_size)


class ScalarWorld:
    """One ``height x width`` XLand-NS world with a ``view_size`` view and ``max_steps`` limit.

    :meth:`load` copies world ``index`` of an :class:`~.engine.XLandState` (e.g. the one of
    :func:`.engine.reset`); :meth:`step` and :meth:`observe` then behave exactly as
    :func:`.engine.step` / :func:`.engine.observe` on that world. Worlds of one map size and view
    share their index tables, so many of them cost little more than their grids. A pickled or
    (deep-)copied world is independent of the original and steps exactly as it would.
    """

    def __init__(self, height: int, width: int, view_size: int, max_steps: int):
        view_offsets(view_size)  # validates view_size
        self.max_steps = check_int("max_steps", max_steps, minimum=1)
        self.height = check_int("height", height, minimum=1)
        self.width = check_int("width", width, minimum=1)
        self.view_size = int(view_size)
        self._attach(None)
        self._loaded = False
        self._agent = 0
        self._dir = 0
        self._pocket_tile = self._pocket_color = 0
        self._steps = 0
        self._rules: tuple[tuple[tuple, ...], ...] = ((),) * C.NUM_ACTIONS
        self._goal: tuple = (_G_NONE, 0, 0, 0, 0, (), ())
        self._goal_on: tuple[bool, ...] = (False,) * C.NUM_ACTIONS
        self._goal_cell = -1  # tile-on-position / agent-on-position target, -1 if off the map

    def _attach(self, buf: bytearray | None) -> None:
        """Take the shared index tables of this size and ``buf`` (a zeroed grid if None) with its views."""
        self._fmax = np.float32(self.max_steps)
        geometry = _geometry(self.height, self.width, self.view_size)
        self._offset = geometry.offset
        self._pad, self._row = geometry.pad, geometry.row
        self._step_offset, self._clamped, self._view = geometry.step, geometry.clamped, geometry.view
        self._buf = bytearray(geometry.size) if buf is None else buf
        padded = np.frombuffer(self._buf, dtype=np.uint8).reshape(-1, self._row, 2)
        self._cells = padded.reshape(-1, 2)
        self._interior = padded[self._pad : self._pad + self.height, self._pad : self._pad + self.width]

    # -- copies ----------------------------------------------------------------------------------
    # The grid lives in one bytearray that numpy views share; copying the attributes one by one
    # would give the copy views of a grid it no longer steps. A copy takes the bytes and makes its
    # own views of them (the index tables are shared, read-only, by every world of one size).
    def __getstate__(self) -> dict[str, Any]:
        state = {name: getattr(self, name) for name in _COPIED}
        state["grid_bytes"] = bytes(self._buf)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state = dict(state)
        buf = bytearray(state.pop("grid_bytes"))
        self.__dict__.update(state)
        self._attach(buf)

    # -- episode start ---------------------------------------------------------------------------
    def load(self, state: XLandState, index: int = 0) -> None:
        """Take over world ``index`` of ``state`` (grid, agent, pocket, step count, ruleset)."""
        grid = state.grid[index]
        if grid.shape != (self.height, self.width, 2):
            expected = (self.height, self.width, 2)
            raise ValueError(f"state grid shape {grid.shape} does not match this world's {expected}")
        y, x = (int(v) for v in state.agent_pos[index])
        if not (0 <= y < self.height and 0 <= x < self.width):
            raise ValueError(f"agent position {(y, x)} is off the {self.height}x{self.width} map")
        direction = int(state.agent_dir[index])
        if not 0 <= direction < 4:
            raise ValueError(f"agent direction {direction} is not in 0..3")
        goal = np.ascontiguousarray(state.goal[index], dtype=np.uint8).tobytes()
        rules = np.ascontiguousarray(state.rules[index], dtype=np.uint8).tobytes()
        self._rules, self._goal, self._goal_on = _compile(goal, rules)
        self._interior[...] = grid
        self._agent = self._offset(y, x)
        self._dir = direction
        self._pocket_tile, self._pocket_color = (int(v) for v in state.pocket[index])
        self._steps = int(state.step_num[index])
        category, at, ac, bt, bc = self._goal[:5]
        row, col = (bt, bc) if category == _G_TILE_POS else (at, ac)
        on_map = category in (_G_TILE_POS, _G_AGENT_POS) and row < self.height and col < self.width
        self._goal_cell = self._offset(row, col) if on_map else -1
        self._loaded = True

    # -- step --------------------------------------------------------------------------------------
    def step(self, action: int) -> tuple[float, bool, bool]:
        """Apply ``action`` (an int in 0..5), its rules and the goal test; ``(reward, done, success)``."""
        if not self._loaded:
            raise RuntimeError("ScalarWorld.step() before load()")
        if type(action) is not int:
            action = check_int("action", action, minimum=0, maximum=_LAST_ACTION)
        elif not 0 <= action <= _LAST_ACTION:
            raise ValueError(f"action must be an int >= 0 and <= {_LAST_ACTION}, got {action}")
        buf = self._buf
        agent = self._agent
        if action == C.MOVE_FORWARD:
            # unclamped: off the map it reads the padding, which is not walkable, while the
            # engine's clamped front is the agent's own cell; both leave the agent where it is
            front = agent + self._step_offset[self._dir]
            if _WALKABLE[buf[front]]:
                agent = self._agent = front
            changed = agent
        elif action == C.TURN_RIGHT:
            self._dir = (self._dir + 1) & 3
            changed = agent
        elif action == C.TURN_LEFT:
            self._dir = (self._dir + 3) & 3
            changed = agent
        else:
            changed = self._clamped[agent][self._dir]
            tile = buf[changed]
            if action == C.PICK_UP:
                if self._pocket_tile == C.EMPTY and _PICKABLE[tile]:
                    self._pocket_tile, self._pocket_color = tile, buf[changed + 1]
                    buf[changed], buf[changed + 1] = _FLOOR_TILE, _FLOOR_COLOUR
            elif action == C.PUT_DOWN:
                if _FREE[tile] and self._pocket_tile != C.EMPTY:
                    buf[changed], buf[changed + 1] = self._pocket_tile, self._pocket_color
                    self._pocket_tile = self._pocket_color = 0
            elif tile == C.DOOR_CLOSED or (
                tile == C.DOOR_LOCKED and self._pocket_tile == C.KEY and self._pocket_color == buf[changed + 1]
            ):
                buf[changed] = C.DOOR_OPEN
            elif tile == C.DOOR_OPEN:
                buf[changed] = C.DOOR_CLOSED
        rules = self._rules[action]
        if rules:
            self._apply_rules(rules, changed)
        self._steps += 1
        if self._goal_on[action] and self._goal_holds(changed):
            progress = np.float32(self._steps) / self._fmax
            return float(_F1 - _F09 * progress), True, True
        return 0.0, self._steps >= self.max_steps, False

    def _apply_rules(self, rules: tuple[tuple, ...], changed: int) -> None:
        """Apply ``rules`` in slot order, each on the grid the previous ones left."""
        buf, offset = self._buf, self._step_offset
        for category, at, ac, bt, bc, pt, pc, dirs_a, dirs_b, lt, lc in rules:
            if category == _R_HOLD:
                if self._pocket_tile == at and self._pocket_color == ac:
                    self._pocket_tile, self._pocket_color = pt, pc
            elif category == _R_AGENT:
                # reading and writing one neighbour at a time is safe: the in-map neighbours are
                # distinct cells, and an off-map one reads the padding, never a written cell
                agent = self._agent
                for d in dirs_a:
                    n = agent + offset[d]
                    if buf[n] == at and buf[n + 1] == ac:
                        w = self._clamped[agent][d]
                        buf[w], buf[w + 1] = pt, pc
            else:
                tile, color = buf[changed], buf[changed + 1]
                is_a = tile == at and color == ac
                is_b = tile == bt and color == bc
                if not (is_a or is_b):
                    continue
                # every neighbour is read before any is written, as the engine gathers then scatters
                hits = []
                if is_a:
                    hits += [d for d in dirs_a if buf[changed + offset[d]] == bt and buf[changed + offset[d] + 1] == bc]
                if is_b:
                    hits += [d for d in dirs_b if buf[changed + offset[d]] == at and buf[changed + offset[d] + 1] == ac]
                if hits:
                    for d in hits:
                        w = self._clamped[changed][d]
                        buf[w], buf[w + 1] = pt, pc
                    buf[changed], buf[changed + 1] = lt, lc

    def _goal_holds(self, changed: int) -> bool:
        buf, offset = self._buf, self._step_offset
        category, at, ac, bt, bc, dirs_a, dirs_b = self._goal
        if category == _G_HOLD:
            return self._pocket_tile == at and self._pocket_color == ac
        if category == _G_AGENT:
            agent = self._agent
            return any(buf[agent + offset[d]] == at and buf[agent + offset[d] + 1] == ac for d in dirs_a)
        if category == _G_TILE:
            tile, color = buf[changed], buf[changed + 1]
            if (
                tile == at
                and color == ac
                and any(buf[changed + offset[d]] == bt and buf[changed + offset[d] + 1] == bc for d in dirs_a)
            ):
                return True
            return (
                tile == bt
                and color == bc
                and any(buf[changed + offset[d]] == at and buf[changed + offset[d] + 1] == ac for d in dirs_b)
            )
        if category == _G_ON_TILE:
            return buf[self._agent] == at and buf[self._agent + 1] == ac
        if category == _G_TILE_POS:
            cell = self._goal_cell
            return cell >= 0 and buf[cell] == at and buf[cell + 1] == ac
        if category == _G_AGENT_POS:
            return self._agent == self._goal_cell
        return False

    # -- observation and state -----------------------------------------------------------------
    def observe(self) -> np.ndarray:
        """The ``(V, V, 2)`` uint8 egocentric view (a new array), as :func:`.engine.observe`."""
        return self._cells.take(self._view[self._agent][self._dir], axis=0)

    @property
    def grid(self) -> np.ndarray:
        """The live ``(H, W, 2)`` grid (a read-only view)."""
        view = self._interior.view()
        view.setflags(write=False)
        return view

    @property
    def agent_position(self) -> tuple[int, int]:
        cell = self._agent // 2
        return cell // self._row - self._pad, cell % self._row - self._pad

    @property
    def agent_direction(self) -> int:
        return self._dir

    @property
    def pocket(self) -> tuple[int, int]:
        return self._pocket_tile, self._pocket_color

    @property
    def step_count(self) -> int:
        return self._steps
