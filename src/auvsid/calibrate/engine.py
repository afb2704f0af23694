"""Output-error calibration of a vehicle file's coefficients through the simulator.

The model is the simulator itself (:func:`auvsid.sim.integrate.simulate`, the vehicle's
kernel parameters rebuilt from the coefficients by the loader,
:func:`auvsid.sim.coefficients.with_coefficients`). The criterion is the output error of
free runs: for every log, the measured channels minus the simulated ones, each channel
divided by its noise level (:func:`auvsid.calibrate.identifiability.noise_levels`),
minimised by :func:`scipy.optimize.least_squares` (trust-region reflective) over

- z (p,): the free coefficients as theta = theta_prior + s z, s = |theta_prior| (the
  parameter scaling of Dennis & Schnabel 1983, §7.1; each coefficient keeps its sign);
- per log, the initial state (body velocity, roll and pitch, the measured pose channels,
  and the actuator states unless the log holds them exactly) and, optionally, a constant
  horizontal current (c_N, c_E) (nuisance).

A prior block prior_weight * z is appended in a first fit (a Gaussian prior of relative
standard deviation 1 / prior_weight on every free coefficient, which keeps the problem well
posed); the directions the data do not determine at its optimum are then held at the prior
exactly and the determined ones refitted on the data alone, without the prior
(``docs/theory/calibration.md``).
"""

from __future__ import annotations

import math
import time

import numpy as np

from auvsid._validation import InputError
from auvsid.calibrate.identifiability import (
    identifiability,
    noise_levels,
    project_out,
    select_free,
    suggest_manoeuvre,
)
from auvsid.calibrate.logs import (
    STATE_NAMES,
    CalLog,
    actuator_names,
    as_cal_logs,
    is_ship,
    load_prior,
)

__all__ = ["CalibrationProblem", "ShipCalibrationProblem", "calibrate", "default_candidates",
           "shooting_windows", "start_targets"]

#: integration step the default number of substeps aims at (s): the shipped vehicles'
#: simulators run at 0.02 s
_H_TARGET = 0.02
#: scale of the initial-state nuisance parameters: m/s, rad/s, rad for the velocities and
#: angles, m for positions; and of the current (m/s)
_X0_SCALE = np.r_[np.full(3, 0.1), np.full(3, 0.01), np.full(6, 0.01)]
_CUR_SCALE = 0.1
#: nuisance initial-state components always estimated (body velocity, roll, pitch)
_ALWAYS_X0 = ("phi", "theta", "u", "v", "w", "p", "q", "r")
#: coefficient name prefixes/patterns that are geometry, environment or rigid body, not
#: candidates of ``free=None``
_NOT_CANDIDATE = ("environment.", "rigid_body.", ".position[", ".area", ".diameter",
                  ".length", ".draft", ".planform_factor", ".J_max", ".torque_scale",
                  "speed_fade", ".map.thrust_N[", ".map.command[")
_FD_STEP = 1e-6
#: bounds of the options (a prior weight beyond it freezes every coefficient at the prior;
#: more evaluations or substeps than these are a mistyped number, not a calibration)
_MAX_PRIOR_WEIGHT = 1e6
_MAX_NFEV = 100_000
_MAX_SUBSTEPS = 1000
#: the start's short windows (``start="shooting"`` or a model's prediction): their length (s)
#: and the most windows over all logs (evenly spread), which bounds the start's nuisance count
_START_WINDOW_S = 1.0
_START_MAX_WINDOWS = 60
#: the longest start window accepted (s): longer is a mistyped number, not a window
_MAX_START_WINDOW_S = 86400.0
#: most residual evaluations of the start's fit (it only has to find the basin)
_START_MAX_NFEV = 40
#: samples of measured data a start model's free run begins from (``y_init``)
_START_INIT = 50
#: sensor group of each state channel (one noise floor per group)
_GROUP = {"x": "position", "y": "position", "z": "position", "phi": "angle", "theta": "angle",
          "psi": "angle", "u": "linear", "v": "linear", "w": "linear", "p": "angular",
          "q": "angular", "r": "angular"}


def _log_noise_levels(lg: CalLog) -> np.ndarray:
    """The noise level of each measured channel of a log (one floor per sensor group)."""
    return noise_levels(lg.y, [_GROUP[c] for c in lg.channels])


def default_candidates(vehicle) -> list[str]:
    """The coefficients ``free=None`` considers: hydrodynamic (added mass, damping,
    hydrodynamic derivatives, hull lift and drag, cross-flow drag) and actuator (fin lift
    and drag, thrust and torque map constants, lags) coefficients with a nonzero prior
    value; geometry, environment and rigid-body numbers, and the points of a tabulated
    thrust map (its commands and thrusts, dozens per thruster; name them in ``free`` to
    estimate them), are left at the prior."""
    from auvsid.sim.coefficients import coefficient_names, coefficient_values

    names = coefficient_names(vehicle)
    vals = coefficient_values(vehicle, names)
    return [n for n, v in zip(names, vals, strict=True)
            if v != 0.0 and not any(k in n for k in _NOT_CANDIDATE)]


def _substeps(lg: CalLog, substeps, t_min: float) -> int:
    """Integration steps per sample: given, else the simulator's own step for a simulator
    log (the same discrete map that wrote it), else the sample step over 0.02 s and at
    least enough that the step is no longer than the fastest actuator's time constant
    ``t_min`` (the explicit integrators' stability on the lag)."""
    if substeps is None:
        if lg.h_sim is not None:
            return max(1, int(round(lg.dt / lg.h_sim)))
        return max(1, int(round(lg.dt / _H_TARGET)), int(math.ceil(lg.dt / t_min - 1e-9)))
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) or substeps < 1:
        raise InputError(f"substeps must be a positive integer, got {substeps!r}")
    return int(substeps)


