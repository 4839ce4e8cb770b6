"""Typed, validated configuration sections.

Every configurable part of ballbotnav declares its settings as a frozen
dataclass whose fields are made with :func:`setting`, which records the unit,
the allowed range and a one-line description. :func:`parse_section` turns a
mapping read from YAML into such a dataclass, rejecting unknown keys, wrong
types and out-of-range values with the file, the dotted key path and the bad
value in one line. :func:`to_plain` goes the other way, for recording the
resolved configuration in an artifact.

This module knows nothing about the sections themselves; the algorithm packages
define them next to the code that uses them.
"""

from __future__ import annotations

import dataclasses
import math
import stat
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

import yaml

from ballbotnav.errors import ConfigError
from ballbotnav.safe_yaml import MAX_YAML_BYTES, YamlProblem, load_yaml, short_repr

T = TypeVar("T")

_META_KEY = "ballbotnav"

from ballbotnav.bounds import (  # noqa: F401  (re-exported: the settings and other modules name them)
    MAX_BAUD_RATE,
    MAX_BISECTION_STEPS,
    MAX_COVERAGE_SAMPLES,
    MAX_DISTANCE_PARAMETER_M,
    MAX_DURATION_S,
    MAX_HISTORY,
    MAX_LIST_ITEMS,
    MAX_LOOPS,
    MAX_MESH_INTERVALS,
    MAX_RATE_HZ,
    MAX_SAMPLES,
    MAX_SAMPLES_PER_INTERVAL,
    MAX_SOLVER_ITERATIONS,
    MAX_WORKERS,
)


@dataclasses.dataclass(frozen=True)
class SettingInfo:
    """What :func:`setting` records about one field."""

    unit: str | None = None
    doc: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    min_items: int | None = None
    max_items: int | None = None

    def bounds(self) -> str:
        """The allowed range as text for the documentation, e.g. ``> 0, <= 100000``."""
        parts = [f"{sign} {_bound_text(limit)}" for sign, limit in
                 ((">=", self.ge), (">", self.gt), ("<=", self.le), ("<", self.lt)) if limit is not None]
        if self.min_items is not None:
            parts.append(f">= {self.min_items} items")
        if self.max_items is not None:
            parts.append(f"<= {self.max_items} items")
        return ", ".join(parts)


def _bound_text(limit: float) -> str:
    return str(int(limit)) if float(limit).is_integer() and abs(limit) < _PLAIN_INTEGER_LIMIT else f"{limit:g}"


_PLAIN_INTEGER_LIMIT = 1e15


