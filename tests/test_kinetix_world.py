"""KinetixWorld as a Domain: shipped levels in both obs modes, dynamics, determinism, bad args."""

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cicrl_bench.kinetix.physics import PhysicsProfile
from cicrl_bench.kinetix.world import KinetixWorld
from cicrl_bench.resources import levels_dir

LEVELS = sorted((levels_dir() / "kinetix").glob("*.json"))
EXAMPLE_CAR = str(levels_dir() / "examples" / "example_car.json")
ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("obs_mode", ["pixels", "symbolic"])
@pytest.mark.parametrize("path", LEVELS, ids=[p.stem for p in LEVELS])
def test_shipped_level_runs_256_random_steps(path, obs_mode):
    world = KinetixWorld(split="test", levels=[str(path)], obs_mode=obs_mode)
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    obs = world.reset_world(world.make_dynamics({}, rng), rng)
    for _ in range(256):
        assert world.observation_space.contains(obs) and np.all(np.isfinite(obs))
        obs, reward, done, _success, _extra = world.step_world(world.action_space.sample())
        assert world.reward_range[0] <= reward <= world.reward_range[1]
        if done:
            obs = world.reset_world(world.make_dynamics({}, rng), rng)


def rollout_digest(obs_mode: str, seed: int) -> str:
    """Hash of observations, rewards and dynamics ids of a short train lifetime."""
    world = KinetixWorld(split="train", obs_mode=obs_mode, size="S", level_every=2, max_steps=40)
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    world.begin_lifetime(rng)
    for episode in range(3):
        dyn = world.make_dynamics({} if episode < 2 else {"alpha": 0.3, "regime": 1}, rng)
        h.update(str(world.dynamics_id(dyn)).encode())
        obs, done = world.reset_world(dyn, rng), False
        while not done:
            h.update(np.ascontiguousarray(obs).tobytes())
            obs, reward, done, _success, _extra = world.step_world(
                rng.uniform(world.action_space.low, world.action_space.high)
            )
            h.update(np.float64(reward).tobytes())
    return h.hexdigest()


