"""Validation of an identified kinematic model against the truth.

Over seeded random joint readings within the joint ranges, the sensor motion
relative to the reference configuration,

    M(q) = T(q_ref)^-1 T(q)      (pose of S in S0),

is compared between the identified model and the true one, and beside it
between the nominal (uncalibrated) model and the true one. M does not depend
on where a model puts its base frame (the paper's arbitrary s0, theta0), so
models with different base frames compare directly. Every model turns the
same joint readings (counts) into its own joint angles with its own
counts_per_revolution and theta_offset; q_ref is the same reference counts
for all of them.

Errors: end-point position error |p_id - p_true| of S's origin in S0 (mm) and
orientation error, the angle of R_true^T R_id (mrad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from triadcal.kinematics.dh import DHModel
from triadcal.kinematics.transforms import inverse_transform, rotation_angle

#: Default number of random configurations.
DEFAULT_CONFIGURATIONS = 1000


@dataclass(frozen=True)
class ErrorSummary:
    """RMS, median and maximum of one error sample (unit as the sample)."""

    rms: float
    median: float
    max: float

    @staticmethod
    def of(values) -> ErrorSummary:
        """Summary of ``values`` (1-D array)."""
        v = np.asarray(values, dtype=float)
        return ErrorSummary(float(np.sqrt(np.mean(v**2))), float(np.median(v)), float(np.max(v)))


@dataclass(frozen=True)
class ValidationResult:
    """Per-configuration errors of the identified (and nominal) model.

    Attributes
    ----------
    counts : ndarray of int64, shape (m, n)
        The joint readings (counts) of the m random configurations.
    position_error_mm, orientation_error_mrad : ndarray, shape (m,)
        Identified vs true: end-point position error (mm) and orientation
        error (mrad) of T(q_ref)^-1 T(q) (pose of S in S0).
    nominal_position_error_mm, nominal_orientation_error_mrad : ndarray or None
        The same for the nominal model, when one was given.
    """

    counts: np.ndarray
    position_error_mm: np.ndarray
    orientation_error_mrad: np.ndarray
    nominal_position_error_mm: np.ndarray | None = None
    nominal_orientation_error_mrad: np.ndarray | None = None

    @property
    def position(self) -> ErrorSummary:
        """Summary of the identified model's position error (mm)."""
        return ErrorSummary.of(self.position_error_mm)

    @property
    def orientation(self) -> ErrorSummary:
        """Summary of the identified model's orientation error (mrad)."""
        return ErrorSummary.of(self.orientation_error_mrad)

    @property
    def nominal_position(self) -> ErrorSummary | None:
        """Summary of the nominal model's position error (mm), if any."""
        return (
            None
            if self.nominal_position_error_mm is None
            else ErrorSummary.of(self.nominal_position_error_mm)
        )

    @property
    def nominal_orientation(self) -> ErrorSummary | None:
        """Summary of the nominal model's orientation error (mrad), if any."""
        if self.nominal_orientation_error_mrad is None:
            return None
        return ErrorSummary.of(self.nominal_orientation_error_mrad)


def random_counts(model: DHModel, count: int, seed: int) -> np.ndarray:
    """``count`` joint readings (int64 counts, (count, n)) drawn uniformly
    within ``model``'s joint ranges (rad, from each joint's zero), from
    ``np.random.default_rng(seed)``."""
    if count < 1:
        raise ValueError(f"count must be positive, got {count}")
    rng = np.random.default_rng(seed)
    cpr = model.counts_per_revolution.astype(float)
    r = model.ranges
    lo = np.ceil(r[:, 0] * cpr / (2.0 * np.pi)).astype(np.int64)
    hi = np.floor(r[:, 1] * cpr / (2.0 * np.pi)).astype(np.int64)
    return rng.integers(lo, hi, size=(count, model.n), endpoint=True)


