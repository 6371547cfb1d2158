"""The evaluation protocol: both papers' metrics for real hands and each generated row, replicated.

One replication draws a description for every evaluated clip, generates the three rows of
``generation.GENERATED_ROWS`` for those (body, text) conditions in one sampling run, and scores
each row, the ground truth (``real``) and the reference rows with the trained evaluator:

- text-to-motion metrics (Guo et al. 2022; BOTH2Hands §5): R-precision top-1/2/3 in batches of
  32, FID against the reference motion, MM-Dist, Diversity (300 pairs), MultiModality (its own
  generation: several samples of the same conditions);
- bilateral metrics (Qi et al. 2023): L2 and MPJRE against each clip's own ground truth, FHD
  against the reference hands, Diversity of hand-autoencoder features (500 pairs);
- gesture accuracy on the shapes the texts request (``shape_requests``);
- motion over time (``motion_quality``): the jerk ratio and mean angular acceleration of the hand
  joints, the Wasserstein distance of their angular speeds to the ground truth's, and a windowed
  FHD of hand-autoencoder codes pooled over short windows (``metrics.window_features``).

Reference rows (``REFERENCE_ROWS``) are scored exactly like the model's: ``wrong_text`` (the
blended output for another clip's text, on the same body branch); ``restyled`` (the ground
truth's own hand programs rendered again with a hand style drawn afresh, as the generator draws
it: what a model that matches the data would score); and four hand-made ones that a model should beat
(``references``): ``static_template``, ``snapped``, ``most_common_shape`` and ``mean_pose``.

The reference distribution of FID and FHD is the ground truth of the dataset's splits other than
``train`` and the evaluated split: independent draws of the same generator that neither the
model nor the evaluator trained on, so the ``real`` row shows the metric's floor at this sample
size. Each metric is reported as the mean over replications ± the half-width of its Student-t
95 % interval; the paper's claim that the blended output beats each branch is checked on the
per-replication differences (``ProtocolResult.differences``).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from both2hands.checkpoint import LoadedModel, load_model_folder
from both2hands.config import check_guidance, check_precision, check_timing_temperature
from both2hands.evaluation.evaluator import DEFAULT_EVALUATOR_PATH, HandMotionEvaluator
from both2hands.evaluation.generation import (
    GENERATED_ROWS,
    Condition,
    GlobalRows,
    generate_global_rows,
)
from both2hands.evaluation.metrics import (
    FHD_WINDOW,
    FHD_WINDOW_STRIDE,
    GaussianStats,
    compact_pairs,
    diversity,
    frechet_distance,
    gaussian_stats,
    mean_ci95,
    multimodal_distance,
    multimodality_of_pairs,
    multimodality_pairs,
    r_precision,
    window_features,
)
from both2hands.evaluation.motion_quality import AngularMotion, angular_motion, time_scores
from both2hands.evaluation.pose_metrics import hand_pose_l2, mpjre_6d_scaled, mpjre_degrees
from both2hands.evaluation.provenance import provenance
from both2hands.evaluation.references import (
    constant_shape_hands,
    mean_hand_pose,
    mean_pose_hands,
    most_common_requested_shape,
    restyled_hands,
    snapped_hands,
    static_template_hands,
)
from both2hands.evaluation.shape_requests import (
    ShapeRequest,
    requested_shape_accuracy,
    shape_requests,
)
from both2hands.geometry import axis_angle_to_matrix
from both2hands.motion import Motion

if TYPE_CHECKING:
    from both2hands.text import TextEncoder

__all__ = [
    "CLAIM_BASELINES",
    "METRICS",
    "REFERENCE_ROWS",
    "ROWS",
    "ProtocolConfig",
    "ProtocolResult",
    "format_table",
    "run_protocol",
]

REFERENCE_ROWS = (
    "wrong_text",
    "restyled",
    "static_template",
    "snapped",
    "most_common_shape",
    "mean_pose",
)
"""Rows that show what the metrics give hands that ignore the text, the body or time, and hands
that differ from the ground truth only as two draws of the data do (``restyled``)."""
ROWS = ("real", *GENERATED_ROWS, *REFERENCE_ROWS)
_FIXED_REFERENCES = ("restyled", "static_template", "snapped", "most_common_shape", "mean_pose")
"""Reference rows whose hands are the same in every replication: built and scored once."""
CLAIM_BASELINES = ("text_branch", "body_branch")
"""The paper's claim: the blended row (``both2hands``) beats each of these."""
_MM_SAMPLES_PER_CHUNK = 300  # MultiModality samples generated and embedded at a time
METRICS = (
    "r_precision_top1", "r_precision_top2", "r_precision_top3", "fid", "mm_dist", "diversity",
    "multimodality", "l2", "fhd", "mpjre_deg", "gesture_accuracy", "mpjre_6d_x57", "fhd_diversity",
    "jerk_ratio", "angular_acceleration_deg", "speed_wasserstein_deg", "windowed_fhd",
)  # fmt: skip
"""Reported per row: the eleven of results.json's first schema, the literature's 6D MPJRE, the
bilateral paper's Diversity, then motion over time: jerk ratio, mean angular acceleration
(degrees/frame²), angular-speed Wasserstein distance (degrees/frame) and windowed FHD."""
_HIGHER_IS_BETTER = frozenset(
    {"r_precision_top1", "r_precision_top2", "r_precision_top3", "gesture_accuracy"}
)
_LOWER_IS_BETTER = frozenset(
    {"fid", "mm_dist", "l2", "fhd", "mpjre_deg", "mpjre_6d_x57", "speed_wasserstein_deg",
     "windowed_fhd"}
)  # fmt: skip


