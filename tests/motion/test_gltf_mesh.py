"""The SMPL-H body mesh in glTF, read back with pygltflib: the shaped rest vertices, the four-joint
skin, and linear blend skinning of the file (what a viewer does) against ``smplx.SMPLH`` with its
pose-corrective blend shapes set to zero; the CLI options and their errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import roma
import torch

from both2hands.cli import main
from both2hands.geometry import PARENTS, Skeleton
from both2hands.geometry.frames import up_axis_rotation
from both2hands.motion import Motion, save_amass
from both2hands.motion.bvh_rig import read_rig_bvh
from both2hands.motion.gltf import save_gltf
from both2hands.motion.gltf_mesh import SmplhMesh

pygltflib = pytest.importorskip("pygltflib")

NUM_VERTICES = 6890  # smplx selects extra joints by SMPL-H vertex ids, so the mesh size is fixed
NUM_BETAS = 10
TOLERANCE = 1e-5  # metres: the file holds float32 vertices, matrices and quaternions


def _synthetic_smplh_npz(path: Path, seed: int = 0) -> dict[str, np.ndarray]:
    """Write a random SMPL-H-shaped model without hand PCA, like AMASS's model.npz; return it."""
    rng = np.random.default_rng(seed)
    regressor = rng.random((52, NUM_VERTICES)) * (rng.random((52, NUM_VERTICES)) < 0.002)
    regressor[:, 0] += 1e-3  # no empty rows
    regressor /= regressor.sum(axis=1, keepdims=True)
    weights = rng.random((NUM_VERTICES, 52)) ** 4  # a few large weights per vertex, as in SMPL
    weights /= weights.sum(axis=1, keepdims=True)
    kintree = np.stack([np.array(PARENTS, dtype=np.int64), np.arange(52)])
    kintree[0, 0] = 4294967295  # SMPL files store the root's parent as uint32 -1
    arrays = {
        "v_template": rng.normal(scale=0.3, size=(NUM_VERTICES, 3)),
        "shapedirs": rng.normal(scale=0.01, size=(NUM_VERTICES, 3, NUM_BETAS)),
        # Non-zero pose correctives: glTF cannot play them, so the file must leave them out.
        "posedirs": rng.normal(scale=0.01, size=(NUM_VERTICES, 3, 51 * 9)),
        "J_regressor": regressor,
        "weights": weights,
        "kintree_table": kintree,
        "f": rng.integers(0, NUM_VERTICES, size=(200, 3)).astype(np.uint32),
    }
    np.savez(path, **arrays)
    return arrays


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    path = tmp_path_factory.mktemp("smplh") / "model.npz"
    return path, _synthetic_smplh_npz(path)


def _motion(frames: int = 3, up_axis: str = "y", seed: int = 1) -> Motion:
    rng = np.random.default_rng(seed)
    poses = rng.uniform(-0.8, 0.8, size=(frames, 156))
    betas = rng.normal(size=16)  # AMASS stores 16; the model has NUM_BETAS
    return Motion.from_poses(
        poses, rng.normal(scale=0.3, size=(frames, 3)), fps=30.0, betas=betas, up_axis=up_axis
    )


def _load(path: Path):
    gltf = pygltflib.GLTF2().load(str(path))
    if path.suffix == ".gltf":
        gltf.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    return gltf, gltf.binary_blob()


