"""The folder of a training run and what every trainer does with it (BOTH2Hands and bilateral).

Run folder::

    config.yaml      the resolved recipe (its ``base:`` chain merged in); a resume is checked
                     against it
    metrics.jsonl    one JSON line per logged step
    state/           accelerate state (weights, optimisers, RNG) and the trainer's own files,
                     with ``progress.json`` (the step saved at)
    model/           the exported model folder

Saves are all or nothing: each is written into ``state.saving/`` (``progress.json`` last), then
switched in by renames (``state/`` → ``state.previous/``, ``state.saving/`` → ``state/``), and
the previous state is removed only once the new one is in place. A run killed at any point
therefore resumes from its last complete save: ``state/``, or ``state.previous/`` when it was
killed between the two renames. What is loaded is checked (``TrainingStateError``): the progress
file, the files' integrity and that the weights are finite.

Determinism: a step draws its global batch from ``step_generator(seed, step)`` and every process
takes its share; dropout and other draws from the global generator are seeded per step and
process (``seed_step``). A resumed run therefore repeats exactly what the interrupted one would
have done, whatever the number of processes.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import torch
import yaml
from accelerate import Accelerator
from safetensors import SafetensorError, safe_open

from both2hands.config import ConfigError, config_to_dict, one_line

__all__ = [
    "PROGRESS_FILE",
    "TrainingRun",
    "TrainingStateError",
    "changed_fields",
    "check_finite_loss",
    "check_finite_weights",
    "check_resume",
    "describe_changes",
    "read_progress",
    "saved_state_dir",
    "seed_step",
    "step_generator",
    "step_seed",
]

C = TypeVar("C")

PROGRESS_FILE = "progress.json"
CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.jsonl"
_STATE, _SAVING, _PREVIOUS = "state", "state.saving", "state.previous"
_FRESH_START = "start afresh with --no-resume, or train into a new output directory (--output-dir)"
# What a truncated, corrupt or foreign state file raises from accelerate, torch or safetensors.
_LOAD_ERRORS = (
    OSError,
    EOFError,
    KeyError,
    RuntimeError,
    ValueError,
    pickle.UnpicklingError,
    SafetensorError,
)


class TrainingStateError(ValueError):
    """A saved training state that is incomplete or corrupt, or a run that diverged."""


def step_seed(seed: int, step: int) -> int:
    """Return the seed of global step ``step`` of a run seeded ``seed``."""
    return seed * 1_000_003 + step


def step_generator(seed: int, step: int) -> torch.Generator:
    """Return the generator every process draws step ``step``'s global batch from."""
    return torch.Generator().manual_seed(step_seed(seed, step))


def seed_step(seed: int, step: int, process_index: int) -> None:
    """Seed the global generator (dropout) for step ``step`` on process ``process_index``."""
    torch.manual_seed(step_seed(seed, step) * 64 + process_index)


def _flatten(data: dict, prefix: str = "") -> dict[str, Any]:
    flat = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def changed_fields(old: Any, new: Any) -> dict[str, tuple[Any, Any]]:
    """Return ``{dotted field name: (old value, new value)}`` of the leaves where two (nested
    dataclass) configs differ, in name order."""
    before, after = _flatten(config_to_dict(old)), _flatten(config_to_dict(new))
    return {
        key: (before.get(key), after.get(key))
        for key in sorted(before.keys() | after.keys())
        if before.get(key) != after.get(key)
    }


def describe_changes(
    old: Any, new: Any, allowed: Callable[[str], bool], labels: tuple[str, str] = ("saved", "now")
) -> str:
    """Return ``"field: OLD saved, NEW now; ..."`` for each field where two configs differ and
    ``allowed(field)`` is false; empty when there is none."""
    return "; ".join(
        f"{key}: {before!r} {labels[0]}, {after!r} {labels[1]}"
        for key, (before, after) in changed_fields(old, new).items()
        if not allowed(key)
    )


def saved_state_dir(folder: Path) -> Path | None:
    """Return the folder of a run's last complete save (see the module docstring), or None."""
    for name in (_STATE, _PREVIOUS):
        if (folder / name).is_dir():
            return folder / name
    return None


def read_progress(folder: str | Path) -> dict[str, Any] | None:
    """Return the ``progress.json`` of a run folder's last complete save; None where the run
    has saved nothing.

    Raises:
        TrainingStateError: a saved state without a readable progress file, or one whose
            ``step`` is not a positive whole number.
    """
    state = saved_state_dir(Path(folder))
    if state is None:
        return None
    path = state / PROGRESS_FILE
    if not path.is_file():
        raise TrainingStateError(
            f"{path}: missing, so the saved state is incomplete (a save interrupted by an older "
            f"both2hands?); {_FRESH_START}."
        )
    try:
        progress = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise TrainingStateError(f"{path}: corrupt ({one_line(error)}); {_FRESH_START}.") from None
    step = progress.get("step") if isinstance(progress, dict) else None
    if not isinstance(step, int) or isinstance(step, bool) or step < 1:
        raise TrainingStateError(
            f"{path}: step must be a positive whole number, got {step!r}; {_FRESH_START}."
        )
    return progress


