"""The closed-loop mission runner: mission control + motion control around the simulator.

:func:`run_mission` checks the plan, then steps the simulator, and every control period it
(1) reads the measured signals (noisy when the run has a :class:`~auvsid.sim.NoiseSpec`,
lost channels replaced by dead reckoning), (2) runs the mission-control supervisor (depth
limit, stuck-actuator detection, operator abort), (3) the guidance law and (4) the
autopilots, then applies operator overrides and injected faults to the command. The log
holds the simulator's columns plus the guidance references, the cross-track error (the true
one, ``cross_track``, and the one navigation saw, ``cross_track_nav``), the controller
states, the mission mode and fault flags; ``meta["events"]`` lists every event with its
time. An abort (operator, depth limit, fault) cancels the overrides issued before it.

The autopilots run at ``control_dt`` (default 0.1 s, 10 Hz; Fossen's PVS runs them at the
integration step) and hold their command between calls (zero-order hold); their
integrators use ``control_dt`` as the step. All per-step work is plain float math.
"""

from __future__ import annotations

import math

import numpy as np

from auvsid._validation import InputError, check_positive
from auvsid.control.autopilot import STATE_NAMES, Autopilot
from auvsid.control.gains import load_gains
from auvsid.control.kernels import clip
from auvsid.guidance.los import PathFollower
from auvsid.guidance.paths import WaypointPath
from auvsid.missions.events import ACTUATORS, SENSORS, ActuatorStuck, SensorLoss, check_events
from auvsid.missions.plan import Mission, ensure_plan

__all__ = ["run_mission", "EXTRA_COLUMNS", "MODES", "FAULT_BITS", "mission_metrics"]

#: Mission modes recorded in the ``mode`` column.
MODES = {"follow": 0, "complete": 1, "abort": 2, "surfaced": 3, "stopped": 4}
#: Bits of the ``fault_flags`` column.
FAULT_BITS = {"depth_limit": 1, "actuator_stuck": 2, "sensor_loss": 4, "operator_abort": 8,
              "override": 16}
#: Extra log columns written by :func:`run_mission`, in order.
EXTRA_COLUMNS = ("psi_ref", "z_ref", "rpm_ref", "cross_track", "cross_track_nav", "along_track",
                 "path_angle", "guidance_int", *STATE_NAMES, "mode", "fault_flags", "waypoint")

_SURFACE_Z = 0.5          # m: "surfaced" below this depth after an abort
_STUCK_TOL = (50.0, math.radians(2.0), math.radians(2.0))  # rpm, rad, rad
_STUCK_TIME = 2.0         # s of persistent command/actuator mismatch before declaring it stuck
_STUCK_RATE = 0.02        # 1/s: closing the gap slower than this (time constant > 50 s) = stuck


def _vehicle_of(sim):
    for name in ("vehicle", "veh"):
        v = getattr(sim, name, None)
        if v is not None:
            return v
    raise InputError("sim must be an auvsid.sim.Simulator (it has no vehicle)")


def _noise_std(noise, signal: str, width: int) -> np.ndarray | None:
    """Per-channel std of a noise signal for closed loop (SNR specs are refused here)."""
    if noise is None or not noise.has(signal):
        return None
    if getattr(noise, f"{signal}_snr_db") is not None:
        raise InputError(f"closed-loop runs need {signal} noise as {signal}_std: an SNR is "
                         "relative to the clean signal of the whole run, unknown in advance")
    s = np.asarray(noise.std(signal), dtype=float)
    return s if np.any(s > 0) else None


def _streams(sim, seed):
    """Measurement-noise streams: the simulator's own (``sim.noise_streams()``), or ones from
    ``seed`` when given."""
    if seed is None and hasattr(sim, "noise_streams"):
        return sim.noise_streams()
    from auvsid.sim.noise import make_streams

    return make_streams(seed)


