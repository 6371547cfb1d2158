"""The bilateral training loop on ``accelerate``: four phases, one global step counter.

Phases, in order: ``autoencoders`` (single-hand and perceptual autoencoders on frames),
``stage_one`` (generator and discriminator on 64-frame windows, autoencoders frozen),
``prototypes`` (one pass of momentum updates building the PSS prototype memory) and
``stage_two`` (PSS sampling header and generator on frames). Each step draws its batch from a
generator seeded by ``(seed, step)`` and every process takes its share, so a resumed run repeats
what the interrupted one would have done.

The run folder is ``both2hands.training.run``'s (``config.yaml``, ``metrics.jsonl``, ``state/``
with the memory banks, ``model/``: what ``load_bilateral_model`` reads); ``progress.json`` also
records whether the prototype memory is built. A resume refuses a recipe that changed in a field
that matters (``_may_change_on_resume``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from accelerate import Accelerator
from tqdm.auto import tqdm

from bilateral.checkpoint import save_bilateral_model
from bilateral.config import BilateralTrainConfig, load_bilateral_train_config
from bilateral.data import BilateralStats, WindowBank
from bilateral.model import BilateralModel, build_networks
from bilateral.models import MotionDiscriminator
from bilateral.training.objectives import (
    AutoencoderObjective,
    StageOneObjective,
    StageTwoObjective,
)
from both2hands.motion import Motion
from both2hands.training.run import (
    TrainingRun,
    check_finite_loss,
    check_finite_weights,
    check_resume,
    seed_step,
    step_generator,
)

__all__ = ["PHASES", "train"]

PHASES = ("autoencoders", "stage_one", "stage_two")
_FREE = ("output_dir", "log_every", "checkpoint_every")
"""Recipe fields that change nothing a run computes."""


@dataclass
class _Data:
    """Standardised training frames and the windows over them."""

    bank: WindowBank
    stats: BilateralStats
    body: torch.Tensor  # (frames, 24)
    hands: torch.Tensor  # (frames, 90)

    def windows(self, indices: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        frames = self.bank.starts[indices][:, None] + torch.arange(self.bank.window)
        return self.body[frames], self.hands[frames]


def _load_data(config: BilateralTrainConfig, motions: Sequence[Motion] | None) -> _Data:
    if motions is None:
        from both2hands.motion.dataset import load_clips

        source = Path(config.data.source)
        split = config.data.train_split if source.is_dir() else None  # BOTH57M has no splits
        motions = load_clips(source, split=split)
    if config.data.max_clips is not None:
        motions = motions[: config.data.max_clips]
    model = config.model
    bank = WindowBank(motions, model.window, config.data.stride, model.fps)
    stats = BilateralStats.fit(bank.body, bank.hands)
    return _Data(bank, stats, stats.body.normalize(bank.body), stats.hands.normalize(bank.hands))


def _phase_of(config: BilateralTrainConfig, step: int) -> str:
    """Return the phase global step ``step`` belongs to."""
    for name in PHASES:
        steps = getattr(config, name).steps
        if step < steps:
            return name
        step -= steps
    raise ValueError(f"step {step} is past the end of training.")


def _phase_start(config: BilateralTrainConfig, phase: str) -> int:
    """Return the global step at which ``phase`` begins."""
    return sum(getattr(config, name).steps for name in PHASES[: PHASES.index(phase)])


def _may_change_on_resume(
    key: str, saved: BilateralTrainConfig, config: BilateralTrainConfig, progress: dict[str, Any]
) -> bool:
    """Return whether a resume may change ``key``: output and logging; a phase's settings while
    the saved run has not begun that phase under both recipes; ``prototype_frames`` while the
    prototype memory is not built. A run resumed so ends as the changed recipe trained from
    scratch would (every phase's learning rate follows its own step count)."""
    if key in _FREE:
        return True
    phase = key.split(".")[0]
    step = progress["step"]
    if phase in PHASES:
        return step <= min(_phase_start(saved, phase), _phase_start(config, phase))
    return key == "prototype_frames" and not progress["prototypes_built"]


def _set_learning_rate(optimizer: torch.optim.Optimizer, rate: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = rate


def _share(accelerator: Accelerator, *tensors: torch.Tensor) -> list[torch.Tensor]:
    """Return this process's rows of each global-batch tensor, on its device."""
    rows = slice(accelerator.process_index, None, accelerator.num_processes)
    return [tensor[rows].to(accelerator.device) for tensor in tensors]


@torch.no_grad()
def _build_prototypes(run: _Run) -> None:
    """Fill the prototype memory: slots start at random frames' features, then momentum updates.

    Starting from real features (not noise) keeps every slot a realistic prototype; the
    ``prototype_frames`` streamed frames then move each arg-max slot as TMM's update does.
    """
    config, data = run.config, run.data
    generator = step_generator(config.seed, -1)
    encoder = run.networks["perceptual_autoencoder"]
    memory = run.networks["sampler"].prototypes
    slots = memory.bank.shape[0]
    first = torch.randint(0, data.hands.shape[0], (slots,), generator=generator)
    memory.bank.copy_(encoder.encode(data.hands[first].to(memory.bank)))
    stream = torch.randint(0, data.hands.shape[0], (config.prototype_frames,), generator=generator)
    for chunk in stream.split(1024):
        features = encoder.encode(data.hands[chunk].to(memory.bank))
        memory.update(features, features)


@dataclass
class _Run:
    accelerator: Accelerator
    config: BilateralTrainConfig
    data: _Data
    networks: dict[str, torch.nn.Module]
    discriminator: MotionDiscriminator
    folder: TrainingRun


def _export(run: _Run, step: int, last: dict[str, float]) -> None:
    if not run.folder.is_main:
        return
    networks = {
        name: copy.deepcopy(run.accelerator.unwrap_model(module)).cpu()
        for name, module in run.networks.items()
    }
    model = BilateralModel(run.config.model, run.data.stats, networks)
    info = {
        "steps": step,
        "phase_steps": {name: getattr(run.config, name).steps for name in PHASES},
        "data": run.config.data.source,
        "train_split": run.config.data.train_split,
        "windows": len(run.data.bank),
        "frames": run.data.bank.num_frames,
        "last_losses": last,
    }
    save_bilateral_model(run.folder.model_dir, model, info)


def _save(run: _Run, step: int, prototypes_built: bool) -> None:
    """Save everything a resume needs."""
    run.folder.save_state({"step": step, "prototypes_built": prototypes_built})


@dataclass
class _Optimisation:
    """Each phase's objective, optimiser and trained parameters, prepared by accelerate."""

    objectives: dict[str, torch.nn.Module]
    optimizers: dict[str, torch.optim.Optimizer]
    trained: dict[str, list[torch.nn.Parameter]]
    discriminator: torch.optim.Optimizer


def _optimisation(run: _Run) -> _Optimisation:
    config, networks = run.config, run.networks
    single, perceptual = networks["single_hand_autoencoder"], networks["perceptual_autoencoder"]
    sampler = networks["sampler"]
    objectives = {
        "autoencoders": AutoencoderObjective(single, perceptual),
        "stage_one": StageOneObjective(
            networks["stage_one"], single, perceptual, run.discriminator, config.model.stage_one
        ),
        "stage_two": StageTwoObjective(sampler, perceptual),
    }
    trained = {
        "autoencoders": [*single.parameters(), *perceptual.parameters()],
        "stage_one": list(networks["stage_one"].parameters()),
        "stage_two": [*sampler.header.parameters(), *sampler.generator.parameters()],
    }
    optimizers = {
        name: torch.optim.Adam(params, lr=getattr(config, name).lr)
        for name, params in trained.items()
    }
    disc_optimizer = torch.optim.Adam(run.discriminator.parameters(), lr=config.stage_one.lr)
    prepared = run.accelerator.prepare(*objectives.values(), *optimizers.values(), disc_optimizer)
    return _Optimisation(
        objectives=dict(zip(PHASES, prepared[:3], strict=True)),
        optimizers=dict(zip(PHASES, prepared[3:6], strict=True)),
        trained=trained,
        discriminator=prepared[6],
    )


def _train_step(
    run: _Run, parts: _Optimisation, step: int, phase: str
) -> tuple[dict[str, torch.Tensor], float]:
    """Run global step ``step`` of ``phase``; return its losses and learning rate."""
    config, data, accelerator = run.config, run.data, run.accelerator
    settings = getattr(config, phase)
    seed_step(config.seed, step, accelerator.process_index)
    generator = step_generator(config.seed, step)
    for name in ("single_hand_autoencoder", "perceptual_autoencoder"):
        run.networks[name].train(phase == "autoencoders").requires_grad_(phase == "autoencoders")
    objective, optimizer = parts.objectives[phase], parts.optimizers[phase]
    rate = settings.learning_rate(step - _phase_start(config, phase))
    _set_learning_rate(optimizer, rate)
    if phase == "stage_one":
        _set_learning_rate(parts.discriminator, rate)
    objective.train()
    if phase == "stage_one":
        indices = torch.randint(0, len(data.bank), (settings.batch_size,), generator=generator)
        body, hands = _share(accelerator, *data.windows(indices))
        losses = objective(body, hands)
    else:
        frames = torch.randint(0, data.hands.shape[0], (settings.batch_size,), generator=generator)
        (hands,) = _share(accelerator, data.hands[frames])
        losses = objective(hands) if phase == "autoencoders" else objective(hands, generator)
    optimizer.zero_grad(set_to_none=True)
    accelerator.backward(losses["loss"])
    if settings.grad_clip:
        accelerator.clip_grad_norm_(parts.trained[phase], settings.grad_clip)
    optimizer.step()
    if "disc" in losses:
        parts.discriminator.zero_grad(set_to_none=True)
        accelerator.backward(losses["disc"])
        parts.discriminator.step()
    return losses, rate


def train(
    config: BilateralTrainConfig,
    motions: Sequence[Motion] | None = None,
    resume: bool = True,
    show_progress: bool = True,
    stop_after: int | None = None,
) -> Path:
    """Train (or resume) a bilateral model; return the exported model folder.

    Args:
        config: the recipe; ``config.output_dir`` is the run folder.
        motions: clips to train on instead of loading ``config.data.source``.
        resume: continue from ``output_dir/state`` when it exists; a recipe that differs from
            the saved one in a field that matters raises ``ConfigError`` naming each such field.
        show_progress: a progress bar (main process only).
        stop_after: stop once this many steps are done in total (as if killed after the last
            checkpoint); used to test resuming.
    """
    if resume:
        check_resume(config.output_dir, config, load_bilateral_train_config, _may_change_on_resume)
    accelerator = Accelerator(cpu=not torch.cuda.is_available())
    torch.manual_seed(config.seed)
    data = _load_data(config, motions)
    networks = build_networks(config.model)
    discriminator = MotionDiscriminator(channels=config.model.stage_one.discriminator_dim)
    folder = TrainingRun(config.output_dir, accelerator)
    run = _Run(accelerator, config, data, networks, discriminator, folder)
    parts = _optimisation(run)
    try:
        _run_steps(run, parts, resume, stop_after, show_progress)
    except BaseException:
        folder.abandon()
        raise
    return folder.model_dir


def _weights(run: _Run) -> dict[str, torch.nn.Module]:
    return {**run.networks, "discriminator": run.discriminator}


def _run_steps(
    run: _Run, parts: _Optimisation, resume: bool, stop_after: int | None, show_progress: bool
) -> None:
    """Start or resume the run folder and train up to ``stop_after`` (or the end); stop with
    ``TrainingStateError`` when the loss or the weights stop being finite."""
    config, folder, accelerator = run.config, run.folder, run.accelerator
    full = sum(getattr(config, name).steps for name in PHASES)
    step, prototypes_built = 0, False
    if folder.start(config, resume):
        progress = folder.load_state(total_steps=full)
        step, prototypes_built = progress["step"], bool(progress.get("prototypes_built"))
        check_finite_weights(_weights(run), str(folder.state_dir))
    total = full if stop_after is None else min(stop_after, full)
    bar = tqdm(total=total, initial=step, desc="training", disable=not show_progress)
    folder.start_timer(step)
    last, exported = {}, False
    while step < total:
        phase = _phase_of(config, step)
        if phase == "stage_two" and not prototypes_built:
            _build_prototypes(run)
            prototypes_built = True
        losses, rate = _train_step(run, parts, step, phase)
        step += 1
        check_finite_loss(float(losses["loss"].detach()), step, folder.saved_step)
        bar.update(1)
        if step % config.log_every == 0 or step == total:
            last = {name: float(value.detach()) for name, value in losses.items()}
            bar.set_postfix(phase=phase, loss=f"{last['loss']:.4f}")
            speed = folder.steps_per_second(step)
            folder.log({"step": step, "phase": phase, "lr": rate, "steps_per_s": speed, **last})
        if step % config.checkpoint_every == 0 or step == total:
            check_finite_weights(_weights(run), f"training stopped at step {step}")
            _save(run, step, prototypes_built)
            _export(run, step, last)
            exported = True
    if step == full and not prototypes_built:  # no stage-two steps: prototypes still needed
        _build_prototypes(run)
        _save(run, step, True)
        _export(run, step, last)
    elif step == full and not exported:  # killed between the last save and its export
        _export(run, step, last)
    bar.close()
    accelerator.wait_for_everyone()
