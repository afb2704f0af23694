"""Validation metrics, with the same definitions everywhere (``docs/benchmarks.md``).

* :func:`fit_percent` — NRMSE fit 100 (1 - ‖y - ŷ‖/‖y - ȳ‖) per output, as MATLAB
  ``compare``;
* :func:`vaf` — max(0, 1 - var(y - ŷ)/var(y)) · 100 per output (PBSID ``vaf``);
* :func:`eigenvalue_error` — optimal (Hungarian) matching, then max or mean |Δλ|;
* :func:`markov_parameters`, :func:`markov_error` — max_k ‖Ĉ Â^k B̂ - C A^k B‖ and the D error;
* :func:`curve_error` — scale-aligned relative L2 error of a static curve;
* :func:`whiteness_test`, :func:`cross_correlation_test` — residual tests with the
  ±z/√N band and a portmanteau (Ljung-Box) statistic.

All signals are ``(n_samples, n_channels)``.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize, stats

from auvsid._validation import InputError, as_matrix, as_vector

__all__ = [
    "cross_correlation_test",
    "curve_error",
    "eigenvalue_error",
    "fit_percent",
    "markov_error",
    "markov_parameters",
    "scale_align",
    "vaf",
    "whiteness_test",
]


def _pair(y, y_hat, nan_policy="propagate"):
    y = as_matrix("y", y, allow_1d=True, min_rows=2)
    y_hat = as_matrix("y_hat", y_hat, allow_1d=True, finite=False)
    if y_hat.shape != y.shape:
        raise InputError(f"y and y_hat must have the same shape, got {y.shape} and {y_hat.shape}")
    if nan_policy == "omit":
        keep = np.all(np.isfinite(y_hat), axis=1)
        if keep.sum() < 2:
            raise InputError("fewer than 2 rows of y_hat are finite")
        return y[keep], y_hat[keep]
    if nan_policy != "propagate":
        raise InputError(f"nan_policy must be 'propagate' or 'omit', got {nan_policy!r}")
    return y, y_hat


def fit_percent(y, y_hat, nan_policy="propagate"):
    """NRMSE fit 100 (1 - ‖y - ŷ‖ / ‖y - ȳ‖) per output (as MATLAB's ``compare``).

    A prediction holding NaN (a diverged free run) scores NaN for that output.

    Parameters
    ----------
    y, y_hat : array_like, shape (n_samples, l)
    nan_policy : {"propagate", "omit"}
        "omit" scores only the rows where ŷ is finite (e.g. the leading rows that
        ``HammersteinModel.predict`` cannot predict); never use it to hide a divergence.

    Returns
    -------
    ndarray, shape (l,)

    Examples
    --------
    >>> import numpy as np
    >>> y = np.array([[0.0], [1.0], [2.0]])
    >>> fit_percent(y, y).tolist(), fit_percent(y, np.ones((3, 1))).tolist()
    ([100.0], [0.0])
    """
    y, y_hat = _pair(y, y_hat, nan_policy)
    den = np.linalg.norm(y - y.mean(axis=0), axis=0)
    if np.any(den == 0):
        j = int(np.flatnonzero(den == 0)[0])
        raise InputError(f"output {j} of y is constant: fit % is undefined")
    return 100.0 * (1.0 - np.linalg.norm(y - y_hat, axis=0) / den)


def vaf(y, y_hat, nan_policy="propagate"):
    """Variance accounted for, max(0, 1 - var(y - ŷ)/var(y)) · 100 per output.

    ``nan_policy`` as in :func:`fit_percent`.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.array([[0.0], [1.0], [2.0], [3.0]])
    >>> vaf(y, y + 5.0).tolist()
    [100.0]
    """
    y, y_hat = _pair(y, y_hat, nan_policy)
    v = y.var(axis=0)
    if np.any(v == 0):
        j = int(np.flatnonzero(v == 0)[0])
        raise InputError(f"output {j} of y is constant: VAF is undefined")
    return 100.0 * np.maximum(0.0, 1.0 - (y - y_hat).var(axis=0) / v)


def eigenvalue_error(est, true, reduce="max"):
    """Optimal-assignment eigenvalue error (Hungarian algorithm, Kuhn 1955).

    Parameters
    ----------
    est, true : array_like of complex, shape (n,)
    reduce : {"max", "mean"}

    Returns
    -------
    float

    Examples
    --------
    >>> eigenvalue_error([0.5, 0.9], [0.9, 0.5])
    0.0
    """
    est = np.asarray(est, dtype=complex).ravel()
    true = np.asarray(true, dtype=complex).ravel()
    if est.shape != true.shape or est.size == 0:
        raise InputError(f"est and true must be non-empty with the same length, got "
                         f"{est.size} and {true.size}")
    if not (np.all(np.isfinite(est)) and np.all(np.isfinite(true))):
        raise InputError("eigenvalues contain NaN or inf")
    cost = np.abs(est[:, None] - true[None, :])
    r, c = optimize.linear_sum_assignment(cost)
    d = cost[r, c]
    if reduce == "max":
        return float(d.max())
    if reduce == "mean":
        return float(d.mean())
    raise InputError(f"reduce must be 'max' or 'mean', got {reduce!r}")


def markov_parameters(A, B, C, D, k):
    """Markov parameters [D, CB, CAB, ..., C A^{k-2} B], shape (k, l, m).

    Examples
    --------
    >>> markov_parameters([[0.5]], [[1.0]], [[2.0]], [[0.0]], 3)[:, 0, 0].tolist()
    [0.0, 2.0, 1.0]
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k must be an integer >= 1, got {k!r}")
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0],
                                                                             B.shape[1]):
        raise InputError(f"inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}, "
                         f"D {D.shape}")
    out = np.empty((int(k), C.shape[0], B.shape[1]))
    out[0] = D
    p = B
    for i in range(1, int(k)):
        out[i] = C @ p  # C A^{i-1} B
        p = A @ p
    return out


