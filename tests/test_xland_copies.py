"""Copies of XLand-NS worlds (copy, deepcopy, pickle) are independent and step bit for bit like the original."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from cicrl_bench.xland import engine
from cicrl_bench.xland.generator import sample_ruleset
from cicrl_bench.xland.layouts import get_layout
from cicrl_bench.xland.ruleset import Ruleset
from cicrl_bench.xland.scalar import ScalarWorld
from cicrl_bench.xland.world import XLandWorld

COPIES = {
    "deepcopy": copy.deepcopy,
    "copy": copy.copy,
    "pickle": lambda obj: pickle.loads(pickle.dumps(obj)),
}
# forward, pick up and put down get extra weight: they are what rules and goals react to
ACTION_P = np.array([3, 1, 1, 2, 2, 1], dtype=float) / 10


def _scalar_world(preset: str, layout: str, rng: np.random.Generator) -> tuple[ScalarWorld, Ruleset]:
    ruleset = sample_ruleset(rng, preset)
    grid, keys, direction = engine.draw_episode(get_layout(layout), rng)
    state = engine.reset(grid[None], *engine.stack_rulesets([ruleset]), keys[None], np.array([direction]))
    world = ScalarWorld(grid.shape[0], grid.shape[1], 5, 60)
    world.load(state)
    return world, ruleset


def _snapshot(world: ScalarWorld) -> tuple:
    return (
        world.grid.tobytes(),
        world.observe().tobytes(),
        world.agent_position,
        world.agent_direction,
        world.pocket,
        world.step_count,
    )


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize(("preset", "layout"), [("trivial", "R1"), ("medium", "R4"), ("high", "R9")])
def test_scalar_world_copies_step_like_the_original(how, preset, layout):
    rng = np.random.default_rng(7)
    world, _ = _scalar_world(preset, layout, rng)
    for t in range(600):
        if t % 50 == 13:  # copy at many points of the episode, then act on both alike
            twin = COPIES[how](world)
            assert not np.shares_memory(twin.grid, world.grid)
            assert _snapshot(twin) == _snapshot(world)
            actions = rng.choice(6, size=40, p=ACTION_P).tolist()
            for action in actions:
                assert twin.step(action) == world.step(action)
                assert _snapshot(twin) == _snapshot(world)
        if world.step(int(rng.choice(6, p=ACTION_P)))[1]:
            world, _ = _scalar_world(preset, layout, rng)


def test_stepping_a_copy_leaves_the_original_alone():
    world, _ = _scalar_world("small", "R1", np.random.default_rng(3))
    before = _snapshot(world)
    for how in COPIES.values():
        twin = how(world)
        for action in (0, 1, 0, 3, 2, 0, 4, 5) * 20:
            twin.step(action)
        assert _snapshot(world) == before
    assert twin.step_count == world.step_count + 160


def test_a_copy_of_an_unloaded_world_loads_and_steps_like_a_new_one():
    rng = np.random.default_rng(4)
    ruleset = sample_ruleset(rng, "small")
    grid, keys, direction = engine.draw_episode(get_layout("R1"), rng)
    state = engine.reset(grid[None], *engine.stack_rulesets([ruleset]), keys[None], np.array([direction]))
    blank = copy.deepcopy(ScalarWorld(9, 9, 5, 30))
    with pytest.raises(RuntimeError, match="load"):
        blank.step(0)
    fresh = ScalarWorld(9, 9, 5, 30)
    blank.load(state)
    fresh.load(state)
    for action in rng.choice(6, size=200, p=ACTION_P).tolist():
        assert blank.step(action) == fresh.step(action)
        assert _snapshot(blank) == _snapshot(fresh)


def _play(world: XLandWorld, ruleset: Ruleset, rng: np.random.Generator, actions: list[int]) -> list:
    """Step ``actions`` (new episodes drawn from ``rng`` at every end); everything observable."""
    out = []
    for action in actions:
        obs, reward, done, success, _ = world.step_world(action)
        out.append((obs.tobytes(), reward, done, success, world.grid.tobytes(), world.pocket, world.agent_position))
        if done:
            out.append(world.reset_world(ruleset, rng).tobytes())
    return out


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])  # a shallow copy of a world shares its engine
def test_xland_world_copies_step_like_the_original(how):
    world = XLandWorld(preset="medium", layout="R4", max_steps=40)
    rng = np.random.default_rng(7)
    world.begin_lifetime(rng)
    ruleset = world.make_dynamics({}, rng)
    world.reset_world(ruleset, rng)
    action_rng = np.random.default_rng(8)
    for _ in range(12):
        _play(world, ruleset, rng, action_rng.choice(6, size=int(action_rng.integers(1, 90)), p=ACTION_P).tolist())
        twin, twin_rng = COPIES[how](world), copy.deepcopy(rng)
        twin_ruleset = twin.ruleset
        assert twin_ruleset == ruleset
        actions = action_rng.choice(6, size=150, p=ACTION_P).tolist()
        assert _play(twin, twin_ruleset, twin_rng, actions) == _play(world, ruleset, rng, actions)


def test_rulesets_survive_copies_with_read_only_arrays():
    ruleset = sample_ruleset(np.random.default_rng(1), "high")
    ruleset.rules_array  # noqa: B018  (fills the cache that a copy must not carry over writable)
    for how in COPIES.values():
        twin = how(ruleset)
        assert twin == ruleset and twin.uid == ruleset.uid and twin.depth == ruleset.depth
        for array in (twin.goal_array, twin.rules_array, twin.init_tiles_array):
            assert not array.flags.writeable
        assert np.array_equal(twin.rules_array, ruleset.rules_array)
