"""The platform's one message interface: typed messages and the bus that carries them.

Every component of the platform (the model computer with motion and mission control, the
online identifier, the surface interface) talks only through messages. A message is a plain
dict ``{"topic": str, "t": float, "payload": dict}`` whose payload is JSON-serialisable
(numbers, strings, lists, dicts), so it can cross a process boundary or a websocket
unchanged. :func:`message` builds and checks one.

A component is an object with ``topics`` (the topics it subscribes to) and
``handle(msg) -> list[msg]`` (the messages it publishes in response). A bus delivers a
published message to every subscriber of its topic, then the messages they publish, breadth
first, until nothing is left; :meth:`Bus.publish` returns every message that was delivered,
in order. The order is fixed by the subscription order, so :class:`LocalBus` (all components
in this process) and :class:`ProcessBus` (each component in its own process, connected by
pipes) give the same messages in the same order for the same inputs.

Examples
--------
>>> class Clock:
...     topics = ("tick",)
...     def handle(self, msg):
...         return [message("event", msg["t"], {"event": "ticked",
...                                             "n": msg["payload"]["n"] + 1})]
>>> bus = LocalBus([Clock()])
>>> [(m["topic"], m["payload"]["n"]) for m in bus.publish(message("tick", 0.0, {"n": 1}))]
[('tick', 1), ('event', 2)]
"""

from __future__ import annotations

import math
import multiprocessing as mp

from auvsid._validation import InputError

__all__ = ["TOPICS", "message", "check_message", "LocalBus", "ProcessBus", "make_bus"]

#: Topics of the platform and who publishes them.
TOPICS = {
    "tick": "clock -> model computer: advance the simulation by payload['seconds']",
    "command": "surface interface -> mission control: an operator action (validated)",
    "deploy": "surface interface -> mission control: fly a new mission",
    "telemetry": "model computer -> all: the rows recorded since the last telemetry",
    "event": "mission control -> all: a mission event or operator action, with its time",
    "identifier": "identifier -> all: online model fit (%) and eigenvalues",
    "log_request": "surface interface -> model computer: write the session log to a file",
    "log_ready": "model computer -> surface interface: the path of the written log",
    "error": "any -> surface interface: a refused request, one-line message",
    "stop": "bus -> all: shut the component down",
}


def _check_json(value, where: str, depth: int = 0):
    if depth > 8:
        raise InputError(f"{where}: nested too deeply")
    if value is None or isinstance(value, (bool, str)):
        return
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"{where}: {value!r} is not a finite number")
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_json(v, f"{where}[{i}]", depth + 1)
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise InputError(f"{where}: key {k!r} is not a string")
            _check_json(v, f"{where}.{k}", depth + 1)
        return
    raise InputError(f"{where}: {type(value).__name__} is not JSON-serialisable")


def check_message(msg) -> dict:
    """Check that ``msg`` is a platform message; return it.

    Raises :class:`~auvsid._validation.InputError` naming the first problem: not a dict,
    unknown topic, a time that is not a finite number, a payload that is not a dict of
    JSON values (NaN and infinity are refused: JSON has no such numbers).

    >>> check_message({"topic": "tick", "t": 0.0, "payload": {"seconds": 1.0}})["topic"]
    'tick'
    >>> check_message({"topic": "warp", "t": 0.0, "payload": {}})
    Traceback (most recent call last):
    ...
    auvsid._validation.InputError: unknown topic 'warp'; topics are tick, command, deploy, \
telemetry, event, identifier, log_request, log_ready, error, stop
    """
    if not isinstance(msg, dict) or set(msg) != {"topic", "t", "payload"}:
        raise InputError("a message is a dict with exactly the keys topic, t, payload")
    if msg["topic"] not in TOPICS:
        raise InputError(f"unknown topic {msg['topic']!r}; topics are {', '.join(TOPICS)}")
    t = msg["t"]
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
        raise InputError(f"message time must be a finite number, got {t!r}")
    if not isinstance(msg["payload"], dict):
        raise InputError("message payload must be a dict")
    _check_json(msg["payload"], "payload")
    return msg


