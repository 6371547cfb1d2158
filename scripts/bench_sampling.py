"""Print seconds per generated sample for the paper procedure and the fast samplers.

For each model size (the paper's and the CPU default, random weights: timing only) and one
150-frame window at batch 1, times
  paper:  both branches x 1000 DDPM steps, then 3 blending passes;
  ddim:   both branches x 50 DDIM steps, then 3 blending passes;
  dpm:    both branches x 20 DPM-Solver++ steps, then 3 blending passes;
all in one run, with each one's speedup over the paper procedure. The last line reads
`speedup_vs_paper=<ratio>`: the DPM-Solver++ path's speedup on the CPU default model.

Usage: python scripts/bench_sampling.py [--paper-steps 1000] [--device cpu]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
import yaml

from both2hands.checkpoint import ModelConfig
from both2hands.config import config_from_dict
from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.models import CrossAttentionBlender, HandDenoiser
from both2hands.projection import project_normalized
from both2hands.sampling import blend, sample_branches

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "both2hands"


def _model_config(name: str) -> ModelConfig:
    data = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
    return config_from_dict(ModelConfig, data["model"], source=str(CONFIGS / f"{name}.yaml"))


def _time_procedure(config: ModelConfig, sampler: str, steps: int, device: str) -> float:
    torch.manual_seed(0)
    body_model = HandDenoiser(config.body_denoiser).to(device).eval()
    text_model = HandDenoiser(config.text_denoiser).to(device).eval()
    blender = CrossAttentionBlender(config.blender).to(device).eval()
    frames = config.window
    body = torch.randn(1, frames, 22, 9, device=device)
    text = torch.randn(1, config.text_denoiser.text_dim, device=device)
    start = time.perf_counter()
    samples = sample_branches(
        MotionDiffusion(config.diffusion),
        (1, frames, 30, 9),
        body_denoiser=body_model,
        body=body,
        text_denoiser=text_model,
        text=text,
        sampler=sampler,
        num_steps=steps,
        generator=torch.Generator(device).manual_seed(0),
    )
    # Identity statistics: the cost of projecting (inverse and forward kinematics) is the same.
    stats = {
        name: NormalizationStats(
            torch.zeros(shape, device=device), torch.ones(shape, device=device)
        )
        for name, shape in (("body", (22, 9)), ("hands_global", (30, 9)), ("hands_local", (30, 9)))
    }
    projected = project_normalized(samples.hands_local, body, stats, Skeleton.default())
    blend(blender, samples.hands_body, projected, passes=3)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--paper-steps", type=int, default=1000, help="DDPM steps of the paper procedure"
    )
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()

    procedures = [("paper", "ddpm", args.paper_steps), ("ddim", "ddim", 50), ("dpm", "dpm", 20)]
    print(f"device {args.device}, {torch.get_num_threads()} threads, batch 1, one window")
    speedup = float("nan")
    for size in ("paper", "default"):
        config = _model_config(size)
        _time_procedure(config, "dpm", 2, args.device)  # warm-up
        seconds = {
            name: _time_procedure(config, sampler, steps, args.device)
            for name, sampler, steps in procedures
        }
        width = config.body_denoiser.latent_dim
        print(
            f"{size} model (d={width}, N={config.body_denoiser.num_layers}, {config.window} frames):"
        )
        for name, sampler, steps in procedures:
            ratio = seconds["paper"] / seconds[name]
            print(
                f"  {name:5s} ({sampler}-{steps}, 2 branches + 3 blends): {seconds[name]:8.3f} s/sample  x{ratio:.1f}"
            )
        speedup = seconds["paper"] / seconds["dpm"]
    print(f"speedup_vs_paper={speedup:.1f}")


if __name__ == "__main__":
    main()
