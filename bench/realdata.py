"""auvsid on measured data: the nonlinear benchmarks and the MARIN KVLCC2 ship model tests.

Every model is made by ``auvsid.identify`` with its defaults (the automatic search) unless the
row says "named" (one fully given structure). Data are read where they lie
(``auvsid.datasets``, root ``$AUVSID_DATASETS`` or ``--root``, default
``/work/shared/datasets``); nothing is copied. Protocols (``docs/benchmarks.md``, "Measured
data sets"):

- **Silverbox** (Wigren & Schoukens 2013), the standard split of the ``nonlinear-benchmarks``
  package: trained on its training part (the first 75 % of the estimation multisines), free
  runs of ``test_multisine``, ``test_arrow_full`` and ``test_arrow_no_extrapolation`` started
  by ``model.simulate(u, y_init=y[:50])`` from the 50-sample initialisation window and scored
  after it: RMS error in mV. The same defaults trained on the first 50 %, 75 % and 100 % of the
  estimation multisines (samples 40650:127400 of SNLS80mV = the training part followed by
  ``test_multisine``) and their full-arrow and no-extrapolation RMS, with the max/min ratio.
  The named configuration: ``method="narx", na=3, nb=4, nk=0, degree=3, nonlinear_lags=3``.
- **Wiener–Hammerstein 2009** (Schoukens, Suykens & Ljung 2009): trained on the training part
  (100 000 samples; with ``--quick`` its first 20 000), free run of the test part from its
  50-sample window: RMS (mV) and fit % after it. The named configuration is the PO-MOESP
  (order, harmonics) of :data:`WH_NAMED_GRID` with the lowest free-run RMS on the training
  part's last 20 % when fitted on its first 80 %, then refitted on all of it.
- **EMPS** (Janot, Gautier & Brunot 2019): trained on ``DATA_EMPS`` (input ``vir`` → output
  ``qm``, closed-loop data of an integrating system); on the estimation record and the test
  record (``DATA_EMPS_PULSES``, 20-sample window): the open-loop free run (RMS, mm; relative
  error %), the one-step prediction RMS, and the free run **in the known loop**: the
  identified model inside the benchmark's controller ``vir = kv (kp (qg - qm) - (qm(k) -
  qm(k-1)) / dt)``, saturated at ±10 V (the law is checked against the recorded ``vir``: its
  relative residual is recorded), driven by the reference ``qg`` (and on the test record by
  the force pulses: the recorded ``vir`` there is the controller's output plus ``pulses_N``
  one to one, as a least-squares fit of the record shows, so they are added to the
  controller's output as recorded), started from the
  measured first samples; the benchmark's figure is the relative position error
  100 ‖qm - q̂m‖ / ‖qm‖ %.
- **KVLCC2 MARIN** (SIMMAN 2008 free-running tests; ``decimate=4``, dt = 0.54 s; rudder δ →
  u, v, r): leave-one-zig-zag-out, ``auvsid.identify`` on the other three zig-zags (a list
  of IOData), free run of the held-out one from its first 50 samples (``y_init``), fit % of
  u, v, r after them; beside it the 5-term least-squares manoeuvring model (regressors r, v,
  δ, |r| r, 1 → next r, next v and Δu, fitted on the same three runs, free run from the same
  measured 50 samples); per fold, the search's own inner leave-one-out score of each
  method's best candidate (``selection``) and, beside the defaults, the ship's own
  AUV-aware model ``identify(..., vehicle="kvlcc2-mmg")`` (commands δ and the propeller rate
  n = rpm / 60, the same folds and start); per fold also unrefined against refined
  (``refinement``): the defaults' NARX structure by least squares only
  (``focus="prediction"``) against its output-error refinement (the defaults: analytic
  forward-sensitivity Jacobian, outputs weighted by their start errors, ``balance``; its
  fit time beside the same fit with a finite-difference Jacobian), and the fold's best subspace
  candidate (inner score) against ``auvsid.refine`` of it (simulation focus, training runs
  scored after their first 50 samples), held-out fits and training criterion start / end;
  ``refinement_summary`` names the folds where the held-out r rises, falls or stays. A
  model identified on the four zig-zags (each of the three) predicts the two ±35° turning
  circles (beyond the zig-zags' rudder range): tactical diameter and steady turning rate from
  the predicted u, v, r integrated to a track, against the recorded run's and
  against the recorded u, v, r integrated the same way (the integration floor); relative
  errors are of the magnitudes (a steady turning rate's sign is the side of the turn).
  The same three models (``in_sample``) are also scored on the four zig-zags they were
  fitted on, with the same window and protocol: the ceiling of each model class on these runs.

Run: ``.venv/bin/python bench/realdata.py [--quick] [--only PART ...]``; prints a table and
writes ``bench/results/realdata.json`` (``--only`` replaces those parts in an existing file).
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
from auvsid.identify.auto import selection_summary  # noqa: E402
from auvsid.metrics import fit_percent, rms_error  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _provenance import git_state  # noqa: E402, I001 (bench/_provenance.py)
OUT = HERE / "results" / "realdata.json"
PARTS = ("silverbox", "wiener_hammerstein", "emps", "kvlcc2")
WINDOW = 50

#: the Silverbox configuration named beside the defaults
SILVERBOX_NAMED = dict(method="narx", na=3, nb=4, nk=0, degree=3, nonlinear_lags=3)

#: Wiener-Hammerstein: (order, harmonics) of PO-MOESP tried for the named configuration
WH_NAMED_GRID = tuple((n, h) for n in (6, 8, 10) for h in (2, 3, 4))

#: published figures, with the source each is quoted from (the data sets' README files)
PUBLISHED = {
    "silverbox": [
        {"model": "polynomial NARX", "cite": "SysIdentPy example",
         "rms_mv": {"test_multisine": 7.7, "test_arrow_full": 4.1,
                    "test_arrow_no_extrapolation": 2.2},
         "source": "SysIdentPy documentation, its silver-box example (standard split)"},
        {"model": "state-space encoder (nx = 8)", "cite": "Beintema et al. 2023",
         "rms_mv": {"test_arrow_full": 5.79, "test_arrow_no_extrapolation": 2.04},
         "source": "G. Beintema, M. Schoukens and R. Toth, Deep subspace encoders for "
                   "nonlinear system identification, Automatica 156, 2023 (as quoted in the "
                   "SysIdentPy silver-box example)"},
        {"model": "polynomial nonlinear state space", "cite": "Paduart et al. 2010",
         "rms_mv": {"approx": 0.3},
         "source": "J. Paduart et al., Identification of nonlinear systems using polynomial "
                   "nonlinear state space models, Automatica 46(4), 2010, as usually quoted",
         "verified": False},
    ],
    "wiener_hammerstein": {
        "note": "the data set's README gives no single figure: best published results below "
                "1 mV RMS, a linear model tens of mV (SYSID 2009 special session); none is "
                "tabulated here"},
    "emps": {
        "model": "inverse dynamic model by least squares (IDIM-LS): tau = M qdd + Fv qd + "
                 "Fc sign(qd) + offset, M = 95.11 kg, Fv = 203.5 N s/m, Fc = 20.39 N, "
                 "offset -3.16 N",
        "relative_force_error_percent": {"estimation": 4.08, "validation": 5.98},
        "relative_position_error_in_loop_percent": {"estimation": 0.0138, "validation": 0.0080},
        "source": "A. Janot, M. Gautier and M. Brunot, Data set and reference models of EMPS, "
                  "Workshop on Nonlinear System Identification Benchmarks, Eindhoven, 2019"},
}


# ---------------------------------------------------------------------------- helpers
def _num(x, digits=4):
    """A JSON number (rounded), or None for NaN/inf."""
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _describe(model) -> dict:
    s = selection_summary(model)
    sel = model.provenance.get("selection", {}) or {}
    keep = {k: v for k, v in s.items() if v is not None}
    if s.get("method") == "narx":
        par = model.provenance.get("params", {}) or {}
        keep.update({k: par[k] for k in ("na", "nb", "nk", "degree", "nonlinear_lags", "cross",
                                         "abs_terms") if k in par})
        ref = model.provenance.get("refinement")
        if isinstance(ref, dict):
            keep["refinement"] = {k: v for k, v in ref.items()
                                  if isinstance(v, (str, int, float, bool))}
    if "validation_score" in sel:
        keep["validation_score"] = sel["validation_score"]
    return keep


def _label(desc: dict) -> str:
    if desc.get("method") == "narx":
        return (f"NARX na={desc.get('na')} nb={desc.get('nb')} nk={desc.get('nk')} "
                f"degree {desc.get('degree')}")
    if "strategy" in desc:
        return f"{desc['model']} ({desc.get('label')})"
    h, fh = desc.get("harmonics"), desc.get("feedback_harmonics")
    return (f"{desc.get('method')} n={desc.get('order')}" + (f", harmonics {h}" if h else "")
            + (f", feedback {fh}" if fh else ""))


def _identify(*args, **kw):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = auvsid.identify(*args, **kw)
    return model, time.perf_counter() - t0


def _free_run(model, data, window):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return model.simulate(data.u, y_init=data.y[:window])


def _rms_mv(data, y_sim, window):
    return _num(1e3 * rms_error(data.y, y_sim, skip=window)[0])


# ---------------------------------------------------------------------------- Silverbox
def silverbox(root, quick):
    sb = datasets.silverbox(root)
    tests = {"test_multisine": sb.test_multisine, "test_arrow_full": sb.test_arrow_full,
             "test_arrow_no_extrapolation": sb.test_arrow_no_extrapolation}
    est_u = np.vstack([sb.train.u, sb.test_multisine.u])       # samples 40650:127400
    est_y = np.vstack([sb.train.y, sb.test_multisine.y])
    assert sb.train.meta["samples"][0] == 40650 and sb.test_multisine.meta["samples"][1] == 127400
    out = {"split_source": sb.train.meta["split_source"], "window": WINDOW,
           "train_samples": sb.train.meta["samples"]}

    def scored(model, which):
        return {k: _rms_mv(tests[k], _free_run(model, tests[k], WINDOW), WINDOW) for k in which}

    rows = {}
    model, t = _identify(sb.train.u, sb.train.y, dt=sb.train.dt)
    d = _describe(model)
    rows["defaults"] = {"model": d, "label": _label(d), "fit_s": round(t, 1),
                        "rms_mv": scored(model, tests)}
    if not quick:
        model, t = _identify(sb.train.u, sb.train.y, dt=sb.train.dt, **SILVERBOX_NAMED)
        d = _describe(model)
        rows["named"] = {"model": d, "label": _label(d), "fit_s": round(t, 1),
                         "config": SILVERBOX_NAMED, "rms_mv": scored(model, tests)}
    out["standard_split"] = rows

    arrows = ("test_arrow_full", "test_arrow_no_extrapolation")
    amount = {"75": rows["defaults"]}  # the standard training part is the first 75 %
    fractions = (0.5, 1.0) if not quick else ()
    for f in fractions:
        n = int(est_u.shape[0] * f)
        model, t = _identify(est_u[:n], est_y[:n], dt=sb.train.dt)
        d = _describe(model)
        amount[f"{round(100 * f)}"] = {"model": d, "label": _label(d), "fit_s": round(t, 1),
                                       "samples": [40650, 40650 + n],
                                       "rms_mv": scored(model, arrows)}
    amount["75"] = {**{k: rows["defaults"][k] for k in ("model", "label", "fit_s")},
                    "samples": sb.train.meta["samples"],
                    "rms_mv": {k: rows["defaults"]["rms_mv"][k] for k in arrows}}
    ratio = {}
    for k in arrows:
        v = [a["rms_mv"][k] for a in amount.values()]
        ratio[k] = (None if any(x is None for x in v) or len(v) < 2
                    else round(max(v) / min(v), 3))
    out["training_amount"] = {"percent_of_estimation_multisines": dict(sorted(
        amount.items(), key=lambda kv: int(kv[0]))), "max_over_min": ratio}
    out["published"] = PUBLISHED["silverbox"]
    return out


# ---------------------------------------------------------------------------- Wiener-Hammerstein
def wiener_hammerstein(root, quick):
    wh = datasets.wiener_hammerstein(root)
    n = 20_000 if quick else wh.train.u.shape[0]
    u, y, dt = wh.train.u[:n], wh.train.y[:n], wh.train.dt
    w = wh.test.meta["state_initialization_window_length"]

    def scored(model, t):
        y_sim = _free_run(model, wh.test, w)
        d = _describe(model)
        return {"model": d, "label": _label(d), "fit_s": round(t, 1),
                "test_rms_mv": _rms_mv(wh.test, y_sim, w),
                "test_fit_percent": _num(fit_percent(wh.test.y, y_sim, skip=w)[0], 2)}

    out = {"split_source": wh.train.meta["split_source"], "window": w,
           "train_samples_used": n, "train_samples_available": int(wh.train.u.shape[0]),
           "defaults": scored(*_identify(u, y, dt=dt))}
    if not quick:
        # the named configuration: the best of WH_NAMED_GRID on the training part's last
        # 20 % (fitted on its first 80 %, free run from a 50-sample window), refitted on all
        n_fit = int(0.8 * n)
        table = []
        for order, h in WH_NAMED_GRID:
            cfg = dict(method="po-moesp", order=order, harmonics=h)
            m, _ = _identify(u[:n_fit], y[:n_fit], dt=dt, **cfg)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                yv = m.simulate(u[n_fit:], y_init=y[n_fit:n_fit + w])
            table.append({"config": cfg, "validation_rms_mv": _num(
                1e3 * rms_error(y[n_fit:], yv, skip=w)[0])})
        ok = [r for r in table if r["validation_rms_mv"] is not None]
        best = min(ok, key=lambda r: r["validation_rms_mv"])
        out["named"] = {**scored(*_identify(u, y, dt=dt, **best["config"])),
                        "config": best["config"], "chosen_on": "last 20 % of the training part",
                        "grid": table}
    out["published"] = PUBLISHED["wiener_hammerstein"]
    return out


# ---------------------------------------------------------------------------- EMPS
def emps_control(kp, kv, q_ref, q, q_prev, dt):
    """The EMPS position/velocity controller (P on position, P on the backward-difference
    velocity), saturated at ±10 V: vir = kv (kp (qg - qm) - (qm(k) - qm(k-1)) / dt)."""
    return float(np.clip(kv * (kp * (q_ref - q) - (q - q_prev) / dt), -10.0, 10.0))


def emps_in_loop(model, data, window):
    """Free run of ``model`` (vir -> qm) inside the known loop, from the measured start.

    The model's state after the measured window is taken from a free run over the window
    started by ``y_init``; from then on each step's input is the controller's output on the
    model's own position (one fixed-point pass of the algebraic loop when the model has
    feedthrough), plus ``pulses_N`` where the record has force pulses (they are in the
    recorded ``vir``).
    """
    loop = data.meta["loop"]
    kp, kv, dt = loop["kp"], loop["kv"], data.dt
    qg = data.extra["qg"]
    pulses = data.extra.get("pulses_N", np.zeros_like(qg))
    N = data.u.shape[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, x_head = model.simulate(data.u[:window], y_init=data.y[:window],
                                   return_states=True)
    x = x_head[-1]
    x, _ = model.step(x, data.u[window - 1])       # the state at sample `window`
    q = np.empty(N)
    q[:window] = data.y[:window, 0]
    u_prev = data.u[window - 1, 0]
    for k in range(window, N):
        _, y_guess = model.step(x, [u_prev])          # position at k (exact without feedthrough)
        vir = emps_control(kp, kv, qg[k], y_guess[0], q[k - 1], dt) + pulses[k]
        x_next, y = model.step(x, [vir])
        if not np.all(np.isfinite(y)):
            q[k:] = np.nan
            break
        q[k], x, u_prev = y[0], x_next, vir
    return q


def emps(root, quick):
    e = datasets.emps(root)
    model, t = _identify(e.train.u, e.train.y, dt=e.train.dt)
    d = _describe(model)
    out = {"split_source": e.train.meta["split_source"], "defaults": {
        "model": d, "label": _label(d), "fit_s": round(t, 1)}}
    law = {}
    for part, data in (("estimation", e.train), ("validation", e.test)):
        q, qg, vir = data.y[:, 0], data.extra["qg"], data.u[:, 0]
        lp = data.meta["loop"]
        v = np.clip(lp["kv"] * (lp["kp"] * (qg - q) - np.r_[0.0, np.diff(q)] / data.dt), -10, 10)
        v = v + data.extra.get("pulses_N", 0.0)
        law[part] = _num(100 * np.linalg.norm(vir[1:] - v[1:]) / np.linalg.norm(vir), 2)
    out["controller_law_relative_residual_percent"] = law
    w_test = e.test.meta["state_initialization_window_length"]
    res = {}
    for part, data, w in (("estimation", e.train, w_test), ("validation", e.test, w_test)):
        y = data.y
        y_sim = _free_run(model, data, w)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            y1 = model.predict(data.u, y, steps=1)
        ok = np.all(np.isfinite(y1), axis=1)
        ok[:w] = False
        r = {"free_run_open_loop_rms_mm": _num(1e3 * rms_error(y, y_sim, skip=w)[0]),
             "free_run_open_loop_relative_error_percent": _num(
                 100 * np.linalg.norm(y[w:] - y_sim[w:]) / np.linalg.norm(y[w:]), 3),
             "one_step_rms_mm": _num(1e3 * rms_error(y[ok], y1[ok])[0], 6)}
        t0 = time.perf_counter()
        q = emps_in_loop(model, data, w)
        r["in_loop_relative_position_error_percent"] = _num(
            100 * np.linalg.norm(y[w:, 0] - q[w:]) / np.linalg.norm(y[w:, 0]), 4)
        r["in_loop_rms_mm"] = _num(1e3 * rms_error(y, q[:, None], skip=w)[0])
        r["in_loop_s"] = round(time.perf_counter() - t0, 1)
        r["window"] = w
        res[part] = r
    out["defaults"]["metrics"] = res
    out["published"] = PUBLISHED["emps"]
    return out


# ---------------------------------------------------------------------------- KVLCC2
def _ls_features(y, delta):
    """Regressors of the 5-term manoeuvring model: r, v, δ, |r| r, 1 (shape (N, 5))."""
    v, r = y[:, 1], y[:, 2]
    return np.column_stack([r, v, delta, np.abs(r) * r, np.ones_like(r)])


def ls_manoeuvring_fit(runs):
    """Least squares of next r, next v and Δu on (r, v, δ, |r| r, 1), rows inside each run.

    Returns Θ of shape (5, 3): columns Δu, next v, next r.
    """
    X = np.vstack([_ls_features(d.y[:-1], d.u[:-1, 0]) for d in runs])
    Y = np.vstack([np.column_stack([d.y[1:, 0] - d.y[:-1, 0], d.y[1:, 1], d.y[1:, 2]])
                   for d in runs])
    theta, *_ = np.linalg.lstsq(X, Y, rcond=None)
    return theta


def ls_manoeuvring_run(theta, data, window):
    """Free run of the 5-term model: measured for the first ``window`` samples, then free."""
    y = np.array(data.y, dtype=float)
    for k in range(window - 1, y.shape[0] - 1):
        f = _ls_features(y[k:k + 1], data.u[k:k + 1, 0]) @ theta
        y[k + 1] = (y[k, 0] + f[0, 0], f[0, 1], f[0, 2])
    return y


def _fits(data, y_sim, window):
    f = fit_percent(data.y, y_sim, skip=window)
    return {c: _num(v, 2) for c, v in zip(data.y_names, f, strict=True)}


def _selection_scores(model) -> dict:
    """The search's own validation of each candidate family: the best held-out (inner
    leave-one-experiment-out) score per method, and the reason of the choice."""
    sel = model.provenance.get("selection", {}) or {}
    best: dict = {}
    for c in sel.get("candidates", []):
        s = c.get("score")
        key = c.get("method")
        if key not in best or (s is not None and (best[key] is None or s > best[key])):
            best[key] = s
    return {"best_inner_score_by_method": best, "reason": sel.get("reason")}


def _with_rps(runs):
    """The runs with the commands [δ (rad), n (rps)] that the ship's layout takes."""
    out = []
    for z in runs:
        u = np.column_stack([z.u[:, 0], z.u[:, 1] / 60.0])
        units = {k: v for k, v in z.units.items() if k != "rpm"}
        out.append(type(z)(t=z.t, u=u, y=z.y, dt=z.dt, u_names=["delta", "n"],
                           y_names=z.y_names, units={**units, "n": "1/s"}, meta=dict(z.meta)))
    return out


