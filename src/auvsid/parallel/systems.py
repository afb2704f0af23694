"""The simulate-identify-score task of one Monte Carlo run (``docs/benchmarks.md``).

The system is the 3rd-order 2x2 system of the PBSID toolbox (ex10-ex13: A0, B0, C0, D0 = 0)
driven by the coloured input u0 = (1 - 0.7 q^-1)^-1 white, with process noise on the state
and errors-in-variables measurement noise on inputs and outputs:

    x(k+1) = A x(k) + B u0(k) + w(k),      w ~ N(0, σ_w² I)
    y0(k)  = C x(k) + D u0(k)
    u(k)   = u0(k) + v_u(k),  y(k) = y0(k) + v_y(k),   v_u ~ N(0, σ_u² I), v_y ~ N(0, σ_y² I)

A run draws everything from one :class:`numpy.random.SeedSequence` (given as its entropy and
spawn key, never as a generator), identifies (u, y) with one method and scores:

* the eigenvalues of Â, sorted by real part, their bias against the sorted true ones, and the
  optimal-assignment errors max/mean |Δλ| (:func:`metrics.eigenvalue_error`);
* the fit % (:func:`metrics.fit_percent`, mean over outputs) of Â, B̂, Ĉ, D̂ run free
  from rest on a fresh noise-free validation input against the true noise-free response.

A vehicle study (``[system] name`` a vehicle of :func:`auvsid.sim.load_vehicle`, e.g.
``"remus100-fossen"``) runs :func:`run_vehicle` instead: the open-loop Case 1/2 record of
:func:`auvsid.experiments.data.open_loop_record` (N samples at 10 Hz) with the Case 2
process noise and white measurement noise at the cell's input SNR (and the study's output
SNR), identified with one method (``"auto"``: :func:`auvsid.identify`'s own selection,
which picks the AUV-aware lifted model), scored by the free-run fit % on u, q and r of a
noise-free record (the eigenvalue columns stay empty: a vehicle has no true eigenvalues).

BLAS is pinned to one thread inside the task, so the floats do not depend on the scheduler.
"""

from __future__ import annotations

import os
import socket
import time
import warnings

import numpy as np
from scipy import signal

from auvsid._numba import njit
from auvsid._threads import single_threaded_blas
from auvsid._validation import InputError

__all__ = ["METHODS", "SYSTEMS", "VEHICLE_METHODS", "coloured_input", "lti61", "run_lti",
           "run_vehicle", "simulate_lti"]

#: Monte Carlo method name -> (auvsid.identify method, fixed estimator arguments)
METHODS = {
    "moesp": "moesp",        # ordinary MOESP (biased under EIV noise)
    "po-moesp": "po-moesp",  # PO-MOESP (bias plateaus)
    "pi-moesp": "pi-moesp",
    "eiv": "eiv",            # EIV-MOESP (consistent, Chou & Verhaegen 1997)
    "pbsid": "pbsid",
}

#: methods of a vehicle study: the linear ones and "auto" (identify's selection)
VEHICLE_METHODS = {**METHODS, "auto": None}
#: outputs scored in a vehicle study (the issue 7 criterion: surge, pitch and yaw rate)
VEHICLE_SCORED = ("u", "q", "r")
#: Case 2 process noise of a vehicle study (``experiments.case2.default_noise``)
VEHICLE_PROCESS_STD = (0.2, 0.2, 0.2, 0.002, 0.02, 0.02)
#: duration (s) of the noise-free validation record of a vehicle study
VEHICLE_VALIDATION_S = 300.0

#: length of the noise-free validation input on which the fit % is scored
VALIDATION_SAMPLES = 2000
#: warm-up samples dropped from the coloured-input filter
_WARMUP = 100


def lti61():
    """The PBSID-toolbox 3rd-order system (A0, B0, C0, D0 = 0; ex10-ex13, ``docs/benchmarks.md``).

    Returns
    -------
    A : ndarray, shape (3, 3)
    B : ndarray, shape (3, 2)
    C : ndarray, shape (2, 3)
    D : ndarray, shape (2, 2)

    Examples
    --------
    >>> A, B, C, D = lti61()
    >>> sorted(np.linalg.eigvals(A).real.round(6).tolist())
    [0.3, 0.5, 0.8]
    """
    A = np.array([[0.8, -0.4, 0.2], [0.0, 0.3, -0.5], [0.0, 0.0, 0.5]])
    B = np.array([[0.0, 0.0], [0.0, -0.6], [0.5, 0.0]])
    C = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]])
    D = np.zeros((2, 2))
    return A, B, C, D


