"""Mission control: plans and their checks, overrides, faults, waypoint and lawnmower missions."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from auvsid._validation import InputError  # noqa: E402
from auvsid.missions import (  # noqa: E402
    EXTRA_COLUMNS,
    FAULT_BITS,
    MODES,
    ActuatorStuck,
    Override,
    PlanRefused,
    SensorLoss,
    abort,
    check_plan,
    circle,
    from_name,
    lawnmower,
    mission_metrics,
    run_mission,
    waypoints,
)
from auvsid.missions.plots import plot_errors, plot_trajectory  # noqa: E402
from auvsid.sim import Simulator, load_vehicle  # noqa: E402

FOSSEN = load_vehicle("remus100-fossen")
PRESTERO = load_vehicle("remus100-prestero")


def _events(log, kind):
    return [e for e in log.meta["events"] if e["event"] == kind]


# ---------------------------------------------------------------- plans and plan checks
@pytest.mark.parametrize("make, reason", [
    (lambda: circle(radius=0.0), "circle plan refused: radius must be > 0, got 0"),
    (lambda: circle(radius=-5.0), "circle plan refused: radius must be > 0, got -5"),
    (lambda: circle(depth=math.nan), "circle plan refused: depth must be finite, got nan"),
    (lambda: circle(center=(1.0,)), "circle plan refused: center must be (x, y)"),
    (lambda: waypoints([[0.0, 0.0, math.nan]]),
     "waypoints plan refused: waypoints contains NaN (first at index (0, 2))"),
    (lambda: waypoints([[1.0, 2.0]], acceptance_radius=-1.0),
     "waypoints plan refused: acceptance_radius must be finite and > 0 for every waypoint"),
    (lambda: lawnmower(legs=0), "lawnmower plan refused: legs must be a positive integer, got 0"),
    (lambda: circle(guidance={"law": "pure-pursuit"}),
     "circle plan refused: guidance law must be one of los, ilos, alos"),
])
def test_malformed_plans_are_refused_with_one_line(make, reason):
    with pytest.raises(PlanRefused) as exc:
        make()
    assert str(exc.value) == reason
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("mission, veh, reason", [
    (circle(radius=15.0), FOSSEN, "circle plan refused: radius 15 m is not larger than the "
     "turning radius 18.4 m of remus100-fossen"),
    (circle(radius=18.4), FOSSEN, "circle plan refused: radius 18.4 m is not larger than the "
     "turning radius 18.4 m of remus100-fossen"),
    (circle(depth=150.0), FOSSEN, "circle plan refused: depth 150 m is beyond the depth limit "
     "100 m of remus100-fossen"),
    (circle(depth=-1.0), FOSSEN, "circle plan refused: depth -1 m is above the surface"),
    (circle(rpm=1525.0), PRESTERO, "circle plan refused: rpm 1525 is beyond the propeller "
     "limit 1500 rpm of remus100-prestero"),
    (circle(speed=3.0), FOSSEN, "circle plan refused: speed 3 m/s is beyond the top speed "
     "2.500 m/s of remus100-fossen"),
    (waypoints([[10.0, 0.0, 5.0], [20.0, 0.0, 120.0]]), FOSSEN, "waypoints plan refused: "
     "depth 120 m is beyond the depth limit 100 m of remus100-fossen"),
])
def test_plans_the_vehicle_cannot_fly_are_refused(mission, veh, reason):
    res = check_plan(mission, veh)
    assert not res and res.reason == reason
    with pytest.raises(PlanRefused, match="plan refused"):
        run_mission(Simulator(veh), mission, 10.0)


def test_good_plans_pass_and_cruise_rpm_is_per_vehicle():
    assert check_plan(circle(), FOSSEN).ok and check_plan(circle(), PRESTERO).ok
    assert check_plan(circle(radius=20.0), FOSSEN).ok       # just above the turning radius
    assert check_plan(circle(radius=9.0), PRESTERO).ok       # Prestero turns tighter


def test_lawnmower_geometry_and_from_name():
    m = lawnmower((10.0, 20.0), length=100.0, spacing=40.0, legs=3, heading=math.pi / 2,
                  depth=7.0)
    # first leg eastward, next legs offset to starboard (south) and alternating
    assert np.allclose(m.path.points, [[10, 20, 7], [10, 120, 7], [-30, 120, 7],
                                       [-30, 20, 7], [-70, 20, 7], [-70, 120, 7]])
    assert from_name("circle", radius=250.0).path.radius == 250.0
    with pytest.raises(InputError, match="unknown mission 'spiral'"):
        from_name("spiral")
    with pytest.raises(InputError, match="mission 'circle'"):
        from_name("circle", radious=3.0)


# ---------------------------------------------------------------- events: validation
def test_event_validation():
    sim = Simulator(FOSSEN)
    with pytest.raises(InputError, match=r"override at t=900 s is past the end of the run "
                                         r"\(duration 700 s\)"):
        run_mission(sim, circle(), 700.0, overrides=[Override(t=900.0, delta_r=0.1)])
    with pytest.raises(InputError, match="fault at t=800 s is past the end"):
        run_mission(sim, circle(), 700.0, faults=[SensorLoss("z", t=800.0)])
    with pytest.raises(InputError, match="override replaces nothing"):
        Override(t=1.0)
    with pytest.raises(InputError, match="must be after"):
        Override(t=5.0, delta_r=0.0, until=4.0)
    with pytest.raises(InputError, match="actuator channel must be one of"):
        ActuatorStuck("rudder", t=1.0)
    with pytest.raises(InputError, match="sensor channel must be one of"):
        SensorLoss("depth", t=1.0)
    with pytest.raises(InputError, match="override t must be finite"):
        Override(t=math.nan, delta_r=0.0)
    with pytest.raises(InputError, match="noise must be an auvsid.sim.NoiseSpec"):
        run_mission(sim, circle(), 10.0, noise=0.1)
    with pytest.raises(InputError, match="mission must be an auvsid.missions.Mission"):
        run_mission(sim, "circle", 10.0)
    with pytest.raises(InputError, match="duration must be finite and > 0"):
        run_mission(sim, circle(), -1.0)


# ---------------------------------------------------------------- closed loop: waypoints
@pytest.mark.parametrize("veh, duration", [(FOSSEN, 500.0), (PRESTERO, 700.0)])
def test_waypoint_mission_reaches_every_waypoint(veh, duration):
    pts = [[200, 0, 5], [200, 200, 10], [0, 200, 10], [0, 0, 5]]
    m = waypoints(pts, acceptance_radius=[10.0, 10.0, 8.0, 10.0])
    log = run_mission(Simulator(veh), m, duration, stop_when_done=True)
    dist = np.array(log.meta["waypoints_reached_dist"])
    assert np.all(dist <= np.array([10.0, 10.0, 8.0, 10.0]))   # every one, within its radius
    tr = np.array(log.meta["waypoints_reached_t"])
    assert np.all(np.diff(tr) > 0)
    # independently from the trajectory: the closest approach to each waypoint
    for p, r in zip(pts, [10.0, 10.0, 8.0, 10.0], strict=True):
        assert np.min(np.hypot(log.eta[:, 0] - p[0], log.eta[:, 1] - p[1])) <= r
    assert _events(log, "complete")[0]["t"] == pytest.approx(tr[-1])
    assert log.t[-1] == pytest.approx(tr[-1], abs=0.1)           # stop_when_done


def test_lawnmower_mission_reaches_every_waypoint_and_logs_everything():
    m = lawnmower((50.0, 0.0), length=300.0, spacing=80.0, legs=4, depth=10.0)
    log = run_mission(Simulator(FOSSEN), m, 800.0, stop_when_done=True)
    dist = np.array(log.meta["waypoints_reached_dist"])
    assert dist.shape == (8,) and np.all(dist <= 10.0)
    assert set(EXTRA_COLUMNS) <= set(log.extra)
    assert np.array_equal(np.unique(log.extra["waypoint"]), np.arange(8))
    # the long legs (odd waypoint index): the turn overshoot (about 13 m after an 80 m
    # crossing leg at 18 m turning radius) has settled to < 2.5 m over the last 50 m of each
    # leg (measured 0.01 m on the first leg, 2.1 m on the others)
    ye = log.extra["cross_track"]
    s = log.extra["along_track"]
    for k in (1, 3, 5, 7):
        end = (s > 250.0) & (s < 290.0) & (log.extra["waypoint"] == k)
        assert end.any() and np.max(np.abs(ye[end])) < 2.5
    assert abs(np.median(log.eta[log.t > 300, 2]) - 10.0) < 0.1


# ---------------------------------------------------------------- overrides and faults
def test_operator_override_replaces_the_command_in_its_window():
    log = run_mission(Simulator(FOSSEN), circle(), 320.0,
                      overrides=[Override(t=250.0, delta_r=0.1, until=300.0)])
    on = (log.t >= 250.0) & (log.t < 300.0)
    assert np.all(log.commands[on, 1] == 0.1)
    assert np.all(log.commands[log.t < 250.0, 1] != 0.1)
    assert np.all(log.commands[log.t >= 300.1, 1] != 0.1)
    flags = log.extra["fault_flags"].astype(int)
    assert np.all(flags[on] & FAULT_BITS["override"])
    assert [e["event"] for e in log.meta["events"]] == ["override_on", "override_off"]


def test_operator_abort_surfaces():
    log = run_mission(Simulator(FOSSEN), circle(), 500.0, overrides=[abort(250.0)])
    assert _events(log, "abort")[0] == {"t": 250.0, "event": "abort", "detail": "operator"}
    assert log.extra["mode"][-1] == MODES["surfaced"]
    assert log.eta[-1, 2] < 0.5
    aborting = log.extra["mode"] == MODES["abort"]
    assert np.all(log.extra["z_ref"][aborting] == 0.0) and log.t[aborting][0] == 250.0


def test_stuck_rudder_is_detected_and_aborts():
    log = run_mission(Simulator(FOSSEN), circle(), 450.0,
                      faults=[ActuatorStuck("delta_r", t=250.0, value=0.1)])
    ev = _events(log, "actuator_stuck")
    assert len(ev) == 1 and ev[0]["detail"] == "delta_r"
    assert 250.0 < ev[0]["t"] <= 253.0                       # detected within ~2 s
    assert np.all(log.commands[log.t >= 250.0, 1] == 0.1)    # the actuator really was stuck
    assert log.extra["mode"][-1] == MODES["surfaced"] and log.eta[-1, 2] < 0.5


def test_stuck_stern_plane_stops_the_propeller():
    log = run_mission(Simulator(FOSSEN), circle(), 300.0,
                      faults=[ActuatorStuck("delta_s", t=250.0, value=0.05)])
    ev = _events(log, "stop")
    assert len(ev) == 1 and log.extra["mode"][-1] == MODES["stopped"]
    assert np.all(log.commands[log.t > ev[0]["t"] + 0.1, 0] == 0.0)


def test_an_actuator_stuck_where_the_autopilot_wants_it_raises_no_alarm():
    # on a steady circle the stern plane barely moves: stuck in place it still does its job,
    # so the detector (command vs actuator) rightly sees nothing
    log = run_mission(Simulator(FOSSEN), circle(), 320.0,
                      faults=[ActuatorStuck("delta_s", t=300.0)])
    assert log.meta["events"] == []
    assert np.all(log.commands[log.t >= 300.0, 2] == log.commands[np.searchsorted(log.t, 300.0), 2])


def test_depth_limit_aborts_even_against_an_operator_set_point():
    log = run_mission(Simulator(FOSSEN), circle(), 600.0,
                      overrides=[Override(t=250.0, depth=30.0)], depth_limit=20.0)
    ev = _events(log, "depth_limit")
    assert len(ev) == 1
    k = np.searchsorted(log.t, ev[0]["t"])
    assert log.eta[k, 2] > 20.0 and log.eta[k - 5, 2] <= 20.0 + 0.05
    assert np.max(log.eta[:, 2]) < 21.0                       # it turned back
    assert log.extra["fault_flags"].astype(int)[-1] & FAULT_BITS["depth_limit"]
    assert log.eta[-1, 2] < 0.5


def test_lost_yaw_rate_is_dead_reckoned_and_recorded():
    log = run_mission(Simulator(FOSSEN), circle(), 700.0,
                      faults=[SensorLoss("r", t=550.0, until=650.0)])
    assert [e["event"] for e in log.meta["events"]] == ["sensor_loss", "sensor_restored"]
    flags = log.extra["fault_flags"].astype(int)
    assert flags[-1] & FAULT_BITS["sensor_loss"]
    assert mission_metrics(log, t_min=500.0)["cross_track_max"] < 1.0   # still on the circle


def test_lost_depth_sensor_aborts_on_dead_reckoned_depth():
    log = run_mission(Simulator(FOSSEN), circle(), 480.0, faults=[SensorLoss("z", t=300.0)])
    assert _events(log, "abort")[0]["detail"] == "lost z sensor"
    assert log.eta[-1, 2] < 1.0                               # true depth: it did surface


def test_figures_are_built():
    log = run_mission(Simulator(FOSSEN), lawnmower((0.0, 0.0), length=150.0, spacing=60.0,
                                                   legs=2, depth=5.0), 200.0)
    fig = plot_trajectory(log)
    assert len(fig.axes) == 2
    fig = plot_errors(log)
    assert len(fig.axes) == 2
    with pytest.raises(InputError, match="mission Log"):
        plot_errors(object())


# ---------------------------------------------------------------- supervisor pieces
def test_stuck_detector_ignores_a_healthy_lag_and_flags_a_frozen_actuator():
    from auvsid.missions.supervisor import StuckDetector

    h, T = 0.1, 1.0
    det = StuckDetector((1525.0, 0.26, 0.26), [0.0, 0.0, 0.0])
    n = 0.0
    for _ in range(100):                        # rpm 0 -> 1525 through a 1 s lag: healthy
        n += h * (1525.0 - n) / T
        assert det.update([1525.0, 0.0, 0.0], [n, 0.0, 0.0], h) == []
    found = []
    for k in range(40):                          # rudder frozen at 0 while 0.2 is commanded
        found += [(k, i) for i in det.update([1525.0, 0.2, 0.0], [1525.0, 0.0, 0.0], h)]
    assert found == [(19, 1)]                    # after 2 s (20 periods), once


def test_navigator_dead_reckons_a_lost_channel_exactly_on_a_straight_run():
    from auvsid.missions.supervisor import Navigator

    nv = Navigator([SensorLoss("x", t=1.0, until=3.0)])
    u, h = 2.0, 0.1
    log = []
    for k in range(40):
        t = k * h
        eta = [u * t, 0.0, 5.0, 0.0, 0.0, 0.0]
        lost, back = nv.read(t, eta, [u, 0, 0, 0, 0, 0], None, h)
        log.append((round(t, 6), lost, back))
        assert nv.nav[0] == pytest.approx(u * t, abs=1e-12)   # x(t - h) + h u = x(t), not held
    assert [e for e in log if e[1] or e[2]] == [(1.0, [0], []), (3.0, [], [0])]


def test_speed_set_point_mission_holds_the_speed():
    # the speed loop (feed-forward 610 rpm per m/s + PI) instead of a fixed rpm
    log = run_mission(Simulator(FOSSEN), circle(speed=2.0), 600.0)
    late = log.t > 500.0
    assert np.mean(log.nu[late, 0]) == pytest.approx(2.0, abs=1e-3)   # measured 2.000003
    assert np.all(log.commands[late, 0] < 1525.0)
    assert mission_metrics(log, t_min=500.0)["cross_track_rms"] <= 2.0  # measured 0.014 m


def test_noise_given_as_snr_is_scaled_on_the_clean_mission():
    from auvsid.sim import NoiseSpec

    sim = Simulator(FOSSEN)
    log = run_mission(sim, circle(), 300.0, noise=NoiseSpec(output_snr_db=20.0))
    clean = run_mission(sim, circle(), 300.0)       # the same mission without noise
    snr = 10 * np.log10(clean.nu.var(axis=0) / (log.nu_meas - log.nu).var(axis=0))
    assert np.allclose(snr, 20.0, atol=0.3)          # measured 20.02-20.12 dB
    assert np.allclose(log.meta["noise_std"]["output"], clean.nu.std(axis=0) * 0.1)
    with pytest.raises(InputError, match="process noise as process_std"):
        run_mission(sim, circle(), 10.0, noise=NoiseSpec(process_snr_db=20.0))
