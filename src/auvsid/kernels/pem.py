"""Prediction-error refinement: residuals and their analytic Jacobians, one kernel per focus.

The model is the Hammerstein model with nonlinear feedback in deviation coordinates
(docs/theory/pem.md; Yan et al. 2014, eq. 8) with N2 = 0:

    x(k+1) = A x(k) + M1 ξ(k) + M2 ζ⊥(y(k)),   y(k) = C x(k) + N1 ξ(k) (+ N2 ζ⊥(y(k))),

ξ(k) the (fixed) lifted input, ζ⊥ the deflated feedback basis.  The parameter vector of one
experiment is θ = [vec A, vec M, vec C, vec N1, y_offset, x0] (row-major; M = [M1 M2]);
with the feedthrough N2 of the feedback (simulation focus only; the output then solves its
loop at every step) vec N2 follows vec N1;
with the prediction focus vec K follows vec N1 (Ljung 1999, §4.3 innovation form).  The
output offset is a parameter: the residual is ŷ(k) + y_offset - y_raw(k), the feedback basis
sees deviations (the simulated ŷ, or the measured y_raw - y_offset with the prediction focus).

*Simulation focus* (output error): the residual is ε(k) = ŷ(k) - y(k) with ŷ the free run,
the feedback closed by the simulated output.  Its forward sensitivities S_x = ∂x/∂θ (n, p),
S_y = ∂ŷ/∂θ (l, p) obey (Ljung 1999, §10.3, the gradient of the output-error criterion)

    S_y(k)   = C S_x(k) + [∂C] x(k) + [∂N1] ξ(k),        ∂ε/∂θ = S_y + [∂y_offset],
    S_x(k+1) = A S_x(k) + M2 G(k) S_y(k) + [∂A] x(k) + [∂M] e(k),   S_x(0) = [0 … I],

G(k) = ∂ζ⊥/∂y at ŷ(k) (zero in a clipped channel), e = [ξ; ζ⊥(ŷ)].  With the feedthrough
N2 the output solves ŷ = C x + N1 ξ + N2 ζ⊥(ŷ) and, by the implicit function theorem,
S_y(k) = (I - N2 G(k))⁻¹ (C S_x(k) + [∂C] x(k) + [∂N1] ξ(k) + [∂N2] ζ⊥(ŷ(k))).

*Prediction focus* (one-step prediction error with innovation gain K): the predictor uses
the measured outputs in the feedback basis and in the correction,

    ŷ(k) = C x̂(k) + N1 ξ(k),   x̂(k+1) = A x̂(k) + M e(k) + K (y(k) - ŷ(k)),

so S_x(k+1) = (A - K C) S_x(k) - K ([∂C] x̂ + [∂N1] ξ + [∂y_offset]) + [∂A] x̂ + [∂M] e
+ [∂K] ε_y - M2 G_m(k) [∂y_offset], G_m = ∂ζ⊥/∂y at the measured deviation.

The kernels are numba-compiled when numba is installed; the uncompiled functions are their
NumPy twins (:func:`auvsid._numba.python_version`).  Nothing here imports from the rest of
:mod:`auvsid` except the optional-numba shim.
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit

__all__ = [
    "KIND_FOURIER",
    "KIND_HALFCOS",
    "KIND_POLY",
    "feedback_and_jacobian",
    "feedback_rows",
    "n_model_params",
    "prediction_residuals",
    "simulation_residuals",
]

#: feedback-basis kinds as kernel integers
KIND_FOURIER, KIND_HALFCOS, KIND_POLY = 0, 1, 2


def n_model_params(n, l, r1, r2, with_k=False, with_n2=False):
    """Length of [vec A, vec M, vec C, vec N1 (, vec N2) (, vec K), y_offset]:
    n² + n(r1 + r2) + l n + l r1 (+ l r2) (+ n l) + l.

    >>> n_model_params(2, 1, 1, 0)
    10
    >>> n_model_params(2, 1, 1, 2, with_n2=True)
    16
    """
    return (n * n + n * (r1 + r2) + l * n + l * r1 + (l * r2 if with_n2 else 0)
            + (n * l if with_k else 0) + l)


@njit(inline="always")
def feedback_and_jacobian(y, lo, hi, harmonics, kind, literal, T, z, G):
    """ζ⊥(y) into z (r2,) and ∂ζ⊥/∂y into G (r2, l); returns the number of clipped channels.

    Per channel j with range [lo, hi] and clip ỹ = min(max(y, lo), hi), q functions
    (Fourier: cos kθ, sin kθ with θ = π (ỹ - x_m)/x_d; half-cosine: cos(kπ (ỹ - lo)/(hi - lo));
    polynomial: s^p, p = 2..2 harmonics + 1 with s = (ỹ - x_m)/x_d), led by the constant 1
    when ``literal``; then the deflation ζ⊥ = ζ - T[0] - ỹᵀ T[1:] unless ``literal``
    (docs/theory/hammerstein.md).  The derivative is zero in a clipped channel.
    """
    l = y.shape[0]
    r2 = z.shape[0]
    q = r2 // l
    n_clip = 0
    for c in range(r2):
        for a in range(l):
            G[c, a] = 0.0
    for j in range(l):
        v = y[j]
        inside = 1.0
        if v < lo[j]:
            v = lo[j]
            inside = 0.0
            n_clip += 1
        elif v > hi[j]:
            v = hi[j]
            inside = 0.0
            n_clip += 1
        c0 = j * q
        if literal:
            z[c0] = 1.0
            G[c0, j] = 0.0
            c0 += 1
        xm = 0.5 * (hi[j] + lo[j])
        xd = 0.5 * (hi[j] - lo[j])
        if kind == 0:
            w = np.pi / xd
            base = w * (v - xm)
            for k in range(1, harmonics + 1):
                ck = np.cos(k * base)
                sk = np.sin(k * base)
                z[c0 + 2 * (k - 1)] = ck
                z[c0 + 2 * (k - 1) + 1] = sk
                G[c0 + 2 * (k - 1), j] = -k * w * sk * inside
                G[c0 + 2 * (k - 1) + 1, j] = k * w * ck * inside
        elif kind == 1:
            span = hi[j] - lo[j]
            base = np.pi * (v - lo[j]) / span
            for k in range(1, 2 * harmonics + 1):
                z[c0 + k - 1] = np.cos(k * base)
                G[c0 + k - 1, j] = -(k * np.pi / span) * np.sin(k * base) * inside
        else:
            s = (v - xm) / xd
            for p in range(2, 2 * harmonics + 2):
                z[c0 + p - 2] = s ** p
                G[c0 + p - 2, j] = p * s ** (p - 1) / xd * inside
    if not literal:
        for c in range(r2):
            acc = T[0, c]
            for a in range(l):
                yc = min(max(y[a], lo[a]), hi[a])
                acc += yc * T[1 + a, c]
                if lo[a] <= y[a] <= hi[a]:
                    G[c, a] -= T[1 + a, c]
            z[c] -= acc
    return n_clip


@njit
def feedback_rows(yd, lo, hi, harmonics, kind, literal, T):
    """ζ⊥ and ∂ζ⊥/∂y of every sample: Z (N, r2), G (N, r2, l) (:func:`feedback_and_jacobian`).

    ``yd`` (N, l) are output deviations y - y_offset; r2 = T.shape[1].
    """
    n_samp, l = yd.shape
    r2 = T.shape[1]
    Z = np.zeros((n_samp, r2))
    G = np.zeros((n_samp, r2, l))
    z = np.zeros(r2)
    g = np.zeros((r2, l))
    yk = np.zeros(l)
    if r2 == 0:
        return Z, G
    for k in range(n_samp):
        for j in range(l):
            yk[j] = yd[k, j]
        feedback_and_jacobian(yk, lo, hi, harmonics, kind, literal, T, z, g)
        for c in range(r2):
            Z[k, c] = z[c]
            for a in range(l):
                G[k, c, a] = g[c, a]
    return Z, G


@njit
def _feedback_at(y, lo, hi, harmonics, kind, literal, T, z, G):
    """:func:`feedback_and_jacobian` as a called (not inlined) kernel: one compiled body
    for the several calls of a step."""
    return feedback_and_jacobian(y, lo, hi, harmonics, kind, literal, T, z, G)


@njit
def _lu_small(a, piv):
    """LU factorisation with partial pivoting of the small square ``a`` (in place).

    Plain loops (no BLAS/LAPACK call), so the result does not depend on the linear-algebra
    library.  Returns False when a pivot is zero or not finite.
    """
    m = a.shape[0]
    for c in range(m):
        best, arg = -1.0, c
        for i in range(c, m):
            v = abs(a[i, c])
            if v > best:
                best, arg = v, i
        if not best > 0.0 or not np.isfinite(best):
            return False
        piv[c] = arg
        if arg != c:
            for j in range(m):
                t = a[c, j]
                a[c, j] = a[arg, j]
                a[arg, j] = t
        for i in range(c + 1, m):
            f = a[i, c] / a[c, c]
            a[i, c] = f
            for j in range(c + 1, m):
                a[i, j] -= f * a[c, j]
    return True


@njit
def _lu_solve_small(a, piv, b):
    """Solve with the factors of :func:`_lu_small` for the columns of ``b`` (m, q), in place."""
    m = a.shape[0]
    q = b.shape[1]
    for c in range(m):
        if piv[c] != c:
            for j in range(q):
                t = b[c, j]
                b[c, j] = b[piv[c], j]
                b[piv[c], j] = t
    for i in range(m):
        for k in range(i):
            f = a[i, k]
            for j in range(q):
                b[i, j] -= f * b[k, j]
    for i in range(m - 1, -1, -1):
        for k in range(i + 1, m):
            f = a[i, k]
            for j in range(q):
                b[i, j] -= f * b[k, j]
        for j in range(q):
            b[i, j] /= a[i, i]


@njit
def simulation_residuals(A, M, C, N1, N2, with_n2, x0, xi, y, lo, hi, harmonics, kind,
                         literal, T, limit, want_jac, J):
    """Free-run residuals ŷ - y and (optionally) their Jacobian for one experiment.

    Parameters
    ----------
    A (n, n), M (n, r1 + r2), C (l, n), N1 (l, r1), x0 (n,)
        The model in deviation coordinates (M = [M1 M2]) and the initial state.
    N2 : ndarray, shape (l, r2)
        Feedthrough of the feedback basis.  Nonzero, the output solves the loop
        ŷ = C x + N1 ξ + N2 ζ⊥(ŷ) at every step (Newton's method from the linear part;
        the sampled continuous-time feedback: docs/theory/pem.md), and
        S_y = (I - N2 G)⁻¹ (C S_x + [∂C] x + [∂N1] ξ + [∂N2] ζ⊥) (implicit function).
    with_n2 : bool
        N2 is a parameter: vec N2 follows vec N1 in θ.  False: N2 is fixed (and its
        columns are absent from J).
    xi : ndarray, shape (N, r1)
        Lifted inputs ξ(k) (u - u_offset for a linear model).
    y : ndarray, shape (N, l)
        Measured outputs, deviation coordinates.
    lo, hi, harmonics, kind, literal, T
        The feedback basis (:func:`feedback_and_jacobian`); r2 = M.shape[1] - r1 = 0: none.
    limit : ndarray, shape (l,)
        Divergence guard: a free run with |ŷ_j| > limit_j stops (returns its step).
    want_jac : bool
    J : ndarray, shape (N, l, p)
        Filled with ∂ε/∂θ for θ = [vec A, vec M, vec C, vec N1 (, vec N2), y_offset, x0]
        when ``want_jac`` (the residual is ŷ + y_offset - y_raw; ``y`` is y_raw - y_offset).

    Returns
    -------
    E : ndarray, shape (N, l)
        Residuals ŷ - y.
    stop : int
        First diverged step (or step whose output loop has no solution), or -1.
    """
    n = A.shape[0]
    l = C.shape[0]
    r1 = N1.shape[1]
    re = M.shape[1]
    r2 = re - r1
    n_samp = xi.shape[0]
    oA = 0
    oM = oA + n * n
    oC = oM + n * re
    oN = oC + l * n
    oN2 = oN + l * r1
    oO = oN2 + (l * r2 if with_n2 else 0)
    oX = oO + l
    p = oX + n
    has_n2 = False
    for i in range(l):
        for c in range(r2):
            if N2[i, c] != 0.0:
                has_n2 = True
    has_n2 = has_n2 or with_n2
    Jm = np.zeros((l, l))
    piv = np.zeros(l, dtype=np.int64)
    dy = np.zeros((l, 1))
    yl = np.zeros(l)
    E = np.zeros((n_samp, l))
    x = x0.copy()
    xn = np.zeros(n)
    yh = np.zeros(l)
    z = np.zeros(r2)
    G = np.zeros((r2, l))
    e = np.zeros(re)
    Sx = np.zeros((n, p))
    Sxn = np.zeros((n, p))
    Sy = np.zeros((l, p))
    GSy = np.zeros((r2, p))
    M2 = M[:, r1:]
    if want_jac:
        for i in range(n):
            Sx[i, oX + i] = 1.0  # ∂x(0)/∂x0 = I
    stop = -1
    for k in range(n_samp):
        for i in range(l):  # ŷ = C x + N1 ξ
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(r1):
                acc += N1[i, j] * xi[k, j]
            yh[i] = acc
            yl[i] = acc
        bad = False
        if has_n2 and r2 > 0:
            # ŷ = C x + N1 ξ + N2 ζ⊥(ŷ): Newton from the linear part
            conv = False
            for _ in range(50):
                ok = True
                for i in range(l):
                    if not np.isfinite(yh[i]) or abs(yh[i]) > limit[i]:
                        ok = False
                if not ok:
                    break
                _feedback_at(yh, lo, hi, harmonics, kind, literal, T, z, G)
                big = 0.0
                for i in range(l):
                    acc = yh[i] - yl[i]
                    for c in range(r2):
                        acc -= N2[i, c] * z[c]
                    dy[i, 0] = acc
                    big = max(big, abs(yh[i]))
                    for a in range(l):
                        acc = 1.0 if a == i else 0.0
                        for c in range(r2):
                            acc -= N2[i, c] * G[c, a]
                        Jm[i, a] = acc
                if not _lu_small(Jm, piv):
                    break
                _lu_solve_small(Jm, piv, dy)
                step = 0.0
                for i in range(l):
                    yh[i] -= dy[i, 0]
                    step = max(step, abs(dy[i, 0]))
                if not np.isfinite(step):
                    break
                if step <= 1e-14 * (1.0 + big):
                    conv = True
                    break
            if not conv:
                bad = True
        for i in range(l):
            if not np.isfinite(yh[i]) or abs(yh[i]) > limit[i]:
                bad = True
        if bad:
            stop = k
            break
        for i in range(l):
            E[k, i] = yh[i] - y[k, i]
        for j in range(r1):
            e[j] = xi[k, j]
        if r2 > 0:
            _feedback_at(yh, lo, hi, harmonics, kind, literal, T, z, G)
            for j in range(r2):
                e[r1 + j] = z[j]
        if want_jac:
            # S_y = (I - N2 G)⁻¹ (C S_x + [∂C] x + [∂N1] ξ + [∂N2] ζ⊥)
            for i in range(l):
                for c in range(p):
                    acc = 0.0
                    for j in range(n):
                        acc += C[i, j] * Sx[j, c]
                    Sy[i, c] = acc
                for j in range(n):
                    Sy[i, oC + i * n + j] += x[j]
                for j in range(r1):
                    Sy[i, oN + i * r1 + j] += xi[k, j]
                if with_n2:
                    for j in range(r2):
                        Sy[i, oN2 + i * r2 + j] += z[j]
            if has_n2 and r2 > 0:
                for i in range(l):
                    for a in range(l):
                        acc = 1.0 if a == i else 0.0
                        for c in range(r2):
                            acc -= N2[i, c] * G[c, a]
                        Jm[i, a] = acc
                if not _lu_small(Jm, piv):
                    stop = k
                    break
                _lu_solve_small(Jm, piv, Sy)
            for i in range(l):
                for c in range(p):
                    J[k, i, c] = Sy[i, c]
                # ∂ε/∂y_offset = I; the simulated feedback ζ⊥(ŷ - y_offset) does not
                # depend on it, so neither does the state (S_x's offset columns stay 0)
                J[k, i, oO + i] += 1.0
            # S_x(k+1) = A S_x + M2 G S_y + [∂A] x + [∂M] e
            if r2 > 0:
                for a in range(r2):
                    for c in range(p):
                        acc = 0.0
                        for i in range(l):
                            acc += G[a, i] * Sy[i, c]
                        GSy[a, c] = acc
            for i in range(n):
                for c in range(p):
                    acc = 0.0
                    for j in range(n):
                        acc += A[i, j] * Sx[j, c]
                    for a in range(r2):
                        acc += M2[i, a] * GSy[a, c]
                    Sxn[i, c] = acc
                for j in range(n):
                    Sxn[i, oA + i * n + j] += x[j]
                for j in range(re):
                    Sxn[i, oM + i * re + j] += e[j]
            for i in range(n):
                for c in range(p):
                    Sx[i, c] = Sxn[i, c]
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += A[i, j] * x[j]
            for j in range(re):
                acc += M[i, j] * e[j]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return E, stop


@njit
def prediction_residuals(A, M, C, N1, K, x0, e_all, Gm, y, limit, want_jac, J):
    """One-step prediction residuals ŷ - y of the innovation form and their Jacobian.

    Parameters
    ----------
    A (n, n), M (n, r_e), C (l, n), N1 (l, r1), K (n, l), x0 (n,)
    e_all : ndarray, shape (N, r_e)
        Lifted inputs [ξ(u); ζ⊥(y - y_offset)] (the feedback from the measured data).
    Gm : ndarray, shape (N, r2, l)
        ∂ζ⊥/∂y at the measured deviations (:func:`feedback_rows`); r2 = r_e - r1.
    y : ndarray, shape (N, l)
        Measured outputs, deviation coordinates (y_raw - y_offset).
    limit : ndarray, shape (l,)
        Divergence guard on |ŷ|.
    want_jac : bool
    J : ndarray, shape (N, l, p)
        ∂ε/∂θ for θ = [vec A, vec M, vec C, vec N1, vec K, y_offset, x0].  The offset
        enters the residual (∂ŷ/∂y_offset = C S_x + I), the innovation (through K) and
        the measured feedback: ∂ζ⊥(y - y_offset)/∂y_offset = -Gm.

    Returns
    -------
    E : ndarray, shape (N, l);  stop : int (first diverged step or -1)
    """
    n = A.shape[0]
    l = C.shape[0]
    r1 = N1.shape[1]
    re = M.shape[1]
    n_samp = e_all.shape[0]
    oA = 0
    oM = oA + n * n
    oC = oM + n * re
    oN = oC + l * n
    oK = oN + l * r1
    oO = oK + n * l
    oX = oO + l
    p = oX + n
    r2 = re - r1
    E = np.zeros((n_samp, l))
    x = x0.copy()
    xn = np.zeros(n)
    yh = np.zeros(l)
    eps = np.zeros(l)
    Sx = np.zeros((n, p))
    Sxn = np.zeros((n, p))
    Sy = np.zeros((l, p))
    if want_jac:
        for i in range(n):
            Sx[i, oX + i] = 1.0
    stop = -1
    for k in range(n_samp):
        for i in range(l):
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(r1):
                acc += N1[i, j] * e_all[k, j]
            yh[i] = acc
        bad = False
        for i in range(l):
            if not np.isfinite(yh[i]) or abs(yh[i]) > limit[i]:
                bad = True
        if bad:
            stop = k
            break
        for i in range(l):
            E[k, i] = yh[i] - y[k, i]
            eps[i] = y[k, i] - yh[i]  # innovation
        if want_jac:
            for i in range(l):
                for c in range(p):
                    acc = 0.0
                    for j in range(n):
                        acc += C[i, j] * Sx[j, c]
                    Sy[i, c] = acc
                for j in range(n):
                    Sy[i, oC + i * n + j] += x[j]
                for j in range(r1):
                    Sy[i, oN + i * r1 + j] += e_all[k, j]
                Sy[i, oO + i] += 1.0  # ŷ_raw = C x̂ + N1 ξ + y_offset
                for c in range(p):
                    J[k, i, c] = Sy[i, c]
            # S_x(k+1) = A S_x - K S_y + [∂A] x + [∂M] e + [∂K] ε - M2 Gm [∂y_offset]
            for i in range(n):
                for c in range(p):
                    acc = 0.0
                    for j in range(n):
                        acc += A[i, j] * Sx[j, c]
                    for a in range(l):
                        acc -= K[i, a] * Sy[a, c]
                    Sxn[i, c] = acc
                for j in range(n):
                    Sxn[i, oA + i * n + j] += x[j]
                for j in range(re):
                    Sxn[i, oM + i * re + j] += e_all[k, j]
                for a in range(l):
                    Sxn[i, oK + i * l + a] += eps[a]
                    acc = 0.0
                    for c in range(r2):
                        acc += M[i, r1 + c] * Gm[k, c, a]
                    Sxn[i, oO + a] -= acc
            for i in range(n):
                for c in range(p):
                    Sx[i, c] = Sxn[i, c]
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += A[i, j] * x[j]
            for j in range(re):
                acc += M[i, j] * e_all[k, j]
            for a in range(l):
                acc += K[i, a] * eps[a]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return E, stop
