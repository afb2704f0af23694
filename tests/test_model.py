"""Tests of auvsid.model.HammersteinModel (seed eq. 8, docs/theory/hammerstein.md)."""

from __future__ import annotations

import json
import sys
import warnings

import numpy as np
import pytest
from scipy import signal
from scipy.io import loadmat

from auvsid._numba import python_version
from auvsid._validation import InputError
from auvsid.basis import FeedbackBasis, FourierBasis, RangeWarning, fourier_features
from auvsid.kernels.freerun import Guard, hammerstein_free_run
from auvsid.metrics import curve_error, eigenvalue_error, markov_error
from auvsid.model import (
    DivergenceWarning,
    HammersteinModel,
    StabilityWarning,
    closed_loop,
    load_model,
)


def coloured_input(rng, n, m, a=0.8, scale=0.45):
    """Low-pass multi-level-ish input in about [-1, 1] (docs/benchmarks.md)."""
    w = rng.standard_normal((n, m))
    u = signal.lfilter([1 - a], [1, -a], w, axis=0) / np.sqrt((1 - a) / (1 + a))
    return np.clip(scale * u, -1, 1)


def make_system(seed=0, n=3, m=2, l=2, H=3, feedback=True, d1=False, kind="fourier",
                literal=False):
    """A Hammerstein model with known rank-1 blocks M1_j = b_j w_jᵀ, M2_j = c_j p_jᵀ.

    Returns the model and the true shape coefficients (w, p) of every channel.
    """
    rng = np.random.default_rng(seed)
    u = coloured_input(rng, 2000, m)
    ib = FourierBasis.from_limits(np.full(m, -1.3), np.full(m, 1.3), H, kind=kind,
                                  seed_literal=literal).fit(u)
    q = ib.q
    lit = 1 if literal else 0
    A = np.diag(np.linspace(0.9, 0.5, n))
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = Q @ A @ Q.T
    C = rng.standard_normal((l, n))
    w = [rng.standard_normal(q - lit) for _ in range(m)]
    M1 = np.zeros((n, m * q))
    N1 = np.zeros((l, m * q))
    for j in range(m):
        b = 0.05 * rng.standard_normal(n)
        M1[:, j * q + lit:(j + 1) * q] = np.outer(b, w[j])
        if d1:
            N1[:, j * q + lit:(j + 1) * q] = np.outer(0.03 * rng.standard_normal(l), w[j])
    M, N = M1, N1
    fb, p = None, []
    if feedback:
        y0 = rng.uniform(-1, 1, (2000, l))
        fb = FeedbackBasis.from_limits(np.full(l, -2.5), np.full(l, 2.5), 2, kind=kind,
                                       seed_literal=literal).fit(y0)
        q2 = fb.q
        M2 = np.zeros((n, l * q2))
        for j in range(l):
            p.append(rng.standard_normal(q2 - lit))
            M2[:, j * q2 + lit:(j + 1) * q2] = np.outer(0.02 * rng.standard_normal(n), p[j])
        M = np.hstack([M1, M2])
        N = np.hstack([N1, np.zeros((l, l * q2))])
    model = HammersteinModel(A, M, C, N, dt=0.1, input_basis=ib, feedback_basis=fb,
                             u_offset=0.01 * np.arange(m), y_offset=0.1 * np.arange(l))
    return model, w, p, rng


def reference_simulation(model, u, x0=None):
    """Independent step-by-step loop through the public basis transforms (row by row)."""
    x = np.zeros(model.n_states) if x0 is None else np.asarray(x0, float)
    ys = []
    for k in range(u.shape[0]):
        xi = model.input_basis.transform((u[k] - model.u_offset)[None])[0]
        y = model.C @ x + model.N1 @ xi
        ys.append(y + model.y_offset)
        x = model.A @ x + model.M1 @ xi
        if model.feedback_basis is not None:
            x = x + model.M2 @ model.feedback_basis.transform(y[None])[0]
    return np.array(ys)


