"""Free run of the Hammerstein model with nonlinear feedback, one kernel for every caller.

    x(k+1) = A x(k) + M1 ξ(u(k)) + M2 ζ⊥(y(k)),   y(k) = C x(k) + N1 ξ(u(k)) + N2 ζ⊥(y(k))

(Yan et al. 2014, eq. 8; docs/theory/hammerstein.md). The input part ξ(u) does not depend on
the output, so callers precompute the drives ξ M1ᵀ and ξ N1ᵀ; the loop closes the feedback
through :func:`auvsid.kernels.basis.feedback_row`. A model without feedback (r2 = 0) and a
plain linear system x(k+1) = A x + B d(k) are the same kernel with empty M2.

Nothing here imports from the rest of :mod:`auvsid` except the optional-numba shim.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from auvsid._numba import njit
from auvsid.kernels.basis import FeedbackArgs, feedback_row

__all__ = ["FeedbackArgs", "Guard", "hammerstein_free_run", "linear_states", "no_feedback"]


class Guard(NamedTuple):
    """Divergence guard and fixed-point controls of a free run.

    Attributes
    ----------
    centre, limit : ndarray, shape (l,)
        The run stops at the first step with a non-finite output or |y - centre| > limit.
    max_iter : int
        Fixed-point iterations of the algebraic loop (only when N2 != 0).
    tol : float
        Relative tolerance of that iteration.
    """

    centre: np.ndarray
    limit: np.ndarray
    max_iter: int = 200
    tol: float = 1e-13


def no_feedback(l: int) -> FeedbackArgs:
    """The :class:`FeedbackArgs` of a model without feedback basis (r2 = 0)."""
    return FeedbackArgs(np.zeros(l), np.ones(l), 1, False, True, np.zeros((1, 0)))


@njit
def hammerstein_free_run(A, C, M2, N2, x0, drive_x, drive_y, fb, guard):
    """Free run with the feedback loop closed by the model's own output.

    With N2 = 0 (the default structure) there is no algebraic loop; otherwise y(k) is found
    by fixed-point iteration y = C x + N1 ξ + N2 ζ⊥(y) (a contraction when ‖N2‖ Lip(ζ⊥) < 1).

    Parameters
    ----------
    A (n, n), C (l, n), M2 (n, r2), N2 (l, r2), x0 (n,)
    drive_x : ndarray, shape (N, n)
        ξ(u) M1ᵀ (any input drive of the state equation).
    drive_y : ndarray, shape (N, l)
        ξ(u) N1ᵀ.
    fb : FeedbackArgs
    guard : Guard

    Returns
    -------
    Y : (N, l) outputs, NaN from the stop step on;  X : (N, n) states x(k)
    clipped : (l,) number of output samples clipped to the feedback range
    stop : int, first bad step or -1;  x_end : (n,) the state after the last computed step

    Examples
    --------
    >>> import numpy as np
    >>> g = Guard(np.zeros(1), np.full(1, np.inf))
    >>> Y, X, clipped, stop, x_end = hammerstein_free_run(
    ...     np.array([[0.5]]), np.array([[1.0]]), np.zeros((1, 0)), np.zeros((1, 0)),
    ...     np.zeros(1), np.ones((3, 1)), np.zeros((3, 1)), no_feedback(1), g)
    >>> Y.ravel().tolist(), stop, x_end.tolist()
    ([0.0, 1.0, 1.5], -1, [1.75])
    """
    n_samp = drive_x.shape[0]
    n = A.shape[0]
    l = C.shape[0]
    r2 = M2.shape[1]
    has_n2 = False
    for i in range(N2.shape[0]):
        for c in range(N2.shape[1]):
            if N2[i, c] != 0.0:
                has_n2 = True
    Y = np.full((n_samp, l), np.nan)
    X = np.full((n_samp, n), np.nan)
    clipped = np.zeros(l, dtype=np.int64)
    z = np.zeros(r2)
    yc = np.empty(l)
    x = x0.copy()
    stop = -1
    for k in range(n_samp):
        y = C @ x + drive_y[k]
        if r2 > 0:
            feedback_row(y, fb, yc, z)
            if has_n2:  # algebraic loop y = Cx + N1ξ + N2 ζ⊥(y)
                ok = False
                ylin = y.copy()
                for _ in range(guard.max_iter):
                    ynew = ylin + N2 @ z
                    d = 0.0
                    s = 0.0
                    for j in range(l):
                        d = max(d, abs(ynew[j] - y[j]))
                        s = max(s, abs(ynew[j]))
                    y = ynew
                    feedback_row(y, fb, yc, z)
                    if d <= guard.tol * (1.0 + s):
                        ok = True
                        break
                if not ok:
                    stop = k
                    break
        bad = False
        for j in range(l):
            if not np.isfinite(y[j]) or abs(y[j] - guard.centre[j]) > guard.limit[j]:
                bad = True
        if bad:
            stop = k
            break
        if r2 > 0:
            for j in range(l):
                if y[j] < fb.lo[j] or y[j] > fb.hi[j]:
                    clipped[j] += 1
        Y[k] = y
        X[k] = x
        x = A @ x + drive_x[k]
        if r2 > 0:
            x = x + M2 @ z
    return Y, X, clipped, stop, x


def linear_states(A, B, drive, x0=None):
    """States of x(k+1) = A x(k) + B d(k) from x0 (default 0), shape (N, n).

    >>> import numpy as np
    >>> linear_states(np.array([[0.5]]), np.array([[1.0]]), np.ones((3, 1))).ravel().tolist()
    [0.0, 1.0, 1.5]
    """
    n = A.shape[0]
    x0 = np.zeros(n) if x0 is None else x0
    _, X, _, _, _ = hammerstein_free_run(
        A, np.zeros((0, n)), np.zeros((n, 0)), np.zeros((0, 0)), x0, drive @ B.T,
        np.zeros((drive.shape[0], 0)), no_feedback(0), Guard(np.zeros(0), np.zeros(0), 1, 0.0))
    return X
