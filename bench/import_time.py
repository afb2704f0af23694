"""Import time of the package's entry points, against the previous release in the same run.

Each statement (``import auvsid.identify``, ...) runs in a fresh interpreter, which times
the import with ``time.perf_counter`` and reports the modules it loaded; the two trees (this
one, ``src/`` next to this file, and the previous release, ``--prev``, default
``/work/prev/src``) alternate run by run so that both see the same machine load.  The table
gives the median of ``--repeat`` runs (default 7) of the wall-clock and of the CPU time of
the import (the CPU time is less inflated when other jobs share the cores), the ratios ours /
previous (below 1 is faster), the number of ``auvsid`` modules loaded and whether numba or
the simulator (``auvsid.sim``) came with the import.

Run: ``.venv/bin/python bench/import_time.py [--repeat N] [--prev PATH]``; writes
``bench/results/import_time.json``.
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

HERE = Path(__file__).resolve().parent
OURS = HERE.parent / "src"
RESULTS = HERE / "results"

STATEMENTS = ("import auvsid", "import auvsid.identify", "import auvsid.recursive",
              "import auvsid.auv", "import auvsid.io", "import auvsid.sim")

_PROBE = """
import sys, time, json
t0, c0 = time.perf_counter(), time.process_time()
{statement}
dt, cpu = time.perf_counter() - t0, time.process_time() - c0
import auvsid
mods = sorted(m for m in sys.modules if m == "auvsid" or m.startswith("auvsid."))
print(json.dumps({{"seconds": dt, "cpu_seconds": cpu, "file": auvsid.__file__,
                  "n_modules": len(mods),
                  "numba": "numba" in sys.modules, "matplotlib": "matplotlib" in sys.modules,
                  "sim": any(m == "auvsid.sim" or m.startswith("auvsid.sim.") for m in mods),
                  "modules": mods}}))
"""


def probe(statement: str, src: Path) -> dict:
    """One fresh interpreter importing ``statement`` from the tree ``src``."""
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    out = subprocess.run([sys.executable, "-c", _PROBE.format(statement=statement)],
                         capture_output=True, text=True, env=env, cwd=HERE, timeout=120)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr else "failed"}
    res = json.loads(out.stdout.strip().splitlines()[-1])
    if not Path(res["file"]).resolve().is_relative_to(src.resolve()):
        raise RuntimeError(f"{statement} imported {res['file']}, not the tree {src}")
    return res


def measure(statement: str, trees: dict, repeat: int) -> dict:
    runs: dict = {name: [] for name in trees}
    for _ in range(repeat):
        for name, src in trees.items():   # alternate: both trees see the same load
            runs[name].append(probe(statement, src))
    row = {"statement": statement}
    for name, rs in runs.items():
        ok = [r for r in rs if "error" not in r]
        if not ok:
            row[name] = {"error": rs[0]["error"]}
            continue
        secs = [r["seconds"] for r in ok]
        last = ok[-1]
        cpu = [r["cpu_seconds"] for r in ok]
        row[name] = {"median_s": round(statistics.median(secs), 4),
                     "cpu_median_s": round(statistics.median(cpu), 4),
                     "min_s": round(min(secs), 4), "max_s": round(max(secs), 4),
                     "n_modules": last["n_modules"], "loads_numba": last["numba"],
                     "loads_matplotlib": last["matplotlib"], "loads_sim": last["sim"]}
    if "median_s" in row.get("ours", {}) and "median_s" in row.get("previous", {}):
        row["ratio_ours_over_previous"] = round(row["ours"]["median_s"]
                                                / row["previous"]["median_s"], 3)
        row["cpu_ratio_ours_over_previous"] = round(row["ours"]["cpu_median_s"]
                                                    / row["previous"]["cpu_median_s"], 3)
    return row


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--prev", type=Path, default=Path("/work/prev/src"),
                    help="src/ of the previous release (skipped when absent)")
    ap.add_argument("--out", type=Path, default=RESULTS / "import_time.json")
    args = ap.parse_args(argv)
    trees = {"ours": OURS}
    if (args.prev / "auvsid" / "__init__.py").is_file():
        trees["previous"] = args.prev
    rows = [measure(s, trees, args.repeat) for s in STATEMENTS]
    result = {
        "bench": "import_time", "repeat": args.repeat,
        "previous_tree": str(args.prev) if "previous" in trees else None,
        "python": platform.python_version(), "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    head = (f"{'statement':24} {'ours s':>7} {'prev s':>7} {'ratio':>6} {'ours cpu':>8} "
            f"{'prev cpu':>8} {'ratio':>6}  {'modules':>9}  loads")
    print(head)
    print("-" * len(head))
    for r in rows:
        o, p = r.get("ours", {}), r.get("previous", {})
        loads = ", ".join(k[6:] for k in ("loads_numba", "loads_sim", "loads_matplotlib")
                          if o.get(k)) or "-"
        nan = float("nan")
        print(f"{r['statement']:24} {o.get('median_s', nan):7.3f} {p.get('median_s', nan):7.3f} "
              f"{r.get('ratio_ours_over_previous', nan):6.2f} {o.get('cpu_median_s', nan):8.3f} "
              f"{p.get('cpu_median_s', nan):8.3f} {r.get('cpu_ratio_ours_over_previous', nan):6.2f}"
              f"  {o.get('n_modules', 0):>4}/{p.get('n_modules', 0):<4}  {loads}")
    print(f"(median of {args.repeat} fresh interpreters each; load average "
          f"{result['load_average_1min']}; wrote {args.out})")
    return result


if __name__ == "__main__":
    main()
