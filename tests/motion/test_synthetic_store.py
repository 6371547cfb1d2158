"""Writing and reading synthetic dataset folders: determinism, splits, safe format, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from both2hands import cli
from both2hands.motion import load_motion
from both2hands.motion.synthetic import (
    GENERATOR_VERSION,
    HELDOUT_SPLIT,
    SPLITS,
    SynthConfig,
    load_synthetic_clip,
    load_synthetic_split,
    read_manifest,
    write_dataset,
)
from both2hands.motion.synthetic import build as build_module
from both2hands.motion.synthetic.grammar import all_templates
from both2hands.motion.synthetic.store import read_split

SMALL = SynthConfig(min_frames=60, max_frames=90, chunk_clips=7)
CLIPS = 40


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return a 40-clip dataset folder (seed 3)."""
    folder = tmp_path_factory.mktemp("synthetic") / "data"
    write_dataset(folder, num_clips=CLIPS, seed=3, config=SMALL)
    return folder


def _file_bytes(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}


def test_same_version_and_seed_give_byte_identical_files(dataset: Path, tmp_path: Path) -> None:
    again = write_dataset(tmp_path / "again", num_clips=CLIPS, seed=3, config=SMALL).parent
    assert _file_bytes(again) == _file_bytes(dataset)
    other = write_dataset(tmp_path / "other", num_clips=CLIPS, seed=4, config=SMALL).parent
    assert _file_bytes(other)["train.npz"] != _file_bytes(dataset)["train.npz"]


def test_chunk_size_does_not_change_the_data(dataset: Path, tmp_path: Path) -> None:
    config = SynthConfig(min_frames=60, max_frames=90, chunk_clips=100)
    folder = write_dataset(tmp_path / "one_chunk", num_clips=CLIPS, seed=3, config=config).parent
    assert _file_bytes(folder)["train.npz"] == _file_bytes(dataset)["train.npz"]


def test_manifest_records_version_seed_and_splits(dataset: Path) -> None:
    manifest = read_manifest(dataset)
    assert manifest["generator_version"] == GENERATOR_VERSION and manifest["seed"] == 3
    assert set(manifest["splits"]) == set(SPLITS)
    sizes = [manifest["splits"][split]["clips"] for split in SPLITS]
    assert sum(sizes) == CLIPS and min(sizes) >= 1
    firsts = [manifest["splits"][split]["first_index"] for split in SPLITS]
    assert firsts == list(np.cumsum([0, *sizes[:-1]]))


def test_files_are_npz_and_json_readable_without_pickle(dataset: Path) -> None:
    for split in SPLITS:
        with np.load(dataset / f"{split}.npz", allow_pickle=False) as archive:
            assert archive["hand_pose"].dtype == np.float32
            assert archive["offsets"][-1] == len(archive["hand_pose"])
        assert isinstance(json.loads((dataset / f"{split}.json").read_text()), list)


def test_heldout_phrasing_split_shares_no_template_with_train(dataset: Path) -> None:
    def templates_and_texts(split: str) -> tuple[set[str], set[str]]:
        records = read_split(dataset, split).records
        ids = {
            i
            for r in records
            for kind in ("hand", "body")
            for sentence in r["templates"][kind]
            for i in sentence
        }
        texts = {t for r in records for kind in ("hand", "body") for t in r["texts"][kind]}
        return ids, texts

    train_ids, train_texts = templates_and_texts("train")
    heldout_ids, heldout_texts = templates_and_texts(HELDOUT_SPLIT)
    assert train_ids and heldout_ids
    assert not train_ids & heldout_ids
    assert not train_texts & heldout_texts
    heldout_templates = {t.id for t in all_templates() if t.heldout}
    assert heldout_ids <= heldout_templates
    for split in ("train", "val", "test"):
        assert not templates_and_texts(split)[0] & heldout_templates, split


def test_clips_load_as_motion_records(dataset: Path) -> None:
    manifest = read_manifest(dataset)
    clips = load_synthetic_split(dataset, "val")
    first = manifest["splits"]["val"]["first_index"]
    assert len(clips) == manifest["splits"]["val"]["clips"]
    clip = load_synthetic_clip(dataset, first)
    np.testing.assert_array_equal(clip.hand_pose, clips[0].hand_pose)
    assert clip.hand_pose.dtype == np.float64 and clip.fps == 30.0
    assert 60 <= clip.num_frames <= 90
    assert len(clip.texts["hand"]) == 3 and len(clip.texts["body"]) == 3
    assert clip.extras["gesture_labels"].shape == (clip.num_frames, 2)
    assert clip.source == f"{dataset}#{first}"
    assert np.array_equal(load_motion(f"{dataset}#{first}").hand_pose, clip.hand_pose)


