"""The command line: generate end to end with a tiny model, and one-line errors (exit 2)."""

import subprocess
import sys

import numpy as np
import pytest

from both2hands.cli import main
from both2hands.motion import load_amass, load_bvh, save_amass


@pytest.fixture
def body_file(tmp_path, amass_sample_path):
    motion = load_amass(amass_sample_path).slice(0, 120)
    path = tmp_path / "seq.npz"
    save_amass(path, motion)
    return path


def test_generate_writes_npz_bvh_and_preview(tiny_model_folder, body_file, tmp_path, capsys):
    out = tmp_path / "hands.npz"
    code = main(
        [
            "generate", "--text", "make a fist", "--body", str(body_file), "--out", str(out),
            "--checkpoint", str(tiny_model_folder), "--sampler", "ddim", "--steps", "2", "--quiet",
            "--bvh", str(tmp_path / "hands.bvh"), "--render", str(tmp_path / "hands.png"), "--verbose",
        ]
    )  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "timings: load" in printed and "sample" in printed
    original, generated = np.load(body_file), np.load(out)
    assert set(generated.files) == set(original.files)
    np.testing.assert_array_equal(generated["poses"][:, :66], original["poses"][:, :66])
    np.testing.assert_array_equal(generated["marker_data"], original["marker_data"])
    assert not np.allclose(generated["poses"][:, 66:], original["poses"][:, 66:])
    assert load_bvh(tmp_path / "hands.bvh").rotations.shape[0] == 120
    assert (tmp_path / "hands.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_generate_samples_and_text_only(tiny_model_folder, tmp_path):
    out = tmp_path / "many.npz"
    args = ["generate", "--text", "wave", "--out", str(out), "--checkpoint", str(tiny_model_folder)]
    assert main([*args, "--num-samples", "2", "--frames", "20", "--steps", "2", "--quiet"]) == 0
    assert (
        main([*args, "--frames", "20", "--steps", "2", "--precision", "bfloat16", "--quiet"]) == 0
    )
    assert sorted(p.name for p in tmp_path.glob("many_*.npz")) == ["many_000.npz", "many_001.npz"]
    assert np.load(tmp_path / "many_000.npz")["poses"].shape == (20, 156)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--text", "  "], "--text is empty"),
        ([], "give --text, --body or both"),
        (["--text", "fist", "--body", "missing.npz"], "missing.npz"),
        (["--text", "fist", "--render", "x.jpg"], "--render x.jpg"),
        (["--text", "fist", "--body-branch", "other"], "--body-branch other"),
        (["--text", "word " * 100], "token"),
        (["--text", "fist", "--precision", "float16"], "--precision"),
    ],
)
def test_generate_bad_input_is_one_line_exit_2(
    tiny_model_folder, tmp_path, capsys, extra, message, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    code = main(
        [
            "generate",
            "--out",
            str(tmp_path / "o.npz"),
            "--checkpoint",
            str(tiny_model_folder),
            "--quiet",
            *extra,
        ]
    )
    error = capsys.readouterr().err
    assert code == 2
    assert message in error and error.count("\n") == 1 and "Traceback" not in error
    assert not list(tmp_path.glob("o*.npz"))


def test_generate_malformed_body_file(tiny_model_folder, tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(bad, poses=np.zeros((10, 150)), trans=np.zeros((10, 3)), mocap_framerate=30.0)
    code = main(
        [
            "generate",
            "--text",
            "fist",
            "--body",
            str(bad),
            "--out",
            str(tmp_path / "o.npz"),
            "--checkpoint",
            str(tiny_model_folder),
        ]
    )
    error = capsys.readouterr().err
    assert code == 2 and "poses" in error and "156" in error
    assert not (tmp_path / "o.npz").exists()


def test_generate_missing_checkpoint(tmp_path, capsys):
    code = main(
        [
            "generate",
            "--text",
            "fist",
            "--out",
            str(tmp_path / "o.npz"),
            "--checkpoint",
            str(tmp_path / "none"),
        ]
    )
    assert code == 2 and "model folder not found" in capsys.readouterr().err


def test_train_with_unknown_key(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("stage1_steps: 1\nmodle: {}\n")
    assert main(["train", "--config", str(recipe)]) == 2
    assert "unknown key 'modle'" in capsys.readouterr().err


def test_evaluate_with_missing_folders_is_one_line_exit_2(tmp_path, capsys):
    code = main(
        ["evaluate", "--checkpoint", str(tmp_path / "none"), "--data", str(tmp_path / "nodata")]
    )
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "Traceback" not in error


@pytest.mark.parametrize("render", [None, "preview.gif"])
def test_generate_imports_matplotlib_only_for_a_preview(tmp_path, render):
    # A fresh interpreter: another test may have imported matplotlib into this one. The run stops
    # at the argument checks (--num-samples 0), after the --render check.
    argv = ["generate", "--text", "a fist", "--out", str(tmp_path / "o.npz"), "--num-samples", "0"]
    if render is not None:
        argv += ["--render", str(tmp_path / render)]
    script = (
        "import sys\nfrom both2hands.cli import main\n"
        f"assert main({argv!r}) == 2\n"
        "print('matplotlib' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == str(render is not None)
