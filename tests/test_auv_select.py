"""identify(u, y, dt) with docs/theory/selection.md AUV strategy: selection, provenance, structural
checks,
and the lifted regressors for the subspace methods (issue 10 items 2-3)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.auv import AUVLiftedModel, check_auv_structure
from auvsid.auv.model import AUVLiftedModel as _M
from auvsid.auv.subspace import LiftedSubspace, closed_loop_free_run, lifted_regressors
from auvsid.experiments.records import add_eiv_noise, remus_record
from auvsid.identify import IdentificationWarning, identify
from auvsid.metrics import fit_percent
from auvsid.model import HammersteinModel


@pytest.fixture(scope="module")
def rec():
    return remus_record(seed=4)


@pytest.fixture(scope="module")
def auto_clean(rec):
    ne = rec.split_index(0.6)
    return identify(rec.u[:ne], rec.y[:ne], dt=rec.dt)


def test_identify_chooses_the_auv_model_and_meets_the_targets(rec, auto_clean):
    m = auto_clean
    assert isinstance(m, AUVLiftedModel)
    ne = rec.split_index(0.6)
    fits = fit_percent(rec.y[ne:], m.simulate(rec.u)[ne:])
    assert fits[0] >= 95.0 and fits[4] >= 90.0 and fits[5] >= 88.0, fits  # issue 10


def test_selection_provenance_lists_every_candidate(auto_clean):
    sel = auto_clean.provenance["selection"]
    assert sel["strategy"].startswith("auv-lifted")
    changes = [c["change"] for c in sel["candidates"]]
    assert changes[0] == "default" and changes[-1] == "siv"
    # every grid value other than the current one was tried in pass 1 (docs/theory/selection.md)
    for name in ("ridge=0.0001", "ridge=0.01", "roll_leak=5", "lags=none", "hu=3", "hy=1",
                 "hs=2"):
        assert name in changes, name
    kept = [c for c in sel["candidates"] if c.get("kept") and c["change"] != "siv"]
    scores = [sel["candidates"][0]["score"]] + [c["score"] for c in kept]
    assert all(b > a + 1.0 for a, b in zip(scores, scores[1:], strict=False))  # threshold
    assert "SIV" in sel["reason"] and sel["chosen"]["siv"] == sel["siv"]


def test_noisy_data_selects_noise_mode_and_meets_targets(rec):
    noisy = add_eiv_noise(rec, 20.0, seed=4)
    ne = noisy.split_index(0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = identify(noisy.u[:ne], noisy.y[:ne], dt=noisy.dt)
    fits = fit_percent(noisy.y_clean[ne:], m.simulate(noisy.u)[ne:])
    assert fits[0] >= 85.0 and fits[4] >= 80.0 and fits[5] >= 75.0, fits  # issue 10
    assert m.provenance["selection"]["validation_score"] is not None


def test_structural_fallback_is_announced():
    rng = np.random.default_rng(0)
    u = rng.standard_normal((400, 1))
    y = np.zeros((400, 2))
    for k in range(399):
        y[k + 1] = 0.8 * y[k] + [0.5 * u[k, 0], -0.2 * u[k, 0]]
    with pytest.warns(IdentificationWarning, match="not the six body velocities.*falling back"):
        m = identify(u, y, dt=0.1)
    assert type(m) is HammersteinModel
    assert m.provenance["selection"]["searched"] is True


def test_rates_in_degrees_are_an_error(rec):
    y = rec.y.copy()
    y[:, 3:6] = np.degrees(y[:, 3:6])
    with pytest.raises(InputError, match="deg/s"):
        identify(rec.u, y, dt=rec.dt)
    u = rec.u.copy()
    u[:, 1:3] = np.degrees(u[:, 1:3])
    with pytest.raises(InputError, match="degrees"):
        identify(u, rec.y, dt=rec.dt)


def test_structure_checks(rec):
    assert check_auv_structure(rec.u, rec.y) is None
    assert "surge" in check_auv_structure(rec.u, rec.y[:, [1, 0, 2, 3, 4, 5]])
    assert "propeller" in check_auv_structure(rec.u[:, [1, 0, 2]], rec.y)


def test_named_method_or_seed_bases_bypass_the_strategy(rec):
    m = identify(rec.u[:3000], rec.y[:3000], method="regression", order=None, harmonics=None,
                 feedback_harmonics=None, dt=rec.dt)
    assert type(m) is HammersteinModel
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = identify(rec.u[:3000], rec.y[:3000], harmonics=2, feedback_harmonics=None,
                     dt=rec.dt, method="regression")
    assert type(m) is HammersteinModel


# ---------------------------------------------------------------------- item 3: subspace
def test_lifted_regressors_equal_the_model_features(auto_clean, rec):
    E, _ = lifted_regressors(rec.u, rec.y, rec.dt, lifting=auto_clean.lifting)
    assert np.array_equal(E, auto_clean.lifted_inputs(rec.u, rec.y))


def test_closed_loop_free_run_equals_the_lifted_model(auto_clean, rec):
    # the lifted AUV model written as a linear model in e (C = I): x+ = A x + M (e - ē) with
    # -M ē = b reproduces AUVLiftedModel.simulate, so subspace models on the same regressors
    # run on exactly the same closed loop
    m = auto_clean
    e_off = -np.linalg.pinv(m.M) @ m.b
    lin = HammersteinModel(m.A, m.M, np.eye(6), np.zeros_like(m.M), dt=m.dt, u_offset=e_off,
                           known_unstable=True)
    u = rec.u[:4000]
    y1 = m.simulate(u)
    y2 = closed_loop_free_run(lin, m.lifting, u, m.dt)
    assert np.allclose(y1, y2, atol=1e-9)


def test_subspace_method_on_lifted_regressors_runs(rec):
    ne = rec.split_index(0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = LiftedSubspace("eiv", order=6, horizon=2, stable=True).fit(
            rec.u[:ne], rec.y[:ne], rec.dt)
        ys = est.simulate(rec.u)
    assert est.model_.n_inputs == est.lifting_.spec.n_xi + est.lifting_.spec.n_zeta
    assert est.model_.is_stable and ys.shape == rec.y.shape
    assert not np.any(est.model_.N)
    assert not issubclass(_M, HammersteinModel)  # siblings over one protocol


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 5])
@pytest.mark.parametrize("snr", [None, 20.0])
def test_automatic_selection_on_more_seeds(seed, snr):
    # the issue-10 targets with identify(u, y, dt) (docs/theory/selection.md automatic mode) on the
    # other seeds
    # (bench/auv_lifting.py, six seeds: worst clean u/q/r 97.7/98.4/92.2, 20 dB 85.8/90.5/81.5)
    r = remus_record(seed=seed)
    if snr is not None:
        r = add_eiv_noise(r, snr, seed=seed)
    ne = r.split_index(0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = identify(r.u[:ne], r.y[:ne], dt=r.dt)
    fits = fit_percent(r.y_clean[ne:], m.simulate(r.u)[ne:])
    lo = (95.0, 90.0, 88.0) if snr is None else (85.0, 80.0, 75.0)
    assert fits[0] >= lo[0] and fits[4] >= lo[1] and fits[5] >= lo[2], fits


# ---------------------------------------------------------------- never a diverging model
def _short(rec, seconds=300.0):
    n = int(seconds / rec.dt)
    return rec.u[:n], rec.y[:n]


def test_every_candidate_diverging_falls_back_with_a_warning(rec, monkeypatch):
    """When no candidate of the search has a finite free run, the strategy declines with a
    warning that names the reason and identify's generic search answers: the returned model
    simulates to finite values (a NaN model is never returned)."""
    import auvsid.auv.select as sel

    monkeypatch.setattr(sel, "free_run_score", lambda *a, **k: (-np.inf, None))
    u, y = _short(rec)
    with pytest.raises(sel.NoUsableCandidate, match="every candidate's free run diverged"):
        sel.select_auv(u, y, rec.dt, grid=(("hy", (1,)),))
    with pytest.warns(IdentificationWarning, match="AUV lifted model not used: every candidate"):
        m = identify(u, y, dt=rec.dt)
    assert not isinstance(m, AUVLiftedModel)
    assert np.all(np.isfinite(m.simulate(u)))


def test_diverging_whole_window_refit_keeps_the_validated_split_fit(rec, monkeypatch):
    """If the refit on the whole window diverges in free run, the fit on the first
    VALIDATION_SPLIT that the search validated is returned, and provenance says so."""
    import auvsid.auv.select as sel

    u, y = _short(rec)
    n_est = int(sel.VALIDATION_SPLIT * u.shape[0])
    real = sel.free_run_score
    calls = []

    def score(model, uu, yy, n0, *a, **k):  # the whole-window check (n0 = 0) fails once
        calls.append(n0)
        if n0 == 0 and calls.count(0) == 1:
            return -np.inf, None
        return real(model, uu, yy, n0, *a, **k)

    monkeypatch.setattr(sel, "free_run_score", score)
    with pytest.warns(IdentificationWarning, match="diverged in free run"):
        m = sel.select_auv(u, y, rec.dt, grid=(("hy", (1,)),))
    assert m.provenance["selection"]["fitted_on"].startswith(f"first {sel.VALIDATION_SPLIT:g} ")
    split = sel.fit_lifted(u[:n_est], y[:n_est], rec.dt, m.spec, siv=m.provenance["siv_applied"])
    np.testing.assert_array_equal(m.simulate(u), split.simulate(u))
    # without the failure the whole window is used
    monkeypatch.setattr(sel, "free_run_score", real)
    assert sel.select_auv(u, y, rec.dt, grid=(("hy", (1,)),)).provenance["selection"][
        "fitted_on"] == "whole window"
