"""Coefficient names, with_coefficients through the loader, and the vehicle writer."""

from __future__ import annotations

import re
import tomllib

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.sim import (
    KNOWN_VEHICLES,
    coefficient_names,
    coefficient_values,
    load_vehicle,
    with_coefficients,
    write_vehicle_toml,
)
from auvsid.sim.layout import OFF
from auvsid.sim.mmg import load_mmg
from auvsid.sim.params import _VEH_DIR


def _raw(name):
    return tomllib.loads((_VEH_DIR / f"{name}.toml").read_text(encoding="utf-8"))


def _lookup(data, dotted):
    """An independent reading of a dotted name in the raw TOML: actuators by their name."""
    node = data
    for part in dotted.split("."):
        m = re.fullmatch(r"(.+?)(?:\[(\d+)\])?", part)
        key, idx = m.group(1), m.group(2)
        if isinstance(node, list):
            (node,) = [e for e in node if e["name"] == key]
        else:
            node = node[key]
        if idx is not None:
            node = node[int(idx)]
    return node


def _bits(a):
    return np.asarray(a, dtype=float).view(np.uint64)


@pytest.mark.parametrize("name", KNOWN_VEHICLES)
def test_names_of_each_shipped_file(name):
    veh = load_vehicle(name)
    names = coefficient_names(veh)
    assert len(names) == len(set(names))
    raw = _raw(name)
    vals = coefficient_values(veh, names)
    assert np.array_equal(vals, [float(_lookup(raw, n)) for n in names])
    for n in names:  # no label, limit, sign, unit vector or structural integer
        assert not n.startswith(("vehicle.", "hull.", "limits.", "conventions."))
        assert not re.search(r"\.(limit|limit_deg|neutral|axis|direction|native_sign)(\[|$)", n)
        assert "coriolis_zero" not in n and "n_intervals" not in n
    for act in veh.actuators:
        assert f"actuators.{act.name}.time_constant_s" in names


def test_names_of_remus_fossen_and_prestero():
    f = coefficient_names(load_vehicle("remus100-fossen"))
    for n in ("damping.linear[4]", "added_mass.diagonal[1]", "lift_drag.C_d", "cross_flow.C_d2D",
              "actuators.delta_r.C_L_delta", "actuators.delta_r.time_constant_s",
              "actuators.n.map.K_T0", "damping.speed_fade[0]", "rigid_body.r_g[2]"):
        assert n in f
    # the file's coefficients counted section by section
    raw = _raw("remus100-fossen")
    count = (2 + 3 + 9 + 6 + 12  # environment, m W B, r_g r_b inertia, M_A, D
             + 5 + 3  # lift_drag, cross_flow
             + 3 + 1 + 9  # n: position, T, map numbers
             + 2 * (3 + 1 + 3))  # fins: position, T, area C_L C_D
    assert len(raw["actuators"]) == 3 and len(f) == count
    p = coefficient_names(load_vehicle("remus100-prestero"))
    assert "added_mass.Y_rdot" in p and "hydrodynamics.N_r|r|" in p
    assert "actuators.delta_r.coefficients.Y" in p and "actuators.n.map.thrust_N" in p
    assert "added_mass.diagonal[1]" not in p


def test_added_mass_changes_M_and_MINV_consistently():
    veh = load_vehicle("remus100-fossen")
    new = with_coefficients(veh, {"added_mass.diagonal[1]": 40.0})
    dm = 40.0 - 29.43763661573727
    M0, M1 = veh.matrix("M"), new.matrix("M")
    expect = M0.copy()
    expect[1, 1] += dm
    assert np.allclose(M1, expect, rtol=0, atol=1e-12)
    assert np.allclose(new.matrix("MINV") @ M1, np.eye(6), atol=1e-12)
    assert not np.allclose(new.matrix("MINV"), veh.matrix("MINV"))
    assert np.array_equal(new.matrix("MRB"), veh.matrix("MRB"))
    # nothing else of the kernel vector moves except M_A, M^-1 (and what reads them)
    changed = np.flatnonzero(new.params != veh.params)
    blocks = [range(OFF["MA"], OFF["MA"] + 36), range(OFF["MINV"], OFF["MINV"] + 36)]
    assert all(any(i in b for b in blocks) for i in changed)
    assert veh.matrix("M")[1, 1] == M0[1, 1]  # the original is untouched


