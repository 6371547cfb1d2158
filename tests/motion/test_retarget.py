"""Retargeting BVH rigs onto SMPL-H and hands back onto the rig, on test rigs built here.

The test rig is the SMPL-H skeleton renamed (Mixamo or CMU names, optionally with a namespace
prefix), put in a non-trivial rest pose (arms in A-pose, hands rolled about the forearm, curled
fingers), in centimetres, with tip joints, an extra metacarpal joint, channel orders that differ
joint by joint, CRLF line ends and tabs. Its motion is the SMPL-H motion expressed on that rig:
``G_rig = G_smplh @ R_rest^T``.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import roma
import torch

from both2hands.geometry import (
    JOINT_NAMES,
    PARENTS,
    Skeleton,
    axis_angle_to_matrix,
    forward_kinematics,
    geodesic_angle,
)
from both2hands.motion import Motion, MotionFormatError, save_bvh
from both2hands.motion.bvh_rig import read_rig_bvh
from both2hands.motion.retarget import (
    load_rig_map,
    load_rig_motion,
    retarget_bvh,
    shipped_rig_map,
)

ORDERS = ["".join(order) for order in itertools.permutations("XYZ")]
MIXAMO = {JOINT_NAMES.index(v): k for k, v in shipped_rig_map("mixamo").joints.items()}
CMU = {JOINT_NAMES.index(v): k for k, v in shipped_rig_map("cmu").joints.items()}
TOLERANCE = 1e-6  # radians and metres: the rig file holds 8 decimals of degrees and centimetres


def _swing(joint: int, angle: float, toward: tuple[float, float, float]) -> np.ndarray:
    """Return the axis-angle turning ``joint``'s rest bone towards ``toward`` (no twist)."""
    rest = Skeleton.default().rest_joints().double().numpy()
    child = next(c for c, p in enumerate(PARENTS) if p == joint)
    bone = rest[child] - rest[joint]
    axis = np.cross(bone, toward)
    return axis / np.linalg.norm(axis) * math.radians(angle)


def a_pose() -> np.ndarray:
    """Return the rig's rest pose ``(52, 3)``: A-pose arms, rolled hands, curled fingers."""
    pose = np.zeros((52, 3))
    pose[16] = _swing(16, 45.0, (0.0, -1.0, 0.0))  # left arm down
    pose[17] = _swing(17, 45.0, (0.0, -1.0, 0.0))
    pose[18] = _swing(18, 10.0, (0.0, 0.0, 1.0))  # elbows bent forward
    pose[19] = _swing(19, 10.0, (0.0, 0.0, 1.0))
    pose[20] = [math.radians(70.0), 0.1, 0.0]  # hands rolled about the forearm
    pose[21] = [math.radians(-60.0), 0.0, 0.1]
    for side in ("left", "right"):
        for finger in ("index", "middle", "pinky", "ring", "thumb"):
            base = JOINT_NAMES.index(f"{side}_{finger}1")
            pose[base] = _swing(base, 25.0, (0.0, -1.0, 0.3))
            pose[base + 1] = _swing(base + 1, 15.0, (0.0, -1.0, 0.0))
    return pose


def random_motion(frames: int = 6, seed: int = 0) -> Motion:
    rng = np.random.default_rng(seed)
    poses = rng.uniform(-0.6, 0.6, size=(frames, 156))
    return Motion.from_poses(poses, rng.normal(scale=0.3, size=(frames, 3)), fps=25.0)


def _rig_joints(names: dict[int, str]) -> list[tuple[str, int, int | None, str]]:
    """Return ``(name, parent rig index, SMPL-H joint or None, kind)`` depth-first."""
    joints: list[tuple[str, int, int | None, str]] = []

    def visit(joint: int, parent: int) -> None:
        if joint not in names:
            return
        if names[joint] == "LeftHandIndex1":  # an extra metacarpal joint, kept as it is
            joints.append(("LeftHandIndex0", parent, None, "metacarpal"))
            parent = len(joints) - 1
        joints.append((names[joint], parent, joint, "mapped"))
        index = len(joints) - 1
        children = [c for c, p in enumerate(PARENTS) if p == joint and c in names]
        for child in children:
            visit(child, index)
        if joint >= 22 and names[joint].endswith("3"):
            joints.append((names[joint][:-1] + "4", index, None, "tip"))

    visit(0, -1)
    return joints