def _read(gltf, blob: bytes, index: int) -> np.ndarray:
    """Return accessor ``index`` as ``(count, width)``."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    dtype = {
        pygltflib.FLOAT: np.float32,
        pygltflib.UNSIGNED_SHORT: np.uint16,
        pygltflib.UNSIGNED_INT: np.uint32,
    }[accessor.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
    data = np.frombuffer(blob, dtype=dtype, count=accessor.count * width, offset=view.byteOffset)
    return data.reshape(accessor.count, width)


def _skinned_vertices(gltf, blob: bytes) -> np.ndarray:
    """Return ``(frames, V, 3)``: the file's mesh skinned by its animation, as a viewer does it.

    Each joint's world matrix comes from its node's animated rotation and (rest or animated)
    translation down the node tree; a vertex moves by ``sum_k w_k W_{j_k} B_{j_k}``, with ``B``
    the skin's inverse bind matrices.
    """
    (animation,) = gltf.animations
    animated: dict[tuple[int, str], np.ndarray] = {}
    for channel in animation.channels:
        values = _read(gltf, blob, animation.samplers[channel.sampler].output)
        animated[channel.target.node, channel.target.path] = values.astype(np.float64)
    frames = len(_read(gltf, blob, animation.samplers[0].input))
    (skin,) = gltf.skins
    parent = {child: node for node, n in enumerate(gltf.nodes) for child in n.children or []}
    world = {}
    for node in skin.joints:  # SMPL-H order: each parent before its children
        local = np.broadcast_to(np.eye(4), (frames, 4, 4)).copy()
        local[:, :3, :3] = roma.unitquat_to_rotmat(
            torch.from_numpy(animated[node, "rotation"])
        ).numpy()
        rest = np.array(gltf.nodes[node].translation, dtype=np.float64)
        local[:, :3, 3] = animated.get((node, "translation"), rest[None])
        world[node] = world[parent[node]] @ local if node in parent else local
    inverse_bind = _read(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4)
    skinning = np.stack(
        [world[node] @ inverse_bind[k].T.astype(np.float64) for k, node in enumerate(skin.joints)],
        axis=1,
    )  # (frames, 52, 4, 4); glTF matrices are column-major
    attributes = gltf.meshes[0].primitives[0].attributes
    positions = _read(gltf, blob, attributes.POSITION).astype(np.float64)
    joints = _read(gltf, blob, attributes.JOINTS_0).astype(np.int64)
    weights = _read(gltf, blob, attributes.WEIGHTS_0).astype(np.float64)
    blended = np.einsum("vk,fvkij->fvij", weights, skinning[:, joints])
    homogeneous = np.concatenate([positions, np.ones((len(positions), 1))], axis=1)
    return np.einsum("fvij,vj->fvi", blended, homogeneous)[..., :3]


def _smplx_vertices(model_path: Path, motion: Motion) -> np.ndarray:
    """Return ``(frames, V, 3)`` posed vertices of ``smplx.SMPLH`` with ``posedirs`` zeroed and
    each vertex's skin cut to its four largest weights, renormalised (what glTF can hold)."""
    import smplx
    from smplx.utils import Struct

    from both2hands.geometry._smplh import load_smplh_struct

    data = load_smplh_struct(model_path)
    data.pop("_path")
    data["posedirs"] = np.zeros_like(data["posedirs"])
    weights = data["weights"]
    fifth = np.sort(weights, axis=1)[:, -5:-4]
    weights = np.where(weights > fifth, weights, 0.0)
    data["weights"] = weights / weights.sum(axis=1, keepdims=True)
    body = smplx.SMPLH(
        str(model_path),
        data_struct=Struct(**data),
        num_betas=NUM_BETAS,
        use_pca=False,
        flat_hand_mean=True,
        dtype=torch.float64,
    )
    poses = torch.from_numpy(motion.poses)
    frames = motion.num_frames
    with torch.no_grad():
        output = body(
            betas=torch.from_numpy(motion.betas[:NUM_BETAS]).expand(frames, -1),
            global_orient=poses[:, 0:3],
            body_pose=poses[:, 3:66],
            left_hand_pose=poses[:, 66:111],
            right_hand_pose=poses[:, 111:156],
            transl=torch.from_numpy(motion.root_translation),
        )
    return output.vertices.numpy()


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_mesh_is_the_shaped_template_with_the_models_faces_and_skeleton(
    tmp_path: Path, model, suffix: str
) -> None:
    model_path, arrays = model
    motion = _motion()
    save_gltf(
        tmp_path / f"m{suffix}",
        motion,
        body_model=SmplhMesh.from_file(model_path, betas=motion.betas),
    )
    gltf, blob = _load(tmp_path / f"m{suffix}")
    (mesh,) = gltf.meshes
    assert mesh.name == "body"
    primitive = mesh.primitives[0]
    shaped = arrays["v_template"] + arrays["shapedirs"] @ motion.betas[:NUM_BETAS]
    np.testing.assert_allclose(
        _read(gltf, blob, primitive.attributes.POSITION), shaped, atol=TOLERANCE
    )
    np.testing.assert_array_equal(_read(gltf, blob, primitive.indices).reshape(-1, 3), arrays["f"])
    normals = _read(gltf, blob, primitive.attributes.NORMAL)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    # The joint nodes are the same model's skeleton for the same betas.
    skeleton = Skeleton.from_smplh(model_path, betas=motion.betas)
    translations = np.array([gltf.nodes[j].translation for j in range(1, 52)])
    np.testing.assert_allclose(translations, skeleton.offsets[1:].numpy(), atol=1e-12)


