"""Print seconds per generated sample for the paper procedure and the fast samplers.

For each model size (the paper's and the CPU default, random weights: timing only) and one
window of that model's length (``model.window``) at batch 1, times
  paper:  both branches x 1000 DDPM steps, then 3 blending passes;
  ddim:   both branches x 50 DDIM steps, then 3 blending passes;
  dpm:    both branches x 20 DPM-Solver++ steps, then 3 blending passes;
  fast:   the same with ``--fast-steps`` DPM-Solver++ steps (with ``--fast-steps`` other than 20);
all in one run, with each one's speedup over the paper procedure. The last line reads
`speedup_vs_paper=<ratio> paper_size_speedup=<ratio>`: the fast path's speedup (DPM-Solver++ at
``--fast-steps``, default 20) on the CPU default model (the last of ``--configs``) and at the
paper's size (the first of ``--configs``).

The text branch reads "make a fist" encoded as the pipeline encodes it
(``HandDenoiser.encode_text``: sentence embedding, plus word tokens for a denoiser with
``text_tokens``), by the model's own text encoder; where its weights are not on this machine (the
paper's CLIP ViT-L/14), by a random open_clip tower of the same width (``tiny-clip``: CLIP's
tokenizer, so the same tokens). Encoding is not timed.

Usage: python scripts/bench_sampling.py [--paper-steps 1000] [--fast-steps 20] [--device cpu] [--runs 1]
    [--out record.json]
    [--configs paper default]   # names in configs/both2hands or YAML files with a model: section

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
import yaml

from both2hands.benchmarking import recorded_run
from both2hands.checkpoint import ModelConfig, build_networks
from both2hands.config import config_from_dict
from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import NormalizationStats, Skeleton
from both2hands.models import HandDenoiser
from both2hands.projection import blender_text_input, project_normalized
from both2hands.sampling import blend, sample_branches
from both2hands.text import MissingTextEncoderWeightsError, build_text_encoder

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "both2hands"
PROMPT = "make a fist"


def _model_config(name: str) -> ModelConfig:
    """Return the model config of ``configs/both2hands/<name>.yaml`` or of the YAML file ``name``."""
    path = CONFIGS / f"{name}.yaml" if (CONFIGS / f"{name}.yaml").is_file() else Path(name)
    data = yaml.safe_load(path.read_text())
    return config_from_dict(ModelConfig, data["model"], source=str(path))


def _text_input(config: ModelConfig, text_model: HandDenoiser) -> tuple[torch.Tensor, str]:
    """Return the text denoiser's input for ``PROMPT`` ``(1, dim)`` or ``(1, 1 + L, dim)`` and
    the name of the encoder that made it."""
    try:
        encoder = build_text_encoder(config.text_encoder)
    except MissingTextEncoderWeightsError:
        spec = {"name": "tiny-clip", "embed_dim": config.text_denoiser.text_dim}
        return text_model.encode_text(build_text_encoder(spec), [PROMPT]), "tiny-clip stand-in"
    return text_model.encode_text(encoder, [PROMPT]), encoder.name


def _time_procedure(
    config: ModelConfig,
    networks: dict[str, torch.nn.Module],
    text: torch.Tensor,
    sampler: str,
    steps: int,
    device: str,
) -> float:
    """Return the seconds of one sample: both branches, projection and 3 blending passes."""
    frames = config.window
    body = torch.randn(1, frames, 22, 9, device=device)
    start = time.perf_counter()
    samples = sample_branches(
        MotionDiffusion(config.diffusion),
        (1, frames, 30, 9),
        body_denoiser=networks["body_denoiser"],
        body=body,
        text_denoiser=networks["text_denoiser"],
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
    text_hands = blender_text_input(samples.hands_local, projected, config.hand_projection)
    blend(networks["blender"], samples.hands_body, text_hands, passes=3)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--paper-steps", type=int, default=1000, help="DDPM steps of the paper procedure"
    )
    parser.add_argument(
        "--fast-steps", type=int, default=20, help="DPM-Solver++ steps of the fast path"
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--runs", type=int, default=1, help="times each procedure is timed")
    parser.add_argument(
        "--configs",
        nargs="+",
        default=["paper", "default"],
        help="model sizes: names in configs/both2hands or YAML files with a model: section",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    with recorded_run(args.out, "bench_sampling", argv):
        procedures = [("paper", "ddpm", args.paper_steps), ("ddim", "ddim", 50), ("dpm", "dpm", 20)]
        fast = "dpm"
        if args.fast_steps != 20:
            procedures.append(("fast", "dpm", args.fast_steps))
            fast = "fast"
        print(f"device {args.device}, {torch.get_num_threads()} threads, batch 1, one window")
        speedups = []
        for size in args.configs:
            config = _model_config(size)
            torch.manual_seed(0)
            networks = build_networks(config)
            networks = {name: network.to(args.device).eval() for name, network in networks.items()}
            text, encoder = _text_input(config, networks["text_denoiser"])
            text = text.to(args.device)
            _time_procedure(config, networks, text, "dpm", 2, args.device)  # warm-up
            # Each run times every procedure once, in turn, so load hits them alike; the ratios
            # are taken within a run.
            runs = [
                {
                    name: _time_procedure(config, networks, text, sampler, steps, args.device)
                    for name, sampler, steps in procedures
                }
                for _ in range(args.runs)
            ]
            width = config.body_denoiser.latent_dim
            print(
                f"{Path(size).stem} model (d={width}, N={config.body_denoiser.num_layers}, "
                f"{config.window} frames, text {tuple(text.shape[1:])} from {encoder}), "
                f"median of {args.runs} run(s) (range):"
            )
            for name, sampler, steps in procedures:
                times = [run[name] for run in runs]
                ratios = [run["paper"] / run[name] for run in runs]
                print(
                    f"  {name:5s} ({sampler}-{steps}, 2 branches + 3 blends): "
                    f"{statistics.median(times):8.3f} s/sample ({min(times):.3f}-{max(times):.3f})"
                    f"  x{statistics.median(ratios):.1f} ({min(ratios):.1f}-{max(ratios):.1f})"
                )
            speedups.append(statistics.median(run["paper"] / run[fast] for run in runs))
        print(f"speedup_vs_paper={speedups[-1]:.1f} paper_size_speedup={speedups[0]:.1f}")


if __name__ == "__main__":
    main()
