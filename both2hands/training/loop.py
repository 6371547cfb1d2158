"""The two-stage BOTH2Hands training loop on ``accelerate``.

Stage 1 trains the body-to-hand and text-to-hand denoisers jointly; stage 2 freezes them (their
EMA weights) and trains the blender on their single-step x0 predictions (official code) or, with
``stage2_inputs: sampled``, on their full samples of a fixed set of windows. One
process on a CPU, or several through ``torchrun`` / ``accelerate launch``: each step draws one
global batch from a generator seeded by ``(seed, step)`` and every process takes its share, so
the run is the same whatever the number of processes, and a resumed run continues exactly where
the interrupted one stopped.

Run folder::

    config.yaml         the resolved TrainConfig
    metrics.jsonl       one line per logged step
    state/              accelerate state (weights, optimisers, EMA, RNG, step) for resume
    model/              the exported model folder (EMA weights), what from_pretrained loads
    stage2_inputs.safetensors   the sampled branch outputs (``stage2_inputs: sampled``)
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import torch
import yaml
from accelerate import Accelerator
from diffusers.optimization import get_cosine_schedule_with_warmup
from diffusers.training_utils import EMAModel
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from tqdm.auto import tqdm

from both2hands.checkpoint import save_model_folder
from both2hands.config import ConfigError, config_to_dict, load_config_file
from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import Skeleton
from both2hands.models import CrossAttentionBlender, HandDenoiser
from both2hands.motion import Motion, mirror_motion
from both2hands.training.config import OptimConfig, TrainConfig
from both2hands.training.data import FeatureBank
from both2hands.training.objectives import NoiseDraw, Stage1Objective, Stage2Objective
from both2hands.training.stage2_inputs import SampledBranchOutputs, sample_branch_outputs

__all__ = ["train"]


_EMA_FILES = ("ema_denoisers.safetensors", "ema_blender.safetensors")
_PROGRESS_FILE = "progress.json"
_FREE_ON_RESUME = ("output_dir", "log_every", "checkpoint_every", "stage2_steps")
"""Recipe fields a resumed run may change; ``stage1_steps`` may change before stage 2 begins."""


def _flatten(data: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _check_resume_recipe(config: TrainConfig, output: Path) -> None:
    """Refuse to resume a saved run with a recipe that differs from the one it was saved with.

    Only ``_FREE_ON_RESUME`` may change, and ``stage1_steps`` while the saved step is within
    stage 1 under both counts (a stage-1 run can be extended, or cut short to where it is).
    """
    saved_file, progress = output / "config.yaml", output / "state" / _PROGRESS_FILE
    if not (saved_file.is_file() and progress.is_file()):
        return
    saved = load_config_file(TrainConfig, saved_file)
    step = int(json.loads(progress.read_text())["step"])
    old, new = _flatten(config_to_dict(saved)), _flatten(config_to_dict(config))
    changed = [
        key
        for key in sorted(old.keys() | new.keys())
        if old.get(key) != new.get(key) and key not in _FREE_ON_RESUME
    ]
    if changed == ["stage1_steps"] and step <= min(saved.stage1_steps, config.stage1_steps):
        return
    if changed:
        details = "; ".join(
            f"{key}: {old.get(key)!r} saved, {new.get(key)!r} now" for key in changed
        )
        raise ConfigError(
            f"{output}/state was saved at step {step} with a different recipe ({details}). "
            "Train into a new output directory (--output-dir), or start this one afresh "
            "(--no-resume)."
        )


def _lr_schedule(
    optimizer: torch.optim.Optimizer, optim: OptimConfig, steps: int
) -> torch.optim.lr_scheduler.LambdaLR:
    """One stage's learning-rate schedule (``OptimConfig.warmup_steps`` and ``lr_decay``)."""
    if optim.lr_decay == "cosine":
        return get_cosine_schedule_with_warmup(optimizer, optim.warmup_steps, steps)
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


def _save_state(
    accelerator: Accelerator, state_dir: Path, emas: tuple[EMAModel, EMAModel], step: int
) -> None:
    """Save everything a resume needs; ``progress.json`` is written last and marks a complete save."""
    accelerator.save_state(str(state_dir), safe_serialization=True)
    if accelerator.is_main_process:
        for ema, name in zip(emas, _EMA_FILES, strict=True):
            _save_ema(ema, state_dir / name)
        (state_dir / _PROGRESS_FILE).write_text(json.dumps({"step": step}))


