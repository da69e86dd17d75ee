"""Every Table 4 row acts: moving one parameter from one end of its range to the other changes a
trajectory on a level built for that row; contacts combine friction and restitution as Jax2D does."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from cicrl_bench.kinetix import level as lv
from cicrl_bench.kinetix import physics as ph
from cicrl_bench.kinetix.simulator import Simulation

ZERO = np.zeros(6)
UP_THRUST = np.array([0, 0, 0, 0, 1, 0], dtype=float)
MOTOR_CCW = np.array([1, 0, 0, 0, 0, 0], dtype=float)
GOAL = {"id": "goal", "shape": "circle", "radius": 0.1, "position": [4.8, 4.8], "fixed": True, "role": "blue"}
RAMP_ANGLE = math.radians(25)  # tan 25° ≈ 0.47: the crate slides when μ is below that


def box(hx, hy):
    return [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]


def make_level(bodies, joints=(), thrusters=()):
    data = {
        "format": lv.FORMAT,
        "version": 1,
        "name": "row",
        "description": "a level built to show one physics parameter",
        "size": "L",
        "bodies": [*bodies, GOAL],
        "joints": list(joints),
        "thrusters": list(thrusters),
    }
    return lv.loads(json.dumps(data), source="row")


def profile(**values):
    """Nominal physics with some global parameters or uniform per-object values replaced."""
    names = set(ph.GlobalPhysics.__dataclass_fields__)
    g = replace(ph.GlobalPhysics(), **{k: v for k, v in values.items() if k in names})
    return ph.PhysicsProfile(g, **{k: v for k, v in values.items() if k not in names})


def trajectory(level, prof, action, steps, probe):
    sim = Simulation(level, prof)
    out = []
    for _ in range(steps):
        _, done, _, extra = sim.step(action)
        assert not done and not extra
        out.append(probe(sim))
    return np.array(out, dtype=float)


def ends(name):
    """The two ends of a Table 4 row's range (motor speed: its drawing range)."""
    if name == "motor_speed":
        return ph.MOTOR_SPEED_RANGE
    _, a, b, scale = ph.TABLE4[name]
    return a * scale, b * scale


BALL = {"id": "ball", "shape": "circle", "radius": 0.2, "position": [2.5, 3.0], "role": "green"}
ROCKET = make_level(
    [{"id": "rocket", "shape": "polygon", "vertices": box(0.2, 0.2), "position": [2.5, 1.0], "role": "green"}],
    thrusters=[{"body": "rocket", "position": [0, 0], "angle": math.pi / 2, "slot": 0}],
)
# a light arm on a fixed post carrying a heavy bob: a weak motor cannot lift it
POST = {"id": "post", "shape": "polygon", "vertices": box(0.1, 0.1), "position": [1.0, 2.0], "fixed": True}
ARM = {"id": "arm", "shape": "polygon", "vertices": [[0, -0.05], [1.5, -0.05], [1.5, 0.05], [0, 0.05]]}
LIFT = make_level(
    [
        POST,
        {**ARM, "position": [1.0, 2.0], "density": 0.5, "role": "green"},
        {"id": "bob", "shape": "circle", "radius": 0.2, "position": [2.5, 2.0], "density": 10.0},
    ],
    [
        {"type": "revolute", "a": "post", "b": "arm", "anchor": [1.0, 2.0], "motor": {"slot": 0}},
        {"type": "fixed", "a": "arm", "b": "bob", "anchor": [2.5, 2.0]},
    ],
)
SPIN = make_level(
    [POST, {**ARM, "position": [1.0, 2.0], "role": "green"}],
    [{"type": "revolute", "a": "post", "b": "arm", "anchor": [1.0, 2.0], "motor": {"slot": 0}}],
)
# a heavy bob on a light hinged link, released level: soft joints stretch under the swing
PENDULUM = make_level(
    [
        {"id": "post", "shape": "polygon", "vertices": box(0.05, 0.05), "position": [1.0, 3.0], "fixed": True},
        {"id": "link", "shape": "polygon", "vertices": [[0, -0.03], [1.5, -0.03], [1.5, 0.03], [0, 0.03]],
         "position": [1.0, 3.0], "density": 0.1},
        {"id": "bob", "shape": "circle", "radius": 0.25, "position": [2.5, 3.0], "density": 20.0, "role": "green"},
    ],
    [
        {"type": "revolute", "a": "post", "b": "link", "anchor": [1.0, 3.0]},
        {"type": "fixed", "a": "link", "b": "bob", "anchor": [2.5, 3.0]},
    ],
)  # fmt: skip


def ramp_level(crate_friction=1.0, ramp_friction=1.0):
    """A crate resting on a fixed 25° ramp."""
    c, s = math.cos(RAMP_ANGLE), math.sin(RAMP_ANGLE)
    lift = 0.1 + 0.2 + 0.002
    return make_level(
        [
            {"id": "ramp", "shape": "polygon", "vertices": box(2.0, 0.1), "position": [2.5, 1.5],
             "angle": RAMP_ANGLE, "fixed": True, "friction": ramp_friction},
            {"id": "crate", "shape": "polygon", "vertices": box(0.2, 0.2), "angle": RAMP_ANGLE, "role": "green",
             "position": [2.5 - 0.5 * c - lift * s, 1.5 - 0.5 * s + lift * c], "friction": crate_friction},
        ]
    )  # fmt: skip


def height(sim):
    return sim.bodies[0].position.y


def crate_x(sim):
    return sim.bodies[1].position.x


def arm_angle(sim):
    return sim.bodies[1].angle


