"""The real-motion report: generated hands against real captured hands (BOTH57M, AMASS).

Gesture accuracy is defined on the synthetic benchmark only; on real files this report measures
what needs no labels. Each clip is generated with its own first hand sentence (``texts["hand"]``,
BOTH57M) and its own body; a clip without texts (AMASS) is generated from its body alone, the
body branch without a text. Per clip and over all clips, the generated hands and two baselines —
the flat hand (every hand joint at the identity, an all-zero axis-angle pose) and the mean pose
of the report's real hands (every frame one pose; an oracle constant, as it is fitted on the very
hands it is scored against) — are compared with the real hands:

- ``jerk_ratio``: mean angular acceleration of the hand joints over the real hands'
  (``motion_quality``), both at the model's frame rate (clips at other rates are resampled first:
  hands upsampled by slerp have no acceleration between their knots).
- ``max_angle_deg``: the largest rotation angle of any hand joint on any frame, in degrees.
- ``out_of_range``: the share of joint-frames with an axis-angle component outside the real
  data's range for that joint and component (all clips of the report pooled) widened by
  ``margin_deg`` on each side.
- ``mpjre_deg`` and ``l2``: MPJRE and L2 against the clip's real hands, frame by frame
  (``pose_metrics``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from both2hands.evaluation.metrics import mean_ci95
from both2hands.evaluation.motion_quality import jerk_ratio, mean_angular_acceleration
from both2hands.evaluation.pose_metrics import hand_pose_l2, mpjre_degrees
from both2hands.evaluation.references import mean_hand_pose, mean_pose_hands
from both2hands.geometry import NUM_HAND_JOINTS, axis_angle_to_matrix
from both2hands.motion import Motion, load_clips, load_motion, resample
from both2hands.motion.io import parse_motion_spec

__all__ = [
    "REAL_ROWS",
    "ClipReport",
    "HandFigures",
    "RealMotionReport",
    "RealSeedsSummary",
    "format_real_report",
    "format_real_seeds",
    "load_real_clips",
    "real_motion_figures",
    "real_motion_report",
    "real_motion_seeds",
]

REAL_ROWS = ("generated", "flat_hand", "mean_pose")
"""The rows of the report: the model and two baselines."""
DEFAULT_MARGIN_DEG = 10.0
_PICKLE_SUFFIXES = (".p", ".pkl")


@dataclass(frozen=True)
class HandFigures:
    """One row's hands against the real hands (of one clip, or of all clips pooled)."""

    jerk_ratio: float
    max_angle_deg: float
    out_of_range: float
    mpjre_deg: float
    l2: float


@dataclass(frozen=True)
class ClipReport:
    """The figures of one clip (or, with ``source="overall"``, of all clips pooled)."""

    source: str
    frames: int
    fps: float | None
    """The clip's own frame rate; None for the pooled figures."""
    text: str | None
    """The hand sentence generated for; None: generated from the body alone."""
    real_max_angle_deg: float
    real_jerk: float
    """The real hands' mean angular acceleration, degrees / frame² at the model's frame rate."""
    rows: dict[str, HandFigures]
    """Per ``REAL_ROWS`` name."""


@dataclass
class RealMotionReport:
    """The report: per clip and overall, with the settings it was generated with."""

    clips: list[ClipReport]
    overall: ClipReport
    margin_deg: float
    jerk_fps: float
    settings: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def load_real_clips(paths: Sequence[str | Path]) -> list[Motion]:
    """Return the clips of ``paths``: every clip of a BOTH57M ``.p``/``.pkl`` file, the one clip
    of ``FILE.p#INDEX`` or of an AMASS ``.npz``. Raises ``ValueError`` for a clip whose hands are
    all zero (no hand capture to compare with)."""
    clips: list[Motion] = []
    for spec in paths:
        path, index = parse_motion_spec(spec)
        if index is None and path.suffix.lower() in _PICKLE_SUFFIXES:
            clips += load_clips(path)
        else:
            clips.append(load_motion(spec))
    for clip in clips:
        if not np.any(clip.hand_pose):
            raise ValueError(f"{clip.source}: its hand pose is all zero; no real hands to compare.")
    return clips