@dataclass(frozen=True)
class ProtocolConfig:
    """What the protocol generates and how it scores it (defaults: the papers' full protocol).

    Attributes:
        split: the evaluated split of the synthetic dataset.
        max_clips: evaluate only the split's first clips (None: all).
        replications: independent repetitions (Guo et al.: 20).
        r_precision_batch: texts ranked against this many motions (32).
        diversity_pairs: pairs for Diversity (Guo et al.: 300).
        hand_diversity_pairs: pairs for the bilateral Diversity (Qi et al.: 500).
        mm_conditions, mm_samples, mm_pairs: MultiModality (Guo et al.: 100 conditions × 30
            samples, 10 pairs per condition).
        mm_replications: how many of the replications also measure MultiModality (None: all,
            as Guo et al.; 0: none). Default 5, enough for a t interval worth reading; at Guo
            et al.'s sizes it is most of a replication's time, even generating only the
            samples its pairs compare (about 15 of the 30 per condition).
        fhd_window, fhd_window_stride: the windows of the windowed FHD, in frames (32 frames,
            about a second at 30 fps, every 16).
        wrong_text: score the ``wrong_text`` row (each clip's text replaced by another clip's,
            blended with the replication's own body branch: a second text-branch sampling run
            per replication); False leaves it undefined.
        sampler, num_steps, guidance, blend_passes, precision, timing_temperature: generation,
            as ``Both2HandsPipeline``.
        seed: seeds text choices, batches, pairs and noise.
    """

    split: str = "test"
    max_clips: int | None = None
    replications: int = 20
    r_precision_batch: int = 32
    diversity_pairs: int = 300
    hand_diversity_pairs: int = 500
    mm_conditions: int = 100
    mm_samples: int = 30
    mm_pairs: int = 10
    mm_replications: int | None = 5
    fhd_window: int = FHD_WINDOW
    fhd_window_stride: int = FHD_WINDOW_STRIDE
    wrong_text: bool = True
    sampler: str = "dpm"
    num_steps: int | None = None
    guidance: float | None = None
    """None: the model's ``config.guidance``."""
    blend_passes: int = 3
    precision: str = "float32"
    """The denoisers' arithmetic, as ``Both2HandsPipeline.__call__``."""
    timing_temperature: float | None = None
    """None: the text denoiser's own (a model with timing bins)."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.guidance is not None:
            check_guidance(self.guidance)
        if self.timing_temperature is not None:
            check_timing_temperature(self.timing_temperature)
        check_precision(self.precision)
        if self.replications < 1:
            raise ValueError(f"replications must be at least 1, got {self.replications}.")
        if self.max_clips is not None and self.max_clips < self.r_precision_batch:
            # Checked here, not after a replication's sampling has run.
            raise ValueError(
                f"max_clips={self.max_clips}: R-precision ranks each text against "
                f"r_precision_batch={self.r_precision_batch} motions, so at least that many "
                "clips are needed."
            )
        if self.mm_conditions < 1 or self.mm_samples < 2 or self.mm_pairs < 1:
            raise ValueError(
                "MultiModality needs mm_conditions >= 1, mm_samples >= 2 and mm_pairs >= 1, got "
                f"{self.mm_conditions}, {self.mm_samples} and {self.mm_pairs}."
            )
        if self.mm_replications is not None and self.mm_replications < 0:
            raise ValueError(
                f"mm_replications must be 0 (no MultiModality) or more, got {self.mm_replications}."
            )
        if self.fhd_window < 2 or self.fhd_window_stride < 1:
            raise ValueError(
                "the windowed FHD needs fhd_window >= 2 and fhd_window_stride >= 1, got "
                f"{self.fhd_window} and {self.fhd_window_stride}."
            )

    @property
    def multimodality_replications(self) -> int:
        """Return how many replications measure MultiModality."""
        if self.mm_replications is None:
            return self.replications
        return min(self.mm_replications, self.replications)

    def quick(self) -> ProtocolConfig:
        """Return the ``--quick`` variant: 64 clips, 3 replications, MultiModality 16 × 8 in the
        first replication only, so without an interval (not at all with ``mm_replications=0``)."""
        return replace(
            self,
            max_clips=64,
            replications=min(self.replications, 3),
            mm_conditions=16,
            mm_samples=8,
            mm_replications=1 if self.mm_replications is None else min(self.mm_replications, 1),
        )


Entry = dict[str, float | None]


@dataclass(frozen=True)
class ProtocolResult:
    """The measured table: ``rows[row][metric] = {"mean": x, "ci95": y}`` (None where undefined).

    ``differences[baseline][metric]`` is the blended row minus ``baseline`` (a row of
    ``CLAIM_BASELINES``), per replication: ``{"mean", "ci95", "verdict"}``, the verdict one of
    ``better``, ``worse`` (metrics with a direction), ``higher``, ``lower``, ``within noise``
    (the interval contains zero), ``one replication`` (no interval) or ``not measured``.
    """

    rows: dict[str, dict[str, Entry]]
    config: ProtocolConfig
    info: dict[str, Any]
    differences: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Return the JSON document of ``results.json``."""
        return {
            "rows": self.rows,
            "paired_differences": self.differences,
            "config": asdict(self.config),
            **self.info,
        }


