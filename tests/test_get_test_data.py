"""scripts/get_test_data.py and the sample-file fixtures: shared folder, cache, download, checksum,
skip offline, fail under CI."""

import hashlib

import pytest

PAYLOAD = b"not a real capture, only bytes with a known digest\n"


@pytest.fixture
def fake_file(test_data, tmp_path, monkeypatch):
    """Replace the sample-file table by one small file served from a local ``file://`` source."""
    source = tmp_path / "source" / "sample.bin"
    source.parent.mkdir()
    source.write_bytes(PAYLOAD)
    entry = test_data.SampleFile(
        "kind/sample.bin", source.as_uri(), hashlib.sha256(PAYLOAD).hexdigest()
    )
    monkeypatch.setattr(test_data, "TEST_FILES", {"sample": entry})
    monkeypatch.setattr(test_data, "SHARED_FIXTURES", tmp_path / "shared")
    monkeypatch.setenv(test_data.CACHE_VARIABLE, str(tmp_path / "cache"))
    return entry


def test_the_table_matches_the_fixtures_readme(test_data):
    readme = test_data.REPO_ROOT.parent / "shared" / "fixtures" / "README.md"
    if not readme.is_file():
        pytest.skip("no ../shared/fixtures/README.md on this machine")
    text = readme.read_text()
    for file in test_data.TEST_FILES.values():
        assert f"`{file.relative}` | {file.url} | `{file.sha256}`" in text


def test_shared_folder_comes_first(test_data, fake_file, tmp_path):
    for folder in ("shared", "cache"):
        (tmp_path / folder / "kind").mkdir(parents=True)
        (tmp_path / folder / fake_file.relative).write_bytes(PAYLOAD)
    path, where = test_data.locate("sample")
    assert path == tmp_path / "shared" / fake_file.relative
    assert where.startswith("shared fixtures")
    (tmp_path / "shared" / fake_file.relative).unlink()
    assert test_data.locate("sample")[0] == tmp_path / "cache" / fake_file.relative


def test_missing_file_says_how_to_get_it(test_data, fake_file, tmp_path):
    path, where = test_data.locate("sample")
    assert path is None
    assert "scripts/get_test_data.py" in where and "sample.bin" in where


def test_wrong_checksum_names_the_file(test_data, fake_file, tmp_path):
    (tmp_path / "cache" / "kind").mkdir(parents=True)
    (tmp_path / "cache" / fake_file.relative).write_bytes(PAYLOAD + b"tampered")
    with pytest.raises(test_data.ChecksumError, match=r"sample\.bin: SHA-256 [0-9a-f]{64} is not"):
        test_data.locate("sample")


def test_download_fills_the_cache_once(test_data, fake_file, tmp_path, capsys):
    assert test_data.main(["--offline"]) == 1
    assert "missing" in capsys.readouterr().out
    assert test_data.main([]) == 0
    cached = tmp_path / "cache" / fake_file.relative
    assert cached.read_bytes() == PAYLOAD
    assert "downloaded" in capsys.readouterr().out
    assert test_data.main(["--offline"]) == 0  # found in the cache, nothing fetched
    assert "cache" in capsys.readouterr().out


def test_bad_download_leaves_nothing(test_data, fake_file, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(
        test_data.TEST_FILES,
        "sample",
        test_data.SampleFile(fake_file.relative, fake_file.url, "0" * 64),
    )
    assert test_data.main([]) == 2
    assert "downloaded from file:" in capsys.readouterr().err
    assert list((tmp_path / "cache" / "kind").iterdir()) == []


def test_unreachable_source_is_reported_not_raised(test_data, fake_file, tmp_path, monkeypatch):
    gone = test_data.SampleFile(fake_file.relative, (tmp_path / "gone.bin").as_uri(), "0" * 64)
    monkeypatch.setitem(test_data.TEST_FILES, "sample", gone)
    path, where = test_data.provide("sample")
    assert path is None and where.startswith("could not download")
    assert list((tmp_path / "cache" / "kind").iterdir()) == []


def test_fixture_skips_offline_and_fails_under_ci(test_data, fake_file, monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="get_test_data.py"):
        test_data.sample_file("sample")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI needs the sample file"):
        test_data.sample_file("sample")
