"""Kernels of the polynomial nonlinear state-space model (Paduart et al. 2010).

The model, in deviations from the operating point,

    x(k+1) = A x(k) + B u(k) + E zeta(x(k))
    y(k)   = C x(k) + D u(k) + F zeta(x(k)) + d

with zeta the monomials of the scaled state z = x / s of the degrees the exponent matrix
``P`` (n_zeta, n) lists (J. Paduart, L. Lauwers, J. Swevers, K. Smolders, J. Schoukens and
R. Pintelon, "Identification of nonlinear systems using polynomial nonlinear state space
models", Automatica 46(4):647-656, 2010, eqs. 4-5; docs/theory/pem.md).

The forward sensitivities of the free run are (Paduart et al. 2010, sec. 5.2)

    S(k+1) = (A + E dzeta/dx) S(k) + df/dtheta,   dy/dtheta = (C + F dzeta/dx) S(k) + dg/dtheta,

with S(0) = dx0/dtheta.  theta = [vec_r A, vec_r B, vec_r C, vec_r D, vec_r E, vec_r F, d, x0]
(row-major blocks).
"""

from __future__ import annotations

import itertools

import numpy as np

from auvsid._numba import njit

__all__ = ["monomial_exponents", "pnlss_free_run", "pnlss_sensitivity", "zeta_and_jacobian"]


def monomial_exponents(n: int, degrees=(2, 3)) -> np.ndarray:
    """Exponents (n_zeta, n) of every monomial of the given total degrees in n variables.

    >>> monomial_exponents(2, (2,)).tolist()
    [[2, 0], [1, 1], [0, 2]]
    """
    rows = []
    for d in degrees:
        for c in itertools.combinations_with_replacement(range(n), int(d)):
            e = [0] * n
            for i in c:
                e[i] += 1
            rows.append(e)
    return np.array(rows, dtype=np.int64).reshape(len(rows), n)


@njit
def zeta_and_jacobian(x, P, sc, zeta, dzeta):
    """zeta(x) (n_zeta,) and dzeta/dx (n_zeta, n) into the given arrays (eq. 5)."""
    nz, n = P.shape
    for j in range(nz):
        v = 1.0
        for i in range(n):
            p = P[j, i]
            if p > 0:
                v *= (x[i] / sc[i]) ** p
        zeta[j] = v
        for i in range(n):
            p = P[j, i]
            if p == 0:
                dzeta[j, i] = 0.0
                continue
            g = p * (x[i] / sc[i]) ** (p - 1) / sc[i]
            for q in range(n):
                if q != i and P[j, q] > 0:
                    g *= (x[q] / sc[q]) ** P[j, q]
            dzeta[j, i] = g


@njit
def pnlss_free_run(A, B, C, D, E, F, d, P, sc, u, x0, limit):
    """Free run from x0 on the input deviations u (N, m).

    Returns ``(Y (N, l), X (N, n), stop)``: stop is the first sample whose state or output
    is not finite or whose |state / scale| exceeds ``limit`` (-1: none); rows from there
    on are NaN.
    """
    N = u.shape[0]
    n = A.shape[0]
    l = C.shape[0]
    nz = P.shape[0]
    Y = np.full((N, l), np.nan)
    X = np.full((N, n), np.nan)
    x = x0.copy()
    zeta = np.zeros(nz)
    dz = np.zeros((nz, n))
    stop = -1
    for k in range(N):
        ok = True
        for i in range(n):
            if not np.isfinite(x[i]) or abs(x[i] / sc[i]) > limit:
                ok = False
        if not ok:
            stop = k
            break
        zeta_and_jacobian(x, P, sc, zeta, dz)
        for i in range(n):
            X[k, i] = x[i]
        for i in range(l):
            Y[k, i] = C[i] @ x + D[i] @ u[k] + F[i] @ zeta + d[i]
        x = A @ x + B @ u[k] + E @ zeta
    return Y, X, stop


@njit
def pnlss_sensitivity(A, B, C, D, E, F, d, P, sc, u, x0, limit):
    """Free run and its Jacobian by forward sensitivities.

    Returns ``(Y (N, l), J (N * l, p), stop)`` with J sample-major (row k l + i is
    dy_i(k)/dtheta) and p = n^2 + n m + l n + l m + n nz + l nz + l + n.
    """
    N = u.shape[0]
    n = A.shape[0]
    m = B.shape[1]
    l = C.shape[0]
    nz = P.shape[0]
    oA = 0
    oB = oA + n * n
    oC = oB + n * m
    oD = oC + l * n
    oE = oD + l * m
    oF = oE + n * nz
    od = oF + l * nz
    ox = od + l
    p = ox + n
    Y = np.full((N, l), np.nan)
    J = np.zeros((N * l, p))
    S = np.zeros((n, p))
    for i in range(n):
        S[i, ox + i] = 1.0
    x = x0.copy()
    zeta = np.zeros(nz)
    dz = np.zeros((nz, n))
    stop = -1
    for k in range(N):
        ok = True
        for i in range(n):
            if not np.isfinite(x[i]) or abs(x[i] / sc[i]) > limit:
                ok = False
        if not ok:
            stop = k
            break
        zeta_and_jacobian(x, P, sc, zeta, dz)
        uk = u[k]
        Cz = C + F @ dz
        Az = A + E @ dz
        JS = Cz @ S
        for i in range(l):
            r = k * l + i
            Y[k, i] = C[i] @ x + D[i] @ uk + F[i] @ zeta + d[i]
            for c in range(p):
                J[r, c] = JS[i, c]
            for j in range(n):
                J[r, oC + i * n + j] += x[j]
            for j in range(m):
                J[r, oD + i * m + j] += uk[j]
            for j in range(nz):
                J[r, oF + i * nz + j] += zeta[j]
            J[r, od + i] += 1.0
        Sn = Az @ S
        for i in range(n):
            for j in range(n):
                Sn[i, oA + i * n + j] += x[j]
            for j in range(m):
                Sn[i, oB + i * m + j] += uk[j]
            for j in range(nz):
                Sn[i, oE + i * nz + j] += zeta[j]
        S = Sn
        x = A @ x + B @ uk + E @ zeta
    return Y, J, stop
