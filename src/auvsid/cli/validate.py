"""``auvsid validate MODEL LOG``: free-run and k-step fit, residual tests, plots, a report.

Thin calls into :meth:`model.simulate`, :meth:`model.predict` and :mod:`auvsid.metrics`
(``fit_percent``, ``whiteness_test``, ``cross_correlation_test``); the library route is
:func:`validation_metrics`. The free run starts from rest, or, for a log that does not start
at the model's rest (a ship or an AUV logged under way, a record cut from a longer one), from
the state estimated from the log's first samples (``--initial-state auto``, the default;
:func:`auvsid.model.simulation.choose_initial_state`), and then scores after that window.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import typer

from auvsid._validation import InputError
from auvsid.cli._common import checked, emit_json, fail, warn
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
    JsonOut,
    LogArg,
    MaxGap,
    Nan,
    Out,
    Time,
    TRange,
    Units,
)
from auvsid.kernels.jsonable import jsonable as _jsonable

DEFAULTS = {
    "data": dict(DATA_DEFAULTS),
    "validate": {"steps": [1, 10], "max_lag": 25, "alpha": 0.05, "score_from": 0.0,
                 "initial_state": "auto", "init_window": None},
    "output": {"out": None, "force": False},
}


# --------------------------------------------------------------------------- helpers
def jsonable(x):
    """Plain JSON types: arrays to lists, non-finite floats to None (JSON has no NaN)."""
    return _jsonable(x, nonfinite="null", unknown="keep")


def write_json(path: Path, data) -> Path:
    """Write ``jsonable(data)`` as indented JSON."""
    path.write_text(json.dumps(jsonable(data), indent=2) + "\n", encoding="utf-8")
    return path


def fits(y, y_hat, names) -> dict:
    """Fit % per output (``metrics.fit_percent``), None where the output is constant or the
    prediction is not finite (a diverged free run).

    Parameters
    ----------
    y, y_hat : ndarray, shape (n, l)
    names : list of str, length l
    """
    from auvsid.metrics import fit_percent

    out = {}
    for j, name in enumerate(names):
        yj, hj = y[:, j:j + 1], y_hat[:, j:j + 1]
        ok = np.isfinite(hj[:, 0])
        if not ok.all() or np.ptp(yj) == 0:  # NRMSE undefined: constant y or NaN prediction
            out[name] = None
            continue
        out[name] = float(fit_percent(yj, hj)[0])
    return out


def plot_outputs(t, y, curves: dict, names, title: str, t_split: float | None = None,
                 bands: dict | None = None):
    """Measured outputs and model curves, one panel per output (matplotlib Figure).

    ``bands`` maps a curve's label to its (lower, upper) band, each (n, l), shaded in the
    curve's colour (the parameter-uncertainty band of the free run, when the model carries
    one: :func:`free_run_band`).
    """
    from matplotlib.figure import Figure

    n = len(names)
    stride = max(1, len(t) // 2000)  # display only: keeps the inlined SVG small
    if stride > 1:
        title = f"{title} (every {stride}th sample plotted)"
    fig = Figure(figsize=(9.0, 1.6 * n + 0.8), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        ax.plot(t[::stride], y[::stride, j], color="0.55", lw=0.8, label="measured")
        for label, yh in curves.items():
            (line,) = ax.plot(t[::stride], yh[::stride, j], lw=0.9, label=label)
            if bands and label in bands:
                lo, hi = bands[label]
                ax.fill_between(t[::stride], lo[::stride, j], hi[::stride, j], lw=0,
                                color=line.get_color(), alpha=0.3)
        if t_split is not None:
            ax.axvline(t_split, color="k", ls="--", lw=0.8)
        ax.set_ylabel(names[j])
    axes[0].legend(loc="upper right", fontsize=8, ncols=len(curves) + 1)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def plot_correlations(white: dict, cross: dict, y_names, u_names):
    """Residual autocorrelations and input-residual cross-correlations with their bands."""
    from matplotlib.figure import Figure

    acf, ccf = white["acf"], cross["ccf"]
    lags = np.arange(acf.shape[1])
    fig = Figure(figsize=(9.0, 3.6), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    for j, name in enumerate(y_names):
        a1.plot(lags[1:], acf[j, 1:], marker=".", lw=0.8, label=name)
    a1.axhspan(-white["bound"], white["bound"], color="0.85")
    a1.set_title("residual autocorrelation")
    a1.set_xlabel("lag")
    a1.legend(fontsize=7, ncols=2)
    for i, yn in enumerate(y_names):
        for j, un in enumerate(u_names):
            a2.plot(lags, ccf[i, j], lw=0.6, label=f"{yn}/{un}" if len(y_names) < 4 else None)
    a2.axhspan(-cross["bound"], cross["bound"], color="0.85")
    a2.set_title("input-residual cross-correlation")
    a2.set_xlabel("lag")
    return fig


def free_run(model, u, y_init=None):
    """``model.simulate(u)`` from rest (or from ``y_init``, the measured outputs of the first
    samples), with any divergence warning kept as text."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if y_init is None:
            y_sim = np.asarray(model.simulate(u), dtype=float)
        else:
            y_sim = np.asarray(model.simulate(u, y_init=y_init), dtype=float)
    notes = [str(w.message) for w in caught]
    return y_sim, notes


