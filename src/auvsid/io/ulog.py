"""PX4 ULog (``.ulg``) reader, through ``pyulog`` (``docs/io.md``).

uORB topics become structured arrays with a ``timestamp`` field in microseconds. Selectors
are ``"topic:field"``: ``"vehicle_angular_velocity:xyz[2]"``, ``"actuator_outputs:output[2]"``
(pyulog names array elements ``output[2]``); a multi-instance topic's instance ``k`` is
``"topic.k:field"`` (instance 0 is ``"topic:field"`` or ``"topic.0:field"``). Times are
``timestamp * 1e-6`` seconds (boot time); ``time="timestamp_sample"`` or any other
microsecond field of the topic takes that field instead. ``pyulog`` is imported lazily; without
it every entry point raises ``ImportError`` naming ``pip install 'auvsid[px4]'``.
"""

from __future__ import annotations

import contextlib
import io
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np

from auvsid._validation import InputError

__all__ = ["inspect", "is_ulog", "parse_selector", "read"]

_EXTRA = "pip install 'auvsid[px4]'"
_INSTANCE = re.compile(r"(.+)\.(\d+)")
_HEADER = 16  # ULog file header: 7 magic bytes, version, uint64 start time (PX4 ULog spec)
_TYPES = frozenset(b"BFIMPQARDLCSO")  # message types of the ULog spec, v1


def check_framing(path: str | Path) -> None:
    """Walk the ``(uint16 size, uint8 type)`` message headers of a ULog file.

    pyulog stops quietly at a message cut off by the end of the file; this walk raises a
    one-line :class:`InputError` for a truncated last message or an unknown message type.
    """
    data = Path(path).read_bytes()
    if len(data) < _HEADER or data[:4] != b"ULog":
        raise InputError(f"{path}: not a ULog file (bad or short header)")
    pos = _HEADER
    while pos < len(data):
        if pos + 3 > len(data):
            raise InputError(f"{path}: truncated ULog (message header cut at byte {pos})")
        size, typ = struct.unpack_from("<HB", data, pos)
        if typ not in _TYPES:
            raise InputError(f"{path}: corrupted ULog (unknown message type {typ} at byte {pos})")
        if pos + 3 + size > len(data):
            raise InputError(
                f"{path}: truncated ULog (message of {size} bytes at byte {pos} runs past the "
                f"end, {len(data)} bytes)"
            )
        pos += 3 + size


def parse_selector(selector: str) -> tuple[str, int, str]:
    """Split ``"topic.k:field[i]"`` into ``(topic, instance, field)``.

    Examples
    --------
    >>> parse_selector("actuator_outputs:output[2]")
    ('actuator_outputs', 0, 'output[2]')
    >>> parse_selector("sensor_gyro.1:x")
    ('sensor_gyro', 1, 'x')
    """
    if ":" not in selector:
        raise InputError(
            f"ULog selector {selector!r} must be 'topic:field', e.g. 'actuator_outputs:output[2]'"
        )
    topic, field = selector.split(":", 1)
    if not topic or not field:
        raise InputError(
            f"ULog selector {selector!r} must be 'topic:field', e.g. 'actuator_outputs:output[2]'"
        )
    instance = 0
    m = _INSTANCE.fullmatch(topic)
    if m is not None:
        topic, instance = m.group(1), int(m.group(2))
    return topic, instance, field


def is_ulog(path: str | Path) -> bool:
    """True for a ``.ulg`` file (by suffix, or by the ``ULog`` magic bytes)."""
    p = Path(path)
    if p.suffix == ".ulg":
        return True
    if p.is_file():
        with open(p, "rb") as fh:
            return fh.read(4) == b"ULog"
    return False


def _load(path: str | Path, topics: list[str] | None) -> Any:
    try:
        from pyulog import ULog
        from pyulog.exceptions import ULogException
    except ImportError as err:  # pragma: no cover - exercised only without the extra
        raise ImportError(f"reading PX4 ULog files needs pyulog: {_EXTRA}") from err
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    check_framing(p)
    sink = io.StringIO()  # pyulog prints its warnings; keep them for the error message
    try:
        with contextlib.redirect_stdout(sink):
            log = ULog(str(p), message_name_filter_list=topics)
    except (ULogException, ValueError, KeyError, IndexError, struct.error) as err:
        raise InputError(f"{p}: corrupted or truncated ULog ({_one_line(err)})") from None
    if log.file_corruption:
        note = _one_line(sink.getvalue()) if sink.getvalue().strip() else "corruption flagged"
        raise InputError(f"{p}: corrupted or truncated ULog ({note})")
    return log


