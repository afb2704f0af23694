"""The field's metrics: RMS/NRMS/R², k-step RMSE, and the IMO MSC.137(76) manoeuvring figures
on analytic trajectories (circles of known radius, zig-zags of known overshoot)."""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.metrics import (
    circle_fit,
    fit_percent,
    kstep_rmse,
    nrms_error,
    r_squared,
    rms_error,
    turning_circle,
    zigzag_overshoots,
)
from auvsid.model import HammersteinModel


# ---------------------------------------------------------------------------- RMS, NRMS, R²
def test_rms_nrms_r2_known_values():
    y = np.array([[1.0, 0.0], [-1.0, 2.0], [1.0, 0.0], [-1.0, 2.0]])  # std 1 and 1
    y_hat = np.column_stack([y[:, 0] + 0.5, np.ones(4)])  # error 0.5; the mean
    np.testing.assert_allclose(rms_error(y, y_hat), [0.5, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(nrms_error(y, y_hat), [0.5, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r_squared(y, y_hat), [0.75, 0.0], rtol=0, atol=1e-15)
    assert r_squared(y, -y)[0] == pytest.approx(-3.0, abs=1e-15)  # worse than the mean: < 0


def test_nrms_is_one_minus_fit_and_r2_one_minus_nrms_squared():
    g = np.random.default_rng(7)
    y = g.normal(size=(500, 3)) * [1.0, 10.0, 0.1] + [0.0, 5.0, -2.0]
    y_hat = y + 0.3 * g.normal(size=y.shape) * [1.0, 10.0, 0.1]
    nrms = nrms_error(y, y_hat)
    np.testing.assert_allclose(fit_percent(y, y_hat), 100 * (1 - nrms), rtol=1e-12)
    np.testing.assert_allclose(r_squared(y, y_hat), 1 - nrms**2, rtol=1e-12)
    np.testing.assert_allclose(rms_error(y, y_hat), nrms * y.std(axis=0), rtol=1e-12)


def test_error_metrics_bad_input():
    with pytest.raises(InputError, match="output 1 of y is constant: NRMS"):
        nrms_error(np.column_stack([np.arange(5.0), np.ones(5)]), np.zeros((5, 2)))
    with pytest.raises(InputError, match="same shape"):
        rms_error(np.zeros((5, 2)), np.zeros((5, 3)))
    y = np.arange(6.0)[:, None]
    y_hat = y.copy()
    y_hat[3] = np.nan
    assert np.isnan(rms_error(y, y_hat)[0])  # a diverged run is not hidden
    assert rms_error(y, y_hat, nan_policy="omit")[0] == 0.0


# ---------------------------------------------------------------------------- k-step
class _Predictor:
    """A model whose k-step prediction is known: NaN for the first k rows, then y + k/10."""

    def __init__(self, nan_at=None):
        self.nan_at = nan_at

    def predict(self, u, y, steps=1):
        out = np.asarray(y, dtype=float) + steps / 10
        out[:steps] = np.nan
        if self.nan_at is not None:
            out[self.nan_at:] = np.nan
        return out


def test_kstep_rmse_scores_the_predictor_after_its_leading_rows():
    y = np.random.default_rng(1).normal(size=(30, 2))
    for k in (1, 3, 7):
        np.testing.assert_allclose(kstep_rmse(_Predictor(), None, y, k), [k / 10] * 2,
                                   rtol=1e-14)
    assert np.all(np.isnan(kstep_rmse(_Predictor(nan_at=20), None, y, 2)))  # diverged: NaN
    with pytest.raises(InputError, match="fills fewer than 2 rows"):
        kstep_rmse(_Predictor(nan_at=3), None, y, 2)


def test_kstep_rmse_of_a_model_on_its_own_data_and_against_predict():
    m = HammersteinModel([[0.9, 0.1], [0.0, 0.7]], [[1.0], [0.5]], [[1.0, 0.0], [0.0, 1.0]],
                         [[0.0], [0.0]])
    g = np.random.default_rng(3)
    u = g.normal(size=(400, 1))
    y = np.asarray(m.simulate(u))
    assert np.max(kstep_rmse(m, u, y, 5)) < 1e-10  # noise-free: the predictor is exact
    y_noisy = y + 0.05 * g.normal(size=y.shape)
    pred = m.predict(u, y_noisy, 5)
    ok = np.all(np.isfinite(pred), axis=1)
    direct = np.sqrt(np.mean((y_noisy[ok] - pred[ok]) ** 2, axis=0))
    np.testing.assert_allclose(kstep_rmse(m, u, y_noisy, 5), direct, rtol=1e-12)
    assert np.all(direct > 0.01)


# ---------------------------------------------------------------------------- turning circle
def _turn(r1, r2, psi0=0.7, side=1.0, speed=2.0, m=4000, turns=2.0, origin=(10.0, -5.0),
          on_grid=True):
    """Straight approach, then a quarter circle of radius r1, then circles of radius r2.

    By construction (original course along +x before the rotation by psi0): at 90° the
    position is (r1, r1) and at 180° it is (r1 - r2, r1 + r2): advance r1, transfer r1,
    tactical diameter r1 + r2, steady diameter 2 r2, steady rate speed / r2.
    """
    n_th = int(4 * turns) * m + (1 if on_grid else 4)  # on_grid: holds k·90° exactly
    th = np.linspace(0.0, 2 * np.pi * turns, n_th)  # else 90° and 180° fall between samples
    q = th <= np.pi / 2
    xs = np.where(q, r1 * np.sin(th), r1 + r2 * (np.sin(th) - 1))
    ys = np.where(q, r1 * (1 - np.cos(th)), r1 - r2 * np.cos(th))
    # time: arc length / speed, r1 on the first quarter, r2 after
    ts = np.where(q, r1 * th, r1 * np.pi / 2 + r2 * (th - np.pi / 2)) / speed
    n_app = 50
    ta = -speed * np.arange(n_app, 0, -1) * 0.5 / speed
    xa, ya = speed * ta, np.zeros(n_app)
    x = np.concatenate([xa, xs])
    y = side * np.concatenate([ya, ys])
    psi = psi0 + side * np.concatenate([np.zeros(n_app), th])
    t = np.concatenate([ta, ts])
    # the rudder order is given at th = 0: the last sample with the rudder amidships
    delta = np.concatenate([np.zeros(n_app + 1), np.full(th.size - 1, -0.6 * side)])
    c, s = np.cos(psi0), np.sin(psi0)
    X = origin[0] + c * x - s * y
    Y = origin[1] + s * x + c * y
    return X, Y, (psi + np.pi) % (2 * np.pi) - np.pi, delta, t  # heading wrapped


@pytest.mark.parametrize(("side", "on_grid"), [(1.0, True), (-1.0, True), (1.0, False)])
def test_turning_circle_of_known_radius(side, on_grid):
    R = 37.5
    d = turning_circle(*_turn(R, R, side=side, on_grid=on_grid))
    for key, want in (("advance", R), ("transfer", R), ("tactical_diameter", 2 * R),
                      ("steady_diameter", 2 * R)):
        assert d[key] == pytest.approx(want, rel=1e-6), key
    assert d["steady_turning_rate"] == pytest.approx(side * 2.0 / R, rel=1e-9)
    assert d["execute_index"] == 50


def test_turning_circle_two_radii_separates_advance_tactical_and_steady():
    r1, r2 = 60.0, 25.0
    d = turning_circle(*_turn(r1, r2, psi0=-2.5))
    assert d["advance"] == pytest.approx(r1, rel=1e-6)
    assert d["transfer"] == pytest.approx(r1, rel=1e-6)
    assert d["tactical_diameter"] == pytest.approx(r1 + r2, rel=1e-6)
    assert d["steady_diameter"] == pytest.approx(2 * r2, rel=1e-9)
    assert d["steady_turning_rate"] == pytest.approx(2.0 / r2, rel=1e-9)


def test_turning_circle_bad_input():
    x, y, psi, delta, t = _turn(30.0, 30.0, turns=0.45)
    with pytest.raises(InputError, match="need 180°"):
        turning_circle(x, y, psi, delta, t)
    x, y, psi, delta, t = _turn(30.0, 30.0, turns=0.75)
    with pytest.raises(InputError, match="no steady turn after 360°"):
        turning_circle(x, y, psi, delta, t)
    with pytest.raises(InputError, match="rudder never moves"):
        turning_circle(x, y, psi, np.zeros_like(x), t)
    with pytest.raises(InputError, match="psi must have"):
        turning_circle(x, y, psi[:-1], delta, t)
    np.testing.assert_allclose(circle_fit([1, 0, -1, 0], [0, 1, 0, -1]), [0, 0, 1], atol=1e-15)


# ---------------------------------------------------------------------------- zig-zag
def _zigzag(a1=15.0, a2=17.0, a3=16.0, check=10.0, psi0=170.0, first_side=1.0, n=3000):
    """Heading deviations that are half sines of amplitude a1, -a2, a3 (deg), the rudder
    reversed exactly when the deviation reaches ±check: overshoots a1 - check, a2 - check."""
    w = np.arcsin(check / np.array([a1, a2]))
    key = np.array([w[0], np.pi / 2, np.pi + w[1], 1.5 * np.pi, 2 * np.pi + w[0]])
    th = np.unique(np.concatenate([np.linspace(0, 2.4 * np.pi, n), key]))
    amp = np.where(th < np.pi, a1, np.where(th < 2 * np.pi, a2, a3))
    dev = amp * np.sin(th)
    # the rudder is reversed on the sample after the one where the deviation reaches ±check
    side = np.where(th <= w[0], 1.0, np.where(th <= np.pi + w[1], -1.0,
                                              np.where(th <= 2 * np.pi + np.arcsin(check / a3),
                                                       1.0, -1.0)))
    side[0] = 0.0  # amidships, then the first execute
    psi = np.radians(psi0 + first_side * dev)
    psi = (psi + np.pi) % (2 * np.pi) - np.pi  # wrapped: 170° + 15° crosses ±180°
    return psi, np.radians(-20.0) * first_side * side  # rudder of either sign convention


@pytest.mark.parametrize("first_side", [1.0, -1.0])
def test_zigzag_overshoots_exact(first_side):
    psi, delta = _zigzag(first_side=first_side)
    o1, o2 = zigzag_overshoots(psi, delta, check=np.radians(10.0))
    assert o1 == pytest.approx(5.0, abs=1e-9) and o2 == pytest.approx(7.0, abs=1e-9)
    # without the nominal check: the deviation at the execute samples, here exactly ±10°
    o1, o2 = zigzag_overshoots(psi, delta)
    assert o1 == pytest.approx(5.0, abs=1e-9) and o2 == pytest.approx(7.0, abs=1e-9)
    psi, delta = _zigzag(a1=20.0, a2=11.5, first_side=first_side)
    o1, o2 = zigzag_overshoots(psi, delta, check=np.radians(10.0))
    assert o1 == pytest.approx(10.0, abs=1e-9) and o2 == pytest.approx(1.5, abs=1e-9)


def test_zigzag_bad_input():
    psi, delta = _zigzag()
    with pytest.raises(InputError, match="reverses 1 time"):
        zigzag_overshoots(psi[:1500], delta[:1500])
    with pytest.raises(InputError, match="never deflected"):
        zigzag_overshoots(psi, np.zeros_like(psi))
    cut = int(np.argmin(np.unwrap(psi)))  # the record stops just before the second peak
    with pytest.raises(InputError, match="overshoot 2 is not complete"):
        zigzag_overshoots(psi[:cut], delta[:cut])


def test_turning_circle_pull_out_ends_the_steady_turn():
    R = 30.0
    x, y, psi, delta, t = _turn(R, R, psi0=0.0, turns=1.5)
    # pull-out: rudder back amidships, the ship leaves the circle on a straight line
    n = 400
    psi_end = np.unwrap(psi)[-1]
    s = 0.05 * np.arange(1, n + 1)
    x2 = x[-1] + np.cos(psi_end) * s
    y2 = y[-1] + np.sin(psi_end) * s
    d = turning_circle(np.r_[x, x2], np.r_[y, y2], np.r_[psi, np.full(n, psi[-1])],
                       np.r_[delta, np.zeros(n)], np.r_[t, t[-1] + s / 2.0],
                       steady_after=np.radians(270))
    assert d["steady_diameter"] == pytest.approx(2 * R, rel=1e-9)
    assert d["tactical_diameter"] == pytest.approx(2 * R, rel=1e-6)


def test_zigzag_overshoots_with_a_measured_rudder():
    """Neutral offset, a rate-limited rudder and noise: the overshoots with the nominal check
    are unchanged (the peaks lie well inside the windows between executes)."""
    psi, delta = _zigzag(psi0=40.0)
    g = np.random.default_rng(5)
    ramp = np.convolve(delta, np.ones(15) / 15, mode="full")[: delta.size]  # finite rudder rate
    measured = np.radians(-1.2) + ramp + np.radians(0.01) * g.standard_normal(delta.size)
    o1, o2 = zigzag_overshoots(psi, measured, check=np.radians(10.0))
    assert o1 == pytest.approx(5.0, abs=1e-9) and o2 == pytest.approx(7.0, abs=1e-9)