def free_run_band(model, u, y_init=None, level=0.95):
    """The free run's parameter-uncertainty band when the model carries a covariance
    (:func:`auvsid.model.uncertainty.simulation_band`, delta method or sampling): a dict
    with ``lower``, ``upper`` (n, l), ``level``, ``method``; None for a model without
    ``uncertainty``, and (None, note) where the propagation fails. Returns (band, note)."""
    if getattr(model, "uncertainty", None) is None:
        return None, None
    from auvsid.model.uncertainty import simulation_band

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            b = simulation_band(model, u, y_init=y_init, level=level, method="auto",
                                n_samples=200, rng=0)
    except (InputError, ValueError, np.linalg.LinAlgError) as exc:
        return None, f"no prediction band: {exc}"
    if not (np.all(np.isfinite(b["lower"])) and np.all(np.isfinite(b["upper"]))):
        return None, "no prediction band: the perturbed free runs are not finite"
    return b, None


def band_summary(band, y, names, i0):
    """Per output: the band's mean width and the share of the measured samples inside it
    (rows ``i0:``; the band holds the parameter uncertainty only, not the noise)."""
    lo, hi, yy = band["lower"][i0:], band["upper"][i0:], y[i0:]
    inside = (yy >= lo) & (yy <= hi)
    return {"level": band["level"], "method": band["method"],
            "mean_width": {n: float(np.mean(hi[:, j] - lo[:, j])) for j, n in enumerate(names)},
            "measured_inside_percent": {n: float(100 * np.mean(inside[:, j]))
                                        for j, n in enumerate(names)}}


#: input names an AUVLiftedModel gets when it is built without names
_AUV_DEFAULT_INPUTS = ["n_cmd", "delta_r", "delta_s"]


def _generic(names, prefix: str) -> bool:
    """True for the names a model gets when it was built without any (``u0, u1, ...``, or
    the AUV-aware model's default input names): they say nothing about the log's columns."""
    names = list(names)
    return names == [f"{prefix}{j}" for j in range(len(names))] or (
        prefix == "u" and names == _AUV_DEFAULT_INPUTS)