#: system name -> constructor of (A, B, C, D)
SYSTEMS = {"lti-6.1": lti61}


def coloured_input(rng, n_samples: int, m: int, pole: float = 0.7) -> np.ndarray:
    """u0 = (1 - pole q^-1)^-1 white, shape (n_samples, m) (``docs/benchmarks.md``).

    Examples
    --------
    >>> u = coloured_input(np.random.default_rng(0), 5000, 2)
    >>> u.shape, bool(abs(u.var(axis=0).mean() - 1 / (1 - 0.7**2)) < 0.2)
    ((5000, 2), True)
    """
    w = rng.standard_normal((n_samples + _WARMUP, m))
    return signal.lfilter([1.0], [1.0, -pole], w, axis=0)[_WARMUP:]  # u(k) = pole u(k-1) + w(k)


@njit
def _lti_loop(A, B, C, D, u, w):
    n_samples = u.shape[0]
    n = A.shape[0]
    m = u.shape[1]
    l_ = C.shape[0]
    x = np.zeros(n)
    xn = np.zeros(n)
    y = np.empty((n_samples, l_))
    for k in range(n_samples):
        for i in range(l_):  # y(k) = C x(k) + D u(k)
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(m):
                acc += D[i, j] * u[k, j]
            y[k, i] = acc
        for i in range(n):  # x(k+1) = A x(k) + B u(k) + w(k)
            acc = w[k, i]
            for j in range(n):
                acc += A[i, j] * x[j]
            for j in range(m):
                acc += B[i, j] * u[k, j]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
    return y


def simulate_lti(A, B, C, D, u, w=None) -> np.ndarray:
    """x(k+1) = A x + B u + w(k), y = C x + D u from x(0) = 0; shape (n_samples, l).

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, m), (l, n), (l, m)
    u : array_like, shape (n_samples, m)
    w : array_like, shape (n_samples, n), optional
        Process noise (default 0).

    Examples
    --------
    >>> simulate_lti([[0.5]], [[1.0]], [[1.0]], [[0.0]], np.ones((3, 1))).ravel().tolist()
    [0.0, 1.0, 1.5]
    """
    A, B, C, D, u = (np.ascontiguousarray(a, dtype=float) for a in (A, B, C, D, u))
    w = np.zeros((u.shape[0], A.shape[0])) if w is None else np.ascontiguousarray(w, float)
    return _lti_loop(A, B, C, D, u, w)


def _sorted_eigs(lam: np.ndarray) -> np.ndarray:
    """Eigenvalues sorted by real part, then imaginary part."""
    lam = np.asarray(lam, dtype=complex)
    return lam[np.lexsort((lam.imag, lam.real))]


