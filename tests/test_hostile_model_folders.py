"""Tampered model folders: every config field checked by type, range and choice at load, and
non-finite or zero-scale statistics and non-finite weights refused, naming the file and key.

Each case copies the tiny model folder, changes one thing, and runs ``both2hands generate`` on
it: exit 2, one stderr line, no output file.
"""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file

from both2hands.checkpoint import CheckpointError, load_model_folder
from both2hands.cli import main
from both2hands.config import MAX_NESTING


def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


CONFIG_CASES = {
    "window negative": ({"window": -150}, ["window", "above 0"]),
    "window a string": ({"window": "150"}, ["window", "an integer", "'150'"]),
    "window a float": ({"window": 150.5}, ["window", "an integer"]),
    "window past max_frames": ({"window": 5000}, ["window", "max_frames"]),
    "fps a word": ({"fps": "thirty"}, ["fps", "a finite number"]),
    "fps zero": ({"fps": 0}, ["fps", "above 0"]),
    "beta_schedule unknown": (
        {"diffusion": {"num_train_timesteps": 1000, "beta_schedule": "bogus"}},
        ["diffusion", "beta_schedule", "bogus"],
    ),
    "num_train_timesteps zero": (
        {"diffusion": {"num_train_timesteps": 0, "beta_schedule": "squaredcos_cap_v2"}},
        ["num_train_timesteps", "at least 1"],
    ),
    "hand_projection a string": ({"hand_projection": "no"}, ["hand_projection", "true or false"]),
    "clamp negative": ({"clamp": -1}, ["clamp", "above 0"]),
    "guidance huge": ({"guidance": 1e30}, ["guidance", "at most"]),
    "frame unknown": ({"frame": "moon"}, ["frame", "moon"]),
    "unknown top-level key": ({"extra_key": 1}, ["unknown key 'extra_key'"]),
    "section not a mapping": ({"blender": 5}, ["blender", "a mapping"]),
    "nested bool an int": (
        {"text_denoiser": {"summary_head": 1}},
        ["text_denoiser.summary_head", "true or false"],
    ),
    "network size negative": (
        {"text_denoiser": {"latent_dim": -4}},
        ["latent_dim", "from 1 to 8192", "-4"],
    ),
    "network size huge": ({"blender": {"ff_dim": 10**9}}, ["ff_dim", "from 1 to 65536"]),
    "no layers": ({"body_denoiser": {"num_layers": 0}}, ["num_layers", "from 1 to 64"]),
    "dropout above one": ({"blender": {"dropout": 2.0}}, ["dropout", "[0, 1)"]),
    "joint limit a word": ({"joint_limits": ["a"] * 30}, ["joint_limits"]),
    "text encoder unknown": ({"text_encoder": {"name": "gpt"}}, ["text_encoder.name", "'gpt'"]),
    "text encoder nameless": ({"text_encoder": {}}, ["text_encoder.name", "None"]),
}


def _tampered(folder, tmp_path, change_config=None):
    copy = tmp_path / "model"
    shutil.copytree(folder, copy)
    if change_config is not None:
        path = copy / "config.json"
        document = json.loads(path.read_text())
        change_config(document["config"])
        path.write_text(json.dumps(document))
    return copy


def _generate(model, tmp_path):
    out = tmp_path / "out" / "o.npz"
    out.parent.mkdir()
    code = main(["generate", "--text", "wave", "--frames", "20", "--steps", "2", "--quiet",
                 "--checkpoint", str(model), "--out", str(out)])  # fmt: skip
    return code, out


@pytest.mark.parametrize("case", sorted(CONFIG_CASES))
def test_bad_config_values_are_one_line_naming_file_and_key(
    tiny_model_folder, tmp_path, capsys, assert_refused, case
):
    change, names = CONFIG_CASES[case]
    model = _tampered(tiny_model_folder, tmp_path, lambda config: config.update(change))
    code, out = _generate(model, tmp_path)
    assert_refused(code, capsys.readouterr().err, str(model / "config.json"), *names)
    assert list(out.parent.iterdir()) == []


def test_config_nested_too_deeply_is_refused(tiny_model_folder, tmp_path, capsys, assert_refused):
    model = _tampered(tiny_model_folder, tmp_path)
    path = model / "config.json"
    document = json.loads(path.read_text())
    text = json.dumps(document).replace(
        '"name": "tiny-clip"', f'"name": "tiny-clip", "x": {_deep(10**5)}'
    )
    path.write_text(text)
    code, out = _generate(model, tmp_path)
    assert_refused(code, capsys.readouterr().err, str(path), "nested too deeply")
    assert list(out.parent.iterdir()) == []
    # A free-form value just past the bound is refused by the loader itself.
    document["config"]["text_encoder"]["x"] = json.loads(_deep(MAX_NESTING + 1))
    path.write_text(json.dumps(document))
    with pytest.raises(CheckpointError, match=f"text_encoder .*more than {MAX_NESTING} levels"):
        load_model_folder(model)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_text_encoder_on_cuda_without_cuda_is_a_clear_message(
    tiny_model_folder, tmp_path, capsys, assert_refused
):
    model = _tampered(
        tiny_model_folder, tmp_path, lambda config: config["text_encoder"].update(device="cuda")
    )
    code, _ = _generate(model, tmp_path)
    assert_refused(code, capsys.readouterr().err, "text_encoder.device", "no CUDA device")


@pytest.mark.parametrize(
    ("file", "tensor", "value", "names"),
    [
        ("stats_hands_global.safetensors", "shift", float("nan"), ["'shift'", "NaN"]),
        ("stats_body.safetensors", "scale", 0.0, ["'scale'", "above 0"]),
        ("stats_hands_local.safetensors", "scale", float("inf"), ["'scale'", "infinite"]),
        ("blender.safetensors", None, float("nan"), ["NaN or infinite"]),
        ("text_denoiser.safetensors", None, float("inf"), ["NaN or infinite"]),
    ],
)
def test_non_finite_contents_are_refused_naming_file_and_tensor(
    tiny_model_folder, tmp_path, capsys, assert_refused, file, tensor, value, names
):
    model = _tampered(tiny_model_folder, tmp_path)
    path = model / file
    tensors = load_file(str(path))
    name = tensor or next(key for key, t in tensors.items() if t.is_floating_point())
    tensors[name] = tensors[name].clone()
    tensors[name].view(-1)[0] = value
    with safe_open(str(path), framework="pt") as handle:
        metadata = handle.metadata()
    save_file(tensors, str(path), metadata=metadata)
    code, out = _generate(model, tmp_path)
    assert_refused(code, capsys.readouterr().err, str(path), repr(name), *names)
    assert list(out.parent.iterdir()) == []


def test_generation_result_with_non_finite_hands_writes_nothing(tmp_path):
    import numpy as np

    from both2hands.motion.demo import demo_motion
    from both2hands.pipeline import GenerationResult

    good, bad = demo_motion(10), demo_motion(10)
    bad.hand_pose[3, 4, 1] = np.nan
    result = GenerationResult(
        hand_pose=np.zeros(1), hands_global=torch.zeros(1), motions=[good, bad]
    )
    with pytest.raises(ValueError, match="sample 1 are not finite"):
        result.save(tmp_path / "o.npz")
    assert list(tmp_path.iterdir()) == []
