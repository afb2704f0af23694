"""ARX, ARMAX, OE and BJ (docs/theory/polynomial.md).

- Kernels: the compiled predictor recursion equals its Python twin and an independent
  ``lfilter`` route; its Jacobian equals central differences (both initial conditions).
- Noise-free data: every family recovers the true polynomials to rounding (1e-10), MIMO ARX
  with full matrix polynomials, MISO OE with one F per input, several experiments.
- Noisy data: the PEM optimum equals scipy's least_squares on the lfilter residuals (two
  routes); the estimates lie within a few standard deviations of model.uncertainty.
- The k-step predictor equals a brute-force run with the future innovations set to zero.
- Protocol: files, step loop, measured start, exports, parametrisation.
- Order selection, one-line errors, SIPPY equality where SIPPY is installed.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.signal import dlsim, lfilter

import auvsid
from auvsid._numba import python_version
from auvsid._validation import InputError
from auvsid.identify import ARMAX, ARX, BJ, OE, select_orders
from auvsid.kernels.polynomial import (
    information_criterion,
    pem_residuals,
    poly_filter_residuals,
    stacked_residuals,
)
from auvsid.model import Model
from auvsid.model.parametrisation import from_theta, to_theta
from auvsid.model.polynomial import PolynomialModel

A2 = [1.0, -1.5, 0.7]
B2 = [0.0, 1.0, 0.5]
C1 = [1.0, 0.3]
D1 = [1.0, -0.6]
F1 = [1.0, -0.8]


def _white(n, m, seed):
    return np.random.default_rng(seed).normal(size=(n, m))


def _theta_case(rng, m):
    return (np.array([-0.5, 0.1]), rng.normal(size=(m, 2)), np.arange(1, m + 1, dtype=np.int64),
            np.array([[-0.3], [0.2]])[:m], np.array([0.4]), np.array([-0.6]))


# ----------------------------------------------------------------------------- kernels


def test_kernel_equals_python_twin_and_lfilter():
    rng = np.random.default_rng(1)
    y, u = rng.normal(size=300), rng.normal(size=(300, 2))
    a, b, nk, f, c, d = _theta_case(rng, 2)
    for measured in (False, True):
        got = pem_residuals(y, u, a, b, nk, f, c, d, 3, measured, True)
        ref = python_version(pem_residuals)(y, u, a, b, nk, f, c, d, 3, measured, True)
        for g, r in zip(got, ref, strict=True):
            np.testing.assert_allclose(g, r, rtol=0, atol=1e-13)
    e = pem_residuals(y, u, a, b, nk, f, c, d, 3, False, False)[0]
    np.testing.assert_allclose(e, poly_filter_residuals(y, u, a, b, nk, f, c, d), atol=1e-12)


@pytest.mark.parametrize("measured", [False, True])
def test_jacobian_equals_central_differences(measured):
    rng = np.random.default_rng(2)
    y, u = rng.normal(size=400), rng.normal(size=(400, 1))
    orders = (2, 2, 1, 1, 1)
    theta = np.array([-0.5, 0.1, 1.0, 0.4, 0.3, -0.6, -0.7])
    nk = np.array([1])
    _, J = stacked_residuals(theta, [y], [u], orders, nk, 3, measured)
    Jn = np.empty_like(J)
    for q in range(theta.size):
        h = np.zeros_like(theta)
        h[q] = 1e-6
        rp = stacked_residuals(theta + h, [y], [u], orders, nk, 3, measured, jac=False)[0]
        rm = stacked_residuals(theta - h, [y], [u], orders, nk, 3, measured, jac=False)[0]
        Jn[:, q] = (rp - rm) / 2e-6
    np.testing.assert_allclose(J, Jn, rtol=0, atol=1e-7 * np.abs(J).max())


def test_information_criteria():
    assert information_criterion("aic", 100, 3, np.e) == pytest.approx(106.0)
    assert information_criterion("bic", 100, 3, 1.0) == pytest.approx(3 * np.log(100))
    assert information_criterion("aicc", 100, 3, 1.0) == pytest.approx(6 + 24 / 96)
    assert information_criterion("fpe", 100, 3, 1.0) == pytest.approx(100 * np.log(103 / 97))
    with pytest.raises(ValueError, match="unknown information criterion"):
        information_criterion("hq", 100, 3, 1.0)


# ----------------------------------------------------------------------------- noise-free


def _mimo_arx_data(n=800, seed=3):
    A = np.zeros((3, 2, 2))
    A[0] = np.eye(2)
    A[1] = [[-0.9, 0.2], [0.1, -0.5]]
    A[2] = [[0.3, 0.0], [-0.1, 0.06]]
    B = np.zeros((2, 2, 2))
    B[:, 0] = [[1.0, 0.4], [0.0, -0.3]]
    B[:, 1] = [[0.5, 0.0], [1.0, 0.2]]
    truth = PolynomialModel(A, B, nk=[1, 2])
    u = _white(n, 2, seed)
    return truth, u, truth.simulate(u)


def test_arx_mimo_full_matrix_polynomials_exact():
    truth, u, y = _mimo_arx_data()
    m = ARX(na=2, nb=2, nk=[1, 2]).fit(u, y).model_
    assert m.full_a and m.family == "ARX"
    np.testing.assert_allclose(m.A, truth.A, rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.B, truth.B, rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.simulate(u), y, rtol=0, atol=1e-9)
    # one-step prediction of an exact ARX is the data
    np.testing.assert_allclose(m.predict(u, y, 1)[m.max_lag:], y[m.max_lag:], atol=1e-10)


def test_arx_several_experiments_exact_and_no_cross_rows():
    truth, u, y = _mimo_arx_data(1200)
    parts = [(u[:500], truth.simulate(u[:500])), (u[500:], truth.simulate(u[500:]))]
    m = ARX(2, 2, [1, 2]).fit([p[0] for p in parts], [p[1] for p in parts]).model_
    np.testing.assert_allclose(m.A, truth.A, atol=1e-10)
    assert m.provenance["n_experiments"] == 2
    # the concatenation is not one record: rows across the seam would break exactness
    glued = ARX(2, 2, [1, 2]).fit(np.vstack([p[0] for p in parts]),
                                  np.vstack([p[1] for p in parts])).model_
    assert np.abs(glued.A - truth.A).max() > 1e-6


def test_armax_oe_bj_noise_free_exact():
    u = _white(1500, 1, 4)
    y_ab = lfilter(B2, A2, u[:, 0])
    m = ARMAX(2, 2, 1, 1).fit(u, y_ab).model_
    np.testing.assert_allclose(m.A[:, 0, 0], A2, atol=1e-10)
    np.testing.assert_allclose(m.B[0, 0], B2[1:], atol=1e-10)
    y_bf = lfilter(B2[:2], F1, u[:, 0]) + 0.5 * lfilter([0.0, 0.0, 1.0], F1, u[:, 0])
    for est in (OE(2, 1, 1), BJ(2, 1, 1, 1, 1), OE(2, 1, 1, initial="measured")):
        m = est.fit(u, y_bf).model_
        np.testing.assert_allclose(m.F[0, 0], F1, atol=1e-10)
        np.testing.assert_allclose(m.B[0, 0], [1.0, 0.5], atol=1e-10)


def test_armax_two_outputs_is_one_miso_model_per_output():
    u = _white(1500, 2, 18)
    y = np.column_stack([lfilter(B2, A2, u[:, 0]) + lfilter([0.0, 0.5], A2, u[:, 1]),
                         lfilter([0.0, 1.0], [1.0, -0.5], u[:, 1])])
    m = ARMAX(2, 2, 1, 1).fit(u, y).model_
    assert not m.full_a and m.n_outputs == 2
    np.testing.assert_allclose(m.A[:, 0, 0], A2, atol=1e-10)
    np.testing.assert_allclose(m.B[0], [[1.0, 0.5], [0.5, 0.0]], atol=1e-10)
    np.testing.assert_allclose(m.simulate(u), y, atol=1e-9)


def test_oe_miso_one_denominator_per_input_exact():
    u = _white(2000, 2, 5)
    y = lfilter([0.0, 1.0, 0.3], [1.0, -0.8], u[:, 0]) + lfilter([0.0, -0.5, 0.2],
                                                                  [1.0, 0.4], u[:, 1])
    est = OE(2, 1, 1, max_iter=200).fit(u, y)
    m = est.model_
    np.testing.assert_allclose(m.F[0, :, 1], [-0.8, 0.4], atol=1e-10)
    np.testing.assert_allclose(m.B[0], [[1.0, 0.3], [-0.5, 0.2]], atol=1e-10)
    # several experiments, each its own predictor start (zero initial conditions)
    est2 = OE(2, 1, 1, max_iter=200).fit([u[:900], u[900:]], [
        lfilter([0.0, 1.0, 0.3], [1.0, -0.8], u[:900, 0])
        + lfilter([0.0, -0.5, 0.2], [1.0, 0.4], u[:900, 1]),
        lfilter([0.0, 1.0, 0.3], [1.0, -0.8], u[900:, 0])
        + lfilter([0.0, -0.5, 0.2], [1.0, 0.4], u[900:, 1])])
    np.testing.assert_allclose(est2.model_.F[0, :, 1], [-0.8, 0.4], atol=1e-10)


# ----------------------------------------------------------------------------- noisy data


def test_armax_pem_equals_scipy_least_squares_and_is_within_its_covariance():
    from scipy.optimize import least_squares

    rng = np.random.default_rng(6)
    u = rng.normal(size=(3000, 1))
    e = 0.5 * rng.normal(size=3000)
    y = lfilter(B2, A2, u[:, 0]) + lfilter(C1, A2, e)
    est = ARMAX(2, 2, 1, 1).fit(u, y)
    m = est.model_
    theta = np.r_[m.A[1:, 0, 0], m.B[0, 0], m.C[0, 1:]]

    def resid(t):
        return poly_filter_residuals(y, u, t[:2], t[2:4][None], np.array([1]), np.zeros((1, 0)),
                                     t[4:5], np.zeros(0))[2:]

    ref = least_squares(resid, np.r_[A2[1:], B2[1:], C1[1:]], xtol=1e-14, ftol=1e-14,
                        gtol=1e-14)
    np.testing.assert_allclose(theta, ref.x, rtol=0, atol=1e-6)
    truth = np.r_[A2[1:], B2[1:], C1[1:]]
    unc = m.uncertainty
    assert unc.parametrisation == "polynomial" and unc.method == "gauss-newton"
    assert np.all(np.abs(unc.theta - truth) < 5 * unc.std())
    assert est.refinement_[0]["criterion"] <= est.refinement_[0]["criterion_start"]


def test_bj_noisy_estimates_within_covariance():
    rng = np.random.default_rng(7)
    u = rng.normal(size=(4000, 1))
    e = 0.3 * rng.normal(size=4000)
    y = lfilter(B2, F1 + [0.0], u[:, 0]) if False else (
        lfilter([0.0, 1.0, 0.5], F1, u[:, 0]) + lfilter(C1, D1, e))
    m = BJ(2, 1, 1, 1, 1).fit(u, y).model_
    truth = np.r_[1.0, 0.5, C1[1], D1[1], F1[1]]
    unc = m.uncertainty
    assert np.all(np.abs(unc.theta - truth) < 5 * unc.std())
    assert m.noise_variance[0, 0] == pytest.approx(0.09, rel=0.1)


def test_arx_covariance_closed_form_equals_gauss_newton_covariance():
    from auvsid.kernels.covariance import gauss_newton_covariance
    from auvsid.kernels.polynomial import arx_regressors

    rng = np.random.default_rng(8)
    u = rng.normal(size=(1000, 1))
    y = lfilter(B2, A2, u[:, 0]) + lfilter([1.0], A2, 0.2 * rng.normal(size=1000))
    est = ARX(2, 2, 1).fit(u, y)
    Phi, k0 = arx_regressors(y[:, None], u, 2, 2, np.array([1]))
    r = y[k0:] - Phi @ est.theta_[:, 0]
    cov, _ = gauss_newton_covariance(Phi, r, lags=0)
    np.testing.assert_allclose(est.model_.uncertainty.covariance, cov, rtol=1e-9,
                               atol=1e-12 * np.abs(cov).max())


def test_arx_centred_estimates_the_intercept_exactly():
    """center=True: an affine system y = G u + y0 seen in deviations from the record's means
    keeps a constant; the intercept takes it, and the model's offset is the equilibrium."""
    truth, u, y = _mimo_arx_data(800)
    u = u + np.array([2.0, -1.0])
    y0 = np.array([3.0, -0.5])
    y = truth.simulate(u) + y0  # from rest at u = 0, shifted: not at the record's means
    est = ARX(na=2, nb=2, nk=[1, 2], center=True).fit(u, y)
    m = est.model_
    np.testing.assert_allclose(m.A, truth.A, rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.B, truth.B, rtol=0, atol=1e-10)
    assert np.abs(est.intercept_).max() > 1e-3  # the means are no equilibrium here
    # equilibrium: A(1)(y_off - y0) = B(1) u_off  (q = 1)
    np.testing.assert_allclose(m.A.sum(axis=0) @ (m.y_offset - y0),
                               m.B.sum(axis=2) @ m.u_offset, atol=1e-9)
    np.testing.assert_allclose(m.simulate(u, y_init=y[:10])[10:], y[10:], atol=1e-8)
    # without the intercept the centred fit is biased
    assert np.abs(ARX(2, 2, [1, 2], center=False).fit(u, y).model_.A - truth.A).max() > 1e-4