def test_simulate_equals_independent_loop():
    model, _, _, rng = make_system(d1=True)
    u = coloured_input(rng, 400, 2)
    x0 = rng.standard_normal(3) * 0.1
    y = model.simulate(u, x0=x0)
    np.testing.assert_allclose(y, reference_simulation(model, u, x0), rtol=0, atol=1e-12)
    assert np.abs(y - model.y_offset).max() > 1e-2  # not a trivially zero run


def test_numba_kernel_equals_python_kernel():
    model, _, _, rng = make_system()
    u = coloured_input(rng, 300, 2)
    xi = model._xi(u)
    args = (model.A, model.C, np.ascontiguousarray(model.M2), np.ascontiguousarray(model.N2),
            np.zeros(3), xi @ model.M1.T, xi @ model.N1.T, model._fb_args(),
            Guard(np.zeros(2), np.full(2, np.inf), 10, 1e-13))
    y1 = hammerstein_free_run(*args)[0]
    y2 = python_version(hammerstein_free_run)(*args)[0]
    np.testing.assert_allclose(y1, y2, rtol=0, atol=1e-13)
    fb = model._fb_args()  # the positional form of release 0.1.0 is the same kernel
    y3 = closed_loop(*args[:7], fb.lo, fb.hi, fb.harmonics, fb.halfcos, fb.literal, fb.T,
                     np.zeros(2), np.full(2, np.inf), 10, 1e-13)[0]
    np.testing.assert_array_equal(y3, y1)


@pytest.mark.parametrize("kind,literal", [("halfcos", False), ("fourier", True)])
def test_simulate_other_bases(kind, literal):
    model, _, _, rng = make_system(kind=kind, literal=literal, seed=4)
    u = coloured_input(rng, 200, 2)
    np.testing.assert_allclose(model.simulate(u), reference_simulation(model, u), atol=1e-12)


def test_linear_model_simulate_equals_dlsim():
    rng = np.random.default_rng(1)
    A = np.array([[0.8, -0.4, 0.2], [0, 0.3, -0.5], [0, 0, 0.5]])  # 3-state test system
    B = np.array([[0, 0], [0, -0.6], [0.5, 0]])
    C = np.array([[0.5, 0.5, 0], [0, 0, 1]])
    D = np.array([[0.1, 0.0], [0.0, 0.2]])
    m = HammersteinModel(A, B, C, D, dt=1.0)
    u = rng.standard_normal((300, 2))
    _, y_ref, _ = signal.dlsim((A, B, C, D, 1.0), u)
    np.testing.assert_allclose(m.simulate(u), y_ref, atol=1e-12)
    np.testing.assert_allclose(signal.dlsim(m.to_scipy(), u)[1], y_ref, atol=1e-12)
    assert m.to_scipy().dt == 1.0 and m.is_linear and not m.has_feedback


def test_predict_one_step_formula_state_is_output():
    # C = I, N = 0 (the AUV case): ŷ(t) = A y(t-1) + M e(t-1), e from measured y
    rng = np.random.default_rng(2)
    u = coloured_input(rng, 500, 2)
    ib = FourierBasis.from_limits([-1.3, -1.3], [1.3, 1.3], 3).fit(u)
    y = rng.uniform(-1, 1, (500, 2))  # any measured outputs (noisy data)
    fb = FeedbackBasis.from_limits([-2.0, -2.0], [2.0, 2.0], 2).fit(y)
    A = np.diag([0.95, 0.9])
    M = 0.05 * rng.standard_normal((2, 12 + 8))
    model = HammersteinModel(A, M, np.eye(2), np.zeros((2, 20)), input_basis=ib,
                             feedback_basis=fb)
    e = np.hstack([ib.transform(u), fb.transform(y)])
    yp = model.predict(u, y, steps=1)
    assert np.all(np.isnan(yp[0]))
    np.testing.assert_allclose(yp[1:], y[:-1] @ A.T + e[:-1] @ M.T, atol=1e-13)


