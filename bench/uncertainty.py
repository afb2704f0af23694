"""Coverage of the uncertainty bands: Monte Carlo on simulated systems.

For each case, M independent records of a known system are identified; every model carries
its parameter covariance (closed form or Gauss–Newton at the optimum,
docs/theory/uncertainty.md), which is propagated to

- the eigenvalues (95 % confidence region of each eigenvalue: an ellipse in the complex
  plane at the χ²₂ quantile, an interval for a real one; delta method), and
- the free run on a fixed validation input (pointwise 95 % band; delta method, and by
  sampling θ ~ N(θ̂, Σ) for the first case).

A band covers when the true system's value lies inside it. Reported: the fraction of runs
whose regions hold all true eigenvalues, the mean over runs of the pointwise coverage of the
true (noise-free) free run, and the coverage at the last sample alone (one Bernoulli trial
per run). Acceptance (the issue's line): >= 90 % for the eigenvalues and the free runs.

Cases:

1. ``lti2-regression``: x(k+1) = A x + B u + w, A with eigenvalues 0.8 ± 0.3j, full state
   measured, white process noise (std 0.1), N = 400; :class:`StateRegression` (closed-form
   least-squares covariance of [A M] and the output offset).
2. ``lti3-regression``: three states (0.9, 0.6 ± 0.4j), two inputs, N = 600, the same.
3. ``hammerstein-regression``: y(k+1) = 0.8 y + f(u) + w (w std 0.02, N = 1500), f the
   3-harmonic Fourier curve closest to 0.3 tanh(2u), so that the truth lies in the model
   class; StateRegression with the same basis (``input_limits``): the static curve's
   coefficients are parameters.
4. ``narx-output-error``: y(k) = 0.6 y(k-1) − 0.15 y(k-1)³ + 0.8 u(k-1), measured with white
   noise (std 0.05), N = 500; NARX refined by output error (Gauss–Newton sandwich at the
   optimum); free run only (no eigenvalues).
5. ``refined-oe``: x(k+1) = A x + B u (case 1's A, B), y = [1 0.5] x + v (white, std 0.1),
   N = 600; MOESP of order 2 refined by output error with :func:`auvsid.refine`, whose
   Gauss–Newton covariance (full parametrisation, rank-deficient; the output offset is
   among the refined parameters) is propagated (``offset_std``, the offset's spread over
   the runs, is reported next to the band's mean standard deviation).
6. ``arx`` / ``oe``: the second-order SISO system of case 1's first output path as an ARX
   (equation noise) and an OE (output noise) model from :mod:`auvsid.identify.polynomial`,
   when that module is present.
7. ``sandwich-vs-white``: the slope of a regression with an AR(1) regressor and AR(1) noise
   (a = 0.8): coverage of the 95 % interval from σ²(XᵀX)⁻¹ and from the Newey–West sandwich.
8. ``bootstrap``: the OE case with the residual bootstrap (its residuals are the output noise,
   the mechanism the residual bootstrap resamples), and case 1 with the moving-block
   bootstrap (blocks of 50 samples as experiments); eigenvalue regions from the replicates'
   covariance, free-run bands from their percentiles; fewer runs, n_boot refits each.

Run: ``.venv/bin/python bench/uncertainty.py [--quick] [--runs M] [--parts ...]``; prints a
table and writes ``bench/results/uncertainty.json`` (a run of some ``--parts`` keeps the
others' results from the file).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from _provenance import git_state  # noqa: E402
from auvsid.identify import NARX, StateRegression  # noqa: E402
from auvsid.kernels.covariance import gauss_newton_covariance  # noqa: E402
from auvsid.model.uncertainty import (  # noqa: E402
    eigenvalue_band,
    eigenvalue_contains,
    simulation_band,
)

LEVEL = 0.95


def lti(A, B, u, w=None):
    x = np.zeros((len(u), A.shape[0]))
    for k in range(len(u) - 1):
        x[k + 1] = A @ x[k] + B @ u[k] + (0.0 if w is None else w[k])
    return x


A2 = np.array([[0.8, 0.3], [-0.3, 0.8]])
B2 = np.array([[0.5], [0.2]])
A3 = np.array([[0.9, 0.0, 0.0], [0.0, 0.6, 0.4], [0.0, -0.4, 0.6]])
B3 = np.array([[0.3, 0.0], [0.2, 0.5], [0.0, 0.4]])


def narx_truth(u):
    y = np.zeros((len(u), 1))
    for k in range(1, len(u)):
        y[k] = 0.6 * y[k - 1] - 0.15 * y[k - 1] ** 3 + 0.8 * u[k - 1]
    return y


H_LIM = (np.array([-1.2]), np.array([1.2]))  # the basis range of case 3 (input_limits)


def _hamm_coefficients():
    """f(u) = φ(u)ᵀ k with φ the model's own 3-harmonic basis on H_LIM: the least-squares
    fit of 0.3 tanh(2u) on [-1, 1], so that the true system lies in the model class."""
    from auvsid.basis import fourier_features

    g = np.linspace(-1, 1, 401)[:, None]
    Phi = fourier_features(g, *H_LIM, 3)
    return np.linalg.lstsq(Phi, 0.3 * np.tanh(2 * g[:, 0]), rcond=None)[0]


H_K = _hamm_coefficients()


def hamm_truth(u, w=None):
    from auvsid.basis import fourier_features

    f = fourier_features(np.asarray(u, float).reshape(-1, 1), *H_LIM, 3) @ H_K
    y = np.zeros((len(u), 1))
    for k in range(len(u) - 1):
        y[k + 1] = 0.8 * y[k] + f[k] + (0.0 if w is None else w[k])
    return y


def _cover(y_true, band, skip=0):
    inside = (y_true >= band["lower"]) & (y_true <= band["upper"])
    return float(np.mean(inside[skip:])), bool(np.all(inside[-1]))


def run_case(name, make, M, sampling=False):
    """make(seed) -> (model, u_val, y_val_true, true_eigs or None, sim_kw, skip)."""
    ev_hits, ev_each, pw, last, pw_s, n_fail, widths = [], [], [], [], [], 0, []
    offsets, stds = [], []
    t0 = time.time()
    for s in range(M):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model, uv, yv, ev_true, kw, skip = make(10_000 + s)
        if model.uncertainty is None:
            n_fail += 1
            continue
        if ev_true is not None:
            c = eigenvalue_contains(eigenvalue_band(model, level=LEVEL), ev_true)
            ev_hits.append(bool(c.all()))
            ev_each.append(float(c.mean()))
        b = simulation_band(model, uv, method="delta", level=LEVEL, **kw)
        offsets.append(np.asarray(getattr(model, "y_offset", np.zeros(1)), float))
        stds.append(float(np.mean(b["std"][skip:])))
        cp, cl = _cover(yv, b, skip)
        pw.append(cp)
        last.append(cl)
        widths.append(float(np.mean(b["upper"][skip:] - b["lower"][skip:])))
        if sampling:
            bs = simulation_band(model, uv, method="sampling", n_samples=200, rng=s,
                                 level=LEVEL, **kw)
            pw_s.append(_cover(yv, bs, skip)[0])
    row = {"case": name, "runs": M, "runs_without_uncertainty": n_fail,
           "eigenvalue_coverage_all": float(np.mean(ev_hits)) if ev_hits else None,
           "eigenvalue_coverage_each": float(np.mean(ev_each)) if ev_each else None,
           "free_run_coverage_pointwise": float(np.mean(pw)),
           "free_run_coverage_last_sample": float(np.mean(last)),
           "free_run_coverage_pointwise_sampling": float(np.mean(pw_s)) if pw_s else None,
           "mean_band_width": float(np.mean(widths)), "mean_band_std": float(np.mean(stds)),
           "offset_std": float(np.mean(np.std(offsets, axis=0))), "seconds": time.time() - t0}
    return row


def make_lti2(seed):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((400, 1))
    y = lti(A2, B2, u, 0.1 * rng.standard_normal((400, 2)))
    uv = np.random.default_rng(1).standard_normal((200, 1))
    m = StateRegression().fit(u, y).model_
    return m, uv, lti(A2, B2, uv), np.linalg.eigvals(A2), {}, 0


def make_lti3(seed):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((600, 2))
    y = lti(A3, B3, u, 0.1 * rng.standard_normal((600, 3)))
    uv = np.random.default_rng(2).standard_normal((200, 2))
    m = StateRegression().fit(u, y).model_
    return m, uv, lti(A3, B3, uv), np.linalg.eigvals(A3), {}, 0


def make_hamm(seed):
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, (1500, 1))
    y = hamm_truth(u, 0.02 * rng.standard_normal((1500, 1)))
    uv = np.random.default_rng(3).uniform(-0.9, 0.9, (200, 1))
    m = StateRegression(harmonics=3, input_limits=([-1.2], [1.2]), center=False).fit(u, y)
    return m.model_, uv, hamm_truth(uv), np.array([0.8]), {}, 0


def make_narx(seed):
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, (500, 1))
    y = narx_truth(u) + 0.05 * rng.standard_normal((500, 1))
    uv = np.random.default_rng(4).uniform(-1, 1, (200, 1))
    yv = narx_truth(uv)
    m = NARX(na=1, nb=1, nk=1, degree=3).fit(u, y).model_
    return m, uv, yv, None, {"y_init": yv[:1]}, 1


def make_refined(seed):
    """MOESP (order 2) refined by output error (auvsid.refine, focus "simulation"): the
    covariance is the refinement's Gauss–Newton one in the full parametrisation."""
    import auvsid
    from auvsid.identify import MOESP

    C = np.array([[1.0, 0.5]])
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((600, 1))
    y = lti(A2, B2, u) @ C.T + 0.1 * rng.standard_normal((600, 1))
    m = auvsid.refine(MOESP(order=2, center=False).fit(u, y).model_, u, y,
                      focus="simulation")
    uv = np.random.default_rng(6).standard_normal((200, 1))
    return m, uv, lti(A2, B2, uv) @ C.T, np.linalg.eigvals(A2), {}, 0


