"""A sequence policy as an agent of :func:`cicrl_bench.evaluate`, and the evaluation of a trained run.

The agent protocol (``reset(num_envs, seeds)``, ``act(observations)``) asks for three things a
sequence model must get right:

1. memory spans the whole lifetime: the state is made fresh in ``reset`` (a new batch of
   lifetimes), never when ``episode_start`` is 1 (an inner episode starting);
2. the in-context inputs (previous action, previous reward, episode start) are part of every
   step's input, as the TstepEncoder takes them;
3. sampling is seeded per lifetime from the seeds ``reset`` receives, so a lifetime's result does
   not depend on how lifetimes are batched or sharded.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from cicrl_bench import EvaluationResult, evaluate
from cicrl_bench.evaluation import agent_seed

from .models import ActorCritic, State, as_tensors


class SequencePolicyAgent:
    """Steps a :class:`~.models.ActorCritic` once per call for the whole batch.

    ``sample=True`` draws each lifetime's actions from its own generator (seeded with
    :func:`agent_seed` of the lifetime seed); ``False`` takes the most likely action (the mean,
    for a Gaussian). Continuous actions are clipped to ``action_space``. ``reset`` sets torch to
    ``torch_threads`` threads, so that every worker an evaluation is sharded over runs one
    (``None`` leaves torch's setting alone).
    """

    def __init__(
        self,
        policy: ActorCritic,
        action_space: spaces.Space,
        sample: bool = True,
        name: str | None = None,
        torch_threads: int | None = 1,
    ):
        self.policy = policy.eval()
        self.action_space = action_space
        self.sample = bool(sample)
        self.name = name or "sequence-policy"
        self.torch_threads = torch_threads
        self.state: State | None = None
        self.generators: list[np.random.Generator] = []

    def reset(self, num_envs: int, seeds: Sequence[int]) -> None:
        if self.torch_threads is not None and torch.get_num_threads() != self.torch_threads:
            torch.set_num_threads(self.torch_threads)
        self.state = self.policy.initial_state(num_envs)
        self.generators = [np.random.default_rng(agent_seed(s)) for s in seeds]

    @torch.no_grad()
    def act(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        if self.state is None:
            raise RuntimeError("SequencePolicyAgent.act called before reset(num_envs, seeds)")
        params, _, self.state = self.policy.step(as_tensors(observations), self.state)
        if self.policy.discrete:
            probs = torch.softmax(params.double(), dim=-1).numpy()
            if not self.sample:
                return probs.argmax(axis=1)
            draws = np.array([g.random() for g in self.generators])[:, None]
            return np.minimum((probs.cumsum(axis=1) < draws).sum(axis=1), probs.shape[1] - 1)
        mean, log_std = (p.numpy() for p in params.chunk(2, dim=-1))
        if self.sample:
            noise = np.stack([g.standard_normal(mean.shape[1]) for g in self.generators])
            mean = mean + np.exp(log_std) * noise
        assert isinstance(self.action_space, spaces.Box)
        shaped = mean.reshape(-1, *self.action_space.shape)
        return np.clip(shaped, self.action_space.low, self.action_space.high).astype(self.action_space.dtype)


def evaluate_policy(
    policy: ActorCritic,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    *,
    lifetimes: int,
    seed: int,
    name: str,
    out: str | Path | None = None,
    num_envs: int | None = None,
    workers: int = 0,
    progress: bool = True,
) -> EvaluationResult:
    """Score ``policy`` (sampling, memory over each lifetime) with :func:`cicrl_bench.evaluate`,
    sharded over ``workers`` processes if > 0 (same result as serial); save the result JSON to
    ``out`` when given."""
    probe = gym.make(env_id, **dict(env_kwargs))
    action_space = probe.action_space
    probe.close()
    agent = SequencePolicyAgent(policy, action_space, name=name)
    kwargs: dict[str, Any] = dict(
        num_lifetimes=lifetimes,
        seed=seed,
        env_kwargs=dict(env_kwargs),
        num_envs=num_envs or min(lifetimes, 64),
        progress=progress,
    )
    if workers > 0:
        # fresh "spawn" workers: no inherited torch thread pools; the agent is pickled into them
        context = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            result = evaluate(agent, env_id, executor=pool, shards=min(workers, lifetimes), **kwargs)
    else:
        result = evaluate(agent, env_id, **kwargs)
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        result.save(out)
    return result
