"""auvsid.calibrate: a vehicle file's coefficients from logs through the simulator.

Round trips: logs of REMUS 100 (Fossen's file) with perturbed coefficients are calibrated
from the unperturbed file; noise-free, the identifiable coefficients come back to 1e-3
(the optimum is ~1e-8: the data residuals vanish at the truth, and the second fit refits the
determined directions without the prior); the exact and the finite-difference Jacobians
give the same estimate; bad input is one line and nothing is written.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import auvsid
from auvsid._validation import InputError
from auvsid.calibrate import Calibration, calibrate
from auvsid.calibrate.identifiability import noise_levels, select_free
from auvsid.metrics import fit_percent
from auvsid.sim import NoiseSpec, Simulator, load_vehicle
from auvsid.sim.coefficients import coefficient_values, with_coefficients

PRIOR = load_vehicle("remus100-fossen")
NU0 = [1.5, 0, 0, 0, 0, 0]
ETA0 = [0, 0, 30.0, 0, 0, 0]  # start 30 m deep: the zig-zags stay under water
#: perturbations of the round trip (factors on the prior): yaw damping, yaw added mass,
#: rudder and stern-plane lift, thrust coefficient, propeller lag x2
FACTORS = {"damping.linear[5]": 1.3, "added_mass.diagonal[5]": 0.75,
           "actuators.delta_r.C_L_delta": 1.25, "actuators.delta_s.C_L_delta": 0.7,
           "actuators.n.map.K_T0": 0.8, "actuators.n.time_constant_s": 2.0}


def _truth(factors):
    vals = coefficient_values(PRIOR, list(factors))
    return {n: float(v) * f for (n, f), v in zip(factors.items(), vals, strict=True)}


def manoeuvre(seed, duration=40.0, dt=0.05):
    """Propeller-speed steps with rudder and stern-plane zig-zags (commands (N, 3))."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    cmd = np.zeros((n, 3))
    levels = rng.uniform(800.0, 1500.0, 4)
    cmd[:, 0] = levels[np.minimum((t / (duration / 4)).astype(int), 3)]
    cmd[:, 1] = 0.15 * np.sign(np.sin(2 * np.pi * t / rng.uniform(8, 14) + rng.uniform(0, 6)))
    cmd[:, 2] = 0.10 * np.sign(np.sin(2 * np.pi * t / rng.uniform(6, 10) + rng.uniform(0, 6)))
    return cmd


@pytest.fixture(scope="module")
def truth():
    return _truth(FACTORS)


@pytest.fixture(scope="module")
def true_vehicle(truth):
    return with_coefficients(PRIOR, truth)


@pytest.fixture(scope="module")
def clean_log(true_vehicle):
    return Simulator(true_vehicle, dt=0.05).run(manoeuvre(1), nu0=NU0, eta0=ETA0)


@pytest.fixture(scope="module")
def cal_fd(clean_log, truth):
    return calibrate(clean_log, PRIOR, list(truth), jacobian="fd")


def test_noise_free_round_trip_recovers_identifiable_coefficients(cal_fd, truth):
    assert isinstance(cal_fd, Calibration)
    assert all(cal_fd.identifiable.values())
    err = cal_fd.relative_error(truth)
    assert max(err.values()) < 1e-3, err
    # the free run of the calibrated vehicle reproduces the log
    assert min(min(f.values()) for f in cal_fd.fit.values()) > 99.99
    # the prior was far off: the same numbers, relative to the prior
    assert all(abs(cal_fd.prior_values[n] / truth[n] - 1) > 0.15 for n in truth)


