"""Batch subspace identification: time and eigenvalue error against SIPPY.

Protocol: the synthetic MIMO benchmark of ``docs/benchmarks.md``.

System (``tests/systems.py::peers_mimo``): n = 6, m = 3, l = 6, D = 0, pole pairs of modulus
0.93, 0.97, 0.99; input: 2nd-order Butterworth (0.5 Nyquist) filtered Gaussian noise of unit
variance; every method gets n = 6 and s = 10 (past = future).  Noise settings:

- ``noise_free``;
- ``output_noise``: white output noise, 20 dB SNR per output;
- ``eiv``: white noise on the measured inputs and outputs (20 dB each) plus process noise
  about 30 dB below the output.

Fit = free-run fit % on fresh noise-free validation data (2000 samples, from rest: x0 = 0 of
the true system, i.e. the model's equilibrium for u = 0, since its x = 0 is the rest at the
input offset), mean over outputs; D = 0 is imposed in every method (the true D is 0, and
SIPPY's default
``SS_D_required=False`` imposes it too); eig err = max |lambda - lambda_hat| after optimal
matching.  Timing: wall time,
median of 3 (one run when a run takes > 40 s), single-threaded BLAS.  SIPPY's MOESP
(``sippy_unipi.system_identification(y, u, "MOESP", SS_fixed_order=6, SS_f=10, SS_p=10)``)
runs side by side when ``sippy_unipi`` is importable (``pip install sippy-unipi`` in the bench
environment only; it is not a dependency).  Memory: peak RSS of a subprocess that fits
PO-MOESP on N = 1e6 samples, with its RSS and peak before the fit (interpreter, libraries,
numba kernels and data) for reference.

Run: ``.venv/bin/python bench/batch.py [--quick] [--no-memory]``; prints a table and writes
``bench/results/batch.json``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # single-threaded BLAS (docs/benchmarks.md)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from auvsid.identify import EIVMOESP, MOESP, PBSID  # noqa: E402
from auvsid.kernels.bd import lsim  # noqa: E402
from systems import eig_error, lowpass_input, peers_mimo, simulate_lti  # noqa: E402

SETTINGS = ("noise_free", "output_noise", "eiv")
SIZES = (1_000, 10_000, 100_000)


def make_data(N, setting, seed):
    A, B, C, D = peers_mimo()
    rng = np.random.default_rng(seed)
    u0 = lowpass_input(rng, N, 3)
    if setting == "noise_free":
        return u0, simulate_lti(A, B, C, D, u0)
    y0 = simulate_lti(A, B, C, D, u0)
    k20 = 10 ** (-20 / 20)
    if setting == "output_noise":
        return u0, y0 + k20 * y0.std(axis=0) * rng.standard_normal(y0.shape)
    # eiv: process noise ~30 dB below the output, then 20 dB on inputs and outputs
    w = rng.standard_normal((N, 6))
    yw = simulate_lti(A, np.eye(6), C, np.zeros((6, 6)), w)
    w = w * (10 ** (-30 / 20) * y0.std() / max(yw.std(), 1e-12))
    y0 = simulate_lti(A, B, C, D, u0, w=w)
    u = u0 + k20 * u0.std(axis=0) * rng.standard_normal(u0.shape)
    return u, y0 + k20 * y0.std(axis=0) * rng.standard_normal(y0.shape)


def validation(seed=777):
    A, B, C, D = peers_mimo()
    u = lowpass_input(np.random.default_rng(seed), 2000, 3)
    return u, simulate_lti(A, B, C, D, u)


def fit_percent(y, yh):
    return float(np.mean(100 * (1 - np.linalg.norm(y - yh, axis=0)
                                / np.linalg.norm(y - y.mean(axis=0), axis=0))))


def ours(cls, **kw):
    def run(u, y):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = cls(order=6, horizon=10, feedthrough=False, **kw).fit(u, y).model_
        # the true system starts at rest (x = 0 with u = 0); the model's x = 0 is its rest at
        # u_offset, so start it from its equilibrium for u = 0: x = (I - A)^-1 M (0 - u_offset)
        x_rest = np.linalg.solve(np.eye(m.n_states) - m.A, m.M @ (-m.u_offset))
        return m.A, lambda uv: m.simulate(uv, x0=x_rest)
    return run


def sippy_moesp(u, y):
    from sippy_unipi import system_identification

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sys_id = system_identification(y.T, u.T, "MOESP", SS_fixed_order=6, SS_f=10, SS_p=10)
    A, B, C, D = (np.ascontiguousarray(getattr(sys_id, k), dtype=float) for k in "ABCD")
    return A, lambda uv: lsim(A, B, C, D, np.ascontiguousarray(uv), np.zeros(A.shape[0]))


def timed(fn, u, y, max_runs=3):
    times = []
    out = None
    for i in range(max_runs):
        t0 = time.perf_counter()
        out = fn(u, y)
        times.append(time.perf_counter() - t0)
        if i == 0 and times[0] > 40:
            break
    return float(np.median(times)), out


MEMORY_SCRIPT = textwrap.dedent("""
    import os, resource, sys, json
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    sys.path.insert(0, {tests!r})
    import numpy as np
    from systems import lowpass_input, peers_mimo
    from auvsid.kernels.bd import lsim
    from auvsid.identify import MOESP
    A, B, C, D = peers_mimo()
    N = {N}
    u = lowpass_input(np.random.default_rng(0), N, 3)
    y = lsim(A, B, C, D, u, np.zeros(6))
    def rss_mb():  # current resident set size from /proc (Linux)
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    MOESP(order=6, horizon=10).fit(u[:5000], y[:5000])  # loads/compiles the numba kernels
    base = rss_mb()
    peak0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    import time
    t0 = time.perf_counter()
    m = MOESP(order=6, horizon=10).fit(u, y).model_
    t = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({{"N": N, "peak_rss_mb": peak, "rss_after_data_mb": base,
                      "peak_before_fit_mb": peak0,
                      "data_mb": (u.nbytes + y.nbytes) / 2**20, "fit_s": t}}))
