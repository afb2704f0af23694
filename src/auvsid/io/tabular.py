"""Tabular readers: CSV with a header (plain, or the auvsid ``Log`` CSV with ``#`` lines),
Parquet (pyarrow, the ``io`` extra) and NumPy ``.npz`` (``docs/io.md``)."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.io.core import channel_summary, parse_index, register_reader, select_columns

__all__ = ["inspect_csv", "inspect_npz", "inspect_parquet", "read_csv", "read_npz",
           "read_parquet"]

_TIME_NAMES = ("t", "time", "timestamp", "time_s", "Time", "TIME", "t_s")


def _time_name(path, names, time) -> str:
    if time is not None:
        if time not in names:
            raise InputError(f"{path}: no time column {time!r} (columns: {', '.join(names)})")
        return time
    for cand in _TIME_NAMES:
        if cand in names:
            return cand
    raise InputError(f"{path}: no time column (looked for t, time, timestamp); pass time= one "
                     f"of: {', '.join(names)}")


def _missing(path, what: str, sel: str, names) -> InputError:
    return InputError(f"{path}: no {what} {sel!r} (available: {', '.join(map(str, names))})")


# ---------------------------------------------------------------------------- CSV
def _delimiter(header: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in header:
            return d
    return None  # whitespace


def _parse_csv(path: Path) -> tuple[list[str], np.ndarray, dict]:
    """Header names, data ``(n_rows, n_cols)`` and the ``#`` header fields of a CSV file."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text CSV file ({exc.reason} at byte {exc.start})") \
            from None
    lines = text.splitlines()
    comments, i = [], 0
    while i < len(lines) and (lines[i].startswith("#") or not lines[i].strip()):
        comments.append(lines[i][1:].strip())
        i += 1
    if i >= len(lines):
        raise InputError(f"{path}: empty CSV file (no header row)")
    delim = _delimiter(lines[i])
    names = [c.strip().strip('"') for c in lines[i].split(delim)]
    if len(set(names)) != len(names):
        raise InputError(f"{path}: repeated column names in the header: {names}")
    header = {}
    for c in comments:
        key, sep, val = c.partition(":")
        if sep:
            header[key.strip()] = val.strip()
    body = [ln for ln in lines[i + 1:] if ln.strip() and not ln.startswith("#")]
    if not body:
        raise InputError(f"{path}: CSV file has a header but no data rows")
    ncol = len(names)
    try:
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=delim, ndmin=2, dtype=float)
        if data.shape[1] != ncol:
            raise ValueError
    except ValueError:  # locate the bad line for a one-line message
        data = np.empty((len(body), ncol))
        first = i + 2
        row = 0
        for lineno, ln in enumerate(lines[i + 1:], start=first):
            if not ln.strip() or ln.startswith("#"):
                continue
            fields = ln.split(delim)
            if len(fields) != ncol:
                raise InputError(f"{path}: line {lineno} has {len(fields)} fields, the header "
                                 f"{ncol} (truncated or corrupted file)") from None
            for j, f in enumerate(fields):
                f = f.strip()
                try:
                    data[row, j] = float(f) if f else np.nan
                except ValueError:
                    raise InputError(f"{path}: line {lineno}, column {names[j]!r}: {f[:20]!r} "
                                     f"is not a number (corrupted file)") from None
            row += 1
    return names, data, header


def _csv_units(names, header) -> dict:
    text = header.get("units")
    if not text:
        return {}
    parts = [p.strip() for p in text.split(",")]
    return dict(zip(names, parts, strict=False)) if len(parts) == len(names) else {}


def read_csv(path, selectors, time=None) -> dict:
    """Columns of a CSV file as channels ``{column: (t, values, {"unit"})}``. Units come from
    an auvsid ``# units: ...`` header line when present.

    Examples
    --------
    >>> from auvsid.io import example_log_path
    >>> t, q, info = read_csv(example_log_path(), ["q"])["q"]
    >>> t.shape, info["unit"]
    ((6000,), 'rad/s')
    """
    path = Path(path)
    names, data, header = _parse_csv(path)
    tn = _time_name(path, names, time)
    t = data[:, names.index(tn)]
    units = _csv_units(names, header)
    out = {}
    for sel in selectors:
        if sel not in names:
            raise _missing(path, "column", sel, names)
        out[sel] = (t, data[:, names.index(sel)], {"unit": units.get(sel)})
    return out


def inspect_csv(path) -> dict:
    """Every non-time column with its count, span, rate and gaps."""
    path = Path(path)
    names, data, header = _parse_csv(path)
    tn = _time_name(path, names, None) if any(n in names for n in _TIME_NAMES) else None
    t = data[:, names.index(tn)] if tn else np.arange(data.shape[0], dtype=float)
    units = _csv_units(names, header)
    chans = {}
    for j, n in enumerate(names):
        if n == tn:
            continue
        ok = ~np.isnan(data[:, j])
        s = channel_summary(t[ok])
        s["unit"] = units.get(n, "")
        s["nan"] = int((~ok).sum())
        chans[n] = s
    out = {"format": "csv", "time": tn, "channels": chans}
    if "meta" in header:
        try:
            out["log_meta"] = json.loads(header["meta"])
        except ValueError:
            pass
    return out


