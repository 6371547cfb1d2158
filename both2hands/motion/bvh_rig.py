"""BVH files of any rig: a general reader that keeps the file's text, and a writer that changes
only chosen joints' rotation channels and leaves every other character as it was.

What the reader accepts: any hierarchy (one ROOT), channels in any order and count per joint
(``Xposition`` ... ``Zrotation``, each at most once), End Sites, CRLF or LF line ends, tabs. A
``Frames:`` count that disagrees with the frame lines is reported with a warning and the lines
are used. Every problem raises one ``MotionFormatError`` naming the file, the line and what was
expected.

Conventions:

- A joint's rotation is the product of its rotation channels in the order they are listed, in
  degrees: ``CHANNELS 3 Zrotation Xrotation Yrotation`` is ``R = Rz @ Rx @ Ry``, relative to its
  parent. With every channel at zero each joint's frame is aligned with the world (the rest pose
  is given by the OFFSETs alone).
- The root's position channels are its world position (as Blender and MotionBuilder read them);
  a root without them sits at its OFFSET. Position channels of other joints are kept in the file
  but not used for the skeleton (their OFFSET is).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np
import torch

from both2hands.files import atomic_write
from both2hands.geometry import forward_kinematics
from both2hands.motion.bvh import TokenReader
from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError
from both2hands.motion.limits import (
    MAX_BVH_BYTES,
    MAX_BVH_DEPTH,
    MAX_BVH_JOINTS,
    check_file_size,
    check_frame_rate,
    check_length,
)

__all__ = ["AddedJoint", "RigBvh", "RigJoint", "read_rig_bvh"]

_AXES = "XYZ"
_CHANNEL_NAMES = {f"{axis}{kind}".lower(): f"{axis}{kind}" for axis in _AXES for kind in ("position", "rotation")}  # fmt: skip
_TOKEN = re.compile(r"\S+")
_DIGITS = 6
# Added joints' OFFSETs get more digits: in a rig in metres their rest directions, which the
# wrists' rest alignment is fitted to when the file is read back, stay as computed.
_OFFSET_DIGITS = 8


@dataclass(frozen=True)
class RigJoint:
    """One joint of a BVH hierarchy.

    Attributes:
        name: the name as written (namespace prefix included).
        parent: index of the parent joint in file order, ``-1`` for the root.
        offset: ``(3,)`` OFFSET from the parent, in the file's units.
        channels: channel names in file order, e.g. ``("Zrotation", "Xrotation", "Yrotation")``.
        column: the column of the joint's first channel in a frame line.
        line: the line of the joint's name (1-based), for messages.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    column: int
    line: int

    @property
    def rotation_order(self) -> str:
        """Return the axes of the rotation channels in file order, e.g. ``"ZXY"``."""
        return "".join(channel[0] for channel in self.channels if channel.endswith("rotation"))


@dataclass(frozen=True)
class AddedJoint:
    """A joint to add to a BVH hierarchy (``RigBvh.with_joints``).

    Attributes:
        name: the new joint's name, unique in the file.
        parent: the name of its parent: a joint of the file or an added joint listed before it.
        offset: ``(3,)`` OFFSET from the parent, in the file's units.
        channels: its channel names, e.g. ``("Zrotation", "Xrotation", "Yrotation")``.
        end_site: ``(3,)`` the OFFSET of an End Site under it, or ``None`` for none.
    """

    name: str
    parent: str
    offset: np.ndarray
    channels: tuple[str, ...]
    end_site: np.ndarray | None = None


