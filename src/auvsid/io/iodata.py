"""``IOData``: the one container of sampled input/output data.

Every reader of :mod:`auvsid.io` returns it, a simulation log becomes one through
:meth:`auvsid.sim.Log.to_iodata`, the experiments' identification records are ones, and every
estimator's ``fit`` (and :func:`auvsid.identify`) takes one in place of ``(u, y, dt)``.

Rows are samples on one uniform grid: ``u`` (N, n_u) the inputs, ``y`` (N, n_y) the outputs,
``t`` (N,) the times, ``dt`` the step. Other signals sampled on the same rows travel along
in ``extra`` and are cut with the data (a simulated record keeps its noise-free
``u_clean``, ``y_clean`` and its true pose ``eta`` there). Every operation returns a new
container and appends what it did to ``meta["history"]``.

Conventions
-----------
``split(fraction)`` returns the two parts ``(head, tail)`` where the head holds the first
``round(fraction * N)`` samples; :meth:`IOData.split_index` gives that index alone.
``data[a:b]`` slices by sample, :meth:`IOData.slice` by time (both ends included),
:meth:`IOData.decimate` keeps every k-th sample.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from auvsid._validation import InputError

__all__ = ["IOData"]


def _names(what: str, names, n: int) -> list[str]:
    if names is None:
        return [f"{what}{j}" for j in range(n)]
    if isinstance(names, str):
        names = [names]
    names = [str(c) for c in names]
    if len(names) != n:
        raise InputError(f"IOData: {what} has {n} columns but {len(names)} names")
    return names


@dataclass(frozen=True, eq=False)
class IOData:
    """Inputs and outputs on one uniform time grid, with a record of how they were made.

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniform time grid, s (``t[k] = t[0] + k * dt``); strictly increasing.
    u : array_like, shape (N, n_u)
        Inputs (commands), finite.
    y : array_like, shape (N, n_y)
        Outputs (measurements), finite.
    dt : float
        Grid step, s (> 0).
    u_names, y_names : list of str, optional
        Channel names in column order (default ``u0, u1, ...`` and ``y0, y1, ...``).
    units : dict, optional
        Channel name -> unit (``"rpm"``, ``"rad"``, ``"m/s"``, ``"rad/s"``, ``""`` unknown).
    meta : dict, optional
        What was done: source, format, selectors, resampling, unit conversions, the
        operations applied (``"history"``), the experiment's design and noise, ...
    extra : dict of str -> array_like (N,) or (N, k), optional
        Other signals on the same rows (e.g. ``u_clean``, ``y_clean``, ``eta``); sliced,
        split and decimated with the data.

    Raises
    ------
    InputError
        Shapes that disagree, NaN or inf in ``u``/``y``/``t``, a time that does not
        increase, a bad ``dt``, or names that do not match the columns.

    Examples
    --------
    >>> import numpy as np
    >>> d = IOData(np.arange(5) * 0.1, np.zeros((5, 1)), np.ones((5, 1)), 0.1, ["a"], ["b"])
    >>> head, tail = d.split(0.6)
    >>> head.u.shape, tail.y.shape, d.split_index(0.6), len(d[1:4]), len(d.decimate(2))
    ((3, 1), (2, 1), 3, 3, 3)
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    dt: float
    u_names: list[str] | None = None
    y_names: list[str] | None = None
    units: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise InputError(f"IOData: t must be 1-D, got shape {t.shape}")
        n = t.shape[0]
        if not np.all(np.isfinite(t)):
            raise InputError("IOData: t contains NaN or inf")
        if n > 1 and np.any(np.diff(t) <= 0):
            raise InputError("IOData: t must be strictly increasing")
        dt = self.dt
        if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating | np.integer) \
                or not (math.isfinite(dt) and dt > 0):
            raise InputError(f"IOData: dt must be positive, got {dt!r}")
        set_ = object.__setattr__
        set_(self, "t", t)
        set_(self, "dt", float(dt))
        for name in ("u", "y"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != n:
                raise InputError(f"IOData: {name} must have shape ({n}, n_channels), got "
                                 f"{a.shape}")
            bad = ~np.isfinite(a)
            if bad.any():
                k, j = np.argwhere(bad)[0]
                raise InputError(f"IOData: {name} has {int(bad.sum())} NaN/inf value(s), the "
                                 f"first at sample {k} (t = {t[k]:g} s), column {j}")
            set_(self, name, a)
        set_(self, "u_names", _names("u", self.u_names, self.u.shape[1]))
        set_(self, "y_names", _names("y", self.y_names, self.y.shape[1]))
        ex = {}
        for key, a in dict(self.extra or {}).items():
            arr = np.asarray(a, dtype=float)
            if not isinstance(key, str) or arr.ndim not in (1, 2) or arr.shape[0] != n:
                raise InputError(f"IOData: extra[{key!r}] must have shape ({n},) or ({n}, k), "
                                 f"got {arr.shape}")
            ex[key] = arr
        set_(self, "extra", ex)
        set_(self, "units", dict(self.units or {}))
        set_(self, "meta", {} if self.meta is None else self.meta)

    # ------------------------------------------------------------------ sizes
    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of grid points N."""
        return len(self)

    @property
    def n_inputs(self) -> int:
        """Number of input channels n_u."""
        return int(self.u.shape[1])

    @property
    def n_outputs(self) -> int:
        """Number of output channels n_y."""
        return int(self.y.shape[1])

    # ------------------------------------------------------------------ side signals
    def _signal(self, key: str) -> np.ndarray:
        if key not in self.extra:
            raise InputError(f"this IOData has no {key!r} signal (extra holds "
                             f"{sorted(self.extra) or 'nothing'})")
        return self.extra[key]

    @property
    def u_clean(self) -> np.ndarray:
        """Noise-free inputs ``extra["u_clean"]`` (N, n_u) of a simulated record."""
        return self._signal("u_clean")

    @property
    def y_clean(self) -> np.ndarray:
        """Noise-free outputs ``extra["y_clean"]`` (N, n_y) of a simulated record."""
        return self._signal("y_clean")

    @property
    def eta(self) -> np.ndarray:
        """True pose ``extra["eta"]`` (N, 6) [x y z phi theta psi] of a simulated record."""
        return self._signal("eta")

    # ------------------------------------------------------------------ selection
    def _take(self, idx: slice, what: dict, dt: float | None = None) -> IOData:
        meta = copy.deepcopy(self.meta)
        meta.setdefault("history", []).append(what)
        return IOData(self.t[idx].copy(), self.u[idx].copy(), self.y[idx].copy(),
                      self.dt if dt is None else dt, list(self.u_names), list(self.y_names),
                      dict(self.units), meta, {k: v[idx].copy() for k, v in self.extra.items()})

    def __getitem__(self, idx) -> IOData:
        """Rows by a slice of sample indices: ``data[100:500]``, ``data[::2]``."""
        if not isinstance(idx, slice):
            raise InputError(f"IOData rows are selected by a slice (data[a:b]), got "
                             f"{type(idx).__name__}")
        start, stop, step = idx.indices(len(self))
        if step < 1:
            raise InputError(f"IOData slice step must be positive, got {step}")
        if len(range(start, stop, step)) == 0:
            raise InputError(f"IOData[{start}:{stop}] of {len(self)} samples is empty")
        return self._take(slice(start, stop, step), {"rows": [start, stop, step]},
                          self.dt * step)

    def slice(self, t0: float | None = None, t1: float | None = None) -> IOData:
        """The samples with ``t0 <= t <= t1`` (either end open when None)."""
        lo = -np.inf if t0 is None else float(t0)
        hi = np.inf if t1 is None else float(t1)
        keep = np.flatnonzero((self.t >= lo) & (self.t <= hi))
        if keep.size == 0:
            raise InputError(f"slice({t0}, {t1}) is empty: data span "
                             f"{self.t[0]:g}..{self.t[-1]:g} s")
        return self._take(slice(keep[0], keep[-1] + 1), {"slice": [t0, t1]})

    def split_index(self, fraction: float) -> int:
        """Index of the first sample of the tail when the first ``fraction`` is the head:
        ``round(fraction * N)`` (``0 < fraction < 1``)."""
        try:
            frac = float(fraction)
        except (TypeError, ValueError):
            raise InputError(f"split fraction must be a number, got {fraction!r}") from None
        if not 0.0 < frac < 1.0:
            raise InputError(f"split fraction must be in (0, 1), got {frac}")
        k = int(round(frac * len(self)))
        if k < 1 or k >= len(self):
            raise InputError(f"split({frac}) of {len(self)} samples leaves an empty part")
        return k

    def split(self, fraction: float) -> tuple[IOData, IOData]:
        """The first ``fraction`` of the samples and the rest: ``(head, tail)``.

        The head holds samples ``0 .. split_index(fraction) - 1``; identify on the head and
        validate on the tail.
        """
        k = self.split_index(fraction)
        frac = float(fraction)
        return (self._take(slice(0, k), {"split": [frac, "head"]}),
                self._take(slice(k, None), {"split": [frac, "tail"]}))

    def decimate(self, k: int) -> IOData:
        """Every k-th sample (0, k, 2k, ...), without filtering; ``dt`` becomes ``k dt``."""
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise InputError(f"decimate factor must be an integer >= 1, got {k!r}")
        return self._take(slice(None, None, int(k)), {"decimate": int(k)}, self.dt * int(k))

    # ------------------------------------------------------------------ views
    def to_dict(self) -> dict:
        """Plain-Python view (lists), JSON-serialisable when ``meta`` is."""
        out = {"t": self.t.tolist(), "u": self.u.tolist(), "y": self.y.tolist(),
               "dt": self.dt, "u_names": list(self.u_names), "y_names": list(self.y_names),
               "units": dict(self.units), "meta": copy.deepcopy(self.meta)}
        if self.extra:
            out["extra"] = {k: v.tolist() for k, v in self.extra.items()}
        return out

    def __repr__(self) -> str:
        ex = f", extra={sorted(self.extra)}" if self.extra else ""
        return (f"IOData(N={len(self)}, dt={self.dt:g}, u_names={self.u_names}, "
                f"y_names={self.y_names}, source={self.meta.get('source')!r}{ex})")
