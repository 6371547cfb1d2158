"""Training state under faults: saves are all or nothing, what is loaded is checked, and a
diverging run stops with a clear message.

The fault-injection test makes the writer fail part-way through a save and shows that the next
start resumes from the last complete save, bit-identical to an uninterrupted run.
"""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from safetensors.torch import load_file, save_file

import both2hands.training.loop as loop
from both2hands.checkpoint import ModelConfig
from both2hands.models import BlenderConfig, DenoiserConfig
from both2hands.motion.demo import demo_motion
from both2hands.training import DataConfig, OptimConfig, Stage1Config, Stage2Config, TrainConfig
from both2hands.training.run import TrainingStateError

TINY = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16, dropout=0.1)
CLIPS = [demo_motion(60), demo_motion(45)]


def tiny_config(output_dir) -> TrainConfig:
    """Six stage-1 and four stage-2 steps, saved at steps 3, 6, 9 and 10."""
    model = ModelConfig(
        body_denoiser=DenoiserConfig(body_joints=22, **TINY),
        text_denoiser=DenoiserConfig(text_dim=16, **TINY),
        blender=BlenderConfig(**TINY),
        text_encoder={"name": "tiny-clip"},
        window=30,
    )
    return TrainConfig(
        model=model,
        data=DataConfig(stride=15),
        optim=OptimConfig(batch_size=4),
        stage1=Stage1Config(steps=6),
        stage2=Stage2Config(steps=4),
        log_every=2,
        checkpoint_every=3,
        output_dir=str(output_dir),
    )


def _train(folder, **options):
    return loop.train(tiny_config(folder), motions=CLIPS, show_progress=False, **options)


def _weights(run):
    return {
        name: load_file(str(run / "model" / f"{name}.safetensors"))
        for name in ("body_denoiser", "text_denoiser", "blender")
    }


def _assert_same_model(run, reference):
    expected, actual = _weights(reference), _weights(run)
    for network, tensors in expected.items():
        for key, tensor in tensors.items():
            assert torch.equal(actual[network][key], tensor), (network, key)


def _steps_logged(run):
    lines = (run / "metrics.jsonl").read_text().splitlines()
    return [json.loads(line)["step"] for line in lines]


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("straight") / "run"
    _train(folder)
    return folder


@pytest.fixture(scope="module")
def saved_at_3(tmp_path_factory):
    folder = tmp_path_factory.mktemp("saved") / "run"
    _train(folder, stop_after=3)
    return folder


def test_a_save_failing_part_way_resumes_from_the_last_complete_save(
    tmp_path, monkeypatch, straight
):
    run = tmp_path / "run"
    calls = []
    write_ema = loop._save_ema

    def failing_writer(ema, path):
        calls.append(path.name)
        if len(calls) == 3:  # the save at step 6: accelerate's files and one EMA are written
            raise OSError("no space left on device (injected)")
        write_ema(ema, path)

    monkeypatch.setattr(loop, "_save_ema", failing_writer)
    with pytest.raises(OSError, match="injected"):
        _train(run)
    assert json.loads((run / "state" / "progress.json").read_text()) == {"step": 3}
    assert (run / "state.saving").is_dir()  # the incomplete save, never switched in
    monkeypatch.setattr(loop, "_save_ema", write_ema)
    _train(run)
    assert not (run / "state.saving").exists()
    assert json.loads((run / "state" / "progress.json").read_text()) == {"step": 10}
    _assert_same_model(run, straight)
    assert _steps_logged(run) == _steps_logged(straight) == [2, 4, 6, 8, 10]


def test_a_kill_between_the_two_renames_resumes_from_the_previous_state(
    tmp_path, saved_at_3, straight
):
    run = tmp_path / "run"
    shutil.copytree(saved_at_3, run)
    (run / "state").rename(run / "state.previous")
    (run / "state.saving").mkdir()
    (run / "state.saving" / "model.safetensors").write_bytes(b"")
    _train(run)
    assert sorted(path.name for path in run.iterdir()) == [
        "config.yaml",
        "metrics.jsonl",
        "model",
        "state",
    ]
    _assert_same_model(run, straight)


def _tamper_progress(text):
    def tamper(state):
        (state / "progress.json").write_text(text)

    return tamper


def _truncate(name):
    def tamper(state):
        (state / name).write_bytes(b"")

    return tamper


def _garble(name):
    def tamper(state):
        path = state / name
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])

    return tamper


def _nan_weights(state):
    path = state / "model.safetensors"
    tensors = load_file(str(path))
    key = next(iter(tensors))
    tensors[key] = torch.full_like(tensors[key], float("nan"))
    save_file(tensors, str(path))


STATE_CASES = {
    "step past the end": (_tamper_progress('{"step": 999999}'), "past the recipe's 10 steps"),
    "negative step": (_tamper_progress('{"step": -5}'), "positive whole number, got -5"),
    "step a string": (_tamper_progress('{"step": "3"}'), "positive whole number, got '3'"),
    "corrupt progress": (_tamper_progress('{"step": '), "corrupt"),
    "missing progress": (lambda state: (state / "progress.json").unlink(), "missing"),
    "empty optimizer": (_truncate("optimizer.bin"), "optimizer.bin: empty"),
    "empty weights": (_truncate("model_1.safetensors"), "model_1.safetensors: empty"),
    "empty EMA": (_truncate("ema_denoisers.safetensors"), "ema_denoisers.safetensors: empty"),
    "garbled optimizer": (_garble("optimizer.bin"), "incomplete or corrupt"),
    "garbled weights": (_garble("model.safetensors"), "model.safetensors: corrupt"),
    "NaN weights": (_nan_weights, "NaN or infinite"),
}


@pytest.mark.parametrize("case", sorted(STATE_CASES))
def test_a_damaged_state_is_refused_in_one_line_and_kept(tmp_path, saved_at_3, case):
    tamper, message = STATE_CASES[case]
    run = tmp_path / "run"
    shutil.copytree(saved_at_3, run)
    tamper(run / "state")
    before = sorted(path.name for path in (run / "state").iterdir())
    log = (run / "metrics.jsonl").read_text()
    with pytest.raises(TrainingStateError, match=message) as error:
        _train(run)
    assert "\n" not in str(error.value) and str(run / "state") in str(error.value)
    assert sorted(path.name for path in (run / "state").iterdir()) == before
    assert (run / "metrics.jsonl").read_text() == log


def _diverging(after):
    """Return a ``_train_step`` whose loss turns NaN from the step after ``after`` on."""
    step_once = loop._train_step

    def step(run, parts, step, stage):
        losses = step_once(run, parts, step, stage)
        if step >= after:
            losses["loss"] = torch.tensor(float("nan"))
        return losses

    return step


def test_a_diverging_run_stops_keeping_its_last_save(tmp_path, monkeypatch):
    run = tmp_path / "run"
    monkeypatch.setattr(loop, "_train_step", _diverging(after=4))
    with pytest.raises(
        TrainingStateError, match=r"step 5: the loss is nan \(the state saved at step 3"
    ):
        _train(run)
    assert json.loads((run / "state" / "progress.json").read_text()) == {"step": 3}


def test_a_fresh_run_failing_before_its_first_save_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(loop, "_train_step", _diverging(after=0))
    with pytest.raises(TrainingStateError, match="step 1: the loss is nan .nothing was saved"):
        _train(tmp_path / "run")
    assert list(tmp_path.iterdir()) == []
