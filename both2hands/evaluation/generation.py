"""Batched generation of the protocol's rows: text branch, body branch and blended BOTH2Hands.

``Both2HandsPipeline`` serves one request at a time and returns only its final output; the
protocol needs hundreds of conditions and each branch's own result. This module runs the same
steps as the pipeline (``sample_branches`` → ``project_normalized`` → ``blend``, windows
cross-faded back together) on windows of many clips at once, padded to a common length with a
padding mask, and keeps all three outputs of one shared sampling run:

- ``text_branch``: the text-to-hand sample ``x_T`` projected onto the body (``X_T``, eq. 8);
- ``body_branch``: the body-to-hand sample ``X_B``;
- ``both2hands``: ``X_B`` blended with ``X_T`` (the pipeline's output).

``generate_global_rows`` keeps them as global hands; given a previous run's body branch
(``body_branch``) it blends new texts with those hands instead of sampling the body branch
again, which is how the protocol's ``wrong_text`` row reuses the main run's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from both2hands.checkpoint import LoadedModel
from both2hands.evaluation.features import motions_features
from both2hands.generation import (
    GENERATED_ROWS,
    HandRequest,
    HandRows,
    SamplingSettings,
    generate_hands,
    local_hand_pose,
)
from both2hands.motion import Motion

__all__ = ["GENERATED_ROWS", "Condition", "GlobalRows", "generate_global_rows", "generate_rows"]


@dataclass(frozen=True)
class Condition:
    """One generation request: a real clip's body and one description of its hands."""

    motion: Motion
    text: str


@dataclass(frozen=True)
class GlobalRows:
    """The rows of one ``generate_global_rows`` run, as physical global hands."""

    hands: list[HandRows]
    """Per condition, each run row ``(samples, frames, 30, 9)`` in the clip's own frame."""
    bodies: list[torch.Tensor]
    """Per condition, the body ``C_B`` ``(frames, 22, 9)`` the hands were generated on."""

    def local(self, model: LoadedModel, row: str) -> list[np.ndarray]:
        """Return ``row``'s hands as local axis-angle ``(samples, frames, 30, 3)``, float64, per
        condition (SMPL-H joints 22–51, within the model's joint limits)."""
        return [
            local_hand_pose(model, getattr(hands, row), body).numpy()
            for hands, body in zip(self.hands, self.bodies, strict=True)
        ]


def generate_rows(
    model: LoadedModel,
    text_embeddings: torch.Tensor,
    conditions: Sequence[Condition],
    **settings: Any,
) -> dict[str, list[np.ndarray]]:
    """Return, per row of ``GENERATED_ROWS``, each condition's hands ``(samples, frames, 30, 3)``:
    ``generate_global_rows`` with the same arguments, every row as local axis-angle (SMPL-H
    joints 22–51), float64, one array per condition in ``conditions`` order, for the clip's own
    body."""
    rows = generate_global_rows(model, text_embeddings, conditions, **settings)
    return {row: rows.local(model, row) for row in GENERATED_ROWS}


def generate_global_rows(
    model: LoadedModel,
    text_embeddings: torch.Tensor,
    conditions: Sequence[Condition],
    num_samples: int = 1,
    sampler: str = "dpm",
    num_steps: int | None = None,
    seed: int = 0,
    guidance: float | None = None,
    blend_passes: int = 3,
    batch_size: int = 32,
    precision: str = "float32",
    noise: str = "batch",
    body_branch: Sequence[torch.Tensor] | None = None,
    timing_temperature: float | None = None,
) -> GlobalRows:
    """Return every condition's rows (``GENERATED_ROWS``) as physical global hands.

    Args:
        model: a loaded BOTH2Hands model folder.
        text_embeddings: ``(conditions, ...)`` the text denoiser's input for each condition's text
            (``HandDenoiser.encode_text``).
        conditions: clips at the model's frame rate, each with the text to generate for.
        num_samples: samples per condition (MultiModality needs several).
        sampler, num_steps, guidance, blend_passes, precision, timing_temperature: as
            ``Both2HandsPipeline.__call__`` (``guidance`` None: the model's ``config.guidance``;
            ``timing_temperature`` None: the text denoiser's own).
        seed: seeds all noise; the same arguments give the same hands.
        batch_size: windows × samples sampled in one batch (32 was the fastest of 16–256 on
            the 2-core CPU with the default model).
        noise: ``"batch"`` (the protocol's one stream) or ``"request"`` (each condition the noise
            a pipeline call for it alone draws); see ``both2hands.generation``.
        body_branch: per condition, a previous run's body branch ``(samples, frames, 30, 9)``
            (``GlobalRows.hands[k].body_branch``) to blend with instead of sampling the body
            branch; the body-to-hand denoiser is then not run, and the texts' noise is drawn as
            a text-only run draws it (with ``noise="batch"``, not what a run that samples both
            branches gave its text branch).
    """
    config = model.config
    for condition in conditions:
        if condition.motion.fps != config.fps:
            raise ValueError(
                f"{condition.motion.source}: {condition.motion.fps} fps; the model runs at "
                f"{config.fps} fps (resample the evaluation clips first)."
            )
    if body_branch is not None and len(body_branch) != len(conditions):
        raise ValueError(
            f"body_branch: one tensor per condition, got {len(body_branch)} for "
            f"{len(conditions)} conditions."
        )
    features = motions_features([condition.motion for condition in conditions], model.skeleton)
    bodies = [clip.body_global for clip in features]
    requests = [
        HandRequest(
            body=body,
            text=text_embeddings[index : index + 1],
            up_axis=condition.motion.up_axis,
            body_denoiser=body_branch is None,
            branch_hands=None if body_branch is None else body_branch[index],
        )
        for index, (body, condition) in enumerate(zip(bodies, conditions, strict=True))
    ]
    settings = SamplingSettings(
        sampler, num_steps, guidance, blend_passes, precision, timing_temperature=timing_temperature
    )
    hands = generate_hands(model, requests, num_samples, settings, seed, noise, batch_size)
    return GlobalRows(hands, bodies)
