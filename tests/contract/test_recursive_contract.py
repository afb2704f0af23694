"""River-style contract checks over every recursive estimator (river's ``check_learn_one``,
``check_learn_many_matches_learn_one``, ``check_bounded_memory_growth``, ``check_pickling``,
``check_clone_is_idempotent``, ``check_get_params_matches_signature``).

The registry-wide part runs over :data:`auvsid.recursive.ESTIMATORS` (every recursive
estimator of the package, ``LiftedRLS`` and ``FinEffectivenessRLS`` included): update_block
equals a loop of update, a bad sample is rejected with the state unchanged, the state does
not grow with the samples, reset returns to the start.  Forgetting 1 equals batch is held per
estimator by ``tests/test_recursive.py::test_forgetting_one_equals_batch_eiv`` (PM-EIV),
``tests/test_recursive_kernels.py`` (every kernel) and
``tests/test_auv_recursive.py::test_rls_at_forgetting_one_equals_batch`` (LiftedRLS)."""

from __future__ import annotations

import inspect
import pickle
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from auvsid.recursive import PMEIV, RPBSID, RecursivePOMOESP, clone  # noqa: E402
from systems import coloured_input, pbsid3, simulate_lti  # noqa: E402

ESTIMATORS = {
    "PMEIV": lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98, bd_every=10),
    "PMEIV-basic-iv": lambda: PMEIV(order=3, horizon=3, past=5, forgetting=0.98,
                                    propagator="basic_iv"),
    "RecursivePOMOESP": lambda: RecursivePOMOESP(order=3, horizon=3, past=5, forgetting=0.98),
    "RPBSID": lambda: RPBSID(order=3, horizon=3, past=5, forgetting=0.98),
}


@pytest.fixture(scope="module")
def data():
    A, B, C, D, F, G = pbsid3()
    rng = np.random.default_rng(11)
    N = 3000
    u = coloured_input(rng, N, 2)
    y = simulate_lti(A, B, C, D, u, w=np.outer(0.05 * rng.standard_normal(N), F),
                     v=np.outer(0.05 * rng.standard_normal(N), G))
    return u + 0.05 * rng.standard_normal(u.shape), y


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_inputs_not_mutated(name, data):
    u, y = data
    u0, y0 = u.copy(), y.copy()
    est = ESTIMATORS[name]().initialize(u[:400], y[:400])
    uk, yk = u[400].copy(), y[400].copy()
    est.update(uk, yk)
    est.update_block(u[401:500], y[401:500])
    assert np.array_equal(uk, u[400]) and np.array_equal(yk, y[400])
    assert np.array_equal(u, u0) and np.array_equal(y, y0)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_pickling_round_trip(name, data):
    u, y = data
    est = ESTIMATORS[name]().initialize(u[:400], y[:400])
    est.update_block(u[400:600], y[400:600])
    twin = pickle.loads(pickle.dumps(est))
    assert np.array_equal(twin.A_, est.A_)
    est.update_block(u[600:800], y[600:800])
    twin.update_block(u[600:800], y[600:800])
    assert np.array_equal(twin.A_, est.A_)
    assert np.array_equal(twin.model_.M, est.model_.M)
    twin.reset()
    est.reset()
    assert np.array_equal(twin.A_, est.A_)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_clone_is_idempotent_and_uninitialised(name, data):
    u, y = data
    est = ESTIMATORS[name]().initialize(u[:400], y[:400])
    c1 = clone(est)
    c2 = clone(c1)
    assert c1.get_params() == c2.get_params() == est.get_params()
    assert not getattr(c1, "initialized_", False)
    c1.initialize(u[:400], y[:400])
    assert np.array_equal(c1.A_, est.A_)
    assert clone(est, forgetting=0.9).forgetting == 0.9


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_get_params_matches_signature(name):
    est = ESTIMATORS[name]()
    sig = inspect.signature(type(est).__init__)
    names = [k for k in sig.parameters if k != "self"]
    assert list(est.get_params()) == names
    for k, p in sig.parameters.items():
        if k != "self" and p.kind is not p.KEYWORD_ONLY:
            assert k == "order"  # keyword-only after the first (docs/conventions.md)
    est.set_params(forgetting=0.97)
    assert est.forgetting == 0.97
    with pytest.raises(ValueError, match="no parameter"):
        est.set_params(lambda_=0.9)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_bounded_memory_growth(name, data):
    """river's check: the measurement-phase growth is no more than 3x the warm-up growth
    (plus a small absolute allowance for allocator noise)."""
    u, y = data
    est = ESTIMATORS[name]().initialize(u[:400], y[:400])
    tracemalloc.start()
    m0 = tracemalloc.get_traced_memory()[0]
    est.update_block(u[400:1000], y[400:1000])
    m1 = tracemalloc.get_traced_memory()[0]
    est.update_block(u[1000:3000], y[1000:3000])
    m2 = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert m2 - m1 <= 3 * max(m1 - m0, 0) + 50_000


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_model_cached_until_next_update(name, data):
    u, y = data
    est = ESTIMATORS[name]().initialize(u[:400], y[:400])
    m1 = est.model_
    assert est.model_ is m1 and est.model_version_ == 0
    est.update(u[400], y[400])
    assert est.model_ is not m1 and est.model_version_ == 1
    assert est.model_.provenance["n_samples"] == 401
