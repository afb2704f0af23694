"""Input validation shared by every public entry point.

Public functions validate at the boundary and then trust their inputs.
Every failure is an :class:`InputError` (a ``ValueError``) whose one-line message names
the argument and the problem, never a traceback from deep inside NumPy.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ExcitationWarning",
    "InputError",
    "as_matrix",
    "as_vector",
    "check_dt",
    "check_finite",
    "check_int",
    "check_positive",
    "is_auv_shaped",
]


class InputError(ValueError):
    """Bad user input: wrong shape, NaN/inf, unit, range or missing value."""


class ExcitationWarning(UserWarning):
    """The data or the signal cannot excite what is asked of them: binary levels, a single
    amplitude or frequency, too low a rank (persistent excitation; Ljung, *System
    Identification*, 2nd ed., 1999, §13.2)."""


def check_finite(name: str, x: np.ndarray) -> np.ndarray:
    """Raise :class:`InputError` if ``x`` holds NaN or inf, naming the first bad row."""
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(np.atleast_1d(x)))[0]
        kind = "NaN" if np.isnan(np.atleast_1d(x)[tuple(bad)]) else "inf"
        raise InputError(f"{name} contains {kind} (first at index {tuple(int(b) for b in bad)})")
    return x


def as_matrix(
    name: str,
    x,
    n_cols: int | None = None,
    *,
    min_rows: int = 1,
    allow_1d: bool = False,
    finite: bool = True,
) -> np.ndarray:
    """Return ``x`` as a float ``(n_samples, n_channels)`` array, or raise :class:`InputError`.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    x : array_like
        Data, shape ``(n_samples, n_channels)``. Axes are never guessed: a 2-D array
        of the wrong width is an error, not transposed.
    n_cols : int, optional
        Required number of channels.
    min_rows : int
        Minimum number of samples.
    allow_1d : bool
        Accept a 1-D array as a single channel ``(n_samples, 1)``.
    finite : bool
        Reject NaN and inf.
    """
    a = _real_array(name, x, "array")
    if a.ndim == 1 and allow_1d:
        a = a[:, None]
    if a.ndim != 2:
        want = f"(n_samples, {n_cols})" if n_cols is not None else "(n_samples, n_channels)"
        raise InputError(f"{name} must have shape {want}, got an array of shape {a.shape}")
    if n_cols is not None and a.shape[1] != n_cols:
        raise InputError(f"{name} must have {n_cols} columns, got shape {a.shape}")
    if a.shape[0] < min_rows:
        raise InputError(f"{name} needs at least {min_rows} samples, got {a.shape[0]}")
    if finite:
        check_finite(name, a)
    return a


def as_vector(name: str, x, n: int | None = None, *, finite: bool = True) -> np.ndarray:
    """Return ``x`` as a float 1-D array of length ``n`` (if given), or raise."""
    a = _real_array(name, x, "vector")
    if a.ndim == 0:
        a = a[None]
    if a.ndim != 1:
        raise InputError(f"{name} must be 1-D, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(f"{name} must have length {n}, got {a.shape[0]}")
    if finite:
        check_finite(name, a)
    return a


def _real_array(name: str, x, what: str) -> np.ndarray:
    """``x`` as a float array; complex, boolean and text data are refused, not cast (a cast
    would drop an imaginary part or turn flags into numbers silently)."""
    raw = x if isinstance(x, np.ndarray) else None
    if raw is None:
        try:
            raw = np.asarray(x)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name} must be a numeric {what} ({exc})") from None
    kind = raw.dtype.kind
    if kind == "c":
        raise InputError(f"{name} is complex ({raw.dtype}); real data are needed (pass "
                         f"the real part explicitly if that is what you mean)")
    if kind == "b":
        raise InputError(f"{name} is boolean; numeric data are needed")
    if kind in "USV":
        raise InputError(f"{name} holds text ({raw.dtype}); numeric data are needed")
    if kind == "O":
        bad = next((v for v in raw.ravel() if isinstance(v, (complex, np.complexfloating,
                                                             bool, np.bool_, str, bytes))),
                   None)
        if bad is not None:
            raise InputError(f"{name} holds {type(bad).__name__} values ({bad!r}); real "
                             "numbers are needed")
    try:
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric {what} ({exc})") from None


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float if it is finite and > 0 (or >= 0), else raise.

    Text (``"0.1"``) and booleans are refused, not converted."""
    if isinstance(value, (str, bytes, bool, np.bool_, complex, np.complexfloating)):
        raise InputError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        rel = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be finite and {rel}, got {value!r}")
    return v


