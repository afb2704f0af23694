"""Recursive identification (issue 5): PM-EIV (docs/theory/recursive.md) and its baselines.

Provenance of the reference values:
- forgetting 1 == batch EIV on the same data: the correlation form reproduces the batch EIV
  statistic exactly (``docs/theory/recursive.md``);
- noise-free exact eigenvalues over the whole run (exact recovery on noise-free data);
- tracking thresholds: ex10 settled [1100, 1500] mean |eig error| < 0.01; ex11 drift followed
  with error < 0.05 after 3/(1 - lambda) samples, on the PBSID toolbox's LTV examples
  (Houtzager, van Wingerden & Verhaegen 2009).
"""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.signal import lfilter

from auvsid._validation import InputError
from auvsid.identify import EIVMOESP
from auvsid.identify._base import compress_centred
from auvsid.kernels import ac_from_gamma, bd_nullspace, eiv_statistics
from auvsid.kernels.subspace import moesp_blocks
from auvsid.metrics import fit_percent
from auvsid.recursive import PMEIV, RPBSID, Recorder, RecursivePOMOESP
from systems import coloured_input, hammerstein65, markov, multilevel_input, pbsid3, simulate_lti

TRUE_EIG = np.array([0.3, 0.5, 0.8])  # A0 of systems.pbsid3


def _eiv_data(seed, N=3000, su=0.3, sy=0.2, sw=0.05):
    """pbsid3 system, coloured input (1 - 0.7 q^-1)^-1 white, EIV noise."""
    A, B, C, D, _, _ = pbsid3()
    rng = np.random.default_rng(seed)
    u0 = coloured_input(rng, N, 2)
    y0 = simulate_lti(A, B, C, D, u0, w=sw * rng.standard_normal((N, 3)))
    return u0 + su * rng.standard_normal(u0.shape), y0 + sy * rng.standard_normal(y0.shape)


def _mean_eig_err(ev, true):
    c = np.abs(np.asarray(ev)[:, None] - np.asarray(true)[None, :])
    i, j = linear_sum_assignment(c)
    return float(c[i, j].mean())


# ------------------------------------------------------------------ forgetting 1 == batch


def test_forgetting_one_equals_batch_eiv():
    """PM-EIV (O3, exact SVD in fixed coordinates) at lambda = 1 == EIVMOESP on all the data."""
    u, y = _eiv_data(0)
    rec = PMEIV(order=3, horizon=3, past=5, forgetting=1.0, propagator="correlation",
                center=False, scale=False, bd_every=1, regularization=0.0)
    rec.initialize(u[:600], y[:600])
    rec.update_block(u[600:], y[600:])
    bat = EIVMOESP(order=3, horizon=3, past=5, center=False, scale=False,
                   bd="nullspace").fit(u, y)
    m1, m2 = rec.model_, bat.model_
    ev1 = np.sort_complex(rec.eigenvalues_)
    ev2 = np.sort_complex(m2.eigenvalues())
    assert np.max(np.abs(ev1 - ev2)) < 1e-8
    mk1, mk2 = markov(m1.A, m1.M, m1.C, m1.N), markov(m2.A, m2.M, m2.C, m2.N)
    assert np.max(np.abs(mk1 - mk2)) < 1e-8 * np.max(np.abs(mk2))
    # the batch estimate is biased-but-noisy EIV, not the truth: the check is not vacuous
    assert np.max(np.abs(ev1 - TRUE_EIG)) > 1e-3