SUBSPACE = ("po-moesp", "eiv", "pbsid")


def _best_subspace(model):
    """The fold's best subspace candidate by the search's own inner validation score."""
    cands = [c for c in (model.provenance.get("selection", {}) or {}).get("candidates", [])
             if c.get("method") in SUBSPACE and c.get("score") is not None]
    return max(cands, key=lambda c: c["score"]) if cands else None


def narx_structures_refined(train, held):
    """Every mirror-symmetric NARX structure the search tries, on one fold: held-out fits of
    its least-squares model, its refinement with the outputs weighted by their start errors
    (``balance=True``, the defaults) and with them weighted equally (``balance=False``)."""
    from auvsid.identify.auto import NARX_DEFAULTS, mirror_parities, narx_candidates
    from auvsid.identify.narx import NARX

    parities = mirror_parities(train[0].u_names, train[0].y_names)
    rows = []
    for c in narx_candidates(len(train[0].y_names), len(train[0].u_names), parities):
        if "output_parity" not in c:
            continue
        p = {**NARX_DEFAULTS, **c}
        row = {"structure": {k: p.get(k) for k in ("degree", "input_degree", "cross")}}
        for key, opts in (("least_squares", {"focus": "prediction"}),
                          ("balanced", {"balance": True}), ("equal_weights", {"balance": False})):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m = NARX(**{**p, **opts}).fit(train).model_
            row[key] = _fits(held, _free_run(m, held, WINDOW), WINDOW)
        for key in ("balanced", "equal_weights"):
            a, b = row["least_squares"]["r"], row[key]["r"]
            row[f"{key}_r_gain"] = None if a is None or b is None else _num(b - a, 2)
        rows.append(row)
    return rows


