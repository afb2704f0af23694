"""Order from the singular values (docs/theory/moesp.md, "Order selection")."""

from __future__ import annotations

import numpy as np

__all__ = ["order_from_singular_values", "max_order"]


def max_order(n_outputs: int, horizon: int, n_sv: int) -> int:
    """Largest order the horizon allows: (s-1) l >= n (shift invariance) and n < number of SVs."""
    return int(max(0, min((horizon - 1) * n_outputs, n_sv - 1)))


def order_from_singular_values(sv: np.ndarray, n_max: int, n_min: int = 1):
    """Order at the largest log-gap log(sigma_n / sigma_{n+1}) of the singular values.

    Parameters
    ----------
    sv : ndarray, shape (k,)
        Singular values in decreasing order.
    n_max : int
        Largest admissible order (``n_max < k``).
    n_min : int
        Smallest admissible order.

    Returns
    -------
    n : int
    reason : str
        One line naming the gap, for the model's provenance.

    Examples
    --------
    >>> order_from_singular_values(np.array([3.0, 2.0, 1e-9, 1e-10]), 3)[0]
    2
    """
    sv = np.asarray(sv, dtype=float)
    n_max = int(min(n_max, sv.size - 1))
    if n_max < n_min:
        raise ValueError(f"no admissible order: n_max={n_max} < n_min={n_min}")
    floor = np.finfo(float).tiny + sv[0] * 1e-300
    logs = np.log(np.maximum(sv, floor))
    gaps = logs[n_min - 1 : n_max] - logs[n_min : n_max + 1]  # log(s_n / s_{n+1}), n=n_min..n_max
    n = int(np.argmax(gaps)) + n_min
    ratio = sv[n] / sv[n - 1] if sv[n - 1] > 0 else 0.0
    reason = (
        f"largest singular-value gap at n={n}: sigma_{n + 1}/sigma_{n} = {ratio:.3g} "
        f"(searched n={n_min}..{n_max})"
    )
    return n, reason
