"""Reader registry and the format-independent pipeline of :func:`auvsid.io.read_log`.

Every reader returns raw channels ``{selector: (t, values)}`` with their own timestamps
(optionally ``(t, values, info)`` with ``info = {"unit": str}``); this module then, for every
format (``docs/io.md``): checks that time increases, refuses NaN bursts with their time,
converts units, finds gaps (an interval > ``max_gap``, default 5·dt, or 5 times a slower
channel's own median interval) and splits or refuses
there, never bridging silently, and resamples onto one uniform grid (zero-order hold for inputs,
linear interpolation for outputs). Everything done is recorded in ``IOData.meta``.
"""

from __future__ import annotations

import importlib
import math
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.io.iodata import IOData

__all__ = [
    "Channel",
    "Reader",
    "channel_summary",
    "convert_units",
    "find_gaps",
    "find_reader",
    "inspect_log",
    "parse_index",
    "read_log",
    "read_segments",
    "register_reader",
    "registered_readers",
    "resample_linear",
    "resample_zoh",
]

Channel = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Reader:
    """One registered format: ``matches(path)``, ``read(path, selectors, time)``,
    ``inspect(path)`` (contract of issue 7)."""

    name: str
    matches: Callable[[Path], bool]
    read: Callable
    inspect: Callable


_READERS: dict[str, Reader] = {}

# Lazy table: (format name, module, suffixes, pip extra). A module registers its readers when
# imported; it is imported only when a matching file is read, so ``import auvsid.io`` needs
# neither rosbags, pyulog, h5py nor pyarrow.
_LAZY: list[tuple[str, str, tuple[str, ...], str | None]] = [
    ("csv", "auvsid.io.tabular", (".csv", ".txt", ".tsv"), None),
    ("parquet", "auvsid.io.tabular", (".parquet", ".pq"), "io"),
    ("npz", "auvsid.io.tabular", (".npz",), None),
    ("netcdf", "auvsid.io.netcdf", (".nc", ".cdf", ".nc3", ".nc4"), None),
    ("hdf5", "auvsid.io.netcdf", (".h5", ".hdf5", ".hdf", ".he5"), "hdf5"),
    ("alog", "auvsid.io.alog", (".alog",), None),
    ("rosbag1", "auvsid.io.rosbag", (".bag",), "ros"),
    ("rosbag2", "auvsid.io.rosbag", (".db3", ".mcap"), "ros"),
    ("ulog", "auvsid.io.ulog", (".ulg",), "px4"),
    ("dataflash", "auvsid.io.mavlink", (".bin",), "mavlink"),
    ("tlog", "auvsid.io.mavlink", (".tlog",), "mavlink"),
]
_EXTRA_PKG = {"io": "pyarrow", "ros": "rosbags", "px4": "pyulog", "hdf5": "h5py",
              "mavlink": "pymavlink"}


def register_reader(name: str, matches: Callable[[Path], bool], read: Callable,
                    inspect: Callable) -> None:
    """Register (or replace) a log reader.

    Parameters
    ----------
    name : str
        Format name, as accepted by ``read_log(..., format=name)``.
    matches : callable
        ``matches(path: Path) -> bool``: whether this reader handles the file.
    read : callable
        ``read(path, selectors: list[str], time: str | None) -> {selector: (t, values)}``,
        raw per-channel timestamps (s) and values, shape ``(n,)`` each, no resampling. A
        channel may be ``(t, values, {"unit": "deg"})`` to declare the unit the file states.
    inspect : callable
        ``inspect(path) -> {"format": str, "channels": {selector: {"n", "t0", "t1",
        "rate_hz"}}}`` (optionally ``"gaps"`` per channel, see :func:`channel_summary`).

    Examples
    --------
    >>> import numpy as np
    >>> register_reader("demo", lambda p: p.suffix == ".demo",
    ...                 lambda p, sel, time: {s: (np.arange(3.0), np.zeros(3)) for s in sel},
    ...                 lambda p: {"format": "demo", "channels": {}})
    >>> "demo" in registered_readers()
    True
    >>> _ = _READERS.pop("demo")
    """
    if not isinstance(name, str) or not name:
        raise InputError("register_reader: name must be a non-empty string")
    for what, fn in (("matches", matches), ("read", read), ("inspect", inspect)):
        if not callable(fn):
            raise InputError(f"register_reader({name!r}): {what} must be callable")
    _READERS[name] = Reader(name, matches, read, inspect)


