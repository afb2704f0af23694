"""Refresh the result files the README's numbers are checked against.

``tests/test_readme_numbers.py`` compares the README's measured numbers with files the code
writes.  The reproduction's numbers live in ``docs/results/``: this script reruns the
reproduction exactly as ``make demo`` does (``auvsid reproduce --quick``, seed 0) and, with
``--full``, as ``auvsid reproduce`` does, and copies each ``metrics.json`` there.  The
benchmarks write their own files to ``bench/results/`` (``make bench``).

Run: ``.venv/bin/python scripts/update_results.py [--full]``; then update the README where
``tests/test_readme_numbers.py`` reports a difference.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from auvsid.experiments.reproduce import reproduce

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def run(quick: bool, target: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        metrics = reproduce(tmp, quick=quick, seed=0, progress=print)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(Path(tmp) / "metrics.json", target)
    print(f"wrote {target} (targets met: {metrics['targets_met']})")
    return metrics


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="also the full reproduction (~3 min)")
    ap.add_argument("--skip-quick", action="store_true", help="only the full reproduction")
    args = ap.parse_args(argv)
    if not args.skip_quick:
        run(True, RESULTS / "demo-metrics.json")
    if args.full:
        run(False, RESULTS / "reproduce-metrics.json")


if __name__ == "__main__":
    main()
