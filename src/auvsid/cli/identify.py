"""``auvsid identify LOG...``: batch identification on the first part of a log, scored on the
rest; or on several experiments (logs, or the segments of one), some of them held out.

A thin call into :func:`auvsid.identify` (the library's defaults unless ``--method`` /
``--order`` are given).  One log: estimation on the first ``--train`` fraction; the model then
runs free over the whole record, from rest or, for a log that does not start at the model's
rest, from its measured first samples (:func:`auvsid.model.simulation.choose_initial_state`,
"auto", as ``auvsid validate``), and is scored on the held-out part.  Several
experiments (several LOG files, and/or ``--segments`` cutting each log at its gaps or at given
times): the first ``--train`` fraction of the experiments, in the order given, are fitted as
one data set (no Hankel or regression row spans two of them; docs/io.md, "Several
experiments"), the others are held out whole; every experiment is run free from the state
estimated on its first samples (:func:`auvsid.model.simulation.choose_initial_state`, mode
"measured": each experiment has its own initial state) and scored after them.
Writes ``model.json``, ``metrics.json``, ``report.html`` and ``config.resolved.toml``
atomically.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Annotated

import typer

from auvsid._validation import InputError, check_int
from auvsid.cli._common import check_budget_identify, checked, emit_json, fail, warn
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
    VehicleOpt,
)
from auvsid.cli.validate import (
    fits,
    free_run,
    free_run_band,
    jsonable,
    plot_outputs,
    write_json,
)

DEFAULTS = {
    # logs: further logs, each an experiment; segments: "gaps" or "T1,T2,..." (s)
    "data": {**DATA_DEFAULTS, "logs": None, "segments": None},
    "identify": {"method": None, "order": None, "horizon": None, "train": 0.6, "vehicle": None},
    "output": {"out": None, "force": False},
}

Logs = Annotated[list[Path], typer.Argument(
    metavar="LOG...", help=r"Log file(s); several are fitted as experiments (or \[data] log, "
    "logs).", show_default=False)]
Segments = Annotated[str, typer.Option(
    help="Cut each log into experiments: 'gaps' (every gap-free segment) or times T1,T2,... "
         "s.")]


def check_identify(idc: dict) -> dict:
    """Check a resolved ``[identify]`` table (``--train`` fraction, ``--method`` name);
    returns it. Shared by ``identify`` and ``identify-many``."""
    from auvsid.identify import METHODS

    if not 0.0 < float(idc["train"]) <= 1.0:
        raise InputError(f"--train must be in (0, 1], got {float(idc['train'])}")
    if idc["method"] is not None and idc["method"] not in METHODS:
        raise InputError(f"--method {idc['method']!r}: valid methods are "
                         f"{', '.join(sorted(METHODS))}")
    for key, least in (("order", 1), ("horizon", 2)):
        if idc[key] is not None:
            idc[key] = check_int(f"--{key}", idc[key], minimum=least)
    return idc


def unusable(y, y_sim, n_train: int) -> str | None:
    """Why a free run from rest makes the model unusable (None if it does not): it is not
    finite, or it leaves the range of the data by orders of magnitude (diverged).

    Parameters
    ----------
    y, y_sim : ndarray, shape (n_samples, l)
    n_train : int
        Rows of the estimation part (the message says where the run diverged).
    """
    import numpy as np

    bad = ~np.isfinite(y_sim).all(axis=1)
    scale = np.maximum(np.nanmax(np.abs(y), axis=0), 1e-12)
    blown = (np.abs(np.where(np.isfinite(y_sim), y_sim, 0.0)) > 1e3 * scale).any(axis=1)
    rows = np.flatnonzero(bad if bad.any() else blown)
    if rows.size == 0:
        return None
    part = "estimation part" if rows[0] < n_train else "held-out part"
    return (f"its free run from rest diverges (first at sample {int(rows[0])}, in the "
            f"{part}), so no fit can be scored")


def parse_segments(value) -> str | list[float] | None:
    """``--segments``: None, ``"gaps"``, or the increasing cut times T1,T2,... (s).

    >>> parse_segments("gaps"), parse_segments("120, 300.5"), parse_segments(None)
    ('gaps', [120.0, 300.5], None)
    """
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    if isinstance(value, str) and value.strip() == "gaps":
        return "gaps"
    parts = value if isinstance(value, list) else value.split(",")
    try:
        times = [float(p) for p in parts]
    except (TypeError, ValueError):
        raise InputError(f"--segments must be 'gaps' or cut times T1,T2,... in s, got "
                         f"{value!r}") from None
    if not times or any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise InputError(f"--segments times must increase, got {value!r}")
    return times


def _cut(data, times, name):
    """The pieces of ``data`` between the cut times (each cut inside the record)."""
    import numpy as np

    t = data.t
    idx = []
    for T in times:
        if not float(t[0]) < T < float(t[-1]):
            raise InputError(f"{name}: --segments time {T:g} s is outside the log (t = "
                             f"{float(t[0]):g} … {float(t[-1]):g} s)")
        idx.append(int(np.searchsorted(t, T)))
    bounds = [0, *idx, len(t)]
    return [data[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def read_experiments(cfg: dict):
    """The experiments of a resolved configuration: every log (the LOG arguments, [data]
    log and logs), each cut by [data] segments; returns (experiments, names, paths).

    A problem in one log is a one-line error that names the file.
    """
    data = cfg["data"]
    paths = ([data["log"]] if data.get("log") else []) + list(data.get("logs") or [])
    if not paths:
        raise InputError("no log given: pass LOG or set [data] log in --config")
    seg = parse_segments(data.get("segments"))
    experiments, names, resolved = [], [], []
    for p in paths:
        one = {**data, "log": str(p)}
        nm = Path(p).name
        try:
            got = read_data(one, all_segments=seg == "gaps")
        except InputError as exc:
            msg = str(exc)
            raise InputError(msg if nm in msg else f"{nm}: {msg}") from None
        resolved.append(one["log"])
        pieces = got if isinstance(got, list) else (
            _cut(got, seg, nm) if isinstance(seg, list) else [got])
        for k, d in enumerate(pieces):
            experiments.append(d)
            names.append(nm if len(pieces) == 1 else
                         f"{nm} [{k}] t = {float(d.t[0]):g} … {float(d.t[-1]):g} s")
    data["log"], data["logs"] = resolved[0], (resolved[1:] or None)
    if isinstance(seg, list):
        data["segments"] = ",".join(f"{T:g}" for T in seg)
    return experiments, names, resolved


def _name_experiments(exc: InputError, names) -> InputError:
    """The library's "experiment i" with the experiment's log (and segment) named."""
    msg = re.sub(r"experiment (\d+)",
                 lambda m: (f"experiment {m.group(1)} ({names[int(m.group(1))]})"
                            if int(m.group(1)) < len(names) else m.group(0)), str(exc))
    return InputError(msg)


def identify(
    logs: Logs = None,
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
    segments: Segments = None,
    method: Method = None,
    order: Order = None,
    horizon: Horizon = None,
    train: Train = None,
    vehicle: VehicleOpt = None,
    config: Config = None,
    out: Out = None,
    force: Force = None,
    json_out: JsonOut = False,
) -> None:
    """Identify a model from a log: estimate on the first --train fraction, free-run over the
    whole record (from rest, or from the first samples of a log not at rest), score the
    held-out part; write model.json, metrics.json,
    report.html and config.resolved.toml to --out.  Several logs (or --segments): each is an
    experiment, the first --train fraction of them are fitted together and the rest held
    out whole."""
    logs = list(logs or [])
    flags = {"data": {**data_flags(logs[0] if logs else None, inputs, outputs, time, dt, fmt,
                                   units, gaps, max_gap, t_range, nan),
                      "logs": [str(p) for p in logs[1:]] or None, "segments": segments},
             "identify": {"method": method, "order": order, "horizon": horizon,
                          "train": train, "vehicle": vehicle},
             "output": {"out": None if out is None else str(out), "force": force}}
    cfg = resolve(DEFAULTS, load_config(config), flags)
    idc = check_identify(cfg["identify"])
    out_dir = output_dir(cfg, "identify")
    if cfg["data"].get("logs") or cfg["data"].get("segments") is not None:
        return _identify_experiments(cfg, idc, out_dir, json_out)
    _identify_one(cfg, idc, out_dir, json_out)


def _adopt_names(model, data) -> None:
    """Give the model the log's channel names where the counts agree."""
    if len(getattr(model, "y_names", [])) == len(data.y_names):
        model.y_names = list(data.y_names)
    if len(getattr(model, "u_names", [])) == len(data.u_names):
        model.u_names = list(data.u_names)


