"""ARX, ARMAX, OE and BJ estimators, and order selection (docs/theory/polynomial.md).

- :class:`ARX`: A(q) y = B(q) u(k - nk) + e, MIMO with full matrix polynomials, by linear
  least squares on the regression rows of every experiment (Householder QR, never the normal
  equations; Ljung 1999, §7.3); the closed-form parameter covariance σ² (ΦᵀΦ)^-1.
- :class:`ARMAX` (A y = B u + C e), :class:`OE` (y = B/F u + e), :class:`BJ`
  (y = B/F u + C/D e): prediction-error minimisation, MISO per output (each output its own
  polynomials; the criterion separates by output).  Start: ARMAX from a high-order ARX whose
  residuals stand for e in a linear regression (Hannan & Rissanen 1982, the pseudo-linear
  regression of Ljung 1999, §10.4); OE from the ARX of the same orders; BJ from the OE fit
  and an ARMA model of its residuals.  Then damped Gauss-Newton with the exact Jacobian
  (:func:`auvsid.kernels.polynomial.gauss_newton_pem`), C, D and F kept strictly stable.
- :func:`select_orders`: grid search by AIC, AICc, BIC, FPE or validation fit.

Several experiments (lists of arrays or IOData) share one model; no regression row and no
predictor recursion crosses from one experiment into the next.
"""

from __future__ import annotations

import itertools

import numpy as np

from auvsid._params import Integral, Interval, Real, StrOptions, validate_params
from auvsid._validation import InputError
from auvsid.identify._base import (
    BaseEstimator,
    _fingerprint,
    _single_thread,
    _version,
    check_dt,
    unpack_experiments,
    validate_experiments,
)
from auvsid.kernels.polynomial import (
    arx_regressors,
    gauss_newton_pem,
    information_criterion,
    max_lag,
    reflect_unstable,
    solve_least_squares,
    split_theta,
    stacked_residuals,
)
from auvsid.model.polynomial import (
    PolynomialModel,
    _output_theta,
    polynomial_parameter_names,
    polynomial_to_theta,
)

__all__ = ["ARMAX", "ARX", "BJ", "OE", "select_orders"]

ORDER = [Interval(Integral, 0, None)]
POS_ORDER = [Interval(Integral, 1, None)]


def _nk_vector(nk, m, owner):
    a = np.atleast_1d(np.asarray(nk))
    if a.size == 1:
        a = np.full(m, a.ravel()[0])
    if a.shape != (m,) or not np.all(a == np.round(a)) or np.any(a < 0):
        raise InputError(f"{owner}: nk must be an integer >= 0 or {m} of them (one per input), "
                         f"got {nk!r}")
    return a.astype(np.int64)


class _Polynomial(BaseEstimator):
    """Data path shared by the four estimators: experiments, offsets, checks, the model."""

    _accepts_experiments = True
    family = "polynomial"

    def _orders(self):
        """(na, nb, nc, nd, nf) of the family."""
        raise NotImplementedError

    def _data(self, u, y, dt, u_names, y_names):
        validate_params(self)
        owner = f"{type(self).__name__}.fit"
        u, y, kw = unpack_experiments(owner, u, y,
                                      {"dt": dt, "u_names": u_names, "y_names": y_names})
        dt = check_dt(kw["dt"], owner)
        us, ys = validate_experiments(owner, u, y)
        m, l = us[0].shape[1], ys[0].shape[1]
        U, Y = np.vstack(us), np.vstack(ys)
        if self.center:
            u_off, y_off = U.mean(axis=0), Y.mean(axis=0)
        else:
            u_off, y_off = np.zeros(m), np.zeros(l)
        nk = _nk_vector(self.nk, m, owner)
        na, nb, nc, nd, nf = self._orders()
        k0 = max_lag(na, nb, nk, nc, nd, nf)
        p = l * na + m * nb if self.family == "ARX" else na + m * nb + nc + nd + m * nf
        for i, a in enumerate(us):
            if a.shape[0] <= k0 + 1:
                raise InputError(f"{owner}: experiment {i} has {a.shape[0]} samples; the "
                                 f"orders need more than {k0 + 1} (the largest lag is {k0})")
        rows = sum(a.shape[0] - k0 for a in us)
        if rows < 2 * p:
            raise InputError(f"{owner}: data too short: {p} parameters per output need at "
                             f"least {2 * p} prediction rows over all experiments, got {rows}; "
                             "give more data or lower orders")
        return {"us": [a - u_off for a in us], "ys": [a - y_off for a in ys], "m": m, "l": l,
                "u_off": u_off, "y_off": y_off, "nk": nk, "k0": k0, "dt": dt, "kw": kw,
                "U": U, "Y": Y}

    def _provenance(self, ctx, extra):
        prov = {"method": type(self).__name__, "family": self.family,
                "params": {k: v for k, v in self.get_params().items()
                           if isinstance(v, (int, float, str, bool, type(None)))},
                "n_samples": int(ctx["U"].shape[0]), "n_experiments": len(ctx["us"]),
                "data_fingerprint": _fingerprint(ctx["U"], ctx["Y"]),
                "library": "auvsid " + _version()}
        prov.update(extra)
        return prov

    @property
    def order_(self) -> int:
        self._check_fitted()
        return self.model_.n_states

    def criterion(self, kind="aic"):
        """Information criterion of the fit (see ``kernels.polynomial.information_criterion``)."""
        self._check_fitted()
        return information_criterion(kind, self.n_rows_, self.n_params_, self.loss_)


