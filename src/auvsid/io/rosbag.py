"""ROS 1 ``.bag`` and ROS 2 bag (sqlite3 ``.db3`` / ``.mcap``) reader, through ``rosbags``.

``docs/io.md``: one ``rosbags.highlevel.AnyReader`` code path reads ROS 1 bags
(message definitions embedded) and rosbag2 directories (``metadata.yaml`` plus ``.db3`` or
``.mcap`` files); bags without embedded definitions fall back to the ROS 2 ``LATEST``
typestore. ``rosbags`` is imported lazily; without it every entry point raises
``ImportError`` naming ``pip install 'auvsid[ros]'``.

Selectors are ``"/topic:field.sub[index]"``, e.g. ``"/remus/nu:twist.linear.x"`` or
``"/cmd:data[1]"``. A channel's time is the bag record (receive) time in seconds by default;
``time="header.stamp"`` (for every selector) or the selector suffix ``"@header.stamp"``
(for one selector) takes the message's ``header.stamp`` instead. Any other stamp field can be
named the same way (``"@stamp"``, ``time="header.stamp"``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from auvsid._validation import InputError

__all__ = [
    "extract_field",
    "inspect",
    "is_ros_bag",
    "leaf_fields",
    "parse_field_path",
    "parse_selector",
    "read",
    "resolve_bag_path",
    "stamp_seconds",
]

_EXTRA = "pip install 'auvsid[ros]'"
_RECORD_TIME = (None, "", "record", "bag", "receive")
_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


# --------------------------------------------------------------------------- selectors


def parse_selector(selector: str) -> tuple[str, str, str | None]:
    """Split ``"/topic:field.sub[i]@stamp"`` into ``(topic, field, stamp_field or None)``.

    Examples
    --------
    >>> parse_selector("/remus/nu:twist.linear.x")
    ('/remus/nu', 'twist.linear.x', None)
    >>> parse_selector("/cmd:data[1]@header.stamp")
    ('/cmd', 'data[1]', 'header.stamp')
    """
    stamp = None
    body = selector
    if "@" in body:
        body, stamp = body.rsplit("@", 1)
        stamp = stamp.strip() or None
    if ":" not in body:
        raise InputError(
            f"ROS selector {selector!r} must be 'topic:field[index]', e.g. '/cmd:data[1]'"
        )
    topic, field = body.rsplit(":", 1)
    if not topic or not field:
        raise InputError(
            f"ROS selector {selector!r} must be 'topic:field[index]', e.g. '/cmd:data[1]'"
        )
    return topic, field, stamp


def parse_field_path(field: str) -> list[str | int]:
    """``"twist.linear.x"`` -> ``['twist', 'linear', 'x']``; ``"data[1]"`` -> ``['data', 1]``.

    Examples
    --------
    >>> parse_field_path("a.b[2][0].c")
    ['a', 'b', 2, 0, 'c']
    """
    steps: list[str | int] = []
    for part in field.split("."):
        m = _TOKEN.fullmatch(part)
        if m is None:
            raise InputError(f"ROS field {field!r}: cannot parse {part!r} (use name.sub[index])")
        steps.append(m.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return steps


def _is_message(obj: Any) -> bool:
    return hasattr(obj, "__dataclass_fields__")


def _msg_fields(obj: Any) -> list[str]:
    return [k for k in obj.__dataclass_fields__ if not k.startswith("__")]


def _is_time(obj: Any) -> bool:
    return _is_message(obj) and set(_msg_fields(obj)) == {"sec", "nanosec"}


def stamp_seconds(obj: Any) -> float:
    """A ``builtin_interfaces/Time`` (or ROS 1 time) as seconds, ``sec + 1e-9 nanosec``."""
    return float(obj.sec) + 1e-9 * float(obj.nanosec)


def leaf_fields(msg: Any, prefix: str = "") -> Iterator[str]:
    """Every numeric scalar leaf of a decoded message as a field path (``"data[0]"``, ...).

    Time stamps (``sec``/``nanosec`` pairs) count as one leaf; strings are skipped.
    """
    if _is_time(msg):
        yield prefix
        return
    if _is_message(msg):
        for name in _msg_fields(msg):
            yield from leaf_fields(getattr(msg, name), f"{prefix}.{name}" if prefix else name)
        return
    if isinstance(msg, (str, bytes)):
        return
    if isinstance(msg, (np.ndarray, list, tuple)):
        for i, item in enumerate(msg):
            yield from leaf_fields(item, f"{prefix}[{i}]")
        return
    if isinstance(msg, (bool, int, float, np.number, np.bool_)):
        yield prefix


def extract_field(msg: Any, steps: list[str | int], where: str) -> float:
    """The scalar at ``steps`` inside the decoded message ``msg``, as a float.

    ``where`` (file and selector) goes into the one-line :class:`InputError` raised for a
    missing field, an index out of range or a non-scalar value.
    """
    obj = msg
    done = ""
    for step in steps:
        if isinstance(step, int):
            try:
                length = len(obj)
            except TypeError:
                raise InputError(f"{where}: {done or 'message'} is not an array") from None
            if step >= length:
                raise InputError(f"{where}: index {step} out of range, {done} has {length} items")
            obj = obj[step]
            done += f"[{step}]"
        else:
            if not _is_message(obj) or step not in _msg_fields(obj):
                have = ", ".join(_msg_fields(obj)) if _is_message(obj) else "none"
                raise InputError(f"{where}: no field {step!r} in {done or 'message'}; has {have}")
            obj = getattr(obj, step)
            done += f".{step}" if done else step
    if _is_time(obj):
        return stamp_seconds(obj)
    if isinstance(obj, (np.ndarray, list, tuple)):
        raise InputError(f"{where}: {done} is an array of {len(obj)}; select one, e.g. {done}[0]")
    if _is_message(obj):
        raise InputError(f"{where}: {done} is a message with fields {', '.join(_msg_fields(obj))}")
    if isinstance(obj, (str, bytes)):
        raise InputError(f"{where}: {done} is a string, not a number")
    return float(obj)


# --------------------------------------------------------------------------- files


def resolve_bag_path(path: str | Path) -> Path:
    """The path ``AnyReader`` opens: a ``.bag`` file or a rosbag2 directory.

    A ``.db3``/``.mcap`` file resolves to its directory when a ``metadata.yaml`` lies beside it.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file or directory")
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            raise InputError(f"{p}: not a rosbag2 directory (no metadata.yaml)")
        return p
    if p.suffix == ".bag":
        return p
    if p.suffix in (".db3", ".mcap"):
        if (p.parent / "metadata.yaml").is_file():
            return p.parent
        raise InputError(
            f"{p}: a bare {p.suffix} file without metadata.yaml beside it; pass the rosbag2 "
            "directory (ros2 bag reindex can rebuild metadata.yaml)"
        )
    raise InputError(f"{p}: not a ROS bag (.bag, .db3, .mcap or a rosbag2 directory)")


