"""Shared CLI plumbing: one error path, warnings on the terminal, budgets before work.

Every failure a user can cause — a usage error the parser finds (unknown option or
command, a value of the wrong type, a missing argument), or a bad value the library
refuses — ends as one line ``auvsid: error: ...`` on stderr and exit status 2, never a
traceback.  The parser's exceptions are typer's own (typer >= 0.2x bundles click as
``typer._click``) or click's (older typer); both families are recognised here by their
base classes, so the behaviour does not depend on which typer an install resolves.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import typer

from auvsid._validation import InputError

# Errors a user can cause; anything else is a bug and keeps its traceback.
USER_ERRORS: tuple[type[BaseException], ...] = (InputError, ValueError, FileNotFoundError,
                                                 FileExistsError, KeyError, OSError,
                                                 MemoryError)


def _parser_exceptions() -> tuple[tuple[type, ...], tuple[type, ...]]:
    """(usage-error classes, abort classes) of the installed typer and of click."""
    usage: list[type] = []
    abort: list[type] = []
    for mod, exc_name, abort_name in (("typer._click.exceptions", "ClickException", "Abort"),
                                      ("click.exceptions", "ClickException", "Abort")):
        try:
            m = __import__(mod, fromlist=[exc_name])
        except ImportError:
            continue
        usage.append(getattr(m, exc_name))
        if hasattr(m, abort_name):
            abort.append(getattr(m, abort_name))
    if hasattr(typer, "Abort"):
        abort.append(typer.Abort)
    return tuple(usage), tuple(abort)


_USAGE, _ABORT = _parser_exceptions()


def one_line(message) -> str:
    """Collapse whitespace and newlines: the message as one line."""
    return " ".join(str(message).split())


def fail(message: str, code: int = 2) -> None:
    """Print ``auvsid: error: <message>`` on stderr and exit with ``code``."""
    typer.echo(f"auvsid: error: {one_line(message)}", err=True)
    raise typer.Exit(code)


def warn(message: str) -> None:
    """Print ``auvsid: warning: <message>`` on stderr (rich, yellow on a terminal)."""
    from rich.console import Console
    from rich.text import Text

    Console(stderr=True, highlight=False, soft_wrap=True).print(
        Text(f"auvsid: warning: {one_line(message)}", style="yellow"))


def _usage_message(exc) -> str:
    """The parser's message, with the command it concerns."""
    msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    ctx = getattr(exc, "ctx", None)
    where = getattr(ctx, "command_path", None) if ctx is not None else None
    hint = f" (see '{where} --help')" if where else ""
    return one_line(msg) + hint


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the CLI: one ``auvsid: warning:`` line, no source line."""
    warn(f"{message}")


def run_app(app: typer.Typer, argv: list[str]) -> int:
    """Run the typer app; user and usage errors become one line on stderr and exit 2;
    warnings are printed as one ``auvsid: warning:`` line each."""
    import warnings

    shown = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        return _run(app, argv)
    finally:
        warnings.showwarning = shown


def _run(app: typer.Typer, argv: list[str]) -> int:
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="auvsid")
        if isinstance(rv, int) and not isinstance(rv, bool):
            return rv  # click returns a typer.Exit's code in non-standalone mode
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt:
        typer.echo("auvsid: interrupted", err=True)
        return 130
    except USER_ERRORS as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        if isinstance(exc, MemoryError):
            msg = f"out of memory ({exc or 'the request is too large for this machine'})"
        typer.echo(f"auvsid: error: {one_line(msg)}", err=True)
        return 2
    except Exception as exc:
        if _ABORT and isinstance(exc, _ABORT):
            typer.echo("auvsid: interrupted", err=True)
            return 130
        if _USAGE and isinstance(exc, _USAGE):
            if type(exc).__name__ == "NoArgsIsHelpError":  # bare group: its help, exit 0
                ctx = getattr(exc, "ctx", None)
                if ctx is not None:
                    typer.echo(ctx.get_help())
                return 0
            typer.echo(f"auvsid: error: {_usage_message(exc)}", err=True)
            return 2
        raise
    return 0


#: parameter name -> option name where they differ
_OPTION_NAMES = {"fmt": "--format", "json_out": "--json"}


def option_name(param: str) -> str:
    """The command-line spelling of a command's parameter (``max_gap`` -> ``--max-gap``)."""
    return _OPTION_NAMES.get(param, f"--{param.replace('_', '-')}")


