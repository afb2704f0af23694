"""The README's DaISy rows and circle-mission table, written to ``docs/results/readme-extra.json``.

Each number is computed by the same library calls and protocol as the test that holds it:

- ``daisy``: ``tests/test_daisy.py``'s protocol (``docs/benchmarks.md``, "DaISy data"): first
  2/3 identify, last 1/3 validate, means of the estimation part removed, horizon s = 20,
  validation fit (NRMSE %, mean over outputs) from the least-squares initial state; PO-MOESP
  n = 4 on the CD-player arm and PBSID n = 10 on the robot arm.  The data are read from
  ``/work/shared/datasets`` (never copied into the repository); where the folder is absent
  the section is left as it was.  The "best peer" column: SIPPY (``sippy_unipi``; N4SID,
  MOESP, CVA and PARSIM-K at orders 2, 4, 6, 8, 10, ``SS_f = SS_p = 20``) under the same
  protocol, the best stable validation fit; computed when ``sippy_unipi`` is importable
  (``pip install sippy-unipi``), else the recorded section is kept.
- ``other_simulators``: ``tests/test_other_simulators.py``'s logs, made by that module's own
  record functions (imported, not copied): the PVS ``remus100`` transcription's 1500 s log
  (seed 11, 30 dB EIV noise) identified and validated through the CLI (``--train 0.6``,
  ``--score-from 0.6``), its held-out free-run fit; and the ``remus100-prestero`` autopilot
  logs (seeds 3, 4, 5): ``auvsid.identify`` on the first 60 %, its 1 s-ahead (10-step)
  prediction fit over the last 40 %, and the true simulator's replay fit there.
- ``circle``: ``tests/test_missions_circle.py``'s mission (centre (500, 500) m, radius 300 m,
  10 m depth, 700 s at dt = 0.02 s, seed 0), ``mission_metrics`` after t > 500 s.

Run: ``.venv/bin/python bench/readme_results.py [--only SECTION]`` (a few minutes: SIPPY's 40 fits
and the four 1500 s logs);
``tests/test_readme_numbers.py`` then compares the README with the file.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "readme-extra.json"
DATASETS = Path("/work/shared/datasets")

#: DaISy sets: file, number of inputs, estimator (method, order)
DAISY = {"cd_player_arm": ("CD_player_arm.dat", 2, "po-moesp", 4),
         "robot_arm": ("robot_arm.dat", 1, "pbsid", 10)}

#: circle runs: vehicle, current (speed m/s, direction rad) or None, mission keywords
CIRCLE = {"fossen": ("remus100-fossen", None, {"rpm": 1525.0}),
          "fossen_current": ("remus100-fossen", (0.3, 0.7), {"rpm": 1525.0}),
          "prestero": ("remus100-prestero", None, {})}
T_RUN, T_SETTLED = 700.0, 500.0


def daisy_fit(name: str) -> dict | None:
    """Validation fit (%) of the README's estimator on one DaISy set, or None without data."""
    from auvsid.identify.auto import make_estimator
    from auvsid.metrics import fit_percent

    fname, m, method, order = DAISY[name]
    path = DATASETS / name / fname
    if not path.is_file():
        return None
    d = np.loadtxt(path)
    u, y = d[:, :m], d[:, m:]
    n_est = 2 * u.shape[0] // 3
    model = make_estimator(method, order=order, horizon=20).fit(u[:n_est], y[:n_est]).model_
    uv, yv = u[n_est:], y[n_est:]
    x0 = model.estimate_x0(uv, yv)            # least-squares initial state (MATLAB compare)
    fit = float(np.mean(fit_percent(yv, model.simulate(uv, x0=x0))))
    return {"method": method, "order": order, "horizon": 20, "stable": bool(model.is_stable),
            "validation_fit_percent": fit}


SIPPY_METHODS = ("N4SID", "MOESP", "CVA", "PARSIM-K")
ORDERS = (2, 4, 6, 8, 10)


def ls_x0_fit(A, B, C, D, u, y) -> float:
    """Validation fit (%, mean over outputs) of ``x+ = Ax + Bu, y = Cx + Du`` from the
    least-squares initial state (MATLAB ``compare``); ``u, y`` of shape (N, m), (N, l)."""
    from auvsid.metrics import fit_percent

    N, n = u.shape[0], A.shape[0]
    x, y_forced, obs, Ak = np.zeros(n), np.empty_like(y), np.empty((N, y.shape[1], n)), np.eye(n)
    for k in range(N):                       # forced response from x0 = 0 and C A^k
        y_forced[k] = C @ x + D @ u[k]
        x = A @ x + B @ u[k]
        obs[k] = C @ Ak
        Ak = A @ Ak
    O = obs.reshape(-1, n)
    x0 = np.linalg.lstsq(O, (y - y_forced).ravel(), rcond=None)[0]
    return float(np.mean(fit_percent(y, y_forced + (O @ x0).reshape(y.shape))))


