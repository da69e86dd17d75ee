"""Feasibility rules: the level format's ``feasibility`` field and the physical meaning of each quantity."""

import copy
import json
import math
import re

import numpy as np
import pytest

from cicrl_bench.kinetix import level as lv
from cicrl_bench.kinetix.feasibility import body_inertia, feasible, quantity, violations
from cicrl_bench.kinetix.physics import GlobalPhysics, PhysicsProfile, sample_profile
from cicrl_bench.kinetix.quantities import BODY_QUANTITIES, GLOBAL_QUANTITIES, QUANTITIES, Rule
from cicrl_bench.kinetix.simulator import Simulation
from cicrl_bench.resources import levels_dir

LEVELS = sorted((levels_dir() / "kinetix").glob("*.json"))
BOX = [[-0.2, -0.1], [0.2, -0.1], [0.2, 0.1], [-0.2, 0.1]]


def rocket(thruster_angle=math.pi / 2, power=1.0, density=1.0):
    """A free box resting on the floor with one thruster, a goal far above it."""
    return {
        "format": "cicrl-kinetix-level",
        "version": 1,
        "name": "probe",
        "description": "probe",
        "size": "M",
        "bodies": [
            {
                "id": "box",
                "shape": "polygon",
                "vertices": BOX,
                "position": [2.5, 0.5],
                "density": density,
                "role": "green",
            },
            {"id": "goal", "shape": "circle", "radius": 0.1, "position": [0.3, 4.8], "fixed": True, "role": "blue"},
        ],
        "thrusters": [{"body": "box", "position": [0, 0], "slot": 0, "angle": thruster_angle, "power": power}],
    }


def arm():
    """A horizontal arm on a motorised hinge at a fixed post."""
    return {
        "format": "cicrl-kinetix-level",
        "version": 1,
        "name": "arm",
        "description": "arm",
        "size": "M",
        "bodies": [
            {"id": "post", "shape": "circle", "radius": 0.05, "position": [1.0, 3.0], "fixed": True},
            {"id": "arm", "shape": "polygon", "vertices": [[0, -0.05], [1.2, -0.05], [1.2, 0.05], [0, 0.05]],
             "position": [1.0, 3.0], "role": "green"},
            {"id": "goal", "shape": "circle", "radius": 0.1, "position": [4.8, 0.6], "fixed": True, "role": "blue"},
        ],
        "joints": [{"type": "revolute", "a": "post", "b": "arm", "anchor": [1.0, 3.0], "motor": {"slot": 0}}],
    }  # fmt: skip


def profile(**globals_):
    return PhysicsProfile(GlobalPhysics(**globals_))


@pytest.mark.parametrize("path", LEVELS, ids=[p.stem for p in LEVELS])
def test_masses_moments_and_centres_match_pymunk(path):
    level = lv.load(path)
    prof = sample_profile(np.random.default_rng(len(path.stem)))
    sim = Simulation(level, prof)
    densities, _, _ = prof.objects([b.density for b in level.bodies], [1.0] * len(level.bodies), [0.0] * 12)
    for spec, body, density in zip(level.bodies, sim.bodies, densities):
        if spec.fixed:
            continue
        mass, moment, centre = body_inertia(spec, float(density))
        assert mass == pytest.approx(body.mass, rel=1e-12)
        assert moment == pytest.approx(body.moment, rel=1e-12)
        assert np.allclose(centre, tuple(body.local_to_world(body.center_of_gravity)), atol=1e-12)


def height_after(level, prof, action, steps=30):
    sim = Simulation(level, prof)
    for _ in range(steps):
        sim.step(np.asarray(action, dtype=np.float64))
    return sim.bodies[0].position.y


@pytest.mark.parametrize("density", [0.5, 2.0])
def test_thrust_to_weight_says_whether_the_body_lifts_off(density):
    level = lv.loads(json.dumps(rocket(density=density)))
    full = [0, 0, 0, 0, 1, 0]
    for gravity in (5.0, 9.0, 11.0, 15.0):
        prof = profile(gravity=gravity, thruster_power=10.0)
        ratio = quantity(level, prof, "thrust_to_weight", "box")
        assert ratio == pytest.approx(10.0 / gravity)  # thrust follows the level's density, so does weight here
        rise = height_after(level, prof, full) - 0.5
        assert (rise > 0.05) == (ratio > 1.0), (gravity, ratio, rise)
    # a denser profile (the density factor) weighs the body down with the same thrust
    dense = PhysicsProfile(GlobalPhysics(gravity=8.0, thruster_power=10.0), density_scale=1.5)
    assert quantity(level, dense, "thrust_to_weight", "box") == pytest.approx(10.0 / 8.0 / 1.5)
    assert height_after(level, dense, full) - 0.5 < 0.01


def test_thrust_to_weight_counts_only_the_upward_part():
    level = lv.loads(json.dumps(rocket(thruster_angle=math.pi / 6, power=2.0)))
    prof = profile(gravity=10.0, thruster_power=10.0)
    assert quantity(level, prof, "thrust_to_weight", "box") == pytest.approx(2.0 * math.sin(math.pi / 6))
    down = lv.loads(json.dumps(rocket(thruster_angle=-math.pi / 2)))
    assert quantity(down, prof, "thrust_to_weight", "box") == 0.0
    assert quantity(level, profile(gravity=0.0), "thrust_to_weight", "box") == math.inf


