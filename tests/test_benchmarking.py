"""Tests of both2hands.benchmarking: the JSON record a speed script writes with --out."""

from __future__ import annotations

import hashlib
import json
import math

import pytest

from both2hands.benchmarking import parse_summary, recorded_run, reference_gflops


def test_summary_line_values_become_numbers_and_nan_becomes_null() -> None:
    assert parse_summary("gif_s=0.842 gif_speedup=1.5 view3d_s=nan name=dpm-20") == {
        "gif_s": 0.842,
        "gif_speedup": 1.5,
        "view3d_s": None,
        "name": "dpm-20",
    }


@pytest.mark.parametrize("line", ["", "median of 5: wall 3.2 s", "speedup=2 and more"])
def test_a_line_that_is_not_name_value_pairs_is_refused(line: str) -> None:
    with pytest.raises(ValueError, match="name=value"):
        parse_summary(line)


def test_record_holds_the_command_output_summary_machine_and_digests(tmp_path, capsys) -> None:
    model = tmp_path / "weights.bin"
    model.write_bytes(b"0123")
    out = tmp_path / "records" / "run.json"
    with recorded_run(out, "bench_example", ["--runs", "2", "--text", "make a fist"], model=model):
        print("first line")
        print("fk_s=0.25 speedup=6.5")
    printed = capsys.readouterr()
    assert printed.out == "first line\nfk_s=0.25 speedup=6.5\n"  # still printed as before
    record = json.loads(out.read_text())
    assert record["script"] == "scripts/bench_example.py"
    assert record["command"] == "python scripts/bench_example.py --runs 2 --text 'make a fist'"
    assert record["output"] == ["first line", "fk_s=0.25 speedup=6.5"]
    assert record["summary"] == {"fk_s": 0.25, "speedup": 6.5}
    assert record["provenance"]["model"]["sha256"] == hashlib.sha256(b"0123").hexdigest()
    machine = record["machine"]
    assert machine["cores"] >= 1 and isinstance(machine["cpu"], str)
    assert len(machine["load_average"]) == 3 and len(machine["load_average_before"]) == 3
    assert record["seconds"] >= 0 and not math.isnan(record["seconds"])
    assert 0 < machine["reference_gflops"] < math.inf


def test_nothing_is_written_when_the_benchmark_fails_or_prints_no_summary(tmp_path) -> None:
    out = tmp_path / "run.json"
    with pytest.raises(RuntimeError), recorded_run(out, "bench_example", []):
        print("a=1")
        raise RuntimeError("failed half-way")
    assert not out.exists()
    with pytest.raises(ValueError, match="name=value"), recorded_run(out, "bench_example", []):
        print("no summary here")
    assert not out.exists()


def test_without_out_nothing_is_captured_or_written(tmp_path, capsys) -> None:
    with recorded_run(None, "bench_example", []):
        print("plain")
    assert capsys.readouterr().out == "plain\n"
    assert list(tmp_path.iterdir()) == []


def test_yardstick_leaves_the_thread_count_as_it_was() -> None:
    import torch

    threads = torch.get_num_threads()
    assert reference_gflops(size=64, repeats=3) > 0
    assert torch.get_num_threads() == threads
