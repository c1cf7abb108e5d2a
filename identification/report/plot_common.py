"""What every figure of a campaign shares: size, resolution, colours, the
Agg figure without pyplot, atomic PNG writing and the min/max decimation of
long time series.

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas
(no pyplot, no global state), rendered to PNG bytes and written atomically.
"""

from __future__ import annotations

import io
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from triadcal.formats.atomic import write_bytes_atomic

#: Size of every figure, inches (width, height).
FIGURE_SIZE_IN = (8.0, 6.0)

#: Resolution of every figure, dots per inch: the PNGs are
#: FIGURE_SIZE_IN * DPI pixels.
DPI = 100

#: Most points drawn of one time series; longer series are reduced to the
#: minimum and maximum of each of MAX_PLOT_POINTS / 2 bins, which keeps the
#: envelope (settling oscillations included) at a fraction of the cost.
MAX_PLOT_POINTS = 4000

AXIS_LABELS = ("x", "y", "z")
AXIS_COLOURS = ("tab:blue", "tab:orange", "tab:green")


#: Fixed margins (fractions of the figure) by grid shape; a layout engine
#: would cost about as much as the drawing itself.
_MARGINS = {
    (1, 1): dict(left=0.10, right=0.97, bottom=0.09, top=0.93),
    (2, 1): dict(left=0.10, right=0.97, bottom=0.08, top=0.94, hspace=0.35),
    (3, 1): dict(left=0.10, right=0.97, bottom=0.08, top=0.95, hspace=0.6),
    (1, 2): dict(left=0.08, right=0.98, bottom=0.09, top=0.93, wspace=0.22),
}


def new_figure(nrows=1, ncols=1, **margins):
    """A FIGURE_SIZE_IN figure at DPI on the Agg canvas, its ``nrows`` x ``ncols``
    axes (a 2-D array) and the fixed margins of that grid, overridden by
    ``margins`` (fractions of the figure)."""
    fig = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.subplots_adjust(**{**_MARGINS[(nrows, ncols)], **margins})
    return fig, axes


def legend_on_top(ax, ncol, fraction=0.3):
    """Legend in one row at the top of ``ax``, in headroom added above the data."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + fraction * (hi - lo))
    ax.legend(loc="upper right", fontsize="small", ncol=ncol, framealpha=0.9)


def save_png(fig, path):
    """Render ``fig`` to PNG bytes and write them atomically to ``path``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    path = os.fspath(path)
    write_bytes_atomic(path, buf.getvalue())
    return path


def decimate_minmax(t, y, max_points=MAX_PLOT_POINTS):
    """Reduce a time series to the minimum and maximum of each bin, for drawing.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times, s.
    y : ndarray, shape (N,) or (N, k)
        Values (any unit).
    max_points : int
        Most points returned.

    Returns
    -------
    t_out : ndarray, shape (M,)
        Bin centre times, each twice, s.
    y_out : ndarray, shape (M,) or (M, k)
        Minimum then maximum of each column in each bin. ``t`` and ``y``
        unchanged when N <= max_points.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    if n <= max_points:
        return t, y
    bins = max(1, max_points // 2)
    size = int(np.ceil(n / bins))
    bins = int(np.ceil(n / size))
    pad = bins * size - n
    yy = y.reshape(n, -1)
    if pad:
        yy = np.concatenate([yy, np.repeat(yy[-1:], pad, axis=0)])
        tt = np.concatenate([t, np.repeat(t[-1], pad)])
    else:
        tt = t
    yb = yy.reshape(bins, size, -1)
    tmid = 0.5 * (tt.reshape(bins, size)[:, 0] + tt.reshape(bins, size)[:, -1])
    out = np.empty((2 * bins, yy.shape[1]))
    out[0::2] = yb.min(axis=1)
    out[1::2] = yb.max(axis=1)
    t_out = np.repeat(tmid, 2)
    return t_out, (out if y.ndim > 1 else out[:, 0])
