"""The polynomial input-output model (ARX, ARMAX, OE, BJ): a member of the model protocol.

Output i of the model (Ljung 1999, eq. 4.33; docs/theory/polynomial.md):

    Σ_r A_ir(q) y_r(k) = Σ_j B_ij(q)/F_ij(q) u_j(k - nk_j) + C_i(q)/D_i(q) e_i(k)

in deviations from the offsets (y - y_offset, u - u_offset).  A(q) = I + A_1 q^-1 + ... is a
matrix polynomial; it may be full (MIMO ARX) only where C = D = F = 1, otherwise it is
diagonal (the other families are MISO per output, each output its own scalar polynomials).

The deterministic part G = A^-1 B/F is held as a state-space realisation (observer form,
:func:`auvsid.kernels.polynomial.observer_realisation`), so ``step``, ``simulate`` (from rest,
from ``x0`` or from measured data ``y_init``), ``estimate_x0`` and the exports work as for
every state-space model of the package; ``predict(u, y, steps)`` is the family's own k-step
predictor (Ljung 1999, eq. 3.31): ŷ(t|t-s) = y(t) - W_s(q) [y(t) - G(q) u(t)], with
W_s = H̄_s H^-1, H = C/(D A) the noise model and H̄_s its first s impulse-response terms; for
a full-A ARX the one-step regression iterated s times, the lags older than t - s measured.
Both start from rest (signals before sample 0 at the offsets); rows before the largest lag
are NaN.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._validation import InputError
from auvsid.kernels.polynomial import (
    max_lag,
    observer_realisation,
    siso_realisation,
    state_space_run,
)
from auvsid.model.base import (
    SignalModel,
    as_array,
    json_safe,
    signal_names,
    uncertainty_from_dict,
)
from auvsid.model.io import check_header, header, register_model_type
from auvsid.model.parametrisation import register_parametrisation

__all__ = [
    "PolynomialModel",
    "polynomial_from_theta",
    "polynomial_parameter_names",
    "polynomial_to_theta",
]


def _monic(name, p, shape_lead):
    a = np.asarray(p, dtype=float)
    if a.ndim != len(shape_lead) + 1 or a.shape[:-1] != tuple(shape_lead) or a.shape[-1] < 1:
        raise InputError(f"{name} must have shape {tuple(shape_lead)} + (n + 1,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or inf")
    if not np.allclose(a[..., 0], 1.0, rtol=0, atol=0):
        raise InputError(f"{name} must be monic (leading coefficient 1)")
    return a


class PolynomialModel(SignalModel):
    """Polynomial input-output model A y = B/F u(k - nk) + C/D e (ARX, ARMAX, OE, BJ).

    Parameters
    ----------
    A : array_like, shape (na + 1, l, l)
        Matrix polynomial, A[0] = I.
    B : array_like, shape (l, m, nb)
        B[i, j, t] multiplies u_j(k - nk_j - t).
    nk : array_like of int, shape (m,)
        Input delays (0: feedthrough).
    C, D : array_like, shape (l, nc + 1), (l, nd + 1), optional
        Monic noise polynomials per output (default 1).
    F : array_like, shape (l, m, nf + 1), optional
        Monic denominators per input and output (default 1).
    u_offset, y_offset : array_like, shape (m,), (l,), optional
        Operating point the model works in deviations from (default 0).
    noise_variance : array_like, shape (l, l), optional
        Covariance of the innovations e.
    family : str
        "ARX", "ARMAX", "OE", "BJ" or "polynomial".
    dt : float
    u_names, y_names : list of str, optional
    units, provenance : dict, optional
    uncertainty : ParameterUncertainty, optional

    Examples
    --------
    >>> import numpy as np
    >>> m = PolynomialModel([[[1.0]], [[-0.5]]], [[[1.0]]], nk=[1])   # y = 0.5 y(k-1) + u(k-1)
    >>> m.simulate(np.ones((4, 1))).ravel().tolist()
    [0.0, 1.0, 1.5, 1.75]
    """

    def __init__(self, A, B, nk, C=None, D=None, F=None, *, u_offset=None, y_offset=None,
                 noise_variance=None, family="polynomial", dt=1.0, u_names=None, y_names=None,
                 units=None, provenance=None, uncertainty=None):
        A = np.asarray(A, dtype=float)
        if A.ndim != 3 or A.shape[1] != A.shape[2] or A.shape[0] < 1:
            raise InputError(f"A must have shape (na + 1, l, l), got {A.shape}")
        l = A.shape[1]
        if not np.all(np.isfinite(A)) or not np.array_equal(A[0], np.eye(l)):
            raise InputError("A must be finite with A[0] = I (a monic matrix polynomial)")
        self.A = A
        B = np.asarray(B, dtype=float)
        if B.ndim != 3 or B.shape[0] != l:
            raise InputError(f"B must have shape (l={l}, m, nb), got {B.shape}")
        if not np.all(np.isfinite(B)):
            raise InputError("B contains NaN or inf")
        self.B = B
        m = B.shape[1]
        nk = np.asarray(nk)
        if nk.shape != (m,) or not np.all(nk >= 0) or not np.all(nk == np.round(nk)):
            raise InputError(f"nk must hold {m} integers >= 0, got {nk.tolist()}")
        self.nk = nk.astype(np.int64)
        self.C = np.ones((l, 1)) if C is None else _monic("C", C, (l,))
        self.D = np.ones((l, 1)) if D is None else _monic("D", D, (l,))
        self.F = np.ones((l, m, 1)) if F is None else _monic("F", F, (l, m))
        off = A[1:].copy()
        off[:, np.arange(l), np.arange(l)] = 0.0
        self.full_a = bool(np.any(off != 0))
        if self.full_a and (self.nc or self.nd or self.nf):
            raise InputError("a full (non-diagonal) A is the MIMO ARX structure: C, D and F "
                             "must be 1 (the other families are MISO per output)")
        self.u_offset = np.zeros(m) if u_offset is None else as_array("u_offset", u_offset,
                                                                      (m,))
        self.y_offset = np.zeros(l) if y_offset is None else as_array("y_offset", y_offset,
                                                                      (l,))
        self.noise_variance = (None if noise_variance is None
                               else as_array("noise_variance", noise_variance, (l, l)))
        self.family = str(family)
        self.dt = float(dt)
        if not self.dt > 0:
            raise InputError(f"dt must be > 0, got {dt!r}")
        self.u_names, self.y_names = signal_names(u_names, y_names, m, l)
        self.units = dict(units or {})
        self.provenance = dict(provenance or {})
        self.uncertainty = uncertainty
        self._realise()

    # ------------------------------------------------------------------ orders and sizes
    @property
    def na(self) -> int:
        return self.A.shape[0] - 1

    @property
    def nb(self) -> int:
        return self.B.shape[2]

    @property
    def nc(self) -> int:
        return self.C.shape[1] - 1

    @property
    def nd(self) -> int:
        return self.D.shape[1] - 1

    @property
    def nf(self) -> int:
        return self.F.shape[2] - 1

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.A.shape[1]

    @property
    def n_states(self) -> int:
        return self._Phi.shape[0]

    @property
    def max_lag(self) -> int:
        """k0: the first sample with the whole past of every polynomial."""
        return max_lag(self.na, self.nb, self.nk, self.nc, self.nd, self.nf)

    @property
    def is_linear(self) -> bool:
        return True

    def orders(self) -> dict:
        """{"na", "nb", "nc", "nd", "nf", "nk"} (nk a list per input)."""
        return {"na": self.na, "nb": self.nb, "nc": self.nc, "nd": self.nd, "nf": self.nf,
                "nk": self.nk.tolist()}

    # ------------------------------------------------------------------ realisation
    def _b_matrix(self):
        """B(q) as a matrix polynomial in q^-1: (n_lag + 1, l, m) with the delays in."""
        l, m = self.n_outputs, self.n_inputs
        top = int(np.max(self.nk)) + self.nb if m and self.nb else 1
        Bm = np.zeros((max(top, 1), l, m))
        for j in range(m):
            for t in range(self.nb):
                Bm[self.nk[j] + t, :, j] = self.B[:, j, t]
        return Bm

    def _realise(self):
        l, m = self.n_outputs, self.n_inputs
        if self.nf == 0:
            Bm = self._b_matrix()
            n = max(self.na, Bm.shape[0] - 1)
            A = np.zeros((n + 1, l, l))
            A[: self.na + 1] = self.A
            Bp = np.zeros((n + 1, l, m))
            Bp[: Bm.shape[0]] = Bm
            self._Phi, self._Gam, self._H, self._Dd = observer_realisation(A, Bp)
            return
        blocks = []
        for i in range(l):
            for j in range(m):
                num, den = self.transfer_function(i, j)
                blocks.append((i, j, *siso_realisation(num, den)))
        n = sum(b[2].shape[0] for b in blocks)
        Phi, Gam, H, Dd = np.zeros((n, n)), np.zeros((n, m)), np.zeros((l, n)), np.zeros((l, m))
        s = 0
        for i, j, P, G, h, d in blocks:
            k = P.shape[0]
            Phi[s:s + k, s:s + k] = P
            Gam[s:s + k, j] = G
            H[i, s:s + k] = h
            Dd[i, j] = d
            s += k
        self._Phi, self._Gam, self._H, self._Dd = Phi, Gam, H, Dd

    def state_space(self):
        """(Φ, Γ, H, D) of the deterministic part in deviations: x+ = Φ x + Γ du, y = H x + D du."""
        return self._Phi.copy(), self._Gam.copy(), self._H.copy(), self._Dd.copy()

    def transfer_function(self, i, j):
        """G_ij = B_ij q^-nk_j / (A_ii F_ij) as (num, den) in powers of q^-1 (diagonal A)."""
        if self.full_a:
            raise InputError("transfer_function(i, j) is per output for a diagonal A; a full "
                             "A couples the outputs (use state_space())")
        num = np.r_[np.zeros(int(self.nk[j])), self.B[i, j]] if self.nb else np.zeros(1)
        den = np.convolve(self.A[:, i, i], self.F[i, j])
        return num, den

    def noise_model(self, i):
        """H_i = C_i / (D_i A_ii) as (num, den) in powers of q^-1 (diagonal A)."""
        if self.full_a:
            raise InputError("noise_model(i) needs a diagonal A")
        return self.C[i].copy(), np.convolve(self.D[i], self.A[:, i, i])

    def eigenvalues(self):
        """Poles of the deterministic part (eigenvalues of Φ), by decreasing modulus."""
        ev = np.linalg.eigvals(self._Phi) if self.n_states else np.zeros(0, complex)
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues()))) if self.n_states else 0.0

    @property
    def is_stable(self) -> bool:
        return self.spectral_radius < 1.0

    # ------------------------------------------------------------------ protocol hooks
    def _free_run(self, u, x0, limit, states=True):
        du = np.ascontiguousarray(u - self.u_offset)
        x0 = np.zeros(self.n_states) if x0 is None else np.asarray(x0, float)
        Y, X = state_space_run(self._Phi, self._Gam, self._H, self._Dd, du, x0)
        Y = Y + self.y_offset
        bad = ~np.all(np.isfinite(Y), axis=1)
        stop = int(np.argmax(bad)) if bad.any() else -1
        if limit is not None and stop < 0:
            out = np.any(np.abs(Y - self.y_offset) > limit, axis=1)
            stop = int(np.argmax(out)) if out.any() else -1
        if stop >= 0:
            Y[stop:] = np.nan
        return Y, (X if states else None), None, stop

    def step(self, x, u):
        """One step from state x with raw input u: ``(x_next, y)``.

        >>> import numpy as np
        >>> m = PolynomialModel([[[1.0]], [[-0.5]]], [[[1.0]]], nk=[1])
        >>> [a.tolist() for a in m.step([2.0], [1.0])]
        [[2.0], [2.0]]
        """
        x = np.asarray(x, dtype=float).reshape(self.n_states)
        u = self._check_u(np.asarray(u, dtype=float).reshape(1, self.n_inputs))[0]
        du = u - self.u_offset
        return self._Phi @ x + self._Gam @ du, self._H @ x + self._Dd @ du + self.y_offset

    def _estimate_x0(self, u, y):
        from auvsid.model.simulation import x0_least_squares

        if not self.n_states:
            return np.zeros(0)
        y0 = self._free_run(u, None, None, states=False)[0]
        return x0_least_squares(self._Phi, self._H, y - y0)

    def _predict(self, u, y, steps):
        from scipy.signal import lfilter

        du, dy = u - self.u_offset, y - self.y_offset
        N, l = dy.shape
        k0 = self.max_lag
        if self.full_a:
            Yh = self._predict_arx(du, dy, steps)
        else:
            Yh = np.empty((N, l))
            for i in range(l):
                gu = np.zeros(N)
                for j in range(self.n_inputs):
                    num, den = self.transfer_function(i, j)
                    gu += lfilter(num, den, du[:, j])
                cn, dn = self.noise_model(i)
                # H̄_s: first s impulse-response terms of C / (D A)
                imp = np.zeros(steps)
                imp[0] = 1.0
                hbar = lfilter(cn, dn, imp)
                wnum = np.convolve(hbar, dn)          # W_s = H̄_s D A / C
                Yh[:, i] = dy[:, i] - lfilter(wnum, cn, dy[:, i] - gu)
        Yh[: min(N, k0 + steps - 1)] = np.nan
        return Yh + self.y_offset

    def _predict_arx(self, du, dy, steps):
        """Full-A ARX: the one-step regression iterated ``steps`` times."""
        N, l = dy.shape
        Bm = self._b_matrix()
        gu = np.zeros((N, l))
        for lag in range(Bm.shape[0]):
            gu[lag:] += du[: N - lag] @ Bm[lag].T
        preds = []
        for s in range(1, steps + 1):
            Z = gu.copy()
            for i in range(1, self.na + 1):
                src = dy if i >= s else preds[s - i - 1]
                Z[i:] -= src[: N - i] @ self.A[i].T
            preds.append(Z)
        return preds[-1]

    # ------------------------------------------------------------------ exports
    def to_scipy(self):
        """Deterministic part as ``scipy.signal.StateSpace`` (inputs u - u_offset)."""
        from scipy import signal

        return signal.StateSpace(self._Phi, self._Gam, self._H, self._Dd, dt=self.dt)

    def to_control(self):
        """Deterministic part as a python-control ``StateSpace`` with named signals."""
        try:
            import control
        except ImportError:
            raise ImportError("to_control() needs python-control: pip install control") from None
        return control.ss(self._Phi, self._Gam, self._H, self._Dd, self.dt,
                          inputs=list(self.u_names), outputs=list(self.y_names),
                          states=[f"x{i}" for i in range(self.n_states)])

    def to_mat(self, path):
        """MATLAB v5 file: the polynomials as ``idpoly`` takes them (A, B with the delays as
        leading zeros, C, D, F; one row per output / input), the realisation ``ss(A_ss, B_ss,
        C_ss, D_ss, Ts)``, and the exact model as the JSON string ``model_json``."""
        import json

        from scipy.io import savemat

        from auvsid.model.io import FORMAT_VERSION

        Bm = self._b_matrix()
        savemat(str(path), {
            "A": self.A, "B": np.moveaxis(Bm, 0, -1), "C": self.C, "D": self.D, "F": self.F,
            "nk": self.nk, "A_ss": self._Phi, "B_ss": self._Gam, "C_ss": self._H,
            "D_ss": self._Dd, "Ts": self.dt, "family": self.family,
            "u_offset": self.u_offset, "y_offset": self.y_offset,
            "InputName": np.array(self.u_names, dtype=object),
            "OutputName": np.array(self.y_names, dtype=object),
            "format_version": FORMAT_VERSION, "model_type": "PolynomialModel",
            "model_json": json.dumps(self.to_dict(), allow_nan=False)}, do_compression=True)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """Plain-JSON description led by ``format_version``; round-trips exactly."""
        unc = self.uncertainty
        return {
            **header("PolynomialModel"),
            "family": self.family, "dt": self.dt, "A": self.A.tolist(), "B": self.B.tolist(),
            "nk": self.nk.tolist(), "C": self.C.tolist(), "D": self.D.tolist(),
            "F": self.F.tolist(), "u_offset": self.u_offset.tolist(),
            "y_offset": self.y_offset.tolist(),
            "noise_variance": (None if self.noise_variance is None
                               else self.noise_variance.tolist()),
            "u_names": list(self.u_names), "y_names": list(self.y_names),
            "units": dict(self.units), "provenance": json_safe(self.provenance),
            "uncertainty": None if unc is None else unc.to_dict(),
        }

    @classmethod
    def from_dict(cls, d) -> PolynomialModel:
        """Inverse of :meth:`to_dict`."""
        d = check_header(d, "PolynomialModel")
        unc = uncertainty_from_dict(d)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return cls(d["A"], d["B"], d["nk"], d["C"], d["D"], d["F"],
                           u_offset=d["u_offset"], y_offset=d["y_offset"],
                           noise_variance=d.get("noise_variance"), family=d["family"],
                           dt=d["dt"], u_names=d.get("u_names"), y_names=d.get("y_names"),
                           units=d.get("units"), provenance=d.get("provenance"),
                           uncertainty=unc)
        except KeyError as exc:
            raise InputError(f"model description lacks the key {exc.args[0]!r}") from None

    def __repr__(self):
        o = self.orders()
        return (f"PolynomialModel(family={self.family!r}, na={o['na']}, nb={o['nb']}, "
                f"nc={o['nc']}, nd={o['nd']}, nf={o['nf']}, nk={o['nk']}, "
                f"l={self.n_outputs}, m={self.n_inputs})")


register_model_type("PolynomialModel", PolynomialModel)


# ----------------------------------------------------------------------------- parametrisation


def polynomial_parameter_names(model) -> list[str]:
    """Names of :func:`polynomial_to_theta`'s entries, e.g. ``"y0: a1[y0]"``, ``"y0: b[u1](2)"``."""
    names = []
    l, m = model.n_outputs, model.n_inputs
    for i in range(l):
        yn = model.y_names[i]
        cols = range(l) if model.full_a else [i]
        names += [f"{yn}: a{t}[{model.y_names[r]}]" for t in range(1, model.na + 1)
                  for r in cols]
        names += [f"{yn}: b[{model.u_names[j]}]({t})" for j in range(m) for t in range(model.nb)]
        names += [f"{yn}: c{t}" for t in range(1, model.nc + 1)]
        names += [f"{yn}: d{t}" for t in range(1, model.nd + 1)]
        names += [f"{yn}: f{t}[{model.u_names[j]}]" for j in range(m)
                  for t in range(1, model.nf + 1)]
    return names