@dataclass(frozen=True)
class RigBvh:
    """A parsed BVH file: the hierarchy, the frame values and the text to write it back.

    Attributes:
        source: the file, for messages.
        joints: the joints in file (depth-first) order, each parent before its children.
        frame_time: seconds per frame as written.
        values: ``(frames, channels)`` float64 channel values.
        lines: every line of the file, line ends kept (``Frames:`` corrected to the frame lines).
        frame_lines: ``frames`` indices into ``lines`` of the frame lines.
    """

    source: str
    joints: tuple[RigJoint, ...]
    frame_time: float
    values: np.ndarray
    lines: tuple[str, ...]
    frame_lines: tuple[int, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Return the joint names in file order."""
        return tuple(joint.name for joint in self.joints)

    @property
    def parents(self) -> tuple[int, ...]:
        """Return each joint's parent index, ``-1`` for the root."""
        return tuple(joint.parent for joint in self.joints)

    @property
    def fps(self) -> float:
        """Return the frame rate, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    @property
    def num_frames(self) -> int:
        """Return the number of frames."""
        return int(self.values.shape[0])

    def offsets(self) -> np.ndarray:
        """Return the OFFSETs ``(J, 3)``."""
        return np.stack([joint.offset for joint in self.joints])

    def rest_positions(self) -> np.ndarray:
        """Return the joint positions ``(J, 3)`` with every channel at zero (root at its OFFSET)."""
        positions = self.offsets()
        for index, joint in enumerate(self.joints):
            if joint.parent >= 0:
                positions[index] = positions[joint.parent] + joint.offset
        return positions

    def local_rotations(self) -> np.ndarray:
        """Return each joint's rotation relative to its parent ``(frames, J, 3, 3)``."""
        rotations = np.broadcast_to(np.eye(3), (self.num_frames, len(self.joints), 3, 3)).copy()
        for index, joint in enumerate(self.joints):
            for offset, channel in enumerate(joint.channels):
                if channel.endswith("rotation"):
                    angles = np.radians(self.values[:, joint.column + offset])
                    axis = _axis_rotations(_AXES.index(channel[0]), angles)
                    rotations[:, index] = rotations[:, index] @ axis
        return rotations

    def root_positions(self) -> np.ndarray:
        """Return the root's world position ``(frames, 3)``: its position channels, else OFFSET."""
        root = self.joints[0]
        positions = np.broadcast_to(root.offset, (self.num_frames, 3)).copy()
        for offset, channel in enumerate(root.channels):
            if channel.endswith("position"):
                positions[:, _AXES.index(channel[0])] = self.values[:, root.column + offset]
        return positions

    def global_rotations(self, local_rotations: np.ndarray | None = None) -> np.ndarray:
        """Return world rotations ``(frames, J, 3, 3)`` of ``local_rotations`` (default the file's)."""
        local = self.local_rotations() if local_rotations is None else local_rotations
        offsets = torch.from_numpy(self.offsets())
        rotations, _ = forward_kinematics(torch.from_numpy(local), offsets, self.parents)
        return rotations.numpy()

    def text_with_rotations(self, rotations: dict[int, np.ndarray]) -> str:
        """Return the file's text with the rotation channels of some joints rewritten.

        ``rotations`` maps a joint index to its new local rotations ``(frames, 3, 3)``; each is
        written as Euler angles in degrees in the joint's own channel order. Every other character
        of the file stays as it was. A joint needs three rotation channels on distinct axes.
        """
        import roma  # here, not at the top: importing roma imports torch._dynamo (seconds)

        lines = list(self.lines)
        columns: list[int] = []
        blocks: list[np.ndarray] = []
        for index, matrices in rotations.items():
            joint = self.joints[index]
            order = joint.rotation_order
            if len(order) != 3 or len(set(order)) != 3:
                raise MotionFormatError(
                    f"{self.source}: line {joint.line}: joint {joint.name!r} has channels "
                    f"{' '.join(joint.channels)}; writing its rotation needs Xrotation, "
                    "Yrotation and Zrotation."
                )
            angles = roma.rotmat_to_euler(order, torch.from_numpy(matrices), degrees=True)
            columns += [
                joint.column + k for k, c in enumerate(joint.channels) if c.endswith("rotation")
            ]
            blocks.append(angles.numpy())
        if not columns:
            return "".join(lines)
        table = np.concatenate(blocks, axis=1)
        for frame, line_index in enumerate(self.frame_lines):
            replacements = dict(zip(columns, table[frame], strict=True))
            lines[line_index] = _replace_tokens(lines[line_index], replacements)
        return "".join(lines)

    def with_joints(self, added: Sequence[AddedJoint]) -> RigBvh:
        """Return this file with the ``added`` joints in its hierarchy, their channels 0 in every frame.

        Every character of the file stays as it was: each added subtree is written as new lines
        before the closing brace of its parent's block (after the parent's own children, in the
        parent's indentation and line ends), and its channel values are inserted into each frame
        line at the columns that order gives them (after the parent's subtree).
        """
        known = set(self.names)
        for joint in added:
            if joint.name in known:
                raise MotionFormatError(
                    f"{self.source}: cannot add joint {joint.name!r}: the name is taken."
                )
            if joint.parent not in known:
                raise ValueError(
                    f"{self.source}: the parent {joint.parent!r} of added joint {joint.name!r} is "
                    "neither a joint of the file nor an added joint listed before it."
                )
            known.add(joint.name)
        index = {name: k for k, name in enumerate(self.names)}
        tops = [joint for joint in added if joint.parent in index]
        lines = list(self.lines)
        hierarchy_edits: dict[int, list[tuple[int, list[str]]]] = {}
        value_edits: list[tuple[int, int, int, int]] = []  # column, brace line, offset, count
        for top in tops:
            parent = index[top.parent]
            line, at = _closing_brace(self.source, lines, self.joints[parent])
            indent = _indentation(lines, self.joints[parent])
            hierarchy_edits.setdefault(line, []).append((at, _joint_block(top, added, indent)))
            count = sum(len(joint.channels) for joint in _subtree(top, added))
            value_edits.append((self._subtree_end(parent), line, at, count))
        for line, edits in hierarchy_edits.items():
            lines[line] = _insert_blocks(lines[line], edits)
        # At a shared column the values go in the order their blocks have in the file (stable).
        value_edits.sort(key=lambda edit: edit[:3])
        columns = [(column, count) for column, _, _, count in value_edits]
        for line in self.frame_lines:
            lines[line] = _insert_values(lines[line], columns)
        return _parse(self.source, lines)

    def _subtree_end(self, joint: int) -> int:
        """Return the frame column after the channels of ``joint`` and its descendants."""
        last = joint
        for index in range(joint + 1, len(self.joints)):
            ancestor = self.joints[index].parent
            while ancestor > joint:
                ancestor = self.joints[ancestor].parent
            if ancestor != joint:
                break
            last = index
        return self.joints[last].column + len(self.joints[last].channels)

    def write_rotations(self, path: str | Path, rotations: dict[int, np.ndarray]) -> None:
        """Write ``text_with_rotations(rotations)`` to ``path``, atomically."""
        text = self.text_with_rotations(rotations)
        with atomic_write(Path(path)) as file:
            file.write(text.encode("utf-8", errors="surrogateescape"))


def _axis_rotations(axis: int, angles: np.ndarray) -> np.ndarray:
    """Return rotations ``(frames, 3, 3)`` by ``angles`` ``(frames,)`` radians about axis 0/1/2."""
    first, second = (axis + 1) % 3, (axis + 2) % 3
    cos, sin = np.cos(angles), np.sin(angles)
    rotations = np.zeros((len(angles), 3, 3))
    rotations[:, axis, axis] = 1.0
    rotations[:, first, first] = rotations[:, second, second] = cos
    rotations[:, first, second], rotations[:, second, first] = -sin, sin
    return rotations


def _replace_tokens(line: str, replacements: dict[int, float]) -> str:
    """Return ``line`` with its whitespace-separated tokens at the given columns replaced."""
    pieces, end = [], 0
    for column, match in enumerate(_TOKEN.finditer(line)):
        if column in replacements:
            pieces += [line[end : match.start()], f"{replacements[column]:.{_DIGITS}f}"]
            end = match.end()
    return "".join(pieces) + line[end:]


def _subtree(top: AddedJoint, added: Sequence[AddedJoint]) -> list[AddedJoint]:
    """Return ``top`` and its added descendants, depth-first in the order they are listed."""
    children = [joint for joint in added if joint.parent == top.name]
    return [top] + [joint for child in children for joint in _subtree(child, added)]


def _joint_block(
    joint: AddedJoint, added: Sequence[AddedJoint], indent: tuple[str, str]
) -> list[str]:
    """Return the lines (no line ends) of ``joint``'s block, ``indent`` = (its own, one level)."""
    outer, step = indent
    inner = outer + step

    def numbers(vector: np.ndarray) -> str:
        return " ".join(f"{value:.{_OFFSET_DIGITS}f}" for value in vector)

    lines = [f"{outer}JOINT {joint.name}", f"{outer}{{", f"{inner}OFFSET {numbers(joint.offset)}"]
    lines.append(f"{inner}CHANNELS {len(joint.channels)} {' '.join(joint.channels)}")
    for child in (other for other in added if other.parent == joint.name):
        lines += _joint_block(child, added, (inner, step))
    if joint.end_site is not None:
        end_site = f"{inner}{step}OFFSET {numbers(joint.end_site)}"
        lines += [f"{inner}End Site", f"{inner}{{", end_site, f"{inner}}}"]
    return [*lines, f"{outer}}}"]


def _closing_brace(source: str, lines: list[str], joint: RigJoint) -> tuple[int, int]:
    """Return the line index and character offset of the ``}`` that closes ``joint``'s block."""
    depth, named = 0, False
    for number in range(joint.line - 1, len(lines)):
        for match in _TOKEN.finditer(lines[number]):
            token = match.group()
            if not named:
                named = token == joint.name
            elif token == "{":
                depth += 1
            elif token == "}":
                depth -= 1
                if depth == 0:
                    return number, match.start()
    raise MotionFormatError(f"{source}: line {joint.line}: no '}}' closes joint {joint.name!r}.")


def _indentation(lines: list[str], joint: RigJoint) -> tuple[str, str]:
    """Return the indentation of ``joint``'s children and one level of the file's indentation."""
    line = lines[joint.line - 1]
    own = line[: len(line) - len(line.lstrip())]
    offset_line = next(
        (text for text in lines[joint.line - 1 :] if text.split()[:1] == ["OFFSET"]), ""
    )
    inner = offset_line[: len(offset_line) - len(offset_line.lstrip())]
    step = inner[len(own) :] if inner.startswith(own) and len(inner) > len(own) else "\t"
    return own + step, step


def _line_end(line: str) -> str:
    return line[len(line.rstrip("\r\n")) :] or "\n"


def _insert_blocks(line: str, edits: list[tuple[int, list[str]]]) -> str:
    """Return ``line`` with each edit's block lines put before the brace at the edit's offset."""
    newline = _line_end(line)
    pieces, end = [], 0
    for at, block in sorted(edits, key=lambda edit: edit[0]):
        text = "".join(part + newline for part in block)
        if line[:at].strip():  # text before the brace on its line: break the line there
            text = newline + text
        else:  # the brace starts its line: the block goes before the line's indentation
            at = 0
        pieces += [line[end:at], text]
        end = at
    return "".join(pieces) + line[end:]


def _insert_values(line: str, edits: list[tuple[int, int]]) -> str:
    """Return a frame ``line`` with ``count`` zeros inserted before token ``column`` of each edit."""
    tokens = list(_TOKEN.finditer(line))
    separator = line[tokens[0].end() : tokens[1].start()] if len(tokens) > 1 else " "
    pieces, end = [], 0
    for column, count in edits:
        values = separator.join([f"{0.0:.{_DIGITS}f}"] * count)
        if column == 0:
            at, text = tokens[0].start(), values + separator
        else:
            at, text = tokens[column - 1].end(), separator + values
        pieces += [line[end:at], text]
        end = at
    return "".join(pieces) + line[end:]


def read_rig_bvh(path: str | Path) -> RigBvh:
    """Return the parsed BVH file at ``path`` (any rig; see this module's docstring).

    Raises:
        MotionFormatError: one message naming the file, the line and what was expected
            (``MotionFileNotFoundError`` if the file is missing).
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFileNotFoundError(f"{path}: no such file (expected a .bvh).")
    check_file_size(path, MAX_BVH_BYTES, "a BVH file")
    text = path.read_bytes().decode("utf-8", errors="surrogateescape")
    return _parse(str(path), text.splitlines(keepends=True))


def _parse(source: str, lines: list[str]) -> RigBvh:
    """Return the parsed BVH of ``lines`` (line ends kept); ``source`` names it in messages."""
    # Only the hierarchy and the MOTION header are read token by token; the frames line by line.
    header_end = next((n for n, line in enumerate(lines) if "Time:" in line), len(lines) - 1)
    reader = _Reader(source, lines[: header_end + 1])
    joints = reader.hierarchy()
    frames_at, declared, time_at, frame_time = reader.motion_header()
    check_frame_rate(source, 1.0 / frame_time, "the frame rate (1 / Frame Time)")
    frame_lines, values = _frame_values(source, lines, time_at + 1, joints)
    check_length(source, len(frame_lines), 1.0 / frame_time)
    if declared != len(frame_lines):
        warnings.warn(
            f"{source}: line {frames_at + 1}: 'Frames: {declared}' but {len(frame_lines)} frame "
            f"lines follow; using the {len(frame_lines)} lines.",
            stacklevel=3,
        )
        lines[frames_at] = re.sub(
            r"(Frames:\s*)\S+", rf"\g<1>{len(frame_lines)}", lines[frames_at], count=1
        )
    return RigBvh(
        source=source,
        joints=tuple(joints),
        frame_time=frame_time,
        values=values,
        lines=tuple(lines),
        frame_lines=tuple(frame_lines),
    )


class _Reader(TokenReader):
    """Reads the HIERARCHY and the MOTION header token by token, keeping line numbers."""

    def __init__(self, source: str, lines: list[str]) -> None:
        self.source = source
        self.tokens = [
            (token, number) for number, line in enumerate(lines) for token in line.split()
        ]
        self.position = 0
        self.joints: list[RigJoint] = []
        self.columns = 0
        self.depth = 0

    def hierarchy(self) -> list[RigJoint]:
        """Return the joints of the one ROOT block, in file order."""
        self._expect("HIERARCHY")
        self._expect("ROOT")
        self._joint(parent=-1)
        token = self._next("MOTION after the ROOT block")
        if token != "MOTION":
            self._fail(f"expected MOTION after the ROOT block (one ROOT per file), found {token!r}")
        return self.joints

    def motion_header(self) -> tuple[int, int, int, float]:
        """Return the 0-based lines and values of ``Frames: N`` and ``Frame Time: T``."""
        self._expect("Frames:")
        frames = self._next("the number of frames")
        if not frames.isdigit():
            self._fail(f"expected the number of frames after 'Frames:', found {frames!r}")
        frames_at = self._line()
        self._expect("Frame")
        self._expect("Time:")
        frame_time = self._number()
        if not (np.isfinite(frame_time) and frame_time > 0):
            self._fail(f"expected a positive Frame Time in seconds, found {frame_time:g}")
        return frames_at, int(frames), self._line(), frame_time

    def _joint(self, parent: int) -> None:
        index, line = len(self.joints), self._line() + 1
        if index >= MAX_BVH_JOINTS or self.depth >= MAX_BVH_DEPTH:
            self._fail(
                f"more than {MAX_BVH_JOINTS} joints or nested deeper than {MAX_BVH_DEPTH} levels"
            )
        self.depth += 1
        name = self._next("a joint name")
        if name in {joint.name for joint in self.joints}:
            self._fail(f"joint name {name!r} appears twice; joint names must be unique")
        self._expect("{")
        self._expect("OFFSET")
        offset = np.array([self._number(), self._number(), self._number()])
        channels: tuple[str, ...] = ()
        token = self._next("CHANNELS, JOINT, End Site or '}'")
        if token == "CHANNELS":
            channels = self._channels(name)
            token = self._next("JOINT, End Site or '}'")
        self.joints.append(RigJoint(name, parent, offset, channels, self.columns, line))
        self.columns += len(channels)
        while token != "}":
            if token == "JOINT":
                self._joint(parent=index)
            elif token == "End":
                self._end_site()
            elif token.lower() in _CHANNEL_NAMES:
                self._fail(
                    f"joint {name!r} lists more channel names than its 'CHANNELS "
                    f"{len(channels)}' (found {token!r}); the count must match the names"
                )
            else:
                self._fail(f"expected JOINT, End Site or '}}' in joint {name!r}, found {token!r}")
            token = self._next(f"'}}' closing joint {name!r}")
        self.depth -= 1

    def _channels(self, joint: str) -> tuple[str, ...]:
        count = self._next("a channel count")
        if not count.isdigit():
            self._fail(f"expected a channel count after CHANNELS, found {count!r}")
        channels = []
        for _ in range(int(count)):
            token = self._next(f"{count} channel names")
            channel = _CHANNEL_NAMES.get(token.lower())
            if channel is None:
                self._fail(
                    f"joint {joint!r}: CHANNELS {count} lists {token!r}, expected {count} of "
                    "Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation"
                )
            if channel in channels:
                self._fail(f"joint {joint!r}: channel {channel} is listed twice")
            channels.append(channel)
        return tuple(channels)

    def _end_site(self) -> None:
        for token in ("Site", "{", "OFFSET"):
            self._expect(token)
        for _ in range(3):
            self._number()
        self._expect("}")

    def _line(self) -> int:
        return self.tokens[max(self.position - 1, 0)][1] if self.tokens else 0

    def _next(self, what: str) -> str:
        if self.position >= len(self.tokens):
            raise MotionFormatError(
                f"{self.source}: line {self._line() + 1}: expected {what}, found the end of the "
                "file (is it cut short?)."
            )
        self.position += 1
        return self.tokens[self.position - 1][0]

    def _fail(self, message: str) -> NoReturn:
        raise MotionFormatError(f"{self.source}: line {self._line() + 1}: {message}.")


def _frame_values(
    source: str, lines: list[str], start: int, joints: list[RigJoint]
) -> tuple[list[int], np.ndarray]:
    """Return the indices of the non-blank lines from ``start`` on and their ``(frames, C)`` values."""
    channels = sum(len(joint.channels) for joint in joints)
    frame_lines = [index for index in range(start, len(lines)) if lines[index].strip()]
    if not frame_lines:
        raise MotionFormatError(
            f"{source}: no frame lines after 'Frame Time:'; expected at least 1."
        )
    values = np.empty((len(frame_lines), channels))
    for frame, index in enumerate(frame_lines):
        row = lines[index].split()
        if len(row) != channels:
            hint = " (is the file cut short?)" if index == frame_lines[-1] else ""
            raise MotionFormatError(
                f"{source}: line {index + 1}: {len(row)} values, expected {channels} (one per "
                f"channel of the hierarchy){hint}."
            )
        try:
            values[frame] = np.array(row, dtype=np.float64)
        except ValueError:
            column = next(k for k, token in enumerate(row) if not _is_number(token))
            raise MotionFormatError(
                f"{source}: line {index + 1}: value {column + 1} is {row[column]!r}, expected a "
                f"number ({_channel_name(joints, column)})."
            ) from None
        if not np.isfinite(values[frame]).all():
            column = int(np.argmax(~np.isfinite(values[frame])))
            raise MotionFormatError(
                f"{source}: line {index + 1}: value {column + 1} is {row[column]!r}, expected a "
                f"finite number ({_channel_name(joints, column)})."
            )
    return frame_lines, values


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _channel_name(joints: list[RigJoint], column: int) -> str:
    """Return ``"joint Xrotation"`` for a column of a frame line."""
    joint = next(j for j in reversed(joints) if j.column <= column)
    return f"{joint.name} {joint.channels[column - joint.column]}"
