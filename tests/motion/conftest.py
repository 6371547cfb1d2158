"""Shared fixtures of the motion tests: the real sample files and small random motions."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from both2hands.motion import Motion


@pytest.fixture(scope="session")
def amass_path(amass_sample_path: Path) -> Path:
    """Return the real AMASS sample: 601 frames at 120 fps with finger motion."""
    return amass_sample_path


@pytest.fixture(scope="session")
def both57m_path(both57m_example_path: Path) -> Path:
    """Return the real 10-clip BOTH57M example pickle."""
    return both57m_example_path


@pytest.fixture
def random_motion() -> Callable[..., Motion]:
    """Return a factory of random motions ``(frames, fps)`` with rotations under 1.5 rad."""

    def make(frames: int = 8, fps: float = 30.0, **fields) -> Motion:
        rng = np.random.default_rng(frames)
        poses = rng.uniform(-0.85, 0.85, size=(frames, 156))
        return Motion.from_poses(poses, rng.normal(size=(frames, 3)), fps=fps, **fields)

    return make