""")


def memory(N=1_000_000):
    code = MEMORY_SCRIPT.format(tests=str(HERE.parent / "tests"), N=N)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 1e3, 1e4 only, one run each")
    ap.add_argument("--no-memory", action="store_true", help="skip the N = 1e6 memory run")
    args = ap.parse_args(argv)
    try:
        import sippy_unipi  # noqa: F401

        have_sippy = True
    except ImportError:
        have_sippy = False
    A = peers_mimo()[0]
    true = np.linalg.eigvals(A)
    uv, yv = validation()
    methods = {
        "auvsid PO-MOESP": ours(MOESP),
        "auvsid EIV-MOESP": ours(EIVMOESP),
        "auvsid PBSID": ours(PBSID),
    }
    if have_sippy:
        methods["sippy MOESP"] = sippy_moesp
    sizes = SIZES[:2] if args.quick else SIZES
    rows = []
    ours(MOESP)(*make_data(500, "noise_free", 0))  # warm up numba caches
    for setting in SETTINGS:
        for N in sizes:
            u, y = make_data(N, setting, seed=N)
            for name, fn in methods.items():
                t, (Ah, sim) = timed(fn, u, y, 1 if args.quick else 3)
                err = eig_error(np.linalg.eigvals(Ah), true)
                stable = bool(np.max(np.abs(np.linalg.eigvals(Ah))) < 1)
                fit = fit_percent(yv, sim(uv)) if stable else float("nan")
                rows.append({"setting": setting, "N": N, "method": name, "time_s": t,
                             "eig_err": err, "fit": fit, "stable": stable})
                print(f"{setting:12s} N={N:>7d} {name:18s} {t:8.3f} s  eig err {err:9.2e}  "
                      f"fit {fit:7.2f} %", flush=True)
    summary = {}
    if have_sippy:
        for setting in SETTINGS:
            for N in sizes:
                ref = next(r for r in rows if r["setting"] == setting and r["N"] == N
                           and r["method"] == "sippy MOESP")
                mine = next(r for r in rows if r["setting"] == setting and r["N"] == N
                            and r["method"] == "auvsid PO-MOESP")
                summary[f"{setting}/{N}"] = {
                    "speedup_vs_sippy_moesp": ref["time_s"] / mine["time_s"],
                    "eig_err_ours": mine["eig_err"], "eig_err_sippy": ref["eig_err"]}
    mem = None if args.no_memory else memory()
    print()
    print("| setting | N | method | time s | fit % | max eig err |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['setting']} | {r['N']:.0e} | {r['method']} | {r['time_s']:.3g} | "
              f"{r['fit']:.2f} | {r['eig_err']:.1e} |")
    if summary:
        print()
        for k, v in summary.items():
            print(f"{k}: PO-MOESP {v['speedup_vs_sippy_moesp']:.1f}x faster than SIPPY MOESP; "
                  f"eig err {v['eig_err_ours']:.1e} vs {v['eig_err_sippy']:.1e}")
    if mem:
        print(f"\nmemory, PO-MOESP at N = {mem['N']:.0e}: peak RSS {mem['peak_rss_mb']:.0f} MB "
              f"(data {mem['data_mb']:.0f} MB; before the fit: RSS {mem['rss_after_data_mb']:.0f}"
              f" MB, peak {mem['peak_before_fit_mb']:.0f} MB), fit {mem['fit_s']:.1f} s")
    out = {
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")},
        "sippy_available": have_sippy, "rows": rows, "summary": summary, "memory": mem,
        "protocol": "docs/benchmarks.md synthetic MIMO: n=6, m=3, l=6, s=10, true order given, "
                    "median of 3 runs",
    }
    path = HERE / "results" / "batch.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
