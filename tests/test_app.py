"""The web app (``both2hands app``) served on a free localhost port and called with
``gradio_client``, on a tiny random model: outputs are checked as the files a user downloads."""

from __future__ import annotations

import re
import socket
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

gr = pytest.importorskip("gradio", reason="the web app needs the app extra (pip install -e .[app])")
client_module = pytest.importorskip("gradio_client", reason="the app tests need gradio_client")

from both2hands.app import EXAMPLE_BODY, AppLimits, HandsApp, serve  # noqa: E402
from both2hands.geometry import JOINT_NAMES, axis_angle_to_matrix  # noqa: E402
from both2hands.motion import load_amass, load_both57m, load_bvh  # noqa: E402
from both2hands.pipeline import Both2HandsPipeline  # noqa: E402

# Gradio's queue calls pandas options that pandas 3 deprecates; not ours to fix.
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:gradio.queueing")

SETTINGS = (1, 0, 2.0, "dpm", 3)  # samples, seed, guidance, sampler, steps


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def tiny_pipe(tiny_model_folder) -> Both2HandsPipeline:
    return Both2HandsPipeline.from_pretrained(tiny_model_folder)


@pytest.fixture(scope="module")
def served(tiny_pipe):
    with serve(tiny_pipe, port=_free_port(), quiet=True, warm_up=False) as running:
        yield running


@pytest.fixture
def client(served, tmp_path):
    return client_module.Client(served.url, download_files=str(tmp_path), verbose=False)


def _generate(client, text, source, upload=None, clip=0, frames=20, settings=SETTINGS):
    upload = None if upload is None else client_module.handle_file(str(upload))
    return client.predict(text, source, upload, clip, frames, *settings, api_name="/generate")


def _downloads(files: list[str]) -> tuple[list[Path], list[Path]]:
    paths = [Path(f) for f in files]
    return [p for p in paths if p.suffix == ".npz"], [p for p in paths if p.suffix == ".bvh"]


def _request_folders(served) -> int:
    folder = served.folder / "requests"
    return len(list(folder.iterdir())) if folder.is_dir() else 0


def test_text_only_gives_hands_on_a_still_body_and_a_matching_bvh(client) -> None:
    status, files = _generate(client, "make a fist", "still body", frames=20)
    assert status.startswith("**") and "1 sample(s) of 20 frames" in status
    assert all(f" {part} " in status for part in ("body", "encode", "sample", "npz", "bvh"))
    (npz,), (bvh,) = _downloads(files)
    with np.load(npz) as arrays:
        poses = arrays["poses"]
    assert poses.shape == (20, 156)
    hands = poses[:, 66:156].reshape(20, 30, 3)
    assert np.isfinite(hands).all() and np.abs(hands).max() > 1e-3
    # The BVH holds the same hands: its finger rotations equal the npz's axis-angles.
    read = load_bvh(bvh)
    columns = [read.names.index(name) for name in JOINT_NAMES[22:]]
    expected = axis_angle_to_matrix(torch.from_numpy(hands)).numpy()
    np.testing.assert_allclose(read.rotations[:, columns], expected, atol=1e-6)


def test_example_body_keeps_the_body_and_every_key(client) -> None:
    status, files = _generate(client, "wave with the right hand", "example body")
    body = load_amass(EXAMPLE_BODY)
    assert f"of {body.num_frames} frames" in status
    (npz,), _ = _downloads(files)
    with np.load(npz) as result, np.load(EXAMPLE_BODY) as source:
        assert set(result.files) >= set(source.files)
        np.testing.assert_array_equal(result["trans"], source["trans"])
        np.testing.assert_array_equal(result["poses"][:, :66], source["poses"][:, :66])
        assert result["poses"][:, 66:156].reshape(-1, 30, 3).shape == (body.num_frames, 30, 3)
        assert not np.allclose(result["poses"][:, 66:], source["poses"][:, 66:])


def test_several_samples_give_one_npz_and_one_bvh_each(client) -> None:
    _, files = _generate(client, "make a fist", "still body", settings=(3, 1, 2.0, "ddim", 2))
    npzs, bvhs = _downloads(files)
    assert [p.name for p in npzs] == [f"hands_{k:03d}.npz" for k in range(3)]
    assert [p.name for p in bvhs] == [f"hands_{k:03d}.bvh" for k in range(3)]
    hands = [np.load(p)["poses"][:, 66:] for p in npzs]
    assert not np.allclose(hands[0], hands[1])


