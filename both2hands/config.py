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
import math
import reprlib
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

__all__ = [
    "BASE_KEY",
    "MAX_GUIDANCE",
    "MAX_NESTING",
    "PRECISIONS",
    "ConfigError",
    "check_guidance",
    "check_positive",
    "check_precision",
    "config_from_dict",
    "config_to_dict",
    "load_config_file",
    "merge_config_dicts",
    "one_line",
    "read_config_mapping",
]

BASE_KEY = "base"
"""The top-level key of a config file that names the file it starts from."""

MAX_NESTING = 32
"""The deepest nesting of lists and mappings a free-form config value (``Any``) may have."""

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


_short_repr = reprlib.Repr()
_short_repr.maxstring = _short_repr.maxother = 60


def _describe(annotation: Any) -> str:
    """Return what a value of ``annotation`` looks like in a config file, for messages."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(option) for option in args)
    if origin is Literal:
        return "one of " + ", ".join(repr(choice) for choice in args)
    if origin is tuple:
        return "a list"
    if origin in (dict, Mapping) or dataclasses.is_dataclass(annotation):
        return "a mapping"
    names = {
        bool: "true or false",
        int: "an integer",
        float: "a finite number",
        str: "a string",
        type(None): "null",
    }
    return names.get(annotation, getattr(annotation, "__name__", str(annotation)))


def _nesting(value: Any) -> int:
    """Return how deeply lists and mappings nest in ``value`` (0: a scalar), without recursion;
    stops counting past ``MAX_NESTING``."""
    deepest, pending = 0, [(value, 0)]
    while pending:
        item, depth = pending.pop()
        children = item.values() if isinstance(item, Mapping) else item
        if isinstance(item, (Mapping, list, tuple)):
            deepest = max(deepest, depth + 1)
            if deepest > MAX_NESTING:
                return deepest
            pending.extend((child, depth + 1) for child in children)
    return deepest


def _checked(annotation: Any, value: Any) -> Any:
    """Return ``value`` as a field of type ``annotation`` holds it (an int as a float, a list as
    a tuple), or raise ``TypeError`` when it is not of that type."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        for option in args:
            try:
                return _checked(option, value)
            except TypeError:
                continue
        raise TypeError
    if origin is Literal:
        if any(type(value) is type(choice) and value == choice for choice in args):
            return value
        raise TypeError
    if annotation is Any or origin in (dict, Mapping) or annotation is dict:
        if annotation is not Any and not isinstance(value, Mapping):
            raise TypeError
        if _nesting(value) > MAX_NESTING:
            raise TypeError
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise TypeError
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_checked(args[0], item) for item in value)
        if args and len(args) != len(value):
            raise TypeError
        return tuple(value) if not args else tuple(map(_checked, args, value))
    if dataclasses.is_dataclass(annotation):
        if isinstance(value, annotation):
            return value
        raise TypeError
    if annotation is type(None):
        if value is None:
            return None
        raise TypeError
    if annotation is bool:
        if isinstance(value, bool):
            return value
        raise TypeError
    if annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise TypeError
    if annotation is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            return float(value)
        raise TypeError
    if annotation is str:
        if isinstance(value, str):
            return value
        raise TypeError
    return value


def _field_value(annotation: Any, value: Any, source: str, key: str) -> Any:
    """Return a field's value checked against its annotation; raise ``ConfigError`` naming the
    file, the key, what was expected and what was found."""
    try:
        return _checked(annotation, value)
    except TypeError:
        expected = _describe(annotation)
        if (annotation is Any or isinstance(value, (Mapping, list))) and _nesting(
            value
        ) > MAX_NESTING:
            found = f"a value nested more than {MAX_NESTING} levels deep"
        else:
            found = _short_repr.repr(value)
        raise ConfigError(f"{source}: {key} must be {expected}, got {found}.") from None


def config_from_dict(
    cls: type[T], data: Mapping[str, Any], source: str = "<dict>", prefix: str = ""
) -> T:
    """Return ``cls(**data)`` with nested dataclasses built recursively.

    Unknown keys raise, and so does a value that is not of its field's annotated type (a bool
    must be ``true``/``false``, an int a whole number, a float a finite number, a ``Literal``
    one of its choices, a free-form value nested at most ``MAX_NESTING`` deep); range checks
    are the dataclasses' own (``__post_init__``). Every error is a ``ConfigError`` naming
    ``source`` and the dotted key.
    """
    _check_keys(cls, data, source, prefix)
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        nested = _dataclass_type(hints[name])
        if nested is not None and isinstance(value, Mapping):
            value = config_from_dict(nested, value, source, prefix=f"{prefix}{name}.")
        elif nested is None or not isinstance(value, nested):
            value = _field_value(hints[name], value, source, f"{prefix}{name}")
        values[name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError, ArithmeticError) as error:
        section = f"{prefix.rstrip('.')}: " if prefix else ""
        raise ConfigError(f"{source}: {section}{one_line(error)}") from None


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


