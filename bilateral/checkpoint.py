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

from pathlib import Path
from typing import Any

from bilateral.config import BilateralConfig
from bilateral.data import BilateralStats
from bilateral.model import NETWORKS, BilateralModel, build_networks
from both2hands.checkpoint import load_weights, read_folder_document, write_weights_folder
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
_HINT = " Train one with `bilateral train --config configs/bilateral/default.yaml`."


class BilateralCheckpointError(ValueError):
    """A model folder that is missing, corrupt, of another model or of another version."""


def save_bilateral_model(
    path: str | Path, model: BilateralModel, info: dict[str, Any] | None = None
) -> Path:
    """Write ``model`` as a folder at ``path`` atomically (an existing folder is replaced)."""
    document = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "config": config_to_dict(model.config),
        "info": info or {},
    }
    networks = {name: model.networks[name] for name in NETWORKS}
    stats = {"body": model.stats.body, "hands": model.stats.hands}
    return write_weights_folder(path, document, networks, stats)


def _document(path: Path) -> dict[str, Any]:
    return read_folder_document(
        path, FORMAT_NAME, FORMAT_VERSION, BilateralCheckpointError, "a bilateral model", _HINT
    )


def read_info(path: str | Path) -> dict[str, Any]:
    """Return the ``info`` a model folder was saved with (training summary)."""
    return _document(Path(path)).get("info", {})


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
        load_weights(module, path / f"{name}.safetensors", BilateralCheckpointError)
    try:
        stats = BilateralStats(
            body=NormalizationStats.load(path / "stats_body.safetensors"),
            hands=NormalizationStats.load(path / "stats_hands.safetensors"),
        )
    except (FileNotFoundError, ValueError) as error:
        raise BilateralCheckpointError(str(error)) from error
    return BilateralModel(config=config, stats=stats, networks=networks)
