"""The two training objectives of BOTH2Hands as modules whose forward returns the loss.

Wrapping each objective in an ``nn.Module`` lets ``accelerate`` wrap it for data parallelism as a
whole. All random draws (timesteps, noise, condition dropout) are made by the caller from a
step-seeded generator and passed in, so a step is a pure function of the weights and the step
number: resuming, and splitting a global batch over processes, reproduce the same run.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.models import CrossAttentionBlender, HandDenoiser
from both2hands.models.denoiser import activity_bins
from both2hands.projection import project_normalized
from both2hands.training.config import TEMPORAL_NORMS, BlendLossConfig
from both2hands.training.data import FeatureBatch

__all__ = [
    "TEMPORAL_NORMS",
    "NoiseDraw",
    "Stage1Objective",
    "Stage2Objective",
    "masked_difference_l1",
    "masked_l1",
    "summary_l1",
    "temporal_l1",
    "timing_cross_entropy",
    "true_timing",
]


def masked_l1(
    prediction: torch.Tensor,
    target: torch.Tensor,
    padding: torch.Tensor,
    sample_weight: torch.Tensor | None = None,
    norm: str = "l1",
) -> torch.Tensor:
    """Return the mean absolute error over real frames; ``padding`` ``(batch, frames)`` is True at padding.

    With ``sample_weight`` ``(batch,)`` each sample's errors are scaled by its weight before the
    mean (which still divides by the number of real entries). ``norm="l2"``: the mean squared
    error instead.
    """
    valid = (~padding).to(prediction.dtype)[:, :, None, None]
    difference = prediction - target
    error = (difference.square() if norm == "l2" else difference.abs()) * valid
    if sample_weight is not None:
        error = error * sample_weight.to(error.dtype)[:, None, None, None]
    return error.sum() / (valid.sum() * prediction.shape[2] * prediction.shape[3]).clamp_min(1.0)


def masked_difference_l1(
    prediction: torch.Tensor,
    target: torch.Tensor,
    padding: torch.Tensor,
    order: int,
    sample_weight: torch.Tensor | None = None,
    norm: str = "l1",
) -> torch.Tensor:
    """Return the mean absolute error of ``order``-th differences over the frame axis.

    ``prediction`` and ``target`` are ``(batch, frames, joints, 9)``; a difference counts only
    where all the frames it spans are real (``padding`` ``(batch, frames)`` True at padding);
    ``sample_weight`` and ``norm`` as in ``masked_l1``.
    """
    real = ~padding
    for _ in range(order):
        prediction = prediction[:, 1:] - prediction[:, :-1]
        target = target[:, 1:] - target[:, :-1]
        real = real[:, 1:] & real[:, :-1]
    return masked_l1(prediction, target, ~real, sample_weight, norm)


def temporal_l1(
    prediction: torch.Tensor,
    target: torch.Tensor,
    padding: torch.Tensor,
    velocity: float,
    acceleration: float,
    sample_weight: torch.Tensor | None = None,
    norm: str = "l1",
) -> torch.Tensor | None:
    """Return ``velocity`` × the first-difference L1 + ``acceleration`` × the second-difference
    L1 of ``prediction`` against ``target``, or None when both weights are 0; ``sample_weight``
    and ``norm`` (``l2``: squared errors) as in ``masked_l1``."""
    if norm not in TEMPORAL_NORMS:
        raise ValueError(f"norm must be one of {', '.join(TEMPORAL_NORMS)}, got {norm!r}.")
    terms = [
        weight * masked_difference_l1(prediction, target, padding, order, sample_weight, norm)
        for order, weight in ((1, velocity), (2, acceleration))
        if weight
    ]
    return sum(terms) if terms else None


@dataclass(frozen=True)
class NoiseDraw:
    """The random inputs of one step; the two branches draw timesteps independently (official code)."""

    timesteps_body: torch.Tensor
    timesteps_text: torch.Tensor
    noise_body: torch.Tensor
    noise_text: torch.Tensor
    drop_text: torch.Tensor

    @classmethod
    def draw(
        cls,
        batch: FeatureBatch,
        diffusion: MotionDiffusion,
        drop_probability: float,
        generator: torch.Generator,
    ) -> NoiseDraw:
        """Return draws for ``batch`` from ``generator``."""
        size = batch.hands_global.shape[0]
        steps = diffusion.num_train_timesteps
        return cls(
            timesteps_body=torch.randint(0, steps, (size,), generator=generator),
            timesteps_text=torch.randint(0, steps, (size,), generator=generator),
            noise_body=torch.randn(batch.hands_global.shape, generator=generator),
            noise_text=torch.randn(batch.hands_local.shape, generator=generator),
            drop_text=torch.rand(size, generator=generator) < drop_probability,
        )

    def slice(self, part: slice) -> NoiseDraw:
        """Return the draws of samples ``part`` (this process's share of the global batch)."""
        return NoiseDraw(*(getattr(self, name)[part] for name in self.__dataclass_fields__))

    def to(self, device: torch.device | str) -> NoiseDraw:
        """Return the draws on ``device``."""
        return NoiseDraw(*(getattr(self, name).to(device) for name in self.__dataclass_fields__))


def _denoise_both(
    body_denoiser: HandDenoiser,
    text_denoiser: HandDenoiser,
    diffusion: MotionDiffusion,
    batch: FeatureBatch,
    text: torch.Tensor,
    draw: NoiseDraw,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Return single-step x0 predictions of both branches from noised ground truth."""
    noisy_body = diffusion.add_noise(batch.hands_global, draw.noise_body, draw.timesteps_body)
    noisy_text = diffusion.add_noise(batch.hands_local, draw.noise_text, draw.timesteps_text)
    hands_body = body_denoiser(
        noisy_body, draw.timesteps_body, body=batch.body, padding_mask=batch.padding
    )
    hands_local = text_denoiser(
        noisy_text,
        draw.timesteps_text,
        text=text,
        padding_mask=batch.padding,
        drop_text=draw.drop_text,
        timing=true_timing(text_denoiser, batch),
    )
    return hands_body, hands_local


def true_timing(text_denoiser: HandDenoiser, batch: FeatureBatch) -> torch.Tensor | None:
    """Return the ground truth's activity bins ``(batch, 2)`` that a text denoiser with
    ``timing_bins`` is told in training, or None for one without."""
    bins = text_denoiser.config.timing_bins
    return activity_bins(batch.hands_local, bins, batch.padding) if bins else None


class Stage1Objective(nn.Module):
    """Trains both denoisers jointly: ``L_body`` (eq. 5) + ``L_text`` (eq. 9), both L1 on x0
    (squared with ``reconstruction_norm="l2"``),
    plus ``summary_loss`` times the text denoiser's summary loss (``summary_l1``) when positive,
    and ``timing_loss`` times its timing head's cross-entropy (``timing_cross_entropy``)."""

    def __init__(
        self,
        body_denoiser: HandDenoiser,
        text_denoiser: HandDenoiser,
        diffusion: MotionDiffusion,
        summary_loss: float = 0.0,
        velocity_loss: float = 0.0,
        acceleration_loss: float = 0.0,
        temporal_signal_power: float = 0.0,
        temporal_norm: str = "l1",
        reconstruction_norm: str = "l1",
        timing_loss: float = 0.0,
    ) -> None:
        super().__init__()
        if summary_loss and not text_denoiser.config.summary_head:
            raise ValueError("summary_loss needs a text denoiser with a summary head.")
        if timing_loss and not text_denoiser.config.timing_bins:
            raise ValueError("timing_loss needs a text denoiser with timing_bins.")
        self.timing_loss = timing_loss
        self.body_denoiser = body_denoiser
        self.text_denoiser = text_denoiser
        self.diffusion = diffusion
        self.summary_loss = summary_loss
        self.temporal = (velocity_loss, acceleration_loss)
        self.temporal_signal_power = temporal_signal_power
        self.temporal_norm = temporal_norm
        self.reconstruction_norm = reconstruction_norm

    def _temporal_weight(self, timesteps: torch.Tensor) -> torch.Tensor | None:
        """Return ``ᾱ_t ** temporal_signal_power`` per sample, or None for uniform weights."""
        if not self.temporal_signal_power:
            return None
        alpha_bar = self.diffusion.alphas_cumprod().to(timesteps.device)[timesteps]
        return alpha_bar**self.temporal_signal_power

    def forward(
        self, batch: FeatureBatch, text: torch.Tensor, draw: NoiseDraw
    ) -> dict[str, torch.Tensor]:
        """Return ``{"loss", "loss_body", "loss_text"}`` for a batch, its text embeddings and draws."""
        hands_body, hands_local = _denoise_both(
            self.body_denoiser, self.text_denoiser, self.diffusion, batch, text, draw
        )
        norm = self.reconstruction_norm
        loss_body = masked_l1(hands_body, batch.hands_global, batch.padding, norm=norm)
        loss_text = masked_l1(hands_local, batch.hands_local, batch.padding, norm=norm)
        losses = {"loss": loss_body + loss_text, "loss_body": loss_body, "loss_text": loss_text}
        temporal = [
            temporal_l1(
                hands,
                target,
                batch.padding,
                *self.temporal,
                self._temporal_weight(t),
                self.temporal_norm,
            )
            for hands, target, t in (
                (hands_body, batch.hands_global, draw.timesteps_body),
                (hands_local, batch.hands_local, draw.timesteps_text),
            )
        ]
        if temporal[0] is not None:
            losses["loss_temporal"] = temporal[0] + temporal[1]
            losses["loss"] = losses["loss"] + losses["loss_temporal"]
        if self.summary_loss:
            losses["loss_summary"] = summary_l1(self.text_denoiser, batch, text, draw.drop_text)
            losses["loss"] = losses["loss"] + self.summary_loss * losses["loss_summary"]
        if self.timing_loss:
            losses["loss_timing"] = timing_cross_entropy(
                self.text_denoiser, batch, text, draw.drop_text
            )
            losses["loss"] = losses["loss"] + self.timing_loss * losses["loss_timing"]
        return losses


def timing_cross_entropy(
    text_denoiser: HandDenoiser, batch: FeatureBatch, text: torch.Tensor, drop_text: torch.Tensor
) -> torch.Tensor:
    """Return the cross-entropy of the text denoiser's timing head against each hand's true
    activity bin, averaged over both hands of the samples whose text is not dropped (0 if all
    are)."""
    logits = text_denoiser.timing_logits(text, drop_text)
    target = true_timing(text_denoiser, batch)
    error = nn.functional.cross_entropy(
        logits.flatten(0, 1).float(), target.flatten(), reduction="none"
    )
    kept = (~drop_text).to(error.dtype).repeat_interleave(2)
    return (error * kept).sum() / kept.sum().clamp_min(1.0)


def summary_l1(
    text_denoiser: HandDenoiser, batch: FeatureBatch, text: torch.Tensor, drop_text: torch.Tensor
) -> torch.Tensor:
    """Return the L1 error of the text denoiser's summary head against each window's mean local
    hands over its real frames (over each of ``summary_segments`` equal spans of them, in order),
    on the samples whose text is not dropped (0 if all are)."""
    prediction = text_denoiser.summarize(text, drop_text)
    segments = prediction.shape[1]
    if segments == 1:
        valid = (~batch.padding).to(batch.hands_local.dtype)[:, :, None, None]
        target = (batch.hands_local * valid).sum(1) / valid.sum(1).clamp_min(1.0)
        error = (prediction[:, 0] - target).abs().mean(dim=(1, 2))
    else:
        # Frame t of a window with n real frames (padding comes last) is in span t * S // n.
        frames = batch.padding.shape[1]
        lengths = (~batch.padding).sum(1).clamp_min(1)
        span = torch.arange(frames, device=lengths.device)[None] * segments // lengths[:, None]
        member = nn.functional.one_hot(span.clamp_max(segments - 1), segments)
        member = member.to(batch.hands_local.dtype) * (~batch.padding)[:, :, None]
        sums = torch.einsum("bts,btjf->bsjf", member, batch.hands_local)
        target = sums / member.sum(1).clamp_min(1.0)[:, :, None, None]
        error = (prediction - target).abs().mean(dim=(1, 2, 3))
    kept = (~drop_text).to(error.dtype)
    return (error * kept).sum() / kept.sum().clamp_min(1.0)


class Stage2Objective(nn.Module):
    """Trains the blender on single-step x0 predictions of the frozen denoisers (eq. 13).

    The denoisers are held outside the module tree (a plain tuple), so the parallel wrapper of
    this objective covers the blender's parameters only. The text branch's local hands are
    projected onto the ground-truth body before blending (eq. 8).
    """

    def __init__(
        self,
        blender: CrossAttentionBlender,
        denoisers: tuple[HandDenoiser, HandDenoiser],
        diffusion: MotionDiffusion,
        stats: dict[str, NormalizationStats],
        skeleton: Skeleton,
        loss: BlendLossConfig,
        hand_projection: bool = True,
    ) -> None:
        super().__init__()
        self.hand_projection = hand_projection
        self.blender = blender
        self._denoisers = denoisers
        self.diffusion = diffusion
        self.stats = stats
        self.skeleton = skeleton
        self.loss_config = loss

    def forward(
        self,
        batch: FeatureBatch,
        text: torch.Tensor,
        draw: NoiseDraw,
        branch_outputs: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> dict[str, torch.Tensor]:
        """Return ``{"loss", "loss_blend_body", "loss_blend_text", "loss_blend_truth"}``.

        ``branch_outputs`` are precomputed ``(X_B, X_T)`` (``stage2.inputs: sampled``); without
        them the frozen denoisers' single-step predictions under ``draw`` are used.
        """
        if branch_outputs is not None:
            hands_body, hands_text = (hands.to(batch.body.dtype) for hands in branch_outputs)
        else:
            body_denoiser, text_denoiser = self._denoisers
            with torch.no_grad():
                hands_body, hands_local = _denoise_both(
                    body_denoiser, text_denoiser, self.diffusion, batch, text, draw
                )
                hands_text = (
                    project_normalized(hands_local, batch.body, self.stats, self.skeleton)
                    if self.hand_projection
                    else hands_local
                )
        blended = self.blender(hands_body, hands_text, padding_mask=batch.padding)
        to_body = masked_l1(blended, hands_body, batch.padding)
        to_text = masked_l1(blended, hands_text, batch.padding)
        to_truth = masked_l1(blended, batch.hands_global, batch.padding)
        temporal = temporal_l1(
            blended,
            batch.hands_global,
            batch.padding,
            self.loss_config.velocity_loss,
            self.loss_config.acceleration_loss,
            norm=self.loss_config.temporal_norm,
        )
        if self.loss_config.mode == "paper":
            loss = self.loss_config.w_body * to_body + self.loss_config.w_text * to_text
        else:
            loss = to_truth
        losses = {
            "loss": loss,
            "loss_blend_body": to_body,
            "loss_blend_text": to_text,
            "loss_blend_truth": to_truth,
        }
        if temporal is not None:
            losses["loss_blend_temporal"] = temporal
            losses["loss"] = loss + temporal
        return losses
