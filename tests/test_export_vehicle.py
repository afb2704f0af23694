"""Exports of a vehicle: gz-sim Hydrodynamics parameters and the Fossen-style set."""

from __future__ import annotations

import re
import runpy
import tomllib
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.sim import load_vehicle
from auvsid.sim.export import (
    fossen_parameters,
    gazebo_hydrodynamics,
    gz_hydrodynamics_wrench,
    write_fossen_m,
    write_fossen_py,
)
from auvsid.sim.layout import Ix
from auvsid.sim.mmg import load_mmg
from auvsid.sim.params import _VEH_DIR

S_FLU = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
NU = np.array([1.2, 0.3, -0.2, 0.15, -0.1, 0.25])
NU_DOT = np.array([0.4, -0.3, 0.2, -0.5, 0.6, 0.1])


@pytest.fixture(scope="module")
def fossen():
    return load_vehicle("remus100-fossen")


@pytest.fixture(scope="module")
def prestero():
    return load_vehicle("remus100-prestero")


def _raw(name):
    return tomllib.loads((_VEH_DIR / f"{name}.toml").read_text(encoding="utf-8"))


# ----------------------------------------------------------------------- Fossen-style


def test_fossen_export_is_the_vehicles_numbers(fossen):
    fp = fossen_parameters(fossen)
    p = fossen.params
    assert fp["M_RB"] == fossen.matrix("MRB").tolist()
    assert fp["M_A"] == fossen.matrix("MA").tolist()
    assert fp["M_inv"] == fossen.matrix("MINV").tolist()
    assert fp["M"] == fossen.matrix("M").tolist()
    assert fp["D"] == np.diag(p[Ix.D_LIN : Ix.D_LIN + 6]).tolist()
    assert fp["D_speed_fade"] == [3.0, 3.0, 0.0, 0.0, 0.0, 0.0]
    raw = _raw("remus100-fossen")
    assert [fp["M_A"][i][i] for i in range(6)] == raw["added_mass"]["diagonal"]
    assert [fp["D"][i][i] for i in range(6)] == raw["damping"]["linear"]
    assert fp["r_bg"] == [0.0, 0.0, 0.02] and fp["W"] == fp["B"] == 304.3982666126004
    assert fp["quadratic"] == {}
    assert fp["lift_drag"]["CD_0"] == fossen.terms["lift_drag_CD0"]
    assert fp["lift_drag"]["CL_alpha"] == fossen.terms["lift_drag_CL_alpha"]
    assert fp["lift_drag"]["S"] == pytest.approx(0.7 * 1.6 * 0.19, rel=1e-15)
    assert fp["cross_flow"]["n_intervals"] == 20
    assert fp["cross_flow"]["coef"] == p[Ix.CF_COEF]
    n, rud, stn = fp["actuators"]
    assert (n["name"], rud["name"], stn["name"]) == ("n", "delta_r", "delta_s")
    assert [n["T"], rud["T"], stn["T"]] == list(fossen.time_constants)
    for fin in (rud, stn):
        nm = fin["name"]
        assert fin["B_delta"] == [fossen.terms[f"{nm}.{k}"] for k in "XYZKMN"]
        assert fin["X_dd"] == fossen.terms[f"{nm}.X_dd"]
    # Fossen's rudder: Y = -1/2 rho A C_L per q delta at x = -0.8 m, N = x Y
    y = -0.5 * 1026.0 * 0.0133 * 0.5
    assert rud["B_delta"][1] == pytest.approx(y, rel=1e-15)
    assert rud["B_delta"][5] == pytest.approx(-0.8 * y, rel=1e-15)
    for k in ("c_T0", "c_TJ", "c_Q0", "c_QJ"):
        assert n[k] == fossen.terms[f"n.{k}"]
    assert n["c_T0"] == pytest.approx(1026.0 * 0.14**4 * 0.4566, rel=1e-14)
    assert n["map"]["K_T0"] == 0.4566 and n["g_T"] == [1.0, 0.0, 0.0, 0.0, -0.0, 0.0]


