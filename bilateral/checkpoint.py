"""Bilateral model folders: ``config.json`` + one safetensors file per network + statistics.

::

    config.json                              format "bilateral-model", version, BilateralConfig, info
    stage_one.safetensors                    weights (memory banks included, they are buffers)
    single_hand_autoencoder.safetensors
    perceptual_autoencoder.safetensors
    sampler.safetensors                      PSS: prototype memory, sampling header, generator
    stats_body.safetensors                   standardisation of the 24 body values
    stats_hands.safetensors                  standardisation of the 90 hand values

No pickle anywhere; a folder of another model or version is refused with the reason.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from bilateral.config import BilateralConfig
from bilateral.data import BilateralStats
from bilateral.model import NETWORKS, BilateralModel, build_networks
from both2hands.config import ConfigError, config_from_dict, config_to_dict
from both2hands.geometry import NormalizationStats

__all__ = [
    "DEFAULT_MODEL_PATH",
    "FORMAT_NAME",
    "BilateralCheckpointError",
    "load_bilateral_model",
    "read_info",
    "save_bilateral_model",
]

FORMAT_NAME = "bilateral-model"
FORMAT_VERSION = 1
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "assets" / "default_model"


class BilateralCheckpointError(ValueError):
    """A model folder that is missing, corrupt, of another model or of another version."""


def save_bilateral_model(
    path: str | Path, model: BilateralModel, info: dict[str, Any] | None = None
) -> Path:
    """Write ``model`` as a folder at ``path`` atomically (an existing folder is replaced)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        document = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "config": config_to_dict(model.config),
            "info": info or {},
        }
        (staging / "config.json").write_text(json.dumps(document, indent=2) + "\n")
        for name in NETWORKS:
            state = {
                key: value.detach().contiguous().cpu()
                for key, value in model.networks[name].state_dict().items()
            }
            save_file(state, str(staging / f"{name}.safetensors"))
        model.stats.body.save(staging / "stats_body.safetensors")
        model.stats.hands.save(staging / "stats_hands.safetensors")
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


def _document(path: Path) -> dict[str, Any]:
    config_path = path / "config.json"
    if not path.is_dir():
        raise BilateralCheckpointError(f"{path}: model folder not found.")
    if not config_path.is_file():
        raise BilateralCheckpointError(f"{path}: not a bilateral model folder (no config.json).")
    try:
        document = json.loads(config_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise BilateralCheckpointError(f"{config_path}: corrupt JSON ({error}).") from error
    found = document.get("format") if isinstance(document, dict) else None
    if found != FORMAT_NAME:
        raise BilateralCheckpointError(
            f"{config_path}: format is {found!r}, expected {FORMAT_NAME!r} (a model of another kind?)."
        )
    if document.get("version") != FORMAT_VERSION:
        raise BilateralCheckpointError(
            f"{config_path}: format version {document.get('version')!r}; "
            f"this bilateral reads version {FORMAT_VERSION}."
        )
    return document


def read_info(path: str | Path) -> dict[str, Any]:
    """Return the ``info`` a model folder was saved with (training summary)."""
    return _document(Path(path)).get("info", {})


def _load_weights(module: nn.Module, file: Path) -> None:
    try:
        state = load_file(str(file))
    except (SafetensorError, OSError) as error:
        raise BilateralCheckpointError(f"{file}: missing or corrupt weights ({error}).") from error
    expected = module.state_dict()
    mismatched = sorted(set(expected) ^ set(state)) + sorted(
        key for key in set(expected) & set(state) if expected[key].shape != state[key].shape
    )
    if mismatched:
        raise BilateralCheckpointError(
            f"{file}: weights do not match the folder's config (first differing tensors: "
            f"{mismatched[:3]})."
        )
    module.load_state_dict(state)


def load_bilateral_model(path: str | Path | None = None) -> BilateralModel:
    """Return the model of a folder (default: the one shipped in ``bilateral/assets``)."""
    path = DEFAULT_MODEL_PATH if path is None else Path(path)
    document = _document(path)
    try:
        config = config_from_dict(
            BilateralConfig, document.get("config", {}), source=str(path / "config.json")
        )
    except ConfigError as error:
        raise BilateralCheckpointError(str(error)) from error
    networks = build_networks(config)
    for name, module in networks.items():
        _load_weights(module, path / f"{name}.safetensors")
    try:
        stats = BilateralStats(
            body=NormalizationStats.load(path / "stats_body.safetensors"),
            hands=NormalizationStats.load(path / "stats_hands.safetensors"),
        )
    except (FileNotFoundError, ValueError) as error:
        raise BilateralCheckpointError(str(error)) from error
    return BilateralModel(config=config, stats=stats, networks=networks)
