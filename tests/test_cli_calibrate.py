"""``auvsid calibrate LOG... --vehicle PRIOR --out DIR`` end to end on small logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvsid.cli import main
from auvsid.sim import Simulator, load_vehicle
from auvsid.sim.coefficients import coefficient_values, with_coefficients

PRIOR = load_vehicle("remus100-fossen")
FREE = ["damping.linear[5]", "actuators.delta_r.C_L_delta"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Two 15 s simulator logs of REMUS 100 with yaw damping x1.3 and rudder lift x0.8, one as
    the simulator's CSV, one as a plain CSV of commands and velocities."""
    root = tmp_path_factory.mktemp("cal")
    truth = dict(zip(FREE, coefficient_values(PRIOR, FREE) * [1.3, 0.8], strict=True))
    veh = with_coefficients(PRIOR, truth)
    dt, n = 0.05, 300
    t = np.arange(n) * dt
    out = []
    for k, period in enumerate((8.0, 11.0)):
        cmd = np.c_[np.full(n, 1100.0 + 200 * k), 0.15 * np.sign(np.sin(2 * np.pi * t / period)),
                    np.zeros(n)]
        log = Simulator(veh, dt=dt).run(cmd, nu0=[1.5, 0, 0, 0, 0, 0], eta0=[0, 0, 20, 0, 0, 0])
        out.append(log)
    sim_csv = out[0].to_csv(root / "run0.csv")
    plain = root / "run1.csv"
    l1 = out[1]
    cols = np.c_[l1.t, l1.commands, l1.nu]
    header = "t,n_cmd,delta_r_cmd,delta_s_cmd,u,v,w,p,q,r"
    np.savetxt(plain, cols, delimiter=",", header=header, comments="", fmt="%.17g")
    return root, sim_csv, plain, truth


def test_calibrate_cli_writes_json_and_vehicle_file(logs, capsys):
    root, sim_csv, plain, truth = logs
    out = root / "out"
    code = main(["calibrate", str(sim_csv), str(plain), "--vehicle", "remus100-fossen",
                 "--out", str(out), "--free", ",".join(FREE), "--jacobian", "fd",
                 "--substeps", "1"])
    # (--substeps 1: the plain CSV was simulated at its own sample step)
    res = capsys.readouterr()
    assert code == 0, res.err
    d = json.loads((out / "calibration.json").read_text())
    for n in FREE:
        assert d["estimates"][n] == pytest.approx(truth[n], rel=1e-3)
        assert d["identifiable"][n] is True
    assert [lg["name"] for lg in d["provenance"]["logs"]] == ["run0.csv", "run1.csv"]
    veh = load_vehicle(out / d["vehicle_file"])
    assert veh.name == "remus100-fossen-calibrated"
    assert coefficient_values(veh, FREE) == pytest.approx([truth[n] for n in FREE], rel=1e-3)
    assert set(veh.source_dict["calibration"]["sigma"]) == set(FREE)
    assert "identifiable" in res.out and "wrote" in res.out
    # the covariance's window and fixed-b factor, as calibration.json records them
    win = d["provenance"]["covariance"]["window"]
    assert win["lags"] >= win["data_lags"] and win["critical_value"] > 1.96
    assert f"Bartlett window of {win['lags']} samples" in res.out
    assert f"Bartlett window of {win['lags']} samples" in (out / "report.html").read_text()
    # the report: every section, the numbers of calibration.json
    html = (out / "report.html").read_text()
    for anchor in ("coefficients", "identifiability", "fits", "residual-tests", "provenance"):
        assert f'id="{anchor}"' in html, anchor
    for n in FREE:
        assert f"{d['estimates'][n]:.6g}" in html
    assert html.count("<svg") >= 4  # singular values, correlation, 2 logs' free runs, ACF
    # a second run into the same directory needs --force; the files are kept
    before = (out / "calibration.json").read_text()
    code = main(["calibrate", str(sim_csv), "--vehicle", "remus100-fossen", "--out", str(out),
                 "--free", FREE[0], "--jacobian", "fd"])
    assert code == 2 and "--force" in capsys.readouterr().err
    assert (out / "calibration.json").read_text() == before


@pytest.mark.parametrize("args, words", [
    (["--free", "damping.lineer[5]"], ["damping.lineer[5]", "damping.linear[5]"]),
    (["--free", "actuators.delta_s.C_L_delta"], ["cannot determine"]),
    (["--start", "subspace"], ["start must be 'prior', 'shooting'"]),
    (["--start", "shooting", "--start-window", "-1"], ["start_window must be a positive"]),
])
def test_calibrate_cli_bad_input_is_one_line_and_writes_nothing(logs, args, words, capsys):
    root, sim_csv, _plain, _truth = logs
    out = root / f"bad_{args[1].replace('[', '_').replace(']', '_')}"
    code = main(["calibrate", str(sim_csv), "--vehicle", "remus100-fossen", "--out", str(out),
                 "--jacobian", "fd", *args])
    err = capsys.readouterr().err
    assert code == 2
    line = [ln for ln in err.splitlines() if ln.startswith("auvsid: error:")]
    assert len(line) == 1 and all(w in line[0] for w in words), err
    assert not out.exists()


def test_calibrate_cli_log_without_the_actuators(logs, capsys):
    root, _sim, plain, _truth = logs
    bad = root / "no_stern.csv"
    rows = np.loadtxt(plain, delimiter=",", skiprows=1)
    np.savetxt(bad, np.delete(rows, 3, axis=1), delimiter=",", comments="", fmt="%.17g",
               header="t,n_cmd,delta_r_cmd,u,v,w,p,q,r")
    out = root / "out_bad"
    code = main(["calibrate", str(bad), "--vehicle", "remus100-fossen", "--out", str(out),
                 "--free", FREE[0]])
    err = capsys.readouterr().err
    assert code == 2 and "delta_s" in err and "command channel" in err
    assert not out.exists()
