"""Cost of ``model.simulate`` on 10 000 samples, this tree against the previous release.

Models: the Hammerstein model with deflated feedback basis and the AUV lifted model that
release 0.1.0 saved (``tests/fixtures/models/v0_1_0``), so both trees simulate the same
model. Each tree runs in its own persistent subprocess (``PYTHONPATH=<tree>/src``) that warms
the numba kernels up; the two alternate one free run at a time for ``--pairs`` pairs, so both
see the same machine load, and the ratio now / previous is the ratio of the minima. Times
are process CPU times with single-threaded BLAS, which other load on the machine disturbs
far less than wall-clock times.

Run: ``.venv/bin/python bench/model_simulate.py [--pairs 40]``; the previous
release is read from ``/work/prev/src`` or ``$AUVSID_PREV_SRC``. Writes
``bench/results/model_simulate.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "model_simulate.json"
FIXTURES = ROOT / "tests" / "fixtures" / "models" / "v0_1_0"
MODELS = {"hammerstein_feedback": "hammerstein_feedback_deflated.json",
          "auv_lifted": "auv_lifted.json"}
N_SAMPLES = 10_000

WORKER = r"""
import json, sys, time, warnings
import numpy as np
from auvsid.model import load_model
warnings.simplefilter("ignore")
path, n = sys.argv[1], int(sys.argv[2])
m = load_model(path)
rng = np.random.default_rng(0)
if m.n_inputs == 3:  # the AUV model: commands around its identification range
    L = m.lifting
    lo, hi = L.lo_[:3], L.hi_[:3]
    u = np.repeat(rng.uniform(lo + 0.3 * (hi - lo), hi - 0.3 * (hi - lo), (n // 50 + 1, 3)),
                  50, axis=0)[:n]
else:
    u = np.repeat(rng.uniform(-1.0, 1.0, (n // 8 + 1, m.n_inputs)), 8, axis=0)[:n]
m.simulate(u[:200])  # compile / load the numba cache
print("ready", flush=True)
for line in sys.stdin:  # one timed free run per request (CPU time: robust to other load)
    t0 = time.process_time()
    m.simulate(u)
    print(time.process_time() - t0, flush=True)
"""


def _worker(src: Path, model: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1"}
    p = subprocess.Popen([sys.executable, "-c", WORKER, str(model), str(N_SAMPLES)], env=env,
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    return p


def _run(p: subprocess.Popen) -> float:
    p.stdin.write("go\n")
    p.stdin.flush()
    return float(p.stdout.readline())


def _interleaved(model: Path, now: Path, prev: Path, pairs: int):
    """Both trees' workers alive at once; runs alternate so both see the same machine load."""
    w_now, w_prev = _worker(now, model), _worker(prev, model)
    t_now, t_prev = [], []
    try:
        for _ in range(pairs):
            t_now.append(_run(w_now))
            t_prev.append(_run(w_prev))
    finally:
        for w in (w_now, w_prev):
            w.stdin.close()
            w.wait(timeout=60)
    return t_now, t_prev


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=40)
    args = ap.parse_args(argv)
    prev = Path(os.environ.get("AUVSID_PREV_SRC", "/work/prev/src"))
    if not (prev / "auvsid").is_dir():
        sys.exit(f"no previous release at {prev} (set AUVSID_PREV_SRC)")
    now = ROOT / "src"
    rows = []
    for name, fname in MODELS.items():
        t_now, t_prev = _interleaved(FIXTURES / fname, now, prev, args.pairs)
        # the minimum over many alternating runs is the cost without the other load
        rows.append({"model": name, "n_samples": N_SAMPLES, "pairs": args.pairs,
                     "ms_now_min": 1e3 * min(t_now), "ms_previous_min": 1e3 * min(t_prev),
                     "ms_now_median": 1e3 * statistics.median(t_now),
                     "ms_previous_median": 1e3 * statistics.median(t_prev),
                     "ratio_now_over_previous": min(t_now) / min(t_prev)})
        r = rows[-1]
        print(f"{name:22s} now {r['ms_now_min']:8.2f} ms  previous {r['ms_previous_min']:8.2f} ms"
              f"  ratio {r['ratio_now_over_previous']:.3f}  (min of {args.pairs} alternating"
              f" runs; medians {r['ms_now_median']:.2f} / {r['ms_previous_median']:.2f} ms)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"previous_src": str(prev), "pairs": args.pairs,
                               "python": platform.python_version(),
                               "machine": platform.machine(), "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
