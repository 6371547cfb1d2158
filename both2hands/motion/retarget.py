"""Retargeting a BVH rig onto SMPL-H by aligning bone directions, and the generated hands back.

Joints are matched by name through a rig map (``rigs/*.yaml`` in this package: ``mixamo``,
``cmu``, ``smplh``; or a user's file): rig joint name → SMPL-H joint name, a namespace prefix such
as ``mixamorig:`` ignored. Without a map the shipped one that covers the most SMPL-H body joints
is used.

Rest poses may differ (T-pose, A-pose, a rolled hand): for each mapped SMPL-H joint ``k`` an
alignment rotation ``Q_k`` takes the SMPL-H rest bone directions to the rig's (both skeletons at
zero rotation). A joint with several mapped children (pelvis, chest, wrists) gets the rotation
that best aligns all of its child directions (Kabsch, through ``roma``); a joint with one gets
its parent's alignment followed by the smallest rotation onto the rig's bone; a leaf inherits
its parent's. The SMPL-H global rotation of joint ``k`` is then ``G_k = G_rig(k) @ Q_k``, and
going back ``G_rig(k) = G_k @ Q_k^T``. A twist about a single-child bone at rest cannot be seen in
a BVH (its rest pose has no joint orientations), so none is assumed.

Units (metres, centimetres or millimetres) come from the ratio of the rig's bone lengths to the
SMPL-H skeleton's (or a rig map's ``units:``); the up axis from the body (``with_up_axis``).

A rig without finger joints can be given them (``Retargeting.with_fingers``): SMPL-H's 30 finger
joints are added under the rig's two hand joints, in the rest pose of the SMPL-H skeleton's flat
hand turned by the hand's rest alignment, so that the hands can be written into the rig.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np
import torch
import yaml

from both2hands.geometry import (
    HAND_JOINTS,
    JOINT_NAMES,
    LEFT_HAND_JOINTS,
    LEFT_WRIST,
    NUM_JOINTS,
    PARENTS,
    RIGHT_HAND_JOINTS,
    RIGHT_WRIST,
    Skeleton,
    axis_angle_to_matrix,
    forward_kinematics,
    inverse_kinematics,
    matrix_to_axis_angle,
)
from both2hands.motion.bvh_rig import AddedJoint, RigBvh, read_rig_bvh
from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError
from both2hands.motion.motion import Motion, with_up_axis

__all__ = [
    "SHIPPED_RIG_MAPS",
    "Retargeting",
    "RigMap",
    "load_rig_map",
    "load_rig_motion",
    "retarget_bvh",
    "write_bvh_hands",
]

SHIPPED_RIG_MAPS = ("mixamo", "cmu", "smplh")
UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
_UNIT_NAMES = {"m": "metres", "cm": "centimetres", "mm": "millimetres"}
_REQUIRED = ("pelvis", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow")
_REQUIRED += ("left_wrist", "right_wrist")
_MAP_KEYS = ("name", "joints", "units")
_BVH_UP_AXIS = "y"
_ADDED_ROTATION_ORDER = "ZXY"  # of added finger joints when the hand joint has no order of its own


@dataclass(frozen=True)
class RigMap:
    """Rig joint names → SMPL-H joint names.

    Attributes:
        name: what the map is called in messages.
        joints: rig joint name (without namespace prefix) → SMPL-H joint name.
        source: the YAML file it came from.
        units: ``"m"``, ``"cm"`` or ``"mm"`` to override the detected units, or ``None``.
    """

    name: str
    joints: dict[str, str]
    source: str
    units: str | None = None


def load_rig_map(path: str | Path) -> RigMap:
    """Return the rig map in the YAML file at ``path`` (keys ``name``, ``joints``, ``units``).

    Raises:
        MotionFormatError: naming the file and key, for unknown keys, a value that is not an
            SMPL-H joint name, an SMPL-H joint given twice or unknown units.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFileNotFoundError(f"{path}: no such rig map file (expected a .yaml).")
    try:
        content = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise MotionFormatError(f"{path}: not a readable YAML rig map ({error}).") from None
    return _rig_map(content, str(path))


