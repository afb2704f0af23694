"""auvsid.io format readers: tiny files built at test time in each format are read back
exactly, and every bad input of issue 7 is a one-line error naming the file."""

from __future__ import annotations

import json

import numpy as np
import pytest

import auvsid.io as aio
from auvsid._validation import InputError

N = 60
T = np.arange(N) * 0.1
RNG = np.random.default_rng(7)
U = RNG.normal(size=(N, 2)) * [50.0, 0.2] + [1200.0, 0.0]  # rpm and rad, as a REMUS logs
Y = RNG.normal(size=(N, 3))


def one_line(exc, path):
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


def check(d, u, y, t=T):
    np.testing.assert_array_equal(d.t, t)
    np.testing.assert_array_equal(d.u, u)
    np.testing.assert_array_equal(d.y, y)


# ---------------------------------------------------------------- CSV
def test_auvsid_log_csv_with_header_lines(tmp_path):
    from auvsid.sim.log import Log

    eta = RNG.normal(size=(N, 6))
    log = Log.from_arrays(T, np.column_stack([U, U[:, 0]]), np.column_stack([U, U[:, 1]]),
                          np.column_stack([Y, Y]), eta)
    path = log.to_csv(tmp_path / "sim.csv")
    d = aio.read_log(path, ["cmd_n", "cmd_delta_r"], ["u", "q", "psi"])
    check(d, U, np.column_stack([Y[:, 0], Y[:, 1], eta[:, 5]]))
    assert d.units == {"cmd_n": "rpm", "cmd_delta_r": "rad", "u": "m/s", "q": "rad/s",
                       "psi": "rad"}
    assert d.meta["unit_source"]["u"] == "file"
    info = aio.inspect_log(path)
    assert info["channels"]["q"]["n"] == N and info["channels"]["q"]["unit"] == "rad/s"
    assert info["channels"]["q"]["rate_hz"] == pytest.approx(10.0)
    with pytest.raises(InputError, match="unit mismatch for 'cmd_delta_r'"):
        aio.read_log(path, ["cmd_delta_r"], ["u"], units={"cmd_delta_r": "deg"})


def test_plain_csv_semicolon_and_time_column(tmp_path):
    path = tmp_path / "plain.csv"
    rows = [f"{float(t)!r};{float(a)!r};{float(b)!r}"
            for t, a, b in zip(T, U[:, 0], Y[:, 0], strict=True)]
    path.write_text("clock;a;b\n" + "\n".join(rows) + "\n")
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["a"], ["b"])
    assert "no time column" in one_line(e, path) and "clock" in str(e.value)
    d = aio.read_log(path, ["a"], ["b"], time="clock")
    check(d, U[:, :1], Y[:, :1])


def test_csv_truncated_and_corrupted(tmp_path):
    good = "t,a,b\n" + "\n".join(f"{t},{t},{t}" for t in T)
    p = tmp_path / "trunc.csv"
    p.write_text(good + "\n6.0,6")
    with pytest.raises(InputError) as e:
        aio.read_log(p, ["a"], ["b"])
    assert f"line {N + 2} has 2 fields, the header 3 (truncated" in one_line(e, p)
    p = tmp_path / "bad.csv"
    p.write_text(good.replace("\n1.0,1.0,1.0", "\n1.0,x?1,1.0"))
    with pytest.raises(InputError) as e:
        aio.read_log(p, ["a"], ["b"])
    assert "column 'a': 'x?1' is not a number" in one_line(e, p)
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError) as e:
        aio.read_log(p, ["a"], ["b"])
    assert "not a text CSV" in one_line(e, p)


