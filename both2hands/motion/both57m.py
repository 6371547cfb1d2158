"""BOTH57M ``.p`` files, read safely: a pickled list of clip dicts, loaded with an allow-list.

The official BOTH2Hands code stores the dataset with ``joblib.dump`` as a list of dicts, one per
clip, at 30 fps::

    trans (T, 3), root_orient (T, 3), body_pose (T, 21, 3), hand_pose (T, 30, 3)  # axis-angle
    seq_len (int, = T), data_path (str), body_cond (9 str), hand_cond (3 str)

``hand_pose`` holds the left hand's 15 joints, then the right hand's. A pickle can run any code
while it loads, so it is read by ``_AllowListUnpickler``: joblib's ``NumpyUnpickler`` (which reads
the raw array bytes joblib writes after each ``NumpyArrayWrapper``) with ``find_class`` limited to
the numpy and joblib names that arrays need. Any other global (``os.system``, ``builtins.eval``, a
user class) stops the load before it is called. Plain ``pickle.dump`` files of the same list load
the same way.
"""

from __future__ import annotations

import math
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from joblib.numpy_pickle import NumpyArrayWrapper, NumpyUnpickler

from both2hands.motion.errors import (
    MotionFileNotFoundError,
    MotionFormatError,
    checked_array,
    one_line,
)
from both2hands.motion.limits import MAX_PICKLE_BYTES, check_file_size, check_length, describe
from both2hands.motion.motion import Motion

__all__ = ["ALLOWED_PICKLE_GLOBALS", "BOTH57M_FPS", "load_both57m"]

BOTH57M_FPS = 30.0

# What an ndarray, a dtype or a numpy scalar needs (numpy 1.x and 2.x module names; ``_frombuffer``
# for protocol 5), joblib's array placeholder, and ``_codecs.encode`` (protocol 2 stores bytes so).
ALLOWED_PICKLE_GLOBALS = frozenset(
    {
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.numeric", "_frombuffer"),
        ("joblib.numpy_pickle", "NumpyArrayWrapper"),
        ("_codecs", "encode"),
    }
)

_ROTATION_SHAPES = {"root_orient": (3,), "body_pose": (21, 3), "hand_pose": (30, 3)}
_TEXT_KEYS = {"hand": "hand_cond", "body": "body_cond"}
_MAX_SENTENCES = 100
_MAX_DATA_PATH = 4096


class _AllowListUnpickler(NumpyUnpickler):
    """joblib's unpickler, refusing every global outside ``ALLOWED_PICKLE_GLOBALS``."""

    dispatch = NumpyUnpickler.dispatch.copy()

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_PICKLE_GLOBALS:
            named = " ".join(f"{module}.{name}".split())[:80]
            raise MotionFormatError(
                f"{self.filename}: refused to load pickled global '{named}'; a BOTH57M "
                "file may only hold lists, dicts, strings, numbers and numpy arrays."
            )
        return super().find_class(module, name)

    def load_build(self) -> None:
        """Check a joblib array's claimed size against the bytes left in the file, then read it."""
        if len(self.stack) >= 2 and isinstance(self.stack[-2], NumpyArrayWrapper):
            self._check_array_size(self.stack[-1])
        NumpyUnpickler.load_build(self)

    dispatch[pickle.BUILD[0]] = load_build

    def _check_array_size(self, state: object) -> None:
        shape = state.get("shape") if isinstance(state, dict) else None
        dtype = state.get("dtype") if isinstance(state, dict) else None
        if not (
            isinstance(shape, tuple)
            and all(isinstance(n, int) and n >= 0 for n in shape)
            and isinstance(dtype, np.dtype)
        ):
            raise MotionFormatError(
                f"{self.filename}: a pickled array has no valid shape and dtype."
            )
        if dtype.hasobject:
            return  # read by a nested unpickler with this allow-list, from the file's own bytes
        claimed = math.prod(shape) * dtype.itemsize
        left = os.fstat(self.file_handle.fileno()).st_size - self.file_handle.tell()
        if claimed > left:
            raise MotionFormatError(
                f"{self.filename}: a pickled array claims shape {shape[:8]} ({claimed} bytes) but "
                f"only {left} bytes follow; the file is corrupt or truncated."
            )


