"""Polynomial NARX: the term library, the regressors and the free run, one kernel each.

A nonlinear ARX model in scaled signals z = (y - ȳ)/s_y, w = (u - ū)/s_u
(Billings 2013, *Nonlinear System Identification: NARMAX Methods*, ch. 2; Ljung 1999, §5.4):

    z(k) = Θᵀ φ(ρ(k)),
    ρ(k) = [z(k-1), ..., z(k-na), w(k-nk), ..., w(k-nk-nb+1)]   (n_reg = l na + m nb),
    φ_t(ρ) = ∏_j ρ_j^{P_tj} |ρ_j|^{Q_tj}                        (one row t of P, Q per term),

so a constant is the all-zero row, a linear term a single 1 in P, y³ a 3, and the
sign-preserving quadratic |r| r (the cross-flow drag of ship and AUV hulls) P = Q = 1.
A NARX with feedback terms of the output is the input-output form of the Hammerstein model
with nonlinear output feedback (Yan et al. 2014, eq. 1) with a polynomial instead of a
trigonometric basis: polynomial terms extrapolate beyond the identification range as the
physics they stand for (the Silverbox's cubic spring) does, where a periodic basis must be
clipped.

The state of the free run at sample k is the past it needs,
x(k) = [z(k-1), ..., z(k-na), w(k-1), ..., w(k-d)] with d = nk + nb - 1 (d = 0: none).

Nothing here imports from the rest of :mod:`auvsid` except the optional-numba shim.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from auvsid._numba import njit

__all__ = [
    "narx_free_run",
    "narx_free_run_sensitivity",
    "narx_regressors",
    "narx_term_matrix",
    "narx_terms",
    "term_names",
]


def narx_term_matrix(l, m, na, nb, degree=1, nonlinear_lags=1, cross=False,
                     abs_terms=False, input_degree=1):
    """Exponent matrices (P, Q) of the term library, shape (n_terms, l na + m nb) each.

    Terms, in this order: the constant; every regressor (linear ARX part); for each output
    channel and output lag i <= ``nonlinear_lags``: z^p, p = 2..``degree``, and with
    ``abs_terms`` the sign-preserving |z| z; for each input channel at its first tap:
    w^p, p = 2..``input_degree`` and (with ``abs_terms``) |w| w; with ``cross``, the
    products of two distinct "first-lag" signals s = [z(k-1), w(k-nk)] (s_i s_j) and, when
    ``degree >= 3``, s_i² s_j (i != j) and with ``abs_terms`` |s_i| s_j.

    Parameters
    ----------
    l, m : int
        Outputs, inputs.
    na, nb : int
        Output lags (>= 1) and input taps (>= 0).
    degree, input_degree : int
        Largest power of an output (input) channel.
    nonlinear_lags : int
        Output lags that get nonlinear terms (1..na).
    cross, abs_terms : bool

    Returns
    -------
    P, Q : ndarray of int64, shape (n_terms, n_reg)

    Examples
    --------
    >>> P, Q = narx_term_matrix(1, 1, 2, 1, degree=3)
    >>> P.tolist()
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0], [3, 0, 0]]
    """
    n_reg = l * na + m * nb
    rows: list[tuple[np.ndarray, np.ndarray]] = []

    def add(p, q=None):
        rows.append((p, np.zeros(n_reg, dtype=np.int64) if q is None else q))

    def unit(j, power=1):
        e = np.zeros(n_reg, dtype=np.int64)
        e[j] = power
        return e

    add(np.zeros(n_reg, dtype=np.int64))
    for j in range(n_reg):
        add(unit(j))
    for i in range(min(nonlinear_lags, na)):
        for c in range(l):
            j = i * l + c
            for p in range(2, degree + 1):
                add(unit(j, p))
            if abs_terms:
                add(unit(j), unit(j))
    for c in range(m if nb > 0 else 0):
        j = l * na + c
        for p in range(2, input_degree + 1):
            add(unit(j, p))
        if abs_terms:
            add(unit(j), unit(j))
    if cross:
        first = list(range(l)) + ([l * na + c for c in range(m)] if nb > 0 else [])
        for a, b in combinations(first, 2):
            add(unit(a) + unit(b))
        if degree >= 3:
            for a in first:
                for b in first:
                    if a != b:
                        add(unit(a, 2) + unit(b))
        if abs_terms:
            for a in first:
                for b in first:
                    if a != b:
                        add(unit(b), unit(a))  # |s_a| s_b (|v| r, |r| v: drag couplings)
    P = np.array([p for p, _ in rows], dtype=np.int64)
    Q = np.array([q for _, q in rows], dtype=np.int64)
    return P, Q


def term_names(P, Q, names):
    """Readable names of the terms, e.g. ``"1"``, ``"y(k-1)^3"``, ``"|r(k-1)|*r(k-1)"``.

    ``names`` (n_reg,) are the regressors' names.

    >>> P, Q = narx_term_matrix(1, 1, 1, 1, degree=2, abs_terms=True)
    >>> term_names(P, Q, ["y(k-1)", "u(k)"])
    ['1', 'y(k-1)', 'u(k)', 'y(k-1)^2', '|y(k-1)|*y(k-1)', '|u(k)|*u(k)']
    """
    out = []
    for p, q in zip(P, Q, strict=True):
        parts = []
        for j in np.flatnonzero((p != 0) | (q != 0)):
            if q[j]:
                parts.append(f"|{names[j]}|" + (f"^{q[j]}" if q[j] > 1 else ""))
            if p[j]:
                parts.append(names[j] + (f"^{p[j]}" if p[j] > 1 else ""))
        out.append("*".join(parts) if parts else "1")
    return out


@njit
def narx_terms(rho, P, Q, out):
    """φ_t(ρ) = ∏_j ρ_j^{P_tj} |ρ_j|^{Q_tj} for one regressor vector ρ (n_reg,) into out."""
    n_terms, n_reg = P.shape
    for t in range(n_terms):
        v = 1.0
        for j in range(n_reg):
            p = P[t, j]
            q = Q[t, j]
            if p:
                v *= rho[j] ** p
            if q:
                v *= abs(rho[j]) ** q
        out[t] = v


def narx_regressors(z, w, na, nb, nk):
    """One-step regressors ρ(k) of one experiment, for k = k0 .. N-1.

    Parameters
    ----------
    z : ndarray, shape (N, l)
        Scaled outputs.
    w : ndarray, shape (N, m)
        Scaled inputs.
    na, nb, nk : int

    Returns
    -------
    R : ndarray, shape (N - k0, l na + m nb)
    k0 : int
        First sample with a complete past, max(na, nk + nb - 1).

    Examples
    --------
    >>> R, k0 = narx_regressors(np.arange(4.0)[:, None], 10 + np.arange(4.0)[:, None], 1, 1, 0)
    >>> k0, R.tolist()
    (1, [[0.0, 11.0], [1.0, 12.0], [2.0, 13.0]])
    """
    N, l = z.shape
    m = w.shape[1]
    k0 = max(na, nk + nb - 1, 0)
    cols = [z[k0 - i:N - i] for i in range(1, na + 1)]
    cols += [w[k0 - nk - j:N - nk - j] for j in range(nb)]
    R = np.hstack(cols) if cols else np.zeros((N - k0, 0))
    return R.reshape(N - k0, l * na + m * nb), k0


@njit(inline="always")
def _regressors(rho, zp, wp, w, k, n_out, nb, nk):
    """ρ(k) = [z(k-1), ..., z(k-na), w(k-nk), ..., w(k-nk-nb+1)] from the past zp, wp."""
    m = w.shape[1]
    rho[:n_out] = zp
    for j in range(nb):
        lag = nk + j          # w(k - lag)
        for c in range(m):
            rho[n_out + j * m + c] = w[k, c] if lag == 0 else wp[(lag - 1) * m + c]


@njit(inline="always")
def _output_step(Theta, P, Q, rho, phi, limit, Z, k):
    """Z[k] = Θᵀ φ(ρ(k)); on a non-finite output or |z| > limit the row is NaN and the
    step returns True (the run's guard stop)."""
    n_terms, l = Theta.shape
    narx_terms(rho, P, Q, phi)
    bad = False
    for c in range(l):
        acc = 0.0
        for t in range(n_terms):
            acc += Theta[t, c] * phi[t]
        if not np.isfinite(acc) or abs(acc) > limit[c]:
            bad = True
        Z[k, c] = acc
    if bad:
        for c in range(l):
            Z[k, c] = np.nan
    return bad


@njit(inline="always")
def _shift_inputs(wp, w, k, d):
    """Shift the input past: wp = [w(k), w(k-1), ..., w(k-d+1)]."""
    m = w.shape[1]
    if d > 0:
        for i in range(m * (d - 1) - 1, -1, -1):
            wp[i + m] = wp[i]
        for c in range(m):
            wp[c] = w[k, c]


@njit
def narx_free_run(Theta, P, Q, na, nb, nk, w, x0, z_head, limit):
    """Free run z(k) = Θᵀ φ(ρ(k)) from the past x0, the first samples forced to z_head.

    Parameters
    ----------
    Theta : ndarray, shape (n_terms, l)
    P, Q : ndarray of int64, shape (n_terms, n_reg)
    na, nb, nk : int
    w : ndarray, shape (N, m)
        Scaled inputs.
    x0 : ndarray, shape (l na + m d,)
        The past at sample 0: [z(-1), ..., z(-na), w(-1), ..., w(-d)], d = nk + nb - 1.
    z_head : ndarray, shape (n_head, l)
        Measured (scaled) outputs of the first n_head samples, used instead of the model's
        (n_head = 0: a free run from x0).
    limit : ndarray, shape (l,)
        The run stops at the first sample with a non-finite output or |z| > limit.

    Returns
    -------
    Z : ndarray, shape (N, l)
        Scaled outputs, NaN from the stop sample on.
    stop : int
        First bad sample, or -1.
    x_end : ndarray, shape (l na + m d,)
        The past after the last computed sample.

    Examples
    --------
    >>> P, Q = narx_term_matrix(1, 1, 1, 1)           # z(k) = θ0 + θ1 z(k-1) + θ2 w(k)
    >>> Th = np.array([[0.0], [0.5], [1.0]])
    >>> Z, stop, x = narx_free_run(Th, P, Q, 1, 1, 0, np.ones((3, 1)), np.zeros(1),
    ...                            np.zeros((0, 1)), np.full(1, np.inf))
    >>> Z.ravel().tolist(), stop, x.tolist()
    ([1.0, 1.5, 1.75], -1, [1.75])
    """
    N, m = w.shape
    n_terms, l = Theta.shape
    d = max(nk + nb - 1, 0)
    n_reg = l * na + m * nb
    zp = x0[: l * na].copy()          # z(k-1), ..., z(k-na)
    wp = x0[l * na: l * na + m * d].copy()   # w(k-1), ..., w(k-d)
    Z = np.full((N, l), np.nan)
    rho = np.empty(n_reg)
    phi = np.empty(n_terms)
    stop = -1
    n_head = z_head.shape[0]
    for k in range(N):
        _regressors(rho, zp, wp, w, k, l * na, nb, nk)
        if k < n_head:
            for c in range(l):
                Z[k, c] = z_head[k, c]
        elif _output_step(Theta, P, Q, rho, phi, limit, Z, k):
            stop = k
            break
        # shift the past: x(k+1) = [z(k), z(k-1), ..., w(k), w(k-1), ...]
        for i in range(l * (na - 1) - 1, -1, -1):
            zp[i + l] = zp[i]
        for c in range(l):
            zp[c] = Z[k, c]
        _shift_inputs(wp, w, k, d)
    x_end = np.concatenate((zp, wp))
    return Z, stop, x_end


@njit
def narx_free_run_sensitivity(Theta, P, Q, na, nb, nk, w, x0, z_head, limit, free):
    """Free run (as :func:`narx_free_run`) and its forward sensitivities dẑ(k)/dθ.

    θ are the coefficients ``Theta.ravel()[free]`` (C order: entry t l + c is Θ[t, c]).
    Differentiating z(k) = Θᵀ φ(ρ(k)) along the run (the model's own lagged outputs are in
    ρ; the measured head, the initial past and the inputs do not depend on θ):

        ∂z_c(k)/∂Θ[t, c'] = δ_cc' φ_t(ρ(k)) + Σ_j G_cj(k) ∂ρ_j(k)/∂Θ[t, c'],
        G_cj(k) = Σ_t Θ[t, c] ∂φ_t/∂ρ_j (ρ(k)),
        ∂φ_t/∂ρ_j = (P_tj + Q_tj) ρ_j^(P_tj - 1) |ρ_j|^Q_tj ∏_(i≠j) ρ_i^P_ti |ρ_i|^Q_ti,

    with ∂ρ(k)/∂θ the sensitivities of z(k-1), ..., z(k-na) (zero for the head samples and
    for the input regressors): the forward sensitivity recursion of an output-error model
    (Ljung 1999, §10.3, eq. 10.54; Paduart et al. 2010 for polynomial models). At and after
    a guard stop the residual is a constant, so its rows are zero.

    Parameters
    ----------
    Theta, P, Q, na, nb, nk, w, x0, z_head, limit
        As :func:`narx_free_run`.
    free : ndarray of int64, shape (n_free,)
        Indices into ``Theta.ravel()`` of the coefficients to differentiate by.

    Returns
    -------
    Z : ndarray, shape (N, l)
    stop : int
    S : ndarray, shape (N, l, n_free)
        S[k, c, i] = ∂z_c(k)/∂θ_i (zero from the stop sample on).

    Examples
    --------
    >>> P, Q = narx_term_matrix(1, 1, 1, 1)           # z(k) = θ0 + θ1 z(k-1) + θ2 w(k)
    >>> Th = np.array([[0.0], [0.5], [1.0]])
    >>> Z, stop, S = narx_free_run_sensitivity(Th, P, Q, 1, 1, 0, np.ones((3, 1)),
    ...     np.zeros(1), np.zeros((0, 1)), np.full(1, np.inf), np.arange(3))
    >>> S[:, 0, 1].tolist()                            # ∂z/∂θ1 = z(k-1) + θ1 ∂z(k-1)/∂θ1
    [0.0, 1.0, 2.0]
    """
    N, m = w.shape
    n_terms, l = Theta.shape
    d = max(nk + nb - 1, 0)
    n_reg = l * na + m * nb
    n_out = l * na
    n_free = free.shape[0]
    zp = x0[:n_out].copy()                   # z(k-1), ..., z(k-na)
    wp = x0[n_out: n_out + m * d].copy()     # w(k-1), ..., w(k-d)
    Sp = np.zeros((n_out, n_free))           # ∂[z(k-1), ..., z(k-na)]/∂θ
    Z = np.full((N, l), np.nan)
    S = np.zeros((N, l, n_free))
    rho = np.empty(n_reg)
    phi = np.empty(n_terms)
    dphi = np.empty((n_terms, n_out))        # ∂φ_t/∂ρ_j, output regressors only
    G = np.empty((l, n_out))
    stop = -1
    n_head = z_head.shape[0]
    for k in range(N):
        _regressors(rho, zp, wp, w, k, n_out, nb, nk)
        if k < n_head:
            for c in range(l):
                Z[k, c] = z_head[k, c]
            # a measured sample: its sensitivity is zero (S[k] stays 0)
        else:
            if _output_step(Theta, P, Q, rho, phi, limit, Z, k):
                stop = k
                break
            # ∂φ_t/∂ρ_j: the j-th factor differentiated, the others kept
            for t in range(n_terms):
                for j in range(n_out):
                    p = P[t, j]
                    q = Q[t, j]
                    if p == 0 and q == 0:
                        dphi[t, j] = 0.0
                        continue
                    x = rho[j]
                    if p > 0:   # d/dx x^p |x|^q = (p + q) x^(p-1) |x|^q
                        v = (p + q) * x ** (p - 1) * abs(x) ** q
                    else:       # d/dx |x|^q = q |x|^(q-1) sign(x)
                        v = q * abs(x) ** (q - 1) * np.sign(x)
                    for i in range(n_reg):
                        if i != j:
                            if P[t, i]:
                                v *= rho[i] ** P[t, i]
                            if Q[t, i]:
                                v *= abs(rho[i]) ** Q[t, i]
                    dphi[t, j] = v
            # G = Θᵀ ∂φ/∂ρ (l, n_out)
            for c in range(l):
                for j in range(n_out):
                    acc = 0.0
                    for t in range(n_terms):
                        acc += Theta[t, c] * dphi[t, j]
                    G[c, j] = acc
            # S(k) = G Sρ(k) + the direct term φ_t at (t, c)
            for c in range(l):
                for i in range(n_free):
                    acc = 0.0
                    for j in range(n_out):
                        acc += G[c, j] * Sp[j, i]
                    S[k, c, i] = acc
            for i in range(n_free):
                t = free[i] // l
                c = free[i] - t * l
                S[k, c, i] += phi[t]
        # shift the past and its sensitivity: x(k+1) = [z(k), z(k-1), ...]
        for i in range(l * (na - 1) - 1, -1, -1):
            zp[i + l] = zp[i]
            for f in range(n_free):
                Sp[i + l, f] = Sp[i, f]
        for c in range(l):
            zp[c] = Z[k, c]
            for f in range(n_free):
                Sp[c, f] = S[k, c, f]
        _shift_inputs(wp, w, k, d)
    return Z, stop, S
