"""Calibration of a vehicle file's coefficients through the simulator (``auvsid.calibrate``).

Four measurements on REMUS 100 (Fossen's file as the prior), written to
``bench/results/calibrate.json`` and printed as a table:

1. **Noise-free round trip**: a 40 s log of the file with six coefficients perturbed (yaw
   damping x1.3, yaw added mass x0.75, rudder lift x1.25, stern-plane lift x0.7, thrust
   coefficient K_T0 x0.8, propeller lag x2), calibrated from the unperturbed file, with the
   exact Jacobian (forward sensitivities of the discrete simulator) and with forward
   differences: largest relative error of the identifiable coefficients and the time of each
   route (ratio in one run).
2. **30 dB errors-in-variables noise and process noise** on two 60 s logs (seven coefficients):
   largest relative error, and the calibrated simulator's free run on an unseen log (fit % on
   u, v, w, q, r) against the prior's.
3. **Monte Carlo coverage** of the 95 % intervals (estimate +- 1.96 sigma, Gauss-Newton with
   the residuals' colour) over M = 100 logs of 30 s with the same noise, five coefficients,
   one log per task on a 2-worker Dask cluster
   (:func:`auvsid.parallel.calibration.calibration_coverage`; ``--scheduler`` another).
4. **A 30-minute log at 10 Hz** with the same noise and 30 free coefficients (every default
   candidate of the file and the two speed fades, all perturbed): time of the exact route, how
   many it finds identifiable and their largest error.

Run: ``python bench/calibrate.py [--quick] [--scheduler local|synchronous|ADDRESS]``
(``--quick``: M = 10 and a 5-minute log).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from _provenance import git_state  # noqa: E402
from auvsid.calibrate import calibrate  # noqa: E402
from auvsid.metrics import fit_percent  # noqa: E402
from auvsid.sim import NoiseSpec, Simulator, load_vehicle  # noqa: E402
from auvsid.sim.coefficients import coefficient_values, with_coefficients  # noqa: E402

PRIOR = load_vehicle("remus100-fossen")
NU0 = [1.5, 0, 0, 0, 0, 0]
ETA0 = [0, 0, 30.0, 0, 0, 0]  # 30 m deep: the zig-zags stay under water
FACTORS = {"damping.linear[5]": 1.3, "added_mass.diagonal[5]": 0.75,
           "actuators.delta_r.C_L_delta": 1.25, "actuators.delta_s.C_L_delta": 0.7,
           "actuators.n.map.K_T0": 0.8, "actuators.n.time_constant_s": 2.0}
NOISE = NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02], input_snr_db=30.0,
                  output_snr_db=30.0)
EXCITED = [0, 1, 2, 4, 5]  # u v w q r: the velocities the propeller, rudder and planes drive
OUT = ROOT / "bench" / "results" / "calibrate.json"


def truth_of(factors: dict) -> dict:
    vals = coefficient_values(PRIOR, list(factors))
    return {n: float(v) * f for (n, f), v in zip(factors.items(), vals, strict=True)}


def manoeuvre(seed: int, duration: float, dt: float) -> np.ndarray:
    """Propeller-speed steps with rudder and stern-plane zig-zags of random periods (N, 3)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    n_levels = max(4, int(duration // 60))
    levels = rng.uniform(800.0, 1500.0, n_levels)
    cmd = np.zeros((n, 3))
    cmd[:, 0] = levels[np.minimum((t / (duration / n_levels)).astype(int), n_levels - 1)]
    cmd[:, 1] = 0.15 * np.sign(np.sin(2 * np.pi * t / rng.uniform(8, 14) + rng.uniform(0, 6)))
    cmd[:, 2] = 0.10 * np.sign(np.sin(2 * np.pi * t / rng.uniform(6, 10) + rng.uniform(0, 6)))
    return cmd


def round_trip() -> dict:
    tr = truth_of(FACTORS)
    log = Simulator(with_coefficients(PRIOR, tr), dt=0.05).run(manoeuvre(1, 40.0, 0.05),
                                                                 nu0=NU0, eta0=ETA0)
    out = {"free": list(tr), "log_s": 40.0}
    for jac in ("exact", "fd"):
        calibrate(log, PRIOR, list(tr), jacobian=jac, max_nfev=2)  # compile and warm caches
        t0 = time.perf_counter()
        cal = calibrate(log, PRIOR, list(tr), jacobian=jac)
        sec = time.perf_counter() - t0
        err = cal.relative_error(tr)
        out[jac] = {"seconds": sec, "max_relative_error": max(err.values()),
                    "all_identifiable": bool(all(cal.identifiable.values()))}
    out["ratio_fd_over_exact"] = out["fd"]["seconds"] / out["exact"]["seconds"]
    return out


def noisy() -> dict:
    tr = truth_of({**FACTORS, "damping.linear[4]": 1.3})
    veh = with_coefficients(PRIOR, tr)
    logs = [Simulator(veh, dt=0.05, seed=s).run(manoeuvre(s, 60.0, 0.05), noise=NOISE,
                                                 nu0=NU0, eta0=ETA0) for s in (1, 2)]
    t0 = time.perf_counter()
    cal = calibrate(logs, PRIOR, list(tr))
    sec = time.perf_counter() - t0
    cmd = manoeuvre(9, 60.0, 0.05)
    ref = Simulator(veh, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    fit = fit_percent(ref.nu, Simulator(cal.vehicle, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0).nu)
    fit0 = fit_percent(ref.nu, Simulator(PRIOR, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0).nu)
    return {"free": list(tr), "logs": 2, "log_s": 60.0, "seconds": sec,
            "relative_error": cal.relative_error(tr),
            "max_relative_error": max(cal.relative_error(tr).values()),
            "all_identifiable": bool(all(cal.identifiable.values())),
            "unseen_fit_percent": dict(zip("u v w p q r".split(), map(float, fit), strict=True)),
            "unseen_fit_excited_min": float(fit[EXCITED].min()),
            "prior_unseen_fit_percent": dict(zip("u v w p q r".split(), map(float, fit0),
                                                 strict=True))}


def coverage(m_runs: int, scheduler: str, n_workers: int) -> dict:
    """The Monte Carlo coverage study (:func:`auvsid.parallel.calibration.calibration_coverage`)
    on ``scheduler``: one 30 s noisy log per task, five coefficients."""
    from auvsid.parallel.calibration import calibration_coverage

    factors = {"damping.linear[5]": 1.3, "added_mass.diagonal[5]": 0.75,
               "actuators.delta_r.C_L_delta": 1.25, "actuators.n.map.K_T0": 0.8,
               "actuators.n.time_constant_s": 2.0}
    tr = truth_of(factors)
    veh = with_coefficients(PRIOR, tr)
    n, dt = 600, 0.05
    t = np.arange(n) * dt
    cmd = np.c_[np.where(t < 15, 1000.0, 1400.0), 0.15 * np.sign(np.sin(2 * np.pi * t / 10)),
                0.05 * np.sign(np.sin(2 * np.pi * t / 7))]
    t0 = time.perf_counter()
    res = calibration_coverage(veh, PRIOR, tr, cmd, dt, noise=NOISE, n_runs=m_runs, seed=1000,
                               nu0=NU0, eta0=ETA0, scheduler=scheduler, n_workers=n_workers)
    sec = time.perf_counter() - t0
    return {"runs": m_runs, "free": list(tr), "log_s": n * dt,
            "coverage": res["coverage"], "coverage_interval": list(res["coverage_interval"]),
            "coverage_per_coefficient": res["coverage_per_coefficient"],
            "std_normalised_error": res["std_normalised_error"], "n_ok": res["n_ok"],
            "failed": res["failed"], "scheduler": res["scheduler"],
            "n_workers": res["n_workers"], "seconds": sec}


def long_log(minutes: float) -> dict:
    """The default candidates of the prior plus the two speed fades (30 for REMUS), each
    perturbed by a factor drawn in [0.8, 1.2]; propeller steps every 30 s, rudder and
    stern-plane zig-zags of varying amplitude; simulated at 0.02 s, logged at 10 Hz."""
    from auvsid.calibrate import default_candidates

    free = [*default_candidates(PRIOR), "damping.speed_fade[0]", "damping.speed_fade[1]"]
    rng = np.random.default_rng(0)
    tr = dict(zip(free, map(float, coefficient_values(PRIOR, free)
                            * rng.uniform(0.8, 1.2, len(free))), strict=True))
    veh = with_coefficients(PRIOR, tr)
    dt, n = 0.1, int(round(60.0 * minutes * 10.0))
    t = np.arange(n) * dt
    cmd = np.zeros((n, 3))
    cmd[:, 0] = np.repeat(rng.uniform(800, 1500, n // 300 + 1), 300)[:n]
    cmd[:, 1] = (0.15 * np.sign(np.sin(2 * np.pi * t / 12))
                 * np.repeat(rng.uniform(0.3, 1, n // 200 + 1), 200)[:n])
    cmd[:, 2] = (0.1 * np.sign(np.sin(2 * np.pi * t / 9 + 1))
                 * np.repeat(rng.uniform(0.3, 1, n // 250 + 1), 250)[:n])
    log = Simulator(veh, dt=0.02, seed=3).run(np.repeat(cmd, 5, axis=0), noise=NOISE, nu0=NU0,
                                              eta0=ETA0).decimate(5)
    t0 = time.perf_counter()
    cal = calibrate(log, PRIOR, free)
    sec = time.perf_counter() - t0
    err = cal.relative_error(tr)
    ident = [k for k in free if cal.identifiable[k]]
    return {"minutes": minutes, "rate_hz": 10.0, "n_free": len(free), "free": free,
            "seconds": sec, "n_identifiable": len(ident),
            "max_relative_error_identifiable": max(err[k] for k in ident) if ident else None,
            "relative_error": err}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="M = 10 and a 5-minute log")
    ap.add_argument("--scheduler", default="local",
                    help="scheduler of the coverage study: local (a 2-worker Dask cluster), "
                         "synchronous or an address")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    res = {"config": {**git_state(ROOT), "python": platform.python_version(),
                      "machine": platform.machine(), "quick": args.quick,
                      "prior": "remus100-fossen",
                      "noise": "process std [0.2 0.2 0.2 0.002 0.02 0.02], 30 dB on inputs "
                               "and outputs"}}
    res["round_trip"] = round_trip()
    res["noisy"] = noisy()
    res["coverage"] = coverage(10 if args.quick else 100, args.scheduler, args.workers)
    res["long_log"] = long_log(5.0 if args.quick else 30.0)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1))
    rt, no, cv, lg = res["round_trip"], res["noisy"], res["coverage"], res["long_log"]
    print(f"{'measurement':52s} {'value':>14s}")
    print(f"{'noise-free round trip, max rel. error (exact)':52s} "
          f"{rt['exact']['max_relative_error']:14.2e}")
    print(f"{'noise-free round trip, fd / exact time':52s} {rt['ratio_fd_over_exact']:14.2f}")
    print(f"{'30 dB EIV, max rel. error':52s} {no['max_relative_error']:14.4f}")
    print(f"{'30 dB EIV, unseen free run min fit % (u v w q r)':52s} "
          f"{no['unseen_fit_excited_min']:14.2f}")
    print(f"{'coverage of 95 %% intervals (M = %d, %s)' % (cv['runs'], cv['scheduler']):52s} "
          f"{cv['coverage']:14.3f}")
    print(f"{'%g-min 10 Hz log, %d free: seconds' % (lg['minutes'], lg['n_free']):52s} "
          f"{lg['seconds']:14.1f}")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
