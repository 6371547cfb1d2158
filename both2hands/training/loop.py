"""The two-stage BOTH2Hands training loop on ``accelerate``.

Stage 1 trains the body-to-hand and text-to-hand denoisers jointly; stage 2 freezes them (their
EMA weights) and trains the blender on their single-step x0 predictions (official code) or, with
``stage2.inputs: sampled``, on their full samples of a fixed set of windows. One
process on a CPU, or several through ``torchrun`` / ``accelerate launch``: each step draws one
global batch from a generator seeded by ``(seed, step)`` and every process takes its share, so
the run is the same whatever the number of processes, and a resumed run continues exactly where
the interrupted one stopped. Stage 2 can also start from another run's stage 1 (``init_from``).

Run folder (``both2hands.training.run``), with::

    state/              also the two EMAs (``ema_denoisers``, ``ema_blender``)
    model/              the exported model folder (EMA weights), what from_pretrained loads
    stage2_inputs.safetensors   the sampled branch outputs (``stage2.inputs: sampled``)
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import torch
from accelerate import Accelerator
from accelerate.checkpointing import load_accelerator_state
from diffusers.training_utils import EMAModel
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from torch import nn
from tqdm.auto import tqdm

from both2hands.checkpoint import build_networks, save_model_folder
from both2hands.config import ConfigError
from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import Skeleton
from both2hands.geometry.joint_limits import joint_limits_of
from both2hands.models import CrossAttentionBlender, HandDenoiser
from both2hands.motion import Motion
from both2hands.training.config import (
    STAGE2_FIELDS,
    OptimConfig,
    TrainConfig,
    load_train_config,
)
from both2hands.training.data import FeatureBank
from both2hands.training.objectives import NoiseDraw, Stage1Objective, Stage2Objective
from both2hands.training.run import (
    TrainingRun,
    check_finite_loss,
    check_finite_weights,
    check_resume,
    describe_changes,
    read_progress,
    saved_state_dir,
    seed_step,
    step_generator,
)
from both2hands.training.stage2_inputs import SampledBranchOutputs, sample_branch_outputs

__all__ = ["check_init_from", "train"]


_EMA_FILES = ("ema_denoisers.safetensors", "ema_blender.safetensors")
_FREE = ("output_dir", "log_every", "checkpoint_every")
"""Recipe fields that change nothing a run computes."""


def _in_sections(key: str, sections: Sequence[str]) -> bool:
    return any(key == section or key.startswith(f"{section}.") for section in sections)


def _may_change_on_resume(
    key: str, saved: TrainConfig, config: TrainConfig, progress: dict[str, Any]
) -> bool:
    """Return whether a resume may change ``key``: output and logging, ``stage2.steps``, and
    ``stage1.steps`` while the saved step is within stage 1 under both counts (a stage-1 run can
    be extended, or cut short to where it is)."""
    if key in (*_FREE, "stage2.steps"):
        return True
    return key == "stage1.steps" and progress["step"] <= min(
        saved.stage1.steps, config.stage1.steps
    )


def check_init_from(source: str | Path, config: TrainConfig) -> int:
    """Return the step at which the run folder ``source``'s stage 1 ends, after checking that a
    run of ``config`` can start stage 2 from it.

    ``source`` must be a run folder saved at the end of its stage 1 (``--stop-after`` its
    ``stage1.steps``) or later: stage 2 changes neither the denoisers' EMA, which it loads into
    them, nor their optimiser and schedule, so a finished run holds its stage 1 too. It must
    have been trained with the same stage-1 recipe as ``config``: only the ``STAGE2_FIELDS``,
    ``output_dir`` and logging may differ. Raises ``ConfigError`` naming the folder and each
    differing stage-1 field.
    """
    source = Path(source)
    progress = read_progress(source)
    if progress is None or not (source / "config.yaml").is_file():
        raise ConfigError(
            f"{source}: not a run folder with a saved state (no config.yaml and "
            "state/progress.json); --init-from takes the output directory of a stage-1 run."
        )
    saved = load_train_config(source / "config.yaml")
    step = int(progress["step"])
    if step < saved.stage1.steps:
        raise ConfigError(
            f"{source}/state is at step {step}, before the end of its stage 1 (step "
            f"{saved.stage1.steps}); train it there with `both2hands train --stop-after "
            f"{saved.stage1.steps}`, or to its end."
        )
    details = describe_changes(
        saved, config, lambda key: _in_sections(key, (*STAGE2_FIELDS, *_FREE)), ("there", "here")
    )
    if details:
        raise ConfigError(
            f"{source} was trained with another stage-1 recipe ({details}); a run can start "
            f"from it if the recipes differ only in {', '.join(STAGE2_FIELDS)}, output_dir and "
            "logging."
        )
    return saved.stage1.steps


def _lr_schedule(
    optimizer: torch.optim.Optimizer, optim: OptimConfig
) -> torch.optim.lr_scheduler.LambdaLR:
    """One stage's learning-rate schedule: a linear warm-up over ``optim.warmup_steps``, then
    constant."""
    warmup = max(optim.warmup_steps, 1)
    return torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: min(1.0, (step + 1) / warmup))


def _save_ema(ema: EMAModel, path: Path) -> None:
    """Write an EMA's shadow weights as safetensors and its counters as metadata (no pickle)."""
    state = ema.state_dict()
    tensors = {
        f"shadow.{index}": tensor.detach().contiguous().cpu()
        for index, tensor in enumerate(state.pop("shadow_params"))
    }
    save_file(tensors, str(path), metadata={"state": json.dumps(state)})


