"""Writing a whole synthetic dataset: sample clip specs and texts, render, store atomically."""

from __future__ import annotations

import dataclasses
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from both2hands.motion.synthetic.coupling import ClipSpec, sample_clip
from both2hands.motion.synthetic.generator import render_clips
from both2hands.motion.synthetic.shapes import GESTURE_NAMES
from both2hands.motion.synthetic.store import (
    FORMAT,
    FORMAT_VERSION,
    MANIFEST,
    SPLITS,
    write_json,
    write_npz,
)
from both2hands.motion.synthetic.text import ClipTexts, describe_clip

__all__ = [
    "GENERATOR_VERSION",
    "HELDOUT_SPLIT",
    "SynthConfig",
    "clip_rng",
    "sample_split_clip",
    "split_sizes",
    "write_dataset",
]

GENERATOR_VERSION = "2.1.0"
"""Bumped whenever the same seed would give different data.

2.1.0: the tremor blends at most 2.5 % towards relaxed (was 6 %), so the hands' jerk is the real
captures'; every other draw is the same. 2.0.0: every clip draws from its own random stream
(``clip_rng``); labels and quaternion signs are decided on rounded values. 1.0.0 drew all clips
from one stream.
"""
HELDOUT_SPLIT = "test_heldout_phrasing"


@dataclass(frozen=True)
class SynthConfig:
    """How a synthetic dataset is generated, besides its size and seed.

    Attributes:
        min_frames: shortest clip, frames.
        max_frames: longest clip, frames (lengths are uniform in ``[min_frames, max_frames]``).
        fps: frame rate.
        val_fraction: share of clips in ``val``.
        test_fraction: share of clips in ``test``.
        heldout_fraction: share of clips in ``test_heldout_phrasing``.
        chunk_clips: clips rendered at once (bounds memory; does not change the output).
    """

    min_frames: int = 60
    max_frames: int = 300
    fps: float = 30.0
    val_fraction: float = 0.05
    test_fraction: float = 0.075
    heldout_fraction: float = 0.075
    chunk_clips: int = 512

    def __post_init__(self) -> None:
        if not 2 <= self.min_frames <= self.max_frames:
            raise ValueError(
                "Clip lengths need 2 <= min_frames <= max_frames, "
                f"got {self.min_frames} and {self.max_frames}."
            )
        held = self.val_fraction + self.test_fraction + self.heldout_fraction
        if min(self.val_fraction, self.test_fraction, self.heldout_fraction) < 0 or held >= 1:
            raise ValueError("Split fractions must be non-negative and leave clips for train.")
        if self.fps <= 0 or self.chunk_clips < 1:
            raise ValueError(f"Invalid fps {self.fps} or chunk_clips {self.chunk_clips}.")


def split_sizes(num_clips: int, config: SynthConfig) -> dict[str, int]:
    """Return the number of clips of each split; every split has one when there are enough clips."""
    fractions = (config.val_fraction, config.test_fraction, config.heldout_fraction)
    least = 1 if num_clips >= len(SPLITS) else 0
    held = [max(least, round(f * num_clips)) if f > 0 else 0 for f in fractions]
    return dict(zip(SPLITS, [num_clips - sum(held), *held], strict=True))


def clip_rng(seed: int, split: str, index: int) -> np.random.Generator:
    """Return the random stream of clip ``index`` (counted within ``split``) of dataset ``seed``.

    Each clip has its own stream, spawned from ``(seed, split, index)`` by ``SeedSequence``, so a
    changed draw in one clip changes no other clip, and the first clips of a split are the same
    whatever the dataset's size.
    """
    sequence = np.random.SeedSequence(seed, spawn_key=(SPLITS.index(split), index))
    return np.random.default_rng(sequence)


def sample_split_clip(
    seed: int, split: str, index: int, config: SynthConfig
) -> tuple[ClipSpec, ClipTexts]:
    """Return the spec and texts of clip ``index`` of ``split``, drawn from its own stream."""
    rng = clip_rng(seed, split, index)
    frames = int(rng.integers(config.min_frames, config.max_frames + 1))
    spec = sample_clip(rng, frames, config.fps)
    return spec, describe_clip(rng, spec, heldout=split == HELDOUT_SPLIT)


