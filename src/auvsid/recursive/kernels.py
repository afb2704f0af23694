"""Per-sample kernels of the recursive layer, numba-compiled with a NumPy twin.

Every function here is pure arithmetic on ndarrays that it updates **in place** (the state of a
recursive estimator is a handful of arrays); nothing allocates more than O(dimension) memory.
Each is compiled by :func:`auvsid._numba.njit` when numba is installed; the uncompiled Python
function (:func:`auvsid._numba.python_version`) is the NumPy reference and the fallback, and
the tests assert that both agree.  The forms and why each is numerically sound are set out in
``docs/theory/recursive.md``.

- :func:`rls_step` -- the one RLS of the package: square-root (inverse QR) exponentially
  weighted multi-output RLS (Sayed 2003), used by RPBSID, the PO observation vector of PM-EIV,
  :class:`auvsid.auv.LiftedRLS` and :class:`auvsid.auv.FinEffectivenessRLS`;
- :func:`iv_rls_step` -- instrumental-variable RLS (covariance form: its P is not symmetric);
- :func:`oriv_step` -- the rank-2 overdetermined (extended) IV recursion (Friedlander 1984;
  Soderstrom & Stoica 1989) for the IV regression H_IV of the PM-EIV observation vector, with
  periodic exact refactorisation by the estimator;
- :func:`rank1_update` / :func:`propagator_solve` -- the exponentially weighted IV products
  of the extended-IV propagator criterion (Mercere, Lecoeuche & Lovera 2004) and its exact
  QR solution every sample;
- :func:`basic_iv_step` -- the exactly determined IV law (seed eq. 34 with forgetting);
- :func:`givens_append` -- the Lovera, Gustafsson & Verhaegen (2000) Givens update of the
  triangular data factor, which returns the projected observation vector and instrument;
- :func:`past_step` / :func:`eivpast_step` -- PAST (Yang 1995) and its extended-IV form
  (Gustafsson 1998), with :func:`reorthonormalize` for the periodic re-orthonormalisation;
- :func:`ac_from_basis` -- (A, C) by shift invariance through a QR least-squares solve, the
  per-sample twin of :func:`auvsid.kernels.ac_from_gamma` (``"ls"``).
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit

# the basis and its deflation are the package's one kernel of each (scalar loops, so one
# row and a block of rows give bit-identical values: update_block equals a loop of update)
from auvsid.kernels.basis import deflate_rows  # noqa: F401
from auvsid.kernels.basis import trig_rows as trig_features  # noqa: F401

__all__ = [
    "ac_from_basis",
    "basic_iv_step",
    "eivpast_step",
    "givens_append",
    "iv_rls_step",
    "oriv_step",
    "past_step",
    "propagator_solve",
    "rank1_update",
    "reorthonormalize",
    "rls_step",
    "sqrt_factor",
    "welford_weights",
]


def welford_weights(w: float, lam: float):
    """Weight bookkeeping of exponentially weighted centring.

    With w(t) = lam w(t-1) + 1 and the a-priori deviation d = x(t) - m(t-1), the weighted
    centred scatter obeys C(t) = lam C(t-1) + c d d^T with c = lam w(t-1) / w(t), and the
    weighted mean m(t) = m(t-1) + d / w(t) (derived here, exact; it is the streaming form of
    the centred Hankel rows of the batch estimators, ``identify._base.compress_centred``).

    Returns
    -------
    w_new : float
    sqrt_c : float
        Factor for the deviation vectors fed to the rank-one kernels.
    inv_w : float
        1 / w_new, the gain of the mean update.

    >>> welford_weights(0.0, 1.0)
    (1.0, 0.0, 1.0)
    """
    w_new = lam * w + 1.0
    return w_new, float(np.sqrt(lam * w / w_new)), 1.0 / w_new


@njit
def oriv_step(Theta, Minv, F, G, x, y, xi, lam):  # pragma: no cover - compiled; twin tested
    """One step of the extended-IV recursion Theta = G F^T (F F^T)^{-1}.

    Friedlander (1984), *The overdetermined recursive instrumental variable method*, IEEE TAC
    29(4); Soderstrom & Stoica (1989), *System Identification*, §9.3.

    F(t) = lam F + x xi^T and G(t) = lam G + y xi^T; Theta and Minv = (F F^T)^{-1} follow by the
    rank-2 Woodbury update (Friedlander / Soderstrom-Stoica overdetermined IV):

        a = F xi, g = G xi, s = xi^T xi
        Psi = [lam a, x], Phi = [lam g, y], Lambda = [[-s, 1], [1, 0]]
        W = lam^2 Lambda + Psi^T Minv Psi,    Kg = Minv Psi W^{-1}
        Theta += (Phi - Theta Psi) Kg^T,      Minv = (Minv - Kg Psi^T Minv) / lam^2

    Parameters (all updated in place except x, y, xi, lam)
    ----------
    Theta : ndarray, shape (ny, nx)
    Minv : ndarray, shape (nx, nx), symmetric; re-symmetrised every step
    F : ndarray, shape (nx, nxi)
    G : ndarray, shape (ny, nxi)
    x : ndarray, shape (nx,)  -- regressor (e_f for H_IV; z_1 for the propagator)
    y : ndarray, shape (ny,)  -- target (y_f; z_2)
    xi : ndarray, shape (nxi,) -- instrument (the past data phi)
    lam : float -- forgetting factor 0 < lam <= 1

    Returns
    -------
    float
        The determinant of the 2 x 2 matrix W (0 means the step was degenerate and skipped
        for Theta and Minv; F and G are always updated).
    """
    nx = x.shape[0]
    ny = y.shape[0]
    a = F @ xi
    g = G @ xi
    s = xi @ xi
    Psi = np.empty((nx, 2))
    Psi[:, 0] = lam * a
    Psi[:, 1] = x
    Phi = np.empty((ny, 2))
    Phi[:, 0] = lam * g
    Phi[:, 1] = y
    MP = Minv @ Psi  # Minv Psi, (nx, 2)
    W = Psi.T @ MP  # Psi^T Minv Psi
    l2 = lam * lam
    W[0, 0] -= l2 * s  # + lam^2 Lambda
    W[0, 1] += l2
    W[1, 0] += l2
    det = W[0, 0] * W[1, 1] - W[0, 1] * W[1, 0]
    if det != 0.0 and np.isfinite(det):
        Wi = np.empty((2, 2))
        Wi[0, 0] = W[1, 1] / det
        Wi[1, 1] = W[0, 0] / det
        Wi[0, 1] = -W[0, 1] / det
        Wi[1, 0] = -W[1, 0] / det
        Kg = MP @ Wi  # (nx, 2)
        Theta += (Phi - Theta @ Psi) @ Kg.T  # propagator / H_IV update
        # Minv = (Minv - Kg Psi^T Minv) / lam^2 = (Minv - Kg MP^T) / lam^2, re-symmetrised
        # (Lambda is indefinite); one fused pass over the upper triangle
        for i in range(nx):
            k0 = Kg[i, 0]
            k1 = Kg[i, 1]
            m0 = MP[i, 0]
            m1 = MP[i, 1]
            for j in range(i, nx):
                v = 0.5 * ((Minv[i, j] - k0 * MP[j, 0] - k1 * MP[j, 1])
                           + (Minv[j, i] - Kg[j, 0] * m0 - Kg[j, 1] * m1)) / l2
                Minv[i, j] = v
                Minv[j, i] = v
    nxi = xi.shape[0]
    for i in range(nx):  # F = lam F + x xi^T
        xv = x[i]
        for j in range(nxi):
            F[i, j] = lam * F[i, j] + xv * xi[j]
    for i in range(ny):  # G = lam G + y xi^T
        yv = y[i]
        for j in range(nxi):
            G[i, j] = lam * G[i, j] + yv * xi[j]
    return det


@njit
def basic_iv_step(Theta, Rinv, x, y, gamma, lam):  # pragma: no cover - compiled; twin tested
    """Exactly determined IV (seed eq. 34 with the forgetting factor restored).

    Rinv = [sum lam^{t-k} x gamma^T]^{-1} (n x n), Theta = [sum y gamma^T] Rinv:

        k = gamma^T Rinv / (lam + gamma^T Rinv x)
        Theta += (y - Theta x) k,      Rinv = (Rinv - Rinv x k) / lam

    Theta (ny, n), Rinv (n, n) are updated in place; x (n,), y (ny,), gamma (n,).
    Returns the denominator lam + gamma^T Rinv x.
    """
    gR = gamma @ Rinv
    den = lam + gR @ x
    if den != 0.0 and np.isfinite(den):
        k = gR / den
        Theta += np.outer(y - Theta @ x, k)
        Rinv -= np.outer(Rinv @ x, k)
        Rinv /= lam
    return den


@njit
def rls_step(Theta, S, x, y, lam):  # pragma: no cover - compiled; twin tested
    """Square-root (inverse QR) exponentially weighted RLS for y = Theta x, in place.

    The inverse correlation P = (sum lam^{t-k} x x^T + R0)^{-1} is carried only through its
    lower-triangular Cholesky factor S (P = S S^T), never formed.  One orthogonal
    transformation of the pre-array (Sayed 2003, "inverse QR algorithm"; Alexander & Ghirnikar
    1993; Haykin, *Adaptive Filter Theory*, ch. 15)::

        [ 1   x^T S / sqrt(lam) ]  Theta_G  =  [ gamma^{-1/2}        0     ]
        [ 0   S / sqrt(lam)     ]              [ k gamma^{-1/2}   S(t)    ]

    with Theta_G a product of n Givens rotations (columns n-1 .. 0, so S(t) stays lower
    triangular with a positive diagonal), gamma^{-1} = 1 + x^T P x / lam and the gain
    k = P x / (lam + x^T P x).  Then e = y - Theta x (a priori) and Theta += e k^T.

    Why this form: P(t) = S S^T is symmetric and positive semidefinite by construction for
    every rounding (the covariance form P = (P - k x^T P)/lam loses both over long runs at
    lam = 1 or with poor excitation), and every rotation has |c|, |s| <= 1, so the recursion
    is backward stable (Sayed 2003, ch. 13; Verhaegen 1989 for the error propagation of the
    covariance form).  Cost about 3 n^2 + 2 n ny flops (covariance form: 3 n^2 + 2 n ny).
    At lam = 1 it is the batch LS solution with the initial ridge R0 (Sherman-Morrison).

    Parameters
    ----------
    Theta : ndarray, shape (ny, nx)
        Coefficients, updated in place (any memory layout; a transposed view works).
    S : ndarray, shape (nx, nx)
        Lower-triangular factor of P, updated in place.
    x : ndarray, shape (nx,)
        Regressor.
    y : ndarray, shape (ny,)
        Target.
    lam : float
        Forgetting factor in (0, 1].

    Returns
    -------
    ndarray, shape (ny,)
        The a-priori error e = y - Theta(t-1) x.
    """
    n = x.shape[0]
    ny = y.shape[0]
    e = y - Theta @ x
    isl = 1.0 / np.sqrt(lam)
    a = np.empty(n)
    for j in range(n):  # a = S^T x / sqrt(lam); S lower triangular
        acc = 0.0
        for i in range(j, n):
            acc += S[i, j] * x[i]
        a[j] = acc * isl
    for i in range(n):
        for j in range(i + 1):
            S[i, j] *= isl
    g = np.zeros(n)
    r0 = 1.0
    for j in range(n - 1, -1, -1):  # rotate column j of the pre-array into column 0
        aj = a[j]
        if aj == 0.0:
            continue
        r = np.hypot(r0, aj)
        c = r0 / r
        s = aj / r
        r0 = r
        for i in range(j, n):
            gi = g[i]
            sij = S[i, j]
            g[i] = c * gi + s * sij
            S[i, j] = c * sij - s * gi
    for i in range(n):
        ki = g[i] / r0  # k = (k gamma^{-1/2}) / gamma^{-1/2}
        for q in range(ny):
            Theta[q, i] += e[q] * ki
    return e


@njit
def iv_rls_step(Theta, P, x, z, y, lam):  # pragma: no cover - compiled; twin tested
    """Instrumental-variable RLS for y = Theta x with instrument z, in place (covariance form).

        e = y - Theta x (a priori),   k = P z / (lam + x^T P z)
        Theta += e k^T,               P = (P - k x^T P) / lam

    P = (sum lam^{t-k} z x^T + R0)^{-1} is not symmetric, so no Cholesky square-root form
    exists for it (Soderstrom & Stoica 1983, *Instrumental Variable Methods*, ch. 8; Ljung &
    Soderstrom 1983, ch. 3): the covariance form is kept and the instruments must stay
    correlated with the regressors (it is exact at lam = 1, the batch IV solution with R0).

    Theta (ny, nx) (any layout), P (nx, nx); x, z (nx,), y (ny,).  Returns e (ny,).
    """
    n = x.shape[0]
    ny = y.shape[0]
    Pz = P @ z
    den = lam + x @ Pz
    k = Pz / den
    e = y - Theta @ x
    for i in range(n):
        for q in range(ny):
            Theta[q, i] += e[q] * k[i]
    xP = x @ P
    for i in range(n):
        for j in range(n):
            P[i, j] = (P[i, j] - k[i] * xP[j]) / lam
    return e


def sqrt_factor(G: np.ndarray) -> np.ndarray:
    """Lower-triangular S with S S^T = G^{-1} for a symmetric positive definite G.

    The initial state of :func:`rls_step` from the (regularised) normal matrix of a warm-start
    window: G = L L^T (Cholesky), G^{-1} = L^{-T} L^{-1}; S = chol(G^{-1}) re-symmetrised.

    >>> S = sqrt_factor(np.array([[4.0, 0.0], [0.0, 1.0]]))
    >>> np.round(S @ S.T, 12).tolist()
    [[0.25, 0.0], [0.0, 1.0]]
    """
    G = 0.5 * (G + G.T)
    L = np.linalg.cholesky(G)
    Li = np.linalg.inv(L)
    P = Li.T @ Li
    return np.linalg.cholesky(0.5 * (P + P.T))


@njit
def rank1_update(F, x, xi, lam):  # pragma: no cover - compiled; twin tested
    """F = lam F + x xi^T in place (an exponentially weighted IV product)."""
    nx = x.shape[0]
    nxi = xi.shape[0]
    for i in range(nx):
        xv = x[i]
        for j in range(nxi):
            F[i, j] = lam * F[i, j] + xv * xi[j]


@njit
def propagator_solve(F, G):  # pragma: no cover - compiled; twin tested
    """Extended-IV propagator Prop^T = G F^T (F F^T)^{-1} by Householder QR of F^T.

    F^T = Q R (nxi x n, thin) gives F F^T = R^T R and G F^T = G Q R, hence
    Prop^T = (G Q) R^{-T}: the exact minimiser of ||G - Prop^T F||_F (Mercere, Lecoeuche &
    Lovera 2004, extended-IV propagator criterion) from the stored products, every sample.
    No inverse is propagated, so nothing drifts, and the conditioning is kappa(F), not
    kappa(F)^2 of the normal equations.  The n Householder reflections are applied to
    [F^T, G^T] (stored as the rows of [F; G]) in place of forming Q (Golub & Van Loan 2013,
    §5.2.2; n is the order, so the loops are short): cost about 2 nxi n lf flops.

    F (n, nxi), G (lf - n, nxi); returns Prop^T (lf - n, n).
    """
    n, nxi = F.shape
    m = G.shape[0]
    Xt = np.empty((n + m, nxi))  # rows of [F; G] = columns of [F^T, G^T] (contiguous loops)
    Xt[:n] = F
    Xt[n:] = G
    v = np.empty(nxi)
    for k in range(n):
        xk = Xt[k]
        nrm = 0.0
        for i in range(k, nxi):
            nrm += xk[i] * xk[i]
        nrm = np.sqrt(nrm)
        if nrm == 0.0:
            continue
        alpha = -nrm if xk[k] >= 0.0 else nrm
        v[k] = xk[k] - alpha
        vv = v[k] * v[k]
        for i in range(k + 1, nxi):
            v[i] = xk[i]
            vv += v[i] * v[i]
        xk[k] = alpha
        for i in range(k + 1, nxi):
            xk[i] = 0.0
        if vv == 0.0:
            continue
        f = 2.0 / vv
        for j in range(k + 1, n + m):
            xj = Xt[j]
            d = 0.0
            for i in range(k, nxi):
                d += v[i] * xj[i]
            d *= f
            for i in range(k, nxi):
                xj[i] -= d * v[i]
    # R[i, j] = Xt[j, i] (upper), (Q^T G^T)[i, c] = Xt[n + c, i]:  R Prop^T[c] = (Q^T G^T)[:, c]
    P = np.empty((m, n))
    for c in range(m):
        for i in range(n - 1, -1, -1):
            acc = Xt[n + c, i]
            for j in range(i + 1, n):
                acc -= Xt[j, i] * P[c, j]
            P[c, i] = acc / Xt[i, i]
    return P


@njit
def reorthonormalize(W, P):  # pragma: no cover - compiled; twin tested
    """Re-orthonormalise a PAST basis W = Q R in place: W <- Q, P <- R P R^T.

    The tracked subspace and the eigenvalues of A (a similarity) are unchanged; the
    criterion's inverse correlation of h = W^T z transforms as P' = R P R^T.  Cost
    2 lf n^2 + 2 n^3 flops (Yang 1995 notes PAST's W is only asymptotically orthonormal).
    """
    Q, R = np.linalg.qr(W)
    n = W.shape[1]
    for j in range(n):  # positive diagonal: the basis keeps its orientation
        if R[j, j] < 0.0:
            for i in range(Q.shape[0]):
                Q[i, j] = -Q[i, j]
            for i in range(n):
                R[j, i] = -R[j, i]
    W[:, :] = Q
    Pn = R @ P @ R.T
    P[:, :] = 0.5 * (Pn + Pn.T)


@njit
def givens_append(R, x, sqrt_lam, k):  # pragma: no cover - compiled; twin tested
    """Append the data row x to the sqrt(lam)-scaled factor by k Givens rotations.

    Lovera, Gustafsson & Verhaegen (2000), Automatica 36(11), the RQ update of recursive
    PO-MOESP.

    ``R`` (k, K) holds the first k rows of the upper-triangular factor of the weighted data
    rows [u_f, z_p, y_f] (Lovera et al. 2000: the L11 / L21 / L31 columns of L = R^T).  Row i of
    sqrt(lam) R is rotated with x to annihilate x[i], i = 0..k-1.  On return ``R`` holds the
    updated rows and ``x[k:]`` the rotated remainder [z2_bar; z3_bar]: the observation vector
    and instrument whose outer product updates (L32 L22^T)(t) = lam (L32 L22^T)(t-1)
    + z3_bar z2_bar^T.  ``x`` is overwritten.  With positive diagonals the remainder is
    alpha (data - H u_f) with alpha = (1 + u_f^T (lam R11^T R11)^{-1} u_f)^{-1/2} (its RLS form).
    """
    K = x.shape[0]
    for j in range(K):
        for i in range(k):
            R[i, j] *= sqrt_lam
    for i in range(k):
        a = R[i, i]
        b = x[i]
        if b == 0.0:
            continue
        r = np.hypot(a, b)
        c = a / r
        s = b / r
        for j in range(i, K):
            rij = R[i, j]
            xj = x[j]
            R[i, j] = c * rij + s * xj
            x[j] = -s * rij + c * xj
        x[i] = 0.0
    return x[k:]


@njit
def past_step(W, P, z, beta):  # pragma: no cover - compiled; twin tested
    """PAST (Yang 1995) for the dominant n-subspace of sum beta^{t-k} z z^T, in place.

        h = W^T z,  g = P h / (beta + h^T P h),  P = (P - g h^T P) / beta,  W += (z - W h) g^T

    W (lf, n), P (n, n); z (lf,).  Note beta is the forgetting of the squared criterion.
    """
    n = W.shape[1]
    h = W.T @ z
    Ph = P @ h
    g = Ph / (beta + h @ Ph)
    P -= np.outer(g, Ph)
    P /= beta
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v
    W += np.outer(z - W @ h, g)


@njit
def eivpast_step(W, P, Rzx, z, xi, lam):  # pragma: no cover - compiled; twin tested
    """Extended-IV PAST: PAST on the rank-2 update of C = Rzx Rzx^T (Gustafsson 1998).

    Rzx(t) = lam Rzx + z xi^T (lf x nxi) is the IV cross-correlation whose column space is
    col(Gamma) (PO-MOESP: Rzx = L32 L22^T).  Its Gram matrix changes by
    C(t) = lam^2 C + Psi M Psi^T with Psi = [lam g, z], g = Rzx(t-1) xi, M = [[0, 1], [1, s]],
    s = xi^T xi (the same rank-2 structure as :func:`oriv_step`).  PAST's projection approximation
    h = W^T Psi (Gustafsson 1998 names it EIV-PAST; this exact form is derived here):

        H = W^T Psi (n x 2),  Kp = P H (lam^2 M^{-1} + H^T P H)^{-1},  M^{-1} = [[-s, 1], [1, 0]]
        P = (P - Kp H^T P) / lam^2,   W += (Psi - W H) Kp^T

    W (lf, n), P (n, n), Rzx (lf, nxi) updated in place; z (lf,), xi (nxi,).
    """
    n = W.shape[1]
    lf = z.shape[0]
    g = Rzx @ xi
    s = xi @ xi
    Psi = np.empty((lf, 2))
    Psi[:, 0] = lam * g
    Psi[:, 1] = z
    H = W.T @ Psi  # (n, 2)
    PH = P @ H
    S = H.T @ PH
    l2 = lam * lam
    S[0, 0] -= l2 * s
    S[0, 1] += l2
    S[1, 0] += l2
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    if det != 0.0 and np.isfinite(det):
        Si = np.empty((2, 2))
        Si[0, 0] = S[1, 1] / det
        Si[1, 1] = S[0, 0] / det
        Si[0, 1] = -S[0, 1] / det
        Si[1, 0] = -S[1, 0] / det
        Kp = PH @ Si  # (n, 2)
        P -= Kp @ PH.T
        P /= l2
        for i in range(n):
            for j in range(i + 1, n):
                v = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = v
                P[j, i] = v
        W += (Psi - W @ H) @ Kp.T
    Rzx *= lam
    Rzx += np.outer(z, xi)
    return det


@njit
def ac_from_basis(gamma, l):  # pragma: no cover - compiled; twin tested
    """(A, C) from a basis of col(Gamma_f): C = gamma[:l], A = LS of gamma_up A = gamma_down.

    Shift invariance (Verhaegen & Verdult 2007, §9.2.4.3) solved by Householder QR of
    gamma_up (conditioning kappa(gamma_up), not its square as the normal equations would
    give); cost about 2 lf n^2 flops.  The per-sample twin of
    ``auvsid.kernels.ac_from_gamma(gamma, l, "ls")``.

    Returns A (n, n), C (l, n).
    """
    lf = gamma.shape[0]
    up = np.ascontiguousarray(gamma[: lf - l])
    down = np.ascontiguousarray(gamma[l:])
    Q, R = np.linalg.qr(up)
    A = np.linalg.solve(R, np.ascontiguousarray(Q.T) @ down)
    C = gamma[:l].copy()
    return A, C


@njit
def oe_step(theta, P, W, A, C, e, y, dmask, lam):  # pragma: no cover - compiled; twin tested
    """Recursive output-error (B, D, d0) given the current (A, C) (Lovera et al. 2000).

    Output-error regression of Verhaegen & Verdult (2007), §9.2.4.4, made recursive.

    y(k) = C W(k) vec(B) + (e_free(k)^T kron I_l) vec(D) + d0 + noise, with the filter bank
    W(k+1) = A W(k) + kron(e(k)^T, I_n) (column j n + i is the response to E_i e_j, as in
    :func:`auvsid.kernels.bd.oe_regressors`).  The l output rows are folded in by rank-one RLS
    steps (forgetting applied once per sample), then W advances with the current A.

    theta (n r + l r_free + l,), P (same, square), W (n, n r) are updated in place; dmask (r,)
    marks the inputs with a free feedthrough.  Cost ~ 3 l dim(theta)^2 flops: cheap at the
    linear size, ~2.5e6 at the Hammerstein AUV size.
    Returns False (and restarts W, leaving theta and P unchanged) when an unstable A has made
    the filter bank overflow.
    """
    n = A.shape[0]
    l = C.shape[0]
    r = e.shape[0]
    nr = n * r
    p = theta.shape[0]
    if not np.all(np.isfinite(W)) or np.max(np.abs(W)) > 1e100:
        W[:, :] = 0.0  # unstable A blew the filter bank up: restart it, skip this sample
        for j in range(r):
            for i in range(n):
                W[i, j * n + i] = e[j]
        return False
    CW = C @ W
    nd = 0
    for j in range(r):
        if dmask[j]:
            nd += 1
    phi = np.zeros(p)
    for a in range(l):
        phi[:] = 0.0
        phi[:nr] = CW[a]
        jj = 0
        for j in range(r):
            if dmask[j]:
                phi[nr + jj * l + a] = e[j]  # vec(D) column-major
                jj += 1
        phi[nr + nd * l + a] = 1.0  # constant output offset d0
        la = lam if a == 0 else 1.0
        Pphi = P @ phi
        den = la + phi @ Pphi
        err = y[a] - phi @ theta
        k = Pphi / den
        theta += k * err
        for i in range(p):
            ki = k[i]
            for j in range(p):
                P[i, j] = (P[i, j] - ki * Pphi[j]) / la
    for i in range(p):
        for j in range(i + 1, p):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v
    Wn = A @ W
    for j in range(r):
        for i in range(n):
            Wn[i, j * n + i] += e[j]
    W[:, :] = Wn
    return True
