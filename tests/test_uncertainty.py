"""Parameter uncertainty (auvsid.kernels.covariance, auvsid.model.uncertainty,
auvsid.parallel.bootstrap; docs/theory/uncertainty.md).

Numbers, not smoke: the Gauss-Newton covariance against the textbook σ²(XᵀX)⁻¹, the sandwich
against the white formula under AR(1) noise by Monte Carlo coverage, the pseudo-inverse on
the identifiable subspace, the closed-form covariance of the state regression against the
regression built by hand, the delta method against sampling and against the analytic
gradient of a DC gain, files, bad input, and the coverage acceptance: 95 % regions of
eigenvalues and free-run bands cover the truth in >= 90 % of Monte Carlo runs.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.identify import StateRegression
from auvsid.kernels.covariance import (
    andrews_lags,
    fixed_b_critical_value,
    gauss_newton_covariance,
    least_squares_covariance,
)
from auvsid.model import load_model
from auvsid.model.parametrisation import from_theta, register_parametrisation, to_theta
from auvsid.model.uncertainty import (
    ParameterUncertainty,
    curve_band,
    eigenvalue_band,
    eigenvalue_contains,
    frequency_band,
    simulation_band,
)

A_TRUE = np.array([[0.8, 0.3], [-0.3, 0.8]])
B_TRUE = np.array([[0.5], [0.2]])


def _simulate(u, w=None, A=A_TRUE, B=B_TRUE):
    x = np.zeros((len(u), A.shape[0]))
    for k in range(len(u) - 1):
        x[k + 1] = A @ x[k] + B @ u[k] + (0.0 if w is None else w[k])
    return x


def _ar1(rng, n, a, cols=1):
    e = rng.standard_normal((n, cols))
    out = np.zeros_like(e)
    for k in range(1, n):
        out[k] = a * out[k - 1] + e[k]
    return out


# ----------------------------------------------------------------------------- the kernel


def test_white_equals_textbook_regression_covariance():
    rng = np.random.default_rng(1)
    X = np.c_[np.ones(300), rng.standard_normal((300, 2))]
    r = rng.standard_normal(300) * 0.7
    cov, info = gauss_newton_covariance(X, r, lags=0)
    textbook = (r @ r) / (300 - 3) * np.linalg.inv(X.T @ X)
    np.testing.assert_allclose(cov, textbook, rtol=1e-12, atol=0)
    assert info["rank"] == 3 and info["null_space"].shape == (3, 0)
    assert info["method"] == "white" and info["dof"] == 297
    # n_params sets the degrees of freedom
    cov2, _ = gauss_newton_covariance(X, r, lags=0, n_params=5)
    np.testing.assert_allclose(cov2, cov * 297 / 295, rtol=1e-12)
    # the sandwich with a one-lag window on white residuals stays close to it
    cov3, info3 = gauss_newton_covariance(X, r, lags=3)
    assert info3["method"] == "sandwich"
    np.testing.assert_allclose(np.diag(cov3), np.diag(cov), rtol=0.3)


def test_sandwich_equals_explicit_toeplitz_formula():
    rng = np.random.default_rng(2)
    N, L = 120, 4
    J = rng.standard_normal((N, 3))
    r = _ar1(rng, N, 0.6)[:, 0]
    cov, info = gauss_newton_covariance(J, r, lags=L)
    gam = np.array([r[t:] @ r[: N - t] / N for t in range(L + 1)]) * N / (N - 3)
    T = np.zeros((N, N))
    for t in range(L + 1):
        w = 1 - t / (L + 1)
        T += np.diag(np.full(N - t, w * gam[t]), -t)
        if t:
            T += np.diag(np.full(N - t, w * gam[t]), t)
    P = np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(cov, P @ J.T @ T @ J @ P, rtol=1e-10)
    assert info["lags"] == L and info["method"] == "sandwich"


def test_sandwich_coverage_beats_white_under_ar1_noise():
    """AR(1) regressor and AR(1) noise (a = 0.8): σ²(XᵀX)⁻¹ is too small, the sandwich is
    not (Newey & West 1987). Monte Carlo coverage of the 95 % interval of the slope."""
    M, N, beta = 150, 400, 1.5
    hit_w = hit_s = 0
    lags = []
    for s in range(M):
        rng = np.random.default_rng(100 + s)
        x = _ar1(rng, N, 0.8)[:, 0]
        X = np.c_[np.ones(N), x]
        y = beta * x + _ar1(rng, N, 0.8)[:, 0]
        th = np.linalg.lstsq(X, y, rcond=None)[0]
        r = y - X @ th
        cw, _ = gauss_newton_covariance(X, r, lags=0)
        cs, info = gauss_newton_covariance(X, r)  # Andrews' lag window
        lags.append(info["lags"])
        hit_w += abs(th[1] - beta) <= 1.96 * np.sqrt(cw[1, 1])
        hit_s += abs(th[1] - beta) <= 1.96 * np.sqrt(cs[1, 1])
    cov_w, cov_s = hit_w / M, hit_s / M
    assert cov_w < 0.75, cov_w  # the white formula badly under-covers
    assert cov_s >= 0.85, cov_s
    assert cov_s - cov_w > 0.15
    assert min(lags) >= 5  # the plug-in rule sees the colour


def test_fixed_b_critical_value_against_a_simulated_t_statistic():
    """Kiefer & Vogelsang's (2005) polynomial against a direct simulation: the 97.5 %
    quantile of |t| = |sqrt(N) mean(x)| / sqrt(omega) for white x and the Bartlett
    Newey-West omega with window L + 1 = b N. At b = 0.2 the normal 1.96 is far too small."""
    assert fixed_b_critical_value(0.0) == pytest.approx(1.96)
    b = np.linspace(0.0, 1.0, 11)
    assert np.all(np.diff(fixed_b_critical_value(b)) > 0)
    rng = np.random.default_rng(7)
    reps, N, bb = 20000, 200, 0.2
    L = int(bb * N) - 1
    x = rng.standard_normal((reps, N))
    e = x - x.mean(axis=1, keepdims=True)
    omega = np.einsum("ij,ij->i", e, e) / N
    for tau in range(1, L + 1):
        omega += 2 * (1 - tau / (L + 1)) * np.einsum("ij,ij->i", e[:, tau:], e[:, :-tau]) / N
    t = np.sqrt(N) * x.mean(axis=1) / np.sqrt(omega)
    q = float(np.quantile(np.abs(t), 0.95))
    assert abs(q - fixed_b_critical_value(bb)) < 0.12, q  # MC s.e. of the quantile ~0.03
    assert q > 1.96 + 0.35
    for bad in (-0.1, 1.5, np.nan):
        with pytest.raises(ValueError, match="fixed-b fraction"):
            fixed_b_critical_value(bad)


def test_rank_deficient_jacobian_pseudo_inverse():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(200)
    J = np.c_[np.ones(200), x, 2 * x]  # columns 2 and 3 not separable
    r = rng.standard_normal(200)
    cov, info = gauss_newton_covariance(J, r, lags=0)
    assert info["rank"] == 2
    ns = info["null_space"]
    assert ns.shape == (3, 1)
    np.testing.assert_allclose(np.abs(ns[:, 0]), np.array([0, 2, 1]) / np.sqrt(5), atol=1e-12)
    np.testing.assert_allclose(cov @ ns, 0, atol=1e-15)
    np.testing.assert_allclose(cov, r @ r / 198 * np.linalg.pinv(J.T @ J), rtol=1e-9)
    # the identifiable combination x (θ2 + 2 θ3) has the variance of a one-regressor fit
    Jr = np.c_[np.ones(200), x]
    c_r, _ = gauss_newton_covariance(Jr, r, lags=0)
    g = np.array([0, 1, 2])
    np.testing.assert_allclose(g @ cov @ g, c_r[1, 1], rtol=1e-9)


def test_multi_output_stacking_and_bad_input():
    rng = np.random.default_rng(4)
    J = rng.standard_normal((100, 2, 3))
    r = rng.standard_normal((100, 2))
    c1, i1 = gauss_newton_covariance(J, r, lags=2)
    c2, i2 = gauss_newton_covariance(J.reshape(200, 3), r.reshape(-1), lags=2, n_outputs=2)
    np.testing.assert_allclose(c1, c2, rtol=1e-14)
    assert i1["n_outputs"] == 2 and i1["n_samples"] == 100
    assert i1["residual_covariance"].shape == (2, 2)
    assert np.linalg.eigvalsh(c1)[0] > 0
    with pytest.raises(ValueError, match="J must have shape"):
        gauss_newton_covariance(np.ones((5, 2)), np.ones(6))
    with pytest.raises(ValueError, match="NaN"):
        gauss_newton_covariance(np.ones((5, 2)), np.r_[np.ones(4), np.nan])
    with pytest.raises(ValueError, match="whole number"):
        gauss_newton_covariance(np.ones((5, 2)), np.ones(5), n_outputs=2)
    with pytest.raises(ValueError, match="degrees of freedom"):
        gauss_newton_covariance(np.eye(2), np.ones(2))
    with pytest.raises(ValueError, match="lags"):
        gauss_newton_covariance(np.ones((5, 1)), np.ones(5), lags=-1)
    assert andrews_lags(rng.standard_normal((2000, 1))) <= 2


def test_least_squares_covariance_from_r_factor_equals_explicit():
    rng = np.random.default_rng(5)
    X = rng.standard_normal((250, 3)) + [1.0, -2.0, 0.5]
    Y = X @ rng.standard_normal((3, 2)) + 0.3 + rng.standard_normal((250, 2)) * [0.1, 0.4]
    Z = np.c_[X, Y]
    Zc = Z - Z.mean(0)
    R = np.linalg.qr(Zc, mode="r")
    th = np.linalg.lstsq(Zc[:, :3], Zc[:, 3:], rcond=None)[0]
    cov, sigma, dof = least_squares_covariance(R, [0, 1, 2], [3, 4], th, 250,
                                               regressor_means=X.mean(0))
    # explicit route: regression with an intercept column, output by output
    Xi = np.c_[X, np.ones(250)]
    bet = np.linalg.lstsq(Xi, Y, rcond=None)[0]
    E = Y - Xi @ bet
    S = E.T @ E / (250 - 4)
    np.testing.assert_allclose(sigma, S, rtol=1e-10)
    np.testing.assert_allclose(cov, np.kron(S, np.linalg.inv(Xi.T @ Xi)), rtol=1e-9,
                               atol=1e-15)
    assert dof == 246


# ----------------------------------------------------------------------------- the container


def test_parameter_uncertainty_container():
    C = np.array([[0.04, 0.01], [0.01, 0.25]])
    pu = ParameterUncertainty([1.0, 2.0], C, ["a", "b"], "demo", "least-squares", {"dof": 7})
    np.testing.assert_allclose(pu.std(), [0.2, 0.5])
    np.testing.assert_allclose(pu.correlation(), [[1, 0.1], [0.1, 1]])
    S = pu.sample(40000, np.random.default_rng(0))
    assert S.shape == (40000, 2)
    np.testing.assert_allclose(np.cov(S.T), C, rtol=0.05, atol=2e-3)
    np.testing.assert_allclose(pu.interval(0.95)[1], [2 - 0.98, 2 + 0.98], atol=1e-3)
    back = ParameterUncertainty.from_dict(pu.to_dict())
    assert back.to_dict() == pu.to_dict() and back.info == {"dof": 7}
    with pytest.raises(AttributeError):
        pu.theta = np.zeros(2)  # frozen
    with pytest.raises(ValueError):
        pu.theta[0] = 3.0  # read-only arrays
    with pytest.raises(InputError, match="shape"):
        ParameterUncertainty([1.0], C, ["a"], "demo", "x")
    with pytest.raises(InputError, match="symmetric"):
        ParameterUncertainty([1.0, 2.0], [[1, 0.5], [0, 1]], ["a", "b"], "demo", "x")
    with pytest.raises(InputError, match="semi-definite"):
        ParameterUncertainty([1.0, 2.0], [[1, 2], [2, 1]], ["a", "b"], "demo", "x")
    with pytest.raises(InputError, match="names"):
        ParameterUncertainty([1.0, 2.0], C, ["a"], "demo", "x")
    with pytest.raises(InputError, match="lacks the key"):
        ParameterUncertainty.from_dict({"theta": [1.0]})
    # a singular covariance samples on its range only
    ps = ParameterUncertainty([0.0, 0.0], [[1.0, 1.0], [1.0, 1.0]], ["a", "b"], "demo", "x")
    s = ps.sample(100, 1)
    np.testing.assert_allclose(s[:, 0], s[:, 1], atol=1e-12)


# ----------------------------------------------------------------------------- state regression


def _fit(seed, n=400, noise=0.1, **kw):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n, 1))
    y = _simulate(u, noise * rng.standard_normal((n, 2)))
    return u, y, StateRegression(**kw).fit(u, y).model_


def test_state_regression_covariance_equals_hand_regression(tmp_path):
    u, y, m = _fit(7)
    pu = m.uncertainty
    assert pu.parametrisation == "state-regression" and pu.method == "least-squares"
    assert pu.n_params == 2 * 3 + 2
    th, names = to_theta(m, "state-regression")
    np.testing.assert_array_equal(th, pu.theta)
    assert names[:3] == ["A[0,0]", "A[0,1]", "M[0,0]"] and names[-1] == "y_offset[1]"
    # by hand: y(k+1) = A y(k) + B u(k) + c with an intercept, per output
    X = np.c_[y[:-1], u[:-1], np.ones(len(u) - 1)]
    bet = np.linalg.lstsq(X, y[1:], rcond=None)[0]
    E = y[1:] - X @ bet
    S = E.T @ E / (len(X) - 4)
    P = np.linalg.inv(X.T @ X)
    idx = [0, 1, 2]  # rows of [A B] in the regression
    np.testing.assert_allclose(pu.theta[:3], bet[idx, 0], rtol=1e-9)
    ref = np.kron(S, P[np.ix_(idx, idx)])
    got = pu.covariance[:6, :6]
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-14)
    # the offset: y_offset = (I - A)^-1 (c + B ū) linearised; check its std by sampling the
    # regression coefficients (an independent route through the hand regression)
    rng = np.random.default_rng(0)
    Lc = np.linalg.cholesky(np.kron(S, P))
    b = (bet.T.reshape(-1) + rng.standard_normal((20000, 8)) @ Lc.T).reshape(-1, 2, 4)
    rhs = b[:, :, 3] + b[:, :, 2] * float(m.u_offset[0])
    offs = np.linalg.solve(np.eye(2) - b[:, :, :2], rhs[..., None])[..., 0]
    np.testing.assert_allclose(pu.std()[6:], np.std(offs, axis=0), rtol=0.05)
    np.testing.assert_allclose(pu.theta[6:], m.y_offset)
    # files
    m.save(tmp_path / "m.json")
    back = load_model(tmp_path / "m.json")
    np.testing.assert_array_equal(back.uncertainty.covariance, pu.covariance)
    assert "uncertainty" not in StateRegression(ridge=0.1).fit(u, y).model_.to_dict()
    # a registered parametrisation rebuilds the same free run
    mm = from_theta(m, pu.theta, "state-regression")
    np.testing.assert_allclose(mm.simulate(u), m.simulate(u), rtol=1e-12, atol=1e-12)


def test_delta_method_against_analytic_dc_gain_and_sampling():
    rng = np.random.default_rng(8)
    u = rng.standard_normal((600, 1))
    y = np.zeros((600, 1))
    for k in range(599):
        y[k + 1] = 0.7 * y[k] + 0.4 * u[k] + 0.05 * rng.standard_normal()
    m = StateRegression().fit(u, y).model_
    a, b = m.A[0, 0], m.M[0, 0]
    band = frequency_band(m, freqs=[0.0, 0.1], method="delta")
    assert band["response"].shape == (2, 1, 1)
    g = np.array([b / (1 - a) ** 2, 1 / (1 - a)])  # d/d(a, b) of b / (1 - a)
    Sab = m.uncertainty.covariance[:2, :2]
    np.testing.assert_allclose(band["magnitude_std"][0, 0, 0], np.sqrt(g @ Sab @ g),
                               rtol=1e-4)
    np.testing.assert_allclose(band["magnitude"][0, 0, 0], b / (1 - a), rtol=1e-12)
    samp = frequency_band(m, freqs=[0.0, 0.1], method="sampling", n_samples=2000, rng=1)
    np.testing.assert_allclose(samp["magnitude_std"], band["magnitude_std"], rtol=0.1)
    np.testing.assert_allclose(samp["phase_std"][1], band["phase_std"][1], rtol=0.1)
    # eigenvalue: the real pole's std is the std of a
    eb = eigenvalue_band(m)
    np.testing.assert_allclose(eb["std"][0, 0], m.uncertainty.std()[0], rtol=1e-5)
    assert eigenvalue_contains(eb, [a]).all()
    assert not eigenvalue_contains(eb, [a + 5 * m.uncertainty.std()[0]]).any()


def test_simulation_and_eigenvalue_bands_delta_agree_with_sampling():
    u, y, m = _fit(9)
    ut = np.random.default_rng(10).standard_normal((150, 1))
    d = simulation_band(m, ut, method="delta")
    s = simulation_band(m, ut, method="sampling", n_samples=400, rng=2)
    assert d["y"].shape == d["lower"].shape == (150, 2) and s["n_failed"] == 0
    np.testing.assert_allclose(d["y"], m.simulate(ut), rtol=1e-12, atol=1e-12)
    sl = slice(20, None)
    np.testing.assert_allclose(np.median(s["std"][sl] / d["std"][sl]), 1.0, atol=0.1)
    assert np.all(d["lower"] <= d["y"]) and np.all(d["y"] <= d["upper"])
    ed = eigenvalue_band(m)
    es = eigenvalue_band(m, method="sampling", n_samples=1000, rng=3)
    assert ed["eigenvalues"].shape == (2,) and ed["covariance"].shape == (2, 2, 2)
    np.testing.assert_allclose(es["std"], ed["std"], rtol=0.15)
    with pytest.raises(InputError, match="method"):
        eigenvalue_band(m, method="bayes")
    with pytest.raises(InputError, match="level"):
        simulation_band(m, ut, level=1.5)
    m2 = StateRegression(ridge=0.1).fit(u, y).model_
    with pytest.raises(InputError, match="carries no uncertainty"):
        eigenvalue_band(m2)


def test_curve_band_of_a_hammerstein_regression():
    rng = np.random.default_rng(11)
    u = rng.uniform(-1, 1, (1500, 1))
    y = np.zeros((1500, 1))
    for k in range(1499):
        y[k + 1] = 0.8 * y[k] + 0.3 * np.tanh(2 * u[k]) + 0.02 * rng.standard_normal()
    m = StateRegression(harmonics=3).fit(u, y).model_
    cb = curve_band(m, n_grid=50)
    c = cb["inputs"][0]
    assert c["x"].shape == c["curve"].shape == c["lower"].shape == (50,)
    assert np.all(c["lower"] <= c["curve"]) and np.all(c["curve"] <= c["upper"])
    assert 0 < np.max(c["std"]) < 0.1 * np.ptp(c["curve"])
    s = curve_band(m, n_grid=50, method="sampling", n_samples=300, rng=4)
    np.testing.assert_allclose(np.median(s["inputs"][0]["std"] / c["std"]), 1.0, atol=0.15)
    # the report's static-curve figure shades the band only when the model carries one
    from auvsid.report.figures import plot_static_curves

    assert len(plot_static_curves(m, n_grid=50).axes[0].collections) == 1
    m.uncertainty = None
    assert len(plot_static_curves(m, n_grid=50).axes[0].collections) == 0


def test_registry_and_rebuild_errors():
    register_parametrisation("test-scalar", lambda m: (np.array([m.A[0, 0]]), ["a"]),
                             lambda t, th: t)
    u, y, m = _fit(12)
    assert to_theta(m, "test-scalar")[1] == ["a"]
    with pytest.raises(InputError, match="unknown parametrisation"):
        to_theta(m, "no-such-key")
    with pytest.raises(InputError, match="entries"):
        from_theta(m, np.zeros(3), "state-regression")
    with pytest.raises(InputError, match="NaN"):
        from_theta(m, np.full(8, np.nan), "state-regression")


# ----------------------------------------------------------------------------- coverage


def test_coverage_of_eigenvalue_regions_and_free_run_bands():
    """Acceptance (small M): the 95 % regions of the eigenvalues and the 95 % free-run bands
    cover the true system in >= 90 % of Monte Carlo runs (bench/uncertainty.py: M >= 100)."""
    M = 40
    ut = np.random.default_rng(123).standard_normal((150, 1))
    y_true = _simulate(ut)
    ev_true = np.linalg.eigvals(A_TRUE)
    hits_ev, hits_y = [], []
    for s in range(M):
        _, _, m = _fit(1000 + s)
        hits_ev.append(eigenvalue_contains(eigenvalue_band(m), ev_true).all())
        b = simulation_band(m, ut, method="delta")
        hits_y.append(np.mean((y_true >= b["lower"]) & (y_true <= b["upper"])))
    assert np.mean(hits_ev) >= 0.9, np.mean(hits_ev)
    assert np.mean(hits_y) >= 0.9, np.mean(hits_y)
    # and the bands are not trivially wide: the 50 % band covers about half
    b50 = [simulation_band(_fit(2000 + s)[2], ut, method="delta", level=0.5) for s in range(10)]
    c50 = np.mean([np.mean((y_true >= b["lower"]) & (y_true <= b["upper"])) for b in b50])
    assert 0.3 < c50 < 0.7, c50


# ----------------------------------------------------------------------------- bootstrap


def test_bootstrap_agrees_with_the_closed_form():
    from auvsid.parallel.bootstrap import bootstrap

    u, y, m = _fit(7)
    br = bootstrap(StateRegression(), u, y, n_boot=60, kind="residual", rng=1)
    assert br.n_ok == 60 and not br.errors and br.block_length > 1  # coloured free-run error
    assert br.uncertainty.method == "bootstrap"
    assert br.uncertainty.parametrisation == "state-regression"
    eb, ed = br.eigenvalue_band(), eigenvalue_band(m)
    np.testing.assert_allclose(eb["std"], ed["std"], rtol=0.3)
    pb, sb = br.prediction_band(), simulation_band(m, u, method="delta")
    assert pb["lower"].shape == (len(u), 2)
    assert 0.7 < np.median(pb["std"][20:] / sb["std"][20:]) < 1.4
    # the bootstrap covariance propagates like the closed form
    eb2 = eigenvalue_band(m, br.uncertainty)
    np.testing.assert_allclose(eb2["std"], ed["std"], rtol=0.4)
    # the same seeds give the same replicates; a callable estimator works too
    br2 = bootstrap(lambda uu, yy, dt: StateRegression().fit(uu, yy, dt).model_, u, y,
                    n_boot=5, kind="block", block_length=100, rng=3)
    br3 = bootstrap(StateRegression(), u, y, n_boot=5, kind="block", block_length=100, rng=3)
    np.testing.assert_array_equal(br2.eigenvalues, br3.eigenvalues)
    with pytest.raises(InputError, match="kind"):
        bootstrap(StateRegression(), u, y, kind="wild")
    with pytest.raises(InputError, match="n_boot"):
        bootstrap(StateRegression(), u, y, n_boot=1)
    with pytest.raises(InputError, match="block_length"):
        bootstrap(StateRegression(), u, y, block_length=0)


# ----------------------------------------------------------------------------- validate


def test_cli_validate_draws_the_band_only_for_a_model_with_uncertainty(tmp_path, capsys):
    import json

    from auvsid.cli import main
    from auvsid.cli.validate import free_run_band

    u, y, m = _fit(13)
    rng = np.random.default_rng(14)
    uv = rng.standard_normal((300, 1))
    yv = _simulate(uv) + 0.1 * rng.standard_normal((300, 2))
    t = 0.1 * np.arange(300)
    log = tmp_path / "log.csv"
    np.savetxt(log, np.column_stack([t, uv, yv]), delimiter=",", header="t,u0,y0,y1",
               comments="", fmt="%.17g")
    m.dt = 0.1
    m.save(tmp_path / "m.json")
    rc = main(["validate", str(tmp_path / "m.json"), str(log), "--initial-state", "rest",
               "--out", str(tmp_path / "v")])
    assert rc == 0, capsys.readouterr().err
    met = json.loads((tmp_path / "v" / "metrics.json").read_text())
    band = met["free_run"]["band"]
    assert band["level"] == 0.95 and band["method"] == "delta"
    assert band["parametrisation"] == "state-regression"
    # the band holds the parameter uncertainty, not the noise (std 0.1): narrower than it
    assert all(0 < w < 0.2 for w in band["mean_width"].values())
    assert "free-run band from the parameter covariance" in (
        tmp_path / "v" / "report.html").read_text()
    b, note = free_run_band(m, uv)
    np.testing.assert_allclose(b["upper"] - b["lower"],
                               simulation_band(m, uv, method="delta")["upper"]
                               - simulation_band(m, uv, method="delta")["lower"])
    m.uncertainty = None  # without a covariance: no band, nothing added
    assert free_run_band(m, uv) == (None, None)


def test_bench_coverage_file_meets_the_acceptance_line():
    """bench/uncertainty.py's result (M >= 100 runs per case): every closed-form case's 95 %
    eigenvalue regions and free-run bands cover the truth in >= 90 % of the runs, and the
    sandwich corrects the white formula's under-coverage."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "results" / "uncertainty.json"
    if not path.exists():
        pytest.skip(f"{path} not written yet (run bench/uncertainty.py)")
    res = json.loads(path.read_text())
    assert res["config"]["runs"] >= 100 and not res["config"]["quick"]
    cases = [c for c in res["cases"] if "error" not in c]
    assert {c["case"] for c in cases} >= {"lti2-regression", "lti3-regression",
                                          "hammerstein-regression", "narx-output-error"}
    for c in cases:
        assert c["runs"] >= 100
        if c["eigenvalue_coverage_all"] is not None:
            assert c["eigenvalue_coverage_all"] >= 0.9, c
        assert c["free_run_coverage_pointwise"] >= 0.9, c
    assert res["acceptance"] is True
    sw = res["sandwich_vs_white"]
    assert sw["coverage_sandwich"] >= 0.9 > sw["coverage_white"] + 0.1
