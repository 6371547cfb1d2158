"""Provenance digests: stable, content-sensitive, name-sensitive; dataset folders named."""

import hashlib
import json

from both2hands.evaluation.provenance import folder_digest, provenance


def test_digests_follow_contents_and_names(tmp_path):
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "a.json").write_text("{}")
    (folder / ".hidden").write_text("ignored")
    first = folder_digest(folder)
    assert folder_digest(folder) == first
    expected = hashlib.sha256(b"a.json\0" + hashlib.sha256(b"{}").hexdigest().encode() + b"\0")
    assert first == expected.hexdigest()
    (folder / ".hidden").write_text("still ignored")
    assert folder_digest(folder) == first
    (folder / "a.json").write_text("{ }")
    assert folder_digest(folder) != first
    assert folder_digest(folder / "a.json") == hashlib.sha256(b"{ }").hexdigest()


def test_provenance_names_a_dataset_by_generator_and_seed(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "manifest.json").write_text(json.dumps({"generator_version": "2.0.0", "seed": 3}))
    block = provenance(data=data, evaluator=None)
    assert block["data"]["generator_version"] == "2.0.0" and block["data"]["seed"] == 3
    assert "evaluator" not in block and "both2hands" in block
