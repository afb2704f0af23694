"""auvsid: identification of AUV dynamics from data, and the REMUS 100 simulation platform.

The top level exposes only public names, imported lazily so that ``import auvsid`` stays
fast and a missing optional dependency only matters when its feature is used.

>>> import auvsid
>>> auvsid.__version__
'0.1.0'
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
    # models
    "HammersteinModel": "auvsid.model",
    "load_model": "auvsid.model",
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

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'auvsid' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
