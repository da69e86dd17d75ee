"""Comparing agents: rliable's estimators (checked against rliable itself), the stratified bootstrap
over runs and lifetimes, paired differences, and what the table flags."""

import math

import numpy as np
import pytest
from support import synthetic_result

from cicrl_bench.compare import (
    SCORE_KEYS,
    aggregate_scores,
    compare,
    group_results,
    iqm,
    probability_of_improvement,
)
from cicrl_bench.metrics import METRIC_KEYS, bootstrap_ci, delta_by_phase_episode, phase_episode_counts

rly_metrics = pytest.importorskip("rliable.metrics")


def _score_matrix(rng, runs, tasks, ties=False):
    x = rng.normal(size=(runs, tasks))
    return np.round(x, 1) if ties else x


@pytest.mark.parametrize("shape", [(1, 1), (2, 3), (5, 1), (10, 4), (7, 7)])
def test_point_estimators_equal_rliables(shape):
    rng = np.random.default_rng(sum(shape))
    for ties in (False, True):
        x, y = _score_matrix(rng, *shape, ties=ties), _score_matrix(rng, shape[0] + 1, shape[1], ties=ties)
        assert iqm(x) == pytest.approx(rly_metrics.aggregate_iqm(x), abs=1e-12)
        cells = {t: list(x[:, t]) for t in range(shape[1])}
        assert aggregate_scores(cells, "iqm") == pytest.approx(rly_metrics.aggregate_iqm(x), abs=1e-12)
        assert aggregate_scores(cells, "mean") == pytest.approx(rly_metrics.aggregate_mean(x), abs=1e-12)
        assert aggregate_scores(cells, "median") == pytest.approx(rly_metrics.aggregate_median(x), abs=1e-12)
        for a, b in ((x, y), (y, x), (x, x)):
            assert probability_of_improvement(a, b) == pytest.approx(
                rly_metrics.probability_of_improvement(a, b), abs=1e-12
            )


def _runs(scores, name, *, lifetimes=1, seed=0):
    """One single-lifetime results file per ``scores[run, task]``: its every return is the score."""
    out = []
    for run in range(scores.shape[0]):
        for task in range(scores.shape[1]):
            r = np.full((lifetimes, 4), scores[run, task])
            out.append(
                synthetic_result(r, np.zeros(r.shape, dtype=int), agent=name, seed=seed, env_kwargs={"task": task})
            )
    return out


def _rliable_stratified_interval(scores, func, reps, rng, level=0.95):
    """rliable's StratifiedBootstrap, percentile method: runs resampled within each task."""
    runs, tasks = scores.shape
    stats = [func(scores[rng.integers(0, runs, size=(runs, tasks)), np.arange(tasks)]) for _ in range(reps)]
    tail = 50 * (1 - level)
    return np.percentile(stats, [tail, 100 - tail])


@pytest.mark.slow
def test_the_run_level_bootstrap_is_rliables_stratified_bootstrap():
    rng = np.random.default_rng(5)
    scores = rng.uniform(0, 1, size=(8, 2))
    comparison = compare(_runs(scores, "a"), n_boot=1000, seed=1, curves=False)
    est = comparison.estimates["a"]["seq_return"]
    assert est.value == pytest.approx(rly_metrics.aggregate_iqm(scores), abs=1e-12)
    low, high = _rliable_stratified_interval(scores, rly_metrics.aggregate_iqm, 10_000, np.random.default_rng(2))
    width = high - low
    assert est.low == pytest.approx(low, abs=0.1 * width) and est.high == pytest.approx(high, abs=0.1 * width)
    mean = compare(_runs(scores, "a"), aggregate="mean", n_boot=1000, seed=1, curves=False).estimates["a"]["seq_return"]
    low, high = _rliable_stratified_interval(scores, rly_metrics.aggregate_mean, 10_000, np.random.default_rng(3))
    assert mean.low == pytest.approx(low, abs=0.1 * width) and mean.high == pytest.approx(high, abs=0.1 * width)


