"""The offset of a test's triad stamps on its encoder stamps, before any fit.

A log's two streams may be stamped on one clock with different delays: a
ROS driver stamps the triad's messages when they arrive, tens of ms late,
while the controller stamps its joint states as it reads them. The campaign
fit estimates that offset as the triad's lag, with its std; but a static
test's still windows must be found before the fit, from the encoder's
plateaus, and a plateau taken on the wrong clock runs into the next move.

:func:`triad_offset` finds it from the motion both streams see. While one
joint moves, the triad reads the specific force of its sweep: gravity's
projection, a smooth function of the angle q (to second order over a
static test's span), plus the tangential and centripetal accelerations,
along fixed directions in S, in proportion to q'' and q'^2; and, to first
order, the held joints' small deflections and ringing, which their own
encoders read. Shifted by the right offset, those regressors (differences
over +-HALF_SPAN_S) explain the triad's readings best, in least squares,
of every shift within +-MAX_OFFSET_S on the triad's sample grid. On a
simulated hydraulic arm, whose structure rings after each step where no
encoder reads it, the estimate comes within about two triad samples.

Units: s (positive: the triad's stamps later than the encoders').
"""

from __future__ import annotations

import numpy as np

#: Largest offset looked for, s (assumption: a transport's latency, tens of
#: ms, with a margin; the fit takes the lag within +-50 ms).
MAX_OFFSET_S = 0.1

#: Half-span h of the differences, s (assumption: a tenth of a 0.25 s
#: move, long enough that a count's rounding in q'' stays small).
HALF_SPAN_S = 0.01


def _regressors(tj, angles, at, h):
    """The regressors (K, 3 + 2 m) of the angles (M, m) sampled at ``tj``,
    the tested joint's first, at the instants ``at`` (K,), by differences
    over +-``h``: 1; the tested joint's q, q^2, q'' and q'^2; each other
    joint's q and q'' (a held joint's deflection and ringing, which its
    encoder reads and the triad sees)."""
    cols = [np.ones_like(at)]
    for k in range(angles.shape[1]):
        q = angles[:, k]
        mid = np.interp(at, tj, q)
        ahead, behind = np.interp(at + h, tj, q), np.interp(at - h, tj, q)
        cols += [mid, (ahead - 2.0 * mid + behind) / (h * h)]
        if k == 0:
            rate = (ahead - behind) / (2.0 * h)
            cols += [mid * mid, rate * rate]
    return np.column_stack(cols)


def triad_offset(record) -> float:
    """The offset (s) of ``record``'s triad stamps on its encoder stamps
    (a ``triadcal.formats.campaign_data.TestRecord``): how much later the
    triad sees the tested joint's motion, to about a triad sample period.
    0 when the tested joint never moves or the test is too short."""
    t = np.asarray(record.t_accel, dtype=float)
    tj = np.asarray(record.t_joints, dtype=float)
    tested = record.joint - 1
    if np.ptp(record.counts[:, tested]) == 0 or t.size < 8:
        return 0.0
    moved = [tested] + [
        k for k in range(record.counts.shape[1]) if k != tested and np.ptp(record.counts[:, k]) > 0
    ]
    counts = record.counts[:, moved].astype(float)
    # Scaled to [-0.5, 0.5]: the regressors' columns of like size.
    q = (counts - counts.mean(axis=0)) / np.ptp(counts, axis=0)
    inside = (t - MAX_OFFSET_S - HALF_SPAN_S > tj[0]) & (t + MAX_OFFSET_S + HALF_SPAN_S < tj[-1])
    at = t[inside]
    if at.size < 16:
        return 0.0
    accel = np.asarray(record.accel, dtype=float)[inside]
    step = float(np.median(np.diff(t)))
    reach = int(MAX_OFFSET_S / step)
    lags = step * np.arange(-reach, reach + 1)
    misfit = np.empty(lags.size)
    for i, lag in enumerate(lags):
        x = _regressors(tj, q, at - lag, HALF_SPAN_S)
        coef = np.linalg.lstsq(x, accel, rcond=None)[0]
        misfit[i] = np.sum((accel - x @ coef) ** 2)
    best = int(np.argmin(misfit))
    if 0 < best < lags.size - 1:
        y0, y1, y2 = misfit[best - 1 : best + 2]
        curvature = y0 - 2.0 * y1 + y2
        if curvature > 0:
            return float(lags[best] + 0.5 * (y0 - y2) / curvature * step)
    return float(lags[best])
