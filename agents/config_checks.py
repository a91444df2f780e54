"""How a run config's mappings are checked against its typed dataclasses: unknown keys, wrong types
and layered merges, each refused with a :class:`ConfigError` that names where."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from cpg_env.core.checks import is_real_number


class ConfigError(ValueError):
    """A config file or override that does not fit the dataclasses of :mod:`agents.config_schema`."""


def _check(name: str, ok: bool, what: str, value: object) -> None:
    if not ok:
        raise ConfigError(f"{name} {what}, got {value!r}")


def _check_types(config: Any, fields: Sequence[dataclasses.Field], section: str) -> None:
    """Each of ``fields`` of the frozen ``config`` checked against its type hint as a config file's
    value is (:func:`_coerce`), so ``PPOConfig(n_steps="512")`` is refused as the YAML would be."""
    hints = _hints(type(config))
    for f in fields:
        value = _coerce(getattr(config, f.name), hints[f.name], f"{section}.{f.name}")
        object.__setattr__(config, f.name, value)  # an int given for a float becomes that float


def _mapping(value: object, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(value).__name__} {value!r}")
    return dict(value)


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _check_keys(data: Mapping[str, Any], cls: type, where: str) -> None:
    """Raise on any key, at any depth, that is not a field of ``cls`` (or of its nested dataclasses)."""
    data = _mapping(data, where)
    hints = _hints(cls)
    valid = [f.name for f in dataclasses.fields(cls)]
    for key, value in data.items():
        if key not in valid:
            raise ConfigError(f"{where}: unknown key {key!r}; valid keys are {valid}")
        hint = hints[key]
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            _check_keys(value, hint, f"{where}.{key}")


def _build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    data = _mapping(data, where)
    _check_keys(data, cls, where)
    hints = _hints(cls)
    kwargs = {key: _coerce(value, hints[key], f"{where}.{key}") for key, value in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as error:  # the dataclasses' own checks, the env's too: say where
        raise ConfigError(f"{where}: {error}") from error


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """``value`` checked against the type hint ``hint`` (ints are accepted as floats)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping of {list(_hints(hint))}, got {value!r}")
        return _build(hint, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            if type(None) in args:
                return None
            raise ConfigError(f"{where}: expected {_type_name(hint)}, got null")
        others = [a for a in args if a is not type(None)]
        errors = []
        for option in others:
            try:
                return _coerce(value, option, where)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(
            errors[0] if len(errors) == 1 else f"{where}: expected {_type_name(hint)}, got {value!r}"
        )
    if origin is Literal:
        if value not in args:
            raise ConfigError(f"{where}: must be one of {list(args)}, got {value!r}")
        return value
    if origin in (tuple, list):
        if isinstance(value, str) or not isinstance(value, Sequence):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        item = args[0] if args else Any
        items = [_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__} {value!r}")
        key_hint, value_hint = args or (Any, Any)
        return {
            _coerce(k, key_hint, f"{where} key"): _coerce(v, value_hint, f"{where}.{k}")
            for k, v in value.items()
        }
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {type(value).__name__} {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ConfigError(f"{where}: expected an integer, got {type(value).__name__} {value!r}")
        return int(value)
    if hint is float:
        if not is_real_number(value):
            raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {type(value).__name__} {value!r}")
        return value
    raise TypeError(f"{where}: no config coercion for type {hint!r}")  # a bug in the dataclasses


def _merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge mappings left to right; later non-mapping values replace earlier ones."""
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in layer.items():
            if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
                out[key] = _merge(out[key], value)
            elif isinstance(value, Mapping):
                out[key] = _merge(value)
            else:
                out[key] = value
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value
