"""Input validation shared by every public entry point.

Public functions validate at the boundary and then trust their inputs (``layout.md``).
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
    "check_finite",
    "check_positive",
]


class InputError(ValueError):
    """Bad user input: wrong shape, NaN/inf, unit, range or missing value."""


class ExcitationWarning(UserWarning):
    """The data or the signal cannot excite what is asked of them (``algorithms.md`` §1.4d,
    §9): binary levels, a single amplitude or frequency, too low a rank."""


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
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array ({exc})") from None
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
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric vector ({exc})") from None
    if a.ndim == 0:
        a = a[None]
    if a.ndim != 1:
        raise InputError(f"{name} must be 1-D, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(f"{name} must have length {n}, got {a.shape[0]}")
    if finite:
        check_finite(name, a)
    return a


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float if it is finite and > 0 (or >= 0), else raise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        rel = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be finite and {rel}, got {value!r}")
    return v
