"""PNLSS: polynomial nonlinear state-space identification by simulation-error minimisation.

Start from a linear subspace model of order n (MOESP), then minimise the free-run error of

    x(k+1) = A x + B u + E zeta(x),   y = C x + D u + F zeta(x) + d

over every parameter and each experiment's initial state with
:func:`scipy.optimize.least_squares`, the Jacobian computed exactly by forward sensitivities
(:func:`auvsid.kernels.pnlss.pnlss_sensitivity`; Paduart et al., Automatica 46(4):647-656,
2010; docs/theory/pem.md).
"""

from __future__ import annotations

import time
from numbers import Integral, Real

import numpy as np
from scipy.optimize import least_squares

from auvsid._params import Interval, SequenceOf, validate_params
from auvsid._validation import InputError
from auvsid.identify._base import (
    BaseEstimator,
    check_dt,
    check_experiments,
    is_experiment_list,
    validate_io,
)
from auvsid.kernels.pnlss import monomial_exponents, pnlss_free_run, pnlss_sensitivity
from auvsid.model.pnlss import STATE_LIMIT, PNLSSModel

__all__ = ["PNLSS", "pnlss_problem"]


def _sizes(n, m, l, nz):
    return [("A", (n, n)), ("B", (n, m)), ("C", (l, n)), ("D", (l, m)), ("E", (n, nz)),
            ("F", (l, nz)), ("d", (l,))]


def pack(A, B, C, D, E, F, d):
    """theta of the model part (row-major blocks, as the sensitivity kernel orders them)."""
    return np.concatenate([np.ravel(a) for a in (A, B, C, D, E, F, d)])


def unpack(theta, n, m, l, nz):
    """Inverse of :func:`pack`: the tuple (A, B, C, D, E, F, d)."""
    out, o = [], 0
    for _, shape in _sizes(n, m, l, nz):
        k = int(np.prod(shape))
        out.append(np.ascontiguousarray(theta[o:o + k].reshape(shape)))
        o += k
    return tuple(out)


class _Problem:
    """Residuals and Jacobian of the stacked free-run errors of several experiments.

    theta = [theta_model (p_m,), x0_0 (n,), x0_1 (n,), ...]; residuals sample-major per
    experiment, experiments one after another.
    """

    def __init__(self, dus, dys, n, P, sc):
        self.dus = [np.ascontiguousarray(a, dtype=float) for a in dus]
        self.dys = [np.asarray(a, dtype=float).ravel() for a in dys]
        self.n, self.P, self.sc = n, np.ascontiguousarray(P), np.ascontiguousarray(sc)
        self.m, self.l, self.nz = self.dus[0].shape[1], dys[0].shape[1], P.shape[0]
        self.p_m = sum(int(np.prod(s)) for _, s in _sizes(n, self.m, self.l, self.nz))
        self.n_res = sum(len(y) for y in self.dys)

    def _split(self, theta):
        mats = unpack(theta[:self.p_m], self.n, self.m, self.l, self.nz)
        x0s = theta[self.p_m:].reshape(len(self.dus), self.n)
        return mats, x0s

    def residuals(self, theta):
        mats, x0s = self._split(theta)
        r = []
        for du, dy, x0 in zip(self.dus, self.dys, x0s, strict=True):
            Y, _, _ = pnlss_free_run(*mats, self.P, self.sc, du, np.ascontiguousarray(x0),
                                     STATE_LIMIT)
            e = Y.ravel() - dy
            r.append(np.where(np.isfinite(e), e, 1e3 * (1.0 + np.abs(dy))))
        return np.concatenate(r)

    def jacobian(self, theta):
        mats, x0s = self._split(theta)
        J = np.zeros((self.n_res, len(theta)))
        row, n = 0, self.n
        for i, (du, x0) in enumerate(zip(self.dus, x0s, strict=True)):
            _, Ji, _ = pnlss_sensitivity(*mats, self.P, self.sc, du, np.ascontiguousarray(x0),
                                         STATE_LIMIT)
            k = Ji.shape[0]
            J[row:row + k, :self.p_m] = Ji[:, :self.p_m]
            J[row:row + k, self.p_m + i * n:self.p_m + (i + 1) * n] = Ji[:, self.p_m:]
            row += k
        return np.where(np.isfinite(J), J, 0.0)