def is_ros_bag(path: str | Path) -> bool:
    """True for ``.bag``/``.db3``/``.mcap`` files and directories holding ``metadata.yaml``."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.suffix in (".bag", ".db3", ".mcap")


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text[:300]


class _Bag:
    """An open ``AnyReader`` whose backend errors become one-line :class:`InputError`."""

    def __init__(self, path: str | Path) -> None:
        try:
            from rosbags.highlevel import AnyReader
            from rosbags.typesys import Stores, get_typestore
        except ImportError as err:  # pragma: no cover - exercised only without the extra
            raise ImportError(f"reading ROS bags needs rosbags: {_EXTRA}") from err
        self.path = Path(path)
        self.name = str(self.path)
        target = resolve_bag_path(self.path)
        self._reader = AnyReader([target], default_typestore=get_typestore(Stores.LATEST))

    def __enter__(self) -> _Bag:
        try:
            self._reader.open()
        except Exception as err:  # rosbags raises many kinds on a damaged file
            raise InputError(
                f"{self.name}: corrupted or truncated ROS bag ({_one_line(err)})"
            ) from None
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self._reader.close()
        except Exception:  # noqa: BLE001 - closing a damaged bag must not mask the first error
            pass

    def topics(self) -> dict[str, list[Any]]:
        out: dict[str, list[Any]] = {}
        for con in self._reader.connections:
            out.setdefault(con.topic, []).append(con)
        return out

    def _decode(self, con: Any, raw: bytes) -> Any:
        try:
            return self._reader.deserialize(raw, con.msgtype)
        except KeyError:
            raise InputError(
                f"{self.name}: message type {con.msgtype!r} of topic {con.topic!r} has no "
                "definition in the bag (pre-Iron ROS 2 bags carry none) nor in rosbags' ROS 2 "
                "typestore; re-record with MCAP or convert the bag with its .msg files"
            ) from None

    def messages(
        self, connections: list[Any], decode: str = "all"
    ) -> Iterator[tuple[Any, int, Any]]:
        """Yield ``(connection, record time ns, message)``; ``decode="first"`` decodes only the
        first message (the rest yield ``None``), enough for :func:`inspect`."""
        try:
            first = True
            for con, t_ns, raw in self._reader.messages(connections=connections):
                if decode == "all" or first:
                    yield con, t_ns, self._decode(con, raw)
                    first = False
                else:
                    yield con, t_ns, None
        except InputError:
            raise
        except Exception as err:
            raise InputError(
                f"{self.name}: corrupted or truncated ROS bag ({_one_line(err)})"
            ) from None


def _time_field(selector_stamp: str | None, time: str | None) -> str | None:
    stamp = selector_stamp if selector_stamp is not None else time
    if stamp in _RECORD_TIME:
        return None
    return stamp


def read(
    path: str | Path, selectors: list[str], time: str | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read raw channels from a ROS 1 bag or a ROS 2 bag (sqlite3 or MCAP).

    Parameters
    ----------
    path : str or Path
        A ``.bag`` file, a rosbag2 directory, or a ``.db3``/``.mcap`` file inside one.
    selectors : list of str
        ``"/topic:field.sub[index]"``, optionally ending in ``"@header.stamp"``.
    time : str or None
        ``None`` (or ``"record"``): the bag record time of each message; a field path such as
        ``"header.stamp"``: that stamp of each message, for every selector without its own
        ``@`` suffix.

    Returns
    -------
    dict
        ``selector -> (t, values)``, each of shape ``(n,)``, ``t`` in seconds (record time is
        ``ns * 1e-9`` since the epoch), in bag order, not resampled.

    Examples
    --------
    >>> ch = read("trial.bag", ["/remus/nu:twist.linear.x"])  # doctest: +SKIP
    >>> t, u = ch["/remus/nu:twist.linear.x"]  # doctest: +SKIP
    """
    parsed = {s: parse_selector(s) for s in selectors}
    steps = {s: parse_field_path(p[1]) for s, p in parsed.items()}
    stamps = {s: _time_field(p[2], time) for s, p in parsed.items()}
    stamp_steps = {s: parse_field_path(v) for s, v in stamps.items() if v is not None}
    with _Bag(path) as bag:
        topics = bag.topics()
        for s, (topic, _, _) in parsed.items():
            if topic not in topics:
                have = ", ".join(sorted(topics)) or "none"
                raise InputError(f"{bag.name}: no topic {topic!r} (selector {s!r}); has {have}")
        wanted = sorted({p[0] for p in parsed.values()})
        by_topic: dict[str, list[str]] = {}
        for s, p in parsed.items():
            by_topic.setdefault(p[0], []).append(s)
        t_out: dict[str, list[float]] = {s: [] for s in selectors}
        v_out: dict[str, list[float]] = {s: [] for s in selectors}
        cons = [c for tp in wanted for c in topics[tp]]
        counts: dict[int, int] = {}
        for con, t_ns, msg in bag.messages(cons):
            counts[id(con)] = counts.get(id(con), 0) + 1
            for s in by_topic[con.topic]:
                where = f"{bag.name}: {s}"
                v_out[s].append(extract_field(msg, steps[s], where))
                if s in stamp_steps:
                    t_out[s].append(extract_field(msg, stamp_steps[s], where + " (time)"))
                else:
                    t_out[s].append(t_ns * 1e-9)  # record time, ns -> s
        _check_counts(bag.name, cons, counts)
        return {
            s: (np.asarray(t_out[s], dtype=float), np.asarray(v_out[s], dtype=float))
            for s in selectors
        }


