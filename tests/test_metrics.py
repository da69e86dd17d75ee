import math

import numpy as np
import pytest

from cicrl_bench.metrics import (
    METRIC_KEYS,
    bootstrap_ci,
    compute_metrics,
    delta_by_episode,
    delta_by_phase_episode,
    first_encounter_mask,
    mean_return_by_episode,
    phase_episode_counts,
    phase_position,
    switch_mask,
    zero_by_construction,
    zero_shot_by_dynamic,
)

# Two lifetimes with random switching; dynamic 2 is met in both, 1 and 3 recur.
R_SWITCH = np.array([[1.0, 0.0, 2.0, 4.0], [3.0, 5.0, 1.0, 1.0]])
M_SWITCH = np.array([[1, 1, 2, 2], [2, 3, 3, 1]])


def test_static_lifetimes_by_hand():
    m = compute_metrics([[1.0, 2.0, 3.0], [3.0, 4.0, 5.0]], [[7, 7, 7], [7, 7, 7]])
    assert tuple(m) == METRIC_KEYS
    assert m["zs_return"] == pytest.approx(2.0)  # (1 + 3) / 2
    assert m["seq_return"] == pytest.approx(3.0)
    assert m["delta_in_context"] == pytest.approx(1.0)
    assert math.isnan(m["delta_switch"])  # no switch anywhere: documented NaN
    assert m["delta_adapt"] == pytest.approx(1.5)  # (0 + 1 + 2 + 3) / 4, episode 0 excluded


def test_random_switching_by_hand():
    # R_ZS(1) = (1 + 1) / 2, R_ZS(2) = (2 + 3) / 2, R_ZS(3) = 5
    m = compute_metrics(R_SWITCH, M_SWITCH)
    assert m["zs_return"] == pytest.approx(12 / 5)
    assert m["seq_return"] == pytest.approx(17 / 8)
    assert m["delta_in_context"] == pytest.approx(-3.5 / 8)
    # S' = (0,2), (1,1), (1,3); the first two are also first encounters and count.
    assert m["delta_switch"] == pytest.approx((-0.5 + 0.0 + 0.0) / 3)
    assert m["delta_adapt"] == pytest.approx((-1.0 + 1.5 - 4.0) / 3)
    assert zero_shot_by_dynamic(R_SWITCH, M_SWITCH) == pytest.approx({1: 1.0, 2: 2.5, 3: 5.0})


def test_macro_zero_shot_averages_over_dynamics():
    macro = compute_metrics(R_SWITCH, M_SWITCH, zs="macro")
    default = compute_metrics(R_SWITCH, M_SWITCH)
    assert macro["zs_return"] == pytest.approx((1.0 + 2.5 + 5.0) / 3)
    for key in METRIC_KEYS[1:]:
        assert macro[key] == default[key]


def test_ab_loop_has_one_first_encounter_per_dynamic_per_lifetime():
    r = np.array([[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]])
    mm = np.array([[0, 0, 1, 1, 0, 0]])
    assert first_encounter_mask(mm).tolist() == [[True, False, True, False, False, False]]
    m = compute_metrics(r, mm)
    assert m["zs_return"] == pytest.approx(2.0)  # R_ZS(0) = 1, R_ZS(1) = 3
    assert m["delta_in_context"] == pytest.approx(11 / 6)
    # The return to A at j=4 is a switch but not a first encounter: 5 - R_ZS(0) = 4.
    assert m["delta_switch"] == pytest.approx((0.0 + 4.0) / 2)
    assert m["delta_adapt"] == pytest.approx((1.0 + 1.0 + 5.0) / 3)
    np.testing.assert_allclose(delta_by_phase_episode(r, mm, max_len=3), [4 / 3, 7 / 3, np.nan])


def test_first_encounter_is_per_lifetime():
    mm = np.array([[4, 4], [4, 4]])
    assert first_encounter_mask(mm).tolist() == [[True, False], [True, False]]


def test_masks_and_phase_positions():
    assert switch_mask(M_SWITCH).tolist() == [[False, False, True, False], [False, True, False, True]]
    assert phase_position(M_SWITCH).tolist() == [[0, 1, 0, 1], [0, 0, 1, 0]]


def test_domain_randomisation_has_undefined_adaptation_gain():
    m = compute_metrics([[1.0, 2.0, 3.0]], [[0, 1, 2]])
    assert math.isnan(m["delta_adapt"])
    assert m["delta_switch"] == pytest.approx(0.0)


