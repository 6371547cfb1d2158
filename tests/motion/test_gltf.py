"""glTF export read back with pygltflib: the joints' world positions equal the project's FK."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from both2hands.geometry import JOINT_NAMES, PARENTS, Skeleton, forward_kinematics
from both2hands.motion import Motion
from both2hands.motion.gltf import save_gltf

pygltflib = pytest.importorskip("pygltflib")


def _read(gltf, blob: bytes, index: int) -> np.ndarray:
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    dtype = np.float32 if accessor.componentType == pygltflib.FLOAT else np.uint16
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
    data = np.frombuffer(blob, dtype=dtype, count=accessor.count * width, offset=view.byteOffset)
    return data.reshape(accessor.count, width)


def _quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """Return ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (x, y, z, w), written out."""
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _world_positions(gltf, blob: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Return the animation's times and each joint node's world position ``(frames, 52, 3)``."""
    (animation,) = gltf.animations
    rotation, translation = {}, {}
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        values = _read(gltf, blob, sampler.output)
        (rotation if channel.target.path == "rotation" else translation)[channel.target.node] = (
            values
        )
    times = _read(gltf, blob, animation.samplers[0].input)[:, 0]
    parent = {child: node for node, n in enumerate(gltf.nodes) for child in n.children or []}
    frames = len(times)
    world_rotation = np.zeros((frames, 52, 3, 3))
    world_position = np.zeros((frames, 52, 3))
    for node in range(52):  # SMPL-H order: each parent before its children
        local = _quaternion_matrices(rotation[node].astype(np.float64))
        offset = translation.get(node, np.array(gltf.nodes[node].translation)[None])
        if node in parent:
            p = parent[node]
            world_rotation[:, node] = world_rotation[:, p] @ local
            world_position[:, node] = world_position[:, p] + np.einsum(
                "fij,fj->fi", world_rotation[:, p], np.broadcast_to(offset, (frames, 3))
            )
        else:
            world_rotation[:, node], world_position[:, node] = local, offset
    return times, world_position


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_glb_joint_positions_equal_the_projects_fk(tmp_path: Path, suffix: str) -> None:
    rng = np.random.default_rng(2)
    motion = Motion.from_poses(
        rng.uniform(-0.8, 0.8, size=(5, 156)), rng.normal(size=(5, 3)), fps=24.0
    )
    save_gltf(tmp_path / f"m{suffix}", motion)
    gltf = pygltflib.GLTF2().load(str(tmp_path / f"m{suffix}"))
    if suffix == ".gltf":
        gltf.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    blob = gltf.binary_blob()
    assert [node.name for node in gltf.nodes[:52]] == list(JOINT_NAMES)
    assert {child: n for n, node in enumerate(gltf.nodes) for child in node.children or []} == {
        j: p for j, p in enumerate(PARENTS) if p >= 0
    }
    times, positions = _world_positions(gltf, blob)
    np.testing.assert_allclose(times, np.arange(5) / 24.0, atol=1e-7)
    skeleton = Skeleton.default()
    _, expected = forward_kinematics(
        motion.local_rotations(torch.float64),
        skeleton.offsets.double(),
        PARENTS,
        torch.from_numpy(motion.root_translation),
    )
    np.testing.assert_allclose(positions, expected.numpy(), atol=1e-5)
    # The skin's bind pose is the rest pose: inverse bind matrix times rest position is zero.
    (skin,) = gltf.skins
    inverse_bind = _read(gltf, blob, skin.inverseBindMatrices).reshape(52, 4, 4).transpose(0, 2, 1)
    rest = skeleton.rest_joints().numpy()
    moved = np.einsum("jik,jk->ji", inverse_bind[:, :3, :3], rest) + inverse_bind[:, :3, 3]
    np.testing.assert_allclose(moved, 0.0, atol=1e-6)


def test_z_up_motion_is_turned_to_gltfs_y_up(tmp_path: Path) -> None:
    poses = np.zeros((2, 156))
    poses[:, 0] = np.pi / 2  # a quarter turn about x: the body stands along +z, as in AMASS
    motion = Motion.from_poses(poses, np.zeros((2, 3)), fps=30.0, up_axis="z")
    save_gltf(tmp_path / "z.glb", motion)
    gltf = pygltflib.GLTF2().load(str(tmp_path / "z.glb"))
    _, positions = _world_positions(gltf, gltf.binary_blob())
    head_above_pelvis = positions[0, JOINT_NAMES.index("head")] - positions[0, 0]
    assert head_above_pelvis[1] > 0.3 and np.abs(head_above_pelvis[[0, 2]]).max() < 0.1
