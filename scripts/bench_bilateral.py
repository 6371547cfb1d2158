"""Benchmark the bilateral model on this CPU: stage-one latency per 64-frame sequence at the
paper's sizes (C = 128, 3 MHA per branch and in the decoder) and PSS latency per sample.

Random weights (latency does not depend on them). Threads: ``--threads`` (default 1, as
``OMP_NUM_THREADS=1``). The last line reads ``stage1_ms_per_seq=<ms> pss_ms_per_sample=<ms>``
(the batch-1 figures: one 64-frame sequence, one 64-frame sample); batch-16 throughput and the
shipped (smaller) model's batch-1 figures are printed above it. Stage one is timed the way
inference runs it (eval, no autograd; small batches pair the hands: both branches in one
batched pass) and the line says which path that was; the per-hand path, which training and
larger batches run, is timed next to it. Every figure is the median
wall time; the stage-one lines also give the median CPU time of the process (all its threads),
which is what a busy machine inflates least. PSS: perceptual encoding, prototype retrieval, the
6-step prior chain, the generator and the temporal smoothing.

    python scripts/bench_bilateral.py [--threads N] [--repeats R] [--train-steps S] [--out record.json]

``--train-steps S`` also times S stage-one training steps of the paper recipe (batch 64 windows,
all losses, generator and discriminator updates) and prints the median seconds per step.

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import torch

from bilateral.config import BilateralConfig
from bilateral.data import BilateralStats
from bilateral.model import BilateralModel, build_networks
from both2hands.benchmarking import recorded_run


def _median_ms(function: Callable[[], object], repeats: int) -> float:
    return _median_wall_and_cpu_ms(function, repeats)[0]


def _median_wall_and_cpu_ms(function: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Return the median wall and process-CPU milliseconds of a call (after 3 warm-up calls)."""
    for _ in range(3):
        function()
    wall, cpu = [], []
    for _ in range(repeats):
        started, started_cpu = time.perf_counter(), time.process_time()
        function()
        wall.append((time.perf_counter() - started) * 1000)
        cpu.append((time.process_time() - started_cpu) * 1000)
    return statistics.median(wall), statistics.median(cpu)


def _pss(model: BilateralModel, initial: torch.Tensor) -> torch.Tensor:
    """Return PSS samples of stage-one hands ``initial``: encode, retrieve, Langevin, generate."""
    with torch.no_grad():
        features = model.networks["perceptual_autoencoder"].encode(initial)
    return model.networks["sampler"].sample(features, torch.Generator().manual_seed(0))


def _train_step_seconds(config: BilateralConfig, networks: dict, steps: int) -> float:
    """Return the median seconds of a paper-recipe stage-one step (batch 64, every loss)."""
    from bilateral.models import MotionDiscriminator
    from bilateral.training.objectives import StageOneObjective

    stage = config.stage_one
    objective = StageOneObjective(
        networks["stage_one"].train().requires_grad_(True),
        networks["single_hand_autoencoder"],
        networks["perceptual_autoencoder"],
        MotionDiscriminator(channels=stage.discriminator_dim),
        stage,
    )
    optimizer = torch.optim.Adam(networks["stage_one"].parameters(), lr=3e-3)
    body, hands = torch.randn(64, config.window, 24), torch.randn(64, config.window, 90)

    def step() -> None:
        losses = objective(body, hands)
        optimizer.zero_grad()
        losses["loss"].backward()
        losses["disc"].backward()
        optimizer.step()

    return _median_ms(step, steps) / 1000


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--train-steps", type=int, default=0)
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    with recorded_run(args.out, "bench_bilateral", argv):
        torch.set_num_threads(args.threads)
        torch.manual_seed(0)
        config = BilateralConfig()  # the paper's sizes
        body, hands = torch.randn(1000, 24), torch.randn(1000, 90)
        model = BilateralModel(config, BilateralStats.fit(body, hands), build_networks(config))
        stage_one = model.networks["stage_one"]
        parameters = sum(p.numel() for p in stage_one.parameters())
        print(f"threads={args.threads} stage-one parameters={parameters:,} window={config.window}")
        results = {}
        for batch in (1, 16):
            windows = torch.randn(batch, config.window, 24)
            with torch.no_grad():
                wall, cpu = _median_wall_and_cpu_ms(lambda w=windows: stage_one(w), args.repeats)
                per_hand = _median_wall_and_cpu_ms(
                    lambda w=windows: stage_one._forward_per_hand(w), args.repeats
                )
            stage = wall / batch
            with torch.no_grad():
                path = "paired" if stage_one._pairs_hands(windows) else "per-hand"
            print(
                f"batch={batch}: stage one, per-hand path (training's) {per_hand[0] / batch:.2f} "
                f"ms/seq (CPU {per_hand[1] / batch:.2f} ms)"
            )
            initial = torch.randn(batch, config.window, 90)
            pss = _median_ms(lambda h=initial: _pss(model, h), args.repeats) / batch
            print(
                f"batch={batch}: stage one, inference path ({path}) {stage:.2f} ms/seq "
                f"(CPU {cpu / batch:.2f} ms), "
                f"PSS {pss:.2f} ms/sample (64 frames)"
            )
            results[batch] = (stage, pss)
        from bilateral.checkpoint import load_bilateral_model

        shipped = load_bilateral_model()
        windows = torch.randn(1, shipped.config.window, 24)
        with torch.no_grad():
            stage = _median_ms(lambda: shipped.networks["stage_one"](windows), args.repeats)
        pss = _median_ms(
            lambda: _pss(shipped, torch.randn(1, shipped.config.window, 90)), args.repeats
        )
        print(
            f"shipped model (C = {shipped.config.stage_one.dim}), batch=1: stage one {stage:.2f} ms/seq, PSS {pss:.2f} ms/sample"
        )
        if args.train_steps:
            seconds = _train_step_seconds(config, model.networks, args.train_steps)
            print(f"paper recipe stage-one training step (batch 64): {seconds:.2f} s")
        stage, pss = results[1]
        print(f"stage1_ms_per_seq={stage:.2f} pss_ms_per_sample={pss:.2f}")


if __name__ == "__main__":
    main()
