"""Chunked R-factor compression of block-Hankel data (docs/theory/moesp.md, docs/theory/eiv.md).

The data matrix D (N_c rows, one per Hankel column, K columns = all stacked blocks) is never
held in memory: chunks of its rows are formed on the fly
(the rows of :func:`~auvsid.kernels.hankel.hankel_rows`, written block row by block row)
and folded into the K x K upper-triangular factor R with R^T R = D^T D, by the LAPACK QR
of [R; D_chunk] (Delft toolbox ``Rold`` concatenation).  Memory is O(K^2 + chunk*K)
whatever N is.  The LQ factor of the seed's row-oriented matrix [U_f; Z_p; Y_f] is L = R^T.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["compress", "r_update", "DEFAULT_CHUNK"]

DEFAULT_CHUNK = 2048


#: block size of LAPACK dgeqrt (compact-WY Householder QR); on the benchmark shapes
#: (2048 + 181) x 181 it is 1.9x faster than dgeqrf single-threaded (bench/batch.py)
QR_BLOCK = 32


def _qr_r(S: np.ndarray):
    """In-place Householder QR of the Fortran array S; R is in its upper triangle."""
    from scipy.linalg import lapack  # here, not at import: scipy.linalg costs ~0.2-1 s

    nb = max(1, min(QR_BLOCK, S.shape[0], S.shape[1]))
    qr, _t, info = lapack.dgeqrt(nb, S, overwrite_a=1)
    if info != 0:  # pragma: no cover - LAPACK argument error
        raise RuntimeError(f"dgeqrt failed with info={info}")
    return qr, info


def r_update(R: np.ndarray | None, X: np.ndarray) -> np.ndarray:
    """Fold the rows ``X`` into the triangular factor: R_new^T R_new = R^T R + X^T X.

    Parameters
    ----------
    R : ndarray, shape (K, K) upper triangular, or None (no data yet)
    X : ndarray, shape (k, K)

    Returns
    -------
    ndarray, shape (K, K)
        Upper triangular (rows beyond the data rank are zero while fewer than K rows were seen).

    Examples
    --------
    >>> X = np.random.default_rng(0).standard_normal((50, 4))
    >>> R = r_update(r_update(None, X[:20]), X[20:])
    >>> bool(np.allclose(R.T @ R, X.T @ X))
    True
    """
    K = X.shape[1]
    S = X if R is None else np.vstack([R, X])
    S = np.asfortranarray(S)
    qr, info = _qr_r(S)
    out = np.zeros((K, K))
    k = min(K, S.shape[0])
    out[:k] = np.triu(qr[:k])
    return out


def compress(
    blocks: Sequence[tuple[np.ndarray, int, int]],
    n_cols: int,
    *,
    chunk: int = DEFAULT_CHUNK,
) -> np.ndarray:
    """R factor of the stacked block-Hankel data, computed in chunks of Hankel columns.

    Parameters
    ----------
    blocks : sequence of (x, start, rows)
        Each ``x`` has shape ``(n_samples, d)``; the block contributes the Hankel rows
        ``x[tau+start : tau+start+rows]`` (``d*rows`` data columns) for tau = 0..n_cols-1.
        The column order of R follows the order of ``blocks``.
    n_cols : int
        Number of Hankel columns N_c.
    chunk : int
        Hankel columns per LAPACK update (memory ~ chunk * K floats).

    Returns
    -------
    R : ndarray, shape (K, K), K = sum(d*rows)
        Upper triangular with R^T R = D^T D, D = [block_1 | block_2 | ...] (N_c x K).

    Examples
    --------
    >>> u = np.random.default_rng(1).standard_normal((30, 1))
    >>> R = compress([(u, 0, 2), (u, 2, 2)], 27, chunk=8)
    >>> R.shape
    (4, 4)
    """
    K = sum(x.shape[1] * rows for x, _, rows in blocks)
    if n_cols <= 0:
        return np.zeros((K, K))
    c_max = min(chunk, n_cols)
    # one Fortran buffer [R; D_chunk] reused for every LAPACK call (no per-chunk copies)
    buf = np.zeros((K + c_max, K), order="F")
    have_r = False
    for t0 in range(0, n_cols, chunk):
        t1 = min(n_cols, t0 + chunk)
        c = t1 - t0
        top = K if have_r else 0
        col = 0
        for x, start, rows in blocks:  # Hankel rows written in place, block row by block row
            d = x.shape[1]
            for i in range(rows):
                buf[top : top + c, col : col + d] = x[t0 + start + i : t1 + start + i]
                col += d
        m = top + c
        view = buf[:m] if m == buf.shape[0] else np.asfortranarray(buf[:m])
        qr, info = _qr_r(view)
        k = min(K, m)
        R = np.triu(qr[:k])
        buf[:K] = 0.0
        buf[:k] = R
        have_r = True
    return np.array(buf[:K])
