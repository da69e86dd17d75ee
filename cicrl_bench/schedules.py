"""Schedules: which dynamics are in force in each inner episode of a lifetime.

A schedule turns a lifetime length ``E`` and a random generator into a :class:`Plan`: one
:class:`Phase` per inner episode, computed when it is first asked for, so a lifetime of any length
starts at once. Episodes whose phases have the same ``key`` share the same dynamics; a new key means
the domain makes new dynamics (always different from every other key's dynamics in that lifetime).
``params`` tell the domain *what kind* of dynamics to make:

====================  ==========================================  ==================================
schedule              keys                                        params
====================  ==========================================  ==================================
``static``            all 0                                       ``{}``
``fixed``             a new key every ``n`` episodes              ``{}``
``random`` (``ns``)   phase lengths ``N ~ U{n_min..n_max}``       ``{}``
``dr``                a new key every episode                     ``{}``
``static_then_fast``  static until ``boundary``, then fast        ``{}``
``fast_then_static``  fast until ``boundary``, then static        ``{}``
``ab_loop``           0, 1, 0, 1, ... each ``period`` episodes    ``{}``
``depth``             one key per depth                           ``{"depth": d}``, d = 0..max_depth
``cosmetic``          phase lengths as ``random``                 ``{"cosmetic": k}``, k = phase key
``linear`` & co.      one key per α regime                        ``{"alpha": α_t, "regime": r}``
====================  ==========================================  ==================================

A schedule states the param keys its phases carry (:attr:`Schedule.phase_params`) and a domain the
ones it makes dynamics for (:attr:`~cicrl_bench.domain.DynamicsSource.phase_params`), so an env
refuses a schedule that does not fit its domain when it is made, before any lifetime starts.

Continuous drift (the CICRL paper, appendix C.2.1) uses the normalised time ``t = j / E`` of episode
``j``: linear ``α = t``, step ``α = ⌊8t⌋ mod 2``, sinus ``α = 0.5 (1 + sin 8πt)``, sawtooth
``α = 4t mod 1``; the domain sets every drifting parameter to ``p_min + α (p_max − p_min)``.
Because α changes every episode, *which episodes count as the same dynamics* is a choice: we split
``[0, 1]`` into ``regimes`` equal bins (default 5) and episodes whose α falls in the same bin share a
key and a ``dynamics_id``; the switch flag fires when the bin changes. ``step`` therefore has two
recurring dynamics (like the AB loop), ``linear`` five consecutive ones.

Depth increase goes from depth 0 to ``max_depth`` linearly over the lifetime: episode ``j`` has depth
``⌊(max_depth + 1) j / E⌋``. Random cosmetic keeps one base ruleset per lifetime and recolours it
anew at every phase (phase 0 is the base itself).

Lifetime length: plans cost nothing up front and drawing the phase of episode ``j`` costs at most
the phases up to ``j`` (random phase lengths are drawn in order, once). A lifetime may therefore have
up to :data:`MAX_EPISODES` episodes; what it holds grows with the phases it has *reached*, not with
its length.

Every schedule is also accepted by name (with keyword overrides) through :func:`make_schedule`.
"""

from __future__ import annotations

import abc
import math
from array import array
from bisect import bisect_right
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, overload

import numpy as np

from ._checks import check_choice, check_int, is_int, show

#: The longest lifetime a plan (and the int64 infos of a vector env) can number.
MAX_EPISODES = 2**63 - 1

#: Sets of param keys, one set per kind of phase (``frozenset()`` is a phase without params).
PhaseParams = frozenset[frozenset[str]]

#: The phase params of plain switching: every phase asks for new dynamics, no params.
PLAIN: PhaseParams = frozenset({frozenset()})


@dataclass(frozen=True)
class Phase:
    """The dynamics slot of one inner episode: ``key`` names it within the lifetime."""

    key: int
    params: tuple[tuple[str, Any], ...] = ()

    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)


class Plan(Sequence[Phase]):
    """The phases of one lifetime, one per inner episode, each computed when first asked for.

    ``plan[j]`` is the phase of episode ``j`` (negative indices and slices as for a list);
    ``key_limit`` bounds the keys: every phase key lies in ``range(key_limit)``.
    """

    def __init__(self, episodes: int, key_limit: int):
        self.episodes = episodes
        self.key_limit = key_limit

    @abc.abstractmethod
    def _phase(self, episode: int) -> Phase:
        """The phase of episode ``episode`` (``0 <= episode < len(self)``)."""

    def __len__(self) -> int:
        return self.episodes

    @overload
    def __getitem__(self, episode: int) -> Phase: ...

    @overload
    def __getitem__(self, episode: slice) -> list[Phase]: ...

    def __getitem__(self, episode: int | slice) -> Phase | list[Phase]:
        if type(episode) is int and 0 <= episode < self.episodes:  # the common case, checked at once
            return self._phase(episode)
        if isinstance(episode, slice):
            return [self._phase(j) for j in range(*episode.indices(self.episodes))]
        if not is_int(episode):
            raise TypeError(f"plan indices must be ints or slices, got {show(episode)}")
        j = int(episode)
        if j < 0:
            j += self.episodes
        if not 0 <= j < self.episodes:
            raise IndexError(f"episode {episode} is outside a lifetime of {self.episodes} episodes")
        return self._phase(j)

    def __iter__(self) -> Iterator[Phase]:
        return (self._phase(j) for j in range(self.episodes))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(episodes={self.episodes})"


