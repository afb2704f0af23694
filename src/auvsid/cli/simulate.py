"""``auvsid simulate``: run the REMUS 100 simulator and write the log and a figure."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from auvsid._validation import InputError
from auvsid.cli._common import emit_json, prepare_out_dir


def parse_noise(spec: str | None):
    """Parse ``--noise`` into a :class:`auvsid.sim.NoiseSpec` (or None).

    Accepted forms (per channel values are the same for every channel of a signal):

    - ``none``
    - ``30dB``: the same SNR in dB for input- and output-measurement noise;
    - ``process=0.5,input=0.01,output=0.002``: standard deviations (process noise in
      the simulator's force units, inputs in rpm/rad, outputs in m/s and rad/s);
    - ``input=30dB,output=25dB,process=0.5``: SNRs and standard deviations mixed.
    """
    from auvsid.sim import NoiseSpec

    if spec is None or spec.strip().lower() in ("", "none", "off", "0"):
        return None
    text = spec.strip().replace(" ", "")
    if text.lower().endswith("db") and "=" not in text:
        snr = _number(text[:-2], "--noise")
        return NoiseSpec(input_snr_db=snr, output_snr_db=snr)
    kwargs: dict[str, float] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or key not in ("process", "input", "output"):
            raise InputError(
                f"--noise {spec!r}: expected 'none', '30dB' or comma-separated "
                "process=/input=/output= values (std, or SNR with a dB suffix)"
            )
        if value.lower().endswith("db"):
            kwargs[f"{key}_snr_db"] = _number(value[:-2], f"--noise {key}")
        else:
            kwargs[f"{key}_std"] = _number(value, f"--noise {key}")
    return NoiseSpec(**kwargs)


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{what}: {text!r} is not finite")
    return v


def parse_current(spec: str | None):
    """``--current SPEED[,DIRECTION_DEG]`` → (speed m/s, direction rad) or None."""
    if spec is None or spec.strip().lower() in ("", "none", "0"):
        return None
    parts = spec.split(",")
    if len(parts) > 2:
        raise InputError(f"--current {spec!r}: expected SPEED[,DIRECTION_DEG]")
    speed = _number(parts[0], "--current speed")
    if speed < 0:
        raise InputError(f"--current speed must be >= 0 m/s, got {speed}")
    direction = math.radians(_number(parts[1], "--current direction")) if len(parts) == 2 else 0.0
    return speed, direction


def simulate(
    vehicle: str = typer.Option("remus100-fossen", help="Vehicle name or path to a TOML file."),
    signal: str = typer.Option("sines", help="Excitation design (see --list-signals)."),
    duration: float = typer.Option(600.0, help="Duration in s."),
    dt: float = typer.Option(0.02, help="Integration step in s."),
    noise: str = typer.Option(
        "none", help="EIV noise: none | 30dB | process=S,input=S|NdB,output=S|NdB."
    ),
    current: str = typer.Option("none", help="Ocean current SPEED[,DIRECTION_DEG] (towards)."),
    integrator: str = typer.Option("rk4", help="rk4 or euler (Fossen's exact step)."),
    decimate: int = typer.Option(1, help="Keep every k-th sample in the written log."),
    fmt: str = typer.Option("csv", "--format", help="Log format: csv or parquet."),
    seed: int = typer.Option(0, help="Seed of the excitation and noise."),
    out: Path = typer.Option(Path("runs/simulate"), help="Output directory."),
    force: bool = typer.Option(False, help="Overwrite a non-empty output directory."),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON summary on stdout."),
    list_signals: bool = typer.Option(False, help="List the excitation designs and exit."),
) -> None:
    """Simulate the REMUS 100 under an excitation design; write the log and a figure."""
    from auvsid import signals

    if list_signals:
        for name, (desc, _) in signals.SIGNALS.items():
            typer.echo(f"{name:14s} {desc}")
        return
    if fmt not in ("csv", "parquet"):
        raise InputError(f"--format must be csv or parquet, got {fmt!r}")
    if decimate < 1:
        raise InputError(f"--decimate must be >= 1, got {decimate}")
    from auvsid.sim import Simulator, load_vehicle

    veh = load_vehicle(vehicle)
    sim = Simulator(veh, dt=dt, current=parse_current(current), seed=seed, integrator=integrator)
    cmd = signals.design_commands(signal, duration, dt, seed=seed, vehicle=veh)
    log = sim.run(cmd, noise=parse_noise(noise))
    log.meta["signal"] = signal
    out = prepare_out_dir(out, force)
    written = log.decimate(decimate) if decimate > 1 else log
    log_path = out / f"log.{fmt}"
    if fmt == "csv":
        written.to_csv(log_path)
    else:
        written.to_parquet(log_path)
    from auvsid.report.figures import plot_log

    fig = plot_log(log, title=f"{veh.name}: {signal}, {duration:g} s, noise {noise}")
    fig_path = out / "simulation.png"
    fig.savefig(fig_path, dpi=110)
    summary = {
        "vehicle": veh.name,
        "signal": signal,
        "samples": len(written),
        "dt": dt * decimate,
        "log": str(log_path),
        "figure": str(fig_path),
        "final_speed_m_s": float(log.nu[-1, 0]),
    }
    if json_out:
        emit_json(summary)
    else:
        typer.echo(f"wrote {log_path} ({len(written)} rows) and {fig_path}")


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
