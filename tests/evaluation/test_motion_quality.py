"""Angular speed and acceleration of hand joints against hand-computed values."""

import numpy as np
import pytest

from both2hands.evaluation.motion_quality import (
    angular_acceleration,
    angular_speed,
    jerk_ratio,
    mean_angular_acceleration,
)


def _about_x(angles: np.ndarray) -> np.ndarray:
    """Hands ``(frames, 30, 3)`` whose every joint is turned ``angles[t]`` radians about x."""
    pose = np.zeros((len(angles), 30, 3))
    pose[..., 0] = angles[:, None]
    return pose


def test_a_still_hand_has_no_speed_and_no_acceleration():
    pose = np.tile(np.random.default_rng(0).normal(scale=0.4, size=(1, 30, 3)), (10, 1, 1))
    np.testing.assert_allclose(angular_speed(pose), 0.0, atol=1e-5)
    assert mean_angular_acceleration(pose) == pytest.approx(0.0, abs=1e-5)


def test_constant_rate_turn_has_speed_and_no_acceleration():
    pose = _about_x(np.radians(2.0) * np.arange(12))
    np.testing.assert_allclose(angular_speed(pose), 2.0, atol=1e-6)
    np.testing.assert_allclose(angular_acceleration(pose), 0.0, atol=1e-5)


def test_sinusoid_gives_its_closed_form_acceleration():
    # theta(t) = a sin(w t): the second difference is -4 sin^2(w / 2) theta(t + 1).
    amplitude, omega = np.radians(30.0), 0.2
    t = np.arange(40)
    pose = _about_x(amplitude * np.sin(omega * t))
    expected = np.degrees(4 * np.sin(omega / 2) ** 2 * amplitude * np.abs(np.sin(omega * t[1:-1])))
    np.testing.assert_allclose(angular_acceleration(pose)[:, 0], expected, atol=1e-6)
    acceleration = angular_acceleration(pose)
    np.testing.assert_allclose(acceleration - acceleration[:, :1], 0.0, atol=1e-6)  # all joints


def test_alternating_noise_is_much_jerkier_than_smooth_motion():
    t = np.arange(60)
    smooth = _about_x(np.radians(20.0) * np.sin(0.1 * t))
    eps = np.radians(1.0)
    noisy = _about_x(np.radians(20.0) * np.sin(0.1 * t) + eps * (-1.0) ** t)
    # +-eps alternating adds a second difference of 4 eps = 4 degrees per frame^2.
    assert mean_angular_acceleration(noisy) == pytest.approx(4.0, abs=0.3)
    assert jerk_ratio([noisy], [smooth]) > 10
    assert jerk_ratio([smooth], [smooth]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="1 generated clips but 2 real"):
        jerk_ratio([smooth], [smooth, smooth])


def test_flat_layout_and_errors():
    pose = _about_x(np.radians(3.0) * np.arange(5) ** 2 / 2)  # constant acceleration 3 deg/frame^2
    np.testing.assert_allclose(angular_acceleration(pose.reshape(5, 90)), 3.0, atol=1e-6)
    with pytest.raises(ValueError, match="at least 3 frames"):
        mean_angular_acceleration([pose[:2]])
