"""Model folders: the trained networks, their configs and statistics, loadable without pickle.

A model folder holds::

    config.json                     ModelConfig (format name and version, every sub-config)
    body_denoiser.safetensors       weights of each network (EMA weights when trained with EMA)
    text_denoiser.safetensors
    blender.safetensors
    stats_body.safetensors          NormalizationStats of C_B, X_B and x_T
    stats_hands_global.safetensors
    stats_hands_local.safetensors
    skeleton.json                   rest offsets the features were computed with

``Both2HandsPipeline.from_pretrained`` and the evaluator read exactly this; training writes it.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from both2hands.config import (
    ConfigError,
    check_guidance,
    check_positive,
    config_from_dict,
    config_to_dict,
)
from both2hands.diffusion import DiffusionConfig
from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.geometry.joint_limits import check_joint_limits
from both2hands.models import BlenderConfig, DenoiserConfig

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "NETWORKS",
    "STATS",
    "CheckpointError",
    "LoadedModel",
    "ModelConfig",
    "load_model_folder",
    "load_weights",
    "read_folder_document",
    "read_model_config",
    "save_model_folder",
    "upgrade_model_config",
    "write_weights_folder",
]

FORMAT_NAME = "both2hands-model"
FORMAT_VERSION = 1
NETWORKS = ("body_denoiser", "text_denoiser", "blender")
STATS = ("body", "hands_global", "hands_local")


class CheckpointError(ValueError):
    """A model folder that is missing, corrupt, from another model or from another version."""


def _body_denoiser_default() -> DenoiserConfig:
    return DenoiserConfig(body_joints=22)


def _text_denoiser_default() -> DenoiserConfig:
    return DenoiserConfig(text_dim=384)


MAX_FPS = 1000.0
"""The highest frame rate a model may work at (motion capture runs at up to a few hundred)."""

FRAMES = ("world", "canonical")
"""The frames a model can see its windows in (``ModelConfig.frame``)."""


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild a trained BOTH2Hands model."""

    body_denoiser: DenoiserConfig = field(default_factory=_body_denoiser_default)
    text_denoiser: DenoiserConfig = field(default_factory=_text_denoiser_default)
    blender: BlenderConfig = field(default_factory=BlenderConfig)
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
    text_encoder: dict[str, Any] = field(default_factory=lambda: {"name": "minilm"})
    """The text encoder's ``spec()``: which encoder (and weights) the text denoiser was trained on."""
    window: int = 150
    """Frames per generated window (paper: 150 at 30 fps)."""
    fps: float = 30.0
    clamp: float | None = None
    """Clamp x0 predictions to [-clamp, clamp] in normalised space while sampling (None: off)."""
    guidance: float = 1.0
    """Classifier-free guidance scale of the text branch when a call gives none (1: no guidance,
    as the paper). A sampling default stored with the model, because the best scale depends on
    how the model was trained (its ``condition_dropout``)."""
    hand_projection: bool = True
    """The blender reads the text branch's hands projected onto the body (eq. 8, ``X_T``). False:
    it reads the text branch's local hands ``x_T`` as they are, the paper's "w/o hand projection"
    ablation (the text branch's own output is still projected, to place it on the body)."""
    frame: str = "world"
    """The frame the networks see each window in (``both2hands.geometry.frames``): ``"world"``,
    the clip's own frame turned Y-up (models trained before canonical frames), or
    ``"canonical"``: Y-up, the window's first pelvis at the origin, its heading along +z."""
    joint_limits: tuple[float, ...] | None = None
    """The largest rotation (degrees) of each of the 30 hand joints in the output
    (``both2hands.geometry.joint_limits``): training sets it to the training data's largest angle
    plus a margin unless the recipe gives one. None: no limit (models trained before limits)."""

    def __post_init__(self) -> None:
        check_positive(window=self.window, fps=self.fps, clamp=self.clamp)
        longest = min(
            network.max_frames for network in (self.body_denoiser, self.text_denoiser, self.blender)
        )
        if self.window > longest:
            raise ValueError(
                f"window {self.window} is longer than the networks' max_frames {longest}."
            )
        if self.fps > MAX_FPS:
            raise ValueError(f"fps must be at most {MAX_FPS:g}, got {self.fps}.")
        check_guidance(self.guidance)
        check_joint_limits(self.joint_limits)
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {', '.join(FRAMES)}, got {self.frame!r}.")
        if not self.hand_projection and self.blender.residual == "text":
            raise ValueError(
                "hand_projection: false with blender residual 'text' would add the local hands "
                "x_T to global ones; use residual 'none' for the ablation without projection."
            )


