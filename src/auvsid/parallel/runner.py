"""Run a study: skip the runs already done, stream the rest through an executor into the store.

:func:`run_study` is what ``auvsid montecarlo`` calls.  The output directory holds
``study.json`` (the study and its fingerprint), ``runs/part-*.parquet`` (the stream),
``results.parquet`` (one row per run id), ``summary.json`` and ``summary.png``.  Rerunning
into the same directory resumes: runs with status "ok" are skipped, failed ones are tried
again (their attempts add up), none is duplicated.  A directory holding a different study
is refused.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from auvsid._outputs import MANIFEST, claim
from auvsid._validation import InputError
from auvsid.parallel.executor import open_executor
from auvsid.parallel.store import ResultStore
from auvsid.parallel.study import Study

__all__ = ["run_study", "task_function"]

#: what a study writes in its directory (names and patterns of its output manifest,
#: :mod:`auvsid._outputs`), temporary names included
STUDY_FILES = ["study.json", ".study.json.tmp-*", "runs/part-*.parquet",
               "runs/.part-*.parquet.tmp-*", "results.parquet", ".results.parquet.tmp-*",
               "summary.json", ".summary.json.tmp-*", "summary.png", ".summary.png.tmp.png"]


def task_function(study: Study) -> Callable:
    """The task run by the workers for ``study``'s system (looked up at call time)."""
    from auvsid.parallel import systems

    return systems.run_vehicle if study.is_vehicle else systems.run_lti


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _check_dir(out: Path, study: Study) -> None:
    meta = out / "study.json"
    if meta.is_file():
        old = json.loads(meta.read_text(encoding="utf-8"))
        if old.get("fingerprint") != study.fingerprint():
            raise InputError(f"--out {out} holds another study ({old.get('name')!r}, "
                             f"fingerprint {old.get('fingerprint')}); pass --force to "
                             "replace it or choose another directory")
    elif out.exists() and any(p.name != MANIFEST for p in out.iterdir()):
        raise InputError(f"--out {out} is not empty and holds no study; pass --force to "
                         "replace it")


def _row(task: dict, outcome) -> dict:
    row = {k: task[k] for k in ("run_index", "run_id", "method", "n_samples", "input_std",
                                "input_snr_db", "replicate", "seed")}
    row["spawn_key"] = ",".join(str(k) for k in task["spawn_key"])
    row["attempts"] = outcome.attempts
    if outcome.error is None:
        row.update(outcome.result)
        row.update(status="ok", error=None)
    else:
        row.update(status="failed", error=outcome.error)
    return row


def _progress(enabled: bool, total: int):
    import contextlib

    if not enabled:
        return contextlib.nullcontext(None)
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("[bold]montecarlo"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[failed]} failed"), TimeRemainingColumn(),
                    console=Console(file=sys.stderr), transient=False)


def run_study(study: Study, out, scheduler: str | None = None, n_workers: int | None = None,
              retries: int | None = None, progress: bool = False, max_results: int | None = None,
              task_fn: Callable | None = None, on_result: Callable | None = None,
              figure: bool = True) -> dict:
    """Run (or resume) ``study`` into the directory ``out``.

    Parameters
    ----------
    study : Study
    out : str or Path
    scheduler : str, optional
        "synchronous", "local", an address, or None (see
        :func:`auvsid.parallel.executor.resolve_scheduler`); default the study's
        ``[compute] scheduler``.
    n_workers : int, optional
        Workers of a local cluster.
    retries : int, optional
        Extra attempts of a failing run (default the study's, else 2).
    progress : bool
        Show a rich progress bar on stderr.
    max_results : int, optional
        Stop after this many results (the rest stay to do: a later call resumes).
    task_fn : callable, optional
        Replaces the study's task (tests).
    on_result : callable, optional
        ``on_result(executor, row)`` after each stored row.
    figure : bool
        Write ``summary.png``.

    Returns
    -------
    dict
        ``n_runs``, ``skipped`` (done before), ``executed``, ``ok``, ``failed`` (this
        session), ``n_ok``/``n_failed`` over the store, ``scheduler``, ``n_workers``, paths.

    Examples
    --------
    >>> import tempfile
    >>> from auvsid.parallel import Study
    >>> st = Study(name="doc", seed=1, runs=2, methods=("eiv",), n_samples=(500,),
    ...            input_std=(0.2,))
    >>> d = tempfile.mkdtemp()
    >>> r = run_study(st, d, scheduler="synchronous", figure=False)
    >>> r["executed"], r["ok"], run_study(st, d, scheduler="synchronous")["skipped"]
    (2, 2, 2)
    """
    from auvsid.parallel.report import plot_summary, summarize
    from auvsid.parallel.systems import SYSTEMS

    out = Path(out)
    _check_dir(out, study)
    # name every file this study writes in the directory's manifest before writing it
    claim(out, "montecarlo", STUDY_FILES,
          settings={"study": study.name, "fingerprint": study.fingerprint()})
    _write_json(out / "study.json", {**asdict(study), "fingerprint": study.fingerprint()})
    store = ResultStore(out)
    tasks = study.tasks()
    done = store.done()
    todo = [t for t in tasks if t["run_id"] not in done]
    retries = int(retries if retries is not None else study.compute.get("retries", 2))
    if retries < 0:
        raise InputError(f"--retries must be >= 0, got {retries}")
    sched = scheduler if scheduler is not None else study.compute.get("scheduler")
    n_workers = n_workers if n_workers is not None else study.compute.get("n_workers")
    fn = task_fn if task_fn is not None else task_function(study)
    executed = ok = failed = 0
    info: dict = {}
    if todo:
        with open_executor(sched, n_workers) as ex, _progress(progress, len(todo)) as bar:
            info = {"scheduler": ex.address or ex.kind, "n_workers": ex.n_workers}
            job = bar.add_task("runs", total=len(todo), failed=0) if bar else None
            try:
                for outcome in ex.map_unordered(fn, todo, max_attempts=retries + 1):
                    row = _row(outcome.task, outcome)
                    store.append(row)
                    executed += 1
                    ok += row["status"] == "ok"
                    failed += row["status"] != "ok"
                    if bar is not None:
                        bar.update(job, advance=1, failed=failed)
                    if on_result is not None:
                        on_result(ex, row)
                    if max_results is not None and executed >= max_results:
                        break
            finally:
                store.flush()  # an interrupted study keeps every result it got
    results = store.consolidate()
    planned = {t["run_id"] for t in tasks}  # a smaller --runs summarises only its runs
    rows = [r for r in store.table().to_pylist() if r["run_id"] in planned]
    import numpy as np

    true = None if study.is_vehicle else np.linalg.eigvals(SYSTEMS[study.system]()[0])
    summary = summarize(rows, true)
    summary.update(study=study.name, fingerprint=study.fingerprint(), runs_per_cell=study.runs,
                   n_planned=len(tasks))
    _write_json(out / "summary.json", summary)
    paths = {"results": str(results), "summary": str(out / "summary.json")}
    if figure and summary["n_ok"]:
        import matplotlib.pyplot as plt

        fig = plot_summary(summary, f"{study.name}: M = {study.runs} runs per cell")
        fig.savefig(out / ".summary.png.tmp.png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        os.replace(out / ".summary.png.tmp.png", out / "summary.png")
        paths["figure"] = str(out / "summary.png")
    return {"n_runs": len(tasks), "skipped": len(tasks) - len(todo), "executed": executed,
            "ok": ok, "failed": failed, "n_ok": summary["n_ok"], "n_failed": summary["n_failed"],
            "remaining": len(tasks) - summary["n_ok"] - summary["n_failed"], **info, **paths}
