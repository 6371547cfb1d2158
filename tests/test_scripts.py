"""Scripts in scripts/ at a tiny size: each test runs ``main(argv)`` and checks what it prints or
writes, so that a library change that breaks a script breaks here (the scripts with a test of
their own in tests/evaluation are not repeated)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from PIL import Image

from both2hands.evaluation import HandMotionEvaluator
from both2hands.motion import load_motion

NUMBER = r"[-+]?(?:\d+(?:\.\d*)?(?:e[-+]?\d+)?|\bnan\b|\binf\b)"
REPO_ROOT = Path(__file__).resolve().parents[1]


def _numbers(line: str) -> list[float]:
    """Return the numbers of a printed line, with thousands separators removed."""
    return [float(number) for number in re.findall(NUMBER, line.replace(",", ""))]


@pytest.fixture(scope="module")
def tiny_synthetic(tmp_path_factory, tiny_dataset_writer) -> Path:
    """Return a synthetic dataset of 60 short clips, 36 of them in the test split."""
    folder = tmp_path_factory.mktemp("scripts_data") / "synthetic"
    return tiny_dataset_writer(folder, 60, seed=1, max_frames=40, val=0.05, test=0.6, heldout=0.05)


def test_bench_bilateral_prints_both_batches_and_the_summary_line(load_script, capsys) -> None:
    load_script("bench_bilateral").main(["--repeats", "1"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("threads=1 stage-one parameters=")
    inference = {}
    for batch in (1, 16):
        rows = [line for line in lines if line.startswith(f"batch={batch}: stage one")]
        assert len(rows) == 2 and "per-hand path" in rows[0] and "inference path" in rows[1]
        inference[batch] = _numbers(rows[1].split("ms/seq")[0])[-1]
    assert any(line.startswith("shipped model (C = ") for line in lines)
    summary = re.fullmatch(rf"stage1_ms_per_seq=({NUMBER}) pss_ms_per_sample=({NUMBER})", lines[-1])
    stage, pss = float(summary[1]), float(summary[2])
    assert stage == inference[1] and 0 < stage < math.inf and 0 < pss < math.inf


def test_bench_kinematics_matches_smplx_and_prints_the_speedup(
    load_script, capsys, tmp_path
) -> None:
    out = tmp_path / "kinematics.json"
    load_script("bench_kinematics").main(
        ["--batch", "2", "--frames", "3", "--repeats", "1", "--out", str(out)]
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("input: 2 x 3 frames x 52 joints")
    assert lines[1].startswith("both2hands.forward_kinematics: ")
    assert lines[2].startswith("smplx batch_rigid_transform: ")
    difference = _numbers(lines[3])[-1]
    assert lines[3].startswith("max |difference|") and difference < 1e-4
    speedup = float(lines[-1].removeprefix("speedup_vs_smplx="))
    assert 0 < speedup < math.inf
    record = json.loads(out.read_text())
    assert record["summary"] == {"speedup_vs_smplx": speedup} and record["output"] == lines
    assert record["machine"]["torch_threads"] == torch.get_num_threads()


def _write_model_yaml(path: Path, text_denoiser: dict, text_encoder: dict) -> Path:
    tiny = {"latent_dim": 16, "num_layers": 1, "num_heads": 2, "ff_dim": 16}
    model = {
        "body_denoiser": {"body_joints": 22, **tiny},
        "text_denoiser": {"text_dim": 16, **text_denoiser, **tiny},
        "blender": {"residual": "text", **tiny},
        "text_encoder": text_encoder,
        "window": 8,
    }
    path.write_text(yaml.safe_dump({"model": model}))
    return path


def test_bench_sampling_feeds_each_text_denoiser_its_own_input(
    load_script, capsys, tmp_path
) -> None:
    """A sentence-embedding model whose encoder's weights are absent (CLIP) and a word-token
    model like the shipped one (the crash: it was given a sentence embedding)."""
    sentence = _write_model_yaml(tmp_path / "sentence.yaml", {}, {"name": "clip-vit-l-14"})
    tokens = _write_model_yaml(
        tmp_path / "tokens.yaml",
        {"text_tokens": 6, "hand_tokens": True, "frames_per_token": 2, "hand_text_layers": 1},
        {"name": "tiny-clip"},
    )
    load_script("bench_sampling").main(
        ["--paper-steps", "3", "--configs", str(sentence), str(tokens)]
    )
    lines = capsys.readouterr().out.splitlines()
    runs = ", median of 1 run(s) (range):"
    assert (
        lines[1]
        == f"sentence model (d=16, N=1, 8 frames, text (16,) from tiny-clip stand-in){runs}"
    )
    assert lines[5] == f"tokens model (d=16, N=1, 8 frames, text (7, 16) from tiny-clip){runs}"
    for header in (1, 5):
        rows = lines[header + 1 : header + 4]
        labels = [row.split("(")[1].split(",")[0] for row in rows]
        assert labels == ["ddpm-3", "ddim-50", "dpm-20"]
        seconds = [_numbers(row.split(":")[1])[0] for row in rows]
        assert all(0 < s < math.inf for s in seconds) and rows[0].endswith("x1.0 (1.0-1.0)")
    # The last line: the last and the first model's DPM-Solver++ ratios, printed on their rows.
    assert lines[-1] == (
        f"speedup_vs_paper={_ratio(rows[2])} paper_size_speedup={_ratio(lines[4])}"
    )
    assert len(lines) == 10


def _ratio(row: str) -> str:
    """Return the median ratio ``x<median> (<min>-<max>)`` printed at the end of a sampler row."""
    match = re.search(rf"x({NUMBER}) \(({NUMBER})-({NUMBER})\)$", row)
    assert match is not None, row
    median, low, high = (float(value) for value in match.groups())
    assert low <= median <= high
    return match[1]


def test_bench_sampling_fast_path_steps_set_the_last_line(load_script, capsys, tmp_path) -> None:
    """Two runs, the fast path at 2 steps, and the run's record written with --out."""
    sentence = _write_model_yaml(tmp_path / "sentence.yaml", {}, {"name": "clip-vit-l-14"})
    arguments = ["--paper-steps", "3", "--fast-steps", "2", "--configs", str(sentence)]
    arguments += ["--runs", "2", "--out", str(tmp_path / "record.json")]
    load_script("bench_sampling").main(arguments)
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].endswith(", median of 2 run(s) (range):")
    assert lines[5].split("(")[1].split(",")[0] == "dpm-2"  # the fast path's row
    fast = _ratio(lines[5])
    assert lines[-1] == f"speedup_vs_paper={fast} paper_size_speedup={fast}"
    record = json.loads((tmp_path / "record.json").read_text())
    assert record["output"] == lines
    assert record["summary"] == {"speedup_vs_paper": float(fast), "paper_size_speedup": float(fast)}
    assert record["command"].startswith("python scripts/bench_sampling.py --paper-steps 3 ")


