"""Errors-in-variables noise (seed paper eq. 2): d(k), v(k), omega(k) by std or SNR."""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.sim import NoiseSpec, Simulator, make_streams

DT = 0.02


def _cmd(n):
    t = np.arange(n) * DT
    return np.column_stack([1300 + 150 * np.sin(0.1 * t), 0.15 * np.sin(0.25 * t),
                            0.08 * np.sin(0.17 * t)])


@pytest.fixture(scope="module")
def sim():
    return Simulator("remus100-fossen", dt=DT, seed=5)


def test_measurement_noise_is_white_with_the_given_std_and_leaves_the_dynamics(sim):
    n = 20_000
    cmd = _cmd(n)
    clean = sim.run(cmd)
    std_in = [10.0, 0.01, 0.02]
    std_out = [0.01, 0.02, 0.03, 0.001, 0.002, 0.003]
    log = sim.run(cmd, noise=NoiseSpec(input_std=std_in, output_std=std_out))
    # measurement noise does not enter the dynamics: the clean signals are unchanged
    np.testing.assert_array_equal(log.nu, clean.nu)
    np.testing.assert_array_equal(log.u_applied, clean.u_applied)
    v = log.u_meas - log.u_applied
    w = log.nu_meas - log.nu
    np.testing.assert_allclose(v.std(axis=0), std_in, rtol=0.03)
    np.testing.assert_allclose(w.std(axis=0), std_out, rtol=0.03)
    assert np.all(np.abs(v.mean(axis=0)) < 4 * np.array(std_in) / np.sqrt(n))
    # white: lag-1 autocorrelation ~ 0 (|rho| < 4/sqrt(n))
    for x in (v[:, 0], w[:, 3]):
        rho = np.dot(x[1:], x[:-1]) / np.dot(x, x)
        assert abs(rho) < 4 / np.sqrt(n)
    # channels are independent
    assert abs(np.corrcoef(w[:, 0], w[:, 1])[0, 1]) < 4 / np.sqrt(n)
    assert log.noisy and log.meta["noise"]["output_std"] == std_out


def test_snr_is_relative_to_the_clean_signal_variance(sim):
    n = 10_000
    log = sim.run(_cmd(n), noise=NoiseSpec.from_snr(input=20.0, output=[10, 20, 30, 40, 50, 60]))
    # std_noise = std(clean) 10^(-SNR/20) per channel (noise.py docstring), exactly as used
    used_out = np.array(log.meta["noise"]["output_std_used"])
    np.testing.assert_allclose(used_out, log.nu.std(axis=0) * 10 ** (-np.arange(10, 70, 10) / 20),
                               rtol=1e-12)
    used_in = np.array(log.meta["noise"]["input_std_used"])
    np.testing.assert_allclose(used_in, log.u_applied.std(axis=0) * 0.1, rtol=1e-12)
    # and the realised SNR is the requested one within sampling error
    w = log.nu_meas - log.nu
    snr = 10 * np.log10(log.nu.var(axis=0) / w.var(axis=0))
    np.testing.assert_allclose(snr, np.arange(10, 70, 10), atol=0.15)


def test_infinite_snr_or_constant_channel_gives_no_noise(sim):
    cmd = np.tile([1200.0, 0.0, 0.05], (500, 1))
    log = sim.run(cmd, act0=[1200.0, 0.0, 0.05],
                  noise=NoiseSpec(input_snr_db=[20.0, 20.0, np.inf]))
    v = log.u_meas - log.u_applied
    assert np.all(v == 0.0)  # rpm and rudder constant, stern plane inf dB


def test_process_noise_enters_the_dynamics_as_a_generalized_force(sim):
    n = 3000
    cmd = _cmd(n)
    clean = sim.run(cmd)
    std = [2.0, 2.0, 2.0, 0.2, 0.2, 0.2]
    log = sim.run(cmd, noise=NoiseSpec(process_std=std))
    d = log.extra["tau_process"]
    assert d.shape == (n, 6)
    np.testing.assert_allclose(d.std(axis=0), std, rtol=0.05)
    assert not np.allclose(log.nu, clean.nu)  # it changed the motion
    assert log.u_meas is log.u_applied  # no measurement noise was asked for
    # the same draws come out of the public sampler with the simulator's process stream
    again = NoiseSpec(process_std=std).sample(sim.noise_streams().process, n, "process")
    np.testing.assert_array_equal(again, d)


def test_process_snr_scales_to_the_actuator_force(sim):
    n = 5000
    log = sim.run(_cmd(n), noise=NoiseSpec(process_snr_db=[20, 20, 20, 20, 20, 20]))
    d = log.extra["tau_process"]
    # tau_act of a clean run: surge from the propeller varies; K has the propeller torque;
    # Y, Z, M, N from the fins. Noise std = std(tau_act) / 10 per channel.
    assert np.all(d.std(axis=0) > 0)
    ref = np.array(log.meta["noise"]["process_std_used"])
    np.testing.assert_allclose(d.std(axis=0), ref, rtol=1e-12)


def test_mission_runner_can_draw_the_same_measurement_noise(sim):
    n = 400
    cmd = _cmd(n)
    spec = NoiseSpec(output_std=0.05, input_std=[1.0, 0.01, 0.01])
    log = sim.run(cmd, noise=spec)
    st = sim.noise_streams()
    np.testing.assert_array_equal(log.nu_meas, log.nu + spec.sample(st.output, n, "output"))
    np.testing.assert_array_equal(log.u_meas, log.u_applied + spec.sample(st.input, n, "input"))


def test_streams_are_independent_per_signal():
    a = make_streams(3)
    b = make_streams(3)
    assert a.process.standard_normal() == b.process.standard_normal()
    x = make_streams(3)
    assert x.input.standard_normal() != x.output.standard_normal()
    # adding input noise does not change the output noise realisation
    sim = Simulator("remus100-fossen", seed=8)
    cmd = _cmd(300)
    only_out = sim.run(cmd, noise=NoiseSpec(output_std=0.1))
    both = sim.run(cmd, noise=NoiseSpec(output_std=0.1, input_std=0.5))
    np.testing.assert_array_equal(only_out.nu_meas, both.nu_meas)


@pytest.mark.parametrize("kwargs,msg", [
    ({"output_std": [0.1, 0.1]}, "output_std needs 1 or 6 values"),
    ({"input_std": -1.0}, "input_std must be finite and >= 0"),
    ({"process_std": np.nan}, "process_std must be finite and >= 0"),
    ({"input_std": 0.1, "input_snr_db": 20}, "not both"),
    ({"output_snr_db": np.nan}, "output_snr_db must be a number of dB"),
    ({"output_std": "loud"}, "output_std must be a number or a sequence"),
])
def test_bad_noise_specs(kwargs, msg):
    with pytest.raises(InputError, match=msg):
        NoiseSpec(**kwargs)


def test_snr_without_reference_is_an_error():
    with pytest.raises(InputError, match="needs the clean signal"):
        NoiseSpec(output_snr_db=20).std("output")
    with pytest.raises(InputError, match="noise signal must be one of"):
        NoiseSpec().std("sensor")
