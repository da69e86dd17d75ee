"""Per-level feasibility: the value of each named quantity of a level under a physics profile.

A level's feasibility rules (the ``feasibility`` field of the level format; quantities and their
meaning in :mod:`cicrl_bench.kinetix.quantities`) say which physics it can be won under. The
test split serves a level only the shipped test profiles that satisfy all of its rules
(:mod:`cicrl_bench.kinetix.profile_set`), and the drift endpoints lie inside every test level's
rules. Masses, centres of mass and moments are computed here from the level's shapes exactly as
pymunk computes them for a one-shape body (a test checks them against pymunk), so this module
needs no physics engine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cicrl_bench.kinetix.level import Body, Level
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.quantities import GLOBAL_QUANTITIES, QUANTITIES, Rule

__all__ = [
    "body_inertia",
    "feasible",
    "quantity",
    "violations",
]

# ----------------------------------------------------------------------------- geometry


def _area_centroid_moment(body: Body) -> tuple[float, tuple[float, float], float]:
    """Area, centroid (body frame) and second moment of area about the centroid of one shape."""
    if body.vertices is None:
        r = float(body.radius or 0.0)
        return math.pi * r * r, (0.0, 0.0), 0.5 * math.pi * r**4
    v = np.asarray(body.vertices, dtype=np.float64)
    w = np.roll(v, -1, axis=0)
    cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    area = 0.5 * cross.sum()
    cx = ((v[:, 0] + w[:, 0]) * cross).sum() / (6.0 * area)
    cy = ((v[:, 1] + w[:, 1]) * cross).sum() / (6.0 * area)
    # second moment about the origin, then moved to the centroid (parallel-axis theorem)
    j0 = (
        cross * (v[:, 0] ** 2 + v[:, 0] * w[:, 0] + w[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 1] * w[:, 1] + w[:, 1] ** 2)
    ).sum()
    j0 /= 12.0
    j = abs(j0) - abs(area) * (cx * cx + cy * cy)
    return abs(area), (float(cx), float(cy)), float(j)


def body_inertia(body: Body, density: float) -> tuple[float, float, tuple[float, float]]:
    """``(mass, moment about the centre of mass, centre of mass in world coordinates)`` at the start."""
    area, (cx, cy), second = _area_centroid_moment(body)
    c, s = math.cos(body.angle), math.sin(body.angle)
    px, py = body.position
    return density * area, density * second, (px + c * cx - s * cy, py + s * cx + c * cy)


# ----------------------------------------------------------------------------- evaluation


class _Scene:
    """Effective per-body values of a level under a profile, computed once for every rule."""

    def __init__(self, level: Level, profile: PhysicsProfile):
        self.level = level
        self.profile = profile
        dens, self.friction, self.restitution = profile.objects(
            [b.density for b in level.bodies], [b.friction for b in level.bodies], [b.restitution for b in level.bodies]
        )
        self.density = dens
        self.inertia = [body_inertia(b, float(d)) for b, d in zip(level.bodies, dens)]
        self.boundary_friction, self.boundary_restitution = profile.boundary()
        self.index = {b.id: i for i, b in enumerate(level.bodies)}

    def component(self, start: int, skip_joint: int | None = None) -> list[int]:
        """Bodies joined to ``start`` through joints (optionally ignoring joint ``skip_joint``)."""
        edges = [(self.index[j.a], self.index[j.b]) for k, j in enumerate(self.level.joints) if k != skip_joint]
        seen, todo = {start}, [start]
        while todo:
            i = todo.pop()
            for a, b in edges:
                for x, y in ((a, b), (b, a)):
                    if x == i and y not in seen:
                        seen.add(y)
                        todo.append(y)
        return sorted(seen)

    def moving_mass(self, members: Sequence[int]) -> tuple[float, tuple[float, float]]:
        """Total mass and centre of mass of the moving bodies among ``members``."""
        total, mx, my = 0.0, 0.0, 0.0
        for i in members:
            if not self.level.bodies[i].fixed:
                m, _, (x, y) = self.inertia[i]
                total, mx, my = total + m, mx + m * x, my + m * y
        return total, ((mx / total, my / total) if total > 0 else (0.0, 0.0))

    def thrusts(self, members: Sequence[int]) -> list[tuple[int, float, float]]:
        """``(slot, fx, fy)`` at full action of every thruster on ``members`` (world frame, start pose)."""
        g = self.profile.globals
        out = []
        for t in self.level.thrusters:
            i = self.index[t.body]
            if i in members:
                spec = self.level.bodies[i]
                # the thrust follows the level's density, not the profile's (see physics.py)
                designed_mass = body_inertia(spec, spec.density)[0]
                force = g.thruster_power * t.power * designed_mass
                angle = spec.angle + t.angle
                out.append((t.slot, force * math.cos(angle), force * math.sin(angle)))
        return out

    def reach(self, i: int, point: tuple[float, float]) -> float:
        """Largest distance from ``point`` to body ``i``'s shape at the start."""
        spec = self.level.bodies[i]
        px, py = spec.position
        if spec.vertices is None:
            return math.hypot(px - point[0], py - point[1]) + float(spec.radius or 0.0)
        c, s = math.cos(spec.angle), math.sin(spec.angle)
        return max(math.hypot(px + c * x - s * y - point[0], py + s * x + c * y - point[1]) for x, y in spec.vertices)

    def contact_friction(self, i: int) -> float:
        return self.profile.globals.base_friction * math.hypot(float(self.friction[i]), self.boundary_friction)

    def motor_joint(self, i: int, body_id: str) -> int:
        found = [k for k, j in enumerate(self.level.joints) if j.motor is not None and j.b == body_id]
        if len(found) != 1:
            raise ValueError(f"{self.level.name}: body {body_id!r} must be the b of exactly one motorised joint")
        return found[0]

    def value(self, quantity: str, body: str | None) -> float:
        g = self.profile.globals
        if quantity in GLOBAL_QUANTITIES:
            if quantity == "boundary_friction":
                return self.boundary_friction
            if quantity == "boundary_restitution":
                return self.boundary_restitution
            return float(getattr(g, quantity))
        if body is None or body not in self.index:
            raise ValueError(f"{self.level.name}: quantity {quantity!r} needs the id of a body, got {body!r}")
        i = self.index[body]
        if quantity in ("density", "friction", "restitution"):
            return float(getattr(self, quantity)[i])
        if quantity == "contact_friction":
            return self.contact_friction(i)
        if quantity in ("thrust_to_weight", "push_to_friction"):
            members = self.component(i)
            mass, _ = self.moving_mass(members)
            thrusts = self.thrusts(members)
            if quantity == "thrust_to_weight":
                up = sum(max(fy, 0.0) for _, _, fy in thrusts)
                weight = mass * g.gravity
                return math.inf if weight == 0.0 else up / weight
            by_slot: dict[tuple[int, int], float] = {}
            for slot, fx, _ in thrusts:
                side = (slot, 1 if fx >= 0 else -1)
                by_slot[side] = by_slot.get(side, 0.0) + abs(fx)
            drag = self.contact_friction(i) * mass * g.gravity
            push = max(by_slot.values(), default=0.0)
            return math.inf if drag == 0.0 else push / drag
        k = self.motor_joint(i, body)
        joint = self.level.joints[k]
        motor = joint.motor
        assert motor is not None
        if quantity == "joint_speed":
            return abs(motor.speed) * g.motor_speed
        a = self.index[joint.a]
        if quantity == "tip_range":
            reach = max(self.reach(x, joint.anchor) for x in self.component(i, skip_joint=k) if x != a)
            speed = abs(motor.speed) * g.motor_speed * reach
            return math.inf if g.gravity == 0.0 else speed * speed / g.gravity
        inv = sum(0.0 if self.level.bodies[x].fixed else 1.0 / self.inertia[x][1] for x in (a, i))
        torque_cap = g.motor_power * motor.power / inv
        load_side = [x for x in self.component(i, skip_joint=k) if x != a]
        mass, (cx, cy) = self.moving_mass(load_side)
        load = mass * g.gravity * math.hypot(cx - joint.anchor[0], cy - joint.anchor[1])
        return math.inf if load == 0.0 else torque_cap / load


def quantity(level: Level, profile: PhysicsProfile, name: str, body: str | None = None) -> float:
    """The value of quantity ``name`` (of ``body`` for a per-body quantity) in ``level`` under ``profile``."""
    if name not in QUANTITIES:
        raise ValueError(f"name must be one of {', '.join(QUANTITIES)}, got {name!r}")
    return _Scene(level, profile).value(name, body)


def violations(level: Level, profile: PhysicsProfile, rules: Sequence[Rule] | None = None) -> list[str]:
    """The rules of ``level`` (or ``rules``) that ``profile`` breaks, each as ``"<rule>: got <value>"``."""
    rules = level.feasibility if rules is None else rules
    if not rules:
        return []
    scene = _Scene(level, profile)
    out = []
    for rule in rules:
        value = scene.value(rule.quantity, rule.body)
        if not rule.holds(value):
            out.append(f"{rule.describe()}: got {value:.4g}")
    return out


def feasible(level: Level, profile: PhysicsProfile) -> bool:
    """Whether ``profile`` satisfies every feasibility rule of ``level``."""
    return not violations(level, profile)
