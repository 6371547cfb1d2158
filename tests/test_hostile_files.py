"""Hostile motion files and outputs: one line naming the file and key, exit 2, nothing written.

The corpus is built here, at test time, each file a few KB on disk: pickles whose values nest 10^5
deep or share references a billion times over, an ``.npz`` whose header claims 10^10 frames, deflate
bombs (stored as repeated deflate blocks, so building one is cheap), npz keys that are ``savez``
parameter names, absurd frame rates and lengths, BVH files nested too deep, sparse files past the
size limits. Then the outputs: folders, missing folders, and writers failing part-way through a
request, which must leave no file behind.
"""

from __future__ import annotations

import json
import os
import pickle
import struct
import subprocess
import sys
import zipfile
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from both2hands.cli import main as both2hands_main
from both2hands.motion import MotionFormatError, load_motion, resample, save_amass
from both2hands.motion.demo import demo_motion
from both2hands.motion.limits import (
    MAX_BVH_BYTES,
    MAX_FILE_FRAMES,
    MAX_NPZ_BYTES,
    MAX_PICKLE_BYTES,
    MAX_SECONDS,
    describe,
)

FRAMES = 12


# --- the corpus ------------------------------------------------------------------------------


def _npy_header(shape: tuple[int, ...], descr: str = "<f8") -> bytes:
    import io

    buffer = io.BytesIO()
    header = {"descr": descr, "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(buffer, header)
    return buffer.getvalue()


def _npy(array: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array)
    return buffer.getvalue()


def _deflated(prefix: bytes, zeros: int) -> tuple[bytes, int]:
    """Return a raw deflate stream of ``prefix`` then ``zeros`` zero bytes, and its CRC-32.

    After a full flush the compressor starts afresh, so one compressed MiB of zeros can be
    repeated: a GiB of data costs a few hundred KB and no compression time.
    """
    mib = b"\0" * 2**20
    compressor = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = compressor.compress(prefix) + compressor.flush(zlib.Z_FULL_FLUSH)
    block = compressor.compress(mib) + compressor.flush(zlib.Z_FULL_FLUSH)
    rest = compressor.compress(b"\0" * (zeros % 2**20)) + compressor.flush()
    crc = zlib.crc32(prefix)
    for _ in range(zeros // 2**20):
        crc = zlib.crc32(mib, crc)
    crc = zlib.crc32(b"\0" * (zeros % 2**20), crc)
    return head + block * (zeros // 2**20) + rest, crc


def _write_zip(path: Path, members: dict[str, bytes | tuple[bytes, int]]) -> Path:
    """Write a zip whose members are stored bytes or ``(prefix, zeros)`` deflated streams."""
    local, central = b"", b""
    for name, content in members.items():
        if isinstance(content, bytes):
            method, data, crc, size = 0, content, zlib.crc32(content), len(content)
        else:
            prefix, zeros = content
            method, size = 8, len(prefix) + zeros
            data, crc = _deflated(prefix, zeros)
        encoded = name.encode()
        fields = (20, 0, method, 0, 0x21, crc, len(data), size, len(encoded), 0)
        central += struct.pack("<IH", 0x02014B50, 20) + struct.pack("<HHHHHIIIHH", *fields)
        central += struct.pack("<HHHII", 0, 0, 0, 0, len(local)) + encoded
        local += struct.pack("<I", 0x04034B50) + struct.pack("<HHHHHIIIHH", *fields)
        local += encoded + data
    end = struct.pack(
        "<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), len(central), len(local), 0
    )
    path.write_bytes(local + central + end)
    return path


def _amass_arrays(frames: int = FRAMES, fps: float = 30.0) -> dict[str, np.ndarray]:
    body = demo_motion(frames)
    return {
        "poses": body.poses,
        "trans": body.root_translation,
        "mocap_framerate": np.array(fps),
        "gender": np.array("neutral"),
    }


def _good_members(frames: int = FRAMES, fps: float = 30.0, skip=()) -> dict[str, bytes]:
    arrays = _amass_arrays(frames, fps)
    return {f"{key}.npy": _npy(value) for key, value in arrays.items() if key not in skip}


def _amass_file(path: Path, frames: int = FRAMES, fps: float = 30.0, **extra) -> Path:
    arrays = {**_amass_arrays(frames, fps), **extra}
    with zipfile.ZipFile(path, "w") as archive:
        for key, value in arrays.items():
            archive.writestr(f"{key}.npy", _npy(np.asarray(value)))
    return path


def _clip(frames: int = FRAMES) -> dict:
    body = demo_motion(frames)
    return {
        "trans": body.root_translation,
        "root_orient": body.root_orient,
        "body_pose": body.body_pose,
        "hand_pose": body.hand_pose,
        "seq_len": frames,
        "data_path": "PLACEHOLDER_DATA_PATH",
        "body_cond": ["a person walks"] * 9,
        "hand_cond": ["PLACEHOLDER_HAND_COND"],
    }


def _deep_list(depth: int) -> bytes:
    """Pickle opcodes (protocol 2) building a list nested ``depth`` deep, left on the stack."""
    return pickle.EMPTY_LIST * depth + pickle.APPEND * (depth - 1)


def _laughs(levels: int = 9) -> bytes:
    """Pickle opcodes building ``[[... ['lol'] * 10 ...] * 10] * 10``: 10^levels leaves, a few
    hundred bytes, every level one list referenced ten times (the memo)."""
    opcodes = pickle.MARK + pickle.SHORT_BINUNICODE + b"\x03lol" + pickle.LIST
    for level in range(levels):
        memo = struct.pack("<I", 10**6 + level)  # far above the memo entries of the clip itself
        opcodes += pickle.LONG_BINPUT + memo + pickle.POP + pickle.MARK
        opcodes += (pickle.LONG_BINGET + memo) * 10 + pickle.LIST
    return opcodes


def _pickle_with(path: Path, key: str, opcodes: bytes) -> Path:
    """Write one clip whose ``key`` value is the object the raw ``opcodes`` build."""
    clip = _clip()
    clip[key] = "PLACEHOLDER_VALUE"
    if key != "data_path":
        clip["data_path"] = "walk"
    if key != "hand_cond":
        clip["hand_cond"] = ["wave"]
    data = pickle.dumps([clip], protocol=2)
    placeholder = pickle.BINUNICODE + struct.pack("<I", 17) + b"PLACEHOLDER_VALUE"
    assert data.count(placeholder) == 1
    path.write_bytes(data.replace(placeholder, opcodes))
    return path


def _bvh(frame_time: str = "0.0333333", frames: int = 3, depth: int = 1) -> str:
    lines = [
        "HIERARCHY",
        "ROOT Hips",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for level in range(1, depth):
        lines += [
            f"JOINT j{level}",
            "{",
            "OFFSET 0 1 0",
            "CHANNELS 3 Zrotation Xrotation Yrotation",
        ]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * depth
    channels = 6 + 3 * (depth - 1)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"]
    lines += [" ".join(["0"] * channels)] * frames
    return "\n".join(lines) + "\n"


def _sparse(path: Path, size: int) -> Path:
    with open(path, "wb") as file:
        file.truncate(size)
    return path


# --- running the commands --------------------------------------------------------------------


def _generate(tiny_model_folder: Path, body: Path, out: Path, *extra: str) -> int:
    return both2hands_main(
        [
            "generate",
            "--body",
            str(body),
            "--out",
            str(out),
            "--checkpoint",
            str(tiny_model_folder),
            "--quiet",
            "--steps",
            "1",
            "--up-axis",
            "y",
            *extra,
        ]
    )


def _render(motion: Path, out: Path) -> int:
    return both2hands_main(["render", str(motion), "--out", str(out)])


def _predict(*requests: tuple[Path, Path]) -> list[tuple[int, str]]:
    """Return the exit status and stderr of ``bilateral predict`` for each ``(body, out)``.

    Run in one child process from the repository root: ``tests/bilateral`` would shadow the
    ``bilateral`` package for a test module at the top of ``tests/``.
    """
    script = (
        "import contextlib, io, json, sys\n"
        "from bilateral.cli import main\n"
        "results = []\n"
        "for body, out in json.loads(sys.argv[1]):\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err):\n"
        "        code = main(['predict', '--body', body, '--out', out])\n"
        "    results.append((code, err.getvalue()))\n"
        "print(json.dumps(results))\n"
    )
    argument = json.dumps([[str(body), str(out)] for body, out in requests])
    done = subprocess.run(
        [sys.executable, "-c", script, argument],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).resolve().parents[1],
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    return [tuple(result) for result in json.loads(done.stdout.splitlines()[-1])]


def _files(folder: Path) -> list[str]:
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


HOSTILE_NPZ = {
    "header claims 10^10 frames": (
        lambda path: _write_zip(
            path, {**_good_members(skip=["poses"]), "poses.npy": _npy_header((10**10, 156))}
        ),
        ["'poses'", "claims shape (10000000000, 156)"],
    ),
    "more frames than the limit": (
        lambda path: _write_zip(
            path,
            {
                **_good_members(skip=["poses"]),
                "poses.npy": (
                    _npy_header((MAX_FILE_FRAMES + 1, 156)),
                    (MAX_FILE_FRAMES + 1) * 156 * 8,
                ),
            },
        ),
        ["'poses'", f"holds {MAX_FILE_FRAMES + 1} frames", f"at most {MAX_FILE_FRAMES}"],
    ),
    "deflate bomb": (
        lambda path: _write_zip(
            path,
            {**_good_members(), "dmpls.npy": (_npy_header((2**21, 64)), 2**21 * 64 * 8)},
        ),
        ["1024.0 MiB uncompressed", f"at most {MAX_NPZ_BYTES // 2**20} MiB"],
    ),
    "frame rate 1e-6": (
        lambda path: _amass_file(path, frames=10, fps=1e-6),
        ["'mocap_framerate'", "1e-06 frames per second", "expected 1 to 1000"],
    ),
    "frame rate 0.01": (
        lambda path: _amass_file(path, frames=10, fps=0.01),
        ["'mocap_framerate'", "0.01 frames per second"],
    ),
    "frame rate 1e9": (
        lambda path: _amass_file(path, frames=10, fps=1e9),
        ["'mocap_framerate'", "1e+09 frames per second"],
    ),
    "too long": (
        lambda path: _amass_file(path, frames=int(MAX_SECONDS) + 50, fps=1.0),
        ["lasts 650 s", f"at most {MAX_SECONDS:g} s"],
    ),
    "a member that is not .npy": (
        lambda path: _write_zip(path, {**_good_members(), "notes.txt": b"hello"}),
        ["'notes.txt'", "not a .npy array"],
    ),
    "SMPL-X header bomb": (
        lambda path: _write_zip(
            path,
            {
                **_good_members(skip=["poses"]),
                "expressions.npy": _npy(np.zeros((FRAMES, 100))),
                "poses.npy": _npy_header((10**10, 165)),
            },
        ),
        ["'poses'", "claims shape (10000000000, 165)"],
    ),
}


def _assert_nothing_written(folder: Path, inputs: list[str]) -> None:
    assert _files(folder) == sorted(inputs)


@pytest.mark.parametrize("case", list(HOSTILE_NPZ))
def test_generate_refuses_hostile_npz_files(
    tiny_model_folder, tmp_path, capsys, assert_refused, case
):
    write, names = HOSTILE_NPZ[case]
    body = write(tmp_path / "body.npz")
    code = _generate(tiny_model_folder, body, tmp_path / "out.npz", "--text", "wave")
    assert_refused(code, capsys.readouterr().err, "both2hands generate: error:", str(body), *names)
    _assert_nothing_written(tmp_path, ["body.npz"])


@pytest.mark.parametrize("case", ["header claims 10^10 frames", "deflate bomb", "frame rate 1e-6"])
def test_render_refuses_hostile_npz_files(tmp_path, capsys, assert_refused, case):
    write, names = HOSTILE_NPZ[case]
    body = write(tmp_path / "body.npz")
    assert_refused(_render(body, tmp_path / "p.png"), capsys.readouterr().err, str(body), *names)
    _assert_nothing_written(tmp_path, ["body.npz"])


def test_bilateral_predict_refuses_hostile_files_and_outputs(tmp_path, assert_refused):
    cases = []
    for case in ("header claims 10^10 frames", "deflate bomb", "frame rate 1e-6"):
        write, names = HOSTILE_NPZ[case]
        body = write(tmp_path / f"body{len(cases)}.npz")
        cases.append(((body, tmp_path / "o.npz"), [str(body), *names]))
    for case in ("seq_len nested 10^5 deep", "data_path billion laughs"):
        key, opcodes, names = HOSTILE_PICKLES[case]
        body = _pickle_with(tmp_path / f"data{len(cases)}.p", key, opcodes)
        cases.append(((Path(f"{body}#0"), tmp_path / "o.npz"), [f"{body}#0", *names]))
    good = _amass_file(tmp_path / "good.npz")
    (tmp_path / "folder.npz").mkdir()
    cases.append(((good, tmp_path / "missing" / "o.npz"), ["--out", "does not exist"]))
    cases.append(((good, tmp_path / "folder.npz"), ["--out", "is a folder"]))
    inputs = _files(tmp_path)
    for (code, stderr), (_, names) in zip(_predict(*(r for r, _ in cases)), cases, strict=True):
        assert_refused(code, stderr, "bilateral predict: error:", *names)
    _assert_nothing_written(tmp_path, inputs)


def test_a_refused_bomb_is_never_decompressed(tmp_path):
    """The deflate bomb (1 GiB of zeros) is refused from its directory: the process stays small."""
    body = HOSTILE_NPZ["deflate bomb"][0](tmp_path / "bomb.npz")
    script = (
        "import resource, sys\n"
        "from both2hands.motion import MotionFormatError, load_motion\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "try:\n    load_motion(sys.argv[1], up_axis='y')\n"
        "except MotionFormatError:\n    pass\n"
        "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "print((after - before) // 1024)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(body)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert int(done.stdout) < 64, done.stdout  # MiB of peak growth; the member is 1024 MiB


def test_npz_keys_named_like_savez_parameters_round_trip(tiny_model_folder, tmp_path):
    extra = {"file": np.arange(3.0), "allow_pickle": np.array([True]), "arr_0": np.ones(2)}
    body = _amass_file(tmp_path / "body.npz", **extra)
    out = tmp_path / "out.npz"
    assert _generate(tiny_model_folder, body, out, "--text", "wave") == 0
    with np.load(out) as written:
        assert set(extra) <= set(written.files)
        for key, value in extra.items():
            np.testing.assert_array_equal(written[key], value)
        assert written["poses"].shape == (FRAMES, 156)
        assert np.isfinite(written["poses"]).all()


def test_save_amass_writes_any_key_name(tmp_path):
    motion = load_motion(_amass_file(tmp_path / "in.npz", file=np.array(7.0)), up_axis="y")
    save_amass(tmp_path / "out.npz", motion)
    with np.load(tmp_path / "out.npz") as written:
        assert float(written["file"]) == 7.0


HOSTILE_PICKLES = {
    "seq_len nested 10^5 deep": ("seq_len", _deep_list(10**5), ["'seq_len'", "a list of length 1"]),
    "data_path nested 10^5 deep": ("data_path", _deep_list(10**5), ["'data_path'", "a list"]),
    "data_path billion laughs": ("data_path", _laughs(), ["'data_path'", "a list of length 10"]),
    "hand_cond billion laughs": ("hand_cond", _laughs(), ["'hand_cond'", "a list of length 10"]),
    "trans billion laughs": ("trans", _laughs(), ["'trans'", "expected a numpy array"]),
}


@pytest.mark.parametrize("case", list(HOSTILE_PICKLES))
def test_generate_refuses_hostile_pickles(
    tiny_model_folder, tmp_path, capsys, assert_refused, case
):
    key, opcodes, names = HOSTILE_PICKLES[case]
    body = _pickle_with(tmp_path / "data.p", key, opcodes)
    spec = Path(f"{body}#0")
    code = _generate(tiny_model_folder, spec, tmp_path / "out.npz", "--text", "wave")
    line = assert_refused(code, capsys.readouterr().err, f"{body}#0", *names)
    assert len(line) < 400
    _assert_nothing_written(tmp_path, ["data.p"])


def test_a_joblib_array_larger_than_the_file_is_refused_before_reading(tmp_path):
    from joblib.numpy_pickle import NumpyArrayWrapper

    clip = _clip()
    clip["trans"] = NumpyArrayWrapper(np.ndarray, (10**10, 3), "C", np.dtype("<f8"))
    (tmp_path / "data.p").write_bytes(pickle.dumps([clip], protocol=2))
    with pytest.raises(MotionFormatError, match=r"claims shape \(10000000000, 3\).* bytes follow"):
        load_motion(f"{tmp_path / 'data.p'}#0")


def test_the_pickled_values_of_a_valid_clip_still_load(tmp_path):
    clip = _clip()
    clip["hand_cond"] = np.array(["wave", "clap"])
    (tmp_path / "data.p").write_bytes(pickle.dumps([clip], protocol=2))
    motion = load_motion(f"{tmp_path / 'data.p'}#0", up_axis="y")
    assert motion.texts["hand"] == ["wave", "clap"]
    assert str(motion.extras["data_path"]) == "PLACEHOLDER_DATA_PATH"


HOSTILE_BVH = {
    "frame time 1e-9": (_bvh(frame_time="1e-9"), ["1e+09 frames per second", "1 to 1000"]),
    "frame time 1e6": (_bvh(frame_time="1000000"), ["1e-06 frames per second"]),
    "nested 10^5 deep": (_bvh(depth=10**5), ["nested deeper than 100 levels"]),
    "too long": (_bvh(frame_time="1", frames=int(MAX_SECONDS) + 1), ["lasts 601 s"]),
}


@pytest.mark.parametrize("case", list(HOSTILE_BVH))
def test_generate_and_render_refuse_hostile_bvh_files(
    tiny_model_folder, tmp_path, capsys, assert_refused, case
):
    text, names = HOSTILE_BVH[case]
    body = tmp_path / "take.bvh"
    body.write_text(text)
    code = _generate(tiny_model_folder, body, tmp_path / "out.npz", "--text", "wave")
    assert_refused(code, capsys.readouterr().err, str(body), *names)
    assert_refused(_render(body, tmp_path / "p.png"), capsys.readouterr().err, str(body), *names)
    _assert_nothing_written(tmp_path, ["take.bvh"])


@pytest.mark.parametrize("case", ["frame time 1e-9", "nested 10^5 deep"])
def test_the_strict_bvh_reader_applies_the_same_limits(tmp_path, case):
    from both2hands.motion import load_bvh

    text, names = HOSTILE_BVH[case]
    (tmp_path / "take.bvh").write_text(text)
    with pytest.raises(MotionFormatError, match=names[0].replace("+", r"\+")):
        load_bvh(tmp_path / "take.bvh")


@pytest.mark.parametrize(
    ("name", "size", "what"),
    [
        ("data.p#0", MAX_PICKLE_BYTES + 1, "a BOTH57M pickle"),
        ("take.bvh", MAX_BVH_BYTES + 1, "a BVH"),
    ],
)
def test_files_past_the_size_limits_are_refused_unread(
    tmp_path, capsys, assert_refused, name, size, what
):
    path = _sparse(tmp_path / name.split("#")[0], size)
    assert_refused(
        _render(tmp_path / name, tmp_path / "p.png"),
        capsys.readouterr().err,
        str(path),
        what,
        "may be at most",
    )


def test_resample_refuses_a_length_past_the_limit_before_allocating():
    slow = replace(demo_motion(10), fps=1e-6)
    with pytest.raises(MotionFormatError, match=f"at most {MAX_FILE_FRAMES}"):
        resample(slow, 30.0)


def test_extreme_but_valid_frame_rates_give_finite_hands(tiny_model_folder, tmp_path):
    for fps, frames in [(1.0, 8), (1000.0, 400)]:
        body = _amass_file(tmp_path / f"body_{fps:g}.npz", frames=frames, fps=fps)
        out = tmp_path / f"out_{fps:g}.npz"
        assert _generate(tiny_model_folder, body, out, "--text", "wave") == 0
        with np.load(out) as written:
            assert written["poses"].shape == (frames, 156)
            assert np.isfinite(written["poses"]).all()
            assert float(written["mocap_framerate"]) == fps


def test_describe_never_builds_a_huge_repr():
    deep: list = []
    for _ in range(10**5):
        deep = [deep]
    assert describe(deep) == "a list of length 1"
    assert describe(10**10000) == "an integer of 33220 bits"
    assert describe("x" * 10**6).endswith("(1000000 long)")
    assert describe(np.float64(2.5)) == "2.5"


# --- outputs ---------------------------------------------------------------------------------


@pytest.fixture
def body_npz(tmp_path) -> Path:
    return _amass_file(tmp_path / "body.npz")


def test_an_out_that_is_a_folder_is_refused_before_work(
    tiny_model_folder, tmp_path, body_npz, capsys, assert_refused
):
    (tmp_path / "out.npz").mkdir()
    code = _generate(tiny_model_folder, body_npz, tmp_path / "out.npz", "--text", "wave")
    assert_refused(code, capsys.readouterr().err, "--out", "out.npz", "is a folder")
    _assert_nothing_written(tmp_path, ["body.npz", "out.npz"])


@pytest.mark.parametrize(
    ("flag", "where", "message"),
    [
        ("--bvh", "missing/x.bvh", "does not exist"),
        ("--render", "body.npz/x.gif", "is not a folder"),
        ("--gltf", "missing/x.glb", "does not exist"),
    ],
)
def test_an_extra_output_that_cannot_be_written_is_refused_before_work(
    tiny_model_folder, tmp_path, body_npz, capsys, assert_refused, flag, where, message
):
    code = _generate(
        tiny_model_folder,
        body_npz,
        tmp_path / "out.npz",
        "--text",
        "wave",
        flag,
        str(tmp_path / where),
    )
    assert_refused(code, capsys.readouterr().err, flag, where, message)
    _assert_nothing_written(tmp_path, ["body.npz"])


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_an_unwritable_render_folder_is_refused_before_work(
    tiny_model_folder, tmp_path, body_npz, capsys, assert_refused
):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    code = _generate(
        tiny_model_folder,
        body_npz,
        tmp_path / "out.npz",
        "--text",
        "wave",
        "--render",
        str(locked / "p.gif"),
    )
    assert_refused(code, capsys.readouterr().err, "--render", "is not writable")
    _assert_nothing_written(tmp_path, ["body.npz", "locked"])


def test_a_failing_third_sample_leaves_no_output(
    tiny_model_folder, tmp_path, body_npz, capsys, assert_refused, monkeypatch
):
    import both2hands.motion.io as motion_io

    calls = []
    original = motion_io.save_like_source

    def fail_on_the_third(path, motion, **options):
        calls.append(path)
        if len(calls) == 3:
            raise OSError(f"{path}: disk full")
        original(path, motion, **options)

    monkeypatch.setattr(motion_io, "save_like_source", fail_on_the_third)
    code = _generate(
        tiny_model_folder,
        body_npz,
        tmp_path / "out.npz",
        "--text",
        "wave",
        "--num-samples",
        "3",
        "--bvh",
        str(tmp_path / "hands.bvh"),
    )
    assert_refused(code, capsys.readouterr().err, "disk full")
    assert len(calls) == 3
    _assert_nothing_written(tmp_path, ["body.npz"])


def test_a_failing_preview_leaves_no_motion_file(
    tiny_model_folder, tmp_path, body_npz, capsys, assert_refused, monkeypatch
):
    def no_ffmpeg(motion, out, **options):
        raise FileNotFoundError(f"{out}: no ffmpeg executable found")

    monkeypatch.setattr("both2hands.render.render_motion", no_ffmpeg)
    code = _generate(
        tiny_model_folder,
        body_npz,
        tmp_path / "out.npz",
        "--text",
        "wave",
        "--bvh",
        str(tmp_path / "hands.bvh"),
        "--render",
        str(tmp_path / "p.mp4"),
    )
    assert_refused(code, capsys.readouterr().err, "no ffmpeg")
    _assert_nothing_written(tmp_path, ["body.npz"])


def test_all_outputs_of_a_request_are_written_together(tiny_model_folder, tmp_path, body_npz):
    code = _generate(
        tiny_model_folder,
        body_npz,
        tmp_path / "out.npz",
        "--text",
        "wave",
        "--num-samples",
        "2",
        "--bvh",
        str(tmp_path / "hands.bvh"),
    )
    assert code == 0
    _assert_nothing_written(tmp_path, ["body.npz", "hands.bvh", "out_000.npz", "out_001.npz"])
    assert "HIERARCHY" in (tmp_path / "hands.bvh").read_text()


def test_render_checks_its_outputs_first_and_writes_all_or_nothing(
    tmp_path, body_npz, capsys, assert_refused, monkeypatch
):
    (tmp_path / "p.png").mkdir()
    assert_refused(
        _render(body_npz, tmp_path / "p.png"), capsys.readouterr().err, "--out", "is a folder"
    )

    def broken_gltf(path, motion):
        Path(path).write_bytes(b"half")
        raise OSError(f"{path}: disk full")

    monkeypatch.setattr("both2hands.motion.gltf.save_gltf", broken_gltf)
    code = both2hands_main(
        ["render", "demo", "--out", str(tmp_path / "s.png"), "--gltf", str(tmp_path / "s.glb")]
    )
    assert_refused(code, capsys.readouterr().err, "disk full")
    _assert_nothing_written(tmp_path, ["body.npz", "p.png"])


def test_two_outputs_on_one_file_are_refused():
    from both2hands.cli.common import CommandError
    from both2hands.cli.outputs import check_output_paths

    with pytest.raises(CommandError, match=r"--bvh x\.bvh: the same file as --out x\.bvh"):
        check_output_paths([("--out", Path("x.bvh")), ("--bvh", Path("x.bvh"))])
