"""The polynomial NARX model: a member of the model protocol with output-lag states.

    z(k) = Θᵀ φ(ρ(k)),   z = (y - ȳ)/s_y,   w = (u - ū)/s_u,
    ρ(k) = [z(k-1), ..., z(k-na), w(k-nk), ..., w(k-nk-nb+1)]

(the term library and the kernels: :mod:`auvsid.kernels.narx`; docs/theory/narx.md). Its
state is the past the recursion needs, so a free run "from measured data" is exact: with
``simulate(u, y_init=...)`` the first samples are the measured outputs and the run is free
from there on (the state-initialisation window of the nonlinear benchmarks, Schoukens &
Noël 2017). The class validates and stores; the math is in the kernels.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._validation import InputError
from auvsid.kernels.narx import narx_free_run, narx_regressors, term_names
from auvsid.model.base import (
    DIVERGENCE_FACTOR,
    SignalModel,
    as_array,
    json_safe,
    signal_names,
    uncertainty_from_dict,
)
from auvsid.model.io import check_header, header, register_model_type

__all__ = ["ExtrapolationWarning", "NARXModel"]


class ExtrapolationWarning(UserWarning):
    """A free run or prediction left the output range the model was identified on."""


def _eval_terms(R, P, Q):
    """φ(ρ) for many regressor rows R (n, n_reg) at once: (n, n_terms) (NumPy twin of
    :func:`auvsid.kernels.narx.narx_terms`)."""
    out = np.ones((R.shape[0], P.shape[0]))
    for t in range(P.shape[0]):
        for j in np.flatnonzero(P[t]):
            out[:, t] *= R[:, j] ** P[t, j]
        for j in np.flatnonzero(Q[t]):
            out[:, t] *= np.abs(R[:, j]) ** Q[t, j]
    return out


class NARXModel(SignalModel):
    """Polynomial nonlinear ARX model (input-output form of a Hammerstein model with
    polynomial output feedback).

    Parameters
    ----------
    Theta : array_like, shape (n_terms, l)
        Coefficients of the terms, in scaled units.
    P, Q : array_like of int, shape (n_terms, l na + m nb)
        Term exponents (:func:`auvsid.kernels.narx.narx_term_matrix`).
    na, nb, nk : int
        Output lags, input taps, input delay.
    y_mean, y_scale : array_like, shape (l,)
    u_mean, u_scale : array_like, shape (m,)
    y_range : array_like, shape (2, l), optional
        Output range of the identification data (raw units): a run that leaves it gets an
        :class:`ExtrapolationWarning`.
    dt : float
    u_names, y_names : list of str, optional
    units : dict, optional
    provenance : dict, optional

    Notes
    -----
    ``simulate``, ``predict``, ``estimate_x0`` and ``save`` are the shared ones
    (:class:`auvsid.model.base.SignalModel`). For this class: ``simulate(u)`` starts from
    rest (the past at the operating point), ``simulate(u, x0)`` from a past x0 (n,), and
    ``simulate(u, y_init=...)`` takes the first n_init samples as the measured outputs and
    runs free after them (score after the window); ``predict(u, y, steps)`` gives NaN on
    the rows without ``na`` measured past outputs; ``estimate_x0`` holds the first sample
    (a steady past: no data before sample 0 determine the past exactly).

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.kernels.narx import narx_term_matrix
    >>> P, Q = narx_term_matrix(1, 1, 1, 1)     # z(k) = θ0 + θ1 z(k-1) + θ2 w(k)
    >>> m = NARXModel([[0.0], [0.5], [1.0]], P, Q, na=1, nb=1, nk=0)
    >>> m.simulate(np.ones((3, 1))).ravel().tolist()
    [1.0, 1.5, 1.75]
    """

    #: a nonlinear model is judged by its free run (the divergence guard), not by the local
    #: linearisation :attr:`is_stable` reports
    guarded_by_free_run = True

    def __init__(self, Theta, P, Q, na, nb, nk=0, y_mean=None, y_scale=None, u_mean=None,
                 u_scale=None, y_range=None, dt=1.0, u_names=None, y_names=None, units=None,
                 provenance=None):
        self.Theta = as_array("Theta", Theta, (None, None))
        n_terms, l = self.Theta.shape
        self.P = np.asarray(P, dtype=np.int64)
        self.Q = np.asarray(Q, dtype=np.int64)
        self.na, self.nb, self.nk = int(na), int(nb), int(nk)
        if self.na < 0 or self.nb < 0 or self.nk < 0:
            raise InputError(f"na, nb and nk must be >= 0, got {na}, {nb}, {nk}")
        n_reg = self.P.shape[1] if self.P.ndim == 2 else -1
        m = (n_reg - l * self.na) // self.nb if self.nb else len(u_mean if u_mean is not None
                                                                  else [])
        if (self.P.shape != (n_terms, n_reg) or self.Q.shape != self.P.shape
                or n_reg != l * self.na + m * self.nb):
            raise InputError(f"P and Q must have shape ({n_terms}, l na + m nb), got "
                             f"{self.P.shape} and {self.Q.shape}")
        if np.any(self.P < 0) or np.any(self.Q < 0):
            raise InputError("term exponents P and Q must be >= 0")
        self.y_mean = np.zeros(l) if y_mean is None else as_array("y_mean", y_mean, (l,))
        self.y_scale = np.ones(l) if y_scale is None else as_array("y_scale", y_scale, (l,))
        self.u_mean = np.zeros(m) if u_mean is None else as_array("u_mean", u_mean, (m,))
        self.u_scale = np.ones(m) if u_scale is None else as_array("u_scale", u_scale, (m,))
        if np.any(self.y_scale <= 0) or np.any(self.u_scale <= 0):
            raise InputError("y_scale and u_scale must be > 0")
        self.y_range = None if y_range is None else as_array("y_range", y_range, (2, l))
        self.dt = float(dt)
        if not self.dt > 0:
            raise InputError(f"dt must be > 0, got {dt!r}")
        self.u_names, self.y_names = signal_names(u_names, y_names, m, l)
        self.units = dict(units or {})
        self.provenance = dict(provenance or {})

    # ------------------------------------------------------------------ shape info
    @property
    def n_inputs(self) -> int:
        return self.u_mean.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.Theta.shape[1]

    @property
    def n_past_inputs(self) -> int:
        """d = nk + nb - 1: past input samples held in the state."""
        return max(self.nk + self.nb - 1, 0)

    @property
    def n_states(self) -> int:
        """l na + m d: the past outputs and inputs the recursion needs."""
        return self.n_outputs * self.na + self.n_inputs * self.n_past_inputs

    @property
    def min_init_samples(self) -> int:
        """Measured samples that fix the past exactly: max(na, nk + nb - 1) (at least 1)."""
        return max(1, self.na, self.nk + self.nb - 1)

    @property
    def n_terms(self) -> int:
        return self.Theta.shape[0]

    def regressor_names(self) -> list[str]:
        """Names of ρ's entries, e.g. ``["y(k-1)", "u(k)"]``."""
        names = [f"{n}(k-{i})" for i in range(1, self.na + 1) for n in self.y_names]
        names += [f"{n}(k-{self.nk + j})" if self.nk + j else f"{n}(k)"
                  for j in range(self.nb) for n in self.u_names]
        return names

    def term_names(self) -> list[str]:
        """Readable names of the terms (in scaled signals)."""
        return term_names(self.P, self.Q, self.regressor_names())

    # ------------------------------------------------------------------ local linear part
    def linear_ar(self):
        """Companion matrix of the output lags at the operating point (z = 0, w = 0).

        The Jacobian of the recursion with respect to its past outputs at the data mean,
        shape (l na, l na): the local linearisation whose eigenvalues say whether small
        deviations from the operating point decay.
        """
        l, na = self.n_outputs, self.na
        Acomp = np.zeros((l * na, l * na))
        if na == 0:
            return Acomp
        lin = (self.P.sum(axis=1) == 1) & (self.Q.sum(axis=1) == 0)
        for t in np.flatnonzero(lin):
            j = int(np.flatnonzero(self.P[t])[0])
            if j < l * na:
                Acomp[:l, j] += self.Theta[t]
        Acomp[l:, :-l] = np.eye(l * (na - 1))
        return Acomp

    def eigenvalues(self):
        """Eigenvalues of :meth:`linear_ar`, sorted by decreasing modulus."""
        ev = np.linalg.eigvals(self.linear_ar())
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues()))) if self.n_states else 0.0

    @property
    def is_stable(self) -> bool:
        """The operating point is locally stable (spectral radius of :meth:`linear_ar` < 1)."""
        return self.spectral_radius < 1.0

    # ------------------------------------------------------------------ signals
    def _w(self, u):
        return np.ascontiguousarray((u - self.u_mean) / self.u_scale)

    def _z(self, y):
        return np.ascontiguousarray((y - self.y_mean) / self.y_scale)

    def _limit(self, limit):
        if limit is not None:
            return np.asarray(limit, dtype=float) / self.y_scale
        if self.y_range is None:
            return np.full(self.n_outputs, np.inf)
        span = np.maximum(self.y_range[1] - self.y_range[0], 1e-12 * self.y_scale)
        centre = 0.5 * (self.y_range[1] + self.y_range[0])
        return (DIVERGENCE_FACTOR * span + np.abs(centre - self.y_mean)) / self.y_scale

    def _x0(self, x0):
        if x0 is None:
            return np.zeros(self.n_states)
        return np.asarray(x0, dtype=float).reshape(self.n_states)

    def _warn_range(self, Y, stacklevel=4):
        if self.y_range is None:
            return
        # a rounding-level margin: an exact model rerun on its own data reaches the range's
        # edges to within rounding, which is not extrapolation
        tol = 1e-9 * (self.y_range[1] - self.y_range[0])
        with np.errstate(invalid="ignore"):
            out = (Y < self.y_range[0] - tol) | (Y > self.y_range[1] + tol)
        if out.any():
            frac = out.mean(axis=0)
            warnings.warn(
                "outputs left the identification range (the polynomial terms extrapolate): "
                + ", ".join(f"{self.y_names[j]} ({100 * frac[j]:.2g} % of samples)"
                            for j in np.flatnonzero(frac)), ExtrapolationWarning,
                stacklevel=stacklevel)

    def _states(self, Z, w, x0):
        """States x(k) of a run, (N, n): the past outputs and inputs at each sample."""
        N, l, m, d = Z.shape[0], self.n_outputs, self.n_inputs, self.n_past_inputs
        past_z = np.vstack([x0[: l * self.na].reshape(self.na, l)[::-1], Z])  # z(-na)..z(N-1)
        past_w = np.vstack([x0[l * self.na:].reshape(d, m)[::-1], w]) if d else w
        X = np.empty((N, self.n_states))
        for i in range(1, self.na + 1):
            X[:, (i - 1) * l: i * l] = past_z[self.na - i: self.na - i + N]
        for i in range(1, d + 1):
            X[:, l * self.na + (i - 1) * m: l * self.na + i * m] = past_w[d - i: d - i + N]
        return X

    def _free_run(self, u, x0, limit, states=True, z_head=None):
        """Protocol hook of :func:`auvsid.simulate`: (Y raw, X, clipped, stop)."""
        x0 = self._x0(x0)
        w = self._w(u)
        head = np.zeros((0, self.n_outputs)) if z_head is None else np.asarray(z_head)
        Z, stop, _ = narx_free_run(np.ascontiguousarray(self.Theta), self.P, self.Q,
                                   self.na, self.nb, self.nk, w, x0,
                                   np.ascontiguousarray(head), self._limit(limit))
        Y = self.y_mean + self.y_scale * Z
        self._warn_range(Y[head.shape[0]:], stacklevel=5)
        X = self._states(Z, w, x0) if states else None
        return Y, X, None, stop

    def _start_options(self, u_init, y_init):
        """Hook of ``simulate(..., y_init=...)``: the window's measured outputs are the first
        samples of the run (the state after the window is then the measured past)."""
        return {"z_head": self._z(np.asarray(y_init, dtype=float))}

    def step(self, x, u):
        """One step from the past x with raw input u: ``(x_next, y)``.

        >>> import numpy as np
        >>> from auvsid.kernels.narx import narx_term_matrix
        >>> P, Q = narx_term_matrix(1, 1, 1, 1)
        >>> m = NARXModel([[0.0], [0.5], [1.0]], P, Q, na=1, nb=1, nk=0)
        >>> [a.tolist() for a in m.step([2.0], [1.0])]
        [[2.0], [2.0]]
        """
        x = np.asarray(x, dtype=float).reshape(self.n_states)
        u = self._check_u(np.asarray(u, dtype=float).reshape(1, self.n_inputs))
        Z, stop, x_next = narx_free_run(np.ascontiguousarray(self.Theta), self.P, self.Q,
                                        self.na, self.nb, self.nk, self._w(u), x,
                                        np.zeros((0, self.n_outputs)),
                                        np.full(self.n_outputs, np.inf))
        if stop >= 0:
            raise InputError("no output for this state: non-finite")
        return x_next, self.y_mean + self.y_scale * Z[0]

    def _predict(self, u, y, steps):
        """Protocol hook of :func:`auvsid.model.predict`: iterate the one-step map ``steps``
        times, the lags older than the prediction taken from the measured data."""
        l, na = self.n_outputs, self.na
        z, w = self._z(y), self._w(u)
        N = z.shape[0]
        _, k0 = narx_regressors(z, w, na, self.nb, self.nk)
        preds = []  # preds[s-1][t] = ẑ(t | t - s)
        for s in range(1, steps + 1):
            zz = np.full((N, l * na), np.nan)
            for i in range(1, na + 1):
                src = z if i >= s else preds[s - i - 1]   # z(t-i) measured iff t-i <= t-s
                zz[i:, (i - 1) * l: i * l] = src[:N - i]
            ww = []
            for j in range(self.nb):
                lag = self.nk + j
                col = np.full((N, w.shape[1]), np.nan)
                col[lag:] = w[:N - lag] if lag else w
                ww.append(col)
            R = np.hstack([zz] + ww) if ww else zz
            Zs = np.full((N, l), np.nan)
            ok = np.all(np.isfinite(R), axis=1)
            ok[: k0 + s - 1] = False
            if ok.any():
                Zs[ok] = _eval_terms(R[ok], self.P, self.Q) @ self.Theta
            preds.append(Zs)
        Y = self.y_mean + self.y_scale * preds[-1]
        self._warn_range(Y)
        return Y

    def _estimate_x0(self, u, y):
        z0, w0 = self._z(y[:1])[0], self._w(u[:1])[0]
        return np.concatenate([np.tile(z0, self.na), np.tile(w0, self.n_past_inputs)])

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """Plain-JSON description led by ``format_version``; round-trips exactly."""
        d = {
            **header("NARXModel"),
            "dt": self.dt, "na": self.na, "nb": self.nb, "nk": self.nk,
            "Theta": self.Theta.tolist(), "P": self.P.tolist(), "Q": self.Q.tolist(),
            "y_mean": self.y_mean.tolist(), "y_scale": self.y_scale.tolist(),
            "u_mean": self.u_mean.tolist(), "u_scale": self.u_scale.tolist(),
            "y_range": None if self.y_range is None else self.y_range.tolist(),
            "u_names": list(self.u_names), "y_names": list(self.y_names),
            "units": dict(self.units), "provenance": json_safe(self.provenance),
        }
        if self.uncertainty is not None:  # written only when known
            d["uncertainty"] = self.uncertainty.to_dict()
        return d

    @classmethod
    def from_dict(cls, d) -> NARXModel:
        """Inverse of :meth:`to_dict`."""
        d = check_header(d, "NARXModel")
        try:
            m = cls(d["Theta"], d["P"], d["Q"], d["na"], d["nb"], d["nk"],
                    y_mean=d["y_mean"], y_scale=d["y_scale"], u_mean=d["u_mean"],
                    u_scale=d["u_scale"], y_range=d.get("y_range"), dt=d["dt"],
                    u_names=d.get("u_names"), y_names=d.get("y_names"),
                    units=d.get("units"), provenance=d.get("provenance"))
        except KeyError as exc:
            raise InputError(f"model description lacks the key {exc.args[0]!r}") from None
        m.uncertainty = uncertainty_from_dict(d)
        return m

    def __repr__(self):
        return (f"NARXModel(na={self.na}, nb={self.nb}, nk={self.nk}, "
                f"n_terms={self.n_terms}, l={self.n_outputs}, m={self.n_inputs})")


register_model_type("NARXModel", NARXModel)
