"""The platform's components, each a message handler (:mod:`auvsid.platform.messages`).

- :class:`VehicleComputer`: the model computer (the simulator) with motion control and
  mission control around it (:class:`auvsid.missions.MissionSession`, the seed's C2-C4),
  optionally with the fault detector of :mod:`auvsid.missions.diagnosis`. It flies a mission
  on ``deploy``, advances on ``tick``, applies operator ``command``\\ s and publishes
  ``telemetry`` (the rows at the control rate, 10 Hz) and ``event``\\ s.
- :class:`Identifier`: the online identifier, recursive PM-EIV
  (:class:`auvsid.recursive.PMEIV`) on the *measured*, noisy signals ``u_meas`` (3 commands)
  and ``nu_meas`` (6 velocities) at the control rate; it learns a first window by batch EIV,
  then updates sample by sample and publishes, every ``report_s`` of simulation time, the
  fit (%) of its 1 s-ahead prediction on the trailing window and the eigenvalues of A.

The surface interface is the runtime (:mod:`auvsid.platform.runtime`): it publishes the
operator's validated commands and keeps the state every browser tab sees.
"""

from __future__ import annotations

import math
import tempfile
import warnings

import numpy as np

from auvsid._validation import InputError
from auvsid.platform.messages import message

__all__ = ["VehicleComputer", "Identifier", "TELEMETRY_COLUMNS", "platform_noise",
           "trailing_fit", "sorted_eigenvalues", "component_specs", "diagnosis_summary"]

#: Columns of a telemetry payload (each a list, one value per row at the control rate).
TELEMETRY_COLUMNS = ("t", "eta", "nu", "commands", "u_meas", "nu_meas", "mode", "psi_ref",
                     "z_ref", "cross_track")

#: Measurement noise of the platform's sensors (std): [n rpm, delta_r rad, delta_s rad] and
#: [u v w m/s, p q r rad/s]. The depth autopilot feeds w back: 0.005 m/s on w made the stern
#: command chatter with a 2.5 deg std on the circle, 0.001 m/s gives 0.5 deg.
INPUT_STD = (5.0, 0.002, 0.002)
OUTPUT_STD = (0.002, 0.002, 0.001, 0.0002, 0.0002, 0.0002)


def platform_noise():
    """The platform's measurement noise: :data:`INPUT_STD` on the commands, :data:`OUTPUT_STD`
    on the velocities (a :class:`auvsid.sim.NoiseSpec`).

    >>> platform_noise().output_std.tolist()
    [0.002, 0.002, 0.001, 0.0002, 0.0002, 0.0002]
    """
    from auvsid.sim import NoiseSpec

    return NoiseSpec(input_std=list(INPUT_STD), output_std=list(OUTPUT_STD))


def sorted_eigenvalues(ev) -> np.ndarray:
    """Eigenvalues, largest modulus first, positive imaginary part first on ties.

    >>> sorted_eigenvalues([0.5, 0.9j, -0.9j]).imag.tolist()
    [0.9, -0.9, 0.0]
    """
    ev = np.asarray(ev, dtype=complex).ravel()
    return ev[np.lexsort((-ev.imag, -np.abs(ev)))]


