"""Schedules: which dynamics are in force in each inner episode of a lifetime.

A schedule turns a lifetime length ``E`` and a random generator into a *plan*: one
:class:`Phase` per inner episode. Episodes whose phases have the same ``key`` share the same
dynamics; a new key means the domain makes new dynamics (always different from every other key's
dynamics in that lifetime). ``params`` tell the domain *what kind* of dynamics to make:

====================  =======================================  ==================================
schedule              keys                                     params
====================  =======================================  ==================================
``static``            all 0                                    ``{}``
``fixed``             a new key every ``n`` episodes           ``{}``
``random`` (``ns``)   phase lengths ``N ~ U{n_min..n_max}``    ``{}``
``dr``                a new key every episode                  ``{}``
``static_then_fast``  static until ``boundary``, then fast     ``{}``
``fast_then_static``  fast until ``boundary``, then static     ``{}``
``ab_loop``           0, 1, 0, 1, ... each ``period`` episodes ``{}``
``depth``             one key per depth                        ``{"depth": d}``, d = 0..max_depth
``cosmetic``          phase lengths as ``random``              ``{"cosmetic": k}``, k = phase key
``linear`` & co.      one key per α regime                     ``{"alpha": α_t, "regime": r}``
====================  =======================================  ==================================

Continuous drift (seed appendix C.2.1) uses the normalised time ``t = j / E`` of episode ``j``:
linear ``α = t``, step ``α = ⌊8t⌋ mod 2``, sinus ``α = 0.5 (1 + sin 8πt)``, sawtooth
``α = 4t mod 1``; the domain sets every drifting parameter to ``p_min + α (p_max − p_min)``.
Because α changes every episode, *which episodes count as the same dynamics* is a choice: we split
``[0, 1]`` into ``regimes`` equal bins (default 5) and episodes whose α falls in the same bin share a
key and a ``dynamics_id``; the switch flag fires when the bin changes. ``step`` therefore has two
recurring dynamics (like the AB loop), ``linear`` five consecutive ones.

Depth increase goes from depth 0 to ``max_depth`` linearly over the lifetime: episode ``j`` has depth
``⌊(max_depth + 1) j / E⌋``. Random cosmetic keeps one base ruleset per lifetime and recolours it
anew at every phase (phase 0 is the base itself).

Every schedule is also accepted by name (with keyword overrides) through :func:`make_schedule`.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np


@dataclass(frozen=True)
class Phase:
    """The dynamics slot of one inner episode: ``key`` names it within the lifetime."""

    key: int
    params: tuple[tuple[str, Any], ...] = ()

    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


def _check_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


class Schedule(abc.ABC):
    """Decides, episode by episode, which dynamics are in force in a lifetime."""

    name: ClassVar[str]

    @abc.abstractmethod
    def plan(self, episodes: int, rng: np.random.Generator) -> list[Phase]:
        """Return one :class:`Phase` per inner episode of a lifetime of ``episodes`` episodes."""

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items())
        return f"{type(self).__name__}({fields})"

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and vars(self) == vars(other)

    def __hash__(self) -> int:
        return hash((type(self), tuple(sorted(vars(self).items(), key=lambda kv: kv[0]))))


def _phases_from_lengths(lengths: list[int], episodes: int, first_key: int = 0) -> list[Phase]:
    plan: list[Phase] = []
    for offset, length in enumerate(lengths):
        plan.extend([Phase(first_key + offset)] * length)
    return plan[:episodes]


def _random_lengths(episodes: int, n_min: int, n_max: int, rng: np.random.Generator) -> list[int]:
    lengths: list[int] = []
    while sum(lengths) < episodes:
        lengths.append(int(rng.integers(n_min, n_max + 1)))
    return lengths


class Static(Schedule):
    """One dynamics for the whole lifetime (standard ICRL)."""

    name = "static"

    def plan(self, episodes, rng):
        return [Phase(0)] * episodes


class FixedSwitching(Schedule):
    """New dynamics every ``n`` episodes."""

    name = "fixed"

    def __init__(self, n: int = 5):
        self.n = _check_int("n", n, 1)

    def plan(self, episodes, rng):
        return [Phase(j // self.n) for j in range(episodes)]


class RandomSwitching(Schedule):
    """New dynamics after ``N ~ U{n_min..n_max}`` episodes, redrawn for every phase (seed 4.3)."""

    name = "random"

    def __init__(self, n_min: int = 1, n_max: int = 10):
        self.n_min = _check_int("n_min", n_min, 1)
        self.n_max = _check_int("n_max", n_max, 1)
        if self.n_max < self.n_min:
            raise ValueError(f"n_max must be >= n_min, got n_min={n_min}, n_max={n_max}")

    def plan(self, episodes, rng):
        return _phases_from_lengths(_random_lengths(episodes, self.n_min, self.n_max, rng), episodes)


class DomainRandomization(Schedule):
    """New dynamics every episode."""

    name = "dr"

    def plan(self, episodes, rng):
        return [Phase(j) for j in range(episodes)]


class Eras(Schedule):
    """Composite eras (seed 5.3): ``first`` before episode ``boundary``, ``second`` from it on.

    The second era never reuses the first era's dynamics.
    """

    name = "eras"

    def __init__(self, first: Schedule, second: Schedule, boundary: int = 25):
        if not isinstance(first, Schedule) or not isinstance(second, Schedule):
            raise TypeError(f"first and second must be Schedules, got {first!r}, {second!r}")
        self.first = first
        self.second = second
        self.boundary = _check_int("boundary", boundary, 1)

    def plan(self, episodes, rng):
        head = self.first.plan(min(episodes, self.boundary), rng)
        tail = self.second.plan(max(episodes - self.boundary, 0), rng)
        offset = max((p.key for p in head), default=-1) + 1
        return head + [Phase(p.key + offset, p.params) for p in tail]


def static_then_fast(boundary: int = 25, n_min: int = 1, n_max: int = 5) -> Eras:
    """Stable for ``boundary`` episodes, then changes every ``U{n_min..n_max}`` episodes."""
    return Eras(Static(), RandomSwitching(n_min, n_max), boundary)


def fast_then_static(boundary: int = 25, n_min: int = 1, n_max: int = 5) -> Eras:
    """Changes every ``U{n_min..n_max}`` episodes until ``boundary``, then stable."""
    return Eras(RandomSwitching(n_min, n_max), Static(), boundary)


class ABLoop(Schedule):
    """Two dynamics A and B alternating, each for ``period`` episodes (seed C.2.1)."""

    name = "ab_loop"

    def __init__(self, period: int = 3):
        self.period = _check_int("period", period, 1)

    def plan(self, episodes, rng):
        return [Phase((j // self.period) % 2) for j in range(episodes)]


class DepthIncrease(Schedule):
    """Reasoning depth rising linearly from 0 to ``max_depth`` over the lifetime (seed C.2.1)."""

    name = "depth"

    def __init__(self, max_depth: int = 3):
        self.max_depth = _check_int("max_depth", max_depth, 0)

    def plan(self, episodes, rng):
        levels = self.max_depth + 1
        plan = []
        for j in range(episodes):
            depth = (levels * j) // episodes
            plan.append(Phase(depth, (("depth", depth),)))
        return plan


class RandomCosmetic(RandomSwitching):
    """One base ruleset recoloured anew every ``U{n_min..n_max}`` episodes (seed C.2.1)."""

    name = "cosmetic"

    def plan(self, episodes, rng):
        return [Phase(p.key, (("cosmetic", p.key),)) for p in super().plan(episodes, rng)]


def alpha_linear(t: float) -> float:
    """Linear drift: ``α_t = t``."""
    return t


def alpha_step(t: float) -> float:
    """Step function: ``α_t = ⌊8t⌋ mod 2``."""
    return float(math.floor(8.0 * t) % 2)


def alpha_sinus(t: float) -> float:
    """Sinusoid: ``α_t = 0.5 (1 + sin(8πt))``."""
    return 0.5 * (1.0 + math.sin(8.0 * math.pi * t))


def alpha_sawtooth(t: float) -> float:
    """Sawtooth: ``α_t = 4t mod 1``."""
    return (4.0 * t) % 1.0


ALPHA_PATTERNS: Mapping[str, Callable[[float], float]] = {
    "linear": alpha_linear,
    "step": alpha_step,
    "sinus": alpha_sinus,
    "sawtooth": alpha_sawtooth,
}


class ContinuousDrift(Schedule):
    """Physics driven by ``α_t`` of a pattern at ``t = j / E``; ``regimes`` bins define identity."""

    name = "drift"

    def __init__(self, pattern: str = "linear", regimes: int = 5):
        if pattern not in ALPHA_PATTERNS:
            raise ValueError(f"unknown drift pattern {pattern!r}; valid: {sorted(ALPHA_PATTERNS)}")
        self.pattern = pattern
        self.regimes = _check_int("regimes", regimes, 1)

    def alpha(self, t: float) -> float:
        return ALPHA_PATTERNS[self.pattern](t)

    def plan(self, episodes, rng):
        plan = []
        for j in range(episodes):
            alpha = self.alpha(j / episodes)
            regime = min(int(alpha * self.regimes), self.regimes - 1)
            plan.append(Phase(regime, (("alpha", alpha), ("regime", regime))))
        return plan


_FACTORIES: dict[str, Callable[..., Schedule]] = {
    "static": Static,
    "fixed": FixedSwitching,
    "random": RandomSwitching,
    "ns": RandomSwitching,
    "dr": DomainRandomization,
    "static_then_fast": static_then_fast,
    "fast_then_static": fast_then_static,
    "ab_loop": ABLoop,
    "depth": DepthIncrease,
    "cosmetic": RandomCosmetic,
    "linear": lambda **kw: ContinuousDrift("linear", **kw),
    "step": lambda **kw: ContinuousDrift("step", **kw),
    "sinus": lambda **kw: ContinuousDrift("sinus", **kw),
    "sawtooth": lambda **kw: ContinuousDrift("sawtooth", **kw),
}

SCHEDULE_NAMES: tuple[str, ...] = tuple(_FACTORIES)


def make_schedule(schedule: Schedule | str, **kwargs: Any) -> Schedule:
    """Return ``schedule`` itself, or the schedule registered under that name built with ``kwargs``.

    >>> make_schedule("random", n_min=1, n_max=5)
    RandomSwitching(n_min=1, n_max=5)
    """
    if isinstance(schedule, Schedule):
        if kwargs:
            raise TypeError(f"schedule options {sorted(kwargs)} only apply to a schedule given by name")
        return schedule
    if not isinstance(schedule, str):
        raise TypeError(f"schedule must be a Schedule or a name, got {schedule!r}")
    try:
        factory = _FACTORIES[schedule]
    except KeyError:
        raise ValueError(f"unknown schedule {schedule!r}; valid names: {', '.join(SCHEDULE_NAMES)}") from None
    try:
        return factory(**kwargs)
    except TypeError as err:
        raise TypeError(f"bad options for schedule {schedule!r}: {err}") from None
