"""Write the example log shipped with the package: ``src/auvsid/data/example_remus.csv``.

A 600 s open-loop REMUS 100 record at 10 Hz from the project's simulator
(:func:`auvsid.experiments.data.open_loop_record`, sums-of-sinusoids commands of Case 1) with
the errors-in-variables noise of Case 2 (:func:`auvsid.experiments.case2.default_noise`).
Columns ``t, n_cmd, delta_r_cmd, delta_s_cmd, u, v, w, p, q, r`` in s, rpm, rad, rad, m/s,
m/s, m/s, rad/s, rad/s, rad/s: the measured commands and the measured body velocities.
Values are written with 9 significant digits (far below the 30 dB noise) to keep the file
under 1 MB.

Usage: ``python scripts/make_example_log.py [OUT.csv] [--seed N] [--duration S]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import auvsid.experiments.case2
from auvsid.experiments.data import open_loop_record

COLUMNS = ("t", "n_cmd", "delta_r_cmd", "delta_s_cmd", "u", "v", "w", "p", "q", "r")
UNITS = ("s", "rpm", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "src" / "auvsid" / "data" \
    / "example_remus.csv"


def make(out: Path = DEFAULT_OUT, *, seed: int = 7, duration: float = 600.0) -> Path:
    """Simulate the record and write it as CSV; returns the path."""
    rec = open_loop_record(duration=duration, noise=auvsid.experiments.case2.default_noise(),
                           seed=seed)
    data = np.column_stack([rec.t, rec.u, rec.y])  # (N, 10): t, commands, velocities
    meta = {"source": "auvsid scripts/make_example_log.py", "vehicle": rec.meta["vehicle"],
            "seed": seed, "duration": duration, "dt": rec.dt,
            "noise": "auvsid.experiments.case2.default_noise()",
            "signals": "measured commands (n rpm, delta rad) and measured body velocities"}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", encoding="utf-8", newline="\n") as fh:
        fh.write("# auvsid example log\n")
        fh.write("# meta: " + json.dumps(meta, sort_keys=True) + "\n")
        fh.write("# units: " + ",".join(UNITS) + "\n")
        fh.write(",".join(COLUMNS) + "\n")
        np.savetxt(fh, data, fmt="%.9g", delimiter=",")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(DEFAULT_OUT))
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--duration", type=float, default=600.0)
    a = ap.parse_args()
    path = make(Path(a.out), seed=a.seed, duration=a.duration)
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
