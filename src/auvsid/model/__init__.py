"""Identified models: one protocol, sibling model classes, free functions, files, exports.

- :class:`Model` -- the protocol every model implements (dt, names, sizes, ``step``,
  ``simulate``, ``predict``, ``estimate_x0``, ``to_dict``);
- :class:`HammersteinModel` -- the Hammerstein model with nonlinear feedback (Yan et al.
  2014, eq. 8; docs/theory/hammerstein.md); its sibling, the AUV-aware lifted model, is
  :class:`auvsid.auv.model.AUVLiftedModel` (docs/theory/auv-model.md);
- :class:`PolynomialModel` -- the input-output families ARX, ARMAX, OE and BJ
  (docs/theory/polynomial.md);
- :func:`simulate` (returns a :class:`Response` with t, u, y, x, after python-control's
  ``forced_response``), :func:`predict`, :func:`estimate_x0` -- free functions over the
  protocol, which the methods of the same names wrap;
- :func:`load_model`, :func:`model_from_dict`, :func:`register_model_type`,
  :func:`model_types` -- versioned JSON (:data:`FORMAT_VERSION`; every file of release
  0.1.0 loads), in :mod:`auvsid.model.io`;
- :func:`estimate_kalman_gain`, :func:`kalman_filter`, :func:`kalman_smoother`,
  :func:`steady_state_gain` -- the innovation form (the gain ``K`` a model carries, the
  Kalman filter and RTS smoother over a log), in :mod:`auvsid.model.kalman`
  (docs/theory/kalman.md);
- :class:`ParameterUncertainty` (``model.uncertainty``) and its propagation,
  :func:`eigenvalue_band`, :func:`frequency_band`, :func:`curve_band`,
  :func:`simulation_band`, in :mod:`auvsid.model.uncertainty` (docs/theory/uncertainty.md);
- exports in :mod:`auvsid.model.interop`, figures in :mod:`auvsid.model.plots`.
"""

from __future__ import annotations

from auvsid.model.base import (
    DIVERGENCE_FACTOR,
    DivergenceWarning,
    LiftedLinearPart,
    Model,
    Response,
    StabilityWarning,
)
from auvsid.model.hammerstein import HammersteinModel
from auvsid.model.interop import to_control, to_mat, to_scipy
from auvsid.model.io import (
    FORMAT_VERSION,
    SCHEMA_VERSION,
    load_model,
    model_from_dict,
    model_types,
    register_model_type,
    save_model,
)
from auvsid.model.kalman import (
    StateEstimate,
    estimate_kalman_gain,
    innovation_covariances,
    kalman_filter,
    kalman_smoother,
    steady_state_gain,
)
from auvsid.model.plots import plot_nonlinearities
from auvsid.model.polynomial import PolynomialModel
from auvsid.model.simulation import (
    closed_loop,
    estimate_x0,
    linear_response,
    observability,
    observability_index,
    observer_taps,
    predict,
    separate_rank1,
    similarity,
    simulate,
    x0_least_squares,
)
from auvsid.model.uncertainty import (
    ParameterUncertainty,
    curve_band,
    eigenvalue_band,
    eigenvalue_contains,
    frequency_band,
    simulation_band,
)

__all__ = [
    "DIVERGENCE_FACTOR",
    "FORMAT_VERSION",
    "SCHEMA_VERSION",
    "DivergenceWarning",
    "HammersteinModel",
    "LiftedLinearPart",
    "Model",
    "ParameterUncertainty",
    "PolynomialModel",
    "Response",
    "StabilityWarning",
    "StateEstimate",
    "closed_loop",
    "curve_band",
    "eigenvalue_band",
    "eigenvalue_contains",
    "estimate_kalman_gain",
    "estimate_x0",
    "frequency_band",
    "innovation_covariances",
    "kalman_filter",
    "kalman_smoother",
    "linear_response",
    "load_model",
    "model_from_dict",
    "model_types",
    "observability",
    "observability_index",
    "observer_taps",
    "plot_nonlinearities",
    "predict",
    "register_model_type",
    "save_model",
    "separate_rank1",
    "similarity",
    "simulate",
    "simulation_band",
    "steady_state_gain",
    "to_control",
    "to_mat",
    "to_scipy",
    "x0_least_squares",
]
