"""The folder of a training run and what every trainer does with it (BOTH2Hands and bilateral).

Run folder::

    config.yaml      the resolved recipe (its ``base:`` chain merged in); a resume is checked
                     against it
    metrics.jsonl    one JSON line per logged step
    state/           accelerate state (weights, optimisers, RNG) and the trainer's own files;
                     ``progress.json`` is written last and marks a complete save
    model/           the exported model folder

Determinism: a step draws its global batch from ``step_generator(seed, step)`` and every process
takes its share; dropout and other draws from the global generator are seeded per step and
process (``seed_step``). A resumed run therefore repeats exactly what the interrupted one would
have done, whatever the number of processes.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import torch
import yaml
from accelerate import Accelerator

from both2hands.config import ConfigError, config_to_dict

__all__ = [
    "PROGRESS_FILE",
    "TrainingRun",
    "changed_fields",
    "check_resume",
    "describe_changes",
    "read_progress",
    "seed_step",
    "step_generator",
    "step_seed",
]

C = TypeVar("C")

PROGRESS_FILE = "progress.json"
CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.jsonl"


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


def read_progress(folder: str | Path) -> dict[str, Any] | None:
    """Return the ``progress.json`` of a run folder's complete saved state, or None."""
    path = Path(folder) / "state" / PROGRESS_FILE
    return json.loads(path.read_text()) if path.is_file() else None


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

    @property
    def is_main(self) -> bool:
        """Return whether this process writes the run folder's files."""
        return self.accelerator.is_main_process

    def start(self, config: Any, resume: bool) -> bool:
        """Write the config snapshot and return whether a saved state is to be resumed.

        A resumed run keeps the log up to the saved step (lines logged after it are repeated by
        the resumed steps); a fresh run starts a fresh log, and no longer marks an earlier
        state as complete (its files are overwritten by the first save).
        """
        progress = read_progress(self.path) if resume else None
        if self.is_main:
            self.path.mkdir(parents=True, exist_ok=True)
            document = yaml.safe_dump(config_to_dict(config), sort_keys=False)
            _write_atomically(self.path / CONFIG_FILE, document)
            self.truncate_log(0 if progress is None else int(progress["step"]))
            if progress is None:
                (self.state_dir / PROGRESS_FILE).unlink(missing_ok=True)
        self.accelerator.wait_for_everyone()
        return progress is not None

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
        """Save everything a resume needs: accelerate's state, then (main process)
        ``write_extra(state_dir)`` and last ``progress.json`` (with ``step``)."""
        self.accelerator.save_state(str(self.state_dir), safe_serialization=True)
        if self.is_main:
            if write_extra is not None:
                write_extra(self.state_dir)
            _write_atomically(self.state_dir / PROGRESS_FILE, json.dumps(progress))

    def load_state(self, read_extra: Callable[[Path], None] | None = None) -> dict[str, Any]:
        """Restore the saved state (accelerate loads with ``weights_only=True``), then
        ``read_extra(state_dir)``; return its progress."""
        self.accelerator.load_state(str(self.state_dir))
        if read_extra is not None:
            read_extra(self.state_dir)
        return json.loads((self.state_dir / PROGRESS_FILE).read_text())

    def export(self, write: Callable[[Path], Any]) -> None:
        """Write the model folder with ``write(model_dir)`` (main process only)."""
        if self.is_main:
            write(self.model_dir)
