"""Pure ndarray kernels of the subspace identification methods.

Nothing here imports from the rest of :mod:`auvsid`: every function takes and returns plain
arrays, so the batch estimators (:mod:`auvsid.identify`) and the recursive layer share one
code path for each piece of math (``ecosystem.md`` §3.2 rule 3):

- :mod:`~auvsid.kernels.hankel` -- block-Hankel rows formed on the fly (``algorithms.md`` §0.2);
- :mod:`~auvsid.kernels.qr` -- chunked R-factor compression of the data (§2.6);
- :mod:`~auvsid.kernels.subspace` -- MOESP (ordinary, PI, PO), Chou-Verhaegen EIV and PBSID
  statistics read from the R factor (§2.2, §2.3, §3.3);
- :mod:`~auvsid.kernels.extract` -- Gamma -> (A, C) by shift invariance (§2.2 step 4);
- :mod:`~auvsid.kernels.bd` -- (B, D) = (M, N) by the null-space route and by output-error
  regression (§2.4);
- :mod:`~auvsid.kernels.order` -- order from the singular values (§2.5).
"""

from __future__ import annotations

from auvsid.kernels.bd import bd_nullspace, bd_output_error
from auvsid.kernels.extract import ac_from_gamma, observability
from auvsid.kernels.hankel import block_hankel, hankel_rows, n_columns
from auvsid.kernels.order import order_from_singular_values
from auvsid.kernels.qr import compress, r_update
from auvsid.kernels.subspace import (
    eiv_statistics,
    moesp_statistics,
    pbsid_fit_from_r,
)

__all__ = [
    "ac_from_gamma",
    "bd_nullspace",
    "bd_output_error",
    "block_hankel",
    "compress",
    "eiv_statistics",
    "hankel_rows",
    "moesp_statistics",
    "n_columns",
    "observability",
    "order_from_singular_values",
    "pbsid_fit_from_r",
    "r_update",
]