def one_line(error: BaseException) -> str:
    """Return an exception's message on one line: a YAML error as ``line L, column C: problem``
    (without the source excerpt), any other with its whitespace runs collapsed."""
    if isinstance(error, yaml.MarkedYAMLError) and error.problem_mark is not None:
        mark = error.problem_mark
        problem = " ".join(str(error.problem or error.context or "syntax error").split())
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return " ".join(str(error).split())


def _read_file(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: config file not found.")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: not a valid YAML/JSON config ({one_line(error)}).") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a config.") from None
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


MAX_GUIDANCE = 100.0
"""The largest classifier-free guidance scale accepted: far past any useful one, and below the
scales at which the guided prediction overflows."""

MAX_TIMING_TEMPERATURE = 100.0
"""The largest timing-head temperature accepted: far past the point where the draw is uniform."""


def check_guidance(value: float, name: str = "guidance") -> None:
    """Raise ``ValueError`` unless a classifier-free guidance scale is a number in
    (0, ``MAX_GUIDANCE``] (NaN and infinity are not)."""
    if not 0 < value <= MAX_GUIDANCE:
        raise ValueError(
            f"{name} must be a number above 0 and at most {MAX_GUIDANCE:g} (1: no guidance), "
            f"got {value}."
        )


def check_timing_temperature(value: float, name: str = "timing_temperature") -> None:
    """Raise ``ValueError`` unless a timing-head temperature is a number in
    [0, ``MAX_TIMING_TEMPERATURE``] (0: each hand's most likely bin; NaN and infinity are not)."""
    if not 0.0 <= value <= MAX_TIMING_TEMPERATURE:
        raise ValueError(
            f"{name} must be a number in [0, {MAX_TIMING_TEMPERATURE:g}] (0: each hand's most "
            f"likely timing, 1: drawn from the timing head), got {value}."
        )


HAND_NAMES = ("left", "right")
"""The hands in the order of every ``(left, right)`` pair."""


def check_when(
    when: Mapping[str, float | None] | Sequence[float | None] | None, name: str = "when"
) -> tuple[float | None, float | None] | None:
    """Return ``when`` as ``(left, right)``: each hand's activity time as a fraction of the clip
    in [0, 1], or None for a hand whose timing the model chooses; None for both.

    ``when`` is ``{"left": 0.2}`` (hands left out are the model's), a pair, or None. Raise
    ``ValueError`` naming ``name`` for anything else.
    """
    if when is None:
        return None
    if isinstance(when, Mapping):
        unknown = sorted(set(when) - set(HAND_NAMES))
        if unknown:
            raise ValueError(
                f"{name} names hands left and right, got {', '.join(map(repr, unknown))}."
            )
        pair = tuple(when.get(hand) for hand in HAND_NAMES)
    elif isinstance(when, Sequence) and not isinstance(when, str) and len(when) == 2:
        pair = tuple(when)
    else:
        raise ValueError(
            f"{name} must be a mapping such as {{'right': 0.3}} or a (left, right) pair, got "
            f"{when!r}."
        )
    for hand, value in zip(HAND_NAMES, pair, strict=True):
        if value is not None and not (
            isinstance(value, int | float) and not isinstance(value, bool) and 0.0 <= value <= 1.0
        ):
            raise ValueError(
                f"{name} of the {hand} hand must be a fraction of the clip in [0, 1] (0: its "
                f"start, 1: its end), got {value!r}."
            )
    return None if pair == (None, None) else (pair[0], pair[1])


def check_positive(**values: float | None) -> None:
    """Raise ``ValueError`` naming the first of ``values`` (by keyword) that is not above zero
    (None passes: an optional value left unset)."""
    for name, value in values.items():
        if value is not None and not value > 0:
            raise ValueError(f"{name} must be above 0, got {value}.")


PRECISIONS = ("float32", "bfloat16")
"""The denoisers' arithmetic at sampling: float32, or bfloat16 autocast."""


def check_precision(value: str) -> None:
    """Raise ``ValueError`` unless ``value`` is one of ``PRECISIONS``."""
    if value not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {value!r}.")
