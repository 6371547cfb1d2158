"""Tiny end-to-end training runs on CPU: resume determinism, loss decrease, run folder contents."""

import json
from dataclasses import replace

import pytest
import torch
from safetensors.torch import load_file

from both2hands.checkpoint import ModelConfig, load_model_folder
from both2hands.config import ConfigError
from both2hands.geometry.joint_limits import joint_limits_of
from both2hands.models import BlenderConfig, DenoiserConfig
from both2hands.motion.demo import demo_motion
from both2hands.training import (
    DataConfig,
    OptimConfig,
    Stage1Config,
    Stage2Config,
    TrainConfig,
    load_train_config,
    train,
)

TINY = dict(latent_dim=32, num_layers=1, num_heads=2, ff_dim=32, dropout=0.1)


def tiny_config(output_dir, stage1=6, stage2=4, **overrides):
    model = ModelConfig(
        body_denoiser=DenoiserConfig(body_joints=22, **TINY),
        text_denoiser=DenoiserConfig(text_dim=16, **TINY),
        blender=BlenderConfig(**TINY),
        text_encoder={"name": "tiny-clip"},
        window=30,
    )
    values = dict(
        model=model,
        data=DataConfig(stride=15),
        optim=OptimConfig(batch_size=4),
        stage1=Stage1Config(steps=stage1),
        stage2=Stage2Config(steps=stage2),
        log_every=2,
        checkpoint_every=3,
        output_dir=str(output_dir),
    )
    values.update(overrides)
    return TrainConfig(**values)


@pytest.fixture(scope="module")
def clips():
    return [demo_motion(60), demo_motion(45)]


def _final_weights(run_dir):
    return {
        name: load_file(str(run_dir / "model" / f"{name}.safetensors"))
        for name in ("body_denoiser", "text_denoiser", "blender")
    }


def test_resumed_run_equals_uninterrupted_run(tmp_path, clips):
    straight = tiny_config(tmp_path / "straight")
    train(straight, motions=clips, show_progress=False)
    interrupted = tiny_config(tmp_path / "interrupted")
    # "Killed" after step 7 (stage 2 has begun; last save at step 7 = the stop), then resumed.
    train(interrupted, motions=clips, show_progress=False, stop_after=7)
    assert json.loads((tmp_path / "interrupted" / "state" / "progress.json").read_text()) == {
        "step": 7
    }
    train(interrupted, motions=clips, show_progress=False)
    expected, actual = (
        _final_weights(tmp_path / "straight"),
        _final_weights(tmp_path / "interrupted"),
    )
    for network in expected:
        for key in expected[network]:
            torch.testing.assert_close(actual[network][key], expected[network][key], atol=0, rtol=0)


def test_run_folder_holds_config_metrics_state_and_loadable_model(tmp_path, clips):
    config = tiny_config(tmp_path / "run")
    model_dir = train(config, motions=clips, show_progress=False)
    assert load_train_config(tmp_path / "run" / "config.yaml") == config
    records = [
        json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    ]
    assert [r["step"] for r in records] == [2, 4, 6, 8, 10]
    assert [r["stage"] for r in records] == [1, 1, 1, 2, 2]
    assert {"loss_body", "loss_text"} <= records[0].keys() and "loss_blend_body" in records[-1]
    loaded = load_model_folder(model_dir)
    # The recipe's model, with the joint limits of its training clips filled in.
    limits = joint_limits_of([clip.hand_pose for clip in clips])
    assert loaded.config == replace(config.model, joint_limits=limits)
    assert all(0 < limit <= 180 for limit in limits)


def test_each_network_overfits_a_tiny_batch(tmp_path, clips):
    config = tiny_config(
        tmp_path / "overfit",
        stage1=80,
        stage2=60,
        optim=OptimConfig(batch_size=8, lr=3e-3, ema_decay=0.9),
        model=ModelConfig(
            body_denoiser=DenoiserConfig(
                body_joints=22, latent_dim=64, num_layers=1, num_heads=2, ff_dim=64, dropout=0.0
            ),
            text_denoiser=DenoiserConfig(
                text_dim=16, latent_dim=64, num_layers=1, num_heads=2, ff_dim=64, dropout=0.0
            ),
            blender=BlenderConfig(latent_dim=64, num_layers=2, num_heads=2, ff_dim=64, dropout=0.0),
            text_encoder={"name": "tiny-clip"},
            window=30,
        ),
        log_every=5,
        checkpoint_every=1000,
        data=DataConfig(stride=30),
    )
    train(config, motions=clips[:1], show_progress=False)
    records = [
        json.loads(line)
        for line in (tmp_path / "overfit" / "metrics.jsonl").read_text().splitlines()
    ]
    stage1 = [r for r in records if r["stage"] == 1]
    stage2 = [r for r in records if r["stage"] == 2]

    def first_and_last(records, key):  # two logged steps each, to smooth the random timesteps
        return sum(r[key] for r in records[:2]) / 2, sum(r[key] for r in records[-2:]) / 2

    for records, key in ((stage1, "loss_body"), (stage1, "loss_text"), (stage2, "loss")):
        first, last = first_and_last(records, key)
        assert last < 0.5 * first, (key, first, last)


