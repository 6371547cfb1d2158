"""Writing files so that a failure never leaves a half-written one behind."""

from __future__ import annotations

import hashlib
import os
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

__all__ = ["atomic_write", "sha256_of", "staged_writes"]


@contextmanager
def atomic_write(path: Path) -> Iterator[BinaryIO]:
    """Yield a binary file that replaces ``path`` when the block ends without error.

    The data goes to a hidden temporary file in the same folder (so the final ``os.replace`` is an
    atomic rename on one file system), flushed to disk first; on any error the temporary file is
    removed and ``path`` is left as it was.
    """
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: the output folder {path.parent} does not exist.")
    temporary = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(temporary, "xb") as file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


@contextmanager
def staged_writes(paths: Sequence[Path]) -> Iterator[list[Path]]:
    """Yield a temporary path for each of ``paths``; rename them all over ``paths`` at the end.

    Write every file of a request to its temporary (hidden, beside its target, with the target's
    suffix so that writers choosing a format by suffix still work); only when the block ends
    without error are they renamed onto their targets, so a failure while writing any of them
    leaves no output behind. Temporaries are removed in every case.
    """
    token = uuid.uuid4().hex
    temporaries = [path.with_name(f".{path.stem}.{token}.partial{path.suffix}") for path in paths]
    try:
        yield temporaries
        for temporary, path in zip(temporaries, paths, strict=True):
            os.replace(temporary, path)
    finally:
        for temporary in temporaries:
            temporary.unlink(missing_ok=True)


def sha256_of(path: str | Path) -> str:
    """Return the SHA-256 hex digest of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