def _abcd(sys):
    if hasattr(sys, "A") and hasattr(sys, "M"):  # HammersteinModel: linear part in e(k)
        return sys.A, sys.M, sys.C, sys.N
    if hasattr(sys, "A") and hasattr(sys, "B"):  # scipy / python-control StateSpace
        return (np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D))
    try:
        A, B, C, D = sys
    except (TypeError, ValueError):
        raise InputError("a system must be a HammersteinModel, a StateSpace or a tuple "
                         "(A, B, C, D)") from None
    return A, B, C, D


def markov_error(sys1, sys2, k=20):
    """max_{i<k} ‖H1_i - H2_i‖₂ over the Markov parameters (index 0 is the D error).

    Invariant under similarity transforms. Systems: HammersteinModel, StateSpace or
    (A, B, C, D).

    Examples
    --------
    >>> markov_error(([[0.5]], [[1.0]], [[1.0]], [[0.0]]), ([[0.5]], [[2.0]], [[0.5]], [[0.0]]))
    0.0
    """
    h1 = markov_parameters(*_abcd(sys1), k)
    h2 = markov_parameters(*_abcd(sys2), k)
    if h1.shape != h2.shape:
        raise InputError(f"systems have different input/output sizes: {h1.shape[1:]} and "
                         f"{h2.shape[1:]}")
    return float(max(np.linalg.norm(h1[i] - h2[i], 2) for i in range(h1.shape[0])))


def scale_align(s_hat, s):
    """α* = argmin ‖α ŝ - s‖ = ŝᵀs / ŝᵀŝ (the curve comparison of
    ``docs/theory/hammerstein.md``).

    Examples
    --------
    >>> scale_align([1.0, 2.0], [2.0, 4.0])
    2.0
    """
    s_hat = as_vector("s_hat", s_hat)
    s = as_vector("s", s, s_hat.shape[0])
    den = float(s_hat @ s_hat)
    return 0.0 if den == 0 else float(s_hat @ s) / den


def curve_error(s_hat, s):
    """Scale-aligned relative L2 curve error ‖α* ŝ - s‖ / ‖s‖ (nonlinearity error).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(-1, 1, 11)
    >>> curve_error(-3 * np.tanh(x), np.tanh(x)) < 1e-15
    True
    """
    s_hat = as_vector("s_hat", s_hat)
    s = as_vector("s", s, s_hat.shape[0])
    ns = np.linalg.norm(s)
    if ns == 0:
        raise InputError("reference curve s is identically zero")
    return float(np.linalg.norm(scale_align(s_hat, s) * s_hat - s) / ns)