def registered_readers() -> list[str]:
    """Names of the readers registered so far (lazy modules not yet imported are absent)."""
    return list(_READERS)


def _import_reader_module(module: str, fmt: str, extra: str | None, path: Path) -> None:
    try:
        importlib.import_module(module)
    except ImportError as exc:
        if extra is None:
            raise
        pkg = _EXTRA_PKG.get(extra, extra)
        raise ImportError(f"{path}: reading {fmt} files needs {pkg}: "
                          f"pip install 'auvsid[{extra}]' ({exc})") from None


def _is_ros2_dir(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


def find_reader(path, format: str | None = None) -> Reader:
    """The reader for ``path`` (by ``format`` name, else by suffix), importing it lazily.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    InputError
        No reader for this file or format.
    ImportError
        The reader's optional backend is missing (the message names the extra).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if format is not None:
        if format not in _READERS:
            for fmt, module, _suf, extra in _LAZY:
                if fmt == format:
                    _import_reader_module(module, fmt, extra, path)
        if format not in _READERS:
            known = sorted({f for f, *_ in _LAZY} | set(_READERS))
            raise InputError(f"{path}: unknown format {format!r} (known: {', '.join(known)})")
        return _READERS[format]
    for reader in reversed(list(_READERS.values())):  # user registrations win
        if reader.matches(path):
            return reader
    suffix = path.suffix.lower()
    for fmt, module, suffixes, extra in _LAZY:
        if suffix in suffixes or (fmt == "rosbag2" and _is_ros2_dir(path)):
            _import_reader_module(module, fmt, extra, path)
            for reader in reversed(list(_READERS.values())):
                if reader.matches(path):
                    return reader
    raise InputError(f"{path}: no reader for this file (suffix {suffix or 'none'!r}); "
                     f"pass format= one of {', '.join(sorted({f for f, *_ in _LAZY}))}")


# ---------------------------------------------------------------------------- selectors
_INDEX_RE = re.compile(r"^(?P<name>.*?)\[(?P<idx>[^\[\]]*)\]$")


def parse_index(selector: str) -> tuple[str, tuple[int, ...] | None]:
    """Split ``"name[2]"`` / ``"nu[:,0]"`` / ``"g/v[1,3]"`` into ``(name, column index)``.

    A single integer or ``":,j"`` selects column ``j`` of a 2-D variable; ``"i,j"`` indexes a
    3-D variable after the time axis. No brackets gives ``(selector, None)``.

    Examples
    --------
    >>> parse_index("nu[:,0]"), parse_index("u[2]"), parse_index("u")
    (('nu', (0,)), ('u', (2,)), ('u', None))
    """
    m = _INDEX_RE.match(selector.strip())
    if m is None:
        return selector.strip(), None
    parts = [p.strip() for p in m["idx"].split(",")]
    if parts and parts[0] == ":":
        parts = parts[1:]
    try:
        idx = tuple(int(p) for p in parts)
    except ValueError:
        raise InputError(f"selector {selector!r}: index must be integers, e.g. name[2] "
                         f"or name[:,2]") from None
    if not idx:
        raise InputError(f"selector {selector!r}: empty index")
    return m["name"], idx


def select_columns(path, selector: str, name: str, arr: np.ndarray,
                   idx: tuple[int, ...] | None) -> np.ndarray:
    """Apply a parsed index to a variable whose axis 0 is time; returns shape ``(n,)``."""
    arr = np.asarray(arr)
    if idx is None:
        if arr.ndim == 1:
            return arr
        if arr.ndim == 2 and arr.shape[1] == 1:
            return arr[:, 0]
        raise InputError(f"{path}: {name!r} has shape {arr.shape}; select one column, e.g. "
                         f"'{name}[:,0]'")
    if arr.ndim != 1 + len(idx):
        raise InputError(f"{path}: selector {selector!r} gives {len(idx)} index(es) but "
                         f"{name!r} has shape {arr.shape} (axis 0 is time)")
    for ax, (i, size) in enumerate(zip(idx, arr.shape[1:], strict=True), start=1):
        if not -size <= i < size:
            raise InputError(f"{path}: selector {selector!r}: index {i} out of range for axis "
                             f"{ax} of {name!r} (shape {arr.shape})")
    return arr[(slice(None), *idx)]


# ---------------------------------------------------------------------------- units
# canonical unit and factor to it (docs/conventions.md: rpm, rad, m/s, rad/s)
_UNITS: dict[str, tuple[str, float]] = {
    "rad": ("rad", 1.0), "radian": ("rad", 1.0), "radians": ("rad", 1.0),
    "deg": ("rad", math.pi / 180.0), "degree": ("rad", math.pi / 180.0),
    "degrees": ("rad", math.pi / 180.0),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0), "mrad/s": ("rad/s", 1e-3),
    "rpm": ("rpm", 1.0), "rps": ("rpm", 60.0), "1/s": ("rpm", 60.0), "hz": ("rpm", 60.0),
    "m/s": ("m/s", 1.0), "knot": ("m/s", 1852.0 / 3600.0), "knots": ("m/s", 1852.0 / 3600.0),
    "kn": ("m/s", 1852.0 / 3600.0), "cm/s": ("m/s", 0.01),
    "m": ("m", 1.0), "km": ("m", 1000.0), "cm": ("m", 0.01),
    "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6), "ns": ("s", 1e-9),
    "n": ("N", 1.0), "nm": ("N·m", 1.0), "n·m": ("N·m", 1.0), "n m": ("N·m", 1.0),
    "": ("", 1.0), "1": ("", 1.0), "-": ("", 1.0),
}
_ALIASES = {"degree/s": "deg/s", "deg s-1": "deg/s", "rad s-1": "rad/s", "m s-1": "m/s",
            "degrees/s": "deg/s", "radians/s": "rad/s", "revolutions per minute": "rpm",
            "sec": "s", "second": "s", "seconds": "s"}
# unit assumed from the channel's name when neither the file nor units= say (REMUS naming,
# docs/conventions.md); the assumption is recorded in meta and checked by the degree heuristic.
_BY_NAME = {"u": "m/s", "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s",
            "phi": "rad", "theta": "rad", "psi": "rad", "n": "rpm", "n_cmd": "rpm",
            "cmd_n": "rpm", "delta_r": "rad", "delta_s": "rad", "delta_r_cmd": "rad",
            "delta_s_cmd": "rad", "cmd_delta_r": "rad", "cmd_delta_s": "rad"}


def _norm_unit(unit: str) -> str:
    u = str(unit).strip().lower()
    return _ALIASES.get(u, u)


def convert_units(values: np.ndarray, unit: str) -> tuple[np.ndarray, str, float]:
    """Convert ``values`` from ``unit`` to the canonical unit (deg→rad, deg/s→rad/s, rps→rpm).

    Returns ``(converted, canonical unit, factor)``; unknown units raise :class:`InputError`.

    Examples
    --------
    >>> convert_units([180.0], "deg")[1:]
    ('rad', 0.017453292519943295)
    """
    key = _norm_unit(unit)
    if key not in _UNITS:
        raise InputError(f"unknown unit {unit!r} (known: deg, rad, deg/s, rad/s, rpm, rps, "
                         f"m/s, knots, m, s)")
    canon, factor = _UNITS[key]
    return np.asarray(values, dtype=float) * factor, canon, factor


def _degree_heuristic(values: np.ndarray, unit: str, name: str = "") -> str | None:
    """A warning text when values in rad or rad/s look like degrees (or rpm like rps)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    peak = float(np.max(np.abs(finite)))
    if unit == "rad" and peak > 2.0 * math.pi + 1e-9:
        return f"peaks at {peak:.3g} rad (> 2π): looks like degrees"
    if unit == "rad" and "delta" in name and peak > 1.0:  # beyond a fin's travel (~0.4 rad)
        return f"peaks at {peak:.3g} rad, beyond any fin's travel: looks like degrees"
    if unit == "rpm" and 1.0 < peak < 100.0:  # REMUS 100 runs at ~1500 rpm (Prestero 2001)
        return f"peaks at {peak:.3g} rpm: looks like rps or rad/s"
    if unit == "rad/s" and peak > 6.0:  # 6 rad/s = 344 deg/s: beyond an AUV's rates
        return f"peaks at {peak:.3g} rad/s: looks like deg/s"
    return None


# ---------------------------------------------------------------------------- kernels
def find_gaps(t: np.ndarray, max_gap: float) -> np.ndarray:
    """Intervals ``[t_k, t_{k+1}]`` longer than ``max_gap``, shape ``(n_gaps, 2)``.

    Examples
    --------
    >>> find_gaps([0.0, 0.1, 0.2, 1.2], 0.5).tolist()
    [[0.2, 1.2]]
    """
    t = np.asarray(t, dtype=float)
    d = np.diff(t)
    k = np.flatnonzero(d > max_gap)
    return np.column_stack([t[k], t[k + 1]]) if k.size else np.zeros((0, 2))


def nan_runs(values: np.ndarray) -> np.ndarray:
    """Index runs ``[start, stop)`` of consecutive NaN values, shape ``(n_runs, 2)``."""
    bad = np.isnan(np.asarray(values, dtype=float)).astype(np.int8)
    edges = np.diff(np.concatenate([[0], bad, [0]]))
    return np.column_stack([np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)])


