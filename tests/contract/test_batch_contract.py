"""Conventions every batch estimator keeps, checked over the package's registry.

The estimators come from :func:`auvsid.registry.batch_estimators` (every class a public
module exports with ``fit`` and no ``update``), not from a list written here: a newly
exported estimator is collected automatically and fails until it has a case in
:data:`CASES` (a small valid instance and the kind of data it takes).  The checks follow
scikit-learn's ``check_estimator`` (``check_get_params_invariance``, ``check_set_params``,
``check_estimators_overwrite_params``, ``check_fit_idempotent``,
``check_estimators_nan_inf``, ``check_param_validation``, ``check_estimators_pickle``,
``check_estimators_unfitted``): hyperparameters round-trip through ``get_params``,
``set_params``, clone and ``repr``; ``fit`` returns ``self`` and sets ``model_``; noise-free
data of a known system give its eigenvalues back (where the estimator's model class contains
that system); bad data and bad hyperparameters are refused with one-line errors raised by
the package, not by NumPy; the same data give the same model; the caller's arrays are not
modified.
"""

from __future__ import annotations

import pickle
import sys
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from auvsid import registry  # noqa: E402
from auvsid._params import ParameterError, satisfies, validate_params  # noqa: E402
from auvsid._validation import InputError  # noqa: E402
from systems import coloured_input, eig_error, pbsid3, simulate_lti  # noqa: E402

BATCH = registry.batch_estimators()


@dataclass(frozen=True)
class Case:
    """How the contract runs one estimator class."""

    make: Callable[[], object]
    #: "lti": the 3rd-order 2x2 system of ``systems.pbsid3``; "state": a 2-state system
    #: whose state is the output (C = I); "auv": a simulated REMUS 100 record (3 commands,
    #: 6 body velocities)
    data: str
    #: the true eigenvalues are what a noise-free fit must return (None: not applicable)
    truth: str | None
    why_no_truth: str = ""


def _cases():
    from auvsid.auv import AUVLifted, LiftedSubspace
    from auvsid.identify import (
        ARMAX,
        ARX,
        BJ,
        EIVMOESP,
        MOESP,
        NARX,
        OE,
        PBSID,
        PNLSS,
        StateRegression,
    )

    no_lti = ("the lifted AUV model is nonlinear in the measured outputs: no LTI system is "
              "its noise-free truth")
    return {
        MOESP: Case(lambda: MOESP(order=3, horizon=5), "lti", "lti"),
        EIVMOESP: Case(lambda: EIVMOESP(order=3, horizon=5), "lti", "lti"),
        PBSID: Case(lambda: PBSID(order=3, horizon=5, past=8), "lti", "lti"),
        StateRegression: Case(lambda: StateRegression(), "state", "state"),
        # the state is the output: a first-order linear ARX is the true structure
        NARX: Case(lambda: NARX(na=1, nb=1, nk=1, degree=1), "state", "state"),
        # y(k) = A2 y(k-1) + B2 u(k-1): a full-A MIMO ARX of orders (1, 1, 1)
        ARX: Case(lambda: ARX(na=1, nb=1, nk=1), "state", "state"),
        # MISO per output: y_i = [adj(qI - A2) B2]_i / det(qI - A2) u, the common denominator
        # of degree 2 (A of ARMAX, F_ij of OE and BJ), numerators of degree 1 after one delay;
        # the noise polynomials (C, D) are free on noise-free data and carry no eigenvalue
        ARMAX: Case(lambda: ARMAX(na=2, nb=2, nc=1, nk=1), "state", "state"),
        OE: Case(lambda: OE(nb=2, nf=2, nk=1), "state", "state"),
        BJ: Case(lambda: BJ(nb=2, nc=1, nd=1, nf=2, nk=1), "state", "state"),
        # a linear system is a PNLSS with E = F = 0: the eigenvalues of A are the truth
        PNLSS: Case(lambda: PNLSS(order=2, max_nfev=50), "state", "state"),
        AUVLifted: Case(lambda: AUVLifted(siv=False), "auv", None, no_lti),
        LiftedSubspace: Case(lambda: LiftedSubspace("po-moesp", order=6, horizon=2,
                                                    stable=True), "auv", None, no_lti),
    }


CASES = _cases()
IDS = [c.__name__ for c in BATCH]

