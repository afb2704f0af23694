"""The innovation form: Kalman gain from data, Kalman predictor, filter and RTS smoother.

Systems: PBSIDopt ex01 (``tests/systems.py::pbsid4``, a 4-state 2x2 innovation-form system
with its true K) and small systems written here. Oracles are plain loops of the textbook
equations, independent of the kernels (docs/theory/kalman.md).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from auvsid._numba import HAVE_NUMBA, python_version
from auvsid._validation import InputError
from auvsid.basis import FeedbackBasis
from auvsid.identify import EIVMOESP, MOESP, PBSID
from auvsid.kernels.freerun import linear_states
from auvsid.kernels.kalman import kalman_filter_run, rts_smoother_run
from auvsid.model import (
    HammersteinModel,
    estimate_kalman_gain,
    kalman_filter,
    kalman_smoother,
    load_model,
    model_from_dict,
    steady_state_gain,
)
from auvsid.model.kalman import innovation_covariances
from systems import coloured_input, pbsid4, simulate_innovation

FIXTURES = Path(__file__).parent / "fixtures" / "models" / "v0_1_0"


def _innovation_data(N, seed, scale=1.0):
    A, B, C, D, K = pbsid4()
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((N, 2))
    e = scale * rng.standard_normal((N, 2))
    if N <= 5000:
        return (A, B, C, D, K), u, simulate_innovation(A, B, C, D, K, u, e), e
    X = linear_states(A, np.hstack([B, K]), np.hstack([u, e]))  # long records: compiled
    return (A, B, C, D, K), u, X @ C.T + u @ D.T + e, e


def _predictor_markov(A, C, K, k=8):
    """C (A - K C)^i K, i < k: the predictor's impulse response, invariant to the state basis."""
    Ab = A - K @ C
    out, P = [], np.eye(A.shape[0])
    for _ in range(k):
        out.append(C @ P @ K)
        P = P @ Ab
    return np.array(out)


# ----------------------------------------------------------------------------- predictor


def test_one_step_error_is_the_innovation_and_beats_the_deadbeat_predictor():
    (A, B, C, D, K), u, y, e = _innovation_data(4000, 0)
    kal = HammersteinModel(A, B, C, D, K=K)
    eps = y - kal.predict(u, y)
    np.testing.assert_allclose(eps, e, atol=1e-10)  # x̂(0) = x(0) = 0: exactly the noise
    dead = HammersteinModel(A, B, C, D)  # K = None: the window observer
    w = dead.observer_window()
    eps_d = (y - dead.predict(u, y))[w:]
    var_k, var_d = eps[w:].var(axis=0), eps_d.var(axis=0)
    assert np.all(var_d > 1.25 * var_k), (var_d, var_k)  # measured: 1.4


def test_k_step_prediction_filters_to_t_then_runs_free_with_predicted_feedback():
    rng = np.random.default_rng(3)
    y0 = rng.uniform(-1, 1, (500, 1))
    fb = FeedbackBasis.from_limits(np.array([-8.0]), np.array([8.0]), 2).fit(y0)
    r2 = fb.n_features
    A = np.array([[0.8, 0.2], [-0.1, 0.6]])
    M = np.hstack([np.array([[1.0], [0.3]]), 0.05 * rng.standard_normal((2, r2))])
    C = np.array([[1.0, 0.5]])
    N = np.zeros((1, 1 + r2))
    K = np.array([[0.4], [0.1]])
    m = HammersteinModel(A, M, C, N, feedback_basis=fb, K=K)
    u = rng.standard_normal((300, 1))
    y = m.simulate(u) + 0.2 * rng.standard_normal((300, 1))
    steps = 3
    got = m.predict(u, y, steps=steps)
    ref = np.full((300, 1), np.nan)
    xs = [np.zeros(2)]  # x̂(t) from the Kalman predictor over the measured data
    for k in range(300):
        e_k = np.concatenate([u[k], fb.transform(y[k:k + 1])[0]])
        x = xs[-1]
        xs.append(A @ x + M @ e_k + K @ (y[k] - C @ x - N @ e_k))
    for t in range(steps - 1, 300):
        x = xs[t - steps + 1]
        for j in range(steps - 1):  # free run: the model's own outputs in the feedback
            k = t - steps + 1 + j
            yp = C @ x
            x = A @ x + M[:, :1] @ u[k] + M[:, 1:] @ fb.transform(yp[None])[0]
        ref[t] = C @ x
    np.testing.assert_allclose(got, ref, atol=1e-12)
    assert np.all(np.isnan(got[: steps - 1]))
    # the gain follows a change of state basis: the same predictions
    T = np.array([[2.0, 1.0], [0.5, -1.0]])
    np.testing.assert_allclose(m.similarity_transform(T).predict(u, y, steps=steps), got,
                               atol=1e-10)
    # the filter of the innovation form (Σ from these data) is the same one-step predictor
    est = kalman_filter(m, u, y)
    np.testing.assert_allclose(est.x_pred @ C.T, m.predict(u, y), atol=1e-10)


