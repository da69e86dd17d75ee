"""Kinetix-NS levels: the scene model and its JSON file format (load, save, validate).

This module is pure data and validation: it imports no physics engine and runs no controller.

A level is a 5 m × 5 m world (x right, y up, metres, radians counter-clockwise, origin at the
bottom-left corner) with a static floor whose top is at ``y = 0.4`` and optional static walls
just outside the view. It holds rigid bodies, joints between them and thrusters on them. The
task: make a green body touch a blue one (+1, episode ends) without a green body touching a
red one (−1, episode ends).

File format, version 1 (UTF-8 JSON object of at most 1 MiB; every key below, unknown keys are errors)::

    {
      "format": "cicrl-kinetix-level",   required, exactly this string
      "version": 1,                      required, exactly 1
      "name": "example_car",             required, [A-Za-z0-9_-]+, at most 64 characters
      "description": "one line",         required, non-empty, no line breaks, at most 500 characters
      "size": "M",                       required, "S" | "M" | "L" (caps on counts, below)
      "category": "vehicle",             optional, the kind of task ([a-z_]+, at most 32 characters)
      "walls": ["left", "right", "ceiling"],
                                         optional, default all three; any subset, no repeats
      "physics": {...},                  optional, the level's default physics (below)
      "bodies": [...],                   required, 2+ bodies, ≥ 1 green and ≥ 1 blue
      "joints": [...],                   optional, default []
      "thrusters": [...],                optional, default []
      "solution": {...},                 optional, a known way to solve the level (below)
      "feasibility": [...]               optional, default []: the physics the level needs (below)
    }

Size caps (bodies, joints, thrusters), as Kinetix's S/M/L environment sizes allow besides
floor and walls: ``S`` (3, 1, 1), ``M`` (5, 2, 2), ``L`` (12, 6, 2).

``physics`` (every key optional; defaults are Jax2D's; these apply when no physics profile is
in force, e.g. while designing a level or replaying its solution — the benchmark's schedules
always impose a profile, see :mod:`cicrl_bench.kinetix.physics`)::

    "gravity": 9.81          m/s², in [0, 100]
    "thruster_power": 10.0   m/s² per unit thruster power, in [0, 1000]
    "motor_power": 900.0     rad/s² per unit motor power, in [0, 100000]
    "motor_speed": 6.0       rad/s per unit motor speed, in [0, 100]
    "joint_stiffness": 0.6   in (0, 1]
    "base_friction": 0.4     in [0, 10]

``bodies[i]``::

    "id": "chassis"          required, unique, [A-Za-z0-9_-]+ (at most 64 characters);
                             joints and thrusters use it
    "shape": "polygon"       required, "polygon" | "circle"
    "vertices": [[x, y], ...] polygon only, required: 3–8 vertices in metres in the body's
                             frame (relative to "position", before "angle"); either winding;
                             strictly convex (no repeated or collinear consecutive vertices),
                             area >= 1e-4 m², every |coordinate| <= 5
    "radius": 0.25           circle only, required, in [0.01, 2.5] m
    "position": [x, y]       required, the body frame's origin in the world, in [0, 5]²
    "angle": 0.0             optional, radians, in [-2π, 2π], default 0
    "density": 1.0           optional, kg/m², in [0.01, 100], default 1
    "friction": 1.0          optional, in [0, 10], default 1
    "restitution": 0.0       optional, in [0, 1], default 0
    "fixed": false           optional, default false; fixed bodies never move
    "role": "neutral"        optional, "neutral" | "green" | "blue" | "red", default neutral

How two shapes in contact combine their friction and restitution (as Jax2D does: friction
``base_friction · sqrt(f_i² + f_j²)``, restitution ``min(r_i, r_j)``; the floor and walls are
shapes of friction 1 and restitution 0) is stated in :mod:`cicrl_bench.kinetix.physics`.
**What a physics profile overrides.** Under a Table 4 profile (the benchmark's schedules)
every body's ``friction`` and ``restitution`` are *replaced* by that profile's per-object draws
(the floor and walls draw theirs too) and its ``density`` is *multiplied* by the profile's
per-object density factor; under a drift profile the restitution of every body, floor and
walls is replaced by the drifted value. The level's ``physics`` block is replaced whole by the
profile's global parameters. Only shapes, poses, roles, joints, motors' and thrusters' own
``speed``/``power`` scales and the designed density *ratios* survive every profile.

``joints[k]`` connect two different bodies that are not both fixed. Bodies connected through
any chain of joints do not collide with each other; a green and a blue body may therefore not
be joined (they could never touch)::

    "type": "revolute"       required, "revolute" | "fixed"
    "a": "chassis"           required, a body id
    "b": "wheel"             required, a body id (b turns relative to a)
    "anchor": [x, y]         required, the pivot in world coordinates at the start, in [-1, 6]²
    "motor": {               revolute only, optional, default none (a free hinge)
      "slot": 0              required, motor action slot 0–3 (several motors may share one)
      "speed": 1.0           optional, non-zero, |speed| <= 10, default 1; signed: action +1
                             turns b counter-clockwise relative to a at speed·motor_speed
      "power": 1.0           optional, in [0.01, 10], default 1, multiplies motor_power
    }
    "limits": [lo, hi]       revolute only, optional: relative angle limits in radians,
                             measured from the starting pose, -π <= lo <= 0 <= hi <= π, lo < hi

``thrusters[k]`` (on a non-fixed body)::

    "body": "chassis"        required, a body id
    "position": [x, y]       required, in the body's frame, every |coordinate| <= 5
    "angle": 0.0             optional, in [-2π, 2π], default 0: the direction (body frame) it pushes towards
    "slot": 0                required, thruster action slot 0–1
    "power": 1.0             optional, in [0.01, 10], default 1, multiplies thruster_power

``solution`` — exactly one of the two forms:

* ``{"actions": [[m0, m1, m2, m3, t0, t1], ...], "repeat": 1}``: the action for each agent
  step (motors in [-1, 1], thrusters in [0, 1]); each entry is held for ``repeat`` (>= 1,
  default 1) steps; zeros after the list ends; at most 256 steps in total.
* ``{"controller": "name", "params": {...}}``: a scripted controller of
  :mod:`cicrl_bench.kinetix.controllers` (``params`` optional, default ``{}``). Loading checks
  ``params`` against the controller's declared parameters
  (:data:`~cicrl_bench.kinetix.controller_params.CONTROLLER_PARAMS`: kinds, bounds, body ids)
  and fills in defaults; the controller itself runs only when the solution is played.

``feasibility[k]`` — a bound on one named quantity of the level under a physics profile; the
test split serves the level only physics profiles that satisfy every rule (the quantities and
their meaning: :mod:`cicrl_bench.kinetix.feasibility`)::

    "quantity": "thrust_to_weight"   required, a name of feasibility.QUANTITIES
    "body": "rocket"                 required for per-body quantities (a body id), else not allowed;
                                     motor_to_load, joint_speed, tip_range: the b of one motor joint
    "min": 1.2                       optional, inclusive lower bound
    "max": 20.0                      optional, inclusive upper bound (at least one bound; min <= max)
    "reason": "one line"             required, why the level needs it (at most 200 characters)

At most 16 rules. No JSON object may repeat a key, and every number must be finite as a float.

Errors are :class:`LevelError` (a ``ValueError``) and read ``"<file>: <field path>: <problem>"``,
e.g. ``levels/kinetix/car.json: bodies[3].friction: must be >= 0, got -1``. Malformed files
(invalid or too deeply nested JSON, integer literals too long to read, binary content, files
over 1 MiB) are ``LevelError`` naming the file too.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, NoReturn

from cicrl_bench.kinetix.constants import (
    ACTION_HIGH,
    ACTION_LOW,
    ACTION_SIZE,
    EPISODE_STEPS,
    FLOOR_TOP,
    NUM_MOTOR_SLOTS,
    NUM_THRUSTER_SLOTS,
    ROLES,
    WALLS,
    WORLD_SIZE,
)
from cicrl_bench.kinetix.controller_params import CONTROLLER_PARAMS, MAX_PATH_POINTS, Param
from cicrl_bench.kinetix.physics import GlobalPhysics
from cicrl_bench.kinetix.quantities import BODY_QUANTITIES, MOTOR_QUANTITIES, QUANTITIES, Rule

__all__ = [
    "BOUNDS",
    "EPISODE_STEPS",
    "FLOOR_TOP",
    "FORMAT",
    "MAX_FILE_BYTES",
    "ROLES",
    "SIZE_CAPS",
    "VERSION",
    "WALLS",
    "WORLD_SIZE",
    "Body",
    "Joint",
    "Level",
    "LevelError",
    "Motor",
    "Solution",
    "Thruster",
    "dumps",
    "joint_components",
    "load",
    "loads",
    "polygon_area",
    "save",
    "to_dict",
    "validate",
]

FORMAT = "cicrl-kinetix-level"
VERSION = 1
SIZE_CAPS = {"S": (3, 1, 1), "M": (5, 2, 2), "L": (12, 6, 2)}
MAX_VERTICES = 8
MIN_POLYGON_AREA = 1e-4
MAX_NAME = 64
MAX_DESCRIPTION = 500
MAX_CATEGORY = 32
MAX_RULES = 16
MAX_REASON = 200
_CATEGORY = re.compile(r"^[a-z_]+$")
#: Largest level file (or text) the loader reads.
MAX_FILE_BYTES = 2**20
_NAME = re.compile(r"[A-Za-z0-9_-]+")
_ANGLE = (-2 * math.pi, 2 * math.pi)

#: Bounds ``(low, high)`` of every bounded physical quantity of the format (inclusive, except
#: ``joint_stiffness``'s open low end). The physics engine is numerically safe on all of them.
BOUNDS: dict[str, tuple[float, float]] = {
    "physics.gravity": (0.0, 100.0),
    "physics.thruster_power": (0.0, 1000.0),
    "physics.motor_power": (0.0, 100000.0),
    "physics.motor_speed": (0.0, 100.0),
    "physics.joint_stiffness": (0.0, 1.0),
    "physics.base_friction": (0.0, 10.0),
    "body.position": (0.0, WORLD_SIZE),
    "body.vertex": (-5.0, 5.0),
    "body.radius": (0.01, WORLD_SIZE / 2),
    "body.angle": _ANGLE,
    "body.density": (0.01, 100.0),
    "body.friction": (0.0, 10.0),
    "body.restitution": (0.0, 1.0),
    "joint.anchor": (-1.0, WORLD_SIZE + 1.0),
    "motor.speed": (-10.0, 10.0),
    "motor.power": (0.01, 10.0),
    "joint.limits": (-math.pi, math.pi),
    "thruster.position": (-5.0, 5.0),
    "thruster.angle": _ANGLE,
    "thruster.power": (0.01, 10.0),
}


class LevelError(ValueError):
    """A level file or level object is invalid; the message names the source and field."""


@dataclass(frozen=True)
class Body:
    """A rigid body: a convex polygon or a circle (see the module docstring for fields)."""

    id: str
    shape: str
    position: tuple[float, float]
    vertices: tuple[tuple[float, float], ...] | None = None
    radius: float | None = None
    angle: float = 0.0
    density: float = 1.0
    friction: float = 1.0
    restitution: float = 0.0
    fixed: bool = False
    role: str = "neutral"


@dataclass(frozen=True)
class Motor:
    """A motor on a revolute joint, driven by motor action ``slot``."""

    slot: int
    speed: float = 1.0
    power: float = 1.0


@dataclass(frozen=True)
class Joint:
    """A revolute (hinge, optionally motorised and limited) or fixed joint between bodies ``a`` and ``b``."""

    type: str
    a: str
    b: str
    anchor: tuple[float, float]
    motor: Motor | None = None
    limits: tuple[float, float] | None = None


@dataclass(frozen=True)
class Thruster:
    """A thruster on ``body`` at a body-frame ``position`` pushing towards body-frame ``angle``."""

    body: str
    position: tuple[float, float]
    slot: int
    angle: float = 0.0
    power: float = 1.0


@dataclass(frozen=True)
class Solution:
    """A stored solution: an action list (each held ``repeat`` steps) or a named controller.

    ``params`` of a loaded or validated level hold every parameter of the controller, defaults
    filled in (see :mod:`cicrl_bench.kinetix.controller_params`).
    """

    actions: tuple[tuple[float, ...], ...] | None = None
    repeat: int = 1
    controller: str | None = None
    params: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Level:
    """A whole level. Build one from code and pass it to :func:`validate`, or :func:`load` a file."""

    name: str
    description: str
    size: str
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...] = ()
    thrusters: tuple[Thruster, ...] = ()
    walls: tuple[str, ...] = WALLS
    physics: GlobalPhysics = field(default_factory=GlobalPhysics)
    solution: Solution | None = None
    category: str | None = None
    feasibility: tuple[Rule, ...] = ()

    def body_index(self, body_id: str) -> int:
        """The index of the body called ``body_id``."""
        for i, b in enumerate(self.bodies):
            if b.id == body_id:
                return i
        raise KeyError(body_id)


# ----------------------------------------------------------------------------- validation helpers


class _Checker:
    """Field checks that raise :class:`LevelError` naming ``source`` and the field path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, problem: str) -> NoReturn:
        raise LevelError(f"{self.source}: {path}: {problem}" if path else f"{self.source}: {problem}")

    def obj(self, value, path, required, optional=()) -> dict:
        if not isinstance(value, dict):
            self.fail(
                path,
                f"must be an object, got {_kind(value)}" if path else f"a level is a JSON object, got {_kind(value)}",
            )
        self.unique_keys(value, path)
        for key in value:
            if key not in required and key not in optional:
                allowed = ", ".join(sorted((*required, *optional))) or "none"
                self.fail(_key_path(path, key), f"unknown key (allowed: {allowed})")
        for key in required:
            if key not in value:
                self.fail(_join(path, key), "missing required field")
        return value

    def unique_keys(self, value, path):
        duplicates = getattr(value, "duplicates", ())
        if duplicates:
            self.fail(_key_path(path, duplicates[0]), "duplicate key (JSON objects may not repeat a key)")

    def number(self, value, path, bounds=None, *, lo_open=False, nonzero=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"must be a number, got {_kind(value)}")
        if not _finite(value):
            self.fail(
                path,
                f"must be finite, got {value!r}" if isinstance(value, float) else f"must be finite, got {_kind(value)}",
            )
        if bounds is not None:
            lo, hi = bounds
            if value <= lo if lo_open else value < lo:
                self.fail(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {value!r}")
            if value > hi:
                self.fail(path, f"must be <= {hi:g}, got {value!r}")
        if nonzero and value == 0:
            self.fail(path, "must be non-zero, got 0")
        return float(value)

    def integer(self, value, path, lo, hi) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, f"must be an integer, got {_kind(value)}")
        if not lo <= value <= hi:
            self.fail(
                path,
                f"must be in {lo}..{hi}, got {value!r}"
                if abs(value) < 10**18
                else f"must be in {lo}..{hi}, got {_kind(value)}",
            )
        return value

    def boolean(self, value, path) -> bool:
        if not isinstance(value, bool):
            self.fail(path, f"must be true or false, got {_kind(value)}")
        return value

    def string(self, value, path, *, pattern=None, choices=None, max_len=None) -> str:
        if not isinstance(value, str):
            self.fail(path, f"must be a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            self.fail(path, f"must be one of {', '.join(map(repr, choices))}, got {_kind(value)}")
        if max_len is not None and len(value) > max_len:
            self.fail(path, f"must have at most {max_len} characters, got {len(value)}")
        if pattern is not None and not pattern.fullmatch(value):
            self.fail(path, f"must match [A-Za-z0-9_-]+, got {_kind(value)}")
        return value

    def array(self, value, path, *, min_len=0, max_len=None) -> list:
        if not isinstance(value, (list, tuple)):
            self.fail(path, f"must be an array, got {_kind(value)}")
        if len(value) < min_len:
            self.fail(path, f"must have at least {min_len} entries, got {len(value)}")
        if max_len is not None and len(value) > max_len:
            self.fail(path, f"must have at most {max_len} entries, got {len(value)}")
        return list(value)

    def vec2(self, value, path, bounds=None) -> tuple[float, float]:
        x, y = self.array(value, path, min_len=2, max_len=2)
        return self.number(x, f"{path}[0]", bounds), self.number(y, f"{path}[1]", bounds)

    def action(self, value, path) -> tuple[float, ...]:
        row = self.array(value, path, min_len=ACTION_SIZE, max_len=ACTION_SIZE)
        return tuple(self.number(v, f"{path}[{j}]", (ACTION_LOW[j], ACTION_HIGH[j])) for j, v in enumerate(row))


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _key_path(path: str, key: str) -> str:
    """``path.key``, or ``path["key"]`` (JSON-quoted, cut to 40 characters) for a key that is not an identifier."""
    if _IDENTIFIER.fullmatch(key) and len(key) <= 40:
        return _join(path, key)
    return f"{path}[{json.dumps(key if len(key) <= 40 else key[:37] + '...')}]"


class _JSONObject(dict):
    """A parsed JSON object that remembers the keys the text repeated (``json`` keeps the last silently)."""

    def __init__(self, pairs):
        super().__init__(pairs)
        seen: set[str] = set()
        self.duplicates = []
        for k, _ in pairs:
            if k in seen:
                self.duplicates.append(k)
            seen.add(k)


def _finite(value: int | float) -> bool:
    """Whether a JSON number is finite as a float (an integer literal may be too large for one)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _kind(value) -> str:
    """A short description of a JSON value for messages (long values are cut)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, int) and not _finite(value):
        return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    if isinstance(value, (int, float)):
        return f"number {value!r}"
    if isinstance(value, str):
        return f"string {value!r}" if len(value) <= 40 else f"string {value[:37]!r}... ({len(value)} characters)"
    if isinstance(value, (list, tuple)):
        return "array"
    if isinstance(value, dict):
        return "object"
    return type(value).__name__


