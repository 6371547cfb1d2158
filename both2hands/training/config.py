"""The typed training configuration; a YAML recipe in ``configs/`` is loaded strictly into it.

A recipe may start from another with ``base: PATH`` (relative to the file) and hold only what
differs (``both2hands.config.read_config_mapping``). Recipes and run folders written before the
two stages had their own sections are read in today's names (``upgrade_recipe``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from both2hands.checkpoint import ModelConfig, upgrade_model_config
from both2hands.config import (
    ConfigError,
    check_guidance,
    check_positive,
    check_timing_temperature,
    load_config_file,
)

__all__ = [
    "MAX_SEED",
    "STAGE2_FIELDS",
    "TEMPORAL_NORMS",
    "BlendLossConfig",
    "DataConfig",
    "OptimConfig",
    "Stage1Config",
    "Stage2Config",
    "TrainConfig",
    "load_train_config",
    "upgrade_recipe",
]


MAX_SEED = 2**32 - 1
"""The largest training seed: each step's seed is derived from it (``step_seed``) and must stay
within the 64 bits a torch generator takes."""


@dataclass(frozen=True)
class DataConfig:
    """Where the clips come from and how they are cut into windows."""

    source: str = "data/synthetic"
    """A synthetic dataset folder or a BOTH57M ``.p`` file."""
    train_split: str = "train"
    """The split of a synthetic folder (ignored for a BOTH57M file, which has none)."""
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

    def __post_init__(self) -> None:
        check_positive(stride=self.stride, min_frames=self.min_frames, max_clips=self.max_clips)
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
    """Linear learning-rate warm-up at the start of each stage; the rate then stays at ``lr``."""

    def __post_init__(self) -> None:
        check_positive(lr=self.lr, batch_size=self.batch_size)
        _check_non_negative(
            weight_decay=self.weight_decay, grad_clip=self.grad_clip, warmup_steps=self.warmup_steps
        )
        if not 0 <= self.ema_decay <= 1:
            raise ValueError(f"ema_decay must lie in [0, 1], got {self.ema_decay}.")


def _check_non_negative(**values: float) -> None:
    for name, value in values.items():
        if value < 0:
            raise ValueError(f"{name} must be non-negative, got {value}.")


TEMPORAL_NORMS = ("l1", "l2")
"""How the velocity and acceleration terms measure an error: ``l1`` its absolute value, ``l2`` its
square (MDM's geometric losses)."""


def _check_norm(section: str, norm: str, key: str = "temporal_norm") -> None:
    if norm not in TEMPORAL_NORMS:
        raise ValueError(
            f"{section}.{key} must be one of {', '.join(TEMPORAL_NORMS)}, got {norm!r}."
        )


def _check_temporal(section: str, velocity: float, acceleration: float) -> None:
    if velocity < 0 or acceleration < 0:
        raise ValueError(
            f"{section}.velocity_loss and acceleration_loss must be non-negative, got "
            f"{velocity} and {acceleration}."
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
    velocity_loss: float = 0.0
    """Weight of the L1 error of the output's frame-to-frame differences against the ground
    truth's (``ground_truth`` mode; 0: none)."""
    acceleration_loss: float = 0.0
    """Weight of the same on second differences (0: none)."""
    temporal_norm: str = "l1"
    """``l1``: the velocity and acceleration terms take absolute errors; ``l2``: squared ones
    (MDM's form)."""

    def __post_init__(self) -> None:
        _check_norm("blend_loss", self.temporal_norm)
        if self.mode not in ("paper", "ground_truth"):
            raise ValueError(
                f"blend_loss.mode must be 'paper' or 'ground_truth', got {self.mode!r}."
            )
        _check_temporal("blend_loss", self.velocity_loss, self.acceleration_loss)
        if self.mode == "paper" and (self.velocity_loss or self.acceleration_loss):
            raise ValueError(
                "blend_loss.velocity_loss and acceleration_loss compare with the ground truth; "
                "use them with blend_loss.mode: ground_truth."
            )


@dataclass(frozen=True)
class Stage1Config:
    """Stage 1: both denoisers trained jointly."""

    steps: int = 1000
    summary_loss: float = 0.0
    """Weight of the text denoiser's auxiliary summary loss: the L1 error of its summary head
    (``model.text_denoiser.summary_head``) against each hand's mean local features over the
    window, on the samples whose text is not dropped (0: none)."""
    timing_loss: float = 0.0
    """Weight of the cross-entropy of the text denoiser's timing head
    (``model.text_denoiser.timing_bins``) against each hand's true activity bin, on the samples
    whose text is not dropped (0: none)."""
    velocity_loss: float = 0.0
    """Weight of the L1 error of both denoisers' x0 frame-to-frame differences against the ground
    truth's, as MDM's geometric losses (0: none)."""
    acceleration_loss: float = 0.0
    """Weight of the same on second differences (0: none)."""
    temporal_signal_power: float = 0.0
    """Each sample's velocity and acceleration terms are weighted by ``ᾱ_t ** power``, the
    signal fraction of its noised input raised to this power: 0 weights every timestep alike;
    larger values keep the terms to the low-noise steps, where the motion is already decided, and
    away from the noisy ones, where an L1 penalty on differences favours a still hand."""
    temporal_norm: str = "l1"
    """``l1``: the velocity and acceleration terms take absolute errors (a total-variation
    penalty, which favours held poses joined by steps); ``l2``: squared ones (MDM's form), which
    charge small changes little and large ones much."""
    reconstruction_norm: str = "l1"
    """How both denoisers' x0 error is measured: ``l1`` the paper's (eq. 5, 9), whose minimiser
    under uncertainty is the median; ``l2`` the squared error (MDM's), whose minimiser is the
    mean."""

    def __post_init__(self) -> None:
        _check_temporal("stage1", self.velocity_loss, self.acceleration_loss)
        _check_norm("stage1", self.temporal_norm)
        _check_norm("stage1", self.reconstruction_norm, "reconstruction_norm")
        if self.temporal_signal_power < 0:
            raise ValueError(
                "stage1.temporal_signal_power must be non-negative, got "
                f"{self.temporal_signal_power}."
            )
        if self.steps < 0:
            raise ValueError(f"stage1.steps must be non-negative, got {self.steps}.")
        for name in ("summary_loss", "timing_loss"):
            if getattr(self, name) < 0:
                raise ValueError(f"stage1.{name} must be non-negative, got {getattr(self, name)}.")


@dataclass(frozen=True)
class Stage2Config:
    """Stage 2: the blender trained on the frozen denoisers' outputs."""

    steps: int = 500
    inputs: Literal["single_step", "sampled"] = "single_step"
    """What the blender trains on: ``"single_step"`` x0 predictions of the frozen denoisers from
    noised ground truth at random timesteps (official code), or ``"sampled"``: the branches' full
    samples, with the inference sampler, of ``windows`` training windows drawn once (what the
    blender sees at inference; see ``both2hands.training.stage2_inputs``)."""
    windows: int = 2048
    """Training windows sampled for ``inputs: sampled``."""
    guidance: float = 1.0
    """Classifier-free guidance of the text branch when sampling those windows; the model's
    ``guidance`` shows the blender the text-branch hands it will get at inference."""
    sampler: str = "dpm"
    """Sampler (``ddpm``, ``ddim``, ``dpm``) of ``inputs: sampled``, default steps."""
    timing_temperature: float | None = None
    """The text denoiser's timing draw when sampling those windows (``timing_bins``; None: the
    model's ``timing_temperature``, what the blender gets at inference)."""

    def __post_init__(self) -> None:
        if self.steps < 0:
            raise ValueError(f"stage2.steps must be non-negative, got {self.steps}.")
        if self.inputs not in ("single_step", "sampled"):
            raise ValueError(
                f"stage2.inputs must be 'single_step' or 'sampled', got {self.inputs!r}."
            )
        if self.sampler not in ("ddpm", "ddim", "dpm"):
            raise ValueError(
                f"stage2.sampler must be 'ddpm', 'ddim' or 'dpm', got {self.sampler!r}."
            )
        check_guidance(self.guidance, "stage2.guidance")
        if self.guidance != 1.0 and self.inputs != "sampled":
            raise ValueError(
                "stage2.guidance applies to stage2.inputs: sampled only (single-step inputs "
                f"are not sampled); got stage2.guidance={self.guidance} with "
                f"stage2.inputs={self.inputs!r}."
            )
        if self.windows < 1:
            raise ValueError(f"stage2.windows must be positive, got {self.windows}.")
        if self.timing_temperature is not None:
            check_timing_temperature(self.timing_temperature, "stage2.timing_temperature")


@dataclass(frozen=True)
class TrainConfig:
    """A whole training recipe: model, data, optimisation and the two-stage schedule."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    stage1: Stage1Config = field(default_factory=Stage1Config)
    stage2: Stage2Config = field(default_factory=Stage2Config)
    blend_loss: BlendLossConfig = field(default_factory=BlendLossConfig)
    seed: int = 0
    mixed_precision: Literal["no", "bf16"] = "no"
    log_every: int = 10
    checkpoint_every: int = 200
    output_dir: str = "runs/both2hands"

    def __post_init__(self) -> None:
        check_positive(log_every=self.log_every, checkpoint_every=self.checkpoint_every)
        if not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"seed must lie in [0, {MAX_SEED}], got {self.seed}.")
        if self.mixed_precision not in ("no", "bf16"):
            raise ValueError(
                f"mixed_precision must be 'no' or 'bf16', got {self.mixed_precision!r}."
            )
        if not self.model.hand_projection and self.blend_loss.mode == "paper":
            raise ValueError(
                "model.hand_projection: false with blend_loss.mode: paper would pull the blended "
                "global hands towards the text branch's local ones; use mode ground_truth."
            )
        head = self.model.text_denoiser.summary_head
        if bool(self.stage1.summary_loss) != head:
            raise ValueError(
                "stage1.summary_loss trains model.text_denoiser.summary_head: set both (a positive "
                "weight and summary_head: true) or neither; got "
                f"stage1.summary_loss={self.stage1.summary_loss} with summary_head={head}."
            )

        bins = self.model.text_denoiser.timing_bins
        if bool(self.stage1.timing_loss) != bool(bins):
            raise ValueError(
                "stage1.timing_loss trains the timing head of model.text_denoiser.timing_bins: set "
                f"both (positive) or neither; got stage1.timing_loss={self.stage1.timing_loss} "
                f"with timing_bins={bins}."
            )
        if self.stage2.timing_temperature is not None and not bins:
            raise ValueError(
                "stage2.timing_temperature sets the timing draw of model.text_denoiser.timing_bins, "
                "which is 0."
            )

    @property
    def total_steps(self) -> int:
        """Return the number of optimisation steps over both stages."""
        return self.stage1.steps + self.stage2.steps


STAGE2_FIELDS = (
    "model.blender",
    "model.hand_projection",
    "model.guidance",
    "model.clamp",
    "blend_loss",
    "stage2",
)
"""The recipe sections stage 1 never reads (the blender, its loss and inputs, sampling defaults).
Two recipes that differ only in these, ``output_dir`` and logging share their stage 1
(``both2hands train --init-from``)."""

_RENAMED = {
    "stage1_steps": ("stage1", "steps"),
    "stage2_steps": ("stage2", "steps"),
    "stage2_inputs": ("stage2", "inputs"),
    "stage2_windows": ("stage2", "windows"),
    "stage2_guidance": ("stage2", "guidance"),
    "stage2_sampler": ("stage2", "sampler"),
}
_REMOVED = {
    ("optim", "lr_decay"): (
        "constant",
        "the cosine decay was tried and not adopted (docs/results.md); the rate is constant "
        "after the warm-up",
    ),
    ("data", "mirror"): (
        False,
        "training on mirrored clips was tried and not adopted (docs/results.md)",
    ),
}


def upgrade_recipe(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Return a recipe mapping written in an earlier format in today's names.

    The flat ``stage1_steps`` and ``stage2_*`` fields move into ``stage1:`` and ``stage2:``; the
    summary-loss weight moves from ``model.text_denoiser.summary_loss`` to
    ``stage1.summary_loss`` (the model keeps ``summary_head``); the removed ``optim.lr_decay``
    and ``data.mirror`` are dropped where they hold their old default and refused otherwise, as
    is a file that spells a field both ways.
    """
    data = dict(data)
    for old, (section, name) in _RENAMED.items():
        if old in data:
            data[section] = _moved_into(data, section, name, data.pop(old), old, source)
    model = data.get("model")
    denoiser = model.get("text_denoiser") if isinstance(model, dict) else None
    if isinstance(denoiser, dict) and "summary_loss" in denoiser:
        weight = denoiser["summary_loss"]
        data["stage1"] = _moved_into(
            data, "stage1", "summary_loss", weight, "model.text_denoiser.summary_loss", source
        )
    if isinstance(model, dict):
        data["model"] = upgrade_model_config(model)
    for (section, name), (default, why) in _REMOVED.items():
        values = data.get(section)
        if isinstance(values, dict) and name in values:
            if values[name] != default:
                raise ConfigError(
                    f"{source}: {section}.{name}: {values[name]!r} is no longer an option: {why}. "
                    f"Remove the key."
                )
            data[section] = {key: value for key, value in values.items() if key != name}
    return data


def _moved_into(
    data: dict[str, Any], section: str, name: str, value: Any, old: str, source: str
) -> dict[str, Any]:
    """Return ``data[section]`` with ``name: value`` added, the new place of the old key ``old``."""
    values = data.get(section) or {}
    if not isinstance(values, dict):
        return values  # not a mapping: the strict loading names it
    if name in values:
        raise ConfigError(
            f"{source}: both '{old}' and '{section}.{name}' are set; '{old}' is the old name of "
            f"'{section}.{name}': keep only the new one."
        )
    return {**values, name: value}


def load_train_config(path: str | Path) -> TrainConfig:
    """Return the training config in a YAML/JSON file, with its ``base:`` chain merged in;
    unknown keys raise naming the key and the file that holds it."""
    return load_config_file(TrainConfig, path, upgrade=upgrade_recipe)
