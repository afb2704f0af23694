"""Pure ndarray kernels: one implementation of each formula of the package.

Nothing here imports from the rest of :mod:`auvsid` (only the optional-numba shim): every
function takes and returns plain arrays, so the batch estimators (:mod:`auvsid.identify`),
the recursive layer and the models share one code path for each piece of math:

- :mod:`~auvsid.kernels.hankel` -- block-Hankel rows formed on the fly, and the data of
  several experiments stacked without a row spanning two of them;
- :mod:`~auvsid.kernels.qr` -- chunked R-factor compression of the data;
- :mod:`~auvsid.kernels.subspace` -- MOESP (ordinary, PI, PO), Chou-Verhaegen EIV and PBSID
  statistics read from the R factor (docs/theory/moesp.md, eiv.md, pbsid.md);
- :mod:`~auvsid.kernels.extract` -- Gamma -> (A, C) by shift invariance;
- :mod:`~auvsid.kernels.bd` -- (B, D) = (M, N) by the null-space route and by output-error
  regression;
- :mod:`~auvsid.kernels.experiments` -- the output-error route over several experiments
  (common B, D, one initial state per experiment);
- :mod:`~auvsid.kernels.order` -- order from the singular values;
- :mod:`~auvsid.kernels.basis` -- the trigonometric basis, its deflation and de-attenuation
  (docs/theory/hammerstein.md);
- :mod:`~auvsid.kernels.freerun` -- the free run of the Hammerstein model with feedback;
- :mod:`~auvsid.kernels.covariance` -- the Gauss-Newton / sandwich parameter covariance
  and the least-squares covariance from an R factor (docs/theory/uncertainty.md);
- :mod:`~auvsid.kernels.jsonable` -- NumPy values to plain JSON types.

The names below are imported on first use, so importing one kernel module does not load
the others (nor SciPy).
"""

from __future__ import annotations

import importlib

#: public name -> defining submodule
_LAZY = {
    "ac_from_gamma": "extract",
    "bd_nullspace": "bd",
    "bd_output_error": "bd",
    "block_hankel": "hankel",
    "bd_output_error_experiments": "experiments",
    "compress": "qr",
    "compress_experiments": "hankel",
    "experiment_bounds": "hankel",
    "gauss_newton_covariance": "covariance",
    "eiv_statistics": "subspace",
    "hankel_rows": "hankel",
    "least_squares_covariance": "covariance",
    "moesp_statistics": "subspace",
    "n_columns": "hankel",
    "observability": "extract",
    "order_from_singular_values": "order",
    "pbsid_fit_from_r": "subspace",
    "r_update": "qr",
}

__all__ = [
    "ac_from_gamma",
    "bd_nullspace",
    "bd_output_error",
    "block_hankel",
    "bd_output_error_experiments",
    "compress",
    "compress_experiments",
    "experiment_bounds",
    "eiv_statistics",
    "gauss_newton_covariance",
    "hankel_rows",
    "least_squares_covariance",
    "moesp_statistics",
    "n_columns",
    "observability",
    "order_from_singular_values",
    "pbsid_fit_from_r",
    "r_update",
]


def __getattr__(name: str):
    try:
        sub = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'auvsid.kernels' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"auvsid.kernels.{sub}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
