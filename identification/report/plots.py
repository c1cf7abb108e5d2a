"""Figures of a calibration campaign, after Canepa et al., figs. 6-10.

Per identified joint:

* ``joint<j>_static.png`` (Fig. 6): the triad's three outputs during the
  static test with the still windows the estimator used, the window means
  against the joint angle with the fitted static model, and their residuals;
* ``joint<j>_spectrum.png`` (Fig. 7): power spectral density of the triad's
  output in the dynamic test, with the fundamental f0 of the eq. (11) motion
  and the low-pass corner marked;
* ``joint<j>_dynamic.png`` (Fig. 8): the triad's output in the dynamic test
  through a zero-phase Butterworth low-pass (20 Hz in the paper);
* ``joint<j>_trajectory.png`` (Fig. 9): the trajectory of the sensor origin
  in the joint frame reconstructed by double integration (paper method 1),
  with the fitted circle, its centre and the identified centre;
* ``joint<j>_velocity.png`` (Fig. 10): the joint rate from the encoder,
  low-passed then differentiated;

and for the whole campaign ``errors.png`` (axis and point errors against the
truth, with the estimators' one-sigma) and ``validation.png`` (end-point
position errors of the identified and the nominal model).

The figures are drawn by :mod:`~triadcal.identification.report.static_plots`
(Fig. 6), :mod:`~triadcal.identification.report.dynamic_plots` (Figs. 7-10)
and :mod:`~triadcal.identification.report.calibration_plots` (errors and
validation), on the common size, resolution and PNG writing of
:mod:`~triadcal.identification.report.plot_common`; each module has, for
every figure, a function that returns the data it draws (SI units).
"""

from __future__ import annotations

import os

from triadcal.identification.report.calibration_plots import plot_joint_errors, plot_validation
from triadcal.identification.report.dynamic_plots import (
    plot_dynamic_output,
    plot_dynamic_spectrum,
    plot_encoder_velocity,
    plot_reconstructed_trajectory,
)
from triadcal.identification.report.static_plots import plot_static_output


def write_all_plots(campaign, estimates, folder, *, validation=None):
    """Write every figure of a campaign into ``folder`` (created if missing).

    Per estimate: ``joint<j>_static.png``, ``joint<j>_spectrum.png``,
    ``joint<j>_dynamic.png``, ``joint<j>_trajectory.png``,
    ``joint<j>_velocity.png``; ``errors.png`` when the campaign has the
    truth; ``validation.png`` when ``validation`` (a ValidationResult) is
    given.

    Parameters
    ----------
    campaign : Campaign
    estimates : list of JointEstimate
    folder : str
    validation : ValidationResult, optional

    Returns
    -------
    list of str
        Paths written, in the order above.
    """
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    out = []
    for e in estimates:
        j = e.joint
        stem = os.path.join(folder, f"joint{j}_")
        out.append(plot_static_output(campaign, e, stem + "static.png"))
        out.append(plot_dynamic_spectrum(campaign, j, stem + "spectrum.png"))
        out.append(plot_dynamic_output(campaign, j, stem + "dynamic.png"))
        out.append(plot_reconstructed_trajectory(campaign, e, stem + "trajectory.png"))
        out.append(plot_encoder_velocity(campaign, j, stem + "velocity.png"))
    if campaign.truth is not None and estimates:
        out.append(plot_joint_errors(estimates, campaign.truth, os.path.join(folder, "errors.png")))
    if validation is not None:
        out.append(plot_validation(validation, os.path.join(folder, "validation.png")))
    return out