def _polygon_problem(vertices: tuple[tuple[float, float], ...]) -> str | None:
    """Why ``vertices`` is not a strictly convex simple polygon, or None if it is."""
    n = len(vertices)
    crosses = []
    turning = 0.0
    for i in range(n):
        (x0, y0), (x1, y1), (x2, y2) = vertices[i - 1], vertices[i], vertices[(i + 1) % n]
        e1 = (x1 - x0, y1 - y0)
        e2 = (x2 - x1, y2 - y1)
        if math.hypot(*e1) < 1e-9:
            return f"vertices {(i - 1) % n} and {i} coincide"
        crosses.append(e1[0] * e2[1] - e1[1] * e2[0])
        turning += math.atan2(crosses[-1], e1[0] * e2[0] + e1[1] * e2[1])
    scale = max(math.hypot(x, y) for x, y in vertices) ** 2
    for i, c in enumerate(crosses):
        if abs(c) <= 1e-9 * scale:
            return f"degenerate polygon: vertex {i} is collinear with its neighbours"
    if not (all(c > 0 for c in crosses) or all(c < 0 for c in crosses)):
        return "polygon is not convex"
    if abs(abs(turning) - 2 * math.pi) > 1e-6:
        return "polygon is self-intersecting (it winds more than once)"
    area = abs(polygon_area(vertices))
    if area < MIN_POLYGON_AREA:
        return f"degenerate polygon: area {area:.3g} m² < {MIN_POLYGON_AREA:g}"
    return None


