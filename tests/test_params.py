"""The declarative hyperparameter checks of :mod:`auvsid._params`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsid._params import (
    ArrayLike,
    Integral,
    Interval,
    Options,
    ParameterError,
    Real,
    SequenceOf,
    StrOptions,
    check_param,
    describe,
    satisfies,
    validate_params,
)
from auvsid._validation import InputError

POS_INT = Interval(Integral, 1, None)
POS_REAL = Interval(Real, 0, None, closed="neither")
UNIT = Interval(Real, 0, 1, closed="right")


@pytest.mark.parametrize("value, ok", [
    (1, True), (7, True), (np.int64(3), True), (np.int32(1), True),
    (0, False), (-2, False), (True, False), (False, False), (np.bool_(True), False),
    (2.0, False), ("2", False), (None, False), ([2], False),
])
def test_integral_interval(value, ok):
    assert POS_INT.is_satisfied_by(value) is ok


@pytest.mark.parametrize("value, ok", [
    (0.1, True), (3, True), (np.float32(0.5), True), (1e300, True),
    (0.0, False), (-0.1, False), (math.nan, False), (math.inf, False), (-math.inf, False),
    (True, False), ("0.1", False), (b"1", False), (None, False), (np.array([0.1]), False),
])
def test_real_interval(value, ok):
    assert POS_REAL.is_satisfied_by(value) is ok


def test_interval_bounds_and_words():
    assert UNIT.is_satisfied_by(1.0) and not UNIT.is_satisfied_by(0.0)
    assert not UNIT.is_satisfied_by(1.0 + 1e-12)
    both = Interval(Real, -1, 1)
    assert both.is_satisfied_by(-1) and both.is_satisfied_by(1)
    neither = Interval(Integral, 0, 3, closed="neither")
    assert [neither.is_satisfied_by(k) for k in range(5)] == [False, True, True, False, False]
    assert str(POS_INT) == "an int >= 1"
    assert str(POS_REAL) == "a number > 0"
    assert str(UNIT) == "a number in (0, 1]"
    assert str(Interval(Real, None, 5, closed="left")) == "a number < 5"
    assert str(Interval(Real, None, None)) == "a finite number"
    with pytest.raises(ValueError, match="empty interval"):
        Interval(Real, 2, 1)
    with pytest.raises(TypeError, match="Integral or numbers.Real"):
        Interval(float, 0, 1)
    with pytest.raises(ValueError, match="closed"):
        Interval(Real, 0, 1, closed="open")


def test_options_and_strings():
    s = StrOptions({"po", "pi", "ordinary"})
    assert s.is_satisfied_by("pi") and not s.is_satisfied_by("PI") and not s.is_satisfied_by(1)
    assert str(s) == "one of 'ordinary', 'pi', 'po'"
    assert str(StrOptions({"auto"})) == "'auto'"
    with pytest.raises(TypeError):
        StrOptions({"a", 1})
    fins = Options(Integral, {1, 2})
    assert fins.is_satisfied_by(1) and fins.is_satisfied_by(np.int64(2))
    assert not fins.is_satisfied_by(True) and not fins.is_satisfied_by(3)
    assert not fins.is_satisfied_by(1.0)


def test_instance_constraints_read_as_english():
    class Spec:
        pass

    class Estimator:
        pass

    assert describe([Spec, None]) == "a Spec or None"
    assert describe([Estimator]) == "an Estimator"


def test_boolean_none_class_and_arrays():
    assert satisfies(True, ["boolean"]) and satisfies(np.bool_(False), ["boolean"])
    assert not satisfies(1, ["boolean"]) and not satisfies("True", ["boolean"])
    assert satisfies(None, [None]) and not satisfies(0, [None])
    assert satisfies(3, [int]) and not satisfies("3", [int])
    arr = ArrayLike(nonnegative=True, ndim=1)
    assert arr.is_satisfied_by([0.1, 0.0]) and arr.is_satisfied_by(np.array([2.0]))
    assert not arr.is_satisfied_by([0.1, -0.2]) and not arr.is_satisfied_by([[1.0]])
    assert not arr.is_satisfied_by([1.0, np.nan]) and not arr.is_satisfied_by("1")
    assert not arr.is_satisfied_by([[1.0], [1.0, 2.0]])  # ragged
    assert satisfies([[0, 1], [2, 3]], ["array-like"])
    with pytest.raises(ValueError, match="unknown constraint name"):
        satisfies(1, ["positive"])
    with pytest.raises(TypeError, match="not a parameter constraint"):
        satisfies(1, [3.5])


def test_sequences():
    lags = SequenceOf([Interval(Real, 0, None), None], length=3)
    assert lags.is_satisfied_by((1.0, None, 0.1)) and lags.is_satisfied_by([0, 0.1, 0.1])
    assert not lags.is_satisfied_by((1.0, 0.1)) and not lags.is_satisfied_by((1.0, -0.1, 0.1))
    assert not lags.is_satisfied_by((1.0, "0.1", 0.1)) and not lags.is_satisfied_by("abc")
    assert lags.is_satisfied_by(np.array([1.0, 0.1, 0.1]))  # a 1-D array is a sequence too
    assert not lags.is_satisfied_by(np.ones((3, 1)))
    ch = SequenceOf([Options(Integral, {1, 2})], unique=True)
    assert ch.is_satisfied_by((1, 2)) and ch.is_satisfied_by([2])
    assert not ch.is_satisfied_by((1, 1)) and not ch.is_satisfied_by(())
    assert not ch.is_satisfied_by(([1], [2]))  # unhashable items are refused, no TypeError
    pairs = SequenceOf(["array-like"], unique=True)
    assert pairs.is_satisfied_by(([1.0], [2.0])) and not pairs.is_satisfied_by(([1.0], [1.0]))
    assert str(lags) == "a list or tuple of 3 items (each a number >= 0 or None)"
    assert describe([lags, None]) == ("a list or tuple of 3 items (each a number >= 0 or None) "
                                      "or None")


def test_describe_and_messages_are_one_line():
    assert describe([POS_INT, None]) == "an int >= 1 or None"
    assert describe(["boolean", StrOptions({"auto"})]) == "a bool or 'auto'"
    assert describe([POS_INT, StrOptions({"a"}), None]) == "an int >= 1, 'a' or None"
    assert check_param("order", 4, [POS_INT, None]) == 4
    with pytest.raises(ParameterError) as exc:
        check_param("order", True, [POS_INT, None], "MOESP")
    assert str(exc.value) == "MOESP: order=True is not allowed; order must be an int >= 1 or None"
    with pytest.raises(ParameterError) as exc:
        check_param("x", np.ones((40, 40)), [POS_REAL])
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("x=array(shape=(40, 40), dtype=float64)")
    with pytest.raises(ParameterError) as exc:
        check_param("name", "a" * 500, [StrOptions({"b"})])
    assert len(str(exc.value)) < 120 and "..." in str(exc.value)
    # both ValueError (the project's InputError) and TypeError, like scikit-learn's
    assert issubclass(ParameterError, InputError) and issubclass(ParameterError, TypeError)


class _Toy:
    _parameter_constraints = {"a": [POS_INT], "b": [StrOptions({"x", "y"}), None]}

    def __init__(self, a=1, b=None, c="anything"):
        self.a, self.b, self.c = a, b, c

    def get_params(self):
        return {"a": self.a, "b": self.b, "c": self.c}


def test_validate_params_checks_declared_names_in_order():
    validate_params(_Toy())
    validate_params(_Toy(a=np.int64(5), b="y", c=object()))  # c is not declared
    with pytest.raises(ParameterError, match=r"^_Toy: a=0 is not allowed; a must be an int >= 1$"):
        validate_params(_Toy(a=0, b="z"))  # the first declared parameter is reported first
    with pytest.raises(ParameterError, match=r"^_Toy: b='z' is not allowed; b must be one of "
                                             r"'x', 'y' or None$"):
        validate_params(_Toy(b="z"))
    validate_params(_Toy(a=0), constraints={"b": [None]})  # an explicit declaration
    with pytest.raises(ParameterError, match="a=2"):
        validate_params(_Toy(), params={"a": 2}, constraints={"a": [Options(Integral, {1})]})


# ------------------------------------------------------------- the estimators use them


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n, 1))
    y = np.zeros((n, 1))
    for k in range(n - 1):
        y[k + 1] = 0.8 * y[k] + u[k]
    return u, y


@pytest.mark.parametrize("params, message", [
    ({"order": True}, "MOESP: order=True is not allowed; order must be an int >= 1 or None"),
    ({"order": 0}, "MOESP: order=0 is not allowed"),
    ({"order": 2.0}, "MOESP: order=2.0 is not allowed"),
    ({"horizon": 1}, "MOESP: horizon=1 is not allowed; horizon must be an int >= 2 or None"),
    ({"variant": "PO"}, "variant must be one of 'ordinary', 'pi', 'po'"),
    ({"margin": -0.1}, "MOESP: margin=-0.1 is not allowed; margin must be a number >= 0"),
    ({"margin": float("nan")}, "MOESP: margin=nan is not allowed"),
    ({"stable": 1}, "MOESP: stable=1 is not allowed; stable must be a bool"),
    ({"feedthrough": "yes"}, "feedthrough must be a bool or 'auto'"),
    ({"bd": "qr"}, "bd must be one of 'auto', 'nullspace', 'output_error'"),
    ({"chunk": 0}, "MOESP: chunk=0 is not allowed; chunk must be an int >= 1"),
    ({"input_limits": (0.0,)}, "input_limits=(0.0,) is not allowed; input_limits must be a list"),
])
def test_moesp_refuses_bad_hyperparameters_at_fit(params, message):
    from auvsid.identify import MOESP

    u, y = _data()
    est = MOESP(**params)  # construction stores, fit checks (set_params/clone keep working)
    assert est.get_params()[next(iter(params))] is next(iter(params.values()))
    with pytest.raises(ParameterError) as exc:
        est.fit(u, y)
    assert message in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("dt", ["0.1", 0.0, -0.1, float("inf"), float("nan"), True, None])
def test_fit_refuses_bad_dt(dt):
    from auvsid.identify import MOESP, PBSID, StateRegression

    u, y = _data()
    for est in (MOESP(order=1, horizon=3), PBSID(order=1, horizon=3), StateRegression()):
        with pytest.raises(ParameterError, match=r"\.fit: dt=.* is not allowed; dt must be a "
                                                 "number > 0"):
            est.fit(u, y, dt=dt)


def test_accepted_values_still_fit():
    from auvsid.identify import EIVMOESP, MOESP, IdentificationWarning, StateRegression

    u, y = _data(n=600)
    m = MOESP(order=np.int64(1), horizon=np.int32(3), stable=np.bool_(False)).fit(u, y, dt=0.5)
    assert m.model_.dt == 0.5 and m.order_ == 1
    assert abs(m.model_.eigenvalues()[0].real - 0.8) < 1e-8
    e = EIVMOESP(order=1, horizon=3, input_noise_std=[0.0])
    with pytest.warns(IdentificationWarning, match="looks white"):  # a white input here
        e.fit(u, y)
    with pytest.raises(ParameterError, match="input_noise_std must be a number >= 0, a finite "
                                             "non-negative 1-D numeric array or None"):
        EIVMOESP(order=1, input_noise_std=-1.0).fit(u, y)
    r = StateRegression(instruments="lagged", lags=np.int64(2)).fit(u, y, dt=np.float32(0.1))
    assert abs(r.model_.A[0, 0] - 0.8) < 1e-8
    with pytest.raises(ParameterError, match="lags must be an int >= 1"):
        StateRegression(instruments="lagged", lags=0).fit(u, y)
    with pytest.raises(ParameterError, match="instruments must be 'lagged' or None"):
        StateRegression(instruments="iv").fit(u, y)


# ------------------------------------------------- every registered estimator declares


def test_every_registered_estimator_declares_every_parameter():
    from auvsid import registry

    found = registry.estimators()
    assert len(found) >= 11
    for cls in found:
        names = set(cls._param_names())
        missing = names - set(cls._parameter_constraints)
        assert not missing, f"{cls.__name__} does not declare {sorted(missing)}"


@pytest.mark.parametrize("make, message", [
    (lambda: __import__("auvsid.recursive", fromlist=["PMEIV"]).PMEIV(order=1, forgetting=1.5),
     "PMEIV: forgetting=1.5 is not allowed; forgetting must be a number in (0, 1]"),
    (lambda: __import__("auvsid.recursive", fromlist=["PMEIV"]).PMEIV(order=1, propagator="x"),
     "propagator='x' is not allowed; propagator must be one of 'basic_iv', 'correlation', "
     "'eivpm'"),
    (lambda: __import__("auvsid.recursive", fromlist=["PMEIV"]).PMEIV(order=1,
                                                                      refactor_every=-1),
     "refactor_every=-1 is not allowed; refactor_every must be an int >= 0"),
    (lambda: __import__("auvsid.recursive", fromlist=["RPBSID"]).RPBSID(order=1, horizon=1),
     "RPBSID: horizon=1 is not allowed; horizon must be an int >= 2"),
    (lambda: __import__("auvsid.recursive", fromlist=["RPBSID"]).RPBSID(regularization=-1e-6),
     "regularization=-1e-06 is not allowed; regularization must be a number >= 0"),
    (lambda: __import__("auvsid.recursive", fromlist=["x"]).RecursivePOMOESP(tracker="svd"),
     "tracker='svd' is not allowed; tracker must be one of 'eiv-past', 'past'"),
    (lambda: __import__("auvsid.recursive", fromlist=["x"]).RecursivePOMOESP(bd_every=True),
     "bd_every=True is not allowed; bd_every must be an int >= 1"),
])
def test_recursive_estimators_refuse_bad_hyperparameters_at_initialize(make, message):
    u, y = _data(n=400)
    with pytest.raises(ParameterError) as exc:
        make().initialize(u, y)
    assert message in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("dt", ["0.1", True, 0.0, float("nan")])
def test_recursive_initialize_refuses_bad_dt(dt):
    from auvsid.recursive import PMEIV

    u, y = _data(n=400)
    with pytest.raises(ParameterError, match=r"^PMEIV\.initialize: dt=.* is not allowed"):
        PMEIV(order=1, horizon=3).initialize(u, y, dt=dt)


def test_auv_recursive_estimators_refuse_bad_hyperparameters():
    from auvsid.auv import FinEffectivenessRLS, LiftedRLS

    u = np.zeros((50, 3))
    y = np.zeros((50, 6))
    with pytest.raises(ParameterError, match=r"^LiftedRLS: forgetting=0 is not allowed; "
                                             r"forgetting must be a number in \(0, 1\]$"):
        LiftedRLS(forgetting=0).initialize(u, y)
    with pytest.raises(ParameterError, match="instruments='iv' is not allowed"):
        LiftedRLS(instruments="iv").initialize(u, y)
    with pytest.raises(ParameterError, match="spec=.* is not allowed; spec must be a "
                                             "LiftingSpec or None"):
        LiftedRLS(spec={"hu": 2}).initialize(u, y)
    with pytest.raises(ParameterError, match=r"LiftedRLS\.initialize: dt='0\.1'"):
        LiftedRLS().initialize(u, y, dt="0.1")
    with pytest.raises(ParameterError, match="^FinEffectivenessRLS: model=None is not allowed; "
                                             "model must be an AUVLiftedModel$"):
        FinEffectivenessRLS(None)