def _rotations(hand_pose: np.ndarray) -> torch.Tensor:
    """Return rotation matrices ``(frames, 30, 3, 3)`` of axis-angle hands ``(frames, 30, 3)``."""
    return axis_angle_to_matrix(torch.as_tensor(hand_pose, dtype=torch.float64))


def _at_rate(clip: Motion, hand_pose: np.ndarray, fps: float) -> np.ndarray:
    """Return ``hand_pose`` on ``clip``'s frames resampled to ``fps`` ``(frames', 30, 3)``."""
    if clip.fps == fps:
        return hand_pose
    return resample(clip.with_hands(hand_pose), fps).hand_pose


def _figures(
    clips: Sequence[Motion],
    hands: Sequence[np.ndarray],
    real_at_rate: Sequence[np.ndarray],
    low: np.ndarray,
    high: np.ndarray,
    jerk_fps: float,
) -> HandFigures:
    """Return one row's figures over ``clips`` pooled (frame-weighted)."""
    at_rate = [_at_rate(clip, pose, jerk_fps) for clip, pose in zip(clips, hands, strict=True)]
    frames = np.concatenate(hands)
    real = np.concatenate([clip.hand_pose for clip in clips])
    outside = (frames < low) | (frames > high)  # (frames, 30, 3)
    return HandFigures(
        jerk_ratio=jerk_ratio(at_rate, real_at_rate),
        max_angle_deg=float(np.degrees(np.linalg.norm(frames, axis=-1).max())),
        out_of_range=float(outside.any(axis=-1).mean()),
        mpjre_deg=mpjre_degrees(_rotations(frames), _rotations(real)),
        l2=hand_pose_l2(_rotations(frames), _rotations(real)),
    )


def real_motion_figures(
    clips: Sequence[Motion],
    generated: Sequence[np.ndarray],
    texts: Sequence[str | None] | None = None,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    jerk_fps: float = 30.0,
) -> RealMotionReport:
    """Return the report of ``generated`` hands against ``clips``' real ones (no model needed).

    Args:
        clips: real clips with hands; ``clips[k].hand_pose`` ``(frames, 30, 3)``.
        generated: per clip, axis-angle hands ``(frames, 30, 3)`` or ``(frames, 90)`` on the
            clip's own frames.
        texts: per clip, the sentence it was generated for (None: from the body alone).
        margin_deg: the widening of the real data's per-joint range for ``out_of_range``.
        jerk_fps: the frame rate the jerk is measured at (the model's).
    """
    if len(generated) != len(clips):
        raise ValueError(f"{len(generated)} generated hands for {len(clips)} clips.")
    if not clips:
        raise ValueError("real_motion_figures needs at least one clip.")
    texts = [None] * len(clips) if texts is None else list(texts)
    hands = {
        "generated": [
            np.asarray(pose, dtype=np.float64).reshape(clip.num_frames, NUM_HAND_JOINTS, 3)
            for clip, pose in zip(clips, generated, strict=True)
        ],
        "flat_hand": [np.zeros_like(clip.hand_pose) for clip in clips],
        "mean_pose": mean_pose_hands(clips, mean_hand_pose([clip.hand_pose for clip in clips])),
    }
    real = np.concatenate([clip.hand_pose for clip in clips])
    margin = np.radians(margin_deg)
    low, high = real.min(axis=0) - margin, real.max(axis=0) + margin  # (30, 3) each
    real_at_rate = [_at_rate(clip, clip.hand_pose, jerk_fps) for clip in clips]

    def report(positions: Sequence[int], source: str, fps: float | None, text: str | None):
        chosen = [clips[k] for k in positions]
        chosen_real = [real_at_rate[k] for k in positions]
        return ClipReport(
            source=source,
            frames=sum(clip.num_frames for clip in chosen),
            fps=fps,
            text=text,
            real_max_angle_deg=float(
                np.degrees(max(np.linalg.norm(c.hand_pose, axis=-1).max() for c in chosen))
            ),
            real_jerk=mean_angular_acceleration(chosen_real),
            rows={
                row: _figures(
                    chosen, [hands[row][k] for k in positions], chosen_real, low, high, jerk_fps
                )
                for row in REAL_ROWS
            },
        )

    per_clip = [
        report([k], clip.source, clip.fps, text)
        for k, (clip, text) in enumerate(zip(clips, texts, strict=True))
    ]
    return RealMotionReport(
        clips=per_clip,
        overall=report(range(len(clips)), "overall", None, None),
        margin_deg=margin_deg,
        jerk_fps=jerk_fps,
    )