def polygon_area(vertices) -> float:
    """Signed area of a polygon (positive when counter-clockwise)."""
    n = len(vertices)
    return 0.5 * sum(
        vertices[i][0] * vertices[(i + 1) % n][1] - vertices[(i + 1) % n][0] * vertices[i][1] for i in range(n)
    )


def joint_components(n: int, pairs) -> list[int]:
    """Connected-component label of each of ``n`` bodies under the joint ``pairs``."""
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs:
        parent[root(a)] = root(b)
    return [root(i) for i in range(n)]


# ----------------------------------------------------------------------------- parsing


def _parse_physics(c: _Checker, value, path) -> GlobalPhysics:
    keys = [f.name for f in fields(GlobalPhysics)]
    c.obj(value, path, (), keys)
    defaults = GlobalPhysics()
    return GlobalPhysics(
        **{
            k: c.number(value[k], f"{path}.{k}", BOUNDS[f"physics.{k}"], lo_open=k == "joint_stiffness")
            if k in value
            else getattr(defaults, k)
            for k in keys
        }
    )


def _parse_body(c: _Checker, value, path) -> Body:
    c.obj(
        value,
        path,
        ("id", "shape", "position"),
        ("vertices", "radius", "angle", "density", "friction", "restitution", "fixed", "role"),
    )
    body_id = c.string(value["id"], f"{path}.id", pattern=_NAME, max_len=MAX_NAME)
    shape = c.string(value["shape"], f"{path}.shape", choices=("polygon", "circle"))
    vertices = radius = None
    if shape == "polygon":
        if "radius" in value:
            c.fail(f"{path}.radius", "not allowed for a polygon (circles only)")
        if "vertices" not in value:
            c.fail(f"{path}.vertices", "missing required field (polygons need vertices)")
        items = c.array(value["vertices"], f"{path}.vertices", min_len=3, max_len=MAX_VERTICES)
        vertices = tuple(c.vec2(v, f"{path}.vertices[{i}]", BOUNDS["body.vertex"]) for i, v in enumerate(items))
        problem = _polygon_problem(vertices)
        if problem:
            c.fail(f"{path}.vertices", problem)
    else:
        if "vertices" in value:
            c.fail(f"{path}.vertices", "not allowed for a circle (polygons only)")
        if "radius" not in value:
            c.fail(f"{path}.radius", "missing required field (circles need a radius)")
        radius = c.number(value["radius"], f"{path}.radius", BOUNDS["body.radius"])
    d = Body(id="", shape="circle", position=(0.0, 0.0))
    return Body(
        id=body_id,
        shape=shape,
        position=c.vec2(value["position"], f"{path}.position", BOUNDS["body.position"]),
        vertices=vertices,
        radius=radius,
        angle=c.number(value.get("angle", d.angle), f"{path}.angle", BOUNDS["body.angle"]),
        density=c.number(value.get("density", d.density), f"{path}.density", BOUNDS["body.density"]),
        friction=c.number(value.get("friction", d.friction), f"{path}.friction", BOUNDS["body.friction"]),
        restitution=c.number(
            value.get("restitution", d.restitution), f"{path}.restitution", BOUNDS["body.restitution"]
        ),
        fixed=c.boolean(value.get("fixed", d.fixed), f"{path}.fixed"),
        role=c.string(value.get("role", d.role), f"{path}.role", choices=ROLES),
    )


