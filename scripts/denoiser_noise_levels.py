"""How far each denoiser's x0 prediction is from the clean hands at each noise level.

Usage: python scripts/denoiser_noise_levels.py [--checkpoint MODEL] [--data data/synthetic]
    [--split val] [--clips 64] [--timesteps 0 10 50 100 250 500 750 900 999] [--out levels.json]

Each clip's first window (in the model's frame, normalised by its statistics) is noised to step t
with one seeded draw, and both denoisers predict x0 from it: the body denoiser from the clip's
body, the text denoiser from the clip's first hand sentence and, for a model with timing bins,
the ground truth's bins (as training tells them). Printed per t: the mean absolute error of each
prediction over the real frames (features in standard scores), that of the noisy input itself
scaled back (``x_t / sqrt(ᾱ_t)``, what passing the input through would give), and the text
prediction's high-frequency content: its mean absolute second difference over the ground
truth's. A denoiser that uses its input has an error that falls towards 0 as t does. For a
denoiser whose skip connection has Wiener's gate (``skip_detail_scale``), the learned detail
deviations s are printed too.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from both2hands.checkpoint import load_model_folder
from both2hands.diffusion import MotionDiffusion
from both2hands.motion.dataset import load_clips
from both2hands.text import build_text_encoder
from both2hands.training.data import FeatureBank
from both2hands.training.objectives import true_timing

DEFAULT_MODEL = Path(__file__).resolve().parents[1] / "both2hands" / "assets" / "default_model"
DEFAULT_STEPS = (0, 10, 50, 100, 250, 500, 750, 900, 999)


def _masked_mean(values: torch.Tensor, real: torch.Tensor) -> float:
    """Return the mean of ``values`` ``(batch, frames, joints, 9)`` over the ``real`` frames."""
    per_frame = values.abs().mean((-1, -2))
    return float((per_frame * real).sum() / real.sum())


def second_difference(hands: torch.Tensor, real: torch.Tensor) -> float:
    """Return the mean absolute second difference over time, where all three frames are real."""
    both = real[:, 2:] & real[:, 1:-1] & real[:, :-2]
    return _masked_mean(hands[:, 2:] - 2 * hands[:, 1:-1] + hands[:, :-2], both)


def noise_levels(
    checkpoint: str | Path,
    data: str | Path,
    split: str,
    clips: int,
    timesteps: list[int],
    seed: int = 0,
) -> dict:
    """Return the per-timestep errors (see the module docstring) as a JSON-ready dict."""
    model = load_model_folder(checkpoint)
    body_denoiser = model.networks["body_denoiser"]
    text_denoiser = model.networks["text_denoiser"]
    motions = load_clips(data, split=split)[:clips]
    if not motions:
        raise SystemExit(f"{data}: split {split!r} has no clips.")
    window = model.config.window
    bank = FeatureBank(
        motions, model.skeleton, window, window, stats=model.stats, frame=model.config.frame
    )
    offsets = torch.tensor([0, *[m.num_frames for m in motions]]).cumsum(0)[:-1]
    first = torch.isin(bank.starts, offsets).nonzero().squeeze(1)  # each clip's first window
    batch = bank.batch(first)
    encoder = build_text_encoder(model.config.text_encoder)
    texts = [bank.texts[int(bank.text_ids[i, 0])] for i in first]  # each clip's first sentence
    text = text_denoiser.encode_text(encoder, texts).float()
    timing = true_timing(text_denoiser, batch)
    diffusion = MotionDiffusion(model.config.diffusion)
    alphas_cumprod = diffusion.alphas_cumprod()
    real = ~batch.padding
    truth_detail = second_difference(batch.hands_local, real)
    rows = []
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for t in timesteps:
            steps = torch.full((len(texts),), t)
            noise = torch.randn(batch.hands_local.shape, generator=generator)
            noisy_text = diffusion.add_noise(batch.hands_local, noise, steps)
            noisy_body = diffusion.add_noise(batch.hands_global, noise, steps)
            text_x0 = text_denoiser(
                noisy_text, steps, text=text, padding_mask=batch.padding, timing=timing
            )
            body_x0 = body_denoiser(noisy_body, steps, body=batch.body, padding_mask=batch.padding)
            scale = float(alphas_cumprod[t].sqrt())
            rows.append(
                {
                    "timestep": t,
                    "alpha_bar": float(alphas_cumprod[t]),
                    "text_error": _masked_mean(text_x0 - batch.hands_local, real),
                    "body_error": _masked_mean(body_x0 - batch.hands_global, real),
                    "input_error": _masked_mean(noisy_text / scale - batch.hands_local, real)
                    if scale > 1e-3
                    else None,
                    "text_detail_ratio": second_difference(text_x0, real) / truth_detail,
                }
            )
    scales = {
        name: detail_scales(network)
        for name, network in (("text", text_denoiser), ("body", body_denoiser))
        if hasattr(network, "skip_log_scale")
    }
    return {
        "checkpoint": str(checkpoint),
        "split": split,
        "clips": len(texts),
        "rows": rows,
        "detail_scales": scales,
    }


def detail_scales(denoiser: torch.nn.Module) -> dict[str, float]:
    """Return the quartiles and extremes of a Wiener-gated skip connection's learned detail
    deviations s (``skip_detail_scale``), one per hand joint and feature."""
    values = denoiser.skip_log_scale.detach().exp().flatten()
    quartiles = torch.quantile(values, torch.tensor([0.25, 0.5, 0.75]))
    return {
        "min": float(values.min()),
        "q25": float(quartiles[0]),
        "median": float(quartiles[1]),
        "q75": float(quartiles[2]),
        "max": float(values.max()),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", default=str(DEFAULT_MODEL))
    parser.add_argument("--data", default="data/synthetic")
    parser.add_argument("--split", default="val")
    parser.add_argument("--clips", type=int, default=64)
    parser.add_argument("--timesteps", type=int, nargs="+", default=list(DEFAULT_STEPS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    result = noise_levels(
        args.checkpoint, args.data, args.split, args.clips, args.timesteps, args.seed
    )
    print(f"{result['clips']} clips of {args.split}, the first window of each")
    print("   t   ᾱ_t     text error  body error  input error  text detail / truth")
    for row in result["rows"]:
        passed = "—" if row["input_error"] is None else f"{row['input_error']:.4f}"
        print(
            f"{row['timestep']:4d}  {row['alpha_bar']:.3f}   {row['text_error']:.4f}      "
            f"{row['body_error']:.4f}      {passed:>7}      {row['text_detail_ratio']:.3f}"
        )
    for name, scales in result["detail_scales"].items():
        print(
            f"{name} denoiser's learned detail deviations s (Wiener gate): "
            + ", ".join(f"{key} {value:.3f}" for key, value in scales.items())
        )
    if args.out:
        args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
