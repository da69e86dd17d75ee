"""The shipped human-designed Kinetix-NS test levels: valid, solvable, not solved by idling."""

from pathlib import Path

import numpy as np
import pytest

from cicrl_bench.kinetix.controllers import replay_solution, run_policy
from cicrl_bench.kinetix.level import EPISODE_STEPS, SIZE_CAPS, load
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.render import SymbolicFeatures
from cicrl_bench.kinetix.simulator import ACTION_HIGH, ACTION_LOW, Simulation

LEVEL_DIR = Path(__file__).resolve().parents[1] / "levels" / "kinetix"
PATHS = sorted(LEVEL_DIR.glob("*.json"))
DESIGNED = PATHS
ZERO = np.zeros(ACTION_LOW.shape)


def idle(sim):
    return ZERO


def test_enough_levels_ship():
    assert len(DESIGNED) >= 7
    assert not (LEVEL_DIR / "example_car.json").exists()
    assert (LEVEL_DIR.parent / "examples" / "example_car.json").exists()


@pytest.mark.parametrize("path", PATHS, ids=lambda p: p.stem)
def test_level_loads_with_matching_name_and_size(path):
    level = load(path)
    assert level.name == path.stem
    assert level.description.strip()
    max_bodies, max_joints, max_thrusters = SIZE_CAPS[level.size]
    assert len(level.bodies) <= max_bodies
    assert len(level.joints) <= max_joints
    assert len(level.thrusters) <= max_thrusters
    assert level.solution is not None


@pytest.mark.parametrize("path", DESIGNED, ids=lambda p: p.stem)
def test_solution_succeeds_also_one_step_late(path):
    level = load(path)
    for delay in (0, 1):
        reward, success, steps = replay_solution(level, delay=delay)
        assert success and reward == 1.0, f"{path.stem}: solution delayed by {delay} ended with return {reward}"
        assert steps <= EPISODE_STEPS


@pytest.mark.parametrize("path", DESIGNED, ids=lambda p: p.stem)
def test_doing_nothing_does_not_succeed(path):
    _, success, _ = run_policy(load(path), idle)
    assert not success


@pytest.mark.parametrize("path", DESIGNED, ids=lambda p: p.stem)
def test_red_hazards_are_live(path):
    """Random play touches red in some episode of every level that has a red body."""
    level = load(path)
    if not any(b.role == "red" for b in level.bodies):
        pytest.skip("no red body")
    rng = np.random.default_rng(sum(path.stem.encode()))
    held = []

    def random_16(sim):
        if sim.steps % 16 == 0:
            held[:] = [rng.uniform(ACTION_LOW, ACTION_HIGH)]
        return held[0]

    assert any(run_policy(level, random_16)[0] == -1.0 for _ in range(20))


@pytest.mark.parametrize("path", DESIGNED, ids=lambda p: p.stem)
def test_random_actions_keep_observations_finite(path):
    level = load(path)
    rng = np.random.default_rng(sum(path.stem.encode()))
    sim = None
    for _ in range(EPISODE_STEPS):  # episodes that end early are restarted
        if sim is None or sim.done:
            sim = Simulation(level, PhysicsProfile(level.physics))
            features = SymbolicFeatures(sim)
        sim.step(rng.uniform(ACTION_LOW, ACTION_HIGH))
        assert np.all(np.isfinite(features.features()))