# ----------------------------------------------------------------------------- K from data


def test_estimated_gain_converges_to_the_true_gain():
    (A, B, C, D, K), *_ = _innovation_data(10, 0)
    true = HammersteinModel(A, B, C, D)
    err = {}
    for N in (2000, 20000):
        e_n = []
        for seed in range(3):
            _, u, y, _ = _innovation_data(N, 10 + seed)
            m = estimate_kalman_gain(true, u, y)
            e_n.append(np.abs(m.K - K).max())
            info = m.provenance["kalman"]
            assert info["method"] == "varx-innovations-lstsq" and not info["dare"]
        err[N] = float(np.mean(e_n))
    assert err[20000] < 0.6 * err[2000], err  # ~ N^-1/2: 0.32 expected
    assert err[20000] < 0.04, err
    Sigma = np.array(m.provenance["kalman"]["innovation_covariance"])
    np.testing.assert_allclose(Sigma, np.eye(2), atol=0.05)


def test_moesp_and_eiv_attach_the_gain_and_keep_their_matrices():
    (A, B, C, D, K), u, y, e = _innovation_data(6000, 5, scale=0.5)
    u = coloured_input(np.random.default_rng(6), 6000, 2)  # coloured (EIV needs it)
    y = simulate_innovation(A, B, C, D, K, u, e)
    true_pm = _predictor_markov(A, C, K)
    for cls in (MOESP, EIVMOESP):
        plain = cls(order=4, horizon=8, center=False).fit(u, y).model_
        est = cls(order=4, horizon=8, center=False, kalman=True).fit(u, y)
        m = est.model_
        for name in ("A", "M", "C", "N"):
            assert np.array_equal(getattr(m, name), getattr(plain, name)), name
        assert plain.K is None and est.kalman_gain_ is m.K and m.K.shape == (4, 2)
        err = np.abs(_predictor_markov(m.A, m.C, m.K) - true_pm).max()
        assert err < 0.1, (cls.__name__, err)
        # the Kalman predictor's error is the innovation's size, the deadbeat's is larger
        var_k = (y - m.predict(u, y))[50:].var(axis=0)
        var_d = (y - plain.predict(u, y))[50:].var(axis=0)
        assert np.all(var_k < 1.1 * 0.25) and np.all(var_d > 1.2 * var_k), (var_k, var_d)
    pb = PBSID(order=4, horizon=8, center=False).fit(u, y).model_  # its own K (VARX)
    assert np.abs(_predictor_markov(pb.A, pb.C, pb.K) - true_pm).max() < 0.1


