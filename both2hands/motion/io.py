"""Open any supported motion source from one spec string (``atomic_write`` is re-exported from
``both2hands.files``).

Spec syntax (``load_motion``):

- ``seq.npz``: an AMASS SMPL+H file (one clip), or an SMPL-X file (AMASS SMPL-X, BEAT2/EMAGE;
  ``both2hands.motion.smplx_npz``).
- ``take.bvh``: a BVH of a common rig (Mixamo, CMU or the project's own SMPL-H naming, or any rig
  through a rig map), retargeted onto SMPL-H (``both2hands.motion.retarget``).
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

__all__ = ["atomic_write", "load_motion", "parse_motion_spec", "save_like_source"]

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


def load_motion(
    spec: str | Path,
    up_axis: str = "auto",
    rig_map: str | Path | None = None,
    hand_mean: str | Path | None = None,
) -> Motion:
    """Return the motion a spec names: ``FILE.npz``, ``FILE.bvh``, ``FILE.p#INDEX`` or ``FOLDER#INDEX``.

    ``up_axis``: ``"auto"`` reads it from the body (with a warning where it is not the format's
    convention: Z-up for AMASS, Y-up for BOTH57M, BVH and synthetic clips), or ``"y"`` / ``"z"``.
    ``rig_map``: a YAML rig map for a ``.bvh`` of a rig the shipped maps do not know;
    ``hand_mean``: ``"flat"`` or an SMPL-X model file, for SMPL-X hands (see ``smplx_npz``).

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
        return _load_amass(path, index, up_axis, hand_mean)
    if suffix in _PICKLE_SUFFIXES:
        return with_up_axis(_load_both57m(path, index), up_axis, "y")
    if suffix == ".bvh":
        return _load_bvh(path, index, up_axis, rig_map)
    raise MotionFormatError(
        f"{path}: unknown motion file type {suffix!r}; expected an AMASS .npz, a .bvh, a "
        "BOTH57M .p/.pkl with #INDEX, or a synthetic dataset folder with #INDEX."
    )


def save_like_source(
    path: str | Path,
    motion: Motion,
    source: str | Path | None = None,
    rig_map: str | Path | None = None,
    hand_mean: str | Path | None = None,
) -> None:
    """Write ``motion`` to ``path`` in the body file's own format, atomically.

    ``path`` ending in ``.bvh``: the BVH file ``source`` with only its finger channels set to
    ``motion``'s hands (``both2hands.motion.retarget``); ``.npz``: for an SMPL-X ``source`` that
    file with only its hands replaced (``both2hands.motion.smplx_npz``), else AMASS SMPL+H.
    """
    path = Path(path)
    if path.suffix.lower() == ".bvh":
        from both2hands.motion.retarget import write_bvh_hands

        if source is None or Path(source).suffix.lower() != ".bvh":
            raise MotionFormatError(
                f"{path}: a .bvh output is the body's own BVH file with new fingers; the body "
                f"{source} is not a .bvh."
            )
        write_bvh_hands(source, motion, path, rig_map)
        return
    from both2hands.motion.amass import save_amass
    from both2hands.motion.smplx_npz import is_smplx_npz, save_smplx_hands

    if source is not None and Path(source).suffix.lower() == ".npz" and is_smplx_npz(source):
        save_smplx_hands(source, motion, path, hand_mean)
        return
    save_amass(path, motion)


# Each format's loader is imported on use: opening one format does not import the others.
def _load_amass(
    path: Path, index: int | None, up_axis: str, hand_mean: str | Path | None
) -> Motion:
    from both2hands.motion.amass import load_amass
    from both2hands.motion.smplx_npz import is_smplx_npz, load_smplx

    if index is not None:
        raise MotionFormatError(f"{path}#{index}: an AMASS .npz holds one clip; remove '#{index}'.")
    if is_smplx_npz(path):
        return load_smplx(path, up_axis, hand_mean)
    return load_amass(path, up_axis)


def _load_bvh(path: Path, index: int | None, up_axis: str, rig_map: str | Path | None) -> Motion:
    from both2hands.motion.retarget import load_rig_motion

    if index is not None:
        raise MotionFormatError(f"{path}#{index}: a .bvh holds one clip; remove '#{index}'.")
    return load_rig_motion(path, up_axis, rig_map)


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
