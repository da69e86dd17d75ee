"""The Kinetix-NS test split: shipped test physics that recur, served per level, and a valid level set.

The validity numbers themselves (solver, fixed-best, random) are measured in full by
``scripts/check_kinetix_levels.py`` and stored per level; these tests check the stored records
against the shipped data and replay a seeded sample of their plans, which proves solvability of
the sampled physics deterministically.
"""

import json
from collections import Counter

import gymnasium as gym
import numpy as np
import pytest

from cicrl_bench.kinetix.feasibility import feasible, violations
from cicrl_bench.kinetix.level import load
from cicrl_bench.kinetix.physics import DRIFT_END, DRIFT_START, TABLE4, PhysicsProfile, drift_physics
from cicrl_bench.kinetix.profile_set import (
    SLOTS,
    TEST_PHYSICS_VERSION,
    ShippedProfile,
    feasible_profiles,
    load_test_profiles,
    profile_set_path,
)
from cicrl_bench.kinetix.solver import Plan, play
from cicrl_bench.kinetix.validity import (
    MAX_RANDOM,
    MIN_GAP,
    MIN_SERVED,
    RANDOM_ROLLOUTS,
    drift_alphas,
    load_record,
    random_wins,
)
from cicrl_bench.kinetix.world import KinetixWorld, level_pool
from cicrl_bench.resources import levels_dir
from cicrl_bench.schedules import ALPHA_PATTERNS

PATHS = sorted((levels_dir() / "kinetix").glob("*.json"))
LEVELS = [load(p) for p in PATHS]
IDS = [lv.name for lv in LEVELS]
ZERO = np.zeros(6)


def test_the_shipped_test_physics_are_table4_draws_of_this_version():
    profiles = load_test_profiles()
    assert len(profiles) == 64
    assert [p.index for p in profiles] == list(range(64))
    data = json.loads(profile_set_path().read_text())
    assert data["version"] == TEST_PHYSICS_VERSION
    for p in profiles:
        assert len(p.table) == SLOTS
        for name in ("gravity", "joint_stiffness", "base_friction", "thruster_power", "motor_power"):
            kind, a, b, scale = TABLE4[name]
            lo, hi = (a * scale, b * scale) if kind == "logu" else (a, b)
            assert lo <= getattr(p.globals, name) <= hi * (1 + 1e-12)
    # spread over Table 4's ranges, not clustered
    gravity = np.array([p.globals.gravity for p in profiles])
    assert gravity.min() < 3.0 and gravity.max() > 17.0


def test_a_corrupt_profile_file_is_an_error_naming_file_and_field(tmp_path):
    data = json.loads(profile_set_path().read_text())
    data["profiles"][3]["gravity"] = 25.0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"bad.json: profiles\[3\].gravity must be in Table 4's range"):
        load_test_profiles(path)
    data["profiles"][3] = {"gravity": 1.0}
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"profiles\[3\] must have exactly the keys"):
        load_test_profiles(path)


def test_a_shipped_profile_applies_its_rows_body_by_body():
    p = load_test_profiles()[5]
    dens, fric, rest = p.objects([2.0, 1.0, 3.0], [9.0] * 3, [0.9] * 3)
    assert np.allclose(dens, [2.0 * p.table[0][0], p.table[1][0], 3.0 * p.table[2][0]])
    assert np.allclose(fric, [row[1] for row in p.table[:3]])
    assert np.allclose(rest, [row[2] for row in p.table[:3]])
    with pytest.raises(ValueError, match="covers 12 bodies"):
        p.objects([1.0] * 13, [1.0] * 13, [0.0] * 13)


def test_test_split_serves_only_shipped_profiles_that_satisfy_the_levels_rules():
    world = KinetixWorld(split="test", obs_mode="symbolic")
    rng = np.random.default_rng(0)
    shipped = {p.index: p for p in load_test_profiles()}
    for _ in range(40):
        world.begin_lifetime(rng)
        prof = world.make_dynamics({}, rng)
        assert isinstance(prof, ShippedProfile)
        assert shipped[prof.index] == prof
        assert feasible(world.level, prof), (world.level.name, violations(world.level, prof))


@pytest.mark.parametrize("level", LEVELS, ids=IDS)
def test_every_level_is_served_enough_profiles_and_rejects_only_by_its_rules(level):
    served = feasible_profiles(level)
    assert len(served) >= MIN_SERVED
    if not level.feasibility:
        assert len(served) == 64


