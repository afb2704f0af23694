"""Identification over many logs (``auvsid identify-many``): one task per log, on any scheduler.

Each task carries a log *path* and the read/identify options, reads the log on the worker
(:func:`auvsid.io.read_log`), identifies on the first ``train`` fraction
(:func:`auvsid.identify`), runs the model free from rest over the whole record, scores the
held-out part (:func:`metrics.fit_percent`), and writes ``OUT/<name>/model.json`` and
``summary.json`` itself (into a temporary directory renamed at the end), returning only the
small summary (no arrays are gathered on the client).

``<name>`` is the log's stem; logs with the same stem get the shortest distinguishing tail of
their directories, joined by ``__`` (``a/rec.csv``, ``b/rec.csv`` -> ``a__rec``, ``b__rec``).
A log whose ``summary.json`` already exists, made with the same settings, is skipped unless
``force``; other settings are refused unless ``force``; ``OUT`` holding anything auvsid did
not write (see :mod:`auvsid._outputs`) or one of the logs is refused.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
import warnings
from pathlib import Path

from auvsid._outputs import check_output_dir, claim, clear_owned, make_dir, replace_dir
from auvsid._validation import InputError
from auvsid.kernels.jsonable import jsonable

__all__ = ["identify_log", "identify_many", "output_names"]

#: read_log options a task may carry
READ_KEYS = ("time", "dt", "format", "units", "gaps", "max_gap", "t_range", "nan")


def output_names(logs) -> list[str]:
    """One directory name per log: its stem, made unique by parent directories if needed.

    Examples
    --------
    >>> output_names(["x/a/rec.csv", "x/b/rec.csv", "x/b/other.csv"])
    ['a__rec', 'b__rec', 'other']
    >>> output_names(["d1/m.csv", "d2/m.parquet"])
    ['d1__m', 'd2__m']
    """
    paths = [Path(p).resolve() for p in logs]
    if len(set(paths)) != len(paths):
        dup = next(str(p) for p in paths if paths.count(p) > 1)
        raise InputError(f"log {dup} is given twice")
    depth = [0] * len(paths)

    def name(i):
        p = paths[i]
        parts = list(p.parent.parts[len(p.parent.parts) - depth[i]:]) if depth[i] else []
        return "__".join([*parts, p.stem])

    while True:
        names = [name(i) for i in range(len(paths))]
        clash = [i for i, nm in enumerate(names) if names.count(nm) > 1]
        if not clash:
            return names
        for i in clash:
            if depth[i] >= len(paths[i].parent.parts):
                raise InputError(f"cannot give {paths[i]} a distinct output name")
            depth[i] += 1


def _jsonable(x):
    """Plain JSON for the summary files: non-finite floats -> None, other types unchanged."""
    return jsonable(x, nonfinite="null", unknown="keep")


def identify_log(task: dict) -> dict:
    """Read, identify, score one log and write its outputs; the small summary.

    Parameters
    ----------
    task : dict
        ``log``, ``out_dir``, ``inputs``, ``outputs``, optional read options
        (:data:`READ_KEYS`), ``method``, ``order``, ``horizon``, ``train`` (default 0.6).

    Returns
    -------
    dict
        ``log``, ``name``, ``n_samples``, ``n_train``, ``model`` (type, method, order),
        ``test_fit_percent`` (per output), ``wall_s``, ``worker``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from auvsid.io import example_log_path
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "ex"
    >>> s = identify_log({"log": str(example_log_path()), "out_dir": str(out),
    ...                   "inputs": ["n_cmd", "delta_r_cmd", "delta_s_cmd"],
    ...                   "outputs": ["u", "q", "r"], "method": "po-moesp", "order": 4})
    >>> sorted(p.name for p in out.iterdir()), s["model"]["order"]
    (['model.json', 'summary.json'], 4)
    """
    import numpy as np

    import auvsid
    from auvsid import io, metrics
    from auvsid._threads import single_threaded_blas

    t0 = time.perf_counter()
    out = Path(task["out_dir"])
    read_kw = {k: task[k] for k in READ_KEYS if task.get(k) is not None}
    data = io.read_log(task["log"], list(task["inputs"]), list(task["outputs"]), **read_kw)
    if isinstance(data, list):  # gaps="split": the longest segment
        data = max(data, key=len)
    n = len(data.t)
    frac = float(task.get("train") or 0.6)
    n_train = int(round(frac * n))
    if n_train < 20:
        raise InputError(f"{task['log']}: train {frac} leaves {n_train} estimation samples "
                         f"of {n}; need at least 20")
    kwargs = {k: task[k] for k in ("method", "order", "horizon") if task.get(k) is not None}
    with single_threaded_blas(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = auvsid.identify(data.u[:n_train], data.y[:n_train], dt=data.dt, **kwargs)
        y_sim = np.asarray(model.simulate(data.u), dtype=float)
    if len(getattr(model, "y_names", []) or []) == len(data.y_names):
        model.y_names = list(data.y_names)
    if len(getattr(model, "u_names", []) or []) == len(data.u_names):
        model.u_names = list(data.u_names)
    test = {}
    for j, nm in enumerate(data.y_names):
        yt, ys = data.y[n_train:, j:j + 1], y_sim[n_train:, j:j + 1]
        ok = n - n_train >= 2 and np.all(np.isfinite(ys)) and np.ptp(yt) > 0
        test[nm] = float(metrics.fit_percent(yt, ys)[0]) if ok else None
    prov = model.provenance or {}
    summary = {
        "log": str(task["log"]), "name": out.name, "n_samples": n, "dt": data.dt,
        "n_train": n_train,
        "model": {"type": type(model).__name__, "method": prov.get("method"),
                  "order": getattr(model, "n_states", None)},
        "test_fit_percent": test,
        "warnings": sorted({str(w.message) for w in caught})[:20],
        "wall_s": time.perf_counter() - t0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    tmp = make_dir(out.parent, f".{out.name}.tmp-")  # the user's umask, not mkdtemp's 0700
    try:
        model.save(tmp / "model.json")
        (tmp / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n",
                                          encoding="utf-8")
        replace_dir(tmp, out)  # atomic swap: the old outputs or the new ones, never a mix
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _jsonable({k: v for k, v in summary.items() if k != "warnings"})


def identify_many(logs, out, inputs, outputs, *, scheduler=None, n_workers=None, retries=1,
                  force=False, progress=False, task_fn=None, **options) -> dict:
    """Identify every log in ``logs`` on a scheduler; outputs under ``out/<name>/``.

    Parameters
    ----------
    logs : list of str or Path
    out : str or Path
    inputs, outputs : list of str
        Channel selectors, the same for every log.
    scheduler, n_workers
        As in :func:`auvsid.parallel.open_executor`.
    retries : int
        Extra attempts of a failing log.
    force : bool
        Start over: remove the earlier results (only files the directory's manifest names)
        and redo every log.  Without it, logs done earlier with the same settings are
        skipped, and a directory holding results of other settings is refused.
    progress : bool
    task_fn : callable, optional
        Replaces :func:`identify_log` (tests).
    **options
        ``method``, ``order``, ``horizon``, ``train`` and the read options
        (:data:`READ_KEYS`).

    Returns
    -------
    dict
        ``logs`` (one entry per log, in the given order: name, status, error, attempts,
        summary), ``n_ok``, ``n_failed``, ``n_skipped``; also written to ``out/fleet.json``.

    Examples
    --------
    >>> import tempfile
    >>> from auvsid.io import example_log_path
    >>> r = identify_many([example_log_path()], tempfile.mkdtemp(), ["n_cmd", "delta_r_cmd",
    ...                   "delta_s_cmd"], ["u", "r"], scheduler="synchronous",
    ...                   method="po-moesp", order=3)
    >>> r["n_ok"], r["logs"][0]["name"]
    (1, 'example_remus')
    """
    from auvsid.parallel.executor import open_executor
    from auvsid.parallel.runner import _progress, _write_json

    logs = [Path(p) for p in logs]
    if not logs:
        raise InputError("no logs given")
    for p in logs:
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such log file")
    bad = sorted(set(options) - set(READ_KEYS) - {"method", "order", "horizon", "train"})
    if bad:
        raise InputError(f"identify_many does not take {', '.join(bad)}")
    if options.get("method") is not None and options["method"] not in \
            __import__("auvsid").identify.METHODS:
        raise InputError(f"method {options['method']!r} is not a method")
    out = Path(out)
    names = output_names(logs)
    # never where a log is, never over a user's file; earlier results are resumed only if
    # they were made with these settings (else refused unless force, which starts over)
    settings = _jsonable({"inputs": list(inputs), "outputs": list(outputs),
                          **{k: options.get(k) for k in sorted(options)}})
    check_output_dir(out, force=force, command="identify-many", inputs=logs, resume=True,
                     settings=settings)
    if force and out.exists():
        clear_owned(out)
    claim(out, "identify-many", ["fleet.json", ".fleet.json.tmp-*"]
          + [f for nm in names for f in (f"{nm}/model.json", f"{nm}/summary.json",
                                         f".{nm}.tmp-*", f".{nm}.auvsid-old-*")],
          settings=settings)
    entries = {}
    tasks = []
    for p, nm in zip(logs, names, strict=True):
        done = out / nm / "summary.json"
        if done.is_file() and not force:
            entries[nm] = {"log": str(p), "name": nm, "status": "skipped", "error": None,
                           "attempts": 0,
                           "summary": json.loads(done.read_text(encoding="utf-8"))}
            continue
        tasks.append({"run_id": nm, "log": str(p.resolve()), "out_dir": str(out / nm),
                      "inputs": list(inputs), "outputs": list(outputs), **options})
    fn = task_fn if task_fn is not None else identify_log
    if tasks:
        with open_executor(scheduler, n_workers, command="identify-many") as ex, \
                _progress(progress, len(tasks)) as bar:
            job = bar.add_task("logs", total=len(tasks), failed=0) if bar else None
            n_bad = 0
            for o in ex.map_unordered(fn, tasks, max_attempts=int(retries) + 1):
                nm = o.task["run_id"]
                n_bad += o.error is not None
                entries[nm] = {"log": o.task["log"], "name": nm,
                               "status": "ok" if o.error is None else "failed",
                               "error": o.error, "attempts": o.attempts, "summary": o.result}
                if bar is not None:
                    bar.update(job, advance=1, failed=n_bad)
    result = {"logs": [entries[nm] for nm in names],
              "n_ok": sum(e["status"] == "ok" for e in entries.values()),
              "n_failed": sum(e["status"] == "failed" for e in entries.values()),
              "n_skipped": sum(e["status"] == "skipped" for e in entries.values())}
    _write_json(out / "fleet.json", result)
    return result