def test_bench_synthetic_times_the_dataset_and_prints_its_statistics(load_script, capsys) -> None:
    load_script("bench_synthetic").main(
        ["--clips", "3", "--min-frames", "20", "--max-frames", "30", "--stats"]
    )
    out = capsys.readouterr().out
    first, statistics = out.split("\n", 1)
    assert re.fullmatch(r"wrote 3 clips of 20-30 frames in [0-9.]+ s \(\d+ MiB, \d+ CPUs\)", first)
    statistics = json.loads(statistics)
    assert statistics["clips"]["total"] == 3
    assert 3 * 20 <= statistics["frames"]["total"] <= 3 * 30


def test_bench_text_decoder_agrees_with_torch_on_the_shipped_model(load_script, capsys) -> None:
    load_script("bench_text_decoder").main(["--batch", "2", "--repeats", "1"])
    lines = capsys.readouterr().out.splitlines()
    from both2hands.checkpoint import read_model_config
    from both2hands.pipeline import DEFAULT_MODEL_PATH

    config = read_model_config(DEFAULT_MODEL_PATH)
    # One prefix token, then one token per frame of the window (two hands a two-frame patch).
    tokens, words = config.window + 1, config.text_denoiser.text_tokens + 1
    assert lines[0].endswith(f"batch=2 frames={tokens} words={words}")
    assert [line.split(":")[0] for line in lines[1:]] == ["padded frames", "no padded frames"]
    for line in lines[1:]:
        torch_s, fast_s, ratio, difference = _numbers(line.split(":", 1)[1])
        assert torch_s > 0 and fast_s > 0 and ratio > 0 and difference < 1e-4


