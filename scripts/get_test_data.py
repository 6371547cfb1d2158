"""Provide the real sample files the tests use, each checked by SHA-256.

Two files from public releases (both non-commercial: they are never committed to this
repository): BOTH2Hands' ``ExampleDataset.p`` (10 BOTH57M clips, CC BY-NC-SA 4.0) and AMASS's
``amass_sample.npz`` (AMASS licence, research only). Each is looked for, in order,

1. in ``../shared/fixtures/`` beside the repository (the project's own machines and CI),
2. in the cache ``$BOTH2HANDS_TEST_DATA`` (default ``~/.cache/both2hands/test-data``),
3. and otherwise downloaded once from its public source into that cache (short time-out).

Usage::

    python scripts/get_test_data.py            # provide both files, print where each is
    python scripts/get_test_data.py --offline  # only look, never download

Exit status 0 when every file is there, 1 when one could not be provided, 2 on a bad checksum.
The test suite's fixtures (tests/conftest.py) use ``locate`` from this module: they never
download, and skip (or fail under ``CI=true``) with the reason when a file is missing.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from both2hands.files import sha256_of

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_FIXTURES = REPO_ROOT.parent / "shared" / "fixtures"
DEFAULT_CACHE = Path("~/.cache/both2hands/test-data")
CACHE_VARIABLE = "BOTH2HANDS_TEST_DATA"
DOWNLOAD_TIMEOUT_S = 15.0
HOW_TO_GET = "run `python scripts/get_test_data.py` (needs internet once)"


@dataclass(frozen=True)
class SampleFile:
    """One sample file: its path under a fixtures folder, public source and SHA-256."""

    relative: str
    url: str
    sha256: str


TEST_FILES = {
    "both57m_example": SampleFile(
        "both57m/ExampleDataset.p",
        "https://github.com/Godheritage/BOTH2Hands/raw/main/dataset/ExampleDataset/ExampleDataset.p",
        "1f77549d168fd12ecd0ffd393c08a4db06182961737319f69647dd1e82f4f90c",
    ),
    "amass_sample": SampleFile(
        "amass/amass_sample.npz",
        "https://github.com/nghorbani/amass/raw/master/support_data/github_data/amass_sample.npz",
        "b7bd737171d3ac9c7b5e6423db0aec40fe532a4dd0004deeb566f246ee8eddf6",
    ),
}


class ChecksumError(RuntimeError):
    """A sample file is there but its SHA-256 is not the expected one."""


def cache_folder() -> Path:
    """Return the download cache: ``$BOTH2HANDS_TEST_DATA`` or ``~/.cache/both2hands/test-data``."""
    return Path(os.environ.get(CACHE_VARIABLE) or DEFAULT_CACHE).expanduser()


def _checked(path: Path, file: SampleFile) -> Path:
    actual = sha256_of(path)
    if actual != file.sha256:
        raise ChecksumError(
            f"{path}: SHA-256 {actual} is not the expected {file.sha256}; delete the file "
            f"(a cached one is fetched again by `python scripts/get_test_data.py`)."
        )
    return path


def locate(
    name: str, shared: Path | None = None, cache: Path | None = None
) -> tuple[Path | None, str]:
    """Return ``(path, where)`` of the sample file ``name`` without downloading.

    ``shared`` defaults to ``SHARED_FIXTURES`` and ``cache`` to ``cache_folder()``. ``path`` is
    None when the file is in neither folder; ``where`` then says how to get it. Raises
    ``ChecksumError`` when a copy is there with the wrong bytes.
    """
    file = TEST_FILES[name]
    shared = SHARED_FIXTURES if shared is None else shared
    cache = cache_folder() if cache is None else cache
    for folder, where in ((shared, "shared fixtures"), (cache, "cache")):
        path = folder / file.relative
        if path.is_file():
            return _checked(path, file), f"{where} {path}"
    return None, (
        f"{Path(file.relative).name} is in neither {shared} nor {cache / file.relative}: "
        f"{HOW_TO_GET}, or set ${CACHE_VARIABLE} to a folder that has it"
    )


def download(name: str, cache: Path | None = None, timeout: float = DOWNLOAD_TIMEOUT_S) -> Path:
    """Download ``name`` into the cache, check it, and return its path (all or nothing)."""
    file = TEST_FILES[name]
    target = (cache_folder() if cache is None else cache) / file.relative
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=target.parent, prefix=".partial-", delete=False) as out:
        partial = Path(out.name)
        try:
            with urllib.request.urlopen(file.url, timeout=timeout) as response:
                shutil.copyfileobj(response, out)
        except BaseException:
            out.close()
            partial.unlink(missing_ok=True)
            raise
    try:
        _checked(partial, file)
    except ChecksumError as error:
        partial.unlink(missing_ok=True)
        raise ChecksumError(f"downloaded from {file.url}: {error}") from None
    partial.replace(target)
    return target


def provide(
    name: str, shared: Path | None = None, cache: Path | None = None, offline: bool = False
) -> tuple[Path | None, str]:
    """Return ``(path, where)`` of ``name``, downloading it into the cache when it is missing."""
    path, where = locate(name, shared, cache)
    if path is not None or offline:
        return path, where
    file = TEST_FILES[name]
    try:
        path = download(name, cache)
    except OSError as error:  # URLError, time-outs and refused connections are all OSErrors
        return None, f"could not download {file.url} ({error}): {where}"
    return path, f"downloaded {path}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--offline", action="store_true", help="only look; never download")
    args = parser.parse_args(argv)
    status = 0
    for name in TEST_FILES:
        try:
            path, where = provide(name, offline=args.offline)
        except ChecksumError as error:
            print(f"[test data] {error}", file=sys.stderr)
            return 2
        print(f"[test data] {name}: {where}" if path else f"[test data] missing: {where}")
        status = status or int(path is None)
    return status


if __name__ == "__main__":
    sys.exit(main())
