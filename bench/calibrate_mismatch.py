"""Structure mismatch: REMUS 100 logs of Prestero's coefficient file calibrated from Fossen's
physics-based file (``auvsid.calibrate``).

Prestero's file (``remus100-prestero``, MIT thesis 2001) is open-loop unstable in pitch and
7 N buoyant, so its logs are flown under its speed, heading and depth autopilots
(:func:`auvsid.experiments.records.autopilot_flight`: rpm, heading and depth set-point steps
with a two-sine fin dither, process noise), logged at 10 Hz with 30 dB errors-in-variables
noise on the commands and the velocities (and 0.2 degree noise on roll and pitch).

Measured, on a 600 s training flight and an unseen 300 s flight:

1. **The ceilings.** The true file replaying the unseen log open loop (measured commands,
   measured initial state) on 15 s windows, and re-flying the unseen mission under the same
   autopilot and set points without noise: what any model can reach on each route.
2. **The prior.** Fossen's file on the same routes, and how far it is from Prestero's
   (steady speed at the same rpm).
3. **The calibration** from Fossen's file (every default candidate plus the buoyancy and the
   centre of gravity's height, 30 free), by multiple shooting: the training flight cut into
   3 s windows, each a log with its measured initial state (a free run of a pitch-unstable
   vehicle longer than that diverges, for the true file too). Its data residual (noise-scaled
   RMS) against the true file's on the same windows, and its fits on both routes.

Run: ``.venv/bin/python bench/calibrate_mismatch.py``; prints a table and writes
``bench/results/calibrate_mismatch.json``.
"""

from __future__ import annotations

import json
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from _provenance import git_state  # noqa: E402
from auvsid.calibrate import calibrate, default_candidates  # noqa: E402
from auvsid.calibrate.engine import CalibrationProblem  # noqa: E402
from auvsid.calibrate.logs import as_cal_logs  # noqa: E402
from auvsid.experiments.records import autopilot_flight, autopilot_references  # noqa: E402
from auvsid.io import IOData  # noqa: E402
from auvsid.metrics import fit_percent  # noqa: E402
from auvsid.sim import NoiseSpec, Simulator, load_vehicle  # noqa: E402

OUT = ROOT / "bench" / "results" / "calibrate_mismatch.json"
TRUE, PRIOR = load_vehicle("remus100-prestero"), load_vehicle("remus100-fossen")
PROCESS = NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02])
EIV = NoiseSpec(input_snr_db=30.0, output_snr_db=30.0)
DECIMATE = 5  # 0.02 s simulation, 10 Hz log
CHANNELS = ["u", "v", "w", "p", "q", "r", "phi", "theta"]
NAMES = ["u", "v", "w", "p", "q", "r"]
EXTRA_FREE = ["rigid_body.buoyancy", "rigid_body.r_g[2]"]


def flight(seed: int, duration: float, noise_seed: int) -> dict:
    """A logged flight of the true vehicle: clean and measured commands and states (10 Hz)."""
    refs = autopilot_references(TRUE, duration, np.random.default_rng(seed))
    fl = autopilot_flight(TRUE, refs, seed=seed, noise=PROCESS)
    u, y, eta = (fl[k][::DECIMATE] for k in ("commands", "nu", "eta"))
    rng = np.random.default_rng(noise_seed)
    um = u + EIV.sample(rng, u.shape[0], "input", u)
    ym = y + EIV.sample(rng, y.shape[0], "output", y)
    em = eta + np.c_[np.zeros((len(u), 3)), rng.normal(0.0, np.radians(0.2), (len(u), 3))]
    return {"refs": refs, "u": u, "y": y, "eta": eta, "um": um, "ym": ym, "em": em,
            "nu_full": fl["nu"]}


def windows(fl: dict, w: int) -> list:
    """The flight cut into logs of ``w`` samples (measured commands, velocities, attitude)."""
    out = []
    for k in range(0, fl["um"].shape[0] - w + 1, w):
        s = slice(k, k + w)
        out.append(IOData(np.arange(w) * 0.1, fl["um"][s], np.c_[fl["ym"][s], fl["em"][s][:, 3:5]],
                          0.1, ["cmd_n", "cmd_delta_r", "cmd_delta_s"], CHANNELS))
    return out


def replay_windows(vehicle, fl: dict, w: int) -> dict:
    """Median free-run fit % (u..r) of ``vehicle`` replaying each w-sample window open loop
    from the window's measured first state, against the clean velocities."""
    fits = []
    for k in range(0, fl["um"].shape[0] - w + 1, w):
        s = slice(k, k + w)
        log = Simulator(vehicle, dt=0.02).run(np.repeat(fl["um"][s], DECIMATE, axis=0),
                                              nu0=fl["ym"][s][0], eta0=fl["em"][s][0],
                                              act0=fl["um"][s][0]).decimate(DECIMATE)
        fits.append(fit_percent(fl["y"][s], log.nu))
    return dict(zip(NAMES, map(float, np.median(np.array(fits), axis=0)), strict=True))


