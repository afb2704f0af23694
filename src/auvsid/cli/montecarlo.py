"""``auvsid montecarlo CONFIG`` and ``auvsid identify-many LOG...``: studies and fleets on Dask.

``montecarlo`` runs a study TOML (:mod:`auvsid.parallel.study`) with per-run seeds, streaming
one Parquet row per run into ``--out`` as runs complete; rerunning with the same ``--out``
resumes (done runs skipped, failed ones retried).  Writes ``results.parquet``,
``summary.json`` and ``summary.png`` (bias and spread vs N per method).  A run that still
fails after its retries is recorded with its error; the command then exits with status 1
and says how many failed (everything else is written).

``identify-many`` identifies each log on a worker (the ``identify`` recipe: estimate on the
first ``--train`` fraction, score the free run on the rest) and writes ``OUT/<name>/model.json``
and ``summary.json`` from the worker, plus ``OUT/fleet.json``; exit status 1 if a log failed.

``--scheduler synchronous | local | tcp://host:8786`` (default: ``$DASK_SCHEDULER_ADDRESS``,
else ``local`` when ``dask.distributed`` is installed, else ``synchronous``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from auvsid._outputs import check_output_dir, clear_owned
from auvsid._validation import InputError
from auvsid.cli._common import (
    check_budget_identify,
    check_count,
    check_seed,
    checked,
    emit_json,
    fail,
)
from auvsid.cli.config import (
    DATA_DEFAULTS,
    check_data,
    data_flags,
    load_config,
    resolve,
)
from auvsid.cli.identify import check_identify
from auvsid.cli.options import (
    Config,
    Dt,
    Format,
    Gaps,
    Horizon,
    Inputs,
    JsonOut,
    MaxGap,
    Method,
    Nan,
    Order,
    Out,
    Outputs,
    Time,
    Train,
    TRange,
    Units,
)

#: most workers of a local cluster (each is a process)
MAX_WORKERS = 256


def check_scheduler(spec) -> None:
    """Refuse a ``--scheduler`` that names no scheduler before anything is written."""
    if spec is not None:
        from auvsid.parallel.executor import resolve_scheduler

        resolve_scheduler(spec)


def _show_progress(json_out: bool) -> bool:
    return not json_out and sys.stderr.isatty()


def montecarlo(
    config: Path = typer.Argument(..., metavar="CONFIG", help="Study TOML file."),
    runs: int = typer.Option(None, help="Runs per cell M (default: the study's runs)."),
    scheduler: str = typer.Option(None, help="synchronous | local | tcp://host:port."),
    workers: int = typer.Option(None, help="Workers of a local cluster (default: CPUs)."),
    retries: int = typer.Option(None, help="Extra attempts of a failing run (default 2)."),
    seed: int = typer.Option(None, help="Root seed (default: the study's seed)."),
    out: Path = typer.Option(None, help="Output directory (default: mc-NAME of the study)."),
    force: bool = typer.Option(
        False, "--force", help="Discard the earlier study in --out (only files auvsid wrote); "
                               "start over."),
    json_out: JsonOut = False,
) -> None:
    """Run a Monte Carlo study: simulate, identify and score every run, streaming rows into
    --out/results.parquet; rerun into the same --out to resume. Exit status 1 if runs failed
    after their retries (recorded with their errors)."""
    from dataclasses import replace

    from auvsid.parallel import load_study, run_study
    from auvsid.parallel.study import _MAX_RUNS

    check_count(runs, "--runs", most=_MAX_RUNS - 1)
    check_count(workers, "--workers", most=MAX_WORKERS)
    check_scheduler(scheduler)
    check_count(retries, "--retries", least=0, most=100)
    check_seed(seed)
    study = load_study(config)
    if seed is not None:
        study = replace(study, seed=seed)  # validated again by the dataclass
    study = study.with_runs(runs)
    out_dir = Path(out) if out is not None else Path(f"mc-{study.name}")
    # never where the study file is, never over a user's file; another study only with
    # --force, which removes only what the manifest names
    check_output_dir(out_dir, force=force, command="montecarlo", inputs=[config], resume=True,
                     compare=False)  # run_study refuses a directory of another study
    if force and out_dir.exists():
        clear_owned(out_dir)
    res = run_study(study, out_dir, scheduler=scheduler, n_workers=workers, retries=retries,
                    progress=_show_progress(json_out))
    if json_out:
        emit_json({"out": str(out_dir), "study": study.name, **res})
    else:
        typer.echo(f"{study.name}: {res['n_ok']} of {res['n_runs']} runs ok "
                   f"({res['skipped']} already done, {res['executed']} run now on "
                   f"{res.get('scheduler', '-')})")
        typer.echo(f"wrote {out_dir}/results.parquet, summary.json"
                   + (", summary.png" if "figure" in res else ""))
    if res["n_failed"]:
        fail(f"{res['n_failed']} of {res['n_runs']} runs failed after their retries; their "
             f"errors are in {out_dir}/results.parquet (status 'failed'); rerun to retry them",
             code=1)


FLEET_DEFAULTS = {
    "data": dict(DATA_DEFAULTS),
    "identify": {"method": None, "order": None, "horizon": None, "train": 0.6},
    "compute": {"scheduler": None, "n_workers": None, "retries": 1},
    "output": {"out": None, "force": False},
}


def identify_many(
    logs: list[Path] = typer.Argument(None, metavar="LOG...", help="Log files."),
    inputs: Inputs = None,
    outputs: Outputs = None,
    time: Time = None,
    dt: Dt = None,
    fmt: Format = None,
    units: Units = None,
    gaps: Gaps = None,
    max_gap: MaxGap = None,
    t_range: TRange = None,
    nan: Nan = None,
    method: Method = None,
    order: Order = None,
    horizon: Horizon = None,
    train: Train = None,
    scheduler: str = typer.Option(None, help="synchronous | local | tcp://host:port."),
    workers: int = typer.Option(None, help="Workers of a local cluster (default: CPUs)."),
    retries: int = typer.Option(None, help="Extra attempts of a failing log (default 1)."),
    config: Config = None,
    out: Out = None,
    force: bool = typer.Option(
        None, "--force", help="Redo every log, replacing earlier outputs (only files auvsid "
                              "wrote); needed to change settings in an existing --out."),
    json_out: JsonOut = False,
) -> None:
    """Identify many logs in parallel: OUT/LOGNAME/model.json and summary.json each."""
    from auvsid.parallel import identify_many as run_fleet

    flags = {"data": data_flags(None, inputs, outputs, time, dt, fmt, units, gaps, max_gap,
                                t_range, nan),
             "identify": {"method": method, "order": order, "horizon": horizon, "train": train},
             "compute": {"scheduler": scheduler, "n_workers": workers, "retries": retries},
             "output": {"out": None if out is None else str(out), "force": force}}
    cfg = resolve(FLEET_DEFAULTS, load_config(config), flags)
    data, idc, comp = cfg["data"], cfg["identify"], cfg["compute"]
    check_count(comp["n_workers"], "--workers", most=MAX_WORKERS)
    check_scheduler(comp["scheduler"])
    check_count(comp["retries"], "--retries", least=0, most=100)
    paths = list(logs or []) or ([Path(data["log"])] if data.get("log") else [])
    if not paths:
        raise InputError("no logs given: pass LOG... or set [data] log in --config")
    check_data(data)
    check_identify(idc)
    opts = {"time": data.get("time"), "dt": data.get("dt"), "format": data.get("format"),
            "units": data["units"], "gaps": data["gaps"], "max_gap": data.get("max_gap"),
            "t_range": data["t_range"], "nan": data.get("nan"), **idc}
    if cfg["output"]["out"] is None:
        raise InputError("no output directory: pass --out DIR or set [output] out")
    out_dir = Path(cfg["output"]["out"])  # checked (inputs, user files, settings) by the fleet
    # the selectors and read options fail on the first log before anything is dispatched
    # or written (a typo would otherwise fail every log on the workers)
    from auvsid.parallel.fleet import READ_KEYS

    if paths[0].is_file():
        from auvsid import io

        first = io.read_log(paths[0], data["inputs"], data["outputs"],
                            **{k: opts[k] for k in READ_KEYS if opts.get(k) is not None})
        if isinstance(first, list):
            first = max(first, key=len)
        check_budget_identify(int(round(float(idc["train"]) * len(first.t))),
                              first.u.shape[1], first.y.shape[1], idc["order"],
                              idc["horizon"], idc["method"])
    res = run_fleet(paths, out_dir, data["inputs"], data["outputs"],
                    scheduler=comp["scheduler"], n_workers=comp["n_workers"],
                    retries=int(comp["retries"]), force=bool(cfg["output"]["force"]),
                    progress=_show_progress(json_out), **opts)
    if json_out:
        emit_json({"out": str(out_dir), **res})
    else:
        for e in res["logs"]:
            fits = (e.get("summary") or {}).get("test_fit_percent") or {}
            txt = ", ".join(f"{k} {'—' if v is None else f'{v:.1f}'}" for k, v in fits.items())
            typer.echo(f"{e['name']}: {e['status']}"
                       + (f" (held-out fit % {txt})" if txt else "")
                       + (f": {e['error']}" if e["error"] else ""))
        typer.echo(f"wrote {out_dir}/<log>/model.json, summary.json and {out_dir}/fleet.json")
    if res["n_failed"]:
        fail(f"{res['n_failed']} of {len(res['logs'])} logs failed; errors in "
             f"{out_dir}/fleet.json", code=1)


def register(app: typer.Typer) -> None:
    app.command("montecarlo")(checked(montecarlo))
    app.command("identify-many")(checked(identify_many))