#: A2, B2 of the full-state system (C = I, D = 0): eigenvalues 0.8 +- 0.1i
A_STATE = np.array([[0.9, 0.2], [-0.1, 0.7]])
B_STATE = np.array([[0.5, 0.0], [0.1, 0.3]])


def _case(cls) -> Case:
    if cls not in CASES:
        pytest.fail(f"{cls.__name__} is a registered batch estimator without a contract case: "
                    "add it to CASES in tests/contract/test_batch_contract.py")
    return CASES[cls]


@pytest.fixture(scope="module")
def datasets():
    rng = np.random.default_rng(3)
    A, B, C, D, _, _ = pbsid3()
    u = coloured_input(rng, 1500, 2)
    out = {
        "lti": (u, simulate_lti(A, B, C, D, u), 0.5, np.linalg.eigvals(A)),
        "state": (u, simulate_lti(A_STATE, B_STATE, np.eye(2), np.zeros((2, 2)), u), 0.5,
                  np.linalg.eigvals(A_STATE)),
    }
    from auvsid.experiments.records import remus_record

    rec = remus_record(seed=0, duration=120.0)
    out["auv"] = (rec.u, rec.y, rec.dt, None)
    for u_, y_, _, _ in out.values():
        u_.setflags(write=False)  # any in-place change by an estimator raises
        y_.setflags(write=False)
    return out


def _fit(est, data):
    u, y, dt, _ = data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return est.fit(u, y, dt=dt)


@pytest.fixture(scope="module")
def fitted(datasets):
    """One fitted instance per class, shared by the checks that only read it."""
    cache = {}

    def get(cls):
        if cls not in cache:
            case = _case(cls)
            cache[cls] = _fit(case.make(), datasets[case.data])
        return cache[cls]

    return get


def _comparable(d):
    """A model dict without the wall-clock entries (fit_seconds) of its provenance."""
    if isinstance(d, dict):
        return {k: _comparable(v) for k, v in d.items() if not str(k).endswith("_seconds")}
    if isinstance(d, (list, tuple)):
        return [_comparable(v) for v in d]
    return d


# ------------------------------------------------------------------------ registry


def test_registry_lists_every_estimator():
    from auvsid.identify import METHODS

    batch = set(BATCH)
    recursive = set(registry.recursive_estimators())
    assert not batch & recursive
    assert {cls for cls, _ in METHODS.values()} <= batch  # every identify() method
    names = {c.__name__ for c in batch | recursive}
    assert {"MOESP", "EIVMOESP", "PBSID", "StateRegression", "AUVLifted", "PMEIV",
            "RecursivePOMOESP", "RPBSID", "LiftedRLS", "FinEffectivenessRLS"} <= names
    assert "RecursiveEstimator" not in names  # an abstract base is no estimator
    assert registry.estimators() == registry.estimators()  # a stable order


def test_every_registered_batch_estimator_has_a_case():
    missing = [c.__name__ for c in BATCH if c not in CASES]
    assert not missing, f"add contract cases for {missing}"
    for cls, case in CASES.items():
        assert case.truth is not None or case.why_no_truth, cls.__name__


# ------------------------------------------------------------------ hyperparameters


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_every_parameter_is_declared(cls):
    names = set(cls._param_names())
    declared = set(cls._parameter_constraints)
    assert declared == names, (f"undeclared {sorted(names - declared)}, "
                               f"not parameters {sorted(declared - names)}")
    validate_params(cls())  # the defaults are allowed
    validate_params(_case(cls).make())


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_get_set_params_clone_and_repr_round_trip(cls):
    est = _case(cls).make()
    params = est.get_params()
    assert set(params) >= set(cls._param_names())
    twin = type(est)(**params)  # clone
    assert twin is not est and twin.get_params().keys() == params.keys()
    assert all(twin.get_params()[k] is v for k, v in params.items())
    assert repr(twin) == repr(est)
    assert est.set_params(**params) is est and est.get_params() == params
    with pytest.raises(ValueError, match="no parameter 'not_a_parameter'"):
        est.set_params(not_a_parameter=1)
    text = repr(est)
    assert text.startswith(f"{cls.__name__}(") and "\n" not in text
    namespace = {cls.__name__: cls, "array": np.array}
    from auvsid.auv import LiftingSpec

    namespace["LiftingSpec"] = LiftingSpec
    assert eval(text, namespace).get_params() == params  # noqa: S307 - our own repr
    name = next(iter(cls._parameter_constraints))
    old = params[name]
    est.set_params(**{name: old})
    assert est.get_params()[name] is old


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_not_fitted_is_a_clear_error(cls):
    est = _case(cls).make()
    assert not hasattr(est, "model_")
    assert not [k for k in vars(est) if k.endswith("_") and not k.startswith("_")]
    u = np.zeros((20, 3))
    y = np.zeros((20, 6))
    for method in ("simulate", "predict"):
        if hasattr(est, method):
            args = (u,) if method == "simulate" else (u, y)
            with pytest.raises(InputError, match="not fitted"):
                getattr(est, method)(*args)


