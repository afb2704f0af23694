"""The result of a calibration: the calibrated vehicle, its coefficients' estimates,
uncertainty and identifiability, the fits, and the files it writes."""

from __future__ import annotations

import datetime as _dt
import json
import warnings
from pathlib import Path

import numpy as np

from auvsid import __version__
from auvsid._validation import InputError
from auvsid.calibrate.identifiability import identifiability, project_out, suggest_manoeuvre
from auvsid.calibrate.logs import actuator_names, is_ship
from auvsid.kernels.jsonable import jsonable

__all__ = ["Calibration", "calibration_window", "covariance_from_jacobian", "free_run_std"]

#: file names :meth:`Calibration.save` writes
JSON_NAME = "calibration.json"


def covariance_from_jacobian(Jc, Jn, r, n_outputs, analysis, prior_weight, lags=None,
                             variance_factor=1.0):
    """Covariance of the scaled coefficients z (p, p) at the optimum.

    On the determined subspace V_d the Gauss-Newton covariance with the residuals' colour
    (:func:`auvsid.kernels.covariance.gauss_newton_covariance`: the Newey-West sandwich,
    Andrews' lag window) of the reduced parameters [V_d^T z, nuisance], the nuisance
    marginalised, times a variance factor c (the fixed-b one of :func:`calibration_window`);
    along the undetermined directions V_0 the prior's 1 / prior_weight^2:

        cov z = c V_d C_d V_d^T + V_0 V_0^T / w^2.

    Parameters
    ----------
    Jc, Jn : ndarray (n, p), (n, q)
        Coefficient and nuisance columns of the noise-scaled Jacobian.
    r : ndarray (n,)
        Noise-scaled residuals, sample-major per log (n = N_total * n_outputs).
    n_outputs : int
    analysis : dict
        :func:`auvsid.calibrate.identifiability.identifiability` of Jc (nuisance projected).
    prior_weight : float
    lags : int or None
        Lag window (None: Andrews' rule).
    variance_factor : float
        c, the factor on the determined part (1: the plain Newey-West covariance).

    Returns
    -------
    cov : ndarray (p, p)
    info : dict
        The covariance kernel's info (rank, sigma2, dof, lags, method, variance_inflation)
        and ``determined_covariance`` (p, p), the part V_d C_d V_d^T alone.
    """
    from auvsid.kernels.covariance import gauss_newton_covariance

    V, det = analysis["V"], analysis["determined"]
    Vd, V0 = V[:, det], V[:, ~det]
    d = Vd.shape[1]
    Jr = np.hstack([Jc @ Vd, Jn])
    with np.errstate(invalid="ignore", divide="ignore"):  # a noise-free fit: r = 0
        cov_r, info = gauss_newton_covariance(Jr, r, lags=lags, n_outputs=n_outputs,
                                              rcond=1e-12)
    cov = float(variance_factor) * (Vd @ cov_r[:d, :d] @ Vd.T)
    keep_det = 0.5 * (cov + cov.T)
    if V0.shape[1]:
        cov = cov + (V0 @ V0.T) / prior_weight**2 if prior_weight > 0 else cov + np.where(
            V0 @ V0.T != 0, np.inf, 0.0)
    cov = 0.5 * (cov + cov.T)
    keep = {k: info[k] for k in ("rank", "sigma2", "dof", "lags", "method", "variance_inflation")}
    keep["determined_covariance"] = keep_det
    return cov, keep


#: the Bartlett window's least width, as a fraction of a log's samples (fixed-b rule)
FIXED_B = 0.15


