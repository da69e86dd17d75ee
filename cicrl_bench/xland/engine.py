"""The XLand-NS engine: a batch of ``B`` grid worlds stepped together with numpy array operations.

Semantics follow XLand-MiniGrid exactly:

* **Actions** (``constants``): forward moves onto a walkable front cell (floor, goal, open door);
  turns change direction; pick up takes a pickable front object into an empty pocket, leaving
  ``(FLOOR, BLACK)``; put down drops the pocket onto a front ``FLOOR`` cell; toggle opens a closed
  door, closes an open one, and opens a locked door only while holding a key of its colour.
* Each action has a *changed position*: the agent's cell for moves and turns, the front cell for
  pick up, put down and toggle.
* **Rules** are then checked in slot order, each seeing the grid the previous ones left. A rule
  fires only on the action that can trigger it: hold on pick up; agent-near on forward;
  directional agent-near on forward or put down; (directional) tile-near on put down, when the
  tile at the changed position is one of its two objects, even if the put down itself failed.
  A tile-near rule turns every matching neighbour into its product and leaves ``(FLOOR, BLACK)``
  at the changed position; a directional tile-near rule leaves ``(EMPTY, EMPTY)`` there (which,
  as in XLand-MiniGrid, is neither walkable nor free to put on).
* The **goal** is checked last, after the step counter is incremented: reward on success is
  ``1 - 0.9 * t / max_steps`` (``t`` = steps taken in the episode, this one included), else 0;
  an episode is done on success or when ``t == max_steps``.
* The **observation** is the ``V x V`` egocentric crop in front of the agent, rotated so that the
  agent sits at the bottom centre facing up. Walls do not occlude (XLand-MiniGrid's default
  transparent view) and cells outside the map read ``(EMPTY, EMPTY)``. The pocket is not shown.

All randomness enters as arrays (:func:`draw_episode` draws them from one environment's own
``np.random.Generator``), so a batch of ``B`` worlds and ``B`` separate single worlds consume
randomness identically and produce identical trajectories. :func:`step` mutates the state in
place; rule and goal dispatch tables are precomputed in :func:`reset` so a step only gathers,
compares and scatters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from .constants import (
    BLACK, DIRECTIONS, DOOR_CLOSED, DOOR_LOCKED, DOOR_OPEN, EMPTY, FLOOR, FREE_TO_PUT_DOWN, GOAL_LEN,
    KEY, NUM_ACTIONS, NUM_GOALS, NUM_RULES, NUM_TILES, PICKABLE, PICK_UP, PUT_DOWN, MOVE_FORWARD,
    RULE_LEN, TOGGLE, TURN_LEFT, TURN_RIGHT, WALKABLE,
)
from .layouts import Layout

_WALKABLE = np.isin(np.arange(256), WALKABLE)
_PICKABLE = np.isin(np.arange(256), PICKABLE)
_CAN_PUT = np.isin(np.arange(256), FREE_TO_PUT_DOWN)
_DY = DIRECTIONS[:, 0]
_DX = DIRECTIONS[:, 1]
_ALL_DIRS = (True, True, True, True)
_NO_DIRS = (False, False, False, False)
_FLOOR_TILE = (FLOOR, BLACK)
_EMPTY_TILE = (EMPTY, EMPTY)

# Rule categories: how a rule kind is evaluated.
_R_NONE, _R_HOLD, _R_AGENT, _R_TILE = 0, 1, 2, 3
# Goal categories.
_G_NONE, _G_HOLD, _G_ON_TILE, _G_AGENT, _G_TILE, _G_TILE_POS, _G_AGENT_POS = range(7)


def _one_dir(d: int) -> tuple[bool, ...]:
    return tuple(i == d for i in range(4))


def _actions(*acts: int) -> tuple[bool, ...]:
    return tuple(a in acts for a in range(NUM_ACTIONS))


def _rule_row(kind: int) -> tuple:
    """(category, trigger actions, dirs checked for A-side, dirs for B-side, leftover tile)."""
    if kind == 0:
        return _R_NONE, _actions(), _NO_DIRS, _NO_DIRS, _EMPTY_TILE
    if kind == 1:
        return _R_HOLD, _actions(PICK_UP), _NO_DIRS, _NO_DIRS, _EMPTY_TILE
    if kind == 2:
        return _R_AGENT, _actions(MOVE_FORWARD), _ALL_DIRS, _NO_DIRS, _EMPTY_TILE
    if kind == 3:
        return _R_TILE, _actions(PUT_DOWN), _ALL_DIRS, _ALL_DIRS, _FLOOR_TILE
    if 4 <= kind <= 7:  # tile B lies in direction d of tile A
        d = kind - 4
        return _R_TILE, _actions(PUT_DOWN), _one_dir(d), _one_dir((d + 2) % 4), _EMPTY_TILE
    d = kind - 8  # 8..11: the tile lies in direction d of the agent
    return _R_AGENT, _actions(MOVE_FORWARD, PUT_DOWN), _one_dir(d), _NO_DIRS, _EMPTY_TILE


def _goal_row(kind: int) -> tuple:
    """(category, trigger actions, dirs for A-side, dirs for B-side)."""
    every = _actions(*range(NUM_ACTIONS))
    table = {
        0: (_G_NONE, _actions(), _NO_DIRS, _NO_DIRS),
        1: (_G_HOLD, _actions(PICK_UP), _NO_DIRS, _NO_DIRS),
        2: (_G_ON_TILE, _actions(MOVE_FORWARD), _NO_DIRS, _NO_DIRS),
        3: (_G_AGENT, _actions(MOVE_FORWARD), _ALL_DIRS, _NO_DIRS),
        4: (_G_TILE, _actions(PUT_DOWN), _ALL_DIRS, _ALL_DIRS),
        5: (_G_TILE_POS, every, _NO_DIRS, _NO_DIRS),
        6: (_G_AGENT_POS, every, _NO_DIRS, _NO_DIRS),
    }
    if kind in table:
        return table[kind]
    if kind <= 10:
        d = kind - 7
        return _G_TILE, _actions(PUT_DOWN), _one_dir(d), _one_dir((d + 2) % 4)
    d = kind - 11
    return _G_AGENT, _actions(MOVE_FORWARD, PUT_DOWN), _one_dir(d), _NO_DIRS


def _lookup(rows: list[tuple]) -> tuple[np.ndarray, ...]:
    return tuple(np.array([row[i] for row in rows]) for i in range(len(rows[0])))


_RULE_CAT, _RULE_TRIG, _RULE_DIRS_A, _RULE_DIRS_B, _RULE_LEFT = _lookup([_rule_row(k) for k in range(NUM_RULES)])
_RULE_LEFT = _RULE_LEFT.astype(np.uint8)
_GOAL_CAT, _GOAL_TRIG, _GOAL_DIRS_A, _GOAL_DIRS_B = _lookup([_goal_row(k) for k in range(NUM_GOALS)])


def view_offsets(view_size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(dy, dx)`` arrays of shape ``(4, V, V)``: view cell ``[i, j]`` for each facing direction.

    Row ``V-1`` is the agent's row and column ``V//2`` its column; row ``i`` lies ``V-1-i`` cells
    ahead and column ``j`` lies ``j - V//2`` cells to the agent's right.
    """
    if isinstance(view_size, bool) or not isinstance(view_size, (int, np.integer)):
        raise ValueError(f"view_size must be an odd int >= 3, got {view_size!r}")
    if view_size < 3 or view_size % 2 == 0:
        raise ValueError(f"view_size must be an odd int >= 3, got {view_size!r}")
    ahead = (view_size - 1 - np.arange(view_size))[:, None]
    right = (np.arange(view_size) - view_size // 2)[None, :]
    dy = np.empty((4, view_size, view_size), dtype=np.int64)
    dx = np.empty_like(dy)
    for d in range(4):
        r = (d + 1) % 4
        dy[d] = ahead * _DY[d] + right * _DY[r]
        dx[d] = ahead * _DX[d] + right * _DX[r]
    return dy, dx


@dataclass
class XLandState:
    """A batch of ``B`` worlds: grids, agents, rulesets and their precomputed dispatch tables."""

    grid: np.ndarray  # (B, H, W, 2) uint8
    agent_pos: np.ndarray  # (B, 2) int64, (row, col)
    agent_dir: np.ndarray  # (B,) int64, 0 up, 1 right, 2 down, 3 left
    pocket: np.ndarray  # (B, 2) uint8
    step_num: np.ndarray  # (B,) int64, steps taken in the current episode
    goal: np.ndarray  # (B, 5) uint8
    rules: np.ndarray  # (B, R, 7) uint8, padded with empty rules
    # dispatch tables derived from ``goal`` and ``rules`` by _tables()
    rule_cat: np.ndarray
    rule_trig: np.ndarray
    rule_dirs_a: np.ndarray
    rule_dirs_b: np.ndarray
    rule_left: np.ndarray
    goal_cat: np.ndarray
    goal_trig: np.ndarray
    goal_dirs_a: np.ndarray
    goal_dirs_b: np.ndarray

    @property
    def batch_size(self) -> int:
        return self.grid.shape[0]

    def assign(self, index: np.ndarray, other: XLandState) -> None:
        """Overwrite worlds ``index`` with the worlds of ``other`` (rule slots padded to match)."""
        if other.grid.shape[1:] != self.grid.shape[1:]:
            raise ValueError(f"grid shape {other.grid.shape[1:]} does not match {self.grid.shape[1:]}")
        r_self, r_other = self.rules.shape[1], other.rules.shape[1]
        if r_other > r_self:
            self._pad_rules(r_other)
        elif r_other < r_self:
            other._pad_rules(r_self)
        for f in fields(self):
            getattr(self, f.name)[index] = getattr(other, f.name)

    def _pad_rules(self, n_slots: int) -> None:
        for name in ("rules", "rule_cat", "rule_trig", "rule_dirs_a", "rule_dirs_b", "rule_left"):
            arr = getattr(self, name)
            pad = [(0, 0)] * arr.ndim
            pad[1] = (0, n_slots - arr.shape[1])
            setattr(self, name, np.pad(arr, pad))


def draw_episode(layout: Layout, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, int]:
    """One environment's random draws for a new episode: ``(layout grid, cell keys, direction)``.

    Drawn in this order from ``rng``: the layout's doors, one uniform key per cell (objects and
    the agent go to the free cells with the smallest keys), the agent's direction.
    """
    grid = layout.generate(rng)
    keys = rng.random(layout.height * layout.width)
    direction = int(rng.integers(4))
    return grid, keys, direction


def stack_rulesets(rulesets: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pad and stack rulesets into ``(goals (B,5), rules (B,R,7), tiles (B,T,2), tile counts (B,))``.

    Each ruleset provides ``goal_array`` (5,), ``rules_array`` (R, 7) and ``init_tiles_array``
    (T, 2) uint8; shorter tables are padded with empty rules / tiles.
    """
    goals = np.stack([np.asarray(rs.goal_array, dtype=np.uint8) for rs in rulesets])
    rule_tables = [np.asarray(rs.rules_array, dtype=np.uint8).reshape(-1, RULE_LEN) for rs in rulesets]
    tile_tables = [np.asarray(rs.init_tiles_array, dtype=np.uint8).reshape(-1, 2) for rs in rulesets]
    n_rules = max(1, max(len(t) for t in rule_tables))
    n_tiles = max(1, max(len(t) for t in tile_tables))
    rules = np.zeros((len(rulesets), n_rules, RULE_LEN), dtype=np.uint8)
    tiles = np.zeros((len(rulesets), n_tiles, 2), dtype=np.uint8)
    for i, (r, t) in enumerate(zip(rule_tables, tile_tables)):
        rules[i, : len(r)] = r
        tiles[i, : len(t)] = t
    counts = np.array([len(t) for t in tile_tables], dtype=np.int64)
    return goals, rules, tiles, counts


def _tables(goal: np.ndarray, rules: np.ndarray) -> dict[str, np.ndarray]:
    if goal.ndim != 2 or goal.shape[1] != GOAL_LEN:
        raise ValueError(f"goals must have shape (B, {GOAL_LEN}), got {goal.shape}")
    if rules.ndim != 3 or rules.shape[2] != RULE_LEN:
        raise ValueError(f"rules must have shape (B, R, {RULE_LEN}), got {rules.shape}")
    if (goal[:, 0] >= NUM_GOALS).any():
        raise ValueError(f"unknown goal id {int(goal[:, 0].max())} (valid: 0..{NUM_GOALS - 1})")
    if (rules[..., 0] >= NUM_RULES).any():
        raise ValueError(f"unknown rule id {int(rules[..., 0].max())} (valid: 0..{NUM_RULES - 1})")
    rk, gk = rules[..., 0], goal[:, 0]
    return {
        "rule_cat": _RULE_CAT[rk],
        "rule_trig": _RULE_TRIG[rk],
        "rule_dirs_a": _RULE_DIRS_A[rk],
        "rule_dirs_b": _RULE_DIRS_B[rk],
        "rule_left": _RULE_LEFT[rk],
        "goal_cat": _GOAL_CAT[gk],
        "goal_trig": _GOAL_TRIG[gk],
        "goal_dirs_a": _GOAL_DIRS_A[gk],
        "goal_dirs_b": _GOAL_DIRS_B[gk],
    }


def reset(
    grids: np.ndarray,
    goals: np.ndarray,
    rules: np.ndarray,
    tiles: np.ndarray,
    tile_counts: np.ndarray,
    cell_keys: np.ndarray,
    directions: np.ndarray,
) -> XLandState:
    """Start ``B`` episodes: place each ruleset's objects, then the agent, on free floor cells.

    ``grids`` (B,H,W,2) are the layouts, ``tiles`` (B,T,2) / ``tile_counts`` (B,) the objects
    (rows past a count, and ``(EMPTY, EMPTY)`` rows, place nothing), ``cell_keys`` (B, H*W) and
    ``directions`` (B,) the draws of :func:`draw_episode`. Object ``k`` goes to the free cell with
    the ``k``-th smallest key and the agent to the next one, so the placement is uniform and
    without replacement, as in XLand-MiniGrid.
    """
    grid = np.array(grids, dtype=np.uint8)
    if grid.ndim != 4 or grid.shape[3] != 2:
        raise ValueError(f"grids must have shape (B, H, W, 2), got {grid.shape}")
    n_env, height, width, _ = grid.shape
    tiles = np.asarray(tiles, dtype=np.uint8)
    counts = np.asarray(tile_counts, dtype=np.int64)
    keys = np.asarray(cell_keys, dtype=np.float64)
    if keys.shape != (n_env, height * width):
        raise ValueError(f"cell_keys must have shape {(n_env, height * width)}, got {keys.shape}")
    if tiles.ndim != 3 or tiles.shape[0] != n_env or tiles.shape[2] != 2:
        raise ValueError(f"tiles must have shape ({n_env}, T, 2), got {tiles.shape}")
    if counts.shape != (n_env,) or (counts < 0).any() or (counts > tiles.shape[1]).any():
        raise ValueError(f"tile_counts must be {n_env} counts in 0..{tiles.shape[1]}, got {counts}")
    if (tiles[..., 0] >= NUM_TILES).any():
        raise ValueError(f"unknown tile id {int(tiles[..., 0].max())} in init tiles (valid: 0..{NUM_TILES - 1})")
    free = _CAN_PUT[grid[..., 0]].reshape(n_env, -1)
    n_free = free.sum(axis=1)
    if (n_free < counts + 1).any():
        bad = int(np.flatnonzero(n_free < counts + 1)[0])
        raise ValueError(
            f"layout of world {bad} has {n_free[bad]} free cells for {counts[bad]} objects and the agent"
        )
    order = np.argsort(np.where(free, keys, np.inf), axis=1, kind="stable")[:, : tiles.shape[1] + 1]
    rows = np.arange(n_env)
    slot = np.arange(tiles.shape[1])[None, :]
    place = (slot < counts[:, None]) & ((tiles[..., 0] != EMPTY) | (tiles[..., 1] != EMPTY))
    env_i, obj_k = np.nonzero(place)
    cells = order[env_i, obj_k]
    grid[env_i, cells // width, cells % width] = tiles[env_i, obj_k]
    agent_cell = order[rows, counts]
    goal = np.array(goals, dtype=np.uint8)
    rule_arr = np.array(rules, dtype=np.uint8)
    if goal.shape[0] != n_env or rule_arr.shape[0] != n_env:
        raise ValueError(f"goals and rules must hold {n_env} worlds, got {goal.shape[0]} and {rule_arr.shape[0]}")
    directions = np.asarray(directions, dtype=np.int64)
    if directions.shape != (n_env,) or ((directions < 0) | (directions > 3)).any():
        raise ValueError(f"directions must be {n_env} values in 0..3, got {directions}")
    return XLandState(
        grid=grid,
        agent_pos=np.stack([agent_cell // width, agent_cell % width], axis=1),
        agent_dir=directions.copy(),
        pocket=np.zeros((n_env, 2), dtype=np.uint8),
        step_num=np.zeros(n_env, dtype=np.int64),
        goal=goal,
        rules=rule_arr,
        **_tables(goal, rule_arr),
    )


def observe(state: XLandState, offsets: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The ``(B, V, V, 2)`` egocentric views for ``offsets = view_offsets(V)``."""
    n_env, height, width, _ = state.grid.shape
    ys = state.agent_pos[:, 0, None, None] + offsets[0][state.agent_dir]
    xs = state.agent_pos[:, 1, None, None] + offsets[1][state.agent_dir]
    outside = (ys < 0) | (ys >= height) | (xs < 0) | (xs >= width)
    rows = np.arange(n_env)[:, None, None]
    view = state.grid[rows, _clip(ys, height), _clip(xs, width)]
    view[outside] = 0
    return view


def _clip(index: np.ndarray, size: int) -> np.ndarray:
    """``index`` clamped to ``[0, size)`` (cheaper than ``np.clip`` for small arrays)."""
    return np.minimum(np.maximum(index, 0), size - 1)


def _tiles_equal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] == b[..., 0]) & (a[..., 1] == b[..., 1])