def test_same_seed_same_lifetime_bit_for_bit_across_processes():
    here = {mode: rollout_digest(mode, 7) for mode in ("pixels", "symbolic")}
    assert rollout_digest("symbolic", 7) == here["symbolic"]
    assert rollout_digest("symbolic", 8) != here["symbolic"]
    code = (
        "import sys; sys.path.insert(0, 'tests'); from test_kinetix_world import rollout_digest; "
        "print(rollout_digest('pixels', 7), rollout_digest('symbolic', 7))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.split() == [here["pixels"], here["symbolic"]]


def test_make_dynamics_and_ids():
    world = KinetixWorld(split="train", obs_mode="symbolic")
    rng = np.random.default_rng(0)
    a, b = world.make_dynamics({}, rng), world.make_dynamics({}, rng)
    assert world.dynamics_id(a) != world.dynamics_id(b)
    assert world.dynamics_id(a) == world.dynamics_id(PhysicsProfile(a.globals, object_seed=a.object_seed))
    d1 = world.make_dynamics({"alpha": 0.1, "regime": 0}, rng)
    d2 = world.make_dynamics({"alpha": 0.15, "regime": 0}, rng)
    d3 = world.make_dynamics({"alpha": 0.1, "regime": 1}, rng)
    assert world.dynamics_id(d1) == world.dynamics_id(d2) != world.dynamics_id(d3)
    assert all(0 <= world.dynamics_id(d) < 2**63 for d in (a, b, d1, d3))
    with pytest.raises(ValueError, match="params"):
        world.make_dynamics({"depth": 2}, rng)
    with pytest.raises(ValueError, match="alpha"):
        world.make_dynamics({"alpha": -0.5, "regime": 0}, rng)
    with pytest.raises(ValueError, match="regime"):
        world.make_dynamics({"alpha": 0.5, "regime": -1}, rng)


def test_physics_stays_out_of_the_observation():
    rng = np.random.default_rng(0)
    for mode in ("pixels", "symbolic"):
        world = KinetixWorld(split="test", levels=[EXAMPLE_CAR], obs_mode=mode)
        world.begin_lifetime(rng)
        first = world.reset_world(world.make_dynamics({}, rng), rng)
        second = world.reset_world(world.make_dynamics({"alpha": 1.0, "regime": 3}, rng), rng)
        assert np.array_equal(first, second)


def test_train_layout_changes_every_level_every_episodes():
    world = KinetixWorld(split="train", obs_mode="symbolic", size="S", level_every=2)
    rng = np.random.default_rng(1)
    world.begin_lifetime(rng)
    seen = []
    for _ in range(5):
        world.reset_world(world.make_dynamics({}, rng), rng)
        seen.append(world.level)
    assert seen[0] is seen[1] and seen[1] is not seen[2] and seen[2] is seen[3] and seen[3] is not seen[4]


def test_blow_up_keeps_the_last_valid_observation():
    world = KinetixWorld(split="test", levels=[EXAMPLE_CAR], obs_mode="symbolic")
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    world.reset_world(world.make_dynamics({}, rng), rng)
    before, *_ = world.step_world(np.zeros(6, np.float32))
    world.sim.bodies[0].velocity = (1e9, 0.0)
    obs, reward, done, success, extra = world.step_world(np.zeros(6, np.float32))
    assert extra == {"nonfinite": True} and done and reward == 0.0 and not success
    assert np.array_equal(obs, before) and world.observation_space.contains(obs)


def test_render_and_spaces():
    world = KinetixWorld(split="test", levels=[EXAMPLE_CAR], image_size=64)
    assert world.observation_space.shape == (64, 64, 3) and world.action_space.shape == (6,)
    assert world.action_space.low.tolist() == [-1, -1, -1, -1, 0, 0]
    rng = np.random.default_rng(0)
    world.begin_lifetime(rng)
    obs = world.reset_world(world.make_dynamics({}, rng), rng)
    assert obs.dtype == np.uint8 and len(np.unique(obs.reshape(-1, 3), axis=0)) >= 5
    assert world.render("rgb_array").shape == (256, 256, 3)
    with pytest.raises(NotImplementedError):
        world.render("ansi")


@pytest.mark.parametrize(
    "kwargs, error, field",
    [
        ({"split": "val"}, ValueError, "split"),
        ({"split": 3}, TypeError, "split"),
        ({"obs_mode": "rgb"}, ValueError, "obs_mode"),
        ({"image_size": 8}, ValueError, "image_size"),
        ({"image_size": 10**9}, ValueError, "image_size"),
        ({"image_size": 64.0}, TypeError, "image_size"),
        ({"render_size": 10**6}, ValueError, "render_size"),
        ({"dense_reward": -1.0}, ValueError, "dense_reward"),
        ({"dense_reward": "0.2"}, TypeError, "dense_reward"),
        ({"dense_reward": 0.1 + 1j}, TypeError, "dense_reward"),
        ({"substeps": 0}, ValueError, "substeps"),
        ({"max_steps": 0}, ValueError, "max_steps"),
        ({"size": "XL"}, ValueError, "size"),
        ({"level_every": 0}, ValueError, "level_every"),
        ({"levels": ["no_such_level"]}, ValueError, "levels"),
        ({"levels": ["a" * 5000]}, ValueError, "levels"),
        ({"levels": ["bad\0name"]}, ValueError, "levels"),
        ({"levels": []}, ValueError, "levels"),
        ({"levels": "example_car"}, TypeError, "levels"),
        ({"levels": [3]}, TypeError, "levels"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, error, field):
    with pytest.raises(error, match=f"^{field} "):
        KinetixWorld(**kwargs)


def test_numpy_scalars_are_accepted_like_python_scalars():
    world = KinetixWorld(
        split="test",
        levels=[EXAMPLE_CAR],
        dense_reward=np.float32(0.2),
        image_size=np.int64(64),
        substeps=np.int32(2),
        max_steps=np.int16(50),
        level_every=np.uint8(3),
    )
    assert world.dense_reward == pytest.approx(0.2) and type(world.image_size) is int
    assert world.observation_space.shape == (64, 64, 3)


def test_every_world_option_is_reachable_from_the_env():
    import gymnasium as gym

    env = gym.make(
        "CICRL/Kinetix-NS-v0",
        split="test",
        levels=[EXAMPLE_CAR],
        render_mode="rgb_array",
        render_size=48,
        image_size=32,
        max_steps=7,
    )
    obs, _ = env.reset(seed=0)
    assert obs["obs"].shape == (32, 32, 3) and env.render().shape == (48, 48, 3)
    assert env.unwrapped.domain.max_episode_steps == 7
    with pytest.raises(TypeError, match="render_sise"):
        gym.make("CICRL/Kinetix-NS-v0", render_sise=48)
