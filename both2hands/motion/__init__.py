"""Motion records, file formats (AMASS and SMPL-X .npz, BOTH57M .p, BVH of common rigs, glTF),
resampling and datasets."""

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
from both2hands.motion.gltf import save_gltf
from both2hands.motion.io import load_motion, save_like_source
from both2hands.motion.mirror import mirror_motion, mirror_text
from both2hands.motion.motion import POSES_DIM, Motion
from both2hands.motion.resample import resample
from both2hands.motion.retarget import (
    Retargeting,
    RigMap,
    load_rig_map,
    load_rig_motion,
    retarget_bvh,
    write_bvh_hands,
)
from both2hands.motion.smplx_npz import load_smplx, save_smplx_hands

__all__ = [
    "POSES_DIM",
    "BvhMotion",
    "Motion",
    "MotionFileNotFoundError",
    "MotionFormatError",
    "MotionWindow",
    "MotionWindows",
    "Retargeting",
    "RigMap",
    "WindowConfig",
    "collate_windows",
    "load_amass",
    "load_both57m",
    "load_bvh",
    "load_clips",
    "load_motion",
    "load_rig_map",
    "load_rig_motion",
    "load_smplx",
    "mirror_motion",
    "mirror_text",
    "resample",
    "retarget_bvh",
    "save_amass",
    "save_bvh",
    "save_gltf",
    "save_like_source",
    "save_smplx_hands",
    "write_bvh_hands",
]