def trailing_fit(model, u, y, steps: int) -> list:
    """Fit (%) per output of the ``steps``-ahead prediction of ``model`` on (u, y).

    fit_j = 100 (1 - ||y_j - ŷ_j|| / ||y_j - mean(y_j)||) over the rows the model can
    predict (``HammersteinModel.predict``); None for a constant output or a non-finite
    prediction.

    Parameters
    ----------
    model : HammersteinModel
    u : ndarray, shape (n, 3)
    y : ndarray, shape (n, 6)
    steps : int

    Returns
    -------
    list of float or None, length l

    Examples
    --------
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> u = np.ones((50, 1)); y = np.zeros((50, 1)); x = 0.0
    >>> for k in range(50):
    ...     y[k] = x; x = 0.5 * x + 1.0
    >>> trailing_fit(m, u, y, 2)
    [100.0]
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yp = np.asarray(model.predict(u, y, steps=steps), dtype=float)
    ok = np.all(np.isfinite(yp), axis=1)
    out = []
    for j in range(y.shape[1]):
        yj, pj = y[ok, j], yp[ok, j]
        den = np.linalg.norm(yj - yj.mean()) if yj.size else 0.0
        if yj.size < 2 or den == 0.0:
            out.append(None)
            continue
        f = 100.0 * (1.0 - np.linalg.norm(yj - pj) / den)  # NRMSE fit
        out.append(float(f) if math.isfinite(f) else None)
    return out


def _lists(a) -> list:
    return np.asarray(a, dtype=float).tolist()


class VehicleComputer:
    """Model computer + motion control + mission control: a MissionSession per mission.

    Parameters
    ----------
    vehicle : str
        Vehicle name (:func:`auvsid.sim.load_vehicle`).
    seed : int
        Seed of the simulator's process noise and of the measurement noise.
    on_alarm : {"alarm", "abort", "surface"}
        What mission control does when the fault detector raises an alarm.
    dt : float
        Integration step (s).
    control_dt : float
        Control period (s); telemetry is published at this rate.
    diagnosis : bool
        Run the fault detector (:class:`auvsid.missions.diagnosis.FaultDetector`).

    Examples
    --------
    >>> vc = VehicleComputer("remus100-fossen", seed=1, diagnosis=False)
    >>> out = vc.handle(message("deploy", 0.0, {"mission": "circle", "params": {}}))
    >>> out[0]["topic"], out[0]["payload"]["event"]
    ('event', 'deploy')
    >>> tele = [m for m in vc.handle(message("tick", 0.0, {"seconds": 1.0}))
    ...         if m["topic"] == "telemetry"][0]
    >>> len(tele["payload"]["t"]), tele["payload"]["t"][-1]
    (10, 0.9)
    """

    topics = ("deploy", "tick", "command", "log_request")

    def __init__(self, vehicle: str = "remus100-fossen", seed: int = 0, on_alarm: str = "alarm",
                 dt: float = 0.02, control_dt: float = 0.1, diagnosis: bool = True):
        from auvsid.sim import load_vehicle

        if on_alarm not in ("alarm", "abort", "surface"):
            raise InputError(f"on_alarm must be alarm, abort or surface, got {on_alarm!r}")
        self.vehicle = load_vehicle(vehicle)
        self.seed, self.on_alarm, self.dt = int(seed), on_alarm, float(dt)
        self.control_dt = float(control_dt)
        self.every = max(1, int(round(self.control_dt / self.dt)))
        self.diagnosis = bool(diagnosis)
        self.session = None
        self.detector = None
        self.mission = None
        self._row = 0      # next session row to publish
        self._event = 0    # next session event to publish

    # ------------------------------------------------------------------ messages
    def handle(self, msg: dict) -> list:
        topic, p = msg["topic"], msg["payload"]
        try:
            if topic == "deploy":
                return self._deploy(p)
            if self.session is None:
                if topic == "tick":
                    return []
                raise InputError("no mission deployed: deploy one first")
            if topic == "tick":
                self.session.advance(float(p["seconds"]))
                return self._publish()
            if topic == "command":
                return self._command(p)
            if topic == "log_request":
                return self._write_log(p)
        except InputError as exc:
            done = self._publish() if self.session is not None else []
            return done + [message("error", self._t(), {
                "message": " ".join(str(exc).split()), "request": topic})]
        return []

    def _t(self) -> float:
        return float(self.session.t) if self.session is not None else 0.0

    def _deploy(self, p: dict) -> list:
        from auvsid.missions import MissionSession, from_name
        from auvsid.sim import Simulator

        try:
            mission = from_name(p["mission"], **p.get("params", {}))
        except InputError:
            raise
        except (TypeError, ValueError) as exc:  # an unknown parameter, a value of a wrong kind
            raise InputError(f"deploy {p['mission']}: {type(exc).__name__}: {exc}") from None
        sim = Simulator(self.vehicle, dt=self.dt, seed=self.seed)
        kw = {}
        self.detector = None
        if self.diagnosis:
            try:
                from auvsid.missions.diagnosis import FaultDetector
            except ImportError:
                FaultDetector = None
            if FaultDetector is not None:
                self.detector = FaultDetector(self.vehicle, dt=self.control_dt)
                kw = {"detector": self.detector, "on_alarm": self.on_alarm}
        session = MissionSession(sim, mission, noise=platform_noise(), seed=self.seed,
                                 control_dt=self.control_dt, **kw)
        self.session, self.mission = session, mission
        self._row = 0
        self._event = len(session.events)
        path = np.asarray(session.plan_path(200), dtype=float)
        return [message("event", session.t, {
            "event": "deploy", "detail": mission.name, "mission": mission.name,
            "params": {k: _jsonable(v) for k, v in mission.params.items()},
            "plan": _lists(path), "diagnosis": self.detector is not None,
            "on_alarm": self.on_alarm})]

    def _publish(self) -> list:
        s = self.session
        out = []
        n = s.n_rows()
        first = self._row + (-self._row) % self.every   # next row on the control grid
        if first < n:
            r = s.rows(first, n)
            idx = np.arange(0, n - first, self.every)
            pay = {}
            for c in TELEMETRY_COLUMNS:  # exact floats: JSON round-trips a float's repr
                pay[c] = np.asarray(r[c], dtype=float)[idx].tolist()
            pay["state"] = s.mode
            if self.detector is not None:
                pay["diagnosis"] = diagnosis_summary(self.detector.status)
            out.append(message("telemetry", float(s.t), pay))
        self._row = n
        for ev in s.events[self._event:]:
            out.append(message("event", float(ev["t"]), {
                "event": str(ev["event"]), "detail": str(ev.get("detail", ""))}))
        self._event = len(s.events)
        return out

    def _command(self, p: dict) -> list:
        s = self.session
        name = p["command"]
        args = {k: v for k, v in p.items() if k != "command"}
        if name == "override":
            s.override(**args)
        elif name in ("clear_overrides", "hold", "resume", "surface"):
            getattr(s, name)()
        elif name == "abort":
            s.abort(why="operator")
        elif name == "inject":
            s.inject(_fault(args, s.t))
        else:
            raise InputError(f"unknown command {name!r}")
        return self._publish()

    def _write_log(self, p: dict) -> list:
        log = self.session.log()
        log.meta["platform_actions"] = p.get("actions", [])
        if self.detector is not None:
            log.meta["diagnosis"] = _jsonable(self.detector.status)
        path = p.get("path") or tempfile.mkstemp(suffix="." + p["format"])[1]
        if p["format"] == "parquet":
            log.to_parquet(path)
        else:
            log.to_csv(path)
        return [message("log_ready", self._t(), {"path": str(path), "rows": len(log.t)})]


def diagnosis_summary(status: dict) -> dict:
    """The part of ``FaultDetector.status`` the page plots: learning, the CUSUM statistic
    per output with its threshold, frozen channels, the number of alarms (JSON-safe).

    >>> diagnosis_summary({"learning": False, "statistics": [1.0, float("nan")],
    ...                    "threshold": 50.0, "frozen": [], "alarms": [{}]})
    {'learning': False, 'statistics': [1.0, None], 'threshold': 50.0, 'frozen': [], 'alarms': 1}
    """
    return {"learning": bool(status.get("learning", False)),
            "statistics": _jsonable(list(status.get("statistics", []))),
            "threshold": _jsonable(status.get("threshold")),
            "frozen": _jsonable(list(status.get("frozen", []))),
            "alarms": len(status.get("alarms", []))}


def _fault(args: dict, t: float):
    """The fault object of a validated ``inject`` command, from ``t`` on."""
    from auvsid.missions import events

    kind = args["fault"]
    if kind == "stuck_fin":
        return events.ActuatorStuck(args["channel"], t, args.get("value"))
    if kind == "thrust_loss":
        cls = getattr(events, "ThrustLoss", None)
        if cls is None:
            raise InputError("thrust_loss needs auvsid.missions.events.ThrustLoss")
        return cls(t, args["fraction"])
    cls = getattr(events, "SensorFrozen", None)
    if cls is None:
        raise InputError("sensor_frozen needs auvsid.missions.events.SensorFrozen")
    return cls(args["channel"], t)


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if v is None or isinstance(v, (bool, int, str)):
        return v
    return str(v)


class Identifier:
    """Online identifier: recursive PM-EIV on ``u_meas`` (3) -> ``nu_meas`` (6) at 10 Hz.

    Parameters
    ----------
    dt : float
        Sample time of the telemetry (s).
    learn_s : float
        Length of the first window, identified by batch EIV to start the recursion (s).
    window_s : float
        Trailing window of the published fit (s).
    report_s : float
        Publish the fit and eigenvalues every this many seconds of simulation time.
    steps : int
        Prediction horizon of the fit (samples; 10 = 1 s ahead at 10 Hz).
    order, forgetting : int, float
        PM-EIV order and forgetting factor (memory 1/(1 - lambda) samples).
    stable : bool
        PM-EIV's guaranteed-stable A (Maciejowski's LS on Gamma): on by default, because a
        mission's closed-loop record excites the vehicle weakly and the unconstrained A
        drifts unstable on it (measured on the circle, seed 0: spectral radius 2.14 at 700 s);
        the projection biases the eigenvalues towards the origin.

    Notes
    -----
    PM-EIV is configured as in Case 2 (``horizon=3, past=3``, ``bd="output_error"``) with
    forgetting 0.999 (memory 100 s), linear
    (no Hammerstein bases): a mission's closed-loop record excites the vehicle far less than
    the Case 1 design, and the fit on the page says how well the model does on it. On the
    circle (seed 0) the median fits per output (u v w p q r) were -636, 49, 4, -30, 30, 73 %
    during the turn-in (150-300 s) and -395, -109, 8, -17, 60, -368 % on the settled circle
    (500-700 s): there the velocities are constant up to the sensor noise, so a small offset
    of the prediction outweighs the signal's spread (the surge u above all); the fit means
    something while the vehicle manoeuvres (turns, overrides).

    Examples
    --------
    >>> ident = Identifier(learn_s=60.0)
    >>> ident.handle(message("deploy", 0.0, {"mission": "circle"}))
    []
    >>> ident.n_samples
    0
    """

    topics = ("deploy", "telemetry")

    def __init__(self, dt: float = 0.1, learn_s: float = 60.0, window_s: float = 60.0,
                 report_s: float = 1.0, steps: int = 10, order: int = 6,
                 forgetting: float = 0.999, stable: bool = True):
        self.dt, self.learn_s, self.window_s = float(dt), float(learn_s), float(window_s)
        self.report_s, self.steps = float(report_s), int(steps)
        self.order, self.forgetting = int(order), float(forgetting)
        self.stable = bool(stable)
        self._reset()

    def _reset(self):
        self.u: list = []
        self.y: list = []
        self.est = None
        self.failed = None
        self._next_report = None

    @property
    def n_samples(self) -> int:
        """Samples received since the deploy."""
        return len(self.u)

    def _make(self):
        from auvsid.recursive import PMEIV

        return PMEIV(order=self.order, horizon=3, past=3, forgetting=self.forgetting,
                     bd="output_error", stable=self.stable)

    def handle(self, msg: dict) -> list:
        if msg["topic"] == "deploy":
            self._reset()
            return []
        p = msg["payload"]
        out = []
        n_learn = int(round(self.learn_s / self.dt))
        for k in range(len(p["t"])):
            uk, yk, tk = p["u_meas"][k], p["nu_meas"][k], float(p["t"][k])
            self.u.append(uk)
            self.y.append(yk)
            if self.est is not None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.est.update(np.asarray(uk), np.asarray(yk))
            elif self.failed is None and len(self.u) >= n_learn:
                out.extend(self._initialize(tk))
            if self.est is not None and tk + 1e-9 >= self._next_report:
                out.append(self._report(tk))
                self._next_report = tk + self.report_s
        return out

    def _initialize(self, t: float) -> list:
        est = self._make()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est.initialize(np.asarray(self.u), np.asarray(self.y), dt=self.dt)
        except (InputError, ValueError, np.linalg.LinAlgError) as exc:
            self.failed = " ".join(str(exc).split())
            return [message("identifier", t, {"status": "failed", "detail": self.failed})]
        self.est = est
        self._next_report = t
        return []

    def _report(self, t: float) -> dict:
        n_win = int(round(self.window_s / self.dt))
        u = np.asarray(self.u[-n_win:], dtype=float)
        y = np.asarray(self.y[-n_win:], dtype=float)
        model = self.est.model_
        ev = sorted_eigenvalues(model.eigenvalues())
        fit = trailing_fit(model, u, y, self.steps)
        return message("identifier", t, {
            "status": "tracking", "n_samples": len(self.u), "fit": fit,
            "eig_re": np.round(ev.real, 10).tolist(), "eig_im": np.round(ev.imag, 10).tolist(),
            "spectral_radius": float(np.max(np.abs(ev))) if ev.size else None})


def component_specs(vehicle: str = "remus100-fossen", seed: int = 0, on_alarm: str = "alarm",
                    diagnosis: bool = True, learn_s: float = 60.0) -> list:
    """The platform's components as ``[(factory, args), ...]`` for
    :func:`auvsid.platform.messages.make_bus` (picklable, so each may run in a process).

    >>> [f.__name__ for f, _ in component_specs()]
    ['VehicleComputer', 'Identifier']
    """
    return [(VehicleComputer, (vehicle, seed, on_alarm, 0.02, 0.1, diagnosis)),
            (Identifier, (0.1, learn_s))]
