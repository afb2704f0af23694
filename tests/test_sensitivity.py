"""Exact forward sensitivities of the simulator (auvsid.sim.sensitivity).

Two independent routes: the values against :func:`auvsid.sim.integrate.simulate` (bitwise),
the sensitivities against central differences of ``simulate`` along the same directions
(parameters through the loader, initial state, current), on manoeuvres whose fins and
propeller run into their limits.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from auvsid._numba import HAVE_NUMBA
from auvsid._validation import InputError
from auvsid.sim.integrate import EULER, RK4, simulate
from auvsid.sim.layout import A_HI, NP, Ix
from auvsid.sim.params import load_vehicle
from auvsid.sim.sensitivity import (
    parameter_directions,
    simulate_sensitivity,
    structure_mask,
)
from vehicle_variants import quadratic_thruster_vehicle

H = 0.1  # command interval (s)
SUB = 4  # integrator steps per command (h = 0.025 s)


@functools.lru_cache(maxsize=None)
def _vehicle(name):
    return load_vehicle(name)


def _manoeuvre(name, n=250):
    """Commands (n, n_act) and x0 of a 25 s run that saturates fins and propeller."""
    v = _vehicle(name)
    na = v.n_act
    t = np.arange(n) * H
    cmds = np.zeros((n, na))
    x0 = np.zeros(12 + na)
    if name.startswith("bluerov"):
        for a in range(na):
            cmds[:, a] = 1500.0 + 450.0 * np.sin(2 * np.pi * t / (5.0 + a))  # beyond 1100-1900
        x0[12:] = 1500.0
        x0[6] = 0.2
    else:
        cmds[:, 0] = 1300.0 + 400.0 * (t > 12.0)  # 1700 rpm: over the propeller's limit
        for a in range(1, na):
            cmds[:, a] = 0.4 * np.sign(np.sin(2 * np.pi * t / (7.0 + 2.0 * a))) * (t > 1.0)
        x0[6] = 1.4
        x0[12] = 1300.0
        x0[4] = 0.05
    return cmds, x0


def _simulate(p, x0, cmds, current, method=RK4, sub=SUB):
    """integrate.simulate with the commands held over ``sub`` steps, rows at the commands."""
    n, na = cmds.shape
    N = n * sub
    c = np.repeat(cmds, sub, axis=0)
    cur = np.tile([np.hypot(*current), np.arctan2(current[1], current[0])], (N, 1))
    eta, nu, ua = np.empty((N, 6)), np.empty((N, 6)), np.empty((N, na))
    simulate(p, method, H / sub, x0, c, cur, np.zeros((N, 6)), eta, nu, ua)
    return np.hstack([eta, nu, ua])[::sub]


def _fd(p, dp, x0, dx0, cmds, current, dcur, eps=1e-6, method=RK4):
    """Central differences of ``simulate`` along each column, (n, nx, k) (truncation error
    O(eps^2): 1e-6 keeps it below 1e-7 on these runs, rounding near 1e-9)."""
    out = []
    for j in range(dp.shape[1]):
        plus = _simulate(p + eps * dp[:, j], x0 + eps * dx0[:, j], cmds,
                         current + eps * dcur[:, j], method)
        minus = _simulate(p - eps * dp[:, j], x0 - eps * dx0[:, j], cmds,
                          current - eps * dcur[:, j], method)
        out.append((plus - minus) / (2 * eps))
    return np.stack(out, axis=-1)


def _rel_err(S, fd, X):
    """Per direction: max |S - fd| over the run in units of each state's range, relative to
    the largest such |fd| (states of different units weighed by their ranges)."""
    scale = np.ptp(X, axis=0) + np.max(np.abs(X), axis=0) + 1e-3
    a = np.abs(S - fd) / scale[None, :, None]
    b = np.abs(fd) / scale[None, :, None]
    return a.max(axis=(0, 1)) / b.max(axis=(0, 1))


CURRENT = np.array([0.15, -0.1])

requires_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="compiled kernels (numba) needed "
                                    "for runs of this length")


@requires_numba
@pytest.mark.parametrize("name", ["remus100-fossen", "remus100-prestero", "torpedo-fossen",
                                  "bluerov2-heavy"])
def test_values_bitwise_simulate(name):
    v = _vehicle(name)
    cmds, x0 = _manoeuvre(name)
    dx0 = np.zeros((x0.size, 1))
    dx0[6, 0] = 1.0
    X, S = simulate_sensitivity(v.params, None, x0, dx0, cmds, H, current=CURRENT,
                                substeps=SUB)
    ref = _simulate(v.params, x0, cmds, CURRENT)
    np.testing.assert_array_equal(X, ref)
    assert S.shape == (cmds.shape[0], x0.size, 1)
    # the manoeuvre saturates: the applied values sit on their limits for a while
    p = v.params
    hi = np.array([p[int(p[NP + a]) + A_HI] for a in range(v.n_act)])
    assert np.any(X[:, 12:] == hi)


REMUS_NAMES = ["damping.linear[5]", "added_mass.diagonal[1]", "actuators.delta_r.C_L_delta",
               "actuators.n.map.K_T0", "actuators.delta_r.time_constant_s",
               "actuators.n.time_constant_s", "lift_drag.C_d", "cross_flow.C_d2D",
               "damping.speed_fade[0]", "rigid_body.inertia[2]", "rigid_body.r_g[2]"]
X0_ROWS = [4, 5, 6, 7, 11, 12, 13]


def _remus_directions(names=REMUS_NAMES, x0_rows=X0_ROWS, cur=True):
    v = _vehicle("remus100-fossen")
    from auvsid.sim.coefficients import coefficient_values

    theta = coefficient_values(v, names)
    dp = parameter_directions(v, names) * theta  # relative directions
    k = dp.shape[1] + len(x0_rows) + (2 if cur else 0)
    nx = 12 + v.n_act
    DP = np.zeros((v.params.size, k))
    DP[:, :dp.shape[1]] = dp
    DX = np.zeros((nx, k))
    for j, i in enumerate(x0_rows):
        DX[i, dp.shape[1] + j] = 1.0
    DC = np.zeros((2, k))
    if cur:
        DC[0, -2] = 1.0
        DC[1, -1] = 1.0
    return v, DP, DX, DC


@requires_numba
@pytest.mark.parametrize("method", [RK4, EULER])
def test_sensitivities_match_central_differences(method):
    v, DP, DX, DC = _remus_directions()
    cmds, x0 = _manoeuvre("remus100-fossen")
    X, S = simulate_sensitivity(v.params, DP, x0, DX, cmds, H, current=CURRENT, dcurrent=DC,
                                substeps=SUB, method=method)
    fd = _fd(v.params, DP, x0, DX, cmds, CURRENT, DC, method=method)
    err = _rel_err(S, fd, X)
    assert np.all(err < 2e-6), err
    # every direction moves the states (the directions are excited), none is trivially zero
    assert np.all(np.max(np.abs(S), axis=(0, 1)) > 1e-6)
    # on a clipped actuator the applied value's derivative is zero (limits are not moved)
    p = v.params
    hi = p[int(p[NP + 0]) + A_HI]
    on = X[:, 12] == hi
    assert on.sum() > 10
    np.testing.assert_array_equal(S[on, 12, :], 0.0)


@requires_numba
@pytest.mark.parametrize("name, names", [
    ("remus100-prestero", ["hydrodynamics.N_r|r|", "hydrodynamics.Y_uv", "added_mass.N_rdot",
                           "actuators.delta_r.coefficients.N", "actuators.n.map.thrust_N",
                           "rigid_body.buoyancy"]),
    ("torpedo-fossen", ["actuators.delta_top.C_L_delta", "damping.linear[4]",
                        "actuators.delta_port.area", "added_mass.diagonal[5]"]),
    ("bluerov2-heavy", ["actuators.t1.map.thrust_N[30]", "actuators.t5.map.thrust_N[5]",
                        "hydrodynamics.N_r|r|", "damping.linear[2]", "rigid_body.weight",
                        "actuators.t1.time_constant_s"]),
])
def test_other_vehicles_match_central_differences(name, names):
    v = _vehicle(name)
    from auvsid.sim.coefficients import coefficient_values

    dp = parameter_directions(v, names) * coefficient_values(v, names)
    cmds, x0 = _manoeuvre(name, n=150)
    k = dp.shape[1] + 1
    DP = np.hstack([dp, np.zeros((v.params.size, 1))])
    DX = np.zeros((x0.size, k))
    DX[10, -1] = 1.0
    DC = np.zeros((2, k))
    X, S = simulate_sensitivity(v.params, DP, x0, DX, cmds, H, current=CURRENT, substeps=SUB)
    fd = _fd(v.params, DP, x0, DX, cmds, CURRENT, DC)
    err = _rel_err(S, fd, X)
    assert np.all(err < 2e-6), err
    assert np.all(np.max(np.abs(S), axis=(0, 1)) > 1e-8)


@requires_numba
def test_lanes_together_equal_lanes_alone():
    v, DP, DX, DC = _remus_directions()
    cmds, x0 = _manoeuvre("remus100-fossen", n=120)
    X, S = simulate_sensitivity(v.params, DP, x0, DX, cmds, H, current=CURRENT, dcurrent=DC,
                                substeps=SUB)
    for j in (0, 3, DP.shape[1] - 3, DP.shape[1] - 1):
        Xj, Sj = simulate_sensitivity(v.params, DP[:, j:j + 1], x0, DX[:, j:j + 1], cmds, H,
                                      current=CURRENT, dcurrent=DC[:, j:j + 1], substeps=SUB)
        np.testing.assert_array_equal(Xj, X)
        np.testing.assert_array_equal(Sj[:, :, 0], S[:, :, j])


@requires_numba
def test_initial_state_lane_is_identity_at_row_zero_and_positions_feed_nothing():
    v = _vehicle("remus100-fossen")
    cmds, x0 = _manoeuvre("remus100-fossen", n=60)
    nx = x0.size
    X, S = simulate_sensitivity(v.params, None, x0, np.eye(nx), cmds, H, substeps=SUB)
    np.testing.assert_array_equal(S[0], np.eye(nx))
    # x, y, z enter no force: their lanes stay the unit vectors
    for i in range(3):
        np.testing.assert_array_equal(S[:, :, i], np.broadcast_to(np.eye(nx)[i], (60, nx)))


def test_parameter_directions_loader_derivatives():
    v = _vehicle("remus100-fossen")
    names = ["added_mass.diagonal[1]", "damping.linear[5]"]
    dp = parameter_directions(v, names)
    assert dp.shape == (v.params.size, 2)
    # added mass moves M_A and M^-1 (and nothing the kernel reads as a structure flag)
    assert np.any(dp[Ix.MA:Ix.MA + 36, 0] != 0) and np.any(dp[Ix.MINV:Ix.MINV + 36, 0] != 0)
    assert not np.any(dp[structure_mask(v.params)])
    # M^-1's derivative is -M^-1 (dM) M^-1 (an independent route)
    Minv = v.params[Ix.MINV:Ix.MINV + 36].reshape(6, 6)
    dM = (dp[Ix.MA:Ix.MA + 36, 0] + dp[Ix.MRB:Ix.MRB + 36, 0]).reshape(6, 6)
    np.testing.assert_allclose(dp[Ix.MINV:Ix.MINV + 36, 0].reshape(6, 6), -Minv @ dM @ Minv,
                               rtol=1e-7, atol=1e-9 * np.abs(Minv).max())


def test_parameter_directions_refuses_a_structural_change():
    v = _vehicle("remus100-fossen")
    # the rudder sits on the axis (z = 0): moving it down adds a roll moment term
    with pytest.raises(InputError, match="structure"):
        parameter_directions(v, ["actuators.delta_r.position[2]"])
    with pytest.raises(InputError):
        parameter_directions(v, ["damping.nonexistent[0]"])


def test_bad_input_one_line_errors():
    v = _vehicle("remus100-fossen")
    cmds, x0 = _manoeuvre("remus100-fossen", n=10)
    dx0 = np.zeros((x0.size, 2))
    cases = [
        dict(cmds=cmds[:, :2]),
        dict(dx0=np.zeros((x0.size + 1, 2))),
        dict(dp=np.zeros((5, 2))),
        dict(dcurrent=np.zeros((3, 2))),
        dict(substeps=0),
        dict(method=7),
        dict(x0=np.full(x0.size, np.nan)),
    ]
    for kw in cases:
        args = dict(p=v.params, dp=None, x0=x0, dx0=dx0, cmds=cmds, h=H)
        args.update(kw)
        with pytest.raises(InputError) as e:
            simulate_sensitivity(**args)
        assert "\n" not in str(e.value)
    dp = np.zeros((v.params.size, 2))
    dp[Ix.N_ACT, 0] = 1.0
    with pytest.raises(InputError, match="structural"):
        simulate_sensitivity(v.params, dp, x0, dx0, cmds, H)



@requires_numba
def test_quadratic_thrust_map_and_reverse_shaft(tmp_path):
    from auvsid.sim.layout import A_NEUTRAL, A_PAR, MAP_QUADRATIC

    v = quadratic_thruster_vehicle(tmp_path)
    p = v.params
    o = int(p[NP + 0])
    assert p[o + 1] == MAP_QUADRATIC
    cmds, x0 = _manoeuvre("bluerov2-heavy", n=150)  # crosses neutral and the dead zone
    q = o + A_PAR
    # k_f, k_r, ratio, the dead zone's edges (the thrust is measured from them), neutral (no
    # effect with a dead zone), the next thruster's k_f
    idx = [q, q + 1, q + 4, q + 2, q + 3, o + A_NEUTRAL, int(p[NP + 4]) + A_PAR]
    dp = np.zeros((p.size, len(idx)))
    for j, i in enumerate(idx):
        dp[i, j] = max(abs(p[i]), 1.0) if i == o + A_NEUTRAL else p[i]
    DX = np.zeros((x0.size, len(idx)))
    DC = np.zeros((2, len(idx)))
    X, S = simulate_sensitivity(p, dp, x0, DX, cmds, H, current=CURRENT, substeps=SUB)
    np.testing.assert_array_equal(X, _simulate(p, x0, cmds, CURRENT))
    fd = _fd(p, dp, x0, DX, cmds, CURRENT, DC)
    big = np.max(np.abs(S), axis=(0, 1))
    assert np.all(np.delete(big, 5) > 1e-8) and big[5] == 0.0 == np.abs(fd[:, :, 5]).max()
    err = _rel_err(np.delete(S, 5, axis=2), np.delete(fd, 5, axis=2), X)
    assert np.all(err < 2e-6), err
    # without a dead zone the thrust is measured from the neutral command
    w = quadratic_thruster_vehicle(tmp_path, dead_zone=False).params
    assert np.isinf(w[q + 2]) and np.isinf(w[q + 3])
    idx = [q, o + A_NEUTRAL]
    dp = np.zeros((w.size, 2))
    dp[q, 0], dp[o + A_NEUTRAL, 1] = w[q], max(abs(w[o + A_NEUTRAL]), 1.0)
    DX = np.zeros((x0.size, 2))
    X, S = simulate_sensitivity(w, dp, x0, DX, cmds, H, current=CURRENT, substeps=SUB)
    np.testing.assert_array_equal(X, _simulate(w, x0, cmds, CURRENT))
    err = _rel_err(S, _fd(w, dp, x0, DX, cmds, CURRENT, np.zeros((2, 2))), X)
    assert np.all(err < 2e-6), err
    assert np.all(np.max(np.abs(S), axis=(0, 1)) > 1e-8)
    # the REMUS propeller in reverse (the bollard branch of the shaft map, n <= 0)
    r = _vehicle("remus100-fossen")
    cmds, x0 = _manoeuvre("remus100-fossen", n=150)
    cmds[60:100, 0] = -600.0
    names = ["actuators.n.map.K_T0", "actuators.n.map.K_Q0", "damping.linear[0]"]
    from auvsid.sim.coefficients import coefficient_values

    dp = parameter_directions(r, names) * coefficient_values(r, names)
    DX = np.zeros((x0.size, 3))
    X, S = simulate_sensitivity(r.params, dp, x0, DX, cmds, H, substeps=SUB)
    assert X[:, 12].min() < -300.0
    fd = _fd(r.params, dp, x0, DX, cmds, np.zeros(2), np.zeros((2, 3)))
    err = _rel_err(S, fd, X)
    assert np.all(err < 2e-6), err
