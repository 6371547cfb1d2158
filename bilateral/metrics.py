"""The bilateral paper's evaluation (L2, FHD, MPJRE, Diversity) of a model on a synthetic split.

Rows: ``real`` (the split's own hands: the metrics' floor), ``mean_pose`` (the training frames'
mean hand pose on every frame: what a body-blind regressor reaches), ``stage_one`` (the
deterministic prediction) and ``stage_two`` (PSS samples, when the model has PSS enabled). Every
metric is the repository's own (``both2hands.evaluation``): L2 and MPJRE against each clip's
ground truth, FHD as ``frechet_distance`` of the shipped evaluator's hand-autoencoder features
against the reference hands — the ground truth of the splits other than ``train`` and the
evaluated one, as ``run_protocol`` does — and Diversity over 500 random pairs of clips (Qi et
al.). The paper's FHD and Diversity see single frames (Diversity their mean over a clip), so
beside them: ``windowed_fhd`` (the same Fréchet distance on the mean and deviation of the codes
over 32-frame windows every 16 frames, ``metrics.window_features``) and ``frame_diversity`` (the
mean distance of 500 random pairs of frames' features, from any clips), and the motion over time
of ``motion_quality.time_scores`` against each clip's ground truth: ``jerk_ratio``,
``angular_acceleration_deg`` and ``speed_wasserstein_deg``. Two more columns:
``sample_diversity``, the mean feature distance between two samples drawn for the same body (0
for a deterministic model), and ``mpjre_6d_x57``, the literature's MPJRE variant. Each metric
is the mean over replications ± the half-width of its Student-t 95 % interval.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bilateral.checkpoint import load_bilateral_model
from bilateral.model import BilateralModel
from both2hands.evaluation import (
    HandMotionEvaluator,
    diversity,
    frechet_distance,
    gaussian_stats,
    hand_pose_l2,
    mean_ci95,
    mpjre_6d_scaled,
    mpjre_degrees,
)
from both2hands.evaluation.metrics import (
    FHD_WINDOW,
    FHD_WINDOW_STRIDE,
    GaussianStats,
    window_features,
)
from both2hands.evaluation.motion_quality import AngularMotion, angular_motion, time_scores
from both2hands.geometry import axis_angle_to_matrix
from both2hands.motion import Motion

__all__ = ["BILATERAL_METRICS", "evaluate_model", "format_results"]

BILATERAL_METRICS = (
    "l2", "fhd", "mpjre_deg", "diversity", "sample_diversity", "mpjre_6d_x57",
    "windowed_fhd", "frame_diversity", "jerk_ratio", "angular_acceleration_deg",
    "speed_wasserstein_deg",
)  # fmt: skip
"""The paper's four and two of ours as before, then the windowed and per-frame variants of FHD
and Diversity and the motion over time."""
_PAIRS = 500  # Qi et al.'s Diversity pairs; the per-frame Diversity draws as many


@dataclass(frozen=True)
class _Reference:
    frames: GaussianStats  # per-frame hand-autoencoder codes (FHD)
    windows: GaussianStats  # their window features (windowed FHD)


def _windows(features: list[torch.Tensor]) -> np.ndarray:
    """Return the window features of each clip's per-frame codes, all clips' stacked."""
    return np.concatenate([window_features(f, FHD_WINDOW, FHD_WINDOW_STRIDE) for f in features])


def _hand_features(evaluator: HandMotionEvaluator, motions: list[Motion]) -> list[torch.Tensor]:
    """Return each motion's per-frame FHD features ``(frames, feature_dim)``."""
    return [evaluator.hand_features(f.hands_local) for f in evaluator.features(motions)]


def _reference(evaluator: HandMotionEvaluator, folder: Path, split: str) -> _Reference:
    from both2hands.motion.synthetic import load_synthetic_split, read_manifest

    names = [name for name in read_manifest(folder)["splits"] if name not in ("train", split)]
    clips = [clip for name in names for clip in load_synthetic_split(folder, name)]
    if len(clips) < 2:
        raise ValueError(f"{folder}: no reference clips outside 'train' and {split!r} for FHD.")
    features = _hand_features(evaluator, clips)
    return _Reference(gaussian_stats(torch.cat(features)), gaussian_stats(_windows(features)))


