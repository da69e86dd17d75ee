"""The Kinetix-NS lifetime environment: 2-D physics control whose physical constants change mid-lifetime."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..lifetime import LifetimeEnv
from ..schedules import Schedule
from .world import KinetixWorld


class KinetixEnv(LifetimeEnv):
    """Kinetix-NS: a lifetime of Kinetix-style physics episodes under changing physics.

    ## Description
    A 5 m × 5 m scene of polygons and circles, joints with motors and thrusters. The task in
    every level: make the green body touch the blue one and keep it away from red ones. The
    physics (gravity, thruster and motor power, motor speed, joint stiffness, friction, per-object
    density, friction and restitution; seed Table 4) is resampled by the schedule (``random``,
    ``static``, ``dr``) or drifts along α_t (``linear``, ``step``, ``sinus``, ``sawtooth``),
    unannounced. Training levels are procedural (the layout changes every ``level_every`` inner
    episodes); ``split="test"`` plays one human-designed level per lifetime.

    ## Action Space
    ``Box(low=[-1, -1, -1, -1, 0, 0], high=1, shape=(6,), float32)``: 4 motor slots, 2 thruster
    slots. Actions outside the box raise ``ValueError`` (they are not clipped).

    ## Observation Space
    ``Dict``: ``"obs"`` — ``obs_mode="pixels"``: RGB ``uint8 (image_size, image_size, 3)``;
    ``"symbolic"``: a fixed-size float32 entity feature vector — plus ``"prev_action"`` (6,),
    ``"prev_reward"`` (1,), ``"episode_start"`` and, with ``notify="flag"``, ``"switch"``.
    Physical parameters are never observed.

    ## Rewards
    +1 when green touches blue, −1 when green touches red, plus optional dense shaping
    ``dense_reward`` × (decrease of the green–blue distance) per step (0 disables it).

    ## Starting State
    The level's initial pose, under the physics profile in force.

    ## Episode End
    An inner episode ends on either contact, after ``max_steps`` (256) agent steps, or when the
    state blows up (non-finite or out of bounds: ``info["nonfinite"]``); the lifetime ends with
    the last inner episode (``terminated=True``); ``truncated`` is never set.

    ## Arguments
    ``episodes`` (25), ``schedule``, ``split`` ("train" | "test"), ``levels`` (names in
    ``levels/kinetix`` or paths), ``obs_mode``, ``image_size`` (64), ``dense_reward`` (0.0),
    ``substeps`` (2 physics steps of 1/60 s per agent step), ``max_steps`` (256), ``size``
    (level size class), ``level_every`` (5), ``notify``, ``render_mode`` ("rgb_array" | None).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        *,
        episodes: int = 25,
        schedule: Schedule | str = "random",
        split: str = "train",
        levels: Sequence[str | Path] | None = None,
        obs_mode: str = "pixels",
        image_size: int = 64,
        dense_reward: float = 0.0,
        substeps: int = 2,
        max_steps: int = 256,
        size: str | None = None,
        level_every: int = 5,
        notify: str = "hidden",
        render_mode: str | None = None,
    ):
        world = KinetixWorld(
            split=split,
            levels=levels,
            obs_mode=obs_mode,
            image_size=image_size,
            dense_reward=dense_reward,
            substeps=substeps,
            max_steps=max_steps,
            size=size,
            level_every=level_every,
        )
        super().__init__(world, episodes=episodes, schedule=schedule, notify=notify, render_mode=render_mode)
