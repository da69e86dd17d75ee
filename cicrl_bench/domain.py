"""The interface between the lifetime protocol and a domain (XLand-NS, Kinetix-NS).

A *domain* owns one world and plays inner episodes in it under *dynamics* (a ruleset, a physics
profile) that the lifetime chooses from its schedule. The lifetime owns everything else: the
episode counter, the schedule, the in-context inputs (previous action / reward, episode start),
the infos and the gymnasium termination signals. One lifetime implementation therefore serves
every domain.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces


class Domain(abc.ABC):
    """A world that plays inner episodes under dynamics handed to it by the lifetime.

    Subclasses set, in ``__init__``:

    * ``observation_space``: the space of the domain observation (the lifetime's ``"obs"`` entry);
    * ``action_space``: the space of one action;
    * ``reward_range``: ``(low, high)`` bounds of one step's reward;
    * ``max_episode_steps``: the inner-episode step limit (the domain ends its episode there).

    Randomness comes only from the generators passed in, so a lifetime is a pure function of
    its seed.
    """

    observation_space: spaces.Space
    action_space: spaces.Space
    reward_range: tuple[float, float]
    max_episode_steps: int

    def begin_lifetime(self, rng: np.random.Generator) -> None:
        """Called once at the start of every lifetime, before any dynamics are made.

        Domains whose schedules perturb a lifetime-wide base (e.g. cosmetic recolouring of one
        ruleset) draw that base here. The default does nothing.
        """

    @abc.abstractmethod
    def make_dynamics(self, params: Mapping[str, Any], rng: np.random.Generator) -> Any:
        """Return new dynamics for a schedule phase with parameters ``params``.

        ``params`` is empty for plain switching; structured schedules put keys in it
        (``"depth"``, ``"cosmetic"``, ``"alpha"``/``"regime"``); see
        :mod:`cicrl_bench.schedules`. Unknown keys must raise ``ValueError``.
        """

    @abc.abstractmethod
    def dynamics_id(self, dynamics: Any) -> int:
        """A non-negative int below ``2**63`` naming ``dynamics``, equal for equal dynamics in any process.

        (Result matrices and vector envs store ids as int64.)
        """

    @abc.abstractmethod
    def reset_world(self, dynamics: Any, rng: np.random.Generator) -> Any:
        """Start an inner episode under ``dynamics`` (new layout / level instance); return its obs."""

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
