"""The protocol end to end with a tiny model and evaluator: table, results.json, real-row values,
caches, the command line."""

from __future__ import annotations

import json

import pytest
import torch

from both2hands.cli import main
from both2hands.evaluation import METRICS, ROWS, ProtocolConfig, format_table, run_protocol
from both2hands.evaluation.protocol import _generated_row, _open, _replicate, _score

CONFIG = ProtocolConfig(replications=5, mm_conditions=3, mm_samples=2, mm_pairs=2, num_steps=2)


@pytest.fixture(scope="module")
def result(tiny_model, tiny_dataset, tiny_evaluator, tmp_path_factory):
    out = tmp_path_factory.mktemp("protocol") / "results.json"
    lines: list[str] = []
    run = run_protocol(
        tiny_model,
        tiny_dataset,
        tiny_evaluator,
        "ddim",
        2,
        out=out,
        config=CONFIG,
        log=lines.append,
    )
    return run, json.loads(out.read_text()), lines


def test_results_json_has_every_row_and_metric(result) -> None:
    _, document, _ = result
    assert list(document["rows"]) == list(ROWS)
    for row in ROWS:
        assert list(document["rows"][row]) == list(METRICS)
        for entry in document["rows"][row].values():
            assert set(entry) == {"mean", "ci95"}
    assert document["clips"] == 40
    assert document["reference_splits"] == ["test_heldout_phrasing", "val"]
    assert document["config"]["replications"] == 2
    from both2hands.evaluation.provenance import folder_digest

    traced = document["provenance"]  # what the figures were computed on, by SHA-256
    assert {"model", "data", "evaluator"} <= set(traced)
    assert traced["model"]["sha256"] == folder_digest(document["checkpoint"])
    assert traced["model"]["path"] == document["checkpoint"]
    assert traced["data"]["generator_version"] is not None


def test_real_row_is_exact_against_itself_and_has_no_multimodality(result) -> None:
    run, _, _ = result
    real = run.rows["real"]
    assert real["l2"]["mean"] == 0.0 and real["mpjre_6d_x57"]["mean"] == 0.0
    assert real["mpjre_deg"]["mean"] == pytest.approx(0.0, abs=1e-4)
    assert real["gesture_accuracy"] == {"mean": 1.0, "ci95": 0.0}
    assert real["multimodality"] == {"mean": None, "ci95": None}
    assert real["fid"]["mean"] > 0  # against other clips of the same generator, not itself


def test_generated_rows_are_scored_with_confidence_intervals(result) -> None:
    run, _, _ = result
    for row in ("text_branch", "body_branch", "both2hands"):
        entries = run.rows[row]
        assert entries["l2"]["mean"] > 0 and entries["mpjre_deg"]["mean"] > 0
        assert entries["multimodality"]["mean"] > 0
        assert entries["r_precision_top1"]["ci95"] is not None
        assert 0 <= entries["r_precision_top1"]["mean"] <= entries["r_precision_top3"]["mean"] <= 1


def test_table_is_printed_with_the_paper_rows(result) -> None:
    run, _, lines = result
    assert lines[-1] == format_table(run)
    table = lines[-1].splitlines()
    assert table[0] == "test: 40 clips, 2 replications, sampler ddim-2, guidance 1"
    assert run.config.guidance == 1.0  # the model's, filled in (the call gave none)
    assert table[1].startswith("± is the Student-t 95 % interval over replications; ")
    assert "MultiModality in 2 of 2 replications (3 conditions × 2 samples)" in table[1]
    labels = [line.split("  ")[0].strip() for line in table[3:13]]
    assert labels[:4] == ["Real", "Text branch only", "Body branch only", "BOTH2Hands"]
    assert labels[4:] == [
        "BOTH2Hands, wrong text",
        "Restyled ground truth",
        "Static template",
        "Snapped to templates",
        f"Most common shape ({run.info['most_common_shape']})",
        "Mean pose",
    ]
    assert "replication 2/2 done" in lines[-2]


def test_too_few_clips_for_r_precision_are_refused_before_sampling() -> None:
    with pytest.raises(ValueError, match="max_clips=31: R-precision ranks each text against"):
        ProtocolConfig(max_clips=31)
    assert ProtocolConfig(max_clips=31, r_precision_batch=31).max_clips == 31


def test_quick_mode_shrinks_the_protocol() -> None:
    quick = ProtocolConfig().quick()
    assert (quick.max_clips, quick.replications, quick.mm_replications) == (64, 3, 1)
    assert quick.sampler == "dpm"


@pytest.fixture(scope="module")
def context(tiny_model, tiny_dataset, tiny_evaluator):
    return _open(tiny_model, tiny_dataset, tiny_evaluator, CONFIG)


def test_cached_real_row_scores_as_if_scored_afresh(context) -> None:
    fresh = _generated_row(context, [clip.hand_pose for clip in context.split.clips])
    cached = context.split.real
    assert torch.equal(cached.motion, fresh.motion)
    assert torch.equal(cached.hand_means, fresh.hand_means)
    assert cached.paired == fresh.paired
    texts = context.evaluator.embed_texts([clip.texts["hand"][0] for clip in context.split.clips])
    assert _score(context, cached, texts, [0, 1]) == _score(context, fresh, texts, [0, 1])