def build_rig(
    motion: Motion,
    names: dict[int, str] = MIXAMO,
    rest_pose: np.ndarray | None = None,
    scale: float = 100.0,
    prefix: str = "mixamorig:",
    newline: str = "\r\n",
) -> str:
    """Return the text of a BVH rig playing ``motion`` (see the module docstring)."""
    skeleton = Skeleton.default()
    offsets = skeleton.offsets.double()
    rest_pose = a_pose() if rest_pose is None else rest_pose
    rest_global, rest_positions = forward_kinematics(
        axis_angle_to_matrix(torch.from_numpy(rest_pose)), offsets, PARENTS
    )
    smplh_global, _ = forward_kinematics(motion.local_rotations(torch.float64), offsets, PARENTS)
    rig = _rig_joints(names)
    rng = np.random.default_rng(1)
    frames = motion.num_frames
    positions, world, local = [], [], []
    constant = axis_angle_to_matrix(torch.tensor([0.1, -0.05, 0.08], dtype=torch.float64))
    for _, parent, joint, kind in rig:
        if kind == "mapped":
            positions.append(rest_positions[joint])
            world.append(smplh_global[:, joint] @ rest_global[joint].T)
        else:
            parent_joint = rig[parent][2]
            step = positions[parent] - positions[rig[parent][1]] if kind == "tip" else None
            if kind == "metacarpal":
                child = JOINT_NAMES.index("left_index1")
                step = (rest_positions[child] - rest_positions[parent_joint]) * 0.4
            positions.append(positions[parent] + step)
            world.append(world[parent] @ constant)
        parent_world = world[parent] if parent >= 0 else torch.eye(3, dtype=torch.float64)
        local.append(parent_world.transpose(-1, -2) @ world[-1])
    pelvis = (motion.root_translation + offsets[0].numpy()) * scale
    blocks, heads = [], []
    for index, (name, parent, _, _) in enumerate(rig):
        order = ORDERS[int(rng.integers(6))]
        offset = positions[index] - (positions[parent] if parent >= 0 else 0.0)
        channels = [f"{axis}rotation" for axis in order]
        block = [roma.rotmat_to_euler(order, local[index], degrees=True).numpy()]
        if parent < 0 or name == "Spine":  # the root, and one joint with 6 channels
            channels = ["Xposition", "Yposition", "Zposition", *channels]
            block.insert(0, pelvis if parent < 0 else np.broadcast_to(offset * scale, (frames, 3)))
        blocks.append(np.concatenate(block, axis=1))
        heads.append((f"{prefix}{name}", " ".join(f"{v * scale:.8f}" for v in offset), channels))
    lines = ["HIERARCHY", *_hierarchy(rig, heads, 0, 0)]
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {1 / motion.fps:.8f}"]
    lines += [" ".join(f"{v:.8f}" for v in row) for row in np.concatenate(blocks, axis=1)]
    return newline.join(lines) + newline


def _hierarchy(rig: list, heads: list, index: int, depth: int) -> list[str]:
    """Return the tab-indented block of rig joint ``index`` and its subtree."""
    name, offset, channels = heads[index]
    tab = "\t" * depth
    lines = [f"{tab}{'ROOT' if index == 0 else 'JOINT'} {name}", tab + "{"]
    lines += [f"{tab}\tOFFSET {offset}", f"{tab}\tCHANNELS {len(channels)} {' '.join(channels)}"]
    children = [child for child, joint in enumerate(rig) if joint[1] == index]
    for child in children:
        lines += _hierarchy(rig, heads, child, depth + 1)
    if not children:
        lines += [f"{tab}\tEnd Site", f"{tab}\t{{", f"{tab}\t\tOFFSET 0 1 0", f"{tab}\t}}"]
    return [*lines, tab + "}"]


def _write(tmp_path: Path, text: str, name: str = "take.bvh") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode())
    return path


def _assert_same_rotations(motion: Motion, expected: Motion, tolerance: float) -> None:
    angle = geodesic_angle(
        motion.local_rotations(torch.float64), expected.local_rotations(torch.float64)
    )
    assert float(angle.max()) < tolerance


def test_mixamo_a_pose_rig_in_centimetres_round_trips_to_smplh(tmp_path: Path) -> None:
    motion = random_motion()
    path = _write(tmp_path, build_rig(motion))
    retargeting = retarget_bvh(path)
    assert retargeting.rig_map.name == "mixamo" and retargeting.units == "cm"
    assert len(retargeting.rig_joint) == 52
    back = retargeting.motion(up_axis="y")
    assert back.fps == pytest.approx(25.0) and back.num_frames == 6
    _assert_same_rotations(back, motion, TOLERANCE)
    np.testing.assert_allclose(back.root_translation, motion.root_translation, atol=TOLERANCE)


