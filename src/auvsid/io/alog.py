"""MOOS-IvP ``.alog`` reader, a small parser of our own (``docs/io.md``).

An alog is text: ``%%`` header lines (``%% LOGSTART <epoch s>``), then one posting a line,
``TIME VARIABLE SOURCE VALUE`` with TIME in seconds since LOGSTART and VALUE a number or a
string (which may contain spaces). Selectors: ``"DESIRED_RUDDER"`` (numeric postings) or
``"NODE_REPORT:SPD"`` (the ``SPD`` field of ``k=v,k=v`` string postings). Times are relative to
LOGSTART; the LOGSTART epoch is recorded as the channel's ``time_offset``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.io.core import channel_summary, register_reader

__all__ = ["inspect_alog", "parse_kv", "read_alog"]


def parse_kv(text: str) -> dict[str, str]:
    """``"NAME=a,X=1.5,Y=-2"`` -> ``{"NAME": "a", "X": "1.5", "Y": "-2"}`` (MOOS string
    postings).

    Examples
    --------
    >>> parse_kv("NAME=henry,X=1.5, Y=-2")
    {'NAME': 'henry', 'X': '1.5', 'Y': '-2'}
    """
    out = {}
    for part in text.split(","):
        key, sep, val = part.partition("=")
        if sep:
            out[key.strip()] = val.strip()
    return out


def _lines(path: Path):
    """Yield ``(lineno, time, var, source, value)`` of the postings; header fields in a dict."""
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not an alog text file (bad byte at {exc.start})") from None
    header, posts = {}, []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("%"):
            body = line.lstrip("%").strip()
            if body:
                key, _sep, val = body.partition(" ")
                header[key.rstrip(":")] = val.strip()
            continue
        parts = line.split(None, 3)
        if len(parts) < 3:
            raise InputError(f"{path}: line {lineno}: {raw[:40]!r} is not 'TIME VAR SOURCE "
                             f"VALUE' (truncated or corrupted alog)")
        try:
            t = float(parts[0])
        except ValueError:
            raise InputError(f"{path}: line {lineno}: time {parts[0][:20]!r} is not a number "
                             f"(corrupted alog)") from None
        posts.append((lineno, t, parts[1], parts[2], parts[3] if len(parts) > 3 else ""))
    if not posts and "LOGSTART" not in header:
        raise InputError(f"{path}: not an alog file (no %% header and no postings)")
    return header, posts


def _logstart(path, header) -> float:
    v = header.get("LOGSTART")
    if v is None:
        return 0.0
    try:
        return float(v.split()[0])
    except (ValueError, IndexError):
        raise InputError(f"{path}: LOGSTART {v!r} is not a number (corrupted header)") \
            from None


def _number(s: str) -> float | None:
    try:
        x = float(s)
    except ValueError:
        return None
    return x


def read_alog(path, selectors, time=None) -> dict:
    """Postings of the selected variables as channels ``{sel: (t, values)}``."""
    path = Path(path)
    if time is not None:
        raise InputError(f"{path}: an alog has its own time stamps; time= is not used")
    header, posts = _lines(path)
    offset = _logstart(path, header)
    want: dict[str, list[str]] = {}
    for sel in selectors:
        var, _sep, key = sel.partition(":")
        want.setdefault(var, []).append(sel)
    data: dict[str, tuple[list, list]] = {sel: ([], []) for sel in selectors}
    seen = set()
    for lineno, t, var, _src, value in posts:
        seen.add(var)
        for sel in want.get(var, ()):
            key = sel.partition(":")[2]
            if key:
                fields = parse_kv(value)
                if key not in fields:
                    raise InputError(f"{path}: line {lineno}: {var} posting has no field "
                                     f"{key!r} (fields: {', '.join(fields) or 'none'})")
                text = fields[key]
            else:
                text = value
            x = _number(text)
            if x is None:
                hint = (f"; select a field, e.g. '{var}:{next(iter(parse_kv(value)))}'"
                        if parse_kv(value) and not key else "")
                raise InputError(f"{path}: line {lineno}: {sel} value {text[:30]!r} is not "
                                 f"numeric{hint}")
            data[sel][0].append(t)
            data[sel][1].append(x)
    out = {}
    for sel in selectors:
        var = sel.partition(":")[0]
        if var not in seen:
            raise InputError(f"{path}: no variable {var!r} (available: "
                             f"{', '.join(sorted(seen))})")
        t, x = data[sel]
        out[sel] = (np.asarray(t, dtype=float), np.asarray(x, dtype=float),
                    {"unit": None, "time_offset": offset})
    return out


def inspect_alog(path) -> dict:
    """Every variable with its sources, count, span, rate, gaps and whether it is numeric."""
    path = Path(path)
    header, posts = _lines(path)
    offset = _logstart(path, header)
    times: dict[str, list] = {}
    numeric: dict[str, bool] = {}
    sources: dict[str, set] = {}
    for _ln, t, var, src, value in posts:
        times.setdefault(var, []).append(t)
        numeric[var] = numeric.get(var, True) and _number(value) is not None
        sources.setdefault(var, set()).add(src)
    chans = {}
    for var, t in times.items():
        s = channel_summary(np.asarray(t))
        s["numeric"] = numeric[var]
        s["sources"] = sorted(sources[var])
        chans[var] = s
    return {"format": "alog", "logstart": offset, "channels": chans}


register_reader("alog", lambda p: Path(p).is_file() and Path(p).suffix.lower() == ".alog",
                read_alog, inspect_alog)
