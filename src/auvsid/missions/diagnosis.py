"""Model-based fault diagnosis for mission control: a stuck fin, a thrust loss or a frozen
sensor found from the motion alone.

:class:`FaultDetector` sees what a vehicle without fin position feedback sees: the commands
mission control intended (``*_intended`` log columns, the autopilots' output) and the
measured velocities ``nu_meas``, at the control rate (10 Hz). It

1. **learns** a model online over a healthy learning period: the lifted AUV regression
   (``docs/theory/auv-model.md``, the structure that fits REMUS; PM-EIV on the seed's
   structure does not, ``docs/theory/experiments.md``) by
   :class:`auvsid.auv.recursive.LiftedRLS`, initialised on the first ``init_s`` seconds
   and updated with forgetting afterwards, so that the model follows the
   vehicle from the approach manoeuvre onto the mission's operating point. The vehicle's
   own actuator lags (``vehicle.time_constants``) are the lifting's command lags;
2. **normalises** the a-priori one-step prediction errors e(k) = y(k) − ŷ(k | k − 1) by
   their mean and std over the learning period after initialisation (out-of-sample errors:
   each is computed before the sample updates the model), z_j = (e_j − μ_j) / σ_j, with σ_j
   no smaller than the sensor resolution ``sigma_floor``;
3. **tests** each output with a two-sided CUSUM, g⁺ = max(0, g⁺ + z − κ),
   g⁻ = max(0, g⁻ − z − κ); the threshold is h = max(h_min, h_factor · the largest CUSUM
   value over the learning period), so it comes from the learning residuals;
4. **classifies** ``confirm_s`` (3 s) after the first crossing, by which outputs carry the
   evidence then (the CUSUM values relative to h): the lateral group v, p, r → fin stuck
   ``delta_r``; the vertical group w, q → fin stuck ``delta_s``; surge u → thrust loss; no
   group ``dominance`` times the next → ``anomaly``. Waiting matters for a thrust loss: the
   propeller torque drops at once and rolls the vehicle (p, r cross first), the surge
   evidence takes a few seconds (classified at the crossing, every thrust loss at the
   platform's noise level was called a stuck rudder; after 1 s, 0 of 3; after 2 s, 2 of 3;
   after 3 s, 3 of 3 at both noise levels, ``bench/diagnosis.py``). The first residual
   alarm is the diagnosis (later residual evidence is the closed loop's reaction to the
   fault and only shows in :attr:`status`).
   While monitoring, a sample with any |z_j| > ``gate`` does not update the model (it is
   restored), so a fault is not learned away while its evidence accumulates.
   A channel that repeats its value exactly ``frozen_n`` times in a row, while it never
   repeated during learning (noisy data never repeat), is a frozen sensor;
5. tracks **parameter drift**: the model's fin sensitivities (rudder → r, stern plane → q,
   :meth:`LiftedRLS.fin_gain`) relative to their value at the end of learning, every
   ``drift_every_s`` seconds, reported in :attr:`FaultDetector.status` only: on the noisy
   circle these gains are not determined by the data (the fins move by noise only; measured
   after 400 s fault-free: rudder ratio -0.15, stern plane 2.9, as far off as with a stuck
   fin), so the alarms use the residuals. (:class:`FinEffectivenessRLS` on the same data
   swung between -0.3 and 2.8 for the rudder: same reason.)
6. does not **test** during planned changes of regime, when mission control's context is
   given (:func:`planned_change`: a new waypoint, a depth set point change, an operator
   override, hold/abort modes) and ``tail_s`` (60 s) after them: the model knows only the
   regimes it learned (without this, a lawnmower's first turn after a straight learning
   leg raised an alarm at 156 s). A fault in such a stretch is found when it ends
   (``bench/diagnosis.py``: lawnmower stuck fins within 0.5-0.6 s on the long legs,
   29-61 s when the fault came in a turn).

Why LiftedRLS: its a-priori errors on the noisy closed-loop circle have the noise's std
(ratio 0.95-1.06 to the learning period's, mean within 0.3 σ, measured on a 450 s run) while a
model frozen after 120 s mispredicts the settled circle by up to 2 σ on average (it was
learned during the approach). The adaptation memory (1/(1 − λ) = 2000 samples = 200 s) is far
longer than the detection delays (seconds), so a fault is flagged before it is learned.

>>> a = Alarm(t=251.3, kind="fin_stuck", channel="delta_r", statistic=84.0, detail="r")
>>> a.as_dict()["kind"]
'fin_stuck'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvsid._validation import InputError, as_matrix, as_vector, check_positive

__all__ = ["Alarm", "FaultDetector", "detect_log", "planned_change", "CONTEXT", "fault_trial",
           "draw_stuck_fin", "ALARM_KINDS", "OUTPUTS", "STUDY_NOISE"]

#: The outputs monitored, in the order of ``nu``.
OUTPUTS = ("u", "v", "w", "p", "q", "r")
#: The kinds of alarm.
ALARM_KINDS = ("fin_stuck", "thrust_loss", "sensor_frozen", "anomaly")
#: Mission-control context of a sample (log columns) that marks planned changes of regime.
CONTEXT = ("waypoint", "z_ref", "mode", "fault_flags")
#: Output groups and what a fault in each means (kind, channel).
GROUPS = {"surge": ((0,), ("thrust_loss", "n_rpm")),
          "lateral": ((1, 3, 5), ("fin_stuck", "delta_r")),
          "vertical": ((2, 4), ("fin_stuck", "delta_s"))}

_DEFAULTS = {"init_s": 60.0, "forgetting": 0.9995, "kappa": 3.0, "gate": 4.0, "h_min": 50.0,
             "h_factor": 2.0, "dominance": 1.5, "confirm_s": 3.0, "frozen_n": 10,
             "drift_every_s": 10.0, "z_rate": 0.05, "tail_s": 60.0,
             "sigma_floor": (1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4)}


@dataclass(frozen=True)
class Alarm:
    """One alarm of the :class:`FaultDetector`.

    Attributes
    ----------
    t : float
        Time of the alarm (s).
    kind : str
        One of :data:`ALARM_KINDS`.
    channel : str or None
        The actuator (``"delta_r"``, ``"delta_s"``, ``"n_rpm"``) or sensor (``"r"``, ...)
        it points at.
    statistic : float
        The test statistic that crossed its threshold (CUSUM value, or the repeat count).
    detail : str
        One line: which outputs carried the evidence.
    """

    t: float
    kind: str
    channel: str | None
    statistic: float
    detail: str

    def as_dict(self) -> dict:
        """JSON-safe dict."""
        return {"t": float(self.t), "kind": self.kind, "channel": self.channel,
                "statistic": float(self.statistic), "detail": self.detail}


def cusum_step(gp: np.ndarray, gm: np.ndarray, z: np.ndarray, kappa: float) -> None:
    """Two-sided CUSUM in place: g⁺ = max(0, g⁺ + z − κ), g⁻ = max(0, g⁻ − z − κ).

    >>> gp, gm = np.zeros(2), np.zeros(2)
    >>> for _ in range(3):
    ...     cusum_step(gp, gm, np.array([2.0, -0.5]), 1.0)
    >>> gp.tolist(), gm.tolist()
    ([3.0, 0.0], [0.0, 0.0])
    """
    np.maximum(gp + z - kappa, 0.0, out=gp)
    np.maximum(gm - z - kappa, 0.0, out=gm)


def classify(stat: np.ndarray, h: float, dominance: float) -> tuple[str, str | None, str]:
    """Kind, channel and detail of a residual alarm from the per-output CUSUM values.

    Each group's evidence is the sum of its outputs' statistics over h; the largest group
    names the fault when it is ``dominance`` times the next one, else ``"anomaly"``.

    >>> classify(np.array([1.0, 10.0, 2.0, 8.0, 1.0, 40.0]), 25.0, 1.5)[:2]
    ('fin_stuck', 'delta_r')
    >>> classify(np.array([30.0, 0.0, 28.0, 0.0, 0.0, 0.0]), 25.0, 1.5)[:2]
    ('anomaly', None)
    """
    ev = {g: float(sum(stat[j] for j in idx)) / h for g, (idx, _) in GROUPS.items()}
    order = sorted(ev, key=ev.get, reverse=True)
    top, second = order[0], order[1]
    detail = ", ".join(f"{OUTPUTS[j]}={stat[j]:.1f}" for j in np.argsort(-stat)[:3])
    if ev[top] >= dominance * ev[second]:
        kind, channel = GROUPS[top][1]
        return kind, channel, f"{top} outputs ({detail})"
    return "anomaly", None, f"no dominant output group ({detail})"


def planned_change(prev, ctx, h: float, z_rate: float) -> bool:
    """Whether mission control changes the regime on purpose at this sample.

    ``ctx`` = (waypoint, z_ref, mode, fault_flags), ``prev`` = (waypoint, z_ref) of the
    sample before (or None): a new waypoint (a planned turn), the depth set point moving
    faster than ``z_rate`` (m/s), an operator override (``FAULT_BITS["override"]``) or a
    mode other than follow/complete. Only the plan and the operator count: the heading
    reference of the guidance is not used, since a fault that pushes the vehicle off the
    path turns it too.

    >>> planned_change((0, 10.0), (1, 10.0, 0, 0), 0.1, 0.05)       # next waypoint
    True
    >>> planned_change((0, 10.0), (0, 10.001, 1, 0), 0.1, 0.05)
    False
    """
    from auvsid.missions.supervisor import FAULT_BITS, MODES

    wp, z, mode, flags = ctx
    if int(mode) not in (MODES["follow"], MODES["complete"]):
        return True
    if int(flags) & FAULT_BITS["override"]:
        return True
    if prev is None:
        return False
    return wp != prev[0] or abs(z - prev[1]) / h > z_rate


class FaultDetector:
    """Online fault detection from the intended commands and the measured velocities.

    Parameters
    ----------
    vehicle : Vehicle or str, optional
        Gives the actuator lags of the model (``time_constants``); default the lifting's
        (rpm 1 s, fins 0.1 s).
    dt : float
        Sample period (s): the control period of the mission.
    learn_s : float
        Length of the healthy learning period (s) from the first sample.
    seed : int, optional
        Recorded in :attr:`status` (the detector itself is deterministic).
    **tuning
        ``init_s`` (60: batch initialisation window, s), ``forgetting`` (0.9995),
        ``kappa`` (3.0: CUSUM drift, in σ), ``gate`` (4.0 σ: no adaptation beyond),
        ``h_min`` (50), ``h_factor`` (2.0), ``dominance`` (1.5: classification margin),
        ``confirm_s`` (3 s: the evidence gathered after the first crossing before the
        alarm is classified and raised), ``frozen_n`` (10 exact repeats), ``drift_every_s``
        (10 s), ``sigma_floor`` ((1e-3, 1e-3, 1e-3) m/s, (1e-4, 1e-4, 1e-4) rad/s: the
        smallest residual std, about a DVL's and a fibre-optic gyro's resolution; without it
        a noise-free simulated log normalises by the model's own tiny errors and the circle's
        approach raised a false stuck-rudder alarm).

    Attributes
    ----------
    alarms : list of Alarm
        Every alarm so far (each kind and channel is raised once).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> det = FaultDetector(learn_s=20.0, init_s=10.0)
    >>> U = np.column_stack([np.full(300, 1500.0), 0.05 * rng.standard_normal((300, 2))])
    >>> NU = 0.01 * rng.standard_normal((300, 6)); NU[:, 0] += 2.0
    >>> NU[250:, 5] = NU[250, 5]                 # the yaw-rate sensor freezes at 25 s
    >>> [(round(a.t, 1), a.kind, a.channel) for a in det.update_block(np.arange(300) * 0.1,
    ...                                                                U, NU)]
    [(25.9, 'sensor_frozen', 'r')]
    >>> det.status["learning"]
    False
    """

    def __init__(self, vehicle=None, *, dt: float = 0.1, learn_s: float = 120.0, seed=None,
                 **tuning):
        unknown = sorted(set(tuning) - set(_DEFAULTS))
        if unknown:
            raise InputError(f"unknown FaultDetector tuning {unknown[0]!r}; known: "
                             f"{', '.join(_DEFAULTS)}")
        tu = {**_DEFAULTS, **tuning}
        self.dt = check_positive("dt", dt)
        self.learn_s = check_positive("learn_s", learn_s)
        for name in ("init_s", "kappa", "gate", "h_min", "h_factor", "dominance", "confirm_s",
                     "drift_every_s", "z_rate", "tail_s"):
            tu[name] = check_positive(name, tu[name])
        lam = float(tu["forgetting"])
        if not 0 < lam <= 1:
            raise InputError(f"forgetting must be in (0, 1], got {tu['forgetting']!r}")
        n_fr = tu["frozen_n"]
        if isinstance(n_fr, bool) or not isinstance(n_fr, int | np.integer) or n_fr < 2:
            raise InputError(f"frozen_n must be an integer >= 2, got {n_fr!r}")
        if tu["init_s"] >= self.learn_s:
            raise InputError(f"init_s={tu['init_s']:g} s must be shorter than "
                             f"learn_s={self.learn_s:g} s")
        self.n_init = int(round(tu["init_s"] / self.dt))
        self.n_learn = int(round(self.learn_s / self.dt))
        if self.n_init < 100:
            raise InputError(f"init_s={tu['init_s']:g} s gives {self.n_init} samples; the "
                             f"lifted model needs at least 100")
        floor = np.asarray(tu["sigma_floor"], dtype=float)
        if floor.shape != (6,) or not np.all(np.isfinite(floor)) or np.any(floor < 0):
            raise InputError(f"sigma_floor must give 6 finite values >= 0 (m/s for u, v, w; "
                             f"rad/s for p, q, r), got {tu['sigma_floor']!r}")
        self.sigma_floor = floor
        self.tuning = tu
        self.seed = seed
        self.vehicle = vehicle
        self.lags = self._lags(vehicle)
        self.alarms: list[Alarm] = []
        self._raised: set[tuple] = set()
        self._U: list = []
        self._Y: list = []
        self._errs: list = []
        self._n = 0
        self._t = math.nan
        self.rls = None
        self.mu = np.zeros(6)
        self.sigma = np.ones(6)
        self.h = math.nan
        self.gp = np.zeros(6)
        self.gm = np.zeros(6)
        self._y_last = None
        self._run = np.zeros(6, dtype=int)        # current run of exact repeats per channel
        self._run_learn = np.zeros(6, dtype=int)  # longest run during learning
        self._frozen: set[int] = set()
        self._gain0 = None
        self.drift: dict = {}
        self._next_drift = math.inf
        self.n_gated = 0
        self.n_excused = 0
        self._ctx_prev = None                     # (psi_ref, z_ref) of the previous sample
        self._excused_until = -math.inf
        self._crossed = math.nan                  # time the CUSUM first crossed h
        self.diagnosis = None                     # the residual alarm (one per run)

    @staticmethod
    def _lags(vehicle):
        if vehicle is None:
            return None
        if isinstance(vehicle, str):
            from auvsid.sim import load_vehicle

            vehicle = load_vehicle(vehicle)
        tc = getattr(vehicle, "time_constants", None)
        if tc is None:
            raise InputError(f"vehicle must be an auvsid.sim.Vehicle or its name, got "
                             f"{type(vehicle).__name__}")
        return tuple(float(v) for v in tc)

    # ------------------------------------------------------------------ per sample
    @property
    def learning(self) -> bool:
        """True during the learning period."""
        return self._n < self.n_learn

    def update(self, t: float, u_cmd, nu_meas, context=None) -> list[Alarm]:
        """Take one sample: the intended commands ``u_cmd`` (3,) [rpm, rad, rad] and the
        measured velocities ``nu_meas`` (6,); returns the new alarms.

        ``context`` (optional): mission control's ``{"waypoint", "z_ref", "mode",
        "fault_flags"}`` of the sample. A planned change of regime — a new waypoint (a turn),
        the depth set point moving faster than ``z_rate`` (m/s), an operator override, a
        mode other than follow/complete — and ``tail_s`` seconds after it are not tested
        (the model only knows the regimes it has learned; the CUSUM holds its value), see
        :func:`planned_change`.
        """
        u = as_vector("u_cmd", u_cmd, 3)
        y = as_vector("nu_meas", nu_meas, 6)
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"t must be a time in seconds, got {t!r}") from None
        return self._step(t, u, y, context)

    def update_block(self, t, U, NU, context=None) -> list[Alarm]:
        """Take samples ``t`` (k,), ``U`` (k, 3), ``NU`` (k, 6) (and ``context``, a dict of
        (k,) arrays); equals a loop of :meth:`update`; returns the new alarms."""
        t = as_vector("t", t)
        U = as_matrix("U", U, 3, min_rows=0)
        NU = as_matrix("NU", NU, 6, min_rows=0)
        if not U.shape[0] == NU.shape[0] == t.shape[0]:
            raise InputError(f"t, U and NU must have the same number of samples, got "
                             f"{t.shape[0]}, {U.shape[0]} and {NU.shape[0]}")
        cols = None
        if context is not None:
            cols = {k: np.asarray(context[k], dtype=float) for k in CONTEXT}
            if any(c.shape != t.shape for c in cols.values()):
                raise InputError("context columns must have one value per sample")
        new = []
        for k in range(t.shape[0]):
            ctx = None if cols is None else {c: float(v[k]) for c, v in cols.items()}
            new += self._step(float(t[k]), U[k], NU[k], ctx)
        return new

    def _excused(self, t: float, ctx) -> bool:
        if ctx is None:
            return False
        try:
            c = tuple(float(ctx[k]) for k in CONTEXT)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"context must give {', '.join(CONTEXT)} as numbers") from None
        prev, self._ctx_prev = self._ctx_prev, c[:2]
        tu = self.tuning
        if planned_change(prev, c, self.dt, tu["z_rate"]):
            self._excused_until = t + tu["tail_s"]
        return t <= self._excused_until

    def _repeats(self, y: np.ndarray) -> None:
        if self._y_last is not None:
            same = y == self._y_last
            self._run = np.where(same, self._run + 1, 0)
        self._y_last = y.copy()

    def _step(self, t: float, u: np.ndarray, y: np.ndarray, ctx=None) -> list[Alarm]:
        from auvsid.auv.recursive import LiftedRLS

        self._t = t
        excused = self._excused(t, ctx)
        self._repeats(y)
        n = self._n
        self._n += 1
        if n < self.n_init:                        # collect the initialisation window
            self._U.append(u.copy())
            self._Y.append(y.copy())
            np.maximum(self._run_learn, self._run, out=self._run_learn)
            if n + 1 == self.n_init:
                from auvsid.auv.lifting import LiftingSpec

                # symmetric ranges: the learning window may hold turns of one sign only
                spec = LiftingSpec(symmetric=True) if self.lags is None else LiftingSpec(
                    lags=self.lags, symmetric=True)
                self.rls = LiftedRLS(spec=spec, forgetting=self.tuning["forgetting"])
                self.rls.initialize(np.array(self._U), np.array(self._Y), dt=self.dt)
                self._U, self._Y = [], []
            return []
        rls = self.rls
        monitoring = n >= self.n_learn
        if monitoring:
            saved = rls.save_estimate()           # θ and S: no d×d product per sample
        rls.update(u, y)
        e = rls.last_error_
        if n < self.n_learn:                       # out-of-sample errors of the learning
            self._errs.append(e.copy())
            np.maximum(self._run_learn, self._run, out=self._run_learn)
            if n + 1 == self.n_learn:
                self._end_learning()
            return []
        new = self._frozen_check(t)
        z = (e - self.mu) / self.sigma             # z_j = (e_j − μ_j)/σ_j
        for j in self._frozen:
            z[j] = 0.0                             # a frozen channel's residual means nothing
        if monitoring and np.max(np.abs(z)) > self.tuning["gate"]:
            rls.restore_estimate(saved)            # abnormal sample: the model does not learn it
            self.n_gated += 1
        if excused:                                # a planned change: not tested
            self.n_excused += 1
        else:
            cusum_step(self.gp, self.gm, z, self.tuning["kappa"])
        stat = np.maximum(self.gp, self.gm)
        if self.diagnosis is None and np.max(stat) > self.h:
            if math.isnan(self._crossed):
                self._crossed = t
            kind, channel, detail = classify(stat, self.h, self.tuning["dominance"])
            # classify (and raise) confirm_s after the first crossing, on the evidence then
            if t - self._crossed >= self.tuning["confirm_s"] - 1e-9:
                new += self._raise(t, kind, channel, float(np.max(stat)), detail)
                self.diagnosis = new[-1]
        if t >= self._next_drift:
            self._update_drift()
            self._next_drift = t + self.tuning["drift_every_s"]
        return new

    def _end_learning(self) -> None:
        E = np.array(self._errs)
        self._errs = []
        self.mu = E.mean(axis=0)
        sd = E.std(axis=0)
        # σ_j ≥ the sensor resolution: on (nearly) noise-free data the residual std is the
        # model's own error only, and any new regime would look like a fault
        sd = np.maximum(sd, self.sigma_floor)
        self.sigma = np.where(sd > 0, sd, 1.0)
        Z = (E - self.mu) / self.sigma
        gp, gm, peak = np.zeros(6), np.zeros(6), 0.0
        for z in Z:                                # the learning period's own CUSUM
            cusum_step(gp, gm, z, self.tuning["kappa"])
            peak = max(peak, float(np.max(gp)), float(np.max(gm)))
        self.learn_peak = peak
        self.h = max(self.tuning["h_min"], self.tuning["h_factor"] * peak)
        self._gain0 = self._gains()
        self._update_drift()
        self._next_drift = self._t + self.tuning["drift_every_s"]

    def _gains(self) -> dict:
        rls = self.rls
        return {"delta_r->r": float(rls.fin_gain(1, 5)), "delta_s->q": float(rls.fin_gain(2, 4))}

    def _update_drift(self) -> None:
        g = self._gains()
        self.drift = {k: {"gain": v, "ratio": v / self._gain0[k] if self._gain0[k] else None}
                      for k, v in g.items()}

    def _frozen_check(self, t: float) -> list[Alarm]:
        new = []
        n_fr = self.tuning["frozen_n"]
        for j in range(6):
            if self._run[j] + 1 >= n_fr and self._run_learn[j] + 1 < 3 and j not in self._frozen:
                self._frozen.add(j)
                self.gp[j] = self.gm[j] = 0.0
                new += self._raise(t, "sensor_frozen", OUTPUTS[j], float(self._run[j] + 1),
                                   f"{OUTPUTS[j]} repeated {self._run[j] + 1} samples exactly")
        return new

    def _raise(self, t, kind, channel, statistic, detail) -> list[Alarm]:
        key = (kind, channel)
        if key in self._raised:
            return []
        self._raised.add(key)
        a = Alarm(t=float(t), kind=kind, channel=channel, statistic=statistic, detail=detail)
        self.alarms.append(a)
        return [a]

    # ------------------------------------------------------------------ reading
    @property
    def status(self) -> dict:
        """JSON-safe state: learning, residual statistics per output, CUSUM values and
        threshold, drift, frozen channels, alarms."""
        stat = np.maximum(self.gp, self.gm)
        return {
            "learning": self.learning,
            "t": None if math.isnan(self._t) else float(self._t),
            "n_samples": int(self._n),
            "learn_s": self.learn_s,
            "outputs": list(OUTPUTS),
            "residual_mean": self.mu.tolist(),
            "residual_std": self.sigma.tolist(),
            "statistics": stat.tolist(),
            "threshold": None if math.isnan(self.h) else float(self.h),
            "kappa": float(self.tuning["kappa"]),
            "drift": self.drift,
            "frozen": [OUTPUTS[j] for j in sorted(self._frozen)],
            "alarms": [a.as_dict() for a in self.alarms],
            "n_gated": int(self.n_gated),
            "n_excused": int(self.n_excused),
            "seed": self.seed if self.seed is None or isinstance(self.seed, int | str)
            else str(self.seed),
        }


def detect_log(log, **kw) -> list[Alarm]:
    """Run a :class:`FaultDetector` over a mission log (offline).

    Uses the control-rate rows (every ``meta["control_dt"]``) of the ``*_intended`` columns
    and ``nu_meas`` (``nu`` when the log has no measurement noise), with the mission-control
    context (:data:`CONTEXT` columns) as a :class:`MissionSession` feeds it; ``kw`` go to
    :class:`FaultDetector` (``dt`` is the log's control period).

    Examples
    --------
    >>> from auvsid.sim import Simulator, load_vehicle
    >>> from auvsid.missions import circle, run_mission
    >>> log = run_mission(Simulator(load_vehicle("remus100-fossen")), circle(), 40.0)
    >>> detect_log(log, learn_s=30.0, init_s=15.0)
    []
    """
    ex = getattr(log, "extra", None) or {}
    need = ("n_intended", "delta_r_intended", "delta_s_intended")
    if any(k not in ex for k in need):
        raise InputError("detect_log needs a mission log with the *_intended columns "
                         "(auvsid.missions.run_mission)")
    t = np.asarray(log.t, dtype=float)
    h = float(log.meta.get("control_dt", kw.get("dt", 0.1)))
    every = max(1, int(round(h / (t[1] - t[0])))) if t.shape[0] > 1 else 1
    rows = np.arange(0, t.shape[0], every)
    U = np.column_stack([np.asarray(ex[k], dtype=float) for k in need])[rows]
    nu = log.nu_meas if getattr(log, "nu_meas", None) is not None else log.nu
    kw.setdefault("dt", h)
    if "vehicle" not in kw and "vehicle" in log.meta:
        kw["vehicle"] = log.meta["vehicle"]
    det = FaultDetector(**kw)
    ctx = {k: np.asarray(ex[k], dtype=float)[rows] for k in CONTEXT} if all(
        k in ex for k in CONTEXT) else None
    return det.update_block(t[rows], U, np.asarray(nu, dtype=float)[rows], ctx)


#: Measurement noise of the diagnosis study (std): DVL-like 0.02 m/s on u, v, w and
#: gyro-like 0.002 rad/s on p, q, r; 5 rpm and 0.002 rad on the measured actuators (the
#: noisy closed-loop level of tests/test_missions_circle.py).
STUDY_NOISE = {"input_std": (5.0, 0.002, 0.002),
               "output_std": (0.02, 0.02, 0.02, 0.002, 0.002, 0.002)}


def draw_stuck_fin(rng, channel: str, window=(150.0, 360.0), angle_deg=(3.0, 10.0)):
    """A stuck-fin fault drawn from ``rng``: onset t ~ U(window) (s), stuck angle
    ±U(angle_deg) degrees (random sign), as an :class:`ActuatorStuck`.

    The angle is absolute: on the settled circle the rudder's command is 0.1° ± 1.2° and the
    stern plane's 0° ± 8.5° (noise-driven), so the fin is held at least ~2° off what the
    autopilot asks (a fin stuck where it already is cannot be seen until the command moves).

    >>> f = draw_stuck_fin(np.random.default_rng(0), "delta_r")
    >>> f.channel, 150.0 <= f.t <= 360.0, 3.0 <= abs(math.degrees(f.value)) <= 10.0
    ('delta_r', True, True)
    """
    from auvsid.missions.events import ActuatorStuck

    t = float(rng.uniform(*window))
    sign = float(rng.choice([-1.0, 1.0]))
    ang = sign * float(rng.uniform(*angle_deg))
    return ActuatorStuck(channel, t=t, value=math.radians(ang))


def fault_trial(seed: int, fault=None, *, duration: float = 400.0, vehicle="remus100-fossen",
                noise=None, sim_dt: float = 0.05, mission=None, **kw) -> dict:
    """One diagnosis trial: the circle mission (:func:`auvsid.missions.circle`, or
    ``mission``) with
    measurement noise (default :data:`STUDY_NOISE`, noise seed ``seed``), actuator position
    monitoring off, ``fault`` injected (or none), simulated with RK4 at ``sim_dt`` (0.05 s:
    the autopilots' 0.1 s period is two steps), then :func:`detect_log` (``kw``).

    Returns ``onset`` (s or None), ``alarms`` (dicts), ``first`` (the first alarm at or
    after the onset, or the first of a fault-free run), ``delay`` (s, first - onset) and
    ``false`` (alarms before the onset, or any alarm of a fault-free run).

    Examples
    --------
    >>> r = fault_trial(0, duration=50.0, learn_s=30.0, init_s=15.0)
    >>> r["alarms"], r["false"]
    ([], 0)
    """
    from auvsid.missions.plan import circle
    from auvsid.missions.runner import run_mission
    from auvsid.sim import NoiseSpec, Simulator, load_vehicle

    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    nz = NoiseSpec(**(STUDY_NOISE if noise is None else noise))
    plan = circle() if mission is None else mission
    log = run_mission(Simulator(veh, dt=sim_dt), plan, duration, noise=nz, seed=seed,
                      faults=() if fault is None else [fault], monitor_actuators=False)
    alarms = [a.as_dict() for a in detect_log(log, **kw)]
    onset = None if fault is None else float(fault.t)
    if onset is None:
        return {"onset": None, "alarms": alarms, "first": alarms[0] if alarms else None,
                "delay": None, "false": len(alarms)}
    after = [a for a in alarms if a["t"] >= onset]
    first = after[0] if after else None
    return {"onset": onset, "alarms": alarms, "first": first,
            "delay": None if first is None else round(first["t"] - onset, 6),
            "false": len(alarms) - len(after)}