@pytest.mark.parametrize("steps", [1, 2, 5])
def test_predict_exact_on_noise_free_data(steps):
    model, _, _, rng = make_system(n=4, l=2, d1=True, seed=3)
    u = coloured_input(rng, 300, 2)
    y = model.simulate(u, x0=0.1 * rng.standard_normal(4))
    yp = model.predict(u, y, steps=steps)
    w = model.observer_window()
    assert w == 2
    assert np.all(np.isnan(yp[: w + steps - 1]))
    np.testing.assert_allclose(yp[w + steps - 1:], y[w + steps - 1:], atol=1e-9)
    # and it uses the measured outputs: a perturbed y(t-steps) changes ŷ(t)
    y2 = y.copy()
    y2[100] += 0.5
    assert np.abs(model.predict(u, y2, steps=steps)[100 + steps] - yp[100 + steps]).max() > 1e-4


def test_predict_kalman_gain_one_step():
    rng = np.random.default_rng(4)
    A = np.array([[0.67, 0.67, 0, 0], [-0.67, 0.67, 0, 0], [0, 0, -0.67, -0.67],
                  [0, 0, 0.67, -0.67]])  # four-state MIMO test system
    B = np.array([[0.6598, -0.5256], [1.9698, 0.4845], [4.3171, -0.4879], [-2.6436, -0.3416]])
    K = np.array([[-0.6968, -0.1474], [0.1722, 0.5646], [0.6484, -0.4660], [-0.9400, 0.1032]])
    C = np.array([[-0.3749, 0.0751, -0.5225, 0.5830], [-0.8977, 0.7543, 0.1159, 0.0982]])
    m = HammersteinModel(A, B, C, np.zeros((2, 2)), K=K)
    u = rng.standard_normal((200, 2))
    y = rng.standard_normal((200, 2))
    x = np.zeros(4)
    ref = []
    for k in range(200):  # innovation-form predictor, written out
        yh = C @ x
        ref.append(yh)
        x = A @ x + B @ u[k] + K @ (y[k] - yh)
    np.testing.assert_allclose(m.predict(u, y), np.array(ref), atol=1e-12)
    # noise-free data from the model itself (x0 = 0): every k-step prediction is exact
    y0 = m.simulate(u)
    for steps in (1, 4):
        yp = m.predict(u, y0, steps=steps)
        assert np.all(np.isnan(yp[: steps - 1]))
        np.testing.assert_allclose(yp[steps - 1:], y0[steps - 1:], atol=1e-10)


def test_estimate_x0_exact():
    model, _, _, rng = make_system(n=3, l=2, feedback=True, seed=5)
    u = coloured_input(rng, 200, 2)
    x0 = np.array([0.3, -0.2, 0.1])
    y = model.simulate(u, x0=x0)
    np.testing.assert_allclose(model.estimate_x0(u, y), x0, atol=1e-9)
    lin = HammersteinModel(model.A, model.M1, model.C, model.N1, input_basis=model.input_basis)
    np.testing.assert_allclose(lin.estimate_x0(u, lin.simulate(u, x0=x0)), x0, atol=1e-9)


@pytest.mark.parametrize("kind,literal", [("fourier", False), ("halfcos", False),
                                          ("fourier", True)])