@dataclass(frozen=True)
class _Reference:
    motion: GaussianStats
    hands: GaussianStats
    windows: GaussianStats  # window_features of the hand-autoencoder codes


@dataclass(frozen=True)
class _Truth:
    """What the time metrics compare every row with: the evaluated clips' own ground truth."""

    rotations: torch.Tensor  # (total frames, 30, 3, 3) local hand rotations (L2, MPJRE)
    motion: AngularMotion  # joint angular speeds and mean acceleration (time scores)


@dataclass(frozen=True)
class _Row:
    """What a row's scores read of its hands (one sample per clip), and the scores that depend
    on nothing else: not on the texts, batches or pairs of a replication."""

    motion: torch.Tensor  # (clips, embed_dim) unit motion embeddings
    hand_means: torch.Tensor  # (clips, 2 * autoencoder_latent) FHD features averaged over frames
    paired: dict[str, float]  # fid, l2, fhd, mpjre_deg, gesture_accuracy, ..., windowed_fhd


@dataclass(frozen=True)
class _Scorer:
    """Scores hands put on the evaluated clips' bodies (``row``)."""

    evaluator: HandMotionEvaluator
    reference: _Reference
    clips: list[Motion]
    requests: list[ShapeRequest]
    truth: _Truth
    window: int
    stride: int

    def row(self, hand_poses: list[np.ndarray]) -> _Row:
        """Return the ``_Row`` of hands ``(frames, 30, 3)``, one per clip, on the clips' bodies."""
        evaluator, reference, truth = self.evaluator, self.reference, self.truth
        motions = [clip.with_hands(pose) for clip, pose in zip(self.clips, hand_poses, strict=True)]
        features = evaluator.features(motions)
        rotations = _rotations(hand_poses)
        motion = evaluator.embed_features([f.retrieval for f in features])
        hands = [evaluator.hand_features(f.hands_local) for f in features]
        windows = np.concatenate([window_features(h, self.window, self.stride) for h in hands])
        paired = {
            "fid": frechet_distance(gaussian_stats(motion), reference.motion),
            "l2": hand_pose_l2(rotations, truth.rotations),
            "fhd": frechet_distance(gaussian_stats(torch.cat(hands)), reference.hands),
            "mpjre_deg": mpjre_degrees(rotations, truth.rotations),
            "gesture_accuracy": requested_shape_accuracy(hand_poses, self.requests),
            "mpjre_6d_x57": mpjre_6d_scaled(rotations, truth.rotations),
            **time_scores(hand_poses, truth.motion),
            "windowed_fhd": frechet_distance(gaussian_stats(windows), reference.windows),
        }
        return _Row(motion, torch.stack([h.mean(0) for h in hands]), paired)


@dataclass(frozen=True)
class _Split:
    clips: list[Motion]
    requests: list[ShapeRequest]
    scorer: _Scorer
    real: _Row  # scored once: the ground truth is the same in every replication
    references: dict[str, _Row]  # the _FIXED_REFERENCES, scored once
    most_common_shape: str  # the train split's commonest requested shape


def _load_split(
    folder: Path,
    evaluator: HandMotionEvaluator,
    reference: _Reference,
    config: ProtocolConfig,
) -> _Split:
    from both2hands.motion.synthetic.store import read_split

    data = read_split(folder, config.split)
    records = data.records[: config.max_clips]
    if len(records) < config.r_precision_batch:
        raise ValueError(
            f"{folder}: split {config.split!r} has {len(records)} clips; R-precision ranks each "
            f"text against {config.r_precision_batch} motions, so at least that many are needed."
        )
    clips = [data.clip(k, f"{folder}#{record['index']}") for k, record in enumerate(records)]
    requests = shape_requests(records, clips)
    hand_poses = [clip.hand_pose for clip in clips]
    truth = _Truth(_rotations(hand_poses), angular_motion(hand_poses))
    scorer = _Scorer(
        evaluator, reference, clips, requests, truth, config.fhd_window, config.fhd_window_stride
    )
    train = read_split(folder, "train")
    shape = most_common_requested_shape(train.records)
    hands = {
        "restyled": restyled_hands(records, clips[0].fps, seed=config.seed),
        "static_template": static_template_hands(records, clips),
        "snapped": snapped_hands(clips),
        "most_common_shape": constant_shape_hands(clips, shape),
        "mean_pose": mean_pose_hands(clips, mean_hand_pose(train.arrays["hand_pose"])),
    }
    return _Split(
        clips=clips,
        requests=requests,
        scorer=scorer,
        real=scorer.row(hand_poses),
        references={row: scorer.row(hands[row]) for row in _FIXED_REFERENCES},
        most_common_shape=shape,
    )


