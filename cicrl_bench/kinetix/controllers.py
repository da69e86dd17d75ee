"""Stored solutions as policies: the scripted controllers and the replay of a level's solution.

A policy is a function ``sim -> action`` of a :class:`~cicrl_bench.kinetix.simulator.Simulation`.
A level's stored solution (:class:`~cicrl_bench.kinetix.level.Solution`) is either an action
list or the name of one of the controllers below; names are resolved here, when the solution is
*run*. Their parameters are declared as data in :mod:`cicrl_bench.kinetix.controller_params` and
checked when the level is *loaded*, so the policies below trust them.

An unstable system (a pole on a cart, a lopsided platform on two thrusters) cannot be solved
robustly by a stored action sequence: a one-step delay grows into a fall. The feedback
controllers read the simulation state and close the loop, so the stored solutions of such
levels still succeed when the level is played a step late.

``constant``
    ``action`` at every step.
``cycle``
    Loops through ``actions``, each held ``hold`` steps.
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
    (2+ points ``[x, y]`` with increasing x), ``speed`` (m/s), ``hover`` (the up-thrust level
    in [0, 1] that balances gravity).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cicrl_bench._checks import check_int
from cicrl_bench.kinetix.constants import ACTION_SIZE, NUM_MOTOR_SLOTS
from cicrl_bench.kinetix.level import Level, LevelError
from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.simulator import Simulation

__all__ = ["CONTROLLERS", "Policy", "replay_solution", "run_policy", "solution_policy"]

Policy = Callable[[Simulation], np.ndarray]


def _body(sim: Simulation, body_id: str):
    return sim.bodies[sim.level.body_index(body_id)]


def _thruster(slot: int) -> int:
    return NUM_MOTOR_SLOTS + slot


def constant(params: Mapping[str, Any]) -> Policy:
    """The same action at every step."""
    action = np.asarray(params["action"], dtype=np.float64)
    return lambda sim: action


def cycle(params: Mapping[str, Any]) -> Policy:
    """Loop through the actions, each held ``hold`` steps."""
    actions = np.asarray(params["actions"], dtype=np.float64)
    hold = params["hold"]
    return lambda sim: actions[(sim.steps // hold) % len(actions)]


def balance_pole(params: Mapping[str, Any]) -> Policy:
    """Cart-pole balancing with a commanded lean that carries the cart to ``target_x``."""
    right, left = _thruster(params["right_slot"]), _thruster(params["left_slot"])
    target, max_lean = params["target_x"], params["max_lean"]
    k_angle, k_spin = params["angle_gain"], params["spin_gain"]
    k_x, k_v = params["lean_per_metre"], params["lean_per_speed"]

    def policy(sim: Simulation) -> np.ndarray:
        cart, pole = _body(sim, params["cart"]), _body(sim, params["pole"])
        # a pole leaning right (negative angle) makes the cart chase it rightwards
        lean = np.clip(k_x * (cart.position.x - target) + k_v * cart.velocity.x, -max_lean, max_lean)
        u = k_angle * (pole.angle - lean) + k_spin * pole.angular_velocity
        a = np.zeros(ACTION_SIZE)
        a[right] = np.clip(-u, 0.0, 1.0)
        a[left] = np.clip(u, 0.0, 1.0)
        return a

    return policy


def hover(params: Mapping[str, Any]) -> Policy:
    """Attitude and lateral-position control of a body carried by two upward thrusters."""
    left, right = _thruster(params["left_slot"]), _thruster(params["right_slot"])
    target, thrust, bias = params["target_x"], params["thrust"], params["bias"]
    k_angle, k_spin = params["angle_gain"], params["spin_gain"]
    k_x, k_v = params["tilt_per_metre"], params["tilt_per_speed"]

    def policy(sim: Simulation) -> np.ndarray:
        body = _body(sim, params["body"])
        # tilting counter-clockwise points the thrust leftwards, back towards the target
        tilt = k_x * (body.position.x - target) + k_v * body.velocity.x
        u = k_angle * (body.angle - tilt) + k_spin * body.angular_velocity
        a = np.zeros(ACTION_SIZE)
        a[left] = np.clip(thrust * (1.0 + bias) + u, 0.0, 1.0)
        a[right] = np.clip(thrust * (1.0 - bias) - u, 0.0, 1.0)
        return a

    return policy


def follow_path(params: Mapping[str, Any]) -> Policy:
    """Height-profile tracking for a body pushed by an up and a right thruster."""
    up, right = _thruster(params["up_slot"]), _thruster(params["right_slot"])
    speed, hover_level = params["speed"], params["hover"]
    xs, ys = (np.asarray(c, dtype=np.float64) for c in zip(*params["path"]))

    def policy(sim: Simulation) -> np.ndarray:
        body = _body(sim, params["body"])
        x, y = body.position
        vx, vy = body.velocity
        target = float(np.interp(x + 0.25 * vx, xs, ys))
        a = np.zeros(ACTION_SIZE)
        a[up] = np.clip(hover_level + 0.8 * (target - y) - 0.5 * vy, 0.0, 1.0)
        if abs(target - y) < 0.35:
            a[right] = np.clip(1.5 * (speed - vx), 0.0, 1.0)
        return a

    return policy


#: The scripted controllers by name: ``factory(params) -> policy`` (parameters as loaded).
CONTROLLERS: dict[str, Callable[[Mapping[str, Any]], Policy]] = {
    "constant": constant,
    "cycle": cycle,
    "balance_pole": balance_pole,
    "hover": hover,
    "follow_path": follow_path,
}


def solution_policy(level: Level, *, delay: int = 0) -> Policy:
    """The stored solution of ``level`` as a policy ``sim -> action``, started ``delay`` steps late.

    Before the solution starts and after a stored action sequence ends the policy does nothing
    (zero action). ``delay`` lets tests check that a solution does not hinge on exact timing.
    """
    sol = level.solution
    if sol is None:
        raise LevelError(f"{level.name}: solution: the level has no stored solution")
    delay = check_int("delay", delay, minimum=0)
    zero = np.zeros(ACTION_SIZE)
    if sol.actions is not None:
        table = np.asarray(sol.actions, dtype=np.float64)
        repeat = sol.repeat

        def replay(sim: Simulation) -> np.ndarray:
            index = (sim.steps - delay) // repeat
            return table[index] if sim.steps >= delay and index < len(table) else zero

        return replay
    factory = CONTROLLERS.get(sol.controller or "")
    if factory is None:
        known = ", ".join(sorted(CONTROLLERS))
        raise LevelError(f"{level.name}: solution.controller: unknown controller {sol.controller!r} (known: {known})")
    controller = factory(sol.params)
    return controller if delay == 0 else (lambda sim: zero if sim.steps < delay else controller(sim))


def run_policy(
    level: Level,
    policy: Policy,
    profile: PhysicsProfile | None = None,
    *,
    substeps: int = 2,
) -> tuple[float, bool, int]:
    """Play one episode of ``level`` under ``policy``; return ``(return, success, steps)``.

    Without ``profile`` the level's own physics block applies.
    """
    sim = Simulation(level, profile or PhysicsProfile(level.physics), substeps=substeps)
    total, done, success = 0.0, False, False
    while not done:
        reward, done, success, _ = sim.step(policy(sim))
        total += reward
    return total, success, sim.steps


def replay_solution(
    level: Level, profile: PhysicsProfile | None = None, *, substeps: int = 2, delay: int = 0
) -> tuple[float, bool, int]:
    """Play the stored solution once (``delay`` steps late); return ``(return, success, steps)``."""
    return run_policy(level, solution_policy(level, delay=delay), profile, substeps=substeps)