class CalibrationProblem:
    """The residuals and Jacobians of one calibration (thin: holds the data and layout).

    Parameters
    ----------
    prior : Vehicle
    names : list of str
        Free coefficients.
    logs : list of CalLog
    initial_state : {"estimate", "measured"}
    current : bool
    prior_weight : float
    substeps : int or None
    integrator : {"rk4", "euler"}
    scale : ndarray (p,), optional
        The coefficients' scale s in theta = theta_prior + s z (default |theta_prior|; a
        start's estimate |theta_start| when the prior is far off, so that the scaled
        Jacobian measures each coefficient's information relative to its own magnitude).
    """

    def __init__(self, prior, names, logs: list[CalLog], *, initial_state="estimate",
                 current=False, prior_weight=0.1, substeps=None, integrator="rk4",
                 scale=None):
        from auvsid.sim.coefficients import coefficient_values
        from auvsid.sim.integrate import EULER, RK4

        self.prior = prior
        self.names = list(names)
        self.logs = logs
        self.theta0 = coefficient_values(prior, self.names)
        self.scale = np.where(self.theta0 != 0.0, np.abs(self.theta0), 1.0)
        if scale is not None:
            sc = np.abs(np.asarray(scale, dtype=float))
            self.scale = np.where(np.isfinite(sc) & (sc > 0), sc, self.scale)
        self.p = len(self.names)
        self.prior_weight = float(prior_weight)
        self.method = {"rk4": RK4, "euler": EULER}[integrator]
        self.current = bool(current)
        self.sigma = [_log_noise_levels(lg) for lg in logs]
        t_min, ranges = self._actuator_layout(prior)
        self.substeps = [_substeps(lg, substeps, t_min) for lg in logs]
        self.n_act = len(ranges)
        # nuisance layout per log: (x0 state indices, has current)
        # scale of each initial-state component: the rigid-body states', then 1 % of each
        # actuator's range
        self.x0_scale = np.r_[_X0_SCALE, [0.01 * max(abs(lo), abs(hi), 1e-12)
                                          for lo, hi in ranges]]
        self.state_names = (*STATE_NAMES, *(f"act.{a}" for a in actuator_names(prior)))
        self.x0_idx = []
        for lg in logs:
            if initial_state == "measured":
                self.x0_idx.append(np.zeros(0, dtype=int))
                continue
            want = set(self.always_x0) | set(lg.channels)
            ix = [i for i, c in enumerate(STATE_NAMES) if c in want]
            if not lg.act0_known:  # actuator states measured or guessed: estimated too
                ix += [12 + a for a in self.actuator_states]
            self.x0_idx.append(np.array(ix, dtype=int))
        self.offsets = []
        k = self.p
        for ix in self.x0_idx:
            nc = 2 if self.current else 0
            self.offsets.append((k, k + ix.size, k + ix.size + nc))
            k += ix.size + nc
        self.n_params = k
        self.rows = [len(lg) * lg.y.shape[1] for lg in logs]
        self.n_data = int(sum(self.rows))
        self._cache_key = None
        self._vehicle_cache = (None, None)

    #: initial-state components always estimated, and the actuators that have a state
    always_x0 = _ALWAYS_X0

    @property
    def actuator_states(self) -> range:
        return range(self.n_act)

    @staticmethod
    def _actuator_layout(prior):
        """(fastest actuator time constant, [(lower, upper)] per actuator)."""
        t_min = min((a.time_constant for a in prior.actuators), default=math.inf)
        return t_min, [(a.lower, a.upper) for a in prior.actuators]

    # ------------------------------------------------------------------ parameters
    def theta(self, z) -> np.ndarray:
        """Coefficient values theta = theta_prior + s z (p,)."""
        return self.theta0 + self.scale * np.asarray(z[: self.p])

    def vehicle(self, z):
        """The vehicle with the coefficients of z (the loader rebuilds it)."""
        from auvsid.sim.coefficients import with_coefficients

        th = self.theta(z)
        key = th.tobytes()
        if self._vehicle_cache[0] == key:
            return self._vehicle_cache[1]
        v = with_coefficients(self.prior, dict(zip(self.names, th.tolist(), strict=True)))
        self._vehicle_cache = (key, v)
        return v

    def bounds(self):
        """Sign-keeping bounds on z (each coefficient stays on its prior's side of 0 with
        1 % of its magnitude to spare); nuisance unbounded."""
        lo = np.full(self.n_params, -np.inf)
        hi = np.full(self.n_params, np.inf)
        pos = self.theta0 > 0
        neg = self.theta0 < 0
        r = np.abs(self.theta0) / self.scale  # 1 unless a start rescaled z
        lo[: self.p][pos] = -0.99 * r[pos]
        hi[: self.p][neg] = 0.99 * r[neg]
        return lo, hi

    def x0_and_current(self, z, i):
        """Initial full state (12 + n_act,) and current [V_c, beta_c] of log i."""
        lg = self.logs[i]
        a, b, c = self.offsets[i]
        x = np.empty(12 + self.n_act)
        x[:12] = lg.x0
        x[12:] = lg.act0
        ix = self.x0_idx[i]
        x[ix] += self.x0_scale[ix] * np.asarray(z[a:b])
        cur = np.zeros(2)
        if self.current:
            cn, ce = _CUR_SCALE * np.asarray(z[b:c])
            cur[:] = math.hypot(cn, ce), math.atan2(ce, cn)
        return x, cur

    def current_north_east(self, z, i) -> np.ndarray:
        """The current (c_N, c_E) of log i, m/s (zero without ``current``)."""
        _, b, c = self.offsets[i]
        return _CUR_SCALE * np.asarray(z[b:c]) if self.current else np.zeros(2)

    # ------------------------------------------------------------------ simulation
    def simulate_log(self, params, x0, cur, i):
        """Simulated measured channels (N, l) of log i (NaN rows if the run diverges)."""
        from auvsid.sim.integrate import simulate

        lg = self.logs[i]
        S = self.substeps[i]
        cmds = np.repeat(lg.cmds, S, axis=0) if S > 1 else lg.cmds
        n = cmds.shape[0]
        eta, nu, ua = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, self.n_act))
        curp = np.empty((n, 2))
        curp[:] = cur
        simulate(params, self.method, lg.dt / S, x0, cmds, curp, np.zeros((n, 6)), eta, nu, ua)
        st = np.concatenate([eta[::S], nu[::S]], axis=1)
        return st[:, lg.idx]

    def residual_log(self, params, z, i):
        x0, cur = self.x0_and_current(z, i)
        ys = self.simulate_log(params, x0, cur, i)
        lg = self.logs[i]
        return ((ys - lg.y) / self.sigma[i]).reshape(-1)

    def data_residuals(self, z) -> np.ndarray:
        """The noise-scaled output errors of every log, stacked (n_data,)."""
        try:
            params = self.vehicle(z).params
        except InputError:
            return np.full(self.n_data, 1e6)
        r = np.concatenate([self.residual_log(params, z, i) for i in range(len(self.logs))])
        if not np.all(np.isfinite(r)):
            return np.full(self.n_data, 1e6)
        return r

    def residuals(self, z) -> np.ndarray:
        """Data residuals and the prior block prior_weight * z_coef."""
        return np.r_[self.data_residuals(z), self.prior_weight * np.asarray(z[: self.p])]

    # ------------------------------------------------------------------ Jacobians
    def _prior_rows(self):
        P = np.zeros((self.p, self.n_params))
        P[:, : self.p] = self.prior_weight * np.eye(self.p)
        return P

    def jacobian_fd(self, z) -> np.ndarray:
        """Forward differences through the simulator: one rebuilt vehicle per coefficient
        (all logs simulated), one run of its own log per nuisance parameter."""
        z = np.asarray(z, dtype=float)
        base_params = self.vehicle(z).params
        r0 = [self.residual_log(base_params, z, i) for i in range(len(self.logs))]
        J = np.zeros((self.n_data, self.n_params))
        starts = np.r_[0, np.cumsum(self.rows)]
        for j in range(self.p):
            zj = z.copy()
            h = _FD_STEP * max(1.0, abs(z[j]))
            zj[j] += h
            try:
                pj = self.vehicle(zj).params
            except InputError:
                zj[j] = z[j] - h
                h = -h
                pj = self.vehicle(zj).params
            for i in range(len(self.logs)):
                J[starts[i]:starts[i + 1], j] = (self.residual_log(pj, zj, i) - r0[i]) / h
        for i in range(len(self.logs)):
            a, _, c = self.offsets[i]
            for j in range(a, c):
                zj = z.copy()
                h = _FD_STEP * max(1.0, abs(z[j]))
                zj[j] += h
                J[starts[i]:starts[i + 1], j] = (self.residual_log(base_params, zj, i)
                                                 - r0[i]) / h
        self.vehicle(z)
        return np.vstack([J, self._prior_rows()])

    def jacobian_exact(self, z) -> np.ndarray:
        """Forward sensitivities of the simulator's discrete map
        (:func:`auvsid.sim.sensitivity.simulate_sensitivity`) along the coefficients'
        kernel-parameter directions dp/dtheta (:func:`auvsid.sim.sensitivity.parameter_directions`)
        and the nuisance directions."""
        from auvsid.sim.sensitivity import parameter_directions, simulate_sensitivity

        z = np.asarray(z, dtype=float)
        veh = self.vehicle(z)
        params = veh.params
        dp = parameter_directions(veh, self.names) * self.scale[None, :]
        J = np.zeros((self.n_data, self.n_params))
        starts = np.r_[0, np.cumsum(self.rows)]
        nx = 12 + self.n_act
        for i, lg in enumerate(self.logs):
            a, b, c = self.offsets[i]
            x0, cur = self.x0_and_current(z, i)
            k = self.p + (c - a)
            dpk = np.zeros((params.shape[0], k))
            dpk[:, : self.p] = dp
            dx0 = np.zeros((nx, k))
            ix = self.x0_idx[i]
            for m, si in enumerate(ix):
                dx0[si, self.p + m] = self.x0_scale[si]
            kwargs = {}
            if self.current:
                dcur = np.zeros((2, k))
                dcur[0, self.p + ix.size] = _CUR_SCALE
                dcur[1, self.p + ix.size + 1] = _CUR_SCALE
                cn, ce = _CUR_SCALE * z[b:c]
                kwargs = {"current": np.array([cn, ce]), "dcurrent": dcur}
            _, Sx = simulate_sensitivity(params, dpk, x0, dx0, lg.cmds, lg.dt,
                                         substeps=self.substeps[i], method=self.method,
                                         **kwargs)
            Sy = Sx[:, lg.idx, :] / self.sigma[i][None, :, None]  # (N, l, k)
            Sy = Sy.reshape(-1, k)
            J[starts[i]:starts[i + 1], : self.p] = Sy[:, : self.p]
            J[starts[i]:starts[i + 1], a:c] = Sy[:, self.p:]
        return np.vstack([J, self._prior_rows()])

    def coefficient_block(self, Jd):
        """Split a data Jacobian into coefficient and nuisance columns."""
        return Jd[:, : self.p], Jd[:, self.p:]