def _rotations(hand_poses: list[np.ndarray]) -> torch.Tensor:
    return axis_angle_to_matrix(torch.from_numpy(np.concatenate(hand_poses)))


def _reference(
    folder: Path, config: ProtocolConfig, evaluator: HandMotionEvaluator
) -> tuple[_Reference, list[str]]:
    from both2hands.motion.synthetic import read_manifest
    from both2hands.motion.synthetic.store import load_synthetic_split

    split = config.split
    splits = [name for name in read_manifest(folder)["splits"] if name not in ("train", split)]
    clips = [clip for name in splits for clip in load_synthetic_split(folder, name)]
    if len(clips) < 2:
        raise ValueError(f"{folder}: no reference clips outside 'train' and {split!r} for FID/FHD.")
    features = evaluator.features(clips)
    motion = evaluator.embed_features([f.retrieval for f in features])
    hands = [evaluator.hand_features(f.hands_local) for f in features]
    windows = np.concatenate(
        [window_features(h, config.fhd_window, config.fhd_window_stride) for h in hands]
    )
    reference = _Reference(
        gaussian_stats(motion), gaussian_stats(torch.cat(hands)), gaussian_stats(windows)
    )
    return reference, splits


@dataclass(frozen=True)
class _Context:
    """Everything a replication reads: the networks, the evaluated split, the reference."""

    model: LoadedModel
    evaluator: HandMotionEvaluator
    model_text_encoder: TextEncoder  # the one the model was trained on
    split: _Split
    reference: _Reference
    reference_splits: list[str]
    config: ProtocolConfig


def _open(
    checkpoint: str | Path,
    data_dir: str | Path,
    evaluator_dir: str | Path | None,
    config: ProtocolConfig,
) -> _Context:
    folder = Path(data_dir)
    model = load_model_folder(checkpoint)
    if config.guidance is None:  # recorded as the scale actually used
        config = replace(config, guidance=model.config.guidance)
    evaluator = HandMotionEvaluator.load(evaluator_dir)
    if model.config.text_encoder == evaluator.config.text_encoder:
        model_text_encoder = evaluator.text_encoder  # one encoder, one cache
    else:
        from both2hands.text import CachedTextEncoder, build_text_encoder

        model_text_encoder = CachedTextEncoder(build_text_encoder(model.config.text_encoder))
    reference, reference_splits = _reference(folder, config, evaluator)
    split = _load_split(folder, evaluator, reference, config)
    # Every text a replication can draw, encoded once: the model's input first, because a
    # shared cache keeps its sentence row for the evaluator as well.
    candidates = list(dict.fromkeys(text for clip in split.clips for text in clip.texts["hand"]))
    model.networks["text_denoiser"].encode_text(model_text_encoder, candidates)
    evaluator.embed_texts(candidates)
    return _Context(
        model=model,
        evaluator=evaluator,
        model_text_encoder=model_text_encoder,
        split=split,
        reference=reference,
        reference_splits=reference_splits,
        config=config,
    )


def _score(
    context: _Context, row: _Row, text_embeddings: torch.Tensor, seed: list[int]
) -> dict[str, float]:
    """Return every metric but MultiModality of a row.

    ``seed`` seeds the R-precision batches and the diversity pairs; the same seed for every row
    of a replication makes the rows see the same batches and pairs.
    """
    config = context.config
    rng = np.random.default_rng(seed)
    top = r_precision(text_embeddings, row.motion, rng, batch_size=config.r_precision_batch)
    return {
        "r_precision_top1": top[0],
        "r_precision_top2": top[1],
        "r_precision_top3": top[2],
        "mm_dist": multimodal_distance(text_embeddings, row.motion),
        "diversity": diversity(row.motion, rng, config.diversity_pairs),
        "fhd_diversity": diversity(row.hand_means, rng, config.hand_diversity_pairs),
        **row.paired,
    }


def _generated_row(context: _Context, hand_poses: list[np.ndarray]) -> _Row:
    """Return the ``_Row`` of generated hands ``(frames, 30, 3)``, one per clip of the split."""
    return context.split.scorer.row(hand_poses)