def bounce_height(level, prof, steps=120):
    """Highest centre height of body 0 after it first moves up again (its rest height if it never does)."""
    t = trajectory(level, prof, ZERO, steps, lambda s: (s.bodies[0].position.y, s.bodies[0].velocity.y))
    rising = np.flatnonzero(t[:, 1] > 0.05)
    return float(t[rising[0] :, 0].max()) if rising.size else float(t[-1, 0])


def effect(name):
    """``(low-end value, high-end value)`` of the row's measured quantity on its level."""
    lo, hi = ends(name)
    if name == "gravity":  # a falling ball: height after 0.5 s
        return [trajectory(make_level([BALL]), profile(gravity=g), ZERO, 30, height)[-1] for g in (lo, hi)]
    if name == "thruster_power":  # a rocket at full thrust: height after 0.5 s
        return [trajectory(ROCKET, profile(thruster_power=p), UP_THRUST, 30, height)[-1] for p in (lo, hi)]
    if name == "density":  # the same rocket, denser: thrust follows the designed density, weight the actual one
        return [trajectory(ROCKET, profile(density_scale=d), UP_THRUST, 30, height)[-1] for d in (lo, hi)]
    if name == "motor_power":  # a motor lifting a heavy bob: arm angle after 0.5 s
        return [trajectory(LIFT, profile(motor_power=p), MOTOR_CCW, 30, arm_angle)[-1] for p in (lo, hi)]
    if name == "motor_speed":  # a free arm driven by a strong motor: angle after 1/6 s
        strong = ends("motor_power")[1]
        return [
            trajectory(SPIN, profile(motor_speed=v, motor_power=strong), MOTOR_CCW, 10, arm_angle)[-1] for v in (lo, hi)
        ]
    if name == "joint_stiffness":  # the swinging pendulum's bob: largest gap between the two trajectories
        bob = [trajectory(PENDULUM, profile(joint_stiffness=k), ZERO, 40, lambda s: tuple(s.bodies[2].position))
               for k in (lo, hi)]  # fmt: skip
        return [0.0, float(np.linalg.norm(bob[0] - bob[1], axis=1).max())]
    if name == "base_friction":  # the crate on the ramp: x after 1 s
        return [trajectory(ramp_level(), profile(base_friction=b), ZERO, 60, crate_x)[-1] for b in (lo, hi)]
    if name == "friction":  # the crate on the ramp, every object's friction replaced
        return [trajectory(ramp_level(), profile(friction=f), ZERO, 60, crate_x)[-1] for f in (lo, hi)]
    if name == "restitution":  # a ball dropped on the floor: height of its first bounce
        drop = make_level([{**BALL, "position": [2.5, 2.0]}])
        return [bounce_height(drop, profile(restitution=r)) for r in (lo, hi)]
    raise AssertionError(name)


#: Row -> (measured quantity, smallest change that counts). Measured effects at the time of
#: writing: gravity 2.4 m, thruster power 4.3 m, density 4.3 m, motor power 2.5 rad, motor
#: speed 1.4 rad, joint stiffness 0.82 m, base friction 1.7 m, friction 1.7 m, restitution 0.53 m.
TOLERANCE = {
    "gravity": 1.0,
    "thruster_power": 1.0,
    "density": 1.0,
    "motor_power": 0.5,
    "motor_speed": 0.5,
    "joint_stiffness": 0.1,
    "base_friction": 0.5,
    "friction": 0.5,
    "restitution": 0.2,
}


def test_every_table4_row_and_motor_speed_has_a_test():
    assert set(TOLERANCE) == set(ph.TABLE4) | {"motor_speed"}


@pytest.mark.parametrize("name", sorted(TOLERANCE))
def test_moving_a_row_across_its_range_changes_the_trajectory(name):
    low, high = effect(name)
    assert abs(high - low) > TOLERANCE[name], f"{name}: {low:.3f} at one end, {high:.3f} at the other"


def test_friction_combines_as_jax2d_not_as_a_product():
    """A frictionless crate stays on a rough ramp: μ = base · sqrt(0² + 1.5²) = 0.6 > tan 25°
    (pymunk's product rule would give μ = 0 and let it slide)."""
    base = 0.4
    x = trajectory(ramp_level(crate_friction=0.0, ramp_friction=1.5), profile(base_friction=base), ZERO, 60, crate_x)
    assert abs(x[-1] - x[0]) < 0.05
    slid = trajectory(ramp_level(crate_friction=0.0, ramp_friction=1.0), profile(base_friction=base), ZERO, 60, crate_x)
    assert slid[0] - slid[-1] > 0.5  # μ = 0.4 < tan 25°: it slides


def test_restitution_combines_as_the_minimum():
    """A ball of restitution 0.5 bounces off a block of restitution 0.5 as high as off one of 1.0
    (min rule); the product rule would halve the first."""

    def on_block(block_restitution):
        level = make_level(
            [
                {**BALL, "position": [2.5, 2.5], "restitution": 0.5},
                {"id": "block", "shape": "polygon", "vertices": box(0.5, 0.2), "position": [2.5, 1.0],
                 "fixed": True, "restitution": block_restitution},
            ]
        )  # fmt: skip
        return bounce_height(level, profile())

    rest = 1.0 + 0.2 + 0.2  # the ball's centre height resting on the block
    same, bouncier = on_block(0.5) - rest, on_block(1.0) - rest
    assert same > 0.2 and same == pytest.approx(bouncier, rel=0.05)


def test_the_floor_takes_part_in_restitution():
    drop = make_level([{**BALL, "position": [2.5, 2.0], "restitution": 0.6}])
    rest = 0.4 + 0.2
    assert bounce_height(drop, profile()) - rest < 0.02  # the floor carries Jax2D's restitution 0: min is 0
    assert bounce_height(drop, profile(restitution=0.6)) - rest > 0.3  # a profile sets the floor's too