def _load_ema(ema: EMAModel, path: Path) -> None:
    tensors = load_file(str(path))
    with safe_open(str(path), framework="pt") as handle:
        state = json.loads(handle.metadata()["state"])
    state["shadow_params"] = [tensors[f"shadow.{index}"] for index in range(len(tensors))]
    ema.load_state_dict(state)


@dataclass
class _Run:
    accelerator: Accelerator
    config: TrainConfig
    bank: FeatureBank
    text_table: torch.Tensor
    body_denoiser: HandDenoiser
    text_denoiser: HandDenoiser
    blender: CrossAttentionBlender
    diffusion: MotionDiffusion
    skeleton: Skeleton
    folder: TrainingRun
    window_weights: torch.Tensor | None = None
    """Sampling weight of each window (``data.balance_gestures``); None: uniform."""
    sampled: SampledBranchOutputs | None = None
    """Stage-2 branch outputs (``stage2.inputs: sampled``), once built."""
    joint_limits: tuple[float, ...] | None = None
    """The exported model's hand joint limits: the recipe's, else the training data's."""


def _load_motions(config: TrainConfig) -> list[Motion]:
    from both2hands.motion.dataset import load_clips

    source = Path(config.data.source)
    split = config.data.train_split if source.is_dir() else None  # BOTH57M has no splits
    motions = load_clips(source, split=split)
    if config.data.max_clips is not None:
        motions = motions[: config.data.max_clips]
    return motions


def _encode_texts(config: TrainConfig, texts: list[str], show_progress: bool) -> torch.Tensor:
    from both2hands.text import CachedTextEncoder, build_text_encoder

    encoder = CachedTextEncoder(build_text_encoder(config.model.text_encoder))
    if encoder.dim != config.model.text_denoiser.text_dim:
        raise ValueError(
            f"text encoder {encoder.name!r} gives {encoder.dim}-d embeddings but "
            f"model.text_denoiser.text_dim is {config.model.text_denoiser.text_dim}."
        )
    tokens = config.model.text_denoiser.text_tokens
    if not tokens:
        encoder.prefill(texts, show_progress=show_progress)
        return encoder.encode(texts)
    # Per-token features are large ((texts, 1 + tokens, dim)): kept once, in float16, instead of
    # in a cache; the distinct texts are encoded once each.
    table = torch.empty(len(texts), 1 + tokens, encoder.dim, dtype=torch.float16)
    chunk = 256
    with tqdm(
        total=len(texts), desc="encoding texts", unit="text", disable=not show_progress
    ) as bar:
        for start in range(0, len(texts), chunk):
            part = texts[start : start + chunk]
            table[start : start + len(part)] = encoder.encoder.encode_tokens(part, tokens).half()
            bar.update(len(part))
    return table


