"""Natively batched XLand-NS throughput at several batch sizes (and XLand-MiniGrid under JAX, if installed).

    python benchmarks/xland_batched.py [--sizes 1 64 1024 8192] [--steps 200] [--clock wall|cpu]

Every column is env-steps/s (batch size × batched steps / seconds) with uniformly random actions:

* ``engine``: :func:`engine.step` + :func:`engine.observe` on one batch, no resets (the kernel);
* ``vector env``: ``gymnasium.make_vec("CICRL/XLand-NS-v0", vectorization_mode="vector_entry_point")``
  over ``--steps`` steps right after ``reset`` (few inner episodes end in that window);
* ``sustained``: the same env over whole inner-episode lengths (``3·H·W`` steps, after as many to
  warm up), so every world's episode ends once by success or step limit in the window: this
  includes the inner-episode resets, ruleset draws and lifetime bookkeeping of long runs.

``--steps`` is raised to at least ``20000 / batch size`` (and the sustained window to as many
episode lengths) so that small batches are timed long enough. ``--clock cpu`` times this
process's CPU time instead of elapsed time (for machines that other jobs share; XLand-MiniGrid's
column is then the CPU time of all its threads).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from common import CLOCKS

import cicrl_bench  # noqa: F401
from cicrl_bench.xland import engine

ENV_ID = "CICRL/XLand-NS-v0"


def _make(num_envs: int):
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    return envs


def engine_rate(num_envs: int, steps: int, clock: Callable[[], float]) -> float:
    """The engine alone: step and observe one batch of fresh worlds ``steps`` times."""
    envs = _make(num_envs)
    state, offsets, max_steps = envs.state, engine.view_offsets(envs.view_size), envs.max_episode_steps
    actions = np.random.default_rng(0).integers(0, 6, size=(steps, num_envs))
    start = clock()
    for a in actions:
        engine.step(state, a, max_steps)
        engine.observe(state, offsets)
    rate = num_envs * steps / (clock() - start)
    envs.close()
    return rate


def vector_rate(num_envs: int, steps: int, warm_up: int, clock: Callable[[], float]) -> float:
    """The vector env: ``warm_up`` untimed steps after reset, then ``steps`` timed ones."""
    envs = _make(num_envs)
    actions = np.random.default_rng(0).integers(0, 6, size=(warm_up + steps, num_envs))
    for a in actions[:warm_up]:
        envs.step(a)
    start = clock()
    for a in actions[warm_up:]:
        envs.step(a)
    rate = num_envs * steps / (clock() - start)
    envs.close()
    return rate


def jax_rate(num_envs: int, steps: int, clock: Callable[[], float]) -> float | None:
    """XLand-MiniGrid (JAX, CPU): ``num_envs`` envs, vmap + jit, ``steps`` steps in one ``lax.scan``.

    The whole rollout is one compiled call (how JAX code gets its speed); compilation is excluded.
    """
    try:
        import jax
        import xminigrid
    except ImportError:
        return None
    # default parameters: no benchmark download is needed (this machine may be offline)
    env, params = xminigrid.make("XLand-MiniGrid-R1-9x9")
    reset = jax.jit(jax.vmap(env.reset, in_axes=(None, 0)))
    step = jax.vmap(env.step, in_axes=(None, 0, 0))

    @jax.jit
    def rollout(timestep, actions):
        return jax.lax.scan(lambda ts, a: (step(params, ts, a), None), timestep, actions)[0]

    timestep = reset(params, jax.random.split(jax.random.key(0), num_envs))
    actions = jax.random.randint(jax.random.key(1), (steps, num_envs), 0, 6)
    jax.block_until_ready(rollout(timestep, actions))  # compile
    start = clock()
    jax.block_until_ready(rollout(timestep, actions))
    return num_envs * steps / (clock() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 8192])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall")
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    episode = gym.make(ENV_ID).unwrapped.domain.max_episode_steps
    header = ("envs", "engine", "vector env", "sustained", "XLand-MiniGrid (JAX CPU)")
    print(f"{header[0]:>6} {header[1]:>14} {header[2]:>14} {header[3]:>14} {header[4]:>26}   (env-steps/s)")
    for n in args.sizes:
        steps = max(args.steps, 20_000 // n)
        window = episode * math.ceil(steps / episode)
        ref = jax_rate(n, steps, clock)
        ref_text = f"{ref:>26,.0f}" if ref else f"{'not installed':>26}"
        print(
            f"{n:>6} {engine_rate(n, steps, clock):>14,.0f} "
            f"{vector_rate(n, steps, max(steps // 10, 1), clock):>14,.0f} "
            f"{vector_rate(n, window, window, clock):>14,.0f} {ref_text}",
            flush=True,
        )


if __name__ == "__main__":
    main()