def test_rest_alignment_recovers_the_rigs_rest_pose(tmp_path: Path) -> None:
    still = Motion.from_poses(np.zeros((1, 156)), np.zeros((1, 3)), fps=30.0)
    path = _write(tmp_path, build_rig(still, prefix=""))
    rest = forward_kinematics(
        axis_angle_to_matrix(torch.from_numpy(a_pose())), Skeleton.default().offsets, PARENTS
    )[0]
    alignment = torch.from_numpy(retarget_bvh(path).alignment)
    assert float(geodesic_angle(alignment, rest).max()) < 1e-7  # offsets: 8 decimals of cm
    # The rig with every channel at zero is the SMPL-H body in the A-pose: arms 45 degrees down.
    retargeting = retarget_bvh(path)
    zero = replace(retargeting.bvh, values=np.zeros_like(retargeting.bvh.values))
    back = replace(retargeting, bvh=zero).motion(up_axis="y")
    expected = Motion.from_poses(a_pose().reshape(1, 156), np.zeros((1, 3)), fps=30.0)
    _assert_same_rotations(back, expected, 1e-7)


def test_writing_hands_changes_only_the_finger_channels(tmp_path: Path) -> None:
    motion = random_motion()
    path = _write(tmp_path, build_rig(motion))
    retargeting = retarget_bvh(path)
    new_hands = np.random.default_rng(5).uniform(-0.7, 0.7, size=(6, 30, 3))
    out = tmp_path / "take_with_fingers.bvh"
    retargeting.write_hands(out, motion.with_hands(new_hands))
    before, after = path.read_bytes().split(b"\r\n"), out.read_bytes().split(b"\r\n")
    bvh = retargeting.bvh
    assert len(before) == len(after)
    first_frame = bvh.frame_lines[0]
    assert before[:first_frame] == after[:first_frame]  # hierarchy, frames, frame time
    finger_joints = {retargeting.rig_joint[j] for j in range(22, 52)}
    finger_columns = {
        bvh.joints[j].column + k
        for j in finger_joints
        for k, channel in enumerate(bvh.joints[j].channels)
        if channel.endswith("rotation")
    }
    assert len(finger_columns) == 90
    changed = 0
    for old, new in zip(before[first_frame:], after[first_frame:], strict=True):
        old_tokens, new_tokens = old.split(b" "), new.split(b" ")
        assert len(old_tokens) == len(new_tokens)
        for column, (a, b) in enumerate(zip(old_tokens, new_tokens, strict=True)):
            if column not in finger_columns:
                assert a == b
            changed += a != b
    assert changed > 0
    written = retarget_bvh(out).motion(up_axis="y")
    np.testing.assert_allclose(written.hand_pose, new_hands, atol=1e-5)
    _assert_same_rotations(written.with_hands(motion.hand_pose), motion, TOLERANCE)


def test_smplh_bvh_of_the_project_reads_back_as_itself(tmp_path: Path) -> None:
    motion = random_motion(frames=4)
    save_bvh(tmp_path / "own.bvh", motion)
    retargeting = retarget_bvh(tmp_path / "own.bvh")
    assert retargeting.rig_map.name == "smplh" and retargeting.units == "m"
    back = retargeting.motion(up_axis="y")
    _assert_same_rotations(back, motion, 1e-7)
    np.testing.assert_allclose(back.root_translation, motion.root_translation, atol=1e-8)


def test_cmu_rig_is_recognised_and_has_no_fingers_to_write(tmp_path: Path) -> None:
    motion = random_motion()
    text = build_rig(motion, names=CMU, rest_pose=np.zeros((52, 3)), scale=1.0, prefix="")
    path = _write(tmp_path, text, "cmu.bvh")
    retargeting = retarget_bvh(path)
    assert retargeting.rig_map.name == "cmu" and retargeting.units == "m"
    back = retargeting.motion(up_axis="y")
    _assert_same_rotations(
        back.with_hands(np.zeros((6, 30, 3))), motion.with_hands(np.zeros((6, 30, 3))), TOLERANCE
    )
    assert np.allclose(back.hand_pose, 0.0)  # no finger joints: flat hands
    with pytest.raises(MotionFormatError, match="no finger joints"):
        retargeting.write_hands(tmp_path / "out.bvh", motion)
    assert not (tmp_path / "out.bvh").exists()
    report = "\n".join(retargeting.report())
    assert "rig map cmu" in report and "left_index1" in report