def _model_summary(model, **extra) -> dict:
    """The ``metrics.json`` "model" entry: class, method, label, order, why chosen."""
    prov = model.provenance or {}
    sel = prov.get("selection", {}) or {}
    return {"type": type(model).__name__, "method": prov.get("method"),
            "label": prov.get("label"), "order": getattr(model, "n_states", None),
            "reason": sel.get("reason"), **extra}


def _report_model(rep, model) -> None:
    """The report's "Model" section."""
    prov = model.provenance or {}
    rep.heading("Model")
    rep.paragraph(f"{type(model).__name__}, method {prov.get('method')}: "
                  f"{prov.get('label') or ''}")
    reason = (prov.get("selection", {}) or {}).get("reason")
    if reason:
        rep.paragraph(f"Why: {reason}")


def _write_outputs(tmp, rep, fig, caption, cfg, metrics, notes, model) -> None:
    """Notes, figure, configuration, report.html, metrics.json and config.resolved.toml."""
    from auvsid.identify.auto import selection_summary

    for note in notes:
        rep.paragraph(note, note=True)
    rep.figure(fig, caption=caption)
    rep.config(cfg)
    rep.write(tmp / "report.html")
    write_json(tmp / "metrics.json", metrics)
    # [chosen]: what identify() used, the automatic choices included; a rerun with this
    # file does not read it back (it searches again), so fix a value in [identify]
    write_toml(tmp / "config.resolved.toml", {**cfg, "chosen": selection_summary(model)},
               header="auvsid identify\n[chosen] records what was used; it is not read "
                      "back (set [identify] keys to fix a choice)")