# ---------------------------------------------------------------- Parquet
def test_parquet_round_trip_units_and_errors(tmp_path):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    fields = [pa.field("t", pa.float64()), pa.field("n", pa.float64()),
              pa.field("rud", pa.float64(), metadata={"unit": "deg"}),
              pa.field("u", pa.float64(), metadata={"unit": "m/s"})]
    table = pa.table({"t": T, "n": U[:, 0], "rud": 10 * U[:, 1], "u": Y[:, 0]},
                     schema=pa.schema(fields))
    path = tmp_path / "log.parquet"
    pq.write_table(table, path)
    d = aio.read_log(path, ["n", "rud"], ["u"])
    check(d, np.column_stack([U[:, 0], np.deg2rad(10 * U[:, 1])]), Y[:, :1])
    assert d.meta["unit_conversions"]["rud"]["from"] == "deg" and d.units["rud"] == "rad"
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["zz"], ["u"])
    assert "no column 'zz' (available: t, n, rud, u)" in one_line(e, path)
    bad = tmp_path / "trunc.parquet"
    bad.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(InputError) as e:
        aio.read_log(bad, ["n"], ["u"])
    assert "corrupted or unreadable parquet file" in one_line(e, bad)
    assert set(aio.inspect_log(path)["channels"]) == {"n", "rud", "u"}


# ---------------------------------------------------------------- NPZ
def test_npz_columns_of_2d_keys(tmp_path):
    path = tmp_path / "log.npz"
    np.savez(path, t=T, u=U, y=Y, units=json.dumps({"u[1]": "deg"}))
    d = aio.read_log(path, ["u[0]", "u[1]"], ["y[:,2]", "y[0]"])
    check(d, np.column_stack([U[:, 0], np.deg2rad(U[:, 1])]), Y[:, [2, 0]])
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["u"], ["y[0]"])
    assert "has shape (60, 2); select one column, e.g. 'u[:,0]'" in one_line(e, path)
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["u[5]"], ["y[0]"])
    assert "index 5 out of range" in one_line(e, path)
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["v[0]"], ["y[0]"])
    assert "no array 'v' (available: t, u, y, units)" in one_line(e, path)
    bad = tmp_path / "trunc.npz"
    bad.write_bytes(path.read_bytes()[:300])
    with pytest.raises(InputError) as e:
        aio.read_log(bad, ["u[0]"], ["y[0]"])
    assert "corrupted" in one_line(e, bad)
    assert "y[2]" in aio.inspect_log(path)["channels"]


# ---------------------------------------------------------------- NetCDF3
def write_nc3(path, with_time_units="s"):
    from scipy.io import netcdf_file

    with netcdf_file(path, "w") as f:
        f.createDimension("time", N)
        f.createDimension("k", 3)
        tv = f.createVariable("time", "d", ("time",))
        tv[:] = T * (1000.0 if with_time_units.startswith("milli") else 1.0)
        tv.units = with_time_units
        nv = f.createVariable("rpm", "d", ("time",))
        nv[:] = U[:, 0]
        nv.units = "rpm"
        dv = f.createVariable("rud", "d", ("time",))
        dv[:] = np.rad2deg(U[:, 1])
        dv.units = "degrees"
        yv = f.createVariable("nu", "d", ("time", "k"))
        yv[:] = Y
        yv.units = "m/s"
    return path


def test_netcdf3_round_trip(tmp_path):
    path = write_nc3(tmp_path / "log.nc")
    d = aio.read_log(path, ["rpm", "rud"], ["nu[:,0]", "nu[2]"])
    np.testing.assert_array_equal(d.t, T)
    np.testing.assert_array_equal(d.u[:, 0], U[:, 0])
    np.testing.assert_allclose(d.u[:, 1], U[:, 1], rtol=1e-14)  # degrees back to rad
    np.testing.assert_array_equal(d.y, Y[:, [0, 2]])
    assert d.meta["format"] == "netcdf" and d.meta["unit_source"]["rud"] == "file"
    ms = write_nc3(tmp_path / "ms.nc", "milliseconds since 2020-01-01")
    np.testing.assert_allclose(aio.read_log(ms, ["rpm"], ["nu[0]"]).t, T, rtol=1e-15)
    info = aio.inspect_log(path)
    assert set(info["channels"]) == {"rpm", "rud", "nu[:,0]", "nu[:,1]", "nu[:,2]"}
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["rpm"], ["eta[0]"])
    assert "no variable 'eta' (available: nu, rpm, rud, time)" in one_line(e, path)
    bad = tmp_path / "trunc.nc"
    bad.write_bytes(path.read_bytes()[:200])
    with pytest.raises(InputError) as e:
        aio.read_log(bad, ["rpm"], ["nu[0]"])
    assert "corrupted or truncated NetCDF" in one_line(e, bad)


