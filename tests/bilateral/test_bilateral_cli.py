"""The ``bilateral`` command: predict (AMASS in and out), evaluate, and one-line errors."""

import json

import numpy as np
import pytest

from bilateral.cli import main


def test_predict_writes_hands_and_keeps_every_other_key(
    amass_sample_path, tiny_bilateral_folder, tmp_path, capsys
):
    out = tmp_path / "hands.npz"
    code = main(
        ["predict", "--body", str(amass_sample_path), "--out", str(out),
         "--checkpoint", str(tiny_bilateral_folder), "--seed", "3"]
    )  # fmt: skip
    assert code == 0 and f"wrote {out}" in capsys.readouterr().out
    with np.load(amass_sample_path) as source, np.load(out) as result:
        assert set(result.files) >= set(source.files) - {"mocap_frame_rate"}
        assert result["poses"].shape == source["poses"].shape  # 601 frames at 120 fps
        np.testing.assert_array_equal(result["poses"][:, :66], source["poses"][:, :66])
        assert np.abs(result["poses"][:, 66:] - source["poses"][:, 66:]).max() > 1e-3
        for key in set(source.files) - {"poses", "mocap_framerate", "mocap_frame_rate"}:
            np.testing.assert_array_equal(result[key], source[key])


def test_predict_several_samples_writes_numbered_files(
    amass_sample_path, tiny_bilateral_folder, tmp_path
):
    out = tmp_path / "hands.npz"
    args = ["predict", "--body", str(amass_sample_path), "--out", str(out)]
    assert main([*args, "--checkpoint", str(tiny_bilateral_folder), "--num-samples", "2"]) == 0
    first, second = (np.load(tmp_path / f"hands_{k:03d}.npz")["poses"] for k in (0, 1))
    assert np.abs(first - second).max() > 1e-6
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "hands.txt"], "ending in .npz"),
        (["--num-samples", "0"], "--num-samples must be at least 1"),
        (["--body", "missing.npz"], "missing.npz"),
        (["--checkpoint", "no_such_model"], "no_such_model: a bilateral model folder not found"),
    ],
)
def test_predict_bad_input_is_one_line_and_status_two(
    args, message, amass_sample_path, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    base = {"--body": str(amass_sample_path), "--out": "hands.npz"}
    for flag, value in zip(args[::2], args[1::2], strict=True):
        base[flag] = value
    code = main(["predict", *[item for pair in base.items() for item in pair]])
    error = capsys.readouterr().err
    assert code == 2
    assert error.startswith("bilateral predict: error:") and message in error
    assert error.count("\n") == 1 and "Traceback" not in error
    assert not (tmp_path / "hands.npz").exists()


def test_predict_refuses_a_one_frame_body(tmp_path, capsys):
    from bilateral_helpers import random_motion

    from both2hands.motion import save_amass

    body = tmp_path / "one.npz"
    save_amass(body, random_motion(1))
    assert main(["predict", "--body", str(body), "--out", str(tmp_path / "h.npz")]) == 2
    assert "has 1 frame; need at least 2" in capsys.readouterr().err
    assert not (tmp_path / "h.npz").exists()


def test_evaluate_reports_each_row_with_confidence_intervals(
    bilateral_dataset, tiny_bilateral_folder, tmp_path, capsys
):
    out = tmp_path / "results.json"
    code = main(
        ["evaluate", "--checkpoint", str(tiny_bilateral_folder), "--data", str(bilateral_dataset),
         "--replications", "2", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    results = json.loads(out.read_text())
    rows = results["rows"]
    assert set(rows) == {"real", "mean_pose", "stage_one", "stage_two"} and results["clips"] == 4
    assert (
        rows["mean_pose"]["sample_diversity"]["mean"] == 0 and rows["mean_pose"]["l2"]["mean"] > 0
    )
    assert rows["real"]["l2"]["mean"] == 0 and rows["real"]["mpjre_deg"]["mean"] == 0
    assert rows["real"]["sample_diversity"]["mean"] == 0
    assert rows["stage_one"]["sample_diversity"]["mean"] == 0  # deterministic
    assert rows["stage_two"]["sample_diversity"]["mean"] > 0
    assert rows["stage_one"]["l2"]["ci95"] == pytest.approx(0, abs=1e-9)  # same every time
    assert rows["stage_one"]["fhd"]["mean"] > rows["real"]["fhd"]["mean"]
    assert "stage_two" in capsys.readouterr().out


def test_evaluate_needs_a_dataset_folder(tmp_path, capsys):
    assert main(["evaluate", "--data", str(tmp_path)]) == 2
    assert "no manifest.json" in capsys.readouterr().err


def test_train_with_a_missing_config_is_one_line(tmp_path, capsys):
    assert main(["train", "--config", str(tmp_path / "none.yaml")]) == 2
    assert "config file not found" in capsys.readouterr().err
