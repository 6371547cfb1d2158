"""Batched generation of the protocol's rows: text branch, body branch and blended BOTH2Hands.

``Both2HandsPipeline`` serves one request at a time and returns only its final output; the
protocol needs hundreds of conditions and each branch's own result. This module runs the same
steps as the pipeline (``sample_branches`` → ``project_normalized`` → ``blend``, windows
cross-faded back together) on windows of many clips at once, padded to a common length with a
padding mask, and keeps all three outputs of one shared sampling run:

- ``text_branch``: the text-to-hand sample ``x_T`` projected onto the body (``X_T``, eq. 8);
- ``body_branch``: the body-to-hand sample ``X_B``;
- ``both2hands``: ``X_B`` blended with ``X_T`` (the pipeline's output).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from both2hands.checkpoint import LoadedModel
from both2hands.diffusion import MotionDiffusion
from both2hands.evaluation.features import motions_features
from both2hands.geometry import (
    HAND_JOINTS,
    PARENTS,
    inverse_kinematics,
    matrix_to_axis_angle,
    rot6d_to_matrix,
)
from both2hands.motion import Motion
from both2hands.pipeline import _OVERLAP, _crossfade, _window_starts
from both2hands.projection import blender_text_input, project_normalized
from both2hands.sampling import blend, sample_branches

__all__ = ["GENERATED_ROWS", "Condition", "generate_rows"]

GENERATED_ROWS = ("text_branch", "body_branch", "both2hands")


@dataclass(frozen=True)
class Condition:
    """One generation request: a real clip's body and one description of its hands."""

    motion: Motion
    text: str


@dataclass(frozen=True)
class _Window:
    condition: int
    start: int
    length: int


def _local_hand_pose(hands: torch.Tensor, body: torch.Tensor) -> np.ndarray:
    """Return local hand axis-angle ``(samples, frames, 30, 3)`` of global hands.

    ``hands`` is ``(samples, frames, 30, 9)``; ``body`` is the physical ``C_B`` ``(frames, 22, 9)``
    whose wrists the hand rotations are made relative to. Global hand positions are dropped: FK
    of the result recomputes them, as in the pipeline.
    """
    body_rotations = rot6d_to_matrix(body[..., 3:].double()).expand(hands.shape[0], -1, -1, -1, -1)
    full = torch.cat((body_rotations, rot6d_to_matrix(hands[..., 3:].double())), dim=-3)
    local = inverse_kinematics(full, PARENTS)[..., HAND_JOINTS, :, :]
    return matrix_to_axis_angle(local).numpy()


def _pad_windows(windows: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Return windows ``(frames_i, 22, 9)`` padded by repeating their last frame, and the mask.

    The mask ``(n, frames)`` is True at padding frames, or None when no window needed padding.
    """
    length = max(window.shape[0] for window in windows)
    indices = [torch.arange(length).clamp(max=window.shape[0] - 1) for window in windows]
    padded = torch.stack([window[index] for window, index in zip(windows, indices, strict=True)])
    mask = torch.stack([torch.arange(length) >= window.shape[0] for window in windows])
    return padded, (mask if mask.any() else None)


def generate_rows(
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
) -> dict[str, list[np.ndarray]]:
    """Return, per row of ``GENERATED_ROWS``, each condition's hands ``(samples, frames, 30, 3)``.

    Args:
        model: a loaded BOTH2Hands model folder.
        text_embeddings: ``(conditions, dim)`` the model's text encoder applied to each text.
        conditions: clips at the model's frame rate, each with the text to generate for.
        num_samples: samples per condition (MultiModality needs several).
        sampler, num_steps, guidance, blend_passes, precision: as ``Both2HandsPipeline.__call__``
            (``guidance`` None: the model's ``config.guidance``).
        seed: seeds all noise; the same arguments give the same hands.
        batch_size: windows × samples sampled in one batch (32 was the fastest of 16–256 on
            the 2-core CPU with the default model).

    The hands are local axis-angle (SMPL-H joints 22–51), float64, one array per condition in
    ``conditions`` order, for the clip's own body.
    """
    config, networks, stats = model.config, model.networks, model.stats
    guidance = config.guidance if guidance is None else guidance
    for condition in conditions:
        if condition.motion.fps != config.fps:
            raise ValueError(
                f"{condition.motion.source}: {condition.motion.fps} fps; the model runs at "
                f"{config.fps} fps (resample the evaluation clips first)."
            )
    features = motions_features([condition.motion for condition in conditions], model.skeleton)
    bodies = [clip.body_global for clip in features]
    windows = [
        _Window(index, start, min(config.window, body.shape[0]))
        for index, body in enumerate(bodies)
        for start in _window_starts(body.shape[0], config.window, min(_OVERLAP, config.window // 4))
    ]
    windows.sort(key=lambda window: -window.length)  # similar lengths share a batch
    diffusion = MotionDiffusion(config.diffusion)
    generator = torch.Generator().manual_seed(seed)
    per_batch = max(1, batch_size // num_samples)
    outputs: dict[tuple[int, int], dict[str, torch.Tensor]] = {}
    for first in range(0, len(windows), per_batch):
        chunk = windows[first : first + per_batch]
        body, padding = _pad_windows(
            [bodies[w.condition][w.start : w.start + w.length] for w in chunk]
        )
        body = stats["body"].normalize(body).repeat_interleave(num_samples, dim=0)
        padding = None if padding is None else padding.repeat_interleave(num_samples, dim=0)
        text = text_embeddings[[w.condition for w in chunk]].repeat_interleave(num_samples, dim=0)
        samples = sample_branches(
            diffusion,
            (body.shape[0], body.shape[1], 30, 9),
            body_denoiser=networks["body_denoiser"],
            body=body,
            text_denoiser=networks["text_denoiser"],
            text=text,
            sampler=sampler,
            num_steps=num_steps,
            guidance=guidance,
            clamp=config.clamp,
            padding_mask=padding,
            generator=generator,
            precision=precision,
        )
        with torch.inference_mode():
            projected = project_normalized(samples.hands_local, body, stats, model.skeleton)
            text_input = blender_text_input(samples.hands_local, projected, config.hand_projection)
            blended = blend(
                networks["blender"], samples.hands_body, text_input, blend_passes, padding
            )
        rows = {"text_branch": projected, "body_branch": samples.hands_body, "both2hands": blended}
        for row, hands in rows.items():
            physical = (
                stats["hands_global"].denormalize(hands).unflatten(0, (len(chunk), num_samples))
            )
            for window, result in zip(chunk, physical, strict=True):
                outputs.setdefault((window.condition, window.start), {})[row] = result[
                    :, : window.length
                ]
    return _assemble(outputs, bodies, config.window)


def _assemble(
    outputs: dict[tuple[int, int], dict[str, torch.Tensor]],
    bodies: list[torch.Tensor],
    window: int,
) -> dict[str, list[np.ndarray]]:
    """Return each condition's windows cross-faded into whole clips, as local axis-angle."""
    result: dict[str, list[np.ndarray]] = {row: [] for row in GENERATED_ROWS}
    for index, body in enumerate(bodies):
        starts = sorted(start for condition, start in outputs if condition == index)
        for row in GENERATED_ROWS:
            stacked = torch.stack([outputs[(index, start)][row] for start in starts])
            hands = _crossfade(stacked, starts, body.shape[0], window)
            result[row].append(_local_hand_pose(hands, body))
    return result