def _generate(
    context: _Context,
    texts: list[str],
    rows: np.ndarray,
    samples: int,
    seed: int,
    body_branch: GlobalRows | None = None,
) -> GlobalRows:
    """Return ``generate_global_rows`` for the split's clips ``rows`` with their ``texts``
    (blended with ``body_branch``'s body branch, for the same clips, where given)."""
    config = context.config
    return generate_global_rows(
        context.model,
        context.model.networks["text_denoiser"].encode_text(
            context.model_text_encoder, [texts[k] for k in rows]
        ),
        [Condition(context.split.clips[k], texts[k]) for k in rows],
        num_samples=samples,
        sampler=config.sampler,
        num_steps=config.num_steps,
        seed=seed,
        guidance=config.guidance,
        blend_passes=config.blend_passes,
        precision=config.precision,
        body_branch=None if body_branch is None else [h.body_branch for h in body_branch.hands],
        timing_temperature=config.timing_temperature,
    )


def _multimodality(
    context: _Context, texts: list[str], rng: np.random.Generator
) -> dict[str, float]:
    """Return each generated row's MultiModality over ``mm_conditions`` random conditions.

    The pairs are drawn first and only the samples they compare are generated: about 15 of
    Guo et al.'s 30 per condition for 10 pairs, with the same distribution of the metric
    (``multimodality_pairs``). Samples are generated and embedded a few hundred at a time, so
    memory does not grow with ``mm_conditions × mm_samples``.
    """
    config, clips = context.config, context.split.clips
    chosen = rng.choice(len(clips), size=min(config.mm_conditions, len(clips)), replace=False)
    pairs = multimodality_pairs(len(chosen), config.mm_samples, rng, config.mm_pairs)
    used, pairs = compact_pairs(pairs)  # the sample slots the pairs read, and pairs into them
    counts = [len(slots) for slots in used]
    requests = np.repeat(chosen, counts)  # one generation per used slot
    embedded: dict[str, list[torch.Tensor]] = {row: [] for row in GENERATED_ROWS}
    for first in range(0, len(requests), _MM_SAMPLES_PER_CHUNK):
        part = requests[first : first + _MM_SAMPLES_PER_CHUNK]
        samples = _generate(context, texts, part, 1, int(rng.integers(2**31)))
        for row in GENERATED_ROWS:
            local = samples.local(context.model, row)
            motions = [clips[k].with_hands(poses[0]) for k, poses in zip(part, local, strict=True)]
            embedded[row].append(context.evaluator.embed_motions(motions))
    bounds = np.cumsum(counts)[:-1]
    return {
        row: multimodality_of_pairs(np.split(torch.cat(parts).numpy(), bounds), pairs)
        for row, parts in embedded.items()
    }


def _derangement(count: int, rng: np.random.Generator) -> np.ndarray:
    """Return ``other`` ``(count,)``: a random permutation with ``other[k] != k`` for every k.

    Built as one random cycle through all indices, so any count of at least 2 works at once.
    """
    if count < 2:
        raise ValueError(f"wrong_text needs at least 2 clips to swap texts between, got {count}.")
    order = rng.permutation(count)
    other = np.empty(count, dtype=np.int64)
    other[order] = np.roll(order, -1)
    return other


def _replicate(
    context: _Context, replication: int, with_multimodality: bool
) -> dict[str, dict[str, float]]:
    """Return one replication's scores ``{row: {metric: value}}``."""
    config, split = context.config, context.split
    clips = split.clips
    rng = np.random.default_rng([config.seed, replication])
    texts = [clip.texts["hand"][rng.integers(len(clip.texts["hand"]))] for clip in clips]
    text_embeddings = context.evaluator.embed_texts(texts)
    everyone = np.arange(len(clips))
    noise_seed = int(rng.integers(2**31))
    generated = _generate(context, texts, everyone, 1, noise_seed)
    rows = {"real": split.real}
    rows.update(
        {
            row: _generated_row(context, [p[0] for p in generated.local(context.model, row)])
            for row in GENERATED_ROWS
        }
    )
    if config.wrong_text:
        # Its own stream, so the other rows draw what they drew before this row existed. The
        # body branch is the one just sampled: only the text, and the text branch's noise, differ.
        other = _derangement(len(clips), np.random.default_rng([config.seed, replication, 2]))
        wrong_texts = [texts[k] for k in other]
        wrong = _generate(context, wrong_texts, everyone, 1, noise_seed, body_branch=generated)
        hands = wrong.local(context.model, "both2hands")
        rows["wrong_text"] = _generated_row(context, [poses[0] for poses in hands])
    rows.update(split.references)
    scores = {
        row: _score(context, scored, text_embeddings, [config.seed, replication, 1])
        for row, scored in rows.items()
    }
    if with_multimodality:
        for row, value in _multimodality(context, texts, rng).items():
            scores[row]["multimodality"] = value
    return scores


def _summarise(values: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, Entry]]:
    rows: dict[str, dict[str, Entry]] = {}
    for row in ROWS:
        rows[row] = {}
        for metric in METRICS:
            samples = [s[row][metric] for s in values if row in s and metric in s[row]]
            mean, ci95 = mean_ci95(samples) if samples else (None, None)
            rows[row][metric] = {"mean": mean, "ci95": ci95}
    return rows


