"""Parquet result store of a study: one row per run id, appended as results arrive.

Rows are buffered and written as numbered part files ``runs/part-000001.parquet``, ... (each
written to a temporary name and renamed, so a part is either whole or absent, even if the
process is killed).  Reading the store takes, for every run id, the row of the latest part:
a run that failed and was retried later is replaced by its new row, never duplicated, and
its attempts add up.  :meth:`ResultStore.done` are the run ids with status "ok", which a
rerun skips.  :meth:`ResultStore.consolidate` writes the deduplicated ``results.parquet``.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

__all__ = ["COLUMNS", "ResultStore"]

_PART = re.compile(r"part-(\d{6,})\.parquet")

#: column name -> pyarrow type name ("list" = list of float64)
COLUMNS = {
    "run_index": "int64", "run_id": "string", "method": "string", "n_samples": "int64",
    "input_std": "float64", "input_snr_db": "float64", "replicate": "int64", "seed": "int64",
    "spawn_key": "string",
    "status": "string", "error": "string", "attempts": "int64",
    "eig_real": "list", "eig_imag": "list", "eig_bias": "list",
    "eig_err_max": "float64", "eig_err_mean": "float64", "fit_percent": "float64",
    "wall_s": "float64", "cpu_s": "float64", "worker": "string",
}
#: columns that depend on where and when a run ran (left out when comparing schedulers)
VOLATILE = ("wall_s", "cpu_s", "worker")


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        from auvsid._validation import InputError

        raise InputError("the Monte Carlo result store writes Parquet and needs pyarrow: "
                         "pip install 'auvsid[io]'") from None
    return pa, pq


def schema():
    """The pyarrow schema of a result row."""
    pa, _ = _pa()
    types = {"int64": pa.int64(), "string": pa.string(), "float64": pa.float64(),
             "list": pa.list_(pa.float64())}
    return pa.schema([(k, types[v]) for k, v in COLUMNS.items()])


class ResultStore:
    """Append-only Parquet parts under ``directory/runs``; see the module docstring.

    Parameters
    ----------
    directory : str or Path
    flush_every : int
        Rows buffered before a part is written (a part is also written after
        ``flush_seconds`` and on :meth:`flush`).
    flush_seconds : float

    Examples
    --------
    >>> import tempfile
    >>> st = ResultStore(tempfile.mkdtemp(), flush_every=1)
    >>> st.append({"run_index": 0, "run_id": "a", "status": "failed", "attempts": 2})
    >>> st.append({"run_index": 0, "run_id": "a", "status": "ok", "attempts": 1})
    >>> rows = st.rows()
    >>> len(rows), rows["a"]["status"], rows["a"]["attempts"], sorted(st.done())
    (1, 'ok', 3, ['a'])
    """

    def __init__(self, directory, flush_every: int = 16, flush_seconds: float = 2.0):
        self.directory = Path(directory)
        self.parts = self.directory / "runs"
        self.parts.mkdir(parents=True, exist_ok=True)
        self.flush_every = int(flush_every)
        self.flush_seconds = float(flush_seconds)
        self._buffer: list[dict] = []
        self._last = time.monotonic()
        self._rows = self._read()
        self._seq = max((int(m.group(1)) for p in self.parts.iterdir()
                         if (m := _PART.fullmatch(p.name))), default=0)

    # ----------------------------------------------------------------- reading
    def _part_files(self) -> list[Path]:
        return sorted((p for p in self.parts.iterdir() if _PART.fullmatch(p.name)),
                      key=lambda p: int(_PART.fullmatch(p.name).group(1)))

    def _read(self) -> dict:
        rows: dict = {}
        files = self._part_files()
        if not files:
            return rows
        _, pq = _pa()
        for f in files:
            for row in pq.read_table(f).to_pylist():
                self._merge(rows, row)
        return rows

    @staticmethod
    def _merge(rows: dict, row: dict) -> None:
        """The newer row of a run replaces the older; attempts of a failed one carry over."""
        old = rows.get(row["run_id"])
        if old is not None:
            if old.get("status") == "ok":
                return  # an ok run is final: never recomputed, never replaced
            row = {**row, "attempts": (row.get("attempts") or 0) + (old.get("attempts") or 0)}
        rows[row["run_id"]] = row

    def rows(self) -> dict:
        """run id -> the run's current row (written or buffered)."""
        return dict(self._rows)

    def done(self) -> set:
        """Run ids with status "ok" (a rerun skips them)."""
        return {k for k, r in self._rows.items() if r.get("status") == "ok"}

    def attempts(self, run_id: str) -> int:
        """Attempts already spent on ``run_id`` in earlier sessions (0 if none)."""
        r = self._rows.get(run_id)
        return int(r.get("attempts") or 0) if r else 0

    # ----------------------------------------------------------------- writing
    def append(self, row: dict) -> None:
        """Add one row; the stored row may carry over the attempts of an earlier failure."""
        self._buffer.append(row)
        self._merge(self._rows, row)
        if len(self._buffer) >= self.flush_every or \
                time.monotonic() - self._last >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as the next part file (atomically)."""
        self._last = time.monotonic()
        if not self._buffer:
            return
        pa, pq = _pa()
        self._seq += 1
        table = pa.Table.from_pylist([{k: r.get(k) for k in COLUMNS} for r in self._buffer],
                                     schema=schema())
        final = self.parts / f"part-{self._seq:06d}.parquet"
        tmp = self.parts / f".{final.name}.tmp-{os.getpid()}"
        pq.write_table(table, tmp)
        os.replace(tmp, final)
        self._buffer = []

    def table(self):
        """The deduplicated rows as a pyarrow Table sorted by run index."""
        pa, _ = _pa()
        rows = sorted(self._rows.values(), key=lambda r: (r.get("run_index"), r["run_id"]))
        return pa.Table.from_pylist([{k: r.get(k) for k in COLUMNS} for r in rows],
                                    schema=schema())

    def consolidate(self, path=None) -> Path:
        """Flush and write :meth:`table` to ``results.parquet`` (atomically); its path."""
        _, pq = _pa()
        self.flush()
        path = Path(path) if path is not None else self.directory / "results.parquet"
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        pq.write_table(self.table(), tmp)
        os.replace(tmp, path)
        return path