def test_nonlinearities_exact_reconstruction(kind, literal):
    # rank-1 SVD (Bai 1998) of each block recovers the curves up to scale (1e-6 required)
    model, w, p, _ = make_system(d1=True, seed=6, kind=kind, literal=literal)
    lit = 1 if literal else 0
    cur = model.nonlinearities(n_grid=150)
    assert len(cur["inputs"]) == 2 and len(cur["feedback"]) == 2
    ib, fb = model.input_basis, model.feedback_basis
    for j, c in enumerate(cur["inputs"]):
        x = (c["x"] - model.u_offset[j])[:, None]
        phi = fourier_features(x, ib.lo[j:j + 1], ib.hi[j:j + 1], ib.harmonics, kind)
        cols = ib.channel_columns(j)
        s_true = (phi - ib.means_[cols][lit:]) @ w[j]  # centred Φ_c
        theta = np.vstack([model.M1, model.N1])[:, cols][:, lit:]
        np.testing.assert_allclose(np.outer(c["direction"], c["coefficients"]), theta,
                                   atol=1e-14)
        assert curve_error(c["curve"], s_true) < 1e-10
        assert c["sigma_ratio"] < 1e-12
        assert abs(np.linalg.norm(c["coefficients"]) - 1) < 1e-12
        assert c["direction"].shape == (3 + 2,)
        lo_d, hi_d = c["data_range"]
        assert lo_d == pytest.approx(ib.data_lo_[j] + model.u_offset[j])
        assert c["x"][0] < lo_d < hi_d < c["x"][-1]
    for j, c in enumerate(cur["feedback"]):
        x = (c["x"] - model.y_offset[j])[:, None]
        phi = fourier_features(x, fb.lo[j:j + 1], fb.hi[j:j + 1], fb.harmonics, kind)
        s = phi @ p[j]
        reg = np.column_stack([np.ones(len(s)), x[:, 0]])
        s_true = s - reg @ np.linalg.lstsq(reg, s, rcond=None)[0]  # affine part removed (deflation)
        assert curve_error(c["curve"], s_true) < 1e-10
        assert c["sigma_ratio"] < 1e-12


def test_nonlinearities_sign_and_scale_normalisation():
    # ‖k‖ = 1 and slope at x_m positive; direction absorbs the scale
    u = np.linspace(-1, 1, 200)[:, None]
    ib = FourierBasis.from_limits([-1.3], [1.3], 2).fit(u)
    k = np.array([0.1, -2.0, 0.0, 0.3])  # slope ∝ -2·(π/x_d) + 0.3·(2π/x_d) < 0
    m = HammersteinModel([[0.5]], [3.0 * k], [[1.0]], [[0.0] * 4], input_basis=ib)
    c = m.nonlinearities()["inputs"][0]
    np.testing.assert_allclose(c["coefficients"], -k / np.linalg.norm(k), atol=1e-14)
    np.testing.assert_allclose(c["direction"], [-3.0 * np.linalg.norm(k), 0.0], atol=1e-13)
    slope = np.gradient(c["curve"], c["x"])[100]
    assert slope > 0


def test_nonlinearities_gain_normalisation():
    # gain normalisation instead: ŝ(x_ref) - ŝ(x_m) = x_ref - x_m, and direction·kᵀ still equals Θ_j
    model, _, _, _ = make_system(d1=True, seed=21)
    x_ref = model.u_offset + np.array([0.5, -0.7])
    cur = model.nonlinearities(x_ref=x_ref)["inputs"]
    ib = model.input_basis
    for j, c in enumerate(cur):
        lo, hi = ib.lo[j:j + 1], ib.hi[j:j + 1]
        pts = fourier_features(np.array([[x_ref[j] - model.u_offset[j]], [0.0]]), lo, hi, 3)
        assert (pts[0] - pts[1]) @ c["coefficients"] == pytest.approx(x_ref[j]
                                                                      - model.u_offset[j])
        theta = np.vstack([model.M1, model.N1])[:, ib.channel_columns(j)]
        np.testing.assert_allclose(np.outer(c["direction"], c["coefficients"]), theta,
                                   atol=1e-14)
    with pytest.raises(InputError, match="x_ref"):
        model.nonlinearities(x_ref=[5.0, 0.0])


def test_sigma_ratio_flags_wrong_structure():
    u = np.linspace(-1, 1, 200)[:, None]
    ib = FourierBasis.from_limits([-1.3], [1.3], 2).fit(u)
    M = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])  # block of rank 2: not one direction
    m = HammersteinModel(np.diag([0.5, 0.4]), M, np.eye(2), np.zeros((2, 4)), input_basis=ib)
    assert m.nonlinearities()["inputs"][0]["sigma_ratio"] == pytest.approx(1.0)