def real_motion_report(
    pipe,
    paths: Sequence[str | Path],
    seed: int = 0,
    sampler: str = "dpm",
    num_steps: int | None = None,
    guidance: float | None = None,
    precision: str = "float32",
    margin_deg: float = DEFAULT_MARGIN_DEG,
    timing_temperature: float | None = None,
) -> RealMotionReport:
    """Return the real-motion report of ``pipe`` (a ``Both2HandsPipeline``) on real files.

    ``paths`` as ``load_real_clips``. Each clip is generated (one sample, ``seed``) from its own
    first hand sentence and body, or from its body alone when it has no hand sentence; all
    clips in one batched call, each with the noise a pipeline call for it alone would draw.
    """
    start = time.perf_counter()
    clips = load_real_clips(paths)
    texts = [clip.texts["hand"][0] if clip.texts.get("hand") else None for clip in clips]
    settings = dict(
        seed=seed, sampler=sampler, num_steps=num_steps, guidance=guidance, precision=precision
    )
    if timing_temperature is not None:  # recorded only where set: older reports stay the same
        settings["timing_temperature"] = timing_temperature
    results = pipe(text=texts, body=clips, **settings)
    generated = [result.hand_pose[0] for result in results]
    report = real_motion_figures(
        clips, generated, texts, margin_deg=margin_deg, jerk_fps=pipe.model.config.fps
    )
    report.settings = settings
    report.seconds = round(time.perf_counter() - start, 1)
    return report