def _output_theta(model, i):
    l = model.n_outputs
    cols = range(l) if model.full_a else [i]
    a = [model.A[t, i, r] for t in range(1, model.na + 1) for r in cols]
    return np.r_[np.asarray(a, float), model.B[i].ravel(), model.C[i, 1:], model.D[i, 1:],
                 model.F[i, :, 1:].ravel()]


def polynomial_to_theta(model) -> np.ndarray:
    """The free coefficients of a PolynomialModel, output by output:
    [a (A's row i: all outputs for a full A, own output otherwise), b, c, d, f]."""
    return np.concatenate([_output_theta(model, i) for i in range(model.n_outputs)])


def polynomial_from_theta(template, theta):
    """A PolynomialModel like ``template`` with the coefficients ``theta``."""
    theta = np.asarray(theta, dtype=float)
    l, m = template.n_outputs, template.n_inputs
    na, nb, nc, nd, nf = (template.na, template.nb, template.nc, template.nd, template.nf)
    A, B = template.A.copy(), template.B.copy()
    C, D, F = template.C.copy(), template.D.copy(), template.F.copy()
    pos = 0
    for i in range(l):
        cols = list(range(l)) if template.full_a else [i]
        for t in range(1, na + 1):
            for r in cols:
                A[t, i, r] = theta[pos]
                pos += 1
        B[i] = theta[pos:pos + m * nb].reshape(m, nb)
        pos += m * nb
        C[i, 1:] = theta[pos:pos + nc]
        pos += nc
        D[i, 1:] = theta[pos:pos + nd]
        pos += nd
        F[i, :, 1:] = theta[pos:pos + m * nf].reshape(m, nf)
        pos += m * nf
    if pos != theta.size:
        raise InputError(f"theta has {theta.size} entries, the model {pos}")
    return PolynomialModel(A, B, template.nk, C, D, F, u_offset=template.u_offset,
                           y_offset=template.y_offset, noise_variance=template.noise_variance,
                           family=template.family, dt=template.dt, u_names=template.u_names,
                           y_names=template.y_names, units=template.units,
                           provenance=template.provenance)


def _to_theta(model):
    return polynomial_to_theta(model), polynomial_parameter_names(model)


register_parametrisation("polynomial", _to_theta, polynomial_from_theta)