def test_push_to_friction_says_whether_the_body_slides():
    level = lv.loads(json.dumps(rocket(thruster_angle=0.0)))
    for base in (0.2, 0.5, 1.0, 2.0):
        prof = profile(gravity=10.0, thruster_power=10.0, base_friction=base)
        ratio = quantity(level, prof, "push_to_friction", "box")
        assert ratio == pytest.approx(1.0 / (base * math.sqrt(2.0)))
        sim = Simulation(level, prof)
        for _ in range(30):
            sim.step(np.array([0, 0, 0, 0, 1.0, 0]))
        moved = sim.bodies[0].position.x - 2.5
        assert (moved > 0.02) == (ratio > 1.0), (base, ratio, moved)


def test_motor_to_load_says_whether_the_motor_can_raise_the_arm():
    level = lv.loads(json.dumps(arm()))
    for motor_power in (20.0, 60.0, 200.0, 900.0):
        prof = profile(gravity=10.0, motor_power=motor_power, motor_speed=3.0)
        ratio = quantity(level, prof, "motor_to_load", "arm")
        sim = Simulation(level, prof)
        for _ in range(20):
            sim.step(np.array([1.0, 0, 0, 0, 0, 0]))
        raised = sim.bodies[1].angle > 0.05
        assert raised == (ratio > 1.0), (motor_power, ratio, sim.bodies[1].angle)
    assert quantity(level, profile(motor_speed=4.0), "joint_speed", "arm") == 4.0


def test_global_and_per_object_quantities_read_the_profile():
    level = lv.loads(json.dumps(rocket()))
    prof = sample_profile(np.random.default_rng(3))
    for name in GLOBAL_QUANTITIES[:6]:
        assert quantity(level, prof, name) == getattr(prof.globals, name)
    assert (
        quantity(level, prof, "boundary_friction"),
        quantity(level, prof, "boundary_restitution"),
    ) == prof.boundary()
    dens, fric, rest = prof.objects([1.0, 1.0], [1.0, 1.0], [0.0, 0.0])
    assert quantity(level, prof, "density", "box") == dens[0]
    assert quantity(level, prof, "friction", "box") == fric[0]
    assert quantity(level, prof, "restitution", "box") == rest[0]
    expected = prof.globals.base_friction * math.hypot(fric[0], prof.boundary()[0])
    assert quantity(level, prof, "contact_friction", "box") == pytest.approx(expected)
    with pytest.raises(ValueError, match="name must be one of"):
        quantity(level, prof, "wind")


def with_rules(data, rules):
    data = copy.deepcopy(data)
    data["feasibility"] = rules
    return data


def test_rules_load_round_trip_and_filter_profiles(tmp_path):
    rules = [
        {"quantity": "thrust_to_weight", "body": "box", "min": 1.2, "reason": "the box must lift off"},
        {"quantity": "gravity", "min": 2.0, "max": 18.0, "reason": "it must fall back"},
    ]
    data = with_rules(rocket(), rules)
    data["category"] = "thruster"
    level = lv.loads(json.dumps(data))
    assert level.category == "thruster"
    assert level.feasibility == (
        Rule("thrust_to_weight", "box", 1.2, None, "the box must lift off"),
        Rule("gravity", None, 2.0, 18.0, "it must fall back"),
    )
    lv.save(level, tmp_path / "probe.json")
    assert lv.load(tmp_path / "probe.json") == level
    assert feasible(level, profile(gravity=5.0, thruster_power=10.0))
    assert violations(level, profile(gravity=9.0, thruster_power=10.0)) == ["thrust_to_weight(box) >= 1.2: got 1.111"]
    assert violations(level, profile(gravity=19.0, thruster_power=40.0)) == ["2 <= gravity <= 18: got 19"]


@pytest.mark.parametrize(
    ("rule", "message"),
    [
        ({"quantity": "wind", "min": 1, "reason": "r"}, "feasibility[0].quantity: must be one of"),
        ({"quantity": "gravity", "reason": "r"}, "feasibility[0]: needs at least one of 'min' and 'max'"),
        ({"quantity": "gravity", "min": 2, "max": 1, "reason": "r"}, "feasibility[0].max: must be >= min 2"),
        ({"quantity": "gravity", "min": 1}, "feasibility[0].reason: missing required field"),
        ({"quantity": "gravity", "min": 1, "reason": " "}, "feasibility[0].reason: must be one non-empty line"),
        ({"quantity": "gravity", "min": 1, "reason": "r", "body": "box"}, "feasibility[0].body: not allowed"),
        ({"quantity": "density", "min": 1, "reason": "r"}, "feasibility[0].body: missing required field"),
        ({"quantity": "density", "body": "nope", "min": 1, "reason": "r"}, "feasibility[0].body: no body with id"),
        (
            {"quantity": "motor_to_load", "body": "box", "min": 1, "reason": "r"},
            "feasibility[0].body: motor_to_load needs the b of exactly one",
        ),
        ({"quantity": "gravity", "min": "1", "reason": "r"}, "feasibility[0].min: must be a number"),
        ({"quantity": "gravity", "min": 1, "reason": "r", "why": 1}, "feasibility[0].why: unknown key"),
    ],
)
def test_bad_rules_are_level_errors_naming_the_field(rule, message):
    with pytest.raises(lv.LevelError, match=re.escape(f"probe.json: {message}")):
        lv.loads(json.dumps(with_rules(rocket(), [rule])), source="probe.json")


def test_bad_category_is_a_level_error():
    data = rocket()
    data["category"] = "Not A Category"
    with pytest.raises(lv.LevelError, match=r"probe.json: category: must match \[a-z_\]\+"):
        lv.loads(json.dumps(data), source="probe.json")


def test_every_quantity_is_either_global_or_per_body():
    assert set(QUANTITIES) == set(GLOBAL_QUANTITIES) | set(BODY_QUANTITIES)
    assert not set(GLOBAL_QUANTITIES) & set(BODY_QUANTITIES)
