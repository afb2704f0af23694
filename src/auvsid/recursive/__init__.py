"""Recursive identification: the corrected PM-EIV and its baselines.

- :class:`PMEIV` -- recursive errors-in-variables propagator method, the implementable form
  of the seed's recursion (Yan, Wu, Zhou & Hao 2014; Mercere, Lecoeuche & Lovera 2004);
- :class:`RecursivePOMOESP` -- Lovera-style recursive PO-MOESP: Givens update of the data
  factor and (EIV-)PAST subspace tracking (Lovera, Gustafsson & Verhaegen 2000);
- :class:`RPBSID` -- recursive predictor-based subspace identification (square-root VARX RLS
  with a fixed state selection, Houtzager, van Wingerden & Verhaegen 2009).

All share the contract of :class:`~auvsid.recursive._base.RecursiveContract`:
``initialize``, ``update``, ``update_block`` (identical to a loop of ``update``), ``reset``,
``model_``, ``eigenvalues_``; history only through a callback such as :class:`Recorder`;
optional :class:`ChangeDetection` (residual CUSUM with restart).  Every recursive estimator
of the package (the AUV-aware :class:`auvsid.auv.LiftedRLS` and
:class:`auvsid.auv.FinEffectivenessRLS` included) is listed by
:func:`auvsid.registry.recursive_estimators`; the forms and why they are numerically sound:
``docs/theory/recursive.md``.
"""

from __future__ import annotations

from auvsid.recursive._base import (
    ChangeDetection,
    Recorder,
    RecursiveContract,
    RecursiveEstimator,
    clone,
)
from auvsid.recursive.past import RecursivePOMOESP
from auvsid.recursive.pmeiv import PMEIV
from auvsid.recursive.rpbsid import RPBSID

__all__ = ["ChangeDetection", "PMEIV", "RPBSID", "Recorder", "RecursiveContract",
           "RecursiveEstimator", "RecursivePOMOESP", "clone"]