def test_forgetting_one_equals_batch_kernels_hammerstein():
    """Hammerstein (input basis + deflated feedback basis): the recursion at lambda = 1
    equals the batch EIV kernels run on the same lifted data (frozen bases, same scaling)."""
    rng = np.random.default_rng(3)
    N = 4000
    u0 = multilevel_input(rng, N, 2)
    y = hammerstein65(u0) + 0.01 * rng.standard_normal((N, 2))
    u = u0 + 0.02 * rng.standard_normal(u0.shape)
    f, p = 3, 4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = PMEIV(order=2, horizon=f, past=p, forgetting=1.0, harmonics=2,
                    feedback_harmonics=2, propagator="correlation", bd_every=1,
                    regularization=0.0)
        rec.initialize(u[:1500], y[:1500])
        rec.update_block(u[1500:], y[1500:])
        e, ys = rec._lift(u, y)
    r, l = e.shape[1], 2
    blocks, nc = moesp_blocks(e, ys, f, p, "po")
    R, _ = compress_centred(blocks, nc, 2048)
    st = eiv_statistics(R, r, l, f, p, nc)
    gamma = st["U"][:, :2]
    A, C = ac_from_gamma(gamma, l)
    B, D = bd_nullspace(st["U"], 2, st["H"], gamma, l, r, rec._tf["d_free"])
    Ms, Ns, _ = rec._bd
    mk1 = markov(rec.A_, Ms, rec.C_, Ns)
    mk2 = markov(A, B, C, D)
    assert np.max(np.abs(np.sort(np.linalg.eigvals(A)) - np.sort(rec.eigenvalues_))) < 1e-8
    assert np.max(np.abs(mk1 - mk2)) < 1e-8 * np.max(np.abs(mk2))


# ------------------------------------------------------------------ noise-free exactness


@pytest.mark.parametrize("observation", ["iv", "po"])
@pytest.mark.parametrize("propagator", ["eivpm", "basic_iv", "correlation"])
def test_noise_free_exact_over_the_whole_run(observation, propagator):
    A, B, C, D, _, _ = pbsid3()
    rng = np.random.default_rng(1)
    u = coloured_input(rng, 2000, 2)
    y = simulate_lti(A, B, C, D, u)
    rec = PMEIV(order=3, horizon=3, past=5, forgetting=0.99, observation=observation,
                propagator=propagator).initialize(u[:400], y[:400])
    worst = [0.0]

    def cb(est):
        ev = np.sort(est.eigenvalues_.real)
        worst[0] = max(worst[0], float(np.max(np.abs(ev - TRUE_EIG))))

    rec.update_block(u[400:], y[400:], callback=cb)
    assert worst[0] < 1e-9  # exact over the whole run
    m = rec.model_
    true = markov(A, B, C, D)
    assert np.max(np.abs(markov(m.A, m.M, m.C, m.N) - true)) < 1e-8


def test_noise_free_baselines_exact():
    """RecursivePOMOESP (EIV-PAST) on noise-free data: the PAST basis spans col(Gamma)."""
    A, B, C, D, _, _ = pbsid3()
    rng = np.random.default_rng(2)
    u = rng.standard_normal((1500, 2))
    y = simulate_lti(A, B, C, D, u)
    rec = RecursivePOMOESP(order=3, horizon=3, past=5, forgetting=0.99)
    rec.initialize(u[:300], y[:300]).update_block(u[300:], y[300:])
    assert np.max(np.abs(np.sort(rec.eigenvalues_.real) - TRUE_EIG)) < 1e-8


def test_output_error_route_noise_free_exact():
    """bd="output_error" (recursive output error), noise-free data: exact Markov parameters, D."""
    A, B, C, _, _, _ = pbsid3()
    D = pbsid3(D_nonzero=True)[3]
    rng = np.random.default_rng(12)
    u = coloured_input(rng, 1500, 2)
    y = simulate_lti(A, B, C, D, u)
    rec = PMEIV(order=3, horizon=3, past=5, forgetting=0.995, bd="output_error",
                center=False).initialize(u[:400], y[:400])
    rec.update_block(u[400:], y[400:])
    m = rec.model_
    assert np.max(np.abs(markov(m.A, m.M, m.C, m.N) - markov(A, B, C, D))) < 1e-8


def _hammerstein_eiv(N, seed, snr_db=30.0):
    """The Hammerstein system systems.hammerstein65 with EIV noise at snr_db on u and y."""
    rng = np.random.default_rng(seed)
    u = multilevel_input(rng, N, 2)
    y = hammerstein65(u)
    k = 10 ** (-snr_db / 20)
    return (u + k * u.std(axis=0) * rng.standard_normal(u.shape),
            y + k * y.std(axis=0) * rng.standard_normal(y.shape))


