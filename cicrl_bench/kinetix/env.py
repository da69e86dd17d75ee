"""The Kinetix-NS lifetime environment: 2-D physics control whose physical constants change mid-lifetime."""

from __future__ import annotations

from typing import Any

from cicrl_bench.kinetix.world import KinetixWorld
from cicrl_bench.lifetime import LifetimeEnv
from cicrl_bench.schedules import Schedule

__all__ = ["KinetixEnv"]


class KinetixEnv(LifetimeEnv):
    """Kinetix-NS: a lifetime of Kinetix-style physics episodes under changing physics.

    ## Description
    A 5 m × 5 m scene of polygons and circles, joints with motors and thrusters, on pymunk with
    Jax2D's contact rules. The task in every level: make the green body touch the blue one and
    keep it away from red ones. The physics (gravity, thruster and motor power, motor speed,
    joint stiffness, base friction, per-object density, friction and restitution; the CICRL
    paper's Table 4) is resampled by the schedule (``random``, ``static``, ``dr``) or drifts
    along α_t (``linear``, ``step``, ``sinus``, ``sawtooth``), unannounced. Training levels are
    procedural (the layout changes every ``level_every`` inner episodes); ``split="test"`` plays
    one human-designed level per lifetime, and its random profiles are drawn from a shipped,
    versioned set of Table 4 draws that satisfy the level's feasibility rules, so the same
    physics recurs across lifetimes (training draws fresh profiles).

    ```python
    import gymnasium as gym
    import cicrl_bench  # registers the IDs

    env = gym.make("CICRL/Kinetix-NS-v0", split="test", obs_mode="pixels", image_size=128)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    ```

    ## Action Space
    ``Box(low=[-1, -1, -1, -1, 0, 0], high=1, shape=(6,), float32)``: 4 motor slots, 2 thruster
    slots. Actions outside the box raise ``ValueError`` (they are not clipped).

    ## Observation Space
    ``Dict``: ``"obs"`` — ``obs_mode="pixels"``: RGB ``uint8 (image_size, image_size, 3)``
    (default 128 px, at least Kinetix's 125); ``"symbolic"``: a fixed-size float32 entity feature
    vector — plus ``"prev_action"`` (6,), ``"prev_reward"`` (1,), ``"episode_start"`` and, with
    ``notify="flag"``, ``"switch"``. Physical parameters are never observed.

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
    Lifetime: ``episodes`` (25), ``schedule`` (a :class:`~cicrl_bench.schedules.Schedule` or its
    name), ``notify`` (``"hidden"`` | ``"flag"``), ``render_mode`` (``"rgb_array"`` | None).
    Every other keyword goes to :class:`~cicrl_bench.kinetix.world.KinetixWorld` unchanged:
    ``split``, ``levels``, ``obs_mode``, ``image_size``, ``dense_reward``, ``substeps``,
    ``max_steps``, ``size``, ``level_every``, ``render_size`` (its docstring and signature
    define them and their defaults).

    ## Vectorised Environments
    ``gymnasium.make_vec("CICRL/Kinetix-NS-v0", num_envs=n, vectorization_mode="async")``
    rebuilds each env from the registry in a worker process.

    ## Version History
    * v0: initial release. Jax2D's contact rules (friction ``base · sqrt(f_i² + f_j²)``,
      restitution ``min(r_i, r_j)``, floor and walls included); default pixel size 128.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        *,
        episodes: int = 25,
        schedule: Schedule | str = "random",
        notify: str = "hidden",
        render_mode: str | None = None,
        **world_options: Any,
    ):
        super().__init__(
            KinetixWorld(**world_options),
            episodes=episodes,
            schedule=schedule,
            notify=notify,
            render_mode=render_mode,
        )