def _draw(
    count: int, size: int, weights: torch.Tensor | None, generator: torch.Generator
) -> torch.Tensor:
    """Return ``size`` indices into ``count`` items: uniform, or in proportion to ``weights``."""
    if weights is None:
        return torch.randint(0, count, (size,), generator=generator)
    return torch.multinomial(weights, size, replacement=True, generator=generator)


def _global_draw(run: _Run, step: int, stage: int) -> tuple:
    """Return this process's share of the step's global batch, text inputs, noise and (with
    sampled stage-2 inputs) branch outputs."""
    generator = step_generator(run.config.seed, step)
    sampled = run.sampled if stage == 2 else None
    size = run.config.optim.batch_size
    branches = None
    weights = run.window_weights
    if sampled is None:
        indices = _draw(len(run.bank), size, weights, generator)
        batch = run.bank.batch(indices, generator=generator)
    else:
        rows = _draw(
            len(sampled), size, None if weights is None else weights[sampled.windows], generator
        )
        batch = run.bank.batch(sampled.windows[rows], generator=generator)
        batch = replace(batch, text_index=sampled.text_index[rows])
        branches = (sampled.hands_body[rows], sampled.hands_text[rows])
    drop = run.config.model.text_denoiser.condition_dropout if stage == 1 else 0.0
    draw = NoiseDraw.draw(batch, run.diffusion, drop, generator)
    accelerator = run.accelerator
    share = slice(accelerator.process_index, None, accelerator.num_processes)
    local_batch = type(batch)(*(getattr(batch, name)[share] for name in batch.__dataclass_fields__))
    device = accelerator.device
    text = run.text_table[local_batch.text_index].to(device, torch.float32)
    if branches is not None:
        branches = tuple(hands[share].to(device, torch.float32) for hands in branches)
    return local_batch.to(device), text, draw.slice(share).to(device), branches


def _stage2_inputs(run: _Run, show_progress: bool) -> SampledBranchOutputs:
    """Return the sampled stage-2 inputs: loaded from the run folder, or sampled and saved there.

    The main process samples them (on the frozen EMA denoisers); the others load its file.
    """
    config, stage2 = run.config, run.config.stage2
    path = run.folder.path / "stage2_inputs.safetensors"
    key = {
        "seed": config.seed,
        "windows": stage2.windows,
        "sampler": stage2.sampler,
        "stage1_steps": config.stage1.steps,
        "bank_windows": len(run.bank),
    }
    # Only when not the defaults, so that sets saved before these options existed still match.
    if stage2.guidance != 1.0:
        key["guidance"] = stage2.guidance
    if not config.model.hand_projection:
        key["hand_projection"] = False
    if stage2.timing_temperature is not None:
        key["timing_temperature"] = stage2.timing_temperature
    accelerator = run.accelerator
    if accelerator.is_main_process and SampledBranchOutputs.load(path, key) is None:
        sampled = sample_branch_outputs(
            run.bank,
            run.text_table,
            (run.body_denoiser, run.text_denoiser),
            run.diffusion,
            run.skeleton,
            count=stage2.windows,
            sampler=stage2.sampler,
            num_steps=None,
            seed=config.seed * 1_000_003 + 2,
            device=accelerator.device,
            show_progress=show_progress,
            guidance=stage2.guidance,
            hand_projection=config.model.hand_projection,
            timing_temperature=stage2.timing_temperature,
        )
        sampled.save(path, key)
    accelerator.wait_for_everyone()
    loaded = SampledBranchOutputs.load(path, key)
    if loaded is None:
        raise RuntimeError(f"{path}: the stage-2 inputs could not be read back after sampling.")
    return loaded


