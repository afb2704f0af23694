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

from auvsid.identify._base import ExcitationError, IdentificationWarning
from auvsid.identify.auto import METHODS, identify, register_strategy
from auvsid.identify.eiv import EIVMOESP
from auvsid.identify.moesp import MOESP
from auvsid.identify.pbsid import PBSID
from auvsid.identify.regression import StateRegression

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