def _polynomial_cases():
    try:
        from auvsid.identify.polynomial import ARX, OE
    except ImportError:
        return {}
    # y(k) = 1.6 y(k-1) - 0.73 y(k-2) + 0.5 u(k-1) + 0.2 u(k-2): poles 0.8 ± 0.3j
    a = np.array([1.0, -1.6, 0.73])
    b = np.array([0.0, 0.5, 0.2])
    from scipy.signal import lfilter

    poles = np.roots(a)

    def make(family, seed):
        rng = np.random.default_rng(seed)
        u = rng.standard_normal((600, 1))
        e = 0.1 * rng.standard_normal((600, 1))
        if family == "arx":
            y = lfilter(b, a, u[:, 0])[:, None] + lfilter([1.0], a, e[:, 0])[:, None]
            est = ARX(na=2, nb=2, nk=1)
        else:
            y = lfilter(b, a, u[:, 0])[:, None] + e
            est = OE(nb=2, nf=2, nk=1)
        m = est.fit(u, y).model_
        uv = np.random.default_rng(5).standard_normal((200, 1))
        return m, uv, lfilter(b, a, uv[:, 0])[:, None], poles, {}, 0

    return {"arx": lambda s: make("arx", s), "oe": lambda s: make("oe", s)}


def sandwich_vs_white(M):
    def ar1(rng, n, a):
        e = rng.standard_normal(n)
        x = np.zeros(n)
        for k in range(1, n):
            x[k] = a * x[k - 1] + e[k]
        return x

    hw = hs = 0
    lags = []
    for s in range(M):
        rng = np.random.default_rng(50_000 + s)
        x = ar1(rng, 400, 0.8)
        X = np.c_[np.ones(400), x]
        y = 1.5 * x + ar1(rng, 400, 0.8)
        th = np.linalg.lstsq(X, y, rcond=None)[0]
        r = y - X @ th
        cw, _ = gauss_newton_covariance(X, r, lags=0)
        cs, info = gauss_newton_covariance(X, r)
        lags.append(info["lags"])
        hw += abs(th[1] - 1.5) <= 1.96 * np.sqrt(cw[1, 1])
        hs += abs(th[1] - 1.5) <= 1.96 * np.sqrt(cs[1, 1])
    return {"case": "sandwich-vs-white", "runs": M, "coverage_white": hw / M,
            "coverage_sandwich": hs / M, "median_lags": float(np.median(lags))}


