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

import numpy as np

from auvsid._validation import InputError, check_positive
from auvsid.control.autopilot import STATE_NAMES, Autopilot
from auvsid.control.gains import load_gains
from auvsid.guidance.los import PathFollower
from auvsid.guidance.paths import WaypointPath
from auvsid.missions.events import ACTUATORS, ActuatorStuck, SensorLoss, check_events
from auvsid.missions.plan import Mission, ensure_plan
from auvsid.missions.supervisor import (
    FAULT_BITS,
    MODES,
    MissionControl,
    Navigator,
    StuckDetector,
)

__all__ = ["run_mission", "EXTRA_COLUMNS", "MODES", "FAULT_BITS", "mission_metrics",
           "settled_after"]

#: Extra log columns written by :func:`run_mission`, in order.
EXTRA_COLUMNS = ("psi_ref", "z_ref", "rpm_ref", "cross_track", "cross_track_nav", "along_track",
                 "path_angle", "guidance_int", *STATE_NAMES, "mode", "fault_flags", "waypoint",
                 "n_intended", "delta_r_intended", "delta_s_intended")

def _vehicle_of(sim):
    for name in ("vehicle", "veh"):
        v = getattr(sim, name, None)
        if v is not None:
            return v
    raise InputError("sim must be an auvsid.sim.Simulator (it has no vehicle)")


