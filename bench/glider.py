"""The Slocum glider's steady-state flight model calibrated by auvsid and by ``gliderflight``
(the reference implementation of Merckelbach et al. 2019) on the same field record and the
same splits into training and held-out dives.

Both calibrate the same model (auvsid's equations are the peer's: the bench checks that the two
predict the same vertical speed at the same coefficients) against the same vertical speed from
pressure (w_p = -dp/dt / (ρ_0 g), ρ_0 = 1004 kg/m^3 as the peer's example; computed once and
given to both) over the samples of the training dives between 10 and 35 dbar, from the
starting values of the peer's example (m_g = 70 kg, V_g = 70/1004 m^3, C_d0 = 0.15,
a_h = 3.8, C_d1 = 10.5). auvsid minimises the sum of squares by a trust-region least-squares
solver with the analytic Jacobian; ``gliderflight`` minimises the mean square by Nelder-Mead
(``scipy.optimize.fmin``, its ``Calibrate.calibrate``). Each is then scored on the held-out
dives (same window): the RMS of w - w_p, and the RMS and mean of U - U_adcp where the ADCP's
speed through water is available (on the dives).

Splits (cycle = a dive and the climb after it; 18 cycles): ``chronological`` (cycles 0-8 fit,
9-17 held out), ``interleaved`` (even cycles fit, odd held out), and ``blocked_6fold`` (six
folds of three consecutive cycles, each held out once; the held-out figures pool the folds).
Free sets: the peer example's (C_d0, m_g) on every split; on the chronological split also
(C_d0, m_g, a_h, C_d1), which w alone does not determine, and (C_d0, m_g, a_h) fitted to w_p
and the ADCP's U together (``Cd0+mg+ah|w+U``: the peer's ``constraints=("dhdt",
"U_relative")`` with equal weights, the mean over the samples where both are measured, the
same criterion for auvsid).

Run: ``.venv/bin/python bench/glider.py``; prints a table and writes
``bench/results/glider.json``. Needs the ``bench`` extra (``pip install 'auvsid[bench]'``) and
the data set (``$AUVSID_DATASETS`` or ``../shared/datasets``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from _provenance import git_state  # noqa: E402
from auvsid.calibrate.glider import (  # noqa: E402
    GliderParameters,
    calibrate_glider,
    predict_flight,
    pressure_window,
    vertical_speed_from_pressure,
)
from auvsid.datasets import ENV_VAR, DatasetNotFoundError  # noqa: E402
from auvsid.datasets.slocum import slocum_glider  # noqa: E402

RHO0 = 1004.0
DBAR = (10.0, 35.0)
PRIOR = GliderParameters()  # the peer example's starting values
#: name -> (free coefficients, fitted to the ADCP's U as well as to w_p)
FREE_SETS = {"Cd0+mg": (("Cd0", "mg"), False),
             "Cd0+mg+ah+Cd1": (("Cd0", "mg", "ah", "Cd1"), False),
             "Cd0+mg+ah|w+U": (("Cd0", "mg", "ah"), True)}
#: the free sets each split is run with (the four-coefficient set, which the record does not
#: determine, and the fit to the ADCP once: they are the slowest for the peer)
SPLIT_FREE = {"chronological": ("Cd0+mg", "Cd0+mg+ah+Cd1", "Cd0+mg+ah|w+U"),
              "interleaved": ("Cd0+mg",), "blocked_6fold": ("Cd0+mg",)}


def splits(n_cycles):
    """name -> list of (train cycles, test cycles) folds."""
    c = list(range(n_cycles))
    half = n_cycles // 2
    blocks = [c[i:i + 3] for i in range(0, n_cycles, 3)]
    return {
        "chronological": [(c[:half], c[half:])],
        "interleaved": [(c[0::2], c[1::2])],
        "blocked_6fold": [([k for k in c if k not in b], b) for b in blocks],
    }


def scores(rec, w_model, U_model, w_p, test):
    """Held-out (or training) figures on the samples ``test`` within the window."""
    m = test & pressure_window(rec.pressure, DBAR)
    e = w_model[m] - w_p[m]
    a = m & np.isfinite(rec.U_adcp)
    eu = U_model[a] - rec.U_adcp[a]
    return {"n": int(m.sum()), "sse": float(e @ e), "n_adcp": int(a.sum()),
            "sse_adcp": float(eu @ eu), "sum_adcp": float(eu.sum())}


def criterion(rec, w_model, U_model, w_p, train, adcp):
    """The training criterion both tools minimise, in the peer's form (a mean)."""
    m = train & pressure_window(rec.pressure, DBAR)
    if not adcp:
        return float(np.mean((w_model - w_p)[m] ** 2))
    m &= np.isfinite(rec.U_adcp)
    return float(np.mean(0.5 * (w_model - w_p)[m] ** 2 + 0.5 * (U_model - rec.U_adcp)[m] ** 2))


