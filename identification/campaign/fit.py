"""One least-squares fit of a whole campaign (method ``campaign``, the default).

Every test of a campaign sees the same triad, the same percussion offset d
and the same chain of joint lines, so they are estimated together, from
every still window of every static test and every sample of every dynamic
test, each modelled through the chain of all joints
(:mod:`triadcal.identification.campaign.chain_model`; held joints that deflect are part of
the model through their own lines). Accelerometer k reads

    y_k = b_k + db_k(test) + cb_k dT + u_k + sum_{i<=j} Q_kij u_i u_j,
    u_k = (1 + cs_k dT) L_k . f(x_k; lines, f0, d, tau),

with f(x_k) the specific force (m/s^2, in S) at its centre of percussion
x_k = d (e_k + w x e_k), at the encoder instant ``t - tau`` (tau: the triad's
lag behind the encoders; w: the centres' rotation against S, which follows
the sensing axes while the centres stay on the case's), L = I + sym(dL)
the triad's gain (its symmetric part, the part the data can see: a
rotation of the triad's axes is a rotation of S itself, and S is, by
convention, the orthonormal frame nearest the triad's
axes), b its bias, Q its second-order coefficients (the along-axis K2_k = Q_kkk
and the cross-axis products of a pendulous accelerometer), cb and cs the
bias's and the scale factor's thermal coefficients (dT: the triad's logged
temperature less its campaign mean; the paper's QA700 carries its own
temperature sensor for this, Section 3.1), db a bias change of
every test against the first (of the dynamic tests only when the static
tests' are insignificant), and f0 the specific force at rest at q_ref (m/s^2 in
S0, of the campaign's local gravity magnitude). A joint's angle is its
reading's, plus its count offset wherever it reads away from its reference
count (the arm is held anywhere within its reference counts:
:meth:`_Problem.count_offsets`).
A dynamic test reads (1 + kappa d^2/dt^2) y_k: the triad channel's response
to second order in frequency, exp(-i omega tau) (1 - kappa omega^2), its
lag tau the first order (any low-pass far below its corner; the paper's
250 Hz conditioning filter, Section 3.1, alone takes 8e-6 of the motion's
amplitude at 1 Hz, which would otherwise shorten every radius alike).
The campaign's ``percussion_offset_m`` +- ``percussion_offset_std_m`` is a
prior on d.

Unknowns: every tested joint's line (unit direction, and the point when the
joint has a dynamic test), f0's direction, b, dL, Q, cb and cs (when the
accelerometer files log the temperature), d, w, tau, kappa, the bias changes and
every tested joint's count offset (prior: uniform over one count).
Lines are kept on their manifold by a local chart about the per-joint
estimates that start the fit (direction z = unit(z0 + B dz), point
p = p0 + C dp, with B, C bases of the plane perpendicular to z0), so
the problem is an unconstrained nonlinear least squares of a few dozen
unknowns and 10^4-10^5 residuals; it is solved by Gauss-Newton with
Levenberg damping. A MathematicalProgram with unit-norm constraints (IPOPT
or SNOPT) would solve the same problem, but it would have to build
symbolic or autodiff costs for every residual; the Jacobian here is cheap
(analytic in the triad's parameters, one extra model evaluation per
kinematic unknown and test, the chain's poses and acceleration terms
reused for f0, d and w, which do not move them, the other lines' columns
left out of a test's rows where they enter only through held joints'
deflections), and the chart removes the constraints.

A static test's still windows are reduced to the maximum-likelihood reading
of their quantised samples (:mod:`triadcal.identification.static.dequantize`: a poorly
dithered A/D leaves a periodic error in a plain mean).

Dynamic tests are compared after one linear low-pass filter applied alike to
the data and to the model (so it biases nothing): the triad's samples are
anti-alias filtered and taken at ``model_rate_hz``, the model is evaluated
at those instants, and both go through a zero-phase low-pass at
``lowpass_hz``. The filter removes what the model does not hold and the
estimate does not need: vibration and the arm's ringing above a few Hz, the
encoder smoothing's noise; rows near a place where the encoder smoothing
misses the motion of any joint (eq. 11's jump of acceleration, a held
joint's ringing) are left out. Each group of rows (a static test's
windows, a dynamic test) is weighted by its own noise level, estimated from
its residuals (variance components), and the covariance accounts for the
noise's time correlation as it falls on each unknown: the sandwich
H^-1 M H^-1, H the information J^T W J, M = J^T W S T S W J with T each
group's stationary noise covariance (its cross-covariances between axes up
to the lags after which the residuals' autocorrelation stays insignificant,
Politis's rule, flat-top tapered) and S a dynamic test's local noise level
(the residuals' RMS over half a second about each row, relative to the
test's: the noise grows with the motion, where the rows that fix the
point lie), priors counted in both. T is
measured from the residuals and corrected for what the fit takes from them
(:func:`long_run_meats`): unknowns that only one group's rows see (a
dynamic test's point) would otherwise keep a third to half of their
variance out of sight on a short test. The Cramer-Rao bound uses the white
noise of the raw samples alone (median absolute second difference).

Units: m, rad, s, m/s^2; lines in S0. Formats: docs/formats/campaign.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.fft import next_fast_len
from scipy.ndimage import maximum_filter1d
from scipy.signal import butter, fftconvolve, sosfiltfilt
from scipy.stats import chi2

from triadcal.identification.campaign.chain_model import (
    acceleration_terms,
    accelerations_at,
    chain_poses,
)
from triadcal.identification.motion.joint_motion import held_joint_motion, smooth_joint_angle
from triadcal.identification.motion.signal import white_noise_std
from triadcal.identification.per_joint.dynamic_axis import line_from_dynamic_test
from triadcal.identification.static.axis_direction import STATIC_AXIS_UNTOLD_RAD
from triadcal.identification.static.dequantize import dequantized_window_means, quantisation_std
from triadcal.identification.static.still_windows import still_windows_of_test

#: Rate at which dynamic tests are modelled, Hz (assumption: well above the
#: low-pass below and the encoder smoothing's bandwidth, so nothing aliases).
MODEL_RATE_HZ = 100.0

#: Low-pass applied alike to data and model of dynamic tests, Hz (assumption:
#: eight times the paper's f0 = 0.5 Hz of eq. 11, below the paper's 9-21 Hz
#: class of vibration and the arm's oil-column ringing of tens of Hz).
LOWPASS_HZ = 4.0

#: Order of that Butterworth filter (run forward and backward).
LOWPASS_ORDER = 4


#: Held joints with a line of their own are modelled, not refused, while
#: they stray less than this from their reference reading, rad (assumption:
#: 2 deg, a hundred times a stiff servo's deflection, small enough that a
#: test stays the one-joint test its plan commanded).
MODELLED_HELD_JOINT_MOTION_RAD = np.deg2rad(2.0)

#: Finite-difference steps of the kinematic unknowns (rad, m, m/s^2 on f0's
#: chart, m, s).
_STEP = {"dz": 1e-6, "dp": 1e-6, "dq": 1e-7, "f0": 1e-5, "d": 1e-6, "tau": 1e-5, "w": 1e-5}


@dataclass(frozen=True)
class CampaignFitOptions:
    """Options of :func:`fit_campaign` (scipy ``options=`` style).

    Attributes
    ----------
    loss : {"linear", "huber", "soft_l1"}
        Robust loss on the weighted residuals (iteratively reweighted).
    loss_scale : float
        Residual, in noise standard deviations, where the robust loss turns.
    second_order : {"pendulous", "full", "axial", "none"}
        The triad's second-order terms estimated (s^2/m): a pendulous
        accelerometer's along-axis u_k^2 and cross-axis u_k u_j, j != k (9,
        the default); every product u_i u_j in every reading (18); the
        along-axis u_k^2 only (3); none.
    gain : bool
        Estimate the symmetric part of the triad's gain matrix.
    lag : bool
        Estimate the triad's lag tau behind the encoders (s).
    percussion : bool
        Estimate d (with the campaign's prior); False keeps the campaign's d.
    gain_prior_std : float
        Prior standard deviation of each element of the gain's symmetric
        deviation from identity, dimensionless.
    second_order_prior_std : float
        Prior standard deviation of each second-order coefficient, s^2/m.
    percussion_rotation : bool
        Estimate the rotation w (rad) of the three centres of percussion
        about the triad's origin against S (they lie on the case's axes, S
        on the sensing axes'; seen by the dynamic tests).
    percussion_rotation_prior_std : float
        Prior standard deviation of each component of w, rad.
    thermal : bool
        Estimate a bias and a scale factor linear in the triad's logged
        temperature (when the accelerometer files have it).
    thermal_bias_prior_std : float
        Prior standard deviation of each axis's bias thermal coefficient,
        m/s^2/degC.
    thermal_scale_prior_std : float
        Prior standard deviation of each axis's scale-factor thermal
        coefficient, 1/degC.
    bias_change : {"auto", "per-test", "dynamic", "none"}
        Bias changes estimated: of every test but the first; of each
        dynamic test against the static tests; none; or (default) every
        test's where the data demand it: per-test, unless the static tests'
        changes are jointly insignificant (1 % Wald test), then dynamic
        (a triad's bias need not repeat between tests minutes apart).
    model_rate_hz : float
        Rate at which dynamic tests are modelled, Hz.
    lowpass_hz : float
        Low-pass of data and model of dynamic tests, Hz.
    correlation_window_s : float or None
        Longest lag of a dynamic test's noise correlation in the
        covariance, s; None (default): chosen from the residuals
        (:func:`flat_top_lags`), as in static tests.
    max_iterations : int
        Gauss-Newton iterations per weighting round.
    weighting_rounds : int
        Rounds of noise re-estimation (variance components).
    smoothing_window_s : float
        Savitzky-Golay window for the encoder angles, s.
    response_curvature : bool
        Estimate kappa (s^2), the curvature of the triad channel's
        amplitude response 1 - kappa omega^2 at the motion's angular
        frequencies omega (rad/s), next to its lag: the next term of any
        low-pass's response at frequencies far below its corner (a first
        order one of time constant T has kappa = T^2 / 2; a second-order
        Butterworth, 0). Dynamic tests only: it leaves gravity's constant
        part alone and shrinks the motion's, so it would otherwise be read
        as a radius shorter by kappa omega^2.
    response_curvature_prior_std : float
        Prior standard deviation of kappa about 0, s^2.
    held_joints : {"readings", "response"}
        A held joint's motion in a dynamic test: its readings smoothed and
        differentiated (default), or its response to the tested joint's
        motion (:func:`triadcal.identification.motion.joint_motion.held_joint_motion`).
    local_noise_window_s : float or None
        A dynamic test's noise is taken as a stationary noise times a local
        level, the residuals' root mean square over this window about each
        row, s (:func:`local_noise_scale`), in the covariance; None: a
        stationary noise. A window of only a few low-pass periods reads the
        noise's own fluctuations as its level and reports too small a std.
    """

    loss: str = "linear"
    loss_scale: float = 3.0
    second_order: str = "pendulous"
    gain: bool = True
    lag: bool = True
    percussion: bool = True
    # Assumptions: five times a QA700's residual scale factor (200 ppm) and
    # half its single-sensor misalignment bound (2 mrad), Canepa et al.
    # Table 1; twice its second-order bound (4.8e-6 s^2/m, ~47 ug/g^2).
    # Weak enough for the data to decide wherever the tests turn gravity
    # through enough directions, strong enough to keep a campaign that does
    # not (a few joints, short arcs) from trading the gain for the axes.
    gain_prior_std: float = 1e-3
    second_order_prior_std: float = 1e-5
    percussion_rotation: bool = True
    # Assumption: the centres of percussion sit on the triad case's axes,
    # which S (the orthonormal frame nearest the sensing axes) may miss by
    # one sensor's misalignment, < 2 mrad (Canepa et al., Table 1).
    percussion_rotation_prior_std: float = 2e-3
    thermal: bool = True
    # Canepa et al., Table 1 (QA700): bias thermal coefficient 700 um/s^2/degC
    # max, scale factor thermal coefficient 200 ppm/degC max; the priors are
    # those bounds (a triad with a compensation table leaves less).
    thermal_bias_prior_std: float = 700e-6
    thermal_scale_prior_std: float = 200e-6
    bias_change: str = "auto"
    model_rate_hz: float = MODEL_RATE_HZ
    lowpass_hz: float = LOWPASS_HZ
    correlation_window_s: float | None = None
    max_iterations: int = 12
    weighting_rounds: int = 2
    smoothing_window_s: float = 0.1
    response_curvature: bool = True
    # Assumption: 2e-6 s^2 is T^2 / 2 of a first-order channel of 80 Hz
    # (T = 2 ms), ten times the paper's 250 Hz conditioning filter's
    # (Canepa et al., Section 3.1): the data decide inside it.
    response_curvature_prior_std: float = 2e-6
    held_joints: str = "readings"
    # Assumption: a quarter of the period of the paper's 0.5 Hz motion
    # (eq. 11), a few times the correlation time behind the 4 Hz low-pass.
    local_noise_window_s: float | None = 0.5


@dataclass
class _Static:
    y: np.ndarray  # (W, 3) window means, m/s^2
    dq: np.ndarray  # (W, n) joint angles from q_ref, rad
    var: np.ndarray  # (W, 3) variance of the means, (m/s^2)^2
    temp: np.ndarray  # (W,) mean triad temperature, degC (NaN: not logged)
    off: np.ndarray  # (W, n) share of each joint's readings away from its reference count
    test: str
    joint: int


@dataclass
class _Dynamic:
    y: np.ndarray  # (M, 3) anti-aliased readings at the model instants, m/s^2
    t: np.ndarray  # (M,) model instants on the triad's clock, s
    temp: np.ndarray  # (M,) triad temperature at the model instants, degC (NaN: not logged)
    keep: np.ndarray  # (M,) bool: instants used (not at rough places)
    off: np.ndarray  # (M, n) where each joint reads away from its reference count (0 or 1)
    rows: np.ndarray  # (M,) bool: filtered rows compared (away from them)
    motions: list  # per joint: JointMotion, or None for a joint that never moved
    sos: np.ndarray  # the low-pass at the model rate
    white_std: np.ndarray  # (3,) white noise of the raw samples, m/s^2
    samples_per_row: float  # raw triad samples per model instant
    row_step: float  # s between model instants
    test: str
    joint: int


@dataclass
class CampaignFit:
    """Result of :func:`fit_campaign`.

    Attributes
    ----------
    joints : list of int
        Joints with a line (1-based), in order.
    directions, points : dict int -> ndarray (3,)
        Unit direction and point nearest the S0 origin (m) of each line, in
        S0; points only for joints with a dynamic test.
    direction_cov, point_cov : dict int -> ndarray (3, 3)
        Their covariances (rad^2, m^2), time correlation included; the
        point's includes the direction's uncertainty.
    direction_crlb, point_crlb : dict int -> ndarray (3, 3)
        Cramer-Rao bounds from the raw samples' white noise alone.
    dominant_source : dict int -> str
        The unknown (or the correlated residual) whose uncertainty adds most
        to the joint's point (or, without a point, direction) variance.
    f0 : ndarray (3,)
        Specific force at rest at q_ref, m/s^2 in S0.
    bias : ndarray (3,)
        b, m/s^2 per axis.
    gain : ndarray (3, 3)
        L (symmetric), dimensionless.
    second_order : ndarray (3, 6)
        Q: reading k's coefficients of u_x^2, u_y^2, u_z^2, u_x u_y, u_x u_z,
        u_y u_z, s^2/m (zero where not estimated).
    percussion_offset_m, percussion_offset_std_m : float
        d and its standard deviation, m.
    lag_s, lag_std_s : float
        tau and its standard deviation, s.
    bias_changes : dict str -> ndarray (3,)
        Per test name, m/s^2.
    residual_rms : dict str -> ndarray (3,)
        Per test, RMS residual per axis, m/s^2 (dynamic: of the filtered rows).
    correlation_inflation : dict str -> ndarray (3,)
        Per test and axis, long-run / plain variance of its noise's
        stationary part (of a dynamic test's noise divided by its local
        level; a diagnostic: 1 for white noise, rows per independent one
        for correlated noise).
    covariance : ndarray
        Covariance of the whole unknown vector (chart coordinates): the
        sandwich of the information and the scores' long-run covariance.
    names : list of str
        Name of every unknown, in that order.
    iterations : int
        Gauss-Newton steps taken.
    thermal_bias, thermal_scale : ndarray (3,)
        Per axis, the bias's (m/s^2/degC) and the scale factor's (1/degC)
        change with the triad's temperature (zero when not estimated).
    reference_temperature : float
        Temperature b and L refer to, degC: the mean of the logged one.
    percussion_rotation : ndarray (3,)
        w, rad: the centres of percussion sit at d (e_k + w x e_k) in S.
    count_offsets, count_offset_std : dict int -> float
        Per joint with a line, rad: the middle of its reference count less
        the angle it was held at (:meth:`_Problem.count_offsets`), and its
        standard deviation.
    static_bias_change_wald : (float, int)
        Wald statistic of the static tests' bias changes against zero and
        its degrees of freedom, from the fit that estimated them (also when
        ``bias_change="auto"`` then left them out; (0, 0): never estimated).
    converged : bool
        Whether the last Gauss-Newton round converged within
        ``CampaignFitOptions.max_iterations`` steps (when not, neither the
        lines nor their covariance are to be trusted:
        :func:`triadcal.identification.campaign.warnings.fit_warnings`).
    warnings : list of str
        What the user must be told about this fit (set by
        :func:`triadcal.identification.identify.identify_with_campaign_fit`; empty
        when all is well).
    response_curvature_s2, response_curvature_std_s2 : float
        kappa (s^2, the triad channel's amplitude response is
        1 - kappa omega^2 at angular frequency omega, rad/s) and its
        standard deviation (0 when not estimated).
    """

    joints: list
    directions: dict
    points: dict
    direction_cov: dict
    point_cov: dict
    direction_crlb: dict
    point_crlb: dict
    dominant_source: dict
    f0: np.ndarray
    bias: np.ndarray
    gain: np.ndarray
    second_order: np.ndarray
    percussion_offset_m: float
    percussion_offset_std_m: float
    lag_s: float
    lag_std_s: float
    bias_changes: dict
    residual_rms: dict
    correlation_inflation: dict
    covariance: np.ndarray
    names: list
    iterations: int = 0
    thermal_bias: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    thermal_scale: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    reference_temperature: float = 0.0
    percussion_rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    count_offsets: dict = dataclasses.field(default_factory=dict)
    count_offset_std: dict = dataclasses.field(default_factory=dict)
    static_bias_change_wald: tuple = (0.0, 0)
    converged: bool = True
    warnings: list = dataclasses.field(default_factory=list)
    response_curvature_s2: float = 0.0
    response_curvature_std_s2: float = 0.0


def _chain_state(directions, points, dq, qd=None, qdd=None):
    """What the specific force takes from the chain, for every sample: S's
    rotation (N, 3, 3) and origin (N, 3, m) in S0, and the last link's
    acceleration terms (:func:`triadcal.identification.campaign.chain_model.acceleration_terms`;
    None at rest). The joints at ``dq`` (N, n) rad from q_ref with rates
    ``qd`` (rad/s) and accelerations ``qdd`` (rad/s^2)."""
    rot, org, w, c = chain_poses(directions, points, dq)
    if qd is None:
        return rot, org, None
    return rot, org, acceleration_terms(w, c, np.asarray(qd, float), np.asarray(qdd, float))


def _state_force(state, f0, sensing_points):
    """Specific force (N, 3, 3), m/s^2 in S, at each accelerometer's centre
    of percussion (row k of ``sensing_points``, m in S; not needed at rest)
    with the chain in ``state`` (:func:`_chain_state`) and ``f0`` (3,) m/s^2
    in S0; as :func:`triadcal.identification.campaign.chain_model.triad_specific_force`, with
    the three points given."""
    rot, org, terms = state
    gravity_s = np.einsum("nji,j->ni", rot, np.asarray(f0, dtype=float))  # R^T f0
    out = np.repeat(gravity_s[:, None, :], 3, axis=1)
    if terms is None:
        return out
    x = org[:, None, :] + np.einsum("nij,kj->nki", rot, sensing_points)
    return out + np.einsum("nji,nkj->nki", rot, accelerations_at(terms, x))


def _second_derivative(a, h):
    """Central second difference of ``a`` (N, ...) along axis 0, sampled
    every ``h`` s (per s^2; the end rows repeat their neighbours')."""
    out = np.empty_like(a)
    out[1:-1] = (a[2:] - 2.0 * a[1:-1] + a[:-2]) / (h * h)
    out[0], out[-1] = out[1], out[-2]
    return out


def _basis(v):
    """Two unit vectors (2, 3) completing unit ``v`` to an orthonormal basis."""
    v = np.asarray(v, dtype=float)
    a = np.eye(3)[int(np.argmin(np.abs(v)))]
    b1 = np.cross(v, a)
    b1 /= np.linalg.norm(b1)
    return np.array([b1, np.cross(v, b1)])


_SYM = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]

#: Monomials (indices into _SYM) of reading k in the ``pendulous`` model:
#: u_k^2, and u_k times each cross-axis component.
_PENDULOUS = [[0, 3, 4], [1, 3, 5], [2, 4, 5]]

_SECOND_ORDER_TERMS = {"full": 18, "pendulous": 9, "axial": 3}


def _monomials(u):
    """u_x^2, u_y^2, u_z^2, u_x u_y, u_x u_z, u_y u_z of u (N, 3): (N, 6)."""
    return np.stack([u[:, i] * u[:, j] for i, j in _SYM], axis=1)


def _monomial_slopes(u):
    """d monomial_m / d u_i (N, 6, 3)."""
    out = np.zeros((u.shape[0], 6, 3))
    for m, (i, j) in enumerate(_SYM):
        out[:, m, i] += u[:, j]
        out[:, m, j] += u[:, i]
    return out


def _sym(p):
    m = np.zeros((3, 3))
    for (i, j), v in zip(_SYM, p):
        m[i, j] += v
        if i != j:
            m[j, i] += v
    return m


class _Layout:
    """Names and slices of the unknown vector."""

    def __init__(self):
        self.slices = {}
        self.size = 0

    def add(self, name, n):
        self.slices[name] = slice(self.size, self.size + n)
        self.size += n

    def columns(self, names):
        return [c for name in names if name in self.slices for c in range(*self._range(name))]

    def _range(self, name):
        s = self.slices[name]
        return s.start, s.stop

    def names(self):
        out = []
        for name, s in self.slices.items():
            n = s.stop - s.start
            out += [f"{name}[{i}]" for i in range(n)] if n > 1 else [name]
        return out


class _Problem:
    """The campaign's model: unknowns <-> lines and triad; residual rows."""

    def __init__(self, n_joints, joints, dyn_joints, start, options, gravity):
        self.n = n_joints
        self.joints = joints
        self.dyn_joints = dyn_joints
        self.options = options
        self.gravity = gravity
        self.z0 = {j: np.asarray(start["directions"][j], float) for j in joints}
        self.p0 = {j: np.asarray(start["points"].get(j, np.zeros(3)), float) for j in joints}
        self.bz = {j: _basis(self.z0[j]) for j in joints}
        f0 = np.asarray(start["f0"], dtype=float)
        self.f00 = f0 / np.linalg.norm(f0)
        self.bf = _basis(self.f00)
        self.d_prior = (float(start["d"]), float(start["d_std"]))
        self.fixed_lag = float(start["lag"])
        self.fixed_d = float(start["d"])
        self.layout = _Layout()
        self.bias_tests = []

    def build(self, statics, dynamics):
        lay, opt = self.layout, self.options
        for j in self.joints:
            lay.add(f"dz{j}", 2)
            if j in self.dyn_joints:
                lay.add(f"dp{j}", 2)
            lay.add(f"dq{j}", 1)
        lay.add("f0", 2)
        lay.add("b", 3)
        if opt.gain:
            lay.add("L", 6)
        if opt.second_order != "none":
            lay.add("K2", _SECOND_ORDER_TERMS[opt.second_order])
        logged = [g.temp[np.isfinite(g.temp)] for g in statics + dynamics]
        logged = np.concatenate(logged) if logged else np.zeros(0)
        self.thermal = bool(opt.thermal and logged.size)
        self.reference_temperature = float(np.mean(logged)) if logged.size else 0.0
        if self.thermal:
            lay.add("bT", 3)
            lay.add("sT", 3)
        if opt.percussion:
            lay.add("d", 1)
        if opt.percussion_rotation:
            lay.add("w", 3)
        if opt.lag:
            lay.add("tau", 1)
        if opt.response_curvature and dynamics:
            lay.add("kappa", 1)
        if opt.bias_change != "none":
            self.bias_tests = [g.test for g in dynamics]
        if opt.bias_change == "per-test":
            self.bias_tests += [g.test for g in statics[1:]]
        for name in self.bias_tests:
            lay.add(f"db:{name}", 3)
        # Unknowns the chain's poses and acceleration terms do not depend on.
        self.chain_free = set(lay.columns(["f0", "d", "w"]))
        self.steps = np.zeros(lay.size)
        for name, sl in lay.slices.items():
            key = name[:2] if name[:2] in ("dz", "dp", "dq") else name
            self.steps[sl] = _STEP.get(key, 0.0)
        x0 = np.zeros(lay.size)
        if opt.lag:
            x0[lay.slices["tau"]] = self.fixed_lag
        if opt.percussion:
            x0[lay.slices["d"]] = self.fixed_d
        return x0

    # -- unknowns -> model quantities ------------------------------------
    def get(self, x, name):
        return x[self.layout.slices[name]]

    def lines(self, x):
        dirs = np.tile([0.0, 0.0, 1.0], (self.n, 1))
        pts = np.zeros((self.n, 3))
        for j in self.joints:
            z = self.z0[j] + self.get(x, f"dz{j}") @ self.bz[j]
            dirs[j - 1] = z / np.linalg.norm(z)
            if j in self.dyn_joints:
                pts[j - 1] = self.p0[j] + self.get(x, f"dp{j}") @ self.bz[j]
        return dirs, pts

    def f0(self, x):
        v = self.f00 + self.get(x, "f0") @ self.bf
        return self.gravity * v / np.linalg.norm(v)

    def gain(self, x):
        return np.eye(3) + (_sym(self.get(x, "L")) if self.options.gain else 0.0)

    def k2(self, x):
        """Q (3, 6), s^2/m: reading k's coefficients of the monomials of u."""
        q = np.zeros((3, 6))
        if self.options.second_order == "full":
            q[:] = self.get(x, "K2").reshape(3, 6)
        elif self.options.second_order == "pendulous":
            v = self.get(x, "K2").reshape(3, 3)
            for k in range(3):
                q[k, _PENDULOUS[k]] = v[k]
        elif self.options.second_order == "axial":
            q[[0, 1, 2], [0, 1, 2]] = self.get(x, "K2")
        return q

    def d(self, x):
        return float(self.get(x, "d")[0]) if self.options.percussion else self.fixed_d

    def tau(self, x):
        return float(self.get(x, "tau")[0]) if self.options.lag else self.fixed_lag

    def kappa(self, x):
        """The triad's response curvature kappa, s^2 (0 when not estimated)."""
        return float(self.get(x, "kappa")[0]) if "kappa" in self.layout.slices else 0.0

    def curved(self, g):
        """Whether group ``g``'s readings go through the response curvature
        (a dynamic test, kappa estimated)."""
        return isinstance(g, _Dynamic) and "kappa" in self.layout.slices

    def bias_change(self, x, test):
        return self.get(x, f"db:{test}") if test in self.bias_tests else np.zeros(3)

    def delta_temperature(self, g):
        """(N,) the group's triad temperature less the campaign's mean, degC
        (0 where not logged)."""
        return np.where(np.isfinite(g.temp), g.temp - self.reference_temperature, 0.0)

    def thermal_terms(self, x):
        """Bias (m/s^2/degC) and scale-factor (1/degC) thermal coefficients, (3,) each."""
        if not self.thermal:
            return np.zeros(3), np.zeros(3)
        return self.get(x, "bT"), self.get(x, "sT")

    # -- model ------------------------------------------------------------
    def motion(self, g, tau):
        """Every joint's angle, rate, acceleration at the model instants - tau."""
        tt = g.t - tau
        dq = np.zeros((tt.size, self.n))
        qd = np.zeros_like(dq)
        qdd = np.zeros_like(dq)
        for i, m in enumerate(g.motions):
            if m is not None:
                dq[:, i], qd[:, i], qdd[:, i] = m.at(tt)
        return dq, qd, qdd

    def modelled(self, dq):
        """``dq`` (N, n) with the joints that have no line held at zero: their
        motion cannot be modelled (the reader keeps it within a few counts)."""
        out = np.zeros_like(dq)
        cols = [j - 1 for j in self.joints]
        out[:, cols] = dq[:, cols]
        return out

    def count_offsets(self, x):
        """(n,) rad: each joint's count offset (zero for joints without a
        line). S0 is where the arm is held at its reference readings, and a
        joint is held anywhere within its reference count: while it reads
        that count, it sits at S0's angle; once it reads another (turning in
        its own tests, or a held joint deflected), its angle is on average
        the reading's plus this offset, the middle of its reference count
        less the held angle (uniform over one count)."""
        out = np.zeros(self.n)
        for j in self.joints:
            out[j - 1] = self.get(x, f"dq{j}")[0]
        return out

    def forces(self, x, g, motion=None):
        """Specific force (N, 3, 3) at the three sensing points, in S."""
        return self.state_force(x, g, self.chain_state(x, g, motion))

    def chain_state(self, x, g, motion=None):
        """The chain's part of the specific force (:func:`_chain_state`) of
        group ``g`` at unknowns ``x``; ``motion`` (dq, qd, qdd) of the
        model instants reused where given."""
        dirs, pts = self.lines(x)
        offsets = g.off * self.count_offsets(x)
        if isinstance(g, _Static):
            return _chain_state(dirs, pts, self.modelled(g.dq) + offsets)
        dq, qd, qdd = motion if motion is not None else self.motion(g, self.tau(x))
        dq, qd, qdd = self.modelled(dq) + offsets, self.modelled(qd), self.modelled(qdd)
        return _chain_state(dirs, pts, dq, qd, qdd)

    def state_force(self, x, g, state):
        """Specific force (N, 3, 3) in S of group ``g`` from its chain
        ``state`` and the unknowns the chain does not depend on (f0, d, w)."""
        sensing = None if isinstance(g, _Static) else self.sensing_points(x)
        return _state_force(state, self.f0(x), sensing)

    def sensing_points(self, x):
        """(3, 3) m in S: row k, accelerometer k's centre of percussion,
        d (e_k + w x e_k) (w: the rotation of the centres about the triad's
        origin against S, zero when not estimated)."""
        w = self.get(x, "w") if self.options.percussion_rotation else np.zeros(3)
        return self.d(x) * (np.eye(3) + np.cross(w, np.eye(3)))

    def readings(self, x, forces, g):
        """Model readings (N, 3) of group ``g``, and u = (1 + sT dT) L f (N, 3)."""
        b_t, s_t = self.thermal_terms(x)
        dt = self.delta_temperature(g)[:, None]
        u = np.einsum("kj,nkj->nk", self.gain(x), forces) * (1.0 + s_t * dt)
        quad = _monomials(u) @ self.k2(x).T
        out = self.get(x, "b") + self.bias_change(x, g.test) + b_t * dt + u + quad
        if self.curved(g):
            out = out + self.kappa(x) * _second_derivative(out, g.row_step)
        return out, u

    def _triad_jacobian(self, x, forces, u, g, pred):
        """d readings / d (triad unknowns): column names and (N, 3, c)."""
        test = g.test
        names = ["b"] + (["L"] if self.options.gain else [])
        names += ["K2"] if self.options.second_order != "none" else []
        names += ["bT", "sT"] if self.thermal else []
        names += [f"db:{test}"] if test in self.bias_tests else []
        names += ["kappa"] if self.curved(g) else []
        cols = self.layout.columns(names)
        jac = np.zeros((forces.shape[0], 3, len(cols)))
        jac[:, :, 0:3] = np.eye(3)
        c = 3
        # d reading_k / d u_i (N, 3, 3)
        chain = np.eye(3) + np.einsum("km,nmi->nki", self.k2(x), _monomial_slopes(u))
        dt = self.delta_temperature(g)
        scale = 1.0 + self.thermal_terms(x)[1] * dt[:, None]
        if self.options.gain:
            for m, (i, j) in enumerate(_SYM):
                du = np.zeros((forces.shape[0], 3))
                du[:, i] = forces[:, i, j]
                if i != j:
                    du[:, j] = forces[:, j, i]
                jac[:, :, c + m] = np.einsum("nki,ni->nk", chain, du * scale)
            c += 6
        mono = _monomials(u)
        if self.options.second_order == "full":
            for k in range(3):
                jac[:, k, c + 6 * k : c + 6 * k + 6] = mono
            c += 18
        elif self.options.second_order == "pendulous":
            for k in range(3):
                jac[:, k, c + 3 * k : c + 3 * k + 3] = mono[:, _PENDULOUS[k]]
            c += 9
        elif self.options.second_order == "axial":
            for k in range(3):
                jac[:, k, c + k] = mono[:, k]
            c += 3
        if self.thermal:
            unscaled = u / scale
            for k in range(3):
                jac[:, k, c + k] = dt
                jac[:, :, c + 3 + k] = chain[:, :, k] * (unscaled[:, k] * dt)[:, None]
            c += 6
        if test in self.bias_tests:
            jac[:, :, c : c + 3] = np.eye(3)
            c += 3
        if self.curved(g):
            # d/d kappa of (1 + kappa D^2) r is D^2 r, r the readings before
            # the curvature; D^2 of the readings after it differs by kappa
            # D^4 r, and the other columns' factor 1 + kappa D^2 is left
            # out: both are 1e-5 of what they correct.
            jac[:, :, c] = _second_derivative(pred, g.row_step)
        return cols, jac

    def _kinematic_names(self, g):
        # Another joint's line enters a test's rows only through that joint's
        # small deflection: its columns are left out there (they would move
        # the solution by that deflection times the residual, and the
        # covariance as little).
        # A joint's count offset enters the rows where it reads away from
        # its reference count: the tested joint's, and a held joint's that
        # deflects past a count.
        offsets = [f"dq{j}" for j in self.joints if np.any(g.off[:, j - 1] > 0)]
        if isinstance(g, _Static):
            return [f"dz{g.joint}", "f0"] + offsets
        names = [f"dz{g.joint}", f"dp{g.joint}", "f0"] + offsets
        names += ["d"] if self.options.percussion else []
        names += ["w"] if self.options.percussion_rotation else []
        names += ["tau"] if self.options.lag else []
        return names

    def evaluate(self, x, g, *, jacobian=True):
        """Residual rows (R, 3); with ``jacobian``, also the columns they
        depend on, their Jacobian (R, 3, c) and the unfiltered Jacobian at the
        model instants (for the white-noise bound)."""
        dynamic = isinstance(g, _Dynamic)
        motion = self.motion(g, self.tau(x)) if dynamic else None
        state = self.chain_state(x, g, motion)
        forces = self.state_force(x, g, state)
        pred, u = self.readings(x, forces, g)
        res = self._rows(g, g.y - pred)
        if not jacobian:
            return res, None, None, None
        cols, jac = self._triad_jacobian(x, forces, u, g, pred)
        kin_cols = self.layout.columns(self._kinematic_names(g))
        kin = np.empty((pred.shape[0], 3, len(kin_cols)))
        tau_col = self.layout.slices["tau"].start if self.options.lag else -1
        for m, c in enumerate(kin_cols):
            xp = x.copy()
            h = self.steps[c]
            xp[c] += h
            if c in self.chain_free:  # the chain's state stays: only f0 or the sensing points move
                forces_p = self.state_force(xp, g, state)
            else:
                forces_p = self.forces(xp, g, None if c == tau_col else motion)
            kin[:, :, m] = (self.readings(xp, forces_p, g)[0] - pred) / h
        raw = np.concatenate([jac, kin], axis=2)
        return res, cols + kin_cols, self._rows(g, raw), raw

    @staticmethod
    def _rows(g, a):
        """Rows of a group from per-instant values: a static group's as they
        are; a dynamic group's low-passed after the instants near rough
        places are zeroed (so nothing of them leaks into the rows kept)."""
        if isinstance(g, _Static):
            return a
        mask = g.keep.reshape((-1,) + (1,) * (a.ndim - 1))
        return sosfiltfilt(g.sos, np.where(mask, a, 0.0), axis=0)[g.rows]

    def priors(self):
        """(column, mean, std) of every unknown with a prior."""
        lay, opt = self.layout, self.options
        out = []
        if opt.percussion:
            out.append((lay.slices["d"].start, *self.d_prior))
        if opt.gain:
            out += [(c, 0.0, opt.gain_prior_std) for c in lay.columns(["L"])]
        if opt.second_order != "none":
            out += [(c, 0.0, opt.second_order_prior_std) for c in lay.columns(["K2"])]
        if opt.percussion_rotation:
            out += [(c, 0.0, opt.percussion_rotation_prior_std) for c in lay.columns(["w"])]
        if "kappa" in lay.slices:
            out.append((lay.slices["kappa"].start, 0.0, opt.response_curvature_prior_std))
        if self.thermal:
            out += [(c, 0.0, opt.thermal_bias_prior_std) for c in lay.columns(["bT"])]
            out += [(c, 0.0, opt.thermal_scale_prior_std) for c in lay.columns(["sT"])]
        # The arm is held anywhere within its reference counts
        # (docs/conventions.md): each count offset uniform over one count,
        # h / sqrt(12) about the count's middle (Problem.count_offsets).
        for j in self.joints:
            out.append((lay.slices[f"dq{j}"].start, 0.0, self.resolution[j - 1] / np.sqrt(12.0)))
        return out


def _prepare_static(campaign, rec, ref, cpr, windows=None):
    wins = windows if windows is not None else still_windows_of_test(campaign, rec)
    if not wins:
        return None
    dq, temp, off, samples = [], [], [], []
    for w in wins:
        js, je = np.searchsorted(rec.t_joints, [w.t_start, w.t_end])
        counts = rec.counts[js : max(je, js + 1)]
        c = counts.mean(axis=0)
        dq.append(2 * np.pi * (c - ref) / cpr)
        off.append(np.mean(counts != ref, axis=0))
        i0 = np.searchsorted(rec.t_accel, w.t_start, side="left")
        i1 = np.searchsorted(rec.t_accel, w.t_end, side="right")
        samples.append(rec.accel[i0:i1])
        if rec.temperature is None:
            temp.append(np.nan)
        else:
            ts, te = np.searchsorted(rec.t_accel, [w.t_start, w.t_end])
            temp.append(float(rec.temperature[ts : max(te, ts + 1)].mean()))
    # Window means free of the A/D converter's periodic error (dequantize).
    axes = [dequantized_window_means([s[:, k] for s in samples]) for k in range(3)]
    y = np.stack([m for m, _ in axes], axis=1)
    var = np.stack([v for _, v in axes], axis=1)
    return _Static(y, np.array(dq), var, np.array(temp), np.array(off), rec.name, rec.joint)


def _prepare_dynamic(rec, ref, cpr, options):
    ang = 2 * np.pi * (rec.counts - ref) / cpr
    tested = rec.joint - 1
    if np.ptp(rec.counts[:, tested]) == 0:
        return None

    def settings(i):
        return dict(window_s=options.smoothing_window_s, resolution_rad=2 * np.pi / cpr[i])

    m = smooth_joint_angle(rec.t_joints, ang[:, tested], **settings(tested))
    motions = []
    for i in range(ang.shape[1]):
        if i == tested:
            motions.append(m)
        elif np.ptp(rec.counts[:, i]) == 0:
            motions.append(None)
        elif options.held_joints == "response":
            motions.append(held_joint_motion(rec.t_joints, ang[:, i], m, **settings(i)))
        else:
            motions.append(smooth_joint_angle(rec.t_joints, ang[:, i], **settings(i)))
    ta = rec.t_accel
    fs = 1.0 / float(np.median(np.diff(ta)))
    step = max(1, int(round(fs / options.model_rate_hz)))
    rate = fs / step
    # Anti-alias the raw samples (cut-off at 40 % of the model rate), then
    # take every step-th: the model is evaluated at those instants.
    anti = butter(LOWPASS_ORDER, 0.4 * rate, fs=fs, output="sos")
    y = sosfiltfilt(anti, rec.accel, axis=0)[::step] if step > 1 else rec.accel.copy()
    t = ta[::step]
    inside = (t > m.t[0]) & (t < m.t[-1])
    t, y = t[inside], y[inside]
    if rec.temperature is None:
        temp = np.full(t.size, np.nan)
    else:
        temp = np.interp(t, ta, rec.temperature)
    sos = butter(LOWPASS_ORDER, options.lowpass_hz, fs=rate, output="sos")
    # Instants where the encoder smoothing misses the motion of any joint
    # (a held joint's ringing as much as the tested joint's start; and the
    # record's first and last half windows) are zeroed before the low-pass;
    # rows within one low-pass period of them are not compared (the
    # residual's own fast content, vibration and ringing, steps there).
    keep = np.ones(t.size, dtype=bool)
    for other in motions:
        if other is not None:
            keep &= np.interp(t, other.t, other.rough.astype(float)) == 0.0
    away = (rec.counts != ref).astype(float)
    off = np.stack([np.interp(t, rec.t_joints, away[:, i]) for i in range(away.shape[1])], axis=1)
    reach = max(1, int(round(rate / options.lowpass_hz)))
    rows = ~(maximum_filter1d((~keep).astype(np.uint8), 2 * reach + 1) > 0)
    if rows.sum() < 10:
        return None
    return _Dynamic(
        y=y,
        t=t,
        temp=temp,
        keep=keep,
        off=np.round(off),
        rows=rows,
        motions=motions,
        sos=sos,
        white_std=_dynamic_white_std(rec.accel),
        samples_per_row=float(step),
        row_step=float(step / fs),
        test=rec.name,
        joint=rec.joint,
    )


def _dynamic_white_std(accel):
    """Per axis (3,), m/s^2: the white noise of a dynamic test's readings
    (N, 3), at least their rounding error. A quiet triad behind a coarse
    converter sampled well above its filter's bandwidth holds one code for
    many samples, so the second differences' MAD (signal.white_noise_std)
    reads almost no noise; weighted by that, one axis of one test would
    outweigh the campaign and keep doing so through the variance
    components, which scale each test's weights by its own residuals."""
    floor = [quantisation_std(accel[:, k]) for k in range(accel.shape[1])]
    return np.maximum(white_noise_std(accel), floor)


def _robust_weights(wr, options):
    """IRLS weights of weighted residuals ``wr`` for the robust loss."""
    c = options.loss_scale
    a = np.abs(wr)
    if options.loss == "huber":
        return np.where(a <= c, 1.0, c / np.maximum(a, 1e-300))
    if options.loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + (a / c) ** 2)
    return np.ones_like(a)


