"""Truncated trigonometric bases for the static nonlinearities of the Hammerstein model.

The input nonlinearity f(u) and the feedback nonlinearity g(y) of the seed's model
(seed eqs. 2-8) are expanded per channel in a truncated Fourier basis with the channel's own
range [lo, hi] (theory and references: ``docs/theory/hammerstein.md``):

    x_m = (hi + lo)/2,  x_d = (hi - lo)/2,  θ_k(x) = kπ (x - x_m)/x_d,
    φ_k(x) = [cos θ_k(x), sin θ_k(x)],  k = 1..N_h.

Design choices (each explained in ``docs/theory/hammerstein.md``):

* the k = 0 (constant) terms are dropped and every column is centred over the fitting
  data, the means are stored; ``seed_literal=True`` keeps the paper's literal
  Φ with constants and no centring, the baseline that fails;
* values outside the range are clipped with a :class:`RangeWarning`, never wrapped
  around (the basis is periodic);
* ``kind="halfcos"`` gives cos(kπ (x - lo)/(hi - lo)), k = 1..2N_h;
* :func:`attenuation_factors` gives ρ_k = exp(-k²π²σ²/(2 x_d²)) for Gaussian
  measurement noise, the factor by which a consistent EIV method under-estimates each
  coefficient, and :func:`deattenuate` undoes it;
* :class:`FeedbackBasis` is the *deflated* feedback basis ζ⊥(y) = ζ(y) - T [1; y] with T
  from least squares over the fitting data, so the feedback part carries only the
  nonlinear part of g (the linear part is absorbed into A, where it belongs).

Column order: channel by channel; inside a channel ``[cos1, sin1, cos2, sin2, ...]`` for
``"fourier"`` and ``[c1, c2, ..., c2N_h]`` for ``"halfcos"``; with ``seed_literal`` a
constant column leads each channel.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._validation import (
    ExcitationWarning,
    InputError,
    as_matrix,
    as_vector,
    check_finite,
)
from auvsid.kernels import basis as _k
from auvsid.kernels.basis import n_functions

__all__ = [
    "ConditioningWarning",
    "ExcitationWarning",
    "FeedbackBasis",
    "FourierBasis",
    "RangeWarning",
    "attenuation_factors",
    "basis_from_dict",
    "clip_to_range",
    "deattenuate",
    "deflation_matrix",
    "fourier_derivative",
    "fourier_features",
    "lift",
    "n_functions",
    "shift_feedback_basis",
]

KINDS = ("fourier", "halfcos")
#: kinds of the feedback basis: the trigonometric ones and "poly", s^p for p = 2..2N_h + 1
#: with s the output scaled to [-1, 1] on its range (a cubic stiffness that extrapolates)
FEEDBACK_KINDS = KINDS + ("poly",)
#: Gram condition number above which :class:`ConditioningWarning` is raised.
CONDITION_LIMIT = 1e10
#: Gram eigenvalues below RANK_TOL * λ_max count as rank loss (:class:`ExcitationWarning`).
RANK_TOL = 1e-13


class RangeWarning(UserWarning):
    """Data outside a basis range were clipped to it (``docs/theory/hammerstein.md``)."""


class ConditioningWarning(UserWarning):
    """The Gram matrix of the centred basis is badly conditioned (docs/theory/hammerstein.md)."""


# ----------------------------------------------------------------------------- kernels


def fourier_features(x, lo, hi, harmonics: int, kind: str = "fourier", constant: bool = False):
    """Truncated trigonometric basis of every channel, uncentred (``docs/theory/hammerstein.md``).

    Parameters
    ----------
    x : ndarray, shape (n_samples, n_channels)
        Values, assumed inside [lo, hi] (clip first with :func:`clip_to_range`).
    lo, hi : ndarray, shape (n_channels,)
        Per-channel range.
    harmonics : int
        N_h >= 1.
    kind : {"fourier", "halfcos"}
    constant : bool
        Prepend the k = 0 column (the seed's literal Φ) to every channel.

    Returns
    -------
    ndarray, shape (n_samples, n_channels * q)
        q = 2 N_h (+1 with ``constant``).

    Examples
    --------
    >>> import numpy as np
    >>> fourier_features(np.array([[0.0]]), np.array([-1.0]), np.array([1.0]), 1)
    array([[1., 0.]])
    """
    if kind not in FEEDBACK_KINDS:
        raise InputError(f"kind must be one of {FEEDBACK_KINDS}, got {kind!r}")
    x = np.ascontiguousarray(x, dtype=float)
    n, m = x.shape
    out = np.empty((n, m * n_functions(harmonics, constant)))
    if kind == "poly":
        return _k.poly_rows(x, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float),
                            int(harmonics), bool(constant), out)
    return _k.trig_rows(x, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float),
                        int(harmonics), kind == "halfcos", bool(constant), out)


def fourier_derivative(x, lo, hi, harmonics: int, kind: str = "fourier"):
    """d/dx of every column of :func:`fourier_features` (no constant), same shape.

    Examples
    --------
    >>> import numpy as np
    >>> fourier_derivative(np.array([[0.0]]), np.array([-1.0]), np.array([1.0]), 1) / np.pi
    array([[-0.,  1.]])
    """
    x = np.asarray(x, dtype=float)
    n, m = x.shape
    q = n_functions(harmonics)
    out = np.empty((n, m * q))
    for j in range(m):
        c0 = j * q
        if kind == "fourier":
            xm = 0.5 * (hi[j] + lo[j])
            xd = 0.5 * (hi[j] - lo[j])
            base = np.pi * (x[:, j] - xm) / xd
            for k in range(1, harmonics + 1):
                w = k * np.pi / xd
                out[:, c0 + 2 * (k - 1)] = -w * np.sin(k * base)
                out[:, c0 + 2 * (k - 1) + 1] = w * np.cos(k * base)
        elif kind == "poly":
            xm = 0.5 * (hi[j] + lo[j])
            xd = 0.5 * (hi[j] - lo[j])
            s = (x[:, j] - xm) / xd
            for p in range(2, 2 * harmonics + 2):
                out[:, c0 + p - 2] = p * s ** (p - 1) / xd
        else:
            span = hi[j] - lo[j]
            base = np.pi * (x[:, j] - lo[j]) / span
            for k in range(1, 2 * harmonics + 1):
                out[:, c0 + k - 1] = -(k * np.pi / span) * np.sin(k * base)
    return out


def clip_to_range(x, lo, hi, names=None, what: str = "data"):
    """Clip every channel of ``x`` to [lo, hi]; warn with :class:`RangeWarning` if any was out.

    The trigonometric basis is periodic with period hi - lo, so an out-of-range value
    would wrap around (full forward treated like full reverse); clipping is the only
    honest choice (``docs/theory/hammerstein.md``).

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
        A clipped copy (``x`` itself when nothing was out of range).

    Examples
    --------
    >>> import numpy as np, warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", RangeWarning)
    ...     clip_to_range(np.array([[2.0]]), np.array([-1.0]), np.array([1.0]))
    array([[1.]])
    """
    below = x < lo
    above = x > hi
    if not (below.any() or above.any()):
        return x
    frac = (below | above).mean(axis=0)
    bad = np.flatnonzero(frac > 0)
    labels = [names[j] if names else str(j) for j in bad]
    detail = ", ".join(f"{lab} ({100 * frac[j]:.2g} %)" for lab, j in zip(labels, bad, strict=True))
    warnings.warn(
        f"{what} outside the basis range were clipped to it, channel(s) {detail}; "
        "the basis is periodic and is never extrapolated (docs/theory/hammerstein.md)",
        RangeWarning,
        stacklevel=3,
    )
    return np.clip(x, lo, hi)


def attenuation_factors(harmonics: int, lo, hi, noise_std, kind: str = "fourier",
                        constant: bool = False):
    """Attenuation ρ of every basis column under Gaussian measurement noise.

    For x̃ = x + v, v ~ N(0, σ²) independent of x, E[cos θ_k(x̃) | x] = ρ_k cos θ_k(x) and
    likewise for sin, with ρ_k = φ_v(ω_k) = exp(-ω_k² σ² / 2); ω_k = kπ/x_d for the Fourier
    basis (so ρ_k = exp(-k²π²σ²/(2 x_d²))) and ω_k = kπ/(hi - lo) for the half-cosine one.
    Centring does not change ρ (the mean is attenuated by the same factor).

    Parameters
    ----------
    harmonics : int
    lo, hi : ndarray, shape (n_channels,)
    noise_std : float or ndarray, shape (n_channels,)
        Standard deviation σ of the measurement noise of each channel.
    kind : {"fourier", "halfcos"}
    constant : bool
        Include the k = 0 column (ρ_0 = 1).

    Returns
    -------
    ndarray, shape (n_channels * q,)

    Examples
    --------
    >>> import numpy as np
    >>> r = attenuation_factors(1, np.array([-2.0]), np.array([2.0]), 0.3)
    >>> bool(np.allclose(r, np.exp(-np.pi**2 * 0.09 / 8)))
    True
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    sig = np.broadcast_to(np.asarray(noise_std, dtype=float), lo.shape)
    if np.any(sig < 0) or not np.all(np.isfinite(sig)):
        raise InputError(f"noise_std must be finite and >= 0, got {noise_std!r}")
    out = []
    for j in range(lo.shape[0]):
        if constant:
            out.append(1.0)
        if kind == "fourier":
            xd = 0.5 * (hi[j] - lo[j])
            for k in range(1, harmonics + 1):
                rho = np.exp(-(k**2) * np.pi**2 * sig[j] ** 2 / (2 * xd**2))
                out.extend([rho, rho])
        else:
            span = hi[j] - lo[j]
            for k in range(1, 2 * harmonics + 1):
                out.append(np.exp(-((k * np.pi / span) ** 2) * sig[j] ** 2 / 2))
    return np.asarray(out)


def deattenuate(coef, rho):
    """Undo EIV attenuation: M1 = M̂1 · diag(ρ) (``docs/theory/hammerstein.md``).

    Parameters
    ----------
    coef : ndarray, shape (n_rows, r)
        Estimated coefficients (columns belong to basis functions).
    rho : ndarray, shape (r,)
        From :func:`attenuation_factors` / ``FourierBasis.attenuation``.

    Examples
    --------
    >>> import numpy as np
    >>> deattenuate(np.ones((1, 2)), np.array([0.5, 0.25]))
    array([[0.5 , 0.25]])
    """
    coef = np.asarray(coef, dtype=float)
    rho = np.asarray(rho, dtype=float)
    if coef.ndim != 2 or coef.shape[1] != rho.shape[0]:
        raise InputError(f"coef must have shape (n_rows, {rho.shape[0]}), got {coef.shape}")
    return _k.deattenuate(coef, rho)


def deflation_matrix(z, y):
    """T of the deflated basis ζ⊥ = ζ - [1, y] T, by least squares (``docs/theory/hammerstein.md``).

    Parameters
    ----------
    z : ndarray, shape (n_samples, r)
        Raw feedback basis ζ(y).
    y : ndarray, shape (n_samples, l)
        The (clipped) outputs it was computed from.

    Returns
    -------
    ndarray, shape (1 + l, r)
        Rows: intercept, then one row per output.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.linspace(-1, 1, 5)[:, None]
    >>> deflation_matrix(2 + 3 * y, y).round(12).tolist()
    [[2.0], [3.0]]
    """
    reg = np.column_stack([np.ones(y.shape[0]), y])  # [1, y]
    # QR-based least squares: column scaling keeps it accurate for any output units.
    scale = np.maximum(np.abs(reg).max(axis=0), 1e-300)
    t, *_ = np.linalg.lstsq(reg / scale, z, rcond=None)
    return t / scale[:, None]


def _gram_condition(z):
    """Condition number of the Gram matrix G = zᵀz/N of (already centred) columns,
    and the numerical rank of z.

    G costs N r² flops once (BLAS), far less than an SVD of z; its eigenvalues are exact to
    about 1e-16 λ_max, so eigenvalues below ``RANK_TOL`` λ_max count as rank loss.
    """
    if z.shape[1] == 0:
        return 1.0, 0
    lam = np.linalg.eigvalsh(z.T @ z / z.shape[0])
    top = max(lam[-1], 1e-300)
    rank = int(np.sum(lam > RANK_TOL * top))
    if lam[0] <= 0:
        return np.inf, rank
    return float(top / lam[0]), rank


def _warn_gram(cond, rank, width, what, stacklevel=3):
    """ExcitationWarning when rank < width, ConditioningWarning when cond > limit."""
    if rank < width:
        warnings.warn(
            f"{what} has rank {rank} < its width {width} on the fitting data: the data cannot "
            "excite the asked-for nonlinearity (docs/theory/hammerstein.md); use a richer input or "
            "fewer harmonics",
            ExcitationWarning,
            stacklevel=stacklevel,
        )
    elif cond > CONDITION_LIMIT:
        warnings.warn(
            f"Gram matrix of the {what} has condition number {cond:.3g} > "
            f"{CONDITION_LIMIT:.0g} (docs/theory/hammerstein.md): the data barely excite the basis "
            "(or occupy too small a part of the range); use fewer harmonics, a narrower "
            "range or a richer input",
            ConditioningWarning,
            stacklevel=stacklevel,
        )


# ----------------------------------------------------------------------------- classes


def _check_ranges(lo, hi, n=None):
    lo = as_vector("lo", lo, n)
    hi = as_vector("hi", hi, lo.shape[0])
    if np.any(hi <= lo):
        j = int(np.flatnonzero(hi <= lo)[0])
        raise InputError(f"range of channel {j} is empty: lo={lo[j]!r} >= hi={hi[j]!r}")
    return lo, hi


def _check_harmonics(harmonics):
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)):
        raise InputError(f"harmonics must be an integer >= 1, got {harmonics!r}")
    if harmonics < 1:
        raise InputError(f"harmonics must be >= 1, got {harmonics!r}")
    return int(harmonics)


