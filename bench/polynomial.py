"""ARX, ARMAX, OE and BJ against SIPPY (``sippy_unipi==1.0.1``) on the same data.

For every case the same record is given to auvsid's estimator and to SIPPY's
``system_identification`` (channels x time, as SIPPY takes them); the table gives the largest
absolute difference of the estimated coefficients, the time of each (best of ``--repeat``
runs, same process) and their ratio.  SIPPY's delay ``theta`` is auvsid's ``nk - 1`` (SIPPY
always has one step of delay).

What SIPPY computes, read from its source (``sippy_unipi/arxMIMO.py``, ``armaxMIMO.py``,
``io_optMIMO.py``, ``functionset_OPT.py``):

- ARX (``ARX_mod="LLS"``): least squares by the pseudo-inverse on the rows from the largest
  lag, each output on its own past (MISO per output) - the same estimator as auvsid's
  ``ARX`` (``diagonal=True`` for several outputs);
- ARMAX ``"ILLS"``: iterated extended least squares, the residuals of the previous
  regression standing for e, stopped when the loss stops decreasing - a pseudo-linear
  regression, not the prediction-error optimum (its distance to auvsid's PEM is reported);
- ARMAX, OE, BJ ``"OPT"``: the prediction-error criterion minimised by IPOPT over the
  coefficients and the predicted outputs (multiple shooting, equality constraints met to
  1e-7); the predictor starts at the largest lag with e = 0 before it and, for OE, the model
  output equal to the measured one there - auvsid's ``initial="measured"``, the same
  estimator; for BJ SIPPY also sets the noise-model signal v = y - B/F u to y (not 0) before
  the largest lag, a different initial condition (the distance is reported).

Run: ``.venv/bin/python bench/polynomial.py [--quick]``; prints a table and writes
``bench/results/polynomial.json``.  Needs the ``bench`` extra (``pip install 'auvsid[bench]'``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from _provenance import git_state  # noqa: E402
from auvsid.identify.polynomial import ARMAX, ARX, BJ, OE  # noqa: E402

#: the true systems (powers of q^-1; nk = 1)
A_TRUE = [1.0, -1.5, 0.7]
B_TRUE = [1.0, 0.5]
C_TRUE = [1.0, 0.3]
D_TRUE = [1.0, -0.6]
F_TRUE = [1.0, -0.8]
#: what counts as "the same estimate"
SAME_TOL = 1e-6


def data(n, family, seed, n_inputs=1, noise=0.3):
    """A record of the family's true system driven by white inputs and innovations."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, n_inputs))
    e = noise * rng.normal(size=n)
    b = np.r_[0.0, B_TRUE]
    if family == "ARX":
        y = sum(lfilter(b * (1 + 0.5 * j), A_TRUE, u[:, j]) for j in range(n_inputs))
        y = y + lfilter([1.0], A_TRUE, e)
    elif family == "ARMAX":
        y = sum(lfilter(b * (1 + 0.5 * j), A_TRUE, u[:, j]) for j in range(n_inputs))
        y = y + lfilter(C_TRUE, A_TRUE, e)
    elif family == "OE":
        y = lfilter(b, F_TRUE, u[:, 0]) + e
    else:
        y = lfilter(b, F_TRUE, u[:, 0]) + lfilter(C_TRUE, D_TRUE, e)
    return u, y


def quiet(fn, *a, **k):
    with contextlib.redirect_stdout(io.StringIO()):
        return fn(*a, **k)


