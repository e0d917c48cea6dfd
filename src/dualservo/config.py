"""Typed, validated settings built from TOML.

Settings are frozen dataclasses with defaults. :func:`build` turns a parsed
TOML table into such a dataclass, checking every value against the field's
type, and turns any problem into one :class:`SettingsError` line that names
the file and the dotted field, e.g.::

    wok.toml: sim.physics_rate_hz: expected a number, got 'fast'

Supported field types: ``bool``, ``int``, ``float``, ``str``, ``Literal``,
``X | None``, ``tuple[X, ...]``, fixed tuples, ``dict[str, X]`` and nested
dataclasses. A ``__post_init__`` that raises ``ValueError`` is reported the
same way, under the name of the table it validates, or under one field of it
if it raises :class:`InvalidFieldError`.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin

from dualservo.errors import SettingsError

T = TypeVar("T")


def load_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file is a :class:`SettingsError`."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise SettingsError(f"{path}: no such settings file") from None
    except tomllib.TOMLDecodeError as e:
        raise SettingsError(f"{path}: not valid TOML: {e}") from None


def build(cls: type[T], data: Any, source: str = "settings", where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; errors name ``source`` and the field."""
    try:
        return _build_dataclass(cls, data, where)
    except _FieldError as e:
        raise SettingsError(f"{source}: {e.where or '(top level)'}: {e.message}") from None


def merge(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge ``overrides`` into a copy of ``base``; dotted keys address nested tables."""
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in base.items()}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if rest:
            sub = out.get(head, {})
            if not isinstance(sub, Mapping):
                sub = {}
            out[head] = merge(sub, {rest: value})
        elif isinstance(value, Mapping) and isinstance(out.get(head), Mapping):
            out[head] = merge(out[head], value)
        else:
            out[head] = value
    return out


class InvalidFieldError(ValueError):
    """Raised by a ``__post_init__`` to blame one field (a dotted path below the table)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message


class _FieldError(Exception):
    def __init__(self, where: str, message: str) -> None:
        super().__init__(message)
        self.where = where
        self.message = message


def _join(where: str, name: str | int) -> str:
    if isinstance(name, int):
        return f"{where}[{name}]"
    return f"{where}.{name}" if where else name


def _build_dataclass(cls: type[T], data: Any, where: str) -> T:
    if not isinstance(data, Mapping):
        raise _FieldError(where, f"expected a table, got {_show(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        valid = ", ".join(sorted(fields))
        raise _FieldError(_join(where, unknown[0]), f"unknown field; valid fields: {valid}")
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, field in fields.items():
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], _join(where, name))
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise _FieldError(_join(where, name), "missing required field")
    try:
        return cls(**kwargs)
    except InvalidFieldError as e:
        raise _FieldError(_join(where, e.field), e.message) from None
    except (ValueError, TypeError) as e:
        raise _FieldError(where, str(e)) from None


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _build_dataclass(tp, value, where)
    if origin is Literal:
        return _convert_literal(tp, value, where)
    if origin in (Union, types.UnionType):
        return _convert_union(tp, value, where)
    if origin is tuple:
        return _convert_tuple(tp, value, where)
    if origin is dict:
        return _convert_dict(tp, value, where)
    return _convert_scalar(tp, value, where)


def _convert_literal(tp: Any, value: Any, where: str) -> Any:
    choices = get_args(tp)
    if value not in choices:
        listed = ", ".join(repr(c) for c in choices)
        raise _FieldError(where, f"expected one of {listed}, got {_show(value)}")
    return value


def _convert_union(tp: Any, value: Any, where: str) -> Any:
    """The first option that accepts ``value``; else the first option's complaint."""
    options = [a for a in get_args(tp) if a is not type(None)]
    if value is None and len(options) < len(get_args(tp)):
        return None
    errors = []
    for option in options:
        try:
            return _convert(option, value, where)
        except _FieldError as e:
            errors.append(e.message)
    raise _FieldError(where, errors[0])


def _convert_tuple(tp: Any, value: Any, where: str) -> tuple[Any, ...]:
    args = get_args(tp)
    if not isinstance(value, list | tuple):
        raise _FieldError(where, f"expected a list, got {_show(value)}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_convert(args[0], v, _join(where, i)) for i, v in enumerate(value))
    if len(value) != len(args):
        raise _FieldError(where, f"expected a list of {len(args)} values, got {len(value)}")
    return tuple(_convert(a, v, _join(where, i)) for i, (a, v) in enumerate(zip(args, value, strict=True)))


def _convert_dict(tp: Any, value: Any, where: str) -> dict[str, Any]:
    key_tp, val_tp = get_args(tp)
    if not isinstance(value, Mapping):
        raise _FieldError(where, f"expected a table, got {_show(value)}")
    return {str(k): _convert(val_tp, v, _join(where, str(k))) for k, v in value.items()}


def _convert_scalar(tp: Any, value: Any, where: str) -> Any:
    """``bool``, ``int``, ``float``, ``str`` or ``Any``; any other type is unsupported."""
    if tp is bool:
        if not isinstance(value, bool):
            raise _FieldError(where, f"expected true or false, got {_show(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _FieldError(where, f"expected an integer, got {_show(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _FieldError(where, f"expected a number, got {_show(value)}")
        if not math.isfinite(value):  # TOML's nan and inf: no setting means "none" or "off" by them
            raise _FieldError(where, f"expected a finite number, got {value}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise _FieldError(where, f"expected a string, got {_show(value)}")
        return value
    if tp is Any:
        return value
    raise TypeError(f"config.build does not support field type {tp!r} at {where}")


def dumps(obj: Any, header: str = "") -> str:
    """TOML text of a settings dataclass, readable back by :func:`build` (fields of ``init=False`` left out).

    Scalars and lists first, then one ``[table]`` per nested dataclass or mapping; a dataclass
    inside a table becomes an inline table.
    """
    lines = [f"# {line}" for line in header.splitlines()]
    tables = []
    for name, value in _fields(obj):
        if dataclasses.is_dataclass(value) or isinstance(value, dict):
            if value:  # an empty mapping is left out (it reads back as its default)
                tables.append((name, value))
        else:
            lines.append(f"{name} = {_toml(value)}")
    for name, table in tables:
        lines += _table(name, table)
    return "\n".join(lines) + "\n"


def _table(name: str, table: Any) -> list[str]:
    """``[name]`` and its entries; a mapping inside it becomes a table of its own, ``[name.key]`` (if not empty)."""
    items = list(table.items() if isinstance(table, dict) else _fields(table))
    lines = ["", f"[{name}]"] + [f"{_key(k)} = {_toml(v)}" for k, v in items if not isinstance(v, dict)]
    return lines + [line for k, v in items if isinstance(v, dict) and v for line in _table(f"{name}.{_key(k)}", v)]


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml(key)  # a bare key, or a quoted one


def _fields(obj: Any) -> list[tuple[str, Any]]:
    """The fields to write: TOML has no null, so a field that is None is left out (it reads back as its
    default, which must then be None)."""
    return [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)
            if f.init and getattr(obj, f.name) is not None]


def _toml(value: Any) -> str:
    if dataclasses.is_dataclass(value):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in _fields(value)) + " }"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
