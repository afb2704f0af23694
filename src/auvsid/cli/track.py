"""``auvsid track LOG``: recursive identification over a log, eigenvalues and fit over time.

The estimator is initialised on the first ``--init`` fraction (a batch solution), then
updated block by block (``update_block``); every K samples (``--snapshot-every``) the
current model is saved as ``snapshots/model_<k>.json`` (k = samples seen), its eigenvalues
and its one-step prediction fit on the block just seen are recorded (``track.csv`` and a
figure).  ``lifted-rls`` is :class:`auvsid.LiftedRLS` (AUV body-velocity data: 3 commands,
6 velocities), ``pmeiv`` is :class:`auvsid.PMEIV` (any data).
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import typer

from auvsid._validation import InputError, check_dt, check_int
from auvsid.cli._common import check_budget_identify, checked, emit_json, warn
from auvsid.cli.config import (
    DATA_DEFAULTS,
    atomic_out_dir,
    config_inputs,
    data_flags,
    load_config,
    output_dir,
    read_data,
    resolve,
    write_toml,
)
from auvsid.cli.options import (
    Config,
    Dt,
    Force,
    Format,
    Gaps,
    Inputs,
    JsonOut,
    LogArg,
    MaxGap,
    Nan,
    Out,
    Outputs,
    Time,
    TRange,
    Units,
)
from auvsid.cli.validate import fits, free_run, jsonable, write_json

METHODS = ("pmeiv", "lifted-rls")
DEFAULTS = {
    "data": dict(DATA_DEFAULTS),
    "recursive": {"method": None, "forgetting": None, "order": None, "init": 0.2,
                  "snapshot_every": None},
    "output": {"out": None, "force": False, "progress": True},
}


def make_estimator(method: str, forgetting, order):
    """The recursive estimator of ``method`` with the library's defaults unless given."""
    import auvsid

    kw = {} if forgetting is None else {"forgetting": float(forgetting)}
    if method == "lifted-rls":
        if order is not None:
            raise InputError("--order applies to pmeiv only (the lifted model's order is "
                             "fixed by its structure)")
        return auvsid.LiftedRLS(**kw)
    return auvsid.PMEIV(order=order, **kw)


def sorted_eigenvalues(model) -> np.ndarray:
    """Eigenvalues of A, largest modulus first (ties: positive imaginary part first)."""
    ev = np.asarray(model.eigenvalues(), dtype=complex).ravel()
    return ev[np.lexsort((-ev.imag, -np.abs(ev)))]


def name_channels(model, data) -> None:
    """Give ``model`` the log's channel names (its inputs and outputs are the log's columns
    in that order), so ``auvsid validate MODEL LOG`` matches them by name."""
    if len(getattr(model, "u_names", []) or []) == len(data.u_names):
        model.u_names = list(data.u_names)
    if len(getattr(model, "y_names", []) or []) == len(data.y_names):
        model.y_names = list(data.y_names)


def checkpoints(n0: int, n: int, every: int) -> list[int]:
    """Sample counts at which the track is recorded: n0 + every, n0 + 2 every, ..., n.

    Examples
    --------
    >>> checkpoints(10, 35, 10)
    [20, 30, 35]
    """
    ks = list(range(n0 + every, n, every))
    return ks + [n] if not ks or ks[-1] != n else ks


