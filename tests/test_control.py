"""Autopilots: Fossen's per-call order reproduced exactly, anti-windup, gains per vehicle."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.control import (
    Autopilot,
    DepthAutopilot,
    HeadingAutopilot,
    SpeedAutopilot,
    available_gains,
    load_gains,
)
from auvsid.control.kernels import (
    aw_integrate,
    clip,
    lowpass_step,
    ref_model3_step,
    sat_unit,
    ssa,
)

G = load_gains("remus100-fossen")
D15 = math.radians(15.0)


# ---------------------------------------------------------------- reference transcriptions
# Independent transcriptions of PVS `depthHeadingAutopilot` / `integralSMC` / `refModel3`
# in the order of Fossen's depthHeadingAutopilot (docs/theory/control.md), with Fossen's
# own sign (PVS sends -delta_s).
def _pvs_ref_model3(x_d, v_d, a_d, r, wn, zeta, v_max, h):
    a_d_dot = wn**3 * (r - x_d) - (2 * zeta + 1) * wn**2 * v_d - (2 * zeta + 1) * wn * a_d
    x_d = x_d + h * v_d
    v_d = v_d + h * a_d
    a_d = a_d + h * a_d_dot
    if abs(v_d) > v_max:
        v_d = math.copysign(v_max, v_d)
    return x_d, v_d, a_d


def _pvs_heading(psi, r, st, psi_ref, h, K=0.25, T=1.0, lam=0.1, Kd=0.5, Ks=0.05, phib=0.1):
    e_x = psi - st["psi_d"]
    e_v = r - st["r_d"]
    e = ((e_x + math.pi) % (2 * math.pi)) - math.pi
    v_r_dot = st["a_d"] - 2 * lam * e_v - lam**2 * e
    v_r = st["r_d"] - 2 * lam * e - lam**2 * st["e_int"]
    sigma = e_v + 2 * lam * e + lam**2 * st["e_int"]
    sw = math.copysign(1.0, sigma) if abs(sigma / phib) > 1.0 else sigma / phib
    delta = (T * v_r_dot + v_r - Kd * sigma - Ks * sw) / K
    st["e_int"] += h * e
    st["psi_d"], st["r_d"], st["a_d"] = _pvs_ref_model3(
        st["psi_d"], st["r_d"], st["a_d"], psi_ref, 0.1, 1.0, math.radians(5.0), h)
    return delta


def _pvs_depth(z, theta, w, q, st, z_ref, h):
    st["z_d"] = math.exp(-h * 0.02) * st["z_d"] + (1 - math.exp(-h * 0.02)) * z_ref
    theta_d = 0.1 * ((z - st["z_d"]) + (1 / 100.0) * st["z_int"])
    e_th = ((theta - theta_d + math.pi) % (2 * math.pi)) - math.pi
    delta_s = -5.0 * e_th - 2.0 * q - 0.3 * st["theta_int"] - 5.0 * w
    st["z_int"] += h * (z - st["z_d"])
    st["theta_int"] += h * e_th
    return -delta_s  # PVS: u_control = [delta_r, -delta_s, n]


def test_kernels_basic():
    assert ssa(math.pi) == pytest.approx(-math.pi)
    assert ssa(-math.pi) == pytest.approx(-math.pi)
    assert ssa(7.0) == pytest.approx(7.0 - 2 * math.pi)
    assert sat_unit(3.0) == 1.0 and sat_unit(-3.0) == -1.0 and sat_unit(0.25) == 0.25
    assert clip(5.0, -1.0, 2.0) == 2.0
    # first-order filter: after one step of h at wn, 1 - e^{-h wn} of the way
    assert lowpass_step(0.0, 10.0, 0.02, 0.02) == pytest.approx(10 * (1 - math.exp(-4e-4)))


def test_reference_model_first_steps_and_steady_state():
    # from rest: step 1 moves only a_d (x_d, v_d use the old values), as in PVS
    x, v, a = ref_model3_step(0.0, 0.0, 0.0, 1.0, 0.1, 1.0, 1.0, 0.02)
    assert (x, v) == (0.0, 0.0) and a == pytest.approx(0.02 * 0.1**3)
    x, v, a = ref_model3_step(x, v, a, 1.0, 0.1, 1.0, 1.0, 0.02)
    assert x == 0.0 and v == pytest.approx(0.02 * 0.02 * 1e-3)
    for _ in range(200_00):
        x, v, a = ref_model3_step(x, v, a, 1.0, 0.1, 1.0, 1.0, 0.02)
    assert x == pytest.approx(1.0, abs=1e-6) and abs(v) < 1e-6
    # the rate clip |r_d| <= r_max
    x, v, a = 0.0, 0.0, 0.0
    vmax = 0.0
    for _ in range(5000):
        x, v, a = ref_model3_step(x, v, a, 10.0, 0.1, 1.0, math.radians(5), 0.02)
        vmax = max(vmax, abs(v))
    assert vmax == pytest.approx(math.radians(5))


def test_heading_ismc_equals_fossen_call_by_call():
    rng = np.random.default_rng(3)
    hd = HeadingAutopilot(G.heading, delta_max=10.0, anti_windup=False)
    st = {"psi_d": 0.0, "r_d": 0.0, "a_d": 0.0, "e_int": 0.0}
    psi_ref = math.radians(30.0)
    for k in range(3000):
        psi, r = rng.normal(0, 0.3), rng.normal(0, 0.02)
        ours = hd.step(psi, r, psi_ref, 0.02)
        ref = _pvs_heading(psi, r, st, psi_ref, 0.02)
        assert ours == pytest.approx(ref, rel=1e-12, abs=1e-12), k
    assert hd.e_int == pytest.approx(st["e_int"], rel=1e-12)
    assert hd.psi_d == pytest.approx(st["psi_d"], rel=1e-12)


def test_depth_equals_fossen_call_by_call_with_platform_sign():
    rng = np.random.default_rng(4)
    g = replace(G.depth, theta_max_deg=math.inf)
    dp = DepthAutopilot(g, delta_max=10.0, anti_windup=False)
    st = {"z_d": 0.0, "z_int": 0.0, "theta_int": 0.0}
    for k in range(3000):
        z, th, w, q = rng.normal(5, 3), rng.normal(0, 0.1), rng.normal(0, 0.1), rng.normal(0, 0.05)
        ours = dp.step(z, th, w, q, 10.0, 0.02)
        ref = _pvs_depth(z, th, w, q, st, 10.0, 0.02)
        assert ours == pytest.approx(ref, rel=1e-12, abs=1e-12), k
    assert dp.z_int == pytest.approx(st["z_int"], rel=1e-12)


def test_depth_sign_convention():
    # platform: +delta_s gives a nose-down moment (docs/conventions.md).
    # Too shallow (z < z_ref) and level:
    # the controller must pitch nose-down, i.e. command delta_s > 0 once z_d has moved.
    dp = DepthAutopilot(G.depth, delta_max=D15)
    dp.reset(0.0)
    dp.z_d = 10.0
    assert dp.step(z=0.0, theta=0.0, w=0.0, q=0.0, z_ref=10.0, h=0.02) > 0
    # too deep: nose-up, delta_s < 0
    dp.reset(20.0)
    dp.z_d = 10.0
    assert dp.step(z=20.0, theta=0.0, w=0.0, q=0.0, z_ref=10.0, h=0.02) < 0


def test_heading_sign_convention():
    # +delta_r gives +r (starboard turn). Heading left of the set point (psi < psi_d): turn
    # to starboard.
    hd = HeadingAutopilot(G.heading, delta_max=D15)
    hd.reset(0.0)
    hd.psi_d = 0.5
    assert hd.step(psi=0.0, r=0.0, psi_ref=0.5, h=0.02) > 0


def test_reference_model_unwraps_the_set_point():
    hd = HeadingAutopilot(G.heading, delta_max=D15)
    hd.reset(math.pi - 0.05)
    hd.step(psi=math.pi - 0.05, r=0.0, psi_ref=-math.pi + 0.05, h=0.02)
    for _ in range(20000):
        hd.step(psi=hd.psi_d, r=hd.r_d, psi_ref=-math.pi + 0.05, h=0.02)
    # reached the set point the short way (+0.1 rad), not by turning almost a full circle
    assert hd.psi_d == pytest.approx(math.pi + 0.05, abs=1e-4)


def test_aw_integrate_rule():
    # not saturated: integrates
    assert aw_integrate(1.0, 0.1, 2.0, 0.5, 1.0, 1.0) == pytest.approx(1.2)
    # saturated and the error pushes further out: frozen
    assert aw_integrate(1.0, 0.1, 2.0, 1.0, 1.0, 1.0) == 1.0
    # saturated but the error pulls back in: integrates
    assert aw_integrate(1.0, 0.1, -2.0, 1.0, 1.0, 1.0) == pytest.approx(0.8)


def test_heading_anti_windup_stops_the_integral_at_saturation():
    # a large persistent heading error saturates the rudder; with anti-windup the integral
    # stays put, without it grows by h*e every call
    aw = HeadingAutopilot(G.heading, delta_max=D15, anti_windup=True)
    raw = HeadingAutopilot(G.heading, delta_max=D15, anti_windup=False)
    for hd in (aw, raw):
        hd.reset(0.0)
    for _ in range(500):
        d1 = aw.step(psi=-1.0, r=0.0, psi_ref=0.0, h=0.02)
        d2 = raw.step(psi=-1.0, r=0.0, psi_ref=0.0, h=0.02)
    assert d1 == pytest.approx(D15) and d2 == pytest.approx(D15)
    assert aw.e_int == 0.0
    assert raw.e_int == pytest.approx(-1.0 * 0.02 * 500, rel=1e-3)


def test_depth_anti_windup_and_pitch_limit():
    dp = DepthAutopilot(G.depth, delta_max=D15, anti_windup=True)
    dp.reset(0.0)
    dp.z_d = 80.0
    for _ in range(200):
        dp.z_d = 80.0
        dp.step(z=0.0, theta=0.0, w=0.0, q=0.0, z_ref=80.0, h=0.02)
    assert abs(dp.theta_d) == pytest.approx(math.radians(30.0))   # limited set point
    assert dp.z_int == 0.0 and dp.theta_int == 0.0                 # nothing wound up


def test_speed_autopilot():
    sp = SpeedAutopilot(G.speed, n_max=1525.0)
    assert sp.step(2.0, None, 1200.0, 0.1) == 1200.0
    assert sp.step(2.0, None, 3000.0, 0.1) == 1525.0
    # PI on speed: at u = u_ref the command is the feed-forward 610 rpm per m/s
    assert sp.step(2.0, 2.0, None, 0.1) == pytest.approx(1220.0)
    # saturated high with positive error: integral frozen
    sp.u_int = 0.0
    for _ in range(10):
        assert sp.step(0.0, 2.5, None, 0.1) == 1525.0
    assert sp.u_int == 0.0


def test_gains_per_vehicle():
    assert available_gains() == ["remus100-fossen", "remus100-prestero"]
    f, p = load_gains("remus100-fossen"), load_gains("remus100-prestero")
    # PVS depthHeadingAutopilot numbers
    assert (f.heading.K_nomoto, f.heading.lam, f.heading.K_d, f.heading.K_sigma,
            f.heading.phi_b) == (0.25, 0.1, 0.5, 0.05, 0.1)
    assert (f.depth.Kp_z, f.depth.T_z, f.depth.Kp_theta, f.depth.Kd_theta,
            f.depth.Ki_theta, f.depth.K_w) == (0.1, 100.0, 5.0, 2.0, 0.3, 5.0)
    assert f.speed.rpm == 1525.0 and p.speed.rpm == 1500.0
    assert p.heading.K_nomoto > f.heading.K_nomoto   # Prestero's REMUS is more agile
    with pytest.raises(InputError, match="no autopilot gains for vehicle 'nope'"):
        load_gains("nope")


def test_gains_file_errors(tmp_path):
    src = (load_gains("remus100-fossen").source)
    text = open(src, encoding="utf-8").read()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("K_d = 0.5", "K_d = -0.5"), encoding="utf-8")
    with pytest.raises(InputError, match=r"\[heading\] K_d must be finite and >= 0"):
        load_gains(str(bad))
    bad.write_text(text.replace("[plan]", "[planx]"), encoding="utf-8")
    with pytest.raises(InputError, match=r"section \[plan\] is missing"):
        load_gains(str(bad))


class _Lim:
    n_max_rpm = 1500.0
    delta_r_max_rad = 0.2
    delta_s_max_rad = 0.1
    delta_max_rad = 0.1


class _Veh:
    name = "remus100-prestero"
    limits = _Lim()


def test_autopilot_for_vehicle_uses_per_fin_limits():
    ap = Autopilot.for_vehicle(_Veh())
    assert ap.heading.delta_max == 0.2 and ap.depth.delta_max == 0.1
    assert ap.speed.n_max == 1500.0
    n, dr, ds = ap.step((0, 0, 50.0, 0, 0, -2.0), (1.5, 0, 0, 0, 0, 0), psi_ref=2.0,
                        z_ref=0.0, h=0.1)
    assert n == 1500.0
    assert abs(dr) <= 0.2 and abs(ds) <= 0.1
    assert len(ap.states()) == 10
    with pytest.raises(InputError, match="heading law"):
        Autopilot("remus100-fossen", n_max=1.0, delta_max=0.1, heading_law="bang")
