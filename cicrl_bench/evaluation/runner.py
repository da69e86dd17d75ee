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

Batch size: by default (``num_envs=None``) an env id with a native vector env (the XLand ids)
steps every lifetime of a shard at once, up to :data:`MAX_NATIVE_BATCH`; other ids run
:data:`SYNC_BATCH` lifetimes at a time in a ``SyncVectorEnv`` (one Python env per lifetime, so a
larger batch only helps the agent's batched inference). Either way the batch is also bounded so
that its estimated env state, ``max(MIN_ENV_BYTES, OBS_COPIES × one observation's bytes)`` per
lifetime, stays under :data:`BATCH_MEMORY_BUDGET`. An agent whose own per-lifetime memory is large
(a long transformer context) should pass ``num_envs`` itself.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

from .._checks import check_int, check_str, is_int
from ..progress import Progress, Relay
from .agents import agent_name, reset_hook
from .result import METADATA_FIELDS, EpisodeRecord, EvaluationResult

#: Most lifetimes a native vector env steps at once by default.
MAX_NATIVE_BATCH = 4096
#: Lifetimes a ``SyncVectorEnv`` runs at once by default.
SYNC_BATCH = 32
#: Bound on a default batch's estimated env state, in bytes.
BATCH_MEMORY_BUDGET = 1 << 30
#: Least env state assumed per lifetime (XLand-NS measures 12–28 KB per env in its vector env).
MIN_ENV_BYTES = 64 * 1024
#: Copies of an observation assumed alive per lifetime (env buffers, batched arrays, the agent's).
OBS_COPIES = 8

#: ``report(episodes, lifetimes)``: counts finished since the previous call.
Report = Callable[[int, int], None]


def observation_bytes(space: spaces.Space) -> int:
    """Bytes of one observation of ``space`` (8 per discrete entry)."""
    if isinstance(space, spaces.Dict):
        return sum(observation_bytes(s) for s in space.spaces.values())
    if isinstance(space, spaces.Tuple):
        return sum(observation_bytes(s) for s in space.spaces)
    if isinstance(space, spaces.Box):
        return int(np.prod(space.shape, dtype=np.int64)) * space.dtype.itemsize
    return 8 * max(1, spaces.flatdim(space))


def auto_num_envs(count: int, *, native: bool, observation_space: spaces.Space) -> int:
    """The default batch size for ``count`` lifetimes (see the module docstring)."""
    per_env = max(MIN_ENV_BYTES, OBS_COPIES * observation_bytes(observation_space))
    cap = MAX_NATIVE_BATCH if native else SYNC_BATCH
    return max(1, min(count, cap, BATCH_MEMORY_BUDGET // per_env))


@dataclass(frozen=True)
class EnvProbe:
    """What :func:`evaluate` learns from a one-lifetime vector env before any work starts."""

    native: bool  # the id's own vector env, not gymnasium's Sync/Async wrapper
    episodes: int | None  # inner episodes per lifetime, when the env says
    observation_space: spaces.Space


def probe_env(env_id, env_kwargs: Mapping[str, Any], needs_env_access: bool) -> EnvProbe:
    """Build the vector env :func:`evaluate` would use, with one lifetime, and read it.

    This also surfaces a bad id or bad ``env_kwargs`` before any worker starts.
    """
    envs = make_envs(env_id, 1, env_kwargs, needs_env_access)
    try:
        episodes: Any = getattr(envs, "episodes", None)
        if episodes is None and isinstance(envs, SyncVectorEnv):
            episodes = getattr(envs.envs[0].unwrapped, "episodes", None)
        return EnvProbe(
            native=not isinstance(envs, (SyncVectorEnv, AsyncVectorEnv)),
            episodes=int(episodes) if is_int(episodes) and episodes >= 1 else None,
            observation_space=envs.single_observation_space,
        )
    finally:
        envs.close()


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


def _run_batch(agent, reset, envs, first_lifetime: int, first_seed: int, report: Report | None) -> list[EpisodeRecord]:
    n = envs.num_envs
    seeds = [first_seed + i for i in range(n)]
    same_step = _same_step(envs)
    obs, _ = envs.reset(seed=first_seed)
    if reset is not None:
        reset(n, seeds)
    alive = np.ones(n, dtype=bool)
    records: list[EpisodeRecord] = []
    while alive.any():
        before = len(records)
        actions = agent.act(obs)
        obs, _, terminated, truncated, infos = envs.step(actions)
        if np.any(truncated & alive):
            slot = int(np.flatnonzero(truncated & alive)[0])
            raise RuntimeError(
                f"lifetime {first_lifetime + slot} was truncated; lifetime envs never truncate "
                "(was the id registered with max_episode_steps or wrapped in a TimeLimit?)"
            )
        ended = terminated & alive
        done = np.asarray(infos.get("episode_done", np.zeros(n, dtype=bool)), dtype=bool)
        if same_step:
            # The ending step's own info already belongs to the next lifetime.
            for i in np.flatnonzero(done & alive & ~ended):
                records.append(_episode_record(infos, int(i), first_lifetime + int(i)))
            final = infos.get("final_info", {})
            for i in np.flatnonzero(ended):
                records.append(_episode_record(final, int(i), first_lifetime + int(i)))
        else:
            for i in np.flatnonzero(done & alive):
                records.append(_episode_record(infos, int(i), first_lifetime + int(i)))
        if ended.any():
            alive &= ~terminated
        if report is not None and len(records) > before:
            report(len(records) - before, int(ended.sum()))
    return records


def run_lifetimes(
    agent,
    env_id,
    env_kwargs: Mapping[str, Any],
    seed: int,
    start: int,
    count: int,
    num_envs: int,
    report: Report | None = None,
) -> list[EpisodeRecord]:
    """Records of lifetimes ``start .. start+count-1`` (seeds ``seed + k``), ``num_envs`` at a time.

    ``report(episodes, lifetimes)`` is called with the inner episodes and lifetimes finished at each
    step that finishes any. A module-level function so that executors can pickle it together with
    its arguments.
    """
    needs_access = bool(getattr(agent, "needs_env_access", False))
    reset = reset_hook(agent)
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
            records.extend(_run_batch(agent, reset, envs, first, seed + first, report))
    finally:
        if envs is not None:
            envs.close()
        close = getattr(report, "close", None)
        if callable(close):
            close()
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
    metadata: Mapping[str, Any] | None = None,
) -> EvaluationResult:
    """Run ``agent`` over ``num_lifetimes`` lifetimes of ``env_id`` and score them.

    Lifetime ``k`` is reset with seed ``seed + k`` (see the module docstring), so the result is a
    function of ``(agent, env_id, env_kwargs, num_lifetimes, seed)`` only. ``env_id`` is a
    registered id (``"module:ID"`` imports ``module`` first) or an ``EnvSpec``; ``env_kwargs``
    go to ``gymnasium.make_vec`` (``episodes``, ``schedule``, ``split``, ...).

    ``num_envs`` is how many lifetimes run at once in one vector env. It changes speed and memory,
    never the result. Default: chosen per shard (all of a shard's lifetimes at once for ids with a
    native vector env, up to 4,096; 32 otherwise; both bounded by memory, see the module docstring).

    With ``executor`` (any :class:`concurrent.futures.Executor`: a process pool, Dask's
    ``Client.get_executor()``), the lifetimes are split into ``shards`` contiguous shards (default:
    one per CPU, at most one per lifetime), each run by one task, and merged in lifetime order; the
    merged result is identical to a serial run. Each shard runs its own deep copy of the agent; the
    agent, ``env_id`` and ``env_kwargs`` are pickled to reach process workers, so they must be
    picklable, and ``env_id`` must be known there: the ids of :mod:`cicrl_bench` are (a worker
    imports it to run a shard), others can name their registering module (``"module:ID"``).

    ``metadata`` adds keys to the result's metadata, e.g. ``{"label": "lstm-ns", "training_seed": 3}``
    (``label`` groups results in :mod:`cicrl_bench.compare`); it cannot override the standard keys.

    ``progress`` shows progress on stderr (:mod:`cicrl_bench.progress`): inner episodes and
    lifetimes done, rate and ETA, updated as episodes finish, in shards too (workers on this
    machine report as they go; workers elsewhere when their shard ends).
    Returns an :class:`~cicrl_bench.evaluation.result.EvaluationResult`.
    """
    num_lifetimes = check_int("num_lifetimes", num_lifetimes, minimum=1)
    seed = check_int("seed", seed, minimum=0)
    if num_envs is not None:
        num_envs = check_int("num_envs", num_envs, minimum=1)
    if not callable(getattr(agent, "act", None)):
        raise TypeError(f"agent {agent!r} has no act(observations) method")
    needs_access = bool(getattr(agent, "needs_env_access", False))
    if needs_access and not callable(getattr(agent, "bind", None)):
        raise TypeError(f"agent {agent!r} sets needs_env_access but has no bind(envs) method")
    reset_hook(agent)  # a reset hook of neither documented form fails here, before any work
    spec_id = _spec_id(env_id)
    env_kwargs = dict(env_kwargs or {})
    extra = dict(metadata or {})
    clash = sorted(set(extra) & set(METADATA_FIELDS))
    if clash:
        raise ValueError(f"metadata must not set the standard keys {clash}; evaluate records them itself")
    if "label" in extra:
        check_str("metadata['label']", extra["label"])
    if executor is None and shards is not None:
        raise ValueError("shards needs an executor to run them on")
    if executor is not None:
        shards = min(num_lifetimes, os.cpu_count() or 1) if shards is None else check_int("shards", shards, minimum=1)
        if shards > num_lifetimes:
            raise ValueError(f"shards ({shards}) must not exceed num_lifetimes ({num_lifetimes})")
    probe = probe_env(env_id, env_kwargs, needs_access)

    def batch(count: int) -> int:
        if num_envs is not None:
            return min(num_envs, count)
        return auto_num_envs(count, native=probe.native, observation_space=probe.observation_space)

    with _EvaluationProgress(spec_id, num_lifetimes, probe.episodes, enabled=progress) as bar:
        if executor is None:
            records = run_lifetimes(agent, env_id, env_kwargs, seed, 0, num_lifetimes, batch(num_lifetimes), bar.add)
        else:
            assert shards is not None
            records = _run_sharded(
                agent, env_id, env_kwargs, seed, shard_bounds(num_lifetimes, shards), batch, executor, bar
            )

    from .. import __version__

    standard = {
        "env_id": spec_id,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "num_lifetimes": num_lifetimes,
        "agent": agent_name(agent),
        "cicrl_bench_version": __version__,
    }
    return EvaluationResult(records, {**standard, **extra})


def _run_sharded(agent, env_id, env_kwargs, seed, bounds, batch, executor, bar) -> list[EpisodeRecord]:
    """Run each ``(start, count)`` shard as one task; merge the records in lifetime order."""
    relay = None
    if bar.enabled:
        try:
            relay = Relay()
        except OSError:  # no loopback socket: progress then moves as whole shards end
            relay = None
    try:
        # Every shard gets its own copy of the agent, as a process would, so that shards run by
        # threads do not share its per-batch state.
        futures = {
            executor.submit(
                run_lifetimes,
                copy.deepcopy(agent),
                env_id,
                env_kwargs,
                seed,
                start,
                count,
                batch(count),
                None if relay is None else relay.reporter(index),
            ): index
            for index, (start, count) in enumerate(bounds)
        }
        pending = set(futures)
        while pending:
            done, pending = cf.wait(pending, timeout=0.25, return_when=cf.FIRST_COMPLETED)
            if relay is not None:
                for index, episodes, lifetimes in relay.drain():
                    bar.add_shard(index, episodes, lifetimes)
            for fut in done:
                fut.result()  # a failed shard raises here
                bar.finish_shard(futures[fut], bounds[futures[fut]][1])
    finally:
        if relay is not None:
            relay.close()
    return [rec for fut in futures for rec in fut.result()]


class _EvaluationProgress:
    """Inner episodes (or, when the env does not say how many a lifetime has, lifetimes) done."""

    def __init__(self, desc: str, num_lifetimes: int, episodes: int | None, *, enabled: bool):
        self.num_lifetimes = num_lifetimes
        self.episodes = episodes
        total, unit = (num_lifetimes * episodes, "episodes") if episodes else (num_lifetimes, "lifetimes")
        self.bar = Progress(total, desc, unit, enabled=enabled)
        self.enabled = enabled
        self.lifetimes = 0
        self._shards: dict[int, tuple[int, int]] = {}
        self._finished: set[int] = set()
        self._note()

    def add(self, episodes: int, lifetimes: int) -> None:
        self.lifetimes += lifetimes
        self.bar.update(episodes if self.episodes else lifetimes)
        if lifetimes:
            self._note()

    def add_shard(self, index: int, episodes: int, lifetimes: int) -> None:
        if index in self._finished:  # a late message from a shard already counted in full
            return
        e, n = self._shards.get(index, (0, 0))
        self._shards[index] = (e + episodes, n + lifetimes)
        self.add(episodes, lifetimes)

    def finish_shard(self, index: int, count: int) -> None:
        e, n = self._shards.get(index, (0, 0))
        self._finished.add(index)
        self.add(count * self.episodes - e if self.episodes else 0, count - n)

    def _note(self) -> None:
        if self.episodes:
            self.bar.note(f"{self.lifetimes:,}/{self.num_lifetimes:,} lifetimes")

    def __enter__(self) -> _EvaluationProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.close()
