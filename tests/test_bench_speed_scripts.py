"""Smoke tests of the speed benchmarks scripts/bench_generate.py and scripts/bench_render.py:
tiny inputs, one run, this checkout standing in for the old one."""

from __future__ import annotations

import json
import re
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
NUMBER = r"[0-9]+(?:\.[0-9]+)?"


def test_bench_generate_times_both_checkouts_and_their_parts(
    load_script, capsys, tiny_model_folder
) -> None:
    load_script("bench_generate").main(
        ["--runs", "1", "--checkpoint", str(tiny_model_folder), "--old", str(REPO_ROOT)]
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("command: both2hands generate --text make a fist --body ")
    assert "--checkpoint" in lines[0]
    for name, line in zip(("new", "old"), lines[2:4], strict=True):
        assert line.startswith(f"{name} ({REPO_ROOT}), median of 1: wall ")
        # The parts the command printed with --verbose, and the start-up before them.
        for part in ("start-up and imports", "load", "encode", "sample", "write"):
            assert re.search(rf"{part} {NUMBER}", line), (part, line)
    floor = re.fullmatch(rf"python -c 'import torch' alone, median of 1: ({NUMBER}) s", lines[4])
    assert floor is not None, lines[4]
    summary = re.fullmatch(
        rf"generate_s=({NUMBER}) old_s=({NUMBER}) speedup=({NUMBER}) import_torch_s=({NUMBER})",
        lines[-1],
    )
    assert summary is not None, lines[-1]
    new, old, ratio, torch_s = (float(value) for value in summary.groups())
    assert new > 0 and old > 0 and abs(ratio - old / new) < 0.01 + 0.01 * ratio
    assert torch_s == float(floor[1]) and 0 < torch_s < new


def test_bench_render_times_the_preview_in_both_checkouts(load_script, capsys, tmp_path) -> None:
    out = tmp_path / "render.json"
    load_script("bench_render").main(
        ["--runs", "1", "--frames", "3", "--formats", "gif", "--old", str(REPO_ROOT)]
        + ["--out", str(out)]
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("motion: demo_motion(3 frames at 30 fps)")
    for name, line in zip(("new", "old"), lines[1:3], strict=True):
        assert re.fullmatch(
            rf"{name} \({re.escape(str(REPO_ROOT))}\), median of 1: gif {NUMBER} s "
            rf"\(cpu {NUMBER} s\)",
            line,
        ), line
    summary = re.fullmatch(rf"gif_s=({NUMBER}) gif_speedup=({NUMBER})", lines[-1])
    assert summary is not None and float(summary[1]) > 0, lines[-1]
    record = json.loads(out.read_text())
    assert record["output"] == lines
    assert record["summary"] == {"gif_s": float(summary[1]), "gif_speedup": float(summary[2])}
