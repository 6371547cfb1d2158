"""Procedural upper-body programs: arm key poses, timing envelopes and oscillations, idle sway.

Each arm is driven by six angles in degrees (``ARM_PARAMETERS``), interpolated between the clip's
rest pose and the program's target pose by an eased envelope, plus an optional oscillation (wave,
clap, beat). Angles become joint rotations (composed as quaternions, in numpy) without forward
kinematics: for the left arm in the SMPL-H rest frame (arm along +X, palm down), with the right
arm mirrored,

- collar: elevation about +Z (shrug);
- shoulder: ``R(-X, flexion) · R(Z, abduction - 90°) · R(X, twist)``, expressed relative to the
  collar so that a shrug lifts the shoulder without swinging the arm (abduction 0 and flexion 0 is
  the arm hanging down, flexion 90° points it forward, 180° straight up);
- elbow: flexion about -Y (the forearm comes forward from a hanging arm);
- wrist: ``R(-X, supination) · R(-Z, flexion)``: the hand rolls about the forearm (palm up for a
  forearm pointing forward) and bends towards the palm.

The lower body stays planted: the pelvis sways a little and the hips counter-rotate so the legs
keep their orientation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from both2hands.geometry import JOINT_NAMES
from both2hands.motion.synthetic.programs import DECISION_DECIMALS, ease

__all__ = [
    "ARM_PARAMETERS",
    "BODY_PROGRAMS",
    "SIDES",
    "BodyFrames",
    "BodyProgram",
    "BodyStyle",
    "render_body",
]

BODY_PROGRAMS = (
    "rest",
    "raise_arm",
    "raise_both",
    "point",
    "wave_arm",
    "clap",
    "reach",
    "shrug",
    "beat",
)
SIDES = ("left", "right", "both")
ARM_PARAMETERS = ("collar", "abduction", "flexion", "twist", "elbow", "wrist", "supination")
NUM_BODY_POSE_JOINTS = 21
RIGHT_MIRROR = np.array([1.0, -1.0, -1.0])
SMALL_ANGLE = 1e-8  # below this sin(angle / 2), angle / sin(angle / 2) is 2 to double precision
OSCILLATION_FADE = 0.3  # seconds for an oscillation to fade in once the pose is reached

SHRUG_SUPINATION = 90.0
_REST = (0.0, 8.0, 5.0, 0.0, 12.0, 5.0, 0.0)
# Target pose of the moving arm(s) of each program, in ARM_PARAMETERS order (degrees).
ARM_TARGETS: dict[str, tuple[float, ...]] = {
    "rest": _REST,
    "raise_arm": (8.0, 20.0, 165.0, 0.0, 15.0, 0.0, 0.0),
    "raise_both": (8.0, 20.0, 165.0, 0.0, 15.0, 0.0, 0.0),
    "point": (0.0, 5.0, 85.0, 70.0, 5.0, 0.0, 0.0),
    "wave_arm": (5.0, 80.0, 15.0, -90.0, 95.0, 0.0, 0.0),
    "clap": (0.0, 10.0, 55.0, 0.0, 60.0, 0.0, 0.0),
    "reach": (3.0, 20.0, 95.0, 45.0, 5.0, -10.0, 0.0),
    "shrug": (18.0, 25.0, 15.0, -20.0, 85.0, 10.0, SHRUG_SUPINATION),
    "beat": (0.0, 12.0, 25.0, -30.0, 80.0, 0.0, 0.0),
}
# Oscillation around the target: (parameter offsets at full swing in degrees, symmetric swing?).
# A symmetric swing goes ± the offsets (sine); otherwise it pulses from 0 to the offsets.
ARM_OSCILLATIONS: dict[str, tuple[tuple[float, ...], bool]] = {
    "wave_arm": ((0.0, -5.0, 0.0, 0.0, 22.0, 0.0, 0.0), True),
    "clap": ((0.0, -35.0, 0.0, 0.0, 0.0, 0.0, 0.0), False),  # palms meet at abduction -25°
    "beat": ((0.0, 0.0, 0.0, 0.0, -15.0, 15.0, 0.0), False),
}
_JOINT = {name: JOINT_NAMES.index(name) - 1 for name in JOINT_NAMES[1:22]}  # body_pose columns
_ARM_JOINTS = {
    side: tuple(_JOINT[f"{side}_{part}"] for part in ("collar", "shoulder", "elbow", "wrist"))
    for side in ("left", "right")
}
_SWAY_JOINTS = ("spine1", "spine2", "spine3", "neck", "head")
# Peak sway per joint in degrees about (X forward bend, Y twist, Z side bend).
_SWAY_DEGREES = np.array(
    [[1.5, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.5, 0.5], [1.5, 1.5, 1.0], [2.0, 2.0, 1.0]]
)
# Incommensurate frequency ratios and distinct phases per axis, so the sway never repeats exactly.
_SWAY_FREQUENCY_RATIOS = np.array([1.0, 0.73, 1.31])
_SWAY_PHASE_MULTIPLES = np.array([1.0, 2.0, 3.0])
_ROOT_SWAY_DEGREES = np.array([0.5, 1.5, 1.0])
_ROOT_SWAY_METRES = np.array([0.01, 0.0, 0.008])


@dataclass(frozen=True)
class BodyStyle:
    """Per-clip body style.

    Attributes:
        left_posture: degrees added to the left arm's parameters, rest and target (7 values).
        right_posture: the same for the right arm.
        sway: scale of the idle sway (1 = the default few degrees).
        sway_hz: sway frequency.
        phase: sway phase, radians.
    """

    left_posture: tuple[float, ...] = (0.0,) * len(ARM_PARAMETERS)
    right_posture: tuple[float, ...] = (0.0,) * len(ARM_PARAMETERS)
    sway: float = 1.0
    sway_hz: float = 0.25
    phase: float = 0.0


@dataclass(frozen=True)
class BodyProgram:
    """What the upper body does during a clip; times in seconds from the clip's first frame.

    The moving arm(s) (``side``) go from rest to the program's target over ``[start, ready]``,
    hold it (oscillating at ``rate_hz`` for wave, clap and beat) and, if ``returns``, go back to
    rest over ``[release, release + rise]``. ``amplitude`` is the fraction of the way to the target.
    """

    kind: str = "rest"
    side: str = "both"
    start: float = 0.0
    rise: float = 0.8
    hold: float = 1.0
    returns: bool = False
    amplitude: float = 1.0
    rate_hz: float = 2.0
    style: BodyStyle = field(default_factory=BodyStyle)

    def __post_init__(self) -> None:
        if self.kind not in BODY_PROGRAMS:
            raise ValueError(
                f"Unknown body program {self.kind!r}; expected one of {', '.join(BODY_PROGRAMS)}."
            )
        if self.side not in SIDES:
            raise ValueError(f"Unknown side {self.side!r}; expected one of {', '.join(SIDES)}.")
        if self.rise <= 0 or self.hold < 0 or not 0 < self.amplitude <= 1 or self.rate_hz <= 0:
            raise ValueError(f"Invalid timing of body program {self}.")

    @property
    def ready(self) -> float:
        """Return the time the target pose is reached (arm at its top, pointing arm extended)."""
        return self.start + self.rise

    @property
    def release(self) -> float:
        """Return the time the arm starts going back to rest (meaningful when ``returns``)."""
        return self.ready + self.hold

    def moves(self, side: str) -> bool:
        """Return whether the arm of ``side`` ("left"/"right") follows the program."""
        return self.kind != "rest" and self.side in (side, "both")

    @property
    def moves_both_arms(self) -> bool:
        """Return whether both arms follow the program."""
        return self.moves("left") and self.moves("right")


@dataclass(frozen=True)
class BodyFrames:
    """The body rendered on a flat frame axis: ``root_translation (frames, 3)``,
    ``root_orient (frames, 3)`` and ``body_pose (frames, 21, 3)``, axis-angle."""

    root_translation: np.ndarray
    root_orient: np.ndarray
    body_pose: np.ndarray


def _quaternion(axis: Sequence[float], degrees: np.ndarray) -> np.ndarray:
    """Return scalar-last quaternions ``(..., 4)`` of rotations by ``degrees`` about ``axis``."""
    half = np.radians(degrees)[..., None] / 2
    return np.concatenate(
        (np.sin(half) * np.asarray(axis, dtype=np.float64), np.cos(half)), axis=-1
    )


def _multiply(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Return the Hamilton products ``left ⊗ right`` of scalar-last quaternions ``(..., 4)``."""
    left_vector, left_scalar = left[..., :3], left[..., 3:]
    right_vector, right_scalar = right[..., :3], right[..., 3:]
    vector = (
        left_scalar * right_vector
        + right_scalar * left_vector
        + np.cross(left_vector, right_vector)
    )
    scalar = left_scalar * right_scalar - np.sum(left_vector * right_vector, axis=-1, keepdims=True)
    return np.concatenate((vector, scalar), axis=-1)


