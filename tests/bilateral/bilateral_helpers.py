"""Helpers of the bilateral tests: tiny configs, random motions, a tiny random model folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from bilateral.config import BilateralConfig, PSSConfig, StageOneConfig
from bilateral.data import BilateralStats
from both2hands.motion import Motion

TINY_STAGE_ONE = StageOneConfig(
    dim=16,
    heads=2,
    body_layers=1,
    hand_layers=1,
    cross_layers=1,
    decoder_layers=1,
    ff_dim=32,
    srm_slots=8,
    tmm_slots=4,
    autoencoder_hidden=32,
    discriminator_dim=8,
)
TINY_PSS = PSSConfig(prototypes=8, noise_dim=4, hidden=16)


def random_motion(frames: int, fps: float = 30.0, seed: int = 0) -> Motion:
    """Return a motion of smooth random rotations (0.3 rad scale)."""
    rng = np.random.default_rng(seed)
    time = np.linspace(0, 2 * np.pi, frames)[:, None]
    phases = rng.uniform(0, 2 * np.pi, 156)
    poses = 0.3 * np.sin(time + phases)
    return Motion.from_poses(poses, np.zeros((frames, 3)), fps=fps, source=f"<random {seed}>")


def write_tiny_bilateral(folder: Path, pss: bool = True, seed: int = 0) -> Path:
    """Write a bilateral model folder of tiny random networks and return it."""
    from bilateral.checkpoint import save_bilateral_model
    from bilateral.model import BilateralModel, build_networks

    torch.manual_seed(seed)
    config = BilateralConfig(
        stage_one=TINY_STAGE_ONE, pss=PSSConfig(**{**TINY_PSS.__dict__, "enabled": pss})
    )
    motion = random_motion(80)
    from bilateral.data import upper_body

    body = torch.from_numpy(upper_body(motion)).float()
    hands = torch.from_numpy(motion.hand_pose.reshape(80, 90)).float()
    model = BilateralModel(config, BilateralStats.fit(body, hands), build_networks(config))
    return save_bilateral_model(folder, model)