def test_no_gain_from_noise_free_data_and_the_reason_is_kept():
    A, B, C, D, K = pbsid4()
    u = np.random.default_rng(1).standard_normal((3000, 2))
    y = simulate_innovation(A, B, C, D, K, u, np.zeros((3000, 2)))
    with pytest.raises(InputError, match="noise-free"):
        estimate_kalman_gain(HammersteinModel(A, B, C, D), u, y)
    m = MOESP(order=4, horizon=8, center=False, kalman=True).fit(u, y).model_
    assert m.K is None and "noise-free" in m.provenance["kalman"]["reason"]
    with pytest.raises(InputError, match="too short"):
        estimate_kalman_gain(HammersteinModel(A, B, C, D), u[:300], y[:300])
    with pytest.raises(InputError, match="stable model"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        estimate_kalman_gain(HammersteinModel([[1.1]], [[1.0]], [[1.0]], [[0.0]]),
                             u[:, :1], y[:, :1])


def test_gain_saves_and_loads_with_the_model_and_old_files_have_none(tmp_path):
    (A, B, C, D, K), u, y, _ = _innovation_data(3000, 2)
    m = estimate_kalman_gain(HammersteinModel(A, B, C, D), u, y)
    m.save(tmp_path / "m.json")
    again = load_model(tmp_path / "m.json")
    assert np.array_equal(again.K, m.K)
    assert again.provenance["kalman"] == m.provenance["kalman"]
    np.testing.assert_array_equal(again.predict(u, y, 3), m.predict(u, y, 3))
    d = json.loads((FIXTURES / "linear_moesp.json").read_text())  # release 0.1.0
    assert d["K"] is None and model_from_dict(d).K is None
    del d["K"]  # a description without the key loads too, with no gain
    assert model_from_dict(d).K is None


def test_the_auv_model_is_refused_with_the_reason():
    auv = load_model(FIXTURES / "auv_lifted.json")
    u = np.zeros((100, auv.n_inputs))
    with pytest.raises(InputError, match="equation-error"):
        estimate_kalman_gain(auv, u, np.zeros((100, auv.n_outputs)))


# ----------------------------------------------------------------------------- filter


def _noisy_system(N, seed):
    """x+ = A x + B u + w, y = C x + v, with correlated w and v (S != 0)."""
    A = np.array([[0.95, 0.1], [-0.1, 0.9]])
    B = np.array([[0.0], [0.5]])
    C = np.array([[1.0, 0.0]])
    Q = np.array([[0.02, 0.005], [0.005, 0.01]])
    R = np.array([[0.1]])
    S = np.array([[0.01], [0.0]])
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(np.block([[Q, S], [S.T, R]]))
    wv = rng.standard_normal((N, 3)) @ L.T
    u = rng.standard_normal((N, 1))
    x = np.zeros(2)
    X, y = np.empty((N, 2)), np.empty((N, 1))
    for k in range(N):
        X[k] = x
        y[k] = C @ x + wv[k, 2:]
        x = A @ x + B @ u[k] + wv[k, :2]
    return (A, B, C, Q, R, S), u, y, X


def test_filter_equals_the_textbook_filter_with_correlated_noise():
    (A, B, C, Q, R, S), u, y, _ = _noisy_system(300, 0)
    m = HammersteinModel(A, B, C, np.zeros((1, 1)))
    P0 = np.eye(2)
    est = kalman_filter(m, u, y, Q=Q, R=R, S=S, P0=P0)
    x, P = np.zeros(2), P0.copy()  # predictor form with S (Anderson & Moore 1979, §5.5)
    for k in range(300):
        np.testing.assert_allclose(est.x_pred[k], x, atol=1e-10)
        np.testing.assert_allclose(est.P_pred[k], P, atol=1e-10)
        eps = y[k] - C @ x
        Re = C @ P @ C.T + R
        np.testing.assert_allclose(est.x[k], x + P @ C.T @ np.linalg.solve(Re, eps), atol=1e-10)
        np.testing.assert_allclose(est.P[k], P - P @ C.T @ np.linalg.solve(Re, C @ P),
                                   atol=1e-10)
        Kp = (A @ P @ C.T + S) @ np.linalg.inv(Re)
        x = A @ x + B @ u[k] + Kp @ eps
        P = A @ P @ A.T + Q - Kp @ Re @ Kp.T


def test_steady_state_filter_gain_is_the_dare_gain():
    (A, B, C, Q, R, S), u, y, _ = _noisy_system(400, 1)
    K, P = steady_state_gain(A, C, Q, R, S)
    # P solves the Riccati equation (an independent check of the scipy solution)
    Kp = (A @ P @ C.T + S) @ np.linalg.inv(C @ P @ C.T + R)
    np.testing.assert_allclose(A @ P @ A.T + Q - Kp @ (C @ P @ C.T + R) @ Kp.T, P, atol=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(A - K @ C))) < 1
    est = kalman_filter(HammersteinModel(A, B, C, np.zeros((1, 1))), u, y, Q=Q, R=R, S=S,
                        P0=10 * np.eye(2))  # far from stationary at the start
    Pk = est.P_pred[-1]
    Kk = (A @ Pk @ C.T + S) @ np.linalg.inv(C @ Pk @ C.T + R)
    np.testing.assert_allclose(Pk, P, atol=1e-10)
    np.testing.assert_allclose(Kk, K, atol=1e-10)


