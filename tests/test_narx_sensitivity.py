"""The analytic Jacobian of the NARX output-error (free-run) criterion: the forward
sensitivity recursion of :func:`auvsid.kernels.narx.narx_free_run_sensitivity` against
central finite differences of :func:`auvsid.identify.narx.output_error_residuals`, compiled
against the plain-Python kernel, and the refinement it drives (never worse than its start,
exact recovery from a perturbed start on noise-free data, one sensitivity run per point)."""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._numba import python_version
from auvsid.identify.narx import (
    NARX,
    _Criterion,
    _refine,
    output_error_jacobian,
    output_error_residuals,
    parity_mask,
)
from auvsid.kernels.narx import narx_free_run, narx_free_run_sensitivity, narx_term_matrix

#: (l, m, na, nb, nk, term options, mirror parities (outputs, inputs) or None)
CASES = [
    (3, 1, 1, 1, 1, dict(degree=3, cross=True, abs_terms=True, input_degree=2),
     ([0, 1, 1], [1])),
    (1, 1, 2, 3, 0, dict(degree=3, nonlinear_lags=2), None),
    (2, 2, 2, 2, 1, dict(degree=2, cross=True, abs_terms=True), None),
]


def _problem(case, seed=0, n=150):
    l, m, na, nb, nk, kw, par = case
    rng = np.random.default_rng(seed)
    P, Q = narx_term_matrix(l, m, na, nb, **kw)
    mask = None if par is None else parity_mask(P, par[0], par[1], l, m, na, nb)
    Theta = 0.03 * rng.standard_normal((P.shape[0], l))
    Theta[1:1 + l, :] += 0.6 * np.eye(l)          # a stable linear part in z(k-1)
    if mask is not None:
        Theta[~mask] = 0.0
    ws = [0.5 * rng.standard_normal((n, m)) for _ in range(2)]
    zs = [0.3 * rng.standard_normal((n, l)) for _ in range(2)]
    weights = [rng.uniform(0.5, 2.0, l) for _ in range(2)]
    k0 = max(na, nk + nb - 1)
    args = (P, Q, na, nb, nk, ws, zs, k0, np.full(l, 1e3), mask, weights)
    theta = Theta.ravel() if mask is None else Theta[mask]
    return theta, args


@pytest.mark.parametrize("case", CASES, ids=["ship-parity", "siso-na2", "mimo-cross"])
def test_jacobian_matches_central_differences(case):
    """Every column of the analytic Jacobian equals the central difference (h = 1e-6) of the
    residuals to 1e-6 of the Jacobian's largest entry, and the residuals are those of
    output_error_residuals (the same free run)."""
    theta, args = _problem(case)
    r, J = output_error_jacobian(theta, *args)
    np.testing.assert_allclose(r, output_error_residuals(theta, *args), rtol=0, atol=1e-15)
    h = 1e-6
    Jfd = np.empty_like(J)
    for i in range(theta.size):
        e = np.zeros(theta.size)
        e[i] = h
        Jfd[:, i] = (output_error_residuals(theta + e, *args)
                     - output_error_residuals(theta - e, *args)) / (2 * h)
    assert np.abs(J - Jfd).max() <= 1e-6 * np.abs(J).max()


def test_compressed_problem_has_the_full_problems_cost_gradient_and_curvature():
    """The optimiser sees [Qᵀ r, ‖r - Q Qᵀ r‖] and [R; 0] from the QR of [J r]: the same
    cost, gradient Jᵀ r and Gauss-Newton matrix JᵀJ as the full residuals (to rounding),
    in n + 1 rows instead of Σ_e (N_e - k0) l."""
    theta, args = _problem(CASES[0])
    r, J = output_error_jacobian(theta, *args)
    crit = _Criterion(args)
    rc, Jc = crit.residuals(theta), crit.jacobian(theta)
    assert rc.shape == (theta.size + 1,) and Jc.shape == (theta.size + 1, theta.size)
    assert crit.n_runs == 1                               # one run for both
    np.testing.assert_allclose(rc @ rc, r @ r, rtol=1e-12)
    np.testing.assert_allclose(Jc.T @ rc, J.T @ r, rtol=1e-9, atol=1e-12 * np.abs(J.T @ r).max())
    np.testing.assert_allclose(Jc.T @ Jc, J.T @ J, rtol=1e-9, atol=1e-12 * np.abs(J.T @ J).max())


def test_compiled_kernel_equals_python_kernel():
    """The compiled sensitivity kernel and its plain-Python source give the same run and
    sensitivities (to rounding), and the run is narx_free_run's."""
    theta, (P, Q, na, nb, nk, ws, zs, k0, limit, mask, _) = _problem(CASES[0])
    Theta = np.zeros(mask.shape)
    Theta[mask] = theta
    free = np.flatnonzero(mask.ravel()).astype(np.int64)
    x0 = np.concatenate([zs[0][0], ws[0][0]])   # [z(-1), w(-1)] (na = 1, d = 1)
    head = np.ascontiguousarray(zs[0][:k0])
    Z, stop, S = narx_free_run_sensitivity(Theta, P, Q, na, nb, nk, ws[0], x0, head, limit,
                                           free)
    Zp, stop_p, Sp = python_version(narx_free_run_sensitivity)(Theta, P, Q, na, nb, nk,
                                                               ws[0], x0, head, limit, free)
    Z0, stop0, _ = narx_free_run(Theta, P, Q, na, nb, nk, ws[0], x0, head, limit)
    assert stop == stop_p == stop0 == -1
    np.testing.assert_array_equal(Z, Z0)
    np.testing.assert_allclose(Z, Zp, rtol=0, atol=1e-14)
    np.testing.assert_allclose(S, Sp, rtol=1e-12, atol=1e-14)
    assert np.all(S[:k0] == 0.0)  # the measured head does not depend on θ