def check_finite_weights(
    weights: Mapping[str, torch.nn.Module | Sequence[torch.Tensor]], where: str
) -> None:
    """Raise ``TrainingStateError`` naming ``where``, the network and the tensor when a
    network's parameters or buffers (or a list of tensors, e.g. EMA shadow weights) hold NaN or
    infinity."""
    for name, holder in weights.items():
        if isinstance(holder, torch.nn.Module):
            tensors = [*holder.named_parameters(), *holder.named_buffers()]
        else:
            tensors = [(str(index), tensor) for index, tensor in enumerate(holder)]
        for key, tensor in tensors:
            if tensor.is_floating_point() and not torch.isfinite(tensor).all():
                raise TrainingStateError(
                    f"{where}: the weights of {name} hold NaN or infinite values (tensor {key})."
                )


def check_finite_loss(loss: float, step: int, last_saved: int | None) -> None:
    """Raise ``TrainingStateError`` when the loss of global step ``step`` is not finite."""
    if not math.isfinite(loss):
        kept = (
            "nothing was saved"
            if not last_saved
            else f"the state saved at step {last_saved} is kept"
        )
        raise TrainingStateError(
            f"training stopped at step {step}: the loss is {loss} ({kept}); lower the learning "
            "rate (optim.lr) or raise the warm-up, then resume."
        )


def check_resume(
    folder: str | Path,
    config: C,
    load: Callable[[Path], C],
    may_change: Callable[[str, C, C, dict[str, Any]], bool],
) -> None:
    """Refuse to resume a saved run with a recipe that differs from the one it was saved with.

    Does nothing when ``folder`` holds no complete saved state. ``load`` reads the saved
    ``config.yaml``; ``may_change(field, saved, config, progress)`` says whether a changed field
    may differ on a resume at the saved progress. Raises ``ConfigError`` naming every other
    changed field, before anything in the folder is touched.
    """
    folder = Path(folder)
    progress = read_progress(folder)
    if progress is None or not (folder / CONFIG_FILE).is_file():
        return
    saved = load(folder / CONFIG_FILE)
    details = describe_changes(saved, config, lambda key: may_change(key, saved, config, progress))
    if details:
        raise ConfigError(
            f"{folder}/state was saved at step {progress['step']} with a different recipe "
            f"({details}). Train into a new output directory (--output-dir), or start this one "
            "afresh (--no-resume)."
        )


def _brief(error: BaseException, limit: int = 200) -> str:
    text = one_line(error) or type(error).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_state_files(state: Path) -> None:
    """Raise ``TrainingStateError`` naming the first file of a saved state that is empty or, for
    safetensors, has an unreadable header (what a truncated write leaves)."""
    for file in sorted(state.iterdir()):
        if file.is_file() and file.stat().st_size == 0:
            raise TrainingStateError(f"{file}: empty (a truncated save); {_FRESH_START}.")
        if file.suffix == ".safetensors":
            try:
                with safe_open(str(file), framework="pt"):
                    pass
            except (SafetensorError, OSError) as error:
                raise TrainingStateError(
                    f"{file}: corrupt ({_brief(error)}); {_FRESH_START}."
                ) from None


