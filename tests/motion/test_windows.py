"""Window starts and overlap-add: coverage, weights that sum to one, the tent, errors."""

import pytest
import torch

from both2hands.motion.windows import generation_starts, overlap_add, window_starts


@pytest.mark.parametrize(
    ("frames", "length", "stride", "expected"),
    [
        (30, 40, 10, [0]),
        (40, 40, 10, [0]),
        (100, 40, 30, [0, 30, 60]),
        (101, 40, 30, [0, 30, 60, 61]),
    ],
)
def test_window_starts_cover_every_frame(frames, length, stride, expected):
    starts = window_starts(frames, length, stride)
    assert starts == expected
    covered = set().union(*(range(s, min(s + length, frames)) for s in starts))
    assert covered == set(range(frames))


def test_generation_windows_overlap_by_a_second_at_most_a_quarter():
    assert generation_starts(300, 150) == [0, 120, 150]  # 30 frames shared (1 s at 30 fps)
    assert generation_starts(150, 40) == [0, 30, 60, 90, 110]  # a quarter of 40: 10 frames
    with pytest.raises(ValueError, match="must be positive"):
        window_starts(10, 0, 1)


def test_ramp_weights_sum_to_one_and_reproduce_a_ramp():
    starts = window_starts(100, 40, 30)
    constant = torch.ones(len(starts), 1, 40, 1)
    torch.testing.assert_close(overlap_add(constant, starts, 100), torch.ones(1, 100, 1))
    ramp = torch.arange(100.0)
    windows = torch.stack([ramp[s : s + 40] for s in starts])[:, None, :, None]
    torch.testing.assert_close(overlap_add(windows, starts, 100), ramp[None, :, None])


def test_ramp_weights_inside_a_shared_span_are_linear():
    # Two windows of 4 frames sharing 2: the first fades 2/3, 1/3 and the second 1/3, 2/3 there.
    windows = torch.tensor([[[0.0] * 4], [[3.0] * 4]])[..., None]  # (2, 1, 4, 1)
    result = overlap_add(windows, [0, 2], 6)[0, :, 0]
    torch.testing.assert_close(result, torch.tensor([0.0, 0.0, 1.0, 2.0, 3.0, 3.0]))


def test_tent_weights_favour_each_window_centre():
    # Windows of 3 frames at 0 and 1: tent weights (1, 2, 1); frame 1 is 2:1 the first window's.
    windows = torch.tensor([[[0.0] * 3], [[3.0] * 3]])  # (2, 1, 3)
    result = overlap_add(windows, [0, 1], 4, weights="tent")[0]
    torch.testing.assert_close(result, torch.tensor([0.0, 1.0, 2.0, 3.0]))
    # Padding past the last frame is dropped.
    assert overlap_add(windows, [0, 1], 3, weights="tent").shape == (1, 3)
    with pytest.raises(ValueError, match="2 windows but 1 starts"):
        overlap_add(windows, [0], 4)
