"""The vehicle file's actuator list (docs/theory/vehicle-file.md).

- REMUS 100 (both parameter sets, RK4 and Euler) gives bit-identical logs to the ones saved
  before the simulator built tau from the list (tests/data/remus_reference.json, written by
  tests/data/make_remus_reference.py from the fixed propeller + rudder + stern-plane code);
  the files in the earlier format give bitwise the same parameter vector;
- a thruster-only vehicle reaches the analytic steady speed of T = d |u| u;
- a table map is ``numpy.interp``, a quadratic map k m|m| with its dead zone;
- a fin's force and moment for an arbitrary axis against a hand computation (the fin lift
  F = 1/2 rho A C_L q delta n of Fossen's REMUS 100, Fossen 2021 §8.4.2, moment r x F);
- eight actuators: state, commands, log columns, batch and stepping;
- every refusal of a bad file is one line naming the entry.
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.sim import Log, NoiseSpec, Simulator, load_vehicle
from auvsid.sim.dynamics import forces_actuator

DATA = Path(__file__).resolve().parent / "data"
VEH_DIR = Path(__file__).resolve().parents[1] / "src" / "auvsid" / "sim" / "vehicles"
sys.path.insert(0, str(DATA))
import make_remus_reference as ref  # noqa: E402

sys.path.remove(str(DATA))
REF = json.loads((DATA / "remus_reference.json").read_text(encoding="utf-8"))["cases"]

pytestmark = pytest.mark.filterwarnings("ignore::auvsid.sim.SurfaceWarning")


# ----------------------------------------------------------------------- REMUS bit for bit


@pytest.mark.parametrize("integrator", ref.INTEGRATORS)
@pytest.mark.parametrize("vehicle", ref.VEHICLES)
def test_remus_logs_are_bit_identical_to_the_fixed_layout(vehicle, integrator):
    bad = []
    for case in ref.CASES:
        key = ref.key(case, vehicle, integrator)
        got, want = ref.fingerprint(ref.CASES[case](vehicle, integrator)), REF[key]
        if sorted(got["columns"]) != sorted(want["columns"]):
            bad.append(f"{key}: columns {sorted(set(got['columns']) ^ set(want['columns']))}")
        for c, info in want["columns"].items():
            g = got["columns"].get(c)
            if g is not None and g["sha256"] != info["sha256"]:
                bad.append(f"{key}.{c}: last rows {g['rows'][-1]} != {info['rows'][-1]}")
        if got["final_state"] != want["final_state"]:
            bad.append(f"{key}: final state differs")
    assert bad == []


@pytest.mark.parametrize("vehicle", ref.VEHICLES)
def test_earlier_format_gives_bitwise_the_same_vehicle(vehicle):
    # the files as they were before the actuator list (kept in tests/data/)
    short = vehicle.split("-")[1]
    old = load_vehicle(DATA / f"remus_reference_{short}_earlier_format.toml")
    new = load_vehicle(vehicle)
    assert np.array_equal(old.params, new.params)
    assert old.command_names == new.command_names == ("n", "delta_r", "delta_s")
    assert old.time_constants == new.time_constants
    assert old.limits.as_dict() == new.limits.as_dict()


def test_remus_coefficients_follow_the_fin_and_propeller_formulas():
    # Fossen: F = 1/2 rho A C_L q delta n with n = axis x e_x; rudder axis -z: n = -y, its
    # moment x_r Y; stern planes axis +y: n = -z, moment -x_s Z; drag with C_D = C_L (PVS)
    t = load_vehicle("remus100-fossen").terms
    rho, A = 1026.0, 0.0133
    assert t["delta_r.Y"] == -(0.5 * rho * A * 0.5)
    assert t["delta_r.N"] == -0.8 * t["delta_r.Y"]
    assert t["delta_r.X_dd"] == -0.5 * rho * A * 0.5
    assert t["delta_s.Z"] == -(0.5 * rho * A * 0.7)
    assert t["delta_s.M"] == 0.8 * t["delta_s.Z"]
    assert t["delta_r.K"] == t["delta_r.M"] == t["delta_s.N"] == t["delta_s.Y"] == 0.0
    assert t["n.c_T0"] == rho * 0.14**4 * 0.4566
    # Prestero: native coefficients, the rudder's sign converted (+delta_r gives +r)
    t = load_vehicle("remus100-prestero").terms
    assert (t["delta_r.Y"], t["delta_r.N"], t["delta_s.Z"], t["delta_s.M"]) == (
        -9.64, 6.15, -9.64, -6.15)
    assert t["delta_r.X_dd"] == t["delta_s.X_dd"] == 0.0


# ----------------------------------------------------------------------- toy vehicles

_HULL = """
[vehicle]
name = "toy"
[environment]
rho = 1000.0
g = 9.81
[rigid_body]
mass = 10.0
weight = 98.1
buoyancy = 98.1
r_g = [0.0, 0.0, 0.0]
r_b = [0.0, 0.0, 0.0]
inertia = [1.0, 1.0, 1.0]
inertia_about = "co"
[added_mass]
diagonal = [2.0, 5.0, 5.0, 0.1, 0.5, 0.5]
coriolis = "none"
[hydrodynamics]
"X_u|u|" = -20.0
"Y_v|v|" = -40.0
"Z_w|w|" = -40.0
"K_p|p|" = -2.0
"M_q|q|" = -2.0
"N_r|r|" = -2.0
[hull]
length = 0.6
width = 0.4
height = 0.3
"""

_PWM = """
[[actuators]]
name = "{name}"
kind = "thruster"
position = [{x}, {y}, {z}]
direction = [{dx}, {dy}, {dz}]
unit = "pwm_us"
limit = [1100.0, 1900.0]
neutral = 1500.0
time_constant_s = 0.1
torque_ratio = 0.01
[actuators.map]
model = "table"
command = [1100.0, 1300.0, 1475.0, 1525.0, 1700.0, 1900.0]
thrust_N = [-30.0, -12.0, 0.0, 0.0, 15.0, 40.0]
"""

_QUAD = """
[[actuators]]
name = "{name}"
kind = "thruster"
position = [{x}, {y}, 0.0]
direction = [1.0, 0.0, 0.0]
unit = "rpm"
limit = 3000.0
time_constant_s = 0.2
[actuators.map]
model = "quadratic"
k_forward = 2.0e-6
k_reverse = 1.0e-6
dead_zone = [-100.0, 100.0]
"""

_FIN = """
[[actuators]]
name = "f1"
kind = "fin"
position = [-0.25, 0.05, -0.1]
axis = [0.3, 0.6, -0.7416198487095663]
area = 0.02
C_L_delta = 3.0
C_D_delta2 = 0.4
dynamic_pressure = "u2_plus_normal"
limit_deg = 20.0
time_constant_s = 0.05
"""


def _write(tmp_path, text, name="custom.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _twin_quad(tmp_path):
    text = _HULL + _QUAD.format(name="n_port", x=-0.2, y=-0.1) + _QUAD.format(
        name="n_stbd", x=-0.2, y=0.1)
    return load_vehicle(_write(tmp_path, text))


def test_twin_thrusters_reach_the_analytic_steady_speed(tmp_path):
    # two quadratic thrusters at y = +-0.1 m pushing along +x: 2 k n|n| = d |u| u, so
    # u = sqrt(2 k m^2 / d), m = n - 100 measured from the dead zone's edge (Tao & Kokotovic
    # 1994) = sqrt(2 * 2e-6 * 2400^2 / 20) = 1.073 m/s; their yaw moments
    # cancel exactly, so the vehicle stays on its course
    veh = _twin_quad(tmp_path)
    assert veh.command_names == ("n_port", "n_stbd") and veh.n_act == 2
    sim = Simulator(veh, dt=0.05)
    log = sim.run(np.tile([2500.0, 2500.0], (2400, 1)))
    u_ss = math.sqrt(2 * 2.0e-6 * 2400.0**2 / 20.0)
    assert log.nu[-1, 0] == pytest.approx(u_ss, rel=1e-9)
    assert np.abs(log.nu[:, 1:]).max() == 0.0 and np.abs(log.eta[:, 3:]).max() == 0.0
    # in reverse the other coefficient, from the lower edge: 2 k_r m|m| = d |u| u, m = n + 100
    back = sim.run(np.tile([-2500.0, -2500.0], (2400, 1)))
    assert back.nu[-1, 0] == pytest.approx(-math.sqrt(2 * 1.0e-6 * 2400.0**2 / 20.0), rel=1e-9)
    # inside the dead zone no thrust at all
    still = sim.run(np.tile([90.0, -90.0], (200, 1)))
    assert np.abs(still.nu).max() == 0.0
    # one thruster alone turns the vehicle: the starboard one pushes the bow to port (r < 0)
    turn = sim.run(np.tile([0.0, 2500.0], (400, 1)))
    assert turn.nu[-1, 5] < 0 and turn.eta[-1, 5] < 0


def test_pwm_table_thrust_is_numpy_interp(tmp_path):
    veh = load_vehicle(_write(tmp_path, _HULL + _PWM.format(
        name="t1", x=0.0, y=0.0, z=0.0, dx=1.0, dy=0.0, dz=0.0)))
    assert veh.neutral.tolist() == [1500.0]
    a = veh.actuators[0]
    assert (a.unit, a.lower, a.upper, a.log_unit) == ("pwm_us", 1100.0, 1900.0, "us")
    xp = [1100.0, 1300.0, 1475.0, 1525.0, 1700.0, 1900.0]
    fp = [-30.0, -12.0, 0.0, 0.0, 15.0, 40.0]
    rng = np.random.default_rng(0)
    cmds = np.concatenate([xp, rng.uniform(1000.0, 2000.0, 200), [1099.9, 1900.1, 1500.0]])
    got = np.empty((cmds.size, 6))
    for i, c in enumerate(cmds):
        f = np.zeros(6)
        forces_actuator(veh.params, np.array([c]), 1.0, 0.2, 0.1, 1.1, f, np.empty(6))
        got[i] = f
    want = np.interp(np.clip(cmds, 1100.0, 1900.0), xp, fp)  # saturated, then the table
    assert np.array_equal(got[:, 0], want)  # bitwise numpy's interpolation
    assert np.array_equal(got[:, 3], 0.01 * want)  # torque_ratio N m per N about +x
    assert not got[:, [1, 2, 4, 5]].any()
    # the vehicle at rest stays at rest with the neutral command (1500 us: zero thrust)
    log = Simulator(veh, dt=0.05).run(np.full((100, 1), 1500.0))
    assert np.abs(log.nu).max() == 0.0 and np.array_equal(log.u_applied[:, 0], np.full(100, 1500.0))
    # steady speed at 1800 us: T = interp = 27.5 N, 27.5 = 20 u^2
    log = Simulator(veh, dt=0.05).run(np.full((2400, 1), 1800.0))
    assert log.nu[-1, 0] == pytest.approx(math.sqrt(27.5 / 20.0), rel=1e-9)


def test_fin_force_for_an_arbitrary_axis_against_a_hand_computation(tmp_path):
    veh = load_vehicle(_write(tmp_path, _HULL + _FIN))
    axis = np.array([0.3, 0.6, -0.7416198487095663])
    n = np.cross(axis, [1.0, 0.0, 0.0])  # the lift direction of +delta
    assert n[0] == 0.0
    r = np.array([-0.25, 0.05, -0.1])
    rho, A, CL, CD = 1000.0, 0.02, 3.0, 0.4
    for ur, vr, wr, delta in ((1.2, 0.3, -0.2, 0.1), (0.8, -0.4, 0.5, -0.3), (1.0, 0.0, 0.0, 0.5)):
        q = ur**2 + (n[1] * vr) ** 2 + (n[2] * wr) ** 2
        dsat = np.clip(delta, -math.radians(20.0), math.radians(20.0))
        F = 0.5 * rho * A * CL * q * dsat * n
        F[0] += -0.5 * rho * A * CD * q * dsat**2
        want = np.concatenate([F, np.cross(r, 0.5 * rho * A * CL * q * dsat * n)])
        f = np.zeros(6)
        forces_actuator(veh.params, np.array([delta]), ur, vr, wr, 1.0, f, np.empty(6))
        np.testing.assert_allclose(f, want, rtol=1e-13, atol=1e-13)
    # u2: the dynamic pressure is u_r^2 alone
    v2 = load_vehicle(_write(tmp_path, _HULL + _FIN.replace('"u2_plus_normal"', '"u2"'), "u2.toml"))
    f = np.zeros(6)
    forces_actuator(v2.params, np.array([0.1]), 1.2, 0.3, -0.2, 1.0, f, np.empty(6))
    np.testing.assert_allclose(f[1:3], 0.5 * rho * A * CL * 1.44 * 0.1 * n[1:], rtol=1e-13)


def test_remus_fin_signs():
    # rudder axis -z: +delta_r pushes the tail to port (-Y) and turns to starboard (+N);
    # stern-plane axis +y: +delta_s pushes the tail up (-Z) and the nose down (-M)
    veh = load_vehicle("remus100-fossen")
    f = np.zeros(6)
    forces_actuator(veh.params, np.array([0.0, 0.1, 0.0]), 1.5, 0.0, 0.0, 1.5, f, np.empty(6))
    assert f[1] < 0 < f[5] and f[0] < 0 and f[2] == f[3] == f[4] == 0.0
    f = np.zeros(6)
    forces_actuator(veh.params, np.array([0.0, 0.0, 0.1]), 1.5, 0.0, 0.0, 1.5, f, np.empty(6))
    assert f[2] < 0 and f[4] < 0 and f[1] == f[3] == f[5] == 0.0


def _eight(tmp_path):
    # BlueROV2-Heavy-like vectored layout: four horizontal thrusters at 45 deg, four vertical
    c = math.sqrt(0.5)
    rows = [("t1", 0.15, -0.1, 0.0, c, c, 0.0), ("t2", 0.15, 0.1, 0.0, c, -c, 0.0),
            ("t3", -0.15, -0.1, 0.0, -c, c, 0.0), ("t4", -0.15, 0.1, 0.0, -c, -c, 0.0),
            ("t5", 0.12, -0.18, -0.05, 0.0, 0.0, 1.0), ("t6", 0.12, 0.18, -0.05, 0.0, 0.0, -1.0),
            ("t7", -0.12, -0.18, -0.05, 0.0, 0.0, -1.0), ("t8", -0.12, 0.18, -0.05, 0.0, 0.0, 1.0)]
    text = _HULL + "".join(_PWM.format(name=nm, x=x, y=y, z=z, dx=a, dy=b, dz=d)
                           for nm, x, y, z, a, b, d in rows)
    return load_vehicle(_write(tmp_path, text))


def test_eight_actuators_state_commands_and_logs(tmp_path):
    veh = _eight(tmp_path)
    assert veh.n_act == 8 and veh.command_names == tuple(f"t{i}" for i in range(1, 9))
    assert veh.command_units == ("us",) * 8 and veh.time_constants == (0.1,) * 8
    assert math.isnan(veh.limits.n_max_rpm) and math.isnan(veh.limits.delta_max_rad)
    sim = Simulator(veh, dt=0.05, seed=2)
    rng = np.random.default_rng(1)
    cmd = 1500.0 + rng.uniform(-450.0, 450.0, (300, 8))  # some beyond the limits
    log = sim.run(cmd, noise=NoiseSpec(input_std=2.0, output_snr_db=30.0, process_std=0.2),
                  eta0=[0, 0, 10, 0, 0, 0])
    assert log.commands.shape == log.u_applied.shape == log.u_meas.shape == (300, 8)
    assert log.u_applied.min() >= 1100.0 and log.u_applied.max() <= 1900.0
    assert np.array_equal(log.u_applied[0], np.full(8, 1500.0))  # the lags start at neutral
    assert len(log.meta["final_state"]["act"]) == 8
    cols = log.columns()
    for nm in veh.command_names:
        assert {f"cmd_{nm}", nm, f"{nm}_meas"} <= set(cols)
        assert log.units()[nm] == "us"
    assert log.meta["actuators"][0] == {"name": "t1", "unit": "us"}
    # CSV round trip keeps the names, units and numbers
    back = Log.read(log.to_csv(tmp_path / "rov.csv"))
    assert back.actuator_names == log.actuator_names
    assert np.array_equal(back.u_meas, log.u_meas) and np.array_equal(back.nu, log.nu)
    d = log.to_iodata()
    assert d.u_names == list(veh.command_names) and d.u.shape == (300, 8)
    # stepping reproduces the run exactly (no process noise), state 12 + 8
    clean = sim.run(cmd)
    s = sim.initial_state()
    assert s.x.shape == (20,) and s.act.shape == (8,)
    for k in range(300):
        assert np.array_equal(sim.applied(s), clean.u_applied[k])
        s = sim.step(s, cmd[k])
    assert np.array_equal(s.nu, clean.meta["final_state"]["nu"])
    # batch: each vehicle equals its own run
    logs = sim.run_batch(np.stack([cmd, cmd[::-1]]))
    assert np.array_equal(logs[0].nu, clean.nu) and logs[1].u_applied.shape == (300, 8)
    with pytest.raises(InputError, match="8"):
        sim.run(np.zeros((10, 3)))
    with pytest.raises(InputError, match="3 values for 8 actuators"):
        sim.run(cmd, noise=NoiseSpec(input_std=[1.0, 1.0, 1.0]))


# ----------------------------------------------------------------------- refusals

_ONE = _HULL + _PWM.format(name="t1", x=0.0, y=0.0, z=0.0, dx=1.0, dy=0.0, dz=0.0) + _FIN


@pytest.mark.parametrize("old,new,msg", [
    ('kind = "thruster"', 'kind = "jet"', r"actuators\[0\] \('t1'\): unknown kind 'jet'"),
    ("axis = [0.3, 0.6, -0.7416198487095663]", "",
     r"actuators\[1\] \('f1'\): fin has no 'axis'"),
    ("position = [0.0, 0.0, 0.0]", "position = [0.5, 0.0, 0.0]",
     r"actuators\[0\] \('t1'\): position \[0.5, 0.0, 0.0\] lies outside the hull box"),
    ("position = [-0.25, 0.05, -0.1]", "position = [-0.25, 0.05, -0.2]", "outside the hull box"),
    ("time_constant_s = 0.1\n", "", r"\('t1'\): thruster has no 'time_constant_s'"),
    ("direction = [1.0, 0.0, 0.0]", "direction = [1.0, 0.1, 0.0]",
     r"\('t1'\): 'direction' must be a unit vector"),
    ("axis = [0.3, 0.6, -0.7416198487095663]", "axis = [0.3, 0.6, -0.7]",
     r"\('f1'\): 'axis' must be a unit vector"),
    ("axis = [0.3, 0.6, -0.7416198487095663]", "axis = [1.0, 0.0, 0.0]", "along x"),
    ('name = "f1"', 'name = "t1"', r"actuators\[1\] \('t1'\): duplicate name 't1'"),
    ('name = "f1"', 'name = "u"', "clashes with a log column"),
    ('name = "f1"', 'name = "F1"', r"'name' must match"),
    ("area = 0.02\nC_L_delta = 3.0\nC_D_delta2 = 0.4\n", "", r"\('f1'\): fin has no lift"),
    ("C_L_delta = 3.0\n", "", r"\('f1'\): fin has no 'C_L_delta'"),
    ('model = "table"', 'model = "spline"', r"'map.model' = 'spline'"),
    ("thrust_N = [-30.0, -12.0, 0.0, 0.0, 15.0, 40.0]", "", "map 'table' has no 'thrust_N'"),
    ("command = [1100.0, 1300.0,", "command = [1300.0, 1100.0,", "strictly increasing"),
    ("neutral = 1500.0\n", "", "a pwm_us actuator has no 'neutral'"),
    ("neutral = 1500.0", "neutral = 2000.0", "outside the limit"),
    ('unit = "pwm_us"', 'unit = "volt"', r"'unit' = 'volt'"),
    ("torque_ratio = 0.01", "torque_ratio = 0.01\nspin = 1", "unknown key 'spin' for a thruster"),
    ('dynamic_pressure = "u2_plus_normal"', 'dynamic_pressure = "u3"', "'dynamic_pressure'"),
    ("limit_deg = 20.0", "limit_deg = -20.0", r"'limit_deg' must be > 0"),
    ("C_D_delta2 = 0.4", "C_D_delta2 = 0.4\nnative_sign = -1", "native_sign' applies to"),
])
def test_bad_actuator_is_refused_naming_the_entry(tmp_path, old, new, msg):
    assert old in _ONE
    p = _write(tmp_path, _ONE.replace(old, new, 1))
    with pytest.raises(InputError, match=msg) as exc:
        load_vehicle(p)
    text = str(exc.value)
    assert "\n" not in text and text.startswith("vehicle 'custom.toml': ")


@pytest.mark.parametrize("edit,msg", [
    (lambda t: t.replace("[hull]\nlength = 0.6\nwidth = 0.4\nheight = 0.3\n", ""),
     r"missing section '\[hull\]'"),
    (lambda t: t + "\n[propeller]\nmodel = 'nn_scaled'\n",
     r"'\[propeller\]' belongs to the earlier"),
    (lambda t: t + "\n[conventions]\nrudder_sign = 1\n",
     r"'\[conventions\]' belongs to the earlier"),
    (lambda t: t.replace("height = 0.3", "height = 0.3\ndepth = 2.0"), "unknown key 'hull.depth'"),
])
def test_bad_file_level_errors(tmp_path, edit, msg):
    with pytest.raises(InputError, match=msg) as exc:
        load_vehicle(_write(tmp_path, edit(_ONE)))
    assert "\n" not in str(exc.value)


def test_coefficient_fin_and_its_errors(tmp_path):
    fin = _FIN.replace("area = 0.02\nC_L_delta = 3.0\nC_D_delta2 = 0.4\n", "native_sign = -1\n")
    fin += "[actuators.coefficients]\nY = 2.0\nN = -1.5\nX_dd = -0.3\n"
    veh = load_vehicle(_write(tmp_path, _HULL + fin))
    t = veh.terms
    assert (t["f1.Y"], t["f1.N"], t["f1.X_dd"], t["f1.Z"]) == (-2.0, 1.5, -0.3, 0.0)
    f = np.zeros(6)
    forces_actuator(veh.params, np.array([0.1]), 1.2, 0.3, -0.2, 1.0, f, np.empty(6))
    n = np.cross([0.3, 0.6, -0.7416198487095663], [1.0, 0.0, 0.0])
    q = 1.44 + (n[1] * 0.3) ** 2 + (n[2] * 0.2) ** 2
    np.testing.assert_allclose(f, [-0.3 * q * 0.01, -2.0 * q * 0.1, 0, 0, 0, 1.5 * q * 0.1],
                               rtol=1e-14, atol=1e-15)
    bad = fin.replace("X_dd = -0.3", "X_dd = -0.3\nW = 1.0")
    with pytest.raises(InputError, match=r"\('f1'\): unknown key 'coefficients.W'"):
        load_vehicle(_write(tmp_path, _HULL + bad))
    bad = fin.replace("native_sign = -1", "native_sign = 2")
    with pytest.raises(InputError, match="'native_sign' must be \\+1 or -1"):
        load_vehicle(_write(tmp_path, _HULL + bad))


def test_shipped_remus_files_name_every_actuator_in_command_order():
    for name in ref.VEHICLES:
        text = (VEH_DIR / f"{name}.toml").read_text(encoding="utf-8")
        names = re.findall(r'^name = "([\w-]+)"', text, flags=re.M)
        assert names[1:] == ["n", "delta_r", "delta_s"]
        veh = load_vehicle(name)
        assert [a.kind for a in veh.actuators] == ["propeller", "fin", "fin"]
        assert veh.actuators[1].axis == (0.0, 0.0, -1.0)
        assert veh.actuators[2].axis == (0.0, 1.0, 0.0)


def test_batch_on_several_cores_equals_each_vehicle_run_alone():
    # 3 x 20 000 steps: above the threshold, so the batch is split over the cores (threads);
    # each vehicle's log is bitwise its own run
    from auvsid.sim import simulator

    sim = Simulator("remus100-fossen", dt=0.05, current=(0.2, 1.0))
    n = 20_000
    assert 3 * n >= simulator._BATCH_THREAD_MIN_STEPS
    cmds = np.stack([ref.commands(n, 0.05, s, 1525.0, math.radians(15.0)) for s in (1, 2, 3)])
    logs = sim.run_batch(cmds, eta0=[0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
    for b in range(3):
        alone = sim.run(cmds[b], eta0=[0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
        assert np.array_equal(logs[b].nu, alone.nu) and np.array_equal(logs[b].eta, alone.eta)
        assert np.array_equal(logs[b].u_applied, alone.u_applied)
