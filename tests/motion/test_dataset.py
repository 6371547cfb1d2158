"""Training windows over synthetic and BOTH57M clips: coverage, padding, masks, batching."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from both2hands.motion import Motion
from both2hands.motion.dataset import (
    MotionWindows,
    WindowConfig,
    collate_windows,
    load_clips,
)
from both2hands.motion.synthetic import SynthConfig, write_dataset
from both2hands.motion.windows import window_starts


@pytest.fixture(scope="module")
def synthetic_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return a 12-clip synthetic dataset of 60 to 200 frames."""
    folder = tmp_path_factory.mktemp("windows") / "data"
    write_dataset(folder, num_clips=12, seed=1, config=SynthConfig(min_frames=60, max_frames=200))
    return folder


@pytest.mark.parametrize(
    ("frames", "expected"),
    [(150, [0]), (40, [0]), (300, [0, 75, 150]), (310, [0, 75, 150, 160])],
)
def test_window_starts_cover_every_frame(frames: int, expected: list[int]) -> None:
    assert window_starts(frames, 150, 75) == expected


def test_both_sources_give_the_same_records_and_windows(
    synthetic_folder: Path, both57m_path: Path
) -> None:
    config = WindowConfig(length=64, stride=32)
    for clips in (load_clips(synthetic_folder, "train"), load_clips(both57m_path)):
        assert clips and all(isinstance(clip, Motion) for clip in clips)
        windows = MotionWindows(clips, config)
        assert len(windows) == sum(len(window_starts(c.num_frames, 64, 32)) for c in clips)
        longest = max(range(len(windows)), key=lambda i: clips[windows.windows[i][0]].num_frames)
        window = windows[longest]
        assert window.hand_pose.shape == (64, 30, 3) and window.body_pose.shape == (64, 21, 3)
        assert window.hand_pose.dtype == torch.float32 and window.mask.all()
        assert len(window.hand_texts) == 3
        clip = clips[window.clip]
        np.testing.assert_allclose(
            window.hand_pose.numpy(), clip.hand_pose[window.start : window.start + 64], atol=1e-6
        )


def test_short_clips_are_padded_with_their_last_frame_and_masked(synthetic_folder: Path) -> None:
    clips = load_clips(synthetic_folder, "train")
    windows = MotionWindows(clips, WindowConfig(length=400, stride=400))
    assert len(windows) == len(clips)
    for window, clip in zip(windows, clips, strict=True):
        assert int(window.mask.sum()) == clip.num_frames
        padding = window.hand_pose[clip.num_frames :]
        assert torch.equal(padding, window.hand_pose[clip.num_frames - 1].expand_as(padding))


def test_min_frames_drops_short_clips(synthetic_folder: Path) -> None:
    clips = load_clips(synthetic_folder, "train")
    kept = MotionWindows(clips, WindowConfig(length=150, stride=150, min_frames=150)).clips
    assert kept and all(clip.num_frames >= 150 for clip in kept)
    assert len(kept) == sum(clip.num_frames >= 150 for clip in clips) < len(clips)


def test_windows_batch_through_a_data_loader(synthetic_folder: Path) -> None:
    windows = MotionWindows(
        load_clips(synthetic_folder, "train"), WindowConfig(length=90, stride=45)
    )
    batch = next(iter(DataLoader(windows, batch_size=5, shuffle=False, collate_fn=collate_windows)))
    assert batch.hand_pose.shape == (5, 90, 30, 3) and batch.mask.shape == (5, 90)
    assert batch.clip.shape == (5,) and batch.start.dtype == torch.int64
    assert len(batch.hand_texts) == 5 and len(batch.body_texts[0]) == 3
    assert batch.to("cpu").hand_pose.device.type == "cpu"


def test_bad_sources_and_configs_fail_clearly(
    synthetic_folder: Path, both57m_path: Path, tmp_path: Path
) -> None:
    with pytest.raises(ValueError, match="no splits"):
        load_clips(both57m_path, "train")
    with pytest.raises(ValueError, match="expected a synthetic dataset folder or a BOTH57M"):
        load_clips(tmp_path / "motion.bvh")
    with pytest.raises(ValueError, match="length, stride"):
        WindowConfig(stride=0)
    clips = load_clips(synthetic_folder, "val")
    with pytest.raises(ValueError, match="frame rates"):
        MotionWindows([clips[0], replace(clips[0], fps=60.0)])
