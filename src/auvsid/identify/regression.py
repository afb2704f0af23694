"""Full-state least squares / instrumental-variable regression, the plain baseline.

When the state is the measured output (C = I, as for an AUV whose six body velocities are
measured), the Hammerstein model with feedback is a nonlinear ARX model
y(k+1) = A y(k) + M e(k) + noise, identified by one regression
(docs/theory/state-regression.md).  Errors-in-variables noise biases least squares;
``instruments="lagged"`` uses delayed regressors as instruments (consistent for white
measurement noise).
"""

from __future__ import annotations

import numpy as np

from auvsid._params import Integral, Interval, Real, StrOptions
from auvsid._validation import InputError
from auvsid.identify._base import (
    _LiftedEstimator,
    _single_thread,
    check_dt,
    check_experiment_lengths,
    compress_centred_experiments,
    experiment_pairs,
    stabilize,
)
from auvsid.kernels.qr import DEFAULT_CHUNK
from auvsid.kernels.subspace import iv_from_r, ls_from_r

__all__ = ["StateRegression"]


class StateRegression(_LiftedEstimator):
    """Full-state least squares (or IV) for x = y: y(k+1) = A y(k) + M e(k) (C = I, N = 0).

    Parameters
    ----------
    order : int, optional
        Must equal the number of outputs l when given (the state is the output).
    harmonics, feedback_harmonics, seed_literal, basis_kind, margin, input_limits,
    output_limits, scale, center, chunk
        As in :class:`~auvsid.identify.MOESP`.
    instruments : {None, "lagged"}
        None: least squares.  "lagged": extended IV with the regressors delayed by 1..``lags``
        samples as instruments (white output and input noise leave them uncorrelated with the
        equation error).
    lags : int
        Number of delayed copies of the regressors used as instruments.
    ridge : float
        Ridge penalty on the feature columns (not on A), relative to the number of samples
        (Theta = (Phi^T Phi + ridge N W)^-1 Phi^T Y, docs/theory/state-regression.md).
    stable : bool
        Reflect unstable eigenvalues of A inside the unit circle (then M is refitted by LS
        with A fixed).

    Attributes
    ----------
    model_ : HammersteinModel (C = I, N = 0)
    coef_ : ndarray, shape (l + r_e, l)
        Regression coefficients on the scaled data, [A^T; M^T].

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((300, 1))
    >>> y = np.zeros((300, 1))
    >>> for k in range(299):
    ...     y[k + 1] = 0.9 * y[k] + 0.5 * u[k]
    >>> m = StateRegression(center=False).fit(u, y).model_
    >>> round(float(m.A[0, 0]), 10), round(float(m.M[0, 0]), 10)
    (0.9, 0.5)
    """

    _parameter_constraints: dict = {
        **{k: v for k, v in _LiftedEstimator._parameter_constraints.items()
           if k != "feedthrough"},  # N = 0 by construction
        "instruments": [StrOptions({"lagged"}), None],
        "lags": [Interval(Integral, 1, None)],
        "ridge": [Interval(Real, 0, None)],
        "stable": ["boolean"],
    }

    def __init__(self, order=None, *, harmonics=None, feedback_harmonics=None,
                 seed_literal=False, basis_kind="fourier", margin=0.2, input_limits=None,
                 output_limits=None,
                 instruments=None, lags=1, ridge=0.0, stable=False, scale=True, center=True,
                 chunk=DEFAULT_CHUNK):
        self.order = order
        self.harmonics = harmonics
        self.feedback_harmonics = feedback_harmonics
        self.seed_literal = seed_literal
        self.basis_kind = basis_kind
        self.margin = margin
        self.input_limits = input_limits
        self.output_limits = output_limits
        self.instruments = instruments
        self.lags = lags
        self.ridge = ridge
        self.stable = stable
        self.scale = scale
        self.center = center
        self.chunk = chunk
        self.feedthrough = False  # N = 0 by construction (state = output)

    @_single_thread
    def fit(self, u, y, dt: float = 1.0, *, u_names=None, y_names=None):
        """Regress y(k+1) on [y(k), e(k)]; returns self.

        Several experiments: ``u`` and ``y`` lists of arrays (or ``u`` a list of IOData), as
        for :meth:`MOESP.fit <auvsid.identify.MOESP.fit>`; the regression rows (y(k), e(k))
        -> y(k+1) are formed inside each experiment and stacked, with one common intercept.
        """
        dt = check_dt(dt, "StateRegression.fit")
        ctx = self._prepare(u, y)
        e, ys = ctx["e_s"], ctx["y_s"]
        N, r = e.shape
        l = ys.shape[1]
        if self.order is not None and int(self.order) != l:
            raise InputError(f"StateRegression identifies the state x = y, so order must equal "
                             f"the number of outputs ({l}), got {self.order}")
        q = int(self.lags) if self.instruments == "lagged" else 0
        d = l + r
        need = (q + 1) * d + l + q + 2
        bounds = ctx["bounds"]
        n_exp = len(bounds) - 1
        if n_exp > 1:
            check_experiment_lengths("StateRegression.fit", bounds, q + 2,
                                     f"a regression row with {q} instrument lag(s)")
            if N - n_exp * (q + 1) < need - q - 1:
                raise InputError(f"data too short: {d} regressors (and {q} lag(s) of "
                                 f"instruments) need at least {need - q - 1} regression rows "
                                 f"over all experiments, got {N - n_exp * (q + 1)}")
        elif N < need:
            raise InputError(f"data too short: {d} regressors (and {q} lag(s) of instruments) "
                             f"need at least {need} samples, got {N}")
        # one window per row: [phi(k-q) .. phi(k-1), phi(k), y(k+1)], phi = [y, e], formed
        # inside each experiment (no row pairs the last sample of one with the next's first)
        phi = np.hstack([ys, e])
        segments = [([(phi[a:b], 0, q + 1), (ys[a:b], q + 1, 1)], b - a - q - 1)
                    for a, b in experiment_pairs(bounds)]
        R, Rf = compress_centred_experiments(segments, self.chunk)  # intercept projected out
        means = Rf[0, 1:] / Rf[0, 0]  # column means of the regression data
        reg = np.arange(q * d, (q + 1) * d)
        tgt = np.arange((q + 1) * d, (q + 1) * d + l)
        if q:
            theta = iv_from_r(R, np.arange(q * d), reg, tgt)  # extended IV
        else:
            nrows = N - n_exp
            w = np.r_[np.zeros(l), np.ones(r)]
            theta = ls_from_r(R, reg, tgt, ridge=float(self.ridge) * nrows, ridge_weights=w)
        A = theta[:l].T
        Ms = theta[l:].T
        stabilised = False
        if self.stable and np.max(np.abs(np.linalg.eigvals(A))) >= 1:
            stabilised = True
            A = stabilize(A)
            # refit M with A fixed: y(k+1) - A y(k) = M e(k)
            G = R[:, tgt] - R[:, reg[:l]] @ A.T
            Ms = np.linalg.lstsq(R[:, reg[l:]], G, rcond=None)[0].T
        self.coef_ = np.vstack([A.T, Ms.T])
        # intercept c of y(k+1) = A y(k) + M e(k) + c; the shift xbar = (I - A)^-1 c turns the
        # affine model into a linear one with output offset xbar (folded into y_offset)
        c = means[tgt] - A @ means[reg[:l]] - Ms @ means[reg[l:]]
        try:
            d0 = np.linalg.solve(np.eye(l) - A, c)
        except np.linalg.LinAlgError:
            d0 = None
        sy = ctx["sy"]
        # state x = y (raw deviation units): A' = S A S^-1, M' = S Ms, C = I (S = diag(sy))
        A_raw = sy[:, None] * A / sy[None, :]
        Ms_raw = sy[:, None] * Ms
        Cs = np.diag(1.0 / sy)  # so that C = diag(sy) Cs = I in _make_model
        prov = {"order": l, "order_reason": "state = outputs (C = I)",
                "instruments": self.instruments, "lags": q, "ridge": float(self.ridge),
                "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics,
                "seed_literal": bool(self.seed_literal)}
        self.order_ = l
        self.model_ = self._make_model(ctx, A_raw, Ms_raw, Cs, np.zeros((l, r)), dt=dt,
                                       provenance=prov, u_names=u_names, y_names=y_names,
                                       d0=d0)
        if not q and not self.ridge and not stabilised:
            self.model_.uncertainty = _ls_uncertainty(self.model_, R, reg, tgt, theta,
                                                      N - n_exp, sy, ctx["se"],
                                                      means[reg], d0)
        return self

    def simulate(self, u, x0=None):
        """Free-run simulation with the fitted model."""
        self._check_fitted()
        return self.model_.simulate(u, x0=x0)