def test_skin_is_each_vertexs_four_largest_weights_renormalised(tmp_path: Path, model) -> None:
    model_path, arrays = model
    save_gltf(tmp_path / "m.glb", _motion(), body_model=SmplhMesh.from_file(model_path))
    gltf, blob = _load(tmp_path / "m.glb")
    attributes = gltf.meshes[0].primitives[0].attributes
    joints = _read(gltf, blob, attributes.JOINTS_0).astype(np.int64)
    weights = _read(gltf, blob, attributes.WEIGHTS_0).astype(np.float64)
    model_weights = arrays["weights"]
    chosen = np.take_along_axis(model_weights, joints, axis=1)
    assert (np.diff(chosen, axis=1) <= 0).all()  # largest first
    np.testing.assert_allclose(chosen.sum(1), np.sort(model_weights, axis=1)[:, -4:].sum(1))
    np.testing.assert_allclose(weights, chosen / chosen.sum(1, keepdims=True), atol=1e-7)
    np.testing.assert_allclose(weights.sum(1), 1.0, atol=1e-6)


@pytest.mark.parametrize("up_axis", ["y", "z"])
def test_skinning_the_file_gives_smplx_posed_vertices_without_pose_correctives(
    tmp_path: Path, model, up_axis: str
) -> None:
    model_path, _ = model
    motion = _motion(up_axis=up_axis)
    save_gltf(
        tmp_path / "m.glb", motion, body_model=SmplhMesh.from_file(model_path, betas=motion.betas)
    )
    gltf, blob = _load(tmp_path / "m.glb")
    expected = _smplx_vertices(model_path, motion)
    # glTF is Y-up: a Z-up motion is the same body turned about the origin.
    expected = expected @ up_axis_rotation(up_axis).double().numpy().T
    np.testing.assert_allclose(_skinned_vertices(gltf, blob), expected, atol=TOLERANCE)


def test_a_skeleton_that_is_not_the_models_is_refused(tmp_path: Path, model) -> None:
    mesh = SmplhMesh.from_file(model[0])
    with pytest.raises(ValueError, match="not the one of the body model"):
        save_gltf(tmp_path / "m.glb", _motion(), Skeleton.default(), body_model=mesh)
    save_gltf(tmp_path / "m.glb", _motion(), mesh.skeleton, body_model=mesh)  # the same: fine


