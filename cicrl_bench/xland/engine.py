"""The XLand-NS engine: a batch of ``B`` grid worlds stepped together with numpy array operations.

What actions, rules and goals do is stated once in :mod:`.semantics`; this module compiles those
specs into per-kind lookup tables and steps every world with them:

* **Actions**: forward moves onto a walkable front cell (floor, goal, open door); turns change
  direction; pick up takes a pickable front object into an empty pocket, leaving
  ``(FLOOR, BLACK)``; put down drops the pocket onto a front ``FLOOR`` cell; toggle opens a closed
  door, closes an open one, and opens a locked door only while holding a key of its colour.
* **Rules** are then checked in slot order on the action's changed cell, each seeing the grid the
  previous ones left, and the **goal** last, after the step counter is incremented: reward on
  success is ``1 - 0.9 * t / max_steps`` (``t`` = steps taken in the episode, this one included),
  else 0; an episode is done on success or when ``t >= max_steps``.
* The **observation** is the ``V x V`` egocentric crop in front of the agent, rotated so that the
  agent sits at the bottom centre facing up. Walls do not occlude (XLand-MiniGrid's default
  transparent view) and cells outside the map read ``(EMPTY, EMPTY)``. The pocket is not shown.

**Fidelity.** On a map walled all round (every layout of :mod:`.layouts`) and with rule and goal
objects that are object tiles (every :class:`~.ruleset.Ruleset`), a step gives exactly what
XLand-MiniGrid 0.9.3 gives from the same state: grid, agent, pocket, reward, done and view. What
differs elsewhere:

* where the agent's front cell or a neighbour of the changed cell lies beyond the map edge (only
  on maps without a border wall), this engine clamps the front cell to the map, reads an off-map
  neighbour as ``(EMPTY, EMPTY)`` and writes it at its clamped cell; XLand-MiniGrid follows JAX's
  out-of-bounds indexing rules instead, which this engine does not reproduce;
* a tile-on-position goal whose cell lies off the map never holds here; XLand-MiniGrid reads the
  clamped cell (on a walled map a wall, which no ruleset names as an object);
* stepping on past ``max_steps`` without a reset keeps ``done`` true here, while XLand-MiniGrid
  truncates at ``t == max_steps`` only (the environments of this package reset at ``done``);
* layouts and placement are drawn from numpy generators, not JAX keys: the same distributions,
  not the same samples.

All randomness enters as arrays (:func:`draw_episode` draws them from one environment's own
``np.random.Generator``), so a batch of ``B`` worlds and ``B`` separate single worlds consume
randomness identically and produce identical trajectories. :func:`step` mutates the state in
place; rule and goal dispatch tables are gathered in :func:`reset` so a step only gathers,
compares and scatters. Internally a ``(tile, colour)`` pair is its :func:`.semantics.pair_code`,
read through a :data:`.semantics.PAIR_DTYPE` view of the uint8 arrays (so ``state.grid`` must stay
C-contiguous), cells are flat indices into the batch, and only the worlds whose action can change
something are visited.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from .._checks import is_int, show
from . import semantics as S
from .constants import (
    DIRECTIONS,
    DOOR_CLOSED,
    DOOR_LOCKED,
    DOOR_OPEN,
    EMPTY,
    GOAL_A,
    GOAL_B,
    GOAL_LEN,
    KEY,
    MOVE_FORWARD,
    NUM_ACTIONS,
    NUM_TILES,
    PICK_UP,
    PUT_DOWN,
    RULE_A,
    RULE_B,
    RULE_LEN,
    RULE_PRODUCT,
    TOGGLE,
    TURN_LEFT,
    TURN_RIGHT,
)
from .layouts import Layout

_DY = DIRECTIONS[:, 0]
_DX = DIRECTIONS[:, 1]

# --- the fast form of the semantics: per-kind lookup tables, gathered by kind in reset() -------
_R_HOLD, _R_AGENT, _R_TILE = int(S.RuleCategory.HOLD), int(S.RuleCategory.AGENT_NEAR), int(S.RuleCategory.TILE_NEAR)
_G = S.GoalCategory
_G_HOLD, _G_ON_TILE, _G_AGENT, _G_TILE = int(_G.HOLD), int(_G.ON_TILE), int(_G.AGENT_NEAR), int(_G.TILE_NEAR)
_G_TILE_POS, _G_AGENT_POS = int(_G.TILE_ON_POSITION), int(_G.AGENT_ON_POSITION)


def _flags(members: tuple[int, ...], size: int) -> list[bool]:
    return [i in members for i in range(size)]


def _kind_tables(specs: Sequence[S.RuleSpec] | Sequence[S.GoalSpec]) -> tuple[np.ndarray, ...]:
    """``(category (K,) int64, triggers (K, NUM_ACTIONS), dirs_a (K, 4), dirs_b (K, 4))`` of ``K`` kinds."""
    tables = (
        np.array([int(s.category) for s in specs], dtype=np.int64),
        np.array([_flags(s.triggers, NUM_ACTIONS) for s in specs]),
        np.array([_flags(s.dirs_a, 4) for s in specs]),
        np.array([_flags(s.dirs_b, 4) for s in specs]),
    )
    for table in tables:
        table.setflags(write=False)
    return tables


_RULE_CAT, _RULE_TRIG, _RULE_DIRS_A, _RULE_DIRS_B = _kind_tables(S.RULES)
# what a firing rule leaves at the changed cell (only tile-near rules leave anything)
_RULE_LEFT = np.array([s.leftover or S.OFF_MAP for s in S.RULES], dtype=np.uint8)
_RULE_LEFT.setflags(write=False)
_GOAL_CAT, _GOAL_TRIG, _GOAL_DIRS_A, _GOAL_DIRS_B = _kind_tables(S.GOALS)
_NUM_RULES, _NUM_GOALS, _NUM_GOAL_CATEGORIES = len(S.RULES), len(S.GOALS), len(S.GoalCategory)


def view_offsets(view_size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(dy, dx)`` arrays of shape ``(4, V, V)``: view cell ``[i, j]`` for each facing direction.

    Row ``V-1`` is the agent's row and column ``V//2`` its column; row ``i`` lies ``V-1-i`` cells
    ahead and column ``j`` lies ``j - V//2`` cells to the agent's right.
    """
    if not is_int(view_size):
        raise TypeError(f"view_size must be an odd int >= 3, got {show(view_size)}")
    if view_size < 3 or view_size % 2 == 0:
        raise ValueError(f"view_size must be an odd int >= 3, got {show(view_size)}")
    view_size = int(view_size)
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
        r_other = other.rules.shape[1]
        if r_other > self.rules.shape[1]:
            self._pad_rules(r_other)
        for f in fields(self):
            mine, theirs = getattr(self, f.name), getattr(other, f.name)
            if f.name in _RULE_FIELDS:  # zeros are the tables of an empty rule
                mine[index, :r_other] = theirs
                mine[index, r_other:] = 0
            else:
                mine[index] = theirs

    def _pad_rules(self, n_slots: int) -> None:
        for name in _RULE_FIELDS:
            arr = getattr(self, name)
            pad = [(0, 0)] * arr.ndim
            pad[1] = (0, n_slots - arr.shape[1])
            setattr(self, name, np.pad(arr, pad))


