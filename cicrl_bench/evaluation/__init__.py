"""Evaluate third-party agents on lifetime envs: run, score, save, load.

>>> from cicrl_bench.evaluation import evaluate, RandomAgent
>>> result = evaluate(agent, "CICRL/XLand-NS-v0", num_lifetimes=64, seed=0)  # doctest: +SKIP
>>> result.metrics["delta_adapt"], result.returns.shape                      # doctest: +SKIP
"""

from .agents import Agent, CallableAgent, RandomAgent, SB3Agent, agent_seed
from .result import EpisodeRecord, EvaluationResult, ResultError, format_metrics
from .runner import evaluate

__all__ = [
    "Agent",
    "CallableAgent",
    "EpisodeRecord",
    "EvaluationResult",
    "RandomAgent",
    "ResultError",
    "SB3Agent",
    "agent_seed",
    "evaluate",
    "format_metrics",
]
