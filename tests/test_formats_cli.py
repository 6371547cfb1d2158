"""The command line with users' formats: a Mixamo-named BVH in, the same file out with fingers;
bad BVH files give one line and write nothing."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from both2hands.cli import main
from both2hands.geometry import JOINT_NAMES
from both2hands.motion import Motion, save_bvh
from both2hands.motion.retarget import retarget_bvh, shipped_rig_map

MIXAMO = {smplh: rig for rig, smplh in shipped_rig_map("mixamo").joints.items()}


def mixamo_text(folder: Path, frames: int = 12, fingers: bool = True) -> str:
    """Return a T-pose Mixamo-named rig (``mixamorig:`` prefix, metres) playing a random body."""
    rng = np.random.default_rng(0)
    poses = rng.uniform(-0.4, 0.4, size=(frames, 156))
    save_path = folder / "smplh.bvh"
    save_bvh(save_path, Motion.from_poses(poses, np.zeros((frames, 3)), fps=30.0))
    text = save_path.read_text()
    save_path.unlink()

    def rename(match: re.Match) -> str:
        return f"{match[1]} mixamorig:{MIXAMO[match[2]]}"

    names = "|".join(sorted(JOINT_NAMES, key=len, reverse=True))
    text = re.sub(rf"\b(ROOT|JOINT) ({names})\b", rename, text)
    if not fingers:  # the same rig with its finger joints renamed out of the map's reach
        text = re.sub(r"mixamorig:(Left|Right)Hand(\w+)", r"mixamorig:\1Digit\2", text)
    return text


def _generate(tiny_model_folder: Path, body: Path, out: Path, *extra: str) -> int:
    return main(
        [
            "generate", "--text", "make a fist", "--body", str(body), "--out", str(out),
            "--checkpoint", str(tiny_model_folder), "--sampler", "ddim", "--steps", "2", "--quiet",
            *extra,
        ]
    )  # fmt: skip


def test_generate_writes_the_users_bvh_back_with_only_fingers_changed(
    tiny_model_folder: Path, tmp_path: Path, capsys
) -> None:
    body = tmp_path / "take.bvh"
    body.write_text(mixamo_text(tmp_path))
    out = tmp_path / "take_with_fingers.bvh"
    code = _generate(tiny_model_folder, body, out, "--verbose", "--up-axis", "y")
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "rig map mixamo" in printed and "52 of 52 SMPL-H joints mapped" in printed
    assert "mixamorig:LeftHand->left_wrist" in printed
    rig = retarget_bvh(body)
    fingers = {rig.rig_joint[j] for j in range(22, 52)}
    finger_columns = {
        rig.bvh.joints[j].column + k
        for j in fingers
        for k in range(len(rig.bvh.joints[j].channels))
    }
    before, after = body.read_text().splitlines(), out.read_text().splitlines()
    first = rig.bvh.frame_lines[0]
    assert before[:first] == after[:first] and len(before) == len(after)
    for old, new in zip(before[first:], after[first:], strict=True):
        old_values, new_values = old.split(), new.split()
        kept = [k for k in range(len(old_values)) if k not in finger_columns]
        assert [old_values[k] for k in kept] == [new_values[k] for k in kept]
    assert any(
        before[n].split()[k] != after[n].split()[k]
        for n in range(first, len(before))
        for k in finger_columns
    )


def test_generate_bvh_body_to_npz(tiny_model_folder: Path, tmp_path: Path) -> None:
    body = tmp_path / "take.bvh"
    body.write_text(mixamo_text(tmp_path, fingers=False))
    assert _generate(tiny_model_folder, body, tmp_path / "hands.npz") == 0
    assert np.load(tmp_path / "hands.npz")["poses"].shape == (12, 156)


def _truncated(text: str) -> str:
    return text[: text.rindex(" ")]


def _wrong_channels(text: str) -> str:
    return text.replace("CHANNELS 3", "CHANNELS 2", 1)


def _extra_value(text: str) -> str:
    lines = text.splitlines()
    lines[-5] += " 0.5"
    return "\n".join(lines) + "\n"


def _non_numeric(text: str) -> str:
    lines = text.splitlines()
    values = lines[-3].split(" ")
    lines[-3] = " ".join([*values[:7], "abc", *values[8:]])
    return "\n".join(lines) + "\n"


def _unmapped_wrist(text: str) -> str:
    return text.replace("mixamorig:RightHand\n", "mixamorig:RightPaw\n")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_truncated, r"take\.bvh: line \d+: \d+ values, expected \d+ .*cut short"),
        (_wrong_channels, r"take\.bvh: line \d+: joint 'mixamorig:LeftUpLeg' lists more channel"),
        (_extra_value, r"take\.bvh: line \d+: \d+ values, expected \d+ \(one per channel"),
        (_non_numeric, r"take\.bvh: line \d+: value \d+ is 'abc', expected a number"),
        (_unmapped_wrist, r"take\.bvh: no rig joint for SMPL-H right_wrist"),
    ],
)
def test_bad_bvh_is_one_line_exit_2_and_nothing_written(
    tiny_model_folder: Path, tmp_path: Path, capsys, change, message
) -> None:
    body = tmp_path / "take.bvh"
    body.write_text(change(mixamo_text(tmp_path)))
    for out in ("take_with_fingers.bvh", "hands.npz"):
        code = _generate(tiny_model_folder, body, tmp_path / out)
        error = capsys.readouterr().err
        assert code == 2 and error.count("\n") == 1 and "Traceback" not in error
        assert re.search(message, error), error
        assert error.startswith("both2hands generate: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.bvh"]


@pytest.mark.parametrize(
    ("body_text", "out", "message"),
    [
        (None, "o.bvh", "a .bvh output is the --body BVH file"),
        (False, "o.bvh", "has no finger joints"),
        (True, "o.glb", "o.glb: the output is an AMASS .npz file"),
    ],
)
def test_output_names_that_do_not_fit_the_body(
    tiny_model_folder: Path, tmp_path: Path, capsys, body_text, out, message
) -> None:
    body = tmp_path / "take.bvh"
    body.write_text(mixamo_text(tmp_path, fingers=bool(body_text)))
    args = ["--text", "wave"] if body_text is None else ["--body", str(body)]
    code = main(
        ["generate", *args, "--out", str(tmp_path / out), "--checkpoint", str(tiny_model_folder)]
    )
    error = capsys.readouterr().err
    assert code == 2 and message in error and error.count("\n") == 1
    assert not (tmp_path / out).exists()


def test_generate_and_render_write_gltf(tiny_model_folder: Path, tmp_path: Path, capsys) -> None:
    body = tmp_path / "take.bvh"
    body.write_text(mixamo_text(tmp_path))
    glb = tmp_path / "hands.glb"
    assert _generate(tiny_model_folder, body, tmp_path / "hands.npz", "--gltf", str(glb)) == 0
    assert glb.read_bytes()[:4] == b"glTF"
    assert main(["render", str(tmp_path / "hands.npz"), "--gltf", str(tmp_path / "r.gltf")]) == 0
    assert b'"animations"' in (tmp_path / "r.gltf").read_bytes()
    assert main(["render", str(body)]) == 2
    assert "give --out PREVIEW" in capsys.readouterr().err


def test_generate_smplx_body_keeps_its_keys(tiny_model_folder: Path, tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    poses = np.zeros((20, 165), dtype=np.float32)
    poses[:, 0] = np.pi / 2  # standing along +z, as AMASS bodies do
    arrays = {
        "poses": poses,
        "trans": rng.normal(size=(20, 3)).astype(np.float32),
        "betas": np.zeros(16),
        "gender": np.array("male"),
        "surface_model_type": np.array("smplx"),
        "mocap_frame_rate": np.array(30.0),
    }
    np.savez(tmp_path / "x.npz", **arrays)
    assert _generate(tiny_model_folder, tmp_path / "x.npz", tmp_path / "out.npz") == 0
    written = np.load(tmp_path / "out.npz")
    assert {k: written[k].dtype for k in written.files} == {k: v.dtype for k, v in arrays.items()}
    np.testing.assert_array_equal(written["poses"][:, :75], poses[:, :75])
    assert not np.allclose(written["poses"][:, 75:], 0.0)
