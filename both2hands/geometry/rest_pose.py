"""The body at rest: the SMPL-H body pose (21 joints after the pelvis, axis-angle) that the
text-only path puts under the hands, arms hanging at the sides.

It is the synthetic benchmark's rest posture (``both2hands.motion.synthetic.body``, arm target
``rest``), written out here so that generating needs nothing from the data generator; a test
checks that the two agree.
"""

from __future__ import annotations

import numpy as np

# Body joint (SMPL-H index, 1 = left hip) → axis-angle; every other body joint is at zero.
_REST_JOINTS: dict[int, tuple[float, float, float]] = {
    16: (-0.071833204858, -0.062443652318, -1.430194772683),  # left shoulder
    17: (-0.071833204858, 0.062443652318, 1.430194772683),  # right shoulder
    18: (0.0, -0.209439510239, 0.0),  # left elbow, 12 degrees
    19: (0.0, 0.209439510239, 0.0),  # right elbow
    20: (0.0, 0.0, -0.0872664626),  # left wrist, 5 degrees
    21: (0.0, 0.0, 0.0872664626),  # right wrist
}


def rest_body_pose() -> np.ndarray:
    """Return the rest body pose ``(21, 3)``: axis-angles of SMPL-H joints 1..21."""
    pose = np.zeros((21, 3))
    for joint, rotation in _REST_JOINTS.items():
        pose[joint - 1] = rotation
    return pose
