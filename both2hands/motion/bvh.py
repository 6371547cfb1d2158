"""BVH export of SMPL-H motions, and a small strict BVH reader.

Conventions of ``save_bvh``:

- 52 joints named as ``both2hands.geometry.JOINT_NAMES``, written depth-first (children in SMPL-H
  index order), so the channel columns follow that order, not the SMPL-H index order.
- Units: metres, as everywhere in both2hands (tools that expect centimetres: scale by 100).
- Offsets: the skeleton's rest offsets; the root's OFFSET is ``0 0 0`` and its position channels
  hold the actual pelvis position ``trans + skeleton.offsets[0]``, which reads the same whether a
  tool adds the root OFFSET to its position channels or not.
- Rotations: ``Zrotation Yrotation Xrotation`` in degrees, i.e. ``R = Rz @ Ry @ Rx`` (intrinsic
  Z, then Y, then X), the joint's rotation relative to its parent.
- Each leaf joint (feet, head, fingertips) gets an ``End Site`` one more bone length along its own
  offset.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np
import torch

from both2hands.files import atomic_write
from both2hands.geometry import JOINT_NAMES, PARENTS, Skeleton
from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError
from both2hands.motion.limits import (
    MAX_BVH_BYTES,
    MAX_BVH_DEPTH,
    MAX_BVH_JOINTS,
    check_file_size,
    check_frame_rate,
    check_length,
)
from both2hands.motion.motion import Motion

__all__ = ["BVH_ROTATION_ORDER", "BvhMotion", "load_bvh", "save_bvh"]

BVH_ROTATION_ORDER = "ZYX"
_POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_DIGITS = 9


@dataclass(frozen=True)
class BvhMotion:
    """The content of a BVH file, joints in file (depth-first) order, in the file's units.

    Attributes:
        names: ``J`` joint names (End Sites are not joints).
        parents: ``J`` parent indices into ``names``, ``-1`` for the root.
        offsets: ``(J, 3)`` each joint's OFFSET from its parent (the root's as written).
        fps: frames per second, ``1 / Frame Time``.
        rotations: ``(frames, J, 3, 3)`` rotation of each joint relative to its parent.
        root_positions: ``(frames, 3)`` the root's position channels.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    fps: float
    rotations: np.ndarray
    root_positions: np.ndarray


def save_bvh(path: str | Path, motion: Motion, skeleton: Skeleton | None = None) -> None:
    """Write ``motion`` to ``path`` as a 52-joint SMPL-H BVH in metres, atomically.

    ``skeleton`` gives the rest offsets (default: ``Skeleton.default()``); the conventions are in
    this module's docstring.
    """
    skeleton = Skeleton.default() if skeleton is None else skeleton
    offsets = skeleton.offsets.detach().cpu().numpy().astype(np.float64)
    order = _depth_first_order()
    hierarchy = ["HIERARCHY", *_joint_lines(0, offsets)]
    header = ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {1.0 / motion.fps!r}"]
    import roma  # here, not at the top: importing roma imports torch._dynamo (seconds)

    angles = roma.rotmat_to_euler(
        BVH_ROTATION_ORDER, motion.local_rotations(torch.float64), degrees=True
    ).numpy()
    pelvis = motion.root_translation + offsets[0]
    frames = np.concatenate((pelvis, angles[:, order].reshape(motion.num_frames, -1)), axis=1)
    table = io.StringIO()
    np.savetxt(table, frames, fmt=f"%.{_DIGITS}f")
    text = "\n".join((*hierarchy, *header)) + "\n" + table.getvalue()
    with atomic_write(Path(path)) as file:
        file.write(text.encode("ascii"))