def message(topic: str, t: float, payload: dict | None = None) -> dict:
    """A checked message ``{"topic", "t", "payload"}`` (see :func:`check_message`).

    >>> message("tick", 1.5, {"seconds": 0.1})
    {'topic': 'tick', 't': 1.5, 'payload': {'seconds': 0.1}}
    """
    return check_message({"topic": topic, "t": float(t) if not isinstance(t, bool) else t,
                          "payload": {} if payload is None else payload})


class LocalBus:
    """All components in this process: a published message is handed to each subscriber
    in subscription order, then their replies, breadth first (see the module docstring).

    Parameters
    ----------
    components : sequence
        Objects with ``topics`` and ``handle(msg) -> list[msg]``.
    """

    def __init__(self, components):
        self.components = list(components)
        for c in self.components:
            if not hasattr(c, "handle") or not hasattr(c, "topics"):
                raise InputError(f"{type(c).__name__} is not a component (needs topics and "
                                 "handle(msg))")

    def _deliver(self, i: int, msg: dict) -> list:
        return list(self.components[i].handle(msg) or [])

    def publish(self, msg: dict) -> list:
        """Deliver ``msg`` and everything published in response; return them all in order."""
        queue = [check_message(msg)]
        delivered = []
        while queue:
            m = queue.pop(0)
            delivered.append(m)
            for i, c in enumerate(self.components):
                if m["topic"] in c.topics:
                    queue.extend(check_message(r) for r in self._deliver(i, m))
        return delivered

    def close(self) -> None:
        """Nothing to release in one process."""


def _serve(factory, args, conn) -> None:
    """Child process: build the component, then answer each message with its replies.

    Ctrl-C is the parent's to handle (it stops the children with a ``stop`` message)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        comp = factory(*args)
    except Exception as exc:  # pragma: no cover - reported to the parent
        conn.send(("fail", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ok", list(comp.topics)))
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg["topic"] == "stop":
            conn.send(("ok", []))
            return
        try:
            conn.send(("ok", list(comp.handle(msg) or [])))
        except Exception as exc:
            conn.send(("fail", f"{type(exc).__name__}: {' '.join(str(exc).split())}"))


class _Remote:
    """The parent's handle on a component running in a child process."""

    def __init__(self, ctx, factory, args):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(factory, args, child), daemon=True)
        self.proc.start()
        child.close()
        status, value = self.conn.recv()
        if status != "ok":
            raise InputError(f"component {factory.__name__} failed to start: {value}")
        self.topics = tuple(value)
        self.name = factory.__name__

    def handle(self, msg):
        self.conn.send(msg)
        status, value = self.conn.recv()
        if status != "ok":
            raise RuntimeError(f"component {self.name} failed: {value}")
        return value

    def close(self):
        try:
            self.conn.send({"topic": "stop", "t": 0.0, "payload": {}})
            self.conn.recv()
        except (OSError, EOFError):
            pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():  # pragma: no cover
            self.proc.terminate()


class ProcessBus(LocalBus):
    """Each component in its own process (``multiprocessing``, spawn start method), joined
    to this process by a pipe; same delivery order as :class:`LocalBus`.

    Parameters
    ----------
    specs : sequence of (factory, args)
        ``factory(*args)`` builds the component in the child; both must be picklable
        (module-level callables, plain arguments).
    """

    def __init__(self, specs):
        ctx = mp.get_context("spawn")
        self.components = []
        try:
            for factory, args in specs:
                self.components.append(_Remote(ctx, factory, tuple(args)))
        except Exception:
            self.close()
            raise

    def close(self) -> None:
        """Stop every child process."""
        for c in self.components:
            c.close()
        self.components = []


def make_bus(specs, processes: bool = False):
    """The bus for component ``specs`` ``[(factory, args), ...]``: one process
    (:class:`LocalBus`, default) or one process per component (:class:`ProcessBus`).

    >>> class Sink:
    ...     topics = ("event",)
    ...     def handle(self, msg):
    ...         return []
    >>> len(make_bus([(Sink, ())]).publish(message("event", 0.0, {"event": "x"})))
    1
    """
    if processes:
        return ProcessBus(specs)
    return LocalBus([factory(*args) for factory, args in specs])
