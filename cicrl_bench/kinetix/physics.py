"""Physics parameters of Kinetix-NS: defaults, contact rules, Table 4 sampling and the C.2.1 drift.

This module is plain numpy: it states what each parameter means; the simulator
(:mod:`cicrl_bench.kinetix.simulator`) applies it to pymunk.

Global parameters (:class:`GlobalPhysics`) and what each one drives in pymunk:

``gravity`` (m/s², magnitude; pulls towards −y)
    ``Space.gravity = (0, -gravity)``.
``thruster_power`` (m/s² per unit thruster ``power``)
    A thruster of ``power`` p at action u ∈ [0, 1] pushes its body with the force
    ``thruster_power · p · u · m_level`` along its direction, where ``m_level`` is the body's
    mass at the density written in the level. A thruster of power 1 therefore gives its body an
    acceleration of ``thruster_power`` as designed; a profile that makes the body denser makes
    the same thruster weaker, as in Jax2D, whose thruster forces do not follow density.
``motor_power`` (rad/s² per unit motor ``power``)
    A motor is a ``pymunk.SimpleMotor`` whose ``max_force`` (its torque limit) is
    ``motor_power · p · I_axial`` with ``I_axial = 1 / (1/I_a + 1/I_b)`` (a fixed body counts
    as infinite inertia), so a motor of power 1 can accelerate its joint by ``motor_power``.
    At action 0 the motor is off (``max_force = 0``) and the joint turns freely.
``motor_speed`` (rad/s per unit motor ``speed``)
    The motor drives the relative angular velocity (b relative to a, counter-clockwise
    positive) to ``motor_speed · s · u`` for motor speed scale s and action u ∈ [−1, 1].
``joint_stiffness`` (in (0, 1])
    Every joint constraint (pivots, angle limits, fixed-joint angle locks) corrects the
    fraction ``0.25 · joint_stiffness`` of its positional error per 1/60 s step:
    ``error_bias = (1 − 0.25 · joint_stiffness) ** 60`` (pymunk's own default is a 10 %
    correction, i.e. stiffness 0.4). Soft joints sag and stretch under load; stiff ones do not.
``base_friction``
    Scales every contact's friction (next paragraph).

Contacts (as Jax2D, the engine Kinetix runs on: ``jax2d/collision.py`` of
MichaelTMatthews/Jax2D, ``resolve_collision`` for friction and the
``generate_manifold_*`` functions for restitution). Two shapes i and j in contact act with

* friction coefficient ``base_friction · sqrt(friction_i² + friction_j²)``, and
* restitution ``min(restitution_i, restitution_j)`` (the fraction of the normal approach speed
  returned as separation speed).

pymunk would multiply both values instead (``friction_i · friction_j``, and likewise for
elasticity), so the simulator sets each contact's ``Arbiter.friction`` and
``Arbiter.restitution`` in a ``pre_solve`` collision callback, which pymunk documents as
overriding the values it computes. The floor and the walls are shapes of the scene like the
bodies: by default they carry Jax2D's values for them (``create_empty_sim`` in
``jax2d/engine.py``: friction 1, restitution 0), and physics profiles set their friction and
restitution like any object's (:meth:`PhysicsProfile.boundary`), so that restitution acts on
bounces off the floor and walls too.

Per-object parameters (one value per level body, by index): ``density`` (kg/m²) sets the
pymunk shape density, so it moves mass and inertia; ``friction`` and ``restitution`` as above.

Sampling follows the CICRL paper's Table 4 exactly; ``U(a, b)`` is uniform and
``LogU(ln a, ln b) × c`` is ``c · exp(U(ln a, ln b))``. Motor speed is not in Table 4: it is
drawn from ``U(3, 9)`` rad/s, centred on Jax2D's default of 6 rad/s. A sampled per-object
density is a *multiplier* of the density written in the level (its geometric mean is 1, so
designed mass ratios survive on average); per-object friction and restitution *replace* the
level's values, and the floor and walls draw a friction and a restitution of their own.

Drift (the CICRL paper, C.2.1): :func:`drift_physics` interpolates the seven drifting
parameters ``p = p_min + α (p_max − p_min)`` between :data:`DRIFT_START` and :data:`DRIFT_END`,
all inside Table 4's ranges and chosen so that every α satisfies the feasibility rules of every
test level (:mod:`cicrl_bench.kinetix.feasibility`; a test checks it): ``friction`` drifts the
global base friction from 0.3 (not the paper's example of 0.1, under which wheels and feet get
too little traction to climb) to 1.5, thruster power from 10 (a thruster of power 1 then lifts
its body against gravity 4) to 40 m/s², gravity from 4 (things still fall) to 16;
``restitution`` sets the restitution of every body, the floor and the walls. Densities and
per-body frictions stay as the level writes them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from cicrl_bench._checks import check_float

__all__ = [
    "BOUNDARY_FRICTION",
    "BOUNDARY_INDEX",
    "BOUNDARY_RESTITUTION",
    "CORNER_GLOBALS",
    "DRIFT_END",
    "DRIFT_PARAMETERS",
    "DRIFT_START",
    "MOTOR_SPEED_RANGE",
    "TABLE4",
    "GlobalPhysics",
    "PhysicsProfile",
    "corner_profiles",
    "drift_physics",
    "sample_profile",
]


@dataclass(frozen=True)
class GlobalPhysics:
    """Scene-wide physical constants (see the module docstring for units and meaning).

    The defaults are Jax2D's (``SimParams`` in ``jax2d/sim_state.py``).
    """

    gravity: float = 9.81
    thruster_power: float = 10.0
    motor_power: float = 900.0
    motor_speed: float = 6.0
    joint_stiffness: float = 0.6
    base_friction: float = 0.4


#: The CICRL paper's Table 4 as ``name: (distribution, a, b, scale)``; ``"logu"`` draws ``scale·exp(U(ln a, ln b))``.
TABLE4: dict[str, tuple[str, float, float, float]] = {
    "gravity": ("u", 0.0, 20.0, 1.0),
    "thruster_power": ("logu", 0.2, 5.0, 10.0),
    "motor_power": ("logu", 0.2, 2.0, 900.0),
    "joint_stiffness": ("u", 0.2, 1.0, 1.0),
    "base_friction": ("u", 0.1, 2.0, 1.0),
    "density": ("logu", 0.2, 5.0, 1.0),
    "friction": ("u", 0.2, 1.5, 1.0),
    "restitution": ("u", 0.0, 0.6, 1.0),
}

#: The range motor speed is drawn from (rad/s); Jax2D's default is 6.
MOTOR_SPEED_RANGE = (3.0, 9.0)

#: The seven drifting parameters of the CICRL paper's C.2.1 at α = 0 and α = 1.
DRIFT_START: dict[str, float] = {
    "gravity": 4.0,
    "friction": 0.3,
    "motor_power": 200.0,
    "restitution": 0.0,
    "joint_stiffness": 0.2,
    "motor_speed": 3.0,
    "thruster_power": 10.0,
}
DRIFT_END: dict[str, float] = {
    "gravity": 16.0,
    "friction": 1.5,
    "motor_power": 1600.0,
    "restitution": 0.5,
    "joint_stiffness": 1.0,
    "motor_speed": 9.0,
    "thruster_power": 40.0,
}
DRIFT_PARAMETERS = tuple(DRIFT_START)


def _draw(rng: np.random.Generator, name: str, size=None):
    kind, a, b, scale = TABLE4[name]
    if kind == "u":
        return rng.uniform(a, b, size)
    return scale * np.exp(rng.uniform(math.log(a), math.log(b), size))


def _sample_globals(rng: np.random.Generator) -> GlobalPhysics:
    return GlobalPhysics(
        gravity=float(_draw(rng, "gravity")),
        thruster_power=float(_draw(rng, "thruster_power")),
        motor_power=float(_draw(rng, "motor_power")),
        motor_speed=float(rng.uniform(*MOTOR_SPEED_RANGE)),
        joint_stiffness=float(_draw(rng, "joint_stiffness")),
        base_friction=float(_draw(rng, "base_friction")),
    )


#: The index whose per-object draws the floor and walls take (no level body has it).
BOUNDARY_INDEX = 2**16
#: Friction and restitution of the floor and walls when no profile sets them (Jax2D's).
BOUNDARY_FRICTION = 1.0
BOUNDARY_RESTITUTION = 0.0


@dataclass(frozen=True)
class PhysicsProfile:
    """The dynamics of Kinetix-NS: one physical reality, applicable to any level.

    ``object_seed`` set: body ``i`` of any level gets Table 4 per-object draws from
    ``np.random.default_rng((object_seed, i))`` (density as a multiplier of the level's), and
    the floor and walls the friction and restitution drawn for index :data:`BOUNDARY_INDEX`.
    ``object_seed`` None: bodies keep the level's values and the floor and walls Jax2D's,
    except that ``density_scale`` multiplies every body's density, ``friction`` replaces the
    friction and ``restitution`` the restitution of every body, the floor and the walls, each
    when set (the drift sets ``restitution``). ``alpha``/``regime`` record where a drift profile
    came from; they do not change the physics.
    """

    globals: GlobalPhysics = GlobalPhysics()
    object_seed: int | None = None
    restitution: float | None = None
    alpha: float | None = None
    regime: int | None = None
    density_scale: float | None = None
    friction: float | None = None

    def objects(self, densities, frictions, restitutions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Effective ``(density, friction, restitution)`` arrays for bodies with the given level values."""
        dens = np.asarray(densities, dtype=np.float64)
        fric = np.asarray(frictions, dtype=np.float64)
        rest = np.asarray(restitutions, dtype=np.float64)
        if self.object_seed is not None:
            draws = np.array([_object_draw(self.object_seed, i) for i in range(len(dens))]).reshape(-1, 3)
            return dens * draws[:, 0], draws[:, 1], draws[:, 2]
        if self.density_scale is not None:
            dens = dens * self.density_scale
        if self.friction is not None:
            fric = np.full_like(fric, self.friction)
        if self.restitution is not None:
            rest = np.full_like(rest, self.restitution)
        return dens, fric, rest

    def boundary(self) -> tuple[float, float]:
        """``(friction, restitution)`` of the floor and walls under this profile."""
        if self.object_seed is not None:
            _, friction, restitution = _object_draw(self.object_seed, BOUNDARY_INDEX)
            return friction, restitution
        return (
            BOUNDARY_FRICTION if self.friction is None else self.friction,
            BOUNDARY_RESTITUTION if self.restitution is None else self.restitution,
        )


@functools.lru_cache(maxsize=4096)
def _object_draw(object_seed: int, index: int) -> tuple[float, float, float]:
    """Table 4 (density multiplier, friction, restitution) of body ``index`` under ``object_seed``.

    Cached: a profile is re-applied at every inner-episode reset, and seeding a generator costs
    far more than the episode's other set-up.
    """
    r = np.random.default_rng((object_seed, index))
    return (float(_draw(r, "density")), float(_draw(r, "friction")), float(_draw(r, "restitution")))


def sample_profile(rng: np.random.Generator) -> PhysicsProfile:
    """A new Table 4 physics profile: sampled globals and a per-object seed."""
    g = _sample_globals(rng)
    return PhysicsProfile(g, object_seed=int(rng.integers(0, 2**63 - 1)))


#: The parameters whose range ends :func:`corner_profiles` combines: Table 4's globals, motor speed.
CORNER_GLOBALS = ("gravity", "thruster_power", "motor_power", "joint_stiffness", "base_friction", "motor_speed")


def _ends(name: str) -> tuple[float, float]:
    if name == "motor_speed":
        return MOTOR_SPEED_RANGE
    _, a, b, scale = TABLE4[name]
    return a * scale, b * scale


def corner_profiles() -> list[PhysicsProfile]:
    """Physics at the corners of Table 4's ranges, for stress tests (72 profiles).

    All ``2**6`` corners of :data:`CORNER_GLOBALS`. Corner ``k`` (bit i set: parameter i at the
    top of its range) gives every body, the floor and the walls one per-object corner: density
    factor, friction and restitution at the top of their ranges when bits (0 xor 3), (1 xor 4)
    and (2 xor 5) of ``k`` are set. Each per-object corner thus meets 8 global corners, and both
    ends of every global parameter meet both ends of every per-object parameter. Then the 8
    per-object corners at the default globals.
    """
    out = []
    for k in range(2 ** len(CORNER_GLOBALS)):
        bits = [(k >> i) & 1 for i in range(len(CORNER_GLOBALS))]
        g = GlobalPhysics(**{name: _ends(name)[bit] for name, bit in zip(CORNER_GLOBALS, bits)})
        out.append(_object_corner(g, bits[0] ^ bits[3], bits[1] ^ bits[4], bits[2] ^ bits[5]))
    for k in range(8):
        out.append(_object_corner(GlobalPhysics(), k & 1, (k >> 1) & 1, (k >> 2) & 1))
    return out


def _object_corner(g: GlobalPhysics, density: int, friction: int, restitution: int) -> PhysicsProfile:
    return PhysicsProfile(
        g,
        density_scale=_ends("density")[density],
        friction=_ends("friction")[friction],
        restitution=_ends("restitution")[restitution],
    )


def drift_physics(alpha: float) -> PhysicsProfile:
    """The drift profile at ``alpha`` ∈ [0, 1]: ``p = p_min + alpha (p_max − p_min)`` for each drifting parameter."""
    alpha = check_float("alpha", alpha, minimum=0.0, maximum=1.0)
    p = {k: DRIFT_START[k] + alpha * (DRIFT_END[k] - DRIFT_START[k]) for k in DRIFT_PARAMETERS}
    g = GlobalPhysics(
        gravity=p["gravity"],
        thruster_power=p["thruster_power"],
        motor_power=p["motor_power"],
        motor_speed=p["motor_speed"],
        joint_stiffness=p["joint_stiffness"],
        base_friction=p["friction"],
    )
    return PhysicsProfile(g, restitution=p["restitution"], alpha=alpha)