def _axis_angle(quaternion: np.ndarray) -> np.ndarray:
    """Return rotation vectors ``(..., 3)`` (angle ≤ π) of unit quaternions ``(..., 4)``."""
    # The sign is decided on a rounded value, so last-bit differences of platform math (which
    # computed the quaternion) cannot flip a rotation near pi to its opposite rotation vector.
    quaternion = np.where(
        np.round(quaternion[..., 3:], DECISION_DECIMALS) < 0, -quaternion, quaternion
    )
    vector, scalar = quaternion[..., :3], quaternion[..., 3:]
    sin_half = np.linalg.norm(vector, axis=-1, keepdims=True)
    angle = 2 * np.arctan2(sin_half, scalar)
    return vector * np.where(sin_half > SMALL_ANGLE, angle / np.maximum(sin_half, SMALL_ANGLE), 2.0)


def arm_rotations(parameters: np.ndarray, side: str) -> np.ndarray:
    """Return collar, shoulder, elbow, wrist axis-angles ``(..., 4, 3)`` of arm angles (..., 7)."""
    collar, abduction, flexion, twist, elbow, wrist, supination = np.moveaxis(parameters, -1, 0)
    shoulder = _multiply(
        _multiply(_quaternion((0, 0, 1), -collar), _quaternion((-1, 0, 0), flexion)),
        _multiply(_quaternion((0, 0, 1), abduction - 90.0), _quaternion((1, 0, 0), twist)),
    )
    rotations = np.stack(
        (
            np.radians(collar)[..., None] * np.array([0.0, 0.0, 1.0]),
            _axis_angle(shoulder),
            np.radians(elbow)[..., None] * np.array([0.0, -1.0, 0.0]),
            _axis_angle(
                _multiply(_quaternion((-1, 0, 0), supination), _quaternion((0, 0, -1), wrist))
            ),
        ),
        axis=-2,
    )
    return rotations * RIGHT_MIRROR if side == "right" else rotations