class Schedule(abc.ABC):
    """Decides, episode by episode, which dynamics are in force in a lifetime."""

    @abc.abstractmethod
    def plan(self, episodes: int, rng: np.random.Generator) -> Plan:
        """The :class:`Plan` of a lifetime of ``episodes`` episodes, drawing from ``rng`` as it goes."""

    @property
    def phase_params(self) -> PhaseParams:
        """The sets of param keys its phases carry: a domain must make dynamics for each of them."""
        return PLAIN

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items())
        return f"{type(self).__name__}({fields})"

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and vars(self) == vars(other)

    def __hash__(self) -> int:
        return hash((type(self), tuple(sorted(vars(self).items(), key=lambda kv: kv[0]))))


class IndexedSchedule(Schedule):
    """A schedule whose phase of episode ``j`` is a function of ``j`` and the lifetime length alone."""

    def plan(self, episodes: int, rng: np.random.Generator | None) -> Plan:
        return _IndexedPlan(self, episodes)

    @abc.abstractmethod
    def phase(self, episode: int, episodes: int) -> Phase:
        """The phase of episode ``episode`` of a lifetime of ``episodes`` episodes."""

    @abc.abstractmethod
    def key_limit(self, episodes: int) -> int:
        """A bound on the keys of a lifetime of ``episodes`` episodes (every key is below it)."""


class _IndexedPlan(Plan):
    def __init__(self, schedule: IndexedSchedule, episodes: int):
        super().__init__(episodes, schedule.key_limit(episodes))
        self._schedule = schedule

    def _phase(self, episode: int) -> Phase:
        return self._schedule.phase(episode, self.episodes)


class _RandomLengthsPlan(Plan):
    """Consecutive phases of lengths ``U{n_min..n_max}``, each a new key, drawn in order as reached.

    Phase ``k`` starts at episode ``starts[k]``; the phase lengths are drawn from ``rng`` one at a
    time, only as far as the episodes asked for, so any access order gives the same plan.
    """

    def __init__(self, episodes: int, n_min: int, n_max: int, rng: np.random.Generator, param: str | None):
        super().__init__(episodes, episodes)  # every phase has at least one episode
        self._n_min, self._n_max, self._rng, self._param = n_min, n_max, rng, param
        self._starts = array("q", [0])  # start of every drawn phase, then the end of the last one
        self._last = Phase(-1)  # the phase asked for last (lifetimes ask for one episode after another)

    def _phase(self, episode: int) -> Phase:
        starts = self._starts
        while starts[-1] <= episode:
            starts.append(starts[-1] + int(self._rng.integers(self._n_min, self._n_max + 1)))
        key = bisect_right(starts, episode) - 1
        if key != self._last.key:
            self._last = Phase(key, ((self._param, key),)) if self._param else Phase(key)
        return self._last


class _ErasPlan(Plan):
    """``head`` for the first ``len(head)`` episodes, then ``tail`` with its keys moved past the head's."""

    def __init__(self, head: Plan, tail: Plan):
        super().__init__(len(head) + len(tail), head.key_limit + tail.key_limit)
        self._head, self._tail = head, tail
        self._head_drawn = False

    def _phase(self, episode: int) -> Phase:
        head = self._head
        if episode < head.episodes:
            return head._phase(episode)
        if not self._head_drawn:  # both eras draw from one generator: the head draws all it will first
            head._phase(head.episodes - 1)
            self._head_drawn = True
        phase = self._tail._phase(episode - head.episodes)
        return Phase(phase.key + head.key_limit, phase.params)


class Static(IndexedSchedule):
    """One dynamics for the whole lifetime (standard ICRL)."""

    def phase(self, episode, episodes):
        return Phase(0)

    def key_limit(self, episodes):
        return 1


