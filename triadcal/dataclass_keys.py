"""Dotted keys into nested dataclasses: list them, read them, replace them,
and parse command-line text to a field's declared type.

A key such as ``triad.preset`` or ``static.step_deg`` walks the fields of a
dataclass instance (``Scenario``) down to a leaf field; lists of dataclasses
are entered by index, as in ``ad.channels[0].cutoff_hz``. Nothing here knows
the scenario's field names: keys are found from the dataclasses themselves,
so the study follows the scenario as it changes.
"""

from __future__ import annotations

import dataclasses
import enum
import re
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


_TOKEN = re.compile(r"\.?([A-Za-z_]\w*)|\[(\d+)\]")


def _tokens(key: str) -> list:
    """``'ad.channels[0].cutoff_hz'`` -> ``['ad', 'channels', 0, 'cutoff_hz']``."""
    tokens, pos = [], 0
    while pos < len(key):
        m = _TOKEN.match(key, pos)
        if not m or (pos == 0 and key.startswith(".")):
            raise ScenarioKeyError(f"malformed key {key!r} at character {pos + 1}")
        tokens.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if not tokens:
        raise ScenarioKeyError("empty key")
    return tokens


def _is_group(value) -> bool:
    """A dataclass instance, or a non-empty list of them."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return True
    return (
        isinstance(value, (list, tuple))
        and len(value) > 0
        and all(dataclasses.is_dataclass(v) for v in value)
    )


def leaf_keys(obj, prefix: str = "") -> list[str]:
    """Every dotted key of a leaf field of the dataclass instance ``obj``,
    depth first in field order; lists of dataclasses are entered by index
    (``ad.channels[0].cutoff_hz``)."""
    keys = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            keys += leaf_keys(value, key + ".")
        elif _is_group(value):
            for i, item in enumerate(value):
                keys += leaf_keys(item, f"{key}[{i}].")
        else:
            keys.append(key)
    return keys


def _walk(obj, key: str):
    """(value, declared type) of leaf ``key``; ``ScenarioKeyError`` naming
    the unknown part and what is there."""
    tokens = _tokens(key)
    node, tp, where = obj, type(obj), "the scenario"
    for tok in tokens:
        if isinstance(tok, str):
            if not dataclasses.is_dataclass(node):
                raise ScenarioKeyError(f"unknown key {key!r}: {where} is not a group")
            names = [f.name for f in dataclasses.fields(node)]
            if tok not in names:
                raise ScenarioKeyError(
                    f"unknown key {key!r}: {where} has no field {tok!r} "
                    f"(fields: {', '.join(names)})"
                )
            tp = _hints(type(node))[tok]
            node = getattr(node, tok)
            where = tok if where == "the scenario" else f"{where}.{tok}"
        else:
            if not isinstance(node, (list, tuple)):
                raise ScenarioKeyError(f"unknown key {key!r}: {where} is not a list")
            if tok >= len(node):
                raise ScenarioKeyError(
                    f"unknown key {key!r}: {where} has {len(node)} items (0..{len(node) - 1})"
                )
            args = typing.get_args(tp)
            tp = args[0] if args else type(node[tok])
            node = node[tok]
            where = f"{where}[{tok}]"
    if _is_group(node):
        inner = node if dataclasses.is_dataclass(node) else node[0]
        sub = f"{key}." if dataclasses.is_dataclass(node) else f"{key}[0]."
        raise ScenarioKeyError(
            f"key {key!r} is a group, not a value; use one of {', '.join(leaf_keys(inner, sub))}"
        )
    return node, tp


def field_type(obj, key: str):
    """The declared type of leaf ``key`` in the dataclass instance ``obj``.

    Raises ``ScenarioKeyError`` naming the unknown part and the keys there.
    """
    return _walk(obj, key)[1]


def get_key(obj, key: str):
    """The value of leaf ``key`` in ``obj``."""
    return _walk(obj, key)[0]


def with_key(obj, key: str, value):
    """A copy of the dataclass instance ``obj`` with leaf ``key`` set to
    ``value`` (the groups and lists on the way are copied, ``obj`` is
    untouched)."""
    _walk(obj, key)
    return _replace(obj, _tokens(key), value)


def _replace(node, tokens, value):
    if not tokens:
        return value
    tok, rest = tokens[0], tokens[1:]
    if isinstance(tok, str):
        return dataclasses.replace(node, **{tok: _replace(getattr(node, tok), rest, value)})
    items = list(node)
    items[tok] = _replace(items[tok], rest, value)
    return type(node)(items) if isinstance(node, tuple) else items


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
        optional = type(None) in args
        if optional and text.lower() in ("null", "none", "~", ""):
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _parse(arg, text, key)
            except ScenarioKeyError as exc:
                errors.append(str(exc).removeprefix(f"{key}={text!r}: "))
        raise bad(", ".join(errors) + (" (nor null)" if optional else ""))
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
        k
        for k in leaf_keys(obj)
        if re.split(r"[.\[]", k)[-1].endswith("seed") and field_type(obj, k) is int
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
