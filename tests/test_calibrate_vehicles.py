"""Calibration round trip of the shipped vehicles other than REMUS 100.

Noise-free: a short log of each vehicle file with three coefficients perturbed by 20-40 %
(damping, fin or rudder lift or a thrust-map point, the thrust coefficient) comes back from
the unperturbed file to 1e-3 relative through :func:`auvsid.calibrate.calibrate` (the
four-fin torpedo and the eight-thruster ROV with the exact Jacobian, the MMG ship with the
engine's forward differences). The last test reads the bench's
``bench/results/calibrate_vehicles.json`` and asserts the acceptance bounds it records per
vehicle (noise-free <= 1e-3, 30 dB errors-in-variables and process noise <= 5 %, the
unseen free run >= 97 % on every excited velocity, the noisy bound also on each pair of
logs of its seed study) and that its summaries are its own per-coefficient numbers.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from auvsid.calibrate import calibrate
from auvsid.sim import Simulator
from auvsid.sim.coefficients import coefficient_values, with_coefficients

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "bench" / "results" / "calibrate_vehicles.json"
VEHICLES = ("torpedo-fossen", "bluerov2-heavy", "kvlcc2-mmg")


def _truth(prior, factors):
    vals = coefficient_values(prior, list(factors))
    return {n: float(v) * f for (n, f), v in zip(factors.items(), vals, strict=True)}


def test_torpedo_round_trip_noise_free():
    from auvsid.experiments.vehicles import vehicle_log
    from auvsid.sim import load_vehicle

    prior = load_vehicle("torpedo-fossen")
    tr = _truth(prior, {"damping.linear[5]": 1.3, "actuators.delta_port.C_L_delta": 0.7,
                        "actuators.n.map.K_T0": 0.8})
    truth = with_coefficients(prior, tr)
    cmd = vehicle_log(truth, duration=20.0, dt=0.05, dt_sim=0.05, seed=3).commands
    log = Simulator(truth, dt=0.05).run(cmd, eta0=[0, 0, 30.0, 0, 0, 0])
    cal = calibrate(log, prior, list(tr), jacobian="exact")
    assert all(cal.identifiable.values())
    assert max(cal.relative_error(tr).values()) < 1e-3


def test_bluerov2_round_trip_noise_free():
    import tomllib

    from auvsid.control.allocation import ThrustAllocator
    from auvsid.control.rov import excitation_commands
    from auvsid.sim import load_vehicle

    prior = load_vehicle("bluerov2-heavy")
    # linear surge damping, quadratic yaw damping, a point of thruster t1's table
    tr = _truth(prior, {"damping.linear[0]": 1.3, "hydrodynamics.N_r|r|": 1.4,
                        "actuators.t1.map.thrust_N[24]": 0.75})
    data = tomllib.loads(Path(prior.path).read_text(encoding="utf-8"))
    alloc = ThrustAllocator.from_actuators(data["actuators"])
    cmd, _ = excitation_commands(alloc, 20.0, 0.05, amplitude=(8.0, 8.0, 8.0, 1.8),
                                 net_weight=132.57 - 131.588, seed=3)
    assert np.all((cmd >= 1100.0) & (cmd <= 1900.0))
    log = Simulator(with_coefficients(prior, tr), dt=0.05).run(cmd, eta0=[0, 0, 20.0, 0, 0, 0])
    cal = calibrate(log, prior, list(tr), jacobian="exact")
    assert all(cal.identifiable.values())
    assert max(cal.relative_error(tr).values()) < 1e-3


def test_thruster_dead_zone_round_trip_noise_free(tmp_path):
    """The dead zone's edges of a quadratic thrust map are coefficients (the thrust is
    measured from them): the BlueROV2 with quadratic thrusters, t1's dead zone moved from
    [1490, 1510] to [1475, 1522] us and its forward coefficient x0.8, comes back from the
    unperturbed file to 1e-3 with the exact Jacobian."""
    import tomllib

    from auvsid.control.allocation import ThrustAllocator
    from auvsid.control.rov import excitation_commands
    from vehicle_variants import quadratic_thruster_vehicle

    prior = quadratic_thruster_vehicle(tmp_path)
    tr = {"actuators.t1.map.dead_zone[0]": 1475.0, "actuators.t1.map.dead_zone[1]": 1522.0,
          "actuators.t1.map.k_forward": 0.8 * 1.6e-4}
    src = tomllib.loads((REPO / "src" / "auvsid" / "sim" / "vehicles"
                         / "bluerov2-heavy.toml").read_text(encoding="utf-8"))
    alloc = ThrustAllocator.from_actuators(src["actuators"])  # the T200 tables: PWM commands
    cmd, _ = excitation_commands(alloc, 20.0, 0.05, amplitude=(8.0, 8.0, 8.0, 1.8),
                                 net_weight=132.57 - 131.588, seed=3)
    # t1 runs both ways: each edge sets the thrust on its side
    assert np.mean(cmd[:, 0] > 1522.0) > 0.2 and np.mean(cmd[:, 0] < 1475.0) > 0.2
    log = Simulator(with_coefficients(prior, tr), dt=0.05).run(cmd, eta0=[0, 0, 20.0, 0, 0, 0])
    cal = calibrate(log, prior, list(tr), jacobian="exact")
    assert all(cal.identifiable.values())
    assert max(cal.relative_error(tr).values()) < 1e-3


def test_table_dead_zone_edges_round_trip_noise_free():
    """A thrust table's breakpoints are coefficients: the shipped BlueROV2's T200 table of
    thruster t1, its dead zone's edges (breakpoints 20 and 21, 1472 and 1528 us) moved to 1470
    and 1531 us, comes back from the shipped file to 0.01 us with the exact Jacobian; a
    breakpoint past its neighbour is refused by the loader in one line."""
    import tomllib

    from auvsid._validation import InputError
    from auvsid.control.allocation import ThrustAllocator
    from auvsid.control.rov import excitation_commands
    from auvsid.sim import load_vehicle

    prior = load_vehicle("bluerov2-heavy")
    names = ["actuators.t1.map.command[20]", "actuators.t1.map.command[21]"]
    assert coefficient_values(prior, names).tolist() == [1472.0, 1528.0]
    tr = {names[0]: 1470.0, names[1]: 1531.0}
    data = tomllib.loads(Path(prior.path).read_text(encoding="utf-8"))
    alloc = ThrustAllocator.from_actuators(data["actuators"])
    cmd, _ = excitation_commands(alloc, 20.0, 0.05, amplitude=(8.0, 8.0, 8.0, 1.8),
                                 net_weight=132.57 - 131.588, seed=3)
    log = Simulator(with_coefficients(prior, tr), dt=0.05).run(cmd, eta0=[0, 0, 20.0, 0, 0, 0])
    cal = calibrate(log, prior, names, jacobian="exact")
    assert all(cal.identifiable.values())
    for n in names:
        assert abs(cal.estimates[n] - tr[n]) < 0.01, (n, cal.estimates[n])
    with pytest.raises(InputError, match="strictly increasing"):
        with_coefficients(prior, {names[0]: 1530.0})


def test_kvlcc2_round_trip_noise_free():
    from auvsid.experiments.vehicles import load_any, vehicle_log
    from auvsid.sim.ship import ShipSimulator

    prior = load_any("kvlcc2-mmg")
    tr = _truth(prior, {"hull_forces.N_r_dash": 0.7, "rudder.f_alpha": 1.3,
                        "propeller.k_0": 0.8})
    truth = with_coefficients(prior, tr)
    cmd = np.asarray(vehicle_log(truth, duration=150.0, dt=0.1, dt_sim=0.1, seed=3).commands)
    log = ShipSimulator(truth, dt=0.1).run(cmd, speed=1.18)
    cal = calibrate(log, prior, list(tr))
    assert all(cal.identifiable.values())
    assert max(cal.relative_error(tr).values()) < 1e-3


def test_bench_json_meets_the_acceptance_bounds():
    """The recorded bench run: every vehicle, every bound, and the summaries its own."""
    if not BENCH.is_file():
        pytest.fail("bench/results/calibrate_vehicles.json is missing: rerun "
                    "python bench/calibrate_vehicles.py")
    res = json.loads(BENCH.read_text(encoding="utf-8"))["vehicles"]
    assert set(VEHICLES) <= set(res)
    for v in VEHICLES:
        r = res[v]
        assert 6 <= len(r["free"]) <= 8, v
        for stage, bound in (("noise_free", 1e-3), ("noisy", 0.05)):
            s = r[stage]
            ident = [k for k in r["free"] if s["identifiable"][k]]
            assert s["not_identifiable"] == [k for k in r["free"] if k not in ident], (v, stage)
            assert s["all_identifiable"], (v, stage, s["not_identifiable"])
            assert s["max_relative_error"] == max(s["relative_error"][k] for k in ident)
            assert s["max_relative_error"] <= bound, (v, stage, s["relative_error"])
        un = r["unseen"]
        fits = [un["fit_percent"][c] for c in r["excited"]]
        assert un["fit_excited_min"] == min(fits), v
        assert un["fit_excited_min"] >= 97.0, (v, un["fit_percent"])
        mc = r["seed_study"]  # the noisy stage on more pairs of logs: not one lucky draw
        assert mc["pairs"] >= 2 and mc["all_identifiable"], (v, mc)
        assert mc["max_relative_error_all"] == max(mc["max_relative_error"].values())
        assert mc["max_relative_error_all"] <= 0.05, (v, mc["max_relative_error"])
        if "jacobian_exact_vs_fd" in r["noise_free"]:  # the 6-DOF route's sensitivities
            jc = r["noise_free"]["jacobian_exact_vs_fd"]
            assert jc["coefficients_vs_forward"] < 1e-4, (v, jc)
            assert jc["all_columns_vs_central"] < 1e-5, (v, jc)