def _neighbours(grid: np.ndarray, rows: np.ndarray, ys: np.ndarray, xs: np.ndarray):
    """The 4 neighbours (up, right, down, left) of cells ``(ys, xs)``: tiles (n,4,2), rows, cols, inside."""
    ny = ys[:, None] + _DY[None, :]
    nx = xs[:, None] + _DX[None, :]
    height, width = grid.shape[1:3]
    inside = (ny >= 0) & (ny < height) & (nx >= 0) & (nx < width)
    ny, nx = _clip(ny, height), _clip(nx, width)
    tiles = grid[rows[:, None], ny, nx]
    tiles[~inside] = 0
    return tiles, ny, nx, inside


def _apply_action(state: XLandState, actions: np.ndarray, rows: np.ndarray):
    """Apply ``actions`` in place; return the changed positions ``(ys, xs)``."""
    grid = state.grid
    height, width = grid.shape[1:3]
    y, x, d = state.agent_pos[:, 0], state.agent_pos[:, 1], state.agent_dir
    fy = _clip(y + _DY[d], height)
    fx = _clip(x + _DX[d], width)
    front = grid[rows, fy, fx]

    move = (actions == MOVE_FORWARD) & _WALKABLE[front[:, 0]]
    state.agent_pos[move, 0] = fy[move]
    state.agent_pos[move, 1] = fx[move]
    state.agent_dir[:] = np.where(actions == TURN_RIGHT, (d + 1) % 4, np.where(actions == TURN_LEFT, (d + 3) % 4, d))

    empty_pocket = state.pocket[:, 0] == EMPTY
    pick = (actions == PICK_UP) & _PICKABLE[front[:, 0]] & empty_pocket
    if pick.any():
        state.pocket[pick] = front[pick]
        grid[rows[pick], fy[pick], fx[pick]] = _FLOOR_TILE
    put = (actions == PUT_DOWN) & _CAN_PUT[front[:, 0]] & ~empty_pocket
    if put.any():
        grid[rows[put], fy[put], fx[put]] = state.pocket[put]
        state.pocket[put] = 0
    toggle = actions == TOGGLE
    if toggle.any():
        kind = front[:, 0]
        has_key = (state.pocket[:, 0] == KEY) & (state.pocket[:, 1] == front[:, 1])
        opens = toggle & (((kind == DOOR_LOCKED) & has_key) | (kind == DOOR_CLOSED))
        closes = toggle & (kind == DOOR_OPEN)
        grid[rows[opens], fy[opens], fx[opens], 0] = DOOR_OPEN
        grid[rows[closes], fy[closes], fx[closes], 0] = DOOR_CLOSED

    at_front = (actions == PICK_UP) | (actions == PUT_DOWN) | toggle
    ys = np.where(at_front, fy, state.agent_pos[:, 0])
    xs = np.where(at_front, fx, state.agent_pos[:, 1])
    return ys, xs