def check_int(name: str, value, *, minimum: int | None = None) -> int:
    """Return ``value`` as int if it is an integer (not a bool, not a float with a fraction,
    not text) and >= ``minimum``, else raise :class:`InputError`.

    >>> check_int("order", 4), check_int("order", 4.0)
    (4, 4)
    """
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        raise InputError(f"{name} must be an integer, got {value!r}")
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an integer, got {value!r}") from None
    if not np.isfinite(f) or f != int(f):
        raise InputError(f"{name} must be an integer, got {value!r}")
    v = int(f)
    if minimum is not None and v < minimum:
        raise InputError(f"{name} must be >= {minimum}, got {v}")
    return v


#: channel counts of AUV body-velocity data: three commands (propeller, rudder, stern
#: plane) and the six body velocities u v w p q r
AUV_SHAPE = (3, 6)
#: plausible sample times of AUV data, s: the REMUS 100's fastest dynamics are its fin
#: servos (time constant 0.1 s) and propeller (1.0 s) (Prestero, *Verification of a
#: six-degree of freedom simulation model for the REMUS autonomous underwater vehicle*,
#: MIT, 2001; Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed.,
#: 2021, §8); a step longer than 2 s cannot resolve them, and a step shorter than 0.5 ms is
#: faster than any AUV sensor bus: both point at a time column in other units.
AUV_DT_RANGE = (5e-4, 2.0)


def is_auv_shaped(u, y) -> bool:
    """True if ``u`` and ``y`` have the channel counts of AUV body-velocity data (3, 6)."""
    return (np.shape(u)[-1], np.shape(y)[-1]) == AUV_SHAPE if np.ndim(u) == 2 and \
        np.ndim(y) == 2 else False


def check_dt(dt, u, y, *, physical: bool) -> float:
    """The sample time of ``identify``, checked.

    Parameters
    ----------
    dt : float or None
        Sample time, s.  None is allowed only where the model has no physical time
        constants (then the sample is the time unit: 1.0).
    u, y : ndarray, shape (n_samples, m) and (n_samples, l)
    physical : bool
        The call may produce a model with physical time constants (the AUV-aware lifted
        model, whose actuator lags are in seconds).

    Returns
    -------
    float

    Raises
    ------
    InputError
        ``dt`` missing for such a model; not a positive finite number (text and booleans
        included); or, on AUV data, outside :data:`AUV_DT_RANGE`, with the likely unit.
    """
    auv = is_auv_shaped(u, y)
    if dt is None:
        if auv and physical:
            raise InputError("dt is required on AUV data (three commands, six body "
                             "velocities): the AUV-aware model has physical time constants "
                             "(actuator lags in s); pass dt=<sample time in s> (or name a "
                             "method, e.g. method='po-moesp', if these are not an AUV's "
                             "signals)")
        return 1.0
    v = check_positive("dt", dt)
    lo, hi = AUV_DT_RANGE
    if auv and physical and not lo <= v <= hi:
        hint = ("is the log's time in milliseconds (a 10 Hz log in ms has dt = 100)?"
                if v > hi else "is the log's time in minutes or hours?")
        raise InputError(f"dt = {v:g} s is not a plausible sample time for AUV data "
                         f"({lo:g} to {hi:g} s: the vehicle's fin and propeller lags are "
                         f"0.1 and 1 s); {hint} Convert the time column to seconds")
    return v
