"""Monte Carlo coverage of the calibration's 95 % intervals on the four-fin torpedo and the
BlueROV2 Heavy (``auvsid.parallel.calibration.calibration_coverage``).

``bench/calibrate.py`` checks the intervals estimate +- 1.96 sigma (Gauss-Newton with the
Newey-West correction for the residuals' colour, ``docs/theory/calibration.md``) on REMUS 100
only. Here the same study runs on the other two 6-DOF layouts, each with the round trip of
``bench/calibrate_vehicles.py``: its manoeuvre (commands of seed 1), its free set and
perturbation factors (8 coefficients each), its noise (30 dB on the measured actuator values
and body velocities, the vehicle's white generalized-force process noise), its initial pose;
one log per run, M runs per vehicle, each with its own seed (the m-th child of the
vehicle's root seed), synchronous in this process.

Beside them, as the reference, REMUS 100's study of ``bench/calibrate.py`` (the same
M = 100 runs, root seed and five coefficients: its coverage is reproduced, synchronous here
where that bench runs a cluster), on which the diagnosis's lag rules are also scored.

Written per vehicle: the coverage of the M x p intervals, its Wilson 95 % interval, the
coverage and the mean and standard deviation of the normalised errors
z = (estimate - truth) / sigma per coefficient, the failed runs with their errors.

**Diagnosis, from the same runs.** Each run's covariance is recomputed from the Jacobian and
residuals the engine computed it from (captured by a wrapper of
``Calibration._from_problem`` that calls it unchanged), with other Newey-West lag windows
(``auvsid.calibrate.result.covariance_from_jacobian`` with ``lags=L``, no variance factor):
white (L = 0), Andrews' rule alone, the autocorrelation crossing alone, the data-driven
window (the larger of the two, ``calibration_lags``) and its x2 and x4, the engine's window
(``calibration_window``: the data-driven one or ``FIXED_B`` of the log's samples, whichever
is wider; the engine's sigma, with its fixed-b factor, is checked against
``calibration_coverage``'s z to the bit), and N/10, N/5, N/4, N/2, N - 1 of the log's N
samples; and a parametric colour (per channel white noise plus an AR(1) process, fitted to
the residuals' autocorrelation and extended over every lag). For each rule: the coverage at
1.96, its Wilson interval, per coefficient the coverage and the std of z, and the coverage
with the fixed-b critical value of the Bartlett window L = bN instead of 1.96 (Kiefer &
Vogelsang 2005; for the rule "engine" this is the engine's own coverage).
Beside it the split of the
miss into bias and spread: per coefficient the mean of z and its standard error, the
coverage of the intervals centred on the Monte Carlo mean (bias removed) and of those scaled
by the empirical std of z (spread removed). With ``--variants`` (default on) the study
repeats on fewer runs with one cause switched off at a time -- no process noise, no
input-measurement noise, the initial state taken as measured (no initial-state nuisance), a
60 s log -- so that a cause is named by the change it makes (``verdict``: the cause in
numbers, and the main study's coverage on the same seeds beside each variant's).

Run: ``python bench/calibrate_coverage_vehicles.py [--vehicles torpedo-fossen,bluerov2-heavy]
[--runs NAME=M,...] [--variant-runs M] [--no-variants]``; writes
``bench/results/calibrate_coverage_vehicles.json`` (the vehicles run are replaced, the others
kept) and prints a table.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
import calibrate_vehicles as cv  # noqa: E402
from _provenance import git_state  # noqa: E402
from auvsid.kernels.covariance import fixed_b_critical_value  # noqa: E402
from auvsid.parallel.calibration import calibration_coverage, wilson_interval  # noqa: E402
from auvsid.sim import NoiseSpec  # noqa: E402
from auvsid.sim.coefficients import with_coefficients  # noqa: E402

OUT = ROOT / "bench" / "results" / "calibrate_coverage_vehicles.json"
SNR_DB = cv.SNR_DB
LEVEL = 0.95
MANOEUVRE_SEED = 1
#: per vehicle: log length (s), runs M (each vehicle's study <= 6 min on the shared 2-core
#: machine: one 30 s run takes about 2 s for the torpedo, 12 s for the ROV), root seed
STUDY = {"torpedo-fossen": {"log_s": 30.0, "runs": 160, "variant_runs": 40, "seed": 3000},
         "bluerov2-heavy": {"log_s": 30.0, "runs": 50, "variant_runs": 20, "seed": 3001},
         # the reference: bench/calibrate.py's REMUS 100 study, its M and root seed (its
         # coverage reproduced, the lag rules scored where the engine covers)
         "remus100-fossen": {"log_s": 30.0, "runs": 100, "variant_runs": 0, "seed": 1000}}
REFERENCE = "remus100-fossen"
#: the lag rules of the diagnosis: name -> function (engine lag, andrews, acf, N) -> L
LAG_RULES = {
    "white": lambda e, a, c, n: 0,
    "andrews": lambda e, a, c, n: a,
    "acf_crossing": lambda e, a, c, n: c,
    "data": lambda e, a, c, n: max(a, c),
    "data_x2": lambda e, a, c, n: 2 * max(a, c),
    "data_x4": lambda e, a, c, n: 4 * max(a, c),
    "engine": lambda e, a, c, n: e,
    "N/10": lambda e, a, c, n: n // 10,
    "N/5": lambda e, a, c, n: n // 5,
    "N/4": lambda e, a, c, n: n // 4,
    "N/2": lambda e, a, c, n: n // 2,
    "N": lambda e, a, c, n: n - 1,
}
#: the variants of the diagnosis: name -> (what changes, study() keyword arguments)
VARIANTS = {
    "no_process_noise": ("the same noise without the process noise", {"process": False}),
    "no_input_noise": ("the same noise without the input-measurement noise",
                       {"inputs": False}),
    "initial_state_measured": ("calibrate(initial_state='measured'): no initial-state "
                               "nuisance parameters",
                               {"calibrate_kwargs": {"initial_state": "measured"}}),
    "log_60s": ("one 60 s log of the same design per run (twice the samples)",
                {"log_s": 60.0}),
}


# ----------------------------------------------------------------------------- setup
def setup(name: str, log_s: float) -> dict:
    """The study's inputs for ``name``: prior, truth, true vehicle, commands, dt, the
    noise's spec (process std), initial state."""
    if name == REFERENCE:
        return remus_setup(log_s)
    sp = cv.SPECS[name]
    prior = cv._load(name)
    tr = cv.truth_of(prior, sp["factors"])
    truth = with_coefficients(prior, tr)
    dt = sp["dt"]
    return {"prior": prior, "truth": tr, "truth_vehicle": truth, "dt": dt,
            "commands": cv.commands(name, truth, MANOEUVRE_SEED, log_s, dt),
            "spec": sp, "nu0": None,
            "eta0": cv.TORPEDO_ETA0 if name == "torpedo-fossen" else cv.ROV_ETA0}


