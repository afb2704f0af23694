"""Fault-diagnosis study (issue 9): detection delays of the model-based FaultDetector.

Trials: :func:`auvsid.missions.diagnosis.fault_trial` — the circle mission on
remus100-fossen, 400 s (RK4 at 0.05 s, autopilots at 10 Hz), measurement noise STUDY_NOISE
(0.02 m/s on u, v, w; 0.002 rad/s on p, q, r; 5 rpm / 0.002 rad on the actuators), actuator
position monitoring off (the vehicle has no fin position feedback), learning 120 s.

Rows:

- ``stuck``: the acceptance study of tests/test_diagnosis.py — faults from
  ``default_rng(2026)``: onset ~ U(150, 360) s, stuck angle ±U(3°, 10°), rudder and stern
  plane alternating, noise seeds 0..n-1; ``healthy``: fault-free runs, noise seeds 100..;
- ``stuck_small``: the same draws with ±U(0.5°, 3°) (below the acceptance distribution: where
  detection stops being certain);
- ``thrust``: ThrustLoss 40 %, 20 %, 10 % at a drawn onset; ``frozen``: SensorFrozen on u, w, r;
- ``pf_stuck`` / ``pf_healthy`` / ``pf_thrust``: the same at the platform's sensor noise
  (``auvsid.platform.components.platform_noise``, 10x quieter), fault-free runs of 450 s
  (through the circle's turn-in at ~200 s);
- ``mow_healthy`` / ``mow_stuck``: a lawnmower (4 legs of 400 m, 80 m apart, 10 m; 900 / 800 s)
  without and with a stuck fin (onset U(200, 700) s, default_rng(5)): turns are planned
  changes of regime, not tested for 60 s after each new waypoint.

Run: ``.venv/bin/python bench/diagnosis.py [--seeds 10]``; prints the table and writes
``bench/results/diagnosis.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from auvsid.missions import SensorFrozen, ThrustLoss, lawnmower
from auvsid.missions.diagnosis import STUDY_NOISE, draw_stuck_fin, fault_trial

OUT = Path(__file__).parent / "results" / "diagnosis.json"


def _row(study, label, seed, fault, r, expect):
    first = r["first"] or {}
    got = (first.get("kind"), first.get("channel"))
    return {"study": study, "fault": label, "seed": seed,
            "onset": r["onset"], "delay_s": r["delay"], "kind": got[0], "channel": got[1],
            "classified": None if expect is None else got == expect,
            "false_alarms": r["false"], "n_alarms": len(r["alarms"])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="stuck-fin and fault-free runs")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    rng = np.random.default_rng(2026)
    draws = [draw_stuck_fin(rng, "delta_r" if i % 2 == 0 else "delta_s")
             for i in range(args.seeds)]
    for i, f in enumerate(draws):
        r = fault_trial(i, f)
        rows.append(_row("stuck", f"{f.channel} {np.degrees(f.value):+.1f} deg", i, f, r,
                         ("fin_stuck", f.channel)))
    for i in range(args.seeds):
        r = fault_trial(100 + i)
        rows.append(_row("healthy", "none", 100 + i, None, r, None))
    rng = np.random.default_rng(2027)
    for i in range(6):
        f = draw_stuck_fin(rng, "delta_r" if i % 2 == 0 else "delta_s", angle_deg=(0.5, 3.0))
        r = fault_trial(200 + i, f)
        rows.append(_row("stuck_small", f"{f.channel} {np.degrees(f.value):+.1f} deg", 200 + i,
                         f, r, ("fin_stuck", f.channel)))
    rng = np.random.default_rng(2028)
    for frac in (0.4, 0.2, 0.1):
        for i in range(3):
            f = ThrustLoss(t=float(rng.uniform(150.0, 360.0)), fraction=frac)
            r = fault_trial(300 + i, f)
            rows.append(_row("thrust", f"thrust -{frac:.0%}", 300 + i, f, r,
                             ("thrust_loss", "n_rpm")))
    for ch in ("u", "w", "r"):
        for i in range(3):
            f = SensorFrozen(ch, t=float(rng.uniform(150.0, 360.0)))
            r = fault_trial(400 + i, f)
            rows.append(_row("frozen", f"{ch} frozen", 400 + i, f, r, ("sensor_frozen", ch)))
    mow = lawnmower((0.0, 0.0), length=400.0, spacing=80.0, legs=4, depth=10.0)
    for i in range(3):
        r = fault_trial(500 + i, mission=mow, duration=900.0)
        rows.append(_row("mow_healthy", "none", 500 + i, None, r, None))
    rng = np.random.default_rng(5)
    for i in range(6):
        f = draw_stuck_fin(rng, "delta_r" if i % 2 == 0 else "delta_s", window=(200.0, 700.0))
        r = fault_trial(i, f, mission=mow, duration=800.0)
        rows.append(_row("mow_stuck", f"{f.channel} {np.degrees(f.value):+.1f} deg", i, f, r,
                         ("fin_stuck", f.channel)))

    # the platform's sensors (auvsid.platform.components.platform_noise, 10x quieter)
    from auvsid.platform.components import INPUT_STD, OUTPUT_STD

    pnz = {"input_std": INPUT_STD, "output_std": OUTPUT_STD}
    rng = np.random.default_rng(2026)
    for i in range(args.seeds):
        f = draw_stuck_fin(rng, "delta_r" if i % 2 == 0 else "delta_s")
        r = fault_trial(i, f, noise=pnz)
        rows.append(_row("pf_stuck", f"{f.channel} {np.degrees(f.value):+.1f} deg", i, f, r,
                         ("fin_stuck", f.channel)))
    for i in range(args.seeds):
        r = fault_trial(600 + i, noise=pnz, duration=450.0)
        rows.append(_row("pf_healthy", "none", 600 + i, None, r, None))
    rng = np.random.default_rng(2029)
    for frac in (0.4, 0.2, 0.1):
        for i in range(3):
            f = ThrustLoss(t=float(rng.uniform(150.0, 360.0)), fraction=frac)
            r = fault_trial(700 + i, f, noise=pnz)
            rows.append(_row("pf_thrust", f"thrust -{frac:.0%}", 700 + i, f, r,
                             ("thrust_loss", "n_rpm")))

    print(f"{'study':12s} {'fault':18s} {'seed':>4s} {'onset':>7s} {'delay':>7s} "
          f"{'kind / channel':28s} {'ok':>3s} {'false':>5s}")
    for r in rows:
        d = "-" if r["delay_s"] is None else f"{r['delay_s']:.2f}"
        o = "-" if r["onset"] is None else f"{r['onset']:.1f}"
        kc = f"{r['kind']} / {r['channel']}" if r["kind"] else "-"
        ok = "" if r["classified"] is None else ("yes" if r["classified"] else "no")
        print(f"{r['study']:12s} {r['fault']:18s} {r['seed']:4d} {o:>7s} {d:>7s} {kc:28s} "
              f"{ok:>3s} {r['false_alarms']:5d}")
    summary = {}
    for study in ("stuck", "stuck_small", "thrust", "frozen", "mow_stuck", "pf_stuck",
                  "pf_thrust"):
        sel = [r for r in rows if r["study"] == study]
        d = [r["delay_s"] for r in sel if r["delay_s"] is not None]
        summary[study] = {"n": len(sel),
                          "detected_within_30s": sum(1 for x in d if x <= 30.0),
                          "classified": sum(1 for r in sel if r["classified"]),
                          "delay_min_s": min(d) if d else None,
                          "delay_median_s": float(np.median(d)) if d else None,
                          "delay_max_s": max(d) if d else None,
                          "false_alarms": sum(r["false_alarms"] for r in sel)}
    for study in ("healthy", "mow_healthy", "pf_healthy"):
        sel = [r for r in rows if r["study"] == study]
        summary[study] = {"n": len(sel), "false_alarms": sum(r["n_alarms"] for r in sel)}
    print(json.dumps(summary, indent=1))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "setup": {"mission": "circle (500, 500) r=300 m, 10 m, 1525 rpm",
                  "vehicle": "remus100-fossen", "duration_s": 400.0, "sim_dt_s": 0.05,
                  "control_dt_s": 0.1, "learn_s": 120.0, "noise_std": STUDY_NOISE,
                  "monitor_actuators": False,
                  "stuck_draws": "default_rng(2026): onset U(150, 360) s, angle +-U(3, 10) deg"},
        "summary": summary, "rows": rows,
        "wall_s": round(time.perf_counter() - t0, 1), "machine": platform.machine(),
        "python": platform.python_version()}, indent=1))
    print(f"wrote {OUT} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