class ARX(_Polynomial):
    """ARX model A(q) y(k) = B(q) u(k - nk) + e(k) by least squares (MIMO).

    Parameters
    ----------
    na : int >= 0
        Output lags (A is an l × l matrix polynomial of degree na).
    nb : int >= 1
        Input taps u(k - nk) .. u(k - nk - nb + 1).
    nk : int or sequence of int
        Input delay(s) (0: feedthrough), one per input or one for all.
    center : bool
        Identify about an operating point (default False: the textbook model): the data
        means are removed and an intercept c is estimated with the coefficients
        (A(q)(y - ȳ) = B(q)(u - ū) + c), so that ``model_.y_offset`` is the equilibrium
        ȳ + A(1)^-1 c at ``u_offset`` = ū and noise-free data of an affine system are fitted
        exactly.
    diagonal : bool
        A diagonal A (each output regressed on its own past only: MISO per output, SIPPY's
        and MATLAB's ``arx`` with one na per output).

    Attributes
    ----------
    model_ : PolynomialModel
    theta_ : ndarray, shape (p, l)
        Regression coefficients (rows as :func:`auvsid.kernels.polynomial.arx_regressors`).
    intercept_ : ndarray, shape (l,)
        c with ``center=True`` (zeros otherwise).
    covariance_ : ndarray, shape (p l, p l)
        σ² (ΦᵀΦ)^-1 ⊗ (residual covariance), the vec(Θ) covariance (Ljung 1999, eq. 9.18).
    loss_ : float
        det of the residual covariance (mean squared residual for one output).
    n_rows_, n_params_ : int

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=(300, 1)); y = np.zeros((300, 1))
    >>> for k in range(1, 300):
    ...     y[k] = 0.7 * y[k - 1] + 0.5 * u[k - 1]
    >>> ARX(na=1, nb=1, nk=1).fit(u, y).model_.A[1].round(12).tolist()
    [[-0.7]]
    """

    family = "ARX"
    _parameter_constraints = {"na": ORDER, "nb": POS_ORDER, "nk": [Interval(Integral, 0, None),
                                                                   "array-like"],
                              "center": ["boolean"], "diagonal": ["boolean"]}

    def __init__(self, na=2, nb=2, nk=1, *, center=False, diagonal=False):
        self.na = na
        self.nb = nb
        self.nk = nk
        self.center = center
        self.diagonal = diagonal

    def _orders(self):
        return int(self.na), int(self.nb), 0, 0, 0

    @_single_thread
    def fit(self, u, y=None, dt: float = 1.0, *, u_names=None, y_names=None):
        """Fit on one record or several experiments; returns self.

        Parameters
        ----------
        u : array_like, shape (n_samples, m), or a list of them (one per experiment)
        y : array_like, shape (n_samples, l), or a list of them
        dt : float
        u_names, y_names : list of str, optional
        """
        ctx = self._data(u, y, dt, u_names, y_names)
        na, nb = int(self.na), int(self.nb)
        l, m, nk, k0 = ctx["l"], ctx["m"], ctx["nk"], ctx["k0"]
        rows = [arx_regressors(yy, uu, na, nb, nk, k0) for yy, uu in
                zip(ctx["ys"], ctx["us"], strict=True)]
        Phi = np.vstack([r[0] for r in rows])
        T = np.vstack([yy[k0:] for yy in ctx["ys"]])
        p = l * na + m * nb
        if self.center:
            # the intercept: in deviations from the sample means an affine system keeps a
            # constant c (for a linear one B(1) ū - A(1) ȳ: the means of a finite record are
            # no equilibrium); it is estimated with the coefficients and moves y_offset to
            # the equilibrium
            Phi = np.hstack([Phi, np.ones((Phi.shape[0], 1))])
        if self.diagonal and l > 1:
            Theta = np.zeros((Phi.shape[1], l))
            for i in range(l):
                cols = np.r_[np.arange(na) * l + i, l * na + np.arange(m * nb),
                             np.arange(p, Phi.shape[1])]
                Theta[cols, i] = solve_least_squares(Phi[:, cols], T[:, i:i + 1])[0][:, 0]
        else:
            Theta, R = solve_least_squares(Phi, T)
        E = T - Phi @ Theta
        n = Phi.shape[0]
        p_out = na * (1 if (self.diagonal or l == 1) else l) + m * nb + int(bool(self.center))
        Sigma = E.T @ E / max(n - p_out, 1)
        intercept = Theta[p] if self.center else np.zeros(l)
        Theta = Theta[:p]
        self.theta_ = Theta
        self.intercept_ = intercept
        self.n_rows_ = n
        self.n_params_ = p_out * l
        self.loss_ = float(np.linalg.det(E.T @ E / n))
        # closed-form covariance of vec(Θ) (Ljung 1999, eq. 9.18): (ΦᵀΦ)^-1 ⊗ Σ, the block
        # of the coefficients (the intercept's row and column left out)
        Rf = np.linalg.qr(Phi, mode="r")
        Rinv = np.linalg.pinv(Rf)
        self.covariance_ = np.kron((Rinv @ Rinv.T)[:p, :p], Sigma)
        A = np.zeros((na + 1, l, l))
        A[0] = np.eye(l)
        for i in range(1, na + 1):
            A[i] = Theta[(i - 1) * l: i * l].T
        B = np.zeros((l, m, nb))
        for j in range(m):
            B[:, j, :] = Theta[l * na + j * nb: l * na + (j + 1) * nb].T
        # A(q)(y - ȳ) = B(q)(u - ū) + c  <=>  A(q)(y - y_off) = B(q)(u - ū) with
        # A(1)(y_off - ȳ) = c (least norm where A(1) is singular: an integrator)
        y_off = ctx["y_off"] + (np.linalg.pinv(A.sum(axis=0)) @ intercept if self.center
                                else 0.0)
        self.model_ = PolynomialModel(
            A, B, nk, u_offset=ctx["u_off"], y_offset=y_off, noise_variance=Sigma,
            family="ARX", dt=ctx["dt"], u_names=ctx["kw"].get("u_names"),
            y_names=ctx["kw"].get("y_names"),
            provenance=self._provenance(ctx, {"estimator": "least squares (QR)",
                                              "orders": {"na": na, "nb": nb,
                                                         "nk": nk.tolist()}}))
        self._attach_uncertainty(Phi, E)
        return self

    def _attach_uncertainty(self, Phi, E):
        """``model_.uncertainty``: the closed form σ² (ΦᵀΦ)^-1 with the cross-output
        covariance (Ljung 1999, eq. 9.18), in the "polynomial" parametrisation."""
        from auvsid.model.uncertainty import ParameterUncertainty

        names = polynomial_parameter_names(self.model_)
        theta = polynomial_to_theta(self.model_)
        cov = _arx_theta_covariance(self.model_, self.covariance_, self.theta_.shape)
        self.model_.uncertainty = ParameterUncertainty(
            theta=theta, covariance=cov, names=names, parametrisation="polynomial",
            method="least-squares")