def bootstrap_case(name, make_data, estimator, M, n_boot, **kw):
    """make_data(seed) -> (u, y, u_val, y_val_true, true_eigs)."""
    from auvsid.parallel.bootstrap import bootstrap

    t0 = time.time()
    ev_hits, pw, fails = [], [], 0
    for s in range(M):
        u, y, uv, yv, ev_true = make_data(20_000 + s)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            br = bootstrap(estimator, u, y, n_boot=n_boot, u_pred=uv, rng=s, **kw)
        fails += len(br.errors)
        ev_hits.append(bool(eigenvalue_contains(br.eigenvalue_band(LEVEL), ev_true).all()))
        pb = br.prediction_band(LEVEL)
        pw.append(float(np.mean((yv >= pb["lower"]) & (yv <= pb["upper"]))))
    return {"case": name, "runs": M, "n_boot": n_boot, "failed_replicates": fails,
            "eigenvalue_coverage_all": float(np.mean(ev_hits)),
            "free_run_coverage_pointwise": float(np.mean(pw)), "seconds": time.time() - t0}


def _oe_data(seed):
    from scipy.signal import lfilter

    a, b = np.array([1.0, -1.6, 0.73]), np.array([0.0, 0.5, 0.2])
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((600, 1))
    y = lfilter(b, a, u[:, 0])[:, None] + 0.1 * rng.standard_normal((600, 1))
    uv = np.random.default_rng(5).standard_normal((200, 1))
    return u, y, uv, lfilter(b, a, uv[:, 0])[:, None], np.roots(a)


