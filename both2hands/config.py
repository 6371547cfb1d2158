"""Strict loading of dataclass configs from mappings and YAML/JSON files.

Every configurable object has a dataclass config. ``config_from_dict`` fills it from a mapping,
recursing into nested dataclass fields, and refuses unknown keys with an error naming the key and
the file, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

__all__ = [
    "PRECISIONS",
    "ConfigError",
    "check_guidance",
    "check_precision",
    "config_from_dict",
    "config_to_dict",
    "load_config_file",
]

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


def config_from_dict(
    cls: type[T], data: Mapping[str, Any], source: str = "<dict>", prefix: str = ""
) -> T:
    """Return ``cls(**data)`` with nested dataclasses built recursively; unknown keys raise."""
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"{source}: {prefix or 'config'} must be a mapping, got {type(data).__name__}."
        )
    hints = typing.get_type_hints(cls)
    fields = {field.name: field for field in dataclasses.fields(cls) if field.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{prefix}{unknown[0]}' for {cls.__name__}; "
            f"known keys: {', '.join(sorted(fields))}."
        )
    values = {}
    for name, value in data.items():
        nested = _dataclass_type(hints[name])
        if nested is not None and isinstance(value, Mapping):
            value = config_from_dict(nested, value, source, prefix=f"{prefix}{name}.")
        elif isinstance(value, list) and typing.get_origin(hints[name]) is tuple:
            value = tuple(value)
        values[name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{source}: invalid {prefix or ''}{cls.__name__}: {error}") from error


def config_to_dict(config: Any) -> dict[str, Any]:
    """Return a JSON-serialisable dict of a (nested) dataclass config."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def load_config_file(cls: type[T], path: str | Path) -> T:
    """Return the config of type ``cls`` read from a ``.yaml``/``.yml``/``.json`` file, strictly."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: config file not found.")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: not a valid YAML/JSON config ({error}).") from error
    return config_from_dict(cls, data or {}, source=str(path))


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
