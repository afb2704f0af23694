"""Measured data sets, read where they lie, with their standard splits (``docs/datasets.md``).

auvsid ships no data: each loader is given the folder of a data-set collection (or of one
set), or reads ``$AUVSID_DATASETS``, and returns :class:`~auvsid.io.IOData` objects (or named
tuples of them) with names, units, ``dt`` and what was done in ``meta``.

* :func:`silverbox`, :func:`wiener_hammerstein`, :func:`emps`, :func:`cascaded_tanks` — the
  nonlinear benchmarks with the splits of the ``nonlinear-benchmarks`` package (extra
  ``benchmarks``) and its state-initialisation windows;
* :func:`kvlcc2_marin`, :func:`read_kvlcc2` — the MARIN KVLCC2 free-running zig-zags and
  turning circles (rudder → u, v, r), :func:`manoeuvre_figures` for their IMO figures;
* :func:`daisy` — the DaISy sets;
* :func:`slocum_glider` — the field record of a Slocum glider (pressure, pitch, buoyancy drive,
  density, ADCP speed) with its dives and climbs (:class:`SlocumRecord`).

A missing folder or file raises :class:`DatasetNotFoundError`, one line naming the path.
"""

from __future__ import annotations

from auvsid.datasets._locate import ENV_VAR, DatasetNotFoundError, datasets_root
from auvsid.datasets.benchmarks import (
    SPLITS,
    BenchmarkSplits,
    SilverboxSplits,
    cascaded_tanks,
    emps,
    silverbox,
    wiener_hammerstein,
)
from auvsid.datasets.daisy import DAISY, daisy
from auvsid.datasets.kvlcc2 import (
    KVLCC2_DT,
    KVLCC2_FILES,
    KVLCC2_SCALE,
    KVLCC2Tests,
    kvlcc2_marin,
    manoeuvre_figures,
    read_kvlcc2,
)
from auvsid.datasets.slocum import SlocumRecord, read_slocum, slocum_glider

__all__ = [
    "DAISY",
    "ENV_VAR",
    "KVLCC2_DT",
    "KVLCC2_FILES",
    "KVLCC2_SCALE",
    "SPLITS",
    "BenchmarkSplits",
    "DatasetNotFoundError",
    "KVLCC2Tests",
    "SilverboxSplits",
    "SlocumRecord",
    "cascaded_tanks",
    "daisy",
    "datasets_root",
    "emps",
    "kvlcc2_marin",
    "manoeuvre_figures",
    "read_kvlcc2",
    "read_slocum",
    "silverbox",
    "slocum_glider",
    "wiener_hammerstein",
]
