"""Block-Hankel matrices in time-major orientation (docs/theory/moesp.md, "Data matrices").

The seed's block Hankel matrix S_{j,i,N} (eq. 10) has i block rows and N columns; column k is
[s(j+k-1); ...; s(j+k+i-2)].  We store its *transpose*: row tau of :func:`hankel_rows` is
[s(tau+start)^T, s(tau+start+1)^T, ..., s(tau+start+rows-1)^T], so a chunk of Hankel columns
is a chunk of rows and is formed on the fly from the ``(n_samples, n_channels)`` signal.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

__all__ = ["block_hankel", "hankel_rows", "n_columns"]


def n_columns(n_samples: int, past: int, future: int) -> int:
    """Number of Hankel columns N_c = N - p - f + 1 for past horizon p and future horizon f.

    >>> n_columns(100, 3, 3)
    95
    """
    return int(n_samples) - int(past) - int(future) + 1


def hankel_rows(x: np.ndarray, start: int, rows: int, t0: int, t1: int) -> np.ndarray:
    """Rows ``t0..t1-1`` of the transposed block-Hankel matrix of ``x``.

    Parameters
    ----------
    x : ndarray, shape (n_samples, d)
    start : int
        Sample offset of the first block row (0 for a past block, p for a future block).
    rows : int
        Number of block rows i.
    t0, t1 : int
        Column range tau = t0..t1-1 of the seed's Hankel matrix.

    Returns
    -------
    ndarray, shape (t1 - t0, d * rows)
        Row tau - t0 is ``x[tau+start : tau+start+rows].ravel()`` (time-major blocks,
        the stacking s_f(tau) of docs/theory/moesp.md).

    Examples
    --------
    >>> x = np.arange(10.0).reshape(5, 2)
    >>> hankel_rows(x, 1, 2, 0, 2)
    array([[2., 3., 4., 5.],
           [4., 5., 6., 7.]])
    """
    if rows == 0:
        return np.empty((t1 - t0, 0))
    d = x.shape[1]
    win = sliding_window_view(x, rows, axis=0)  # (N - rows + 1, d, rows), a view
    blk = win[t0 + start : t1 + start]  # window tau covers x[tau+start .. tau+start+rows-1]
    return np.ascontiguousarray(blk.transpose(0, 2, 1)).reshape(t1 - t0, rows * d)


def block_hankel(x: np.ndarray, start: int, rows: int, n_cols: int) -> np.ndarray:
    """The seed's block Hankel matrix S_{start, rows, n_cols} (eq. 10), shape (d*rows, n_cols).

    A reference for tests and small problems; the estimators never form it (they stream
    :func:`hankel_rows` chunks into :func:`auvsid.kernels.qr.compress`).

    Examples
    --------
    >>> block_hankel(np.arange(4.0)[:, None], 0, 2, 3)
    array([[0., 1., 2.],
           [1., 2., 3.]])
    """
    return hankel_rows(x, start, rows, 0, n_cols).T.copy()
