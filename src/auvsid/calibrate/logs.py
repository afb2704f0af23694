"""Calibration logs: simulator :class:`~auvsid.sim.Log` objects and :class:`~auvsid.io.IOData`
records turned into one form -- the commands in the prior vehicle's actuator order and the
measured state channels.

A log's commands are matched to the vehicle's actuators by name: for an actuator ``NAME`` an
IOData input channel ``cmd_NAME`` or ``NAME_cmd`` (a simulator log carries its commands
itself). A channel named ``NAME`` alone holds the *applied* value (after the actuator's lag
and saturation), not the command; it gives the actuator's initial state. The measured
channels are the vehicle's states by their log names: ``u v w p q r`` (body velocities) and
``x y z phi theta psi`` (pose), optionally with the suffix ``_meas``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvsid._validation import InputError

__all__ = ["STATE_NAMES", "CalLog", "as_cal_logs"]

#: the simulator's 12 rigid-body states in state-vector order (pose, then body velocity)
STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
_VELOCITIES = STATE_NAMES[6:]
#: the states of a 3-DOF MMG ship
SHIP_STATES = ("x", "y", "psi", "u", "v", "r")


@dataclass(frozen=True, eq=False)
class CalLog:
    """One log in the calibration's terms.

    Attributes
    ----------
    name : str
        ``log0``, ``log1``, ... or the record's source.
    dt : float
        Sample step (s).
    cmds : ndarray (N, n_act)
        Commands in the vehicle's actuator order, held over each sample.
    y : ndarray (N, l)
        Measured channels.
    channels : tuple of str
        Their names (from :data:`STATE_NAMES`).
    idx : ndarray (l,) of int
        Their indices in the state vector [eta, nu].
    act0 : ndarray (n_act,)
        Initial actuator states (the applied values of the first sample where logged,
        else the first command).
    act0_known : bool
        Whether ``act0`` is exact (a simulator log without input noise); otherwise it is a
        measured or guessed start, estimated with the initial state.
    x0 : ndarray (12,)
        Initial [eta, nu] from the first measured sample (zero where not measured).
    extra : dict
        ``y_clean`` (N, l) of a simulated log, when known.
    h_sim : float or None
        The integration step of the simulator that wrote the log (a simulator log's
        ``meta["dt"]`` before any decimation), None for other records.
    """

    name: str
    dt: float
    cmds: np.ndarray
    y: np.ndarray
    channels: tuple
    idx: np.ndarray
    act0: np.ndarray
    x0: np.ndarray
    act0_known: bool = True
    extra: dict = field(default_factory=dict)
    h_sim: float | None = None

    def __len__(self) -> int:
        return int(self.y.shape[0])


def _sim_step(meta) -> float | None:
    """The simulator's integration step recorded in a simulator log's metadata
    (``dt_sim``, else ``dt`` over the ``decimation`` factor)."""
    try:
        if "dt_sim" in meta:
            return _positive(float(meta["dt_sim"]))
        dt = float(meta["dt"]) / int(meta.get("decimation", 1))
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None
    return _positive(dt)


def _positive(x: float) -> float | None:
    return x if np.isfinite(x) and x > 0 else None


def is_ship(vehicle) -> bool:
    """Whether ``vehicle`` is a 3-DOF MMG ship (:class:`auvsid.sim.mmg.MMGShip`)."""
    from auvsid.sim.mmg import MMGShip

    return isinstance(vehicle, MMGShip)


def actuator_names(vehicle) -> list[str]:
    """The vehicle's actuator names in its command order (an MMG ship: ``delta``, ``n``)."""
    if is_ship(vehicle):
        from auvsid.sim.ship import ACTUATORS

        return [a for a, _ in ACTUATORS]
    return [a.name for a in vehicle.actuators]