def _apply_rules(state: XLandState, actions: np.ndarray, rows: np.ndarray, ys: np.ndarray, xs: np.ndarray):
    """Check every rule slot in order, in place."""
    active = state.rule_trig[rows, :, actions]  # (B, R)
    for r in np.flatnonzero(active.any(axis=0)):
        act = active[:, r]
        cat = state.rule_cat[:, r]
        rule = state.rules[:, r]
        hold = act & (cat == _R_HOLD)
        if hold.any():
            hit = hold & _tiles_equal(state.pocket, rule[:, 1:3])
            state.pocket[hit] = rule[hit, 5:7]
        near = act & (cat == _R_AGENT)
        if near.any():
            e = np.flatnonzero(near)
            nb, ny, nx, _ = _neighbours(state.grid, e, state.agent_pos[e, 0], state.agent_pos[e, 1])
            hit = state.rule_dirs_a[e, r] & _tiles_equal(nb, rule[e, None, 1:3])
            ei, j = np.nonzero(hit)
            state.grid[e[ei], ny[ei, j], nx[ei, j]] = rule[e[ei], 5:7]
        tile_rule = act & (cat == _R_TILE)
        if tile_rule.any():
            e = np.flatnonzero(tile_rule)
            tile = state.grid[e, ys[e], xs[e]]
            is_a = _tiles_equal(tile, rule[e, 1:3])
            is_b = _tiles_equal(tile, rule[e, 3:5])
            keep = is_a | is_b
            if not keep.any():
                continue
            e, is_a, is_b = e[keep], is_a[keep], is_b[keep]
            nb, ny, nx, _ = _neighbours(state.grid, e, ys[e], xs[e])
            hit = (is_a[:, None] & state.rule_dirs_a[e, r] & _tiles_equal(nb, rule[e, None, 3:5])) | (
                is_b[:, None] & state.rule_dirs_b[e, r] & _tiles_equal(nb, rule[e, None, 1:3])
            )
            ei, j = np.nonzero(hit)
            state.grid[e[ei], ny[ei, j], nx[ei, j]] = rule[e[ei], 5:7]
            fired = hit.any(axis=1)
            ef = e[fired]
            state.grid[ef, ys[ef], xs[ef]] = state.rule_left[ef, r]