class ShipCalibrationProblem(CalibrationProblem):
    """A calibration problem of a 3-DOF MMG ship (:mod:`auvsid.sim.mmg`): the same
    criterion, the ship's kernel (:func:`auvsid.sim.mmg.mmg_simulate`, RK4 with the rate-limited
    rudder) and its states [x, y, psi, u, v_m, r, delta] in the 6-DOF layout's places; the
    Jacobian by forward differences (the MMG kernel has no forward sensitivities)."""

    always_x0 = ("u", "v", "r")

    @property
    def actuator_states(self) -> range:
        return range(1)  # the rudder angle; the propeller rate has no state

    @staticmethod
    def _actuator_layout(prior):
        # the steering gear is a rate limit, not a lag: no step bound from it
        return math.inf, [(-prior.delta_max, prior.delta_max), (0.0, 1.0)]

    def simulate_log(self, params, x0, cur, i):
        """Simulated measured channels (N, l) of log i (NaN rows if the run diverges)."""
        from auvsid.sim.mmg import mmg_simulate

        lg = self.logs[i]
        S = self.substeps[i]
        cmds = np.ascontiguousarray(np.repeat(lg.cmds, S, axis=0) if S > 1 else lg.cmds)
        n = cmds.shape[0]
        states, rudder = np.empty((n, 6)), np.empty(n)
        x7 = np.array([x0[0], x0[1], x0[5], x0[6], x0[7], x0[11], x0[12]])
        mmg_simulate(params, lg.dt / S, x7, cmds, states, rudder)
        st = np.zeros((len(lg), 12))
        st[:, [0, 1, 5, 6, 7, 11]] = states[::S]
        return st[:, lg.idx]

    def jacobian_exact(self, z) -> np.ndarray:
        raise InputError("an MMG ship has no exact sensitivities: use jacobian='fd'")


