"""Simulated REMUS 100 records for the AUV-aware lifted model (tests, benchmarks, examples).

This generator runs the simulator and an autopilot kernel, so it lives above
:mod:`auvsid.sim` and :mod:`auvsid.control` (in ``auvsid.experiments``), never in
:mod:`auvsid.auv`, which identifies models from data and imports no simulator.

Open-loop random-phase multisines on rpm (1100 ± 250), rudder and stern plane, with a weak
pitch/depth hold added to the stern-plane command (so the vehicle pitches far without
leaving its depth band), simulated with :class:`auvsid.sim.Simulator` (``remus100-fossen``,
dt = 0.02 s) from rest and decimated to 10 Hz.  Errors-in-variables noise is white Gaussian
on the logged commands and outputs at a given SNR (dB, per channel, relative to the clean
signal's std).
"""

from __future__ import annotations

import numpy as np

from auvsid._validation import InputError, check_positive
from auvsid.control.kernels import weak_pitch_depth_hold
from auvsid.sim.noise import NoiseSpec
from auvsid.sim.record import simulated_record

__all__ = ["add_eiv_noise", "autopilot_flight", "autopilot_references", "remus_record"]

_DEG = np.pi / 180.0


def remus_record(seed=0, duration=1500.0, snr_db=None, vehicle="remus100-fossen", dt_sim=0.02,
                 decimate=5, rudder_deg=10.0, stern_deg=25.0, k_theta=0.3, k_depth=0.02,
                 depth=10.0, rudder_band=(0.005, 0.05), stern_band=(0.005, 0.15),
                 change_at=None, vehicle_after=None):
    """Simulate one REMUS record (open-loop multisines, weak pitch/depth hold).

    Parameters
    ----------
    seed : int
        Seeds the multisine phases and the measurement noise (``numpy.random.default_rng``).
    duration : float
        Record length (s).
    snr_db : float, optional
        Errors-in-variables SNR (dB) on every command and output channel; None: clean.
    vehicle : str
        Vehicle name or TOML path for :func:`auvsid.sim.load_vehicle`.
    dt_sim, decimate : float, int
        Simulation step and decimation (10 Hz by default).
    rudder_deg, stern_deg : float
        Peak multisine amplitudes (degrees) of the rudder and stern-plane commands.
    k_theta, k_depth, depth : float
        Weak hold on the stern plane: δs = ms(t) + k_θ (θ − θ_ref),
        θ_ref = clip(k_z (z − depth), ±0.5 rad) (+δs pitches nose down).
    rudder_band, stern_band : (float, float)
        Multisine bands (Hz).
    change_at : float, optional
        Time (s) at which the vehicle is replaced by ``vehicle_after`` (a parameter step,
        e.g. a fin's efficiency halved); the state carries over.
    vehicle_after : str or Vehicle, optional

    Returns
    -------
    IOData
        ``u`` measured commands, ``y`` measured velocities; ``extra`` the noise-free
        ``u_clean``, ``y_clean`` and the pose ``eta`` (:func:`auvsid.sim.record.simulated_record`).

    Examples
    --------
    >>> rec = remus_record(seed=0, duration=60.0)
    >>> rec.u.shape, rec.y.shape, rec.dt
    ((600, 3), (600, 6), 0.1)
    """
    from auvsid.signals import multisine
    from auvsid.sim import Simulator, load_vehicle

    duration = check_positive("duration", duration)
    if isinstance(decimate, bool) or not isinstance(decimate, (int, np.integer)) or decimate < 1:
        raise InputError(f"decimate must be a positive integer, got {decimate!r}")
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    sim = Simulator(veh, dt=dt_sim, seed=seed)
    n = int(round(duration / dt_sim))
    rng = np.random.default_rng(seed)
    rpm = multisine(n, dt_sim, 250.0, band=(0.002, 0.05), rng=rng, offset=1100.0)
    dr = multisine(n, dt_sim, rudder_deg * _DEG, band=rudder_band, rng=rng)
    ds = multisine(n, dt_sim, stern_deg * _DEG, band=stern_band, rng=rng)
    sim2, k_change = None, n
    if change_at is not None:
        if vehicle_after is None:
            raise InputError("change_at needs vehicle_after")
        after = load_vehicle(vehicle_after) if isinstance(vehicle_after, str) else vehicle_after
        sim2 = Simulator(after, dt=dt_sim, seed=seed)
        k_change = int(round(check_positive("change_at", change_at) / dt_sim))
    cmds, nu, eta = _run_hold(sim, rpm, dr, ds, k_theta, k_depth, depth, sim2, k_change)
    u, y, e = cmds[::decimate], nu[::decimate], eta[::decimate]
    meta = {"seed": int(seed), "duration": duration, "snr_db": snr_db, "vehicle": veh.name,
            "dt_sim": dt_sim, "decimate": int(decimate), "rudder_deg": rudder_deg,
            "stern_deg": stern_deg, "k_theta": k_theta, "k_depth": k_depth,
            "change_at": change_at}
    rec = simulated_record(np.arange(u.shape[0]) * dt_sim * decimate, u, y, u, y, e,
                           dt_sim * decimate, meta)
    return rec if snr_db is None else add_eiv_noise(rec, snr_db, seed)