def _ls_uncertainty(model, R, reg, tgt, theta, n_rows, sy, se, xbar, d0):
    """Closed-form covariance of the least-squares [A M] and of the output offset (white
    equation error), mapped from the scaled regression y_s(k+1) = A_s y_s + M_s e_s + c_s to
    the model's raw parameters: the rows of [A M] (A = S A_s S^-1, M = S M_s / se,
    S = diag(sy)) and y_offset = y_offset_0 + S (I - A_s)^-1 c_s, linearised (delta method;
    docs/theory/uncertainty.md)."""
    from auvsid.kernels.covariance import least_squares_covariance
    from auvsid.model.parametrisation import to_theta
    from auvsid.model.uncertainty import ParameterUncertainty

    cov_b, sigma, dof = least_squares_covariance(R, reg, tgt, theta, n_rows,
                                                 regressor_means=xbar)
    d, l = theta.shape
    scale = sy[:, None] * np.r_[1.0 / sy, 1.0 / se][None, :]  # raw row i of [A M] = scale_i theta_i
    T = np.zeros((l * d + l, l * (d + 1)))  # d theta_final / d [theta_0; c_0; theta_1; ...]
    for i in range(l):
        T[i * d:(i + 1) * d, i * (d + 1):i * (d + 1) + d] = np.diag(scale[i])
    if d0 is not None:
        G = np.linalg.inv(np.eye(l) - theta[:l].T)  # (I - A_s)^-1
        for i in range(l):
            # d d0 / d A_s[i, j] = G[:, i] d0[j];  d d0 / d c_s[i] = G[:, i]
            T[l * d:, i * (d + 1):i * (d + 1) + l] = sy[:, None] * G[:, [i]] * d0[None, :]
            T[l * d:, i * (d + 1) + d] = sy * G[:, i]
    th, names = to_theta(model, "state-regression")
    info = {"dof": dof, "n_rows": int(n_rows), "residual_covariance": (sigma * np.outer(
        sy, sy)).tolist(), "assumption": "white equation error", "n_outputs": int(l)}
    return ParameterUncertainty(th, T @ cov_b @ T.T, names, "state-regression",
                                "least-squares", info)
