"""stable-baselines3 pieces for lifetime envs: the TstepEncoder as a features extractor, and progress lines.

``MultiInputLstmPolicy`` flattens a ``Dict`` observation into floats by default, which turns XLand's
tile and colour ids into magnitudes. The extractors here undo stable-baselines3's preprocessing
(one-hot ``Discrete`` entries, images scaled to [0, 1] and moved channel-first) and hand the inputs
to the CICRL paper's TstepEncoder of :mod:`.models`: embeddings for ids, the A.2.1 CNN for pixels.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from .models import PixelTstepEncoder, XLandTstepEncoder
from .progress import Progress


def _index(one_hot: torch.Tensor) -> torch.Tensor:
    """The index ``[N]`` of stable-baselines3's one-hot encoding (``[N, n]`` or ``[N, 1, n]``) of a ``Discrete``."""
    return one_hot.argmax(dim=-1).reshape(one_hot.shape[0])


class XLandFeaturesExtractor(BaseFeaturesExtractor):
    """XLand-NS ``Dict`` observations -> ``features_dim`` features: tile and colour embeddings and a
    2×2 CNN over the view, previous-action embedding, previous reward, episode-start flag."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 128):
        super().__init__(observation_space, features_dim)
        view, prev = observation_space["obs"], observation_space["prev_action"]
        if not isinstance(view, spaces.Box) or not isinstance(prev, spaces.Discrete) or view.shape[-1] != 2:
            raise ValueError(f"XLandFeaturesExtractor needs XLand observations, got {observation_space}")
        high = np.asarray(view.high).reshape(-1, 2).max(axis=0)
        self.encoder = XLandTstepEncoder(view.shape, int(high[0]) + 1, int(high[1]) + 1, int(prev.n) - 1, features_dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.encoder.features(
            observations["obs"],  # ids, as floats: XLand's id view is not an image to stable-baselines3
            _index(observations["prev_action"]),
            observations["prev_reward"],
            _index(observations["episode_start"]),
        )


class PixelFeaturesExtractor(BaseFeaturesExtractor):
    """Kinetix-NS pixel ``Dict`` observations -> ``features_dim`` features: the A.2.1 CNN (8×8 stride 4,
    4×4 stride 2), the previous action through a linear layer, previous reward, episode-start flag."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 256):
        super().__init__(observation_space, features_dim)
        image, prev = observation_space["obs"], observation_space["prev_action"]
        if not isinstance(image, spaces.Box) or not isinstance(prev, spaces.Box) or len(image.shape) != 3:
            raise ValueError(f"PixelFeaturesExtractor needs Kinetix pixel observations, got {observation_space}")
        # stable-baselines3 hands images channel-first; the encoder is built from the channel-last shape
        shape = tuple(image.shape) if image.shape[-1] == 3 else (*image.shape[1:], image.shape[0])
        self.encoder = PixelTstepEncoder(shape, int(np.prod(prev.shape)), features_dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.encoder.features(
            observations["obs"],  # [N, 3, H, W] in [0, 1] after stable-baselines3's preprocessing
            observations["prev_action"],
            observations["prev_reward"],
            _index(observations["episode_start"]),
        )


class ProgressCallback(BaseCallback):
    """One plain progress line every ``interval`` seconds: steps, steps/s, ETA, and the mean return
    and success of the inner episodes finished since the last line."""

    def __init__(self, total_timesteps: int, label: str, interval: float = 10.0):
        super().__init__()
        self.total, self.label, self.interval = total_timesteps, label, interval
        self.returns: list[float] = []
        self.successes: list[bool] = []

    def _on_training_start(self) -> None:
        self.progress = Progress(self.total, self.label, interval=self.interval)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            if info.get("episode_done") and "episode_return" in info:
                self.returns.append(float(info["episode_return"]))
                self.successes.append(bool(info["episode_success"]))
        extra = ""
        if self.returns:
            extra = f"inner-episode return {np.mean(self.returns):.3f} success {np.mean(self.successes):.2f}"
        if self.progress.update(self.num_timesteps, extra):
            self.returns.clear()
            self.successes.clear()
        return True

    def _on_training_end(self) -> None:
        self.progress.update(self.num_timesteps, force=True)
