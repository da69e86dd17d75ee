"""The XLand-NS lifetime environment: rule-based grid worlds whose ruleset changes mid-lifetime."""

from __future__ import annotations

from ..lifetime import LifetimeEnv
from ..schedules import Schedule
from .world import XLandWorld


class XLandEnv(LifetimeEnv):
    """XLand-NS: a lifetime of XLand-MiniGrid-style inner episodes under a changing ruleset.

    ## Description
    The agent lives through ``episodes`` inner episodes in a grid of coloured objects. A hidden
    ruleset (a goal and production rules such as "putting a blue pyramid next to a purple square
    makes a yellow key") decides what is rewarded; the schedule replaces it every few episodes,
    unannounced. The layout is re-randomised every inner episode.

    ## Action Space
    ``Discrete(6)``: 0 forward, 1 turn right, 2 turn left, 3 pick up, 4 put down, 5 toggle.

    ## Observation Space
    ``Dict``: ``"obs"`` the egocentric ``view_size × view_size × 2`` uint8 view (tile id, colour
    id; the agent is at the bottom centre facing up), ``"prev_action"`` ``Discrete(7)`` (6 = none
    yet), ``"prev_reward"`` float32 ``(1,)``, ``"episode_start"`` ``Discrete(2)``, and
    ``"switch"`` ``Discrete(2)`` with ``notify="flag"``.

    ## Rewards
    ``1 − 0.9 · t / max_steps`` on the step that achieves the goal (``t`` steps into the inner
    episode), 0 otherwise.

    ## Starting State
    Each inner episode places the ruleset's objects and the agent (random direction) on random
    free cells of the layout.

    ## Episode End
    An inner episode ends when the goal is achieved or after ``max_steps`` (default ``3·H·W``);
    the world is reset and the lifetime goes on. The lifetime ends (``terminated=True``) with the
    end of inner episode ``episodes``; ``truncated`` is never set.

    ## Arguments
    ``episodes`` (25), ``schedule`` (a :class:`~cicrl_bench.schedules.Schedule` or its name),
    ``split`` ("train": procedural rulesets, never the test ones; "test": the shipped test set),
    ``preset`` ("trivial", "small", "medium", "high": depth 0–3), ``layout`` (room layout name),
    ``view_size`` (5), ``max_steps`` (None: ``3·H·W``), ``notify`` ("hidden" or "flag"),
    ``render_mode`` ("rgb_array", "ansi" or None).
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8}

    def __init__(
        self,
        *,
        episodes: int = 25,
        schedule: Schedule | str = "random",
        split: str = "train",
        preset: str = "small",
        layout: str = "R1",
        view_size: int = 5,
        max_steps: int | None = None,
        notify: str = "hidden",
        render_mode: str | None = None,
    ):
        world = XLandWorld(preset=preset, split=split, layout=layout, view_size=view_size, max_steps=max_steps)
        super().__init__(world, episodes=episodes, schedule=schedule, notify=notify, render_mode=render_mode)
