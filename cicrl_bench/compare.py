"""Compare agents over many evaluation results with the estimators rliable recommends.

Results are grouped by agent (``result.label``: ``metadata["label"]`` or the agent name): several
results of one group are its *runs* (training seeds), and the environment configuration each ran
on (``env_id`` and ``env_kwargs``) is its *task*. Each run's score on a task is the CICRL metric of
that results file (or its success rate). Following rliable (Agarwal et al., 2021, "Deep RL at the
Edge of the Statistical Precipice"):

* **aggregates** over runs × tasks: the interquartile mean (``"iqm"``: the 25%-trimmed mean of all
  scores, default), the mean of per-task means (``"mean"``) or their median (``"median"``),
  computed exactly as ``rliable.metrics.aggregate_iqm`` / ``aggregate_mean`` / ``aggregate_median``;
* **stratified bootstrap** percentile intervals: every replicate resamples each group's runs with
  replacement *within each task*, as ``rliable.library.StratifiedBootstrap`` does; here it also
  resamples lifetimes (one draw per set of shared lifetimes and replicate, used by every run on
  them), because a CICRL score is itself an average over a sample of lifetimes. With one run per
  task the interval reflects lifetimes only; with one run and one task it is exactly
  :func:`cicrl_bench.metrics.bootstrap_ci`;
* **probability of improvement** ``P(X > Y)``: per task, the Mann–Whitney probability that a run
  of ``X`` scores above a run of ``Y`` (ties count half; 0.5 when the scores are identical),
  averaged over tasks, as ``rliable.metrics.probability_of_improvement``;
* **paired differences** ``aggregate(X) − aggregate(Y)``: results on the same lifetimes (same task,
  seed and number of lifetimes, and the same dynamics in every cell, which the data confirm) share
  their lifetime resampling, so the difference's interval excludes the variation between lifetimes
  that both agents faced.

>>> from cicrl_bench.compare import compare                                  # doctest: +SKIP
>>> comparison = compare([random_result, oracle_result])                      # doctest: +SKIP
>>> print(comparison.table())                                                 # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import check_choice, check_int, show
from .evaluation.result import METRIC_LABELS, EvaluationResult, format_number
from .metrics import (
    METRIC_KEYS,
    _metrics,
    _prepare,
    _zs_gap,
    check_bootstrap_args,
    percentile_interval,
    phase_position,
    zero_by_construction,
)
from .progress import Progress

#: Every score a comparison reports, in table order.
SCORE_KEYS = ("success_rate", *METRIC_KEYS)
SCORE_LABELS = {"success_rate": "success rate", **METRIC_LABELS}
AGGREGATES = ("iqm", "mean", "median")
#: One line per score: what it measures and what its sign says.
SCORE_MEANINGS = {
    "success_rate": "share of inner episodes that reached the goal",
    "zs_return": "mean return at each dynamics' first encounter in a lifetime, before context has seen it "
    "(higher is better)",
    "seq_return": "mean return over every episode of the lifetime (higher is better)",
    "delta_in_context": "> 0: context lifts returns above the zero-shot level of the same dynamics; < 0: it hurts",
    "delta_switch": "the first episode after an unannounced change, against the new dynamics' zero-shot level: "
    "> 0 the agent recovers (or reuses what it saw before); < 0 stale context hurts",
    "delta_adapt": "later episodes of a phase, against their zero-shot level: > 0 the agent improves as it "
    "gathers context; < 0 it gets worse",
}
#: Fewer lifetimes per run than this draws a warning: percentile intervals from so few are unreliable.
MIN_LIFETIMES = 30
#: Positions within a phase that the phase curves report.
PHASE_POSITIONS = 5


def explain_scores() -> str:
    """One line per score saying what it measures and what a positive / negative value means."""
    return "\n".join(f"  {SCORE_LABELS[k]:<14}{SCORE_MEANINGS[k]}" for k in SCORE_KEYS)


# -- rliable's point estimators ------------------------------------------------------------------
def iqm(scores: Any) -> float:
    """Interquartile mean of all ``scores``: the mean of the middle half (``scipy.stats.trim_mean``
    with ``proportiontocut=0.25`` over every entry, as ``rliable.metrics.aggregate_iqm``)."""
    s = np.sort(np.asarray(scores, dtype=np.float64), axis=None)
    cut = int(0.25 * s.size)
    return float(np.mean(s[cut : s.size - cut]))


def probability_of_improvement(scores_x: Any, scores_y: Any) -> float:
    """``P(X > Y)`` averaged over tasks, from ``(runs_x, tasks)`` and ``(runs_y, tasks)`` scores.

    Per task: the share of run pairs where ``X`` scores higher, ties counting half (the
    Mann–Whitney ``U`` statistic over ``runs_x × runs_y``), or 0.5 when both columns are identical,
    as ``rliable.metrics.probability_of_improvement``.
    """
    x = np.asarray(scores_x, dtype=np.float64)
    y = np.asarray(scores_y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1]:
        raise ValueError(f"scores must be [runs, tasks] with the same tasks, got shapes {x.shape} and {y.shape}")
    out = []
    for t in range(x.shape[1]):
        xs, ys = x[:, t], y[:, t]
        if np.array_equal(xs, ys):
            out.append(0.5)
            continue
        greater = (xs[:, None] > ys[None, :]).sum() + 0.5 * (xs[:, None] == ys[None, :]).sum()
        out.append(float(greater) / (xs.size * ys.size))
    return float(np.mean(out))


def aggregate_scores(cells: Mapping[Any, Sequence[float]], how: str) -> float:
    """Aggregate per-task lists of run scores: ``"iqm"`` over all of them, or the ``"mean"`` /
    ``"median"`` of the per-task means (rliable's definitions). NaN if any score is NaN."""
    check_choice("aggregate", how, AGGREGATES)
    return _aggregate(cells, how)


def _aggregate(cells: Mapping[Any, Sequence[float]], how: str) -> float:
    values = [v for scores in cells.values() for v in scores]
    if any(math.isnan(v) for v in values):
        return math.nan
    if how == "iqm":
        return iqm(values)
    task_means = [float(np.mean(scores)) for scores in cells.values()]
    return float(np.mean(task_means) if how == "mean" else np.median(task_means))


# -- one results file under lifetime weights -----------------------------------------------------
class _Run:
    """A result's scores, adaptation curve and phase curve under any lifetime weights."""

    def __init__(self, result: EvaluationResult, phase_positions: int):
        self.result = result
        self.p = _prepare(result.returns, result.dynamics)
        self.d, self.e = result.returns.shape
        self.success_rows = result.successes.sum(axis=1).astype(np.float64)
        pos = np.minimum(phase_position(result.dynamics), phase_positions)  # the last bin: beyond the curve
        self.t = phase_positions
        self.phase_index = (np.arange(self.d)[:, None] * (self.t + 1) + pos).ravel()
        self.phase_counts = np.bincount(self.phase_index, minlength=self.d * (self.t + 1)).reshape(self.d, -1)
        self.zero = zero_by_construction(result.dynamics)

    def scores(self, w: np.ndarray) -> dict[str, float]:
        out = {"success_rate": float(w @ self.success_rows) / (float(w.sum()) * self.e)}
        out.update(_metrics(self.p, w, "first_encounter"))
        return out

    def curve(self, w: np.ndarray) -> np.ndarray:
        """Mean return of each inner episode (scaled back; see :mod:`cicrl_bench.metrics`)."""
        return np.ldexp((w @ self.p.returns) / float(w.sum()), self.p.exp)

    def phase(self, w: np.ndarray) -> np.ndarray:
        """Mean ``R − R_ZS(M)`` at each of the first phase positions (NaN where none is reached)."""
        gap = _zs_gap(self.p, w).ravel()
        sums = np.bincount(self.phase_index, weights=gap, minlength=self.d * (self.t + 1)).reshape(self.d, -1)
        num, den = w @ sums[:, : self.t], w @ self.phase_counts[:, : self.t]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.ldexp(np.where(den > 0, num / np.where(den > 0, den, 1), np.nan), self.p.exp)


def task_key(result: EvaluationResult) -> str:
    """The task a result ran on: its env id and env kwargs, as one readable string."""
    kwargs = json.dumps(result.metadata["env_kwargs"], sort_keys=True)
    return f"{result.metadata['env_id']} {kwargs}"


def _lifetime_key(result: EvaluationResult) -> tuple[str, str]:
    """Results with the same key ran on the same lifetimes: same task, seed, count and dynamics."""
    digest = hashlib.sha256(result.dynamics.tobytes() + str(result.dynamics.shape).encode()).hexdigest()
    return task_key(result), f"{result.metadata['seed']}:{result.num_lifetimes}:{digest}"


# -- the comparison ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Estimate:
    """A point estimate with its bootstrap interval (``nan`` bounds when undefined)."""

    value: float
    low: float
    high: float
    zero_by_construction: bool = False


@dataclass
class Comparison:
    """What :func:`compare` returns; :meth:`table` renders it.

    ``estimates[group][score]``: the group's aggregate; ``differences[(group, baseline)][score]``:
    ``aggregate(group) − aggregate(baseline)``; ``improvement[(group, baseline)][score]``:
    ``P(group > baseline)``; ``curves[group]``: ``(mean, low, high)`` return per inner episode;
    ``phases[group]``: ``(delta, low, high, counts)`` by position within a phase; ``paired[(group,
    baseline)]``: whether every common task shares its lifetimes.
    """

    groups: dict[str, list[EvaluationResult]]
    tasks: dict[str, list[str]]
    aggregate: str
    confidence: float
    n_boot: int
    baseline: str
    estimates: dict[str, dict[str, Estimate]] = field(default_factory=dict)
    differences: dict[tuple[str, str], dict[str, Estimate]] = field(default_factory=dict)
    improvement: dict[tuple[str, str], dict[str, Estimate]] = field(default_factory=dict)
    paired: dict[tuple[str, str], bool] = field(default_factory=dict)
    curves: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    phases: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def interval_label(self) -> str:
        """What the intervals are, in words (the plots' band label says the same)."""
        return f"{100 * self.confidence:g}% stratified bootstrap CI"

    def table(self) -> str:
        """Per group: every score with its interval; per pair: the difference and ``P(X > Y)``."""
        level = self.interval_label()
        if all(len(results) == 1 for results in self.groups.values()):
            lines = [f"scores of each results file, {level} ({self.n_boot:,} replicates over lifetimes)"]
        else:
            name = "IQM" if self.aggregate == "iqm" else self.aggregate
            lines = [f"{name} over runs × tasks, {level} ({self.n_boot:,} replicates over runs and lifetimes)"]
        for name, results in self.groups.items():
            tasks = self.tasks[name]
            runs = len(results)
            sizes = sorted({r.num_lifetimes for r in results})
            lifetimes = "/".join(str(n) for n in sizes)
            lines.append("")
            lines.append(
                f"{name}: {runs} run{'s' * (runs != 1)} on {len(tasks)} task{'s' * (len(tasks) != 1)}, "
                f"{lifetimes} lifetimes × {results[0].episodes} episodes per run"
            )
            for task in tasks:
                lines.append(f"  task {task}")
            lines.append(f"  {'score':<14}{'value':>9}   {level}")
            for key in SCORE_KEYS:
                est = self.estimates[name][key]
                fmt = _rate if key == "success_rate" else format_number
                if est.zero_by_construction:
                    lines.append(f"  {SCORE_LABELS[key]:<14}{'0 by construction':>9}   (no dynamics recurs: see below)")
                else:
                    lines.append(f"  {SCORE_LABELS[key]:<14}{fmt(est.value):>9}   [{fmt(est.low)}, {fmt(est.high)}]")
        for (name, base), diffs in self.differences.items():
            pairing = "paired on the same lifetimes" if self.paired[(name, base)] else "unpaired: different lifetimes"
            lines.append("")
            lines.append(f"{name} − {base}, {pairing}")
            lines.append(f"  {'score':<14}{'difference':>11}   {level:<30} P({name} > {base})")
            for key in SCORE_KEYS:
                d, pi = diffs[key], self.improvement[(name, base)][key]
                if d.zero_by_construction:
                    lines.append(f"  {SCORE_LABELS[key]:<14}{'0 by construction':>11}")
                    continue
                interval = f"[{format_number(d.low)}, {format_number(d.high)}]"
                poi = f"{_rate(pi.value)}  [{_rate(pi.low)}, {_rate(pi.high)}]"
                lines.append(f"  {SCORE_LABELS[key]:<14}{format_number(d.value):>11}   {interval:<30} {poi}")
        if any(e.zero_by_construction for est in self.estimates.values() for e in est.values()):
            lines.append("")
            lines.append(
                "0 by construction: every episode this Δ averages over is the only first encounter of its "
                "dynamics across all lifetimes, so it is its own zero-shot baseline; evaluate on split='test', "
                "where dynamics recur, for a Δ that measures the agent."
            )
        if self.warnings:
            lines.append("")
            lines.extend(f"warning: {w}" for w in self.warnings)
        return "\n".join(lines)


def _rate(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:.4f}"


def group_results(results: Iterable[EvaluationResult]) -> dict[str, list[EvaluationResult]]:
    """Results grouped by :attr:`~cicrl_bench.evaluation.result.EvaluationResult.label`, in order."""
    groups: dict[str, list[EvaluationResult]] = {}
    for r in results:
        if not isinstance(r, EvaluationResult):
            raise TypeError(f"results must be EvaluationResult objects, got {show(r)}")
        groups.setdefault(r.label, []).append(r)
    return groups


def compare(
    results: Sequence[EvaluationResult] | Mapping[str, Sequence[EvaluationResult]],
    *,
    aggregate: str = "iqm",
    baseline: str | None = None,
    n_boot: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
    phase_positions: int = PHASE_POSITIONS,
    curves: bool = True,
    progress: bool = False,
) -> Comparison:
    """Aggregate, interval, difference and probability of improvement of every score.

    ``results``: evaluation results, grouped by label (see :func:`group_results`), or a mapping
    ``{group: [results]}``. Every other group is compared with ``baseline`` (default: the first
    group). ``n_boot`` replicates of the stratified bootstrap described in the module docstring,
    seeded with ``seed``, give ``confidence`` percentile intervals. ``curves`` also estimates the
    adaptation and phase curves that :mod:`cicrl_bench.report` plots (for groups whose runs share
    one lifetime length). ``progress`` shows the replicates on stderr.
    """
    check_choice("aggregate", aggregate, AGGREGATES)
    n_boot, confidence, seed = check_bootstrap_args(n_boot, confidence, seed)
    phase_positions = check_int("phase_positions", phase_positions, minimum=1)
    groups = {str(k): list(v) for k, v in results.items()} if isinstance(results, Mapping) else group_results(results)
    if not groups or any(not v for v in groups.values()):
        raise ValueError("compare needs at least one result in every group")
    for members in groups.values():
        group_results(members)  # type check of every member
    base = next(iter(groups)) if baseline is None else check_choice("baseline", baseline, list(groups))

    runs = {g: [_Run(r, phase_positions) for r in members] for g, members in groups.items()}
    tasks = {g: list(dict.fromkeys(task_key(r) for r in members)) for g, members in groups.items()}
    set_size = {_lifetime_key(r): r.num_lifetimes for members in groups.values() for r in members}
    out = Comparison(groups, tasks, aggregate, confidence, n_boot, base)
    out.warnings.extend(_warnings(groups, tasks, base))

    # Cells: group -> task -> [(run, lifetime-set key)].
    cells: _CellMap = {
        g: {t: [(run, _lifetime_key(run.result)) for run in rs if task_key(run.result) == t] for t in tasks[g]}
        for g, rs in runs.items()
    }
    pairs = [(g, base) for g in groups if g != base]
    for g, b in pairs:
        common = [t for t in tasks[g] if t in tasks[b]]
        if not common:
            raise ValueError(f"groups {g!r} and {b!r} share no task; nothing to compare")
        out.paired[(g, b)] = all(len({key for _, key in cells[g][t] + cells[b][t]}) == 1 for t in common)

    ones = {key: np.ones(n) for key, n in set_size.items()}
    identity = {(g, t): list(range(len(m))) for g, by_task in cells.items() for t, m in by_task.items()}
    point = _cell_scores(cells, ones, identity)
    rng = np.random.default_rng(seed)
    samples: dict[str, dict[str, list[float]]] = {g: {k: [] for k in SCORE_KEYS} for g in groups}
    diff_samples: dict[tuple[str, str], dict[str, list[float]]] = {p: {k: [] for k in SCORE_KEYS} for p in pairs}
    poi_samples: dict[tuple[str, str], dict[str, list[float]]] = {p: {k: [] for k in SCORE_KEYS} for p in pairs}
    curve_samples: dict[str, list[np.ndarray]] = {g: [] for g in groups}
    phase_samples: dict[str, list[np.ndarray]] = {g: [] for g in groups}
    curved = {g for g in groups if curves and len({r.episodes for r in groups[g]}) == 1}

    with Progress(n_boot, "bootstrap", "replicates", enabled=progress) as bar:
        for _ in range(n_boot):
            # Lifetimes first (one draw per set of shared lifetimes), then runs within each task;
            # a single run is its own resample, so one run on one task consumes exactly the draws
            # of metrics.bootstrap_ci and gives its intervals.
            weights = {
                key: np.bincount(rng.integers(0, n, size=n), minlength=n).astype(np.float64)
                for key, n in set_size.items()
            }
            picks = {
                (g, t): (rng.integers(0, len(m), size=len(m)).tolist() if len(m) > 1 else [0])
                for g, by_task in cells.items()
                for t, m in by_task.items()
            }
            rep = _cell_scores(cells, weights, picks)
            for g in groups:
                for k in SCORE_KEYS:
                    samples[g][k].append(_aggregate(rep[g][k], aggregate))
                if g in curved:
                    chosen = [cells[g][t][i] for t in tasks[g] for i in picks[(g, t)]]
                    drawn = {id(run): (run, key) for run, key in chosen}
                    curve_of = {i: run.curve(weights[key]) for i, (run, key) in drawn.items()}
                    phase_of = {i: run.phase(weights[key]) for i, (run, key) in drawn.items()}
                    curve_samples[g].append(np.mean([curve_of[id(run)] for run, _ in chosen], axis=0))
                    phase_samples[g].append(_nanmean([phase_of[id(run)] for run, _ in chosen]))
            for g, b in pairs:
                common = [t for t in tasks[g] if t in tasks[b]]
                for k in SCORE_KEYS:
                    xs, ys = {t: rep[g][k][t] for t in common}, {t: rep[b][k][t] for t in common}
                    diff_samples[(g, b)][k].append(_aggregate(xs, aggregate) - _aggregate(ys, aggregate))
                    poi_samples[(g, b)][k].append(_poi(xs, ys))
            bar.update(1)

    def estimate(value: float, draws: list[float], zero: bool) -> Estimate:
        return Estimate(value, *percentile_interval(np.array(draws), confidence), zero_by_construction=zero)

    for g in groups:
        out.estimates[g] = {
            k: estimate(_aggregate(point[g][k], aggregate), samples[g][k], all(r.zero.get(k, False) for r in runs[g]))
            for k in SCORE_KEYS
        }
    for g, b in pairs:
        common = [t for t in tasks[g] if t in tasks[b]]
        out.differences[(g, b)] = {}
        out.improvement[(g, b)] = {}
        for k in SCORE_KEYS:
            xs, ys = {t: point[g][k][t] for t in common}, {t: point[b][k][t] for t in common}
            both_zero = out.estimates[g][k].zero_by_construction and out.estimates[b][k].zero_by_construction
            diff = _aggregate(xs, aggregate) - _aggregate(ys, aggregate)
            out.differences[(g, b)][k] = estimate(diff, diff_samples[(g, b)][k], both_zero)
            out.improvement[(g, b)][k] = estimate(_poi(xs, ys), poi_samples[(g, b)][k], both_zero)
    for g in curved:
        chosen = [(run, key) for t in tasks[g] for run, key in cells[g][t]]
        mean = np.mean([run.curve(ones[key]) for run, key in chosen], axis=0)
        phase = _nanmean([run.phase(ones[key]) for run, key in chosen])
        counts = np.sum([run.phase_counts[:, :phase_positions].sum(axis=0) for run, _ in chosen], axis=0)
        out.curves[g] = (mean, *_band(curve_samples[g], confidence))
        out.phases[g] = (phase, *_band(phase_samples[g], confidence), counts)
    return out


_CellMap = dict[str, dict[str, list[tuple[_Run, tuple[str, str]]]]]


def _cell_scores(
    cells: _CellMap, weights: Mapping[tuple[str, str], np.ndarray], picks: Mapping[tuple[str, str], list[int]]
) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``{group: {score: {task: [score of each picked run]}}}`` under the lifetime ``weights`` of each
    set of shared lifetimes and the run ``picks`` of each (group, task) cell."""
    memo: dict[int, dict[str, float]] = {}  # a run drawn twice in a replicate has one score
    out: dict[str, dict[str, dict[str, list[float]]]] = {}
    for g, by_task in cells.items():
        out[g] = {k: {} for k in SCORE_KEYS}
        for t, members in by_task.items():
            scored = []
            for i in picks[(g, t)]:
                run, key = members[i]
                if id(run) not in memo:
                    memo[id(run)] = run.scores(weights[key])
                scored.append(memo[id(run)])
            for k in SCORE_KEYS:
                out[g][k][t] = [sc[k] for sc in scored]
    return out


def _poi(xs: Mapping[str, Sequence[float]], ys: Mapping[str, Sequence[float]]) -> float:
    per_task = []
    for t in xs:
        x, y = np.asarray(xs[t]), np.asarray(ys[t])
        if np.isnan(x).any() or np.isnan(y).any():
            return math.nan
        per_task.append(probability_of_improvement(x[:, None], y[:, None]))
    return float(np.mean(per_task))


def _nanmean(rows: list[np.ndarray]) -> np.ndarray:
    """Column means over the rows that are defined there (NaN where none is)."""
    stacked = np.array(rows)
    defined = np.isfinite(stacked)
    count = defined.sum(axis=0)
    total = np.where(defined, stacked, 0.0).sum(axis=0)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _band(samples: list[np.ndarray], confidence: float) -> tuple[np.ndarray, np.ndarray]:
    stacked = np.array(samples)
    bounds = [percentile_interval(stacked[:, j], confidence) for j in range(stacked.shape[1])]
    return np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])


def _warnings(groups: Mapping[str, list[EvaluationResult]], tasks: Mapping[str, list[str]], base: str) -> list[str]:
    out = []
    few = sorted({r.num_lifetimes for members in groups.values() for r in members if r.num_lifetimes < MIN_LIFETIMES})
    if few:
        out.append(
            f"intervals rest on runs of only {'/'.join(map(str, few))} lifetimes (fewer than {MIN_LIFETIMES}); "
            "percentile bootstrap intervals from so few are too narrow; evaluate more lifetimes"
        )
    single = [g for g, members in groups.items() if all(sum(task_key(r) == t for r in members) < 2 for t in tasks[g])]
    if single:
        poi = ", and P(X > Y) only says which run scored higher" if len(groups) > 1 else ""
        out.append(
            f"{', '.join(single)}: one run per task, so intervals cover the lifetimes only, not training seeds{poi}; "
            "compare several training runs per agent"
        )
    for g in groups:
        if g != base and set(tasks[g]) != set(tasks[base]):
            out.append(f"{g} and {base} ran on different tasks; their difference uses the tasks both ran on")
    mixed = [g for g, members in groups.items() if len({r.episodes for r in members}) > 1]
    if mixed:
        out.append(f"{', '.join(mixed)}: runs of different lifetime lengths; no adaptation curve is drawn")
    return out


__all__ = [
    "AGGREGATES",
    "SCORE_KEYS",
    "Comparison",
    "Estimate",
    "aggregate_scores",
    "compare",
    "explain_scores",
    "group_results",
    "iqm",
    "probability_of_improvement",
    "task_key",
]