def _export(run: _Run, ema_denoisers: EMAModel, ema_blender: EMAModel, stage: int) -> None:
    """Write the model folder with EMA weights (the live weights are restored afterwards)."""
    if not run.folder.is_main:
        return
    denoiser_params = [*run.body_denoiser.parameters(), *run.text_denoiser.parameters()]
    blender_params = list(run.blender.parameters())
    if stage == 1:
        ema_denoisers.store(denoiser_params)
        ema_denoisers.copy_to(denoiser_params)
    ema_blender.store(blender_params)
    ema_blender.copy_to(blender_params)
    try:
        save_model_folder(
            run.folder.model_dir,
            replace(run.config.model, joint_limits=run.joint_limits),
            {
                "body_denoiser": run.body_denoiser,
                "text_denoiser": run.text_denoiser,
                "blender": run.blender,
            },
            run.bank.stats,
            run.skeleton,
        )
    finally:
        ema_blender.restore(blender_params)
        if stage == 1:
            ema_denoisers.restore(denoiser_params)


def _freeze_denoisers(run: _Run, ema_denoisers: EMAModel) -> None:
    """Load the denoisers' EMA weights and freeze them for stage 2 (idempotent)."""
    params = [*run.body_denoiser.parameters(), *run.text_denoiser.parameters()]
    ema_denoisers.copy_to(params)
    for module in (run.body_denoiser, run.text_denoiser):
        module.eval().requires_grad_(False)


def _prepare_run(
    config: TrainConfig, motions: Sequence[Motion] | None, show_progress: bool
) -> _Run:
    accelerator = Accelerator(
        cpu=not torch.cuda.is_available(),
        mixed_precision=config.mixed_precision,
        # The schedule counts optimisation steps of the global batch, whatever the process count.
        step_scheduler_with_optimizer=False,
    )
    torch.manual_seed(config.seed)
    skeleton = Skeleton.default()
    if motions is None:
        motions = _load_motions(config)
    bank = FeatureBank(
        motions,
        skeleton,
        config.model.window,
        config.data.stride,
        config.data.min_frames,
        frame=config.model.frame,
    )
    text_table = _encode_texts(config, bank.texts, show_progress and accelerator.is_main_process)
    networks = build_networks(config.model)
    text_denoiser = networks["text_denoiser"]
    text_denoiser.set_text_statistics(text_table)
    balance = config.data.balance_gestures
    return _Run(
        accelerator=accelerator,
        config=config,
        bank=bank,
        text_table=text_table,
        body_denoiser=networks["body_denoiser"],
        text_denoiser=text_denoiser,
        blender=networks["blender"],
        diffusion=MotionDiffusion(config.model.diffusion),
        skeleton=skeleton,
        folder=TrainingRun(config.output_dir, accelerator),
        window_weights=bank.window_weights(balance) if balance > 0 else None,
        joint_limits=config.model.joint_limits
        or joint_limits_of([motion.hand_pose for motion in motions]),
    )


@dataclass
class _Optimisation:
    """What each stage optimises: (stage 1, stage 2) pairs, prepared by accelerate."""

    objectives: tuple[nn.Module, nn.Module]
    optimizers: tuple[torch.optim.Optimizer, torch.optim.Optimizer]
    schedules: tuple[torch.optim.lr_scheduler.LambdaLR, torch.optim.lr_scheduler.LambdaLR]
    emas: tuple[EMAModel, EMAModel]
    params: tuple[list[nn.Parameter], list[nn.Parameter]]