def _verdict(metric: str, mean: float, ci95: float | None) -> str:
    """Return what a difference (blended minus a baseline) with its interval says."""
    if ci95 is None:
        return "one replication"
    if abs(mean) <= ci95:
        return "within noise"
    if metric in _HIGHER_IS_BETTER:
        return "better" if mean > 0 else "worse"
    if metric in _LOWER_IS_BETTER:
        return "better" if mean < 0 else "worse"
    return "higher" if mean > 0 else "lower"


def _paired_differences(
    values: list[dict[str, dict[str, float]]],
) -> dict[str, dict[str, dict[str, Any]]]:
    """Return ``{baseline: {metric: {"mean", "ci95", "verdict"}}}`` of the blended row minus
    each of ``CLAIM_BASELINES``, replication by replication (the rows of a replication share
    their noise, texts, batches and pairs, so the paired interval is the narrow one)."""
    differences: dict[str, dict[str, dict[str, Any]]] = {}
    for baseline in CLAIM_BASELINES:
        differences[baseline] = {}
        for metric in METRICS:
            samples = [
                s["both2hands"][metric] - s[baseline][metric]
                for s in values
                if metric in s["both2hands"] and metric in s[baseline]
            ]
            if not samples:
                entry = {"mean": None, "ci95": None, "verdict": "not measured"}
            else:
                mean, ci95 = mean_ci95(samples)
                entry = {"mean": mean, "ci95": ci95, "verdict": _verdict(metric, mean, ci95)}
            differences[baseline][metric] = entry
    return differences


def run_protocol(
    checkpoint: str | Path,
    data_dir: str | Path,
    evaluator_dir: str | Path | None = None,
    sampler: str | None = None,
    replications: int | None = None,
    quick: bool = False,
    out: str | Path | None = None,
    config: ProtocolConfig | None = None,
    log: Callable[[str], None] | None = print,
    resume: bool = False,
) -> ProtocolResult:
    """Return the protocol's table for a model folder on a synthetic dataset split.

    Args:
        checkpoint: a BOTH2Hands model folder (``config.json`` + safetensors).
        data_dir: a synthetic dataset folder (its records give the requested shapes).
        evaluator_dir: an evaluator folder (default: the one shipped with the package).
        sampler, replications: override ``config.sampler`` / ``config.replications``.
        quick: use ``config.quick()`` (a smoke test of a couple of minutes, not paper figures).
        out: where to write ``results.json`` (atomically); None writes nothing.
        config: the other protocol settings (default: the full protocol on ``test``).
        log: where progress lines and the final table go (None: silent).
        resume: read the replications an interrupted (or shorter) earlier run with the same
            settings, model, data and evaluator kept beside ``out`` (``<out>.partial/``), and
            compute only the rest. Every run with ``out`` keeps each replication there as it
            finishes and removes them once ``out`` is written.

    Under ``torchrun`` or ``accelerate launch`` the replications are shared out: replication
    ``k`` runs in process ``k mod num_processes``, the scores are gathered, and the main process
    prints the table and writes ``out``. Each replication draws from its own seed, so the table
    is the one a single process computes.
    """
    started = time.perf_counter()
    config = config or ProtocolConfig()
    overrides = {"sampler": sampler, "replications": replications}
    config = replace(config, **{k: v for k, v in overrides.items() if v is not None})
    config = config.quick() if quick else config
    if resume and out is None:
        raise ValueError("resume needs out: the finished replications are kept beside it.")
    say = log or _silent
    context = _open(checkpoint, data_dir, evaluator_dir, config)
    config = context.config  # with the model's guidance filled in
    sources = provenance(
        model=checkpoint, data=data_dir, evaluator=evaluator_dir or DEFAULT_EVALUATOR_PATH
    )
    kept = _KeptReplications(Path(out), config, sources) if out is not None else None
    setup_seconds = time.perf_counter() - started
    state = _process_state()
    shared = state.num_processes > 1

    def progress(line: str) -> None:
        if log is not None:
            log(f"[process {state.process_index}] {line}" if shared else line)

    if shared and state.is_main_process:
        say(
            f"{state.num_processes} processes: replication k runs in process k mod {state.num_processes}"
        )
    elif shared:
        say = _silent  # the table and the file are the main process's
    done: dict[int, tuple[dict, float, bool]] = {}  # replication: (values, seconds, resumed)
    for replication in range(state.process_index, config.replications, state.num_processes):
        clock = time.perf_counter()
        with_multimodality = replication < config.multimodality_replications
        earlier = kept.load(replication, with_multimodality) if kept and resume else None
        if earlier is not None:
            done[replication] = (earlier["values"], earlier["seconds"], True)
            progress(f"replication {replication + 1}/{config.replications} read from {kept.folder}")
            continue
        scores = _replicate(context, replication, with_multimodality)
        done[replication] = (scores, round(time.perf_counter() - clock, 1), False)
        if kept is not None:
            kept.save(replication, with_multimodality, *done[replication][:2])
        elapsed = time.perf_counter() - started
        progress(f"replication {replication + 1}/{config.replications} done ({elapsed:.0f} s)")
    if shared:
        from accelerate.utils import gather_object

        done = dict(gather_object(list(done.items())))
    order = range(config.replications)
    values = [done[replication][0] for replication in order]
    replication_seconds = [done[replication][1] for replication in order]
    resumed = [replication for replication in order if done[replication][2]]
    result = ProtocolResult(
        rows=_summarise(values),
        config=config,
        info={
            "checkpoint": str(checkpoint),
            "data": str(data_dir),
            "evaluator": str(evaluator_dir or DEFAULT_EVALUATOR_PATH),
            "quick": quick,
            "clips": len(context.split.clips),
            "shape_requests": len(context.split.requests),
            "reference_splits": context.reference_splits,
            "most_common_shape": context.split.most_common_shape,
            "mm_replications_run": config.multimodality_replications,
            "interval": "Student t, 95 %, over replications",
            "seconds": round(time.perf_counter() - started, 1),
            "setup_seconds": round(setup_seconds, 1),
            "replication_seconds": replication_seconds,
            "replication_values": values,
            "resumed_replications": resumed,
            "threads": torch.get_num_threads(),
            "processes": state.num_processes,
            "provenance": sources,
        },
        differences=_paired_differences(values),
    )
    say(format_table(result))
    if out is not None and state.is_main_process:
        _write_json(Path(out), result.to_json())
        kept.remove()
    return result


