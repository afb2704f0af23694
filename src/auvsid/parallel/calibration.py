"""Monte Carlo coverage of a calibration's intervals, one log per task on any scheduler.

Each run simulates one noisy log of a *true* vehicle (its own seed, spawned from the root),
calibrates the free coefficients from the *prior* file (:func:`auvsid.calibrate.calibrate`)
and returns the estimates and their σ. The study then counts how often the intervals
estimate ± z σ cover the true values: a covariance that takes the residuals' colour into
account should cover at the nominal level (95 % at z = 1.96). The runs are independent tasks
of :func:`auvsid.parallel.open_executor` ("synchronous", a local Dask cluster, or a
scheduler address); the results do not depend on the scheduler (each task's numbers come
from its own seed alone).

>>> import numpy as np
>>> from auvsid.sim import NoiseSpec, load_vehicle
>>> from auvsid.sim.coefficients import with_coefficients
>>> from auvsid.parallel.calibration import calibration_coverage
>>> prior = load_vehicle("remus100-fossen")
>>> truth = {"damping.linear[5]": 9.7}
>>> t = np.arange(300) * 0.05
>>> cmd = np.c_[np.full(300, 1200.0), 0.15 * np.sign(np.sin(2 * np.pi * t / 8)), 0 * t]
>>> res = calibration_coverage(with_coefficients(prior, truth), prior, truth, cmd, 0.05,
...                            noise=NoiseSpec(output_snr_db=30.0), n_runs=3,
...                            calibrate_kwargs={"jacobian": "fd"})
>>> res["n_ok"], len(res["z"])
(3, 3)
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from auvsid._validation import InputError, as_matrix, check_positive
from auvsid.parallel.executor import open_executor

__all__ = ["calibration_coverage", "coverage_run", "wilson_interval"]


def wilson_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (Wilson 1927, *J. Am. Stat.
    Assoc.* 22, 209-212).

    >>> lo, hi = wilson_interval(95, 100)
    >>> round(lo, 3), round(hi, 3)
    (0.888, 0.978)
    """
    if n <= 0:
        return (math.nan, math.nan)
    z = float(stats.norm.ppf(0.5 + 0.5 * level))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (mid - half, mid + half)


def coverage_run(task: dict) -> dict:
    """One run (module level: picklable for Dask): simulate the true vehicle's log with the
    task's seed, calibrate from the prior, return ``estimates`` and ``sigma`` (name ->
    float) and the optimiser's ``status``."""
    from auvsid.calibrate import calibrate
    from auvsid.sim import Simulator

    sim = Simulator(task["truth_vehicle"], dt=task["dt"], seed=task["seed"])
    log = sim.run(task["commands"], noise=task["noise"], nu0=task["nu0"], eta0=task["eta0"])
    cal = calibrate(log, task["prior"], list(task["names"]), **task["calibrate_kwargs"])
    return {"estimates": dict(cal.estimates), "sigma": dict(cal.sigma),
            "identifiable": dict(cal.identifiable),
            "status": int(cal.provenance["optimiser"]["status"])}


def calibration_coverage(truth_vehicle, prior, truth: dict, commands, dt: float, *, noise,
                         n_runs: int, level: float = 0.95, seed=0, nu0=None, eta0=None,
                         calibrate_kwargs=None, scheduler: str = "synchronous",
                         n_workers: int | None = None, max_attempts: int = 1) -> dict:
    """Coverage of the calibration's intervals over ``n_runs`` noisy logs.

    Parameters
    ----------
    truth_vehicle : Vehicle
        The vehicle that writes the logs.
    prior : Vehicle
        The vehicle file the calibration starts from.
    truth : dict name -> float
        The free coefficients and their true values (those of ``truth_vehicle``).
    commands : array_like (N, n_act)
        The manoeuvre of every log.
    dt : float
        Simulator and log step (s).
    noise : NoiseSpec
        Process and measurement noise of the logs.
    n_runs : int
        Logs (>= 1).
    level : float
        Nominal coverage of the intervals estimate ± z σ, z = Φ⁻¹((1 + level) / 2).
    seed : int or numpy.random.SeedSequence
        Root of the runs' seeds (run m gets the m-th spawned child: adding runs keeps the
        earlier ones).
    nu0, eta0 : array_like (6,), optional
        Initial state of every log.
    calibrate_kwargs : dict, optional
        Options of :func:`auvsid.calibrate.calibrate`.
    scheduler, n_workers, max_attempts
        As :func:`auvsid.parallel.open_executor`.

    Returns
    -------
    dict
        ``coverage`` (fraction of the intervals that cover the truth),
        ``coverage_interval`` (Wilson 95 % interval of that fraction),
        ``coverage_per_coefficient``, ``z`` (n_ok, p) the normalised errors
        (estimate − truth) / σ in run order, ``std_normalised_error``, ``n_ok``,
        ``failed`` (run id -> error text: never dropped), ``level``, ``names``,
        ``scheduler``, ``n_workers``.
    """
    names = list(truth)
    if not names:
        raise InputError("truth names no coefficient")
    if isinstance(n_runs, bool) or not isinstance(n_runs, int | np.integer) or n_runs < 1:
        raise InputError(f"n_runs must be an integer >= 1, got {n_runs!r}")
    if not 0.0 < float(level) < 1.0:
        raise InputError(f"level must be in (0, 1), got {level}")
    from auvsid.calibrate.logs import actuator_names
    from auvsid.sim.coefficients import coefficient_values

    # the inputs every run shares, checked once here (a bad one would fail every task)
    cmds = as_matrix("commands", commands, len(actuator_names(prior)), min_rows=10)
    dt = check_positive("dt", dt)
    coefficient_values(prior, names)  # an unknown name: named, with its close matches
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    seeds = [int(c.generate_state(1)[0]) for c in root.spawn(int(n_runs))]
    base = {"truth_vehicle": truth_vehicle, "prior": prior, "names": names,
            "commands": cmds, "dt": float(dt), "noise": noise, "nu0": nu0, "eta0": eta0,
            "calibrate_kwargs": dict(calibrate_kwargs or {})}
    tasks = [{**base, "run_id": m, "seed": s} for m, s in enumerate(seeds)]
    results, failed = {}, {}
    with open_executor(scheduler, n_workers, command="calibration coverage") as ex:
        kind, workers = ex.kind, ex.n_workers
        for out in ex.map_unordered(coverage_run, tasks, max_attempts=max_attempts):
            if out.error is None:
                results[out.task["run_id"]] = out.result
            else:
                failed[out.task["run_id"]] = out.error
    z_q = float(stats.norm.ppf(0.5 + 0.5 * float(level)))
    ids = sorted(results)
    tv = np.array([float(truth[n]) for n in names])
    p = len(names)
    est = np.array([[results[i]["estimates"][c] for c in names] for i in ids]).reshape(-1, p)
    sig = np.array([[results[i]["sigma"][c] for c in names] for i in ids]).reshape(-1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (est - tv) / sig  # normalised errors
    inside = np.abs(z) < z_q
    k, n = int(inside.sum()), int(inside.size)
    return {"names": names, "level": float(level), "z_quantile": z_q,
            "coverage": k / n if n else math.nan,
            "coverage_interval": wilson_interval(k, n, 0.95),
            "coverage_per_coefficient": dict(zip(names, map(float, inside.mean(axis=0)),
                                                 strict=True)) if n else {},
            "z": z, "std_normalised_error": float(np.std(z)) if n else math.nan,
            "n_ok": len(ids), "n_runs": int(n_runs), "failed": failed,
            "scheduler": kind, "n_workers": workers}
