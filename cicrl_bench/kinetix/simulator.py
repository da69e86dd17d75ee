"""One Kinetix-NS inner episode on pymunk: the scene, the controls and the task.

Task (as Kinetix's): after each agent step, if a green body touched a red one the step's
reward is −1 and the episode ends; otherwise if a green body touched a blue one it is +1 and
the episode ends (the first physics substep with a contact decides). After ``max_steps``
agent steps (default 256) the episode ends with reward 0.

Dense shaping (``dense_reward`` = scale s; 0 disables it): with ``d_t`` the sum over all
(green, blue) pairs of the distance between their centres of mass after agent step t (after
the deciding substep when one ends the episode), step t earns ``s · (d_{t−1} − d_t)`` on top
of the sparse reward, except on an episode's first step, which earns no shaping.

Controls: an action is 6 floats, 4 motor slots in [−1, 1] then 2 thruster slots in [0, 1].
Every motor bound to slot k and every thruster bound to slot k follows action entry k (see
:mod:`cicrl_bench.kinetix.physics` for what speed and power mean). Each agent step runs
``substeps`` (default 2) pymunk steps of 1/60 s with the action held.

Collisions: each body's shapes carry its role as pymunk collision type and contact handlers
flag green–blue and green–red contacts; bodies connected through joints share a non-zero
shape-filter group, so they never collide. The solver runs 10 iterations, as Jax2D's. A
``pre_solve`` callback on every contact sets its friction and restitution by Jax2D's rules
(see :mod:`cicrl_bench.kinetix.physics`).

Blow-ups: after every substep each moving body must have finite state with position in
[−10, 15] m on both axes (10 m beyond the 5 m world on every side), each velocity component in
[−100, 100] m/s and angular velocity in [−200, 200] rad/s. Otherwise the episode ends at once
with reward 0 and ``{"nonfinite": True}`` in the step info; the state is then frozen and the
last valid observation is what the agent sees. A scene whose masses, inertias or starting state
are not finite is refused when the episode is built (:class:`~cicrl_bench.kinetix.level.LevelError`).

A :class:`Simulation` pickles and deep-copies: the copy rebuilds the scene and replays the
actions taken since the episode started, so it continues bit for bit like the original.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pymunk
import pymunk._chipmunk_cffi
import pymunk.batch

from cicrl_bench._checks import check_float, check_int, show
from cicrl_bench.kinetix import constants
from cicrl_bench.kinetix.constants import (
    DT,
    EPISODE_STEPS,
    FLOOR_TOP,
    NUM_MOTOR_SLOTS,
    ROLES,
    WORLD_SIZE,
)
from cicrl_bench.kinetix.level import Level, LevelError, joint_components, polygon_area
from cicrl_bench.kinetix.physics import PhysicsProfile

__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "ANGULAR_VELOCITY_BOUND",
    "DT",
    "POSITION_BOUNDS",
    "STATE_RECORD",
    "VELOCITY_BOUND",
    "Simulation",
    "build_space",
]

POSITION_BOUNDS = (-10.0, 15.0)
VELOCITY_BOUND = 100.0
ANGULAR_VELOCITY_BOUND = 200.0
SOLVER_ITERATIONS = 10
#: Most physics steps per agent step.
MAX_SUBSTEPS = 16
ACTION_LOW = np.array(constants.ACTION_LOW)
ACTION_HIGH = np.array(constants.ACTION_HIGH)
_GREEN, _BLUE, _RED = ROLES.index("green"), ROLES.index("blue"), ROLES.index("red")
_WALL = 1.0  # wall and floor thickness beyond the view, metres
_STATE_FIELDS = (
    pymunk.batch.BodyFields.ANGLE
    | pymunk.batch.BodyFields.POSITION
    | pymunk.batch.BodyFields.VELOCITY
    | pymunk.batch.BodyFields.ANGULAR_VELOCITY
)
#: Floats per body in :attr:`Simulation.state`: angle, x, y, vx, vy, ω (pymunk's batch packing order).
STATE_RECORD = 6


@dataclass
class _Scene:
    """What :func:`build_space` made: the space plus per-body handles, indexed like ``level.bodies``."""

    space: pymunk.Space
    bodies: list[pymunk.Body]
    shapes: list[pymunk.Shape]
    motors: list[tuple[pymunk.SimpleMotor, int, float, float]]  # (motor, slot, rate scale, torque cap)
    thrusters: list[tuple[pymunk.Body, int, float, float, float, tuple[float, float]]]
    # (body, slot, force cap, cos, sin, local point)
    rest_angles: list[float]  # b.angle − a.angle at the start, per joint


# The contact callback runs for every touching pair at every physics step, so it talks to
# Chipmunk through pymunk's cffi layer (the calls behind ``Arbiter.shapes``, ``Shape.friction``,
# ``Arbiter.friction``...) without building Python shape objects: a third of the step time otherwise.
_cp = pymunk._chipmunk_cffi.lib
_ffi = pymunk._chipmunk_cffi.ffi


def _combine_contact(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
    """Jax2D's contact rules: friction ``sqrt(μ_i² + μ_j²)`` of the shapes' ``base_friction · friction``
    values, restitution ``min(r_i, r_j)`` (pymunk would multiply both). ``data`` holds the space's
    two shape-pointer slots."""
    arb = arbiter._arbiter
    slot_a, slot_b = data
    _cp.cpArbiterGetShapes(arb, slot_a, slot_b)
    a, b = slot_a[0], slot_b[0]
    _cp.cpArbiterSetFriction(arb, math.hypot(_cp.cpShapeGetFriction(a), _cp.cpShapeGetFriction(b)))
    _cp.cpArbiterSetRestitution(arb, min(_cp.cpShapeGetElasticity(a), _cp.cpShapeGetElasticity(b)))


def build_space(level: Level, profile: PhysicsProfile) -> _Scene:
    """The pymunk scene of ``level`` under ``profile``, with motors and thrusters wired but idle.

    Raises :class:`~cicrl_bench.kinetix.level.LevelError` for a body whose mass or moment is not
    finite and positive (only a level that skipped validation can have one), before anything
    could hand Chipmunk a non-finite value.
    """
    g = profile.globals
    space = pymunk.Space()
    space.gravity = (0.0, -g.gravity)
    space.iterations = SOLVER_ITERATIONS
    base = g.base_friction
    error_bias = (1.0 - 0.25 * g.joint_stiffness) ** 60

    boxes = [(-_WALL, -_WALL, WORLD_SIZE + _WALL, FLOOR_TOP)]
    if "left" in level.walls:
        boxes.append((-_WALL, -_WALL, 0.0, WORLD_SIZE + _WALL))
    if "right" in level.walls:
        boxes.append((WORLD_SIZE, -_WALL, WORLD_SIZE + _WALL, WORLD_SIZE + _WALL))
    if "ceiling" in level.walls:
        boxes.append((-_WALL, WORLD_SIZE, WORLD_SIZE + _WALL, WORLD_SIZE + _WALL))
    boundary_friction, boundary_restitution = profile.boundary()
    for x0, y0, x1, y1 in boxes:
        s = pymunk.Poly(space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
        s.friction = base * boundary_friction
        s.elasticity = boundary_restitution
        space.add(s)
    # Shapes carry base_friction · friction_i; each contact then combines the two as Jax2D does.
    space.on_collision(
        None, None, pre_solve=_combine_contact, data=(_ffi.new("cpShape *[1]"), _ffi.new("cpShape *[1]"))
    )

    index = {b.id: i for i, b in enumerate(level.bodies)}
    pairs = [(index[j.a], index[j.b]) for j in level.joints]
    comp = joint_components(len(level.bodies), pairs)
    jointed = {c for c in comp if sum(1 for x in comp if x == c) > 1}
    groups = {c: k + 1 for k, c in enumerate(sorted(jointed))}
    density, friction, restitution = profile.objects(
        [b.density for b in level.bodies], [b.friction for b in level.bodies], [b.restitution for b in level.bodies]
    )

    bodies: list[pymunk.Body] = []
    shapes: list[pymunk.Shape] = []
    for i, spec in enumerate(level.bodies):
        body = pymunk.Body(body_type=pymunk.Body.STATIC) if spec.fixed else pymunk.Body()
        body.position = spec.position
        body.angle = spec.angle
        shape: pymunk.Shape
        if spec.vertices is None:
            shape = pymunk.Circle(body, float(spec.radius or 0.0))
        else:
            shape = pymunk.Poly(body, spec.vertices)
        shape.density = float(density[i])
        shape.friction = base * float(friction[i])
        shape.elasticity = float(restitution[i])
        shape.collision_type = ROLES.index(spec.role)
        shape.filter = pymunk.ShapeFilter(group=groups.get(comp[i], 0))
        space.add(body, shape)
        if not (spec.fixed or (0.0 < body.mass < math.inf and 0.0 < body.moment < math.inf)):
            raise LevelError(
                f"{level.name}: bodies[{i}] ({spec.id!r}): mass {body.mass!r} and moment {body.moment!r} "
                "must be finite and positive (is the level validated?)"
            )
        bodies.append(body)
        shapes.append(shape)

    def inv_inertia(body):
        return 0.0 if body.body_type == pymunk.Body.STATIC else 1.0 / body.moment

    motors: list[tuple[pymunk.SimpleMotor, int, float, float]] = []
    rest_angles: list[float] = []
    for j, (ia, ib) in zip(level.joints, pairs):
        a, b = bodies[ia], bodies[ib]
        rest = b.angle - a.angle
        rest_angles.append(rest)
        cons: list[pymunk.Constraint] = [pymunk.PivotJoint(a, b, j.anchor)]
        if j.type == "fixed":
            cons.append(pymunk.RotaryLimitJoint(a, b, rest, rest))
        else:
            if j.limits is not None:
                cons.append(pymunk.RotaryLimitJoint(a, b, rest + j.limits[0], rest + j.limits[1]))
            if j.motor is not None:
                motor = pymunk.SimpleMotor(a, b, 0.0)
                motor.max_force = 0.0
                axial = 1.0 / (inv_inertia(a) + inv_inertia(b))
                torque = g.motor_power * j.motor.power * axial
                if not math.isfinite(torque):
                    raise LevelError(
                        f"{level.name}: motor of joint {j.a!r}-{j.b!r}: torque {torque!r} is not finite "
                        "(is the level validated?)"
                    )
                motors.append((motor, j.motor.slot, -j.motor.speed * g.motor_speed, torque))
                cons.append(motor)
        for con in cons:
            con.error_bias = error_bias
        space.add(*cons)

    thrusters = []
    for t in level.thrusters:
        i = index[t.body]
        spec = level.bodies[i]
        area = math.pi * (spec.radius or 0.0) ** 2 if spec.vertices is None else abs(polygon_area(spec.vertices))
        cap = g.thruster_power * t.power * spec.density * area
        if not math.isfinite(cap):
            raise LevelError(
                f"{level.name}: thruster on {t.body!r}: force {cap!r} is not finite (is the level validated?)"
            )
        thrusters.append((bodies[i], t.slot, cap, math.cos(t.angle), math.sin(t.angle), t.position))
    return _Scene(space, bodies, shapes, motors, thrusters, rest_angles)


class Simulation:
    """One inner episode of ``level`` under ``profile``; :meth:`step` advances one agent step.

    ``bodies`` (pymunk bodies in level order) are exposed for analysis and tests. ``state`` is
    the pose and velocity of every body as read after the last physics substep (at
    construction: the initial pose), a flat list of :data:`STATE_RECORD` floats per body; the
    record of level body ``i`` starts at ``state_offset[i]``. The observations are built from
    it, so the physics state is read once per substep.
    """

    def __init__(
        self,
        level: Level,
        profile: PhysicsProfile,
        *,
        substeps: int = 2,
        dense_reward: float = 0.0,
        max_steps: int = EPISODE_STEPS,
    ):
        self.level = level
        self.profile = profile
        self.substeps = check_int("substeps", substeps, minimum=1, maximum=MAX_SUBSTEPS)
        self.dense_reward = check_float("dense_reward", dense_reward, minimum=0.0)
        self.max_steps = check_int("max_steps", max_steps, minimum=1)
        #: The actions taken since the episode started (what a copy replays).
        self.actions: list[tuple[float, ...]] = []
        scene = build_space(level, profile)
        self.space = scene.space
        self.bodies = scene.bodies
        self.shapes = scene.shapes
        self.rest_angles = scene.rest_angles
        self._motors = scene.motors
        self._thrusters = scene.thrusters
        roles = [b.role for b in level.bodies]
        self._pairs = [
            (self.bodies[g], self.bodies[g].center_of_gravity, self.bodies[k], self.bodies[k].center_of_gravity)
            for g, rg in enumerate(roles)
            if rg == "green"
            for k, rk in enumerate(roles)
            if rk == "blue"
        ]
        # Records come in the space's body iteration order, which stays fixed for the episode:
        # no body is added or removed and bodies never sleep (the sleep threshold stays infinite).
        self._buffer = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(self.space, pymunk.batch.BodyFields.BODY_ID, self._buffer)
        record = {body_id: k for k, body_id in enumerate(memoryview(self._buffer.int_buf()).cast("P").tolist())}
        self.state_offset = [STATE_RECORD * record[b.id] for b in self.bodies]
        self._moving_offsets = [o for o, b in zip(self.state_offset, self.bodies) if b.body_type != pymunk.Body.STATIC]
        self.state: list[float] = []
        self._read_state()
        self._check_start()
        self._contact = 0  # 1: green touched blue, 2: green touched red, in the current substep
        self.space.on_collision(_GREEN, _BLUE, begin=self._on_goal)
        self.space.on_collision(_GREEN, _RED, begin=self._on_hazard)
        self.steps = 0
        self.done = False
        self._last_distance: float | None = None
        self.thrust = np.zeros(len(self._thrusters))  # current thrust level per thruster, for drawing

    def _check_start(self) -> None:
        """Refuse a starting state that is not finite or not inside the bounds (masses: :func:`build_space`)."""
        if not self._in_bounds():
            raise LevelError(f"{self.level.name}: the starting state is not finite or not inside the bounds")

    def __getstate__(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "profile": self.profile,
            "substeps": self.substeps,
            "dense_reward": self.dense_reward,
            "max_steps": self.max_steps,
            "actions": list(self.actions),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(  # type: ignore[misc]
            state["level"],
            state["profile"],
            substeps=state["substeps"],
            dense_reward=state["dense_reward"],
            max_steps=state["max_steps"],
        )
        for action in state["actions"]:
            self.step(action)

    def _on_goal(self, arbiter, space, data):
        self._contact |= 1

    def _on_hazard(self, arbiter, space, data):
        self._contact |= 2

    def distance(self) -> float:
        """Sum over (green, blue) pairs of the distance between their centres of mass."""
        total = 0.0
        for g, g_cog, b, b_cog in self._pairs:
            p = g.local_to_world(g_cog) - b.local_to_world(b_cog)
            total += math.hypot(p.x, p.y)
        return total

    def _read_state(self) -> None:
        buffer = self._buffer
        buffer.clear()
        pymunk.batch.get_space_bodies(self.space, _STATE_FIELDS, buffer)
        self.state = cast("list[float]", memoryview(buffer.float_buf()).cast("d").tolist())

    def _in_bounds(self) -> bool:
        lo, hi = POSITION_BOUNDS
        s = self.state
        for o in self._moving_offsets:
            angle, x, y, vx, vy, w = s[o : o + STATE_RECORD]
            # written so that NaN fails every comparison
            if not (
                lo <= x <= hi
                and lo <= y <= hi
                and -VELOCITY_BOUND <= vx <= VELOCITY_BOUND
                and -VELOCITY_BOUND <= vy <= VELOCITY_BOUND
                and -ANGULAR_VELOCITY_BOUND <= w <= ANGULAR_VELOCITY_BOUND
                and -math.inf < angle < math.inf
            ):
                return False
        return True

    def step(self, action) -> tuple[float, bool, bool, dict]:
        """Advance one agent step; return ``(reward, done, success, extra_info)``."""
        if self.done:
            raise RuntimeError("step() called after the episode ended; build a new Simulation")
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError):
            raw = np.asarray(None)
        if raw.dtype.kind not in "iuf":
            raise TypeError(f"action must be an array of 6 real numbers, got {show(action)}")
        if raw.shape != ACTION_LOW.shape:
            raise ValueError(f"action must have shape {ACTION_LOW.shape}, got shape {raw.shape}")
        u = raw.astype(np.float64).tolist()
        m0, m1, m2, m3, t0, t1 = u
        # written so that NaN fails every comparison
        if not (
            -1.0 <= m0 <= 1.0
            and -1.0 <= m1 <= 1.0
            and -1.0 <= m2 <= 1.0
            and -1.0 <= m3 <= 1.0
            and 0.0 <= t0 <= 1.0
            and 0.0 <= t1 <= 1.0
        ):
            raise ValueError(f"action must be in [-1, 1]^4 x [0, 1]^2 (and finite), got {u}")
        self.actions.append(tuple(u))
        for motor, slot, rate, torque in self._motors:
            x = u[slot]
            motor.max_force = torque if x != 0.0 else 0.0
            motor.rate = rate * x
        pushes = []
        for k, (body, slot, cap, c, s, point) in enumerate(self._thrusters):
            x = u[NUM_MOTOR_SLOTS + slot]
            self.thrust[k] = x
            f = cap * x
            if f != 0.0:
                pushes.append((body, (f * c, f * s), point))

        self.steps += 1
        reward, success = 0.0, False
        extra: dict[str, Any] = {}
        done = False
        space = self.space
        for _ in range(self.substeps):
            for body, force, point in pushes:
                body.apply_force_at_local_point(force, point)
            self._contact = 0
            space.step(DT)
            self._read_state()
            if not self._in_bounds():
                self.done = True
                self._last_distance = None
                return 0.0, True, False, {"nonfinite": True}
            if self._contact & 2:
                reward, done = -1.0, True
                break
            if self._contact & 1:
                reward, done, success = 1.0, True, True
                break
        if self.dense_reward > 0.0 and self._pairs:
            d = self.distance()
            if self._last_distance is not None:
                reward += self.dense_reward * (self._last_distance - d)
            self._last_distance = d
        if self.steps >= self.max_steps:
            done = True
        self.done = done
        return reward, done, success, extra
