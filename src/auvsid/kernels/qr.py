"""Chunked R-factor compression of block-Hankel data (``algorithms.md`` §2.6, §3.3 step 2).

The data matrix D (N_c rows, one per Hankel column, K columns = all stacked blocks) is never
held in memory: chunks of its rows are formed on the fly
(:func:`~auvsid.kernels.hankel.hankel_rows`)
and folded into the K x K upper-triangular factor R with R^T R = D^T D, by the LAPACK QR
of [R; D_chunk] (Delft toolbox ``Rold`` concatenation).  Memory is O(K^2 + chunk*K)
whatever N is.  The LQ factor of the seed's row-oriented matrix [U_f; Z_p; Y_f] is L = R^T.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import lapack

from auvsid.kernels.hankel import hankel_rows

__all__ = ["compress", "r_update", "DEFAULT_CHUNK"]

DEFAULT_CHUNK = 2048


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
    # LAPACK dgeqrf, R only (scipy.linalg.qr(mode="r") without its copies)
    qr, _tau, _work, info = lapack.dgeqrf(S, lwork=max(1, 64 * K), overwrite_a=1)
    if info != 0:  # pragma: no cover - LAPACK argument error
        raise RuntimeError(f"dgeqrf failed with info={info}")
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
    R = None
    for t0 in range(0, n_cols, chunk):
        t1 = min(n_cols, t0 + chunk)
        X = np.hstack([hankel_rows(x, start, rows, t0, t1) for x, start, rows in blocks])
        R = r_update(R, X)
    if R is None:
        K = sum(x.shape[1] * rows for x, _, rows in blocks)
        R = np.zeros((K, K))
    return R