def _range_from_data(x, margin):
    if not (np.isfinite(margin) and margin >= 0):
        raise InputError(f"margin must be finite and >= 0, got {margin!r}")
    xmin = x.min(axis=0)
    xmax = x.max(axis=0)
    span = xmax - xmin
    if np.any(span <= 0):
        j = int(np.flatnonzero(span <= 0)[0])
        raise InputError(
            f"channel {j} is constant ({xmin[j]!r}): a constant signal cannot excite a "
            "nonlinearity (docs/theory/hammerstein.md)"
        )
    return xmin - margin * span, xmax + margin * span  # margin δ on both sides


class _TrigBasis:
    """Shared core of :class:`FourierBasis` and :class:`FeedbackBasis` (thin wrapper)."""

    _role = "x"
    _kind_name = "basis"
    _kinds = KINDS

    def __init__(self, lo, hi, harmonics, kind="fourier", seed_literal=False, names=None):
        self.lo, self.hi = _check_ranges(lo, hi)
        self.harmonics = _check_harmonics(harmonics)
        if kind not in self._kinds:
            raise InputError(f"kind must be one of {self._kinds}, got {kind!r}")
        self.kind = kind
        self.seed_literal = bool(seed_literal)
        m = self.lo.shape[0]
        if names is None:
            names = [f"{self._role}{j}" for j in range(m)]
        names = [str(s) for s in names]
        if len(names) != m:
            raise InputError(f"names must have {m} entries, got {len(names)}")
        self.names = names
        self.means_ = None
        self.gram_condition_ = None
        self.data_lo_ = None
        self.data_hi_ = None

    # --- shape information
    @property
    def n_inputs(self) -> int:
        """Number of scalar channels the basis takes."""
        return int(self.lo.shape[0])

    @property
    def q(self) -> int:
        """Functions per channel: 2N_h, or 2N_h + 1 with ``seed_literal``."""
        return n_functions(self.harmonics, self.seed_literal)

    @property
    def n_features(self) -> int:
        """Width r of the transformed array."""
        return self.n_inputs * self.q

    @property
    def feature_names(self) -> list[str]:
        """One label per column, e.g. ``u0_cos1``, ``u0_sin1``."""
        out = []
        for name in self.names:
            if self.seed_literal:
                out.append(f"{name}_1")
            if self.kind == "fourier":
                for k in range(1, self.harmonics + 1):
                    out += [f"{name}_cos{k}", f"{name}_sin{k}"]
            elif self.kind == "poly":
                out += [f"{name}_p{p}" for p in range(2, 2 * self.harmonics + 2)]
            else:
                out += [f"{name}_hc{k}" for k in range(1, 2 * self.harmonics + 1)]
        return out

    @property
    def is_fitted(self) -> bool:
        return self.seed_literal or self.means_ is not None

    def channel_columns(self, j: int) -> slice:
        """Columns of channel ``j`` in the transformed array (constant included if literal)."""
        return slice(j * self.q, (j + 1) * self.q)

    # --- math
    def _validate(self, x, name):
        return as_matrix(name, x, self.n_inputs, allow_1d=self.n_inputs == 1)

    def raw_features(self, x, *, clip=True):
        """Uncentred, undeflated features of validated ``x`` (clipped with a warning)."""
        if clip:
            x = clip_to_range(x, self.lo, self.hi, self.names, what=f"{self._kind_name} values")
        return fourier_features(x, self.lo, self.hi, self.harmonics, self.kind, self.seed_literal)

    def _check_excitation(self, x):
        """Warn when ``x`` cannot excite the asked-for basis (rank of ξ(x) < width)."""
        need = n_functions(self.harmonics) + 1  # q0 functions + the constant
        for j in range(self.n_inputs):
            levels = np.unique(x[:, j]).shape[0]
            if levels < need:
                warnings.warn(
                    f"channel {self.names[j]} takes only {levels} distinct values but "
                    f"{self.harmonics} harmonics need at least {need}: rank of its basis is "
                    f"at most {levels - 1} < {need - 1}, so the nonlinearity is not identifiable "
                    "(binary/PRBS inputs excite 2 points only, docs/theory/hammerstein.md); use a "
                    "multi-level input or fewer harmonics",
                    ExcitationWarning,
                    stacklevel=4,
                )

    def attenuation(self, noise_std):
        """(r,) attenuation factors ρ under Gaussian noise of std ``noise_std``.

        ``noise_std`` is a scalar or one value per channel; de-attenuate estimated
        coefficients with ``M1 <- M1_hat * rho`` (:func:`deattenuate`).
        """
        if self.kind == "poly":
            raise InputError("attenuation factors are those of the trigonometric bases; the "
                             "polynomial kind has none")
        return attenuation_factors(
            self.harmonics, self.lo, self.hi, noise_std, self.kind, self.seed_literal
        )

    # --- serialisation
    def _base_dict(self):
        return {
            "type": type(self).__name__,
            "lo": self.lo.tolist(),
            "hi": self.hi.tolist(),
            "harmonics": self.harmonics,
            "kind": self.kind,
            "seed_literal": self.seed_literal,
            "names": list(self.names),
            "means": None if self.means_ is None else self.means_.tolist(),
            "gram_condition": (None if self.gram_condition_ is None else
                               self.gram_condition_ if np.isfinite(self.gram_condition_)
                               else "inf"),  # JSON has no inf
            "data_lo": None if self.data_lo_ is None else self.data_lo_.tolist(),
            "data_hi": None if self.data_hi_ is None else self.data_hi_.tolist(),
        }

    @classmethod
    def _from_base_dict(cls, d):
        if d.get("type", cls.__name__) != cls.__name__:
            raise InputError(f"dict describes a {d.get('type')!r}, not a {cls.__name__}")
        try:
            b = cls(d["lo"], d["hi"], d["harmonics"], kind=d["kind"],
                    seed_literal=d["seed_literal"], names=d.get("names"))
        except KeyError as exc:
            raise InputError(f"basis description lacks the key {exc.args[0]!r}") from None
        if d.get("means") is not None:
            b.means_ = np.asarray(d["means"], dtype=float)
        gc = d.get("gram_condition")
        b.gram_condition_ = None if gc is None else float(gc)
        for key in ("data_lo", "data_hi"):
            if d.get(key) is not None:
                setattr(b, key + "_", np.asarray(d[key], dtype=float))
        return b

    def __repr__(self):
        lit = ", seed_literal=True" if self.seed_literal else ""
        return (f"{type(self).__name__}(n_inputs={self.n_inputs}, harmonics={self.harmonics}, "
                f"kind={self.kind!r}{lit})")