def _lti2_data(seed):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((400, 1))
    y = lti(A2, B2, u, 0.1 * rng.standard_normal((400, 2)))
    uv = np.random.default_rng(1).standard_normal((200, 1))
    return u, y, uv, lti(A2, B2, uv), np.linalg.eigvals(A2)


def bootstrap_cases(M, n_boot):
    rows = []
    try:
        from auvsid.identify.polynomial import OE
    except ImportError:
        OE = None
    if OE is not None:
        rows.append(bootstrap_case("bootstrap-residual-oe", _oe_data, OE(nb=2, nf=2, nk=1),
                                   M, n_boot, kind="residual"))
    rows.append(bootstrap_case("bootstrap-block-lti2", _lti2_data, StateRegression(),
                               max(M // 2, 2), n_boot, kind="block", block_length=50))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="M = 20 (smoke)")
    ap.add_argument("--runs", type=int, default=None, help="Monte Carlo runs per case (200)")
    ap.add_argument("--boot-runs", type=int, default=None, help="runs of the bootstrap case")
    ap.add_argument("--parts", default="closed,refined,sandwich,bootstrap",
                    help="comma-separated subset of closed,refined,sandwich,bootstrap")
    args = ap.parse_args()
    parts = args.parts.split(",")
    M = args.runs or (20 if args.quick else 200)
    Mb = args.boot_runs or (6 if args.quick else 100)
    t0 = time.time()
    load0 = os.getloadavg()
    path = ROOT / "bench" / "results" / "uncertainty.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    rows, refined, sw, boot = [], [], None, []
    if "closed" in parts:
        rows = [run_case("lti2-regression", make_lti2, M, sampling=True),
                run_case("lti3-regression", make_lti3, M),
                run_case("hammerstein-regression", make_hamm, M),
                run_case("narx-output-error", make_narx, M)]
        for name, make in _polynomial_cases().items():
            try:
                rows.append(run_case(name, make, M))
            except Exception as exc:  # a family mid-development must not stop the bench
                rows.append({"case": name, "error": f"{type(exc).__name__}: {exc}"})
    else:
        rows = old.get("cases", [])
    if "refined" in parts:
        refined = [run_case("refined-oe", make_refined, M)]
    else:
        refined = old.get("refined", [])
    sw = sandwich_vs_white(max(M, 200)) if "sandwich" in parts else old.get(
        "sandwich_vs_white")
    if "bootstrap" in parts:
        boot = bootstrap_cases(Mb, 40 if args.quick else 100)
    else:
        boot = old.get("bootstrap", [])
    print(f"\n== coverage of the 95 % bands (M = {M} runs per case) ==")
    print(f"{'case':24s} {'eig all':>8s} {'eig each':>9s} {'free run':>9s} {'last':>6s} "
          f"{'sampling':>9s} {'s':>6s}")
    for r in rows + refined:
        if "error" in r:
            print(f"{r['case']:24s} {r['error']}")
            continue

        def f(v):
            return "   -" if v is None else f"{100 * v:5.1f}%"
        print(f"{r['case']:24s} {f(r['eigenvalue_coverage_all']):>8s} "
              f"{f(r['eigenvalue_coverage_each']):>9s} {f(r['free_run_coverage_pointwise']):>9s}"
              f" {f(r['free_run_coverage_last_sample']):>6s} "
              f"{f(r['free_run_coverage_pointwise_sampling']):>9s} {r['seconds']:6.1f}")
    for r in refined:
        print(f"{r['case']}: output offset std {r['offset_std']:.4f} (a refined parameter) against "
              f"the band's mean std {r['mean_band_std']:.4f}")
    if sw:
        print(f"\nAR(1) regressor and noise, slope interval coverage (M = {sw['runs']}): white "
              f"{100 * sw['coverage_white']:.1f} %, sandwich "
              f"{100 * sw['coverage_sandwich']:.1f} % (median lag window "
              f"{sw['median_lags']:.0f})")
    for b in boot:
        print(f"{b['case']} (M = {b['runs']}, {b['n_boot']} refits each): eigenvalues "
              f"{100 * b['eigenvalue_coverage_all']:.1f} %, free run "
              f"{100 * b['free_run_coverage_pointwise']:.1f} % ({b['seconds']:.0f} s)")
    ok = [r for r in rows if "error" not in r]
    accept = all((r["eigenvalue_coverage_all"] is None or r["eigenvalue_coverage_all"] >= 0.9)
                 and r["free_run_coverage_pointwise"] >= 0.9 for r in ok)
    print(f"acceptance (>= 90 % for eigenvalues and free runs, every closed-form case): "
          f"{accept}")
    accept_ref = all((r["eigenvalue_coverage_all"] or 0) >= 0.9
                     and r["free_run_coverage_pointwise"] >= 0.9 for r in refined
                     if "error" not in r) if refined else None
    print(f"the same for the refined model: {accept_ref}")
    out = {"machine": platform.platform(), "python": platform.python_version(),
           "cpus": os.cpu_count(), "loadavg_start": load0, "loadavg_end": os.getloadavg(),
           "config": {**git_state(ROOT), "level": LEVEL, "runs": M, "quick": args.quick},
           "seconds": time.time() - t0, "parts_run": parts, "cases": rows,
           "refined": refined, "sandwich_vs_white": sw, "bootstrap": boot,
           "acceptance": accept, "acceptance_refined": accept_ref}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    print(f"\nwrote {path} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
