"""Typed dataclass configurations overridden with plain dicts.

Every configurable part of crowdnav-geo is a dataclass whose fields state their units. Users pass
plain (possibly nested) dicts; :func:`apply_overrides` checks every key against the dataclass and
raises :class:`~crowdnav_geo.errors.ConfigError` naming an unknown key and the valid ones.

Example:
    >>> from dataclasses import dataclass
    >>> @dataclass
    ... class Robot:
    ...     radius: float = 0.3  # [m]
    >>> apply_overrides(Robot(), {"radius": 0.25}).radius
    0.25
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from crowdnav_geo.errors import ConfigError

T = TypeVar("T")


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _suggest(key: str, valid: list[str]) -> str:
    close = difflib.get_close_matches(key, valid, n=1)
    return f" Did you mean {close[0]!r}?" if close else ""


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    """Check ``value`` against a field annotation, converting int -> float and lists -> tuples."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(annotation)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(value, option, where)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(f"{where}: {value!r} does not match {annotation}")
    if origin is typing.Literal:
        allowed = typing.get_args(annotation)
        if value not in allowed:
            raise ConfigError(f"{where}: {value!r} is not one of {list(allowed)}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a sequence, got {type(value).__name__}")
        args = typing.get_args(annotation)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
            pairs = enumerate(zip(value, args, strict=True))
            items = [_coerce(v, a, f"{where}[{i}]") for i, (v, a) in pairs]
        else:
            item_type = args[0] if args else Any
            items = [_coerce(v, item_type, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if annotation is Any or annotation is object:
        return value
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        if isinstance(value, Mapping):
            return apply_overrides(annotation(), value, where=where)
        raise ConfigError(f"{where}: expected a dict for {annotation.__name__}")
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if isinstance(annotation, type) and not isinstance(value, annotation):
        raise ConfigError(f"{where}: expected {annotation.__name__}, got {value!r}")
    return value


def apply_overrides(base: T, overrides: Mapping[str, Any] | None, *, where: str = "config") -> T:
    """Return a copy of dataclass ``base`` with ``overrides`` applied, recursing into sub-configs.

    Args:
        base: A dataclass instance holding the defaults.
        overrides: Plain dict of field name -> value; nested dataclass fields take nested dicts.
        where: Dotted name used in error messages.

    Returns:
        A new instance of ``type(base)``; ``base`` is not modified. Its ``__post_init__`` runs, so
        value checks defined there apply to the result.

    Raises:
        ConfigError: An unknown key (the message names it and lists the valid keys) or a value of
            the wrong type.
    """
    if not dataclasses.is_dataclass(base) or isinstance(base, type):
        raise TypeError("apply_overrides expects a dataclass instance")
    if overrides is None:
        return dataclasses.replace(base)
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{where}: expected a dict of overrides, got {type(overrides).__name__}")
    hints = _field_types(type(base))
    valid = [f.name for f in dataclasses.fields(base) if f.init]
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in valid:
            raise ConfigError(
                f"{where}: unknown key {key!r}.{_suggest(str(key), valid)} "
                f"Valid keys: {', '.join(sorted(valid))}"
            )
        current = getattr(base, key)
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            changes[key] = apply_overrides(current, value, where=f"{where}.{key}")
        else:
            changes[key] = _coerce(value, hints[key], f"{where}.{key}")
    try:
        return dataclasses.replace(base, **changes)
    except (ValueError, TypeError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"{where}: {error}") from error


def check_number(
    where: str,
    value: float,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    unit: str = "",
) -> None:
    """Raise unless ``value`` is a finite number within the given bounds.

    The one check behind every config dataclass's ``__post_init__``: NaN and inf are always
    rejected, so a bound can never be passed by a NaN (every comparison with NaN is false).

    Args:
        where: The key as the user writes it, e.g. ``"reward.discomfort_distance"``.
        value: The value to check.
        gt: Exclusive lower bound.
        ge: Inclusive lower bound.
        le: Inclusive upper bound.
        unit: Unit for the message (``"m"``, ``"s"``).

    Raises:
        ConfigError: Naming ``where``, the bound and the value.
    """
    suffix = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    if gt is not None and not value > gt:
        raise ConfigError(f"{where} must be > {gt}{suffix}, got {value!r}")
    if ge is not None and not value >= ge:
        raise ConfigError(f"{where} must be >= {ge}{suffix}, got {value!r}")
    if le is not None and not value <= le:
        raise ConfigError(f"{where} must be <= {le}{suffix}, got {value!r}")


def check_finite_fields(config: Any, prefix: str = "") -> None:
    """Raise naming the first float field of dataclass ``config`` that is NaN or inf.

    Args:
        config: A dataclass instance (called from its ``__post_init__``).
        prefix: Dotted section name for the message (``"reward"``), or ``""`` at top level.

    Raises:
        ConfigError: ``"<prefix>.<field> must be a finite number, got nan"``.
    """
    for item in dataclasses.fields(config):
        value = getattr(config, item.name)
        if isinstance(value, float) and not math.isfinite(value):
            name = f"{prefix}.{item.name}" if prefix else item.name
            raise ConfigError(f"{name} must be a finite number, got {value!r}")


def config_to_dict(config: Any) -> dict[str, Any]:
    """Return a JSON-ready nested dict of a dataclass config (tuples become lists).

    Equal to ``dataclasses.asdict`` with tuples turned into lists, in one pass: every dict and
    list is new, and the leaves (numbers, strings, None) are immutable, so nothing is shared with
    ``config``.
    """
    return typing.cast(dict[str, Any], _to_plain(config))


def _to_plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {item.name: _to_plain(getattr(value, item.name)) for item in _fields(type(value))}
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_to_plain(v) for v in value]
    return value


@functools.cache
def _fields(kind: type) -> tuple[dataclasses.Field[Any], ...]:
    return dataclasses.fields(kind)
