"""``bilateral evaluate``'s table: the paper's columns as before, and beside them the windowed
FHD, the per-frame Diversity and the motion over time."""

import math

import numpy as np
import pytest
import torch

from bilateral.metrics import BILATERAL_METRICS, evaluate_model, format_results
from both2hands.evaluation import HandMotionEvaluator, diversity
from both2hands.motion.synthetic import load_synthetic_split


@pytest.fixture(scope="module")
def results(tiny_bilateral_folder, bilateral_dataset):
    return evaluate_model(tiny_bilateral_folder, bilateral_dataset, replications=2)


def test_every_row_has_every_metric_finite(results):
    assert set(results["rows"]) == {"real", "mean_pose", "stage_one", "stage_two"}
    for row, metrics in results["rows"].items():
        assert list(metrics) == list(BILATERAL_METRICS)
        for name, entry in metrics.items():
            assert math.isfinite(entry["mean"]) and math.isfinite(entry["ci95"]), (row, name)


def test_time_metrics_of_the_real_and_the_still_rows(results):
    real, mean_pose = results["rows"]["real"], results["rows"]["mean_pose"]
    assert real["jerk_ratio"]["mean"] == 1.0 and real["speed_wasserstein_deg"]["mean"] == 0.0
    assert real["angular_acceleration_deg"]["mean"] > 0
    assert mean_pose["jerk_ratio"]["mean"] == pytest.approx(0.0, abs=1e-6)
    assert mean_pose["speed_wasserstein_deg"]["mean"] > 0
    assert mean_pose["frame_diversity"]["mean"] == pytest.approx(0.0, abs=1e-6)
    assert real["frame_diversity"]["mean"] > 0
    assert real["windowed_fhd"]["mean"] < mean_pose["windowed_fhd"]["mean"]
    assert results["rows"]["stage_two"]["frame_diversity"]["mean"] > 0


def test_the_papers_diversity_keeps_its_definition(results, bilateral_dataset):
    # Clip features averaged over frames, 500 pairs drawn first from the replication's stream.
    evaluator = HandMotionEvaluator.load()
    clips = load_synthetic_split(bilateral_dataset, "test")
    means = torch.stack(
        [evaluator.hand_features(f.hands_local).mean(0) for f in evaluator.features(clips)]
    )
    expected = np.mean([diversity(means, np.random.default_rng([0, r]), 500) for r in (0, 1)])
    assert results["rows"]["real"]["diversity"]["mean"] == pytest.approx(expected, rel=1e-9)


def test_the_printed_tables_show_old_and_new_columns(results):
    text = format_results(results)
    assert "Student-t 95 % interval" in text.splitlines()[0]
    assert "32-frame windows" in text
    for name in BILATERAL_METRICS:
        assert name in text