@dataclass(frozen=True)
class RealSeedsSummary:
    """The generated row's pooled figures of one report per sampling seed, and their spread.

    One seed draws one sample per clip, and on ten clips a few jumps decide the pooled jerk
    ratio, so the report's figures vary from seed to seed; the mean over seeds with its Student-t
    95 % half-width (``mean_ci95``, None for one seed) says how much.
    """

    seeds: list[int]
    jerk_ratio: list[float]
    max_angle_deg: list[float]
    out_of_range: list[float]
    jerk_ratio_mean: float
    jerk_ratio_ci95: float | None
    max_angle_deg_max: float

    @classmethod
    def from_reports(cls, reports: Sequence[RealMotionReport]) -> RealSeedsSummary:
        if not reports:
            raise ValueError("RealSeedsSummary needs at least one report.")
        rows = [report.overall.rows["generated"] for report in reports]
        jerk = [row.jerk_ratio for row in rows]
        mean, half = mean_ci95(jerk)
        return cls(
            seeds=[int(report.settings["seed"]) for report in reports],
            jerk_ratio=jerk,
            max_angle_deg=[row.max_angle_deg for row in rows],
            out_of_range=[row.out_of_range for row in rows],
            jerk_ratio_mean=mean,
            jerk_ratio_ci95=half,
            max_angle_deg_max=max(row.max_angle_deg for row in rows),
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def real_motion_seeds(
    pipe, paths: Sequence[str | Path], seeds: Sequence[int], progress: bool = False, **settings
) -> tuple[list[RealMotionReport], RealSeedsSummary]:
    """Return ``real_motion_report`` of ``pipe`` on ``paths`` once per seed of ``seeds``, and
    the summary of their generated rows. ``settings`` are ``real_motion_report``'s other
    arguments; ``progress`` shows a bar over the seeds."""
    from tqdm.auto import tqdm

    seeds = list(seeds)
    if not seeds:
        raise ValueError("real_motion_seeds needs at least one seed.")
    reports = [
        real_motion_report(pipe, paths, seed=seed, **settings)
        for seed in tqdm(seeds, desc="real-motion seeds", unit="seed", disable=not progress)
    ]
    return reports, RealSeedsSummary.from_reports(reports)


def format_real_seeds(summary: RealSeedsSummary) -> str:
    """Return the summary as a table: one line per seed, then the mean and the largest angle."""
    lines = [f"{'seed':>6}{'jerk×':>8}{'max° g':>8}{'out':>8}"]
    for seed, jerk, angle, out in zip(
        summary.seeds,
        summary.jerk_ratio,
        summary.max_angle_deg,
        summary.out_of_range,
        strict=True,
    ):
        lines.append(f"{seed:>6d}{jerk:>8.2f}{angle:>8.1f}{out:>8.3f}")
    half = "" if summary.jerk_ratio_ci95 is None else f" ± {summary.jerk_ratio_ci95:.2f}"
    lines.append(
        f"over {len(summary.seeds)} seeds: jerk× {summary.jerk_ratio_mean:.2f}{half} (mean, 95 % "
        f"interval over seeds; range {min(summary.jerk_ratio):.2f}–{max(summary.jerk_ratio):.2f}); "
        f"largest hand-joint angle {summary.max_angle_deg_max:.1f}°"
    )
    return "\n".join(lines)


def _short(source: str, width: int) -> str:
    name = Path(source).name  # keeps a "#INDEX"
    return name if len(name) <= width else "…" + name[-(width - 1) :]


def _line(clip: ClipReport) -> str:
    gen, flat, mean = (clip.rows[row] for row in REAL_ROWS)
    given = "—" if clip.source == "overall" else ("text" if clip.text is not None else "body")
    return (
        f"{_short(clip.source, 22):<22}{clip.frames:>7d} {given:<5}{gen.jerk_ratio:>7.2f}"
        f"{gen.max_angle_deg:>8.1f}{clip.real_max_angle_deg:>7.1f}{gen.out_of_range:>8.3f}"
        f"{gen.mpjre_deg:>8.1f}{flat.mpjre_deg:>7.1f}{mean.mpjre_deg:>7.1f}"
        f"{gen.l2:>7.2f}{flat.l2:>7.2f}{mean.l2:>7.2f}"
    )


def format_real_report(report: RealMotionReport) -> str:
    """Return the report as a table: one line per clip, then the pooled figures."""
    header = (
        f"{'clip':<22}{'frames':>7} {'from':<5}{'jerk×':>7}{'max° g':>8}{'real':>7}"
        f"{'out':>8}{'MPJRE°':>8}{'flat':>7}{'mean':>7}{'L2':>7}{'flat':>7}{'mean':>7}"
    )
    lines = [header, *(_line(clip) for clip in report.clips), _line(report.overall)]
    lines.append(
        f"jerk× = generated jerk / real jerk at {report.jerk_fps:g} fps; max° = the largest "
        f"hand-joint angle, generated and real; out = share of generated joint-frames outside the "
        f"real per-joint range ± {report.margin_deg:g}°; MPJRE° and L2 against the real hands for "
        f"the generated hands, the flat hand and the real data's mean pose; from: the clip's "
        f"first hand text or its body alone ({report.seconds:.0f} s)"
    )
    return "\n".join(lines)
