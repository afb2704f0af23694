"""ArduPilot/ArduSub (BlueROV2) logs through ``pymavlink`` (``docs/io.md``).

Two formats:

* **DataFlash** ``.bin`` (the autopilot's onboard log): self-describing ``FMT`` records, then
  data records, each starting ``0xA3 0x95 <type id>`` (ArduPilot, "Log file format",
  ardupilot.org/dev/docs/code-overview-dataflash.html). Selectors are ``"MSG.Field"``:
  ``"RCOU.C1"`` (PWM, µs), ``"ATT.Roll"`` (deg), ``"IMU.GyrX"`` (rad/s), ``"DVL.VelX"``; a
  multi-instance record (an instance column marked ``#`` in ``FMTU``, e.g. two IMUs) is
  chosen as ``"IMU[1].GyrX"``. Time is ``TimeUS * 1e-6`` s since boot (``TimeMS * 1e-3`` in
  old logs), or the microsecond/millisecond field named by ``time=``. The units stated by
  the log's ``FMTU``/``UNIT`` records are passed on (deg → rad is done by ``read_log``).
* **MAVLink telemetry** ``.tlog`` (what QGroundControl/MAVProxy record): each packet is
  preceded by its big-endian uint64 reception time in µs since the Unix epoch. Selectors are
  ``"MESSAGE.field"``: ``"SERVO_OUTPUT_RAW.servo1_raw"``, ``"ATTITUDE.roll"``,
  ``"SCALED_IMU2.xgyro"``, ``"VISION_SPEED_ESTIMATE.x"``, array elements as ``"field[i]"``;
  a message sent by several sources is chosen as ``"ATTITUDE@1.roll"`` (system id 1) or
  ``"VISION_SPEED_ESTIMATE@1:197.x"`` (system 1, component 197); a message from several
  senders is refused, never interleaved. Packets with a bad checksum are skipped and counted
  (``inspect_log(...)["bad_packets"]``). Time is the reception time, ``t = (stamp - stamp of
  the first valid packet) * 1e-6`` s, that stamp recorded as ``meta["time_offset"]`` (epoch
  s); ``time="time_boot_ms"`` (or any ``*_ms`` /
  ``*usec`` field of the message) takes the vehicle's own clock instead. MAVLink 1 and 2
  frames are both parsed (the ``ardupilotmega`` dialect, MAVLink 2 parser); units follow the
  MAVLink common message set (ATTITUDE rad and rad/s, SCALED_IMU mrad/s, VISION_SPEED m/s).

``pymavlink`` is imported lazily; without it every entry point raises ``ImportError`` naming
``pip install 'auvsid[mavlink]'``.
"""

from __future__ import annotations

import contextlib
import io
import re
import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from auvsid._validation import InputError

__all__ = ["inspect", "is_dataflash", "is_tlog", "parse_selector", "read"]

_EXTRA = "pip install 'auvsid[mavlink]'"
_DF_HEAD = b"\xa3\x95"  # every DataFlash record starts with these two bytes
_DF_FMT = 128  # type id of the FMT record that defines the others
_SEL = re.compile(r"^(?P<msg>[A-Za-z0-9_]+)(?:\[(?P<inst>\d+)\])?(?:@(?P<sys>\d+(?::\d+)?))?"
                  r"\.(?P<field>[A-Za-z0-9_]+)(?:\[(?P<idx>\d+)\])?$")
# units a log may state that read_log converts or keeps (PWM "us" is not a time here)
_PASS_UNITS = frozenset({"deg", "rad", "rad/s", "deg/s", "m/s", "m", "mrad/s", "cm/s"})
# MAVLink common message set units of the fields a vehicle identification uses
_TLOG_UNITS = {
    "ATTITUDE": dict.fromkeys(("roll", "pitch", "yaw"), "rad")
    | dict.fromkeys(("rollspeed", "pitchspeed", "yawspeed"), "rad/s"),
    "SCALED_IMU": dict.fromkeys(("xgyro", "ygyro", "zgyro"), "mrad/s"),
    "SCALED_IMU2": dict.fromkeys(("xgyro", "ygyro", "zgyro"), "mrad/s"),
    "SCALED_IMU3": dict.fromkeys(("xgyro", "ygyro", "zgyro"), "mrad/s"),
    "VISION_SPEED_ESTIMATE": dict.fromkeys(("x", "y", "z"), "m/s"),
    "LOCAL_POSITION_NED": dict.fromkeys(("x", "y", "z"), "m")
    | dict.fromkeys(("vx", "vy", "vz"), "m/s"),
}


