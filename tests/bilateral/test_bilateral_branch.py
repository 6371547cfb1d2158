"""The body-branch plug-in: entry point, shapes at the motion's own frames, seeds."""

import numpy as np
import pytest
from bilateral_helpers import random_motion, write_tiny_bilateral

from bilateral.branch import BilateralBodyBranch
from both2hands.branches import BodyBranch, available_body_branches, load_body_branch


def test_entry_point_finds_the_bilateral_branch(tiny_bilateral_folder):
    assert "bilateral" in available_body_branches()
    branch = load_body_branch("bilateral", tiny_bilateral_folder)
    assert isinstance(branch, BilateralBodyBranch) and isinstance(branch, BodyBranch)
    assert branch.name == "bilateral" and branch.fps == 30.0


def test_unknown_branch_lists_the_installed_ones():
    with pytest.raises(ValueError, match=r"unknown body branch 'nope'.*bilateral"):
        load_body_branch("nope")


def test_hand_poses_shapes_at_each_motions_frames(tiny_bilateral_folder):
    branch = BilateralBodyBranch.from_pretrained(tiny_bilateral_folder)
    motions = [random_motion(150, seed=1), random_motion(20, seed=2), random_motion(301, 120.0, 3)]
    poses = branch.hand_poses(motions, num_samples=3, seed=5)
    assert [p.shape for p in poses] == [(3, 150, 30, 3), (3, 20, 30, 3), (3, 301, 30, 3)]
    assert all(np.isfinite(p).all() for p in poses)


def test_same_seed_same_hands_other_seed_other_hands(tiny_bilateral_folder):
    branch = BilateralBodyBranch.from_pretrained(tiny_bilateral_folder)
    motion = [random_motion(100, seed=4)]
    first = branch.hand_poses(motion, num_samples=2, seed=7)[0]
    np.testing.assert_array_equal(first, branch.hand_poses(motion, num_samples=2, seed=7)[0])
    other = branch.hand_poses(motion, num_samples=2, seed=8)[0]
    assert np.abs(first - other).max() > 1e-6
    assert np.abs(first[0] - first[1]).max() > 1e-6  # two samples of one call differ too


def test_without_pss_every_sample_is_the_stage_one_prediction(tmp_path):
    branch = BilateralBodyBranch.from_pretrained(write_tiny_bilateral(tmp_path / "m", pss=False))
    motion = [random_motion(70, seed=4)]
    poses = branch.hand_poses(motion, num_samples=2, seed=0)[0]
    np.testing.assert_array_equal(poses[0], poses[1])
    np.testing.assert_array_equal(poses, branch.hand_poses(motion, num_samples=2, seed=9)[0])


def test_long_motion_is_the_blend_of_its_windows(tmp_path):
    import torch

    from bilateral.data import upper_body

    model = BilateralBodyBranch.from_pretrained(
        write_tiny_bilateral(tmp_path / "m", pss=False)
    ).model
    motion = random_motion(96, seed=6)  # windows start at 0 and 32
    poses = model.hand_poses(motion)[0].reshape(96, 90)
    body = torch.from_numpy(upper_body(motion)).float()
    windows = model.predict_windows(torch.stack((body[:64], body[32:])))[:, 0].double().numpy()
    np.testing.assert_allclose(poses[:32], windows[0, :32], atol=1e-5)  # only window 0
    np.testing.assert_allclose(poses[64:], windows[1, 32:], atol=1e-5)  # only window 1
    middle = poses[32:64]  # a weighted mean of the two: between them, component-wise
    low = np.minimum(windows[0, 32:], windows[1, :32]) - 1e-5
    high = np.maximum(windows[0, 32:], windows[1, :32]) + 1e-5
    assert ((middle >= low) & (middle <= high)).all()


def test_a_plugin_that_is_no_body_branch_is_refused(monkeypatch):
    from importlib.metadata import EntryPoint

    import both2hands.branches as branches

    point = EntryPoint("broken", "builtins:str", branches.ENTRY_POINT_GROUP)
    monkeypatch.setattr(branches, "entry_points", lambda group: [point])
    assert branches.available_body_branches() == ["broken"]
    with pytest.raises(ValueError, match=r"body branch 'broken' \(builtins:str\) returned str"):
        load_body_branch("broken")