def test_make_example_body_writes_the_longest_moving_test_clip(
    load_script, capsys, tiny_synthetic, tmp_path
) -> None:
    script = load_script("make_example_body")
    out = tmp_path / "examples" / "body.npz"
    script.main(["--data", str(tiny_synthetic), "--out", str(out)])
    records = json.loads((tiny_synthetic / "test.json").read_text())
    moving = [r for r in records if r["spec"]["body"]["kind"] in script.MOVING_ARMS]
    body = load_motion(out)
    assert moving and body.num_frames == max(r["frames"] for r in moving)
    assert not np.any(body.hand_pose) and np.isfinite(body.body_pose).all()
    assert capsys.readouterr().out.startswith(f"wrote {out}: {body.num_frames} frames at 30")


def test_make_gallery_renders_one_row_per_prompt(
    load_script, capsys, tiny_model_folder, tmp_path
) -> None:
    script = load_script("make_gallery")
    out = tmp_path / "gallery.png"
    script.main(
        [
            "--checkpoint", str(tiny_model_folder), "--body", str(REPO_ROOT / "examples" / "body.npz"),
            "--out", str(out), "--num-steps", "2",
        ]
    )  # fmt: skip
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    width, height = Image.open(out).size
    # Cells of 3 x 4 inches, a 0.35-inch title over each row and a 0.25-inch footer, at 100 dpi.
    assert (width, height) == (5 * 300, round(len(script.PROMPTS) * 435 + 25))


def test_make_before_after_renders_one_row_per_model(
    load_script, capsys, tiny_model_writer, tmp_path
) -> None:
    before = tiny_model_writer(tmp_path / "before", seed=1)
    after = tiny_model_writer(tmp_path / "after", seed=2)
    out = tmp_path / "strip.png"
    load_script("make_before_after").main(
        [
            "--before", str(before), "--after", str(after), "--out", str(out), "--frames", "3",
            "--body", str(REPO_ROOT / "examples" / "body.npz"), "--num-steps", "2",
        ]
    )  # fmt: skip
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    # Cells of 3 x 4 inches, a 0.35-inch title over each row and a 0.25-inch footer, at 100 dpi.
    assert Image.open(out).size == (3 * 300, 2 * 435 + 25)


def test_train_evaluator_saves_a_loadable_evaluator_and_its_scores(
    load_script, capsys, tiny_synthetic, tmp_path
) -> None:
    out = tmp_path / "evaluator"
    load_script("train_evaluator").main(
        ["--data", str(tiny_synthetic), "--out", str(out), "--steps", "2"]
        + ["--autoencoder-steps", "2"]
    )
    evaluator = HandMotionEvaluator.load(out)
    assert evaluator.info["training"]["steps"] == 2
    assert evaluator.info["training"]["autoencoder_steps"] == 2
    test = evaluator.info["validity"]["test"]
    assert test["clips"] == 36 and 0 <= test["top1"] <= test["top3"] <= 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == f"installed the evaluator in {out}"
    assert any(line.strip().startswith(f"test: top-1 {test['top1']:.3f}") for line in lines)


def _gate_file(path: Path, answers: list[tuple[bool, str, list[str]]]) -> Path:
    """Write a gate JSON of four requests: ``answers[i]`` is (met, shape, sequence) of request i."""
    wanted = [
        (["fist"], "fist"),
        (["spread", "ok"], "ok"),
        (["tap_index"], None),
        (["v_sign"], None),
    ]
    details = [
        {
            "clip": i,
            "hand": "left",
            "program": "hold",
            "wanted": sequence,
            "target": target,
            "rows": {"generated": {"met": met, "shape": shape, "sequence": made}},
        }
        for i, ((sequence, target), (met, shape, made)) in enumerate(
            zip(wanted, answers, strict=True)
        )
    ]
    path.write_text(json.dumps({"splits": {"val": {"details": details}}}))
    return path


