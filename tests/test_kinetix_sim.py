"""The Kinetix-NS simulator and physics parameters: task rewards, controls, blow-ups, sampling, drift."""

import json
import math

import numpy as np
import pytest

from cicrl_bench.kinetix import level as lv
from cicrl_bench.kinetix import physics as ph
from cicrl_bench.kinetix.controllers import replay_solution
from cicrl_bench.kinetix.generator import interpenetrating_pairs
from cicrl_bench.kinetix.simulator import Simulation
from cicrl_bench.resources import levels_dir

ZERO = np.zeros(6)
BOX = [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]]


def make_level(bodies, joints=(), thrusters=(), size="L"):
    data = {
        "format": lv.FORMAT,
        "version": 1,
        "name": "t",
        "description": "test",
        "size": size,
        "bodies": list(bodies),
        "joints": list(joints),
        "thrusters": list(thrusters),
    }
    return lv.loads(json.dumps(data), source="test")


def sim_of(level, **kw):
    return Simulation(level, ph.PhysicsProfile(level.physics), **kw)


def run(sim, action=ZERO):
    while True:
        reward, done, success, extra = sim.step(action)
        if done:
            return reward, success, extra


def drop_onto(role):
    """A green ball above a fixed block of ``role``, plus a blue body far away."""
    bodies = [
        {"id": "ball", "shape": "circle", "radius": 0.2, "position": [2.5, 2.0], "role": "green"},
        {"id": "block", "shape": "polygon", "vertices": BOX, "position": [2.5, 0.7], "fixed": True, "role": role},
    ]
    if role != "blue":
        bodies.append(
            {"id": "far", "shape": "circle", "radius": 0.2, "position": [4.5, 4.5], "fixed": True, "role": "blue"}
        )
    return make_level(bodies)


def test_green_touching_blue_gives_plus_one_and_ends():
    sim = sim_of(drop_onto("blue"))
    reward, success, extra = run(sim)
    assert (reward, success, extra) == (1.0, True, {})
    assert sim.steps < 60 and sim.done
    with pytest.raises(RuntimeError):
        sim.step(ZERO)


def test_green_touching_red_gives_minus_one_and_ends():
    sim = sim_of(drop_onto("red"))
    assert run(sim) == (-1.0, False, {})
    assert sim.steps < 60


def test_step_limit_ends_with_zero_reward():
    sim = sim_of(drop_onto("neutral"), max_steps=30)
    assert run(sim) == (0.0, False, {})
    assert sim.steps == 30


def test_dense_reward_is_scaled_distance_decrease():
    sim = sim_of(drop_onto("blue"), dense_reward=0.2)
    d0 = sim.distance()
    first = sim.step(ZERO)[0]
    assert first == 0.0  # no shaping on an episode's first step
    d1 = sim.distance()
    second = sim.step(ZERO)[0]
    assert second == pytest.approx(0.2 * (d1 - sim.distance()))
    assert d1 < d0 and second > 0


def test_blow_up_ends_with_flag_and_zero_reward():
    for bad in ((1e6, 0.0), (float("nan"), 0.0)):
        sim = sim_of(drop_onto("blue"), dense_reward=0.2)
        sim.step(ZERO)
        sim.bodies[0].velocity = bad
        assert sim.step(ZERO) == (0.0, True, False, {"nonfinite": True})


def test_actions_are_validated():
    sim = sim_of(drop_onto("blue"))
    for bad in (np.zeros(5), [2, 0, 0, 0, 0, 0], [0, 0, 0, 0, -0.1, 0], [np.nan] * 6):
        with pytest.raises(ValueError, match="action"):
            sim.step(bad)


def test_motors_drive_the_car_and_the_stored_solution_works():
    level = lv.load(levels_dir() / "examples" / "example_car.json")
    forward, backward = sim_of(level), sim_of(level)
    for _ in range(30):
        forward.step([1, 0, 0, 0, 0, 0])
        backward.step([-1, 0, 0, 0, 0, 0])
    assert forward.bodies[0].position.x > 1.6 and backward.bodies[0].position.x < 0.9
    assert replay_solution(level)[:2] == (1.0, True)


