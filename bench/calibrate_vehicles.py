"""Calibration round trip of the shipped vehicles other than REMUS 100 (``auvsid.calibrate``).

The protocol of ``bench/calibrate.py`` (REMUS 100), per vehicle: logs of the vehicle file
with 6-8 coefficients perturbed by 20-40 % (damping, added mass, fin or rudder lift, the
thrust map; actuator lags x2, where the vehicle has them) are calibrated from the
unperturbed file as the prior, with the perturbed set free:

1. **Noise-free round trip**: one log (seed 1), ``jacobian="exact"``: largest relative error
   of the identifiable coefficients, whether all are identifiable, and the agreement of the
   exact Jacobian at the prior on that log with the engine's forward differences (the
   coefficients' columns) and with central differences (every column, nuisance included):
   largest relative column difference, a check of the sensitivities for the vehicle's
   layout.
2. **30 dB errors-in-variables noise and process noise** on two logs (seeds 1, 2): 30 dB on
   the measured actuator values and the body velocities, and a white generalized-force
   process noise scaled to the vehicle (its size relative to the signal is measured and
   written: the RMS difference the process noise alone makes to the body velocities over
   their standard deviation). Largest relative error of the identifiable coefficients, and
   each coefficient's sigma over its true value (the calibration's).
3. **Unseen log**: fresh commands (seed 9), the calibrated vehicle's free run against the
   noise-free truth: fit % per body velocity, and its minimum over the velocities the
   vehicle's actuators excite; the prior's free run beside it.
4. **Seed study** (``--mc M``, default 4): stage 2 repeated on M more pairs of logs (seeds
   100 + 2m, 101 + 2m): per coefficient the largest error over the pairs, the standard
   deviation of the relative errors and the mean sigma (so that one pair's result is not a
   lucky draw, and the stated sigma is set against the spread). For the ROV also without
   the lag dither (below), the design that does not determine t1's lag.

The vehicles and their excitations (commands within each actuator's limits):

- ``torpedo-fossen`` (one propeller, four fins): the identification design of
  :func:`auvsid.experiments.vehicles.vehicle_log` (rpm multisine, roll, pitch and yaw
  demands mixed onto the fins, a weak depth hold about 30 m), run on the true vehicle at
  0.05 s. Perturbed: roll and yaw damping, yaw added mass, the top rudder's and the port
  stern plane's lift slopes, the propeller's K_T0 and lag, cross-flow drag. Excited: u v w p
  q r (differential fin deflection rolls it).
- ``bluerov2-heavy`` (eight thrusters, tabulated T200 map): multisine surge, sway, heave
  force and yaw moment demands allocated onto the thrusters
  (:func:`auvsid.control.rov.excitation_commands`), from 20 m depth, at 0.02 s (a sample
  step shorter than the thrusters' lag), plus on t1's command a random +-20 us step dither
  held 0.5 s (fast command steps for its lag; small enough that t1 stays about the table
  points it is calibrated on, 20 us apart). The thrust
  map is a table without a single thrust coefficient: two of thruster t1's points inside the
  range the commands visit are perturbed (1440 and 1560 us) with surge and heave linear
  damping, yaw quadratic damping, surge and yaw added mass and t1's lag. Excited: all six
  (the eight vectored thrusters drive every DOF; roll and pitch through the Munk moments of
  the demanded motion and the thrusters' offsets).
- ``kvlcc2-mmg`` (3-DOF MMG ship, rudder and propeller rate): the design of
  :func:`~auvsid.experiments.vehicles.vehicle_log` (rudder multisine +- 2/3 of 35 deg,
  propeller rate at its self-propulsion value +- 15 %) at 0.1 s from straight running at
  1.18 m/s, calibrated by ``auvsid.calibrate`` like the others (an MMG ship's Jacobian is
  the engine's forward differences: the MMG kernel has no forward sensitivities, so no
  exact-versus-difference check). The ship has no actuator lag among its coefficients (the
  steering gear is a rate limit, not a vehicle-file coefficient). Its process noise is a white
  acceleration on u, v, r held over each step (the ship simulator has no disturbance input).
  Perturbed: sway and yaw linear hull derivatives, sway and yaw added mass, the rudder lift
  slope f_alpha, the propeller thrust coefficient k_0. Excited: u v r.

Run: ``python bench/calibrate_vehicles.py [--vehicles torpedo-fossen,bluerov2-heavy,...]
[--mc M]``;
writes ``bench/results/calibrate_vehicles.json`` (the vehicles run are replaced, the others
kept) and prints a table.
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
from auvsid.sim import NoiseSpec  # noqa: E402
from auvsid.sim.coefficients import coefficient_values, with_coefficients  # noqa: E402

OUT = ROOT / "bench" / "results" / "calibrate_vehicles.json"
VEL = ("u", "v", "w", "p", "q", "r")
SNR_DB = 30.0
SEEDS_NOISY = (1, 2)
SEED_UNSEEN = 9

#: per vehicle: perturbation factors, sample step, log durations (s), process noise, the
#: excited velocities
SPECS = {
    "torpedo-fossen": {
        "factors": {"damping.linear[3]": 1.4, "damping.linear[5]": 1.3,
                    "added_mass.diagonal[5]": 0.75, "actuators.delta_top.C_L_delta": 1.25,
                    "actuators.delta_port.C_L_delta": 0.7, "actuators.n.map.K_T0": 0.8,
                    "actuators.n.time_constant_s": 2.0, "cross_flow.C_d2D": 1.3},
        "categories": {"damping": ["damping.linear[3]", "damping.linear[5]",
                                   "cross_flow.C_d2D"],
                       "added_mass": ["added_mass.diagonal[5]"],
                       "fin_lift": ["actuators.delta_top.C_L_delta",
                                    "actuators.delta_port.C_L_delta"],
                       "thrust": ["actuators.n.map.K_T0"],
                       "lag": ["actuators.n.time_constant_s"]},
        "dt": 0.05, "round_trip_s": 40.0, "noisy_s": 60.0, "unseen_s": 60.0,
        # N, N, N, N m, N m, N m: REMUS 100's (a vehicle of the same mass and size)
        "process_std": [0.2, 0.2, 0.2, 0.002, 0.02, 0.02],
        "excited": ["u", "v", "w", "p", "q", "r"]},
    "bluerov2-heavy": {
        "factors": {"damping.linear[0]": 1.3, "damping.linear[2]": 0.7,
                    "hydrodynamics.N_r|r|": 1.4, "added_mass.diagonal[0]": 0.75,
                    "added_mass.diagonal[5]": 1.3, "actuators.t1.time_constant_s": 2.0,
                    "actuators.t1.map.thrust_N[17]": 0.8,
                    "actuators.t1.map.thrust_N[24]": 0.75},
        "categories": {"damping": ["damping.linear[0]", "damping.linear[2]",
                                   "hydrodynamics.N_r|r|"],
                       "added_mass": ["added_mass.diagonal[0]", "added_mass.diagonal[5]"],
                       "thrust": ["actuators.t1.map.thrust_N[17]",
                                  "actuators.t1.map.thrust_N[24]"],
                       "lag": ["actuators.t1.time_constant_s"]},
        # sampled at the simulator's 0.02 s, shorter than the thrusters' lag (0.029 s,
        # doubled 0.057 s); a +-20 us dither held 0.5 s on t1 (the seed study runs without it
        # too: the spread of t1's lag there)
        "dt": 0.02, "dither": {"thruster": 0, "amplitude_us": 20.0, "hold_s": 0.5},
        "round_trip_s": 40.0, "noisy_s": 60.0, "unseen_s": 60.0,
        # 2.5 % of the 8 N force and 1.8 N m yaw demands; roll and pitch 0.01 N m
        "process_std": [0.2, 0.2, 0.2, 0.01, 0.01, 0.045],
        "excited": ["u", "v", "w", "p", "q", "r"]},
    "kvlcc2-mmg": {
        "factors": {"hull_forces.Y_v_dash": 1.3, "hull_forces.N_r_dash": 0.7,
                    "added_mass.m_y_dash": 1.25, "added_mass.J_z_dash": 0.75,
                    "rudder.f_alpha": 1.3, "propeller.k_0": 0.8},
        "categories": {"damping": ["hull_forces.Y_v_dash", "hull_forces.N_r_dash"],
                       "added_mass": ["added_mass.m_y_dash", "added_mass.J_z_dash"],
                       "rudder_lift": ["rudder.f_alpha"], "thrust": ["propeller.k_0"],
                       "lag": []},
        # 800 s noisy logs: the yaw added mass J_z' enters with the rigid-body yaw inertia as
        # one sum (I_zG + x_G^2 m + J_z) of which it is a minor share, so its relative error
        # is a multiple of the sum's; the seed study's spread of J_z' is its measure
        "dt": 0.1, "round_trip_s": 300.0, "noisy_s": 800.0, "unseen_s": 400.0,
        # m/s^2, m/s^2, rad/s^2 on u, v, r: about the 6-DOF vehicles' share of the signal
        # (process_noise_rms_over_std in the JSON)
        "process_std": [1e-3, 1e-3, 1e-4],
        "excited": ["u", "v", "r"]},
}
SHIP_SPEED = 1.18
TORPEDO_ETA0 = [0.0, 0.0, 30.0, 0.0, 0.0, 0.0]
ROV_ETA0 = [0.0, 0.0, 20.0, 0.0, 0.0, 0.0]


def _load(name):
    from auvsid.experiments.vehicles import load_any

    return load_any(name)


def truth_of(prior, factors: dict) -> dict:
    vals = coefficient_values(prior, list(factors))
    return {n: float(v) * f for (n, f), v in zip(factors.items(), vals, strict=True)}


# ----------------------------------------------------------------------------- commands
def commands(name: str, vehicle, seed: int, duration: float, dt: float,
             dither: bool = True) -> np.ndarray:
    """The excitation commands (N, n_act) of ``vehicle`` (module docstring); ``dither``:
    the ROV's lag dither (random +-amplitude steps, ``default_rng([seed, 11])``)."""
    if name == "bluerov2-heavy":
        import tomllib

        from auvsid.control.allocation import ThrustAllocator
        from auvsid.control.rov import excitation_commands
        from auvsid.experiments.vehicles import ROV_DEMAND

        data = tomllib.loads(Path(vehicle.path).read_text(encoding="utf-8"))
        alloc = ThrustAllocator.from_actuators(data["actuators"])
        rb = data["rigid_body"]
        cmd, _ = excitation_commands(alloc, duration, dt, amplitude=ROV_DEMAND,
                                     net_weight=float(rb["weight"]) - float(rb["buoyancy"]),
                                     seed=seed)
        d = SPECS[name].get("dither")
        if dither and d:
            j, n = d["thruster"], cmd.shape[0]
            k = max(1, int(round(d["hold_s"] / dt)))
            steps = np.random.default_rng([seed, 11]).choice([-1.0, 1.0], n // k + 1)
            a = vehicle.actuators[j]
            cmd[:, j] = np.clip(cmd[:, j] + d["amplitude_us"] * np.repeat(steps, k)[:n],
                                a.lower, a.upper)
        return cmd
    from auvsid.experiments.vehicles import vehicle_log

    return np.asarray(vehicle_log(vehicle, duration=duration, dt=dt, dt_sim=dt,
                                  seed=seed).commands)


# ----------------------------------------------------------------------------- 6-DOF route
def _run6(vehicle, name, cmd, dt, noise=None, seed=0):
    from auvsid.sim import Simulator

    eta0 = TORPEDO_ETA0 if name == "torpedo-fossen" else ROV_ETA0
    return Simulator(vehicle, dt=dt, seed=seed).run(cmd, noise=noise, eta0=eta0)


def jacobian_check(log, prior, free, h=1e-5) -> dict:
    """The exact Jacobian at the prior against differences of the residuals: largest
    relative column difference ||J_exact - J_diff|| / ||J_exact|| over the coefficients'
    columns (the engine's forward differences, ``jacobian="fd"``) and over every column,
    nuisance included (central differences, step ``h`` in the scaled variables; forward
    differences are off by their truncation error on the weakly seen nuisance columns)."""
    from auvsid.calibrate.engine import CalibrationProblem
    from auvsid.calibrate.logs import as_cal_logs

    pb = CalibrationProblem(prior, free, as_cal_logs(log, prior))
    z = np.zeros(pb.n_params)
    je, jf = pb.jacobian_exact(z)[: pb.n_data], pb.jacobian_fd(z)[: pb.n_data]
    jc = np.empty_like(je)
    for j in range(pb.n_params):
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        jc[:, j] = (pb.data_residuals(zp) - pb.data_residuals(zm)) / (2 * h)
    nrm = np.linalg.norm(je, axis=0)
    p = pb.p
    return {"coefficients_vs_forward": float(np.max(np.linalg.norm(je - jf, axis=0)[:p]
                                                    / nrm[:p])),
            "all_columns_vs_central": float(np.max(np.linalg.norm(je - jc, axis=0) / nrm)),
            "columns": int(pb.n_params)}


def _setup(name: str, route: str, channels) -> tuple:
    """(spec, prior, truth values, free names, true vehicle, dt, excited channel indices,
    the vehicle's JSON entry so far) of ``name``."""
    sp = SPECS[name]
    prior = _load(name)
    tr = truth_of(prior, sp["factors"])
    free = list(tr)
    out = {"route": route, "free": free, "factors": sp["factors"],
           "categories": sp["categories"], "truth": tr, "dt": sp["dt"],
           "excited": sp["excited"]}
    return (sp, prior, tr, free, with_coefficients(prior, tr), sp["dt"],
            [list(channels).index(c) for c in sp["excited"]], out)


def six_dof(name: str, mc: int) -> dict:
    from auvsid.calibrate import calibrate

    sp, prior, tr, free, truth, dt, exc, out = _setup(name, "auvsid.calibrate", VEL)
    # 1. noise-free
    log = _run6(truth, name, commands(name, truth, 1, sp["round_trip_s"], dt), dt)
    calibrate(log, prior, free, max_nfev=2)  # compile and warm the caches
    t0 = time.perf_counter()
    cal = calibrate(log, prior, free, jacobian="exact")
    sec = time.perf_counter() - t0
    out["noise_free"] = _summary(cal.relative_error(tr), cal.identifiable, sec,
                                 sp["round_trip_s"], 1)
    out["noise_free"]["jacobian_exact_vs_fd"] = jacobian_check(log, prior, free)
    # 2. noisy
    cal, out["noisy"] = _noisy6(name, prior, truth, tr, sp, dt, SEEDS_NOISY)
    # 3. unseen
    cmd = commands(name, truth, SEED_UNSEEN, sp["unseen_s"], dt)
    ref = _run6(truth, name, cmd, dt).nu
    fit = fit_percent(ref, _run6(cal.vehicle, name, cmd, dt).nu)
    fit0 = fit_percent(ref, _run6(prior, name, cmd, dt).nu)
    out["unseen"] = _unseen(fit, fit0, exc, VEL, sp["unseen_s"])
    # 4. seed study
    runs = [_noisy6(name, prior, truth, tr, sp, dt, _mc_seeds(m))[1] for m in range(mc)]
    out["seed_study"] = _study(runs, tr)
    if sp.get("dither") and mc:
        runs = [_noisy6(name, prior, truth, tr, sp, dt, _mc_seeds(m), dither=False)[1]
                for m in range(mc)]
        out["seed_study_without_dither"] = _study(runs, tr)
    return out


def _mc_seeds(m: int) -> tuple:
    return (100 + 2 * m, 101 + 2 * m)


def _study(runs: list, tr: dict) -> dict:
    """Per coefficient over the runs: largest relative error, standard deviation of the
    signed relative errors, mean sigma over the true value."""
    if not runs:
        return {"pairs": 0}
    signed = {k: [r["signed_relative_error"][k] for r in runs] for k in tr}
    return {"pairs": len(runs), "seeds": [r["seeds"] for r in runs],
            "max_relative_error": {k: float(max(abs(x) for x in v)) for k, v in signed.items()},
            "max_relative_error_all": float(max(max(abs(x) for x in v)
                                                for v in signed.values())),
            "sd_relative_error": ({k: float(np.std(v, ddof=1)) for k, v in signed.items()}
                                  if len(runs) > 1 else None),
            "mean_sigma_relative": {k: float(np.mean([r["sigma_relative"][k] for r in runs]))
                                    for k in tr},
            "all_identifiable": bool(all(r["all_identifiable"] for r in runs))}


def _noisy6(name, prior, truth, tr, sp, dt, seeds, dither=True):
    """The noisy stage on the logs of ``seeds``: (Calibration, summary)."""
    from auvsid.calibrate import calibrate

    noise = NoiseSpec(process_std=sp["process_std"], input_snr_db=SNR_DB,
                      output_snr_db=SNR_DB)
    cmds = [commands(name, truth, s, sp["noisy_s"], dt, dither) for s in seeds]
    logs = [_run6(truth, name, c, dt, noise, s) for c, s in zip(cmds, seeds, strict=True)]
    proc = [_run6(truth, name, c, dt, NoiseSpec(process_std=sp["process_std"]), s)
            for c, s in zip(cmds, seeds, strict=True)]
    clean = [_run6(truth, name, c, dt) for c in cmds]
    t0 = time.perf_counter()
    cal = calibrate(logs, prior, list(tr), jacobian="exact")
    sec = time.perf_counter() - t0
    out = _summary(cal.relative_error(tr), cal.identifiable, sec, sp["noisy_s"], len(logs))
    out["dt"] = dt
    out["seeds"] = list(seeds)
    out["signed_relative_error"] = {k: float(cal.estimates[k] / tr[k] - 1.0) for k in tr}
    out["sigma_relative"] = {k: float(cal.sigma[k] / abs(tr[k])) for k in tr}
    out["process_noise_rms_over_std"] = _proc_ratio([p.nu for p in proc],
                                                    [c.nu for c in clean])
    return cal, out


# ----------------------------------------------------------------------------- ship route
def _ship_run(ship, cmd, dt):
    """(N, 3) [u, v, r] of a noise-free ship run from straight running."""
    from auvsid.sim.ship import ShipSimulator

    return np.asarray(ShipSimulator(ship, dt=dt).run(cmd, speed=SHIP_SPEED).nu)[:, [0, 1, 5]]


def _ship_log(ship, cmd, dt, process_std=None, seed=0, snr_db=None):
    """A ship's simulator :class:`~auvsid.sim.Log` of ``cmd`` from straight running: with
    ``process_std`` a white acceleration (u, v, r) held over each step, drawn from
    ``default_rng([seed, 7])`` (stepped, logged by ``ShipSimulator.log_of``); with
    ``snr_db`` white noise on the measured u, v, r at that SNR (``default_rng([seed, 30])``).
    """
    from auvsid.sim.log import Log
    from auvsid.sim.ship import ACTUATORS, ShipSimulator, ShipState

    sim = ShipSimulator(ship, dt=dt)
    if process_std is None:
        log = sim.run(cmd, speed=SHIP_SPEED)
    else:
        rng = np.random.default_rng([seed, 7])
        std = np.asarray(process_std, dtype=float)
        states = [sim.initial_state(speed=SHIP_SPEED)]
        for k in range(cmd.shape[0]):
            nxt = sim.step(states[-1], cmd[k])
            x = np.array(nxt.x)
            x[3:6] += dt * std * rng.standard_normal(3)
            states.append(ShipState(nxt.t, nxt.k, x))
        log = sim.log_of(states, cmd)
    if snr_db is None:
        return log
    nu = np.asarray(log.nu)
    clean = _ship_run(ship, cmd, dt)  # the noise's scale: the noise-free run's std
    rng = np.random.default_rng([seed, 30])
    nu_meas = nu.copy()
    nu_meas[:, [0, 1, 5]] += (clean.std(axis=0) * 10 ** (-snr_db / 20)
                              * rng.standard_normal((nu.shape[0], 3)))
    return Log.from_arrays(log.t, log.commands, log.u_applied, nu, log.eta, nu_meas=nu_meas,
                           meta=dict(log.meta), actuators=ACTUATORS)


def ship(name: str, mc: int) -> dict:
    ch = ("u", "v", "r")
    sp, prior, tr, free, truth, dt, exc, out = _setup(
        name, "auvsid.calibrate (an MMG ship: forward-difference Jacobian)", ch)
    # 1. noise-free
    log = _ship_log(truth, commands(name, truth, 1, sp["round_trip_s"], dt), dt)
    t0 = time.perf_counter()
    cal = calibrate(log, prior, free)
    out["noise_free"] = _summary(cal.relative_error(tr), cal.identifiable,
                                 time.perf_counter() - t0, sp["round_trip_s"], 1)
    out["noise_free"]["jacobian"] = cal.provenance["options"]["jacobian"]
    # 2. noisy: process noise in the run, 30 dB on the measured u, v, r
    cal, out["noisy"] = _noisy_ship(name, prior, truth, tr, sp, SEEDS_NOISY)
    # 3. unseen
    cmd = commands(name, truth, SEED_UNSEEN, sp["unseen_s"], dt)
    ref = _ship_run(truth, cmd, dt)
    fit = fit_percent(ref, _ship_run(cal.vehicle, cmd, dt))
    fit0 = fit_percent(ref, _ship_run(prior, cmd, dt))
    out["unseen"] = _unseen(fit, fit0, exc, ch, sp["unseen_s"])
    # 4. seed study
    out["seed_study"] = _study([_noisy_ship(name, prior, truth, tr, sp, _mc_seeds(m))[1]
                                for m in range(mc)], tr)
    return out


def _noisy_ship(name, prior, truth, tr, sp, seeds):
    """The ship's noisy stage on the logs of ``seeds``: (Calibration, summary)."""
    dt = sp["dt"]
    cmds = [commands(name, truth, sd, sp["noisy_s"], dt) for sd in seeds]
    logs = [_ship_log(truth, c, dt, sp["process_std"], sd, SNR_DB)
            for c, sd in zip(cmds, seeds, strict=True)]
    t0 = time.perf_counter()
    cal = calibrate(logs, prior, list(tr))
    out = _summary(cal.relative_error(tr), cal.identifiable, time.perf_counter() - t0,
                   sp["noisy_s"], len(logs))
    out["seeds"] = list(seeds)
    out["signed_relative_error"] = {k: float(cal.estimates[k] / tr[k] - 1.0) for k in tr}
    out["sigma_relative"] = {k: float(cal.sigma[k] / abs(tr[k])) for k in tr}
    out["input_noise"] = ("none on the commands the fit uses (as a simulator log's command "
                          "channels); 30 dB on the measured u, v, r")
    out["process_noise_rms_over_std"] = _proc_ratio(
        [np.asarray(lg.nu)[:, [0, 1, 5]] for lg in logs],
        [_ship_run(truth, c, dt) for c in cmds], ("u", "v", "r"))
    return cal, out


# ----------------------------------------------------------------------------- summaries
def _summary(err: dict, ident: dict, sec: float, log_s: float, n_logs: int) -> dict:
    idn = [k for k in err if ident[k]]
    return {"logs": n_logs, "log_s": log_s, "seconds": sec,
            "relative_error": {k: float(v) for k, v in err.items()},
            "identifiable": {k: bool(v) for k, v in ident.items()},
            "all_identifiable": bool(all(ident.values())),
            "not_identifiable": [k for k in err if not ident[k]],
            "max_relative_error": max(float(err[k]) for k in idn) if idn else None}


def _proc_ratio(with_proc, clean, names=VEL) -> dict:
    a, b = np.vstack(with_proc), np.vstack(clean)
    sd = b.std(axis=0)
    r = np.sqrt(np.mean((a - b) ** 2, axis=0)) / np.where(sd > 0, sd, np.nan)
    return {c: (None if not np.isfinite(x) else float(x)) for c, x in zip(names, r, strict=True)}


def _unseen(fit, fit0, exc, names, log_s) -> dict:
    return {"log_s": log_s, "seed": SEED_UNSEEN,
            "fit_percent": dict(zip(names, map(float, fit), strict=True)),
            "fit_excited_min": float(np.min(fit[exc])),
            "prior_fit_percent": dict(zip(names, map(float, fit0), strict=True)),
            "prior_fit_excited_min": float(np.min(fit0[exc]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", default=",".join(SPECS),
                    help="comma-separated vehicles (default all three)")
    ap.add_argument("--mc", type=int, default=4,
                    help="pairs of noisy logs of the seed study (default 4; 0: none)")
    args = ap.parse_args()
    names = [v.strip() for v in args.vehicles.split(",") if v.strip()]
    bad = [v for v in names if v not in SPECS]
    if bad:
        ap.error(f"unknown vehicle(s) {', '.join(bad)}; choose from {', '.join(SPECS)}")
    res = json.loads(OUT.read_text()) if OUT.exists() else {"vehicles": {}}
    res["config"] = {**git_state(ROOT), "python": platform.python_version(),
                     "machine": platform.machine(), "snr_db": SNR_DB,
                     "seeds_noisy": list(SEEDS_NOISY), "seed_unseen": SEED_UNSEEN,
                     "seed_study_pairs": args.mc,
                     "process_std": {k: v["process_std"] for k, v in SPECS.items()}}
    for v in names:
        t0 = time.perf_counter()
        res["vehicles"][v] = ship(v, args.mc) if v == "kvlcc2-mmg" else six_dof(v, args.mc)
        res["vehicles"][v]["seconds_total"] = time.perf_counter() - t0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1))
    hdr = (f"{'vehicle':16s} {'free':>4s} {'nf max err':>11s} {'nf ident':>8s} "
           f"{'noisy max err':>13s} {'n ident':>7s} {'unseen min':>10s} {'prior min':>9s} "
           f"{'seeds max err':>13s} {'s':>6s}")
    print(hdr)
    for v, r in res["vehicles"].items():
        nf, no, un = r["noise_free"], r["noisy"], r["unseen"]
        mc = r.get("seed_study", {}).get("max_relative_error_all", float("nan"))
        print(f"{v:16s} {len(r['free']):4d} {nf['max_relative_error']:11.2e} "
              f"{str(nf['all_identifiable']):>8s} {no['max_relative_error']:13.4f} "
              f"{str(no['all_identifiable']):>7s} {un['fit_excited_min']:10.2f} "
              f"{un['prior_fit_excited_min']:9.2f} {mc:13.4f} {r['seconds_total']:6.1f}")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