# ---------------------------------------------------------------- HDF5 / NetCDF4
def test_hdf5_groups_dimension_scales_and_errors(tmp_path):
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "log.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("nav")
        g["t"] = T + 100.0
        nu = g.create_dataset("nu", data=Y)
        nu.attrs["units"] = "m/s"
        c = f.create_group("cmd")
        clock = c.create_dataset("clock", data=T + 100.0)
        clock.make_scale("clock")
        ds = c.create_dataset("rudder", data=U[:, 1])
        ds.dims[0].attach_scale(clock)
        ds.attrs["units"] = "rad"
    d = aio.read_log(path, ["cmd/rudder"], ["nav/nu[1]", "/nav/nu[:,2]"])
    check(d, U[:, 1:], Y[:, 1:], t=T + 100.0)
    assert d.units == {"cmd/rudder": "rad", "nav/nu[1]": "m/s", "/nav/nu[:,2]": "m/s"}
    info = aio.inspect_log(path)
    assert {"cmd/rudder", "nav/nu[:,0]"} <= set(info["channels"])
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["cmd/rud"], ["nav/nu[1]"])
    assert "no dataset 'cmd/rud' (available: cmd/clock, cmd/rudder, nav/nu, nav/t)" \
        in one_line(e, path)
    bad = tmp_path / "trunc.h5"
    bad.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(InputError) as e:
        aio.read_log(bad, ["cmd/rudder"], ["nav/nu[1]"])
    assert "corrupted or truncated HDF5" in one_line(e, bad)
    # a NetCDF4 file is HDF5: the .nc reader hands it to h5py
    nc4 = tmp_path / "log4.nc"
    nc4.write_bytes(path.read_bytes())
    check(aio.read_log(nc4, ["cmd/rudder"], ["nav/nu[1]"]), U[:, 1:], Y[:, 1:1 + 1],
          t=T + 100.0)


# ---------------------------------------------------------------- MOOS alog
ALOG = """%% LOGFILE: /home/auv/MOOSLog_14_12_2026/x.alog
%% FILE OPENED ON  Mon Dec 14 01:00:00 2026
%% LOGSTART           1765674000.25
%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%
"""


def alog_text():
    lines = []
    for k in range(N):
        t = 0.1 * k
        lines.append(f"{t:.3f}   DESIRED_RUDDER   pHelmIvP   {float(U[k, 1])!r}")
        lines.append(f"{t + 0.05:.3f}   NAV_SPEED   uSimMarine   {float(Y[k, 0])!r}")
        lines.append(f"{t + 0.05:.3f}   NODE_REPORT_LOCAL   pNodeReporter   "
                     f"NAME=remus,X={float(Y[k, 1])!r},SPD={float(Y[k, 0])!r},"
                     f"MODE=MODE@ACTIVE:SURVEY")
        lines.append(f"{t:.3f}   IVPHELM_SUMMARY   pHelmIvP   iter=3,utc_time=1.0 msg text")
    return ALOG + "\n".join(lines) + "\n"


def test_alog_numeric_and_kv_fields(tmp_path):
    path = tmp_path / "mission.alog"
    path.write_text(alog_text())
    d = aio.read_log(path, ["DESIRED_RUDDER"], ["NAV_SPEED", "NODE_REPORT_LOCAL:X"], dt=0.1)
    # the outputs are posted 0.05 s after the commands: the grid starts at the later first
    # sample (0.05 s) and ends at the earlier last one (5.9 s): N - 1 points; ZOH holds the
    # rudder posted 0.05 s before, interpolation is exact at the posts
    np.testing.assert_allclose(d.t, 0.05 + 0.1 * np.arange(N - 1), atol=1e-12)
    np.testing.assert_array_equal(d.u[:, 0], U[:-1, 1])
    np.testing.assert_allclose(d.y, Y[:-1, :2], rtol=0, atol=1e-12)
    assert d.meta["resampling"]["NAV_SPEED"] == "linear interpolation"
    assert d.meta["time_offset"] == 1765674000.25 and d.meta["format"] == "alog"
    info = aio.inspect_log(path)
    assert info["logstart"] == 1765674000.25
    assert info["channels"]["NAV_SPEED"]["n"] == N and info["channels"]["NAV_SPEED"]["numeric"]
    assert not info["channels"]["NODE_REPORT_LOCAL"]["numeric"]


