"""Attitude (φ, θ) reconstructed from the measured body rates.

Step 2 of the AUV-aware model (``docs/theory/auv-model.md``).

The restoring moments of an AUV act through roll φ and pitch θ, which the body-velocity
outputs y = [u v w p q r] do not contain.  They follow from the rates by the Euler
kinematics (Fossen 2021, eq. 2.29, the first two rows of T(Θ))

    φ̇ = p + (q sin φ + r cos φ) tan θ,      θ̇ = q cos φ − r sin φ,

integrated from the start attitude (rest: φ̂ = θ̂ = 0) with 5 forward-Euler sub-steps per
sample, the rates interpolated linearly at the sub-step midpoints, |cos θ| clamped at 1e-3.
An optional leak φ̂ ← φ̂ exp(−dt/τ_φ) per sample bounds the drift of the roll integral under
noise (θ is not leaked).  The same kernel runs inside the model's simulation, on the
simulated rates.

The start attitude of a run recorded under way (a piece cut from a longer log, a dive
begun at an angle) is not measured either.  The rates fix (φ̂, θ̂) only up to it, and the
restoring forces of a submerged vehicle, g(η) with the terms (W − B) sin θ,
(W − B) cos θ sin φ, z_g W cos θ sin φ and z_g W sin θ (Fossen 2011, *Handbook of Marine
Craft Hydrodynamics and Motion Control*, §4.1, eq. 4.6), act through the absolute angles.
A wrong start therefore biases every restoring term of the run.  The start is estimated as
a two-parameter nuisance per run, (φ0, θ0), by least squares on the residual of the
equations that carry those forces (v, w, p, q):

* in the identification (:func:`fit_start_attitudes`), jointly with the regression by
  variable projection: the regression on the other features is projected out once
  (Frisch–Waugh), and for each trial start the attitude block's ridge fit on what is left
  gives the residual (Golub & Pereyra 1973, separable nonlinear least squares);
* in a free run from measured data (:func:`fit_start_attitude`), on the one-step residual
  of the fitted model over the measured window.

A run that starts at rest keeps φ0 = θ0 = 0 (it floats level), which also fixes the
reference of the others; with none at rest the first run is the reference.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError, as_matrix, check_positive

__all__ = [
    "RESTORING_OUTPUTS",
    "START_BOUND",
    "SUBSTEPS",
    "Kinematics",
    "attitude_step",
    "complementary_attitude",
    "euler_attitude",
    "fit_start_attitude",
    "fit_start_attitudes",
    "leak_factor",
    "restoring_terms",
    "start_attitude_paths",
]

#: forward-Euler sub-steps per sample (step 2)
SUBSTEPS = 5
#: clamp of |cos θ| in tan θ (step 2)
COS_MIN = 1e-3


@njit
def _kin(phi, theta, p, q, r):
    """Euler kinematics: (φ̇, θ̇) = (p + (q sin φ + r cos φ) tan θ, q cos φ − r sin φ)."""
    s, c = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < COS_MIN:  # clamp |cos θ| >= 1e-3 (step 2)
        ct = COS_MIN if ct >= 0 else -COS_MIN
    return p + (q * s + r * c) * math.sin(theta) / ct, q * c - r * s


@njit
def attitude_step(phi, theta, p0, q0, r0, p1, q1, r1, dt, substeps, leak, midpoint):
    """Advance (φ, θ) over one sample from the rates at k (p0, q0, r0) to k+1 (p1, q1, r1).

    ``substeps`` equal sub-steps with the rates interpolated linearly in time; forward Euler
    at the sub-step midpoint rates (``midpoint=False``, the literal step 2) or the
    explicit midpoint rule (``midpoint=True``, second order).  ``leak`` is the per-sample
    factor exp(−dt/τ_φ) applied to φ after the step (1: none).  Returns the new (φ, θ).
    """
    h = dt / substeps
    for i in range(substeps):
        f = (i + 0.5) / substeps  # rates interpolated at the sub-step midpoint
        pm, qm, rm = p0 + f * (p1 - p0), q0 + f * (q1 - q0), r0 + f * (r1 - r0)
        if midpoint:
            f0 = i / substeps
            a, b = _kin(phi, theta, p0 + f0 * (p1 - p0), q0 + f0 * (q1 - q0),
                        r0 + f0 * (r1 - r0))
            dphi, dth = _kin(phi + 0.5 * h * a, theta + 0.5 * h * b, pm, qm, rm)
        else:
            dphi, dth = _kin(phi, theta, pm, qm, rm)
        phi = phi + h * dphi
        theta = theta + h * dth
    return phi * leak, theta  # roll leak φ ← φ e^{−dt/τ_φ} (noise mode)


@njit
def _attitude_series(rates, dt, substeps, leak, midpoint, phi0, theta0, out):
    n = rates.shape[0]
    phi, theta = phi0, theta0
    if n == 0:
        return
    out[0, 0] = phi
    out[0, 1] = theta
    for k in range(n - 1):
        phi, theta = attitude_step(phi, theta, rates[k, 0], rates[k, 1], rates[k, 2],
                                   rates[k + 1, 0], rates[k + 1, 1], rates[k + 1, 2], dt,
                                   substeps, leak, midpoint)
        out[k + 1, 0] = phi
        out[k + 1, 1] = theta


class Kinematics(NamedTuple):
    """The sub-step settings of :func:`attitude_step` as one kernel argument.

    Attributes
    ----------
    dt : float
        Sample time (s).
    substeps : int
        Sub-steps per sample.
    leak : float
        Per-sample roll-leak factor (:func:`leak_factor`; 1.0: none).
    midpoint : bool
        Explicit midpoint rule (else forward Euler).
    """

    dt: float
    substeps: int
    leak: float
    midpoint: bool

    @classmethod
    def of(cls, dt: float, roll_leak: float | None, midpoint: bool) -> Kinematics:
        """The settings for sample time ``dt``, a roll-leak time constant (None: no leak) and
        the sub-step rule, with :data:`SUBSTEPS` sub-steps."""
        return cls(dt, SUBSTEPS, leak_factor(dt, roll_leak), bool(midpoint))


def leak_factor(dt: float, tau: float | None) -> float:
    """Per-sample roll-leak factor exp(−dt/τ_φ); 1.0 when ``tau`` is None (no leak).

    >>> leak_factor(0.1, None), round(leak_factor(0.1, 5.0), 6)
    (1.0, 0.980199)
    """
    if tau is None:
        return 1.0
    return float(np.exp(-dt / check_positive("roll_leak", tau)))


def euler_attitude(rates, dt, roll_leak=None, substeps=SUBSTEPS, phi0=0.0, theta0=0.0,
                   midpoint=True):
    """Roll and pitch reconstructed from body rates by the Euler kinematics (step 2).

    Parameters
    ----------
    rates : array_like, shape (n_samples, 3)
        Body rates [p, q, r] in rad/s.
    dt : float
        Sample time (s).
    roll_leak : float, optional
        Leak time constant τ_φ (s) of the roll integral; None: no leak.
    substeps : int
        Forward-Euler sub-steps per sample.
    phi0, theta0 : float
        Attitude at sample 0 (default rest).

    Returns
    -------
    ndarray, shape (n_samples, 2)
        [φ̂, θ̂] in rad; row k uses the rates up to sample k.

    Examples
    --------
    >>> import numpy as np
    >>> rates = np.tile([0.0, 0.1, 0.0], (11, 1))          # pure pitch rate 0.1 rad/s
    >>> float(euler_attitude(rates, 0.1)[-1, 1].round(12))  # θ after 1 s
    0.1
    """
    rates = as_matrix("rates", rates, 3, min_rows=1)
    dt = check_positive("dt", dt)
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise InputError(f"substeps must be a positive integer, got {substeps!r}")
    out = np.empty((rates.shape[0], 2))
    _attitude_series(np.ascontiguousarray(rates), dt, int(substeps),
                     leak_factor(dt, roll_leak), bool(midpoint), float(phi0), float(theta0), out)
    return out


def complementary_attitude(att_meas, att_model, dt, tau):
    """Complementary attitude estimate: high frequencies from the measured rates, low
    frequencies from a model (step 2b of ``docs/theory/auv-model.md``).

    Integrating measured rates carrying white noise of std σ gives an attitude whose error
    is a random walk, of std σ dt √k after k samples: over a long record it grows as large
    as the attitude itself.  A complementary filter (Higgins 1975, "A comparison of
    complementary and Kalman filtering", IEEE Trans. Aerosp. Electron. Syst. 11(3);
    Mahony, Hamel & Pflimlin 2008, IEEE Trans. Autom. Control 53(5)) keeps the rate
    integral above the crossover 1/(2πτ) and takes the slow part from another source,
    here the attitude of the lifted model's own free run (noise-free, but with the
    model's error):

        â = a_model + HP_τ(a_meas − a_model),   HP_τ = 1 − LP_τ,

    LP_τ the first-order low-pass exp(−dt/τ) run forward and backward (zero phase, for a
    recorded window).  The random walk is left with the std σ dt √(τ/(2 dt)) of its
    high-pass, independent of the record length.

    Parameters
    ----------
    att_meas : array_like, shape (n_samples, 2)
        [φ̂, θ̂] integrated from the measured rates (:func:`euler_attitude`).
    att_model : array_like, shape (n_samples, 2)
        [φ, θ] of a model's free run over the same samples.
    dt : float
    tau : float
        Crossover time constant (s).

    Returns
    -------
    ndarray, shape (n_samples, 2)

    Examples
    --------
    A constant offset of the measured attitude (drift) is removed, a fast motion the
    model lacks is kept:

    >>> t = np.arange(2000) * 0.1
    >>> true = np.column_stack([0.1 * np.sin(t), np.zeros_like(t)])
    >>> est = complementary_attitude(true + 0.3, np.zeros_like(true), 0.1, 2.0)
    >>> bool(np.abs(est[200:-200] - true[200:-200]).max() < 0.03)
    True
    """
    from scipy.signal import filtfilt

    att_meas = as_matrix("att_meas", att_meas, 2, min_rows=2)
    att_model = as_matrix("att_model", att_model, 2, min_rows=2)
    if att_meas.shape != att_model.shape:
        raise InputError(f"att_meas {att_meas.shape} and att_model {att_model.shape} must have "
                         "the same shape")
    dt, tau = check_positive("dt", dt), check_positive("tau", tau)
    a = math.exp(-dt / tau)
    e = att_meas - att_model
    pad = min(e.shape[0] - 1, int(3 * tau / dt))
    low = filtfilt([1.0 - a], [1.0, -a], e, axis=0, padtype="odd", padlen=pad)
    return att_model + e - low  # â = a_model + HP_τ(a_meas − a_model)


# ---------------------------------------------------------------------- the start attitude
#: outputs [u v w p q r] whose equations carry the restoring forces: v, w, p, q
RESTORING_OUTPUTS = (1, 2, 3, 4)
#: largest |φ0|, |θ0| searched for a run's start attitude (rad, 60°)
START_BOUND = math.radians(60.0)
#: a window whose residual at the zero start is below this everywhere is reproduced
#: exactly from it (rounding level of the residuals, scaled by the output ranges)
EXACT_RESIDUAL = 1e-10
#: largest change of a start angle in one Levenberg–Marquardt step (rad, about 3°): the
#: residual is flat far from the start (the restoring terms saturate in the fit), and a
#: long first step would land on that plateau
MAX_STEP = 0.05


def restoring_terms(att):
    """The attitude block [φ, θ, sin θ, cos θ, cos θ sin φ] of the lifting (unscaled).

    The terms through which the restoring forces g(η) of a submerged vehicle act
    (Fossen 2011, §4.1, eq. 4.6), as the lifted model's attitude block holds them.

    Parameters
    ----------
    att : ndarray, shape (n_samples, 2)
        [φ, θ] in rad.

    Returns
    -------
    ndarray, shape (n_samples, 5)

    Examples
    --------
    >>> restoring_terms(np.array([[0.0, 0.0]])).tolist()
    [[0.0, 0.0, 0.0, 1.0, 0.0]]
    """
    phi, th = att[:, 0], att[:, 1]
    return np.column_stack([phi, th, np.sin(th), np.cos(th), np.cos(th) * np.sin(phi)])


def start_attitude_paths(rates, dt, starts, roll_leak=None, midpoint=True):
    """The attitude of each run integrated from its own start (:func:`euler_attitude`).

    Parameters
    ----------
    rates : list of ndarray, shape (n_i, 3)
        Measured [p, q, r] of each run (rad/s).
    dt : float
    starts : array_like, shape (n_runs, 2)
        (φ0, θ0) of each run (rad).
    roll_leak : float, optional
    midpoint : bool

    Returns
    -------
    list of ndarray, shape (n_i, 2)
    """
    starts = np.asarray(starts, dtype=float).reshape(len(rates), 2)
    return [euler_attitude(r, dt, roll_leak, phi0=s[0], theta0=s[1], midpoint=midpoint)
            for r, s in zip(rates, starts, strict=True)]


def _block_terms(rates, dt, starts, scale, roll_leak, midpoint):
    """Each run's attitude block over its regression rows (all samples but the last),
    integrated from ``starts`` and divided by ``scale``."""
    paths = start_attitude_paths(rates, dt, starts, roll_leak, midpoint)
    return [restoring_terms(p[:-1]) / scale for p in paths]


def _pinv_sym(G, rtol=1e-12):
    """Pseudo-inverse of a symmetric positive semi-definite matrix (eigenvalues below
    ``rtol`` times the largest dropped): a block column may vanish (a run without roll)."""
    w, V = np.linalg.eigh(G)
    keep = w > rtol * max(float(w[-1]), 1e-300)
    return (V[:, keep] / w[keep]) @ V[:, keep].T


class _Regression(NamedTuple):
    """The penalised regression Y ≈ [Φ0, R] Θ for one trial set of starts, with the block
    (Schur-complement) form of its Gram inverse."""

    f: float  # min_Θ ‖Y − [Φ0 R]Θ‖² + Θᵀ Λ Θ
    theta0: np.ndarray  # (d0, l)
    theta_r: np.ndarray  # (5, l)
    K: np.ndarray  # G00⁻¹ G0r, (d0, 5)
    Sinv: np.ndarray  # (Grr − G0rᵀ G00⁻¹ G0r)⁺, (5, 5)


class _FixedPart(NamedTuple):
    """What does not change with the starts: Φ0 and Y by run, G00⁻¹, Φ0ᵀY, YᵀY, Λ_R."""

    P0: list
    Y: list
    G00inv: np.ndarray
    b0: np.ndarray
    yy: float
    pen_r: np.ndarray


def _solve_blocks(fx, R):
    """The penalised regression on [Φ0, R] for the trial blocks R (one per run), in Gram form
    (d × d matrices and one pass over the rows)."""
    G0r = sum(p.T @ r for p, r in zip(fx.P0, R, strict=True))
    Grr = sum(r.T @ r for r in R) + np.diag(fx.pen_r)
    br = sum(r.T @ y for r, y in zip(R, fx.Y, strict=True))
    K = fx.G00inv @ G0r
    Sinv = _pinv_sym(Grr - G0r.T @ K)
    theta_r = Sinv @ (br - K.T @ fx.b0)  # block elimination of Θ0
    theta0 = fx.G00inv @ fx.b0 - K @ theta_r
    f = fx.yy - float(np.sum(fx.b0 * theta0) + np.sum(br * theta_r))  # YᵀY − bᵀΘ
    return _Regression(f, theta0, theta_r, K, Sinv)


def _gram_inverse_apply(fx, reg, w0, wr):
    """G⁻¹ [w0; wr] by blocks: z_R = S⁺ (wr − Kᵀ w0), z_0 = G00⁻¹ w0 − K z_R."""
    zr = reg.Sinv @ (wr - reg.K.T @ w0)
    return fx.G00inv @ w0 - reg.K @ zr, zr


def fit_start_attitudes(rates, dt, Phi0, Y, free, penalty=None, ridge=0.0, roll_leak=None,
                        midpoint=True, bound=START_BOUND, max_iter=50):
    """Start attitude (φ0, θ0) of each run, jointly with the lifted regression.

    Variable projection (Golub & Pereyra 1973) on the ridge regression
    Y ≈ [Φ0, R(φ̂, θ̂)] Θ, R the attitude block (:func:`restoring_terms`) of the attitude
    integrated from each run's start (:func:`start_attitude_paths`): for a trial set of
    starts, Θ is eliminated (its penalised least-squares solution, in Gram form), which
    leaves f(starts) = min_Θ ‖Y − [Φ0 R]Θ‖² + Θᵀ Λ Θ to minimise over the starts of the
    runs in ``free`` (the others stay 0).  Levenberg–Marquardt from 0 with Kaufman's
    Jacobian J_a = −P (∂R/∂x_a) Θ_R (its gradient −2⟨∂R/∂x_a Θ_R, r⟩ is f's; ∂R/∂x_a by a
    finite difference of run a's own path), each step at most :data:`MAX_STEP` per angle
    and held inside ±``bound``.

    Parameters
    ----------
    rates : list of ndarray, shape (n_i, 3)
        Measured [p, q, r] of each run (rad/s).
    dt : float
    Phi0 : ndarray, shape (N, d0)
        The regressors without the attitude block, the rows k = 0..n_i − 2 of each run
        stacked (N = Σ (n_i − 1)).
    Y : ndarray, shape (N, l)
        The targets of those rows (the restoring equations' outputs, scaled).
    free : sequence of int
        Runs whose start is estimated.
    penalty : ndarray, shape (d0,), optional
        Ridge diagonal on Φ0's columns (default none).
    ridge : float
        Ridge weight λ on the attitude block (penalty λN on its columns, each scaled by its
        standard deviation at the zero start).  Default 0: a ridge there pulls the starts
        toward the zero start, and on REMUS pieces the regression's own λ biases θ0
        enough to spoil the roll free run (``tests/test_auv_experiments.py``).
    roll_leak : float, optional
    midpoint : bool
    bound : float
        |φ0|, |θ0| ≤ bound (rad).
    max_iter : int

    Returns
    -------
    starts : ndarray, shape (n_runs, 2)
        (φ0, θ0) in rad (0 for the runs not in ``free``).
    info : dict
        ``rss0``/``rss``: f at the zero start and at the estimate; ``iterations``.

    Examples
    --------
    A pitch-rate equation q(k+1) = 0.9 q(k) − 0.05 sin θ(k) + drive(k): the second run
    starts at θ0 = 0.2 rad, which its rates alone do not tell.

    >>> runs, targets, rows = [], [], []
    >>> for th0 in (0.0, 0.2):
    ...     q = np.zeros(400); th = np.zeros(400); th[0] = th0
    ...     drive = 0.02 * np.sin(np.arange(400) / 15.0)
    ...     for k in range(399):
    ...         q[k + 1] = 0.9 * q[k] - 0.05 * np.sin(th[k]) + drive[k]
    ...         th[k + 1] = th[k] + 0.1 * 0.5 * (q[k] + q[k + 1])
    ...     runs.append(np.column_stack([np.zeros(400), q, np.zeros(400)]))
    ...     rows.append(np.column_stack([q[:-1], drive[:-1], np.ones(399)]))
    ...     targets.append(q[1:, None])
    >>> s, _ = fit_start_attitudes(runs, 0.1, np.vstack(rows), np.vstack(targets), [1],
    ...                            ridge=0.0)
    >>> round(float(s[1, 1]), 4)
    0.2
    """
    free = [int(i) for i in free]
    n_runs = len(rates)
    lengths = [r.shape[0] - 1 for r in rates]
    if sum(lengths) != Phi0.shape[0] or Y.shape[0] != Phi0.shape[0]:
        raise InputError(f"the regression has {Phi0.shape[0]} rows and {Y.shape[0]} targets, "
                         f"the runs {sum(lengths)}: one row per sample but the last of each")
    Y = Y.reshape(Y.shape[0], -1)
    cuts = np.cumsum([0] + lengths)
    d0, n = Phi0.shape[1], Phi0.shape[0]
    pen0 = np.zeros(d0) if penalty is None else np.asarray(penalty, dtype=float)
    fx = _FixedPart([Phi0[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)],
                    [Y[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)],
                    _pinv_sym(Phi0.T @ Phi0 + np.diag(pen0)), Phi0.T @ Y,
                    float(np.sum(Y * Y)), np.full(5, ridge * n))
    starts = np.zeros((n_runs, 2))
    scale = np.vstack(_block_terms(rates, dt, starts, 1.0, roll_leak, midpoint)).std(axis=0)
    scale = np.where(scale > 1e-12, scale, 1.0)

    def blocks(s, runs=None):
        runs = range(n_runs) if runs is None else runs
        return _block_terms([rates[i] for i in runs], dt, s[list(runs)], scale, roll_leak,
                            midpoint)

    reg0 = _solve_blocks(fx, blocks(starts))
    iterations = 0
    if free:
        starts, reg, iterations = _levenberg_marquardt(
            fx, blocks, starts, [(i, j) for i in free for j in (0, 1)], bound, max_iter)
    else:
        reg = reg0
    return starts, {"rss0": reg0.f, "rss": reg.f, "iterations": iterations}


def _levenberg_marquardt(fx, blocks, starts, params, bound, max_iter):
    """Minimise f over the start angles ``params`` ((run, 0 = φ / 1 = θ) pairs) from
    ``starts``; returns (starts, regression, iterations).  Kaufman's Jacobian in inner
    products (only run-sized and d × d operations), steps of at most :data:`MAX_STEP`."""
    R = blocks(starts)
    reg = _solve_blocks(fx, R)
    rows, cols = [p[0] for p in params], [p[1] for p in params]
    mu, it = 1e-3, 0
    h = 1e-6  # finite-difference step of a start angle (rad)
    for it in range(1, max_iter + 1):  # noqa: B007 (reported)
        vs, g = [], []  # v_a = ∂R/∂x_a Θ_R on run i(a)'s rows; g = Jᵀr = −⟨v_a, r⟩
        for i, j in params:
            res_i = fx.Y[i] - fx.P0[i] @ reg.theta0 - R[i] @ reg.theta_r
            s = starts.copy()
            s[i, j] += h
            v = (blocks(s, [i])[0] - R[i]) / h @ reg.theta_r
            vs.append((i, v, fx.P0[i].T @ v, R[i].T @ v))
            g.append(-float(np.sum(v * res_i)))
        m = len(vs)
        JtJ = np.empty((m, m))  # ⟨v_a, P v_b⟩ = ⟨v_a, v_b⟩ − (Φᵀv_a)ᵀ G⁻¹ (Φᵀv_b)
        for b in range(m):
            z0, zr = _gram_inverse_apply(fx, reg, vs[b][2], vs[b][3])
            for a in range(b + 1):
                same = float(np.sum(vs[a][1] * vs[b][1])) if vs[a][0] == vs[b][0] else 0.0
                JtJ[a, b] = JtJ[b, a] = same - float(np.sum(vs[a][2] * z0)
                                                     + np.sum(vs[a][3] * zr))
        g = np.asarray(g)
        D = np.diag(np.maximum(np.diag(JtJ), 1e-300))
        x = starts[rows, cols]
        for _ in range(20):  # Levenberg–Marquardt: damp until f decreases
            step = np.linalg.solve(JtJ + mu * D, -g)
            step *= min(1.0, MAX_STEP / max(float(np.max(np.abs(step))), 1e-300))
            trial = starts.copy()
            trial[rows, cols] = np.clip(x + step, -bound, bound)
            Rn = blocks(trial)
            regn = _solve_blocks(fx, Rn)
            if regn.f < reg.f:
                mu = max(mu / 3.0, 1e-9)
                break
            mu *= 4.0
        else:
            break  # no decrease along the damped steps: a minimum
        moved = float(np.max(np.abs(trial[rows, cols] - x)))
        gain = reg.f - regn.f
        starts, R, reg = trial, Rn, regn
        if moved < 1e-5 or gain <= 1e-8 * max(reg.f, 1e-300):  # 0.0006°, or no gain
            break
    return starts, reg, it


def fit_start_attitude(residual, lo, hi):
    """Start attitude (φ0, θ0) of one run from a fitted model: least squares on its
    residual over the measured window, from 0, inside the model's attitude ranges.

    Parameters
    ----------
    residual : callable
        ``residual(phi0, theta0) -> ndarray``: the model's residual over the window with
        the attitude integrated from that start (e.g. its one-step prediction error on the
        restoring equations).
    lo, hi : array_like, shape (2,)
        Bounds on (φ0, θ0) (rad): the model's identification ranges of φ̂ and θ̂.

    Returns
    -------
    ndarray, shape (2,)
        (φ0, θ0) in rad.

    Examples
    --------
    >>> fit_start_attitude(lambda p, t: np.array([p - 0.1, t + 0.05]), [-1, -1], [1, 1]
    ...                    ).round(9).tolist()
    [0.1, -0.05]
    """
    from scipy.optimize import least_squares

    lo = np.asarray(lo, dtype=float).reshape(2)
    hi = np.asarray(hi, dtype=float).reshape(2)
    x0 = np.clip(np.zeros(2), lo, hi)
    eps = 1e-9 * np.maximum(1.0, hi - lo)
    if np.any(hi - lo <= 2 * eps):
        return x0
    r0 = np.asarray(residual(x0[0], x0[1]), dtype=float)
    if not np.any(np.abs(r0) > EXACT_RESIDUAL):
        return x0  # the window is the model's own run from this start: nothing to fit
    sol = least_squares(lambda x: residual(x[0], x[1]), x0, bounds=(lo, hi), x_scale=0.05,
                        method="trf", xtol=1e-10, ftol=1e-12, gtol=1e-12, max_nfev=200)
    if not 2.0 * sol.cost < float(r0 @ r0):
        return x0  # never worse than the zero start
    return np.asarray(sol.x, dtype=float)
