"""Text-to-motion metrics against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from both2hands.evaluation import (
    GaussianStats,
    compact_pairs,
    diversity,
    frechet_distance,
    mean_ci95,
    multimodal_distance,
    multimodality,
    multimodality_of_pairs,
    multimodality_pairs,
    r_precision,
)


def test_fid_of_identical_sets_is_zero() -> None:
    features = np.random.default_rng(0).normal(size=(500, 6))
    assert frechet_distance(features, features) == pytest.approx(0.0, abs=1e-9)
    assert frechet_distance(torch.from_numpy(features), features) == pytest.approx(0.0, abs=1e-9)


def test_fid_of_a_shifted_set_is_the_squared_shift() -> None:
    features = np.random.default_rng(1).normal(size=(300, 4)) @ np.diag([1.0, 2.0, 0.5, 3.0])
    shift = np.array([1.0, -2.0, 0.5, 0.0])
    assert frechet_distance(features, features + shift) == pytest.approx(5.25, rel=1e-9)


def test_fid_of_diagonal_gaussians_matches_the_closed_form() -> None:
    first = GaussianStats(np.zeros(3), np.diag([1.0, 4.0, 9.0]))
    second = GaussianStats(np.array([3.0, 0.0, 4.0]), np.diag([4.0, 4.0, 1.0]))
    # ||Δμ||² = 25; trace term Σ (σ₁ − σ₂)² = (1−2)² + 0 + (3−1)² = 5.
    assert frechet_distance(first, second) == pytest.approx(30.0, rel=1e-12)


def test_fid_trace_term_of_non_commuting_covariances() -> None:
    first = GaussianStats(np.zeros(2), np.array([[2.0, 1.0], [1.0, 2.0]]))
    second = GaussianStats(np.zeros(2), np.array([[3.0, 0.0], [0.0, 1.0]]))
    product = first.covariance @ second.covariance
    # 2 × 2: Tr √(Σ₁Σ₂) = √(tr(Σ₁Σ₂) + 2 √det(Σ₁Σ₂)).
    trace_sqrt = np.sqrt(np.trace(product) + 2 * np.sqrt(np.linalg.det(product)))
    expected = 4.0 + 4.0 - 2 * trace_sqrt
    assert frechet_distance(first, second) == pytest.approx(expected, rel=1e-12)


def test_r_precision_of_a_perfect_encoder_is_one() -> None:
    features = np.random.default_rng(2).normal(size=(96, 8))
    scores = r_precision(features, features, np.random.default_rng(0), batch_size=32)
    np.testing.assert_allclose(scores, [1.0, 1.0, 1.0])


def test_r_precision_counts_ranks_by_euclidean_distance() -> None:
    texts = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    # Text 0's own motion is 2nd nearest, text 1's is 3rd, text 2's is nearest.
    motions = np.array([[1.5, 0.0], [0.0, 0.0], [19.0, 0.0]])
    scores = r_precision(texts, motions, np.random.default_rng(0), batch_size=3, top_k=3)
    np.testing.assert_allclose(scores, [1 / 3, 2 / 3, 1.0])


def test_r_precision_shares_a_tied_rank_at_random() -> None:
    texts = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    # Every motion the same, up to float rounding: each text's own motion is tied with all four,
    # so it is in the top k with probability k / 4, whatever the rounding.
    same = np.full((4, 2), 3.0) + np.array([[0.0], [1e-12], [-1e-12], [2e-12]])
    scores = r_precision(texts, same, np.random.default_rng(0), batch_size=4, top_k=3)
    np.testing.assert_allclose(scores, [1 / 4, 2 / 4, 3 / 4])
    # Text 0: its own motion (distance 1) is tied with motion 2 and behind motion 1 (nearer).
    # Text 1: its own motion (10.5) is behind motions 0 (9) and 2 (10.05); text 2's own (20.02)
    # is behind motions 0 (19) and 3 (20); text 3's own motion is nearest.
    texts = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [40.0, 0.0]])
    motions = np.array([[1.0, 0.0], [-0.5, 0.0], [0.0, 1.0], [40.0, 0.0]])
    scores = r_precision(texts, motions, np.random.default_rng(0), batch_size=4, top_k=3)
    # top-1: 0 + 0 + 0 + 1; top-2: 1/2 + 0 + 0 + 1; top-3: 1 + 1 + 1 + 1.
    np.testing.assert_allclose(scores, [1 / 4, 1.5 / 4, 4 / 4])


def test_r_precision_of_unrelated_features_is_at_chance() -> None:
    rng = np.random.default_rng(3)
    texts, motions = rng.normal(size=(32 * 300, 4)), rng.normal(size=(32 * 300, 4))
    scores = r_precision(texts, motions, rng, batch_size=32)
    np.testing.assert_allclose(scores, [1 / 32, 2 / 32, 3 / 32], atol=0.01)


def test_r_precision_drops_the_incomplete_batch_and_needs_one_full_batch() -> None:
    features = np.eye(40)
    assert r_precision(features, features, np.random.default_rng(0))[0] == 1.0
    with pytest.raises(ValueError, match="at least batch_size=32"):
        r_precision(features[:31], features[:31], np.random.default_rng(0))


def test_multimodal_distance_is_the_mean_paired_distance() -> None:
    texts = np.array([[0.0, 0.0], [1.0, 1.0]])
    motions = np.array([[3.0, 4.0], [1.0, 2.0]])
    assert multimodal_distance(texts, motions) == pytest.approx(3.0)


def test_diversity_of_two_points_is_their_distance() -> None:
    features = np.array([[0.0, 0.0], [6.0, 8.0]])
    assert diversity(features, np.random.default_rng(0), num_pairs=300) == pytest.approx(10.0)


def test_multimodality_averages_within_condition_distances() -> None:
    features = np.array([[[0.0], [2.0]], [[5.0], [9.0]]])  # (conditions, samples, dim)
    assert multimodality(features, np.random.default_rng(0), num_pairs=10) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="samples >= 2"):
        multimodality(features[:, :1], np.random.default_rng(0))


def test_multimodality_pairs_are_distinct_in_range_and_reproducible() -> None:
    pairs = multimodality_pairs(50, 30, np.random.default_rng(3), num_pairs=10)
    assert pairs.shape == (50, 10, 2)
    assert pairs.min() >= 0 and pairs.max() < 30
    assert (pairs[..., 0] != pairs[..., 1]).all()
    again = multimodality_pairs(50, 30, np.random.default_rng(3), num_pairs=10)
    np.testing.assert_array_equal(pairs, again)
    with pytest.raises(ValueError, match="at least 2 samples"):
        multimodality_pairs(5, 1, np.random.default_rng(0))


def test_multimodality_of_pairs_takes_ragged_conditions() -> None:
    features = [np.array([[0.0, 0.0], [3.0, 4.0]]), np.array([[1.0], [1.0], [7.0]])]
    pairs = np.array([[[0, 1], [1, 0]], [[0, 2], [1, 2]]])
    # condition 0: 5, 5; condition 1: 6, 6
    assert multimodality_of_pairs(features, pairs) == pytest.approx(5.5)
    with pytest.raises(ValueError, match="pairs must be"):
        multimodality_of_pairs(features, pairs[:1])


def test_compact_pairs_need_only_the_samples_they_read() -> None:
    rng = np.random.default_rng(0)
    features = rng.normal(size=(100, 30, 8))
    pairs = multimodality_pairs(100, 30, np.random.default_rng(1), num_pairs=10)
    used, local = compact_pairs(pairs)
    compact = [condition[slots] for condition, slots in zip(features, used, strict=True)]
    assert multimodality_of_pairs(compact, local) == multimodality_of_pairs(features, pairs)
    assert multimodality(features, np.random.default_rng(1), num_pairs=10) == (
        multimodality_of_pairs(features, pairs)
    )
    # 10 pairs read at most 20 of the 30 samples, about 15 on average.
    counts = np.array([len(slots) for slots in used])
    assert counts.max() <= 20 and 13 < counts.mean() < 17


def test_mean_ci95_is_the_student_t_half_width_over_replications() -> None:
    # s = 1 over three values; two degrees of freedom: t = 0.95 / sqrt(2 * 0.975 * 0.025).
    mean, ci95 = mean_ci95([1.0, 2.0, 3.0])
    t_two = 0.95 / np.sqrt(2 * 0.975 * 0.025)
    assert mean == 2.0 and ci95 == pytest.approx(t_two / np.sqrt(3), rel=1e-10)
    assert ci95 == pytest.approx(2.484138, abs=1e-6)
    assert mean_ci95([4.0]) == (4.0, None)
    # Three equal values: numpy's mean of [0.1] * 3 is not 0.1, so the spread would not be 0.
    assert np.mean([0.1] * 3) != 0.1
    assert mean_ci95([0.1] * 3) == (0.1, 0.0)