def _invalid_values(allowed):
    pool = [True, "not-an-option", -1, 0, 0.5, float("nan"), float("inf"), (1.0,), object()]
    return [v for v in pool if not satisfies(v, allowed)][:3]


PARAMS = [(cls, name) for cls in BATCH for name in cls._parameter_constraints]


@pytest.mark.parametrize("cls, name", PARAMS,
                         ids=[f"{c.__name__}-{n}" for c, n in PARAMS])
def test_constraint_violations_are_refused_at_fit(cls, name, datasets):
    case = _case(cls)
    bad = _invalid_values(cls._parameter_constraints[name])
    assert bad, f"every test value satisfies {name}'s constraints: they constrain nothing"
    for value in bad:
        est = case.make().set_params(**{name: value})  # stored as given
        with pytest.raises(ParameterError) as exc:
            _fit(est, datasets[case.data])
        msg = str(exc.value)
        assert msg.startswith(f"{cls.__name__}: {name}=") and " is not allowed; " in msg
        assert "\n" not in msg


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
@pytest.mark.parametrize("dt", ["0.1", 0.0, -1.0, float("nan"), True])
def test_bad_sample_time_is_refused(cls, dt, datasets):
    case = _case(cls)
    u, y, _, _ = datasets[case.data]
    with pytest.raises(ParameterError, match=r"dt=.* is not allowed; dt must be a number > 0"):
        case.make().fit(u, y, dt=dt)


# ---------------------------------------------------------------------------- fit


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_fit_returns_self_sets_model_and_keeps_params(cls, datasets, fitted):
    case = _case(cls)
    est = case.make()
    before = est.get_params()
    assert _fit(est, datasets[case.data]) is est
    assert hasattr(est, "model_")
    assert est.get_params().keys() == before.keys()
    assert all(est.get_params()[k] is v for k, v in before.items())  # fit changes no parameter
    assert est.model_.dt == datasets[case.data][2]
    # the state matrix (state-space models) or the term coefficients (NARX)
    assert np.all(np.isfinite(getattr(est.model_, "A", None) if hasattr(est.model_, "A")
                              else est.model_.Theta))


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_noise_free_data_of_a_known_system_are_recovered(cls, datasets, fitted):
    case = _case(cls)
    if case.truth is None:
        pytest.skip(case.why_no_truth)
    true_eigs = datasets[case.truth][3]
    est = fitted(cls)
    assert eig_error(est.model_.eigenvalues(), true_eigs) < 1e-6


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_fit_is_deterministic_and_pickles(cls, datasets, fitted):
    case = _case(cls)
    first = fitted(cls)
    again = _fit(case.make(), datasets[case.data])
    assert _comparable(again.model_.to_dict()) == _comparable(first.model_.to_dict())
    for name in ("A", "M", "C", "N", "b", "K"):
        a, b = getattr(first.model_, name, None), getattr(again.model_, name, None)
        if a is not None:
            assert np.array_equal(a, b), name  # the same bits
    back = pickle.loads(pickle.dumps(first))
    assert _comparable(back.model_.to_dict()) == _comparable(first.model_.to_dict())
    assert back.get_params().keys() == first.get_params().keys()


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_input_is_not_modified(cls, datasets):
    case = _case(cls)
    u, y, dt, _ = datasets[case.data]
    uw, yw = np.array(u), np.array(y)  # writable copies: an in-place change would succeed
    u0, y0 = uw.copy(), yw.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        case.make().fit(uw, yw, dt=dt)
    assert np.array_equal(uw, u0) and np.array_equal(yw, y0)


