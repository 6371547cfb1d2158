"""Pure tensor geometry: rotations, the SMPL-H skeleton, FK/IK, motion features, hand projection.

This package imports nothing else of both2hands.
"""

from both2hands.geometry.features import (
    FEATURE_DIM,
    MotionFeatures,
    global_features,
    hand_pose_from_global,
    local_hand_features,
    motion_features,
    project_hands,
)
from both2hands.geometry.kinematics import forward_kinematics, inverse_kinematics, tree_levels
from both2hands.geometry.normalization import NormalizationStats
from both2hands.geometry.rotations import (
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    geodesic_angle,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_axis_angle,
    quaternion_to_matrix,
    rot6d_to_matrix,
)
from both2hands.geometry.skeleton import (
    BODY_JOINTS,
    HAND_JOINTS,
    JOINT_NAMES,
    LEFT_HAND_JOINTS,
    LEFT_WRIST,
    NUM_BODY_JOINTS,
    NUM_HAND_JOINTS,
    NUM_JOINTS,
    PARENTS,
    RIGHT_HAND_JOINTS,
    RIGHT_WRIST,
    Skeleton,
)

__all__ = [
    "BODY_JOINTS",
    "FEATURE_DIM",
    "HAND_JOINTS",
    "JOINT_NAMES",
    "LEFT_HAND_JOINTS",
    "LEFT_WRIST",
    "NUM_BODY_JOINTS",
    "NUM_HAND_JOINTS",
    "NUM_JOINTS",
    "PARENTS",
    "RIGHT_HAND_JOINTS",
    "RIGHT_WRIST",
    "MotionFeatures",
    "NormalizationStats",
    "Skeleton",
    "axis_angle_to_matrix",
    "axis_angle_to_quaternion",
    "forward_kinematics",
    "geodesic_angle",
    "global_features",
    "hand_pose_from_global",
    "inverse_kinematics",
    "local_hand_features",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "matrix_to_rot6d",
    "motion_features",
    "project_hands",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rot6d_to_matrix",
    "tree_levels",
]
