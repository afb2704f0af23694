"""The simulator reproduces the previous release's logs bit for bit.

The reference logs in ``tests/fixtures/logs/`` were written by the release before the
physics kernels, the vehicle loader and the mission loop were split into named steps
(``tests/fixtures/logs/make_reference_logs.py`` says how). Each case is rerun here and every
column compared with ``np.array_equal``: both vehicles, RK4 and Euler, with and without
current, process and errors-in-variables noise, a batch run, a circle and a lawnmower
mission with operator overrides and faults, a live session, and the identification records
of the experiments; once with the compiled kernels and once with the NumPy fallback.

Bit identity holds under the OpenBLAS kernel that wrote the fixtures (``BLAS_KERNEL``, the
one this project's machines pick). Under another kernel (``OPENBLAS_CORETYPE=Sandybridge``,
as ``make test-portable`` runs) the experiment records' noise scaling goes through BLAS
reductions whose rounding differs in the last bit, so there every column must agree to a
relative 1e-12 instead.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "logs"
sys.path.insert(0, str(FIXTURES))
import make_reference_logs as ref  # noqa: E402

sys.path.remove(str(FIXTURES))

CASES = sorted(ref.CASES)
#: the cases rerun with the NumPy fallback (docs/theory/auv-model.md record needs 500 s of
#: simulation)
FALLBACK_CASES = [c for c in CASES if c != "record_remus"]


#: the OpenBLAS kernel (threadpoolctl's "architecture") under which the fixtures were written
BLAS_KERNEL = "Haswell"


def _blas_kernel() -> str | None:
    from threadpoolctl import threadpool_info

    return next((i.get("architecture") for i in threadpool_info()
                 if i.get("internal_api") == "openblas"), None)


def _close(a, b) -> bool:
    """Equal up to a relative 1e-12 (numbers, or lists/dicts of them; NaN equals NaN)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, str) or isinstance(b, str) or a is None or b is None:
        return a == b
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-12, atol=0, equal_nan=True))


def _compare(name: str, got: dict[str, np.ndarray]) -> list[str]:
    want = np.load(FIXTURES / f"{name}.npz")
    exact = _blas_kernel() in (BLAS_KERNEL, None)
    bad = []
    if sorted(got) != sorted(want.files):
        bad.append(f"{name}: columns {sorted(got)} != {sorted(want.files)}")
    for c in want.files:
        if c == "__meta__":
            g, w = json.loads(str(got[c])), json.loads(str(want[c]))
            if g != w and (exact or not _close(g, w)):
                bad.append(f"{name}: meta differs")
        elif c in got and not np.array_equal(got[c], want[c]) and (
                exact or not _close(got[c], want[c])):
            diff = np.nanmax(np.abs(np.asarray(got[c]) - want[c])) if got[c].shape == \
                want[c].shape else "shape"
            bad.append(f"{name}.{c}: differs (max |diff| {diff})")
    return bad


@pytest.mark.parametrize("name", CASES)
def test_log_is_bit_identical_to_previous_release(name):
    got = ref.log_arrays(ref.CASES[name](), ref.KEEP_ROWS.get(name))
    assert _compare(name, got) == []


def test_numpy_fallback_is_bit_identical_to_previous_release():
    code = (
        "import sys, json\n"
        f"sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})\n"
        "import test_sim_bitidentical as t, auvsid._numba as n\n"
        "assert not n.HAVE_NUMBA\n"
        "bad = []\n"
        f"for name in {FALLBACK_CASES!r}:\n"
        "    bad += t._compare(name, t.ref.log_arrays(t.ref.CASES[name]()))\n"
        "print(json.dumps(bad))\n"
    )
    env = {**os.environ, "AUVSID_DISABLE_NUMBA": "1"}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=900, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    assert json.loads(res.stdout.strip().splitlines()[-1]) == []
