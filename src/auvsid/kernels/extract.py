"""Gamma -> (A, C) by shift invariance (seed eq. 15; docs/theory/moesp.md).

Kept separate from the data compression so the batch estimators and the recursive PM-EIV
(docs/theory/recursive.md) share it: a recursion at forgetting factor 1 that has seen all the
data yields the same Gamma, hence the same (A, C).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ac_from_gamma", "observability", "AC_METHODS"]

AC_METHODS = ("ls", "tls", "stable")


def observability(A: np.ndarray, C: np.ndarray, s: int) -> np.ndarray:
    """Extended observability matrix Gamma_s = [C; CA; ...; CA^{s-1}], shape (l*s, n).

    >>> observability(np.eye(2) * 0.5, np.eye(2)[:1], 3)[:, 0]
    array([1.  , 0.5 , 0.25])
    """
    rows = [C]
    for _ in range(1, s):
        rows.append(rows[-1] @ A)
    return np.vstack(rows)


def ac_from_gamma(gamma: np.ndarray, n_outputs: int, method: str = "ls"):
    """System matrices (A, C) from an estimate of the column space of Gamma_s.

    Parameters
    ----------
    gamma : ndarray, shape (l*s, n)
        Basis of col(Gamma_s), usually the first n left singular vectors U_n.
    n_outputs : int
        l, the number of outputs (block height).
    method : {"ls", "tls", "stable"}
        ``"ls"``: least squares Gamma_up A = Gamma_down (seed eq. 15).
        ``"tls"``: total least squares of the same equation.
        ``"stable"``: Maciejowski (1995) / Delft ``dmodpo`` 'stable' option: solve
        Gamma A = [Gamma_down; 0] by least squares.  When ``gamma`` has orthonormal columns
        (U_n from an SVD) this guarantees rho(A) < 1; the price is a bias towards the origin
        that vanishes as s grows.

    Returns
    -------
    A : ndarray, shape (n, n)
    C : ndarray, shape (l, n)

    Examples
    --------
    >>> A0 = np.array([[0.9, 0.2], [0.0, 0.5]]); C0 = np.array([[1.0, 1.0]])
    >>> A, C = ac_from_gamma(observability(A0, C0, 4), 1)
    >>> np.round(np.sort(np.linalg.eigvals(A).real), 12)
    array([0.5, 0.9])
    """
    l = int(n_outputs)
    n = gamma.shape[1]
    C = gamma[:l].copy()  # C_T = U_n(1:l, :)
    up, down = gamma[:-l], gamma[l:]
    if method == "ls":
        A = np.linalg.lstsq(up, down, rcond=None)[0]  # U_n(1:(s-1)l) A = U_n(l+1:sl)
    elif method == "tls":
        # TLS: right singular vectors of [up, down]; A = -V12 V22^{-1}
        _, _, vt = np.linalg.svd(np.hstack([up, down]), full_matrices=True)
        V = vt.T
        V12, V22 = V[:n, n:], V[n:, n:]
        A = -np.linalg.solve(V22.T, V12.T).T
    elif method == "stable":
        target = np.vstack([down, np.zeros((l, n))])  # [U_n(l+1:sl); 0], dmodpo 'stable'
        A = np.linalg.lstsq(gamma, target, rcond=None)[0]
    else:
        raise ValueError(f"unknown A-extraction method {method!r}; choose one of {AC_METHODS}")
    return A, C