#: the parameters every prediction-error family shares (its orders are its own)
_PEM_CONSTRAINTS = {"nk": [Interval(Integral, 0, None), "array-like"],
                    "center": ["boolean"],
                    "initial": [StrOptions({"zero", "measured"})],
                    "max_iter": [Interval(Integral, 0, None)],
                    "tol": [Interval(Real, 0, None)]}


class _PEM(_Polynomial):
    """Prediction-error estimators, MISO per output; a family gives its ``_orders()``
    (na, nb, nc, nd, nf) and its ``_start``."""

    @_single_thread
    def fit(self, u, y=None, dt: float = 1.0, *, u_names=None, y_names=None):
        """Fit on one record or several experiments; returns self (see :class:`ARX`)."""
        ctx = self._data(u, y, dt, u_names, y_names)
        return self._pem_fit(ctx, self._orders())

    def _pem_fit(self, ctx, orders):
        na, nb, nc, nd, nf = orders
        l, m, nk, k0 = ctx["l"], ctx["m"], ctx["nk"], ctx["k0"]
        measured = self.initial == "measured"
        if measured and m > 1 and nf > 0:
            raise InputError(f"{type(self).__name__}: initial='measured' with F needs one "
                             "input (the split of y(k) among the inputs' B/F terms before the "
                             "first predicted sample is not determined); use initial='zero'")
        A = np.zeros((na + 1, l, l))
        A[0] = np.eye(l)
        B = np.zeros((l, m, nb))
        C = np.ones((l, nc + 1))
        D = np.ones((l, nd + 1))
        F = np.ones((l, m, nf + 1))
        infos, E = [], []
        for i in range(l):
            ys = [np.ascontiguousarray(yy[:, i]) for yy in ctx["ys"]]
            us = [np.ascontiguousarray(uu) for uu in ctx["us"]]
            theta0 = self._start(ys, us, orders, nk, k0)
            theta, info = gauss_newton_pem(theta0, ys, us, orders, nk, k0, measured,
                                           int(self.max_iter), float(self.tol))
            infos.append(info)
            a, b, c, d, f = split_theta(theta, na, nb, nc, nd, nf, m)
            A[1:, i, i] = a
            B[i] = b
            C[i, 1:] = c
            D[i, 1:] = d
            F[i, :, 1:] = f
            E.append(stacked_residuals(theta, ys, us, orders, nk, k0, measured, jac=False)[0])
        E = np.column_stack(E)
        n = E.shape[0]
        p_out = na + m * nb + nc + nd + m * nf
        self.n_rows_ = n
        self.n_params_ = p_out * l
        self.loss_ = float(np.linalg.det(E.T @ E / n))
        Sigma = E.T @ E / max(n - p_out, 1)
        self.refinement_ = infos
        self.model_ = PolynomialModel(
            A, B, nk, C, D, F, u_offset=ctx["u_off"], y_offset=ctx["y_off"],
            noise_variance=Sigma, family=self.family, dt=ctx["dt"],
            u_names=ctx["kw"].get("u_names"), y_names=ctx["kw"].get("y_names"),
            provenance=self._provenance(ctx, {
                "estimator": "prediction-error minimisation (damped Gauss-Newton)",
                "orders": {"na": na, "nb": nb, "nc": nc, "nd": nd, "nf": nf,
                           "nk": nk.tolist()},
                "initial": self.initial, "refinement": infos}))
        self._attach_uncertainty(ctx, orders)
        return self

    def _attach_uncertainty(self, ctx, orders):
        """``model_.uncertainty``: the Gauss-Newton covariance σ_i² (JᵢᵀJᵢ)^+ of each output's θ
        (white innovations; Ljung 1999, eq. 9.17), in the "polynomial" parametrisation."""
        from scipy.linalg import block_diag

        from auvsid.kernels.covariance import gauss_newton_covariance
        from auvsid.model.uncertainty import ParameterUncertainty

        model = self.model_
        measured = self.initial == "measured"
        names = polynomial_parameter_names(model)
        theta = polynomial_to_theta(model)
        blocks = []
        for i in range(model.n_outputs):
            ys = [np.ascontiguousarray(yy[:, i]) for yy in ctx["ys"]]
            us = [np.ascontiguousarray(uu) for uu in ctx["us"]]
            th_i = _output_theta(model, i)
            r, J = stacked_residuals(th_i, ys, us, orders, ctx["nk"], ctx["k0"], measured)
            blocks.append(gauss_newton_covariance(J, r, lags=0)[0])
        model.uncertainty = ParameterUncertainty(
            theta=theta, covariance=block_diag(*blocks), names=names,
            parametrisation="polynomial", method="gauss-newton")

    def _start(self, ys, us, orders, nk, k0):
        raise NotImplementedError


