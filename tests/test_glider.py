"""The Slocum glider's steady-state flight model (auvsid.calibrate.glider) and its field record
(auvsid.datasets.slocum).

Reference values: the closed forms of the steady-state balance (Merckelbach et al. 2019,
J. Atmos. Oceanic Technol. 36, 281-296; docs/theory/glider.md, eqs. (A), (U), (W)) worked by
hand below; the wing lift slope of Whicker & Fehlner (1958) for A = 7, Ω = 43°, which
``gliderflight`` 1.2.1 (``ModelParameters.awEstimate``) also gives as 3.73427; and, where the
``bench`` extra is installed, ``gliderflight``'s own vertical speed on the same record. The
record is read where it lies (``$AUVSID_DATASETS``, default ``../shared/datasets``); without it
those tests are skipped.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from auvsid import datasets as ds
from auvsid._validation import InputError
from auvsid.calibrate.glider import (
    FREE_NAMES,
    G,
    GliderParameters,
    angle_of_attack,
    calibrate_glider,
    flight_jacobian,
    net_buoyancy,
    predict_flight,
    pressure_window,
    steady_flight,
    vertical_speed_from_pressure,
    wing_lift_slope,
)
from auvsid.datasets.slocum import read_slocum, segment_profiles, slocum_glider

REPO = Path(__file__).resolve().parents[1]
ROOT = Path(os.environ.get(ds.ENV_VAR) or REPO.parent / "shared" / "datasets")
BENCH = REPO / "bench" / "results" / "glider.json"
RHO0 = 1004.0  # the peer example's ρ_0 for this (Baltic) record


@pytest.fixture(scope="module")
def record():
    if not (ROOT / "slocum_glider").is_dir():
        pytest.skip(f"Slocum glider data not found in {ROOT} (set {ds.ENV_VAR})")
    return slocum_glider(ROOT)


def _synthetic(seed=0, n=600):
    """A record with varied pitch, pressure, density and buoyancy drive (dives and climbs)."""
    rng = np.random.default_rng(seed)
    sign = np.where(np.arange(n) % 200 < 100, -1.0, 1.0)
    return {"time": np.arange(n, dtype=float),
            "pitch": sign * (0.30 + 0.25 * rng.random(n)),
            "pressure": 1.0 + 2.5 * rng.random(n),
            "density": 1004.5 + 1.5 * rng.random(n),
            "buoyancy_drive": sign * (200.0 + 100.0 * rng.random(n))}


# ---------------------------------------------------------------- the model's equations


def test_wing_lift_slope_by_hand():
    # tan 43° = 0.9325151; 49 (1 + 0.8695845) + 4 = 95.609641; sqrt = 9.7780182;
    # 2π·7 / (2 + 9.7780182) = 43.982297 / 11.7780182 = 3.734270
    assert wing_lift_slope(7.0, math.radians(43.0)) == pytest.approx(3.734270, abs=2e-6)


def test_neutral_buoyancy_gives_no_flight():
    """ρ V_g = m_g, no pumped volume, ε = 0: F_B - F_g = 0 (B), hence U = w = 0 (U) at any
    pitch."""
    p = GliderParameters(mg=70.0, Vg=70.0 / 1010.0, epsilon=0.0)
    pitch = np.array([-0.5, -0.3, 0.2, 0.45])
    fl = steady_flight(pitch, np.full(4, 2e5), np.full(4, 1010.0), np.zeros(4), p)
    assert np.allclose(fl.buoyancy, 0.0, atol=1e-12)
    assert np.all(fl.U == 0.0) and np.all(fl.w == 0.0)
    assert np.all(np.sign(fl.alpha) == np.sign(pitch))


def test_closed_form_speed_by_hand():
    """A case built backwards: θ = 0.4 rad, α = 0.05 rad, a = a_h + a_w = 7.5, C_d1 = 10 make
    (A) hold for C_d0 = a α tan(θ + α) - C_d1 α² = 0.375 · 0.4830550 - 0.025 = 0.1561456.
    200 cc of buoyancy in ρ = 1000 kg/m^3 (ε = 0): F_B - F_g = 9.81 · 1000 · 2e-4 = 1.962 N.
    (U): U² = 2 · 1.962 · sin 0.45 / (1000 · 0.1 · (0.1561456 + 0.025))
    = 1.706805 / 18.11456 = 0.0942228, U = 0.306957 m/s;
    (W): w = U sin 0.45 = 0.133516 m/s, u = U cos 0.45 = 0.276399 m/s."""
    aw = wing_lift_slope()
    Cd0 = 7.5 * 0.05 * math.tan(0.45) - 10.0 * 0.05**2
    assert Cd0 == pytest.approx(0.1561456, abs=1e-7)
    p = GliderParameters(mg=70.0, Vg=0.07, Cd0=Cd0, Cd1=10.0, ah=7.5 - aw, epsilon=0.0)
    pitch = np.array([0.4, -0.4])
    vbp = np.array([2e-4, -2e-4])
    fl = steady_flight(pitch, np.zeros(2), np.full(2, 1000.0), vbp, p)
    assert np.allclose(fl.alpha, [0.05, -0.05], atol=1e-13)
    assert fl.buoyancy[0] == pytest.approx(1.962, rel=1e-12)
    assert fl.U == pytest.approx([0.306957, 0.306957], abs=2e-6)
    assert fl.w == pytest.approx([0.133516, -0.133516], abs=2e-6)
    assert fl.u == pytest.approx([0.276399, 0.276399], abs=2e-6)
    # a wrong sign (buoyant while pitched down) has no steady glide: U = 0
    stall = steady_flight(np.array([-0.4]), np.zeros(1), np.full(1, 1000.0), vbp[:1], p)
    assert stall.U[0] == 0.0


def test_compressibility_and_pressure_rate_by_hand():
    # (B) with ε = 5e-10 1/Pa at 30 dbar = 3e5 Pa: ΔV = -V_g ε p = -0.07 · 1.5e-4 = -1.05e-5 m^3
    p = GliderParameters(mg=70.0, Vg=0.07, epsilon=5e-10)
    B = net_buoyancy(np.array([3e5]), np.array([1000.0]), np.zeros(1), p)
    assert B[0] == pytest.approx(G * (1000.0 * 0.07 * (1 - 1.5e-4) - 70.0), rel=1e-12)
    assert B[0] == pytest.approx(-0.103005, abs=1e-6)
    # (P): 0.01 bar per second is 1000 Pa/s; / (1004 · 9.81) = 1000 / 9849.24 = 0.1015306 m/s down
    w = vertical_speed_from_pressure(np.arange(5.0), 1.0 + 0.01 * np.arange(5.0), 1004.0)
    assert w == pytest.approx(np.full(5, -0.1015306), abs=1e-7)


def test_angle_of_attack_is_a_root_and_the_smallest():
    a = 3.8 + wing_lift_slope()
    pitch = np.linspace(0.2, 1.0, 41)
    alpha = angle_of_attack(pitch, 0.15, 10.5, a)
    f = 0.15 + 10.5 * alpha**2 - a * alpha * np.tan(pitch + alpha)
    assert np.max(np.abs(f)) < 1e-12
    # no sign change of the residual below the root (a fine scan)
    for th, al in zip(pitch[::8], alpha[::8], strict=True):
        x = np.linspace(0.0, al, 2001)[:-1]
        assert np.all(0.15 + 10.5 * x**2 - a * x * np.tan(th + x) > 0)
    assert np.array_equal(angle_of_attack(-pitch, 0.15, 10.5, a), -alpha)
    assert angle_of_attack(np.zeros(1), 0.15, 10.5, a)[0] == 0.0


def test_jacobian_matches_central_differences():
    rec = _synthetic(1, 200)
    args = (rec["pitch"], rec["pressure"] * 1e5, rec["density"], rec["buoyancy_drive"] * 1e-6)
    p = GliderParameters(mg=70.08, Cd0=0.16)
    for speed in (False, True):
        J, _ = flight_jacobian(*args, p, FREE_NAMES, speed=speed)
        for j, name in enumerate(FREE_NAMES):
            v = getattr(p, name)
            h = (1e-4 if name == "epsilon" else 1e-7) * v  # ε p ~ 1e-4: a larger step
            fp = steady_flight(*args, p.with_values(**{name: v + h}))
            fm = steady_flight(*args, p.with_values(**{name: v - h}))
            fd = ((fp.U - fm.U) if speed else (fp.w - fm.w)) / (2 * h)
            tol = 1e-6 * np.abs(fd) + 1e-8 * np.max(np.abs(fd))
            assert np.all(np.abs(J[:, j] - fd) <= tol), (name, speed)


# ---------------------------------------------------------------- calibration


@pytest.mark.parametrize("free, with_U", [(("Cd0", "mg"), False), (("Cd0", "Vg", "ah"), False),
                                         (("Cd0", "mg", "ah"), True)])
def test_noise_free_recovery_is_exact(free, with_U):
    rec = _synthetic(2)
    true = GliderParameters(mg=70.04, Vg=70.0 / 1004.0 * 0.9995, Cd0=0.18, ah=4.4)
    fl = predict_flight(rec, true)[0]
    U = np.where(np.arange(fl.U.size) % 3 == 0, fl.U, np.nan) if with_U else None
    start = GliderParameters()  # the free ones from the default start, the others true
    prior = true.with_values(**{name: getattr(start, name) for name in free})
    cal = calibrate_glider(rec, free=free, prior=prior, w_measured=fl.w, U_measured=U)
    for name in free:
        assert cal.values[name] == pytest.approx(getattr(true, name), rel=1e-9), name
    assert cal.rms < 1e-12 and (cal.rms_speed is None) == (not with_U)
    assert cal.undetermined == ()


def test_sigma_covers_the_truth_with_white_noise():
    rec = _synthetic(3, 1500)
    true = GliderParameters(mg=70.04, Cd0=0.18)
    rng = np.random.default_rng(7)
    w = predict_flight(rec, true)[0].w + 0.01 * rng.standard_normal(1500)
    cal = calibrate_glider(rec, w_measured=w)
    for name in ("Cd0", "mg"):
        assert abs(cal.values[name] - getattr(true, name)) < 4 * cal.sigma[name], name
    assert 0.0 < cal.sigma["Cd0"] < 0.01 and 0.0 < cal.sigma["mg"] < 0.01
    assert cal.rms == pytest.approx(0.01, rel=0.1)


def test_real_record_held_out_dives(record):
    """Calibrated on cycles 0-8 (the peer example's free set and start), scored on the
    held-out cycles 9-17 between 10 and 35 dbar (the bench's chronological split): the
    measured RMS is 0.0415 m/s, the bound 0.045; the prior's is 0.053."""
    train, test = record.select(cycles=range(9)), record.select(cycles=range(9, 18))
    w_p = vertical_speed_from_pressure(record.time, record.pressure, RHO0)
    cal = calibrate_glider(record, select=train, w_measured=w_p)
    win = pressure_window(record.pressure) & test
    w = predict_flight(record, cal.parameters)[0].w
    rms = float(np.sqrt(np.mean((w - w_p)[win] ** 2)))
    w0 = predict_flight(record, GliderParameters())[0].w
    rms0 = float(np.sqrt(np.mean((w0 - w_p)[win] ** 2)))
    assert rms < 0.045 and rms < 0.85 * rms0
    assert 0.14 < cal.values["Cd0"] < 0.16 and 70.05 < cal.values["mg"] < 70.15
    assert 0 < cal.sigma["mg"] < 0.01 and 0 < cal.sigma["Cd0"] < 0.01
    if BENCH.is_file():  # the bench's numbers are this code's
        b = json.loads(BENCH.read_text())
        blk = b["splits"]["chronological"]["free_sets"]["Cd0+mg"]
        assert blk["auvsid"]["test"]["rms_w"] == pytest.approx(rms, rel=1e-6)
        acc = b["acceptance"]
        assert acc["met"] and acc["auvsid_test_rms_w"] <= acc["gliderflight_test_rms_w"]
        # one model, one criterion: the two tools' held-out scores agree on every split, to
        # 1e-6 with the determined pair (C_d0, m_g), to 1e-3 with the undetermined four
        assert acc["largest_relative_difference"] < 1e-3
        for split in b["splits"].values():
            o = split["free_sets"]["Cd0+mg"]
            assert abs(o["test_rms_w_difference"]) < 1e-6 * o["gliderflight"]["test"]["rms_w"]
        # and auvsid's optimiser never stops above the peer's on the training criterion
        assert acc["auvsid_criterion_not_above_peer_everywhere"]
        assert b["physics_check"]["max_abs_w_difference"] < 1e-6


def test_real_record_what_w_and_the_adcp_determine(record):
    """From w alone the lift slope is not determined (at the fitted point w is stationary in
    the angle of attack: its column of the Jacobian vanishes); the ADCP's speed through water
    fixes it (3.42 ± 0.24 /rad measured on cycles 0-8; the peer's default is 3.8)."""
    train = record.select(cycles=range(9))
    w_p = vertical_speed_from_pressure(record.time, record.pressure, RHO0)
    free = ("Cd0", "mg", "ah")
    cal = calibrate_glider(record, free=free, select=train, w_measured=w_p)
    assert "ah" in cal.undetermined and "mg" not in cal.undetermined
    cal = calibrate_glider(record, free=free, select=train, w_measured=w_p,
                           U_measured=record.U_adcp)
    assert cal.undetermined == ()
    assert 3.0 < cal.values["ah"] < 3.9 and cal.sigma["ah"] < 0.5
    assert 0.012 < cal.rms_speed < 0.02  # U - U_adcp on the training dives, m/s


def test_same_vertical_speed_as_gliderflight(record):
    """Two routes, one model: gliderflight's SteadyStateGliderModel on the same record and
    coefficients predicts the same w to 1e-6 m/s between 10 and 35 dbar (its angle of attack
    is interpolated from a table of 100 pitch values, hence not to machine precision)."""
    gf = pytest.importorskip("gliderflight")
    gm = gf.SteadyStateGliderModel(rho0=RHO0)
    p = GliderParameters(mg=70.1, Cd0=0.16)
    gm.define(ah=p.ah, Cd1=p.Cd1, Cd0=p.Cd0, mg=p.mg, Vg=p.Vg)
    gm.solve(dict(time=record.time, pressure=record.pressure, pitch=record.pitch,
                  buoyancy_change=record.buoyancy_drive, density=record.density))
    fl, _ = predict_flight(record, p)
    win = pressure_window(record.pressure)
    assert gm.aw == pytest.approx(p.aw, rel=1e-14)
    assert np.max(np.abs(np.asarray(gm.modelresult.w) - fl.w)[win]) < 1e-6


# ---------------------------------------------------------------- the record


def test_record_and_profiles(record):
    n = record.time.size
    assert n == 13140 and int(np.isnan(record.U_adcp).sum()) == 9106
    assert record.n_profiles == 37 and int(record.cycle.max()) == 17
    d = np.array([record.direction[record.profile == k][0] for k in range(record.n_profiles)])
    assert np.all(d[1::2] == -1) and np.all(d[0::2] == 1)  # a surface climb, then dive/climb
    for k in range(1, record.n_profiles):  # every dive and climb spans 0.5 to 4 bar
        m = record.profile == k
        assert record.pressure[m].max() > 4.0 and record.pressure[m].min() < 0.1
    m = record.select(cycles=[3])
    assert set(np.unique(record.direction[m])) == {-1, 1}
    assert np.all(np.isnan(record.U_adcp[record.direction > 0][200:]) |
                  (record.direction[record.direction > 0][200:] > 0))


def test_segment_profiles_by_hand():
    p, d = segment_profiles(np.arange(7.0), [2, 0, -1, -1, 0, 3, 3])
    assert p.tolist() == [0, 0, 1, 1, 1, 2, 2] and d.tolist() == [1, 1, -1, -1, -1, 1, 1]
    p, _ = segment_profiles([0, 1, 100, 101], [1, 1, 1, 1], max_gap=60)
    assert p.tolist() == [0, 0, 1, 1]


# ---------------------------------------------------------------- bad input


def _one_line(exc):
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg


def test_bad_input_is_one_line(tmp_path):
    rec = _synthetic(4, 50)
    bad = dict(rec, pressure=rec["pressure"].copy())
    bad["pressure"][7] = np.nan
    with pytest.raises(InputError) as e:
        calibrate_glider(bad)
    assert "pressure contains NaN" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider(dict(rec, pitch=rec["pitch"][:40]))
    assert "shape" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider(dict(rec, pitch=np.c_[rec["pitch"], rec["pitch"]]))
    assert "(n,)" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider(rec, free=("Cd0", "mass"))
    assert "mass" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider(rec, select=np.ones(3, bool))
    assert "select" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider(rec, U_measured=np.ones(3))
    assert "U_measured" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider(rec, U_measured=np.ones(50), U_weight=0.0)
    assert "U_weight" in _one_line(e)
    with pytest.raises(InputError) as e:
        calibrate_glider({k: v for k, v in rec.items() if k != "density"})
    assert "density" in _one_line(e)
    with pytest.raises(InputError) as e:  # a folder without the files
        slocum_glider(tmp_path)
    assert "gliderflight_data.npy" in _one_line(e) and isinstance(e.value, FileNotFoundError)
    np.save(tmp_path / "gliderflight_data.npy", np.zeros((5, 10)))
    with pytest.raises(InputError) as e:
        read_slocum(tmp_path / "gliderflight_data.npy")
    assert "(6, n)" in _one_line(e)
    arr = np.ones((6, 10))
    arr[0] = np.arange(10.0)
    arr[1, 4] = np.nan
    np.save(tmp_path / "gliderflight_data.npy", arr)
    with pytest.raises(InputError) as e:
        slocum_glider(tmp_path)
    assert "pressure contains NaN" in _one_line(e)
