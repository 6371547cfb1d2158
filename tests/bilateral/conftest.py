"""Fixtures of the bilateral tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from bilateral_helpers import write_tiny_bilateral

from both2hands.motion.synthetic import SynthConfig, write_dataset


@pytest.fixture(scope="session")
def tiny_bilateral_folder(tmp_path_factory) -> Path:
    """Return a tiny random bilateral model folder with PSS enabled."""
    return write_tiny_bilateral(tmp_path_factory.mktemp("bilateral") / "model")


@pytest.fixture(scope="session")
def bilateral_dataset(tmp_path_factory) -> Path:
    """Return a synthetic dataset of 16 clips of 64–100 frames: 8 train, 4 test (seed 5)."""
    folder = tmp_path_factory.mktemp("bilateral_data") / "synthetic"
    config = SynthConfig(
        min_frames=64,
        max_frames=100,
        val_fraction=0.125,
        test_fraction=0.25,
        heldout_fraction=0.125,
    )
    write_dataset(folder, num_clips=16, seed=5, config=config)
    return folder
