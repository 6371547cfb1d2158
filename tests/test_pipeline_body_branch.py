"""The pipeline with a plug-in body branch (``body_branch=``) in place of the body denoiser."""

import numpy as np
import pytest

from both2hands.branches import BodyBranch
from both2hands.motion.demo import demo_motion
from both2hands.pipeline import Both2HandsPipeline


class FixedHands:
    """A body branch that returns one fixed hand pose per sample, at 15 fps."""

    name = "fixed"
    fps = 15.0

    def __init__(self):
        self.calls = []

    def hand_poses(self, motions, *, num_samples=1, seed=0):
        self.calls.append((len(motions), num_samples, seed, motions[0].fps))
        poses = []
        for motion in motions:
            pose = np.zeros((num_samples, motion.num_frames, 30, 3))
            for sample in range(num_samples):
                pose[sample, :, :, 0] = 0.1 * (sample + 1)  # every finger joint bent about x
            poses.append(pose)
        return poses


@pytest.fixture(scope="module")
def pipeline(tiny_model_folder):
    return Both2HandsPipeline.from_pretrained(tiny_model_folder)


def test_body_only_with_a_plugin_branch_returns_its_hands(pipeline):
    branch = FixedHands()
    assert isinstance(branch, BodyBranch)
    body = demo_motion(60)  # 30 fps; the branch works at 15 fps
    result = pipeline(body=body, num_samples=2, seed=5, body_branch=branch)
    assert branch.calls == [(1, 2, 5, 15.0)]
    assert result.hand_pose.shape == (2, 60, 90)
    # Through global features, windows and inverse kinematics back to the branch's pose.
    for sample in range(2):
        expected = np.zeros((60, 30, 3))
        expected[..., 0] = 0.1 * (sample + 1)
        np.testing.assert_allclose(result.hand_pose[sample].reshape(60, 30, 3), expected, atol=1e-4)


def test_text_and_plugin_branch_are_blended(pipeline):
    body = demo_motion(40)
    plain = pipeline(body=body, body_branch=FixedHands(), sampler="ddim", num_steps=2)
    blended = pipeline(
        text="make a fist", body=body, body_branch=FixedHands(), sampler="ddim", num_steps=2
    )
    assert blended.hand_pose.shape == plain.hand_pose.shape == (1, 40, 90)
    assert not np.allclose(blended.hand_pose, plain.hand_pose)  # the blender changed them


def test_unknown_body_branch_lists_the_installed_ones(pipeline):
    with pytest.raises(ValueError, match="unknown body branch 'nope'.*installed body branches"):
        pipeline(body=demo_motion(10), body_branch="nope")


def test_cli_generates_with_the_shipped_bilateral_branch(tmp_path, tiny_model_folder, capsys):
    from both2hands.cli import main
    from both2hands.motion import load_amass, save_amass

    body = tmp_path / "body.npz"
    save_amass(body, demo_motion(40))
    out = tmp_path / "hands.npz"
    args = ["generate", "--body", str(body), "--out", str(out), "--quiet"]
    args += ["--checkpoint", str(tiny_model_folder), "--body-branch", "bilateral"]
    assert main([*args, "--text", "make a fist", "--steps", "2"]) == 0
    generated = load_amass(out)
    assert generated.num_frames == 40 and np.isfinite(generated.hand_pose).all()
    np.testing.assert_array_equal(generated.body_pose, load_amass(body).body_pose)
    # Bad values are one line and exit status 2.
    assert main([*args[:-1], "nope"]) == 2
    assert "--body-branch nope: no such body branch" in capsys.readouterr().err
    no_body = ["generate", "--text", "x", "--out", str(out), "--body-branch", "bilateral"]
    assert main(no_body) == 2
    assert "needs a body motion" in capsys.readouterr().err