def test_bad_index_split_or_folder_is_named_in_the_error(dataset: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=f"index {CLIPS} out of range"):
        load_synthetic_clip(dataset, CLIPS)
    with pytest.raises(ValueError, match="'training'"):
        load_synthetic_split(dataset, "training")
    with pytest.raises(FileNotFoundError, match="no manifest.json"):
        load_synthetic_clip(tmp_path, 0)
    (tmp_path / "manifest.json").write_text(
        json.dumps({"format": "both2hands-synthetic", "format_version": 99})
    )
    with pytest.raises(ValueError, match="version 99"):
        read_manifest(tmp_path)


def test_write_refuses_a_non_empty_folder_and_leaves_nothing_on_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "file.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="busy"):
        write_dataset(tmp_path / "busy", num_clips=4, config=SMALL)

    def broken(*args, **kwargs):
        raise RuntimeError("render failed")

    monkeypatch.setattr(build_module, "render_clips", broken)
    with pytest.raises(RuntimeError, match="render failed"):
        write_dataset(tmp_path / "new", num_clips=4, config=SMALL)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]
    assert (tmp_path / "busy" / "file.txt").read_text() == "keep me"


def test_cli_data_synth_writes_a_dataset(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert (
        cli.main(
            [
                "data",
                "synth",
                "--out",
                str(tmp_path / "cli"),
                "--clips",
                "6",
                "--seed",
                "1",
                "--quiet",
            ]
        )
        == 0
    )
    assert "manifest.json" in capsys.readouterr().out
    assert read_manifest(tmp_path / "cli")["num_clips"] == 6
    assert (
        cli.main(["data", "synth", "--out", str(tmp_path / "cli"), "--clips", "6", "--quiet"]) == 2
    )


# SHA-256 of every file of an 80-clip dataset (20 clips in each split, default clip lengths,
# seed 0) at generator 2.1.0. A change here means every copy of the benchmark changes: bump
# GENERATOR_VERSION, regenerate docs/synthetic-data.md's statistics and update these together.
PINNED_SHA256 = {
    "manifest.json": "2a7095ce3a63b09ab553a1065cb981b6d342184d7f0d98de2c78b6d593637b9c",
    "test.json": "4376fa8b3ec6a5b9555de59691bbec7cb9d5ae06e6a76e57624f103d85bde549",
    "test.npz": "99f38d53470cf3064a68d08edde44357e7903336f07e5dcb0ee9d1e03f31ecc1",
    "test_heldout_phrasing.json": "fb92d775218e1f80d18be5fdd44db25667442c4d2321f83f8aa319bf5700186d",
    "test_heldout_phrasing.npz": "f036c59bdad1426c5d45abe52e8fe2c6e609b0b0e3425f5ec4b8672f66104da2",
    "train.json": "777c394d723eb183e83d0b6bb9dcbdb45300057b4d89c1473aac94c828845c64",
    "train.npz": "aec76c39245922cdfe4f86339e91ca95534590c6ac2be1aa0362d45307d96a39",
    "val.json": "6eca6a7d7d4f42c66f0660ae6eb43a05083c69d4e91c2204d87664a5ef88157e",
    "val.npz": "02c25b387f5b5b6c7f02e96c7716e0b64a6e9f4f63cfcb1f2013d1d58e6b304e",
}
QUARTERS = SynthConfig(val_fraction=0.25, test_fraction=0.25, heldout_fraction=0.25)


def test_pinned_bytes_of_a_small_benchmark(tmp_path: Path) -> None:
    import hashlib

    assert GENERATOR_VERSION == "2.1.0"
    folder = write_dataset(tmp_path / "pinned", num_clips=80, seed=0, config=QUARTERS).parent
    assert [read_manifest(folder)["splits"][s]["clips"] for s in SPLITS] == [20, 20, 20, 20]
    digests = {name: hashlib.sha256(data).hexdigest() for name, data in _file_bytes(folder).items()}
    assert digests == PINNED_SHA256


def test_each_clip_has_its_own_stream(tmp_path: Path) -> None:
    # The first clips of each split are the same whatever the dataset's size (a changed draw in one
    # clip changes no other), and streams of other splits or seeds differ.
    small = write_dataset(tmp_path / "small", num_clips=40, seed=0, config=QUARTERS).parent
    large = write_dataset(tmp_path / "large", num_clips=80, seed=0, config=QUARTERS).parent
    for split in SPLITS:
        a, b = read_split(small, split), read_split(large, split)
        texts = [r["texts"] for r in a.records]
        assert texts == [r["texts"] for r in b.records[: len(texts)]]
        frames = a.arrays["offsets"][-1]
        np.testing.assert_array_equal(a.arrays["hand_pose"], b.arrays["hand_pose"][:frames])
    spec = build_module.sample_split_clip(0, "train", 0, SMALL)
    assert build_module.sample_split_clip(0, "train", 0, SMALL) == spec
    assert build_module.sample_split_clip(0, "val", 0, SMALL) != spec
    assert build_module.sample_split_clip(1, "train", 0, SMALL) != spec