def _body_ref(c: _Checker, value, path, ids: dict[str, Body]) -> str:
    ref = c.string(value, path)
    if ref not in ids:
        c.fail(path, f"no body with id {_kind(ref)[7:]}")
    return ref


def _parse_joint(c: _Checker, value, path, ids: dict[str, Body]) -> Joint:
    c.obj(value, path, ("type", "a", "b", "anchor"), ("motor", "limits"))
    jtype = c.string(value["type"], f"{path}.type", choices=("revolute", "fixed"))
    a, b = (_body_ref(c, value[key], f"{path}.{key}", ids) for key in ("a", "b"))
    if a == b:
        c.fail(f"{path}.b", f"a joint needs two different bodies, both are {a!r}")
    if ids[a].fixed and ids[b].fixed:
        c.fail(path, f"joins two fixed bodies {a!r} and {b!r}")
    motor = limits = None
    if jtype == "fixed":
        for key in ("motor", "limits"):
            if key in value:
                c.fail(f"{path}.{key}", "not allowed for a fixed joint (revolute only)")
    else:
        if "motor" in value:
            m = c.obj(value["motor"], f"{path}.motor", ("slot",), ("speed", "power"))
            motor = Motor(
                slot=c.integer(m["slot"], f"{path}.motor.slot", 0, NUM_MOTOR_SLOTS - 1),
                speed=c.number(m.get("speed", 1.0), f"{path}.motor.speed", BOUNDS["motor.speed"], nonzero=True),
                power=c.number(m.get("power", 1.0), f"{path}.motor.power", BOUNDS["motor.power"]),
            )
        if "limits" in value:
            lo, hi = c.vec2(value["limits"], f"{path}.limits", BOUNDS["joint.limits"])
            if not lo <= 0.0 <= hi or lo >= hi:
                c.fail(f"{path}.limits", f"must satisfy lo <= 0 <= hi and lo < hi, got [{lo!r}, {hi!r}]")
            limits = (lo, hi)
    return Joint(
        type=jtype,
        a=a,
        b=b,
        anchor=c.vec2(value["anchor"], f"{path}.anchor", BOUNDS["joint.anchor"]),
        motor=motor,
        limits=limits,
    )