def timed(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, best


def sippy_coefficients(model, family, m, na, nb, nf, theta):
    """SIPPY's estimate as auvsid's coefficient layout (one output)."""
    num = [np.asarray(model.NUMERATOR[0][j], float)[theta:theta + nb] for j in range(m)]
    out = {"b": np.concatenate(num)}
    if family in ("ARX", "ARMAX"):
        out["a"] = np.asarray(model.DENOMINATOR[0][0], float)[1:1 + na]
    if family == "ARMAX":
        out["c"] = np.asarray(model.NUMERATOR_H[0][0], float)[1:1 + model.nc[0]]
    if family in ("OE", "BJ"):
        out["f"] = np.asarray(model.DENOMINATOR[0][0], float)[1:1 + nf]
    if family == "BJ":
        out["c"] = np.asarray(model.NUMERATOR_H[0][0], float)[1:1 + model.nc[0]]
        out["d"] = np.asarray(model.DENOMINATOR_H[0][0], float)[1:1 + model.nd[0]]
    return out


def ours_coefficients(model, family):
    out = {"b": model.B[0].ravel()}
    if family in ("ARX", "ARMAX"):
        out["a"] = model.A[1:, 0, 0]
    if family in ("ARMAX", "BJ"):
        out["c"] = model.C[0, 1:]
    if family == "BJ":
        out["d"] = model.D[0, 1:]
    if family in ("OE", "BJ"):
        out["f"] = model.F[0, 0, 1:]
    return out


def case(name, family, sippy_mode, n, m, repeat, same_estimator, seed=0):
    from sippy_unipi import system_identification

    u, y = data(n, family, seed, m)
    na, nb, nc, nd, nf = 2, 2, 1, 1, 1
    if family == "ARX":
        ours = lambda: ARX(na, nb, 1).fit(u, y)  # noqa: E731
        kw = {"ARX_orders": [[na], [[nb] * m], [[0] * m]]}
    elif family == "ARMAX":
        initial = "measured" if sippy_mode == "OPT" else "zero"
        ours = lambda: ARMAX(na, nb, nc, 1, initial=initial).fit(u, y)  # noqa: E731
        kw = {"ARMAX_orders": [[na], [[nb] * m], [nc], [[0] * m]], "ARMAX_mod": sippy_mode}
    elif family == "OE":
        ours = lambda: OE(nb, nf, 1, initial="measured").fit(u, y)  # noqa: E731
        kw = {"OE_orders": [[[nb]], [nf], [[0]]], "OE_mod": sippy_mode}
    else:
        ours = lambda: BJ(nb, nc, nd, nf, 1, initial="measured").fit(u, y)  # noqa: E731
        kw = {"BJ_orders": [[[nb]], [nc], [nd], [nf], [[0]]]}
    ours()  # compile the numba kernels outside the timing
    est, t_ours = timed(ours, repeat)
    sippy = lambda: quiet(system_identification, y[None, :], u.T, family, **kw)  # noqa: E731
    sippy()  # SIPPY's first call imports python-control and casadi: outside the timing
    ref, t_sippy = timed(sippy, repeat)
    a = ours_coefficients(est.model_, family)
    b = sippy_coefficients(ref, family, m, na if family in ("ARX", "ARMAX") else 0, nb,
                           nf if family in ("OE", "BJ") else 0, 0)
    if any(a[k].shape != b[k].shape for k in a):
        raise RuntimeError(f"{name}: coefficient layouts differ: "
                           f"{ {k: (a[k].shape, b[k].shape) for k in a} }")
    dist = max(float(np.max(np.abs(a[k] - b[k]))) for k in a)
    return {"case": name, "family": family, "sippy_mode": sippy_mode, "n_samples": n,
            "n_inputs": m, "same_estimator": same_estimator,
            "max_abs_coefficient_difference": dist,
            "equal_to_1e-6": bool(dist <= SAME_TOL) if same_estimator else None,
            "t_auvsid_s": t_ours, "t_sippy_s": t_sippy, "speedup": t_sippy / t_ours,
            "auvsid": {k: v.tolist() for k, v in a.items()},
            "sippy": {k: v.tolist() for k, v in b.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter records")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "polynomial.json"))
    args = ap.parse_args(argv)
    try:
        import sippy_unipi
    except ImportError:  # make bench runs every bench: this one needs its peer
        print("bench/polynomial.py: SIPPY is not installed (pip install 'auvsid[bench]'); "
              f"nothing measured, {args.out} left as it is")
        return

    n_ls, n_opt = (2000, 600) if args.quick else (20000, 2000)
    cases = [
        ("ARX SISO", "ARX", "LLS", n_ls, 1, True),
        ("ARX MISO (2 inputs)", "ARX", "LLS", n_ls, 2, True),
        ("ARMAX ILLS vs PEM", "ARMAX", "ILLS", n_ls, 1, False),
        ("ARMAX OPT", "ARMAX", "OPT", n_opt, 1, True),
        ("ARMAX OPT MISO (2 inputs)", "ARMAX", "OPT", n_opt, 2, True),
        ("OE OPT", "OE", "OPT", n_opt, 1, True),
        ("BJ OPT (v before k0: SIPPY y, auvsid 0)", "BJ", "OPT", n_opt, 1, False),
    ]
    rows = []
    print(f"{'case':42s} {'N':>6s} {'max |Δθ|':>10s} {'same?':>6s} {'auvsid s':>9s} "
          f"{'SIPPY s':>9s} {'ratio':>7s}")
    for name, fam, mode, n, m, same in cases:
        r = case(name, fam, mode, n, m, args.repeat if fam != "BJ" else 1, same)
        rows.append(r)
        flag = {True: "yes", False: "NO", None: "n/a"}[r["equal_to_1e-6"]]
        print(f"{name:42s} {n:6d} {r['max_abs_coefficient_difference']:10.2e} {flag:>6s} "
              f"{r['t_auvsid_s']:9.4f} {r['t_sippy_s']:9.4f} {r['speedup']:7.1f}")
    out = {"benchmark": "polynomial", "quick": args.quick, "same_tol": SAME_TOL,
           "truth": {"A": A_TRUE, "B": B_TRUE, "C": C_TRUE, "D": D_TRUE, "F": F_TRUE,
                     "nk": 1},
           "cases": rows,
           "config": {"python": platform.python_version(), "numpy": np.__version__,
                      "sippy_unipi": getattr(sippy_unipi, "__version__", "1.0.1"),
                      "machine": platform.machine(), **git_state(ROOT)}}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