class FourierBasis(_TrigBasis):
    """Static input-nonlinearity basis ξ(u), per-channel ranges (``docs/theory/hammerstein.md``).

    Parameters
    ----------
    lo, hi : array_like, shape (m,)
        Range of every input channel; values outside are clipped with a
        :class:`RangeWarning`.
    harmonics : int
        N_h; each channel contributes 2 N_h centred functions (k = 0 dropped).
    kind : {"fourier", "halfcos"}
        The seed's basis (default) or the half-cosine variant.
    seed_literal : bool
        Keep the paper's literal Φ: constants included, no centring (the seed-literal baseline).
    names : list of str, optional
        Channel names used in feature names and messages.

    Attributes
    ----------
    means_ : ndarray, shape (r,)
        Centring means stored by :meth:`fit`.
    gram_condition_ : float
        Condition number of the Gram matrix of the centred features.
    data_lo_, data_hi_ : ndarray, shape (m,)
        Range of the fitting data (clipped to [lo, hi]); curves are trustworthy only there.

    Examples
    --------
    >>> import numpy as np
    >>> u = np.random.default_rng(0).uniform(-1, 1, (500, 2))
    >>> b = FourierBasis.from_data(u, harmonics=3)
    >>> xi = b.transform(u)
    >>> xi.shape, bool(np.allclose(xi.mean(axis=0), 0))
    ((500, 12), True)
    """

    _role = "u"
    _kind_name = "input"

    @classmethod
    def from_data(cls, x, harmonics, margin=0.2, kind="fourier", seed_literal=False, names=None):
        """Range from the data, margin (fraction of the span) on each side; fitted on ``x``."""
        x = as_matrix("x", x, allow_1d=True)
        lo, hi = _range_from_data(x, float(margin))
        return cls(lo, hi, harmonics, kind, seed_literal, names).fit(x)

    @classmethod
    def from_limits(cls, lo, hi, harmonics, kind="fourier", seed_literal=False, names=None):
        """Range from the actuator limits (the preferred choice); call :meth:`fit` next."""
        return cls(lo, hi, harmonics, kind, seed_literal, names)

    def fit(self, x) -> FourierBasis:
        """Store the centring mean of every basis column over ``x``; returns self.

        Warns (:class:`ExcitationWarning`) if a channel has too few distinct amplitudes for
        the asked-for harmonics and (:class:`ConditioningWarning`) if the centred Gram
        matrix is ill-conditioned.
        """
        x = self._validate(x, "x")
        self._check_excitation(x)
        z = self.raw_features(x)
        self.data_lo_ = np.clip(x.min(axis=0), self.lo, self.hi)  # range the fit saw
        self.data_hi_ = np.clip(x.max(axis=0), self.lo, self.hi)
        if self.seed_literal:
            self.means_ = np.zeros(z.shape[1])  # literal Φ: no centring (the seed-literal baseline)
            self.gram_condition_, _ = _gram_condition(z)  # rank-deficient by design
            return self
        self.means_ = z.mean(axis=0)
        self.gram_condition_, rank = _gram_condition(z - self.means_)
        _warn_gram(self.gram_condition_, rank, z.shape[1], "centred input basis ξ(u)")
        return self

    def transform(self, x):
        """ξ(x) - means: (N, m) -> (N, r); clips outside the range with a warning.

        Returns
        -------
        ndarray, shape (n_samples, n_features)
        """
        if not self.is_fitted:
            raise InputError("FourierBasis is not fitted: call fit(x) first (centring)")
        x = self._validate(x, "x")
        z = self.raw_features(x)
        if not self.seed_literal:
            z -= self.means_
        return z

    def to_dict(self) -> dict:
        """Plain-JSON description; ``from_dict(to_dict())`` transforms identically."""
        return self._base_dict()

    @classmethod
    def from_dict(cls, d) -> FourierBasis:
        return cls._from_base_dict(d)