def fit_campaign(campaign, start, options=None):
    """Fit all lines, the triad, d and the lag to a whole campaign.

    Parameters
    ----------
    campaign : Campaign
        As read by the campaign reader (docs/formats/campaign.md).
    start : dict
        Starting values: ``directions`` and ``points`` (dict joint -> (3,),
        unit and m, in S0; points for joints with a dynamic test), ``f0``
        (3,) m/s^2 in S0, ``lag`` s, ``d`` and ``d_std`` m (the campaign's
        prior); optionally ``windows``, test name -> its still windows
        (found again when absent).
    options : CampaignFitOptions, optional

    Returns
    -------
    CampaignFit
    """
    options = options or CampaignFitOptions()
    if options.loss not in ("linear", "huber", "soft_l1"):
        raise ValueError(f"unknown loss {options.loss!r}; expected linear, huber or soft_l1")
    if options.second_order not in (*_SECOND_ORDER_TERMS, "none"):
        raise ValueError(
            f"unknown second_order {options.second_order!r}; expected pendulous, full, axial "
            "or none"
        )
    window = options.local_noise_window_s
    if window is not None and not window > 0:
        raise ValueError(f"local_noise_window_s must be None or positive (s), got {window!r}")
    if options.held_joints not in ("readings", "response"):
        raise ValueError(
            f"unknown held_joints {options.held_joints!r}; expected readings or response"
        )
    if options.bias_change not in _BIAS_CHANGES:
        raise ValueError(
            f"unknown bias_change {options.bias_change!r}; expected {', '.join(_BIAS_CHANGES)}"
        )
    robot = campaign.robot
    cpr = np.asarray(robot.counts_per_revolution, dtype=float)
    ref = np.asarray(robot.reference_counts, dtype=float)
    statics = [
        g
        for rec in campaign.tests
        if rec.kind == "static" and rec.joint in start["directions"]
        for g in [_prepare_static(campaign, rec, ref, cpr, start.get("windows", {}).get(rec.name))]
        if g is not None
    ]
    joints = sorted({g.joint for g in statics})
    dynamics = [
        g
        for rec in campaign.tests
        if rec.kind == "dynamic" and rec.joint in joints and rec.joint in start["points"]
        for g in [_prepare_dynamic(rec, ref, cpr, options)]
        if g is not None
    ]
    dyn_joints = sorted({g.joint for g in dynamics})
    gravity = campaign.sensor.local_gravity_m_s2
    setup = (robot.joints, joints, dyn_joints, start, gravity, 2 * np.pi / cpr, statics, dynamics)
    if options.bias_change != "auto" or len(statics) < 2:
        auto = "dynamic" if options.bias_change == "auto" else options.bias_change
        return _solve(*setup, dataclasses.replace(options, bias_change=auto))[0]
    # A bias change of each static test where the data demand it: all of
    # them, unless together they are insignificant (then solved again from
    # where the first solution left the unknowns both have).
    fit, values = _solve(*setup, dataclasses.replace(options, bias_change="per-test"))
    if _static_bias_changes_significant(fit):
        return fit
    refit = _solve(*setup, dataclasses.replace(options, bias_change="dynamic"), values)[0]
    refit.static_bias_change_wald = fit.static_bias_change_wald
    return refit


