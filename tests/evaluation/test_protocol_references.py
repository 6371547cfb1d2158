"""The protocol's reference rows, its motion-over-time columns and the paired differences of the
paper's claim, at tiny size."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from both2hands.evaluation import METRICS, ROWS, ProtocolConfig, run_protocol
from both2hands.evaluation.generation import GENERATED_ROWS
from both2hands.evaluation.protocol import (
    CLAIM_BASELINES,
    REFERENCE_ROWS,
    _derangement,
    _open,
    _verdict,
)
from both2hands.evaluation.references import restyled_hands, snapped_hands
from both2hands.evaluation.shape_requests import requested_shape_labels
from both2hands.motion.synthetic.store import read_split

CONFIG = ProtocolConfig(
    replications=3, mm_conditions=3, mm_samples=2, mm_pairs=2, num_steps=2, fhd_window=16
)
TIME_METRICS = ("jerk_ratio", "angular_acceleration_deg", "speed_wasserstein_deg", "windowed_fhd")


@pytest.fixture(scope="module")
def result(tiny_model, tiny_dataset, tiny_evaluator, tmp_path_factory):
    out = tmp_path_factory.mktemp("protocol_references") / "results.json"
    lines: list[str] = []
    run = run_protocol(
        tiny_model, tiny_dataset, tiny_evaluator, "ddim", out=out, config=CONFIG, log=lines.append
    )
    return run, json.loads(out.read_text()), lines[-1]


def test_every_reference_row_and_time_column_is_there_and_finite(result) -> None:
    run, document, _ = result
    assert ROWS[-len(REFERENCE_ROWS) :] == REFERENCE_ROWS
    assert list(document["rows"]) == list(ROWS)
    for row in ROWS:
        for metric in METRICS:
            entry = run.rows[row][metric]
            if metric == "multimodality" and row not in GENERATED_ROWS:
                assert entry == {"mean": None, "ci95": None}
                continue
            assert math.isfinite(entry["mean"]) and math.isfinite(entry["ci95"]), (row, metric)
    assert document["most_common_shape"] == run.info["most_common_shape"]
    assert document["mm_replications_run"] == 3


def test_the_real_row_is_the_floor_of_the_time_metrics(result) -> None:
    run, _, _ = result
    real = run.rows["real"]
    assert real["jerk_ratio"] == {"mean": 1.0, "ci95": 0.0}
    assert real["speed_wasserstein_deg"] == {"mean": 0.0, "ci95": 0.0}
    assert real["angular_acceleration_deg"]["mean"] > 0
    assert real["windowed_fhd"]["mean"] < run.rows["static_template"]["windowed_fhd"]["mean"]


def test_still_references_do_not_move_and_templates_answer_every_request(result) -> None:
    run, _, _ = result
    for row in ("static_template", "most_common_shape", "mean_pose"):
        assert run.rows[row]["jerk_ratio"]["mean"] == pytest.approx(0.0, abs=1e-6)
        assert run.rows[row]["angular_acceleration_deg"]["mean"] == pytest.approx(0.0, abs=1e-6)
        assert run.rows[row]["speed_wasserstein_deg"]["mean"] > 0
    assert run.rows["static_template"]["gesture_accuracy"] == {"mean": 1.0, "ci95": 0.0}
    assert run.rows["snapped"]["jerk_ratio"]["mean"] > 1  # jumps between templates
    for row in ("static_template", "snapped", "most_common_shape", "mean_pose"):
        assert run.rows[row]["l2"]["ci95"] == 0.0  # the same hands in every replication


def test_snapped_row_scores_the_classifier_labels_of_the_ground_truth(
    tiny_model, tiny_dataset, tiny_evaluator
) -> None:
    context = _open(tiny_model, tiny_dataset, tiny_evaluator, CONFIG)
    split = context.split
    truth = requested_shape_labels([clip.hand_pose for clip in split.clips], split.requests)
    snapped = requested_shape_labels(snapped_hands(split.clips), split.requests)
    np.testing.assert_array_equal(snapped, truth)
    expected = float(np.mean(truth == [r.shape for r in split.requests]))
    assert split.references["snapped"].paired["gesture_accuracy"] == expected


def test_restyled_row_is_the_truths_programs_with_a_fresh_style(
    result, tiny_model, tiny_dataset, tiny_evaluator
) -> None:
    run, _, _ = result
    restyled, real = run.rows["restyled"], run.rows["real"]
    assert restyled["l2"]["ci95"] == 0.0  # built once, the same in every replication
    assert 0 < restyled["l2"]["mean"] < run.rows["mean_pose"]["l2"]["mean"]
    # Same programs: every requested shape is made as the ground truth makes it.
    assert restyled["gesture_accuracy"]["mean"] == pytest.approx(real["gesture_accuracy"]["mean"])
    context = _open(tiny_model, tiny_dataset, tiny_evaluator, CONFIG)
    records = read_split(tiny_dataset, CONFIG.split).records[: len(context.split.clips)]
    hands = restyled_hands(records, context.split.clips[0].fps, seed=CONFIG.seed)
    assert context.split.references["restyled"].paired == context.split.scorer.row(hands).paired


def test_wrong_text_is_generated_for_other_texts(result) -> None:
    run, _, _ = result
    wrong, blended = run.rows["wrong_text"], run.rows["both2hands"]
    assert wrong["mm_dist"]["mean"] != blended["mm_dist"]["mean"]
    assert wrong["multimodality"] == {"mean": None, "ci95": None}
    other = _derangement(50, np.random.default_rng(0))
    assert sorted(other) == list(range(50)) and (other != np.arange(50)).all()
    with pytest.raises(ValueError, match="at least 2 clips"):
        _derangement(1, np.random.default_rng(0))


def test_paired_differences_are_blended_minus_each_branch_per_replication(result) -> None:
    run, document, table = result
    assert list(document["paired_differences"]) == list(CLAIM_BASELINES)
    for baseline in CLAIM_BASELINES:
        differences = document["paired_differences"][baseline]
        assert list(differences) == list(METRICS)
        l2 = differences["l2"]
        # The mean of differences is the difference of the means.
        expected = run.rows["both2hands"]["l2"]["mean"] - run.rows[baseline]["l2"]["mean"]
        assert l2["mean"] == pytest.approx(expected)
        assert l2["verdict"] == _verdict("l2", l2["mean"], l2["ci95"])
        for entry in differences.values():
            if entry["mean"] is not None and abs(entry["mean"]) <= entry["ci95"]:
                assert entry["verdict"] == "within noise"
    assert "BOTH2Hands minus the branch, paired by replication" in table
    assert "Motion over time" in table and "wFHD" in table and "Jerk×" in table


def test_verdicts_say_within_noise_where_the_interval_contains_zero() -> None:
    assert _verdict("fid", -0.2, 0.3) == "within noise"
    assert _verdict("fid", -0.2, 0.1) == "better"
    assert _verdict("r_precision_top3", -0.2, 0.1) == "worse"
    assert _verdict("diversity", 0.2, 0.1) == "higher"
    assert _verdict("fid", -0.2, None) == "one replication"


def test_without_wrong_text_the_row_is_undefined(tiny_model, tiny_dataset, tiny_evaluator) -> None:
    config = ProtocolConfig(replications=1, mm_replications=0, num_steps=2, wrong_text=False)
    run = run_protocol(tiny_model, tiny_dataset, tiny_evaluator, config=config, log=None)
    assert run.rows["wrong_text"]["fid"] == {"mean": None, "ci95": None}
    assert run.rows["static_template"]["fid"]["mean"] is not None
    assert run.differences["text_branch"]["fid"]["verdict"] == "one replication"


def test_default_and_quick_multimodality_replications() -> None:
    assert ProtocolConfig().mm_replications == 5
    assert ProtocolConfig().multimodality_replications == 5
    quick = ProtocolConfig().quick()
    assert quick.multimodality_replications == 1 and quick.replications == 3
    assert ProtocolConfig(replications=2).multimodality_replications == 2
    with pytest.raises(ValueError, match="fhd_window >= 2"):
        ProtocolConfig(fhd_window=1)
