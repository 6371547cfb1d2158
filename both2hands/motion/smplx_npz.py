"""SMPL-X ``.npz`` files (AMASS SMPL-X and the BEAT2/EMAGE layout): the body in, hands out.

Layouts:

- **AMASS SMPL-X**: ``poses (frames, 165)`` and/or the split keys ``root_orient (frames, 3)``,
  ``pose_body (frames, 63)``, ``pose_hand (frames, 90)``, ``pose_jaw``, ``pose_eye``; ``trans``,
  ``betas``, ``gender``, ``mocap_frame_rate``, ``surface_model_type`` (``"smplx"``). Z-up.
- **BEAT2/EMAGE**: ``poses (frames, 165)``, ``trans``, ``betas (300,)``, ``expressions``,
  ``model``, ``gender``, ``mocap_frame_rate``. Y-up.

``poses`` holds 55 joints of axis-angle: root 0:3, body 3:66 (SMPL-X's first 22 joints are
SMPL-H's), jaw 66:69, eyes 69:75, left hand 75:120, right hand 120:165 (the same 15 joints a hand,
in the same order, as SMPL-H).

Hand mean: ``smplx`` adds the model's mean hand pose (``hands_meanl``/``hands_meanr`` of the
SMPL-X model file) to the stored hands unless ``flat_hand_mean=True``. AMASS fits are stored with
``flat_hand_mean=True``: the file's hands are the joints' rotations, as in SMPL-H. The BEAT2/EMAGE
code renders with smplx's default (``flat_hand_mean=False``): the file's hands are relative to the
mean, and reading or writing them needs the mean from the user's SMPL-X model file. ``hand_mean``
is ``"flat"``, a model ``.npz`` path, or ``None`` for the layout's default (flat for AMASS; BEAT2
files then refuse to be written, naming the option).

Writing keeps every key and dtype of the input file and replaces only the hands (``poses[:,
75:165]`` and ``pose_hand``, whichever are there).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from both2hands.files import atomic_write
from both2hands.motion.amass import read_frame_rate, read_gender
from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError, checked_array
from both2hands.motion.limits import check_length
from both2hands.motion.motion import Motion, with_up_axis
from both2hands.motion.npz import npz_shapes, read_npz, write_npz

__all__ = [
    "SMPLX_POSES_DIM",
    "check_hand_mean",
    "is_smplx_npz",
    "load_smplx",
    "save_smplx_hands",
    "smplx_layout",
]

SMPLX_POSES_DIM = 165
_HANDS = slice(75, 165)
_SPLIT_KEYS = ("root_orient", "pose_body", "pose_hand")
_UP_AXIS = {"amass-smplx": "z", "beat2": "y"}
_WHAT = "an SMPL-X .npz"
_FRAME_KEYS = ("poses", "trans", "root_orient", "pose_body", "pose_hand")


def smplx_layout(arrays: dict[str, np.ndarray]) -> str | None:
    """Return ``"amass-smplx"``, ``"beat2"`` or ``None`` (not SMPL-X) for an archive's arrays."""
    shapes = {key: np.shape(value) for key, value in arrays.items()}
    return _layout(shapes, arrays.get("surface_model_type", ""))


def is_smplx_npz(path: str | Path) -> bool:
    """Return whether the ``.npz`` at ``path`` is an SMPL-X file (reads only its headers and
    ``surface_model_type``)."""
    try:
        shapes = npz_shapes(path, _WHAT)
        model_type = read_npz(path, _WHAT, keys=("surface_model_type",)).get("surface_model_type")
    except MotionFormatError:
        return False  # the AMASS reader names what is wrong
    return _layout(shapes, "" if model_type is None else model_type) is not None


def _layout(shapes: Mapping[str, tuple[int, ...]], model_type: object) -> str | None:
    """Return the SMPL-X layout from the arrays' shapes and ``surface_model_type``."""
    poses = shapes.get("poses")
    wide = poses is not None and len(poses) == 2 and poses[1] == SMPLX_POSES_DIM
    if "expressions" in shapes and wide:
        return "beat2"
    model_type = np.asarray(model_type)
    named = model_type.size == 1 and str(model_type.reshape(-1)[0]).lower() == "smplx"
    if wide or named or "pose_jaw" in shapes or "pose_eye" in shapes:
        return "amass-smplx"
    return None


def load_smplx(
    path: str | Path, up_axis: str = "auto", hand_mean: str | Path | None = None
) -> Motion:
    """Return the SMPL-H motion of an SMPL-X ``.npz``: its 22 body joints and its hands.

    ``hand_mean``: see the module docstring; for a BEAT2 file without one the hands are read as
    stored (they are replaced when hands are generated). ``betas`` are not kept (SMPL-X shape
    space is not SMPL-H's).
    """
    path = Path(path)
    arrays = read_npz(path, _WHAT, frame_keys=_FRAME_KEYS)
    layout = smplx_layout(arrays)
    if layout is None:
        raise MotionFormatError(f"{path}: not an SMPL-X file (no 165-wide 'poses', no split keys).")
    source = str(path)
    poses = _poses(source, arrays)
    trans = checked_array(source, "trans", arrays.get("trans"), (None, 3), frames=len(poses))
    fps = read_frame_rate(source, arrays)
    check_length(source, len(poses), fps)
    mean = _hand_mean(source, layout, hand_mean, required=False)
    motion = Motion(
        root_translation=trans,
        root_orient=poses[:, 0:3],
        body_pose=poses[:, 3:66].reshape(-1, 21, 3),
        hand_pose=(poses[:, _HANDS] + mean).reshape(-1, 30, 3),
        fps=fps,
        gender=_gender_or_none(source, arrays.get("gender")),
        source=source,
    )
    return with_up_axis(motion, up_axis, _UP_AXIS[layout])


