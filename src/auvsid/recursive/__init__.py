"""Recursive identification: the corrected PM-EIV and its baselines (``algorithms.md`` §4, §5).

- :class:`PMEIV` -- recursive errors-in-variables propagator method (§4.9), the implementable
  form of the seed's recursion;
- :class:`RecursivePOMOESP` -- Lovera-style recursive PO-MOESP: Givens update of the data
  factor and (EIV-)PAST subspace tracking (§4.2 O1, §5);
- :class:`RPBSID` -- recursive predictor-based subspace identification (VARX RLS with a fixed
  state selection, Houtzager et al., §5).

All share the contract of :class:`~auvsid.recursive._base.RecursiveEstimator`: ``initialize``,
``update``, ``update_block`` (identical to a loop of ``update``), ``reset``, ``model_``,
``eigenvalues_``; history only through a callback such as :class:`Recorder`.

>>> from auvsid.recursive import PMEIV
>>> PMEIV(order=6, horizon=3, past=3, forgetting=0.999, harmonics=4, feedback_harmonics=4)
PMEIV(order=6, past=3, forgetting=0.999, harmonics=4, feedback_harmonics=4)
"""

from __future__ import annotations

from auvsid.recursive._base import Recorder, RecursiveEstimator, clone
from auvsid.recursive.past import RecursivePOMOESP
from auvsid.recursive.pmeiv import PMEIV
from auvsid.recursive.rpbsid import RPBSID

__all__ = ["PMEIV", "RPBSID", "Recorder", "RecursiveEstimator", "RecursivePOMOESP", "clone"]
