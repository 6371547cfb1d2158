"""Frame conventions: up axes, and the canonical frame the models see.

A motion file keeps its capture's own frame: AMASS is Z-up and stands wherever the capture was
made, BOTH57M and this project's synthetic data are Y-up near the origin. The networks see one
**canonical frame per window**: Y-up, the pelvis of the window's first frame at the origin, and
that frame's heading (the pelvis' forward axis projected on the ground plane) turned to +z, the
SMPL-H rest pose's facing. The change of frame is one rigid transform per window,
``x_canonical = R (x - origin)`` for positions and ``R M`` for global rotations; generated global
hands are taken back with its inverse. Local rotations (the hand pose itself) do not depend on it.

Pure tensor code: global features ``(..., joints, 9)`` (position 3 + 6D rotation rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from both2hands.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix

__all__ = [
    "UP_AXES",
    "CanonicalFrame",
    "canonical_frames",
    "detect_up_axis",
    "up_axis_rotation",
    "window_frames",
]

UP_AXES = ("y", "z")
_HEAD, _PELVIS = 15, 0
_FORWARD = (0.0, 0.0, 1.0)  # the SMPL-H rest pose faces +z (Y-up)


def up_axis_rotation(up_axis: str, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Return the rotation ``(3, 3)`` taking a frame with ``up_axis`` up to Y-up.

    ``"z"``: a quarter turn about x, ``(x, y, z) -> (x, z, -y)``, so +z goes to +y (AMASS to the
    synthetic data's frame); ``"y"``: the identity.
    """
    if up_axis == "y":
        return torch.eye(3, dtype=dtype)
    if up_axis == "z":
        return torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]], dtype=dtype)
    raise ValueError(f"up axis must be one of {', '.join(UP_AXES)}, got {up_axis!r}.")


def detect_up_axis(positions: torch.Tensor) -> tuple[str, float]:
    """Return the up axis of a body and how clearly it is up: ``(axis, share)``.

    ``positions`` ``(frames, joints >= 16, 3)`` are SMPL-H joint positions in the file's frame.
    The up axis is the one of ``UP_AXES`` along which the mean pelvis-to-head vector is longest;
    ``share`` is that component over the vector's length (1: straight up; a body lying or
    leaning far gives less, and one upside down a negative share).
    """
    direction = (positions[:, _HEAD] - positions[:, _PELVIS]).double().mean(0)
    length = float(direction.norm())
    if length == 0.0:
        raise ValueError("The body has no extent from pelvis to head; its up axis is undefined.")
    components = {"y": float(direction[1]), "z": float(direction[2])}
    axis = max(components, key=lambda name: abs(components[name]))
    return axis, components[axis] / length


@dataclass(frozen=True)
class CanonicalFrame:
    """Rigid transforms of windows into their canonical frames, ``x' = R (x - origin)``.

    Attributes:
        rotation: ``(..., 3, 3)``.
        origin: ``(..., 3)`` in the original frame.
    """

    rotation: torch.Tensor
    origin: torch.Tensor

    def apply(self, features: torch.Tensor) -> torch.Tensor:
        """Return global features ``(..., frames, joints, 9)`` in the canonical frame."""
        return _transform(features, self.rotation, self.origin, inverse=False)

    def undo(self, features: torch.Tensor) -> torch.Tensor:
        """Return canonical global features ``(..., frames, joints, 9)`` in the original frame."""
        return _transform(features, self.rotation, self.origin, inverse=True)


def _transform(
    features: torch.Tensor, rotation: torch.Tensor, origin: torch.Tensor, inverse: bool
) -> torch.Tensor:
    rotation = rotation.to(features)[..., None, None, :, :]  # over frames and joints
    origin = origin.to(features)[..., None, None, :]
    positions, rotations = features[..., :3], rot6d_to_matrix(features[..., 3:])
    if inverse:
        turned = rotation.transpose(-1, -2)
        positions = (turned @ positions[..., None])[..., 0] + origin
    else:
        turned = rotation
        positions = (turned @ (positions - origin)[..., None])[..., 0]
    return torch.cat((positions, matrix_to_rot6d(turned @ rotations)), dim=-1)


def canonical_frames(body_global: torch.Tensor, up_axis: str = "y") -> CanonicalFrame:
    """Return the canonical frame of each window of body features ``(..., frames, 22, 9)``.

    The frame is set by the window's first frame: its pelvis goes to the origin and its heading
    (the pelvis' forward axis, after turning ``up_axis`` to +y, projected on the ground plane)
    to +z. A pelvis facing straight up or down has no heading; it is then left as it is.
    """
    up = up_axis_rotation(up_axis, torch.float64)
    first = body_global[..., 0, _PELVIS, :].double()  # (..., 9)
    pelvis_rotation = up @ rot6d_to_matrix(first[..., 3:])
    forward = pelvis_rotation @ torch.tensor(_FORWARD, dtype=torch.float64)
    heading = torch.atan2(forward[..., 0], forward[..., 2])
    flat = forward[..., [0, 2]].norm(dim=-1) < 1e-6
    heading = torch.where(flat, torch.zeros_like(heading), heading)
    cos, sin = torch.cos(-heading), torch.sin(-heading)
    zero, one = torch.zeros_like(cos), torch.ones_like(cos)
    turn = torch.stack(
        (
            torch.stack((cos, zero, sin), -1),
            torch.stack((zero, one, zero), -1),
            torch.stack((-sin, zero, cos), -1),
        ),
        dim=-2,
    )
    return CanonicalFrame(rotation=turn @ up, origin=first[..., :3])


def window_frames(
    body_windows: torch.Tensor, up_axes: list[str], kind: str
) -> CanonicalFrame | None:
    """Return the frames the networks see windows ``(n, frames, 22, 9)`` in, or None for none.

    ``up_axes`` gives each window's up axis; ``kind`` is a model's ``frame``: ``"canonical"``
    (``canonical_frames`` of each window) or ``"world"`` (each window only turned Y-up; None, no
    change at all, when every window is Y-up already).
    """
    if kind == "world":
        if all(axis == "y" for axis in up_axes):
            return None
        rotation = torch.stack([up_axis_rotation(axis) for axis in up_axes])
        return CanonicalFrame(
            rotation=rotation, origin=torch.zeros(len(up_axes), 3, dtype=torch.float64)
        )
    if kind != "canonical":
        raise ValueError(f"frame must be 'world' or 'canonical', got {kind!r}.")
    frames = [
        canonical_frames(window, axis) for window, axis in zip(body_windows, up_axes, strict=True)
    ]
    return CanonicalFrame(
        rotation=torch.stack([f.rotation for f in frames]),
        origin=torch.stack([f.origin for f in frames]),
    )