def _check_names(vehicle, free):
    from auvsid.sim.coefficients import coefficient_values

    if isinstance(free, str):
        free = [free]
    names = list(free)
    if not names:
        raise InputError("free is empty: name at least one coefficient (or free=None)")
    seen = set()
    for n in names:
        if not isinstance(n, str):
            raise InputError(f"free must list coefficient names (str), got {n!r}")
        if n in seen:
            raise InputError(f"free names {n!r} twice")
        seen.add(n)
    coefficient_values(vehicle, names)  # unknown name -> InputError with close matches
    return names


def _fin_dofs(vehicle) -> dict:
    """Actuator name -> the rotational DOF its force mainly drives (for suggestions)."""
    out = {}
    for a in getattr(vehicle, "actuators", ()):
        ax = getattr(a, "axis", None)
        if a.kind == "fin" and ax is not None:
            k = int(np.argmax(np.abs(ax)))
            out[a.name] = {2: 5, 1: 4, 0: 3}[k]
    return out


def _solve(problem, z0, jac, loss, max_nfev, ftol):
    from scipy.optimize import least_squares

    lo, hi = problem.bounds()
    z0 = np.clip(z0, lo + 1e-12, hi - 1e-12)
    return least_squares(problem.residuals, z0, jac=jac, bounds=(lo, hi), method="trf",
                         x_scale=1.0, loss=loss, f_scale=1.0, max_nfev=max_nfev,
                         ftol=ftol, xtol=ftol, gtol=ftol)


def _across_bounds(z, lo, hi) -> bool:
    """Whether a coefficient of z lies across its sign bound (beyond rounding)."""
    return bool(np.any(z < lo - 1e-9) or np.any(z > hi + 1e-9))


def _solve_determined(problem, zhat, jac, loss, max_nfev, ftol, t_hold=None):
    """Second stage: the undetermined directions V_0 of the first optimum held at the prior,
    z = V_d a + h (+ nuisance), a and the nuisance refitted on the data alone.

    h = (1 - t) V_0 V_0^T z_1 with t = 1 (held exactly at the prior) unless the loader
    refuses that vehicle (a mass matrix that would not be positive definite, ...): then the
    largest of t = 1/2, 1/4, ..., 0 it accepts (at most ``t_hold`` when given). A step that
    takes a coefficient across its sign bound is refused like a vehicle the loader refuses.

    Returns (z, result, V_d, t); with every direction determined V_d = I (the data fit
    without the prior)."""
    from scipy.optimize import least_squares

    Jd = jac(zhat)[: problem.n_data]
    Jc, Jn = problem.coefficient_block(Jd)
    ana = identifiability(project_out(Jc, Jn), problem.names)
    Vd = (np.eye(problem.p) if ana["determined"].all()
          else ana["V"][:, ana["determined"]])
    p, d = problem.p, Vd.shape[1]
    held = zhat[:p] - Vd @ (Vd.T @ zhat[:p])
    lo, hi = problem.bounds()
    t_used = 0.0
    for t in (1.0, 0.5, 0.25, 0.125, 0.0625, 0.0):
        z_try = zhat.copy()
        z_try[:p] -= t * held
        if t > 0 and _across_bounds(z_try[:p], lo[:p], hi[:p]):
            continue  # a coefficient across its sign bound: refused like the loader's refusal
        try:
            problem.vehicle(z_try)
        except InputError:
            continue
        t_used = t
        break
    if t_hold is not None:
        t_used = min(t_used, float(t_hold))
    h = (1.0 - t_used) * held

    def full(a):
        return np.r_[Vd @ a[:d] + h, a[d:]]

    def fun(a):
        z = full(a)
        if _across_bounds(z[:p], lo[:p], hi[:p]):
            # a coefficient across its sign bound (a negative damping or thrust
            # coefficient): refused like a vehicle the loader refuses
            return np.full(problem.n_data, 1e6)
        return problem.data_residuals(z)

    def jac_a(a):
        J = jac(full(a))[: problem.n_data]
        return np.hstack([J[:, :p] @ Vd, J[:, p:]])

    a0 = np.r_[Vd.T @ zhat[:p], zhat[p:]]
    bounds = (-np.inf, np.inf)
    if d == p:  # every direction determined: a = z, and z keeps the first fit's sign bounds
        a0 = np.clip(a0, lo + 1e-12, hi - 1e-12)
        bounds = (lo, hi)
    res = least_squares(fun, a0, jac=jac_a, bounds=bounds, method="trf", x_scale=1.0,
                        loss=loss, f_scale=1.0, max_nfev=max_nfev, ftol=ftol, xtol=ftol,
                        gtol=ftol)
    return full(res.x), res, Vd, t_used


