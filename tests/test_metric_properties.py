"""Property-based tests of the metric identities and invariances, over random R and M matrices.

Returns are multiples of 1/64 in [-16, 16] so that scaling them by powers of two stays exact, and
dynamics ids are drawn from a small pool so that dynamics recur within and across lifetimes.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cicrl_bench.metrics import (
    METRIC_KEYS,
    compute_metrics,
    delta_by_episode,
    first_encounter_mask,
    switch_mask,
    zero_by_construction,
)

PROPERTY = settings(max_examples=100, deadline=None)


SMALL_IDS = st.integers(0, 4)


@st.composite
def lifetimes(draw, ids=SMALL_IDS):
    """``(R, M)``: 1–6 lifetimes of 1–8 episodes, dynamics ids drawn from ``ids``."""
    d = draw(st.integers(1, 6))
    e = draw(st.integers(1, 8))
    r = draw(st.lists(st.integers(-1024, 1024), min_size=d * e, max_size=d * e))
    m = draw(st.lists(ids, min_size=d * e, max_size=d * e))
    return np.array(r, dtype=np.float64).reshape(d, e) / 64, np.array(m, dtype=np.int64).reshape(d, e)


def _close(a, b, tol=1e-9):
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return math.isclose(a, b, rel_tol=tol, abs_tol=tol)


@PROPERTY
@given(lifetimes())
def test_seq_is_the_mean_of_r_and_zs_the_mean_over_first_encounters(data):
    r, m = data
    metrics = compute_metrics(r, m)
    assert _close(metrics["seq_return"], float(r.mean()))
    assert _close(metrics["zs_return"], float(r[first_encounter_mask(m)].mean()))


@PROPERTY
@given(lifetimes())
def test_in_context_gain_is_the_episode_weighted_sum_of_its_parts(data):
    # Every episode is episode 0 of its lifetime, a switch (S') or a non-switch (A): so
    # Δ_In-Context · D·E = D · Δ_0 + |S'| · Δ_Switch + |A| · Δ_Adapt, with Δ_0 the mean gap at episode 0.
    r, m = data
    d, e = r.shape
    metrics = compute_metrics(r, m)
    n_switch = int(switch_mask(m).sum())
    n_adapt = d * (e - 1) - n_switch
    parts = d * delta_by_episode(r, m)[0]
    if n_switch:
        parts += n_switch * metrics["delta_switch"]
    if n_adapt:
        parts += n_adapt * metrics["delta_adapt"]
    assert math.isnan(metrics["delta_switch"]) == (n_switch == 0)
    assert math.isnan(metrics["delta_adapt"]) == (n_adapt == 0)
    assert _close(metrics["delta_in_context"] * d * e, parts)


@PROPERTY
@given(lifetimes(), st.randoms(use_true_random=False))
def test_the_order_of_lifetimes_does_not_matter(data, rnd):
    r, m = data
    order = list(range(r.shape[0]))
    rnd.shuffle(order)
    a, b = compute_metrics(r, m), compute_metrics(r[order], m[order])
    assert all(_close(a[k], b[k]) for k in METRIC_KEYS)


@PROPERTY
@given(lifetimes(), st.permutations(range(5)), st.integers(-(2**62), 2**62))
def test_relabelling_dynamics_changes_nothing(data, perm, offset):
    r, m = data
    relabelled = np.array(perm, dtype=np.int64)[m] * 1000 + offset  # an injective relabelling
    a, b = compute_metrics(r, m), compute_metrics(r, relabelled)
    assert all(_close(a[k], b[k]) for k in METRIC_KEYS)
    assert zero_by_construction(m) == zero_by_construction(relabelled)


@PROPERTY
@given(lifetimes(), st.integers(-1024, 1024))
def test_a_constant_shift_moves_the_returns_and_leaves_the_gains(data, shift):
    r, m = data
    a, b = compute_metrics(r, m), compute_metrics(r + shift, m)
    assert _close(b["zs_return"], a["zs_return"] + shift, 1e-6)
    assert _close(b["seq_return"], a["seq_return"] + shift, 1e-6)
    for k in ("delta_in_context", "delta_switch", "delta_adapt"):
        assert _close(b[k], a[k], 1e-6)


@PROPERTY
@given(lifetimes(), st.sampled_from([-40, -1, 1, 7, 600, 1015]))
def test_scaling_by_a_power_of_two_scales_every_metric_exactly(data, power):
    # 2**1015 pushes the returns past the overflow guard, so the scaled summation path is exact too.
    r, m = data
    a, b = compute_metrics(r, m), compute_metrics(np.ldexp(r, power), m)
    for k in METRIC_KEYS:
        assert (math.isnan(a[k]) and math.isnan(b[k])) or b[k] == math.ldexp(a[k], power)


@PROPERTY
@given(lifetimes(), st.floats(0.0, 1.7e308))
def test_finite_returns_of_one_sign_give_finite_metrics(data, peak):
    r, m = data
    metrics = compute_metrics(np.abs(r) / 16 * peak, m)
    assert all(math.isfinite(v) or (math.isnan(v) and k in ("delta_switch", "delta_adapt")) for k, v in metrics.items())


@PROPERTY
@given(lifetimes(ids=st.integers(0, 2**40)))
def test_a_delta_flagged_zero_by_construction_is_zero(data):
    r, m = data
    metrics = compute_metrics(r, m)
    for key, zero in zero_by_construction(m).items():
        if zero:
            assert metrics[key] == 0.0
