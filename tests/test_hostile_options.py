"""Hostile command-line options: one line naming the flag, exit 2, nothing written.

The corpus is built here: non-finite and absurd numbers, seeds past 64 bits, zero and negative
counts, lengths and sample counts past the documented limits, text that is not UTF-8 or too long.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from both2hands.cli import main as both2hands_main
from both2hands.cli.limits import MAX_FRAMES
from both2hands.config import MAX_GUIDANCE

GENERATE = [
    (["--guidance", "inf"], "--guidance"),
    (["--guidance", "nan"], "--guidance"),
    (["--guidance", "1e30"], "--guidance"),
    (["--guidance", "0"], "--guidance"),
    (["--guidance", str(MAX_GUIDANCE * 2)], "--guidance"),
    (["--seed", str(2**64)], "--seed"),
    (["--seed", "-1"], "--seed"),
    (["--frames", "-1"], "--frames"),
    (["--frames", "0"], "--frames"),
    (["--frames", str(MAX_FRAMES + 1)], "--frames"),
    (["--num-samples", "100000"], "--num-samples"),
    (["--num-samples", "0"], "--num-samples"),
    (["--steps", "0"], "--steps"),
    (["--steps", "-5"], "--steps"),
    (["--timing-temperature", "-1"], "--timing-temperature"),
    (["--timing-temperature", "nan"], "--timing-temperature"),
    (["--timing-temperature", "1e30"], "--timing-temperature"),
    (["--when", "right=2"], "--when"),
    (["--when", "right=nan"], "--when"),
    (["--when", "thumb=0.5"], "--when"),
]


def _generate(tiny_model_folder, out, *extra):
    return both2hands_main(
        ["generate", "--out", str(out), "--checkpoint", str(tiny_model_folder), "--quiet", *extra]
    )


@pytest.mark.parametrize(("extra", "flag"), GENERATE)
def test_generate_refuses_bad_numbers(
    tiny_model_folder, tmp_path, capsys, assert_refused, extra, flag
):
    code = _generate(tiny_model_folder, tmp_path / "o.npz", "--text", "wave", *extra)
    line = assert_refused(code, capsys.readouterr().err, "both2hands generate: error:", flag)
    assert extra[1] in line or extra[1].replace("e30", "e+30") in line
    assert list(tmp_path.iterdir()) == []


def test_generate_refuses_text_that_is_not_utf8(
    tiny_model_folder, tmp_path, capsys, assert_refused
):
    # What Python makes of the argv bytes b"wave \xff" (PEP 383 surrogate escapes).
    text = b"wave \xff".decode("utf-8", "surrogateescape")
    code = _generate(tiny_model_folder, tmp_path / "o.npz", "--text", text)
    line = assert_refused(code, capsys.readouterr().err, "--text", "UTF-8")
    assert "character 5" in line
    assert list(tmp_path.iterdir()) == []


def test_generate_names_text_when_it_is_too_long(
    tiny_model_folder, tmp_path, capsys, assert_refused
):
    code = _generate(tiny_model_folder, tmp_path / "o.npz", "--text", "word " * 100)
    line = assert_refused(code, capsys.readouterr().err, "--text is", "tokens long", "at most")
    assert "text 0" not in line and "truncate=True" not in line
    assert list(tmp_path.iterdir()) == []


def test_a_valid_extreme_request_writes_finite_hands(tiny_model_folder, tmp_path):
    import numpy as np

    out = tmp_path / "o.npz"
    assert _generate(tiny_model_folder, out, "--text", "wave", "--guidance", "100", "--frames",
                     "20", "--steps", "2", "--seed", str(2**63 - 1)) == 0  # fmt: skip
    assert np.isfinite(np.load(out)["poses"]).all()


@pytest.mark.parametrize(
    ("extra", "flag"),
    [
        (["--max-clips", "0"], "--max-clips"),
        (["--max-clips", "31"], "--max-clips"),  # fewer than R-precision's 32
        (["--num-steps", "0"], "--num-steps"),
        (["--guidance", "nan"], "--guidance"),
        (["--timing-temperature", "inf"], "--timing-temperature"),
        (["--replications", "0"], "--replications"),
        (["--mm-replications", "-1"], "--mm-replications"),
        (["--seed", str(2**64)], "--seed"),
    ],
)
def test_evaluate_refuses_bad_numbers_before_any_work(
    tmp_path, capsys, assert_refused, extra, flag
):
    out = tmp_path / "results.json"
    code = both2hands_main(
        ["evaluate", "--data", str(tmp_path / "none"), "--out", str(out), *extra]
    )
    assert_refused(code, capsys.readouterr().err, "both2hands evaluate: error:", flag)
    assert list(tmp_path.iterdir()) == []


def test_train_refuses_stop_after_zero_before_reading_the_recipe(tmp_path, capsys, assert_refused):
    code = both2hands_main(["train", "--config", str(tmp_path / "x.yaml"), "--stop-after", "0"])
    assert_refused(code, capsys.readouterr().err, "--stop-after")


def test_quiet_generate_with_the_default_model_prints_one_line(tmp_path):
    """The real default model and text encoder: nothing but the error reaches stderr (no
    "Loading weights" progress lines)."""
    out = tmp_path / "o.npz"
    command = [sys.executable, "-m", "both2hands", "generate", "--text", "wave " * 300,
               "--frames", "20", "--steps", "1", "--out", str(out), "--quiet"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [done.stderr.strip()], done.stderr
    assert done.stderr.startswith("both2hands generate: error: --text is")
    assert not out.exists()


def test_generate_refuses_a_timing_temperature_for_a_model_without_timing_bins(
    tiny_model_folder, tmp_path, capsys, assert_refused
):
    code = _generate(tiny_model_folder, tmp_path / "o.npz", "--text", "wave",
                     "--timing-temperature", "1")  # fmt: skip
    assert_refused(code, capsys.readouterr().err, "--timing-temperature", "timing_bins is 0")
    assert list(tmp_path.iterdir()) == []


def test_generate_refuses_when_for_a_model_without_timing_bins(
    tiny_model_folder, tmp_path, capsys, assert_refused
):
    code = _generate(tiny_model_folder, tmp_path / "o.npz", "--text", "wave", "--when", "left=0.5")
    assert_refused(code, capsys.readouterr().err, "--when", "timing_bins is 0")
    assert list(tmp_path.iterdir()) == []
