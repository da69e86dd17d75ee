"""The interface between the lifetime protocol and a domain (XLand-NS, Kinetix-NS).

A domain plays two roles, kept apart so that each can be used alone:

* a :class:`DynamicsSource` describes the domain without playing it: its spaces, its inner-episode
  step limit, and the *dynamics* (a ruleset, a physics profile) it makes when a schedule phase asks
  for them, with a stable id for each. A natively batched vector env needs only this, next to its
  own batched engine;
* a :class:`World` plays inner episodes under the dynamics it is handed.

A :class:`Domain` is both in one object; it is what :class:`~cicrl_bench.lifetime.LifetimeEnv`
drives. The lifetime owns everything else: the episode counter, the schedule, the in-context inputs
(previous action / reward, episode start), the infos and the gymnasium termination signals. One
lifetime implementation therefore serves every domain.

A new non-stationary domain is a :class:`Domain` subclass; :class:`~cicrl_bench.lifetime.LifetimeEnv`
turns it into a gymnasium env, and :func:`cicrl_bench.testing.check_lifetime_env` checks the result::

    class Bandit(Domain):  # dynamics: the arm that pays; an inner episode is one pull
        def __init__(self, arms=10):
            self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
            self.action_space = spaces.Discrete(arms)
            self.reward_range = (0.0, 1.0)
            self.max_episode_steps = 1

        def make_dynamics(self, params, rng):
            return int(rng.integers(self.action_space.n))

        def dynamics_id(self, dynamics):
            return dynamics

        def reset_world(self, dynamics, rng):
            self.arm = dynamics
            return np.zeros(1, np.float32)

        def step_world(self, action):
            paid = int(action) == self.arm
            return np.zeros(1, np.float32), float(paid), True, paid, {}

    env = LifetimeEnv(Bandit(), episodes=20, schedule="random")
    check_lifetime_env(env)
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from .schedules import PLAIN, PhaseParams


class DynamicsSource(abc.ABC):
    """The dynamics of a domain's lifetimes, and the spaces every world of the domain shares.

    Subclasses set, in ``__init__``:

    * ``observation_space``: the space of the domain observation (the lifetime's ``"obs"`` entry);
    * ``action_space``: the space of one action (``Discrete`` or ``Box``);
    * ``reward_range``: ``(low, high)`` bounds of one step's reward;
    * ``max_episode_steps``: the inner-episode step limit (the world ends its episode there);

    and, as a class or instance attribute, ``phase_params``: the sets of param keys of the schedule
    phases it makes dynamics for (see :mod:`cicrl_bench.schedules`). The default, ``{∅}``, is plain
    switching only; an env refuses at construction a schedule whose phases ask for more.

    Randomness comes only from the generators passed in, so a lifetime is a pure function of its
    seed. A source may keep per-lifetime state that :meth:`begin_lifetime` sets (by assignment, not
    by mutating shared objects): a vector env stepping many lifetimes gives each a shallow copy.
    """

    observation_space: spaces.Space
    action_space: spaces.Space
    reward_range: tuple[float, float]
    max_episode_steps: int
    phase_params: PhaseParams = PLAIN

    def begin_lifetime(self, rng: np.random.Generator) -> None:
        """Called once at the start of every lifetime, before any dynamics are made.

        Sources whose schedules perturb a lifetime-wide base (e.g. cosmetic recolouring of one
        ruleset) draw that base here. The default does nothing.
        """

    @abc.abstractmethod
    def make_dynamics(self, params: Mapping[str, Any], rng: np.random.Generator) -> Any:
        """Return new dynamics for a schedule phase with parameters ``params``.

        ``params`` is empty for plain switching; structured schedules put keys in it
        (``"depth"``, ``"cosmetic"``, ``"alpha"``/``"regime"``); see
        :mod:`cicrl_bench.schedules`. Keys outside ``phase_params`` must raise ``ValueError``.
        """

    @abc.abstractmethod
    def dynamics_id(self, dynamics: Any) -> int:
        """A non-negative int below ``2**63`` naming ``dynamics``, equal for equal dynamics in any process.

        (Result matrices and vector envs store ids as int64.)
        """


class World(abc.ABC):
    """Plays inner episodes under dynamics handed to it (new layout / level instance every episode)."""

    @abc.abstractmethod
    def reset_world(self, dynamics: Any, rng: np.random.Generator) -> Any:
        """Start an inner episode under ``dynamics``, drawing its layout from ``rng``; return its obs."""

    @abc.abstractmethod
    def step_world(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Apply one valid action; return ``(obs, reward, done, success, extra_info)``.

        ``done`` is True when the inner episode ends for any reason (goal, failure, step limit).
        ``extra_info`` is merged into the step's info (e.g. a non-finite-state flag); it is
        usually an empty dict.
        """

    def render(self, mode: str) -> Any:
        """Render the current world for ``mode`` (``"rgb_array"`` or ``"ansi"``)."""
        raise NotImplementedError(f"{type(self).__name__} does not render {mode!r}")

    def close(self) -> None:
        """Release resources held by the world."""


class Domain(DynamicsSource, World):
    """A world that is also the source of its own dynamics: what a lifetime env drives.

    Implement the abstract methods of both :class:`DynamicsSource` and :class:`World`.
    """