def test_innovation_form_filter_is_the_kalman_predictor():
    (A, B, C, D, K), u, y, _ = _innovation_data(1000, 4)
    m = estimate_kalman_gain(HammersteinModel(A, B, C, D), u, y)
    Q, R, S = innovation_covariances(m)
    np.testing.assert_allclose(S, m.K @ R)
    est = kalman_filter(m, u, y)  # Q, R, S of the innovation form: P = 0, gain K
    np.testing.assert_allclose(est.x_pred @ C.T, m.predict(u, y), atol=1e-9)
    assert np.abs(est.P).max() < 1e-9


def test_smoother_covariance_below_the_filter_and_its_error_smaller():
    (A, B, C, Q, R, S), u, y, X = _noisy_system(3000, 2)
    m = HammersteinModel(A, B, C, np.zeros((1, 1)))
    f = kalman_filter(m, u, y, Q=Q, R=R, S=S)
    s = kalman_smoother(m, u, y, Q=Q, R=R, S=S)
    assert s.x.shape == (3000, 2) and s.P.shape == (3000, 2, 2)
    gap = np.linalg.eigvalsh(f.P - s.P)
    assert gap.min() > -1e-12  # P(k|N) <= P(k|k) at every sample
    assert np.all(np.trace(s.P[:-50], axis1=1, axis2=2)
                  < 0.9 * np.trace(f.P[:-50], axis1=1, axis2=2))
    np.testing.assert_array_equal(s.x[-1], f.x[-1])
    mse_f = ((f.x - X) ** 2).mean(axis=0)
    mse_s = ((s.x - X) ** 2).mean(axis=0)
    assert np.all(mse_s < 0.9 * mse_f), (mse_s, mse_f)
    # the covariances are the actual errors' (Monte Carlo over time, 3000 samples)
    np.testing.assert_allclose(mse_f, np.diag(f.P[-1]), rtol=0.15)
    np.testing.assert_allclose(mse_s, np.diag(s.P[1000]), rtol=0.15)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
def test_numba_kernels_equal_numpy():
    (A, B, C, Q, R, S), u, y, _ = _noisy_system(200, 3)
    args = (A, C, Q, R, np.ascontiguousarray(u @ B.T), y, np.zeros(2), np.eye(2))
    got = kalman_filter_run(*args)
    ref = python_version(kalman_filter_run)(*args)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-14)
    xf, Pf, xp, Pp, _ = ref
    got = rts_smoother_run(A, xf, Pf, xp, Pp, 1e-16)
    ref = python_version(rts_smoother_run)(A, xf, Pf, xp, Pp, 1e-16)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-14)


def test_bad_covariances_are_refused():
    (A, B, C, Q, R, S), u, y, _ = _noisy_system(50, 4)
    m = HammersteinModel(A, B, C, np.zeros((1, 1)))
    with pytest.raises(InputError, match="R must be positive definite"):
        kalman_filter(m, u, y, Q=Q, R=[[0.0]])
    with pytest.raises(InputError, match="give both Q"):
        kalman_filter(m, u, y, Q=Q)
    with pytest.raises(InputError, match="Q must have shape"):
        kalman_filter(m, u, y, Q=np.eye(3), R=R)
    with pytest.raises(InputError, match="no innovation gain K"):
        kalman_filter(m, u, y)
    with pytest.raises(InputError, match="Q must be symmetric"):
        steady_state_gain(A, C, [[1.0, 0.5], [0.0, 1.0]], R)
    with pytest.raises(InputError, match=r"\[Q S; Sᵀ R\] must be positive semi-definite"):
        kalman_filter(m, u, y, Q=Q, R=R, S=[[1.0], [0.0]])