def test_calibrated_vehicle_runs_like_a_shipped_one(cal_fd, true_vehicle):
    cmd = manoeuvre(7, duration=30.0)
    ref = Simulator(true_vehicle, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    sim = Simulator(cal_fd.vehicle, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    assert fit_percent(ref.nu, sim.nu).min() > 99.9
    assert cal_fd.vehicle.params.shape == PRIOR.params.shape


def test_free_run_band_of_a_noise_free_calibration_is_tight(cal_fd):
    cmd = manoeuvre(7, duration=10.0)
    band = cal_fd.free_run_band(cmd, 0.05, nu0=NU0, eta0=ETA0, n_samples=10, rng=1)
    run = Simulator(cal_fd.vehicle, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0).nu
    assert np.array_equal(band["nu"], run) and band["n_failed"] == 0
    assert np.all(band["lower"] <= band["upper"])
    assert band["std"].max() < 1e-6 * np.abs(run).max()
    with pytest.raises(InputError):
        cal_fd.free_run_band(cmd, 0.05, level=1.5)


def test_linearised_band_agrees_with_sampled_band():
    """Two routes to a free run's spread from the coefficients' covariance: the delta method
    on the calibration's own sensitivities (``runs[...]["std"]``) and the sample standard
    deviation of vehicles drawn from the covariance and rerun (``free_run_band``)."""
    names = ["damping.linear[5]", "actuators.delta_r.C_L_delta"]
    tr = _truth({names[0]: 1.3, names[1]: 1.2})
    n, dt = 400, 0.05
    t = np.arange(n) * dt
    cmd = np.c_[np.full(n, 1200.0), 0.15 * np.sign(np.sin(2 * np.pi * t / 10)), np.zeros(n)]
    noise = NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02], output_snr_db=30.0)
    log = Simulator(with_coefficients(PRIOR, tr), dt=dt, seed=3).run(
        cmd, noise=noise, nu0=NU0, eta0=ETA0)
    cal = calibrate(log, PRIOR, names)
    run = cal.runs["log0"]
    assert run["y"].shape == run["y_hat"].shape == run["std"].shape == (n, 6)
    assert run["channels"] == ("u", "v", "w", "p", "q", "r")
    assert fit_percent(run["y"], run["y_hat"]) == pytest.approx(
        [cal.fit["log0"][c] for c in run["channels"]], abs=1e-9)
    x0 = cal.nuisance["log0"]["x0"]
    band = cal.free_run_band(cmd, dt, nu0=[x0[c] for c in "u v w p q r".split()],
                             eta0=[x0[c] for c in "x y z phi theta psi".split()],
                             act0=cal.nuisance["log0"]["act0"], n_samples=400, rng=5)
    lin, smp = run["std"][50:, [1, 5]], band["std"][50:, [1, 5]]  # v and r: the rudder's
    assert np.all(lin.mean(axis=0) > 0)
    # 400 draws: the sample std is within ~7 % (2 sigma) of the delta method's
    assert smp.mean(axis=0) == pytest.approx(lin.mean(axis=0), rel=0.15)
    assert np.corrcoef(lin[:, 1], smp[:, 1])[0, 1] > 0.9


def test_uncertainty_views_are_consistent(cal_fd):
    names = cal_fd.names
    C = cal_fd.covariance_matrix
    assert C.shape == (len(names), len(names))
    assert np.allclose(C, C.T)
    assert np.all(np.linalg.eigvalsh(C) >= -1e-12 * np.abs(C).max())
    for n in names:
        assert cal_fd.sigma[n] == pytest.approx(np.sqrt(cal_fd.covariance[n][n]), rel=1e-12)
        assert cal_fd.correlation[n][n] == 1.0
    prov = cal_fd.provenance
    assert prov["optimiser"]["status"] > 0 and prov["options"]["jacobian"] == "fd"
    assert prov["covariance"]["method"] in ("white", "sandwich")


def test_exact_and_fd_jacobians_give_the_same_estimate():
    from auvsid.calibrate.engine import CalibrationProblem
    from auvsid.calibrate.logs import as_cal_logs

    free = ["damping.linear[5]", "actuators.delta_r.C_L_delta", "actuators.n.map.K_T0"]
    tr = _truth({free[0]: 1.3, free[1]: 0.75, free[2]: 1.2})
    log = Simulator(with_coefficients(PRIOR, tr), dt=0.05).run(manoeuvre(2, 20.0), nu0=NU0,
                                                               eta0=ETA0)
    a = calibrate(log, PRIOR, free, jacobian="fd")
    b = calibrate(log, PRIOR, free, jacobian="exact")
    assert b.provenance["options"]["jacobian"] == "exact"
    for n in free:
        assert b.estimates[n] == pytest.approx(a.estimates[n], rel=1e-6)
        assert b.estimates[n] == pytest.approx(tr[n], rel=1e-6)
    # the two Jacobians at the prior, nuisance columns included
    prob = CalibrationProblem(PRIOR, free, as_cal_logs(log, PRIOR), current=True)
    z = np.zeros(prob.n_params)
    Jf, Je = prob.jacobian_fd(z), prob.jacobian_exact(z)
    assert np.linalg.norm(Je - Jf) < 1e-5 * np.linalg.norm(Je)