def _check_goal(state: XLandState, actions: np.ndarray, rows: np.ndarray, ys: np.ndarray, xs: np.ndarray):
    """Whether each world's goal holds after this step's action."""
    success = np.zeros(len(rows), dtype=bool)
    active = state.goal_trig[rows, actions]
    if not active.any():
        return success
    cat, goal, grid = state.goal_cat, state.goal, state.grid
    a_tile, b_tile = goal[:, 1:3], goal[:, 3:5]
    m = active & (cat == _G_HOLD)
    success[m] = _tiles_equal(state.pocket[m], a_tile[m])
    m = active & (cat == _G_ON_TILE)
    if m.any():
        success[m] = _tiles_equal(grid[rows[m], state.agent_pos[m, 0], state.agent_pos[m, 1]], a_tile[m])
    m = active & (cat == _G_AGENT)
    if m.any():
        e = np.flatnonzero(m)
        nb = _neighbours(grid, e, state.agent_pos[e, 0], state.agent_pos[e, 1])[0]
        success[e] = (state.goal_dirs_a[e] & _tiles_equal(nb, a_tile[e, None])).any(axis=1)
    m = active & (cat == _G_TILE)
    if m.any():
        e = np.flatnonzero(m)
        tile = grid[e, ys[e], xs[e]]
        is_a = _tiles_equal(tile, a_tile[e])
        is_b = _tiles_equal(tile, b_tile[e])
        nb = _neighbours(grid, e, ys[e], xs[e])[0]
        success[e] = (
            (is_a[:, None] & state.goal_dirs_a[e] & _tiles_equal(nb, b_tile[e, None]))
            | (is_b[:, None] & state.goal_dirs_b[e] & _tiles_equal(nb, a_tile[e, None]))
        ).any(axis=1)
    m = active & (cat == _G_TILE_POS)
    if m.any():
        height, width = grid.shape[1:3]
        py, px = b_tile[m, 0].astype(np.int64), b_tile[m, 1].astype(np.int64)
        inside = (py < height) & (px < width)
        cell = grid[rows[m], np.minimum(py, height - 1), np.minimum(px, width - 1)]
        success[m] = inside & _tiles_equal(cell, a_tile[m])
    m = active & (cat == _G_AGENT_POS)
    if m.any():
        success[m] = (state.agent_pos[m, 0] == a_tile[m, 0]) & (state.agent_pos[m, 1] == a_tile[m, 1])
    return success


def step(state: XLandState, actions: np.ndarray, max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance every world by one action, in place; return ``(reward, done, success)``.

    ``reward`` is float32 ``1 - 0.9 * t / max_steps`` where the goal was achieved (``t`` counts
    this step), else 0; ``done`` is success or ``t == max_steps``. ``actions`` must be valid ids
    (the caller validates them).
    """
    actions = np.asarray(actions, dtype=np.int64)
    rows = np.arange(state.batch_size)
    ys, xs = _apply_action(state, actions, rows)
    _apply_rules(state, actions, rows, ys, xs)
    state.step_num += 1
    success = _check_goal(state, actions, rows, ys, xs)
    progress = state.step_num.astype(np.float32) / np.float32(max_steps)
    reward = np.where(success, np.float32(1.0) - np.float32(0.9) * progress, np.float32(0.0)).astype(np.float32)
    done = success | (state.step_num >= max_steps)
    return reward, done, success