def run_lti(task: dict) -> dict:
    """Simulate, identify and score one run of an EIV consistency study; one result row.

    Parameters
    ----------
    task : dict
        From :meth:`auvsid.parallel.Study.tasks`: ``run_id``, ``seed`` (root entropy),
        ``spawn_key`` (tuple), ``method``, ``n_samples``, ``input_std``, ``output_std``,
        ``process_std``, ``pole``, ``order``, ``horizon``, ``system``.

    Returns
    -------
    dict
        The metrics of the row (``eig_real``, ``eig_imag``, ``eig_bias``, ``eig_err_max``,
        ``eig_err_mean``, ``fit_percent``) and ``wall_s``, ``cpu_s`` (process CPU time),
        ``worker``.

    Examples
    --------
    >>> task = dict(run_id="eiv/N2000/su0.5/r0", seed=1, spawn_key=(0, 0), method="eiv",
    ...             n_samples=2000, input_std=0.5, output_std=0.2, process_std=0.05,
    ...             pole=0.7, order=3, horizon=4, system="lti-6.1")
    >>> row = run_lti(task)
    >>> len(row["eig_real"]), bool(row["eig_err_max"] < 0.5), bool(row["fit_percent"] > 50)
    (3, True, True)
    """
    t0, c0 = time.perf_counter(), time.process_time()
    import auvsid
    from auvsid import metrics

    A, B, C, D = SYSTEMS[task["system"]]()
    n, m = B.shape
    l_ = C.shape[0]
    N = int(task["n_samples"])
    ss = np.random.SeedSequence(task["seed"], spawn_key=tuple(task["spawn_key"]))
    rng = np.random.default_rng(ss)
    with single_threaded_blas():
        u0 = coloured_input(rng, N, m, task["pole"])
        w = task["process_std"] * rng.standard_normal((N, n))
        y0 = simulate_lti(A, B, C, D, u0, w)
        u = u0 + task["input_std"] * rng.standard_normal((N, m))  # u = u0 + v_u
        y = y0 + task["output_std"] * rng.standard_normal((N, l_))  # y = y0 + v_y
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = auvsid.identify(u, y, method=METHODS[task["method"]],
                                    order=int(task["order"]), horizon=int(task["horizon"]))
        lam = _sorted_eigs(np.linalg.eigvals(model.A))
        true = _sorted_eigs(np.linalg.eigvals(A))
        u_val = coloured_input(rng, VALIDATION_SAMPLES, m, task["pole"])
        y_val = simulate_lti(A, B, C, D, u_val)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            y_hat = np.asarray(model.simulate(u_val), dtype=float)
        if np.all(np.isfinite(y_hat)):
            fit = float(np.mean(metrics.fit_percent(y_val, y_hat)))
        else:
            fit = float("nan")
    if lam.size != true.size:
        raise InputError(f"identified order {lam.size} differs from the system's {true.size}")
    return {
        "eig_real": lam.real.tolist(),
        "eig_imag": lam.imag.tolist(),
        "eig_bias": (lam.real - true.real).tolist(),  # Re λ̂_(i) - Re λ_(i), sorted
        "eig_err_max": metrics.eigenvalue_error(lam, true, "max"),
        "eig_err_mean": metrics.eigenvalue_error(lam, true, "mean"),
        "fit_percent": fit,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,  # below wall_s when the core was shared
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


_VALIDATION: dict = {}


def _vehicle_validation(vehicle: str):
    """Noise-free validation record of ``vehicle`` (made once per process)."""
    if vehicle not in _VALIDATION:
        from auvsid.experiments.data import open_loop_record

        _VALIDATION[vehicle] = open_loop_record(vehicle, VEHICLE_VALIDATION_S, noise=None)
    return _VALIDATION[vehicle]


def run_vehicle(task: dict) -> dict:
    """Simulate, identify and score one run of a vehicle study; one result row.

    Parameters
    ----------
    task : dict
        From :meth:`auvsid.parallel.Study.tasks` with ``system`` a vehicle name,
        ``input_snr_db``, ``output_snr_db``, ``n_samples`` (10 Hz samples), ``method``,
        ``order``, ``horizon``, ``seed``, ``spawn_key``.

    Returns
    -------
    dict
        ``fit_percent`` (mean free-run fit % of u, q, r on the validation record),
        ``wall_s``, ``worker``; the eigenvalue columns are None.

    Examples
    --------
    >>> task = dict(run_id="po-moesp/N600/snr30/r0", seed=1, spawn_key=(0, 0, 0),
    ...             method="po-moesp", n_samples=600, input_snr_db=30.0, output_snr_db=30.0,
    ...             order=6, horizon=10, system="remus100-fossen")
    >>> row = run_vehicle(task)
    >>> row["eig_real"] is None, bool(row["fit_percent"] > 20)
    (True, True)
    """
    t0, c0 = time.perf_counter(), time.process_time()
    import auvsid
    from auvsid import metrics
    from auvsid.experiments.data import open_loop_record
    from auvsid.sim import NoiseSpec

    ss = np.random.SeedSequence(task["seed"], spawn_key=tuple(task["spawn_key"]))
    sim_seed = int(ss.generate_state(1, dtype=np.uint32)[0])  # the simulator takes an int
    noise = NoiseSpec(process_std=list(VEHICLE_PROCESS_STD),
                      input_snr_db=float(task["input_snr_db"]),
                      output_snr_db=float(task["output_snr_db"]))
    with single_threaded_blas():
        rec = open_loop_record(task["system"], 0.1 * int(task["n_samples"]), noise=noise,
                               seed=sim_seed)
        kw = {}
        if VEHICLE_METHODS[task["method"]] is not None:
            kw = dict(method=VEHICLE_METHODS[task["method"]], order=int(task["order"]),
                      horizon=int(task["horizon"]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = auvsid.identify(rec.u, rec.y, dt=rec.dt, **kw)
            val = _vehicle_validation(task["system"])
            y_hat = np.asarray(model.simulate(val.u), dtype=float)
        cols = [["u", "v", "w", "p", "q", "r"].index(c) for c in VEHICLE_SCORED]
        y_val, y_hat = val.y[:, cols], y_hat[:, cols]
        fit = (float(np.mean(metrics.fit_percent(y_val, y_hat)))
               if np.all(np.isfinite(y_hat)) else float("nan"))
    return {"eig_real": None, "eig_imag": None, "eig_bias": None, "eig_err_max": None,
            "eig_err_mean": None, "fit_percent": fit, "wall_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
