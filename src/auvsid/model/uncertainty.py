"""Parameter uncertainty of an identified model, and its propagation.

:class:`ParameterUncertainty` holds an estimate θ (p,), its covariance (p, p), the names
of the parameters, the key of the parametrisation that maps θ to a model
(:mod:`auvsid.model.parametrisation`) and the method that produced the covariance. A
model carries it as ``model.uncertainty`` (None when unknown), saved and loaded with the
model. docs/theory/uncertainty.md gives the formulas and the literature.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auvsid._validation import InputError
from auvsid.model.base import json_safe

__all__ = ["ParameterUncertainty"]


def _rng(rng):
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


@dataclass(frozen=True, eq=False)
class ParameterUncertainty:
    """An estimate θ with its covariance, named parameters and parametrisation key.

    Parameters
    ----------
    theta : array_like, shape (p,)
    covariance : array_like, shape (p, p)
        Symmetric positive semi-definite (a tolerance of 1e-8 relative to the largest
        variance is accepted and symmetrised away).
    names : list of str, length p
    parametrisation : str
        Key of the registered parametrisation that rebuilds a model from θ.
    method : str
        How the covariance was obtained ("gauss-newton", "sandwich", "least-squares",
        "bootstrap", ...).
    info : dict, optional
        JSON-safe details (degrees of freedom, lag window, rank, number of resamples, ...).

    Examples
    --------
    >>> pu = ParameterUncertainty([1.0, 2.0], [[0.04, 0.0], [0.0, 0.25]], ["a", "b"],
    ...                           "demo", "least-squares")
    >>> pu.std().tolist(), pu.sample(3, 0).shape
    ([0.2, 0.5], (3, 2))
    """

    theta: np.ndarray
    covariance: np.ndarray
    names: list
    parametrisation: str
    method: str
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        theta = np.array(self.theta, dtype=float).reshape(-1)
        p = theta.size
        cov = np.array(self.covariance, dtype=float)
        if cov.shape != (p, p):
            raise InputError(f"covariance must have shape ({p}, {p}) for {p} parameters, "
                             f"got {cov.shape}")
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(cov))):
            raise InputError("theta or covariance contains NaN or inf")
        scale = max(float(np.max(np.abs(np.diag(cov)))) if p else 0.0, 1e-300)
        if np.max(np.abs(cov - cov.T), initial=0.0) > 1e-8 * scale:
            raise InputError("covariance must be symmetric")
        cov = 0.5 * (cov + cov.T)
        if p and np.linalg.eigvalsh(cov)[0] < -1e-8 * scale:
            raise InputError("covariance must be positive semi-definite")
        names = [str(n) for n in self.names]
        if len(names) != p:
            raise InputError(f"names must have {p} entries, got {len(names)}")
        if not isinstance(self.parametrisation, str) or not self.parametrisation:
            raise InputError("parametrisation must be a non-empty string key")
        theta.setflags(write=False)
        cov.setflags(write=False)
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "method", str(self.method))
        object.__setattr__(self, "info", json_safe(dict(self.info or {}), "uncertainty info"))

    @property
    def n_params(self) -> int:
        return self.theta.size

    def std(self) -> np.ndarray:
        """Standard deviations, shape (p,)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def correlation(self) -> np.ndarray:
        """Correlation matrix, shape (p, p) (rows and columns of zero variance are 0, with 1
        on the diagonal)."""
        s = self.std()
        inv = np.divide(1.0, s, out=np.zeros_like(s), where=s > 0)
        R = self.covariance * inv[:, None] * inv[None, :]
        np.fill_diagonal(R, 1.0)
        return np.clip(R, -1.0, 1.0)

    def interval(self, level=0.95):
        """Two-sided normal intervals θ_i ± z σ_i, shape (p, 2)."""
        from scipy.stats import norm

        z = float(norm.ppf(0.5 + 0.5 * _check_level(level)))
        s = self.std()
        return np.column_stack([self.theta - z * s, self.theta + z * s])

    def factor(self) -> np.ndarray:
        """F (p, rank) with F F^T = covariance (eigen-decomposition; null directions dropped)."""
        w, Q = np.linalg.eigh(self.covariance)
        keep = w > 1e-12 * max(float(w[-1]) if w.size else 0.0, 1e-300)
        return Q[:, keep] * np.sqrt(w[keep])

    def sample(self, n, rng=None) -> np.ndarray:
        """n draws from N(θ, covariance), shape (n, p); ``rng`` a seed or a Generator."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InputError(f"n must be a non-negative integer, got {n!r}")
        F = self.factor()
        z = _rng(rng).standard_normal((int(n), F.shape[1]))
        return self.theta[None, :] + z @ F.T

    def to_dict(self) -> dict:
        """Plain-JSON description (inverse: :meth:`from_dict`)."""
        return {"theta": self.theta.tolist(), "covariance": self.covariance.tolist(),
                "names": list(self.names), "parametrisation": self.parametrisation,
                "method": self.method, "info": json_safe(self.info, "uncertainty info")}

    @classmethod
    def from_dict(cls, d) -> ParameterUncertainty:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict):
            raise InputError(f"an uncertainty description must be a dict, got {type(d)}")
        try:
            return cls(d["theta"], d["covariance"], d["names"], d["parametrisation"],
                       d["method"], d.get("info") or {})
        except KeyError as exc:
            raise InputError(f"uncertainty description lacks the key {exc.args[0]!r}") from None

    def __repr__(self):
        return (f"ParameterUncertainty(p={self.n_params}, parametrisation="
                f"{self.parametrisation!r}, method={self.method!r})")


def _check_level(level):
    level = float(level)
    if not 0.0 < level < 1.0:
        raise InputError(f"level must lie in (0, 1), got {level}")
    return level