def _check_counts(name: str, cons: list[Any], counts: dict[int, int]) -> None:
    """Messages read per connection must equal the bag's index (ROS 1 index records, rosbag2
    ``metadata.yaml``): a shortfall means lost or garbled chunks, which uncompressed MCAP
    chunks without a CRC would otherwise let through as fewer, wrong messages."""
    for con in cons:
        want = getattr(con, "msgcount", None)
        got = counts.get(id(con), 0)
        if want is not None and got != want:
            raise InputError(
                f"{name}: corrupted or truncated ROS bag (topic {con.topic!r}: read {got} "
                f"of the {want} messages its index lists)"
            )


def inspect(path: str | Path) -> dict:
    """Topics and numeric fields of a ROS bag with their counts, time spans and rates.

    Fields come from each topic's first message (arrays expand to ``field[i]``); times are
    record times.

    Returns
    -------
    dict
        ``{"format": "ros1"|"ros2-sqlite3"|"ros2-mcap", "channels": {selector: {"n", "t0", "t1",
        "rate_hz", "msgtype"}}, "topics": {topic: msgtype}}``.

    Examples
    --------
    >>> info = inspect("trial.bag")  # doctest: +SKIP
    >>> sorted(info["channels"])[:1]  # doctest: +SKIP
    ['/cmd:data[0]']
    """
    with _Bag(path) as bag:
        topics = bag.topics()
        channels: dict[str, dict] = {}
        types: dict[str, str] = {}
        for topic, cons in sorted(topics.items()):
            types[topic] = cons[0].msgtype
            times: list[int] = []
            first = None
            counts: dict[int, int] = {}
            for con, t_ns, msg in bag.messages(cons, decode="first"):
                counts[id(con)] = counts.get(id(con), 0) + 1
                times.append(t_ns)
                if first is None:
                    first = msg
            _check_counts(bag.name, cons, counts)
            if first is None:
                continue
            t = np.asarray(times, dtype=float) * 1e-9  # ns -> s
            span = float(t[-1] - t[0])
            rate = (len(t) - 1) / span if span > 0 else 0.0  # mean rate, (n - 1) / span
            for leaf in leaf_fields(first):
                channels[f"{topic}:{leaf}"] = {
                    "n": len(t),
                    "t0": float(t[0]),
                    "t1": float(t[-1]),
                    "rate_hz": rate,
                    "msgtype": cons[0].msgtype,
                }
        return {"format": _format_name(bag.path), "channels": channels, "topics": types}


def _format_name(path: Path) -> str:
    p = resolve_bag_path(path)
    if p.suffix == ".bag":
        return "ros1"
    if any(p.glob("*.mcap")):
        return "ros2-mcap"
    return "ros2-sqlite3"


def _register() -> None:
    from auvsid.io.core import register_reader

    register_reader("rosbag1", lambda p: Path(p).suffix == ".bag", read, inspect)
    register_reader(
        "rosbag2",
        lambda p: Path(p).suffix in (".db3", ".mcap") or (Path(p) / "metadata.yaml").is_file(),
        read,
        inspect,
    )


_register()