#: Values of CampaignFitOptions.bias_change.
_BIAS_CHANGES = ("auto", "per-test", "dynamic", "none")

#: Significance level of the static tests' bias changes (assumption: 1 %).
BIAS_CHANGE_SIGNIFICANCE = 0.01


def _static_bias_changes_significant(fit):
    """Whether the static tests' bias changes of ``fit``, jointly, differ
    from zero at BIAS_CHANGE_SIGNIFICANCE."""
    wald, dof = fit.static_bias_change_wald
    return dof > 0 and wald > chi2.ppf(1.0 - BIAS_CHANGE_SIGNIFICANCE, dof)


def _solve(
    n_joints, joints, dyn_joints, start, gravity, resolution, statics, dynamics, options, warm=None
):
    """:func:`fit_campaign`'s problem for one choice of unknowns, solved from
    ``warm`` (unknown name -> values, and "sigma": each group's noise) where
    given: (CampaignFit, that dict of the solution)."""
    prob = _Problem(n_joints, joints, dyn_joints, start, options, gravity)
    prob.resolution = resolution
    x = prob.build(statics, dynamics)
    for name, sl in prob.layout.slices.items():
        if warm and name in warm:
            x[sl] = warm[name]
    statics = [
        dataclasses.replace(g, var=g.var + _quantisation_variance(prob, x, g, resolution))
        for g in statics
    ]
    groups = statics + dynamics
    sigma = {g.test: _white_sigma(g) for g in groups}
    sigma.update(warm["sigma"] if warm else {})
    robust = {g.test: np.ones_like(sigma[g.test]) for g in groups}
    iterations = 0
    # A warm start has its noise levels already: one round.
    for _round in range(1 if warm else options.weighting_rounds):
        x, it, converged = _gauss_newton(prob, groups, x, sigma, robust, options.max_iterations)
        iterations += it
        for g in groups:  # variance components: each group's noise from its residuals
            wr = prob.evaluate(x, g, jacobian=False)[0] / sigma[g.test]
            if options.loss != "linear":
                robust[g.test] = _robust_weights(wr, options)
            w = robust[g.test]
            scale = np.sqrt(np.sum(w * wr * wr, axis=0) / np.maximum(np.sum(w, axis=0), 1.0))
            sigma[g.test] = sigma[g.test] * np.maximum(scale, 1e-3)
    linear = {g.test: prob.evaluate(x, g) for g in groups}
    h, _, _, h_white = _normal_equations(prob, groups, x, sigma, robust, white=True, linear=linear)
    h_inv = _inverse(h)
    meat, inflation = _long_run_information(prob, groups, linear, sigma, robust, h_inv, options)
    cov = h_inv @ meat @ h_inv
    result = _result(prob, x, 0.5 * (cov + cov.T), _inverse(h_white), groups, inflation)
    result.iterations = iterations
    result.converged = converged
    result.static_bias_change_wald = _static_bias_change_wald(
        prob, x, result.covariance, statics[1:]
    )
    values = {name: x[sl].copy() for name, sl in prob.layout.slices.items()}
    return result, dict(values, sigma=sigma)


