"""The uniform data set every reader produces (``api.md`` "Data in")."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from auvsid._validation import InputError

__all__ = ["IOData"]


@dataclass(frozen=True)
class IOData:
    """Inputs and outputs on one uniform time grid, with a record of how they were made.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Uniform time grid, s (``t[k] = t[0] + k * dt``).
    u : ndarray, shape (N, m)
        Inputs (commands), zero-order hold onto the grid.
    y : ndarray, shape (N, l)
        Outputs (measurements), linear interpolation onto the grid.
    dt : float
        Grid step, s.
    u_names, y_names : list of str
        Selectors of the input and output channels, in column order.
    units : dict
        Channel name -> unit after conversion (``"rpm"``, ``"rad"``, ``"m/s"``, ``"rad/s"``, or
        ``""`` when unknown).
    meta : dict
        What was done: source file, format, selectors, resampling method per channel, dropped
        and split spans, unit conversions, time offset.

    Examples
    --------
    >>> import numpy as np
    >>> d = IOData(np.arange(5) * 0.1, np.zeros((5, 1)), np.ones((5, 1)), 0.1, ["a"], ["b"])
    >>> d.split(0.6)[0].u.shape
    (3, 1)
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    dt: float
    u_names: list[str]
    y_names: list[str]
    units: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise InputError(f"IOData: t must be 1-D, got shape {t.shape}")
        n = t.shape[0]
        for name, a, names in (("u", self.u, self.u_names), ("y", self.y, self.y_names)):
            a = np.asarray(a, dtype=float)
            if a.ndim != 2 or a.shape[0] != n:
                raise InputError(f"IOData: {name} must have shape ({n}, n_channels), got "
                                 f"{a.shape}")
            if a.shape[1] != len(names):
                raise InputError(f"IOData: {name} has {a.shape[1]} columns but "
                                 f"{len(names)} names")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise InputError(f"IOData: dt must be positive, got {self.dt}")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of grid points N."""
        return len(self)

    def _take(self, idx: slice, what: dict) -> IOData:
        meta = copy.deepcopy(self.meta)
        meta.setdefault("history", []).append(what)
        return IOData(self.t[idx].copy(), self.u[idx].copy(), self.y[idx].copy(), self.dt,
                      list(self.u_names), list(self.y_names), dict(self.units), meta)

    def slice(self, t0: float | None = None, t1: float | None = None) -> IOData:
        """The samples with ``t0 <= t <= t1`` (either end open when None)."""
        lo = -np.inf if t0 is None else float(t0)
        hi = np.inf if t1 is None else float(t1)
        keep = np.flatnonzero((self.t >= lo) & (self.t <= hi))
        if keep.size == 0:
            raise InputError(f"slice({t0}, {t1}) is empty: data span "
                             f"{self.t[0]:g}..{self.t[-1]:g} s")
        return self._take(slice(keep[0], keep[-1] + 1), {"slice": [t0, t1]})

    def split(self, frac: float) -> tuple[IOData, IOData]:
        """The first ``frac`` of the samples and the rest (``0 < frac < 1``)."""
        frac = float(frac)
        if not 0.0 < frac < 1.0:
            raise InputError(f"split fraction must be in (0, 1), got {frac}")
        k = int(round(frac * len(self)))
        if k < 1 or k >= len(self):
            raise InputError(f"split({frac}) of {len(self)} samples leaves an empty part")
        return (self._take(slice(0, k), {"split": [frac, "head"]}),
                self._take(slice(k, None), {"split": [frac, "tail"]}))

    def to_dict(self) -> dict:
        """Plain-Python view (lists), JSON-serialisable when ``meta`` is."""
        return {"t": self.t.tolist(), "u": self.u.tolist(), "y": self.y.tolist(),
                "dt": self.dt, "u_names": list(self.u_names), "y_names": list(self.y_names),
                "units": dict(self.units), "meta": copy.deepcopy(self.meta)}

    def __repr__(self) -> str:
        return (f"IOData(N={len(self)}, dt={self.dt:g}, u_names={self.u_names}, "
                f"y_names={self.y_names}, source={self.meta.get('source')!r})")