def shipped_rig_map(name: str) -> RigMap:
    """Return the rig map shipped as ``both2hands/motion/rigs/NAME.yaml``."""
    file = resources.files("both2hands.motion").joinpath("rigs", f"{name}.yaml")
    return _rig_map(yaml.safe_load(file.read_text(encoding="utf-8")), str(file))


def _rig_map(content: object, source: str) -> RigMap:
    if not isinstance(content, dict) or not isinstance(content.get("joints"), dict):
        raise MotionFormatError(
            f"{source}: expected a mapping with 'joints: {{RIG_JOINT: SMPL_H_JOINT, ...}}'."
        )
    unknown = sorted(set(map(str, content)) - set(_MAP_KEYS))
    if unknown:
        raise MotionFormatError(
            f"{source}: unknown key(s) {unknown}; a rig map has {', '.join(_MAP_KEYS)}."
        )
    units = content.get("units")
    if units is not None and units not in UNITS:
        raise MotionFormatError(
            f"{source}: key 'units' is {units!r}, expected one of {', '.join(UNITS)}."
        )
    joints: dict[str, str] = {}
    for rig_joint, smplh_joint in content["joints"].items():
        if smplh_joint not in JOINT_NAMES:
            raise MotionFormatError(
                f"{source}: key 'joints.{rig_joint}' is {smplh_joint!r}, expected an SMPL-H "
                "joint name such as pelvis, left_wrist or left_index1 (docs/formats.md)."
            )
        if smplh_joint in joints.values():
            raise MotionFormatError(
                f"{source}: key 'joints.{rig_joint}': SMPL-H joint {smplh_joint!r} is given "
                "twice; each SMPL-H joint takes one rig joint."
            )
        joints[_bare(str(rig_joint))] = smplh_joint
    name = str(content.get("name", Path(source).stem))
    return RigMap(name=name, joints=joints, source=source, units=units)


def _bare(name: str) -> str:
    """Return a joint name without a namespace prefix (``mixamorig:Hips`` → ``Hips``)."""
    return re.split(r"[:|]", name)[-1]


def _match(bvh: RigBvh, rig_map: RigMap) -> dict[int, int]:
    """Return SMPL-H joint index → rig joint index for the joints ``rig_map`` finds in ``bvh``."""
    exact = {_bare(name): index for index, name in enumerate(bvh.names)}
    folded = {_bare(name).lower(): index for index, name in enumerate(bvh.names)}
    matched = {}
    for rig_joint, smplh_joint in rig_map.joints.items():
        index = exact.get(rig_joint, folded.get(rig_joint.lower()))
        if index is not None:
            matched[JOINT_NAMES.index(smplh_joint)] = index
    # Fingers named as SMPL-H's (what with_fingers adds to rigs whose map names none) are read
    # with any map that does not name those fingers itself.
    used = set(matched.values())
    for joint in range(HAND_JOINTS.start, NUM_JOINTS):
        index = exact.get(JOINT_NAMES[joint])
        if joint not in matched and index is not None and index not in used:
            matched[joint] = index
    return matched


def _choose_map(bvh: RigBvh, rig_map: RigMap | None) -> tuple[RigMap, dict[int, int]]:
    """Return the given map, or the shipped one matching the most body (then all) joints."""
    if rig_map is not None:
        return rig_map, _match(bvh, rig_map)
    candidates = [shipped_rig_map(name) for name in SHIPPED_RIG_MAPS]
    scored = [(rig_map, _match(bvh, rig_map)) for rig_map in candidates]
    best = max(scored, key=lambda pair: (sum(k < 22 for k in pair[1]), len(pair[1])))
    if not best[1]:
        shown = ", ".join(bvh.names[:6])
        raise MotionFormatError(
            f"{bvh.source}: none of the shipped rig maps ({', '.join(SHIPPED_RIG_MAPS)}) "
            f"matches its joint names ({shown}, ...); write a rig map (docs/formats.md) and "
            "pass it with --rig-map."
        )
    return best