def test_compare_gates_pairs_the_requests_and_gives_the_hand_computed_interval(
    load_script, capsys, tmp_path
) -> None:
    baseline = _gate_file(
        tmp_path / "a.json",
        [
            (False, "fist", ["fist"]),
            (False, "flat_palm", []),
            (False, "x", []),
            (True, "x", ["v_sign"]),
        ],
    )
    candidate = _gate_file(
        tmp_path / "b.json",
        [
            (True, "fist", ["fist"]),
            (True, "ok", ["spread", "ok"]),
            (False, "x", []),
            (True, "x", []),
        ],
    )
    out = tmp_path / "cmp.json"
    load_script("compare_gates").main([str(baseline), str(candidate), "--out", str(out)])
    lines = capsys.readouterr().out.splitlines()
    figures = json.loads(out.read_text())["val"]
    # gate: differences 1, 1, 0, 0: mean 0.5, sample sd sqrt(1/3), 1.96 sd / sqrt(4)
    assert figures["gate"]["n"] == 4 and figures["gate"]["difference"] == pytest.approx(0.5)
    assert figures["gate"]["interval"] == pytest.approx(1.959964 * math.sqrt(1 / 3) / 2)
    # shape only: the two requests with a target; both shapes made by the candidate, one before
    assert figures["shape_only"]["n"] == 2
    assert figures["shape_only"]["baseline"] == 0.5 and figures["shape_only"]["candidate"] == 1.0
    assert figures["shape_only"]["interval"] == pytest.approx(
        1.959964 * math.sqrt(0.5) / math.sqrt(2)
    )
    # sequence: made 1, 0, 0, 1 against 1, 1, 0, 0: differences 0, 1, 0, -1
    assert figures["sequence"]["difference"] == pytest.approx(0.0)
    assert figures["sequence"]["interval"] == pytest.approx(1.959964 * math.sqrt(2 / 3) / 2)
    assert "val gate: n=4 0.250 -> 0.750, paired +0.500 ± 0.566 (within noise)" in lines
    assert "val sequence: n=4 0.500 -> 0.500, paired +0.000 ± 0.800 (within noise)" in lines


def test_compare_gates_refuses_files_of_different_requests(load_script, tmp_path) -> None:
    answers = [(True, "fist", ["fist"])] * 4
    baseline = _gate_file(tmp_path / "a.json", answers)
    other = json.loads(baseline.read_text())
    other["splits"]["val"]["details"][0]["clip"] = 99
    candidate = tmp_path / "b.json"
    candidate.write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="split 'val': the two files' requests differ"):
        load_script("compare_gates").main([str(baseline), str(candidate)])
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SystemExit, match=r"bad\.json: not a gate JSON"):
        load_script("compare_gates").main([str(baseline), str(tmp_path / "bad.json")])


def _protocol_file(path: Path, r_at_3: list[float], config: dict | None = None) -> Path:
    """Write a protocol JSON whose blended row scored ``r_at_3`` in its replications."""
    values = [{"both2hands": {"r_precision_top3": v, "fid": 1 - v}} for v in r_at_3]
    document = {
        "rows": {},
        "config": config or {"split": "test", "seed": 0},
        "provenance": {"data": {"sha256": "abc"}},
        "replication_values": values,
    }
    path.write_text(json.dumps(document))
    return path


def test_compare_protocols_pairs_the_replications_with_the_student_interval(
    load_script, capsys, tmp_path
) -> None:
    baseline = _protocol_file(tmp_path / "a.json", [0.70, 0.80, 0.75])
    candidate = _protocol_file(tmp_path / "b.json", [0.76, 0.84, 0.83])
    out = tmp_path / "cmp.json"
    argv = [str(baseline), str(candidate), "--metrics", "r_precision_top3", "fid"]
    load_script("compare_protocols").main([*argv, "--out", str(out)])
    lines = capsys.readouterr().out.splitlines()
    figures = json.loads(out.read_text())
    # differences 0.06, 0.04, 0.08: mean 0.06, sd 0.02, t(2) = 4.303 times 0.02 / sqrt(3)
    top3 = figures["r_precision_top3"]
    assert top3["n"] == 3 and top3["difference"] == pytest.approx(0.06)
    assert top3["baseline"] == pytest.approx(0.75) and top3["candidate"] == pytest.approx(0.81)
    assert top3["interval"] == pytest.approx(4.302653 * 0.02 / math.sqrt(3))
    assert figures["fid"]["difference"] == pytest.approx(-0.06)
    assert "r_precision_top3: n=3 0.750 -> 0.810, paired +0.060 ± 0.050 (higher beyond noise)" in (
        lines
    )
    assert "fid: n=3 0.250 -> 0.190, paired -0.060 ± 0.050 (lower beyond noise)" in lines


def test_compare_protocols_refuses_runs_of_other_settings_or_without_replications(
    load_script, tmp_path
) -> None:
    baseline = _protocol_file(tmp_path / "a.json", [0.7, 0.8])
    other = _protocol_file(tmp_path / "b.json", [0.7, 0.8], {"split": "val", "seed": 0})
    script = load_script("compare_protocols")
    with pytest.raises(SystemExit, match=r"different settings \(split\)"):
        script.main([str(baseline), str(other)])
    old = json.loads(baseline.read_text())
    del old["replication_values"]
    (tmp_path / "old.json").write_text(json.dumps(old))
    with pytest.raises(SystemExit, match=r"old\.json: has no 'replication_values'"):
        script.main([str(baseline), str(tmp_path / "old.json")])
    with pytest.raises(SystemExit, match="row 'text_branch' or metric 'fid' is missing"):
        script.main([str(baseline), str(baseline), "--row", "text_branch", "--metrics", "fid"])