def test_alog_errors(tmp_path):
    path = tmp_path / "m.alog"
    path.write_text(alog_text())
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["DESIRED_THRUST"], ["NAV_SPEED"])
    assert "no variable 'DESIRED_THRUST' (available: DESIRED_RUDDER, IVPHELM_SUMMARY, " \
        "NAV_SPEED, NODE_REPORT_LOCAL)" in one_line(e, path)
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["DESIRED_RUDDER"], ["NODE_REPORT_LOCAL"])
    assert "is not numeric; select a field, e.g. 'NODE_REPORT_LOCAL:NAME'" in one_line(e, path)
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["DESIRED_RUDDER"], ["NODE_REPORT_LOCAL:HDG"])
    assert "has no field 'HDG'" in one_line(e, path)
    bad = tmp_path / "trunc.alog"
    bad.write_text(alog_text() + "6.100   NAV_SP")
    with pytest.raises(InputError) as e:
        aio.read_log(bad, ["DESIRED_RUDDER"], ["NAV_SPEED"])
    assert f"line {4 + 4 * N + 1}" in one_line(e, bad) and "truncated or corrupted" in str(
        e.value)
    back = tmp_path / "back.alog"
    back.write_text(alog_text() + "1.000   NAV_SPEED   uSimMarine   1.0\n")
    with pytest.raises(InputError) as e:
        aio.read_log(back, ["DESIRED_RUDDER"], ["NAV_SPEED"])
    assert "non-monotonic time in channel 'NAV_SPEED'" in one_line(e, back)


# ---------------------------------------------------------------- format selection
def test_format_override_and_unknown_suffix(tmp_path):
    p = tmp_path / "data.log"
    p.write_text("t,a,b\n" + "\n".join(f"{float(t)!r},{float(t)!r},{float(t)!r}" for t in T)
                 + "\n")
    with pytest.raises(InputError) as e:
        aio.read_log(p, ["a"], ["b"])
    assert "no reader for this file (suffix '.log')" in one_line(e, p)
    np.testing.assert_array_equal(aio.read_log(p, ["a"], ["b"], format="csv").u[:, 0], T)
    with pytest.raises(InputError, match="unknown format 'xls'"):
        aio.read_log(p, ["a"], ["b"], format="xls")


def test_example_log_shipped_with_the_package():
    path = aio.example_log_path()
    assert path.is_file() and path.stat().st_size < 1_000_000
    cols = ["n_cmd", "delta_r_cmd", "delta_s_cmd"], ["u", "v", "w", "p", "q", "r"]
    d = aio.read_log(path, *cols)
    assert d.y.shape == (6000, 6) and d.dt == pytest.approx(0.1, abs=1e-12)
    assert d.t[-1] == pytest.approx(599.9)
    assert d.units["n_cmd"] == "rpm" and d.units["q"] == "rad/s"
    assert all(s == "file" for s in d.meta["unit_source"].values())
    assert d.meta["resampling"]["u"].startswith("none")  # already on the 10 Hz grid
    assert not d.meta["unit_warnings"]
    # a moving vehicle: surge around 1.5 m/s, commands in rpm
    assert 1.0 < np.median(d.y[:, 0]) < 2.5 and 500 < np.median(d.u[:, 0]) < 2000


def test_example_log_end_to_end_identification():
    # issue 7 "Done means": identified with the library's defaults on the first 60 %, simulated
    # free-run from rest over the whole record, >= 80 % fit on u, q and r over the last 40 %
    # (measured 92.9 / 93.2 / 91.8 % on the shipped log, seed 7)
    import auvsid
    from auvsid.metrics import fit_percent

    d = aio.read_log(aio.example_log_path(), ["n_cmd", "delta_r_cmd", "delta_s_cmd"],
                     ["u", "v", "w", "p", "q", "r"])
    head, _tail = d.split(0.6)
    n = len(head)
    model = auvsid.identify(head.u, head.y, dt=d.dt)
    fit = fit_percent(d.y[n:], model.simulate(d.u)[n:])
    assert fit[0] >= 80.0 and fit[4] >= 80.0 and fit[5] >= 80.0, fit