@dataclass(frozen=True)
class Retargeting:
    """A BVH rig matched to SMPL-H: the file, the joint match, units and rest alignments.

    Attributes:
        bvh: the parsed file.
        rig_map: the map used.
        rig_joint: SMPL-H joint index → rig joint index, for the mapped joints.
        units: ``"m"``, ``"cm"`` or ``"mm"``; rig lengths divided by ``UNITS[units]`` are metres.
        alignment: ``(52, 3, 3)`` the rest alignment ``Q_k`` of each SMPL-H joint.
        skeleton: the SMPL-H skeleton whose rest pose is aligned to.
    """

    bvh: RigBvh
    rig_map: RigMap
    rig_joint: dict[int, int]
    units: str
    alignment: np.ndarray
    skeleton: Skeleton

    def report(self) -> list[str]:
        """Return what was mapped and what was not, as lines for ``--verbose``."""
        used = set(self.rig_joint.values())
        unmapped = [JOINT_NAMES[k] for k in range(NUM_JOINTS) if k not in self.rig_joint]
        kept = [name for index, name in enumerate(self.bvh.names) if index not in used]
        pairs = ", ".join(
            f"{self.bvh.names[self.rig_joint[k]]}->{JOINT_NAMES[k]}" for k in sorted(self.rig_joint)
        )
        return [
            f"rig map {self.rig_map.name} ({self.rig_map.source}): {len(self.rig_joint)} of "
            f"{NUM_JOINTS} SMPL-H joints mapped: {pairs}",
            f"SMPL-H joints without a rig joint: {', '.join(unmapped) or 'none'}",
            f"rig joints not mapped (kept as they are): {', '.join(kept) or 'none'}",
            f"units: {_UNIT_NAMES[self.units]}",
        ]

    def motion(self, up_axis: str = "auto") -> Motion:
        """Return the rig's motion on SMPL-H (hands too where the rig has fingers).

        ``up_axis``: ``"auto"`` reads it from the body (BVH files are usually Y-up), or
        ``"y"`` / ``"z"``.
        """
        bvh = self.bvh
        local = bvh.local_rotations()
        rig_global, rig_positions = forward_kinematics(
            torch.from_numpy(local),
            torch.from_numpy(bvh.offsets()),
            bvh.parents,
            torch.from_numpy(bvh.root_positions() - bvh.joints[0].offset),
        )
        smplh_global = torch.empty(bvh.num_frames, NUM_JOINTS, 3, 3, dtype=torch.float64)
        alignment = torch.from_numpy(self.alignment)
        for joint in range(NUM_JOINTS):
            if joint in self.rig_joint:
                smplh_global[:, joint] = rig_global[:, self.rig_joint[joint]] @ alignment[joint]
            else:
                smplh_global[:, joint] = smplh_global[:, PARENTS[joint]]
        axis_angles = matrix_to_axis_angle(inverse_kinematics(smplh_global, PARENTS)).numpy()
        pelvis = rig_positions[:, self.rig_joint[0]].numpy() / UNITS[self.units]
        motion = Motion(
            root_translation=pelvis - self.skeleton.offsets[0].double().numpy(),
            root_orient=axis_angles[:, 0],
            body_pose=axis_angles[:, 1:22],
            hand_pose=axis_angles[:, HAND_JOINTS],
            fps=bvh.fps,
            source=bvh.source,
        )
        return with_up_axis(motion, up_axis, _BVH_UP_AXIS)

    def finger_joints(self) -> list[int]:
        """Return the SMPL-H hand joints (22–51) that have a rig joint."""
        return [joint for joint in range(22, NUM_JOINTS) if joint in self.rig_joint]

    def hand_rotations(self, hand_pose: np.ndarray) -> dict[int, np.ndarray]:
        """Return rig joint index → new local rotations ``(frames, 3, 3)`` of its finger joints.

        ``hand_pose`` ``(frames, 30, 3)`` or ``(frames, 90)`` are SMPL-H hand axis-angles; the
        wrists' world rotations are the file's, so every other joint stays as it is.
        """
        bvh = self.bvh
        fingers = self.finger_joints()
        if not fingers:
            raise MotionFormatError(
                f"{bvh.source}: the rig has no finger joints (rig map {self.rig_map.name} finds "
                "none of the SMPL-H hand joints); write the hands to an .npz instead, add finger "
                "joints (with_fingers, --add-fingers), or map the rig's fingers in a rig map "
                "(--rig-map, docs/formats.md)."
            )
        hand_pose = np.asarray(hand_pose, dtype=np.float64).reshape(-1, 30, 3)
        if hand_pose.shape[0] != bvh.num_frames:
            raise ValueError(
                f"{bvh.source}: {hand_pose.shape[0]} frames of hands for a rig of "
                f"{bvh.num_frames} frames."
            )
        local = bvh.local_rotations()
        rig_global = bvh.global_rotations(local)
        hand_local = axis_angle_to_matrix(torch.from_numpy(hand_pose)).numpy()
        smplh_global: dict[int, np.ndarray] = {}
        for wrist in (20, 21):
            smplh_global[wrist] = rig_global[:, self.rig_joint[wrist]] @ self.alignment[wrist]
        for joint in range(22, NUM_JOINTS):
            smplh_global[joint] = smplh_global[PARENTS[joint]] @ hand_local[:, joint - 22]
        targets = {self.rig_joint[j]: smplh_global[j] @ self.alignment[j].T for j in fingers}
        new_local: dict[int, np.ndarray] = {}
        for index, parent in enumerate(bvh.parents):
            if index in targets:
                new_local[index] = np.swapaxes(rig_global[:, parent], -1, -2) @ targets[index]
                rig_global[:, index] = targets[index]
            elif parent >= 0:
                rig_global[:, index] = rig_global[:, parent] @ local[:, index]
        return new_local

    def with_fingers(self) -> Retargeting:
        """Return the retargeting of this rig with SMPL-H's 30 finger joints added to it.

        Under each of the rig's two hand joints go five fingers of three joints each, plus an
        End Site one last segment beyond each fingertip joint. Names: the rig map's names for
        SMPL-H's finger joints where it has them (Mixamo's ``LeftHandIndex1`` ...), else SMPL-H's
        (``left_index1`` ...), with the hand joint's namespace prefix. OFFSETs: the skeleton's
        flat hand, scaled to the rig's units and turned by the wrist's rest alignment, so the new
        hand lies along the rig's forearm. Channels: three rotations in the hand joint's own
        order (``Zrotation Xrotation Yrotation`` when it has none), all zero. Every joint,
        OFFSET, channel and value of the file stays as it was (``RigBvh.with_joints``).

        Raises:
            MotionFormatError: the rig already has finger joints, or a new name is taken.
        """
        if self.finger_joints():
            raise MotionFormatError(
                f"{self.bvh.source}: the rig already has finger joints; write the hands onto "
                "them (write_hands) instead of adding more."
            )
        rig_names = {smplh: rig for rig, smplh in self.rig_map.joints.items()}
        offsets = self.skeleton.offsets.double().numpy()
        added: list[AddedJoint] = []
        names: dict[int, str] = {}
        for wrist, hand_joints in (
            (LEFT_WRIST, LEFT_HAND_JOINTS),
            (RIGHT_WRIST, RIGHT_HAND_JOINTS),
        ):
            hand = self.bvh.joints[self.rig_joint[wrist]]
            prefix = hand.name[: len(hand.name) - len(_bare(hand.name))]
            names[wrist] = hand.name
            order = hand.rotation_order
            if len(order) != 3 or len(set(order)) != 3:
                order = _ADDED_ROTATION_ORDER
            turn = UNITS[self.units] * self.alignment[wrist]
            for joint in range(hand_joints.start, hand_joints.stop):
                smplh_name = JOINT_NAMES[joint]
                names[joint] = prefix + rig_names.get(smplh_name, smplh_name)
                offset = turn @ offsets[joint]
                tip = joint not in PARENTS
                added.append(
                    AddedJoint(
                        name=names[joint],
                        parent=names[PARENTS[joint]],
                        offset=offset,
                        channels=tuple(f"{axis}rotation" for axis in order),
                        end_site=offset if tip else None,
                    )
                )
        bvh = self.bvh.with_joints(added)
        finger_names = {
            _bare(names[j]): JOINT_NAMES[j] for j in range(HAND_JOINTS.start, NUM_JOINTS)
        }
        rig_map = replace(self.rig_map, joints={**self.rig_map.joints, **finger_names})
        rig_joint = _match(bvh, rig_map)
        smplh_rest = self.skeleton.rest_joints().double().numpy()
        return replace(
            self,
            bvh=bvh,
            rig_map=rig_map,
            rig_joint=rig_joint,
            alignment=_alignments(rig_joint, bvh.rest_positions(), smplh_rest),
        )

    def write_hands(self, path: str | Path, motion: Motion) -> None:
        """Write the file back to ``path`` with only the finger joints' rotation channels set to
        ``motion``'s hands (same hierarchy, offsets, channel order, frames and frame time)."""
        self.bvh.write_rotations(path, self.hand_rotations(motion.hand_pose))


