"""Scripted feedback controllers that solve the balancing test levels.

An unstable system (a pole on a cart, a lopsided platform on two thrusters) cannot be solved
robustly by a stored action sequence: a one-step delay grows into a fall. These controllers
read the simulation state and close the loop, so the stored solutions of such levels still
succeed when the level is played a step late. Importing this module registers them with
:func:`cicrl_bench.kinetix.simulator.register_controller`:

``balance_pole``
    Keeps a pole hinged on a thruster-driven cart upright while the cart travels to
    ``target_x``. Params: ``cart``, ``pole`` (body ids), ``right_slot``, ``left_slot``
    (thruster slots pushing the cart right and left), ``target_x`` (m). Optional gains:
    ``angle_gain`` (12), ``spin_gain`` (2), ``lean_per_metre`` (0.08), ``lean_per_speed``
    (0.12), ``max_lean`` (0.12 rad).
``hover``
    Flies a body with two upward thrusters (left and right of its centre) level and
    centred on ``target_x`` while climbing. Params: ``body`` (id), ``left_slot``,
    ``right_slot``, ``target_x`` (m), ``thrust`` (mean thrust level in [0, 1]), ``bias``
    (extra share of thrust on the left thruster, in [-1, 1], for an off-centre load).
    Optional gains: ``angle_gain`` (2), ``spin_gain`` (0.4), ``tilt_per_metre`` (0.15),
    ``tilt_per_speed`` (0.15).
``follow_path``
    Flies a body with an upward and a rightward thruster along a path given as a height
    profile ``y(x)``: the up thruster tracks the path height just ahead, the right
    thruster holds ``speed`` (m/s) while the body is within 0.35 m of the path height and
    lets it coast otherwise. Params: ``body`` (id), ``up_slot``, ``right_slot``, ``path``
    (2+ points ``[x, y]`` with increasing x), ``speed`` (> 0), ``hover`` (the up-thrust level
    in [0, 1] that balances gravity).

Parameter errors are :class:`ValueError` naming ``solution.params.<key>``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from cicrl_bench.kinetix.level import NUM_MOTOR_SLOTS, NUM_THRUSTER_SLOTS
from cicrl_bench.kinetix.simulator import ACTION_LOW, Simulation, register_controller

__all__ = ["balance_pole", "follow_path", "hover"]

Policy = Callable[[Simulation], np.ndarray]


def _number(
    params: Mapping, key: str, default: float | None = None, lo: float | None = None, hi: float | None = None
) -> float:
    if key not in params:
        if default is None:
            raise ValueError(f"solution.params.{key}: missing required parameter")
        return default
    v = params[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ValueError(f"solution.params.{key}: must be a finite number, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"solution.params.{key}: must be in [{lo}, {hi}], got {v!r}")
    return float(v)


def _slot(params: Mapping, key: str) -> int:
    v = params.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < NUM_THRUSTER_SLOTS:
        raise ValueError(f"solution.params.{key}: must be a thruster slot 0..{NUM_THRUSTER_SLOTS - 1}, got {v!r}")
    return NUM_MOTOR_SLOTS + v


def _body(sim: Simulation, params: Mapping, key: str):
    ref = params.get(key)
    try:
        return sim.bodies[sim.level.body_index(ref)]
    except (KeyError, TypeError):
        raise ValueError(f"solution.params.{key}: no body with id {ref!r} in level {sim.level.name!r}") from None


def balance_pole(params: Mapping) -> Policy:
    """Cart-pole balancing with a commanded lean that carries the cart to ``target_x``."""
    right, left = _slot(params, "right_slot"), _slot(params, "left_slot")
    target = _number(params, "target_x")
    k_angle = _number(params, "angle_gain", 12.0, lo=0.0)
    k_spin = _number(params, "spin_gain", 2.0, lo=0.0)
    k_x = _number(params, "lean_per_metre", 0.08, lo=0.0)
    k_v = _number(params, "lean_per_speed", 0.12, lo=0.0)
    max_lean = _number(params, "max_lean", 0.12, lo=0.0)

    def policy(sim: Simulation) -> np.ndarray:
        cart, pole = _body(sim, params, "cart"), _body(sim, params, "pole")
        # a pole leaning right (negative angle) makes the cart chase it rightwards
        lean = np.clip(k_x * (cart.position.x - target) + k_v * cart.velocity.x, -max_lean, max_lean)
        u = k_angle * (pole.angle - lean) + k_spin * pole.angular_velocity
        a = np.zeros(ACTION_LOW.shape)
        a[right] = np.clip(-u, 0.0, 1.0)
        a[left] = np.clip(u, 0.0, 1.0)
        return a

    return policy


def hover(params: Mapping) -> Policy:
    """Attitude and lateral-position control of a body carried by two upward thrusters."""
    left, right = _slot(params, "left_slot"), _slot(params, "right_slot")
    target = _number(params, "target_x")
    thrust = _number(params, "thrust", lo=0.0, hi=1.0)
    bias = _number(params, "bias", 0.0, lo=-1.0, hi=1.0)
    k_angle = _number(params, "angle_gain", 2.0, lo=0.0)
    k_spin = _number(params, "spin_gain", 0.4, lo=0.0)
    k_x = _number(params, "tilt_per_metre", 0.15, lo=0.0)
    k_v = _number(params, "tilt_per_speed", 0.15, lo=0.0)

    def policy(sim: Simulation) -> np.ndarray:
        body = _body(sim, params, "body")
        # tilting counter-clockwise points the thrust leftwards, back towards the target
        tilt = k_x * (body.position.x - target) + k_v * body.velocity.x
        u = k_angle * (body.angle - tilt) + k_spin * body.angular_velocity
        a = np.zeros(ACTION_LOW.shape)
        a[left] = np.clip(thrust * (1.0 + bias) + u, 0.0, 1.0)
        a[right] = np.clip(thrust * (1.0 - bias) - u, 0.0, 1.0)
        return a

    return policy


def follow_path(params: Mapping) -> Policy:
    """Height-profile tracking for a body pushed by an up and a right thruster."""
    up, right = _slot(params, "up_slot"), _slot(params, "right_slot")
    speed = _number(params, "speed", lo=0.0)
    hover_level = _number(params, "hover", lo=0.0, hi=1.0)
    path = params.get("path")
    if not isinstance(path, list) or len(path) < 2:
        raise ValueError("solution.params.path: must be a list of 2 or more [x, y] points")
    try:
        xs, ys = (np.asarray(c, dtype=np.float64) for c in zip(*path, strict=True))
    except (TypeError, ValueError):
        raise ValueError("solution.params.path: every point must be [x, y]") from None
    if len(xs) != len(path) or not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))) or np.any(np.diff(xs) <= 0):
        raise ValueError("solution.params.path: points must be finite [x, y] pairs with increasing x")

    def policy(sim: Simulation) -> np.ndarray:
        body = _body(sim, params, "body")
        x, y = body.position
        vx, vy = body.velocity
        target = float(np.interp(x + 0.25 * vx, xs, ys))
        a = np.zeros(ACTION_LOW.shape)
        a[up] = np.clip(hover_level + 0.8 * (target - y) - 0.5 * vy, 0.0, 1.0)
        if abs(target - y) < 0.35:
            a[right] = np.clip(1.5 * (speed - vx), 0.0, 1.0)
        return a

    return policy


register_controller("balance_pole", balance_pole)
register_controller("hover", hover)
register_controller("follow_path", follow_path)
