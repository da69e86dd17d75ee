"""An animated GIF of one lifetime, from the env's ``rgb_array`` frames, with Pillow.

Each frame gets a caption band naming the inner episode, the dynamics id and whether this episode
is the first after a change, so the unannounced switches are visible to a viewer.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw

from .evaluation.agents import RandomAgent
from .lifetime import LifetimeEnv

CAPTION_HEIGHT = 14
MIN_WIDTH = 160  # small frames are scaled up (nearest neighbour) so the caption fits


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
        img = img.resize((img.width * scale, img.height * scale), Image.NEAREST)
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
) -> list[Image.Image]:
    """Captioned frames of the lifetime ``env.reset(seed=seed)`` starts, played by ``agent``.

    ``agent`` follows the protocol of :mod:`cicrl_bench.evaluation.agents` (default: a
    :class:`RandomAgent`); ``episodes`` stops after that many inner episodes (default: the whole
    lifetime).
    """
    return _record(env_id, seed, agent, episodes, env_kwargs)[0]


def _record(env_id, seed, agent, episodes, env_kwargs) -> tuple[list[Image.Image], float]:
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise ValueError(f"episodes must be a positive int or None, got {episodes!r}")
    envs = gym.make_vec(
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
        obs, _ = envs.reset(seed=seed)
        if callable(getattr(agent, "reset", None)):
            agent.reset(1, [seed])
        frames = [_framed(envs.envs[0].render(), _caption(lifetime))]
        finished = 0
        while True:
            obs, _, terminated, _, infos = envs.step(agent.act(obs))
            finished += int(bool(infos["episode_done"][0]))
            if terminated[0] or (episodes is not None and finished >= episodes):
                break
            frames.append(_framed(envs.envs[0].render(), _caption(lifetime)))
        fps = float(lifetime.metadata.get("render_fps") or 8)
    finally:
        envs.close()
    return frames, fps


def save_gif(frames: list[Image.Image], path: str | Path, fps: float = 8.0) -> Path:
    """Write ``frames`` as a looping GIF at ``fps`` frames per second."""
    if not frames:
        raise ValueError("no frames to save")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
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
) -> Path:
    """Record a lifetime (see :func:`record_lifetime`) and save it as a GIF at ``path``.

    ``fps`` defaults to the env's ``metadata["render_fps"]`` (or 8).
    """
    frames, env_fps = _record(env_id, seed, agent, episodes, env_kwargs)
    return save_gif(frames, path, env_fps if fps is None else fps)
