"""The exceptions raised by the motion file readers and writers.

Every message starts with the file it is about and says which key (or line, or class) was wrong and
what was expected, so a user can fix the input without reading a traceback.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MotionFileNotFoundError", "MotionFormatError", "checked_array", "one_line"]


class MotionFormatError(ValueError):
    """A motion file or spec that cannot be read as the format it claims to be."""


class MotionFileNotFoundError(MotionFormatError, FileNotFoundError):
    """A motion file that does not exist; also a ``FileNotFoundError`` for callers expecting one."""


def one_line(error: BaseException, limit: int = 200) -> str:
    """Return ``error`` as one line of at most ``limit`` characters: its type and message."""
    message = " ".join(str(error).split())
    message = message if len(message) <= limit else message[: limit - 3] + "..."
    return f"{type(error).__name__}: {message}" if message else type(error).__name__


def checked_array(
    source: str, key: str, value: object, shape: tuple[int | None, ...], frames: int | None = None
) -> np.ndarray:
    """Return ``value`` as a finite float64 array of ``shape``, or raise ``MotionFormatError``.

    A leading ``None`` in ``shape`` is the frame axis: ``frames`` long if given, else any length of
    at least one. The message names ``source`` (the file) and ``key`` and says what was expected.
    """
    array = np.asarray(value)
    per_frame = bool(shape) and shape[0] is None
    if per_frame and frames is not None:
        shape = (frames, *shape[1:])
    expected = "(" + ", ".join("frames" if n is None else str(n) for n in shape) + ")"
    if array.dtype.kind not in "fiu":
        raise MotionFormatError(
            f"{source}: key '{key}' has dtype {array.dtype}, expected real numbers {expected}."
        )
    matches = array.ndim == len(shape) and all(
        n is None or n == size for n, size in zip(shape, array.shape, strict=True)
    )
    if not matches:
        raise MotionFormatError(
            f"{source}: key '{key}' has shape {array.shape}, expected {expected}."
        )
    if per_frame and array.shape[0] == 0:
        raise MotionFormatError(f"{source}: key '{key}' has 0 frames, expected at least 1.")
    finite = np.isfinite(array)
    if not finite.all():
        first = [int(i) for i in np.argwhere(~finite)[0]]
        where = f"at frame {first[0]}" if per_frame else f"at index {', '.join(map(str, first))}"
        raise MotionFormatError(f"{source}: key '{key}' contains NaN or Inf ({where}).")
    return array.astype(np.float64)
