"""scripts/profile_protocol.py with a tiny model: one replication, profiled."""

from __future__ import annotations


def _profile(load_script, capsys, tiny_model, tiny_dataset, tiny_evaluator, *extra: str) -> str:
    """Return what the script prints for 32 tiny clips, 2 sampler steps, with ``extra``."""
    load_script("profile_protocol").main(
        [
            "--checkpoint", str(tiny_model), "--data", str(tiny_dataset),
            "--evaluator", str(tiny_evaluator), "--max-clips", "32", "--num-steps", "2", *extra,
        ]
    )  # fmt: skip
    return capsys.readouterr().out


def test_profile_prints_the_table_timings_and_the_profile(
    tiny_model, tiny_dataset, tiny_evaluator, capsys, load_script
) -> None:
    out = _profile(load_script, capsys, tiny_model, tiny_dataset, tiny_evaluator, "--top", "5")
    assert "test: 32 clips, 1 replications, sampler dpm-2" in out
    assert out.count("seconds: ") == 1 and "replication " in out
    # cProfile's listing, sorted by cumulative time: the protocol call itself comes first.
    assert "Ordered by: cumulative time" in out and "run_protocol" in out


def test_profile_takes_the_size_of_multimodality(
    tiny_model, tiny_dataset, tiny_evaluator, capsys, load_script
) -> None:
    # Every function listed: at this size MultiModality's share of the time, and so its rank,
    # depends on the machine's load (60 lines missed it once).
    extra = ["--top", "5000", "--multimodality", "--mm-conditions", "3", "--mm-samples", "4"]
    out = _profile(load_script, capsys, tiny_model, tiny_dataset, tiny_evaluator, *extra)
    assert "MultiModality in 1 of 1 replications (3 conditions × 4 samples)" in out
    assert "_multimodality" in out  # the profile names where MultiModality's time went
