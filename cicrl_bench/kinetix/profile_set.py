"""The shipped test physics of Kinetix-NS: a fixed, versioned set of Table 4 profiles.

On ``split="test"`` every physics profile a schedule asks for (random switching, domain
randomisation, static, ...; not the drift, whose profiles are set by α) is one of these, so the
same physical realities recur across lifetimes — and in every process — as XLand-NS's shipped
test rulesets do; only then do ZS-Return and Δ_Switch measure anything (a dynamic met once has
itself as its zero-shot baseline). Training keeps fresh Table 4 draws.

A level is served only the profiles that satisfy its feasibility rules
(:func:`feasible_profiles`, :mod:`cicrl_bench.kinetix.feasibility`); the rules filter the set,
Table 4's distributions are not changed.

The set lives in ``levels/kinetix/physics/test_profiles.json``, written once by
``scripts/make_kinetix_test_physics.py`` from Table 4 (the file records the generator seed).
Each profile stores its global parameters and, explicitly, the per-object values of 12 body
slots (the L size cap) plus the floor and walls, so serving it does not depend on a random
generator's stream::

    {"format": "cicrl-kinetix-test-physics", "version": 1, "seed": ..., "profiles": [
      {"gravity": g, "thruster_power": t, "motor_power": m, "motor_speed": s,
       "joint_stiffness": k, "base_friction": f,
       "objects": [[density factor, friction, restitution], ...12 rows],
       "boundary": [friction, restitution]}, ...]}

Body ``i`` of a level takes row ``i`` (its density is the level's times the factor, as for any
Table 4 profile). Its ``dynamics_id`` names the set's version and the profile's index.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cicrl_bench.kinetix.feasibility import feasible
from cicrl_bench.kinetix.level import SIZE_CAPS, Level
from cicrl_bench.kinetix.physics import MOTOR_SPEED_RANGE, TABLE4, GlobalPhysics, PhysicsProfile
from cicrl_bench.resources import levels_dir, read_json

__all__ = [
    "FORMAT",
    "SLOTS",
    "TEST_PHYSICS_VERSION",
    "ShippedProfile",
    "feasible_profiles",
    "load_test_profiles",
    "profile_set_path",
    "profiles_to_json",
]

FORMAT = "cicrl-kinetix-test-physics"
#: The version of the shipped set; a new set is a new version (results on different versions differ).
TEST_PHYSICS_VERSION = 1
#: Body slots each profile carries per-object values for (the largest level size).
SLOTS = max(caps[0] for caps in SIZE_CAPS.values())
_GLOBALS = ("gravity", "thruster_power", "motor_power", "motor_speed", "joint_stiffness", "base_friction")


@dataclass(frozen=True)
class ShippedProfile(PhysicsProfile):
    """A profile of the shipped test set: Table 4 values written out for :data:`SLOTS` bodies."""

    index: int = 0
    version: int = TEST_PHYSICS_VERSION
    table: tuple[tuple[float, float, float], ...] = ()
    floor: tuple[float, float] = (1.0, 0.0)

    def objects(self, densities, frictions, restitutions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Effective ``(density, friction, restitution)``: row ``i`` of the table for body ``i``."""
        dens = np.asarray(densities, dtype=np.float64)
        if len(dens) > len(self.table):
            raise ValueError(f"a shipped test profile covers {len(self.table)} bodies, the level has {len(dens)}")
        rows = np.asarray(self.table[: len(dens)], dtype=np.float64).reshape(-1, 3)
        return dens * rows[:, 0], rows[:, 1].copy(), rows[:, 2].copy()

    def boundary(self) -> tuple[float, float]:
        """``(friction, restitution)`` of the floor and walls."""
        return self.floor


def profile_set_path() -> Path:
    """Where the shipped test physics lives."""
    return levels_dir() / "kinetix" / "physics" / "test_profiles.json"


def _range(name: str) -> tuple[float, float]:
    if name == "motor_speed":
        return MOTOR_SPEED_RANGE
    kind, a, b, scale = TABLE4[name]
    return (a * scale, b * scale) if kind == "logu" else (a, b)


