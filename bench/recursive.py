"""Recursive identification: per-sample cost, tracking and the Hammerstein end-to-end gap.

Four parts:

1. **Cost per update** at the linear AUV size (m = 3, l = 6, n = 6, f = p = 3; system
   ``tests/systems.py::peers_mimo``, low-pass input) and at the Hammerstein AUV size (REMUS 100
   simulated at 50 Hz, decimated to 10 Hz, EIV noise 30 dB; 4 and 6 harmonics, deflated
   feedback basis with the same harmonics), for PM-EIV and both baselines, with ``update_block``
   (BLAS pinned to one thread) and with a Python loop of ``update``.  Compared with a batch EIV
   re-fit over a sliding window of the same effective memory 1/(1 - lambda) (what a recursion
   replaces), and with the leading-term flop counts of ``docs/theory/recursive.md``.
2. **Tracking** on the PBSID toolbox benchmarks ex10 (abrupt) and ex11 (slow drift) with
   lambda = 0.98, n = 3, p = 5, f = 3 (mean |eigenvalue error| after Hungarian matching),
   3 seeds; plus an EIV variant (coloured input, input-noise std 0.1).
3. **Hammerstein end-to-end** on simulated REMUS data with EIV noise (30 dB): free-run fit % on
   fresh validation data of the batch EIV model on a training window and of the recursive
   PM-EIV (lambda = 1) that was initialised on the first part of the same window and updated
   through the rest.
4. **Ratio** of the cost per update of the square-root / QR forms to the previous release's
   covariance forms at the 4-harmonic Hammerstein AUV size, both trees in the same run.

Run: ``.venv/bin/python bench/recursive.py [--quick]``; prints tables and writes
``bench/results/recursive.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from auvsid._numba import HAVE_NUMBA  # noqa: E402
from auvsid._threads import single_threaded_blas  # noqa: E402
from auvsid.identify import EIVMOESP  # noqa: E402
from auvsid.metrics import fit_percent  # noqa: E402
from auvsid.recursive import PMEIV, RPBSID, RecursivePOMOESP  # noqa: E402
from systems import lowpass_input, peers_mimo, simulate_lti  # noqa: E402
from test_recursive import ltv_benchmark, track  # noqa: E402


def flops_pmeiv(r, l, n, f, p, observation="iv"):
    """Leading-term flops per PM-EIV update: H_IV by ORIV + z + EIVPM + (A, C)."""
    rf, lf, nxi = r * f, l * f, (r + l) * p
    oriv = 4 * (rf + lf) * nxi + 8 * rf**2 + 4 * lf * rf
    if observation == "po":
        oriv = 3 * rf**2 + 2 * rf * (lf + nxi)  # O1 as RLS
    return {"H": oriv, "z": 2 * lf * rf, "EIVPM": 4 * lf * nxi + 8 * n**2 + 4 * n * lf,
            "AC": 2 * lf * n**2 + n**3,
            "total": oriv + 2 * lf * rf + 4 * lf * nxi + 8 * n**2 + 4 * n * lf
            + 2 * lf * n**2 + n**3}


def remus(seed, duration, snr=30.0):
    from auvsid.signals import design_commands
    from auvsid.sim import NoiseSpec, Simulator, load_vehicle

    veh = load_vehicle("remus100-fossen")
    cmd = design_commands("multisine", duration, 0.02, seed=seed, vehicle=veh)
    log = Simulator(veh, dt=0.02, seed=seed).run(
        cmd, noise=NoiseSpec(input_snr_db=snr, output_snr_db=snr)).decimate(5)
    return log.u_meas, log.nu_meas, log.u_applied, log.nu


def time_updates(est, u, y, n0, n_block, n_loop):
    est.initialize(u[:n0], y[:n0])
    est.update_block(u[n0 : n0 + 20], y[n0 : n0 + 20])  # compile / warm
    k0 = n0 + 20
    t = time.perf_counter()
    est.update_block(u[k0 : k0 + n_block], y[k0 : k0 + n_block])
    t_block = (time.perf_counter() - t) / n_block
    k0 += n_block
    with single_threaded_blas():
        t = time.perf_counter()
        for k in range(k0, k0 + n_loop):
            est.update(u[k], y[k])
        t_loop = (time.perf_counter() - t) / n_loop
    return t_block, t_loop


def part_cost(quick):
    rows = []
    # ---- linear AUV size (m = 3, l = 6, n = 6, f = p = 3)
    A, B, C, D = peers_mimo()
    rng = np.random.default_rng(0)
    N = 8000
    u = lowpass_input(rng, N, 3)
    y = simulate_lti(A, B, C, D, u) + 0.05 * rng.standard_normal((N, 6))
    lam = 0.995
    ests = {
        "PMEIV (iv, eivpm)": PMEIV(order=6, horizon=3, past=3, forgetting=lam),
        "PMEIV (iv, correlation O3)": PMEIV(order=6, horizon=3, past=3, forgetting=lam,
                                            propagator="correlation"),
        "PMEIV (po, eivpm)": PMEIV(order=6, horizon=3, past=3, forgetting=lam,
                                   observation="po"),
        "RecursivePOMOESP": RecursivePOMOESP(order=6, horizon=3, past=3, forgetting=lam),
        "RPBSID": RPBSID(order=6, horizon=3, past=3, forgetting=lam),
    }
    win = int(round(1 / (1 - lam)))
    with single_threaded_blas():
        t = time.perf_counter()
        reps = 5
        for _ in range(reps):
            EIVMOESP(order=6, horizon=3, past=3, bd="nullspace").fit(u[:win], y[:win])
        t_refit = (time.perf_counter() - t) / reps
    fl = flops_pmeiv(3, 6, 6, 3, 3)
    for name, est in ests.items():
        tb, tl = time_updates(est, u, y, 2000, 1000 if quick else 4000, 200 if quick else 1000)
        rows.append({"size": "linear AUV (m=3, l=6, n=6, f=p=3)", "method": name,
                     "us_block": tb * 1e6, "us_update": tl * 1e6, "updates_per_s": 1 / tb,
                     "refit_window": win, "us_refit": t_refit * 1e6,
                     "speedup_vs_refit": t_refit / tb,
                     "flops_4_10": fl["total"] if name.startswith("PMEIV (iv, eivpm") else None})
    # ---- Hammerstein AUV size (REMUS, 4 and 6 harmonics, feedback on)
    u, y, _, _ = remus(0, 1200.0 if quick else 1500.0)
    for nh in (4, 6):
        r = (3 + 6) * 2 * nh
        nxi = (r + 6) * 3
        lam = 1 - 1 / (10 * nxi)  # memory 10 dim(phi)
        win = int(round(1 / (1 - lam)))
        n0 = min(6000, u.shape[0] - 3000)
        kw = dict(order=6, horizon=3, past=3, forgetting=lam, harmonics=nh,
                  feedback_harmonics=nh)
        ests = {"PMEIV (iv, eivpm)": PMEIV(**kw)}
        if nh == 4 or not quick:
            ests["RecursivePOMOESP"] = RecursivePOMOESP(**kw)
            ests["RPBSID"] = RPBSID(**kw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with single_threaded_blas():
                t = time.perf_counter()
                EIVMOESP(order=6, horizon=3, past=3, harmonics=nh, feedback_harmonics=nh,
                         bd="nullspace").fit(u[:win], y[:win])
                t_refit = time.perf_counter() - t
            fl = flops_pmeiv(r, 6, 6, 3, 3)
            for name, est in ests.items():
                tb, tl = time_updates(est, u, y, n0, 500 if quick else 1500,
                                      100 if quick else 300)
                rows.append({"size": f"Hammerstein AUV N_h={nh} (r_e={r}, dim phi={nxi})",
                             "method": name, "us_block": tb * 1e6, "us_update": tl * 1e6,
                             "updates_per_s": 1 / tb, "refit_window": win,
                             "us_refit": t_refit * 1e6, "speedup_vs_refit": t_refit / tb,
                             "flops_4_10": fl["total"] if name.startswith("PMEIV") else None})
    return rows


def part_tracking(quick):
    seeds = (0, 1) if quick else (0, 1, 2)
    make = {
        "PMEIV (iv)": lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98),
        "PMEIV (po)": lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98,
                                    observation="po"),
        "RecursivePOMOESP": lambda: RecursivePOMOESP(order=3, horizon=3, past=5,
                                                     forgetting=0.98),
        "RPBSID": lambda: RPBSID(order=3, horizon=3, past=5, forgetting=0.98),
    }
    rows = []
    for case, kw in (("ex10", {}), ("ex11", {}),
                     ("ex10 EIV variant", {"coloured": True, "input_noise": 0.1})):
        kind = case.split()[0]
        for name, mk in make.items():
            a, b = [], []
            for s in seeds:
                u, y, eig = ltv_benchmark(kind, s, **kw)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    err = track(mk(), u, y, eig)
                if kind == "ex10":
                    a.append(np.nanmean(err[600:800]))
                    b.append(np.nanmean(err[1100:1500]))
                else:
                    a.append(np.nanmax(err[665 + 150 : 2065]))
                    b.append(np.nanmean(err[2065 + 150 :]))
            rows.append({"case": case, "method": name,
                         "before": float(np.mean(a)), "after": float(np.mean(b)),
                         "after_worst_seed": float(np.max(b))})
    return rows


def _fit(m, uv, yv_meas, yv_clean):
    """Free-run fit % from an x0 estimated on the validation record (None: diverged)."""
    try:
        fp = fit_percent(yv_clean, m.simulate(uv, x0=m.estimate_x0(uv, yv_meas)))
    except Exception:  # a diverging free run is a result, not a crash
        return None
    return [float(v) for v in fp] if np.all(np.isfinite(fp)) else None


def part_hammerstein(quick):
    """Batch EIV vs recursive PM-EIV (lambda = 1) on the same training window.

    Two data sets: (a) REMUS 100 (the issue's recipe: multisine commands, 50 Hz simulation
    decimated to 10 Hz, EIV noise 30 dB on inputs and outputs); (b) the AUV-like Hammerstein
    system ``tests/systems.py::hammerstein65`` with nonlinear feedback at 30 dB EIV noise
    (``tests/test_identify_hammerstein.py`` data).
    """
    import test_identify_hammerstein as th

    out = {}
    u, y, _, _ = remus(3, 1800.0 if quick else 2400.0)
    uv, yvm, _, yvc = remus(4, 600.0)
    sets = {
        "REMUS (n=8, N_h=2, no feedback basis, f=p=6, stable A)":
            (u, y, uv, yvm, yvc, dict(order=8, horizon=6, past=6, harmonics=2,
                                       feedback_harmonics=None, stable=True), 0.1),
        "REMUS (n=6, N_h=4, feedback N_h=4, f=p=3)":
            (u, y, uv, yvm, yvc, dict(order=6, horizon=3, past=3, harmonics=4,
                                       feedback_harmonics=4), 0.1),
    }
    um, ym, uv2, yv2 = th._eiv_feedback_data(N=20000)
    sets["hammerstein65 system (n=2, N_h=4, feedback N_h=4, f=p=3)"] = (
        um, ym, uv2, yv2, yv2, dict(order=2, horizon=3, past=3, harmonics=4,
                                    feedback_harmonics=4), 1.0)
    for label, (u, y, uv, yvm, yvc, kw, dt) in sets.items():
        ntr = u.shape[0]
        res = {"n_train": ntr, "n_init": ntr // 2, "settings": {k: v for k, v in kw.items()}}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rows = {
                "batch EIVMOESP bd=auto": EIVMOESP(**kw).fit(u, y, dt=dt).model_,
                "batch EIVMOESP bd=nullspace": EIVMOESP(bd="nullspace", **kw).fit(
                    u, y, dt=dt).model_,
            }
            for bd, prop in (("output_error", "eivpm"), ("output_error", "correlation"),
                             ("nullspace", "eivpm")):
                rec = PMEIV(forgetting=1.0, bd=bd, propagator=prop, **kw)
                rec.initialize(u[: ntr // 2], y[: ntr // 2], dt=dt)
                rec.update_block(u[ntr // 2 :], y[ntr // 2 :])
                try:
                    rows[f"PMEIV lambda=1 {prop} bd={bd}"] = rec.model_
                except Exception as exc:  # report, do not hide
                    res[f"PMEIV lambda=1 {prop} bd={bd} error"] = f"{type(exc).__name__}: {exc}"
            for name, m in rows.items():
                f = _fit(m, uv, yvm, yvc)
                res[name] = {"fit": f, "fit_mean": None if f is None else float(np.mean(f)),
                             "max_abs_eig": float(np.max(np.abs(m.eigenvalues())))}
        out[label] = res
    return out


_RATIO_CODE = r"""
import sys, time, warnings, json
import numpy as np
from auvsid._threads import single_threaded_blas
from auvsid.recursive import PMEIV, RPBSID, RecursivePOMOESP
d = np.load(sys.argv[1]); u, y = d["u"], d["y"]
n0, nb = int(sys.argv[2]), int(sys.argv[3])
lam = 1 - 1 / (10 * ((72 + 6) * 3))
kw = dict(order=6, horizon=3, past=3, forgetting=lam, harmonics=4, feedback_harmonics=4)
out = {}
warnings.simplefilter("ignore")
for name, cls in (("PMEIV (iv, eivpm)", PMEIV), ("RecursivePOMOESP", RecursivePOMOESP),
                  ("RPBSID", RPBSID)):
    est = cls(**kw).initialize(u[:n0], y[:n0])
    est.update_block(u[n0:n0 + 20], y[n0:n0 + 20])
    best = np.inf
    for rep in range(2):
        k0 = n0 + 20 + rep * nb
        t = time.perf_counter()
        est.update_block(u[k0:k0 + nb], y[k0:k0 + nb])
        best = min(best, (time.perf_counter() - t) / nb)
    out[name] = best * 1e6
