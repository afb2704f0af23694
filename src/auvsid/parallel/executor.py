"""One executor shape for every scheduler: synchronous, a local Dask cluster, or a remote one.

:func:`open_executor` gives an object with ``map_unordered(fn, tasks, max_attempts)``, which
yields one :class:`Outcome` per task *as the tasks complete* (``distributed.as_completed``):

* ``"synchronous"`` runs the tasks in this process, in order (no Dask needed);
* ``"local"`` starts ``LocalCluster(n_workers, threads_per_worker=1, processes=True,
  dashboard_address=None)`` (``docs/conventions.md``) and closes it at the end;
* ``"tcp://host:8786"`` (any ``scheme://`` address) connects to a running scheduler;
* ``None`` means ``$DASK_SCHEDULER_ADDRESS`` if set, else ``"local"`` when
  ``dask.distributed`` is installed, else ``"synchronous"``.

A task that raises, or whose worker dies more often than Dask tolerates (``KilledWorker``),
is resubmitted until it has had ``max_attempts`` attempts; then its last error is reported,
never dropped.  A worker that dies while running a task is replaced by its nanny and the
scheduler reruns the task elsewhere (that rerun is Dask's, not counted as an attempt).
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

from auvsid._validation import InputError

__all__ = ["Outcome", "SynchronousExecutor", "DaskExecutor", "open_executor",
           "resolve_scheduler"]

_EXTRA = "pip install 'auvsid[parallel]'"


@dataclass
class Outcome:
    """What became of one task: ``result`` (None if failed), ``error`` text, ``attempts``."""

    task: dict
    result: object
    error: str | None
    attempts: int


def error_text(exc: BaseException, limit: int = 500) -> str:
    """``"Type: message"`` on one line, at most ``limit`` characters.

    Examples
    --------
    >>> error_text(ValueError("bad\\nthing"))
    'ValueError: bad thing'
    """
    msg = " ".join(f"{type(exc).__name__}: {exc}".split())
    return msg if len(msg) <= limit else msg[: limit - 1] + "…"


def resolve_scheduler(spec: str | None) -> str:
    """Normalise a ``--scheduler`` value: "synchronous", "local" or an address.

    Examples
    --------
    >>> resolve_scheduler("sync"), resolve_scheduler("tcp://10.0.0.5:8786")
    ('synchronous', 'tcp://10.0.0.5:8786')
    """
    if spec is None:
        env = os.environ.get("DASK_SCHEDULER_ADDRESS")
        if env:
            return env
        try:
            import distributed  # noqa: F401
        except ImportError:
            return "synchronous"
        return "local"
    s = str(spec).strip()
    if s in ("synchronous", "sync"):
        return "synchronous"
    if s == "local" or "://" in s:
        return s
    raise InputError(f"--scheduler {spec!r}: expected synchronous, local or an address like "
                     "tcp://host:8786")


def _distributed(scheduler: str, command: str):
    try:
        import distributed
    except ImportError:
        raise InputError(f"auvsid {command} --scheduler {scheduler} needs dask.distributed: "
                         f"{_EXTRA} (or use --scheduler synchronous)") from None
    return distributed


class SynchronousExecutor:
    """Runs every task in this process, in order; the reference for the cluster paths.

    Examples
    --------
    >>> ex = SynchronousExecutor()
    >>> [(o.result, o.attempts) for o in ex.map_unordered(lambda t: t["x"] * 2, [{"x": 1}])]
    [(2, 1)]
    """

    kind = "synchronous"
    address = None
    n_workers = 1

    def map_unordered(self, fn: Callable, tasks: Iterable[dict],
                      max_attempts: int = 3) -> Iterator[Outcome]:
        """Yield an :class:`Outcome` per task (here: in order)."""
        for task in tasks:
            err = None
            for attempt in range(1, max_attempts + 1):
                try:
                    yield Outcome(task, fn(task), None, attempt)
                    break
                except Exception as exc:  # a task's error is data, not a crash
                    err = error_text(exc)
            else:
                yield Outcome(task, None, err, max_attempts)

    def close(self) -> None:
        """Nothing to release."""


class DaskExecutor:
    """Submits tasks to a ``distributed.Client`` and yields them as they complete.

    Parameters
    ----------
    client : distributed.Client
    cluster : distributed.LocalCluster, optional
        Closed with the executor when given (the ``"local"`` scheduler).
    """

    kind = "dask"

    def __init__(self, client, cluster=None):
        self.client = client
        self.cluster = cluster
        self.address = client.scheduler.address if client.scheduler else None

    @property
    def n_workers(self) -> int:
        """Workers the scheduler currently knows."""
        return len(self.client.scheduler_info().get("workers", {}))

    def map_unordered(self, fn: Callable, tasks: Iterable[dict],
                      max_attempts: int = 3) -> Iterator[Outcome]:
        """Yield an :class:`Outcome` per task as it completes; failed tasks resubmitted."""
        from distributed import as_completed

        token = uuid.uuid4().hex[:8]
        meta: dict = {}

        def submit(task, attempt):
            key = f"{getattr(fn, '__name__', 'task')}-{task.get('run_id', id(task))}-" \
                  f"{token}-a{attempt}"
            fut = self.client.submit(fn, task, key=key, pure=False)
            meta[fut.key] = (task, attempt)
            return fut

        ac = as_completed([submit(t, 1) for t in tasks])
        for fut in ac:
            task, attempt = meta.pop(fut.key)
            if fut.status == "finished":
                try:
                    result = fut.result()
                except Exception as exc:  # lost between finishing and fetching
                    result, err = None, error_text(exc)
                else:
                    fut.release()
                    yield Outcome(task, result, None, attempt)
                    continue
            else:
                try:
                    err = error_text(fut.exception())
                except Exception as exc:  # cancelled (e.g. the scheduler restarted)
                    err = error_text(exc)
            fut.release()
            if attempt < max_attempts:
                ac.add(submit(task, attempt + 1))
            else:
                yield Outcome(task, None, err, attempt)

    def close(self) -> None:
        """Close the client, and the cluster if this executor started it."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


@contextlib.contextmanager
def open_executor(scheduler: str | None = None, n_workers: int | None = None,
                  command: str = "montecarlo"):
    """Context manager yielding an executor for ``scheduler`` (see the module docstring).

    Parameters
    ----------
    scheduler : str, optional
    n_workers : int, optional
        Workers of a ``"local"`` cluster (default: the CPU count).
    command : str
        Named in the error when ``dask.distributed`` is missing.

    Examples
    --------
    >>> with open_executor("synchronous") as ex:
    ...     [o.result for o in ex.map_unordered(len, [[1, 2], [3]])]
    [2, 1]
    """
    sched = resolve_scheduler(scheduler)
    if sched == "synchronous":
        ex = SynchronousExecutor()
    else:
        distributed = _distributed(sched, command)
        if sched == "local":
            n = int(n_workers or os.cpu_count() or 1)
            if n < 1:
                raise InputError(f"--workers must be >= 1, got {n}")
            cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1,
                                               processes=True, dashboard_address=None)
            ex = DaskExecutor(distributed.Client(cluster), cluster)
        else:
            try:
                client = distributed.Client(sched, timeout="20s")
            except OSError as exc:
                raise InputError(f"--scheduler {sched}: cannot connect ({exc})") from None
            ex = DaskExecutor(client)
    try:
        yield ex
    finally:
        ex.close()