def test_denoiser_noise_levels_prints_each_step_and_the_inputs_hand_computed_error(
    load_script, capsys, tmp_path, tiny_synthetic, tiny_model_writer
) -> None:
    script = load_script("denoiser_noise_levels")
    model = tiny_model_writer(
        tmp_path / "model", text_denoiser={"skip_connection": True, "skip_detail_scale": 0.25}
    )
    out = tmp_path / "levels.json"
    argv = ["--checkpoint", str(model), "--data", str(tiny_synthetic), "--split", "test"]
    script.main([*argv, "--timesteps", "0", "500", "999", "--out", str(out)])
    lines = capsys.readouterr().out.splitlines()
    result = json.loads(out.read_text())
    assert result["clips"] == 36 and lines[0] == "36 clips of test, the first window of each"
    rows = result["rows"]
    assert [row["timestep"] for row in rows] == [0, 500, 999] and rows[2]["input_error"] is None
    # x_t / sqrt(ᾱ) - x0 is sigma_t times standard noise: its mean absolute value sigma sqrt(2/pi)
    for row in rows[:2]:
        sigma = math.sqrt((1 - row["alpha_bar"]) / row["alpha_bar"])
        assert row["input_error"] == pytest.approx(sigma * math.sqrt(2 / math.pi), rel=0.02)
    for line, row in zip(lines[2:5], rows, strict=True):
        assert _numbers(line)[:4] == pytest.approx(
            [row["timestep"], row["alpha_bar"], row["text_error"], row["body_error"]], abs=5e-4
        )
    # An untrained Wiener gate: every s is its start; the body denoiser has no such gate.
    assert result["detail_scales"] == {
        "text": pytest.approx(dict.fromkeys(("min", "q25", "median", "q75", "max"), 0.25))
    }
    assert lines[5].startswith("text denoiser's learned detail deviations s (Wiener gate): min")
    assert len(lines) == 6


def test_check_when_reports_each_told_tenth_against_what_the_hands_did(
    load_script, capsys, tmp_path, tiny_synthetic, tiny_model_writer
) -> None:
    script = load_script("check_when")
    reader = dict(text_tokens=12, hand_tokens=True, frames_per_token=2, hand_text_layers=1)
    model = tiny_model_writer(tmp_path / "model", text_denoiser={**reader, "timing_bins": 10})
    out = tmp_path / "when.json"
    script.main(["--checkpoint", str(model), "--data", str(tiny_synthetic), "--split", "test",
                 "--clips", "12", "--fractions", "0.05", "1.0", "--out", str(out)])  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    report = json.loads(out.read_text())
    assert report["bins"] == 10 and [row["bin"] for row in report["told"].values()] == [0, 9]
    assert report["provenance"]["model"]["path"] == str(model)
    hands = report["own_timing"]["hands"]
    assert hands > 0 and len(report["ground_truth_bins"]) == hands
    assert lines[0].endswith(f"{hands} moving hands of the first 12 clips, seed 0")
    for line, (fraction, row) in zip(lines[3:5], report["told"].items(), strict=True):
        distance = np.abs(np.array(row["measured_bins"]) - row["bin"])
        assert row["mean_distance"] == pytest.approx(distance.mean(), abs=1e-3)
        assert row["within_one"] == pytest.approx((distance <= 1).mean(), abs=1e-3)
        made = np.array(row["made"], dtype=bool)
        assert len(made) == hands and row["made_sequence"] == pytest.approx(made.mean(), abs=1e-3)
        if made.any():
            assert row["within_one_made"] == pytest.approx((distance[made] <= 1).mean(), abs=1e-3)
        else:
            assert row["within_one_made"] is None and line.endswith("| —")
        numbers = [row["mean_distance"], row["within_one"], row["made_sequence"]]
        assert line.startswith(f"when={fraction}") and _numbers(line)[2:5] == pytest.approx(
            numbers, abs=0.01
        )
    # The measure is training's: a hand that changes once, at frame 29 of 40, is in tenth 7.
    pose = np.zeros((40, 30, 3), dtype=np.float32)
    pose[30:, 15:] = 0.5
    assert script.hand_bin(pose, 1, 10) == 7 and script.hand_bin(pose, 0, 10) == 5
