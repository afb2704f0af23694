"""Published field anchors of Prestero's REMUS 100 (Prestero 2001) for remus100-prestero.

Prestero's REMUS is pitch-unstable open loop (thesis §10.2.3), so, as in the field,
every run starts from trimmed closed-loop flight. The loop here is a plain test-local
depth/pitch hold (and, for the straight run, heading hold) driving the closed-loop stepping
API; its gains were chosen for a well-damped trim, not fitted to the anchors:

    theta_d = clip(K_z (z - z_d), +-20 deg)
    delta_s = K_theta (theta - theta_d) + K_q q       (+delta_s: nose down, docs/conventions.md)
    delta_r = -K_psi (psi - psi_d) - K_r r            (+delta_r: +r)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsid.sim import Simulator, load_vehicle

DT = 0.02
RPM = 1500.0  # propeller held at 1500 rpm in all field runs (Prestero 2001, §4.6.1)
GAINS = {"K_z": 0.5, "K_theta": 5.0, "K_q": 2.0, "K_psi": 1.0, "K_r": 2.0}


def fly(sim, state, seconds, *, rudder=None, stern=None):
    """Step the closed loop; ``rudder(t)``/``stern(t)`` override the loops when not None.

    Returns the final state and rows [t, eta (6), nu (6), applied (3)].
    """
    g = GAINS
    rows = []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        eta, nu = state.eta, state.nu
        theta_d = float(np.clip(g["K_z"] * eta[2], -math.radians(20), math.radians(20)))
        ds = g["K_theta"] * (eta[4] - theta_d) + g["K_q"] * nu[4]
        dr = -g["K_psi"] * eta[5] - g["K_r"] * nu[5]
        if rudder is not None:
            dr = rudder(t)
        if stern is not None and stern(t) is not None:
            ds = stern(t)
        rows.append(np.concatenate([[t], eta, nu, sim.applied(state)]))
        state = sim.step(state, [RPM, dr, ds])
    return state, np.array(rows)


@pytest.fixture(scope="module")
def trimmed():
    sim = Simulator(load_vehicle("remus100-prestero"), dt=DT)
    s0 = sim.initial_state(nu0=[1.5, 0, 0, 0, 0, 0], act0=[RPM, 0, 0])
    state, rows = fly(sim, s0, 120.0)
    return sim, state, rows


def test_trim_is_steady(trimmed):
    _, _, rows = trimmed
    # the hold loop has settled: velocities constant over the last 20 s; roll is damped by
    # K_p|p| only (quadratic), so its small oscillation decays slowest
    std = rows[-1000:, 7:13].std(axis=0)
    assert std[[0, 1, 2, 4, 5]].max() < 1e-4 and std[3] < 2e-3


def test_steady_surge_at_1500_rpm(trimmed):
    _, _, rows = trimmed
    # Prestero §4.6.1: 1.51 m/s at 1500 rpm at sea, +-5 %
    assert rows[-1, 7] == pytest.approx(1.51, rel=0.05)


def test_roll_offset_from_propeller_torque(trimmed):
    _, _, rows = trimmed
    # Prestero §4.6.2: -5.3 deg at 1500 rpm in level flight (-0.543 N m / z_g W);
    # "about -5 deg": within 1 deg
    phi = math.degrees(rows[-1, 4])
    assert phi == pytest.approx(-5.3, abs=1.0)


def test_yaw_rate_for_a_4_degree_rudder_step_with_depth_held(trimmed):
    sim, state, _ = trimmed
    # Prestero Figs 7-7, 8-1..8-5: 10 s at 0, +4 deg for 25 s, -4 deg for 30 s -> ~10 deg/s;
    # within 30 % of 10 deg/s in both directions, with the signs of docs/conventions.md
    def rudder(t):
        return 0.0 if t < 10 else (math.radians(4) if t < 35 else -math.radians(4))

    _, rows = fly(sim, state, 65.0, rudder=rudder)
    t = rows[:, 0]
    r_pos = math.degrees(rows[(t > 25) & (t < 35), 12].mean())
    r_neg = math.degrees(rows[(t > 55) & (t < 65), 12].mean())
    assert r_pos == pytest.approx(10.0, rel=0.3)
    assert r_neg == pytest.approx(-10.0, rel=0.3)
    # depth was held during the turns
    assert np.abs(rows[:, 3] - rows[0, 3]).max() < 0.5


def _pulse(trimmed, delta_deg):
    """Open-loop 2-s stern-plane pulse of ``delta_deg`` relative to trim, fins back at trim."""
    sim, state, rows = trimmed
    ds_trim, dr_trim = rows[-1, 15], rows[-1, 14]

    def stern(t):
        return ds_trim + (math.radians(delta_deg) if 1.0 <= t < 3.0 else 0.0)

    _, r = fly(sim, state, 6.0, rudder=lambda t: dr_trim, stern=stern)
    window = (r[:, 0] >= 3.0) & (r[:, 0] <= 6.0)  # up to 3 s after the pulse
    dtheta = np.degrees(r[window, 5] - r[0, 5])
    dz = r[window, 3] - r[0, 3]
    return dtheta, dz


def in_box(dtheta, dz, theta_range, dz_range):
    """Does the (pitch change, depth change) trajectory pass through the published box?"""
    ok = ((dtheta >= theta_range[0]) & (dtheta <= theta_range[1])
          & (dz >= dz_range[0]) & (dz <= dz_range[1]))
    return bool(ok.any())


def test_stern_plane_pulses_reach_the_published_responses(trimmed):
    # Field runs were 2-s fin steps from closed-loop flight, arrested afterwards by REMUS's
    # own autopilot (Prestero 2001, Figs 7-8, 7-9, 8-10, 8-15), which we do not have. The
    # test therefore holds the fins at trim after the pulse and asks that, within 3 s of the
    # pulse's end, the motion passes through the published response:
    # pitching down, +8 deg for 2 s: dive 0.4-0.6 m with a pitch change of 18-30 deg;
    dth, dz = _pulse(trimmed, +8.0)
    assert in_box(-dth, dz, (18.0, 30.0), (0.4, 0.6))
    # pitching up, -4 deg for 2 s: "about 0.5 m" rise and "about 20 deg" (+-30 % box)
    dth, dz = _pulse(trimmed, -4.0)
    assert in_box(dth, -dz, (14.0, 26.0), (0.35, 0.65))
    # the responses have the platform's signs: +delta_s noses down and dives
    assert dth.max() > 0 and dz.min() < 0


def test_fossen_is_much_less_responsive_than_prestero():
    # PVS is about 5x less responsive in pitch (3.3 deg against about 20 deg
    # for a 4 deg, 2 s pulse at ~1.5 m/s): the pitch change at the end of the pulse
    sim = Simulator(load_vehicle("remus100-fossen"), dt=DT)
    n = int(60 / DT)
    cmd = np.tile([900.0, 0.0, 0.0], (n, 1))  # ~1.5 m/s needs about 900 rpm in PVS
    k0 = int(40 / DT)
    cmd[k0 : k0 + 100, 2] = -math.radians(4)
    log = sim.run(cmd)
    assert log.nu[k0, 0] == pytest.approx(1.5, rel=0.1)
    dtheta = math.degrees(log.eta[k0 : k0 + 101, 4].max() - log.eta[k0, 4])
    assert dtheta == pytest.approx(3.3, abs=0.2)
