"""auvsid: identification of AUV dynamics from data, and the REMUS 100 simulation platform.

The top level exposes only public names and the sub-packages, imported lazily on first
access so that ``import auvsid`` stays fast and a missing optional dependency only matters
when its feature is used.

>>> import auvsid
>>> auvsid.__version__
'0.1.0'
>>> auvsid.io.read_log.__module__
'auvsid.io.core'
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY = {
    # identification (batch)
    "identify": "auvsid.identify",
    "MOESP": "auvsid.identify",
    "EIVMOESP": "auvsid.identify",
    "PBSID": "auvsid.identify",
    "StateRegression": "auvsid.identify",
    "refine": "auvsid.identify",
    # calibration of a vehicle file's coefficients
    "calibrate": "auvsid.calibrate",
    # models
    "HammersteinModel": "auvsid.model",
    "load_model": "auvsid.model",
    "simulate": "auvsid.model",
    "predict": "auvsid.model",
    "estimate_x0": "auvsid.model",
    "Response": "auvsid.model",
    # the AUV-aware lifted model
    "AUVLiftedModel": "auvsid.auv",
    "AUVLifted": "auvsid.auv",
    "LiftedRLS": "auvsid.auv.recursive",
    "FinEffectivenessRLS": "auvsid.auv.recursive",
    # recursive
    "PMEIV": "auvsid.recursive",
    "RecursivePOMOESP": "auvsid.recursive",
    "RPBSID": "auvsid.recursive",
    # simulation platform
    "load_vehicle": "auvsid.sim",
    "Simulator": "auvsid.sim",
    "NoiseSpec": "auvsid.sim",
    "Log": "auvsid.sim",
}

#: sub-packages and modules reachable as attributes (``auvsid.io.read_log(...)``) without an
#: explicit ``import auvsid.io``; each is imported on first access
_SUBMODULES = (
    "auv", "basis", "calibrate", "cli", "control", "datasets", "experiments", "guidance",
    "identify", "io", "kernels", "metrics", "missions", "model", "navigation", "parallel",
    "platform", "recursive", "report", "signals", "sim",
)

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _SUBMODULES:
        # import_module binds the sub-module as an attribute of this package
        return importlib.import_module(f"auvsid.{name}")
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'auvsid' has no attribute {name!r}") from None
    mod = importlib.import_module(module)
    # ``auvsid.identify`` is both the sub-package and the function: the package module is
    # itself callable, so it is returned as is and ``import auvsid.identify.auto`` still works
    value = mod if module == f"auvsid.{name}" else getattr(mod, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted({*__all__, *_SUBMODULES})