@pytest.mark.filterwarnings("ignore::UserWarning")  # random poses: the up axis is unclear
def test_render_writes_the_body_mesh_shaped_by_the_motions_betas(tmp_path: Path, model) -> None:
    model_path, arrays = model
    motion = _motion(frames=4)
    save_amass(tmp_path / "seq.npz", motion)
    glb = tmp_path / "seq.glb"
    code = main(
        [
            "render",
            str(tmp_path / "seq.npz"),
            "--gltf",
            str(glb),
            "--smplh-model",
            str(model_path),
        ]
    )
    assert code == 0
    gltf, blob = _load(glb)
    shaped = arrays["v_template"] + arrays["shapedirs"] @ motion.betas[:NUM_BETAS]
    positions = _read(gltf, blob, gltf.meshes[0].primitives[0].attributes.POSITION)
    np.testing.assert_allclose(positions, shaped, atol=TOLERANCE)


def test_generate_writes_the_body_mesh_and_the_models_skeleton_in_the_bvh(
    tiny_model_folder: Path, tmp_path: Path, model
) -> None:
    model_path, arrays = model
    glb, bvh = tmp_path / "hands.glb", tmp_path / "hands.bvh"
    code = main(
        [
            "generate", "--text", "make a fist", "--frames", "8", "--out", str(tmp_path / "hands.npz"),
            "--gltf", str(glb), "--bvh", str(bvh), "--smplh-model", str(model_path),
            "--gender", "neutral", "--checkpoint", str(tiny_model_folder), "--sampler", "ddim",
            "--steps", "2", "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    gltf, blob = _load(glb)
    positions = _read(gltf, blob, gltf.meshes[0].primitives[0].attributes.POSITION)
    np.testing.assert_allclose(positions, arrays["v_template"], atol=TOLERANCE)  # no betas: zero
    rig = read_rig_bvh(bvh)
    from both2hands.geometry import JOINT_NAMES

    rest = rig.rest_positions()[[rig.names.index(name) for name in JOINT_NAMES]]
    expected = Skeleton.from_smplh(model_path).rest_joints().numpy()
    np.testing.assert_allclose(rest - rest[0], expected - expected[0], atol=1e-6)


def _pkl(folder: Path) -> Path:
    path = folder / "SMPLH_MALE.pkl"
    path.write_bytes(b"not read")
    return path


def _partial(folder: Path) -> Path:
    path = folder / "partial.npz"
    np.savez(path, v_template=np.zeros((10, 3)))
    return path


def _bad_weights(folder: Path) -> Path:
    arrays = dict(np.load(folder / "model.npz"))
    arrays["weights"] = arrays["weights"][:, :22]
    path = folder / "bad_weights.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    ("make", "names"),
    [
        (lambda folder: folder / "missing.npz", ("missing.npz", "not found")),
        (_pkl, ("SMPLH_MALE.pkl", "unpickling", "model.npz")),
        (_partial, ("partial.npz", "missing key", "weights")),
        (_bad_weights, ("bad_weights.npz", "'weights'", "(6890, 52)")),
    ],
)
def test_bad_model_files_are_one_line_naming_the_file(
    tmp_path: Path, model, capsys, assert_refused, make, names
) -> None:
    (tmp_path / "model.npz").write_bytes(model[0].read_bytes())
    bad = make(tmp_path)
    code = main(["render", "demo", "--gltf", str(tmp_path / "x.glb"), "--smplh-model", str(bad)])
    assert_refused(code, capsys.readouterr().err, *names)
    assert not (tmp_path / "x.glb").exists()


@pytest.mark.parametrize(
    ("command", "names"),
    [
        (
            ["render", "demo", "--out", "x.gif", "--smplh-model", "model.npz"],
            ("--smplh-model", "--gltf"),
        ),
        (["render", "demo", "--gltf", "x.glb", "--gender", "male"], ("--gender", "--smplh-model")),
        (
            ["generate", "--text", "wave", "--out", "x.npz", "--smplh-model", "model.npz"],
            ("--smplh-model", "--gltf"),
        ),
    ],
)
def test_options_without_the_output_they_belong_to_are_refused(
    tmp_path: Path, model, capsys, assert_refused, monkeypatch, command, names
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "model.npz").write_bytes(model[0].read_bytes())
    assert_refused(main(command), capsys.readouterr().err, *names)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["model.npz"]
