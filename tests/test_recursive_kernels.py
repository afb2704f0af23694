"""Per-sample kernels of auvsid.recursive: recursion == batch weighted solution, numba == NumPy.

References: docs/theory/recursive.md (basic IV, extended IV, the Givens data-factor update and
its RLS form, PAST); RLS, BasicIV and ORIV at lambda = 1 and lambda < 1 equal the batch
weighted solutions to 1e-10.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._numba import HAVE_NUMBA, python_version
from auvsid.kernels import ac_from_gamma
from auvsid.recursive import kernels as K


def _data(rng, N, nx, ny, nxi):
    Z = rng.standard_normal((N, nxi))
    X = Z[:, :nx] @ rng.standard_normal((nx, nx)) + 0.3 * rng.standard_normal((N, nx))
    Y = X @ rng.standard_normal((nx, ny)) + 0.1 * rng.standard_normal((N, ny))
    return X, Y, Z


def _weights(N, lam):
    return lam ** np.arange(N - 1, -1, -1.0)


@pytest.mark.parametrize("lam", [1.0, 0.97])
@pytest.mark.parametrize("impl", ["compiled", "python"])
def test_oriv_equals_batch_weighted_iv(lam, impl):
    rng = np.random.default_rng(0)
    N0, N, nx, ny, nxi = 40, 300, 3, 4, 6
    X, Y, Z = _data(rng, N, nx, ny, nxi)
    w = _weights(N0, lam)
    F = (X[:N0] * w[:, None]).T @ Z[:N0]
    G = (Y[:N0] * w[:, None]).T @ Z[:N0]
    Minv = np.linalg.inv(F @ F.T)
    Theta = G @ F.T @ Minv
    step = K.oriv_step if impl == "compiled" else python_version(K.oriv_step)
    for k in range(N0, N):
        step(Theta, Minv, F, G, X[k], Y[k], Z[k], lam)
    w = _weights(N, lam)
    Fb = (X * w[:, None]).T @ Z
    Gb = (Y * w[:, None]).T @ Z
    Tb = Gb @ Fb.T @ np.linalg.inv(Fb @ Fb.T)  # Theta = G F^T (F F^T)^-1, docs/theory/recursive.md
    assert np.max(np.abs(Theta - Tb)) < 1e-10 * np.max(np.abs(Tb))
    assert np.max(np.abs(Minv - np.linalg.inv(Fb @ Fb.T))) < 1e-9 * np.max(np.abs(Minv))
    assert np.allclose(F, Fb, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("lam", [1.0, 0.95])
def test_basic_iv_equals_batch(lam):
    rng = np.random.default_rng(1)
    N0, N, n, ny = 20, 200, 3, 2
    X, Y, Z = _data(rng, N, n, ny, n)
    w = _weights(N0, lam)
    Fx = (X[:N0] * w[:, None]).T @ Z[:N0]  # sum x gamma^T
    Gy = (Y[:N0] * w[:, None]).T @ Z[:N0]
    Rinv = np.linalg.inv(Fx)
    Theta = Gy @ Rinv
    for k in range(N0, N):
        K.basic_iv_step(Theta, Rinv, X[k], Y[k], Z[k], lam)
    w = _weights(N, lam)
    Tb = ((Y * w[:, None]).T @ Z) @ np.linalg.inv((X * w[:, None]).T @ Z)  # seed eq. 34
    assert np.max(np.abs(Theta - Tb)) < 1e-10 * np.max(np.abs(Tb))


@pytest.mark.parametrize("lam", [1.0, 0.99])
def test_rls_equals_batch_ls(lam):
    rng = np.random.default_rng(2)
    N0, N, nx, ny = 10, 200, 4, 3
    X, Y, _ = _data(rng, N, nx, ny, nx)
    w = _weights(N0, lam)
    G = (X[:N0] * w[:, None]).T @ X[:N0]
    S = K.sqrt_factor(G)
    Theta = ((Y[:N0] * w[:, None]).T @ X[:N0]) @ np.linalg.inv(G)
    for k in range(N0, N):
        K.rls_step(Theta, S, X[k], Y[k], lam)
    w = _weights(N, lam)
    Tb = np.linalg.lstsq(X * np.sqrt(w)[:, None], Y * np.sqrt(w)[:, None], rcond=None)[0].T
    assert np.max(np.abs(Theta - Tb)) < 1e-10
    # the square-root factor stays lower triangular and S S^T is the batch inverse
    assert np.array_equal(S, np.tril(S)) and np.all(np.diag(S) > 0)
    Pb = np.linalg.inv((X * w[:, None]).T @ X)
    assert np.max(np.abs(S @ S.T - Pb)) < 1e-10 * np.max(np.abs(Pb))


def test_propagator_solve_and_reorthonormalize():
    rng = np.random.default_rng(21)
    F, G = rng.standard_normal((4, 30)), rng.standard_normal((8, 30))
    ref = G @ F.T @ np.linalg.inv(F @ F.T)  # extended-IV propagator criterion
    for fn in (K.propagator_solve, python_version(K.propagator_solve)):
        assert np.max(np.abs(fn(F, G) - ref)) < 1e-12 * np.max(np.abs(ref))
    W = rng.standard_normal((12, 4))
    P = np.linalg.inv(W.T @ W)
    A0 = np.linalg.eigvals(K.ac_from_basis(W, 3)[0])
    K.reorthonormalize(W, P)
    assert np.max(np.abs(W.T @ W - np.eye(4))) < 1e-14
    assert np.max(np.abs(P - np.eye(4))) < 1e-12  # (W^T W)^-1 -> I in the new basis
    A1 = np.linalg.eigvals(K.ac_from_basis(W, 3)[0])
    assert np.max(np.abs(np.sort_complex(A0) - np.sort_complex(A1))) < 1e-12


def test_rls_step_insensitive_to_rounding_where_covariance_form_drifts():
    """lambda = 1, 2e4 steps of a badly scaled regressor: S S^T stays symmetric positive
    definite with the batch inverse to 1e-8, whatever the rounding."""
    rng = np.random.default_rng(22)
    n, N = 6, 20000
    X = rng.standard_normal((N, n)) * np.logspace(0, 4, n)
    Y = X @ rng.standard_normal((n, 2))
    G = X[:50].T @ X[:50]
    S = K.sqrt_factor(G)
    Theta = np.linalg.solve(G, X[:50].T @ Y[:50]).T
    for k in range(50, N):
        K.rls_step(Theta, S, X[k], Y[k], 1.0)
    P = S @ S.T
    Pb = np.linalg.inv(X.T @ X)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    assert np.max(np.abs(P - Pb)) < 1e-8 * np.max(np.abs(Pb))
    Tb = np.linalg.lstsq(X, Y, rcond=None)[0].T
    assert np.max(np.abs(Theta - Tb)) < 1e-8 * np.max(np.abs(Tb))


def test_givens_append_is_r_factor_and_rls_residual():
    """Givens O1 update == LAPACK R factor of the weighted rows; remainder == alpha * residual."""
    rng = np.random.default_rng(3)
    N0, N, Kc, k, lam = 30, 80, 7, 3, 0.98
    D = rng.standard_normal((N, Kc))
    w = _weights(N0, lam)
    R = np.linalg.qr(D[:N0] * np.sqrt(w)[:, None], mode="r")
    R *= np.sign(np.diag(R))[:, None]  # positive diagonal
    Rk = R[:k].copy()
    for t in range(N0, N):
        # RLS form of the remainder (docs/theory/recursive.md): alpha (d - H u), H from the current
        # factor
        R11 = Rk[:, :k]
        H = np.linalg.solve(R11, Rk[:, k:]).T
        u = D[t, :k]
        Pu = np.linalg.solve(lam * R11.T @ R11, u)
        alpha = 1.0 / np.sqrt(1.0 + u @ Pu)
        expect = alpha * (D[t, k:] - H @ u)
        rem = K.givens_append(Rk, D[t].copy(), np.sqrt(lam), k)
        assert np.allclose(rem, expect, atol=1e-12)
    w = _weights(N, lam)
    Rb = np.linalg.qr(D * np.sqrt(w)[:, None], mode="r")
    Rb *= np.sign(np.diag(Rb))[:, None]
    assert np.allclose(Rk, Rb[:k], atol=1e-11)


def test_eivpast_tracks_iv_column_space():
    """EIV-PAST converges to col(Rzx) (the dominant n-subspace of the IV cross-correlation)."""
    rng = np.random.default_rng(4)
    lf, n, nxi, N = 6, 2, 5, 4000
    Gam = rng.standard_normal((lf, n))
    xi = rng.standard_normal((N, nxi))
    x = xi[:, :n] + 0.5 * rng.standard_normal((N, n))
    z = x @ Gam.T + 0.5 * rng.standard_normal((N, lf))  # noise uncorrelated with xi
    W = np.linalg.qr(rng.standard_normal((lf, n)))[0]
    P = np.eye(n)
    Rzx = np.zeros((lf, nxi))
    for t in range(N):
        K.eivpast_step(W, P, Rzx, z[t], xi[t], 0.999)
    # principal angle between col(W) and col(Gamma)
    q1 = np.linalg.qr(W)[0]
    q2 = np.linalg.qr(Gam)[0]
    cos = np.linalg.svd(q1.T @ q2, compute_uv=False)
    assert cos.min() > 0.995


def test_past_tracks_dominant_subspace():
    rng = np.random.default_rng(5)
    lf, n, N = 6, 2, 3000
    Gam = rng.standard_normal((lf, n))
    z = rng.standard_normal((N, n)) @ Gam.T * 3 + 0.05 * rng.standard_normal((N, lf))
    W = np.linalg.qr(rng.standard_normal((lf, n)))[0]
    P = np.eye(n)
    for t in range(N):
        K.past_step(W, P, z[t], 0.995)
    cos = np.linalg.svd(np.linalg.qr(W)[0].T @ np.linalg.qr(Gam)[0], compute_uv=False)
    assert cos.min() > 0.9999
    assert np.allclose(W.T @ W, np.eye(n), atol=1e-2)  # PAST converges to orthonormal W


def test_ac_from_basis_equals_batch_kernel():
    rng = np.random.default_rng(6)
    gam = rng.standard_normal((12, 4))
    A, C = K.ac_from_basis(gam, 3)
    A2, C2 = ac_from_gamma(gam, 3, "ls")
    assert np.allclose(A, A2, atol=1e-12) and np.array_equal(C, C2)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_numba_equals_numpy_all_kernels():
    rng = np.random.default_rng(7)
    nx, ny, nxi = 4, 5, 7

    def fresh():
        r = np.random.default_rng(8)
        F = r.standard_normal((nx, nxi))
        return [F, r.standard_normal((ny, nxi)), np.linalg.inv(F @ F.T),
                r.standard_normal((ny, nx))]

    a, b = fresh(), fresh()
    for _ in range(50):
        x, y, xi = rng.standard_normal(nx), rng.standard_normal(ny), rng.standard_normal(nxi)
        K.oriv_step(a[3], a[2], a[0], a[1], x, y, xi, 0.99)
        python_version(K.oriv_step)(b[3], b[2], b[0], b[1], x, y, xi, 0.99)
    for u, v in zip(a, b, strict=True):
        assert np.allclose(u, v, rtol=1e-12, atol=1e-12)
    # Givens, PAST, EIV-PAST, RLS, basic IV
    R1 = np.triu(rng.standard_normal((3, 8))) + 3 * np.eye(3, 8)
    R2 = R1.copy()
    d = rng.standard_normal(8)
    r1 = K.givens_append(R1, d.copy(), 0.99, 3)
    r2 = python_version(K.givens_append)(R2, d.copy(), 0.99, 3)
    assert np.allclose(r1, r2, atol=1e-14) and np.allclose(R1, R2, atol=1e-14)
    W1 = np.linalg.qr(rng.standard_normal((6, 2)))[0]
    st1 = [W1.copy(), np.eye(2), rng.standard_normal((6, 4))]
    st2 = [s.copy() for s in st1]
    st3 = [W1.copy(), np.eye(2)]
    st4 = [W1.copy(), np.eye(2)]
    T1, P1 = rng.standard_normal((2, 3)), np.tril(np.ones((3, 3))) + np.eye(3)
    T2, P2 = T1.copy(), P1.copy()
    V1, Q1 = rng.standard_normal((2, 3)), np.eye(3) + 0.1
    V2, Q2 = V1.copy(), Q1.copy()
    for _ in range(30):
        z, xi = rng.standard_normal(6), rng.standard_normal(4)
        K.eivpast_step(*st1, z, xi, 0.98)
        python_version(K.eivpast_step)(*st2, z, xi, 0.98)
        K.past_step(*st3, z, 0.98)
        python_version(K.past_step)(*st4, z, 0.98)
        x3, y2 = rng.standard_normal(3), rng.standard_normal(2)
        K.rls_step(T1, P1, x3, y2, 0.99)
        python_version(K.rls_step)(T2, P2, x3, y2, 0.99)
        g3 = rng.standard_normal(3)
        K.basic_iv_step(V1, Q1, x3, y2, g3, 0.99)
        python_version(K.basic_iv_step)(V2, Q2, x3, y2, g3, 0.99)
    for u, v in [*zip(st1, st2, strict=True), *zip(st3, st4, strict=True),
                 (T1, T2), (P1, P2), (V1, V2), (Q1, Q2)]:
        assert np.allclose(u, v, rtol=1e-10, atol=1e-10)
    gam = rng.standard_normal((9, 3))
    assert np.allclose(K.ac_from_basis(gam, 3)[0], python_version(K.ac_from_basis)(gam, 3)[0])


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_oe_step_numba_equals_numpy():
    rng = np.random.default_rng(9)
    n, l, r = 3, 2, 2
    A = np.diag([0.5, 0.8, 0.3])
    C = rng.standard_normal((l, n))
    mask = np.array([True, False])
    p = n * r + l * 1 + l
    s1 = [np.zeros(p), np.eye(p) * 10, np.zeros((n, n * r))]
    s2 = [a.copy() for a in s1]
    for _ in range(40):
        e, y = rng.standard_normal(r), rng.standard_normal(l)
        K.oe_step(*s1, A, C, e, y, mask, 0.99)
        python_version(K.oe_step)(*s2, A, C, e, y, mask, 0.99)
    for a, b in zip(s1, s2, strict=True):
        assert np.allclose(a, b, rtol=1e-10, atol=1e-10)