def test_frequency_band_of_arx_covers_the_true_response():
    """The delta-method 95 % band of |G| and of the phase, propagated from the least-squares
    covariance through the polynomial model's own realisation, contains the true response
    at most frequencies (one noisy equation-error record per seed; margin: 80 % of the
    frequencies in 4 of 5 seeds); the nominal response is the polynomials' (freqz)."""
    from scipy.signal import freqz

    from auvsid.model.uncertainty import frequency_band

    freqs = np.linspace(0.005, 0.5, 60)  # Hz at dt = 1: up to Nyquist
    w = 2 * np.pi * freqs
    g_true = freqz(B2, A2, worN=w)[1]
    covered = []
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        u = rng.normal(size=(800, 1))
        y = lfilter(B2, A2, u[:, 0]) + lfilter([1.0], A2, 0.5 * rng.normal(size=800))
        m = ARX(2, 2, 1).fit(u, y).model_
        band = frequency_band(m, freqs=freqs)
        num, den = m.transfer_function(0, 0)
        np.testing.assert_allclose(band["response"][:, 0, 0], freqz(num, den, worN=w)[1],
                                   rtol=1e-9)
        assert np.all(band["magnitude_upper"] > band["magnitude_lower"])
        mag = (band["magnitude_lower"][:, 0, 0] <= np.abs(g_true)) & (
            np.abs(g_true) <= band["magnitude_upper"][:, 0, 0])
        dphi = np.angle(g_true / band["response"][:, 0, 0])  # true phase relative to θ̂
        ph = (band["phase_lower"][:, 0, 0] - band["phase"][:, 0, 0] <= dphi) & (
            dphi <= band["phase_upper"][:, 0, 0] - band["phase"][:, 0, 0])
        covered.append(min(mag.mean(), ph.mean()))
    assert sum(c >= 0.8 for c in covered) >= 4, covered


