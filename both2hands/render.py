"""Skeleton previews of motions: GIF or MP4 animations and PNG strips, with hand close-ups.

Every frame shows three panes: the whole body in a three-quarter view from the front-left, and a
close-up of each hand at a fixed scale, centred on its knuckles (a point rigid with the wrist, so
finger motion does not shift the pane) and seen by a camera that turns with the body's heading
(in front of the chest, 40° off the front towards the midline), so that both the palm and the
curl of the fingers show. The right hand's pane is drawn on the left, as it appears to a viewer
facing the subject. Fingers have one colour each.

Drawing uses matplotlib's Agg canvas directly (no pyplot), so it works without a display and does
not change the backend of the calling process. Joint positions of all frames come from one batched
forward-kinematics call. An animation draws its still parts (panes, titles, legend) once and then,
per frame, only the moving parts over a copy of them, painted straight through the Agg renderer
(``_Painter``): text is most of a full draw's cost and it barely changes from frame to frame, and
most of a moving artist's own draw is Python overhead. Outputs are written to a temporary file
beside the target and renamed into place, so a failure never leaves a partial file.
"""

from __future__ import annotations

import functools
import math
import mmap
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from matplotlib import font_manager
from matplotlib.animation import adjusted_figsize
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgb, to_rgba
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec, SubplotSpec
from matplotlib.lines import Line2D
from matplotlib.markers import MarkerStyle
from matplotlib.patches import Polygon
from matplotlib.path import Path as MplPath
from matplotlib.text import Text
from matplotlib.transforms import Affine2D, IdentityTransform
from PIL import Image, ImageDraw, ImageFont

from both2hands.geometry import (
    JOINT_NAMES,
    LEFT_HAND_JOINTS,
    LEFT_WRIST,
    NUM_BODY_JOINTS,
    PARENTS,
    RIGHT_HAND_JOINTS,
    RIGHT_WRIST,
    Skeleton,
    forward_kinematics,
)
from both2hands.motion.motion import Motion

__all__ = ["SUFFIXES", "render_motion", "render_strip"]

SUFFIXES = (".gif", ".mp4", ".png")
"""Output formats of ``render_motion``, chosen by the file suffix."""

_FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # SMPL-H order within a hand
_LEGEND_ORDER = ("thumb", "index", "middle", "ring", "pinky")
_FINGER_COLOURS = ("#2ca02c", "#1f77b4", "#e377c2", "#9467bd", "#ff7f0e")
_SIDE_COLOURS = {"left": "#1f5fa8", "right": "#c0392b", "centre": "#444444"}
_PALM_COLOUR = "#c9c9c9"
_TIP_FRACTION = 0.8  # fingertip = distal joint + this fraction of the middle phalanx, onwards
# Metres shown around the hand centre (the mean of the four knuckles, about halfway between wrist
# and fingertips): an open adult hand reaches about 0.09 m from it in any direction.
_HAND_HALF_SPAN = 0.11
_BODY_CAMERA = (math.radians(30.0), math.radians(12.0))  # azimuth, elevation
# Hand panes look from in front of the chest, 40° off the front towards the body's midline, so a
# hanging hand (palm facing the thigh) shows its palm and the curl of its fingers.
_HAND_CAMERA = {
    "left": (math.radians(-40.0), math.radians(15.0)),
    "right": (math.radians(40.0), math.radians(15.0)),
}
_MAX_PLAYBACK_FPS = 30.0  # GIF players cannot show shorter frame delays reliably
_STRIP_FRAMES = 6
_GRID_STEP = 0.5
_GRID_LINES = 4  # on each side of the centre
_NECK, _PELVIS, _HEAD = 12, 0, 15
_ANIMATION_DPI = 80
_STRIP_DPI = 100


# ---------------------------------------------------------------------------------------------
# Geometry: joints of the drawn frames, turned Y-up, projected by orthographic cameras.


def _hand_layout(hand: slice, wrist: int) -> dict[str, np.ndarray]:
    """Return, for one hand, joint index arrays: knuckles, finger chains, palm outline."""
    joints = np.arange(hand.start, hand.stop).reshape(5, 3)  # (finger, phalanx)
    thumb, index, middle, pinky, ring = joints[4, 0], *joints[[0, 1, 2, 3], 0]
    return {
        "chains": joints,
        "palm": np.array([wrist, thumb, index, middle, ring, pinky]),
        "knuckles": joints[:4, 0],
        "wrist": np.array([wrist]),
    }


_HANDS = {
    "left": _hand_layout(LEFT_HAND_JOINTS, LEFT_WRIST),
    "right": _hand_layout(RIGHT_HAND_JOINTS, RIGHT_WRIST),
}


def _side(joint: int) -> str:
    name = JOINT_NAMES[joint]
    return "left" if name.startswith("left") else "right" if name.startswith("right") else "centre"


def _up_alignment(positions: np.ndarray) -> np.ndarray:
    """Return the rotation ``(3, 3)`` that turns the motion's up axis into +Y.

    The up axis is the world axis closest to the mean pelvis → neck direction, so Z-up data
    (raw AMASS) and Y-up data (SMPL-H model frame, BOTH57M) both stand upright.
    """
    spine = (positions[:, _NECK] - positions[:, _PELVIS]).mean(0)
    axis = np.zeros(3)
    axis[np.argmax(np.abs(spine))] = np.sign(spine[np.argmax(np.abs(spine))]) or 1.0
    y = np.array([0.0, 1.0, 0.0])
    turn = np.cross(axis, y)
    if not turn.any():
        return np.eye(3) if axis[1] > 0 else np.diag([1.0, -1.0, -1.0])
    cross = np.array([[0, -turn[2], turn[1]], [turn[2], 0, -turn[0]], [-turn[1], turn[0], 0]])
    return np.eye(3) + cross + cross @ cross  # Rodrigues for a 90° turn about a unit axis


