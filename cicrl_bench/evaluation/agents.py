"""The agent protocol of :func:`cicrl_bench.evaluation.evaluate`, and adapters for common agents.

An agent is any object with

* ``act(observations) -> actions`` (required): ``observations`` is the vector env's batched
  ``Dict`` observation (``"obs"``, ``"prev_action"``, ``"prev_reward"``, ``"episode_start"``, each
  with a leading batch axis of ``num_envs``); return one action per env, batched the way the
  vector env's action space expects (an int array of shape ``(num_envs,)`` for discrete actions,
  ``(num_envs, *shape)`` for boxes). A lifetime is one gymnasium episode, so memory an agent keeps
  must survive ``episode_start`` (an inner episode starting), not be wiped by it.
* ``reset(num_envs, seeds)`` or ``reset(num_envs)`` (optional, either form): called once per batch
  of lifetimes, right after the vector env is reset; ``seeds[i]`` is the seed of the lifetime in
  slot ``i``. Clear memory here, and seed per-lifetime randomness from ``seeds`` so the agent
  behaves the same on a lifetime whatever batch or shard it lands in. The evaluator inspects the
  signature once and passes ``seeds`` only to a hook that takes a second argument.
* ``needs_env_access = True`` with ``bind(envs)`` (optional): for privileged agents (oracles)
  that read the hidden dynamics. The evaluator then uses a ``SyncVectorEnv`` and calls
  ``bind(envs)`` before the batch's reset, so ``envs.envs[i].unwrapped`` is reachable.
* ``name`` (optional): recorded in the result's metadata (default: the class name).

After a lifetime ends its slot keeps being stepped (gymnasium's autoreset starts another lifetime
there) until every lifetime of the batch is over; those steps are not recorded, but ``act`` must
still return valid actions for them.

For sharded evaluation the agent is pickled into every shard, so it must be picklable and must
not depend on state built up in earlier batches.
"""

from __future__ import annotations

import copy
import inspect
import sys
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import concatenate, create_empty_array

from .._checks import check_bool, check_optional_int

#: Mixed with a lifetime seed to seed an agent's own randomness, so that it draws a stream
#: independent of the environment's, which is seeded with the lifetime seed itself.
AGENT_SEED_TAG = 0xA6E7


@runtime_checkable
class Agent(Protocol):
    """The one required method of an evaluated agent; see the module docstring for the rest."""

    def act(self, observations: Any) -> Any: ...


def agent_name(agent: Any) -> str:
    """The agent's ``name`` attribute, or its class name."""
    return str(getattr(agent, "name", None) or type(agent).__name__)


def reset_hook(agent: Any) -> Callable[[int, Sequence[int]], None] | None:
    """The agent's optional ``reset`` as a ``(num_envs, seeds)`` callable, or ``None`` without one.

    Accepts both documented forms, ``reset(num_envs, seeds)`` and ``reset(num_envs)``; a hook that
    takes neither raises ``TypeError`` naming the agent (before any lifetime is run).
    """
    reset = getattr(agent, "reset", None)
    if reset is None:
        return None
    if not callable(reset):
        raise TypeError(f"agent {type(agent).__name__}: reset must be a method reset(num_envs[, seeds]), got {reset!r}")
    try:
        signature = inspect.signature(reset)
    except (TypeError, ValueError):  # a builtin without a signature: trust the two-argument form
        return reset
    for args in ((1, [0]), (1,)):
        try:
            signature.bind(*args)
        except TypeError:
            continue
        if len(args) == 2:
            return reset
        return lambda num_envs, seeds: reset(num_envs)
    raise TypeError(
        f"agent {type(agent).__name__}: reset{signature} must accept reset(num_envs, seeds) or reset(num_envs)"
    )


def agent_seed(lifetime_seed: int) -> int:
    """A seed for an agent's randomness in the lifetime seeded with ``lifetime_seed``."""
    state = np.random.SeedSequence([AGENT_SEED_TAG, int(lifetime_seed)]).generate_state(1, np.uint64)
    return int(state[0])


class CallableAgent:
    """Wrap a stateless function ``fn(observations) -> actions`` as an agent.

    Picklable when ``fn`` is (a module-level function, not a lambda, for process pools).
    """

    def __init__(self, fn: Callable[[Any], Any], name: str | None = None):
        if not callable(fn):
            raise TypeError(f"CallableAgent needs a callable, got {fn!r}")
        self.fn = fn
        self.name = name or getattr(fn, "__name__", type(fn).__name__)

    def act(self, observations: Any) -> Any:
        return self.fn(observations)


