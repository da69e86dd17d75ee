"""The XLand-NS lifetime environment: rule-based grid worlds whose ruleset changes mid-lifetime."""

from __future__ import annotations

from typing import Any

from ..lifetime import LifetimeEnv
from ..options import OptionGroups
from .world import XLandSource, XLandWorld

_OPTIONS = OptionGroups("XLandEnv", LifetimeEnv.__init__, XLandSource.__init__)


class XLandEnv(LifetimeEnv):
    """XLand-NS: a lifetime of XLand-MiniGrid-style inner episodes under a changing ruleset.

    ## Description
    The agent lives through ``episodes`` inner episodes in a grid of coloured objects. A hidden
    ruleset (a goal and production rules such as "putting a blue pyramid next to a purple square
    makes a yellow key") decides what is rewarded; the schedule replaces it every few episodes,
    unannounced. The layout is re-randomised every inner episode. This is the XLand-NS domain of
    the CICRL paper, on a numpy engine that plays XLand-MiniGrid's rules.

    ## Action Space
    ``Discrete(6)``: 0 forward, 1 turn right, 2 turn left, 3 pick up, 4 put down, 5 toggle. Ints
    and numpy integers are accepted; anything else raises ``TypeError``, values outside 0..5
    ``ValueError``.

    ## Observation Space
    ``Dict``: ``"obs"`` the egocentric ``view_size × view_size × 2`` uint8 view (tile id, colour
    id; the agent is at the bottom centre facing up), ``"prev_action"`` ``Discrete(7)`` (6 = none
    yet), ``"prev_reward"`` float32 ``(1,)``, ``"episode_start"`` ``Discrete(2)``, and
    ``"switch"`` ``Discrete(2)`` with ``notify="flag"``. The ruleset is never observed.

    ## Rewards
    ``1 − 0.9 · t / max_steps`` on the step that achieves the goal (``t`` steps into the inner
    episode), 0 otherwise.

    ## Starting State
    Each inner episode places the ruleset's objects and the agent (random direction) on random
    free cells of the layout.

    ## Episode End
    An inner episode ends when the goal is achieved or after ``max_steps`` (default ``3·H·W``);
    the world is reset and the lifetime goes on. The lifetime ends (``terminated=True``) with the
    end of inner episode ``episodes``; ``truncated`` is never set. Every step's ``info`` names the
    inner episode, its step, the ``dynamics_id`` (the ruleset's uid) and ``switch``; the step that
    ends an inner episode adds its return, length and success (see :mod:`cicrl_bench.lifetime`).

    ## Arguments
    Lifetime: ``episodes`` (25), ``schedule`` (a :class:`~cicrl_bench.schedules.Schedule` or its
    name, "random"; every schedule but the physics drifts ``linear``, ``step``, ``sinus``,
    ``sawtooth``), ``notify`` ("hidden" or
    "flag"), ``render_mode`` ("rgb_array", "ansi" or None). World (:class:`XLandSource`):
    ``preset`` ("small"; "trivial", "small", "medium", "high": depth 0–3), ``split`` ("train":
    procedural rulesets, never the test ones; "test": the shipped test set), ``layout`` ("R1"),
    ``view_size`` (5), ``max_steps`` (None: ``3·H·W``), ``pool`` (rulesets to draw from instead).

    ```python
    import gymnasium as gym
    import cicrl_bench  # registers the IDs

    env = gym.make("CICRL/XLand-NS-v0", episodes=25, preset="small", split="test")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    ```

    ## Vectorised environment
    ``gym.make_vec("CICRL/XLand-NS-v0", num_envs=N)`` gives the natively batched
    :class:`~cicrl_bench.xland.vector.XLandVectorEnv` (all ``N`` worlds stepped in one engine
    call), identical step by step to ``SyncVectorEnv`` over ``N`` of these envs;
    ``vectorization_mode="sync"`` or ``"async"`` gives gymnasium's own vector envs.

    ## Version History
    * v0: the initial release (XLand-NS-v0, -Static, -DR, -Depth, -Cosmetic, -ABLoop).
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8}

    @_OPTIONS.signature
    def __init__(self, **options: Any):
        lifetime, world = _OPTIONS.split(options)
        super().__init__(XLandWorld(**world), **lifetime)
