"""Training on mirrored clips too (``DataConfig.mirror``)."""

from dataclasses import replace

import torch
from test_training import tiny_config

from both2hands.motion.demo import demo_motion
from both2hands.training import DataConfig


def test_mirror_doubles_the_windows_and_adds_the_swapped_sentences(tmp_path):
    from both2hands.training.loop import _prepare_run

    clip = replace(demo_motion(60), texts={"hand": ["the right hand makes a fist", "both wave"]})
    plain = _prepare_run(tiny_config(tmp_path / "plain"), [clip], False)
    data = DataConfig(stride=15, mirror=True)
    mirrored = _prepare_run(tiny_config(tmp_path / "mirror", data=data), [clip], False)
    assert len(mirrored.bank) == 2 * len(plain.bank)
    # "both wave" has no side: one shared text row, not two.
    assert mirrored.bank.texts == [
        "the right hand makes a fist",
        "both wave",
        "the left hand makes a fist",
    ]
    half = len(plain.bank)
    assert mirrored.bank.text_ids[half:, 0].tolist() == [2] * half
    # The mirrored windows' left-hand features are the original right hand's, reflected: the
    # hands' global positions swap sides, so their mean x changes sign.
    frames = mirrored.bank.frames["hands_global"]
    stats = mirrored.bank.stats["hands_global"]
    raw = stats.denormalize(frames)
    total = raw.shape[0] // 2
    left_x = raw[total:, :15, 0]
    right_x = raw[:total, 15:, 0]
    torch.testing.assert_close(left_x, -right_x, atol=1e-4, rtol=0)
