"""The one list of the package's public estimators, found by introspection.

An estimator is public when a module of :data:`ESTIMATOR_MODULES` exports it in ``__all__``;
it is a *batch* estimator when it has ``fit`` and no ``update`` (scikit-learn's conventions:
``fit(u, y, dt)`` returns ``self`` with ``model_`` set), and a *recursive* one when it has
``update`` (river's conventions: ``update``, ``update_block``, ``model_``).  Abstract bases
(those without their own ``__init__``, such as
:class:`~auvsid.recursive._base.RecursiveEstimator`) are not estimators.  The contract test
suites (``tests/contract/``) run over these lists, so a newly exported estimator is checked
without being added to any test by hand.

The estimator modules are imported when a function here is first called, not when this
module is imported.

>>> [c.__name__ for c in batch_estimators()][:5]
['ARMAX', 'ARX', 'BJ', 'EIVMOESP', 'MOESP']
"""

from __future__ import annotations

import importlib
import inspect

__all__ = ["ESTIMATOR_MODULES", "batch_estimators", "estimators", "recursive_estimators"]

#: the modules whose ``__all__`` lists public estimators
ESTIMATOR_MODULES = ("auvsid.identify", "auvsid.recursive", "auvsid.auv")


def _is_estimator(obj) -> bool:
    from auvsid.identify._base import BaseEstimator

    return (inspect.isclass(obj) and issubclass(obj, BaseEstimator)
            and not inspect.isabstract(obj) and "__init__" in vars(obj)
            and not obj.__name__.startswith("_"))


def estimators() -> list[type]:
    """Every public estimator class, batch and recursive, each once, in module order.

    Returns
    -------
    list of type
        Sorted by name within each module of :data:`ESTIMATOR_MODULES`.
    """
    found: list[type] = []
    for name in ESTIMATOR_MODULES:
        module = importlib.import_module(name)
        for attr in sorted(getattr(module, "__all__", ())):
            obj = getattr(module, attr, None)
            if _is_estimator(obj) and obj not in found:
                found.append(obj)
    return found


def batch_estimators() -> list[type]:
    """The estimators fitted once on a record: ``fit(u, y, dt)`` and no ``update``."""
    return [c for c in estimators() if hasattr(c, "fit") and not hasattr(c, "update")]


def recursive_estimators() -> list[type]:
    """The estimators that take one sample at a time: ``update(u_k, y_k)``."""
    return [c for c in estimators() if hasattr(c, "update")]