def _record(index: int, spec: ClipSpec, texts: ClipTexts) -> dict:
    return {
        "index": index,
        "frames": spec.frames,
        "texts": {"hand": [s.text for s in texts.hand], "body": [s.text for s in texts.body]},
        "templates": {
            "hand": [list(s.templates) for s in texts.hand],
            "body": [list(s.templates) for s in texts.body],
        },
        "spec": dataclasses.asdict(spec),
    }


def _write_split(
    folder: Path, split: str, first: int, specs: list[ClipSpec], config: SynthConfig
) -> int:
    """Render ``specs`` chunk by chunk into the split's ``.npz``; return its number of frames."""
    lengths = np.array([spec.frames for spec in specs], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    frames = int(offsets[-1])
    arrays = {
        "offsets": offsets,
        "clip_index": np.arange(first, first + len(specs), dtype=np.int64),
        "root_translation": np.empty((frames, 3), np.float32),
        "root_orient": np.empty((frames, 3), np.float32),
        "body_pose": np.empty((frames, 21, 3), np.float32),
        "hand_pose": np.empty((frames, 30, 3), np.float32),
        "gesture_labels": np.empty((frames, 2), np.int8),
    }
    for chunk in range(0, len(specs), config.chunk_clips):
        batch = render_clips(specs[chunk : chunk + config.chunk_clips], config.fps)
        rows = slice(offsets[chunk], offsets[min(chunk + config.chunk_clips, len(specs))])
        for name in ("root_translation", "root_orient", "body_pose", "hand_pose", "gesture_labels"):
            arrays[name][rows] = getattr(batch, name)
    write_npz(folder / f"{split}.npz", arrays)
    return frames


def _write_all(
    folder: Path, num_clips: int, seed: int, config: SynthConfig, show_progress: bool
) -> None:
    splits = {}
    first = 0
    progress = tqdm(total=num_clips, desc="synthetic clips", unit="clip", disable=not show_progress)
    for split, size in split_sizes(num_clips, config).items():
        drawn = [sample_split_clip(seed, split, k, config) for k in range(size)]
        specs, texts = [d[0] for d in drawn], [d[1] for d in drawn]
        frames = _write_split(folder, split, first, specs, config)
        write_json(
            folder / f"{split}.json",
            [_record(first + k, s, t) for k, (s, t) in enumerate(zip(specs, texts, strict=True))],
        )
        splits[split] = {
            "first_index": first,
            "clips": size,
            "frames": frames,
            "arrays": f"{split}.npz",
            "records": f"{split}.json",
        }
        first += size
        progress.update(size)
    progress.close()
    write_json(
        folder / MANIFEST,
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "generator_version": GENERATOR_VERSION,
            "seed": seed,
            "num_clips": num_clips,
            "fps": config.fps,
            "config": dataclasses.asdict(config),
            "gesture_names": list(GESTURE_NAMES),
            "pose_dtype": "float32",
            "splits": splits,
        },
    )


def write_dataset(
    out: str | Path,
    num_clips: int = 2000,
    seed: int = 0,
    show_progress: bool = False,
    config: SynthConfig | None = None,
) -> Path:
    """Write a synthetic dataset folder and return the path of its ``manifest.json``.

    The folder is written next to ``out`` under a temporary name and renamed when complete, so a
    failure leaves nothing behind. ``out`` must not exist or be an empty folder. The same
    ``GENERATOR_VERSION``, ``seed``, ``num_clips`` and ``config`` give byte-identical files.
    """
    out = Path(out)
    if num_clips < 1:
        raise ValueError(f"--clips must be at least 1, got {num_clips}.")
    if seed < 0:
        raise ValueError(f"--seed must be non-negative, got {seed}.")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(
            f"{out}: already exists and is not an empty folder; choose a new --out."
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(temporary, ignore_errors=True)
    temporary.mkdir()
    try:
        _write_all(temporary, num_clips, seed, config or SynthConfig(), show_progress)
        if out.exists():
            out.rmdir()
        temporary.rename(out)
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    return out / MANIFEST