def _scores(
    evaluator: HandMotionEvaluator,
    clips: list[Motion],
    samples: list[np.ndarray],
    reference: _Reference,
    truth: AngularMotion,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Return the metrics of ``samples`` (per clip ``(2, frames, 30, 3)``: two draws).

    ``truth`` is the angular motion of the clips' ground truth; the time scores read the first
    draw.
    """
    truth_rotations = axis_angle_to_matrix(
        torch.from_numpy(np.concatenate([c.hand_pose for c in clips]))
    )
    first = axis_angle_to_matrix(torch.from_numpy(np.concatenate([s[0] for s in samples])))
    features = [
        _hand_features(evaluator, [c.with_hands(s[k]) for c, s in zip(clips, samples, strict=True)])
        for k in (0, 1)
    ]
    pairwise = [(a - b).norm(dim=-1).mean() for a, b in zip(*features, strict=True)]
    scores = {
        "l2": hand_pose_l2(first, truth_rotations),
        "fhd": frechet_distance(gaussian_stats(torch.cat(features[0])), reference.frames),
        "mpjre_deg": mpjre_degrees(first, truth_rotations),
        "diversity": diversity(torch.stack([f.mean(0) for f in features[0]]), rng, _PAIRS),
        "sample_diversity": float(torch.stack(pairwise).mean()),
        "mpjre_6d_x57": mpjre_6d_scaled(first, truth_rotations),
        "windowed_fhd": frechet_distance(gaussian_stats(_windows(features[0])), reference.windows),
        # Drawn after the clip pairs, so the paper's Diversity keeps its values.
        "frame_diversity": diversity(torch.cat(features[0]), rng, _PAIRS),
    }
    return {**scores, **time_scores([s[0] for s in samples], truth)}


_REAL, _MEAN_POSE = "real", "mean_pose"


def _rows(model: BilateralModel) -> dict[str, BilateralModel | str]:
    rows: dict[str, BilateralModel | str] = {"real": _REAL, "mean_pose": _MEAN_POSE}
    rows["stage_one"] = replace(
        model, config=replace(model.config, pss=replace(model.config.pss, enabled=False))
    )
    if model.config.pss.enabled:
        rows["stage_two"] = model
    return rows


def evaluate_model(
    checkpoint: str | Path | None,
    data_dir: str | Path,
    split: str = "test",
    replications: int = 3,
    max_clips: int | None = None,
    evaluator_dir: str | Path | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Return ``{"rows": {row: {metric: {"mean", "ci95"}}}, ...}`` of a model on a split.

    Args:
        checkpoint: a bilateral model folder (None: the shipped model).
        data_dir: a synthetic dataset folder.
        split: the evaluated split.
        replications: independent repetitions (sampling noise, diversity pairs).
        max_clips: evaluate only the split's first clips.
        evaluator_dir: the FHD evaluator folder (None: the one shipped with both2hands).
        seed: seeds the samples and the diversity pairs.
    """
    from both2hands.motion.synthetic import load_synthetic_split

    started = time.perf_counter()
    folder = Path(data_dir)
    model = load_bilateral_model(checkpoint)
    evaluator = HandMotionEvaluator.load(evaluator_dir)
    clips = load_synthetic_split(folder, split)[:max_clips]
    reference = _reference(evaluator, folder, split)
    truth = angular_motion([clip.hand_pose for clip in clips])
    values: dict[str, list[dict[str, float]]] = {row: [] for row in _rows(model)}
    for replication in range(replications):
        for row, variant in _rows(model).items():
            if variant == _REAL:
                samples = [np.stack([c.hand_pose, c.hand_pose]) for c in clips]
            elif variant == _MEAN_POSE:
                mean = model.stats.hands.shift.double().numpy().reshape(1, 1, 30, 3)
                samples = [np.broadcast_to(mean, (2, c.num_frames, 30, 3)) for c in clips]
            else:
                samples = [
                    variant.hand_poses(
                        c, num_samples=2, seed=seed * 7919 + replication * 100_003 + k
                    )
                    for k, c in enumerate(clips)
                ]
            rng = np.random.default_rng([seed, replication])
            values[row].append(_scores(evaluator, clips, samples, reference, truth, rng))
    rows = {
        row: {
            metric: dict(zip(("mean", "ci95"), mean_ci95([v[metric] for v in runs]), strict=True))
            for metric in BILATERAL_METRICS
        }
        for row, runs in values.items()
    }
    return {
        "rows": rows,
        "checkpoint": str(checkpoint) if checkpoint is not None else "<shipped>",
        "data": str(folder),
        "split": split,
        "clips": len(clips),
        "replications": replications,
        "seconds": round(time.perf_counter() - started, 1),
    }


_PAPER_COLUMNS = BILATERAL_METRICS[:6]
_TIME_COLUMNS = ("fhd", "windowed_fhd", "diversity", *BILATERAL_METRICS[7:])


def format_results(results: dict[str, Any]) -> str:
    """Return plain-text tables of ``evaluate_model``'s result (mean±CI): the paper's metrics,
    then the per-frame and windowed ones beside them and the motion over time."""

    def cell(entry: dict[str, float | None]) -> str:
        if entry["ci95"] is None:
            return f"{entry['mean']:.3f}"
        return f"{entry['mean']:.3f}±{entry['ci95']:.3f}"

    def table(columns: tuple[str, ...]) -> list[str]:
        header = ["row", *columns]
        lines = [header] + [
            [row, *[cell(metrics[name]) for name in columns]]
            for row, metrics in results["rows"].items()
        ]
        widths = [max(len(line[k]) for line in lines) for k in range(len(header))]
        return ["  ".join(t.ljust(w) for t, w in zip(line, widths, strict=True)) for line in lines]

    title = (
        f"{results['split']}: {results['clips']} clips, {results['replications']} replications "
        "(± the Student-t 95 % interval)"
    )
    over_time = (
        f"Frames, {FHD_WINDOW}-frame windows and motion over time (jerk and speed against each "
        "clip's ground truth):"
    )
    return "\n".join([title, *table(_PAPER_COLUMNS), "", over_time, *table(_TIME_COLUMNS)])