def _load_state(accelerator: Accelerator, state_dir: Path, emas: tuple[EMAModel, EMAModel]) -> int:
    """Restore a saved run (accelerate loads with ``weights_only=True``); return its step."""
    accelerator.load_state(str(state_dir))
    for ema, name in zip(emas, _EMA_FILES, strict=True):
        _load_ema(ema, state_dir / name)
    return int(json.loads((state_dir / _PROGRESS_FILE).read_text())["step"])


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
    output: Path
    window_weights: torch.Tensor | None = None
    """Sampling weight of each window (``data.balance_gestures``); None: uniform."""
    sampled: SampledBranchOutputs | None = None
    """Stage-2 branch outputs (``stage2_inputs: sampled``), once built."""


def _load_motions(config: TrainConfig) -> list[Motion]:
    from both2hands.motion.dataset import load_clips

    motions = load_clips(config.data.source, split=config.data.train_split)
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
    generator = torch.Generator().manual_seed(run.config.seed * 1_000_003 + step)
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
    config = run.config
    path = run.output / "stage2_inputs.safetensors"
    key = {
        "seed": config.seed,
        "windows": config.stage2_windows,
        "sampler": config.stage2_sampler,
        "stage1_steps": config.stage1_steps,
        "bank_windows": len(run.bank),
    }
    # Only when not the defaults, so that sets saved before these options existed still match.
    if config.stage2_guidance != 1.0:
        key["guidance"] = config.stage2_guidance
    if not config.model.hand_projection:
        key["hand_projection"] = False
    accelerator = run.accelerator
    if accelerator.is_main_process and SampledBranchOutputs.load(path, key) is None:
        sampled = sample_branch_outputs(
            run.bank,
            run.text_table,
            (run.body_denoiser, run.text_denoiser),
            run.diffusion,
            run.skeleton,
            count=config.stage2_windows,
            sampler=config.stage2_sampler,
            num_steps=None,
            seed=config.seed * 1_000_003 + 2,
            device=accelerator.device,
            show_progress=show_progress,
            guidance=config.stage2_guidance,
            hand_projection=config.model.hand_projection,
        )
        sampled.save(path, key)
    accelerator.wait_for_everyone()
    loaded = SampledBranchOutputs.load(path, key)
    if loaded is None:
        raise RuntimeError(f"{path}: the stage-2 inputs could not be read back after sampling.")
    return loaded


def _export(run: _Run, ema_denoisers: EMAModel, ema_blender: EMAModel, stage: int) -> None:
    """Write the model folder with EMA weights (the live weights are restored afterwards)."""
    if not run.accelerator.is_main_process:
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
            run.output / "model",
            run.config.model,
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


def _log(run: _Run, record: dict) -> None:
    if run.accelerator.is_main_process:
        with (run.output / "metrics.jsonl").open("a") as handle:
            handle.write(json.dumps(record) + "\n")


def _prepare_run(
    config: TrainConfig, motions: Sequence[Motion] | None, show_progress: bool
) -> _Run:
    accelerator = Accelerator(
        cpu=not torch.cuda.is_available(),
        mixed_precision=config.mixed_precision,
        # The schedule counts optimisation steps of the global batch, whatever the process count.
        step_scheduler_with_optimizer=False,
    )
    output = Path(config.output_dir)
    if accelerator.is_main_process:
        output.mkdir(parents=True, exist_ok=True)
        (output / "config.yaml").write_text(yaml.safe_dump(config_to_dict(config), sort_keys=False))
    torch.manual_seed(config.seed)
    skeleton = Skeleton.default()
    if motions is None:
        motions = _load_motions(config)
    if config.data.mirror:
        motions = [*motions, *(mirror_motion(motion, skeleton) for motion in motions)]
    bank = FeatureBank(
        motions, skeleton, config.model.window, config.data.stride, config.data.min_frames
    )
    text_table = _encode_texts(config, bank.texts, show_progress and accelerator.is_main_process)
    text_denoiser = HandDenoiser(config.model.text_denoiser)
    text_denoiser.set_text_statistics(text_table)
    balance = config.data.balance_gestures
    return _Run(
        accelerator=accelerator,
        config=config,
        bank=bank,
        text_table=text_table,
        body_denoiser=HandDenoiser(config.model.body_denoiser),
        text_denoiser=text_denoiser,
        blender=CrossAttentionBlender(config.model.blender),
        diffusion=MotionDiffusion(config.model.diffusion),
        skeleton=skeleton,
        output=output,
        window_weights=bank.window_weights(balance) if balance > 0 else None,
    )


