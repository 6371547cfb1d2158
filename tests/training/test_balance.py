"""Gesture-balanced window sampling (``DataConfig.balance_gestures``)."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from test_training import tiny_config

from both2hands.geometry import Skeleton
from both2hands.motion.demo import demo_motion
from both2hands.training import DataConfig, train
from both2hands.training.data import FeatureBank


def _labelled(frames, left, right):
    motion = demo_motion(frames)
    labels = np.stack((np.asarray(left, np.int8), np.asarray(right, np.int8)), axis=1)
    return replace(motion, extras={"gesture_labels": labels})


def test_window_weights_follow_label_rarity_by_hand():
    # Clip 1: 4 frames, both hands label 0 (common). Clip 2: 4 frames, left 0, right 1 for
    # the first frame and -1 (unlabelled) for the others.
    clips = [
        _labelled(4, [0, 0, 0, 0], [0, 0, 0, 0]),
        _labelled(4, [0, 0, 0, 0], [1, -1, -1, -1]),
    ]
    bank = FeatureBank(clips, Skeleton.default(), window=2, stride=2)
    assert len(bank) == 4
    # Label counts over all frames and hands: 0 ×12, 1 ×1. balance 1: w0 = 1, w1 = 12.
    weights = bank.window_weights(1.0)
    # Clip 2's first window: frame 1 weighs (1 + 12) / 2 (mean over hands), frame 2 weighs 1.
    expected = torch.tensor([1.0, 1.0, ((1 + 12) / 2 + 1) / 2, 1.0])
    torch.testing.assert_close(weights, expected.float())
    # balance 0.5: w1 = sqrt(12).
    half = bank.window_weights(0.5)
    torch.testing.assert_close(half[2], torch.tensor(((1 + 12**0.5) / 2 + 1) / 2).float())


def test_balance_needs_labels_and_is_non_negative():
    bank = FeatureBank([demo_motion(20)], Skeleton.default(), window=10, stride=5)
    with pytest.raises(ValueError, match="gesture_labels"):
        bank.window_weights(1.0)
    with pytest.raises(ValueError, match="balance_gestures"):
        DataConfig(balance_gestures=-1.0)


def test_balanced_training_draws_rare_windows_more_often(tmp_path):
    from both2hands.training.loop import _global_draw, _prepare_run

    # One rare-label clip (its own text) among common ones.
    common = [_labelled(30, [0] * 30, [0] * 30) for _ in range(3)]
    rare = replace(_labelled(30, [1] * 30, [0] * 30), texts={"hand": ["the rare one"]})
    clips = [*common, rare]
    share = {}
    for balance in (0.0, 1.0):
        data = DataConfig(stride=30, balance_gestures=balance)
        run = _prepare_run(tiny_config(tmp_path / str(balance), data=data), clips, False)
        rare_text = run.bank.texts.index("the rare one")
        drawn = torch.cat([_global_draw(run, step, 1)[0].text_index for step in range(100)])
        share[balance] = float((drawn == rare_text).float().mean())
    # Uniform: 1 window in 4. Balanced: label 1 is 30 of 240 hand-frames, so it weighs 7 and
    # the rare window (7 + 1) / 2 = 4 against 1 for each of the three others.
    assert share[0.0] == pytest.approx(0.25, abs=0.06)
    assert share[1.0] == pytest.approx(4 / 7, abs=0.06)
    # And a balanced run trains end to end.
    data = DataConfig(stride=15, balance_gestures=1.0)
    folder = train(tiny_config(tmp_path / "run", data=data), motions=clips, show_progress=False)
    assert (folder / "config.json").exists()
