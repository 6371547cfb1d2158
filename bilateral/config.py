"""Typed configs of the bilateral model and its training; YAML recipes load strictly into them.

Every paper component of stage one is a switch of ``StageOneConfig`` (the ablations of the
paper's Table 4); ``PSSConfig`` holds stage two (eqs. 3–9 of the paper and its supplement).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from both2hands.config import check_positive, load_config_file
from both2hands.training.config import MAX_SEED

__all__ = [
    "BilateralConfig",
    "BilateralTrainConfig",
    "DataConfig",
    "PSSConfig",
    "PhaseConfig",
    "StageOneConfig",
    "load_bilateral_train_config",
]


@dataclass(frozen=True)
class StageOneConfig:
    """Stage one: hands from the upper body through two disentangled hand branches.

    Attributes:
        variant: ``"full"`` (bilateral branches) or ``"baseline"`` (Table 4's plain transformer:
            body encoder → transformer encoder → output layer, no hand branches).
        dim: feature channels ``C`` (paper: 128).
        heads: attention heads of every multi-head attention.
        body_layers, hand_layers: self-attention layers of the body-specific transformer and of
            each hand transformer.
        cross_layers: body→hand cross-attention layers per hand branch (paper: 3 MHA).
        decoder_layers: layers of the decoder on the merged two-hand features (paper: 3 MHA).
        ff_dim: feed-forward width of the transformer layers.
        dropout: dropout of the transformer layers.
        srm, tmm: use the Spatial-Residual / Temporal-Motion Memory.
        tmm_before_srm: apply TMM before SRM (Table 4's '#' row).
        shared_hand_weights: the two hand transformers share their weights (Table 4's '†' row).
        srm_slots, tmm_slots: slots of the spatial and temporal memory banks.
        memory_momentum: ``γ`` of the slot update ``m_r = γ m_r + (1 − γ) f`` (paper: 0.8).
        memory_temperature: the cosine similarities are divided by this before the softmax read.
        dis_loss: use ``L_dis`` (eq. 1) with weight ``dis_weight`` (paper: 0.5).
        perc_loss: use ``L_perc`` with weight ``perc_weight`` (paper: 1).
        adv_loss: use ``L_adv`` (eq. 9) with weight ``adv_weight`` (paper: 1).
        autoencoder_hidden: hidden width of the single-hand and perceptual autoencoders.
        discriminator_dim: channels of the motion discriminator.
    """

    variant: Literal["full", "baseline"] = "full"
    dim: int = 128
    heads: int = 4
    body_layers: int = 3
    hand_layers: int = 3
    cross_layers: int = 3
    decoder_layers: int = 3
    ff_dim: int = 256
    dropout: float = 0.1
    srm: bool = True
    tmm: bool = True
    tmm_before_srm: bool = False
    shared_hand_weights: bool = False
    srm_slots: int = 64
    tmm_slots: int = 32
    memory_momentum: float = 0.8
    memory_temperature: float = 0.1
    dis_loss: bool = True
    dis_weight: float = 0.5
    perc_loss: bool = True
    perc_weight: float = 1.0
    adv_loss: bool = True
    adv_weight: float = 1.0
    autoencoder_hidden: int = 256
    discriminator_dim: int = 64

    def __post_init__(self) -> None:
        if self.variant not in ("full", "baseline"):
            raise ValueError(f"variant must be 'full' or 'baseline', got {self.variant!r}.")
        check_positive(
            dim=self.dim,
            heads=self.heads,
            ff_dim=self.ff_dim,
            srm_slots=self.srm_slots,
            tmm_slots=self.tmm_slots,
            memory_temperature=self.memory_temperature,
            autoencoder_hidden=self.autoencoder_hidden,
            discriminator_dim=self.discriminator_dim,
        )
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must lie in [0, 1), got {self.dropout}.")
        if self.dim % self.heads:
            raise ValueError(f"dim {self.dim} is not divisible by heads {self.heads}.")
        if not 0.0 <= self.memory_momentum <= 1.0:
            raise ValueError(f"memory_momentum must lie in [0, 1], got {self.memory_momentum}.")


@dataclass(frozen=True)
class PSSConfig:
    """Stage two: the Prototypical-Memory Sampling Strategy.

    Attributes:
        enabled: sample with PSS (False: stage one's deterministic prediction only).
        prototypes: slots of the hand prototype memory.
        noise_dim: size of the perturbation ``w``.
        hidden: width of the sampling header ``S_α`` and of the generator ``R_θ``.
        prior_steps, prior_step_size: the prior Langevin chain (eq. 8; paper: 6 steps, δ = 0.4).
        posterior_steps, posterior_step_size: the posterior chain (eq. 9; paper: 6 steps, δ = 0.1).
        sigma_w: ``σ_w`` of the reference prior ``N(0, σ_w² I)`` (paper: 1).
        sigma_eps: ``σ_ε`` of the observation noise (paper: 1).
        smoothing_sigma: standard deviation in frames of the Gaussian temporal smoothing applied
            after the frame-level diversification (0: none).
        energy_regularization: weight of the squared-energy penalty on the header (ours, not the
            paper's: it keeps the short-run chains' energies from diverging).
    """

    enabled: bool = True
    prototypes: int = 256
    noise_dim: int = 16
    hidden: int = 256
    prior_steps: int = 6
    prior_step_size: float = 0.4
    posterior_steps: int = 6
    posterior_step_size: float = 0.1
    sigma_w: float = 1.0
    sigma_eps: float = 1.0
    smoothing_sigma: float = 2.0
    energy_regularization: float = 1.0

    def __post_init__(self) -> None:
        check_positive(
            prototypes=self.prototypes,
            noise_dim=self.noise_dim,
            hidden=self.hidden,
            sigma_w=self.sigma_w,
            sigma_eps=self.sigma_eps,
        )
        for name in ("prior_steps", "prior_step_size", "posterior_steps", "posterior_step_size"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}.")
        if self.smoothing_sigma < 0:
            raise ValueError(f"smoothing_sigma must be non-negative, got {self.smoothing_sigma}.")


@dataclass(frozen=True)
class BilateralConfig:
    """Everything needed to rebuild a trained bilateral model (stored in its ``config.json``)."""

    stage_one: StageOneConfig = field(default_factory=StageOneConfig)
    pss: PSSConfig = field(default_factory=PSSConfig)
    window: int = 64
    """Frames per window (paper: 64, as B2H and TED Hands)."""
    fps: float = 30.0
    """Frame rate the model works at; other inputs are resampled to it and back."""

    def __post_init__(self) -> None:
        check_positive(window=self.window, fps=self.fps)


@dataclass(frozen=True)
class DataConfig:
    """Where the training clips come from and how they are cut into windows."""

    source: str = "data/synthetic"
    """A synthetic dataset folder or a BOTH57M ``.p`` file."""
    train_split: str = "train"
    """The split of a synthetic folder (ignored for a BOTH57M file, which has none)."""
    stride: int = 32
    """Frames between window starts (B2H: 64-frame windows overlapping by 32)."""
    max_clips: int | None = None
    """Use only the first N clips (quick experiments, tests)."""

    def __post_init__(self) -> None:
        check_positive(stride=self.stride, max_clips=self.max_clips)


@dataclass(frozen=True)
class PhaseConfig:
    """Optimisation of one training phase (Adam; paper: lr 0.003, batch 64).

    ``schedule: cosine`` decays the learning rate from ``lr`` to 0 over the phase's steps (the
    paper does not give a schedule; with a constant rate the last step's weights of a short
    adversarial run were a lottery), ``constant`` keeps ``lr``.
    """

    steps: int = 1000
    lr: float = 3e-3
    batch_size: int = 64
    grad_clip: float = 1.0
    schedule: Literal["cosine", "constant"] = "cosine"

    def __post_init__(self) -> None:
        check_positive(lr=self.lr, batch_size=self.batch_size)
        if self.steps < 0 or self.grad_clip < 0:
            raise ValueError(
                f"steps and grad_clip must be non-negative, got {self.steps} and {self.grad_clip}."
            )
        if self.schedule not in ("cosine", "constant"):
            raise ValueError(f"schedule must be 'cosine' or 'constant', got {self.schedule!r}.")

    def learning_rate(self, step: int) -> float:
        """Return the learning rate of the phase's step ``step`` (0-based)."""
        if self.schedule == "constant" or self.steps <= 1:
            return self.lr
        return 0.5 * self.lr * (1 + math.cos(math.pi * step / self.steps))


@dataclass(frozen=True)
class BilateralTrainConfig:
    """A whole recipe: the model, the data and the four phases trained in order.

    Phases: ``autoencoders`` (the single-hand and the perceptual autoencoder, frame batches),
    ``stage_one`` (generator and discriminator, window batches), ``prototypes`` (one pass
    building the prototype memory, no optimiser) and ``stage_two`` (sampling header and
    generator of PSS, frame batches).
    """

    model: BilateralConfig = field(default_factory=BilateralConfig)
    data: DataConfig = field(default_factory=DataConfig)
    autoencoders: PhaseConfig = field(default_factory=lambda: PhaseConfig(steps=500, lr=1e-3))
    stage_one: PhaseConfig = field(default_factory=PhaseConfig)
    stage_two: PhaseConfig = field(default_factory=lambda: PhaseConfig(steps=500, lr=1e-3))
    prototype_frames: int = 20000
    """Training frames streamed through the prototype memory's momentum updates."""
    seed: int = 0
    log_every: int = 10
    checkpoint_every: int = 200
    output_dir: str = "runs/bilateral"

    def __post_init__(self) -> None:
        check_positive(
            log_every=self.log_every,
            checkpoint_every=self.checkpoint_every,
            prototype_frames=self.prototype_frames,
        )
        if not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"seed must lie in [0, {MAX_SEED}], got {self.seed}.")


def load_bilateral_train_config(path: str | Path) -> BilateralTrainConfig:
    """Return the recipe in a YAML/JSON file, with its ``base:`` chain merged in; unknown keys
    raise naming the key and the file that holds it."""
    return load_config_file(BilateralTrainConfig, path)