# ---------------------------------------------------------------------- bad data


def _bad_data(u, y):
    n = 5
    nan_u = np.array(u)
    nan_u[n, 0] = np.nan
    inf_y = np.array(y)
    inf_y[n, -1] = np.inf
    return {
        "3-D u": (u[None], y, "shape"),
        "rows differ": (u, y[:-1], "same number of samples"),
        "NaN in u": (nan_u, y, "NaN"),
        "inf in y": (u, inf_y, "inf"),
        "text u": (np.full(u.shape, "a"), y, "numeric"),
        "complex y": (u, y + 1j, "complex"),
        "too few samples": (u[:5], y[:5], "at least"),
        "object u": (np.array([[object()] * u.shape[1]] * u.shape[0]), y, "numeric"),
    }


BAD = list(_bad_data(np.zeros((30, 2)), np.zeros((30, 2))))


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
@pytest.mark.parametrize("what", BAD)
def test_bad_data_is_a_one_line_error_from_the_package(cls, what, datasets):
    case = _case(cls)
    u, y, dt, _ = datasets[case.data]
    bu, by, match = _bad_data(u, y)[what]
    with pytest.raises(InputError, match=match) as exc:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            case.make().fit(bu, by, dt=dt)
    assert "\n" not in str(exc.value)
    last = traceback.extract_tb(exc.value.__traceback__)[-1]
    assert "auvsid" in last.filename, f"raised in {last.filename}"  # not inside NumPy
    assert exc.value.__cause__ is None


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_wrong_channel_count_is_refused_where_the_structure_fixes_it(cls, datasets):
    case = _case(cls)
    if case.data != "auv":
        pytest.skip("any number of channels is a valid system")
    u, y, dt, _ = datasets["auv"]
    for bu, by in ((u[:, :2], y), (u, y[:, :5])):
        with pytest.raises(InputError, match="column") as exc:
            case.make().fit(bu, by, dt=dt)
        assert "\n" not in str(exc.value)


#: fixed settings per identify() method name for the noise-free recovery (orders, horizons);
#: a method name added to the registry without an entry here fails below
METHOD_SETTINGS = {
    "moesp": ("lti", {"order": 3, "horizon": 5}),
    "pi-moesp": ("lti", {"order": 3, "horizon": 5}),
    "po-moesp": ("lti", {"order": 3, "horizon": 5}),
    "eiv": ("lti", {"order": 3, "horizon": 5}),
    "pbsid": ("lti", {"order": 3, "horizon": 5, "past": 8}),
    "regression": ("state", {}),
    "narx": ("state", {"na": 1, "nb": 1, "nk": 1, "degree": 1}),
    "arx": ("state", {"na": 1, "nb": 1, "nk": 1}),
}


def _method_names():
    from auvsid.identify import METHODS

    return sorted(METHODS)


@pytest.mark.parametrize("method", _method_names())
def test_every_identify_method_recovers_the_known_system(method, datasets):
    from auvsid.identify.auto import make_estimator

    if method not in METHOD_SETTINGS:
        pytest.fail(f"identify method {method!r} has no recovery settings in METHOD_SETTINGS")
    data, params = METHOD_SETTINGS[method]
    u, y, dt, true_eigs = datasets[data]
    est = make_estimator(method, **params).fit(u, y, dt=dt)
    assert eig_error(est.model_.eigenvalues(), true_eigs) < 1e-6


@pytest.mark.parametrize("cls", BATCH, ids=IDS)
def test_a_list_of_one_experiment_is_the_plain_fit(cls, datasets, fitted):
    """Several experiments (docs/io.md, "Several experiments"): an estimator that takes them
    fits a list of one exactly as the plain record; one that takes one record refuses a list
    of two with one line."""
    from auvsid._validation import InputError

    case = _case(cls)
    u, y, dt, _ = datasets[case.data]
    if getattr(cls, "_accepts_experiments", False):
        one = _fit(case.make(), ([u], [y], dt, None))
        assert _comparable(one.model_.to_dict()) == _comparable(fitted(cls).model_.to_dict())
    else:
        with pytest.raises(InputError) as exc:
            case.make().fit([u, u], [y, y], dt=dt)
        assert "\n" not in str(exc.value) and "experiments" in str(exc.value)