def test_similarity_invariance():
    model, _, _, rng = make_system(n=4, d1=True, seed=7)
    S = rng.standard_normal((4, 4)) + 3 * np.eye(4)
    m2 = model.similarity_transform(S)
    assert eigenvalue_error(m2.eigenvalues(), model.eigenvalues()) < 1e-12
    assert markov_error(model, m2, k=20) < 1e-12
    c1, c2 = model.nonlinearities(), m2.nonlinearities()
    for part in ("inputs", "feedback"):
        for a, b in zip(c1[part], c2[part], strict=True):
            np.testing.assert_allclose(a["curve"], b["curve"], atol=1e-10)
    u = coloured_input(rng, 300, 2)
    np.testing.assert_allclose(m2.simulate(u), model.simulate(u), atol=1e-11)


def test_save_load_round_trip(tmp_path):
    for kw in ({}, {"kind": "halfcos"}, {"literal": True}, {"feedback": False}):
        model, _, _, rng = make_system(seed=8, **kw)
        model.provenance = {"method": "test", "order": 3}
        model.units = {"u0": "rad"}
        p = tmp_path / "m.json"
        model.save(p)
        d = json.loads(p.read_text())
        assert d["format_version"] == 2 and d["type"] == "HammersteinModel"
        assert "schema_version" not in d
        m2 = load_model(p)
        assert m2.to_dict() == model.to_dict()
        u = coloured_input(rng, 300, 2)
        np.testing.assert_array_equal(m2.simulate(u), model.simulate(u))


def test_load_rejects_bad_files(tmp_path):
    model, _, _, _ = make_system(feedback=False)
    d = model.to_dict()
    p = tmp_path / "m.json"
    p.write_text(json.dumps({**d, "format_version": 99}))
    with pytest.raises(InputError, match="format_version 99"):
        load_model(p)
    legacy = {k: v for k, v in d.items() if k != "format_version"}
    p.write_text(json.dumps({**legacy, "schema_version": 99}))  # release 0.1.0 layout
    with pytest.raises(InputError, match="schema_version 99"):
        load_model(p)
    p.write_text(json.dumps({**legacy, "schema_version": 1}))
    assert load_model(p).to_dict() == d
    p.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_model(p)
    with pytest.raises(InputError, match="no model file"):
        load_model(tmp_path / "missing.json")
    bad = {k: v for k, v in d.items() if k != "A"}
    with pytest.raises(InputError, match="'A'"):
        HammersteinModel.from_dict(bad)


def test_to_mat(tmp_path):
    model, _, _, _ = make_system(seed=9)
    p = tmp_path / "m.mat"
    model.to_mat(p)
    d = loadmat(p)
    np.testing.assert_array_equal(d["A"], model.A)
    np.testing.assert_array_equal(d["B"], model.M)
    np.testing.assert_array_equal(d["D"], model.N)
    assert float(d["Ts"][0, 0]) == 0.1
    assert d["InputName"].size == model.n_lifted
    assert str(d["InputName"].ravel()[0][0]) == "u0_cos1"
    m2 = HammersteinModel.from_dict(json.loads(str(d["model_json"][0])))
    assert m2.to_dict() == model.to_dict()
    assert "feedback_basis" in d and "input_basis" in d


def test_to_scipy_and_to_control_warn_for_hammerstein():
    model, _, _, _ = make_system(seed=10)
    with pytest.warns(UserWarning, match="linear part"):
        ss = model.to_scipy()
    assert ss.B.shape == (3, model.n_lifted) and ss.dt == 0.1


def test_to_control():
    control = pytest.importorskip("control")
    model, _, _, _ = make_system(seed=11)
    with pytest.warns(UserWarning, match="linear part"):
        sys_ = model.to_control()
    assert isinstance(sys_, control.StateSpace) and sys_.dt == 0.1
    assert eigenvalue_error(sys_.poles(), model.eigenvalues()) < 1e-12
    assert sys_.input_labels[0] == "u0_cos1"
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # the linearisation is complete: no warning
        lin = model.to_control(linearize_at=[0.1, 0.2])
    assert lin.input_labels == ["u0", "u1"] and lin.ninputs == 2 and lin.dt == 0.1
    np.testing.assert_allclose(lin.B, model.linearize([0.1, 0.2])[1], rtol=1e-15)


def test_to_control_missing_names_the_install(monkeypatch):
    model, _, _, _ = make_system(feedback=False, seed=12)
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match="pip install control"):
        model.to_control()


