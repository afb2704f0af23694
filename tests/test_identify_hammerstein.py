"""Hammerstein end-to-end (``docs/benchmarks.md``, ``docs/theory/hammerstein.md``).

- Noise-free: the static curves are recovered to 1e-6 (scale-aligned relative L2 error,
  ``metrics.curve_error``) when the true curves lie in the span of the basis (docs/benchmarks.md
  variant, ``systems.span_f``/``span_g``, every coefficient written there); feedback curves
  are compared with their affine part removed (the linear part of g is absorbed into A,
  docs/theory/hammerstein.md).
- Nonlinear feedback and 30 dB errors-in-variables noise on docs/benchmarks.md system (tanh
actuators,
  quadratic damping): free-run fit >= 90 % on fresh noise-free validation data, and the
  seed-literal construction (raw zeta(y) with constants) doing worse on the same data
  (docs/theory/hammerstein.md):
  it loses the singular-value gap at the true order.
- The structural constraints N = 0 (AUV default) and N2 = 0 hold exactly.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from auvsid.identify import EIVMOESP, MOESP, PBSID, StateRegression
from auvsid.metrics import curve_error, fit_percent
from systems import (
    SPAN_U,
    SPAN_Y,
    hammerstein65,
    hammerstein_span,
    multilevel_input,
    span_f,
    span_g,
)

LIM_U = ([SPAN_U[0]] * 2, [SPAN_U[1]] * 2)
LIM_Y = ([SPAN_Y[0]] * 2, [SPAN_Y[1]] * 2)


def _curve_errors(model):
    nl = model.nonlinearities(200)
    errs = []
    for j, c in enumerate(nl["inputs"]):
        x = c["x"]
        s = span_f(np.column_stack([x, x]))[:, j]
        errs.append(curve_error(c["curve"] - c["curve"].mean(), s - s.mean()))
    for j, c in enumerate(nl["feedback"]):
        x = c["x"]
        X = np.column_stack([np.ones_like(x), x])  # remove the affine part on the grid
        s = span_g(np.column_stack([x, x]))[:, j]
        s = s - X @ np.linalg.lstsq(X, s, rcond=None)[0]
        sh = c["curve"] - X @ np.linalg.lstsq(X, c["curve"], rcond=None)[0]
        errs.append(curve_error(sh, s))
    return np.array(errs)


@pytest.mark.parametrize("feedback", [False, True])
@pytest.mark.parametrize("cls", [MOESP, EIVMOESP, PBSID, StateRegression])
def test_curves_recovered_noise_free(cls, feedback):
    u = multilevel_input(np.random.default_rng(0), 3000, 2)
    y = hammerstein_span(u, feedback=feedback)
    kw = {"harmonics": 4, "input_limits": LIM_U}
    if feedback:
        kw.update(feedback_harmonics=2, output_limits=LIM_Y)
    if cls is not StateRegression:
        kw["order"] = 2
    m = cls(**kw).fit(u, y).model_
    errs = _curve_errors(m)
    assert errs.shape == ((4,) if feedback else (2,))
    assert errs.max() < 1e-6  # measured 1e-15 .. 4e-11
    assert np.all(m.N == 0)  # N = 0 (AUV default with a basis) and N2 = 0
    # eig(A) = eig(diag(0.95, 0.9)) without feedback; with it, A absorbs B2 * (linear part
    # of g) (docs/theory/hammerstein.md), so compare with the free run instead
    if not feedback:
        assert np.allclose(np.sort(m.eigenvalues().real), [0.9, 0.95], atol=1e-9)
    uv = multilevel_input(np.random.default_rng(1), 1000, 2)
    yv = hammerstein_span(uv, feedback=feedback)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # clipping warnings at the range ends
        ys = m.simulate(uv, x0=m.estimate_x0(uv, yv))
    assert fit_percent(yv, ys).min() > 99.9


def _eiv_feedback_data(N=10_000, snr_db=30.0, seed=0):
    rng = np.random.default_rng(seed)
    u = multilevel_input(rng, N, 2)
    y = hammerstein65(u)  # docs/benchmarks.md: f = tanh(1.5 u), g = -0.3 y|y|, A = diag(0.95, 0.9)
    k = 10 ** (-snr_db / 20)
    um = u + k * u.std(axis=0) * rng.standard_normal(u.shape)  # EIV: noisy input ...
    ym = y + k * y.std(axis=0) * rng.standard_normal(y.shape)  # ... and output, 30 dB each
    uv = multilevel_input(np.random.default_rng(seed + 100), 3000, 2)
    return um, ym, uv, hammerstein65(uv)


def _free_run_fit(model, uv, yv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ys = model.simulate(uv, x0=model.estimate_x0(uv, yv))
    return fit_percent(yv, ys)


def test_feedback_with_eiv_noise_fits_fresh_data():
    um, ym, uv, yv = _eiv_feedback_data()
    kw = {"order": 2, "harmonics": 4, "feedback_harmonics": 4}
    for est in (EIVMOESP(**kw), MOESP(**kw), PBSID(**kw),
                StateRegression(harmonics=4, feedback_harmonics=4, instruments="lagged")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = est.fit(um, ym).model_
        assert _free_run_fit(m, uv, yv).min() >= 90.0  # measured 98.3-99.6 %
        assert np.all(m.N == 0)


def test_seed_literal_construction_loses_the_order_gap():
    # docs/theory/hammerstein.md: with the raw zeta(y) in the future "inputs", the projection
    # removes state
    # information, so the singular values no longer show the order.  Measured on this data
    # (3 seeds): sigma_3/sigma_2 = 0.005-0.01 deflated vs 0.15-0.33 literal (MOESP, EIV).
    # The free-run fit at the *given* true order is not worse here (98-99.6 % both): the
    # docs/theory/hammerstein.md measurement of 2-35 % for the literal construction was on another
    # system.
    um, ym, _, _ = _eiv_feedback_data()
    kw = {"order": 2, "harmonics": 4, "feedback_harmonics": 4}
    for cls in (MOESP, EIVMOESP):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sv_d = cls(**kw).fit(um, ym).singular_values_
            sv_l = cls(**kw, seed_literal=True).fit(um, ym).singular_values_
        assert sv_d[2] / sv_d[1] < 0.02
        assert sv_l[2] / sv_l[1] > 10 * sv_d[2] / sv_d[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = MOESP(harmonics=4, feedback_harmonics=4, max_order=6).fit(um, ym)
    assert est.order_ == 2  # the deflated construction finds the order by itself


def test_deattenuation_moves_curves_towards_the_truth():
    # docs/theory/hammerstein.md: ξ(ũ) = diag(rho) ξ(u) + η, so an IV estimate converges to M1
    # diag(rho)^-1;
    # with the noise std given, EIVMOESP multiplies M1 by rho (the curve *shape* changes,
    # since high harmonics are attenuated more)
    rng = np.random.default_rng(3)
    N = 20_000
    u = multilevel_input(rng, N, 2)
    y = hammerstein_span(u, feedback=False)
    sigma = 0.15
    um = u + sigma * rng.standard_normal(u.shape)
    ym = y + 0.01 * rng.standard_normal(y.shape)
    kw = {"order": 2, "harmonics": 4, "input_limits": LIM_U, "bd": "nullspace", "horizon": 4}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw = EIVMOESP(**kw).fit(um, ym).model_
        fixed = EIVMOESP(**kw, input_noise_std=sigma).fit(um, ym).model_
    assert fixed.provenance["deattenuated"] is True
    assert _curve_errors(fixed).max() < _curve_errors(raw).max()


def test_channel_rescaling_leaves_curves_unchanged():
    # docs/benchmarks.md: u -> a u, y -> b y (with the ranges scaled alike) gives the same curves on
    # the scaled grid, up to the scale ambiguity of docs/theory/hammerstein.md (removed by
    # curve_error's alignment)
    u = multilevel_input(np.random.default_rng(4), 2000, 2)
    y = hammerstein_span(u, feedback=True)
    a, b = np.array([3.0, 0.2]), np.array([10.0, 0.5])
    kw = {"order": 2, "harmonics": 4, "feedback_harmonics": 2}
    m0 = MOESP(**kw, input_limits=LIM_U, output_limits=LIM_Y).fit(u, y).model_
    lim_u = (np.array(LIM_U[0]) * a, np.array(LIM_U[1]) * a)
    lim_y = (np.array(LIM_Y[0]) * b, np.array(LIM_Y[1]) * b)
    m1 = MOESP(**kw, input_limits=lim_u, output_limits=lim_y).fit(u * a, y * b).model_
    assert np.allclose(np.sort(m0.eigenvalues().real), np.sort(m1.eigenvalues().real),
                       atol=1e-10)
    n0, n1 = m0.nonlinearities(100), m1.nonlinearities(100)
    for part, scale in (("inputs", a), ("feedback", b)):
        for j, (c0, c1) in enumerate(zip(n0[part], n1[part], strict=True)):
            assert np.allclose(c1["x"], c0["x"] * scale[j])
            assert curve_error(c1["curve"], c0["curve"]) < 1e-8


def test_identify_without_options_chooses_a_hammerstein_model():
    # identify(u, y, dt) alone: method, order and harmonics by validation on the held-back
    # 25 % (measured: EIV, order 3, harmonics 3, feedback 2; 99 % on fresh data, about 2 s)
    import auvsid

    um, ym, uv, yv = _eiv_feedback_data(N=6000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = auvsid.identify(um, ym, dt=0.1)
    sel = m.provenance["selection"]
    assert sel["harmonics"] is not None and "harmonics" in sel["reason"]
    assert m.input_basis is not None and m.dt == 0.1
    assert _free_run_fit(m, uv, yv).min() >= 90.0


def test_registered_strategy_is_tried_first_and_may_decline():
    from auvsid.identify import auto

    calls = []

    def declining(u, y, dt, **options):
        calls.append(options["method"])
        return None

    def accepting(u, y, dt, **options):
        return StateRegression().fit(u, y, dt=dt).model_

    um, ym, _, _ = _eiv_feedback_data(N=2000)
    saved = list(auto.STRATEGIES)
    try:
        auto.register_strategy(declining)
        m = auto.identify(um, ym, dt=0.1, harmonics=None, feedback_harmonics=None)
        assert calls == [None] and m.provenance["selection"]["searched"]
        auto.register_strategy(accepting)
        m2 = auto.identify(um, ym, dt=0.1)
        assert m2.provenance["method"] == "StateRegression"
    finally:
        auto.STRATEGIES[:] = saved


def test_seed_literal_construction_picks_a_wrong_order_when_it_is_chosen():
    # docs/theory/hammerstein.md on the same data as above: with the order chosen from the singular
    # values (the
    # default, order=None), the literal construction loses the gap at the true order (2)
    # and the EIV method picks a wrong one. What that wrong model then fits depends on
    # rounding (measured: OpenBLAS Haswell kernel order 6, fit 20.8 / 62.5 %; Sandybridge
    # kernel order 3, fit 99.4 / 99.4 %), so only the structural facts are asserted: the
    # corrected construction's gap sigma_2/sigma_3 (83 on both kernels) against the literal
    # one's (1.6-1.8), the orders chosen, and the corrected model's fit (98.4 / 99.5 %).
    um, ym, uv, yv = _eiv_feedback_data()
    res = {}
    for literal in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = EIVMOESP(harmonics=4, feedback_harmonics=4, max_order=6,
                           seed_literal=literal).fit(um, ym)
        sv = np.asarray(est.singular_values_)
        res[literal] = (est.order_, sv[1] / sv[2], _free_run_fit(est.model_, uv, yv))
    assert res[False][0] == 2 and res[False][1] > 20.0 and res[False][2].min() >= 95.0
    assert res[True][0] != 2 and res[True][1] < 5.0
