"""``BilateralModel``: the trained networks of both stages and what turns a motion into hands.

Long motions are cut into 64-frame windows overlapping by half, each window predicted on its
own, and the windows cross-faded back; shorter motions are padded by repeating their last frame.
Motions at another frame rate are resampled to the model's and the hands back to the motion's
own frames (slerp).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from einops import rearrange, repeat
from torch import nn

from bilateral.config import BilateralConfig
from bilateral.data import BODY_DIM, HAND_DIM, SINGLE_HAND_DIM, BilateralStats, upper_body
from bilateral.models import MLPAutoencoder, build_stage_one
from bilateral.pss import PrototypicalSampler
from both2hands.geometry import NUM_HAND_JOINTS
from both2hands.motion import Motion, resample
from both2hands.motion.windows import overlap_add, window_starts

__all__ = ["NETWORKS", "BilateralModel", "build_networks"]

NETWORKS = ("stage_one", "single_hand_autoencoder", "perceptual_autoencoder", "sampler")
_WINDOWS_PER_BATCH = 32


def build_networks(config: BilateralConfig) -> dict[str, nn.Module]:
    """Return freshly initialised networks of a model, keyed as in ``NETWORKS``."""
    stage = config.stage_one
    return {
        "stage_one": build_stage_one(stage, config.window),
        "single_hand_autoencoder": MLPAutoencoder(
            SINGLE_HAND_DIM, stage.autoencoder_hidden, stage.dim
        ),
        "perceptual_autoencoder": MLPAutoencoder(HAND_DIM, stage.autoencoder_hidden, stage.dim),
        "sampler": PrototypicalSampler(config.pss, stage.dim, stage.memory_momentum),
    }


@dataclass
class BilateralModel:
    """A trained bilateral model: config, standardisation statistics and networks (eval mode)."""

    config: BilateralConfig
    stats: BilateralStats
    networks: dict[str, nn.Module]

    def __post_init__(self) -> None:
        for module in self.networks.values():
            module.eval().requires_grad_(False)

    def predict_windows(
        self, body: torch.Tensor, num_samples: int = 1, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Return hands ``(batch, samples, window, 90)`` (axis-angle) of body ``(batch, window, 24)``.

        With PSS enabled every sample is a stage-two draw; without it the stage-one prediction
        is repeated ``num_samples`` times.
        """
        with torch.no_grad():
            initial = self.networks["stage_one"](self.stats.body.normalize(body)).hands
        if not self.config.pss.enabled:
            return repeat(self.stats.hands.denormalize(initial), "b t d -> b k t d", k=num_samples)
        with torch.no_grad():
            features = self.networks["perceptual_autoencoder"].encode(initial)
        features = repeat(features, "b t c -> (b k) t c", k=num_samples)
        sampled = self.networks["sampler"].sample(features, generator)
        hands = rearrange(sampled, "(b k) t d -> b k t d", k=num_samples)
        return self.stats.hands.denormalize(hands)

    def hand_poses(self, motion: Motion, num_samples: int = 1, seed: int = 0) -> np.ndarray:
        """Return ``(num_samples, frames, 30, 3)`` axis-angle hands at the motion's own frames."""
        if num_samples < 1:
            raise ValueError(f"num_samples must be at least 1, got {num_samples}.")
        fps, window = self.config.fps, self.config.window
        working = motion if abs(motion.fps - fps) < 1e-9 else resample(motion, fps)
        body = torch.from_numpy(upper_body(working)).float()
        frames = body.shape[0]
        if frames < window:
            body = torch.cat((body, body[-1:].expand(window - frames, BODY_DIM)))
        starts = window_starts(body.shape[0], window, window // 2)
        windows = torch.stack([body[start : start + window] for start in starts])
        generator = torch.Generator().manual_seed(seed)
        parts = [
            self.predict_windows(
                windows[first : first + _WINDOWS_PER_BATCH], num_samples, generator
            )
            for first in range(0, len(starts), _WINDOWS_PER_BATCH)
        ]
        hands = overlap_add(torch.cat(parts), starts, body.shape[0], weights="tent")[
            :, :frames
        ].double()
        poses = hands.reshape(num_samples, frames, NUM_HAND_JOINTS, 3).numpy()
        if working is motion:
            return poses
        return np.stack(
            [
                resample(working.with_hands(pose), motion.fps, motion.num_frames).hand_pose
                for pose in poses
            ]
        )
