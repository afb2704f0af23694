"""Bootstrap of any estimator's fit, on the project's executors (synchronous or Dask).

Where no closed-form covariance exists (ridge or instrumental-variable estimates, subspace
projections, a search over structures), the spread of the estimate is measured by refitting
on resampled data (Efron & Tibshirani 1993, *An Introduction to the Bootstrap*, ch. 8–9;
Künsch 1989, *Ann. Statist.* 17, 1217–1241, for the moving-block bootstrap; Ljung 1999,
§9.6; docs/theory/uncertainty.md):

- ``kind="residual"``: the free run ŷ of the fitted model on the recorded inputs is kept
  and its residuals e = y − ŷ are resampled in moving blocks (length 1: the ordinary
  residual bootstrap; longer blocks keep the residual colour); each replicate is
  y* = ŷ + e* on the same inputs;
- ``kind="block"``: blocks of the record (u, y) are drawn with replacement and handed to
  the estimator as that many experiments (no regression row spans two blocks).

Each replicate is one task of :func:`auvsid.parallel.executor.open_executor`
(``scheduler="synchronous"``, ``"local"`` or a Dask address); its seed is spawned from one
:class:`numpy.random.SeedSequence`, so the result does not depend on the scheduler.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from auvsid._validation import InputError, as_matrix

__all__ = ["BootstrapResult", "bootstrap"]


@dataclass
class BootstrapResult:
    """Replicates of a bootstrap (:func:`bootstrap`).

    Attributes
    ----------
    model : the fit on the original data
    kind : str
    block_length : int
    eigenvalues : ndarray, shape (n_ok, n) complex, or None
        Each replicate's eigenvalues paired with the original fit's (minimum total distance).
    predictions : ndarray, shape (n_ok, n_pred, l), or None
        Each replicate's free run on ``u_pred``.
    theta : ndarray, shape (n_ok, p), or None
        Each replicate's parameters in ``parametrisation``.
    uncertainty : ParameterUncertainty or None
        θ of the original fit with the replicates' sample covariance (method "bootstrap"):
        the propagation functions of :mod:`auvsid.model.uncertainty` accept it.
    errors : list of str
        One line per failed replicate.
    """

    model: object
    kind: str
    block_length: int
    eigenvalues: np.ndarray | None
    predictions: np.ndarray | None
    theta: np.ndarray | None
    uncertainty: object
    errors: list = field(default_factory=list)

    @property
    def n_ok(self) -> int:
        for a in (self.eigenvalues, self.predictions, self.theta):
            if a is not None:
                return a.shape[0]
        return 0

    def eigenvalue_band(self, level=0.95):
        """Percentile intervals of Re, Im and |λ| of each eigenvalue, and the (Re, Im)
        covariance, in the layout of :func:`auvsid.model.uncertainty.eigenvalue_band`."""
        if self.eigenvalues is None:
            raise InputError("the bootstrap recorded no eigenvalues (the model has no A)")
        ev = self.eigenvalues
        a = 0.5 * (1.0 - _level(level))
        parts = np.stack([ev.real, ev.imag, np.abs(ev)], axis=-1)  # (n_ok, n, 3)
        lo, hi = np.quantile(parts, [a, 1 - a], axis=0)
        d = parts[..., :2] - parts[..., :2].mean(axis=0)
        cov = np.einsum("sni,snj->nij", d, d) / max(ev.shape[0] - 1, 1)
        return {"eigenvalues": _eigs(self.model), "covariance": cov,
                "std": np.sqrt(np.einsum("nii->ni", cov)),
                "real": np.column_stack([lo[:, 0], hi[:, 0]]),
                "imag": np.column_stack([lo[:, 1], hi[:, 1]]),
                "modulus": np.column_stack([lo[:, 2], hi[:, 2]]),
                "level": float(level), "method": "bootstrap", "n_failed": len(self.errors)}

    def prediction_band(self, level=0.95):
        """Pointwise percentile band of the replicates' free runs on ``u_pred``:
        ``{"lower", "upper", "std"}`` (n_pred, l) and ``"median"``."""
        if self.predictions is None:
            raise InputError("the bootstrap recorded no predictions (pass u_pred)")
        a = 0.5 * (1.0 - _level(level))
        P = self.predictions
        lo, med, hi = np.nanquantile(P, [a, 0.5, 1 - a], axis=0)
        return {"lower": lo, "upper": hi, "median": med, "std": np.nanstd(P, axis=0, ddof=1),
                "level": float(level), "method": "bootstrap", "n_failed": len(self.errors)}


def _level(level):
    level = float(level)
    if not 0.0 < level < 1.0:
        raise InputError(f"level must lie in (0, 1), got {level}")
    return level


def _eigs(model):
    if hasattr(model, "eigenvalues"):
        return np.asarray(model.eigenvalues(), dtype=complex)
    if hasattr(model, "A"):
        return np.linalg.eigvals(np.asarray(model.A))
    return None


def _fit(estimator, u, y, dt):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if hasattr(estimator, "fit") and hasattr(estimator, "get_params"):
            est = type(estimator)(**estimator.get_params())  # a fresh clone per replicate
            return est.fit(u, y, dt).model_
        return estimator(u, y, dt)


def _blocks(rng, n, b):
    """Start indices of ceil(n / b) moving blocks of length b drawn with replacement."""
    k = int(np.ceil(n / b))
    return rng.integers(0, n - b + 1, size=k)


def _replicate(task):
    """One bootstrap replicate (module level: picklable for Dask)."""
    from auvsid.model.uncertainty import _match

    rng = np.random.default_rng(task["seed"])
    u, y, dt, b = task["u"], task["y"], task["dt"], task["block_length"]
    n = u.shape[0]
    if task["kind"] == "residual":
        e = task["residuals"]
        idx = np.concatenate([np.arange(s, s + b) for s in _blocks(rng, n, b)])[:n]
        model = _fit(task["estimator"], u, task["y_hat"] + e[idx], dt)
    else:
        starts = _blocks(rng, n, b)
        model = _fit(task["estimator"], [u[s:s + b] for s in starts],
                     [y[s:s + b] for s in starts], dt)
    out = {}
    if task["ref_eigs"] is not None:
        ev = _eigs(model)
        if ev is None or ev.shape != task["ref_eigs"].shape:
            raise InputError(f"the replicate's model has {None if ev is None else ev.size} "
                             f"eigenvalues, the original {task['ref_eigs'].size}")
        out["eigenvalues"] = _match(task["ref_eigs"], ev)
    if task["u_pred"] is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out["prediction"] = np.asarray(model.simulate(task["u_pred"], **task["sim_kw"]))
    if task["parametrisation"] is not None:
        from auvsid.model.parametrisation import to_theta

        out["theta"] = to_theta(model, task["parametrisation"])[0]
    return out


def bootstrap(estimator, u, y, dt=1.0, *, n_boot=100, kind="residual", block_length=None,
              u_pred=None, parametrisation=None, scheduler="synchronous", n_workers=None,
              rng=0, sim_kwargs=None, max_attempts=1):
    """Refit ``estimator`` on ``n_boot`` resampled records; the spread of the replicates.

    Parameters
    ----------
    estimator : an auvsid estimator (``fit(u, y, dt)`` setting ``model_``; cloned per
        replicate from ``get_params()``) or a callable ``fit(u, y, dt) -> model``
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l)
    dt : float
    n_boot : int
        Replicates (>= 2).
    kind : {"residual", "block"}
        See the module docstring.
    block_length : int, optional
        Moving-block length. Default for ``"residual"``: L + 1 with L the Bartlett lag
        window of the free-run residuals by Andrews' rule
        (:func:`auvsid.kernels.covariance.andrews_lags`; 1 for white residuals); for
        ``"block"``: n_samples // 10.
    u_pred : array_like, shape (n_pred, m), optional
        Inputs of the free runs recorded per replicate (default: ``u``).
    parametrisation : str, optional
        Registered key (:mod:`auvsid.model.parametrisation`) whose θ is recorded per
        replicate; default: that of ``model.uncertainty`` when the fit carries one. Give it
        only for parametrisations that are unique (a state-space form fixed up to similarity
        is not: its eigenvalues and free runs are the invariant quantities).
    scheduler : str
        ``"synchronous"``, ``"local"`` or a Dask address (:func:`open_executor`).
    n_workers : int, optional
        Workers of a local cluster.
    rng : int or numpy.random.SeedSequence
        Root of the replicates' seeds.
    sim_kwargs : dict, optional
        Options of ``model.simulate`` (``y_init=...``) for the residuals and predictions.
    max_attempts : int
        Attempts per replicate (a replicate whose fit fails is reported in ``errors``).

    Returns
    -------
    BootstrapResult
    """
    from auvsid.kernels.covariance import andrews_lags
    from auvsid.model.uncertainty import ParameterUncertainty
    from auvsid.parallel.executor import open_executor

    if isinstance(u, (list, tuple)) or isinstance(y, (list, tuple)):
        raise InputError("bootstrap takes one record (u, y arrays); several experiments are "
                         "resampled by kind='block' on each")
    u = as_matrix("u", u)
    y = as_matrix("y", y)
    if u.shape[0] != y.shape[0]:
        raise InputError(f"u and y must have the same number of samples, got {u.shape[0]} "
                         f"and {y.shape[0]}")
    if kind not in ("residual", "block"):
        raise InputError(f"kind must be 'residual' or 'block', got {kind!r}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, (int, np.integer)) or n_boot < 2:
        raise InputError(f"n_boot must be an integer >= 2, got {n_boot!r}")
    sim_kw = dict(sim_kwargs or {})
    n = u.shape[0]
    model = _fit(estimator, u, y, dt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        y_hat = np.asarray(model.simulate(u, **sim_kw))
    if not np.all(np.isfinite(y_hat)):
        raise InputError("the fitted model's free run on u is not finite: a residual "
                         "bootstrap needs a model that runs the record")
    resid = y - y_hat
    if block_length is None:
        b = andrews_lags(resid) + 1 if kind == "residual" else max(n // 10, 1)
    else:
        b = int(block_length)
    if not 1 <= b <= n:
        raise InputError(f"block_length must lie in [1, {n}], got {block_length}")
    if parametrisation is None and getattr(model, "uncertainty", None) is not None:
        parametrisation = model.uncertainty.parametrisation
    u_pred = u if u_pred is None else as_matrix("u_pred", u_pred, u.shape[1])
    ref = _eigs(model)
    seeds = np.random.SeedSequence(rng).spawn(int(n_boot)) if not isinstance(
        rng, np.random.SeedSequence) else rng.spawn(int(n_boot))
    base = {"u": u, "y": y, "dt": dt, "kind": kind, "block_length": b, "y_hat": y_hat,
            "residuals": resid, "estimator": estimator, "ref_eigs": ref, "u_pred": u_pred,
            "parametrisation": parametrisation, "sim_kw": sim_kw}
    tasks = [{**base, "run_id": i, "seed": s} for i, s in enumerate(seeds)]
    results, errors = {}, []
    with open_executor(scheduler, n_workers, command="bootstrap") as ex:
        for o in ex.map_unordered(_replicate, tasks, max_attempts=max_attempts):
            if o.error is None:
                results[o.task["run_id"]] = o.result
            else:
                errors.append(f"replicate {o.task['run_id']}: {o.error}")
    if len(results) < 2:
        raise InputError(f"only {len(results)} of {n_boot} replicates succeeded: "
                         + ("; ".join(errors[:3]) or "no error recorded"))
    ok = [results[i] for i in sorted(results)]

    def stack(key):
        return np.stack([r[key] for r in ok]) if key in ok[0] else None

    theta = stack("theta")
    unc = None
    if theta is not None:
        from auvsid.model.parametrisation import to_theta

        th0, names = to_theta(model, parametrisation)
        cov = np.cov(theta.T, ddof=1).reshape(th0.size, th0.size)
        unc = ParameterUncertainty(th0, cov, names, parametrisation, "bootstrap",
                                   {"kind": kind, "block_length": b, "n_boot": int(n_boot),
                                    "n_ok": len(ok)})
    return BootstrapResult(model, kind, b, stack("eigenvalues"), stack("prediction"), theta,
                           unc, errors)
