"""Batch identification: MOESP (ordinary, PI, PO), EIV-MOESP, PBSID, state regression.

Thin estimator classes with scikit-learn conventions (``ecosystem.md`` §3) over the pure
kernels of :mod:`auvsid.kernels`, and the functional :func:`identify` (``api.md``).  Every
estimator returns a :class:`auvsid.model.HammersteinModel` in ``model_``; a linear model is
the same class with no basis.

>>> from auvsid.identify import MOESP
>>> MOESP(order=4, variant="pi")
MOESP(order=4, variant='pi')
"""

from __future__ import annotations

import sys as _sys
import types as _types

from auvsid.identify._base import ExcitationError, IdentificationWarning
from auvsid.identify.auto import METHODS, identify, register_strategy
from auvsid.identify.eiv import EIVMOESP
from auvsid.identify.moesp import MOESP
from auvsid.identify.pbsid import PBSID
from auvsid.identify.regression import StateRegression


class _CallableModule(_types.ModuleType):
    """``auvsid.identify`` is this sub-package *and* the function of ``api.md``: importing
    the sub-package binds the module to the name ``auvsid.identify``, so the module forwards
    calls to :func:`identify`."""

    def __call__(self, *args, **kwargs):
        return identify(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule

__all__ = [
    "EIVMOESP",
    "METHODS",
    "MOESP",
    "PBSID",
    "ExcitationError",
    "IdentificationWarning",
    "StateRegression",
    "identify",
    "register_strategy",
]

# the AUV-aware strategy of identify() (algorithms.md §10.4) registers itself on import; a
# plain import (not from-import) keeps the auvsid.auv <-> auvsid.identify cycle harmless
import auvsid.auv  # noqa: E402,F401