@pytest.mark.parametrize("path", sorted((levels_dir() / "kinetix").glob("*.json")), ids=lambda p: p.stem)
def test_shipped_solutions_solve_their_levels(path):
    level = lv.load(path)
    if level.solution is None:
        pytest.skip("no stored solution")
    total, success, _ = replay_solution(level)
    assert success and total == 1.0


def test_thruster_lifts_its_body_and_scales_with_power():
    def rise(power):
        level = make_level(
            [
                {"id": "rocket", "shape": "polygon", "vertices": BOX, "position": [2.5, 1.0], "role": "green"},
                {"id": "goal", "shape": "circle", "radius": 0.2, "position": [0.5, 4.5], "fixed": True, "role": "blue"},
            ],
            thrusters=[{"body": "rocket", "position": [0, 0], "angle": math.pi / 2, "slot": 1, "power": power}],
        )
        sim = sim_of(level)
        for _ in range(20):
            sim.step([0, 0, 0, 0, 0, 1])
        return sim.bodies[0].position.y - 1.0

    assert rise(2.0) > 0.3 > rise(0.5)


def test_jointed_bodies_do_not_collide():
    overlapping = [
        {"id": "a", "shape": "polygon", "vertices": BOX, "position": [2.0, 2.0], "role": "green"},
        {"id": "b", "shape": "polygon", "vertices": BOX, "position": [2.3, 2.0]},
        {"id": "c", "shape": "circle", "radius": 0.3, "position": [2.6, 2.0]},
        {"id": "goal", "shape": "circle", "radius": 0.2, "position": [4.5, 4.5], "fixed": True, "role": "blue"},
    ]
    free = sim_of(make_level(overlapping))
    assert interpenetrating_pairs(free) == [(0, 1), (1, 2)]
    joints = [
        {"type": "revolute", "a": "a", "b": "b", "anchor": [2.15, 2.0]},
        {"type": "fixed", "a": "b", "b": "c", "anchor": [2.45, 2.0]},
    ]
    jointed = sim_of(make_level(overlapping, joints))
    assert interpenetrating_pairs(jointed) == []  # a and c are joined through b: no pair collides
    for _ in range(10):
        jointed.step(ZERO)
    a, c = jointed.bodies[0].position, jointed.bodies[2].position
    assert abs((c - a).length - 0.6) < 0.05  # no contact pushed them apart


def test_sampled_profiles_stay_inside_table4_and_reach_the_simulation():
    """Table 4 through the path training takes: ``KinetixWorld.make_dynamics`` → ``PhysicsProfile`` → pymunk."""
    from cicrl_bench.kinetix.world import KinetixWorld

    world = KinetixWorld(split="train", size="S", obs_mode="symbolic")
    rng = np.random.default_rng(0)
    profiles = [world.make_dynamics({}, rng) for _ in range(2000)]
    g = {
        k: np.array([getattr(p.globals, k) for p in profiles])
        for k in ("gravity", "thruster_power", "motor_power", "joint_stiffness", "base_friction", "motor_speed")
    }
    ranges = {k: (a * s, b * s) for k, (_, a, b, s) in ph.TABLE4.items()}
    for name in ("gravity", "thruster_power", "motor_power", "joint_stiffness", "base_friction"):
        lo, hi = ranges[name]
        assert lo <= g[name].min() and g[name].max() <= hi
        assert g[name].max() - g[name].min() > 0.9 * (hi - lo)  # the whole range is used
    assert ph.MOTOR_SPEED_RANGE[0] <= g["motor_speed"].min() and g["motor_speed"].max() <= ph.MOTOR_SPEED_RANGE[1]
    # log-uniform: the median is the geometric mean of the range
    assert np.median(g["thruster_power"]) == pytest.approx(10 * math.sqrt(0.2 * 5.0), rel=0.1)
    objects = np.array([np.stack(p.objects([1.0] * 4, [0.5] * 4, [0.0] * 4), axis=1) for p in profiles])
    boundary = np.array([p.boundary() for p in profiles])
    for k, name in enumerate(("density", "friction", "restitution")):
        v = objects[:, :, k].ravel()
        assert ranges[name][0] <= v.min() and v.max() <= ranges[name][1]
        assert v.max() - v.min() > 0.9 * (ranges[name][1] - ranges[name][0])
    for k, name in ((0, "friction"), (1, "restitution")):
        assert ranges[name][0] <= boundary[:, k].min() and boundary[:, k].max() <= ranges[name][1]
    # the drawn values are the ones the simulation's shapes carry
    level = drop_onto("neutral")
    profile = profiles[0]
    sim = Simulation(level, profile)
    density, friction, restitution = profile.objects([1.0] * 3, [1.0] * 3, [0.0] * 3)
    base = profile.globals.base_friction
    for i, shape in enumerate(sim.shapes):
        assert shape.density == pytest.approx(density[i])
        assert shape.friction == pytest.approx(base * friction[i]) and shape.elasticity == restitution[i]
    floor = [s for s in sim.space.shapes if s.body is sim.space.static_body]
    assert floor and all(s.friction == pytest.approx(base * profile.boundary()[0]) for s in floor)
    assert all(s.elasticity == profile.boundary()[1] for s in floor)
    assert sim.space.gravity == (0.0, -profile.globals.gravity)


