"""Polynomial nonlinear state-space model (Paduart et al. 2010; docs/theory/pem.md).

    x(k+1) = A x(k) + B (u(k) - u0) + E zeta(x(k))
    y(k)   = C x(k) + D (u(k) - u0) + F zeta(x(k)) + y0

zeta(x) holds the monomials of the scaled state z = x / s (``state_scale``) whose exponents
are the rows of ``exponents`` (n_zeta, n) (J. Paduart et al., "Identification of nonlinear
systems using polynomial nonlinear state space models", Automatica 46(4):647-656, 2010).
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._validation import InputError
from auvsid.kernels.pnlss import monomial_exponents, pnlss_free_run
from auvsid.model.base import (
    SignalModel,
    as_array,
    json_safe,
    signal_names,
    uncertainty_from_dict,
)
from auvsid.model.io import check_header, header, register_model_type

__all__ = ["PNLSSModel"]

#: free-run guard: |x_i / s_i| beyond this stops the run (the polynomial has left its domain)
STATE_LIMIT = 1e3


class PNLSSModel(SignalModel):
    """Polynomial nonlinear state-space model.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (l, n)
    D : array_like, shape (l, m)
    E : array_like, shape (n, n_zeta)
    F : array_like, shape (l, n_zeta)
    exponents : array_like of int, shape (n_zeta, n), optional
        Monomial exponents (default: every monomial of degrees 2 and 3).
    state_scale : array_like, shape (n,), optional
        s of z = x / s (default ones).
    u_offset : array_like, shape (m,), optional
    y_offset : array_like, shape (l,), optional
    dt : float
    u_names, y_names : list of str, optional
    provenance : dict, optional
    uncertainty : ParameterUncertainty, optional

    Examples
    --------
    >>> import numpy as np
    >>> m = PNLSSModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.1, 0.0]], [[0.0, 0.0]])
    >>> m.simulate(np.ones((3, 1))).ravel().tolist()
    [0.0, 1.0, 1.6]
    """

    def __init__(self, A, B, C, D, E, F, *, exponents=None, state_scale=None, u_offset=None,
                 y_offset=None, dt=1.0, u_names=None, y_names=None, units=None,
                 provenance=None, uncertainty=None):
        A = np.asarray(A, dtype=float)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise InputError(f"A must be square (n, n), got shape {A.shape}")
        n = A.shape[0]
        B = np.asarray(B, dtype=float)
        if B.ndim != 2 or B.shape[0] != n:
            raise InputError(f"B must have shape ({n}, m), got {B.shape}")
        m = B.shape[1]
        C = np.asarray(C, dtype=float)
        if C.ndim != 2 or C.shape[1] != n:
            raise InputError(f"C must have shape (l, {n}), got {C.shape}")
        l = C.shape[0]
        P = (monomial_exponents(n) if exponents is None
             else np.asarray(exponents, dtype=np.int64).reshape(-1, n))
        if np.any(P < 0) or np.any(P.sum(axis=1) < 2):
            raise InputError("exponents must be non-negative with total degree >= 2 per row")
        nz = P.shape[0]
        self.A = as_array("A", A, (n, n))
        self.B = as_array("B", B, (n, m))
        self.C = as_array("C", C, (l, n))
        self.D = as_array("D", D, (l, m))
        self.E = as_array("E", E, (n, nz))
        self.F = as_array("F", F, (l, nz))
        self.exponents = np.ascontiguousarray(P)
        self.state_scale = as_array("state_scale", np.ones(n) if state_scale is None
                                    else state_scale, (n,))
        if np.any(self.state_scale <= 0):
            raise InputError("state_scale must be > 0")
        self.u_offset = as_array("u_offset", np.zeros(m) if u_offset is None else u_offset,
                                 (m,))
        self.y_offset = as_array("y_offset", np.zeros(l) if y_offset is None else y_offset,
                                 (l,))
        self.dt = float(dt)
        if not self.dt > 0:
            raise InputError(f"dt must be > 0, got {dt!r}")
        self.u_names, self.y_names = signal_names(u_names, y_names, m, l)
        self.units = dict(units or {})
        self.provenance = dict(provenance or {})
        self.uncertainty = uncertainty

    # ------------------------------------------------------------------ sizes
    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_monomials(self) -> int:
        return self.exponents.shape[0]

    def _args(self):
        c = np.ascontiguousarray
        return (c(self.A), c(self.B), c(self.C), c(self.D), c(self.E), c(self.F),
                np.zeros(self.n_outputs), self.exponents, c(self.state_scale))

    def eigenvalues(self):
        """Eigenvalues of A (n,): the poles of the linearisation at x = 0."""
        return np.linalg.eigvals(self.A)

    def zeta(self, x):
        """Monomials zeta(x) (n_zeta,) of one state x (n,)."""
        z = np.asarray(x, dtype=float).reshape(self.n_states) / self.state_scale
        return np.prod(z[None, :] ** self.exponents, axis=1)

    # ------------------------------------------------------------------ protocol hooks
    def _free_run(self, u, x0, limit, states=True):
        du = np.ascontiguousarray(u - self.u_offset, dtype=float)
        x0 = np.zeros(self.n_states) if x0 is None else np.asarray(x0, float)
        Y, X, stop = pnlss_free_run(*self._args(), du, x0, STATE_LIMIT)
        Y = Y + self.y_offset
        if limit is not None and stop < 0:
            out = np.any(np.abs(Y - self.y_offset) > limit, axis=1)
            stop = int(np.argmax(out)) if out.any() else -1
            if stop >= 0:
                Y[stop:] = np.nan
                X[stop:] = np.nan
        return Y, (X if states else None), None, int(stop)

    def step(self, x, u):
        """One step from state x with raw input u: ``(x_next, y)``."""
        x = np.asarray(x, dtype=float).reshape(self.n_states)
        u = self._check_u(np.asarray(u, dtype=float).reshape(1, self.n_inputs))[0]
        du = u - self.u_offset
        z = self.zeta(x)
        return (self.A @ x + self.B @ du + self.E @ z,
                self.C @ x + self.D @ du + self.F @ z + self.y_offset)

    def _estimate_x0(self, u, y):
        """Initial state minimising the free-run error over the window (Gauss-Newton)."""
        from scipy.optimize import least_squares

        from auvsid.kernels.pnlss import pnlss_sensitivity

        args = self._args()
        du = np.ascontiguousarray(u - self.u_offset, dtype=float)
        dy = (y - self.y_offset).ravel()
        n = self.n_states

        def fun(x0):
            Y, _, stop = pnlss_free_run(*args, du, x0, STATE_LIMIT)
            r = Y.ravel() - dy
            return np.where(np.isfinite(r), r, 1e6)

        def jac(x0):
            _, J, _ = pnlss_sensitivity(*args, du, x0, STATE_LIMIT)
            return J[:, -n:]

        return least_squares(fun, np.zeros(n), jac=jac, method="lm").x

    def _predict(self, u, y, steps):
        """ŷ(t | t - steps): the state at t - steps from the ``window`` samples before it
        (least squares on the free-run error), then a free run of ``steps`` samples."""
        N = u.shape[0]
        w = max(self.n_states * 4, 8)
        out = np.full((N, self.n_outputs), np.nan)
        for t in range(w + steps - 1, N):
            s = t - steps + 1
            x = self._estimate_x0(u[s - w:s], y[s - w:s])
            Y, X, _ = pnlss_free_run(*self._args(),
                                     np.ascontiguousarray(u[s - w:t + 1] - self.u_offset),
                                     x, STATE_LIMIT)
            out[t] = Y[-1] + self.y_offset
        return out

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """Plain-JSON description led by ``format_version``; round-trips exactly."""
        unc = self.uncertainty
        return {
            **header("PNLSSModel"),
            "dt": self.dt, "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
            "D": self.D.tolist(), "E": self.E.tolist(), "F": self.F.tolist(),
            "exponents": self.exponents.tolist(), "state_scale": self.state_scale.tolist(),
            "u_offset": self.u_offset.tolist(), "y_offset": self.y_offset.tolist(),
            "u_names": list(self.u_names), "y_names": list(self.y_names),
            "units": dict(self.units), "provenance": json_safe(self.provenance),
            "uncertainty": None if unc is None else unc.to_dict(),
        }

    @classmethod
    def from_dict(cls, d) -> PNLSSModel:
        """Inverse of :meth:`to_dict`."""
        d = check_header(d, "PNLSSModel")
        unc = uncertainty_from_dict(d)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return cls(d["A"], d["B"], d["C"], d["D"], d["E"], d["F"],
                           exponents=d["exponents"], state_scale=d["state_scale"],
                           u_offset=d["u_offset"], y_offset=d["y_offset"], dt=d["dt"],
                           u_names=d.get("u_names"), y_names=d.get("y_names"),
                           units=d.get("units"), provenance=d.get("provenance"),
                           uncertainty=unc)
        except KeyError as exc:
            raise InputError(f"model description lacks the key {exc.args[0]!r}") from None

    def __repr__(self):
        return (f"PNLSSModel(n={self.n_states}, m={self.n_inputs}, l={self.n_outputs}, "
                f"n_zeta={self.n_monomials})")


register_model_type("PNLSSModel", PNLSSModel)

#: key of the PNLSS parametrisation in :mod:`auvsid.model.parametrisation`
PARAMETRISATION = "pnlss"


def pnlss_to_theta(model):
    """theta = [vec_r A, vec_r B, vec_r C, vec_r D, vec_r E, vec_r F, y_offset] and names."""
    blocks = [("A", model.A), ("B", model.B), ("C", model.C), ("D", model.D), ("E", model.E),
              ("F", model.F)]
    theta = np.concatenate([a.ravel() for _, a in blocks] + [model.y_offset])
    names = [f"{k}[{i},{j}]" for k, a in blocks for i in range(a.shape[0])
             for j in range(a.shape[1])]
    names += [f"y_offset[{i}]" for i in range(model.n_outputs)]
    return theta, names


def pnlss_from_theta(template, theta):
    """Copy of ``template`` with the parameters theta (see :func:`pnlss_to_theta`)."""
    theta = np.asarray(theta, dtype=float).ravel()
    mats, o = [], 0
    for a in (template.A, template.B, template.C, template.D, template.E, template.F,
              template.y_offset):
        mats.append(theta[o:o + a.size].reshape(a.shape))
        o += a.size
    if o != theta.size:
        raise InputError(f"theta must have {o} entries for this PNLSS model, got {theta.size}")
    A, B, C, D, E, F, yo = mats
    return PNLSSModel(A, B, C, D, E, F, exponents=template.exponents,
                      state_scale=template.state_scale, u_offset=template.u_offset,
                      y_offset=yo, dt=template.dt, u_names=template.u_names,
                      y_names=template.y_names, units=template.units,
                      provenance=template.provenance)


def _register():
    from auvsid.model.parametrisation import register_parametrisation

    register_parametrisation(PARAMETRISATION, pnlss_to_theta, pnlss_from_theta)


_register()
