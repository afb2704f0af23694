"""Calibration: a vehicle file's physical coefficients from its logs, with uncertainty.

:func:`calibrate` fits the coefficients of a vehicle file (added mass, damping, hydrodynamic
derivatives, fin lift, thrust map, actuator lags, ...) to one or many logs by output-error
minimisation through the simulator, says which coefficients and combinations the logs
determine (and which manoeuvre would determine the rest), and returns a
:class:`Calibration`: the calibrated :class:`~auvsid.sim.Vehicle`, the estimates with their
covariance, sigma and correlation, the fits, and the TOML vehicle file and
``calibration.json`` it writes (``docs/theory/calibration.md``).

>>> from auvsid.calibrate import calibrate, Calibration
>>> calibrate.__module__
'auvsid.calibrate.engine'
"""

from __future__ import annotations

from auvsid.calibrate.engine import calibrate, default_candidates
from auvsid.calibrate.result import Calibration

__all__ = ["Calibration", "calibrate", "default_candidates"]
