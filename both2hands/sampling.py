"""The reverse-diffusion loop of BOTH2Hands: both branches stepped together, then blending.

The loop lives here, outside the models and the schedulers (model / scheduler / pipeline
triangle): the denoisers only predict x0, the ``Sampler`` does the noise maths, and this module
decides what is fed to whom at each step. Everything here works in normalised feature space;
``Both2HandsPipeline`` handles units, projection and file formats around it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tqdm.auto import tqdm

from both2hands.config import check_precision
from both2hands.diffusion import MotionDiffusion
from both2hands.models import CrossAttentionBlender, HandDenoiser

__all__ = ["BranchSamples", "blend", "sample_branches", "told_timing"]


@dataclass(frozen=True)
class BranchSamples:
    """Normalised outputs of the two branches, ``(batch, frames, 30, 9)`` each (None if not run)."""

    hands_body: torch.Tensor | None
    """``X_B`` from the body-to-hand denoiser."""
    hands_local: torch.Tensor | None
    """``x_T`` from the text-to-hand denoiser."""


def _guided(
    denoiser: HandDenoiser,
    sample: torch.Tensor,
    timestep: torch.Tensor,
    text: torch.Tensor,
    guidance: float,
    padding_mask: torch.Tensor | None,
    timing: torch.Tensor | None = None,
) -> torch.Tensor:
    """Return the classifier-free-guided x0: ``x0_null + s (x0_text - x0_null)``; s = 1 is plain.
    Both predictions are told the same ``timing`` (activity bins, or None)."""
    if guidance == 1.0:
        return denoiser(sample, timestep, text=text, padding_mask=padding_mask, timing=timing)
    batch = sample.shape[0]
    drop = torch.cat((torch.zeros(batch, dtype=torch.bool), torch.ones(batch, dtype=torch.bool)))
    mask = None if padding_mask is None else padding_mask.repeat(2, 1)
    both = denoiser(
        sample.repeat(2, 1, 1, 1),
        timestep,
        text=text.repeat(2, *([1] * (text.dim() - 1))),
        padding_mask=mask,
        drop_text=drop.to(sample.device),
        timing=None if timing is None else timing.repeat(2, 1),
    )
    conditional, unconditional = both[:batch], both[batch:]
    return unconditional + guidance * (conditional - unconditional)


@torch.inference_mode()
def sample_branches(
    diffusion: MotionDiffusion,
    shape: tuple[int, int, int, int],
    body_denoiser: HandDenoiser | None = None,
    body: torch.Tensor | None = None,
    text_denoiser: HandDenoiser | None = None,
    text: torch.Tensor | None = None,
    sampler: str = "ddpm",
    num_steps: int | None = None,
    guidance: float = 1.0,
    clamp: float | None = None,
    padding_mask: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    show_progress: bool = False,
    precision: str = "float32",
    noise: dict[str, torch.Tensor] | None = None,
    timing_temperature: float | None = None,
    when: tuple[float | None, float | None] | None = None,
) -> BranchSamples:
    """Return the clean samples of the body and/or text branch, stepped in one shared loop.

    Args:
        diffusion: the forward process both denoisers were trained with.
        shape: ``(batch, frames, 30, 9)`` of each branch's sample.
        body_denoiser, body: the body-to-hand denoiser and its normalised condition ``C_B``
            ``(batch, frames, 22, 9)``; pass neither to skip the branch.
        text_denoiser, text: the text-to-hand denoiser and its text input
            (``HandDenoiser.encode_text``: ``(batch, dim)``, or ``(batch, 1 + L, dim)`` with tokens).
        sampler, num_steps: ``"ddpm"`` (paper: 1000 ancestral steps), ``"ddim"`` or ``"dpm"``.
        guidance: classifier-free guidance scale of the text branch (1 = the paper).
        clamp: clamp each x0 prediction to ``[-clamp, clamp]`` (the official code clamps to 1 on
            min-max features); None for no clamp.
        padding_mask: ``(batch, frames)`` True at padding frames.
        generator: random source of the initial noise and the ancestral steps.
        noise: the initial noise of each branch run (``"body"``, ``"text"``: ``shape`` standard
            normal draws), drawn by the caller; None: drawn here from ``generator``, the body
            branch's first.
        show_progress: a tqdm bar over the steps.
        timing_temperature: a text denoiser with ``timing_bins`` is told each hand's activity
            bin, drawn once from its timing head (from ``generator``, after the initial noise)
            at this temperature and held over the steps (None: the denoiser's own
            ``timing_temperature``).
        when: ``(left, right)``, each hand's activity time as a fraction of the window's real
            frames, told instead of the drawn bin (``check_when``; None for a hand, or for both:
            drawn). The bins are drawn all the same, so that a hand told its time leaves the
            other's draw and the noise of later steps as they were.
        precision: ``"float32"``, or ``"bfloat16"`` to run the denoisers under autocast (their
            matrix products in bfloat16; the sampler's arithmetic stays float32). Faster on CPUs
            with bfloat16 instructions and on GPUs; results differ slightly from float32.
    """
    check_precision(precision)
    branches = {}
    if body_denoiser is not None:
        branches["body"] = lambda x, t: body_denoiser(x, t, body=body, padding_mask=padding_mask)
    timing = None  # the text branch's activity bins, drawn after the initial noise
    if text_denoiser is not None:
        branches["text"] = lambda x, t: _guided(
            text_denoiser, x, t, text, guidance, padding_mask, timing
        )
    if not branches:
        raise ValueError("sample_branches needs a body denoiser, a text denoiser or both.")
    device = (body if body is not None else text).device
    samplers = {name: diffusion.sampler(sampler, num_steps) for name in branches}
    if noise is not None and set(noise) != set(branches):
        raise ValueError(f"noise for {sorted(noise)} but the branches run are {sorted(branches)}.")
    samples = {
        name: (
            torch.randn(shape, generator=generator, device=device)
            if noise is None
            else noise[name].to(device)
        )
        * samplers[name].init_noise_sigma
        for name in branches
    }
    if text_denoiser is not None and text_denoiser.config.timing_bins:
        timing = text_denoiser.sample_timing(text, generator, timing_temperature)
        timing = told_timing(timing, when, text_denoiser.config.timing_bins)
    timesteps = next(iter(samplers.values())).timesteps
    for timestep in tqdm(
        timesteps, desc=f"{sampler} sampling", disable=not show_progress, leave=False
    ):
        step = timestep.to(device)
        for name, predict in branches.items():
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bfloat16"):
                clean = predict(samples[name], step).float()
            if clamp is not None:
                clean = clean.clamp(-clamp, clamp)
            samples[name] = samplers[name].step(clean, timestep, samples[name], generator=generator)
    return BranchSamples(hands_body=samples.get("body"), hands_local=samples.get("text"))


def told_timing(
    timing: torch.Tensor, when: tuple[float | None, float | None] | None, bins: int
) -> torch.Tensor:
    """Return activity bins ``(batch, 2)`` with each hand that ``when`` times set to the bin
    that holds its fraction (the last bin holds 1)."""
    if when is None:
        return timing
    timing = timing.clone()
    for hand, fraction in enumerate(when):
        if fraction is not None:
            timing[:, hand] = min(math.floor(fraction * bins), bins - 1)
    return timing


@torch.inference_mode()
def blend(
    blender: CrossAttentionBlender,
    hands_body: torch.Tensor,
    hands_text: torch.Tensor,
    passes: int = 3,
    padding_mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """Return hands blended ``passes`` times, each pass fed the previous pass's output as X_B.

    ``hands_body`` and ``hands_text`` are normalised global hands ``(batch, frames, 30, 9)``
    (``hands_text`` already projected onto the body).
    """
    if passes < 1:
        raise ValueError(f"passes must be at least 1, got {passes}.")
    hands = hands_body
    for _ in range(passes):
        hands = blender(hands, hands_text, padding_mask=padding_mask)
    return hands
