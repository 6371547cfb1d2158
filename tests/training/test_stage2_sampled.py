"""Stage 2 on sampled branch outputs (``stage2.inputs: sampled``) and word-token text input."""

import json
from dataclasses import replace

import torch
from safetensors.torch import load_file

from both2hands.checkpoint import ModelConfig, load_model_folder
from both2hands.models import BlenderConfig, DenoiserConfig
from both2hands.motion.demo import demo_motion
from both2hands.training import (
    DataConfig,
    OptimConfig,
    Stage1Config,
    Stage2Config,
    TrainConfig,
    train,
)
from both2hands.training.stage2_inputs import SampledBranchOutputs

TINY = dict(latent_dim=32, num_layers=1, num_heads=2, ff_dim=32, dropout=0.1)


def _config(output_dir, **overrides):
    model = ModelConfig(
        body_denoiser=DenoiserConfig(body_joints=22, **TINY),
        text_denoiser=DenoiserConfig(text_dim=16, text_tokens=12, **TINY),
        blender=BlenderConfig(**TINY),
        text_encoder={"name": "tiny-clip"},
        window=30,
    )
    values = dict(
        model=model,
        data=DataConfig(stride=15),
        optim=OptimConfig(batch_size=4),
        stage1=Stage1Config(steps=4),
        stage2=Stage2Config(steps=4, inputs="sampled", windows=3, sampler="ddim"),
        log_every=2,
        checkpoint_every=3,
        output_dir=str(output_dir),
    )
    values.update(overrides)
    return TrainConfig(**values)


CLIPS = [demo_motion(60), demo_motion(45)]


def _weights(run_dir):
    return {
        name: load_file(str(run_dir / "model" / f"{name}.safetensors"))
        for name in ("text_denoiser", "blender")
    }


def test_sampled_stage2_resumes_exactly_and_reuses_its_inputs(tmp_path):
    straight = _config(tmp_path / "straight")
    train(straight, motions=CLIPS, show_progress=False)
    interrupted = _config(tmp_path / "interrupted")
    train(interrupted, motions=CLIPS, show_progress=False, stop_after=6)  # inside stage 2
    saved = tmp_path / "interrupted" / "stage2_inputs.safetensors"
    before = saved.stat().st_mtime_ns
    train(interrupted, motions=CLIPS, show_progress=False)
    assert saved.stat().st_mtime_ns == before  # loaded, not sampled again
    expected, actual = _weights(tmp_path / "straight"), _weights(tmp_path / "interrupted")
    for network in expected:
        for key in expected[network]:
            torch.testing.assert_close(actual[network][key], expected[network][key], atol=0, rtol=0)
    # The text denoiser was trained with word tokens and reloads as such.
    assert load_model_folder(tmp_path / "straight" / "model").config.text_denoiser.text_tokens == 12


def test_sampled_inputs_are_the_frozen_branches_samples(tmp_path):
    config = _config(tmp_path / "run")
    train(config, motions=CLIPS, show_progress=False)
    path = tmp_path / "run" / "stage2_inputs.safetensors"
    tensors = load_file(str(path))
    windows = tensors["windows"]
    assert len(windows) == 3 and len(set(windows.tolist())) == 3  # distinct windows
    assert tensors["hands_body"].shape == (3, 30, 30, 9) == tensors["hands_text"].shape
    assert tensors["hands_body"].dtype == torch.float16
    # Full samples, not copies of each other or of zeros.
    assert (tensors["hands_body"].float() - tensors["hands_text"].float()).abs().mean() > 1e-3
    assert torch.isfinite(tensors["hands_text"].float()).all()
    # A set made with another recipe is not reused.
    key = {"seed": 0, "windows": 3, "sampler": "ddim", "stage1_steps": 4}
    assert SampledBranchOutputs.load(path, {**key, "bank_windows": 5}) is not None
    assert SampledBranchOutputs.load(path, {**key, "bank_windows": 5, "seed": 1}) is None
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").open()]
    assert records[-1]["stage"] == 2 and records[-1]["loss"] > 0


def test_stage2_inputs_are_validated():
    import pytest

    with pytest.raises(ValueError, match=r"stage2\.inputs"):
        Stage2Config(inputs="sampled_ground_truth")
    with pytest.raises(ValueError, match=r"stage2\.sampler"):
        replace(_config("x").stage2, sampler="euler")