def test_stability_warning_and_divergence_guard():
    with pytest.warns(StabilityWarning, match="unstable"):
        HammersteinModel([[1.1]], [[1.0]], [[1.0]], [[0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        m = HammersteinModel([[1.1]], [[1.0]], [[1.0]], [[0.0]], known_unstable=True)
    assert not m.is_stable and m.spectral_radius == pytest.approx(1.1)
    u = np.ones((60, 1))
    # y(k) = (1.1^k - 1)/0.1 first exceeds 10 at k = 8 (y(8) = 11.44)
    with pytest.warns(DivergenceWarning, match="sample 8"):
        y = m.simulate(u, divergence_limit=10.0)
    np.testing.assert_allclose(y[:8, 0], (1.1 ** np.arange(8) - 1) / 0.1, rtol=1e-12)
    assert np.all(np.isnan(y[8:]))


def test_feedback_model_divergence_default_limit():
    # an unstable model with feedback: the default guard is 5 (hi - lo) around the centre
    u = np.linspace(-1, 1, 100)[:, None]
    ib = FourierBasis.from_limits([-1.3], [1.3], 1).fit(u)
    fb = FeedbackBasis.from_limits([-1.0], [1.0], 1).fit(u)
    m = HammersteinModel([[1.2]], [[1.0, 0.0, 0.0, 0.0]], [[1.0]], [[0.0] * 4],
                         input_basis=ib, feedback_basis=fb, known_unstable=True)
    with pytest.warns(DivergenceWarning), pytest.warns(RangeWarning):
        y = m.simulate(np.full((200, 1), 0.6))
    first_nan = int(np.flatnonzero(np.isnan(y[:, 0]))[0])
    assert np.abs(y[first_nan - 1, 0]) <= 10.0 and first_nan < 200


def test_algebraic_loop_solved_by_fixed_point():
    # N2 != 0: y(k) must satisfy y = Cx + N1 ξ + N2 ζ⊥(y) at every step
    model, _, _, rng = make_system(seed=13)
    N = model.N.copy()
    N[:, model._r1:] = 0.02 * rng.standard_normal((2, model.N2.shape[1]))
    m = HammersteinModel(model.A, model.M, model.C, N, input_basis=model.input_basis,
                         feedback_basis=model.feedback_basis)
    u = coloured_input(rng, 200, 2)
    y, x = m.simulate(u, return_states=True)
    xi = m._xi(u)
    z = m.feedback_basis.transform(y)
    np.testing.assert_allclose(y, x @ m.C.T + xi @ m.N1.T + z @ m.N2.T, atol=1e-11)
    np.testing.assert_allclose(x[1:], x[:-1] @ m.A.T + xi[:-1] @ m.M1.T + z[:-1] @ m.M2.T,
                               atol=1e-12)
    with pytest.raises(InputError, match="N2 = 0"):
        m.predict(u, y)


def test_plot_nonlinearities_agg():
    model, _, _, _ = make_system(seed=14)
    fig = model.plot_nonlinearities()
    assert len(fig.axes) == 4
    lin = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    assert lin.nonlinearities() == {"inputs": [], "feedback": []}
    with pytest.raises(InputError, match="linear model"):
        lin.plot_nonlinearities()


def test_bad_inputs():
    model, _, _, _ = make_system(seed=15)
    with pytest.raises(InputError, match="NaN"):
        model.simulate(np.full((5, 2), np.nan))
    with pytest.raises(InputError, match="2 columns"):
        model.simulate(np.zeros((5, 3)))
    with pytest.raises(InputError, match="same number of samples"):
        model.predict(np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(InputError, match="steps"):
        model.predict(np.zeros((5, 2)), np.zeros((5, 2)), steps=0)
    with pytest.raises(InputError, match="x0"):
        model.simulate(np.zeros((5, 2)), x0=np.zeros(2))
    with pytest.raises(InputError, match="square"):
        HammersteinModel(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((1, 1)))
    with pytest.raises(InputError, match="shape"):
        HammersteinModel(np.eye(2) * 0.5, np.zeros((3, 1)), np.zeros((1, 2)), np.zeros((1, 1)))
    with pytest.raises(InputError, match="columns"):
        HammersteinModel(model.A, model.M[:, :-1], model.C, model.N[:, :-1],
                         input_basis=model.input_basis, feedback_basis=model.feedback_basis)
    with pytest.raises(InputError, match="not fitted"):
        HammersteinModel([[0.5]], np.zeros((1, 4)), [[1.0]], np.zeros((1, 4)),
                         input_basis=FourierBasis([-1.0], [1.0], 2))
    with pytest.raises(InputError, match="NaN"):
        HammersteinModel([[np.nan]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(InputError, match="dt"):
        HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0)
    with pytest.raises(InputError, match="JSON"):
        HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], provenance={"f": object()})
    with pytest.raises(InputError, match="observable"):
        HammersteinModel(np.diag([0.5, 0.4]), np.ones((2, 1)), [[1.0, 0.0]],
                         [[0.0]]).predict(np.zeros((5, 1)), np.zeros((5, 1)))


def test_x0_least_squares_chunked_equals_dense():
    from auvsid.model import x0_least_squares

    rng = np.random.default_rng(16)
    A = np.diag([0.999, -0.99, 0.5]) + 0.01 * rng.standard_normal((3, 3))
    C = rng.standard_normal((2, 3))
    resid = rng.standard_normal((5000, 2))
    gam = np.array([C @ np.linalg.matrix_power(A, k) for k in range(5000)]).reshape(-1, 3)
    dense = np.linalg.lstsq(gam, resid.reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(x0_least_squares(A, C, resid, chunk=333), dense, rtol=1e-9,
                               atol=1e-12)


def test_lifted_inputs_and_deattenuation():
    model, _, _, rng = make_system(seed=17)
    u = coloured_input(rng, 100, 2)
    y = model.simulate(u)
    e = model.lifted_inputs(u, y)
    np.testing.assert_array_equal(
        e, np.hstack([model.input_basis.transform(u - model.u_offset),
                      model.feedback_basis.transform(y - model.y_offset)]))
    with pytest.raises(InputError, match="y is required"):
        model.lifted_inputs(u)
    m2 = model.deattenuate_inputs(0.1)
    rho = model.input_basis.attenuation(0.1)  # M1 = M̂1 diag(ρ)
    np.testing.assert_allclose(m2.M1, model.M1 * rho, rtol=1e-15)
    np.testing.assert_array_equal(m2.M2, model.M2)
    assert m2.provenance["deattenuated_input_noise_std"] == [0.1, 0.1]


def test_provenance_json_safe(tmp_path):
    m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]],
                         provenance={"sv": np.array([1.0, np.inf]), "n": np.int64(3),
                                     "ratio": float("nan")})
    assert m.provenance == {"sv": [1.0, "inf"], "n": 3, "ratio": "nan"}
    m.provenance["selection"] = {"score": np.float64(np.nan), "orders": np.arange(2)}
    m.save(tmp_path / "m.json")  # mutated after construction: still serialised safely
    assert load_model(tmp_path / "m.json").provenance == {
        "sv": [1.0, "inf"], "n": 3, "ratio": "nan", "selection": {"score": "nan",
                                                                  "orders": [0, 1]}}


def test_channel_rescaling_leaves_features_and_curves_unchanged():
    # invariance: u' = s u with the range scaled by s gives the same ξ, hence the same model
    rng = np.random.default_rng(18)
    u = coloured_input(rng, 500, 2)
    s = np.array([10.0, 0.01])
    b1 = FourierBasis.from_limits([-1.3, -1.3], [1.3, 1.3], 3).fit(u)
    b2 = FourierBasis.from_limits(-1.3 * s, 1.3 * s, 3).fit(u * s)
    np.testing.assert_allclose(b2.transform(u * s), b1.transform(u), atol=1e-12)
    model, _, _, _ = make_system(seed=18, feedback=False)
    m2 = HammersteinModel(model.A, model.M, model.C, model.N, input_basis=b2)
    m1 = HammersteinModel(model.A, model.M, model.C, model.N, input_basis=b1)
    np.testing.assert_allclose(m2.simulate(u * s), m1.simulate(u), atol=1e-12)
    c1, c2 = m1.nonlinearities(50)["inputs"], m2.nonlinearities(50)["inputs"]
    for a, b, sj in zip(c1, c2, s, strict=True):
        np.testing.assert_allclose(b["curve"], a["curve"], atol=1e-12)
        np.testing.assert_allclose(b["x"], a["x"] * sj, rtol=1e-12)


def test_jacobians_match_finite_differences():
    model, _, _, rng = make_system(seed=19)
    u0 = np.array([0.2, -0.3])
    y0 = np.array([0.4, -0.2])
    h = 1e-6
    Ju = model.input_jacobian(u0)
    Jy = model.feedback_jacobian(y0)
    for j in range(2):
        du = np.zeros(2)
        du[j] = h
        fd_u = (model.lifted_inputs((u0 + du)[None], y0[None])[0]
                - model.lifted_inputs((u0 - du)[None], y0[None])[0])[: model._r1] / (2 * h)
        np.testing.assert_allclose(Ju[:, j], fd_u, atol=1e-7)
        fd_y = (model.lifted_inputs(u0[None], (y0 + du)[None])[0]
                - model.lifted_inputs(u0[None], (y0 - du)[None])[0])[model._r1:] / (2 * h)
        np.testing.assert_allclose(Jy[:, j], fd_y, atol=1e-7)


def test_linearize_matches_small_signal_simulation():
    # δx+ = (A + M2 J_y C) δx + (M1 J_u + M2 J_y N1 J_u) δu: compare with the nonlinear
    # free run from the equilibrium under a small input step ε δu (error O(ε²))
    model, _, _, rng = make_system(seed=20, d1=True)
    u0 = np.array([0.3, -0.2])
    x_star, y_star = model.operating_point(u0)
    n_steps = 80
    y_eq = model.simulate(np.tile(u0, (n_steps, 1)), x0=x_star)
    np.testing.assert_allclose(y_eq, np.tile(y_star, (n_steps, 1)), atol=1e-11)
    du = coloured_input(rng, n_steps, 2)
    eps = 1e-5
    dy = (model.simulate(u0 + eps * du, x0=x_star) - y_star) / eps
    A, B, C, D = model.linearize(u0)
    _, dy_lin, _ = signal.dlsim((A, B, C, D, 1.0), du)
    assert np.abs(dy).max() > 1e-2
    np.testing.assert_allclose(dy, dy_lin, atol=1e-4 * np.abs(dy).max())
    ss = model.to_scipy(linearize_at=u0)
    np.testing.assert_array_equal(ss.A, A)
    assert ss.B.shape == (3, 2)


def test_simulate_clipped_feedback_equals_independent_loop():
    # outputs leaving the feedback range: the kernel clips exactly like FeedbackBasis
    model, _, _, rng = make_system(seed=22)
    big = HammersteinModel(model.A, model.M * np.r_[np.full(model._r1, 8.0),
                                                    np.ones(model.M2.shape[1])],
                           model.C, model.N, input_basis=model.input_basis,
                           feedback_basis=model.feedback_basis)
    u = coloured_input(rng, 300, 2)
    with pytest.warns(RangeWarning, match="clipped"):
        y = big.simulate(u)
    fb = big.feedback_basis
    assert np.mean((y - big.y_offset < fb.lo) | (y - big.y_offset > fb.hi)) > 0.05
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RangeWarning)
        np.testing.assert_allclose(y, reference_simulation(big, u), atol=1e-11)


def test_plot_into_given_axes():
    from matplotlib.figure import Figure

    model, _, _, _ = make_system(seed=23, feedback=False)
    fig = Figure()
    axes = fig.subplots(1, 2)
    assert model.plot_nonlinearities(ax=axes) is fig
    assert len(axes[0].lines) == 1
    with pytest.raises(InputError, match="2 axes"):
        model.plot_nonlinearities(ax=axes[:1])