# ----------------------------------------------------------------------------- predictor


def _brute_force_prediction(m, u, y, t, s):
    """ŷ(t | t-s) of a MISO model: innovations measured up to t-s, zero after."""
    e = poly_filter_residuals(y, u, m.A[1:, 0, 0], m.B[0], m.nk, m.F[0, :, 1:], m.C[0, 1:],
                              m.D[0, 1:])
    e_cut = e.copy()
    e_cut[t - s + 1:] = 0.0
    # y = G u + H e with zero initial conditions
    yy = sum(lfilter(*m.transfer_function(0, j), u[:, j]) for j in range(m.n_inputs))
    yy = yy + lfilter(*m.noise_model(0), e_cut)
    return yy[t]


@pytest.mark.parametrize("family", ["ARMAX", "BJ"])
def test_k_step_predictor_equals_brute_force(family):
    rng = np.random.default_rng(9)
    u = rng.normal(size=(400, 1))
    e = 0.3 * rng.normal(size=400)
    if family == "ARMAX":
        m = PolynomialModel([[[1.0]], [[-1.5]], [[0.7]]], [[[1.0, 0.5]]], [1],
                            C=[C1], family="ARMAX")
    else:
        m = PolynomialModel([[[1.0]]], [[[1.0, 0.5]]], [1], C=[C1], D=[D1], F=[[F1]],
                            family="BJ")
    y = (sum(lfilter(*m.transfer_function(0, j), u[:, j]) for j in range(1))
         + lfilter(*m.noise_model(0), e))
    for s in (1, 3, 7):
        Yh = m.predict(u, y, s)
        assert np.all(np.isnan(Yh[: m.max_lag + s - 1]))
        for t in (50, 200, 399):
            assert Yh[t, 0] == pytest.approx(_brute_force_prediction(m, u, y, t, s), abs=1e-10)
    far = m.predict(u, y, 200)[250:, 0]
    np.testing.assert_allclose(far, m.simulate(u)[250:, 0], atol=1e-6)