def kvlcc2_refinement(model, train, held):
    """Unrefined against refined on one fold, the held-out run free from its first WINDOW
    samples: (a) the chosen NARX structure by least squares only (``focus="prediction"``)
    against its output-error refinement (the defaults); (b) the fold's best subspace
    candidate (its inner score) against ``auvsid.refine`` of it (simulation focus, the
    training runs scored after their first WINDOW samples)."""
    from auvsid.identify.narx import NARX

    out = {}
    params = dict(model.provenance.get("params", {}))
    if type(model).__name__ == "NARXModel":
        t0 = time.perf_counter()
        ls = NARX(**{**params, "focus": "prediction"}).fit(train).model_
        t_ls = time.perf_counter() - t0
        ref = model.provenance["refinement"]
        out["narx"] = {
            "structure": {k: params.get(k) for k in ("na", "nb", "nk", "degree", "input_degree",
                                                     "cross", "abs_terms", "max_nfev",
                                                     "balance")},
            "unrefined": "least squares (focus='prediction')",
            "refined": "output error (the defaults' model)",
            "unrefined_fit_percent": _fits(held, _free_run(ls, held, WINDOW), WINDOW),
            "refined_fit_percent": _fits(held, _free_run(model, held, WINDOW), WINDOW),
            "criterion_start": _num(ref.get("criterion_start"), 6),
            "criterion_end": _num(ref.get("criterion"), 6),
            "nfev": ref.get("nfev"), "njev": ref.get("njev"),
            "sensitivity_runs": ref.get("sensitivity_runs"),
            "jacobian": ref.get("jacobian"), "balanced": ref.get("balanced"),
            "stop": ref.get("message"), "kept": ref.get("kept"),
            "least_squares_s": round(t_ls, 3)}
        for jac in ("analytic", "fd"):  # the same refinement, the Jacobian two ways
            t0 = time.perf_counter()
            fd = NARX(**{**params, "jacobian": jac}).fit(train)
            out["narx"][f"refined_fit_s_{jac}"] = round(time.perf_counter() - t0, 3)
        out["narx"]["fd_criterion_end"] = _num(fd.model_.provenance["refinement"]["criterion"], 6)
    best = _best_subspace(model)
    if best is not None:
        kw = {"method": best["method"], "order": best["order"]}
        if best.get("harmonics"):
            kw["harmonics"] = best["harmonics"]
        m0, t_fit = _identify(train, **kw)
        A = getattr(m0, "A", None)
        rec = {"candidate": {**kw, "inner_score": best["score"]}, "fit_s": round(t_fit, 3),
               "start_spectral_radius": (None if A is None else
                                         _num(float(np.max(np.abs(np.linalg.eigvals(A)))), 6)),
               "unrefined_fit_percent": _fits(held, _free_run(m0, held, WINDOW), WINDOW)}
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m1 = auvsid.refine(m0, [z.u for z in train], [z.y for z in train],
                                   y_init=WINDOW)
        except Exception as exc:  # noqa: BLE001 - a start whose free run diverges
            rec["error"] = str(exc).splitlines()[0]
        else:
            r = m1.provenance["refinement"]
            rec.update({"refined_fit_percent": _fits(held, _free_run(m1, held, WINDOW), WINDOW),
                        "criterion_start": _num(r["start_criterion"], 6),
                        "criterion_end": _num(r["end_criterion"], 6),
                        "nfev": r["nfev"], "stop": r["stop_reason"],
                        "accepted": r["accepted"]})
        rec["refine_s"] = round(time.perf_counter() - t0, 3)
        out["state_space"] = rec
    for rec in out.values():
        a, b = rec.get("unrefined_fit_percent", {}), rec.get("refined_fit_percent", {})
        if a.get("r") is not None and b.get("r") is not None:
            rec["r_gain"] = _num(b["r"] - a["r"], 2)
            # None: the same held-out r (refine returned its start)
            rec["improves_r"] = None if b["r"] == a["r"] else bool(b["r"] > a["r"])
    return out


