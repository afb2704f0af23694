"""Estimators MOESP / EIVMOESP / PBSID / StateRegression and the functional ``identify``.

Reference values and provenance:
- exact recovery on the noise-free systems of ``docs/benchmarks.md`` (eigenvalues and Markov
  parameters within 1e-8);
- invariance under similarity and channel scaling (docs/benchmarks.md);
- EIV consistency Monte Carlo (docs/benchmarks.md; reference numbers in docs/theory/eiv.md: at N =
2e4 PO-MOESP's poles
  are biased by ~0.13, EIV's by ~0.03);
- closed loop (docs/benchmarks.md variant: u = r - F y, F = 0.25 I, e scaled by 0.7): PO-MOESP
biased,
  PBSID and EIV (with the reference as instrument) not;
- bad input: NaN/inf, short data, constant and single-sinusoid inputs, too high an order.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import auvsid
from auvsid._validation import InputError
from auvsid.identify import (
    EIVMOESP,
    MOESP,
    PBSID,
    ExcitationError,
    IdentificationWarning,
    StateRegression,
    identify,
)
from auvsid.model import StabilityWarning
from systems import (
    closed_loop_pbsid4,
    coloured_input,
    eig_error,
    lowpass_input,
    markov,
    pbsid3,
    pbsid4,
    simulate_lti,
)


def _data(system="pbsid3", N=1000, seed=0, offsets=True):
    rng = np.random.default_rng(seed)
    if system == "pbsid3":
        A, B, C, D, *_ = pbsid3(D_nonzero=True)
        u = coloured_input(rng, N, 2)
    else:
        A, B, C, D, _ = pbsid4()
        u = lowpass_input(rng, N, 2, cutoff=0.8)
    y = simulate_lti(A, B, C, D, u)
    if offsets:  # raw signals around a non-zero operating point (model offsets must handle it)
        u = u + np.array([2.0, -1.0])
        y = y + np.array([0.5, 3.0])
    return (A, B, C, D), u, y


ESTIMATORS = {
    "ordinary": lambda n, f: MOESP(order=n, horizon=f, variant="ordinary"),
    "pi": lambda n, f: MOESP(order=n, horizon=f, variant="pi"),
    "po": lambda n, f: MOESP(order=n, horizon=f),
    "po-nullspace": lambda n, f: MOESP(order=n, horizon=f, bd="nullspace"),
    "eiv": lambda n, f: EIVMOESP(order=n, horizon=f, bd="nullspace"),
    "eiv-oe": lambda n, f: EIVMOESP(order=n, horizon=f, bd="output_error"),
    "pbsid": lambda n, f: PBSID(order=n, horizon=f),
    "pbsid-oe": lambda n, f: PBSID(order=n, horizon=f, bd="output_error"),
}


@pytest.mark.parametrize("system, n, f", [("pbsid3", 3, 4), ("pbsid4", 4, 6)])
@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_exact_recovery_noise_free(system, n, f, name):
    (A, B, C, D), u, y = _data(system)
    est = ESTIMATORS[name](n, f).fit(u, y, dt=0.1)
    m = est.model_
    assert isinstance(m, auvsid.HammersteinModel) and m.dt == 0.1
    assert eig_error(m.eigenvalues(), np.linalg.eigvals(A)) < 1e-8
    assert np.abs(markov(m.A, m.M, m.C, m.N) - markov(A, B, C, D)).max() < 1e-8
    # EIV's own gap is ~1e-13 (docs/theory/moesp.md), checked in kernels
    if name not in ("eiv", "eiv-oe"):
        assert est.singular_values_[n] / est.singular_values_[n - 1] < 1e-10
    # raw signals in, raw signals out: the free run from the LS initial state is exact
    ys = m.simulate(u, x0=m.estimate_x0(u, y))
    assert np.abs(ys - y).max() < 1e-7


def test_state_regression_exact_on_full_state_system():
    rng = np.random.default_rng(1)
    A = np.array([[0.9, 0.1], [-0.05, 0.8]])
    B = np.array([[1.0, 0.0], [0.3, 0.5]])
    u = coloured_input(rng, 500, 2) + 1.0
    y = simulate_lti(A, B, np.eye(2), np.zeros((2, 2)), u - 1.0) + 4.0
    for kw in ({}, {"instruments": "lagged", "lags": 2}):
        m = StateRegression(**kw).fit(u, y).model_
        assert np.allclose(m.C, np.eye(2)) and np.all(m.N == 0)
        assert np.allclose(m.A, A, atol=1e-10) and np.allclose(m.M, B, atol=1e-10)
        assert np.abs(m.simulate(u, x0=m.estimate_x0(u, y)) - y).max() < 1e-8
    with pytest.raises(InputError, match="order must equal"):
        StateRegression(order=3).fit(u, y)


def test_order_selection_from_the_gap():
    (A, *_), u, y = _data("pbsid4")
    est = MOESP(horizon=6).fit(u, y)
    assert est.order_ == 4 and "gap at n=4" in est.order_reason_
    assert est.model_.provenance["order_reason"] == est.order_reason_


def test_similarity_and_channel_scaling_invariance():
    (A, B, C, D), u, y = _data("pbsid3", offsets=False)
    rng = np.random.default_rng(2)
    T = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    Ti = np.linalg.inv(T)
    y_t = simulate_lti(Ti @ A @ T, Ti @ B, C @ T, D, u)  # the similar system: same data
    assert np.allclose(y_t, y)
    ref = MOESP(order=3, horizon=4).fit(u, y).model_
    g_ref = markov(ref.A, ref.M, ref.C, ref.N)
    su, sy = np.array([10.0, 0.1]), np.array([3.0, 1e-2])
    for est in (MOESP(order=3, horizon=4), EIVMOESP(order=3, horizon=4), PBSID(order=3,
                                                                                 horizon=4)):
        m0 = est.fit(u, y_t).model_
        m1 = est.fit(u * su, y * sy).model_  # rescaled channels
        g1 = markov(m1.A, m1.M, m1.C, m1.N) / sy[None, :, None] * su[None, None, :]
        for m, g in ((m0, markov(m0.A, m0.M, m0.C, m0.N)), (m1, g1)):
            assert eig_error(m.eigenvalues(), np.linalg.eigvals(A)) < 1e-8
            assert np.abs(g - g_ref).max() < 1e-8


def test_estimator_conventions():
    est = MOESP(order=3, horizon=4)
    assert est.get_params()["order"] == 3 and est.get_params()["variant"] == "po"
    assert est.set_params(variant="pi") is est and est.variant == "pi"
    with pytest.raises(ValueError, match="no parameter"):
        est.set_params(nonsense=1)
    assert repr(est) == "MOESP(order=3, horizon=4, variant='pi')"
    with pytest.raises(InputError, match="not fitted"):
        est.predict(np.zeros((5, 2)), np.zeros((5, 2)))
    _, u, y = _data()
    assert est.fit(u, y) is est and hasattr(est, "model_")
    with pytest.raises(ValueError, match="valid methods"):
        identify(u, y, method="n4sid", order=3)
    with pytest.raises(ValueError, match="variant='xx' is not allowed; variant must be one of"):
        MOESP(order=3, variant="xx").fit(u, y)


# ------------------------------------------------------------------------- bad input


def test_nan_inf_and_shapes():
    _, u, y = _data(N=200)
    u_nan = u.copy()
    u_nan[17, 1] = np.nan
    with pytest.raises(InputError, match=r"u contains NaN \(first at index \(17, 1\)\)"):
        MOESP(order=3).fit(u_nan, y)
    y_inf = y.copy()
    y_inf[3, 0] = np.inf
    with pytest.raises(InputError, match="y contains inf"):
        PBSID(order=3).fit(u, y_inf)
    with pytest.raises(InputError, match="same number of samples"):
        EIVMOESP(order=3).fit(u, y[:-1])
    with pytest.raises(InputError, match="shape"):
        MOESP(order=3).fit(u[None], y)


def test_too_short_data_names_the_minimum_length():
    _, u, y = _data(N=40)
    with pytest.raises(InputError, match=r"need at least 40 samples, got 39"):
        MOESP(order=3, horizon=4).fit(u[:39], y[:39])  # K = 32 rows + f + p = 40
    MOESP(order=3, horizon=4).fit(u, y)  # 40 samples are accepted
    with pytest.raises(InputError, match="at least"):
        PBSID(order=3, horizon=4).fit(u[:20], y[:20])


def test_unexcited_inputs_are_refused():
    rng = np.random.default_rng(3)
    N = 400
    y = rng.standard_normal((N, 1))
    with pytest.raises(ExcitationError, match="constant"):
        MOESP(order=2).fit(np.ones((N, 1)), y)
    k = np.arange(N)
    u = np.sin(0.3 * k)[:, None]  # a single sinusoid excites 2 dimensions only
    A = np.array([[0.5, 0.3], [0.0, 0.7]])
    ys = simulate_lti(A, np.array([[1.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)), u)
    with pytest.raises(ExcitationError, match=r"numerical rank 2 < 4.*sinusoids"):
        MOESP(order=2, horizon=4).fit(u, ys)
    # two sinusoids: the future block (f = 4) has full rank 4, but [E_f; E_p] (6 rows) only 4
    u2 = (np.sin(0.3 * k) + np.sin(1.1 * k))[:, None]
    A3 = np.diag([0.5, 0.7, -0.4])
    y2 = simulate_lti(A3, np.ones((3, 1)), np.ones((1, 3)), np.zeros((1, 1)), u2)
    with pytest.raises(ExcitationError, match=r"rank 4 < 6.*too few frequencies"):
        MOESP(order=3, horizon=4, past=2).fit(u2, y2)


def test_order_above_what_horizon_or_data_allow():
    _, u, y = _data(N=600)
    with pytest.raises(InputError, match=r"order 7 is above what horizon 4 allows.*at most 6"):
        MOESP(order=7, horizon=4).fit(u, y)
    with pytest.raises(InputError, match="above what the data support.*use order <= 3"):
        MOESP(order=5, horizon=4).fit(u, y)  # noise-free 3rd-order data


def test_unstable_model_warns_and_stable_option_fixes_it():
    rng = np.random.default_rng(4)
    A = np.array([[1.01, 0.2], [0.0, 0.6]])  # an unstable true system
    B = np.array([[0.5], [1.0]])
    C = np.array([[1.0, 0.5]])
    u = rng.standard_normal((300, 1))
    y = simulate_lti(A, B, C, np.zeros((1, 1)), u)
    with pytest.warns(StabilityWarning, match="unstable.*stable=True"):
        m = MOESP(order=2, horizon=5, center=False).fit(u, y).model_
    assert not m.is_stable
    for est in (MOESP(order=2, horizon=5, stable=True), PBSID(order=2, horizon=5, stable=True)):
        with warnings.catch_warnings():
            warnings.simplefilter("error", StabilityWarning)
            ms = est.fit(u, y).model_
        assert ms.is_stable


def test_eiv_warns_on_white_input():
    (A, B, C, D), _, _ = _data()
    rng = np.random.default_rng(5)
    u = rng.standard_normal((3000, 2))
    y = simulate_lti(A, B, C, D, u)
    with pytest.warns(IdentificationWarning, match="looks white"):
        EIVMOESP(order=3, horizon=4).fit(u, y)


# ------------------------------------------------------------------------- noisy data


def _eiv_data(rng, N, sigma_v=0.5):
    """docs/benchmarks.md: docs/benchmarks.md system, u0 = (1 - 0.7 q^-1)^-1 white, process 0.05,
    input sigma_v, output 0.2."""
    A, B, C, D, *_ = pbsid3()
    u0 = coloured_input(rng, N, 2)
    y0 = simulate_lti(A, B, C, D, u0, w=0.05 * rng.standard_normal((N, 3)))
    return u0 + sigma_v * rng.standard_normal((N, 2)), y0 + 0.2 * rng.standard_normal((N, 2))


def _charpoly_stats(est, N, runs, seed):
    """(bias, rmse) of the characteristic-polynomial coefficients of A over Monte Carlo runs.

    bias = max_i |mean over runs - truth|, rmse = max_i sqrt(mean (coef - truth)^2).  The
    polynomial coefficients are smooth in A, whereas sorted eigenvalues of the nearly
    colliding pair (0.3, 0.5) are heavy-tailed under noise and make a poor Monte Carlo mean.
    """
    A = pbsid3()[0]
    coefs = []
    for run in range(runs):
        u, y = _eiv_data(np.random.default_rng(seed + run), N)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            coefs.append(np.poly(est.fit(u, y).model_.A)[1:])
    err = np.array(coefs) - np.poly(A)[1:]
    return float(np.abs(err.mean(axis=0)).max()), float(np.sqrt((err**2).mean(axis=0)).max())


def test_eiv_consistency_small_monte_carlo():
    # docs/benchmarks.md / docs/benchmarks.md at CI size.  Measured (3 seed sets): PO bias at 2e4
    # 0.19-0.20; EIV
    # bias at 2e4 0.008-0.015; EIV at 2e3 0.013-0.12 (heavy-tailed: weak instruments,
    # docs/theory/eiv.md),
    # so with a few runs the 2e3 bias is below Monte Carlo resolution and the CI test checks
    # that the EIV error (rmse, which bounds the bias) shrinks; the slow test checks the bias.
    po_bias, po_rmse = _charpoly_stats(MOESP(order=3, horizon=4), 20_000, 4, 100)
    eiv_bias, eiv_rmse = _charpoly_stats(EIVMOESP(order=3, horizon=4), 20_000, 6, 100)
    _, eiv_rmse_2e3 = _charpoly_stats(EIVMOESP(order=3, horizon=4), 2_000, 8, 100)
    assert po_bias > 0.15  # PO's bias plateaus (docs/theory/eiv.md)
    assert eiv_bias < 0.25 * po_bias
    assert eiv_rmse < 0.75 * eiv_rmse_2e3  # measured 0.073 vs 0.126
    assert eiv_rmse < po_rmse


@pytest.mark.slow
def test_eiv_consistency_monte_carlo_large():
    # docs/benchmarks.md with M = 50 runs: EIV bias shrinks from N = 2e3 to 2e4 and stays below PO's
    bias_2e3, _ = _charpoly_stats(EIVMOESP(order=3, horizon=4), 2_000, 50, 3000)
    bias_2e4, _ = _charpoly_stats(EIVMOESP(order=3, horizon=4), 20_000, 50, 3000)
    po_2e4, _ = _charpoly_stats(MOESP(order=3, horizon=4), 20_000, 20, 3000)
    assert bias_2e4 < bias_2e3
    assert bias_2e4 < 0.25 * po_2e4


def test_closed_loop_pbsid_and_eiv_unbiased_where_moesp_is_not():
    # docs/benchmarks.md closed loop; D = 0 is known (feedthrough=False): with a free D the current
    # input,
    # which reacts to the current innovation through the feedback, would bias every method
    A = pbsid4()[0]
    true = np.linalg.eigvals(A)
    err = {"po": [], "pbsid": [], "eiv": []}
    for run in range(3):
        u, y, r = closed_loop_pbsid4(np.random.default_rng(run), 4000)
        err["po"].append(eig_error(MOESP(order=4, horizon=10, feedthrough=False)
                                   .fit(u, y).model_.eigenvalues(), true))
        err["pbsid"].append(eig_error(PBSID(order=4, horizon=10, feedthrough=False)
                                      .fit(u, y).model_.eigenvalues(), true))
        err["eiv"].append(eig_error(EIVMOESP(order=4, horizon=10, feedthrough=False)
                                    .fit(u, y, reference=r).model_.eigenvalues(), true))
    mean = {k: float(np.mean(v)) for k, v in err.items()}
    assert mean["po"] > 0.03  # measured 0.042 (and 0.045 at N = 16000: a bias)
    assert mean["pbsid"] < 0.25 * mean["po"]  # measured 0.0024
    assert mean["eiv"] < 0.25 * mean["po"]  # measured 0.0058
    with pytest.raises(InputError, match="EIVMOESP takes reference"):
        MOESP(order=4).fit(u, y, reference=r)


# ------------------------------------------------------------------------- identify()


def test_identify_fully_specified_and_methods():
    (A, *_), u, y = _data("pbsid4", N=800)
    for method in ("moesp", "pi-moesp", "po-moesp", "eiv", "pbsid"):
        m = identify(u, y, method=method, order=4, horizon=6, dt=0.5)
        assert eig_error(m.eigenvalues(), np.linalg.eigvals(A)) < 1e-8
        assert m.provenance["selection"]["searched"] is False
        assert m.dt == 0.5
    # ``auvsid.identify`` is both the sub-package and the function (a callable module)
    m = auvsid.identify(u, y, method="po-moesp", order=4, horizon=6)
    assert eig_error(m.eigenvalues(), np.linalg.eigvals(A)) < 1e-8


def test_identify_automatic_records_choice_and_reason():
    A, B, C, D, *_ = pbsid3()
    rng = np.random.default_rng(6)
    u = coloured_input(rng, 3000, 2)
    y = simulate_lti(A, B, C, D, u) + 0.05 * rng.standard_normal((3000, 2))
    m = identify(u, y, dt=1.0, harmonics=None, feedback_harmonics=None)
    sel = m.provenance["selection"]
    assert sel["searched"] and sel["method"] in ("po-moesp", "eiv", "pbsid", "regression")
    assert "stage 1" in sel["reason"] and len(sel["candidates"]) >= 4
    assert sel["validation_score"] > 90.0
    assert m.is_stable
    if sel["method"] != "regression":
        assert sel["order"] == 3
