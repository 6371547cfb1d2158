import importlib.util
import os
import threading

import numpy as np
import pytest
from PIL import Image

from both2hands import render
from both2hands.motion.demo import demo_motion
from both2hands.render import render_motion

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


def _fail_drawing_in_children(monkeypatch):
    """Make every forked worker's drawing raise; this process draws as usual."""
    parent, draw = os.getpid(), render._Animation.draw

    def draw_fails_in_a_child(self, frame):
        if os.getpid() != parent:
            raise RuntimeError("worker lost")
        draw(self, frame)

    monkeypatch.setattr(render._Animation, "draw", draw_fails_in_a_child)


needs_ffmpeg = pytest.mark.skipif(
    importlib.util.find_spec("imageio_ffmpeg") is None, reason="MP4 needs imageio-ffmpeg"
)


@pytest.mark.parametrize("suffix", [".gif", pytest.param(".mp4", marks=needs_ffmpeg)])
@pytest.mark.parametrize("workers", [1, 2])
def test_failure_mid_animation_leaves_no_file(tmp_path, monkeypatch, workers, suffix):
    draw = render._Animation.draw
    calls = []

    def failing_draw(self, frame):
        calls.append(1)
        if len(calls) == 3:  # in this process: in the run it draws itself
            raise RuntimeError("disk full")
        draw(self, frame)

    monkeypatch.setattr(render._Animation, "draw", failing_draw)
    motion = demo_motion(num_frames=2 * render._FRAMES_PER_WORKER)
    with pytest.raises(RuntimeError, match="disk full"):
        render_motion(motion, tmp_path / f"anim{suffix}", dpi=DPI, workers=workers)
    assert _files(tmp_path) == []


@pytest.fixture(scope="module")
def forty_frames_each():
    return demo_motion(num_frames=3 * render._FRAMES_PER_WORKER + 1)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="GIF workers are forked processes")
def test_gif_drawn_by_forked_workers_is_the_same_file(forty_frames_each, tmp_path):
    one = render_motion(forty_frames_each, tmp_path / "one.gif", dpi=DPI, workers=1)
    three = render_motion(forty_frames_each, tmp_path / "three.gif", dpi=DPI, workers=3)
    assert three.read_bytes() == one.read_bytes()
    with Image.open(three) as gif:
        assert gif.n_frames == forty_frames_each.num_frames
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=float)
        gif.seek(0)
        assert np.abs(np.asarray(gif.convert("RGB"), dtype=float) - last).mean() > 1  # it moves


@pytest.mark.skipif(not hasattr(os, "fork"), reason="GIF workers are forked processes")
def test_a_failing_worker_run_is_drawn_by_the_parent(forty_frames_each, tmp_path, monkeypatch):
    reference = render_motion(forty_frames_each, tmp_path / "reference.gif", dpi=DPI, workers=1)
    _fail_drawing_in_children(monkeypatch)
    out = render_motion(forty_frames_each, tmp_path / "anim.gif", dpi=DPI, workers=2)
    assert out.read_bytes() == reference.read_bytes()


def test_without_a_process_to_fork_the_caller_draws_every_run(
    forty_frames_each, tmp_path, monkeypatch
):
    reference = render_motion(forty_frames_each, tmp_path / "reference.gif", dpi=DPI, workers=1)

    def no_process():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(render.os, "fork", no_process)
    out = render_motion(forty_frames_each, tmp_path / "anim.gif", dpi=DPI, workers=3)
    assert out.read_bytes() == reference.read_bytes()


