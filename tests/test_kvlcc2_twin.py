"""The calibrated twin of the KVLCC2 (``bench/kvlcc2_twin.py``): the MMG file ``kvlcc2-mmg``
calibrated by ``auvsid.calibrate`` on the measured MARIN zig-zags.

The fast tests check the bench's result file (``bench/results/kvlcc2_twin.json``): its
structure, that its numbers are consistent with each other, and that the tables of
``docs/benchmarks.md`` ("KVLCC2 calibrated twin") are the ones the bench renders from it (and
from ``bench/results/realdata.json`` for the black-box columns), so that no number on the
page was typed by hand. They run no calibration. The slow test calibrates one fold on
decimated data. Without the data set (``$AUVSID_DATASETS``, default ``../shared/datasets``)
the tests that read it are skipped.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from auvsid import datasets as ds

REPO = Path(__file__).resolve().parents[1]
ROOT = Path(os.environ.get(ds.ENV_VAR) or REPO.parent / "shared" / "datasets")
RESULT = REPO / "bench" / "results" / "kvlcc2_twin.json"
REALDATA = REPO / "bench" / "results" / "realdata.json"
PAGE = REPO / "docs" / "benchmarks.md"
ZIGZAGS = ("zz_10", "zz_-10", "zz_20", "zz_-20")
CIRCLES = ("tc_35", "tc_-35")
#: the slow test's free set: the hull's linear sway and yaw derivatives, the rudder's lift slope
FIVE = ["hull_forces.Y_v_dash", "hull_forces.Y_r_dash", "hull_forces.N_v_dash",
        "hull_forces.N_r_dash", "rudder.f_alpha"]


def _bench():
    """bench/kvlcc2_twin.py as a module (it imports bench/realdata.py beside it)."""
    sys.path.insert(0, str(REPO / "bench"))
    spec = importlib.util.spec_from_file_location("kvlcc2_twin", REPO / "bench" /
                                                  "kvlcc2_twin.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench():
    return _bench()


@pytest.fixture(scope="module")
def res():
    if not RESULT.is_file():
        pytest.fail(f"{RESULT.relative_to(REPO)} is missing: run "
                    ".venv/bin/python bench/kvlcc2_twin.py")
    return json.loads(RESULT.read_text())


def _fit_ok(fit):
    assert set(fit) == {"u", "v", "r"}
    for v in fit.values():
        assert v is None or (isinstance(v, float | int) and v <= 100.0)


def test_result_structure(bench, res):
    """Every fold, the circles and the variant are there, with the protocol recorded."""
    assert res["vehicle"] == "kvlcc2-mmg" and res["decimate"] == 4
    assert res["window"] == 50 and res["start_sample"] == 49
    assert abs(res["dt_model_s"] * np.sqrt(res["scale"]) - res["dt_full_s"]) < 1e-5
    assert res["config"]["quick"] is False and res["config"]["commit"]
    for block in (res, res["variant"]):
        assert tuple(block["leave_one_out"]) == ZIGZAGS
        for name, f in block["leave_one_out"].items():
            assert f["train"] == [n for n in ZIGZAGS if n != name]
            _fit_ok(f["calibrated_fit_percent"])
            _fit_ok(f["prior_fit_percent"])
            assert f["n_free"] == len(f["free"]) > 0
            assert 0 <= f["n_identifiable"] <= f["n_free"]
            assert 0 <= f["n_determined_directions"] <= f["n_free"]
            assert len(f["undetermined_combinations"]) == f["n_free"] - \
                f["n_determined_directions"]
            big = f["largest_relative_change"]
            assert big["coefficient"] in f["free"]
            assert abs(big["relative_change"]) == max(abs(v) for v in
                                                      f["relative_change"].values())
            assert f["calibration_s"] > 0
            assert set(f["training_fit_percent"]) == set(f["train"])
            assert f["at_sign_bound"] == bench.at_sign_bound(f["estimates"],
                                                             f["prior_values"])
        tc = block["turning_circles"]
        assert tuple(tc["runs"]) == CIRCLES
        assert tc["calibration"]["training_fit_percent"].keys() == set(ZIGZAGS)
    assert res["variant"]["options"] == {"loss": "soft_l1"}
    # the defaults' folds chose their free set (free=None): candidates were screened
    for f in res["leave_one_out"].values():
        assert f["n_candidates"] >= f["n_free"]


def test_turning_circle_errors_follow_from_the_figures(res):
    """The relative errors are those of the recorded magnitudes, recomputed here."""
    for block in (res, res["variant"]):
        for name, r in block["turning_circles"]["runs"].items():
            rec = r["recorded"]
            for lab in ("integrated_recorded_uvr", "prior", "calibrated"):
                for k, e in r["relative_error_percent"][lab].items():
                    v = r[lab].get(k)
                    if v is None:
                        assert e is None, (name, lab, k)
                        continue
                    want = 100 * (abs(v) - abs(rec[k])) / abs(rec[k])
                    assert abs(e - want) < 0.01, (name, lab, k, e, want)


def test_prior_fit_is_the_same_on_every_fold(res):
    """The prior is not calibrated: its held-out fits are the same runs' whatever the fold;
    the defaults' and the variant's prior columns agree."""
    for name in ZIGZAGS:
        assert (res["leave_one_out"][name]["prior_fit_percent"]
                == res["variant"]["leave_one_out"][name]["prior_fit_percent"])


def _page() -> str:
    return PAGE.read_text(encoding="utf-8")


def test_docs_section_holds_the_bench_tables(bench, res):
    """docs/benchmarks.md "KVLCC2 calibrated twin" holds the tables rendered from the
    bench's JSON (and realdata.json for the black-box columns), after the KVLCC2 section."""
    page = _page()
    a = page.index("### KVLCC2 (MARIN free-running model tests)")
    b = page.index("### KVLCC2 calibrated twin")
    assert a < b
    section = page[b:page.index("\n## ", b)]
    realdata = json.loads(REALDATA.read_text())
    for table in bench.doc_tables(res, realdata):
        assert table in section, table.splitlines()[0]