def track(
    log: LogArg = None,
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
    method: str = typer.Option(
        None, help="pmeiv | lifted-rls (default: lifted-rls on 3-input/6-output AUV data)."),
    forgetting: float = typer.Option(None, help="Forgetting factor in (0, 1]."),
    order: int = typer.Option(None, help="PM-EIV model order (default: batch warm start)."),
    init: float = typer.Option(None, help="Fraction of the log for the batch initialisation "
                                          "(default 0.2)."),
    snapshot_every: int = typer.Option(
        None, help="Record and snapshot every K samples (default: 20 checkpoints)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
    config: Config = None,
    out: Out = None,
    force: Force = None,
    json_out: JsonOut = False,
) -> None:
    """Track a model recursively over a log: eigenvalues and fit over time (track.csv,
    track.png), snapshots/model_K.json every K samples, the final model.json and
    metrics.json."""
    flags = {"data": data_flags(log, inputs, outputs, time, dt, fmt, units, gaps, max_gap,
                                t_range, nan),
             "recursive": {"method": method, "forgetting": forgetting, "order": order,
                           "init": init, "snapshot_every": snapshot_every},
             "output": {"out": None if out is None else str(out), "force": force,
                        "progress": False if quiet else None}}
    cfg = resolve(DEFAULTS, load_config(config), flags)
    rc = cfg["recursive"]
    if rc["method"] is not None and rc["method"] not in METHODS:
        raise InputError(f"--method {rc['method']!r}: expected one of {', '.join(METHODS)}")
    frac = float(rc["init"])
    if not 0.0 < frac < 1.0:
        raise InputError(f"--init must be in (0, 1), got {frac}")
    if rc["snapshot_every"] is not None and int(rc["snapshot_every"]) < 1:
        raise InputError(f"--snapshot-every must be >= 1, got {rc['snapshot_every']}")
    if rc["forgetting"] is not None and not 0.0 < float(rc["forgetting"]) <= 1.0:
        raise InputError(f"--forgetting must be in (0, 1], got {rc['forgetting']}")
    if rc["order"] is not None:
        rc["order"] = check_int("--order", rc["order"], minimum=1)
    out_dir = output_dir(cfg, "track")
    data = read_data(cfg["data"])
    u, y, n = data.u, data.y, len(data.t)
    auv_shaped = u.shape[1] == 3 and y.shape[1] == 6
    if rc["method"] is None:
        rc["method"] = "lifted-rls" if auv_shaped else "pmeiv"
    if rc["method"] == "lifted-rls" and not auv_shaped:
        raise InputError(f"--method lifted-rls needs 3 inputs and 6 outputs (AUV commands and "
                         f"body velocities), got {u.shape[1]} and {y.shape[1]}")
    check_dt(data.dt, u, y, physical=rc["method"] == "lifted-rls")  # time unit plausible?
    n0 = int(round(frac * n))
    if n - n0 < 2:
        raise InputError(f"--init {frac} leaves {n - n0} samples to track")
    if rc["snapshot_every"] is not None and int(rc["snapshot_every"]) > n - n0:
        raise InputError(f"--snapshot-every {rc['snapshot_every']} is more than the {n - n0} "
                         "samples tracked")
    if rc["order"] is not None:
        check_budget_identify(n0, u.shape[1], y.shape[1], rc["order"], None, "pmeiv")
    every = int(rc["snapshot_every"] or max(1, math.ceil((n - n0) / 20)))
    est = make_estimator(rc["method"], rc["forgetting"], rc["order"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est.initialize(u[:n0], y[:n0], dt=data.dt)
    notes = [f"initialisation: {w.message}" for w in caught]
    ks = checkpoints(n0, n, every)
    rows, snaps, eig_now = [], [], None
    progress = bool(cfg["output"]["progress"]) and sys.stdout.isatty() and not json_out
    from rich.progress import Progress

    with atomic_out_dir(out_dir, bool(cfg["output"]["force"]), command="track",
                        inputs=config_inputs(cfg)) as tmp:
        (tmp / "snapshots").mkdir()
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task("tracking", total=n - n0)
            seen = n0
            for k in ks:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    est.update_block(u[seen:k], y[seen:k])
                    model = est.model_
                for w in caught:  # e.g. an unstable intermediate model: kept, with its k
                    notes.append(f"k={k}: {w.message}")
                name_channels(model, data)
                # one-step prediction ŷ(t | t-1) of the current model over the block just seen
                lo = max(seen - 1, 0)
                y1 = np.asarray(model.predict(u[lo:k], y[lo:k], steps=1), dtype=float)[1:]
                f1 = fits(y[lo + 1:k], y1, data.y_names) if k - lo > 2 else {}
                eig_now = sorted_eigenvalues(model)
                rows.append({"k": k, "t": float(data.t[k - 1]), "fit": f1, "eig": eig_now})
                snap = tmp / "snapshots" / f"model_{k}.json"
                model.save(snap)
                snaps.append(f"snapshots/{snap.name}")
                bar.update(task, advance=k - seen)
                seen = k
        final = est.model_
        name_channels(final, data)  # validates on its own log: the log's column names
        final.save(tmp / "model.json")
        y_sim, run_notes = free_run(final, u)
        notes += run_notes
        _write_track_csv(tmp / "track.csv", rows, data.y_names)
        _plot_track(rows, data.y_names).savefig(tmp / "track.png", dpi=100)
        metrics = {
            "log": cfg["data"]["log"], "method": rc["method"], "n_samples": n, "dt": data.dt,
            "n_init": n0, "every": every, "checkpoints": len(rows), "snapshots": snaps,
            "inputs": data.u_names, "outputs": data.y_names,
            "final": {"eigenvalues_re": eig_now.real, "eigenvalues_im": eig_now.imag,
                      "spectral_radius": float(np.max(np.abs(eig_now))),
                      "free_run_fit_percent": fits(y, y_sim, data.y_names),
                      "one_step_fit_percent_last_block": rows[-1]["fit"]},
            "warnings": notes,
        }
        write_json(tmp / "metrics.json", metrics)
        write_toml(tmp / "config.resolved.toml", cfg, header="auvsid track")
    for note in notes[:5]:
        warn(note)
    if len(notes) > 5:
        warn(f"... and {len(notes) - 5} more warnings, all in {out_dir}/metrics.json")
    if json_out:
        emit_json({"out": str(out_dir), **jsonable(metrics)})
    else:
        typer.echo(f"{rc['method']}: {len(rows)} checkpoints, spectral radius "
                   f"{metrics['final']['spectral_radius']:.4f}; wrote {out_dir}/track.csv, "
                   f"track.png, model.json, metrics.json and {len(snaps)} snapshots")


def _write_track_csv(path: Path, rows: list[dict], names) -> None:
    """One row per checkpoint: k, t, one-step fit per output, eigenvalues (re, im)."""
    n_eig = max(len(r["eig"]) for r in rows)
    head = ["k", "t"] + [f"fit_{nm}" for nm in names]
    head += [f"eig{i}_{part}" for i in range(n_eig) for part in ("re", "im")]
    lines = [",".join(head)]
    for r in rows:
        vals = [str(r["k"]), repr(r["t"])]
        vals += ["" if r["fit"].get(nm) is None else repr(r["fit"][nm]) for nm in names]
        ev = list(r["eig"]) + [complex("nan+nanj")] * (n_eig - len(r["eig"]))
        vals += [repr(float(x)) for e in ev for x in (e.real, e.imag)]
        lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _plot_track(rows: list[dict], names):
    from matplotlib.figure import Figure

    t = np.array([r["t"] for r in rows])
    fig = Figure(figsize=(9.0, 5.5), layout="constrained")
    a1, a2 = fig.subplots(2, 1, sharex=True)
    for i in range(max(len(r["eig"]) for r in rows)):
        a1.plot(t, [abs(r["eig"][i]) if i < len(r["eig"]) else np.nan for r in rows],
                lw=0.8)
    a1.set_ylabel("|eigenvalue|")
    a1.set_title("eigenvalues of A over time")
    for nm in names:
        a2.plot(t, [np.nan if r["fit"].get(nm) is None else r["fit"][nm] for r in rows],
                marker=".", lw=0.8, label=nm)
    a2.set_ylabel("one-step fit %")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=7, ncols=3)
    return fig


def register(app: typer.Typer) -> None:
    app.command("track")(checked(track))
