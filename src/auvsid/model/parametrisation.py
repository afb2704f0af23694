"""Parameter vectors of models: a registry of parametrisations (to θ and back).

A parametrisation is a key and two functions: ``to_theta(model) -> (theta (p,), names)``
and ``from_theta(template, theta) -> model`` (a new model of the template's class, equal to
the template but for the parameters in θ).  The covariance of a refinement
(:attr:`model.uncertainty`, :class:`auvsid.model.uncertainty.ParameterUncertainty`) is
expressed in one registered parametrisation, so that anything computed from a model
(eigenvalues, frequency responses, free runs) can be propagated by rebuilding models from
perturbed vectors (docs/theory/pem.md, docs/theory/uncertainty.md).

Registered here:

``"hammerstein-full"``
    :class:`~auvsid.model.HammersteinModel`, full parametrisation
    θ = [vec A, vec M, vec C, vec N1 (, vec K), y_offset] (row-major; M = [M1 M2]; K only
    when the template carries a Kalman gain).  N2, the bases, the input offset and names
    are kept from the template; the output offset is a parameter (the feedback basis sees
    output deviations y - y_offset, docs/theory/pem.md).  The full parametrisation is not
    identifiable (any similarity x' = S⁻¹ x gives the same input-output model: n² directions
    of the Jacobian are null), which a covariance
    on the identifiable subspace handles (docs/theory/pem.md).

``"hammerstein-feedthrough"``
    As ``"hammerstein-full"`` with vec N2, the feedthrough of the feedback basis, after
    vec N1: θ = [vec A, vec M, vec C, vec N1, vec N2 (, vec K), y_offset] (the output
    solves y = C x + N1 ξ + N2 ζ⊥(y); docs/theory/pem.md).

Examples
--------
>>> from auvsid.model import HammersteinModel
>>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
>>> theta, names = to_theta(m, "hammerstein-full")
>>> theta.tolist(), names
([0.5, 1.0, 1.0, 0.0, 0.0], ['A[0,0]', 'M[0,0]', 'C[0,0]', 'N1[0,0]', 'y_offset[0]'])
>>> from_theta(m, [0.25, 1.0, 2.0, 0.0, 0.1], "hammerstein-full").y_offset.tolist()
[0.1]
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from auvsid._validation import InputError

__all__ = [
    "from_theta",
    "parametrisations",
    "register_parametrisation",
    "to_theta",
]

_REGISTRY: dict[str, tuple[Callable, Callable]] = {}


def register_parametrisation(key: str, to_theta_fn: Callable, from_theta_fn: Callable) -> None:
    """Register ``key``: ``to_theta_fn(model) -> (theta, names)``, ``from_theta_fn(template,
    theta) -> model``.  Re-registering a key replaces it."""
    if not isinstance(key, str) or not key:
        raise InputError(f"a parametrisation key must be a non-empty string, got {key!r}")
    if not callable(to_theta_fn) or not callable(from_theta_fn):
        raise InputError("to_theta_fn and from_theta_fn must be callables")
    _REGISTRY[key] = (to_theta_fn, from_theta_fn)


def parametrisations() -> list[str]:
    """The registered keys, sorted."""
    return sorted(_REGISTRY)


def _get(key):
    try:
        return _REGISTRY[key]
    except KeyError:
        raise InputError(f"unknown parametrisation {key!r}; registered: "
                         f"{', '.join(parametrisations())}") from None


def to_theta(model, key: str):
    """``(theta (p,), names (list of p str))`` of ``model`` in the parametrisation ``key``."""
    theta, names = _get(key)[0](model)
    theta = np.asarray(theta, dtype=float).ravel()
    if len(names) != theta.shape[0]:
        raise InputError(f"parametrisation {key!r} gave {theta.shape[0]} values and "
                         f"{len(names)} names")
    return theta, list(names)


def from_theta(template_model, theta, key: str):
    """A new model like ``template_model`` with the parameters ``theta`` of ``key``."""
    theta = np.asarray(theta, dtype=float).ravel()
    if not np.all(np.isfinite(theta)):
        raise InputError("theta contains NaN or inf")
    return _get(key)[1](template_model, theta)


# ----------------------------------------------------------------------------- Hammerstein
def hammerstein_blocks(model, with_k=None, with_n2=False):
    """The matrices of ``"hammerstein-full"`` (with ``with_n2``: of
    ``"hammerstein-feedthrough"``) in order: list of (name, array)."""
    if with_k is None:
        with_k = model.K is not None
    blocks = [("A", model.A), ("M", model.M), ("C", model.C), ("N1", model.N1)]
    if with_n2:
        blocks.append(("N2", model.N2))
    if with_k:
        if model.K is None:
            raise InputError("the model carries no Kalman gain K")
        blocks.append(("K", model.K))
    return blocks


def _hammerstein_to_theta(model, with_n2=False):
    theta, names = [], []
    for name, a in hammerstein_blocks(model, with_n2=with_n2):
        theta.append(np.asarray(a, float).ravel())
        names += [f"{name}[{i},{j}]" for i in range(a.shape[0]) for j in range(a.shape[1])]
    theta.append(np.asarray(model.y_offset, float).ravel())
    names += [f"y_offset[{i}]" for i in range(model.n_outputs)]
    return np.concatenate(theta), names


def _hammerstein_from_theta(template, theta, with_n2=False):
    from auvsid.model.base import StabilityWarning
    from auvsid.model.hammerstein import HammersteinModel

    blocks = hammerstein_blocks(template, with_n2=with_n2)
    p = sum(a.size for _, a in blocks) + template.n_outputs
    if theta.shape[0] != p:
        key = "hammerstein-feedthrough" if with_n2 else "hammerstein-full"
        raise InputError(f"theta has {theta.shape[0]} values, the model's "
                         f"{key!r} parametrisation {p}")
    d = template.to_dict()
    d.pop("uncertainty", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        m = HammersteinModel.from_dict({**d, "known_unstable": True})
    off = 0
    vals = {}
    for name, a in blocks:
        vals[name] = theta[off:off + a.size].reshape(a.shape).copy()
        off += a.size
    r1 = template.N1.shape[1]
    m.A, m.C = vals["A"], vals["C"]
    m.M = vals["M"]
    N = np.array(template.N, dtype=float)
    N[:, :r1] = vals["N1"]
    if "N2" in vals:
        N[:, r1:] = vals["N2"]
    m.N = N
    if "K" in vals:
        m.K = vals["K"]
    m.y_offset = theta[off:off + template.n_outputs].copy()
    m.known_unstable = template.known_unstable
    return m


register_parametrisation("hammerstein-full", _hammerstein_to_theta, _hammerstein_from_theta)
register_parametrisation("hammerstein-feedthrough",
                         lambda model: _hammerstein_to_theta(model, with_n2=True),
                         lambda template, theta: _hammerstein_from_theta(template, theta,
                                                                         with_n2=True))
