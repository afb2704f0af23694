"""Monte Carlo on Dask: 32 runs synchronous vs a 2-worker LocalCluster (issue 8).

Study: docs/benchmarks.md system with docs/benchmarks.md EIV noise (σ_u = 0.5), methods PO-MOESP and
EIV, N in
{300 000, 500 000}, s = f = p = 8, M = 8 runs per cell = 32 runs; each run (simulate,
identify, score) is about 1 s of single-threaded NumPy/LAPACK work, so cluster start-up does
not dominate.  Timings:

* ``synchronous``: :func:`auvsid.parallel.run_study` in this process (after one warm-up run,
  so imports and the numba kernel are compiled);
* ``cluster start-up``: ``LocalCluster(n_workers=2, threads_per_worker=1, processes=True)``
  until both workers are up and have imported auvsid and compiled the kernel (one warm-up
  run each), reported separately;
* ``cluster``: the same study through the running cluster's address.

Speed-up = synchronous / cluster (start-up excluded; with start-up as well).  With
``--repeat K`` the two run back to back K times on the same warm cluster, so each pair sees
similar outside load; the median and best pair are reported.  ``busy_fraction`` is the
share of the cluster's wall time the workers spent inside runs (dispatch overhead shows as
less than 1); ``mean_run_s_on_workers`` above ``mean_run_s`` means the cores were contended,
and ``cpu_share_*`` (CPU time / wall time inside the runs, 1 on a free core) says by how
much.  ``speedup_free_cores`` = synchronous CPU time / the busiest worker's CPU time is the
ratio the same runs would give with a core per process: a projection, not a measurement.
The results of both are checked to be bit-identical (wall time and worker columns excluded).

Run: ``.venv/bin/python bench/montecarlo.py [--quick] [--repeat K]``; prints a table and writes
``bench/results/montecarlo.json``.  The number depends on the cores being free: on a
shared 2-core machine, other load shows as a lower ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from auvsid.parallel import Study, run_study
from auvsid.parallel.store import VOLATILE
from auvsid.parallel.systems import run_lti

HERE = Path(__file__).resolve().parent


def study(quick: bool) -> Study:
    return Study(name="bench", seed=2026, runs=2 if quick else 8,
                 methods=("po-moesp", "eiv"),
                 n_samples=(30_000, 50_000) if quick else (300_000, 500_000),
                 input_std=(0.5,), horizon=8)


def table(path):
    import pyarrow.parquet as pq

    return pq.read_table(path / "results.parquet").drop_columns(list(VOLATILE)) \
        .sort_by("run_id")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 small runs (smoke test)")
    ap.add_argument("--repeat", type=int, default=1, help="sync/cluster pairs (default 1)")
    ap.add_argument("--out", default=str(HERE / "results" / "montecarlo.json"))
    args = ap.parse_args()
    import distributed

    load0 = os.getloadavg()[0]  # 1-min load of the machine (other users of the cores)
    st = study(args.quick)
    warm = dict(st.tasks()[0], n_samples=2000)
    run_lti(warm)  # compile the kernel, import everything
    tmp = Path(tempfile.mkdtemp(prefix="auvsid-bench-mc-"))
    import pyarrow.parquet as pq

    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    client.wait_for_workers(2)
    client.run(run_lti, warm)  # each worker imports auvsid and loads the kernel
    t_start = time.perf_counter() - t0
    pairs = []
    try:
        for k in range(args.repeat):  # sync and cluster back to back: similar outside load
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            run_study(st, tmp / f"sync{k}", scheduler="synchronous", figure=False)
            t_sync = time.perf_counter() - t0
            t0 = time.perf_counter()
            res = run_study(st, tmp / f"cluster{k}", scheduler=cluster.scheduler_address,
                            figure=False)
            t_cluster = time.perf_counter() - t0
            ts = pq.read_table(tmp / f"sync{k}" / "results.parquet").to_pylist()
            tc = pq.read_table(tmp / f"cluster{k}" / "results.parquet").to_pylist()
            w_s, w_c = [r["wall_s"] for r in ts], [r["wall_s"] for r in tc]
            cpu_w: dict = {}
            for r in tc:
                cpu_w[r["worker"]] = cpu_w.get(r["worker"], 0.0) + r["cpu_s"]
            cpu_sync = sum(r["cpu_s"] for r in ts)
            pairs.append({
                "synchronous_s": t_sync, "cluster_s": t_cluster, "speedup": t_sync / t_cluster,
                "mean_run_s": sum(w_s) / len(w_s),
                # a run's own wall time on a worker: above mean_run_s when cores are contended
                "mean_run_s_on_workers": sum(w_c) / len(w_c),
                # share of the cluster's wall time the 2 workers spent inside runs
                "busy_fraction": sum(w_c) / (res["n_workers"] * t_cluster),
                # CPU time / wall time inside the runs: 1 on a free core, less when shared
                "cpu_share_sync": cpu_sync / sum(w_s),
                "cpu_share_workers": sum(cpu_w.values()) / sum(w_c),
                # the ratio if every process had its core: sync CPU / busiest worker's CPU
                "speedup_free_cores": cpu_sync / max(cpu_w.values()),
                "bit_identical": table(tmp / f"sync{k}").equals(table(tmp / f"cluster{k}")),
                "loadavg_before": load,
            })
    finally:
        client.close()
        cluster.close()
    best = max(pairs, key=lambda p: p["speedup"])
    ratios = sorted(p["speedup"] for p in pairs)
    out = {
        "runs": len(st.tasks()), "n_samples": list(st.n_samples), "methods": list(st.methods),
        "horizon": st.horizon, "n_workers": res["n_workers"], "cluster_startup_s": t_start,
        "pairs": pairs, "speedup_median": ratios[len(ratios) // 2],
        "speedup_best": best["speedup"],
        "speedup_best_with_startup": best["synchronous_s"] / (best["cluster_s"] + t_start),
        "bit_identical": all(p["bit_identical"] for p in pairs),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "loadavg_before": load0, "loadavg_after": os.getloadavg()[0]},
        "quick": args.quick,
    }
    print(f"cluster start-up (2 workers, imports, kernel): {t_start:.1f} s")
    print(f"{'pair':>4} {'load':>5} {'mean run s':>11} {'on workers':>11} {'sync s':>8} "
          f"{'2 workers s':>12} {'speed-up':>9} {'busy':>6} {'cpu sync':>9} {'cpu wkr':>8} "
          f"{'free-core':>10} {'identical':>10}")
    for k, p in enumerate(pairs):
        print(f"{k:>4} {p['loadavg_before']:>5.1f} {p['mean_run_s']:>11.2f} "
              f"{p['mean_run_s_on_workers']:>11.2f} {p['synchronous_s']:>8.1f} "
              f"{p['cluster_s']:>12.1f} {p['speedup']:>9.2f} {p['busy_fraction']:>6.2f} "
              f"{p['cpu_share_sync']:>9.2f} {p['cpu_share_workers']:>8.2f} "
              f"{p['speedup_free_cores']:>10.2f} {str(p['bit_identical']):>10}")
    print(f"speed-up median {out['speedup_median']:.2f}, best {out['speedup_best']:.2f} "
          f"({out['speedup_best_with_startup']:.2f} with start-up)")
    if not args.quick:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