@dataclass(frozen=True)
class LoadedModel:
    """The contents of a model folder, with networks built, weights loaded and set to eval mode."""

    config: ModelConfig
    networks: dict[str, nn.Module]
    stats: dict[str, NormalizationStats]
    skeleton: Skeleton
    path: Path


def _atomic_folder(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))


def write_weights_folder(
    path: str | Path,
    document: dict,
    networks: dict[str, nn.Module],
    stats: dict[str, NormalizationStats] | None = None,
    skeleton: Skeleton | None = None,
) -> Path:
    """Write a folder of weights atomically: an existing folder is replaced whole, never mixed.

    Files: ``config.json`` (``document``), ``NAME.safetensors`` per network (its state dict),
    ``stats_NAME.safetensors`` per statistics and ``skeleton.json``. Used by every model folder
    of the project (BOTH2Hands models, evaluators, bilateral models).
    """
    path = Path(path)
    staging = _atomic_folder(path)
    try:
        (staging / "config.json").write_text(json.dumps(document, indent=2) + "\n")
        for name, network in networks.items():
            state = {
                key: value.detach().contiguous().cpu()
                for key, value in network.state_dict().items()
            }
            save_file(state, str(staging / f"{name}.safetensors"))
        for name, values in (stats or {}).items():
            values.save(staging / f"stats_{name}.safetensors")
        if skeleton is not None:
            skeleton_document = {"source": skeleton.source, "offsets": skeleton.offsets.tolist()}
            (staging / "skeleton.json").write_text(json.dumps(skeleton_document) + "\n")
        if path.exists():
            backup = path.with_name(f".{path.name}.old")
            shutil.rmtree(backup, ignore_errors=True)
            os.replace(path, backup)
            os.replace(staging, path)
            shutil.rmtree(backup, ignore_errors=True)
        else:
            os.replace(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return path


def save_model_folder(
    path: str | Path,
    config: ModelConfig,
    networks: dict[str, nn.Module],
    stats: dict[str, NormalizationStats],
    skeleton: Skeleton,
) -> Path:
    """Write a model folder at ``path`` atomically (an existing folder is replaced whole)."""
    missing = [name for name in NETWORKS if name not in networks] + [
        name for name in STATS if name not in stats
    ]
    if missing:
        raise ValueError(f"save_model_folder: missing {missing}.")
    document = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "config": config_to_dict(config)}
    return write_weights_folder(
        path,
        document,
        {name: networks[name] for name in NETWORKS},
        {name: stats[name] for name in STATS},
        skeleton,
    )