def test_a_replication_does_not_depend_on_the_ones_before(
    tiny_model, tiny_dataset, tiny_evaluator
) -> None:
    # Every candidate text is encoded when the protocol opens, so no replication's text
    # embeddings depend on which texts earlier replications happened to draw first.
    alone = _replicate(_open(tiny_model, tiny_dataset, tiny_evaluator, CONFIG), 2, False)
    context = _open(tiny_model, tiny_dataset, tiny_evaluator, CONFIG)
    candidates = {text for clip in context.split.clips for text in clip.texts["hand"]}
    assert candidates <= set(context.evaluator.text_encoder.texts)
    _replicate(context, 0, False)
    assert _replicate(context, 2, False) == alone


def test_results_record_the_time_of_each_replication(result) -> None:
    _, document, _ = result
    assert len(document["replication_seconds"]) == 2
    assert all(seconds >= 0 for seconds in document["replication_seconds"])
    # Each replication's own scores, whose mean is the table's (scripts/compare_protocols.py
    # pairs two runs by them).
    values = document["replication_values"]
    assert len(values) == 2
    for row in ("both2hands", "text_branch", "real"):
        for metric in ("r_precision_top3", "fid"):
            assert document["rows"][row][metric]["mean"] == pytest.approx(
                (values[0][row][metric] + values[1][row][metric]) / 2
            )
    assert 0 <= document["setup_seconds"] <= document["seconds"]
    assert document["threads"] >= 1


def test_cli_passes_the_number_of_sampler_steps(
    tiny_model, tiny_dataset, tiny_evaluator, tmp_path, capsys
) -> None:
    out = tmp_path / "results.json"
    main(
        [
            "evaluate", "--checkpoint", str(tiny_model), "--data", str(tiny_dataset),
            "--evaluator", str(tiny_evaluator), "--sampler", "ddim", "--num-steps", "2",
            "--guidance", "1.5", "--replications", "1", "--mm-replications", "0", "--quick",
            "--out", str(out),
        ]
    )  # fmt: skip
    document = json.loads(out.read_text())
    assert (document["config"]["sampler"], document["config"]["num_steps"]) == ("ddim", 2)
    assert document["config"]["guidance"] == 1.5
    # --mm-replications 0 skips MultiModality, even with --quick.
    assert document["config"]["mm_replications"] == 0
    assert document["rows"]["both2hands"]["multimodality"] == {"mean": None, "ci95": None}
    assert document["rows"]["both2hands"]["fid"]["mean"] is not None
    assert "sampler ddim-2" in capsys.readouterr().out
    bad = ["evaluate", "--checkpoint", str(tiny_model), "--data", str(tiny_dataset)]
    assert main([*bad, "--guidance", "0"]) == 2
    error = capsys.readouterr().err
    assert "--guidance must be a number above 0" in error and error.count("\n") == 1
    with pytest.raises(ValueError, match="precision must be one of"):
        ProtocolConfig(precision="half")
    assert main([*bad, "--mm-replications", "-1"]) == 2
    error = capsys.readouterr().err
    assert "--mm-replications must be at least 0" in error and error.count("\n") == 1
    with pytest.raises(ValueError, match="mm_samples >= 2"):
        ProtocolConfig(mm_samples=1)


def test_cli_sets_the_size_of_multimodality(
    tiny_model, tiny_dataset, tiny_evaluator, tmp_path, capsys
) -> None:
    out = tmp_path / "results.json"
    main(
        [
            "evaluate", "--checkpoint", str(tiny_model), "--data", str(tiny_dataset),
            "--evaluator", str(tiny_evaluator), "--num-steps", "2", "--max-clips", "32",
            "--replications", "1", "--mm-replications", "1", "--mm-conditions", "3",
            "--mm-samples", "2", "--no-wrong-text", "--out", str(out),
        ]
    )  # fmt: skip
    document = json.loads(out.read_text())
    assert (document["config"]["mm_conditions"], document["config"]["mm_samples"]) == (3, 2)
    assert document["rows"]["both2hands"]["multimodality"]["mean"] is not None
    bad = ["evaluate", "--checkpoint", str(tiny_model), "--data", str(tiny_dataset)]
    assert main([*bad, "--mm-samples", "1"]) == 2
    error = capsys.readouterr().err
    assert "--mm-samples must be at least 2" in error and error.count("\n") == 1
    assert main([*bad, "--mm-conditions", "0"]) == 2
    assert "--mm-conditions must be at least 1" in capsys.readouterr().err