def resample_zoh(t_src: np.ndarray, x: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Zero-order hold: ``x(t) = x_k`` for ``t_k <= t < t_{k+1}`` (a command holds until the
    next one). Grid points before ``t_src[0]`` are an error of the caller.

    Examples
    --------
    >>> resample_zoh(np.array([0.0, 1.0]), np.array([5.0, 7.0]), np.array([0.0, 0.5, 1.0]))
    array([5., 5., 7.])
    """
    tol = 1e-9 * max(1.0, float(np.max(np.abs(t_grid)))) if t_grid.size else 0.0
    k = np.searchsorted(t_src, t_grid + tol, side="right") - 1  # last sample at or before t
    return np.asarray(x, dtype=float)[np.clip(k, 0, len(t_src) - 1)]


def resample_linear(t_src: np.ndarray, x: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Linear interpolation ``x(t) = x_k + (t - t_k)(x_{k+1} - x_k)/(t_{k+1} - t_k)``.

    Examples
    --------
    >>> resample_linear(np.array([0.0, 1.0]), np.array([5.0, 7.0]), np.array([0.25]))
    array([5.5])
    """
    return np.interp(t_grid, t_src, np.asarray(x, dtype=float))


def channel_summary(t: np.ndarray, gap_factor: float = 5.0) -> dict:
    """``{"n", "t0", "t1", "rate_hz", "gaps"}`` of one channel's timestamps, the gaps being the
    intervals over ``gap_factor`` times the median interval (what ``auvsid inspect`` shows).

    Examples
    --------
    >>> s = channel_summary([0.0, 0.1, 0.2, 0.3, 2.0])
    >>> s["n"], round(s["rate_hz"], 6), s["gaps"]
    (5, 10.0, [[0.3, 2.0]])
    """
    t = np.asarray(t, dtype=float)
    n = int(t.size)
    if n == 0:
        return {"n": 0, "t0": None, "t1": None, "rate_hz": 0.0, "gaps": []}
    finite = np.isfinite(t)
    faults = {"nan": int((~finite).sum())}  # time faults: NaN/inf stamps, steps back, repeats
    t = t[finite]
    d = np.diff(t)
    faults.update(backwards=int((d < 0).sum()), repeated=int((d == 0).sum()))
    out_faults = {"time_faults": faults} if any(faults.values()) else {}
    if t.size == 0:
        return {"n": n, "t0": None, "t1": None, "rate_hz": 0.0, "gaps": [], **out_faults}
    med = float(np.median(d[d > 0])) if (d > 0).any() else 0.0
    gaps = find_gaps(t, gap_factor * med).tolist() if med > 0 else []
    return {"n": n, "t0": float(t[0]), "t1": float(t[-1]),
            "rate_hz": (1.0 / med) if med > 0 else 0.0, "gaps": gaps, **out_faults}


# ---------------------------------------------------------------------------- pipeline
def _names(path, kind: str, sel) -> list[str]:
    if sel is None:
        return []
    if isinstance(sel, str):
        sel = [sel]
    out = [str(s) for s in sel]
    if len(set(out)) != len(out):
        raise InputError(f"{path}: {kind} repeat a channel: {out}")
    return out


def _call_reader(reader: Reader, path: Path, selectors: list[str], time):
    try:
        return reader.read(path, selectors, time)
    except (InputError, FileNotFoundError, ImportError):
        raise
    except Exception as exc:  # a backend's parse error: one line naming the file
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"{path}: corrupted or unreadable {reader.name} file "
                         f"({type(exc).__name__}: {msg})") from None


