"""Reverse-process samplers for x0-predicting denoisers: DDPM, DDIM and DPM-Solver++ 2M.

Each sampler reproduces the ``diffusers`` scheduler it is named after, configured as this project
uses it (``prediction_type="sample"``, no sample clipping, ``timestep_spacing="trailing"``; DDIM
with ``eta=0`` and ``set_alpha_to_one``; DPM-Solver++ of order 2 with the midpoint update and a
first-order last step), step for step: ``tests/diffusion/test_samplers.py`` runs both on the same
inputs and requires the same samples. They are written out here because importing ``diffusers``
costs seconds (it imports ``torch._dynamo``), more than a whole ``both2hands generate``; the
schedulers stay the reference the tests compare against.

Tensors are ``(batch, ...)`` of any trailing shape; a sampler's arithmetic is float32.
"""

from __future__ import annotations

import math

import numpy as np
import torch

__all__ = ["DdimSampler", "DdpmSampler", "DpmSolverSampler", "Sampler", "beta_schedule"]


def beta_schedule(name: str, num_train_timesteps: int) -> torch.Tensor:
    """Return the forward-process betas ``(T,)`` float32 of a named schedule.

    ``linear`` and ``scaled_linear`` run from 1e-4 to 0.02 (DDPM's values; ``scaled_linear`` is
    linear in sqrt(beta)); ``squaredcos_cap_v2`` is Nichol & Dhariwal's cosine schedule,
    ``ᾱ(t) = cos²((t/T + 0.008) / 1.008 · π/2)``, with each beta capped at 0.999.
    """
    if name == "linear":
        return torch.linspace(1e-4, 0.02, num_train_timesteps, dtype=torch.float32)
    if name == "scaled_linear":
        return torch.linspace(1e-4**0.5, 0.02**0.5, num_train_timesteps, dtype=torch.float32) ** 2
    if name == "squaredcos_cap_v2":

        def alpha_bar(fraction: float) -> float:
            return math.cos((fraction + 0.008) / 1.008 * math.pi / 2) ** 2

        betas = [
            min(
                1 - alpha_bar((i + 1) / num_train_timesteps) / alpha_bar(i / num_train_timesteps),
                0.999,
            )
            for i in range(num_train_timesteps)
        ]
        return torch.tensor(betas, dtype=torch.float32)
    raise ValueError(
        f"Unknown beta schedule {name!r}; expected linear, scaled_linear or squaredcos_cap_v2."
    )


def _trailing_timesteps(num_train_timesteps: int, num_steps: int) -> torch.Tensor:
    """Return ``num_steps`` descending timesteps ending near 0 and starting at ``T - 1``.

    "Trailing" spacing (Lin et al., "Common Diffusion Noise Schedules and Sample Steps are Flawed",
    2024, table 2), computed with numpy as the schedulers do so that the rounding agrees.
    """
    ratio = num_train_timesteps / num_steps
    steps = np.round(np.arange(num_train_timesteps, 0, -ratio)).astype(np.int64) - 1
    return torch.from_numpy(steps)