def train(
    config: TrainConfig,
    motions: Sequence[Motion] | None = None,
    resume: bool = True,
    show_progress: bool = True,
    stop_after: int | None = None,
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
            checkpoint); used to test resuming.
    """
    if resume:
        _check_resume_recipe(config, Path(config.output_dir))
    run = _prepare_run(config, motions, show_progress)
    accelerator = run.accelerator
    stage1 = Stage1Objective(run.body_denoiser, run.text_denoiser, run.diffusion)
    stage2 = Stage2Objective(
        run.blender,
        (run.body_denoiser, run.text_denoiser),
        run.diffusion,
        run.bank.stats,
        run.skeleton,
        config.blend_loss,
        hand_projection=config.model.hand_projection,
    )
    optim = config.optim
    denoiser_params = [*run.body_denoiser.parameters(), *run.text_denoiser.parameters()]
    optimizer1 = torch.optim.AdamW(denoiser_params, lr=optim.lr, weight_decay=optim.weight_decay)
    optimizer2 = torch.optim.AdamW(
        run.blender.parameters(), lr=optim.lr, weight_decay=optim.weight_decay
    )
    ema_denoisers = EMAModel(denoiser_params, decay=optim.ema_decay)
    ema_blender = EMAModel(run.blender.parameters(), decay=optim.ema_decay)
    emas = (ema_denoisers, ema_blender)
    schedule1 = _lr_schedule(optimizer1, optim, config.stage1_steps)
    schedule2 = _lr_schedule(optimizer2, optim, config.stage2_steps)
    stage1, optimizer1, stage2, optimizer2, schedule1, schedule2 = accelerator.prepare(
        stage1, optimizer1, stage2, optimizer2, schedule1, schedule2
    )

    state_dir = run.output / "state"
    step = 0
    if resume and (state_dir / _PROGRESS_FILE).is_file():
        step = _load_state(accelerator, state_dir, emas)
    total = config.total_steps if stop_after is None else min(stop_after, config.total_steps)
    bar = tqdm(
        total=config.total_steps,
        initial=step,
        desc="training",
        disable=not (show_progress and accelerator.is_main_process),
    )
    started, started_step = time.perf_counter(), step
    frozen = False
    while step < total:
        stage = 1 if step < config.stage1_steps else 2
        # Dropout draws from the global generator: seed it per step and process, so a resumed run
        # repeats exactly what the interrupted one would have done.
        torch.manual_seed((config.seed * 1_000_003 + step) * 64 + accelerator.process_index)
        if stage == 2 and not frozen:
            _freeze_denoisers(run, ema_denoisers)
            frozen = True
            if config.stage2_inputs == "sampled":
                run.sampled = _stage2_inputs(run, show_progress and accelerator.is_main_process)
        objective, optimizer, schedule = (
            (stage1, optimizer1, schedule1) if stage == 1 else (stage2, optimizer2, schedule2)
        )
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
        params = denoiser_params if stage == 1 else list(run.blender.parameters())
        if optim.grad_clip:
            accelerator.clip_grad_norm_(params, optim.grad_clip)
        optimizer.step()
        schedule.step()
        optimizer.zero_grad(set_to_none=True)
        (ema_denoisers if stage == 1 else ema_blender).step(params)
        step += 1
        bar.update(1)
        if step % config.log_every == 0 or step == total:
            values = {
                name: accelerator.reduce(value.detach(), reduction="mean").item()
                for name, value in losses.items()
            }
            rate = (step - started_step) / max(time.perf_counter() - started, 1e-9)
            bar.set_postfix(loss=f"{values['loss']:.4f}", stage=stage, steps_per_s=f"{rate:.2f}")
            lr = schedule.get_last_lr()[0]
            _log(run, {"step": step, "stage": stage, "lr": lr, "steps_per_s": rate, **values})
        if step % config.checkpoint_every == 0 or step == total:
            _save_state(accelerator, state_dir, emas, step)
            _export(run, ema_denoisers, ema_blender, stage)
    bar.close()
    accelerator.wait_for_everyone()
    return run.output / "model"
