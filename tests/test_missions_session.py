"""The step-wise MissionSession: identical to run_mission in pieces, live operator actions,
the new faults (thrust loss, frozen sensor) and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.missions import (
    MODES,
    ActuatorStuck,
    MissionSession,
    Override,
    SensorFrozen,
    SensorLoss,
    ThrustLoss,
    circle,
    run_mission,
    waypoints,
)
from auvsid.sim import NoiseSpec, Simulator, load_vehicle

FOSSEN = load_vehicle("remus100-fossen")
NOISE = NoiseSpec(input_std=[5.0, 0.002, 0.002],
                  output_std=[0.02, 0.02, 0.02, 0.002, 0.002, 0.002])


def _wrap(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def _steady():
    s = MissionSession(Simulator(FOSSEN), circle())
    s.advance(300.0)
    return s


# ---------------------------------------------------------------- the same as run_mission
def test_advancing_in_pieces_gives_the_run_mission_log_exactly():
    kw = dict(noise=NOISE, seed=5,
              overrides=[Override(t=40.0, delta_s=0.05, until=60.0)],
              faults=[ActuatorStuck("delta_r", t=150.0, value=0.1),
                      SensorLoss("r", t=80.0, until=100.0)])
    ref = run_mission(Simulator(FOSSEN), circle(), 200.0, **kw)
    s = MissionSession(Simulator(FOSSEN), circle(), capacity=10, **kw)  # grows by doubling
    assert s.advance(37.3) == 1865
    assert s.t == pytest.approx(37.3)
    assert s.advance(200.0 - 37.3) == 10000 - 1865
    log = s.log()
    for name in ("t", "commands", "u_applied", "nu", "eta", "u_meas", "nu_meas"):
        assert np.array_equal(getattr(log, name), getattr(ref, name)), name
    for name, col in ref.extra.items():
        assert np.array_equal(log.extra[name], col), name
    assert log.meta == ref.meta
    assert [e["event"] for e in s.events] == ["override_on", "override_off", "sensor_loss",
                                              "sensor_restored", "actuator_stuck", "abort"]
    r = s.rows(1865, 1870)
    assert np.array_equal(r["nu_meas"], ref.nu_meas[1865:1870])
    assert np.array_equal(r["intended"][:, 1], ref.extra["delta_r_intended"][1865:1870])
    assert s.mode == "abort" and s.n_rows() == 10000


def test_rows_without_noise_read_the_true_signals_and_waypoint_plan_path():
    s = MissionSession(Simulator(FOSSEN), waypoints([[100, 0, 5], [100, 100, 5]]))
    p = s.plan_path(5)        # from the start pose, evenly along the legs (200 m)
    assert np.allclose(p, [[0, 0, 5], [50, 0, 5], [100, 0, 5], [100, 50, 5], [100, 100, 5]])
    s.advance(10.0)
    r = s.rows(0)
    assert set(r) >= {"t", "commands", "intended", "u_applied", "u_meas", "nu", "nu_meas",
                      "eta", "mode", "psi_ref", "z_ref", "cross_track"}
    assert np.array_equal(r["u_meas"], r["u_applied"]) and np.array_equal(r["nu_meas"], r["nu"])
    assert r["commands"].shape == (500, 3) and r["mode"].shape == (500,)
    assert s.plan_path(7).shape == (7, 3)
    assert MissionSession(Simulator(FOSSEN), circle()).plan_path(9).shape == (9, 3)


# ---------------------------------------------------------------- live operator actions
def test_live_rudder_override_shows_in_the_commands_then_ends():
    s = _steady()
    ev = s.override(delta_r=0.12, duration=20.0)
    assert ev == {"t": 300.0, "event": "override", "detail": "delta_r=0.12 for 20 s"}
    s.advance(30.0)
    r = s.rows(15000)
    on = (r["t"] >= 300.0) & (r["t"] < 320.0)
    assert np.all(r["commands"][on, 1] == 0.12)
    assert np.all(r["commands"][r["t"] >= 320.1, 1] != 0.12)
    assert [e["event"] for e in s.events] == ["override", "override_on", "override_off"]
    # an open-ended set-point override, then cleared
    s.override(depth=15.0)
    s.advance(150.0)
    assert s.rows(s.n_rows() - 1)["eta"][0, 2] == pytest.approx(15.0, abs=0.5)
    assert s.clear_overrides()["event"] == "clear_overrides"
    s.advance(250.0)
    assert s.rows(s.n_rows() - 1)["eta"][0, 2] == pytest.approx(10.0, abs=0.3)


def test_hold_keeps_heading_and_depth_and_resume_returns_to_the_path():
    s = _steady()
    eta0 = s.rows(s.n_rows() - 1)["eta"][0]
    assert s.hold()["event"] == "hold" and s.mode == "hold"
    s.advance(100.0)
    r = s.rows(15000)
    assert np.all(r["mode"] == MODES["hold"])
    assert np.max(np.abs(r["eta"][:, 2] - eta0[2])) < 0.1       # measured 0.012 m
    assert np.max(np.abs(_wrap(r["eta"][:, 5] - eta0[5]))) < 0.05  # measured 0.020 rad
    assert abs(r["cross_track"][-1]) > 50.0                      # it left the circle
    assert s.resume()["event"] == "resume" and s.mode == "follow"
    s.advance(250.0)
    assert np.max(np.abs(s.rows(s.n_rows() - 2500)["cross_track"])) < 2.0   # measured 1.6 m


def test_surface_rises_to_the_surface_and_stops():
    s = _steady()
    assert s.surface() == {"t": 300.0, "event": "surface", "detail": "operator"}
    s.advance(200.0)
    assert s.mode == "surfaced"
    assert s.rows(s.n_rows() - 1)["eta"][0, 2] < 0.5
    assert [e["event"] for e in s.events] == ["surface", "surfaced"]
    with pytest.raises(InputError, match="cannot abort: the mission is already surfaced"):
        s.abort()
    with pytest.raises(InputError, match="cannot hold: the mission is surfaced"):
        s.hold()


def test_abort_during_hold_and_cancels_earlier_overrides():
    s = _steady()
    s.override(rpm=1200.0)
    s.hold()
    s.advance(5.0)
    assert s.abort("battery low") == {"t": 305.0, "event": "abort", "detail": "battery low"}
    s.advance(10.0)
    r = s.rows(s.n_rows() - 100)
    assert np.all(r["mode"] == MODES["abort"]) and np.all(r["z_ref"] == 0.0)
    assert np.all(r["rpm_ref"] == 1525.0)                      # the override is cancelled


# ---------------------------------------------------------------- injected faults
def test_injected_stuck_rudder_is_found_by_position_feedback():
    s = _steady()
    assert s.inject(ActuatorStuck("delta_r", t=0.0, value=0.1))["detail"] == \
        "ActuatorStuck channel=delta_r, value=0.1 at t=300 s"
    s.advance(10.0)
    ev = [e for e in s.events if e["event"] == "actuator_stuck"]
    assert len(ev) == 1 and 300.0 < ev[0]["t"] <= 303.0 and s.mode == "abort"


def test_thrust_loss_lowers_the_steady_speed_by_sqrt_of_the_remaining_thrust():
    s = _steady()
    u_before = s.rows(s.n_rows() - 500)["nu"][:, 0].mean()
    s.inject(ThrustLoss(t=0.0, fraction=0.4))
    s.advance(200.0)
    r = s.rows(s.n_rows() - 500)
    ratio = r["nu"][:, 0].mean() / u_before
    # thrust ~ n|n| and drag ~ u|u|: u scales as sqrt(1 - 0.4) = 0.775 (measured 0.7746)
    assert ratio == pytest.approx(np.sqrt(0.6), rel=0.10)
    assert ratio == pytest.approx(np.sqrt(0.6), rel=0.01)
    assert np.allclose(r["u_applied"][:, 0], 1525.0, rtol=1e-12)   # the shaft turns as before
    assert not [e for e in s.events if e["event"] == "actuator_stuck"]   # not a stuck prop


def test_frozen_sensor_repeats_its_value_exactly():
    s = MissionSession(Simulator(FOSSEN), circle(), noise=NOISE, seed=1,
                       faults=[SensorFrozen("r", t=200.0)])
    s.advance(250.0)
    r = s.rows(0)
    k = np.searchsorted(r["t"], 200.0)
    assert np.all(r["nu_meas"][k:, 5] == r["nu_meas"][k, 5])          # exact repeats
    assert r["nu_meas"][k, 5] != r["nu"][k, 5]                        # the noisy reading
    assert np.unique(r["nu_meas"][:k, 5]).size == k                   # noisy before
    assert np.array_equal(r["nu_meas"][:, :5], s.log().nu_meas[:, :5])
    # without noise the log still carries nu_meas, frozen from the live injection on
    c = MissionSession(Simulator(FOSSEN), circle())
    c.advance(100.0)
    c.inject(SensorFrozen("u", t=0.0))
    c.advance(10.0)
    log = c.log()
    assert np.all(log.nu_meas[5000:, 0] == log.nu[5000, 0])
    assert np.array_equal(log.nu_meas[:5000], log.nu[:5000])


# ---------------------------------------------------------------- bad arguments
@pytest.mark.parametrize("call, msg", [
    (lambda s: s.advance(-1.0), "advance seconds must be finite and >= 0, got -1.0"),
    (lambda s: s.advance("soon"), "advance needs seconds, got 'soon'"),
    (lambda s: s.override(), "override replaces nothing"),
    (lambda s: s.override(delta_r=0.1, duration=0.0), "override duration must be finite and > 0"),
    (lambda s: s.override(delta_r="left"), "override delta_r must be a number"),
    (lambda s: s.inject("rudder"), "inject needs an ActuatorStuck, SensorLoss, ThrustLoss or "
     "SensorFrozen, got str"),
    (lambda s: s.inject(SensorLoss("z", t=1.0, until=2.0)), "sensor loss until=2 s is already"),
    (lambda s: s.resume(), "cannot resume: the mission is follow, not hold"),
    (lambda s: s.rows(5, 2), "rows 5:2 are outside the 250 rows recorded"),
    (lambda s: s.rows(0, 9999), "rows 0:9999 are outside"),
    (lambda s: s.plan_path(1), "plan_path n must be an integer >= 2"),
])
def test_bad_operator_arguments_raise_one_line(call, msg):
    s = MissionSession(Simulator(FOSSEN), circle())
    s.advance(5.0)
    with pytest.raises(InputError, match=msg.replace("(", r"\(")) as exc:
        call(s)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kw, msg", [
    ({"capacity": 0}, "capacity must be a positive integer, got 0"),
    ({"on_alarm": "panic"}, "on_alarm must be one of alarm, abort, surface, got 'panic'"),
    ({"noise": NoiseSpec(output_snr_db=20.0)}, "needs measurement noise by std"),
    ({"detector": object()}, "detector must be a FaultDetector, got object"),
    ({"faults": [Override(t=1.0, delta_r=0.0)]}, "faults must be ActuatorStuck, SensorLoss"),
])
def test_bad_session_arguments_raise_one_line(kw, msg):
    with pytest.raises(InputError, match=msg):
        MissionSession(Simulator(FOSSEN), circle(), **kw)
    with pytest.raises(InputError, match="thrust loss fraction must be in"):
        ThrustLoss(t=1.0, fraction=1.0)
    with pytest.raises(InputError, match="no rows yet"):
        MissionSession(Simulator(FOSSEN), circle()).log()