def _number(value: Any, where: str, bounds: tuple[float, float]) -> float:
    lo, hi = bounds
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number, got {value!r}")
    # Table 4's ranges, with a rounding margin for the log-uniform draws
    if not lo * (1 - 1e-12) <= value <= hi * (1 + 1e-12):
        raise ValueError(f"{where} must be in Table 4's range [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


def _parse(data: Any, source: str) -> tuple[ShippedProfile, ...]:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{source}: format must be {FORMAT!r}")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"{source}: version must be a positive integer, got {version!r}")
    items = data.get("profiles")
    if not isinstance(items, list) or not items:
        raise ValueError(f"{source}: profiles must be a non-empty list")
    out = []
    for k, item in enumerate(items):
        where = f"{source}: profiles[{k}]"
        keys = {*_GLOBALS, "objects", "boundary"}
        if not isinstance(item, dict) or set(item) != keys:
            raise ValueError(f"{where} must have exactly the keys {sorted(keys)}")
        g = GlobalPhysics(**{n: _number(item[n], f"{where}.{n}", _range(n)) for n in _GLOBALS})
        rows = item["objects"]
        if not isinstance(rows, list) or len(rows) != SLOTS:
            raise ValueError(f"{where}.objects must have {SLOTS} rows")
        table = []
        for i, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != 3:
                raise ValueError(f"{where}.objects[{i}] must be [density factor, friction, restitution]")
            table.append(
                tuple(
                    _number(v, f"{where}.objects[{i}][{j}]", _range(n))
                    for j, (v, n) in enumerate(zip(row, ("density", "friction", "restitution")))
                )
            )
        floor = item["boundary"]
        if not isinstance(floor, list) or len(floor) != 2:
            raise ValueError(f"{where}.boundary must be [friction, restitution]")
        boundary = (
            _number(floor[0], f"{where}.boundary[0]", _range("friction")),
            _number(floor[1], f"{where}.boundary[1]", _range("restitution")),
        )
        out.append(ShippedProfile(g, index=k, version=version, table=tuple(table), floor=boundary))  # type: ignore[arg-type]
    return tuple(out)


@functools.lru_cache(maxsize=4)
def load_test_profiles(path: str | Path | None = None) -> tuple[ShippedProfile, ...]:
    """The shipped test profiles (or those of the file at ``path``), in file order."""
    p = Path(path) if path is not None else profile_set_path()
    try:
        data = read_json(p)
    except OSError as e:
        raise ValueError(f"{p}: cannot read the test physics: {e}") from None
    profiles = _parse(data, str(p))
    if path is None and profiles[0].version != TEST_PHYSICS_VERSION:
        raise ValueError(f"{p}: version is {profiles[0].version}, this package serves version {TEST_PHYSICS_VERSION}")
    return profiles


def feasible_profiles(level: Level, profiles: Sequence[ShippedProfile] | None = None) -> list[ShippedProfile]:
    """The shipped test profiles (or ``profiles``) that satisfy every feasibility rule of ``level``."""
    pool = load_test_profiles() if profiles is None else profiles
    return [p for p in pool if feasible(level, p)]


def profiles_to_json(profiles: Sequence[PhysicsProfile], *, seed: int, version: int) -> dict[str, Any]:
    """The file contents for ``profiles`` (each written out for :data:`SLOTS` bodies of density 1)."""
    items = []
    for p in profiles:
        dens, fric, rest = p.objects([1.0] * SLOTS, [1.0] * SLOTS, [0.0] * SLOTS)
        items.append(
            {
                **{n: float(getattr(p.globals, n)) for n in _GLOBALS},
                "objects": [[float(d), float(f), float(r)] for d, f, r in zip(dens, fric, rest)],
                "boundary": [float(v) for v in p.boundary()],
            }
        )
    return {"format": FORMAT, "version": version, "seed": seed, "profiles": items}