def test_hammerstein_end_to_end_recursive_approaches_batch():
    """Hammerstein with nonlinear feedback, EIV 30 dB: the recursive PM-EIV at lambda = 1
    (initialised on the first half, updated through the second) has a free-run fit on fresh
    data close to the batch EIV model of the whole window (measured 97.5 % vs 99.1 %; the
    null-space M/N route diverges in both, so the output-error route is used)."""
    um, ym = _hammerstein_eiv(12000, 0)
    uv = multilevel_input(np.random.default_rng(100), 3000, 2)
    yv = hammerstein65(uv)
    kw = dict(order=2, horizon=3, past=3, harmonics=4, feedback_harmonics=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bat = EIVMOESP(**kw).fit(um, ym).model_
        rec = PMEIV(forgetting=1.0, bd="output_error", **kw).initialize(um[:6000], ym[:6000])
        rec.update_block(um[6000:], ym[6000:])
        fits = []
        for m in (bat, rec.model_):
            fits.append(fit_percent(yv, m.simulate(uv, x0=m.estimate_x0(uv, yv))))
    assert fits[0].min() > 90.0
    assert fits[1].min() > 90.0
    assert np.mean(fits[0]) - np.mean(fits[1]) < 4.0  # the gap


def test_deattenuation_scales_input_basis_columns():
    """input_noise_std given: M1 <- M1_hat diag(rho), rho_k = exp(-k^2 pi^2 sigma^2/(2 x_d^2));
    the feedback columns are untouched."""
    um, ym = _hammerstein_eiv(6000, 1)
    kw = dict(order=2, horizon=3, past=3, forgetting=0.999, harmonics=2, feedback_harmonics=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = PMEIV(**kw).initialize(um[:4000], ym[:4000]).update_block(um[4000:], ym[4000:])
        b = PMEIV(input_noise_std=0.05, **kw).initialize(um[:4000], ym[:4000])
        b.update_block(um[4000:], ym[4000:])
    ib = a.model_.input_basis
    rho = ib.attenuation(0.05)
    r1 = ib.n_features
    assert np.allclose(b.model_.M[:, :r1], a.model_.M[:, :r1] * rho[None, :], rtol=1e-12)
    assert np.array_equal(b.model_.M[:, r1:], a.model_.M[:, r1:])
    assert np.all(rho < 1) and b.model_.provenance["n_samples"] == 6000


# ------------------------------------------------------------------ block == loop, numba


@pytest.mark.parametrize("make", [
    lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98, bd_every=7, refactor_every=50),
    lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98, observation="po",
                  propagator="basic_iv"),
    lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98, bd="output_error", stable=True),
    lambda: RecursivePOMOESP(order=3, horizon=3, past=5, forgetting=0.98),
    lambda: RecursivePOMOESP(order=3, horizon=3, past=5, forgetting=0.98, tracker="past"),
    lambda: RPBSID(order=3, horizon=3, past=5, forgetting=0.98),
])
def test_update_block_equals_loop(make):
    u, y = _eiv_data(4, N=900)
    a = make().initialize(u[:400], y[:400])
    b = make().initialize(u[:400], y[:400])
    a.update_block(u[400:], y[400:])
    for k in range(400, 900):
        b.update(u[k], y[k])
    assert a.n_samples_seen_ == b.n_samples_seen_ == 900
    assert np.allclose(a.A_, b.A_, rtol=0, atol=1e-12)
    ma, mb = a.model_, b.model_
    assert np.allclose(ma.M, mb.M, atol=1e-12) and np.allclose(ma.C, mb.C, atol=1e-12)