class FeedbackBasis(_TrigBasis):
    """Deflated feedback basis ζ⊥(y) = ζ(clip y) - [1, clip y] T (``docs/theory/hammerstein.md``).

    ``seed_literal=True`` gives the raw ζ(y) of the paper (constants, no deflation), the
    construction that makes MOESP fail. The deflation uses clipped outputs so the
    feedback stays bounded in free run.

    Parameters
    ----------
    lo, hi : array_like, shape (l,)
        Output ranges; choose them so the data cover 60-90 % of the range.
    harmonics : int
    kind : {"fourier", "halfcos"}
    seed_literal : bool
    names : list of str, optional

    Attributes
    ----------
    T_ : ndarray, shape (1 + l, r)
        Deflation matrix (intercept row first), from least squares over the fitting data.
    means_ : ndarray, shape (r,)
        Means of the raw columns over the fitting data (for reference; the intercept of
        ``T_`` does the centring).
    gram_condition_ : float
        Condition number of the Gram matrix of ζ⊥ over the fitting data.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.random.default_rng(1).normal(size=(400, 2))
    >>> fb = FeedbackBasis.from_data(y, harmonics=2)
    >>> z = fb.transform(y)
    >>> bool(np.abs(np.column_stack([np.ones(400), y]).T @ z).max() < 1e-9)
    True
    """

    _role = "y"
    _kind_name = "output"
    _kinds = FEEDBACK_KINDS

    def __init__(self, lo, hi, harmonics, kind="fourier", seed_literal=False, names=None):
        super().__init__(lo, hi, harmonics, kind, seed_literal, names)
        self.T_ = None

    @property
    def is_fitted(self) -> bool:
        return self.seed_literal or self.T_ is not None

    @classmethod
    def from_data(cls, y, harmonics, margin=0.2, kind="fourier", seed_literal=False, names=None):
        """Range from the data with a margin on each side, fitted (deflated) on ``y``."""
        y = as_matrix("y", y, allow_1d=True)
        lo, hi = _range_from_data(y, float(margin))
        return cls(lo, hi, harmonics, kind, seed_literal, names).fit(y)

    @classmethod
    def from_limits(cls, lo, hi, harmonics, kind="fourier", seed_literal=False, names=None):
        """Range from known output limits; call :meth:`fit` next."""
        return cls(lo, hi, harmonics, kind, seed_literal, names)

    def fit(self, y) -> FeedbackBasis:
        """Fit the deflation T over ``y`` and store it; returns self."""
        y = self._validate(y, "y")
        yc = clip_to_range(y, self.lo, self.hi, self.names, what="output values")
        z = fourier_features(yc, self.lo, self.hi, self.harmonics, self.kind, self.seed_literal)
        self.means_ = z.mean(axis=0)
        self.data_lo_ = yc.min(axis=0)  # range the fit saw
        self.data_hi_ = yc.max(axis=0)
        if self.seed_literal:
            self.T_ = None
            self.gram_condition_, _ = _gram_condition(z)
            return self
        self._check_excitation(yc)
        self.T_ = deflation_matrix(z, yc)  # ζ⊥ = ζ - [1, y] T
        zp = _k.deflate_rows(z.copy(), np.ascontiguousarray(yc), self.T_)
        self.gram_condition_, rank = _gram_condition(zp)
        _warn_gram(self.gram_condition_, rank, z.shape[1], "deflated feedback basis ζ⊥(y)")
        return self

    def transform(self, y):
        """ζ⊥(y): (N, l) -> (N, r2), clipped with a warning outside the range."""
        if not self.is_fitted:
            raise InputError("FeedbackBasis is not fitted: call fit(y) first (deflation)")
        y = self._validate(y, "y")
        yc = clip_to_range(y, self.lo, self.hi, self.names, what="output values")
        z = fourier_features(yc, self.lo, self.hi, self.harmonics, self.kind, self.seed_literal)
        if not self.seed_literal:
            _k.deflate_rows(z, np.ascontiguousarray(yc), self.T_)  # ζ⊥ = ζ - [1, y] T
        return z

    def to_dict(self) -> dict:
        """Plain-JSON description including ``T``; round-trips exactly."""
        d = self._base_dict()
        d["T"] = None if self.T_ is None else self.T_.tolist()
        return d

    @classmethod
    def from_dict(cls, d) -> FeedbackBasis:
        b = cls._from_base_dict(d)
        if d.get("T") is not None:
            b.T_ = np.asarray(d["T"], dtype=float)
        return b


