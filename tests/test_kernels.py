"""Kernels: block-Hankel rows, chunked R compression, extraction, B/D routes, order selection.

Reference values: exact recovery on the noise-free systems of ``docs/benchmarks.md`` (the
PBSID-toolbox 3rd-order system with a feedthrough added, and the PBSIDopt 4th-order system);
eigenvalues and Markov parameters within 1e-8, sigma_{n+1}/sigma_n < 1e-10.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._numba import python_version
from auvsid.kernels import (
    ac_from_gamma,
    bd_nullspace,
    bd_output_error,
    block_hankel,
    compress,
    hankel_rows,
    observability,
    order_from_singular_values,
    r_update,
)
from auvsid.kernels.bd import lsim, oe_regressors, oe_rows, x0_and_offset
from auvsid.kernels.subspace import (
    canonical_correlations,
    eiv_statistics,
    moesp_blocks,
    moesp_statistics,
    pbsid_blocks,
    pbsid_fit_from_r,
)
from systems import (
    coloured_input,
    eig_error,
    lowpass_input,
    markov,
    pbsid3,
    pbsid4,
    simulate_lti,
)


def test_hankel_rows_match_the_seed_definition():
    # seed eq. 10: column k of S_{j,i,N} is [s(j+k-1); ...; s(j+k+i-2)] (1-based k)
    rng = np.random.default_rng(0)
    x = rng.standard_normal((30, 3))
    H = block_hankel(x, 2, 4, 20)
    for k in range(20):
        assert np.array_equal(H[:, k], np.concatenate([x[2 + k + i] for i in range(4)]))
    assert np.array_equal(hankel_rows(x, 2, 4, 5, 9), H[:, 5:9].T)


@pytest.mark.parametrize("chunk", [1, 7, 64, 10_000])
def test_chunked_compression_equals_one_shot(chunk):
    rng = np.random.default_rng(1)
    u = rng.standard_normal((300, 2))
    y = rng.standard_normal((300, 3))
    blocks = [(u, 4, 4), (u, 0, 4), (y, 0, 4), (y, 4, 4)]
    nc = 300 - 8 + 1
    D = np.hstack([hankel_rows(x, s, r, 0, nc) for x, s, r in blocks])
    R = compress(blocks, nc, chunk=chunk)
    R0 = np.linalg.qr(D, mode="r")
    assert np.allclose(R.T @ R, D.T @ D, rtol=1e-12, atol=1e-9)
    assert np.allclose(np.abs(R), np.abs(R0), atol=1e-9)  # equal up to row signs
    assert np.allclose(np.tril(R, -1), 0.0)


def test_r_update_with_fewer_rows_than_columns():
    X = np.random.default_rng(2).standard_normal((3, 5))
    R = r_update(None, X)
    assert R.shape == (5, 5)
    assert np.allclose(R.T @ R, X.T @ X)
    R2 = r_update(R, X)
    assert np.allclose(R2.T @ R2, 2 * X.T @ X)


def test_ac_from_gamma_exact_and_tls():
    A, B, C, D, *_ = pbsid3()
    rng = np.random.default_rng(3)
    T = rng.standard_normal((3, 3))
    gam = observability(A, C, 5) @ T
    for method in ("ls", "tls"):
        Ah, Ch = ac_from_gamma(gam, 2, method)
        assert eig_error(np.linalg.eigvals(Ah), np.linalg.eigvals(A)) < 1e-12
        assert np.allclose(Ch, C @ T)


def test_stable_extraction_is_stable_for_any_orthonormal_basis():
    # Maciejowski: Gamma A = [Gamma_down; 0] with orthonormal Gamma gives rho(A) < 1
    rng = np.random.default_rng(4)
    for _ in range(50):
        U, _ = np.linalg.qr(rng.standard_normal((12, 4)))
        A, _ = ac_from_gamma(U, 3, "stable")
        assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0
    with pytest.raises(ValueError, match="choose one of"):
        ac_from_gamma(U, 3, "magic")


def test_order_from_singular_values():
    n, reason = order_from_singular_values(np.array([5.0, 4.0, 3.0, 1e-6, 1e-7]), 4)
    assert n == 3 and "n=3" in reason
    assert order_from_singular_values(np.array([1.0, 0.1, 0.09]), 2)[0] == 1


def test_oe_regressor_kernel_numba_equals_python():
    rng = np.random.default_rng(5)
    A = np.array([[0.5, 0.2], [0.0, 0.3]])
    C = rng.standard_normal((3, 2))
    e = rng.standard_normal((40, 2))
    W0 = rng.standard_normal((2, 4))
    O0 = C.copy()
    out1 = np.empty((40, 3, 6))
    out2 = np.empty((40, 3, 6))
    W1, O1 = oe_regressors(A, C, e, W0.copy(), O0.copy(), out1)
    W2, O2 = python_version(oe_regressors)(A, C, e, W0.copy(), O0.copy(), out2)
    assert np.allclose(out1, out2, atol=1e-13) and np.allclose(W1, W2) and np.allclose(O1, O2)
    B = rng.standard_normal((2, 2))
    D = rng.standard_normal((3, 2))
    x0 = rng.standard_normal(2)
    assert np.allclose(lsim(A, B, C, D, e, x0), python_version(lsim)(A, B, C, D, e, x0))
    # and lsim against an explicit loop
    x = x0.copy()
    for k in range(40):
        assert np.allclose(lsim(A, B, C, D, e, x0)[k], C @ x + D @ e[k])
        x = A @ x + B @ e[k]


def _noise_free(system, N=800, seed=0):
    rng = np.random.default_rng(seed)
    if system == "pbsid3":
        A, B, C, D, *_ = pbsid3(D_nonzero=True)
        # docs/benchmarks.md with the coloured input of docs/benchmarks.md
        u = coloured_input(rng, N, 2)
    else:
        A, B, C, D, _ = pbsid4()
        D = np.array([[0.2, 0.0], [0.0, -0.1]])  # ours: exercise D on docs/benchmarks.md too
        u = lowpass_input(rng, N, 2, cutoff=0.8, order=2)
    return A, B, C, D, u, simulate_lti(A, B, C, D, u)


@pytest.mark.parametrize("system, n, f", [("pbsid3", 3, 4), ("pbsid4", 4, 6)])
@pytest.mark.parametrize("variant", ["ordinary", "pi", "po", "eiv"])
def test_exact_recovery_both_routes(system, n, f, variant):
    A, B, C, D, u, y = _noise_free(system)
    l, r = 2, 2
    blocks, nc = moesp_blocks(u, y, f, f, "po" if variant == "eiv" else variant)
    R = compress(blocks, nc, chunk=100)
    p = f
    st = (eiv_statistics(R, r, l, f, p, nc) if variant == "eiv"
          else moesp_statistics(R, r, l, f, p, variant))
    sv = st["sv"]
    assert sv[n] / sv[n - 1] < 1e-10  # docs/benchmarks.md: clean gap at the true order
    gam = st["U"][:, :n]
    Ah, Ch = ac_from_gamma(gam, l)
    true = markov(A, B, C, D)
    assert eig_error(np.linalg.eigvals(Ah), np.linalg.eigvals(A)) < 1e-8
    B1, D1 = bd_nullspace(st["U"], n, st["H"], gam, l, r)  # Route 1
    assert np.abs(markov(Ah, B1, Ch, D1) - true).max() < 1e-8
    B2, D2, x0 = bd_output_error(Ah, Ch, u, y)  # Route 2
    assert np.abs(markov(Ah, B2, Ch, D2) - true).max() < 1e-8
    assert np.abs(x0).max() < 1e-8  # the data start at rest


def test_routes_with_the_n_equals_zero_constraint():
    A, B, C, D, *_ = pbsid3()  # D = 0
    rng = np.random.default_rng(7)
    u = coloured_input(rng, 600, 2)
    y = simulate_lti(A, B, C, D, u, x0=[1.0, -0.5, 0.2])
    blocks, nc = moesp_blocks(u, y, 4, 4, "po")
    st = moesp_statistics(compress(blocks, nc), 2, 2, 4, 4, "po")
    gam = st["U"][:, :3]
    Ah, Ch = ac_from_gamma(gam, 2)
    B1, D1 = bd_nullspace(st["U"], 3, st["H"], gam, 2, 2, d_free=False)
    B2, D2, x0 = bd_output_error(Ah, Ch, u, y, d_free=np.array([False, False]))
    assert np.all(D1 == 0) and np.all(D2 == 0)
    for Bh in (B1, B2):
        assert np.abs(markov(Ah, Bh, Ch, D1) - markov(A, B, C, D)).max() < 1e-8
    # x0 in the identified coordinates reproduces the response
    assert np.allclose(lsim(Ah, B2, Ch, D2, u, x0), y, atol=1e-8)


def test_output_error_offset_and_x0_kernel():
    A, B, C, D, *_ = pbsid3(D_nonzero=True)
    rng = np.random.default_rng(8)
    u = rng.standard_normal((400, 2))
    d0 = np.array([0.3, -0.7])
    x0 = np.array([1.0, 2.0, -1.0])
    y = lsim(A, B, C, D, u, x0) + d0
    Bh, Dh, x0h, d0h = bd_output_error(A, C, u, y, offset=True)
    assert np.allclose(Bh, B) and np.allclose(Dh, D) and np.allclose(x0h, x0)
    assert np.allclose(d0h, d0)
    x0b, d0b = x0_and_offset(A, C, y - lsim(A, B, C, D, u, np.zeros(3)))
    assert np.allclose(x0b, x0) and np.allclose(d0b, d0)


@pytest.mark.parametrize("system, n, f", [("pbsid3", 3, 5), ("pbsid4", 4, 8)])
def test_pbsid_kernel_exact(system, n, f):
    A, B, C, D, u, y = _noise_free(system, N=1000)
    blocks, nc = pbsid_blocks(u, y, f)
    R = compress(blocks, nc)
    Ah, Bh, Ch, Dh, K, sv = pbsid_fit_from_r(R, 2, 2, f, f, n)
    assert sv[n] / sv[n - 1] < 1e-10
    assert eig_error(np.linalg.eigvals(Ah), np.linalg.eigvals(A)) < 1e-8
    assert np.abs(markov(Ah, Bh, Ch, Dh) - markov(A, B, C, D)).max() < 1e-8


def test_canonical_correlations_detect_white_inputs():
    rng = np.random.default_rng(9)
    w = rng.standard_normal((5000, 1))
    c = coloured_input(rng, 5000, 1)
    for x, lo, hi in [(w, 0.0, 0.1), (c, 0.5, 1.0)]:
        blocks, nc = moesp_blocks(x, x, 3, 3, "po")
        R = compress(blocks, nc)
        cc = canonical_correlations(R, np.arange(3), np.arange(3, 9))
        assert lo <= cc[0] <= hi


def test_oe_rows_numba_equals_python_and_solvers_agree():
    rng = np.random.default_rng(10)
    A = np.array([[0.5, 0.2], [0.0, 0.3]])
    C = rng.standard_normal((3, 2))
    e = rng.standard_normal((30, 2))
    y = rng.standard_normal((30, 3))
    free = np.array([1], dtype=np.int64)
    p = 4 + 3 + 2 + 3
    o1 = np.empty((90, p + 1))
    o2 = np.empty((90, p + 1))
    oe_rows(A, C, e, free, y, np.zeros((2, 4)), C.copy(), o1, True, True)
    python_version(oe_rows)(A, C, e, free, y, np.zeros((2, 4)), C.copy(), o2, True, True)
    assert np.allclose(o1, o2, atol=1e-13)
    # Gram (fast) and QR (reference) routes of the output-error LS give the same solution
    A3, B3, C3, D3, *_ = pbsid3(D_nonzero=True)
    u = coloured_input(rng, 500, 2)
    y3 = lsim(A3, B3, C3, D3, u, np.array([0.3, 0.0, -0.2])) + 0.01 * rng.standard_normal(
        (500, 2))
    sols = [bd_output_error(A3, C3, u, y3, offset=True, solver=s) for s in ("qr", "normal")]
    for a, b in zip(*sols, strict=True):
        assert np.allclose(a, b, atol=1e-9)
