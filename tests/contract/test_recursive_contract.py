"""River-style contract checks over every recursive estimator (river's ``check_learn_one``,
``check_learn_many_matches_learn_one``, ``check_bounded_memory_growth``, ``check_pickling``,
``check_clone_is_idempotent``, ``check_get_params_matches_signature``).

The registry-wide part runs over :func:`auvsid.registry.recursive_estimators` (every
recursive estimator of the package, ``LiftedRLS`` and ``FinEffectivenessRLS`` included):
update_block equals a loop of update, a bad sample is rejected with the state unchanged, the
state does not grow with the samples, reset returns to the start.  Forgetting 1 equals
batch is held per estimator by ``tests/test_recursive.py::test_forgetting_one_equals_batch_eiv``
(PM-EIV), ``tests/test_recursive_kernels.py`` (every kernel),
``tests/test_auv_recursive.py::test_rls_at_forgetting_one_equals_batch`` (LiftedRLS) and
``test_fin_effectiveness_at_forgetting_one_equals_batch_regularised_ls`` in the same file
(FinEffectivenessRLS)."""

from __future__ import annotations

import inspect
import pickle
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from auvsid._validation import InputError  # noqa: E402
from auvsid.recursive import PMEIV, RPBSID, RecursivePOMOESP, clone  # noqa: E402
from auvsid.registry import recursive_estimators  # noqa: E402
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


# ------------------------------------------------------------------ every registered estimator


REGISTRY = {c.__name__: c for c in recursive_estimators()}


@pytest.fixture(scope="module")
def auv_data():
    from auvsid.auv import AUVLifted
    from auvsid.experiments.records import remus_record

    rec = remus_record(seed=2, duration=260.0)
    m = AUVLifted(siv=False).fit(rec.u[:2000], rec.y[:2000], dt=rec.dt).model_
    return rec, m


def _started(name, data, auv_data):
    """(estimator after its warm start, U, Y of the stream) for a registry entry."""
    if name in ("PMEIV", "RecursivePOMOESP", "RPBSID"):
        u, y = data
        kw = dict(order=3, horizon=3, past=5, forgetting=0.98)
        return REGISTRY[name](**kw).initialize(u[:400], y[:400]), u[400:900], y[400:900]
    rec, m = auv_data
    if name == "LiftedRLS":
        from auvsid.auv import LiftedRLS

        est = LiftedRLS(forgetting=0.995).initialize(rec.u[:2000], rec.y[:2000], dt=rec.dt)
        return est, rec.u[2000:2400], rec.y[2000:2400]
    from auvsid.auv import FinEffectivenessRLS

    est = FinEffectivenessRLS(m, forgetting=0.99).update_block(rec.u[:2000], rec.y[:2000])
    return est, rec.u[2000:2400], rec.y[2000:2400]


def _state(est):
    d = {k: v for k, v in vars(est).items() if isinstance(v, np.ndarray)}
    for k in ("theta_", "effectiveness_"):
        if hasattr(est, k):
            d[k] = getattr(est, k)
    if hasattr(est, "_st") and est._st is not None:
        d["_st"] = pickle.dumps(est._st)
    return d


def _equal(a, b):
    return set(a) == set(b) and all(
        (a[k] == b[k]) if isinstance(a[k], bytes) else np.array_equal(a[k], b[k]) for k in a)


NAMES = sorted(REGISTRY)


def test_registry_lists_every_recursive_estimator():
    assert {"PMEIV", "RecursivePOMOESP", "RPBSID", "LiftedRLS", "FinEffectivenessRLS"} <= set(
        NAMES)
    for name, cls in REGISTRY.items():
        for meth in ("update", "update_block", "partial_fit", "reset"):
            assert callable(getattr(cls, meth)), (name, meth)


def test_every_registered_estimator_has_a_contract_case():
    """A recursive estimator added to the package must be given a case in _started."""
    known = {"PMEIV", "RecursivePOMOESP", "RPBSID", "LiftedRLS", "FinEffectivenessRLS"}
    assert set(NAMES) <= known, set(NAMES) - known


@pytest.mark.parametrize("name", NAMES)
def test_update_block_equals_loop_every_estimator(name, data, auv_data):
    a, U, Y = _started(name, data, auv_data)
    b, _, _ = _started(name, data, auv_data)
    a.update_block(U, Y)
    seen = []
    for k in range(U.shape[0]):
        assert b.update(U[k], Y[k], callback=lambda e: seen.append(e.n_samples_seen_)) is None
    assert len(seen) == U.shape[0] and seen == sorted(seen)
    assert a.n_samples_seen_ == b.n_samples_seen_
    assert _equal(_state(a), _state(b))


@pytest.mark.parametrize("name", NAMES)
def test_bad_sample_rejected_state_unchanged_every_estimator(name, data, auv_data):
    est, U, Y = _started(name, data, auv_data)
    est.update_block(U[:50], Y[:50])
    before, n = _state(est), est.n_samples_seen_
    bad = Y[50].copy()
    bad[0] = np.nan
    with pytest.raises(InputError):
        est.update(U[50], bad)
    Yb = Y[50:60].copy()
    Yb[4, -1] = np.inf
    with pytest.raises(InputError):
        est.update_block(U[50:60], Yb)
    with pytest.raises(InputError):
        est.update(U[50, :-1], Y[50])
    assert est.n_samples_seen_ == n and _equal(_state(est), before)


@pytest.mark.parametrize("name", NAMES)
def test_state_does_not_grow_every_estimator(name, data, auv_data):
    est, U, Y = _started(name, data, auv_data)
    est.update_block(U[:100], Y[:100])
    size = len(pickle.dumps(est))
    est.update_block(U[100:], Y[100:])
    assert len(pickle.dumps(est)) - size <= 64  # counters may widen: O(1) memory


@pytest.mark.parametrize("name", NAMES)
def test_reset_returns_to_the_start_every_estimator(name, data, auv_data):
    est, U, Y = _started(name, data, auv_data)
    if name == "FinEffectivenessRLS":  # its start is the model itself: alpha = 1, at rest
        fresh = REGISTRY[name](auv_data[1], forgetting=0.99)
    else:
        fresh, _, _ = _started(name, data, auv_data)
    est.update_block(U, Y)
    assert est.reset() is est
    assert est.n_samples_seen_ == fresh.n_samples_seen_
    assert _equal(_state(est), _state(fresh))