def test_other_simulator_style_log_degrees_jitter_parquet_end_to_end(tmp_path):
    # the same record as another simulator might write it: Parquet, its own column names, fins
    # in degrees and rates in deg/s, timestamps jittered by +-10 ms (so the core resamples:
    # ZOH for the commands, interpolation for the velocities); the fit bound of issue 7 holds
    # (measured 94.0 / 92.9 / 92.4 % on u, q, r)
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    import auvsid
    from auvsid.metrics import fit_percent

    d = aio.read_log(aio.example_log_path(), ["n_cmd", "delta_r_cmd", "delta_s_cmd"],
                     ["u", "v", "w", "p", "q", "r"])
    rng = np.random.default_rng(3)
    cols = {"time_s": d.t + rng.uniform(-0.01, 0.01, d.t.size), "rpm": d.u[:, 0],
            "rudder_deg": np.rad2deg(d.u[:, 1]), "stern_deg": np.rad2deg(d.u[:, 2])}
    cols.update({f"vel_{c}": d.y[:, j] for j, c in enumerate("uvw")})
    cols.update({f"rate_{c}_dps": np.rad2deg(d.y[:, 3 + j]) for j, c in enumerate("pqr")})
    path = tmp_path / "other.parquet"
    pq.write_table(pa.table(cols), path)
    units = {"rudder_deg": "deg", "stern_deg": "deg",
             **{f"rate_{c}_dps": "deg/s" for c in "pqr"}}
    outputs = [f"vel_{c}" for c in "uvw"] + [f"rate_{c}_dps" for c in "pqr"]
    with pytest.warns(UserWarning, match="looks like deg/s"):  # the heuristic, without units=
        aio.read_log(path, ["rpm"], ["rate_q_dps"], time="time_s",
                     units={"rate_q_dps": "rad/s"})
    e = aio.read_log(path, ["rpm", "rudder_deg", "stern_deg"], outputs, time="time_s",
                     units=units)
    assert e.meta["resampling"]["rpm"] == "zero-order hold"
    assert e.meta["resampling"]["rate_q_dps"] == "linear interpolation"
    assert e.dt == pytest.approx(0.1, abs=1e-4) and e.units["rate_q_dps"] == "rad/s"
    head, _ = e.split(0.6)
    n = len(head)
    model = auvsid.identify(head.u, head.y, dt=e.dt)
    fit = fit_percent(e.y[n:], model.simulate(e.u)[n:])
    assert fit[0] >= 80.0 and fit[4] >= 80.0 and fit[5] >= 80.0, fit


def test_parquet_timestamp_time_column(tmp_path):
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    ns = (1_765_674_000_000_000_000 + np.arange(N) * 100_000_000).astype("int64")
    table = pa.table({"time": pa.array(ns, type=pa.timestamp("ns")), "a": U[:, 0],
                      "b": Y[:, 0]})
    path = tmp_path / "ts.parquet"
    pq.write_table(table, path)
    d = aio.read_log(path, ["a"], ["b"])
    np.testing.assert_allclose(d.t - d.t[0], T, atol=1e-6)  # float64 epoch seconds
    assert d.meta["resampling"]["a"].startswith("none")  # on the grid despite the rounding
    np.testing.assert_array_equal(d.u[:, 0], U[:, 0])
    assert d.t[0] == 1_765_674_000.0 and d.dt == pytest.approx(0.1, abs=1e-6)


def test_example_log_is_what_the_script_makes(tmp_path):
    # provenance of the shipped file: scripts/make_example_log.py regenerates it (9 digits)
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parent.parent / "scripts" / "make_example_log.py"
    spec = importlib.util.spec_from_file_location("make_example_log", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    made = mod.make(tmp_path / "ex.csv")
    a = np.loadtxt(made, delimiter=",", comments="#", skiprows=4)
    b = np.loadtxt(aio.example_log_path(), delimiter=",", comments="#", skiprows=4)
    assert a.shape == b.shape == (6000, 10)
    np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-10)
    assert made.read_text().splitlines()[:4] == \
        aio.example_log_path().read_text().splitlines()[:4]
