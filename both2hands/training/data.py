"""Training windows as normalised feature tensors, computed once per clip and gathered per step.

FK runs once per clip when the bank is built; a training step only gathers frames. Windows
shorter than the model window (short clips, clip ends) are padded by repeating the last frame and
masked out of the loss.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.geometry.frames import CanonicalFrame, canonical_frames, up_axis_rotation
from both2hands.motion import Motion
from both2hands.motion.windows import window_starts

__all__ = ["FeatureBank", "FeatureBatch", "fit_feature_stats"]

STREAMS = ("body", "hands_global", "hands_local")


@dataclass(frozen=True)
class FeatureBatch:
    """One batch of windows, normalised; shapes ``(batch, frames, joints, 9)``."""

    body: torch.Tensor
    """``C_B`` ``(batch, frames, 22, 9)``."""
    hands_global: torch.Tensor
    """``X_B`` ``(batch, frames, 30, 9)``."""
    hands_local: torch.Tensor
    """``x_T`` ``(batch, frames, 30, 9)``."""
    padding: torch.Tensor
    """``(batch, frames)`` True at padding frames."""
    text_index: torch.Tensor
    """``(batch,)`` index into ``FeatureBank.texts`` of each window's description."""

    def to(self, device: torch.device | str) -> FeatureBatch:
        """Return the batch on ``device``."""
        return FeatureBatch(*(getattr(self, name).to(device) for name in self.__dataclass_fields__))


_FRAMED = ("body", "hands_global")  # the streams a change of frame moves (x_T is local)


def _clip_features(motion: Motion, skeleton: Skeleton) -> dict[str, torch.Tensor]:
    """Return the clip's features, its global ones turned Y-up when its file is not."""
    features = motion.features(skeleton, dtype=torch.float32)
    streams = {
        "body": features.body_global,
        "hands_global": features.hands_global,
        "hands_local": features.hands_local,
    }
    if motion.up_axis != "y":
        upright = CanonicalFrame(up_axis_rotation(motion.up_axis), torch.zeros(3))
        streams.update({name: upright.apply(streams[name]) for name in _FRAMED})
    return streams


def fit_feature_stats(frames: dict[str, torch.Tensor]) -> dict[str, NormalizationStats]:
    """Return standard-score statistics of each stream ``(frames, joints, 9)``."""
    return {name: NormalizationStats.fit(frames[name], feature_dims=2) for name in STREAMS}