def _random_switching_dynamics(rng, d, e):
    m = np.zeros((d, e), dtype=np.int64)
    next_id = 0
    for i in range(d):
        j = 0
        while j < e:
            n = int(rng.integers(1, 6))
            m[i, j : j + n] = next_id
            next_id += 1
            j += n
    return m


def test_agent_improving_within_a_phase_has_positive_adaptation_gain():
    rng = np.random.default_rng(1)
    m = _random_switching_dynamics(rng, 40, 25)
    r = 0.2 + 0.1 * np.minimum(phase_position(m), 4) + rng.normal(0, 0.01, m.shape)
    metrics = compute_metrics(r, m)
    assert metrics["delta_adapt"] > 0.05
    assert metrics["delta_switch"] == pytest.approx(0.0, abs=0.01)  # every switch is a new dynamic
    curve = delta_by_phase_episode(r, m)
    assert np.all(np.diff(curve) > 0)


def test_agent_hurt_by_stale_context_has_negative_switch_resilience():
    rng = np.random.default_rng(2)
    # Lifetimes hop among a pool of three dynamics shared across lifetimes. The agent scores 0.5
    # except in the first episode after a switch, where its stale context costs it 0.3; a dynamic
    # first met at episode 0 therefore has a higher zero-shot return than one met at a switch.
    m = np.zeros((60, 12), dtype=np.int64)
    for i in range(60):
        m[i, 0] = rng.integers(0, 3)
        for j in range(1, 12):
            m[i, j] = m[i, j - 1] if rng.random() < 0.6 else (m[i, j - 1] + rng.integers(1, 3)) % 3
    r = np.where(switch_mask(m), 0.2, 0.5)
    metrics = compute_metrics(r, m)
    assert metrics["delta_switch"] < -0.1
    assert metrics["delta_adapt"] > 0.0


def test_curves_by_episode():
    np.testing.assert_allclose(mean_return_by_episode(R_SWITCH), [2.0, 2.5, 1.5, 2.5])
    np.testing.assert_allclose(delta_by_episode(R_SWITCH, M_SWITCH), [0.25, -0.5, -2.25, 0.75])
    np.testing.assert_allclose(
        delta_by_episode(R_SWITCH, M_SWITCH, baseline="zs"), np.array([2.0, 2.5, 1.5, 2.5]) - 2.4
    )
    np.testing.assert_allclose(
        delta_by_phase_episode(R_SWITCH, M_SWITCH, max_len=None),
        [np.mean([0.0, -0.5, 0.5, 0.0, 0.0]), np.mean([-1.0, 1.5, -4.0])],
    )


def test_bootstrap_resamples_lifetimes_reproducibly():
    rng = np.random.default_rng(3)
    m = _random_switching_dynamics(rng, 12, 10)
    r = rng.uniform(0, 1, m.shape)
    ci = bootstrap_ci(r, m, n_boot=50, confidence=0.9, seed=7)
    assert ci == bootstrap_ci(r, m, n_boot=50, confidence=0.9, seed=7)
    # The same intervals from compute_metrics on explicitly resampled rows.
    draws = np.random.default_rng(7)
    reps = []
    for _ in range(50):
        idx = draws.integers(0, 12, size=12)
        reps.append(compute_metrics(r[idx], m[idx]))
    for key in METRIC_KEYS:
        values = np.array([rep[key] for rep in reps])
        np.testing.assert_allclose(ci[key], np.quantile(values, [0.05, 0.95]), rtol=1e-12)
    point = compute_metrics(r, m)
    for key in METRIC_KEYS:
        assert ci[key][0] <= point[key] + 1e-9 and point[key] - 1e-9 <= ci[key][1]


def test_bootstrap_undefined_metric_gives_nan_interval():
    ci = bootstrap_ci([[1.0, 2.0], [2.0, 3.0]], [[0, 0], [1, 1]], n_boot=20)
    assert all(math.isnan(x) for x in ci["delta_switch"])
    assert ci["seq_return"][0] <= ci["seq_return"][1]


@pytest.mark.parametrize(
    ("returns", "dynamics", "error", "match"),
    [
        ([[1.0, np.nan]], [[0, 0]], ValueError, r"returns\[0, 1\]"),
        ([[1.0], [np.inf]], [[0], [0]], ValueError, r"returns\[1, 0\]"),
        ([[1.0, 2.0]], [[0, 0, 0]], ValueError, "shape"),
        ([1.0, 2.0], [0, 0], ValueError, "2-D"),
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), ValueError, "empty"),
        ([[1.0, 2.0]], [[0.0, 1.0]], TypeError, "integer"),
        ([["a", "b"]], [[0, 1]], TypeError, "real numbers"),
    ],
)
def test_bad_input_raises_naming_the_problem(returns, dynamics, error, match):
    with pytest.raises(error, match=match):
        compute_metrics(returns, dynamics)