def test_an_interrupted_run_resumes_from_its_kept_replications(
    result, tiny_model, tiny_dataset, tiny_evaluator, tmp_path, monkeypatch
) -> None:
    from both2hands.evaluation import protocol

    _, document, _ = result
    out = tmp_path / "results.json"
    real_replicate = protocol._replicate

    def interrupted(context, replication, with_multimodality):
        if replication == 1:
            raise KeyboardInterrupt
        return real_replicate(context, replication, with_multimodality)

    monkeypatch.setattr(protocol, "_replicate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_protocol(tiny_model, tiny_dataset, tiny_evaluator, "ddim", 2, out=out, config=CONFIG)
    kept = tmp_path / "results.json.partial"
    assert [path.name for path in kept.iterdir()] == ["replication-000.json"]
    assert not out.exists()

    monkeypatch.setattr(protocol, "_replicate", real_replicate)
    lines: list[str] = []
    resumed = run_protocol(
        tiny_model, tiny_dataset, tiny_evaluator, "ddim", 2, out=out, config=CONFIG,
        log=lines.append, resume=True,
    )  # fmt: skip
    assert lines[0] == f"replication 1/2 read from {kept}"
    assert lines[1].startswith("replication 2/2 done")
    # The same seeds per replication: the same table as the uninterrupted run's.
    assert json.loads(json.dumps(resumed.rows)) == document["rows"]
    assert resumed.info["resumed_replications"] == [0]
    assert not kept.exists()  # removed once results.json is written
    assert json.loads(out.read_text())["rows"] == document["rows"]


def test_resume_refuses_replications_of_other_settings(
    tiny_model, tiny_dataset, tiny_evaluator, tmp_path, monkeypatch
) -> None:
    from dataclasses import replace

    from both2hands.evaluation import protocol

    out = tmp_path / "results.json"
    config = replace(CONFIG, replications=1, mm_replications=0, wrong_text=False)
    monkeypatch.setattr(protocol._KeptReplications, "remove", lambda self: None)  # keep them
    run_protocol(tiny_model, tiny_dataset, tiny_evaluator, "ddim", out=out, config=config, log=None)
    other = replace(config, num_steps=3)
    with pytest.raises(ValueError, match="replication-000.json: this replication was scored with"):
        run_protocol(
            tiny_model, tiny_dataset, tiny_evaluator, "ddim", out=out, config=other, log=None,
            resume=True,
        )  # fmt: skip
    with pytest.raises(ValueError, match="resume needs out"):
        run_protocol(tiny_model, tiny_dataset, tiny_evaluator, config=config, resume=True)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--resume"], "--resume: give --out"),
        (["--resume", "--gate", "--out", "x.json"], "--resume is the protocol's"),
    ],
)
def test_resume_on_the_command_line_needs_the_protocol_and_out(
    extra, message, tmp_path, capsys
) -> None:
    code = main(["evaluate", "--data", str(tmp_path / "none"), *extra])
    assert code == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


_DISTRIBUTED_PROTOCOL = """
import json, os, sys
from both2hands.evaluation import ProtocolConfig, run_protocol

config = ProtocolConfig(replications=5, mm_conditions=3, mm_samples=2, mm_pairs=2, num_steps=2)
model, data, evaluator, out = sys.argv[1:5]
run = run_protocol(model, data, evaluator, "ddim", 3, out=out, config=config)
# A file per process: two processes' long lines on one pipe can interleave mid-line.
with open(f"{out}.rows{os.environ.get('RANK', '0')}", "w") as rows:
    json.dump(run.rows, rows)
"""


def test_two_processes_share_the_replications_and_give_the_one_process_table(
    tiny_model, tiny_dataset, tiny_evaluator, tmp_path
) -> None:
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "run.py"
    script.write_text(_DISTRIBUTED_PROTOCOL)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    folders = [str(tiny_model), str(tiny_dataset), str(tiny_evaluator)]
    torchrun = Path(sys.executable).with_name("torchrun")
    launchers = {
        "two": [str(torchrun), "--standalone", "--nproc_per_node", "2", str(script)],
        "one": [sys.executable, str(script)],
    }
    printed, written = {}, {}
    for name, command in launchers.items():
        out = tmp_path / f"{name}.json"
        done = subprocess.run(
            [*command, *folders, str(out)], env=env, capture_output=True, text=True, timeout=300
        )
        assert done.returncode == 0, done.stderr[-3000:]
        printed[name] = done.stdout.splitlines()
        written[name] = json.loads(out.read_text())
        assert not (tmp_path / f"{name}.json.partial").exists()
    two = printed["two"]
    # Replications 0 and 2 in process 0, 1 in process 1; the table printed once, by process 0.
    assert two[0] == "2 processes: replication k runs in process k mod 2"
    progress = sorted(line.split(" done")[0] for line in two if " done (" in line)
    assert progress == [
        "[process 0] replication 1/3",
        "[process 0] replication 3/3",
        "[process 1] replication 2/3",
    ]
    assert sum(line.startswith("test: 40 clips, 3 replications") for line in two) == 1
    rows = [json.loads(path.read_text()) for path in sorted(tmp_path.glob("two.json.rows*"))]
    assert len(rows) == 2 and rows[0] == rows[1]  # every process returns the whole table
    assert written["two"]["rows"] == written["one"]["rows"]
    assert written["two"]["processes"] == 2 and written["one"]["processes"] == 1
    assert len(written["two"]["replication_seconds"]) == 3
