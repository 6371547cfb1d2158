"""``HandMotionEvaluator``: the trained evaluator networks behind one object, and its folder format.

An evaluator folder holds (no pickle)::

    config.json                     format, version, EvaluatorConfig, training summary, validity
    motion_encoder.safetensors      weights of each network
    text_projection.safetensors
    hand_autoencoder.safetensors
    stats_retrieval.safetensors     NormalizationStats of the wrist-relative hands (30, 9)
    stats_autoencoder.safetensors   NormalizationStats of the single-hand features (2, 135)
    skeleton.json                   rest offsets the features are computed with

All networks are in eval mode without gradients, so every call is deterministic.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from both2hands.checkpoint import load_weights, read_folder_document, write_weights_folder
from both2hands.config import ConfigError, config_from_dict, config_to_dict
from both2hands.evaluation.features import ClipFeatures, clips_features, pad_sequences
from both2hands.evaluation.networks import (
    EvaluatorConfig,
    HandAutoencoder,
    MotionEncoder,
    TextProjection,
)
from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.motion import Motion

if TYPE_CHECKING:
    from both2hands.text import TextEncoder

__all__ = [
    "DEFAULT_EVALUATOR_PATH",
    "EVALUATOR_FORMAT",
    "EvaluatorError",
    "HandMotionEvaluator",
]

DEFAULT_EVALUATOR_PATH = Path(__file__).resolve().parents[1] / "assets" / "evaluator"
EVALUATOR_FORMAT = "both2hands-evaluator"
EVALUATOR_VERSION = 1
NETWORKS = ("motion_encoder", "text_projection", "hand_autoencoder")
STATS = ("retrieval", "autoencoder")
_BATCH = 64  # clips per motion-encoder call


class EvaluatorError(ValueError):
    """An evaluator folder that is missing, corrupt, of another kind or of another version."""


@dataclass
class HandMotionEvaluator:
    """The evaluator: embeds motions and texts into one space and hands into FHD features.

    Attributes:
        config: network sizes and the text encoder's spec.
        networks: ``motion_encoder``, ``text_projection``, ``hand_autoencoder``.
        stats: normalisation of the ``retrieval`` and ``autoencoder`` inputs.
        skeleton: the skeleton motions are turned into features on.
        info: what ``train_evaluator`` recorded (training summary, validity figures).
    """

    config: EvaluatorConfig
    networks: dict[str, nn.Module]
    stats: dict[str, NormalizationStats]
    skeleton: Skeleton
    info: dict[str, Any] = field(default_factory=dict)
    _text_encoder: Any = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        for module in self.networks.values():
            module.eval().requires_grad_(False)

    @property
    def text_encoder(self) -> TextEncoder:
        """Return the frozen sentence encoder named in the config (built on first use)."""
        if self._text_encoder is None:
            from both2hands.text import CachedTextEncoder, build_text_encoder

            self._text_encoder = CachedTextEncoder(build_text_encoder(self.config.text_encoder))
        return self._text_encoder

    def features(self, motions: Sequence[Motion]) -> list[ClipFeatures]:
        """Return the evaluator inputs of each motion, computed on the evaluator's skeleton."""
        return clips_features(motions, self.skeleton)

    @torch.inference_mode()
    def embed_features(self, retrieval: Sequence[torch.Tensor]) -> torch.Tensor:
        """Return unit motion embeddings ``(clips, embed_dim)``.

        ``retrieval`` holds each clip's wrist-relative hands ``(frames_i, 30, 9)``.
        """
        order = sorted(range(len(retrieval)), key=lambda index: retrieval[index].shape[0])
        embeddings = torch.empty(len(retrieval), self.config.embed_dim)
        for start in range(0, len(order), _BATCH):
            rows = order[start : start + _BATCH]
            batch, padding = pad_sequences(
                [self.stats["retrieval"].normalize(retrieval[r]) for r in rows]
            )
            embeddings[rows] = self.networks["motion_encoder"](batch, padding)
        return embeddings

    def embed_motions(self, motions: Sequence[Motion]) -> torch.Tensor:
        """Return unit motion embeddings ``(clips, embed_dim)`` of motions (of their hands).

        Features are computed one batch at a time, so memory stays bounded for any number of
        motions.
        """
        order = sorted(range(len(motions)), key=lambda index: motions[index].num_frames)
        embeddings = torch.empty(len(motions), self.config.embed_dim)
        for start in range(0, len(order), _BATCH):
            rows = order[start : start + _BATCH]
            features = self.features([motions[row] for row in rows])
            embeddings[rows] = self.embed_features([f.retrieval for f in features])
        return embeddings

    @torch.inference_mode()
    def embed_texts(self, texts: Sequence[str]) -> torch.Tensor:
        """Return unit text embeddings ``(texts, embed_dim)`` in the motion embedding space."""
        return self.networks["text_projection"](self.text_encoder.encode(list(texts)))

    @torch.inference_mode()
    def hand_features(self, hands_local: torch.Tensor) -> torch.Tensor:
        """Return FHD features ``(frames, 2 * autoencoder_latent)`` of hands ``(frames, 2, 135)``.

        Each hand goes through the single-hand autoencoder's encoder; the two latents (left,
        right) are concatenated per frame.
        """
        latent = self.networks["hand_autoencoder"].encode(
            self.stats["autoencoder"].normalize(hands_local)
        )
        return latent.flatten(-2)

    def save(self, path: str | Path) -> Path:
        """Write the evaluator folder at ``path`` atomically (an existing one is replaced)."""
        document = {
            "format": EVALUATOR_FORMAT,
            "version": EVALUATOR_VERSION,
            "config": config_to_dict(self.config),
            "info": self.info,
        }
        networks = {name: self.networks[name] for name in NETWORKS}
        stats = {name: self.stats[name] for name in STATS}
        return write_weights_folder(path, document, networks, stats, self.skeleton)

    @classmethod
    def load(cls, path: str | Path | None = None) -> HandMotionEvaluator:
        """Return the evaluator of a folder (default: the one shipped with the package)."""
        path = DEFAULT_EVALUATOR_PATH if path is None else Path(path)
        document = _read_document(path)
        try:
            config = config_from_dict(
                EvaluatorConfig, document.get("config", {}), source=str(path / "config.json")
            )
        except ConfigError as error:
            raise EvaluatorError(str(error)) from error
        networks = {
            "motion_encoder": MotionEncoder(config),
            "text_projection": TextProjection(config),
            "hand_autoencoder": HandAutoencoder(config),
        }
        for name, module in networks.items():
            load_weights(module, path / f"{name}.safetensors", error=EvaluatorError)
        try:
            stats = {
                name: NormalizationStats.load(path / f"stats_{name}.safetensors") for name in STATS
            }
            skeleton_document = json.loads((path / "skeleton.json").read_text())
            skeleton = Skeleton(
                offsets=torch.tensor(skeleton_document["offsets"], dtype=torch.float64),
                source=str(skeleton_document.get("source", "evaluator")),
            )
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise EvaluatorError(
                f"{path}: missing or corrupt statistics/skeleton ({error})."
            ) from error
        return cls(config, networks, stats, skeleton, info=document.get("info", {}))


def _read_document(path: Path) -> dict[str, Any]:
    return read_folder_document(
        path,
        EVALUATOR_FORMAT,
        EVALUATOR_VERSION,
        error=EvaluatorError,
        kind="evaluator",
        hint=" Train one with `both2hands evaluator train --data DIR --out DIR`.",
    )