def pnlss_problem(model, u, y, x0s):
    """The criterion of :class:`PNLSS` for a model and data: ``(problem, theta)``, for tests.

    ``problem.residuals(theta)`` (n_res,) and ``problem.jacobian(theta)`` (n_res, p).
    """
    us, ys = ([u], [y]) if not is_experiment_list(u) else (u, y)
    dus = [np.atleast_2d(np.asarray(a, float).reshape(len(a), -1)) - model.u_offset for a in us]
    dys = [np.asarray(a, float).reshape(len(a), -1) - model.y_offset for a in ys]
    prob = _Problem(dus, dys, model.n_states, model.exponents, model.state_scale)
    theta = np.concatenate([pack(model.A, model.B, model.C, model.D, model.E, model.F,
                                 np.zeros(model.n_outputs)),
                            np.ravel(np.asarray(x0s, float))])
    return prob, theta


class PNLSS(BaseEstimator):
    """Polynomial nonlinear state-space model by simulation-error minimisation.

    Parameters
    ----------
    order : int >= 1
        State dimension n.
    degrees : sequence of int >= 2
        Total degrees of the state monomials zeta (default (2, 3)).
    horizon : int, optional
        Block rows of the MOESP start (default: its own).
    max_nfev : int >= 1
        Evaluation budget of the least-squares solver.
    ftol, xtol, gtol : float > 0
        Its tolerances.
    uncertainty : bool
        Attach the Gauss-Newton covariance of the model parameters (initial states
        marginalised; residual colour by :func:`auvsid.kernels.covariance.gauss_newton_covariance`)
        as ``model_.uncertainty`` (parametrisation ``"pnlss"``).

    Attributes
    ----------
    model_ : PNLSSModel
        With ``provenance["pnlss"]`` (start and end criterion, nfev, stop reason, x0 of
        every experiment, ``fit_seconds``).

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model.pnlss import PNLSSModel
    >>> true = PNLSSModel([[0.6]], [[1.0]], [[1.0]], [[0.0]], [[0.1, -0.05]], [[0.05, 0.0]])
    >>> u = np.random.default_rng(0).uniform(-1, 1, (400, 1))
    >>> est = PNLSS(order=1).fit(u, true.simulate(u))
    >>> bool(est.model_.provenance["pnlss"]["end_criterion"] < 1e-20)
    True
    """

    _accepts_experiments = True

    _parameter_constraints = {
        "order": [Interval(Integral, 1, None)],
        "degrees": [SequenceOf([Interval(Integral, 2, None)])],
        "horizon": [Interval(Integral, 1, None), None],
        "max_nfev": [Interval(Integral, 1, None)],
        "ftol": [Interval(Real, 0, None, closed="neither")],
        "xtol": [Interval(Real, 0, None, closed="neither")],
        "gtol": [Interval(Real, 0, None, closed="neither")],
        "uncertainty": ["boolean"],
    }

    def __init__(self, order=2, degrees=(2, 3), horizon=None, max_nfev=300, ftol=1e-12,
                 xtol=1e-12, gtol=1e-12, uncertainty=True):
        self.order = order
        self.degrees = degrees
        self.horizon = horizon
        self.max_nfev = max_nfev
        self.ftol = ftol
        self.xtol = xtol
        self.gtol = gtol
        self.uncertainty = uncertainty

    def fit(self, u, y, dt=None, *, u_names=None, y_names=None):
        """Fit on one experiment (u (N, m), y (N, l)) or several (lists of them).

        Returns
        -------
        self
        """
        from auvsid.identify import MOESP
        from auvsid.model.simulation import x0_least_squares

        validate_params(self)
        if len(self.degrees) == 0:
            raise InputError("PNLSS: degrees must name at least one degree")
        if is_experiment_list(u):
            us, ys = check_experiments("PNLSS.fit", u, y)
        else:
            u1, y1 = validate_io(u, y)
            us, ys = [u1], [y1]
        dt = 1.0 if dt is None else check_dt(dt, "PNLSS")
        n = int(self.order)
        if min(len(a) for a in us) < 4 * n + 2:
            raise InputError(f"PNLSS.fit: each experiment needs at least {4 * n + 2} samples")
        t0 = time.perf_counter()
        kw = {} if self.horizon is None else {"horizon": self.horizon}
        lin = MOESP(order=n, **kw).fit(us if len(us) > 1 else us[0],
                                       ys if len(ys) > 1 else ys[0], dt=dt).model_
        if not lin.is_linear:
            raise InputError("PNLSS: the subspace start is not linear")
        A, B, C, D = (np.array(lin.A), np.array(lin.M), np.array(lin.C), np.array(lin.N1))
        uo, yo = np.array(lin.u_offset), np.array(lin.y_offset)
        dus = [a - uo for a in us]
        dys = [a - yo for a in ys]
        # initial states of the linear start and the state scale of its free runs
        x0s, Xs = [], []
        for du, dy in zip(dus, dys, strict=True):
            lin0 = PNLSSModel(A, B, C, D, np.zeros((n, 1)), np.zeros((C.shape[0], 1)),
                              exponents=[[2] + [0] * (n - 1)])
            Y0, X0, _ = pnlss_free_run(*lin0._args(), np.ascontiguousarray(du), np.zeros(n),
                                       STATE_LIMIT)
            x0 = x0_least_squares(A, C, dy - Y0)
            x0s.append(x0)
            Xs.append(pnlss_free_run(*lin0._args(), np.ascontiguousarray(du), x0,
                                     STATE_LIMIT)[1])
        sc = np.std(np.vstack(Xs), axis=0)
        sc = np.where(sc > 0, sc, 1.0)
        P = monomial_exponents(n, tuple(int(d) for d in self.degrees))
        nz = P.shape[0]
        l = C.shape[0]
        prob = _Problem(dus, dys, n, P, sc)
        theta0 = np.concatenate([pack(A, B, C, D, np.zeros((n, nz)), np.zeros((l, nz)),
                                      np.zeros(l)), np.ravel(x0s)])
        r0 = prob.residuals(theta0)
        c0 = float(r0 @ r0) / len(r0)
        res = least_squares(prob.residuals, theta0, jac=prob.jacobian, method="trf",
                            x_scale="jac", max_nfev=int(self.max_nfev), ftol=self.ftol,
                            xtol=self.xtol, gtol=self.gtol)
        c1 = float(res.fun @ res.fun) / len(res.fun)
        theta, reason = res.x, str(res.message)
        if not (c1 <= c0):   # never worse than the start
            theta, c1, reason = theta0, c0, "start kept: the solver did not lower the criterion"
        mats, x0f = prob._split(theta)
        A1, B1, C1, D1, E1, F1, d1 = mats
        self.model_ = PNLSSModel(
            A1, B1, C1, D1, E1, F1, exponents=P, state_scale=sc, u_offset=uo,
            y_offset=yo + d1, dt=dt, u_names=u_names, y_names=y_names,
            provenance={"estimator": "PNLSS", "params": {"order": n,
                                                         "degrees": list(self.degrees)},
                        "pnlss": {"start_criterion": c0, "end_criterion": c1,
                                  "nfev": int(res.nfev), "njev": int(res.njev or 0),
                                  "status": int(res.status), "stop_reason": reason,
                                  "x0": x0f.tolist(),
                                  "fit_seconds": time.perf_counter() - t0}})
        if self.uncertainty:
            self.model_.uncertainty = _uncertainty(prob, theta, self.model_)
        self.x0_ = x0f
        return self


def _uncertainty(prob, theta, model):
    """Gauss-Newton covariance of the model parameters at the optimum (x0 marginalised)."""
    from auvsid.kernels.covariance import gauss_newton_covariance
    from auvsid.model.pnlss import PARAMETRISATION, pnlss_to_theta
    from auvsid.model.uncertainty import ParameterUncertainty

    r, J = prob.residuals(theta), prob.jacobian(theta)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
        return None
    cov, info = gauss_newton_covariance(J, r, n_outputs=prob.l)
    pm = prob.p_m
    theta_m, names = pnlss_to_theta(model)
    return ParameterUncertainty(
        theta_m, cov[:pm, :pm], names, PARAMETRISATION,
        "gauss-newton" if info["method"] == "white" else "sandwich",
        {"rank": int(info["rank"]), "n_params": len(theta), "lags": int(info["lags"]),
         "sigma2": float(info["sigma2"]), "dof": int(info["dof"]),
         "n_residuals": int(prob.n_res), "null_dimension": int(len(theta) - info["rank"]),
         "includes_initial_states": True})