def _start_kind_error(got: str) -> str:
    return ("start must be 'prior', 'shooting', a fitted model or a list of predicted "
            f"outputs, got {got}")


def start_targets(start, logs: list[CalLog]) -> list[np.ndarray] | None:
    """The channels the start's windows are fitted to: None (the measured ones) for
    ``start="shooting"``, else one (N_i, l) array per log: the arrays given, or the free run
    of the model given (``model.simulate(cmds, y_init=y[:n])``, from the log's first
    ``n = min(50, N/4)`` measured samples; the model fitted on the logs' commands, in the
    vehicle's actuator order, and on their measured channels).

    Raises
    ------
    InputError
        Another kind of start, a count or shape that does not match the logs, NaN, or a
        model whose free run fails (the log named)."""
    if isinstance(start, str):
        if start == "shooting":
            return None
        raise InputError(_start_kind_error(repr(start)))
    if hasattr(start, "simulate") and callable(start.simulate):
        out = []
        for lg in logs:
            n0 = max(1, min(_START_INIT, len(lg) // 4))
            try:
                yp = start.simulate(lg.cmds, y_init=lg.y[:n0])
            except Exception as exc:  # the model's own error, named with the log
                raise InputError(f"start: the model's free run of {lg.name} failed "
                                 f"({type(exc).__name__}: {exc})") from None
            out.append(yp)
        what = "the start model's free run"
    else:
        try:
            out = list(start)
        except TypeError:
            raise InputError(_start_kind_error(type(start).__name__)) from None
        what = "start"
        if len(out) != len(logs):
            raise InputError(f"start gives {len(out)} predicted output arrays for "
                             f"{len(logs)} logs")
    res = []
    for lg, yp in zip(logs, out, strict=True):
        a = np.asarray(yp, dtype=float)
        if a.ndim == 1 and lg.y.shape[1] == 1:
            a = a[:, None]
        if a.shape != lg.y.shape:
            raise InputError(f"{what} of {lg.name} has shape {a.shape}, the log's measured "
                             f"channels ({', '.join(lg.channels)}) {lg.y.shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"{what} of {lg.name} contains NaN or inf (a free run that "
                             "diverged?)")
        res.append(a)
    return res


def shooting_windows(logs: list[CalLog], targets=None, window_s: float = _START_WINDOW_S,
                     max_windows: int = _START_MAX_WINDOWS) -> tuple[list[CalLog], list]:
    """Cut the logs into short windows of ``window_s`` seconds for the start's fit
    (multiple shooting: Bock & Plitt 1984; Ribeiro, Tiels, Umenberger, Schön & Aguirre 2020,
    "On the smoothness of nonlinear system identification", Automatica 121, 109158): each
    window is a log of its own, started at its first target sample, so that a run of a poor
    prior cannot drift far from the data before the window ends.

    Parameters
    ----------
    logs : list of CalLog
    targets : list of ndarray (N_i, l), optional
        The channels to fit (a model's prediction); default the measured ones.
    window_s : float
        Window length (s); at least 5 samples.
    max_windows : int
        The most windows over all logs, taken evenly spread when there are more.

    Returns
    -------
    windows : list of CalLog
        Commands, targets and the first target sample as the start state (the states the
        log does not measure from its first sample; the actuator states from the window's
        first command, estimated with the initial state).
    parents : list of int
        The log of each window.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.sim import Simulator
    >>> from auvsid.calibrate.logs import as_cal_logs, load_prior
    >>> log = Simulator("remus100-fossen", dt=0.05).run(np.tile([1200.0, 0.1, 0.0], (100, 1)))
    >>> logs = as_cal_logs(log, load_prior("remus100-fossen"))
    >>> wins, parents = shooting_windows(logs, window_s=1.0)
    >>> len(wins), wins[1].name, len(wins[1])
    (5, 'log0[20:40]', 20)
    """
    cands = []
    for i, lg in enumerate(logs):
        w = max(5, int(round(window_s / lg.dt)))
        n = len(lg)
        if n < w:
            cands.append((i, 0, n))
            continue
        cands.extend((i, k0, k0 + w) for k0 in range(0, n - w + 1, w))
    if len(cands) > max_windows:
        keep = np.unique(np.round(np.linspace(0, len(cands) - 1, max_windows)).astype(int))
        cands = [cands[j] for j in keep]
    wins, parents = [], []
    for i, a, b in cands:
        lg = logs[i]
        y = (lg.y if targets is None else targets[i])[a:b]
        x0 = lg.x0.copy()
        x0[lg.idx] = y[0]
        first = a == 0
        wins.append(CalLog(f"{lg.name}[{a}:{b}]", lg.dt, np.ascontiguousarray(lg.cmds[a:b]),
                           np.ascontiguousarray(y), lg.channels, lg.idx,
                           lg.act0.copy() if first else lg.cmds[a].copy(), x0,
                           lg.act0_known and first, {}, lg.h_sim))
        parents.append(i)
    return wins, parents


def _start_problem(Problem, vehicle, names, full_problem_sigma, wins, parents, **kw):
    """The start's problem on the windows, each window's channels scaled by its log's noise
    levels (a short window's own would not be a noise level)."""
    sp = Problem(vehicle, names, wins, **kw)
    sp.sigma = [full_problem_sigma[j] for j in parents]
    return sp


_LOSSES = ("linear", "soft_l1", "huber")


def calibrate(logs, prior="remus100-fossen", free=None, *, outputs=None,
              initial_state="estimate", current=False, loss="linear", prior_weight=0.1,
              jacobian="exact", max_nfev=100, substeps=None, integrator="rk4", ftol=1e-10,
              log_names=None, start="prior", start_window=_START_WINDOW_S):
    """Calibrate a vehicle file's coefficients from logs (output error through the simulator).

    Parameters
    ----------
    logs : Log, IOData or list of them
        Simulator logs (:mod:`auvsid.sim`) or records read by :func:`auvsid.io.read_log`.
        The commands are the log's command channels matched to the prior's actuators by
        name (``cmd_NAME`` or ``NAME_cmd``); the measured channels are the vehicle's
        states by name (``u v w p q r``, ``x y z phi theta psi``).
    prior : Vehicle, str or path
        The vehicle file to start from (a shipped name or a TOML path); every coefficient
        not freed keeps its value.
    free : None or list of str
        Dotted coefficient names (:func:`auvsid.sim.coefficients.coefficient_names`) to
        estimate. None: the identifiable subset of :func:`default_candidates`, chosen by
        column-pivoted QR of the scaled Jacobian at the prior.
    outputs : list of str, optional
        Measured channels to fit (default every body velocity the logs have).
    initial_state : {"estimate", "measured"}
        Estimate each log's initial body velocity, roll, pitch and measured pose channels
        (and its actuator states, unless the log holds them exactly: a simulator log
        without input noise) as nuisance parameters (default), or take them from the first
        measured sample (the actuators from the first applied value, else the first
        command).
    current : bool
        Estimate a constant horizontal current (north, east) per log.
    loss : {"linear", "soft_l1", "huber"}
        Robust loss of :func:`scipy.optimize.least_squares` on the noise-scaled residuals
        (outliers beyond about one noise level are down-weighted).
    prior_weight : float
        Weight w >= 0 of the prior block w z of the first fit: a prior of relative standard
        deviation 1/w on every free coefficient. The directions the logs do not determine
        are then held at the prior exactly (and reported with that prior's sigma); the
        determined ones are refitted without it.
    jacobian : {"exact", "fd"}
        Forward sensitivities of the simulator (:mod:`auvsid.sim.sensitivity`) or forward
        differences through it.
    max_nfev : int
        Most residual evaluations of the optimiser.
    substeps : int, optional
        Integration steps per log sample (default: a simulator log's own integration step,
        else the log step over 0.02 s, and at least enough for a step no longer than the
        fastest actuator's time constant).
    integrator : {"rk4", "euler"}
        The simulator's integrator.
    ftol : float
        Tolerances (ftol, xtol, gtol) of the optimiser.
    log_names : list of str, optional
        A name per log for the fits and the provenance (default ``log0``, ``log1``, ...).
    start : "prior", "shooting", a fitted model, or list of ndarray (N_i, l)
        Where the output-error fit starts. "prior": at the prior. Where the prior is poor
        (its free run leaves the data or diverges, and the fit cannot move), a first fit on
        short windows of the logs (multiple shooting, :func:`shooting_windows`), each
        started at its first sample, gives the start: of the measured channels
        ("shooting"), or of a model's prediction of them -- a model identified on the same
        logs (a subspace model from :func:`auvsid.identify` or the AUV-aware model of
        :mod:`auvsid.auv`, fitted on the logs' commands in the vehicle's actuator order and
        on the measured channels, run free from each log's first measured samples), or the
        predicted channels themselves, one array per log. The prediction is smooth where
        the data are noisy; the final fit is on the measured data either way.
    start_window : float
        The start's window length (s; at least 5 samples; at most 60 windows over all logs,
        evenly spread).

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        An unknown coefficient name (named, with its close matches), a log without the
        prior's actuators (named), a free set the data cannot determine at all, or a bad
        option. Nothing is written.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.sim import Simulator
    >>> from auvsid.calibrate import calibrate
    >>> cmd = np.tile([1200.0, 0.1, 0.0], (1000, 1)); cmd[500:, 1] = -0.1
    >>> log = Simulator("remus100-fossen", dt=0.05).run(cmd)
    >>> cal = calibrate(log, "remus100-fossen", ["damping.linear[5]"], jacobian="fd")
    >>> bool(cal.identifiable["damping.linear[5]"])
    True
    """
    from auvsid._threads import single_threaded_blas

    # the factorisations are small and many: BLAS single-threaded (docs/conventions.md)
    with single_threaded_blas():
        return _calibrate(logs, prior, free, outputs=outputs, initial_state=initial_state,
                          current=current, loss=loss, prior_weight=prior_weight,
                          jacobian=jacobian, max_nfev=max_nfev, substeps=substeps,
                          integrator=integrator, ftol=ftol, log_names=log_names, start=start,
                          start_window=start_window)


def _calibrate(logs, prior, free, *, outputs, initial_state, current, loss, prior_weight,
               jacobian, max_nfev, substeps, integrator, ftol, log_names, start="prior",
               start_window=_START_WINDOW_S):
    from auvsid.calibrate.result import Calibration

    t_start = time.perf_counter()
    vehicle = load_prior(prior)
    ship = is_ship(vehicle)
    Problem = ShipCalibrationProblem if ship else CalibrationProblem
    if initial_state not in ("estimate", "measured"):
        raise InputError(f"initial_state must be 'estimate' or 'measured', got {initial_state!r}")
    if loss not in _LOSSES:
        raise InputError(f"loss must be one of {_LOSSES}, got {loss!r}")
    if jacobian not in ("exact", "fd"):
        raise InputError(f"jacobian must be 'exact' or 'fd', got {jacobian!r}")
    if integrator not in ("rk4", "euler"):
        raise InputError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
    try:
        prior_weight = float(prior_weight)
    except (TypeError, ValueError):
        raise InputError(f"prior_weight must be a number >= 0, got {prior_weight!r}") from None
    if not (math.isfinite(prior_weight) and 0 <= prior_weight <= _MAX_PRIOR_WEIGHT):
        raise InputError(f"prior_weight must be a number in [0, {_MAX_PRIOR_WEIGHT:g}], got "
                         f"{prior_weight}")
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, int | np.integer) \
            or not 1 <= max_nfev <= _MAX_NFEV:
        raise InputError(f"max_nfev must be an integer in [1, {_MAX_NFEV}], got {max_nfev!r}")
    if substeps is not None and (isinstance(substeps, bool)
                                 or not isinstance(substeps, int | np.integer)
                                 or not 1 <= substeps <= _MAX_SUBSTEPS):
        raise InputError(f"substeps must be an integer in [1, {_MAX_SUBSTEPS}], got "
                         f"{substeps!r}")
    if isinstance(current, np.bool_):
        current = bool(current)
    if not isinstance(current, bool):
        raise InputError(f"current must be True or False, got {current!r}")
    if ship and current:
        raise InputError("current=True: a constant current is not estimated for an MMG ship "
                         f"({vehicle.name!r})")
    jac_used = jacobian
    if ship:
        jac_used = "fd"  # the MMG kernel has no forward sensitivities
    elif jacobian == "exact":
        try:
            import auvsid.sim.sensitivity  # noqa: F401
        except ImportError:
            jac_used = "fd"
    try:
        start_window = float(start_window)
    except (TypeError, ValueError):
        raise InputError(f"start_window must be a duration in s, got {start_window!r}") from None
    if not (math.isfinite(start_window) and 0 < start_window <= _MAX_START_WINDOW_S):
        raise InputError(f"start_window must be a positive duration in s, at most "
                         f"{_MAX_START_WINDOW_S:g} (a day), got {start_window}")
    if isinstance(start, str) and start not in ("prior", "shooting"):
        raise InputError(_start_kind_error(repr(start)))
    use_start = not (isinstance(start, str) and start == "prior")
    cal_logs = as_cal_logs(logs, vehicle, outputs, log_names)
    main_kw = {"initial_state": initial_state, "current": current,
               "prior_weight": prior_weight, "substeps": substeps, "integrator": integrator}
    kw = {**main_kw, "initial_state": "estimate", "current": False}  # the start's windows
    if use_start:
        targets = start_targets(start, cal_logs)
        wins, parents = shooting_windows(cal_logs, targets, start_window)
        sigma_full = [_log_noise_levels(lg) for lg in cal_logs]
    selection = None
    if free is None:
        cands = default_candidates(vehicle)
        if use_start:  # the prior's free runs may diverge: the probe on the start's windows
            probe = _start_problem(Problem, vehicle, cands, sigma_full, wins, parents, **kw)
        else:
            probe = Problem(vehicle, cands, cal_logs, **main_kw)
        Jd = _jac(probe, np.zeros(probe.n_params), jac_used)[: probe.n_data]
        Jc, Jn = probe.coefficient_block(Jd)
        names, sel_info = select_free(project_out(Jc, Jn), cands)
        selection = {"candidates": cands, **sel_info, "chosen": names,
                     "rule": "column-pivoted QR of the scaled Jacobian at the prior; a "
                             "candidate is freed while its information beyond those taken "
                             "is >= 10"}
        if not names:
            raise InputError("the logs determine none of the vehicle's hydrodynamic and "
                             "actuator coefficients; log a manoeuvre that excites them "
                             "(steps or zig-zags on every actuator at several speeds)")
    else:
        names = _check_names(vehicle, free)
    stages = []
    th_start = None
    if use_start:
        sp = _start_problem(Problem, vehicle, names, sigma_full, wins, parents, **kw)
        res_s = _solve(sp, np.zeros(sp.n_params), _copying_jac(sp, jac_used), loss,
                       min(int(max_nfev), _START_MAX_NFEV),
                       max(float(ftol), 1e-6))
        th_start = sp.theta(res_s.x)
        on = "the measured channels" if targets is None else "the start's prediction"
        stages.append({"stage": f"start: {len(wins)} windows of {start_window:g} s "
                                f"(multiple shooting) on {on}, prior block on every "
                                "coefficient",
                       "nfev": int(res_s.nfev), "cost": float(res_s.cost),
                       "windows": len(wins)})
    # with a start, z is scaled by the start's magnitudes (the prior's may be far off)
    problem = Problem(vehicle, names, cal_logs, **main_kw, scale=th_start)
    z0 = np.zeros(problem.n_params)
    if use_start:
        z0[: problem.p] = (th_start - problem.theta0) / problem.scale
    if free is None and not use_start:  # the chosen columns of the probe's Jacobian at the prior
        cols = [cands.index(n) for n in names]
        J0 = np.hstack([Jc[:, cols], Jn])
        problem._jac_cache = (z0.tobytes(), np.vstack([J0, problem._prior_rows()]))
    # identifiability at the start (the prior, or the start's estimate): a free set the data
    # cannot determine at all is refused
    Jd0 = _jac(problem, z0, jac_used)[: problem.n_data]
    Jc0, Jn0 = problem.coefficient_block(Jd0)
    ana0 = identifiability(project_out(Jc0, Jn0), names)
    if not ana0["determined"].any():
        raise InputError(f"the logs cannot determine the free set at all ({', '.join(names)}): "
                         f"largest scaled singular value {ana0['singular_values'][0]:.3g} < 10; "
                         f"suggested: {suggest_manoeuvre(names[0], _fin_dofs(vehicle))}")
    jac = _copying_jac(problem, jac_used)

    # the first fit only has to find the basin and the determined directions: tolerances
    # no tighter than 1e-6; the second fit converges to ftol
    res = _solve(problem, z0, jac, loss, int(max_nfev), max(float(ftol), 1e-6))
    zhat = res.x
    stages.append({"stage": "all free coefficients, prior block on every one",
                   "nfev": int(res.nfev), "cost": float(res.cost)})
    z1 = zhat
    if use_start:
        # the identifiability analysis and the second fit measure each coefficient relative
        # to its magnitude at the first optimum (not to the start's, which may be far off)
        th1 = problem.theta(z1)
        problem = Problem(vehicle, names, cal_logs, **main_kw, scale=th1)
        z1 = np.r_[(th1 - problem.theta0) / problem.scale, z1[problem.p:]]
        jac = _copying_jac(problem, jac_used)

    # data costs from the optimisers' own residuals at their solutions (least_squares
    # returns the raw residuals, whatever the loss): no extra runs of the simulator
    cost1 = 0.5 * float(np.sum(res.fun[: problem.n_data] ** 2))
    zhat, res, Vd, t_held = _solve_determined(problem, z1, jac, loss, int(max_nfev),
                                              float(ftol))
    cost2 = 0.5 * float(np.sum(res.fun ** 2))
    held_note = None
    if t_held > 0 and Vd.shape[1] < problem.p and cost2 > cost1 + max(
            10.0 * (problem.p - Vd.shape[1]), 1e-3 * cost1):
        # holding the weak directions at the prior costs the data far more than their
        # chi-square share (a structure the file lacks, which the weak directions
        # were absorbing): they stay where the first fit's prior block put them
        held_note = (f"holding the {problem.p - Vd.shape[1]} undetermined directions at the "
                     f"prior raised the data cost from {cost1:.6g} to {cost2:.6g}; they are "
                     "kept at the first fit's regularised values instead")
        zhat, res, Vd, t_held = _solve_determined(problem, z1, jac, loss, int(max_nfev),
                                                  float(ftol), t_hold=0.0)
    held = ("at the prior" if t_held == 1.0 else
            "at the first fit's regularised values (the prior block's, see the note)"
            if held_note else
            "at the first fit's regularised values (every step towards the prior crosses a "
            "sign bound or leaves the loader's range)" if t_held == 0.0 else
            f"{1 - t_held:g} of the way from the prior to the first optimum (the nearest to "
            "the prior the loader and the sign bounds accept)")
    stages.append({"stage": f"the {Vd.shape[1]} determined directions of the first optimum "
                            f"refitted on the data, the {problem.p - Vd.shape[1]} others held "
                            f"{held}", "nfev": int(res.nfev), "cost": float(res.cost),
                   "held_fraction_to_prior": float(t_held),
                   **({"note": held_note} if held_note else {})})
    Jfull = _jac(problem, zhat, jac_used)
    r_data = np.asarray(res.fun, dtype=float)  # the data residuals at zhat (second fit's)
    return Calibration._from_problem(problem, zhat, Jfull[: problem.n_data], r_data, res,
                                     options={"outputs": list(cal_logs[0].channels),
                                              "initial_state": initial_state,
                                              "current": current, "loss": loss,
                                              "prior_weight": prior_weight,
                                              "jacobian": jac_used,
                                              "jacobian_requested": jacobian,
                                              "max_nfev": int(max_nfev),
                                              "start": (start if isinstance(start, str)
                                                        else "model prediction"),
                                              **({"start_window_s": start_window}
                                                 if use_start else {}),
                                              "substeps": problem.substeps,
                                              "integrator": integrator, "ftol": float(ftol),
                                              "stages": stages},
                                     selection=selection, fin_dofs=_fin_dofs(vehicle),
                                     seconds=time.perf_counter() - t_start)


def _copying_jac(problem, how):
    """The optimiser's Jacobian function of ``problem`` (a copy: with a robust loss the
    optimiser scales its Jacobian in place)."""
    def jac(z):
        return _jac(problem, z, how).copy()
    return jac


def _jac(problem, z, how):
    """The Jacobian at z, computed once per point (the identifiability check at the prior,
    the optimiser's first iterate and its last one share theirs)."""
    key = np.asarray(z, dtype=float).tobytes()
    cached = getattr(problem, "_jac_cache", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    J = problem.jacobian_exact(z) if how == "exact" else problem.jacobian_fd(z)
    problem._jac_cache = (key, J)
    return J
