"""Issue 3 acceptance: the seed's closed-loop circle (§4.4, Figs. 10-11).

Circle centred at (500, 500) m, radius 300 m, 10 m depth; ``remus100-fossen`` at 1525 rpm.
After settling (t > 500 s): cross-track RMS <= 2 m and max <= 5 m, depth RMS error <= 0.3 m;
with a 0.3 m/s current, cross-track RMS <= 3 m; the same mission runs with
``remus100-prestero``. Measured values (dt = 0.02 s, RK4, autopilots at 10 Hz) are in the
comments; the thresholds are the issue's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsid.missions import EXTRA_COLUMNS, circle, mission_metrics, run_mission
from auvsid.sim import Log, NoiseSpec, Simulator, load_vehicle

T_RUN, T_SETTLED = 700.0, 500.0


def _circle_run(vehicle="remus100-fossen", current=None, **kw):
    sim = Simulator(load_vehicle(vehicle), dt=0.02, current=current, seed=0)
    return run_mission(sim, circle(center=(500, 500), radius=300, depth=10, **kw.pop(
        "mission_kw", {})), T_RUN, **kw)


@pytest.fixture(scope="module")
def fossen_log():
    return _circle_run(mission_kw={"rpm": 1525.0})


def test_fossen_circle_meets_issue_3(fossen_log):
    m = mission_metrics(fossen_log, t_min=T_SETTLED)
    assert m["cross_track_rms"] <= 2.0      # measured 0.0006 m
    assert m["cross_track_max"] <= 5.0      # measured 0.002 m
    assert m["depth_rms"] <= 0.3            # measured 0.002 m
    # independent check of the logged cross-track: distance to the centre from eta
    late = fossen_log.t > T_SETTLED
    d = np.hypot(fossen_log.eta[late, 0] - 500.0, fossen_log.eta[late, 1] - 500.0)
    assert np.sqrt(np.mean((d - 300.0) ** 2)) == pytest.approx(m["cross_track_rms"], abs=1e-9)
    assert fossen_log.meta["events"] == []  # no false fault alarm on a nominal run


def test_fossen_circle_log_holds_references_and_controller_states(fossen_log):
    log = fossen_log
    assert len(log) == round(T_RUN / 0.02)
    assert set(EXTRA_COLUMNS) <= set(log.extra)
    assert np.all(log.commands[:, 0] == 1525.0)
    assert np.all(np.abs(log.u_applied[:, 1:]) <= math.radians(15.0) + 1e-12)
    assert log.meta["mission"]["name"] == "circle" and log.meta["vehicle"] == "remus100-fossen"
    # the vehicle goes round clockwise (starboard turns): psi increases, r > 0 once settled
    late = log.t > T_SETTLED
    assert np.all(log.nu[late, 5] > 0)
    # steady turn rate U / R (kinematics): r = u / 300 within 1 %
    assert np.median(log.nu[late, 5]) == pytest.approx(np.median(log.nu[late, 0]) / 300.0,
                                                       rel=1e-2)
    # heading set point and reference model agree with the vehicle once settled
    e = np.angle(np.exp(1j * (log.eta[late, 5] - log.extra["psi_d"][late])))
    assert np.max(np.abs(e)) < math.radians(2.0)


@pytest.mark.parametrize("beta_c", [0.7, math.pi / 2, 2.5])
def test_fossen_circle_with_current(beta_c):
    log = _circle_run(current=(0.3, beta_c), mission_kw={"rpm": 1525.0})
    m = mission_metrics(log, t_min=T_SETTLED)
    assert m["cross_track_rms"] <= 3.0      # measured 0.64-0.68 m (also for beta_c = 0, pi)
    assert m["depth_rms"] <= 0.3


def test_prestero_runs_the_same_mission():
    log = _circle_run("remus100-prestero")
    assert log.meta["vehicle"] == "remus100-prestero"
    assert np.all(log.commands[:, 0] == 1500.0)       # its cruise rpm (propeller limit 1500)
    m = mission_metrics(log, t_min=T_SETTLED)
    assert m["cross_track_rms"] <= 2.0      # measured 0.64 m
    assert m["cross_track_max"] <= 5.0      # measured 1.50 m
    assert m["depth_rms"] <= 0.3            # measured 0.008 m
    log = _circle_run("remus100-prestero", current=(0.3, 0.7))
    assert mission_metrics(log, t_min=T_SETTLED)["cross_track_rms"] <= 3.0   # measured 1.03 m


def test_plain_los_leaves_an_offset_the_integral_removes():
    # plain LOS leaves a steady offset on a circle (Fossen 2021, §12.4); ILOS removes it
    m = mission_metrics(_circle_run(mission_kw={"guidance": {"law": "los"}}), T_SETTLED)
    assert m["cross_track_rms"] > 3.0       # measured 3.29 m (Delta = 30 m)
    assert m["cross_track_max"] - m["cross_track_rms"] < 0.01   # a constant offset


def test_alos_and_pid_heading_alternatives_also_meet_issue_3():
    m = mission_metrics(_circle_run(mission_kw={"guidance": {"law": "alos"}}), T_SETTLED)
    assert m["cross_track_rms"] <= 2.0      # measured 0.0001 m
    m = mission_metrics(_circle_run(heading_law="pid", current=(0.3, 0.7)), T_SETTLED)
    assert m["cross_track_rms"] <= 3.0      # measured 0.65 m


def test_noisy_measurements_closed_loop(fossen_log):
    noise = NoiseSpec(input_std=[5.0, 0.002, 0.002],
                      output_std=[0.02, 0.02, 0.02, 0.002, 0.002, 0.002])
    log = _circle_run(noise=noise)
    assert log.noisy
    resid = log.nu_meas - log.nu
    assert np.allclose(resid.std(axis=0), [0.02, 0.02, 0.02, 0.002, 0.002, 0.002], rtol=0.05)
    m = mission_metrics(log, t_min=T_SETTLED)
    assert m["cross_track_rms"] <= 2.0 and m["depth_rms"] <= 0.3   # measured 0.02, 0.02 m
    # the autopilots read the noisy signals: the fins move more than in the clean run
    clean = fossen_log
    late = log.t > T_SETTLED
    assert log.commands[late, 2].std() > 10 * clean.commands[late, 2].std()


def test_runs_are_reproducible(fossen_log):
    sim = Simulator(load_vehicle("remus100-fossen"), dt=0.02, seed=0)
    log = run_mission(sim, circle(center=(500, 500), radius=300, depth=10, rpm=1525.0), T_RUN)
    assert np.array_equal(log.eta, fossen_log.eta)
    assert np.array_equal(log.extra["cross_track"], fossen_log.extra["cross_track"])


def test_mission_log_round_trips_through_csv(tmp_path, fossen_log):
    short = fossen_log.decimate(50)
    path = short.to_csv(tmp_path / "circle.csv")
    back = Log.read(path)
    assert np.allclose(back.eta, short.eta)
    assert np.allclose(back.extra["cross_track"], short.extra["cross_track"])
    assert back.meta["mission"]["radius"] == 300.0


@pytest.mark.slow
def test_why_the_guidance_gains_were_retuned():
    # ILOS with Delta ~ 50 m, sigma ~ 0.2 on PVS autopilot
    # gains (heading reference 0.1 rad/s, autopilot every step): that misses issue 3's 2 m
    # (the gains file's comment quotes this run)
    log = _circle_run(control_dt=0.02,
                      mission_kw={"guidance": {"delta": 50.0, "kappa": 0.2, "ref_wn": 0.1}})
    m = mission_metrics(log, t_min=T_SETTLED)
    assert 2.0 < m["cross_track_rms"] < 3.5     # measured 2.68 m
