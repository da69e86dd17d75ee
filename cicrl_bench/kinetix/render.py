"""Observations of a :class:`~cicrl_bench.kinetix.simulator.Simulation`: pixels and symbolic features.

Pixels (:class:`PixelRenderer`): the whole 5 m × 5 m world as an RGB ``uint8`` image, y up.
Background light grey, floor dark grey. Bodies are filled with their role colour — neutral grey,
green, blue, red — in a dark shade when fixed and a light one when they move, and outlined in
near-black *outside* their fill: every outline is drawn before every fill, so an outline never
covers a shape's fill and a shape thinner than a pixel still shows its colour. Circles at least
3 px wide carry a spoke in a darker shade of their fill so that rotation is visible. Joints are
dots at their pivot: a motor joint in its slot's colour (slots 0–3: yellow, magenta, cyan,
orange), a free hinge white, a fixed joint black. A thruster is a triangle pointing where it
pushes, in its slot's colour (purple, brown), brighter while firing. Static parts are drawn once
per episode. Frames are fresh, writable arrays that the caller owns.

Symbolic (:class:`SymbolicFeatures`): a float32 vector of fixed length :data:`SYMBOLIC_SIZE` made
of row blocks, absent entities all zeros (presence flag 0). Bodies are listed in level order,
at most 12 (the L cap) rows of :data:`BODY_FEATURES`::

    present, x, y, sin θ, cos θ, vx, vy, ω, is_circle, radius, n_vertices / 8,
    8 × (vx_i, vy_i) local vertices (zero-padded), role one-hot (neutral, green, blue, red),
    fixed, motor slots of attached motor joints (4 flags), slots of its thrusters (2 flags)

then 6 joint rows of :data:`JOINT_FEATURES`::

    present, pivot x, pivot y, is_fixed, has_motor, motor slot one-hot (4),
    motor direction (sign of speed), has_limits, sin and cos of the angle relative to the start,
    (index of a + 1) / 12, (index of b + 1) / 12

then 2 thruster rows of :data:`THRUSTER_FEATURES`::

    present, x, y, sin and cos of its world direction, slot one-hot (2), (body index + 1) / 12

Positions are metres, velocities m/s and rad/s. No physical parameter (gravity, powers,
friction, density, restitution, motor speeds) appears in either observation.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from gymnasium import spaces
from PIL import Image, ImageDraw

from cicrl_bench.kinetix.constants import FLOOR_TOP, ROLES, WORLD_SIZE
from cicrl_bench.kinetix.level import MAX_VERTICES, SIZE_CAPS, polygon_area
from cicrl_bench.kinetix.simulator import (
    ANGULAR_VELOCITY_BOUND,
    POSITION_BOUNDS,
    STATE_RECORD,
    VELOCITY_BOUND,
    Simulation,
)

__all__ = [
    "BODY_FEATURES",
    "JOINT_FEATURES",
    "SYMBOLIC_SIZE",
    "THRUSTER_FEATURES",
    "PixelRenderer",
    "SymbolicFeatures",
    "pixel_space",
    "symbolic_space",
]

MAX_BODIES, MAX_JOINTS, MAX_THRUSTERS = SIZE_CAPS["L"]
BODY_FEATURES = 11 + 2 * MAX_VERTICES + 4 + 1 + 4 + 2
JOINT_FEATURES = 15
THRUSTER_FEATURES = 8
SYMBOLIC_SIZE = MAX_BODIES * BODY_FEATURES + MAX_JOINTS * JOINT_FEATURES + MAX_THRUSTERS * THRUSTER_FEATURES

BACKGROUND = (235, 235, 235)
FLOOR = (70, 70, 70)
ROLE_COLOURS = {  # (moving, fixed)
    "neutral": ((165, 165, 165), (70, 70, 70)),
    "green": ((60, 200, 80), (20, 100, 35)),
    "blue": ((60, 110, 235), (25, 50, 125)),
    "red": ((230, 60, 60), (120, 25, 25)),
}
MOTOR_COLOURS = ((245, 210, 0), (210, 0, 210), (0, 210, 210), (255, 130, 0))
THRUSTER_COLOURS = ((130, 40, 230), (150, 90, 20))
OUTLINE = (20, 20, 20)

#: What the renderer keeps per body: state offset, polygon vertices and the same polygon grown by
#: one pixel for its outline (both None for a circle), circle radius in pixels, fill colour.
_BodyItem = tuple[
    int, "list[tuple[float, float]] | None", "list[tuple[float, float]] | None", float, tuple[int, int, int]
]


def pixel_space(image_size: int) -> spaces.Box:
    """The space of pixel observations of side ``image_size``."""
    return spaces.Box(0, 255, (image_size, image_size, 3), dtype=np.uint8)


def _grown(vertices: list[tuple[float, float]], margin: float) -> list[tuple[float, float]]:
    """The convex polygon ``vertices`` with every edge pushed ``margin`` outwards (mitred corners, capped)."""
    n = len(vertices)
    sign = 1.0 if polygon_area(vertices) > 0 else -1.0
    normals = []
    for i in range(n):
        (x0, y0), (x1, y1) = vertices[i], vertices[(i + 1) % n]
        length = math.hypot(x1 - x0, y1 - y0)
        normals.append((sign * (y1 - y0) / length, -sign * (x1 - x0) / length))
    out = []
    for i in range(n):
        (ax, ay), (bx, by) = normals[i - 1], normals[i]
        k = margin / max(1.0 + ax * bx + ay * by, 2.0 / 9.0)  # a miter at most 3 margins long
        x, y = vertices[i]
        out.append((x + k * (ax + bx), y + k * (ay + by)))
    return out


def _spoke_colour(colour: tuple[int, int, int]) -> tuple[int, int, int]:
    r, g, b = colour
    return (r * 3 // 5, g * 3 // 5, b * 3 // 5)


class PixelRenderer:
    """Draws one simulation at ``image_size`` × ``image_size`` pixels.

    The static scene (floor, fixed bodies) is drawn once. Each frame pastes it into a reused
    image, draws the outlines of the moving bodies, the fills of the fixed bodies again (so no
    moving outline covers them), the fills of the moving bodies, then joints and thrusters.
    """

    def __init__(self, sim: Simulation, image_size: int):
        self.sim = sim
        self.size = image_size
        self.scale = image_size / WORLD_SIZE
        self.mark = max(1.0, image_size / 80.0)
        self._spoke = max(1, int(self.mark))
        level = sim.level
        base = Image.new("RGB", (image_size, image_size), BACKGROUND)
        draw = ImageDraw.Draw(base)
        draw.rectangle([0, (WORLD_SIZE - FLOOR_TOP) * self.scale, image_size, image_size], fill=FLOOR)
        self._moving: list[_BodyItem] = []
        self._fixed: list[_BodyItem] = []
        for offset, spec in zip(sim.state_offset, level.bodies):
            colour = ROLE_COLOURS[spec.role][1 if spec.fixed else 0]
            local = None if spec.vertices is None else [(float(x), float(y)) for x, y in spec.vertices]
            radius = max(0.5, (spec.radius or 0.0) * self.scale)  # a circle always covers a pixel
            outline = None if local is None else _grown(local, 1.0 / self.scale)
            (self._fixed if spec.fixed else self._moving).append((offset, local, outline, radius, colour))
        for item in self._fixed:
            self._draw_body(draw, item, outline=True)
        for item in self._fixed:
            self._draw_body(draw, item, outline=False)
        index = {b.id: i for i, b in enumerate(level.bodies)}
        self._joints = []
        for j in level.joints:
            a = sim.bodies[index[j.a]]
            pivot = a.world_to_local(j.anchor)
            if j.type == "fixed":
                colour = (0, 0, 0)
            else:
                colour = MOTOR_COLOURS[j.motor.slot] if j.motor is not None else (255, 255, 255)
            self._joints.append((a, (pivot.x, pivot.y), colour))
        self._thrusters = []
        for t in level.thrusters:
            i = index[t.body]
            colour = THRUSTER_COLOURS[t.slot]
            firing = tuple(min(255, v + 110) for v in colour)
            self._thrusters.append((sim.bodies[i], sim.state_offset[i], t.position, t.angle, colour, firing))
        self._base = base
        self._image = base.copy()
        self._draw = ImageDraw.Draw(self._image)

    def _draw_body(self, draw: ImageDraw.ImageDraw, item: _BodyItem, *, outline: bool) -> None:
        """The outline (a one-pixel band around the shape) or the fill of one body."""
        offset, local, grown, r, colour = item
        angle, x, y = self.sim.state[offset : offset + 3]
        scale = self.scale
        c, s = math.cos(angle), math.sin(angle)
        if local is None:
            cx, cy = x * scale, (WORLD_SIZE - y) * scale
            if outline:
                draw.ellipse([cx - r - 1, cy - r - 1, cx + r + 1, cy + r + 1], fill=OUTLINE)
                return
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour, outline=colour)
            if r >= 1.5:
                draw.line([cx, cy, cx + r * c, cy - r * s], fill=_spoke_colour(colour), width=self._spoke)
            return
        shape = (grown if outline else local) or ()
        pts = [((x + lx * c - ly * s) * scale, (WORLD_SIZE - (y + lx * s + ly * c)) * scale) for lx, ly in shape]
        ink = OUTLINE if outline else colour
        draw.polygon(pts, fill=ink, outline=ink)

    def pixels(self) -> np.ndarray:
        """The current frame: a new writable ``uint8`` array of shape ``(image_size, image_size, 3)``."""
        img, draw = self._image, self._draw
        img.paste(self._base)
        draw_body = self._draw_body
        for item in self._moving:
            draw_body(draw, item, outline=True)
        if self._moving:
            for item in self._fixed:
                draw_body(draw, item, outline=False)
        for item in self._moving:
            draw_body(draw, item, outline=False)
        m, scale = self.mark, self.scale
        for body, local, colour in self._joints:
            x, y = body.local_to_world(local)
            cx, cy = x * scale, (WORLD_SIZE - y) * scale
            draw.ellipse([cx - m, cy - m, cx + m, cy + m], fill=colour)
        state, thrust = self.sim.state, self.sim.thrust
        length = 2.5 * m
        for k, (body, offset, point, angle, colour, firing) in enumerate(self._thrusters):
            x, y = body.local_to_world(point)
            a = state[offset] + angle
            cx, cy = x * scale, (WORLD_SIZE - y) * scale
            c, s = math.cos(a), -math.sin(a)
            tip = (cx + length * c, cy + length * s)
            left = (cx - length * 0.6 * (c + s), cy - length * 0.6 * (s - c))
            right = (cx - length * 0.6 * (c - s), cy - length * 0.6 * (s + c))
            draw.polygon([tip, left, right], fill=colour if thrust[k] == 0 else firing)
        return np.frombuffer(bytearray(img.tobytes()), dtype=np.uint8).reshape(self.size, self.size, 3)


def _bounds() -> tuple[np.ndarray, np.ndarray]:
    lo_pos, hi_pos = POSITION_BOUNDS
    # farthest a thruster (body-frame coordinates within ±5 m) or a joint pivot (a world point in
    # [-1, 6]² at the start, from body a's origin in [0, 5]²) can sit from its body's origin
    thruster_reach = 5.0 * math.sqrt(2.0)
    pivot_reach = (WORLD_SIZE + 1.0) * math.sqrt(2.0)
    body_lo = [0, lo_pos, lo_pos, -1, -1, -VELOCITY_BOUND, -VELOCITY_BOUND, -ANGULAR_VELOCITY_BOUND, 0, 0, 0]
    body_hi = [1, hi_pos, hi_pos, 1, 1, VELOCITY_BOUND, VELOCITY_BOUND, ANGULAR_VELOCITY_BOUND, 1, WORLD_SIZE / 2, 1]
    body_lo += [-5.0] * (2 * MAX_VERTICES) + [0] * 11
    body_hi += [5.0] * (2 * MAX_VERTICES) + [1] * 11
    joint_lo = [0, lo_pos - pivot_reach, lo_pos - pivot_reach, 0, 0, 0, 0, 0, 0, -1, 0, -1, -1, 0, 0]
    joint_hi = [1, hi_pos + pivot_reach, hi_pos + pivot_reach, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
    thr_lo = [0, lo_pos - thruster_reach, lo_pos - thruster_reach, -1, -1, 0, 0, 0]
    thr_hi = [1, hi_pos + thruster_reach, hi_pos + thruster_reach, 1, 1, 1, 1, 1]
    low = np.array(body_lo * MAX_BODIES + joint_lo * MAX_JOINTS + thr_lo * MAX_THRUSTERS, dtype=np.float32)
    high = np.array(body_hi * MAX_BODIES + joint_hi * MAX_JOINTS + thr_hi * MAX_THRUSTERS, dtype=np.float32)
    return low, high


def symbolic_space() -> spaces.Box:
    """The space of symbolic observations (bounds follow the simulator's state bounds)."""
    low, high = _bounds()
    return spaces.Box(low, high, dtype=np.float32)


class SymbolicFeatures:
    """Builds the symbolic vector of one simulation.

    The constant parts (presence, shapes, roles, wiring, fixed bodies) are filled once; each
    call writes the changing entries, gathered from :attr:`Simulation.state` and the joint and
    thruster anchors, into a copy of that template at precomputed indices.
    """

    def __init__(self, sim: Simulation):
        level = sim.level
        self.sim = sim
        index = {b.id: i for i, b in enumerate(level.bodies)}
        vec = np.zeros(SYMBOLIC_SIZE, dtype=np.float64)
        body_rows = vec[: MAX_BODIES * BODY_FEATURES].reshape(MAX_BODIES, BODY_FEATURES)
        off_j = MAX_BODIES * BODY_FEATURES
        joint_rows = vec[off_j : off_j + MAX_JOINTS * JOINT_FEATURES].reshape(MAX_JOINTS, JOINT_FEATURES)
        off_t = off_j + MAX_JOINTS * JOINT_FEATURES
        tail = 11 + 2 * MAX_VERTICES
        targets: list[int] = []  # vector index of each changing entry, in the order features() lists them
        self._body_offsets = []  # state records of the moving bodies
        for i, (b, body) in enumerate(zip(level.bodies, sim.bodies)):
            row = body_rows[i]
            row[0] = 1.0
            if b.vertices is None:
                row[8], row[9] = 1.0, b.radius or 0.0
            else:
                row[10] = len(b.vertices) / MAX_VERTICES
                flat = np.asarray(b.vertices, dtype=np.float64).ravel()
                row[11 : 11 + flat.size] = flat
            row[tail + ROLES.index(b.role)] = 1.0
            row[tail + 4] = float(b.fixed)
            o = sim.state_offset[i]
            if body.body_type == pymunk.Body.STATIC:
                angle, x, y, vx, vy, w = sim.state[o : o + STATE_RECORD]
                row[1:8] = (x, y, math.sin(angle), math.cos(angle), vx, vy, w)
            else:
                self._body_offsets.append(o)
                targets += range(i * BODY_FEATURES + 1, i * BODY_FEATURES + 8)
        self._joints = []
        for k, j in enumerate(level.joints):
            row = joint_rows[k]
            ia, ib = index[j.a], index[j.b]
            row[0] = 1.0
            row[3] = float(j.type == "fixed")
            if j.motor is not None:
                row[4] = 1.0
                row[5 + j.motor.slot] = 1.0
                row[9] = math.copysign(1.0, j.motor.speed)
                for i in (ia, ib):
                    body_rows[i][tail + 5 + j.motor.slot] = 1.0
            row[10] = float(j.limits is not None)
            row[13], row[14] = (ia + 1) / MAX_BODIES, (ib + 1) / MAX_BODIES
            a = sim.bodies[ia]
            self._joints.append(
                (a, a.world_to_local(j.anchor), sim.state_offset[ia], sim.state_offset[ib], sim.rest_angles[k])
            )
            base = off_j + k * JOINT_FEATURES
            targets += (base + 1, base + 2, base + 11, base + 12)
        self._thrusters = []
        for k, t in enumerate(level.thrusters):
            i = index[t.body]
            base = off_t + k * THRUSTER_FEATURES
            vec[base] = 1.0
            vec[base + 5 + t.slot] = 1.0
            vec[base + 7] = (i + 1) / MAX_BODIES
            body_rows[i][tail + 9 + t.slot] = 1.0
            self._thrusters.append((sim.bodies[i], t.position, sim.state_offset[i], t.angle))
            targets += range(base + 1, base + 5)
        self._template = vec.astype(np.float32)
        self._targets = np.array(targets, dtype=np.intp)

    def features(self) -> np.ndarray:
        """The current symbolic observation (a fresh float32 array)."""
        state = self.sim.state
        sin, cos = math.sin, math.cos
        values: list[float] = []
        for o in self._body_offsets:
            angle, x, y, vx, vy, w = state[o : o + STATE_RECORD]
            values += (x, y, sin(angle), cos(angle), vx, vy, w)
        for a, local, oa, ob, rest in self._joints:
            x, y = a.local_to_world(local)
            rel = state[ob] - state[oa] - rest
            values += (x, y, sin(rel), cos(rel))
        for body, point, o, angle in self._thrusters:
            x, y = body.local_to_world(point)
            t = state[o] + angle
            values += (x, y, sin(t), cos(t))
        out = self._template.copy()
        out[self._targets] = values
        return out