def test_full_a_k_step_iterates_the_regression():
    truth, u, _ = _mimo_arx_data(300)
    rng = np.random.default_rng(10)
    y = truth.simulate(u) + 0.05 * rng.normal(size=(300, 2))
    Y2 = truth.predict(u, y, 2)
    P1 = truth.predict(u, y, 1)
    t = 100
    # ŷ(t|t-2) = -A1 ŷ(t-1|t-2) - A2 y(t-2) + B u
    du = u
    Bu = truth.B[:, 0, 0] * du[t - 1, 0] + truth.B[:, 0, 1] * du[t - 2, 0] \
        + truth.B[:, 1, 0] * du[t - 2, 1] + truth.B[:, 1, 1] * du[t - 3, 1]
    ref = -truth.A[1] @ P1[t - 1] - truth.A[2] @ y[t - 2] + Bu
    np.testing.assert_allclose(Y2[t], ref, atol=1e-12)


# ----------------------------------------------------------------------------- protocol


def test_protocol_files_step_measured_start_and_exports(tmp_path):
    m = PolynomialModel([[[1.0]]], [[[1.0, 0.5]], [[0.2, 0.0]]][0:1], [1], C=[C1], D=[D1],
                        F=[[F1]], family="BJ", u_offset=[0.5], y_offset=[2.0], dt=0.1)
    assert isinstance(m, Model)
    u = _white(200, 1, 11) + 0.5
    y = m.simulate(u)
    p = tmp_path / "bj.json"
    m.save(p)
    back = auvsid.load_model(p)
    assert type(back) is PolynomialModel and back.to_dict() == m.to_dict()
    x = np.zeros(m.n_states)
    rows = []
    for k in range(50):
        x, yk = m.step(x, u[k])
        rows.append(yk)
    np.testing.assert_allclose(np.array(rows), y[:50], atol=1e-12)
    x0 = np.full(m.n_states, 0.7)
    y_off = m.simulate(u, x0=x0)
    np.testing.assert_allclose(m.simulate(u, y_init=y_off[:20]), y_off, atol=1e-9)
    _, ys, _ = dlsim(m.to_scipy(), u - 0.5)
    np.testing.assert_allclose(ys + 2.0, y, atol=1e-12)
    from scipy.io import loadmat

    from auvsid.model import model_from_dict, to_mat, to_scipy

    np.testing.assert_array_equal(to_scipy(m).A, m.to_scipy().A)
    to_mat(m, tmp_path / "bj.mat")
    mat = loadmat(tmp_path / "bj.mat")
    import json

    assert model_from_dict(json.loads(str(mat["model_json"][0]))).to_dict() == m.to_dict()
    np.testing.assert_array_equal(mat["F"], m.F)
    try:
        import control  # noqa: F401
    except ImportError:
        pass
    else:
        sc = auvsid.model.to_control(m)
        np.testing.assert_array_equal(sc.A, m.to_scipy().A)
        assert list(sc.input_labels) == ["u0"]
    theta, names = to_theta(m, "polynomial")
    assert names == ["y0: b[u0](0)", "y0: b[u0](1)", "y0: c1", "y0: d1", "y0: f1[u0]"]
    m2 = from_theta(m, theta * 0.9, "polynomial")
    assert m2.C[0, 1] == pytest.approx(0.27) and m2.y_offset[0] == 2.0


