"""Monte Carlo coverage of the calibration's intervals on the torpedo and the BlueROV2
(``bench/calibrate_coverage_vehicles.py``).

The fast tests read the bench's ``bench/results/calibrate_coverage_vehicles.json`` (no
calibration): the coverage is the fraction the per-coefficient counts give and the fraction
of the stored normalised errors inside +- z; the Wilson interval is recomputed from the
counts; the per-coefficient mean and std of the normalised errors are the stored errors'; the
engine's lag rule of the diagnosis is the study itself (its normalised errors recomputed from
the captured Jacobian agree with ``calibration_coverage``'s); the under-coverage flag follows
the Wilson interval; every failed run keeps its error. The slow test runs M = 4 torpedo logs
twice through the bench's study and checks the numbers are finite and bit-identical.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "bench" / "results" / "calibrate_coverage_vehicles.json"
VEHICLES = ("torpedo-fossen", "bluerov2-heavy")
ALL = (*VEHICLES, "remus100-fossen")  # with the reference, bench/calibrate.py's REMUS study


def _bench() -> dict:
    assert BENCH.is_file(), ("missing bench/results/calibrate_coverage_vehicles.json: run "
                             "`python bench/calibrate_coverage_vehicles.py`")
    return json.loads(BENCH.read_text())


def _wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson score interval at 95 % (Wilson 1927), written out independently."""
    z = 1.959963984540054
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return c - h, c + h


def test_bench_config_and_vehicles():
    res = _bench()
    cfg = res["config"]
    assert "commit" in cfg and isinstance(cfg["src_changed_since_commit"], list)
    assert cfg["level"] == 0.95 and cfg["scheduler"] == "synchronous"
    for v in ALL:
        e = res["vehicles"][v]
        p = len(e["free"])
        assert p == (5 if v == "remus100-fossen" else 8) and set(e["truth"]) == set(e["free"])
        assert e["n_ok"] + len(e["failed"]) == e["runs"] >= 20
        assert all(isinstance(msg, str) and msg for msg in e["failed"].values())
        assert 30.0 <= e["log_s"] <= 60.0
        assert np.asarray(e["z"]).shape == (e["n_ok"], p)


@pytest.mark.parametrize("vehicle", ALL)
def test_coverage_is_its_counts(vehicle):
    e = _bench()["vehicles"][vehicle]
    names, n_ok = e["free"], e["n_ok"]
    z = np.asarray(e["z"], dtype=float)
    zq = 1.959963984540054
    counts = e["covered_per_coefficient"]
    k = sum(counts[c] for c in names)
    assert e["covered"] == k and e["intervals"] == n_ok * len(names)
    assert e["coverage"] == pytest.approx(k / (n_ok * len(names)), abs=1e-15)
    assert k == int(np.sum(np.abs(z) < zq))
    for j, c in enumerate(names):
        assert counts[c] == int(np.sum(np.abs(z[:, j]) < zq))
        assert e["coverage_per_coefficient"][c] == pytest.approx(counts[c] / n_ok, abs=1e-15)
        assert e["mean_normalised_error"][c] == pytest.approx(z[:, j].mean(), rel=1e-12,
                                                              abs=1e-14)
        assert e["std_normalised_error_per_coefficient"][c] == pytest.approx(
            z[:, j].std(ddof=1), rel=1e-12)
    lo, hi = _wilson(k, n_ok * len(names))
    assert e["coverage_interval"] == pytest.approx([lo, hi], rel=1e-12)
    assert e["under_covers"] == (hi < 0.90)
    # the acceptance line: the 95 % intervals cover the truth in >= 90 % of the cases
    assert e["coverage"] >= 0.90 and not e["under_covers"]


@pytest.mark.parametrize("vehicle", ALL)
def test_diagnosis_is_consistent(vehicle):
    e = _bench()["vehicles"][vehicle]
    d = e["diagnosis"]
    # the engine's sigma, recomputed from the captured Jacobian and residuals, is the study's
    assert e["engine_recomputed_max_abs_z_difference"] <= 1e-12
    eng = d["lag_rules"]["engine"]
    # the engine's window without its factor at the fixed-b critical value is the engine
    assert eng["coverage_fixed_b"] == pytest.approx(e["coverage"], abs=1.5 / e["intervals"])
    cv = e["engine_critical_value"]
    assert 1.96 < cv["min"] <= cv["median"] <= cv["max"] < 4.82  # cv(0+) .. cv(1)
    zq = 1.959963984540054
    assert zq / cv["max"] - 1e-12 <= eng["mean_sigma_over_engine"] <= zq / cv["min"] + 1e-12
    lg = d["lags"]
    # the data's lag is the larger of Andrews' and the crossing's; the engine's window is at
    # least 15 % of the samples (one log per run) and at least the data's
    from auvsid.calibrate.result import FIXED_B

    for q in ("min", "max"):
        assert lg["data"][q] >= max(lg["andrews"][q], lg["acf_crossing"][q])
        assert lg["engine"][q] >= max(lg["data"][q], math.floor(FIXED_B * e["samples"]))
    for rule, st in d["lag_rules"].items():
        k, n = st["covered"], st["intervals"]
        assert sum(st["covered_per_coefficient"].values()) == k, rule
        assert st["coverage"] == pytest.approx(k / n, abs=1e-15)
        assert st["coverage_interval"] == pytest.approx(list(_wilson(k, n)), rel=1e-12)
    # the white formula's sigma is below the sandwich's on coloured residuals
    assert d["lag_rules"]["white"]["mean_sigma_over_engine"] < 1.0
    z = np.asarray(e["z"], dtype=float)
    bs = d["bias_spread"]
    mz = z.mean(axis=0)
    sz = z.std(axis=0, ddof=1)
    for j, c in enumerate(e["free"]):
        assert bs["mean_z"][c] == pytest.approx(mz[j], rel=1e-12, abs=1e-14)
        assert bs["mean_z_over_standard_error"][c] == pytest.approx(
            mz[j] / (sz[j] / math.sqrt(len(z))), rel=1e-9, abs=1e-12)
    assert bs["coverage_bias_removed"] == pytest.approx(
        float(np.mean(np.abs(z - mz) < 1.959963984540054)), abs=1e-15)
    assert bs["coverage_spread_removed"] == pytest.approx(
        float(np.mean(np.abs(z / sz) < 1.959963984540054)), abs=1e-15)


