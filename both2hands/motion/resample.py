"""Change a motion's frame rate: slerp for joint rotations, linear for translation.

Time convention: frame ``i`` of a clip at ``fps`` lies at time ``i / fps``. Resampling to
``target_fps`` gives ``num_frames = round(frames * target_fps / fps)`` frames (at least one; halves
round up) at times ``k / target_fps``, so the clip keeps its duration ``frames / fps``. Output times
after the input's last frame (which happens when upsampling) hold the last frame. Output frames
that fall exactly on an input frame copy it bit for bit, so an integer ratio such as 120 → 30 picks
every 4th frame, and 30 → 120 → 30 gives back the original.

Extras: arrays whose first axis has one entry per frame are resampled too, floating-point ones
linearly and others (integer, bool, text) by taking the nearest earlier-or-equal frame; all other
extras, ``betas``, ``gender``, ``texts`` and ``source`` are kept.

A result longer than ``MAX_FILE_FRAMES`` frames is refused before it is computed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import torch

from both2hands.geometry import NUM_HAND_JOINTS, axis_angle_to_quaternion, quaternion_to_axis_angle
from both2hands.geometry.rotations import quaternion_conjugate, quaternion_multiply
from both2hands.motion.errors import MotionFormatError
from both2hands.motion.limits import MAX_FILE_FRAMES, MAX_FPS, MAX_SECONDS, MIN_FPS
from both2hands.motion.motion import Motion

__all__ = ["resample", "resampled_length"]


def resampled_length(num_frames: int, fps: float, target_fps: float) -> int:
    """Return the number of frames ``round(num_frames * target_fps / fps)``, at least one."""
    return max(1, math.floor(num_frames * target_fps / fps + 0.5))


def resample(motion: Motion, target_fps: float, num_frames: int | None = None) -> Motion:
    """Return ``motion`` resampled to ``target_fps`` frames per second.

    Args:
        motion: the clip, ``frames`` long at ``motion.fps``.
        target_fps: the new frame rate, positive.
        num_frames: the output length; by default ``resampled_length(frames, fps, target_fps)``.
            Pass the original length to return to a clip's own rate and length after a round trip.
    """
    if not (math.isfinite(target_fps) and target_fps > 0):
        raise ValueError(f"Target frame rate must be a positive number, got {target_fps}.")
    if num_frames is None:
        num_frames = resampled_length(motion.num_frames, motion.fps, target_fps)
    if num_frames < 1:
        raise ValueError(f"Resampled length must be at least one frame, got {num_frames}.")
    if num_frames > MAX_FILE_FRAMES:  # checked before the per-frame arrays are allocated
        raise MotionFormatError(
            f"{motion.source}: {motion.num_frames} frames at {motion.fps:g} fps resample to "
            f"{num_frames} frames at {target_fps:g} fps, at most {MAX_FILE_FRAMES} are accepted; "
            f"frame rates from {MIN_FPS:g} to {MAX_FPS:g} fps and clips of at most "
            f"{MAX_SECONDS:g} s keep within it."
        )
    position = np.minimum(np.arange(num_frames) * motion.fps / target_fps, motion.num_frames - 1)
    before = np.floor(position).astype(np.int64)
    after = np.minimum(before + 1, motion.num_frames - 1)
    weight = position - before
    rotations = _slerp_axis_angle(motion.axis_angles(), before, after, weight)
    poses = rotations.reshape(num_frames, -1)
    return replace(
        motion,
        root_translation=_lerp(motion.root_translation, before, after, weight),
        root_orient=poses[:, 0:3],
        body_pose=poses[:, 3:66].reshape(num_frames, 21, 3),
        hand_pose=poses[:, 66:].reshape(num_frames, NUM_HAND_JOINTS, 3),
        fps=float(target_fps),
        extras=_resample_extras(motion, before, after, weight),
    )


def _lerp(
    values: np.ndarray, before: np.ndarray, after: np.ndarray, weight: np.ndarray
) -> np.ndarray:
    """Return ``(1 - w) values[before] + w values[after]`` per output frame, exact at ``w = 0``."""
    weight = weight.reshape(-1, *([1] * (values.ndim - 1)))
    blended = values[before] + weight * (values[after] - values[before])
    return np.where(weight == 0, values[before], blended)


def _slerp_axis_angle(
    axis_angles: np.ndarray, before: np.ndarray, after: np.ndarray, weight: np.ndarray
) -> np.ndarray:
    """Return rotation vectors ``(out_frames, joints, 3)`` slerped between two input frames.

    ``q = q_before ⊗ exp(w · log(q_before⁻¹ ⊗ q_after))`` along the shortest arc, in float64
    quaternions; frames with ``w == 0`` are copied so exact sample times reproduce the input.
    """
    quaternions = axis_angle_to_quaternion(torch.from_numpy(axis_angles))
    start, end = quaternions[before], quaternions[after]
    relative = quaternion_to_axis_angle(quaternion_multiply(quaternion_conjugate(start), end))
    step = torch.from_numpy(weight).reshape(-1, 1, 1) * relative
    blended = quaternion_to_axis_angle(quaternion_multiply(start, axis_angle_to_quaternion(step)))
    exact = (weight == 0).reshape(-1, 1, 1)
    return np.where(exact, axis_angles[before], blended.numpy())


def _resample_extras(
    motion: Motion, before: np.ndarray, after: np.ndarray, weight: np.ndarray
) -> dict[str, np.ndarray]:
    """Return ``motion.extras`` with per-frame arrays resampled (float: linear, other: held)."""
    extras = {}
    for key, value in motion.extras.items():
        if value.ndim == 0 or value.shape[0] != motion.num_frames:
            extras[key] = value
        elif value.dtype.kind == "f":
            extras[key] = _lerp(value, before, after, weight).astype(value.dtype)
        else:
            extras[key] = value[before]
    return extras
