"""AMASS SMPL+H ``.npz`` files: read into a ``Motion`` and write back with every other key kept.

Layout: ``poses (frames, 156)`` axis-angle (root 0:3, body 3:66, left hand 66:111, right hand
111:156), ``trans (frames, 3)`` in metres, ``betas (n,)``, ``gender`` (str or bytes, possibly a 0-d
array) and the frame rate as ``mocap_framerate`` or ``mocap_frame_rate``. All other keys (``dmpls``,
``marker_data``, ``marker_labels``, ...) go to ``Motion.extras`` unchanged and are written back on
save. Files are read with ``allow_pickle=False``: a pickled object in an archive is refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from both2hands.files import atomic_write
from both2hands.motion.errors import MotionFormatError, checked_array
from both2hands.motion.limits import check_frame_rate, check_length, describe
from both2hands.motion.motion import POSES_DIM, Motion, with_up_axis
from both2hands.motion.npz import read_npz, write_npz

__all__ = ["FRAME_RATE_KEYS", "load_amass", "read_frame_rate", "read_gender", "save_amass"]

FRAME_RATE_KEYS = ("mocap_framerate", "mocap_frame_rate")
_GENDERS = ("male", "female", "neutral")
_CORE_KEYS = frozenset(("poses", "trans", "betas", "gender", *FRAME_RATE_KEYS))


AMASS_UP_AXIS = "z"
"""AMASS files are Z-up by convention (this project's own example files are Y-up)."""


def load_amass(path: str | Path, up_axis: str = "auto") -> Motion:
    """Return the motion stored in the AMASS SMPL+H ``.npz`` file at ``path``.

    ``up_axis``: ``"auto"`` (default) reads it from the body itself (``Motion.detect_up_axis``),
    ``"y"`` or ``"z"`` sets it. A detected axis that is not AMASS's convention (Z-up) is kept,
    with a warning naming the file.

    Raises:
        MotionFormatError: naming the file and the key, for a file that is not an ``.npz``
            archive, a missing or misshaped ``poses``/``trans``, zero frames, NaN/Inf, a missing or
            non-positive frame rate, or an unknown gender (``MotionFileNotFoundError`` if missing).
    """
    path = Path(path)
    arrays = read_npz(path, "an AMASS SMPL+H .npz", frame_keys=("poses", "trans"))
    source = str(path)
    for key in ("poses", "trans"):
        if key not in arrays:
            raise MotionFormatError(
                f"{source}: missing key '{key}'; an AMASS SMPL+H file needs 'poses' "
                f"(frames, {POSES_DIM}) and 'trans' (frames, 3), found {sorted(arrays)}."
            )
    poses = checked_array(source, "poses", arrays["poses"], (None, POSES_DIM))
    trans = checked_array(source, "trans", arrays["trans"], (None, 3), frames=len(poses))
    fps = read_frame_rate(source, arrays)
    check_length(source, len(poses), fps)
    betas = arrays.get("betas")
    motion = Motion.from_poses(
        poses,
        trans,
        fps=fps,
        betas=None if betas is None else checked_array(source, "betas", betas, (betas.size,)),
        gender=read_gender(source, arrays.get("gender")),
        extras={key: value for key, value in arrays.items() if key not in _CORE_KEYS},
        source=source,
    )
    return with_up_axis(motion, up_axis, AMASS_UP_AXIS)


def save_amass(path: str | Path, motion: Motion) -> None:
    """Write ``motion`` to ``path`` as an AMASS SMPL+H ``.npz``, atomically.

    Writes ``poses (frames, 156)``, ``trans (frames, 3)`` and ``mocap_framerate`` as float64, plus
    ``betas`` and ``gender`` when known and every array of ``motion.extras`` unchanged. The archive
    is written to a temporary file beside ``path`` and renamed over it, so a failure leaves
    ``path`` as it was.
    """
    arrays = {"poses": motion.poses, "trans": motion.root_translation}
    arrays["mocap_framerate"] = np.array(motion.fps, dtype=np.float64)
    if motion.betas is not None:
        arrays["betas"] = np.asarray(motion.betas, dtype=np.float64)
    if motion.gender is not None:
        arrays["gender"] = np.array(motion.gender)
    clashes = sorted(_CORE_KEYS & motion.extras.keys())
    if clashes:
        raise ValueError(
            f"{motion.source}: extras {clashes} clash with AMASS keys written from fields."
        )
    with atomic_write(Path(path)) as file:
        write_npz(file, {**arrays, **motion.extras})


def read_frame_rate(source: str, arrays: dict[str, np.ndarray]) -> float:
    """Return the frame rate from the first frame-rate key present, checked to be in range."""
    key = next((key for key in FRAME_RATE_KEYS if key in arrays), None)
    if key is None:
        raise MotionFormatError(
            f"{source}: no frame rate; looked for keys {', '.join(map(repr, FRAME_RATE_KEYS))}."
        )
    value = np.asarray(arrays[key])
    fps = float(value.reshape(-1)[0]) if value.size == 1 and value.dtype.kind in "fiu" else np.nan
    if not (np.isfinite(fps) and fps > 0):
        raise MotionFormatError(
            f"{source}: key '{key}' is {describe(value)}, expected a positive number of frames "
            "per second."
        )
    check_frame_rate(source, fps, f"key '{key}'")
    return fps


def read_gender(source: str, value: np.ndarray | None) -> str | None:
    """Return ``value`` (str, bytes, or a one-element array of either) as a lower-case gender."""
    if value is None:
        return None
    item = np.asarray(value).reshape(-1)[0] if np.size(value) == 1 else value
    if isinstance(item, bytes):
        item = item.decode("utf-8", errors="replace")
    gender = item.strip().lower() if isinstance(item, str) else None
    if gender not in _GENDERS:
        raise MotionFormatError(
            f"{source}: key 'gender' is {describe(value)}, expected one of {', '.join(_GENDERS)}."
        )
    return gender
