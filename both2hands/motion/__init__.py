"""Motion records, file formats (AMASS .npz, BOTH57M .p, BVH), resampling and datasets."""

from both2hands.motion.amass import load_amass, save_amass
from both2hands.motion.both57m import load_both57m
from both2hands.motion.bvh import BvhMotion, load_bvh, save_bvh
from both2hands.motion.dataset import (
    MotionWindow,
    MotionWindows,
    WindowConfig,
    collate_windows,
    load_clips,
)
from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError
from both2hands.motion.io import load_motion
from both2hands.motion.mirror import mirror_motion, mirror_text
from both2hands.motion.motion import POSES_DIM, Motion
from both2hands.motion.resample import resample

__all__ = [
    "POSES_DIM",
    "BvhMotion",
    "Motion",
    "MotionFileNotFoundError",
    "MotionFormatError",
    "MotionWindow",
    "MotionWindows",
    "WindowConfig",
    "collate_windows",
    "load_amass",
    "load_both57m",
    "load_bvh",
    "load_clips",
    "load_motion",
    "mirror_motion",
    "mirror_text",
    "resample",
    "save_amass",
    "save_bvh",
]