def _optimisation(run: _Run) -> _Optimisation:
    config, optim = run.config, run.config.optim
    stage1 = Stage1Objective(
        run.body_denoiser,
        run.text_denoiser,
        run.diffusion,
        config.stage1.summary_loss,
        config.stage1.velocity_loss,
        config.stage1.acceleration_loss,
        config.stage1.temporal_signal_power,
        config.stage1.temporal_norm,
        config.stage1.reconstruction_norm,
        config.stage1.timing_loss,
    )
    stage2 = Stage2Objective(
        run.blender,
        (run.body_denoiser, run.text_denoiser),
        run.diffusion,
        run.bank.stats,
        run.skeleton,
        config.blend_loss,
        hand_projection=config.model.hand_projection,
    )
    params = (
        [*run.body_denoiser.parameters(), *run.text_denoiser.parameters()],
        list(run.blender.parameters()),
    )
    optimizers = tuple(
        torch.optim.AdamW(group, lr=optim.lr, weight_decay=optim.weight_decay) for group in params
    )
    emas = tuple(EMAModel(group, decay=optim.ema_decay) for group in params)
    schedules = tuple(_lr_schedule(optimizer, optim) for optimizer in optimizers)
    stage1, optimizer1, stage2, optimizer2, schedule1, schedule2 = run.accelerator.prepare(
        stage1, *optimizers[:1], stage2, *optimizers[1:], *schedules
    )
    return _Optimisation(
        (stage1, stage2), (optimizer1, optimizer2), (schedule1, schedule2), emas, params
    )


def _start_from_stage1(run: _Run, parts: _Optimisation, source: Path, step: int) -> None:
    """Load ``source``'s stage-1 state (denoisers, their optimiser, schedule and EMA, RNG) and
    its log up to ``step``; the blender and all of stage 2 keep this recipe's initialisation, as
    a run of it from scratch has them at the end of stage 1."""
    state = saved_state_dir(source)
    load_accelerator_state(
        str(state),
        [parts.objectives[0]],
        [parts.optimizers[0]],
        [parts.schedules[0]],
        [],
        run.accelerator.process_index,
        map_location="cpu",
    )
    _load_ema(parts.emas[0], state / _EMA_FILES[0])
    run.folder.truncate_log(step, source=source / "metrics.jsonl")


def _save_emas(emas: tuple[EMAModel, EMAModel], state_dir: Path) -> None:
    for ema, name in zip(emas, _EMA_FILES, strict=True):
        _save_ema(ema, state_dir / name)


def _load_emas(emas: tuple[EMAModel, EMAModel], state_dir: Path) -> None:
    for ema, name in zip(emas, _EMA_FILES, strict=True):
        _load_ema(ema, state_dir / name)


def _train_step(run: _Run, parts: _Optimisation, step: int, stage: int) -> dict[str, torch.Tensor]:
    """Run one optimisation step of ``stage``; return its losses (this process's batch)."""
    accelerator, index = run.accelerator, stage - 1
    objective, optimizer = parts.objectives[index], parts.optimizers[index]
    objective.train()
    if stage == 2:
        run.body_denoiser.eval()
        run.text_denoiser.eval()
    batch, text, draw, branches = _global_draw(run, step, stage)
    with accelerator.autocast():
        if branches is None:
            losses = objective(batch, text, draw)
        else:
            losses = objective(batch, text, draw, branch_outputs=branches)
    accelerator.backward(losses["loss"])
    if run.config.optim.grad_clip:
        accelerator.clip_grad_norm_(parts.params[index], run.config.optim.grad_clip)
    optimizer.step()
    parts.schedules[index].step()
    optimizer.zero_grad(set_to_none=True)
    parts.emas[index].step(parts.params[index])
    return losses


def train(
    config: TrainConfig,
    motions: Sequence[Motion] | None = None,
    resume: bool = True,
    show_progress: bool = True,
    stop_after: int | None = None,
    init_from: str | Path | None = None,
) -> Path:
    """Train (or resume) a BOTH2Hands model; return the exported model folder.

    Args:
        config: the recipe; ``config.output_dir`` is the run folder.
        motions: clips to train on instead of loading ``config.data.source`` (each needs a
            ``texts["hand"]`` description).
        resume: continue from ``output_dir/state`` when it exists; a recipe that differs from
            the saved one raises ``ConfigError`` (only step counts and logging may change).
        show_progress: a progress bar with the loss and steps/s (main process only).
        stop_after: stop once this many steps are done in total (as if killed after the last
            checkpoint); used to test resuming and to save a stage-1 state.
        init_from: a run folder saved at the end of stage 1 or later, with the same stage-1
            recipe (``check_init_from``): a run that does not resume starts at the end of its
            stage 1 instead of at step 0, with the same result as training ``config`` from
            scratch.
    """
    output = Path(config.output_dir)
    if resume:
        check_resume(output, config, load_train_config, _may_change_on_resume)
    if resume and read_progress(output) is not None:
        init_from = None  # a saved run resumes where it is
    stage1_end = None if init_from is None else check_init_from(init_from, config)
    run = _prepare_run(config, motions, show_progress)
    parts = _optimisation(run)
    try:
        _run_steps(run, parts, resume, stop_after, init_from, stage1_end, show_progress)
    except BaseException:
        run.folder.abandon()
        raise
    return run.folder.model_dir


