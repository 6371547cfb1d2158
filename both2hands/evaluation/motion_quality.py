"""Motion quality over time: how fast and how jerkily the hand joints turn.

The hand joints' local rotations (SMPL-H joints 22–51, axis-angle, relative to their parents) are
read as a rotation per frame. Their frame-to-frame change is the relative rotation
``V_t = R_t^T R_{t+1}``; its angle is the joint's angular speed (degrees per frame). The change of
that change, ``A_t = V_t^T V_{t+1}``, has as its angle the joint's angular acceleration (degrees
per frame²): zero for a joint turning at a constant rate about a fixed axis, the second difference
``|θ(t+2) - 2θ(t+1) + θ(t)|`` of the angle for a turn about a fixed axis, and large for frame-level
noise. The *jerk ratio* of generated hands is their mean angular acceleration over that of the
ground truth of the same clips. ``angular_speed_distance`` compares how fast the joints turn: the
1-D Wasserstein distance between the two sets' angular speeds, every joint and frame pooled.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from both2hands.evaluation.metrics import wasserstein_1d
from both2hands.geometry import axis_angle_to_matrix, geodesic_angle

__all__ = [
    "AngularMotion",
    "angular_acceleration",
    "angular_motion",
    "angular_speed",
    "angular_speed_distance",
    "jerk_ratio",
    "mean_angular_acceleration",
    "pooled_angular_motion",
    "pooled_angular_speeds",
    "time_scores",
]


def _rotations(hand_pose: np.ndarray | torch.Tensor) -> torch.Tensor:
    pose = torch.as_tensor(np.asarray(hand_pose), dtype=torch.float64)
    if pose.shape[-1] == 90:
        pose = pose.reshape(*pose.shape[:-1], 30, 3)
    if pose.dim() < 3 or pose.shape[-1] != 3:
        raise ValueError(
            f"hand_pose must be (..., frames, joints, 3) or (..., frames, 90), got {tuple(pose.shape)}."
        )
    return axis_angle_to_matrix(pose)


def angular_speed(hand_pose: np.ndarray | torch.Tensor) -> np.ndarray:
    """Return each joint's angular speed ``(..., frames - 1, joints)`` in degrees per frame."""
    rotations = _rotations(hand_pose)
    return np.degrees(
        geodesic_angle(rotations[..., :-1, :, :, :], rotations[..., 1:, :, :, :]).numpy()
    )


def angular_acceleration(hand_pose: np.ndarray | torch.Tensor) -> np.ndarray:
    """Return each joint's angular acceleration ``(..., frames - 2, joints)`` in degrees/frame²."""
    rotations = _rotations(hand_pose)
    velocity = rotations[..., :-1, :, :, :].transpose(-1, -2) @ rotations[..., 1:, :, :, :]
    return np.degrees(
        geodesic_angle(velocity[..., :-1, :, :, :], velocity[..., 1:, :, :, :]).numpy()
    )


def mean_angular_acceleration(clips: Sequence[np.ndarray] | np.ndarray) -> float:
    """Return the mean angular acceleration (degrees/frame²) over every joint and frame of
    ``clips`` (each ``(frames, 30, 3)`` or ``(frames, 90)``; clips of under 3 frames add none)."""
    if isinstance(clips, np.ndarray) and clips.ndim in (2, 3):
        clips = [clips]
    values = [angular_acceleration(clip).ravel() for clip in clips if len(clip) >= 3]
    if not values:
        raise ValueError("mean_angular_acceleration needs a clip of at least 3 frames.")
    return float(np.concatenate(values).mean())


def jerk_ratio(generated: Sequence[np.ndarray], real: Sequence[np.ndarray]) -> float:
    """Return the mean angular acceleration of ``generated`` over that of ``real`` (same clips)."""
    if len(generated) != len(real):
        raise ValueError(f"{len(generated)} generated clips but {len(real)} real ones.")
    return mean_angular_acceleration(generated) / mean_angular_acceleration(real)


def _rotation_angle(rotations: torch.Tensor) -> torch.Tensor:
    """Return the angle (radians) ``(...)`` of rotation matrices ``(..., 3, 3)``.

    ``atan2(sin θ, cos θ)`` with ``sin θ`` the norm of the skew part's vector and ``cos θ`` from
    the trace: accurate for the small angles of frame-to-frame changes, where ``acos`` of the
    trace is not, and cheaper than going through quaternions.
    """
    skew = torch.stack(
        (
            rotations[..., 2, 1] - rotations[..., 1, 2],
            rotations[..., 0, 2] - rotations[..., 2, 0],
            rotations[..., 1, 0] - rotations[..., 0, 1],
        ),
        dim=-1,
    )
    trace = rotations[..., 0, 0] + rotations[..., 1, 1] + rotations[..., 2, 2]
    return torch.atan2(skew.norm(dim=-1) / 2, (trace - 1) / 2)