def sippy_best(name: str) -> dict | None:
    """SIPPY's best stable validation fit on one DaISy set, or None without SIPPY or data."""
    import warnings

    try:
        from sippy_unipi import system_identification
    except ImportError:
        return None
    fname, m, _, _ = DAISY[name]
    path = DATASETS / name / fname
    if not path.is_file():
        return None
    d = np.loadtxt(path)
    n_est = 2 * d.shape[0] // 3
    mu = d[:n_est].mean(axis=0)               # means of the estimation part removed
    d = d - mu
    u, y = d[:, :m], d[:, m:]
    fits = {}
    for meth in SIPPY_METHODS:
        for n in ORDERS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                s = system_identification(y[:n_est].T, u[:n_est].T, meth, SS_fixed_order=n,
                                          SS_f=20, SS_p=20)
            A, B, C, D = (np.asarray(getattr(s, k), dtype=float) for k in "ABCD")
            stable = bool(np.max(np.abs(np.linalg.eigvals(A))) < 1.0)
            fits[f"{meth}/{n}"] = ls_x0_fit(A, B, C, D, u[n_est:], y[n_est:]) if stable else None
    best = max((k for k in fits if fits[k] is not None), key=fits.get)
    from importlib.metadata import version

    return {"package": f"sippy-unipi {version('sippy-unipi')}",
            "fits": fits, "best": best, "best_fit_percent": fits[best]}


def circle_metrics(key: str) -> dict:
    """``mission_metrics`` after t > 500 s of one 700 s circle run."""
    from auvsid.missions import circle, mission_metrics, run_mission
    from auvsid.sim import Simulator, load_vehicle

    vehicle, current, kw = CIRCLE[key]
    sim = Simulator(load_vehicle(vehicle), dt=0.02, current=current, seed=0)
    log = run_mission(sim, circle(center=(500, 500), radius=300, depth=10, **kw), T_RUN)
    m = mission_metrics(log, t_min=T_SETTLED)
    return {"vehicle": vehicle, "current": current, "mission": kw,
            "rpm": float(log.commands[0, 0]), "t_run_s": T_RUN, "t_min_s": T_SETTLED,
            **{k: float(v) for k, v in m.items()}}


def _other_simulators_module():
    import sys

    tests = str(ROOT / "tests")
    if tests not in sys.path:
        sys.path.insert(0, tests)
    import test_other_simulators

    return test_other_simulators


def pvs_free_run(tmp: Path) -> dict:
    """Held-out free-run fit (%) of the CLI's model on the PVS simulator's log."""
    import contextlib
    import io

    from auvsid.cli import main as cli

    tos = _other_simulators_module()
    t, u, y, _, _ = tos.pvs_log(1500.0, seed=11)
    log = tmp / "pvs.csv"
    tos.write_csv(log, t, u, y)

    def run(argv):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = cli([str(a) for a in argv])
        assert rc == 0, f"auvsid {argv[0]} exited {rc}"
        return json.loads(buf.getvalue())

    ident = run(["identify", log, *tos.IO, "--train", "0.6", "--out", tmp / "id", "--json"])
    val = run(["validate", tmp / "id" / "model.json", log, *tos.IO, "--score-from", "0.6",
               "--out", tmp / "val", "--json"])
    return {"seed": 11, "duration_s": 1500.0, "model": ident["model"]["type"],
            "free_run_fit_percent": val["free_run"]["fit_percent"]}


def prestero_fits(seed: int) -> dict:
    """One Prestero autopilot log: the identified model's 1 s-ahead fit and the true
    simulator's replay fit over the last 40 % (u, v, w, p, q, r)."""
    import warnings

    import auvsid
    from auvsid.metrics import fit_percent
    from auvsid.sim import Simulator

    tos = _other_simulators_module()
    t, u, y, _, eta0 = tos.autopilot_log("remus100-prestero", 1500.0, seed=seed)
    i0 = int(0.6 * len(t))
    model = auvsid.identify(u[:i0], y[:i0], dt=0.1)
    pred = fit_percent(y[i0:], model.predict(u, y, steps=10)[i0:])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # the replay climbs out of the water
        truth = tos.replay_fit(Simulator("remus100-prestero", dt=tos.H), u, y, eta0, i0)
    names = ("u", "v", "w", "p", "q", "r")
    return {"seed": seed, "model": type(model).__name__,
            "free_run_finite": bool(np.all(np.isfinite(model.simulate(u)))),
            "predict_1s_fit_percent": dict(zip(names, map(float, pred), strict=True)),
            "replay_fit_percent": dict(zip(names, map(float, truth), strict=True))}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("daisy", "circle", "other_simulators"),
                    help="refresh one section")
    args = ap.parse_args(argv)
    res = json.loads(OUT.read_text()) if OUT.is_file() else {}
    if args.only in (None, "daisy"):
        fits = {name: daisy_fit(name) for name in DAISY}
        if all(f is not None for f in fits.values()):
            res["daisy"] = fits
        else:
            print(f"DaISy data not found under {DATASETS}: section kept as it was")
        peers = {name: sippy_best(name) for name in DAISY}
        if all(p is not None for p in peers.values()):
            res["daisy_sippy"] = peers
        else:
            print("sippy_unipi or the DaISy data missing: the SIPPY section kept as it was")
    if args.only in (None, "circle"):
        t0 = time.perf_counter()
        res["circle"] = {k: circle_metrics(k) for k in CIRCLE}
        print(f"circle runs: {time.perf_counter() - t0:.0f} s")
    if args.only in (None, "other_simulators"):
        import tempfile

        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            res["other_simulators"] = {"pvs": pvs_free_run(Path(tmp)),
                                       "prestero": [prestero_fits(s) for s in (3, 4, 5)]}
        print(f"other simulators: {time.perf_counter() - t0:.0f} s")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
