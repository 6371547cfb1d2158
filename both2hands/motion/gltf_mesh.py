"""The SMPL-H body mesh of a user's model file, shaped and skinned for the glTF export.

What ``SmplhMesh.from_file`` takes from an AMASS-style SMPL-H ``model.npz`` (read with
``allow_pickle=False`` by ``both2hands.geometry._smplh``, which also gives its errors):

- the rest vertices ``v_template + shapedirs @ betas`` (the shape baked in) and the faces ``f``;
- the skin: glTF skins a vertex with at most four joints in one set (``JOINTS_0`` /
  ``WEIGHTS_0``), so each vertex keeps the four joints of largest weight in the model's
  ``weights`` (52 columns), renormalised to sum 1;
- the skeleton of the same model and betas (``Skeleton.from_smplh``), so that the mesh and the
  joints it is bound to agree.

glTF skinning is linear blend skinning: SMPL-H's pose-corrective blend shapes (``posedirs``),
which depend on the joint rotations, have no place in it and are not written. The mesh moves as
``smplx.SMPLH`` does with ``posedirs`` set to zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from both2hands.geometry import NUM_JOINTS, Skeleton

__all__ = ["JOINTS_PER_VERTEX", "SmplhMesh"]

JOINTS_PER_VERTEX = 4  # one glTF JOINTS_0 / WEIGHTS_0 set


@dataclass(frozen=True)
class SmplhMesh:
    """An SMPL-H body mesh of one shape with its four-joint skin, in the SMPL-H model frame.

    Attributes:
        vertices: ``(V, 3)`` float64 rest vertices ``v_template + shapedirs @ betas``, metres.
        faces: ``(F, 3)`` int64 vertex indices of the triangles.
        joints: ``(V, 4)`` int64 the SMPL-H joints (0–51) of each vertex's four largest weights.
        weights: ``(V, 4)`` float64 those weights, renormalised to sum 1 per vertex.
        skeleton: the same model's skeleton for the same betas.
        source: the model file read.
    """

    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights: np.ndarray
    skeleton: Skeleton
    source: str

    @classmethod
    def from_file(
        cls,
        model_path: str | Path,
        gender: str = "neutral",
        betas: np.ndarray | None = None,
    ) -> SmplhMesh:
        """Return the mesh of the SMPL-H model at ``model_path`` for shape ``betas``.

        ``model_path`` is an AMASS-style SMPL-H ``model.npz`` or a folder holding
        ``SMPLH_{GENDER}.npz`` (as ``Skeleton.from_smplh``). ``betas`` ``(n,)``: the first
        ``shapedirs.shape[-1]`` are used, missing ones are zero (default all zero); a motion's
        ``betas`` are what the body was fitted with.

        Raises:
            FileNotFoundError: no such file or no model of ``gender`` in the folder.
            ValueError: naming the file and key for a ``.pkl`` model, an unreadable file, a
                missing key or an array of the wrong shape.
        """
        from both2hands.geometry._smplh import load_smplh_struct

        data = load_smplh_struct(Path(model_path), gender)
        path = str(data["_path"])
        template = _checked(path, data, "v_template", "(V, 3)", lambda s: len(s) == 2 and s[1] == 3)
        count = len(template)
        shapedirs = _checked(
            path,
            data,
            "shapedirs",
            f"({count}, 3, B)",
            lambda s: len(s) == 3 and s[:2] == (count, 3),
        )
        skin = _checked(
            path, data, "weights", f"({count}, {NUM_JOINTS})", lambda s: s == (count, NUM_JOINTS)
        )
        faces = np.asarray(data["f"])
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
            raise ValueError(
                f"{path}: key 'f' has shape {faces.shape} ({faces.dtype}), expected (F, 3) "
                "integer vertex indices."
            )
        if faces.size and (faces.min() < 0 or faces.max() >= count):
            raise ValueError(f"{path}: key 'f' holds vertex indices outside 0..{count - 1}.")
        shape = _shape(path, betas, shapedirs.shape[-1])
        joints, weights = _largest_weights(path, skin)
        return cls(
            vertices=template + shapedirs @ shape,
            faces=faces.astype(np.int64),
            joints=joints,
            weights=weights,
            skeleton=Skeleton.from_smplh(path, gender=gender, betas=shape),
            source=path,
        )

    def vertex_normals(self) -> np.ndarray:
        """Return the rest pose's unit vertex normals ``(V, 3)``, face normals summed by area."""
        corners = self.vertices[self.faces]
        face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        normals = np.zeros_like(self.vertices)
        for corner in range(3):
            np.add.at(normals, self.faces[:, corner], face_normals)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        # A vertex on no face (or only on degenerate ones) still needs a unit normal in glTF.
        return np.where(length > 1e-12, normals / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])


def _checked(path: str, data: dict, key: str, expected: str, fits) -> np.ndarray:
    """Return ``data[key]`` as finite float64 if its shape ``fits``, else raise naming the key."""
    array = np.asarray(data[key])
    if array.dtype.kind not in "fiu" or not fits(array.shape):
        raise ValueError(f"{path}: key {key!r} has shape {array.shape}, expected {expected}.")
    array = array.astype(np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{path}: key {key!r} holds NaN or infinity.")
    return array


def _shape(path: str, betas: np.ndarray | None, count: int) -> np.ndarray:
    """Return ``(count,)`` shape coefficients: ``betas`` cut or padded with zeros."""
    shape = np.zeros(count)
    if betas is not None:
        given = np.asarray(betas, dtype=np.float64).reshape(-1)
        if not np.isfinite(given).all():
            raise ValueError(f"{path}: the betas for the mesh hold NaN or infinity.")
        shape[: min(count, given.size)] = given[:count]
    return shape


def _largest_weights(path: str, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return each vertex's four joints of largest weight ``(V, 4)`` and those weights summing to 1."""
    if (weights < 0).any():
        raise ValueError(f"{path}: key 'weights' holds negative skin weights.")
    joints = np.argsort(-weights, axis=1, kind="stable")[:, :JOINTS_PER_VERTEX]
    largest = np.take_along_axis(weights, joints, axis=1)
    total = largest.sum(axis=1, keepdims=True)
    if (total <= 0).any():
        vertex = int(np.argmax(total[:, 0] <= 0))
        raise ValueError(f"{path}: key 'weights': vertex {vertex} has no skin weight.")
    return joints.astype(np.int64), largest / total
