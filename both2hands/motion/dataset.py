"""Training clips and fixed-length windows, the same for the synthetic dataset and BOTH57M.

``load_clips`` reads either source into ``Motion`` records; ``MotionWindows`` cuts them into
windows of ``WindowConfig.length`` frames every ``stride`` frames (plus one window ending on the
last frame, so every frame is covered) and pads clips shorter than a window by repeating their last
frame, with ``mask`` marking the real frames. ``collate_windows`` stacks windows into a batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from both2hands.motion.motion import Motion
from both2hands.motion.windows import window_starts

__all__ = ["MotionWindow", "MotionWindows", "WindowConfig", "collate_windows", "load_clips"]

POSE_FIELDS = ("root_translation", "root_orient", "body_pose", "hand_pose")
_PICKLE_SUFFIXES = (".p", ".pkl")


def load_clips(source: str | Path, split: str | None = None) -> list[Motion]:
    """Return the clips of a synthetic dataset split or of a BOTH57M file, in their stored order.

    Args:
        source: a synthetic dataset folder (with ``manifest.json``) or a BOTH57M ``.p``/``.pkl``.
        split: for a synthetic folder, one of ``train`` (default), ``val``, ``test``,
            ``test_heldout_phrasing``; must be ``None`` for BOTH57M, which has no official splits.
    """
    path = Path(source)
    if path.is_dir():
        from both2hands.motion.synthetic import load_synthetic_split

        return load_synthetic_split(path, split or "train")
    if path.suffix.lower() in _PICKLE_SUFFIXES:
        from both2hands.motion import load_both57m

        if split is not None:
            raise ValueError(f"{path}: a BOTH57M file has no splits; got split={split!r}.")
        return load_both57m(path)
    raise ValueError(f"{path}: expected a synthetic dataset folder or a BOTH57M .p file.")


@dataclass(frozen=True)
class WindowConfig:
    """How clips are cut into training windows.

    Attributes:
        length: frames per window (the paper uses 150 at 30 fps).
        stride: frames between the starts of consecutive windows of a clip.
        min_frames: clips shorter than this are dropped (set it to ``length`` to drop every clip
            that would need padding, as the official BOTH2Hands code does).
    """

    length: int = 150
    stride: int = 75
    min_frames: int = 1

    def __post_init__(self) -> None:
        if self.length < 1 or self.stride < 1 or self.min_frames < 1:
            raise ValueError(
                f"Invalid window config {self}: length, stride and min_frames must be >= 1."
            )


@dataclass(frozen=True)
class MotionWindow:
    """A window of a clip; after ``collate_windows``, a batch with a leading ``batch`` axis.

    Attributes:
        root_translation: ``(window, 3)`` float32.
        root_orient: ``(window, 3)`` axis-angle.
        body_pose: ``(window, 21, 3)`` axis-angle.
        hand_pose: ``(window, 30, 3)`` axis-angle, left hand 15 then right hand 15.
        mask: ``(window,)`` bool, True on real frames, False on padding.
        clip: index of the clip in the dataset's clip list (``(batch,)`` int64 when batched).
        start: first frame of the window in its clip (``(batch,)`` int64 when batched).
        hand_texts: the clip's hand descriptions (a tuple per window when batched).
        body_texts: the clip's body descriptions (a tuple per window when batched).
    """

    root_translation: torch.Tensor
    root_orient: torch.Tensor
    body_pose: torch.Tensor
    hand_pose: torch.Tensor
    mask: torch.Tensor
    clip: int | torch.Tensor
    start: int | torch.Tensor
    hand_texts: tuple
    body_texts: tuple

    def to(self, device: torch.device | str) -> MotionWindow:
        """Return the window with its tensors on ``device``."""
        moved = {f.name: getattr(self, f.name) for f in fields(self)}
        return replace(
            self, **{k: v.to(device) for k, v in moved.items() if isinstance(v, torch.Tensor)}
        )


class MotionWindows(Dataset):
    """A torch ``Dataset`` of fixed-length windows over a list of clips (one frame rate)."""

    def __init__(self, clips: Sequence[Motion], config: WindowConfig | None = None) -> None:
        self.config = config or WindowConfig()
        kept = [clip for clip in clips if clip.num_frames >= self.config.min_frames]
        if not kept:
            raise ValueError(f"No clip has at least min_frames={self.config.min_frames} frames.")
        rates = {clip.fps for clip in kept}
        if len(rates) > 1:
            raise ValueError(
                f"Clips have different frame rates {sorted(rates)}; resample them first."
            )
        self.fps = rates.pop()
        self.clips = kept
        self._poses = [
            {name: torch.from_numpy(getattr(c, name).astype(np.float32)) for name in POSE_FIELDS}
            for c in kept
        ]
        self.windows = [
            (index, start)
            for index, clip in enumerate(kept)
            for start in window_starts(clip.num_frames, self.config.length, self.config.stride)
        ]

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, item: int) -> MotionWindow:
        index, start = self.windows[item]
        clip, length = self.clips[index], self.config.length
        real = min(length, clip.num_frames - start)
        frames = torch.arange(start, start + length).clamp(
            max=clip.num_frames - 1
        )  # pad: repeat the last
        mask = torch.arange(length) < real
        return MotionWindow(
            **{name: pose[frames] for name, pose in self._poses[index].items()},
            mask=mask,
            clip=index,
            start=start,
            hand_texts=tuple(clip.texts.get("hand", ())),
            body_texts=tuple(clip.texts.get("body", ())),
        )


def collate_windows(windows: Sequence[MotionWindow]) -> MotionWindow:
    """Return the windows stacked into one batch (tensors ``(batch, window, ...)``)."""
    return MotionWindow(
        **{
            name: torch.stack([getattr(w, name) for w in windows])
            for name in (*POSE_FIELDS, "mask")
        },
        clip=torch.tensor([w.clip for w in windows], dtype=torch.int64),
        start=torch.tensor([w.start for w in windows], dtype=torch.int64),
        hand_texts=tuple(w.hand_texts for w in windows),
        body_texts=tuple(w.body_texts for w in windows),
    )