def test_update_block_equals_loop_hammerstein():
    rng = np.random.default_rng(5)
    u = multilevel_input(rng, 2500, 2)
    y = hammerstein65(u) + 0.01 * rng.standard_normal((2500, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mk = lambda: PMEIV(order=2, horizon=3, past=3, forgetting=0.999, harmonics=2,  # noqa: E731
                           feedback_harmonics=2).initialize(u[:1500], y[:1500])
        a, b = mk(), mk()
        a.update_block(u[1500:], y[1500:])
        for k in range(1500, 2500):
            b.update(u[k], y[k])
    assert np.allclose(a.A_, b.A_, atol=1e-12)
    assert np.allclose(a.model_.M, b.model_.M, atol=1e-10)


def test_numba_equals_numpy_whole_estimator(tmp_path):
    """The same run with AUVSID_DISABLE_NUMBA=1 (pure NumPy kernels) gives the same A."""
    import os
    import subprocess
    import sys

    u, y = _eiv_data(6, N=700)
    np.savez(tmp_path / "d.npz", u=u, y=y)
    code = (
        "import numpy as np, sys; from auvsid.recursive import PMEIV, RecursivePOMOESP, RPBSID\n"
        f"d = np.load({str(tmp_path / 'd.npz')!r}); u, y = d['u'], d['y']; out = []\n"
        "for est in (PMEIV(order=3, horizon=3, past=5, forgetting=0.98),\n"
        "            RecursivePOMOESP(order=3, horizon=3, past=5, forgetting=0.98),\n"
        "            RPBSID(order=3, horizon=3, past=5, forgetting=0.98)):\n"
        "    est.initialize(u[:400], y[:400]).update_block(u[400:], y[400:])\n"
        "    out.append(est.A_)\n"
        "np.save(sys.argv[1], np.array(out))\n"
    )
    res = {}
    for flag in ("0", "1"):
        env = dict(os.environ, AUVSID_DISABLE_NUMBA=flag)
        f = tmp_path / f"A{flag}.npy"
        subprocess.run([sys.executable, "-c", code, str(f)], check=True, env=env)
        res[flag] = np.load(f)
    assert np.allclose(res["0"], res["1"], rtol=0, atol=1e-10)


# ------------------------------------------------------------------ tracking


def ltv_benchmark(kind: str, seed: int, coloured=False, input_noise=0.0):
    """PBSID toolbox ex10 (abrupt) / ex11 (slow drift), docs/benchmarks.md.

    u = randn(2, T); scalar noise drivers 0.1 randn through F0 (state) and G0 (output); the
    first 200 samples have the noise x 0.001.  ex10: T = 1500, A(3,3) 0.5 -> 0.65 at sample
    800.  ex11: T = 2500, for 665 < i <= 2065, g = (exp(-(i-665)/2000) - 1)/(exp(-1) - 1),
    A11 = 0.8 - 0.3 g, A22 = 0.3 - 0.5 g, A33 = 0.5 + 0.2 g, held after 2065.
    ``coloured``/``input_noise``: an EIV variant (ours).
    Returns u (T, 2), y (T, 2), true eigenvalues (T, 3).
    """
    A0, B, C, _, F0, G0 = pbsid3()
    rng = np.random.default_rng(seed)
    T = 1500 if kind == "ex10" else 2500
    u = rng.standard_normal((T, 2))
    if coloured:
        u = lfilter([1.0], [1.0, -0.7], u, axis=0)
    v, w = 0.1 * rng.standard_normal(T), 0.1 * rng.standard_normal(T)
    sc = np.where(np.arange(T) < 200, 0.001, 1.0)
    x = np.zeros(3)
    y = np.empty((T, 2))
    eig = np.empty((T, 3))
    for i in range(T):
        A = A0.copy()
        if kind == "ex10" and i >= 800:
            A[2, 2] = 0.65
        elif kind == "ex11" and i > 665:
            g = (np.exp(-(min(i, 2065) - 665) / 2000) - 1) / (np.exp(-1) - 1)
            A[0, 0], A[1, 1], A[2, 2] = 0.8 - 0.3 * g, 0.3 - 0.5 * g, 0.5 + 0.2 * g
        eig[i] = np.diag(A)
        y[i] = C @ x + G0 * w[i] * sc[i]
        x = A @ x + B @ u[i] + F0 * v[i] * sc[i]
    return u + input_noise * rng.standard_normal(u.shape), y, eig


def track(est, u, y, eig, n0=300):
    """Mean |eigenvalue error| (Hungarian matching) after every sample."""
    with warnings.catch_warnings():  # the warm start's white-input warning on ex10
        warnings.simplefilter("ignore")
        est.initialize(u[:n0], y[:n0])
    err = np.full(u.shape[0], np.nan)

    def cb(e):
        err[e.n_samples_seen_ - 1] = _mean_eig_err(e.eigenvalues_, eig[e.n_samples_seen_ - 1])

    est.update_block(u[n0:], y[n0:], callback=cb)
    return err


TRACKERS = {
    "PMEIV": lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98),
    "PMEIV-po": lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98, observation="po"),
    "RecursivePOMOESP": lambda: RecursivePOMOESP(order=3, horizon=3, past=5, forgetting=0.98),
    "RPBSID": lambda: RPBSID(order=3, horizon=3, past=5, forgetting=0.98),
}
# thresholds, the same for every method.  RPBSID measured (5 seeds ex10, 3 ex11):
# ex10 settled 0.0013-0.0024, ex11 worst on the drift 0.036-0.037 (the i-step predictor rows,
# rpbsid.m weight = 1, and the intercepts; before them 0.038 mean, worst seed 0.080, and 0.12).
EX10_BOUND = {"PMEIV": 0.01, "PMEIV-po": 0.01, "RecursivePOMOESP": 0.01, "RPBSID": 0.01}
EX11_BOUND = {"PMEIV": 0.05, "PMEIV-po": 0.05, "RecursivePOMOESP": 0.05, "RPBSID": 0.05}


