"""Dotted keys into nested dataclasses: list them, read them, replace them,
and parse command-line text to a field's declared type.

A key such as ``triad.preset`` or ``ad.sample_rate_hz`` walks the fields of
a dataclass instance (``Scenario``) down to a leaf field. Nothing here knows
the scenario's field names: keys are found from the dataclasses themselves,
so the study follows the scenario as it changes.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing

import yaml


class ScenarioKeyError(ValueError):
    """A key is unknown, names a group instead of a value, or its value does
    not parse to the field's type."""


def _hints(cls) -> dict:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # unresolvable annotation: fall back to the raw ones
        return {f.name: f.type for f in dataclasses.fields(cls)}


def leaf_keys(obj, prefix: str = "") -> list[str]:
    """Every dotted key of a leaf (non-dataclass) field of the dataclass
    instance ``obj``, depth first in field order."""
    keys = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            keys += leaf_keys(value, key + ".")
        else:
            keys.append(key)
    return keys


def field_type(obj, key: str):
    """The declared type of leaf ``key`` in the dataclass instance ``obj``.

    Raises ``ScenarioKeyError`` naming the unknown part and the keys there.
    """
    parts = key.split(".")
    node = obj
    for i, name in enumerate(parts):
        names = [f.name for f in dataclasses.fields(node)]
        where = ".".join(parts[:i]) or "the scenario"
        if name not in names:
            raise ScenarioKeyError(
                f"unknown key {key!r}: {where} has no field {name!r} (fields: {', '.join(names)})"
            )
        value = getattr(node, name)
        if i == len(parts) - 1:
            if dataclasses.is_dataclass(value):
                raise ScenarioKeyError(
                    f"key {key!r} is a group, not a value; use one of "
                    f"{', '.join(leaf_keys(value, key + '.'))}"
                )
            return _hints(type(node))[name]
        if not dataclasses.is_dataclass(value):
            raise ScenarioKeyError(
                f"unknown key {key!r}: {'.'.join(parts[: i + 1])} is not a group"
            )
        node = value
    raise ScenarioKeyError(f"empty key {key!r}")


def get_key(obj, key: str):
    """The value of leaf ``key`` in ``obj``."""
    field_type(obj, key)
    for name in key.split("."):
        obj = getattr(obj, name)
    return obj


def with_key(obj, key: str, value):
    """A copy of the dataclass instance ``obj`` with leaf ``key`` set to
    ``value`` (the groups on the way are copied, ``obj`` is untouched)."""
    field_type(obj, key)
    name, _, rest = key.partition(".")
    if not rest:
        return dataclasses.replace(obj, **{name: value})
    return dataclasses.replace(obj, **{name: with_key(getattr(obj, name), rest, value)})


def parse_value(obj, key: str, text: str):
    """``text`` parsed to the declared type of leaf ``key`` of ``obj``.

    Scalars: int, float, bool, str, Enum and Literal fields; lists and
    tuples as YAML flow sequences (``[1, 2]``; a single scalar is a list of
    one); ``X | None`` also takes ``null``. Raises ``ScenarioKeyError`` with the key
    and the text when it does not parse.
    """
    return _parse(field_type(obj, key), text.strip(), key)


def _parse(tp, text: str, key: str):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)

    def bad(what):
        return ScenarioKeyError(f"{key}={text!r}: {what}")

    if origin in (typing.Union, types.UnionType):
        if type(None) in args and text.lower() in ("null", "none", "~", ""):
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _parse(arg, text, key)
            except ScenarioKeyError as exc:
                errors.append(str(exc))
        raise bad(f"not any of {', '.join(str(a) for a in args)}")
    if origin is typing.Literal:
        for choice in args:
            if str(choice) == text:
                return choice
        raise bad(f"must be one of {', '.join(str(a) for a in args)}")
    if origin in (list, tuple):
        try:
            items = yaml.safe_load(text) if text else []
        except yaml.YAMLError:
            raise bad("not a YAML sequence like [1, 2]") from None
        if not isinstance(items, list):
            items = [items]
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(items) != len(args):
                raise bad(f"needs {len(args)} items, got {len(items)}")
            return tuple(_parse(a, str(v), key) for a, v in zip(args, items))
        element = args[0] if args else str
        values = [_parse(element, _scalar_text(v), key) for v in items]
        return tuple(values) if origin is tuple else values
    if tp is bool:
        lowered = text.lower()
        if lowered in ("true", "yes", "on", "1"):
            return True
        if lowered in ("false", "no", "off", "0"):
            return False
        raise bad("not a boolean (true or false)")
    if tp is int:
        try:
            return int(text)
        except ValueError:
            raise bad("not an integer") from None
    if tp is float:
        try:
            return float(text)
        except ValueError:
            raise bad("not a number") from None
    if tp is str:
        return text
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        for member in tp:
            if text in (member.name, str(member.value)):
                return member
        raise bad(f"must be one of {', '.join(m.name for m in tp)}")
    raise bad(f"fields of type {tp} cannot be set from the command line")


def _scalar_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def seed_keys(obj) -> list[str]:
    """Leaf keys of ``obj`` that are random seeds: int fields whose name ends
    in ``seed``."""
    return [
        k for k in leaf_keys(obj) if k.split(".")[-1].endswith("seed") and field_type(obj, k) is int
    ]


def split_values(text: str) -> list[str]:
    """``'a,b,[1,2]'`` -> ``['a', 'b', '[1,2]']``: commas inside brackets do
    not split."""
    values, depth, current = [], 0, ""
    for ch in text:
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        if ch == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += ch
    values.append(current.strip())
    return values
