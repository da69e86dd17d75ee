"""Run an agent over many lifetimes of a lifetime env, batched, optionally sharded over an executor.

Determinism: lifetime ``k`` (row ``k`` of every matrix) is always the lifetime that
``env.reset(seed=seed + k)`` starts, whatever ``num_envs``, ``shards`` or executor: lifetimes run in
batches of consecutive indices, each batch with one vector-env reset seeded with its first
lifetime's seed (gymnasium seeds slot ``i`` with ``seed + i``). Only the first lifetime of every slot
is recorded; the lifetimes autoreset starts after it are stepped but ignored. Both of gymnasium's
autoreset modes are read correctly: with same-step autoreset a lifetime's last episode is taken from
``info["final_info"]``. The result is
therefore identical across batchings for any agent whose action in one slot depends only on that
slot's history and seed (see :mod:`cicrl_bench.evaluation.agents`); a neural network run at
different batch sizes can differ in its last floating-point bits, and so, rarely, in its actions.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import os
import sys
import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from .agents import agent_name
from .result import EpisodeRecord, EvaluationResult

DEFAULT_NUM_ENVS = 8


class _Progress:
    """A one-line progress bar on stderr: ``label  37/100 lifetimes  [  12.3 s]``."""

    def __init__(self, total: int, label: str, stream=None):
        self.total = total
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.start = time.monotonic()
        self._draw()

    def update(self, n: int) -> None:
        self.done += n
        self._draw()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()

    def _draw(self) -> None:
        width = 24
        filled = width * self.done // self.total
        bar = "#" * filled + "-" * (width - filled)
        elapsed = time.monotonic() - self.start
        self.stream.write(f"\r{self.label} [{bar}] {self.done}/{self.total} lifetimes [{elapsed:7.1f} s]")
        self.stream.flush()


def _check_count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def _spec_id(env_id: str | gym.envs.registration.EnvSpec) -> str:
    if isinstance(env_id, gym.envs.registration.EnvSpec):
        return env_id.id
    if isinstance(env_id, str):
        return env_id
    raise TypeError(f"env_id must be a registered id or an EnvSpec, got {env_id!r}")


def make_envs(env_id, num_envs: int, env_kwargs: Mapping[str, Any], needs_env_access: bool) -> gym.vector.VectorEnv:
    """The vector env of one batch: the id's native vector entry point if it has one (and the
    agent needs no env access), else a ``SyncVectorEnv``."""
    mode = "sync" if needs_env_access else None
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **dict(env_kwargs))


def _info_at(infos: Mapping[str, Any], key: str, i: int) -> Any:
    mask = infos.get("_" + key)
    if key not in infos or (mask is not None and not mask[i]):
        raise RuntimeError(f"the env's step info lacks {key!r} for slot {i}; is it a cicrl-bench lifetime env?")
    return infos[key][i]


def _episode_record(infos: Mapping[str, Any], i: int, lifetime: int) -> EpisodeRecord:
    return EpisodeRecord(
        lifetime=lifetime,
        episode=int(_info_at(infos, "episode_index", i)),
        dynamics_id=int(_info_at(infos, "dynamics_id", i)),
        switch=bool(_info_at(infos, "switch", i)),
        episode_return=float(_info_at(infos, "episode_return", i)),
        length=int(_info_at(infos, "episode_length", i)),
        success=bool(_info_at(infos, "episode_success", i)),
    )


def _same_step(envs) -> bool:
    """Whether ``envs`` autoresets in the ending step (else on the next one); other modes raise."""
    raw = (getattr(envs, "metadata", None) or {}).get("autoreset_mode", AutoresetMode.NEXT_STEP)
    try:
        mode = AutoresetMode(raw)
    except ValueError:
        mode = None
    if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(
            f"the vector env's autoreset_mode is {raw!r}; evaluate needs "
            f"{AutoresetMode.NEXT_STEP.value!r} or {AutoresetMode.SAME_STEP.value!r}"
        )
    return mode == AutoresetMode.SAME_STEP


def _run_batch(agent, envs, first_lifetime: int, first_seed: int, progress) -> list[EpisodeRecord]:
    n = envs.num_envs
    seeds = [first_seed + i for i in range(n)]
    same_step = _same_step(envs)
    obs, _ = envs.reset(seed=first_seed)
    if callable(getattr(agent, "reset", None)):
        agent.reset(n, seeds)
    alive = np.ones(n, dtype=bool)
    records: list[EpisodeRecord] = []
    while alive.any():
        actions = agent.act(obs)
        obs, _, terminated, truncated, infos = envs.step(actions)
        if np.any(truncated & alive):
            i = int(np.flatnonzero(truncated & alive)[0])
            raise RuntimeError(
                f"lifetime {first_lifetime + i} was truncated; lifetime envs never truncate "
                "(was the id registered with max_episode_steps or wrapped in a TimeLimit?)"
            )
        ended = terminated & alive
        done = np.asarray(infos.get("episode_done", np.zeros(n, dtype=bool)), dtype=bool)
        if same_step:
            # The ending step's own info already belongs to the next lifetime.
            for i in np.flatnonzero(done & alive & ~ended):
                records.append(_episode_record(infos, i, first_lifetime + int(i)))
            final = infos.get("final_info", {})
            for i in np.flatnonzero(ended):
                records.append(_episode_record(final, i, first_lifetime + int(i)))
        else:
            for i in np.flatnonzero(done & alive):
                records.append(_episode_record(infos, i, first_lifetime + int(i)))
        if ended.any():
            alive &= ~terminated
            if progress is not None:
                progress.update(int(ended.sum()))
    return records


def run_lifetimes(
    agent,
    env_id,
    env_kwargs: Mapping[str, Any],
    seed: int,
    start: int,
    count: int,
    num_envs: int,
    progress=None,
) -> list[EpisodeRecord]:
    """Records of lifetimes ``start .. start+count-1`` (seeds ``seed + k``), ``num_envs`` at a time.

    A module-level function so that executors can pickle it together with its arguments.
    """
    needs_access = bool(getattr(agent, "needs_env_access", False))
    records: list[EpisodeRecord] = []
    envs = None
    try:
        for first in range(start, start + count, num_envs):
            size = min(num_envs, start + count - first)
            if envs is None or envs.num_envs != size:
                if envs is not None:
                    envs.close()
                envs = make_envs(env_id, size, env_kwargs, needs_access)
                if needs_access:
                    agent.bind(envs)
            records.extend(_run_batch(agent, envs, first, seed + first, progress))
    finally:
        if envs is not None:
            envs.close()
    return records


def shard_bounds(num_lifetimes: int, shards: int) -> list[tuple[int, int]]:
    """``(start, count)`` of ``shards`` contiguous shards covering ``range(num_lifetimes)``,
    sizes differing by at most one (the first ones larger)."""
    base, extra = divmod(num_lifetimes, shards)
    bounds, start = [], 0
    for s in range(shards):
        count = base + (1 if s < extra else 0)
        bounds.append((start, count))
        start += count
    return bounds


def evaluate(
    agent,
    env_id,
    *,
    num_lifetimes: int,
    seed: int,
    env_kwargs: Mapping[str, Any] | None = None,
    num_envs: int | None = None,
    executor: cf.Executor | None = None,
    shards: int | None = None,
    progress: bool = True,
) -> EvaluationResult:
    """Run ``agent`` over ``num_lifetimes`` lifetimes of ``env_id`` and score them.

    Lifetime ``k`` is reset with seed ``seed + k`` (see the module docstring), so the result is a
    function of ``(agent, env_id, env_kwargs, num_lifetimes, seed)`` only. ``env_id`` is a
    registered id (``"module:ID"`` imports ``module`` first) or an ``EnvSpec``; ``env_kwargs``
    go to ``gymnasium.make_vec`` (``episodes``, ``schedule``, ``split``, ...). ``num_envs`` lifetimes
    run at once in one vector env (default ``min(num_lifetimes, 8)``).

    With ``executor`` (any :class:`concurrent.futures.Executor`: a process pool, Dask's
    ``Client.get_executor()``), the lifetimes are split into ``shards`` contiguous shards (default:
    one per CPU, at most one per lifetime), each run by one task, and merged in lifetime order; the
    merged result is identical to a serial run. Each shard runs its own deep copy of the agent; the
    agent, ``env_id`` and ``env_kwargs`` are pickled to reach process workers, so they must be
    picklable, and ``env_id`` must be known there: the ids of :mod:`cicrl_bench` are (a worker
    imports it to run a shard), others can name their registering module (``"module:ID"``).

    ``progress`` draws a progress bar on stderr (per lifetime when serial, per shard when sharded).
    Returns an :class:`~cicrl_bench.evaluation.result.EvaluationResult`.
    """
    num_lifetimes = _check_count("num_lifetimes", num_lifetimes, 1)
    seed = _check_count("seed", seed, 0)
    if not callable(getattr(agent, "act", None)):
        raise TypeError(f"agent {agent!r} has no act(observations) method")
    if getattr(agent, "needs_env_access", False) and not callable(getattr(agent, "bind", None)):
        raise TypeError(f"agent {agent!r} sets needs_env_access but has no bind(envs) method")
    spec_id = _spec_id(env_id)
    env_kwargs = dict(env_kwargs or {})
    num_envs = min(num_lifetimes, DEFAULT_NUM_ENVS if num_envs is None else _check_count("num_envs", num_envs, 1))
    if executor is None and shards is not None:
        raise ValueError("shards needs an executor to run them on")
    if executor is not None:
        shards = min(num_lifetimes, os.cpu_count() or 1) if shards is None else _check_count("shards", shards, 1)
        if shards > num_lifetimes:
            raise ValueError(f"shards ({shards}) must not exceed num_lifetimes ({num_lifetimes})")

    bar = _Progress(num_lifetimes, spec_id) if progress else None
    try:
        if executor is None:
            records = run_lifetimes(agent, env_id, env_kwargs, seed, 0, num_lifetimes, num_envs, bar)
        else:
            # Every shard gets its own copy of the agent, as a process would, so that shards run
            # by threads do not share its per-batch state.
            futures = {
                executor.submit(
                    run_lifetimes, copy.deepcopy(agent), env_id, env_kwargs, seed, start, count, min(num_envs, count)
                ): count
                for start, count in shard_bounds(num_lifetimes, shards)
            }
            for fut in cf.as_completed(futures):
                fut.result()
                if bar is not None:
                    bar.update(futures[fut])
            records = [rec for fut in futures for rec in fut.result()]
    finally:
        if bar is not None:
            bar.close()

    from .. import __version__

    metadata = {
        "env_id": spec_id,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "num_lifetimes": num_lifetimes,
        "agent": agent_name(agent),
        "cicrl_bench_version": __version__,
    }
    return EvaluationResult(records, metadata)
