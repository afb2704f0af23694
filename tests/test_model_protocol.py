"""The model protocol and the one-kernel-per-formula layer under it.

- Kernels: the compiled kernels equal their NumPy/Python twins; a row, a block and a whole
  record of the basis are bit-identical; the basis equals the closed-form cos/sin of
  docs/theory/hammerstein.md computed independently; de-attenuation, deflation and the JSON
  helper behave as stated.
- Protocol: HammersteinModel and AUVLiftedModel are siblings implementing ``Model``; the free
  functions equal the methods; a loop of ``step`` reproduces ``simulate``.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from scipy.io import loadmat

import auvsid
from auvsid._numba import HAVE_NUMBA, python_version
from auvsid._validation import InputError
from auvsid.basis import deattenuate as basis_deattenuate
from auvsid.basis import fourier_features
from auvsid.kernels import basis as kb
from auvsid.kernels.freerun import Guard, hammerstein_free_run, linear_states
from auvsid.kernels.jsonable import jsonable
from auvsid.model import (
    HammersteinModel,
    LiftedLinearPart,
    Model,
    Response,
    estimate_x0,
    load_model,
    model_from_dict,
    predict,
    register_model_type,
    simulate,
)
from test_model import coloured_input, make_system

RNG = np.random.default_rng(20240611)
LO, HI = np.array([-1.3, -0.2, 2.0]), np.array([1.3, 0.7, 5.0])


def _closed_form(x, lo, hi, harmonics, halfcos, constant):
    """The basis written out per column with math.cos/math.sin (an independent route)."""
    rows = []
    for xi in x:
        row = []
        for j, v in enumerate(xi):
            if constant:
                row.append(1.0)
            if halfcos:
                row += [math.cos(k * math.pi * (v - lo[j]) / (hi[j] - lo[j]))
                        for k in range(1, 2 * harmonics + 1)]
            else:
                t = math.pi * (v - 0.5 * (hi[j] + lo[j])) / (0.5 * (hi[j] - lo[j]))
                for k in range(1, harmonics + 1):
                    row += [math.cos(k * t), math.sin(k * t)]
        rows.append(row)
    return np.array(rows)


# ----------------------------------------------------------------------------- kernels


@pytest.mark.parametrize("halfcos,constant", [(False, False), (True, False), (False, True)])
def test_basis_kernel_rows_blocks_twin_and_closed_form(halfcos, constant):
    x = RNG.uniform(LO, HI, (257, 3))
    kind = "halfcos" if halfcos else "fourier"
    block = fourier_features(x, LO, HI, 3, kind, constant)
    q = kb.n_functions(3, constant)
    rows = np.empty_like(block)
    for i in range(x.shape[0]):  # one row at a time: bit-identical to the block
        kb.trig_row(x[i], LO, HI, 3, halfcos, constant, rows[i])
    np.testing.assert_array_equal(rows, block)
    twin = python_version(kb.trig_rows)(x, LO, HI, 3, halfcos, constant, np.empty_like(block))
    np.testing.assert_allclose(twin, block, rtol=0, atol=1e-15)
    np.testing.assert_allclose(block, _closed_form(x, LO, HI, 3, halfcos, constant),
                               rtol=0, atol=1e-13)
    assert block.shape == (257, 3 * q)


def test_deflation_kernel_and_feedback_row():
    y = RNG.uniform(LO - 0.5, HI + 0.5, (100, 3))  # some outside: clipped
    T = RNG.standard_normal((4, 12))
    fb = kb.FeedbackArgs(LO, HI, 2, False, False, T)
    yc = np.clip(y, LO, HI)
    want = _closed_form(yc, LO, HI, 2, False, False) - T[0] - yc @ T[1:]
    got = np.empty((100, 12))
    n_clip = 0
    for i in range(100):
        buf = np.empty(3)
        n_clip += kb.feedback_row(y[i], fb, buf, got[i])
        np.testing.assert_array_equal(buf, yc[i])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert n_clip == int(np.sum((y < LO) | (y > HI)))
    z = _closed_form(yc, LO, HI, 2, False, False)
    np.testing.assert_allclose(kb.deflate_rows(z.copy(), yc, T), want, rtol=0, atol=1e-12)
    twin = python_version(kb.deflate_rows)(z.copy(), yc, T)
    np.testing.assert_allclose(twin, kb.deflate_rows(z.copy(), yc, T), rtol=0, atol=1e-15)


def test_deattenuation_is_one_kernel():
    model, _, _, _ = make_system(seed=3)
    rho = model.input_basis.attenuation(0.1)
    assert rho.shape == (model.M1.shape[1],) and np.all((rho > 0) & (rho < 1))
    m2 = model.deattenuate_inputs(0.1)
    np.testing.assert_array_equal(m2.M1, basis_deattenuate(model.M1, rho))
    np.testing.assert_array_equal(m2.M2, model.M2)  # the deflated feedback part is kept
    np.testing.assert_array_equal(m2.N1, model.N1 * rho)
    with pytest.raises(InputError, match="coef must have shape"):
        basis_deattenuate(model.M, rho)


def test_free_run_kernel_twin_and_linear_states():
    model, _, _, rng = make_system(d1=True)
    u = coloured_input(rng, 300, 2)
    xi = model._xi(u)
    args = (model.A, model.C, np.ascontiguousarray(model.M2), np.ascontiguousarray(model.N2),
            0.1 * np.ones(3), xi @ model.M1.T, xi @ model.N1.T, model._fb_args(),
            Guard(np.zeros(2), np.full(2, np.inf)))
    Y, X, clipped, stop, x_end = hammerstein_free_run(*args)
    Yp, Xp, _, stop_p, x_end_p = python_version(hammerstein_free_run)(*args)
    assert stop == stop_p == -1
    np.testing.assert_allclose(Yp, Y, rtol=0, atol=1e-13)
    np.testing.assert_allclose(Xp, X, rtol=0, atol=1e-13)
    # x_end is the state after the last sample: one more step of the state equation
    z = np.empty(model.M2.shape[1])
    kb.feedback_row(Y[-1], model._fb_args(), np.empty(2), z)
    np.testing.assert_allclose(x_end, model.A @ X[-1] + args[5][-1] + model.M2 @ z,
                               rtol=0, atol=1e-14)
    d = rng.standard_normal((50, 2))
    B = rng.standard_normal((3, 2))
    Xl = linear_states(model.A, B, d)
    x = np.zeros(3)
    for k in range(50):
        np.testing.assert_allclose(Xl[k], x, rtol=0, atol=1e-14)
        x = model.A @ x + B @ d[k]


def test_numba_is_in_use_for_the_kernels():
    if not HAVE_NUMBA:
        pytest.skip("numba not installed: the kernels run as their Python twins")
    for fn in (kb.trig_rows, kb.trig_row, kb.deflate_rows, kb.feedback_row,
               hammerstein_free_run):
        assert python_version(fn) is not fn


def test_jsonable_policies():
    value = {"a": np.arange(2), 1: (np.float32(0.5), np.bool_(True)), "n": np.nan,
             "i": -np.inf, "p": np.int64(3)}
    assert jsonable(value) == {"a": [0, 1], "1": [0.5, True], "n": "nan", "i": "-inf",
                               "p": 3}
    assert jsonable(value, nonfinite="null")["n"] is None
    kept = jsonable(value, nonfinite="keep")
    assert math.isnan(kept["n"]) and kept["i"] == -math.inf
    with pytest.raises(TypeError, match="must hold only JSON types"):
        jsonable({"x": object()})
    assert jsonable({"x": 1j}, unknown="str") == {"x": "1j"}
    assert jsonable([1j], unknown="keep") == [1j]
    json.dumps(jsonable(value), allow_nan=False)  # plain JSON
    with pytest.raises(ValueError, match="nonfinite"):
        jsonable(1.0, nonfinite="zero")
    with pytest.raises(InputError, match="provenance must hold only JSON types"):
        HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], provenance={"f": object()})


# ----------------------------------------------------------------------------- protocol


def test_free_functions_equal_the_methods():
    model, _, _, rng = make_system(seed=5, d1=True)
    u = coloured_input(rng, 200, 2)
    x0 = 0.05 * rng.standard_normal(3)
    r = simulate(model, u, x0)
    assert isinstance(r, Response)
    y, x = model.simulate(u, x0=x0, return_states=True)
    np.testing.assert_array_equal(r.y, y)
    np.testing.assert_array_equal(r.x, x)
    np.testing.assert_allclose(r.t, 0.1 * np.arange(200), rtol=0, atol=1e-12)
    _, yy = r  # python-control style unpacking
    assert yy is r.y and r.outputs is r.y and r.states is r.x and r.diverged_at is None
    assert auvsid.simulate is simulate
    np.testing.assert_array_equal(predict(model, u, y, 3), model.predict(u, y, steps=3))
    np.testing.assert_allclose(estimate_x0(model, u, y), x0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("d1", [False, True])
def test_loop_of_step_reproduces_simulate(d1):
    model, _, _, rng = make_system(seed=6, d1=d1)
    if d1:  # a feedthrough of the feedback: the algebraic loop is solved in step too
        model.N[:, model._r1:] = 0.01 * rng.standard_normal(model.N2.shape)
    u = coloured_input(rng, 150, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        y, X = model.simulate(u, return_states=True)
        x = np.zeros(3)
        for k in range(150):
            np.testing.assert_allclose(x, X[k], rtol=0, atol=1e-12)
            x, yk = model.step(x, u[k])
            np.testing.assert_allclose(yk, y[k], rtol=0, atol=1e-12)


def test_both_model_classes_are_siblings_over_the_protocol():
    model, _, _, _ = make_system(seed=1)
    assert isinstance(model, Model) and isinstance(model, LiftedLinearPart)
    from auvsid.auv.model import AUVLiftedModel

    assert not issubclass(AUVLiftedModel, HammersteinModel)
    assert not issubclass(HammersteinModel, AUVLiftedModel)
    assert issubclass(AUVLiftedModel, LiftedLinearPart)
    with pytest.raises(InputError, match="not a model class"):
        register_model_type("Nothing", dict)


@pytest.fixture(scope="module")
def auv_model():
    from auvsid.model import load_model
    from test_model_compat import FIXTURES

    return load_model(FIXTURES / "auv_lifted.json"), np.load(FIXTURES / "auv_lifted.npz")


def test_auv_model_fully_implements_the_protocol(auv_model, tmp_path):
    m, ref = auv_model
    assert isinstance(m, Model)
    u = ref["u_sim"][:200]
    r = simulate(m, u)
    assert r.x.shape == (200, 11) and r.y.shape == (200, 6)
    np.testing.assert_array_equal(r.y, m.simulate(u))
    np.testing.assert_array_equal(r.x[:, :6], r.y)
    x = np.zeros(11)
    for k in range(200):  # a loop of step reproduces the free run and its states
        np.testing.assert_allclose(x, r.x[k], rtol=0, atol=1e-9)
        x, yk = m.step(x, u[k])
        np.testing.assert_allclose(yk, r.y[k], rtol=0, atol=1e-9)
    y = ref["y_meas"][:200]
    np.testing.assert_array_equal(estimate_x0(m, u, y), y[0])
    np.testing.assert_array_equal(predict(m, u, y, 2), m.predict(u, y, steps=2))
    m.to_mat(tmp_path / "m.mat")  # the exact model rides along as JSON: no warning
    mat = loadmat(tmp_path / "m.mat")
    back = model_from_dict(json.loads(str(mat["model_json"][0])))
    np.testing.assert_array_equal(back.simulate(u), r.y)
    np.testing.assert_array_equal(mat["A"], m.A)
    fig = m.plot_nonlinearities(n_grid=20)
    assert len(fig.axes) == sum(len(v) for v in m.nonlinearities(20).values())
    m.save(tmp_path / "m.json")
    assert json.loads((tmp_path / "m.json").read_text())["format_version"] == 2
    np.testing.assert_array_equal(load_model(tmp_path / "m.json").simulate(u), r.y)
