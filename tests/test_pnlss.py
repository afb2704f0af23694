"""Polynomial nonlinear state-space model and its simulation-error fit (auvsid.identify.pnlss)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auvsid._numba import python_version
from auvsid._validation import InputError
from auvsid.identify.pnlss import PNLSS, pack, pnlss_problem
from auvsid.kernels.pnlss import monomial_exponents, pnlss_free_run, pnlss_sensitivity
from auvsid.model import load_model
from auvsid.model.pnlss import PNLSSModel

SILVERBOX = Path("/work/shared/datasets/silverbox")


def _system():
    """A stable 2-state, 1-input, 1-output PNLSS system with degrees 2 and 3."""
    P = monomial_exponents(2)
    rng = np.random.default_rng(3)
    E = 0.03 * rng.standard_normal((2, P.shape[0]))
    F = 0.02 * rng.standard_normal((1, P.shape[0]))
    return PNLSSModel([[0.7, 0.2], [-0.3, 0.5]], [[1.0], [0.4]], [[1.0, -0.5]], [[0.1]], E, F,
                      exponents=P, state_scale=[1.5, 1.0], u_offset=[0.2], y_offset=[-0.1])


def _data(model, n=300, seed=0):
    u = np.random.default_rng(seed).uniform(-1, 1, (n, 1)) + 0.2
    return u, model.simulate(u, x0=[0.3, -0.2])


def test_monomials_and_zeta():
    P = monomial_exponents(2, (2, 3))
    assert P.shape == (7, 2) and set(P.sum(axis=1)) == {2, 3}
    m = _system()
    x = np.array([0.6, -1.1])
    z = x / m.state_scale
    assert np.allclose(m.zeta(x), [np.prod(z ** e) for e in P], rtol=1e-14)


def test_step_agrees_with_free_run():
    m = _system()
    u, y = _data(m, 40)
    x = np.array([0.3, -0.2])
    for k in range(40):
        x, yk = m.step(x, u[k])
        assert np.allclose(yk, y[k], rtol=0, atol=1e-13)


def test_analytic_jacobian_equals_finite_differences():
    m = _system()
    u, y = _data(m, 120)
    prob, theta = pnlss_problem(m, [u[:60], u[60:]], [y[:60], y[60:]], [[0.3, -0.2], [0.1, 0.4]])
    J = prob.jacobian(theta)
    Jfd = np.zeros_like(J)
    for j in range(len(theta)):
        h = 1e-6 * max(1.0, abs(theta[j]))
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        Jfd[:, j] = (prob.residuals(tp) - prob.residuals(tm)) / (2 * h)
    assert np.allclose(J, Jfd, rtol=1e-6, atol=1e-7 * np.abs(J).max())


def test_numba_kernel_equals_numpy_kernel():
    m = _system()
    u, _ = _data(m, 80)
    du = np.ascontiguousarray(u - m.u_offset)
    x0 = np.array([0.3, -0.2])
    args = (*m._args(), du, x0, 1e3)
    for f in (pnlss_free_run, pnlss_sensitivity):
        a, b = f(*args), python_version(f)(*args)
        for p, q in zip(a, b, strict=True):
            assert np.allclose(p, q, rtol=1e-12, atol=1e-12)


def test_noise_free_recovery_from_perturbed_start():
    # the simulation-error criterion is not convex: some shorter records (400 or 600 samples
    # with seed 0) end, from the subspace start, in a local minimum near 2e-8 on some BLAS
    true = _system()
    u, y = _data(true, 1000, seed=1)
    est = PNLSS(order=2, max_nfev=200).fit(u, y)
    m = est.model_
    info = m.provenance["pnlss"]
    assert info["end_criterion"] <= info["start_criterion"]
    y_hat = m.simulate(u, x0=est.x0_[0])
    assert np.abs(y_hat - y).max() < 1e-8
    # held-out data: the same input-output map, not only the same training fit (both runs
    # from their own rest; scored after the start transient has decayed)
    u2, _ = _data(true, 300, seed=5)
    y2 = true.simulate(u2)
    assert np.abs(m.simulate(u2)[150:] - y2[150:]).max() < 1e-8


def test_several_experiments():
    true = _system()
    # the simulation-error criterion is not convex: from the subspace start, shorter records
    # (200 samples each with these seeds) end in a local minimum near 2e-8
    u1, y1 = _data(true, 300, seed=1)
    u2, y2 = _data(true, 300, seed=2)
    est = PNLSS(order=2, max_nfev=200).fit([u1, u2], [y1, y2])
    assert est.x0_.shape == (2, 2)
    for u, y, x0 in ((u1, y1, est.x0_[0]), (u2, y2, est.x0_[1])):
        assert np.abs(est.model_.simulate(u, x0=x0) - y).max() < 1e-8


def test_save_load_round_trip(tmp_path):
    m = _system()
    m.provenance["note"] = "x"
    m.save(tmp_path / "m.json")
    m2 = load_model(tmp_path / "m.json")
    assert isinstance(m2, PNLSSModel)
    u, _ = _data(m, 50)
    assert np.array_equal(m.simulate(u, x0=[0.1, 0.2]), m2.simulate(u, x0=[0.1, 0.2]))
    assert m2.to_dict() == m.to_dict()


def test_estimate_x0_and_y_init():
    m = _system()
    u, y = _data(m, 200)
    assert np.allclose(m.estimate_x0(u[:40], y[:40]), [0.3, -0.2], atol=1e-8)
    assert np.abs(m.simulate(u, y_init=y[:40]) - y).max() < 1e-8


def test_predict_steps():
    m = _system()
    u, y = _data(m, 60)
    p = m.predict(u, y, steps=3)
    ok = np.isfinite(p[:, 0])
    assert ok.sum() > 40 and np.abs(p[ok] - y[ok]).max() < 1e-8


@pytest.mark.parametrize("bad, match", [
    (dict(order=0), "order"),
    (dict(degrees=(1,)), "degrees"),
    (dict(max_nfev=0), "max_nfev"),
])
def test_bad_hyperparameters(bad, match):
    u, y = _data(_system(), 50)
    with pytest.raises(Exception, match=match) as exc:
        PNLSS(**bad).fit(u, y)
    assert "\n" not in str(exc.value)


def test_bad_data_one_line():
    u, y = _data(_system(), 50)
    y[3] = np.nan
    with pytest.raises(InputError, match="NaN") as exc:
        PNLSS().fit(u, y)
    assert "\n" not in str(exc.value)
    u, y = _data(_system(), 50)
    with pytest.raises(InputError, match="samples"):
        PNLSS().fit(u[:40], y[:30])
    with pytest.raises(InputError, match="shape"):
        PNLSSModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.1]], [[0.0, 0.0]])


def test_theta_layout_matches_kernel():
    m = _system()
    prob, theta = pnlss_problem(m, *_data(m, 20), [[0.0, 0.0]])
    assert prob.p_m == len(pack(m.A, m.B, m.C, m.D, m.E, m.F, np.zeros(1)))
    assert len(theta) == prob.p_m + 2


@pytest.mark.slow
@pytest.mark.skipif(not (SILVERBOX / "SNLS80mV.csv").exists() and not SILVERBOX.exists(),
                    reason="Silverbox data not available")
def test_silverbox_full_arrow_below_0p3_mV():
    from auvsid import datasets
    from auvsid.metrics import rms_error

    sb = datasets.silverbox(SILVERBOX)
    tr = sb.train
    m = PNLSS(order=2, max_nfev=300).fit(tr.u, tr.y, dt=tr.dt).model_
    d = sb.test_arrow_full
    y_sim = m.simulate(d.u, y_init=d.y[:50])
    assert 1e3 * float(rms_error(d.y, y_sim, skip=50)[0]) <= 0.3


def test_parametrisation_round_trip_and_uncertainty():
    from auvsid.model.parametrisation import from_theta, to_theta

    m = _system()
    theta, names = to_theta(m, "pnlss")
    assert len(theta) == len(names) == prob_size(m)
    m2 = from_theta(m, theta, "pnlss")
    u, _ = _data(m, 50)
    assert np.array_equal(m.simulate(u), m2.simulate(u))
    # noisy data: a covariance on the identifiable subspace, symmetric PSD, saved with the model
    true = _system()
    u, y = _data(true, 600, seed=4)
    y = y + 1e-3 * np.random.default_rng(9).standard_normal(y.shape)
    est = PNLSS(order=2, max_nfev=50).fit(u, y).model_
    unc = est.uncertainty
    assert unc is not None and unc.parametrisation == "pnlss"
    assert np.allclose(unc.covariance, unc.covariance.T) and np.all(np.isfinite(unc.std()))
    assert np.linalg.eigvalsh(unc.covariance).min() > -1e-12 * np.abs(unc.covariance).max()
    # the output offset is identifiable: its standard deviation is positive and small
    k = unc.names.index("y_offset[0]")
    assert 0 < unc.std()[k] < 1e-2
    assert PNLSSModel.from_dict(est.to_dict()).uncertainty.names == unc.names


def prob_size(m):
    return m.A.size + m.B.size + m.C.size + m.D.size + m.E.size + m.F.size + m.n_outputs


def test_bench_refine_pnlss_block():
    # bench/results/refine.json (bench/refine.py, block silverbox.pnlss): the acceptance line
    import json

    path = Path(__file__).resolve().parents[1] / "bench" / "results" / "refine.json"
    if not path.exists():
        pytest.skip("bench/results/refine.json not written yet")
    block = json.loads(path.read_text()).get("silverbox", {}).get("pnlss")
    if block is None:
        pytest.skip("bench/refine.py has not written its silverbox.pnlss block")
    assert set(block["rms_mv"]) == {"test_multisine", "test_arrow_full",
                                    "test_arrow_no_extrapolation"}
    assert block["rms_mv"]["test_arrow_full"] <= 0.3
    assert max(block["rms_mv"].values()) <= 0.3
    assert block["fit"]["end_criterion"] <= block["fit"]["start_criterion"]
    assert block["fit_s"] > 0 and block["samples"] > 0
