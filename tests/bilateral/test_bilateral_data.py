"""The bilateral data: joint selection, hand split, windows over clips."""

import numpy as np
import pytest
import torch
from bilateral_helpers import random_motion

from bilateral.data import UPPER_BODY_JOINTS, WindowBank, split_hands, upper_body
from both2hands.motion import Motion


def _labelled_motion(frames: int) -> Motion:
    """Return a motion whose body joint j holds the value j in all three components."""
    body = np.broadcast_to(np.arange(1, 22, dtype=np.float64)[None, :, None], (frames, 21, 3))
    hands = np.broadcast_to(np.arange(90, dtype=np.float64).reshape(30, 3), (frames, 30, 3))
    zeros = np.zeros((frames, 3))
    return Motion(zeros, zeros, body.copy(), hands.copy(), fps=30.0)


def test_upper_body_picks_collars_shoulders_elbows_wrists():
    body = upper_body(_labelled_motion(3))
    assert body.shape == (3, 24)
    expected = np.repeat(np.array([13, 14, 16, 17, 18, 19, 20, 21], dtype=np.float64), 3)
    np.testing.assert_array_equal(body[0], expected)
    assert UPPER_BODY_JOINTS == (13, 14, 16, 17, 18, 19, 20, 21)


def test_split_hands_left_then_right():
    hands = torch.arange(90.0)
    split = split_hands(hands)
    assert split.shape == (2, 45)
    assert split[0, 0] == 0 and split[1, 0] == 45


def test_window_bank_drops_short_clips_and_slices_exactly():
    long, short = random_motion(100, seed=1), random_motion(50, seed=2)
    bank = WindowBank([short, long], window=64, stride=32)
    assert bank.num_frames == 100  # the 50-frame clip is dropped
    assert bank.starts.tolist() == [0, 32, 36]  # every 32 frames and one ending on the last
    body, hands = bank.windows(torch.tensor([2]))
    assert body.shape == (1, 64, 24) and hands.shape == (1, 64, 90)
    np.testing.assert_allclose(body[0].numpy(), upper_body(long)[36:100], atol=1e-6)
    np.testing.assert_allclose(hands[0].numpy(), long.hand_pose[36:100].reshape(64, 90), atol=1e-6)


def test_window_bank_resamples_other_frame_rates():
    bank = WindowBank([random_motion(480, fps=120.0)], window=64, stride=64, fps=30.0)
    assert bank.num_frames == 120  # 4 s at 30 fps
    assert bank.starts.tolist() == [0, 56]


def test_window_bank_without_long_clips_is_an_error():
    with pytest.raises(ValueError, match="64 frames"):
        WindowBank([random_motion(10)])