def _write_atomically(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


class TrainingRun:
    """A run folder seen from a training loop: config snapshot, metrics log, state, export.

    Files are written by the main process only; ``save_state`` and ``load_state`` are called on
    every process (accelerate saves and loads each process's RNG state).
    """

    def __init__(self, folder: str | Path, accelerator: Accelerator) -> None:
        self.path = Path(folder)
        self.accelerator = accelerator
        self.state_dir = self.path / "state"
        self.model_dir = self.path / "model"
        self._timer = (time.perf_counter(), 0)
        self.created = False
        self.saved_step: int | None = None
        """The step of the last complete save (None: none yet)."""

    @property
    def is_main(self) -> bool:
        """Return whether this process writes the run folder's files."""
        return self.accelerator.is_main_process

    def start(self, config: Any, resume: bool) -> bool:
        """Write the config snapshot and return whether a saved state is to be resumed.

        A resumed run keeps the log up to the saved step (lines logged after it are repeated by
        the resumed steps) and finishes a save switch that a kill interrupted; a fresh run
        starts a fresh log and removes any earlier state. ``abandon`` undoes a fresh start in a
        folder this run created.
        """
        progress = read_progress(self.path) if resume else None
        self.created = not self.path.exists()
        if self.is_main:
            self.path.mkdir(parents=True, exist_ok=True)
            document = yaml.safe_dump(config_to_dict(config), sort_keys=False)
            _write_atomically(self.path / CONFIG_FILE, document)
            self.truncate_log(0 if progress is None else int(progress["step"]))
            shutil.rmtree(self.path / _SAVING, ignore_errors=True)
            if progress is None:
                for name in (_STATE, _PREVIOUS):
                    shutil.rmtree(self.path / name, ignore_errors=True)
            elif not self.state_dir.exists():
                os.replace(self.path / _PREVIOUS, self.state_dir)
            else:
                shutil.rmtree(self.path / _PREVIOUS, ignore_errors=True)
        self.accelerator.wait_for_everyone()
        self.saved_step = None if progress is None else int(progress["step"])
        return progress is not None

    def abandon(self) -> None:
        """Remove the run folder when this run created it and saved nothing (a run that failed
        before its first save leaves nothing behind)."""
        if self.is_main and self.created and self.saved_step is None:
            shutil.rmtree(self.path, ignore_errors=True)

    def truncate_log(self, step: int, source: Path | None = None) -> None:
        """Keep the lines of ``metrics.jsonl`` (or of ``source``'s, copied) up to ``step``."""
        if not self.is_main:
            return
        log = self.path / METRICS_FILE
        lines = (source or log).read_text().splitlines() if (source or log).is_file() else []
        kept = [line for line in lines if line and json.loads(line)["step"] <= step]
        if kept:
            _write_atomically(log, "".join(f"{line}\n" for line in kept))
        else:
            log.unlink(missing_ok=True)

    def start_timer(self, step: int) -> None:
        """Start measuring steps per second from global step ``step``."""
        self._timer = (time.perf_counter(), step)

    def steps_per_second(self, step: int) -> float:
        """Return the steps per second since ``start_timer``."""
        started, first = self._timer
        return (step - first) / max(time.perf_counter() - started, 1e-9)

    def log(self, record: dict[str, Any]) -> None:
        """Append one record (a logged step, with its ``step``) to ``metrics.jsonl``."""
        if self.is_main:
            with (self.path / METRICS_FILE).open("a") as handle:
                handle.write(json.dumps(record) + "\n")

    def save_state(
        self, progress: dict[str, Any], write_extra: Callable[[Path], None] | None = None
    ) -> None:
        """Save everything a resume needs, all or nothing: accelerate's state, then (main
        process) ``write_extra(folder)`` and last ``progress.json`` (with ``step``) go into
        ``state.saving/``, which then replaces ``state/`` (see the module docstring)."""
        saving = self.path / _SAVING
        if self.is_main:
            shutil.rmtree(saving, ignore_errors=True)
        self.accelerator.wait_for_everyone()
        self.accelerator.save_state(str(saving), safe_serialization=True)
        self.accelerator.wait_for_everyone()
        if self.is_main:
            if write_extra is not None:
                write_extra(saving)
            _write_atomically(saving / PROGRESS_FILE, json.dumps(progress))
            previous = self.path / _PREVIOUS
            shutil.rmtree(previous, ignore_errors=True)
            if self.state_dir.exists():
                os.replace(self.state_dir, previous)
            os.replace(saving, self.state_dir)
            shutil.rmtree(previous, ignore_errors=True)
        self.accelerator.wait_for_everyone()
        self.saved_step = int(progress["step"])

    def load_state(
        self, read_extra: Callable[[Path], None] | None = None, total_steps: int | None = None
    ) -> dict[str, Any]:
        """Restore the saved state (accelerate loads with ``weights_only=True``), then
        ``read_extra(state_dir)``; return its progress.

        Raises:
            TrainingStateError: a step past ``total_steps``, or a state file that is missing,
                truncated or corrupt (the message names the state folder).
        """
        progress = read_progress(self.path)
        if progress is None:
            raise TrainingStateError(f"{self.state_dir}: no saved state to resume.")
        if total_steps is not None and progress["step"] > total_steps:
            raise TrainingStateError(
                f"{self.state_dir / PROGRESS_FILE}: step {progress['step']} is past the recipe's "
                f"{total_steps} steps; {_FRESH_START}."
            )
        _check_state_files(self.state_dir)
        try:
            self.accelerator.load_state(str(self.state_dir))
            if read_extra is not None:
                read_extra(self.state_dir)
        except _LOAD_ERRORS as error:
            raise TrainingStateError(
                f"{self.state_dir}: the saved state is incomplete or corrupt ({_brief(error)}); "
                f"{_FRESH_START}."
            ) from None
        return progress

    def export(self, write: Callable[[Path], Any]) -> None:
        """Write the model folder with ``write(model_dir)`` (main process only)."""
        if self.is_main:
            write(self.model_dir)