def _noise_like(sample: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
    """Return standard normal noise shaped as ``sample``, drawn on the generator's device."""
    device = generator.device if generator is not None else sample.device
    noise = torch.randn(sample.shape, generator=generator, device=device, dtype=sample.dtype)
    return noise.to(sample.device)


class Sampler:
    """One reverse-process run over ``timesteps``, given the forward process's ``ᾱ_t``.

    Use as ``for t in sampler.timesteps: sample = sampler.step(x0_prediction, t, sample)``.
    A sampler may keep per-run state (DPM-Solver++'s previous prediction), so each run needs its
    own instance.
    """

    name: str = ""
    init_noise_sigma: float = 1.0
    """The scale of the initial Gaussian sample."""

    def __init__(self, alphas_cumprod: torch.Tensor, num_steps: int) -> None:
        self.alphas_cumprod = alphas_cumprod
        self.num_train_timesteps = int(alphas_cumprod.shape[0])
        self.num_steps = num_steps
        self.timesteps = _trailing_timesteps(self.num_train_timesteps, num_steps)
        """The descending timesteps ``(num_steps,)`` of this run."""

    def step(
        self,
        predicted_clean: torch.Tensor,
        timestep: torch.Tensor | int,
        sample: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Return the sample at the previous timestep given the model's x0 prediction."""
        raise NotImplementedError

    def _alpha_before(self, previous: int) -> torch.Tensor:
        """Return ``ᾱ`` at ``previous``, or 1 (no noise) before the first training step."""
        return self.alphas_cumprod[previous] if previous >= 0 else torch.tensor(1.0)


class DdpmSampler(Sampler):
    """Ancestral sampling (Ho et al., "Denoising Diffusion Probabilistic Models", 2020)."""

    name = "ddpm"

    def __init__(self, alphas_cumprod: torch.Tensor, num_steps: int) -> None:
        super().__init__(alphas_cumprod, num_steps)
        steps = self.timesteps.tolist()
        self._previous = dict(zip(steps, [*steps[1:], -1], strict=True))

    def step(
        self,
        predicted_clean: torch.Tensor,
        timestep: torch.Tensor | int,
        sample: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Return x_{t-1} drawn from the posterior q(x_{t-1} | x_t, x0) (DDPM eqs. 6-7)."""
        t = int(timestep)
        # 1. ᾱ and β of this step and the one it jumps to (steps may skip timesteps).
        alpha_bar = self.alphas_cumprod[t]
        alpha_bar_previous = self._alpha_before(self._previous[t])
        alpha_step = alpha_bar / alpha_bar_previous
        beta_step = 1 - alpha_step
        # 2. Posterior mean, eq. (7): a weighted sum of the x0 prediction and x_t.
        clean_coefficient = alpha_bar_previous**0.5 * beta_step / (1 - alpha_bar)
        sample_coefficient = alpha_step**0.5 * (1 - alpha_bar_previous) / (1 - alpha_bar)
        mean = clean_coefficient * predicted_clean + sample_coefficient * sample
        if t == 0:
            return mean
        # 3. Add the posterior variance β̃_t = (1 - ᾱ_{t-1}) / (1 - ᾱ_t) β_t, eq. (7).
        variance = ((1 - alpha_bar_previous) / (1 - alpha_bar) * beta_step).clamp(min=1e-20)
        return mean + variance**0.5 * _noise_like(predicted_clean, generator)


class DdimSampler(Sampler):
    """Deterministic DDIM (Song et al., "Denoising Diffusion Implicit Models", 2021), η = 0."""

    name = "ddim"

    def step(
        self,
        predicted_clean: torch.Tensor,
        timestep: torch.Tensor | int,
        sample: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Return x_{t-Δ} of DDIM eq. (12) with σ_t = 0 (``generator`` is unused)."""
        t = int(timestep)
        # 1. The previous timestep as diffusers' DDIM takes it: a fixed stride T // steps.
        alpha_bar = self.alphas_cumprod[t]
        alpha_bar_previous = self._alpha_before(t - self.num_train_timesteps // self.num_steps)
        # 2. The noise implied by the x0 prediction, eq. (12) solved for ε.
        noise = (sample - alpha_bar**0.5 * predicted_clean) / (1 - alpha_bar) ** 0.5
        # 3. x_{t-Δ} = sqrt(ᾱ_{t-Δ}) x0 + sqrt(1 - ᾱ_{t-Δ}) ε, eq. (12) with σ_t = 0.
        return alpha_bar_previous**0.5 * predicted_clean + (1 - alpha_bar_previous) ** 0.5 * noise


class DpmSolverSampler(Sampler):
    """DPM-Solver++ 2M (Lu et al., "DPM-Solver++", 2022, algorithm 2) on x0 predictions.

    The first and the last step are first order (the last lands on σ = 0, i.e. on the prediction);
    the others use the midpoint second-order update from the previous step's prediction.
    """

    name = "dpm"

    def __init__(self, alphas_cumprod: torch.Tensor, num_steps: int) -> None:
        super().__init__(alphas_cumprod, num_steps)
        # σ_t of the variance-exploding form, x_t / α_t = x0 + σ_t ε, at each step, then 0.
        sigmas = ((1 - alphas_cumprod) / alphas_cumprod) ** 0.5
        self.sigmas = torch.cat((sigmas[self.timesteps], torch.zeros(1)))
        # α_t, σ_t of x_t = α_t x0 + σ_t ε and λ_t = log(α_t / σ_t), per step (the last: σ = 0).
        self._alphas = 1 / (self.sigmas**2 + 1) ** 0.5
        self._noise_scales = self.sigmas * self._alphas
        self._lambdas = torch.log(self._alphas) - torch.log(self._noise_scales)
        self._index: int | None = None
        self._previous_clean: torch.Tensor | None = None

    def _alpha_sigma_lambda(self, index: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Return α_t, σ_t (of x_t = α_t x0 + σ_t ε) and λ_t = log(α_t / σ_t) at step ``index``."""
        return self._alphas[index], self._noise_scales[index], self._lambdas[index]

    def step(
        self,
        predicted_clean: torch.Tensor,
        timestep: torch.Tensor | int,
        sample: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Return the next sample (``generator`` is unused: the solver is deterministic)."""
        if self._index is None:
            self._index = int((self.timesteps == int(timestep)).nonzero()[0, 0])
        index = self._index
        sample = sample.float()
        # 1. α, σ, λ at the current step s0 and the target t (DPM-Solver++ eq. 9's notation).
        _, sigma_s0, lambda_s0 = self._alpha_sigma_lambda(index)
        alpha_t, sigma_t, lambda_t = self._alpha_sigma_lambda(index + 1)
        h = lambda_t - lambda_s0
        first_order = self._previous_clean is None or index == len(self.timesteps) - 1
        # 2. First-order term, eq. (9): x_t = σ_t/σ_s0 x_s0 - α_t (e^{-h} - 1) D0.
        step_term = alpha_t * (torch.exp(-h) - 1.0)
        result = (sigma_t / sigma_s0) * sample - step_term * predicted_clean
        if not first_order:
            # 3. Midpoint correction from the previous prediction, algorithm 2:
            # D1 = (m0 - m1) / r0 with r0 = h_{i-1} / h_i, weighted by 1/2.
            _, _, lambda_s1 = self._alpha_sigma_lambda(index - 1)
            ratio = (lambda_s0 - lambda_s1) / h
            difference = (1.0 / ratio) * (predicted_clean - self._previous_clean)
            result = result - 0.5 * step_term * difference
        self._previous_clean = predicted_clean
        self._index = index + 1
        return result.to(predicted_clean.dtype)