def run_mission(sim, mission: Mission, duration: float, *, noise=None, overrides=(),
                faults=(), eta0=None, nu0=None, control_dt: float = 0.1, gains=None,
                heading_law: str | None = None, anti_windup: bool = True,
                depth_limit: float | None = None, stop_when_done: bool = False,
                seed=None):
    """Fly ``mission`` in closed loop on ``sim`` for ``duration`` seconds.

    Parameters
    ----------
    sim : auvsid.sim.Simulator
        Uses ``sim.dt``, its vehicle (``name``, ``limits``), ``initial_state``, ``step``,
        ``applied``.
    mission : Mission
        From :func:`circle`, :func:`waypoints`, :func:`lawnmower` or :func:`from_name`. The
        plan is checked first (:func:`check_plan`); a refused plan raises
        :class:`PlanRefused` with the reason.
    duration : float
        Length of the run (s).
    noise : NoiseSpec, optional
        Noise as standard deviations (an SNR needs the whole run and is refused): process
        noise is the simulator's force disturbance; input noise is added to the applied
        actuator values (``u_meas``) and output noise to ``nu`` (``nu_meas``), which the
        autopilots then read. The pose ``eta`` is read noise-free (the seed's platform
        navigates on its motion-control computer).
    overrides : sequence of Override
        Operator interventions (replace commands or set points, or abort and surface). One
        whose time is past ``duration`` is an error.
    faults : sequence of ActuatorStuck or SensorLoss
        Injected faults. Mission control detects them from the signals and reacts: a stuck
        actuator (command and actuator disagree for 2 s) aborts the mission (propeller off if
        the stern plane is stuck); a lost sensor reads NaN and is replaced by dead reckoning
        (a lost depth or heading channel also aborts).
    eta0, nu0 : sequence of 6, optional
        Initial pose and velocities (default: at rest at the origin).
    control_dt : float
        Autopilot and guidance period (s), rounded to a multiple of ``sim.dt``.
    gains : AutopilotGains, optional
        Defaults to the gains stored for the vehicle (:func:`auvsid.control.load_gains`).
    heading_law : {"ismc", "pid"}, optional
        Overrides the heading law of the gains.
    anti_windup : bool
        Autopilot anti-windup (default on).
    depth_limit : float, optional
        Depth (m) at which mission control aborts; default the vehicle's ``depth_max_m``.
    stop_when_done : bool
        End the log when a waypoint mission has reached its last waypoint.
    seed : int, optional
        Seed of the measurement noise (default: the simulator's streams,
        ``sim.noise_streams()``).

    Returns
    -------
    Log
        The simulator's log (``t``, ``commands``, ``u_applied``, ``nu``, ``eta``, and
        ``u_meas``/``nu_meas`` with noise) with the extra columns :data:`EXTRA_COLUMNS`
        and ``meta`` keys ``mission``, ``guidance``, ``control_dt``, ``events``,
        ``waypoints_reached_t``/``waypoints_reached_dist`` (waypoint missions).

    Examples
    --------
    >>> from auvsid.sim import Simulator, load_vehicle           # doctest: +SKIP
    >>> from auvsid.missions import circle, run_mission          # doctest: +SKIP
    >>> sim = Simulator(load_vehicle("remus100-fossen"), dt=0.02)            # doctest: +SKIP
    >>> log = run_mission(sim, circle(center=(500, 500), radius=300, depth=10), 700.0)
    ...                                                          # doctest: +SKIP
    >>> mission_metrics(log, t_min=500.0)["cross_track_rms"] < 2.0          # doctest: +SKIP
    True
    """
    veh = _vehicle_of(sim)
    g = gains if gains is not None else load_gains(veh.name)
    ensure_plan(mission, veh, g)
    duration = check_positive("duration", duration)
    overrides, faults = check_events(overrides, faults, duration)
    control_dt = check_positive("control_dt", control_dt)
    dt = float(sim.dt)
    every = max(1, int(round(control_dt / dt)))
    h = every * dt
    n_steps = int(round(duration / dt))
    if n_steps < 1:
        raise InputError(f"duration {duration:g} s is shorter than one step dt={dt:g} s")
    lim = veh.limits
    n_max = float(lim.n_max_rpm)
    dmax = (float(getattr(lim, "delta_r_max_rad", lim.delta_max_rad)),
            float(getattr(lim, "delta_s_max_rad", lim.delta_max_rad)))
    z_lim = float(lim.depth_max_m) if depth_limit is None else check_positive(
        "depth_limit", depth_limit)

    ap = Autopilot.for_vehicle(veh, gains=g, anti_windup=anti_windup, heading_law=heading_law)
    gd = {"law": g.guidance.law, "delta": g.guidance.delta, "kappa": g.guidance.kappa,
          "gamma": g.guidance.gamma, "ref_wn": g.guidance.ref_wn, **mission.guidance}
    path = mission.new_path()
    follower = PathFollower(path, law=gd["law"], delta=gd["delta"], kappa=gd["kappa"],
                            gamma=gd["gamma"])
    ap.heading.ref_wn = gd["ref_wn"]
    rpm_plan = mission.rpm
    u_plan = mission.speed if mission.rpm is None else None
    cruise = rpm_plan if rpm_plan is not None else g.speed.rpm

    # noise (std only in closed loop) and its streams
    std_in = _noise_std(noise, "input", 3)
    std_out = _noise_std(noise, "output", 6)
    if noise is not None and noise.has("process"):
        _noise_std(noise, "process", 6)  # refuses an SNR
    noisy = std_in is not None or std_out is not None
    if noisy:
        st = _streams(sim, seed)
        w_in = st.input.standard_normal((n_steps, 3)) * (0.0 if std_in is None else std_in)
        w_out = st.output.standard_normal((n_steps, 6)) * (0.0 if std_out is None else std_out)

    # preallocated log (layout.md; vehicle.md §1.5 item 6)
    t_log = np.empty(n_steps)
    cmd_log = np.empty((n_steps, 3))
    ua_log = np.empty((n_steps, 3))
    nu_log = np.empty((n_steps, 6))
    eta_log = np.empty((n_steps, 6))
    ext = np.empty((n_steps, len(EXTRA_COLUMNS)))
    events: list[dict] = []

    def event(t, kind, detail=""):
        events.append({"t": round(float(t), 6), "event": kind, "detail": detail})

    if noise is not None and noise.has("process"):  # process noise d(k) is the simulator's
        state = sim.initial_state(eta0=eta0, nu0=nu0, noise=noise)
    else:
        state = sim.initial_state(eta0=eta0, nu0=nu0)
    ap.reset(psi=float(state.eta[5]), z=float(state.eta[2]))
    stuck = [None, None, None]                  # value each actuator is stuck at
    stuck_onset = [f for f in faults if isinstance(f, ActuatorStuck)]
    losses = [f for f in faults if isinstance(f, SensorLoss)]
    mismatch_t = [0.0, 0.0, 0.0]
    ua_prev = [float(v) for v in sim.applied(state)]
    detected_stuck = [False, False, False]
    lost_known = set()
    nav = [0.0] * 12                            # last good / dead-reckoned measurement
    mode = MODES["follow"]
    flags = 0
    abort_psi = 0.0
    abort_t = math.inf                          # an abort cancels the overrides issued before it
    psi_ref = z_ref = 0.0
    rpm_ref = cruise
    cmd = np.zeros(3)
    intended = [0.0, 0.0, 0.0]
    override_on = set()
    done_k = n_steps

    for k in range(n_steps):
        t = k * dt
        eta_k = state.eta
        nu_k = state.nu
        ua = sim.applied(state)
        # --- injected actuator faults: stuck from their onset -------------------------
        for f in stuck_onset:
            i = ACTUATORS.index(f.channel)
            if stuck[i] is None and t >= f.t:
                stuck[i] = float(ua[i]) if f.value is None else f.value
        if k % every == 0:
            # --- (1) measurements ---------------------------------------------------------
            meas = [float(v) for v in eta_k] + [float(v) for v in nu_k]
            if noisy:
                for j in range(6):
                    meas[6 + j] += w_out[k, j]
            for f in losses:
                if t >= f.t and (f.until is None or t < f.until):
                    meas[SENSORS.index(f.channel)] = math.nan
            for j in range(12):
                if math.isfinite(meas[j]):
                    if j in lost_known:
                        lost_known.discard(j)
                        event(t, "sensor_restored", SENSORS[j])
                    nav[j] = meas[j]
                else:
                    if j not in lost_known:
                        lost_known.add(j)
                        flags |= FAULT_BITS["sensor_loss"]
                        event(t, "sensor_loss", SENSORS[j])
                        if SENSORS[j] in ("z", "psi") and mode == MODES["follow"]:
                            mode = MODES["abort"]
                            abort_psi, abort_t = nav[5], t
                            event(t, "abort", f"lost {SENSORS[j]} sensor")
            if lost_known:
                _dead_reckon(nav, lost_known, h)
            e6 = nav[:6]
            n6 = nav[6:]
            # --- (2) supervisor -------------------------------------------------------------
            for o in overrides:
                if o.abort and o.active(t) and mode in (MODES["follow"], MODES["complete"]):
                    mode = MODES["abort"]
                    abort_psi, abort_t = e6[5], t
                    flags |= FAULT_BITS["operator_abort"]
                    event(t, "abort", "operator")
            if e6[2] > z_lim and not flags & FAULT_BITS["depth_limit"]:
                flags |= FAULT_BITS["depth_limit"]
                event(t, "depth_limit", f"z={e6[2]:.2f} m > {z_lim:g} m")
                if mode in (MODES["follow"], MODES["complete"]):
                    mode = MODES["abort"]
                    abort_psi, abort_t = e6[5], t
                    event(t, "abort", "depth limit")
            for i in range(3):
                # stuck: the actuator is off its command and does not move towards it (a
                # healthy first-order actuator closes the gap at rate gap / T, T <= 1 s)
                lim_i = n_max if i == 0 else dmax[i - 1]
                gap = clip(intended[i], -lim_i, lim_i) - float(ua[i])
                progress = (float(ua[i]) - ua_prev[i]) * (1.0 if gap >= 0 else -1.0) / h
                if abs(gap) > _STUCK_TOL[i] and progress < _STUCK_RATE * abs(gap):
                    mismatch_t[i] += h
                else:
                    mismatch_t[i] = 0.0
                ua_prev[i] = float(ua[i])
                if mismatch_t[i] >= _STUCK_TIME and not detected_stuck[i]:
                    detected_stuck[i] = True
                    flags |= FAULT_BITS["actuator_stuck"]
                    event(t, "actuator_stuck", ACTUATORS[i])
                    if mode in (MODES["follow"], MODES["complete"], MODES["abort"]):
                        if i == 2:
                            mode = MODES["stopped"]
                            abort_t = min(abort_t, t)
                            event(t, "stop", "stern plane stuck: propeller off")
                        elif mode != MODES["abort"]:
                            mode = MODES["abort"]
                            abort_psi, abort_t = e6[5], t
                            event(t, "abort", f"{ACTUATORS[i]} stuck")
            if mode == MODES["abort"] and e6[2] < _SURFACE_Z:
                mode = MODES["surfaced"]
                event(t, "surfaced")
            # --- (3) guidance ----------------------------------------------------------------
            if mode in (MODES["follow"], MODES["complete"]):
                psi_ref, z_ref = follower.step(e6[0], e6[1], h, t)
                rpm_ref = cruise
                if path.done and mode == MODES["follow"]:
                    mode = MODES["complete"]
                    event(t, "complete")
                    if stop_when_done:
                        done_k = k
                        break
            elif mode == MODES["abort"]:
                psi_ref, z_ref, rpm_ref = abort_psi, 0.0, cruise
            else:  # surfaced or stopped
                psi_ref, z_ref, rpm_ref = e6[5], e6[2], 0.0
            sp_override = False
            for o in overrides:
                if not o.abort and o.active(t) and not o.t < abort_t <= t:
                    sp = o.setpoints()
                    if sp:
                        sp_override = True
                        psi_ref = sp.get("heading", psi_ref)
                        z_ref = sp.get("depth", z_ref)
                        rpm_ref = sp.get("rpm", rpm_ref)
            # --- (4) autopilots -----------------------------------------------------------
            if mode in (MODES["follow"], MODES["complete"], MODES["abort"]) or sp_override:
                use_u = u_plan if (mode == MODES["follow"] and not sp_override) else None
                n_c, dr_c, ds_c = ap.step(e6, n6, psi_ref, z_ref, h,
                                          rpm_ref=None if use_u is not None else rpm_ref,
                                          u_ref=use_u)
            else:
                n_c, dr_c, ds_c = 0.0, 0.0, 0.0
            intended = [n_c, dr_c, ds_c]
            active = set()
            for o in overrides:
                if not o.abort and o.active(t) and not o.t < abort_t <= t:
                    for name, v in o.channels().items():
                        intended[ACTUATORS.index(name)] = v
                        active.add(name)
            if active != override_on:
                for name in sorted(active - override_on):
                    event(t, "override_on", name)
                for name in sorted(override_on - active):
                    event(t, "override_off", name)
                override_on = active
            if active or sp_override:
                flags |= FAULT_BITS["override"]
            else:
                flags &= ~FAULT_BITS["override"]
            cmd = np.array([intended[i] if stuck[i] is None else stuck[i] for i in range(3)])
        # --- record row k (state before the command of row k, api.md) -----------------------
        t_log[k] = t
        cmd_log[k] = cmd
        ua_log[k] = ua
        nu_log[k] = nu_k
        eta_log[k] = eta_k
        ext[k] = (psi_ref, z_ref, rpm_ref, path.cross_track(eta_k[0], eta_k[1]), follower.y_e,
                  follower.s, follower.pi_p,
                  follower.y_int, *ap.states(), mode, flags,
                  getattr(path, "active", 0))
        state = sim.step(state, cmd)

    n = done_k
    meta = {
        "vehicle": veh.name,
        "mission": {"name": mission.name, **mission.params},
        "guidance": gd,
        "heading_law": ap.heading.law,
        "anti_windup": anti_windup,
        "control_dt": h,
        "gains_source": g.source,
        "events": events,
        "overrides": [o.__dict__ for o in overrides],
        "faults": [{"type": type(f).__name__, **f.__dict__} for f in faults],
        "depth_limit_m": z_lim,
    }
    if isinstance(path, WaypointPath):
        meta["waypoints"] = path.points.tolist()
        meta["waypoints_radius"] = path.radii.tolist()
        meta["waypoints_reached_t"] = path.reached_t.tolist()
        meta["waypoints_reached_dist"] = path.reached_dist.tolist()
    extra = {name: ext[:n, j].copy() for j, name in enumerate(EXTRA_COLUMNS)}
    kw = {}
    if noisy:
        kw["u_meas"] = ua_log[:n] + w_in[:n]
        kw["nu_meas"] = nu_log[:n] + w_out[:n]
    return _make_log(sim, t_log[:n], cmd_log[:n], ua_log[:n], nu_log[:n], eta_log[:n], meta,
                     extra, **kw)


