"""Sharded evaluation over concurrent.futures executors gives exactly the serial result."""

import concurrent.futures as cf
import multiprocessing

import numpy as np
import pytest
from gymnasium import spaces
from support import TINY_MODULE_ID, context_policy

from cicrl_bench.evaluation import CallableAgent, RandomAgent, evaluate
from cicrl_bench.evaluation.runner import shard_bounds

LIFETIMES = 7


def test_shard_bounds_are_contiguous_and_cover_every_lifetime():
    assert shard_bounds(7, 3) == [(0, 3), (3, 2), (5, 2)]
    assert shard_bounds(2, 2) == [(0, 1), (1, 1)]
    for n, k in [(10, 1), (10, 4), (9, 9)]:
        bounds = shard_bounds(n, k)
        assert [s for s, _ in bounds] == list(np.cumsum([0] + [c for _, c in bounds[:-1]]))
        assert sum(c for _, c in bounds) == n and min(c for _, c in bounds) >= 1


@pytest.fixture(scope="module")
def serial():
    return {
        "random": evaluate(
            RandomAgent(spaces.Discrete(3)), TINY_MODULE_ID, num_lifetimes=LIFETIMES, seed=4, progress=False
        ),
        "context": evaluate(
            CallableAgent(context_policy), TINY_MODULE_ID, num_lifetimes=LIFETIMES, seed=4, progress=False
        ),
    }


def _agents():
    return {"random": RandomAgent(spaces.Discrete(3)), "context": CallableAgent(context_policy)}


@pytest.mark.slow
def test_process_pool_matches_serial(serial):
    # "spawn" starts bare workers: the env id's module part makes them register the env.
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        for name, agent in _agents().items():
            sharded = evaluate(
                agent,
                TINY_MODULE_ID,
                num_lifetimes=LIFETIMES,
                seed=4,
                num_envs=2,
                executor=pool,
                shards=3,
                progress=False,
            )
            assert sharded == serial[name]
            np.testing.assert_array_equal(sharded.returns, serial[name].returns)


def test_thread_pool_with_default_shards_matches_serial(serial):
    with cf.ThreadPoolExecutor(max_workers=2) as pool:
        sharded = evaluate(
            _agents()["random"], TINY_MODULE_ID, num_lifetimes=LIFETIMES, seed=4, executor=pool, progress=False
        )
    assert sharded == serial["random"]


def test_too_many_shards_is_an_error():
    with cf.ThreadPoolExecutor(max_workers=1) as pool, pytest.raises(ValueError, match="shards"):
        evaluate(_agents()["random"], TINY_MODULE_ID, num_lifetimes=2, seed=0, executor=pool, shards=3)


@pytest.mark.slow
def test_dask_distributed_matches_serial(serial):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        sharded = evaluate(
            _agents()["context"],
            TINY_MODULE_ID,
            num_lifetimes=LIFETIMES,
            seed=4,
            executor=client.get_executor(),
            shards=4,
            progress=False,
        )
    assert sharded == serial["context"]
