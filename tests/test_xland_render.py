"""Pictures of XLand-NS worlds: image size and agent, text grid, bad arguments."""

from __future__ import annotations

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland.layouts import get_layout
from cicrl_bench.xland.render import MAX_TILE_SIZE, MIN_TILE_SIZE, PALETTE, render_ansi, render_rgb


def _grid() -> np.ndarray:
    grid = get_layout("R2").generate(np.random.default_rng(0))
    grid[2, 2] = (C.BALL, C.RED)
    return grid


@pytest.mark.parametrize("tile_size", [MIN_TILE_SIZE, 8, 24])
def test_every_tile_kind_draws_at_every_tile_size(tile_size):
    grid = np.zeros((3, C.NUM_TILES, 2), dtype=np.uint8)
    grid[..., 0] = C.FLOOR
    grid[1] = [(tile, C.BLUE) for tile in range(C.NUM_TILES)]
    for direction in range(4):
        image = render_rgb(grid, (0, direction), direction, 3, tile_size=tile_size)
        assert image.shape == (3 * tile_size, C.NUM_TILES * tile_size, 3) and image.dtype == np.uint8
        assert image.flags.writeable


def test_image_shows_the_ball_and_the_agent():
    image = render_rgb(_grid(), (4, 1), C.RIGHT, 5, tile_size=24)
    ball = image[2 * 24 : 3 * 24, 2 * 24 : 3 * 24].reshape(-1, 3)
    assert (ball == PALETTE[C.RED]).all(axis=1).sum() > 100
    agent = image[4 * 24 : 5 * 24, 24:48].reshape(-1, 3)
    assert ((agent == (255, 40, 40)).all(axis=1)).sum() > 50


def test_text_grid_marks_the_agent_and_the_pocket():
    text = render_ansi(_grid(), (4, 1), C.UP, (C.KEY, C.YELLOW))
    lines = text.splitlines()
    assert lines[4][2:4] == "A^" and lines[2][4:6] == "or" and lines[-1] == "holding: yellow key"


@pytest.mark.parametrize(
    ("tile_size", "error"), [(2, ValueError), (MAX_TILE_SIZE + 1, ValueError), (2.5, TypeError), (True, TypeError)]
)
def test_bad_tile_sizes_are_refused(tile_size, error):
    with pytest.raises(error, match="tile_size must be an int >= 3 and <= 256"):
        render_rgb(_grid(), (4, 1), C.UP, 5, tile_size=tile_size)