_RULE_FIELDS = ("rules", "rule_cat", "rule_trig", "rule_dirs_a", "rule_dirs_b", "rule_left")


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
    if (goal[:, 0] >= _NUM_GOALS).any():
        raise ValueError(f"unknown goal id {int(goal[:, 0].max())} (valid: 0..{_NUM_GOALS - 1})")
    if (rules[..., 0] >= _NUM_RULES).any():
        raise ValueError(f"unknown rule id {int(rules[..., 0].max())} (valid: 0..{_NUM_RULES - 1})")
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
    free = _FREE_TILE[grid[..., 0]].reshape(n_env, -1)
    n_free = free.sum(axis=1)
    if (n_free < counts + 1).any():
        bad = int(np.flatnonzero(n_free < counts + 1)[0])
        raise ValueError(f"layout of world {bad} has {n_free[bad]} free cells for {counts[bad]} objects and the agent")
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
    cells = height * width
    index, inside = _view_table(height, width, offsets)
    key = state.agent_dir * cells + (state.agent_pos[:, 0] * width + state.agent_pos[:, 1])
    at = index.take(key, axis=0)
    at += (np.arange(n_env) * cells)[:, None]
    view = _cell_codes(state.grid).take(at)
    view *= inside.take(key, axis=0)
    return view.view(np.uint8).reshape(n_env, *offsets[0].shape[1:], 2)


