"""Reader and writer of ``truth.yaml`` (format ``triadcal-truth/1``).

Documented in ``docs/formats/truth.md``. A simulated campaign carries the
true lines of its joints so that the identification can be scored; a real
campaign has no ``truth.yaml`` (or one from an independent measurement, e.g.
a laser tracker, in the same frame).

The file is a YAML mapping:

- ``format``: ``triadcal-truth/1``;
- ``joints``: a list of mappings ``joint`` (1-based), ``axis_direction``
  (unit vector in S0; positive counts turn the distal links right-handedly
  about it) and ``axis_point`` (the point of the line nearest the S0 origin,
  m, in S0);
- ``percussion_offset_m`` (optional): the triad's true percussion offset d, m.

S0 is the sensor frame S at the reference configuration q_ref. Malformed
files raise :class:`TruthFormatError` naming the file, line and key.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from triadcal.formats import yaml_lines as yl
from triadcal.formats.atomic import write_text_atomic

TRUTH_FORMAT = "triadcal-truth/1"
TRUTH_FILE = "truth.yaml"


class TruthFormatError(ValueError):
    """``truth.yaml`` does not follow ``triadcal-truth/1``; the message names
    the file, the line and the key."""


@dataclass
class TruthJoint:
    """Truth of one joint's line, in S0.

    Attributes
    ----------
    joint : int
        1-based joint number.
    axis_direction : ndarray, shape (3,)
        Unit vector in S0; positive counts turn the distal links
        right-handedly about it.
    axis_point : ndarray, shape (3,)
        Point of the axis nearest the S0 origin (m, in S0).
    """

    joint: int
    axis_direction: np.ndarray
    axis_point: np.ndarray


@dataclass
class Truth:
    """Contents of ``truth.yaml``.

    Attributes
    ----------
    joints : list of TruthJoint
    percussion_offset_m : float or None
        The triad's true percussion offset d (m).
    raw : dict
        The whole YAML document.
    """

    joints: list
    percussion_offset_m: float | None
    raw: dict = field(default_factory=dict)

    def joint(self, j):
        """The :class:`TruthJoint` of 1-based joint ``j``."""
        for tj in self.joints:
            if tj.joint == j:
                return tj
        raise KeyError(f"truth.yaml has no joint {j}")


def read_truth(path) -> Truth:
    """Read and check a ``truth.yaml`` file.

    Parameters
    ----------
    path : str
        The file.

    Returns
    -------
    Truth
        Directions (unit) and points (m) in S0.

    Raises
    ------
    TruthFormatError
        Missing or malformed file; the message names file, line and key.
    """
    err = TruthFormatError
    fname = os.path.basename(path)
    doc, node = yl.load_yaml(path, err)
    fmt = yl.require(doc, "format", fname, "", node, err)
    if fmt != TRUTH_FORMAT:
        raise yl.key_error(
            fname, node, "format", f"unknown format {fmt!r}, expected '{TRUTH_FORMAT}'", err
        )
    jl = yl.require(doc, "joints", fname, "", node, err)
    jnode = yl.child_node(node, "joints")
    if not isinstance(jl, list):
        raise yl.key_error(fname, node, "joints", "'joints' must be a list", err)
    joints = []
    for k, entry in enumerate(jl):
        enode = yl.item_node(jnode, k)
        j = yl.require(entry, "joint", fname, f"joints[{k}].", enode, err)
        if isinstance(j, bool) or not isinstance(j, int) or j < 1:
            raise yl.key_error(
                fname, enode, "joint", f"'joints[{k}].joint' must be a positive integer", err
            )
        vals = {}
        for key in ("axis_direction", "axis_point"):
            v = yl.require(entry, key, fname, f"joints[{k}].", enode, err)
            if not isinstance(v, list) or len(v) != 3:
                raise yl.key_error(
                    fname, enode, key, f"'joints[{k}].{key}' must be a list of 3 numbers", err
                )
            vals[key] = np.array(
                [yl.finite_float(x, fname, enode, key, f"joints[{k}].{key}", err) for x in v]
            )
        joints.append(TruthJoint(joint=int(j), **vals))
    d = doc.get("percussion_offset_m")
    if d is not None:
        d = yl.finite_float(d, fname, node, "percussion_offset_m", "percussion_offset_m", err)
    return Truth(joints=joints, percussion_offset_m=d, raw=doc)


def truth_to_dict(truth: Truth) -> dict:
    """The ``triadcal-truth/1`` document of ``truth`` (YAML-ready)."""
    doc = {
        "format": TRUTH_FORMAT,
        "joints": [
            {
                "joint": int(tj.joint),
                "axis_direction": [float(x) for x in tj.axis_direction],
                "axis_point": [float(x) for x in tj.axis_point],
            }
            for tj in truth.joints
        ],
    }
    if truth.percussion_offset_m is not None:
        doc["percussion_offset_m"] = float(truth.percussion_offset_m)
    return doc


def write_truth(path, truth: Truth) -> None:
    """Write ``truth`` to the file ``path`` atomically (temporary file, then
    rename); floats with full (repr) precision."""
    write_text_atomic(path, yl.dump_yaml(truth_to_dict(truth)))