def test_profile_objects_depend_only_on_seed_and_index():
    profile = ph.sample_profile(np.random.default_rng(1))
    d5, f5, r5 = profile.objects([1.0] * 5, [1.0] * 5, [0.0] * 5)
    d3, f3, r3 = profile.objects([2.0] * 3, [0.5] * 3, [0.3] * 3)
    assert np.array_equal(f5[:3], f3) and np.array_equal(r5[:3], r3) and np.allclose(2 * d5[:3], d3)
    assert len(set(f5.tolist())) == 5


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.5, 1.0])
def test_drift_is_linear_between_start_and_end(alpha):
    p = ph.drift_physics(alpha)
    g = p.globals
    got = {
        "gravity": g.gravity,
        "friction": g.base_friction,
        "motor_power": g.motor_power,
        "restitution": p.restitution,
        "joint_stiffness": g.joint_stiffness,
        "motor_speed": g.motor_speed,
        "thruster_power": g.thruster_power,
    }
    assert set(got) == set(ph.DRIFT_PARAMETERS)
    for k, v in got.items():
        assert v == pytest.approx(ph.DRIFT_START[k] + alpha * (ph.DRIFT_END[k] - ph.DRIFT_START[k]))
    assert ph.DRIFT_START["friction"] == 0.3 and ph.DRIFT_END["friction"] == 1.5
    _, fr, rest = p.objects([1.0], [0.7], [0.9])
    assert fr[0] == 0.7 and rest[0] == p.restitution
    assert p.boundary() == (ph.BOUNDARY_FRICTION, p.restitution)  # the floor and walls bounce too
    with pytest.raises(ValueError, match="alpha"):
        ph.drift_physics(1.5)


def test_physics_changes_the_motion():
    level = drop_onto("neutral")
    low = Simulation(level, ph.PhysicsProfile(ph.GlobalPhysics(gravity=2.0)))
    high = Simulation(level, ph.PhysicsProfile(ph.GlobalPhysics(gravity=18.0)))
    for _ in range(10):
        low.step(ZERO)
        high.step(ZERO)
    assert high.bodies[0].position.y < low.bodies[0].position.y - 0.2


