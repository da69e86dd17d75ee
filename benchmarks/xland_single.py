"""XLand-NS single env vs Farama Minigrid, random actions, measured in the same process.

    python benchmarks/xland_single.py [--steps 100000] [--clock wall|cpu]

Rows: the registered lifetime envs through ``gymnasium.make`` (wrappers included), the bare
``XLandWorld`` (its scalar step path, no lifetime protocol), and the batched engine stepping one
world (``engine.step`` + ``engine.observe`` with B=1), which the scalar path replaces for the
single env. Needs the ``benchmarks`` extra (``minigrid``) for the reference; without it only
XLand-NS is timed. ``--clock cpu`` times this process's CPU time instead of elapsed time, for
machines that other jobs share.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from common import CLOCKS, best_rate, row

import cicrl_bench  # noqa: F401  (registers the IDs)
from cicrl_bench.xland import engine
from cicrl_bench.xland.world import XLandWorld

N_ACTIONS = 1_000_003


def stepper(env_id: str, seed: int = 0, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=N_ACTIONS).tolist()

    def run(steps: int) -> None:
        step, reset = env.step, env.reset
        for i in range(steps):
            _, _, terminated, truncated, _ = step(actions[i % len(actions)])
            if terminated or truncated:
                reset()

    return run


def _world_and_ruleset(seed: int) -> tuple[XLandWorld, object, np.random.Generator]:
    """The default world (``XLand-NS-v0``'s arguments) and one ruleset of it."""
    world = XLandWorld()
    rng = np.random.default_rng(seed)
    world.begin_lifetime(rng)
    return world, world.make_dynamics({}, rng), rng


def world_stepper(seed: int = 0):
    """The bare world: ``step_world`` / ``reset_world`` under one fixed ruleset."""
    world, ruleset, rng = _world_and_ruleset(seed)
    world.reset_world(ruleset, rng)
    actions = np.random.default_rng(seed).integers(0, 6, size=N_ACTIONS).tolist()

    def run(steps: int) -> None:
        step, reset = world.step_world, world.reset_world
        for i in range(steps):
            if step(actions[i % len(actions)])[2]:
                reset(ruleset, rng)

    return run


def engine_stepper(seed: int = 0):
    """The batched engine on one world, as the single env stepped before its scalar path."""
    world, ruleset, rng = _world_and_ruleset(seed)
    offsets = engine.view_offsets(world.view_size)
    goals, rules, tiles, counts = engine.stack_rulesets([ruleset])

    def new_state() -> engine.XLandState:
        grid, keys, direction = engine.draw_episode(world.layout, rng)
        return engine.reset(grid[None], goals, rules, tiles, counts, keys[None], np.array([direction]))

    state = new_state()
    actions = np.random.default_rng(seed).integers(0, 6, size=(N_ACTIONS, 1))

    def run(steps: int) -> None:
        nonlocal state
        for i in range(steps):
            _, done, _ = engine.step(state, actions[i % len(actions)], world.max_episode_steps)
            engine.observe(state, offsets)
            if done[0]:
                state = new_state()

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall")
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    try:
        import minigrid  # noqa: F401

        reference = best_rate(stepper("MiniGrid-Empty-8x8-v0"), args.steps, clock=clock)
        print(row("Farama Minigrid MiniGrid-Empty-8x8-v0", reference))
    except ImportError:
        reference = None
        print("minigrid not installed: pip install -e '.[benchmarks]' for the reference")
    for env_id in ("CICRL/XLand-NS-v0", "CICRL/XLand-Static-v0"):
        print(row(f"{env_id} (single env)", best_rate(stepper(env_id), args.steps, clock=clock), reference))
    print(row("XLandWorld (bare world, scalar step)", best_rate(world_stepper(), args.steps, clock=clock), reference))
    engine_steps = max(args.steps // 10, 1)  # the slow path: fewer steps suffice
    print(row("engine.step + observe, B=1", best_rate(engine_stepper(), engine_steps, clock=clock), reference))


if __name__ == "__main__":
    main()
