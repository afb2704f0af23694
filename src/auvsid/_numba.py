"""Optional numba: ``njit`` compiles when the ``fast`` extra is installed, else it is a no-op.

Every compiled kernel is also plain NumPy/Python code, so the same function object runs
uncompiled as the reference (tests compare the two through :func:`python_version`).
Set ``AUVSID_DISABLE_NUMBA=1`` to force the fallback everywhere.
"""

from __future__ import annotations

import os

__all__ = ["HAVE_NUMBA", "njit", "python_version"]

HAVE_NUMBA = False
if os.environ.get("AUVSID_DISABLE_NUMBA", "") not in ("1", "true", "yes"):
    try:  # pragma: no cover - depends on the environment
        import numba as _numba

        HAVE_NUMBA = True
    except ImportError:  # pragma: no cover
        _numba = None


def njit(*args, **kwargs):
    """``numba.njit(cache=True, ...)`` when numba is available, identity otherwise."""
    kwargs.setdefault("cache", True)

    def wrap(fn):
        if HAVE_NUMBA:
            return _numba.njit(**kwargs)(fn)
        return fn

    if args and callable(args[0]):
        return wrap(args[0])
    return wrap


def python_version(fn):
    """The uncompiled Python function behind a (possibly) numba-compiled ``fn``."""
    return getattr(fn, "py_func", fn)