def test_rows_after_a_guard_stop_are_zero():
    """A run the guard stops counts a constant error from the stop on: its Jacobian rows
    are zero there and the rows before it match finite differences."""
    P, Q = narx_term_matrix(1, 1, 1, 1, degree=2)
    Theta = np.array([[0.0], [1.05], [1.0], [0.02]])      # grows until the guard stops it
    w = np.ones((60, 1))
    Z, stop, S = narx_free_run_sensitivity(Theta, P, Q, 1, 1, 0, w, np.zeros(1),
                                           np.zeros((0, 1)), np.full(1, 50.0),
                                           np.arange(4, dtype=np.int64))
    assert 5 < stop < 60
    assert np.all(S[stop:] == 0.0) and np.all(np.isnan(Z[stop:]))
    h = 1e-7
    for i in range(4):
        e = np.zeros((4, 1))
        e[i] = h
        Zp, _, _ = narx_free_run(Theta + e, P, Q, 1, 1, 0, w, np.zeros(1), np.zeros((0, 1)),
                                 np.full(1, np.inf))
        Zm, _, _ = narx_free_run(Theta - e, P, Q, 1, 1, 0, w, np.zeros(1), np.zeros((0, 1)),
                                 np.full(1, np.inf))
        fd = (Zp[:stop, 0] - Zm[:stop, 0]) / (2 * h)
        np.testing.assert_allclose(S[:stop, 0, i], fd, rtol=1e-6, atol=1e-8)


def test_refinement_recovers_the_true_model_from_a_perturbed_start():
    """Noise-free data of a two-output NARX with products and |x| x terms, several
    experiments: the output-error refinement (analytic Jacobian) from a start 5 % off every
    coefficient recovers the true coefficients to 1e-8, lowering the criterion, with one
    sensitivity run per criterion evaluation (a finite-difference Jacobian needs one free
    run per coefficient and evaluation)."""
    l, m, na, nb, nk = 2, 1, 1, 1, 1
    P, Q = narx_term_matrix(l, m, na, nb, degree=2, cross=True, abs_terms=True)
    rng = np.random.default_rng(3)
    Theta = 0.02 * rng.standard_normal((P.shape[0], l))
    Theta[1:3] += np.array([[0.8, 0.1], [-0.1, 0.7]])
    Theta[3] = [0.5, -0.3]
    ws, zs = [], []
    for _ in range(3):
        w = rng.uniform(-1, 1, (200, m))
        z_init = rng.uniform(-0.2, 0.2, l)
        x0 = np.concatenate([z_init, w[0]])        # [z(-1), w(-1)]: only sample 0 uses it
        Z, stop, _ = narx_free_run(Theta, P, Q, na, nb, nk, w, x0, z_init[None, :],
                                   np.full(l, 1e6))
        assert stop == -1
        ws.append(w)
        zs.append(Z)
    k0 = 1
    args = (P, Q, na, nb, nk, ws, zs, k0, np.full(l, 1e3), None,
            [np.ones(l) for _ in zs])
    true = Theta.ravel()
    start = true * (1 + 0.05 * rng.choice([-1.0, 1.0], true.size))
    cost0 = float(np.sum(output_error_residuals(start, *args) ** 2) / 3)
    x, info, _ = _refine(start, args, cost0, 3, 200)
    assert info["kept"] == "refined" and info["criterion"] < cost0
    assert np.abs(x - true).max() < 1e-8, np.abs(x - true).max()
    assert info["sensitivity_runs"] <= info["nfev"] + 1


def test_balanced_refinement_never_worsens_its_criterion():
    """NARX(balance=True) on several noisy two-output experiments (outputs of different
    size): the weighted criterion it minimises ends at or below its least-squares start,
    and the refinement record says the weighting and the analytic Jacobian."""
    l, m = 2, 1
    P, Q = narx_term_matrix(l, m, 1, 1, degree=2, cross=True, abs_terms=True)
    rng = np.random.default_rng(5)
    Theta = np.zeros((P.shape[0], l))
    Theta[1:3] = [[0.9, 0.05], [-0.05, 0.8]]
    Theta[3] = [0.3, -0.2]
    Theta[5] = [-0.05, 0.02]
    us, ys = [], []
    for _ in range(3):
        w = np.repeat(rng.uniform(-1, 1, (30, m)), 10, axis=0)
        Z, _, _ = narx_free_run(Theta, P, Q, 1, 1, 1, w, np.zeros(l + m),
                                np.zeros((0, l)), np.full(l, 1e6))
        us.append(w)
        ys.append(Z * [1.0, 10.0] + 0.02 * rng.standard_normal(Z.shape))
    est = NARX(na=1, nb=1, nk=1, degree=2, cross=True, abs_terms=True, balance=True,
               max_nfev=30).fit(us, ys)
    ref = est.model_.provenance["refinement"]
    assert ref["balanced"] is True and ref["jacobian"].startswith("analytic")
    assert ref["criterion"] <= ref["criterion_start"]
    assert ref["sensitivity_runs"] <= ref["nfev"] + 1