def test_a_changed_gain_gets_its_own_innovation_covariance():
    (A, B, C, D, K), u, y, _ = _innovation_data(2000, 9)
    m = estimate_kalman_gain(HammersteinModel(A, B, C, D), u, y)
    _, R1, _ = innovation_covariances(m)  # stored with this K
    np.testing.assert_array_equal(R1, np.array(m.provenance["kalman"]["innovation_covariance"]))
    m.K = 0.5 * m.K  # e.g. refined: the stored Σ no longer belongs to it
    with pytest.raises(InputError, match="give u and y"):
        innovation_covariances(m)
    _, R2, _ = innovation_covariances(m, u, y)
    assert np.all(np.diag(R2) > np.diag(R1))  # a worse gain, larger one-step errors


def test_several_experiments_share_the_gain():
    parts = [_innovation_data(N, 30 + i) for i, N in enumerate((3000, 2500, 3500))]
    (A, B, C, D, K) = parts[0][0]
    us, ys = [p[1] for p in parts], [p[2] for p in parts]
    m = estimate_kalman_gain(HammersteinModel(A, B, C, D), us, ys)
    assert m.provenance["kalman"]["n_experiments"] == 3
    assert m.provenance["kalman"]["n_samples"] == 9000
    assert np.abs(m.K - K).max() < 0.06
    est = MOESP(order=4, horizon=8, center=False, kalman=True).fit(us, ys)
    assert est.model_.provenance["kalman"]["n_experiments"] == 3
    err = np.abs(_predictor_markov(est.model_.A, est.model_.C, est.model_.K)
                 - _predictor_markov(A, C, K)).max()
    assert err < 0.1, err
    with pytest.raises(InputError, match="y must be a list"):
        estimate_kalman_gain(HammersteinModel(A, B, C, D), us, ys[0])


def test_dare_of_an_unstable_predictor_reflects_its_zero():
    # y = (1 + K/(z - A)) ε with A - K = -1.1: the noise zero lies outside the unit circle.
    # The same spectrum has the minimum-phase factor with the zero at 1/(A - K) and the
    # innovation variance Σ (A - K)²; the DARE of Q = KΣK, S = KΣ, R = Σ finds it -- the
    # fallback of estimate_kalman_gain when least squares gives an unstable A - K C.
    A, K, Sigma = 0.5, 1.6, 0.3
    Kd, P = steady_state_gain([[A]], [[1.0]], [[K * Sigma * K]], [[Sigma]], [[K * Sigma]])
    assert abs((A - Kd.item()) - 1 / (A - K)) < 1e-12
    assert abs((P.item() + Sigma) - Sigma * (A - K) ** 2) < 1e-12  # Σ' = C P Cᵀ + R


def test_an_unstable_least_squares_gain_is_replaced_by_the_dare_gain(monkeypatch):
    import auvsid.model.kalman as mk

    rng = np.random.default_rng(8)
    u, v = rng.standard_normal((3000, 1)), 0.3 * rng.standard_normal((3000, 1))
    m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    y = m.simulate(u) + v
    real = mk.innovation_gain_lstsq

    def unstable(*args, **kw):  # as if least squares had returned A - K C = -1.1
        K, *rest = real(*args, **kw)
        return (np.array([[1.6]]), *rest)

    monkeypatch.setattr(mk, "innovation_gain_lstsq", unstable)
    out = mk.estimate_kalman_gain(m, u, y)
    info = out.provenance["kalman"]
    assert info["dare"] and info["predictor_spectral_radius"] < 1
    assert abs((0.5 - out.K.item()) - 1 / (0.5 - 1.6)) < 0.05  # the reflected zero