def test_text_dimension_mismatch_is_a_clear_error(tmp_path, clips):
    config = tiny_config(tmp_path / "bad")
    model = ModelConfig(
        body_denoiser=config.model.body_denoiser,
        text_denoiser=DenoiserConfig(text_dim=384, **TINY),
        blender=config.model.blender,
        text_encoder={"name": "tiny-clip"},
        window=30,
    )
    with pytest.raises(ValueError, match="text_dim is 384"):
        train(
            TrainConfig(**{**config.__dict__, "model": model}), motions=clips, show_progress=False
        )


def test_unknown_config_key_names_key_and_file(tmp_path):
    path = tmp_path / "recipe.yaml"
    path.write_text("stage1_steps: 3\noptim:\n  learning_rate: 0.1\n")
    with pytest.raises(ValueError, match=r"recipe\.yaml: unknown key 'optim\.learning_rate'"):
        load_train_config(path)


_DISTRIBUTED_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from test_training import tiny_config
from both2hands.models import BlenderConfig, DenoiserConfig
from both2hands.checkpoint import ModelConfig
from both2hands.motion.demo import demo_motion
from both2hands.training import OptimConfig, train

no_dropout = dict(latent_dim=32, num_layers=1, num_heads=2, ff_dim=32, dropout=0.0, condition_dropout=0.0)
model = ModelConfig(
    body_denoiser=DenoiserConfig(body_joints=22, **no_dropout),
    text_denoiser=DenoiserConfig(text_dim=16, **no_dropout),
    blender=BlenderConfig(latent_dim=32, num_layers=1, num_heads=2, ff_dim=32, dropout=0.0),
    text_encoder={{"name": "tiny-clip"}},
    window=30,
)
config = tiny_config(sys.argv[1], stage1=4, stage2=2, model=model, optim=OptimConfig(batch_size=8))
train(config, motions=[demo_motion(60), demo_motion(45)], show_progress=False)

import os
from accelerate import PartialState
assert PartialState().num_processes == int(os.environ.get("WORLD_SIZE", "1"))
"""


def test_two_processes_match_one_process_with_the_same_global_batch(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "run.py"
    script.write_text(_DISTRIBUTED_SCRIPT.format(tests=str(Path(__file__).parent)))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    torchrun = Path(sys.executable).with_name("torchrun")
    two = subprocess.run(
        [
            str(torchrun),
            "--standalone",
            "--nproc_per_node",
            "2",
            str(script),
            str(tmp_path / "two"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert two.returncode == 0, two.stderr[-3000:]
    one = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "one")],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert one.returncode == 0, one.stderr[-3000:]
    expected, actual = _final_weights(tmp_path / "one"), _final_weights(tmp_path / "two")
    for network in expected:
        for key in expected[network]:
            torch.testing.assert_close(
                actual[network][key], expected[network][key], atol=1e-5, rtol=1e-4
            )


def test_resume_refuses_a_changed_recipe_and_allows_longer_steps(tmp_path, clips):
    run = tmp_path / "run"
    train(tiny_config(run), motions=clips, show_progress=False, stop_after=3)  # inside stage 1
    changed = tiny_config(run, optim=OptimConfig(batch_size=4, lr=1e-3))
    with pytest.raises(ConfigError, match=r"optim\.lr: 0\.0001 saved, 0\.001 now.*--no-resume"):
        train(changed, motions=clips, show_progress=False)
    # The refusal leaves the run folder as it was: the saved recipe and state are untouched.
    assert load_train_config(run / "config.yaml") == tiny_config(run)
    # Longer stages and other logging are a resume, not a new recipe.
    longer = tiny_config(run, stage1=8, stage2=5, log_every=1)
    train(longer, motions=clips, show_progress=False)
    assert json.loads((run / "state" / "progress.json").read_text()) == {"step": 13}
    # Once stage 2 has begun, the stage-1 length is part of the recipe.
    with pytest.raises(ConfigError, match=r"stage1\.steps: 8 saved, 9 now"):
        train(tiny_config(run, stage1=9, stage2=5), motions=clips, show_progress=False)
    # --no-resume starts afresh whatever was saved.
    train(changed, motions=clips, show_progress=False, resume=False, stop_after=2)
    assert json.loads((run / "state" / "progress.json").read_text()) == {"step": 2}
