"""Schedules produce the switch patterns they promise, deterministically."""

import math

import numpy as np
import pytest
from support import gaps, hang_guard

from cicrl_bench import schedules as S


def keys(schedule, episodes=25, seed=0):
    return [p.key for p in S.make_schedule(schedule).plan(episodes, np.random.default_rng(seed))]


def test_random_switching_gaps_lie_in_1_to_10_and_cover_it():
    seen = []
    for seed in range(400):
        ks = keys("random", 60, seed)
        seen += gaps(ks)
        assert ks == sorted(ks)  # each phase is new dynamics
    assert set(seen) == set(range(1, 11))
    counts = np.bincount(seen, minlength=11)[1:]
    assert counts.min() > 0.6 * counts.mean()  # roughly uniform


def test_static_never_changes_dr_always_changes_fixed_is_regular():
    assert set(keys("static")) == {0}
    assert keys("dr") == list(range(25))
    assert gaps([p.key for p in S.FixedSwitching(4).plan(25, None)]) == [4] * 6


def test_ab_loop_alternates_two_keys_with_its_period():
    ks = [p.key for p in S.ABLoop(period=3).plan(25, None)]
    assert set(ks) == {0, 1} and gaps(ks) == [3] * 8
    assert all(a != b for a, b in zip(ks[2::3], ks[3::3]))


def test_eras_switch_regime_at_boundary():
    for seed in range(50):
        ks = keys("static_then_fast", 50, seed)
        assert set(ks[:25]) == {0} and ks[25] != 0
        assert all(1 <= g <= 5 for g in gaps(ks[25:]))
        ks = keys("fast_then_static", 50, seed)
        assert len(set(ks[25:])) == 1 and ks[25] not in ks[:25]


def test_depth_increase_goes_linearly_from_0_to_3():
    plan = S.DepthIncrease().plan(25, None)
    depths = [p.params_dict()["depth"] for p in plan]
    assert depths[0] == 0 and depths[-1] == 3 and depths == sorted(depths)
    assert sorted(set(depths)) == [0, 1, 2, 3] and [p.key for p in plan] == depths


def test_cosmetic_phases_name_their_recolouring():
    plan = S.RandomCosmetic().plan(25, np.random.default_rng(1))
    assert all(p.params_dict() == {"cosmetic": p.key} for p in plan) and plan[0].key == 0


@pytest.mark.parametrize(
    "pattern,formula",
    [
        ("linear", lambda t: t),
        ("step", lambda t: math.floor(8 * t) % 2),
        ("sinus", lambda t: 0.5 * (1 + math.sin(8 * math.pi * t))),
        ("sawtooth", lambda t: (4 * t) % 1),
    ],
)
def test_drift_alpha_follows_seed_formulas_and_regimes_bin_alpha(pattern, formula):
    plan = S.make_schedule(pattern).plan(25, None)
    for j, phase in enumerate(plan):
        params = phase.params_dict()
        assert params["alpha"] == pytest.approx(formula(j / 25), abs=1e-12)
        assert 0 <= params["alpha"] <= 1
        assert phase.key == params["regime"] == min(int(params["alpha"] * 5), 4)


def test_step_pattern_flips_four_full_times_between_two_regimes():
    ks = keys("step")
    assert set(ks) == {0, 4} and len(gaps(ks)) == 7


def test_plans_are_deterministic_and_names_resolve():
    for name in S.SCHEDULE_NAMES:
        assert keys(name, 40, 7) == keys(name, 40, 7)
    assert S.make_schedule("random", n_min=2, n_max=3) == S.RandomSwitching(2, 3)
    sched = S.Static()
    assert S.make_schedule(sched) is sched


def test_bad_schedule_names_and_options_raise():
    with pytest.raises(ValueError, match="unknown schedule 'often'"):
        S.make_schedule("often")
    with pytest.raises(ValueError, match="n_max must be >= n_min"):
        S.make_schedule("random", n_min=5, n_max=2)
    with pytest.raises(TypeError, match="bad options for schedule 'static'"):
        S.make_schedule("static", n=3)
    with pytest.raises(ValueError, match="pattern must be one of"):
        S.ContinuousDrift("zigzag")
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        S.FixedSwitching(0)
    with pytest.raises(TypeError, match="n must be an int"):
        S.FixedSwitching(2.5)


HUGE = 10**12


@pytest.mark.parametrize("name", S.SCHEDULE_NAMES)
def test_plans_are_lazy_so_a_huge_lifetime_plans_at_once(name):
    schedule = S.make_schedule(name)
    with hang_guard(20):
        plan = schedule.plan(HUGE, np.random.default_rng(0))
        assert len(plan) == HUGE
        start = plan[:10]
        assert all(isinstance(p, S.Phase) and 0 <= p.key < plan.key_limit for p in start)
        if isinstance(schedule, S.IndexedSchedule):  # a function of the episode: any phase at once
            assert plan[-1] == plan[HUGE - 1] and 0 <= plan[-1].key < plan.key_limit
    with pytest.raises(IndexError, match="outside a lifetime"):
        plan[HUGE]
    with pytest.raises(TypeError, match="plan indices"):
        plan[1.0]


@pytest.mark.parametrize("name", S.SCHEDULE_NAMES)
def test_lazy_plans_do_not_depend_on_the_order_they_are_read_in(name):
    schedule = S.make_schedule(name)
    in_order = list(schedule.plan(60, np.random.default_rng(3)))
    backwards = schedule.plan(60, np.random.default_rng(3))
    assert [backwards[j] for j in reversed(range(60))][::-1] == in_order
    assert schedule.plan(60, np.random.default_rng(3))[10:20] == in_order[10:20]
    assert all(0 <= p.key < backwards.key_limit for p in in_order)


def test_random_phase_lengths_are_drawn_once_each_as_the_plan_is_read():
    # the plan of the CICRL paper's random switching: one U{1..10} draw per phase, in order
    rng = np.random.default_rng(5)
    lengths = [int(rng.integers(1, 11)) for _ in range(40)]
    expected = [k for k, n in enumerate(lengths) for _ in range(n)][:100]
    assert keys("random", 100, 5) == expected


def test_eras_keep_their_tail_keys_apart_from_the_head_whatever_the_boundary():
    for boundary in (1, 7, 30):
        plan = S.fast_then_static(boundary=boundary).plan(40, np.random.default_rng(2))
        head, tail = {p.key for p in plan[:boundary]}, {p.key for p in plan[boundary:]}
        assert not head & tail and len(tail) == 1


def test_schedules_state_the_phase_params_they_use():
    plain = frozenset({frozenset()})
    assert all(S.make_schedule(n).phase_params == plain for n in ("static", "fixed", "random", "dr", "ab_loop"))
    assert S.make_schedule("depth").phase_params == {frozenset({"depth"})}
    assert S.make_schedule("cosmetic").phase_params == {frozenset({"cosmetic"})}
    assert S.make_schedule("sinus").phase_params == {frozenset({"alpha", "regime"})}
    assert S.Eras(S.Static(), S.DepthIncrease()).phase_params == plain | {frozenset({"depth"})}
    for name in S.SCHEDULE_NAMES:  # what a plan carries is what the schedule states
        plan = S.make_schedule(name).plan(30, np.random.default_rng(0))
        assert {frozenset(p.params_dict()) for p in plan} <= S.make_schedule(name).phase_params
    assert S.schedules_for(plain) == (
        "static",
        "fixed",
        "random",
        "ns",
        "dr",
        "static_then_fast",
        "fast_then_static",
        "ab_loop",
    )
