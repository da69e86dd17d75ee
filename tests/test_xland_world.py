"""XLandWorld: the Domain of XLand-NS (arguments, spaces, dynamics params, episodes, rendering)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import splits
from cicrl_bench.xland.ruleset import Ruleset
from cicrl_bench.xland.world import XLandSource, XLandWorld

HOLD_BALL = Ruleset(goal=(C.GOAL_AGENT_HOLD, C.BALL, C.RED, 0, 0), rules=(), init_tiles=((C.BALL, C.RED),))


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"preset": "huge"}, ValueError, "preset"),
        ({"preset": 3}, TypeError, "preset"),
        ({"split": "val"}, ValueError, "split"),
        ({"layout": "R5"}, ValueError, "layout"),
        ({"view_size": 4}, ValueError, "view_size"),
        ({"view_size": 1}, ValueError, "view_size"),
        ({"view_size": 10**6}, ValueError, "view_size"),
        ({"view_size": 5.0}, TypeError, "view_size"),
        ({"max_steps": 0}, ValueError, "max_steps"),
        ({"max_steps": 2.5}, TypeError, "max_steps"),
        ({"pool": []}, ValueError, "pool"),
        ({"pool": "rulesets"}, TypeError, "pool"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, error, name):
    with pytest.raises(error, match=name):
        XLandWorld(**kwargs)


def test_spaces_and_limits():
    world = XLandWorld(view_size=7)
    assert world.observation_space.shape == (7, 7, 2) and world.observation_space.dtype == np.uint8
    assert world.observation_space.high[0, 0].tolist() == [C.NUM_TILES - 1, C.NUM_COLORS - 1]
    assert world.action_space.n == 6
    assert world.reward_range == (0.0, 1.0)
    assert world.max_episode_steps == 3 * 9 * 9
    assert XLandWorld(layout="R9-25x25").max_episode_steps == 3 * 25 * 25
    assert XLandWorld(max_steps=40).max_episode_steps == 40


def test_train_rulesets_avoid_the_test_split_and_test_draws_come_from_it():
    rng = np.random.default_rng(0)
    train = XLandWorld(preset="trivial")
    uids = splits.test_uids()
    assert all(train.make_dynamics({}, rng).uid not in uids for _ in range(20))
    test = XLandWorld(preset="medium", split="test")
    shipped = set(splits.load_test_split("medium"))
    assert all(test.make_dynamics({}, rng) in shipped for _ in range(10))
    assert set(splits.load_test_split("high")) >= {test.make_dynamics({"depth": 3}, rng) for _ in range(5)}


def test_depth_params_pick_the_preset():
    world = XLandWorld(preset="trivial")
    rng = np.random.default_rng(1)
    for depth in range(4):
        assert world.make_dynamics({"depth": depth}, rng).depth == depth


def test_cosmetic_params_recolour_one_base_per_lifetime():
    world = XLandWorld(preset="medium")
    world.begin_lifetime(np.random.default_rng(5))
    rng = np.random.default_rng(6)
    base = world.make_dynamics({"cosmetic": 0}, rng)
    assert world.make_dynamics({"cosmetic": 0}, rng) is base
    variant = world.make_dynamics({"cosmetic": 1}, rng)
    assert variant.goal[0] == base.goal[0]
    assert [r[0] for r in variant.rules] == [r[0] for r in base.rules]
    assert [t for t, _ in variant.init_tiles] == [t for t, _ in base.init_tiles]
    assert variant.uid != base.uid
    world.begin_lifetime(np.random.default_rng(5))
    assert world.make_dynamics({"cosmetic": 0}, rng) == base  # the base is a function of the lifetime seed
    world.begin_lifetime(np.random.default_rng(7))
    assert world.make_dynamics({"cosmetic": 0}, rng) != base


def test_cosmetic_recolourings_in_train_never_serve_a_test_ruleset(monkeypatch):
    # make the recolouring the first permutation would give a "test" ruleset: it must be redrawn
    from cicrl_bench.xland import world as world_module
    from cicrl_bench.xland.ruleset import random_color_permutation
    from cicrl_bench.xland.splits import test_uids

    world = XLandWorld(preset="small")
    world.begin_lifetime(np.random.default_rng(5))
    base = world.make_dynamics({"cosmetic": 0}, np.random.default_rng(0))
    would_be = base.recolor(random_color_permutation(np.random.default_rng(6)))
    monkeypatch.setattr(world_module, "test_uids", lambda: test_uids() | {would_be.uid})
    served = world.make_dynamics({"cosmetic": 1}, np.random.default_rng(6))
    assert served.uid != would_be.uid and served.uid not in test_uids()
    assert served.goal[0] == base.goal[0]


@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"speed": 1}, "speed"),
        ({"depth": 4}, "depth"),
        ({"depth": True}, "depth"),
        ({"cosmetic": -1}, "cosmetic"),
        ({"depth": 1, "cosmetic": 1}, "depth"),
    ],
)
def test_bad_dynamics_params(params, name):
    world = XLandWorld()
    world.begin_lifetime(np.random.default_rng(0))
    with pytest.raises(ValueError, match=name):
        world.make_dynamics(params, np.random.default_rng(0))


def test_pool_draws_and_rejects_depth():
    other = Ruleset(goal=(C.GOAL_AGENT_NEAR, C.KEY, C.BLUE, 0, 0), rules=(), init_tiles=((C.KEY, C.BLUE),))
    world = XLandWorld(pool=[HOLD_BALL, other])
    rng = np.random.default_rng(0)
    assert {world.make_dynamics({}, rng) for _ in range(20)} == {HOLD_BALL, other}
    assert world.dynamics_id(other) == other.uid
    with pytest.raises(ValueError, match="depth"):
        world.make_dynamics({"depth": 1}, rng)


def _trajectory(seed: int, steps: int = 300):
    world = XLandWorld(preset="small", layout="R4")
    rng = np.random.default_rng(seed)
    world.begin_lifetime(rng)
    ruleset = world.make_dynamics({}, rng)
    out = [world.reset_world(ruleset, rng)]
    for _ in range(steps):
        obs, reward, done, success, extra = world.step_world(int(rng.integers(6)))
        assert extra == {}
        out.append((obs, reward, done, success, world.agent_position, world.agent_direction, world.pocket))
        if done:
            out.append(world.reset_world(ruleset, rng))
    return out


def test_episodes_are_deterministic_in_the_seed():
    a, b, c = _trajectory(3), _trajectory(3), _trajectory(4)
    flat = lambda traj: [np.asarray(x).tobytes() if isinstance(x, np.ndarray) else repr(x) for x in traj]  # noqa: E731
    assert flat(a) == flat(b)
    assert flat(a) != flat(c)


def test_reset_and_step_follow_the_ruleset():
    world = XLandWorld(pool=[HOLD_BALL], max_steps=500)
    for seed in range(50):  # a layout where the agent does not start in the ball's row
        obs = world.reset_world(HOLD_BALL, np.random.default_rng(seed))
        ball = tuple(int(v) for v in np.argwhere(world.grid[..., 0] == C.BALL)[0])
        if world.agent_position[0] != ball[0]:
            break
    assert world.observation_space.contains(obs)
    assert world.ruleset is HOLD_BALL and world.step_count == 0
    with pytest.raises(ValueError):
        world.grid[0, 0] = 0
    # walk along the agent's row to the ball's column, then to the ball's neighbour on the
    # agent's side, face the ball and pick it up: the episode succeeds
    below = world.agent_position[0] > ball[0]
    target = (ball[0] + (1 if below else -1), ball[1])
    for axis, forward, backward in ((1, C.RIGHT, C.LEFT), (0, C.DOWN, C.UP)):
        while world.agent_position[axis] != target[axis]:
            want = forward if world.agent_position[axis] < target[axis] else backward
            while world.agent_direction != want:
                world.step_world(C.TURN_RIGHT)
            world.step_world(C.MOVE_FORWARD)
    while world.agent_direction != (C.UP if below else C.DOWN):
        world.step_world(C.TURN_RIGHT)
    steps = world.step_count
    obs, reward, done, success, _ = world.step_world(C.PICK_UP)
    assert done and success and world.pocket == (C.BALL, C.RED)
    assert reward == pytest.approx(1 - 0.9 * (steps + 1) / 500, rel=1e-6)


def test_render_modes():
    world = XLandWorld(layout="R2")
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    world.reset_world(world.make_dynamics({}, rng), rng)
    image = world.render("rgb_array")
    assert image.shape == (9 * 24, 9 * 24, 3) and image.dtype == np.uint8
    text = world.render("ansi")
    lines = text.splitlines()
    assert len(lines) == 10 and all(len(line) == 18 for line in lines[:9])
    assert ("A" + "^>v<"[world.agent_direction]) in text and lines[-1].startswith("holding:")
    with pytest.raises(ValueError, match="human"):
        world.render("human")


def test_the_source_alone_gives_spaces_and_rulesets_without_a_world():
    source = XLandSource(preset="trivial", layout="R4", view_size=7, max_steps=30)
    assert source.observation_space == XLandWorld(view_size=7).observation_space
    assert source.max_episode_steps == 30 and source.layout.name == "R4"
    rng = np.random.default_rng(0)
    source.begin_lifetime(rng)
    ruleset = source.make_dynamics({}, rng)
    assert source.dynamics_id(ruleset) == ruleset.uid and ruleset.depth == 0
    assert not hasattr(source, "reset_world")


def test_the_source_states_which_schedule_phases_it_serves():
    assert XLandSource().phase_params == {frozenset(), frozenset({"depth"}), frozenset({"cosmetic"})}
    assert XLandSource(pool=[HOLD_BALL]).phase_params == {frozenset(), frozenset({"cosmetic"})}


def test_the_world_takes_exactly_the_source_options():
    assert inspect.signature(XLandWorld) == inspect.signature(XLandSource)
    assert list(inspect.signature(XLandSource).parameters) == [
        "preset",
        "split",
        "layout",
        "view_size",
        "max_steps",
        "pool",
    ]