def load_bvh(path: str | Path) -> BvhMotion:
    """Return the joints, offsets, frame rate, local rotations and root positions of a BVH file.

    Strict: the root must have the three position channels and three rotation channels, every other
    joint exactly three rotation channels, and each frame line one value per channel.

    Raises:
        MotionFormatError: naming the file and line for anything else (``MotionFileNotFoundError``
            if missing).
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFileNotFoundError(f"{path}: no such file (expected a .bvh).")
    check_file_size(path, MAX_BVH_BYTES, "a BVH file")
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    motion_line = next((n for n, line in enumerate(lines) if line.strip() == "MOTION"), None)
    if motion_line is None:
        raise MotionFormatError(f"{path}: no MOTION line; not a BVH file.")
    joints = _HierarchyReader(str(path), lines[:motion_line]).read()
    channels = sum(len(joint.channels) for joint in joints)
    fps, values = _read_motion(str(path), lines, motion_line, channels)
    check_frame_rate(str(path), fps, "the frame rate (1 / Frame Time)")
    check_length(str(path), len(values), fps)
    return _assemble(joints, fps, values)


def _depth_first_order() -> list[int]:
    """Return the SMPL-H joint indices in the order ``save_bvh`` writes them."""
    order, stack = [], [0]
    while stack:
        joint = stack.pop()
        order.append(joint)
        stack.extend(reversed(_children(joint)))
    return order


def _children(joint: int) -> list[int]:
    return [child for child, parent in enumerate(PARENTS) if parent == joint]


def _joint_lines(joint: int, offsets: np.ndarray) -> list[str]:
    """Return the BVH hierarchy block of ``joint`` and its subtree, children indented."""
    rotations = " ".join(f"{axis}rotation" for axis in BVH_ROTATION_ORDER)
    if joint == 0:
        head = [f"ROOT {JOINT_NAMES[0]}", "{", f"  OFFSET {_vector(np.zeros(3))}"]
        head.append(f"  CHANNELS 6 {' '.join(_POSITION_CHANNELS)} {rotations}")
    else:
        head = [f"JOINT {JOINT_NAMES[joint]}", "{", f"  OFFSET {_vector(offsets[joint])}"]
        head.append(f"  CHANNELS 3 {rotations}")
    body = [line for child in _children(joint) for line in _joint_lines(child, offsets)]
    if not body:
        body = ["End Site", "{", f"  OFFSET {_vector(offsets[joint])}", "}"]
    return [*head, *("  " + line for line in body), "}"]


def _vector(values: np.ndarray) -> str:
    return " ".join(f"{value:.{_DIGITS}f}" for value in values)


@dataclass
class _Joint:
    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[str, ...]


class TokenReader:
    """What the BVH parsers share: reading an expected keyword or a number from the token stream
    (a parser gives ``_next(what)`` and ``_fail(message)``)."""

    def _expect(self, expected: str) -> None:
        token = self._next(repr(expected))
        if token != expected:
            self._fail(f"expected {expected!r}, found {token!r}")

    def _number(self) -> float:
        token = self._next("a number")
        try:
            return float(token)
        except ValueError:
            self._fail(f"expected a number, found {token!r}")


class _HierarchyReader(TokenReader):
    """Reads the HIERARCHY section token by token, keeping line numbers for error messages."""

    def __init__(self, source: str, lines: list[str]) -> None:
        self.source = source
        self.tokens = [
            (token, number) for number, line in enumerate(lines, start=1) for token in line.split()
        ]
        self.position = 0
        self.joints: list[_Joint] = []
        self.depth = 0

    def read(self) -> list[_Joint]:
        """Return the joints in file order; the section must be exactly one ROOT block."""
        self._expect("HIERARCHY")
        self._expect("ROOT")
        self._joint(parent=-1)
        if self.position != len(self.tokens):
            self._fail(
                f"expected MOTION after the ROOT block, found {self.tokens[self.position][0]!r}"
            )
        return self.joints

    def _joint(self, parent: int) -> None:
        index = len(self.joints)
        if index >= MAX_BVH_JOINTS or self.depth >= MAX_BVH_DEPTH:
            self._fail(
                f"more than {MAX_BVH_JOINTS} joints or nested deeper than {MAX_BVH_DEPTH} levels"
            )
        self.depth += 1
        name = self._next("a joint name")
        self._expect("{")
        self._expect("OFFSET")
        offset = (self._number(), self._number(), self._number())
        self._expect("CHANNELS")
        count = self._count()
        joint = _Joint(name, parent, offset, tuple(self._next("a channel") for _ in range(count)))
        self._check_channels(joint, is_root=parent == -1)
        self.joints.append(joint)
        while (token := self._next("JOINT, End Site or '}'")) != "}":
            if token == "JOINT":
                self._joint(parent=index)
            elif token == "End":
                self._end_site()
            else:
                self._fail(f"expected JOINT, End Site or '}}', found {token!r}")
        self.depth -= 1

    def _end_site(self) -> None:
        for token in ("Site", "{", "OFFSET"):
            self._expect(token)
        for _ in range(3):
            self._number()
        self._expect("}")

    def _check_channels(self, joint: _Joint, is_root: bool) -> None:
        """Raise unless ``joint`` has X/Y/Z rotations once each, plus X/Y/Z positions if root."""
        positions = sorted(c for c in joint.channels if c in _POSITION_CHANNELS)
        rotations = sorted(c for c in joint.channels if c not in _POSITION_CHANNELS)
        if rotations != list(_ROTATION_CHANNELS):
            self._fail(
                f"joint {joint.name!r} has channels {joint.channels}, expected "
                "Xrotation, Yrotation and Zrotation once each"
            )
        if positions != (list(_POSITION_CHANNELS) if is_root else []):
            rule = "the root needs Xposition, Yposition, Zposition once each"
            rule = rule if is_root else "only the root may have position channels"
            self._fail(f"joint {joint.name!r} has channels {joint.channels}; {rule}")

    def _next(self, what: str) -> str:
        if self.position >= len(self.tokens):
            line = self.tokens[-1][1] if self.tokens else 1
            raise MotionFormatError(
                f"{self.source}: line {line}: expected {what}, found the end of HIERARCHY."
            )
        self.position += 1
        return self.tokens[self.position - 1][0]

    def _count(self) -> int:
        token = self._next("a channel count")
        if not token.isdigit():
            self._fail(f"expected a channel count, found {token!r}")
        return int(token)

    def _fail(self, message: str) -> NoReturn:
        """Raise ``MotionFormatError`` at the line of the last token read."""
        line = self.tokens[max(self.position - 1, 0)][1] if self.tokens else 1
        raise MotionFormatError(f"{self.source}: line {line}: {message}.")


def _read_motion(
    source: str, lines: list[str], motion_line: int, channels: int
) -> tuple[float, np.ndarray]:
    """Return the frame rate and the ``(frames, channels)`` values after the MOTION line."""
    frames_line, time_line = motion_line + 1, motion_line + 2
    frames = _header_value(source, lines, frames_line, "Frames:")
    frame_time = _header_value(source, lines, time_line, "Frame Time:")
    if not (frames.is_integer() and frames >= 1):
        raise MotionFormatError(
            f"{source}: line {frames_line + 1}: expected at least 1 frame, got {frames:g}."
        )
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise MotionFormatError(
            f"{source}: line {time_line + 1}: Frame Time must be positive, got {frame_time:g}."
        )
    rows = [(n, line.split()) for n, line in enumerate(lines[time_line + 1 :], start=time_line + 2)]
    rows = [(n, row) for n, row in rows if row]
    if len(rows) != frames:
        raise MotionFormatError(
            f"{source}: 'Frames: {frames:g}' but {len(rows)} frame lines follow."
        )
    for number, row in rows:
        if len(row) != channels:
            raise MotionFormatError(
                f"{source}: line {number}: {len(row)} values, expected {channels}, one per channel."
            )
    try:
        values = np.array([row for _, row in rows], dtype=np.float64)
    except ValueError as error:
        raise MotionFormatError(f"{source}: frame values must be numbers ({error}).") from error
    if not np.isfinite(values).all():
        bad_row = rows[int(np.argwhere(~np.isfinite(values))[0, 0])][0]
        raise MotionFormatError(f"{source}: line {bad_row}: NaN or Inf in the frame values.")
    return 1.0 / frame_time, values


def _header_value(source: str, lines: list[str], index: int, label: str) -> float:
    """Return the number after ``label`` on line ``index`` (0-based) or raise naming the line."""
    line = lines[index].strip() if index < len(lines) else ""
    value = line[len(label) :].strip() if line.startswith(label) else ""
    try:
        return float(value)
    except ValueError:
        raise MotionFormatError(
            f"{source}: line {index + 1}: expected '{label} <number>', found {line!r}."
        ) from None


def _assemble(joints: list[_Joint], fps: float, values: np.ndarray) -> BvhMotion:
    """Return the ``BvhMotion`` of parsed joints and their ``(frames, channels)`` values."""
    import roma  # here, not at the top: importing roma imports torch._dynamo (seconds)

    frames = values.shape[0]
    rotations = np.empty((frames, len(joints), 3, 3))
    root_positions = np.zeros((frames, 3))
    column = 0
    for index, joint in enumerate(joints):
        block = values[:, column : column + len(joint.channels)]
        column += len(joint.channels)
        names = [c for c in joint.channels if c in _ROTATION_CHANNELS]
        angles = torch.from_numpy(block[:, [joint.channels.index(c) for c in names]])
        order = "".join(c[0] for c in names)
        rotations[:, index] = roma.euler_to_rotmat(order, angles, degrees=True).numpy()
        for axis, name in enumerate(_POSITION_CHANNELS):
            if name in joint.channels:
                root_positions[:, axis] = block[:, joint.channels.index(name)]
    return BvhMotion(
        names=tuple(joint.name for joint in joints),
        parents=tuple(joint.parent for joint in joints),
        offsets=np.array([joint.offset for joint in joints]),
        fps=fps,
        rotations=rotations,
        root_positions=root_positions,
    )
