"""Model-based fault diagnosis (issue 9): a stuck fin injected at a random time is detected
within 30 s in at least 9 of 10 seeded runs, with no false alarm in 10 fault-free runs of the
same length; thrust loss and a frozen sensor are found too; mission control reacts.

Study (``auvsid.missions.diagnosis.fault_trial``): the circle mission on remus100-fossen,
400 s, RK4 at 0.05 s, autopilots at 10 Hz, measurement noise STUDY_NOISE (0.02 m/s on u, v, w;
0.002 rad/s on p, q, r; 5 rpm / 0.002 rad on the actuators), actuator position monitoring
off; learning 120 s. Faults from default_rng(2026): onset ~ U(150, 360) s, stuck angle
±U(3°, 10°), rudder and stern plane alternating. Delays and the fuller table:
``bench/diagnosis.py`` -> bench/results/diagnosis.json.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.missions import (
    MissionSession,
    Override,
    SensorFrozen,
    ThrustLoss,
    circle,
    lawnmower,
    run_mission,
)
from auvsid.missions.diagnosis import (
    STUDY_NOISE,
    FaultDetector,
    detect_log,
    draw_stuck_fin,
    fault_trial,
)
from auvsid.missions.events import ActuatorStuck
from auvsid.sim import NoiseSpec, Simulator, load_vehicle

FOSSEN = load_vehicle("remus100-fossen")


def test_stuck_fin_is_detected_within_30_s_in_9_of_10_runs():
    rng = np.random.default_rng(2026)
    rows = []
    for i in range(10):
        f = draw_stuck_fin(rng, "delta_r" if i % 2 == 0 else "delta_s")
        r = fault_trial(i, f)
        rows.append((f.channel, r))
    delays = [r["delay"] for _, r in rows]
    print("stuck-fin detection delays (s):", delays)
    detected = [d is not None and d <= 30.0 for d in delays]
    assert sum(detected) >= 9        # the acceptance threshold; measured 10 of 10 (one spare)
    assert max(d for d in delays if d is not None) < 6.0        # measured 3.4-3.9 s
    assert all(r["false"] == 0 for _, r in rows)                # nothing before the onset
    right = [r["first"] is not None and r["first"]["kind"] == "fin_stuck"
             and r["first"]["channel"] == ch for ch, r in rows]
    # which fin: 10 of 10 measured here, 9 of 10 in the bench's run of this study
    # (bench/results/diagnosis.json, "stuck"); asserted with a margin of one more miss
    assert sum(right) >= 8


def test_no_false_alarm_in_10_fault_free_runs():
    alarms = [fault_trial(100 + i)["alarms"] for i in range(10)]
    assert alarms == [[]] * 10


# The platform's sensors (auvsid.platform.components.platform_noise) are 10x quieter than
# STUDY_NOISE, so the model's own errors matter more there. With ranges taken from the
# learning window as they are, the circle's turn-in (rudder and yaw rate of the other sign
# than during learning, ~200 s) raised a false stuck-rudder alarm in 5 of 6 seeds; the
# detector's lifting now has ranges symmetric about zero (LiftingSpec(symmetric=True)).
PLATFORM_NOISE = {"input_std": (5.0, 0.002, 0.002),
                  "output_std": (0.002, 0.002, 0.001, 0.0002, 0.0002, 0.0002)}


def test_platform_noise_level_no_false_alarm_through_the_turn_in_and_faults_classified():
    from auvsid.platform.components import INPUT_STD, OUTPUT_STD

    assert (INPUT_STD, OUTPUT_STD) == (PLATFORM_NOISE["input_std"],
                                       PLATFORM_NOISE["output_std"])
    alarms = [fault_trial(200 + i, noise=PLATFORM_NOISE, duration=450.0)["alarms"]
              for i in range(10)]
    assert alarms == [[]] * 10
    rng = np.random.default_rng(2026)
    for i in range(4):
        ch = "delta_r" if i % 2 == 0 else "delta_s"
        r = fault_trial(i, draw_stuck_fin(rng, ch), noise=PLATFORM_NOISE)
        assert r["false"] == 0 and r["delay"] < 6.0                 # measured 3.2-3.3 s
        assert (r["first"]["kind"], r["first"]["channel"]) == ("fin_stuck", ch)
    # a thrust loss first rolls the vehicle (propeller torque): classified on the evidence
    # 3 s after the crossing it is a thrust loss, not a stuck rudder
    for i, frac in enumerate((0.4, 0.2)):
        r = fault_trial(i, ThrustLoss(t=250.0, fraction=frac), noise=PLATFORM_NOISE)
        assert r["false"] == 0 and r["first"]["kind"] == "thrust_loss", r["first"]


def test_thrust_loss_and_frozen_sensor_are_detected_and_classified():
    r = fault_trial(20, ThrustLoss(t=300.0, fraction=0.4))
    assert r["false"] == 0 and r["first"]["kind"] == "thrust_loss"
    assert r["delay"] < 6.0                                     # measured 3.3 s
    r = fault_trial(30, SensorFrozen("r", t=250.0))
    assert r["false"] == 0
    assert (r["first"]["kind"], r["first"]["channel"]) == ("sensor_frozen", "r")
    assert r["delay"] == pytest.approx(0.9, abs=0.11)           # 10 exact repeats at 10 Hz


def test_planned_turns_and_operator_overrides_raise_no_alarm():
    # the model learned straight flight on the first leg (120 s); the lawnmower's turns, a
    # rudder override and a depth change by the operator are planned, not faults: they and
    # 60 s after them are not tested (without that, the first turn alarmed at 156 s)
    nz = NoiseSpec(**STUDY_NOISE)
    log = run_mission(Simulator(FOSSEN, dt=0.05),
                      lawnmower((0, 0), length=400, spacing=80, legs=3, depth=10), 600.0,
                      noise=nz, seed=0, monitor_actuators=False)
    assert detect_log(log) == []
    assert len(detect_log(log, tail_s=1.0)) == 1              # the first turn, untested
    log = run_mission(Simulator(FOSSEN, dt=0.05), circle(), 450.0, noise=nz, seed=1,
                      monitor_actuators=False,
                      overrides=[Override(t=300.0, delta_r=0.12, until=330.0),
                                 Override(t=400.0, depth=15.0)])
    assert detect_log(log) == []


def test_session_with_a_detector_surfaces_on_the_alarm_and_matches_detect_log():
    kw = {"learn_s": 60.0, "init_s": 30.0}
    det = FaultDetector(FOSSEN, **kw)
    s = MissionSession(Simulator(FOSSEN, dt=0.05), circle(), noise=NoiseSpec(**STUDY_NOISE),
                       seed=4, monitor_actuators=False, detector=det, on_alarm="surface")
    s.advance(100.0)
    assert det.status["learning"] is False and s.alarms == []
    s.inject(ActuatorStuck("delta_r", t=0.0, value=np.radians(6.0)))
    s.advance(60.0)
    ev = [e for e in s.events if e["event"] in ("alarm", "surface")]
    assert [e["event"] for e in ev] == ["alarm", "surface"]
    assert ev[0]["detail"] == "fin_stuck delta_r" and 100.0 < ev[0]["t"] < 105.0
    assert s.mode in ("abort", "surfaced")
    log = s.log()
    assert log.meta["alarms"] == [a.as_dict() for a in s.alarms]
    # the same alarms offline from the log (same pairing of intended command and motion)
    assert [a.as_dict() for a in detect_log(log, **kw)] == log.meta["alarms"]
    json.dumps(det.status)                                      # JSON-safe


def test_update_block_equals_a_loop_of_update_and_status():
    log = run_mission(Simulator(FOSSEN, dt=0.05), circle(), 80.0,
                      noise=NoiseSpec(**STUDY_NOISE), seed=2, monitor_actuators=False)
    ex = log.extra
    U = np.column_stack([ex["n_intended"], ex["delta_r_intended"], ex["delta_s_intended"]])
    rows = slice(0, None, 2)
    t, U, NU = log.t[rows], U[rows], log.nu_meas[rows]
    a = FaultDetector(learn_s=40.0, init_s=20.0)
    b = FaultDetector(learn_s=40.0, init_s=20.0)
    a.update_block(t, U, NU)
    for k in range(t.shape[0]):
        b.update(t[k], U[k], NU[k])
    sa, sb = a.status, b.status
    assert sa == sb and sa["learning"] is False and sa["n_samples"] == 800
    # one-step errors of the order of the measurement noise (measured 1.05-2.1 x its std)
    ratio = np.array(sa["residual_std"]) / np.array(STUDY_NOISE["output_std"])
    assert np.all((ratio > 0.9) & (ratio < 2.5))
    assert sa["threshold"] == 50.0 and set(sa["drift"]) == {"delta_r->r", "delta_s->q"}


@pytest.mark.parametrize("make, msg", [
    (lambda: FaultDetector(alpha=1.0), "unknown FaultDetector tuning 'alpha'"),
    (lambda: FaultDetector(learn_s=50.0, init_s=60.0), "init_s=60 s must be shorter"),
    (lambda: FaultDetector(frozen_n=1), "frozen_n must be an integer >= 2"),
    (lambda: FaultDetector(init_s=5.0), "needs at least 100"),
    (lambda: FaultDetector(vehicle=3.0), "vehicle must be an auvsid.sim.Vehicle"),
    (lambda: MissionSession(Simulator(FOSSEN), circle(), detector=FaultDetector(dt=0.2)),
     r"the detector's dt=0.2 s must be the control period 0.1 s"),
    (lambda: FaultDetector().update_block(np.zeros(3), np.zeros((3, 3)), np.zeros((2, 6))),
     "same number of samples"),
])
def test_bad_arguments_raise_one_line(make, msg):
    with pytest.raises(InputError, match=msg):
        make()


def test_detect_log_needs_a_mission_log():
    log = Simulator(FOSSEN).run(np.tile([1500.0, 0.0, 0.0], (100, 1)))
    with pytest.raises(InputError, match="needs a mission log with the \\*_intended columns"):
        detect_log(log)


def test_noise_free_log_raises_no_alarm_and_sigma_floor_is_checked():
    # on a noise-free simulated log the residual std is the model's own tiny error: without
    # the sensor-resolution floor the circle's approach raised a stuck-rudder alarm at 142.8 s
    log = run_mission(Simulator(FOSSEN, dt=0.05), circle(), 450.0)
    assert detect_log(log) == []
    zero = (0.0,) * 6
    assert [a.kind for a in detect_log(log, sigma_floor=zero)] == ["fin_stuck"]
    with pytest.raises(InputError, match="sigma_floor must give 6 finite values"):
        FaultDetector(FOSSEN, sigma_floor=(1e-3, 1e-3))
