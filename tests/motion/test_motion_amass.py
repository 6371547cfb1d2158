"""AMASS SMPL+H .npz: the real sample, save/load round trips, atomic writes and bad files."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from both2hands.motion import (
    MotionFileNotFoundError,
    MotionFormatError,
    load_amass,
    save_amass,
)


def test_loads_the_real_sample(amass_path: Path) -> None:
    raw = np.load(amass_path, allow_pickle=False)
    motion = load_amass(amass_path)
    assert motion.num_frames == 601 and motion.fps == 120.0
    assert motion.gender == "male" and motion.betas.shape == (16,)
    np.testing.assert_array_equal(motion.poses, raw["poses"])
    np.testing.assert_array_equal(motion.root_translation, raw["trans"])
    np.testing.assert_array_equal(
        motion.hand_pose[:, :15].reshape(601, 45), raw["poses"][:, 66:111]
    )
    np.testing.assert_array_equal(motion.hand_pose[:, 15:].reshape(601, 45), raw["poses"][:, 111:])
    assert motion.hand_pose.std(axis=0).min() > 0, "every finger joint moves in the sample"
    assert set(motion.extras) == {"dmpls", "marker_data", "marker_labels"}
    assert motion.extras["marker_labels"].dtype == np.dtype("S7")
    assert motion.source == str(amass_path)


def test_save_load_round_trip_keeps_every_key(amass_path: Path, tmp_path: Path) -> None:
    original = load_amass(amass_path)
    save_amass(tmp_path / "copy.npz", original)
    copy = load_amass(tmp_path / "copy.npz")
    np.testing.assert_array_equal(copy.poses, original.poses)
    np.testing.assert_array_equal(copy.root_translation, original.root_translation)
    np.testing.assert_array_equal(copy.betas, original.betas)
    assert (copy.fps, copy.gender) == (original.fps, original.gender)
    for key, value in original.extras.items():
        assert copy.extras[key].dtype == value.dtype
        np.testing.assert_array_equal(copy.extras[key], value)
    raw, written = np.load(amass_path), np.load(tmp_path / "copy.npz")
    assert set(written.files) == set(raw.files)
    assert {key: written[key].dtype for key in raw.files} == {
        key: raw[key].dtype for key in raw.files
    }


def test_generated_hands_are_written_into_poses(amass_path: Path, tmp_path: Path) -> None:
    motion = load_amass(amass_path)
    hands = np.full((601, 30, 3), 0.25)
    save_amass(tmp_path / "hands.npz", motion.with_hands(hands))
    poses = np.load(tmp_path / "hands.npz")["poses"]
    np.testing.assert_array_equal(poses[:, 66:156], 0.25)
    np.testing.assert_array_equal(poses[:, :66], motion.poses[:, :66])


@pytest.mark.parametrize("gender", ["female", b"female", np.array("Female"), np.array(b"female ")])
def test_accepts_float32_bytes_gender_and_the_other_frame_rate_key(
    tmp_path: Path, gender: object
) -> None:
    poses = np.linspace(-1, 1, 4 * 156, dtype=np.float32).reshape(4, 156)
    path = tmp_path / "small.npz"
    np.savez(path, poses=poses, trans=np.zeros((4, 3), np.float32), gender=gender,
             mocap_frame_rate=np.float32(59.94))  # fmt: skip
    motion = load_amass(path)
    assert motion.gender == "female" and motion.betas is None
    assert motion.fps == pytest.approx(59.94, rel=1e-6)
    assert motion.poses.dtype == np.float64
    np.testing.assert_array_equal(motion.poses, poses.astype(np.float64))


def test_failed_save_leaves_the_old_file_and_no_temporary(
    amass_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    motion = load_amass(amass_path)
    target = tmp_path / "out.npz"
    target.write_bytes(b"previous content")

    def fail_midway(file, arrays) -> None:
        file.write(b"half an archive")
        raise OSError("disk full")

    monkeypatch.setattr("both2hands.motion.amass.write_npz", fail_midway)
    with pytest.raises(OSError, match="disk full"):
        save_amass(target, motion)
    assert target.read_bytes() == b"previous content"
    assert [path.name for path in tmp_path.iterdir()] == ["out.npz"]


def _good(frames: int = 5) -> dict[str, np.ndarray]:
    return {
        "poses": np.zeros((frames, 156)),
        "trans": np.zeros((frames, 3)),
        "mocap_framerate": np.array(30.0),
    }


def _with(**changes: object) -> dict[str, object]:
    arrays = _good()
    arrays.update(changes)
    return {key: value for key, value in arrays.items() if value is not None}


def _nan_at(key: str, frame: int) -> np.ndarray:
    array = _good()[key].copy()
    array[frame, 0] = np.nan if key == "poses" else np.inf
    return array


BAD_ARCHIVES = {
    "missing poses": (_with(poses=None), "missing key 'poses'"),
    "missing trans": (_with(trans=None), "missing key 'trans'"),
    "SMPL poses": (
        _with(poses=np.zeros((5, 72))),
        r"'poses' has shape \(5, 72\), expected \(frames, 156\)",
    ),
    "flat trans": (_with(trans=np.zeros((5, 2))), r"'trans' has shape \(5, 2\), expected \(5, 3\)"),
    "trans too long": (
        _with(trans=np.zeros((6, 3))),
        r"'trans' has shape \(6, 3\), expected \(5, 3\)",
    ),
    "zero frames": (
        _with(poses=np.zeros((0, 156)), trans=np.zeros((0, 3))),
        "'poses' has 0 frames",
    ),
    "NaN poses": (_with(poses=_nan_at("poses", 3)), r"'poses' contains NaN or Inf \(at frame 3\)"),
    "Inf trans": (_with(trans=_nan_at("trans", 1)), r"'trans' contains NaN or Inf \(at frame 1\)"),
    "text poses": (
        _with(poses=np.full((5, 156), "x")),
        "'poses' has dtype <U1, expected real numbers",
    ),
    "no frame rate": (
        _with(mocap_framerate=None),
        "looked for keys 'mocap_framerate', 'mocap_frame_rate'",
    ),
    "zero frame rate": (
        _with(mocap_framerate=np.array(0.0)),
        "'mocap_framerate' is .*expected a positive",
    ),
    "negative frame rate": (
        _with(mocap_framerate=np.array(-30)),
        "'mocap_framerate' is .*expected a positive",
    ),
    "NaN betas": (
        _with(betas=np.array([0.0, np.nan])),
        r"'betas' contains NaN or Inf \(at index 1\)",
    ),
    "unknown gender": (
        _with(gender=np.array("robot")),
        "'gender' is .*expected one of male, female, neutral",
    ),
    "pickled gender": (
        _with(gender=np.array({"g": "male"})),
        "'gender' cannot be read .*allow_pickle=False",
    ),
}


@pytest.mark.parametrize("case", list(BAD_ARCHIVES))
def test_bad_archives_raise_one_error_naming_file_and_key(tmp_path: Path, case: str) -> None:
    arrays, message = BAD_ARCHIVES[case]
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(MotionFormatError, match=message) as error:
        load_amass(path)
    assert str(error.value).startswith(str(path))


@pytest.mark.parametrize(
    "content",
    [b"poses,trans\n1,2\n", b"PK\x03\x04 truncated zip", np.lib.format.MAGIC_PREFIX + b"npy"],
)
def test_files_that_are_not_npz_archives_are_refused(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "notes.npz"
    path.write_bytes(content)
    with pytest.raises(MotionFormatError, match=r"notes\.npz: not an \.npz archive"):
        load_amass(path)


@pytest.mark.parametrize("member", ["poses.npy", "readme.txt"])
def test_zip_members_that_are_not_arrays_are_refused(tmp_path: Path, member: str) -> None:
    path = tmp_path / "odd.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(member, b"not an array")
    with pytest.raises(MotionFormatError, match=r"odd\.npz: archive member '\w+.*' is not a \.npy"):
        load_amass(path)


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(MotionFileNotFoundError, match=r"absent\.npz: no such file") as error:
        load_amass(tmp_path / "absent.npz")
    assert isinstance(error.value, FileNotFoundError)
