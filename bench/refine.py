"""Prediction-error refinement: its time against the subspace fit it starts from.

Two cases (docs/theory/pem.md, docs/benchmarks.md):

- **Silverbox** (standard split, ``auvsid.datasets.silverbox``): PO-MOESP n = 2 (linear,
  horizon 20) fitted on the training part, then ``auvsid.refine`` (simulation focus, initial
  state estimated) on the same data; free-run RMS (mV) of both on the three tests, started
  from their 50-sample windows (``simulate(u, y_init=y[:50])``) and scored after them; and
  the Hammerstein model with polynomial output feedback (``FeedbackBasis(kind="poly")``,
  s² and s³ of the output scaled on its range, the Silverbox's cubic stiffness) made from
  the same start by ``add_feedback`` at zero coefficients and refined; and the polynomial
  nonlinear state-space model (``auvsid.identify.pnlss.PNLSS``, n = 2, state monomials of
  degrees 2 and 3, simulation error with the forward-sensitivity Jacobian; Paduart et al.,
  Automatica 46(4):647-656, 2010), block ``silverbox.pnlss``; and the named output-feedback
  structure ``refine(start, u, y, feedback="sampled-cubic")`` from the same linear start
  (the cubic feedback basis, then its feedthrough N2, then one past sample of it: the
  sampled continuous-time feedback of a Duffing oscillator, docs/theory/pem.md), block
  ``silverbox.sampled_feedback``.
- **6-state MIMO system** (m = 2 inputs, l = 2 outputs, two lightly damped modes and two
  real poles), N = 10⁵ samples of white input, output noise at 10 % of the output std:
  PO-MOESP n = 6 (horizon 15), then ``refine``; criterion before and after, and the fit %
  of each model's free run from rest to the noise-free output.

- **identify(refine=...)**, the measurement behind its default: on the DaISy CD player arm
  (first 2/3 identify, last 1/3 validate from the least-squares initial state, as
  ``tests/test_daisy.py``), ``identify`` with its defaults and with ``refine=True``: wall
  time (the faster of two runs each), chosen model, validation fit % (the order chosen on
  the estimation part only).

Times are wall-clock seconds of each step in the same run (BLAS single-threaded, the
compiled kernels warmed on a short record first); the ratio is refine / subspace.

Run: ``.venv/bin/python bench/refine.py [--quick] [--pnlss-only] [--sampled-feedback-only]``
(``--quick``: N = 2·10⁴ for the MIMO case; ``--pnlss-only`` / ``--sampled-feedback-only``:
only the ``silverbox.pnlss`` / ``silverbox.sampled_feedback`` block, written into the
existing JSON); prints a table and writes ``bench/results/refine.json``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import auvsid  # noqa: E402
from auvsid import datasets  # noqa: E402
from auvsid._numba import HAVE_NUMBA  # noqa: E402
from auvsid.basis import FeedbackBasis  # noqa: E402
from auvsid.identify import MOESP, refine  # noqa: E402
from auvsid.identify.pem import add_feedback  # noqa: E402
from auvsid.identify.pnlss import PNLSS  # noqa: E402
from auvsid.metrics import fit_percent, rms_error  # noqa: E402
from auvsid.model import HammersteinModel  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _provenance import git_state  # noqa: E402, I001 (bench/_provenance.py)
OUT = HERE / "results" / "refine.json"
WINDOW = 50


def _timed(fn, *a, **kw):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = fn(*a, **kw)
    return out, time.perf_counter() - t0


def _refinement(model):
    rec = model.provenance["refinement"]
    return {k: rec[k] for k in ("start_criterion", "end_criterion", "accepted", "stop_reason",
                                "nfev", "njev", "spectral_radius")}


def mimo_system():
    """The 6-state, 2-input, 2-output test system (true model)."""
    poles = [0.95 * np.exp(1j * 0.3), 0.85 * np.exp(1j * 1.1)]
    A = np.zeros((6, 6))
    for i, p in enumerate(poles):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
    A[4, 4], A[5, 5] = 0.7, -0.4
    rng = np.random.default_rng(20)
    B = rng.standard_normal((6, 2))
    C = rng.standard_normal((2, 6))
    return HammersteinModel(A, B, C, np.zeros((2, 2)), dt=1.0)


def warm():
    """Compile / load the kernels on a short record, outside the timings."""
    true = mimo_system()
    u = np.random.default_rng(0).standard_normal((300, 2))
    _timed(refine, MOESP(order=6, horizon=10).fit(u, true.simulate(u)).model_, u,
           true.simulate(u), max_nfev=3)


def silverbox(root):
    sb = datasets.silverbox(root)
    tr = sb.train
    tests = {"test_multisine": sb.test_multisine, "test_arrow_full": sb.test_arrow_full,
             "test_arrow_no_extrapolation": sb.test_arrow_no_extrapolation}
    est, t_sub = _timed(MOESP(order=2, horizon=20).fit, tr.u, tr.y, dt=tr.dt)
    start = est.model_
    ref, t_ref = _timed(refine, start, tr.u, tr.y)

    def rms(model):
        out = {}
        for k, d in tests.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                y_sim = model.simulate(d.u, y_init=d.y[:WINDOW])
            out[k] = round(1e3 * float(rms_error(d.y, y_sim, skip=WINDOW)[0]), 4)
        return out

    # the Hammerstein model with polynomial output feedback (cubic stiffness): the same
    # linear start with the basis [s², s³] added at zero coefficients, then refined
    fb = FeedbackBasis.from_data(tr.y - start.y_offset, 1, margin=1.0, kind="poly")
    fstart = add_feedback(start, fb)
    fref, t_fref = _timed(refine, fstart, tr.u, tr.y)
    return {"samples": int(tr.u.shape[0]), "model": "PO-MOESP n = 2, linear, horizon 20",
            "subspace_s": round(t_sub, 3), "refine_s": round(t_ref, 3),
            "ratio": round(t_ref / t_sub, 2),
            "rms_mv": {"subspace": rms(start), "refined": rms(ref)},
            "refinement": _refinement(ref),
            "polynomial_feedback": {
                "model": "the same start with the feedback basis kind 'poly' (s², s³, range "
                         "the training outputs with margin 1.0) at zero coefficients, refined",
                "refine_s": round(t_fref, 3), "ratio": round(t_fref / t_sub, 2),
                "rms_mv": rms(fref), "refinement": _refinement(fref)}}


def silverbox_sampled_feedback(root):
    """The ``silverbox.sampled_feedback`` block: ``refine(..., feedback="sampled-cubic")``
    from PO-MOESP n = 2 on the training part."""
    sb = datasets.silverbox(root)
    tr = sb.train
    tests = {"test_multisine": sb.test_multisine, "test_arrow_full": sb.test_arrow_full,
             "test_arrow_no_extrapolation": sb.test_arrow_no_extrapolation}
    est, t_sub = _timed(MOESP(order=2, horizon=20).fit, tr.u, tr.y, dt=tr.dt)
    m, t_ref = _timed(refine, est.model_, tr.u, tr.y, feedback="sampled-cubic")
    rms = {}
    for k, d in tests.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            y_sim = m.simulate(d.u, y_init=d.y[:WINDOW])
        rms[k] = round(1e3 * float(rms_error(d.y, y_sim, skip=WINDOW)[0]), 4)
    rec = m.provenance["refinement"]
    return {"samples": int(tr.u.shape[0]),
            "model": "PO-MOESP n = 2, then refine(feedback='sampled-cubic'): s² and s³ of the "
                     "output (range the training outputs with margin 1.0), their feedthrough "
                     "N2, one past sample of them (4 states)",
            "subspace_s": round(t_sub, 3), "refine_s": round(t_ref, 3),
            "ratio": round(t_ref / t_sub, 2), "n_states": int(m.n_states), "rms_mv": rms,
            "refinement": {**_refinement(m), "parametrisation": rec["parametrisation"]},
            "stages": rec["stages"]}


def silverbox_pnlss(root):
    """The ``silverbox.pnlss`` block: PNLSS n = 2 (degrees 2, 3) fitted on the training part."""
    sb = datasets.silverbox(root)
    tr = sb.train
    tests = {"test_multisine": sb.test_multisine, "test_arrow_full": sb.test_arrow_full,
             "test_arrow_no_extrapolation": sb.test_arrow_no_extrapolation}
    est, t_fit = _timed(PNLSS(order=2, degrees=(2, 3), max_nfev=300).fit, tr.u, tr.y,
                        dt=tr.dt)
    m = est.model_
    rms = {}
    for k, d in tests.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            y_sim = m.simulate(d.u, y_init=d.y[:WINDOW])
        rms[k] = round(1e3 * float(rms_error(d.y, y_sim, skip=WINDOW)[0]), 4)
    rec = m.provenance["pnlss"]
    return {"samples": int(tr.u.shape[0]),
            "model": "PNLSS n = 2, state monomials of degrees 2 and 3 (14 + 7 coefficients), "
                     "from PO-MOESP n = 2, simulation error, analytic Jacobian",
            "fit_s": round(t_fit, 3), "rms_mv": rms,
            "fit": {k: rec[k] for k in ("start_criterion", "end_criterion", "nfev", "njev",
                                        "stop_reason")}}


def mimo(n_samples):
    true = mimo_system()
    rng = np.random.default_rng(21)
    u = rng.standard_normal((n_samples, 2))
    y0 = true.simulate(u)
    y = y0 + 0.1 * y0.std(axis=0) * rng.standard_normal(y0.shape)
    est, t_sub = _timed(MOESP(order=6, horizon=15).fit, u, y)
    start = est.model_
    ref, t_ref = _timed(refine, start, u, y)

    def fit(m):  # the noise-free free run from rest, fit % (mean over outputs)
        return round(float(np.mean(fit_percent(y0, m.simulate(u)))), 4)

    return {"samples": int(n_samples), "n": 6, "m": 2, "l": 2,
            "model": "PO-MOESP n = 6, horizon 15", "subspace_s": round(t_sub, 3),
            "refine_s": round(t_ref, 3), "ratio": round(t_ref / t_sub, 2),
            "noise_free_fit_percent": {"subspace": fit(start), "refined": fit(ref)},
            "refinement": _refinement(ref)}


def cd_player(root):
    path = Path(root) / "cd_player_arm" / "CD_player_arm.dat"
    d = np.loadtxt(path)
    u, y = d[:, :2], d[:, 2:]
    n_est = 2 * u.shape[0] // 3
    uv, yv = u[n_est:], y[n_est:]
    out = {"samples": int(n_est)}
    for key, refine_opt in (("defaults", False), ("refine", True)):
        runs = [_timed(auvsid.identify, u[:n_est], y[:n_est], refine=refine_opt)
                for _ in range(2)]  # the faster of two runs (the first loads kernels)
        m, t = min(runs, key=lambda r: r[1])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = float(np.mean(fit_percent(yv, m.simulate(uv, x0=m.estimate_x0(uv, yv)))))
        sel = m.provenance["selection"]
        out[key] = {"seconds": round(t, 2), "method": sel.get("method"),
                    "order": sel.get("order"), "refined": bool(sel.get("refined")),
                    "validation_fit_percent": round(fit, 3)}
    out["time_ratio"] = round(out["refine"]["seconds"] / out["defaults"]["seconds"], 2)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--pnlss-only", action="store_true")
    ap.add_argument("--sampled-feedback-only", action="store_true")
    ap.add_argument("--cd-player-only", action="store_true",
                    help="rerun only the DaISy CD player identify(refine=...) block")
    ap.add_argument("--root", default=os.environ.get("AUVSID_DATASETS",
                                                     "/work/shared/datasets"))
    args = ap.parse_args(argv)
    if args.sampled_feedback_only:
        res = json.loads(OUT.read_text())
        warm()
        res["silverbox"]["sampled_feedback"] = {**silverbox_sampled_feedback(args.root),
                                                "config": git_state(HERE.parent)}
        OUT.write_text(json.dumps(res, indent=1) + "\n")
        p = res["silverbox"]["sampled_feedback"]
        print(f"Silverbox sampled-cubic feedback ({p['refine_s']:.1f} s) RMS mV: "
              + ", ".join(f"{t} {v}" for t, v in p["rms_mv"].items()))
        print(f"wrote {OUT}")
        return
    if args.cd_player_only:
        res = json.loads(OUT.read_text())
        res["identify_cd_player"] = {**cd_player(args.root), "config": git_state(HERE.parent)}
        OUT.write_text(json.dumps(res, indent=1) + "\n")
        for k in ("defaults", "refine"):
            r = res["identify_cd_player"][k]
            print(f"CD player identify {k:8s}: {r['seconds']:7.1f} s, {r['method']} "
                  f"n={r['order']}, refined {r['refined']}, validation fit "
                  f"{r['validation_fit_percent']:.2f} %")
        print(f"wrote {OUT}")
        return
    if args.pnlss_only:
        res = json.loads(OUT.read_text())
        with warnings.catch_warnings():  # compile the kernels outside the timing
            warnings.simplefilter("ignore")
            PNLSS(order=2, max_nfev=3).fit(np.random.default_rng(0).standard_normal((200, 1)),
                                           np.random.default_rng(1).standard_normal((200, 1)))
        res["silverbox"]["pnlss"] = {**silverbox_pnlss(args.root),
                                     "config": git_state(HERE.parent)}
        OUT.write_text(json.dumps(res, indent=1) + "\n")
        p = res["silverbox"]["pnlss"]
        print(f"Silverbox PNLSS ({p['fit_s']:.1f} s) RMS mV: "
              + ", ".join(f"{t} {v}" for t, v in p["rms_mv"].items()))
        print(f"wrote {OUT}")
        return
    warm()
    res = {"config": {"quick": args.quick, "numba": HAVE_NUMBA,
                      "python": platform.python_version(), "machine": platform.machine(),
                      "auvsid": auvsid.__version__, **git_state(HERE.parent)}}
    try:
        res["silverbox"] = silverbox(args.root)
        res["silverbox"]["pnlss"] = silverbox_pnlss(args.root)
        res["silverbox"]["sampled_feedback"] = silverbox_sampled_feedback(args.root)
    except (OSError, auvsid._validation.InputError) as exc:
        res["silverbox"] = {"skipped": str(exc)}
    res["mimo6"] = mimo(20_000 if args.quick else 100_000)
    try:
        res["identify_cd_player"] = cd_player(args.root)
    except OSError as exc:
        res["identify_cd_player"] = {"skipped": str(exc)}
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1) + "\n")
    print("case        N        subspace s  refine s  ratio  criterion start -> end")
    for key in ("silverbox", "mimo6"):
        r = res[key]
        if "skipped" in r:
            print(f"{key:10s} skipped: {r['skipped']}")
            continue
        f = r["refinement"]
        print(f"{key:10s} {r['samples']:8d} {r['subspace_s']:10.2f} {r['refine_s']:9.2f} "
              f"{r['ratio']:6.1f}  {f['start_criterion']:.4g} -> {f['end_criterion']:.4g}")
    sb = res["silverbox"]
    if "rms_mv" in sb:
        for k in ("subspace", "refined"):
            print(f"Silverbox {k:9s} RMS mV: " + ", ".join(
                f"{t} {v}" for t, v in sb["rms_mv"][k].items()))
        pf = sb["polynomial_feedback"]
        print(f"Silverbox refined with polynomial feedback ({pf['refine_s']:.1f} s) RMS mV: "
              + ", ".join(f"{t} {v}" for t, v in pf["rms_mv"].items()))
        p = sb["pnlss"]
        print(f"Silverbox PNLSS ({p['fit_s']:.1f} s) RMS mV: "
              + ", ".join(f"{t} {v}" for t, v in p["rms_mv"].items()))
        p = sb["sampled_feedback"]
        print(f"Silverbox sampled-cubic feedback ({p['refine_s']:.1f} s) RMS mV: "
              + ", ".join(f"{t} {v}" for t, v in p["rms_mv"].items()))
    e = res["mimo6"]["noise_free_fit_percent"]
    print(f"MIMO free-run fit to the noise-free output %: subspace {e['subspace']}, "
          f"refined {e['refined']}")
    cd = res["identify_cd_player"]
    if "skipped" not in cd:
        for k in ("defaults", "refine"):
            r = cd[k]
            print(f"CD player identify {k:8s}: {r['seconds']:7.1f} s, {r['method']} "
                  f"n={r['order']}, refined {r['refined']}, validation fit "
                  f"{r['validation_fit_percent']:.2f} %")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