def test_iodata_route_equals_log_route():
    free = ["damping.linear[5]"]
    tr = _truth({free[0]: 1.3})
    short = Simulator(with_coefficients(PRIOR, tr), dt=0.05).run(manoeuvre(3, 15.0), nu0=NU0,
                                                                  eta0=ETA0)
    d = short.to_iodata(inputs=["cmd_n", "cmd_delta_r", "cmd_delta_s", "n", "delta_r",
                                "delta_s"])
    a = calibrate(short, PRIOR, free, jacobian="fd")
    b = calibrate(d, PRIOR, free, jacobian="fd")
    assert b.estimates[free[0]] == pytest.approx(a.estimates[free[0]], rel=1e-7)
    assert a.estimates[free[0]] == pytest.approx(tr[free[0]], rel=1e-7)
    # the IOData's applied values are a start of the actuator states, estimated along
    assert b.nuisance["log0"]["estimated_x0"][-3:] == ["act.n", "act.delta_r", "act.delta_s"]


def test_constant_current_is_estimated_per_log():
    free = ["damping.linear[5]", "actuators.delta_r.C_L_delta"]
    tr = _truth({free[0]: 1.3, free[1]: 0.8})
    veh = with_coefficients(PRIOR, tr)
    speed, towards = 0.3, 0.6
    logs = [Simulator(veh, dt=0.05, current=(speed, towards)).run(manoeuvre(s, 20.0),
                                                                   nu0=NU0, eta0=ETA0)
            for s in (5, 6)]
    cal = calibrate(logs, PRIOR, free, current=True)
    for n in free:
        assert cal.estimates[n] == pytest.approx(tr[n], rel=1e-5)
    for lg in ("log0", "log1"):
        c_n, c_e = cal.nuisance[lg]["current_north_east"]
        assert (c_n, c_e) == pytest.approx((speed * np.cos(towards), speed * np.sin(towards)),
                                           abs=1e-6)


def test_toml_and_json_outputs(cal_fd, tmp_path):
    path = cal_fd.to_toml(tmp_path / "my_auv.toml")
    back = load_vehicle(path)
    assert np.array_equal(back.params, cal_fd.vehicle.params)
    cal = back.source_dict["calibration"]
    assert set(cal["sigma"]) == set(cal_fd.names)
    assert "calibrated by auvsid" in cal["provenance"]["damping.linear[5]"]
    out = cal_fd.save(tmp_path / "run")
    d = json.loads((out / "calibration.json").read_text())
    assert d["estimates"] == pytest.approx(cal_fd.estimates)
    assert load_vehicle(out / d["vehicle_file"]).name == "remus100-fossen-calibrated"
    before = (out / "calibration.json").read_text()
    with pytest.raises((InputError, FileExistsError)):
        cal_fd.save(out)
    assert (out / "calibration.json").read_text() == before
    cal_fd.save(out, force=True)


def test_structural_non_identifiability_is_reported_and_held_at_prior(clean_log):
    # rigid-body yaw inertia and yaw added mass enter only as their sum
    free = ["rigid_body.inertia[2]", "added_mass.diagonal[5]", "damping.linear[5]"]
    cal = calibrate(clean_log.slice(0.0, 20.0), PRIOR, free, jacobian="fd")
    assert cal.identifiable == {"rigid_body.inertia[2]": False,
                                "added_mass.diagonal[5]": False, "damping.linear[5]": True}
    combo = cal.combinations[0]
    assert set(combo["weights"]) >= {"rigid_body.inertia[2]", "added_mass.diagonal[5]"}
    assert combo["singular_value"] < 1e-3 * cal.singular_values[0]
    assert "sum" in cal.suggestions["added_mass.diagonal[5]"]
    assert "yaw" in cal.suggestions["added_mass.diagonal[5]"]
    # two of the three directions determined (the sum, and the damping), one identifiable
    assert cal.n_determined == 2


