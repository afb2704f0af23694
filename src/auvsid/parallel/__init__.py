"""Monte Carlo studies and many-log identification on Dask (``docs/conventions.md``).

* :class:`Study` / :func:`load_study` -- a TOML study (system, excitation, noise levels,
  data lengths, methods, M runs per cell) and its runs with per-run seeds;
* :func:`run_study` -- simulate, identify and score every run on a scheduler
  (synchronous, a local cluster, or ``tcp://host:8786``), streaming rows into Parquet,
  resumable;
* :func:`identify_many` -- the same identification over many logs, each worker reading
  its own log and writing its own outputs;
* :func:`calibration_coverage` -- Monte Carlo coverage of a calibration's intervals
  (:mod:`auvsid.parallel.calibration`), one noisy log per task;
* :func:`bootstrap` -- residual or moving-block bootstrap of any estimator's fit, one
  replicate per task (docs/theory/uncertainty.md).

``dask[distributed]`` is the optional extra ``parallel``; the synchronous path needs only
NumPy (and pyarrow for the Parquet store).

>>> from auvsid.parallel import load_study, example_path
>>> load_study(example_path("quick")).n_cells
4
"""

from __future__ import annotations

from auvsid.parallel.bootstrap import BootstrapResult, bootstrap
from auvsid.parallel.calibration import calibration_coverage
from auvsid.parallel.executor import open_executor, resolve_scheduler
from auvsid.parallel.fleet import identify_many
from auvsid.parallel.runner import run_study
from auvsid.parallel.store import ResultStore
from auvsid.parallel.study import Study, example_path, load_study

__all__ = ["BootstrapResult", "ResultStore", "Study", "bootstrap", "calibration_coverage",
           "example_path", "identify_many", "load_study", "open_executor", "resolve_scheduler",
           "run_study"]