def read_folder_document(
    path: str | Path,
    format_name: str,
    format_version: str,
    error: type[ValueError] = CheckpointError,
    kind: str = "model",
    hint: str = "",
) -> dict:
    """Return the ``config.json`` document of a weights folder after checking format and version.

    Raises ``error`` naming the file and what was expected; ``kind`` names the folder kind in
    messages and ``hint`` (how to make such a folder) ends the message for a missing one.
    """
    path = Path(path)
    config_path = path / "config.json"
    if not path.is_dir():
        raise error(f"{path}: {kind} folder not found.{hint}")
    if not config_path.is_file():
        raise error(f"{path}: not a both2hands {kind} folder (no config.json).{hint}")
    try:
        document = json.loads(config_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exception:
        raise error(f"{config_path}: corrupt JSON ({exception}).") from exception
    except RecursionError:
        raise error(f"{config_path}: nested too deeply to be a model config.") from None
    if not isinstance(document, dict) or document.get("format") != format_name:
        found = document.get("format") if isinstance(document, dict) else None
        raise error(
            f"{config_path}: format is {found!r}, expected {format_name!r} (a model of another kind?)."
        )
    if document.get("version") != format_version:
        raise error(
            f"{config_path}: format version {document.get('version')!r}; this both2hands reads version {format_version}."
        )
    return document


def upgrade_model_config(config: Any) -> Any:
    """Return a folder's model config in today's field names.

    Folders written while the summary loss's weight was a denoiser option hold
    ``summary_loss: w`` in each denoiser's config; the model has the summary head when ``w > 0``
    (the weight itself is a training option now, which sampling never reads).
    """
    if not isinstance(config, dict):
        return config
    upgraded = dict(config)
    for name in ("body_denoiser", "text_denoiser"):
        denoiser = upgraded.get(name)
        if isinstance(denoiser, dict) and "summary_loss" in denoiser:
            denoiser = dict(denoiser)
            weight = denoiser.pop("summary_loss")
            denoiser.setdefault("summary_head", bool(weight))
            upgraded[name] = denoiser
    return upgraded


def read_model_config(path: str | Path) -> ModelConfig:
    """Return the ``ModelConfig`` of a model folder, checking its format name and version."""
    document = read_folder_document(path, FORMAT_NAME, FORMAT_VERSION)
    config_path = Path(path) / "config.json"
    config = upgrade_model_config(document.get("config", {}))
    try:
        return config_from_dict(ModelConfig, config, source=str(config_path))
    except ConfigError as error:
        raise CheckpointError(str(error)) from error


def load_weights(module: nn.Module, file: Path, error: type[ValueError] = CheckpointError) -> None:
    """Load a safetensors state dict into ``module``, raising ``error`` for any mismatch."""
    if not file.is_file():
        raise error(f"{file}: weights file missing.")
    try:
        state = load_file(str(file))
    except (SafetensorError, OSError) as exception:
        raise error(f"{file}: corrupt safetensors file ({exception}).") from exception
    expected = module.state_dict()
    missing, unexpected = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    if missing or unexpected:
        raise error(
            f"{file}: weights do not match the config (missing {missing[:3]}, unexpected {unexpected[:3]})."
        )
    for key, value in state.items():
        if value.shape != expected[key].shape:
            raise error(
                f"{file}: tensor {key!r} has shape {tuple(value.shape)}, the config expects {tuple(expected[key].shape)}."
            )
        if value.is_floating_point() and not torch.isfinite(value).all():
            raise error(f"{file}: tensor {key!r} holds NaN or infinite values.")
    module.load_state_dict(state)


def _check_text_encoder(spec: dict[str, Any], config_path: Path) -> None:
    """Raise ``CheckpointError`` naming ``config_path`` when the recorded text encoder is not an
    installed one, or names a device this machine lacks (or one torch does not know)."""
    from both2hands.text import available_text_encoders

    name, device = spec.get("name"), spec.get("device")
    if name not in available_text_encoders():
        raise CheckpointError(
            f"{config_path}: text_encoder.name is {name!r}; expected one of "
            f"{', '.join(available_text_encoders())}."
        )
    if device is None:
        return
    try:
        kind = torch.device(device).type
    except (RuntimeError, TypeError):
        raise CheckpointError(
            f"{config_path}: text_encoder.device {device!r} is not a torch device."
        ) from None
    if kind == "cuda" and not torch.cuda.is_available():
        raise CheckpointError(
            f"{config_path}: text_encoder.device is {device!r} but no CUDA device is available; "
            "remove the key to run the text encoder on the CPU."
        )


def build_networks(config: ModelConfig) -> dict[str, nn.Module]:
    """Return a model's three networks, freshly initialised, as ``config`` sizes them (the
    denoisers given the schedule's ᾱ, which a ``skip_connection`` reads)."""
    from both2hands.models import CrossAttentionBlender, HandDenoiser

    alphas_cumprod = config.diffusion.alphas_cumprod()
    return {
        "body_denoiser": HandDenoiser(config.body_denoiser, alphas_cumprod),
        "text_denoiser": HandDenoiser(config.text_denoiser, alphas_cumprod),
        "blender": CrossAttentionBlender(config.blender),
    }


def load_model_folder(path: str | Path, device: torch.device | str = "cpu") -> LoadedModel:
    """Return the networks (eval mode), statistics, skeleton and config of a model folder."""

    path = Path(path)
    config = read_model_config(path)
    _check_text_encoder(config.text_encoder, path / "config.json")
    networks = build_networks(config)
    for name, module in networks.items():
        load_weights(module, path / f"{name}.safetensors")
        module.to(device).eval().requires_grad_(False)
    stats = {}
    for name in STATS:
        try:
            stats[name] = NormalizationStats.load(path / f"stats_{name}.safetensors")
        except (FileNotFoundError, ValueError) as error:
            raise CheckpointError(str(error)) from error
    try:
        skeleton_document = json.loads((path / "skeleton.json").read_text())
        skeleton = Skeleton(
            offsets=torch.tensor(skeleton_document["offsets"], dtype=torch.float64),
            source=str(skeleton_document.get("source", "checkpoint")),
        )
    except (OSError, json.JSONDecodeError, KeyError, ValueError, TypeError) as error:
        raise CheckpointError(f"{path / 'skeleton.json'}: missing or corrupt ({error}).") from error
    return LoadedModel(config=config, networks=networks, stats=stats, skeleton=skeleton, path=path)
