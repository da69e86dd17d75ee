"""Procedural Kinetix-NS training levels, after Kinetix's random S/M/L level distribution.

A level is grown shape by shape, up to its size class's caps (:data:`~cicrl_bench.kinetix.level.SIZE_CAPS`):

1. a green and a blue goal body (box, triangle or circle, half-size 0.1–0.5 m); half the time
   on opposite halves of the world; at most one of them is fixed (probability 1/2);
2. forced controls, one of: a motorised revolute joint to a new shape, a thruster, or both;
3. the remaining body slots: each becomes a shape connected to an existing body (revolute or
   fixed joint, 40 %), a free shape (40 %) or nothing (20 %); free shapes are fixed with
   probability 1/4 (then mostly in the lower half) and red with probability 0.15;
4. the remaining thruster slots, each with probability 1/2;
5. green and blue swapped with probability 1/2 (no left/right bias).

Every shape tries up to 10 random placements and takes the first that overlaps nothing it is
not jointed to. A finished level is rejected and regrown when it fails validation, when any
two shapes that may collide start interpenetrating, or when doing nothing solves it within
``noop_steps`` agent steps (default: a whole 256-step episode) under the level's default physics.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pymunk

from cicrl_bench._checks import check_choice, check_int
from cicrl_bench.kinetix.constants import EPISODE_STEPS, FLOOR_TOP, NUM_MOTOR_SLOTS, NUM_THRUSTER_SLOTS, WORLD_SIZE
from cicrl_bench.kinetix.level import (
    SIZE_CAPS,
    Body,
    Joint,
    Level,
    LevelError,
    Motor,
    Thruster,
    validate,
)
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.simulator import Simulation

__all__ = ["generate_level", "interpenetrating_pairs"]

PLACEMENT_TRIES = 10


def _random_geometry(rng: np.random.Generator, lo: float, hi: float):
    """``(vertices or None, radius or None, extent)`` for a random box, triangle or circle."""
    kind = rng.integers(3)
    if kind == 2:
        r = float(rng.uniform(lo, hi))
        return None, r, r
    hx, hy = (float(v) for v in rng.uniform(lo, hi, 2))
    corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    if kind == 1:
        del corners[int(rng.integers(4))]
    return tuple(corners), None, math.hypot(hx, hy)


def _local_point(rng: np.random.Generator, vertices, radius):
    """A random point inside a shape (a circle's centre, as Kinetix's connections use)."""
    if vertices is None:
        return (0.0, 0.0)
    w = rng.dirichlet(np.ones(len(vertices)))
    v = np.asarray(vertices)
    return (float(w @ v[:, 0]), float(w @ v[:, 1]))


class _Builder:
    """Accumulates bodies/joints/thrusters and answers overlap queries on a scratch pymunk space."""

    def __init__(self, rng: np.random.Generator, size: str):
        self.rng = rng
        self.caps = SIZE_CAPS[size]
        self.bodies: list[Body] = []
        self.joints: list[Joint] = []
        self.thrusters: list[Thruster] = []
        self.parent: list[int] = []
        self.space = pymunk.Space()
        floor = pymunk.Poly(
            self.space.static_body, [(-1, -1), (WORLD_SIZE + 1, -1), (WORLD_SIZE + 1, FLOOR_TOP), (-1, FLOOR_TOP)]
        )
        self.space.add(floor)
        self.owner: dict[pymunk.Shape, int] = {floor: -1}

    def root(self, i: int) -> int:
        while self.parent[i] != i:
            i = self.parent[i]
        return i

    def _shape(self, vertices, radius, position, angle, body_type=pymunk.Body.STATIC):
        body = pymunk.Body(body_type=body_type)
        body.position = position
        body.angle = angle
        return pymunk.Circle(body, radius) if vertices is None else pymunk.Poly(body, vertices)

    def free(self, vertices, radius, position, angle, joined_to: int | None) -> bool:
        """Whether a shape there overlaps nothing except the joint group of ``joined_to``."""
        x, y = position
        if not (0.0 <= x <= WORLD_SIZE and 0.0 <= y <= WORLD_SIZE):
            return False
        probe = self._shape(vertices, radius, position, angle, pymunk.Body.KINEMATIC)
        group = None if joined_to is None else self.root(joined_to)
        for hit in self.space.shape_query(probe):
            k = self.owner[hit.shape]
            if group is None or k < 0 or self.root(k) != group:
                return False
        return True

    def add_body(self, body: Body, joined_to: int | None = None) -> int:
        i = len(self.bodies)
        self.bodies.append(body)
        self.parent.append(i)
        if joined_to is not None:
            self.parent[i] = self.root(joined_to)
        shape = self._shape(body.vertices, body.radius, body.position, body.angle)
        self.space.add(shape.body, shape)
        self.owner[shape] = i
        return i

    def free_shape(self, role: str, lo: float, hi: float, *, fixed: bool, half: int | None = None) -> int | None:
        """Add an unconnected shape; ``half`` 0/1 confines it to the left/right half."""
        rng = self.rng
        vertices, radius, extent = _random_geometry(rng, lo, hi)
        for _ in range(PLACEMENT_TRIES):
            x0, x1 = extent, WORLD_SIZE - extent
            if half is not None:
                x0, x1 = (x0, WORLD_SIZE / 2) if half == 0 else (WORLD_SIZE / 2, x1)
            y0, y1 = FLOOR_TOP + extent, WORLD_SIZE - extent
            if fixed and rng.random() < 0.7:
                y1 = max(y0, WORLD_SIZE / 2)
            pos = (float(rng.uniform(x0, max(x0, x1))), float(rng.uniform(y0, max(y0, y1))))
            angle = float(rng.uniform(0, 2 * math.pi))
            if self.free(vertices, radius, pos, angle, None):
                return self.add_body(self.new_body(vertices, radius, pos, angle, role, fixed=fixed))
        return None

    def new_body(self, vertices, radius: float, pos, angle: float, role: str, *, fixed: bool = False) -> Body:
        """The next body ``b<n>``: a circle of ``radius`` if it is non-zero, else the polygon ``vertices``."""
        shape = "circle" if radius else "polygon"
        return Body(
            id=f"b{len(self.bodies)}", shape=shape, position=pos, vertices=vertices, radius=radius, angle=angle,
            fixed=fixed, role=role,
        )  # fmt: skip

    def connected_shape(self, *, revolute: bool, motor: bool) -> bool:
        """Add a shape jointed to an existing body; False if no placement worked."""
        rng = self.rng
        degree = [0] * len(self.bodies)
        for j in self.joints:
            for ref in (j.a, j.b):
                degree[int(ref[1:])] += 1
        targets = [i for i, b in enumerate(self.bodies) if degree[i] < (1 if b.shape == "circle" else 2)]
        if not targets:
            return False
        t = targets[int(rng.integers(len(targets)))]
        target = self.bodies[t]
        vertices, radius, _ = _random_geometry(rng, 0.05, 0.4)
        role = "red" if rng.random() < 0.15 else "neutral"
        for _ in range(PLACEMENT_TRIES):
            tp = _local_point(rng, target.vertices, target.radius)
            c, s = math.cos(target.angle), math.sin(target.angle)
            anchor = (target.position[0] + c * tp[0] - s * tp[1], target.position[1] + s * tp[0] + c * tp[1])
            lp = _local_point(rng, vertices, radius)
            angle = float(rng.uniform(0, 2 * math.pi))
            c, s = math.cos(angle), math.sin(angle)
            pos = (anchor[0] - (c * lp[0] - s * lp[1]), anchor[1] - (s * lp[0] + c * lp[1]))
            probe = self._shape(target.vertices, target.radius, target.position, target.angle, pymunk.Body.KINEMATIC)
            if probe.point_query(pos).distance < 0.05:  # keep the new shape's centre visible
                continue
            if not self.free(vertices, radius, pos, angle, t):
                continue
            i = self.add_body(self.new_body(vertices, radius, pos, angle, role), t)
            if revolute:
                m = None
                if motor or rng.random() < 0.5:
                    sign = 1.0 if rng.random() < 0.5 else -1.0
                    m = Motor(
                        slot=int(rng.integers(NUM_MOTOR_SLOTS)),
                        speed=sign * float(rng.uniform(0.5, 2.0)),
                        power=float(rng.uniform(0.5, 2.0)),
                    )
                limits = None
                if vertices is not None and target.vertices is not None and rng.random() < 0.2:
                    limits = (-float(rng.uniform(0.1, math.pi / 2)), float(rng.uniform(0.1, math.pi / 2)))
                self.joints.append(Joint("revolute", target.id, f"b{i}", anchor, motor=m, limits=limits))
            else:
                self.joints.append(Joint("fixed", target.id, f"b{i}", anchor))
            return True
        return False

    def thruster(self) -> bool:
        rng = self.rng
        movable = [b for b in self.bodies if not b.fixed]
        if not movable:
            return False
        b = movable[int(rng.integers(len(movable)))]
        self.thrusters.append(
            Thruster(
                body=b.id,
                position=_local_point(rng, b.vertices, b.radius),
                slot=int(rng.integers(NUM_THRUSTER_SLOTS)),
                angle=float(rng.uniform(0, 2 * math.pi)),
                power=float(rng.uniform(0.5, 2.5)),
            )
        )
        return True


def _grow(rng: np.random.Generator, size: str) -> Level | None:
    g = _Builder(rng, size)
    max_bodies, max_joints, max_thrusters = g.caps
    green_fixed, blue_fixed = (False, rng.random() < 0.5) if rng.random() < 0.5 else (rng.random() < 0.5, False)
    halves = (0, 1) if rng.random() < 0.5 else (None, None)
    if g.free_shape("green", 0.1, 0.5, fixed=green_fixed, half=halves[0]) is None:
        return None
    if g.free_shape("blue", 0.1, 0.5, fixed=blue_fixed, half=halves[1]) is None:
        return None
    force_motor, force_thruster = [(True, False), (False, True), (True, True)][int(rng.integers(3))]
    if force_motor and not g.connected_shape(revolute=True, motor=True):
        return None
    if force_thruster and not g.thruster():
        return None
    for _ in range(max_bodies - len(g.bodies)):
        u = rng.random()
        if u < 0.4 and len(g.joints) < max_joints:
            g.connected_shape(revolute=rng.random() < 0.5, motor=False)
        elif u < 0.8:
            fixed = rng.random() < 0.25
            g.free_shape("red" if rng.random() < 0.15 else "neutral", 0.05, 0.4, fixed=fixed)
    while len(g.thrusters) < max_thrusters and rng.random() < 0.5:
        g.thruster()
    bodies = g.bodies
    if rng.random() < 0.5:
        swap = {"green": "blue", "blue": "green"}
        bodies = [dataclasses.replace(b, role=swap.get(b.role, b.role)) for b in bodies]
    return Level(
        name=f"procedural_{size}",
        description=f"Procedurally generated {size} training level.",
        size=size,
        bodies=tuple(bodies),
        joints=tuple(g.joints),
        thrusters=tuple(g.thrusters),
    )


def interpenetrating_pairs(sim: Simulation) -> list[tuple[int, int]]:
    """Pairs of body indices (−1 for floor/walls) whose shapes overlap although they may collide."""
    owner = {s: i for i, s in enumerate(sim.shapes)}
    pairs = set()
    for i, shape in enumerate(sim.shapes):
        for hit in sim.space.shape_query(shape):
            k = owner.get(hit.shape, -1)
            if k == i:
                continue
            static_i = sim.bodies[i].body_type == pymunk.Body.STATIC
            static_k = k < 0 or sim.bodies[k].body_type == pymunk.Body.STATIC
            if not (static_i and static_k):
                pairs.add((min(i, k), max(i, k)))
    return sorted(pairs)


def generate_level(
    rng: np.random.Generator, size: str = "M", *, noop_steps: int = EPISODE_STEPS, max_attempts: int = 100
) -> Level:
    """A random valid level of size class ``size`` that doing nothing does not solve."""
    check_choice("size", size, tuple(SIZE_CAPS))
    max_attempts = check_int("max_attempts", max_attempts, minimum=1)
    noop_steps = check_int("noop_steps", noop_steps, minimum=0)
    zero = np.zeros(NUM_MOTOR_SLOTS + NUM_THRUSTER_SLOTS)
    for _ in range(max_attempts):
        level = _grow(rng, size)
        if level is None:
            continue
        try:
            level = validate(level, "<generator>")
        except LevelError:
            continue
        sim = Simulation(level, PhysicsProfile(level.physics), max_steps=max(noop_steps, 1))
        if interpenetrating_pairs(sim):
            continue
        rejected = False
        for _ in range(noop_steps):
            _, done, success, extra = sim.step(zero)
            if done:
                rejected = success or bool(extra.get("nonfinite"))
                break
        if not rejected:
            return level
    raise RuntimeError(f"could not generate a valid {size} level in {max_attempts} attempts")
