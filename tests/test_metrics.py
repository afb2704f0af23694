"""Tests of auvsid.metrics (definitions of docs/benchmarks.md)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import signal

from auvsid._validation import InputError
from auvsid.metrics import (
    cross_correlation_test,
    curve_error,
    eigenvalue_error,
    fit_percent,
    markov_error,
    markov_parameters,
    scale_align,
    vaf,
    whiteness_test,
)


def test_fit_percent_and_vaf_hand_values():
    y = np.array([[1.0, 0.0], [2.0, 1.0], [3.0, 0.0], [4.0, 1.0]])
    yh = y + np.array([[0.1, 0.0], [-0.1, 0.5], [0.1, 0.0], [-0.1, 0.5]])
    # fit = 100 (1 - ‖e‖/‖y - ȳ‖): ch0 ‖e‖ = 0.2, ‖y - ȳ‖ = √5; ch1 ‖e‖ = √0.5, ‖y - ȳ‖ = 1
    np.testing.assert_allclose(fit_percent(y, yh), [100 * (1 - 0.2 / np.sqrt(5)),
                                                    100 * (1 - np.sqrt(0.5))])
    # VAF = 100 max(0, 1 - var(e)/var(y)): ch0 var(e) = 0.01, var(y) = 1.25; ch1 0.0625/0.25
    np.testing.assert_allclose(vaf(y, yh), [100 * (1 - 0.01 / 1.25), 75.0])
    assert vaf(y, -10 * y).tolist() == [0.0, 0.0]  # clipped at 0
    assert np.isnan(fit_percent(y, np.full_like(y, np.nan))).all()  # diverged run
    yh2 = yh.copy()
    yh2[0] = np.nan  # a leading row predict() cannot fill
    np.testing.assert_allclose(fit_percent(y, yh2, nan_policy="omit"), fit_percent(y[1:], yh[1:]))
    np.testing.assert_allclose(vaf(y, yh2, nan_policy="omit"), vaf(y[1:], yh[1:]))
    with pytest.raises(InputError, match="nan_policy"):
        fit_percent(y, yh, nan_policy="drop")


def test_eigenvalue_error_hungarian_equals_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(20):
        true = rng.normal(size=5) + 1j * rng.normal(size=5)
        est = true[rng.permutation(5)] + 0.1 * (rng.normal(size=5) + 1j * rng.normal(size=5))
        brute_max = min(np.abs(est[list(p)] - true).max()
                        for p in itertools.permutations(range(5)))
        # the Hungarian matching minimises the sum; its max is ≥ the min-max matching
        r = eigenvalue_error(est, true)
        assert r >= brute_max - 1e-15
        brute_sum = min(np.abs(est[list(p)] - true).sum()
                        for p in itertools.permutations(range(5)))
        assert eigenvalue_error(est, true, reduce="mean") == pytest.approx(brute_sum / 5)
    assert eigenvalue_error([0.5 + 0.5j, 0.5 - 0.5j], [0.5 - 0.5j, 0.5 + 0.5j]) == 0.0


def test_markov_parameters_explicit():
    rng = np.random.default_rng(1)
    A, B = 0.5 * rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    C, D = rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
    h = markov_parameters(A, B, C, D, 6)
    assert h.shape == (6, 2, 2)
    np.testing.assert_array_equal(h[0], D)
    for i in range(1, 6):
        np.testing.assert_allclose(h[i], C @ np.linalg.matrix_power(A, i - 1) @ B, atol=1e-14)
    # impulse response of dlsim equals the Markov parameters (independent route)
    _, y, _ = signal.dlsim((A, B[:, :1], C, D[:, :1], 1.0), np.r_[1.0, np.zeros(5)][:, None])
    np.testing.assert_allclose(y, h[:, :, 0], atol=1e-14)


def test_markov_error_invariant_under_similarity():
    rng = np.random.default_rng(2)
    A, B = np.diag([0.9, 0.5, -0.3]), rng.normal(size=(3, 2))
    C, D = rng.normal(size=(2, 3)), np.zeros((2, 2))
    S = rng.normal(size=(3, 3)) + 2 * np.eye(3)
    Si = np.linalg.inv(S)
    assert markov_error((A, B, C, D), (Si @ A @ S, Si @ B, C @ S, D)) < 1e-13
    assert markov_error((A, B, C, D), (A, B, C, D + 0.25 * np.eye(2))) == pytest.approx(0.25)
    ss = signal.StateSpace(A, B, C, D, dt=1.0)
    assert markov_error(ss, (A, B, C, D)) == 0.0


def test_curve_error_and_scale_align():
    x = np.linspace(-1, 1, 101)
    s = np.tanh(1.5 * x)
    assert scale_align(2 * s, s) == pytest.approx(0.5)
    assert curve_error(-4 * s, s) < 1e-15
    assert curve_error(s + 0.1 * x**2, s) > 1e-3


def test_whiteness_detects_coloured_residuals():
    rng = np.random.default_rng(3)
    w = rng.normal(size=(4000, 2))
    ar = signal.lfilter([1.0], [1.0, -0.5], w[:, :1], axis=0)
    res = whiteness_test(np.hstack([w[:, :1], ar]), max_lag=20)
    assert res["white"].tolist() == [True, False]
    assert res["acf"][1, 1] == pytest.approx(0.5, abs=0.05)  # AR(1): r(1) = 0.5
    assert res["bound"] == pytest.approx(1.959964 / np.sqrt(4000), rel=1e-6)
    # Ljung-Box written out for channel 0
    e = w[:, 0] - w[:, 0].mean()
    r = np.array([e[t:] @ e[:-t] for t in range(1, 21)]) / (e @ e)
    q = 4000 * 4002 * np.sum(r**2 / (4000 - np.arange(1, 21)))
    assert res["q"][0] == pytest.approx(q, rel=1e-12)


def test_cross_correlation_detects_input_leak():
    rng = np.random.default_rng(4)
    u = rng.normal(size=(3000, 1))
    clean = rng.normal(size=(3000, 1))
    leak = clean + 0.3 * np.r_[np.zeros((2, 1)), u[:-2]]  # residual depends on u(t-2)
    res = cross_correlation_test(u, np.hstack([clean, leak]), max_lag=10)
    assert res["independent"][:, 0].tolist() == [True, False]
    assert np.argmax(np.abs(res["ccf"][1, 0])) == 2


def test_bad_inputs():
    with pytest.raises(InputError, match="same shape"):
        fit_percent(np.zeros((5, 2)), np.zeros((5, 1)))
    with pytest.raises(InputError, match="constant"):
        fit_percent(np.ones((5, 1)), np.zeros((5, 1)))
    with pytest.raises(InputError, match="NaN"):
        vaf(np.array([[np.nan], [1.0]]), np.zeros((2, 1)))
    with pytest.raises(InputError, match="same length"):
        eigenvalue_error([1, 2], [1])
    with pytest.raises(InputError, match="reduce"):
        eigenvalue_error([1], [1], reduce="median")
    with pytest.raises(InputError, match="k must"):
        markov_parameters([[1.0]], [[1.0]], [[1.0]], [[0.0]], 0)
    with pytest.raises(InputError, match="shapes"):
        markov_parameters([[1.0]], [[1.0]], [[1.0, 2.0]], [[0.0]], 3)
    with pytest.raises(InputError, match="too large"):
        whiteness_test(np.zeros((10, 1)), max_lag=5)
    with pytest.raises(InputError, match="tuple"):
        markov_error(3, 4)


@pytest.mark.parametrize("module", ["auvsid.basis", "auvsid.model.hammerstein",
                                    "auvsid.model.simulation", "auvsid.metrics"])
def test_docstring_examples_run(module):
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert res.attempted > 5 and res.failed == 0
