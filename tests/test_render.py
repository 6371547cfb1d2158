import dataclasses
import math

import numpy as np
import pytest
from PIL import Image

from both2hands import render
from both2hands.geometry import Skeleton
from both2hands.motion.demo import demo_motion
from both2hands.render import render_motion, render_strip

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DPI = 30


@pytest.fixture(scope="module")
def tiny():
    return demo_motion(num_frames=6)


def _files(folder):
    return sorted(path.name for path in folder.rglob("*") if path.is_file())


def test_png_strip(tiny, tmp_path):
    out = render_motion(tiny, tmp_path / "strip.png", dpi=DPI)
    assert out == tmp_path / "strip.png"
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    assert _files(tmp_path) == ["strip.png"]


def test_gif_has_one_frame_per_motion_frame_at_the_motion_rate(tiny, tmp_path):
    out = render_motion(tiny, tmp_path / "anim.gif", dpi=DPI)
    assert out.read_bytes()[:6] == b"GIF89a"
    with Image.open(out) as gif:
        assert gif.n_frames == tiny.num_frames
        delays = []
        for frame in range(gif.n_frames):
            gif.seek(frame)
            delays.append(gif.info["duration"])
    assert sum(delays) == pytest.approx(1000 * tiny.num_frames / tiny.fps, abs=10)


def test_gif_above_30_fps_draws_every_kth_frame_and_keeps_real_time(tmp_path):
    motion = demo_motion(num_frames=8, fps=120.0)
    out = render_motion(motion, tmp_path / "fast.gif", dpi=DPI)
    with Image.open(out) as gif:
        assert gif.n_frames == 2  # every 4th frame, played at 30 fps
        delays = []
        for frame in range(gif.n_frames):
            gif.seek(frame)
            delays.append(gif.info["duration"])
    assert sum(delays) == pytest.approx(1000 * 8 / 120, abs=10)


def test_max_frames_limits_the_animation(tiny, tmp_path):
    out = render_motion(tiny, tmp_path / "short.gif", max_frames=3, dpi=DPI)
    with Image.open(out) as gif:
        assert gif.n_frames == 3


def test_mp4(tiny, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = render_motion(tiny, tmp_path / "anim.mp4", dpi=DPI)
    data = out.read_bytes()
    assert len(data) > 100
    assert data[4:8] == b"ftyp"
    assert _files(tmp_path) == ["anim.mp4"]


def test_unknown_suffix_raises_and_writes_nothing(tiny, tmp_path):
    with pytest.raises(ValueError, match=r"'\.txt'.*\.gif, \.mp4, \.png"):
        render_motion(tiny, tmp_path / "sub" / "preview.txt")
    assert _files(tmp_path) == [] and not (tmp_path / "sub").exists()


def test_missing_output_folder_is_created(tiny, tmp_path):
    out = render_motion(tiny, tmp_path / "a" / "b" / "strip.png", dpi=DPI)
    assert out.is_file()


def test_failure_mid_animation_leaves_no_file(tiny, tmp_path, monkeypatch):
    grab = render._GifWriter.grab_frame
    calls = []

    def failing_grab(self, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("disk full")
        grab(self, **kwargs)

    monkeypatch.setattr(render._GifWriter, "grab_frame", failing_grab)
    with pytest.raises(RuntimeError, match="disk full"):
        render_motion(tiny, tmp_path / "anim.gif", dpi=DPI)
    assert _files(tmp_path) == []


def test_failure_keeps_an_existing_output_unchanged(tiny, tmp_path, monkeypatch):
    out = tmp_path / "strip.png"
    out.write_bytes(b"old preview")

    def failing_save(self, fp, format=None, **kwargs):
        with open(fp, "wb") as file:
            file.write(b"half a png")
        raise OSError("interrupted")

    monkeypatch.setattr(render.Image.Image, "save", failing_save)
    with pytest.raises(OSError, match="interrupted"):
        render_motion(tiny, out, dpi=DPI)
    assert out.read_bytes() == b"old preview"
    assert _files(tmp_path) == ["strip.png"]


def test_one_batched_forward_kinematics_call_for_all_frames(tiny, tmp_path, monkeypatch):
    calls = []
    original = render.forward_kinematics

    def counting(local_rotations, *args, **kwargs):
        calls.append(tuple(local_rotations.shape))
        return original(local_rotations, *args, **kwargs)

    monkeypatch.setattr(render, "forward_kinematics", counting)
    render_motion(tiny, tmp_path / "anim.gif", dpi=DPI)
    assert calls == [(tiny.num_frames, 52, 3, 3)]


def test_z_up_motion_renders_like_its_y_up_original(tiny, tmp_path):
    # Raw AMASS data is Z-up: the same motion turned +90° about X (Y → Z, the pelvis kept at the
    # same world point) must come out upright and identical.
    turn = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    pelvis = Skeleton.default().offsets[0].numpy()
    z_up = dataclasses.replace(
        tiny,
        root_orient=np.tile([math.pi / 2, 0.0, 0.0], (tiny.num_frames, 1)),
        root_translation=np.tile(turn @ pelvis - pelvis, (tiny.num_frames, 1)),
    )
    render_motion(tiny, tmp_path / "y.png", dpi=DPI)
    render_motion(z_up, tmp_path / "z.png", dpi=DPI)
    y_pixels = np.asarray(Image.open(tmp_path / "y.png").convert("L"), dtype=float)
    z_pixels = np.asarray(Image.open(tmp_path / "z.png").convert("L"), dtype=float)
    assert y_pixels.shape == z_pixels.shape
    assert np.abs(y_pixels - z_pixels).mean() < 0.05


def test_strip_of_several_motions(tiny, tmp_path):
    one = render_strip([tiny], tmp_path / "one.png", dpi=DPI)
    two = render_strip([tiny, demo_motion(4)], tmp_path / "two.png", titles=["a", "b"], dpi=DPI)
    with Image.open(one) as single, Image.open(two) as double:
        assert double.width == single.width
        assert double.height > 1.8 * single.height


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fps": 0.0}, "fps"),
        ({"max_frames": 0}, "max_frames"),
    ],
)
def test_bad_arguments_raise(tiny, tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        render_motion(tiny, tmp_path / "anim.gif", **kwargs)
    assert _files(tmp_path) == []


def test_bad_motions_raise(tiny, tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        render_motion(tiny.slice(0, 0), tmp_path / "x.gif")
    broken = tiny.with_hands(np.full((tiny.num_frames, 30, 3), np.nan))
    with pytest.raises(ValueError, match="NaN"):
        render_motion(broken, tmp_path / "x.png")
    with pytest.raises(ValueError, match="titles"):
        render_strip([tiny], tmp_path / "x.png", titles=["a", "b"])
    with pytest.raises(ValueError, match=r"\.png"):
        render_strip([tiny], tmp_path / "x.gif")
    assert _files(tmp_path) == []