class RandomAgent:
    """Uniformly random actions from ``action_space``, seeded per lifetime.

    Each slot samples from its own copy of the space seeded with :func:`agent_seed` of that
    slot's lifetime seed, so a lifetime's actions do not depend on batching or sharding. For a
    ``Discrete`` space each slot draws a block of actions at a time from its space's generator,
    which gives exactly the actions one ``sample()`` per step would, at a fraction of the cost.
    """

    name = "random"
    #: Actions a slot draws at once from a ``Discrete`` space.
    BLOCK = 256

    def __init__(self, action_space: spaces.Space):
        if not isinstance(action_space, spaces.Space):
            raise TypeError(f"RandomAgent needs a gymnasium Space, got {action_space!r}")
        self.action_space = action_space
        self._spaces: list[spaces.Space] = []

    def reset(self, num_envs: int, seeds: Sequence[int]) -> None:
        if len(seeds) != num_envs:
            raise ValueError(f"got {len(seeds)} seeds for {num_envs} envs")
        self._spaces = []
        for s in seeds:
            space = copy.deepcopy(self.action_space)
            space.seed(agent_seed(s))
            self._spaces.append(space)
        self._out: Any = create_empty_array(self.action_space, num_envs)
        self._block = np.empty((num_envs, 0), dtype=np.int64)
        self._t = 0

    def act(self, observations: Any) -> Any:
        if not self._spaces:
            raise RuntimeError("RandomAgent.act called before reset(num_envs, seeds)")
        if isinstance(self.action_space, spaces.Discrete):
            if self._t == self._block.shape[1]:
                n, start = int(self.action_space.n), int(self.action_space.start)
                self._block = np.stack([start + s.np_random.integers(n, size=self.BLOCK) for s in self._spaces])
                self._t = 0
            self._t += 1
            return self._block[:, self._t - 1].astype(self.action_space.dtype)
        out: Any = concatenate(self.action_space, [s.sample() for s in self._spaces], self._out)
        return out.copy()


class SB3Agent:
    """A stable-baselines3 / sb3-contrib model (``model.predict``) as an agent.

    Recurrent models (sb3-contrib ``RecurrentPPO``) keep their hidden state across the whole
    lifetime: ``episode_start`` is passed to ``predict`` as True only on a lifetime's first step,
    not at inner-episode starts, so memory survives inner episodes as the benchmark intends.
    Feed-forward models ignore the state. The model's observation space must be the env's
    ``Dict`` (use ``MultiInputPolicy`` / ``MultiInputLstmPolicy``).

    ``torch_threads`` (default 1) is passed to ``torch.set_num_threads`` at every ``reset``, i.e.
    in each process that runs lifetimes: small-batch inference is fastest on one thread, and
    several shards on one machine must not oversubscribe its cores. ``None`` leaves torch's setting
    alone. ``deterministic=False`` samples from torch's global generator, which this adapter does not
    seed: such a run is reproducible only under the same ``torch.manual_seed`` and batching.
    """

    def __init__(self, model: Any, deterministic: bool = True, name: str | None = None, torch_threads: int | None = 1):
        if not callable(getattr(model, "predict", None)):
            raise TypeError(f"SB3Agent needs a model with a predict() method, got {type(model).__name__}")
        self.model = model
        self.deterministic = check_bool("deterministic", deterministic)
        self.name = name or type(model).__name__
        self.torch_threads = check_optional_int("torch_threads", torch_threads, minimum=1)
        self._state: Any = None
        self._starts: np.ndarray | None = None

    def reset(self, num_envs: int, seeds: Sequence[int]) -> None:
        # A torch model has imported torch (also in a worker that unpickled it); the core never does.
        torch = sys.modules.get("torch")
        if self.torch_threads is not None and torch is not None and torch.get_num_threads() != self.torch_threads:
            torch.set_num_threads(self.torch_threads)
        self._state = None
        self._starts = np.ones(num_envs, dtype=bool)

    def act(self, observations: Any) -> Any:
        if self._starts is None:
            raise RuntimeError("SB3Agent.act called before reset(num_envs, seeds)")
        actions, self._state = self.model.predict(
            observations, state=self._state, episode_start=self._starts, deterministic=self.deterministic
        )
        self._starts = np.zeros_like(self._starts)
        return actions
