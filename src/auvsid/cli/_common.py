"""Shared CLI plumbing: one-line errors, output directories that are never clobbered."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from auvsid._validation import InputError

# Errors a user can cause; anything else is a bug and keeps its traceback.
USER_ERRORS: tuple[type[BaseException], ...] = (InputError, ValueError, FileNotFoundError,
                                                 FileExistsError, KeyError, OSError)


def fail(message: str, code: int = 2) -> None:
    """Print ``auvsid: error: <message>`` on stderr and exit with ``code``."""
    one_line = " ".join(str(message).split())
    typer.echo(f"auvsid: error: {one_line}", err=True)
    raise typer.Exit(code)


def run_app(app: typer.Typer, argv: list[str]) -> int:
    """Run the typer app, turning user errors into a one-line message and exit code 2."""
    try:
        rv = app(args=argv, standalone_mode=False)
        if isinstance(rv, int) and not isinstance(rv, bool):
            return rv  # click returns a typer.Exit's code in non-standalone mode
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except SystemExit as exc:  # click usage errors in non-standalone mode
        return int(exc.code or 0)
    except USER_ERRORS as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        typer.echo(f"auvsid: error: {' '.join(str(msg).split())}", err=True)
        return 2
    except Exception as exc:  # click.ClickException and friends
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            return exc.exit_code
        raise
    return 0


def prepare_out_dir(out: Path, force: bool) -> Path:
    """Create ``out``; refuse a non-empty existing directory unless ``force``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} exists and is not a directory")
    if out.exists() and any(out.iterdir()) and not force:
        raise FileExistsError(f"--out {out} is not empty; pass --force to overwrite")
    out.mkdir(parents=True, exist_ok=True)
    return out


def emit_json(summary: dict) -> None:
    """Write a machine-readable summary on stdout."""
    sys.stdout.write(json.dumps(summary, indent=2, default=str) + "\n")