def test_dynamics_recur_across_test_lifetimes_under_ids_that_name_the_profile():
    env = gym.make("CICRL/Kinetix-NS-v0", split="test", obs_mode="symbolic", episodes=25)
    lifetimes = []
    for seed in range(12):
        env.reset(seed=seed)
        plan = env.unwrapped.plan
        lifetimes.append({plan.dynamics(j)[1] for j in range(25)})
    env.close()
    seen = Counter(i for ids in lifetimes for i in ids)
    assert sum(1 for k in seen.values() if k >= 2) >= 5, seen
    world = KinetixWorld(split="test", obs_mode="symbolic")
    # the id is a digest of the set's version and the profile's index, nothing process-dependent;
    # saved results name the test dynamics by these ids, so they must not change within a version
    ids = {world.dynamics_id(p) for p in load_test_profiles()}
    assert len(ids) == 64 and set(seen) <= ids
    assert world.dynamics_id(load_test_profiles()[0]) == 3105718641079162498


def test_training_draws_fresh_profiles_never_a_shipped_one():
    world = KinetixWorld(split="train", obs_mode="symbolic", size="S")
    rng = np.random.default_rng(0)
    shipped_ids = {world.dynamics_id(p) for p in load_test_profiles()}
    shipped_globals = {p.globals for p in load_test_profiles()}
    world.begin_lifetime(rng)
    for _ in range(500):
        prof = world.make_dynamics({}, rng)
        assert not isinstance(prof, ShippedProfile)
        assert world.dynamics_id(prof) not in shipped_ids and prof.globals not in shipped_globals


def test_drift_endpoints_lie_inside_table4_and_inside_every_levels_rules():
    for name, start in DRIFT_START.items():
        end = DRIFT_END[name]
        if name in TABLE4:
            kind, a, b, scale = TABLE4[name]
            lo, hi = (a * scale, b * scale) if kind == "logu" else (a, b)
            assert lo <= min(start, end) and max(start, end) <= hi, name
    broken = {
        (lv.name, a): violations(lv, drift_physics(a))
        for lv in LEVELS
        for a in drift_alphas()
        if violations(lv, drift_physics(a))
    }
    assert not broken


def test_drift_alphas_cover_every_pattern_at_25_episodes():
    alphas = drift_alphas()
    assert alphas[0] == 0.0 and alphas[-1] == 1.0
    for pattern in ALPHA_PATTERNS.values():
        assert {pattern(j / 25) for j in range(25)} <= set(alphas)


@pytest.mark.parametrize("level", LEVELS, ids=IDS)
def test_every_level_has_a_current_record_that_passes(level):
    record = load_record(level.name)
    assert record is not None, f"no validation record for {level.name}; run scripts/check_kinetix_levels.py --write"
    assert record.stale(level) is None, record.stale(level)
    served = [p.index for p in feasible_profiles(level)]
    keys = [f"profile:{i}" for i in served] + [f"alpha:{a!r}" for a in drift_alphas()]
    assert not record.unsolved and all(record.plan_for(k) is not None for k in keys)
    s = record.summary
    assert s["served"] == len(served) and s["solver"] == 1.0
    assert s["gap"] >= MIN_GAP and s["fixed_best"] == pytest.approx(
        sum(record.fixed_wins.values()) / len(served), abs=1e-4
    )
    assert all(wins <= MAX_RANDOM * n and n == RANDOM_ROLLOUTS for wins, n in s["random"].values())
    assert s["do_nothing_wins"] == 0 and s["passed"]


