"""Where the prior is poor: the start of ``auvsid.calibrate`` (``start=``).

REMUS 100, Fossen's file as the truth; two 60 s logs with 30 dB errors-in-variables noise and
process noise (the noise of ``bench/calibrate.py``); ten coefficients free (surge, sway, heave,
pitch and yaw linear damping, pitch and yaw added mass, rudder and stern-plane lift, thrust
coefficient K_T0). The prior is the truth with every one of them multiplied by F or 1/F
(alternately, F = 3 and 10). Four starts of the same calibration:

- ``prior``: output error from the prior (the default);
- ``shooting``: a first fit on one-second windows of the logs, each from its first measured
  sample (multiple shooting), then output error from its estimate;
- ``auv-aware``: the same windows fitted to the free run of the AUV-aware model
  (:func:`auvsid.auv.fit_lifted`, identified on the same two logs in 1 s, no prior needed);
- ``subspace``: the same with a linear subspace model (:func:`auvsid.identify`, PBSID of
  order 12 on the same logs).

Per start: the largest relative error of the coefficients the calibration reports
identifiable, the largest over all ten (surge and sway linear damping are not determined by
these logs and stay at the prior, by design), and the calibrated simulator's free run on an
unseen clean log (fit % on u, v, w, q, r, the velocities the actuators excite); and the
identified models' own free-run fit on the logs.

Run: ``python bench/calibrate_start.py``; prints a table and writes
``bench/results/calibrate_start.json``.
"""

from __future__ import annotations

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
from auvsid.sim import Simulator  # noqa: E402
from auvsid.sim.coefficients import coefficient_values, with_coefficients  # noqa: E402
from calibrate import ETA0, EXCITED, NOISE, NU0, PRIOR, manoeuvre  # noqa: E402

FREE = ["damping.linear[0]", "damping.linear[1]", "damping.linear[2]", "damping.linear[4]",
        "damping.linear[5]", "added_mass.diagonal[4]", "added_mass.diagonal[5]",
        "actuators.delta_r.C_L_delta", "actuators.delta_s.C_L_delta", "actuators.n.map.K_T0"]
#: the prior's factor on each coefficient: F**SIGNS[i]
SIGNS = [-1, 1, 1, -1, 1, -1, 1, -1, 1, -1]
OUT = ROOT / "bench" / "results" / "calibrate_start.json"
DT = 0.05


def _models(logs):
    """The identified models of the two logs (commands in the vehicle's actuator order ->
    the measured body velocities) and their free-run fit % on the logs."""
    from auvsid.auv import fit_lifted
    from auvsid.identify import identify

    u = [lg.commands for lg in logs]
    y = [lg.nu_meas for lg in logs]
    out = {}
    t0 = time.perf_counter()
    auv = fit_lifted(u, y, DT)
    out["auv-aware"] = (auv, time.perf_counter() - t0)
    t0 = time.perf_counter()
    sub = identify(u, y, dt=DT, method="pbsid", order=12)
    out["subspace"] = (sub, time.perf_counter() - t0)
    fits = {}
    for k, (m, _) in out.items():
        fits[k] = [float(np.min(fit_percent(lg.nu, m.simulate(lg.commands,
                                                              y_init=lg.nu_meas[:50]))[EXCITED]))
                   for lg in logs]
    return out, fits


def main() -> dict:
    truth = dict(zip(FREE, map(float, coefficient_values(PRIOR, FREE)), strict=True))
    logs = [Simulator(PRIOR, dt=DT, seed=s).run(manoeuvre(s, 60.0, DT), noise=NOISE, nu0=NU0,
                                                  eta0=ETA0) for s in (1, 2)]
    cmd = manoeuvre(9, 60.0, DT)
    ref = Simulator(PRIOR, dt=DT).run(cmd, nu0=NU0, eta0=ETA0).nu
    calibrate(logs[0], PRIOR, ["damping.linear[5]"], max_nfev=2)  # compile
    models, model_fit = _models(logs)
    res = {"config": {"vehicle": PRIOR.name, "logs": 2, "log_s": 60.0, "dt": DT,
                      "free": FREE, "signs": SIGNS, "start_window_s": 1.0,
                      "python": platform.python_version(), **git_state(ROOT)},
           "model_fit_excited_min": model_fit,
           "model_fit_s": {k: v[1] for k, v in models.items()},
           "cases": {}}
    rows = []
    for F in (3.0, 10.0):
        poor = with_coefficients(PRIOR, {k: v * F ** s for (k, v), s in
                                         zip(truth.items(), SIGNS, strict=True)})
        fit_prior = fit_percent(ref, Simulator(poor, dt=DT).run(cmd, nu0=NU0, eta0=ETA0).nu)
        case = {"prior_unseen_fit_excited_min": float(np.nanmin(fit_prior[EXCITED])),
                "starts": {}}
        for name, start in (("prior", "prior"), ("shooting", "shooting"),
                            ("auv-aware", models["auv-aware"][0]),
                            ("subspace", models["subspace"][0])):
            t0 = time.perf_counter()
            try:
                cal = calibrate(logs, poor, FREE, start=start)
            except Exception as exc:  # recorded, the bench goes on
                case["starts"][name] = {"error": f"{type(exc).__name__}: {exc}"}
                continue
            sec = time.perf_counter() - t0
            err = cal.relative_error(truth)
            ident = [k for k in FREE if cal.identifiable[k]]
            try:
                fit = fit_percent(ref, Simulator(cal.vehicle, dt=DT).run(cmd, nu0=NU0,
                                                                         eta0=ETA0).nu)
                fit_min = float(np.min(fit[EXCITED]))
            except Exception:  # a calibrated file whose free run diverges
                fit_min = float("nan")
            case["starts"][name] = {
                "seconds": sec, "n_identifiable": len(ident),
                "max_relative_error_identifiable": (max(err[k] for k in ident)
                                                    if ident else None),
                "max_relative_error": max(err.values()), "relative_error": err,
                "identifiable": cal.identifiable, "unseen_fit_excited_min": fit_min,
                "stages": cal.provenance["options"]["stages"]}
            rows.append((F, name, case["starts"][name]))
        res["cases"][f"x{F:g}"] = case
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1, default=float) + "\n")
    print(f"{'F':>4} {'start':>10} {'ident':>5} {'max err ident':>14} {'max err all':>12} "
          f"{'unseen fit min %':>17} {'s':>6}")
    for F, name, r in rows:
        mi = r["max_relative_error_identifiable"]
        print(f"{F:4g} {name:>10} {r['n_identifiable']:5d} "
              f"{(mi if mi is not None else float('nan')):14.4f} {r['max_relative_error']:12.3f} "
              f"{r['unseen_fit_excited_min']:17.1f} {r['seconds']:6.1f}")
    print("identified models' free-run fit (min over u v w q r):", model_fit)
    return res


if __name__ == "__main__":
    main()