def test_bad_options_raise():
    with pytest.raises(ValueError, match="zs"):
        compute_metrics(R_SWITCH, M_SWITCH, zs="mean")
    with pytest.raises(ValueError, match="max_len"):
        delta_by_phase_episode(R_SWITCH, M_SWITCH, max_len=0)
    with pytest.raises(ValueError, match="baseline"):
        delta_by_episode(R_SWITCH, M_SWITCH, baseline="x")
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_ci(R_SWITCH, M_SWITCH, confidence=1.0)
    with pytest.raises(ValueError, match="n_boot"):
        bootstrap_ci(R_SWITCH, M_SWITCH, n_boot=0)


@pytest.mark.parametrize(
    "returns",
    [
        [[1.0 + 2.0j, 0.5]],
        np.array([[1.0 + 0.0j, 0.5]]),
        [[True, False]],
        np.array([[1, 2]], dtype=object) + np.array([[0, 1j]], dtype=object),
    ],
)
def test_complex_boolean_and_non_real_returns_are_refused(returns):
    with pytest.raises(TypeError, match="returns must hold real numbers"):
        compute_metrics(returns, [[0, 0]])


def test_huge_integer_returns_name_the_argument():
    with pytest.raises(ValueError, match="returns holds an integer too large"):
        compute_metrics([[10**400, 1]], [[0, 0]])


def test_returns_near_the_float_limit_give_finite_metrics():
    big = 1e308
    r = [[big, big, big], [big, -big, big]]
    m = [[0, 0, 1], [2, 2, 2]]
    metrics = compute_metrics(r, m)
    assert metrics["zs_return"] == pytest.approx(big)
    assert metrics["seq_return"] == pytest.approx(big / 6 * 4)
    assert all(math.isfinite(v) for v in metrics.values())
    np.testing.assert_allclose(mean_return_by_episode(r), [big, 0.0, big])
    assert np.isfinite(delta_by_episode(r, m)).all()
    ci = bootstrap_ci([[big, big], [big, big]], [[0, 0], [1, 1]], n_boot=20)
    assert ci["seq_return"] == (big, big)


def test_a_delta_beyond_the_float_range_raises_naming_it():
    # R_ZS(0) = -1e308 and a later episode of the phase earns +1e308: the true Δ_Adapt is 2e308.
    with pytest.raises(ValueError, match="delta_adapt"):
        compute_metrics([[-1e308, 1e308]], [[0, 0]])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"seed": -1}, ValueError, "seed must be an int >= 0, got -1"),
        ({"seed": 1.5}, TypeError, "seed must be an int"),
        ({"n_boot": True}, TypeError, "n_boot must be an int"),
        ({"confidence": 0.0}, ValueError, "confidence must be a finite number > 0"),
        ({"confidence": "high"}, TypeError, "confidence"),
        ({"zs": 3}, TypeError, "zs must be one of"),
    ],
)
def test_bootstrap_arguments_are_named_in_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        bootstrap_ci(R_SWITCH, M_SWITCH, **{"n_boot": 5, **kwargs})


def test_zero_by_construction_flags_deltas_whose_episodes_are_their_own_baseline():
    fresh = [[0, 0, 1, 1], [2, 3, 3, 3]]  # every dynamics met once: switches are unique first encounters
    assert zero_by_construction(fresh) == {"delta_in_context": False, "delta_switch": True, "delta_adapt": False}
    assert compute_metrics(np.random.default_rng(0).random((2, 4)), fresh)["delta_switch"] == 0.0
    dr = [[0, 1, 2], [3, 4, 5]]
    assert zero_by_construction(dr) == {"delta_in_context": True, "delta_switch": True, "delta_adapt": False}
    recurring = [[0, 0, 1, 1], [1, 1, 0, 0]]  # the same two dynamics in both lifetimes
    assert not any(zero_by_construction(recurring).values())
    static = [[7, 7], [7, 7]]  # no switch: Δ_Switch is undefined, not 0
    assert not zero_by_construction(static)["delta_switch"]


def test_phase_episode_counts_are_the_sample_sizes_of_the_phase_curve():
    assert phase_episode_counts(M_SWITCH, max_len=3).tolist() == [5, 3, 0]
    assert phase_episode_counts(M_SWITCH, max_len=None).tolist() == [5, 3]
    with pytest.raises(ValueError, match="max_len"):
        phase_episode_counts(M_SWITCH, max_len=0)
