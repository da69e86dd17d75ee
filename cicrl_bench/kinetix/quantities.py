"""Feasibility rules as data: the named quantities a level may bound, and the rule type.

The CICRL paper's Table 4 can draw physics under which a level cannot be won by any policy:
a rocket whose thrusters cannot lift it, a car without gravity to give its wheels traction, a
motor too weak to raise its arm. An episode nobody can win looks to the metrics exactly like an
agent that failed to adapt, so a test level states, in its file, the physics it needs: a list
of rules, each a bound on one named quantity of (level, profile). Table 4's distributions stay
as they are; the test split serves a level only the shipped test profiles that satisfy all of
its rules (:mod:`cicrl_bench.kinetix.profile_set`), and the drift endpoints are chosen inside
every level's rules.

A rule in a level file (``"feasibility": [rule, ...]``)::

    {"quantity": "thrust_to_weight", "body": "rocket", "min": 1.2,
     "reason": "the rocket must lift off its pad"}

``quantity`` is one of :data:`QUANTITIES`; ``body`` (a body id) is required by the per-body
quantities and not allowed for the others; at least one of ``min`` and ``max`` (inclusive,
finite); ``reason`` says why, in one line. Quantities, under a profile (effective values: the
profile's per-object draws, Table 4's meaning in :mod:`cicrl_bench.kinetix.physics`):

``gravity``, ``thruster_power``, ``motor_power``, ``motor_speed``, ``joint_stiffness``, ``base_friction``
    the profile's global parameters;
``boundary_friction``, ``boundary_restitution``
    the friction and restitution of the floor and walls;
``density``, ``friction``, ``restitution`` (body)
    the body's effective per-object values;
``contact_friction`` (body)
    the friction coefficient of the body's contacts with the floor,
    ``base_friction · sqrt(friction² + boundary_friction²)`` (Jax2D's rule);
``thrust_to_weight`` (body)
    the upward force all thrusters on the body's *assembly* (the bodies joined to it through
    any chain of joints) give at full action in the starting pose (each thruster counts with
    the upward component of its direction, none with a downward one), divided by the
    assembly's weight (moving bodies only); infinite without gravity;
``push_to_friction`` (body)
    the largest horizontal force one thruster slot of the assembly gives at full action in
    the starting pose, divided by ``contact_friction(body)`` times the assembly's weight: above
    1 the thrusters can slide the assembly along the floor; infinite without gravity or friction;
``motor_to_load`` (body)
    for the body a motor turns (the ``b`` of exactly one motorised joint): the motor's torque
    limit (``motor_power · power · I_axial``, as the simulator sets it) divided by the torque
    gravity exerts about the joint's anchor on the moving bodies on ``b``'s side of the joint
    when they are held out horizontally (their mass times gravity times the distance of their
    centre of mass from the anchor at the start); infinite if that torque is 0;
``joint_speed`` (body)
    the top speed of that motor, ``|speed| · motor_speed`` (rad/s);
``tip_range`` (body)
    for a launcher arm (the ``b`` of one motorised joint): ``v² / gravity`` (m), the ballistic
    range on flat ground of a point thrown at 45° with the speed ``v = joint_speed · r`` of the
    point of ``b``'s side farthest from the anchor (distance ``r`` at the start); infinite
    without gravity. It bounds how far the arm can throw whatever it carries.

This module is data only (the level format checks rules against it); the values are computed by
:mod:`cicrl_bench.kinetix.feasibility`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["BODY_QUANTITIES", "GLOBAL_QUANTITIES", "MOTOR_QUANTITIES", "QUANTITIES", "Rule"]

#: Quantities of the whole scene.
GLOBAL_QUANTITIES = (
    "gravity",
    "thruster_power",
    "motor_power",
    "motor_speed",
    "joint_stiffness",
    "base_friction",
    "boundary_friction",
    "boundary_restitution",
)
#: Quantities of one body (a rule on them names the body).
BODY_QUANTITIES = (
    "density",
    "friction",
    "restitution",
    "contact_friction",
    "thrust_to_weight",
    "push_to_friction",
    "motor_to_load",
    "joint_speed",
    "tip_range",
)
QUANTITIES = GLOBAL_QUANTITIES + BODY_QUANTITIES


#: Per-body quantities of the motor that turns the body.
MOTOR_QUANTITIES = ("motor_to_load", "joint_speed", "tip_range")


@dataclass(frozen=True)
class Rule:
    """``min <= quantity(body) <= max`` (either bound may be None); ``reason`` says why the level needs it."""

    quantity: str
    body: str | None = None
    min: float | None = None
    max: float | None = None
    reason: str = ""

    def describe(self) -> str:
        """The rule as one line, e.g. ``thrust_to_weight(rocket) >= 1.2``."""
        name = self.quantity if self.body is None else f"{self.quantity}({self.body})"
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {name} <= {self.max:g}"
        return f"{name} >= {self.min:g}" if self.min is not None else f"{name} <= {self.max:g}"

    def holds(self, value: float) -> bool:
        """Whether ``value`` satisfies the bounds."""
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)

    def to_json(self) -> dict[str, Any]:
        """The rule as the JSON object of the level format."""
        out: dict[str, Any] = {"quantity": self.quantity}
        if self.body is not None:
            out["body"] = self.body
        if self.min is not None:
            out["min"] = self.min
        if self.max is not None:
            out["max"] = self.max
        out["reason"] = self.reason
        return out