def shift_feedback_basis(fb, delta):
    """The feedback basis of the argument y' = y - delta: new(y') = fb(y' + delta).

    Ranges and data ranges move by -delta; the deflation intercept absorbs the shift,
    T0' = T0 + delta T1 (zeta_perp = zeta - [1, y] T, docs/theory/hammerstein.md, "The deflated
    feedback basis").

    Examples
    --------
    >>> import numpy as np
    >>> y = np.random.default_rng(1).normal(size=(400, 2))
    >>> fb = FeedbackBasis.from_data(y, harmonics=2)
    >>> delta = np.array([0.3, -0.1])
    >>> moved = shift_feedback_basis(fb, delta)
    >>> bool(np.allclose(moved.transform(y - delta), fb.transform(y)))
    True
    """
    d = fb.to_dict()
    delta = np.asarray(delta, dtype=float)
    for key in ("lo", "hi", "data_lo", "data_hi"):
        if d.get(key) is not None:
            d[key] = (np.asarray(d[key], float) - delta).tolist()
    if d.get("T") is not None:
        T = np.asarray(d["T"], float)
        T[0] = T[0] + delta @ T[1:]
        d["T"] = T.tolist()
    return FeedbackBasis.from_dict(d)


def basis_from_dict(d):
    """Rebuild a :class:`FourierBasis` or :class:`FeedbackBasis` from its ``to_dict``.

    Examples
    --------
    >>> b = FourierBasis([-1.0], [1.0], 2, seed_literal=True)
    >>> basis_from_dict(b.to_dict()).n_features
    5
    """
    if d is None:
        return None
    kinds = {"FourierBasis": FourierBasis, "FeedbackBasis": FeedbackBasis}
    try:
        return kinds[d["type"]].from_dict(d)
    except KeyError:
        raise InputError(f"unknown basis type {d.get('type')!r}") from None


def lift(u, y=None, input_basis=None, feedback_basis=None):
    """Lifted regressor e = [ξ(u), ζ⊥(y)] of seed eq. 8.

    Parameters
    ----------
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l), optional
        Needed when ``feedback_basis`` is given.
    input_basis : FourierBasis, optional
        None: u itself (linear model).
    feedback_basis : FeedbackBasis, optional
        None: no ζ part.

    Returns
    -------
    ndarray, shape (n_samples, r_e)

    Examples
    --------
    >>> import numpy as np
    >>> lift(np.ones((3, 2))).shape
    (3, 2)
    """
    if input_basis is None:
        xi = as_matrix("u", u, allow_1d=True)
    else:
        xi = input_basis.transform(u)
    if feedback_basis is None:
        return xi
    if y is None:
        raise InputError("y is required when a feedback_basis is given")
    z = feedback_basis.transform(y)
    if z.shape[0] != xi.shape[0]:
        raise InputError(f"u and y must have the same number of samples, got "
                         f"{xi.shape[0]} and {z.shape[0]}")
    return check_finite("e", np.hstack([xi, z]))