def test_symbolic_space_covers_a_pivot_far_from_its_body_at_the_position_bound():
    from cicrl_bench.kinetix.render import BODY_FEATURES, MAX_BODIES, SymbolicFeatures, symbolic_space
    from cicrl_bench.kinetix.simulator import POSITION_BOUNDS

    small = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
    data = {
        "format": lv.FORMAT,
        "version": 1,
        "name": "t",
        "description": "test",
        "size": "S",
        "walls": [],
        "bodies": [
            {"id": "a", "shape": "polygon", "vertices": small, "position": [5, 5], "role": "green"},
            {"id": "b", "shape": "polygon", "vertices": small, "position": [4.8, 4.8]},
            {"id": "goal", "shape": "circle", "radius": 0.2, "position": [2.5, 2.5], "fixed": True, "role": "blue"},
        ],
        "joints": [{"type": "revolute", "a": "a", "b": "b", "anchor": [-1, -1]}],
    }  # 6√2 m from a
    level = lv.loads(json.dumps(data), source="test")
    sim = Simulation(level, ph.PhysicsProfile(ph.GlobalPhysics(gravity=0.0)))
    features = SymbolicFeatures(sim)
    # carry the jointed pair, rigidly, to the lower position bound with the pivot pointing further out
    a, b = sim.bodies[0], sim.bodies[1]
    turn = -math.pi / 4
    origin = (POSITION_BOUNDS[0] + 0.5, 2.5)
    for body in (a, b):
        dx, dy = body.position.x - 5.0, body.position.y - 5.0
        body.position = (
            origin[0] + dx * math.cos(turn) - dy * math.sin(turn),
            origin[1] + dx * math.sin(turn) + dy * math.cos(turn),
        )
        body.angle += turn
    _reward, done, _success, extra = sim.step(ZERO)
    assert extra == {} and not done
    obs = features.features()
    assert obs[MAX_BODIES * BODY_FEATURES + 1] < POSITION_BOUNDS[0] - 5 * math.sqrt(2)  # the pivot
    assert symbolic_space().contains(obs)


@pytest.mark.parametrize(
    "action, error",
    [
        ("abcdef", TypeError),
        (["0"] * 6, TypeError),
        (np.array([0.5 + 1j] + [0] * 5), TypeError),
        ({"motor": 1}, TypeError),
        ([[0, 0], [0]], TypeError),
        (np.zeros(6, dtype=bool), TypeError),
        (None, TypeError),
        (np.zeros(7), ValueError),
        ([0, 0, 0, 0, 0, 2], ValueError),
    ],
    ids=["string", "strings", "complex", "dict", "ragged", "bool", "none", "shape", "range"],
)
def test_step_rejects_non_numeric_actions_naming_the_action(action, error):
    sim = sim_of(drop_onto("blue"))
    with pytest.raises(error, match=r"^action "):
        sim.step(action)
    assert sim.steps == 0 and sim.actions == []


def test_an_unvalidated_level_with_impossible_masses_is_refused_before_pymunk_sees_it():
    from dataclasses import replace

    level = lv.load(levels_dir() / "examples" / "example_car.json")
    tiny = (level.bodies[0], replace(level.bodies[1], radius=1e-300), *level.bodies[2:])
    with pytest.raises(lv.LevelError, match=r"bodies\[1\] \('wheel_back'\): mass 0\.0"):
        Simulation(replace(level, bodies=tiny), ph.PhysicsProfile(level.physics))
    dense = tuple(replace(b, density=1e308) if not b.fixed else b for b in level.bodies)
    with pytest.raises(lv.LevelError, match=r"motor of joint 'chassis'-'wheel_back': torque inf is not finite"):
        Simulation(replace(level, bodies=dense), ph.PhysicsProfile(level.physics))
    thrust = lv.load(levels_dir() / "kinetix" / "thrust_over.json")
    bodies = tuple(replace(b, density=1e308) if not b.fixed else b for b in thrust.bodies)
    with pytest.raises(lv.LevelError, match="is not finite"):
        Simulation(replace(thrust, bodies=bodies), ph.PhysicsProfile(thrust.physics))


def test_a_starting_state_outside_the_bounds_is_refused():
    from dataclasses import replace

    level = drop_onto("blue")
    far = replace(level, bodies=(replace(level.bodies[0], position=(1e6, 2.0)), *level.bodies[1:]))
    with pytest.raises(lv.LevelError, match="starting state"):
        Simulation(far, ph.PhysicsProfile(level.physics))


def test_time_step_solver_iterations_and_episode_length_are_the_references():
    """Jax2D's ``sim_state.py``: ``SimParams.dt = 1 / 60``, ``StaticSimParams.num_solver_iterations = 10``;
    Kinetix's ``EnvParams.max_timesteps = 256``."""
    from cicrl_bench.kinetix import simulator
    from cicrl_bench.kinetix.constants import DT, EPISODE_STEPS

    assert DT == 1 / 60 and EPISODE_STEPS == 256
    assert simulator.SOLVER_ITERATIONS == 10
    level = lv.load(levels_dir() / "examples" / "example_car.json")
    assert Simulation(level, ph.PhysicsProfile(level.physics)).space.iterations == 10