def test_fossen_py_round_trip_and_sigma(fossen, tmp_path):
    sig = {"damping.linear[1]": 0.3, "actuators.delta_r.C_L_delta": 0.05}
    path = write_fossen_py(fossen, tmp_path / "remus.py", sigma=sig)
    assert runpy.run_path(str(path))["VEHICLE"] == fossen_parameters(fossen)
    text = path.read_text()
    # D_22 = damping.linear[1]: sigma 0.3; the rudder's Y per q delta is linear in C_L
    assert re.search(r"\[0\.0, 3\.0233510795768757, 0\.0, 0\.0, 0\.0, 0\.0\],  # sigma "
                     r"\[0\.0, 0\.3, 0\.0, 0\.0, 0\.0, 0\.0\]", text)
    y_sig = 0.5 * 1026.0 * 0.0133 * 0.05
    m = re.search(r"'B_delta': \[0\.0, -3\.41145, .*# sigma \[0\.0, ([0-9.e-]+),", text)
    assert float(m.group(1)) == pytest.approx(y_sig, rel=1e-5)
    assert "'C_L_delta': 0.5,  # sigma 0.05" in text
    with pytest.raises(InputError, match="exists"):
        write_fossen_py(fossen, path)


def _m_matrix(text, target):
    m = re.search(rf"^{re.escape(target)} = \[(.*?)\];", text, re.M)
    return [[float(x) for x in row.split(",")] for row in m.group(1).split(";")]


def test_fossen_m_holds_the_same_numbers(prestero, tmp_path):
    path = write_fossen_m(prestero, tmp_path / "prestero.m")
    text = path.read_text()
    fp = fossen_parameters(prestero)
    for key in ("M_RB", "M_A", "M_inv", "D", "C_A_mask"):
        assert _m_matrix(text, f"vehicle.{key}") == fp[key]
    assert re.search(r"^vehicle\.quadratic\.Y_vabsv = -1310\.0;", text, re.M)
    assert re.search(r"^vehicle\.quadratic\.Y_uv = -28\.6;", text, re.M)
    assert "vehicle.actuators = cell(1, 3);" in text
    assert re.search(r"^vehicle\.actuators\{2\}\.name = 'delta_r';", text, re.M)
    b = _m_matrix(text, "vehicle.actuators{2}.B_delta")[0]
    assert b == fp["actuators"][1]["B_delta"] and b[1] == -9.64  # native_sign -1 applied


# ----------------------------------------------------------------------- gz-sim


def _params_of(xml):
    root = ET.fromstring(xml)
    return root, {c.tag: c.text for c in root}


def test_gazebo_sdf_parses_with_gz_names(prestero):
    gz = gazebo_hydrodynamics(prestero, frame="frd")
    root, kids = _params_of(gz.xml)
    assert root.tag == "plugin"
    assert root.attrib == {"filename": "gz-sim-hydrodynamics-system",
                           "name": "gz::sim::systems::Hydrodynamics"}
    assert kids["link_name"] == "base_link" and float(kids["water_density"]) == 1030.0
    for nm in ("xDotU", "yDotV", "zDotW", "kDotP", "mDotQ", "nDotR", "xU", "yV", "zW", "kP",
               "mQ", "nR", "xUabsU", "yVabsV", "zWabsW", "kPabsP", "mQabsQ", "nRabsR"):
        assert nm in kids
    assert {k: float(kids[k]) for k in gz.parameters} == gz.parameters
    MA = prestero.matrix("MA")
    # gz takes the derivative with its sign: xDotU = X_udot = -M_A[0, 0]
    assert gz.parameters["xDotU"] == -0.93 == -MA[0, 0]
    assert gz.parameters["yDotR"] == -MA[1, 5] == 1.93
    assert gz.parameters["xUabsU"] == -1.62 and gz.parameters["yVabsV"] == -1310.0
    assert gz.parameters["yUV"] == -28.6 and gz.parameters["xWQ"] == -35.5
    assert kids["disable_coriolis"] == "true"  # Prestero's C_A is in the X_wq ... terms
    assert not any("Coriolis" in u for u in gz.unrepresented)


def _prestero_forces(nu):
    """Prestero's force sums from the raw file (F_ab nu_a nu_b, F_a|a| nu_a|nu_a|)."""
    vel = "uvwpqr"
    f = np.zeros(6)
    for key, c in _raw("remus100-prestero")["hydrodynamics"].items():
        m = re.fullmatch(r"([XYZKMN])_([uvwpqr])(?:\|([uvwpqr])\||([uvwpqr]))", key)
        i, a = "XYZKMN".index(m.group(1)), vel.index(m.group(2))
        f[i] += c * (nu[a] * abs(nu[a]) if m.group(3) else nu[a] * nu[vel.index(m.group(4))])
    return f


