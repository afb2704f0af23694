"""Excitation signals: exact values, limits, excitation warnings, bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from auvsid import signals
from auvsid._validation import InputError

DEG = np.pi / 180


def test_sum_of_sines_matches_closed_form():
    t = np.linspace(0, 100, 1001)
    x = signals.sum_of_sines(t, [2.0, 0.5], [10.0, 3.0], phases=[0.1, 0.0], offset=1.0)
    ref = 1.0 + 2.0 * np.sin(2 * np.pi * t / 10 + 0.1) + 0.5 * np.sin(2 * np.pi * t / 3)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)


def test_single_sine_warns_it_cannot_excite_a_nonlinearity():
    with pytest.warns(signals.ExcitationWarning, match="single sinusoid"):
        signals.sum_of_sines(np.arange(100.0), [1.0], [10.0])


def test_multisine_peak_band_and_seed():
    dt, n = 0.1, 6000
    a = signals.multisine(n, dt, 0.3, band=(0.01, 0.2), rng=np.random.default_rng(5))
    b = signals.multisine(n, dt, 0.3, band=(0.01, 0.2), rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a)) == pytest.approx(0.3, abs=1e-12)
    # all power inside the band: the periodogram outside holds < 1e-20 of the total
    spec = np.abs(np.fft.rfft(a)) ** 2
    f = np.fft.rfftfreq(n, dt)
    outside = (f < 0.01 - 1e-9) | (f > 0.2 + 1e-9)
    assert spec[outside].sum() < 1e-20 * spec.sum()


def test_multilevel_visits_the_levels_and_holds():
    rng = np.random.default_rng(2)
    x = signals.multilevel(5000, 5, hold=(10, 40), rng=rng, lo=-1, hi=1)
    assert set(np.unique(x)) <= set(np.linspace(-1, 1, 5))
    assert len(np.unique(x)) == 5
    # each run of constant value lasts >= 10 samples, except possibly the last one
    changes = np.flatnonzero(np.diff(x)) + 1
    runs = np.diff(np.concatenate([[0], changes]))
    assert runs.min() >= 10


def test_prbs_is_binary_and_warns():
    with pytest.warns(signals.ExcitationWarning, match="2 distinct levels"):
        x = signals.prbs(1000, 2.0, hold=5, rng=np.random.default_rng(0), offset=1.0)
    assert set(np.unique(x)) == {-1.0, 3.0}


def test_chirp_bounded_and_sweeps():
    t = np.arange(0, 200, 0.05)
    x = signals.chirp(t, 0.01, 0.5, amplitude=2.0)
    assert np.max(np.abs(x)) <= 2.0 + 1e-12
    # zero crossings are denser at the end than at the start (the frequency rises)
    zc = np.flatnonzero(np.diff(np.sign(x)))
    assert np.sum(zc > 3 * len(t) // 4) > 3 * np.sum(zc < len(t) // 4)


def test_check_excitation():
    rng = np.random.default_rng(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert signals.check_excitation(rng.uniform(-1, 1, 500))
    with pytest.warns(signals.ExcitationWarning, match="constant"):
        assert not signals.check_excitation(np.ones(10))


def test_commands_respect_limits():
    limits = {"n_rpm": (-1525, 1525), "delta_r": (-15 * DEG, 15 * DEG),
              "delta_s": (-15 * DEG, 15 * DEG)}
    cmd = signals.commands(1000.0, np.zeros(10), np.full(10, 0.1), vehicle=limits)
    assert cmd.shape == (10, 3)
    np.testing.assert_array_equal(cmd[:, 0], 1000.0)
    with pytest.raises(InputError, match="delta_r command spans"):
        signals.commands(1000.0, np.full(10, 0.5), 0.0, vehicle=limits)
    clipped = signals.commands(1000.0, np.full(10, 0.5), 0.0, vehicle=limits, clip=True)
    assert clipped[:, 1].max() == pytest.approx(15 * DEG)


def test_case1_design_within_remus_limits_and_rich():
    cmd = signals.case1_commands(600.0, 0.02)
    assert cmd.shape == (30000, 3)
    assert 0 < cmd[:, 0].min() and cmd[:, 0].max() < 1525
    assert np.abs(cmd[:, 1]).max() < 13.6 * DEG  # rudder inside Prestero's tighter fin limit
    assert np.abs(cmd[:, 2]).max() > 15 * DEG  # the stern sum exceeds the limit on purpose
    limits = {"n_rpm": (-1525, 1525), "delta_r": (-15 * DEG, 15 * DEG),
              "delta_s": (-15 * DEG, 15 * DEG)}
    clipped = signals.case1_commands(600.0, 0.02, vehicle=limits)
    assert np.abs(clipped[:, 2]).max() == pytest.approx(15 * DEG)
    for j in range(3):  # several amplitudes: every channel passes the excitation check
        assert signals.check_excitation(clipped[:, j])
    with pytest.warns(signals.ExcitationWarning, match="one sinusoid per actuator"):
        signals.case1_commands(600.0, 0.02, literal=True)


@pytest.mark.parametrize("name", sorted(set(signals.SIGNALS) - {"prbs", "sines-literal"}))
def test_every_design_is_reproducible_and_in_limits(name):
    prestero = {"n_rpm": (-1500, 1500), "delta_r": (-13.6 * DEG, 13.6 * DEG),
                "delta_s": (-13.6 * DEG, 13.6 * DEG)}
    a = signals.design_commands(name, 300.0, 0.1, seed=4, vehicle=prestero)
    b = signals.design_commands(name, 300.0, 0.1, seed=4, vehicle=prestero)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3000, 3)
    assert np.all(np.isfinite(a))
    assert np.abs(a[:, 0]).max() <= 1500 and np.abs(a[:, 1:]).max() <= 13.6 * DEG + 1e-15


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: signals.sum_of_sines(np.arange(3.0), [1.0], [0.0]), "periods must be > 0"),
        (lambda: signals.sum_of_sines(np.arange(3.0), [1.0, 2.0], [1.0]), "length 2"),
        (lambda: signals.sum_of_sines([0.0, np.nan], [1.0], [1.0]), "NaN"),
        (lambda: signals.multisine(100, 0.1, 1.0, band=(0.1, 9.0), rng=np.random.default_rng()),
         "Nyquist"),
        (lambda: signals.multisine(100, 0.1, 1.0, band=(0.01, 1.0)), "explicit rng"),
        (lambda: signals.multilevel(100, 1, (1, 2), np.random.default_rng()), "levels"),
        (lambda: signals.design_commands("square", 10.0, 0.1), "unknown signal 'square'"),
        (lambda: signals.design_commands("sines", -1.0, 0.1), "duration"),
        (lambda: signals.design_commands("sines", 10.0, 0.0), "dt"),
    ],
)
def test_bad_input_is_one_line_error(call, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", signals.ExcitationWarning)
        with pytest.raises(InputError, match=match) as exc:
            call()
    assert "\n" not in str(exc.value)