def test_user_rig_map_and_its_errors(tmp_path: Path) -> None:
    motion = random_motion()
    renamed = {k: f"J{k}" for k in range(22)}
    path = _write(
        tmp_path,
        build_rig(motion, names=renamed, rest_pose=np.zeros((52, 3)), prefix="ns:"),
        "odd.bvh",
    )
    with pytest.raises(MotionFormatError, match="none of the shipped rig maps"):
        retarget_bvh(path)
    rig_map = tmp_path / "odd.yaml"
    rig_map.write_text(
        "name: odd\njoints:\n" + "".join(f"  J{k}: {JOINT_NAMES[k]}\n" for k in range(22))
    )
    back = load_rig_motion(path, up_axis="y", rig_map=rig_map)
    _assert_same_rotations(back.with_hands(motion.hand_pose), motion, TOLERANCE)
    rig_map.write_text("joints:\n  J0: pelvis\n  J20: left_wrist\n")
    with pytest.raises(MotionFormatError, match=r"no rig joint for SMPL-H left_shoulder"):
        retarget_bvh(path, rig_map)
    rig_map.write_text("joints:\n  J0: hips\n")
    with pytest.raises(MotionFormatError, match=r"odd.yaml: key 'joints.J0' is 'hips'"):
        load_rig_map(rig_map)
    rig_map.write_text("joints: {J0: pelvis}\nscale: 2\n")
    with pytest.raises(MotionFormatError, match=r"unknown key\(s\) \['scale'\]"):
        load_rig_map(rig_map)


GOOD = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 10 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 0 0 90 0 0 0
1 2 3 0 0 0 30 0 0
"""


def test_reader_reads_any_channel_order_and_tabs(tmp_path: Path) -> None:
    bvh = read_rig_bvh(_write(tmp_path, GOOD.replace("\n", "\r\n")))
    assert bvh.names == ("Hips", "Spine") and bvh.parents == (-1, 0)
    assert bvh.fps == pytest.approx(25.0)
    rotations = bvh.local_rotations()
    np.testing.assert_allclose(rotations[0, 0], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(
        rotations[1, 1], roma.euler_to_rotmat("Z", torch.tensor([30.0]), degrees=True), atol=1e-12
    )
    np.testing.assert_allclose(bvh.root_positions(), [[1, 2, 3], [1, 2, 3]])


def test_frame_count_that_disagrees_is_reported_and_the_rows_used(tmp_path: Path) -> None:
    with pytest.warns(UserWarning, match=r"line 17: 'Frames: 5' but 2 frame lines"):
        bvh = read_rig_bvh(_write(tmp_path, GOOD.replace("Frames: 2", "Frames: 5")))
    assert bvh.num_frames == 2 and "Frames: 2\n" in bvh.text_with_rotations({})


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t[: t.rindex("0 30")], r"line 20: 5 values, expected 9 .*cut short"),
        (lambda t: t[: t.index("End Site")], r"line 9: expected .*end of the file"),
        (lambda t: t.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), r"line 10: .*CHANNELS 4 lists 'End'"),
        (lambda t: t.replace("0 0 90", "0 x 90"), r"line 19: value 5 is 'x', expected a number \(Hips Xrotation\)"),
        (lambda t: t.replace("0 0 90", "0 nan 90"), r"line 19: value 5 is 'nan', expected a finite"),
        (lambda t: t.replace("Zrotation Xrotation Yrotation\n\t\tEnd", "Zrotation Qrotation Yrotation\n\t\tEnd"), r"line 9: .*'Qrotation'"),
        (lambda t: t.replace("Frame Time: 0.04", "Frame Time: 0"), r"line 18: expected a positive Frame Time"),
    ],
)  # fmt: skip
def test_bad_files_give_one_message_with_the_line(tmp_path: Path, change, message) -> None:
    path = _write(tmp_path, change(GOOD))
    with warnings.catch_warnings(), pytest.raises(MotionFormatError, match=message) as error:
        warnings.simplefilter("error")
        read_rig_bvh(path)
    assert str(error.value).startswith(str(path)) and "\n" not in str(error.value)
