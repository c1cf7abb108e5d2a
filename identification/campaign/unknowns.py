"""The whole-campaign fit's unknown vector: named blocks, each owning its
size, starting value, finite-difference step and prior.

Chart coordinates: a line's direction and point move in the plane
perpendicular to its starting direction (``dz``, ``dp``: 2 each, rad and
m), f0's direction likewise (``f0``: 2, on the unit sphere's tangent
plane); the triad's unknowns are their own values. Units: rad, m, s,
m/s^2, dimensionless; see :mod:`triadcal.identification.campaign.fit`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UnknownBlock:
    """One named block of unknowns.

    name: its name (``"dz3"``, ``"L"``, ``"db:joint2_static"`` ...); size:
    its number of elements; start: every element's starting value; step:
    the finite-difference step of its Jacobian columns (0: the columns are
    analytic); prior_std: the standard deviation of a Gaussian prior about
    prior_mean (None: no prior)."""

    name: str
    size: int
    start: float = 0.0
    step: float = 0.0
    prior_std: float | None = None
    prior_mean: float = 0.0


class Layout:
    """Names, slices, starting values, steps and priors of the unknown
    vector, from its blocks (in order)."""

    def __init__(self, blocks):
        self.blocks = tuple(blocks)
        self.slices = {}
        size = 0
        for b in self.blocks:
            self.slices[b.name] = slice(size, size + b.size)
            size += b.size
        self.size = size
        self.start = np.zeros(size)
        self.steps = np.zeros(size)
        for b in self.blocks:
            self.start[self.slices[b.name]] = b.start
            self.steps[self.slices[b.name]] = b.step

    def __contains__(self, name):
        return name in self.slices

    def get(self, x, name):
        """Block ``name``'s elements of ``x``."""
        return x[self.slices[name]]

    def first(self, name):
        """The index of block ``name``'s first element."""
        return self.slices[name].start

    def columns(self, names):
        """Indices of the blocks ``names`` (in that order; absent ones skipped)."""
        return [c for name in names if name in self.slices for c in range(*self._range(name))]

    def _range(self, name):
        s = self.slices[name]
        return s.start, s.stop

    def names(self):
        """Every element's name: the block's, indexed when it has more than one."""
        out = []
        for b in self.blocks:
            out += [f"{b.name}[{i}]" for i in range(b.size)] if b.size > 1 else [b.name]
        return out

    def priors(self):
        """(index, mean, std) of every element with a prior, in block order."""
        out = []
        for b in self.blocks:
            if b.prior_std is not None:
                out += [(c, b.prior_mean, b.prior_std) for c in self.columns([b.name])]
        return out