_TIME_KEYS = ("t", "time", "timestamp")


def _prepare(path, channels: dict, selectors, units, nan: str, time=None):
    """Check, clean and convert each raw channel; returns {sel: (t, x)}, units, notes."""
    out, unit_out, notes = {}, {}, {"unit_conversions": {}, "unit_source": {},
                                    "nan_dropped": {}, "unit_warnings": {}, "time_offset": 0.0,
                                    "time_unit": "s"}
    units = dict(units or {})
    t_factor = 1.0
    for key in ([time] if time is not None else []) + list(_TIME_KEYS):
        if key in units and key not in selectors:  # units={"t": "ms"}: the time column's unit
            t_unit = units.pop(key)
            canon = _UNITS.get(_norm_unit(t_unit), ("?", 1.0))
            if canon[0] != "s":
                raise InputError(f"{path}: time unit {t_unit!r} is not a unit of time "
                                 f"(s, ms, us, ns)")
            t_factor = canon[1]
            notes["time_unit"] = t_unit
            break
    unknown = set(units) - set(selectors)
    if unknown:
        raise InputError(f"{path}: units= names channels not read: {sorted(unknown)}")
    for sel in selectors:
        if sel not in channels:
            raise InputError(f"{path}: reader returned no channel {sel!r}")
        ch = channels[sel]
        info = ch[2] if len(ch) > 2 and ch[2] else {}
        if info.get("time_offset"):  # e.g. the alog LOGSTART epoch: t + offset is absolute
            notes["time_offset"] = float(info["time_offset"])
        t = np.asarray(ch[0], dtype=float).ravel() * t_factor
        try:
            x = np.asarray(ch[1], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: channel {sel!r} is not numeric") from None
        if x.ndim != 1:
            raise InputError(f"{path}: channel {sel!r} has shape {x.shape}; select one column")
        if t.size != x.size:
            raise InputError(f"{path}: channel {sel!r} has {t.size} times but {x.size} values")
        if t.size < 2:
            raise InputError(f"{path}: channel {sel!r} has {t.size} sample(s); need >= 2")
        if not np.all(np.isfinite(t)):
            k = int(np.flatnonzero(~np.isfinite(t))[0])
            raise InputError(f"{path}: time of channel {sel!r} is NaN/inf at sample {k}")
        d = np.diff(t)
        if np.any(d <= 0):
            k = int(np.flatnonzero(d <= 0)[0])
            what = "repeats" if d[k] == 0 else "goes back"
            raise InputError(f"{path}: non-monotonic time in channel {sel!r}: time {what} at "
                             f"sample {k + 1} ({t[k]:.6g} s -> {t[k + 1]:.6g} s)")
        if np.any(np.isinf(x)):
            k = int(np.flatnonzero(np.isinf(x))[0])
            raise InputError(f"{path}: channel {sel!r} is infinite at t={t[k]:.6g} s")
        runs = nan_runs(x)
        if runs.size:
            if nan == "refuse":
                a, b = runs[0]
                raise InputError(
                    f"{path}: NaN burst in channel {sel!r}: {b - a} sample(s) at "
                    f"t={t[a]:.6g}..{t[b - 1]:.6g} s ({len(runs)} burst(s) in all); "
                    f"pass nan='drop' to drop them (then gaps apply)")
            keep = ~np.isnan(x)
            notes["nan_dropped"][sel] = [[float(t[a]), float(t[b - 1]), int(b - a)]
                                         for a, b in runs]
            t, x = t[keep], x[keep]
            if t.size < 2:
                raise InputError(f"{path}: channel {sel!r} is all NaN")
        declared = info.get("unit")
        declared = None if declared in (None, "") else str(declared)
        given = units.get(sel)
        if given is not None and declared is not None:
            gk, dk = _norm_unit(given), _norm_unit(declared)
            if gk not in _UNITS:
                convert_units(x[:1], given)  # raises the unknown-unit error
            if dk in _UNITS and gk != dk:
                raise InputError(f"{path}: unit mismatch for {sel!r}: the file says "
                                 f"{declared!r}, units= says {given!r}")
        base = sel.split(":")[-1].split("/")[-1]
        if given is not None and base in _BY_NAME and _norm_unit(given) in _UNITS:
            want = _UNITS[_BY_NAME[base]][0]
            got = _UNITS[_norm_unit(given)][0]
            if got != want:  # e.g. q given in deg: a rate needs deg/s
                raise InputError(f"{path}: unit mismatch for {sel!r}: {given!r} is a unit of "
                                 f"{got or 'nothing'}, the channel is in {want}")
        unit, source = (given, "units=") if given is not None else (
            (declared, "file") if declared is not None else (None, None))
        if unit is None:
            if base in _BY_NAME:
                unit, source = _BY_NAME[base], "assumed from the name"
        if unit is not None:
            try:
                x, canon, factor = convert_units(x, unit)
            except InputError as exc:
                raise InputError(f"{path}: channel {sel!r}: {exc}") from None
            if factor != 1.0:
                notes["unit_conversions"][sel] = {"from": unit, "to": canon, "factor": factor}
            warn = _degree_heuristic(x, canon, base)
            if warn:
                notes["unit_warnings"][sel] = warn
                warnings.warn(f"{path}: channel {sel!r} ({source}: {unit}) {warn}; pass "
                              f"units={{{sel!r}: 'deg'}} if so", UserWarning, stacklevel=4)
            unit_out[sel] = canon
            notes["unit_source"][sel] = source
        else:
            unit_out[sel] = ""
            notes["unit_source"][sel] = "unknown"
        out[sel] = (t, x)
    return out, unit_out, notes


def _spans(path, prepared, outputs, dt, max_gap, gaps, t_range):
    """The common span, dt, gap intervals (union over channels) and gap-free segments."""
    if dt is None:
        diffs = np.concatenate([np.diff(prepared[s][0]) for s in (outputs or list(prepared))])
        dt = float(np.median(diffs))  # median interval of the outputs
        dt_source = "median interval of the outputs"
        if np.max(np.abs(diffs - dt)) < 1e-3 * dt:  # evenly logged: the mean interval is
            ts = [prepared[s][0] for s in (outputs or list(prepared))]  # free of the rounding
            dt = float(np.mean([(t[-1] - t[0]) / (t.size - 1) for t in ts]))  # of epoch times
            dt_source = "mean interval of the evenly logged outputs"
    else:
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"{path}: dt must be positive, got {dt}")
        dt_source = "given"
    if max_gap is None:  # 5·dt, or 5 median intervals of a channel logged slower than dt
        limits = {s: 5.0 * max(dt, float(np.median(np.diff(c[0]))))
                  for s, c in prepared.items()}
        limit_source = "5 x max(dt, the channel's median interval)"
    else:
        if not float(max_gap) > 0:
            raise InputError(f"{path}: max_gap must be positive, got {max_gap}")
        limits = dict.fromkeys(prepared, float(max_gap))
        limit_source = "given"
    lo = max(float(c[0][0]) for c in prepared.values())
    hi = min(float(c[0][-1]) for c in prepared.values())
    if hi <= lo:
        raise InputError(f"{path}: the channels do not overlap in time "
                         f"(common span {lo:.6g}..{hi:.6g} s)")
    if t_range is not None:
        r0, r1 = (-np.inf if t_range[0] is None else float(t_range[0]),
                  np.inf if t_range[1] is None else float(t_range[1]))
        if not (max(lo, r0) < min(hi, r1)):
            raise InputError(f"{path}: empty time range {t_range}: the data span "
                             f"{lo:.6g}..{hi:.6g} s")
        lo, hi = max(lo, r0), min(hi, r1)
    found = []
    for sel, (t, _x) in prepared.items():
        for a, b in find_gaps(t, limits[sel]):
            if b > lo and a < hi:
                found.append((float(a), float(b), sel))
    found.sort()
    if found and gaps == "refuse":
        a, b, sel = found[0]
        raise InputError(f"{path}: gap of {b - a:.6g} s in channel {sel!r} at t={a:.6g}..{b:.6g}"
                         f" s (> max_gap {limits[sel]:.6g} s; {len(found)} gap(s) in all); pass "
                         f"gaps='split' or read_segments() to split there")
    merged: list[list] = []
    for a, b, sel in found:  # union of the gap intervals
        if merged and a < merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
            merged[-1][2].append(sel)
        else:
            merged.append([a, b, [sel]])
    segs, start = [], lo
    for a, b, _s in merged:
        segs.append((start, min(a, hi)))
        start = max(b, lo)
    segs.append((start, hi))
    short = [[a, b] for a, b in segs if b - a < dt]  # runs shorter than one step: listed
    segs = [(a, b) for a, b in segs if b - a >= dt]
    if not segs:
        raise InputError(f"{path}: no gap-free segment of at least one dt ({dt:g} s)")
    info = {"dt": dt, "dt_source": dt_source, "max_gap": limits,
            "max_gap_source": limit_source, "span": [lo, hi],
            "gaps": [[a, b, s] for a, b, s in merged], "dropped_short_runs": short}
    return dt, segs, info