def _static_bias_change_wald(prob, x, cov, statics):
    """(Wald statistic, degrees of freedom) of the static tests' bias changes
    against zero, with their covariance ``cov`` (the sandwich: the noise's
    correlation counted); (0, 0) when they are not estimated."""
    idx = prob.layout.columns([f"db:{g.test}" for g in statics if g.test in prob.bias_tests])
    if not idx:
        return 0.0, 0
    db = x[idx]
    return float(db @ np.linalg.lstsq(cov[np.ix_(idx, idx)], db, rcond=None)[0]), len(idx)


def _quantisation_variance(prob, x, g, resolution_rad):
    """Variance (W, 3) that the encoders' quantisation adds to still-window
    means, (m/s^2)^2: within a window the counts do not change, so where a
    joint sits within its count (uniform over one count about the count
    offset, variance h^2 / 12, h in rad) does not average out; it moves the
    modelled gravity by dy/dq_j h_j. A joint at its reference reading sits
    at S0's angle and adds nothing."""
    base = prob.readings(x, prob.forces(x, g), g)[0]
    var = np.zeros_like(base)
    for j, h in enumerate(resolution_rad):
        if j + 1 not in prob.joints or not np.any(g.off[:, j]):
            continue  # not modelled, or never away from its reference reading: adds nothing
        moved = dataclasses.replace(g, dq=g.dq + np.eye(g.dq.shape[1])[j] * 1e-6)
        slope = (prob.readings(x, prob.forces(x, moved), moved)[0] - base) / 1e-6
        var += slope**2 * (h**2 / 12.0) * g.off[:, j, None]
    return var


