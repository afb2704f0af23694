"""Logs in: read sea-trial and simulator logs onto a uniform grid (issue 7,
``docs/io.md``).

Public names: :class:`IOData`, :func:`read_log`, :func:`read_segments`, :func:`inspect_log`,
:func:`register_reader`, :func:`example_log_path`. Format modules are imported lazily when a
matching file is read (``core._LAZY``), so this package needs none of the optional backends
(pyarrow, h5py, rosbags, pyulog).

Examples
--------
>>> from auvsid.io import example_log_path, read_log
>>> d = read_log(example_log_path(), inputs=["n_cmd", "delta_r_cmd", "delta_s_cmd"],
...              outputs=["u", "v", "w", "p", "q", "r"])
>>> d.meta["format"], d.y.shape[1]
('csv', 6)
"""

from __future__ import annotations

from pathlib import Path

from auvsid.io.core import (
    Channel,
    channel_summary,
    inspect_log,
    read_log,
    read_segments,
    register_reader,
    registered_readers,
)
from auvsid.io.iodata import IOData

__all__ = [
    "Channel",
    "IOData",
    "channel_summary",
    "example_log_path",
    "inspect_log",
    "read_log",
    "read_segments",
    "register_reader",
    "registered_readers",
]


def example_log_path() -> Path:
    """Path of the example log shipped with the package: ``data/example_remus.csv``, 10 Hz,
    columns ``t, n_cmd, delta_r_cmd, delta_s_cmd, u, v, w, p, q, r`` (rpm, rad, m/s, rad/s),
    made by ``scripts/make_example_log.py`` with the REMUS 100 simulator and Case 2 noise.

    Examples
    --------
    >>> example_log_path().name
    'example_remus.csv'
    """
    return Path(__file__).resolve().parent.parent / "data" / "example_remus.csv"
