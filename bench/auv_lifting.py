"""Ablation of the AUV-aware lifted model on simulated REMUS records (``docs/theory/auv-model.md``).

Records: :func:`auvsid.experiments.records.remus_record` (remus100-fossen, multisine rpm
1100 ± 250, rudder ±10°, stern ±25° with a weak pitch/depth hold, 1500 s at 10 Hz, from
rest), seeds 0..n-1,
clean and (``--noise``) with 20 dB EIV noise on commands and outputs.  Protocol (issue 10):
identify on the first 60 %, free run from rest over the whole record, fit % of the last
40 % against the noise-free outputs.

Rows: the full recipe (``LiftingSpec()`` defaults, gated SIV; noise mode ridge 1e-2 on noisy
data), the automatic selection of ``identify(u, y, dt)`` (``docs/theory/selection.md``), each
ingredient removed in turn (SIV, u²-scheduled fins, attitude, rpm lag, all lags, deflation,
the midpoint kinematics replaced by the literal forward Euler of step 2), and the seed's plain
separable structure beside it: full-state LS with the paper's features (Hu = 4, deflated
Hy = 2 on y only) and the subspace fallback (EIV-MOESP, pure Hammerstein Hu = 2, stable A,
n = 8), plus EIV-MOESP on the lifted regressors (item 3, equal features).  A diverged free
run is shown as ``div`` and scored -100 in the means.

Run: ``.venv/bin/python bench/auv_lifting.py [--seeds 3] [--noise] [--quick]``; prints a table
and writes ``bench/results/auv_lifting.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path

import numpy as np

from auvsid.auv import LiftingSpec, fit_lifted, select_auv
from auvsid.auv.subspace import LiftedSubspace
from auvsid.experiments.records import add_eiv_noise, remus_record
from auvsid.identify import identify
from auvsid.metrics import fit_percent

OUT = Path(__file__).parent / "results" / "auv_lifting.json"
NAMES = ["u", "v", "w", "p", "q", "r"]


def _ablations(noisy):
    ridge = 1e-2 if noisy else 1e-3  # noise mode
    base = LiftingSpec(ridge=ridge)
    rows = [
        ("full recipe (LS + gated SIV)", "gated", base),
        ("- SIV (LS only)", False, base),
        ("- u^2-scheduled fins", "gated", base.replace(sched=False)),
        ("- attitude", "gated", base.replace(attitude=False)),
        ("- rpm lag", "gated", base.replace(lags=(None, 0.1, 0.1))),
        ("- all command lags", "gated", base.replace(lags=None)),
        ("- deflation", "gated", base.replace(deflate=False)),
        ("literal Euler kinematics", "gated", base.replace(kinematics="euler")),
    ]
    return rows


def _fit_row(kind, spec_or_none, siv, rec, ne):
    u, y, dt = rec.u[:ne], rec.y[:ne], rec.dt
    if kind == "lifted":
        if siv == "gated":
            m = _gated(spec_or_none, u, y, dt)
        else:
            m = fit_lifted(u, y, dt, spec_or_none, siv=False)
        return m.simulate(rec.u)
    if kind == "auto":
        return select_auv(u, y, dt).simulate(rec.u)
    if kind == "seed-regression":
        m = identify(u, y, method="regression", order=6, harmonics=4, feedback_harmonics=2,
                     dt=dt, ridge=1e-3)
        return m.simulate(rec.u)
    if kind == "seed-eiv":
        m = identify(u, y, method="eiv", order=8, harmonics=2, feedback_harmonics=None, dt=dt,
                     stable=True)
        return m.simulate(rec.u, x0=m.estimate_x0(u, y))
    if kind == "lifted-eiv":
        est = LiftedSubspace("eiv", order=6, horizon=2, stable=True).fit(u, y, dt)
        return est.simulate(rec.u)
    raise ValueError(kind)


def _gated(spec, u, y, dt):
    """AUVLifted with every option of ``spec`` and the SIV gate (``docs/theory/selection.md``)."""
    from auvsid.auv.fit import VALIDATION_SPLIT, free_run_score

    n_est = int(VALIDATION_SPLIT * u.shape[0])
    ls = fit_lifted(u[:n_est], y[:n_est], dt, spec, siv=False)
    iv = fit_lifted(u[:n_est], y[:n_est], dt, spec, siv=True)
    s_ls, _ = free_run_score(ls, u, y, n_est)
    s_iv = free_run_score(iv, u, y, n_est)[0] if iv.provenance["siv_applied"] else -np.inf
    return fit_lifted(u, y, dt, spec, siv=bool(s_iv >= s_ls - 0.5))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--noise", action="store_true", help="also the 20 dB EIV records")
    ap.add_argument("--quick", action="store_true", help="one seed, no automatic selection")
    args = ap.parse_args(argv)
    seeds = list(range(1 if args.quick else args.seeds))
    settings = [("clean", None)] + ([("20 dB EIV", 20.0)] if args.noise else [])
    results = {"protocol": __doc__.split("\n\n")[1].replace("\n", " "), "seeds": seeds,
               "machine": platform.platform(), "settings": {}}
    for label, snr in settings:
        rows = [(name, "lifted", spec, siv) for name, siv, spec in _ablations(snr is not None)]
        if not args.quick:
            rows.insert(1, ("automatic selection (identify)", "auto", None, None))
        rows += [("seed: full-state LS, paper features", "seed-regression", None, None),
                 ("seed: EIV-MOESP Hammerstein (fallback)", "seed-eiv", None, None),
                 ("EIV-MOESP on the lifted regressors", "lifted-eiv", None, None)]
        table = {name: [] for name, *_ in rows}
        times = {name: [] for name, *_ in rows}
        for s in seeds:
            rec = remus_record(seed=s)
            if snr is not None:
                rec = add_eiv_noise(rec, snr, seed=s)
            ne = rec.split_index(0.6)
            for name, kind, spec, siv in rows:
                t0 = time.perf_counter()
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        ys = _fit_row(kind, spec, siv, rec, ne)
                    f = fit_percent(rec.y_clean[ne:], ys[ne:])
                except Exception as exc:  # a failing baseline is a result, not a crash
                    f = np.full(6, np.nan)
                    print(f"  {name} seed {s}: {type(exc).__name__}: {exc}"[:160])
                table[name].append([None if not np.isfinite(v) else round(float(v), 2)
                                    for v in f])
                times[name].append(round(time.perf_counter() - t0, 2))
        print(f"\n{label}: free-run fit % on the last 40 % (mean over seeds {seeds}; "
              "div = diverged)")
        print(f"{'configuration':42s}" + "".join(f"{n:>8s}" for n in NAMES) + "   worst u/q/r"
              + "   s/fit")
        summary = {}
        for name in table:
            arr = np.array([[np.nan if v is None else v for v in r] for r in table[name]])
            div = np.isnan(arr)
            mean = np.where(div, -100.0, arr).mean(axis=0)
            worst = np.where(div, -100.0, arr).min(axis=0)
            cells = "".join(f"{'div':>8s}" if div[:, j].all() else f"{mean[j]:8.1f}"
                            for j in range(6))
            print(f"{name:42s}{cells}   {worst[0]:5.1f}/{worst[4]:5.1f}/{worst[5]:5.1f}"
                  f"   {np.mean(times[name]):5.1f}")
            summary[name] = {"per_seed": table[name], "mean": [round(float(v), 2) for v in mean],
                             "worst": [round(float(v), 2) for v in worst],
                             "diverged_runs": int(div.all(axis=1).sum()),
                             "seconds": times[name]}
        results["settings"][label] = summary
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=1))
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    main()