@pytest.mark.slow
@pytest.mark.parametrize("level", LEVELS[:: max(1, len(LEVELS) // 4)], ids=lambda level: level.name)
def test_the_recorded_random_wins_are_reproduced(level):
    record = load_record(level.name)
    assert record is not None
    assert random_wins(level, feasible_profiles(level)) == {k: tuple(v) for k, v in record.summary["random"].items()}


def _sample(level, k, seed=0):
    rng = np.random.default_rng([seed, len(level.name), sum(level.name.encode())])
    served = [p.index for p in feasible_profiles(level)]
    alphas = drift_alphas()
    picks = [f"profile:{i}" for i in rng.choice(served, size=k, replace=False)]
    return picks + [f"alpha:{alphas[i]!r}" for i in rng.choice(len(alphas), size=2, replace=False)]


def _physics(key):
    kind, value = key.split(":")
    return load_test_profiles()[int(value)] if kind == "profile" else drift_physics(float(value))


@pytest.mark.parametrize("level", LEVELS, ids=IDS)
def test_recorded_plans_win_a_sample_of_served_physics_and_idling_does_not(level):
    record = load_record(level.name)
    assert record is not None
    for key in _sample(level, 3):
        plan = record.plan_for(key)
        assert play(level, _physics(key), plan.policy()).success, (level.name, key, plan.to_json())
        assert not play(level, _physics(key), lambda sim: ZERO).success
    assert not play(level, PhysicsProfile(level.physics), lambda sim: ZERO).success


@pytest.mark.parametrize("level", LEVELS, ids=IDS)
def test_the_fixed_best_plan_wins_and_loses_where_its_record_says(level):
    record = load_record(level.name)
    assert record is not None and record.fixed_best is not None
    plan = record.plans[record.fixed_best]
    rng = np.random.default_rng(len(level.name))
    keys = sorted(record.fixed_wins)
    for key in rng.choice(keys, size=2, replace=False):
        assert play(level, _physics(key), plan.policy()).success == record.fixed_wins[key], key


def test_plans_round_trip_through_json_and_reject_bad_fields():
    plan = Plan(hold=8, slots=(0, 4), values=((0.5, 1.0), (-1.0, 0.25)), delay=3)
    assert Plan.from_json(json.loads(json.dumps(plan.to_json()))) == plan
    # a retimed plan covers the episode with ceil(256 / hold) segments, the last one cut short
    long = Plan(hold=20, slots=(0,), values=((1.0,),) * 13)
    assert Plan.from_json(long.to_json()) == long
    for bad, message in [
        ({"hold": 0, "slots": [0], "values": []}, "plan.hold must be an integer in 1..256"),
        ({"hold": 8, "slots": [9], "values": []}, "plan.slots must be distinct action entries"),
        ({"hold": 8, "slots": [4], "values": [[-0.5]]}, r"plan.values\[0\] entry for slot 4 must be in \[0, 1\]"),
        ({"hold": 8, "slots": [0], "values": [[0.1]], "extra": 1}, "unknown keys"),
        ({"controller": "hover", "params": {}}, "must give every parameter"),
        ({"hold": 20, "slots": [0], "values": [[0.0]] * 14}, "at most 13 rows"),
    ]:
        with pytest.raises(ValueError, match=message):
            Plan.from_json(bad)


def test_the_level_pool_has_no_example_level():
    assert "example_car" not in [lv.name for lv in level_pool()]
    assert (levels_dir() / "examples" / "example_car.json").is_file()


def test_the_solver_returns_the_stored_solution_where_it_wins():
    from cicrl_bench.kinetix.solver import solve

    level = load(levels_dir() / "kinetix" / "thrust_aim.json")
    result = solve(level, PhysicsProfile(level.physics))
    assert result.source == "stored" and result.rollouts == 1


@pytest.mark.slow
def test_the_solver_is_seeded_and_its_plan_replays_in_the_environment():
    from cicrl_bench.kinetix.solver import solve

    level = load(levels_dir() / "kinetix" / "thrust_aim.json")
    prof = next(p for p in load_test_profiles() if feasible(level, p))
    first = solve(level, prof, seed=3, try_stored=False, budget=400)
    again = solve(level, prof, seed=3, try_stored=False, budget=400)
    assert first.plan == again.plan and first.rollouts == again.rollouts
    assert first.plan is not None and first.source == "planner"
    assert play(level, prof, first.plan.policy()).success
    # the same plan through the environment's float32 action path
    world = KinetixWorld(split="test", levels=[str(levels_dir() / "kinetix" / "thrust_aim.json")], obs_mode="symbolic")
    world.begin_lifetime(np.random.default_rng(0))
    world.reset_world(prof, np.random.default_rng(0))
    policy, done, success = first.plan.policy(), False, False
    while not done:
        _, _, done, success, _ = world.step_world(np.asarray(policy(world.sim), dtype=np.float32))
    assert success


@pytest.mark.slow
def test_solver_agent_wins_every_test_episode_and_fixed_best_does_not():
    import cicrl_bench
    from cicrl_bench.kinetix.agents import FixedBestAgent, SolverAgent

    kwargs = {"split": "test", "obs_mode": "symbolic", "episodes": 6}
    solver = cicrl_bench.evaluate(SolverAgent(), "CICRL/Kinetix-NS-v0", num_lifetimes=6, seed=0, env_kwargs=kwargs)
    assert solver.successes.all()
    drift_kwargs = {**kwargs, "schedule": "sinus", "episodes": 25}  # the recorded α values
    drift = cicrl_bench.evaluate(SolverAgent(), "CICRL/Kinetix-NS-v0", num_lifetimes=1, seed=0, env_kwargs=drift_kwargs)
    assert drift.successes.all()
    fixed = cicrl_bench.evaluate(FixedBestAgent(), "CICRL/Kinetix-NS-v0", num_lifetimes=6, seed=0, env_kwargs=kwargs)
    assert 0 < fixed.successes.mean() < 1