@pytest.mark.slow
def test_against_the_rliable_library_when_it_imports():
    try:
        from rliable import library
    except Exception as exc:  # rliable.library needs arch, which fails to import beside pandas 3
        pytest.skip(f"rliable.library does not import here: {exc}")
    rng = np.random.default_rng(6)
    scores = rng.uniform(0, 1, size=(8, 2))
    np.random.seed(0)  # noqa: NPY002  (rliable draws from numpy's global generator)
    _, intervals = library.get_interval_estimates(
        {"a": scores}, lambda s: np.array([rly_metrics.aggregate_iqm(s)]), reps=20_000
    )
    low, high = intervals["a"][:, 0]
    est = compare(_runs(scores, "a"), n_boot=1000, seed=1, curves=False).estimates["a"]["seq_return"]
    width = high - low
    assert est.low == pytest.approx(low, abs=0.1 * width) and est.high == pytest.approx(high, abs=0.1 * width)


def test_one_run_on_one_task_gives_exactly_the_lifetime_bootstrap():
    rng = np.random.default_rng(7)
    m = np.repeat(rng.integers(0, 5, size=(40, 5)), 2, axis=1)
    result = synthetic_result(rng.uniform(0, 1, m.shape), m, successes=rng.random(m.shape) < 0.3)
    comparison = compare([result], n_boot=300, seed=4)
    ci = bootstrap_ci(result.returns, result.dynamics, n_boot=300, seed=4)
    for key in METRIC_KEYS:
        est = comparison.estimates["agent"][key]
        assert (est.low, est.high) == ci[key]
        assert est.value == result.metrics[key] or (math.isnan(est.value) and math.isnan(result.metrics[key]))
    assert comparison.estimates["agent"]["success_rate"].value == result.success_rate


def test_differences_on_the_same_lifetimes_are_paired():
    rng = np.random.default_rng(8)
    m = np.repeat(rng.integers(0, 6, size=(40, 4)), 3, axis=1)
    r = rng.uniform(0, 1, m.shape)
    a, b = synthetic_result(r, m, agent="a"), synthetic_result(r + 0.25, m, agent="b")
    paired = compare([a, b], n_boot=200)
    assert paired.paired[("b", "a")]
    diff = paired.differences[("b", "a")]["seq_return"]
    assert diff.value == pytest.approx(0.25) and diff.low == pytest.approx(0.25) and diff.high == pytest.approx(0.25)
    assert paired.improvement[("b", "a")]["seq_return"].value == 1.0
    # The same scores on other lifetimes (another seed, other dynamics): the interval is no longer degenerate.
    other = synthetic_result(r + 0.25, np.roll(m, 1, axis=0), agent="b", seed=40)
    unpaired = compare([a, other], n_boot=200)
    assert not unpaired.paired[("b", "a")]
    d = unpaired.differences[("b", "a")]["seq_return"]
    assert d.high - d.low > 0.05 and d.low < 0.25 < d.high
    assert "b − a, unpaired: different lifetimes" in unpaired.table()


def test_probability_of_improvement_over_training_runs():
    better = np.array([[2.0], [3.0], [4.0]])
    worse = np.array([[0.0], [1.0], [2.5]])
    comparison = compare(_runs(better, "x", lifetimes=2) + _runs(worse, "y", lifetimes=2), baseline="y", n_boot=100)
    poi = comparison.improvement[("x", "y")]["seq_return"]
    assert poi.value == pytest.approx(probability_of_improvement(better, worse)) == pytest.approx(8 / 9)
    assert 0.0 <= poi.low <= poi.value <= poi.high <= 1.0


def test_groups_follow_labels_then_agent_names():
    rng = np.random.default_rng(9)
    r, m = rng.random((2, 3)), np.zeros((2, 3), dtype=int)
    results = [
        synthetic_result(r, m, agent="ppo", label="ppo-ns"),
        synthetic_result(r, m, agent="ppo"),
        synthetic_result(r, m, agent="ppo", label="ppo-ns"),
    ]
    groups = group_results(results)
    assert list(groups) == ["ppo-ns", "ppo"] and len(groups["ppo-ns"]) == 2
    comparison = compare(results, baseline="ppo", n_boot=20)
    assert list(comparison.differences) == [("ppo-ns", "ppo")]


