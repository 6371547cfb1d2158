"""The forward process of x0-predicting motion diffusion and factories of its samplers.

The samplers (``both2hands.diffusion.samplers``) reproduce the ``diffusers`` schedulers
``DDPMScheduler``, ``DDIMScheduler`` and ``DPMSolverMultistepScheduler`` built from
``DiffusionConfig.scheduler_kwargs()``; the tests compare them step for step.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from both2hands.diffusion.samplers import (
    DdimSampler,
    DdpmSampler,
    DpmSolverSampler,
    Sampler,
    beta_schedule,
)

__all__ = ["SAMPLERS", "DiffusionConfig", "MotionDiffusion", "Sampler"]

SAMPLERS = ("ddpm", "ddim", "dpm")
_DEFAULT_STEPS = {"ddpm": 1000, "ddim": 50, "dpm": 20}
BETA_SCHEDULES = ("linear", "scaled_linear", "squaredcos_cap_v2")
"""The noise schedules ``beta_schedule`` (and every matching ``diffusers`` scheduler) supports."""


@dataclass(frozen=True)
class DiffusionConfig:
    """The forward process: BOTH2Hands uses T = 1000 steps on a cosine schedule, predicting x0.

    ``snr_shift`` s divides the schedule's signal-to-noise ratio at every step by s²
    (``ᾱ' = ᾱ / (ᾱ + s² (1 - ᾱ))``), as resolution-shifted schedules do for large images, whose
    coarse structure is visible through more noise than a single pixel's; s > 1 spends more of
    training and sampling at high noise. 1 is the paper's schedule.
    """

    num_train_timesteps: int = 1000
    beta_schedule: str = "squaredcos_cap_v2"
    snr_shift: float = 1.0

    def __post_init__(self) -> None:
        if self.num_train_timesteps < 1:
            raise ValueError(
                f"num_train_timesteps (the training noise steps T) must be at least 1, got "
                f"{self.num_train_timesteps}."
            )
        if self.beta_schedule not in BETA_SCHEDULES:
            raise ValueError(
                f"beta_schedule must be one of {', '.join(BETA_SCHEDULES)}, got "
                f"{self.beta_schedule!r}."
            )
        if not self.snr_shift > 0:
            raise ValueError(
                f"snr_shift (the divisor of the schedule's signal-to-noise ratio, squared) must "
                f"be positive, got {self.snr_shift}."
            )

    def betas(self) -> torch.Tensor:
        """Return the forward-process betas ``(T,)`` float32 of the named schedule, shifted by
        ``snr_shift`` (the betas whose cumulative product is the shifted ᾱ)."""
        betas = beta_schedule(self.beta_schedule, self.num_train_timesteps)
        if self.snr_shift == 1.0:
            return betas
        alpha_bar = torch.cumprod(1.0 - betas.double(), dim=0)
        shifted = alpha_bar / (alpha_bar + self.snr_shift**2 * (1.0 - alpha_bar))
        previous = torch.cat([shifted.new_ones(1), shifted[:-1]])
        return (1.0 - shifted / previous).float()

    def alphas_cumprod(self) -> torch.Tensor:
        """Return ᾱ_t ``(T,)`` float32, the cumulative product as the ``diffusers`` schedulers
        compute it."""
        return torch.cumprod(1.0 - self.betas(), dim=0)

    def scheduler_kwargs(self) -> dict:
        """Return the keyword arguments of the ``diffusers`` schedulers the samplers reproduce
        (a shifted schedule as its ``trained_betas``)."""
        kwargs = dict(asdict(self), prediction_type="sample")
        if kwargs.pop("snr_shift") != 1.0:
            kwargs["trained_betas"] = self.betas().tolist()
        return kwargs


class MotionDiffusion:
    """Forward noising for training and factories of reverse-process samplers.

    The denoisers predict the clean sample x0 (BOTH2Hands §4.1, eq. 5), so every sampler takes an
    x0 prediction, without clipping it.
    """

    def __init__(self, config: DiffusionConfig | None = None) -> None:
        self.config = config or DiffusionConfig()
        self._alphas_cumprod = self.config.alphas_cumprod()

    @property
    def num_train_timesteps(self) -> int:
        """Return T, the number of forward-process steps."""
        return self.config.num_train_timesteps

    def sample_timesteps(
        self,
        batch_size: int,
        device: torch.device | str = "cpu",
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Return ``(batch_size,)`` timesteps drawn uniformly from ``[0, T)``."""
        return torch.randint(
            0, self.num_train_timesteps, (batch_size,), generator=generator, device=device
        )

    def add_noise(
        self, clean: torch.Tensor, noise: torch.Tensor, timesteps: torch.Tensor
    ) -> torch.Tensor:
        """Return ``x_t = sqrt(ᾱ_t) x_0 + sqrt(1 - ᾱ_t) ε`` for ``clean`` ``(batch, ...)``."""
        alpha_bar = self._alphas_cumprod.to(clean.device, clean.dtype)[timesteps.to(clean.device)]
        alpha_bar = alpha_bar.reshape(-1, *([1] * (clean.dim() - 1)))
        return alpha_bar**0.5 * clean + (1 - alpha_bar) ** 0.5 * noise

    def alphas_cumprod(self) -> torch.Tensor:
        """Return ᾱ_t ``(T,)`` of the forward process."""
        return self._alphas_cumprod.clone()

    def sampler(self, name: str = "ddpm", num_steps: int | None = None) -> Sampler:
        """Return a fresh sampler: ``"ddpm"`` (ancestral, the paper's 1000 steps), ``"ddim"``
        (deterministic, default 50 steps) or ``"dpm"`` (DPM-Solver++ 2M, default 20 steps)."""
        if name not in SAMPLERS:
            raise ValueError(f"Unknown sampler {name!r}; expected one of {', '.join(SAMPLERS)}.")
        steps = _DEFAULT_STEPS[name] if num_steps is None else int(num_steps)
        if not 1 <= steps <= self.num_train_timesteps:
            raise ValueError(
                f"Sampler steps must be in [1, {self.num_train_timesteps}], got {steps}."
            )
        factory = {"ddpm": DdpmSampler, "ddim": DdimSampler, "dpm": DpmSolverSampler}[name]
        return factory(self._alphas_cumprod, steps)
