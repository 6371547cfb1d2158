"""Evaluator inputs and networks: invariances, batch independence, folder round trip, errors."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from both2hands.evaluation import EvaluatorError, HandMotionEvaluator
from both2hands.evaluation.features import clip_features, pad_sequences
from both2hands.evaluation.training import _contrastive_loss
from both2hands.geometry import Skeleton, axis_angle_to_matrix, matrix_to_axis_angle
from both2hands.motion import load_clips


@pytest.fixture(scope="module")
def clips(tiny_dataset):
    return load_clips(tiny_dataset, "test")


def test_retrieval_features_ignore_where_the_body_carries_the_hands(clips) -> None:
    clip = clips[0]
    turn = axis_angle_to_matrix(torch.tensor([0.3, 1.2, -0.4], dtype=torch.float64))
    root = axis_angle_to_matrix(torch.from_numpy(clip.root_orient))
    moved = replace(
        clip,
        root_orient=matrix_to_axis_angle(turn @ root).numpy(),
        root_translation=clip.root_translation + np.array([2.0, -1.0, 0.5]),
        body_pose=clip.body_pose * 1.3,  # the arms move differently
    )
    skeleton = Skeleton.default()
    original, shifted = clip_features(clip, skeleton), clip_features(moved, skeleton)
    torch.testing.assert_close(original.retrieval, shifted.retrieval, atol=1e-4, rtol=0)
    torch.testing.assert_close(original.hands_local, shifted.hands_local)
    assert original.retrieval.shape == (clip.num_frames, 30, 9)
    assert original.hands_local.shape == (clip.num_frames, 2, 135)


def test_pad_sequences_marks_padding_after_the_real_frames() -> None:
    batch, padding = pad_sequences([torch.ones(3, 2), torch.ones(1, 2)])
    assert batch.shape == (2, 3, 2) and batch[1, 1:].abs().sum() == 0
    assert padding.tolist() == [[False, False, False], [False, True, True]]


def test_embeddings_are_unit_and_independent_of_the_batch(tiny_evaluator, clips) -> None:
    evaluator = HandMotionEvaluator.load(tiny_evaluator)
    short = min(clips, key=lambda clip: clip.num_frames)
    long = max(clips, key=lambda clip: clip.num_frames)
    assert short.num_frames < long.num_frames
    alone = evaluator.embed_motions([short])
    together = evaluator.embed_motions([long, short])
    torch.testing.assert_close(alone[0], together[1], atol=1e-5, rtol=0)
    torch.testing.assert_close(together.norm(dim=-1), torch.ones(2))
    texts = evaluator.embed_texts(["make a fist", "wave"])
    assert texts.shape == (2, 8)
    torch.testing.assert_close(texts.norm(dim=-1), torch.ones(2))


def test_folder_round_trip_gives_identical_outputs(tiny_evaluator, clips, tmp_path) -> None:
    evaluator = HandMotionEvaluator.load(tiny_evaluator)
    copy = HandMotionEvaluator.load(evaluator.save(tmp_path / "copy"))
    torch.testing.assert_close(
        evaluator.embed_motions(clips[:3]), copy.embed_motions(clips[:3]), atol=0, rtol=0
    )
    hands = evaluator.features(clips[:1])[0].hands_local
    assert evaluator.hand_features(hands).shape == (clips[0].num_frames, 8)
    assert not any(module.training for module in copy.networks.values())


def test_bad_folders_fail_with_a_clear_message(tiny_evaluator, tmp_path) -> None:
    with pytest.raises(EvaluatorError, match="not a both2hands evaluator folder"):
        HandMotionEvaluator.load(tmp_path)
    other = HandMotionEvaluator.load(tiny_evaluator).save(tmp_path / "other")
    document = json.loads((other / "config.json").read_text())
    (other / "config.json").write_text(json.dumps({**document, "format": "both2hands-model"}))
    with pytest.raises(EvaluatorError, match="expected 'both2hands-evaluator'"):
        HandMotionEvaluator.load(other)
    (other / "config.json").write_text(json.dumps(document))
    (other / "text_projection.safetensors").write_bytes(b"broken")
    with pytest.raises(EvaluatorError, match="text_projection.safetensors"):
        HandMotionEvaluator.load(other)


def test_contrastive_loss_rewards_alignment_and_skips_duplicate_texts() -> None:
    aligned = torch.eye(4)
    shuffled = aligned[[1, 0, 3, 2]]
    ids = torch.arange(4)
    assert _contrastive_loss(aligned, aligned, ids, 0.1) < 1e-3
    assert _contrastive_loss(aligned, shuffled, ids, 0.1) > 5.0
    # Clips 0 and 1 have the same sentence (and motion): neither is the other's negative.
    duplicated = aligned[[0, 0, 2, 3]]
    assert _contrastive_loss(duplicated, duplicated, torch.tensor([0, 0, 2, 3]), 0.1) < 1e-3
    assert _contrastive_loss(duplicated, duplicated, ids, 0.1) > 0.3  # ln 2 on two of four rows