def _xcorr(a, b, max_lag):
    """Normalised cross-correlation r_ab(τ) = Σ a(t+τ) b(t) / (N σ_a σ_b), τ = 0..max_lag."""
    a = a - a.mean()
    b = b - b.mean()
    n = a.shape[0]
    den = n * a.std() * b.std()
    if den == 0:
        return np.zeros(max_lag + 1)
    return np.array([a[tau:] @ b[: n - tau] for tau in range(max_lag + 1)]) / den


def _check_lag(max_lag, n):
    if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or max_lag < 1:
        raise InputError(f"max_lag must be an integer >= 1, got {max_lag!r}")
    if max_lag >= n // 2:
        raise InputError(f"max_lag={max_lag} is too large for {n} samples (need < N/2)")
    return int(max_lag)


def whiteness_test(residuals, max_lag=25, alpha=0.05):
    """Residual autocorrelation test per output (Ljung-Box portmanteau and ±z/√N band).

    Parameters
    ----------
    residuals : array_like, shape (n_samples, l)
    max_lag : int
    alpha : float
        Significance level.

    Returns
    -------
    dict
        ``acf`` (l, max_lag + 1) normalised autocorrelations (lag 0 = 1); ``bound`` the
        band z_{1-α/2}/√N; ``q`` (l,) Ljung-Box statistics N(N+2) Σ r²(τ)/(N-τ);
        ``p_value`` (l,) from χ²(max_lag); ``white`` (l,) bool, p_value > alpha.

    Examples
    --------
    >>> import numpy as np
    >>> r = np.random.default_rng(0).normal(size=(2000, 1))
    >>> bool(whiteness_test(r)["white"][0])
    True
    """
    e = as_matrix("residuals", residuals, allow_1d=True)
    n = e.shape[0]
    max_lag = _check_lag(max_lag, n)
    acf = np.array([_xcorr(e[:, j], e[:, j], max_lag) for j in range(e.shape[1])])
    taus = np.arange(1, max_lag + 1)
    q = n * (n + 2) * np.sum(acf[:, 1:] ** 2 / (n - taus), axis=1)
    p = stats.chi2.sf(q, max_lag)
    return {"acf": acf, "bound": float(stats.norm.ppf(1 - alpha / 2) / np.sqrt(n)), "q": q,
            "p_value": p, "white": p > alpha}


def cross_correlation_test(u, residuals, max_lag=25, alpha=0.05):
    """Input-residual cross-correlation test r_{εu}(τ), τ = 0..max_lag (future residual on
    past input), per (output, input) pair.

    Returns
    -------
    dict
        ``ccf`` (l, m, max_lag + 1); ``bound`` z/√N; ``q`` (l, m) portmanteau N Σ r²;
        ``p_value`` (l, m) from χ²(max_lag + 1); ``independent`` (l, m) bool.

    Examples
    --------
    >>> import numpy as np
    >>> g = np.random.default_rng(0)
    >>> bool(cross_correlation_test(g.normal(size=(2000, 1)), g.normal(size=(2000, 1)))[
    ...     "independent"][0, 0])
    True
    """
    u = as_matrix("u", u, allow_1d=True)
    e = as_matrix("residuals", residuals, allow_1d=True)
    if u.shape[0] != e.shape[0]:
        raise InputError(f"u and residuals must have the same number of samples, got "
                         f"{u.shape[0]} and {e.shape[0]}")
    n = e.shape[0]
    max_lag = _check_lag(max_lag, n)
    ccf = np.array([[_xcorr(e[:, i], u[:, j], max_lag) for j in range(u.shape[1])]
                    for i in range(e.shape[1])])
    q = n * np.sum(ccf**2, axis=2)
    p = stats.chi2.sf(q, max_lag + 1)
    return {"ccf": ccf, "bound": float(stats.norm.ppf(1 - alpha / 2) / np.sqrt(n)), "q": q,
            "p_value": p, "independent": p > alpha}
