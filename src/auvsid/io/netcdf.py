"""NetCDF and HDF5 readers (``docs/io.md``): NetCDF3 through ``scipy.io.netcdf_file``;
HDF5 and NetCDF4 (an HDF5 file) through h5py (the ``hdf5`` extra, imported lazily).

Selectors: a variable ``"u"``, a column ``"nu[:,0]"`` / ``"nu[0]"`` (axis 0 is time), an HDF5
path ``"nav/nu[2]"``. The time of a variable is, in order: the variable named by ``time=``;
its first dimension's coordinate variable (NetCDF3) or dimension scale (NetCDF4/HDF5); a
``t``/``time`` variable next to it or at the root. ``units`` attributes are declared units
(time: ``s``, ``ms``, ``seconds since ...``); ``_FillValue`` becomes NaN and ``scale_factor`` /
``add_offset`` are applied (CF conventions).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.io.core import channel_summary, parse_index, register_reader, select_columns

__all__ = ["inspect_hdf5", "inspect_netcdf", "read_hdf5", "read_netcdf"]

_TIME_NAMES = ("t", "time", "Time", "TIME", "timestamp")
_TIME_FACTORS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3,
                 "millisecond": 1e-3, "milliseconds": 1e-3, "us": 1e-6, "microseconds": 1e-6,
                 "ns": 1e-9, "nanoseconds": 1e-9, "min": 60.0, "minutes": 60.0,
                 "h": 3600.0, "hours": 3600.0, "": 1.0}


def _text(v) -> str | None:
    if v is None:
        return None
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray):
        return _text(v.item()) if v.size == 1 else None
    return str(v)


def _time_factor(path, name: str, unit: str | None) -> float:
    if unit is None:
        return 1.0
    base = unit.strip().lower().split(" since ")[0].strip()
    if base not in _TIME_FACTORS:
        raise InputError(f"{path}: time variable {name!r} has units {unit!r}, not a time unit")
    return _TIME_FACTORS[base]


def _cf(arr, attrs) -> np.ndarray:
    """CF decoding: ``_FillValue``/``missing_value`` -> NaN, ``x * scale_factor + add_offset``."""
    x = np.asarray(arr, dtype=float)
    for key in ("_FillValue", "missing_value"):
        fv = attrs.get(key)
        if fv is not None:
            x = np.where(x == float(np.asarray(fv).ravel()[0]), np.nan, x)
    if "scale_factor" in attrs:
        x = x * float(np.asarray(attrs["scale_factor"]).ravel()[0])
    if "add_offset" in attrs:
        x = x + float(np.asarray(attrs["add_offset"]).ravel()[0])
    return x


def _magic(path: Path) -> bytes:
    with path.open("rb") as fh:
        return fh.read(8)


# ---------------------------------------------------------------------------- NetCDF3
def _open_nc3(path: Path):
    from scipy.io import netcdf_file

    try:
        return netcdf_file(path, "r", mmap=False)
    except Exception as exc:
        raise InputError(f"{path}: corrupted or truncated NetCDF file ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())})") from None


def _nc3_attrs(var) -> dict:
    return dict(var._attributes)


def _nc3_time(path, f, var, name, time) -> tuple[np.ndarray, str]:
    names = list(f.variables)
    if time is not None:
        if time not in f.variables:
            raise InputError(f"{path}: no time variable {time!r} (variables: {', '.join(names)})")
        tn = time
    elif var.dimensions and var.dimensions[0] in f.variables and var.dimensions[0] != name:
        tn = var.dimensions[0]
    else:
        tn = next((c for c in _TIME_NAMES if c in f.variables), None)
        if tn is None:
            raise InputError(f"{path}: no time for {name!r} (no coordinate variable, no t/time "
                             f"variable); pass time= one of: {', '.join(names)}")
    tv = f.variables[tn]
    attrs = _nc3_attrs(tv)
    t = np.asarray(tv.data, dtype=float).ravel()
    return t * _time_factor(path, tn, _text(attrs.get("units"))), tn


def read_netcdf(path, selectors, time=None) -> dict:
    """Variables of a NetCDF file (NetCDF3 by scipy; a NetCDF4/HDF5 file goes to h5py)."""
    path = Path(path)
    if _magic(path).startswith(b"\x89HDF"):
        return read_hdf5(path, selectors, time)
    f = _open_nc3(path)
    try:
        out = {}
        for sel in selectors:
            name, idx = parse_index(sel)
            if name not in f.variables:
                raise InputError(f"{path}: no variable {name!r} (available: "
                                 f"{', '.join(sorted(f.variables))})")
            var = f.variables[name]
            attrs = _nc3_attrs(var)
            t, _tn = _nc3_time(path, f, var, name, time)
            x = select_columns(path, sel, name, _cf(var.data, attrs), idx)
            out[sel] = (t, x, {"unit": _text(attrs.get("units"))})
        return out
    finally:
        f.close()


def inspect_netcdf(path) -> dict:
    path = Path(path)
    if _magic(path).startswith(b"\x89HDF"):
        return inspect_hdf5(path)
    f = _open_nc3(path)
    try:
        chans = {}
        times = set()
        for name, var in f.variables.items():
            if not var.dimensions or var.data.dtype.kind not in "fiu":
                continue
            try:
                t, tn = _nc3_time(path, f, var, name, None)
            except InputError:
                continue
            if tn == name:
                continue
            times.add(tn)
            attrs = _nc3_attrs(var)
            shape = var.data.shape
            for j in range(int(np.prod(shape[1:])) if len(shape) > 1 else 1):
                sel = name if len(shape) == 1 else \
                    f"{name}[:,{','.join(map(str, np.unravel_index(j, shape[1:])))}]"
                s = channel_summary(t)
                s["unit"] = _text(attrs.get("units")) or ""
                chans[sel] = s
        for tn in times:
            chans.pop(tn, None)
        return {"format": "netcdf3", "time": sorted(times), "channels": chans}
    finally:
        f.close()


# ---------------------------------------------------------------------------- HDF5
def _h5py(path):
    try:
        import h5py
    except ImportError:
        raise ImportError(f"{path}: reading HDF5/NetCDF4 needs h5py: pip install "
                          f"'auvsid[hdf5]'") from None
    return h5py


def _open_h5(path: Path):
    h5py = _h5py(path)
    try:
        return h5py, h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"{path}: corrupted or truncated HDF5 file "
                         f"({' '.join(str(exc).split())})") from None


def _h5_datasets(h5py, f) -> list[str]:
    names = []
    f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    return names


def _h5_attrs(ds) -> dict:
    return {k: ds.attrs[k] for k in ds.attrs}


def _h5_time(path, h5py, f, ds, name, time) -> tuple[np.ndarray, str]:
    group = name.rsplit("/", 1)[0] if "/" in name else ""
    cands = []
    if time is not None:
        cands = [time, f"{group}/{time}" if group else time]
    else:
        try:
            if len(ds.dims[0]):
                scale = ds.dims[0][0]
                if scale.name.lstrip("/") != name:
                    cands.append(scale.name.lstrip("/"))
        except (RuntimeError, ValueError, IndexError, TypeError):
            pass
        cands += [f"{group}/{c}" if group else c for c in _TIME_NAMES]
        cands += list(_TIME_NAMES)
    for c in cands:
        obj = f.get(c)
        if isinstance(obj, h5py.Dataset) and c.lstrip("/") != name:
            t = np.asarray(obj[()], dtype=float).ravel()
            unit = _text(_h5_attrs(obj).get("units"))
            return t * _time_factor(path, c, unit), c.lstrip("/")
    what = f"no time variable {time!r}" if time is not None else f"no time for {name!r}"
    raise InputError(f"{path}: {what} (datasets: {', '.join(_h5_datasets(h5py, f))})")


def read_hdf5(path, selectors, time=None) -> dict:
    """Datasets of an HDF5 (or NetCDF4) file by path, e.g. ``"nav/nu[2]"``."""
    path = Path(path)
    h5py, f = _open_h5(path)
    with f:
        out = {}
        for sel in selectors:
            name, idx = parse_index(sel)
            name = name.lstrip("/")
            ds = f.get(name)
            if not isinstance(ds, h5py.Dataset):
                raise InputError(f"{path}: no dataset {name!r} (available: "
                                 f"{', '.join(_h5_datasets(h5py, f))})")
            attrs = _h5_attrs(ds)
            t, _tn = _h5_time(path, h5py, f, ds, name, time)
            try:
                data = ds[()]
            except OSError as exc:
                raise InputError(f"{path}: corrupted or truncated HDF5 dataset {name!r} "
                                 f"({' '.join(str(exc).split())})") from None
            x = select_columns(path, sel, name, _cf(data, attrs), idx)
            out[sel] = (t, x, {"unit": _text(attrs.get("units"))})
        return out


def inspect_hdf5(path) -> dict:
    path = Path(path)
    h5py, f = _open_h5(path)
    with f:
        chans, times = {}, set()
        for name in _h5_datasets(h5py, f):
            ds = f[name]
            if ds.dtype.kind not in "fiu" or ds.ndim == 0:
                continue
            try:
                t, tn = _h5_time(path, h5py, f, ds, name, None)
            except InputError:
                continue
            if t.size != ds.shape[0]:
                continue
            times.add(tn)
            unit = _text(_h5_attrs(ds).get("units")) or ""
            for j in range(int(np.prod(ds.shape[1:])) if ds.ndim > 1 else 1):
                sel = name if ds.ndim == 1 else \
                    f"{name}[:,{','.join(map(str, np.unravel_index(j, ds.shape[1:])))}]"
                s = channel_summary(t)
                s["unit"] = unit
                chans[sel] = s
        for tn in times:
            chans.pop(tn, None)
        return {"format": "hdf5", "time": sorted(times), "channels": chans}


def _suffix(*sfx):
    return lambda p: Path(p).is_file() and Path(p).suffix.lower() in sfx


register_reader("netcdf", _suffix(".nc", ".cdf", ".nc3", ".nc4"), read_netcdf, inspect_netcdf)
register_reader("hdf5", _suffix(".h5", ".hdf5", ".hdf", ".he5"), read_hdf5, inspect_hdf5)