def retarget_bvh(
    path: str | Path, rig_map: RigMap | str | Path | None = None, skeleton: Skeleton | None = None
) -> Retargeting:
    """Return the retargeting of the BVH file at ``path`` onto SMPL-H.

    ``rig_map``: a ``RigMap``, a YAML file, or ``None`` to pick a shipped map; ``skeleton``: the
    SMPL-H rest pose aligned to (default ``Skeleton.default()``).

    Raises:
        MotionFormatError: for an unreadable file or map, no map matching, or a required joint
            (pelvis, shoulders, elbows, wrists) without a rig joint.
    """
    bvh = read_rig_bvh(path)
    if rig_map is not None and not isinstance(rig_map, RigMap):
        rig_map = load_rig_map(rig_map)
    rig_map, rig_joint = _choose_map(bvh, rig_map)
    missing = [name for name in _REQUIRED if JOINT_NAMES.index(name) not in rig_joint]
    if missing:
        raise MotionFormatError(
            f"{bvh.source}: no rig joint for SMPL-H {', '.join(missing)} with rig map "
            f"{rig_map.name} ({rig_map.source}); name them in a rig map (docs/formats.md) and "
            "pass it with --rig-map."
        )
    skeleton = Skeleton.default() if skeleton is None else skeleton
    smplh_rest = skeleton.rest_joints().double().numpy()
    rig_rest = bvh.rest_positions()
    units = rig_map.units or _detect_units(bvh.source, rig_joint, rig_rest, smplh_rest)
    return Retargeting(
        bvh=bvh,
        rig_map=rig_map,
        rig_joint=rig_joint,
        units=units,
        alignment=_alignments(rig_joint, rig_rest, smplh_rest),
        skeleton=skeleton,
    )