def test_free_none_selects_an_identifiable_set(clean_log):
    cal = calibrate(clean_log.slice(0.0, 20.0), PRIOR, None, jacobian="fd", max_nfev=3)
    sel = cal.provenance["selection"]
    assert set(cal.names) <= set(sel["candidates"]) and cal.names == sel["chosen"]
    assert "actuators.delta_r.C_L_delta" in cal.names
    assert not any(n.startswith(("rigid_body.", "environment.")) for n in cal.names)


def test_unknown_coefficient_names_it_and_close_matches(clean_log, tmp_path):
    with pytest.raises(InputError) as e:
        calibrate(clean_log, PRIOR, ["damping.lineer[5]"], jacobian="fd")
    msg = str(e.value)
    assert "damping.lineer[5]" in msg and "damping.linear[5]" in msg and "\n" not in msg


def test_log_without_the_vehicles_actuators(clean_log):
    d = clean_log.to_iodata(inputs=["cmd_n", "cmd_delta_r"])
    with pytest.raises(InputError) as e:
        calibrate(d, PRIOR, ["damping.linear[5]"], jacobian="fd")
    msg = str(e.value)
    assert "delta_s" in msg and "command channel" in msg and "\n" not in msg
    # the applied values alone are not the commands
    with pytest.raises(InputError, match="applied value"):
        calibrate(clean_log.to_iodata(), PRIOR, ["damping.linear[5]"], jacobian="fd")


def test_undeterminable_free_set_is_refused():
    cmd = np.tile([1200.0, 0.1, 0.0], (200, 1))  # the stern plane never moves
    log = Simulator(PRIOR, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    with pytest.raises(InputError) as e:
        calibrate(log, PRIOR, ["actuators.delta_s.C_L_delta"], jacobian="fd")
    msg = str(e.value)
    assert "cannot determine" in msg and "stern-plane" in msg and "\n" not in msg


def test_bad_options_are_one_line(clean_log):
    for kw in ({"loss": "cauchy2"}, {"jacobian": "ad"}, {"initial_state": "zero"},
               {"prior_weight": -1.0}, {"max_nfev": 0}, {"outputs": ["u", "speed"]}):
        with pytest.raises(InputError) as e:
            calibrate(clean_log, PRIOR, ["damping.linear[5]"], **kw)
        assert "\n" not in str(e.value)


def test_top_level_callable():
    assert auvsid.calibrate is auvsid.calibrate  # the sub-package, callable
    assert callable(auvsid.calibrate)


def test_noise_levels_kernel():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 10, 4001)[:, None]
    y = np.sin(t) + 0.01 * rng.standard_normal((4001, 1))
    assert noise_levels(y)[0] == pytest.approx(0.01, rel=0.1)
    # noise-free: the floor, 1 % of the group's largest standard deviation
    z = np.c_[np.sin(t), 1e-6 * np.sin(t)]
    lv = noise_levels(z, ["a", "a"])
    assert lv[0] == pytest.approx(lv[1]) == pytest.approx(0.01 * np.sin(t).std())


def test_select_free_kernel():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((100, 1))
    J = 100 * np.c_[a, rng.standard_normal((100, 1)), a]  # columns 0 and 2 identical
    chosen, info = select_free(J, ["a", "b", "c"])
    assert len(chosen) == 2 and "b" in chosen and info["r_diag"][-1] < 1e-9