def relative_motion(model: DHModel, reference_counts, counts) -> np.ndarray:
    """T(q_ref)^-1 T(q) (..., 4, 4): the pose of S in S0 (m) at joint readings
    ``counts`` (..., n), q_ref being ``reference_counts`` (n,), both turned
    into angles by ``model``'s own counts_per_revolution."""
    T_ref = model.forward_kinematics(model.counts_to_angles(reference_counts))
    return inverse_transform(T_ref) @ model.forward_kinematics(model.counts_to_angles(counts))


def pose_errors(model: DHModel, truth: DHModel, reference_counts, counts):
    """Position error (mm) and orientation error (mrad) of ``model``'s
    T(q_ref)^-1 T(q) against ``truth``'s at joint readings ``counts``
    (m, n); returns two (m,) arrays."""
    M = relative_motion(model, reference_counts, counts)
    M_true = relative_motion(truth, reference_counts, counts)
    position = np.linalg.norm(M[..., :3, 3] - M_true[..., :3, 3], axis=-1) * 1e3
    orientation = rotation_angle(np.swapaxes(M_true[..., :3, :3], -1, -2) @ M[..., :3, :3]) * 1e3
    return position, orientation


def validate(
    identified: DHModel,
    truth: DHModel,
    reference_counts,
    *,
    nominal: DHModel | None = None,
    count: int = DEFAULT_CONFIGURATIONS,
    seed: int = 0,
    counts=None,
) -> ValidationResult:
    """Errors of ``identified`` (and ``nominal``) against ``truth`` over random
    configurations.

    Parameters
    ----------
    identified, truth : DHModel
        Standard DH models with the same number of joints; any base frames.
    reference_counts : array_like of int, shape (n,)
        q_ref as joint readings (counts), the same for every model.
    nominal : DHModel, optional
        The uncalibrated model, compared the same way.
    count : int
        Number of random configurations (ignored when ``counts`` is given).
    seed : int
        Seed of the configurations, drawn within ``truth``'s joint ranges.
    counts : array_like of int, shape (m, n), optional
        Joint readings to use instead of random ones.

    Returns
    -------
    ValidationResult
        Per-configuration position (mm) and orientation (mrad) errors.
    """
    n = truth.n
    for label, model in (("identified", identified), ("nominal", nominal)):
        if model is not None and model.n != n:
            raise ValueError(f"{label} model has {model.n} joints, truth has {n}")
    reference_counts = np.asarray(reference_counts)
    if reference_counts.shape != (n,):
        raise ValueError(f"reference_counts must have shape ({n},), got {reference_counts.shape}")
    counts = random_counts(truth, count, seed) if counts is None else np.asarray(counts)
    if counts.ndim != 2 or counts.shape[1] != n:
        raise ValueError(f"counts must have shape (m, {n}), got {counts.shape}")
    position, orientation = pose_errors(identified, truth, reference_counts, counts)
    nominal_position = nominal_orientation = None
    if nominal is not None:
        nominal_position, nominal_orientation = pose_errors(
            nominal, truth, reference_counts, counts
        )
    return ValidationResult(counts, position, orientation, nominal_position, nominal_orientation)


def format_validation_table(result: ValidationResult, *, markdown: bool = True) -> str:
    """The validation as a table: one row per model and error kind, with RMS,
    median and max (position in mm, orientation in mrad) over the
    configurations. ``markdown=False`` gives aligned plain text."""
    rows = [
        ("identified", "position [mm]", result.position),
        ("identified", "orientation [mrad]", result.orientation),
    ]
    if result.nominal_position is not None:
        rows += [
            ("nominal", "position [mm]", result.nominal_position),
            ("nominal", "orientation [mrad]", result.nominal_orientation),
        ]
    header = ("model", "error", "rms", "median", "max")
    body = [(m, e, f"{s.rms:.4g}", f"{s.median:.4g}", f"{s.max:.4g}") for m, e, s in rows]
    title = f"T(q_ref)^-1 T(q) vs truth over {len(result.counts)} configurations"
    if markdown:
        lines = [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines)
    widths = [max(len(r[k]) for r in [header, *body]) for k in range(len(header))]
    lines = [title, "  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in body]
    return "\n".join(lines)
