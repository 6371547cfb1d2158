"""scripts/compare_samplers.py with a tiny model: one protocol run per sampler and clip count."""

from __future__ import annotations

import json

from both2hands.evaluation import ProtocolConfig, run_protocol


def test_each_sampler_is_the_protocol_on_its_clips(
    tiny_model, tiny_dataset, tiny_evaluator, tmp_path, capsys, load_script
) -> None:
    out = tmp_path / "samplers.json"
    load_script("compare_samplers").main(
        [
            "--checkpoint", str(tiny_model), "--data", str(tiny_dataset),
            "--split", "test", "--evaluator", str(tiny_evaluator), "--clips", "40", "--replications", "2", "--ddpm-clips", "32",
            "--samplers", "ddpm-3,dpm-2", "--out", str(out),
        ]
    )  # fmt: skip
    entries = json.loads(out.read_text())["samplers"]
    assert [(e["sampler"], e["num_steps"], e["clips"], e["replications"]) for e in entries] == [
        ("ddpm", 3, 32, 1),
        ("dpm", 2, 40, 2),
        ("dpm", 2, 32, 1),  # DPM again on DDPM's clips and replications
    ]
    assert all(entry["seconds_per_replication"] > 0 for entry in entries)
    assert (
        entries[0]["provenance"]["model"]["sha256"] == entries[2]["provenance"]["model"]["sha256"]
    )
    config = ProtocolConfig(
        max_clips=32, replications=1, mm_replications=0, num_steps=2, wrong_text=False
    )
    expected = run_protocol(tiny_model, tiny_dataset, tiny_evaluator, config=config, log=None)
    assert entries[2]["rows"] == json.loads(json.dumps(expected.rows))
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("ddpm-3") and "[DDPM: fewer clips or replications]" in lines[1]
    assert len([line for line in lines if " clips  R@3 " in line]) == 3
    # DPM on DDPM's clips against DDPM: the relative differences, computed from the rows.
    ours, theirs = entries[2]["rows"]["both2hands"], entries[0]["rows"]["both2hands"]
    fid = (ours["fid"]["mean"] - theirs["fid"]["mean"]) / abs(theirs["fid"]["mean"])
    assert entries[2]["relative_to_ddpm"]["fid"] == fid
    assert "relative_to_ddpm" not in entries[1]  # other clips: not comparable
    assert lines[-2].startswith("dpm-2") and f"fid {fid:+.1%}" in lines[-2]
    assert entries[0]["rows"]["wrong_text"]["fid"]["mean"] is None  # not sampled by default


def test_a_split_smaller_than_r_precisions_batch_is_refused_before_sampling(
    tiny_model, tiny_dataset, tiny_evaluator
) -> None:
    import pytest

    config = ProtocolConfig(split="val", replications=1, mm_replications=0, num_steps=2)
    with pytest.raises(ValueError, match=r"split 'val' has \d+ clips; R-precision ranks"):
        run_protocol(tiny_model, tiny_dataset, tiny_evaluator, config=config, log=None)