def kvlcc2(root, quick):
    tests = datasets.kvlcc2_marin(root, decimate=4)
    zz, tcs = tests.zigzags, tests.turning_circles
    # the same runs with the propeller rate, for the ship's own AUV-aware model (vehicle=)
    ship = datasets.kvlcc2_marin(root, inputs=("delta", "rpm"), decimate=4)
    zz_n, tcs_n = _with_rps(ship.zigzags), _with_rps(ship.turning_circles)
    names = [z.meta["run"] for z in zz]
    folds = {}
    held = names[:1] if quick else names
    for i, name in enumerate(names):
        if name not in held:
            continue
        train = [z for j, z in enumerate(zz) if j != i]
        model, t = _identify(train)
        y_sim = _free_run(model, zz[i], WINDOW)
        theta = ls_manoeuvring_fit(train)
        y_ls = ls_manoeuvring_run(theta, zz[i], WINDOW)
        d = _describe(model)
        folds[name] = {"model": d, "label": _label(d), "fit_s": round(t, 1),
                       "selection": _selection_scores(model),
                       "defaults_fit_percent": _fits(zz[i], y_sim, WINDOW),
                       "ls5_fit_percent": _fits(zz[i], y_ls, WINDOW),
                       "refinement": kvlcc2_refinement(model, train, zz[i]),
                       "narx_by_structure": narx_structures_refined(train, zz[i])}
        if not quick:
            v_model, tv = _identify([z for j, z in enumerate(zz_n) if j != i],
                                    vehicle="kvlcc2-mmg")
            folds[name]["vehicle"] = {
                "label": (v_model.provenance.get("selection", {}) or {}).get("label"),
                "fit_s": round(tv, 1),
                "fit_percent": _fits(zz_n[i], _free_run(v_model, zz_n[i], WINDOW), WINDOW)}
    out = {"decimate": 4, "dt": zz[0].dt, "window": WINDOW, "leave_one_out": folds}
    summary = {}
    for key in ("defaults_fit_percent", "ls5_fit_percent", "vehicle"):
        rows = [f[key] if key != "vehicle" else f[key]["fit_percent"]
                for f in folds.values() if key in f]
        if not rows:
            continue
        summary[key if key != "vehicle" else "vehicle_fit_percent"] = {
            c: {"min": min(r[c] if r[c] is not None else -np.inf for r in rows),
                "max": max(r[c] if r[c] is not None else -np.inf for r in rows)}
            for c in ("u", "v", "r")}
    out["leave_one_out_summary"] = json.loads(json.dumps(summary).replace("-Infinity", "null"))
    out["refinement_summary"] = {
        key: {"folds_improving_r": [n for n, f in folds.items()
                                    if f["refinement"].get(key, {}).get("improves_r")],
              "folds_worsening_r": [n for n, f in folds.items()
                                    if f["refinement"].get(key, {}).get("improves_r") is False],
              "folds_unchanged_r": [n for n, f in folds.items()
                                    if f["refinement"].get(key, {}).get("r_gain") == 0],
              "r_gain": {n: f["refinement"].get(key, {}).get("r_gain") for n, f in folds.items()}}
        for key in ("narx", "state_space")}
    # every mirror-symmetric structure on every fold: how often each weighting raises r
    rows = [r for f in folds.values() for r in f.get("narx_by_structure", [])]
    out["refinement_summary"]["narx_by_structure"] = {
        key: {"r_rises": sum(1 for r in rows if (r[f"{key}_r_gain"] or 0) > 0),
              "r_falls_or_diverges": sum(1 for r in rows if not (r[f"{key}_r_gain"] or 0) > 0),
              "median_r_gain": _num(float(np.median([r[f"{key}_r_gain"] if r[f"{key}_r_gain"]
                                                     is not None else -100.0 for r in rows])),
                                    2) if rows else None}
        for key in ("balanced", "equal_weights")}

    model, t = _identify(list(zz))
    theta = ls_manoeuvring_fit(zz)
    d = _describe(model)
    v_model, tv = (None, 0.0) if quick else _identify(list(zz_n), vehicle="kvlcc2-mmg")
    labels = ("defaults", "ls5") + (() if v_model is None else ("vehicle",))
    # the ceiling: the same models scored on the very zig-zags they were fitted on (same
    # window and protocol as the held-out ones)
    in_sample = {}
    for z, z_n in zip(zz, zz_n, strict=True):
        row = {"defaults": _fits(z, _free_run(model, z, WINDOW), WINDOW),
               "ls5": _fits(z, ls_manoeuvring_run(theta, z, WINDOW), WINDOW)}
        if v_model is not None:
            row["vehicle"] = _fits(z_n, _free_run(v_model, z_n, WINDOW), WINDOW)
        in_sample[z.meta["run"]] = row
    out["in_sample"] = {"runs": in_sample, "summary": {
        lab: {c: {"min": min(r[lab][c] for r in in_sample.values()),
                  "max": max(r[lab][c] for r in in_sample.values())} for c in ("u", "v", "r")}
        for lab in labels}}
    circles = {}
    for run, run_n in zip(tcs, tcs_n, strict=True):
        y_sim = _free_run(model, run, WINDOW)
        y_ls = ls_manoeuvring_run(theta, run, WINDOW)
        ys = {"defaults": y_sim, "ls5": y_ls}
        if v_model is not None:
            ys["vehicle"] = _free_run(v_model, run_n, WINDOW)
        rec = datasets.manoeuvre_figures(run)
        floor = datasets.manoeuvre_figures(run, predicted=run.y)
        row = {"recorded": {}, "integrated_recorded_uvr": {}, **{lab: {} for lab in labels}}
        for label, y in ys.items():
            try:
                row[label] = datasets.manoeuvre_figures(run, predicted=y)
            except Exception as exc:  # noqa: BLE001 - a prediction that never turns 180°
                row[label] = {"error": str(exc).splitlines()[0]}
        row["recorded"], row["integrated_recorded_uvr"] = rec, floor
        row["fit_percent"] = {lab: _fits(run, y, WINDOW) for lab, y in ys.items()}
        rel = {}
        for fig in ("tactical_diameter", "steady_turning_rate"):
            ref = rec[fig]
            # relative error of the magnitude (the rate's sign is the turn's side)
            rel[fig] = {
                lab: (_num(100 * (abs(row[lab][fig]) - abs(ref)) / abs(ref), 2)
                      if row[lab].get(fig) is not None else None)
                for lab in ("integrated_recorded_uvr",) + labels}
            rel[fig]["defaults_vs_integrated"] = (
                _num(100 * (abs(row["defaults"][fig]) - abs(floor[fig])) / abs(floor[fig]), 2)
                if row["defaults"].get(fig) is not None else None)
        row["relative_error_percent"] = rel
        for lab in ("recorded", "integrated_recorded_uvr") + labels:
            row[lab] = {k: (_num(v, 6) if isinstance(v, (int, float)) else v)
                        for k, v in row[lab].items()}
        circles[run.meta["run"]] = row
    out["turning_circles"] = {"model": d, "label": _label(d), "fit_s": round(t, 1),
                              "runs": circles}
    if v_model is not None:
        out["turning_circles"]["vehicle"] = {
            "label": (v_model.provenance.get("selection", {}) or {}).get("label"),
            "fit_s": round(tv, 1)}
    return out