def parse_selector(selector: str) -> tuple[str, int | None, str | None, str, int | None]:
    """Split ``"MSG[inst]@sys[:comp].field[i]"`` into ``(msg, instance, source, field,
    index)``, the source a string ``"sys"`` or ``"sys:comp"``.

    Examples
    --------
    >>> parse_selector("RCOU.C1")
    ('RCOU', None, None, 'C1', None)
    >>> parse_selector("IMU[1].GyrX")
    ('IMU', 1, None, 'GyrX', None)
    >>> parse_selector("ATTITUDE@1.roll")
    ('ATTITUDE', None, '1', 'roll', None)
    """
    m = _SEL.match(str(selector).strip())
    if m is None:
        raise InputError(f"MAVLink/DataFlash selector {selector!r} must be 'MESSAGE.field', "
                         f"e.g. 'RCOU.C1', 'IMU[1].GyrX' or 'SERVO_OUTPUT_RAW.servo1_raw'")
    as_int = lambda s: None if s is None else int(s)  # noqa: E731
    return m["msg"], as_int(m["inst"]), m["sys"], m["field"], as_int(m["idx"])


def is_dataflash(path: str | Path) -> bool:
    """True for a ``.bin`` file, or any file starting with the DataFlash header ``0xA3 0x95``."""
    p = Path(path)
    if p.suffix.lower() == ".bin":
        return True
    if not p.is_file():
        return False
    with open(p, "rb") as fh:
        return fh.read(2) == _DF_HEAD


def is_tlog(path: str | Path) -> bool:
    """True for a ``.tlog`` file."""
    return Path(path).suffix.lower() == ".tlog"


def _one_line(err: object) -> str:
    return (" ".join(str(err).split()) or type(err).__name__)[:300]


def _time_factor(path, field: str) -> float:
    """Seconds per count of a time field, from its name (µs or ms fields only)."""
    low = field.lower()
    if low in ("timeus", "time_usec", "usec") or low.endswith("_us"):
        return 1e-6
    if low in ("timems", "time_boot_ms") or low.endswith("_ms"):
        return 1e-3
    raise InputError(f"{path}: time={field!r} is neither a microsecond (TimeUS, time_usec, "
                     f"usec) nor a millisecond (TimeMS, time_boot_ms) field")


# ---------------------------------------------------------------------------- DataFlash
def _df_open(path: Path) -> Any:
    try:
        from pymavlink import DFReader
    except ImportError as err:  # pragma: no cover - exercised only without the extra
        raise ImportError(f"reading DataFlash logs needs pymavlink: {_EXTRA}") from err
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    data = path.read_bytes()
    if len(data) < 3 or data[:2] != _DF_HEAD:
        raise InputError(f"{path}: not a DataFlash log (no 0xA3 0x95 record header)")
    if data[2] != _DF_FMT:
        raise InputError(f"{path}: not a DataFlash log (first record is type {data[2]}, "
                         f"not FMT)")
    try:
        with _quiet(path):
            return DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as err:
        raise InputError(f"{path}: corrupted DataFlash log ({_one_line(err)})") from None


