"""Tests of auvsid.basis: trigonometric bases, clipping, attenuation, deflation
(docs/theory/hammerstein.md)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.basis import (
    ConditioningWarning,
    ExcitationWarning,
    FeedbackBasis,
    FourierBasis,
    RangeWarning,
    attenuation_factors,
    basis_from_dict,
    deattenuate,
    fourier_derivative,
    fourier_features,
    lift,
)


def test_fourier_features_closed_form():
    # docs/theory/hammerstein.md: θ_k = kπ(x - x_m)/x_d; at x_m cos = 1, sin = 0; at lo cos = (-1)^k
    lo, hi = np.array([-1.0, 0.0]), np.array([3.0, 2.0])
    x = np.array([[1.0, 1.0], [-1.0, 0.0], [2.0, 1.5]])
    z = fourier_features(x, lo, hi, 3)
    assert z.shape == (3, 12)
    np.testing.assert_allclose(z[0], [1, 0, 1, 0, 1, 0] * 2, atol=1e-15)
    np.testing.assert_allclose(z[1, 0:6:2], [-1, 1, -1], atol=1e-15)
    np.testing.assert_allclose(z[1, 1:6:2], 0, atol=1e-15)
    th = np.pi * (2.0 - 1.0) / 2.0  # channel 0, x = 2
    np.testing.assert_allclose(z[2, :6], [np.cos(th), np.sin(th), np.cos(2 * th),
                                          np.sin(2 * th), np.cos(3 * th), np.sin(3 * th)])
    zc = fourier_features(x, lo, hi, 3, constant=True)
    assert zc.shape == (3, 14)
    np.testing.assert_array_equal(zc[:, [0, 7]], 1.0)
    np.testing.assert_array_equal(zc[:, 1:7], z[:, :6])


def test_halfcos_closed_form():
    # docs/theory/hammerstein.md: cos(kπ(x - lo)/(hi - lo)), k = 1..2N_h
    lo, hi = np.array([-2.0]), np.array([2.0])
    x = np.array([[-2.0], [2.0], [1.0]])
    z = fourier_features(x, lo, hi, 2, kind="halfcos")
    np.testing.assert_allclose(z[0], 1.0)
    np.testing.assert_allclose(z[1], [(-1) ** k for k in range(1, 5)], atol=1e-15)
    np.testing.assert_allclose(z[2], np.cos(np.arange(1, 5) * np.pi * 0.75))


@pytest.mark.parametrize("kind", ["fourier", "halfcos"])
def test_derivative_matches_finite_difference(kind):
    lo, hi = np.array([-1.3]), np.array([1.3])
    x = np.linspace(-1.2, 1.2, 7)[:, None]
    h = 1e-6
    fd = (fourier_features(x + h, lo, hi, 3, kind) - fourier_features(x - h, lo, hi, 3, kind))
    np.testing.assert_allclose(fourier_derivative(x, lo, hi, 3, kind), fd / (2 * h), atol=1e-7)


def test_centred_and_constant_free():
    # docs/theory/hammerstein.md: k = 0 dropped, columns centred over the fitting data, means stored
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, (1000, 3))
    b = FourierBasis.from_data(u, harmonics=4, margin=0.2)
    xi = b.transform(u)
    assert xi.shape == (1000, 24) and b.n_features == 24 and b.n_inputs == 3
    np.testing.assert_allclose(xi.mean(axis=0), 0, atol=1e-13)
    np.testing.assert_allclose(b.means_, fourier_features(u, b.lo, b.hi, 4).mean(axis=0))
    span = u.max(0) - u.min(0)
    np.testing.assert_allclose(b.lo, u.min(0) - 0.2 * span)
    np.testing.assert_allclose(b.hi, u.max(0) + 0.2 * span)
    assert b.feature_names[:4] == ["u0_cos1", "u0_sin1", "u0_cos2", "u0_sin2"]
    np.testing.assert_array_equal(b.data_lo_, u.min(0))
    np.testing.assert_array_equal(b.data_hi_, u.max(0))
    assert np.isfinite(b.gram_condition_) and b.gram_condition_ > 1


def test_seed_literal_keeps_constants_and_raw_values():
    u = np.random.default_rng(1).uniform(-1, 1, (200, 2))
    b = FourierBasis.from_limits([-1.5, -1.5], [1.5, 1.5], 2, seed_literal=True)
    xi = b.transform(u)  # literal Φ needs no fit
    assert xi.shape == (200, 10)
    np.testing.assert_array_equal(xi, fourier_features(u, b.lo, b.hi, 2, constant=True))
    # the literal lifted regressor has identical constant columns: rank deficient
    # (docs/theory/hammerstein.md)
    assert np.linalg.matrix_rank(xi) == 9
    assert b.feature_names[0] == "u0_1"


def test_clipping_warns_and_never_wraps():
    b = FourierBasis.from_limits([-1.0], [1.0], 3).fit(np.linspace(-1, 1, 50)[:, None])
    with pytest.warns(RangeWarning, match="clipped"):
        z_out = b.transform(np.array([[1.5], [-3.0]]))
    np.testing.assert_array_equal(z_out, b.transform(np.array([[1.0], [-1.0]])))
    # wrap-around would map 1.5 to -0.5 (period 2): clipping must differ from that
    assert np.abs(z_out[0] - b.transform(np.array([[-0.5]]))[0]).max() > 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b.transform(np.array([[0.99]]))  # inside: no warning


def test_attenuation_formula_and_monte_carlo():
    # docs/theory/hammerstein.md: ρ_k = exp(-k²π²σ²/(2 x_d²)); the note's own check uses σ = 0.3,
    # x_d = 2
    lo, hi, sig = np.array([-2.0]), np.array([2.0]), 0.3
    rho = attenuation_factors(6, lo, hi, sig)
    k = np.repeat(np.arange(1, 7), 2)
    np.testing.assert_allclose(rho, np.exp(-(k**2) * np.pi**2 * sig**2 / (2 * 4.0)))
    # Monte Carlo (seeded): E[φ(x + v) φ(x)] / E[φ(x)²] = ρ. With 4e5 samples the standard
    # error of each ratio is below 2e-3, so 1e-2 is a > 5-sigma tolerance.
    rng = np.random.default_rng(42)
    x = rng.uniform(-2, 2, (400_000, 1))
    xn = x + sig * rng.standard_normal(x.shape)
    for kind, hk in (("fourier", 6), ("halfcos", 3)):
        z = fourier_features(x, lo, hi, hk, kind)
        zn = fourier_features(xn, lo, hi, hk, kind)  # no clipping: the identity is periodic
        mc = (zn * z).mean(axis=0) / (z * z).mean(axis=0)
        np.testing.assert_allclose(mc, attenuation_factors(hk, lo, hi, sig, kind), atol=1e-2)
    b = FourierBasis.from_limits(lo, hi, 6)
    np.testing.assert_array_equal(b.attenuation(sig), rho)
    assert b.attenuation([0.0]).tolist() == [1.0] * 12


def test_deattenuation_recovers_coefficients_under_iv():
    # docs/theory/hammerstein.md: a consistent IV estimate converges to M1 diag(ρ)^-1; deattenuate
    # gives M1 back
    rng = np.random.default_rng(3)
    n = 300_000
    lo, hi, sig = np.array([-2.0]), np.array([2.0]), 0.25
    u = rng.uniform(-1.6, 1.6, (n, 1))
    un = u + sig * rng.standard_normal(u.shape)
    w = np.array([[0.8, -0.5, 0.3, 0.2]])  # true M1 (1 x 4), 2 harmonics
    z_clean = fourier_features(u, lo, hi, 2)
    target = z_clean @ w.T
    inst = fourier_features(u + sig * rng.standard_normal(u.shape), lo, hi, 2)  # independent
    reg = fourier_features(un, lo, hi, 2)
    w_iv = np.linalg.solve(inst.T @ reg, inst.T @ target).T
    rho = attenuation_factors(2, lo, hi, sig)
    assert np.abs(w_iv - w).max() > 0.05  # attenuation is real
    np.testing.assert_allclose(deattenuate(w_iv, rho), w, atol=0.02)  # MC error ~ 5e-3


def test_feedback_deflation_orthogonal_to_affine_y():
    # docs/theory/hammerstein.md: ζ⊥ = ζ - T[1; y] is orthogonal to [1, y] on the fitting data
    rng = np.random.default_rng(5)
    y = np.cumsum(rng.normal(size=(3000, 2)), axis=0) * 0.05 + rng.normal(size=(3000, 2))
    fb = FeedbackBasis.from_data(y, harmonics=3, margin=0.1)
    z = fb.transform(y)
    reg = np.column_stack([np.ones(len(y)), y])
    assert np.abs(reg.T @ z / len(y)).max() < 1e-10
    assert fb.T_.shape == (3, 12)
    # raw ζ is far from orthogonal to y (sin θ_1 ≈ θ_1, docs/theory/hammerstein.md)
    zr = fourier_features(y, fb.lo, fb.hi, 3)
    assert np.abs(reg.T @ (zr - zr.mean(0)) / len(y)).max() > 0.1
    # seed-literal feedback basis: raw ζ with constants, no deflation
    fl = FeedbackBasis.from_data(y, harmonics=3, margin=0.1, seed_literal=True)
    np.testing.assert_array_equal(fl.transform(y), fourier_features(y, fl.lo, fl.hi, 3, "fourier",
                                                                    True))


def test_feedback_deflation_uses_clipped_outputs():
    # docs/theory/auv-model.md: deflate trig(clip y) - T[1; clip y], so the feedback stays bounded
    fb = FeedbackBasis.from_limits([-1.0], [1.0], 2).fit(np.linspace(-1, 1, 101)[:, None])
    with pytest.warns(RangeWarning):
        z = fb.transform(np.array([[50.0]]))
    np.testing.assert_array_equal(z, fb.transform(np.array([[1.0]])))


def test_excitation_warning_binary_input():
    # docs/theory/hammerstein.md: binary/PRBS input excites 2 points of f only; rank ξ(u) < width
    u = np.where(np.random.default_rng(0).random((500, 1)) > 0.5, 1.0, -1.0)
    with pytest.warns(ExcitationWarning, match="2 distinct values"), \
            pytest.warns(ExcitationWarning, match="rank 1 < its width 6"):
        b = FourierBasis.from_limits([-1.5], [1.5], 3).fit(u)
    assert np.linalg.matrix_rank(b.transform(u)) == 1
    u3 = np.random.default_rng(0).integers(-3, 4, (500, 1)).astype(float)  # 7 levels
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExcitationWarning)
        FourierBasis.from_limits([-4.0], [4.0], 3).fit(u3)  # 7 = 2·3 + 1 levels suffice


def test_conditioning_warning_when_outputs_fill_small_part_of_range():
    # docs/theory/hammerstein.md: data in a small central part of the range -> ill-conditioned
    # centred Gram
    y = np.random.default_rng(2).uniform(-2.0, 2.0, (2000, 1))  # 20 % of the range
    with pytest.warns(ConditioningWarning):
        fb = FeedbackBasis.from_limits([-10.0], [10.0], 3).fit(y)
    assert fb.gram_condition_ > 1e10
    # in a tiny part the basis is numerically rank deficient: an excitation warning
    y = np.random.default_rng(2).uniform(-1e-3, 1e-3, (2000, 1))
    with pytest.warns(ExcitationWarning, match="rank"):
        FeedbackBasis.from_limits([-10.0], [10.0], 3).fit(y)
    # covering ~80 % of the range (the note's 60-90 %): well conditioned, no warning
    y = np.random.default_rng(2).uniform(-8, 8, (2000, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fb = FeedbackBasis.from_limits([-10.0], [10.0], 3).fit(y)
    assert fb.gram_condition_ < 1e3


@pytest.mark.parametrize("cls", [FourierBasis, FeedbackBasis])
@pytest.mark.parametrize("kind", ["fourier", "halfcos"])
@pytest.mark.parametrize("literal", [False, True])
def test_round_trip_exact(cls, kind, literal):
    x = np.random.default_rng(7).normal(size=(300, 2))
    b = cls.from_data(x, harmonics=2, margin=0.3, kind=kind, seed_literal=literal,
                      names=["a", "b"])
    d = json.loads(json.dumps(b.to_dict(), allow_nan=False))
    b2 = basis_from_dict(d)
    assert b2.gram_condition_ == b.gram_condition_
    assert type(b2) is cls and b2.feature_names == b.feature_names
    np.testing.assert_array_equal(b2.transform(x), b.transform(x))


def test_lift():
    rng = np.random.default_rng(8)
    u, y = rng.uniform(-1, 1, (100, 2)), rng.uniform(-1, 1, (100, 3))
    ib = FourierBasis.from_data(u, 2)
    fb = FeedbackBasis.from_data(y, 1)
    e = lift(u, y, ib, fb)
    assert e.shape == (100, 8 + 6)
    np.testing.assert_array_equal(e, np.hstack([ib.transform(u), fb.transform(y)]))
    np.testing.assert_array_equal(lift(u), u)
    with pytest.raises(InputError, match="y is required"):
        lift(u, None, ib, fb)


def test_bad_inputs():
    with pytest.raises(InputError, match="empty"):
        FourierBasis([1.0], [1.0], 2)
    with pytest.raises(InputError, match="harmonics"):
        FourierBasis([0.0], [1.0], 0)
    with pytest.raises(InputError, match="harmonics"):
        FourierBasis([0.0], [1.0], 2.5)
    with pytest.raises(InputError, match="kind"):
        FourierBasis([0.0], [1.0], 2, kind="chebyshev")
    with pytest.raises(InputError, match="constant"):
        FourierBasis.from_data(np.ones((10, 1)), 2)
    b = FourierBasis([0.0, 0.0], [1.0, 1.0], 2)
    with pytest.raises(InputError, match="not fitted"):
        b.transform(np.zeros((3, 2)))
    with pytest.raises(InputError, match="2 columns"):
        b.fit(np.zeros((3, 3)))
    with pytest.raises(InputError, match="NaN"):
        b.fit(np.array([[0.1, np.nan]]))
    with pytest.raises(InputError, match="shape"):
        b.fit(np.zeros(5))  # 1-D is not guessed for a 2-channel basis
    with pytest.raises(InputError, match="noise_std"):
        b.attenuation(-1.0)
    with pytest.raises(InputError, match="unknown basis type"):
        basis_from_dict({"type": "Spline"})
