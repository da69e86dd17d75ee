"""An animated GIF of one lifetime, from the env's ``rgb_array`` frames, with Pillow.

Each frame gets a caption band naming the inner episode, the dynamics id and whether this episode
is the first after a change, so the unannounced switches are visible to a viewer. GIF frame delays
are whole centiseconds up to 655.35 s, so ``fps`` must lie in ``[MIN_FPS, MAX_FPS]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw

from ._checks import check_float, check_optional_int
from .evaluation.agents import RandomAgent, reset_hook
from .lifetime import LifetimeEnv
from .progress import Progress

CAPTION_HEIGHT = 14
MIN_WIDTH = 160  # small frames are scaled up (nearest neighbour) so the caption fits
#: Frame rates a GIF can hold: one frame per 100 s at the slowest, one per 10 ms at the fastest.
MIN_FPS, MAX_FPS = 0.01, 100.0


def _caption(lifetime: LifetimeEnv) -> str:
    episode = lifetime.episode_index
    _, dyn_id = lifetime.plan.dynamics(episode)
    switched = episode > 0 and lifetime.plan.dynamics(episode - 1)[1] != dyn_id
    return f"ep {episode + 1}/{lifetime.episodes}  dyn {dyn_id % 100000:05d}" + ("  SWITCH" if switched else "")


def _framed(frame: Any, caption: str) -> Image.Image:
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(f"render() must return an H×W×3 rgb_array frame, got shape {arr.shape}")
    img = Image.fromarray(arr.astype(np.uint8))
    if img.width < MIN_WIDTH:
        scale = -(-MIN_WIDTH // img.width)
        img = img.resize((img.width * scale, img.height * scale), Image.Resampling.NEAREST)
    out = Image.new("RGB", (img.width, img.height + CAPTION_HEIGHT), "black")
    out.paste(img, (0, CAPTION_HEIGHT))
    ImageDraw.Draw(out).text((3, 1), caption, fill="white")
    return out


def record_lifetime(
    env_id,
    *,
    seed: int,
    agent: Any = None,
    episodes: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: bool = False,
) -> list[Image.Image]:
    """Captioned frames of the lifetime ``env.reset(seed=seed)`` starts, played by ``agent``.

    ``agent`` follows the protocol of :mod:`cicrl_bench.evaluation.agents` (default: a
    :class:`RandomAgent`); ``episodes`` stops after that many inner episodes (default: the whole
    lifetime). ``progress`` counts the recorded inner episodes on stderr.
    """
    return _record(env_id, seed, agent, episodes, env_kwargs, progress)[0]


def _record(env_id, seed, agent, episodes, env_kwargs, progress) -> tuple[list[Image.Image], float]:
    episodes = check_optional_int("episodes", episodes, minimum=1)
    envs: Any = gym.make_vec(
        env_id, num_envs=1, vectorization_mode="sync", render_mode="rgb_array", **dict(env_kwargs or {})
    )
    try:
        lifetime = envs.envs[0].unwrapped
        if not isinstance(lifetime, LifetimeEnv):
            raise TypeError(f"{env_id} is not a cicrl-bench lifetime env")
        if agent is None:
            agent = RandomAgent(envs.single_action_space)
        if getattr(agent, "needs_env_access", False):
            agent.bind(envs)
        reset = reset_hook(agent)
        obs, _ = envs.reset(seed=seed)
        if reset is not None:
            reset(1, [seed])
        frames = [_framed(envs.envs[0].render(), _caption(lifetime))]
        finished = 0
        total = lifetime.episodes if episodes is None else min(episodes, lifetime.episodes)
        with Progress(total, f"render {env_id}", "episodes", enabled=progress) as bar:
            while True:
                obs, _, terminated, _, infos = envs.step(agent.act(obs))
                done = int(bool(infos["episode_done"][0]))
                finished += done
                bar.update(done)
                if terminated[0] or (episodes is not None and finished >= episodes):
                    break
                frames.append(_framed(envs.envs[0].render(), _caption(lifetime)))
        fps = float(lifetime.metadata.get("render_fps") or 8)
    finally:
        envs.close()
    return frames, fps


def save_gif(frames: list[Image.Image], path: str | Path, fps: float = 8.0) -> Path:
    """Write ``frames`` as a looping GIF at ``fps`` frames per second (``MIN_FPS`` to ``MAX_FPS``)."""
    if not frames:
        raise ValueError("no frames to save")
    fps = check_float("fps", fps, minimum=MIN_FPS, maximum=MAX_FPS)
    path = Path(path)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=max(1, round(1000 / fps)), loop=0)
    return path


def render_lifetime_gif(
    env_id,
    path: str | Path,
    *,
    seed: int = 0,
    agent: Any = None,
    episodes: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    fps: float | None = None,
    progress: bool = False,
) -> Path:
    """Record a lifetime (see :func:`record_lifetime`) and save it as a GIF at ``path``.

    ``fps`` defaults to the env's ``metadata["render_fps"]`` (or 8); it is checked before recording.
    """
    if fps is not None:
        check_float("fps", fps, minimum=MIN_FPS, maximum=MAX_FPS)
    frames, env_fps = _record(env_id, seed, agent, episodes, env_kwargs, progress)
    return save_gif(frames, path, env_fps if fps is None else fps)
