"""The XLand-NS oracle plays real worlds by executing planner plans."""

from __future__ import annotations

import numpy as np
import pytest

from cicrl_bench.xland import constants as C
from cicrl_bench.xland import engine
from cicrl_bench.xland.generator import sample_ruleset
from cicrl_bench.xland.layouts import get_layout
from cicrl_bench.xland.oracle import OracleAgent, XLandOracle, abstract_state
from cicrl_bench.xland.ruleset import Ruleset
from cicrl_bench.xland.scalar import ScalarWorld
from cicrl_bench.xland.world import XLandWorld


def _play(world: XLandWorld, ruleset: Ruleset, rng: np.random.Generator) -> tuple[bool, int]:
    world.reset_world(ruleset, rng)
    oracle = XLandOracle()
    for t in range(world.max_episode_steps):
        _, _, done, success, _ = world.step_world(oracle.act_world(world))
        if done:
            return success, t + 1
    return False, world.max_episode_steps


def test_oracle_solves_a_hand_built_chain():
    # pick the green square (-> yellow star), put it next to the purple pyramid (-> blue key),
    # then put the red ball next to the key
    rs = Ruleset(
        goal=(C.GOAL_TILE_NEAR, C.BALL, C.RED, C.KEY, C.BLUE),
        rules=(
            (C.RULE_AGENT_HOLD, C.SQUARE, C.GREEN, 0, 0, C.STAR, C.YELLOW),
            (C.RULE_TILE_NEAR, C.PYRAMID, C.PURPLE, C.STAR, C.YELLOW, C.KEY, C.BLUE),
        ),
        init_tiles=((C.BALL, C.RED), (C.SQUARE, C.GREEN), (C.PYRAMID, C.PURPLE)),
    )
    world = XLandWorld(preset="small")
    rng = np.random.default_rng(0)
    results = [_play(world, rs, rng) for _ in range(10)]
    assert sum(ok for ok, _ in results) >= 9


@pytest.mark.slow
def test_oracle_success_rate_on_generated_rulesets():
    rates = {}
    for preset, floor in (("trivial", 0.9), ("small", 0.8)):
        world = XLandWorld(preset=preset)
        rng = np.random.default_rng(1)
        wins = [_play(world, sample_ruleset(rng, preset), rng)[0] for _ in range(40)]
        rates[preset] = np.mean(wins)
        assert rates[preset] >= floor, rates


@pytest.mark.parametrize("layout", ["R2", "R9"])
def test_oracle_opens_doors_to_reach_other_rooms(layout):
    world = XLandWorld(preset="trivial", layout=layout)
    rng = np.random.default_rng(3)
    wins = [_play(world, sample_ruleset(rng, "trivial"), rng)[0] for _ in range(10)]
    assert np.mean(wins) >= 0.7


class _HandBuiltWorld:
    """A ScalarWorld with the accessors the oracle reads (its ruleset among them)."""

    def __init__(self, ruleset: Ruleset, state):
        self.ruleset = ruleset
        self.scalar = ScalarWorld(*state.grid.shape[1:3], view_size=5, max_steps=100)
        self.scalar.load(state)

    def __getattr__(self, name):
        return getattr(self.scalar, name)


def test_oracle_opens_a_locked_door_with_its_key():
    # two rooms split by a locked yellow door; the agent (left) holds the yellow key and must go
    # next to the red ball (right)
    rs = Ruleset(goal=(C.GOAL_AGENT_NEAR, C.BALL, C.RED, 0, 0), rules=(), init_tiles=((C.BALL, C.RED),))
    grid = get_layout("R2").generate(np.random.default_rng(0))
    grid[grid[..., 0] == C.DOOR_CLOSED] = (C.DOOR_LOCKED, C.YELLOW)
    keys = np.ones((1, grid.shape[0] * grid.shape[1]))
    keys[0, 4 * 9 + 7], keys[0, 4 * 9 + 1] = 0.0, 0.5  # the ball at (4, 7), then the agent at (4, 1)
    goals, rules, tiles, counts = engine.stack_rulesets([rs])
    state = engine.reset(grid[None], goals, rules, tiles, counts, keys, np.array([C.UP]))
    state.pocket[0] = (C.KEY, C.YELLOW)
    world = _HandBuiltWorld(rs, state)
    oracle = XLandOracle()
    for _ in range(100):
        _, done, success = world.step(oracle.act_world(world))
        if done:
            break
    assert success and (world.grid[..., 0] == C.DOOR_OPEN).sum() == 1


def test_oracle_is_deterministic():
    world = XLandWorld(preset="medium")
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(5)
        runs.append([_play(world, sample_ruleset(rng, "medium"), rng) for _ in range(5)])
    assert runs[0] == runs[1]


def test_abstract_state_reads_floor_and_pocket():
    grid = np.zeros((3, 3, 2), dtype=np.uint8)
    grid[..., 0] = C.FLOOR
    grid[1, 1] = (C.BALL, C.RED)
    grid[0, 2] = (C.GOAL, C.BLUE)
    state = abstract_state(grid, (C.KEY, C.GREEN))
    assert state.floor == ((C.BALL, C.RED), (C.GOAL, C.BLUE)) and state.pocket == (C.KEY, C.GREEN)
    assert abstract_state(grid, (0, 0)).pocket is None


def test_oracle_agent_protocol():
    import gymnasium as gym

    import cicrl_bench  # noqa: F401  (registers the ids)

    envs = gym.vector.SyncVectorEnv([lambda: gym.make("CICRL/XLand-NS-v0", preset="trivial", episodes=2)] * 2)
    agent = OracleAgent()
    agent.bind(envs)
    with pytest.raises(ValueError, match="num_envs must be the 2 envs bind"):
        agent.reset(3)
    with pytest.raises(TypeError, match="num_envs must be an int"):
        agent.reset(2.0)
    agent.reset(np.int64(2), [0, 1])
    obs, _ = envs.reset(seed=0)
    total = np.zeros(2)
    for _ in range(300):
        actions = agent.act(obs)
        assert actions.shape == (2,) and envs.action_space.contains(actions)
        obs, reward, *_ = envs.step(actions)
        total += reward
    assert (total > 0).all()
    envs.close()