def test_fitted_model_saves_uncertainty(tmp_path):
    u = _white(500, 1, 12)
    y = lfilter(B2, A2, u[:, 0]) + 0.1 * _white(500, 1, 13)[:, 0]
    m = ARX(2, 2, 1).fit(u, y, dt=0.5, u_names=["rudder"], y_names=["yaw"]).model_
    m.save(tmp_path / "arx.json")
    back = auvsid.load_model(tmp_path / "arx.json")
    np.testing.assert_array_equal(back.uncertainty.covariance, m.uncertainty.covariance)
    assert back.uncertainty.names[0] == "yaw: a1[yaw]" and back.dt == 0.5


# ----------------------------------------------------------------------------- selection


def test_select_orders_information_criteria_and_validation():
    rng = np.random.default_rng(14)
    u = rng.normal(size=(1500, 1))
    y = lfilter(B2, A2, u[:, 0]) + lfilter([1.0], A2, 0.1 * rng.normal(size=1500))
    for crit in ("aic", "bic", "aicc", "fpe", "validation"):
        est = select_orders("arx", u, y, na=[1, 2, 3, 4], nb=[1, 2, 3], nk=1, criterion=crit)
        # BIC is consistent; the others may add one negligible term (Ljung 1999, §16.4)
        ok = [(2, 2)] if crit == "bic" else [(2, 2), (3, 2), (2, 3)]
        assert (est.na, est.nb) in ok, (crit, est.na, est.nb)
        assert est.selection_["criterion"] == crit and len(est.selection_["table"]) == 12
    est = select_orders("oe", u, lfilter([0.0, 1.0, 0.5], F1, u[:, 0]), nb=[1, 2], nf=[1, 2],
                        criterion="bic")
    assert (est.nb, est.nf) == (2, 1)


