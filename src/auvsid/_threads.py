"""Pin BLAS to one thread around per-sample loops (small QR factorisations and solves run
much slower with a multi-threaded OpenBLAS, ``docs/conventions.md``)."""

from __future__ import annotations

import contextlib
import functools

__all__ = ["single_threaded_blas"]


@functools.cache
def _controller():
    """One threadpoolctl controller per process: finding the loaded BLAS/OpenMP libraries
    scans the process's shared objects (about 15 ms), which ``threadpool_limits`` would
    repeat on every call.  SciPy's own OpenBLAS is loaded first, so that it is among them;
    None without threadpoolctl."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover
        return None
    import scipy.linalg  # noqa: F401  (loads SciPy's BLAS before the scan)

    return ThreadpoolController()


@contextlib.contextmanager
def single_threaded_blas():
    """Context manager limiting BLAS/OpenMP pools to one thread (no-op without threadpoolctl).

    Examples
    --------
    >>> import numpy as np
    >>> with single_threaded_blas():
    ...     float(np.linalg.qr(np.eye(3))[1][0, 0] ** 2)
    1.0
    """
    ctl = _controller()
    if ctl is None:  # pragma: no cover
        yield
        return
    with ctl.limit(limits=1):
        yield