@pytest.mark.slow
def test_four_torpedo_runs_are_finite_and_repeatable():
    sys.path.insert(0, str(REPO / "bench"))
    import calibrate_coverage_vehicles as ccv

    a = ccv.study("torpedo-fossen", 4, 77, 30.0)
    b = ccv.study("torpedo-fossen", 4, 77, 30.0)
    za, zb = np.asarray(a["z"]), np.asarray(b["z"])
    assert a["n_ok"] == 4 and not a["failed"]
    assert np.all(np.isfinite(za)) and za.shape == (4, 8)
    assert np.array_equal(za, zb)  # bit-identical: each run's numbers are its seed's
    assert a["coverage"] == b["coverage"]
    assert a["engine_recomputed_max_abs_z_difference"] == 0.0
    for rule, st in a["diagnosis"]["lag_rules"].items():
        assert st == b["diagnosis"]["lag_rules"][rule]


@pytest.mark.parametrize("vehicle", ALL)
def test_verdict_is_the_diagnosis(vehicle):
    e = _bench()["vehicles"][vehicle]
    vd, d = e["verdict"], e["diagnosis"]
    bs, rules = d["bias_spread"], d["lag_rules"]
    assert vd["under_covers"] == e["under_covers"]
    assert vd["coverage_gain_bias_removed"] == pytest.approx(
        bs["coverage_bias_removed"] - e["coverage"], abs=1e-15)
    assert vd["coverage_gain_spread_removed"] == pytest.approx(
        bs["coverage_spread_removed"] - e["coverage"], abs=1e-15)
    if vd["under_covers"]:
        assert vd["cause"] == ("spread" if vd["coverage_gain_spread_removed"]
                               > vd["coverage_gain_bias_removed"] else "bias")
    else:
        assert vd["cause"].startswith("none")
    t = bs["mean_z_over_standard_error"]
    assert vd["max_abs_mean_z_over_standard_error"] == pytest.approx(
        max(abs(x) for x in t.values()))
    assert vd["biased_coefficients_3se"] == [k for k, x in t.items() if abs(x) > 3.0]
    best = vd["lag_rule_closest_to_nominal_with_fixed_b"]
    assert vd["its_coverage_fixed_b"] == rules[best]["coverage_fixed_b"]
    assert all(abs(r["coverage_fixed_b"] - 0.95) >= abs(vd["its_coverage_fixed_b"] - 0.95)
               for r in rules.values())
    # the fixed-b critical values are >= 1.96: never less coverage than at 1.96
    for rule, st in rules.items():
        assert st["coverage_fixed_b"] >= st["coverage"], rule
        assert st["fixed_b_critical_value_median"] >= 1.959963984540054 - 1e-12
    for k, pv in vd.get("paired_variants", {}).items():
        v = e["variants"][k]
        assert pv["runs"] == v["n_ok"] and pv["coverage_variant"] == v["coverage"]
        assert set(v["run_ids"]) <= set(e["run_ids"])


def test_reference_is_bench_calibrate_study():
    """The REMUS 100 entry is bench/calibrate.py's coverage study (same runs, seeds and
    coefficients), run synchronously here where that bench runs a 2-worker cluster: the
    same coverage (the runs' numbers depend on their seeds alone; a margin for a rerun of
    one bench after an engine change the other has not seen yet)."""
    ref = _bench()["vehicles"]["remus100-fossen"]
    other = REPO / "bench" / "results" / "calibrate.json"
    assert other.is_file(), "missing bench/results/calibrate.json: run `python bench/calibrate.py`"
    cov = json.loads(other.read_text())["coverage"]
    assert ref["runs"] == cov["runs"] and ref["free"] == cov["free"]
    assert ref["coverage"] == pytest.approx(cov["coverage"], abs=0.02)
