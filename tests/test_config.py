from dataclasses import dataclass, field

import pytest

from both2hands.config import (
    ConfigError,
    config_from_dict,
    config_to_dict,
    load_config_file,
    read_config_mapping,
)


@dataclass(frozen=True)
class _Inner:
    width: int = 8
    sizes: tuple[int, ...] = (1, 2)


@dataclass(frozen=True)
class _Outer:
    name: str = "x"
    inner: _Inner = field(default_factory=_Inner)


def test_nested_round_trip():
    config = config_from_dict(_Outer, {"name": "y", "inner": {"width": 3, "sizes": [4, 5]}})
    assert config == _Outer(name="y", inner=_Inner(width=3, sizes=(4, 5)))
    assert config_from_dict(_Outer, config_to_dict(config)) == config


def test_unknown_key_names_key_and_file(tmp_path):
    path = tmp_path / "run.yaml"
    path.write_text("name: y\ninner:\n  widht: 3\n")
    with pytest.raises(ConfigError, match=r"run\.yaml: unknown key 'inner\.widht'"):
        load_config_file(_Outer, path)


def test_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="absent.yaml"):
        load_config_file(_Outer, tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="bad.yaml"):
        load_config_file(_Outer, bad)
    not_mapping = tmp_path / "list.yaml"
    not_mapping.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config_file(_Outer, not_mapping)


@dataclass(frozen=True)
class _Recipe:
    name: str = "x"
    inner: _Inner = field(default_factory=_Inner)
    encoder: dict = field(default_factory=dict)
    steps: int = 1


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_a_base_chain_merges_section_by_section(tmp_path):
    _write(
        tmp_path / "root.yaml",
        "name: root\ninner: {width: 8, sizes: [1, 2]}\nencoder: {a: 1, b: 2}\n",
    )
    _write(tmp_path / "mid.yaml", "base: root.yaml\ninner: {width: 3}\nsteps: 5\n")
    leaf = _write(
        tmp_path / "variants" / "leaf.yaml",
        "base: ../mid.yaml  # relative to this file\nname: leaf\ninner: {sizes: [7]}\nencoder: {a: 3}\n",
    )
    # By hand: name from leaf; inner.width from mid, inner.sizes from leaf (a section merges key
    # by key); steps from mid; encoder, a free-form mapping, is leaf's whole (not {a: 3, b: 2}).
    expected = _Recipe(name="leaf", inner=_Inner(width=3, sizes=(7,)), encoder={"a": 3}, steps=5)
    assert load_config_file(_Recipe, leaf) == expected
    data, chain = read_config_mapping(_Recipe, leaf)
    assert data == {
        "name": "leaf",
        "inner": {"width": 3, "sizes": [7]},
        "encoder": {"a": 3},
        "steps": 5,
    }
    assert chain == [leaf, leaf.parent / "../mid.yaml", leaf.parent / "../root.yaml"]


def test_a_base_chain_that_loops_is_an_error_naming_the_chain(tmp_path):
    first = _write(tmp_path / "a.yaml", "base: b.yaml\nsteps: 2\n")
    _write(tmp_path / "b.yaml", "base: a.yaml\nname: y\n")
    with pytest.raises(
        ConfigError, match=r"a\.yaml: the base: chain comes back.*a\.yaml -> .*b\.yaml -> .*a\.yaml"
    ):
        load_config_file(_Recipe, first)
    itself = _write(tmp_path / "self.yaml", "base: self.yaml\n")
    with pytest.raises(ConfigError, match="comes back"):
        load_config_file(_Recipe, itself)


def test_unknown_keys_and_missing_bases_name_the_file_that_holds_them(tmp_path):
    _write(tmp_path / "base.yaml", "inner: {widht: 3}\n")
    variant = _write(tmp_path / "variant.yaml", "base: base.yaml\nsteps: 2\n")
    with pytest.raises(ConfigError, match=r"base\.yaml: unknown key 'inner\.widht'"):
        load_config_file(_Recipe, variant)
    _write(tmp_path / "base.yaml", "steps: 1\n")
    _write(tmp_path / "variant.yaml", "base: base.yaml\nstpes: 2\n")
    with pytest.raises(ConfigError, match=r"variant\.yaml: unknown key 'stpes'"):
        load_config_file(_Recipe, variant)
    orphan = _write(tmp_path / "orphan.yaml", "base: gone.yaml\n")
    with pytest.raises(ConfigError, match=r"orphan\.yaml: base 'gone\.yaml' not found"):
        load_config_file(_Recipe, orphan)
    _write(tmp_path / "bad_base.yaml", "base: [a.yaml]\n")
    with pytest.raises(ConfigError, match=r"bad_base\.yaml: base must be the path"):
        load_config_file(_Recipe, tmp_path / "bad_base.yaml")


def test_an_invalid_merged_value_names_the_file_and_its_bases(tmp_path):
    @dataclass(frozen=True)
    class _Positive:
        steps: int = 1

        def __post_init__(self):
            if self.steps < 1:
                raise ValueError("steps must be positive")

    _write(tmp_path / "base.yaml", "steps: 0\n")
    variant = _write(tmp_path / "variant.yaml", "base: base.yaml\n")
    with pytest.raises(ConfigError, match=r"variant\.yaml \(with base .*base\.yaml\).*positive"):
        load_config_file(_Positive, variant)