@pytest.mark.parametrize("name", list(TRACKERS))
def test_tracking_ex10_abrupt(name):
    for seed in (0, 1):
        u, y, eig = ltv_benchmark("ex10", seed)
        err = track(TRACKERS[name](), u, y, eig)
        assert np.nanmean(err[1100:1500]) < EX10_BOUND[name]  # settled after the jump
        assert np.nanmean(err[600:800]) < EX10_BOUND[name] * 1.5


@pytest.mark.parametrize("name", list(TRACKERS))
def test_tracking_ex11_drift(name):
    u, y, eig = ltv_benchmark("ex11", 0)
    err = track(TRACKERS[name](), u, y, eig)
    start = 665 + int(3 / (1 - 0.98))  # 3/(1 - lambda) samples after the drift starts
    assert np.nanmax(err[start:2065]) < EX11_BOUND[name]
    assert np.nanmean(err[2065 + 150 :]) < EX10_BOUND[name] * 1.5


def test_rpbsid_predictor_rows_are_gamma_of_a():
    """rpbsid.m weight = 1 (rpbsid.py note 2): on noise-free data the i-step predictor rows give
    Gamma_f(A) x(k) exactly, whichever exact VARX predictor least squares picked; the plain
    Gamma_f K_p rows give coordinates of Abar = A - K C, here off by 24 %."""
    from auvsid.kernels.hankel import hankel_rows
    from auvsid.recursive.rpbsid import gk_rows

    A, B, C, _, _, _ = pbsid3()
    rng = np.random.default_rng(13)
    N, p, f, l, q = 600, 5, 3, 2, 4
    u = rng.standard_normal((N, 2))
    x = np.zeros((N + 1, 3))
    y = np.empty((N, 2))
    for k in range(N):
        y[k] = C @ x[k]
        x[k + 1] = A @ x[k] + B @ u[k]
    Zp = hankel_rows(np.hstack([u, y]), 0, p, 0, N - p)  # z_p(k), k = p..N-1
    th = np.linalg.lstsq(Zp, y[p:], rcond=None)[0].T  # minimum-norm exact predictor
    ref = x[p:N] @ np.vstack([C, C @ A, C @ A @ A]).T
    scale = np.max(np.abs(ref))
    rows = np.arange(l * f)
    assert np.max(np.abs(Zp @ gk_rows(th, rows, l, q, p).T - ref)) < 1e-10 * scale
    assert np.max(np.abs(Zp @ gk_rows(th, rows, l, q, p, weighted=False).T - ref)) > 0.05 * scale


def test_tracking_eiv_variant():
    """ex10 with a coloured input and input-noise std 0.1 (an EIV variant,
    measured 0.028 settled for EIV-PM and 0.015 for the PO type: at this low input noise
    the PO type's bias is smaller than PM-EIV's variance)."""
    errs = {"iv": [], "po": []}
    for seed in (0, 1):
        u, y, eig = ltv_benchmark("ex10", seed, coloured=True, input_noise=0.1)
        for obs in errs:
            e = track(PMEIV(order=3, horizon=3, past=5, forgetting=0.98, observation=obs),
                      u, y, eig)
            errs[obs].append(np.nanmean(e[1100:1500]))
    assert np.mean(errs["iv"]) < 0.06  # measured 0.028 (5 runs)
    assert np.mean(errs["po"]) < 0.06


# ------------------------------------------------------------------ long run, memory


