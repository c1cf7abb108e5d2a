"""YAML reading that keeps line numbers, for error messages that name them.

Shared by the campaign and truth readers. Every function takes the error
class to raise (a ``ValueError`` subclass of the calling format), so that each
format reports its own error type.
"""

from __future__ import annotations

import math
import os

import numpy as np
import yaml


def read_text(path, error):
    """The UTF-8 text of ``path`` with universal newlines (CR LF and CR read
    as LF); a missing or undecodable file raises ``error`` naming the
    file, and the line and byte offset of the first undecodable byte."""
    fname = os.path.basename(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise error(f"{fname}: file not found in {os.path.dirname(path) or '.'}") from None
    except IsADirectoryError:
        raise error(f"{fname}: is a folder, expected a file") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(
            f"{fname}: line {line}: byte {exc.start} (0x{data[exc.start]:02x}) is not UTF-8 text; "
            f"the file must be UTF-8 (or ASCII) text"
        ) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def load_yaml(path, error):
    """(document, composed node) of a YAML file whose top level is a mapping."""
    fname = os.path.basename(path)
    text = read_text(path, error)
    try:
        doc = yaml.safe_load(text)
        node = yaml.compose(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown line"
        raise error(f"{fname}: {where}: not valid YAML ({e})") from None
    if not isinstance(doc, dict):
        raise error(f"{fname}: line 1: expected a YAML mapping at the top level")
    return doc, node


def key_line(node_map, key):
    """1-based line of ``key`` in a composed YAML mapping node, or None."""
    if node_map is None or not isinstance(node_map, yaml.MappingNode):
        return None
    for k, _ in node_map.value:
        if getattr(k, "value", None) == key:
            return k.start_mark.line + 1
    return None


def child_node(node, key):
    """The value node of ``key`` in a composed mapping node, or None."""
    if node is None or not isinstance(node, yaml.MappingNode):
        return None
    for k, v in node.value:
        if getattr(k, "value", None) == key:
            return v
    return None


def item_node(node, k):
    """The ``k``-th item node of a composed sequence node, or None."""
    if isinstance(node, yaml.SequenceNode) and k < len(node.value):
        return node.value[k]
    return None


def require(mapping, key, fname, where, node, error):
    """``mapping[key]``, or ``error`` naming the missing key ``where + key``."""
    if not isinstance(mapping, dict) or key not in mapping:
        line = getattr(getattr(node, "start_mark", None), "line", None)
        at = f"line {line + 1}: " if line is not None else ""
        raise error(f"{fname}: {at}missing required key '{where}{key}'")
    return mapping[key]


def key_error(fname, node, key, msg, error):
    """An ``error`` whose message names the line of ``key`` in ``node``."""
    line = key_line(node, key)
    at = f"line {line}: " if line is not None else ""
    return error(f"{fname}: {at}{msg}")


def int_list(value, n, fname, node, key, dotted, error):
    """A list of ``n`` integers as int64, or ``error``."""
    if not isinstance(value, list) or len(value) != n:
        raise key_error(
            fname,
            node,
            key,
            f"'{dotted}' must be a list of {n} integers (robot.joints = {n})",
            error,
        )
    out = []
    for v in value:
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or float(v) != int(v)
        ):
            raise key_error(fname, node, key, f"'{dotted}' must hold integers, got {v!r}", error)
        out.append(int(v))
    return np.array(out, dtype=np.int64)


def finite_float(value, fname, node, key, dotted, error, positive=False):
    """A finite float (positive if asked), or ``error``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise key_error(
            fname, node, key, f"'{dotted}' must be a finite number, got {value!r}", error
        )
    if positive and value <= 0:
        raise key_error(fname, node, key, f"'{dotted}' must be positive, got {value!r}", error)
    return float(value)


def dump_yaml(data) -> str:
    """YAML text of ``data``: keys in the given order, short lists inline,
    floats with full (repr) precision."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
