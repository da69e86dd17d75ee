"""Kinetix-NS overhead: env steps/s per obs mode versus the same physics in raw pymunk.

    python benchmarks/kinetix_overhead.py [--steps 5000] [--substeps 2]

Two scenes: the shipped 4-body ``example_car`` (2 motors on one slot) and an 8-body scene
written by this script (a car with 2 motors on separate slots, a hinged arm, a thruster, three
loose shapes). Each is timed through ``gymnasium.make("CICRL/Kinetix-NS-v0", ...)`` (lifetime
protocol and gymnasium wrappers included; a new lifetime starts when one ends) and through the
bare ``KinetixWorld`` (a Table 4 profile per inner episode, as the NS schedule), with the same
random actions; inner episodes that end are restarted, and restarts count.

The raw baseline replays each run's inner episodes in plain pymunk: for every episode it builds
the same space under the same profile, and for every agent step sets the motors and thrusters
from the same action and calls ``Space.step`` ``substeps`` times, nothing else. Its final body
positions are compared with the env's, so both did the same physics. ``cost`` is the time per
env step over the time per raw step (the target for symbolic observations is <= 2).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from common import row

import cicrl_bench  # noqa: F401  (registers the IDs)
from cicrl_bench.kinetix import level as level_format
from cicrl_bench.kinetix.level import NUM_MOTOR_SLOTS
from cicrl_bench.kinetix.simulator import DT, build_space
from cicrl_bench.kinetix.world import KinetixWorld
from cicrl_bench.resources import levels_dir

ROUNDS = 5  # env and raw are timed alternately; the best of each counts


def _box(hx: float, hy: float) -> list[list[float]]:
    return [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]


EIGHT_BODIES = {
    "format": level_format.FORMAT,
    "version": 1,
    "name": "eight_bodies",
    "size": "L",
    "description": "A car with two motors, a hinged arm and a thruster among three loose shapes.",
    "bodies": [
        {"id": "chassis", "shape": "polygon", "vertices": _box(0.6, 0.12), "position": [1.2, 0.95], "role": "green"},
        {"id": "wheel_back", "shape": "circle", "radius": 0.22, "position": [0.75, 0.65], "friction": 1.5},
        {"id": "wheel_front", "shape": "circle", "radius": 0.22, "position": [1.65, 0.65], "friction": 1.5},
        {
            "id": "arm",
            "shape": "polygon",
            "vertices": [[-0.05, 0.0], [0.05, 0.0], [0.05, 0.6], [-0.05, 0.6]],
            "position": [1.2, 1.07],
        },
        {"id": "box", "shape": "polygon", "vertices": _box(0.2, 0.2), "position": [2.6, 0.6]},
        {
            "id": "wedge",
            "shape": "polygon",
            "vertices": [[-0.25, -0.2], [0.25, -0.2], [0.0, 0.25]],
            "position": [3.2, 1.5],
        },
        {"id": "ball", "shape": "circle", "radius": 0.18, "position": [2.2, 2.5], "restitution": 0.3},
        {
            "id": "goal",
            "shape": "polygon",
            "vertices": _box(0.2, 0.4),
            "position": [4.5, 0.8],
            "fixed": True,
            "role": "blue",
        },
    ],
    "joints": [
        {
            "type": "revolute",
            "a": "chassis",
            "b": "wheel_back",
            "anchor": [0.75, 0.65],
            "motor": {"slot": 0, "speed": -1.0},
        },
        {
            "type": "revolute",
            "a": "chassis",
            "b": "wheel_front",
            "anchor": [1.65, 0.65],
            "motor": {"slot": 1, "speed": -1.0},
        },
        {"type": "revolute", "a": "chassis", "b": "arm", "anchor": [1.2, 1.07], "limits": [-1.0, 1.0]},
    ],
    "thrusters": [{"body": "chassis", "position": [-0.6, 0.0], "slot": 0, "power": 0.5}],
}


def timed(prepare, loop) -> float:
    state = prepare()
    start = time.perf_counter()
    loop(state)
    return time.perf_counter() - start


def gym_run(path: str, mode: str, actions: np.ndarray, substeps: int):
    """``(prepare, loop, episodes, final)`` for ``len(actions)`` steps of the registered env.

    ``loop`` records ``[profile, steps]`` per inner episode in ``episodes``; ``final()`` gives the
    body positions at the end.
    """
    env = gym.make("CICRL/Kinetix-NS-v0", obs_mode=mode, split="test", levels=[path], substeps=substeps)
    episodes: list = []

    def prepare():
        episodes.clear()
        env.reset(seed=0)
        episodes.append([env.unwrapped.dynamics, 0])
        return env

    def loop(env):
        for a in actions:
            _, _, terminated, _, info = env.step(a)
            episodes[-1][1] += 1
            if terminated:
                env.reset()
            if info["episode_done"]:
                episodes.append([env.unwrapped.dynamics, 0])

    return prepare, loop, episodes, lambda: [tuple(b.position) for b in env.unwrapped.domain.sim.bodies]


def world_run(path: str, mode: str, actions: np.ndarray, substeps: int):
    """Like :func:`gym_run` for the bare ``KinetixWorld``."""
    world = KinetixWorld(split="test", levels=[path], obs_mode=mode, substeps=substeps)
    episodes: list = []

    def start(rng):
        profile = world.make_dynamics({}, rng)
        world.reset_world(profile, rng)
        episodes.append([profile, 0])

    def prepare():
        episodes.clear()
        rng = np.random.default_rng(0)
        world.begin_lifetime(rng)
        start(rng)
        return rng

    def loop(rng):
        for a in actions:
            episodes[-1][1] += 1
            if world.step_world(a)[2]:
                start(rng)

    return prepare, loop, episodes, lambda: [tuple(b.position) for b in world.sim.bodies]


def raw_run(level: level_format.Level, episodes: list, actions: np.ndarray, substeps: int):
    """``(loop, final)``: the raw pymunk replay of ``episodes`` and its final body positions."""
    steps = actions.astype(np.float64).tolist()
    final: list = []

    def loop(_):
        i = 0
        for profile, n in episodes:
            scene = build_space(level, profile)
            space, motors, thrusters = scene.space, scene.motors, scene.thrusters
            for a in steps[i : i + n]:
                for motor, slot, rate, torque in motors:
                    motor.max_force = torque if a[slot] != 0.0 else 0.0
                    motor.rate = rate * a[slot]
                pushes = [
                    (body, (cap * a[NUM_MOTOR_SLOTS + slot] * c, cap * a[NUM_MOTOR_SLOTS + slot] * s), point)
                    for body, slot, cap, c, s, point in thrusters
                    if a[NUM_MOTOR_SLOTS + slot] != 0.0
                ]
                for _ in range(substeps):
                    for body, force, point in pushes:
                        body.apply_force_at_local_point(force, point)
                    space.step(DT)
            i += n
        final[:] = [tuple(b.position) for b in scene.bodies]

    return loop, final


def race(env, level, actions, substeps) -> tuple[float, float, bool]:
    """Best seconds of the env and of its raw replay, timed alternately; and whether they agree."""
    prepare, loop, episodes, env_final = env
    env_best = timed(prepare, loop)
    raw_loop, raw_final = raw_run(level, [list(e) for e in episodes], actions, substeps)
    raw_best = timed(lambda: None, raw_loop)
    for _ in range(ROUNDS - 1):
        env_best = min(env_best, timed(prepare, loop))
        raw_best = min(raw_best, timed(lambda: None, raw_loop))
    return env_best, raw_best, raw_final == env_final()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--substeps", type=int, default=2)
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        eight = Path(tmp) / "eight_bodies.json"
        eight.write_text(json.dumps(EIGHT_BODIES), encoding="utf-8")
        scenes = {
            "example_car (4 bodies)": str(levels_dir() / "examples" / "example_car.json"),
            "eight_bodies (8 bodies)": str(eight),
        }
        print(f"{args.steps} agent steps of {args.substeps} x 1/60 s, random actions; cost = time per step / raw")
        for name, path in scenes.items():
            level = level_format.load(path)
            actions = rng.uniform([-1.0] * 4 + [0.0] * 2, 1.0, (args.steps, 6)).astype(np.float32)
            print(f"\n{name}")
            for mode in ("symbolic", "pixels"):
                for label, make_run in (("gymnasium.make", gym_run), ("KinetixWorld", world_run)):
                    run = make_run(path, mode, actions, args.substeps)
                    seconds, raw_seconds, same = race(run, level, actions, args.substeps)
                    print(
                        row(f"  {label} obs_mode={mode}", args.steps / seconds)
                        + f"  cost x{seconds / raw_seconds:4.2f}  (raw {args.steps / raw_seconds:,.0f}/s)"
                        + ("" if same else "  RAW REPLAY DIVERGED")
                    )


if __name__ == "__main__":
    main()