def remus_setup(log_s: float) -> dict:
    """REMUS 100's coverage study of ``bench/calibrate.py`` (``coverage()``: five
    coefficients, its 30 s propeller step with rudder and stern-plane square waves, its
    noise and initial state), the reference the lag rules are also scored on."""
    import calibrate as cb  # bench/calibrate.py

    factors = {"damping.linear[5]": 1.3, "added_mass.diagonal[5]": 0.75,
               "actuators.delta_r.C_L_delta": 1.25, "actuators.n.map.K_T0": 0.8,
               "actuators.n.time_constant_s": 2.0}
    tr = cb.truth_of(factors)
    dt = 0.05
    t = np.arange(int(round(log_s / dt))) * dt
    cmd = np.c_[np.where(t < 15, 1000.0, 1400.0),
                0.15 * np.sign(np.sin(2 * np.pi * t / 10)),
                0.05 * np.sign(np.sin(2 * np.pi * t / 7))]
    return {"prior": cb.PRIOR, "truth": tr, "truth_vehicle": with_coefficients(cb.PRIOR, tr),
            "dt": dt, "commands": cmd,
            "spec": {"process_std": [float(x) for x in cb.NOISE.process_std]},
            "nu0": list(cb.NU0), "eta0": list(cb.ETA0)}


def noise_of(sp: dict, process=True, inputs=True) -> NoiseSpec:
    return NoiseSpec(process_std=sp["process_std"] if process else None,
                     input_snr_db=SNR_DB if inputs else None, output_snr_db=SNR_DB)