_GRID_TOL = 1e-4  # samples within 1e-4 dt of the grid are on it (rounding of float epoch stamps)


def _grid(prepared, a: float, b: float, dt: float) -> tuple[np.ndarray, bool]:
    """Uniform grid on [a, b]; the channels' own timestamps when they all lie on it."""
    n = int(math.floor((b - a) / dt + 1e-9)) + 1
    grid = a + dt * np.arange(n)
    tol = _GRID_TOL * dt
    for t, _x in prepared.values():
        i = np.searchsorted(t, a - tol)
        seg = t[i:i + n]
        if seg.size != n or np.max(np.abs(seg - grid)) > tol:
            return grid, False
    first = next(iter(prepared.values()))[0]
    i = int(np.searchsorted(first, a - tol))
    return first[i:i + n].copy(), True


def _build(path, prepared, inputs, outputs, dt, a, b, units_out, base_meta) -> IOData:
    t, on_grid = _grid(prepared, a, b, dt)
    method = {}
    cols_u, cols_y = [], []
    for sel in inputs + outputs:
        ts, xs = prepared[sel]
        if on_grid:
            i = int(np.searchsorted(ts, t[0] - _GRID_TOL * dt))
            col = xs[i:i + t.size].copy()
            method[sel] = "none (samples on the grid)"
        elif sel in inputs:
            col = resample_zoh(ts, xs, t)
            method[sel] = "zero-order hold"
        else:
            col = resample_linear(ts, xs, t)
            method[sel] = "linear interpolation"
        (cols_u if sel in inputs else cols_y).append(col)
    n = t.size
    u = np.column_stack(cols_u) if cols_u else np.zeros((n, 0))
    y = np.column_stack(cols_y) if cols_y else np.zeros((n, 0))
    meta = dict(base_meta)
    meta["resampling"] = method
    meta["segment"] = [float(t[0]), float(t[-1])]
    return IOData(t, u, y, float(dt), list(inputs), list(outputs),
                  {s: units_out[s] for s in inputs + outputs}, meta)


