"""Natively batched XLand-NS throughput at several batch sizes (and XLand-MiniGrid under JAX, if installed).

    python benchmarks/xland_batched.py [--sizes 1 64 1024 8192] [--steps 200]

``--steps`` is the number of batched steps per measurement; env-steps/s = batch size × steps / time.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import cicrl_bench  # noqa: F401


def cicrl_rate(num_envs: int, steps: int) -> float:
    envs = gym.make_vec("CICRL/XLand-NS-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 6, size=(steps, num_envs))
    for a in actions[: max(steps // 10, 1)]:  # warm-up
        envs.step(a)
    start = time.perf_counter()
    for a in actions:
        envs.step(a)
    rate = num_envs * steps / (time.perf_counter() - start)
    envs.close()
    return rate


def jax_rate(num_envs: int, steps: int) -> float | None:
    """XLand-MiniGrid (JAX, CPU) stepping ``num_envs`` envs with vmap + jit, random actions."""
    try:
        import jax
        import xminigrid
    except ImportError:
        return None
    # default parameters: no benchmark download is needed (this machine may be offline)
    env, params = xminigrid.make("XLand-MiniGrid-R1-9x9")
    keys = jax.random.split(jax.random.key(0), num_envs)
    reset = jax.jit(jax.vmap(env.reset, in_axes=(None, 0)))
    step = jax.jit(jax.vmap(env.step, in_axes=(None, 0, 0)))
    timestep = reset(params, keys)
    actions = jax.random.randint(jax.random.key(1), (steps, num_envs), 0, 6)
    timestep = step(params, timestep, actions[0])
    jax.block_until_ready(timestep)
    start = time.perf_counter()
    for a in actions:
        timestep = step(params, timestep, a)
    jax.block_until_ready(timestep)
    return num_envs * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 8192])
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    print(f"{'envs':>6} {'cicrl-bench XLand-NS':>24} {'XLand-MiniGrid (JAX CPU)':>26}")
    for n in args.sizes:
        steps = max(args.steps, 20_000 // n)
        ours = cicrl_rate(n, steps)
        ref = jax_rate(n, steps)
        ref_text = f"{ref:>18,.0f} steps/s" if ref else f"{'not installed':>26}"
        print(f"{n:>6} {ours:>16,.0f} steps/s {ref_text}")


if __name__ == "__main__":
    main()