def calibration_lags(r, n_outputs: int) -> int:
    """The data-driven Newey-West lag window of a calibration's output-error residuals
    r (N * l,): the larger of Andrews' AR(1) rule and the autocorrelation's crossing into the
    white-noise band (:func:`auvsid.kernels.covariance.acf_crossing_lag`). A free run's
    error under process noise stays correlated over the vehicle's time constants (a ship's
    yaw: hundreds of samples) while its lag-1 coefficient, which Andrews' rule reads, is
    small; with Andrews' lag alone an MMG ship's sigmas fell several times short of the
    errors' spread over seeds (the seed study of ``bench/calibrate_vehicles.py``)."""
    from auvsid.kernels.covariance import acf_crossing_lag, andrews_lags

    e = np.asarray(r, dtype=float).reshape(-1, int(n_outputs))
    with np.errstate(invalid="ignore", divide="ignore"):
        return max(andrews_lags(e), acf_crossing_lag(e))


def calibration_window(r, n_outputs: int, n_logs: int = 1, *, b: float = FIXED_B) -> dict:
    """The lag window and the variance factor of a calibration's covariance (fixed-b rule).

    The window is the data-driven lag (:func:`calibration_lags`) or a fixed fraction b of a
    log's samples, whichever is wider, L = max(L_data, floor(b N / m)) for N samples in m
    logs (the correlation does not cross logs); the covariance of the determined directions
    is then scaled by (cv(b_L) / 1.96)^2 with b_L = L / N and cv the fixed-b critical value
    (:func:`auvsid.kernels.covariance.fixed_b_critical_value`), so that estimate ± 1.96 σ is
    the fixed-b 95 % interval (Kiefer & Vogelsang 2005, *Econometric Theory* 21, 1130-1164).
    A free run's error under process noise stays correlated over many samples; a window
    chosen from the data alone then leaves the Newey-West σ too small and too random, and
    the 1.96 intervals under-cover (measured on the four-fin torpedo and the BlueROV2 by
    ``bench/calibrate_coverage_vehicles.py``). The factor is the two-sided 95 % one: an
    interval at another level scales σ by the same factor, an approximation.

    Parameters
    ----------
    r : ndarray (N * l,)
        Noise-scaled residuals, sample-major, the logs one after the other.
    n_outputs : int
        l.
    n_logs : int
        m, the number of logs in r.
    b : float
        Least window as a fraction of a log's samples, in [0, 1] (0: the data-driven lag
        alone, still with its fixed-b factor).

    Returns
    -------
    dict
        ``lags`` L, ``data_lags`` L_data, ``fixed_b`` b, ``b_effective`` b_L = L / N,
        ``critical_value`` cv(b_L), ``variance_factor`` (cv(b_L) / 1.96)^2.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> w = calibration_window(rng.standard_normal(2 * 1000), 2)
    >>> w["lags"], round(w["critical_value"], 3)
    (150, 2.413)
    """
    from auvsid.kernels.covariance import fixed_b_critical_value

    l, m = int(n_outputs), int(n_logs)
    if not 0.0 <= float(b) <= 1.0:
        raise InputError(f"the fixed-b fraction must lie in [0, 1], got {b}")
    n = np.asarray(r).size // l
    data = int(calibration_lags(r, l))
    L = int(min(max(data, int(np.floor(float(b) * n / max(m, 1)))), max(n - 1, 0)))
    b_eff = L / n if n else 0.0
    cv = fixed_b_critical_value(min(b_eff, 1.0))
    z = 1.959963984540054  # the normal 97.5 % quantile
    return {"lags": L, "data_lags": data, "fixed_b": float(b), "b_effective": float(b_eff),
            "critical_value": float(cv), "variance_factor": float((cv / z) ** 2)}


def window_text(win: dict) -> str:
    """One phrase for the covariance's window of :func:`calibration_window` (the report's
    caption and the command line say the same), e.g. "Newey-West, Bartlett window of 90
    samples (0.15 of the data), fixed-b factor 1.23 on σ (Kiefer & Vogelsang 2005)"."""
    return (f"Newey-West, Bartlett window of {win['lags']} samples ({win['b_effective']:.3g} "
            f"of the data), fixed-b factor {np.sqrt(win['variance_factor']):.3g} on σ "
            "(Kiefer & Vogelsang 2005)")


