"""The shipped human-designed Kinetix-NS test levels: valid, solvable, not solved by idling."""

from pathlib import Path

import numpy as np
import pytest

import cicrl_bench.kinetix.controllers  # noqa: F401  (registers the scripted solutions)
from cicrl_bench.kinetix.level import EPISODE_STEPS, SIZE_CAPS, load
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.render import SymbolicFeatures
from cicrl_bench.kinetix.simulator import ACTION_HIGH, ACTION_LOW, Simulation, solution_policy

LEVEL_DIR = Path(__file__).resolve().parents[1] / "levels" / "kinetix"
PATHS = sorted(LEVEL_DIR.glob("*.json"))
DESIGNED = [p for p in PATHS if p.stem != "example_car"]
ZERO = np.zeros(ACTION_LOW.shape)


def play(level, policy) -> tuple[float, int]:
    """Run one default-physics episode of ``level`` under ``policy``; return (last reward, steps)."""
    sim = Simulation(level, PhysicsProfile(level.physics))
    reward, done = 0.0, False
    while not done:
        reward, done, _, _ = sim.step(policy(sim))
    return reward, sim.steps


def delayed(level, delay: int):
    """The level's stored solution started ``delay`` steps late (zeros before it)."""
    sol = level.solution
    if sol.actions is not None:
        table = np.repeat(np.asarray(sol.actions, dtype=np.float64), sol.repeat, axis=0)
        return lambda sim: table[sim.steps - delay] if 0 <= sim.steps - delay < len(table) else ZERO
    inner = solution_policy(level)
    return lambda sim: ZERO if sim.steps < delay else inner(sim)


def test_enough_levels_ship():
    assert len(DESIGNED) >= 20
    assert (LEVEL_DIR / "example_car.json").exists()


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
        reward, steps = play(level, delayed(level, delay))
        assert reward == 1.0, f"{path.stem}: solution delayed by {delay} ended with reward {reward}"
        assert steps <= EPISODE_STEPS


@pytest.mark.parametrize("path", DESIGNED, ids=lambda p: p.stem)
def test_doing_nothing_does_not_succeed(path):
    reward, _ = play(load(path), lambda sim: ZERO)
    assert reward != 1.0


def test_some_levels_can_be_lost():
    """Red hazards are live: idling already loses several levels."""
    lost = [p.stem for p in DESIGNED if play(load(p), lambda sim: ZERO)[0] == -1.0]
    assert len(lost) >= 3, lost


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


def test_controller_rejects_bad_params_by_name():
    from dataclasses import replace

    level = load(LEVEL_DIR / "maze.json")
    params = dict(level.solution.params, path=[[1.0, 2.0], [0.5, 1.0]])
    bad = replace(level, solution=replace(level.solution, params=params))
    with pytest.raises(ValueError, match=r"solution\.params\.path"):
        solution_policy(bad)
    params = dict(level.solution.params, body="nobody")
    policy = solution_policy(replace(level, solution=replace(level.solution, params=params)))
    with pytest.raises(ValueError, match=r"solution\.params\.body"):
        policy(Simulation(level, PhysicsProfile(level.physics)))
