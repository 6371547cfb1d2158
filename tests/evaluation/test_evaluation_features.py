"""Features of many motions at once: the same values as one motion at a time, in input order."""

from __future__ import annotations

import pytest
import torch

from both2hands.evaluation import features as features_module
from both2hands.evaluation.features import clip_features, clips_features, motions_features
from both2hands.geometry import Skeleton
from both2hands.motion import load_clips


@pytest.fixture(scope="module")
def clips(tiny_dataset):
    return load_clips(tiny_dataset, "test")


@pytest.mark.parametrize("frames_per_call", [4096, 60, 1], ids=["one call", "groups", "per clip"])
def test_batched_features_equal_one_clip_at_a_time(clips, monkeypatch, frames_per_call) -> None:
    # 60 frames: groups of one to three clips of 20-50 frames; 1: every clip over the limit.
    monkeypatch.setattr(features_module, "_FRAMES_PER_CALL", frames_per_call)
    skeleton = Skeleton.default()
    batched = clips_features(clips, skeleton)
    assert len(batched) == len(clips)
    for clip, features in zip(clips, batched, strict=True):
        expected = clip_features(clip, skeleton)
        assert torch.equal(features.retrieval, expected.retrieval)
        assert torch.equal(features.hands_local, expected.hands_local)
    for clip, features in zip(clips, motions_features(clips, skeleton), strict=True):
        expected = clip.features(skeleton)
        assert torch.equal(features.body_global, expected.body_global)
        assert torch.equal(features.hands_global, expected.hands_global)
        assert torch.equal(features.hands_local, expected.hands_local)


def test_no_motions_give_no_features() -> None:
    assert clips_features([], Skeleton.default()) == []
