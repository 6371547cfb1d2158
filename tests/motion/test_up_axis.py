"""Every loaded motion knows its up axis: detection on the real files, warnings, overrides."""

import warnings

import numpy as np
import pytest

from both2hands.motion import load_amass, load_motion, save_amass
from both2hands.motion.both57m import load_both57m
from both2hands.motion.demo import demo_motion

EXAMPLE = "examples/body.npz"


def test_detection_is_right_on_every_real_file(amass_path, both57m_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # each file is as its format's convention says
        amass = load_amass(amass_path)
        clips = [load_motion(f"{both57m_path}#{index}") for index in range(10)]
        example = load_motion(EXAMPLE)
    assert amass.up_axis == "z" and amass.detect_up_axis()[1] > 0.95
    assert [clip.up_axis for clip in clips] == ["y"] * 10
    assert all(
        clip.detect_up_axis() == ("y", pytest.approx(clip.detect_up_axis()[1])) for clip in clips
    )
    assert example.up_axis == "z"
    assert all(clip.up_axis == "y" for clip in load_both57m(both57m_path))  # the format's own


def test_a_y_up_amass_file_is_detected_with_a_warning(tmp_path):
    path = tmp_path / "y_up.npz"
    save_amass(path, demo_motion(20))
    with pytest.warns(UserWarning, match=r"y_up\.npz: the body is Y-up .* not Z-up"):
        motion = load_amass(path)
    assert motion.up_axis == "y"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_motion(path, up_axis="z").up_axis == "z"  # told: no detection, no warning
    with pytest.raises(ValueError, match="up axis must be one of auto, y, z"):
        load_motion(path, up_axis="x")


def test_turning_a_motion_to_z_up_and_back_is_exact_enough():
    clip = demo_motion(15)
    back = clip.in_up_axis("z").in_up_axis("y")
    np.testing.assert_allclose(back.root_translation, clip.root_translation, atol=1e-9)
    np.testing.assert_allclose(back.body_pose, clip.body_pose)  # local rotations never change
    assert clip.in_up_axis("z").detect_up_axis()[0] == "z"