def free_run_std(Jz, cov_z, noise_level):
    """Standard deviation of a free run from its coefficients' uncertainty (delta method).

    The free run y(theta) is linearised at the estimate, dy = (dy/dz) dz, with dy/dz the
    forward sensitivities of the simulator (the calibration's Jacobian, noise-scaled: row
    (t, c) divided by the noise level sigma_c of channel c), so

        var y_c(t) = sigma_c^2 (J_(t,c) C_z J_(t,c)^T)

    for C_z the covariance of the scaled coefficients on the directions the data determine.

    Parameters
    ----------
    Jz : ndarray (N * l, p)
        Noise-scaled coefficient columns of the Jacobian of one log, sample-major.
    cov_z : ndarray (p, p)
    noise_level : ndarray (l,)

    Returns
    -------
    ndarray (N, l)
    """
    sig = np.asarray(noise_level, dtype=float)
    l = sig.size
    var = np.sum((Jz @ cov_z) * Jz, axis=1)  # diag(J C J^T), row by row
    return np.sqrt(np.clip(var, 0.0, None)).reshape(-1, l) * sig[None, :]


class Calibration:
    """A calibrated vehicle with the uncertainty and identifiability of its coefficients.

    Attributes
    ----------
    vehicle : Vehicle
        The prior with the estimates, rebuilt by the loader: :class:`auvsid.sim.Simulator`
        runs it like a shipped vehicle.
    prior : Vehicle
    names : list of str
        The free coefficients.
    estimates, prior_values, sigma : dict name -> float
        Estimate, prior value and standard deviation of each free coefficient (a
        coefficient the data do not determine is held at the prior; its sigma is the prior's,
        ``|prior| / prior_weight``).
    covariance, correlation : dict name -> dict name -> float
        Of the free coefficients (``covariance_matrix`` the same as an array in ``names``
        order).
    identifiable : dict name -> bool
    loading : dict name -> float
        Norm of each coefficient's part in the undetermined directions.
    combinations : list of dict
        The poorly determined combinations of relative changes (``weights``, ``text``,
        ``singular_value``, ``suggestion``), weakest first.
    suggestions : dict name -> str
        The manoeuvre that would determine each coefficient that is not identifiable.
    singular_values : ndarray (p,)
        Of the noise- and parameter-scaled Jacobian (nuisance projected out).
    fit : dict log -> dict channel -> float
        Free-run fit (%) of each measured channel of each log, initial state and current as
        estimated.
    nuisance : dict log -> dict
        Estimated initial states and currents.
    provenance : dict
        Logs, options, optimiser summary, covariance method, timing, versions.
    determined_covariance : ndarray (p, p)
        The data's part of ``covariance_matrix``: the covariance on the determined
        directions alone (what :meth:`free_run_band` samples).
    runs : dict log -> dict
        Per log, what a report draws: ``t`` (N,), ``channels``, ``commands`` (N, n_act) and
        ``command_names``, the measured ``y`` (N, l), the calibrated free run ``y_hat`` and
        the prior's ``y_prior`` (N, l) from the same estimated initial state and current,
        ``std`` (N, l) the free run's standard deviation from the coefficients' uncertainty
        (:func:`free_run_std`), ``noise_level`` (l,) the channels' noise levels.
    """

    def __init__(self, vehicle, prior, names, estimates, prior_values, sigma, cov,
                 identifiable, loading, combinations, suggestions, singular_values, fit,
                 nuisance, provenance, determined_covariance=None, runs=None):
        self.vehicle = vehicle
        self.prior = prior
        self.names = list(names)
        self.estimates = estimates
        self.prior_values = prior_values
        self.sigma = sigma
        self.covariance_matrix = cov
        self.identifiable = identifiable
        self.loading = loading
        self.combinations = combinations
        self.suggestions = suggestions
        self.singular_values = singular_values
        self.fit = fit
        self.nuisance = nuisance
        self.provenance = provenance
        self.determined_covariance = (np.zeros_like(cov) if determined_covariance is None
                                      else determined_covariance)
        self.runs = {} if runs is None else runs

    @property
    def n_determined(self) -> int:
        """How many directions of the free coefficients' space the logs determine (scaled
        singular values >= 10). A coefficient counts as identifiable only when it lies in
        their span to 1e-3, so with many correlated coefficients this count says more than
        the identifiable ones."""
        from auvsid.calibrate.identifiability import DETERMINED, RCOND

        s = np.asarray(self.singular_values, dtype=float)
        smax = s[0] if s.size and s[0] > 0 else 0.0
        return int(np.sum((s >= DETERMINED) & (s > RCOND * smax)))

    @property
    def at_sign_bound(self) -> list:
        """The coefficients the fit left at their sign bound (1 % of the prior's magnitude,
        on its side of zero): the logs push them across zero, which a damping, an added mass
        or a thrust coefficient cannot cross. Their values are the bound, not an estimate;
        the structure may lack a term the data need (empty when none)."""
        return list(self.provenance.get("at_sign_bound", []))

    def __repr__(self) -> str:
        n_id = sum(bool(v) for v in self.identifiable.values())
        return (f"Calibration({self.prior.name!r}, free={len(self.names)}, identifiable={n_id}, "
                f"logs={len(self.fit)})")

    # ------------------------------------------------------------------ views
    @property
    def covariance(self) -> dict:
        """Covariance of the free coefficients, names -> names -> value."""
        C = self.covariance_matrix
        return {a: {b: float(C[i, j]) for j, b in enumerate(self.names)}
                for i, a in enumerate(self.names)}

    @property
    def correlation(self) -> dict:
        """Correlation of the free coefficients, names -> names -> value (NaN where a sigma
        is zero or infinite)."""
        C = self.covariance_matrix
        s = np.sqrt(np.diag(C))
        with np.errstate(invalid="ignore", divide="ignore"):
            R = C / np.outer(s, s)
        np.fill_diagonal(R, 1.0)
        return {a: {b: float(R[i, j]) for j, b in enumerate(self.names)}
                for i, a in enumerate(self.names)}

    def relative_error(self, truth: dict) -> dict:
        """|estimate / truth - 1| per coefficient named in ``truth`` (for tests and benches)."""
        return {n: abs(self.estimates[n] / float(v) - 1.0) for n, v in truth.items()}

    def free_run_band(self, commands, dt, *, nu0=None, eta0=None, act0=None, level=0.95,
                      n_samples=100, rng=0, integrator="rk4") -> dict:
        """Free-run prediction band of the calibrated vehicle from the estimates' covariance.

        Coefficients are drawn from N(theta_hat, C_d), C_d the covariance on the directions
        the logs determine (:attr:`determined_covariance`; the directions held at the prior
        are held there), each vehicle is rebuilt by the loader and run open loop on
        ``commands``; the band is the pointwise quantiles of the body velocities. It holds
        the coefficients' uncertainty only, not the measurement or process noise.

        Parameters
        ----------
        commands : array_like (N, n_act)
        dt : float
            Integration step (s).
        nu0, eta0, act0
            Initial state, as for :meth:`auvsid.sim.Simulator.run` (an MMG ship:
            ``nu0`` = [u, v, r], ``eta0`` = [x, y, psi], ``act0`` = [rudder angle], as for
            :meth:`auvsid.sim.ship.ShipSimulator.run`).
        level : float
            Central probability of the band, in (0, 1).
        n_samples : int
        rng : int or numpy Generator
        integrator : {"rk4", "euler"}

        Returns
        -------
        dict
            ``nu`` (N, 6) the free run at the estimates; ``lower``, ``upper``, ``std``
            (N, 6); ``level``, ``n_samples``, ``n_failed`` (draws the loader refused or
            whose run diverged, left out).
        """
        from auvsid.sim import Simulator
        from auvsid.sim.coefficients import with_coefficients

        level = float(level)
        if not 0.0 < level < 1.0:
            raise InputError(f"level must be in (0, 1), got {level}")
        if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) \
                or n_samples < 2:
            raise InputError(f"n_samples must be an integer >= 2, got {n_samples!r}")
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

        def run(vehicle):
            if is_ship(vehicle):  # 3-DOF: nu0 = [u, v, r], eta0 = [x, y, psi]
                from auvsid.sim.ship import ShipSimulator

                return ShipSimulator(vehicle, dt=dt).run(
                    commands, nu0=nu0, eta0=eta0,
                    delta0=None if act0 is None else act0[0]).nu
            sim = Simulator(vehicle, dt=dt, integrator=integrator)
            return sim.run(commands, nu0=nu0, eta0=eta0, act0=act0).nu

        y0 = run(self.vehicle)
        w, U = np.linalg.eigh(self.determined_covariance)
        L = U * np.sqrt(np.clip(w, 0.0, None))
        theta = np.array([self.estimates[n] for n in self.names])
        runs, failed = [], 0
        for _ in range(int(n_samples)):
            th = theta + L @ gen.standard_normal(theta.size)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    runs.append(run(with_coefficients(self.vehicle, dict(
                        zip(self.names, th.tolist(), strict=True)))))
            except InputError:
                failed += 1
        if len(runs) < 2:
            raise InputError(f"only {len(runs)} of {n_samples} drawn vehicles ran; the "
                             "covariance is too wide for a band")
        R = np.stack(runs)
        a = 0.5 * (1.0 - level)
        return {"nu": y0, "lower": np.quantile(R, a, axis=0),
                "upper": np.quantile(R, 1.0 - a, axis=0), "std": R.std(axis=0),
                "level": level, "n_samples": int(n_samples), "n_failed": failed}

    # ------------------------------------------------------------------ construction
    @classmethod
    def _from_problem(cls, problem, zhat, Jd, r_data, res, *, options, selection, fin_dofs,
                      seconds):
        from auvsid.metrics import fit_percent

        names = problem.names
        Jc, Jn = problem.coefficient_block(Jd)
        ana = identifiability(project_out(Jc, Jn), names)
        l = problem.logs[0].y.shape[1]
        win = calibration_window(r_data, l, len(problem.logs))
        covz, cinfo = covariance_from_jacobian(Jc, Jn, r_data, l, ana, problem.prior_weight,
                                               lags=win["lags"],
                                               variance_factor=win["variance_factor"])
        cinfo["window"] = win
        S = np.diag(problem.scale)
        cov = S @ covz @ S
        covz_det_z = cinfo.pop("determined_covariance")
        cov_det = S @ covz_det_z @ S
        theta = problem.theta(zhat)
        vehicle = problem.vehicle(zhat)
        sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        ident = {n: bool(b) for n, b in zip(names, ana["identifiable"], strict=True)}
        suggestions = {n: suggest_manoeuvre(n, fin_dofs) for n in names if not ident[n]}
        combos = []
        for c in ana["combinations"]:
            lead = next(iter(c["weights"]))
            combos.append({**c, "suggestion": suggest_manoeuvre(lead, fin_dofs)})
        fit, nuis, runs = {}, {}, {}
        starts = np.r_[0, np.cumsum(problem.rows)]
        for i, lg in enumerate(problem.logs):
            x0, cur = problem.x0_and_current(zhat, i)
            ys = problem.simulate_log(vehicle.params, x0, cur, i)
            f = fit_percent(lg.y, ys)
            try:  # the prior's free run from the same estimated initial state and current
                y_prior = problem.simulate_log(problem.prior.params, x0, cur, i)
            except InputError:
                y_prior = np.full_like(ys, np.nan)
            runs[lg.name] = {
                "t": np.arange(len(lg)) * lg.dt, "dt": lg.dt, "channels": tuple(lg.channels),
                "commands": lg.cmds, "command_names": tuple(actuator_names(problem.prior)),
                "y": lg.y, "y_hat": ys, "y_prior": y_prior,
                "std": free_run_std(Jc[starts[i]:starts[i + 1]], covz_det_z,
                                    problem.sigma[i]),
                "noise_level": np.asarray(problem.sigma[i], dtype=float)}
            fit[lg.name] = {c: float(v) for c, v in zip(lg.channels, np.atleast_1d(f),
                                                         strict=True)}
            nuis[lg.name] = {
                "x0": {n: float(x0[j]) for j, n in enumerate(
                    ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"))},
                "act0": x0[12:].tolist(),
                "estimated_x0": [problem.state_names[j] for j in problem.x0_idx[i]],
            }
            if problem.current:
                nuis[lg.name]["current_north_east"] = problem.current_north_east(
                    zhat, i).tolist()
        w = problem.prior_weight
        rel_sd = f"{1 / w:g}" if w > 0 else "inf"
        # coefficients the optimiser left at their sign bound (1 % of the prior's magnitude
        # on its side of zero): the data push them across zero, which the structure forbids
        lo, hi = problem.bounds()
        zc = np.asarray(zhat[: problem.p], dtype=float)
        tol = 1e-6 * np.maximum(1.0, np.abs(zc))
        at_bound = [n for j, n in enumerate(names)
                    if abs(zc[j] - lo[j]) <= tol[j] or abs(zc[j] - hi[j]) <= tol[j]]
        prov = {
            "method": "output error through the simulator (scipy.optimize.least_squares, "
                      "trust-region reflective), noise-scaled residuals, parameters scaled "
                      "by the prior's magnitude",
            "prior": {"name": problem.prior.name, "path": problem.prior.path},
            "logs": [{"name": lg.name, "samples": len(lg), "dt": lg.dt,
                      "channels": list(lg.channels),
                      "noise_level": dict(zip(lg.channels, problem.sigma[i].tolist(),
                                              strict=True))}
                     for i, lg in enumerate(problem.logs)],
            "options": options,
            "prior_block": (f"first fit: weight {w:g} on every free coefficient's relative "
                            f"change (a prior of relative standard deviation {rel_sd}); "
                            "then the directions not determined at its optimum held at the "
                            "prior exactly and the determined ones refitted without it"),
            "identifiability_rule": "SVD of the noise- and parameter-scaled Jacobian, nuisance "
                                    "projected out: a direction is determined when its "
                                    "singular value is >= 10; a coefficient is identifiable "
                                    "when its part in the undetermined directions is <= 1e-3",
            "optimiser": {"status": int(res.status), "message": str(res.message),
                          "nfev": int(res.nfev),
                          "njev": int(res.njev) if res.njev is not None else None,
                          "cost": float(res.cost), "optimality": float(res.optimality)},
            "covariance": {**cinfo, "rule": "Gauss-Newton on the determined subspace with the "
                                            "residuals' colour (Newey-West sandwich; Bartlett "
                                            "window the wider of the data's (Andrews' rule, the "
                                            "autocorrelation's crossing into the white band) and "
                                            f"{FIXED_B:g} of a log's samples), scaled by the "
                                            "fixed-b factor (cv(L/N) / 1.96)^2 of Kiefer & "
                                            "Vogelsang (2005), nuisance marginalised; the "
                                            "prior's variance along the undetermined "
                                            "directions"},
            "selection": selection,
            "at_sign_bound": at_bound,
            "seconds": float(seconds),
            "auvsid_version": __version__,
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        }
        return cls(vehicle, problem.prior, names,
                   {n: float(v) for n, v in zip(names, theta, strict=True)},
                   {n: float(v) for n, v in zip(names, problem.theta0, strict=True)},
                   {n: float(v) for n, v in zip(names, sig, strict=True)}, cov, ident,
                   {n: float(v) for n, v in zip(names, ana["loading"], strict=True)},
                   combos, suggestions, ana["singular_values"], fit, nuis, prov, cov_det,
                   runs)

    # ------------------------------------------------------------------ output
    def to_dict(self) -> dict:
        """A JSON-safe summary (non-finite numbers as strings)."""
        return jsonable({
            "format": "auvsid calibration 1",
            "prior": self.prior.name,
            "names": self.names,
            "estimates": self.estimates,
            "prior_values": self.prior_values,
            "sigma": self.sigma,
            "identifiable": self.identifiable,
            "loading": self.loading,
            "covariance": self.covariance_matrix.tolist(),
            "correlation": self.correlation,
            "singular_values": np.asarray(self.singular_values).tolist(),
            "combinations": self.combinations,
            "suggestions": self.suggestions,
            "fit": self.fit,
            "nuisance": self.nuisance,
            "provenance": self.provenance,
        }, nonfinite="string", unknown="str", where="calibration")

    def _coefficient_provenance(self) -> dict:
        logs = ", ".join(f"{d['name']} ({d['samples']} samples at {d['dt']:g} s)"
                         for d in self.provenance["logs"])
        date = self.provenance["date"]
        out = {}
        for n in self.names:
            if self.identifiable[n]:
                out[n] = (f"calibrated by auvsid {__version__} on {date} from {logs}; prior "
                          f"{self.prior_values[n]:.6g} ({self.prior.name})")
            else:
                stages = self.provenance.get("options", {}).get("stages", [{}])
                where = ("held at the prior" if stages[-1].get("held_fraction_to_prior", 1.0)
                         == 1.0 else "kept at the prior-regularised first fit, weight "
                         f"{self.provenance['options'].get('prior_weight')}, around the prior")
                out[n] = (f"not determined by {logs} on its own (its part in the undetermined "
                          f"combinations {where} {self.prior_values[n]:.6g}, "
                          f"{self.prior.name}); auvsid {__version__}, {date}")
        return out

    def to_toml(self, path, *, name: str | None = None, overwrite: bool = False) -> Path:
        """Write the calibrated vehicle file (sigma and provenance of each free coefficient in
        its ``[calibration]`` section); :func:`auvsid.sim.load_vehicle` reads it back to the
        same parameters.

        Parameters
        ----------
        path : str or Path
            ``.toml`` file.
        name : str, optional
            The file's vehicle name (default ``<prior>-calibrated``).
        overwrite : bool
            Replace an existing file (refused otherwise).
        """
        from auvsid.sim.coefficients import write_vehicle_toml

        sig = {n: v for n, v in self.sigma.items() if np.isfinite(v)}
        note = (f"auvsid.calibrate: {len(self.names)} free coefficients, "
                f"{sum(self.identifiable.values())} identifiable, from "
                f"{len(self.provenance['logs'])} log(s) on {self.provenance['date']}")
        return write_vehicle_toml(self.vehicle, path, sigma=sig,
                                  provenance=self._coefficient_provenance(),
                                  name=name or f"{self.prior.name}-calibrated",
                                  overwrite=overwrite, note=note)

    def save(self, out, *, force: bool = False, name: str | None = None,
             inputs=(), extra=None) -> Path:
        """Write ``calibration.json`` and the calibrated ``<name>.toml`` into directory
        ``out``; an existing directory's outputs are replaced only with ``force`` (and a
        directory holding other files is refused either way).

        ``extra`` maps further file names to writers ``f(path)`` run in the same atomic
        step (the command line passes the report:
        :func:`auvsid.report.calibration.write_calibration_report`), so either every file
        is written or none is.

        Returns
        -------
        Path
            The directory.
        """
        from auvsid._outputs import atomic_output_dir

        vname = name or f"{self.prior.name}-calibrated"
        out = Path(out)
        with atomic_output_dir(out, force=bool(force), command="auvsid calibrate",
                               inputs=inputs) as tmp:
            toml = self.to_toml(Path(tmp) / f"{vname}.toml", name=vname)
            d = self.to_dict()
            d["vehicle_file"] = toml.name
            (Path(tmp) / JSON_NAME).write_text(json.dumps(d, indent=1) + "\n",
                                               encoding="utf-8")
            for fname, writer in (extra or {}).items():
                writer(Path(tmp) / fname)
        return out

