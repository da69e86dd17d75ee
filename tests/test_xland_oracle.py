"""The XLand-NS oracle plays real worlds by executing planner plans."""

from __future__ import annotations

import numpy as np

from cicrl_bench.xland import constants as C
from cicrl_bench.xland.generator import sample_ruleset
from cicrl_bench.xland.oracle import OracleAgent, XLandOracle, abstract_state
from cicrl_bench.xland.ruleset import Ruleset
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
        rules=((C.RULE_AGENT_HOLD, C.SQUARE, C.GREEN, 0, 0, C.STAR, C.YELLOW),
               (C.RULE_TILE_NEAR, C.PYRAMID, C.PURPLE, C.STAR, C.YELLOW, C.KEY, C.BLUE)),
        init_tiles=((C.BALL, C.RED), (C.SQUARE, C.GREEN), (C.PYRAMID, C.PURPLE)),
    )
    world = XLandWorld(preset="small")
    rng = np.random.default_rng(0)
    results = [_play(world, rs, rng) for _ in range(10)]
    assert sum(ok for ok, _ in results) >= 9


def test_oracle_success_rate_on_generated_rulesets():
    rates = {}
    for preset, floor in (("trivial", 0.9), ("small", 0.8)):
        world = XLandWorld(preset=preset)
        rng = np.random.default_rng(1)
        wins = [_play(world, sample_ruleset(rng, preset), rng)[0] for _ in range(40)]
        rates[preset] = np.mean(wins)
        assert rates[preset] >= floor, rates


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
    agent.reset(2, [0, 1])
    obs, _ = envs.reset(seed=0)
    total = np.zeros(2)
    for _ in range(300):
        actions = agent.act(obs)
        assert actions.shape == (2,) and envs.action_space.contains(actions)
        obs, reward, *_ = envs.step(actions)
        total += reward
    assert (total > 0).all()
    envs.close()