def test_gz_force_law_reproduces_the_vehicle_terms(prestero, fossen):
    gz = gazebo_hydrodynamics(prestero, frame="frd")
    damp = gz_hydrodynamics_wrench(gz.parameters, NU, np.zeros(6), disable_coriolis=True)
    assert np.allclose(damp, _prestero_forces(NU), rtol=1e-13, atol=1e-13)
    am = gz_hydrodynamics_wrench(gz.parameters, np.zeros(6), NU_DOT, disable_coriolis=True)
    assert np.allclose(am, -prestero.matrix("MA") @ NU_DOT, rtol=1e-14, atol=1e-14)
    # Fossen's REMUS: linear damping -D nu (its value at rest)
    gf = gazebo_hydrodynamics(fossen, frame="frd")
    lin = gz_hydrodynamics_wrench(gf.parameters, NU, np.zeros(6), disable_coriolis=True)
    assert np.allclose(lin, -fossen.params[Ix.D_LIN : Ix.D_LIN + 6] * NU, rtol=1e-14)


def test_flu_axes_are_the_same_physics(tmp_path):
    # Prestero's set plus three terms that are odd under the rotation by pi about x
    text = (_VEH_DIR / "remus100-prestero.toml").read_text()
    text = text.replace("[hydrodynamics]\n", '[hydrodynamics]\nY_uu = 2.0\n"X_v|v|" = 1.5\n')
    text = text.replace("[added_mass]\n", "[added_mass]\nX_vdot = -0.5\n")
    (tmp_path / "odd.toml").write_text(text)
    veh = load_vehicle(tmp_path / "odd.toml")
    frd = gazebo_hydrodynamics(veh, frame="frd").parameters
    flu = gazebo_hydrodynamics(veh, frame="flu").parameters
    w_frd = gz_hydrodynamics_wrench(frd, NU, NU_DOT, disable_coriolis=True)
    w_flu = gz_hydrodynamics_wrench(flu, S_FLU * NU, S_FLU * NU_DOT, disable_coriolis=True)
    assert np.allclose(w_flu, S_FLU * w_frd, rtol=1e-13, atol=1e-12)
    assert flu["xDotU"] == frd["xDotU"] and flu["yDotR"] == frd["yDotR"]  # even terms
    assert flu["yUU"] == -frd["yUU"] == -2.0  # s_y s_u s_u = -1
    assert flu["xVabsV"] == -frd["xVabsV"] == -1.5  # s_x s_v = -1
    assert flu["xDotV"] == -frd["xDotV"] == 0.25  # M_A[0, 1] = 0.5 (0.5 + 0), symmetrised


def test_unrepresented_terms_are_listed(fossen):
    gz = gazebo_hydrodynamics(fossen, sigma={"damping.linear[0]": 0.1})
    un = "\n".join(gz.unrepresented)
    for what in ("damping.speed_fade[0]", "damping.speed_fade[1]", "hull lift and drag",
                 "cross-flow", "added-mass Coriolis", "actuators.n ", "actuators.delta_r ",
                 "actuators.delta_s ", "restoring forces"):
        assert what in un
    assert gz.xml.count("NOT REPRESENTED") == len(gz.unrepresented)
    _, kids = _params_of(gz.xml)
    assert kids["disable_coriolis"] == "true"  # masked C_A: gz's own is not the vehicle's
    assert re.search(r"<xU>-1\.5934146784569005</xU> <!-- sigma 0\.1 -->", gz.xml)
    assert "sigma" not in gz.xml.split("<yV>")[1].split("\n")[0]
    kept = gazebo_hydrodynamics(fossen, coriolis="gz")
    assert "disable_coriolis" not in _params_of(kept.xml)[1]
    assert any("kept as gz forms it" in u for u in kept.unrepresented)


def test_fluid_added_mass_form(prestero):
    gz = gazebo_hydrodynamics(prestero, added_mass="fluid_added_mass")
    assert not any("Dot" in k for k in gz.parameters)
    fam = ET.fromstring(gz.inertial_xml).find("fluid_added_mass")
    vals = {c.tag: float(c.text) for c in fam}
    MA = prestero.matrix("MA")
    assert len(vals) == 21 and vals["xx"] == MA[0, 0] and vals["yr"] == MA[1, 5]  # s_y s_r = 1
    assert vals["zq"] == MA[2, 4]
    assert any("count twice" in u for u in gz.unrepresented)  # Prestero's C_A is explicit


def test_bad_input(fossen):
    with pytest.raises(InputError, match="frame"):
        gazebo_hydrodynamics(fossen, frame="ned")
    with pytest.raises(InputError, match=r"unknown coefficient 'damping\.linaer\[0\]'"):
        gazebo_hydrodynamics(fossen, sigma={"damping.linaer[0]": 0.1})
    with pytest.raises(InputError, match="6-DOF Vehicle"):
        fossen_parameters(load_mmg("kvlcc2-mmg"))
    with pytest.raises(InputError, match=r"\.m"):
        write_fossen_m(fossen, "vehicle.txt")


