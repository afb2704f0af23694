"""``auvsid calibrate LOG... --vehicle PRIOR --out DIR``: a vehicle file's coefficients from
logs (:func:`auvsid.calibrate.calibrate`), written as ``calibration.json``, ``report.html``
(:mod:`auvsid.report.calibration`) and the calibrated vehicle file
``<PRIOR>-calibrated.toml`` (which ``auvsid simulate --vehicle`` and
:func:`auvsid.sim.load_vehicle` read).

A LOG is a simulator log (``auvsid simulate``'s CSV or Parquet) or any log
:func:`auvsid.io.read_log` reads; for the latter the commands are the channels ``cmd_NAME`` or
``NAME_cmd`` of the vehicle's actuators (or ``--inputs``, in the vehicle's actuator order)
and the measured channels the vehicle's states by name (``u v w p q r``, ``x y z phi theta
psi``).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from auvsid._validation import InputError
from auvsid.cli._common import checked, emit_json

_STATES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def _split(text: str | None) -> list[str] | None:
    if text is None:
        return None
    items = [s.strip() for s in text.split(",")]
    if not all(items):
        raise InputError(f"empty name in the list {text!r}")
    return items


def _names(paths) -> list[str]:
    """A distinct name per log: the file names, with their index where two are the same."""
    names = [Path(p).name for p in paths]
    if len(set(names)) == len(names):
        return names
    return [f"{i}:{n}" for i, n in enumerate(names)]


def _is_sim_log(path: Path) -> bool:
    if path.suffix.lower() in (".parquet", ".pq"):
        return True
    if path.suffix.lower() != ".csv":
        return False
    with path.open("r", encoding="utf-8", errors="replace") as fh:
        return fh.readline().startswith("# auvsid log")


def read_calibration_log(path: Path, vehicle, inputs=None, outputs=None, dt=None):
    """One LOG of ``auvsid calibrate``: a simulator :class:`~auvsid.sim.Log`, or an
    :class:`~auvsid.io.IOData` whose inputs are named ``cmd_NAME`` after the vehicle's
    actuators.

    Raises
    ------
    InputError
        A missing file, or a log without a command channel for one of the vehicle's
        actuators (named).
    """
    from auvsid.io import IOData, inspect_log, read_log
    from auvsid.sim import Log

    path = Path(path)
    if not path.is_file():
        raise InputError(f"log file {str(path)!r} does not exist")
    from auvsid.calibrate.logs import actuator_names

    acts = actuator_names(vehicle)
    if _is_sim_log(path) and inputs is None:
        return Log.read(path)
    chans = list(inspect_log(path)["channels"])
    if inputs is None:
        sel, missing = [], []
        for a in acts:
            hit = next((c for c in (f"cmd_{a}", f"{a}_cmd") if c in chans), None)
            (sel.append(hit) if hit else missing.append(a))
        if missing:
            raise InputError(f"{path}: no command channel for the actuator(s) "
                             f"{', '.join(missing)} of vehicle {vehicle.name!r} (looked for "
                             f"cmd_NAME or NAME_cmd among {', '.join(chans)}; or give --inputs)")
    else:
        sel = list(inputs)
        if len(sel) != len(acts):
            raise InputError(f"--inputs names {len(sel)} channels but vehicle {vehicle.name!r} "
                             f"has {len(acts)} actuators ({', '.join(acts)}), in that order")
    if outputs is None:
        outs = [c for c in chans if c in _STATES or (c.endswith("_meas") and c[:-5] in _STATES)]
        if not outs:
            raise InputError(f"{path}: no measured state channel (u v w p q r, x y z phi "
                             f"theta psi) among {', '.join(chans)}")
    else:
        outs = list(outputs)
    d = read_log(path, sel, outs, dt=dt)
    return IOData(d.t, d.u, d.y, d.dt, [f"cmd_{a}" for a in acts], d.y_names, d.units, d.meta,
                  d.extra)


def calibrate_cmd(
    logs: list[Path] = typer.Argument(..., metavar="LOG...", help="Logs of the vehicle."),
    vehicle: str = typer.Option(..., "--vehicle", help="Prior vehicle: a shipped name or a "
                                                       "TOML vehicle file."),
    out: Path = typer.Option(..., help="Output directory."),
    free: str = typer.Option(None, help="Coefficients to estimate, comma separated dotted "
                                        "names (default: the identifiable subset)."),
    outputs: str = typer.Option(None, help="Measured channels to fit, comma separated "
                                           "(default: every body velocity logged)."),
    inputs: str = typer.Option(None, help="Command channels in the vehicle's actuator order "
                                          "(default: cmd_NAME or NAME_cmd)."),
    dt: float = typer.Option(None, help="Resampling step of a non-simulator log, s."),
    initial_state: str = typer.Option("estimate", help="estimate | measured."),
    current: bool = typer.Option(False, "--current", help="Estimate a constant current per "
                                                         "log."),
    loss: str = typer.Option("linear", help="linear | soft_l1 | huber."),
    prior_weight: float = typer.Option(0.1, help="Weight of the prior on every free "
                                                 "coefficient's relative change."),
    jacobian: str = typer.Option("exact", help="exact | fd."),
    max_nfev: int = typer.Option(100, help="Most residual evaluations."),
    substeps: int = typer.Option(None, help="Integration steps per log sample."),
    start: str = typer.Option("prior", help="prior | shooting: where the fit starts "
                                            "(shooting: a first fit on short windows of the "
                                            "logs, for a prior whose free runs leave the "
                                            "data)."),
    start_window: float = typer.Option(1.0, help="Window length of --start shooting, s."),
    force: bool = typer.Option(False, "--force", help="Replace the outputs of an earlier run "
                                                      "(only files auvsid wrote)."),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON summary on stdout."),
) -> None:
    """Calibrate a vehicle file's coefficients from logs: output error through the simulator,
    identifiability, uncertainty; writes calibration.json and the calibrated vehicle file."""
    from auvsid._outputs import check_output_dir
    from auvsid.calibrate import calibrate
    from auvsid.calibrate.logs import load_prior
    from auvsid.calibrate.result import window_text

    prior = load_prior(vehicle)
    check_output_dir(out, force=force, command="auvsid calibrate", inputs=logs)
    data = [read_calibration_log(p, prior, _split(inputs), None, dt) for p in logs]
    cal = calibrate(data, prior, _split(free), outputs=_split(outputs),
                    initial_state=initial_state, current=current, loss=loss,
                    prior_weight=prior_weight, jacobian=jacobian, max_nfev=max_nfev,
                    substeps=substeps, log_names=_names(logs), start=start,
                    start_window=start_window)
    from auvsid.report.calibration import write_calibration_report

    cal.save(out, force=force, inputs=logs,
             extra={"report.html": lambda path: write_calibration_report(cal, path)})
    toml = next(Path(out).glob("*.toml"))
    summary = {"out": str(out), "vehicle_file": str(toml), "free": cal.names,
               "estimates": cal.estimates, "sigma": cal.sigma,
               "identifiable": cal.identifiable, "n_determined": cal.n_determined,
               "at_sign_bound": cal.at_sign_bound,
               "fit": cal.fit,
               "seconds": cal.provenance["seconds"]}
    if json_out:
        emit_json(json.loads(json.dumps(summary, default=str)))
        return
    typer.echo(f"{'coefficient':40s} {'prior':>12s} {'estimate':>12s} {'sigma':>10s}  "
               "identifiable")
    for n in cal.names:
        typer.echo(f"{n:40s} {cal.prior_values[n]:12.6g} {cal.estimates[n]:12.6g} "
                   f"{cal.sigma[n]:10.3g}  {'yes' if cal.identifiable[n] else 'no'}")
    typer.echo(f"{cal.n_determined} of {len(cal.names)} directions determined, "
               f"{sum(cal.identifiable.values())} coefficients identifiable on their own")
    win = cal.provenance["covariance"].get("window")
    if win:
        typer.echo(f"sigma: {window_text(win)}")
    for c in cal.combinations:
        typer.echo(f"undetermined: {c['text']} (singular value {c['singular_value']:.3g}); "
                   f"suggested: {c['suggestion']}")
    if cal.at_sign_bound:
        typer.echo("at the sign bound (the logs push it across zero; the value is the bound, "
                   "not an estimate): " + ", ".join(cal.at_sign_bound))
    for lg, f in cal.fit.items():
        typer.echo(f"fit {lg}: " + ", ".join(f"{k} {v:.1f} %" for k, v in f.items()))
    typer.echo(f"wrote {out / 'calibration.json'}, {out / 'report.html'} and {toml}")


def register(app: typer.Typer) -> None:
    app.command("calibrate")(checked(calibrate_cmd))
