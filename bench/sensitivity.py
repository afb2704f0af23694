"""Exact forward sensitivities of the simulator against a forward-difference Jacobian.

The same 30-minute log at 10 Hz of the REMUS 100 (Fossen's file; random piecewise-constant
rudder, stern-plane and propeller commands that reach the limits), integrated by RK4 with the
command held over ``SUBSTEPS`` steps of the simulator's default 0.02 s, differentiated along
k = 35 directions: 22 vehicle-file coefficients (added mass, linear damping and its speed
fade, thrust and torque coefficients, hull drag, cross-flow drag, fin lift slopes, actuator
lags) through :func:`auvsid.sim.sensitivity.parameter_directions`, 11 initial states (the
velocities, the attitude and the two fin states) and the two components of a constant
current. Two routes to the same (n, nx, k) Jacobian of the logged states:

- ``exact``: :func:`auvsid.sim.sensitivity.simulate_sensitivity`, one run;
- ``fd``: forward differences, k + 1 runs of :func:`auvsid.sim.integrate.simulate` (the base
  run and one per direction, relative step 1e-6), the baseline a calibration with
  ``jacobian="fd"`` pays per Jacobian.

Both are timed in the same process, alternating, best of ``--repeat`` (the machine is
shared); the ratio is of those times. The JSON also keeps the largest difference between the
two Jacobians relative to the largest entry (forward differences are first-order accurate,
so this is their error, not the exact route's: the tests check the exact sensitivities
against central differences, to 2e-6 of the largest entry).

Where the exact route's time goes, per RK4 stage (``stage_ns``: the three runs' times over
their 4 n_steps stages) and per piece of the stage's local Jacobian (``piece_ns``: each
term's Jacobian kernel of :mod:`auvsid.sim.sensitivity` called in a compiled loop on one state
of the log, with the right-hand side's values for scale, ``piece_over_rhs`` each over one
simulator stage); ``framework_k1_ns`` is the rest of a one-direction stage (the composition
with M^-1 and dz/dx, the lane lists and passes, the RK4 lane updates). With the stage's
fixed cost c_1 (``exact_k1``) and its cost per further direction c_d, the ratio at k
directions is (k + 1) c_run / (c_1 + (k - 1) c_d); ``k_for_target_ratio`` is the smallest k
at which that model reaches ``target_ratio`` (None where c_run <= target c_d).

Run: ``.venv/bin/python bench/sensitivity.py [--repeat 3] [--minutes 30]``; prints a table
and writes ``bench/results/sensitivity.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from _provenance import git_state  # noqa: E402
from auvsid import _numba  # noqa: E402
from auvsid.sim import sensitivity as sens  # noqa: E402
from auvsid.sim.coefficients import coefficient_values  # noqa: E402
from auvsid.sim.integrate import RK4, simulate  # noqa: E402
from auvsid.sim.layout import Ix  # noqa: E402
from auvsid.sim.params import load_vehicle  # noqa: E402
from auvsid.sim.sensitivity import parameter_directions, simulate_sensitivity  # noqa: E402

VEHICLE = "remus100-fossen"
RATE_HZ = 10.0
SUBSTEPS = 5  # 0.1 s / 5 = 0.02 s, the simulator's default step
TARGET_RATIO = 10.0
NAMES = ([f"added_mass.diagonal[{i}]" for i in range(6)]
         + [f"damping.linear[{i}]" for i in range(6)]
         + ["damping.speed_fade[0]", "damping.speed_fade[1]",
            "actuators.n.map.K_T0", "actuators.n.map.K_Q0", "lift_drag.C_d",
            "cross_flow.C_d2D", "actuators.delta_r.C_L_delta", "actuators.delta_s.C_L_delta",
            "actuators.delta_r.time_constant_s", "actuators.delta_s.time_constant_s"])
X0_ROWS = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 14]  # phi theta psi, u..r, delta_r, delta_s
CURRENT = np.array([0.1, -0.05])  # (c_N, c_E), m/s
FD_STEP = 1e-6


def commands(n: int, seed: int = 0) -> np.ndarray:
    """Piecewise-constant commands (n, 3): rpm, rudder, stern plane; held 5-20 s each."""
    rng = np.random.default_rng(seed)
    cmds = np.empty((n, 3))
    k = 0
    while k < n:
        m = int(rng.integers(50, 200))
        cmds[k:k + m, 0] = rng.uniform(900.0, 1700.0)  # over 1525: saturates
        cmds[k:k + m, 1] = rng.uniform(-0.35, 0.35)  # over 0.26 rad: saturates
        cmds[k:k + m, 2] = rng.uniform(-0.3, 0.3) * 0.5
        k += m
    return cmds


def directions(vehicle):
    """dp (n_p, k), dx0 (nx, k), dcurrent (2, k): coefficients (relative), states, current."""
    theta = coefficient_values(vehicle, NAMES)
    dpc = parameter_directions(vehicle, NAMES) * theta
    k = len(NAMES) + len(X0_ROWS) + 2
    nx = 12 + vehicle.n_act
    dp = np.zeros((vehicle.params.size, k))
    dp[:, :len(NAMES)] = dpc
    dx0 = np.zeros((nx, k))
    for j, i in enumerate(X0_ROWS):
        dx0[i, len(NAMES) + j] = 1.0
    dcur = np.zeros((2, k))
    dcur[0, -2] = 1.0
    dcur[1, -1] = 1.0
    return dp, dx0, dcur


def fd_jacobian(p, dp, x0, dx0, dcur, cmds_rep, cur_of, sub, h, step=FD_STEP):
    """Forward differences: k + 1 runs of integrate.simulate; (n, nx, k)."""
    N, na = cmds_rep.shape
    eta = np.empty((N, 6))
    nu = np.empty((N, 6))
    ua = np.empty((N, na))
    taud = np.zeros((N, 6))

    def run(pp, xx0, cur):
        simulate(pp, RK4, h, xx0, cmds_rep, cur, taud, eta, nu, ua)
        return np.hstack([eta[::sub], nu[::sub], ua[::sub]])

    base = run(p, x0, cur_of(np.zeros(2)))
    k = dp.shape[1]
    J = np.empty(base.shape + (k,))
    for j in range(k):
        J[:, :, j] = (run(p + step * dp[:, j], x0 + step * dx0[:, j],
                          cur_of(step * dcur[:, j])) - base) / step
    return base, J


# ------------------------------------------------------------------ per-piece stage costs
# Each loop calls one inlined kernel of auvsid.sim.sensitivity R times on the same inputs,
# nudging one input by 1e-15 per call so the compiler cannot hoist the call out of the loop.


@_numba.njit(cache=False)
def _loop_values(R, p, x, cmd, vc, bc, td, xdot, work):
    s = 0.0
    for _ in range(R):
        x[6] += 1e-15
        sph, cph = math.sin(x[3]), math.cos(x[3])
        sth, cth = math.sin(x[4]), math.cos(x[4])
        sps, cps = math.sin(x[5]), math.cos(x[5])
        sens._deriv_values(p, x, cmd, vc, bc, td, xdot, work, sph, cph, sth, cth, sps, cps)
        s += xdot[7]
    return s


@_numba.njit(cache=False)
def _loop_actuators(R, p, x, nr, U, A, Fp, amap, gv, tix, tdT, tdQ):
    s = 0.0
    for _ in range(R):
        nr[0] += 1e-15
        sens._jac_actuators(p, x, nr, U, A, Fp, amap, gv, tix, tdT, tdQ)
        s += A[0, 0]
    return s


@_numba.njit(cache=False)
def _loop_coriolis(R, p, nr, erb, ema, A, Fp, P):
    s = 0.0
    for _ in range(R):
        nr[0] += 1e-15
        sens._jac_m2c(p, Ix.MRB, nr, False, erb, A, Fp, P)
        sens._jac_m2c(p, Ix.MA, nr, True, ema, A, Fp, P)
        s += A[0, 0]
    return s


@_numba.njit(cache=False)
def _loop_hydro(R, p, nr, Ur, A, Fp, amap, gUr):
    s = 0.0
    for _ in range(R):
        nr[0] += 1e-15
        sens._jac_hydro(p, nr, Ur, A, Fp, amap, gUr)
        s += A[0, 0]
    return s


@_numba.njit(cache=False)
def _loop_restoring(R, p, x, A, Fp, amap):
    s = 0.0
    for _ in range(R):
        x[3] += 1e-15
        sens._jac_restoring(p, math.sin(x[3]), math.cos(x[3]), math.sin(x[4]),
                            math.cos(x[4]), A, Fp, amap)
        s += A[0, 7]
    return s


@_numba.njit(cache=False)
def _loop_kinematics(R, x, K):
    s = 0.0
    for _ in range(R):
        x[3] += 1e-15
        sens._kin_jacobian(math.sin(x[3]), math.cos(x[3]), math.sin(x[4]), math.cos(x[4]),
                           math.sin(x[5]), math.cos(x[5]), x, K)
        s += K[0, 0]
    return s


def stage_pieces(p, dp, x, cmd, current, repeat, R=200_000) -> dict:
    """ns per call of the right-hand side's values and of each term's local Jacobian at the
    state x (nx,) with the command cmd and the bench's directions dp (best of ``repeat``)."""
    rows = np.flatnonzero(np.any(dp != 0.0, axis=1))
    amap = np.full(p.shape[0], -1, dtype=np.int64)
    amap[rows] = np.arange(rows.size)
    erb, ema = (sens._entries(amap, off) for off in (Ix.MRB, Ix.MA))
    nx = x.shape[0]
    vc, bc = float(np.hypot(current[0], current[1])), float(np.arctan2(current[1], current[0]))
    work = np.zeros(18)
    xdot = np.zeros(nx)
    td = np.zeros(6)
    _loop_values(1, p, x.copy(), cmd, vc, bc, td, xdot, work)  # work[0:6]: nu_r at x
    nr = work.copy()
    Ur = float(np.sqrt(nr[0] ** 2 + nr[1] ** 2 + nr[2] ** 2))
    U = float(np.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2))
    A = np.zeros((6, 9 + nx - 12))
    Fp = np.zeros((6, max(rows.size, 1)))
    e = np.zeros
    loops = {
        "rhs_values": lambda n: _loop_values(n, p, x.copy(), cmd, vc, bc, td, xdot, e(18)),
        "actuators": lambda n: _loop_actuators(n, p, x, nr.copy(), U, A, Fp, amap, e(6),
                                               e(16, dtype=np.int64), e(16), e(16)),
        "coriolis_rigid_and_added": lambda n: _loop_coriolis(n, p, nr.copy(), erb, ema, A, Fp,
                                                             e((6, 6))),
        "damping_lift_crossflow": lambda n: _loop_hydro(n, p, nr.copy(), Ur, A, Fp, amap, e(6)),
        "restoring": lambda n: _loop_restoring(n, p, x.copy(), A, Fp, amap),
        "kinematics": lambda n: _loop_kinematics(n, x.copy(), e((6, 9))),
    }
    out = {}
    for name, f in loops.items():
        f(10)
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            f(R)
            best = min(best, time.perf_counter() - t0)
        out[name] = best / R * 1e9
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "sensitivity.json"))
    args = ap.parse_args(argv)

    v = load_vehicle(VEHICLE)
    p = v.params
    n = int(round(args.minutes * 60.0 * RATE_HZ))
    h = 1.0 / RATE_HZ
    cmds = commands(n)
    x0 = np.zeros(12 + v.n_act)
    x0[6] = 1.5
    x0[12] = 1200.0
    dp, dx0, dcur = directions(v)
    k = dp.shape[1]
    cmds_rep = np.ascontiguousarray(np.repeat(cmds, SUBSTEPS, axis=0))

    def cur_of(delta):
        c = CURRENT + delta
        return np.tile([np.hypot(c[0], c[1]), np.arctan2(c[1], c[0])], (cmds_rep.shape[0], 1))

    # compile / warm both routes on a short log
    simulate_sensitivity(p, dp, x0, dx0, cmds[:20], h, current=CURRENT, dcurrent=dcur,
                         substeps=SUBSTEPS)
    fd_jacobian(p, dp[:, :1], x0, dx0[:, :1], dcur[:, :1], cmds_rep[:100],
                lambda d: cur_of(d)[:100], SUBSTEPS, h / SUBSTEPS)

    t_exact, t_fd = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        X, S = simulate_sensitivity(p, dp, x0, dx0, cmds, h, current=CURRENT, dcurrent=dcur,
                                    substeps=SUBSTEPS)
        t_exact.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        base, J = fd_jacobian(p, dp, x0, dx0, dcur, cmds_rep, cur_of, SUBSTEPS, h / SUBSTEPS)
        t_fd.append(time.perf_counter() - t0)
    # the fixed (per-stage Jacobian) cost: one direction only
    t_one_dir = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        simulate_sensitivity(p, dp[:, :1], x0, dx0[:, :1], cmds, h, current=CURRENT,
                             dcurrent=dcur[:, :1], substeps=SUBSTEPS)
        t_one_dir.append(time.perf_counter() - t0)
    same_values = bool(np.array_equal(X, base))
    fd_diff = float(np.max(np.abs(S - J)) / np.max(np.abs(S)))
    del S, J
    # one plain run for scale (the cost of the value alone)
    N = cmds_rep.shape[0]
    eta, nu, ua = np.empty((N, 6)), np.empty((N, 6)), np.empty((N, v.n_act))
    t_one = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        simulate(p, RK4, h / SUBSTEPS, x0, cmds_rep, cur_of(np.zeros(2)), np.zeros((N, 6)),
                 eta, nu, ua)
        t_one.append(time.perf_counter() - t0)
    te, tf, t1 = min(t_exact), min(t_fd), min(t_one)
    n_stages = 4 * N
    mid = n // 2
    pieces = (stage_pieces(p, dp, np.ascontiguousarray(X[mid]), np.ascontiguousarray(cmds[mid]),
                           CURRENT, args.repeat) if _numba.HAVE_NUMBA else None)
    rhs_ns = t1 / n_stages * 1e9
    stage_ns = {"one_run": rhs_ns, "exact_k1": min(t_one_dir) / n_stages * 1e9,
                "exact_per_direction": (te - min(t_one_dir)) / (k - 1) / n_stages * 1e9,
                "exact": te / n_stages * 1e9}
    c1, cd = stage_ns["exact_k1"], stage_ns["exact_per_direction"]
    k_target = (int(math.ceil((TARGET_RATIO * (c1 - cd) - rhs_ns) / (rhs_ns - TARGET_RATIO * cd)))
                if rhs_ns > TARGET_RATIO * cd else None)
    result = {
        "config": {
            "vehicle": VEHICLE, "minutes": args.minutes, "rate_hz": RATE_HZ,
            "substeps": SUBSTEPS, "step_s": h / SUBSTEPS, "n_rows": n, "n_steps": N,
            "k": k, "k_coefficients": len(NAMES), "k_initial_state": len(X0_ROWS),
            "k_current": 2, "coefficients": NAMES, "fd_step": FD_STEP,
            "repeat": args.repeat, "cores": os.cpu_count(), "python": platform.python_version(),
            "machine": platform.machine(), **git_state(ROOT),
        },
        "exact_s": te,
        "fd_s": tf,
        "one_run_s": t1,
        "ratio_fd_over_exact": tf / te,
        "exact_over_one_run": te / t1,
        "exact_k1_s": min(t_one_dir),
        "exact_per_direction_s": (te - min(t_one_dir)) / (k - 1),
        "fd_per_direction_s": tf / (k + 1),
        "target_ratio": TARGET_RATIO,
        "meets_target": bool(tf / te >= TARGET_RATIO),
        "values_bitwise_simulate": same_values,
        "fd_minus_exact_rel": fd_diff,
        "all_exact_s": t_exact,
        "all_fd_s": t_fd,
        "stage_ns": stage_ns,
        "piece_ns": pieces,
        "piece_over_rhs": (None if pieces is None
                           else {key: val / rhs_ns for key, val in pieces.items()}),
        "k_for_target_ratio": k_target,
        "framework_k1_ns": (None if pieces is None else
                            stage_ns["exact_k1"] - rhs_ns
                            - sum(val for key, val in pieces.items() if key != "rhs_values")),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"REMUS 100, {args.minutes:g} min at {RATE_HZ:g} Hz, RK4 step {h / SUBSTEPS:g} s, "
          f"k = {k} directions")
    print(f"{'route':<34}{'time (s)':>10}")
    print(f"{'one run of simulate':<34}{t1:>10.3f}")
    print(f"{'exact sensitivities (1 run)':<34}{te:>10.3f}")
    print(f"{'exact, one direction':<34}{min(t_one_dir):>10.3f}")
    print(f"{'forward differences (k+1 runs)':<34}{tf:>10.3f}")
    print(f"{'ratio fd / exact':<34}{tf / te:>10.2f}   (target >= {TARGET_RATIO:g})")
    print(f"values bitwise simulate: {same_values}; |fd - exact| / max|exact| = {fd_diff:.2e}")
    print("per RK4 stage (ns): " + ", ".join(f"{key} {val:.0f}" for key, val in stage_ns.items()))
    if pieces is not None:
        print("per piece (ns; / one simulator stage): " + ", ".join(
            f"{key} {val:.0f} ({val / rhs_ns:.2f})" for key, val in pieces.items())
            + f"; framework at k = 1: {result['framework_k1_ns']:.0f}")
    print(f"the ratio reaches {TARGET_RATIO:g} at k >= {k_target} directions (stage cost model)")
    return result


if __name__ == "__main__":
    main()
