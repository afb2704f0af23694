"""Kernels of the polynomial families ARX, ARMAX, OE and BJ (docs/theory/polynomial.md).

One output i of the general family (Ljung 1999, eq. 4.33):

    A(q) y(k) = Σ_j B_j(q)/F_j(q) u_j(k - nk_j) + C(q)/D(q) e(k)

with monic A, C, D, F_j (A(q) = 1 + a_1 q^-1 + ... + a_na q^-na) and B_j(q) = b_j0 + ... +
b_j,nb-1 q^-(nb-1).  The one-step predictor error is computed by the recursion
(Ljung 1999, eqs. 4.34-4.35, 10.54-10.55)

    w_j(k) = B_j u_j(k - nk_j) - Σ_l f_jl w_j(k-l)          (w_j = B_j/F_j u_j)
    v(k)   = A y(k) - Σ_j w_j(k)                             (v = A y - Σ B_j/F_j u_j)
    e(k)   = v(k) + Σ_i d_i v(k-i) - Σ_i c_i e(k-i)          (C e = D v)

and its Jacobian ∂e/∂θ by differentiating the same recursion (the gradient filters of Ljung
1999, eqs. 10.52-10.57: ψ_a = D/C y(k-i), ψ_b = -D/(C F) u(k-nk-l), ψ_f = D/(C F) w(k-l),
ψ_c = -1/C e(k-i), ψ_d = 1/C v(k-i), signs for ∂e/∂θ), so that the derivative is exact for
the initial conditions used.  Two initial conditions:

- ``measured=False`` ("zero"): every signal before sample 0 is zero (the record starts at
  rest, MATLAB's ``InitialCondition = 'zero'``);
- ``measured=True``: the predictor starts at k0 = the largest lag, e(k) = 0 for k < k0, and
  with one input w(k) = y(k) (the model output starts at the measured output) and
  v(k) = 0 there; with several inputs and F the split of y among the w_j is not
  determined, and the zero convention is used for w_j.

In both the criterion counts the residuals from k0 on.

The ARX regression (:func:`arx_regressors`) and the state-space realisations used for free
runs (:func:`observer_realisation`) are small NumPy functions.
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit

__all__ = [
    "arx_regressors",
    "information_criterion",
    "max_lag",
    "observer_realisation",
    "pem_residuals",
    "poly_filter_residuals",
    "reflect_unstable",
    "siso_realisation",
    "solve_least_squares",
]


def max_lag(na, nb, nk, nc=0, nd=0, nf=0) -> int:
    """k0 = max(na, nk_j + nb - 1, nc, nd, nf): the first sample with the whole past.

    >>> max_lag(2, 3, np.array([1]), 1)
    3
    """
    nk = np.atleast_1d(np.asarray(nk, dtype=np.int64))
    inp = int(np.max(nk)) + int(nb) - 1 if nb > 0 and nk.size else 0
    return int(max(na, inp, nc, nd, nf, 0))


def solve_least_squares(Phi, T, rcond=1e-12):
    """argmin ‖Φ Θ - T‖ by a Householder QR of Φ (never the normal equations).

    A rank-deficient Φ (|R_ii| < rcond max|R_ii|) falls back to the SVD solution.

    Parameters
    ----------
    Phi : ndarray, shape (n_rows, p)
    T : ndarray, shape (n_rows, l)

    Returns
    -------
    Theta : ndarray, shape (p, l);  R : ndarray, shape (p, p) (the triangular factor)

    >>> Phi = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    >>> Theta, _ = solve_least_squares(Phi, Phi @ np.array([[1.0], [-1.0]]))
    >>> Theta.round(12).ravel().tolist()
    [1.0, -1.0]
    """
    from scipy.linalg import qr, solve_triangular

    Q, R = qr(Phi, mode="economic")
    dg = np.abs(np.diag(R))
    if dg.size and dg.min() > rcond * dg.max():
        return solve_triangular(R, Q.T @ T), R
    return np.linalg.lstsq(Phi, T, rcond=None)[0], R


def arx_regressors(y, u, na, nb, nk, k0=None):
    """ARX regressor rows φ(k) for k = k0..N-1 (Ljung 1999, eq. 4.11), MIMO.

    φ(k) = [-y(k-1)ᵀ, ..., -y(k-na)ᵀ, u_1(k-nk_1), ..., u_1(k-nk_1-nb+1), u_2(...), ...]
    (outputs blocked by lag, inputs blocked by channel).

    Parameters
    ----------
    y : ndarray, shape (N, l)
    u : ndarray, shape (N, m)
    na, nb : int
    nk : ndarray of int, shape (m,)
    k0 : int, optional
        First row (default :func:`max_lag`).

    Returns
    -------
    Phi : ndarray, shape (N - k0, l na + m nb);  k0 : int

    >>> y = np.arange(5.0)[:, None]; u = 10 + np.arange(5.0)[:, None]
    >>> arx_regressors(y, u, 1, 2, np.array([1]))[0].tolist()
    [[-1.0, 11.0, 10.0], [-2.0, 12.0, 11.0], [-3.0, 13.0, 12.0]]
    """
    N, l = y.shape
    m = u.shape[1]
    if k0 is None:
        k0 = max_lag(na, nb, nk)
    rows = N - k0
    Phi = np.empty((rows, l * na + m * nb))
    for i in range(1, na + 1):
        Phi[:, (i - 1) * l: i * l] = -y[k0 - i: N - i]
    c = l * na
    for j in range(m):
        for t in range(nb):
            lag = int(nk[j]) + t
            Phi[:, c] = u[k0 - lag: N - lag, j]
            c += 1
    return Phi, int(k0)


@njit(cache=True)
def pem_residuals(y, u, a, b, nk, f, c, d, k0, measured, jac):
    """Prediction errors e (N,) of one output and, with ``jac``, ∂e/∂θ (N, p).

    θ = [a (na), b (m nb, channel-major), c (nc), d (nd), f (m nf, channel-major)]
    (the order of the parameter vector of :mod:`auvsid.identify.polynomial`).

    Parameters
    ----------
    y : ndarray, shape (N,)
    u : ndarray, shape (N, m)
    a : ndarray, shape (na,)
    b : ndarray, shape (m, nb)
    nk : ndarray of int64, shape (m,)
    f : ndarray, shape (m, nf)
    c : ndarray, shape (nc,)
    d : ndarray, shape (nd,)
    k0 : int
        First sample of the criterion (:func:`max_lag`).
    measured : bool
        Initial conditions (module docstring).
    jac : bool

    Returns
    -------
    e : ndarray, shape (N,);  w : ndarray, shape (N, m);  v : ndarray, shape (N,)
    J : ndarray, shape (N, p) (zeros of shape (N, 0) without ``jac``)
    """
    N = y.shape[0]
    m = u.shape[1]
    na = a.shape[0]
    nb = b.shape[1]
    nc = c.shape[0]
    nd = d.shape[0]
    nf = f.shape[1]
    ob = na
    oc = ob + m * nb
    od = oc + nc
    of = od + nd
    p = of + m * nf
    if not jac:
        p = 0
    e = np.zeros(N)
    w = np.zeros((N, m))
    v = np.zeros(N)
    # derivatives of w_j only depend on that channel's b and f: (N, m, nb + nf)
    dw = np.zeros((N, m, nb + nf)) if jac else np.zeros((1, 1, 1))
    dv = np.zeros((N, p))
    de = np.zeros((N, p))
    for k in range(N):
        head = measured and k < k0
        if head and m == 1 and nf > 0:
            w[k, 0] = y[k]  # the model output starts at the measured output
            continue  # v(k) = e(k) = 0 and their derivatives 0
        # w_j = B_j/F_j u_j
        for j in range(m):
            s = 0.0
            for t in range(nb):
                kk = k - nk[j] - t
                if kk >= 0:
                    s += b[j, t] * u[kk, j]
            for t in range(1, nf + 1):
                if k - t >= 0:
                    s -= f[j, t - 1] * w[k - t, j]
            w[k, j] = s
            if jac:
                for t in range(nb):
                    kk = k - nk[j] - t
                    g = u[kk, j] if kk >= 0 else 0.0
                    for r in range(1, nf + 1):
                        if k - r >= 0:
                            g -= f[j, r - 1] * dw[k - r, j, t]
                    dw[k, j, t] = g
                for t in range(nf):
                    g = -w[k - t - 1, j] if k - t - 1 >= 0 else 0.0
                    for r in range(1, nf + 1):
                        if k - r >= 0:
                            g -= f[j, r - 1] * dw[k - r, j, nb + t]
                    dw[k, j, nb + t] = g
        if head:
            continue  # v(k) = e(k) = 0 before k0
        # v = A y - Σ w_j
        s = y[k]
        for i in range(1, na + 1):
            if k - i >= 0:
                s += a[i - 1] * y[k - i]
        for j in range(m):
            s -= w[k, j]
        v[k] = s
        # e = D/C v
        s = v[k]
        for i in range(1, nd + 1):
            if k - i >= 0:
                s += d[i - 1] * v[k - i]
        for i in range(1, nc + 1):
            if k - i >= 0:
                s -= c[i - 1] * e[k - i]
        e[k] = s
        if jac:
            for i in range(na):
                dv[k, i] = y[k - i - 1] if k - i - 1 >= 0 else 0.0
            for j in range(m):
                for t in range(nb):
                    dv[k, ob + j * nb + t] = -dw[k, j, t]
                for t in range(nf):
                    dv[k, of + j * nf + t] = -dw[k, j, nb + t]
            for q in range(p):
                g = dv[k, q]
                for i in range(1, nd + 1):
                    if k - i >= 0:
                        g += d[i - 1] * dv[k - i, q]
                for i in range(1, nc + 1):
                    if k - i >= 0:
                        g -= c[i - 1] * de[k - i, q]
                de[k, q] = g
            for i in range(nc):
                if k - i - 1 >= 0:
                    de[k, oc + i] -= e[k - i - 1]
            for i in range(nd):
                if k - i - 1 >= 0:
                    de[k, od + i] += v[k - i - 1]
    return e, w, v, de


def poly_filter_residuals(y, u, a, b, nk, f, c, d):
    """The prediction errors of :func:`pem_residuals` (zero initial conditions) by
    ``scipy.signal.lfilter`` (an independent route: e = D/C (A y - Σ_j B_j/F_j u_j))."""
    from scipy.signal import lfilter

    N, m = u.shape
    v = lfilter(np.r_[1.0, a], [1.0], y)
    for j in range(m):
        num = np.r_[np.zeros(int(nk[j])), b[j]]
        v = v - lfilter(num, np.r_[1.0, f[j]], u[:, j])
    return lfilter(np.r_[1.0, d], np.r_[1.0, c], v)


def reflect_unstable(p, radius=1.0):
    """Monic polynomial [1, p_1, ...] with its roots outside ``radius`` reflected inside
    (z -> 1/conj(z)); returns the new p_1.. (the spectral factor with the same spectrum up to
    a gain, used to make a start C, D or F stable; Söderström & Stoica 1989, §6.4).

    >>> reflect_unstable(np.array([-2.0])).tolist()
    [-0.5]
    """
    p = np.asarray(p, dtype=float)
    if p.size == 0:
        return p.copy()
    r = np.roots(np.r_[1.0, p])
    bad = np.abs(r) >= radius
    if not bad.any():
        return p.copy()
    r[bad] = 1.0 / np.conj(r[bad])
    r[bad] *= np.minimum(1.0, 0.99 / np.abs(r[bad]))
    return np.real(np.poly(r))[1:]


def is_stable_poly(p, radius=1.0) -> bool:
    """All roots of the monic [1, p] strictly inside ``radius``."""
    p = np.asarray(p, dtype=float)
    return p.size == 0 or bool(np.all(np.abs(np.roots(np.r_[1.0, p])) < radius))


def observer_realisation(A, B):
    """State-space (Φ, Γ, H, Dd) of the MIMO difference equation (observer form)

        y(k) + A_1 y(k-1) + ... + A_n y(k-n) = B_0 u(k) + B_1 u(k-1) + ... + B_n u(k-n)

    (Kailath 1980, §6.4): x ∈ R^{l n}, y = x_1 + B_0 u, x_i(k+1) = x_{i+1}(k) - A_i x_1(k) +
    (B_i - A_i B_0) u(k).

    Parameters
    ----------
    A : ndarray, shape (n + 1, l, l)
        A_0 = I first.
    B : ndarray, shape (n + 1, l, m)

    Returns
    -------
    Phi (l n, l n), Gamma (l n, m), H (l, l n), Dd (l, m)

    >>> Phi, G, H, D = observer_realisation(np.array([[[1.0]], [[-0.5]]]),
    ...                                     np.array([[[0.0]], [[2.0]]]))
    >>> Phi.tolist(), G.tolist(), H.tolist(), D.tolist()
    ([[0.5]], [[2.0]], [[1.0]], [[0.0]])
    """
    n = A.shape[0] - 1
    l, m = B.shape[1], B.shape[2]
    B0 = B[0]
    Phi = np.zeros((l * n, l * n))
    Gam = np.zeros((l * n, m))
    for i in range(1, n + 1):
        Phi[(i - 1) * l: i * l, :l] = -A[i]
        if i < n:
            Phi[(i - 1) * l: i * l, i * l: (i + 1) * l] = np.eye(l)
        Gam[(i - 1) * l: i * l] = B[i] - A[i] @ B0
    H = np.zeros((l, l * n))
    if n:
        H[:, :l] = np.eye(l)
    return Phi, Gam, H, B0.copy()


def siso_realisation(num, den):
    """Observer-form realisation of num(q^-1)/den(q^-1) (both in powers of q^-1, den monic).

    Returns (Phi (n, n), Gamma (n,), H (n,), d) with n = max(len(num), len(den)) - 1.

    >>> Phi, G, H, d = siso_realisation(np.array([0.0, 1.0]), np.array([1.0, -0.9]))
    >>> Phi.tolist(), G.tolist(), H.tolist(), d
    ([[0.9]], [1.0], [1.0], 0.0)
    """
    n = max(len(num), len(den)) - 1
    A = np.zeros((n + 1, 1, 1))
    B = np.zeros((n + 1, 1, 1))
    A[: len(den), 0, 0] = den
    B[: len(num), 0, 0] = num
    Phi, G, H, D = observer_realisation(A, B)
    return Phi, G[:, 0], H[0], float(D[0, 0])


def information_criterion(kind, n_samples, n_params, V):
    """AIC, AICc, BIC or FPE of a fit with loss V = det of the residual covariance (the mean
    squared residual for one output) (Akaike 1974; Ljung 1999, §16.4, eqs. 16.33-16.35).

    AIC = N log V + 2 p;  AICc = AIC + 2 p (p + 1)/(N - p - 1);  BIC = N log V + p log N;
    FPE = V (1 + p/N)/(1 - p/N) (compared on a log scale: N log FPE).

    >>> round(information_criterion("aic", 100, 2, 1.0), 12)
    4.0
    """
    return float(_criterion(kind, float(n_samples), float(n_params), V))


def _criterion(kind, N, p, V):
    logv = np.log(V) if V > 0 else -np.inf
    if kind == "aic":
        return N * logv + 2 * p
    if kind == "aicc":
        return N * logv + 2 * p + (2 * p * (p + 1) / (N - p - 1) if N - p - 1 > 0 else np.inf)
    if kind == "bic":
        return N * logv + p * np.log(N)
    if kind == "fpe":
        return N * (logv + np.log((1 + p / N) / (1 - p / N))) if p < N else np.inf
    raise ValueError(f"unknown information criterion {kind!r}; valid: aic, aicc, bic, fpe")


def split_theta(theta, na, nb, nc, nd, nf, m):
    """θ = [a, b, c, d, f] -> (a (na,), b (m, nb), c (nc,), d (nd,), f (m, nf))."""
    i = 0
    a = theta[i:i + na]
    i += na
    b = theta[i:i + m * nb].reshape(m, nb)
    i += m * nb
    c = theta[i:i + nc]
    i += nc
    d = theta[i:i + nd]
    i += nd
    f = theta[i:i + m * nf].reshape(m, nf)
    return a, b, c, d, f


def _stable_theta(theta, orders, m) -> bool:
    na, nb, nc, nd, nf = orders
    _, _, c, d, f = split_theta(theta, na, nb, nc, nd, nf, m)
    return (is_stable_poly(c) and is_stable_poly(d)
            and all(is_stable_poly(f[j]) for j in range(m)))


def stacked_residuals(theta, ys, us, orders, nk, k0, measured, jac=True):
    """Prediction errors from k0 on of every experiment, stacked, and their Jacobian.

    Parameters
    ----------
    theta : ndarray, shape (p,)
    ys : list of ndarray, shape (N_e,)
    us : list of ndarray, shape (N_e, m)
    orders : tuple (na, nb, nc, nd, nf)
    nk : ndarray of int64, shape (m,)

    Returns
    -------
    r : ndarray, shape (Σ_e (N_e - k0),);  J : ndarray, shape (Σ_e (N_e - k0), p) or None
    """
    na, nb, nc, nd, nf = orders
    m = us[0].shape[1]
    a, b, c, d, f = split_theta(np.asarray(theta, dtype=float), na, nb, nc, nd, nf, m)
    rs, Js = [], []
    for y, u in zip(ys, us, strict=True):
        e, _, _, J = pem_residuals(y, u, np.ascontiguousarray(a), np.ascontiguousarray(b), nk,
                                   np.ascontiguousarray(f), np.ascontiguousarray(c),
                                   np.ascontiguousarray(d), k0, measured, jac)
        rs.append(e[k0:])
        if jac:
            Js.append(J[k0:])
    return np.concatenate(rs), (np.vstack(Js) if jac else None)


def gauss_newton_pem(theta0, ys, us, orders, nk, k0, measured, max_iter=100, tol=1e-12):
    """Minimise Σ e(k; θ)² by damped Gauss-Newton (Levenberg-Marquardt) with stability kept.

    Each step solves min ‖[J S^-1; √λ I] δ' + [r; 0]‖ by QR (S the column norms of J,
    Marquardt's scaling; δ = S^-1 δ'); a step is taken only when C, D and every F_j stay
    strictly stable and the criterion decreases, else λ grows tenfold (Ljung 1999, §10.2,
    eqs. 10.40-10.44; Söderström & Stoica 1989, §7.6).  Stops when the relative decrease of the
    criterion or the relative step is below ``tol``, the criterion is at rounding level, no
    step decreases it, or after ``max_iter`` iterations; the reason is returned.

    Returns
    -------
    theta : ndarray, shape (p,);  info : dict (iterations, criterion_start, criterion, stop)
    """
    m = us[0].shape[1]
    theta = np.asarray(theta0, dtype=float).copy()
    r, J = stacked_residuals(theta, ys, us, orders, nk, k0, measured)
    V = float(r @ r)
    V0 = V
    scale_y = sum(float(y[k0:] @ y[k0:]) for y in ys) or 1.0
    lam = 0.0
    stop = f"max_iter ({max_iter}) reached"
    it = 0
    for it in range(1, max_iter + 1):
        if V <= 1e-28 * scale_y:
            stop = "criterion at rounding level"
            it -= 1
            break
        s = np.sqrt(np.sum(J * J, axis=0))
        s[s == 0] = 1.0
        Js = J / s
        accepted = False
        for _ in range(12):
            if lam > 0:
                M = np.vstack([Js, np.sqrt(lam) * np.eye(Js.shape[1])])
                rhs = np.r_[-r, np.zeros(Js.shape[1])]
            else:
                M, rhs = Js, -r
            step = solve_least_squares(M, rhs[:, None])[0][:, 0] / s
            cand = theta + step
            if _stable_theta(cand, orders, m):
                rc, _ = stacked_residuals(cand, ys, us, orders, nk, k0, measured, jac=False)
                Vc = float(rc @ rc)
                if np.isfinite(Vc) and Vc < V:
                    accepted = True
                    break
            lam = max(10.0 * lam, 1e-6)
        if not accepted:
            stop = "no step decreases the criterion (a local minimum)"
            it -= 1
            break
        rel = (V - Vc) / V
        small = np.linalg.norm(step) <= tol * (np.linalg.norm(theta) + tol)
        theta, V = cand, Vc
        lam = lam / 10.0 if lam > 1e-6 else 0.0
        if rel <= tol or small:
            stop = "relative decrease below tol"
            break
        r, J = stacked_residuals(theta, ys, us, orders, nk, k0, measured)
    return theta, {"iterations": int(it), "criterion_start": V0, "criterion": V,
                   "stop": stop}


@njit(cache=True)
def state_space_run(Phi, Gam, H, Dd, du, x0):
    """x(k+1) = Φ x + Γ du(k), y = H x + D du(k) from x0: (Y (N, l), X (N, n)).

    >>> Y, X = state_space_run(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]),
    ...                        np.zeros((1, 1)), np.ones((3, 1)), np.zeros(1))
    >>> Y.ravel().tolist()
    [0.0, 1.0, 1.5]
    """
    N = du.shape[0]
    n = Phi.shape[0]
    l = H.shape[0]
    X = np.empty((N, n))
    Y = np.empty((N, l))
    x = x0.copy()
    for k in range(N):
        X[k] = x
        Y[k] = H @ x + Dd @ du[k]
        x = Phi @ x + Gam @ du[k]
    return Y, X
