"""The docs/theory/auv-model.md lifted AUV model: acceptance numbers on simulated REMUS data,
exactness, bad input.

Records: ``auvsid.experiments.records.remus_record`` (remus100-fossen, multisines rpm
1100 ± 250, rudder ±10°,
stern ±25° with a weak pitch/depth hold, 1500 s at 10 Hz, from rest); identify on the first
60 %, free run from rest over the whole record, score the last 40 % (issue 10 "Done means").
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from auvsid._numba import python_version
from auvsid._validation import InputError
from auvsid.auv import (
    AUVLifted,
    AUVLiftedModel,
    LiftingSpec,
    command_lags,
    euler_attitude,
    fit_lifted,
    load_model,
    model_from_dict,
)
from auvsid.auv.attitude import attitude_step
from auvsid.auv.fit import check_validation_window, regressor_matrix, solve_regression
from auvsid.experiments.records import add_eiv_noise, remus_record
from auvsid.identify import IdentificationWarning
from auvsid.metrics import fit_percent
from auvsid.model import DivergenceWarning

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def records():
    """Clean docs/theory/auv-model.md records, one per seed (about 3 s each to simulate)."""
    return {s: remus_record(seed=s) for s in SEEDS}


@pytest.fixture(scope="module")
def clean_models(records):
    """The default recipe (docs/theory/selection.md defaults, gated SIV) on each clean record's
    first 60 %."""
    out = {}
    for s, rec in records.items():
        ne = rec.split_index(0.6)
        out[s] = AUVLifted().fit(rec.u[:ne], rec.y[:ne], dt=rec.dt).model_
    return out


def _scores(model, rec, u=None):
    ne = rec.split_index(0.6)
    ys = model.simulate(rec.u if u is None else u)
    return fit_percent(rec.y_clean[ne:], ys[ne:])


# ---------------------------------------------------------------------- acceptance numbers
@pytest.mark.parametrize("seed", SEEDS)
def test_clean_free_run_fit_meets_issue_10(records, clean_models, seed):
    # issue 10: clean data >= 95 / 90 / 88 % on u / q / r (the targets of issue 10; the
    # measured values are in bench/results/auv_lifting.json)
    fits = _scores(clean_models[seed], records[seed])
    assert fits[0] >= 95.0 and fits[4] >= 90.0 and fits[5] >= 88.0, fits
    assert np.all(fits >= 85.0), fits  # v, w, p well above the seed structure too


@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_free_run_fit_meets_issue_10(records, seed):
    # issue 10: 20 dB EIV noise on inputs and outputs >= 85 / 80 / 75 % on u / q / r
    # (docs/theory/auv-model.md: 88.5 / 83.7 / 80.4 mean, worst 86.4 / 77.9 / 72.2).  Noise mode:
    # stronger ridge
    # (docs/theory/selection.md "expose the ridge as noise mode"); the SIV gate rejects SIV on noisy
    # data (docs/theory/auv-model.md
    # step 6.4).  Scored against the noise-free outputs, simulated from the measured commands.
    rec = add_eiv_noise(records[seed], 20.0, seed=seed)
    ne = rec.split_index(0.6)
    est = AUVLifted(ridge=1e-2).fit(rec.u[:ne], rec.y[:ne], dt=rec.dt)
    fits = _scores(est.model_, rec)
    assert fits[0] >= 85.0 and fits[4] >= 80.0 and fits[5] >= 75.0, fits


def test_siv_gate_records_its_decision(clean_models):
    gate = clean_models[0].provenance["siv_gate"]
    assert gate["kept"] is True and gate["siv"] >= gate["ls"] - 0.5  # docs/theory/selection.md
    assert clean_models[0].provenance["siv_applied"] is True


# ---------------------------------------------------------------------- ingredients
def test_attitude_reconstruction_accuracy(records):
    # docs/theory/auv-model.md: on clean data the reconstruction error is < 0.0063 rad
    rec = records[0]
    att = euler_attitude(rec.y[:, 3:6], rec.dt)
    err = np.abs(att - rec.eta[:, 3:5]).max(axis=0)
    assert np.all(err < 0.0063), err
    # the literal forward-Euler sub-steps are first order: the midpoint rule is >= 5x closer
    err_e = np.abs(euler_attitude(rec.y[:, 3:6], rec.dt, midpoint=False)
                   - rec.eta[:, 3:5]).max(axis=0)
    assert err_e.max() > 5 * err.max()


def test_attitude_kernel_numba_equals_python():
    rng = np.random.default_rng(3)
    args = [(float(a), float(b), *rng.normal(0, 0.2, 6)) for a, b in rng.normal(0, 0.5, (20, 2))]
    py = python_version(attitude_step)
    for a in args:
        for mid in (True, False):
            r1 = attitude_step(*a, 0.1, 5, 0.98, mid)
            r2 = py(*a, 0.1, 5, 0.98, mid)
            assert np.allclose(r1, r2, rtol=0, atol=1e-12)


def test_attitude_pure_rotations_exact():
    # constant q only: θ grows linearly, φ stays 0 (θ̇ = q cos φ)
    rates = np.tile([0.0, 0.05, 0.0], (101, 1))
    att = euler_attitude(rates, 0.1)
    assert np.allclose(att[:, 1], 0.005 * np.arange(101), atol=1e-13)
    assert np.all(att[:, 0] == 0.0)
    # leak: φ decays by exp(-dt/τ) per sample with zero rates after an initial roll
    att = euler_attitude(np.zeros((11, 3)), 0.1, roll_leak=5.0, phi0=0.2)
    assert att[-1, 0] == pytest.approx(0.2 * np.exp(-10 * 0.1 / 5.0), rel=1e-12)


def test_command_lags_first_order_exact():
    # docs/theory/auv-model.md: ũ(k) = a ũ(k-1) + (1 - a) u(k-1) from ũ(0) = 0; a unit step gives 1
    # - a^k
    dt, T = 0.1, (1.0, 0.1, None)
    u = np.ones((30, 3))
    ut = command_lags(u, dt, T)
    k = np.arange(30)
    assert np.allclose(ut[:, 0], 1 - np.exp(-dt / 1.0) ** k, atol=1e-14)
    assert np.allclose(ut[:, 1], 1 - np.exp(-dt / 0.1) ** k, atol=1e-14)
    assert np.array_equal(ut[:, 2], u[:, 2])  # no lag: passed through


def test_simulation_uses_the_identification_features_exactly(clean_models, records):
    # the free run and the regression share one feature kernel: regress the model's own free
    # run on its lifted regressors (same lifting, no ridge) and recover Θ to round-off
    m = clean_models[0]
    rec = records[0]
    ys, st = m.simulate(rec.u, return_states=True)
    X, Z = m.lifting.features(st[:, 6:9], ys, st[:, 9:11])
    Phi = regressor_matrix(ys[:-1], X[:-1], Z[:-1])
    theta = solve_regression(Phi, ys[1:], np.zeros(Phi.shape[1]))
    assert np.allclose(theta[:6].T, m.A, atol=1e-7)
    assert np.allclose(theta[6:-1].T, m.M, atol=1e-6 * np.abs(m.M).max())
    assert np.allclose(theta[-1], m.b, atol=1e-7)


def test_one_step_prediction_is_the_regression(clean_models, records):
    m, rec = clean_models[0], records[0]
    e = m.lifted_inputs(rec.u, rec.y)
    direct = rec.y[:-1] @ m.A.T + e[:-1] @ m.M.T + m.b
    yp = m.predict(rec.u, rec.y, steps=1)
    assert np.all(np.isnan(yp[0]))
    assert np.allclose(yp[1:], direct, atol=1e-12)
    y5 = m.predict(rec.u, rec.y, steps=5)
    assert np.all(np.isnan(y5[:5])) and np.all(np.isfinite(y5[5:]))
    ne = rec.split_index(0.6)
    f1 = fit_percent(rec.y[ne:], yp[ne:])
    f5 = fit_percent(rec.y[ne:], y5[ne:])
    assert np.all(f1 >= f5 - 1e-9) and f5[4] > 95.0


def test_ablation_each_ingredient_matters(records):
    # docs/theory/auv-model.md: without the u²-scheduled fins, the attitude or the rpm lag, q (or u)
    # collapses
    rec = records[0]
    ne = rec.split_index(0.6)
    full = _scores(fit_lifted(rec.u[:ne], rec.y[:ne], rec.dt, LiftingSpec(siv=False)), rec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        no_att = _scores(fit_lifted(rec.u[:ne], rec.y[:ne], rec.dt,
                                    LiftingSpec(attitude=False, siv=False)), rec)
        no_sched = _scores(fit_lifted(rec.u[:ne], rec.y[:ne], rec.dt,
                                      LiftingSpec(sched=False, siv=False)), rec)
    assert full[4] > np.nan_to_num(no_att[4], nan=-1e9) + 5
    assert full[4] > np.nan_to_num(no_sched[4], nan=-1e9) + 5


# ---------------------------------------------------------------------- model contract
def test_save_load_roundtrip_records_every_option(clean_models, records, tmp_path):
    m = clean_models[1]
    p = tmp_path / "auv.json"
    m.save(p)
    m2 = load_model(p)
    assert isinstance(m2, AUVLiftedModel)
    assert m2.spec == m.spec
    opts = m2.to_dict()["lifting"]["spec"]
    assert set(opts) >= {"hu", "hy", "hs", "margin", "lags", "attitude", "sched", "deflate",
                         "roll_leak", "ridge", "siv", "kinematics", "coupling"}
    u = records[1].u[:2000]
    assert np.array_equal(m.simulate(u), m2.simulate(u))
    assert isinstance(model_from_dict(m.to_dict()), AUVLiftedModel)


def test_nonlinearities_report_every_block(clean_models):
    cur = clean_models[0].nonlinearities(40)
    assert [c["name"] for c in cur["inputs"]] == ["n_cmd", "delta_r", "delta_s"]
    assert len(cur["feedback"]) == 6 and len(cur["scheduled"]) == 2
    assert [c["name"] for c in cur["attitude"]] == ["theta", "phi"]
    for c in cur["inputs"] + cur["scheduled"] + cur["attitude"]:
        assert c["response"].shape == (40, 6) and c["x"].shape == (40,)
        # rank-1 split reproduces the block's contribution when σ2/σ1 is small
        assert 0 <= c["sigma_ratio"] <= 1


def test_is_a_sibling_of_the_hammerstein_model(clean_models):
    from auvsid.model import HammersteinModel, LiftedLinearPart, Model

    m = clean_models[0]
    assert isinstance(m, Model) and isinstance(m, LiftedLinearPart)
    assert not isinstance(m, HammersteinModel)
    assert m.M1.shape == (6, m.spec.n_xi) and m.M2.shape == (6, m.spec.n_zeta)
    assert np.array_equal(m.C, np.eye(6)) and not np.any(m.N)
    for name in ("linearize", "operating_point", "similarity_transform",
                 "deattenuate_inputs"):  # no meaning for a state = outputs model
        assert not hasattr(m, name)
    with pytest.warns(UserWarning, match="linear part only"):
        ss = m.to_scipy()
    np.testing.assert_array_equal(ss.A, m.A)
    assert ss.B.shape == (6, m.n_lifted)
    with pytest.raises(InputError, match="has no linearisation"):
        m.to_scipy(linearize_at=[0.5, 0.0, 0.0])


def test_divergence_guard_returns_nan(clean_models, records):
    m = model_from_dict(clean_models[0].to_dict())
    m.A = 1.3 * m.A
    with pytest.warns(DivergenceWarning, match="diverged at sample"):
        ys = m.simulate(records[0].u[:3000])
    first = np.flatnonzero(np.isnan(ys[:, 0]))[0]
    assert np.all(np.isnan(ys[first:])) and np.all(np.isfinite(ys[:first]))


# ---------------------------------------------------------------------- bad input
def test_bad_shapes_and_nan_are_input_errors(records):
    rec = records[0]
    with pytest.raises(InputError, match="6 column"):
        fit_lifted(rec.u, rec.y[:, :5], rec.dt)
    y = rec.y.copy()
    y[10, 2] = np.nan
    with pytest.raises(InputError, match="NaN|finite"):
        fit_lifted(rec.u, y, rec.dt)
    with pytest.raises(InputError, match="hu"):
        LiftingSpec(hu=-1)
    yd = rec.y.copy()
    yd[:, 3:6] = np.degrees(yd[:, 3:6])  # rates in deg/s: never a silently wrong attitude
    with pytest.raises(InputError, match="deg/s"):
        AUVLifted().fit(rec.u, yd, dt=rec.dt)


def test_flat_validation_window_warns(records):
    rec = records[0]
    y = rec.y[:4000].copy()
    y[3000:] = y[3000] + 1e-6 * np.random.default_rng(0).standard_normal((1000, 6))
    with pytest.warns(IdentificationWarning, match="almost no variance"):
        bad = check_validation_window(y, 3000)
    assert bad == [0, 1, 2, 3, 4, 5]
    with pytest.warns(IdentificationWarning, match="almost no variance"):
        AUVLifted(siv="gated").fit(rec.u[:4000], y, dt=rec.dt)


def test_numpy_fallback_equals_numba(clean_models, records, tmp_path):
    # every kernel (lags, attitude, features, free run, k-step prediction) run as plain
    # Python (AUVSID_DISABLE_NUMBA=1, in a subprocess) equals the compiled run to 1e-12
    import json
    import os
    import subprocess
    import sys

    m, rec = clean_models[2], records[2]
    n = 1500
    m.save(tmp_path / "m.json")
    np.save(tmp_path / "uy.npy", np.hstack([rec.u[:n], rec.y[:n]]))
    code = (
        "import numpy as np, sys; from auvsid.auv import load_model, fit_lifted, LiftingSpec\n"
        "d = np.load(sys.argv[1] + '/uy.npy'); u, y = d[:, :3], d[:, 3:]\n"
        "m = load_model(sys.argv[1] + '/m.json')\n"
        "f = fit_lifted(u, y, 0.1, LiftingSpec(), siv=True)\n"
        "np.save(sys.argv[1] + '/out.npy', np.hstack([m.simulate(u), m.predict(u, y, 3),"
        " f.simulate(u)]))\n"
        "from auvsid._numba import HAVE_NUMBA; print(HAVE_NUMBA)\n")
    # both routes in a fresh process with the same environment (one BLAS thread), so the
    # comparison does not depend on the thread count an earlier test left in this process
    base = {k: v for k, v in os.environ.items() if k != "AUVSID_DISABLE_NUMBA"}
    base.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    outs = {}
    for flag, env in (("False", {**base, "AUVSID_DISABLE_NUMBA": "1"}), ("True", base)):
        res = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr[-2000:]
        if flag == "True" and res.stdout.strip() == "False":
            pytest.skip("numba is not installed: no compiled route to compare with")
        assert res.stdout.strip() == flag
        outs[flag] = np.load(tmp_path / "out.npy")
    out, ref = outs["False"], outs["True"]
    assert np.isfinite(ref).any()
    assert np.allclose(out, ref, rtol=0, atol=1e-12, equal_nan=True)
    assert json.loads((tmp_path / "m.json").read_text())["type"] == "AUVLiftedModel"