def test_gz_coriolis_is_not_the_vehicles():
    """gz's Cmat (transcribed) with the signed derivatives gives the surge-yaw Munk force
    Y = +a_11 u r; the vehicle's Kirchhoff -C_A(nu) nu gives -a_11 u r (Fossen 2021, eq.
    6.43): the export disables gz's term and says so."""
    from auvsid.sim.export import _vehicle_coriolis

    rov = load_vehicle("bluerov2-heavy")
    gz = gazebo_hydrodynamics(rov, frame="frd")
    dots = {k: v for k, v in gz.parameters.items() if "Dot" in k}
    nu = np.array([0.7, 0.0, 0.0, 0.0, 0.0, 0.3])
    theirs = (gz_hydrodynamics_wrench(dots, nu, np.zeros(6))
              - gz_hydrodynamics_wrench(dots, nu, np.zeros(6), disable_coriolis=True))
    a11 = rov.matrix("MA")[0, 0]
    assert theirs[1] == pytest.approx(a11 * 0.7 * 0.3, rel=1e-14)
    assert _vehicle_coriolis(rov.params, nu)[1] == pytest.approx(-a11 * 0.7 * 0.3, rel=1e-14)
    for name in ("remus100-fossen", "torpedo-fossen", "bluerov2-heavy"):  # Kirchhoff C_A
        gz = gazebo_hydrodynamics(load_vehicle(name))
        assert _params_of(gz.xml)[1]["disable_coriolis"] == "true"
        assert any(u.startswith("added-mass Coriolis") for u in gz.unrepresented)


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@pytest.mark.parametrize("name", ["remus100-fossen", "remus100-prestero"])
def test_inertial_gives_back_the_rigid_body(name):
    veh = load_vehicle(name)
    for frame, s3 in (("frd", np.ones(3)), ("flu", np.array([1.0, -1.0, -1.0]))):
        root = ET.fromstring(gazebo_hydrodynamics(veh, frame=frame).inertial_xml)
        m = float(root.find("mass").text)
        r = s3 * np.array([float(x) for x in root.find("pose").text.split()[:3]])
        tags = {c.tag: float(c.text) for c in root.find("inertia")}
        icg = np.array([[tags["ixx"], tags["ixy"], tags["ixz"]],
                        [tags["ixy"], tags["iyy"], tags["iyz"]],
                        [tags["ixz"], tags["iyz"], tags["izz"]]])
        icg = s3[:, None] * icg * s3[None, :]
        S = _skew(r)  # M_RB about the CO from the CG's (Fossen 2021, ch. 3)
        mrb = np.block([[m * np.eye(3), -m * S], [m * S, icg - m * S @ S]])
        assert np.allclose(mrb, veh.matrix("MRB"), rtol=0, atol=1e-13)
        assert root.find("fluid_added_mass") is None


def test_gz_thruster_gives_the_bollard_thrust(fossen, prestero):
    for veh, thrust in ((fossen, 0.9 * 1026.0 * 0.14**4 * 0.4566 * (1525.0 / 60.0) ** 2),
                        (prestero, 3.86)):  # (1 - t) rho D^4 K_T0 n^2; Prestero: X_prop
        gz = gazebo_hydrodynamics(veh)
        root = ET.fromstring(gz.thruster_xml["n"])
        assert root.attrib == {"filename": "gz-sim-thruster-system",
                               "name": "gz::sim::systems::Thruster"}
        v = {c.tag: c.text for c in root}
        omega = 2.0 * np.pi * veh.limits.n_max_rpm / 60.0
        f = (float(v["fluid_density"]) * float(v["thrust_coefficient"])
             * float(v["propeller_diameter"]) ** 4 * omega**2)  # gz: rho C_T D^4 omega^2
        assert f == pytest.approx(thrust, rel=1e-13)
        assert float(v["max_thrust_cmd"]) == pytest.approx(thrust, rel=1e-13)
        assert v["joint_name"] == "n_joint"
    un = "\n".join(gazebo_hydrodynamics(fossen).unrepresented)
    assert "advance-speed term" in un and "shaft torque" in un and "lag T = 1.0 s" in un
    assert "propeller_diameter = 1 m" in "\n".join(gazebo_hydrodynamics(prestero).unrepresented)
    assert gazebo_hydrodynamics(load_vehicle("bluerov2-heavy")).thruster_xml == {}  # PWM maps
