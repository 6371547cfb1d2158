"""Hostile input to the ``bilateral`` command and its model folders, recipes and run state:
one line naming the flag, file or key, exit 2, nothing written."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from bilateral_helpers import TINY_PSS, TINY_STAGE_ONE
from safetensors import safe_open
from safetensors.torch import load_file, save_file

from bilateral.checkpoint import BilateralCheckpointError, load_bilateral_model
from bilateral.cli import main as bilateral_main
from bilateral.config import BilateralConfig, BilateralTrainConfig, DataConfig, PhaseConfig
from bilateral.training import train
from both2hands.cli.limits import MAX_SAMPLES
from both2hands.training.run import TrainingStateError


@pytest.mark.parametrize(
    ("command", "flag"),
    [
        (["predict", "--body", "b.npz", "--out", "o.npz", "--num-samples", str(MAX_SAMPLES + 1)],
         "--num-samples"),
        (["predict", "--body", "b.npz", "--out", "o.npz", "--seed", "-1"], "--seed"),
        (["evaluate", "--data", "d", "--max-clips", "0"], "--max-clips"),
        (["evaluate", "--data", "d", "--replications", "0"], "--replications"),
    ],
)  # fmt: skip
def test_bilateral_refuses_bad_numbers(
    tmp_path, monkeypatch, capsys, assert_refused, command, flag
):
    monkeypatch.chdir(tmp_path)
    code = bilateral_main(command)
    assert_refused(code, capsys.readouterr().err, f"bilateral {command[0]}: error:", flag)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("change", "names"),
    [
        ({"window": "64"}, ["window", "an integer"]),
        ({"fps": 0}, ["fps", "above 0"]),
        ({"stage_one": {"heads": 0}}, ["stage_one", "heads", "above 0"]),
        ({"stage_one": {"srm": "yes"}}, ["stage_one.srm", "true or false"]),
        ({"pss": {"sigma_w": float("nan")}}, ["pss.sigma_w", "a finite number"]),
    ],
)
def test_bad_model_config_is_refused_naming_file_and_key(
    tiny_bilateral_folder, tmp_path, change, names
):
    model = tmp_path / "model"
    shutil.copytree(tiny_bilateral_folder, model)
    path = model / "config.json"
    document = json.loads(path.read_text())
    for key, value in change.items():
        if isinstance(value, dict):
            document["config"][key].update(value)
        else:
            document["config"][key] = value
    path.write_text(json.dumps(document))
    with pytest.raises(BilateralCheckpointError) as error:
        load_bilateral_model(model)
    assert str(path) in str(error.value) and "\n" not in str(error.value)
    for name in names:
        assert name in str(error.value)


def test_zero_scale_statistics_are_refused(tiny_bilateral_folder, tmp_path):
    model = tmp_path / "model"
    shutil.copytree(tiny_bilateral_folder, model)
    path = model / "stats_hands.safetensors"
    tensors = load_file(str(path))
    with safe_open(str(path), framework="pt") as handle:
        metadata = handle.metadata()
    tensors["scale"] = torch.zeros_like(tensors["scale"])
    save_file(tensors, str(path), metadata=metadata)
    with pytest.raises(BilateralCheckpointError, match="'scale' must be above 0"):
        load_bilateral_model(model)


RECIPE_CASES = {
    "checkpoint_every zero": ("checkpoint_every: 0\n", ["checkpoint_every", "above 0"]),
    "log_every zero": ("log_every: 0\n", ["log_every", "above 0"]),
    "batch_size fractional": ("stage_one: {batch_size: 4.5}\n", ["stage_one.batch_size"]),
    "lr a word": ("stage_two: {lr: fast}\n", ["stage_two.lr", "'fast'"]),
    "lr nan": ("autoencoders: {lr: .nan}\n", ["autoencoders.lr", "nan"]),
    "stride zero": ("data: {stride: 0}\n", ["data", "stride", "above 0"]),
    "prototype_frames zero": ("prototype_frames: 0\n", ["prototype_frames"]),
    "python tag": ("seed: !!python/object/apply:os.system ['true']\n", ["python/object"]),
}


@pytest.mark.parametrize("case", sorted(RECIPE_CASES))
def test_bad_recipe_is_one_line_naming_file_and_key(tmp_path, capsys, assert_refused, case):
    text, names = RECIPE_CASES[case]
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(f"output_dir: {tmp_path / 'run'}\n{text}")
    code = bilateral_main(["train", "--config", str(recipe), "--quiet"])
    assert_refused(code, capsys.readouterr().err, "bilateral train: error:", str(recipe), *names)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["recipe.yaml"]


def _recipe(dataset, output) -> BilateralTrainConfig:
    return BilateralTrainConfig(
        model=BilateralConfig(stage_one=TINY_STAGE_ONE, pss=TINY_PSS),
        data=DataConfig(source=str(dataset)),
        autoencoders=PhaseConfig(steps=2, lr=1e-3, batch_size=16),
        stage_one=PhaseConfig(steps=2, lr=1e-3, batch_size=4),
        stage_two=PhaseConfig(steps=0, lr=1e-3, batch_size=16),
        prototype_frames=50,
        checkpoint_every=2,
        output_dir=str(output),
    )


def test_a_step_past_the_end_is_refused_and_a_missing_progress_does_not_restart(
    bilateral_dataset, tmp_path
):
    recipe = _recipe(bilateral_dataset, tmp_path / "run")
    train(recipe, show_progress=False, stop_after=2)
    progress = tmp_path / "run" / "state" / "progress.json"
    progress.write_text('{"step": 999999, "prototypes_built": false}')
    with pytest.raises(TrainingStateError, match="step 999999 is past the recipe's 4 steps"):
        train(recipe, show_progress=False)
    progress.unlink()
    with pytest.raises(TrainingStateError, match="progress.json: missing"):
        train(recipe, show_progress=False)