def load_rig_motion(
    path: str | Path, up_axis: str = "auto", rig_map: RigMap | str | Path | None = None
) -> Motion:
    """Return the motion of the BVH file at ``path`` retargeted onto SMPL-H."""
    return retarget_bvh(path, rig_map).motion(up_axis)


def write_bvh_hands(
    source: str | Path,
    motion: Motion,
    path: str | Path,
    rig_map: RigMap | str | Path | None = None,
    add_fingers: bool = False,
) -> None:
    """Write the BVH file ``source`` to ``path`` with its finger channels set to ``motion``'s hands.

    ``add_fingers``: the rig has no finger joints; add SMPL-H's (``Retargeting.with_fingers``).
    """
    retargeting = retarget_bvh(source, rig_map)
    if add_fingers:
        retargeting = retargeting.with_fingers()
    retargeting.write_hands(path, motion)


def _mapped_descendants(joint: int, rig_joint: dict[int, int]) -> list[int]:
    """Return the nearest mapped SMPL-H joints below ``joint``, one per branch."""
    found = []
    for child in (c for c, p in enumerate(PARENTS) if p == joint):
        found += [child] if child in rig_joint else _mapped_descendants(child, rig_joint)
    return found


def _alignments(
    rig_joint: dict[int, int], rig_rest: np.ndarray, smplh_rest: np.ndarray
) -> np.ndarray:
    """Return ``(52, 3, 3)`` rotations taking SMPL-H rest bone directions to the rig's."""
    import roma  # here, not at the top: importing roma imports torch._dynamo (seconds)

    alignment = np.broadcast_to(np.eye(3), (NUM_JOINTS, 3, 3)).copy()
    for joint in range(NUM_JOINTS):
        inherited = alignment[PARENTS[joint]] if joint > 0 else np.eye(3)
        children = _mapped_descendants(joint, rig_joint) if joint in rig_joint else []
        if not children:
            alignment[joint] = inherited
            continue
        smplh = _unit(smplh_rest[children] - smplh_rest[joint])
        rig = _unit(rig_rest[[rig_joint[c] for c in children]] - rig_rest[rig_joint[joint]])
        singular = np.linalg.svd(rig, compute_uv=False)
        if len(children) > 1 and singular[1] > 1e-3 * singular[0]:
            best = roma.rigid_vectors_registration(torch.from_numpy(smplh), torch.from_numpy(rig))
            alignment[joint] = best.numpy()
        else:
            turned = inherited @ smplh.mean(0)
            alignment[joint] = _smallest_rotation(turned, rig.mean(0)) @ inherited
    return alignment


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-12)