def _weights(run: _Run, parts: _Optimisation) -> dict[str, Any]:
    """Return every network and EMA whose weights a save or a resume must find finite."""
    return {
        "body_denoiser": run.body_denoiser,
        "text_denoiser": run.text_denoiser,
        "blender": run.blender,
        "ema_denoisers": parts.emas[0].shadow_params,
        "ema_blender": parts.emas[1].shadow_params,
    }


def _run_steps(
    run: _Run,
    parts: _Optimisation,
    resume: bool,
    stop_after: int | None,
    init_from: str | Path | None,
    stage1_end: int | None,
    show_progress: bool,
) -> None:
    """Start or resume the run folder, then train up to ``stop_after`` (or the end), saving
    every ``checkpoint_every`` steps; stop with ``TrainingStateError`` when the loss or the
    weights stop being finite."""
    config, accelerator = run.config, run.accelerator
    step = 0
    if run.folder.start(config, resume):
        progress = run.folder.load_state(partial(_load_emas, parts.emas), config.total_steps)
        step = progress["step"]
        check_finite_weights(_weights(run, parts), str(run.folder.state_dir))
    elif stage1_end is not None:
        _start_from_stage1(run, parts, Path(init_from), stage1_end)
        step = stage1_end
    total = config.total_steps if stop_after is None else min(stop_after, config.total_steps)
    bar = tqdm(
        total=config.total_steps,
        initial=step,
        desc="training",
        disable=not (show_progress and accelerator.is_main_process),
    )
    run.folder.start_timer(step)
    frozen, exported = False, False
    while step < total:
        stage = 1 if step < config.stage1.steps else 2
        # Dropout draws from the global generator: seed it per step and process, so a resumed run
        # repeats exactly what the interrupted one would have done.
        seed_step(config.seed, step, accelerator.process_index)
        if stage == 2 and not frozen:
            _freeze_denoisers(run, parts.emas[0])
            frozen = True
            if config.stage2.inputs == "sampled":
                run.sampled = _stage2_inputs(run, show_progress and accelerator.is_main_process)
        losses = _train_step(run, parts, step, stage)
        step += 1
        check_finite_loss(float(losses["loss"].detach()), step, run.folder.saved_step)
        bar.update(1)
        if step % config.log_every == 0 or step == total:
            values = {
                name: accelerator.reduce(value.detach(), reduction="mean").item()
                for name, value in losses.items()
            }
            rate = run.folder.steps_per_second(step)
            bar.set_postfix(loss=f"{values['loss']:.4f}", stage=stage, steps_per_s=f"{rate:.2f}")
            lr = parts.schedules[stage - 1].get_last_lr()[0]
            run.folder.log({"step": step, "stage": stage, "lr": lr, "steps_per_s": rate, **values})
        if step % config.checkpoint_every == 0 or step == total:
            check_finite_weights(_weights(run, parts), f"training stopped at step {step}")
            run.folder.save_state({"step": step}, partial(_save_emas, parts.emas))
            _export(run, *parts.emas, stage)
            exported = True
    if step == config.total_steps and not exported:
        # A run killed between its last save and its export: export what was saved.
        _export(run, *parts.emas, 1 if step <= config.stage1.steps else 2)
    bar.close()
    accelerator.wait_for_everyone()