def test_drawing_workers_default_and_limits(monkeypatch):
    monkeypatch.setattr(render.os, "sched_getaffinity", lambda pid: set(range(16)), raising=False)
    monkeypatch.setattr(render.sys, "platform", "linux")
    per = render._FRAMES_PER_WORKER
    assert render._drawing_workers(300, None) == render._MAX_WORKERS  # capped
    assert render._drawing_workers(2 * per + 1, None) == 2  # each worker at least `per` frames
    assert render._drawing_workers(per - 1, None) == 1
    assert render._drawing_workers(300, 3) == 3
    from_a_thread = []
    thread = threading.Thread(
        target=lambda: from_a_thread.append(render._drawing_workers(300, None))
    )
    thread.start()
    thread.join()
    assert from_a_thread == [1]  # a server's request handler: no fork by default
    monkeypatch.setattr(render.sys, "platform", "darwin")
    assert render._drawing_workers(300, None) == 1
    with pytest.raises(ValueError, match="workers must be at least 1, got 0"):
        render._drawing_workers(300, 0)


# MP4: every frame at the motion's rate, the same frames whatever the number of workers.


def _decoded(path):
    """Return the video's frames ``(frames, height, width, 3)`` uint8 and its metadata."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(frame, np.uint8).reshape(height, width, 3) for frame in reader]
    return np.stack(frames), meta


@pytest.fixture(scope="module")
def mp4_reference(forty_frames_each, tmp_path_factory):
    folder = tmp_path_factory.mktemp("one")
    return _decoded(render_motion(forty_frames_each, folder / "one.mp4", dpi=DPI, workers=1))


@needs_ffmpeg
def test_mp4_in_one_process_has_every_frame_at_the_motion_rate(forty_frames_each, mp4_reference):
    frames, meta = mp4_reference
    assert frames.shape[0] == forty_frames_each.num_frames
    assert meta["fps"] == pytest.approx(forty_frames_each.fps)
    assert frames.shape[1] % 2 == 0 and frames.shape[2] % 2 == 0  # DPI 30 gives odd sizes first
    assert np.abs(frames[0].astype(float) - frames[-1]).mean() > 1  # it moves


@needs_ffmpeg
@pytest.mark.skipif(not hasattr(os, "fork"), reason="MP4 workers are forked processes")
@pytest.mark.parametrize("workers", [2, 3])
def test_mp4_segments_of_forked_workers_join_into_the_same_frames(
    forty_frames_each, mp4_reference, tmp_path, workers
):
    out = render_motion(forty_frames_each, tmp_path / "anim.mp4", dpi=DPI, workers=workers)
    assert _files(tmp_path) == ["anim.mp4"]
    frames, meta = _decoded(out)
    expected, expected_meta = mp4_reference
    assert frames.shape == expected.shape
    assert meta["fps"] == pytest.approx(expected_meta["fps"])
    assert meta["duration"] == pytest.approx(expected_meta["duration"], abs=0.05)
    # The same drawn frames, encoded with key frames elsewhere: lossy-coding differences only.
    difference = np.abs(frames.astype(float) - expected).mean(axis=(1, 2, 3))
    assert difference.max() < 2.0
    shifted = np.abs(frames[1:].astype(float) - expected[:-1]).mean(axis=(1, 2, 3))
    assert difference[1:].mean() < shifted.mean() / 2  # frame k is frame k, not its neighbour


@needs_ffmpeg
@pytest.mark.skipif(not hasattr(os, "fork"), reason="MP4 workers are forked processes")
def test_a_failing_mp4_worker_run_is_encoded_by_the_parent(
    forty_frames_each, mp4_reference, tmp_path, monkeypatch
):
    _fail_drawing_in_children(monkeypatch)
    out = render_motion(forty_frames_each, tmp_path / "anim.mp4", dpi=DPI, workers=2)
    frames, _ = _decoded(out)
    assert frames.shape == mp4_reference[0].shape
    assert np.abs(frames.astype(float) - mp4_reference[0]).mean() < 2.0


@needs_ffmpeg
def test_an_ffmpeg_failure_names_the_file_and_says_why(forty_frames_each, tmp_path, monkeypatch):
    monkeypatch.setattr(render, "_MP4_ENCODING", ("-c:v", "no_such_encoder"))
    with pytest.raises(RuntimeError, match=r"anim\.mp4: ffmpeg could not write the video: .+"):
        render_motion(forty_frames_each, tmp_path / "anim.mp4", dpi=DPI, workers=1)
    assert _files(tmp_path) == []
