"""The innovation form of a state-space model: Kalman gain, Kalman filter, RTS smoother.

A :class:`~auvsid.model.HammersteinModel` x(k+1) = A x + M e(k), y = C x + N e(k) (e the
lifted input, with the measured outputs in its feedback part) carries an innovation gain
``K`` (n_states, n_outputs), None when absent:

    x̂(k+1) = A x̂(k) + M e(k) + K ε(k),   y(k) = C x̂(k) + N e(k) + ε(k),

ε the innovations (the one-step prediction errors, white with covariance Σ). With ``K``
``model.predict`` is the Kalman predictor; without it, the window (deadbeat) observer
(docs/theory/kalman.md).

- :func:`estimate_kalman_gain` estimates K and Σ from data for a given model;
- :func:`steady_state_gain` is the DARE gain for given noise covariances Q, R, S;
- :func:`innovation_covariances` gives the (Q, R, S) of a model's innovation form;
- :func:`kalman_filter` and :func:`kalman_smoother` estimate the state sequence of a log
  with its covariances (Kalman 1960; Rauch, Tung & Striebel 1965).

The math is in :mod:`auvsid.kernels.kalman`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from auvsid._validation import InputError, as_vector
from auvsid.kernels.freerun import linear_states
from auvsid.kernels.kalman import (
    dare_gain,
    decorrelate,
    innovation_gain_lstsq,
    kalman_filter_run,
    rts_smoother_run,
    varx_innovations,
)
from auvsid.model.base import StabilityWarning, as_array, json_safe
from auvsid.model.simulation import linear_response

__all__ = [
    "StateEstimate",
    "estimate_kalman_gain",
    "innovation_covariances",
    "kalman_filter",
    "kalman_smoother",
    "steady_state_gain",
]

#: the VARX past is lengthened until ρ(A - K C)^past is below this (the truncation error)
PAST_DECAY = 1e-3
#: innovations below this fraction of an output's standard deviation count as none
NOISE_FREE_TOL = 1e-8


@dataclass(frozen=True)
class StateEstimate:
    """States of a log from :func:`kalman_filter` or :func:`kalman_smoother`.

    ``x, P = estimate`` unpacks the estimates and their covariances.

    Attributes
    ----------
    x : ndarray, shape (n_samples, n_states)
        x(k|k) (filter) or x(k|N) (smoother), in the model's state coordinates.
    P : ndarray, shape (n_samples, n_states, n_states)
        Their error covariances.
    x_pred : ndarray, shape (n_samples, n_states)
        One-step predictions x(k|k-1) (row 0: the prior x0).
    P_pred : ndarray, shape (n_samples, n_states, n_states)
    innovations : ndarray, shape (n_samples, n_outputs)
        y(k) - ŷ(k|k-1).
    y : ndarray, shape (n_samples, n_outputs)
        Outputs of the estimated states, C x + N e + y_offset (raw units).
    smoothed : bool
    """

    x: np.ndarray
    P: np.ndarray
    x_pred: np.ndarray
    P_pred: np.ndarray
    innovations: np.ndarray
    y: np.ndarray
    smoothed: bool = False

    def __iter__(self):
        return iter((self.x, self.P))


def _check_model(model, what):
    if type(model).__name__ == "AUVLiftedModel":
        raise InputError(
            f"{what}: the AUV-aware lifted model's state is its measured velocities and its "
            "predict() is already the Kalman predictor of its equation-error noise model "
            "(K = A, A - K C = 0); a gain for measurement noise on the velocities needs an "
            "extended filter through its feedback nonlinearity (docs/theory/kalman.md)")
    needed = ("A", "M", "C", "N", "_lifted", "_r1", "y_offset")
    if not all(hasattr(model, a) for a in needed):
        raise InputError(f"{what} needs a linear-part state-space model (HammersteinModel), "
                         f"got {type(model).__name__}")


def _experiments(model, u, y):
    """[(e, yd)] per experiment from one record or lists of them (``u``, ``y`` lists)."""
    if isinstance(u, (list, tuple)) and u and np.ndim(u[0]) == 2:
        if not isinstance(y, (list, tuple)) or len(y) != len(u):
            raise InputError(f"u is a list of {len(u)} experiments: y must be a list of as "
                             "many output arrays")
        return [_signals(model, ui, yi)[2:] for ui, yi in zip(u, y, strict=True)]
    return [_signals(model, u, y)[2:]]


def _signals(model, u, y):
    u = model._check_u(u)
    y = model._check_y(y, u.shape[0])
    return u, y, model._lifted(u, y), y - model.y_offset


def _sym_pd(name, X, size, allow_psd=True):
    X = as_array(name, X, (size, size))
    if np.abs(X - X.T).max() > 1e-10 * max(np.abs(X).max(), 1e-300):
        raise InputError(f"{name} must be symmetric")
    w = np.linalg.eigvalsh(0.5 * (X + X.T))
    lim = -1e-12 * max(np.abs(w).max(), 1e-300)
    if (w.min() < lim) if allow_psd else (w.min() <= 0):
        raise InputError(f"{name} must be positive {'semi-' if allow_psd else ''}definite "
                         f"(smallest eigenvalue {w.min():.3g})")
    return 0.5 * (X + X.T)


def steady_state_gain(A, C, Q, R, S=None):
    """Steady-state Kalman predictor gain from the noise covariances (DARE).

    For x(k+1) = A x + B u + w, y = C x + D u + v with Cov w = Q, Cov v = R,
    E[w vᵀ] = S, the stabilising solution P of the discrete algebraic Riccati equation
    gives K = (A P Cᵀ + S)(C P Cᵀ + R)⁻¹ (Kalman 1960), the gain of the model's
    innovation form; P is the stationary one-step prediction error covariance.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (l, n)
    Q : array_like, shape (n, n)
    R : array_like, shape (l, l), positive definite
    S : array_like, shape (n, l), optional (default 0)

    Returns
    -------
    K : ndarray, shape (n, l);  P : ndarray, shape (n, n)

    Examples
    --------
    >>> K, P = steady_state_gain([[0.5]], [[1.0]], [[1.0]], [[1.0]])
    >>> round(K.item(), 6)
    0.265564
    """
    A = as_array("A", A, (None, None))
    n = A.shape[0]
    C = as_array("C", C, (None, n))
    l = C.shape[0]
    Q = _sym_pd("Q", Q, n)
    R = _sym_pd("R", R, l, allow_psd=False)
    S = np.zeros((n, l)) if S is None else as_array("S", S, (n, l))
    try:
        return dare_gain(A, C, Q, R, S)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(f"the Riccati equation has no stabilising solution for these "
                         f"(A, C, Q, R, S): (A, C) must be detectable and the noise reach "
                         f"every unstable mode ({exc})") from None


def _predictor_residuals(model, K, e, yd):
    """One-step errors of the Kalman predictor with gain K, shape (N, l)."""
    A, M, C, N = model.A, model.M, model.C, model.N
    X = linear_states(A - K @ C, np.hstack([M - K @ N, K]), np.hstack([e, yd]))
    return yd - X @ C.T - e @ N.T


def estimate_kalman_gain(model, u, y, *, past=None):
    """Innovation gain K and innovation covariance Σ of ``model`` from data.

    Two linear least-squares steps (docs/theory/kalman.md):

    1. the innovations ε̂(k) of a high-order VARX fitted to the data (past outputs and
       lifted inputs over ``past`` samples, the current input part with feedthrough) -- the
       predictor every innovation-form model has once (A - K C)^past has decayed (Verhaegen
       & Verdult 2007, §9.6);
    2. K, the state at the first sample and an output offset from the innovation model
       driven by ε̂: y - N e - C x_e - ε̂ = C A^k x(0) + Σ_j C A^{k-1-j} K ε̂(j) + d, linear
       in K given the model's (A, M, C, N).

    The past starts at max(10, 2 n) and is lengthened once until ρ(A - K C)^past <
    :data:`PAST_DECAY` (at most what the data support). Σ is the covariance of the one-step
    errors of the resulting Kalman predictor. If A - K C is not stable, K is replaced by the
    stabilising DARE gain of the innovation covariances Q = K Σ̂ Kᵀ, S = K Σ̂, R = Σ̂ (Σ̂ of
    the VARX innovations; :func:`steady_state_gain`), the unique stable predictor of the
    same output spectrum (the noise zeros outside the unit circle reflected). Both steps
    are consistent: K converges to the true gain as the record grows, when the model's
    (A, M, C, N) does.

    Parameters
    ----------
    model : HammersteinModel
        Stable, with N2 = 0 (the predictor of a model with feedback feedthrough has an
        algebraic loop).
    u : array_like, shape (n_samples, m), or list of them
        Several experiments as lists of ``u`` and ``y`` arrays: they share the VARX and K,
        each has its own initial state, and no regression row reaches across two.
    y : array_like, shape (n_samples, l), or list of them
    past : int, optional
        VARX past (samples); default chosen as above.

    Returns
    -------
    HammersteinModel
        A copy with ``K`` (n, l) set and ``provenance["kalman"]`` (method, past,
        innovation covariance, ρ(A - K C), samples, whether the DARE replaced the
        least-squares gain).

    Raises
    ------
    InputError
        For an unstable model, N2 != 0, a record too short for the VARX, or noise-free data
        (innovations below :data:`NOISE_FREE_TOL` of the outputs: any K predicts them
        exactly, so none is identifiable).

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> rng = np.random.default_rng(0)
    >>> u, v = rng.standard_normal((4000, 1)), 0.3 * rng.standard_normal((4000, 1))
    >>> x, y = 0.0, np.empty((4000, 1))
    >>> for k in range(4000):           # x(k+1) = 0.9 x + u + 0.5 ε, y = x + ε
    ...     y[k] = x + v[k]; x = 0.9 * x + u[k, 0] + 0.5 * v[k, 0]
    >>> m = estimate_kalman_gain(HammersteinModel([[0.9]], [[1.0]], [[1.0]], [[0.0]]), u, y)
    >>> abs(m.K.item() - 0.5) < 0.05
    True
    """
    from auvsid.model.hammerstein import HammersteinModel

    _check_model(model, "estimate_kalman_gain")
    if np.any(model.N2 != 0):
        raise InputError("estimate_kalman_gain needs N2 = 0: with feedback feedthrough the "
                         "one-step predictor has an algebraic loop")
    if not model.is_stable:
        raise InputError(f"estimate_kalman_gain needs a stable model (spectral radius of A "
                         f"is {model.spectral_radius:.6g}): the states driven over the record "
                         "grow without bound")
    exps = _experiments(model, u, y)  # [(e, yd)] per experiment
    n, l = model.n_states, model.n_outputs
    lengths = [yd.shape[0] for _, yd in exps]
    n_samp = int(sum(lengths))
    cols_per_lag = l + exps[0][0].shape[1]

    def supported(p):  # >= 10 rows per VARX parameter, every experiment longer than p
        rows = sum(max(nn - p, 0) for nn in lengths)
        return min(lengths) > p and rows >= 10 * (1 + model._r1 + p * cols_per_lag)

    def need(p):
        return 10 * (1 + model._r1 + p * cols_per_lag) + len(lengths) * p

    if past is not None:
        if isinstance(past, bool) or not isinstance(past, (int, np.integer)) or past < 1:
            raise InputError(f"past must be an integer >= 1, got {past!r}")
        p = int(past)
        if not supported(p):
            raise InputError(f"past {p} needs at least {need(p)} samples (and every "
                             f"experiment longer than {p}), got {lengths}")
    else:
        p = max(10, 2 * n)
        if not supported(p):
            raise InputError(f"the record of {n_samp} samples is too short to estimate K: a "
                             f"VARX of past {p} needs at least {need(p)} (and every "
                             f"experiment longer than {p}), got {lengths}")
    sd = np.concatenate([yd for _, yd in exps]).std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    for _ in range(2):
        eps, _ = varx_innovations([(yd, e) for e, yd in exps], model._r1, p)
        if np.all(np.concatenate(eps).std(axis=0) < NOISE_FREE_TOL * sd):
            raise InputError("the one-step residuals vanish (noise-free data): every gain K "
                             "predicts these data exactly, so none is identifiable; the model's "
                             "deadbeat predictor (K = None) is exact here")
        targets = []
        for (e, yd), ep in zip(exps, eps, strict=True):
            y_e = linear_response(model.A, model.M, model.C, model.N, np.zeros(n), e)
            targets.append((yd - y_e)[p:] - ep)
        K, _, _, rank, n_par = innovation_gain_lstsq(model.A, model.C, targets, eps)
        rho = float(np.max(np.abs(np.linalg.eigvals(model.A - K @ model.C))))
        if past is not None or not 0 < rho < 1:
            break
        p_new = math.ceil(math.log(PAST_DECAY) / math.log(rho))
        while p_new > p and not supported(p_new):
            p_new -= 1
        if p_new <= p:
            break
        p = p_new

    def innovation_cov(K):
        res = np.concatenate([_predictor_residuals(model, K, e, yd)[p:] for e, yd in exps])
        return np.cov(res, rowvar=False).reshape(l, l)

    dare = not rho < 1
    if dare:  # the unstable predictor's errors grow: Σ of the VARX innovations instead
        S0 = np.cov(np.concatenate(eps), rowvar=False).reshape(l, l)
        K, _ = steady_state_gain(model.A, model.C, K @ S0 @ K.T, S0, K @ S0)
        rho = float(np.max(np.abs(np.linalg.eigvals(model.A - K @ model.C))))
    Sigma = innovation_cov(K)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        out = HammersteinModel.from_dict(model.to_dict())
    out.K = K
    out.provenance = json_safe({**model.provenance, "kalman": {
        "method": "varx-innovations-lstsq", "past": int(p),
        "innovation_covariance": Sigma.tolist(), "gain": K.tolist(),
        "predictor_spectral_radius": rho, "dare": dare,
        "regression_rank": int(rank), "regression_parameters": int(n_par),
        "n_samples": n_samp, "n_experiments": len(lengths)}})
    return out


def innovation_covariances(model, u=None, y=None):
    """(Q, R, S) of the model's innovation form: Q = K Σ Kᵀ, R = Σ, S = K Σ.

    Σ is ``model.provenance["kalman"]["innovation_covariance"]`` when the model's K is the
    one :func:`estimate_kalman_gain` estimated with it (``provenance["kalman"]["gain"]``),
    else the covariance of the Kalman predictor's one-step errors on ``u, y``. The joint
    covariance [Q S; Sᵀ R] has rank l: the innovation form's state is known exactly from
    the past (its Riccati solution is P = 0).

    Returns
    -------
    Q (n, n), R (l, l), S (n, l)
    """
    _check_model(model, "innovation_covariances")
    K = getattr(model, "K", None)
    if K is None:
        raise InputError("the model has no innovation gain K: give Q and R, or estimate K "
                         "first (auvsid.model.kalman.estimate_kalman_gain)")
    l = model.n_outputs
    info = (model.provenance or {}).get("kalman") or {}
    Sigma = info.get("innovation_covariance")
    gain = info.get("gain")
    same = (Sigma is not None and gain is not None and np.shape(gain) == K.shape
            and np.allclose(np.asarray(gain, float), K, rtol=1e-12, atol=0.0))
    if same:  # Σ belongs to this K (a K changed since, e.g. refined, needs a new Σ)
        Sigma = as_array("innovation_covariance", Sigma, (l, l))
    else:
        if u is None or y is None:
            raise InputError("the model's innovation covariance is unknown: give u and y to "
                             "estimate it from the predictor's one-step errors")
        _, _, e, yd = _signals(model, u, y)
        Sigma = np.atleast_2d(np.cov(_predictor_residuals(model, K, e, yd), rowvar=False))
    return K @ Sigma @ K.T, Sigma, K @ Sigma


def _run_filter(model, u, y, Q, R, S, x0, P0):
    _check_model(model, "kalman_filter")
    u, y, e, yd = _signals(model, u, y)
    n, l = model.n_states, model.n_outputs
    if Q is None and R is None and S is None:
        Q, R, S = innovation_covariances(model, u, y)
    elif Q is None or R is None:
        raise InputError("give both Q (n_states, n_states) and R (n_outputs, n_outputs), or "
                         "neither (the model's innovation form)")
    Q = _sym_pd("Q", Q, n)
    R = _sym_pd("R", R, l, allow_psd=False)
    S = np.zeros((n, l)) if S is None else as_array("S", S, (n, l))
    x0 = np.zeros(n) if x0 is None else as_vector("x0", x0, n)
    A, C = model.A, model.C
    Ab, Qt, L = decorrelate(A, C, Q, R, S)
    wq = np.linalg.eigvalsh(Qt)
    if wq.min() < -1e-10 * max(np.abs(Q).max(), 1e-300):
        raise InputError("the joint noise covariance [Q S; Sᵀ R] must be positive "
                         f"semi-definite (Q - S R⁻¹ Sᵀ has eigenvalue {wq.min():.3g})")
    if P0 is None:
        try:
            _, P0 = steady_state_gain(A, C, Q, R, S)
        except InputError as exc:
            raise InputError(f"{exc}; give P0 to run the filter anyway") from None
    else:
        P0 = _sym_pd("P0", P0, n)
    z = yd - e @ model.N.T  # y - N e
    b = e @ model.M.T + z @ L.T  # M e + L (y - N e)
    xf, Pf, xp, Pp, innov = kalman_filter_run(
        np.ascontiguousarray(Ab), np.ascontiguousarray(C), np.ascontiguousarray(Qt),
        np.ascontiguousarray(R), np.ascontiguousarray(b), np.ascontiguousarray(z),
        np.ascontiguousarray(x0), np.ascontiguousarray(P0))
    floor = 1e-14 * max(np.abs(Q).max(), np.abs(P0).max(), 1e-300)
    return xf, Pf, xp, Pp, innov, Ab, e, floor


def kalman_filter(model, u, y, Q=None, R=None, S=None, x0=None, P0=None) -> StateEstimate:
    """Kalman filter over a log with the identified model: x(k|k) and P(k|k).

    The model x(k+1) = A x + M e(k) + w, y = C x + N e(k) + v, with e(k) the lifted input
    built from the measured u (and the measured y in a feedback part), Cov w = Q,
    Cov v = R, E[w vᵀ] = S. The time-varying filter (Kalman 1960) in Joseph form; S is
    removed first by decorrelation (docs/theory/kalman.md). Its gain converges to the
    DARE gain of :func:`steady_state_gain`.

    Parameters
    ----------
    model : HammersteinModel
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l)
    Q : array_like, shape (n, n), optional
        Process-noise covariance. Q, R and S all None: the model's innovation form
        (:func:`innovation_covariances`; needs ``model.K``), whose filter is the model's
        Kalman predictor -- its state covariance is zero, so for navigation give the
        physical Q and R.
    R : array_like, shape (l, l), optional
        Measurement-noise covariance, positive definite.
    S : array_like, shape (n, l), optional
        Cross-covariance E[w vᵀ] (default 0).
    x0 : array_like, shape (n,), optional
        Prior mean of x(0) (default 0, the model's rest).
    P0 : array_like, shape (n, n), optional
        Prior covariance of x(0) (default: the stationary P of the DARE).

    Returns
    -------
    StateEstimate
        ``x`` (n_samples, n), ``P`` (n_samples, n, n), predictions, innovations, outputs.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.9]], [[1.0]], [[1.0]], [[0.0]])
    >>> u = np.ones((50, 1)); y = m.simulate(u)
    >>> est = kalman_filter(m, u, y, Q=[[0.01]], R=[[0.1]])
    >>> est.x.shape, est.P.shape, bool(np.allclose(est.x[:, 0], y[:, 0]))
    ((50, 1), (50, 1, 1), True)
    """
    xf, Pf, xp, Pp, innov, _, e, _ = _run_filter(model, u, y, Q, R, S, x0, P0)
    yk = xf @ model.C.T + e @ model.N.T + model.y_offset
    return StateEstimate(xf, Pf, xp, Pp, innov, yk, smoothed=False)


def kalman_smoother(model, u, y, Q=None, R=None, S=None, x0=None, P0=None) -> StateEstimate:
    """Rauch-Tung-Striebel smoother over a log: x(k|N) and P(k|N) from the whole record.

    The filter of :func:`kalman_filter` (same arguments and defaults) followed by the
    backward pass of Rauch, Tung & Striebel (1965) on the decorrelated model; P(k|N) ≤
    P(k|k) (every sample uses the data after it too).

    Returns
    -------
    StateEstimate
        ``x`` = x(k|N) (n_samples, n), ``P`` = P(k|N) (n_samples, n, n); ``x_pred``,
        ``P_pred`` and ``innovations`` are the filter's.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.9]], [[1.0]], [[1.0]], [[0.0]])
    >>> u = np.ones((50, 1)); y = m.simulate(u)
    >>> f = kalman_filter(m, u, y, Q=[[0.01]], R=[[0.1]])
    >>> s = kalman_smoother(m, u, y, Q=[[0.01]], R=[[0.1]])
    >>> bool(np.all(s.P[:, 0, 0] <= f.P[:, 0, 0] + 1e-15))
    True
    """
    xf, Pf, xp, Pp, innov, Ab, e, floor = _run_filter(model, u, y, Q, R, S, x0, P0)
    xs, Ps = rts_smoother_run(np.ascontiguousarray(Ab), xf, Pf, xp, Pp, floor)
    ys = xs @ model.C.T + e @ model.N.T + model.y_offset
    return StateEstimate(xs, Ps, xp, Pp, innov, ys, smoothed=True)