def match_names(model, data):
    """The log's channels in the model's order, matched by name; returns ``(data, notes)``.

    A model that stores channel names (every model ``identify`` and ``track`` write) is
    scored only on channels of the same names: given in another order they are reordered
    to the model's (said in a note), and other names are refused.  A model without names
    (``u0, u1, ...``) is matched by position, and only the counts are checked.
    """
    from dataclasses import replace

    m, l_ = data.u.shape[1], data.y.shape[1]
    mu = getattr(model, "n_inputs", None) or len(getattr(model, "u_names", []) or []) or m
    ly = getattr(model, "n_outputs", None) or len(getattr(model, "y_names", []) or []) or l_
    if (mu, ly) != (m, l_):
        raise InputError(f"the model has {mu} inputs and {ly} outputs but the log selection "
                         f"has {m} inputs and {l_} outputs")
    notes, cols = [], {}
    for what, attr, prefix, given in (("inputs", "u_names", "u", data.u_names),
                                      ("outputs", "y_names", "y", data.y_names)):
        want = list(getattr(model, attr, []) or [])
        given = list(given)
        if not want or _generic(want, prefix) or want == given:
            cols[what] = None
            continue
        if sorted(want) != sorted(given):
            raise InputError(f"the model's {what} are {', '.join(want)} but --{what} gives "
                             f"{', '.join(given)}; channels are matched by name: select the "
                             f"log's columns of those names")
        cols[what] = [given.index(nm) for nm in want]
        notes.append(f"--{what} {','.join(given)} matched by name to the model's order "
                     f"{','.join(want)}")
    kw = {}
    if cols["inputs"] is not None:
        kw.update(u=data.u[:, cols["inputs"]], u_names=list(model.u_names))
    if cols["outputs"] is not None:
        kw.update(y=data.y[:, cols["outputs"]], y_names=list(model.y_names))
    return (replace(data, **kw) if kw else data), notes


def check_sample_time(model, dt: float, given: bool) -> None:
    """The log must be sampled at the model's dt: a discrete-time model scored at another
    rate (or on a log whose time is in other units) gives a meaningless fit."""
    mdt = getattr(model, "dt", None)
    if mdt is None or math.isclose(float(mdt), float(dt), rel_tol=1e-6):
        return
    ratio = float(dt) / float(mdt)
    hint = ""
    if ratio > 100:
        hint = " (is the log's time in milliseconds?)"
    elif ratio < 0.01:
        hint = " (is the log's time in minutes or hours?)"
    what = "--dt" if given else "the log"
    raise InputError(f"{what} gives dt = {dt:g} s but the model's is {float(mdt):g} s{hint}; "
                     f"pass --dt {float(mdt):g} to resample the log to the model's rate")


def check_names(model, data) -> None:
    """The log's channels must match the model's (see :func:`match_names`)."""
    match_names(model, data)