print(json.dumps(out))
"""


def part_ratio(quick):
    """Cost of the square-root / QR forms against the previous release, in one run.

    The same REMUS record (4 harmonics, the Hammerstein AUV size) is fed to the estimators of
    this tree and of the previous release (``/work/prev`` or ``$AUVSID_PREV_SRC``), each in
    its own interpreter, alternating three times; the ratio is the median over the pairs of
    us/update now over us/update before (each the best of 2 blocks).
    """
    import os
    import subprocess
    import tempfile

    prev = Path(os.environ.get("AUVSID_PREV_SRC", "/work/prev/src"))
    if not (prev / "auvsid").is_dir():
        return {"skipped": f"no previous release at {prev}"}
    u, y, _, _ = remus(0, 1200.0 if quick else 1500.0)
    n0 = min(6000, u.shape[0] - 3000)
    nb = 500 if quick else 1200
    runs = {"now": [], "previous": []}
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "d.npz"
        np.savez(f, u=u, y=y)
        now = Path(os.environ.get("AUVSID_NOW_SRC", ROOT / "src"))
        for _ in range(1 if quick else 3):  # alternate the trees: a shared machine's load drifts
            for label, src in (("now", now), ("previous", prev)):
                env = dict(os.environ, PYTHONPATH=str(src))
                r = subprocess.run([sys.executable, "-c", _RATIO_CODE, str(f), str(n0),
                                    str(nb)], env=env, capture_output=True, text=True,
                                   check=True)
                runs[label].append(json.loads(r.stdout.strip().splitlines()[-1]))
    rows = []
    for name in runs["now"][0]:
        ratios = [a[name] / b[name] for a, b in zip(runs["now"], runs["previous"], strict=True)]
        us = float(np.median([a[name] for a in runs["now"]]))
        before = float(np.median([b[name] for b in runs["previous"]]))
        rows.append({"method": name, "us_update_now": us, "us_update_previous": before,
                     "ratio_now_over_previous": float(np.median(ratios)),
                     "ratios_per_pair": ratios, "updates_per_s_now": 1e6 / us})
    return {"size": "Hammerstein AUV N_h=4 (r_e=72, dim phi=234)", "previous_src": str(prev),
            "rows": rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (CI smoke)")
    ap.add_argument("--parts", default="cost,tracking,hammerstein,ratio",
                    help="comma-separated subset of cost,tracking,hammerstein,ratio")
    args = ap.parse_args()
    t0 = time.time()
    load0 = __import__("os").getloadavg()  # timings on a shared machine: record its load
    parts = args.parts.split(",")
    cost = part_cost(args.quick) if "cost" in parts else []
    print(f"\n== cost per update (numba: {HAVE_NUMBA}) ==")
    print(f"{'size':46s} {'method':28s} {'us/upd blk':>10s} {'us/update':>10s} {'upd/s':>8s} "
          f"{'refit ms':>9s} {'x refit':>8s} {'flops':>9s}")
    for r in cost:
        fl = "" if r["flops_4_10"] is None else f"{r['flops_4_10']:.2g}"
        print(f"{r['size']:46s} {r['method']:28s} {r['us_block']:10.1f} {r['us_update']:10.1f} "
              f"{r['updates_per_s']:8.0f} {r['us_refit'] / 1e3:9.1f} "
              f"{r['speedup_vs_refit']:8.0f} {fl:>9s}")
    trk = part_tracking(args.quick) if "tracking" in parts else []
    print("\n== tracking, mean |eig error| (ex10: [600,800] / [1100,1500]; "
          "ex11: max over drift after 3/(1-lam) / mean after 2215) ==")
    for r in trk:
        print(f"{r['case']:18s} {r['method']:18s} {r['before']:8.4f} {r['after']:8.4f} "
              f"(worst seed {r['after_worst_seed']:.4f})")
    ham = part_hammerstein(args.quick) if "hammerstein" in parts else {}
    print("\n== Hammerstein end-to-end, EIV 30 dB: free-run fit % on fresh data (x0 estimated) ==")
    for label, res in ham.items():
        print(label)
        for k, v in res.items():
            if isinstance(v, dict) and "fit_mean" in v:
                fm = v["fit_mean"]
                print(f"    {k:40s} {'diverged' if fm is None else f'{fm:7.1f}'}   "
                      f"max|eig| {v['max_abs_eig']:.4f}")
    ratio = part_ratio(args.quick) if "ratio" in parts else {}
    if ratio.get("rows"):
        print("\n== stable (square-root / QR) forms against the previous release, same run ==")
        for r in ratio["rows"]:
            print(f"{r['method']:22s} now {r['us_update_now']:8.1f} us  previous "
                  f"{r['us_update_previous']:8.1f} us  ratio {r['ratio_now_over_previous']:.2f}"
                  f"  ({r['updates_per_s_now']:.0f} updates/s)")
    import os

    out = {"machine": platform.platform(), "python": platform.python_version(),
           "cpus": os.cpu_count(), "loadavg_start": load0, "loadavg_end": os.getloadavg(),
           "numba": HAVE_NUMBA, "quick": args.quick, "seconds": time.time() - t0,
           "cost": cost, "tracking": trk, "hammerstein": ham, "ratio": ratio}
    path = ROOT / "bench" / "results" / "recursive.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    if len(parts) < 4 and path.exists():  # a partial run updates only its own parts
        old = json.loads(path.read_text())
        for key, name in (("cost", "cost"), ("tracking", "tracking"),
                          ("hammerstein", "hammerstein"), ("ratio", "ratio")):
            if name not in parts:
                out[key] = old.get(key, out[key])
    path.write_text(json.dumps(out, indent=1))
    print(f"\nwrote {path} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
