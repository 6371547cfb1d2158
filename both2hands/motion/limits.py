"""The largest motion inputs the readers accept, checked before any large allocation.

A file is refused, naming it and what was expected, when it is bigger than its format's byte limit,
when its frame rate lies outside [``MIN_FPS``, ``MAX_FPS``], or when it holds more than
``MAX_FILE_FRAMES`` frames or lasts longer than ``MAX_SECONDS``. At the model's 30 fps the longest
accepted motion is 18,000 frames, the same bound as ``--frames`` (``both2hands.cli.limits``).
The limits are listed in docs/data-formats.md ("Limits").
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from both2hands.motion.errors import MotionFormatError

__all__ = [
    "MAX_BVH_BYTES",
    "MAX_BVH_DEPTH",
    "MAX_BVH_JOINTS",
    "MAX_FILE_FRAMES",
    "MAX_FPS",
    "MAX_NPZ_BYTES",
    "MAX_NPZ_MEMBERS",
    "MAX_PICKLE_BYTES",
    "MAX_SECONDS",
    "MIN_FPS",
    "check_file_size",
    "check_frame_rate",
    "check_length",
    "describe",
]

MIN_FPS = 1.0
"""The lowest frame rate a motion file may have (frames per second)."""

MAX_FPS = 1000.0
"""The highest frame rate a motion file may have (the model configs' own upper bound)."""

MAX_SECONDS = 600.0
"""The longest motion, in seconds: ten minutes, 18,000 frames at the model's 30 fps."""

MAX_FILE_FRAMES = 72_000
"""The most frames a motion file may hold: ten minutes at 120 fps, the usual AMASS rate."""

MAX_NPZ_BYTES = 512 * 2**20
"""The most bytes the arrays read from one ``.npz`` may take once uncompressed."""

MAX_NPZ_MEMBERS = 1000
"""The most arrays one ``.npz`` may hold."""

MAX_PICKLE_BYTES = 2 * 2**30
"""The largest BOTH57M pickle (a whole dataset split)."""

MAX_BVH_BYTES = 256 * 2**20
"""The largest BVH file."""

MAX_BVH_JOINTS = 1000
"""The most joints a BVH hierarchy may have."""

MAX_BVH_DEPTH = 100
"""The deepest a BVH hierarchy may nest its joints."""

_DESCRIBED_CHARS = 60


def describe(value: object) -> str:
    """Return a short description of an untrusted ``value`` for an error message.

    Numbers and strings are shown (strings cut to a few dozen characters); anything else is named
    by its type and length, so a value nested ever so deep or sharing references a billion times
    over never has its ``repr`` built.
    """
    if isinstance(value, np.generic) and not isinstance(value, np.str_ | np.bytes_):
        value = value.item() if value.dtype.kind in "biuf" else value
    if isinstance(value, int) and value.bit_length() > 64:
        return f"an integer of {value.bit_length()} bits"  # str() of a huge int is refused
    if isinstance(value, bool | int | float):
        return repr(value)
    if isinstance(value, str | bytes):
        shown = repr(value[:_DESCRIBED_CHARS])
        return shown if len(value) <= _DESCRIBED_CHARS else f"{shown[:-1]}...' ({len(value)} long)"
    if isinstance(value, np.ndarray) and value.size <= 6 and value.dtype.kind in "biuf":
        return repr(value)
    if isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "US":
        return f"array({describe(value.reshape(-1)[0])})"
    kind = type(value).__name__
    shape = getattr(value, "shape", None)
    if isinstance(shape, tuple) and all(isinstance(n, int) for n in shape):
        return f"a {kind} of shape {shape}"
    try:
        return f"a {kind} of length {len(value)}"  # type: ignore[arg-type]
    except Exception:  # an untrusted object's __len__ may fail in any way
        return f"a {kind}"


def check_file_size(path: Path, limit: int, what: str) -> None:
    """Raise ``MotionFormatError`` when the file at ``path`` is larger than ``limit`` bytes."""
    size = os.stat(path).st_size
    if size > limit:
        raise MotionFormatError(
            f"{path}: the file is {size} bytes; {what} may be at most {limit} bytes "
            f"({limit / 2**20:g} MiB)."
        )


def check_frame_rate(source: str, fps: float, key: str = "frame rate") -> None:
    """Raise ``MotionFormatError`` unless ``fps`` lies in [``MIN_FPS``, ``MAX_FPS``]."""
    if not (math.isfinite(fps) and MIN_FPS <= fps <= MAX_FPS):
        raise MotionFormatError(
            f"{source}: {key} is {fps:g} frames per second, expected {MIN_FPS:g} to {MAX_FPS:g}."
        )


def check_length(source: str, num_frames: int, fps: float) -> None:
    """Raise ``MotionFormatError`` for more than ``MAX_FILE_FRAMES`` frames or ``MAX_SECONDS``."""
    if num_frames > MAX_FILE_FRAMES:
        raise MotionFormatError(
            f"{source}: holds {num_frames} frames, at most {MAX_FILE_FRAMES} are accepted; "
            "cut it into shorter clips."
        )
    seconds = num_frames / fps
    if seconds > MAX_SECONDS:
        raise MotionFormatError(
            f"{source}: lasts {seconds:.6g} s ({num_frames} frames at {fps:g} fps), at most "
            f"{MAX_SECONDS:g} s are accepted; cut it into shorter clips."
        )