def _white_sigma(g):
    """Initial row noise (R, 3): window means' scatter; filtered white noise."""
    if isinstance(g, _Static):
        return np.sqrt(np.maximum(g.var, 1e-12))
    impulse = np.zeros(g.t.size)
    impulse[g.t.size // 2] = 1.0
    gain = np.sqrt(np.sum(sosfiltfilt(g.sos, impulse) ** 2) / g.samples_per_row)
    return np.broadcast_to(np.maximum(g.white_std, 1e-6) * gain, (int(g.rows.sum()), 3)).copy()


#: Gauss-Newton stops when no unknown moves by more than this fraction of
#: its own standard deviation (assumption).
STEP_TOLERANCE = 1e-3

#: An undamped Gauss-Newton step within this fraction of every unknown's
#: standard deviation given the others (1 / sqrt(H_ii)) that raises the
#: cost is taken as the finite-difference Jacobian's limit: the fit ends
#: there (converged) instead of trying it again with more damping
#: (assumption).
STALL_TOLERANCE = 0.05


def _gauss_newton(prob, groups, x, sigma, robust, max_iterations):
    """Levenberg-damped Gauss-Newton: the solution, the steps taken and
    whether it converged (within ``max_iterations``)."""
    lam = 1e-6
    for it in range(1, max_iterations + 1):
        h, gvec, cost, _ = _normal_equations(prob, groups, x, sigma, robust)
        scale = np.sqrt(np.diag(h))
        undamped = -(_inverse(h) @ gvec)
        # An undamped step this small is tried alone: if it does not lower
        # the cost, x is at the minimum as far as the Jacobian tells.
        stall = np.max(np.abs(undamped) * scale) < STALL_TOLERANCE
        while True:
            step = undamped if stall else np.linalg.solve(h + lam * np.diag(np.diag(h)), -gvec)
            cost_new = _normal_equations(prob, groups, x + step, sigma, robust, jacobian=False)[2]
            if cost_new <= cost or lam > 1e6 or stall:
                break
            lam *= 10
        if cost_new > cost:  # no step lowers the cost: at its minimum
            return x, it, True
        x = x + step
        lam = max(lam / 10, 1e-9)
        if np.max(np.abs(step) * scale) < STEP_TOLERANCE:
            return x, it, True
    return x, max_iterations, False


def _inverse(h):
    try:
        return np.linalg.inv(h)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(h)


def _correlation_lags(g, options, e):
    """Lags (rows) over which a group's standardised residuals ``e`` (R, 3)
    are taken as correlated: a dynamic test's within
    ``correlation_window_s`` when it is given; otherwise, and in every
    static test, twice the lag after which the residuals' autocorrelation
    stays insignificant (:func:`flat_top_lags`), at most the whole group.
    Slow drifts (a triad's bias and temperature over a ten-minute static
    test, model errors that repeat with a dynamic test's motion) correlate
    rows far apart; a fixed window would count them as independent."""
    positions = _row_positions(g)
    if isinstance(g, _Dynamic) and options.correlation_window_s is not None:
        return max(1, int(round(options.correlation_window_s * options.model_rate_hz)))
    return flat_top_lags(e, positions, max(1, int(positions[-1])))


#: Politis's rule (Politis 2003, "Adaptive bandwidth choice", J. Nonparametric
#: Statistics 15, 517-533): the autocorrelation counts as insignificant below
#: c sqrt(log10(n) / n), c = 2, over K_n = max(5, sqrt(log10 n)) lags in a row.
POLITIS_C = 2.0
POLITIS_MIN_RUN = 5


def flat_top_lags(e, positions, max_lags):
    """Lags of the flat-top taper by Politis's empirical rule: 2 m, m the
    smallest lag after which every axis's autocorrelation of ``e`` (R, 3) on
    its grid ``positions`` (R,) stays below c sqrt(log10(R) / R) for
    K_R lags in a row, among the lags that pair at least half the rows
    (twice the last of those when it never does; Newey and West's
    4 (R/100)^(2/9) when they are too few to tell); at least 1, at most
    ``max_lags``."""
    n = positions.size
    top = int(min(max_lags + POLITIS_MIN_RUN, positions[-1]))
    if n < 4 or top < 1:
        return 1
    # Autocorrelation per pair of rows present, at the lags that pair at
    # least half the rows (beyond, a few pairs would decide).
    grid_e = _on_grid(e, positions)[:, :, None]
    present = _on_grid(np.ones((n, 1, 1)), positions)
    pairs = _lag_products(present, present, top)[:, 0, 0]
    top = int(np.flatnonzero(pairs >= 0.5 * n)[-1])
    acov = _lag_products(grid_e, grid_e, top)[:, [0, 1, 2], [0, 1, 2]] / pairs[: top + 1, None]
    rho = acov / np.maximum(acov[0], 1e-300)
    small = np.all(np.abs(rho) < POLITIS_C * np.sqrt(np.log10(n) / n), axis=1)
    run = max(POLITIS_MIN_RUN, int(np.ceil(np.sqrt(np.log10(n)))))
    if top < run + 1:
        # Too few lags to tell: Newey and West's rule, 4 (n / 100)^(2/9).
        return int(min(max(np.floor(4.0 * (n / 100.0) ** (2.0 / 9.0)), 1), max_lags))
    for m in range(0, top - run + 1):
        if np.all(small[m + 1 : m + 1 + run]):
            return int(min(max(2 * m, 1), max_lags))
    # Correlated as far as the rows tell: twice that far.
    return int(min(2 * top, max_lags))


def _row_positions(g):
    """Each residual row's place on the group's time grid (rows left out of
    a dynamic test leave gaps; a static test's windows follow each other)."""
    if isinstance(g, _Dynamic):
        return np.flatnonzero(g.rows)
    return np.arange(g.y.shape[0])


#: Rounds of the residual-correlation correction of :func:`long_run_meats`
#: (assumption: each takes the remaining bias down by the share of the
#: residuals' variance the fit takes, a few per cent to a few tens).
CORRELATION_ROUNDS = 4


@dataclass
class ResidualBlock:
    """One group of residual rows for :func:`long_run_meats`.

    cols: the unknowns (indices) its rows depend on; b (R, 3, c): its
    Jacobian rows, each divided by its row's noise standard deviation; e
    (R, 3): its standardised residuals (residual / noise standard deviation);
    positions (R,) int: each row's place on an evenly spaced grid
    (increasing; gaps allowed); lags: the longest lag, in grid steps, of the
    residuals' correlation; scale (R, 3) or None: the noise's local standard
    deviation relative to its block's, s (the noise is s times a stationary
    one; None: 1)."""

    cols: list
    b: np.ndarray
    e: np.ndarray
    positions: np.ndarray
    lags: int
    scale: np.ndarray | None = None


def flat_top_taper(lags):
    """Weights w(l), l = 0 .. lags, of the long-run covariance: 1 up to half
    the lags, then down to 0 at ``lags + 1`` in a straight line (the
    trapezoidal flat-top of Politis and Romano: it takes nothing off a
    correlation shorter than half the window, unlike Bartlett's; the meat
    it gives is made positive semi-definite afterwards)."""
    lag = np.arange(lags + 1, dtype=float)
    half = 0.5 * (lags + 1)
    return np.clip((lags + 1 - lag) / half, 0.0, 1.0)


def _on_grid(rows, positions):
    size = int(positions[-1]) + 1
    out = np.zeros((size,) + rows.shape[1:])
    out[positions] = rows
    return out


def _lag_products(x, z, lags):
    """out[l, k, j] = sum_t sum_a x[t, k, a] z[t + l, j, a], l = 0 .. lags,
    for grids x, z (size, 3, c) (by FFT, zero-padded: no wrap-around)."""
    nfft = next_fast_len(x.shape[0] + lags + 1)
    fx = np.fft.rfft(x, nfft, axis=0)
    fz = np.fft.rfft(z, nfft, axis=0)
    return np.fft.irfft(np.einsum("fka,fja->fkj", fx.conj(), fz), nfft, axis=0)[: lags + 1]


def _correlated(grid_b, tau):
    """T b on the grid (size, 3, c): T the stationary covariance whose
    cross-covariances at lags 0 .. L are tau (L + 1, 3, 3), tau[l, k, j] =
    cov(e[t, k], e[t + l, j]), zero beyond."""
    out = np.zeros_like(grid_b)
    for k in range(3):
        for j in range(3):
            # kernel[i] = cov(e[t, k], e[t + l, j]) at l = i - lags
            kernel = np.concatenate([tau[:0:-1, j, k], tau[:, k, j]])
            out[:, k, :] += fftconvolve(grid_b[:, j, :], kernel[::-1, None], mode="same", axes=0)
    return out


def _prepared_block(blk, h_inv):
    """:func:`long_run_meats`'s working arrays of one block on its grid: its
    Jacobian where the noise enters the unknowns (grid_b, s b) and where the
    fit's share shows in the residuals (grid_r, b / s), the rows present,
    the pairs of rows at each lag, the residuals' stationary part's lag
    products (rho), u = (b / s) H^-1 and the first tau."""
    n = blk.positions.size
    lags = int(min(blk.lags, blk.positions[-1]))
    if blk.scale is None:
        grid_b = grid_r = _on_grid(blk.b, blk.positions)
        eps = blk.e
    else:
        s = blk.scale
        grid_b = _on_grid(blk.b * s[:, :, None], blk.positions)
        grid_r = _on_grid(blk.b / s[:, :, None], blk.positions)
        # A scale taken from these residuals is large where they are by
        # chance, so e / s reads less than the noise; its mean square is
        # kept at e's (which it equals when s is the noise's own).
        eps = blk.e / s
        eps = eps * np.sqrt(np.mean(blk.e**2, axis=0) / np.maximum(np.mean(eps**2, axis=0), 1e-300))
    present = _on_grid(np.ones((n, 1, 1)), blk.positions)
    grid_e = _on_grid(eps, blk.positions)[:, :, None]
    pairs = _lag_products(present, present, lags)[:, 0, 0]  # rows t with t + l present
    pairs = np.maximum(pairs, 1.0)[:, None, None]
    rho = _lag_products(grid_e, grid_e, lags) / n
    u = np.einsum("tka,ab->tkb", grid_r, h_inv[np.ix_(blk.cols, blk.cols)])
    return dict(
        blk=blk,
        grid_b=grid_b,
        grid_r=grid_r,
        present=present,
        pairs=pairs,
        rho=rho,
        u=u,
        tau=rho * n / pairs,
    )


def long_run_meats(blocks, h_inv, prior_information):
    """The sandwich's meat from every block's residual correlation, corrected
    for what the fit takes from the residuals.

    Parameters
    ----------
    blocks : list of ResidualBlock
    h_inv : ndarray (c, c)
        Inverse of the information J^T W J + priors of all unknowns.
    prior_information : ndarray (c,)
        The priors' information 1 / std^2 on the diagonal (0: none).

    Returns
    -------
    meat : ndarray (c, c)
        sum over blocks of (s b)^T T (s b), T the block's stationary noise
        covariance with cross-covariances tau_kj(l) up to its lags,
        flat-top tapered (:func:`flat_top_taper`; made positive
        semi-definite), s its local noise scale, plus the priors'
        information.
    long_run_ratio : list of ndarray (3,)
        Per block and axis, sum_l w(l) tau_kk(l) / tau_kk(0): 1 for white
        noise, rows per independent one for correlated noise.

    The residuals' own cross-covariances rho_kj(l) = sum_t e[t, k] e[t + l,
    j] / R understate the noise's: the fit takes from them what its unknowns
    can explain, most of all for unknowns that only one block's rows see (a
    dynamic test's point and bias change, a static test's direction), whose
    scores sum to zero at the solution (which is also why a Newey-West sum
    over the scores would miss most of their variance). Their expectation is
    linear in the noise's covariance T: with u = b H^-1 and C the
    covariance of the unknowns, E[r r^T] = T - T b u^T - u b^T T + b C b^T.
    tau is the covariance for which that expectation gives the measured
    rho (a fixed point, ``CORRELATION_ROUNDS`` rounds, C updated with the
    meats), and the meat is computed with tau. With a local scale s the
    same holds for the stationary part e / s, with s b in place of b where
    the noise enters the unknowns and b / s where the fit's share shows.
    """
    prepared = [_prepared_block(blk, h_inv) for blk in blocks]

    def meat_of(tau_of):
        meat = np.diag(np.asarray(prior_information, dtype=float))
        ys = []
        for item in prepared:
            y = _correlated(item["grid_b"], tau_of(item)) * item["present"]
            m = np.einsum("tka,tkb->ab", item["grid_b"], y)
            meat[np.ix_(item["blk"].cols, item["blk"].cols)] += 0.5 * (m + m.T)
            ys.append(y)
        return meat, ys

    for _round in range(CORRELATION_ROUNDS):
        # The working noise covariance (tau up to the lags, untapered) and
        # the unknowns' covariance it gives ...
        meat, ys = meat_of(lambda item: item["tau"])
        cov = h_inv @ meat @ h_inv
        for item, y in zip(prepared, ys):
            blk, grid_r, tau = item["blk"], item["grid_r"], item["tau"]
            lags = tau.shape[0] - 1
            bc = np.einsum("tka,ab->tkb", grid_r, cov[np.ix_(blk.cols, blk.cols)])
            # ... what the fit takes from the residuals' lag products ...
            taken = (
                _lag_products(item["u"], y, lags)
                + _lag_products(y, item["u"], lags)
                - _lag_products(bc, grid_r, lags)
            )
            n = blk.positions.size
            expected = (tau * item["pairs"] - taken) / n
            # ... and tau moved until what it would leave is what was measured.
            item["tau"] = tau + (item["rho"] - expected) * n / item["pairs"]
    for item in prepared:
        item["taper"] = flat_top_taper(item["tau"].shape[0] - 1)[:, None, None]
    meat, _ = meat_of(lambda item: item["taper"] * item["tau"])
    ratios = []
    for item in prepared:
        tapered = item["taper"] * item["tau"]
        diag = tapered[0, [0, 1, 2], [0, 1, 2]]
        lr = diag + 2.0 * np.sum(tapered[1:, [0, 1, 2], [0, 1, 2]], axis=0)
        ratios.append(np.maximum(lr / np.maximum(diag, 1e-300), 1e-3))
    # A tau off positive-definiteness by its estimate's noise: no negative variance.
    vals, vecs = np.linalg.eigh(0.5 * (meat + meat.T))
    return (vecs * np.maximum(vals, 0.0)) @ vecs.T, ratios


def _long_run_information(prob, groups, linear, sigma, robust, h_inv, options):
    """The sandwich's meat (:func:`long_run_meats`) of every group's residual
    rows, priors counted as they are; and each group's long-run ratio per axis."""
    blocks = []
    for g in groups:
        res, cols, jac, _ = linear[g.test]
        root = np.sqrt(robust[g.test]) / sigma[g.test]
        e = res * root
        scale = _local_noise_scale(g, e, options)
        blocks.append(
            ResidualBlock(
                cols=list(cols),
                b=jac * root[:, :, None],
                e=e,
                positions=_row_positions(g),
                lags=_correlation_lags(g, options, e if scale is None else e / scale),
                scale=scale,
            )
        )
    prior = np.zeros(prob.layout.size)
    for c, _mean, std in prob.priors():
        prior[c] += 1.0 / std**2
    meat, ratios = long_run_meats(blocks, h_inv, prior)
    return meat, {g.test: r for g, r in zip(groups, ratios)}


#: Smallest local noise scale, relative to the test's (assumption: a tenth,
#: so that e / s stays bounded on a stretch with almost no residual).
LOCAL_NOISE_FLOOR = 0.1


def _local_noise_scale(g, e, options):
    """A dynamic test's :func:`local_noise_scale` over
    ``local_noise_window_s``; None for a static test or when the option is
    off."""
    if not isinstance(g, _Dynamic) or options.local_noise_window_s is None:
        return None
    width = max(1, int(round(options.local_noise_window_s / g.row_step)))
    return local_noise_scale(e, _row_positions(g), width)


def local_noise_scale(e, positions, width):
    """The noise's standard deviation about each row relative to the
    block's, s (R, 3): the root of the standardised residuals' ``e`` (R, 3)
    mean square over ``width`` grid steps about the row (rows at
    ``positions`` (R,), increasing grid steps; gaps allowed), divided by its
    mean over the rows, at least LOCAL_NOISE_FLOOR. A dynamic test's
    residual grows with the motion (vibration, the encoders' smoothing of
    fast joints, held joints' quantised readings), where the rows that fix
    the point lie: a stationary noise would spread it over the rest."""
    box = np.ones(width) / width
    present = _on_grid(np.ones((positions.size, 1)), positions)
    square = _on_grid(e * e, positions)
    total = fftconvolve(square, box[:, None], mode="same", axes=0)[positions]
    count = fftconvolve(present, box[:, None], mode="same", axes=0)[positions]
    local = np.maximum(total, 0.0) / np.maximum(count, 1e-12)
    local /= np.maximum(np.mean(local, axis=0), 1e-300)
    return np.sqrt(np.maximum(local, LOCAL_NOISE_FLOOR**2))


def _weighted_gram(jac, w):
    """sum over rows r and axes k of w[r, k] jac[r, k, a] jac[r, k, b]: (c, c)."""
    flat = jac.reshape(-1, jac.shape[2])
    return (flat * np.ravel(w)[:, None]).T @ flat


def _normal_equations(prob, groups, x, sigma, robust, *, jacobian=True, white=False, linear=None):
    """J^T W J, -J^T W r, the cost; with ``white``, also the white-noise
    information of the unfiltered samples. ``linear`` (test -> the output of
    ``prob.evaluate``) reuses residuals and Jacobians already evaluated at x."""
    size = prob.layout.size
    h = np.zeros((size, size))
    h_white = np.zeros((size, size)) if white else None
    gvec = np.zeros(size)
    cost = 0.0
    for g in groups:
        if linear is not None:
            res, cols, jac, raw = linear[g.test]
        else:
            res, cols, jac, raw = prob.evaluate(x, g, jacobian=jacobian)
        w = robust[g.test] / sigma[g.test] ** 2
        cost += float(np.sum(w * res * res))
        if not jacobian:
            continue
        idx = np.ix_(cols, cols)
        h[idx] += _weighted_gram(jac, w)
        gvec[cols] -= jac.reshape(-1, len(cols)).T @ (w * res).ravel()
        if white:
            if isinstance(g, _Static):
                h_white[idx] += _weighted_gram(raw, 1.0 / g.var)
            else:
                ww = g.samples_per_row / np.maximum(g.white_std, 1e-6) ** 2
                h_white[idx] += _weighted_gram(raw, np.broadcast_to(ww, raw.shape[:2]))
    for c, mean, std in prob.priors():
        r = (mean - x[c]) / std
        cost += r * r
        h[c, c] += 1.0 / std**2
        gvec[c] -= r / std
        if white:
            h_white[c, c] += 1.0 / std**2
    return h, gvec, cost, h_white


def _line_jacobians(prob, x, j):
    """Direction and nearest point of joint j's line, and their Jacobians (3, size)."""
    size = prob.layout.size

    def line(xx):
        dirs, pts = prob.lines(xx)
        z, p = dirs[j - 1], pts[j - 1]
        return z, p - (p @ z) * z

    z0, p0 = line(x)
    gz, gp = np.zeros((3, size)), np.zeros((3, size))
    for c in prob.layout.columns([f"dz{j}", f"dp{j}"]):
        xp = x.copy()
        xp[c] += 1e-7
        z1, p1 = line(xp)
        gz[:, c] = (z1 - z0) / 1e-7
        gp[:, c] = (p1 - p0) / 1e-7
    return z0, p0, gz, gp


#: Unknowns grouped for the report's "dominant error source".
_SOURCES = {
    "triad gain": ["L"],
    "triad bias": ["b"],
    "triad second order": ["K2"],
    "triad temperature": ["bT", "sT"],
    "percussion offset d": ["d"],
    "centres of percussion's rotation w": ["w"],
    "lag": ["tau"],
    "triad response curvature": ["kappa"],
    "gravity direction": ["f0"],
}


def _dominant(cov, crlb, g, groups_idx):
    """Which unknown group adds most to g cov g^T, or the residual's correlation."""
    total = float(np.trace(g @ cov @ g.T))
    if not total > 0:
        return "none"
    best, share = "white noise", float(np.trace(g @ crlb @ g.T)) / total
    for label, idx in groups_idx.items():
        if not idx:
            continue
        rest = np.setdiff1d(np.arange(cov.shape[0]), idx)
        c_ri = cov[np.ix_(rest, idx)]
        cond = cov[np.ix_(rest, rest)] - c_ri @ np.linalg.solve(cov[np.ix_(idx, idx)], c_ri.T)
        part = 1.0 - float(np.trace(g[:, rest] @ cond @ g[:, rest].T)) / total
        if part > share:
            best, share = label, part
    excess = 1.0 - float(np.trace(g @ crlb @ g.T)) / total
    if excess > share:
        best, share = "noise beyond white (vibration, encoder, unmodelled motion)", excess
    return f"{best} ({100 * share:.0f} % of the variance)"


def _result(prob, x, cov, crlb, groups, inflation):
    lay = prob.layout
    groups_idx = {label: lay.columns(keys) for label, keys in _SOURCES.items()}
    groups_idx["bias changes"] = lay.columns([k for k in lay.slices if k.startswith("db:")])
    out = {k: {} for k in ("directions", "points", "direction_cov", "point_cov")}
    out.update({k: {} for k in ("direction_crlb", "point_crlb", "dominant_source")})
    for j in prob.joints:
        z, p, gz, gp = _line_jacobians(prob, x, j)
        out["directions"][j] = z
        out["direction_cov"][j] = gz @ cov @ gz.T
        out["direction_crlb"][j] = gz @ crlb @ gz.T
        g = gz
        if j in prob.dyn_joints:
            out["points"][j] = p
            out["point_cov"][j] = gp @ cov @ gp.T
            out["point_crlb"][j] = gp @ crlb @ gp.T
            g = gp
        out["dominant_source"][j] = _dominant(cov, crlb, g, groups_idx)
    residual_rms = {}
    for g in groups:
        res = prob.evaluate(x, g, jacobian=False)[0]
        residual_rms[g.test] = np.sqrt(np.mean(res * res, axis=0))

    def std_of(key):
        return (
            float(np.sqrt(cov[lay.slices[key].start][lay.slices[key].start]))
            if key in lay.slices
            else 0.0
        )

    return CampaignFit(
        joints=list(prob.joints),
        f0=prob.f0(x),
        bias=prob.get(x, "b").copy(),
        gain=prob.gain(x),
        second_order=np.array(prob.k2(x), dtype=float),
        percussion_offset_m=prob.d(x),
        percussion_offset_std_m=std_of("d"),
        lag_s=prob.tau(x),
        lag_std_s=std_of("tau"),
        response_curvature_s2=prob.kappa(x),
        response_curvature_std_s2=std_of("kappa"),
        bias_changes={t: prob.bias_change(x, t).copy() for t in prob.bias_tests},
        residual_rms=residual_rms,
        correlation_inflation=inflation,
        covariance=cov,
        names=lay.names(),
        thermal_bias=np.array(prob.thermal_terms(x)[0], dtype=float),
        thermal_scale=np.array(prob.thermal_terms(x)[1], dtype=float),
        reference_temperature=prob.reference_temperature,
        percussion_rotation=(
            np.array(prob.get(x, "w"), dtype=float) if "w" in lay.slices else np.zeros(3)
        ),
        count_offsets={j: float(prob.get(x, f"dq{j}")[0]) for j in prob.joints},
        count_offset_std={j: std_of(f"dq{j}") for j in prob.joints},
        **out,
    )


def starting_values(campaign, estimates):
    """Starting values of :func:`fit_campaign` from per-joint estimates.

    Parameters
    ----------
    campaign : Campaign
    estimates : list of JointEstimate
        Per-joint lines (``triadcal.identification.identify``), S0; where a static
        fit tells no axis (its static model's std above STATIC_AXIS_UNTOLD_RAD), the joint's
        line from its dynamic test (:mod:`triadcal.identification.per_joint.dynamic_axis`).

    Returns
    -------
    dict
        As :func:`fit_campaign` takes it.
    """
    f0 = np.mean([e.static_model.predict(np.array([0.0]))[0] for e in estimates], axis=0)
    directions = {e.joint: e.direction for e in estimates}
    points = {e.joint: e.point for e in estimates}
    for e in estimates:
        # An axis the static test cannot tell (vertical, or nearly: gravity
        # hardly turns about it) starts from its dynamic test instead.
        if e.static_model.std_rad > STATIC_AXIS_UNTOLD_RAD:
            line = line_from_dynamic_test(campaign, e.joint)
            if line is not None:
                directions[e.joint], points[e.joint] = line
    return dict(
        directions=directions,
        points=points,
        f0=f0,
        lag=float(np.mean([e.centre.delay_s for e in estimates])),
        d=campaign.sensor.percussion_offset_m,
        d_std=campaign.sensor.percussion_offset_std_m,
        windows={campaign.test(e.joint, "static").name: e.windows for e in estimates},
    )
