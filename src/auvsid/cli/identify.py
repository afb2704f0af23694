"""``auvsid identify LOG``: batch identification on the first part of a log, scored on the rest.

A thin call into :func:`auvsid.identify` (the library's defaults unless ``--method`` /
``--order`` are given) on the first ``--train`` fraction; the model then runs free from rest
over the whole record and is scored on the held-out part.  Writes ``model.json``,
``metrics.json``, ``report.html`` and ``config.resolved.toml`` atomically.
"""

from __future__ import annotations

import warnings
from pathlib import Path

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
    LogArg,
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
from auvsid.cli.validate import fits, free_run, jsonable, plot_outputs, write_json

DEFAULTS = {
    "data": dict(DATA_DEFAULTS),
    "identify": {"method": None, "order": None, "horizon": None, "train": 0.6},
    "output": {"out": None, "force": False},
}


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


def identify(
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
    method: Method = None,
    order: Order = None,
    horizon: Horizon = None,
    train: Train = None,
    config: Config = None,
    out: Out = None,
    force: Force = None,
    json_out: JsonOut = False,
) -> None:
    """Identify a model from a log: estimate on the first --train fraction, free-run from rest
    over the whole record, score the held-out part; write model.json, metrics.json,
    report.html and config.resolved.toml to --out."""
    import auvsid

    flags = {"data": data_flags(log, inputs, outputs, time, dt, fmt, units, gaps, max_gap,
                                t_range, nan),
             "identify": {"method": method, "order": order, "horizon": horizon,
                          "train": train},
             "output": {"out": None if out is None else str(out), "force": force}}
    cfg = resolve(DEFAULTS, load_config(config), flags)
    idc = check_identify(cfg["identify"])
    frac = float(idc["train"])
    out_dir = output_dir(cfg, "identify")
    data = read_data(cfg["data"])
    n = len(data.t)
    n_train = int(round(frac * n))
    if n_train < 20:
        raise InputError(f"--train {frac} leaves {n_train} estimation samples of {n}; "
                         "need at least 20")
    check_budget_identify(n_train, data.u.shape[1], data.y.shape[1], idc["order"],
                          idc["horizon"], idc["method"])
    kwargs = {k: idc[k] for k in ("method", "order", "horizon") if idc[k] is not None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = auvsid.identify(data.u[:n_train], data.y[:n_train], dt=data.dt, **kwargs)
    if len(getattr(model, "y_names", [])) == len(data.y_names):
        model.y_names = list(data.y_names)
    if len(getattr(model, "u_names", [])) == len(data.u_names):
        model.u_names = list(data.u_names)
    y_sim, notes = free_run(model, data.u)
    notes = [str(w.message) for w in caught] + notes
    problem = unusable(data.y, y_sim, n_train)
    if n - n_train < 2:
        notes.append(f"no held-out score: --train {frac:g} leaves no held-out samples, so "
                     "the model was not tested on data it did not see")
    prov = model.provenance or {}
    sel = prov.get("selection", {}) or {}
    metrics = {
        "log": cfg["data"]["log"], "n_samples": n, "dt": data.dt, "n_train": n_train,
        "t_split": float(data.t[n_train]) if n_train < n else None,
        "inputs": data.u_names, "outputs": data.y_names,
        "model": {"type": type(model).__name__, "method": prov.get("method"),
                  "label": prov.get("label"), "order": getattr(model, "n_states", None),
                  "reason": sel.get("reason")},
        "free_run_from_rest": {
            "train_fit_percent": fits(data.y[:n_train], y_sim[:n_train], data.y_names),
            "test_fit_percent": (fits(data.y[n_train:], y_sim[n_train:], data.y_names)
                                 if n - n_train >= 2 else None)},
        "warnings": notes,
        "usable": problem is None,
        "problem": problem,
    }
    from auvsid.report.html import Report

    with atomic_out_dir(out_dir, bool(cfg["output"]["force"]), command="identify",
                        inputs=config_inputs(cfg)) as tmp:
        model.save(tmp / "model.json")
        fig = plot_outputs(data.t, data.y, {"free run": y_sim}, data.y_names,
                           "free run from rest (dashed: end of the estimation part)",
                           t_split=metrics["t_split"])
        fig.savefig(tmp / "free_run.png", dpi=100)
        rep = Report(f"auvsid identify: {Path(cfg['data']['log']).name}")
        rep.heading("Data")
        rep.paragraph(f"{n} samples at dt = {data.dt:g} s (t = {float(data.t[0]):g} … "
                      f"{float(data.t[-1]):g} s); inputs {', '.join(data.u_names)}; outputs "
                      f"{', '.join(data.y_names)}; estimation on the first {n_train} samples "
                      f"({frac:g}), scored on the rest.")
        rep.heading("Model")
        rep.paragraph(f"{type(model).__name__}, method {prov.get('method')}: "
                      f"{prov.get('label') or ''}")
        if sel.get("reason"):
            rep.paragraph(f"Why: {sel['reason']}")
        rep.heading("Free run from rest")
        fr = metrics["free_run_from_rest"]
        rep.table([{"output": nm, "fit % (estimation part)": fr["train_fit_percent"][nm],
                    "fit % (held-out part)": (fr["test_fit_percent"] or {}).get(nm)}
                   for nm in data.y_names], caption="NRMSE fit %")
        for note in notes:
            rep.paragraph(note, note=True)
        rep.figure(fig, caption="measured outputs and the free run from rest")
        rep.config(cfg)
        rep.write(tmp / "report.html")
        write_json(tmp / "metrics.json", metrics)
        # [chosen]: what identify() used, the automatic choices included; a rerun with this
        # file does not read it back (it searches again), so fix a value in [identify]
        from auvsid.identify.auto import selection_summary

        write_toml(tmp / "config.resolved.toml", {**cfg, "chosen": selection_summary(model)},
                   header="auvsid identify\n[chosen] records what was used; it is not read "
                          "back (set [identify] keys to fix a choice)")
    for note in notes:
        warn(note)
    if json_out:
        emit_json({"out": str(out_dir), **jsonable(metrics)})
    else:
        test = metrics["free_run_from_rest"]["test_fit_percent"] or {}
        typer.echo(f"{type(model).__name__} ({prov.get('method')}); held-out free-run fit %: "
                   + (", ".join(f"{k} {'—' if v is None else f'{v:.1f}'}"
                                for k, v in test.items()) or "none (no held-out part)"))
        typer.echo(f"wrote {out_dir}/model.json, metrics.json, report.html, "
                   "config.resolved.toml")
    if problem is not None:
        fail(f"the model is not usable: {problem}; its outputs are in {out_dir} for "
             "inspection", code=1)


def register(app: typer.Typer) -> None:
    app.command("identify")(checked(identify))