def _announce(model, out_dir, json_out, metrics, notes, fits_line, problem,
              extra_lines=()) -> None:
    """Warnings, then the JSON or the human summary, then the exit code of an unusable model."""
    for note in notes:
        warn(note)
    if json_out:
        emit_json({"out": str(out_dir), **jsonable(metrics)})
    else:
        typer.echo(fits_line)
        for line in extra_lines:
            typer.echo(line)
        typer.echo(f"wrote {out_dir}/model.json, metrics.json, report.html, "
                   "config.resolved.toml")
    if problem is not None:
        fail(f"the model is not usable: {problem}; its outputs are in {out_dir} for "
             "inspection", code=1)


def _fit_text(test: dict) -> str:
    return ", ".join(f"{k} {'—' if v is None else f'{v:.1f}'}" for k, v in test.items())


def _identify_one(cfg, idc, out_dir, json_out) -> None:
    """One log: estimation on the first --train fraction, the rest held out."""
    import auvsid

    frac = float(idc["train"])
    data = read_data(cfg["data"])
    n = len(data.t)
    n_train = int(round(frac * n))
    if n_train < 20:
        raise InputError(f"--train {frac} leaves {n_train} estimation samples of {n}; "
                         "need at least 20")
    check_budget_identify(n_train, data.u.shape[1], data.y.shape[1], idc["order"],
                          idc["horizon"], idc["method"])
    kwargs = {k: idc[k] for k in ("method", "order", "horizon", "vehicle")
              if idc.get(k) is not None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = auvsid.identify(data.u[:n_train], data.y[:n_train], dt=data.dt, **kwargs)
    _adopt_names(model, data)
    from auvsid.model.simulation import choose_initial_state

    # a log that does not start at the model's rest runs from its measured first samples
    # (which are then not scored), one that does from rest, as `auvsid validate` does
    start = choose_initial_state(model, data.u[:n_train], data.y[:n_train])
    y_sim, notes = free_run(model, data.u, data.y[:start.window] if start.measured else None)
    i_free = start.skip
    notes = [str(w.message) for w in caught] + notes
    problem = unusable(data.y, y_sim, n_train)
    if n - n_train < 2:
        notes.append(f"no held-out score: --train {frac:g} leaves no held-out samples, so "
                     "the model was not tested on data it did not see")
    metrics = {
        "log": cfg["data"]["log"], "n_samples": n, "dt": data.dt, "n_train": n_train,
        "t_split": float(data.t[n_train]) if n_train < n else None,
        "inputs": data.u_names, "outputs": data.y_names,
        "model": _model_summary(model),
        # the free run over the log (the key keeps its name from the releases that always
        # started from rest; "initial_state" says how this one started)
        "free_run_from_rest": {
            "train_fit_percent": fits(data.y[i_free:n_train], y_sim[i_free:n_train],
                                      data.y_names),
            "test_fit_percent": (fits(data.y[n_train:], y_sim[n_train:], data.y_names)
                                 if n - n_train >= 2 else None),
            "scored_from_sample": i_free},
        "initial_state": start.describe(),
        "warnings": notes,
        "usable": problem is None,
        "problem": problem,
    }
    from auvsid.report.html import Report

    with atomic_out_dir(out_dir, bool(cfg["output"]["force"]), command="identify",
                        inputs=config_inputs(cfg)) as tmp:
        model.save(tmp / "model.json")
        band, band_note = free_run_band(model, data.u,
                                        data.y[:start.window] if start.measured else None)
        if band_note:
            notes.append(band_note)
        fig = plot_outputs(data.t, data.y, {"free run": y_sim}, data.y_names,
                           f"free run, initial state {start.mode} (dashed: end of the "
                           "estimation part"
                           + (f"; shaded: {100 * band['level']:g} % parameter band)"
                              if band is not None else ")"), t_split=metrics["t_split"],
                           bands=None if band is None else
                           {"free run": (band["lower"], band["upper"])})
        fig.savefig(tmp / "free_run.png", dpi=100)
        rep = Report(f"auvsid identify: {Path(cfg['data']['log']).name}")
        rep.heading("Data")
        rep.paragraph(f"{n} samples at dt = {data.dt:g} s (t = {float(data.t[0]):g} … "
                      f"{float(data.t[-1]):g} s); inputs {', '.join(data.u_names)}; outputs "
                      f"{', '.join(data.y_names)}; estimation on the first {n_train} samples "
                      f"({frac:g}), scored on the rest.")
        _report_model(rep, model)
        rep.heading("Free run")
        rep.paragraph(f"Initial state: {start.describe()}.")
        fr = metrics["free_run_from_rest"]
        rep.table([{"output": nm, "fit % (estimation part)": fr["train_fit_percent"][nm],
                    "fit % (held-out part)": (fr["test_fit_percent"] or {}).get(nm)}
                   for nm in data.y_names], caption="NRMSE fit %")
        _write_outputs(tmp, rep, fig, f"measured outputs and the free run "
                       f"({start.describe()})", cfg, metrics, notes, model)
    test = metrics["free_run_from_rest"]["test_fit_percent"] or {}
    _announce(model, out_dir, json_out, metrics, notes,
              f"{type(model).__name__} ({metrics['model']['method']}); held-out free-run "
              f"fit %: {_fit_text(test) or 'none (no held-out part)'}", problem,
              [f"initial state: {start.describe()}"] if start.measured else ())


def _identify_experiments(cfg, idc, out_dir, json_out) -> None:
    """Several experiments: fit the first --train fraction of them together, hold out the
    rest whole, run every one free from its own start and score it."""
    import auvsid
    from auvsid.model.simulation import choose_initial_state

    exps, names, paths = read_experiments(cfg)
    E = len(exps)
    if E == 1:  # one log, one segment: the one-log recipe (--train splits the record)
        warn(f"--segments: {names[0]} has one segment; identified as one log")
        return _identify_one({**cfg, "data": {**cfg["data"], "segments": None}}, idc,
                             out_dir, json_out)
    frac = float(idc["train"])
    n_fit = E if frac >= 1.0 or E == 1 else min(E - 1, max(1, int(round(frac * E))))
    for i, d in enumerate(exps[1:], 1):
        if abs(d.dt - exps[0].dt) > 1e-9 * exps[0].dt:
            raise InputError(f"experiment {i} ({names[i]}) has dt = {d.dt:g} s, experiment 0 "
                             f"({names[0]}) has {exps[0].dt:g} s; pass --dt to resample every "
                             "log to one grid")
    n_train = sum(len(d.t) for d in exps[:n_fit])
    check_budget_identify(n_train, exps[0].u.shape[1], exps[0].y.shape[1], idc["order"],
                          idc["horizon"], idc["method"])
    kwargs = {k: idc[k] for k in ("method", "order", "horizon", "vehicle")
              if idc.get(k) is not None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = auvsid.identify(exps[:n_fit] if n_fit > 1 else exps[0], **kwargs)
        except InputError as exc:
            raise _name_experiments(exc, names) from None
    first = exps[0]
    _adopt_names(model, first)
    notes = [str(_name_experiments(InputError(str(w.message)), names[:n_fit]))
             for w in caught]
    rows, curves, problem = [], [], None
    for i, (d, nm) in enumerate(zip(exps, names, strict=True)):
        # each experiment has its own initial state (a nuisance of the fit, too): always
        # estimated from its first samples, which are then not scored
        start = choose_initial_state(model, d.u, d.y, "measured")
        y_sim, more = free_run(model, d.u, d.y[:start.window] if start.measured else None)
        notes += [f"{nm}: {m}" for m in more]
        k0 = start.skip
        why = unusable(d.y, y_sim, len(d.t) if i < n_fit else 0)
        if why is not None and problem is None:
            problem = f"{nm}: {why}"
        rows.append({"name": nm, "role": "estimation" if i < n_fit else "held-out",
                     "n_samples": len(d.t), "t0": float(d.t[0]), "t1": float(d.t[-1]),
                     "initial_state": start.describe(), "scored_from_sample": k0,
                     "fit_percent": (fits(d.y[k0:], y_sim[k0:], d.y_names)
                                     if len(d.t) - k0 >= 2 else None)})
        curves.append(y_sim)
    if n_fit == E:
        notes.append(f"no held-out score: --train {frac:g} fits all {E} experiments, so the "
                     "model was not tested on data it did not see")
    sel = (model.provenance or {}).get("selection", {}) or {}
    held = [r for r in rows if r["role"] == "held-out"]
    metrics = {
        "logs": paths, "n_experiments": E, "n_fitted": n_fit, "dt": first.dt,
        "segments": cfg["data"].get("segments"), "inputs": first.u_names,
        "outputs": first.y_names,
        "model": _model_summary(model, validation=sel.get("validation")),
        "experiments": rows,
        "held_out_fit_percent": _mean_fits(held, first.y_names),
        "warnings": notes, "usable": problem is None, "problem": problem,
    }
    from auvsid.report.html import Report

    show = next((i for i, r in enumerate(rows) if r["role"] == "held-out"), E - 1)
    with atomic_out_dir(out_dir, bool(cfg["output"]["force"]), command="identify",
                        inputs=[Path(p) for p in paths]) as tmp:
        model.save(tmp / "model.json")
        d = exps[show]
        fig = plot_outputs(d.t, d.y, {"free run": curves[show]}, d.y_names,
                           f"free run on {rows[show]['role']} experiment {show}: "
                           f"{names[show]}")
        fig.savefig(tmp / "free_run.png", dpi=100)
        rep = Report(f"auvsid identify: {E} experiments")
        rep.heading("Data")
        rep.paragraph(f"{E} experiments at dt = {first.dt:g} s; inputs "
                      f"{', '.join(first.u_names)}; outputs {', '.join(first.y_names)}; the "
                      f"first {n_fit} fitted together, the other {E - n_fit} held out whole.")
        _report_model(rep, model)
        rep.heading("Free run of every experiment")
        rep.table([{"experiment": r["name"], "role": r["role"], "start": r["initial_state"],
                    **{f"fit % {k}": v for k, v in (r["fit_percent"] or {}).items()}}
                   for r in rows], caption="NRMSE fit % (after the initialisation window "
                                           "when the state was estimated)")
        _write_outputs(tmp, rep, fig, "measured outputs and the free run", cfg, metrics,
                       notes, model)
    test = metrics["held_out_fit_percent"] or {}
    _announce(model, out_dir, json_out, metrics, notes,
              f"{type(model).__name__} ({metrics['model']['method']}) on {n_fit} of {E} "
              f"experiments; held-out free-run fit %: "
              f"{_fit_text(test) or 'none (no held-out experiment)'}", problem)


def _mean_fits(rows, names) -> dict | None:
    """Mean fit % per output over the held-out experiments (None where one is missing)."""
    import numpy as np

    if not rows:
        return None
    out = {}
    for nm in names:
        vals = [(r["fit_percent"] or {}).get(nm) for r in rows]
        out[nm] = None if any(v is None for v in vals) else float(np.mean(vals))
    return out


def register(app: typer.Typer) -> None:
    app.command("identify")(checked(identify))
