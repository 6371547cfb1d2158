"""Fixtures of the evaluation tests: a tiny synthetic dataset, a tiny random model and evaluator."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from both2hands.checkpoint import ModelConfig, save_model_folder
from both2hands.evaluation.evaluator import HandMotionEvaluator
from both2hands.evaluation.features import clip_features
from both2hands.evaluation.networks import (
    EvaluatorConfig,
    HandAutoencoder,
    MotionEncoder,
    TextProjection,
)
from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.models import BlenderConfig, CrossAttentionBlender, DenoiserConfig, HandDenoiser
from both2hands.motion import load_clips

TINY = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16)
TINY_TEXT = {"name": "tiny-clip"}  # 16-d random stub: nothing to download, fast


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory, tiny_dataset_writer) -> Path:
    """Return a synthetic dataset of 100 short clips with 40 test clips (seed 3)."""
    folder = tmp_path_factory.mktemp("data") / "synthetic"
    return tiny_dataset_writer(folder, 100, seed=3, max_frames=50, val=0.1, test=0.4, heldout=0.1)


@pytest.fixture(scope="session")
def tiny_model(tiny_dataset, tmp_path_factory) -> Path:
    """Return a tiny random BOTH2Hands model folder (window 40) for the tiny dataset."""
    torch.manual_seed(0)
    config = ModelConfig(
        body_denoiser=DenoiserConfig(body_joints=22, **TINY),
        text_denoiser=DenoiserConfig(text_dim=16, **TINY),
        blender=BlenderConfig(**TINY),
        text_encoder=TINY_TEXT,
        window=40,
    )
    networks = {
        "body_denoiser": HandDenoiser(config.body_denoiser),
        "text_denoiser": HandDenoiser(config.text_denoiser),
        "blender": CrossAttentionBlender(config.blender),
    }
    features = [clip.features(Skeleton.default()) for clip in load_clips(tiny_dataset, "train")]
    stats = {
        name: NormalizationStats.fit(torch.cat([getattr(f, name) for f in features]))
        for name in ("body_global", "hands_global", "hands_local")
    }
    stats["body"] = stats.pop("body_global")
    return save_model_folder(
        tmp_path_factory.mktemp("model") / "tiny", config, networks, stats, Skeleton.default()
    )


@pytest.fixture
def evaluator_config() -> EvaluatorConfig:
    """Return ``tiny_evaluator_config()`` (a fixture: test modules cannot import a conftest)."""
    return tiny_evaluator_config()


def tiny_evaluator_config() -> EvaluatorConfig:
    """Return a tiny evaluator config on the tiny random text encoder."""
    return EvaluatorConfig(
        embed_dim=8,
        latent_dim=16,
        num_layers=1,
        num_heads=2,
        ff_dim=16,
        text_encoder=TINY_TEXT,
        text_dim=16,
        text_hidden=16,
        text_dropout=0.0,  # tiny runs measure learning, not regularisation
        autoencoder_hidden=16,
        autoencoder_latent=4,
    )


@pytest.fixture(scope="session")
def tiny_evaluator(tiny_dataset, tmp_path_factory) -> Path:
    """Return the folder of a tiny untrained evaluator with statistics of the tiny dataset."""
    torch.manual_seed(0)
    config = tiny_evaluator_config()
    features = [clip_features(c, Skeleton.default()) for c in load_clips(tiny_dataset, "train")]
    evaluator = HandMotionEvaluator(
        config,
        {
            "motion_encoder": MotionEncoder(config),
            "text_projection": TextProjection(config),
            "hand_autoencoder": HandAutoencoder(config),
        },
        {
            "retrieval": NormalizationStats.fit(torch.cat([f.retrieval for f in features])),
            "autoencoder": NormalizationStats.fit(torch.cat([f.hands_local for f in features])),
        },
        Skeleton.default(),
    )
    return evaluator.save(tmp_path_factory.mktemp("evaluator") / "tiny")
