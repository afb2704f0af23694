"""Log: exact CSV/Parquet round trips with units and metadata, decimate, slice, validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.sim import Log, NoiseSpec, Simulator

DT = 0.02


@pytest.fixture(scope="module")
def logs():
    sim = Simulator("remus100-prestero", dt=DT, seed=4, current=(0.2, 0.5))
    n = 500
    t = np.arange(n) * DT
    cmd = np.column_stack([np.full(n, 1500.0), 0.1 * np.sin(t), 0.05 * np.cos(t)])
    clean = sim.run(cmd, nu0=[1.5, 0, 0, 0, 0, 0])
    noisy = sim.run(cmd, nu0=[1.5, 0, 0, 0, 0, 0],
                    noise=NoiseSpec(output_std=0.01, input_snr_db=30, process_std=0.5))
    noisy.extra["psi_ref"] = np.linspace(0, 1, n)
    noisy.meta["extra_units"]["psi_ref"] = "rad"
    return clean, noisy


def _same(a: Log, b: Log):
    for f in ("t", "commands", "u_applied", "nu", "eta", "u_meas", "nu_meas"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.extra.keys() == b.extra.keys()
    for k in a.extra:
        np.testing.assert_array_equal(a.extra[k], b.extra[k], err_msg=k)
    assert json.loads(json.dumps(a.meta, default=str)) == b.meta
    assert a.noisy == b.noisy


@pytest.mark.parametrize("ext", ["csv", "parquet"])
def test_round_trip_is_exact(tmp_path, logs, ext):
    pytest.importorskip("pyarrow") if ext == "parquet" else None
    for log in logs:
        path = tmp_path / f"log.{ext}"
        getattr(log, f"to_{ext}")(path)
        back = Log.read(path)
        _same(log, back)
    clean_back = Log.read(path.with_name(f"log.{ext}"))
    assert clean_back.noisy  # the last one written was the noisy log


def test_csv_header_has_units_and_metadata(tmp_path, logs):
    path = logs[1].to_csv(tmp_path / "n.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "# auvsid log 1"
    meta = json.loads(lines[1][len("# meta: "):])
    assert meta["vehicle"] == "remus100-prestero" and meta["dt"] == DT
    units = lines[2][len("# units: "):].split(",")
    names = lines[3].split(",")
    assert len(units) == len(names)
    u = dict(zip(names, units, strict=True))
    assert u["t"] == "s" and u["cmd_n"] == "rpm" and u["delta_r"] == "rad"
    assert u["u"] == "m/s" and u["r_meas"] == "rad/s" and u["z"] == "m"
    assert u["extra.psi_ref"] == "rad" and "extra.current.1" in u
    # clean logs carry no measured columns
    clean_names = logs[0].to_csv(tmp_path / "c.csv").read_text().splitlines()[3].split(",")
    assert "u_meas" not in clean_names and len(clean_names) == 19 + 2  # + current (2)


def test_parquet_units_in_schema(tmp_path, logs):
    pq = pytest.importorskip("pyarrow.parquet")
    path = logs[1].to_parquet(tmp_path / "n.parquet")
    schema = pq.read_schema(path)
    assert schema.field("q").metadata[b"unit"] == b"rad/s"
    assert json.loads(schema.metadata[b"auvsid_meta"])["seed"] == 4


def test_decimate_and_slice(logs):
    log = logs[1]
    d = log.decimate(5)
    assert len(d) == 100 and d.meta["dt"] == pytest.approx(5 * DT)
    assert d.meta["decimation"] == 5
    np.testing.assert_array_equal(d.nu, log.nu[::5])
    np.testing.assert_array_equal(d.nu_meas, log.nu_meas[::5])
    np.testing.assert_array_equal(d.extra["current"], log.extra["current"][::5])
    assert log.meta["dt"] == DT  # the original is untouched
    s = log.slice(2.0, 4.0)
    assert s.t[0] == pytest.approx(2.0) and s.t[-1] == pytest.approx(4.0 - DT)
    assert len(s) == 100
    np.testing.assert_array_equal(s.eta, log.eta[100:200])
    assert len(log.between(9.0)) == 50
    c = logs[0].decimate(2)
    assert c.u_meas is c.u_applied  # a clean log stays clean


def test_from_arrays_validates():
    n = 4
    z3, z6 = np.zeros((n, 3)), np.zeros((n, 6))
    log = Log.from_arrays(np.arange(n) * 0.1, z3, z3, z6, z6, extra={"ref": np.ones(n)})
    assert len(log) == n and log.dt == pytest.approx(0.1) and not log.noisy
    with pytest.raises(InputError, match="nu must have 6 columns"):
        Log.from_arrays(np.arange(n), z3, z3, z3, z6)
    with pytest.raises(InputError, match="eta has 3 rows but t has 4"):
        Log.from_arrays(np.arange(n), z3, z3, z6, np.zeros((3, 6)))
    with pytest.raises(InputError, match="strictly increasing"):
        Log.from_arrays(np.zeros(n), z3, z3, z6, z6)
    with pytest.raises(InputError, match="commands contains NaN"):
        Log.from_arrays(np.arange(n), z3 * np.nan, z3, z6, z6)
    with pytest.raises(InputError, match=r"extra\['ref'\] must have shape"):
        Log.from_arrays(np.arange(n), z3, z3, z6, z6, extra={"ref": np.ones(3)})
    with pytest.raises(InputError, match="decimate factor"):
        log.decimate(0)


def test_read_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        Log.read(tmp_path / "nope.csv")
    p = tmp_path / "x.txt"
    p.write_text("1,2\n")
    with pytest.raises(InputError, match="unknown extension"):
        Log.read(p)
    q = tmp_path / "x.csv"
    q.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="not an auvsid log"):
        Log.read(q)
