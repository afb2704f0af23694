"""``auvsid inspect LOG``: channels (topics, fields), rates, time span and gaps of a log."""

from __future__ import annotations

from pathlib import Path

import typer

from auvsid.cli._common import checked, emit_json, warn
from auvsid.cli.config import load_config, resolve

DEFAULTS = {"data": {"log": None, "format": None}}


def inspect(
    log: Path = typer.Argument(None, metavar="LOG", help="Log file (or [data] log)."),
    fmt: str = typer.Option(None, "--format", help="Reader (default: from the file)."),
    config: Path = typer.Option(None, help="TOML configuration file ([data] log, format)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """List the channels of a log with their sample count, rate, time span and gaps
    (a thin call into auvsid.io.inspect_log)."""
    from auvsid import io
    from auvsid._validation import InputError
    from auvsid.cli.validate import jsonable

    file_cfg = load_config(config)
    cfg = resolve(DEFAULTS, {"data": {k: v for k, v in file_cfg.get("data", {}).items()
                                      if k in DEFAULTS["data"]}},
                  {"data": {"log": None if log is None else str(log), "format": fmt}})
    if cfg["data"]["log"] is None:
        raise InputError("no log given: pass LOG or set [data] log in --config")
    path = Path(cfg["data"]["log"])
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such log file")
    info = io.inspect_log(path, format=cfg["data"]["format"])
    faults = time_faults(info)
    for text in faults:
        warn(f"{path}: {text}")
    if json_out:
        emit_json(jsonable(info))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{path} ({info.get('format', '?')})")
    for col in ("channel", "n", "rate [Hz]", "t0 [s]", "t1 [s]", "gaps", "time faults"):
        table.add_column(col, justify="left" if col == "channel" else "right")
    for name, ch in info.get("channels", {}).items():
        gaps = ch.get("gaps")
        ngaps = len(gaps) if isinstance(gaps, (list, tuple)) else (gaps if gaps else 0)
        table.add_row(str(name), str(ch.get("n", "")), _num(ch.get("rate_hz")),
                      _num(ch.get("t0")), _num(ch.get("t1")), str(ngaps),
                      _faults(ch.get("time_faults")))
    Console(width=120).print(table)
    for key, value in info.items():
        if key not in ("channels", "format"):
            typer.echo(f"{key}: {value}")


_FAULT_WORDS = {"nan": "NaN or infinite", "backwards": "going backwards",
                "repeated": "repeated"}


def _faults(f: dict | None) -> str:
    if not f:
        return ""
    return ", ".join(f"{v} {k}" for k, v in f.items() if v)


def time_faults(info: dict) -> list[str]:
    """One sentence per kind of time fault of a log's channels (``time_faults`` of
    :func:`auvsid.io.core.channel_summary`): NaN stamps, steps back, repeated stamps.

    Examples
    --------
    >>> time_faults({"channels": {"u": {"time_faults": {"nan": 1, "backwards": 2}},
    ...                           "q": {"time_faults": {"backwards": 2}}, "r": {}}})
    ['time stamps NaN or infinite 1 time(s) in u', 'time stamps going backwards 2 time(s) \
in u, q']
    """
    by_kind: dict = {}
    for name, ch in info.get("channels", {}).items():
        for kind, count in (ch.get("time_faults") or {}).items():
            if count:
                by_kind.setdefault((kind, count), []).append(str(name))
    out = []
    for (kind, count), names in by_kind.items():
        shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
        out.append(f"time stamps {_FAULT_WORDS.get(kind, kind)} {count} time(s) in {shown}")
    return out


def _num(x) -> str:
    return "" if x is None else f"{float(x):.6g}"


def register(app: typer.Typer) -> None:
    app.command("inspect")(checked(inspect))
