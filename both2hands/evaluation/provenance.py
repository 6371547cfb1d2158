"""What a figure was computed with: SHA-256 digests of the model, the data and the evaluator.

Every result file the evaluation writes (``--out``) carries a ``provenance`` block, so a table on
the results page can be traced to the exact model folder, dataset copy and evaluator behind it.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from both2hands.files import sha256_of

__all__ = ["folder_digest", "provenance"]


def folder_digest(path: str | Path) -> str:
    """Return one SHA-256 over a file, or over a folder's files (relative names and contents,
    in sorted order, hidden files left out)."""
    path = Path(path)
    if path.is_file():
        return sha256_of(path)
    digest = hashlib.sha256()
    for file in sorted(p for p in path.rglob("*") if p.is_file()):
        relative = file.relative_to(path).as_posix()
        if any(part.startswith(".") for part in file.relative_to(path).parts):
            continue
        digest.update(relative.encode() + b"\0" + sha256_of(file).encode() + b"\0")
    return digest.hexdigest()


def provenance(**paths: str | Path | None) -> dict[str, Any]:
    """Return ``{name: {"path": ..., "sha256": ...}}`` for each given file or folder.

    A synthetic dataset folder is named by its generator version and seed as well.
    """
    from both2hands import __version__

    block: dict[str, Any] = {"both2hands": __version__}
    for name, path in paths.items():
        if path is None:
            continue
        path = Path(path)
        entry: dict[str, Any] = {"path": str(path), "sha256": folder_digest(path)}
        manifest = path / "manifest.json"
        if manifest.is_file():
            import json

            info = json.loads(manifest.read_text())
            entry.update({k: info.get(k) for k in ("generator_version", "seed", "num_clips")})
        block[name] = entry
    return block
