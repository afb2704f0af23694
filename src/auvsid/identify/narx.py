"""Polynomial NARX by least squares, refined by its own simulation error (output error).

Two steps (docs/theory/narx.md):

1. **Equation error.** The one-step regression z(k) = Θᵀ φ(ρ(k)) over every experiment's
   rows (a row never pairs samples of two experiments), by least squares: cheap, but biased
   by output noise, which enters the regressors (Ljung 1999, §7.3).
2. **Output error** (``focus="simulation"``). Θ is refined to minimise the free-run error
   Σ_e Σ_k ‖z_e(k) - ẑ_e(k; Θ)‖² of every experiment, each started from its first measured
   samples, by the trust-region reflective method of :func:`scipy.optimize.least_squares`
   from the least-squares start (Ljung 1999, §4.2 "output-error model"; for polynomial
   models Paduart et al. 2010 refine the same way). The refined Θ is kept only if it
   lowers that criterion, so refinement never worsens what it minimises, and the stopping
   reason is recorded in ``model_.provenance["refinement"]``. The Jacobian is analytic:
   the forward sensitivities of the free run
   (:func:`auvsid.kernels.narx.narx_free_run_sensitivity`), one extended run per
   accepted point instead of one run per coefficient. With ``balance`` each output is
   weighted by the inverse of its start error (several outputs).

Several experiments (lists of arrays or of IOData, as for every estimator) share one Θ and
one operating point (the pooled means); each experiment's initial past is its own measured
first samples.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._params import Integral, Interval, Real, StrOptions
from auvsid._validation import InputError
from auvsid.identify._base import (
    BaseEstimator,
    _single_thread,
    check_dt,
    unpack_experiments,
    validate_experiments,
)
from auvsid.kernels.narx import (
    narx_free_run,
    narx_free_run_sensitivity,
    narx_regressors,
    narx_term_matrix,
)
from auvsid.model.narx import NARXModel, _eval_terms

__all__ = ["NARX", "output_error_jacobian", "output_error_residuals", "parity_mask"]

#: free runs during refinement stop beyond this many identification spans (scaled units)
REFINE_LIMIT = 5.0


def output_error_residuals(theta, P, Q, na, nb, nk, ws, zs, k0, limit, mask=None,
                           weights=None):
    """Stacked free-run errors of every experiment, weighted as the fit % of each run.

    Experiment e runs from its measured first k0 samples (``z_head``); its residuals are
    (ẑ_e(k) - z_e(k)) / s_e / sqrt(N_e - k0) for k >= k0, with s_e (l,) the spread of each
    output over that experiment (``weights`` = 1/s_e): every run and channel counts as its
    fit % does, whatever its amplitude. A run stopped by the guard counts ``limit`` as the
    error of every sample after the stop (large, finite: the optimiser steps back).

    Parameters
    ----------
    theta : ndarray, shape (n_free,)
        The free coefficients: Θ raveled (C order), or Θ[mask] when ``mask`` is given.
    ws, zs : list of ndarray
        Scaled inputs (N_e, m) and outputs (N_e, l) of each experiment.
    mask : ndarray of bool, shape (n_terms, l), optional
        Which coefficients are free (the others are zero).
    weights : list of ndarray, shape (l,), optional
        Per-experiment channel weights (default 1).

    Returns
    -------
    ndarray, shape (Σ_e (N_e - k0) l,)
    """
    l = zs[0].shape[1]
    if mask is None:
        Theta = theta.reshape(-1, l)
    else:
        Theta = np.zeros(mask.shape)
        Theta[mask] = theta
    out = []
    for e, (w, z) in enumerate(zip(ws, zs, strict=True)):
        x0 = _past_from_head(z, w, na, nb, nk)
        Z, stop, _ = narx_free_run(Theta, P, Q, na, nb, nk, w, x0,
                                   np.ascontiguousarray(z[:k0]), limit)
        r = Z[k0:] - z[k0:]
        if stop >= 0:
            r[stop - k0:] = limit
        if weights is not None:
            r = r * weights[e]
        out.append(r.ravel() / np.sqrt(max(z.shape[0] - k0, 1)))
    return np.concatenate(out)


def output_error_jacobian(theta, P, Q, na, nb, nk, ws, zs, k0, limit, mask=None,
                          weights=None):
    """Residuals of :func:`output_error_residuals` and their analytic Jacobian.

    The Jacobian is the forward sensitivity of each experiment's free run
    (:func:`auvsid.kernels.narx.narx_free_run_sensitivity`) scaled as its residuals; rows
    after a guard stop (a constant residual) are zero.

    Parameters
    ----------
    As :func:`output_error_residuals`.

    Returns
    -------
    r : ndarray, shape (Σ_e (N_e - k0) l,)
    J : ndarray, shape (Σ_e (N_e - k0) l, n_free)
    """
    l = zs[0].shape[1]
    if mask is None:
        Theta = theta.reshape(-1, l)
        free = np.arange(Theta.size, dtype=np.int64)
    else:
        Theta = np.zeros(mask.shape)
        Theta[mask] = theta
        free = np.flatnonzero(mask.ravel()).astype(np.int64)
    Theta = np.ascontiguousarray(Theta)
    rs, Js = [], []
    for e, (w, z) in enumerate(zip(ws, zs, strict=True)):
        x0 = _past_from_head(z, w, na, nb, nk)
        Z, stop, S = narx_free_run_sensitivity(Theta, P, Q, na, nb, nk, w, x0,
                                               np.ascontiguousarray(z[:k0]), limit, free)
        r = Z[k0:] - z[k0:]
        Se = S[k0:]
        if stop >= 0:
            r[stop - k0:] = limit
        scale = np.full(l, 1.0 / np.sqrt(max(z.shape[0] - k0, 1)))
        if weights is not None:
            scale = scale * weights[e]
        rs.append((r * scale).ravel())
        Js.append((Se * scale[None, :, None]).reshape(-1, free.size))
    return np.concatenate(rs), np.vstack(Js)


def parity_mask(P, output_parity, input_parity, l, m, na, nb):
    """Coefficients allowed by a mirror symmetry, shape (n_terms, l) of bool.

    A port-starboard symmetric vehicle is unchanged by the reflection that flips the sign of
    the "odd" signals (sway v, roll p, yaw r, rudder δ) and keeps the "even" ones (surge u,
    heave w, pitch q, propeller, stern planes): an odd output's equation holds only terms odd
    in the odd signals, an even output's only even terms (Abkowitz 1964; Fossen 2011, §6.7).
    The constant is kept in every equation (a single propeller's asymmetry). |x| is even,
    so a term's parity is that of its P exponents.

    >>> from auvsid.kernels.narx import narx_term_matrix
    >>> P, Q = narx_term_matrix(2, 1, 1, 1, degree=2, cross=True)
    >>> parity_mask(P, [0, 1], [1], 2, 1, 1, 1).astype(int).T.tolist()
    [[1, 1, 0, 0, 1, 1, 0, 0, 1], [1, 0, 1, 1, 0, 0, 1, 1, 0]]
    """
    par_reg = np.r_[np.tile(np.asarray(output_parity, dtype=np.int64), na),
                    np.tile(np.asarray(input_parity, dtype=np.int64), nb)]
    term_par = (P @ par_reg) % 2
    mask = term_par[:, None] == np.asarray(output_parity, dtype=np.int64)[None, :]
    mask[0, :] = True  # the constant
    return mask


def _past_from_head(z, w, na, nb, nk):
    """The past at sample 0 (steady at the first sample); the head overrides the outputs."""
    d = max(nk + nb - 1, 0)
    return np.concatenate([np.tile(z[0], na), np.tile(w[0], d)])


class NARX(BaseEstimator):
    """Polynomial nonlinear ARX model, least squares then output-error refinement.

    Parameters
    ----------
    na : int
        Output lags (>= 1).
    nb : int
        Input taps (>= 0), u(k-nk) .. u(k-nk-nb+1).
    nk : int
        Input delay (0: the input acts at once, a feedthrough).
    degree : int
        Largest power of an output in the feedback terms (1: linear ARX).
    nonlinear_lags : int
        Output lags that get the feedback terms.
    input_degree : int
        Largest power of an input (the static input nonlinearity of a Hammerstein model).
    cross : bool
        Products of distinct channels at their first lag (v r, u δ, ...; degree 3: v² r).
    abs_terms : bool
        Sign-preserving quadratics |x| x (cross-flow drag).
    focus : {"simulation", "prediction"}
        "simulation": refine by output error; "prediction": the least-squares (one-step
        prediction error) estimate.
    max_nfev : int
        Budget of criterion evaluations of the refinement.
    balance : bool
        Several outputs: weight each output's free-run error in the refinement by the
        inverse of its mean square at the least-squares start (the maximum-likelihood
        weighting for per-output error variances, fixed at the start), so that the
        refinement does not trade the outputs the start already predicts well for the
        one it predicts worst; the criterion minimised (and never worsened) is that
        weighted one.
    jacobian : {"analytic", "fd"}
        Jacobian of the refinement: the forward sensitivities of the free run (one extended
        run per point), or forward finite differences (one free run per coefficient and
        point; the baseline).
    ridge : float >= 0
        Ridge penalty on the non-constant terms of the least-squares start, relative to
        the number of rows.
    output_parity, input_parity : sequence of {0, 1}, optional
        A mirror symmetry of the vehicle (:func:`parity_mask`): 1 for a signal that changes
        sign under the port-starboard reflection (v, p, r, rudder), 0 for one that does not
        (u, w, q, propeller); an output's equation then keeps only terms of its own parity,
        and the odd signals are not centred. Both or neither.

    Attributes
    ----------
    model_ : NARXModel
    cost_ls_, cost_ : float
        Output-error criterion (mean squared scaled free-run error) of the least-squares
        start and of the returned model.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.uniform(-1, 1, (400, 1)); y = np.zeros((400, 1))
    >>> for k in range(1, 400):
    ...     y[k] = 0.5 * y[k - 1] - 0.2 * y[k - 1] ** 3 + u[k - 1]
    >>> est = NARX(na=1, nb=1, nk=1, degree=3).fit(u, y)
    >>> bool(np.abs(est.model_.simulate(u, y_init=y[:2]) - y).max() < 1e-8)
    True
    """

    _accepts_experiments = True

    _parameter_constraints: dict = {
        "na": [Interval(Integral, 1, None)],
        "nb": [Interval(Integral, 0, None)],
        "nk": [Interval(Integral, 0, None)],
        "degree": [Interval(Integral, 1, 5)],
        "nonlinear_lags": [Interval(Integral, 1, None)],
        "input_degree": [Interval(Integral, 1, 5)],
        "cross": ["boolean"],
        "abs_terms": ["boolean"],
        "focus": [StrOptions({"simulation", "prediction"})],
        "max_nfev": [Interval(Integral, 1, None)],
        "ridge": [Interval(Real, 0, None)],
        "output_parity": ["array-like", None],
        "input_parity": ["array-like", None],
        "balance": ["boolean"],
        "jacobian": [StrOptions({"analytic", "fd"})],
    }

    def __init__(self, na=2, nb=2, nk=0, *, degree=3, nonlinear_lags=1, input_degree=1,
                 cross=False, abs_terms=False, focus="simulation", max_nfev=100, ridge=0.0,
                 output_parity=None, input_parity=None, balance=False, jacobian="analytic"):
        self.balance = balance
        self.jacobian = jacobian
        self.na = na
        self.nb = nb
        self.nk = nk
        self.degree = degree
        self.nonlinear_lags = nonlinear_lags
        self.input_degree = input_degree
        self.cross = cross
        self.abs_terms = abs_terms
        self.focus = focus
        self.max_nfev = max_nfev
        self.ridge = ridge
        self.output_parity = output_parity
        self.input_parity = input_parity

    @property
    def order_(self) -> int:
        """The model's state dimension (past outputs and inputs)."""
        self._check_fitted()
        return self.model_.n_states

    @_single_thread
    def fit(self, u, y=None, dt: float = 1.0, *, u_names=None, y_names=None):
        """Fit on one record or several experiments; returns self.

        Parameters
        ----------
        u : array_like, shape (n_samples, m), or list of such arrays (one per experiment)
        y : array_like, shape (n_samples, l), or list of such arrays
        dt : float
        u_names, y_names : list of str, optional
        """
        from auvsid._params import validate_params

        validate_params(self)
        u, y, kw = unpack_experiments("NARX.fit", u, y,
                                      {"dt": dt, "u_names": u_names, "y_names": y_names})
        dt = check_dt(kw["dt"], "NARX.fit")
        if y is None:
            raise InputError("NARX.fit needs the outputs y (or one IOData holding u and y)")
        na, nb, nk = int(self.na), int(self.nb), int(self.nk)
        us, ys = validate_experiments("NARX.fit", u, y, check_inputs=bool(nb))
        m, l = us[0].shape[1], ys[0].shape[1]
        U, Y = np.vstack(us), np.vstack(ys)
        y_mean, y_scale = Y.mean(axis=0), Y.std(axis=0)
        u_mean, u_scale = U.mean(axis=0), np.where(U.std(axis=0) > 0, U.std(axis=0), 1.0)
        out_par, in_par = self._parities(l, m)
        if out_par is not None:  # odd signals keep their zero: the reflection is about it
            y_mean = np.where(out_par == 1, 0.0, y_mean)
            u_mean = np.where(in_par == 1, 0.0, u_mean)
            y_scale = np.sqrt(np.mean((Y - y_mean) ** 2, axis=0))
            u_scale = np.sqrt(np.mean((U - u_mean) ** 2, axis=0))
            u_scale = np.where(u_scale > 0, u_scale, 1.0)
        zs = [np.ascontiguousarray((a - y_mean) / y_scale) for a in ys]
        ws = [np.ascontiguousarray((a - u_mean) / u_scale) for a in us]
        P, Q = narx_term_matrix(l, m, na, nb, degree=int(self.degree),
                                nonlinear_lags=int(self.nonlinear_lags), cross=bool(self.cross),
                                abs_terms=bool(self.abs_terms),
                                input_degree=int(self.input_degree))
        n_terms = P.shape[0]
        k0 = max(na, nk + nb - 1)
        for i, z in enumerate(zs):
            if z.shape[0] <= k0 + 1:
                raise InputError(f"NARX.fit: experiment {i} has {z.shape[0]} samples; the "
                                 f"lags (na={na}, nk+nb-1={nk + nb - 1}) need at least "
                                 f"{k0 + 2}")
        # 1. equation error: rows formed inside each experiment, stacked
        rows = [narx_regressors(z, w, na, nb, nk) for z, w in zip(zs, ws, strict=True)]
        Phi = np.vstack([_eval_terms(R, P, Q) for R, _ in rows])
        T = np.vstack([z[k0:] for z in zs])
        if Phi.shape[0] < 2 * n_terms:
            raise InputError(f"NARX.fit: data too short: {n_terms} terms per output need at "
                             f"least {2 * n_terms} regression rows over all experiments, got "
                             f"{Phi.shape[0]}; give more data or fewer terms")
        mask = (None if out_par is None
                else parity_mask(P, out_par, in_par, l, m, na, nb))
        Theta = _masked_lstsq(Phi, T, float(self.ridge) * Phi.shape[0], mask)
        limit = np.full(l, REFINE_LIMIT * max(float(np.ptp(np.vstack(zs))), 1.0))
        lo, hi = Y.min(axis=0), Y.max(axis=0)
        # each run and channel weighted by its own spread (the fit % of each run)
        weights = [1.0 / np.maximum(z[k0:].std(axis=0), 1e-3) for z in zs]
        resid_args = (P, Q, na, nb, nk, ws, zs, k0, limit, mask, weights)
        free = Theta.ravel() if mask is None else Theta[mask]
        r0 = output_error_residuals(free, *resid_args)
        self.cost_ls_ = float(np.sum(r0 ** 2) / len(zs))
        refinement = {"focus": self.focus}
        opt = None
        if self.focus == "simulation":
            refine_args, cost0 = resid_args, self.cost_ls_
            if self.balance and l > 1:
                # each output weighted by 1/V_c of the start's free-run error: the
                # weighted least-squares step of the maximum-likelihood criterion
                # Σ_c log V_c(θ) (Gaussian errors of unknown variance per output, Ljung
                # 1999, §7.4), its weights taken at the start
                refine_args = resid_args[:-1] + (_balanced_weights(r0, weights, l),)
                cost0 = float(np.sum(output_error_residuals(free, *refine_args) ** 2)
                              / len(zs))
            free, refinement, opt = _refine(free, refine_args, cost0, len(zs),
                                            int(self.max_nfev), self.jacobian)
            refinement["balanced"] = bool(self.balance and l > 1)
            if mask is None:
                Theta = free.reshape(-1, l)
            else:
                Theta = np.zeros(mask.shape)
                Theta[mask] = free
        self.cost_ = float(np.sum(output_error_residuals(free, *resid_args) ** 2)
                           / len(zs))
        self.model_ = NARXModel(
            Theta, P, Q, na, nb, nk, y_mean=y_mean, y_scale=y_scale, u_mean=u_mean,
            u_scale=u_scale, y_range=np.vstack([lo, hi]), dt=dt, u_names=kw.get("u_names"),
            y_names=kw.get("y_names"),
            provenance={"method": "NARX", "estimator": "NARX", "params": self.get_params(),
                        "n_experiments": len(zs), "n_samples": int(Y.shape[0]),
                        "parity": None if out_par is None else
                        {"outputs": out_par.tolist(), "inputs": in_par.tolist()},
                        "refinement": refinement})
        if opt is not None:  # Gauss-Newton covariance at the output-error optimum
            self.model_.uncertainty = _oe_uncertainty(self.model_, opt, mask, l)
        return self

    def _parities(self, l, m):
        """The validated (output_parity, input_parity) as int arrays, or (None, None)."""
        if self.output_parity is None and self.input_parity is None:
            return None, None
        if self.output_parity is None or self.input_parity is None:
            raise InputError("NARX: give output_parity and input_parity together (one "
                             "0/1 entry per output and per input)")
        out = []
        for name, val, n in (("output_parity", self.output_parity, l),
                             ("input_parity", self.input_parity, m)):
            a = np.asarray(val)
            if a.shape != (n,) or not np.all(np.isin(a, (0, 1))):
                raise InputError(f"NARX: {name} must hold {n} entries of 0 or 1, got {val!r}")
            out.append(a.astype(np.int64))
        return out[0], out[1]


def _ridge_lstsq(Phi, T, lam):
    """Θ = argmin ‖Φ Θ - T‖² + lam ‖W Θ‖², W penalising every column but the constant."""
    if lam <= 0:
        return np.linalg.lstsq(Phi, T, rcond=None)[0]
    w = np.ones(Phi.shape[1])
    w[0] = 0.0
    A = np.vstack([Phi, np.sqrt(lam) * np.diag(w)])
    B = np.vstack([T, np.zeros((Phi.shape[1], T.shape[1]))])
    return np.linalg.lstsq(A, B, rcond=None)[0]


def _masked_lstsq(Phi, T, lam, mask):
    """Least squares per output on the terms ``mask`` allows (all without a mask)."""
    if mask is None:
        return _ridge_lstsq(Phi, T, lam)
    Theta = np.zeros(mask.shape)
    for c in range(T.shape[1]):
        cols = np.flatnonzero(mask[:, c])
        Theta[cols, c] = _ridge_lstsq(Phi[:, cols], T[:, c:c + 1], lam)[:, 0]
    return Theta


def _balanced_weights(r0, weights, l):
    """Per-experiment channel weights times 1/sqrt(V_c / mean V), V_c the mean squared
    (weighted) start residual of output c over all experiments."""
    v = np.mean(r0.reshape(-1, l) ** 2, axis=0)
    bal = 1.0 / np.sqrt(np.maximum(v / np.mean(v), 1e-12))
    return [w * bal for w in weights]


class _Criterion:
    """Residuals and analytic Jacobian of the output-error criterion from one sensitivity
    run per point: the optimiser asks for the Jacobian at the point whose residuals it
    has just accepted, and gets it without a second run.

    The optimiser is handed the problem compressed by a QR factorisation at each point,
    [J r] = Q [[R, Qᵀ r], [0, ±‖r - Q Qᵀ r‖]]: residuals [Qᵀ r, ‖r - Q Qᵀ r‖] (n + 1 entries)
    and Jacobian [R; 0].
    They have the same cost ½‖r‖², gradient Jᵀ r, Gauss-Newton matrix JᵀJ = RᵀR, column
    norms and singular values, and the same projections of the residual on the left
    singular vectors, so the trust-region steps are those of the full problem; its SVD is
    of an (n + 1) × n matrix instead of an (N l) × n one (Björck 1996, §2.4 on least
    squares through QR)."""

    def __init__(self, resid_args):
        self.args = resid_args
        self.x = None
        self.n_runs = 0

    def _at(self, x):
        if self.x is None or not np.array_equal(x, self.x):
            r, J = output_error_jacobian(x, *self.args)
            n = J.shape[1]
            if J.shape[0] > n + 1 and np.all(np.isfinite(J)) and np.all(np.isfinite(r)):
                # R of [J r] = Q [[R, Qᵀ r], [0, ±‖r - Q Qᵀ r‖]] (no Q formed)
                Ra = np.linalg.qr(np.column_stack([J, r]), mode="r")
                self.r = np.concatenate([Ra[:n, n], [abs(Ra[n, n])]])
                self.J = np.vstack([Ra[:n, :n], np.zeros((1, n))])
            else:
                self.r, self.J = r, J
            self.x = np.array(x, copy=True)
            self.n_runs += 1

    def residuals(self, x):
        self._at(x)
        return self.r

    def jacobian(self, x):
        self._at(x)
        return self.J


def _refine(free, resid_args, cost0, n_exp, max_nfev, jacobian="analytic"):
    """Output-error refinement of the free coefficients (trust-region reflective, analytic
    Jacobian by default); keeps the start if it is not better. Returns (free, info,
    result)."""
    from scipy.optimize import least_squares

    crit = _Criterion(resid_args)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        if jacobian == "fd":  # the baseline: one free run per coefficient and point
            res = least_squares(output_error_residuals, free, args=resid_args,
                                method="trf", x_scale="jac", max_nfev=max_nfev)
        else:                 # one sensitivity run per point, the problem compressed
            res = least_squares(crit.residuals, free, jac=crit.jacobian, method="trf",
                                x_scale="jac", max_nfev=max_nfev)
            res.fun, res.jac = output_error_jacobian(res.x, *resid_args)
    cost = float(np.sum(res.fun ** 2) / n_exp)
    info = {"focus": "simulation", "method": "trust-region reflective (scipy)",
            "nfev": int(res.nfev), "njev": int(res.njev or 0),
            "sensitivity_runs": crit.n_runs,
            "jacobian": ("finite differences (scipy 2-point)" if jacobian == "fd" else
                         "analytic (forward sensitivities)"),
            "status": int(res.status), "message": str(res.message),
            "criterion_start": cost0, "criterion": min(cost, cost0)}
    if not (np.isfinite(cost) and cost < cost0):
        info["kept"] = "least-squares start (the refinement did not lower the criterion)"
        return free, info, None
    info["kept"] = "refined"
    return res.x, info, res


def _oe_uncertainty(model, res, mask, l):
    """Covariance of the refined coefficients from the optimiser's last Jacobian and
    residuals (Gauss-Newton sandwich, residual colour by the Bartlett window; outputs
    stacked sample-major as in :func:`output_error_residuals`), on Θ raveled (C order) with
    zero variance for the coefficients a parity mask fixes (docs/theory/uncertainty.md)."""
    from auvsid.kernels.covariance import gauss_newton_covariance
    from auvsid.model.uncertainty import ParameterUncertainty

    J, r = np.asarray(res.jac, dtype=float), np.asarray(res.fun, dtype=float)
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))) or r.size % l:
        return None
    try:
        cov_f, info = gauss_newton_covariance(J, r, n_outputs=l)
    except ValueError:
        return None
    p = model.Theta.size
    idx = np.arange(p) if mask is None else np.flatnonzero(mask.ravel())
    cov = np.zeros((p, p))
    cov[np.ix_(idx, idx)] = cov_f
    n_terms = model.Theta.shape[0]
    names = [f"Theta[{t},{c}]" for t in range(n_terms) for c in range(l)]
    return ParameterUncertainty(
        model.Theta.ravel(), cov, names, "narx", "gauss-newton",
        {"rank": info["rank"], "dof": info["dof"], "lags": info["lags"],
         "covariance_method": info["method"], "status": int(res.status),
         "variance_inflation": info["variance_inflation"]})
