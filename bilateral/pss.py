"""Stage two: the Prototypical-Memory Sampling Strategy (PSS), paper §3.3 and supplement §2.

Per frame, the stage-one hands ``h`` are encoded by the perceptual encoder ``φ`` and the nearest
slot of a memory of realistic two-hand prototypes is retrieved. A perturbation ``w`` is drawn from
the learnt prior ``p_α(w) ∝ exp(−M_α(w))``, ``M_α(w) = S_α(w) + ‖w‖² / (2σ_w²)`` (eq. 4), by
Langevin dynamics (eq. 8), and the generator ``R_θ([prototype, w])`` gives a new frame (eq. 3).
Training draws ``w⁻`` from the prior chain and ``w⁺`` from the posterior chain (eq. 9) and
updates ``R_θ`` towards the observed hands at ``w⁺`` (eqs. 7, 11) and ``S_α`` by eq. 8's
likelihood gradient. The frames are diversified independently, then smoothed in time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from bilateral.config import PSSConfig
from bilateral.data import HAND_DIM
from bilateral.models.layers import mlp
from bilateral.models.memory import SlotMemory

__all__ = [
    "PSSLosses",
    "PrototypicalSampler",
    "SamplingHeader",
    "langevin_chain",
    "temporal_smooth",
]

Energy = Callable[[torch.Tensor], torch.Tensor]


def langevin_chain(
    energy: Energy,
    start: torch.Tensor,
    steps: int,
    step_size: float,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Return ``w^L`` after ``steps`` Langevin updates from ``start`` (supplement eqs. 8–9).

    Each step is ``w^{l+1} = w^l − δ ∇_w E(w^l) + √(2δ) e^l`` with ``e^l ~ N(0, I)`` drawn from
    ``generator``; ``energy`` maps ``(..., noise_dim)`` to per-sample energies ``(...,)`` and its
    gradient comes from autograd. The result is detached.
    """
    state = start.detach()
    for _ in range(steps):
        state = state.requires_grad_(True)
        with torch.enable_grad():
            (gradient,) = torch.autograd.grad(energy(state).sum(), state)
        noise = torch.randn(state.shape, generator=generator, dtype=state.dtype)
        state = (state - step_size * gradient + math.sqrt(2 * step_size) * noise).detach()
    return state


def temporal_smooth(values: torch.Tensor, sigma: float) -> torch.Tensor:
    """Return ``values`` ``(batch, frames, dim)`` convolved in time with a Gaussian of ``sigma``.

    The kernel spans ``±3σ`` frames and the sequence is edge-padded, so a constant sequence is
    unchanged; ``sigma <= 0`` returns the input.
    """
    if sigma <= 0:
        return values
    radius = max(1, math.ceil(3 * sigma))
    offsets = torch.arange(-radius, radius + 1, dtype=values.dtype)
    kernel = torch.exp(-0.5 * (offsets / sigma) ** 2)
    kernel = (kernel / kernel.sum()).repeat(values.shape[-1], 1, 1)
    channels = F.pad(values.transpose(1, 2), (radius, radius), mode="replicate")
    return F.conv1d(channels, kernel, groups=values.shape[-1]).transpose(1, 2)


class SamplingHeader(nn.Module):
    """``S_α(w)``: an MLP mapping perturbations ``(..., noise_dim)`` to energies ``(...,)``."""

    def __init__(self, noise_dim: int, hidden: int) -> None:
        super().__init__()
        self.layers = mlp(noise_dim, hidden, hidden, 1)

    def forward(self, perturbation: torch.Tensor) -> torch.Tensor:
        """Return ``S_α(w)`` ``(...,)``."""
        return self.layers(perturbation)[..., 0]


@dataclass(frozen=True)
class PSSLosses:
    """One training step's losses: ``generator`` (eq. 11) and ``header`` (eq. 8's surrogate)."""

    generator: torch.Tensor
    header: torch.Tensor
    prior_energy: torch.Tensor
    posterior_energy: torch.Tensor