def _arm_parameters(
    programs: Sequence[BodyProgram], clip: np.ndarray, time: np.ndarray, side: str
) -> np.ndarray:
    posture = np.array([getattr(p.style, f"{side}_posture") for p in programs])
    moving = np.array([p.moves(side) for p in programs])
    rest = np.asarray(_REST) + posture
    target = np.where(
        moving[:, None], np.array([ARM_TARGETS[p.kind] for p in programs]) + posture, rest
    )
    swing, symmetric = _oscillations(programs, moving)
    start, rise, ready, release, amplitude, rate, returns = (
        np.array([getattr(p, name) for p in programs])[clip]
        for name in ("start", "rise", "ready", "release", "amplitude", "rate_hz", "returns")
    )
    envelope = (
        amplitude * ease((time - start) / rise) * (1.0 - returns * ease((time - release) / rise))
    )
    cycles = rate * np.maximum(time - ready, 0.0)
    oscillation = np.where(
        symmetric[clip], np.sin(2 * np.pi * cycles), 0.5 - 0.5 * np.cos(2 * np.pi * cycles)
    )
    oscillation *= ease((time - ready) / OSCILLATION_FADE)
    return rest[clip] + envelope[:, None] * (
        target[clip] - rest[clip] + oscillation[:, None] * swing[clip]
    )


def _oscillations(
    programs: Sequence[BodyProgram], moving: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return each clip's swing offsets ``(clips, 7)`` and whether its swing is symmetric."""
    still = ((0.0,) * len(ARM_PARAMETERS), False)
    swings = [
        ARM_OSCILLATIONS.get(p.kind, still) if move else still
        for p, move in zip(programs, moving, strict=True)
    ]
    offsets, symmetric = zip(*swings, strict=True)
    return np.array(offsets), np.array(symmetric)


def _sway(programs: Sequence[BodyProgram], clip: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Return a smooth sway signal ``(frames, 3)`` in ``[-1, 1]``, one per rotation axis."""
    scale, hz, phase = (
        np.array([getattr(p.style, name) for p in programs])[clip]
        for name in ("sway", "sway_hz", "phase")
    )
    cycles = hz[:, None] * time[:, None] * _SWAY_FREQUENCY_RATIOS
    return scale[:, None] * np.sin(2 * np.pi * cycles + phase[:, None] * _SWAY_PHASE_MULTIPLES)


def render_body(programs: Sequence[BodyProgram], clip: np.ndarray, time: np.ndarray) -> BodyFrames:
    """Return the body rendered for every frame.

    Args:
        programs: one body program per clip.
        clip: ``(frames,)`` int, the clip of each frame.
        time: ``(frames,)`` seconds since the clip's first frame.
    """
    body_pose = np.zeros((len(time), NUM_BODY_POSE_JOINTS, 3))
    for side in ("left", "right"):
        body_pose[:, list(_ARM_JOINTS[side])] = arm_rotations(
            _arm_parameters(programs, clip, time, side), side
        )
    sway = _sway(programs, clip, time)
    for joint, degrees in zip(_SWAY_JOINTS, _SWAY_DEGREES, strict=True):
        body_pose[:, _JOINT[joint]] = np.radians(degrees) * sway
    root_orient = np.radians(_ROOT_SWAY_DEGREES) * sway[:, ::-1]
    body_pose[:, _JOINT["left_hip"]] = -root_orient  # legs keep their orientation
    body_pose[:, _JOINT["right_hip"]] = -root_orient
    return BodyFrames(
        root_translation=_ROOT_SWAY_METRES * sway, root_orient=root_orient, body_pose=body_pose
    )
