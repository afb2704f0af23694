"""Identification of every shipped vehicle with ``identify(..., vehicle=NAME)`` and its defaults.

Records: :func:`auvsid.experiments.vehicles.vehicle_record` (the multisine designs of
``docs/vehicle-records.md``: the four-fin torpedo, BlueROV2 Heavy, the KVLCC2 MMG ship), at
10 Hz, seeds 0 and 1 (:data:`SEEDS`), of the lengths in :data:`DURATIONS_S` (what a user
logs in one run), clean and with 20 dB errors-in-variables noise on every command and
velocity (``noise="eiv20db"``).

Protocol (the acceptance of the vehicles issue): ``identify`` on the first 60 % with no option
but ``vehicle=`` (the layout's search of ``docs/theory/selection.md``); free run over the
whole record on the measured commands, from rest when the record starts at rest (the AUV and
the ROV) or from the state estimated on its first 50 samples (the ship, logged under way;
:func:`auvsid.model.simulation.choose_initial_state`, "auto"); fit % of every output on the
last 40 %, which identification never saw, against the noise-free outputs.  The velocities
the actuators excite (``meta["excited"]``) carry the targets: clean >= 95 %, 20 dB >= 85 %;
the others are reported.

Run: ``.venv/bin/python bench/vehicle_identification.py [--vehicles NAME ...] [--clean-only]
[--seeds 0 1]``; prints a table and writes ``bench/results/vehicle_identification.json``
(``--out`` elsewhere; ``--merge A.json B.json`` joins runs split by seed).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "results" / "vehicle_identification.json"
#: the vehicles and their record lengths (s)
DURATIONS_S = {"torpedo-fossen": 1200.0, "bluerov2-heavy": 1200.0, "kvlcc2-mmg": 2400.0}
NOISES = (None, "eiv20db")
#: acceptance targets on the excited velocities (fit %)
TARGETS = {"clean": 95.0, "eiv20db": 85.0}
SPLIT = 0.6
#: the record seeds (excitation phases and noise): a bound must hold on more than one
SEEDS = (0, 1)


def run_case(vehicle: str, duration: float, noise, seed: int = 0) -> dict:
    """One record, identified and scored by the protocol of the module docstring."""
    import auvsid
    from auvsid.experiments.vehicles import vehicle_record
    from auvsid.metrics import fit_percent
    from auvsid.model.simulation import choose_initial_state

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = vehicle_record(vehicle, duration=duration, seed=seed, noise=noise)
    t_rec = time.perf_counter() - t0
    n = rec.split_index(SPLIT)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = auvsid.identify(rec.u[:n], rec.y[:n], dt=rec.dt, vehicle=vehicle)
    t_id = time.perf_counter() - t0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = choose_initial_state(model, rec.u, rec.y, "auto")
        y_sim = (model.simulate(rec.u, y_init=rec.y[:start.window]) if start.measured
                 else model.simulate(rec.u))
    t_sim = time.perf_counter() - t0
    fits = fit_percent(rec.extra["y_clean"][n:], y_sim[n:])
    sel = model.provenance.get("selection", {})
    excited = list(rec.meta["excited"])
    fit = {name: (round(float(f), 2) if np.isfinite(f) else None)
           for name, f in zip(rec.y_names, fits, strict=True)}
    key = "clean" if noise is None else str(noise)
    worst = min((fit[c] if fit[c] is not None else -np.inf) for c in excited)
    return {
        "vehicle": vehicle, "noise": key, "seed": seed, "duration_s": duration, "dt": rec.dt,
        "n_samples": int(rec.u.shape[0]), "n_identification": int(n),
        "model": type(model).__name__, "start": start.mode,
        "fit_percent": fit, "excited": excited, "target": TARGETS[key],
        "min_excited": round(float(worst), 2) if np.isfinite(worst) else None,
        "meets_target": bool(np.isfinite(worst) and worst >= TARGETS[key]),
        "chosen": sel.get("label"), "validation_score": sel.get("validation_score"),
        "siv": sel.get("siv"), "n_candidates": len(sel.get("candidates", [])),
        "seconds": {"record": round(t_rec, 2), "identify": round(t_id, 2),
                    "simulate": round(t_sim, 3)},
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", nargs="*", default=list(DURATIONS_S))
    ap.add_argument("--clean-only", action="store_true")
    ap.add_argument("--seeds", type=int, nargs="*", default=list(SEEDS))
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--merge", type=Path, nargs="*", default=None,
                    help="write --out from the cases of these result files (runs split by seed)")
    args = ap.parse_args(argv)
    if args.merge:
        parts = [json.loads(p.read_text()) for p in args.merge]
        result = {**parts[0], "cases": [c for p in parts for c in p["cases"]],
                  "seeds": sorted({c["seed"] for p in parts for c in p["cases"]}),
                  "durations_s": {k: v for p in parts for k, v in p["durations_s"].items()}}
        args.out.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.out}")
        return result
    rows = []
    for seed, veh in [(s, v) for s in args.seeds for v in args.vehicles]:
        for noise in NOISES[:1] if args.clean_only else NOISES:
            r = run_case(veh, DURATIONS_S[veh], noise, seed)
            rows.append(r)
            fits = "  ".join(f"{k} {'div' if v is None else f'{v:5.1f}'}"
                             for k, v in r["fit_percent"].items())
            print(f"{veh:16s} {seed} {r['noise']:8s} {fits}  | excited min {r['min_excited']} "
                  f"(target {r['target']:g}) {'ok' if r['meets_target'] else 'SHORT'}  "
                  f"{r['chosen'].split(' layout=')[0]}  id {r['seconds']['identify']:.0f} s",
                  flush=True)
    result = {
        "protocol": "identify(u[:60 %], y[:60 %], dt, vehicle=NAME), defaults; free run over "
                    "the whole record from rest or from the measured start (auto); fit % of "
                    "the last 40 % against the noise-free outputs",
        "split": SPLIT, "seeds": list(args.seeds),
        "durations_s": {v: DURATIONS_S[v] for v in args.vehicles},
        "targets": TARGETS, "cases": rows,
        "platform": {"python": platform.python_version(), "machine": platform.machine(),
                     "numpy": np.__version__},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
