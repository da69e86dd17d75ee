"""Kinetix-NS levels: the scene model and its JSON file format (load, save, validate).

A level is a 5 m × 5 m world (x right, y up, metres, radians counter-clockwise, origin at the
bottom-left corner) with a static floor whose top is at ``y = 0.4`` and optional static walls
just outside the view. It holds rigid bodies, joints between them and thrusters on them. The
task: make a green body touch a blue one (+1, episode ends) without a green body touching a
red one (−1, episode ends).

File format, version 1 (UTF-8 JSON object; every key below, unknown keys are errors)::

    {
      "format": "cicrl-kinetix-level",   required, exactly this string
      "version": 1,                      required, exactly 1
      "name": "example_car",             required, [A-Za-z0-9_-]+
      "description": "one line",         required, non-empty, no line breaks
      "size": "M",                       required, "S" | "M" | "L" (caps on counts, below)
      "walls": ["left", "right", "ceiling"],
                                         optional, default all three; any subset, no repeats
      "physics": {...},                  optional, the level's default physics (below)
      "bodies": [...],                   required, 2+ bodies, ≥ 1 green and ≥ 1 blue
      "joints": [...],                   optional, default []
      "thrusters": [...],                optional, default []
      "solution": {...}                  optional, a known way to solve the level (below)
    }

Size caps (bodies, joints, thrusters), as the anchor's S/M/L environment sizes allow besides
floor and walls: ``S`` (3, 1, 1), ``M`` (5, 2, 2), ``L`` (12, 6, 2).

``physics`` (every key optional; defaults are the anchor engine's; these apply when no physics
profile is in force, e.g. while designing a level or replaying its solution — the benchmark's
schedules always impose a profile, see :mod:`cicrl_bench.kinetix.physics`)::

    "gravity": 9.81          m/s², >= 0, <= 100
    "thruster_power": 10.0   m/s² per unit thruster power, >= 0
    "motor_power": 900.0     rad/s² per unit motor power, >= 0
    "motor_speed": 6.0       rad/s per unit motor speed, >= 0
    "joint_stiffness": 0.6   in (0, 1]
    "base_friction": 0.4     >= 0

``bodies[i]``::

    "id": "chassis"          required, unique, [A-Za-z0-9_-]+; joints and thrusters use it
    "shape": "polygon"       required, "polygon" | "circle"
    "vertices": [[x, y], ...] polygon only, required: 3–8 vertices in metres in the body's
                             frame (relative to "position", before "angle"); either winding;
                             strictly convex (no repeated or collinear consecutive vertices),
                             area >= 1e-4 m², every |coordinate| <= 5
    "radius": 0.25           circle only, required, in (0, 2.5] m
    "position": [x, y]       required, the body frame's origin in the world, in [0, 5]²
    "angle": 0.0             optional, radians, default 0
    "density": 1.0           optional, kg/m², > 0, default 1
    "friction": 1.0          optional, >= 0, default 1 (contact: base · f_i · f_j)
    "restitution": 0.0       optional, in [0, 1], default 0
    "fixed": false           optional, default false; fixed bodies never move
    "role": "neutral"        optional, "neutral" | "green" | "blue" | "red", default neutral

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
      "power": 1.0           optional, in (0, 10], default 1, multiplies motor_power
    }
    "limits": [lo, hi]       revolute only, optional: relative angle limits in radians,
                             measured from the starting pose, -π <= lo <= 0 <= hi <= π, lo < hi

``thrusters[k]`` (on a non-fixed body)::

    "body": "chassis"        required, a body id
    "position": [x, y]       required, in the body's frame, every |coordinate| <= 5
    "angle": 0.0             optional, default 0: the direction (body frame) it pushes towards
    "slot": 0                required, thruster action slot 0–1
    "power": 1.0             optional, in (0, 10], default 1, multiplies thruster_power

``solution`` — exactly one of the two forms:

* ``{"actions": [[m0, m1, m2, m3, t0, t1], ...], "repeat": 1}``: the action for each agent
  step (motors in [-1, 1], thrusters in [0, 1]); each entry is held for ``repeat`` (>= 1,
  default 1) steps; zeros after the list ends; at most 256 steps in total.
* ``{"controller": "name", "params": {...}}``: a scripted controller registered in
  :mod:`cicrl_bench.kinetix.simulator` (``params`` optional, default ``{}``). Loading checks
  that the controller is registered (register your own before loading a level that names it)
  and lets it check ``params``.

No JSON object may repeat a key, and every number must be finite as a float.

Errors are :class:`LevelError` (a ``ValueError``) and read ``"<file>: <field path>: <problem>"``,
e.g. ``levels/kinetix/car.json: bodies[3].friction: must be >= 0, got -1``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from cicrl_bench.kinetix.physics import GlobalPhysics

__all__ = [
    "EPISODE_STEPS",
    "FLOOR_TOP",
    "FORMAT",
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
    "load",
    "loads",
    "polygon_area",
    "save",
    "to_dict",
    "validate",
]

FORMAT = "cicrl-kinetix-level"
VERSION = 1
WORLD_SIZE = 5.0
FLOOR_TOP = 0.4
ROLES = ("neutral", "green", "blue", "red")
WALLS = ("left", "right", "ceiling")
SIZE_CAPS = {"S": (3, 1, 1), "M": (5, 2, 2), "L": (12, 6, 2)}
NUM_MOTOR_SLOTS = 4
NUM_THRUSTER_SLOTS = 2
MAX_VERTICES = 8
EPISODE_STEPS = 256
MIN_POLYGON_AREA = 1e-4
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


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
    """A stored solution: an action list (each held ``repeat`` steps) or a named controller."""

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

    def fail(self, path: str, problem: str):
        raise LevelError(f"{self.source}: {path}: {problem}" if path else f"{self.source}: {problem}")

    def obj(self, value, path, required, optional=()):
        if not isinstance(value, dict):
            self.fail(path, f"must be an object, got {_kind(value)}")
        self.unique_keys(value, path)
        for key in value:
            if key not in required and key not in optional:
                allowed = ", ".join(sorted((*required, *optional)))
                self.fail(_join(path, key), f"unknown key (allowed: {allowed})")
        for key in required:
            if key not in value:
                self.fail(_join(path, key), "missing required field")
        return value

    def unique_keys(self, value, path):
        duplicates = getattr(value, "duplicates", ())
        if duplicates:
            self.fail(_join(path, duplicates[0]), "duplicate key (JSON objects may not repeat a key)")

    def finite(self, value, path):
        if not _finite(value):
            self.fail(
                path,
                f"must be finite, got {value!r}" if isinstance(value, float) else f"must be finite, got {_kind(value)}",
            )

    def number(self, value, path, *, lo=None, hi=None, lo_open=False, nonzero=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"must be a number, got {_kind(value)}")
        self.finite(value, path)
        if lo is not None and (value <= lo if lo_open else value < lo):
            self.fail(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {value!r}")
        if hi is not None and value > hi:
            self.fail(path, f"must be <= {hi:g}, got {value!r}")
        if nonzero and value == 0:
            self.fail(path, "must be non-zero, got 0")
        return float(value)

    def integer(self, value, path, lo, hi) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, f"must be an integer, got {_kind(value)}")
        if not lo <= value <= hi:
            self.fail(path, f"must be in {lo}..{hi}, got {value!r}")
        return value

    def boolean(self, value, path) -> bool:
        if not isinstance(value, bool):
            self.fail(path, f"must be true or false, got {_kind(value)}")
        return value

    def string(self, value, path, *, pattern=None, choices=None) -> str:
        if not isinstance(value, str):
            self.fail(path, f"must be a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            self.fail(path, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        if pattern is not None and not pattern.match(value):
            self.fail(path, f"must match [A-Za-z0-9_-]+, got {value!r}")
        return value

    def array(self, value, path, *, min_len=0, max_len=None) -> list:
        if not isinstance(value, (list, tuple)):
            self.fail(path, f"must be an array, got {_kind(value)}")
        if len(value) < min_len:
            self.fail(path, f"must have at least {min_len} entries, got {len(value)}")
        if max_len is not None and len(value) > max_len:
            self.fail(path, f"must have at most {max_len} entries, got {len(value)}")
        return list(value)

    def vec2(self, value, path, *, lo=None, hi=None) -> tuple[float, float]:
        items = self.array(value, path, min_len=2, max_len=2)
        return tuple(self.number(v, f"{path}[{i}]", lo=lo, hi=hi) for i, v in enumerate(items))


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


class _JSONObject(dict):
    """A parsed JSON object that remembers the keys the text repeated (``json`` keeps the last silently)."""

    def __init__(self, pairs):
        super().__init__(pairs)
        keys = [k for k, _ in pairs]
        self.duplicates = [k for i, k in enumerate(keys) if k in keys[:i]]


def _plain(value):
    """``value`` with every parsed JSON object turned back into a plain ``dict``."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def _finite(value: int | float) -> bool:
    """Whether a JSON number is finite as a float (an integer literal may be too large for one)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _kind(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, int) and not _finite(value):
        return f"an integer of {len(str(abs(value)))} digits"
    if isinstance(value, (int, float)):
        return f"number {value!r}"
    if isinstance(value, str):
        return f"string {value!r}"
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


# ----------------------------------------------------------------------------- parsing


def _parse_physics(c: _Checker, value, path) -> GlobalPhysics:
    keys = [f.name for f in fields(GlobalPhysics)]
    c.obj(value, path, (), keys)
    bounds = {
        "gravity": dict(lo=0.0, hi=100.0),
        "thruster_power": dict(lo=0.0),
        "motor_power": dict(lo=0.0),
        "motor_speed": dict(lo=0.0),
        "joint_stiffness": dict(lo=0.0, lo_open=True, hi=1.0),
        "base_friction": dict(lo=0.0),
    }
    defaults = GlobalPhysics()
    return GlobalPhysics(
        **{k: c.number(value[k], f"{path}.{k}", **bounds[k]) if k in value else getattr(defaults, k) for k in keys}
    )


def _parse_body(c: _Checker, value, path) -> Body:
    c.obj(
        value,
        path,
        ("id", "shape", "position"),
        ("vertices", "radius", "angle", "density", "friction", "restitution", "fixed", "role"),
    )
    body_id = c.string(value["id"], f"{path}.id", pattern=_NAME)
    shape = c.string(value["shape"], f"{path}.shape", choices=("polygon", "circle"))
    vertices = radius = None
    if shape == "polygon":
        if "radius" in value:
            c.fail(f"{path}.radius", "not allowed for a polygon (circles only)")
        if "vertices" not in value:
            c.fail(f"{path}.vertices", "missing required field (polygons need vertices)")
        items = c.array(value["vertices"], f"{path}.vertices", min_len=3, max_len=MAX_VERTICES)
        vertices = tuple(c.vec2(v, f"{path}.vertices[{i}]", lo=-5.0, hi=5.0) for i, v in enumerate(items))
        problem = _polygon_problem(vertices)
        if problem:
            c.fail(f"{path}.vertices", problem)
    else:
        if "vertices" in value:
            c.fail(f"{path}.vertices", "not allowed for a circle (polygons only)")
        if "radius" not in value:
            c.fail(f"{path}.radius", "missing required field (circles need a radius)")
        radius = c.number(value["radius"], f"{path}.radius", lo=0.0, lo_open=True, hi=WORLD_SIZE / 2)
    d = Body(id="", shape="circle", position=(0.0, 0.0))
    return Body(
        id=body_id,
        shape=shape,
        position=c.vec2(value["position"], f"{path}.position", lo=0.0, hi=WORLD_SIZE),
        vertices=vertices,
        radius=radius,
        angle=c.number(value.get("angle", d.angle), f"{path}.angle"),
        density=c.number(value.get("density", d.density), f"{path}.density", lo=0.0, lo_open=True),
        friction=c.number(value.get("friction", d.friction), f"{path}.friction", lo=0.0),
        restitution=c.number(value.get("restitution", d.restitution), f"{path}.restitution", lo=0.0, hi=1.0),
        fixed=c.boolean(value.get("fixed", d.fixed), f"{path}.fixed"),
        role=c.string(value.get("role", d.role), f"{path}.role", choices=ROLES),
    )


def _parse_joint(c: _Checker, value, path, ids: dict[str, Body]) -> Joint:
    c.obj(value, path, ("type", "a", "b", "anchor"), ("motor", "limits"))
    jtype = c.string(value["type"], f"{path}.type", choices=("revolute", "fixed"))
    ends = []
    for key in ("a", "b"):
        ref = c.string(value[key], f"{path}.{key}")
        if ref not in ids:
            c.fail(f"{path}.{key}", f"no body with id {ref!r}")
        ends.append(ref)
    if ends[0] == ends[1]:
        c.fail(f"{path}.b", f"a joint needs two different bodies, both are {ends[0]!r}")
    if ids[ends[0]].fixed and ids[ends[1]].fixed:
        c.fail(path, f"joins two fixed bodies {ends[0]!r} and {ends[1]!r}")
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
                speed=c.number(m.get("speed", 1.0), f"{path}.motor.speed", lo=-10.0, hi=10.0, nonzero=True),
                power=c.number(m.get("power", 1.0), f"{path}.motor.power", lo=0.0, lo_open=True, hi=10.0),
            )
        if "limits" in value:
            lo, hi = c.vec2(value["limits"], f"{path}.limits", lo=-math.pi, hi=math.pi)
            if not lo <= 0.0 <= hi or lo >= hi:
                c.fail(f"{path}.limits", f"must satisfy lo <= 0 <= hi and lo < hi, got [{lo!r}, {hi!r}]")
            limits = (lo, hi)
    return Joint(
        type=jtype,
        a=ends[0],
        b=ends[1],
        anchor=c.vec2(value["anchor"], f"{path}.anchor", lo=-1.0, hi=WORLD_SIZE + 1.0),
        motor=motor,
        limits=limits,
    )


def _parse_thruster(c: _Checker, value, path, ids: dict[str, Body]) -> Thruster:
    c.obj(value, path, ("body", "position", "slot"), ("angle", "power"))
    ref = c.string(value["body"], f"{path}.body")
    if ref not in ids:
        c.fail(f"{path}.body", f"no body with id {ref!r}")
    if ids[ref].fixed:
        c.fail(f"{path}.body", f"body {ref!r} is fixed; a thruster needs a body that can move")
    return Thruster(
        body=ref,
        position=c.vec2(value["position"], f"{path}.position", lo=-5.0, hi=5.0),
        slot=c.integer(value["slot"], f"{path}.slot", 0, NUM_THRUSTER_SLOTS - 1),
        angle=c.number(value.get("angle", 0.0), f"{path}.angle"),
        power=c.number(value.get("power", 1.0), f"{path}.power", lo=0.0, lo_open=True, hi=10.0),
    )


def _parse_solution(c: _Checker, value, path) -> Solution:
    c.obj(value, path, (), ("actions", "repeat", "controller", "params"))
    if ("actions" in value) == ("controller" in value):
        c.fail(path, "must have exactly one of 'actions' or 'controller'")
    if "actions" in value:
        for key in ("params",):
            if key in value:
                c.fail(f"{path}.{key}", "only allowed with 'controller'")
        repeat = c.integer(value.get("repeat", 1), f"{path}.repeat", 1, EPISODE_STEPS)
        items = c.array(value["actions"], f"{path}.actions", min_len=1)
        if len(items) * repeat > EPISODE_STEPS:
            c.fail(f"{path}.actions", f"{len(items)} entries × repeat {repeat} exceed the {EPISODE_STEPS}-step episode")
        actions = []
        for i, a in enumerate(items):
            ap = f"{path}.actions[{i}]"
            row = c.array(a, ap, min_len=6, max_len=6)
            actions.append(
                tuple(
                    c.number(v, f"{ap}[{j}]", lo=-1.0 if j < NUM_MOTOR_SLOTS else 0.0, hi=1.0)
                    for j, v in enumerate(row)
                )
            )
        return Solution(actions=tuple(actions), repeat=repeat)
    if "repeat" in value:
        c.fail(f"{path}.repeat", "only allowed with 'actions'")
    name = c.string(value["controller"], f"{path}.controller", pattern=_NAME)
    params = value.get("params", {})
    if not isinstance(params, dict):
        c.fail(f"{path}.params", f"must be an object, got {_kind(params)}")
    _check_json_numbers(c, params, f"{path}.params")
    # The registry lives with the simulator, which imports this module; by the time a level
    # is parsed the package has imported both (and registered the shipped controllers).
    from cicrl_bench.kinetix.simulator import CONTROLLERS

    if name not in CONTROLLERS:
        c.fail(f"{path}.controller", f"unknown controller {name!r} (known: {', '.join(sorted(CONTROLLERS))})")
    try:
        CONTROLLERS[name](params)
    except ValueError as e:  # controllers name the bad parameter as solution.params.<key>
        c.fail("", str(e))
    return Solution(controller=name, params=_plain(params))


def _check_json_numbers(c: _Checker, value, path):
    if isinstance(value, dict):
        c.unique_keys(value, path)
        for k, v in value.items():
            _check_json_numbers(c, v, _join(path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_json_numbers(c, v, f"{path}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        c.finite(value, path)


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


def _from_dict(data, source: str) -> Level:
    c = _Checker(source)
    c.obj(
        data,
        "",
        ("format", "version", "name", "description", "size", "bodies"),
        ("walls", "physics", "joints", "thrusters", "solution"),
    )
    if data["format"] != FORMAT:
        c.fail("format", f"must be {FORMAT!r}, got {data['format']!r}")
    if isinstance(data["version"], bool) or data["version"] != VERSION:
        c.fail("version", f"unsupported version {data['version']!r} (this reader knows version {VERSION})")
    name = c.string(data["name"], "name", pattern=_NAME)
    description = c.string(data["description"], "description")
    if not description.strip() or "\n" in description or "\r" in description:
        c.fail("description", "must be one non-empty line")
    size = c.string(data["size"], "size", choices=tuple(SIZE_CAPS))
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
    solution = _parse_solution(c, data["solution"], "solution") if "solution" in data else None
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
    )


# ----------------------------------------------------------------------------- public API


def loads(text: str, source: str = "<string>") -> Level:
    """Parse and validate level JSON ``text``; errors name ``source`` and the field."""
    try:
        data = json.loads(text, object_pairs_hook=_JSONObject)
    except json.JSONDecodeError as e:
        raise LevelError(f"{source}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    return _from_dict(data, source)


def load(path: str | Path) -> Level:
    """Read and validate the level file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise LevelError(f"{path}: cannot read level file: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise LevelError(f"{path}: not UTF-8 text: {e.reason}") from None
    return loads(text, source=str(path))


def to_dict(level: Level) -> dict[str, Any]:
    """The JSON object for ``level``, every field written out (the inverse of parsing)."""
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "name": level.name,
        "description": level.description,
        "size": level.size,
        "walls": list(level.walls),
        "physics": {f.name: getattr(level.physics, f.name) for f in fields(GlobalPhysics)},
        "bodies": [],
        "joints": [],
        "thrusters": [],
    }
    for b in level.bodies:
        d: dict[str, Any] = {"id": b.id, "shape": b.shape}
        if b.shape == "polygon":
            d["vertices"] = [list(v) for v in b.vertices]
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
    return out


def dumps(level: Level) -> str:
    """``level`` as JSON text, one body/joint/thruster per line for readable diffs."""
    d = to_dict(level)
    lines = ["{"]
    items = list(d.items())
    for k, (key, value) in enumerate(items):
        comma = "," if k < len(items) - 1 else ""
        if key in ("bodies", "joints", "thrusters") and value:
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
        return _from_dict(json.loads(json.dumps(to_dict(level))), source)
    except (TypeError, AttributeError, ValueError) as e:
        if isinstance(e, LevelError):
            raise
        raise LevelError(f"{source}: not serialisable as a level: {e}") from None


def save(level: Level, path: str | Path) -> None:
    """Validate ``level`` and write it to ``path`` so that :func:`load` gives it back equal."""
    validate(level, str(path))
    Path(path).write_text(dumps(level), encoding="utf-8")