def _one_line(err: object) -> str:
    return (" ".join(str(err).split()) or type(err).__name__)[:300]


def _datasets(log: Any) -> dict[tuple[str, int], Any]:
    return {(d.name, d.multi_id): d for d in log.data_list}


def _label(name: str, instance: int) -> str:
    return name if instance == 0 else f"{name}.{instance}"


def read(
    path: str | Path, selectors: list[str], time: str | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read raw channels from a PX4 ULog file.

    Parameters
    ----------
    path : str or Path
        The ``.ulg`` file.
    selectors : list of str
        ``"topic:field"`` or ``"topic.k:field"`` (instance ``k``), array elements as
        ``"field[i]"``.
    time : str or None
        The microsecond time field of each topic; ``None`` means ``"timestamp"``.

    Returns
    -------
    dict
        ``selector -> (t, values)``, each of shape ``(n,)``; ``t = time_field * 1e-6`` s.

    Examples
    --------
    >>> ch = read("flight.ulg", ["actuator_outputs:output[2]"])  # doctest: +SKIP
    >>> t, u = ch["actuator_outputs:output[2]"]  # doctest: +SKIP
    """
    parsed = {s: parse_selector(s) for s in selectors}
    tfield = time or "timestamp"
    log = _load(path, sorted({p[0] for p in parsed.values()}))
    sets = _datasets(log)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for s, (topic, inst, field) in parsed.items():
        ds = sets.get((topic, inst))
        if ds is None:
            have = ", ".join(sorted(_label(n, k) for n, k in _datasets(_load(path, None))))
            raise InputError(f"{path}: no topic {_label(topic, inst)!r} (selector {s!r}); "
                             f"has {have or 'none'}")
        for name in (field, tfield):
            if name not in ds.data:
                fields = ", ".join(k for k in ds.data if k != "timestamp" or name == tfield)
                raise InputError(f"{path}: topic {_label(topic, inst)!r} has no field {name!r} "
                                 f"(selector {s!r}); has {fields}")
        t = np.asarray(ds.data[tfield], dtype=float) * 1e-6  # µs -> s
        out[s] = (t, np.asarray(ds.data[field], dtype=float))
    return out


def inspect(path: str | Path) -> dict:
    """Topics and fields of a ULog file with their counts, time spans and rates.

    Returns
    -------
    dict
        ``{"format": "ulog", "channels": {selector: {"n", "t0", "t1", "rate_hz"}},
        "dropouts": [(t_s, duration_s), ...]}``.

    Examples
    --------
    >>> sorted(inspect("flight.ulg")["channels"])[:1]  # doctest: +SKIP
    ['actuator_outputs:output[0]']
    """
    log = _load(path, None)
    channels: dict[str, dict] = {}
    for (name, inst), ds in sorted(_datasets(log).items()):
        t = np.asarray(ds.data["timestamp"], dtype=float) * 1e-6  # µs -> s
        if t.size == 0:
            continue
        span = float(t[-1] - t[0])
        rate = (t.size - 1) / span if span > 0 else 0.0  # mean rate, (n - 1) / span
        for field in ds.data:
            if field == "timestamp" or field.startswith("_padding"):  # PX4 alignment bytes
                continue
            channels[f"{_label(name, inst)}:{field}"] = {
                "n": int(t.size),
                "t0": float(t[0]),
                "t1": float(t[-1]),
                "rate_hz": rate,
            }
    dropouts = [(d.timestamp * 1e-6, d.duration * 1e-3) for d in log.dropouts]  # µs, ms -> s
    return {"format": "ulog", "channels": channels, "dropouts": dropouts}


def _register() -> None:
    from auvsid.io.core import register_reader

    register_reader("ulog", is_ulog, read, inspect)


_register()
