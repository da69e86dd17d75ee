"""Pictures of one XLand-NS world: an RGB image (Pillow) and a text grid.

In the image every tile kind has its own glyph (ball: disc, square: small square, pyramid:
triangle, hex: hexagon, star: star, key: ring and bit, goal: framed square, doors: framed panels)
drawn in its colour; the agent is a red triangle pointing where it faces, and the cells of its
view are lightened.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

from .._checks import check_int
from . import constants as C
from .engine import view_offsets

#: RGB of every colour id.
PALETTE = np.array(
    [
        (0, 0, 0),  # empty
        (230, 50, 50),  # red
        (60, 190, 75),  # green
        (60, 110, 230),  # blue
        (150, 80, 200),  # purple
        (240, 210, 40),  # yellow
        (128, 128, 128),  # grey
        (30, 30, 30),  # black
        (245, 140, 30),  # orange
        (240, 240, 240),  # white
        (140, 90, 45),  # brown
        (245, 130, 190),  # pink
    ],
    dtype=np.uint8,
)

#: Two characters per tile kind in the text grid (the second is replaced by the colour letter).
TILE_CHARS = {
    C.EMPTY: "  ",
    C.FLOOR: " .",
    C.WALL: "##",
    C.BALL: "o",
    C.SQUARE: "s",
    C.PYRAMID: "p",
    C.GOAL: "g",
    C.KEY: "k",
    C.DOOR_LOCKED: "L",
    C.DOOR_CLOSED: "D",
    C.DOOR_OPEN: "_",
    C.HEX: "h",
    C.STAR: "*",
}
#: Cell sizes of :func:`render_rgb`, in pixels: the smallest that fits every glyph, and a bound on
#: the image (a 25x25 map is then 6,400 pixels wide).
MIN_TILE_SIZE, MAX_TILE_SIZE = 3, 256
#: One letter per colour id in the text grid.
COLOR_CHARS = "?rgbpyeKowni"
AGENT_CHARS = "^>v<"


def _polygon(cx: float, cy: float, radius: float, sides: int) -> list[tuple[float, float]]:
    angles = [2 * math.pi * k / sides for k in range(sides)]
    return [(cx + radius * math.cos(a), cy + radius * math.sin(a)) for a in angles]


def _star(cx: float, cy: float, outer: float, inner: float) -> list[tuple[float, float]]:
    points = []
    for k in range(10):
        r = outer if k % 2 == 0 else inner
        a = -math.pi / 2 + math.pi * k / 5
        points.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return points


def _draw_tile(draw: ImageDraw.ImageDraw, tile: int, color: tuple, x0: int, y0: int, s: int) -> None:
    cx, cy = x0 + s / 2, y0 + s / 2
    m = s * 0.18
    if tile == C.WALL:
        draw.rectangle([x0, y0, x0 + s - 1, y0 + s - 1], fill=color)
    elif tile == C.BALL:
        draw.ellipse([x0 + m, y0 + m, x0 + s - m, y0 + s - m], fill=color)
    elif tile == C.SQUARE:
        draw.rectangle([x0 + m * 1.3, y0 + m * 1.3, x0 + s - m * 1.3, y0 + s - m * 1.3], fill=color)
    elif tile == C.PYRAMID:
        draw.polygon([(cx, y0 + m), (x0 + s - m, y0 + s - m), (x0 + m, y0 + s - m)], fill=color)
    elif tile == C.HEX:
        draw.polygon(_polygon(cx, cy, s / 2 - m, 6), fill=color)
    elif tile == C.STAR:
        draw.polygon(_star(cx, cy, s / 2 - m * 0.7, s / 5), fill=color)
    elif tile == C.GOAL:
        draw.rectangle([x0 + 1, y0 + 1, x0 + s - 2, y0 + s - 2], fill=color, outline=(255, 255, 255))
    elif tile == C.KEY:
        r = s * 0.16
        draw.ellipse([cx - r, y0 + m, cx + r, y0 + m + 2 * r], outline=color, width=max(1, s // 12))
        draw.rectangle([cx - s * 0.04, y0 + m + 2 * r, cx + s * 0.04, y0 + s - m], fill=color)
        draw.rectangle([cx, y0 + s - m - s * 0.12, cx + s * 0.16, y0 + s - m - s * 0.04], fill=color)
    elif tile in (C.DOOR_LOCKED, C.DOOR_CLOSED):
        draw.rectangle([x0 + 1, y0 + 1, x0 + s - 2, y0 + s - 2], fill=color)
        draw.rectangle([x0 + m, y0 + m, x0 + s - m, y0 + s - m], outline=(0, 0, 0), width=max(1, s // 16))
        if tile == C.DOOR_LOCKED:
            draw.rectangle([cx - s * 0.05, cy - s * 0.12, cx + s * 0.05, cy + s * 0.12], fill=(0, 0, 0))
        else:
            draw.ellipse([x0 + s - m - s * 0.14, cy - s * 0.05, x0 + s - m - s * 0.04, cy + s * 0.05], fill=(0, 0, 0))
    elif tile == C.DOOR_OPEN:
        draw.rectangle([x0 + 1, y0 + 1, x0 + s - 2, y0 + s - 2], outline=color, width=max(1, s // 10))


def render_rgb(
    grid: np.ndarray, agent_pos: tuple[int, int], agent_dir: int, view_size: int, tile_size: int = 24
) -> np.ndarray:
    """An ``(H * tile_size, W * tile_size, 3)`` uint8 image of ``grid`` with the agent and its view
    (``tile_size`` pixels a cell, :data:`MIN_TILE_SIZE` to :data:`MAX_TILE_SIZE`)."""
    tile_size = check_int("tile_size", tile_size, minimum=MIN_TILE_SIZE, maximum=MAX_TILE_SIZE)
    height, width = grid.shape[:2]
    floor = PALETTE[grid[..., 1]].astype(np.int32)
    floor = np.where((grid[..., 0] == C.FLOOR)[..., None], floor, 0)
    view = np.zeros((height, width), dtype=bool)
    dy_off, dx_off = view_offsets(view_size)
    ys, xs = agent_pos[0] + dy_off[agent_dir], agent_pos[1] + dx_off[agent_dir]
    inside = (ys >= 0) & (ys < height) & (xs >= 0) & (xs < width)
    view[ys[inside], xs[inside]] = True
    background = np.where(view[..., None], floor + (255 - floor) * 0.25, floor).astype(np.uint8)
    image = Image.fromarray(np.kron(background, np.ones((tile_size, tile_size, 1), dtype=np.uint8)))
    draw = ImageDraw.Draw(image)
    for y in range(height):
        for x in range(width):
            tile = int(grid[y, x, 0])
            if tile not in (C.EMPTY, C.FLOOR):
                color = tuple(int(v) for v in PALETTE[grid[y, x, 1]])
                _draw_tile(draw, tile, color, x * tile_size, y * tile_size, tile_size)
    for k in range(height + 1):
        draw.line([(0, k * tile_size), (width * tile_size, k * tile_size)], fill=(60, 60, 60))
    for k in range(width + 1):
        draw.line([(k * tile_size, 0), (k * tile_size, height * tile_size)], fill=(60, 60, 60))
    ay, ax = agent_pos
    cx, cy, r = (ax + 0.5) * tile_size, (ay + 0.5) * tile_size, tile_size * 0.38
    angle = -math.pi / 2 + agent_dir * math.pi / 2  # screen angle of the facing direction
    tip = (cx + r * math.cos(angle), cy + r * math.sin(angle))
    back_l = (cx + r * math.cos(angle + 2.4), cy + r * math.sin(angle + 2.4))
    back_r = (cx + r * math.cos(angle - 2.4), cy + r * math.sin(angle - 2.4))
    draw.polygon([tip, back_l, back_r], fill=(255, 40, 40), outline=(255, 255, 255))
    return np.asarray(image, dtype=np.uint8).copy()


def render_ansi(grid: np.ndarray, agent_pos: tuple[int, int], agent_dir: int, pocket: tuple[int, int]) -> str:
    """A text grid, two characters per cell (glyph + colour letter), agent as ``A^ A> Av A<``.

    The last line names what the agent holds.
    """
    lines = []
    for y in range(grid.shape[0]):
        row = []
        for x in range(grid.shape[1]):
            if (y, x) == tuple(agent_pos):
                row.append("A" + AGENT_CHARS[agent_dir])
                continue
            tile, color = int(grid[y, x, 0]), int(grid[y, x, 1])
            chars = TILE_CHARS[tile]
            row.append(chars if len(chars) == 2 else chars + COLOR_CHARS[color])
        lines.append("".join(row))
    held = "nothing" if pocket[0] == C.EMPTY else f"{C.COLOR_NAMES[pocket[1]]} {C.TILE_NAMES[pocket[0]]}"
    lines.append(f"holding: {held}")
    return "\n".join(lines)