def load_both57m(path: str | Path) -> list[Motion]:
    """Return the clips of the BOTH57M pickle at ``path``, in file order, at 30 fps.

    Each clip's ``texts`` are ``{"hand": hand_cond, "body": body_cond}`` (a kind whose key is
    absent is left out), its ``source`` is ``"{path}#{index}"`` and ``extras["data_path"]`` keeps
    the original ``data_path`` string.

    Raises:
        MotionFormatError: naming the file (and clip and key) for a file that is not a pickle, a
            pickle that needs a refused class, or a clip with missing or misshaped arrays, NaN/Inf
            or zero frames (``MotionFileNotFoundError`` if missing).
    """
    path = Path(path)
    clips = _unpickle(path)
    if not isinstance(clips, list) or not clips:
        found = "an empty list" if isinstance(clips, list) else type(clips).__name__
        raise MotionFormatError(f"{path}: expected a non-empty list of clip dicts, found {found}.")
    return [_clip_motion(f"{path}#{index}", clip) for index, clip in enumerate(clips)]


def _unpickle(path: Path) -> object:
    """Return the object pickled in ``path``, loaded with the allow-list unpickler."""
    if not path.is_file():
        raise MotionFileNotFoundError(f"{path}: no such file (expected a BOTH57M .p pickle).")
    check_file_size(path, MAX_PICKLE_BYTES, "a BOTH57M pickle")
    with open(path, "rb") as file:
        try:
            return _AllowListUnpickler(str(path), file, ensure_native_byte_order=True).load()
        except MotionFormatError:
            raise
        except Exception as error:  # a corrupt pickle can fail in many ways; report them as one
            raise MotionFormatError(f"{path}: not a readable pickle ({one_line(error)}).") from None


def _clip_motion(source: str, clip: object) -> Motion:
    """Return one clip dict as a ``Motion``, every array checked against its expected shape."""
    if not isinstance(clip, dict):
        raise MotionFormatError(f"{source}: expected a dict per clip, found {type(clip).__name__}.")
    for key in ("trans", *_ROTATION_SHAPES):
        if key not in clip:
            found = sorted(str(k)[:40] for k in clip if isinstance(k, str))[:12]
            raise MotionFormatError(
                f"{source}: missing key '{key}'; a BOTH57M clip needs 'trans', "
                f"{', '.join(map(repr, _ROTATION_SHAPES))}; found {found}."
            )
        if not isinstance(clip[key], np.ndarray):
            raise MotionFormatError(
                f"{source}: key '{key}' is {describe(clip[key])}, expected a numpy array."
            )
    trans = checked_array(source, "trans", clip["trans"], (None, 3))
    frames = trans.shape[0]
    check_length(source, frames, BOTH57M_FPS)
    rotations = {
        key: checked_array(source, key, clip[key], (None, *shape), frames=frames)
        for key, shape in _ROTATION_SHAPES.items()
    }
    _check_seq_len(source, clip.get("seq_len", frames), frames)
    extras = (
        {"data_path": np.array(_data_path(source, clip["data_path"]))}
        if "data_path" in clip
        else {}
    )
    return Motion(
        root_translation=trans,
        **rotations,
        fps=BOTH57M_FPS,
        texts={
            kind: _sentences(source, clip[key], key)
            for kind, key in _TEXT_KEYS.items()
            if key in clip
        },
        extras=extras,
        source=source,
    )


def _check_seq_len(source: str, seq_len: object, frames: int) -> None:
    """Raise unless the clip's ``seq_len`` equals its number of frames."""
    if not (isinstance(seq_len, (int, np.integer)) and int(seq_len) == frames):
        raise MotionFormatError(
            f"{source}: key 'seq_len' is {describe(seq_len)}, expected {frames} (the length of "
            "'trans')."
        )


def _data_path(source: str, value: object) -> str:
    """Return a clip's ``data_path``, checked to be a string of reasonable length."""
    if not isinstance(value, str) or len(value) > _MAX_DATA_PATH:
        raise MotionFormatError(
            f"{source}: key 'data_path' is {describe(value)}, expected a string of at most "
            f"{_MAX_DATA_PATH} characters."
        )
    return str(value)


def _sentences(source: str, texts: object, key: str) -> list[str]:
    """Return a clip's ``key`` texts (a str, or a list, tuple or 1-D array of str) as a list."""
    if isinstance(texts, np.ndarray) and texts.ndim <= 1 and texts.dtype.kind in "UO":
        texts = texts.reshape(-1).tolist()
    elif isinstance(texts, str):
        texts = [texts]
    if not isinstance(texts, list | tuple) or len(texts) > _MAX_SENTENCES:
        raise MotionFormatError(
            f"{source}: key '{key}' is {describe(texts)}, expected a list of at most "
            f"{_MAX_SENTENCES} strings."
        )
    wrong = next((text for text in texts if not isinstance(text, str)), None)
    if wrong is not None:
        raise MotionFormatError(
            f"{source}: key '{key}' must hold strings, found {describe(wrong)}."
        )
    return [str(text) for text in texts]
