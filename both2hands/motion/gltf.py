"""glTF 2.0 export (``.glb`` or ``.gltf``) of an SMPL-H motion, built with ``pygltflib``.

What the file holds (opens in Blender, three.js, Unity's glTF importers without add-ons):

- 52 joint nodes named as ``both2hands.geometry.JOINT_NAMES``, nested as the SMPL-H tree; each
  node's rest translation is the skeleton's offset (the root's is the pelvis' rest position).
- A skin over those joints (inverse bind matrices of the rest pose) and one skinned mesh: by
  default a small stick mesh, one thin eight-sided bone from each joint to each child, bound
  rigidly to the parent joint, so that viewers have something to draw; given a user's SMPL-H
  model (``body_model``, ``both2hands.motion.gltf_mesh.SmplhMesh``) the body mesh instead, with
  four skin weights a vertex and the model's own skeleton (no pose-corrective blend shapes).
- One animation, ``motion``: each joint's local rotation as a quaternion (x, y, z, w), the root's
  translation (pelvis position), keyed at every frame of the input's frame rate, linear.
- Units metres, Y-up, the body facing +Z, as glTF expects: a Z-up motion (AMASS) is turned first.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from both2hands.files import atomic_write
from both2hands.geometry import JOINT_NAMES, NUM_JOINTS, PARENTS, Skeleton, matrix_to_quaternion
from both2hands.motion.motion import Motion

if TYPE_CHECKING:
    from both2hands.motion.gltf_mesh import SmplhMesh

__all__ = ["save_gltf"]

_BONE_WIDTH = 0.08  # bone half-width as a share of its length


def save_gltf(
    path: str | Path,
    motion: Motion,
    skeleton: Skeleton | None = None,
    body_model: SmplhMesh | None = None,
) -> None:
    """Write ``motion`` to ``path`` (``.glb`` binary or ``.gltf`` with embedded data), atomically.

    ``skeleton`` gives the rest offsets (default ``Skeleton.default()``). ``body_model`` (an
    ``SmplhMesh`` of the user's SMPL-H model for one shape) puts that body mesh in the file
    instead of the stick mesh, skinned with each vertex's four largest weights; the joints are
    then the model's (``body_model.skeleton``), and a ``skeleton`` given too must be the same.
    """
    try:
        import pygltflib
    except ImportError as error:
        raise ImportError("glTF export needs pygltflib: pip install 'both2hands[gltf]'.") from error
    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        raise ValueError(f"{path}: a glTF file ends in .glb or .gltf.")
    skeleton = _skeleton_of(skeleton, body_model)
    motion = motion.in_up_axis("y", skeleton)
    document = _Document(pygltflib)
    _add_skeleton(document, skeleton)
    if body_model is None:
        _add_bone_mesh(document, skeleton)
    else:
        _add_body_mesh(document, body_model)
    _add_scene(document)
    _add_animation(document, motion, skeleton)
    gltf = document.finish()
    if path.suffix.lower() == ".glb":
        content = b"".join(gltf.save_to_bytes())
    else:
        gltf.convert_buffers(pygltflib.BufferFormat.DATAURI)
        content = gltf.gltf_to_json().encode("utf-8")
    with atomic_write(path) as file:
        file.write(content)


def _skeleton_of(skeleton: Skeleton | None, body_model: SmplhMesh | None) -> Skeleton:
    """Return the skeleton to write: the body model's, else ``skeleton``, else the built-in one."""
    if body_model is None:
        return Skeleton.default() if skeleton is None else skeleton
    if skeleton is not None and not torch.allclose(
        skeleton.rest_joints().double(), body_model.skeleton.rest_joints().double(), atol=1e-9
    ):
        raise ValueError(
            f"save_gltf: the skeleton ({skeleton.source}) is not the one of the body model "
            f"({body_model.source}); the mesh is bound to its own model's joints, so leave "
            "skeleton out."
        )
    return body_model.skeleton


class _Document:
    """A glTF document being built: one binary buffer that accessors are appended to."""

    def __init__(self, library) -> None:
        self.library = library
        self.gltf = library.GLTF2(asset=library.Asset(generator="both2hands", version="2.0"))
        self.blob = bytearray()

    def accessor(self, data: np.ndarray, kind: str, target: int | None = None, bounds=False) -> int:
        """Append ``data`` (float32, uint16 or uint32) as one accessor of type ``kind``; return its
        index."""
        library = self.library
        data = np.ascontiguousarray(data)
        while len(self.blob) % 4:
            self.blob.append(0)
        view = library.BufferView(
            buffer=0, byteOffset=len(self.blob), byteLength=data.nbytes, target=target
        )
        self.blob += data.tobytes()
        self.gltf.bufferViews.append(view)
        component = {
            np.dtype(np.float32): library.FLOAT,
            np.dtype(np.uint16): library.UNSIGNED_SHORT,
            np.dtype(np.uint32): library.UNSIGNED_INT,
        }[data.dtype]
        rows = data.reshape(len(data), -1)
        accessor = library.Accessor(
            bufferView=len(self.gltf.bufferViews) - 1,
            componentType=component,
            count=len(data),
            type=kind,
            min=rows.min(0).tolist() if bounds else None,
            max=rows.max(0).tolist() if bounds else None,
        )
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1

    def finish(self):
        self.gltf.buffers.append(self.library.Buffer(byteLength=len(self.blob)))
        self.gltf.set_binary_blob(bytes(self.blob))
        return self.gltf


def _add_skeleton(document: _Document, skeleton: Skeleton) -> None:
    """Add the joint nodes (0–51) and the skin over them."""
    library, gltf = document.library, document.gltf
    offsets = skeleton.offsets.double().numpy()
    rest = skeleton.rest_joints().double().numpy()
    for joint in range(NUM_JOINTS):
        children = [child for child, parent in enumerate(PARENTS) if parent == joint]
        gltf.nodes.append(
            library.Node(
                name=JOINT_NAMES[joint],
                translation=offsets[joint].tolist(),
                children=children or None,
            )
        )
    inverse_bind = np.broadcast_to(np.eye(4), (NUM_JOINTS, 4, 4)).copy()
    inverse_bind[:, :3, 3] = -rest
    # glTF matrices are column-major: the transpose's rows are the columns.
    matrices = inverse_bind.transpose(0, 2, 1).reshape(NUM_JOINTS, 16).astype(np.float32)
    gltf.skins.append(
        library.Skin(
            name="smplh",
            joints=list(range(NUM_JOINTS)),
            skeleton=0,
            inverseBindMatrices=document.accessor(matrices, "MAT4"),
        )
    )


def _add_bone_mesh(document: _Document, skeleton: Skeleton) -> None:
    """Add the stick mesh: each bone bound rigidly to its parent joint."""
    positions, indices, bound = _bone_mesh(skeleton.rest_joints().double().numpy())
    joints = np.zeros((len(positions), 4), dtype=np.uint16)
    joints[:, 0] = bound
    weights = np.zeros((len(positions), 4), dtype=np.float32)
    weights[:, 0] = 1.0
    _add_skinned_mesh(document, "bones", positions, indices, joints, weights)


def _add_body_mesh(document: _Document, body_model: SmplhMesh) -> None:
    """Add the SMPL-H body mesh with its four-joint skin and smooth normals."""
    indices = body_model.faces.reshape(-1)
    index_type = np.uint16 if len(body_model.vertices) <= np.iinfo(np.uint16).max else np.uint32
    _add_skinned_mesh(
        document,
        "body",
        body_model.vertices.astype(np.float32),
        indices.astype(index_type),
        body_model.joints.astype(np.uint16),
        body_model.weights.astype(np.float32),
        normals=body_model.vertex_normals().astype(np.float32),
    )


def _add_skinned_mesh(
    document: _Document,
    name: str,
    positions: np.ndarray,
    indices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    normals: np.ndarray | None = None,
) -> None:
    """Add mesh 0 and its node, skinned by skin 0: ``(V, 3)`` positions, ``(3F,)`` indices,
    ``(V, 4)`` joints and weights, optional ``(V, 3)`` normals."""
    library, gltf = document.library, document.gltf
    attributes = library.Attributes(
        POSITION=document.accessor(positions, "VEC3", library.ARRAY_BUFFER, bounds=True),
        NORMAL=None
        if normals is None
        else document.accessor(normals, "VEC3", library.ARRAY_BUFFER),
        JOINTS_0=document.accessor(joints, "VEC4", library.ARRAY_BUFFER),
        WEIGHTS_0=document.accessor(weights, "VEC4", library.ARRAY_BUFFER),
    )
    primitive = library.Primitive(
        attributes=attributes,
        indices=document.accessor(indices, "SCALAR", library.ELEMENT_ARRAY_BUFFER),
    )
    gltf.meshes.append(library.Mesh(name=name, primitives=[primitive]))
    gltf.nodes.append(library.Node(name=name, mesh=0, skin=0))


def _add_scene(document: _Document) -> None:
    """Add the scene: the root joint and the mesh node."""
    gltf = document.gltf
    gltf.scenes.append(document.library.Scene(nodes=[0, NUM_JOINTS]))
    gltf.scene = 0


def _bone_mesh(rest: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return vertices ``(V, 3)``, triangle indices ``(3F,)`` and each vertex's joint ``(V,)``."""
    faces = np.array(
        [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1], [5, 2, 1], [5, 3, 2], [5, 4, 3], [5, 1, 4]]
    )
    positions, indices, bound = [], [], []
    for joint in range(1, NUM_JOINTS):
        start, end = rest[PARENTS[joint]], rest[joint]
        bone = end - start
        length = float(np.linalg.norm(bone))
        if length < 1e-6:
            continue
        helper = np.eye(3)[int(np.argmin(np.abs(bone)))]
        side = np.cross(bone, helper)
        side *= _BONE_WIDTH * length / np.linalg.norm(side)
        other = np.cross(bone / length, side)
        middle = start + 0.2 * bone
        ring = [middle + side, middle + other, middle - side, middle - other]
        indices.append(faces + len(bound))
        positions += [start, *ring, end]
        bound += [PARENTS[joint]] * 6
    return (
        np.array(positions, dtype=np.float32),
        np.concatenate(indices).reshape(-1).astype(np.uint16),
        np.array(bound),
    )


def _add_animation(document: _Document, motion: Motion, skeleton: Skeleton) -> None:
    """Add one animation: every joint's rotation and the root's translation at every frame."""
    library = document.library
    times = (np.arange(motion.num_frames) / motion.fps).astype(np.float32)
    time_accessor = document.accessor(times, "SCALAR", bounds=True)
    rotations = matrix_to_quaternion(motion.local_rotations(torch.float64)).numpy()
    pelvis = motion.root_translation + skeleton.offsets[0].double().numpy()
    samplers, channels = [], []
    for joint in range(NUM_JOINTS):
        output = document.accessor(rotations[:, joint].astype(np.float32), "VEC4")
        samplers.append(library.AnimationSampler(input=time_accessor, output=output))
        target = library.AnimationChannelTarget(node=joint, path="rotation")
        channels.append(library.AnimationChannel(sampler=len(samplers) - 1, target=target))
    output = document.accessor(pelvis.astype(np.float32), "VEC3")
    samplers.append(library.AnimationSampler(input=time_accessor, output=output))
    target = library.AnimationChannelTarget(node=0, path="translation")
    channels.append(library.AnimationChannel(sampler=len(samplers) - 1, target=target))
    document.gltf.animations.append(
        library.Animation(name="motion", samplers=samplers, channels=channels)
    )
