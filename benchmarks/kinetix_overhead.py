"""Kinetix-NS overhead: env steps/s per obs mode versus the same physics in raw pymunk.

    python benchmarks/kinetix_overhead.py [--steps 5000] [--substeps 2]

Three scenes: the shipped 4-body ``example_car`` (2 motors on one slot), an 8-body scene
written by this script (a car with 2 motors on separate slots, a hinged arm, a thruster, three
loose shapes), and the default training distribution (``split="train"``: procedural levels of
the default size, a new one every 5 inner episodes, level generation included). Each is timed
at the default pixel size through ``gymnasium.make("CICRL/Kinetix-NS-v0", ...)`` (lifetime
protocol and gymnasium wrappers included; a new lifetime starts when one ends) and through the
bare ``KinetixWorld`` (a Table 4 profile per inner episode, as the NS schedule), with the same
random actions; inner episodes that end are restarted, and restarts count.

The raw baseline replays each run's inner episodes in plain pymunk: for every episode it builds
the same space (same level, same profile, Jax2D's contact callback included), and for every
agent step sets the motors and thrusters from the same action and calls ``Space.step``
``substeps`` times, nothing else. Its final body positions are compared with the env's, so both
did the same physics. ``cost`` is the time per env step over the time per raw step, and
``pixels/symbolic`` the pixel env's steps/s over the symbolic env's on the same scene (the
target is >= 0.4).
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
from cicrl_bench.kinetix.constants import DT, NUM_MOTOR_SLOTS
from cicrl_bench.kinetix.simulator import build_space
from cicrl_bench.kinetix.world import DEFAULT_IMAGE_SIZE, KinetixWorld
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


def scene_options(path: str | None) -> dict:
    """World options of a scene: one level file, or the default training distribution (None)."""
    return {"split": "train"} if path is None else {"split": "test", "levels": [path]}


def gym_run(path: str | None, mode: str, actions: np.ndarray, substeps: int):
    """``(prepare, loop, episodes, final)`` for ``len(actions)`` steps of the registered env.

    ``loop`` records ``[level, profile, steps]`` per inner episode in ``episodes``; ``final()``
    gives the body positions at the end.
    """
    env = gym.make("CICRL/Kinetix-NS-v0", obs_mode=mode, substeps=substeps, **scene_options(path))
    domain = env.unwrapped.domain
    episodes: list = []

    def prepare():
        episodes.clear()
        env.reset(seed=0)
        episodes.append([domain.level, env.unwrapped.dynamics, 0])
        return env

    def loop(env):
        for a in actions:
            _, _, terminated, _, info = env.step(a)
            episodes[-1][2] += 1
            if terminated:
                env.reset()
            if info["episode_done"]:
                episodes.append([domain.level, env.unwrapped.dynamics, 0])

    return prepare, loop, episodes, lambda: [tuple(b.position) for b in domain.sim.bodies]


def world_run(path: str | None, mode: str, actions: np.ndarray, substeps: int):
    """Like :func:`gym_run` for the bare ``KinetixWorld``."""
    world = KinetixWorld(obs_mode=mode, substeps=substeps, **scene_options(path))
    episodes: list = []

    def start(rng):
        profile = world.make_dynamics({}, rng)
        world.reset_world(profile, rng)
        episodes.append([world.level, profile, 0])

    def prepare():
        episodes.clear()
        rng = np.random.default_rng(0)
        world.begin_lifetime(rng)
        start(rng)
        return rng

    def loop(rng):
        for a in actions:
            episodes[-1][2] += 1
            if world.step_world(a)[2]:
                start(rng)

    return prepare, loop, episodes, lambda: [tuple(b.position) for b in world.sim.bodies]


def raw_run(episodes: list, actions: np.ndarray, substeps: int):
    """``(loop, final)``: the raw pymunk replay of ``episodes`` and its final body positions."""
    steps = actions.astype(np.float64).tolist()
    final: list = []

    def loop(_):
        i = 0
        for level, profile, n in episodes:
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


def race(runs: dict, actions, substeps) -> dict:
    """Per obs mode: best seconds of the env and of its raw replay, and whether they agree.

    Every round times each mode's env and raw replay in turn, so a change in machine load hits
    all of them alike; the best of :data:`ROUNDS` rounds counts.
    """
    best: dict = {}
    raws: dict = {}
    for mode, (prepare, loop, episodes, _) in runs.items():
        best[mode] = [timed(prepare, loop), np.inf, False]
        raws[mode] = raw_run([list(e) for e in episodes], actions, substeps)
    for _ in range(ROUNDS):
        for mode, (prepare, loop, _episodes, env_final) in runs.items():
            raw_loop, raw_final = raws[mode]
            best[mode][0] = min(best[mode][0], timed(prepare, loop))
            best[mode][1] = min(best[mode][1], timed(lambda: None, raw_loop))
            best[mode][2] = raw_final == env_final()
    return best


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
            "training distribution (procedural M levels)": None,
        }
        print(
            f"{args.steps} agent steps of {args.substeps} x 1/60 s, random actions, pixels at {DEFAULT_IMAGE_SIZE} px; "
            "cost = time per step / raw"
        )
        for name, path in scenes.items():
            actions = rng.uniform([-1.0] * 4 + [0.0] * 2, 1.0, (args.steps, 6)).astype(np.float32)
            print(f"\n{name}")
            for label, make_run in (("gymnasium.make", gym_run), ("KinetixWorld", world_run)):
                runs = {mode: make_run(path, mode, actions, args.substeps) for mode in ("symbolic", "pixels")}
                best = race(runs, actions, args.substeps)
                for mode, (seconds, raw_seconds, same) in best.items():
                    print(
                        row(f"  {label} obs_mode={mode}", args.steps / seconds)
                        + f"  cost x{seconds / raw_seconds:4.2f}  (raw {args.steps / raw_seconds:,.0f}/s)"
                        + ("" if same else "  RAW REPLAY DIVERGED")
                    )
                print(f"  {label}: pixels/symbolic {best['symbolic'][0] / best['pixels'][0]:.2f}")


if __name__ == "__main__":
    main()