def _noise_std(noise, signal: str, width: int) -> np.ndarray | None:
    """Per-channel std of a measurement-noise signal given by std (None if absent or zero)."""
    if noise is None or not noise.has(signal):
        return None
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
                seed=None, monitor_actuators: bool = True):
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
        Process noise (the simulator's force disturbance, as ``process_std``), input noise
        added to the applied actuator values (``u_meas``) and output noise added to ``nu``
        (``nu_meas``), which the autopilots then read. Input and output noise may be SNRs
        (dB): they are then scaled on a first run of the same mission without measurement
        noise (the SNR is relative to the clean signal of the whole run, ``sim/noise.py``),
        and ``meta["noise_std"]`` records the standard deviations used. The pose ``eta`` is
        read noise-free (the seed's platform navigates on its motion-control computer).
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
    monitor_actuators : bool
        Compare each actuator's position with its command and abort on a stuck one (default).
        ``False`` models a vehicle without actuator position feedback, where a stuck fin
        must be found from the motion (``auvsid.missions.diagnosis``); the log's
        ``*_intended`` columns keep what the autopilots asked for.

    Returns
    -------
    Log
        The simulator's log (``t``, ``commands``, ``u_applied``, ``nu``, ``eta``, and
        ``u_meas``/``nu_meas`` with noise) with the extra columns :data:`EXTRA_COLUMNS`
        and ``meta`` keys ``mission``, ``guidance``, ``control_dt``, ``events``,
        ``waypoints_reached_t``/``waypoints_reached_dist`` (waypoint missions).

    Examples
    --------
    >>> from auvsid.sim import Simulator, load_vehicle
    >>> from auvsid.missions import waypoints
    >>> sim = Simulator(load_vehicle("remus100-fossen"), dt=0.02)
    >>> log = run_mission(sim, waypoints([[100, 0, 2]], acceptance_radius=5), 80.0,
    ...                   stop_when_done=True)
    >>> log.meta["waypoints_reached_dist"][0] <= 5, log.meta["events"][-1]["event"]
    (True, 'complete')

    The seed's circle: ``run_mission(sim, circle(), 700.0)`` then
    ``mission_metrics(log, t_min=500.0)`` (tests/test_missions_circle.py).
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

    # noise and its streams
    if noise is not None and not hasattr(noise, "process_snr_db"):
        raise InputError(f"noise must be an auvsid.sim.NoiseSpec, got {type(noise).__name__}")
    if noise is not None and noise.process_snr_db is not None:
        raise InputError("closed-loop runs need process noise as process_std: its SNR is "
                         "relative to the actuator forces of the whole run")
    if noise is not None and (noise.input_snr_db is not None or noise.output_snr_db is not None):
        # an SNR is relative to the clean signal of the whole run (sim/noise.py): fly the
        # same mission once without measurement noise and scale the noise on that run
        from auvsid.sim.noise import NoiseSpec

        pilot = run_mission(sim, mission, duration,
                            noise=NoiseSpec(process_std=noise.process_std)
                            if noise.has("process") else None,
                            overrides=overrides, faults=faults, eta0=eta0, nu0=nu0,
                            control_dt=control_dt, gains=gains, heading_law=heading_law,
                            anti_windup=anti_windup, depth_limit=depth_limit,
                            stop_when_done=stop_when_done, seed=seed,
                            monitor_actuators=monitor_actuators)
        noise = NoiseSpec(process_std=noise.process_std,
                          input_std=noise.std("input", pilot.u_applied)
                          if noise.has("input") else None,
                          output_std=noise.std("output", pilot.nu)
                          if noise.has("output") else None)
    std_in = _noise_std(noise, "input", 3)
    std_out = _noise_std(noise, "output", 6)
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

    if noise is not None and noise.has("process"):  # process noise d(k) is the simulator's
        state = sim.initial_state(eta0=eta0, nu0=nu0, noise=noise)
    else:
        state = sim.initial_state(eta0=eta0, nu0=nu0)
    ap.reset(psi=float(state.eta[5]), z=float(state.eta[2]))
    mc = MissionControl(overrides)
    navigator = Navigator([f for f in faults if isinstance(f, SensorLoss)])
    detector = StuckDetector((n_max, *dmax), sim.applied(state))
    stuck_faults = [(ACTUATORS.index(f.channel), f) for f in faults
                    if isinstance(f, ActuatorStuck)]
    stuck = [None, None, None]                  # value each actuator is stuck at
    psi_ref = z_ref = 0.0
    rpm_ref = cruise
    cmd = np.zeros(3)
    intended = [0.0, 0.0, 0.0]
    done_k = n_steps

    for k in range(n_steps):
        t = k * dt
        eta_k = state.eta
        nu_k = state.nu
        ua = sim.applied(state)
        for i, f in stuck_faults:               # injected: stuck from the fault's onset on
            if stuck[i] is None and t >= f.t:
                stuck[i] = float(ua[i]) if f.value is None else f.value
        if k % every == 0:
            # (1) measurements, lost channels dead-reckoned
            new_lost, restored = navigator.read(t, eta_k, nu_k, w_out[k] if noisy else None, h)
            nav = navigator.nav
            e6, n6 = nav[:6], nav[6:]
            # (2) supervisor: sensors, operator abort, depth limit, stuck actuators
            mc.supervise(t, nav, z_lim, new_lost, restored,
                         detector.update(intended, ua, h) if monitor_actuators else ())
            # (3) guidance, or the abort / surfaced / stopped set points
            if mc.flying:
                psi_ref, z_ref = follower.step(e6[0], e6[1], h, t)
                rpm_ref = cruise
                if path.done and mc.mode == MODES["follow"]:
                    mc.mode = MODES["complete"]
                    mc.event(t, "complete")
                    if stop_when_done:
                        done_k = k
                        break
            elif mc.mode == MODES["abort"]:
                psi_ref, z_ref, rpm_ref = mc.abort_psi, 0.0, cruise
            else:  # surfaced or stopped
                psi_ref, z_ref, rpm_ref = e6[5], e6[2], 0.0
            psi_ref, z_ref, rpm_ref, sp_over = mc.setpoints(t, psi_ref, z_ref, rpm_ref)
            # (4) autopilots, then the operator's command overrides, then the faults
            if mc.flying or mc.mode == MODES["abort"] or sp_over:
                use_u = u_plan if (mc.mode == MODES["follow"] and not sp_over) else None
                intended = list(ap.step(e6, n6, psi_ref, z_ref, h,
                                        rpm_ref=None if use_u is not None else rpm_ref,
                                        u_ref=use_u))
            else:
                intended = [0.0, 0.0, 0.0]
            intended = mc.commands(t, intended, sp_over)
            cmd = np.array([intended[i] if stuck[i] is None else stuck[i] for i in range(3)])
        # record row k: the state before the command of row k (api.md)
        t_log[k] = t
        cmd_log[k] = cmd
        ua_log[k] = ua
        nu_log[k] = nu_k
        eta_log[k] = eta_k
        ext[k] = (psi_ref, z_ref, rpm_ref, path.cross_track(eta_k[0], eta_k[1]), follower.y_e,
                  follower.s, follower.pi_p, follower.y_int, *ap.states(), mc.mode, mc.flags,
                  getattr(path, "active", 0), *intended)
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
        "events": mc.events,
        "overrides": [o.__dict__ for o in overrides],
        "faults": [{"type": type(f).__name__, **f.__dict__} for f in faults],
        "depth_limit_m": z_lim,
    }
    if noisy:
        meta["noise_std"] = {"input": None if std_in is None else std_in.tolist(),
                             "output": None if std_out is None else std_out.tolist()}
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


def _make_log(sim, t, commands, u_applied, nu, eta, meta, extra, u_meas=None, nu_meas=None):
    from auvsid.sim import Log

    return Log.from_arrays(t=t, commands=commands, u_applied=u_applied, nu=nu, eta=eta,
                           u_meas=u_meas, nu_meas=nu_meas, meta=meta, extra=extra)


def settled_after(duration: float) -> float:
    """Start (s) of the settled part of a mission of ``duration`` s: t > 500 s as issue 3
    defines it for the circle, or the last 30 % of a run shorter than 600 s.

    >>> settled_after(700.0), settled_after(450.0)
    (500.0, 315.0)
    """
    return 500.0 if duration >= 600.0 else 0.7 * float(duration)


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

