"""Open any supported motion source from one spec string (``atomic_write`` is re-exported from
``both2hands.files``).

Spec syntax (``load_motion``):

- ``seq.npz``: an AMASS SMPL+H file (one clip).
- ``data.p#3`` or ``data.pkl#3``: clip 3 (0-based) of a BOTH57M pickle; ``#INDEX`` may be left
  out only when the file holds a single clip.
- ``folder#3``: clip 3 of a synthetic dataset folder.

A path whose own name contains ``#`` still works: the whole spec is tried as a path first.
"""

from __future__ import annotations

from pathlib import Path

from both2hands.files import atomic_write
from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError
from both2hands.motion.motion import UP_AXIS_CHOICES, Motion, with_up_axis

__all__ = ["atomic_write", "load_motion", "parse_motion_spec"]

_PICKLE_SUFFIXES = (".p", ".pkl")


def parse_motion_spec(spec: str | Path) -> tuple[Path, int | None]:
    """Return the ``(path, index)`` of a ``PATH`` or ``PATH#INDEX`` spec (``None``: no index)."""
    text = str(spec)
    path, hash_sign, index = text.rpartition("#")
    if not hash_sign or Path(text).exists():
        return Path(text), None
    if not index.isdigit():
        raise MotionFormatError(
            f"{text}: the part after '#' must be a clip index (0, 1, 2, ...), got {index!r}."
        )
    return Path(path), int(index)


def load_motion(spec: str | Path, up_axis: str = "auto") -> Motion:
    """Return the motion a spec names: ``FILE.npz``, ``FILE.p#INDEX`` or ``FOLDER#INDEX``.

    ``up_axis``: ``"auto"`` reads it from the body (with a warning where it is not the format's
    convention: Z-up for AMASS, Y-up for BOTH57M and synthetic clips), or ``"y"`` / ``"z"``.

    Raises:
        MotionFormatError: for an unknown suffix, a missing or out-of-range ``#INDEX``, or any
            problem the format's loader reports (``MotionFileNotFoundError`` if nothing is there).
    """
    path, index = parse_motion_spec(spec)
    if up_axis not in UP_AXIS_CHOICES:
        raise MotionFormatError(
            f"up axis must be one of {', '.join(UP_AXIS_CHOICES)}, got {up_axis!r}."
        )
    if path.is_dir():
        return with_up_axis(_load_synthetic(path, index), up_axis, "y")
    if not path.exists():
        raise MotionFileNotFoundError(f"{path}: no such file or folder.")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _load_amass(path, index, up_axis)
    if suffix in _PICKLE_SUFFIXES:
        return with_up_axis(_load_both57m(path, index), up_axis, "y")
    raise MotionFormatError(
        f"{path}: unknown motion file type {suffix!r}; expected an AMASS .npz, a BOTH57M "
        ".p/.pkl with #INDEX, or a synthetic dataset folder with #INDEX."
    )


# Each format's loader is imported on use: opening one format does not import the others.
def _load_amass(path: Path, index: int | None, up_axis: str) -> Motion:
    from both2hands.motion.amass import load_amass

    if index is not None:
        raise MotionFormatError(f"{path}#{index}: an AMASS .npz holds one clip; remove '#{index}'.")
    return load_amass(path, up_axis)


def _load_both57m(path: Path, index: int | None) -> Motion:
    from both2hands.motion.both57m import load_both57m

    clips = load_both57m(path)
    if index is None and len(clips) > 1:
        raise MotionFormatError(
            f"{path}: holds {len(clips)} clips; add '#INDEX' to choose one, e.g. '{path}#0'."
        )
    index = 0 if index is None else index
    if index >= len(clips):
        raise MotionFormatError(
            f"{path}#{index}: clip index out of range; the file holds {len(clips)} clips "
            f"(indices 0 to {len(clips) - 1})."
        )
    return clips[index]


def _load_synthetic(folder: Path, index: int | None) -> Motion:
    from both2hands.motion.synthetic import load_synthetic_clip

    if index is None:
        raise MotionFormatError(
            f"{folder}: a dataset folder needs a clip index, e.g. '{folder}#0'."
        )
    return load_synthetic_clip(folder, index)
