"""Constants of the Kinetix-NS task shared by every layer: the world, the controls, the episode.

This module imports nothing, so the level format, the controller parameter schema, the physics
and the simulator all read the same numbers from one place.
"""

from __future__ import annotations

__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "ACTION_SIZE",
    "DT",
    "EPISODE_STEPS",
    "FLOOR_TOP",
    "NUM_MOTOR_SLOTS",
    "NUM_THRUSTER_SLOTS",
    "ROLES",
    "WALLS",
    "WORLD_SIZE",
]

#: Side of the square world in metres (x right, y up, origin at the bottom-left corner).
WORLD_SIZE = 5.0
#: Height of the top of the static floor, metres.
FLOOR_TOP = 0.4
#: Body roles: the task is to make a green body touch a blue one while no green body touches a red one.
ROLES = ("neutral", "green", "blue", "red")
#: Static walls a level may have besides the floor.
WALLS = ("left", "right", "ceiling")
#: Motor action slots (entries 0–3 of an action, each in [-1, 1]).
NUM_MOTOR_SLOTS = 4
#: Thruster action slots (entries 4–5 of an action, each in [0, 1]).
NUM_THRUSTER_SLOTS = 2
ACTION_SIZE = NUM_MOTOR_SLOTS + NUM_THRUSTER_SLOTS
#: Lower and upper bounds of each action entry.
ACTION_LOW = (-1.0,) * NUM_MOTOR_SLOTS + (0.0,) * NUM_THRUSTER_SLOTS
ACTION_HIGH = (1.0,) * ACTION_SIZE
#: Agent steps in an inner episode (as Kinetix's ``max_timesteps``).
EPISODE_STEPS = 256
#: One physics step, seconds (as Jax2D's ``dt``).
DT = 1.0 / 60.0
