"""Identification records of every shipped vehicle: excitation around an operating point.

:func:`vehicle_record` simulates one open-loop identification experiment of any shipped
vehicle and returns it as an :class:`auvsid.io.IOData` (the commands as inputs, the body
velocities as outputs; :func:`vehicle_log` gives the same run as a simulation
:class:`~auvsid.sim.Log`). Each design excites the velocities the vehicle's actuators drive
(:data:`EXCITED`) with random-phase multisines (:func:`auvsid.signals.multisine`) around an
operating point, and keeps the vehicle physical:

- **REMUS 100** (``remus100-fossen``, ``remus100-prestero``): the records of
  :func:`auvsid.experiments.records.remus_record` (rpm 1100 +- 250, rudder +- 10 deg, stern
  plane +- 25 deg with a weak pitch/depth hold about 10 m), bit for bit, from rest at the
  surface; the stern-plane command exceeds the 15 deg limit at its peaks on purpose and the
  actuator saturates it. That design does not hold Prestero's vehicle (positively buoyant,
  299 N against 306 N, and slow at 1100 rpm): its record rises above the surface and is
  flagged as the simulator flags such a run (:class:`auvsid.sim.SurfaceWarning`,
  ``meta["surfaced"]``).
- **Four-fin torpedo** (``torpedo-fossen``): rpm 1100 +- 250 and independent multisine roll,
  pitch and yaw demands ``v = [delta_p, delta_s, delta_r]`` (+- 8, 8, 10 deg; roll up to
  0.5 Hz, pitch and yaw up to 0.15 Hz) mixed onto the
  four fins by :class:`auvsid.control.fin_mixing.FinMixer` (with its saturation-aware
  allocation), plus the weak pitch/depth hold of REMUS 100 (about 30 m) on the pitch demand.
  Heading is free (the yaw demand is zero-mean).
- **BlueROV2 Heavy** (``bluerov2-heavy``): multisine surge, sway, heave and yaw force demands
  (:data:`ROV_DEMAND`: 8 N, 8 N, 8 N, 1.8 N m) allocated onto the eight thrusters
  (:func:`auvsid.control.rov.excitation_commands`, with the
  hover force W - B), from 20 m depth; nothing holds the pose (the demands are zero-mean).
- **KVLCC2** (``kvlcc2-mmg``, 3-DOF MMG model, :class:`auvsid.sim.ship.ShipSimulator`):
  rudder +- 2/3 of 35 deg and the propeller rate at its self-propulsion value for the approach
  speed 1.18 m/s +- 15 %, started in straight running at that speed.

Errors-in-variables noise (``noise="eiv20db"``, or any SNR in dB) is white Gaussian on the
recorded commands and on the six body velocities (the ship's w, p, q are identically zero and
stay noise-free) at the given SNR per channel, std = std(clean) 10^(-SNR/20)
(:meth:`auvsid.sim.NoiseSpec.std`), drawn from ``numpy.random.default_rng([seed, 20])``, the
commands' first: the rule of :func:`auvsid.experiments.records.add_eiv_noise`.

>>> rec = vehicle_record("torpedo-fossen", duration=60.0, seed=1)
>>> rec.u_names[:2], rec.y_names, rec.dt
(['cmd_n', 'cmd_delta_top'], ['u', 'v', 'w', 'p', 'q', 'r'], 0.1)
"""

from __future__ import annotations

import math

import numpy as np

from auvsid._validation import InputError, check_positive
from auvsid.io.iodata import IOData
from auvsid.sim.noise import NoiseSpec
from auvsid.sim.record import simulated_record

__all__ = ["DEPTH_BAND_M", "EXCITED", "ROV_DEMAND", "SHIPPED", "kind_of", "load_any", "ship_rps",
           "vehicle_log", "vehicle_record"]

#: the shipped vehicles this module designs records for
SHIPPED = ("remus100-fossen", "remus100-prestero", "torpedo-fossen", "bluerov2-heavy",
           "kvlcc2-mmg")
#: the body velocities each kind of vehicle's actuators excite (the identification targets)
EXCITED = {"remus": ("u", "q", "r"), "torpedo": ("u", "p", "q", "r"),
           "rov": ("u", "v", "w", "r"), "ship": ("u", "v", "r")}