# ----------------------------------------------------------------------------- capture
@contextlib.contextmanager
def capturing(store: dict):
    """Record, per run of a synchronous ``calibration_coverage``, the sigma of every lag rule
    of ``LAG_RULES`` recomputed from the Jacobian and residuals the engine's covariance
    comes from, and the lags. The engine's own computation runs unchanged."""
    import auvsid.parallel.calibration as pc
    from auvsid.calibrate import result as res_mod
    from auvsid.calibrate.identifiability import identifiability, project_out
    from auvsid.kernels.covariance import acf_crossing_lag, andrews_lags

    orig_run = pc.coverage_run
    orig_from = res_mod.Calibration.__dict__["_from_problem"]
    current = {}

    def run(task):
        current["id"] = task["run_id"]
        return orig_run(task)

    def from_problem(cls, problem, zhat, Jd, r_data, res, **kw):
        Jc, Jn = problem.coefficient_block(Jd)
        ana = identifiability(project_out(Jc, Jn), problem.names)
        l = problem.logs[0].y.shape[1]
        e = np.asarray(r_data, dtype=float).reshape(-1, l)
        n = e.shape[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            a, c = andrews_lags(e), acf_crossing_lag(e)
        win = res_mod.calibration_window(r_data, l, len(problem.logs))
        eng = win["lags"]
        S = np.diag(problem.scale)
        sig, used = {}, {}
        for rule, f in LAG_RULES.items():
            L = used[rule] = int(min(f(eng, a, c, n), n - 1))
            covz, _ = res_mod.covariance_from_jacobian(Jc, Jn, r_data, l, ana,
                                                       problem.prior_weight, lags=L)
            # as Calibration._from_problem: cov theta = S cov z S (the plain Newey-West
            # covariance; the fixed-b factor is applied in the statistics)
            sig[rule] = np.sqrt(np.clip(np.diag(S @ covz @ S), 0.0, None)).tolist()
        covz, _ = res_mod.covariance_from_jacobian(Jc, Jn, r_data, l, ana, problem.prior_weight,
                                                   lags=eng,
                                                   variance_factor=win["variance_factor"])
        sig["engine_actual"] = np.sqrt(np.clip(np.diag(S @ covz @ S), 0.0, None)).tolist()
        covz, ar = ar1_model_covariance(Jc, Jn, r_data, l, ana, problem.prior_weight)
        sig[AR1_RULE] = np.sqrt(np.clip(np.diag(S @ covz @ S), 0.0, None)).tolist()
        used[AR1_RULE] = n - 1
        store[current["id"]] = {
            "estimates": problem.theta(zhat).tolist(), "sigma": sig,
            "lags": {"engine": int(eng), "andrews": int(a), "acf_crossing": int(c),
                     "data": int(win["data_lags"]), "samples": int(n)}, "rule_lags": used,
            "critical_value": win["critical_value"],
            "determined": int(np.sum(ana["determined"])), "ar1": ar}
        return orig_from.__func__(cls, problem, zhat, Jd, r_data, res, **kw)

    pc.coverage_run = run
    res_mod.Calibration._from_problem = classmethod(from_problem)
    try:
        yield store
    finally:
        pc.coverage_run = orig_run
        res_mod.Calibration._from_problem = orig_from


# ----------------------------------------------------------------------------- statistics
def interval_stats(z: np.ndarray, names: list, zq: float) -> dict:
    """Coverage of |z| < zq over the (runs, p) normalised errors ``z``, its Wilson interval,
    per coefficient the coverage, count, mean and std of z."""
    inside = np.abs(z) < zq
    k, n = int(inside.sum()), int(inside.size)
    return {"covered": k, "intervals": n, "coverage": k / n if n else math.nan,
            "coverage_interval": list(wilson_interval(k, n, 0.95)),
            "covered_per_coefficient": dict(zip(names, map(int, inside.sum(axis=0)),
                                                strict=True)),
            "coverage_per_coefficient": dict(zip(names, map(float, inside.mean(axis=0)),
                                                 strict=True)),
            "mean_normalised_error": dict(zip(names, map(float, z.mean(axis=0)), strict=True)),
            "std_normalised_error_per_coefficient": dict(
                zip(names, map(float, z.std(axis=0, ddof=1)), strict=True)),
            "std_normalised_error": float(np.std(z))}


def bias_spread(z: np.ndarray, est: np.ndarray, sig: np.ndarray, tv: np.ndarray,
                names: list, zq: float) -> dict:
    """The miss split into bias and spread: per coefficient the mean of z, its standard
    error std(z)/sqrt(M) and their ratio; the relative bias (mean estimate / truth - 1), the
    relative spread of the estimates and the mean sigma over the truth; the coverage of the
    intervals centred on the Monte Carlo mean of z (bias removed) and of z scaled by its
    empirical std per coefficient (spread removed)."""
    m = z.shape[0]
    mz, sz = z.mean(axis=0), z.std(axis=0, ddof=1)
    se = sz / math.sqrt(m)
    rel = est / tv - 1.0
    centred = np.abs(z - mz) < zq
    scaled = np.abs(z / sz) < zq
    return {
        "mean_z": dict(zip(names, map(float, mz), strict=True)),
        "mean_z_standard_error": dict(zip(names, map(float, se), strict=True)),
        "mean_z_over_standard_error": dict(zip(names, map(float, mz / se), strict=True)),
        "std_z": dict(zip(names, map(float, sz), strict=True)),
        "relative_bias": dict(zip(names, map(float, rel.mean(axis=0)), strict=True)),
        "relative_spread": dict(zip(names, map(float, rel.std(axis=0, ddof=1)), strict=True)),
        "mean_sigma_relative": dict(zip(names, map(float, (sig / np.abs(tv)).mean(axis=0)),
                                        strict=True)),
        "coverage_bias_removed": float(centred.mean()),
        "coverage_bias_removed_per_coefficient": dict(
            zip(names, map(float, centred.mean(axis=0)), strict=True)),
        "coverage_spread_removed": float(scaled.mean()),
    }


# ----------------------------------------------------------------------------- one study
def study(name: str, runs: int, seed: int, log_s: float = 30.0, *, process=True,
          inputs=True, calibrate_kwargs=None) -> dict:
    """One coverage study of ``name`` (``calibration_coverage``, synchronous) with its
    diagnosis from the same runs."""
    s = setup(name, log_s)
    sp = s["spec"]
    noise = noise_of(sp, process, inputs)
    names = list(s["truth"])
    tv = np.array([s["truth"][k] for k in names])
    store: dict = {}
    t0 = time.perf_counter()
    with capturing(store):
        res = calibration_coverage(s["truth_vehicle"], s["prior"], s["truth"], s["commands"],
                                   s["dt"], noise=noise, n_runs=runs, level=LEVEL, seed=seed,
                                   nu0=s["nu0"], eta0=s["eta0"],
                                   calibrate_kwargs=calibrate_kwargs,
                                   scheduler="synchronous")
    sec = time.perf_counter() - t0
    zq = float(res["z_quantile"])
    ok = sorted(i for i in store if i not in res["failed"])
    z = np.asarray(res["z"], dtype=float).reshape(-1, len(names))
    out = {"log_s": log_s, "samples": int(s["commands"].shape[0]), "dt": s["dt"],
           "runs": runs, "seed": seed, "n_ok": res["n_ok"], "run_ids": ok,
           "failed": {str(k): v for k, v in res["failed"].items()},
           "free": names, "truth": s["truth"],
           "noise": {"process_std": sp["process_std"] if process else None,
                     "input_snr_db": SNR_DB if inputs else None, "output_snr_db": SNR_DB},
           "calibrate_kwargs": dict(calibrate_kwargs or {}),
           "scheduler": res["scheduler"], "seconds": sec, "seconds_per_run": sec / runs,
           "coverage": res["coverage"], "coverage_interval": list(res["coverage_interval"]),
           "coverage_per_coefficient": res["coverage_per_coefficient"],
           "std_normalised_error_all": res["std_normalised_error"],
           **{k: v for k, v in interval_stats(z, names, zq).items()
              if k not in ("coverage", "coverage_interval", "coverage_per_coefficient",
                           "std_normalised_error")},
           "z": z.tolist()}
    if len(ok) != res["n_ok"]:
        raise RuntimeError(f"{name}: captured {len(ok)} runs, calibration_coverage kept "
                           f"{res['n_ok']}")
    est = np.array([store[i]["estimates"] for i in ok])
    sig_e = np.array([store[i]["sigma"]["engine_actual"] for i in ok])
    with np.errstate(divide="ignore", invalid="ignore"):
        z_e = (est - tv) / sig_e
    out["engine_recomputed_max_abs_z_difference"] = float(np.max(np.abs(z_e - z)))
    lags = {k: [store[i]["lags"][k] for i in ok] for k in ("engine", "data", "andrews",
                                                           "acf_crossing")}
    cv_e = np.array([store[i]["critical_value"] for i in ok])
    out["engine_critical_value"] = {"min": float(cv_e.min()), "median": float(np.median(cv_e)),
                                    "max": float(cv_e.max())}
    diag = {"lags": {k: {"min": int(min(v)), "median": float(np.median(v)),
                         "max": int(max(v))} for k, v in lags.items()},
            "bias_spread": bias_spread(z, est, sig_e, tv, names, zq),
            "lag_rules": {}}
    for rule in [*LAG_RULES, AR1_RULE]:
        sg = np.array([store[i]["sigma"][rule] for i in ok])
        with np.errstate(divide="ignore", invalid="ignore"):
            zr = (est - tv) / sg
        st = interval_stats(zr, names, zq)
        st["mean_sigma_over_engine"] = float(np.mean(sg / sig_e))
        b = np.array([store[i]["rule_lags"][rule] / store[i]["lags"]["samples"] for i in ok])
        cvb = fixed_b_critical_value(b) if rule != AR1_RULE else np.full(len(ok), zq)
        st["lag_over_samples_median"] = float(np.median(b))
        st["fixed_b_critical_value_median"] = float(np.median(cvb))
        st["coverage_fixed_b"] = float(np.mean(np.abs(zr) < cvb[:, None]))
        diag["lag_rules"][rule] = st
    out["diagnosis"] = diag
    return out


AR1_RULE = "ar1_plus_white_model"


def ar1_model_covariance(Jc, Jn, r, l, ana, prior_weight):
    """cov z (p, p) of ``covariance_from_jacobian`` with the residual autocovariances of a
    parametric model instead of the tapered sample ones: per channel i white noise plus an
    AR(1) process, rho_i(tau) = c_i phi_i^tau for tau >= 1 (an ARMA(1, 1)), fitted by least
    squares on log rho_i over the lags where the sample autocorrelation is above the
    white-noise band 2/sqrt(N), and extended over every lag 0..N-1 without a taper (the
    sample Gamma_0 kept, cross-channel terms at lag 0 only). Returns (cov z, per-channel
    {c, phi, lags_fitted})."""
    from auvsid.kernels.covariance import _toeplitz_apply

    V, det = ana["V"], ana["determined"]
    Vd, V0 = V[:, det], V[:, ~det]
    d = Vd.shape[1]
    J = np.hstack([Jc @ Vd, Jn])
    e = np.asarray(r, dtype=float).reshape(-1, l)
    N = e.shape[0]
    n_res = J.shape[0]
    _, s, Vt = np.linalg.svd(np.linalg.qr(J, mode="r"))
    rank = int(np.sum(s > 1e-12 * s[0]))
    Vr, sr = Vt[:rank].T, s[:rank]
    corr = n_res / (n_res - rank)
    gam = np.zeros((N, l, l))
    gam[0] = e.T @ e / N * corr
    band = 2.0 / math.sqrt(N)
    fits = []
    tau = np.arange(N)
    for i in range(l):
        x = e[:, i] - e[:, i].mean()
        f = np.fft.rfft(x, 2 * N)
        acf = np.fft.irfft(f * np.conj(f), 2 * N)[:N] / float(x @ x)
        below = np.flatnonzero(acf[1:] < band)
        k = int(below[0]) if below.size else N - 1  # lags 1..k above the band
        c = phi = 0.0
        if k >= 2:
            slope, icpt = np.polyfit(np.arange(1, k + 1), np.log(acf[1:k + 1]), 1)
            phi = float(min(math.exp(slope), 0.999))
            c = float(math.exp(icpt))
        elif k == 1:
            c, phi = float(acf[1]), 0.0
        fits.append({"c": c, "phi": phi, "lags_fitted": k})
        gam[1:, i, i] = gam[0, i, i] * c * phi ** tau[1:]
    w = 1.0 - tau / float(N)  # _toeplitz_apply tapers by Bartlett at L = N - 1: undone
    G = J @ Vr
    TG = _toeplitz_apply(gam / w[:, None, None], G.reshape(N, l, rank))
    meat = G.T @ TG.reshape(n_res, rank)
    meat = 0.5 * (meat + meat.T)
    cov_red = meat / sr[:, None] ** 2 / sr[None, :] ** 2
    cov = Vr @ cov_red @ Vr.T
    covz = Vd @ cov[:d, :d] @ Vd.T
    if V0.shape[1]:
        covz = covz + (V0 @ V0.T) / prior_weight**2
    return 0.5 * (covz + covz.T), fits


def under_covers(entry: dict, bound: float = 0.90) -> bool:
    """The Wilson interval of the coverage lies entirely below ``bound``."""
    return entry["coverage_interval"][1] < bound


def paired(entry: dict, variant: dict) -> dict:
    """The main study's coverage on the runs of ``variant`` (same seeds: the same noise
    draws, one cause switched off) beside the variant's."""
    rows = [entry["run_ids"].index(i) for i in variant["run_ids"] if i in entry["run_ids"]]
    z = np.asarray(entry["z"], dtype=float)[rows]
    st = interval_stats(z, entry["free"], 1.959963984540054)
    return {"runs": len(rows), "coverage_main": st["coverage"],
            "std_z_main": st["std_normalised_error"], "coverage_variant": variant["coverage"],
            "std_z_variant": variant["std_normalised_error_all"]}


def verdict(entry: dict) -> dict:
    """The diagnosis in numbers. ``cause`` (of an under-coverage): "spread" where removing
    the spread (z over its empirical std per coefficient) recovers more coverage than
    removing the bias (z minus its Monte Carlo mean), "bias" otherwise; the coefficients
    whose mean z lies more than 3 standard errors from 0; the best lag rule with the
    fixed-b critical values."""
    bs = entry["diagnosis"]["bias_spread"]
    cov = entry["coverage"]
    gain_bias = bs["coverage_bias_removed"] - cov
    gain_spread = bs["coverage_spread_removed"] - cov
    t = bs["mean_z_over_standard_error"]
    rules = entry["diagnosis"]["lag_rules"]
    best = min(rules, key=lambda r: abs(rules[r]["coverage_fixed_b"] - LEVEL))
    out = {"under_covers": under_covers(entry), "coverage": cov,
           "std_normalised_error": entry["std_normalised_error_all"],
           "coverage_gain_bias_removed": gain_bias,
           "coverage_gain_spread_removed": gain_spread,
           "cause": ("spread" if gain_spread > gain_bias else "bias") if under_covers(entry)
           else "none: the coverage's Wilson interval reaches 0.90",
           "max_abs_mean_z_over_standard_error": float(max(abs(x) for x in t.values())),
           "biased_coefficients_3se": [k for k, x in t.items() if abs(x) > 3.0],
           "lag_rule_closest_to_nominal_with_fixed_b": best,
           "its_coverage_fixed_b": rules[best]["coverage_fixed_b"],
           "its_coverage_at_1.96": rules[best]["coverage"]}
    if "variants" in entry:
        out["paired_variants"] = {k: paired(entry, v) for k, v in entry["variants"].items()}
    return out


# ----------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", default=",".join(STUDY))
    ap.add_argument("--runs", default="", help="NAME=M,... (default per vehicle: STUDY)")
    ap.add_argument("--variant-runs", type=int, default=None,
                    help="runs of each variant (default per vehicle: STUDY)")
    ap.add_argument("--no-variants", action="store_true",
                    help="skip the variants (one cause switched off at a time)")
    ap.add_argument("--out", default=str(OUT), help="JSON to write (default %(default)s)")
    args = ap.parse_args()
    out_path = Path(args.out)
    names = [v.strip() for v in args.vehicles.split(",") if v.strip()]
    bad = [v for v in names if v not in STUDY]
    if bad:
        ap.error(f"unknown vehicle(s) {', '.join(bad)}; choose from {', '.join(STUDY)}")
    runs = {k: v["runs"] for k, v in STUDY.items()}
    for item in filter(None, args.runs.split(",")):
        k, _, m = item.partition("=")
        if k.strip() not in STUDY or not m.strip().isdigit() or int(m) < 2:
            ap.error(f"--runs {item!r}: expected NAME=M with M >= 2, NAME in {list(STUDY)}")
        runs[k.strip()] = int(m)
    res = json.loads(out_path.read_text()) if out_path.exists() else {"vehicles": {}}
    res["config"] = {**git_state(ROOT), "python": platform.python_version(),
                     "machine": platform.machine(), "level": LEVEL, "snr_db": SNR_DB,
                     "manoeuvre_seed": MANOEUVRE_SEED, "scheduler": "synchronous",
                     "lag_rules": list(LAG_RULES),
                     "variants": {k: d for k, (d, _) in VARIANTS.items()}}
    for v in names:
        st = STUDY[v]
        t0 = time.perf_counter()
        entry = study(v, runs[v], st["seed"], st["log_s"])
        entry["under_covers"] = under_covers(entry)
        if not args.no_variants and st["variant_runs"]:
            mv = args.variant_runs or min(st["variant_runs"], runs[v])
            entry["variants"] = {
                k: study(v, mv, st["seed"], **{"log_s": st["log_s"], **kw})
                for k, (_, kw) in VARIANTS.items()}
        entry["verdict"] = verdict(entry)
        for e in entry.get("variants", {}).values():
            e.pop("z")
        entry["seconds_total"] = time.perf_counter() - t0
        res["vehicles"][v] = entry
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text(json.dumps(res, indent=1))
    print(f"{'vehicle / study':40s} {'M':>4s} {'coverage':>8s} {'Wilson 95 %':>13s} "
          f"{'std z':>6s} {'s/run':>6s}")
    for v, e in res["vehicles"].items():
        rows = [("", e)] + [(f"  {k}", x) for k, x in e.get("variants", {}).items()]
        for lab, x in rows:
            lo, hi = x["coverage_interval"]
            print(f"{(v if not lab else lab):40s} {x['runs']:4d} {x['coverage']:8.3f} "
                  f"{lo:6.3f}-{hi:6.3f} {x['std_normalised_error_all']:6.2f} "
                  f"{x['seconds_per_run']:6.1f}")
        print(f"  {'lag rule':20s} {'coverage':>8s} {'std z':>6s} {'sigma/engine':>12s} "
              f"{'L/N':>6s} {'fixed-b cv':>10s} {'coverage':>8s}")
        for rule, x in e["diagnosis"]["lag_rules"].items():
            print(f"  {rule:20s} {x['coverage']:8.3f} {x['std_normalised_error']:6.2f} "
                  f"{x['mean_sigma_over_engine']:12.2f} {x['lag_over_samples_median']:6.3f} "
                  f"{x['fixed_b_critical_value_median']:10.2f} {x['coverage_fixed_b']:8.3f}")
        bs = e["diagnosis"]["bias_spread"]
        print(f"  {'coefficient':34s} {'cover':>5s} {'mean z':>7s} {'(t)':>6s} {'std z':>6s}")
        for k in e["free"]:
            print(f"  {k:34s} {e['coverage_per_coefficient'][k]:5.2f} {bs['mean_z'][k]:7.2f} "
                  f"{bs['mean_z_over_standard_error'][k]:6.1f} {bs['std_z'][k]:6.2f}")
        print(f"  bias removed {bs['coverage_bias_removed']:.3f}, spread removed "
              f"{bs['coverage_spread_removed']:.3f}")
        vd = e["verdict"]
        print(f"  verdict: under-covers {vd['under_covers']}, cause {vd['cause']}; closest to "
              f"{LEVEL:g} with fixed-b: {vd['lag_rule_closest_to_nominal_with_fixed_b']} "
              f"({vd['its_coverage_fixed_b']:.3f})")
        for k, x in vd.get("paired_variants", {}).items():
            print(f"    {k:24s} same seeds: main {x['coverage_main']:.3f} (std z "
                  f"{x['std_z_main']:.2f}) -> {x['coverage_variant']:.3f} (std z "
                  f"{x['std_z_variant']:.2f})")
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main()