def test_a_bvh_body_comes_back_as_the_same_file_with_new_fingers(client) -> None:
    _, files = _generate(client, None, "example body")
    (npz,), (bvh,) = _downloads(files)
    _, again = _generate(client, "make a fist", "upload", upload=bvh)
    (second_npz,), (second_bvh,) = _downloads(again)
    with np.load(npz) as first, np.load(second_npz) as result:
        np.testing.assert_allclose(result["trans"], first["trans"], atol=1e-6)
        first_body = torch.from_numpy(first["poses"][:, :66].reshape(-1, 22, 3))
        body = torch.from_numpy(result["poses"][:, :66].reshape(-1, 22, 3))
        torch.testing.assert_close(
            axis_angle_to_matrix(body), axis_angle_to_matrix(first_body), atol=1e-6, rtol=0
        )
        hands = result["poses"][:, 66:].reshape(-1, 30, 3)
    source, written = load_bvh(bvh), load_bvh(second_bvh)
    header = bvh.read_text().split("MOTION")[0]
    assert second_bvh.read_text().split("MOTION")[0] == header  # the user's own hierarchy
    fingers = [source.names.index(name) for name in JOINT_NAMES[22:]]
    others = [k for k in range(len(source.names)) if k not in fingers]
    np.testing.assert_array_equal(written.root_positions, source.root_positions)
    np.testing.assert_allclose(written.rotations[:, others], source.rotations[:, others], atol=1e-9)
    expected = axis_angle_to_matrix(torch.from_numpy(hands)).numpy()
    np.testing.assert_allclose(written.rotations[:, fingers], expected, atol=1e-5)


def test_the_3d_view_is_a_glb_of_the_first_sample_offered_for_download(client) -> None:
    pygltflib = pytest.importorskip("pygltflib", reason="the 3D view needs pygltflib")
    status, files = _generate(client, "make a fist", "still body", frames=16)
    glb, offered, with_view = client.predict(status, api_name="/view3d")
    glb = Path(glb)
    assert glb.suffix == ".glb" and re.fullmatch(
        re.escape(status) + r"; 3D view \d+\.\d\d s", with_view
    )
    assert sorted(Path(f).name for f in files) == ["hands.bvh", "hands.npz"]
    assert sorted(Path(f).name for f in offered) == ["hands.bvh", "hands.glb", "hands.npz"]
    gltf = pygltflib.GLTF2().load(str(glb))
    assert [node.name for node in gltf.nodes if node.name in JOINT_NAMES] == list(JOINT_NAMES)
    (animation,) = gltf.animations
    keys = gltf.accessors[animation.samplers[0].input]
    assert keys.count == 16 and keys.max[0] == pytest.approx(15 / 30, abs=1e-6)


def test_a_both57m_clip_is_chosen_by_its_index(client, both57m_example_path) -> None:
    clips = load_both57m(both57m_example_path)
    status, files = _generate(client, "make a fist", "upload", both57m_example_path, clip=2)
    assert f"of {clips[2].num_frames} frames" in status
    (npz,), _ = _downloads(files)
    np.testing.assert_allclose(np.load(npz)["trans"], clips[2].root_translation, atol=1e-6)
    with pytest.raises(client_module.exceptions.AppError) as error:
        _generate(client, "make a fist", "upload", both57m_example_path, clip=len(clips))
    assert "clip index out of range" in str(error.value)


def test_the_strip_and_the_animation_follow_the_result(client) -> None:
    status, _ = _generate(
        client, "make a fist", "still body", frames=12, settings=(2, *SETTINGS[1:])
    )
    strip, with_strip = client.predict(status, api_name="/strip")
    with Image.open(strip) as image:  # 6 frames of 3 in, one 4.35 in row a sample, 100 dpi
        assert image.format == "PNG" and image.size == (1800, 2 * 435 + 25)
    assert re.fullmatch(re.escape(status) + r"; strip \d+\.\d\d s", with_strip)
    video, with_animation = client.predict(with_strip, api_name="/animate")
    video = Path(video["video"] if isinstance(video, dict) else video)
    assert video.suffix == ".mp4" and video.read_bytes()[4:8] == b"ftyp"
    assert re.fullmatch(re.escape(with_strip) + r"; animation \d+\.\d\d s", with_animation)


