"""Declarative checks of estimator hyperparameters.

Every estimator class declares what each of its constructor parameters may be, in the manner
of scikit-learn's ``_parameter_constraints`` (``sklearn.utils._param_validation``)::

    _parameter_constraints = {
        "order": [Interval(Integral, 1, None), None],
        "variant": [StrOptions({"ordinary", "pi", "po"})],
        "stable": ["boolean"],
    }

A parameter is valid when it satisfies *any* of its constraints.  :func:`validate_params`
checks every declared parameter of an estimator (at ``fit`` or at the first
``initialize``/``update``, never in ``__init__``, so that ``set_params`` and ``clone`` keep
working on any value), and raises :class:`ParameterError` with a one-line message naming the
parameter, its value and what is allowed::

    MOESP: order=True is not allowed; order must be an int >= 1 or None

Checks that relate a parameter to the data (order against the horizon, horizon against the
number of samples) stay in ``fit``: they need the data.

Constraint forms (a list holds one or more):

* ``None`` -- the value ``None``;
* ``"boolean"`` -- ``bool`` or ``numpy.bool_`` (never an int);
* a class -- an instance of it;
* :class:`Interval` -- an int (``Integral``) or a finite number (``Real``) in a range;
  ``bool`` is never a number, NaN and inf never satisfy it;
* :class:`StrOptions` -- one of a set of strings; :class:`Options` -- one of a set of values
  of a type;
* :class:`ArrayLike` -- a finite numeric array (optionally non-negative);
* :class:`SequenceOf` -- a list or tuple whose items each satisfy inner constraints.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping

import numpy as np

from auvsid._validation import InputError

__all__ = [
    "ArrayLike",
    "Interval",
    "Options",
    "ParameterError",
    "SequenceOf",
    "StrOptions",
    "check_param",
    "describe",
    "satisfies",
    "validate_params",
]

Integral = numbers.Integral
Real = numbers.Real


class ParameterError(InputError, TypeError):
    """A hyperparameter outside what its estimator declares (both ``ValueError`` and
    ``TypeError``, as scikit-learn's ``InvalidParameterError``)."""


class Constraint:
    """One admissible form of a parameter value."""

    def is_satisfied_by(self, value) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def __str__(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def _is_number(value, kind) -> bool:
    """``value`` is an Integral (kind=Integral) or a Real (kind=Real), never a bool."""
    if _is_bool(value) or isinstance(value, (str, bytes)):
        return False
    return isinstance(value, kind)


class Interval(Constraint):
    """A number of type ``kind`` (``numbers.Integral`` or ``numbers.Real``) in a range.

    Parameters
    ----------
    kind : {numbers.Integral, numbers.Real}
        ``Integral``: Python or NumPy integers only (not 2.0, not True).  ``Real``: any
        finite int or float (not True, not "0.1", not NaN or inf).
    left, right : number or None
        Bounds; None is unbounded on that side.
    closed : {"both", "left", "right", "neither"}
        Which bounds belong to the interval.

    Examples
    --------
    >>> positive = Interval(Integral, 1, None)
    >>> positive.is_satisfied_by(3), positive.is_satisfied_by(True), positive.is_satisfied_by(2.0)
    (True, False, False)
    >>> str(Interval(Real, 0, 1, closed="right"))
    'a number in (0, 1]'
    """

    def __init__(self, kind, left, right, *, closed: str = "both"):
        if kind not in (Integral, Real):
            raise TypeError(f"Interval kind must be numbers.Integral or numbers.Real, got {kind!r}")
        if closed not in ("both", "left", "right", "neither"):
            raise ValueError(f"closed must be 'both', 'left', 'right' or 'neither', got {closed!r}")
        if left is not None and right is not None and right < left:
            raise ValueError(f"empty interval: right bound {right} < left bound {left}")
        self.kind, self.left, self.right, self.closed = kind, left, right, closed

    def is_satisfied_by(self, value) -> bool:
        if not _is_number(value, self.kind):
            return False
        v = float(value) if self.kind is Real else int(value)
        if self.kind is Real and not math.isfinite(v):
            return False
        if self.left is not None:
            if v < self.left or (v == self.left and self.closed in ("right", "neither")):
                return False
        if self.right is not None:
            if v > self.right or (v == self.right and self.closed in ("left", "neither")):
                return False
        return True

    def __str__(self) -> str:
        what = "an int" if self.kind is Integral else "a number"
        lo_in = self.closed in ("both", "left")
        hi_in = self.closed in ("both", "right")
        if self.left is None and self.right is None:
            return what if self.kind is Integral else "a finite number"
        if self.right is None:
            return f"{what} {'>=' if lo_in else '>'} {self.left:g}"
        if self.left is None:
            return f"{what} {'<=' if hi_in else '<'} {self.right:g}"
        return (f"{what} in {'[' if lo_in else '('}{self.left:g}, "
                f"{self.right:g}{']' if hi_in else ')'}")


class StrOptions(Constraint):
    """One of a set of strings.

    >>> StrOptions({"po", "pi"}).is_satisfied_by("po"), str(StrOptions({"po", "pi"}))
    (True, "one of 'pi', 'po'")
    """

    def __init__(self, options: Iterable[str]):
        self.options = frozenset(options)
        if not all(isinstance(o, str) for o in self.options):
            raise TypeError("StrOptions takes strings only (use Options for other values)")

    def is_satisfied_by(self, value) -> bool:
        return isinstance(value, str) and value in self.options

    def __str__(self) -> str:
        opts = sorted(self.options)
        if len(opts) == 1:
            return repr(opts[0])
        return "one of " + ", ".join(repr(o) for o in opts)


class Options(Constraint):
    """One of a set of values of type ``kind`` (``True`` is not the int 1 here).

    >>> fins = Options(Integral, {1, 2})
    >>> fins.is_satisfied_by(2), fins.is_satisfied_by(True)
    (True, False)
    """

    def __init__(self, kind, options: Iterable):
        self.kind = kind
        self.options = frozenset(options)

    def is_satisfied_by(self, value) -> bool:
        if self.kind in (Integral, Real, int, float) and _is_bool(value):
            return False
        return isinstance(value, self.kind) and value in self.options

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(o) for o in sorted(self.options, key=repr))


class ArrayLike(Constraint):
    """A numeric array (any nesting of lists, tuples and arrays) with finite entries.

    Parameters
    ----------
    nonnegative : bool
        Every entry must be >= 0.
    ndim : int, optional
        Required number of dimensions after ``numpy.asarray``.
    """

    def __init__(self, *, nonnegative: bool = False, ndim: int | None = None):
        self.nonnegative, self.ndim = nonnegative, ndim

    def is_satisfied_by(self, value) -> bool:
        if value is None or isinstance(value, (str, bytes)) or _is_bool(value):
            return False
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            return False
        if a.dtype.kind == "O" or (self.ndim is not None and a.ndim != self.ndim):
            return False
        if not np.all(np.isfinite(a)):
            return False
        return not (self.nonnegative and np.any(a < 0))

    def __str__(self) -> str:
        dims = "" if self.ndim is None else f"{self.ndim}-D "
        sign = "non-negative " if self.nonnegative else ""
        return f"a finite {sign}{dims}numeric array"


class SequenceOf(Constraint):
    """A list, tuple or 1-D array whose every item satisfies one of ``items`` (constraint forms).

    Parameters
    ----------
    items : list
        Constraint forms for each item (as in ``_parameter_constraints``).
    length : int, optional
        Exact length; otherwise at least ``min_length`` items.
    min_length : int
    unique : bool
        Items must be distinct.

    >>> c = SequenceOf([Interval(Real, 0, None), None], length=3)
    >>> c.is_satisfied_by((1.0, None, 0.1)), c.is_satisfied_by((1.0, 0.1))
    (True, False)
    """

    def __init__(self, items, *, length: int | None = None, min_length: int = 1,
                 unique: bool = False):
        self.items = [_make(c) for c in items]
        self.length, self.min_length, self.unique = length, min_length, unique

    def is_satisfied_by(self, value) -> bool:
        if isinstance(value, np.ndarray) and value.ndim == 1:
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            return False
        n = len(value)
        if (self.length is not None and n != self.length) or n < self.min_length:
            return False
        if not all(any(c.is_satisfied_by(v) for c in self.items) for v in value):
            return False
        if self.unique:
            try:
                return len(set(value)) == n
            except TypeError:  # unhashable items: compare pairwise
                return all(value[i] is not value[j] and not _equal(value[i], value[j])
                           for i in range(n) for j in range(i))
        return True

    def __str__(self) -> str:
        size = f"{self.length} " if self.length is not None else ""
        uniq = "distinct " if self.unique else ""
        return f"a list or tuple of {size}{uniq}items (each {_join(self.items)})"


def _equal(a, b) -> bool:
    try:
        return bool(np.all(np.asarray(a) == np.asarray(b)))
    except (TypeError, ValueError):
        return False


class _NoneConstraint(Constraint):
    def is_satisfied_by(self, value) -> bool:
        return value is None

    def __str__(self) -> str:
        return "None"


class _Boolean(Constraint):
    def is_satisfied_by(self, value) -> bool:
        return _is_bool(value)

    def __str__(self) -> str:
        return "a bool"


class _InstanceOf(Constraint):
    def __init__(self, cls):
        self.cls = cls

    def is_satisfied_by(self, value) -> bool:
        return isinstance(value, self.cls)

    def __str__(self) -> str:
        name = self.cls.__name__
        return f"a{'n' if name[0].lower() in 'aeiou' else ''} {name}"


def _make(constraint) -> Constraint:
    """The :class:`Constraint` of one constraint form (None, "boolean", a class, an object)."""
    if constraint is None:
        return _NoneConstraint()
    if isinstance(constraint, Constraint):
        return constraint
    if isinstance(constraint, str):
        if constraint == "boolean":
            return _Boolean()
        if constraint == "array-like":
            return ArrayLike()
        raise ValueError(f"unknown constraint name {constraint!r}; use 'boolean' or "
                         "'array-like'")
    if isinstance(constraint, type):
        return _InstanceOf(constraint)
    raise TypeError(f"not a parameter constraint: {constraint!r}")


def _join(constraints) -> str:
    parts = [str(c) for c in constraints]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " or " + parts[-1]


def describe(constraints) -> str:
    """What a list of constraint forms allows, in words.

    >>> describe([Interval(Integral, 1, None), None])
    'an int >= 1 or None'
    """
    return _join([_make(c) for c in constraints])


def satisfies(value, constraints) -> bool:
    """Whether ``value`` satisfies any of the constraint forms."""
    return any(_make(c).is_satisfied_by(value) for c in constraints)


def _short_repr(value, limit: int = 60) -> str:
    if isinstance(value, np.ndarray):
        text = f"array(shape={value.shape}, dtype={value.dtype})"
    else:
        text = repr(value)
    text = " ".join(text.split())  # one line
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_param(name: str, value, constraints, owner: str | None = None):
    """Return ``value`` if it satisfies any of ``constraints``, else raise :class:`ParameterError`.

    For single arguments of functions and methods (``dt`` of ``fit``).

    >>> check_param("dt", 0.1, [Interval(Real, 0, None, closed="neither")])
    0.1
    >>> check_param("dt", "0.1", [Interval(Real, 0, None, closed="neither")], "MOESP.fit")
    Traceback (most recent call last):
    ...
    auvsid._params.ParameterError: MOESP.fit: dt='0.1' is not allowed; dt must be a number > 0
    """
    if satisfies(value, constraints):
        return value
    prefix = f"{owner}: " if owner else ""
    raise ParameterError(f"{prefix}{name}={_short_repr(value)} is not allowed; {name} must be "
                         f"{describe(constraints)}")


def validate_params(estimator, params: Mapping | None = None,
                    constraints: Mapping | None = None) -> None:
    """Check every declared hyperparameter of ``estimator``; raise :class:`ParameterError`.

    Parameters
    ----------
    estimator : object
        Provides ``get_params()`` and, as a class attribute, ``_parameter_constraints``
        (a dict: parameter name -> list of constraint forms).
    params, constraints : mapping, optional
        Override the values (default ``estimator.get_params()``) or the declaration.

    Parameters without a declaration are not checked (the contract tests require every
    constructor parameter to have one).
    """
    if constraints is None:
        constraints = getattr(type(estimator), "_parameter_constraints", {})
    if params is None:
        params = estimator.get_params()
    owner = type(estimator).__name__
    for name, allowed in constraints.items():
        if name in params:
            check_param(name, params[name], allowed, owner)
