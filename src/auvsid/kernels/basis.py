"""The truncated trigonometric basis, its deflation and de-attenuation: one kernel each.

Every evaluation of the basis in the package goes through :func:`trig_channel` (one scalar
channel), so a row, a block of rows and a whole record give bit-identical values (the batch
basis of :mod:`auvsid.basis`, the model's free run, the recursive estimators and the AUV
lifting all call it). For a channel with range [lo, hi] and N_h harmonics
(docs/theory/hammerstein.md; Yan et al. 2014, eqs. 2-4):

    x_m = (hi + lo)/2,  x_d = (hi - lo)/2,  θ_1(x) = π (x - x_m)/x_d,
    "fourier":  [cos kθ_1, sin kθ_1],  k = 1..N_h;
    "halfcos":  cos(kπ (x - lo)/(hi - lo)),  k = 1..2N_h;

optionally led by the constant φ_0 = 1 (the seed's literal Φ, Yan et al. 2014, eq. 4). The
deflated feedback basis is ζ⊥(y) = ζ(y) - [1, y] T (docs/theory/hammerstein.md).

Nothing here imports from the rest of :mod:`auvsid` except the optional-numba shim; the
functions take and return plain arrays and are numba-compiled when numba is installed (the
uncompiled function is the NumPy twin, ``auvsid._numba.python_version``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from auvsid._numba import njit

__all__ = [
    "FeedbackArgs",
    "clip_row",
    "deattenuate",
    "deflate_row",
    "deflate_rows",
    "feedback_row",
    "n_functions",
    "poly_row",
    "poly_rows",
    "trig_channel",
    "trig_row",
    "trig_rows",
]


class FeedbackArgs(NamedTuple):
    """A fitted feedback basis ζ⊥ as plain arrays, the argument bundle of the kernels.

    Attributes
    ----------
    lo, hi : ndarray, shape (l,)
        Output ranges (deviation units).
    harmonics : int
        N_h.
    halfcos : bool
        Half-cosine basis instead of the Fourier one.
    literal : bool
        The seed's literal ζ (constants, no deflation).
    T : ndarray, shape (1 + l, r2)
        Deflation matrix (ignored when ``literal``).
    poly : bool
        The polynomial feedback kind s^p, p = 2..2N_h + 1 (:func:`poly_row`) instead of a
        trigonometric one (default False).
    """

    lo: np.ndarray
    hi: np.ndarray
    harmonics: int
    halfcos: bool
    literal: bool
    T: np.ndarray
    poly: bool = False


def n_functions(harmonics: int, constant: bool = False) -> int:
    """Basis functions per scalar channel: 2N_h, or 2N_h + 1 with the constant.

    >>> n_functions(4), n_functions(4, constant=True)
    (8, 9)
    """
    return 2 * int(harmonics) + (1 if constant else 0)


@njit(inline="always")  # inlined into the per-sample loops
def trig_channel(v, lo, hi, harmonics, halfcos, out, c0):
    """Basis of one scalar value ``v`` (inside [lo, hi]) into out[c0:c0 + 2N_h]; returns the end.

    >>> import numpy as np
    >>> out = np.zeros(2)
    >>> trig_channel(0.0, -1.0, 1.0, 1, False, out, 0), out.tolist()
    (2, [1.0, 0.0])
    """
    if halfcos:
        base = np.pi * (v - lo) / (hi - lo)  # half-cosine variant
        for k in range(1, 2 * harmonics + 1):
            out[c0 + k - 1] = np.cos(k * base)
    else:
        xm = 0.5 * (hi + lo)
        xd = 0.5 * (hi - lo)
        base = np.pi * (v - xm) / xd  # θ_1 = π (x - x_m)/x_d
        for k in range(1, harmonics + 1):
            out[c0 + 2 * (k - 1)] = np.cos(k * base)
            out[c0 + 2 * (k - 1) + 1] = np.sin(k * base)
    return c0 + 2 * harmonics


@njit(inline="always")  # inlined into the per-sample loops
def trig_row(x, lo, hi, harmonics, halfcos, constant, out):
    """Uncentred basis of one sample x (m,) into out (m q,), channel by channel.

    ``x`` must already lie in [lo, hi] (clip first). With ``constant`` the column φ_0 = 1
    leads every channel (q = 2N_h + 1), else q = 2N_h.
    """
    c = 0
    for j in range(x.shape[0]):
        if constant:
            out[c] = 1.0  # φ_0 = 1, Yan et al. 2014, eq. 4
            c += 1
        c = trig_channel(x[j], lo[j], hi[j], harmonics, halfcos, out, c)
    return out


@njit
def trig_rows(x, lo, hi, harmonics, halfcos, constant, out):
    """:func:`trig_row` of every row of x (N, m) into out (N, m q); returns ``out``."""
    for i in range(x.shape[0]):
        trig_row(x[i], lo, hi, harmonics, halfcos, constant, out[i])
    return out


@njit(inline="always")  # inlined into the per-sample loops
def poly_row(x, lo, hi, harmonics, constant, out):
    """Polynomial basis of one sample x (m,) into out (m q,): per channel s^p,
    p = 2..2N_h + 1, with s = (x - x_m)/x_d the channel's value scaled to [-1, 1] on its range
    (q = 2N_h functions, as the trigonometric kinds; led by 1 with ``constant``).

    >>> import numpy as np
    >>> poly_row(np.array([0.5]), np.array([-1.0]), np.array([1.0]), 1, False, np.zeros(2))
    array([0.25 , 0.125])
    """
    c = 0
    for j in range(x.shape[0]):
        if constant:
            out[c] = 1.0
            c += 1
        s = (x[j] - 0.5 * (hi[j] + lo[j])) / (0.5 * (hi[j] - lo[j]))
        for p in range(2, 2 * harmonics + 2):
            out[c] = s ** p
            c += 1
    return out


@njit
def poly_rows(x, lo, hi, harmonics, constant, out):
    """:func:`poly_row` of every row of x (N, m) into out (N, m q); returns ``out``."""
    for i in range(x.shape[0]):
        poly_row(x[i], lo, hi, harmonics, constant, out[i])
    return out


@njit(inline="always")  # inlined into the per-sample loops
def clip_row(x, lo, hi, out):
    """out = min(max(x, lo), hi) elementwise, one row; returns the number clipped."""
    n_clip = 0
    for j in range(x.shape[0]):
        v = x[j]
        if v < lo[j]:
            v = lo[j]
            n_clip += 1
        elif v > hi[j]:
            v = hi[j]
            n_clip += 1
        out[j] = v
    return n_clip


@njit(inline="always")  # inlined into the per-sample loops
def deflate_row(z, yc, T):
    """ζ⊥ = ζ - T[0] - ycᵀ T[1:] in place on the first T.shape[1] entries of one row z.

    yc (l,) are the clipped outputs, T (1 + l, r); z may be longer than r (the columns after
    r are left alone).
    """
    for c in range(T.shape[1]):
        acc = T[0, c]
        for a in range(yc.shape[0]):
            acc += yc[a] * T[1 + a, c]
        z[c] -= acc
    return z


@njit
def deflate_rows(z, yc, T):
    """:func:`deflate_row` of every row: z (N, r) in place, yc (N, l); returns ``z``."""
    for i in range(z.shape[0]):
        deflate_row(z[i], yc[i], T)
    return z


@njit(inline="always")  # inlined into the per-sample loops
def feedback_row(y, fb, yc, out):
    """ζ⊥(y) of one output vector y (l,) into out (r2,); ``yc`` (l,) receives clip(y).

    ``fb`` is a :class:`FeedbackArgs`. Returns the number of clipped channels.
    """
    n_clip = clip_row(y, fb.lo, fb.hi, yc)
    if fb.poly:
        poly_row(yc, fb.lo, fb.hi, fb.harmonics, fb.literal, out)
    else:
        trig_row(yc, fb.lo, fb.hi, fb.harmonics, fb.halfcos, fb.literal, out)
    if not fb.literal:
        deflate_row(out, yc, fb.T)
    return n_clip


def deattenuate(coef, rho):
    """M1 = M̂1 diag(ρ) on the leading ``rho.size`` columns of ``coef`` (a copy).

    A consistent errors-in-variables estimate of the coefficient of cos θ_k converges to ρ_k
    times the true one under Gaussian input noise (E[cos kθ(x + v)] = ρ_k cos kθ(x),
    ρ_k = exp(-ω_k² σ²/2)); multiplying by ρ undoes it (docs/theory/hammerstein.md).

    Parameters
    ----------
    coef : ndarray, shape (n_rows, r)
        Estimated coefficients; the first ``rho.size`` columns belong to the input basis.
    rho : ndarray, shape (r1,), r1 <= r

    Returns
    -------
    ndarray, shape (n_rows, r)

    Examples
    --------
    >>> import numpy as np
    >>> deattenuate(np.ones((1, 3)), np.array([0.5, 0.25]))
    array([[0.5 , 0.25, 1.  ]])
    """
    out = np.array(coef, dtype=float)
    r1 = rho.shape[0]
    out[:, :r1] *= rho[None, :]
    return out