def reflight(vehicle, fl: dict) -> dict:
    """Fit % (u..r, every 0.02 s) of ``vehicle`` re-flying the flight's set points under the
    true vehicle's autopilot, no noise, against the logged flight's clean velocities."""
    f = autopilot_flight(vehicle, fl["refs"], autopilot_vehicle=TRUE)
    return {**dict(zip(NAMES, map(float, fit_percent(fl["nu_full"], f["nu"])), strict=True)),
            "surfaced": bool(f["surfaced"])}


def scaled_rms(vehicle, names, logs) -> float:
    """Noise-scaled RMS data residual of ``vehicle`` on ``logs`` (measured initial states):
    1 for a vehicle that matches the logs to their noise."""
    prob = CalibrationProblem(vehicle, names, as_cal_logs(logs, vehicle, CHANNELS),
                              initial_state="measured")
    r = prob.data_residuals(np.zeros(prob.n_params))
    return float(np.sqrt(np.mean(r**2)))


def steady_speed(vehicle, rpm: float = 1500.0) -> float:
    """Mean surge speed (m/s) over the last 30 s of 120 s at ``rpm`` under the true vehicle's
    heading and depth autopilots (constant set points 0 rad, 10 m): open loop, Prestero's
    file pitches away."""
    n = 6000
    refs = {"rpm": np.full(n, rpm), "psi": np.zeros(n), "z": np.full(n, 10.0), "h": 0.02}
    f = autopilot_flight(vehicle, refs, dither_deg=0.0, autopilot_vehicle=TRUE)
    return float(f["nu"][-1500:, 0].mean())


def main() -> dict:
    warnings.simplefilter("ignore")  # SurfaceWarning of the diverging replays: measured below
    train = flight(3, 600.0, 99)
    test = flight(11, 300.0, 98)
    res = {"config": {**git_state(ROOT), "python": platform.python_version(),
                      "machine": platform.machine(), "true": TRUE.name, "prior": PRIOR.name,
                      "train_s": 600.0, "test_s": 300.0, "window_train_s": 3.0,
                      "window_replay_s": 15.0, "noise": "30 dB EIV on commands and "
                      "velocities, 0.2 deg on roll and pitch, process std [0.2 0.2 0.2 0.002 "
                      "0.02 0.02]"}}
    res["steady_speed_1500rpm"] = {"true": steady_speed(TRUE), "prior": steady_speed(PRIOR)}
    res["true"] = {"replay_15s": replay_windows(TRUE, test, 150),
                   "reflight": reflight(TRUE, test)}
    res["prior"] = {"replay_15s": replay_windows(PRIOR, test, 150),
                    "reflight": reflight(PRIOR, test)}
    logs = windows(train, 30)
    free = default_candidates(PRIOR) + EXTRA_FREE
    t0 = time.perf_counter()
    cal = calibrate(logs, PRIOR, free, outputs=CHANNELS, initial_state="measured", max_nfev=300)
    sec = time.perf_counter() - t0
    res["calibrated"] = {
        "free": free, "n_free": len(free), "n_windows": len(logs), "seconds": sec,
        "n_identifiable": int(sum(cal.identifiable.values())),
        "stages": cal.provenance["options"]["stages"],
        "replay_15s": replay_windows(cal.vehicle, test, 150),
        "reflight": reflight(cal.vehicle, test),
        "scaled_rms_train": scaled_rms(cal.vehicle, free[:1], logs),
        "estimates": cal.estimates, "prior_values": cal.prior_values}
    res["true"]["scaled_rms_train"] = scaled_rms(TRUE, ["hydrodynamics.N_r|r|"], logs)
    res["prior"]["scaled_rms_train"] = scaled_rms(PRIOR, free[:1], logs)
    c = res["calibrated"]
    res["acceptance"] = {"target_fit": 90.0, "channels": ["u", "q", "r"],
                         "met_reflight": all(c["reflight"][k] >= 90.0 for k in "uqr"),
                         "met_replay": all(c["replay_15s"][k] >= 90.0 for k in "uqr"),
                         "true_met_replay": all(res["true"]["replay_15s"][k] >= 90.0
                                                for k in "uqr")}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1, default=float) + "\n")
    print(f"steady speed at 1500 rpm: true {res['steady_speed_1500rpm']['true']:.2f} m/s, "
          f"prior {res['steady_speed_1500rpm']['prior']:.2f} m/s")
    print(f"{'vehicle':<12}{'route':<16}" + "".join(f"{n:>9}" for n in NAMES) + f"{'rms/σ':>9}")
    for key in ("true", "prior", "calibrated"):
        for route in ("replay_15s", "reflight"):
            row = res[key][route]
            tail = f"{res[key]['scaled_rms_train']:>9.2f}" if route == "replay_15s" else ""
            print(f"{key:<12}{route:<16}" + "".join(f"{row[n]:>9.1f}" for n in NAMES) + tail)
    print(f"calibration: {c['n_free']} free, {c['n_identifiable']} identifiable, "
          f"{c['n_windows']} windows, {sec:.0f} s")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return res


if __name__ == "__main__":
    main()