def _parse_thruster(c: _Checker, value, path, ids: dict[str, Body]) -> Thruster:
    c.obj(value, path, ("body", "position", "slot"), ("angle", "power"))
    ref = _body_ref(c, value["body"], f"{path}.body", ids)
    if ids[ref].fixed:
        c.fail(f"{path}.body", f"body {ref!r} is fixed; a thruster needs a body that can move")
    return Thruster(
        body=ref,
        position=c.vec2(value["position"], f"{path}.position", BOUNDS["thruster.position"]),
        slot=c.integer(value["slot"], f"{path}.slot", 0, NUM_THRUSTER_SLOTS - 1),
        angle=c.number(value.get("angle", 0.0), f"{path}.angle", BOUNDS["thruster.angle"]),
        power=c.number(value.get("power", 1.0), f"{path}.power", BOUNDS["thruster.power"]),
    )


def _parse_param(c: _Checker, spec: Param, value, path, ids: dict[str, Body]):
    """One controller parameter checked against its declared :class:`Param`."""
    bounds = None if spec.lo is None or spec.hi is None else (spec.lo, spec.hi)
    if spec.kind == "number":
        return c.number(value, path, bounds)
    if spec.kind == "count":
        return c.integer(value, path, int(spec.lo or 0), int(spec.hi or 0))
    if spec.kind == "thruster_slot":
        return c.integer(value, path, 0, NUM_THRUSTER_SLOTS - 1)
    if spec.kind == "body":
        return _body_ref(c, value, path, ids)
    if spec.kind == "action":
        return list(c.action(value, path))
    if spec.kind == "actions":
        items = c.array(value, path, min_len=1, max_len=EPISODE_STEPS)
        return [list(c.action(a, f"{path}[{i}]")) for i, a in enumerate(items)]
    if spec.kind == "path":
        items = c.array(value, path, min_len=2, max_len=MAX_PATH_POINTS)
        points = [list(c.vec2(p, f"{path}[{i}]", bounds)) for i, p in enumerate(items)]
        for i in range(1, len(points)):
            if points[i][0] <= points[i - 1][0]:
                c.fail(
                    f"{path}[{i}][0]",
                    f"x must increase along the path, got {points[i][0]!r} after {points[i - 1][0]!r}",
                )
        return points
    raise AssertionError(f"unknown parameter kind {spec.kind!r}")