def _hannan_rissanen(ys, us, na, nb, nc, nk, k0, n_high=None):
    """ARMAX start: residuals of a high-order ARX stand for e, then one linear regression
    of y on its past, the inputs and the past residuals (Hannan & Rissanen 1982)."""
    m = us[0].shape[1]
    N = min(y.shape[0] for y in ys)
    nh = n_high or int(min(max(4 * (na + nc), 10), max(N // 20, na + nc + 1)))
    kh = max_lag(nh, max(nb, 1), nk)
    eh = []
    Phi_h = np.vstack([arx_regressors(y[:, None], u, nh, max(nb, 1), nk, kh)[0]
                       for y, u in zip(ys, us, strict=True)])
    T_h = np.concatenate([y[kh:] for y in ys])
    th = solve_least_squares(Phi_h, T_h[:, None])[0]
    off = 0
    for y in ys:
        n = y.shape[0] - kh
        r = np.zeros(y.shape[0])
        r[kh:] = T_h[off:off + n] - Phi_h[off:off + n] @ th[:, 0]
        eh.append(r)
        off += n
    k1 = max(k0, kh)
    rows, T = [], []
    for y, u, e in zip(ys, us, eh, strict=True):
        P, _ = arx_regressors(y[:, None], u, na, nb, nk, k1)
        Ec = np.column_stack([e[k1 - i: y.shape[0] - i] for i in range(1, nc + 1)]) \
            if nc else np.zeros((P.shape[0], 0))
        rows.append(np.hstack([P, Ec]))
        T.append(y[k1:])
    th = solve_least_squares(np.vstack(rows), np.concatenate(T)[:, None])[0][:, 0]
    a, b, c = th[:na], th[na:na + m * nb], th[na + m * nb:]
    return a, b, reflect_unstable(c), eh


class ARMAX(_PEM):
    """ARMAX model A(q) y = B(q) u(k - nk) + C(q) e by prediction-error minimisation.

    MISO per output: each output has its own A, B (one per input) and C.

    Parameters
    ----------
    na, nb, nc : int
    nk : int or sequence of int
    center : bool
        Identify in deviations from the data means (default False).
    initial : {"zero", "measured"}
        Predictor initial conditions (:mod:`auvsid.kernels.polynomial`): "zero" - the record
        starts at rest; "measured" - the predictor starts at the largest lag from the measured
        past with the residuals before it zero.
    max_iter : int
    tol : float

    Attributes
    ----------
    model_ : PolynomialModel
    refinement_ : list of dict
        Per output: iterations, criterion at start and end, stopping reason.
    loss_ : float
    """

    family = "ARMAX"
    _parameter_constraints = {"na": ORDER, "nb": POS_ORDER, "nc": ORDER,
                              **_PEM_CONSTRAINTS}

    def __init__(self, na=2, nb=2, nc=2, nk=1, *, center=False, initial="zero", max_iter=100,
                 tol=1e-12):
        self.na = na
        self.nb = nb
        self.nc = nc
        self.nk = nk
        self.center = center
        self.initial = initial
        self.max_iter = max_iter
        self.tol = tol

    def _orders(self):
        return int(self.na), int(self.nb), int(self.nc), 0, 0

    def _start(self, ys, us, orders, nk, k0):
        na, nb, nc, _, _ = orders
        a, b, c, _ = _hannan_rissanen(ys, us, na, nb, nc, nk, k0)
        return np.r_[a, b, c]


def _arx_start(ys, us, na, nb, nk):
    """SISO-per-output ARX (A common to the inputs): (a, b (m nb,))."""
    k = max_lag(na, nb, nk)
    Phi = np.vstack([arx_regressors(y[:, None], u, na, nb, nk, k)[0]
                     for y, u in zip(ys, us, strict=True)])
    T = np.concatenate([y[k:] for y in ys])
    th = solve_least_squares(Phi, T[:, None])[0][:, 0]
    return th[:na], th[na:]


class OE(_PEM):
    """Output-error model y = Σ_j B_j(q)/F_j(q) u_j(k - nk_j) + e by prediction-error
    minimisation (= simulation-error minimisation; MISO per output, one F per input).

    Parameters
    ----------
    nb, nf : int
    nk : int or sequence of int
    center, initial, max_iter, tol
        As :class:`ARMAX`; with initial="measured" (one input) the simulated output starts
        at the measured one.
    """

    family = "OE"
    _parameter_constraints = {"nb": POS_ORDER, "nf": ORDER,
                              **_PEM_CONSTRAINTS}

    def __init__(self, nb=2, nf=2, nk=1, *, center=False, initial="zero", max_iter=100,
                 tol=1e-12):
        self.nb = nb
        self.nf = nf
        self.nk = nk
        self.center = center
        self.initial = initial
        self.max_iter = max_iter
        self.tol = tol

    def _orders(self):
        return 0, int(self.nb), 0, 0, int(self.nf)

    def _start(self, ys, us, orders, nk, k0):
        _, nb, _, _, nf = orders
        m = us[0].shape[1]
        a, b = _arx_start(ys, us, nf, nb, nk)
        f = reflect_unstable(a)
        return np.r_[b, np.tile(f, m)]


class BJ(_PEM):
    """Box-Jenkins model y = Σ_j B_j/F_j u_j(k - nk_j) + C/D e by prediction-error
    minimisation (MISO per output).

    Parameters
    ----------
    nb, nc, nd, nf : int
    nk : int or sequence of int
    center, initial, max_iter, tol
        As :class:`ARMAX`.
    """

    family = "BJ"
    _parameter_constraints = {"nb": POS_ORDER, "nc": ORDER, "nd": ORDER, "nf": ORDER,
                              **_PEM_CONSTRAINTS}

    def __init__(self, nb=2, nc=2, nd=2, nf=2, nk=1, *, center=False, initial="zero",
                 max_iter=100, tol=1e-12):
        self.nb = nb
        self.nc = nc
        self.nd = nd
        self.nf = nf
        self.nk = nk
        self.center = center
        self.initial = initial
        self.max_iter = max_iter
        self.tol = tol

    def _orders(self):
        return 0, int(self.nb), int(self.nc), int(self.nd), int(self.nf)

    def _start(self, ys, us, orders, nk, k0):
        _, nb, nc, nd, nf = orders
        m = us[0].shape[1]
        measured = self.initial == "measured"
        # 1. the deterministic part by OE
        oe_orders = (0, nb, 0, 0, nf)
        a, b = _arx_start(ys, us, nf, nb, nk)
        th = np.r_[b, np.tile(reflect_unstable(a), m)]
        th, _ = gauss_newton_pem(th, ys, us, oe_orders, nk, k0, measured and m == 1, 30, 1e-8)
        # 2. ARMA(nd, nc) of the OE residuals v = D^-1 C e (Hannan-Rissanen)
        vs = []
        for y, u in zip(ys, us, strict=True):
            r, _ = stacked_residuals(th, [y], [u], oe_orders, nk, k0, measured and m == 1,
                                     jac=False)
            vs.append(np.r_[np.zeros(k0), r])
        zero_u = [np.zeros((v.shape[0], 1)) for v in vs]
        if nd + nc:
            d, _, c, _ = _hannan_rissanen(vs, zero_u, nd, 0, nc, np.array([0]), max(nc, nd))
        else:
            d, c = np.zeros(0), np.zeros(0)
        bb, ff = th[: m * nb], th[m * nb:]
        return np.r_[bb, c, reflect_unstable(d), ff]


def _arx_theta_covariance(model, cov_vec, shape):
    """Reorder the vec(Θ) covariance (Θ (p, l), row-major vec: entry (r, i) -> r l + i) to
    :func:`polynomial_to_theta`'s order (output by output)."""
    p, l = shape
    na, nb, m = model.na, model.nb, model.n_inputs
    idx = []
    for i in range(l):
        cols = range(l) if model.full_a else [i]
        idx += [((t - 1) * l + r) * l + i for t in range(1, na + 1) for r in cols]
        idx += [(l * na + j * nb + t) * l + i for j in range(m) for t in range(nb)]
    idx = np.asarray(idx)
    return cov_vec[np.ix_(idx, idx)]


# ----------------------------------------------------------------------------- order selection

_FAMILIES = {"arx": (ARX, ("na", "nb", "nk")), "armax": (ARMAX, ("na", "nb", "nc", "nk")),
             "oe": (OE, ("nb", "nf", "nk")), "bj": (BJ, ("nb", "nc", "nd", "nf", "nk"))}
CRITERIA = ("aic", "aicc", "bic", "fpe", "validation")


def select_orders(family, u, y=None, dt=1.0, *, criterion="aic", validation=0.3, **grid):
    """Fit every combination of the given orders and keep the best by ``criterion``.

    Parameters
    ----------
    family : {"arx", "armax", "oe", "bj"}
    u, y : the data (one record, or lists of experiments, or IOData)
    dt : float
    criterion : {"aic", "aicc", "bic", "fpe", "validation"}
        An information criterion on the identification data (Ljung 1999, §16.4), or the
        free-run fit % on the last ``validation`` fraction of each record (identified on the
        rest; the simulation starts from the state estimated on the held-out part's first
        samples).
    validation : float in (0, 1)
    **grid
        Each order (na, nb, nc, nd, nf, nk) as an int or an iterable of ints; other keyword
        arguments are passed to the estimator.

    Returns
    -------
    estimator : the best one, fitted on all the data, with ``selection_`` (the table:
    orders and score of every candidate, and the criterion).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> u = rng.normal(size=(600, 1)); y = np.zeros((600, 1))
    >>> for k in range(2, 600):
    ...     y[k] = 1.2 * y[k - 1] - 0.5 * y[k - 2] + u[k - 1] + 0.01 * rng.normal()
    >>> select_orders("arx", u, y, na=[1, 2, 3], nb=1, criterion="bic").na
    2
    """
    from auvsid.metrics import fit_percent

    key = str(family).lower()
    if key not in _FAMILIES:
        raise InputError(f"select_orders: unknown family {family!r}; valid: "
                         f"{sorted(_FAMILIES)}")
    if criterion not in CRITERIA:
        raise InputError(f"select_orders: unknown criterion {criterion!r}; valid: "
                         f"{', '.join(CRITERIA)}")
    cls, order_names = _FAMILIES[key]
    u, y, kw = unpack_experiments("select_orders", u, y, {"dt": dt, "u_names": None,
                                                           "y_names": None})
    fixed = {k: v for k, v in grid.items() if k not in order_names}
    unknown = sorted(set(fixed) - set(cls().get_params()))
    if unknown:
        raise InputError(f"select_orders: {cls.__name__} has no parameter "
                         f"{', '.join(unknown)}; its orders are {', '.join(order_names)}")
    axes = {}
    for k in order_names:
        v = grid.get(k, cls().get_params()[k])
        axes[k] = [int(x) for x in (v if np.iterable(v) and not isinstance(v, str) else [v])]
    if not all(axes.values()):
        raise InputError("select_orders: every order range must hold at least one value")
    us = u if isinstance(u, list) else [u]
    ys = y if isinstance(y, list) else [y]
    table, best = [], None
    for combo in itertools.product(*axes.values()):
        params = dict(zip(axes, combo, strict=True))
        est = cls(**params, **fixed)
        try:
            if criterion == "validation":
                if not 0 < validation < 1:
                    raise InputError("select_orders: validation must be in (0, 1)")
                cut = [int(round((1 - validation) * np.asarray(a).shape[0])) for a in us]
                est.fit([np.asarray(a)[:c] for a, c in zip(us, cut, strict=True)],
                        [np.asarray(b)[:c] for b, c in zip(ys, cut, strict=True)], kw["dt"])
                scores = []
                for a, b, c in zip(us, ys, cut, strict=True):
                    a, b = np.asarray(a, float)[c:], np.asarray(b, float)
                    b = (b[:, None] if b.ndim == 1 else b)[c:]
                    w = max(est.model_.max_lag, 10)
                    sim = est.model_.simulate(a, y_init=b[:w])
                    scores.append(float(np.mean(fit_percent(b[w:], sim[w:]))))
                score = -float(np.mean(scores))
            else:
                est.fit(u, y, kw["dt"])
                score = est.criterion(criterion)
        except InputError as exc:
            table.append({**params, "score": None, "error": str(exc)})
            continue
        table.append({**params, "score": float(score)})
        if np.isfinite(score) and (best is None or score < best[0]):
            best = (score, params)
    if best is None:
        raise InputError("select_orders: no candidate could be fitted: "
                         + "; ".join(t.get("error", "") for t in table[:3]))
    est = cls(**best[1], **fixed).fit(u, y, kw["dt"])
    est.selection_ = {"criterion": criterion, "chosen": best[1], "table": table,
                      "note": ("score = -mean fit % on the held-out part" if
                               criterion == "validation" else f"score = {criterion.upper()}")}
    return est
