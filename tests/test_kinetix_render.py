"""Kinetix-NS pixels: every role colour shows at the default size and at 64 px; frames belong to the caller."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cicrl_bench.kinetix import level as lv
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.render import ROLE_COLOURS, PixelRenderer
from cicrl_bench.kinetix.simulator import Simulation
from cicrl_bench.kinetix.world import DEFAULT_IMAGE_SIZE, KinetixWorld
from cicrl_bench.resources import levels_dir

EXAMPLE_CAR = str(levels_dir() / "examples" / "example_car.json")

LEVELS = sorted((levels_dir() / "kinetix").glob("*.json"))


def colour_counts(image, level):
    """Pixels of each body's exact role colour, by body id."""
    return {b.id: int(np.all(image == ROLE_COLOURS[b.role][1 if b.fixed else 0], axis=-1).sum()) for b in level.bodies}


def test_default_pixel_size_is_at_least_kinetix_125():
    assert DEFAULT_IMAGE_SIZE >= 125
    assert KinetixWorld(split="test", levels=[EXAMPLE_CAR]).observation_space.shape == (DEFAULT_IMAGE_SIZE,) * 2 + (3,)


@pytest.mark.parametrize("size", [DEFAULT_IMAGE_SIZE, 64])
@pytest.mark.parametrize("path", LEVELS, ids=lambda p: p.stem)
def test_every_role_colour_is_visible_at_reset(path, size):
    world = KinetixWorld(split="test", levels=[str(path)], image_size=size)
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    obs = world.reset_world(world.make_dynamics({}, rng), rng)
    counts = colour_counts(obs, world.level)
    assert all(counts.values()), f"{path.stem} at {size} px: bodies without a pixel of their colour: {counts}"


def test_a_shape_thinner_than_a_pixel_keeps_its_colour_next_to_others():
    rod = [[-0.015, -0.6], [0.015, -0.6], [0.015, 0.6], [-0.015, 0.6]]  # 0.4 px wide, 2 px apart at 64 px
    data = {
        "format": lv.FORMAT,
        "version": 1,
        "name": "thin",
        "description": "thin rods side by side",
        "size": "M",
        "bodies": [
            {"id": "a", "shape": "polygon", "vertices": rod, "position": [2.0, 2.0], "role": "green", "fixed": True},
            {"id": "b", "shape": "polygon", "vertices": rod, "position": [2.15, 2.0], "role": "blue", "fixed": True},
            {"id": "c", "shape": "polygon", "vertices": rod, "position": [2.3, 2.0], "role": "red"},
            {"id": "d", "shape": "circle", "radius": 0.01, "position": [3.0, 3.0]},
        ],
    }
    level = lv.loads(json.dumps(data))
    image = PixelRenderer(Simulation(level, PhysicsProfile(level.physics)), 64).pixels()
    assert all(colour_counts(image, level).values())


def test_observations_and_frames_are_writable_arrays_the_caller_owns():
    world = KinetixWorld(split="test", levels=[EXAMPLE_CAR], image_size=64, render_size=96)
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    first = world.reset_world(world.make_dynamics({}, rng), rng)
    frame = world.render("rgb_array")
    assert first.flags.writeable and frame.flags.writeable and frame.shape == (96, 96, 3)
    kept = first.copy()
    first[:] = 0
    frame[:] = 0
    second, *_ = world.step_world(np.zeros(6, np.float32))
    assert second is not first and second.flags.writeable and np.abs(second.astype(int) - kept).sum() < 50 * 255
    assert world.render("rgb_array").any()