def load_prior(prior):
    """A loaded 6-DOF vehicle or MMG ship, as given, or loaded from its name or path
    (:func:`auvsid.sim.mmg.load_vehicle_or_ship`)."""
    from auvsid.sim.mmg import load_vehicle_or_ship
    from auvsid.sim.params import Vehicle

    veh = load_vehicle_or_ship(prior)
    if not (isinstance(veh, Vehicle) or is_ship(veh)):
        raise InputError(f"prior must be a vehicle name, a vehicle file path, a Vehicle or an "
                         f"MMG ship, got {type(prior).__name__}")
    return veh


def _is_sim_log(obj) -> bool:
    return all(hasattr(obj, a) for a in ("commands", "nu_meas", "eta", "actuator_names"))


def _is_iodata(obj) -> bool:
    return all(hasattr(obj, a) for a in ("u", "y", "u_names", "y_names", "dt"))


def _outputs(outputs, available, what) -> tuple[str, ...]:
    if outputs is None:
        chosen = tuple(c for c in _VELOCITIES if c in available)
        if not chosen:
            raise InputError(f"{what} has no measured body velocity (channels u v w p q r); "
                             f"it has {', '.join(sorted(available)) or 'none'}")
        return chosen
    names = [outputs] if isinstance(outputs, str) else list(outputs)
    bad = [c for c in names if c not in STATE_NAMES]
    if bad:
        raise InputError(f"outputs {bad} are not vehicle states; choose from "
                         f"{', '.join(STATE_NAMES)}")
    missing = [c for c in names if c not in available]
    if missing:
        raise InputError(f"{what} has no channel {', '.join(missing)} (it has "
                         f"{', '.join(sorted(available)) or 'none'})")
    if len(set(names)) != len(names):
        raise InputError(f"outputs name a channel twice: {names}")
    return tuple(names)


def _from_sim_log(log, vehicle, outputs, name) -> CalLog:
    act = actuator_names(vehicle)
    have = list(log.actuator_names)
    missing = [a for a in act if a not in have]
    if missing:
        raise InputError(f"{name} has no command channel for the actuator(s) "
                         f"{', '.join(missing)} of vehicle {vehicle.name!r} (the log's "
                         f"actuators: {', '.join(have) or 'none'})")
    cols = [have.index(a) for a in act]
    dt = float(log.dt)
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"{name} has no sample step (fewer than two rows and no meta['dt'])")
    meas = {c: log.nu_meas[:, i] for i, c in enumerate(_VELOCITIES)}
    meas.update({c: log.eta[:, i] for i, c in enumerate(STATE_NAMES[:6])})
    if is_ship(vehicle):  # the 3-DOF ship's states only (its log's w, p, q, ... are zeros)
        meas = {c: v for c, v in meas.items() if c in SHIP_STATES}
    chans = _outputs(outputs, meas, name)
    y = np.column_stack([meas[c] for c in chans])
    clean = {c: log.nu[:, i] for i, c in enumerate(_VELOCITIES)}
    clean.update({c: log.eta[:, i] for i, c in enumerate(STATE_NAMES[:6])})
    x0 = np.zeros(12)
    x0[6:12] = log.nu_meas[0]
    x0[0:6] = log.eta[0]
    extra = {"y_clean": np.column_stack([clean[c] for c in chans])}
    return CalLog(name, dt, np.ascontiguousarray(log.commands[:, cols], dtype=float), y,
                  chans, np.array([STATE_NAMES.index(c) for c in chans]),
                  np.asarray(log.u_meas[0, cols], dtype=float), x0,
                  log.u_meas is log.u_applied, extra, _sim_step(log.meta))


def _strip_meas(c: str) -> str:
    return c[:-5] if c.endswith("_meas") else c