def step(state: XLandState, actions: np.ndarray, max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance every world by one action, in place; return ``(reward, done, success)``.

    ``reward`` is float32 ``1 - 0.9 * t / max_steps`` where the goal was achieved (``t`` counts
    this step), else 0; ``done`` is success or ``t == max_steps``. ``actions`` must be valid ids
    (the caller validates them).
    """
    actions = np.asarray(actions, dtype=np.int64)
    world = _World(state)
    _apply_action(state, world, actions)
    _apply_rules(state, world, actions)
    state.step_num += 1
    success = _check_goal(state, world, actions)
    reward = np.zeros(state.batch_size, dtype=np.float32)
    won = _which(success)
    if len(won):
        progress = state.step_num[won].astype(np.float32) / np.float32(max_steps)
        reward[won] = np.float32(1.0) - np.float32(0.9) * progress
    done = success | (state.step_num >= max_steps)
    return reward, done, success


# --- implementation ----------------------------------------------------------------------------
# A cell's ``(tile, colour)`` pair is read as its pair code through a ``PAIR_DTYPE`` view of the
# uint8 arrays, so that comparing and copying objects are single operations and every table
# lookup by object is one gather.
_CODE = S.PAIR_DTYPE
_FLOOR_CODE = S.pair_code(*S.FLOOR_PAIR)
_ALL_CODES = np.arange(1 << 16)
_FREE_TILE = np.array(S.tile_flags(S.FREE_TO_PUT_DOWN))  # by tile id
# tile classes by pair code
_WALKABLE_CODE = np.array(S.tile_flags(S.WALKABLE))[S.tile_of(_ALL_CODES)]
_PICKABLE_CODE = np.array(S.tile_flags(S.PICKABLE))[S.tile_of(_ALL_CODES)]
_CAN_PUT_CODE = _FREE_TILE[S.tile_of(_ALL_CODES)]
_AT_FRONT = np.array(_flags(S.ACTS_ON_FRONT, NUM_ACTIONS))
# new direction for ``action * 4 + direction``
_TURNED = np.array(
    [
        [(d + 1) % 4 if a == TURN_RIGHT else (d + 3) % 4 if a == TURN_LEFT else d for d in range(4)]
        for a in range(NUM_ACTIONS)
    ]
).reshape(-1)


def _toggled_codes() -> np.ndarray:
    """Each object code after a toggle without the matching key (locked doors stay locked)."""
    codes = _ALL_CODES.astype(np.uint16)
    tile = S.tile_of(codes)
    opened, closed = S.with_tile(codes, DOOR_OPEN), S.with_tile(codes, DOOR_CLOSED)
    return np.where(tile == DOOR_CLOSED, opened, np.where(tile == DOOR_OPEN, closed, codes))


_TOGGLED = _toggled_codes()
for _table in (_FREE_TILE, _WALKABLE_CODE, _PICKABLE_CODE, _CAN_PUT_CODE, _AT_FRONT, _TURNED, _TOGGLED):
    _table.setflags(write=False)


def _pair_codes(array: np.ndarray, first: int) -> np.ndarray:
    """Codes of the pairs ``array[..., first:first + 2]`` (a view: writes go to ``array``)."""
    return array[..., first : first + 2].view(_CODE)[..., 0]


def _which(mask: np.ndarray) -> np.ndarray:
    """Indices where the 1-D ``mask`` holds (``np.flatnonzero`` without its wrappers)."""
    return mask.nonzero()[0]


def _dir_masks(flags: np.ndarray) -> np.ndarray:
    """Per-direction flags ``(..., 4)`` bool as one uint32 per row, a nonzero byte per set flag."""
    return np.ascontiguousarray(flags).view(np.uint32)[..., 0]


def _cell_codes(grid: np.ndarray) -> np.ndarray:
    """The ``(B * H * W,)`` codes of ``grid``, a view: writes go to the grid."""
    if not grid.flags.c_contiguous or grid.dtype != np.uint8:
        raise ValueError(f"state.grid must be a C-contiguous uint8 array, got {grid.dtype} with strides {grid.strides}")
    return grid.view(_CODE).reshape(-1)


@functools.cache
def _geometry(height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat-index tables of an ``H x W`` grid, ``p = row * W + col``.

    ``front[d * H * W + p]``: the cell ahead of ``p`` facing ``d``, clamped to the grid;
    ``neighbours[p]`` (4,): the cells up, right, down and left of ``p``, clamped; ``inside[p]``
    (4,): 1 where that neighbour is on the map, else 0 (off the map reads as ``(EMPTY, EMPTY)``).
    """
    ys, xs = np.divmod(np.arange(height * width), width)
    ny = ys[:, None] + _DY[None, :]
    nx = xs[:, None] + _DX[None, :]
    inside = (ny >= 0) & (ny < height) & (nx >= 0) & (nx < width)
    neighbours = _clip(ny, height) * width + _clip(nx, width)
    tables = (neighbours.T.reshape(-1), neighbours, inside.astype(np.uint16))
    for table in tables:
        table.setflags(write=False)
    return tables


_VIEW_TABLES: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _view_table(height: int, width: int, offsets: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(index, inside)`` of shape ``(4 * H * W, V * V)``: for ``d * H * W + p``, the clamped flat
    cells of the view from ``p`` facing ``d``, and 1 where the cell is inside the grid."""
    dy, dx = offsets
    key = (height, width, dy.tobytes(), dx.tobytes(), dy.shape)
    if key not in _VIEW_TABLES:
        ys, xs = np.divmod(np.arange(height * width), width)
        vy = ys[None, :, None] + dy.reshape(4, 1, -1)
        vx = xs[None, :, None] + dx.reshape(4, 1, -1)
        inside = (vy >= 0) & (vy < height) & (vx >= 0) & (vx < width)
        index = (_clip(vy, height) * width + _clip(vx, width)).reshape(4 * height * width, -1)
        tables = (index, inside.astype(np.uint16).reshape(index.shape))
        for table in tables:
            table.setflags(write=False)
        _VIEW_TABLES[key] = tables
    return _VIEW_TABLES[key]


def _clip(index: np.ndarray, size: int) -> np.ndarray:
    """``index`` clamped to ``[0, size)`` (cheaper than ``np.clip`` for small arrays)."""
    return np.minimum(np.maximum(index, 0), size - 1)


class _World:
    """One step's flat view of a state: cell codes, row offsets, agent and changed cells."""

    __slots__ = ("base", "changed", "codes", "front", "inside", "neighbours", "pocket", "pos")

    def __init__(self, state: XLandState):
        n_env, height, width, _ = state.grid.shape
        cells = height * width
        front, self.neighbours, self.inside = _geometry(height, width)
        self.codes = _cell_codes(state.grid)
        self.base = np.arange(n_env) * cells
        self.pos = state.agent_pos[:, 0] * width + state.agent_pos[:, 1]
        self.front = front[state.agent_dir * cells + self.pos]
        self.pocket = _pair_codes(state.pocket, 0)
        self.changed = self.pos

    def near(self, envs, is_tile, a, b, dirs_a, dirs_b):
        """Evaluate near-checks of worlds ``envs``: ``(kept, hits, centres, flat centres)``.

        An agent check (``is_tile`` False) looks for ``a`` in directions ``dirs_a`` around the
        agent. A tile check looks around the changed cell: for ``b`` in ``dirs_a`` if the cell holds
        ``a``, for ``a`` in ``dirs_b`` if it holds ``b``. Direction sets are :func:`_dir_masks`.
        ``kept`` indexes the checks that can match at all; the matching directions (a mask) and
        the centre cells of the checks (in the world and in the batch) are given for those only.
        """
        centre = np.where(is_tile, self.changed[envs], self.pos[envs])
        centre_at = self.base[envs] + centre
        cell = self.codes[centre_at]
        side_a = ~is_tile | (cell == a)
        side_b = is_tile & (cell == b)
        kept = _which(side_a | side_b)
        centre, centre_at = centre[kept], centre_at[kept]
        found = self.codes[self.neighbours[centre] + (centre_at - centre)[:, None]]
        found *= self.inside[centre]
        want_a = np.where(is_tile[kept], b[kept], a[kept])
        hits = _dir_masks(found == want_a[:, None]) & np.where(side_a[kept], dirs_a[kept], 0)
        hits |= _dir_masks(found == a[kept, None]) & np.where(side_b[kept], dirs_b[kept], 0)
        return kept, hits, centre, centre_at

    def neighbour_cells(self, centre: np.ndarray, centre_at: np.ndarray, hits: np.ndarray):
        """``(flat cells, index of the centre)`` of the neighbours ``hits`` (direction masks)."""
        row, direction = np.nonzero(hits.view(np.bool_).reshape(-1, 4))
        return self.neighbours[centre[row], direction] + (centre_at[row] - centre[row]), row


def _apply_action(state: XLandState, world: _World, actions: np.ndarray) -> None:
    """Apply ``actions`` in place; set the world's agent and changed cells."""
    codes, pocket, front = world.codes, world.pocket, world.front
    front_at = world.base + front
    front_code = codes[front_at]
    pocket_tile = state.pocket[:, 0]

    pos = world.pos.copy()
    envs = _which(actions == MOVE_FORWARD)
    moved = envs[_WALKABLE_CODE[front_code[envs]]]
    if len(moved):
        pos[moved] = front[moved]
        state.agent_pos[moved, 0], state.agent_pos[moved, 1] = np.divmod(front[moved], state.grid.shape[2])
    state.agent_dir[:] = _TURNED[actions * 4 + state.agent_dir]

    envs = _which(actions == PICK_UP)
    picked = envs[_PICKABLE_CODE[front_code[envs]] & (pocket_tile[envs] == EMPTY)]
    if len(picked):
        pocket[picked] = front_code[picked]
        codes[front_at[picked]] = _FLOOR_CODE
    envs = _which(actions == PUT_DOWN)
    put = envs[_CAN_PUT_CODE[front_code[envs]] & (pocket_tile[envs] != EMPTY)]
    if len(put):
        codes[front_at[put]] = pocket[put]
        pocket[put] = 0
    envs = _which(actions == TOGGLE)
    if len(envs):
        door = front_code[envs]
        new = _TOGGLED[door]
        unlock = (S.tile_of(door) == DOOR_LOCKED) & (pocket[envs] == S.with_tile(door, KEY))
        new[unlock] = S.with_tile(door[unlock], DOOR_OPEN)
        codes[front_at[envs]] = new
    world.pos = pos
    world.changed = np.where(_AT_FRONT[actions], front, pos)


def _apply_rules(state: XLandState, world: _World, actions: np.ndarray) -> None:
    """Check every rule slot in order, in place.

    All triggered ``(world, slot)`` pairs are evaluated at once on the current grid; in each
    world only the first pair that fires is applied, since later slots must see what it wrote,
    and that world's later pairs are evaluated again, until no pair is left. The slots before a
    world's first firing one saw the grid they would see in sequential order, so the result is
    the sequential one.
    """
    n_env, n_slots = state.rules.shape[:2]
    stride = n_slots * NUM_ACTIONS
    lookup = (np.arange(n_env) * stride + actions)[:, None] + np.arange(0, stride, NUM_ACTIONS)
    pairs = _which(state.rule_trig.reshape(-1).take(lookup.reshape(-1)))  # env * n_slots + slot, ascending
    rules = state.rules.reshape(-1, RULE_LEN)
    cats, leftovers = state.rule_cat.reshape(-1), _pair_codes(state.rule_left.reshape(-1, 2), 0)
    dirs_a, dirs_b = _dir_masks(state.rule_dirs_a).reshape(-1), _dir_masks(state.rule_dirs_b).reshape(-1)
    codes, pocket = world.codes, world.pocket
    while len(pairs):
        envs = pairs // n_slots
        rule = rules[pairs]
        a, b, product = _pair_codes(rule, RULE_A), _pair_codes(rule, RULE_B), _pair_codes(rule, RULE_PRODUCT)
        cat = cats[pairs]
        fired = np.zeros(len(pairs), dtype=bool)
        hold = _which(cat == _R_HOLD)
        fired[hold] = pocket[envs[hold]] == a[hold]
        near = _which(cat >= _R_AGENT)
        kept, hits, centre, centre_at = world.near(
            envs[near], cat[near] == _R_TILE, a[near], b[near], dirs_a[pairs[near]], dirs_b[pairs[near]]
        )
        near = near[kept]
        fired[near] = hits != 0
        firing = _which(fired)
        if not len(firing):
            return
        first = np.ones(len(firing), dtype=bool)
        np.not_equal(envs[firing[1:]], envs[firing[:-1]], out=first[1:])
        first = firing[first]

        hold = first[cat[first] == _R_HOLD]
        pocket[envs[hold]] = product[hold]
        row_of = np.empty(len(pairs), dtype=np.int64)
        row_of[near] = np.arange(len(near))
        rows = row_of[first[cat[first] >= _R_AGENT]]
        cells, row = world.neighbour_cells(centre[rows], centre_at[rows], hits[rows])
        codes[cells] = product[near[rows[row]]]
        rows = rows[cat[near[rows]] == _R_TILE]
        codes[centre_at[rows]] = leftovers[pairs[near[rows]]]

        last_done = np.full(n_env, n_env * n_slots)
        last_done[envs[first]] = pairs[first]
        pairs = pairs[pairs > last_done[envs]]


def _check_goal(state: XLandState, world: _World, actions: np.ndarray) -> np.ndarray:
    """Whether each world's goal holds after this step's action."""
    n_env = len(actions)
    success = np.zeros(n_env, dtype=bool)
    envs = _which(state.goal_trig.reshape(-1).take(np.arange(n_env) * NUM_ACTIONS + actions))
    if not len(envs):
        return success
    codes = world.codes
    cat, goal = state.goal_cat[envs], state.goal[envs]
    goal_a, goal_b = _pair_codes(goal, GOAL_A), _pair_codes(goal, GOAL_B)
    present = np.bincount(cat, minlength=_NUM_GOAL_CATEGORIES)
    if present[_G_HOLD]:
        m = _which(cat == _G_HOLD)
        success[envs[m]] = world.pocket[envs[m]] == goal_a[m]
    if present[_G_ON_TILE]:
        m = _which(cat == _G_ON_TILE)
        success[envs[m]] = codes[world.base[envs[m]] + world.pos[envs[m]]] == goal_a[m]
    if present[_G_AGENT] or present[_G_TILE]:
        m = _which((cat == _G_AGENT) | (cat == _G_TILE))
        e = envs[m]
        dirs_a, dirs_b = _dir_masks(state.goal_dirs_a[e]), _dir_masks(state.goal_dirs_b[e])
        kept, hits, _, _ = world.near(e, cat[m] == _G_TILE, goal_a[m], goal_b[m], dirs_a, dirs_b)
        success[e[kept]] = hits != 0
    if present[_G_TILE_POS]:
        m = _which(cat == _G_TILE_POS)
        height, width = state.grid.shape[1:3]
        py, px = goal[m, GOAL_B].astype(np.int64), goal[m, GOAL_B + 1].astype(np.int64)
        inside = (py < height) & (px < width)
        cell = codes[world.base[envs[m]] + np.minimum(py, height - 1) * width + np.minimum(px, width - 1)]
        success[envs[m]] = inside & (cell == goal_a[m])
    if present[_G_AGENT_POS]:
        m = _which(cat == _G_AGENT_POS)
        e = envs[m]
        success[e] = (state.agent_pos[e, 0] == goal[m, GOAL_A]) & (state.agent_pos[e, 1] == goal[m, GOAL_A + 1])
    return success