#: depth band (m, positive down) a submerged vehicle's record stays in (tests check it)
DEPTH_BAND_M = {"remus": (1.0, 100.0), "torpedo": (1.0, 100.0), "rov": (1.0, 100.0)}
_VEL = ("u", "v", "w", "p", "q", "r")
_VEL_UNITS = dict(zip(_VEL, ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"), strict=True))
_DEG = math.pi / 180.0
#: torpedo design: peak roll, pitch, yaw demands (rad) and the weak hold of REMUS 100's
#: records (docs/theory/auv-model.md) about this depth
TORPEDO_DEMAND_RAD = (8 * _DEG, 8 * _DEG, 10 * _DEG)
#: their bands (Hz): roll up to 0.5 Hz, since the roll stiffness W z_g makes a slower roll
#: demand a quasi-static heel with little roll rate
TORPEDO_BANDS_HZ = ((0.005, 0.5), (0.005, 0.15), (0.005, 0.15))
TORPEDO_DEPTH_M = 30.0
ROV_DEPTH_M = 20.0
#: ROV design: peak surge, sway, heave force (N) and yaw moment (N m) demands.  The yaw
#: moment is a small differential of the four horizontal thrusters, so at the library's
#: default 0.6 N m (against 8 N) each command's 20 dB noise, scaled on the whole command,
#: is 25 % of the yaw moment's signal (12 dB) against 7-8 % for the forces; at 1.8 N m it is
#: 11 % (docs/vehicle-records.md)
ROV_DEMAND = (8.0, 8.0, 8.0, 1.8)
SHIP_SPEED_M_S = 1.18


def load_any(vehicle):
    """A shipped name or a vehicle file path, loaded: a 6-DOF vehicle
    (:func:`auvsid.sim.load_vehicle`) or an MMG ship (:func:`auvsid.sim.mmg.load_mmg`); a
    loaded object is returned as it is (the loading of
    :func:`auvsid.missions.vehicles.load_any_vehicle`, with the ship itself rather than the
    platform's wrapper of it).

    >>> type(load_any("kvlcc2-mmg")).__name__, load_any("torpedo-fossen").n_act
    ('MMGShip', 5)
    """
    from auvsid.missions.vehicles import ShipVehicle, load_any_vehicle

    veh = load_any_vehicle(vehicle)
    return veh.ship if isinstance(veh, ShipVehicle) else veh


def ship_rps(ship, speed: float = SHIP_SPEED_M_S) -> float:
    """The ship's self-propulsion propeller rate (rps) at ``speed`` (m/s)."""
    from auvsid.sim.mmg import self_propulsion_rps

    return float(self_propulsion_rps(ship, speed))


def _load(vehicle):
    """(kind, loaded vehicle or ship, name) of a name, a path or a loaded object."""
    obj = load_any(vehicle)
    return kind_of(obj), obj, str(getattr(obj, "name", vehicle))


def kind_of(vehicle) -> str:
    """``"remus"``, ``"torpedo"``, ``"rov"`` or ``"ship"``: which design a vehicle gets.

    An MMG ship is a ``ship``; a vehicle whose commands are ``n, delta_r, delta_s`` is
    ``remus``; one propeller and fins, a ``torpedo``; thrusters only, a ``rov``.
    """
    vehicle = load_any(vehicle)
    acts = getattr(vehicle, "actuators", None)
    if acts is None:
        if hasattr(vehicle, "delta_max"):
            return "ship"
        raise InputError(f"vehicle_record: {type(vehicle).__name__} is not a vehicle")
    kinds = [a.kind for a in acts]
    if tuple(a.name for a in acts) == ("n", "delta_r", "delta_s"):
        return "remus"
    if kinds.count("propeller") == 1 and kinds.count("fin") >= 3 and len(kinds) == 1 + \
            kinds.count("fin"):
        return "torpedo"
    if kinds and all(k == "thruster" for k in kinds):
        return "rov"
    raise InputError(f"vehicle {getattr(vehicle, 'name', '?')!r}: no identification design for "
                     f"actuators {', '.join(kinds)} (one propeller and fins, thrusters only, "
                     "REMUS 100's n/delta_r/delta_s or an MMG ship)")


def _snr(noise) -> float | None:
    if noise is None:
        return None
    if isinstance(noise, str):
        text = noise.strip().lower().replace(" ", "")
        if text in ("none", "off", ""):
            return None
        if text.startswith("eiv") and text.endswith("db"):
            text = text[3:]
        if text.endswith("db"):
            try:
                v = float(text[:-2])
            except ValueError:
                v = math.nan
            if math.isfinite(v):
                return v
        raise InputError(f"noise must be None, 'eiv20db' or an SNR like 'eiv30db', got {noise!r}")
    if isinstance(noise, bool) or not isinstance(noise, int | float) or not math.isfinite(noise):
        raise InputError(f"noise must be None, 'eiv20db' or an SNR in dB, got {noise!r}")
    return float(noise)


def _decimation(dt: float, dt_sim: float) -> int:
    k = dt / dt_sim
    if abs(k - round(k)) > 1e-9 or round(k) < 1:
        raise InputError(f"dt {dt} s must be a whole multiple of the simulation step "
                         f"{dt_sim} s")
    return int(round(k))


# ----------------------------------------------------------------------------- designs
def _step_loop(sim, n, command, eta0=None):
    """Closed-loop stepping: ``command(k, eta, nu)`` -> command (n_act,) of step k.

    Returns commands, applied values, nu and eta (row k: state before command k)."""
    na = sim.n_act
    cmds, ua = np.empty((n, na)), np.empty((n, na))
    nu, eta = np.empty((n, 6)), np.empty((n, 6))
    s = sim.initial_state(eta0=eta0)
    for k in range(n):
        nu[k], eta[k] = s.nu, s.eta
        ua[k] = sim.applied(s)
        c = command(k, s.eta, s.nu)
        cmds[k] = c
        s = sim.step(s, c)
    return cmds, ua, nu, eta


def _remus(veh, n, dt_sim, seed):
    from auvsid.control.kernels import weak_pitch_depth_hold
    from auvsid.signals import multisine
    from auvsid.sim import Simulator

    # remus_record's design, in its order of draws (auvsid.experiments.records)
    rng = np.random.default_rng(seed)
    rpm = multisine(n, dt_sim, 250.0, band=(0.002, 0.05), rng=rng, offset=1100.0)
    dr = multisine(n, dt_sim, 10.0 * _DEG, band=(0.005, 0.05), rng=rng)
    ds = multisine(n, dt_sim, 25.0 * _DEG, band=(0.005, 0.15), rng=rng)
    sim = Simulator(veh, dt=dt_sim, seed=seed)

    def command(k, e, _nu):
        return np.array([rpm[k], dr[k], ds[k] + weak_pitch_depth_hold(e[4], e[2], 0.3, 0.02,
                                                                      10.0)])

    design = {"rpm": [1100.0, 250.0], "rudder_deg": 10.0, "stern_deg": 25.0,
              "hold": {"k_theta": 0.3, "k_depth": 0.02, "depth": 10.0}}
    return _step_loop(sim, n, command), design, sim


def _torpedo(veh, n, dt_sim, seed):
    from auvsid.control.fin_mixing import FinMixer
    from auvsid.control.kernels import weak_pitch_depth_hold
    from auvsid.signals import multisine
    from auvsid.sim import Simulator

    mixer = FinMixer.from_vehicle(veh)
    names = veh.command_names
    prop = [i for i, a in enumerate(veh.actuators) if a.kind == "propeller"][0]
    fins = np.array([names.index(f) for f in mixer.names])
    n_lim = float(veh.actuators[prop].upper)
    rng = np.random.default_rng(seed)
    rpm = multisine(n, dt_sim, 250.0 / 1525.0 * n_lim, band=(0.002, 0.05), rng=rng,
                    offset=1100.0 / 1525.0 * n_lim)
    v = np.column_stack([multisine(n, dt_sim, a, band=b, rng=rng)
                         for a, b in zip(TORPEDO_DEMAND_RAD, TORPEDO_BANDS_HZ, strict=True)])
    sim = Simulator(veh, dt=dt_sim, seed=seed)
    scaled = np.zeros(n, dtype=bool)

    def command(k, e, _nu):
        vk = v[k].copy()
        vk[1] += weak_pitch_depth_hold(e[4], e[2], 0.3, 0.02, TORPEDO_DEPTH_M)
        delta, scale = mixer.allocate(vk)
        scaled[k] = bool(np.any(scale < 1.0))
        c = np.zeros(len(names))
        c[prop] = rpm[k]
        c[fins] = delta
        return c

    out = _step_loop(sim, n, command, [0.0, 0.0, TORPEDO_DEPTH_M, 0.0, 0.0, 0.0])
    design = {"rpm": [1100.0 / 1525.0 * n_lim, 250.0 / 1525.0 * n_lim],
              "demand_deg": dict(zip(("roll", "pitch", "yaw"),
                                     np.degrees(TORPEDO_DEMAND_RAD).round(9).tolist(),
                                     strict=True)),
              "demand_band_hz": [list(b) for b in TORPEDO_BANDS_HZ],
              "mixer": "FinMixer (priority pitch, yaw, roll)",
              "hold": {"k_theta": 0.3, "k_depth": 0.02, "depth": TORPEDO_DEPTH_M},
              "allocation_scaled_fraction": float(scaled.mean())}
    return out, design, sim


def _rov(veh, n, dt_sim, seed):
    import tomllib
    from pathlib import Path

    from auvsid.control.allocation import ThrustAllocator
    from auvsid.control.rov import excitation_commands
    from auvsid.sim import Simulator

    data = tomllib.loads(Path(veh.path).read_text(encoding="utf-8"))
    alloc = ThrustAllocator.from_actuators(data["actuators"])
    rb = data["rigid_body"]
    net = float(rb["weight"]) - float(rb["buoyancy"])
    cmd, _tau = excitation_commands(alloc, n * dt_sim, dt_sim, amplitude=ROV_DEMAND,
                                    net_weight=net, seed=seed)
    sim = Simulator(veh, dt=dt_sim, seed=seed)
    log = sim.run(cmd, eta0=[0.0, 0.0, ROV_DEPTH_M, 0.0, 0.0, 0.0])
    design = {"demand": f"multisine X, Y, Z ({ROV_DEMAND[0]:g} N), N ({ROV_DEMAND[3]:g} N m), "
                        "0.005-0.2 Hz, allocated",
              "hover_force_N": net, "start_depth_m": ROV_DEPTH_M}
    return (log.commands, log.u_applied, log.nu, log.eta), design, sim


def _ship(ship, n, dt_sim, seed):
    from auvsid.signals import actuator_channels, multisine
    from auvsid.sim.ship import ShipSimulator

    sim = ShipSimulator(ship, dt=dt_sim)
    ch = actuator_channels(ship, propeller_rps=ship_rps(ship))
    rng = np.random.default_rng(seed)
    cmd = np.column_stack([multisine(n, dt_sim, c.amplitude, band=c.band, rng=rng,
                                     offset=c.center) for c in ch])
    log = sim.run(cmd, speed=SHIP_SPEED_M_S)
    design = {"rudder_deg": math.degrees(ch[0].amplitude), "rps": [ch[1].center, ch[1].amplitude],
              "approach_speed_m_s": SHIP_SPEED_M_S}
    return (log.commands, log.u_applied, log.nu, log.eta), design, sim


_DESIGNS = {"remus": _remus, "torpedo": _torpedo, "rov": _rov, "ship": _ship}


# ----------------------------------------------------------------------------- records
def vehicle_log(vehicle="torpedo-fossen", duration: float = 600.0, dt: float = 0.1,
                seed: int = 0, noise=None, *, dt_sim: float = 0.02):
    """One identification run of any shipped vehicle as a simulation :class:`~auvsid.sim.Log`.

    Parameters are those of :func:`vehicle_record`. With noise the log's measured columns
    hold ``u_applied + v`` and ``nu + omega``, v and omega the errors-in-variables noise of
    the record (module docstring; v is scaled on the commands).

    Returns
    -------
    Log
        Decimated to ``dt``; ``meta["design"]`` the excitation, ``meta["excited"]`` the
        excited velocities, ``meta["record_noise"]`` the SNR.
    """
    return _run(vehicle, duration, dt, seed, noise, dt_sim)[0]


def _run(vehicle, duration, dt, seed, noise, dt_sim):
    """(log, v): the run of :func:`vehicle_log` and its input noise v (None when clean)."""
    from auvsid.sim.log import Log

    kind, veh, name = _load(vehicle)
    duration = check_positive("duration", duration)
    dt, dt_sim = check_positive("dt", dt), check_positive("dt_sim", dt_sim)
    dec = _decimation(dt, dt_sim)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    snr = _snr(noise)
    n = int(round(duration / dt_sim))
    if n // dec < 2:
        raise InputError(f"duration {duration} s at dt {dt} s gives fewer than 2 samples")
    (cmds, ua, nu, eta), design, sim = _DESIGNS[kind](veh, n, dt_sim, int(seed))
    cmds, ua, nu, eta = (a[::dec] for a in (cmds, ua, nu, eta))
    t = np.arange(cmds.shape[0]) * dt_sim * dec
    surfaced = None
    if kind != "ship":
        from auvsid.sim.simulator import surface_check

        surfaced = surface_check(t, eta)   # warns SurfaceWarning, as Simulator.run does
    u_meas = nu_meas = v = None
    if snr is not None:
        v, w = _eiv(cmds, nu, snr, int(seed))
        u_meas, nu_meas = ua + v, nu + w
    pairs = [(a.name, a.log_unit) for a in veh.actuators] if kind != "ship" else \
        [("delta", "rad"), ("n", "rps")]
    meta = {"vehicle": name, "kind": kind, "duration": duration, "dt": dt_sim * dec,
            "dt_sim": dt_sim, "decimate": dec, "seed": int(seed), "design": design,
            "excited": list(EXCITED[kind]), "record_noise": None if snr is None else
            {"snr_db": snr, "rng": [int(seed), 20]}, "actuators":
            [{"name": a, "unit": u} for a, u in pairs]}
    if kind == "ship":
        meta.update(dof=3, model="mmg3")
    if surfaced is not None:
        meta["surfaced"] = surfaced
    return Log.from_arrays(t, cmds, ua, nu, eta, u_meas=u_meas, nu_meas=nu_meas, meta=meta,
                           actuators=pairs), v


def _eiv(u_clean, nu, snr, seed):
    """Input and velocity noise at ``snr`` dB (add_eiv_noise's rule and stream)."""
    rng = np.random.default_rng([int(seed), 20])
    spec = NoiseSpec(input_snr_db=snr, output_snr_db=snr)
    v = spec.sample(rng, u_clean.shape[0], "input", u_clean)
    w = spec.sample(rng, nu.shape[0], "output", nu)
    return v, w


def vehicle_record(vehicle="torpedo-fossen", duration: float = 600.0, dt: float = 0.1,
                   seed: int = 0, noise=None, *, dt_sim: float = 0.02, outputs=None) -> IOData:
    """One identification record of any shipped vehicle (module docstring for the designs).

    Parameters
    ----------
    vehicle : str or Vehicle or MMGShip
        A shipped name (:data:`SHIPPED`), a vehicle file path, or a loaded vehicle.
    duration : float
        Record length, s.
    dt : float
        Sample time of the record, s (a whole multiple of ``dt_sim``; 10 Hz by default).
    seed : int
        Seeds the excitation's phases and the measurement noise: equal seeds, equal records.
    noise : None, "eiv20db" or float
        Errors-in-variables SNR (dB) on every command and velocity channel; None: clean.
    dt_sim : float
        Simulation step, s.
    outputs : sequence of str, optional
        Body velocities to record; default all six for a 6-DOF vehicle (the attitude
        reconstruction of the lifted model uses p, q, r) and ``u v r`` for the ship.

    Returns
    -------
    IOData
        ``u`` (N, n_act) the measured commands, ``cmd_NAME`` for each actuator NAME (the
        log's command columns); ``y`` (N, n_y)
        the measured velocities; ``extra``: ``u_clean``, ``y_clean``, the pose ``eta`` (N, 6);
        ``meta["excited"]`` the velocities the design excites (:data:`EXCITED`).
    """
    if outputs is not None:
        outs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        if not outs or len(set(outs)) != len(outs) or any(o not in _VEL for o in outs):
            raise InputError(f"outputs must be distinct names among {', '.join(_VEL)}, got "
                             f"{list(outs)}")
    log, v = _run(vehicle, duration, dt, seed, noise, dt_sim)
    if outputs is None:
        outs = ("u", "v", "r") if log.meta["kind"] == "ship" else _VEL
    idx = [_VEL.index(o) for o in outs]
    u_meas = log.commands if v is None else log.commands + v
    units = {**{f"cmd_{a}": un for a, un in zip(log.actuator_names, log.actuator_units,
                                                 strict=True)}, **_VEL_UNITS}
    meta = {**log.meta, "outputs": list(outs)}
    return simulated_record(log.t, u_meas, log.nu_meas[:, idx], log.commands, log.nu[:, idx],
                            log.eta, log.dt, meta,
                            u_names=[f"cmd_{a}" for a in log.actuator_names], y_names=outs,
                            units=units)
