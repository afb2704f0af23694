"""Batch identification: MOESP (ordinary, PI, PO), EIV-MOESP, PBSID, state regression, NARX.

Thin estimator classes with scikit-learn conventions over the pure kernels of
:mod:`auvsid.kernels`, and the functional :func:`identify`.  The subspace and regression
estimators return a :class:`auvsid.model.HammersteinModel` in ``model_`` (a linear model is
the same class with no basis); :class:`NARX` returns a :class:`auvsid.model.narx.NARXModel`.
Strategies for structured data (the AUV-aware model) are listed by name in
:data:`auvsid.identify.auto.STRATEGIES` and imported only when :func:`identify` runs, so this
package imports neither :mod:`auvsid.auv` nor the simulator.

>>> from auvsid.identify import MOESP
>>> MOESP(order=4, variant="pi")
MOESP(order=4, variant='pi')
"""

from __future__ import annotations

import sys as _sys
import types as _types

from auvsid.identify._base import ExcitationError, IdentificationWarning
from auvsid.identify.auto import METHODS, STRATEGIES, identify, register_strategy
from auvsid.identify.eiv import EIVMOESP
from auvsid.identify.moesp import MOESP
from auvsid.identify.narx import NARX
from auvsid.identify.pbsid import PBSID
from auvsid.identify.pem import refine
from auvsid.identify.pnlss import PNLSS
from auvsid.identify.polynomial import ARMAX, ARX, BJ, OE, select_orders
from auvsid.identify.regression import StateRegression


class _CallableModule(_types.ModuleType):
    """``auvsid.identify`` is this sub-package *and* the function ``auvsid.identify(u, y)``:
    importing the sub-package binds the module to the name ``auvsid.identify``, so the module
    forwards calls to :func:`identify`."""

    def __call__(self, *args, **kwargs):
        return identify(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule

__all__ = [
    "ARMAX",
    "ARX",
    "BJ",
    "EIVMOESP",
    "METHODS",
    "MOESP",
    "NARX",
    "OE",
    "STRATEGIES",
    "PBSID",
    "PNLSS",
    "ExcitationError",
    "IdentificationWarning",
    "StateRegression",
    "identify",
    "refine",
    "register_strategy",
    "select_orders",
]