# ----------------------------------------------------------------------------- errors


def test_bad_input_one_line_errors():
    u = _white(100, 2, 15)
    y = _white(100, 1, 16)
    cases = [
        (lambda: ARX(2, 2, nk=[1, 1, 1]).fit(u, y), "nk must be"),
        (lambda: ARX(20, 20, 1).fit(u[:50], y[:50]), "data too short"),
        (lambda: OE(2, 1, 1, initial="measured").fit(u, y), "initial='measured' with F"),
        (lambda: ARMAX(2, 2, 1).fit(u, np.r_[y[:-1, 0], np.nan]), "NaN"),
        (lambda: ARX(2, 2, 1).fit(u, y[:90]), "same number of samples"),
        (lambda: select_orders("arma", u, y), "unknown family"),
        (lambda: select_orders("arx", u, y, criterion="hq"), "unknown criterion"),
        (lambda: select_orders("arx", u, y, nc=[1, 2]), "ARX has no parameter nc"),
        (lambda: PolynomialModel([[[2.0]]], [[[1.0]]], [1]), "A\\[0\\] = I"),
        (lambda: PolynomialModel([[[1.0, 0], [0, 1]], [[0.1, 0.2], [0, 0.1]]],
                                 np.zeros((2, 1, 1)), [1], C=[[1.0, 0.5], [1.0, 0.0]]),
         "full"),
    ]
    for fn, msg in cases:
        with pytest.raises((InputError, ValueError), match=msg) as info:
            fn()
        assert "\n" not in str(info.value)
    with pytest.raises(ValueError):
        ARX(na=-1).fit(u, y)


