"""Per-dimension normalisation statistics for feature tensors, saved as safetensors (no pickle)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file

__all__ = ["NormalizationStats"]

Mode = Literal["standard", "minmax"]
_EPS = 1e-6


@dataclass(frozen=True)
class NormalizationStats:
    """Affine per-dimension normalisation ``(x - shift) / scale`` over a feature shape.

    ``mode="standard"`` uses the mean and standard deviation; ``mode="minmax"`` maps the training
    range of each dimension to ``[-1, 1]`` (the official BOTH2Hands code does this for positions).
    Dimensions whose spread is below ``1e-6`` keep a scale of 1, so constant features pass through
    shifted but never divided by zero.

    Attributes:
        shift: ``feature_shape`` tensor subtracted first.
        scale: ``feature_shape`` tensor divided by next.
        mode: how the statistics were fitted.
    """

    shift: torch.Tensor
    scale: torch.Tensor
    mode: Mode = "standard"

    def __post_init__(self) -> None:
        if self.shift.shape != self.scale.shape:
            raise ValueError(
                f"shift {tuple(self.shift.shape)} and scale {tuple(self.scale.shape)} differ in shape."
            )

    @property
    def feature_shape(self) -> tuple[int, ...]:
        """Return the trailing shape these statistics apply to."""
        return tuple(self.shift.shape)

    @classmethod
    def fit(
        cls, features: torch.Tensor, feature_dims: int = 2, mode: Mode = "standard"
    ) -> NormalizationStats:
        """Return statistics of ``features`` ``(..., *feature_shape)`` over all leading axes.

        ``feature_dims`` is how many trailing axes form the feature shape (2 for ``(joints, 9)``).
        """
        if features.dim() <= feature_dims:
            raise ValueError(
                f"features of shape {tuple(features.shape)} have no sample axis to fit over."
            )
        flat = features.reshape(-1, *features.shape[features.dim() - feature_dims :]).double()
        if not torch.isfinite(flat).all():
            raise ValueError("features contain NaN or Inf; cannot fit normalisation statistics.")
        if mode == "standard":
            shift, spread = flat.mean(0), flat.std(0, unbiased=False)
        elif mode == "minmax":
            low, high = flat.min(0).values, flat.max(0).values
            shift, spread = (high + low) / 2, (high - low) / 2
        else:
            raise ValueError(
                f"Unknown normalisation mode {mode!r}; expected 'standard' or 'minmax'."
            )
        scale = torch.where(spread < _EPS, torch.ones_like(spread), spread)
        return cls(shift=shift.float(), scale=scale.float(), mode=mode)

    def _check(self, features: torch.Tensor) -> None:
        if tuple(features.shape[features.dim() - len(self.feature_shape) :]) != self.feature_shape:
            raise ValueError(
                f"features of shape {tuple(features.shape)} do not end in the statistics' shape {self.feature_shape}."
            )

    def normalize(self, features: torch.Tensor) -> torch.Tensor:
        """Return ``(features - shift) / scale`` with the input's dtype and device."""
        self._check(features)
        return (features - self.shift.to(features)) / self.scale.to(features)

    def denormalize(self, features: torch.Tensor) -> torch.Tensor:
        """Return ``features * scale + shift``, the inverse of ``normalize``."""
        self._check(features)
        return features * self.scale.to(features) + self.shift.to(features)

    def save(self, path: str | Path) -> None:
        """Write the statistics to a ``.safetensors`` file (atomically)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        save_file(
            {"shift": self.shift.contiguous(), "scale": self.scale.contiguous()},
            str(tmp),
            metadata={
                "mode": self.mode,
                "format": json.dumps({"both2hands": "NormalizationStats", "version": 1}),
            },
        )
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> NormalizationStats:
        """Return statistics read from a file written by ``save``."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: normalisation statistics file not found.")
        try:
            tensors = load_file(str(path))
            with safe_open(str(path), framework="pt") as handle:
                metadata = handle.metadata() or {}
        except (SafetensorError, OSError) as error:
            raise ValueError(f"{path}: not a safetensors statistics file ({error}).") from error
        missing = {"shift", "scale"} - tensors.keys()
        if missing:
            raise ValueError(f"{path}: statistics file lacks tensor(s) {sorted(missing)}.")
        mode = metadata.get("mode", "standard")
        if mode not in ("standard", "minmax"):
            raise ValueError(f"{path}: unknown normalisation mode {mode!r} in metadata.")
        for name in ("shift", "scale"):
            if not torch.isfinite(tensors[name]).all():
                raise ValueError(f"{path}: tensor {name!r} holds NaN or infinite values.")
        if not (tensors["scale"] > 0).all():
            raise ValueError(f"{path}: tensor 'scale' must be above 0 everywhere (it divides).")
        return cls(shift=tensors["shift"], scale=tensors["scale"], mode=mode)