def _parse_solution(c: _Checker, value, path, ids: dict[str, Body]) -> Solution:
    c.obj(value, path, (), ("actions", "repeat", "controller", "params"))
    if ("actions" in value) == ("controller" in value):
        c.fail(path, "must have exactly one of 'actions' or 'controller'")
    if "actions" in value:
        if "params" in value:
            c.fail(f"{path}.params", "only allowed with 'controller'")
        repeat = c.integer(value.get("repeat", 1), f"{path}.repeat", 1, EPISODE_STEPS)
        items = c.array(value["actions"], f"{path}.actions", min_len=1, max_len=EPISODE_STEPS)
        if len(items) * repeat > EPISODE_STEPS:
            c.fail(f"{path}.actions", f"{len(items)} entries × repeat {repeat} exceed the {EPISODE_STEPS}-step episode")
        actions = tuple(c.action(a, f"{path}.actions[{i}]") for i, a in enumerate(items))
        return Solution(actions=actions, repeat=repeat)
    if "repeat" in value:
        c.fail(f"{path}.repeat", "only allowed with 'actions'")
    name = c.string(value["controller"], f"{path}.controller")
    if name not in CONTROLLER_PARAMS:
        known = ", ".join(sorted(CONTROLLER_PARAMS))
        c.fail(f"{path}.controller", f"unknown controller {_kind(name)[7:]} (known: {known})")
    specs = CONTROLLER_PARAMS[name]
    given = c.obj(value.get("params", {}), f"{path}.params", (), tuple(specs))
    params: dict[str, Any] = {}
    for key, spec in specs.items():
        where = f"{path}.params.{key}"
        if key in given:
            params[key] = _parse_param(c, spec, given[key], where, ids)
        elif spec.default is None:
            c.fail(where, f"missing required parameter of controller {name!r}")
        else:
            params[key] = spec.default
    return Solution(controller=name, params=params)


