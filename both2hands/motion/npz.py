"""``.npz`` archives read without trusting them and written whatever their key names.

Reading checks each member before a byte of its data is read: the archive holds at most
``MAX_NPZ_MEMBERS`` members, each a ``.npy`` array whose header (read with
``numpy.lib.format.read_array_header_1_0`` / ``_2_0``) has no Python objects and whose shape and
dtype account exactly for the member's uncompressed size, the members read take at most
``MAX_NPZ_BYTES`` uncompressed, and a per-frame key holds at most ``MAX_FILE_FRAMES`` frames. So a
header that claims 10^10 frames or a deflate bomb is refused by its numbers, not by running out of
memory. Writing goes through ``zipfile`` and ``numpy.lib.format.write_array`` member by member, as
``numpy.savez`` does, so a key named ``file`` or ``allow_pickle`` round-trips like any other.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import BinaryIO

import numpy as np

from both2hands.motion.errors import MotionFileNotFoundError, MotionFormatError, one_line
from both2hands.motion.limits import MAX_FILE_FRAMES, MAX_NPZ_BYTES, MAX_NPZ_MEMBERS

__all__ = ["npz_shapes", "read_npz", "write_npz"]

_HEADER_READERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}


def read_npz(
    path: str | Path,
    what: str,
    keys: Collection[str] | None = None,
    frame_keys: Collection[str] = (),
) -> dict[str, np.ndarray]:
    """Return the arrays of the ``.npz`` at ``path`` (only ``keys`` where given, if present).

    ``what`` names the expected content in messages (``"an AMASS SMPL+H .npz"``); ``frame_keys``
    are keys whose first axis counts frames, checked against ``MAX_FILE_FRAMES`` from the header.

    Raises:
        MotionFormatError: naming the file (and key) for a file that is not a zip archive, a member
            that is not a plain ``.npy`` array, a header that does not match the member's size, or
            an archive over the limits (``MotionFileNotFoundError`` if missing).
    """
    path = Path(path)
    with _open(path, what) as archive:
        members = _members(path, archive)
        wanted = {key: info for key, info in members.items() if keys is None or key in keys}
        _check_total(path, wanted)
        headers = {key: _header(path, archive, key, info) for key, info in wanted.items()}
        for key in frame_keys:
            shape = headers[key][0] if key in headers else ()
            if shape and shape[0] > MAX_FILE_FRAMES:
                raise MotionFormatError(
                    f"{path}: key {key!r} holds {shape[0]} frames, at most {MAX_FILE_FRAMES} "
                    "are accepted; cut it into shorter clips."
                )
        return {key: _read(path, archive, key, info) for key, info in wanted.items()}


def npz_shapes(path: str | Path, what: str) -> dict[str, tuple[int, ...]]:
    """Return the shape of every array of the ``.npz`` at ``path``, read from the headers only."""
    path = Path(path)
    with _open(path, what) as archive:
        return {
            key: _header(path, archive, key, info)[0]
            for key, info in _members(path, archive).items()
        }


def write_npz(file: BinaryIO, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` to the open binary ``file`` as an uncompressed ``.npz`` (no pickles)."""
    with zipfile.ZipFile(file, mode="w", compression=zipfile.ZIP_STORED) as archive:
        for key, value in arrays.items():
            with archive.open(f"{key}.npy", mode="w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _open(path: Path, what: str) -> zipfile.ZipFile:
    if not path.is_file():
        raise MotionFileNotFoundError(f"{path}: no such file (expected {what}).")
    if not zipfile.is_zipfile(path):
        raise MotionFormatError(f"{path}: not an .npz archive (expected {what}).")
    try:
        return zipfile.ZipFile(path)
    except Exception as error:  # a crafted central directory can fail in many ways
        raise MotionFormatError(f"{path}: corrupt .npz archive ({one_line(error)}).") from None


def _members(path: Path, archive: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    """Return the archive's members by key (the name without ``.npy``)."""
    infos = archive.infolist()
    if len(infos) > MAX_NPZ_MEMBERS:
        raise MotionFormatError(
            f"{path}: holds {len(infos)} archive members, at most {MAX_NPZ_MEMBERS} are accepted."
        )
    members = {}
    for info in infos:
        if not info.filename.endswith(".npy"):
            raise MotionFormatError(
                f"{path}: archive member {info.filename[:80]!r} is not a .npy array."
            )
        members[info.filename[: -len(".npy")]] = info
    return members


def _check_total(path: Path, members: Mapping[str, zipfile.ZipInfo]) -> None:
    total = sum(info.file_size for info in members.values())
    if total > MAX_NPZ_BYTES:
        raise MotionFormatError(
            f"{path}: its arrays take {total / 2**20:.1f} MiB uncompressed, at most "
            f"{MAX_NPZ_BYTES / 2**20:.0f} MiB are accepted."
        )


def _header(
    path: Path, archive: zipfile.ZipFile, key: str, info: zipfile.ZipInfo
) -> tuple[tuple[int, ...], np.dtype]:
    """Return a member's shape and dtype, checked to account exactly for its size."""
    where = f"{path}: key {key[:80]!r}"
    try:
        with archive.open(info) as member:
            version = np.lib.format.read_magic(member)
            if version not in _HEADER_READERS:
                raise MotionFormatError(f"{where}: unsupported .npy format version {version}.")
            shape, _, dtype = _HEADER_READERS[version](member)
            offset = member.tell()
    except MotionFormatError:
        raise
    except Exception as error:  # a crafted member can fail in many ways
        raise MotionFormatError(
            f"{path}: archive member {info.filename[:80]!r} is not a .npy array "
            f"({one_line(error)})."
        ) from None
    if dtype.hasobject:
        raise MotionFormatError(
            f"{where} cannot be read (it holds pickled Python objects, refused with "
            "allow_pickle=False); motion archives hold plain numeric and string arrays."
        )
    claimed = math.prod(shape) * dtype.itemsize
    if offset + claimed != info.file_size:
        raise MotionFormatError(
            f"{where}: its header claims shape {shape} of {dtype} ({claimed} bytes) but the "
            f"member holds {info.file_size - offset} bytes; the archive is corrupt."
        )
    return shape, dtype


def _read(path: Path, archive: zipfile.ZipFile, key: str, info: zipfile.ZipInfo) -> np.ndarray:
    try:
        with archive.open(info) as member:
            return np.lib.format.read_array(member, allow_pickle=False)
    except Exception as error:  # a bad CRC, a truncated stream, ...
        raise MotionFormatError(
            f"{path}: key {key[:80]!r} cannot be read ({one_line(error)})."
        ) from None