def setting(
    default: Any,
    *,
    unit: str | None = None,
    doc: str = "",
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    min_items: int | None = None,
    max_items: int | None = None,
) -> Any:
    """Declare one configuration field with its unit and allowed range.

    Parameters
    ----------
    default
        The built-in default. A dataclass instance is copied per instance.
    unit
        SI unit of the value (``"m"``, ``"rad/s"``, ...), or None if unitless.
    doc
        One line saying what the value means.
    ge, gt, le, lt
        Inclusive / exclusive bounds, applied to a number or to every element
        of a tuple of numbers.
    min_items, max_items
        Least and most number of elements of a tuple-valued setting.

    Returns
    -------
    dataclasses.Field
        A field to assign in a frozen dataclass body.
    """
    info = SettingInfo(unit=unit, doc=doc, ge=ge, gt=gt, le=le, lt=lt, min_items=min_items, max_items=max_items)
    metadata = {_META_KEY: info}
    if dataclasses.is_dataclass(default) and not isinstance(default, type):
        return dataclasses.field(default_factory=lambda: default, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def setting_info(field: dataclasses.Field) -> SettingInfo:
    """Return the :class:`SettingInfo` of a field (an empty one if it has none)."""
    return field.metadata.get(_META_KEY, SettingInfo())


def _describe(value: Any) -> str:
    return short_repr(value)


def _fail(source: str, path: str, value: Any, problem: str) -> ConfigError:
    return ConfigError(f"{source}: {path} = {_describe(value)}: {problem}")


def _coerce(hint: Any, value: Any, *, source: str, path: str) -> Any:
    """Convert ``value`` to the type ``hint`` or raise a one-line ConfigError."""
    origin = get_origin(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        options = get_args(hint)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(option, value, source=source, path=path)
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0]
    if origin is Literal:
        choices = get_args(hint)
        if value not in choices:
            raise _fail(source, path, value, f"must be one of {', '.join(map(repr, choices))}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise _fail(source, path, value, "must be true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(source, path, value, "must be an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(source, path, value, "must be a number")
        number = float(value)
        if not math.isfinite(number):
            raise _fail(source, path, value, "must be finite")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise _fail(source, path, value, "must be a string")
        return value
    if origin is tuple:
        args = get_args(hint)
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise _fail(source, path, value, "must be a list")
        if len(args) == 2 and args[1] is Ellipsis:
            item_hints = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                raise _fail(source, path, value, f"must be a list of exactly {len(args)} items")
            item_hints = list(args)
        return tuple(
            _coerce(h, v, source=source, path=f"{path}[{i}]")
            for i, (h, v) in enumerate(zip(item_hints, value, strict=True))
        )
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return parse_section(hint, value, source=source, path=path)
    raise TypeError(f"unsupported setting type {hint!r} at {path}")  # programming error


def _check_range(info: SettingInfo, value: Any, *, source: str, path: str, raw: Any) -> None:
    items = value if isinstance(value, tuple) else (value,)
    if info.min_items is not None and isinstance(value, tuple) and len(value) < info.min_items:
        raise _fail(source, path, raw, f"must have at least {info.min_items} items")
    if info.max_items is not None and isinstance(value, tuple) and len(value) > info.max_items:
        raise _fail(source, path, raw, f"must have at most {info.max_items} items")
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            continue
        if info.ge is not None and not item >= info.ge:
            raise _fail(source, path, raw, f"must be >= {info.ge:g}")
        if info.gt is not None and not item > info.gt:
            raise _fail(source, path, raw, f"must be > {info.gt:g}")
        if info.le is not None and not item <= info.le:
            raise _fail(source, path, raw, f"must be <= {info.le:g}")
        if info.lt is not None and not item < info.lt:
            raise _fail(source, path, raw, f"must be < {info.lt:g}")


def _check_length(info: SettingInfo, raw: Any, *, source: str, path: str) -> None:
    """Refuse an over-long list before its items are converted (which could take very long)."""
    if info.max_items is not None and isinstance(raw, (list, tuple)) and len(raw) > info.max_items:
        raise _fail(source, path, raw, f"must have at most {info.max_items} items")


def parse_section(cls: type[T], data: Any, *, source: str, path: str = "") -> T:
    """Build the frozen dataclass ``cls`` from a mapping, validating everything.

    Parameters
    ----------
    cls
        A dataclass whose fields were declared with :func:`setting`.
    data
        The mapping read from YAML (None means "all defaults").
    source
        Where the data came from (a file name), used in error messages.
    path
        Dotted key path of ``data`` inside the file, used in error messages.

    Returns
    -------
    cls
        The validated instance; absent keys take their built-in defaults.

    Raises
    ------
    ConfigError
        On an unknown key, a wrong type, an out-of-range value, or a failed
        cross-field check in the class's ``__post_init__``.
    """
    where = path or "<top level>"
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise _fail(source, where, data, "must be a mapping of keys to values")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(f"{source}: unknown key {short_repr(_join(path, str(key)))} (known keys here: {known})")
    hints = get_type_hints(cls)
    values: dict[str, Any] = {}
    for name, field in fields.items():
        if name not in data:
            continue
        key_path = _join(path, name)
        _check_length(setting_info(field), data[name], source=source, path=key_path)
        value = _coerce(hints[name], data[name], source=source, path=key_path)
        _check_range(setting_info(field), value, source=source, path=key_path, raw=data[name])
        values[name] = value
    try:
        return cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {where}: {exc}") from None


def override(obj: T, dotted: str, value: Any, *, source: str) -> T:
    """Return a copy of ``obj`` with the setting at ``dotted`` replaced, validated.

    Used for command-line flags, which take precedence over YAML values.
    """
    return _override(obj, dotted.split("."), value, source=source, dotted=dotted)


def _override(obj: Any, keys: list[str], value: Any, *, source: str, dotted: str) -> Any:
    head, rest = keys[0], keys[1:]
    fields = {f.name: f for f in dataclasses.fields(obj)}
    if head not in fields:
        raise ConfigError(f"{source}: unknown key {dotted!r}")
    if rest:
        inner = _override(getattr(obj, head), rest, value, source=source, dotted=dotted)
        return dataclasses.replace(obj, **{head: inner})
    hint = get_type_hints(type(obj))[head]
    coerced = _coerce(hint, value, source=source, path=dotted)
    _check_range(setting_info(fields[head]), coerced, source=source, path=dotted, raw=value)
    try:
        return dataclasses.replace(obj, **{head: coerced})
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {dotted}: {exc}") from None


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def to_plain(obj: Any) -> Any:
    """Convert a config dataclass to plain YAML-able Python (dicts, lists, scalars)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [to_plain(v) for v in obj]
    return obj


class _ConfigDumper(yaml.SafeDumper):
    """Block-style mappings, flow-style lists of scalars (``steps: [1, 0]``)."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    scalar_only = all(not isinstance(item, (dict, list)) for item in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=scalar_only)


_ConfigDumper.add_representer(list, _represent_list)


def dump_yaml(obj: Any) -> str:
    """Render a config dataclass (or plain data) as YAML text, keys in declaration order."""
    return yaml.dump(to_plain(obj), Dumper=_ConfigDumper, sort_keys=False, default_flow_style=False, width=100)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping (see :func:`ballbotnav.safe_yaml.load_yaml`).

    Raises
    ------
    ConfigError
        If the file is missing, not a regular file, too large, unreadable, not
        valid YAML or not a mapping.
    """
    path = Path(path)
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{path}: not a regular file (a folder, device or pipe)")
        if info.st_size > MAX_YAML_BYTES:
            raise ConfigError(f"{path}: {info.st_size} bytes, more than the {MAX_YAML_BYTES} a YAML file may have")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or " ".join(str(exc).split())[:200]
        raise ConfigError(f"{path}: cannot read: {reason}") from None
    try:
        data = load_yaml(text)
    except YamlProblem as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of sections, got {type(data).__name__}")
    return data


def describe_fields(cls: type) -> list[tuple[str, str, str | None, Any, str, str]]:
    """List (key path, type, unit, default, doc, allowed range) for every setting of ``cls``, recursively."""
    rows: list[tuple[str, str, str | None, Any, str, str]] = []
    hints = get_type_hints(cls)

    def walk(klass: type, prefix: str, instance: Any) -> None:
        # defaults come from the enclosing default instance: a section may set its sub-section's defaults
        klass_hints = get_type_hints(klass)
        for f in dataclasses.fields(klass):
            hint = klass_hints[f.name]
            key = _join(prefix, f.name)
            default = getattr(instance, f.name)
            if isinstance(hint, type) and dataclasses.is_dataclass(hint):
                walk(hint, key, default)
                continue
            info = setting_info(f)
            rows.append((key, _type_name(hint), info.unit, to_plain(default), info.doc, info.bounds()))

    del hints
    walk(cls, "", cls())
    return rows


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")