# ---------------------------------------------------------------------------- Parquet
def _pyarrow(path):
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError(f"{path}: reading Parquet needs pyarrow: pip install 'auvsid[io]'") \
            from None
    return pq


def _parquet_schema_units(schema) -> dict:
    out = {}
    for f in schema:
        md = f.metadata or {}
        u = md.get(b"unit") or md.get(b"units")
        if u is not None:
            out[f.name] = u.decode()
    return out


_ARROW_UNIT = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _arrow_seconds(col) -> np.ndarray:
    """A time column as float seconds: numbers as they are, Arrow timestamps and durations
    (pandas ``datetime64``) by their unit."""
    import pyarrow as pa

    typ = col.type
    if pa.types.is_timestamp(typ) or pa.types.is_duration(typ):
        ints = col.cast(pa.int64()).to_numpy(zero_copy_only=False)
        return np.asarray(ints, dtype=float) * _ARROW_UNIT[typ.unit]
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)


def read_parquet(path, selectors, time=None) -> dict:
    """Columns of a Parquet file (units from the field metadata ``unit``)."""
    path = Path(path)
    pq = _pyarrow(path)
    schema = pq.read_schema(path)
    names = list(schema.names)
    tn = _time_name(path, names, time)
    for sel in selectors:
        if sel not in names:
            raise _missing(path, "column", sel, names)
    table = pq.read_table(path, columns=list(dict.fromkeys([tn, *selectors])))
    units = _parquet_schema_units(schema)
    t = _arrow_seconds(table.column(tn))
    return {s: (t, np.asarray(table.column(s).to_numpy(zero_copy_only=False), dtype=float),
                {"unit": units.get(s)}) for s in selectors}


def inspect_parquet(path) -> dict:
    path = Path(path)
    pq = _pyarrow(path)
    table = pq.read_table(path)
    names = list(table.schema.names)
    tn = next((c for c in _TIME_NAMES if c in names), None)
    t = _arrow_seconds(table.column(tn)) if tn else np.arange(table.num_rows, dtype=float)
    units = _parquet_schema_units(table.schema)
    chans = {}
    for n in names:
        if n == tn:
            continue
        try:
            x = np.asarray(table.column(n).to_numpy(zero_copy_only=False), dtype=float)
        except (TypeError, ValueError):
            continue
        s = channel_summary(t[~np.isnan(x)])
        s["unit"] = units.get(n, "")
        chans[n] = s
    return {"format": "parquet", "time": tn, "channels": chans}


# ---------------------------------------------------------------------------- NPZ
def _load_npz(path: Path):
    try:
        return np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise InputError(f"{path}: corrupted or truncated NPZ file ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())})") from None


def read_npz(path, selectors, time=None) -> dict:
    """Arrays of an ``.npz`` file: key ``"u"`` (1-D) or ``"u[2]"`` (column 2 of a 2-D key),
    axis 0 being time; the time key is ``time`` or ``t``/``time``. An optional string key
    ``units`` holding JSON ``{selector: unit}`` declares units."""
    path = Path(path)
    with _load_npz(path) as z:
        try:
            keys = list(z.files)
            tn = _time_name(path, keys, time)
            t = np.asarray(z[tn], dtype=float).ravel()
            units = json.loads(str(z["units"])) if "units" in keys else {}
            out = {}
            for sel in selectors:
                name, idx = parse_index(sel)
                if name not in keys:
                    raise _missing(path, "array", name, keys)
                x = select_columns(path, sel, name, z[name], idx)
                out[sel] = (t, x, {"unit": units.get(sel)})
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise InputError(f"{path}: corrupted or truncated NPZ file ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())})") from None
    return out


def inspect_npz(path) -> dict:
    path = Path(path)
    with _load_npz(path) as z:
        keys = list(z.files)
        tn = next((c for c in _TIME_NAMES if c in keys), None)
        t = np.asarray(z[tn], dtype=float).ravel() if tn else None
        chans = {}
        for k in keys:
            if k in (tn, "units"):
                continue
            a = z[k]
            if a.dtype.kind not in "fiu" or a.ndim == 0:
                continue
            tt = t if t is not None and t.size == a.shape[0] else np.arange(a.shape[0], 1.0)
            if a.ndim == 1:
                chans[k] = channel_summary(tt)
            else:
                for j in range(int(np.prod(a.shape[1:]))):
                    idx = np.unravel_index(j, a.shape[1:])
                    chans[f"{k}[{','.join(map(str, idx))}]"] = channel_summary(tt)
    return {"format": "npz", "time": tn, "channels": chans}


def _suffix(*sfx):
    return lambda p: Path(p).is_file() and Path(p).suffix.lower() in sfx


register_reader("csv", _suffix(".csv", ".txt", ".tsv"), read_csv, inspect_csv)
register_reader("parquet", _suffix(".parquet", ".pq"), read_parquet, inspect_parquet)
register_reader("npz", _suffix(".npz"), read_npz, inspect_npz)
