"""The ``auvsid`` command line: a typer app whose commands are thin calls into the library.

Each command lives in its own module with a ``register(app)`` function. Failures exit
non-zero with a one-line reason (``auvsid: error: ...``), never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import typer

app = typer.Typer(
    name="auvsid",
    help="Identify AUV dynamics from data, and simulate the REMUS 100 platform.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",  # docstrings' hard line breaks join into paragraphs
)

# command modules, each with register(app)
_COMMANDS = ["auvsid.cli.simulate", "auvsid.cli.reproduce", "auvsid.cli.inspect",
             "auvsid.cli.identify", "auvsid.cli.validate", "auvsid.cli.track",
             "auvsid.cli.platform", "auvsid.cli.montecarlo", "auvsid.cli.calibrate"]

for _mod in _COMMANDS:
    importlib.import_module(_mod).register(app)


@app.callback()
def _root() -> None:
    """auvsid: AUV system identification and simulation."""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``auvsid`` console script."""
    from auvsid.cli._common import run_app

    return run_app(app, argv if argv is not None else sys.argv[1:])
