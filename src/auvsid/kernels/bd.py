"""B and D (M and N of the lifted model) by the two routes of docs/theory/moesp.md ("B and D:
two routes").

Route 1 (:func:`bd_nullspace`) uses only the R-factor statistics (the orthogonal complement of
col(Gamma) and the regression matrix H_hat that the subspace method provides); it is the route
for EIV data (Chou & Verhaegen 1997).  Route 2 (:func:`bd_output_error`) is the output-error
least-squares estimate given (A, C), with the initial state estimated too (Delft ``dac2bd``);
it is the most accurate route with clean inputs, and biased under input noise.

Structural constraints (docs/theory/hammerstein.md): ``d_free`` marks the input columns whose
feedthrough is estimated; the others have D = 0 (N = 0 for the AUV default; N2 = 0 for
feedback features).
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit
from auvsid.kernels.qr import r_update

#: scaled-Gram condition number up to which route 2 solves the normal equations
GRAM_COND = 1e8

__all__ = ["bd_nullspace", "bd_output_error", "lsim", "oe_regressors", "oe_rows",
           "x0_and_offset"]


def _flush(O: np.ndarray) -> np.ndarray:
    """Zero C A^k once it is below 1e-200: the decaying x0 regressors would otherwise pass
    through subnormal numbers, which make every later flop ~100x slower (measured: route 2 at
    N = 1e6 took 34 s instead of 3 s)."""
    if np.abs(O).max() < 1e-200:
        return np.zeros_like(O)
    return O


def _free_mask(d_free, r: int) -> np.ndarray:
    if d_free is None or d_free is True:
        return np.ones(r, dtype=bool)
    if d_free is False:
        return np.zeros(r, dtype=bool)
    mask = np.asarray(d_free, dtype=bool)
    if mask.shape != (r,):
        raise ValueError(f"d_free must have length {r}, got shape {mask.shape}")
    return mask


def bd_nullspace(
    U: np.ndarray,
    n: int,
    H: np.ndarray,
    gamma: np.ndarray,
    n_outputs: int,
    n_inputs: int,
    d_free=True,
):
    """Route 1: (B, D) from the null-space equations L^T H_hat = L^T H (seed eq. 16;
    Verhaegen & Dewilde 1992).

    Parameters
    ----------
    U : ndarray, shape (l*s, l*s)
        All left singular vectors of the subspace statistic; columns n.. span the
        orthogonal complement L = U_n^perp of col(Gamma_s).
    n : int
        Order.
    H : ndarray, shape (l*s, r*s)
        Regression matrix of Y_f on the future inputs (ordinary: L21 L11^{-1}; PO: L31 L11^{-1};
        EIV: R21 R11^{-1}).  It equals the block-Toeplitz H_s up to a term Gamma T.
    gamma : ndarray, shape (l*s, n)
        Gamma_s in the coordinates of (A, C) (the same U_n that gave A and C).
    n_outputs, n_inputs : int
        l and r (r = r_e for the lifted Hammerstein model).
    d_free : bool or array of bool, shape (r,)
        Which input columns have a free feedthrough; the others get D[:, j] = 0.

    Returns
    -------
    B : ndarray, shape (n, r)
    D : ndarray, shape (l, r)

    Examples
    --------
    See ``tests/test_kernels.py::test_route1_exact`` (needs a full system to be meaningful).
    """
    l, r = int(n_outputs), int(n_inputs)
    ls = U.shape[0]
    s = ls // l
    mask = _free_mask(d_free, r)
    Lt = U[:, n:].T  # L^T, (ls - n) x ls
    LH = Lt @ H  # (L^T H_hat), (ls-n) x r s
    nb = ls - n
    K = np.zeros((s * nb, l + n))
    rhs = np.zeros((s * nb, r))
    for j in range(s):
        # (L^T H)_{:,j} = L_j D + [L_{j+1} ... L_s] Gamma_{s-j-1} B   (Route 1)
        K[j * nb : (j + 1) * nb, :l] = Lt[:, j * l : (j + 1) * l]
        if j < s - 1:
            K[j * nb : (j + 1) * nb, l:] = Lt[:, (j + 1) * l :] @ gamma[: (s - 1 - j) * l]
        rhs[j * nb : (j + 1) * nb] = LH[:, j * r : (j + 1) * r]
    B = np.zeros((n, r))
    D = np.zeros((l, r))
    if mask.any():
        sol = np.linalg.lstsq(K, rhs[:, mask], rcond=None)[0]
        D[:, mask] = sol[:l]
        B[:, mask] = sol[l:]
    if (~mask).any():
        B[:, ~mask] = np.linalg.lstsq(K[:, l:], rhs[:, ~mask], rcond=None)[0]  # N = 0 rows dropped
    return B, D


@njit
def oe_regressors(A, C, e, W, O, out):  # pragma: no cover - compiled; python twin tested
    """Output-error regressors for one chunk (Route 2; Delft ``dac2bd``).

    For k in the chunk: ``out[k, :, :n*r] = C W(k)`` and ``out[k, :, n*r:] = C A^k``, with the
    filter bank W(k+1) = A W(k) + kron(e(k)^T, I_n) (column j*n+i is the response to
    E_i e_j, i.e. the regressor of B[i, j]) and O(k+1) = O(k) A.  Returns the updated (W, O).
    """
    c, r = e.shape
    n = A.shape[0]
    nr = n * r
    for k in range(c):
        out[k, :, :nr] = C @ W
        out[k, :, nr:] = O
        W = A @ W
        for j in range(r):
            for i in range(n):
                W[i, j * n + i] += e[k, j]
        O = O @ A
    return W, O


@njit
def oe_rows(A, C, e, free, y, W, O, out, with_x0, with_offset):  # pragma: no cover - compiled
    """Complete output-error regression rows of one chunk, written into ``out``.

    Row k*l + a of ``out`` (shape (c*l, p+1)) is [C W(k) | D part | C A^k | offset | y_a(k)]
    with the layout of :func:`bd_output_error`; ``free`` lists the input columns with a free
    feedthrough.  Returns the updated (W, O).  Same recursion as :func:`oe_regressors`.
    """
    c, r = e.shape
    n = A.shape[0]
    l = C.shape[0]
    nr = n * r
    rf = free.shape[0]
    for k in range(c):
        CW = C @ W
        for a in range(l):
            row = k * l + a
            col = 0
            for j in range(nr):
                out[row, col] = CW[a, j]
                col += 1
            for jj in range(rf):  # vec(D_free) column-major: index jj*l + b, b == a
                for b in range(l):
                    out[row, col] = e[k, free[jj]] if b == a else 0.0
                    col += 1
            if with_x0:
                for j in range(n):
                    out[row, col] = O[a, j]
                    col += 1
            if with_offset:
                for b in range(l):
                    out[row, col] = 1.0 if b == a else 0.0
                    col += 1
            out[row, col] = y[k, a]
        W = A @ W
        for j in range(r):
            for i in range(n):
                W[i, j * n + i] += e[k, j]
        O = O @ A
    return W, O


def bd_output_error(
    A: np.ndarray,
    C: np.ndarray,
    e: np.ndarray,
    y: np.ndarray,
    d_free=True,
    *,
    estimate_x0: bool = True,
    offset: bool = False,
    chunk: int = 2048,
    solver: str = "auto",
):
    """Route 2: least-squares (B, D, x0) given (A, C), minimising the output error
    (Verhaegen & Verdult 2007, ch. 9).

    y(k) = C A^k x0 + sum_{tau<k} C A^{k-1-tau} B e(tau) + D e(k) [+ d0], stacked over k and
    solved by a chunked QR (memory independent of N).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    C : ndarray, shape (l, n)
    e : ndarray, shape (N, r)
        Inputs of the linear part (u, or the lifted e(k) of a Hammerstein model).
    y : ndarray, shape (N, l)
    d_free : bool or array of bool, shape (r,)
        Columns with a free feedthrough (the others have D[:, j] = 0).
    estimate_x0 : bool
        Estimate x(0) jointly (else x0 = 0).
    offset : bool
        Estimate a constant output offset d0 jointly (the affine part left by mean removal:
        a constant state input c gives d0 = C (I - A)^{-1} c after a shift of x).
    chunk : int
        Samples per update.
    solver : {"auto", "qr", "normal"}
        "qr": chunked QR of the regressors (N*l rows).  "normal": their Gram matrix,
        column-scaled (about 4x fewer flops; loses accuracy as cond(Phi)^2).  "auto": the Gram
        when its scaled condition number is at most ``GRAM_COND`` (1e8, so the solution keeps
        about 8 digits even in the worst case),
        else a second pass by QR.

    Returns
    -------
    B : ndarray, shape (n, r)
    D : ndarray, shape (l, r)
    x0 : ndarray, shape (n,)
    d0 : ndarray, shape (l,)
        Only when ``offset=True`` (a 4th return value).

    Examples
    --------
    >>> A = np.array([[0.5]]); C = np.array([[1.0]])
    >>> u = np.random.default_rng(0).standard_normal((50, 1))
    >>> x = np.zeros(51); y = np.zeros((50, 1))
    >>> for k in range(50):
    ...     y[k] = x[k]; x[k + 1] = 0.5 * x[k] + 2.0 * u[k, 0]
    >>> B, D, x0 = bd_output_error(A, C, u, y, d_free=False)
    >>> round(float(B[0, 0]), 10)
    2.0
    """
    A = np.ascontiguousarray(A, dtype=float)
    C = np.ascontiguousarray(C, dtype=float)
    e = np.ascontiguousarray(e, dtype=float)
    N, r = e.shape
    n, l = A.shape[0], C.shape[0]
    mask = _free_mask(d_free, r)
    rf = int(mask.sum())
    nr = n * r
    p = nr + l * rf + (n if estimate_x0 else 0) + (l if offset else 0)
    free = np.flatnonzero(mask).astype(np.int64)
    y = np.ascontiguousarray(y, dtype=float)

    def chunks():
        """Regressor rows [C W(k), kron(e_free(k)^T, I), C A^k, I | y(k)], chunk by chunk."""
        W = np.zeros((n, nr))
        O = C.copy()
        buf = np.empty((chunk * l, p + 1))
        for k0 in range(0, N, chunk):
            k1 = min(N, k0 + chunk)
            X = buf[: (k1 - k0) * l]
            W, O = oe_rows(A, C, e[k0:k1], free, y[k0:k1], W, O, X, estimate_x0, offset)
            O = _flush(O)
            if not (np.isfinite(W).all() and np.isfinite(O).all()):
                raise FloatingPointError(
                    "output-error regressors overflowed (A is strongly unstable); use route 1"
                )
            yield X

    theta = None
    if solver in ("auto", "normal"):
        # fast path: Gram of the (column-scaled) regressors, accepted only when it is well
        # conditioned (cond <= GRAM_COND, i.e. cond(Phi) <= 1e4); else the QR path below
        G = np.zeros((p + 1, p + 1))
        for X in chunks():
            G += np.dot(X.T, X)
        dg = np.sqrt(np.maximum(np.diag(G)[:p], np.finfo(float).tiny))
        Gs = G[:p, :p] / dg[:, None] / dg[None, :]
        ev = np.linalg.eigvalsh(Gs)
        if solver == "normal" or (ev[0] > 0 and ev[-1] / ev[0] <= GRAM_COND):
            theta = np.linalg.solve(Gs, G[:p, p] / dg) / dg
    if theta is None:
        R = None
        for X in chunks():
            R = r_update(R, X)
        theta = np.linalg.lstsq(R[:p, :p], R[:p, p], rcond=None)[0]
    B = theta[:nr].reshape(r, n).T  # vec(B) column-major: index j*n + i is B[i, j]
    D = np.zeros((l, r))
    if rf:
        D[:, mask] = theta[nr : nr + l * rf].reshape(rf, l).T
    i0 = nr + l * rf
    x0 = theta[i0 : i0 + n] if estimate_x0 else np.zeros(n)
    if offset:
        return B, D, x0, theta[p - l : p].copy()
    return B, D, x0


@njit
def lsim(A, B, C, D, e, x0):  # pragma: no cover - compiled; python twin tested
    """Zero-order linear response y(k) = C x(k) + D e(k), x(k+1) = A x(k) + B e(k); (N, l)."""
    N = e.shape[0]
    y = np.empty((N, C.shape[0]))
    x = x0.copy()
    for k in range(N):
        y[k] = C @ x + D @ e[k]
        x = A @ x + B @ e[k]
    return y


def x0_and_offset(A, C, resid, *, offset: bool = True, chunk: int = 2048):
    """Least squares x0 (and constant d0) of resid(k) = C A^k x0 + d0, chunked.

    Used after route 1 / PBSID, where (B, D) come without an initial state, to find the
    constant output offset left by mean removal (see :func:`bd_output_error`).

    Returns
    -------
    x0 : ndarray (n,), d0 : ndarray (l,) (zeros if ``offset`` is False)
    """
    A = np.ascontiguousarray(A, dtype=float)
    C = np.ascontiguousarray(C, dtype=float)
    N, l = resid.shape
    n = A.shape[0]
    p = n + (l if offset else 0)
    R = None
    O = C.copy()
    W = np.zeros((n, 0))
    eye_l = np.eye(l)
    for k0 in range(0, N, chunk):
        k1 = min(N, k0 + chunk)
        c = k1 - k0
        buf = np.empty((c, l, n))
        W, O = oe_regressors(A, C, np.zeros((c, 0)), W, O, buf)
        O = _flush(O)
        parts = [buf]
        if offset:
            parts.append(np.broadcast_to(eye_l, (c, l, l)))
        parts.append(resid[k0:k1, :, None])
        R = r_update(R, np.concatenate(parts, axis=2).reshape(c * l, p + 1))
    theta = np.linalg.lstsq(R[:p, :p], R[:p, p], rcond=None)[0]
    return theta[:n], (theta[n:] if offset else np.zeros(l))