_FRAMES_PER_CALL = 8192
"""Frames of consecutive clips turned into rotations together: each float64 ``(frames, 30, 3,
3)`` intermediate stays under 20 MB."""


def pooled_angular_motion(
    clips: Sequence[np.ndarray] | np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the angular speeds ``(n,)`` (degrees/frame) and accelerations ``(m,)``
    (degrees/frame²) of every joint and frame of ``clips``, each pooled into one array.

    Each clip is ``(frames, 30, 3)`` or ``(frames, 90)``. The values are those of
    ``angular_speed`` and ``angular_acceleration`` of each clip, concatenated (to about 1e-9
    degrees: the angle is read from the matrix directly); the frames of consecutive clips are
    computed together and the differences that would span two clips are left out.
    """
    if isinstance(clips, np.ndarray) and clips.ndim in (2, 3):
        clips = [clips]
    clips = [np.asarray(clip).reshape(len(clip), -1, 3) for clip in clips]
    speeds, accelerations = [], []
    first = 0
    while first < len(clips):
        stop, frames = first + 1, len(clips[first])
        while stop < len(clips) and frames + len(clips[stop]) <= _FRAMES_PER_CALL:
            frames += len(clips[stop])
            stop += 1
        group = clips[first:stop]
        rotations = _rotations(np.concatenate(group))
        velocity = rotations[:-1].transpose(-1, -2) @ rotations[1:]  # (frames - 1, joints, 3, 3)
        speed = np.degrees(_rotation_angle(velocity).numpy())
        change = velocity[:-1].transpose(-1, -2) @ velocity[1:]
        acceleration = np.degrees(_rotation_angle(change).numpy())
        starts = np.zeros(len(rotations) + 1, dtype=bool)  # True at the first frame of a clip
        starts[np.cumsum([0, *[len(clip) for clip in group]])] = True
        speeds.append(speed[~starts[1:-1]].ravel())
        accelerations.append(acceleration[~(starts[1:-2] | starts[2:-1])].ravel())
        first = stop
    return np.concatenate(speeds), np.concatenate(accelerations)


def pooled_angular_speeds(clips: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """Return the angular speeds (degrees/frame) of every joint and frame of ``clips``, ``(n,)``.

    Each clip is ``(frames, 30, 3)`` or ``(frames, 90)``; clips of one frame add none.
    """
    speeds, _ = pooled_angular_motion(clips)
    if speeds.size == 0:
        raise ValueError("pooled_angular_speeds needs a clip of at least 2 frames.")
    return speeds


def angular_speed_distance(
    generated: Sequence[np.ndarray], real: Sequence[np.ndarray] | np.ndarray
) -> float:
    """Return the 1-D Wasserstein distance (degrees/frame) between the joint angular speeds of
    ``generated`` clips and of ``real`` ones, every joint and frame of each set pooled.

    ``real`` may be clips or their ``pooled_angular_speeds`` (a 1-D array), which a caller
    comparing many sets with one ground truth computes once.
    """
    if isinstance(real, np.ndarray) and real.ndim == 1:
        real_speeds = real
    else:
        real_speeds = pooled_angular_speeds(real)
    return wasserstein_1d(pooled_angular_speeds(generated), real_speeds)


@dataclass(frozen=True)
class AngularMotion:
    """How a set of clips' hand joints turn: what the time scores compare."""

    speeds: np.ndarray
    """``(n,)`` every joint's angular speed on every frame, pooled, degrees/frame."""
    acceleration: float
    """The mean joint angular acceleration, degrees/frame²."""


def angular_motion(clips: Sequence[np.ndarray]) -> AngularMotion:
    """Return the pooled angular speeds and the mean angular acceleration of ``clips``
    (each ``(frames, 30, 3)``; at least one of 3 frames or more)."""
    speeds, accelerations = pooled_angular_motion(clips)
    if accelerations.size == 0:
        raise ValueError("angular_motion needs a clip of at least 3 frames.")
    return AngularMotion(speeds, float(accelerations.mean()))


def time_scores(clips: Sequence[np.ndarray], real: AngularMotion) -> dict[str, float]:
    """Return the motion-over-time scores of ``clips`` against the ground truth of the same clips.

    ``jerk_ratio``: their mean angular acceleration over the ground truth's (1 for the ground
    truth itself, 0 for still hands); ``angular_acceleration_deg``: their own, degrees/frame²;
    ``speed_wasserstein_deg``: the Wasserstein distance of their angular speeds to the ground
    truth's, degrees/frame (0 for the ground truth).
    """
    motion = angular_motion(clips)
    return {
        "jerk_ratio": motion.acceleration / real.acceleration,
        "angular_acceleration_deg": motion.acceleration,
        "speed_wasserstein_deg": wasserstein_1d(motion.speeds, real.speeds),
    }