def _segments(path, inputs, outputs, time, dt, format, units, gaps, max_gap, t_range, nan):
    path = Path(path)
    if gaps not in ("refuse", "split"):
        raise InputError(f"{path}: gaps must be 'refuse' or 'split', got {gaps!r}")
    if nan not in ("refuse", "drop"):
        raise InputError(f"{path}: nan must be 'refuse' or 'drop', got {nan!r}")
    inputs = _names(path, "inputs", inputs)
    outputs = _names(path, "outputs", outputs)
    if not inputs and not outputs:
        raise InputError(f"{path}: no channels asked (give inputs= and/or outputs=)")
    both = set(inputs) & set(outputs)
    if both:
        raise InputError(f"{path}: channels both input and output: {sorted(both)}")
    reader = find_reader(path, format)
    selectors = inputs + outputs
    raw = _call_reader(reader, path, selectors, time)
    prepared, units_out, notes = _prepare(path, raw, selectors, units, nan, time)
    dt, segs, info = _spans(path, prepared, outputs, dt, max_gap, gaps, t_range)
    base = {"source": str(path), "format": reader.name, "inputs": inputs, "outputs": outputs,
            "time": time, "units": dict(units or {}), **notes, **info,
            "t_range": None if t_range is None else list(t_range),
            "n_raw": {s: int(prepared[s][0].size) for s in selectors},
            "segments": [[a, b] for a, b in segs]}
    return [_build(path, prepared, inputs, outputs, dt, a, b, units_out, base)
            for a, b in segs]


