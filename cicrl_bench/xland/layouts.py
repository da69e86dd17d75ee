"""Room layouts of XLand-NS, built as XLand-MiniGrid builds them.

A layout is named ``"R<rooms>"`` (its default size) or ``"R<rooms>-<H>x<W>"`` with one of the
sizes XLand-MiniGrid registers for it:

======  ==========================  =======
name    sizes                       default
======  ==========================  =======
R1      9, 11, 13, 15, 17           9x9
R2      9, 11, 13, 15, 17           9x9
R4      9, 11, 13, 15, 17           9x9
R6      13, 17, 19                  13x13
R9      16, 19, 25                  16x16
======  ==========================  =======

Floors are ``(FLOOR, BLACK)``, walls ``(WALL, GREY)``; rooms are joined by closed doors whose
colours (and, except in R6, positions along the wall) are redrawn at every inner episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import check_choice
from .constants import BLACK, BLUE, DOOR_CLOSED, FLOOR, GREEN, GREY, PURPLE, RED, WALL, YELLOW

#: Colours a door between rooms may take.
DOOR_COLORS = np.array([RED, GREEN, BLUE, PURPLE, YELLOW, GREY], dtype=np.uint8)

#: rooms -> the square sizes XLand-MiniGrid registers (the first is the default).
LAYOUT_SIZES: dict[int, tuple[int, ...]] = {
    1: (9, 11, 13, 15, 17),
    2: (9, 11, 13, 15, 17),
    4: (9, 11, 13, 15, 17),
    6: (13, 17, 19),
    9: (16, 19, 25),
}

LAYOUT_NAMES: tuple[str, ...] = tuple(
    [f"R{rooms}" for rooms in LAYOUT_SIZES]
    + [f"R{rooms}-{size}x{size}" for rooms, sizes in LAYOUT_SIZES.items() for size in sizes]
)


def _walled_room(height: int, width: int) -> np.ndarray:
    grid = np.empty((height, width, 2), dtype=np.uint8)
    grid[...] = (FLOOR, BLACK)
    grid[[0, -1], :] = (WALL, GREY)
    grid[:, [0, -1]] = (WALL, GREY)
    return grid


@dataclass(frozen=True)
class Layout:
    """A room layout: ``rooms`` rooms in a ``height x width`` grid (walls included)."""

    name: str
    rooms: int
    height: int
    width: int

    def generate(self, rng: np.random.Generator) -> np.ndarray:
        """A fresh ``(H, W, 2)`` uint8 grid with its doors drawn from ``rng``."""
        return _BUILDERS[self.rooms](self.height, self.width, rng)


def _one_room(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    return _walled_room(h, w)


def _two_rooms(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    grid = _walled_room(h, w)
    grid[:, w // 2] = (WALL, GREY)
    row = rng.integers(1, h - 1)
    color = DOOR_COLORS[rng.integers(len(DOOR_COLORS))]
    grid[row, w // 2] = (DOOR_CLOSED, color)
    return grid


def _four_rooms(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    grid = _walled_room(h, w)
    grid[:, w // 2] = (WALL, GREY)
    grid[h // 2, :] = (WALL, GREY)
    offsets = rng.integers(1, h // 2, size=4)
    colors = DOOR_COLORS[rng.integers(len(DOOR_COLORS), size=4)]
    doors = (
        (h // 2, offsets[0]),
        (h // 2, w // 2 + offsets[1]),
        (offsets[2], w // 2),
        (h // 2 + offsets[3], w // 2),
    )
    for (row, col), color in zip(doors, colors):
        grid[row, col] = (DOOR_CLOSED, color)
    return grid


def _six_rooms(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    grid = _walled_room(h, w)
    left, right = w // 2 - 2, w // 2 + 2
    grid[:, left] = (WALL, GREY)
    grid[:, right] = (WALL, GREY)
    for i in (1, 2):
        grid[i * (h // 3), :left] = (WALL, GREY)
        grid[i * (h // 3), right : right + w // 2 - 2] = (WALL, GREY)
    colors = DOOR_COLORS[rng.integers(len(DOOR_COLORS), size=6)]
    rows = (h // 2 - h // 3, h // 2, h // 2 + h // 3)
    doors = [(row, left) for row in rows] + [(row, right) for row in rows]
    for (row, col), color in zip(doors, colors):
        grid[row, col] = (DOOR_CLOSED, color)
    return grid


def _nine_rooms(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    grid = _walled_room(h, w)
    room_h, room_w = h // 3, w // 3
    grid[:, room_w] = (WALL, GREY)
    grid[:, 2 * room_w] = (WALL, GREY)
    grid[room_h, :] = (WALL, GREY)
    grid[2 * room_h, :] = (WALL, GREY)
    offsets = rng.integers(1, room_w, size=12)
    colors = DOOR_COLORS[rng.integers(len(DOOR_COLORS), size=12)]
    door = 0
    for i in range(3):
        for j in range(3):
            left, top = i * room_w, j * room_h
            if i + 1 < 3:  # a door in the wall to the right of this room
                grid[top + offsets[door], left + room_w] = (DOOR_CLOSED, colors[door])
                door += 1
            if j + 1 < 3:  # a door in the wall below this room
                grid[top + room_h, left + offsets[door]] = (DOOR_CLOSED, colors[door])
                door += 1
    return grid


_BUILDERS = {1: _one_room, 2: _two_rooms, 4: _four_rooms, 6: _six_rooms, 9: _nine_rooms}


def get_layout(name: str) -> Layout:
    """The layout called ``name`` (see the module docstring); ``ValueError`` for an unknown name,
    ``TypeError`` for a non-string."""
    check_choice("layout", name, LAYOUT_NAMES)
    head, _, size = name.partition("-")
    rooms = int(head[1:])
    side = int(size.split("x")[0]) if size else LAYOUT_SIZES[rooms][0]
    return Layout(name=name, rooms=rooms, height=side, width=side)