def add_eiv_noise(rec, snr_db, seed=0):
    """The record with white Gaussian errors-in-variables noise on commands and outputs.

    Per channel std = std(clean) 10^(−SNR/20), by :meth:`auvsid.sim.NoiseSpec.std` (the
    simulator's SNR rule); the noise comes from ``numpy.random.default_rng([seed, 20])``,
    first the commands', then the outputs'.

    >>> import numpy as np
    >>> rec = simulated_record(np.arange(4) * 0.1, *(np.ones((4, k)) * np.arange(4)[:, None]
    ...                                               for k in (3, 6, 3, 6, 6)), 0.1, {})
    >>> add_eiv_noise(rec, 20.0).meta["snr_db"]
    20.0
    """
    snr = float(snr_db)
    nrng = np.random.default_rng([int(seed), 20])
    spec = NoiseSpec(input_snr_db=snr, output_snr_db=snr)
    u, y = rec.u_clean, rec.y_clean
    um = u + spec.sample(nrng, u.shape[0], "input", u)
    ym = y + spec.sample(nrng, y.shape[0], "output", y)
    return simulated_record(rec.t, um, ym, u, y, rec.eta, rec.dt, {**rec.meta, "snr_db": snr})


def _run_hold(sim, rpm, dr, ds, k_theta, k_depth, depth, sim2=None, k_change=None):
    n = rpm.shape[0]
    cmds, nu, eta = np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 6))
    s = sim.initial_state()
    for k in range(n):
        e = s.eta
        nu[k], eta[k] = s.nu, e
        c = np.array([rpm[k], dr[k],
                      ds[k] + weak_pitch_depth_hold(e[4], e[2], k_theta, k_depth, depth)])
        cmds[k] = c
        s = (sim2 if sim2 is not None and k >= k_change else sim).step(s, c)
    return cmds, nu, eta


def autopilot_references(vehicle, duration: float, rng, *, h: float = 0.02) -> dict:
    """Sea-trial-like set points (each array (n,), n = duration / h): rpm levels 93-100 % of
    the vehicle's cruise rpm held 20-60 s, heading steps within ±45° held 30-80 s, depth
    steps of 9-11 m held 40-90 s; drawn from ``rng`` in that order."""
    import math

    from auvsid.control.gains import load_gains

    duration = check_positive("duration", duration)
    h = check_positive("h", h)
    cruise = load_gains(vehicle.name).speed.rpm
    n = int(round(duration / h))

    def levels(lo, hi, t_min, t_max):
        out, k = np.empty(n), 0
        while k < n:
            m = int(rng.uniform(t_min, t_max) / h)
            out[k:k + m] = rng.uniform(lo, hi)
            k += m
        return out

    rpm = levels(0.93 * cruise, min(cruise, vehicle.limits.n_max_rpm), 20, 60)
    psi = levels(-math.radians(45), math.radians(45), 30, 80)
    z = levels(9.0, 11.0, 40, 90)
    return {"rpm": rpm, "psi": psi, "z": z, "h": float(h)}


