"""``auvsid reproduce``: the seed paper's three experiments, with figures, numbers and a report."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from auvsid.cli._common import check_seed, checked, emit_json
from auvsid.cli.config import atomic_out_dir, check_out_dir

#: progress steps of a reproduction (simulations and method fits of the three cases)
N_STEPS = 16


def reproduce(
    out: Path = typer.Option(Path("runs/reproduce"), help="Output directory."),
    quick: bool = typer.Option(False, help="Shorter records (same protocols), ~1/3 the time."),
    seed: int = typer.Option(0, help="Seed of every simulation and noise stream."),
    force: bool = typer.Option(
        False, help="Replace the outputs of an earlier run (only files auvsid wrote)."),
    json_out: bool = typer.Option(False, "--json", help="Print metrics.json on stdout."),
) -> None:
    """Reproduce Cases 1-3 of Yan et al. (2014) §4; write metrics.json, figures, report.html."""
    check_seed(seed)
    check_out_dir(out, force, command="reproduce")  # before the slow imports
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from auvsid.experiments.reproduce import reproduce as run

    interactive = sys.stderr.isatty() and not json_out
    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                  transient=False, disable=not interactive) as bar:
        task = bar.add_task("reproduction", total=N_STEPS)

        def progress(text: str) -> None:
            bar.update(task, description=text, advance=1)
            if not interactive and not json_out:
                typer.echo(text, err=True)

        with atomic_out_dir(out, force, command="reproduce") as tmp:
            metrics = run(tmp, quick=quick, seed=seed, progress=progress)
        bar.update(task, completed=N_STEPS, description="done")
    if json_out:
        emit_json(metrics)
        return
    for case in ("case1", "case2"):
        f = metrics[case]["fit_percent"]
        shown = ", ".join(f"{k} {v:.1f} %" if v is not None else f"{k} failed"
                          for k, v in f.items())
        typer.echo(f"{case}: free-run fit {shown}  [{metrics[case]['method']}]")
    tr = metrics["case3"]["trajectory_error_m"]
    mean = tr["mean_after_calibration"]
    typer.echo("case3: mean distance after calibration "
               + (f"{mean:.1f} m, final {tr['final']:.1f} m" if mean is not None else "failed"))
    met = metrics["targets_met"]
    typer.echo("targets met: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in met.items()))
    typer.echo(f"report: {out / 'report.html'}")


def register(app: typer.Typer) -> None:
    app.command("reproduce")(checked(reproduce))
