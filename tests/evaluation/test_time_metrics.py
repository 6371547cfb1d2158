"""Metrics over time and the statistics of the protocol against hand-computed values: pooled
angular speed and acceleration, the Wasserstein distance, windowed FHD features, Student's t."""

import math

import numpy as np
import pytest

from both2hands.evaluation.metrics import (
    frechet_distance,
    gaussian_stats,
    t_critical,
    wasserstein_1d,
    window_features,
)
from both2hands.evaluation.motion_quality import (
    angular_acceleration,
    angular_speed,
    angular_speed_distance,
    mean_angular_acceleration,
    pooled_angular_motion,
    pooled_angular_speeds,
)


def _about_x(angles: np.ndarray) -> np.ndarray:
    """Hands ``(frames, 30, 3)`` whose every joint is turned ``angles[t]`` radians about x."""
    pose = np.zeros((len(angles), 30, 3))
    pose[..., 0] = angles[:, None]
    return pose


def test_a_constant_motion_has_zero_jerk_and_zero_speed():
    still = np.tile(np.random.default_rng(1).normal(scale=0.5, size=(1, 30, 3)), (12, 1, 1))
    speeds, accelerations = pooled_angular_motion([still, still[:5]])
    assert speeds.shape == (11 * 30 + 4 * 30,) and accelerations.shape == (10 * 30 + 3 * 30,)
    np.testing.assert_allclose(speeds, 0.0, atol=1e-9)
    np.testing.assert_allclose(accelerations, 0.0, atol=1e-9)


def test_alternating_epsilon_motion_has_four_epsilon_acceleration_and_a_large_jerk_ratio():
    t = np.arange(40)
    smooth = _about_x(np.radians(10.0) * np.sin(0.1 * t))
    jitter = _about_x(np.radians(10.0) * np.sin(0.1 * t) + np.radians(0.5) * (-1.0) ** t)
    _, still = pooled_angular_motion([_about_x(np.zeros(40))])
    _, alternating = pooled_angular_motion([_about_x(np.radians(0.5) * (-1.0) ** t)])
    np.testing.assert_allclose(still, 0.0, atol=1e-9)
    np.testing.assert_allclose(alternating, 2.0, atol=1e-9)  # |+e - 2(-e) + e| = 4e = 2 degrees
    ratio = pooled_angular_motion([jitter])[1].mean() / pooled_angular_motion([smooth])[1].mean()
    assert ratio > 10


def test_pooled_values_are_each_clips_values_without_the_seams():
    rng = np.random.default_rng(0)
    clips = [rng.normal(scale=0.3, size=(frames, 30, 3)) for frames in (1, 2, 3, 17, 6)]
    speeds, accelerations = pooled_angular_motion(clips)
    expected_speeds = np.concatenate([angular_speed(c).ravel() for c in clips if len(c) > 1])
    expected_accelerations = [angular_acceleration(c).ravel() for c in clips if len(c) > 2]
    np.testing.assert_allclose(speeds, expected_speeds, atol=1e-9)
    np.testing.assert_allclose(accelerations, np.concatenate(expected_accelerations), atol=1e-9)
    assert accelerations.mean() == pytest.approx(mean_angular_acceleration(clips), abs=1e-9)
    np.testing.assert_allclose(pooled_angular_speeds(clips[3].reshape(17, 90)), speeds[90:570])


def test_wasserstein_of_known_samples():
    assert wasserstein_1d([0.0, 1.0], [2.0, 3.0]) == pytest.approx(2.0)
    assert wasserstein_1d([0.0], [1.0, 3.0]) == pytest.approx(2.0)  # E|X - 0|
    # F1 - F2 = 2/3 - 1/2 on [0, 1), zero elsewhere.
    assert wasserstein_1d([0.0, 0.0, 1.0], [0.0, 1.0]) == pytest.approx(1 / 6)
    sample = np.random.default_rng(0).normal(size=200)
    assert wasserstein_1d(sample, sample + 0.7) == pytest.approx(0.7)
    assert wasserstein_1d(sample, sample[::-1]) == 0.0
    with pytest.raises(ValueError, match="two non-empty samples"):
        wasserstein_1d([], [1.0])


def test_angular_speed_distance_of_still_and_turning_hands_is_the_speed():
    turning = _about_x(np.radians(2.0) * np.arange(10))
    still = _about_x(np.zeros(10))
    assert angular_speed_distance([still], [turning]) == pytest.approx(2.0, abs=1e-6)
    assert angular_speed_distance([turning], pooled_angular_speeds([turning])) == 0.0


def test_window_features_are_window_means_and_deviations():
    frames = np.array([[0.0], [1.0], [2.0], [3.0]])
    np.testing.assert_allclose(
        window_features(frames, window=2, stride=1), [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5]]
    )
    np.testing.assert_allclose(window_features(frames, window=3, stride=2), [[1.0, np.sqrt(2 / 3)]])
    np.testing.assert_allclose(window_features(frames, window=8), [[1.5, np.sqrt(1.25)]])  # short
    with pytest.raises(ValueError, match="window and stride must be positive"):
        window_features(frames, window=2, stride=0)


def test_windowed_fhd_of_identical_sets_is_zero_and_of_shifted_sets_the_shift():
    rng = np.random.default_rng(0)
    clips = [rng.normal(size=(40, 4)) for _ in range(30)]
    windows = np.concatenate([window_features(c, 8, 4) for c in clips])
    assert windows.shape == (30 * 9, 8)
    assert frechet_distance(windows, windows) == pytest.approx(0.0, abs=1e-9)
    # A shift of every frame moves the window means by it and leaves the deviations alone.
    shifted = np.concatenate([window_features(c + 0.5, 8, 4) for c in clips])
    assert frechet_distance(windows, shifted) == pytest.approx(4 * 0.5**2, rel=1e-6)
    # A frozen copy of the same poses has the same per-frame statistics but no deviation.
    frozen = np.concatenate([window_features(np.repeat(c[:1], 40, 0), 8, 4) for c in clips])
    assert frechet_distance(gaussian_stats(frozen), gaussian_stats(windows)) > 1.0


def test_t_critical_against_closed_forms_and_the_table():
    assert t_critical(1) == pytest.approx(math.tan(math.pi * 0.475), rel=1e-10)
    assert t_critical(2) == pytest.approx(0.95 / math.sqrt(2 * 0.975 * 0.025), rel=1e-10)
    assert t_critical(4) == pytest.approx(2.776445, abs=1e-6)
    assert t_critical(19) == pytest.approx(2.093024, abs=1e-6)
    assert t_critical(1000) == pytest.approx(1.962339, abs=1e-6)
    assert t_critical(9, confidence=0.99) == pytest.approx(3.249836, abs=1e-6)
    with pytest.raises(ValueError, match="positive integer"):
        t_critical(0)