def _silent(line: str) -> None:
    pass


def _process_state() -> Any:
    """Return accelerate's state of this process: one process, or one of a ``torchrun`` /
    ``accelerate launch`` run (CPU processes, the ``gloo`` backend)."""
    from accelerate import PartialState

    return PartialState(cpu=True)


class _KeptReplications:
    """Each finished replication's scores, kept beside ``out`` until the whole run is written.

    ``<out>.partial/replication-NNN.json`` holds one replication's scores with a fingerprint of
    everything that decides them: the settings but the replication count, and the hashes of the
    model, data and evaluator. Replication ``k`` draws from its own seed ``(seed, k)``, so a run
    that resumes — or asks for more replications than an earlier run made — reads the
    replications already scored and computes only the others; a file with another fingerprint is
    refused, never mixed in.
    """

    def __init__(self, out: Path, config: ProtocolConfig, sources: dict[str, Any]) -> None:
        self.folder = out.with_name(out.name + ".partial")
        settings = {
            key: value
            for key, value in asdict(config).items()
            if key not in ("replications", "mm_replications")
            # unset, as before it existed: partial runs started then still resume
            and not (key == "timing_temperature" and value is None)
        }
        # Without the paths: the same files elsewhere are the same run.
        files = {
            name: {k: v for k, v in entry.items() if k != "path"}
            if isinstance(entry, dict)
            else entry
            for name, entry in sources.items()
        }
        identity = {"config": settings, "sources": files}
        text = json.dumps(identity, sort_keys=True, default=str)
        self.fingerprint = hashlib.sha256(text.encode()).hexdigest()

    def _path(self, replication: int) -> Path:
        return self.folder / f"replication-{replication:03d}.json"

    def load(self, replication: int, with_multimodality: bool) -> dict[str, Any] | None:
        path = self._path(replication)
        if not path.is_file():
            return None
        try:
            document = json.loads(path.read_text())
            fingerprint = document["fingerprint"]
            multimodality = document["with_multimodality"]
            if not isinstance(document["values"], dict) or document["seconds"] is None:
                raise TypeError("no scores")
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise ValueError(
                f"{path}: not a kept replication ({error}); remove it or run without resume."
            ) from None
        if fingerprint != self.fingerprint or multimodality != with_multimodality:
            raise ValueError(
                f"{path}: this replication was scored with other settings, model, data or "
                "evaluator; remove that folder or run without resume."
            )
        return document

    def save(
        self, replication: int, with_multimodality: bool, values: dict, seconds: float
    ) -> None:
        document = {
            "fingerprint": self.fingerprint,
            "replication": replication,
            "with_multimodality": with_multimodality,
            "seconds": seconds,
            "values": values,
        }
        self.folder.mkdir(parents=True, exist_ok=True)
        _write_json(self._path(replication), document)

    def remove(self) -> None:
        for path in self.folder.glob("replication-*.json"):
            path.unlink()
        for path in self.folder.glob(".replication-*"):
            path.unlink()
        if self.folder.is_dir() and not any(self.folder.iterdir()):
            self.folder.rmdir()