def _long_run(n_updates):
    A, B, C, D, F, G = pbsid3()
    rng = np.random.default_rng(7)
    N = n_updates + 400
    u = coloured_input(rng, N, 2)
    y = simulate_lti(A, B, C, D, u, w=np.outer(0.05 * rng.standard_normal(N), F),
                     v=np.outer(0.05 * rng.standard_normal(N), G))
    rec = PMEIV(order=3, horizon=3, past=5, forgetting=0.995, refactor_every=500)
    rec.initialize(u[:400], y[:400])
    rec.update_block(u[400:2400], y[400:2400])
    size0 = len(pickle.dumps(rec))
    for k0 in range(2400, N, 20000):
        rec.update_block(u[k0 : k0 + 20000], y[k0 : k0 + 20000])
    return rec, len(pickle.dumps(rec)) - size0


@pytest.mark.parametrize("n", [50_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_long_run_no_divergence(n):
    """10^6 updates (slow suite; 5 10^4 in CI): finite, positive definite, on target, and the
    estimator's whole state (its pickle) does not grow; allocation growth per update is checked
    with tracemalloc in tests/contract (river's bounded-memory check)."""
    rec, growth = _long_run(n)
    st = rec._st
    M = st.obs.MinvH
    np.linalg.cholesky(M)  # still positive definite
    assert np.allclose(M, M.T)
    F = st.prop.F  # the propagator's products: solved exactly every sample
    assert np.max(np.abs(st.prop.Prop - st.prop.G @ F.T @ np.linalg.inv(F @ F.T))) < 1e-8
    assert np.all(np.isfinite(rec.A_))
    assert np.max(np.abs(np.sort(rec.eigenvalues_.real) - TRUE_EIG)) < 0.1
    assert growth <= 64  # bytes of the pickled state (counters may widen): flat memory


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize("cls", [PMEIV, RecursivePOMOESP, RPBSID])
def test_bad_input(cls):
    u, y = _eiv_data(8, N=600)
    est = cls(order=3, horizon=3, past=5, forgetting=0.98)
    with pytest.raises(InputError, match="not initialized.*initialize"):
        est.update(u[0], y[0])
    with pytest.raises(InputError, match="not initialized"):
        _ = est.eigenvalues_
    est.initialize(u[:400], y[:400])
    est.update_block(u[400:450], y[400:450])
    before = pickle.dumps(est._st)
    n_before = est.n_samples_seen_
    bad = u[450].copy()
    bad[1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        est.update(bad, y[450])
    Yb = y[450:460].copy()
    Yb[3, 0] = np.inf
    with pytest.raises(InputError, match="inf"):
        est.update_block(u[450:460], Yb)
    assert pickle.dumps(est._st) == before and est.n_samples_seen_ == n_before
    with pytest.raises(InputError, match="shape"):
        est.update(u[450, :1], y[450])
    with pytest.raises(InputError, match="shape"):
        est.update(u[450], np.r_[y[450], 0.0])
    with pytest.raises(InputError):
        est.update_block(u[450:460], y[450:459])
    with pytest.raises(InputError, match="3 columns|columns"):
        est.update_block(np.ones((5, 3)), y[450:455])
    with pytest.raises(InputError, match="forgetting"):
        cls(order=3, forgetting=1.5).initialize(u[:400], y[:400])
    with pytest.raises(InputError, match="too short"):
        cls(order=3, horizon=3, past=5).initialize(u[:40], y[:40])


def test_recorder_and_reset():
    u, y = _eiv_data(9, N=800)
    rec = PMEIV(order=3, horizon=3, past=5, forgetting=0.98).initialize(u[:400], y[:400])
    A0 = rec.A_.copy()
    hist = Recorder(every=10, what=("A_",))
    rec.update_block(u[400:], y[400:], callback=hist)
    s, ev = hist.as_arrays()
    assert s[0] == 410 and s[-1] == 800 and ev.shape == (40, 3)
    assert len(hist.values["A_"]) == 40
    rec.reset()
    assert rec.n_samples_seen_ == 400 and np.array_equal(rec.A_, A0)
    rec.update_block(u[400:], y[400:])
    assert np.allclose(np.sort_complex(rec.eigenvalues_), ev[-1], atol=1e-12)
    r2 = PMEIV(order=3, horizon=3, past=5, forgetting=0.98).initialize(u[:400], y[:400])
    r2.update_block(u[400:], y[400:])
    assert np.array_equal(rec.A_, r2.A_)  # reset + replay == fresh run