def read_log(path, inputs, outputs, time=None, dt=None, *, format=None, units=None,
             gaps="refuse", max_gap=None, t_range=None, nan="refuse") -> IOData:
    """Read channels of a log onto one uniform grid.

    Parameters
    ----------
    path : str or Path
        Log file (CSV, Parquet, NPZ, NetCDF, HDF5, MOOS ``.alog``, ROS bag, PX4 ``.ulg``,
        ArduPilot/ArduSub DataFlash ``.bin`` and MAVLink ``.tlog``).
    inputs, outputs : list of str
        Channel selectors (a CSV column ``"u"``, NPZ ``"u[2]"``, NetCDF ``"nu[:,0]"``, ROS
        ``"/topic:field[i]"``, alog ``"DESIRED_RUDDER"``, DataFlash/tlog ``"RCOU.C1"``,
        ``"ATTITUDE.roll"``). Inputs are zero-order held, outputs
        linearly interpolated onto the grid.
    time : str, optional
        Time column/variable where the format has one (default ``t``/``time``).
    dt : float, optional
        Grid step, s (default: the median interval of the outputs; recorded in meta).
    format : str, optional
        Reader name (default: from the suffix).
    units : dict, optional
        Units as logged, e.g. ``{"delta_r_cmd": "deg"}``: converted to rad, rad/s, rpm, m/s.
        A unit differing from one the file declares is an error. The key of the time column
        (``time``, or ``"t"``) gives the time unit, e.g. ``{"t": "ms"}``.
    gaps : {"refuse", "split"}
        A gap longer than ``max_gap`` is an error, or splits the record: ``read_log`` then
        returns the longest segment and lists all in ``meta["segments"]`` (see
        :func:`read_segments` for every segment).
    max_gap : float, optional
        Longest interval between two samples of a channel that is not a gap, s. Default
        ``5 * max(dt, median interval of the channel)``: 5·dt, and 5 of its own intervals for
        a channel logged slower than the grid (commands at 2 Hz on a 10 Hz grid are held, not
        refused). The limits used are in ``meta["max_gap"]``.
    t_range : (float, float), optional
        Keep ``t0 <= t <= t1`` (None for an open end).
    nan : {"refuse", "drop"}
        NaN values are an error naming their time, or are dropped: the grid then holds
        (inputs) or interpolates (outputs) across a drop shorter than ``max_gap`` and splits or
        refuses at a longer one, the drops listed in ``meta["nan_dropped"]``.

    Returns
    -------
    IOData
        ``t (N,)``, ``u (N, m)``, ``y (N, l)``, ``dt``, names, units, meta.

    Raises
    ------
    FileNotFoundError, InputError, ImportError
        One line naming the file and the problem; ImportError names the extra to install.

    Examples
    --------
    >>> from auvsid.io import example_log_path, read_log
    >>> d = read_log(example_log_path(), ["n_cmd", "delta_r_cmd", "delta_s_cmd"],
    ...              ["u", "v", "w", "p", "q", "r"])
    >>> d.u.shape[1], d.y.shape[1], round(d.dt, 6)
    (3, 6, 0.1)
    """
    segs = _segments(path, inputs, outputs, time, dt, format, units, gaps, max_gap, t_range,
                     nan)
    best = max(range(len(segs)), key=lambda i: len(segs[i]))
    out = segs[best]
    out.meta["segment_index"] = best
    return out