class FixedSwitching(IndexedSchedule):
    """New dynamics every ``n`` episodes."""

    def __init__(self, n: int = 5):
        self.n = check_int("n", n, minimum=1)

    def phase(self, episode, episodes):
        return Phase(episode // self.n)

    def key_limit(self, episodes):
        return -(-episodes // self.n)


class RandomSwitching(Schedule):
    """New dynamics after ``N ~ U{n_min..n_max}`` episodes, redrawn for every phase (the CICRL paper, 4.3)."""

    def __init__(self, n_min: int = 1, n_max: int = 10):
        self.n_min = check_int("n_min", n_min, minimum=1)
        self.n_max = check_int("n_max", n_max, minimum=1)
        if self.n_max < self.n_min:
            raise ValueError(f"n_max must be >= n_min, got n_min={self.n_min}, n_max={self.n_max}")

    def plan(self, episodes, rng):
        return _RandomLengthsPlan(episodes, self.n_min, self.n_max, rng, None)


class DomainRandomization(IndexedSchedule):
    """New dynamics every episode."""

    def phase(self, episode, episodes):
        return Phase(episode)

    def key_limit(self, episodes):
        return episodes


class Eras(Schedule):
    """Composite eras (the CICRL paper, 5.3): ``first`` before episode ``boundary``, ``second`` from it on.

    The second era never reuses the first era's dynamics.
    """

    def __init__(self, first: Schedule, second: Schedule, boundary: int = 25):
        if not isinstance(first, Schedule) or not isinstance(second, Schedule):
            raise TypeError(f"first and second must be Schedules, got {show(first)}, {show(second)}")
        self.first = first
        self.second = second
        self.boundary = check_int("boundary", boundary, minimum=1)

    @property
    def phase_params(self) -> PhaseParams:
        return self.first.phase_params | self.second.phase_params

    def plan(self, episodes, rng):
        head = self.first.plan(min(episodes, self.boundary), rng)
        return _ErasPlan(head, self.second.plan(max(episodes - self.boundary, 0), rng))


def static_then_fast(boundary: int = 25, n_min: int = 1, n_max: int = 5) -> Eras:
    """Stable for ``boundary`` episodes, then changes every ``U{n_min..n_max}`` episodes."""
    return Eras(Static(), RandomSwitching(n_min, n_max), boundary)


def fast_then_static(boundary: int = 25, n_min: int = 1, n_max: int = 5) -> Eras:
    """Changes every ``U{n_min..n_max}`` episodes until ``boundary``, then stable."""
    return Eras(RandomSwitching(n_min, n_max), Static(), boundary)


class ABLoop(IndexedSchedule):
    """Two dynamics A and B alternating, each for ``period`` episodes (the CICRL paper, C.2.1)."""

    def __init__(self, period: int = 3):
        self.period = check_int("period", period, minimum=1)

    def phase(self, episode, episodes):
        return Phase((episode // self.period) % 2)

    def key_limit(self, episodes):
        return 2


class DepthIncrease(IndexedSchedule):
    """Reasoning depth rising linearly from 0 to ``max_depth`` over the lifetime (the CICRL paper, C.2.1)."""

    def __init__(self, max_depth: int = 3):
        self.max_depth = check_int("max_depth", max_depth, minimum=0)

    @property
    def phase_params(self) -> PhaseParams:
        return frozenset({frozenset({"depth"})})

    def phase(self, episode, episodes):
        depth = ((self.max_depth + 1) * episode) // episodes
        return Phase(depth, (("depth", depth),))

    def key_limit(self, episodes):
        return self.max_depth + 1


class RandomCosmetic(RandomSwitching):
    """One base ruleset recoloured anew every ``U{n_min..n_max}`` episodes (the CICRL paper, C.2.1)."""

    @property
    def phase_params(self) -> PhaseParams:
        return frozenset({frozenset({"cosmetic"})})

    def plan(self, episodes, rng):
        return _RandomLengthsPlan(episodes, self.n_min, self.n_max, rng, "cosmetic")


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


class ContinuousDrift(IndexedSchedule):
    """Physics driven by ``α_t`` of a pattern at ``t = j / E``; ``regimes`` bins define identity."""

    def __init__(self, pattern: str = "linear", regimes: int = 5):
        self.pattern = check_choice("pattern", pattern, tuple(ALPHA_PATTERNS))
        self.regimes = check_int("regimes", regimes, minimum=1)

    @property
    def phase_params(self) -> PhaseParams:
        return frozenset({frozenset({"alpha", "regime"})})

    def alpha(self, t: float) -> float:
        return ALPHA_PATTERNS[self.pattern](t)

    def phase(self, episode, episodes):
        alpha = self.alpha(episode / episodes)
        regime = min(int(alpha * self.regimes), self.regimes - 1)
        return Phase(regime, (("alpha", alpha), ("regime", regime)))

    def key_limit(self, episodes):
        return self.regimes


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
    **{pattern: partial(ContinuousDrift, pattern) for pattern in ALPHA_PATTERNS},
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
        raise TypeError(f"schedule must be a Schedule or a name, got {show(schedule)}")
    try:
        factory = _FACTORIES[schedule]
    except KeyError:
        raise ValueError(f"unknown schedule {show(schedule)}; valid names: {', '.join(SCHEDULE_NAMES)}") from None
    try:
        return factory(**kwargs)
    except TypeError as err:
        raise TypeError(f"bad options for schedule {schedule!r}: {err}") from None


def schedules_for(phase_params: PhaseParams) -> tuple[str, ...]:
    """The names of the schedules (with their default options) whose phases all lie in ``phase_params``."""
    return tuple(name for name, factory in _FACTORIES.items() if factory().phase_params <= phase_params)


def describe_params(phase_params: PhaseParams) -> str:
    """``phase_params`` in words: ``"none; alpha and regime"`` style, one entry per kind of phase."""
    kinds = sorted(" and ".join(sorted(keys)) if keys else "none" for keys in phase_params)
    return "; ".join(kinds) if kinds else "nothing"