def validation_metrics(model, data, steps, max_lag, alpha, i0: int, initial_state="auto",
                       init_window=None) -> tuple[dict, dict, tuple]:
    """Free-run and k-step fits, residual whiteness and cross-correlation on rows ``i0:``.

    Parameters
    ----------
    model : Model
    data : IOData
        The log, channels in the model's order.
    steps : list of int
        k-step horizons.
    max_lag : int
    alpha : float
    i0 : int
        First scored row.
    initial_state : {"auto", "rest", "measured"}
        How the free run starts (:func:`auvsid.model.simulation.choose_initial_state`):
        "measured" estimates the state from the first ``init_window`` samples and scores
        the free run from ``max(i0, init_window)``; "auto" does so when the log does not
        start at the model's rest.
    init_window : int, optional
        Initialisation window (default 50 samples, at most a quarter of the log).

    Returns
    -------
    metrics : dict
        With ``initial_state`` (one line: ``"rest"`` or ``"estimated from the first N
        samples"`` and why) and ``initial_state_detail`` (mode, window, the offsets of the
        log's start from the model's rest as fractions of the outputs' ranges).
    curves : dict label -> ndarray (N, l)
    tests : (whiteness, cross-correlation) results of :mod:`auvsid.metrics`
    """
    from auvsid.metrics import cross_correlation_test, whiteness_test
    from auvsid.model.simulation import choose_initial_state

    u, y = data.u, data.y
    start = choose_initial_state(model, u, y, initial_state, init_window)
    y_sim, notes = free_run(model, u, y[:start.window] if start.measured else None)
    curves = {"free run": y_sim}
    i_free = max(i0, start.skip)  # the window is fitted, not predicted: never scored
    res: dict = {"free_run": {"fit_percent": fits(y[i_free:], y_sim[i_free:], data.y_names),
                              "scored_from_sample": i_free},
                 "k_step": {}, "warnings": notes,
                 "initial_state": start.describe(), "initial_state_detail": start.to_dict()}
    for k in steps:
        y_k = np.asarray(model.predict(u, y, steps=int(k)), dtype=float)
        rows = slice(max(i0, int(k)), None)  # the first k rows cannot be predicted
        res["k_step"][str(k)] = {"fit_percent": fits(y[rows], y_k[rows], data.y_names)}
        curves[f"{k}-step"] = y_k
    # residual tests on the one-step prediction error (ε(t) = y(t) − ŷ(t | t − 1))
    y1 = np.asarray(model.predict(u, y, steps=1), dtype=float)
    rows = slice(max(i0, 1), None)
    eps, uu = y[rows] - y1[rows], u[rows]
    finite = np.isfinite(eps).all(axis=1)
    eps, uu = eps[finite], uu[finite]
    eps = eps - eps.mean(axis=0)
    lag = min(int(max_lag), max(1, eps.shape[0] // 2 - 1))
    white = whiteness_test(eps, max_lag=lag, alpha=alpha)
    cross = cross_correlation_test(uu - uu.mean(axis=0), eps, max_lag=lag, alpha=alpha)
    res["residuals"] = {
        "max_lag": lag, "alpha": alpha,
        "whiteness": {n: {"q": white["q"][j], "p_value": white["p_value"][j],
                          "white": bool(white["white"][j])}
                      for j, n in enumerate(data.y_names)},
        "cross_correlation": {yn: {un: {"p_value": cross["p_value"][i, j],
                                        "independent": bool(cross["independent"][i, j])}
                                   for j, un in enumerate(data.u_names)}
                              for i, yn in enumerate(data.y_names)},
    }
    return res, curves, (white, cross)


def fit_rows(metrics: dict, names) -> list[dict]:
    """Report table rows: output, free-run fit and each k-step fit."""
    rows = []
    for n in names:
        row = {"output": n, "free run fit %": metrics["free_run"]["fit_percent"][n]}
        for k, v in metrics["k_step"].items():
            row[f"{k}-step fit %"] = v["fit_percent"][n]
        if "residuals" in metrics:
            w = metrics["residuals"]["whiteness"][n]
            row["whiteness p"] = w["p_value"]
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- command
def validate(
    model_path: Path = typer.Argument(..., metavar="MODEL", help="model.json from identify."),
    log: LogArg = None,
    inputs: str = typer.Option(
        None, help="Input channels, comma separated (default: the model's input names)."),
    outputs: str = typer.Option(
        None, help="Output channels, comma separated (default: the model's output names)."),
    time: Time = None,
    dt: Dt = None,
    fmt: Format = None,
    units: Units = None,
    gaps: Gaps = None,
    max_gap: MaxGap = None,
    t_range: TRange = None,
    nan: Nan = None,
    steps: str = typer.Option(None, help="k-step horizons, comma separated (default 1,10)."),
    max_lag: int = typer.Option(None, help="Largest lag of the residual tests (default 25)."),
    score_from: float = typer.Option(
        None, help="Score fits from this fraction of the record on (default 0: all of it); "
                   "the free run starts at the first sample (see --initial-state)."),
    initial_state: str = typer.Option(
        None, "--initial-state",
        help="How the free run starts: rest, measured (the state estimated from the first "
             "--init-window samples, which are then not scored) or auto (default: measured "
             "when the log's first samples are more than 10 % of an output's range from the "
             "model's rest)."),
    init_window: int = typer.Option(
        None, "--init-window",
        help="Samples the initial state is estimated from (default 50, at most a quarter "
             "of the log)."),
    config: Config = None,
    out: Out = None,
    force: Force = None,
    json_out: JsonOut = False,
) -> None:
    """Validate a model on a log: free-run and k-step fit per output, residual whiteness and
    input-residual cross-correlation tests, plots, metrics.json and report.html."""
    from auvsid import load_model

    flags = {"data": data_flags(log, inputs, outputs, time, dt, fmt, units, gaps, max_gap,
                                t_range, nan),
             "validate": {"steps": _steps(steps), "max_lag": max_lag,
                          "score_from": score_from, "initial_state": initial_state,
                          "init_window": init_window},
             "output": {"out": None if out is None else str(out), "force": force}}
    cfg = resolve(DEFAULTS, load_config(config), flags)
    v = cfg["validate"]
    v["steps"] = _steps(v["steps"])
    if not 0.0 <= float(v["score_from"]) < 1.0:
        raise InputError(f"--score-from must be in [0, 1), got {v['score_from']}")
    if v["initial_state"] not in ("auto", "rest", "measured"):
        raise InputError(f"--initial-state must be auto, rest or measured, got "
                         f"{v['initial_state']!r}")
    if v["init_window"] is not None and (isinstance(v["init_window"], bool)
                                         or not isinstance(v["init_window"], int)
                                         or v["init_window"] < 1):
        raise InputError(f"--init-window must be an integer >= 1, got {v['init_window']!r}")
    if not Path(model_path).is_file():
        raise FileNotFoundError(f"{model_path}: no such model file")
    cfg["validate"]["model"] = str(Path(model_path).resolve())
    out_dir = output_dir(cfg, "validate")
    model = load_model(model_path)
    for key, attr in (("inputs", "u_names"), ("outputs", "y_names")):
        if cfg["data"][key] is None:  # default: the channels the model was identified from
            cfg["data"][key] = list(getattr(model, attr, []) or []) or None
    data = read_data(cfg["data"])
    check_sample_time(model, data.dt, given=cfg["data"]["dt"] is not None)
    data, name_notes = match_names(model, data)
    if not 1 <= int(v["max_lag"]) <= len(data.t) // 2:
        raise InputError(f"--max-lag must be in [1, {len(data.t) // 2}] (half the "
                         f"{len(data.t)} samples), got {v['max_lag']}")
    i0 = int(round(float(v["score_from"]) * len(data.t)))
    metrics, curves, tests = validation_metrics(model, data, v["steps"], v["max_lag"],
                                                v["alpha"], i0, v["initial_state"],
                                                v["init_window"])
    start_text = ("from rest" if metrics["initial_state_detail"]["mode"] == "rest" else
                  f"from the state of the first {metrics['initial_state_detail']['window']} "
                  "samples")
    metrics["warnings"] = name_notes + metrics["warnings"]
    detail = metrics["initial_state_detail"]
    band, band_note = free_run_band(
        model, data.u, data.y[:detail["window"]] if detail["mode"] == "measured" else None)
    if band_note:
        metrics["warnings"].append(band_note)
    if band is not None:
        metrics["free_run"]["band"] = {
            **band_summary(band, data.y, data.y_names,
                           metrics["free_run"]["scored_from_sample"]),
            "parametrisation": model.uncertainty.parametrisation,
            "covariance": model.uncertainty.method}
    metrics.update(model=str(model_path), log=cfg["data"]["log"], n_samples=len(data.t),
                   dt=data.dt, scored_from_sample=i0, scored_from_t=float(data.t[i0]),
                   inputs=data.u_names, outputs=data.y_names)
    from auvsid.report.html import Report

    with atomic_out_dir(out_dir, bool(cfg["output"]["force"]), command="validate",
                        inputs=config_inputs(cfg)) as tmp:
        fig = plot_outputs(data.t, data.y, curves, data.y_names,
                           f"free run {start_text} and k-step predictions"
                           + (f" (shaded: {100 * band['level']:g} % parameter band)"
                              if band is not None else ""),
                           t_split=float(data.t[i0]) if i0 else None,
                           bands=None if band is None else
                           {"free run": (band["lower"], band["upper"])})
        fig.savefig(tmp / "fit.png", dpi=100)
        fig2 = plot_correlations(*tests, data.y_names, data.u_names)
        fig2.savefig(tmp / "residuals.png", dpi=100)
        rep = Report(f"auvsid validate: {Path(model_path).name} on {Path(data_log(cfg)).name}")
        rep.paragraph(f"{len(data.t)} samples at dt = {data.dt:g} s; inputs "
                      f"{', '.join(data.u_names)}; outputs {', '.join(data.y_names)}; "
                      f"scored from t = {float(data.t[i0]):g} s; initial state of the free "
                      f"run: {metrics['initial_state']}.")
        rep.table(fit_rows(metrics, data.y_names), caption="fit % per output")
        if band is not None:
            bs = metrics["free_run"]["band"]
            rep.table([{"output": n, "mean band width": bs["mean_width"][n],
                        "measured inside %": bs["measured_inside_percent"][n]}
                       for n in data.y_names],
                      caption=f"{100 * bs['level']:g} % free-run band from the parameter "
                              f"covariance ({bs['covariance']}, {bs['method']}; "
                              "docs/theory/uncertainty.md): it holds the parameter "
                              "uncertainty, not the measurement noise")
        for note in metrics["warnings"]:
            rep.paragraph(note, note=True)
        rep.figure(fig, caption=f"measured outputs, free run {start_text} and k-step "
                                "predictions")
        rep.figure(fig2, caption="one-step residual tests (shaded: the 95 % band)")
        rep.config(cfg)
        rep.write(tmp / "report.html")
        write_json(tmp / "metrics.json", metrics)
        write_toml(tmp / "config.resolved.toml", cfg, header="auvsid validate")
    summary = {"out": str(out_dir), **jsonable(metrics)}
    for note in metrics["warnings"]:
        warn(note)
    if json_out:
        emit_json(summary)
    else:
        for line in fit_lines(metrics):
            typer.echo(line)
        typer.echo(f"wrote {out_dir}/metrics.json, report.html")
    free = metrics["free_run"]["fit_percent"]
    if free and all(f is None for f in free.values()):
        fail("no output could be scored in free run (the run diverged or the outputs are "
             f"constant); the details are in {out_dir}/metrics.json", code=1)


def fit_lines(metrics: dict) -> list[str]:
    """The fits of :func:`validation_metrics` as terminal lines: free run, each k-step, and
    how the free run started.

    Examples
    --------
    >>> fit_lines({"free_run": {"fit_percent": {"u": 91.234, "q": None}},
    ...            "k_step": {"10": {"fit_percent": {"u": 99.0, "q": 95.04}}}})
    ['free-run fit %: u 91.2, q —', '10-step fit %: u 99.0, q 95.0']
    """
    def fmt(d):
        return ", ".join(f"{n} {'—' if f is None else f'{f:.1f}'}" for n, f in d.items())

    out = [f"free-run fit %: {fmt(metrics['free_run']['fit_percent'])}"]
    for k, v in metrics.get("k_step", {}).items():
        out.append(f"{k}-step fit %: {fmt(v['fit_percent'])}")
    if "initial_state" in metrics:
        out.append(f"initial state: {metrics['initial_state']}")
    return out


def data_log(cfg: dict) -> str:
    return str(cfg["data"]["log"])


def _steps(spec):
    if spec is None:
        return None
    parts = spec.split(",") if isinstance(spec, str) else list(spec)
    try:
        ks = [int(p) for p in parts]
    except (TypeError, ValueError):
        raise InputError(f"--steps {spec!r}: expected positive integers, e.g. 1,10") from None
    if not ks or any(k < 1 for k in ks):
        raise InputError(f"--steps {spec!r}: expected positive integers, e.g. 1,10")
    return ks


def register(app: typer.Typer) -> None:
    app.command("validate")(checked(validate))
