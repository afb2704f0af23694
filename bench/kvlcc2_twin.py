"""The calibrated twin of the KVLCC2: the MMG ship file ``kvlcc2-mmg`` calibrated on the measured
MARIN free-running model tests.

``kvlcc2-mmg`` is the physics-based 3-DOF MMG model of Yasukawa & Yoshimura (2015) for the
7.00 m KVLCC2 model (scale 1:45.7), the model MARIN ran for the SIMMAN 2008 free-running
tests (Stern et al. 2011). Here its hydrodynamic, propeller and rudder coefficients are
calibrated by :func:`auvsid.calibrate` (output error through the MMG simulator, forward-
difference Jacobian ``jacobian="fd"``, ``free=None``: the coefficients the logs determine,
chosen by column-pivoted QR at the prior; per log the initial u, v, r and rudder angle as
nuisance) on measured runs, and the calibrated file is run free on runs it did not see.

Data: the runs of ``bench/realdata.py`` (``auvsid.datasets.kvlcc2_marin``, ``decimate=4``),
read at model scale (``scale="model"``, dt = 0.08 s, the MMG file's own scale) with the
commands the ship's actuators take: ``cmd_delta = -δ`` (the MARIN records follow the ITTC
convention, a positive rudder angle turns to port; the MMG one the opposite, so
δ_MMG = -δ_MARIN, as in ``bench/sim_to_real.py``) and ``cmd_n = rpm / 60`` (the measured
propeller rate, rps); outputs u, v, r. The simulator integrates at dt / 4 = 0.02 s with each
command held over its sample (the calibration's own substeps).

- **Leave one zig-zag out** (zz_10, zz_-10, zz_20, zz_-20): calibrated on the three other
  zig-zags with the defaults; the held-out zig-zag is run free with the calibrated file and
  with the prior and scored as ``bench/realdata.py`` scores its models on the same run: its
  models (NARX, as its defaults choose on every fold) take the first ``WINDOW`` = 50 samples
  as their measured past and run free after them, fit % of u, v, r after the window
  (``realdata._fits``, on ``realdata``'s full-scale run; the MMG prediction is Froude-scaled
  to full scale, which leaves the fit unchanged). The MMG run does the same: the first 50
  samples are the measured u, v, r, and the simulator starts at sample 49 (the window's last
  one) from its measured u, v, r with the measured (sign-converted) rudder angle as the
  rudder state, driven by the measured rudder and propeller rate from there on. Recorded per
  fold: the free set and how many of its coefficients the calibration calls identifiable,
  the calibration's wall time, the largest relative change from the prior, and the
  calibrated and prior free runs' fit on the training runs (the calibration's own: from its
  estimated initial states).
- **Turning circles** (tc_35, tc_-35, ±35°, beyond the zig-zags' rudder range): calibrated on
  the four zig-zags, the circles replayed open loop (measured rudder, sign converted,
  measured propeller rate) with the same 50-sample start, and the IMO MSC.137(76) figures
  (advance, transfer, tactical diameter, steady turning rate) of the predicted u, v, r
  integrated to a track (``manoeuvre_figures(run, predicted=...)`` on the full-scale run)
  against the recorded track's (``manoeuvre_figures(run)``), with the recorded u, v, r
  integrated the same way (the integration floor); relative errors of the magnitudes (a
  steady turning rate's sign is the side of the turn), for the prior and the calibrated
  file.
- **Variant** (:data:`VARIANT`): the same folds and circles calibrated with the robust loss
  ``loss="soft_l1"`` (the rest as the defaults), reported beside the defaults.

Run: ``.venv/bin/python bench/kvlcc2_twin.py [--root DIR] [--quick] [--update-doc]``; prints
the tables and writes ``bench/results/kvlcc2_twin.json`` (``--quick``: one fold, no circles,
no variant, not written unless ``--out`` is given; ``--update-doc`` rewrites the page's
tables; ``--doc-only`` rewrites them from the recorded file without calibrating, e.g. after
``bench/realdata.py`` changed the black-box columns, and lists the prose phrases to
update). ``doc_tables`` renders the tables of ``docs/benchmarks.md`` ("KVLCC2 calibrated
twin") from that file and ``bench/results/realdata.json`` (the black-box columns), and
``doc_phrases`` the numbers of its prose (tests/test_kvlcc2_twin.py checks that the page
holds both).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import auvsid  # noqa: E402
from auvsid import datasets  # noqa: E402
from auvsid.calibrate import calibrate  # noqa: E402
from auvsid.datasets import KVLCC2_SCALE, manoeuvre_figures  # noqa: E402
from auvsid.datasets.kvlcc2 import CHANNELS  # noqa: E402
from auvsid.io import IOData  # noqa: E402
from auvsid.sim.mmg import load_mmg, mmg_simulate  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _provenance import git_state  # noqa: E402, I001 (bench/_provenance.py)
from realdata import WINDOW, _fits, _num  # noqa: E402 (bench/realdata.py: its protocol)

OUT = HERE / "results" / "kvlcc2_twin.json"
REALDATA = HERE / "results" / "realdata.json"
VEHICLE = "kvlcc2-mmg"
DECIMATE = 4
ZIGZAGS = ("zz_10", "zz_-10", "zz_20", "zz_-20")
CIRCLES = ("tc_35", "tc_-35")
OUTPUTS = ("u", "v", "r")
#: the sample the MMG free run starts from: the last of the measured window
START = WINDOW - 1
#: the named variant: the defaults with the robust loss of scipy's least_squares
VARIANT = {"name": "robust loss", "options": {"loss": "soft_l1"}}
#: turning-circle figures reported
TC_FIGS = ("advance", "transfer", "tactical_diameter", "steady_turning_rate")


# ---------------------------------------------------------------------------- data
def load_runs(root, decimate: int = DECIMATE) -> dict:
    """name -> (full-scale run of ``bench/realdata.py``, model-scale run with δ and rpm)."""
    full = datasets.kvlcc2_marin(root, decimate=decimate)
    model = datasets.kvlcc2_marin(root, inputs=("delta", "rpm"), decimate=decimate,
                                  scale="model")
    return {r.meta["run"]: (r, m) for r, m in zip(full.zigzags + full.turning_circles,
                                                 model.zigzags + model.turning_circles,
                                                 strict=True)}


def calibration_log(run: IOData) -> IOData:
    """A model-scale run as a calibration log of the MMG ship: commands ``cmd_delta = -δ``
    (ITTC to MMG sign) and ``cmd_n = rpm / 60`` (N, 2), outputs u, v, r (N, 3)."""
    d, rpm = run.u[:, run.u_names.index("delta")], run.u[:, run.u_names.index("rpm")]
    u = np.column_stack([-d, rpm / 60.0])
    y = np.column_stack([run.y[:, run.y_names.index(c)] for c in OUTPUTS])
    return IOData(t=run.t, u=u, y=y, dt=run.dt, u_names=["cmd_delta", "cmd_n"],
                  y_names=list(OUTPUTS), meta=dict(run.meta))


def to_full_scale(y_model: np.ndarray) -> np.ndarray:
    """Model-scale u, v, r (N, 3) Froude-scaled to full scale (value_full = value_model ·
    λ^-e with e the channel's exponent of :data:`auvsid.datasets.CHANNELS`)."""
    f = np.array([KVLCC2_SCALE ** -CHANNELS[c][1] for c in OUTPUTS])
    return np.asarray(y_model, dtype=float) * f[None, :]


def free_run(vehicle, log: IOData, start: int = START) -> np.ndarray:
    """The MMG free run of a calibration log (model scale, (N, 3) u, v, r): the measured
    outputs up to sample ``start``, then the simulator from sample ``start``'s measured u, v,
    r and rudder angle (the command there, clipped to the rudder's range), driven by the
    log's commands, each held over its sample, at dt / S with S = round(dt / 0.02) (the
    calibration's substeps). Rows after a divergence are NaN."""
    ship = load_mmg(vehicle) if isinstance(vehicle, str) else vehicle
    S = max(1, int(round(log.dt / 0.02)))
    cmds = np.ascontiguousarray(np.repeat(log.u[start:], S, axis=0))
    n = cmds.shape[0]
    states, rudder = np.empty((n, 6)), np.empty(n)
    u0, v0, r0 = log.y[start]
    d0 = float(np.clip(log.u[start, 0], -ship.delta_max, ship.delta_max))
    x7 = np.array([0.0, 0.0, 0.0, u0, v0, r0, d0])
    with np.errstate(all="ignore"):
        mmg_simulate(ship.params, log.dt / S, x7, cmds, states, rudder)
    y = np.array(log.y, dtype=float)
    y[start:] = states[::S][:, 3:6]
    bad = ~np.all(np.isfinite(y), axis=1)
    if bad.any():
        y[int(np.argmax(bad)):] = np.nan
    return y


def scored(full_run: IOData, y_model: np.ndarray) -> dict:
    """Fit % of u, v, r after the window, as ``bench/realdata.py`` scores (its ``_fits``
    on its full-scale run); None for a run that diverged."""
    y = to_full_scale(y_model)
    if not np.all(np.isfinite(y)):
        return {c: None for c in OUTPUTS}
    return _fits(full_run, y, WINDOW)


# ---------------------------------------------------------------------------- calibration
def _calibrate(logs, names, free=None, **kw):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = calibrate(logs, VEHICLE, free, jacobian="fd", log_names=list(names), **kw)
    return cal, time.perf_counter() - t0


def _training_fits(cal) -> dict:
    """The calibration's own fits on its logs (free runs from its estimated initial states),
    calibrated and prior."""
    from auvsid.metrics import fit_percent

    out = {}
    for name, run in cal.runs.items():
        fp = fit_percent(run["y"], run["y_prior"]) if np.all(np.isfinite(run["y_prior"])) \
            else [math.nan] * len(run["channels"])
        out[name] = {"calibrated": {c: _num(cal.fit[name][c], 2) for c in run["channels"]},
                     "prior": {c: _num(v, 2) for c, v in zip(run["channels"], fp, strict=True)}}
    return out


def at_sign_bound(estimates: dict, prior_values: dict) -> list[str]:
    """The coefficients the calibration left at their sign bound: within 1.1 % of the
    prior's magnitude from zero (the engine keeps each coefficient on its prior's side of 0
    with 1 % of its magnitude to spare)."""
    return [n for n, v in estimates.items() if abs(v) <= 0.011 * abs(prior_values[n])]


def summary(cal, seconds: float) -> dict:
    """The calibration's free set, identifiability, time, largest change and optimiser."""
    rel = {n: (cal.estimates[n] - cal.prior_values[n]) / abs(cal.prior_values[n])
           for n in cal.names}
    big = max(rel, key=lambda n: abs(rel[n]))
    sel = cal.provenance.get("selection") or {}
    opt = cal.provenance["optimiser"]
    return {
        "free": list(cal.names), "n_free": len(cal.names),
        "n_candidates": len(sel["candidates"]) if sel.get("candidates") else None,
        "n_identifiable": int(sum(bool(v) for v in cal.identifiable.values())),
        "not_identifiable": [n for n in cal.names if not cal.identifiable[n]],
        # directions of the scaled Jacobian at the optimum the data determine (singular
        # value >= 10): a coefficient is identifiable only when its part in the others is
        # <= 1e-3, so a few undetermined directions that mix many coefficients leave few
        "n_determined_directions": len(cal.names) - len(cal.combinations),
        "undetermined_combinations": [c["text"] for c in cal.combinations],
        "calibration_s": round(seconds, 1),
        "engine_seconds": round(float(cal.provenance["seconds"]), 1),
        "largest_relative_change": {"coefficient": big, "relative_change": _num(rel[big], 4)},
        "at_sign_bound": at_sign_bound(cal.estimates, cal.prior_values),
        "relative_change": {n: _num(v, 4) for n, v in rel.items()},
        "estimates": {n: _num(cal.estimates[n], 6) for n in cal.names},
        "prior_values": {n: _num(cal.prior_values[n], 6) for n in cal.names},
        "optimiser": {"status": opt["status"], "message": opt["message"], "nfev": opt["nfev"]},
        "first_stage_hit_max_nfev": bool(cal.provenance["options"]["stages"][0]["nfev"]
                                         >= cal.provenance["options"]["max_nfev"]),
        "stages": [{k: (_num(v, 6) if isinstance(v, float) else v) for k, v in s.items()}
                   for s in cal.provenance["options"]["stages"]],
        "training_fit_percent": _training_fits(cal),
    }


def leave_one_out(runs: dict, held=ZIGZAGS, free=None, **options) -> dict:
    """Per held-out zig-zag: the calibration on the three others and both free runs' fits."""
    logs = {n: calibration_log(runs[n][1]) for n in ZIGZAGS}
    prior = load_mmg(VEHICLE)
    folds = {}
    for name in held:
        train = [n for n in ZIGZAGS if n != name]
        cal, s = _calibrate([logs[n] for n in train], train, free, **options)
        folds[name] = {
            "train": train, **summary(cal, s),
            "prior_fit_percent": scored(runs[name][0], free_run(prior, logs[name])),
            "calibrated_fit_percent": scored(runs[name][0], free_run(cal.vehicle, logs[name])),
        }
        f = folds[name]
        print(f"  {name}: r prior {f['prior_fit_percent']['r']} -> calibrated "
              f"{f['calibrated_fit_percent']['r']} ({f['n_free']} free, "
              f"{f['n_identifiable']} identifiable, {f['calibration_s']} s)", flush=True)
    return folds


def _range(folds: dict, key: str) -> dict:
    return {c: {"min": min((f[key][c] for f in folds.values() if f[key][c] is not None),
                           default=None),
                "max": max((f[key][c] for f in folds.values() if f[key][c] is not None),
                           default=None),
                "diverged": [n for n, f in folds.items() if f[key][c] is None]}
            for c in OUTPUTS}


def _figures(run, y) -> dict:
    try:
        d = manoeuvre_figures(run, predicted=y)
    except Exception as exc:  # noqa: BLE001 - a prediction that never turns 180 degrees
        return {"error": str(exc).splitlines()[0]}
    return {k: _num(d[k], 6) for k in TC_FIGS if k in d}


def _rel(fig: dict, rec: dict) -> dict:
    return {k: (_num(100 * (abs(fig[k]) - abs(rec[k])) / abs(rec[k]), 2)
                if fig.get(k) is not None else None) for k in TC_FIGS}


def turning_circles(runs: dict, free=None, **options) -> dict:
    """Calibrated on the four zig-zags; the circles replayed with the prior and the
    calibrated file, their figures against the recorded ones."""
    logs = {n: calibration_log(runs[n][1]) for n in (*ZIGZAGS, *CIRCLES)}
    cal, s = _calibrate([logs[n] for n in ZIGZAGS], ZIGZAGS, free, **options)
    prior = load_mmg(VEHICLE)
    out = {"calibration": summary(cal, s), "runs": {}}
    for name in CIRCLES:
        full = runs[name][0]
        rec = {k: _num(v, 6) for k, v in manoeuvre_figures(full).items() if k in TC_FIGS}
        row = {"recorded": rec,
               "integrated_recorded_uvr": _figures(full, full.y)}
        fits = {}
        for label, veh in (("prior", prior), ("calibrated", cal.vehicle)):
            y = free_run(veh, logs[name])
            fits[label] = scored(full, y)
            row[label] = (_figures(full, to_full_scale(y)) if np.all(np.isfinite(y)) else
                          {"error": "the free run diverged"})
        row["fit_percent"] = fits
        row["relative_error_percent"] = {lab: _rel(row[lab], rec) for lab in
                                         ("integrated_recorded_uvr", "prior", "calibrated")}
        out["runs"][name] = row
        e = row["relative_error_percent"]
        print(f"  {name}: tactical diameter prior {e['prior']['tactical_diameter']} % "
              f"calibrated {e['calibrated']['tactical_diameter']} %; rate prior "
              f"{e['prior']['steady_turning_rate']} % calibrated "
              f"{e['calibrated']['steady_turning_rate']} %", flush=True)
    return out


def twin(root, quick: bool = False) -> dict:
    runs = load_runs(root)
    z0 = runs[ZIGZAGS[0]]
    res = {"vehicle": VEHICLE, "scale": KVLCC2_SCALE, "decimate": DECIMATE,
           "dt_model_s": _num(z0[1].dt, 6), "dt_full_s": _num(z0[0].dt, 6),
           "window": WINDOW, "start_sample": START,
           "commands": "cmd_delta = -delta (ITTC to MMG sign), cmd_n = rpm / 60",
           "outputs": list(OUTPUTS)}
    t0 = time.perf_counter()
    print("leave one zig-zag out, defaults (free=None)", flush=True)
    folds = leave_one_out(runs, ZIGZAGS[:1] if quick else ZIGZAGS)
    res["leave_one_out"] = folds
    res["leave_one_out_summary"] = {"prior_fit_percent": _range(folds, "prior_fit_percent"),
                                    "calibrated_fit_percent": _range(folds,
                                                                     "calibrated_fit_percent")}
    res["wall_s"] = {"leave_one_out": round(time.perf_counter() - t0, 1)}
    if quick:
        return res
    t0 = time.perf_counter()
    print("turning circles, calibrated on the four zig-zags", flush=True)
    res["turning_circles"] = turning_circles(runs)
    res["wall_s"]["turning_circles"] = round(time.perf_counter() - t0, 1)
    t0 = time.perf_counter()
    print(f"variant: {VARIANT['name']}", flush=True)
    vf = leave_one_out(runs, ZIGZAGS, **VARIANT["options"])
    res["variant"] = {**VARIANT, "leave_one_out": vf,
                      "leave_one_out_summary": {
                          "calibrated_fit_percent": _range(vf, "calibrated_fit_percent")},
                      "turning_circles": turning_circles(runs, **VARIANT["options"])}
    res["wall_s"]["variant"] = round(time.perf_counter() - t0, 1)
    return res


# ---------------------------------------------------------------------------- tables
def _minus(s: str) -> str:
    return s.replace("-", "\u2212")  # the docs write negative numbers with U+2212


def _f(x, digits=1) -> str:
    return "diverges" if x is None else _minus(f"{x:.{digits}f}")


def _uvr(fit: dict) -> str:
    return " / ".join(_f(fit[c]) for c in OUTPUTS)


def _pct(x) -> str:
    return "—" if x is None else _minus(f"{x:+.1f} %")


def _load_realdata(realdata):
    if realdata is None:
        realdata = json.loads(REALDATA.read_text())
    return realdata


def loo_table(res: dict, realdata: dict | None = None) -> str:
    """Leave one zig-zag out: held-out fit % of the prior, the calibrated file (defaults and
    the variant) and, from ``bench/results/realdata.json``, the black-box defaults and the
    five-term least-squares model of the section "KVLCC2 (MARIN free-running model tests)"."""
    rd = _load_realdata(realdata)["kvlcc2"]["leave_one_out"]
    var = res.get("variant", {}).get("leave_one_out", {})
    rows = ["| held-out zig-zag | MMG prior | MMG calibrated (defaults) | MMG calibrated "
            "(variant) | black-box defaults | five-term LS |",
            "| --- | --- | --- | --- | --- | --- |"]
    for name, f in res["leave_one_out"].items():
        v = var.get(name)
        r = rd.get(name, {})
        rows.append(
            f"| {name} | {_uvr(f['prior_fit_percent'])} | {_uvr(f['calibrated_fit_percent'])} "
            f"| {_uvr(v['calibrated_fit_percent']) if v else '—'} "
            f"| {_uvr(r['defaults_fit_percent']) if r else '—'} "
            f"| {_uvr(r['ls5_fit_percent']) if r else '—'} |")
    return "\n".join(rows)


def calibration_table(res: dict) -> str:
    """What each calibration (the folds' and the four zig-zags') freed, determined and
    changed, and its wall time."""
    rows = ["| calibrated on | free coefficients | determined directions | identifiable "
            "coefficients | at their sign bound | largest change from the prior | wall time "
            "(s) |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    items = [(f"the three zig-zags but {n}", f) for n, f in res["leave_one_out"].items()]
    if "turning_circles" in res:
        items.append(("the four zig-zags", res["turning_circles"]["calibration"]))
    for label, f in items:
        big = f["largest_relative_change"]
        rows.append(f"| {label} | {f['n_free']} | {f['n_determined_directions']} | "
                    f"{f['n_identifiable']} | {len(f['at_sign_bound'])} | "
                    f"`{big['coefficient']}` "
                    f"{_pct(100 * big['relative_change'])} | {f['calibration_s']:.0f} |")
    return "\n".join(rows)


_TC_LABEL = {"advance": "advance (m)", "transfer": "transfer (m)",
             "tactical_diameter": "tactical diameter (m)",
             "steady_turning_rate": "steady turning rate (deg/s)"}


def _fig(k, v) -> str:
    if v is None:
        return "—"
    return _minus(f"{math.degrees(v):.3f}") if k == "steady_turning_rate" else f"{v:.0f}"


def tc_table(res: dict) -> str:
    """Turning circles: recorded figures, the integration floor, the prior's and the
    calibrated file's (defaults and variant), relative errors of the magnitudes."""
    tc = res["turning_circles"]["runs"]
    vtc = res.get("variant", {}).get("turning_circles", {}).get("runs", {})
    rows = ["| run | figure | recorded | recorded u, v, r integrated | MMG prior | calibrated "
            "(defaults) | calibrated (variant) |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, r in tc.items():
        e = r["relative_error_percent"]
        for k in TC_FIGS:
            cells = []
            for lab, row, err in (("integrated_recorded_uvr", r, e),
                                  ("prior", r, e), ("calibrated", r, e),
                                  ("calibrated", vtc.get(name),
                                   (vtc.get(name) or {}).get("relative_error_percent"))):
                if row is None:
                    cells.append("—")
                elif "error" in row[lab]:
                    cells.append("diverges")
                else:
                    cells.append(f"{_fig(k, row[lab].get(k))} ({_pct(err[lab][k])})")
            rows.append(f"| {name} | {_TC_LABEL[k]} | {_fig(k, r['recorded'][k])} | "
                        + " | ".join(cells) + " |")
    return "\n".join(rows)


def doc_tables(res: dict, realdata: dict | None = None) -> list[str]:
    """The Markdown tables of ``docs/benchmarks.md`` ("KVLCC2 calibrated twin")."""
    out = [loo_table(res, realdata), calibration_table(res)]
    if "turning_circles" in res:
        out.append(tc_table(res))
    return out


#: the page's table markers, in the order of :func:`doc_tables`
MARKS = ("loo", "calibration", "circles")
PAGE = HERE.parent / "docs" / "benchmarks.md"


def update_doc(res: dict, path=PAGE, realdata: dict | None = None) -> None:
    """Rewrite the tables between ``<!-- kvlcc2_twin:NAME -->`` and
    ``<!-- /kvlcc2_twin:NAME -->`` of the page (NAME of :data:`MARKS`) from a result."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    for name, table in zip(MARKS, doc_tables(res, realdata), strict=True):
        a, b = f"<!-- kvlcc2_twin:{name} -->", f"<!-- /kvlcc2_twin:{name} -->"
        i, j = text.index(a) + len(a), text.index(b)
        text = text[:i] + "\n" + table + "\n" + text[j:]
    path.write_text(text, encoding="utf-8")


def _span(values, digits=1) -> str:
    vals = [v for v in values if v is not None]
    lo, hi = min(vals), max(vals)
    if f"{lo:.{digits}f}" == f"{hi:.{digits}f}":
        return _f(lo, digits)
    return f"{_f(lo, digits)}{' to ' if lo < 0 else '–'}{_f(hi, digits)}"


def _slash(values, digits=1) -> str:
    return " / ".join(_f(v, digits) for v in values)


def doc_phrases(res: dict, realdata: dict | None = None) -> list[str]:
    """The numbers of the section's prose, rendered from the JSON (and ``realdata.json``
    for the black-box defaults); the page must contain each phrase verbatim."""
    rd = _load_realdata(realdata)["kvlcc2"]["leave_one_out"]
    loo, var = res["leave_one_out"], res["variant"]["leave_one_out"]

    def col(block, key, c, names=ZIGZAGS):
        return [block[n][key][c] for n in names]

    bb = {n: rd[n]["defaults_fit_percent"] for n in ZIGZAGS}
    cal = [loo[n] for n in ZIGZAGS] + [res["turning_circles"]["calibration"]]
    tc = res["turning_circles"]["runs"]
    e = {n: tc[n]["relative_error_percent"] for n in CIRCLES}
    return [
        f"r {_span(col(loo, 'calibrated_fit_percent', 'r'))} % and v "
        f"{_span(col(loo, 'calibrated_fit_percent', 'v'))} % (the prior: r "
        f"{_span(col(loo, 'prior_fit_percent', 'r'))} %, v "
        f"{_span(col(loo, 'prior_fit_percent', 'v'))} %)",
        f"held-out r {_slash(col(loo, 'calibrated_fit_percent', 'r'))} % against the black-box "
        f"defaults' {_slash([bb[n]['r'] for n in ZIGZAGS])} %",
        f"v {_slash(col(loo, 'calibrated_fit_percent', 'v'))} % against "
        f"{_slash([bb[n]['v'] for n in ZIGZAGS])} %",
        f"u {_span(col(loo, 'calibrated_fit_percent', 'u'))} % (black-box defaults: "
        f"{_span([bb[n]['u'] for n in ZIGZAGS])} %; the prior: "
        f"{_span(col(loo, 'prior_fit_percent', 'u'))} %)",
        f"tactical diameter {_pct(e['tc_35']['prior']['tactical_diameter'])} and "
        f"{_pct(e['tc_-35']['prior']['tactical_diameter'])}, steady turning rate "
        f"{_pct(e['tc_35']['prior']['steady_turning_rate'])} and "
        f"{_pct(e['tc_-35']['prior']['steady_turning_rate'])}",
        f"tactical diameter {_pct(e['tc_35']['calibrated']['tactical_diameter'])} and "
        f"{_pct(e['tc_-35']['calibrated']['tactical_diameter'])}, steady turning rate "
        f"{_pct(e['tc_35']['calibrated']['steady_turning_rate'])} and "
        f"{_pct(e['tc_-35']['calibrated']['steady_turning_rate'])}",
        f"{_span([f['n_determined_directions'] for f in cal], 0)} of the "
        f"{_span([f['n_free'] for f in cal], 0)} directions",
        f"{_span([f['n_identifiable'] for f in cal], 0)} coefficients identifiable",
        f"{_span([len(f['at_sign_bound']) for f in cal], 0)} coefficients at their sign bound",
        "on the four zig-zags: " + ", ".join(f"`{n}`" for n in cal[-1]["at_sign_bound"]),
        f"held-out r is {_slash(col(var, 'calibrated_fit_percent', 'r'))} % (defaults: "
        f"{_slash(col(loo, 'calibrated_fit_percent', 'r'))} %)",
        f"{_span([f['calibration_s'] for f in cal], 0)} s per calibration",
        f"evaluation limit (`max_nfev=100`) on {sum(f['first_stage_hit_max_nfev'] for f in cal)}"
        f" of the {len(cal)}",
    ]


def _print(res: dict) -> None:
    for t in doc_tables(res):
        print(t)
        print()
    for name, f in res["leave_one_out"].items():
        print(f"{name}: free {', '.join(f['free'])}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=os.environ.get(datasets.ENV_VAR, "/work/shared/datasets"))
    ap.add_argument("--quick", action="store_true",
                    help="one fold, no circles, no variant (not recorded unless --out)")
    ap.add_argument("--update-doc", action="store_true",
                    help="rewrite the tables of docs/benchmarks.md (KVLCC2 calibrated twin)")
    ap.add_argument("--out", default=None,
                    help=f"result file (default {OUT.relative_to(HERE.parent)}, not written "
                         "by --quick)")
    ap.add_argument("--doc-only", action="store_true",
                    help="no calibration: rewrite the page's tables from the recorded JSON "
                         "(and realdata.json) and list the prose phrases the page lacks")
    args = ap.parse_args(argv)
    if args.doc_only:
        res = json.loads((Path(args.out) if args.out else OUT).read_text())
        update_doc(res)
        page = " ".join(PAGE.read_text(encoding="utf-8").split())
        missing = [p for p in doc_phrases(res) if p not in page]
        print(f"updated {PAGE.relative_to(HERE.parent)}; prose phrases missing: "
              + ("none" if not missing else "\n  " + "\n  ".join(missing)))
        return
    out = Path(args.out) if args.out else (None if args.quick else OUT)
    load0 = [round(x, 2) for x in os.getloadavg()]
    t0 = time.perf_counter()
    res = twin(args.root, args.quick)
    res["wall_s"]["total"] = round(time.perf_counter() - t0, 1)
    res["config"] = {"quick": args.quick, **git_state(HERE.parent),
                     "python": platform.python_version(), "numpy": np.__version__,
                     "auvsid": getattr(auvsid, "__version__", None),
                     "machine": platform.machine(), "cpu_count": os.cpu_count(),
                     "loadavg_start": load0}
    _print(res)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=1, allow_nan=False) + "\n")
        print(f"wrote {out}")
    if args.update_doc:
        update_doc(res)
        print(f"updated {PAGE.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
