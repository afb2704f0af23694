"""Prediction-error / output-error refinement (auvsid.refine, docs/theory/pem.md).

Noise-free recovery of the true model from a perturbed start (compared by invariants: the
Markov parameters, never raw matrices), the analytic Jacobian against central finite
differences, the compiled kernel against its NumPy twin, several experiments against a
second route (the criterion recomputed through the model's own ``simulate``), the never-worse
guard, stability, the Kalman gain of the prediction focus, save/load and bad input.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import auvsid
from auvsid._numba import python_version
from auvsid._validation import InputError
from auvsid.basis import FeedbackBasis, FourierBasis
from auvsid.identify.pem import refine, refinement_problem
from auvsid.kernels.pem import prediction_residuals, simulation_residuals
from auvsid.model import HammersteinModel, model_from_dict
from auvsid.model.parametrisation import from_theta, parametrisations, to_theta


def markov(m, k=30):
    """Markov parameters [N, C M, C A M, ...] of the lifted linear part, (k + 1, l, r_e)."""
    out, P = [m.N], np.eye(m.n_states)
    for _ in range(k):
        out.append(m.C @ P @ m.M)
        P = m.A @ P
    return np.array(out)


def linear_system():
    A = np.array([[0.85, 0.25, 0.0], [-0.25, 0.85, 0.1], [0.0, 0.0, 0.5]])
    B = np.array([[1.0, 0.0], [0.3, 1.0], [0.0, 0.7]])
    C = np.array([[1.0, 0.0, 0.5], [0.2, 1.0, 0.0]])
    D = np.zeros((2, 2))
    return HammersteinModel(A, B, C, D, dt=0.1)


def perturbed(m, rng, scale):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = HammersteinModel.from_dict(m.to_dict())
    out.A = m.A + scale * rng.standard_normal(m.A.shape)
    out.M = m.M + scale * rng.standard_normal(m.M.shape)
    out.C = m.C + scale * rng.standard_normal(m.C.shape)
    return out


def feedback_system():
    rng = np.random.default_rng(3)
    u = rng.uniform(-1, 1, (1200, 1))
    ib = FourierBasis.from_data(u, 2)
    fb = FeedbackBasis.from_data(np.linspace(-3, 3, 200)[:, None], 2)
    A = np.array([[0.7, 0.3], [-0.3, 0.6]])
    M = 0.3 * rng.standard_normal((2, 8))
    M[:, 4:] *= 0.3
    m = HammersteinModel(A, M, np.array([[1.0, 0.5]]), np.zeros((1, 8)), input_basis=ib,
                         feedback_basis=fb)
    return m, u


@pytest.fixture(scope="module")
def linear_data():
    m = linear_system()
    u = np.random.default_rng(0).standard_normal((800, 2))
    return m, u, m.simulate(u, x0=[1.0, -0.5, 0.2])


def test_recovers_the_true_linear_model(linear_data):
    true, u, y = linear_data
    start = perturbed(true, np.random.default_rng(1), 0.03)
    m = refine(start, u, y)
    rec = m.provenance["refinement"]
    assert rec["accepted"] and rec["end_criterion"] < 1e-20 < rec["start_criterion"]
    assert np.abs(markov(m) - markov(true)).max() < 1e-8
    assert np.abs(np.sort_complex(np.linalg.eigvals(m.A))
                  - np.sort_complex(np.linalg.eigvals(true.A))).max() < 1e-8
    # the estimated initial state reproduces the record
    y_hat = m.simulate(u, x0=rec["x0"][0])
    assert np.abs(y_hat - y).max() < 1e-8


def test_recovers_a_hammerstein_model_with_feedback():
    true, u = feedback_system()
    y = true.simulate(u, x0=[0.3, 0.1])
    start = perturbed(true, np.random.default_rng(2), 0.02)
    m = refine(start, u, y)
    assert np.abs(markov(m) - markov(true)).max() < 1e-8
    assert np.abs(m.simulate(u, x0=m.provenance["refinement"]["x0"][0]) - y).max() < 1e-8


@pytest.mark.parametrize("focus", ["simulation", "prediction"])
def test_analytic_jacobian_equals_finite_differences(focus):
    true, u = feedback_system()
    y = true.simulate(u[:400], x0=[0.3, 0.1]) + 0.01 * np.random.default_rng(4).standard_normal(
        (400, 1))
    start = perturbed(true, np.random.default_rng(5), 0.02)
    prob, th = refinement_problem(start, [u[:200], u[200:400]], [y[:200], y[200:]],
                                  focus=focus)
    r, J, ok = prob.evaluate(th, want_jac=True)
    assert ok and J.shape == (r.size, th.size)
    h = 1e-6
    Jfd = np.empty_like(J)
    for i in range(th.size):
        e = np.zeros_like(th)
        e[i] = h
        Jfd[:, i] = (prob.evaluate(th + e)[0] - prob.evaluate(th - e)[0]) / (2 * h)
    np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-6 * np.abs(J).max())


def test_compiled_kernels_equal_numpy_twins():
    true, u = feedback_system()
    y = true.simulate(u[:150], x0=[0.3, 0.1])
    prob, th = refinement_problem(true, u[:150], y, focus="simulation")
    A, M, C, N1, _, x0s = prob.unpack(th)
    for with_n2 in (False, True):  # with the feedthrough N2 the output solves its loop
        N2 = 0.05 * np.arange(1.0, 5.0)[None] if with_n2 else prob.n2(th)
        p = prob.p + (N2.size if with_n2 else 0)
        args = (A, M, C, N1, N2, with_n2, x0s[0], prob.xi[0], prob.yd[0], *prob.fb,
                prob.limit, True)
        J1, J2 = np.zeros((150, 1, p)), np.zeros((150, 1, p))
        E1, s1 = simulation_residuals(*args, J1)
        E2, s2 = python_version(simulation_residuals)(*args, J2)
        assert s1 == s2 == -1
        np.testing.assert_allclose(E1, E2, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(J1, J2, rtol=1e-12, atol=1e-13)
    prob, th = refinement_problem(true, u[:150], y, focus="prediction")
    A, M, C, N1, K, x0s = prob.unpack(th)
    args = (A, M, C, N1, K, x0s[0], prob.e[0], prob.Gm[0], prob.yd[0], prob.limit, True)
    J1, J2 = np.zeros((150, 1, prob.p)), np.zeros((150, 1, prob.p))
    E1, _ = prediction_residuals(*args, J1)
    E2, _ = python_version(prediction_residuals)(*args, J2)
    np.testing.assert_allclose(E1, E2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(J1, J2, rtol=1e-12, atol=1e-13)


def test_several_experiments_criterion_by_a_second_route(linear_data):
    # noisy experiments, each with its own initial state: the refined criterion equals the
    # one recomputed from the refined model's own free runs from the recorded initial states
    true, _, _ = linear_data
    rng = np.random.default_rng(6)
    us = [rng.standard_normal((300, 2)), rng.standard_normal((500, 2))]
    ys = [true.simulate(u, x0=x0) + 0.05 * rng.standard_normal((u.shape[0], 2))
          for u, x0 in zip(us, ([1.0, 0.0, 0.0], [0.0, -2.0, 1.0]), strict=True)]
    start = perturbed(true, np.random.default_rng(7), 0.02)
    m = refine(start, us, ys)
    rec = m.provenance["refinement"]
    assert rec["n_experiments"] == 2 and len(rec["x0"]) == 2
    w = 1.0 / np.concatenate(ys).std(axis=0)
    res = np.concatenate([((m.simulate(u, x0=x0) - y) * w).ravel()
                          for u, y, x0 in zip(us, ys, rec["x0"], strict=True)])
    assert float(res @ res / res.size) == pytest.approx(rec["end_criterion"], rel=1e-9)
    assert rec["end_criterion"] < rec["start_criterion"]
    # the noise is white with std 0.05: the criterion is near its floor
    floor = float(np.mean((0.05 * w) ** 2))
    assert floor * 0.8 < rec["end_criterion"] < floor * 1.1
    # the measured-start window: the first 20 samples of each experiment are not scored
    mw = refine(start, us, ys, y_init=[y[:20] for y in ys])
    rw = mw.provenance["refinement"]
    assert rw["skip"] == [20, 20] and rw["end_criterion"] < rw["start_criterion"]
    w = 1.0 / np.concatenate([y[20:] for y in ys]).std(axis=0)  # weights of the scored part
    res = np.concatenate([((mw.simulate(u, x0=x0) - y)[20:] * w).ravel()
                          for u, y, x0 in zip(us, ys, rw["x0"], strict=True)])
    assert float(res @ res / res.size) == pytest.approx(rw["end_criterion"], rel=1e-9)
    # the same experiments given as IOData give the same model
    from auvsid.io import IOData
    data = [IOData(0.1 * np.arange(u.shape[0]), u, y, 0.1) for u, y in zip(us, ys, strict=True)]
    m2 = refine(start, data)
    np.testing.assert_allclose(markov(m2), markov(m), rtol=0, atol=1e-10)


def test_never_worsens_the_criterion(linear_data, monkeypatch):
    true, u, y = linear_data
    noisy = y + 0.2 * np.random.default_rng(8).standard_normal(y.shape)
    for scale in (0.0, 0.05):
        start = perturbed(true, np.random.default_rng(9), scale)
        rec = refine(start, u, noisy, max_nfev=3).provenance["refinement"]
        assert rec["end_criterion"] <= rec["start_criterion"]
    # an optimiser that ends above the start: the start is returned, and said so
    from scipy import optimize

    real = optimize.least_squares

    def worse(fun, x0, **kw):
        res = real(fun, x0, **{**kw, "max_nfev": 1})
        res.x = x0 + 0.05
        res.cost = 0.5 * float(np.sum(fun(res.x) ** 2))
        return res

    monkeypatch.setattr(optimize, "least_squares", worse)
    start = perturbed(true, np.random.default_rng(10), 0.01)
    m = refine(start, u, noisy, restarts=1)
    rec = m.provenance["refinement"]
    assert not rec["accepted"] and "above the start" in rec["stop_reason"]
    assert rec["end_criterion"] == rec["start_criterion"]
    np.testing.assert_array_equal(m.A, start.A)
    np.testing.assert_array_equal(m.M, start.M)


def test_stability_is_kept():
    # data of a slightly unstable system over a short record: the unconstrained fit is
    # unstable, stable=True returns a stable model no worse than the start
    A = np.array([[1.002, 0.0], [0.0, 0.6]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        true = HammersteinModel(A, [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]], known_unstable=True)
    u = np.random.default_rng(11).standard_normal((300, 1))
    y = true.simulate(u)
    start = HammersteinModel(np.diag([0.95, 0.6]), [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]])
    m = refine(start, u, y, x0="zero")
    rec = m.provenance["refinement"]
    assert m.is_stable and rec["spectral_radius"] < 1
    assert rec["end_criterion"] <= rec["start_criterion"]
    free = refine(start, u, y, x0="zero", stable=False)
    assert free.spectral_radius > 1


def test_near_integrating_stable_start_is_refined_inside_the_unit_circle(monkeypatch):
    # a pole at 0.9995 (near-integrating, as ship yaw at a decimated rate) and a start of
    # radius 0.99916 >= 0.999: the search is kept stable with a bound above the start's own
    # radius, recovers the system exactly, and no accepted trial point leaves the circle
    from auvsid.identify.pem import _Problem, stability_bound

    true = HammersteinModel([[0.9995, 0.0], [0.2, 0.7]], [[0.05], [1.0]], [[1.0, 0.5]],
                            [[0.0]], dt=0.5)
    u = np.random.default_rng(5).standard_normal((600, 1))
    y = true.simulate(u, x0=[0.5, -0.2])
    start = HammersteinModel([[0.9991, 1e-4], [0.18, 0.72]], [[0.055], [0.95]],
                             [[1.02, 0.48]], [[0.0]], dt=0.5)
    rho0 = start.spectral_radius
    assert 0.999 < rho0 < 1
    assert stability_bound(rho0) == pytest.approx(rho0 + (1 - rho0) / 2, abs=1e-15)
    assert stability_bound(0.5) == 0.999 and stability_bound(1.0) is None
    seen = []
    evaluate = _Problem.evaluate

    def recording(self, theta, want_jac=False):
        r, J, ok = evaluate(self, theta, want_jac)
        if ok and np.all(np.isfinite(r)):
            seen.append(np.max(np.abs(np.linalg.eigvals(self.unpack(np.asarray(theta))[0]))))
        return r, J, ok

    monkeypatch.setattr(_Problem, "evaluate", recording)
    m = refine(start, u, y, uncertainty=False)
    rec = m.provenance["refinement"]
    assert rec["accepted"] and rec["end_criterion"] < 1e-20 < rec["start_criterion"]
    assert np.abs(markov(m) - markov(true)).max() < 1e-8
    assert len(seen) > 10 and max(seen) < rec["stability_bound"][0] < 1
    assert not any(r["projected"] for r in rec["runs"])


def test_prediction_focus_estimates_the_kalman_gain():
    # innovation-form data: x+ = A x + B u + K e, y = C x + e, e white
    rng = np.random.default_rng(12)
    A = np.array([[0.8, 0.2], [-0.2, 0.7]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, 0.0]])
    K = np.array([[0.5], [0.3]])
    n_s = 6000
    u = rng.standard_normal((n_s, 1))
    e = 0.3 * rng.standard_normal((n_s, 1))
    x = np.zeros(2)
    y = np.empty((n_s, 1))
    for k in range(n_s):
        y[k] = C @ x + e[k]
        x = A @ x + B @ u[k] + K @ e[k]
    start = HammersteinModel(A + 0.05, B, C, [[0.0]])
    m = refine(start, u, y, focus="prediction")
    assert m.K is not None and m.K.shape == (2, 1)
    rec = m.provenance["refinement"]
    assert rec["focus"] == "prediction" and rec["predictor_spectral_radius"] < 1
    # the one-step predictor's residuals are the innovations: criterion near var(e)/var(y)
    floor = float(np.mean(e ** 2) / y.var())
    assert rec["end_criterion"] == pytest.approx(floor, rel=0.03)
    # K is similarity-dependent: compare the predictor's invariant C A^k K
    def ck(mm):
        return np.array([mm.C @ np.linalg.matrix_power(mm.A, k) @ mm.K for k in range(5)])
    assert np.abs(ck(m) - ck(HammersteinModel(A, B, C, [[0.0]], K=K))).max() < 0.05


def test_saved_and_loaded_with_uncertainty(linear_data):
    true, u, y = linear_data
    noisy = y + 0.05 * np.random.default_rng(13).standard_normal(y.shape)
    m = refine(perturbed(true, np.random.default_rng(14), 0.01), u, noisy)
    pu = m.uncertainty
    assert pu is not None and pu.parametrisation == "hammerstein-full"
    assert "hammerstein-full" in parametrisations()
    theta, names = to_theta(m, "hammerstein-full")
    np.testing.assert_array_equal(pu.theta, theta)
    assert pu.names == names and pu.covariance.shape == (theta.size, theta.size)
    # n² similarity directions are not identifiable; the rest are
    assert pu.info["null_dimension"] == m.n_states ** 2
    # the local coordinates remove exactly those directions: a well-conditioned search
    cond = m.provenance["refinement"]["jacobian_condition"]
    assert cond["null_directions_full"] == m.n_states ** 2
    assert cond["full"] > 1e12 and cond["ddlc"] < 1e6
    same = from_theta(m, theta, "hammerstein-full")
    np.testing.assert_array_equal(same.A, m.A)
    back = model_from_dict(m.to_dict())
    np.testing.assert_array_equal(back.A, m.A)
    np.testing.assert_array_equal(back.uncertainty.covariance, pu.covariance)
    assert back.provenance["refinement"]["end_criterion"] == m.provenance[
        "refinement"]["end_criterion"]


def test_top_level_and_bad_input(linear_data):
    true, u, y = linear_data
    assert auvsid.refine is refine
    with pytest.raises(InputError, match="focus"):
        refine(true, u, y, focus="both")
    with pytest.raises(InputError, match="dt"):
        refine(true, u, y, dt=0.5)
    with pytest.raises(InputError, match="inputs"):
        refine(true, u[:, :1], y)
    with pytest.raises(InputError, match="HammersteinModel"):
        refine(object(), u, y)
    with pytest.raises(InputError, match="x0"):
        refine(true, u, y, x0="measured")
    with pytest.raises(InputError, match="NaN|nan|finite"):
        bad = y.copy()
        bad[3, 0] = np.nan
        refine(true, u, bad)


def test_identify_refine_option_chosen_by_validation():
    # a small MIMO system with output noise: identify(refine=True) validates refined
    # candidates beside the unrefined ones and records the choice
    true = linear_system()
    rng = np.random.default_rng(15)
    u = rng.standard_normal((300, 2))
    y = true.simulate(u) + 0.05 * rng.standard_normal((300, 2))
    m = auvsid.identify(u, y, method="po-moesp", max_order=4, refine=True)
    sel = m.provenance["selection"]
    assert any(c.get("refine") for c in sel["candidates"])
    assert "stage 5" in sel["reason"]
    if sel["refined"]:
        assert m.provenance["refinement"]["accepted"]
    fixed = auvsid.identify(u, y, method="po-moesp", order=3, refine=True)
    assert fixed.provenance["selection"]["refined"]
    rec = fixed.provenance["refinement"]
    assert rec["end_criterion"] <= rec["start_criterion"]
    # several experiments: refined candidates validated on held-out experiments
    mm = auvsid.identify([u[:150], u[150:]], [y[:150], y[150:]], method="po-moesp",
                         max_order=3, refine=True)
    sel = mm.provenance["selection"]
    assert sel["validation"]["kind"] == "leave-one-experiment-out"
    assert any(c.get("refine") and c["score"] is not None for c in sel["candidates"])
    with pytest.raises(InputError, match="refine"):
        auvsid.identify(u, y, refine="yes")


CD_PLAYER = Path("/work/shared/datasets/cd_player_arm/CD_player_arm.dat")


@pytest.mark.slow
@pytest.mark.skipif(not CD_PLAYER.is_file(), reason="DaISy CD player data not available")
def test_cd_player_refined_validation_fit():
    # DaISy protocol (tests/test_daisy.py): first 2/3 identify, last 1/3 validate from the
    # least-squares initial state; identify(refine=True) chooses method and order on its own
    # 75/25 split of the estimation part only (~2 min on two shared cores)
    from auvsid.metrics import fit_percent

    d = np.loadtxt(CD_PLAYER)
    u, y = d[:, :2], d[:, 2:]
    n_est = 2 * u.shape[0] // 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = auvsid.identify(u[:n_est], y[:n_est], refine=True)
    uv, yv = u[n_est:], y[n_est:]
    fit = float(np.mean(fit_percent(yv, m.simulate(uv, x0=m.estimate_x0(uv, yv)))))
    assert m.provenance["selection"]["refined"]
    assert fit >= 78.0


def test_bench_results_claims():
    # bench/results/refine.json (bench/refine.py): what its table says holds in its numbers
    import json

    path = Path(__file__).resolve().parents[1] / "bench" / "results" / "refine.json"
    if not path.is_file():
        pytest.skip("bench/results/refine.json not written yet")
    res = json.loads(path.read_text())
    for key in ("silverbox", "mimo6"):
        r = res[key]
        if "skipped" in r:
            continue
        f = r["refinement"]
        assert f["accepted"] and f["end_criterion"] <= f["start_criterion"]
        # the times are rounded to ms, the ratio is of the unrounded ones
        assert r["ratio"] == pytest.approx(r["refine_s"] / r["subspace_s"], rel=5e-3)
    assert res["mimo6"]["samples"] == 100_000 and res["mimo6"]["n"] == 6
    sb = res["silverbox"]
    if "skipped" not in sb:
        # the cubic stiffness is what the linear refinement misses: polynomial feedback
        # brings every test an order of magnitude closer
        pf = sb["polynomial_feedback"]
        assert pf["refinement"]["accepted"]
        for k, v in pf["rms_mv"].items():
            assert v < 0.1 * sb["rms_mv"]["refined"][k]
        # the named structure "sampled-cubic" (feedthrough and one past sample of the
        # feedback): the full arrow within 0.3 mV, better than the plain feedback on every
        # test, its stages chained (each from the previous end) and never worse
        sf = sb.get("sampled_feedback")
        if sf is not None:
            assert sf["rms_mv"]["test_arrow_full"] <= 0.3
            for k, v in sf["rms_mv"].items():
                assert v < pf["rms_mv"][k]
            st = sf["stages"]
            assert sf["refinement"]["start_criterion"] == st[0]["start_criterion"]
            assert sf["refinement"]["end_criterion"] == st[-1]["end_criterion"]
            for a, b in zip(st[:-1], st[1:], strict=True):
                assert b["start_criterion"] == a["end_criterion"]
            assert all(x["end_criterion"] <= x["start_criterion"] for x in st)
            assert sf["ratio"] == pytest.approx(sf["refine_s"] / sf["subspace_s"], rel=5e-3)
    cd = res["identify_cd_player"]
    if "skipped" not in cd:
        assert cd["refine"]["refined"] and cd["refine"]["validation_fit_percent"] >= 78.0
        assert cd["refine"]["validation_fit_percent"] > cd["defaults"]["validation_fit_percent"]


def test_polynomial_feedback_basis_recovery_and_gradient():
    # a Duffing-like system (cubic output feedback), the polynomial kind of the feedback
    # basis: its derivative, the refinement's Jacobian, and noise-free recovery
    from auvsid.basis import fourier_derivative, fourier_features
    from auvsid.identify.pem import add_feedback

    lo, hi = np.array([-2.0]), np.array([1.5])
    x = np.linspace(-1.9, 1.4, 7)[:, None]
    h = 1e-6
    fd = (fourier_features(x + h, lo, hi, 2, "poly") - fourier_features(x - h, lo, hi, 2,
                                                                          "poly")) / (2 * h)
    np.testing.assert_allclose(fourier_derivative(x, lo, hi, 2, "poly"), fd, rtol=1e-7, atol=1e-8)
    with pytest.raises(InputError, match="kind"):
        FourierBasis([-1.0], [1.0], 1, kind="poly")
    rng = np.random.default_rng(16)
    u = 0.5 * rng.standard_normal((1500, 1))
    lin = HammersteinModel([[1.6, -0.8], [1.0, 0.0]], [[0.1], [0.0]], [[1.0, 0.2]], [[0.0]])
    fb = FeedbackBasis.from_data(lin.simulate(u), 1, margin=1.0, kind="poly")
    true = add_feedback(lin, fb)
    true.M = true.M.copy()
    true.M[0, 1:] = [0.01, -0.05]  # quadratic and cubic stiffness
    y = true.simulate(u)
    assert np.all(np.isfinite(y))
    start = perturbed(true, np.random.default_rng(17), 0.002)
    prob, th = refinement_problem(start, u[:300], y[:300])
    r, J, _ = prob.evaluate(th, want_jac=True)
    Jfd = np.empty_like(J)
    for i in range(th.size):
        e = np.zeros_like(th)
        e[i] = 1e-6
        Jfd[:, i] = (prob.evaluate(th + e)[0] - prob.evaluate(th - e)[0]) / 2e-6
    np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-6 * np.abs(J).max())
    m = refine(start, u, y)
    assert np.abs(markov(m) - markov(true)).max() < 1e-8
    assert np.abs(m.simulate(u, x0=m.provenance["refinement"]["x0"][0]) - y).max() < 1e-8
    back = model_from_dict(m.to_dict())
    assert back.feedback_basis.kind == "poly"
    np.testing.assert_array_equal(back.simulate(u[:50]), m.simulate(u[:50]))


def test_output_offset_is_a_refined_parameter():
    # a system with an output (and input) offset, started from a wrong output offset: the
    # offset is recovered exactly (noise-free) and its Jacobian columns, including the
    # measured feedback's dependence on it in the prediction focus, equal finite differences
    true, u = feedback_system()
    u = u + 0.4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        true = HammersteinModel.from_dict({**true.to_dict(), "u_offset": [0.4],
                                           "y_offset": [0.7]})
    y = true.simulate(u, x0=[0.3, 0.1])
    start = perturbed(true, np.random.default_rng(2), 0.02)
    start.y_offset = np.array([0.62])
    theta, names = to_theta(start, "hammerstein-full")
    assert names[-1] == "y_offset[0]" and theta[-1] == 0.62
    assert from_theta(start, theta[:-1].tolist() + [0.7], "hammerstein-full").y_offset[0] == 0.7
    for focus in ("simulation", "prediction"):
        prob, th = refinement_problem(start, u[:300], y[:300], focus=focus)
        r, J, _ = prob.evaluate(th, want_jac=True)
        i = prob.p_m - 1  # the offset's column
        e = np.zeros_like(th)
        e[i] = 1e-6
        fd = (prob.evaluate(th + e)[0] - prob.evaluate(th - e)[0]) / 2e-6
        np.testing.assert_allclose(J[:, i], fd, rtol=1e-6, atol=1e-6 * np.abs(J[:, i]).max())
        if focus == "simulation":  # ∂ε/∂y_offset = I (weighted): the feedback sees ŷ - y_offset
            np.testing.assert_allclose(J[:, i], prob.w[0])
        else:  # the measured feedback ζ⊥(y - y_offset) moves the state too
            assert np.abs(J[:, i] - prob.w[0]).max() > 1e-3
    m = refine(start, u, y)
    assert abs(m.y_offset[0] - 0.7) < 1e-8
    assert np.abs(markov(m) - markov(true)).max() < 1e-8
    assert np.abs(m.simulate(u, x0=m.provenance["refinement"]["x0"][0]) - y).max() < 1e-8
    assert m.uncertainty.names[-1] == "y_offset[0]"


def test_free_run_band_of_a_refined_model_covers_with_the_offset():
    # MOESP (order 2) on the de-meaned output, started with the data's mean as the output
    # offset (biased by the static gain times the input's sample mean, several band widths)
    # and refined by output error: the offset is estimated with the model and its spread
    # is in the covariance, so the 95 % free-run band covers the noise-free validation
    # output (small Monte Carlo; bench/uncertainty.py runs M >= 100)
    from auvsid.identify import MOESP
    from auvsid.model.uncertainty import simulation_band

    A = np.array([[0.8, 0.3], [-0.3, 0.8]])
    B = np.array([[0.5], [0.2]])
    C = np.array([[1.0, 0.5]])
    true = HammersteinModel(A, B, C, [[0.0]], y_offset=[0.3])
    uv = np.random.default_rng(6).standard_normal((200, 1))
    yv = true.simulate(uv)
    cover, off_in = [], []
    for s in range(30):
        rng = np.random.default_rng(500 + s)
        u = rng.standard_normal((600, 1))
        y = true.simulate(u) + 0.1 * rng.standard_normal((600, 1))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            start = MOESP(order=2, center=False).fit(u, y - y.mean()).model_
            start.y_offset = y.mean(axis=0)
            m = refine(start, u, y)
            b = simulation_band(m, uv, method="delta")
        cover.append(np.mean((yv >= b["lower"]) & (yv <= b["upper"])))
        sd = m.uncertainty.std()[-1]
        off_in.append(abs(m.y_offset[0] - 0.3) < 1.96 * sd)
    assert np.mean(cover) >= 0.9, np.mean(cover)
    assert np.mean(off_in) >= 0.8, np.mean(off_in)


def _sampled_cubic_system():
    """A 2-state oscillator with a quadratic + cubic output feedback, its feedthrough N2 and
    one past sample of it (4 states): the structure of ``feedback="sampled-cubic"``."""
    from auvsid.identify.pem import add_feedback, add_feedback_lags

    rng = np.random.default_rng(16)
    u = 0.5 * rng.standard_normal((900, 1))
    lin = HammersteinModel([[1.6, -0.8], [1.0, 0.0]], [[0.1], [0.0]], [[1.0, 0.2]], [[0.02]])
    fb = FeedbackBasis.from_data(lin.simulate(u), 1, margin=1.0, kind="poly")
    true = add_feedback_lags(add_feedback(lin, fb))
    true.M = true.M.copy()
    true.M[0, 1:] = [0.01, -0.05]
    true.A = true.A.copy()
    true.A[0, 2:] = [0.004, -0.02]
    N = true.N.copy()
    N[0, 1:] = [0.001, -0.004]
    true.N = N
    return lin, true, u


def test_feedthrough_of_the_feedback_gradient_recovery_and_errors():
    # the feedthrough N2 of the feedback basis (the output solves its loop at every step):
    # analytic Jacobian = finite differences over two experiments, the least-squares
    # initial state exact with N2, the parametrisation round trip, and noise-free recovery
    fs, uf = feedback_system()  # Fourier bases, 4 feedback features
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fs = HammersteinModel.from_dict(fs.to_dict())
    N = fs.N.copy()
    N[:, 4:] = 0.05 * np.array([1.0, -0.5, 0.3, 0.2])
    fs.N = N
    yf = fs.simulate(uf[:400], x0=[0.3, 0.1]) + 0.01 * np.random.default_rng(4).standard_normal(
        (400, 1))
    prob, th = refinement_problem(perturbed(fs, np.random.default_rng(5), 0.02),
                                  [uf[:200], uf[200:400]], [yf[:200], yf[200:]],
                                  feedthrough=True)
    assert prob.with_n2 and prob.parametrisation == "hammerstein-feedthrough"
    r, J, ok = prob.evaluate(th, want_jac=True)
    assert ok and J.shape == (r.size, th.size)
    Jfd = np.empty_like(J)
    for i in range(th.size):
        e = np.zeros_like(th)
        e[i] = 1e-6
        Jfd[:, i] = (prob.evaluate(th + e)[0] - prob.evaluate(th - e)[0]) / 2e-6
    np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-6 * np.abs(J).max())
    _, true, u = _sampled_cubic_system()
    x0 = [0.1, -0.1, 0.0, 0.0]
    y = true.simulate(u, x0=x0)
    assert np.abs(true.estimate_x0(u, y) - x0).max() < 1e-10
    start = perturbed(true, np.random.default_rng(5), 0.002)
    theta, names = to_theta(true, "hammerstein-feedthrough")
    assert names[33:35] == ["N2[0,0]", "N2[0,1]"]  # after A (16), M (12), C (4), N1 (1)
    back = from_theta(start, theta, "hammerstein-feedthrough")
    np.testing.assert_array_equal(back.simulate(u[:100], x0=x0), y[:100])
    m = refine(start, u, y)  # a start with N2 != 0 refines its feedthrough by default
    rec = m.provenance["refinement"]
    assert rec["parametrisation"] == "hammerstein-feedthrough" and rec["accepted"]
    assert np.abs(m.simulate(u, x0=rec["x0"][0]) - y).max() < 1e-8
    assert m.uncertainty.parametrisation == "hammerstein-feedthrough"
    with pytest.raises(InputError, match="feedthrough"):
        refine(start, u, y, feedthrough=False)
    with pytest.raises(InputError, match="feedthrough"):
        refinement_problem(start, u, y, focus="prediction")
    with pytest.raises(InputError, match="feedback must be one of"):
        refine(start, u, y, feedback="cubic")


def test_sampled_cubic_configuration_chains_its_stages_and_recovers():
    # feedback="sampled-cubic" from the linear part alone: feedback basis, then its
    # feedthrough, then one past sample (n + r2 states), each stage from the previous end
    # (the criterion never rises along the chain), and the noise-free system recovered
    lin, true, u = _sampled_cubic_system()
    y = true.simulate(u, x0=[0.1, -0.1, 0.0, 0.0])
    start = HammersteinModel(lin.A + 0.002, lin.M, lin.C, lin.N)
    m = refine(start, u, y, feedback="sampled-cubic")
    rec = m.provenance["refinement"]
    st = rec["stages"]
    assert [s["n_states"] for s in st] == [2, 2, 4] and m.n_states == 4
    assert [s["feedthrough"] for s in st] == [False, True, True]
    for a, b in zip(st[:-1], st[1:], strict=True):
        assert b["start_criterion"] == a["end_criterion"]
    assert all(s["end_criterion"] <= s["start_criterion"] for s in st)
    assert rec["start_criterion"] == st[0]["start_criterion"] and rec["accepted"]
    assert rec["configuration"]["name"] == "sampled-cubic"
    assert m.feedback_basis.kind == "poly" and np.any(m.N2 != 0)
    assert np.abs(m.simulate(u, x0=rec["x0"][0]) - y).max() < 1e-8
    assert np.abs(m.simulate(u, y_init=y[:50])[50:] - y[50:]).max() < 1e-8
    same = model_from_dict(m.to_dict())
    np.testing.assert_array_equal(same.simulate(u[:80]), m.simulate(u[:80]))
    with pytest.raises(InputError, match="focus"):
        refine(start, u, y, feedback="sampled-cubic", focus="prediction")


SILVERBOX = Path("/work/shared/datasets/silverbox")


@pytest.mark.slow
@pytest.mark.skipif(not SILVERBOX.exists(), reason="Silverbox data not available")
def test_silverbox_sampled_cubic_feedback_full_arrow_below_0p3_mV():
    # standard split: PO-MOESP n = 2 on the training part, then auvsid.refine with the
    # named output-feedback structure "sampled-cubic" (bench/refine.py, block
    # silverbox.sampled_feedback); free runs from the 50-sample windows (~1.5 min)
    from auvsid import datasets
    from auvsid.identify import MOESP
    from auvsid.metrics import rms_error

    sb = datasets.silverbox(SILVERBOX)
    tr = sb.train
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = MOESP(order=2, horizon=20).fit(tr.u, tr.y, dt=tr.dt).model_
        m = refine(start, tr.u, tr.y, feedback="sampled-cubic")
    rms = {}
    for key in ("test_multisine", "test_arrow_full", "test_arrow_no_extrapolation"):
        d = getattr(sb, key)
        rms[key] = 1e3 * float(rms_error(d.y, m.simulate(d.u, y_init=d.y[:50]), skip=50)[0])
    assert rms["test_arrow_full"] <= 0.30
    assert rms["test_arrow_no_extrapolation"] <= 0.25 and rms["test_multisine"] <= 0.24
