"""Branch outputs for the blender's training, sampled as at inference (``stage2.inputs: sampled``).

At inference the blender receives the two branches' *full samples*: the body branch, which does
not read the text, gives plausible but arbitrary hand shapes, and the text branch gives the
requested ones. Single-step x0 predictions from noised ground truth (the official recipe) are
close to the real hands at small timesteps for *both* branches, so a blender trained on them
learns to trust the body branch, which at inference overrides the text. ``sample_branch_outputs``
draws ``count`` training windows once, samples both frozen branches on them with the inference
sampler, projects the text branch onto the body (eq. 8), and keeps the results (float16) for
stage 2 to train on. The draw is seeded, so a resumed run rebuilds (or reloads) the same set.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from tqdm.auto import tqdm

from both2hands.diffusion import MotionDiffusion
from both2hands.generation import SamplingSettings, sample_normalized_branches
from both2hands.geometry import Skeleton
from both2hands.models import HandDenoiser
from both2hands.training.data import FeatureBank

__all__ = ["SampledBranchOutputs", "sample_branch_outputs"]

_FORMAT = "both2hands.stage2_inputs"


@dataclass(frozen=True)
class SampledBranchOutputs:
    """Frozen-branch samples of some training windows; hands normalised, ``(n, window, 30, 9)``."""

    windows: torch.Tensor
    """``(n,)`` window indices into the ``FeatureBank``."""
    text_index: torch.Tensor
    """``(n,)`` the description each window's text branch was sampled from."""
    hands_body: torch.Tensor
    """``X_B`` of the body branch."""
    hands_text: torch.Tensor
    """``X_T``: the text branch's local hands projected onto the window's body (``x_T`` itself
    without hand projection)."""

    def __len__(self) -> int:
        return int(self.windows.numel())

    def save(self, path: Path, key: dict) -> None:
        """Write the set to ``path`` (atomically), tagged with ``key`` (what it was made from)."""
        temporary = path.with_name(f".{path.name}.tmp")
        tensors = {name: getattr(self, name).contiguous() for name in self.__dataclass_fields__}
        try:
            save_file(tensors, str(temporary), metadata={"format": _FORMAT, "key": json.dumps(key)})
            temporary.replace(path)
        finally:
            temporary.unlink(missing_ok=True)

    @classmethod
    def load(cls, path: Path, key: dict) -> SampledBranchOutputs | None:
        """Return the set saved at ``path`` if it was made from ``key``, else None."""
        if not path.is_file():
            return None
        with safe_open(str(path), framework="pt") as handle:
            metadata = handle.metadata() or {}
        if metadata.get("format") != _FORMAT or json.loads(metadata.get("key", "null")) != key:
            return None
        return cls(**load_file(str(path)))


@torch.inference_mode()
def sample_branch_outputs(
    bank: FeatureBank,
    text_table: torch.Tensor,
    denoisers: tuple[HandDenoiser, HandDenoiser],
    diffusion: MotionDiffusion,
    skeleton: Skeleton,
    *,
    count: int,
    sampler: str,
    num_steps: int | None,
    seed: int,
    batch_size: int = 64,
    device: torch.device | str = "cpu",
    show_progress: bool = False,
    guidance: float = 1.0,
    hand_projection: bool = True,
    timing_temperature: float | None = None,
) -> SampledBranchOutputs:
    """Return both frozen branches' samples on ``count`` distinct training windows.

    Args:
        bank: the training windows; ``text_table`` the text input of each of its texts.
        denoisers: the (frozen, eval-mode) body and text denoisers.
        count: how many windows (all of them if the bank has fewer).
        sampler, num_steps, guidance: the inference sampler (as ``sample_branches``).
        hand_projection: keep the text branch's hands projected (``X_T``) or local (``x_T``).
        timing_temperature: the text denoiser's timing draw (None: its own setting).
        seed: seeds which windows, which of their texts, and the sampling noise.
    """
    body_denoiser, text_denoiser = denoisers
    networks = {"body_denoiser": body_denoiser, "text_denoiser": text_denoiser}
    settings = SamplingSettings(
        sampler=sampler, num_steps=num_steps, timing_temperature=timing_temperature
    )
    generator = torch.Generator().manual_seed(seed)
    windows = torch.randperm(len(bank), generator=generator)[: min(count, len(bank))]
    parts: dict[str, list[torch.Tensor]] = {"text_index": [], "hands_body": [], "hands_text": []}
    for start in tqdm(
        range(0, len(windows), batch_size),
        desc="sampling stage-2 inputs",
        unit="batch",
        disable=not show_progress,
    ):
        batch = bank.batch(windows[start : start + batch_size], generator=generator).to(device)
        hands_body, hands_local, projected = sample_normalized_branches(
            networks,
            bank.stats,
            skeleton,
            diffusion,
            batch.body,
            text_table[batch.text_index.cpu()].to(device, torch.float32),
            body_denoiser=True,
            settings=settings,
            guidance=guidance,
            padding=batch.padding,
            generator=generator,
        )
        hands_text = projected if hand_projection else hands_local
        parts["text_index"].append(batch.text_index.cpu())
        parts["hands_body"].append(hands_body.cpu().half())
        parts["hands_text"].append(hands_text.cpu().half())
    return SampledBranchOutputs(windows=windows, **{k: torch.cat(v) for k, v in parts.items()})