def _camera(azimuth: np.ndarray, elevation: float) -> np.ndarray:
    """Return view rotations ``(..., 3, 3)``: rows screen-right, screen-up, towards the camera.

    Azimuth 0 looks at the subject's front (the camera on +Z); positive azimuths move the camera
    towards the subject's left (+X).
    """
    azimuth = np.asarray(azimuth, dtype=np.float64)
    zeros = np.zeros_like(azimuth)
    towards = np.stack(
        (
            np.sin(azimuth) * math.cos(elevation),
            zeros + math.sin(elevation),
            np.cos(azimuth) * math.cos(elevation),
        ),
        -1,
    )
    right = np.stack((np.cos(azimuth), zeros, -np.sin(azimuth)), -1)
    return np.stack((right, np.cross(towards, right), towards), -2)


def _project(points: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Return screen coordinates ``(frames, ..., 2)`` of ``points`` ``(frames, ..., 3)``."""
    view = np.broadcast_to(view, (points.shape[0], 3, 3))
    return np.einsum("fij,f...j->f...i", view[:, :2], points)


@dataclass(frozen=True)
class _Scene:
    """Screen coordinates of every drawn item, per frame ``f`` of the drawn frames."""

    times: np.ndarray  # (f,) seconds
    source_frames: np.ndarray  # (f,) frame numbers in the motion
    body_bones: np.ndarray  # (f, 21, 2, 2)
    body_hand_bones: np.ndarray  # (f, 40, 2, 2)
    head: np.ndarray  # (f, 2)
    floor: np.ndarray  # (f, lines, 2, 2)
    body_limits: tuple[float, float, float, float]
    hands: dict[str, dict[str, np.ndarray]]  # side → palm (f, 6, 2), bones (f, 20, 2, 2), ...


def _chain_segments(
    points: np.ndarray, chains: np.ndarray, tips: np.ndarray, wrist: int
) -> tuple[np.ndarray, np.ndarray]:
    """Return metacarpal ``(f, 5, 2, d)`` and finger ``(f, 15, 2, d)`` segments of one hand."""
    roots = np.broadcast_to(points[:, [wrist]], (points.shape[0], 5, points.shape[-1]))
    metacarpals = np.stack((roots, points[:, chains[:, 0]]), -2)
    path = np.concatenate((points[:, chains], tips[:, :, None]), axis=2)  # (f, 5, 4, d)
    fingers = np.stack((path[:, :, :-1], path[:, :, 1:]), -2).reshape(points.shape[0], 15, 2, -1)
    return metacarpals, fingers


def _posed_joints(
    motion: Motion, skeleton: Skeleton, frames: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Return Y-up global rotations ``(f, 52, 3, 3)``, positions ``(f, 52, 3)`` and fingertips.

    One forward-kinematics call covers all ``frames``. Fingertips ``(f, 5, 3)`` per side continue
    each distal joint by ``_TIP_FRACTION`` of its own rest offset, turned by its rotation.
    """
    rotations, positions = forward_kinematics(
        motion.local_rotations(torch.float64)[frames],
        skeleton.offsets,
        skeleton.parents,
        torch.as_tensor(motion.root_translation[frames], dtype=torch.float64),
    )
    rotations, positions = rotations.numpy(), positions.numpy()
    if not np.isfinite(positions).all():
        raise ValueError(f"{motion.source}: the motion has NaN or Inf rotations or translations.")
    align = _up_alignment(positions)
    positions = positions @ align.T
    rotations = align @ rotations
    offsets = skeleton.offsets.numpy()
    tips = {}
    for side, layout in _HANDS.items():
        distal = layout["chains"][:, 2]
        turned = np.einsum("fjab,jb->fja", rotations[:, distal], offsets[distal])
        tips[side] = positions[:, distal] + _TIP_FRACTION * turned
    return rotations, positions, tips


def _hand_scene(
    side: str, positions: np.ndarray, tips: np.ndarray, heading: np.ndarray
) -> dict[str, np.ndarray]:
    """Return the screen coordinates of one hand's pane, relative to the hand centre."""
    layout = _HANDS[side]
    azimuth, elevation = _HAND_CAMERA[side]
    view = _camera(heading + azimuth, elevation)
    hand_centre = positions[:, layout["knuckles"]].mean(1)
    local = positions - hand_centre[:, None]
    local_tips = tips - hand_centre[:, None]
    wrist = int(layout["wrist"][0])
    metacarpals, fingers = _chain_segments(local, layout["chains"], local_tips, wrist)
    joints = np.concatenate((local[:, layout["chains"].reshape(-1)], local_tips), 1)
    return {
        "palm": _project(local[:, layout["palm"]], view),
        "metacarpals": _project(metacarpals, view),
        "fingers": _project(fingers, view),
        "joints": _project(joints, view),
        "wrist": _project(local[:, wrist], view),
    }


def _follow(pelvis: np.ndarray, window: int) -> np.ndarray:
    """Return ``pelvis`` ``(f, 3)`` smoothed by a centred moving average over ``window`` frames."""
    padded = np.pad(pelvis, ((window // 2, window - 1 - window // 2), (0, 0)), "edge")
    kernel = np.ones(window) / window
    return np.stack([np.convolve(padded[:, k], kernel, "valid") for k in range(3)], -1)


def _scene(motion: Motion, skeleton: Skeleton, frames: np.ndarray) -> _Scene:
    """Return the projected scene of ``frames`` of ``motion``."""
    rotations, positions, tips = _posed_joints(motion, skeleton, frames)
    forward = rotations[:, _PELVIS, :, 2]
    heading = np.arctan2(forward[:, 0], forward[:, 2])
    mean_heading = math.atan2(np.sin(heading).mean(), np.cos(heading).mean())
    body_view = _camera(np.array(_BODY_CAMERA[0] + mean_heading), _BODY_CAMERA[1])

    # The body pane follows the root, smoothed over about a second so sway does not shake it.
    centre = _follow(positions[:, _PELVIS], max(1, round(motion.fps)))
    centre[:, 1] = positions[..., 1].min()  # the floor
    body_points = positions - centre[:, None]
    parents = np.array(PARENTS)
    body_joints = np.arange(1, NUM_BODY_JOINTS)
    hand_joints = np.arange(NUM_BODY_JOINTS, len(PARENTS))
    body_bones = np.stack((body_points[:, parents[body_joints]], body_points[:, body_joints]), -2)
    hand_bones = [np.stack((body_points[:, parents[hand_joints]], body_points[:, hand_joints]), -2)]
    for side, layout in _HANDS.items():
        distal = layout["chains"][:, 2]
        hand_bones.append(np.stack((body_points[:, distal], tips[side] - centre[:, None]), -2))

    screen_points = _project(body_points, body_view).reshape(-1, 2)
    low, high = screen_points.min(0) - 0.12, screen_points.max(0) + 0.12
    half_width, middle = max(high[0] - low[0], 1.0) / 2, (high[0] + low[0]) / 2
    return _Scene(
        times=frames / motion.fps,
        source_frames=frames,
        body_bones=_project(body_bones, body_view),
        body_hand_bones=_project(np.concatenate(hand_bones, 1), body_view),
        head=_project(body_points[:, _HEAD], body_view),
        floor=_project(_floor_lines(centre), body_view),
        body_limits=(
            middle - half_width,
            middle + half_width,
            min(low[1], -0.05),
            max(high[1], 1.0),
        ),
        hands={side: _hand_scene(side, positions, tips[side], heading) for side in _HANDS},
    )


def _floor_lines(centre: np.ndarray) -> np.ndarray:
    """Return floor grid lines ``(f, lines, 2, 3)`` fixed in the world, relative to ``centre``."""
    reach = _GRID_LINES * _GRID_STEP
    steps = np.arange(-_GRID_LINES, _GRID_LINES + 1) * _GRID_STEP
    lines = []
    for along, across in ((0, 2), (2, 0)):
        start = np.zeros((centre.shape[0], steps.size, 3))
        start[..., along] = steps - np.mod(centre[:, along], _GRID_STEP)[:, None]
        end = start.copy()
        start[..., across], end[..., across] = -reach, reach
        lines.append(np.stack((start, end), -2))
    return np.concatenate(lines, 1)


# ---------------------------------------------------------------------------------------------
# Drawing: one cell = body pane + right-hand pane + left-hand pane, its artists updated per frame.


def _clean(axes: Axes) -> None:
    axes.set_xticks([])
    axes.set_yticks([])
    axes.set_aspect("equal", adjustable="box")
    for spine in axes.spines.values():
        spine.set_color("#bbbbbb")


class _Cell:
    """The artists of one frame's three panes, redrawn by moving data, never by re-plotting."""

    def __init__(self, scene: _Scene, body: Axes, right_hand: Axes, left_hand: Axes) -> None:
        self.scene = scene
        self.panes = (body, right_hand, left_hand)
        _clean(body)
        body.set_xlim(*scene.body_limits[:2])
        body.set_ylim(*scene.body_limits[2:])
        # One collection, painted in this order: floor grid, body bones, hand bones (one draw
        # call instead of three: per-call overhead is most of an animation frame's cost).
        side_of = [_side(j) for j in range(1, NUM_BODY_JOINTS)]
        hand_sides = [_side(j) for j in range(NUM_BODY_JOINTS, len(PARENTS))] + ["left"] * 5
        hand_sides += ["right"] * 5
        floor_lines = scene.floor.shape[1]
        self.body_lines = body.add_collection(
            LineCollection(
                [],
                colors=["#e3e3e3"] * floor_lines + [_SIDE_COLOURS[s] for s in side_of + hand_sides],
                linewidths=[0.8] * floor_lines + [2.2] * len(side_of) + [0.7] * len(hand_sides),
            )
        )
        (self.head,) = body.plot([], [], "o", color=_SIDE_COLOURS["centre"], markersize=7)
        self.clock = body.text(
            0.03, 0.97, "", transform=body.transAxes, va="top", fontsize=8, color="#555555"
        )
        self.hands = {}
        for side, axes in (("right", right_hand), ("left", left_hand)):
            _clean(axes)
            axes.set_xlim(-_HAND_HALF_SPAN, _HAND_HALF_SPAN)
            axes.set_ylim(-_HAND_HALF_SPAN, _HAND_HALF_SPAN)
            axes.text(
                0.5,
                0.97,
                f"{side} hand",
                transform=axes.transAxes,
                ha="center",
                va="top",
                fontsize=8,
                color=_SIDE_COLOURS[side],
            )
            joint_colours = np.repeat(np.array(_FINGER_COLOURS), 3).tolist() + list(_FINGER_COLOURS)
            self.hands[side] = {
                "palm": axes.add_patch(
                    Polygon(
                        np.zeros((6, 2)),
                        closed=True,
                        facecolor=_PALM_COLOUR,
                        alpha=0.45,
                        edgecolor="#999999",
                        linewidth=0.6,
                    )
                ),
                # Metacarpals (5, grey) then finger bones (15, by finger), one collection.
                "bones": axes.add_collection(
                    LineCollection(
                        [],
                        colors=["#8c8c8c"] * 5 + np.repeat(_FINGER_COLOURS, 3).tolist(),
                        linewidths=[1.0] * 5 + [2.4] * 15,
                    )
                ),
                "joints": axes.scatter(np.zeros(20), np.zeros(20), s=9, c=joint_colours, zorder=3),
                "wrist": axes.plot([], [], "o", color="#333333", markersize=4, zorder=3)[0],
            }

    def moving_artists(self) -> list:
        """Return the artists ``show`` moves but the clock, in the order a full draw paints them."""
        body = [self.body_lines, self.head]
        panes = [body] + [list(artists.values()) for artists in self.hands.values()]
        # A full draw paints each pane's artists by zorder, ties in the order they were added.
        return [artist for pane in panes for artist in sorted(pane, key=lambda a: a.get_zorder())]

    def frame_data(self, frame: int) -> dict:
        """Return what ``show`` gives each moving artist for ``frame``, keyed by the artist."""
        scene = self.scene
        data = {
            self.body_lines: np.concatenate(
                (scene.floor[frame], scene.body_bones[frame], scene.body_hand_bones[frame])
            ),
            self.head: scene.head[frame][None],
        }
        for side, artists in self.hands.items():
            hand = scene.hands[side]
            data[artists["palm"]] = hand["palm"][frame]
            data[artists["bones"]] = np.concatenate(
                (hand["metacarpals"][frame], hand["fingers"][frame])
            )
            data[artists["joints"]] = hand["joints"][frame]
            data[artists["wrist"]] = hand["wrist"][frame][None]
        return data

    def clock_label(self, frame: int) -> str:
        return f"{self.scene.times[frame]:.2f} s  #{self.scene.source_frames[frame]}"

    def show(self, frame: int) -> None:
        """Move every artist to ``frame`` (an index into the scene's drawn frames)."""
        for artist, values in self.frame_data(frame).items():
            if isinstance(artist, LineCollection):
                artist.set_segments(values)
            elif isinstance(artist, Line2D):
                artist.set_data(values[:, 0], values[:, 1])
            elif isinstance(artist, Polygon):
                artist.set_xy(values)
            else:
                artist.set_offsets(values)
        self.clock.set_text(self.clock_label(frame))


def _finger_legend(figure: Figure, y: float) -> None:
    """Write the finger colour key, thumb to pinky, right-aligned at height ``y`` (figure fraction)."""
    colour_of = dict(zip(_FINGERS, _FINGER_COLOURS, strict=True))
    entries = [("fingers:", "#333333")] + [(name, colour_of[name]) for name in _LEGEND_ORDER]
    x, points_per_char = 0.995, 4.3  # at font size 7
    for name, colour in reversed(entries):
        figure.text(x, y, name, color=colour, fontsize=7, ha="right", va="bottom")
        x -= (len(name) + 1.5) * points_per_char / (72 * figure.get_figwidth())


def _default_title(motion: Motion) -> str:
    name = "" if motion.source == "<memory>" else Path(motion.source).name
    texts = motion.texts.get("hand") or []
    caption = texts[0] if texts else ""
    if len(caption) > 90:
        caption = caption[:89] + "…"
    return " — ".join(part for part in (name, caption) if part)


def _animation_figure(scene: _Scene, title: str, dpi: int) -> tuple[Figure, _Cell]:
    figure = Figure(figsize=(8.0, 3.6), dpi=dpi, facecolor="white")
    FigureCanvasAgg(figure)
    grid = GridSpec(
        1,
        3,
        figure=figure,
        width_ratios=(1.0, 0.9, 1.0),
        left=0.01,
        right=0.99,
        top=0.86,
        bottom=0.07,
        wspace=0.04,
    )
    cell = _Cell(
        scene, figure.add_subplot(grid[1]), figure.add_subplot(grid[0]), figure.add_subplot(grid[2])
    )
    if title:
        figure.suptitle(title, fontsize=9, y=0.985, va="top")
    _finger_legend(figure, 0.01)
    return figure, cell


# ---------------------------------------------------------------------------------------------
# Output.


@contextmanager
def _atomic_path(out: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``out`` (same suffix) that replaces ``out`` on success.

    The suffix is kept because the writers pick the format from it (PIL, ffmpeg); on any error the
    temporary file is removed and ``out`` is left as it was.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.stem}.{uuid.uuid4().hex[:12]}.tmp{out.suffix}")
    temporary.open("xb").close()  # claims the name; created with the usual permissions
    try:
        yield temporary
        os.replace(temporary, out)
    finally:
        temporary.unlink(missing_ok=True)


def _ffmpeg_executable() -> str:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        found = shutil.which("ffmpeg")
        if found is None:
            raise FileNotFoundError(
                "MP4 output needs an ffmpeg executable: install the video extra "
                "(pip install 'both2hands[video]') or put ffmpeg on PATH."
            ) from None
        return found


_FRAMES_PER_WORKER = 40
"""Fewest frames worth a forked worker: below this, starting it costs more than it saves."""
_MAX_WORKERS = 4


def _drawing_workers(frames: int, workers: int | None) -> int:
    """Return how many processes draw a GIF's or an MP4's ``frames`` (``workers``: the caller's
    choice).

    By default, one per CPU core this process may use, at most ``_MAX_WORKERS``, and only on
    Linux when called from the main thread: a call from another thread (a web server's request
    handler) draws in one process, since forking a server copies its sockets and its threads'
    locks. The children run nothing but the drawing (matplotlib's Agg, numpy, Pillow) and, for an
    MP4, an ffmpeg that encodes their run.
    """
    if workers is None:
        if sys.platform != "linux" or threading.current_thread() is not threading.main_thread():
            return 1
        workers = min(len(os.sched_getaffinity(0)), _MAX_WORKERS)
    elif workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}.")
    elif workers > 1 and not hasattr(os, "fork"):
        return 1
    return max(1, min(workers, frames // _FRAMES_PER_WORKER))


class _GifFrames:
    """Draws an animation's frames and quantises each onto the first frame's palette.

    The first frame is reduced to 256 colours with PIL's fast octree method and every frame is
    then mapped onto that palette (the colours are the same in every frame: the same artists,
    lines and background; re-quantising each frame would cost several times more). With more
    than one worker, the frames after the first are cut into contiguous runs: this process draws
    the first run while forked copies of it (same figure, same state) draw the others and write
    their palette indices into shared memory, so the frames are the same pixels as drawn here.
    A worker that fails is not trusted: its run is drawn here instead.
    """

    def __init__(self, animation: _Animation, count: int, workers: int) -> None:
        self.animation = animation
        self.size = animation.figure.canvas.get_width_height()
        animation.draw(0)
        self.palette = self._grab().quantize(256, method=Image.Quantize.FASTOCTREE)
        self.colours = self.palette.getpalette()
        runs = [
            range(r[0], r[-1] + 1) for r in np.array_split(np.arange(1, count), workers) if r.size
        ]
        forked: list[_ForkedRun | range] = []  # a range: a run this process draws itself
        try:
            for run in runs[1:]:
                try:
                    forked.append(_ForkedRun(self, run))
                except OSError:  # no process to be had (EAGAIN, ENOMEM): draw the run here
                    forked.append(run)
            self.images = [self.palette, *(self.draw(runs[0]) if runs else ())]
            while forked:
                worker = forked[0]
                run = worker.collect() if isinstance(worker, _ForkedRun) else self.draw(worker)
                self.images.extend(run)
                forked.pop(0)
        finally:
            for worker in forked:  # only after a failure here: nothing is left running
                if isinstance(worker, _ForkedRun):
                    worker.discard()

    def _grab(self) -> Image.Image:
        # Decoded as RGB straight from the RGBA buffer (the "RGBX" unpacker skips alpha).
        canvas = self.animation.figure.canvas
        return Image.frombytes("RGB", self.size, canvas.buffer_rgba(), "raw", "RGBX")

    def draw(self, frames: range) -> Iterator[Image.Image]:
        """Yield each of ``frames`` drawn and quantised onto the palette."""
        for frame in frames:
            self.animation.draw(frame)
            yield self._grab().quantize(palette=self.palette, dither=Image.Dither.NONE)

    def image(self, indices: bytes) -> Image.Image:
        """Return a frame from its palette indices (row-major, one byte per pixel)."""
        image = Image.frombytes("P", self.size, indices)
        image.putpalette(self.colours)
        return image


def _fork(work: Callable[[], object]) -> int:
    """Return the pid of a forked copy of this process that runs ``work`` and exits: status 0
    if it returned, 1 if it raised. The child never returns into the caller's code."""
    with warnings.catch_warnings():
        # Python 3.12+ warns about forking a process that has threads (torch's, BLAS's): the
        # child runs only the drawing and ffmpeg, which take none of their locks.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        status = 1
        try:
            work()
            status = 0
        finally:
            os._exit(status)
    return pid


class _ForkedRun:
    """A forked copy of this process that draws ``frames`` into an anonymous shared mapping."""

    def __init__(self, frames: _GifFrames, run: range) -> None:
        self.frames, self.run = frames, run
        self.step = frames.size[0] * frames.size[1]
        self.buffer = mmap.mmap(-1, max(1, self.step * len(run)))
        try:
            self.pid: int | None = _fork(self._draw)
        except OSError:
            self.buffer.close()
            raise

    def _draw(self) -> None:
        """The child's work: draw the run and write its palette indices to the mapping."""
        for k, image in enumerate(self.frames.draw(self.run)):
            self.buffer[k * self.step : (k + 1) * self.step] = image.tobytes()

    def discard(self) -> None:
        """Stop the child if it still runs, wait for it and free its mapping."""
        if self.pid is not None:
            with suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
            self.pid = None
        self.buffer.close()

    def collect(self) -> list[Image.Image]:
        """Return the run's frames, waiting for the child; drawn here if the child failed."""
        _, status = os.waitpid(self.pid, 0)
        self.pid = None
        try:
            if status != 0:
                return list(self.frames.draw(self.run))
            return [
                self.frames.image(self.buffer[k * self.step : (k + 1) * self.step])
                for k in range(len(self.run))
            ]
        finally:
            self.buffer.close()


def _save_gif(images: Sequence[Image.Image], out: Path, fps: float) -> None:
    """Write ``images`` (palette frames) as a looping GIF at ``fps``.

    GIF delays are whole centiseconds, so the delays alternate (3, 3, 4 cs at 30 fps) to keep the
    mean rate.
    """
    ticks = np.round(np.arange(len(images) + 1) * 100.0 / fps)
    delays = (10 * np.maximum(np.diff(ticks), 1)).astype(int).tolist()
    first, *rest = images
    # optimize=False: the shared palette is kept as it is (pruning it per frame is slow).
    first.save(
        out,
        format="GIF",
        save_all=True,
        append_images=rest,
        duration=delays,
        loop=0,
        optimize=False,
    )


_MP4_ENCODING = ("-c:v", "libx264", "-preset", "veryfast", "-crf", "23", "-pix_fmt", "yuv420p")


def _run_ffmpeg(command: list[str], name: Path, frames: Iterable[memoryview] = ()) -> None:
    """Run ffmpeg with ``frames`` piped to its standard input; if it fails, raise its message
    for the video ``name`` (the file the user asked for)."""
    process = subprocess.Popen(
        command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        for frame in frames:
            process.stdin.write(frame)
    except BrokenPipeError:  # ffmpeg stopped: its message says why
        pass
    except BaseException:
        process.kill()
        process.wait()
        raise
    _, errors = process.communicate()
    if process.returncode != 0:
        message = errors.decode(errors="replace").strip() or f"exit status {process.returncode}"
        raise RuntimeError(f"{name}: ffmpeg could not write the video: {message}")


def _encode_mp4(
    animation: _Animation,
    frames: range,
    out: Path,
    fps: float,
    executable: str,
    threads: int,
    name: Path,
) -> None:
    """Draw ``frames`` of ``animation`` and encode them as H.264 into ``out`` (part of ``name``)."""
    width, height = animation.figure.canvas.get_width_height()
    command = [
        executable, "-y", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{width}x{height}", "-framerate", str(fps),
        "-i", "pipe:", *_MP4_ENCODING, "-threads", str(threads), str(out),
    ]  # fmt: skip

    def drawn() -> Iterator[memoryview]:
        for frame in frames:
            animation.draw(frame)
            yield animation.figure.canvas.buffer_rgba()

    _run_ffmpeg(command, name, drawn())


def _save_mp4(
    figure: Figure, cell: _Cell, count: int, out: Path, fps: float, workers: int, name: Path
) -> None:
    """Write the animation's ``count`` frames as an H.264 MP4 at ``fps`` to ``out``, the
    temporary file of ``name``.

    With more than one worker, the frames are cut into contiguous runs: forked copies of this
    process (same figure, same state) draw and encode the runs after the first into segment files
    while this process does the first, and ffmpeg joins the segments without re-encoding. A
    worker that fails is not trusted: its run is drawn here instead.
    """
    executable = _ffmpeg_executable()
    inches = tuple(figure.get_size_inches())
    even = adjusted_figsize(*inches, figure.dpi, 2)  # H.264's 4:2:0 needs even pixel sizes
    if even != inches:
        figure.set_size_inches(*even, forward=True)
    animation = _Animation(figure, cell)
    runs = [range(r[0], r[-1] + 1) for r in np.array_split(np.arange(count), workers) if r.size]
    if len(runs) == 1:
        _encode_mp4(animation, runs[0], out, fps, executable, 0, name)
        return
    with tempfile.TemporaryDirectory(prefix="both2hands-mp4-") as folder:
        segments = [Path(folder) / f"{k}.mp4" for k in range(len(runs))]
        children: dict[int, int] = {}  # run index -> pid
        try:
            for k in range(1, len(runs)):
                work = functools.partial(
                    _encode_mp4, animation, runs[k], segments[k], fps, executable, 1, name
                )
                with suppress(OSError):  # no process to be had: this process encodes it later
                    children[k] = _fork(work)
            _encode_mp4(animation, runs[0], segments[0], fps, executable, 1, name)
            for k in range(1, len(runs)):
                ok = k in children and os.waitpid(children.pop(k), 0)[1] == 0
                if not ok:
                    _encode_mp4(animation, runs[k], segments[k], fps, executable, 1, name)
        finally:
            for pid in children.values():  # only after a failure here: nothing is left running
                with suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
        listing = Path(folder) / "segments.txt"
        listing.write_text("".join(f"file '{segment}'\n" for segment in segments))
        command = [
            executable, "-y", "-loglevel", "error", "-f", "concat", "-safe", "0",
            "-i", str(listing), "-c", "copy", str(out),
        ]  # fmt: skip
        _run_ffmpeg(command, name)


@functools.lru_cache(maxsize=8)
def _truetype(path: str, size: float) -> ImageFont.FreeTypeFont:
    """Return the font file at ``path`` loaded at ``size`` pixels, read once per process."""
    return ImageFont.truetype(path, size)


class _TextStamp:
    """Draws the text of a matplotlib ``Text`` artist with PIL, straight onto canvas pixels.

    Same font, size, colour and anchor (left, top) as the artist; matplotlib renders text through
    FreeType at several times the resolution and lays it out on every draw, which made the clock
    label cost more than all the skeleton's lines together.
    """

    def __init__(self, text: Text, figure: Figure) -> None:
        size = text.get_fontsize() * figure.dpi / 72
        self.font = _truetype(font_manager.findfont(text.get_fontproperties()), size)
        x, y = text.get_transform().transform(text.get_position())
        self.origin = (round(x), round(figure.bbox.height - y))
        self.colour = np.array(to_rgb(text.get_color())) * 255

    def draw(self, pixels: np.ndarray, label: str) -> None:
        """Blend ``label`` into ``pixels`` ``(height, width, 4)`` uint8, anti-aliased."""
        _, _, right, bottom = self.font.getbbox(label, anchor="la")
        column, row = self.origin
        right = min(right, pixels.shape[1] - column)
        bottom = min(bottom, pixels.shape[0] - row)
        if label == "" or right <= 0 or bottom <= 0:
            return
        mask = Image.new("L", (right, bottom))
        ImageDraw.Draw(mask).text((0, 0), label, fill=255, font=self.font, anchor="la")
        coverage = np.asarray(mask, dtype=np.float32)[..., None] / 255
        region = pixels[row : row + bottom, column : column + right, :3]
        region[:] = np.rint(region * (1 - coverage) + self.colour * coverage)


class _Painter:
    """Paints a cell's moving artists straight through the Agg renderer, in pixel coordinates.

    An artist's own ``draw`` spends far more in Python (a ``Path`` object per line segment,
    property look-ups, transform stacks) than Agg spends rasterising it. The painter reads each
    artist's style once; per frame it maps the frame's points through the pane's fixed data-to-pixel
    affine and hands Agg one path per colour and width (line collections), one marker call per
    colour (the head and wrist dots), one path collection (the joints' scatter) and one filled
    path (the palm).
    What changes against an artist's own draw: within a line collection, segments of one style are
    painted together, in the order each style first appears, so where bones of two colours cross
    the other one may be on top.
    """

    def __init__(self, cell: _Cell, renderer) -> None:
        self.renderer = renderer
        self.steps = [(artist, self._step(artist)) for artist in cell.moving_artists()]

    def paint(self, data: dict) -> None:
        """Paint every moving artist at ``data`` (``_Cell.frame_data`` of one frame)."""
        for artist, step in self.steps:
            step(data[artist])

    def _gc(self, artist, colour, width: float, joinstyle=None, capstyle=None):
        gc = self.renderer.new_gc()
        gc.set_clip_rectangle(artist.get_clip_box())
        gc.set_antialiased(True)
        gc.set_foreground(tuple(colour), isRGBA=True)
        gc.set_linewidth(width)
        if joinstyle:
            gc.set_joinstyle(joinstyle)
        if capstyle:
            gc.set_capstyle(capstyle)
        return gc

    @staticmethod
    def _affine(artist) -> tuple[np.ndarray, np.ndarray]:
        matrix = artist.axes.transData.get_affine().get_matrix()
        return matrix[:2, :2].T.copy(), matrix[:2, 2].copy()

    def _step(self, artist):
        if isinstance(artist, LineCollection):
            return self._lines_step(artist)
        if isinstance(artist, Line2D):
            return self._line_markers_step(artist)
        if isinstance(artist, Polygon):
            return self._patch_step(artist)
        return self._scatter_step(artist)

    def _lines_step(self, collection: LineCollection):
        linear, shift = self._affine(collection)
        colours = collection.get_colors()
        widths = np.broadcast_to(collection.get_linewidths(), (len(colours),))
        groups: dict[tuple, list[int]] = {}
        for index, (colour, width) in enumerate(zip(colours, widths, strict=True)):
            groups.setdefault((tuple(colour), float(width)), []).append(index)
        plans = []
        for (colour, width), members in groups.items():
            codes = np.tile([MplPath.MOVETO, MplPath.LINETO], len(members)).astype(np.uint8)
            gc = self._gc(
                collection, colour, width, collection.get_joinstyle(), collection.get_capstyle()
            )
            plans.append((np.array(members), codes, gc))
        identity = IdentityTransform()

        def step(segments: np.ndarray) -> None:
            pixels = segments @ linear + shift
            for members, codes, gc in plans:
                path = MplPath(pixels[members].reshape(-1, 2), codes)
                self.renderer.draw_path(gc, path, identity)

        return step

    def _markers_step(self, artist, marker_path, marker_transform, faces, edges, width, style):
        linear, shift = self._affine(artist)
        groups: dict[tuple, list[int]] = {}
        for index, (face, edge) in enumerate(zip(faces, edges, strict=True)):
            groups.setdefault((tuple(face), tuple(edge)), []).append(index)
        plans = []
        for (face, edge), members in groups.items():
            gc = self._gc(artist, edge, width, *style)
            plans.append((np.array(members), face, gc))
        identity = IdentityTransform()

        def step(points: np.ndarray) -> None:
            pixels = points @ linear + shift
            for members, face, gc in plans:
                self.renderer.draw_markers(
                    gc, marker_path, marker_transform, MplPath(pixels[members]), identity, face
                )

        return step

    def _scatter_step(self, collection):
        # One draw_path_collection call, as the collection's own draw makes for varied colours
        # (draw_markers would snap each marker to the pixel grid).
        linear, shift = self._affine(collection)
        # Marker sizes are points; the collection turns them into pixels when it draws, which an
        # animated artist has not done yet.
        collection.set_sizes(collection.get_sizes(), collection.get_figure(root=True).dpi)
        gc = self._gc(
            collection, (0, 0, 0, 1), 1.0, collection.get_joinstyle(), collection.get_capstyle()
        )
        style = (
            IdentityTransform(),
            collection.get_paths(),
            collection.get_transforms(),
        )
        colours = (
            collection.get_facecolor(),
            collection.get_edgecolor(),
            collection.get_linewidths(),
            collection.get_linestyle(),
            [True],
            [None],
        )
        identity = IdentityTransform()

        def step(points: np.ndarray) -> None:
            self.renderer.draw_path_collection(
                gc, *style, points @ linear + shift, identity, *colours, "screen"
            )

        return step

    def _line_markers_step(self, line: Line2D):
        marker = MarkerStyle(line.get_marker())
        size = self.renderer.points_to_pixels(line.get_markersize())
        face = to_rgba(line.get_markerfacecolor(), line.get_alpha())
        edge = to_rgba(line.get_markeredgecolor(), line.get_alpha())
        return self._markers_step(
            line,
            marker.get_path(),
            (marker.get_transform() + Affine2D().scale(size)).frozen(),
            [face],
            [edge],
            line.get_markeredgewidth(),
            (marker.get_joinstyle(), marker.get_capstyle()),
        )

    def _patch_step(self, patch: Polygon):
        # The graphics context set as Patch.draw sets it (alpha forced before the edge colour).
        linear, shift = self._affine(patch)
        gc = self.renderer.new_gc()
        gc.set_linewidth(patch.get_linewidth())
        gc.set_capstyle(patch.get_capstyle())
        gc.set_joinstyle(patch.get_joinstyle())
        gc.set_antialiased(patch.get_antialiased())
        gc.set_clip_rectangle(patch.get_clip_box())
        gc.set_alpha(patch.get_alpha())
        gc.set_foreground(patch.get_edgecolor(), isRGBA=True)
        face = patch.get_facecolor()
        identity = IdentityTransform()

        def step(points: np.ndarray) -> None:
            pixels = points @ linear + shift
            vertices = np.concatenate((pixels, pixels[:1]))
            codes = np.full(len(vertices), MplPath.LINETO, dtype=np.uint8)
            codes[0], codes[-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
            self.renderer.draw_path(gc, MplPath(vertices, codes), identity, face)

        return step


class _Animation:
    """Draws an animation's frames on ``figure``'s canvas, one at a time.

    The still parts are drawn once; each frame restores them and paints only the moving parts on
    top (``_Painter``), which matches a full draw except where a moving line crosses a pane's
    border (the border is painted under it instead of over it) or bones of two colours cross;
    the clock label is stamped with PIL.
    """

    def __init__(self, figure: Figure, cell: _Cell) -> None:
        for artist in (*cell.moving_artists(), cell.clock):
            artist.set_animated(True)
        self.figure, self.cell = figure, cell
        canvas = figure.canvas
        canvas.draw()
        self.background = canvas.copy_from_bbox(figure.bbox)
        self.clock = _TextStamp(cell.clock, figure)
        self.pixels = np.asarray(canvas.buffer_rgba())
        self.painter = _Painter(cell, canvas.get_renderer())

    def draw(self, frame: int) -> None:
        """Draw ``frame`` (an index into the scene's drawn frames) on the canvas."""
        self.figure.canvas.restore_region(self.background)
        self.painter.paint(self.cell.frame_data(frame))
        self.clock.draw(self.pixels, self.cell.clock_label(frame))


def _check_suffix(out: Path, allowed: Sequence[str]) -> str:
    suffix = out.suffix.lower()
    if suffix not in allowed:
        raise ValueError(
            f"{out}: unknown output format {out.suffix or '(no suffix)'!r}; "
            f"expected one of {', '.join(allowed)}."
        )
    return suffix


def _check_motion(motion: Motion) -> None:
    if motion.num_frames < 1:
        raise ValueError(f"{motion.source}: the motion has no frames to render.")


def render_motion(
    motion: Motion,
    out: str | Path,
    fps: float | None = None,
    max_frames: int | None = None,
    skeleton: Skeleton | None = None,
    title: str | None = None,
    *,
    dpi: int | None = None,
    workers: int | None = None,
) -> Path:
    """Return the path of a preview of ``motion`` written to ``out`` (format by its suffix).

    Args:
        motion: the motion to draw (any length of at least one frame).
        out: ``.gif`` or ``.mp4`` for an animation, ``.png`` for a strip of 6 evenly spaced
            frames. Missing folders are created; the file appears only once fully written.
        fps: playback rate of an animation, default the motion's. Above 30 fps every k-th frame
            is drawn and played at ``fps / k``, so the speed stays right and GIF delays playable.
        max_frames: use only the first ``max_frames`` frames of the motion.
        skeleton: bone lengths for forward kinematics, default ``Skeleton.default()``.
        title: figure title, default the motion's source name and first hand description.
        dpi: resolution, default 80 for animations and 100 for strips.
        workers: processes that draw an animation's frames (forked copies of this one). A GIF is
            the same file whatever the number; an MP4 is encoded in one segment per worker,
            joined without re-encoding (the same frames, each segment starting on a key frame).
            Default: one per CPU core, at most 4, on Linux when called from the main thread;
            otherwise 1.

    Raises:
        ValueError: unknown suffix, bad ``fps`` or ``max_frames``, an empty or non-finite motion.
        FileNotFoundError: ``.mp4`` asked for and no ffmpeg executable found.
    """
    out = Path(out)
    suffix = _check_suffix(out, SUFFIXES)
    _check_motion(motion)
    if max_frames is not None:
        if max_frames < 1:
            raise ValueError(f"max_frames must be at least 1, got {max_frames}.")
        motion = motion.slice(0, max_frames)
    if title is None:
        title = _default_title(motion)
    if suffix == ".png":
        return render_strip([motion], out, titles=[title], skeleton=skeleton, dpi=dpi)

    playback = motion.fps if fps is None else float(fps)
    if not (math.isfinite(playback) and playback > 0):
        raise ValueError(f"fps must be a positive number, got {fps}.")
    stride = max(1, math.ceil(playback / _MAX_PLAYBACK_FPS - 1e-9))
    frames = np.arange(0, motion.num_frames, stride)
    scene = _scene(motion, skeleton or Skeleton.default(), frames)
    figure, cell = _animation_figure(scene, title, dpi or _ANIMATION_DPI)
    if suffix == ".gif":
        count = frames.size
        images = _GifFrames(
            _Animation(figure, cell), count, _drawing_workers(count, workers)
        ).images
        with _atomic_path(out) as temporary:
            _save_gif(images, temporary, playback / stride)
        return out
    with _atomic_path(out) as temporary:
        workers = _drawing_workers(frames.size, workers)
        _save_mp4(figure, cell, frames.size, temporary, playback / stride, workers, out)
    return out


def render_strip(
    motions: Sequence[Motion],
    out: str | Path,
    titles: Sequence[str] | None = None,
    num_frames: int = _STRIP_FRAMES,
    skeleton: Skeleton | None = None,
    *,
    dpi: int | None = None,
) -> Path:
    """Return the path of a PNG with one row per motion of ``num_frames`` evenly spaced frames.

    Each frame shows the body and both hands (right hand left, as seen from the front). ``titles``
    (one per motion) head the rows; a motion shorter than ``num_frames`` shows every frame.
    """
    out = Path(out)
    _check_suffix(out, (".png",))
    if not motions:
        raise ValueError("render_strip needs at least one motion.")
    if titles is not None and len(titles) != len(motions):
        raise ValueError(f"got {len(titles)} titles for {len(motions)} motions.")
    if num_frames < 1:
        raise ValueError(f"num_frames must be at least 1, got {num_frames}.")
    for motion in motions:
        _check_motion(motion)
    skeleton = skeleton or Skeleton.default()
    columns = min(num_frames, max(m.num_frames for m in motions))
    figure, outer = _strip_layout(len(motions), columns, dpi or _STRIP_DPI)
    cells, specs = [], []
    for row, motion in enumerate(motions):
        frames = np.unique(np.linspace(0, motion.num_frames - 1, columns).round().astype(int))
        specs.append([_strip_cell_specs(outer, row, column) for column in range(frames.size)])
        # One cell per row: its panes move from column to column (_paint_strip).
        panes = [figure.add_subplot(spec) for spec in specs[row][0]]
        cells.append(_Cell(_scene(motion, skeleton, frames), *panes))
        if titles is not None and titles[row]:
            top = outer[row, 0].get_position(figure).y1
            header = _STRIP_HEADER / figure.get_figheight()
            figure.text(0.005, top + 0.1 * header, titles[row], fontsize=9, va="bottom")
    _finger_legend(figure, 0.15 * _STRIP_FOOTER / figure.get_figheight())
    pixels = _paint_strip(figure, cells, specs)
    with _atomic_path(out) as temporary:
        Image.fromarray(pixels[..., :3]).save(temporary, format="png")
    return out


_STRIP_CELL = (3.0, 4.0)  # inches per frame: width, height
_STRIP_HEADER, _STRIP_FOOTER = 0.35, 0.25  # inches above each row (its title), below the strip


def _strip_layout(rows: int, columns: int, dpi: float) -> tuple[Figure, GridSpec]:
    """Return a strip's figure and its ``rows`` × ``columns`` grid of cells."""
    cell_width, cell_height = _STRIP_CELL
    height = rows * (cell_height + _STRIP_HEADER) + _STRIP_FOOTER
    figure = Figure(figsize=(columns * cell_width, height), dpi=dpi, facecolor="white")
    FigureCanvasAgg(figure)
    outer = GridSpec(
        rows,
        columns,
        figure=figure,
        left=0.005,
        right=0.995,
        top=1 - _STRIP_HEADER / height,
        bottom=_STRIP_FOOTER / height,
        hspace=_STRIP_HEADER / cell_height,
        wspace=0.03,
    )
    return figure, outer


def _strip_cell_specs(outer: GridSpec, row: int, column: int) -> tuple[SubplotSpec, ...]:
    """Return where the body, right-hand and left-hand panes of one strip cell go."""
    inner = outer[row, column].subgridspec(2, 2, height_ratios=(1.6, 1.0), hspace=0.03, wspace=0.03)
    return inner[0, :], inner[1, 0], inner[1, 1]


def _paint_strip(
    figure: Figure, cells: Sequence[_Cell], specs: Sequence[Sequence[tuple[SubplotSpec, ...]]]
) -> np.ndarray:
    """Return the strip's pixels ``(height, width, 4)``: each row's frames painted in its cells.

    The figure is drawn once without the moving artists, each row's panes in its first column.
    Then the panes move from column to column (``specs[row][column]``): each column draws only
    the panes' still parts and paints the frame's moving parts on top (``_Painter``, the clock
    stamped, as in an animation). Creating panes for every frame was most of a strip's time;
    what differs from drawing every cell in full is what differs in an animation's frames
    (``_Animation``).
    """
    for cell in cells:
        for artist in (*cell.moving_artists(), cell.clock):
            artist.set_animated(True)
    canvas = figure.canvas
    canvas.draw()
    renderer = canvas.get_renderer()
    pixels = np.asarray(canvas.buffer_rgba())
    for cell, row_specs in zip(cells, specs, strict=True):
        for column, cell_specs in enumerate(row_specs):
            if column:
                for pane, spec in zip(cell.panes, cell_specs, strict=True):
                    pane.set_position(spec.get_position(figure))
                    pane.draw(renderer)
            _Painter(cell, renderer).paint(cell.frame_data(column))
            _TextStamp(cell.clock, figure).draw(pixels, cell.clock_label(column))
    return pixels