def test_fin_lift_follows_its_slope():
    veh = load_vehicle("remus100-fossen")
    new = with_coefficients(veh, {"actuators.delta_r.C_L_delta": 0.6})
    assert new.terms["delta_r.Y"] == pytest.approx(veh.terms["delta_r.Y"] * 0.6 / 0.5, rel=1e-14)
    assert new.terms["delta_r.N"] == pytest.approx(veh.terms["delta_r.N"] * 0.6 / 0.5, rel=1e-14)
    assert new.terms["delta_s.Z"] == veh.terms["delta_s.Z"]
    lag = with_coefficients(veh, {"actuators.n.time_constant_s": 2.0})
    assert lag.time_constants == (2.0, 0.1, 0.1)


@pytest.mark.parametrize("name", KNOWN_VEHICLES)
def test_with_then_write_then_load_is_bitwise(name, tmp_path):
    veh = load_vehicle(name)
    names = coefficient_names(veh)
    rng = np.random.default_rng(19)
    pick = [n for n in names if "damping" in n or "time_constant" in n or "C_L" in n][:4]
    vals = coefficient_values(veh, pick) * (1.0 + 0.3 * rng.uniform(-1, 1, len(pick)))
    new = with_coefficients(veh, dict(zip(pick, vals, strict=True)))
    assert np.array_equal(coefficient_values(new, pick), vals)
    sigma = {n: 0.01 * abs(v) + 1e-3 for n, v in zip(pick, vals, strict=True)}
    prov = {n: "test: perturbed" for n in pick}
    path = write_vehicle_toml(new, tmp_path / "cal.toml", sigma=sigma, provenance=prov,
                              name=f"{name}-cal")
    back = load_vehicle(path)
    assert back.name == f"{name}-cal"
    assert np.array_equal(_bits(back.params), _bits(new.params))
    assert dict(back.terms) == dict(new.terms)
    assert dict(back.source_dict["calibration"]["sigma"]) == sigma
    assert dict(back.source_dict["calibration"]["provenance"]) == prov
    text = path.read_text()
    assert "[calibration.sigma]" in text and "# sigma" in text
    # a calibrated file is a vehicle like any other: names, change, write again
    again = write_vehicle_toml(back, tmp_path / "again.toml")
    assert np.array_equal(_bits(load_vehicle(again).params), _bits(new.params))
    with pytest.raises(InputError, match="exists"):
        write_vehicle_toml(new, path)
    write_vehicle_toml(new, path, overwrite=True)


def test_source_dict_is_read_only():
    veh = load_vehicle("remus100-fossen")
    with pytest.raises(TypeError):
        veh.source_dict["damping"]["linear"] = [0.0] * 6
    assert isinstance(veh.source_dict["damping"]["linear"], tuple)


def test_bad_names_and_values():
    veh = load_vehicle("remus100-fossen")
    with pytest.raises(InputError, match=r"unknown coefficient 'damping\.linaer\[4\]'.*"
                                         r"damping\.linear\[4\]"):
        with_coefficients(veh, {"damping.linaer[4]": 1.0})
    with pytest.raises(InputError, match=r"'hull\.length' is not a coefficient: the box"):
        coefficient_values(veh, ["hull.length"])
    with pytest.raises(InputError, match="operating limit"):
        with_coefficients(veh, {"actuators.delta_r.limit_deg": 20.0})
    with pytest.raises(InputError, match=r"unknown coefficient 'damping\.linear\[6\]'"):
        with_coefficients(veh, {"damping.linear[6]": 1.0})
    with pytest.raises(InputError, match=r"'rigid_body\.mass' must be > 0"):
        with_coefficients(veh, {"rigid_body.mass": -1.0})
    with pytest.raises(InputError, match="not positive definite"):
        with_coefficients(veh, {"added_mass.diagonal[0]": -1000.0})
    with pytest.raises(InputError, match="must be a real number"):
        with_coefficients(veh, {"lift_drag.C_d": "0.4"})


