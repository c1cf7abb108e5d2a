"""What the three centre-of-rotation methods share: their result type and
the percussion weights of the triad's channels (Canepa et al., eq. 9-10).

Frames: S is the sensor frame, S0 the sensor frame at q_ref; lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class CentreFit:
    """A joint's centre of rotation, common result of the three methods.

    Attributes
    ----------
    point : ndarray, shape (3,)
        Point of the axis nearest the S0 origin, m in S0 (= -offset).
    cov_point : ndarray, shape (3, 3)
        Its covariance, m^2 (rank 2: in the plane perpendicular to z; the
        direction's own uncertainty is not propagated).
    point_std_m : float
        sqrt(trace(cov_point)), m: the RMS position error.
    offset : ndarray, shape (3,)
        r, the sensor origin's perpendicular offset from the axis at q_ref,
        m in S0.
    percussion_offset_m : float
        d used (or estimated), m.
    percussion_offset_std_m : float or None
        Its standard deviation when estimated, m.
    bias_change : ndarray, shape (3,) or None
        Estimated constant bias change, m/s^2 in S, when estimated.
    residual_std : float
        RMS residual of the fit in its own units (m/s^2 for ``direct``,
        m for ``double-integration``, m/s for ``encoder-velocity``).
    n_samples : int
        Samples used.
    method : str
    iterations : int
        Percussion-correction iterations (paper's methods), 1 otherwise.
    delay_s : float
        Lag of the triad behind the encoder used, s.
    """

    point: np.ndarray
    cov_point: np.ndarray
    point_std_m: float
    offset: np.ndarray
    percussion_offset_m: float
    percussion_offset_std_m: float | None
    bias_change: np.ndarray | None
    residual_std: float
    n_samples: int
    method: str
    iterations: int = 1
    delay_s: float = 0.0


def percussion_weights(z):
    """|e_k x z|^2 for k = x, y, z (eq. 9 squared): shape (3,), dimensionless,
    for the unit axis ``z`` (3,) in S."""
    z = np.asarray(z, dtype=float)
    return 1.0 - z * z