@pytest.mark.parametrize(
    ("name", "content", "expected"),
    [
        ("bad.npz", b"not a zip archive", "bad.npz: not an .npz archive"),
        ("bad.bvh", b"HIERARCHY\nROOT hips\n", "bad.bvh: line 2: expected '{'"),
        ("body.txt", b"poses", "Invalid file type"),  # refused by Gradio itself
    ],
)
def test_a_bad_upload_gives_one_line_naming_the_file_and_writes_nothing(
    client, served, tmp_path, name, content, expected
) -> None:
    path = tmp_path / "upload" / name
    path.parent.mkdir()
    path.write_bytes(content)
    before = _request_folders(served)
    with pytest.raises(client_module.exceptions.AppError) as error:
        _generate(client, "make a fist", "upload", path)
    message = str(error.value)
    assert expected in message and "\n" not in message and "Traceback" not in message
    assert str(served.folder) not in message  # the server's upload path is not shown
    assert _request_folders(served) == before


def test_no_prompt_and_no_body_is_refused(client) -> None:
    with pytest.raises(client_module.exceptions.AppError, match="Type a prompt"):
        _generate(client, "   ", "still body")


def test_limits_are_enforced_before_any_work(tiny_pipe, tmp_path) -> None:
    app = HandsApp(tiny_pipe, tmp_path, AppLimits(max_samples=2, max_text_chars=10, max_seconds=1))
    with pytest.raises(gr.Error, match="Samples must be 1 to 2"):
        app.generate("fist", "still body", num_samples=3)
    with pytest.raises(gr.Error, match="at most 10 are allowed"):
        app.generate("make a tight fist", "still body")
    with pytest.raises(gr.Error, match="A still body needs 2 to 30 frames, got 31"):
        app.generate("fist", "still body", still_frames=31)
    with pytest.raises(gr.Error, match="at most 1 s"):
        app.generate("fist", "example body")
    assert not (tmp_path / "requests").exists()


def test_the_server_warms_up_stops_and_its_files_are_removed(tiny_pipe) -> None:
    port = _free_port()
    with serve(tiny_pipe, port=port, quiet=True) as running:
        assert _request_folders(running) == 0  # the warm-up request left nothing behind
        client = client_module.Client(
            running.url, download_files=str(running.folder / "client"), verbose=False
        )
        _generate(client, "make a fist", "still body", frames=8)
        assert (running.folder / "gradio").is_dir() and _request_folders(running) == 1
    assert not running.folder.exists()
    with socket.socket() as probe:
        assert probe.connect_ex(("127.0.0.1", port)) != 0


def test_the_timing_choice_reaches_the_model_and_bad_ones_are_refused(
    timed_pipeline, tmp_path
) -> None:
    from both2hands.app import TIMINGS, _own_timing

    pipe, told = timed_pipeline
    app = HandsApp(pipe, tmp_path / "work", AppLimits(max_samples=16))
    request = dict(still_frames=20, num_samples=16, sampler="ddim", steps=2)
    app.generate("wave", "still body", **request, timing="most likely")
    assert (told[-1] == 7).all()
    app.generate("wave", "still body", **request, timing="drawn")  # bin 7 with p = 0.23
    assert (told[-1] == 7).any() and (told[-1] != 7).any()
    with pytest.raises(gr.Error, match="Unknown timing 'sometimes'; expected one of most likely"):
        app.generate("wave", "still body", **request, timing="sometimes")
    assert _own_timing(0.0) == "most likely" and _own_timing(1.0) == "drawn"
    assert TIMINGS == {"most likely": 0.0, "drawn": 1.0}
    app.generate("wave", "still body", **request, right_when=0.25)  # the 3rd tenth: bin 2
    assert told[-1].tolist() == [[7, 2]] * 16
    app.generate("wave", "still body", **request, left_when=1.0, right_when=0.0)
    assert told[-1].tolist() == [[9, 0]] * 16
    with pytest.raises(gr.Error, match=r"When the left hand moves must be a fraction of the clip"):
        app.generate("wave", "still body", **request, left_when=1.5)


def test_a_model_without_timing_bins_refuses_a_told_time(tiny_pipe, tmp_path) -> None:
    app = HandsApp(tiny_pipe, tmp_path / "work", AppLimits())
    with pytest.raises(gr.Error, match="This model has no timing bins"):
        app.generate("wave", "still body", still_frames=20, steps=2, right_when=0.5)