# ---------------------------------------------------------------------------- main
def _table(res):
    lines = []
    sb = res.get("silverbox")
    if sb:
        lines.append("Silverbox, free-run RMS (mV): multisine / arrow full / arrow no extrap.")
        for k, r in sb["standard_split"].items():
            v = r["rms_mv"]
            lines.append(f"  {k:9s} {r['label']:40s} {v['test_multisine']} / "
                         f"{v['test_arrow_full']} / {v['test_arrow_no_extrapolation']}  "
                         f"({r['fit_s']} s)")
        for p, r in sb["training_amount"]["percent_of_estimation_multisines"].items():
            v = r["rms_mv"]
            lines.append(f"  {p:>3s} % of the multisines: {r['label']:32s} "
                         f"{v['test_arrow_full']} / {v['test_arrow_no_extrapolation']}")
        lines.append(f"  max/min: {sb['training_amount']['max_over_min']}")
    wh = res.get("wiener_hammerstein")
    if wh:
        r = wh["defaults"]
        lines.append(f"Wiener-Hammerstein: {r['label']} on {wh['train_samples_used']} samples: "
                     f"RMS {r['test_rms_mv']} mV, fit {r['test_fit_percent']} % "
                     f"({r['fit_s']} s)")
        if "named" in wh:
            r = wh["named"]
            lines.append(f"  named {r['label']}: RMS {r['test_rms_mv']} mV, fit "
                         f"{r['test_fit_percent']} %")
    em = res.get("emps")
    if em:
        lines.append(f"EMPS: {em['defaults']['label']} ({em['defaults']['fit_s']} s); law "
                     f"residual {em['controller_law_relative_residual_percent']} %")
        for part, r in em["defaults"]["metrics"].items():
            lines.append(f"  {part}: open-loop RMS {r['free_run_open_loop_rms_mm']} mm, one-step "
                         f"{r['one_step_rms_mm']} mm, in loop "
                         f"{r['in_loop_relative_position_error_percent']} % "
                         f"({r['in_loop_rms_mm']} mm)")
    kv = res.get("kvlcc2")
    if kv:
        lines.append("KVLCC2 leave-one-zig-zag-out, fit % u / v / r (defaults | 5-term LS | "
                     "vehicle='kvlcc2-mmg')")
        for name, f in kv["leave_one_out"].items():
            a, b = f["defaults_fit_percent"], f["ls5_fit_percent"]
            c = f.get("vehicle", {}).get("fit_percent", {})
            lines.append(f"  {name:7s} {f['label']:36s} {a['u']} / {a['v']} / {a['r']} | "
                         f"{b['u']} / {b['v']} / {b['r']} | {c.get('u')} / {c.get('v')} / "
                         f"{c.get('r')}")
        lines.append("  refinement, held-out fit % u / v / r unrefined -> refined (criterion "
                     "start -> end on the training runs)")
        for name, f in kv["leave_one_out"].items():
            for key, r in f.get("refinement", {}).items():
                a, b = r.get("unrefined_fit_percent", {}), r.get("refined_fit_percent", {})
                what = (f"NARX deg {r['structure']['degree']}" if key == "narx" else
                        f"{r['candidate']['method']} n={r['candidate']['order']}")
                lines.append(f"  {name:7s} {what:16s} {a.get('u')} / {a.get('v')} / {a.get('r')}"
                             f" -> {b.get('u')} / {b.get('v')} / {b.get('r')}  (criterion "
                             f"{r.get('criterion_start')} -> {r.get('criterion_end')}"
                             f"{', ' + r['error'] if 'error' in r else ''})")
        tc = kv["turning_circles"]
        lines.append(f"  turning circles ({tc['label']}), relative error % (floor | defaults | "
                     "LS | vehicle)")
        for name, r in tc["runs"].items():
            for fig, e in r["relative_error_percent"].items():
                lines.append(f"  {name:7s} {fig:20s} {e['integrated_recorded_uvr']} | "
                             f"{e['defaults']} | {e['ls5']} | {e.get('vehicle')}")
    for k, v in res.get("wall_s", {}).items():
        lines.append(f"wall {k}: {v} s")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="defaults only, one KVLCC2 fold, 20 000 WH samples (not recorded "
                         "unless --out is given)")
    ap.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS))
    ap.add_argument("--root", default=os.environ.get(datasets.ENV_VAR, "/work/shared/datasets"))
    ap.add_argument("--out", default=None,
                    help=f"result file (default {OUT.relative_to(HERE.parent)}, not written "
                         "by --quick)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else (None if args.quick else OUT)
    res = json.loads(out.read_text()) if out is not None and out.is_file() and \
        set(args.only) != set(PARTS) else {}
    res.setdefault("wall_s", {})
    load0 = [round(x, 2) for x in os.getloadavg()]
    fns = {"silverbox": silverbox, "wiener_hammerstein": wiener_hammerstein, "emps": emps,
           "kvlcc2": kvlcc2}
    for part in PARTS:
        if part not in args.only:
            continue
        t0 = time.perf_counter()
        res[part] = fns[part](args.root, args.quick)
        res["wall_s"][part] = round(time.perf_counter() - t0, 1)
        print(f"{part}: {res['wall_s'][part]} s", flush=True)
    res["config"] = {"quick": args.quick, **git_state(HERE.parent),
                     "python": platform.python_version(),
                     "numpy": np.__version__, "auvsid": getattr(auvsid, "__version__", None),
                     "machine": platform.machine(), "cpu_count": os.cpu_count(),
                     "loadavg_start": load0}
    print(_table(res))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=1, allow_nan=False) + "\n")
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