def pooled(parts):
    n = sum(p["n"] for p in parts)
    na = sum(p["n_adcp"] for p in parts)
    return {"rms_w": float(np.sqrt(sum(p["sse"] for p in parts) / n)), "n": n,
            "rms_U_adcp": float(np.sqrt(sum(p["sse_adcp"] for p in parts) / na)) if na else None,
            "mean_U_minus_adcp": float(sum(p["sum_adcp"] for p in parts) / na) if na else None,
            "n_adcp": na}


def run_auvsid(rec, w_p, train, free, adcp):
    t0 = time.perf_counter()
    if adcp:  # the peer's criterion: the samples where both speeds are measured
        cal = calibrate_glider(rec, free=free, prior=PRIOR, select=train & np.isfinite(
            rec.U_adcp), dbar=DBAR, w_measured=w_p, U_measured=rec.U_adcp)
    else:
        cal = calibrate_glider(rec, free=free, prior=PRIOR, select=train, dbar=DBAR,
                               w_measured=w_p)
    sec = time.perf_counter() - t0
    fl, _ = predict_flight(rec, cal.parameters, rho0=RHO0)
    info = {**cal.covariance_info, "nfev": cal.nfev, "message": cal.message,
            "correlation": np.nan_to_num(cal.correlation).tolist(),
            "undetermined": list(cal.undetermined)}
    sigma = {k: (v if np.isfinite(v) else None) for k, v in cal.sigma.items()}
    return cal.values, sigma, fl.w, fl.U, sec, info


def _peer_model(gf, rec, w_p):
    gm = gf.SteadyStateCalibrate(rho0=RHO0)
    gm.define(ah=PRIOR.ah, Cd1=PRIOR.Cd1)
    gm.set_input_data(time=rec.time, pressure=rec.pressure, pitch=rec.pitch,
                      buoyancy_change=rec.buoyancy_drive, density=rec.density, dhdt=w_p,
                      U_relative=rec.U_adcp)
    gm.define(Cd0=PRIOR.Cd0, mg=PRIOR.mg, Vg=PRIOR.Vg)
    return gm


def _peer_solve(gm, rec, w_p):
    gm.solve(dict(time=rec.time, pressure=rec.pressure, pitch=rec.pitch,
                  buoyancy_change=rec.buoyancy_drive, density=rec.density, dhdt=w_p))
    return np.asarray(gm.modelresult.w, float), np.asarray(gm.modelresult.U, float)


def run_peer(gf, rec, w_p, train, free, adcp):
    gm = _peer_model(gf, rec, w_p)
    gm.OR(~pressure_window(rec.pressure, DBAR))
    gm.OR(~train)
    t0 = time.perf_counter()
    # with the ADCP: the mean of ½(w - w_p)² + ½(U - U_adcp)² over the samples where both
    # are measured (the peer's nanmean drops the others)
    kw = {"constraints": ("dhdt", "U_relative"), "weights": (0.5, 0.5)} if adcp else {}
    with contextlib.redirect_stdout(io.StringIO()), np.errstate(invalid="ignore"):
        res = gm.calibrate(*free, **kw)
    sec = time.perf_counter() - t0
    values = {k: float(v) for k, v in res.items()}
    gm.define(**values)
    w, U = _peer_solve(gm, rec, w_p)
    return values, w, U, sec