def _dead_reckon(nav: list, lost: set, h: float) -> None:
    """Propagate lost pose channels by their kinematics from the other signals.

    x' = u cos psi - v sin psi, y' = u sin psi + v cos psi (level flight), z' = -u sin theta
    + w cos theta, phi' = p, theta' = q, psi' = r (small-angle Euler rates, Fossen 2021
    eq. 2.29); lost velocity channels hold their last good value.
    """
    x, y, z, phi, th, psi, u, v, w, p, q, r = nav
    rates = (u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi),
             -u * math.sin(th) + w * math.cos(th), p, q, r)
    for j in lost:
        if j < 6:
            nav[j] += h * rates[j]


def _make_log(sim, t, commands, u_applied, nu, eta, meta, extra, u_meas=None, nu_meas=None):
    from auvsid.sim import Log

    return Log.from_arrays(t=t, commands=commands, u_applied=u_applied, nu=nu, eta=eta,
                           u_meas=u_meas, nu_meas=nu_meas, meta=meta, extra=extra)


def mission_metrics(log, t_min: float = 0.0) -> dict:
    """Tracking errors of a mission log after ``t_min`` (s).

    Returns ``cross_track_rms``, ``cross_track_max`` (m, from the ``cross_track`` column),
    ``depth_rms``, ``depth_max`` (m, ``z - z_ref`` of the planned depth) and ``n_samples``.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> lg = NS(t=np.arange(4.0), eta=np.zeros((4, 6)),
    ...         extra={"cross_track": np.array([9.0, 1.0, -1.0, 1.0]), "z_ref": np.zeros(4)})
    >>> mission_metrics(lg, t_min=1.0)["cross_track_rms"]
    1.0
    """
    t = np.asarray(log.t)
    m = t > t_min
    if not np.any(m):
        raise InputError(f"no samples after t_min={t_min:g} s (the log ends at {t[-1]:g} s)")
    ex = log.extra
    ye = np.asarray(ex["cross_track"])[m]
    ez = np.asarray(log.eta)[m, 2] - np.asarray(ex["z_ref"])[m]
    return {
        "cross_track_rms": float(np.sqrt(np.mean(ye ** 2))),
        "cross_track_max": float(np.max(np.abs(ye))),
        "depth_rms": float(np.sqrt(np.mean(ez ** 2))),
        "depth_max": float(np.max(np.abs(ez))),
        "n_samples": int(m.sum()),
    }