def _parse_feasibility(c: _Checker, value, path, ids: dict[str, Body], joints: tuple[Joint, ...]) -> tuple[Rule, ...]:
    rules = []
    for i, item in enumerate(c.array(value, path, max_len=MAX_RULES)):
        where = f"{path}[{i}]"
        c.obj(item, where, ("quantity", "reason"), ("body", "min", "max"))
        name = c.string(item["quantity"], f"{where}.quantity", choices=QUANTITIES)
        body = None
        if name in BODY_QUANTITIES:
            if "body" not in item:
                c.fail(f"{where}.body", f"missing required field (quantity {name!r} is per body)")
            body = _body_ref(c, item["body"], f"{where}.body", ids)
            if name in MOTOR_QUANTITIES and sum(j.b == body and j.motor is not None for j in joints) != 1:
                c.fail(f"{where}.body", f"{name} needs the b of exactly one motorised joint, got {body!r}")
        elif "body" in item:
            c.fail(f"{where}.body", f"not allowed for quantity {name!r} (it is not per body)")
        lo = c.number(item["min"], f"{where}.min") if "min" in item else None
        hi = c.number(item["max"], f"{where}.max") if "max" in item else None
        if lo is None and hi is None:
            c.fail(where, "needs at least one of 'min' and 'max'")
        if lo is not None and hi is not None and lo > hi:
            c.fail(f"{where}.max", f"must be >= min {lo!r}, got {hi!r}")
        reason = c.string(item["reason"], f"{where}.reason", max_len=MAX_REASON)
        if not reason.strip() or "\n" in reason or "\r" in reason:
            c.fail(f"{where}.reason", "must be one non-empty line")
        rules.append(Rule(quantity=name, body=body, min=lo, max=hi, reason=reason))
    return tuple(rules)


def _from_dict(data, source: str) -> Level:
    c = _Checker(source)
    c.obj(
        data,
        "",
        ("format", "version", "name", "description", "size", "bodies"),
        ("category", "walls", "physics", "joints", "thrusters", "solution", "feasibility"),
    )
    if data["format"] != FORMAT:
        c.fail("format", f"must be {FORMAT!r}, got {_kind(data['format'])}")
    if isinstance(data["version"], bool) or data["version"] != VERSION:
        shown = (
            data["version"]
            if isinstance(data["version"], int) and abs(data["version"]) < 10**18
            else _kind(data["version"])
        )
        c.fail("version", f"unsupported version {shown} (this reader knows version {VERSION})")
    name = c.string(data["name"], "name", pattern=_NAME, max_len=MAX_NAME)
    description = c.string(data["description"], "description", max_len=MAX_DESCRIPTION)
    if not description.strip() or "\n" in description or "\r" in description:
        c.fail("description", "must be one non-empty line")
    size = c.string(data["size"], "size", choices=tuple(SIZE_CAPS))
    category = None
    if "category" in data:
        category = c.string(data["category"], "category", max_len=MAX_CATEGORY)
        if not _CATEGORY.match(category):
            c.fail("category", f"must match [a-z_]+, got {_kind(category)}")
    max_bodies, max_joints, max_thrusters = SIZE_CAPS[size]

    walls = tuple(
        c.string(w, f"walls[{i}]", choices=WALLS)
        for i, w in enumerate(c.array(data.get("walls", list(WALLS)), "walls", max_len=len(WALLS)))
    )
    if len(set(walls)) != len(walls):
        c.fail("walls", f"repeated entry in {list(walls)}")
    physics = _parse_physics(c, data["physics"], "physics") if "physics" in data else GlobalPhysics()

    items = c.array(data["bodies"], "bodies", min_len=2, max_len=max_bodies)
    bodies = tuple(_parse_body(c, b, f"bodies[{i}]") for i, b in enumerate(items))
    ids: dict[str, Body] = {}
    for i, b in enumerate(bodies):
        if b.id in ids:
            c.fail(f"bodies[{i}].id", f"duplicate id {b.id!r}")
        ids[b.id] = b
    for role in ("green", "blue"):
        if not any(b.role == role for b in bodies):
            c.fail("bodies", f"needs at least one {role} body")

    items = c.array(data.get("joints", []), "joints", max_len=max_joints)
    joints = tuple(_parse_joint(c, j, f"joints[{i}]", ids) for i, j in enumerate(items))
    index = {b.id: i for i, b in enumerate(bodies)}
    comp = joint_components(len(bodies), [(index[j.a], index[j.b]) for j in joints])
    for g in (i for i, b in enumerate(bodies) if b.role == "green"):
        for k in (i for i, b in enumerate(bodies) if b.role == "blue"):
            if comp[g] == comp[k]:
                c.fail(
                    "joints",
                    f"green body {bodies[g].id!r} and blue body {bodies[k].id!r} are joined "
                    "(jointed bodies never collide, so they could never touch)",
                )

    items = c.array(data.get("thrusters", []), "thrusters", max_len=max_thrusters)
    thrusters = tuple(_parse_thruster(c, t, f"thrusters[{i}]", ids) for i, t in enumerate(items))
    solution = _parse_solution(c, data["solution"], "solution", ids) if "solution" in data else None
    feasibility = (
        _parse_feasibility(c, data["feasibility"], "feasibility", ids, joints) if "feasibility" in data else ()
    )
    return Level(
        name=name,
        description=description,
        size=size,
        bodies=bodies,
        joints=joints,
        thrusters=thrusters,
        walls=walls,
        physics=physics,
        solution=solution,
        category=category,
        feasibility=feasibility,
    )