def physics_check(gf, rec, w_p):
    """Largest |w_auvsid - w_gliderflight| in the window at the prior's coefficients."""
    gm = _peer_model(gf, rec, w_p)
    w_peer, U_peer = _peer_solve(gm, rec, w_p)
    fl, _ = predict_flight(rec, PRIOR, rho0=RHO0)
    m = pressure_window(rec.pressure, DBAR)
    return {"max_abs_w_difference": float(np.max(np.abs(fl.w - w_peer)[m])),
            "max_abs_U_difference": float(np.max(np.abs(fl.U - U_peer)[m])),
            "n": int(m.sum())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get(ENV_VAR) or str(ROOT.parent / "shared"
                                                                         / "datasets"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "glider.json"))
    ap.add_argument("--quick", action="store_true", help="chronological split only")
    args = ap.parse_args(argv)

    try:
        import gliderflight as gf
    except ImportError:  # make bench runs every bench: this one needs its peer
        print("bench/glider.py: gliderflight is not installed (pip install 'auvsid[bench]'); "
              f"nothing measured, {args.out} left as it is")
        return None
    try:
        rec = slocum_glider(args.data)
    except DatasetNotFoundError as exc:
        print(f"bench/glider.py: {exc} (set {ENV_VAR}); nothing measured, {args.out} left as "
              f"it is")
        return None
    w_p = vertical_speed_from_pressure(rec.time, rec.pressure, RHO0)
    n_cycles = int(rec.cycle.max()) + 1
    fl0, _ = predict_flight(rec, PRIOR, rho0=RHO0)
    result = {
        "config": {**git_state(ROOT), "python": platform.python_version(),
                   "numpy": np.__version__, "gliderflight": gf.__version__,
                   "data": rec.meta["source"], "rho0": RHO0, "window_dbar": list(DBAR),
                   "prior": PRIOR.as_dict(), "n_samples": int(rec.time.size),
                   "n_profiles": rec.n_profiles, "n_cycles": n_cycles},
        "physics_check": physics_check(gf, rec, w_p),
        "splits": {},
    }
    all_splits = splits(n_cycles)
    if args.quick:
        all_splits = {"chronological": all_splits["chronological"]}
    rows = []
    for sname, folds in all_splits.items():
        block = {"folds": [{"train_cycles": tr, "test_cycles": te} for tr, te in folds],
                 "free_sets": {}}
        test_all = np.zeros(rec.time.size, bool)
        for _, te in folds:
            test_all |= rec.select(cycles=te)
        block["prior"] = {"test": pooled([scores(rec, fl0.w, fl0.U, w_p, test_all)])}
        for fname in SPLIT_FREE[sname]:
            free, adcp = FREE_SETS[fname]
            out = {"free": list(free), "fitted_to": ["w_p", "U_adcp"] if adcp else ["w_p"]}
            for tool in ("auvsid", "gliderflight"):
                parts_te, parts_tr, fold_vals, secs, crit = [], [], [], [], []
                for tr, te in folds:
                    train, test = rec.select(cycles=tr), rec.select(cycles=te)
                    if tool == "auvsid":
                        vals, sig, w, U, sec, cinfo = run_auvsid(rec, w_p, train, free, adcp)
                        fold_vals.append({"values": vals, "sigma": sig, "fit": cinfo})
                    else:
                        vals, w, U, sec = run_peer(gf, rec, w_p, train, free, adcp)
                        fold_vals.append({"values": vals})
                    secs.append(sec)
                    # both estimates through one model (auvsid's exact angle of attack): which
                    # optimiser got lower; the peer's own table-interpolated model differs
                    # from it by up to physics_check's figure
                    fl_x, _ = predict_flight(rec, PRIOR.with_values(**vals))
                    crit.append(criterion(rec, fl_x.w, fl_x.U, w_p, train, adcp))
                    parts_te.append(scores(rec, w, U, w_p, test))
                    parts_tr.append(scores(rec, w, U, w_p, train))
                out[tool] = {"test": pooled(parts_te), "train": pooled(parts_tr),
                             "folds": fold_vals, "seconds": float(sum(secs)),
                             "train_criterion_exact_model": crit}
            out["test_rms_w_difference"] = (out["auvsid"]["test"]["rms_w"]
                                            - out["gliderflight"]["test"]["rms_w"])
            out["auvsid_criterion_not_above_peer"] = bool(all(
                a <= g for a, g in zip(out["auvsid"]["train_criterion_exact_model"],
                                       out["gliderflight"]["train_criterion_exact_model"],
                                       strict=True)))
            block["free_sets"][fname] = out
            rows.append((sname, fname, out))
        result["splits"][sname] = block

    acc = result["splits"]["chronological"]["free_sets"]["Cd0+mg"]
    w_only = [o for _, _, o in rows if o["fitted_to"] == ["w_p"]]
    a, g = acc["auvsid"]["test"]["rms_w"], acc["gliderflight"]["test"]["rms_w"]
    result["acceptance"] = {
        "criterion": "held-out vertical-speed RMS of auvsid <= gliderflight's, same split "
                     "(chronological) and free set (the peer example's Cd0, mg)",
        "auvsid_test_rms_w": a, "gliderflight_test_rms_w": g, "difference": a - g,
        "relative_difference": (a - g) / g, "met": bool(a <= g),
        "all_cases_met": bool(all(o["test_rms_w_difference"] <= 0 for _, _, o in rows)),
        "largest_difference": float(max(o["test_rms_w_difference"] for _, _, o in rows)),
        # the cases fitted to w_p alone (the criterion is the score's, on other samples)
        "w_only_all_cases_met": bool(all(o["test_rms_w_difference"] <= 0 for o in w_only)),
        "w_only_largest_difference": float(max(o["test_rms_w_difference"] for o in w_only)),
        "largest_relative_difference": float(max(
            abs(o["test_rms_w_difference"]) / o["gliderflight"]["test"]["rms_w"]
            for o in w_only)),
        "auvsid_criterion_not_above_peer_everywhere": bool(all(
            o["auvsid_criterion_not_above_peer"] for _, _, o in rows)),
    }

    print(f"gliderflight {gf.__version__}; physics check: max |w_auvsid - w_peer| at the "
          f"prior = {result['physics_check']['max_abs_w_difference']:.2e} m/s")
    hdr = (f"{'split':<15}{'free':<15}{'tool':<13}{'Cd0':>9}{'mg':>10}{'ah':>9}{'Cd1':>9}"
           f"{'train w':>10}{'test w':>10}{'test U-adcp':>12}{'s':>7}")
    print(hdr)
    print("-" * len(hdr))
    for sname, fname, out in rows:
        for tool in ("auvsid", "gliderflight"):
            o = out[tool]
            v = o["folds"][0]["values"]
            fmt = {k: (f"{v[k]:.5g}" if k in v else "-") for k in ("Cd0", "mg", "ah", "Cd1")}
            print(f"{sname:<15}{fname:<15}{tool:<13}{fmt['Cd0']:>9}{fmt['mg']:>10}"
                  f"{fmt['ah']:>9}{fmt['Cd1']:>9}{o['train']['rms_w']:10.6f}"
                  f"{o['test']['rms_w']:10.6f}{o['test']['rms_U_adcp']:12.6f}{o['seconds']:7.2f}")
    print(f"(RMS in m/s; parameters of the first fold; prior's held-out w RMS on the "
          f"chronological split: "
          f"{result['splits']['chronological']['prior']['test']['rms_w']:.5f})")
    print(f"acceptance (chronological, Cd0+mg): auvsid {a:.6f} vs gliderflight {g:.6f} m/s -> "
          f"{'met' if a <= g else 'NOT met'} (difference {a - g:+.2e}); fitted to w alone, the "
          f"largest difference of any case is "
          f"{result['acceptance']['w_only_largest_difference']:+.2e} m/s; auvsid's training "
          f"criterion <= the peer's in every case: "
          f"{result['acceptance']['auvsid_criterion_not_above_peer_everywhere']}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