def _from_iodata(d, vehicle, outputs, name) -> CalLog:
    act = actuator_names(vehicle)
    u_names = list(d.u_names)
    cols, missing, applied = [], [], {}
    for a in act:
        hit = next((u_names.index(c) for c in (f"cmd_{a}", f"{a}_cmd") if c in u_names), None)
        if hit is None:
            missing.append(a)
        else:
            cols.append(hit)
        if a in u_names:
            applied[a] = u_names.index(a)
    if missing:
        hint = ""
        if any(a in u_names for a in missing):
            hint = (" (a channel named after the actuator alone holds its applied value, not "
                    "the command)")
        raise InputError(f"{name} has no command channel for the actuator(s) "
                         f"{', '.join(missing)} of vehicle {vehicle.name!r}: looked for "
                         f"cmd_NAME or NAME_cmd among the inputs {', '.join(u_names)}{hint}")
    avail = {}
    for j, c in enumerate(d.y_names):
        base = _strip_meas(str(c))
        if base in STATE_NAMES and base not in avail:
            avail[base] = j
    if is_ship(vehicle):
        avail = {c: j for c, j in avail.items() if c in SHIP_STATES}
    chans = _outputs(outputs, avail, name)
    y = d.y[:, [avail[c] for c in chans]]
    x0 = np.zeros(12)
    for c, j in avail.items():
        x0[STATE_NAMES.index(c)] = d.y[0, j]
    cmds = np.ascontiguousarray(d.u[:, cols], dtype=float)
    act0 = np.array([d.u[0, applied[a]] if a in applied else cmds[0, i]
                     for i, a in enumerate(act)])
    extra = {}
    yc = d.extra.get("y_clean")
    if yc is not None and yc.ndim == 2 and yc.shape[1] == d.y.shape[1]:
        extra["y_clean"] = yc[:, [avail[c] for c in chans]]
    h_sim = _sim_step(d.meta) if d.meta.get("source") == "simulator log" else None
    return CalLog(name, float(d.dt), cmds, np.asarray(y, dtype=float), chans,
                  np.array([STATE_NAMES.index(c) for c in chans]), act0, x0, False, extra,
                  h_sim)


def as_cal_logs(logs, vehicle, outputs=None, names=None) -> list[CalLog]:
    """The logs (one or a list of :class:`~auvsid.sim.Log` / :class:`~auvsid.io.IOData`) as
    :class:`CalLog` objects for ``vehicle``, every log measuring the same channels; ``names``
    one name per log (default ``log0``, ``log1``, ...).

    Raises
    ------
    InputError
        No logs, an object of another type, a log without a command channel for one of the
        vehicle's actuators (named), too short a log, or logs that measure different channels.
    """
    if _is_sim_log(logs) or _is_iodata(logs):
        logs = [logs]
    try:
        items = list(logs)
    except TypeError:
        raise InputError(f"logs must be a Log, an IOData or a list of them, got "
                         f"{type(logs).__name__}") from None
    if not items:
        raise InputError("calibrate needs at least one log")
    if names is None:
        names = [f"log{i}" for i in range(len(items))]
    names = [str(n) for n in names]
    if len(names) != len(items) or len(set(names)) != len(names):
        raise InputError(f"log_names must give {len(items)} distinct names, got {names}")
    out = []
    for i, lg in enumerate(items):
        name = names[i]
        if _is_sim_log(lg):
            cl = _from_sim_log(lg, vehicle, outputs, name)
        elif _is_iodata(lg):
            cl = _from_iodata(lg, vehicle, outputs, name)
        else:
            raise InputError(f"{name} is a {type(lg).__name__}; calibrate takes simulator Logs "
                             "(auvsid.sim) and IOData records (auvsid.io.read_log)")
        if len(cl) < 10:
            raise InputError(f"{name} has {len(cl)} samples; calibration needs at least 10")
        out.append(cl)
    chans = out[0].channels
    for cl in out[1:]:
        if cl.channels != chans:
            raise InputError(f"{cl.name} measures {', '.join(cl.channels)} but {out[0].name} "
                             f"measures "
                             f"{', '.join(chans)}; give outputs=[...] common to all logs")
    return out
