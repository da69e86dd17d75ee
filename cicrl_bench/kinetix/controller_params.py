"""The parameters of the scripted controllers, declared as data.

A stored solution may name a scripted controller (``{"controller": "hover", "params": {...}}``).
The level format (:mod:`cicrl_bench.kinetix.level`) checks ``params`` against the table below
when a file is *loaded*, so a bad parameter is a :class:`~cicrl_bench.kinetix.level.LevelError`
naming the file and ``solution.params.<key>``; the policies themselves live in
:mod:`cicrl_bench.kinetix.controllers` and are looked up only when a solution is *run*. This
module imports nothing that simulates, so parsing a level never runs controller code.

Parameter kinds (:class:`Param`):

``number``
    a finite number in ``[lo, hi]``;
``count``
    an integer in ``[lo, hi]``;
``thruster_slot``
    a thruster action slot, 0 or 1;
``body``
    the id of a body of the level;
``action``
    6 numbers: 4 motors in [-1, 1], then 2 thrusters in [0, 1];
``actions``
    a non-empty array of at most one episode (256) of actions;
``path``
    2 to 64 points ``[x, y]`` with strictly increasing x, every coordinate in ``[lo, hi]``.

A parameter without a default is required; loading fills in the defaults of the others.
"""

from __future__ import annotations

from dataclasses import dataclass

from cicrl_bench.kinetix.constants import EPISODE_STEPS

__all__ = ["CONTROLLER_PARAMS", "KINDS", "MAX_PATH_POINTS", "Param"]

KINDS = ("number", "count", "thruster_slot", "body", "action", "actions", "path")
MAX_PATH_POINTS = 64


@dataclass(frozen=True)
class Param:
    """One controller parameter: its kind, its bounds (numbers, counts, paths) and its default (None: required)."""

    kind: str
    lo: float | None = None
    hi: float | None = None
    default: float | int | None = None


def _gain(default: float, hi: float = 100.0) -> Param:
    return Param("number", 0.0, hi, default)


_SLOT = Param("thruster_slot")
_BODY = Param("body")

#: Controller name -> parameter name -> :class:`Param`. The policies of these names are in
#: :mod:`cicrl_bench.kinetix.controllers` (a test checks that both list the same names).
CONTROLLER_PARAMS: dict[str, dict[str, Param]] = {
    "constant": {"action": Param("action")},
    "cycle": {"actions": Param("actions"), "hold": Param("count", 1, EPISODE_STEPS, 1)},
    "balance_pole": {
        "cart": _BODY,
        "pole": _BODY,
        "right_slot": _SLOT,
        "left_slot": _SLOT,
        "target_x": Param("number", 0.0, 5.0),
        "angle_gain": _gain(12.0),
        "spin_gain": _gain(2.0),
        "lean_per_metre": _gain(0.08, 10.0),
        "lean_per_speed": _gain(0.12, 10.0),
        "max_lean": Param("number", 0.0, 1.5, 0.12),
    },
    "hover": {
        "body": _BODY,
        "left_slot": _SLOT,
        "right_slot": _SLOT,
        "target_x": Param("number", 0.0, 5.0),
        "thrust": Param("number", 0.0, 1.0),
        "bias": Param("number", -1.0, 1.0, 0.0),
        "angle_gain": _gain(2.0),
        "spin_gain": _gain(0.4),
        "tilt_per_metre": _gain(0.15, 10.0),
        "tilt_per_speed": _gain(0.15, 10.0),
    },
    "follow_path": {
        "body": _BODY,
        "up_slot": _SLOT,
        "right_slot": _SLOT,
        "path": Param("path", -1.0, 6.0),
        "speed": Param("number", 0.0, 10.0),
        "hover": Param("number", 0.0, 1.0),
    },
}
