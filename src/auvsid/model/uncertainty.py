"""Parameter uncertainty of an identified model, and its propagation.

:class:`ParameterUncertainty` holds an estimate θ (p,), its covariance (p, p), the names
of the parameters, the key of the parametrisation that maps θ to a model
(:mod:`auvsid.model.parametrisation`) and the method that produced the covariance. A
model carries it as ``model.uncertainty`` (None when unknown), saved and loaded with the
model. docs/theory/uncertainty.md gives the formulas and the literature.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvsid._validation import InputError
from auvsid.basis import shift_feedback_basis
from auvsid.model.base import json_safe

__all__ = [
    "ParameterUncertainty",
    "curve_band",
    "eigenvalue_band",
    "eigenvalue_contains",
    "frequency_band",
    "simulation_band",
]


def _rng(rng):
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


@dataclass(frozen=True, eq=False)
class ParameterUncertainty:
    """An estimate θ with its covariance, named parameters and parametrisation key.

    Parameters
    ----------
    theta : array_like, shape (p,)
    covariance : array_like, shape (p, p)
        Symmetric positive semi-definite (a tolerance of 1e-8 relative to the largest
        variance is accepted and symmetrised away).
    names : list of str, length p
    parametrisation : str
        Key of the registered parametrisation that rebuilds a model from θ.
    method : str
        How the covariance was obtained ("gauss-newton", "sandwich", "least-squares",
        "bootstrap", ...).
    info : dict, optional
        JSON-safe details (degrees of freedom, lag window, rank, number of resamples, ...).

    Examples
    --------
    >>> pu = ParameterUncertainty([1.0, 2.0], [[0.04, 0.0], [0.0, 0.25]], ["a", "b"],
    ...                           "demo", "least-squares")
    >>> pu.std().tolist(), pu.sample(3, 0).shape
    ([0.2, 0.5], (3, 2))
    """

    theta: np.ndarray
    covariance: np.ndarray
    names: list
    parametrisation: str
    method: str
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        theta = np.array(self.theta, dtype=float).reshape(-1)
        p = theta.size
        cov = np.array(self.covariance, dtype=float)
        if cov.shape != (p, p):
            raise InputError(f"covariance must have shape ({p}, {p}) for {p} parameters, "
                             f"got {cov.shape}")
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(cov))):
            raise InputError("theta or covariance contains NaN or inf")
        scale = max(float(np.max(np.abs(np.diag(cov)))) if p else 0.0, 1e-300)
        if np.max(np.abs(cov - cov.T), initial=0.0) > 1e-8 * scale:
            raise InputError("covariance must be symmetric")
        cov = 0.5 * (cov + cov.T)
        if p and np.linalg.eigvalsh(cov)[0] < -1e-8 * scale:
            raise InputError("covariance must be positive semi-definite")
        names = [str(n) for n in self.names]
        if len(names) != p:
            raise InputError(f"names must have {p} entries, got {len(names)}")
        if not isinstance(self.parametrisation, str) or not self.parametrisation:
            raise InputError("parametrisation must be a non-empty string key")
        theta.setflags(write=False)
        cov.setflags(write=False)
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "method", str(self.method))
        object.__setattr__(self, "info", json_safe(dict(self.info or {}), "uncertainty info"))

    @property
    def n_params(self) -> int:
        return self.theta.size

    def std(self) -> np.ndarray:
        """Standard deviations, shape (p,)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def correlation(self) -> np.ndarray:
        """Correlation matrix, shape (p, p) (rows and columns of zero variance are 0, with 1
        on the diagonal)."""
        s = self.std()
        inv = np.divide(1.0, s, out=np.zeros_like(s), where=s > 0)
        R = self.covariance * inv[:, None] * inv[None, :]
        np.fill_diagonal(R, 1.0)
        return np.clip(R, -1.0, 1.0)

    def interval(self, level=0.95):
        """Two-sided normal intervals θ_i ± z σ_i, shape (p, 2)."""
        from scipy.stats import norm

        z = float(norm.ppf(0.5 + 0.5 * _check_level(level)))
        s = self.std()
        return np.column_stack([self.theta - z * s, self.theta + z * s])

    def factor(self) -> np.ndarray:
        """F (p, rank) with F F^T = covariance (eigen-decomposition; null directions dropped)."""
        w, Q = np.linalg.eigh(self.covariance)
        keep = w > 1e-12 * max(float(w[-1]) if w.size else 0.0, 1e-300)
        return Q[:, keep] * np.sqrt(w[keep])

    def sample(self, n, rng=None) -> np.ndarray:
        """n draws from N(θ, covariance), shape (n, p); ``rng`` a seed or a Generator."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InputError(f"n must be a non-negative integer, got {n!r}")
        F = self.factor()
        z = _rng(rng).standard_normal((int(n), F.shape[1]))
        return self.theta[None, :] + z @ F.T

    def to_dict(self) -> dict:
        """Plain-JSON description (inverse: :meth:`from_dict`)."""
        return {"theta": self.theta.tolist(), "covariance": self.covariance.tolist(),
                "names": list(self.names), "parametrisation": self.parametrisation,
                "method": self.method, "info": json_safe(self.info, "uncertainty info")}

    @classmethod
    def from_dict(cls, d) -> ParameterUncertainty:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict):
            raise InputError(f"an uncertainty description must be a dict, got {type(d)}")
        try:
            return cls(d["theta"], d["covariance"], d["names"], d["parametrisation"],
                       d["method"], d.get("info") or {})
        except KeyError as exc:
            raise InputError(f"uncertainty description lacks the key {exc.args[0]!r}") from None

    def __repr__(self):
        return (f"ParameterUncertainty(p={self.n_params}, parametrisation="
                f"{self.parametrisation!r}, method={self.method!r})")


def _check_level(level):
    level = float(level)
    if not 0.0 < level < 1.0:
        raise InputError(f"level must lie in (0, 1), got {level}")
    return level


# ----------------------------------------------------------------------------- parametrisations


def _state_regression_to_theta(model):
    """θ = [rows of [A M]; y_offset] (C and N fixed): y(k+1) = A y(k) + M e(k) per row."""
    A, M = np.asarray(model.A), np.asarray(model.M)
    n, r = A.shape[0], M.shape[1]
    names = [nm for i in range(n) for nm in
             [f"A[{i},{j}]" for j in range(n)] + [f"M[{i},{j}]" for j in range(r)]]
    off = np.asarray(model.y_offset, dtype=float)
    names += [f"y_offset[{i}]" for i in range(off.size)]
    return np.r_[np.hstack([A, M]).reshape(-1), off], names


def _state_regression_from_theta(template, theta):
    import copy

    n, r = template.A.shape[0], template.M.shape[1]
    l = np.asarray(template.y_offset).size
    if theta.size != n * (n + r) + l:
        raise InputError(f"theta must have {n * (n + r) + l} entries for n = {n}, r_e = {r}, "
                         f"l = {l}, got {theta.size}")
    AM = theta[: n * (n + r)].reshape(n, n + r)
    m = copy.copy(template)
    m.A, m.M = AM[:, :n].copy(), AM[:, n:].copy()
    off = theta[n * (n + r):].copy()
    delta = off - np.asarray(template.y_offset, dtype=float)
    fb = getattr(template, "feedback_basis", None)
    if fb is not None and np.any(delta != 0):
        m.feedback_basis = shift_feedback_basis(fb, delta)
    m.y_offset = off
    m.uncertainty = None
    return m


def _narx_to_theta(model):
    """θ = Θ raveled (C order): the coefficients of every term and output (scaled units)."""
    n_terms, l = model.Theta.shape
    return model.Theta.ravel().copy(), [f"Theta[{t},{c}]" for t in range(n_terms)
                                       for c in range(l)]


def _narx_from_theta(template, theta):
    import copy

    if theta.size != template.Theta.size:
        raise InputError(f"theta must have {template.Theta.size} entries, got {theta.size}")
    m = copy.copy(template)
    m.Theta = theta.reshape(template.Theta.shape).copy()
    m.uncertainty = None
    return m


def _register_builtin():
    from auvsid.model.parametrisation import register_parametrisation

    register_parametrisation("state-regression", _state_regression_to_theta,
                             _state_regression_from_theta)
    register_parametrisation("narx", _narx_to_theta, _narx_from_theta)


_register_builtin()


# ----------------------------------------------------------------------------- propagation


def _resolve(model, uncertainty):
    unc = uncertainty if uncertainty is not None else getattr(model, "uncertainty", None)
    if unc is None:
        raise InputError(f"{type(model).__name__} carries no uncertainty: fit it with an "
                         "estimator that sets model.uncertainty, or pass uncertainty= (e.g. "
                         "from auvsid.parallel.bootstrap)")
    if not isinstance(unc, ParameterUncertainty):
        raise InputError(f"uncertainty must be a ParameterUncertainty, got {type(unc)}")
    return unc


def _quiet(fun, *args, **kw):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with np.errstate(all="ignore"):
            return fun(*args, **kw)


def _rebuild(model, unc, theta):
    from auvsid.model.parametrisation import from_theta

    return _quiet(from_theta, model, theta, unc.parametrisation)


def _check_method(method):
    if method not in ("delta", "sampling"):
        raise InputError(f"method must be 'delta' or 'sampling', got {method!r}")
    return method


def _propagate(model, unc, fun, method, n_samples, rng, step=1e-3):
    """Nominal f(θ̂) and either the delta-method factor D (f.shape + (q,), cov = D D^T) or
    samples f(θ_s), θ_s ~ N(θ̂, Σ) (n_ok, *f.shape) with the number of failed draws."""
    nominal = _rebuild(model, unc, unc.theta)
    f0 = np.asarray(_quiet(fun, nominal), dtype=float)
    if method == "delta":
        F = unc.factor()  # columns: one standard deviation along each principal direction
        D = np.empty(f0.shape + (F.shape[1],))
        for i in range(F.shape[1]):
            fp = np.asarray(_quiet(fun, _rebuild(model, unc, unc.theta + step * F[:, i])))
            fm = np.asarray(_quiet(fun, _rebuild(model, unc, unc.theta - step * F[:, i])))
            D[..., i] = (fp - fm) / (2 * step)  # central difference, f'(θ) F_i
        return nominal, f0, D, 0
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
            or n_samples < 2:
        raise InputError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    out, failed = [], 0
    for th in unc.sample(int(n_samples), rng):
        try:
            f = np.asarray(_quiet(fun, _rebuild(model, unc, th)), dtype=float)
        except (InputError, np.linalg.LinAlgError, FloatingPointError):
            failed += 1
            continue
        if not np.all(np.isfinite(f)):
            failed += 1
            continue
        out.append(f)
    if len(out) < 2:
        raise InputError(f"only {len(out)} of {n_samples} sampled models could be evaluated")
    return nominal, f0, np.stack(out), failed


def _z(level):
    from scipy.stats import norm

    return float(norm.ppf(0.5 + 0.5 * _check_level(level)))


def _bands(f0, res, method, level):
    """(lower, upper, std) of f from the delta factor or the samples."""
    if method == "delta":
        std = np.sqrt(np.sum(res**2, axis=-1))
        z = _z(level)
        return f0 - z * std, f0 + z * std, std
    a = 0.5 * (1.0 - _check_level(level))
    lo, hi = np.quantile(res, [a, 1.0 - a], axis=0)
    return lo, hi, res.std(axis=0, ddof=1)


def _eigs(model):
    if hasattr(model, "eigenvalues"):
        return np.asarray(model.eigenvalues(), dtype=complex)
    return np.linalg.eigvals(np.asarray(model.A))


def _match(ref, ev):
    """ev reordered to pair each eigenvalue of ``ref`` with its nearest (Hungarian)."""
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(ref[:, None] - ev[None, :])
    _, col = linear_sum_assignment(cost)
    return ev[col]


def eigenvalue_band(model, uncertainty=None, *, level=0.95, method="delta", n_samples=500,
                    rng=0):
    """Confidence regions of the eigenvalues of A from the parameter covariance.

    The delta method differentiates the eigenvalues numerically along the principal
    directions of the covariance (each perturbed model's eigenvalues are paired with the
    nominal ones by minimum total distance); ``method="sampling"`` draws θ ~ N(θ̂, Σ).

    Parameters
    ----------
    model : a model with ``A`` (or ``eigenvalues()``) and a registered parametrisation
    uncertainty : ParameterUncertainty, optional
        Default ``model.uncertainty``.
    level : float
        Coverage probability of the intervals and regions.
    method : {"delta", "sampling"}
    n_samples : int
        Draws for ``"sampling"``.
    rng : int or numpy.random.Generator

    Returns
    -------
    dict
        ``eigenvalues`` (n,) complex, those of the model at θ̂ (sorted by decreasing modulus);
        ``covariance`` (n, 2, 2) of (Re λ, Im λ); ``real``, ``imag``, ``modulus`` (n, 2)
        two-sided intervals; ``std`` (n, 2) of (Re, Im); ``level``, ``method``,
        ``n_failed`` (sampled models that could not be evaluated).
    """
    _check_method(method)
    unc = _resolve(model, uncertainty)
    ref = _eigs(_rebuild(model, unc, unc.theta))

    def fun(m):
        ev = _match(ref, _eigs(m))
        return np.column_stack([ev.real, ev.imag, np.abs(ev)])

    _, f0, res, failed = _propagate(model, unc, fun, method, n_samples, rng)
    lo, hi, std = _bands(f0, res, method, level)
    if method == "delta":
        cov = np.einsum("niq,njq->nij", res[:, :2], res[:, :2])
    else:
        d = res[:, :, :2] - res[:, :, :2].mean(axis=0)
        cov = np.einsum("sni,snj->nij", d, d) / (res.shape[0] - 1)
    return {"eigenvalues": ref, "covariance": cov, "std": std[:, :2],
            "real": np.column_stack([lo[:, 0], hi[:, 0]]),
            "imag": np.column_stack([lo[:, 1], hi[:, 1]]),
            "modulus": np.column_stack([lo[:, 2], hi[:, 2]]),
            "level": float(level), "method": method, "n_failed": int(failed)}


def eigenvalue_contains(band, eigenvalues):
    """Whether each eigenvalue lies in the band's confidence region, shape (n,) bool.

    ``eigenvalues`` (n,) (e.g. the true system's) are paired with the band's by minimum
    total distance. A complex eigenvalue's region is the ellipse of its (Re, Im) covariance
    at the χ²₂ quantile of ``band["level"]``; a real one's (zero imaginary variance) the
    interval on the real axis at the normal quantile.
    """
    from scipy.stats import chi2

    ref = np.asarray(band["eigenvalues"], dtype=complex)
    ev = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    if ev.shape != ref.shape:
        raise InputError(f"eigenvalues must have shape {ref.shape}, got {ev.shape}")
    ev = _match(ref, ev)
    level = float(band["level"])
    out = np.zeros(ref.size, dtype=bool)
    for i, (c, S) in enumerate(zip(ref, band["covariance"], strict=True)):
        d = np.array([ev[i].real - c.real, ev[i].imag - c.imag])
        if S[1, 1] <= 1e-12 * max(S[0, 0], 1e-300) or abs(c.imag) == 0.0:
            var = max(S[0, 0], 1e-300)
            out[i] = d[0] ** 2 / var <= chi2.ppf(level, 1) and abs(d[1]) <= 1e-9 + 4 * np.sqrt(
                max(S[1, 1], 0.0))
        else:
            out[i] = float(d @ np.linalg.pinv(S) @ d) <= chi2.ppf(level, 2)
    return out


def _linear_part(model):
    """(A, M, C, N) of the model's linear part: a polynomial model's own realisation of its
    deterministic part (``state_space()``: Φ, Γ, H, D), else the lifted A, M, C, N."""
    if callable(getattr(model, "state_space", None)):
        return tuple(np.asarray(a) for a in model.state_space())
    for a in ("A", "M", "C", "N"):
        if not hasattr(model, a):
            raise InputError(f"{type(model).__name__} has no state-space part (no {a}): no "
                             "frequency response")
    return (np.asarray(model.A), np.asarray(model.M), np.asarray(model.C),
            np.asarray(model.N))


def _freq_response(model, w):
    A, M, C, N = _linear_part(model)
    n = A.shape[0]
    z = np.exp(1j * w)
    G = np.empty((w.size, C.shape[0], M.shape[1]), dtype=complex)
    for k, zk in enumerate(z):
        G[k] = C @ np.linalg.solve(zk * np.eye(n) - A, M) + N  # G(z) = C (zI - A)^-1 M + N
    return G


def frequency_band(model, uncertainty=None, *, freqs=None, level=0.95, method="delta",
                   n_samples=300, rng=0):
    """Magnitude and phase bands of the frequency response of the linear part.

    G(e^{jωΔt}) = C (e^{jωΔt} I − A)^{-1} M + N from the lifted signal e (the inputs, for a
    linear model) to the outputs; for a polynomial model (ARX, ARMAX, OE, BJ) the realisation
    of its deterministic part A^-1 B/F (``model.state_space()``), from the inputs.

    Parameters
    ----------
    model : LiftedLinearPart or PolynomialModel with a registered parametrisation
    freqs : array_like, shape (n_f,), optional
        Frequencies in Hz (default: 200 log-spaced up to the Nyquist frequency).
    level, method, n_samples, rng, uncertainty
        As in :func:`eigenvalue_band`.

    Returns
    -------
    dict
        ``freqs`` (n_f,) Hz; ``response`` (n_f, l, r_e) complex at θ̂; ``magnitude``,
        ``magnitude_lower``, ``magnitude_upper``, ``magnitude_std`` (n_f, l, r_e);
        ``phase`` (rad, unwrapped along frequency), ``phase_lower``, ``phase_upper``,
        ``phase_std`` (n_f, l, r_e); ``level``, ``method``, ``n_failed``.
    """
    _check_method(method)
    unc = _resolve(model, uncertainty)
    _linear_part(model)  # refuses a model without one
    nyq = 0.5 / float(model.dt)
    if freqs is None:
        f = np.logspace(np.log10(nyq) - 3, np.log10(nyq), 200)
    else:
        f = np.asarray(freqs, dtype=float).reshape(-1)
        if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0) or np.any(f > nyq):
            raise InputError(f"freqs must be finite, in [0, {nyq:g}] Hz (Nyquist)")
    w = 2 * np.pi * f * float(model.dt)
    G0 = _freq_response(_rebuild(model, unc, unc.theta), w)

    def fun(m):
        G = _freq_response(m, w)
        ratio = np.divide(G, G0, out=np.ones_like(G), where=np.abs(G0) > 0)
        return np.stack([np.abs(G), np.angle(ratio)])  # phase relative to θ̂: no wrapping

    _, f0, res, failed = _propagate(model, unc, fun, method, n_samples, rng)
    lo, hi, std = _bands(f0, res, method, level)
    phase = np.unwrap(np.angle(G0), axis=0)
    return {"freqs": f, "response": G0, "magnitude": np.abs(G0),
            "magnitude_lower": np.clip(lo[0], 0.0, None), "magnitude_upper": hi[0],
            "magnitude_std": std[0], "phase": phase, "phase_lower": phase + lo[1],
            "phase_upper": phase + hi[1], "phase_std": std[1], "level": float(level),
            "method": method, "n_failed": int(failed)}


def curve_band(model, uncertainty=None, *, n_grid=200, level=0.95, method="delta",
               n_samples=300, rng=0):
    """Bands of the static curves of ``model.nonlinearities()`` (input and feedback curves
    of a Hammerstein model; every group the model reports).

    Returns
    -------
    dict
        The groups of ``nonlinearities()`` (``"inputs"``, ``"feedback"``, ...), each a list
        of dicts with ``name``, ``x`` (n_grid,), ``curve`` (n_grid,) at θ̂, ``lower``,
        ``upper``, ``std`` (n_grid,); plus ``level``, ``method``, ``n_failed``.
    """
    _check_method(method)
    unc = _resolve(model, uncertainty)
    if not hasattr(model, "nonlinearities"):
        raise InputError(f"{type(model).__name__} has no static curves (nonlinearities())")
    nom = _quiet(_rebuild(model, unc, unc.theta).nonlinearities, n_grid)
    groups = [g for g, v in nom.items() if isinstance(v, list) and v
              and all(isinstance(c, dict) and "curve" in c for c in v)]
    if not groups:
        raise InputError(f"{type(model).__name__} has no static curves to band")

    def fun(m):
        d = m.nonlinearities(n_grid)
        return np.stack([np.asarray(c["curve"], dtype=float) for g in groups for c in d[g]])

    _, f0, res, failed = _propagate(model, unc, fun, method, n_samples, rng)
    lo, hi, std = _bands(f0, res, method, level)
    out, i = {}, 0
    for g in groups:
        out[g] = []
        for c in nom[g]:
            out[g].append({"name": c.get("name"), "x": np.asarray(c["x"]), "curve": f0[i],
                           "lower": lo[i], "upper": hi[i], "std": std[i]})
            i += 1
    out.update({"level": float(level), "method": method, "n_failed": int(failed)})
    return out


def simulation_band(model, u, uncertainty=None, *, x0=None, y_init=None, level=0.95,
                    method="sampling", n_samples=200, rng=0):
    """Free-run prediction band from the parameter uncertainty.

    ``"sampling"``: θ_s ~ N(θ̂, Σ), each model rebuilt and run on ``u``; the band is the
    pointwise quantiles. ``"delta"``: the free run differentiated along the principal
    directions of Σ (2 rank(Σ) runs), y ± z σ. ``"auto"``: the delta method when
    2 rank(Σ) <= ``n_samples``, else sampling. The band covers the noise-free output: it
    holds the parameter uncertainty only, not the measurement noise.

    Parameters
    ----------
    model : a model with a registered parametrisation
    u : array_like, shape (n_samples, m)
    x0, y_init
        Start of the free run, as for ``model.simulate``.
    method : {"sampling", "delta", "auto"}
    level, n_samples, rng, uncertainty
        As in :func:`eigenvalue_band`.

    Returns
    -------
    dict
        ``y`` (n_samples, l) free run at θ̂; ``lower``, ``upper``, ``std`` (n_samples, l);
        ``level``, ``method``, ``n_failed`` (sampled models whose run diverged or failed:
        left out of the quantiles).
    """
    unc = _resolve(model, uncertainty)
    if method == "auto":
        method = "delta" if 2 * unc.factor().shape[1] <= int(n_samples) else "sampling"
    _check_method(method)
    u = model._check_u(u) if hasattr(model, "_check_u") else np.asarray(u, dtype=float)

    def fun(m):
        return m.simulate(u, x0, y_init=y_init)

    _, f0, res, failed = _propagate(model, unc, fun, method, n_samples, rng)
    lo, hi, std = _bands(f0, res, method, level)
    return {"y": f0, "lower": lo, "upper": hi, "std": std, "level": float(level),
            "method": method, "n_failed": int(failed)}