# ----------------------------------------------------------------------------- public API


def loads(text: str | bytes, source: str = "<string>") -> Level:
    """Parse and validate level JSON ``text`` (a string, or UTF-8 bytes); errors name ``source`` and the field."""
    if isinstance(text, (bytes, bytearray)):
        if len(text) > MAX_FILE_BYTES:
            raise LevelError(f"{source}: level text of {len(text)} bytes exceeds {MAX_FILE_BYTES} bytes")
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as e:
            raise LevelError(f"{source}: not UTF-8 text: {e.reason} at byte {e.start}") from None
    if not isinstance(text, str):
        raise TypeError(f"text must be a string or bytes, got {type(text).__name__}")
    if len(text) > MAX_FILE_BYTES:
        raise LevelError(f"{source}: level text of {len(text)} characters exceeds {MAX_FILE_BYTES}")
    try:
        data = json.loads(text, object_pairs_hook=_JSONObject)
    except json.JSONDecodeError as e:
        raise LevelError(f"{source}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except RecursionError:
        raise LevelError(f"{source}: invalid JSON: nested too deeply") from None
    except ValueError as e:  # e.g. an integer literal longer than Python reads
        raise LevelError(f"{source}: invalid JSON: {str(e).split(';')[0]}") from None
    return _from_dict(data, source)


def load(path: str | Path) -> Level:
    """Read and validate the level file at ``path``."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise LevelError(f"{path}: cannot read level file: {e.strerror or e}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise LevelError(f"{path}: level file exceeds {MAX_FILE_BYTES} bytes")
    return loads(raw, source=str(path))


def to_dict(level: Level) -> dict[str, Any]:
    """The JSON object for ``level``, every field written out (the inverse of parsing)."""
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "name": level.name,
        "description": level.description,
        "size": level.size,
        **({"category": level.category} if level.category is not None else {}),
        "walls": list(level.walls),
        "physics": {f.name: getattr(level.physics, f.name) for f in fields(GlobalPhysics)},
        "bodies": [],
        "joints": [],
        "thrusters": [],
    }
    for b in level.bodies:
        d: dict[str, Any] = {"id": b.id, "shape": b.shape}
        if b.shape == "polygon":
            d["vertices"] = [list(v) for v in b.vertices or ()]
        else:
            d["radius"] = b.radius
        d.update(
            position=list(b.position),
            angle=b.angle,
            density=b.density,
            friction=b.friction,
            restitution=b.restitution,
            fixed=b.fixed,
            role=b.role,
        )
        out["bodies"].append(d)
    for j in level.joints:
        d = {"type": j.type, "a": j.a, "b": j.b, "anchor": list(j.anchor)}
        if j.motor is not None:
            d["motor"] = {"slot": j.motor.slot, "speed": j.motor.speed, "power": j.motor.power}
        if j.limits is not None:
            d["limits"] = list(j.limits)
        out["joints"].append(d)
    for t in level.thrusters:
        out["thrusters"].append(
            {"body": t.body, "position": list(t.position), "angle": t.angle, "slot": t.slot, "power": t.power}
        )
    s = level.solution
    if s is not None:
        if s.actions is not None:
            out["solution"] = {"actions": [list(a) for a in s.actions], "repeat": s.repeat}
        else:
            out["solution"] = {"controller": s.controller, "params": s.params}
    if level.feasibility:
        out["feasibility"] = [r.to_json() for r in level.feasibility]
    return out


def dumps(level: Level) -> str:
    """``level`` as JSON text, one body/joint/thruster per line for readable diffs."""
    d = to_dict(level)
    lines = ["{"]
    items = list(d.items())
    for k, (key, value) in enumerate(items):
        comma = "," if k < len(items) - 1 else ""
        if key in ("bodies", "joints", "thrusters", "feasibility") and value:
            lines.append(f"  {json.dumps(key)}: [")
            lines += [
                f"    {json.dumps(v, allow_nan=False)}{',' if i < len(value) - 1 else ''}" for i, v in enumerate(value)
            ]
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value, allow_nan=False)}{comma}")
    lines.append("}")
    return "\n".join(lines) + "\n"


def validate(level: Level, source: str = "<level>") -> Level:
    """Check a :class:`Level` built in code exactly as a file would be; return the canonical level."""
    try:
        text = json.dumps(to_dict(level), allow_nan=True)
    except (TypeError, AttributeError, ValueError, RecursionError) as e:
        raise LevelError(f"{source}: not serialisable as a level: {e}") from None
    return _from_dict(json.loads(text, object_pairs_hook=_JSONObject), source)


def save(level: Level, path: str | Path) -> None:
    """Validate ``level`` and write it to ``path`` so that :func:`load` gives it back equal."""
    validate(level, str(path))
    Path(path).write_text(dumps(level), encoding="utf-8")
