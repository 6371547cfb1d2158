"""A smoke test of scripts/bench_batch.py at a tiny size (tiny model, four short bodies)."""

from __future__ import annotations

import re

import numpy as np

NUMBER = r"[0-9]+(?:\.[0-9]+)?"


def test_bench_batch_prints_the_rates_and_checks_the_outputs(
    load_script, tiny_model_folder, tmp_path, capsys
) -> None:
    bench = load_script("bench_batch")
    argv = ["--files", "4", "--min-frames", "10", "--max-frames", "30", "--processes", "1"]
    argv += ["--baseline-files", "1", "--threads", "1", "--files-per-batch", "2"]
    bench.main([*argv, "--checkpoint", str(tiny_model_folder), "--workdir", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    header = re.fullmatch(
        r"files=4 frames=(\d+) lengths=(\d+)\.\.(\d+) threads_per_process=1 files_per_batch=2",
        lines[0],
    )
    lengths = {p.name: len(np.load(p)["poses"]) for p in (tmp_path / "bodies").glob("*.npz")}
    assert int(header[1]) == sum(lengths.values()) and len(lengths) == 4
    assert (int(header[2]), int(header[3])) == (min(lengths.values()), max(lengths.values()))
    assert all(10 <= n <= 30 for n in lengths.values())
    assert re.fullmatch(
        rf"per-file generate: 1 files, {NUMBER} s/file, {NUMBER} frames/s", lines[1]
    )
    assert re.fullmatch(
        rf"batch, 1 process\(es\): {NUMBER} s, {NUMBER} frames/s, {NUMBER}x per-file", lines[2]
    )
    assert lines[3] == "batch outputs identical across process counts: yes"
    summary = re.fullmatch(
        rf"batch_fps_1=({NUMBER}) per_file_fps=({NUMBER}) speedup_1=({NUMBER})", lines[4]
    )
    batch, per_file, speedup = (float(summary[i]) for i in (1, 2, 3))
    assert batch > 0 and per_file > 0 and abs(speedup - batch / per_file) < 0.01 * speedup
    assert sorted(p.name for p in (tmp_path / "batch_1").glob("*.npz")) == sorted(lengths)