def test_calibration_section_is_checked(tmp_path):
    veh = load_vehicle("remus100-fossen")
    with pytest.raises(InputError, match=r"sigma.*'damping\.linaer\[0\]'.*damping\.linear\[0\]"):
        write_vehicle_toml(veh, tmp_path / "a.toml", sigma={"damping.linaer[0]": 1.0})
    with pytest.raises(InputError, match=">= 0"):
        write_vehicle_toml(veh, tmp_path / "a.toml", sigma={"damping.linear[0]": -1.0})
    assert not (tmp_path / "a.toml").exists()
    text = (_VEH_DIR / "remus100-fossen.toml").read_text() + (
        '\n[calibration.sigma]\n"damping.linear[9]" = 0.1\n')
    (tmp_path / "b.toml").write_text(text)
    with pytest.raises(InputError, match=r"\[calibration\]\.sigma: unknown coefficient"):
        load_vehicle(tmp_path / "b.toml")


def test_mmg_ship_names_change_and_write(tmp_path):
    ship = load_mmg("kvlcc2-mmg")
    names = coefficient_names(ship)
    assert "hull_forces.Y_v_dash" in names and "propeller.k_2" in names
    assert "hull.length" not in names and "rudder.limit_deg" not in names
    new = with_coefficients(ship, {"hull_forces.Y_v_dash": -0.3, "added_mass.m_y_dash": 0.25})
    assert new["Y_v"] == -0.3
    assert new["m_y"] == pytest.approx(ship["m_y"] * 0.25 / 0.223, rel=1e-14)
    path = write_vehicle_toml(new, tmp_path / "ship.toml", sigma={"hull_forces.Y_v_dash": 0.01})
    back = load_mmg(path)
    assert np.array_equal(_bits(back.params), _bits(new.params))
    assert back.coefficients["calibration"]["sigma"] == {"hull_forces.Y_v_dash": 0.01}


def test_earlier_format_file(tmp_path):
    from pathlib import Path

    path = Path(__file__).parent / "data" / "remus_reference_fossen_earlier_format.toml"
    veh = load_vehicle(path)
    names = coefficient_names(veh)
    assert "propeller.K_T0" in names and "actuators.T_delta_r_s" in names
    assert "actuators.delta_r_max_deg" not in names  # a limit
    new = with_coefficients(veh, {"fins.C_L_delta_r": 0.55, "actuators.T_delta_r_s": 0.2})
    assert new.time_constants[1] == 0.2
    assert new.terms["delta_r.Y"] == pytest.approx(veh.terms["delta_r.Y"] * 1.1, rel=1e-14)
    back = load_vehicle(write_vehicle_toml(new, tmp_path / "legacy.toml"))
    assert np.array_equal(_bits(back.params), _bits(new.params))


def test_vehicle_pickles_and_copies_bitwise():
    import copy
    import pickle

    veh = with_coefficients(load_vehicle("torpedo-fossen"), {"damping.linear[5]": 8.0})
    for back in (pickle.loads(pickle.dumps(veh)), copy.deepcopy(veh)):
        assert np.array_equal(_bits(back.params), _bits(veh.params))
        assert not back.params.flags.writeable
        assert dict(back.terms) == dict(veh.terms) and back.actuators == veh.actuators
        assert repr(back.limits) == repr(veh.limits) and back.name == veh.name  # NaN limits
        assert coefficient_values(back, ["damping.linear[5]"])[0] == 8.0
        with pytest.raises(TypeError):
            back.source_dict["damping"] = {}
