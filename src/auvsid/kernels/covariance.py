"""Covariance of a least-squares / prediction-error estimate from its Jacobian and residuals.

At the minimiser θ̂ of V(θ) = ½ r(θ)^T r(θ) the first-order expansion of the normal
equations gives θ̂ − θ₀ ≈ −(J^T J)^{-1} J^T r, hence

    cov θ̂ ≈ (J^T J)^{-1} J^T E[r r^T] J (J^T J)^{-1}                       (1)

(Ljung 1999, *System Identification*, 2nd ed., §9.2–9.3, eqs. 9.17–9.18 and 9.29;
Pintelon & Schoukens 2012, *System Identification: A Frequency Domain Approach*, §7.4).
For white residuals E[r r^T] = σ² I and (1) reduces to the Gauss–Newton formula

    cov θ̂ = σ² (J^T J)^{-1},   σ² = r^T r / (N − p).                       (2)

Residuals of an output-error (simulation) fit are coloured; then the "sandwich" (1) is
evaluated with E[r r^T] replaced by the block-Toeplitz matrix of the residual
autocovariances Γ_τ = (1/N) Σ_k r(k+τ) r(k)^T, tapered by the Bartlett weights
w_τ = 1 − |τ|/(L+1), |τ| ≤ L (Newey & West 1987, *Econometrica* 55, 703–708): the taper
keeps the estimate positive semi-definite. The lag window L defaults to Andrews' (1991,
*Econometrica* 59, 817–858, eq. 6.4) AR(1) plug-in rule for the Bartlett kernel.

A rank-deficient J (parameters the data do not identify: an over-parametrised state-space
form, a basis function that is never excited) is handled on the identifiable subspace:
with J = U S V^T truncated at s_i > rcond · s_1, (J^T J)^+ = V_r S_r^{-2} V_r^T and the
covariance is zero along the null space V_0, which is reported.

docs/theory/uncertainty.md derives the formulas.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "andrews_lags",
    "fixed_b_critical_value",
    "gauss_newton_covariance",
    "least_squares_covariance",
    "residual_autocovariance",
]


def _fail(msg):
    # a plain ValueError (kernels import nothing from the package); InputError subclasses it
    raise ValueError(msg)


def residual_autocovariance(e, max_lag):
    """Biased residual autocovariances Γ_τ = (1/N) Σ_k e(k+τ) e(k)^T, τ = 0..max_lag.

    Parameters
    ----------
    e : ndarray, shape (N, l)
    max_lag : int

    Returns
    -------
    ndarray, shape (max_lag + 1, l, l)
        ``G[tau][i, j]`` = (1/N) Σ_k e_i(k+τ) e_j(k) (the biased estimator, whose sequence is
        positive semi-definite).
    """
    e = np.asarray(e, dtype=float)
    N = e.shape[0]
    L = int(min(max_lag, N - 1))
    G = np.empty((L + 1, e.shape[1], e.shape[1]))
    for tau in range(L + 1):
        G[tau] = e[tau:].T @ e[: N - tau] / N
    return G


def _lag_input(e, max_lag):
    """The residuals (N, l) as floats, N, and the lag rules' upper bound (default N // 4)."""
    e = np.asarray(e, dtype=float)
    N = e.shape[0]
    return e, N, (N // 4 if max_lag is None else int(max_lag))


def andrews_lags(e, *, max_lag=None):
    """Bartlett lag window L by Andrews' (1991, eq. 6.4) AR(1) plug-in rule.

    Each residual channel is fitted an AR(1) coefficient ρ_i; with
    α = Σ 4ρ_i² σ_i⁴ / ((1−ρ_i)⁶ (1+ρ_i)²) / Σ σ_i⁴ / (1−ρ_i)⁴ the bandwidth is
    S = 1.1447 (α N)^{1/3} and L = floor(S) (white residuals: L = 0 or 1).

    Parameters
    ----------
    e : ndarray, shape (N, l)
    max_lag : int, optional
        Upper bound (default N // 4).

    Returns
    -------
    int
    """
    e, N, cap = _lag_input(e, max_lag)
    num = den = 0.0
    for x in e.T:
        x0, x1 = x[:-1], x[1:]
        ss = float(x0 @ x0)
        if ss <= 0:
            continue
        rho = float(np.clip((x1 @ x0) / ss, -0.97, 0.97))
        s2 = float(np.mean((x1 - rho * x0) ** 2))
        num += 4 * rho**2 * s2**2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += s2**2 / (1 - rho) ** 4
    if den <= 0:
        return 0
    alpha = num / den
    return int(max(0, min(cap, np.floor(1.1447 * (alpha * N) ** (1.0 / 3.0)))))


def acf_crossing_lag(e, *, max_lag=None) -> int:
    """Lag window L at which every residual channel's autocorrelation has fallen into the
    white-noise band: the first τ with ρ̂_i(τ) < 2/√N for each channel i, the largest of them.

    Andrews' AR(1) rule (:func:`andrews_lags`) reads the decay from the lag-1 coefficient; a
    free run's output error under process noise is white measurement noise on top of a slowly
    varying response, whose lag-1 coefficient is small while the correlation persists over the
    system's time constants. This rule reads the decay from the autocorrelation itself
    (the Bartlett window then spans it; Newey & West 1987).

    Parameters
    ----------
    e : ndarray, shape (N, l)
    max_lag : int, optional
        Upper bound (default N // 4).

    Returns
    -------
    int

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> acf_crossing_lag(rng.standard_normal((4000, 2))) <= 2
    True
    """
    e, N, cap = _lag_input(e, max_lag)
    band = 2.0 / np.sqrt(N)
    L = 0
    for x in e.T:
        x = x - x.mean()
        d = float(x @ x)
        if d <= 0:
            continue
        f = np.fft.rfft(x, 2 * N)  # zero-padded: the linear, not circular, autocovariance
        acf = np.fft.irfft(f * np.conj(f), 2 * N)[: cap + 1] / d
        below = np.flatnonzero(acf < band)
        L = max(L, int(below[0]) if below.size else cap)
    return int(min(L, cap))


def fixed_b_critical_value(b):
    """Two-sided 95 % critical value of a t-statistic whose variance is a Bartlett-kernel
    Newey-West estimate with lag window L = b N, under fixed-b asymptotics.

    A Newey-West variance from one record is itself a random variable, and the more so the
    wider the window; with L a fixed fraction b of the N samples its limit is a functional of
    a Brownian bridge, not a constant, and the t-statistic's 97.5 % quantile is (Kiefer &
    Vogelsang 2005, *Econometric Theory* 21, 1130-1164, the Bartlett kernel's polynomial
    fitted to their simulated quantiles)

        cv(b) = 1.9600 + 2.9694 b + 0.4160 b^2 - 0.5324 b^3,   0 <= b <= 1,

    which is the normal 1.96 at b = 0.

    Parameters
    ----------
    b : float or ndarray
        Lag window as a fraction of the samples, in [0, 1].

    Returns
    -------
    float or ndarray
        cv(b), the same shape as ``b``.

    Examples
    --------
    >>> round(float(fixed_b_critical_value(0.0)), 4), round(float(fixed_b_critical_value(0.2)), 4)
    (1.96, 2.5663)
    """
    b = np.asarray(b, dtype=float)
    if not np.all(np.isfinite(b)) or np.any((b < 0.0) | (b > 1.0)):
        _fail(f"the fixed-b fraction must lie in [0, 1], got {b}")
    cv = 1.9600 + 2.9694 * b + 0.4160 * b**2 - 0.5324 * b**3  # Kiefer & Vogelsang (2005)
    return float(cv) if cv.ndim == 0 else cv


def _toeplitz_apply(Gam, G):
    """T G for the block-Toeplitz T[k, j] = w_(k-j) Γ_(k-j) (Γ_(-τ) = Γ_τ^T), Bartlett weights
    w_τ = 1 - |τ|/(L+1); G (N, l, q). Short windows loop over the lags, long ones convolve
    (overlap-add; the same sums)."""
    L = Gam.shape[0] - 1
    N, l, q = G.shape
    w = 1.0 - np.arange(L + 1) / (L + 1.0)  # Bartlett (Newey & West 1987)
    if l == 1 or L <= 8:
        TG = np.matmul(Gam[0], G)
        for tau in range(1, L + 1):
            TG[tau:] += np.matmul(w[tau] * Gam[tau], G[: N - tau])
            TG[: N - tau] += np.matmul(w[tau] * Gam[tau].T, G[tau:])
        if l > 1 or L <= 8:
            return TG
    from scipy.signal import oaconvolve

    TG = np.zeros_like(G)
    for i in range(l):
        for j in range(l):
            # c(τ) = w_τ Γ_τ[i, j] for τ >= 0, w_|τ| Γ_|τ|[j, i] for τ < 0; index τ + L
            c = np.r_[(w[:0:-1] * Gam[:0:-1, j, i]), w * Gam[:, i, j]]
            TG[:, i, :] += oaconvolve(G[:, j, :], c[:, None], mode="full", axes=0)[L:L + N]
    return TG


def gauss_newton_covariance(J, r, *, n_params=None, lags=None, rcond=1e-10, n_outputs=None):
    """Parameter covariance at a least-squares / prediction-error optimum.

    Parameters
    ----------
    J : ndarray, shape (n_residuals, p)
        Jacobian d r / d θ at the optimum (also accepted: shape (N, l, p) for residuals
        r of shape (N, l)).
    r : ndarray, shape (n_residuals,) or (N, l)
        Residual vector at the optimum. Several outputs are stacked sample-major,
        r = [r_1(0) .. r_l(0), r_1(1) .. r_l(1), ...]: give ``n_outputs`` (or r as an
        (N, l) array) so that the residual colour is estimated per sample.
    n_params : int, optional
        Number of estimated parameters for the degrees of freedom N − n_params of σ²
        (default: the numerical rank of J; give it when parameters were eliminated before J
        was formed, e.g. a profiled-out linear part).
    lags : int or None
        Residual-colour lag window L. 0: white residuals, cov = σ² (J^T J)^+ (eq. 2);
        L ≥ 1: the sandwich (eq. 1) with the Bartlett-tapered autocovariances Γ_τ,
        |τ| ≤ L (Newey & West 1987); None (default): L by :func:`andrews_lags` (0 for white
        residuals, when the result is eq. 2 up to the cross-output covariance).
    rcond : float
        Singular values of J below ``rcond * s_max`` span the unidentifiable directions.
    n_outputs : int, optional
        Number of residual channels l (default 1, or r.shape[1] for a 2-D r).

    Returns
    -------
    cov : ndarray, shape (p, p)
        Symmetric positive semi-definite; zero along ``info["null_space"]``.
    info : dict
        ``rank`` (int), ``null_space`` (ndarray (p, p − rank), orthonormal columns),
        ``sigma2`` (σ² = r^T r / dof), ``dof`` (n_residuals − n_params), ``lags`` (L used),
        ``method`` ("white" or "sandwich"), ``singular_values`` (p,), ``n_samples`` N,
        ``n_outputs`` l, ``residual_covariance`` (l, l) (Γ_0 with the dof correction),
        ``variance_inflation`` (trace ratio of the sandwich to the white formula, 1 for L = 0).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = np.c_[np.ones(200), rng.standard_normal(200)]
    >>> r = rng.standard_normal(200)
    >>> cov, info = gauss_newton_covariance(X, r, lags=0)
    >>> bool(np.allclose(cov, r @ r / 198 * np.linalg.inv(X.T @ X))), info["rank"]
    (True, 2)
    """
    J = np.asarray(J, dtype=float)
    r = np.asarray(r, dtype=float)
    if r.ndim == 2:
        if n_outputs is not None and int(n_outputs) != r.shape[1]:
            _fail(f"n_outputs={n_outputs} but r has {r.shape[1]} columns")
        n_outputs = r.shape[1]
        r = r.reshape(-1)
    elif r.ndim != 1:
        _fail(f"r must have shape (n_residuals,) or (N, l), got {r.shape}")
    if J.ndim == 3:
        J = J.reshape(J.shape[0] * J.shape[1], J.shape[2])
    if J.ndim != 2 or J.shape[0] != r.shape[0]:
        _fail(f"J must have shape (n_residuals, p) = ({r.shape[0]}, p), got {J.shape}")
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
        _fail("J or r contains NaN or inf")
    l = 1 if n_outputs is None else int(n_outputs)
    n_res, p = J.shape
    if l < 1 or n_res % l:
        _fail(f"{n_res} residuals are not a whole number of samples of {l} outputs")
    if p == 0:
        _fail("J has no columns (no parameters)")
    N = n_res // l
    if not float(rcond) > 0:
        _fail(f"rcond must be positive, got {rcond}")

    # J = Q R, R = U_R S V^T: the singular values and right vectors of J from the small R
    Rq = np.linalg.qr(J, mode="r") if n_res > p else J
    _, s, Vt = np.linalg.svd(Rq, full_matrices=True)
    s = np.r_[s, np.zeros(p - s.size)]
    rank = int(np.sum(s > float(rcond) * s[0])) if s[0] > 0 else 0
    if rank == 0:
        _fail("J is zero: no parameter is identifiable")
    Vr, sr = Vt[:rank].T, s[:rank]
    null = Vt[rank:].T
    k = rank if n_params is None else int(n_params)
    dof = n_res - k
    if dof <= 0:
        _fail(f"{n_res} residuals leave no degrees of freedom for {k} parameters")
    sigma2 = float(r @ r) / dof
    corr = n_res / dof  # dof correction of the biased autocovariances
    E = r.reshape(N, l)

    if lags is None:
        L = andrews_lags(E)
    else:
        L = int(lags)
        if L < 0:
            _fail(f"lags must be >= 0, got {lags}")
        L = min(L, N - 1)
    Gam = residual_autocovariance(E, L) * corr  # (L+1, l, l)

    white = sigma2 / sr**2  # eq. (2) in the reduced coordinates
    if L == 0 and (lags == 0 or l == 1):
        cov_red = np.diag(white)
        method = "white"
    else:
        # eq. (1): V_r S^-2 V_r^T (J^T T J) V_r S^-2 V_r^T with T block-Toeplitz:
        # T[k, j] = w_(k-j) Gamma_(k-j) (k >= j), its transpose above the diagonal
        G = J @ Vr  # = U_r S_r, (n_res, rank)
        TG = _toeplitz_apply(Gam, G.reshape(N, l, rank))
        meat = G.T @ TG.reshape(n_res, rank)
        meat = 0.5 * (meat + meat.T)
        cov_red = meat / sr[:, None] ** 2 / sr[None, :] ** 2
        method = "sandwich"
    cov = Vr @ cov_red @ Vr.T
    cov = 0.5 * (cov + cov.T)
    infl = float(np.trace(cov_red) / np.sum(white)) if method == "sandwich" else 1.0
    info = {"rank": rank, "null_space": null, "sigma2": sigma2, "dof": int(dof), "lags": L,
            "method": method, "singular_values": s, "n_samples": N, "n_outputs": l,
            "residual_covariance": Gam[0], "variance_inflation": infl}
    return cov, info


def least_squares_covariance(R, reg, tgt, theta, n_rows, *, n_fixed=0, regressor_means=None,
                             rcond=1e-10):
    """Covariance of a multi-output least-squares estimate read from an R factor.

    For Y = X Θ + E with rows of E independent, zero mean and covariance Σ (the same
    regressors for every output, so least squares is also the GLS estimate),
    cov vec(Θ) = Σ ⊗ (X^T X)^{-1} (Ljung 1999, §7.3 and eq. 9.28) with
    Σ = Ê^T Ê / (n_rows − d − n_fixed). Every Gram matrix is read from R, the triangular
    factor of the data [.., X, .., Y, ..] (R^T R is their Gram matrix), so the data need
    not be kept.

    Parameters
    ----------
    R : ndarray, shape (n_r, n_cols)
        R factor of the (centred) data matrix.
    reg, tgt : index arrays
        Columns of R holding the regressors (d) and the targets (l).
    theta : ndarray, shape (d, l)
        The estimate (columns: one output each).
    n_rows : int
        Number of data rows behind R.
    n_fixed : int
        Further parameters fitted along (not counting the intercept of ``regressor_means``).
    regressor_means : ndarray, shape (d,), optional
        When R is the factor of the centred data (an intercept c = ȳ − x̄^T Θ projected out),
        the regressors' means x̄: the intercept is then included, with
        var ĉ = Σ (1/n + x̄^T P x̄) and cov(Θ, ĉ) = −Σ P x̄ (P = (X_c^T X_c)^{-1}).
    rcond : float
        Cut-off of the pseudo-inverse of X^T X (relative to its largest eigenvalue).

    Returns
    -------
    cov : ndarray, shape (l d, l d), or (l (d + 1), l (d + 1)) with ``regressor_means``
        Of vec(Θ) = [Θ[:, 0]; Θ[:, 1]; ...] (column-stacked: output-major); with
        ``regressor_means`` of [Θ[:, 0]; c_0; Θ[:, 1]; c_1; ...].
    sigma : ndarray, shape (l, l)
        Residual covariance Σ.
    dof : int
    """
    R = np.asarray(R, dtype=float)
    X = R[:, reg]
    E = R[:, tgt] - X @ np.asarray(theta, dtype=float)
    d = X.shape[1]
    n_fixed = int(n_fixed) + (regressor_means is not None)
    dof = int(n_rows) - d - n_fixed
    if dof <= 0:
        _fail(f"{n_rows} rows leave no degrees of freedom for {d + n_fixed} parameters")
    sigma = E.T @ E / dof
    P = np.linalg.pinv(X.T @ X, rcond=rcond, hermitian=True)
    if regressor_means is not None:
        xb = np.asarray(regressor_means, dtype=float).reshape(d)
        Px = P @ xb
        P = np.block([[P, -Px[:, None]], [-Px[None, :], 1.0 / int(n_rows) + xb @ Px]])
    cov = np.kron(0.5 * (sigma + sigma.T), 0.5 * (P + P.T))
    return cov, sigma, dof