class FeatureBank:
    """All windows of a set of clips, as normalised features in memory.

    Attributes:
        frames: per stream, the normalised features of all clips concatenated ``(total, J, 9)``.
        starts: ``(windows,)`` first frame of each window in ``frames``.
        lengths: ``(windows,)`` number of real frames of each window (≤ ``window``).
        last_frames: ``(windows,)`` index in ``frames`` of each window's last real frame.
        text_ids: ``(windows, K)`` indices into ``texts`` of the clip's descriptions, -1 padded.
        texts: the distinct descriptions.
        gesture_labels: ``(total frames, 2)`` per-frame gesture label of each hand (-1: none),
            or None when a clip has no ``gesture_labels`` (``window_weights`` needs them).
        stats: the normalisation statistics used.
    """

    def __init__(
        self,
        motions: Sequence[Motion],
        skeleton: Skeleton,
        window: int,
        stride: int,
        min_frames: int = 1,
        stats: dict[str, NormalizationStats] | None = None,
        text_kind: str = "hand",
        frame: str = "world",
    ) -> None:
        if window < 1 or stride < 1:
            raise ValueError(f"window and stride must be positive, got {window} and {stride}.")
        clips = [motion for motion in motions if motion.num_frames >= min_frames]
        if not clips:
            raise ValueError(
                f"No clip has at least {min_frames} frames ({len(motions)} clips given)."
            )
        self.window = window
        self.texts: list[str] = []
        text_position: dict[str, int] = {}
        if frame not in ("world", "canonical"):
            raise ValueError(f"frame must be 'world' or 'canonical', got {frame!r}.")
        self.frame = frame
        per_clip = [_clip_features(motion, skeleton) for motion in clips]
        raw = {name: torch.cat([clip[name] for clip in per_clip]) for name in STREAMS}

        starts, lengths, last_frames, text_rows, offset = [], [], [], [], 0
        for motion in clips:
            sentences = motion.texts.get(text_kind, [])
            if not sentences:
                raise ValueError(
                    f"{motion.source}: clip has no {text_kind!r} description to train on."
                )
            ids = []
            for sentence in sentences:
                if sentence not in text_position:
                    text_position[sentence] = len(self.texts)
                    self.texts.append(sentence)
                ids.append(text_position[sentence])
            for start in window_starts(motion.num_frames, window, stride):
                length = min(window, motion.num_frames - start)
                starts.append(offset + start)
                lengths.append(length)
                last_frames.append(offset + start + length - 1)
                text_rows.append(ids)
            offset += motion.num_frames
        self.starts = torch.tensor(starts)
        self.lengths = torch.tensor(lengths)
        width = max(len(row) for row in text_rows)
        self.text_ids = torch.tensor([row + [-1] * (width - len(row)) for row in text_rows])
        self.last_frames = torch.tensor(last_frames)
        self._raw: dict[str, torch.Tensor] = {}
        self.window_frames: CanonicalFrame | None = None
        if frame == "canonical":
            # Each window in its own canonical frame, set by its first frame (geometry.frames).
            self._raw = {name: raw[name] for name in _FRAMED}
            self.window_frames = canonical_frames(raw["body"][self.starts][:, None])
        if stats is None:
            stats = fit_feature_stats(raw) if frame == "world" else self._canonical_stats(raw)
        self.stats = stats
        self.frames = {
            name: self.stats[name].normalize(raw[name]) for name in STREAMS if name not in self._raw
        }
        labels = [motion.extras.get("gesture_labels") for motion in clips]
        self.gesture_labels = (
            torch.cat([torch.as_tensor(np.asarray(label), dtype=torch.long) for label in labels])
            if all(label is not None for label in labels)
            else None
        )

    def window_weights(self, balance: float) -> torch.Tensor:
        """Return each window's sampling weight ``(windows,)`` for ``DataConfig.balance_gestures``.

        A frame's hand weighs ``(f_label / f_max) ** -balance``, ``f`` the label's frequency over
        all frames and hands (unlabelled: 1); a window weighs the mean over its real frames.
        """
        if self.gesture_labels is None:
            raise ValueError(
                "data.balance_gestures needs per-frame gesture_labels in every training clip "
                "(synthetic data has them; BOTH57M and AMASS clips do not): set it to 0."
            )
        labels = self.gesture_labels
        counts = torch.bincount(labels[labels >= 0]).double()
        per_label = (counts / counts.max()).clamp_min(1e-12) ** -balance
        per_label[counts == 0] = 1.0
        frame = torch.where(labels >= 0, per_label[labels.clamp_min(0)], 1.0).mean(1)
        cumulative = torch.cat((frame.new_zeros(1), frame.cumsum(0)))
        ends = self.starts + self.lengths
        return ((cumulative[ends] - cumulative[self.starts]) / self.lengths).float()

    def __len__(self) -> int:
        return int(self.starts.numel())

    def _gather(self, name: str, indices: torch.Tensor, frame_index: torch.Tensor) -> torch.Tensor:
        """Return the stream ``name`` of windows ``indices``, normalised, in the model's frame."""
        if name not in self._raw:
            return self.frames[name][frame_index]
        frames = CanonicalFrame(
            self.window_frames.rotation[indices], self.window_frames.origin[indices]
        )
        return self.stats[name].normalize(frames.apply(self._raw[name][frame_index]))

    def _canonical_stats(self, raw: dict[str, torch.Tensor]) -> dict[str, NormalizationStats]:
        """Return statistics of every window's real frames in its canonical frame (x_T as is)."""
        stats = {"hands_local": NormalizationStats.fit(raw["hands_local"], feature_dims=2)}
        offsets = torch.arange(self.window)
        sums: dict[str, list] = {name: [0, 0.0, 0.0] for name in _FRAMED}
        for first in range(0, len(self), 256):
            indices = torch.arange(first, min(first + 256, len(self)))
            frame_index = torch.minimum(
                self.starts[indices, None] + offsets, self.last_frames[indices, None]
            )
            real = offsets[None, :] < self.lengths[indices, None]
            frames = CanonicalFrame(
                self.window_frames.rotation[indices], self.window_frames.origin[indices]
            )
            for name in _FRAMED:
                values = frames.apply(self._raw[name][frame_index])[real].double()
                total = sums[name]
                total[0] += values.shape[0]
                total[1] = total[1] + values.sum(0)
                total[2] = total[2] + (values * values).sum(0)
        for name, (count, first_moment, second_moment) in sums.items():
            mean = first_moment / count
            spread = (second_moment / count - mean * mean).clamp_min(0).sqrt()
            scale = torch.where(spread < 1e-6, torch.ones_like(spread), spread)
            stats[name] = NormalizationStats(shift=mean.float(), scale=scale.float())
        return stats

    def batch(
        self, indices: torch.Tensor, generator: torch.Generator | None = None
    ) -> FeatureBatch:
        """Return the windows ``indices`` ``(batch,)``, each with one of its texts drawn at random."""
        offsets = torch.arange(self.window)
        frame_index = self.starts[indices, None] + offsets
        frame_index = torch.minimum(frame_index, self.last_frames[indices, None])
        padding = offsets[None, :] >= self.lengths[indices, None]
        ids = self.text_ids[indices]
        counts = (ids >= 0).sum(1)
        choice = (torch.rand(len(indices), generator=generator) * counts).long()
        streams = {name: self._gather(name, indices, frame_index) for name in STREAMS}
        return FeatureBatch(
            body=streams["body"],
            hands_global=streams["hands_global"],
            hands_local=streams["hands_local"],
            padding=padding,
            text_index=ids.gather(1, choice[:, None]).squeeze(1),
        )
