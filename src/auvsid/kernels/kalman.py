"""Kernels of the innovation form: Kalman gain, Kalman filter, Rauch-Tung-Striebel smoother.

The state-space model is x(k+1) = A x(k) + b(k) + w(k), z(k) = C x(k) + v(k), with known
drives b(k) (the model's M e(k)) and z(k) (the measured output minus its feedthrough N e(k)),
E[w wᵀ] = Q, E[v vᵀ] = R, E[w vᵀ] = S (docs/theory/kalman.md).

- :func:`decorrelate` removes S (the measurement noise's share of w is moved into the drive,
  Anderson & Moore 1979, §5.5), so the filter and the smoother below are the textbook ones;
- :func:`dare_gain` is the steady-state predictor gain of the discrete algebraic Riccati
  equation (Kalman 1960);
- :func:`kalman_filter_run` (numba, with the same code as the NumPy reference) runs the
  time-varying filter in Joseph form, :func:`rts_smoother_run` the Rauch, Tung & Striebel
  (1965) backward pass;
- :func:`varx_innovations` and :func:`innovation_gain_lstsq` are the two linear least-squares
  steps of the Kalman-gain estimate from data (high-order VARX innovations, then the gain
  that drives the model's states with them).

Nothing here imports from the rest of :mod:`auvsid` except the optional-numba shim and the
linear free run of :mod:`auvsid.kernels.freerun`.
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit
from auvsid.kernels.freerun import linear_states

#: regression rows kept in memory between the passes of :func:`_lstsq_rows` (elements)
CACHE_ELEMENTS = 8_000_000

__all__ = [
    "dare_gain",
    "decorrelate",
    "innovation_gain_lstsq",
    "kalman_filter_run",
    "rts_smoother_run",
    "spd_solve",
    "varx_innovations",
]


def decorrelate(A, C, Q, R, S):
    """Remove the cross-covariance S: (Ā, Q̃, L) with Ā = A - L C, Q̃ = Q - L Sᵀ, L = S R⁻¹.

    x(k+1) = A x + b + w with w = L v + w̃ (w̃ uncorrelated with v) and v = z - C x gives
    x(k+1) = Ā x + b + L z + w̃, Cov w̃ = Q̃ (Anderson & Moore 1979, §5.5).

    Examples
    --------
    >>> import numpy as np
    >>> Ab, Qt, L = decorrelate(np.eye(1), np.eye(1), np.eye(1), 2 * np.eye(1), np.eye(1))
    >>> Ab.item(), Qt.item(), L.item()
    (0.5, 0.5, 0.5)
    """
    L = np.linalg.solve(R, S.T).T  # S R⁻¹ (R symmetric)
    Qt = Q - L @ S.T
    return A - L @ C, 0.5 * (Qt + Qt.T), L


def dare_gain(A, C, Q, R, S=None):
    """Steady-state predictor gain K = (A P Cᵀ + S)(C P Cᵀ + R)⁻¹ and P of the DARE.

    P = A P Aᵀ + Q - (A P Cᵀ + S)(C P Cᵀ + R)⁻¹(A P Cᵀ + S)ᵀ, the stabilising solution
    (``scipy.linalg.solve_discrete_are`` on the dual pair (Aᵀ, Cᵀ); Kalman 1960). The
    filter gain is P Cᵀ (C P Cᵀ + R)⁻¹.

    Returns
    -------
    K : ndarray, shape (n, l);  P : ndarray, shape (n, n)

    Examples
    --------
    >>> import numpy as np
    >>> K, P = dare_gain(np.array([[0.5]]), np.eye(1), np.eye(1), np.eye(1))
    >>> round(K.item(), 6), round(P.item(), 6)
    (0.265564, 1.132782)
    """
    from scipy.linalg import solve_discrete_are

    n, l = A.shape[0], C.shape[0]
    S = np.zeros((n, l)) if S is None else S
    P = solve_discrete_are(A.T, C.T, Q, R, s=S)
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(C @ P @ C.T + R, (A @ P @ C.T + S).T).T
    return K, P


@njit
def spd_solve(S, B):
    """X = S⁻¹ B for a symmetric positive definite S (l, l), B (l, k), by Cholesky.

    Written out (numba compiles it in a fraction of the time of ``np.linalg.solve``).

    >>> import numpy as np
    >>> spd_solve(np.array([[4.0, 2.0], [2.0, 3.0]]), np.array([[2.0], [1.0]])).ravel().tolist()
    [0.5, 0.0]
    """
    n = S.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            raise np.linalg.LinAlgError("matrix is not positive definite")
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    X = B.copy()
    for c in range(X.shape[1]):
        for i in range(n):  # L w = b
            v = X[i, c]
            for k in range(i):
                v -= L[i, k] * X[k, c]
            X[i, c] = v / L[i, i]
        for i in range(n - 1, -1, -1):  # Lᵀ x = w
            v = X[i, c]
            for k in range(i + 1, n):
                v -= L[k, i] * X[k, c]
            X[i, c] = v / L[i, i]
    return X


@njit
def _mm(A, B):
    """A @ B, written out (small matrices; numba compiles loops quickly)."""
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for q in range(k):
            a = A[i, q]
            if a != 0.0:
                for j in range(m):
                    out[i, j] += a * B[q, j]
    return out


@njit
def _mmt(A, B):
    """A @ B.T, written out."""
    n, k = A.shape
    m = B.shape[0]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            v = 0.0
            for q in range(k):
                v += A[i, q] * B[j, q]
            out[i, j] = v
    return out


@njit
def _mv(A, x):
    """A @ x, written out."""
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        v = 0.0
        for q in range(k):
            v += A[i, q] * x[q]
        out[i] = v
    return out


@njit
def _sym(P):
    n = P.shape[0]
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.5 * (P[i, j] + P[j, i])
    return out


@njit
def kalman_filter_run(Ab, C, Qt, R, b, z, x0, P0):
    """Time-varying Kalman filter for x(k+1) = Ā x + b(k) + w̃, z(k) = C x + v (S = 0).

    Measurement update in Joseph form, P⁺ = (I - G C) P⁻ (I - G C)ᵀ + G R Gᵀ with
    G = P⁻ Cᵀ (C P⁻ Cᵀ + R)⁻¹ (Kalman 1960); time update x⁻(k+1) = Ā x⁺(k) + b(k),
    P⁻(k+1) = Ā P⁺ Āᵀ + Q̃. All arrays C-contiguous.

    Parameters
    ----------
    Ab (n, n), C (l, n), Qt (n, n), R (l, l)
    b : (N, n) state drive (with the decorrelation term L z)
    z : (N, l) measurements minus feedthrough
    x0 (n,), P0 (n, n) : the prior of x(0)

    Returns
    -------
    xf (N, n), Pf (N, n, n) : filtered x(k|k), P(k|k)
    xp (N, n), Pp (N, n, n) : predicted x(k|k-1), P(k|k-1) (row 0: the prior)
    innov (N, l) : z(k) - C x(k|k-1)
    """
    N = z.shape[0]
    n = Ab.shape[0]
    l = C.shape[0]
    xf = np.empty((N, n))
    Pf = np.empty((N, n, n))
    xp = np.empty((N, n))
    Pp = np.empty((N, n, n))
    innov = np.empty((N, l))
    x = x0.copy()
    P = P0.copy()
    for k in range(N):
        xp[k] = x
        Pp[k] = P
        eps = z[k] - _mv(C, x)
        innov[k] = eps
        PCt = _mmt(P, C)  # (n, l)
        Re = _mm(C, PCt) + R
        G = spd_solve(Re, PCt.T.copy()).T.copy()  # P Cᵀ Re⁻¹ (Re symmetric pos. definite)
        x = x + _mv(G, eps)
        IG = -_mm(G, C)
        for i in range(n):
            IG[i, i] += 1.0
        P = _sym(_mmt(_mm(IG, P), IG) + _mmt(_mm(G, R), G))  # Joseph form
        xf[k] = x
        Pf[k] = P
        x = _mv(Ab, x) + b[k]
        P = _sym(_mmt(_mm(Ab, P), Ab) + Qt)
    return xf, Pf, xp, Pp, innov


@njit
def rts_smoother_run(Ab, xf, Pf, xp, Pp, floor):
    """Rauch-Tung-Striebel backward pass (Rauch, Tung & Striebel 1965).

    G(k) = P(k|k) Āᵀ P(k+1|k)⁺, x(k|N) = x(k|k) + G (x(k+1|N) - x(k+1|k)),
    P(k|N) = P(k|k) + G (P(k+1|N) - P(k+1|k)) Gᵀ. The pseudo-inverse of P(k+1|k) drops
    eigenvalues below ``floor`` (a predicted covariance that is singular, as the innovation
    form's, leaves those directions as the filter has them). All arrays C-contiguous.

    Returns
    -------
    xs (N, n), Ps (N, n, n)
    """
    N, n = xf.shape
    xs = np.empty((N, n))
    Ps = np.empty((N, n, n))
    xs[N - 1] = xf[N - 1]
    Ps[N - 1] = Pf[N - 1]
    for k in range(N - 2, -1, -1):
        w, V = np.linalg.eigh(Pp[k + 1])
        tol = max(floor, 1e-12 * np.max(np.abs(w)))
        inv = np.zeros((n, n))
        for i in range(n):
            if w[i] > tol:
                for a in range(n):
                    for c in range(n):
                        inv[a, c] += V[a, i] * V[c, i] / w[i]
        G = _mm(_mmt(Pf[k], Ab), inv)
        xs[k] = xf[k] + _mv(G, xs[k + 1] - xp[k + 1])
        Ps[k] = _sym(Pf[k] + _mmt(_mm(G, Ps[k + 1] - Pp[k + 1]), G))
    return xs, Ps


def _lstsq_rows(blocks, n_cols, refine=1):
    """Least squares min ‖Y - Z θ‖ over row blocks (Z, Y) of a regression.

    ``blocks()`` yields the row blocks (so memory stays at one block). The normal equations
    of the column-equilibrated Z are solved by a symmetric eigen-decomposition (directions
    with eigenvalues below 1e-13 of the largest dropped, the minimum-norm solution), and the
    solution is refined ``refine`` times on the residual (iterative refinement: the accuracy
    of a QR solution at the cost of matrix products).

    Returns θ (n_cols, l) and the numerical rank of Z.
    """
    G = np.zeros((n_cols, n_cols))
    kept, size = [], 0  # the blocks themselves while they fit CACHE_ELEMENTS
    for Z, Y in blocks():
        G += Z.T @ Z
        if kept is not None:
            kept.append((Z, Y))
            size += Z.size
            if size > CACHE_ELEMENTS:
                kept = None
    source = blocks if kept is None else (lambda: iter(kept))
    d = np.sqrt(np.diag(G))
    d = np.where(d > 0, d, 1.0)
    w, V = np.linalg.eigh(G / np.outer(d, d))
    keep = w > 1e-13 * max(w.max(), 1e-300)
    Vk, wk = V[:, keep], w[keep]

    def solve(rhs):  # (Z D⁻¹)⁺ restricted to the kept directions, applied to Zᵀ r
        return (Vk @ ((Vk.T @ (rhs / d[:, None])) / wk[:, None])) / d[:, None]

    theta = None
    for _ in range(1 + refine):
        rhs = None
        for Z, Y in source():
            r = Y if theta is None else Y - Z @ theta
            rhs = Z.T @ r if rhs is None else rhs + Z.T @ r
        step = solve(rhs)
        theta = step if theta is None else theta + step
    return theta, int(keep.sum())


def _varx_rows(yd, e, r1, p, a, b):
    """VARX regressors [1, e1(k), y(k-1..k-p), e(k-1..k-p)] and targets y(k), k in [a, b)."""
    cols = [np.ones((b - a, 1)), e[a:b, :r1]]
    for i in range(1, p + 1):
        cols.append(yd[a - i:b - i])
        cols.append(e[a - i:b - i])
    return np.hstack(cols), yd[a:b]


def varx_innovations(segments, r1, p, chunk=4096):
    """Innovations of a VARX(p) fitted to the data: ε̂(k), k = p..N_i-1 of every experiment.

    y(k) = c + Ψ₀ e1(k) + Σᵢ Φᵢ y(k-i) + Ψᵢ e(k-i) + ε(k), i = 1..p, by least squares (the
    predictor of any innovation-form model whose (A - K C)^p has decayed; Verhaegen &
    Verdult 2007, §9.6; Chiuso 2007). e1 = e[:, :r1] is the part of the lifted input with
    feedthrough; the feedback part enters through the past only. Several experiments share
    the coefficients; no regression row reaches across two.

    Parameters
    ----------
    segments : list of (yd (N_i, l), e (N_i, r_e))
        Deviation outputs and lifted inputs of each experiment.

    Returns
    -------
    eps : list of ndarray, shape (N_i - p, l);  rank : int (of the regressor)
    """
    l, r = segments[0][0].shape[1], segments[0][1].shape[1]
    n_cols = 1 + r1 + p * (l + r)
    plan = [(i, a, min(a + chunk, yd.shape[0])) for i, (yd, _) in enumerate(segments)
            for a in range(p, yd.shape[0], chunk)]

    def rows(i, a, b):
        return _varx_rows(segments[i][0], segments[i][1], r1, p, a, b)

    theta, rank = _lstsq_rows(lambda: (rows(*t) for t in plan), n_cols)
    eps = [np.empty((yd.shape[0] - p, l)) for yd, _ in segments]
    for i, a, b in plan:
        Z, Y = rows(i, a, b)
        eps[i][a - p:b - p] = Y - Z @ theta
    return eps, rank


def innovation_gain_lstsq(A, C, targets, eps, chunk=4096):
    """K, the state at the first sample of each experiment and an output offset.

    With the innovations ε̂ known, the innovation model x(k+1) = A x + M e + K ε̂,
    y = C x + N e + ε̂ is linear in K: ``target(k) = y(k) - N e(k) - C x_e(k) - ε̂(k)`` (x_e
    the states driven by M e alone) equals C A^k x(0) + Σ_j C A^{k-1-j} K ε̂(j) + d. Each
    entry K[a, b] contributes the output of x(k+1) = A x + e_a ε̂_b(k) (``n l`` linear runs
    per experiment); K, d (shared) and each experiment's x(0) are the least-squares solution
    (row blocks, :func:`_lstsq_rows`).

    Parameters
    ----------
    A (n, n), C (l, n)
    targets, eps : lists of (N_i', l), one per experiment, from the same first sample

    Returns
    -------
    K : (n, l);  x0 : (n_experiments, n);  d : (l,);  rank : int;  n_params : int
    """
    n, l = A.shape[0], C.shape[0]
    n_exp = len(targets)
    n_par = n * l + l + n * n_exp
    c_norm = max(np.abs(C).max(), 1e-300)
    parts = []
    for target, ep in zip(targets, eps, strict=True):
        Np = target.shape[0]
        resp = np.empty((n * l, Np, l))  # output response to K[a, b] = 1, column a*l + b
        for a in range(n):
            ea = np.zeros((n, 1))
            ea[a, 0] = 1.0
            for bb in range(l):
                X = linear_states(A, ea, np.ascontiguousarray(ep[:, bb:bb + 1]))
                resp[a * l + bb] = X @ C.T
        free = np.zeros((Np, l, n))  # C A^k, the response to x(0); zero once decayed
        pw = C.copy()
        for k in range(Np):
            free[k] = pw
            pw = pw @ A
            if np.abs(pw).max() < 1e-16 * c_norm:
                break
        parts.append((resp, free, target))

    def blocks():
        for i, (resp, free, target) in enumerate(parts):
            Np = target.shape[0]
            for a in range(0, Np, chunk):
                m = min(chunk, Np - a)
                Z = np.zeros((m, l, n_par))
                Z[:, :, : n * l] = resp[:, a:a + m].transpose(1, 2, 0)
                Z[:, :, n * l:n * l + l] = np.eye(l)[None]
                c0 = n * l + l + n * i
                Z[:, :, c0:c0 + n] = free[a:a + m]
                yield Z.reshape(m * l, n_par), target[a:a + m].reshape(m * l, 1)

    theta, rank = _lstsq_rows(blocks, n_par)
    theta = theta[:, 0]
    K = theta[: n * l].reshape(n, l)
    d = theta[n * l:n * l + l]
    return K, theta[n * l + l:].reshape(n_exp, n), d, rank, n_par
