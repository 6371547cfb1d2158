"""The typed training configuration; a YAML recipe in ``configs/`` is loaded strictly into it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from both2hands.checkpoint import ModelConfig
from both2hands.config import check_guidance, load_config_file

__all__ = ["BlendLossConfig", "DataConfig", "OptimConfig", "TrainConfig", "load_train_config"]


@dataclass(frozen=True)
class DataConfig:
    """Where the clips come from and how they are cut into windows."""

    source: str = "data/synthetic"
    """A synthetic dataset folder or a BOTH57M ``.p`` file."""
    train_split: str = "train"
    stride: int = 30
    """Frames between the starts of consecutive windows of a clip."""
    min_frames: int = 30
    """Clips shorter than this are skipped (shorter windows are padded and masked)."""
    max_clips: int | None = None
    """Use only the first N clips (quick experiments, tests)."""
    balance_gestures: float = 0.0
    """Draw training windows with probability growing as their hand shapes are rarer: a window's
    weight is the mean over its frames and both hands of ``(f_label / f_max) ** -balance``, with
    ``f`` the label's frequency among the training frames (unlabelled frames weigh 1). Needs
    per-frame ``gesture_labels`` (the synthetic data has them). 0: uniform windows (the paper);
    1: every shape equally often."""
    mirror: bool = False
    """Also train on every clip mirrored left–right, with ``left`` and ``right`` swapped in its
    texts (``both2hands.motion.mirror_motion``; HumanML3D's augmentation): twice the windows, and
    every sentence seen with its hands swapped."""

    def __post_init__(self) -> None:
        if self.balance_gestures < 0:
            raise ValueError(
                f"data.balance_gestures must be non-negative, got {self.balance_gestures}."
            )


@dataclass(frozen=True)
class OptimConfig:
    """AdamW settings (paper / official code: lr 1e-4, weight decay 2e-4, EMA 0.995)."""

    lr: float = 1e-4
    weight_decay: float = 2e-4
    batch_size: int = 64
    """Global batch: split evenly across processes."""
    grad_clip: float = 1.0
    ema_decay: float = 0.995
    warmup_steps: int = 0
    """Linear learning-rate warm-up at the start of each stage."""
    lr_decay: Literal["constant", "cosine"] = "constant"
    """The learning rate after the warm-up: ``"constant"`` (the paper), or ``"cosine"``, which
    decays it to zero over the rest of each stage (``diffusers``' cosine schedule)."""

    def __post_init__(self) -> None:
        if self.lr_decay not in ("constant", "cosine"):
            raise ValueError(
                f"optim.lr_decay must be 'constant' or 'cosine', got {self.lr_decay!r}."
            )


@dataclass(frozen=True)
class BlendLossConfig:
    """The blender's objective.

    ``"paper"`` is eq. 13 as the official code implements it: ``w_body · |out − X_B| +
    w_text · |out − X_T|`` against the two branch outputs. ``"ground_truth"`` anchors the output
    to the real hands instead: ``|out − X_GT|``.
    """

    mode: Literal["paper", "ground_truth"] = "paper"
    w_body: float = 0.8
    w_text: float = 0.2


@dataclass(frozen=True)
class TrainConfig:
    """A whole training recipe: model, data, optimisation and the two-stage schedule."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    blend_loss: BlendLossConfig = field(default_factory=BlendLossConfig)
    stage1_steps: int = 1000
    """Steps training both denoisers jointly."""
    stage2_steps: int = 500
    """Steps training the blender on the frozen denoisers' outputs."""
    stage2_inputs: Literal["single_step", "sampled"] = "single_step"
    """What the blender trains on: ``"single_step"`` x0 predictions of the frozen denoisers from
    noised ground truth at random timesteps (official code), or ``"sampled"``: the branches' full
    samples, with the inference sampler, of ``stage2_windows`` training windows drawn once
    (what the blender sees at inference; see ``both2hands.training.stage2_inputs``)."""
    stage2_windows: int = 2048
    """Training windows sampled for ``stage2_inputs: sampled``."""
    stage2_guidance: float = 1.0
    """Classifier-free guidance of the text branch when sampling those windows; the model's
    ``guidance`` shows the blender the text-branch hands it will get at inference."""
    stage2_sampler: str = "dpm"
    """Sampler (``ddpm``, ``ddim``, ``dpm``) of ``stage2_inputs: sampled``, default steps."""
    seed: int = 0
    mixed_precision: Literal["no", "bf16"] = "no"
    log_every: int = 10
    checkpoint_every: int = 200
    output_dir: str = "runs/both2hands"

    def __post_init__(self) -> None:
        if self.stage1_steps < 0 or self.stage2_steps < 0:
            raise ValueError("stage1_steps and stage2_steps must be non-negative.")
        if self.stage2_inputs not in ("single_step", "sampled"):
            raise ValueError(
                f"stage2_inputs must be 'single_step' or 'sampled', got {self.stage2_inputs!r}."
            )
        if self.stage2_sampler not in ("ddpm", "ddim", "dpm"):
            raise ValueError(
                f"stage2_sampler must be 'ddpm', 'ddim' or 'dpm', got {self.stage2_sampler!r}."
            )
        check_guidance(self.stage2_guidance, "stage2_guidance")
        if self.stage2_guidance != 1.0 and self.stage2_inputs != "sampled":
            raise ValueError(
                "stage2_guidance applies to stage2_inputs: sampled only (single-step inputs "
                f"are not sampled); got stage2_guidance={self.stage2_guidance} with "
                f"stage2_inputs={self.stage2_inputs!r}."
            )
        if not self.model.hand_projection and self.blend_loss.mode == "paper":
            raise ValueError(
                "model.hand_projection: false with blend_loss.mode: paper would pull the blended "
                "global hands towards the text branch's local ones; use mode ground_truth."
            )
        if self.stage2_windows < 1:
            raise ValueError(f"stage2_windows must be positive, got {self.stage2_windows}.")
        if self.blend_loss.mode not in ("paper", "ground_truth"):
            raise ValueError(
                f"blend_loss.mode must be 'paper' or 'ground_truth', got {self.blend_loss.mode!r}."
            )

    @property
    def total_steps(self) -> int:
        """Return the number of optimisation steps over both stages."""
        return self.stage1_steps + self.stage2_steps


def load_train_config(path: str | Path) -> TrainConfig:
    """Return the training config in a YAML/JSON file; unknown keys raise naming key and file."""
    return load_config_file(TrainConfig, path)