def test_deltas_zero_by_construction_are_flagged_not_printed_as_numbers():
    rng = np.random.default_rng(10)
    fresh = np.arange(40 * 6).reshape(40, 6) // 2  # every dynamics met once, two episodes each
    a = synthetic_result(rng.random(fresh.shape), fresh, agent="a")
    b = synthetic_result(rng.random(fresh.shape), fresh, agent="b")
    comparison = compare([a, b], n_boot=50)
    assert comparison.estimates["a"]["delta_switch"].zero_by_construction
    assert comparison.differences[("b", "a")]["delta_switch"].zero_by_construction
    assert not comparison.estimates["a"]["delta_adapt"].zero_by_construction
    table = comparison.table()
    assert "Δ_Switch      0 by construction" in table and "+0.0000 [+0.0000, +0.0000]" not in table


def test_warnings_for_few_lifetimes_single_runs_and_different_tasks():
    rng = np.random.default_rng(11)
    small = synthetic_result(rng.random((8, 3)), np.zeros((8, 3), dtype=int), agent="a")
    elsewhere = synthetic_result(
        rng.random((8, 3)), np.zeros((8, 3), dtype=int), agent="b", env_kwargs={"split": "test"}
    )
    with pytest.raises(ValueError, match="share no task"):
        compare([small, elsewhere], n_boot=10)
    both = synthetic_result(rng.random((8, 3)), np.zeros((8, 3), dtype=int), agent="b")
    warnings = " ".join(compare([small, both, elsewhere], n_boot=10).warnings)
    assert "only 8 lifetimes (fewer than 30)" in warnings
    assert "one run per task" in warnings and "different tasks" in warnings


def test_curves_carry_their_interval_and_sample_sizes():
    rng = np.random.default_rng(12)
    m = np.repeat(rng.integers(0, 4, size=(30, 4)), 2, axis=1)
    result = synthetic_result(rng.uniform(0, 1, m.shape), m)
    comparison = compare([result], n_boot=200)
    mean, low, high = comparison.curves["agent"]
    np.testing.assert_allclose(mean, result.returns.mean(axis=0))
    assert (low <= mean + 1e-12).all() and (mean <= high + 1e-12).all()
    delta, dlow, dhigh, counts = comparison.phases["agent"]
    np.testing.assert_allclose(delta, delta_by_phase_episode(result.returns, m, max_len=5), rtol=1e-12)
    np.testing.assert_array_equal(counts, phase_episode_counts(m, max_len=5))
    reached = counts > 0
    assert np.isnan(delta[~reached]).all() and (dlow[reached] <= dhigh[reached]).all()


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda r: compare([]), ValueError, "at least one result"),
        (lambda r: compare([r], aggregate="max"), ValueError, "aggregate must be one of"),
        (lambda r: compare([r], baseline="nobody"), ValueError, "baseline must be one of"),
        (lambda r: compare([r, "r.json"]), TypeError, "EvaluationResult"),
        (lambda r: compare([r], n_boot=0), ValueError, "n_boot"),
        (lambda r: compare([r], seed=-2), ValueError, "seed"),
        (lambda r: compare({"a": []}), ValueError, "at least one result"),
    ],
)
def test_bad_arguments_are_named(call, error, match):
    result = synthetic_result([[1.0, 0.0]], [[0, 0]])
    with pytest.raises(error, match=match):
        call(result)


def test_every_score_is_reported():
    result = synthetic_result([[1.0, 0.0], [0.5, 0.5]], [[0, 0], [1, 1]])
    comparison = compare([result], n_boot=10)
    assert tuple(comparison.estimates["agent"]) == SCORE_KEYS
    assert "success rate" in comparison.table() and "Seq-Return" in comparison.table()
