"""Cutting long sequences into overlapping windows and adding the windows back together.

One module for every place that windows a sequence: training windows (``MotionWindows``, the
training feature bank), generation (the pipeline, the protocol, the gesture gate) and the
bilateral model. Tensor code over the frame axis only; it knows no skeleton or model.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import torch

__all__ = ["GENERATION_OVERLAP", "generation_starts", "overlap_add", "window_starts"]

GENERATION_OVERLAP = 30
"""Frames shared by consecutive generation windows (1 s at 30 fps), at most a quarter of the
window; they are cross-faded linearly."""


def window_starts(frames: int, length: int, stride: int) -> list[int]:
    """Return the window starts of a sequence: every ``stride``, and one ending on its last frame.

    A sequence of at most ``length`` frames has one window, starting at 0.
    """
    if length < 1 or stride < 1:
        raise ValueError(f"window length and stride must be positive, got {length} and {stride}.")
    if frames <= length:
        return [0]
    starts = list(range(0, frames - length + 1, stride))
    if starts[-1] + length < frames:
        starts.append(frames - length)
    return starts


def generation_starts(frames: int, window: int) -> list[int]:
    """Return the starts of the generation windows of ``frames`` frames for a model ``window``."""
    overlap = min(GENERATION_OVERLAP, window // 4)
    return window_starts(frames, window, window - overlap)


def _ramp_weights(starts: Sequence[int], index: int, length: int, dtype) -> torch.Tensor:
    """Linear ramps over the frames a window shares with its neighbours, ones elsewhere."""
    weights = torch.ones(length, dtype=dtype)
    if index > 0:
        shared = starts[index - 1] + length - starts[index]
        weights[:shared] = torch.linspace(0, 1, shared + 2, dtype=dtype)[1:-1]
    if index + 1 < len(starts):
        shared = starts[index] + length - starts[index + 1]
        weights[length - shared :] = torch.linspace(1, 0, shared + 2, dtype=dtype)[1:-1]
    return weights


def _tent_weights(length: int, dtype) -> torch.Tensor:
    """A tent: highest at the window's centre, never zero."""
    centre = (length - 1) / 2
    return 1.0 + centre - (torch.arange(length, dtype=dtype) - centre).abs()


def overlap_add(
    windows: torch.Tensor,
    starts: Sequence[int],
    frames: int,
    weights: Literal["ramp", "tent"] = "ramp",
) -> torch.Tensor:
    """Return ``(samples, frames, ...)``: the weighted mean of overlapping ``windows``.

    Args:
        windows: ``(n, samples, length, ...)``, window ``i`` covering frames
            ``starts[i] : starts[i] + length``; frames past ``frames`` (padding) are dropped.
        starts: increasing window starts, as from ``window_starts``.
        frames: frames of the result.
        weights: ``"ramp"``: each window's weight ramps linearly up over the frames it shares with
            its predecessor and down over those it shares with its successor (weights sum to one
            everywhere; generation). ``"tent"``: every window weighted by a tent over its length
            (the bilateral model).
    """
    if len(starts) != windows.shape[0]:
        raise ValueError(f"{windows.shape[0]} windows but {len(starts)} starts.")
    length = windows.shape[2]
    span = max(frames, starts[-1] + length)
    total = windows.new_zeros(windows.shape[1], span, *windows.shape[3:])
    weight_sum = windows.new_zeros(span)
    trailing = (slice(None), *([None] * (windows.dim() - 3)))
    tent = _tent_weights(length, windows.dtype) if weights == "tent" else None
    for index, start in enumerate(starts):
        weight = tent if tent is not None else _ramp_weights(starts, index, length, windows.dtype)
        total[:, start : start + length] += windows[index] * weight[trailing]
        weight_sum[start : start + length] += weight
    return total[:, :frames] / weight_sum[:frames][trailing]
