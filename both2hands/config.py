"""Strict loading of dataclass configs from mappings and YAML/JSON files.

Every configurable object has a dataclass config. ``config_from_dict`` fills it from a mapping,
recursing into nested dataclass fields, and refuses unknown keys with an error naming the key and
the file, so a typo never silently falls back to a default.

A YAML/JSON file may start from another: ``base: ../default.yaml`` (a path relative to the file)
reads that file first and then applies this file's keys over it, section by section
(``read_config_mapping``). A variant recipe then holds only what differs from its base.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

__all__ = [
    "BASE_KEY",
    "PRECISIONS",
    "ConfigError",
    "check_guidance",
    "check_precision",
    "config_from_dict",
    "config_to_dict",
    "load_config_file",
    "merge_config_dicts",
    "read_config_mapping",
]

BASE_KEY = "base"
"""The top-level key of a config file that names the file it starts from."""

T = TypeVar("T")


class ConfigError(ValueError):
    """A config mapping or file that does not match its dataclass."""


def _dataclass_type(annotation: Any) -> type | None:
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for option in typing.get_args(annotation):
            if dataclasses.is_dataclass(option):
                return option
    return None


def _is_tuple(annotation: Any) -> bool:
    """Whether ``annotation`` is a tuple type, or a union (e.g. ``tuple[...] | None``) with one."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return any(_is_tuple(option) for option in typing.get_args(annotation))
    return typing.get_origin(annotation) is tuple


def _check_keys(cls: type, data: Any, source: str, prefix: str = "") -> None:
    """Raise ``ConfigError`` naming ``source`` for the first key of ``data`` (recursively into
    nested dataclass sections) that ``cls`` does not have."""
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"{source}: {prefix or 'config'} must be a mapping, got {type(data).__name__}."
        )
    hints = typing.get_type_hints(cls)
    fields = sorted(field.name for field in dataclasses.fields(cls) if field.init)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{prefix}{unknown[0]}' for {cls.__name__}; "
            f"known keys: {', '.join(fields)}."
        )
    for name, value in data.items():
        nested = _dataclass_type(hints[name])
        if nested is not None and isinstance(value, Mapping):
            _check_keys(nested, value, source, prefix=f"{prefix}{name}.")


def config_from_dict(
    cls: type[T], data: Mapping[str, Any], source: str = "<dict>", prefix: str = ""
) -> T:
    """Return ``cls(**data)`` with nested dataclasses built recursively; unknown keys raise."""
    _check_keys(cls, data, source, prefix)
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        nested = _dataclass_type(hints[name])
        if nested is not None and isinstance(value, Mapping):
            value = config_from_dict(nested, value, source, prefix=f"{prefix}{name}.")
        elif isinstance(value, list) and _is_tuple(hints[name]):
            value = tuple(value)
        values[name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{source}: invalid {prefix or ''}{cls.__name__}: {error}") from error


def config_to_dict(config: Any) -> dict[str, Any]:
    """Return a JSON-serialisable dict of a (nested) dataclass config."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def merge_config_dicts(
    cls: type, base: Mapping[str, Any], override: Mapping[str, Any]
) -> dict[str, Any]:
    """Return ``base`` with ``override`` applied: a section that is a nested dataclass of ``cls``
    in both is merged key by key (recursively), any other value (numbers, lists, free-form
    mappings such as ``model.text_encoder``, ``null``) replaces the base's whole."""
    hints = typing.get_type_hints(cls)
    merged = dict(base)
    for name, value in override.items():
        nested = _dataclass_type(hints[name]) if name in hints else None
        if (
            nested is not None
            and isinstance(value, Mapping)
            and isinstance(merged.get(name), Mapping)
        ):
            merged[name] = merge_config_dicts(nested, merged[name], value)
        else:
            merged[name] = value
    return merged


def _read_file(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: config file not found.")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: not a valid YAML/JSON config ({error}).") from error
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: config must be a mapping, got {type(data).__name__}.")
    return dict(data)


def read_config_mapping(
    cls: type,
    path: str | Path,
    upgrade: Callable[[dict[str, Any], str], dict[str, Any]] | None = None,
) -> tuple[dict[str, Any], list[Path]]:
    """Return the mapping a config file resolves to, and the files it was read from (the file
    first, then its bases).

    A ``base:`` key names another file, relative to this one, read first (it may have a base
    itself); this file's keys are then merged over it (``merge_config_dicts``). Each file's keys
    are checked against ``cls`` on their own, so an unknown key names the file that holds it;
    ``upgrade(data, file)``, when given, first rewrites a file's mapping written in an older
    format. A ``base:`` chain that comes back to a file it has read is an error naming the chain.
    """
    chain: list[Path] = []
    layers: list[dict[str, Any]] = []
    path = Path(path)
    while True:
        if path.resolve() in (seen.resolve() for seen in chain):
            loop = " -> ".join(str(seen) for seen in [*chain, path])
            raise ConfigError(f"{chain[0]}: the {BASE_KEY}: chain comes back to a file ({loop}).")
        data = _read_file(path)
        base = data.pop(BASE_KEY, None)
        if upgrade is not None:
            data = upgrade(data, str(path))
        _check_keys(cls, data, str(path))
        chain.append(path)
        layers.append(data)
        if base is None:
            break
        if not isinstance(base, str) or not base:
            raise ConfigError(
                f"{path}: {BASE_KEY} must be the path of another config file (relative to this "
                f"one), got {base!r}."
            )
        following = path.parent / base
        if not following.is_file():
            raise ConfigError(f"{path}: {BASE_KEY} {base!r} not found (no file {following}).")
        path = following
    merged: dict[str, Any] = {}
    for layer in reversed(layers):
        merged = merge_config_dicts(cls, merged, layer)
    return merged, chain


def load_config_file(
    cls: type[T],
    path: str | Path,
    upgrade: Callable[[dict[str, Any], str], dict[str, Any]] | None = None,
) -> T:
    """Return the config of type ``cls`` read from a ``.yaml``/``.yml``/``.json`` file, strictly,
    with its ``base:`` chain merged in (``read_config_mapping``)."""
    data, chain = read_config_mapping(cls, path, upgrade)
    source = str(chain[0])
    if len(chain) > 1:
        source += f" (with {BASE_KEY} {' -> '.join(str(base) for base in chain[1:])})"
    return config_from_dict(cls, data, source=source)


def check_guidance(value: float, name: str = "guidance") -> None:
    """Raise ``ValueError`` unless a classifier-free guidance scale is positive (NaN is not)."""
    if not value > 0:
        raise ValueError(f"{name} must be positive (1: no guidance), got {value}.")


PRECISIONS = ("float32", "bfloat16")
"""The denoisers' arithmetic at sampling: float32, or bfloat16 autocast."""


def check_precision(value: str) -> None:
    """Raise ``ValueError`` unless ``value`` is one of ``PRECISIONS``."""
    if value not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {value!r}.")