class PrototypicalSampler(nn.Module):
    """The prototype memory, the sampling header ``S_α`` and the generator ``R_θ``.

    All hands are standardised two-hand axis-angle frames ``(..., 90)``; ``features`` are the
    perceptual encoder's ``(..., feature_dim)``.
    """

    def __init__(self, config: PSSConfig, feature_dim: int, momentum: float = 0.8) -> None:
        super().__init__()
        self.config = config
        self.prototypes = SlotMemory(config.prototypes, feature_dim, momentum)
        self.header = SamplingHeader(config.noise_dim, config.hidden)
        self.generator = mlp(feature_dim + config.noise_dim, config.hidden, config.hidden, HAND_DIM)

    def prior_energy(self, perturbation: torch.Tensor) -> torch.Tensor:
        """Return ``M_α(w) = S_α(w) + ‖w‖² / (2σ_w²)`` ``(...,)`` (eq. 4)."""
        squared = perturbation.square().sum(-1)
        return self.header(perturbation) + squared / (2 * self.config.sigma_w**2)

    def generate(self, prototype: torch.Tensor, perturbation: torch.Tensor) -> torch.Tensor:
        """Return ``R_θ([prototype, w])`` ``(..., 90)``."""
        return self.generator(torch.cat((prototype, perturbation), dim=-1))

    def initial(self, shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
        """Return ``w_0 ~ N(0, σ_w² I)`` ``(*shape, noise_dim)``."""
        noise = torch.randn((*shape, self.config.noise_dim), generator=generator)
        return noise.to(self.prototypes.bank) * self.config.sigma_w

    def prior_sample(
        self, shape: tuple[int, ...], generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Return ``w⁻`` ``(*shape, noise_dim)`` from the prior chain (eq. 8)."""
        config = self.config
        start = self.initial(shape, generator)
        return langevin_chain(
            self.prior_energy, start, config.prior_steps, config.prior_step_size, generator
        )

    def posterior_sample(
        self,
        prototype: torch.Tensor,
        observed: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Return ``w⁺`` ``(..., noise_dim)`` from the posterior chain (eq. 9).

        The energy is ``M_α(w) + ‖h̃ − R_θ(h, w)‖² / (2σ_ε²)``: its gradient is eq. 9's bracket.
        """
        config = self.config

        def energy(perturbation: torch.Tensor) -> torch.Tensor:
            residual = observed - self.generate(prototype, perturbation)
            fit = residual.square().sum(-1) / (2 * config.sigma_eps**2)
            return self.prior_energy(perturbation) + fit

        start = self.initial(tuple(observed.shape[:-1]), generator)
        return langevin_chain(
            energy, start, config.posterior_steps, config.posterior_step_size, generator
        )

    def losses(
        self,
        features: torch.Tensor,
        observed: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> PSSLosses:
        """Return the training losses of frames ``observed`` ``(n, 90)`` with features ``(n, C)``.

        ``header = mean S_α(w⁺) − mean S_α(w⁻)``: descending it follows eq. 8's log-likelihood
        gradient ``mean ∇S_α(w⁻) − mean ∇S_α(w⁺)`` (it lowers the energy of the posterior
        samples and raises that of the prior samples).
        """
        prototype = self.prototypes.nearest(features)
        negative = self.prior_sample(tuple(observed.shape[:-1]), generator)
        positive = self.posterior_sample(prototype, observed, generator)
        prior_energies, posterior_energies = self.header(negative), self.header(positive)
        prior_energy, posterior_energy = prior_energies.mean(), posterior_energies.mean()
        magnitude = (prior_energies.square() + posterior_energies.square()).mean()
        reconstruction = self.generate(prototype, positive)
        return PSSLosses(
            generator=(observed - reconstruction).abs().mean(),
            header=posterior_energy - prior_energy + self.config.energy_regularization * magnitude,
            prior_energy=prior_energy.detach(),
            posterior_energy=posterior_energy.detach(),
        )

    def sample(
        self, features: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Return diversified, smoothed hands ``(batch, frames, 90)`` for features ``(batch, frames, C)``.

        Every frame gets its own prototype and prior perturbation (frame-level diversification);
        the Gaussian temporal smoothing follows.
        """
        prototype = self.prototypes.nearest(features)
        perturbation = self.prior_sample(tuple(features.shape[:-1]), generator)
        with torch.no_grad():
            frames = self.generate(prototype, perturbation)
        return temporal_smooth(frames, self.config.smoothing_sigma)
