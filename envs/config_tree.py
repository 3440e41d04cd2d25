"""Typed config trees: nested dataclasses, overridden by dotted keys, read back from JSON.

The one parser of every config of the project: ``NavConfig`` (the env) and ``sacfae.config.Config``
(training) are trees of dataclasses whose fields carry the only defaults. :func:`override`
returns a copy of a tree with values replaced:

    override(NavConfig(), {"camera.width": 64, "forest": {"density": "simple"}})

Keys are dotted paths or nested mappings; a whole section may also be given as an instance of its
class. Values may be strings (from a command line), which are read as JSON when the field is not
a string (``"64"`` -> 64, ``"[0.1, 0.2]"`` -> (0.1, 0.2), ``"true"`` -> True), and are checked
against the field's annotation; lists become tuples where the field is a tuple. An unknown key or
a value of the wrong type raises :class:`ConfigError` naming the key and what is accepted; each
section's own ``__post_init__`` validates its values (its ``ValueError`` comes back as a
:class:`ConfigError` that names the section). :func:`to_dict` and :func:`from_dict` are the JSON
round trip (``from_dict(Type, to_dict(x)) == x``). A section may define ``config_replace(**changes)``
to replace fields its own way (``ForestConfig``: a new style resets the style's fields).
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Mapping
from typing import Any

__all__ = ["ConfigError", "override", "to_dict", "from_dict", "keys"]


class ConfigError(ValueError):
    """A config key or value that is not accepted; the message names the accepted ones."""


def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_section(tp) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def keys(cls, prefix: str = "") -> list[str]:
    """Every dotted leaf key of the tree ``cls`` (a dataclass type)."""
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        tp = hints[f.name]
        if _is_section(tp):
            out += keys(tp, f"{prefix}{f.name}.")
        else:
            out.append(f"{prefix}{f.name}")
    return out


def _describe(tp) -> str:
    if tp is type(None):
        return "null"
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in typing.get_args(tp))
    if origin is tuple:
        return "a list [" + ", ".join(_describe(a) for a in typing.get_args(tp) if a is not Ellipsis) + "]"
    if origin is dict or tp is dict:
        return "a mapping"
    return {bool: "true/false", int: "an integer", float: "a number", str: "a string"}.get(tp, getattr(tp, "__name__", str(tp)))


def _coerce(value: Any, tp, key: str) -> Any:
    """``value`` as an instance of annotation ``tp``, or ConfigError."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(tp)
        # A string from a command line may be meant for a non-string member: try those first.
        ordered = sorted(options, key=lambda a: a is str)
        for option in ordered:
            try:
                return _coerce(value, option, key)
            except ConfigError:
                continue
        raise ConfigError(f"{key}={value!r} is not accepted; expected {_describe(tp)}")
    if isinstance(value, str) and tp is not str and tp is not Any:
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            raise ConfigError(f"{key}={value!r} is not accepted; expected {_describe(tp)}") from None
    if tp is Any:
        return value
    if tp is type(None):
        if value is None:
            return None
    elif tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        if isinstance(value, (list, tuple)):
            if Ellipsis in typing.get_args(tp):
                return tuple(_coerce(v, args[0], key) for v in value)
            if len(value) == len(args):
                return tuple(_coerce(v, a, key) for v, a in zip(value, args))
    elif origin is dict or tp is dict:
        if isinstance(value, Mapping):
            return dict(value)
    raise ConfigError(f"{key}={value!r} is not accepted; expected {_describe(tp)}")


def _merge(into: dict[str, Any], key: str, value: Any) -> None:
    if isinstance(value, Mapping) and isinstance(into.get(key), dict):
        for k, v in _split(value).items():
            _merge(into[key], k, v)
    else:
        into[key] = _split(value) if isinstance(value, Mapping) else value


def _split(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted keys -> nested dicts, merged deeply (``{"a.b": 1, "a": {"c": 2}}`` ->
    ``{"a": {"b": 1, "c": 2}}``); later keys win on the same leaf."""
    nested: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise ConfigError(f"config keys must be non-empty strings, got {key!r}")
        head, _, rest = key.partition(".")
        _merge(nested, head, {rest: value} if rest else value)
    return nested


def override(obj, overrides: Mapping[str, Any], prefix: str = ""):
    """A copy of the dataclass tree ``obj`` with ``overrides`` applied (module docstring)."""
    if not overrides:
        return obj
    cls = type(obj)
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    changes = {}
    for name, value in _split(overrides).items():
        key = f"{prefix}{name}"
        if name not in names:
            raise ConfigError(f"unknown config key {key!r}; accepted keys: {', '.join(keys(cls, prefix))}")
        tp = hints[name]
        if _is_section(tp):
            if isinstance(value, tp):
                changes[name] = value
            elif isinstance(value, Mapping):
                changes[name] = override(getattr(obj, name), value, f"{key}.")
            else:
                raise ConfigError(f"{key} is a section; give its keys ({key}.<name>=...) or a mapping, "
                                  f"got {value!r}")
        else:
            changes[name] = _coerce(value, tp, key)
    replace = getattr(obj, "config_replace", None)  # a section with its own replace semantics
    try:
        return replace(**changes) if replace is not None else dataclasses.replace(obj, **changes)
    except ConfigError:
        raise
    except (ValueError, TypeError) as err:
        where = f" in {prefix.rstrip('.')}" if prefix else ""
        raise ConfigError(f"{err}{where}") from err


def to_dict(obj) -> dict[str, Any]:
    """The tree as plain JSON-able values (tuples as lists)."""
    return json.loads(json.dumps(dataclasses.asdict(obj)))


def from_dict(cls, data: Mapping[str, Any]):
    """Rebuild a tree of type ``cls`` from :func:`to_dict` output (unknown keys rejected)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"a {cls.__name__} is read from a mapping, got {type(data).__name__}")
    return override(cls(), data)