def save_smplx_hands(
    source: str | Path, motion: Motion, path: str | Path, hand_mean: str | Path | None = None
) -> None:
    """Write the SMPL-X file ``source`` to ``path`` with only its hands set to ``motion``'s.

    Every key and dtype of ``source`` is kept; ``poses[:, 75:165]`` and ``pose_hand`` (where
    present) get the hands, minus the mean hand pose where the layout stores them relative to it.
    """
    source = Path(source)
    arrays = read_npz(source, _WHAT, frame_keys=_FRAME_KEYS)
    layout = smplx_layout(arrays)
    if layout is None:
        raise MotionFormatError(f"{source}: not an SMPL-X file; cannot write SMPL-X hands from it.")
    frames = len(_poses(str(source), arrays))
    if motion.num_frames != frames:
        raise ValueError(
            f"{source}: {motion.num_frames} frames of hands for a file of {frames} frames."
        )
    hands = motion.hand_pose.reshape(frames, 90) - _hand_mean(str(source), layout, hand_mean, True)
    written = dict(arrays)
    if "poses" in arrays:
        poses = arrays["poses"].copy()
        poses[:, _HANDS] = hands.astype(poses.dtype)
        written["poses"] = poses
    if "pose_hand" in arrays:
        written["pose_hand"] = hands.astype(arrays["pose_hand"].dtype)
    with atomic_write(Path(path)) as file:
        write_npz(file, written)


def check_hand_mean(path: str | Path, hand_mean: str | Path | None) -> None:
    """Raise ``MotionFormatError`` now if hands could not be written back to the file at ``path``."""
    layout = smplx_layout(read_npz(Path(path), _WHAT, frame_keys=_FRAME_KEYS))
    if layout is not None:
        _hand_mean(str(path), layout, hand_mean, required=True)


def _poses(source: str, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Return ``(frames, 165)`` poses from ``poses`` or the split keys."""
    if "poses" in arrays:
        return checked_array(source, "poses", arrays["poses"], (None, SMPLX_POSES_DIM))
    missing = [key for key in _SPLIT_KEYS if key not in arrays]
    if missing:
        raise MotionFormatError(
            f"{source}: an SMPL-X file needs 'poses' (frames, 165) or the keys "
            f"{', '.join(_SPLIT_KEYS)}; missing {', '.join(missing)}."
        )
    root = checked_array(source, "root_orient", arrays["root_orient"], (None, 3))
    frames = len(root)
    body = checked_array(source, "pose_body", arrays["pose_body"], (None, 63), frames)
    hands = checked_array(source, "pose_hand", arrays["pose_hand"], (None, 90), frames)
    poses = np.zeros((frames, SMPLX_POSES_DIM))
    poses[:, 0:3], poses[:, 3:66], poses[:, _HANDS] = root, body, hands
    return poses


def _hand_mean(
    source: str, layout: str, hand_mean: str | Path | None, required: bool
) -> np.ndarray:
    """Return the ``(90,)`` mean hand pose to add to the file's hands (zeros: flat)."""
    if hand_mean is None and layout == "beat2" and required:
        raise MotionFormatError(
            f"{source}: BEAT2/EMAGE files store hands relative to the SMPL-X mean hand pose "
            "(smplx flat_hand_mean=False); pass the SMPL-X model file (--hand-mean "
            "SMPLX_NEUTRAL_2020.npz) or --hand-mean flat if the file was made with flat hands."
        )
    if hand_mean is None or str(hand_mean) == "flat":
        return np.zeros(90)
    model = Path(hand_mean)
    if not model.is_file():
        raise MotionFileNotFoundError(f"{model}: no such SMPL-X model file (for --hand-mean).")
    keys = ("hands_meanl", "hands_meanr")
    arrays = read_npz(model, "an SMPL-X model .npz", keys=keys)
    if any(key not in arrays or arrays[key].dtype.kind not in "fiu" for key in keys):
        raise MotionFormatError(
            f"{model}: no numeric 'hands_meanl'/'hands_meanr' keys; expected an SMPL-X model .npz."
        )
    means = [np.asarray(arrays[key], dtype=np.float64).reshape(-1) for key in keys]
    if any(mean.shape != (45,) for mean in means):
        raise MotionFormatError(f"{model}: 'hands_meanl'/'hands_meanr' must hold 45 values each.")
    return np.concatenate(means)


def _gender_or_none(source: str, value: np.ndarray | None) -> str | None:
    """Return the gender; SMPL-X files may name model versions (``neutral_2020``), kept as None."""
    try:
        return read_gender(source, value)
    except MotionFormatError:
        return None