def test_docs_section_sentences_hold_the_json_numbers(bench, res):
    """The section's prose numbers are the ones ``doc_phrases`` renders from the JSON."""
    section = re.sub(r"\s+", " ", _page().split("### KVLCC2 calibrated twin", 1)[1])
    realdata = json.loads(REALDATA.read_text())
    for phrase in bench.doc_phrases(res, realdata):
        assert phrase in section, phrase


def test_free_run_convention(bench):
    """The MMG free run keeps the measured window and starts at its last sample: on a log
    the ship itself wrote (rudder settled at its command by sample 49), the run from sample
    49's u, v, r and rudder command reproduces the ship's outputs from there on to
    rounding, and the rows before it are the log's, untouched."""
    from auvsid.io import IOData
    from auvsid.sim.mmg import load_mmg, mmg_simulate

    ship = load_mmg("kvlcc2-mmg")
    dt, n, S = 0.08, 200, 4
    k = np.arange(n)
    cmd = np.column_stack([np.where(k < 100, 0.3, -0.2), np.full(n, 10.0)])
    states, rud = np.empty((n * S, 6)), np.empty(n * S)
    mmg_simulate(ship.params, dt / S, np.array([0, 0, 0, 1.1, 0.0, 0.0, 0.0]),
                 np.repeat(cmd, S, axis=0), states, rud)
    assert rud[49 * S] == 0.3  # the rudder has reached its command at the start
    y = states[::S, 3:6]
    y_meas = y.copy()
    y_meas[:49] += 0.5  # rows the free run must return as they are, not simulate
    log = IOData(t=k * dt, u=cmd, y=y_meas, dt=dt, u_names=["cmd_delta", "cmd_n"],
                 y_names=["u", "v", "r"])
    out = bench.free_run(ship, log, start=49)
    assert np.array_equal(out[:49], y_meas[:49])
    assert np.max(np.abs(out[49:] - y[49:])) < 1e-12
    # and the full-scale conversion is the Froude scaling of u, v (sqrt(lambda)) and r
    lam = 45.7
    assert np.allclose(bench.to_full_scale(np.ones((1, 3))),
                       [[np.sqrt(lam), np.sqrt(lam), 1 / np.sqrt(lam)]], rtol=1e-12)


def test_model_scale_runs_are_the_realdata_runs(bench):
    """The calibration's model-scale runs, Froude-scaled, are the full-scale runs that
    bench/realdata.py scores (the same samples after decimation), the commands are the
    sign-converted rudder and the propeller rate in rps, and a fit % is the same at either
    scale (the prior's free run of zz_10)."""
    if not (ROOT / "kvlcc2_marin").is_dir():
        pytest.skip(f"KVLCC2 data not found in {ROOT} (set {ds.ENV_VAR})")
    from auvsid.metrics import fit_percent

    full, model = bench.load_runs(ROOT)["zz_10"]
    log = bench.calibration_log(model)
    assert np.max(np.abs(bench.to_full_scale(log.y) - full.y)) < 1e-12
    assert np.array_equal(log.u[:, 0], -full.u[:, 0])
    assert np.allclose(log.u[:, 1] * 60.0, model.u[:, 1], rtol=1e-12)
    assert abs(log.dt * np.sqrt(45.7) - full.dt) < 1e-12
    y = bench.free_run("kvlcc2-mmg", log)
    assert np.array_equal(y[:bench.START], log.y[:bench.START])
    f_full = bench.scored(full, y)
    f_model = fit_percent(log.y, y, skip=bench.WINDOW)
    assert np.allclose([f_full[c] for c in "uvr"], f_model, atol=0.006)


@pytest.mark.slow
def test_one_fold_calibration_not_worse_than_prior_on_training_runs(bench):
    """One fold (held out zz_10), decimated x8, the five linear hull and rudder
    coefficients (``FIVE``) and few evaluations: on every training run the calibrated
    file's free run (from the calibration's estimated initial state) has a lower
    noise-scaled output error than the prior's from the same state, in all by >= 5 %
    (measured 11 %), and its fit averaged over the runs and u, v, r is not lower (measured
    59.0 against 56.1 %)."""
    if not (ROOT / "kvlcc2_marin").is_dir():
        pytest.skip(f"KVLCC2 data not found in {ROOT} (set {ds.ENV_VAR})")
    from auvsid.calibrate import calibrate
    from auvsid.metrics import fit_percent

    runs = bench.load_runs(ROOT, decimate=8)
    train = [n for n in ZIGZAGS if n != "zz_10"]
    logs = [bench.calibration_log(runs[n][1]) for n in train]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = calibrate(logs, "kvlcc2-mmg", FIVE, jacobian="fd", log_names=train,
                        max_nfev=15)
    costs, fits = [], []
    for name in train:
        run = cal.runs[name]
        e_cal = np.sum(((run["y"] - run["y_hat"]) / run["noise_level"]) ** 2)
        e_prior = np.sum(((run["y"] - run["y_prior"]) / run["noise_level"]) ** 2)
        assert e_cal < e_prior, (name, e_cal, e_prior)
        costs.append((e_cal, e_prior))
        fits.append((np.mean([cal.fit[name][c] for c in run["channels"]]),
                     np.mean(fit_percent(run["y"], run["y_prior"]))))
    c = np.sum(costs, axis=0)
    assert c[0] <= 0.95 * c[1], c
    f = np.mean(fits, axis=0)
    assert f[0] >= f[1], f
