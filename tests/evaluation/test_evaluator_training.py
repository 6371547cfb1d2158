"""Evaluator training on a tiny dataset: the loss falls, the folder is complete and reloads."""

from __future__ import annotations

import math

import torch

from both2hands.evaluation import EvaluatorTrainingConfig, HandMotionEvaluator, train_evaluator
from both2hands.motion import load_clips

TRAIN_CLIPS = 40  # the tiny dataset's train split


def test_training_learns_and_saves_a_reloadable_evaluator(
    tiny_dataset, tmp_path, evaluator_config
) -> None:
    training = EvaluatorTrainingConfig(
        steps=150, warmup_steps=5, lr=3e-3, autoencoder_steps=200, autoencoder_batch_size=256
    )
    trained = train_evaluator(
        tiny_dataset, tmp_path / "evaluator", evaluator_config, training, show_progress=False
    )
    info = trained.info
    assert info["train_clips"] == TRAIN_CLIPS
    assert info["final_loss"]["contrastive"] < 0.7 * math.log(TRAIN_CLIPS)  # chance: ln(batch)
    assert info["final_loss"]["autoencoder_mse"] < 0.7  # standardised: the mean alone scores <= 1
    # 40 test clips give one batch of 32; the 10 held-out-phrasing clips are too few to score.
    assert set(info["validity"]) == {"test"}
    assert 0.0 <= info["validity"]["test"]["top1"] <= info["validity"]["test"]["top3"] <= 1.0

    reloaded = HandMotionEvaluator.load(tmp_path / "evaluator")
    clips = load_clips(tiny_dataset, "test")[:4]
    torch.testing.assert_close(reloaded.embed_motions(clips), trained.embed_motions(clips))
    assert reloaded.info["validity"] == info["validity"]
