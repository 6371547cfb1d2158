"""The in-memory motion record shared by every loader, writer, dataset and generator."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from both2hands.geometry import (
    NUM_HAND_JOINTS,
    NUM_JOINTS,
    MotionFeatures,
    Skeleton,
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    motion_features,
)
from both2hands.geometry.frames import UP_AXES, detect_up_axis, up_axis_rotation

__all__ = ["POSES_DIM", "UP_AXIS_CHOICES", "Motion", "with_up_axis"]

POSES_DIM = 3 * NUM_JOINTS  # 156: root 0:3, body 3:66, left hand 66:111, right hand 111:156


@dataclass(frozen=True)
class Motion:
    """One SMPL-H motion clip in axis-angle, SMPL-H joint order, float64 numpy arrays.

    Attributes:
        root_translation: ``(frames, 3)`` the AMASS ``trans``.
        root_orient: ``(frames, 3)`` global orientation of the pelvis.
        body_pose: ``(frames, 21, 3)`` joints 1–21.
        hand_pose: ``(frames, 30, 3)`` joints 22–51: left hand 15, then right hand 15.
        fps: frames per second.
        betas: body shape coefficients, if known.
        gender: ``"male"``, ``"female"``, ``"neutral"`` or ``None``.
        texts: descriptions keyed by kind (``"hand"``, ``"body"``), each a list of sentences.
        extras: other arrays of the source file, written back unchanged on save.
        source: where the clip came from (file path, ``path#index``), for messages.
        up_axis: the axis that is up in the clip's own frame, ``"y"`` (BOTH57M, the synthetic
            data) or ``"z"`` (AMASS); the models turn it to Y-up, outputs stay in this frame.
    """

    root_translation: np.ndarray
    root_orient: np.ndarray
    body_pose: np.ndarray
    hand_pose: np.ndarray
    fps: float
    betas: np.ndarray | None = None
    gender: str | None = None
    texts: dict[str, list[str]] = field(default_factory=dict)
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = "<memory>"
    up_axis: str = "y"

    def __post_init__(self) -> None:
        if self.up_axis not in UP_AXES:
            raise ValueError(
                f"{self.source}: up_axis must be one of {', '.join(UP_AXES)}, got {self.up_axis!r}."
            )
        frames = self.root_translation.shape[0]
        expected = {
            "root_translation": (frames, 3),
            "root_orient": (frames, 3),
            "body_pose": (frames, 21, 3),
            "hand_pose": (frames, NUM_HAND_JOINTS, 3),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(
                    f"{self.source}: {name} has shape {getattr(self, name).shape}, expected {shape}."
                )
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(
                f"{self.source}: frame rate must be a positive number, got {self.fps}."
            )

    @property
    def num_frames(self) -> int:
        """Return the number of frames."""
        return int(self.root_translation.shape[0])

    @property
    def duration(self) -> float:
        """Return the duration in seconds."""
        return self.num_frames / self.fps

    @classmethod
    def from_poses(cls, poses: np.ndarray, trans: np.ndarray, fps: float, **kwargs) -> Motion:
        """Return a motion from AMASS-layout ``poses`` ``(frames, 156)`` and ``trans`` ``(frames, 3)``."""
        poses = np.asarray(poses, dtype=np.float64)
        frames = poses.shape[0]
        return cls(
            root_translation=np.asarray(trans, dtype=np.float64),
            root_orient=poses[:, 0:3].copy(),
            body_pose=poses[:, 3:66].reshape(frames, 21, 3).copy(),
            hand_pose=poses[:, 66:156].reshape(frames, NUM_HAND_JOINTS, 3).copy(),
            fps=float(fps),
            **kwargs,
        )

    @property
    def poses(self) -> np.ndarray:
        """Return the AMASS-layout pose array ``(frames, 156)``."""
        frames = self.num_frames
        return np.concatenate(
            (
                self.root_orient,
                self.body_pose.reshape(frames, 63),
                self.hand_pose.reshape(frames, 90),
            ),
            axis=1,
        )

    def axis_angles(self) -> np.ndarray:
        """Return all 52 joint rotations as axis-angle ``(frames, 52, 3)``."""
        return self.poses.reshape(self.num_frames, NUM_JOINTS, 3)

    def local_rotations(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """Return the local rotation matrices ``(frames, 52, 3, 3)``."""
        return axis_angle_to_matrix(torch.as_tensor(self.axis_angles(), dtype=dtype))

    def features(self, skeleton: Skeleton, dtype: torch.dtype = torch.float32) -> MotionFeatures:
        """Return ``C_B``, ``X_B`` and ``x_T`` of this motion on ``skeleton``."""
        translation = torch.as_tensor(self.root_translation, dtype=dtype)
        return motion_features(self.local_rotations(dtype), skeleton, translation)

    def detect_up_axis(self, skeleton: Skeleton | None = None) -> tuple[str, float]:
        """Return the up axis of the body itself and how clearly it is up (``detect_up_axis``).

        Read from the mean pelvis-to-head direction over the clip (forward kinematics on
        ``skeleton``, default the built-in one); the ``up_axis`` field is not consulted.
        """
        positions = self.features(skeleton or Skeleton.default()).body_global[..., :3]
        return detect_up_axis(positions)

    def moved(
        self, rotation: np.ndarray, shift: np.ndarray, skeleton: Skeleton | None = None
    ) -> Motion:
        """Return the clip turned by ``rotation`` ``(3, 3)`` about the origin, then shifted.

        Every joint position ``x`` goes to ``rotation @ x + shift`` and every global rotation
        ``M`` to ``rotation @ M``; local rotations (body and hands) are unchanged. The pelvis'
        rest position (``skeleton.offsets[0]``, default the built-in skeleton) is what
        ``root_translation`` is added to, so it enters the new translation.
        """
        rotation = np.asarray(rotation, dtype=np.float64)
        pelvis = (skeleton or Skeleton.default()).offsets[0].double().numpy()
        orient = axis_angle_to_matrix(torch.as_tensor(self.root_orient, dtype=torch.float64))
        turned = torch.as_tensor(rotation) @ orient
        translation = (self.root_translation + pelvis) @ rotation.T + np.asarray(shift) - pelvis
        return replace(
            self,
            root_orient=matrix_to_axis_angle(turned).numpy(),
            root_translation=translation,
        )

    def in_up_axis(self, up_axis: str, skeleton: Skeleton | None = None) -> Motion:
        """Return the same motion expressed with ``up_axis`` up (``"y"`` or ``"z"``)."""
        if up_axis == self.up_axis:
            return self
        to_y = up_axis_rotation(self.up_axis).numpy()
        from_y = up_axis_rotation(up_axis).numpy().T
        moved = self.moved(from_y @ to_y, np.zeros(3), skeleton)
        return replace(moved, up_axis=up_axis)

    def with_hands(self, hand_pose: np.ndarray) -> Motion:
        """Return a copy with ``hand_pose`` ``(frames, 30, 3)`` or ``(frames, 90)`` replaced."""
        hand_pose = np.asarray(hand_pose, dtype=np.float64).reshape(
            self.num_frames, NUM_HAND_JOINTS, 3
        )
        return replace(self, hand_pose=hand_pose)

    def slice(self, start: int, stop: int) -> Motion:
        """Return frames ``start:stop``; per-frame extras are sliced too, others kept."""
        frames = self.num_frames
        extras = {
            key: value[start:stop] if value.ndim and value.shape[0] == frames else value
            for key, value in self.extras.items()
        }
        return replace(
            self,
            root_translation=self.root_translation[start:stop],
            root_orient=self.root_orient[start:stop],
            body_pose=self.body_pose[start:stop],
            hand_pose=self.hand_pose[start:stop],
            extras=extras,
        )


UP_AXIS_CHOICES = ("auto", *UP_AXES)
"""What a loader's ``up_axis`` argument (and the CLI's ``--up-axis``) accepts."""


def with_up_axis(motion: Motion, up_axis: str, convention: str) -> Motion:
    """Return ``motion`` with its ``up_axis`` set: detected from the body (``"auto"``) or given.

    A detected axis that differs from the format's ``convention`` is kept, with a warning.
    """
    if up_axis not in UP_AXIS_CHOICES:
        raise ValueError(f"up axis must be one of {', '.join(UP_AXIS_CHOICES)}, got {up_axis!r}.")
    if up_axis == "auto":
        up_axis, share = motion.detect_up_axis()
        if up_axis != convention:
            warnings.warn(
                f"{motion.source}: the body is {up_axis.upper()}-up (pelvis to head), not "
                f"{convention.upper()}-up as the format's convention has it; using "
                f"{up_axis.upper()}-up (pass --up-axis / up_axis= to override).",
                stacklevel=3,
            )
        elif share < 0.5:
            warnings.warn(
                f"{motion.source}: the body's up axis is unclear (pelvis to head is only "
                f"{share:.2f} along {up_axis}); using {up_axis.upper()}-up.",
                stacklevel=3,
            )
    return replace(motion, up_axis=up_axis)
