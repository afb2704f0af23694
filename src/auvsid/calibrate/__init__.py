"""Calibration: a vehicle file's physical coefficients from its logs, with uncertainty.

:func:`calibrate` fits the coefficients of a vehicle file (added mass, damping, hydrodynamic
derivatives, fin lift, thrust map, actuator lags, ...) to one or many logs by output-error
minimisation through the simulator, says which coefficients and combinations the logs
determine (and which manoeuvre would determine the rest), and returns a
:class:`Calibration`: the calibrated :class:`~auvsid.sim.Vehicle`, the estimates with their
covariance, sigma and correlation, the fits, and the TOML vehicle file and
``calibration.json`` it writes (``docs/theory/calibration.md``).

``auvsid.calibrate`` is this sub-package *and* the function: ``auvsid.calibrate(logs,
prior=..., free=...)`` calls :func:`calibrate`.

>>> import auvsid
>>> from auvsid.calibrate import Calibration, calibrate
>>> callable(auvsid.calibrate), calibrate.__module__
(True, 'auvsid.calibrate.engine')
"""

from __future__ import annotations

import sys as _sys
import types as _types

from auvsid.calibrate.engine import calibrate, default_candidates
from auvsid.calibrate.result import Calibration


class _CallableModule(_types.ModuleType):
    """``auvsid.calibrate`` is this sub-package and the function :func:`calibrate`: the
    module forwards calls to it."""

    def __call__(self, *args, **kwargs):
        return calibrate(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule

__all__ = ["Calibration", "calibrate", "default_candidates"]