def _smallest_rotation(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Return the rotation ``(3, 3)`` of least angle taking direction ``source`` to ``target``."""
    source, target = _unit(source), _unit(target)
    axis = np.cross(source, target)
    angle = math.atan2(float(np.linalg.norm(axis)), float(source @ target))
    if np.linalg.norm(axis) < 1e-12:
        if angle < 1.0:
            return np.eye(3)
        helper = np.eye(3)[int(np.argmin(np.abs(source)))]
        axis = np.cross(source, helper)
    rotation_vector = torch.from_numpy(_unit(axis) * angle)
    return axis_angle_to_matrix(rotation_vector).numpy()


def _detect_units(
    source: str, rig_joint: dict[int, int], rig_rest: np.ndarray, smplh_rest: np.ndarray
) -> str:
    """Return the units whose scale is closest to the rig's bone lengths over SMPL-H's."""
    rig_length = smplh_length = 0.0
    for joint in rig_joint:
        parent = PARENTS[joint]
        while parent > 0 and parent not in rig_joint:
            parent = PARENTS[parent]
        if joint < 22 and parent >= 0 and parent in rig_joint:
            rig_length += float(
                np.linalg.norm(rig_rest[rig_joint[joint]] - rig_rest[rig_joint[parent]])
            )
            smplh_length += float(np.linalg.norm(smplh_rest[joint] - smplh_rest[parent]))
    ratio = rig_length / smplh_length if smplh_length > 0 else 0.0
    if ratio <= 0:
        raise MotionFormatError(
            f"{source}: the rig's rest pose has no bone lengths (all OFFSETs 0)."
        )
    units = min(UNITS, key=lambda name: abs(math.log(ratio / UNITS[name])))
    if abs(math.log(ratio / UNITS[units])) > math.log(3.0):
        raise MotionFormatError(
            f"{source}: the rig is {ratio:.3g} times the size of an SMPL-H body in metres, not "
            "clearly metres, centimetres or millimetres; set 'units:' in a rig map (--rig-map)."
        )
    return units
