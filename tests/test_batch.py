"""Hands for a whole dataset (``both2hands.batch``, ``both2hands generate --body DIR``): one
output per file, seeds per file, bad files reported, kill and resume, two processes against one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import both2hands.batch as batch
from both2hands.batch import (
    SETTINGS_FILE,
    file_seed,
    find_bodies,
    generate_dataset,
    read_texts,
    sample_paths,
)
from both2hands.cli import main
from both2hands.motion import load_bvh, load_motion
from both2hands.pipeline import Both2HandsPipeline

REPO_ROOT = Path(__file__).resolve().parents[1]
LENGTHS = {"a.npz": 37, "b.npz": 90, "sub/c.npz": 12, "sub/d.npz": 130, "sub/deep/e.npz": 50}


def _write_bodies(folder: Path, lengths: dict[str, int]) -> Path:
    """Write slices of examples/body.npz, an extra key kept, under ``folder``; return it."""
    example = dict(np.load(REPO_ROOT / "examples" / "body.npz"))
    for offset, (name, frames) in enumerate(lengths.items()):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        start = 5 * offset
        np.savez(
            path,
            poses=example["poses"][start : start + frames],
            trans=example["trans"][start : start + frames],
            mocap_framerate=example["mocap_framerate"],
            take_id=np.array(offset),
        )
    return folder


def _arrays(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    """Return every output file under ``folder`` (relative path → its arrays)."""
    out = {}
    for path in sorted(folder.rglob("*.npz")):
        with np.load(path) as archive:
            out[path.relative_to(folder).as_posix()] = {k: archive[k] for k in archive.files}
    return out


def _assert_identical(actual: dict, expected: dict) -> None:
    assert sorted(actual) == sorted(expected)
    for name in expected:
        assert sorted(actual[name]) == sorted(expected[name]), name
        for key in expected[name]:
            np.testing.assert_array_equal(actual[name][key], expected[name][key], err_msg=name)


@pytest.fixture(scope="module")
def pipe(tiny_model_folder) -> Both2HandsPipeline:
    return Both2HandsPipeline.from_pretrained(tiny_model_folder)


@pytest.fixture(scope="module")
def bodies(tmp_path_factory) -> Path:
    return _write_bodies(tmp_path_factory.mktemp("batch") / "bodies", LENGTHS)


def test_file_seed_is_pinned_and_depends_on_the_seed_and_the_path() -> None:
    # Pinned: a changed derivation would silently change every dataset's results.
    assert file_seed(0, "a/b.npz") == 8611689512059809295
    assert file_seed(1, "a/b.npz") == 4887921183590606133
    seeds = {file_seed(s, p) for s in range(3) for p in ("a.npz", "b.npz", "sub/a.npz")}
    assert len(seeds) == 9 and all(0 <= s < 2**63 for s in seeds)


def test_find_bodies_in_a_folder_and_by_glob(tmp_path) -> None:
    folder = _write_bodies(tmp_path / "data", {"z.npz": 3, "x/y.npz": 3, ".hidden/h.npz": 3})
    (folder / "notes.txt").write_text("not a body")
    (folder / "x" / ".y.npz.1234.tmp").write_text("an unfinished write")
    assert find_bodies(folder) == (folder, ["x/y.npz", "z.npz"])
    assert find_bodies(f"{folder}/**/*.npz") == (folder, ["x/y.npz", "z.npz"])
    assert find_bodies(f"{folder}/x/*.npz") == (folder / "x", ["y.npz"])
    with pytest.raises(FileNotFoundError, match="matches no file"):
        find_bodies(f"{folder}/*.bvh")
    nothing = tmp_path / "nothing"
    (nothing / ".hidden").mkdir(parents=True)
    (nothing / ".hidden" / "h.npz").write_bytes((folder / "z.npz").read_bytes())
    with pytest.raises(FileNotFoundError, match=r"no \.npz/\.bvh files under the folder"):
        find_bodies(nothing)


def test_read_texts_reads_the_map_and_names_the_line_of_each_error(tmp_path) -> None:
    good = tmp_path / "texts.jsonl"
    good.write_text(
        '{"path": "a.npz", "text": "make a fist"}\n\n{"path": "./sub/c.npz", "text": "wave"}\n'
    )
    assert read_texts(good) == {"a.npz": "make a fist", "sub/c.npz": "wave"}
    for line, message in [
        ("[1, 2]", r":1: expected an object"),
        ('{"path": "a.npz"}', r":1: expected an object"),
        ('{"path": "a.npz", "text": "  "}', r":1: the text of a\.npz is empty"),
        ('{"path": "/abs/a.npz", "text": "x"}', r":1: path '/abs/a\.npz' must be relative"),
        ('{"path": "../a.npz", "text": "x"}', r":1: path '\.\./a\.npz' must be relative"),
        ("{nope", r":1: not JSON"),
    ]:
        bad = tmp_path / "bad.jsonl"
        bad.write_text(line + "\n")
        with pytest.raises(ValueError, match=message):
            read_texts(bad)
    twice = tmp_path / "twice.jsonl"
    twice.write_text('{"path": "a.npz", "text": "x"}\n{"path": "a.npz", "text": "y"}\n')
    with pytest.raises(ValueError, match=r"twice\.jsonl:2: a\.npz is given a text twice"):
        read_texts(twice)


def test_each_file_gets_the_hands_it_gets_alone_with_its_derived_seed(
    pipe, bodies, tmp_path, capsys
) -> None:
    texts = {"b.npz": "make a fist", "sub/d.npz": "point with the right index finger"}
    alone = {}
    for name in LENGTHS:
        result = pipe(
            text=texts.get(name), body=load_motion(bodies / name), seed=file_seed(7, name)
        )
        alone[name] = result.hand_pose[0].reshape(-1, 30, 3)
    with_unknown = {**texts, "missing.npz": "wave"}
    one = generate_dataset(
        pipe, bodies, tmp_path / "one", texts=with_unknown, seed=7, files_per_batch=1
    )
    assert capsys.readouterr().err == "warning: 1 text(s) name no body file, e.g. missing.npz\n"
    assert one.done == sorted(LENGTHS) and not one.skipped and not one.failed
    assert one.frames == sum(LENGTHS.values())
    generate_dataset(pipe, bodies, tmp_path / "four", texts=texts, seed=7, files_per_batch=4)
    for name, frames in LENGTHS.items():
        source = load_motion(bodies / name)
        for run, exact in (("one", True), ("four", False)):
            output = load_motion(tmp_path / run / name)
            assert output.num_frames == frames
            np.testing.assert_array_equal(output.body_pose, source.body_pose)
            np.testing.assert_array_equal(output.extras["take_id"], source.extras["take_id"])
            if exact:  # a batch of one file is the single-file call itself
                np.testing.assert_array_equal(output.hand_pose, alone[name], err_msg=name)
            else:  # shared batches: equal up to float rounding
                np.testing.assert_allclose(output.hand_pose, alone[name], atol=1e-4, err_msg=name)
    # The seed is per file: two files with the same body but other paths get other hands.
    assert not np.allclose(alone["a.npz"][:12], alone["sub/c.npz"][:12], atol=1e-3)


def test_several_samples_and_bvh_outputs_are_named_as_the_pipeline_names_them(
    pipe, bodies, tmp_path
) -> None:
    result = pipe(body=load_motion(bodies / "a.npz"), num_samples=2, seed=0)
    assert result.save(tmp_path / "x.npz") == sample_paths(tmp_path / "x.npz", 2)
    summary = generate_dataset(
        pipe, f"{bodies}/sub/*.npz", tmp_path / "out", num_samples=2, output_format="bvh"
    )
    assert summary.done == ["c.npz", "d.npz"]
    written = sorted(
        p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*.bvh")
    )
    assert written == ["c_000.bvh", "c_001.bvh", "d_000.bvh", "d_001.bvh"]
    assert load_bvh(tmp_path / "out" / "d_001.bvh").rotations.shape[:2] == (130, 52)


@pytest.mark.filterwarnings("ignore:.*the body is Z-up")
def test_a_bvh_body_gives_its_own_bvh_with_new_fingers(pipe, bodies, tmp_path) -> None:
    from both2hands.motion import save_bvh

    folder = tmp_path / "takes"
    folder.mkdir()
    save_bvh(folder / "take.bvh", load_motion(bodies / "b.npz"))
    summary = generate_dataset(pipe, folder, tmp_path / "out", text="make a fist")
    assert summary.done == ["take.bvh"] and not summary.failed
    source, output = load_bvh(folder / "take.bvh"), load_bvh(tmp_path / "out" / "take.bvh")
    assert output.names == source.names and output.rotations.shape == source.rotations.shape
    finger = ("index", "middle", "pinky", "ring", "thumb")
    fingers = [i for i, name in enumerate(source.names) if name.split("_")[-1][:-1] in finger]
    body = [i for i in range(len(source.names)) if i not in fingers]
    assert len(fingers) == 30 and len(body) == 22
    np.testing.assert_allclose(output.rotations[:, body], source.rotations[:, body], atol=1e-5)
    assert not np.allclose(output.rotations[:, fingers], source.rotations[:, fingers], atol=1e-3)


def test_bad_files_are_reported_in_the_summary_and_the_others_done(
    tiny_model_folder, bodies, tmp_path, capsys
) -> None:
    folder = tmp_path / "bodies"
    _write_bodies(folder, {"good.npz": 40, "one_frame.npz": 1, "z/late.npz": 30})
    (folder / "broken.npz").write_bytes(b"not a zip archive")
    np.savez(folder / "no_trans.npz", poses=np.zeros((5, 156)))
    out = tmp_path / "out"
    argv = ["generate", "--body", str(folder), "--out", str(out)]
    argv += ["--checkpoint", str(tiny_model_folder), "--text", "make a fist", "--quiet"]
    argv += ["--files-per-batch", "2"]
    assert main(argv) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("done 2, skipped 0, failed 3 (70 frames in ")
    assert (
        lines[1]
        == f"failed broken.npz: {folder}/broken.npz: not an .npz archive (expected an AMASS SMPL+H .npz)."
    )
    assert lines[2].startswith("failed no_trans.npz: ") and "missing key 'trans'" in lines[2]
    assert lines[3].startswith("failed one_frame.npz: ") and "at least 2 are needed" in lines[3]
    assert len(lines) == 4
    assert sorted(_arrays(out)) == ["good.npz", "z/late.npz"]
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no temporary files left
    # A second run skips what is done and reports the same failures.
    assert main(argv) == 1
    assert capsys.readouterr().out.startswith("done 0, skipped 2, failed 3 (0 frames in ")


def test_a_killed_run_resumes_to_the_uninterrupted_result_without_redoing_complete_files(
    pipe, bodies, tmp_path, monkeypatch
) -> None:
    reference = tmp_path / "reference"
    generate_dataset(pipe, bodies, reference, text="make a fist", files_per_batch=2)
    # Batches: [a, b], [sub/c, sub/d], [sub/deep/e]. A kill after the third write stops the run
    # while the second batch is being written: a, b and sub/c are complete.
    out = tmp_path / "out"
    write, writes = batch._write, []

    def killed_after_three(pipe, result, job, *rest):
        if len(writes) == 3:
            raise KeyboardInterrupt
        write(pipe, result, job, *rest)
        writes.append(job.path)

    monkeypatch.setattr(batch, "_write", killed_after_three)
    with pytest.raises(KeyboardInterrupt):
        generate_dataset(pipe, bodies, out, text="make a fist", files_per_batch=2)
    assert sorted(_arrays(out)) == ["a.npz", "b.npz", "sub/c.npz"]
    complete = {name: os.stat(out / name) for name in ("a.npz", "b.npz", "sub/c.npz")}

    sampled, sample = [], batch._sample

    def counted(pipe, loaded, generate):
        sampled.append([job.path for job, _ in loaded])
        return sample(pipe, loaded, generate)

    writes.clear()
    monkeypatch.setattr(batch, "_write", lambda *a: (write(*a), writes.append(a[2].path)))
    monkeypatch.setattr(batch, "_sample", counted)
    summary = generate_dataset(pipe, bodies, out, text="make a fist", files_per_batch=2)
    assert summary.skipped == ["a.npz", "b.npz", "sub/c.npz"]
    assert summary.done == ["sub/d.npz", "sub/deep/e.npz"] and not summary.failed
    # The complete batch is not sampled again; the interrupted one is sampled whole, so that its
    # missing file gets the hands of the uninterrupted run; only missing files are written.
    assert sampled == [["sub/c.npz", "sub/d.npz"], ["sub/deep/e.npz"]]
    assert writes == ["sub/d.npz", "sub/deep/e.npz"]
    for name, before in complete.items():
        after = os.stat(out / name)
        assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    _assert_identical(_arrays(out), _arrays(reference))


def test_resuming_with_other_settings_or_into_the_body_folder_is_refused(
    tiny_model_folder, bodies, tmp_path, capsys
) -> None:
    out = tmp_path / "out"
    base = ["generate", "--body", str(bodies), "--checkpoint", str(tiny_model_folder), "--quiet"]
    assert main([*base, "--out", str(out), "--files-per-batch", "5"]) == 0
    settings = json.loads((out / SETTINGS_FILE).read_text())
    assert settings["seed"] == 0 and settings["files_per_batch"] == 5 and settings["text"] is None
    capsys.readouterr()
    before = _arrays(out)
    assert main([*base, "--out", str(out), "--files-per-batch", "5", "--text", "wave"]) == 2
    error = capsys.readouterr().err
    assert error == (
        f"both2hands generate: error: {out / SETTINGS_FILE}: this folder was generated with "
        "text=None, now 'wave'; resume with the same settings or choose another output folder.\n"
    )
    _assert_identical(_arrays(out), before)
    assert main([*base, "--out", str(bodies / "hands")]) == 2
    assert "lies inside the body folder" in capsys.readouterr().err
    assert not (bodies / "hands").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--render", "x.gif"], "--render is for one body file"),
        (["--frames", "40"], "--frames is for one body file"),
        (["--files-per-batch", "0"], "--files-per-batch must be at least 1, got 0"),
        (["--text", " "], "--text is empty"),
        (["--guidance", "0"], "guidance must be a number above 0"),
    ],
)
def test_bad_arguments_of_a_folder_run_are_one_line_and_write_nothing(
    tiny_model_folder, bodies, tmp_path, capsys, extra, message
) -> None:
    out = tmp_path / "out"
    argv = ["generate", "--body", str(bodies), "--out", str(out), "--quiet"]
    assert main([*argv, "--checkpoint", str(tiny_model_folder), *extra]) == 2
    error = capsys.readouterr().err.splitlines()
    assert len(error) == 1 and error[0].startswith("both2hands generate: error: ")
    assert message in error[0]
    assert not out.exists()


def test_folder_options_with_one_body_file_are_refused(bodies, tmp_path, capsys) -> None:
    argv = ["generate", "--body", str(bodies / "a.npz"), "--out", str(tmp_path / "x.npz")]
    assert main([*argv, "--texts", str(tmp_path / "t.jsonl")]) == 2
    assert capsys.readouterr().err == (
        "both2hands generate: error: --texts is for a folder or glob --body (docs/batch.md).\n"
    )


def test_two_processes_write_the_same_files_as_one_bit_for_bit(tiny_model_folder, tmp_path) -> None:
    folder = _write_bodies(tmp_path / "bodies", {**LENGTHS, "f.npz": 60, "g.npz": 25})
    # The last batch, [sub/deep/e, sub/deep/zz_broken], is the second process's.
    (folder / "sub" / "deep" / "zz_broken.npz").write_bytes(b"not a zip archive")
    texts = tmp_path / "texts.jsonl"
    texts.write_text('{"path": "b.npz", "text": "wave"}\n')
    args = ["--body", str(folder), "--checkpoint", str(tiny_model_folder), "--text", "make a fist"]
    args += ["--texts", str(texts), "--files-per-batch", "2", "--seed", "3", "--quiet"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    torchrun = Path(sys.executable).with_name("torchrun")
    runs = {
        "two": [str(torchrun), "--standalone", "--nproc_per_node", "2", "-m", "both2hands"],
        "one": [sys.executable, "-m", "both2hands"],
    }
    printed = {}
    for name, command in runs.items():
        done = subprocess.run(
            [*command, "generate", *args, "--out", str(tmp_path / name)],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 1, done.stderr[-3000:]  # one file failed
        printed[name] = done.stdout.splitlines()
    for lines in printed.values():  # the summary of all processes, printed once
        assert lines[0].startswith("done 7, skipped 0, failed 1 (")
        assert lines[1].startswith("failed sub/deep/zz_broken.npz: ") and len(lines) == 2
    expected = _arrays(tmp_path / "one")
    assert len(expected) == 7
    _assert_identical(_arrays(tmp_path / "two"), expected)


def test_a_list_call_takes_one_seed_per_body(pipe, bodies) -> None:
    a, b = load_motion(bodies / "a.npz"), load_motion(bodies / "sub/c.npz")
    batched = pipe(body=[a, b], seed=[5, 9])
    for motion, seed, result in zip((a, b), (5, 9), batched, strict=True):
        alone = pipe(body=motion, seed=seed).hand_pose
        np.testing.assert_allclose(result.hand_pose, alone, atol=1e-4)
    other = pipe(body=[a, b], seed=[5, 10])  # the second body's seed only
    np.testing.assert_array_equal(other[0].hand_pose, batched[0].hand_pose)
    assert not np.allclose(other[1].hand_pose, batched[1].hand_pose, atol=1e-3)
    with pytest.raises(ValueError, match="Got 1 seeds for 2 conditions"):
        pipe(body=[a, b], seed=[5])


def test_a_file_with_some_samples_written_gets_only_the_others(pipe, bodies, tmp_path) -> None:
    out = tmp_path / "out"
    generate_dataset(pipe, f"{bodies}/*.npz", out, num_samples=2, text="wave")
    reference = _arrays(out)
    assert sorted(reference) == ["a_000.npz", "a_001.npz", "b_000.npz", "b_001.npz"]
    kept = os.stat(out / "a_000.npz")
    (out / "a_001.npz").unlink()  # as a kill between the renames of one file's samples leaves it
    summary = generate_dataset(pipe, f"{bodies}/*.npz", out, num_samples=2, text="wave")
    assert summary.done == ["a.npz"] and summary.skipped == ["b.npz"]
    after = os.stat(out / "a_000.npz")
    assert (after.st_ino, after.st_mtime_ns) == (kept.st_ino, kept.st_mtime_ns)
    _assert_identical(_arrays(out), reference)
