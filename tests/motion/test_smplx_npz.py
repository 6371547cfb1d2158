"""SMPL-X files: the body and hands read into SMPL-H slots, written back with every key and dtype."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from both2hands.motion import Motion, MotionFormatError, load_motion
from both2hands.motion.io import save_like_source
from both2hands.motion.smplx_npz import check_hand_mean, load_smplx, save_smplx_hands

FRAMES = 7


def amass_smplx(path: Path, split_only: bool = False) -> dict[str, np.ndarray]:
    """Write a small AMASS SMPL-X file (float32 poses, split keys, extra keys) and return it."""
    rng = np.random.default_rng(3)
    poses = rng.uniform(-1, 1, size=(FRAMES, 165)).astype(np.float32)
    arrays = {
        "root_orient": poses[:, 0:3].copy(),
        "pose_body": poses[:, 3:66].copy(),
        "pose_jaw": poses[:, 66:69].copy(),
        "pose_eye": poses[:, 69:75].copy(),
        "pose_hand": poses[:, 75:165].copy(),
        "trans": rng.normal(size=(FRAMES, 3)),
        "betas": rng.normal(size=16),
        "num_betas": np.array(16),
        "gender": np.array("female"),
        "surface_model_type": np.array("smplx"),
        "mocap_frame_rate": np.array(120.0),
        "markers_latent": rng.normal(size=(41, 3)),
    }
    if not split_only:
        arrays["poses"] = poses
    np.savez(path, **arrays)
    return arrays


def beat2(path: Path) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(4)
    arrays = {
        "poses": rng.uniform(-1, 1, size=(FRAMES, 165)),
        "trans": rng.normal(size=(FRAMES, 3)),
        "betas": rng.normal(size=300),
        "expressions": rng.normal(size=(FRAMES, 100)),
        "model": np.array("smplx2020"),
        "gender": np.array("neutral"),
        "mocap_frame_rate": np.array(30),
    }
    np.savez(path, **arrays)
    return arrays


def _hands(seed: int = 9) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.5, 0.5, size=(FRAMES, 30, 3))


@pytest.mark.parametrize("split_only", [False, True])
def test_amass_smplx_body_and_hands_land_in_smplh_slots(tmp_path: Path, split_only: bool) -> None:
    arrays = amass_smplx(tmp_path / "x.npz", split_only)
    motion = load_motion(tmp_path / "x.npz", up_axis="z")
    np.testing.assert_allclose(motion.root_orient, arrays["root_orient"], atol=1e-7)
    np.testing.assert_allclose(motion.body_pose.reshape(FRAMES, 63), arrays["pose_body"], atol=1e-7)
    np.testing.assert_allclose(motion.hand_pose.reshape(FRAMES, 90), arrays["pose_hand"], atol=1e-7)
    np.testing.assert_array_equal(motion.root_translation, arrays["trans"])
    assert motion.fps == 120.0 and motion.up_axis == "z" and motion.gender == "female"


def test_writing_keeps_every_key_and_dtype_and_replaces_only_hands(tmp_path: Path) -> None:
    arrays = amass_smplx(tmp_path / "x.npz")
    motion = load_smplx(tmp_path / "x.npz", up_axis="z").with_hands(_hands())
    save_like_source(tmp_path / "out.npz", motion, source=tmp_path / "x.npz")
    written = dict(np.load(tmp_path / "out.npz"))
    assert written.keys() == arrays.keys()
    assert {k: v.dtype for k, v in written.items()} == {k: v.dtype for k, v in arrays.items()}
    for key in arrays.keys() - {"poses", "pose_hand"}:
        np.testing.assert_array_equal(written[key], arrays[key])
    np.testing.assert_array_equal(written["poses"][:, :75], arrays["poses"][:, :75])
    expected = _hands().reshape(FRAMES, 90).astype(np.float32)
    np.testing.assert_array_equal(written["poses"][:, 75:], expected)
    np.testing.assert_array_equal(written["pose_hand"], expected)


def test_beat2_hands_are_relative_to_the_models_mean(tmp_path: Path) -> None:
    arrays = beat2(tmp_path / "b.npz")
    mean = np.linspace(-0.3, 0.3, 90)
    np.savez(tmp_path / "SMPLX_NEUTRAL_2020.npz", hands_meanl=mean[:45], hands_meanr=mean[45:])
    with pytest.raises(MotionFormatError, match="b.npz: BEAT2/EMAGE files store hands relative"):
        check_hand_mean(tmp_path / "b.npz", None)
    motion = load_motion(tmp_path / "b.npz", up_axis="y")
    with pytest.raises(MotionFormatError, match="--hand-mean"):
        save_smplx_hands(tmp_path / "b.npz", motion, tmp_path / "out.npz")
    assert not (tmp_path / "out.npz").exists()
    model = tmp_path / "SMPLX_NEUTRAL_2020.npz"
    motion = load_motion(tmp_path / "b.npz", up_axis="y", hand_mean=model)
    np.testing.assert_allclose(motion.hand_pose.reshape(FRAMES, 90), arrays["poses"][:, 75:] + mean)
    save_smplx_hands(tmp_path / "b.npz", motion.with_hands(_hands()), tmp_path / "out.npz", model)
    written = np.load(tmp_path / "out.npz")
    assert set(written.files) == set(arrays) and written["mocap_frame_rate"].dtype.kind == "i"
    np.testing.assert_allclose(written["poses"][:, 75:], _hands().reshape(FRAMES, 90) - mean)
    np.testing.assert_array_equal(written["expressions"], arrays["expressions"])
    flat = load_motion(tmp_path / "b.npz", up_axis="y", hand_mean="flat")
    np.testing.assert_array_equal(flat.hand_pose.reshape(FRAMES, 90), arrays["poses"][:, 75:])


def test_smplh_files_still_go_to_the_amass_reader(tmp_path: Path) -> None:
    poses = np.zeros((FRAMES, 156))
    np.savez(tmp_path / "h.npz", poses=poses, trans=np.zeros((FRAMES, 3)), mocap_framerate=30.0)
    motion = load_motion(tmp_path / "h.npz", up_axis="y")
    assert isinstance(motion, Motion) and motion.hand_pose.shape == (FRAMES, 30, 3)


def test_split_keys_with_a_wrong_shape_name_the_key(tmp_path: Path) -> None:
    arrays = amass_smplx(tmp_path / "x.npz", split_only=True)
    arrays["pose_body"] = arrays["pose_body"][:, :60]
    np.savez(tmp_path / "x.npz", **arrays)
    with pytest.raises(MotionFormatError, match=r"x.npz: key 'pose_body' has shape \(7, 60\)"):
        load_motion(tmp_path / "x.npz", up_axis="z")
