"""Output paths checked before any work: each a file name in an existing, writable folder."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from both2hands.cli.common import CommandError

__all__ = ["check_output_paths"]


def check_output_paths(outputs: Iterable[tuple[str, Path]]) -> None:
    """Raise ``CommandError`` naming the flag unless every ``(flag, path)`` can be written.

    A path must not be a folder, its folder must exist and be writable, and no two outputs may be
    the same file.
    """
    seen: dict[Path, str] = {}
    for flag, path in outputs:
        where = f"{flag} {path}"
        if path.is_dir():
            raise CommandError(f"{where}: is a folder, expected the name of a file to write.")
        folder = path.parent
        if not folder.is_dir():
            state = "is not a folder" if folder.exists() else "does not exist"
            raise CommandError(f"{where}: the output folder {folder} {state}.")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise CommandError(f"{where}: the output folder {folder} is not writable.")
        key = path.resolve()
        if key in seen:
            raise CommandError(f"{where}: the same file as {seen[key]}; give each output its own.")
        seen[key] = where