def _write_json(path: Path, document: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.partial-{os.getpid()}")
    temporary.write_text(json.dumps(document, indent=2) + "\n")
    os.replace(temporary, path)


_COLUMNS = (
    ("R@1", "r_precision_top1"), ("R@2", "r_precision_top2"), ("R@3", "r_precision_top3"),
    ("FID", "fid"), ("MM-Dist", "mm_dist"), ("Div", "diversity"), ("MModality", "multimodality"),
    ("L2", "l2"), ("FHD", "fhd"), ("MPJRE°", "mpjre_deg"), ("Gesture", "gesture_accuracy"),
)  # fmt: skip
_TIME_COLUMNS = (
    ("FHD", "fhd"), ("wFHD", "windowed_fhd"), ("Jerk×", "jerk_ratio"),
    ("Accel°/f²", "angular_acceleration_deg"), ("SpeedW°/f", "speed_wasserstein_deg"),
)  # fmt: skip
_LABELS = {
    "real": "Real",
    "text_branch": "Text branch only",
    "body_branch": "Body branch only",
    "both2hands": "BOTH2Hands",
    "wrong_text": "BOTH2Hands, wrong text",
    "restyled": "Restyled ground truth",
    "static_template": "Static template",
    "snapped": "Snapped to templates",
    "most_common_shape": "Most common shape",
    "mean_pose": "Mean pose",
}
_CLAIM_LABELS = {"text_branch": "− text branch", "body_branch": "− body branch"}


def _cell(entry: Entry) -> str:
    if entry["mean"] is None:
        return "-"
    if entry["ci95"] is None:
        return f"{entry['mean']:.3f}"
    return f"{entry['mean']:.3f}±{entry['ci95']:.3f}"


def _aligned(table: list[list[str]]) -> list[str]:
    widths = [max(len(line[column]) for line in table) for column in range(len(table[0]))]
    return [
        "  ".join(text.ljust(width) for text, width in zip(line, widths, strict=True)).rstrip()
        for line in table
    ]


def _label(result: ProtocolResult, row: str) -> str:
    shape = result.info.get("most_common_shape")
    if row == "most_common_shape" and shape:
        return f"{_LABELS[row]} ({shape})"
    return _LABELS[row]


def _rows_table(result: ProtocolResult, columns: tuple[tuple[str, str], ...]) -> list[str]:
    table = [["", *[name for name, _ in columns]]]
    table += [
        [_label(result, row), *[_cell(result.rows[row][key]) for _, key in columns]] for row in ROWS
    ]
    return _aligned(table)


def _claims_table(result: ProtocolResult) -> list[str]:
    def cell(entry: dict[str, Any]) -> str:
        if entry["mean"] is None:
            return "-"
        interval = "" if entry["ci95"] is None else f"±{entry['ci95']:.3f}"
        return f"{entry['mean']:+.3f}{interval} {entry['verdict']}"

    arrows = {**dict.fromkeys(_HIGHER_IS_BETTER, " ↑"), **dict.fromkeys(_LOWER_IS_BETTER, " ↓")}
    baselines = list(result.differences)
    table = [["", *[_CLAIM_LABELS[b] for b in baselines]]]
    seen = dict.fromkeys([*_COLUMNS, *_TIME_COLUMNS])  # FHD once
    for name, key in seen:
        table.append(
            [name + arrows.get(key, ""), *[cell(result.differences[b][key]) for b in baselines]]
        )
    return _aligned(table)


def format_table(result: ProtocolResult) -> str:
    """Return the paper-style tables of a result (mean±CI; '-' where undefined): the papers'
    metrics, motion over time, and the blended row minus each branch (the paper's claim)."""
    config = result.config
    header = (
        f"{config.split}: {result.info['clips']} clips, {config.replications} replications, "
        f"sampler {config.sampler}{'' if config.num_steps is None else f'-{config.num_steps}'}, "
        f"guidance {config.guidance:g}"
        + ("" if config.precision == "float32" else f", {config.precision}")
    )
    mm_runs = config.multimodality_replications
    if mm_runs == 0:
        multimodality = "MultiModality not measured"
    else:
        multimodality = (
            f"MultiModality in {mm_runs} of {config.replications} replications "
            f"({config.mm_conditions} conditions × {config.mm_samples} samples)"
            + (", no interval" if mm_runs == 1 else "")
        )
    note = f"± is the Student-t 95 % interval over replications; {multimodality}"
    if result.info.get("quick"):
        note += "; --quick: a smoke test, not paper figures"
    time_title = (
        "Motion over time (jerk ratio and angular speed against each clip's ground truth; "
        f"FHD per frame, wFHD over {config.fhd_window}-frame windows every "
        f"{config.fhd_window_stride}):"
    )
    lines = [header, note, *_rows_table(result, _COLUMNS), "", time_title]
    lines += _rows_table(result, _TIME_COLUMNS)
    if result.differences:
        lines += [
            "",
            "The paper's claim that blending beats each branch: BOTH2Hands minus the branch, "
            "paired by replication (↑/↓: higher/lower is better):",
            *_claims_table(result),
        ]
    return "\n".join(lines)