# ----------------------------------------------------------------------------- SIPPY


def test_equal_to_sippy_where_it_computes_the_same_estimator():
    pytest.importorskip("sippy_unipi")
    import contextlib
    import io

    from sippy_unipi import system_identification

    rng = np.random.default_rng(17)
    u = rng.normal(size=(400, 1))
    e = 0.3 * rng.normal(size=400)
    y = lfilter(B2, A2, u[:, 0]) + lfilter(C1, A2, e)
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arx = system_identification(y[None], u.T, "ARX", ARX_orders=[2, 2, 0])
        armax = system_identification(y[None], u.T, "ARMAX", ARMAX_orders=[2, 2, 1, 0],
                                      ARMAX_mod="OPT")
    ours = ARX(2, 2, 1).fit(u, y).model_
    np.testing.assert_allclose(ours.A[1:, 0, 0], np.asarray(arx.DENOMINATOR[0][0])[1:3],
                               atol=1e-10)
    np.testing.assert_allclose(ours.B[0, 0], np.asarray(arx.NUMERATOR[0][0])[:2], atol=1e-10)
    ours = ARMAX(2, 2, 1, 1, initial="measured").fit(u, y).model_
    np.testing.assert_allclose(ours.A[1:, 0, 0], np.asarray(armax.DENOMINATOR[0][0])[1:3],
                               atol=1e-6)
    np.testing.assert_allclose(ours.C[0, 1], np.asarray(armax.NUMERATOR_H[0][0])[1], atol=1e-6)


def test_bench_json_claims():
    """docs/theory/polynomial.md: equal to SIPPY where it computes the same estimator, and
    faster, as bench/polynomial.py recorded."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "results" / "polynomial.json"
    if not path.is_file():
        pytest.skip("bench/results/polynomial.json not written (run bench/polynomial.py)")
    res = json.loads(path.read_text())
    same = [c for c in res["cases"] if c["same_estimator"]]
    assert {c["family"] for c in same} == {"ARX", "ARMAX", "OE"}
    for c in same:
        assert c["max_abs_coefficient_difference"] <= res["same_tol"] == 1e-6, c["case"]
    for c in res["cases"]:
        assert c["speedup"] > 1.0, c["case"]
        if not c["same_estimator"]:
            assert c["max_abs_coefficient_difference"] > res["same_tol"], c["case"]


def test_identify_tries_arx_and_method_arx_searches_its_orders():
    rng = np.random.default_rng(19)
    u = rng.normal(size=(600, 1))
    y = (lfilter(B2, A2, u[:, 0]) + lfilter([1.0], A2, 0.05 * rng.normal(size=600)))[:, None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # linear, centred (an option NARX does not take: its stage is left out, for time)
        auto = auvsid.identify(u, y, harmonics=None, feedback_harmonics=None, center=True)
        m = auvsid.identify(u, y, method="arx")
        given = auvsid.identify(u, y, method="arx", na=2, nb=2, nk=1)
    reason = auto.provenance["selection"]["reason"]
    assert "stage 3b: arx" in reason
    # kept only with the acceptance margin: here the subspace model validates as well
    assert isinstance(auto, PolynomialModel) == ("not above" not in reason)
    assert isinstance(m, PolynomialModel) and m.provenance["selection"]["method"] == "arx"
    assert len([c for c in m.provenance["selection"]["candidates"] if c["method"] == "arx"]) == 10
    np.testing.assert_allclose(given.A[1:, 0, 0], A2[1:], atol=0.02)
    with pytest.raises(ValueError, match="does not take"):
        auvsid.identify(u, y, method="arx", past=3)