@contextlib.contextmanager
def _quiet(path):
    """pymavlink prints a line per corrupted byte it skips: one warning instead."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield
    skipped = [ln for ln in sink.getvalue().splitlines() if ln.startswith("Skipped")]
    if skipped:
        warnings.warn(f"{path}: corrupted DataFlash records skipped ({len(skipped)} run(s); "
                      f"first: {skipped[0].strip()})", UserWarning, stacklevel=4)


def _df_time_field(path, fmt, time: str | None) -> str:
    if time is not None:
        if time not in fmt.colhash:
            raise InputError(f"{path}: record {fmt.name!r} has no time field {time!r}; has "
                             f"{', '.join(fmt.columns)}")
        return time
    for name in ("TimeUS", "TimeMS"):
        if name in fmt.colhash:
            return name
    raise InputError(f"{path}: record {fmt.name!r} has no TimeUS/TimeMS field; pass time=")


def _df_read(path: Path, selectors: list[str], time: str | None) -> dict:
    log = _df_open(path)
    try:
        return _df_channels(log, path, selectors, time)
    finally:
        log.close()


def _df_channels(log: Any, path: Path, selectors: list[str], time: str | None) -> dict:
    parsed = {s: parse_selector(s) for s in selectors}
    by_name = {f.name: f for f in log.formats.values()}
    for s, (msg, _inst, sysid, field, idx) in parsed.items():
        if sysid is not None or idx is not None:
            raise InputError(f"{path}: selector {s!r}: DataFlash records have neither source "
                             f"systems (@) nor array fields ([i] after the field)")
        fmt = by_name.get(msg)
        if fmt is None:
            have = ", ".join(sorted(n for n in by_name if n not in ("FMT", "FMTU", "UNIT",
                                                                     "MULT")))
            raise InputError(f"{path}: no record {msg!r} (selector {s!r}); has {have or 'none'}")
        if field not in fmt.colhash:
            raise InputError(f"{path}: record {msg!r} has no field {field!r} (selector {s!r}); "
                             f"has {', '.join(fmt.columns)}")
    names = sorted({p[0] for p in parsed.values()})
    rows: dict[str, list] = {n: [] for n in names}
    log.rewind()
    with _quiet(path):
        while (m := log.recv_match(type=names)) is not None:
            rows[m.get_type()].append(m)
    out = {}
    for s, (msg, inst, _sys, field, _idx) in parsed.items():
        fmt = by_name[msg]
        recs = rows[msg]
        ifield = fmt.instance_field
        if ifield is not None:
            found = sorted({int(getattr(r, ifield)) for r in recs})
            if inst is None and len(found) > 1:
                raise InputError(f"{path}: record {msg!r} has instances {found} (field "
                                 f"{ifield!r}); choose one, e.g. '{msg}[{found[0]}].{field}'")
            if inst is not None:
                if inst not in found:
                    raise InputError(f"{path}: record {msg!r} has no instance {inst} "
                                     f"(selector {s!r}); has {found}")
                recs = [r for r in recs if int(getattr(r, ifield)) == inst]
        elif inst is not None and inst != 0:
            raise InputError(f"{path}: record {msg!r} has one instance; selector {s!r} asks "
                             f"for instance {inst}")
        if not recs:
            raise InputError(f"{path}: record {msg!r} is defined but never logged "
                             f"(selector {s!r})")
        tfield = _df_time_field(path, fmt, time)
        factor = _time_factor(path, tfield)
        t = np.array([getattr(r, tfield) for r in recs], dtype=np.int64) * factor
        try:
            x = np.array([getattr(r, field) for r in recs], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: field {msg}.{field} is not numeric") from None
        unit = fmt.get_unit(field) if fmt.units is not None else ""
        info = {"unit": unit} if unit in _PASS_UNITS else {}
        out[s] = (t, x, info)
    return out


def _df_inspect(path: Path) -> dict:
    log = _df_open(path)
    stamps: dict[str, list] = {}
    fields: dict[str, list[str]] = {}
    skip = {"FMT", "FMTU", "UNIT", "MULT", "PARM", "MSG", "FILE"}
    log.rewind()
    msgs = []
    try:
        with _quiet(path):
            while (m := log.recv_msg()) is not None:
                msgs.append(m)
    finally:
        log.close()
    for m in msgs:
        fmt = m.fmt
        if fmt.name in skip:
            continue
        tname = next((n for n in ("TimeUS", "TimeMS") if n in fmt.colhash), None)
        if tname is None:
            continue
        label = fmt.name
        if fmt.instance_field is not None:
            label = f"{fmt.name}[{int(getattr(m, fmt.instance_field))}]"
        stamps.setdefault(label, []).append(getattr(m, tname) * _time_factor(path, tname))
        if label not in fields:
            fields[label] = [c for i, c in enumerate(fmt.columns)
                             if c != tname and fmt.msg_fmts[i] not in "nNZa"]
    channels = {}
    for label, ts in stamps.items():
        for f in fields[label]:
            channels[f"{label}.{f}"] = _summary(ts)
    return {"format": "dataflash", "channels": channels}


# ---------------------------------------------------------------------------- tlog
def _tlog_messages(path: Path, types: set[str] | None) -> tuple[list, int, int]:
    """``[(stamp_us, message)]`` of a tlog (types filter, None: all), the first stamp and the
    number of packets dropped for a bad checksum or an unknown message id."""
    try:
        from pymavlink.dialects.v20 import ardupilotmega as dialect
    except ImportError as err:  # pragma: no cover - exercised only without the extra
        raise ImportError(f"reading MAVLink .tlog files needs pymavlink: {_EXTRA}") from err
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    data = path.read_bytes()
    mav = dialect.MAVLink(None)
    mav.robust_parsing = True  # garbage between packets is skipped, as mavutil does
    out, pos, first, bad = [], 0, None, 0
    while pos + 8 <= len(data):
        (stamp,) = struct.unpack_from(">Q", data, pos)
        pos += 8
        msg = None
        while msg is None and pos < len(data):
            n = max(1, mav.bytes_needed())
            chunk = data[pos:pos + n]
            pos += len(chunk)
            try:
                msg = mav.parse_char(chunk)
            except dialect.MAVError:
                bad += 1
                msg = None
        if msg is None:
            break
        if msg.get_type() == "BAD_DATA":
            bad += 1
            continue
        if first is None:
            first = stamp
        if types is None or msg.get_type() in types:
            out.append((stamp, msg))
    if first is None:
        raise InputError(f"{path}: no MAVLink packet in the file (not a .tlog, or empty)")
    return out, first, bad


def _tlog_read(path: Path, selectors: list[str], time: str | None) -> dict:
    parsed = {s: parse_selector(s) for s in selectors}
    for s, (msg, inst, _sys, _f, _i) in parsed.items():
        if inst is not None:
            raise InputError(f"{path}: selector {s!r}: MAVLink messages have no instance "
                             f"index; SCALED_IMU2 etc. are messages of their own, a source "
                             f"system is chosen as '{msg}@1.field'")
    msgs, first, _bad = _tlog_messages(path, {p[0] for p in parsed.values()})
    out = {}
    for s, (name, _inst, sysid, field, idx) in parsed.items():
        recs = [(st, m) for st, m in msgs if m.get_type() == name]
        if not recs:
            have = sorted({m.get_type() for _st, m in _tlog_messages(path, None)[0]})
            raise InputError(f"{path}: no message {name!r} (selector {s!r}); has "
                             f"{', '.join(have) or 'none'}")
        src = lambda m: f"{m.get_srcSystem()}:{m.get_srcComponent()}"  # noqa: E731
        sources = sorted({src(m) for _st, m in recs})
        if sysid is not None:
            recs = [(st, m) for st, m in recs
                    if src(m) == sysid or str(m.get_srcSystem()) == sysid]
            if not recs:
                raise InputError(f"{path}: message {name!r} never comes from {sysid} "
                                 f"(selector {s!r}); it comes from {', '.join(sources)}")
        left = sorted({src(m) for _st, m in recs})
        if len(left) > 1:  # several senders interleaved would make one wrong signal
            raise InputError(f"{path}: message {name!r} comes from sources (system:component) "
                             f"{', '.join(left)}; choose one, e.g. '{name}@{left[0]}.{field}'")
        fieldnames = recs[0][1].get_fieldnames()
        for want in (field,) + (() if time is None else (time,)):
            if want not in fieldnames:
                raise InputError(f"{path}: message {name!r} has no field {want!r} (selector "
                                 f"{s!r}); has {', '.join(fieldnames)}")
        vals = [getattr(m, field) for _st, m in recs]
        if isinstance(vals[0], (list, tuple)):
            if idx is None or not 0 <= idx < len(vals[0]):
                raise InputError(f"{path}: {name}.{field} is an array of {len(vals[0])}; "
                                 f"select an element, e.g. '{name}.{field}[0]'")
            vals = [v[idx] for v in vals]
        elif idx is not None:
            raise InputError(f"{path}: {name}.{field} is not an array (selector {s!r})")
        try:
            x = np.array(vals, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: field {name}.{field} is not numeric") from None
        info: dict = {}
        if time is None:
            t = (np.array([st for st, _m in recs], dtype=np.int64) - first) * 1e-6
            info["time_offset"] = first * 1e-6  # epoch s of the file's first packet
        else:
            t = np.array([getattr(m, time) for _st, m in recs], dtype=np.int64) * \
                _time_factor(path, time)
        unit = _TLOG_UNITS.get(name, {}).get(field)
        if unit is not None:
            info["unit"] = unit
        out[s] = (t, x, info)
    return out


def _tlog_inspect(path: Path) -> dict:
    msgs, first, bad = _tlog_messages(path, None)
    stamps: dict[str, list] = {}
    fields: dict[str, list[str]] = {}
    for st, m in msgs:
        name = m.get_type()
        stamps.setdefault(name, []).append((st - first) * 1e-6)
        if name not in fields:
            fields[name] = [f for f in m.get_fieldnames()
                            if isinstance(getattr(m, f), (int, float))]
    channels = {f"{n}.{f}": _summary(ts) for n, ts in stamps.items() for f in fields[n]}
    return {"format": "tlog", "channels": channels, "time_offset": first * 1e-6,
            "bad_packets": bad}


def _summary(ts: list) -> dict:
    t = np.asarray(ts, dtype=float)
    span = float(t[-1] - t[0])
    return {"n": int(t.size), "t0": float(t[0]), "t1": float(t[-1]),
            "rate_hz": (t.size - 1) / span if span > 0 else 0.0}  # mean rate, (n - 1) / span


# ---------------------------------------------------------------------------- entry points
def read(path: str | Path, selectors: list[str], time: str | None = None) -> dict:
    """Raw channels of a DataFlash ``.bin`` or a MAVLink ``.tlog``.

    Parameters
    ----------
    path : str or Path
    selectors : list of str
        ``"MSG.Field"`` (``"RCOU.C1"``, ``"IMU[1].GyrX"``, ``"ATTITUDE@1.roll"``,
        ``"VISION_SPEED_ESTIMATE.covariance[0]"``).
    time : str, optional
        A µs or ms field of each message to take the time from (default: ``TimeUS`` for
        DataFlash, the reception stamp for a tlog).

    Returns
    -------
    dict
        ``selector -> (t, values, info)``, ``t`` and ``values`` of shape ``(n,)``, ``t`` in s.

    Examples
    --------
    >>> ch = read("dive.tlog", ["SERVO_OUTPUT_RAW.servo1_raw"])  # doctest: +SKIP
    """
    p = Path(path)
    return _tlog_read(p, selectors, time) if is_tlog(p) else _df_read(p, selectors, time)


def inspect(path: str | Path) -> dict:
    """Messages and fields of a DataFlash or tlog file with counts, spans and mean rates.

    Returns
    -------
    dict
        ``{"format": "dataflash" | "tlog", "channels": {"MSG.Field": {"n", "t0", "t1",
        "rate_hz"}}}``.
    """
    p = Path(path)
    return _tlog_inspect(p) if is_tlog(p) else _df_inspect(p)


def _register() -> None:
    from auvsid.io.core import register_reader

    register_reader("dataflash", is_dataflash,
                    lambda p, sel, time: _df_read(Path(p), sel, time),
                    lambda p: _df_inspect(Path(p)))
    register_reader("tlog", is_tlog, lambda p, sel, time: _tlog_read(Path(p), sel, time),
                    lambda p: _tlog_inspect(Path(p)))


_register()