def checked(fn):
    """Wrap a command function: a text option given empty (``--time ""``) is refused in one
    line before the command runs (an empty channel, method or address is never a choice)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        for key, value in kwargs.items():
            values = value if isinstance(value, (list, tuple)) else [value]
            if any(isinstance(v, str) and not v.strip() for v in values):
                raise InputError(f"{option_name(key)} is empty")
        return fn(*args, **kwargs)

    return wrapper


def check_seed(seed, what: str = "--seed") -> int | None:
    """A seed of :func:`numpy.random.default_rng`: an integer in [0, 2**63) (or None)."""
    if seed is None:
        return None
    if not 0 <= int(seed) < 2**63:
        raise InputError(f"{what} must be an integer in [0, 2**63), got {seed}")
    return int(seed)


def check_count(value, what: str, least: int = 1, most: int | None = None) -> int | None:
    """An integer option in [least, most] (or None)."""
    if value is None:
        return None
    v = int(value)
    if v < least or (most is not None and v > most):
        rng = f">= {least}" if most is None else f"in [{least}, {most}]"
        raise InputError(f"{what} must be {rng}, got {v}")
    return v


def emit_json(summary: dict) -> None:
    """Write a machine-readable summary on stdout."""
    sys.stdout.write(json.dumps(summary, indent=2, default=str) + "\n")


def prepare_out_dir(out: Path, force: bool, command: str = "auvsid", inputs=()) -> Path:
    """Check ``out`` (:func:`auvsid._outputs.check_output_dir`) and create it."""
    from auvsid._outputs import check_output_dir

    out = check_output_dir(out, force=force, command=command, inputs=inputs)
    out.mkdir(parents=True, exist_ok=True)
    return out


# --------------------------------------------------------------------------- budgets
#: most samples one command may simulate or read: the simulator's log keeps ~25 float64
#: values a sample (time, pose, velocities, commands, applied inputs), ~200 bytes, so 1e7
#: samples are ~2 GB, and its Python time step limits it to some 1e4-1e5 samples per second
MAX_SAMPLES = 10_000_000
#: most floating-point operations one identification may ask for (a few minutes on one
#: core at a few GFLOP/s)
MAX_FLOPS = 5e11


def check_budget_simulate(duration: float, dt: float) -> int:
    """Refuse a simulation whose sample count duration/dt exceeds :data:`MAX_SAMPLES`.

    Returns the number of samples.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be finite and > 0 s, got {duration}")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be finite and > 0 s, got {dt}")
    n = duration / dt
    if n < 2:
        raise InputError(f"--duration {duration:g} s at --dt {dt:g} s gives fewer than 2 "
                         "samples; lower --dt or lengthen --duration")
    if n > MAX_SAMPLES:
        gib = n * 200 / 2**30
        raise InputError(f"--duration {duration:g} s at --dt {dt:g} s is {n:.3g} samples "
                         f"(a log of about {gib:.3g} GiB), more than one run does "
                         f"({MAX_SAMPLES:.0e} samples); shorten --duration or raise --dt")
    return int(n)


def subspace_flops(n_samples: int, n_inputs: int, n_outputs: int, order: int | None,
                   horizon: int | None) -> tuple[float, int]:
    """Estimated cost of a subspace identification: (flops, horizon used).

    The block-Hankel data matrix has (2 s)(m + l) rows and about N columns; its QR
    factorisation costs ~ 2 N rows² flops (Golub & Van Loan, *Matrix Computations*, 4th ed.,
    §5.2.2); B and D add a least-squares problem of N l rows and n m + l m columns. With no
    horizon given, the library's default s = max(ceil(n / l) + 1, min(10, 2 n)) is used.
    """
    n = int(order or 1)
    s = int(horizon) if horizon is not None else max(math.ceil(n / n_outputs) + 1,
                                                      min(10, 2 * n), 2)
    rows = 2 * s * (n_inputs + n_outputs)
    cols = max(n_samples - 2 * s + 1, 1)
    qr = 2.0 * cols * rows**2
    # B, D by least squares: N l equations in n m + l m unknowns (Verhaegen & Verdult,
    # Filtering and System Identification, 2007, §9.2.4)
    bd = 2.0 * n_samples * n_outputs * (n * n_inputs + n_outputs * n_inputs) ** 2
    return qr + bd, s


def check_budget_identify(n_samples: int, n_inputs: int, n_outputs: int, order, horizon,
                          method) -> None:
    """Refuse an identification whose order, horizon or cost the data cannot carry."""
    if order is None and horizon is None:
        return
    if order is not None:
        n, m, l_ = int(order), n_inputs, n_outputs
        n_par = n * (m + l_) + m * l_  # free parameters of (A, B, C, D) up to a similarity
        if n_samples * l_ < 5 * n_par:  # (Ljung, System Identification, 1999, §4.3)
            most = max(int((n_samples * l_ / 5 - m * l_) // (m + l_)), 0)
            raise InputError(f"--order {n} has {n_par} free parameters, more than the "
                             f"{n_samples} estimation samples x {l_} outputs can determine "
                             f"(5 values per parameter); use --order <= {most} or a longer "
                             "log")
    flops, s = subspace_flops(n_samples, n_inputs, n_outputs, order, horizon)
    rows = 2 * s * (n_inputs + n_outputs)
    if rows >= n_samples:
        raise InputError(f"horizon {s} gives {rows} Hankel rows, more than the {n_samples} "
                         "samples of the log; lower --order/--horizon")
    if flops > MAX_FLOPS:
        what = f"--order {order}" if horizon is None else f"--horizon {horizon}"
        raise InputError(f"{what} ({method or 'subspace'}, horizon {s}, {n_samples} samples) "
                         f"costs about {flops:.2g} flops (the QR of a {rows} x {n_samples} "
                         f"Hankel matrix and the B, D least squares), more than this command "
                         f"allows ({MAX_FLOPS:.0e}); "
                         "lower --order/--horizon, or pass --dt/--t-range for fewer samples")


def check_budget_samples(t_span: float, dt: float | None, what: str = "--dt") -> None:
    """Refuse a resampling step that turns the log's time span into too many samples."""
    if dt is None:
        return
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{what} must be finite and > 0 s, got {dt}")
    n = t_span / dt
    if n > MAX_SAMPLES:
        raise InputError(f"{what} {dt:g} s over the log's {t_span:g} s gives {n:.3g} samples, "
                         f"more than this command does ({MAX_SAMPLES:.0e}); raise {what}")
