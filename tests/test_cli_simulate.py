"""``auvsid simulate`` end to end, and its one-line failures."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from auvsid.cli import main
from auvsid.cli.simulate import parse_current, parse_noise


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", "import sys; from auvsid.cli import main; sys.exit(main())", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_simulate_writes_log_and_figure(tmp_path, capsys):
    from auvsid.sim import Log

    out = tmp_path / "run"
    code = main(["simulate", "--signal", "sines", "--duration", "60", "--dt", "0.05",
                 "--noise", "30dB", "--decimate", "2", "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["samples"] == 600
    assert (out / "simulation.png").stat().st_size > 10_000
    log = Log.read(out / "log.csv")
    assert len(log) == 600
    assert log.t[1] - log.t[0] == pytest.approx(0.1)
    # noisy run: measured and clean velocities differ, and the clean ones are kept
    assert not np.allclose(log.nu_meas, log.nu)
    assert log.nu[-1, 0] > 0.5  # the vehicle is under way


def test_simulate_refuses_to_overwrite(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("user data")
    res = run_cli("simulate", "--duration", "5", "--out", str(out))
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0
    assert "--force" in res.stderr
    assert (out / "keep.txt").read_text() == "user data"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--vehicle", "remus200"], "remus200"),
        (["--dt", "0"], "dt"),
        (["--signal", "square"], "unknown signal 'square'"),
        (["--noise", "loud"], "--noise"),
        (["--current", "-1"], "--current"),
    ],
)
def test_simulate_bad_input_is_one_line(tmp_path, args, needle):
    res = run_cli("simulate", "--duration", "5", "--out", str(tmp_path / "x"), *args)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    err = res.stderr.strip()
    assert needle in err
    assert err.startswith("auvsid: error:") and "\n" not in err


def test_help_on_every_command():
    res = run_cli("--help")
    assert res.returncode == 0 and "simulate" in res.stdout
    res = run_cli("simulate", "--help")
    assert res.returncode == 0 and "--noise" in res.stdout


def test_parse_noise_and_current():
    assert parse_noise("none") is None
    spec = parse_noise("process=0.5,input=30dB,output=0.01")
    assert spec is not None
    assert parse_current("0.3,90") == pytest.approx((0.3, np.pi / 2))
    assert parse_current("none") is None


def test_simulate_circle_mission(tmp_path, capsys):
    out = tmp_path / "circle"
    code = main(["simulate", "--mission", "circle", "--param", "center=500,500",
                 "--param", "radius=300", "--param", "depth=10", "--param", "rpm=1525",
                 "--duration", "700", "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    # issue 3 acceptance on the CLI path: after t = 500 s
    assert summary["tracking_after_s"] == 500.0
    assert summary["tracking"]["cross_track_rms"] <= 2.0
    assert summary["tracking"]["cross_track_max"] <= 5.0
    assert summary["tracking"]["depth_rms"] <= 0.3
    for name in ("simulation.png", "trajectory.png", "errors.png"):
        assert (out / name).stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--mission", "circle", "--param", "radius=-5"], "radius"),
        (["--mission", "spiral"], "unknown mission 'spiral'"),
        (["--mission", "circle", "--param", "radius"], "KEY=VALUE"),
        (["--param", "radius=300"], "--param applies to --mission only"),
    ],
)
def test_bad_mission_is_refused_in_one_line(tmp_path, args, needle):
    res = run_cli("simulate", "--duration", "50", "--out", str(tmp_path / "m"), *args)
    assert res.returncode == 2
    err = res.stderr.strip()
    assert needle in err and err.startswith("auvsid: error:") and "\n" not in err