def autopilot_flight(vehicle, refs: dict, *, seed=None, noise=None, dither_deg: float = 3.0,
                     decimate: int = 5, eta0=(0.0, 0.0, 10.0, 0.0, 0.0, 0.0),
                     autopilot_vehicle=None) -> dict:
    """Fly ``vehicle`` under the speed, heading and depth autopilots on the set points
    ``refs`` (:func:`autopilot_references`), with a two-sine dither of ``dither_deg`` on both
    fins, the autopilots at the log rate (every ``decimate`` steps), commands held between.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle that flies.
    refs : dict
        ``rpm``, ``psi``, ``z`` (n,) and the step ``h``.
    seed : int, optional
        The simulator's process-noise seed.
    noise : NoiseSpec, optional
        Process noise (None: none).
    autopilot_vehicle : Vehicle, optional
        Whose gains and limits the autopilot has (default ``vehicle``): a calibrated model
        re-flies a mission with the controller the log was flown with.

    Returns
    -------
    dict
        ``commands`` (n, 3), ``nu`` (n, 6), ``eta`` (n, 6) at every step (row k: the state
        before command k), ``h``, ``eta0``, ``surfaced`` (whether the vehicle broke the
        surface).
    """
    import math
    import warnings

    from auvsid.control.autopilot import Autopilot
    from auvsid.signals import sum_of_sines
    from auvsid.sim import Simulator, SurfaceWarning

    missing = [k for k in ("rpm", "psi", "z", "h") if k not in refs]
    if missing:
        raise InputError(f"refs lacks {', '.join(missing)} (autopilot_references gives rpm, "
                         "psi, z and h)")
    h = check_positive("refs['h']", refs["h"])
    n = np.shape(refs["rpm"])[0]
    for k in ("psi", "z"):
        if np.shape(refs[k]) != (n,):
            raise InputError(f"refs['{k}'] has shape {np.shape(refs[k])}, refs['rpm'] ({n},)")
    ap_v = vehicle if autopilot_vehicle is None else autopilot_vehicle
    t = np.arange(n) * h
    a = math.radians(dither_deg)
    dith = np.column_stack([sum_of_sines(t, [a, 0.6 * a], [13.0, 5.3]),
                            sum_of_sines(t, [a, 0.6 * a], [11.0, 4.7])])
    sim = Simulator(vehicle, dt=h, seed=seed)
    ap = Autopilot.for_vehicle(ap_v)
    surfaced = False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SurfaceWarning)
        s = sim.initial_state(eta0=list(eta0), noise=noise)
        ap.reset(float(eta0[5]), float(eta0[2]))
        dr_max, ds_max = ap_v.limits.delta_r_max_rad, ap_v.limits.delta_s_max_rad
        cmds, nus, etas, c = np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 6)), np.zeros(3)
        for k in range(n):
            nus[k], etas[k] = s.nu, s.eta
            if k % decimate == 0:
                n_c, dr, ds = ap.step(s.eta, s.nu, refs["psi"][k], refs["z"][k], h * decimate,
                                      rpm_ref=refs["rpm"][k])
                c = np.array([n_c, min(max(dr + dith[k, 0], -dr_max), dr_max),
                              min(max(ds + dith[k, 1], -ds_max), ds_max)])
            cmds[k] = c
            s = sim.step(s, c)
        surfaced = any(issubclass(w.category, SurfaceWarning) for w in caught)
    return {"commands": cmds, "nu": nus, "eta": etas, "h": h, "eta0": np.asarray(eta0),
            "surfaced": surfaced}
