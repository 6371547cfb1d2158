"""A BVH rig without finger joints given SMPL-H's (``Retargeting.with_fingers``, ``generate
--add-fingers``): the written file parses, has 30 new joints under the hands, keeps every original
joint, OFFSET, channel and value character for character, and reads back with the hands written.

The rigs are those of ``test_retarget`` (A-pose, rolled hands, centimetres, CRLF, tabs, channel
orders that differ joint by joint) with only their body joints.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from test_retarget import CMU, MIXAMO, build_rig, random_motion

from both2hands.cli import main
from both2hands.geometry import JOINT_NAMES, Skeleton, axis_angle_to_matrix, geodesic_angle
from both2hands.motion import MotionFormatError
from both2hands.motion.bvh_rig import AddedJoint, read_rig_bvh
from both2hands.motion.retarget import retarget_bvh

BODY_MIXAMO = {joint: name for joint, name in MIXAMO.items() if joint < 22}
BODY_CMU = {joint: name for joint, name in CMU.items() if joint < 22}
# Radians: the rig file holds 6 decimals of degrees, the added OFFSETs 8 decimals.
TOLERANCE = 1e-6


def _angle(hands: np.ndarray, expected: np.ndarray) -> float:
    """Return the largest angle between two ``(frames, 30, 3)`` axis-angle hand poses."""
    rotations = [axis_angle_to_matrix(torch.from_numpy(np.asarray(h))) for h in (hands, expected)]
    return float(geodesic_angle(*rotations).max())


def _assert_original_kept(original: Path, written: Path) -> set[int]:
    """Check that every joint, line of the hierarchy and frame value of ``original`` is in
    ``written`` as it was; return the rig indices of the joints ``written`` adds."""
    before, after = read_rig_bvh(original), read_rig_bvh(written)
    by_name = {joint.name: joint for joint in after.joints}
    for joint in before.joints:
        kept = by_name[joint.name]
        assert joint.parent < 0 or after.names[kept.parent] == before.names[joint.parent]
        np.testing.assert_array_equal(kept.offset, joint.offset)
        assert kept.channels == joint.channels
    added = {index for index, name in enumerate(after.names) if name not in before.names}
    added_columns = {
        after.joints[index].column + k
        for index in added
        for k in range(len(after.joints[index].channels))
    }
    old_lines = original.read_bytes().split(b"\r\n")
    new_lines = written.read_bytes().split(b"\r\n")
    first_old, first_new = before.frame_lines[0], after.frame_lines[0]
    remaining = iter(new_lines[:first_new])  # the old hierarchy, in order, between new lines
    assert all(any(line == new for new in remaining) for line in old_lines[:first_old])
    for old, new in zip(old_lines[first_old:], new_lines[first_new:], strict=True):
        tokens = new.split(b" ")
        assert [t for k, t in enumerate(tokens) if k not in added_columns] == old.split(b" ")
    return added


def test_mixamo_rig_gets_mixamo_named_fingers_and_reads_back_the_hands(tmp_path: Path) -> None:
    motion = random_motion()
    path = tmp_path / "take.bvh"
    path.write_bytes(build_rig(motion, names=BODY_MIXAMO).encode())
    retargeting = retarget_bvh(path)
    assert retargeting.rig_map.name == "mixamo" and retargeting.units == "cm"
    assert not retargeting.finger_joints()
    with_fingers = retargeting.with_fingers()
    hands = np.random.default_rng(5).uniform(-0.7, 0.7, size=(motion.num_frames, 30, 3))
    out = tmp_path / "take_with_fingers.bvh"
    with_fingers.write_hands(out, motion.with_hands(hands))

    added = _assert_original_kept(path, out)
    rig = read_rig_bvh(out)
    assert len(added) == 30
    names = {rig.names[index] for index in added}
    assert names == {f"mixamorig:{MIXAMO[joint]}" for joint in range(22, 52)}
    hand = rig.names.index("mixamorig:LeftHand")
    assert rig.parents[rig.names.index("mixamorig:LeftHandThumb1")] == hand
    thumb3 = rig.joints[rig.names.index("mixamorig:LeftHandThumb3")]
    assert thumb3.channels == tuple(f"{axis}rotation" for axis in rig.joints[hand].rotation_order)
    # The new bones have SMPL-H's lengths in centimetres.
    smplh = Skeleton.default().offsets.numpy()
    index1 = rig.joints[rig.names.index("mixamorig:RightHandIndex1")].offset
    smplh_index1 = smplh[JOINT_NAMES.index("right_index1")]
    assert np.linalg.norm(index1) == pytest.approx(100 * np.linalg.norm(smplh_index1))

    back = retarget_bvh(out)
    assert back.rig_map.name == "mixamo" and len(back.rig_joint) == 52
    read = back.motion(up_axis="y")
    assert _angle(read.hand_pose, hands) < TOLERANCE
    body = retargeting.motion(up_axis="y")
    np.testing.assert_allclose(read.body_pose, body.body_pose, atol=TOLERANCE)
    np.testing.assert_allclose(read.root_translation, body.root_translation, atol=1e-12)


def test_rig_whose_map_names_no_fingers_gets_smplh_names(tmp_path: Path) -> None:
    motion = random_motion()
    path = tmp_path / "cmu.bvh"
    text = build_rig(motion, names=BODY_CMU, scale=1.0, prefix="")
    path.write_bytes(text.encode())
    retargeting = retarget_bvh(path)
    assert retargeting.rig_map.name == "cmu" and retargeting.units == "m"
    hands = np.random.default_rng(6).uniform(-0.7, 0.7, size=(motion.num_frames, 30, 3))
    out = tmp_path / "cmu_with_fingers.bvh"
    retargeting.with_fingers().write_hands(out, motion.with_hands(hands))
    added = _assert_original_kept(path, out)
    assert {read_rig_bvh(out).names[index] for index in added} == set(JOINT_NAMES[22:])
    back = retarget_bvh(out)  # the cmu map names no fingers; SMPL-H's names are read anyway
    assert back.rig_map.name == "cmu" and len(back.finger_joints()) == 30
    assert _angle(back.motion(up_axis="y").hand_pose, hands) < TOLERANCE


def test_joints_are_added_where_braces_share_lines_and_columns_meet(tmp_path: Path) -> None:
    compact = (
        "HIERARCHY\n"
        "ROOT Hips { OFFSET 0 0 0 CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
        "Yrotation\n"
        "JOINT Hand { OFFSET 0 10 0 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 5 "
        "0 } } }\n"
        "MOTION\nFrames: 2\nFrame Time: 0.04\n"
        "1 2 3 4 5 6 7 8 9\n"
        "-1 -2 -3 -4 -5 -6 -7 -8 -9\n"
    )
    path = tmp_path / "compact.bvh"
    path.write_text(compact)
    rig = read_rig_bvh(path)
    rotations = ("Zrotation", "Xrotation", "Yrotation")
    added = [
        AddedJoint("Finger", "Hand", np.array([0.0, 2.0, 0.0]), rotations),
        AddedJoint("Tip", "Finger", np.array([0.0, 1.0, 0.0]), ("Xrotation",), np.ones(3)),
        AddedJoint("Tail", "Hips", np.array([0.0, -1.0, 0.0]), rotations),
    ]
    grown = rig.with_joints(added)
    assert grown.names == ("Hips", "Hand", "Finger", "Tip", "Tail")
    assert grown.parents == (-1, 0, 1, 2, 0)
    np.testing.assert_array_equal(grown.joints[3].offset, [0.0, 1.0, 0.0])
    # Both new subtrees' values follow column 9; the hand's come first, as its block does.
    np.testing.assert_array_equal(grown.values[:, :9], rig.values)
    np.testing.assert_array_equal(grown.values[:, 9:], 0.0)
    assert [grown.joints[k].column for k in (2, 3, 4)] == [9, 12, 13]
    assert grown.lines[-1].split()[:9] == compact.splitlines()[-1].split()
    with pytest.raises(MotionFormatError, match="the name is taken"):
        rig.with_joints([AddedJoint("Hand", "Hips", np.zeros(3), rotations)])


def test_a_rig_with_fingers_is_not_given_more(tmp_path: Path) -> None:
    path = tmp_path / "take.bvh"
    path.write_bytes(build_rig(random_motion()).encode())
    with pytest.raises(MotionFormatError, match="already has finger joints"):
        retarget_bvh(path).with_fingers()


def _generate(tiny_model_folder: Path, body: Path, out: Path, *extra: str) -> int:
    return main(
        [
            "generate", "--text", "make a fist", "--body", str(body), "--out", str(out),
            "--up-axis", "y", "--checkpoint", str(tiny_model_folder), "--sampler", "ddim",
            "--steps", "2", "--quiet", *extra,
        ]
    )  # fmt: skip


def test_generate_add_fingers_writes_the_hands_it_writes_to_npz(
    tiny_model_folder: Path, tmp_path: Path
) -> None:
    body = tmp_path / "take.bvh"
    body.write_bytes(build_rig(random_motion(frames=12), names=BODY_MIXAMO).encode())
    out = tmp_path / "take_with_fingers.bvh"
    assert _generate(tiny_model_folder, body, out, "--add-fingers") == 0
    assert _generate(tiny_model_folder, body, tmp_path / "hands.npz") == 0
    assert len(_assert_original_kept(body, out)) == 30
    generated = np.load(tmp_path / "hands.npz")["poses"][:, 66:156].reshape(-1, 30, 3)
    assert not np.allclose(generated, 0.0)
    assert _angle(retarget_bvh(out).motion(up_axis="y").hand_pose, generated) < TOLERANCE


@pytest.mark.parametrize(
    ("names", "out", "extra", "message"),
    [
        (BODY_MIXAMO, "o.bvh", (), "has no finger joints to write hands onto; add --add-fingers"),
        (MIXAMO, "o.bvh", ("--add-fingers",), "already has finger joints"),
        (BODY_MIXAMO, "o.npz", ("--add-fingers",), "--add-fingers writes the --body BVH rig"),
    ],
)
def test_add_fingers_refusals(
    tiny_model_folder: Path, tmp_path: Path, capsys, assert_refused, names, out, extra, message
) -> None:
    body = tmp_path / "take.bvh"
    body.write_bytes(build_rig(random_motion(), names=names).encode())
    code = _generate(tiny_model_folder, body, tmp_path / out, *extra)
    assert message in assert_refused(code, capsys.readouterr().err)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["take.bvh"]
