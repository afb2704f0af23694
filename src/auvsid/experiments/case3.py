"""Case 3 (seed §4.4): identification from the closed-loop circle, trajectory prediction.

Protocol (stated in the report): ``remus100-fossen`` follows the seed's circle (centre
(500, 500) m, radius 300 m, depth 10 m) under auvsid's autopilots and ILOS guidance, from
rest at the origin, with errors-in-variables noise on the measured commands and velocities
and process noise on the dynamics. Every method identifies on the samples before the
calibration time t_cal = 350 s (the dive and the turn onto the circle, the only excited part
of a closed-loop circle). The identified model then runs free from rest over the whole
record on the measured commands; its velocities are integrated through the 6-DOF kinematics
(:func:`auvsid.navigation.calibrated_dead_reckoning`) from the true start pose, and re-started
from the true pose at t_cal (the position calibration of the seed's Fig. 11; the attitude is
taken from the same fix). The distance between predicted and actual positions after t_cal
measures the model.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from auvsid.experiments.case1 import Fitted, batch_methods, singular_values
from auvsid.experiments.common import (
    CaseResult,
    curves_caption,
    evaluate,
    plot_curves,
    plot_predictions,
    plot_singular_values,
)
from auvsid.experiments.data import command_record

__all__ = ["run_case3", "T_CAL"]

T_CAL = 350.0
CENTER = (500.0, 500.0)
RADIUS = 300.0
DEPTH = 10.0


def circle_record(duration: float, seed: int, noise=None, vehicle: str = "remus100-fossen",
                  decimate: int = 5):
    """Run the circle mission; returns its identification record (an IOData, commands as
    measured inputs: :func:`auvsid.experiments.data.command_record`) and the mission log."""
    from auvsid.missions import circle, run_mission
    from auvsid.sim import Simulator, load_vehicle

    sim = Simulator(load_vehicle(vehicle), dt=0.02, seed=seed)
    log = run_mission(sim, circle(center=CENTER, radius=RADIUS, depth=DEPTH), duration,
                      noise=noise).decimate(decimate)
    rec = command_record(log, {"vehicle": vehicle, "duration": duration, "seed": seed,
                               "mission": log.meta.get("mission")})
    return rec, log


def default_noise():
    """EIV noise of Case 3: 30 dB on measured commands and velocities, light process noise."""
    from auvsid.sim import NoiseSpec

    return NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02], input_snr_db=30.0,
                     output_snr_db=30.0)


def run_case3(duration: float = 700.0, seed: int = 0, harmonics: int = 4,
              vehicle: str = "remus100-fossen", progress=None) -> CaseResult:
    """Run Case 3 and return its metrics (trajectory errors), figures and tables."""
    from auvsid.navigation import calibrated_dead_reckoning

    say = progress or (lambda text: None)
    if duration <= T_CAL + 60:
        raise ValueError(f"case 3 needs a record longer than {T_CAL + 60:g} s")
    say("case 3: running the closed-loop circle mission")
    noise = default_noise()
    rec, log = circle_record(duration, seed, noise, vehicle)
    t, u, y, y_clean, eta, dt = rec.t, rec.u, rec.y, rec.y_clean, rec.eta, rec.dt
    n_id = int(np.searchsorted(t, T_CAL))
    results, tracks = {}, {}
    for key, label, fit in batch_methods(harmonics):
        say(f"case 3: {label}")
        res = evaluate(key, label,
                       lambda fit=fit: Fitted(fit(u[:n_id], y[:n_id], dt)), u, y_clean, n_id)
        results[key] = res
        if res.y_sim is not None:
            pred = calibrated_dead_reckoning(res.y_sim, eta, dt, t, T_CAL)
            dist = np.linalg.norm(pred[:, :3] - eta[:, :3], axis=1)
            tracks[key] = (pred, dist)
            after = dist[n_id:]
            if np.all(np.isfinite(after)):
                res.trajectory = {"mean_after_calibration": round(float(after.mean()), 2),
                                  "final": round(float(after[-1]), 2),
                                  "max_after_calibration": round(float(after.max()), 2)}
            else:
                res.trajectory = {"mean_after_calibration": None, "final": None,
                                  "max_after_calibration": None}
        else:
            res.trajectory = {"mean_after_calibration": None, "final": None,
                              "max_after_calibration": None}
    main = results["auv"]
    metrics = {
        "trajectory_error_m": main.trajectory,
        "method": main.label,
        "literal": {"trajectory_error_m": results["literal"].trajectory,
                    "method": results["literal"].label},
        "methods": {k: {**r.summary(), "trajectory_error_m": r.trajectory}
                    for k, r in results.items()},
        "calibration_time_s": T_CAL,
        "identification_segment": f"t = 0–{T_CAL:g} s (dive and turn onto the circle)",
        "tracking": _tracking(log),
    }
    figs = [
        ("case3-trajectory", _plot_tracks(eta, tracks, results, n_id),
         "Case 3: planned circle, actual path and the paths predicted by each identified model "
         f"(position and attitude calibrated at t = {T_CAL:g} s; seed Figs. 10–11)."),
        ("case3-distance", _plot_distance(t, tracks, results, n_id),
         "Case 3: distance between predicted and actual positions."),
        ("case3-velocities",
         plot_predictions(t, y_clean, list(results.values()), n_id,
                          "Case 3: closed-loop circle, model free run"),
         "Case 3: the identified models' velocities in free run on the measured commands."),
    ]
    sv = singular_values(results.values())
    if sv:
        figs.append(("case3-singular-values",
                     plot_singular_values(sv, "Case 3: singular values behind the order"),
                     "Normalised singular values of the MOESP variants on the closed-loop data."))
    curve = plot_curves(results["auv"].model,
                        f"Case 3: separated static curves of {results['auv'].label}")
    if curve is not None:
        figs.append(("case3-curves-auv", curve, curves_caption(
            results["auv"].model, "the AUV-aware model identified from the closed-loop data")))
    rows = [{"method": r.label, "mean after cal. m": r.trajectory["mean_after_calibration"],
             "final m": r.trajectory["final"],
             "max after cal. m": r.trajectory["max_after_calibration"],
             "status": "ok" if r.ok else r.reason} for r in results.values()]
    notes = [
        f"Closed loop: circle centre {CENTER} m, radius {RADIUS:g} m, depth {DEPTH:g} m, ILOS "
        "guidance, integral sliding-mode heading and successive-loop depth autopilots, "
        f"propeller at the vehicle's cruise rpm; {duration:g} s from rest at the origin.",
        "Noise: process noise std (0.2 N, 0.2 N, 0.2 N, 0.002 N·m, 0.02 N·m, 0.02 N·m); "
        "30 dB white measurement noise on the commands and the six velocities.",
        metrics["identification_segment"] + "; trajectory scored after the calibration.",
    ]
    for r in results.values():
        if not r.ok:
            notes.append(f"{r.label}: {r.reason}.")
    return CaseResult("case3", "Case 3 — closed-loop circle and trajectory prediction (seed §4.4)",
                      metrics, {"circle": results}, figs,
                      [("case3-table", rows, "Case 3: distance between predicted and actual "
                        "positions after the calibration")], notes,
                      {"duration_s": duration, "seed": seed, "harmonics": harmonics,
                       "vehicle": vehicle, "calibration_time_s": T_CAL,
                       "noise": noise.as_dict()})


def _tracking(log) -> dict:
    from auvsid.missions import mission_metrics, settled_after

    t_min = settled_after(float(log.t[-1]) + float(log.dt))
    return {"after_s": t_min, **{k: round(v, 3) if isinstance(v, float) else v
                                 for k, v in mission_metrics(log, t_min=t_min).items()}}


def _plot_tracks(eta, tracks, results, n_id) -> Figure:
    fig = Figure(figsize=(7.5, 7), layout="constrained")
    ax = fig.add_subplot()
    a = np.linspace(0, 2 * np.pi, 361)
    ax.plot(CENTER[1] + RADIUS * np.sin(a), CENTER[0] + RADIUS * np.cos(a), "--", color="0.6",
            label="planned circle")
    ax.plot(eta[:, 1], eta[:, 0], color="k", lw=1.5, label="actual")
    for i, (key, (pred, _)) in enumerate(tracks.items()):
        ax.plot(pred[n_id:, 1], pred[n_id:, 0], color=f"C{i}", lw=1.0, label=results[key].label)
    ax.plot(eta[n_id, 1], eta[n_id, 0], "o", color="C3", label="calibration fix")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_aspect("equal", adjustable="box")
    span = np.nanmax(np.abs(eta[:, :2])) * 1.3
    ax.set_xlim(-0.1 * span, span)
    ax.set_ylim(-0.1 * span, span)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def _plot_distance(t, tracks, results, n_id) -> Figure:
    fig = Figure(figsize=(9, 3.8), layout="constrained")
    ax = fig.add_subplot()
    for i, (key, (_, dist)) in enumerate(tracks.items()):
        ax.plot(t[n_id:], dist[n_id:], color=f"C{i}", label=results[key].label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m]")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    return fig