def test_fixed_b_window_and_variance_factor():
    """The window is the data's lag or b of a log's samples, whichever is wider; the
    determined part of the covariance is scaled by (cv(L/N) / 1.96)^2, the prior's part not."""
    from auvsid.calibrate.identifiability import identifiability
    from auvsid.calibrate.result import (
        calibration_lags,
        calibration_window,
        covariance_from_jacobian,
    )
    from auvsid.kernels.covariance import fixed_b_critical_value

    rng = np.random.default_rng(11)
    r = rng.standard_normal(3 * 2000)  # 2000 samples of 3 channels, white
    w = calibration_window(r, 3)
    assert w["lags"] == 300 and w["b_effective"] == pytest.approx(0.15)
    assert w["critical_value"] == pytest.approx(fixed_b_critical_value(0.15))
    assert w["variance_factor"] == pytest.approx((w["critical_value"] / 1.959964) ** 2)
    w2 = calibration_window(r, 3, n_logs=2)  # two logs of 1000: the window is a log's
    assert w2["lags"] == 150 and w2["b_effective"] == pytest.approx(0.075)
    w0 = calibration_window(r, 3, b=0.0)
    assert w0["lags"] == calibration_lags(r, 3) == w0["data_lags"]
    # strongly coloured residuals: the data's window wins when it is the wider
    ar = np.zeros(2000)
    for k in range(1, 2000):
        ar[k] = 0.995 * ar[k - 1] + rng.standard_normal()
    wa = calibration_window(ar, 1, b=0.01)
    assert wa["lags"] == wa["data_lags"] > 20
    with pytest.raises(InputError, match="fixed-b fraction"):
        calibration_window(r, 3, b=1.5)
    J = rng.standard_normal((6000, 3))
    J[:, 2] *= 1e-9  # an undetermined direction: the prior's variance there
    ana = identifiability(J, ["a", "b", "c"])
    assert int(np.sum(ana["determined"])) == 2
    c1, i1 = covariance_from_jacobian(J, np.zeros((6000, 0)), r, 3, ana, 2.0, lags=300)
    c2, i2 = covariance_from_jacobian(J, np.zeros((6000, 0)), r, 3, ana, 2.0, lags=300,
                                      variance_factor=w["variance_factor"])
    np.testing.assert_allclose(i2["determined_covariance"],
                               w["variance_factor"] * i1["determined_covariance"], rtol=1e-12)
    np.testing.assert_allclose(c2 - i2["determined_covariance"],
                               c1 - i1["determined_covariance"], rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_noisy_round_trip_and_free_run_on_an_unseen_log(truth, true_vehicle):
    """30 dB errors-in-variables noise on inputs and outputs and process noise (the seed
    paper's Case 2 levels): the coefficients to 5 %, the free run on an unseen log >= 97 %
    on the velocities the actuators excite."""
    factors = {**FACTORS, "damping.linear[4]": 1.3}
    tr = _truth(factors)
    veh = with_coefficients(PRIOR, tr)
    noise = NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02], input_snr_db=30.0,
                      output_snr_db=30.0)
    logs = [Simulator(veh, dt=0.05, seed=s).run(manoeuvre(s, 60.0), noise=noise, nu0=NU0, eta0=ETA0)
            for s in (1, 2)]
    cal = calibrate(logs, PRIOR, list(tr))
    err = cal.relative_error(tr)
    assert max(err.values()) < 0.05, err
    assert all(cal.identifiable.values())
    cmd = manoeuvre(9, 60.0)
    ref = Simulator(veh, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    sim = Simulator(cal.vehicle, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    fit = fit_percent(ref.nu, sim.nu)
    assert fit[[0, 1, 2, 4, 5]].min() >= 97.0, fit  # u v w q r
    # the prior's own free run is far worse on the same log
    prior = Simulator(PRIOR, dt=0.05).run(cmd, nu0=NU0, eta0=ETA0)
    assert fit_percent(ref.nu, prior.nu)[[0, 4]].max() < 80.0


@pytest.mark.slow
def test_robust_loss_resists_outliers():
    free = ["damping.linear[5]", "actuators.delta_r.C_L_delta"]
    truth = _truth({free[0]: 1.3, free[1]: 1.25})
    log = Simulator(with_coefficients(PRIOR, truth), dt=0.05).run(manoeuvre(4), nu0=NU0, eta0=ETA0)
    d = log.to_iodata(inputs=["cmd_n", "cmd_delta_r", "cmd_delta_s", "n", "delta_r",
                              "delta_s"])
    rng = np.random.default_rng(5)
    y = d.y.copy()
    bad = rng.choice(len(y), size=len(y) // 50, replace=False)
    y[bad] += 0.3 * rng.choice([-1.0, 1.0], size=(bad.size, y.shape[1]))
    spoilt = type(d)(d.t, d.u, y, d.dt, d.u_names, d.y_names)
    lin = calibrate(spoilt, PRIOR, free)
    rob = calibrate(spoilt, PRIOR, free, loss="soft_l1")
    e_lin = max(lin.relative_error({n: truth[n] for n in free}).values())
    e_rob = max(rob.relative_error({n: truth[n] for n in free}).values())
    assert e_rob < 0.01 and e_rob < 0.3 * e_lin, (e_rob, e_lin)


def test_mmg_ship_round_trip_noise_free():
    """An MMG ship (kvlcc2-mmg, 3-DOF) calibrates like a 6-DOF vehicle: a 600 s zig-zag log
    of the file with yaw damping, sway damping, sway added mass, the propeller's thrust
    coefficient and the rudder's lift slope perturbed, calibrated from the unperturbed file
    (forward differences through the MMG kernel): every coefficient back to 1e-6."""
    from auvsid.sim.mmg import load_mmg
    from auvsid.sim.ship import ShipSimulator

    prior = load_mmg("kvlcc2-mmg")
    factors = {"hull_forces.N_r_dash": 1.3, "hull_forces.Y_v_dash": 0.8,
               "added_mass.m_y_dash": 1.25, "propeller.k_0": 0.8, "rudder.f_alpha": 1.25}
    tr = dict(zip(factors, map(float, coefficient_values(prior, list(factors))
                               * np.array(list(factors.values()))), strict=True))
    t = np.arange(600) * 1.0
    cmd = np.c_[np.radians(20) * np.sign(np.sin(2 * np.pi * t / 150)),
                np.where(t < 300, 10.0, 8.0)]
    log = ShipSimulator(with_coefficients(prior, tr), dt=0.1).run(
        np.repeat(cmd, 10, axis=0), speed=1.0).decimate(10)
    cal = calibrate(log, "kvlcc2-mmg", list(tr))
    assert cal.provenance["options"]["jacobian"] == "fd"
    assert all(cal.identifiable.values())
    assert max(cal.relative_error(tr).values()) < 1e-6
    assert set(cal.fit["log0"]) == {"u", "v", "r"}  # the ship's states, not the zero columns
    assert cal.runs["log0"]["command_names"] == ("delta", "n")
    with pytest.raises(InputError, match="current"):
        calibrate(log, prior, list(tr), current=True)
    with pytest.raises(InputError, match="no channel w"):
        calibrate(log, prior, list(tr), outputs=["u", "w"])


def test_a_coefficient_pushed_across_zero_is_named_at_its_sign_bound():
    """Logs of a yaw damping 1000 times below the prior's: the fit stops at the sign bound
    (1 % of the prior) and says so, in the result, its report and its provenance."""
    from auvsid.report.calibration import calibration_report

    v = float(coefficient_values(PRIOR, ["damping.linear[5]"])[0])
    truth = with_coefficients(PRIOR, {"damping.linear[5]": 1e-3 * v})
    n, dt = 200, 0.05
    t = np.arange(n) * dt
    cmd = np.c_[np.full(n, 1200.0), 0.15 * np.sign(np.sin(2 * np.pi * t / 6)), np.zeros(n)]
    log = Simulator(truth, dt=dt).run(cmd, nu0=NU0, eta0=ETA0)
    cal = calibrate(log, PRIOR, ["damping.linear[5]", "actuators.delta_r.C_L_delta"])
    assert cal.at_sign_bound == ["damping.linear[5]"]
    assert cal.estimates["damping.linear[5]"] == pytest.approx(0.01 * v, rel=1e-6)
    assert "At the sign bound" in calibration_report(cal).render()
    assert cal.to_dict()["provenance"]["at_sign_bound"] == ["damping.linear[5]"]
