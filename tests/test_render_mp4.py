"""MP4 previews: every frame at the motion's rate, the same frames whatever the number of
workers, failures that leave no file."""

import os

import numpy as np
import pytest

from both2hands import render
from both2hands.motion.demo import demo_motion
from both2hands.render import render_motion

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="workers are forked processes")
DPI = 30  # an odd pixel size before the even-size adjustment H.264 needs


def _decoded(path):
    """Return the video's frames ``(frames, height, width, 3)`` uint8 and its metadata."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(frame, np.uint8).reshape(height, width, 3) for frame in reader]
    return np.stack(frames), meta


def _files(folder):
    return sorted(path.name for path in folder.rglob("*") if path.is_file())


@pytest.fixture(scope="module")
def motion():
    return demo_motion(num_frames=3 * render._FRAMES_PER_WORKER + 1)


@pytest.fixture(scope="module")
def reference(motion, tmp_path_factory):
    out = render_motion(motion, tmp_path_factory.mktemp("one") / "one.mp4", dpi=DPI, workers=1)
    return _decoded(out)


def test_one_process_writes_every_frame_at_the_motion_rate(motion, reference):
    frames, meta = reference
    assert frames.shape[0] == motion.num_frames
    assert meta["fps"] == pytest.approx(motion.fps)
    assert frames.shape[1] % 2 == 0 and frames.shape[2] % 2 == 0
    assert np.abs(frames[0].astype(float) - frames[-1]).mean() > 1  # it moves


@needs_fork
@pytest.mark.parametrize("workers", [2, 3])
def test_segments_of_forked_workers_join_into_the_same_frames(motion, reference, tmp_path, workers):
    out = render_motion(motion, tmp_path / "anim.mp4", dpi=DPI, workers=workers)
    assert _files(tmp_path) == ["anim.mp4"]
    frames, meta = _decoded(out)
    expected, expected_meta = reference
    assert frames.shape == expected.shape
    assert meta["fps"] == pytest.approx(expected_meta["fps"])
    assert meta["duration"] == pytest.approx(expected_meta["duration"], abs=0.05)
    # The same drawn frames, encoded with key frames elsewhere: lossy-coding differences only.
    difference = np.abs(frames.astype(float) - expected).mean(axis=(1, 2, 3))
    assert difference.max() < 2.0
    shifted = np.abs(frames[1:].astype(float) - expected[:-1]).mean(axis=(1, 2, 3))
    assert difference[1:].mean() < shifted.mean() / 2  # frame k is frame k, not its neighbour


@needs_fork
def test_a_failing_worker_run_is_encoded_by_the_parent(motion, reference, tmp_path, monkeypatch):
    parent, draw = os.getpid(), render._Animation.draw

    def draw_fails_in_a_child(self, frame):
        if os.getpid() != parent:
            raise RuntimeError("worker lost")
        draw(self, frame)

    monkeypatch.setattr(render._Animation, "draw", draw_fails_in_a_child)
    frames, _ = _decoded(render_motion(motion, tmp_path / "anim.mp4", dpi=DPI, workers=2))
    assert frames.shape == reference[0].shape
    assert np.abs(frames.astype(float) - reference[0]).mean() < 2.0


@pytest.mark.parametrize("workers", [1, 2])
def test_failure_mid_animation_leaves_no_file(motion, tmp_path, monkeypatch, workers):
    draw, calls = render._Animation.draw, []

    def failing_draw(self, frame):
        calls.append(1)
        if len(calls) == 3:  # in this process: in the run it draws itself
            raise RuntimeError("disk full")
        draw(self, frame)

    monkeypatch.setattr(render._Animation, "draw", failing_draw)
    with pytest.raises(RuntimeError, match="disk full"):
        render_motion(motion, tmp_path / "anim.mp4", dpi=DPI, workers=workers)
    assert _files(tmp_path) == []


def test_an_ffmpeg_failure_names_the_file_and_says_why(motion, tmp_path, monkeypatch):
    monkeypatch.setattr(render, "_MP4_ENCODING", ("-c:v", "no_such_encoder"))
    with pytest.raises(RuntimeError, match=r"anim\.mp4: ffmpeg could not write the video: .+"):
        render_motion(motion, tmp_path / "anim.mp4", dpi=DPI, workers=1)
    assert _files(tmp_path) == []