def read_segments(path, inputs, outputs, time=None, dt=None, *, format=None, units=None,
                  max_gap=None, t_range=None, nan="refuse") -> list[IOData]:
    """Every gap-free segment of a log as its own :class:`IOData` (same grid rules as
    :func:`read_log` with ``gaps="split"``).

    Examples
    --------
    >>> from auvsid.io import example_log_path, read_segments
    >>> len(read_segments(example_log_path(), ["n_cmd"], ["u"]))
    1
    """
    segs = _segments(path, inputs, outputs, time, dt, format, units, "split", max_gap,
                     t_range, nan)
    for i, s in enumerate(segs):
        s.meta["segment_index"] = i
    return segs


def inspect_log(path, format=None) -> dict:
    """Channels of a log with sample count, rate (Hz), time span and gaps.

    Returns
    -------
    dict
        ``{"path", "format", "channels": {selector: {"n", "t0", "t1", "rate_hz", "gaps"}}}``
        plus reader-specific keys.

    Examples
    --------
    >>> from auvsid.io import example_log_path, inspect_log
    >>> info = inspect_log(example_log_path())
    >>> info["format"], round(info["channels"]["u"]["rate_hz"], 6)
    ('csv', 10.0)
    """
    path = Path(path)
    reader = find_reader(path, format)
    try:
        info = dict(reader.inspect(path))
    except (InputError, FileNotFoundError, ImportError):
        raise
    except Exception as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"{path}: corrupted or unreadable {reader.name} file "
                         f"({type(exc).__name__}: {msg})") from None
    info["path"] = str(path)
    info.setdefault("format", reader.name)
    chans = info.setdefault("channels", {})
    for c in chans.values():
        c.setdefault("gaps", [])
    return info
