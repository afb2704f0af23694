"""ArduSub/BlueROV2 logs: tiny DataFlash ``.bin`` and MAVLink ``.tlog`` files written here with
pymavlink's encoder and format classes, read back through ``auvsid.io.read_log``."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

pytest.importorskip("pymavlink")

from pymavlink.DFReader import DFFormat  # noqa: E402
from pymavlink.dialects.v10 import ardupilotmega as v10  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as v20  # noqa: E402

from auvsid._validation import InputError  # noqa: E402
from auvsid.io import inspect_log, read_log, read_segments  # noqa: E402
from auvsid.io import mavlink as mav_io  # noqa: E402

N = 40
T0_US = 1_700_000_000_000_000  # epoch µs of the first packet
STEP_US = 100_000  # 10 Hz


# ---------------------------------------------------------------------------- tlog writer
def _signals():
    k = np.arange(N)
    pwm = (1500 + 40 * np.sin(0.3 * k)).round().astype(int)
    roll = 0.1 * np.sin(0.2 * k)
    yawspeed = 0.05 * np.cos(0.25 * k)
    gyro = (30 * np.sin(0.4 * k)).round().astype(int)  # mrad/s, int16
    vx = 0.5 + 0.02 * k
    return pwm, roll, yawspeed, gyro, vx


def write_tlog(path, *, v1_attitude=False, second_source=False, companion=False, skip=()):
    """A tlog: each packet preceded by its reception time, big-endian uint64 µs."""
    enc = v20.MAVLink(None, srcSystem=1, srcComponent=1)
    enc1 = v10.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = v20.MAVLink(None, srcSystem=255, srcComponent=190)
    cc = v20.MAVLink(None, srcSystem=1, srcComponent=197)  # a companion computer
    pwm, roll, yawspeed, gyro, vx = _signals()
    with open(path, "wb") as fh:
        def put(stamp, msg, m=enc):
            fh.write(struct.pack(">Q", stamp) + msg.pack(m))

        put(T0_US, gcs.heartbeat_encode(6, 8, 0, 0, 0), gcs)
        for k in range(N):
            st = T0_US + k * STEP_US
            boot_ms = 5000 + 100 * k
            if "SERVO_OUTPUT_RAW" not in skip:
                put(st + 10, enc.servo_output_raw_encode(
                    boot_ms * 1000, 0, int(pwm[k]), 1500, 1500, 1500, 1500, 1500, 1500, 1500))
            a = (enc1 if v1_attitude else enc).attitude_encode(
                boot_ms, float(roll[k]), 0.0, 1.0, 0.0, 0.0, float(yawspeed[k]))
            put(st + 20, a, enc1 if v1_attitude else enc)
            if second_source:
                put(st + 25, gcs.attitude_encode(boot_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), gcs)
            put(st + 30, enc.scaled_imu2_encode(boot_ms, 0, 0, 1000, int(gyro[k]), 0, 0, 0, 0,
                                                0))
            put(st + 40, enc.vision_speed_estimate_encode(
                boot_ms * 1000 + 7, float(vx[k]), 0.0, 0.0, [0.01 * k] + [0.0] * 8, 0))
            if companion:
                put(st + 45, cc.vision_speed_estimate_encode(0, -1.0, 0.0, 0.0, [0.0] * 9, 0),
                    cc)


def test_tlog_reads_back_values_and_times_exactly(tmp_path):
    p = tmp_path / "dive.tlog"
    write_tlog(p)
    pwm, roll, yawspeed, gyro, vx = _signals()
    sels = ["SERVO_OUTPUT_RAW.servo1_raw", "ATTITUDE.roll", "ATTITUDE.yawspeed",
            "SCALED_IMU2.xgyro", "VISION_SPEED_ESTIMATE.x",
            "VISION_SPEED_ESTIMATE.covariance[0]"]
    raw = mav_io.read(p, sels)
    k = np.arange(N)
    for sel, off in zip(sels, (10, 20, 20, 30, 40, 40), strict=True):
        t = raw[sel][0]
        np.testing.assert_array_equal(t, (k * STEP_US + off) * 1e-6)  # from the stamps
        assert raw[sel][2]["time_offset"] == T0_US * 1e-6
    np.testing.assert_array_equal(raw[sels[0]][1], pwm)
    np.testing.assert_array_equal(raw[sels[1]][1], roll.astype(np.float32))  # float32 field
    np.testing.assert_array_equal(raw[sels[2]][1], yawspeed.astype(np.float32))
    np.testing.assert_array_equal(raw[sels[3]][1], gyro)
    np.testing.assert_array_equal(raw[sels[4]][1], vx.astype(np.float32))
    np.testing.assert_array_equal(raw[sels[5]][1], (0.01 * k).astype(np.float32))
    assert raw["ATTITUDE.roll"][2]["unit"] == "rad"
    assert raw["SCALED_IMU2.xgyro"][2]["unit"] == "mrad/s"
    # the vehicle's own clock instead of the reception time
    own = mav_io.read(p, ["ATTITUDE.roll"], time="time_boot_ms")
    np.testing.assert_array_equal(own["ATTITUDE.roll"][0], (5000 + 100 * k) * 1e-3)
    with pytest.raises(InputError, match="has no field 'time_boot_ms'"):
        mav_io.read(p, ["VISION_SPEED_ESTIMATE.x"], time="time_boot_ms")


def test_tlog_through_read_log_onto_one_grid(tmp_path):
    p = tmp_path / "dive.tlog"
    write_tlog(p, v1_attitude=True)  # ATTITUDE in MAVLink 1 frames, the rest MAVLink 2
    pwm, roll, _yawspeed, gyro, vx = _signals()
    d = read_log(p, ["SERVO_OUTPUT_RAW.servo1_raw"],
                 ["ATTITUDE.roll", "SCALED_IMU2.xgyro", "VISION_SPEED_ESTIMATE.x"], dt=0.1)
    assert d.meta["format"] == "tlog"
    assert d.meta["time_offset"] == T0_US * 1e-6
    # common span: from the last first sample (VISION at 40 µs) to the first last sample
    np.testing.assert_allclose(d.t[0], 40e-6, atol=1e-12)
    assert d.t.size == N - 1
    tg = d.t
    src = lambda off: (np.arange(N) * STEP_US + off) * 1e-6  # noqa: E731
    np.testing.assert_array_equal(d.u[:, 0], pwm[np.searchsorted(src(10), tg + 1e-9,
                                                                 "right") - 1])
    np.testing.assert_allclose(d.y[:, 0], np.interp(tg, src(20), roll.astype(np.float32)),
                               rtol=0, atol=1e-15)
    # mrad/s -> rad/s by read_log, recorded
    np.testing.assert_allclose(d.y[:, 1], 1e-3 * np.interp(tg, src(30), gyro), rtol=1e-15,
                               atol=1e-18)
    assert d.meta["unit_conversions"]["SCALED_IMU2.xgyro"]["factor"] == 1e-3
    assert d.units["SCALED_IMU2.xgyro"] == "rad/s" and d.units["ATTITUDE.roll"] == "rad"
    np.testing.assert_allclose(d.y[:, 2], np.interp(tg, src(40), vx.astype(np.float32)),
                               rtol=0, atol=1e-15)


def test_tlog_inspect_and_sources(tmp_path):
    p = tmp_path / "dive.tlog"
    write_tlog(p, second_source=True, companion=True)
    info = inspect_log(p)
    assert info["format"] == "tlog"
    c = info["channels"]["SERVO_OUTPUT_RAW.servo1_raw"]
    assert c["n"] == N and math.isclose(c["rate_hz"], 10.0, rel_tol=1e-9)
    assert info["bad_packets"] == 0
    broken = tmp_path / "broken.tlog"  # one packet's payload byte flipped: checksum fails
    data = bytearray(p.read_bytes())
    data[8 + 12] ^= 0xFF  # inside the first (HEARTBEAT) packet's payload
    broken.write_bytes(bytes(data))
    assert inspect_log(broken)["bad_packets"] >= 1
    assert "HEARTBEAT.type" not in inspect_log(broken)["channels"]
    np.testing.assert_array_equal(mav_io.read(broken, ["ATTITUDE@1.roll"])["ATTITUDE@1.roll"][1],
                                  _signals()[1].astype(np.float32))
    with pytest.raises(InputError, match=r"sources \(system:component\) 1:1, 255:190; "
                                         r"choose one, e.g. 'ATTITUDE@1:1.roll'"):
        read_log(p, [], ["ATTITUDE.roll"])
    with pytest.raises(InputError, match=r"sources .* 1:1, 1:197; .*@1:1.x'"):
        read_log(p, [], ["VISION_SPEED_ESTIMATE@1.x"])  # one system, two components
    with pytest.raises(InputError, match="never comes from 3"):
        read_log(p, [], ["ATTITUDE@3.roll"])
    raw = mav_io.read(p, ["ATTITUDE@1.roll", "ATTITUDE@255:190.roll",
                          "VISION_SPEED_ESTIMATE@1:197.x"])
    np.testing.assert_array_equal(raw["VISION_SPEED_ESTIMATE@1:197.x"][1], -np.ones(N))
    np.testing.assert_array_equal(raw["ATTITUDE@1.roll"][1],
                                  _signals()[1].astype(np.float32))
    np.testing.assert_array_equal(raw["ATTITUDE@255:190.roll"][1], np.zeros(N))


def test_tlog_bad_input_one_line(tmp_path):
    p = tmp_path / "dive.tlog"
    write_tlog(p, skip=("SERVO_OUTPUT_RAW",))
    for sel, pat in [("SERVO_OUTPUT_RAW.servo1_raw", "no message 'SERVO_OUTPUT_RAW'"),
                     ("ATTITUDE.rol", "message 'ATTITUDE' has no field 'rol'"),
                     ("VISION_SPEED_ESTIMATE.covariance", "is an array of 9"),
                     ("ATTITUDE", "must be 'MESSAGE.field'")]:
        with pytest.raises(InputError, match=pat) as exc:
            read_log(p, [], [sel])
        assert "\n" not in str(exc.value)
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(b"\x00" * 64)
    with pytest.raises(InputError, match="no MAVLink packet"):
        read_log(junk, [], ["ATTITUDE.roll"])


# ---------------------------------------------------------------------------- DataFlash writer
def _df_record(type_id, fmt: DFFormat, *values):
    return b"\xa3\x95" + bytes([type_id]) + struct.pack(fmt.msg_struct, *values)


_FMT = DFFormat(128, "FMT", 89, "BBnNZ", "Type,Length,Name,Format,Columns")


def _fmt_record(type_id, name, fmt, cols):
    f = DFFormat(type_id, name, 0, fmt, cols)
    length = 3 + struct.calcsize(f.msg_struct)
    rec = _df_record(128, _FMT, type_id, length, name.encode(), fmt.encode(), cols.encode())
    return rec, f


def write_bin(path, *, with_units=True, two_imus=False):
    """A DataFlash log: FMT (and FMTU/UNIT) records, then RCOU, ATT and IMU records."""
    k = np.arange(N)
    pwm = (1500 + 40 * np.sin(0.3 * k)).round().astype(int)
    roll_cdeg = (1000 * np.sin(0.2 * k)).round().astype(int)  # ATT.Roll is 'c': int16 / 100
    gyr = 0.05 * np.cos(0.25 * k)
    out = bytearray()
    fmt_rec, _ = _fmt_record(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
    out += fmt_rec
    recs = {}
    for tid, name, fmt, cols in [
            (129, "UNIT", "QbZ", "TimeUS,Id,Label"),
            (130, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds"),
            (131, "RCOU", "QHHHH", "TimeUS,C1,C2,C3,C4"),
            (132, "ATT", "QccccCCCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,"
                                      "ErrYaw"),
            (133, "IMU", "QBfff", "TimeUS,I,GyrX,GyrY,GyrZ")]:
        r, f = _fmt_record(tid, name, fmt, cols)
        out += r
        recs[name] = (tid, f)
    if with_units:
        for uid, label in [(ord("s"), "s"), (ord("d"), "deg"), (ord("E"), "rad/s"),
                           (ord("Y"), "us"), (ord("#"), "instance"), (ord("-"), "")]:
            out += _df_record(129, recs["UNIT"][1], 0, uid, label.encode())
        for tid, units in [(131, "sYYYY"), (132, "sdddddddd"), (133, "s#EEE")]:
            out += _df_record(130, recs["FMTU"][1], 0, tid, units.encode(),
                              b"F" + b"-" * (len(units) - 1))
    for i in range(N):
        us = 2_000_000 + i * STEP_US
        out += _df_record(131, recs["RCOU"][1], us + 100, int(pwm[i]), 1500, 1500, 1500)
        out += _df_record(132, recs["ATT"][1], us + 200, 0, int(roll_cdeg[i]), 0, 0, 0, 0,
                          0, 0)
        out += _df_record(133, recs["IMU"][1], us + 300, 0, float(gyr[i]), 0.0, 0.0)
        if two_imus:
            out += _df_record(133, recs["IMU"][1], us + 310, 1, float(-gyr[i]), 0.0, 0.0)
    path.write_bytes(bytes(out))
    return pwm, roll_cdeg, gyr


def test_dataflash_reads_back_values_and_times_exactly(tmp_path):
    p = tmp_path / "dive.bin"
    pwm, roll_cdeg, gyr = write_bin(p)
    raw = mav_io.read(p, ["RCOU.C1", "ATT.Roll", "IMU.GyrX"])
    k = np.arange(N)
    for sel, off in (("RCOU.C1", 100), ("ATT.Roll", 200), ("IMU.GyrX", 300)):
        np.testing.assert_array_equal(raw[sel][0],
                                      (2_000_000 + k * STEP_US + off) * 1e-6)  # TimeUS
    np.testing.assert_array_equal(raw["RCOU.C1"][1], pwm)
    np.testing.assert_array_equal(raw["ATT.Roll"][1], roll_cdeg / 100)
    np.testing.assert_array_equal(raw["IMU.GyrX"][1], gyr.astype(np.float32))
    # the log's FMTU/UNIT units: deg and rad/s passed on, PWM "us" is not a time
    assert raw["ATT.Roll"][2] == {"unit": "deg"} and raw["IMU.GyrX"][2] == {"unit": "rad/s"}
    assert raw["RCOU.C1"][2] == {}

    d = read_log(p, ["RCOU.C1"], ["ATT.Roll", "IMU.GyrX"], dt=0.1)
    assert d.meta["format"] == "dataflash" and d.units["ATT.Roll"] == "rad"
    tg = d.t
    np.testing.assert_allclose(tg[0], 2.0003, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.y[:, 0], np.interp(tg, raw["ATT.Roll"][0], roll_cdeg / 100)
                               * math.pi / 180, rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(d.y[:, 1], np.interp(tg, raw["IMU.GyrX"][0],
                                                    gyr.astype(np.float32)), rtol=0, atol=0)
    np.testing.assert_array_equal(d.u[:, 0], pwm[:-1])  # held: RCOU 200 µs before each point
    assert len(read_segments(p, ["RCOU.C1"], ["IMU.GyrX"])) == 1


def test_dataflash_instances_and_inspect(tmp_path):
    p = tmp_path / "two.bin"
    _pwm, _roll, gyr = write_bin(p, two_imus=True)
    with pytest.raises(InputError, match=r"instances \[0, 1\].*'IMU\[0\].GyrX'"):
        read_log(p, [], ["IMU.GyrX"])
    raw = mav_io.read(p, ["IMU[0].GyrX", "IMU[1].GyrX"])
    np.testing.assert_array_equal(raw["IMU[1].GyrX"][1], -gyr.astype(np.float32))
    np.testing.assert_array_equal(raw["IMU[0].GyrX"][1], gyr.astype(np.float32))
    info = inspect_log(p)
    assert info["format"] == "dataflash"
    assert info["channels"]["IMU[1].GyrX"]["n"] == N
    assert math.isclose(info["channels"]["RCOU.C1"]["rate_hz"], 10.0, rel_tol=1e-9)


def test_dataflash_bad_input_one_line(tmp_path):
    p = tmp_path / "dive.bin"
    write_bin(p, with_units=False)
    raw = mav_io.read(p, ["ATT.Roll"])
    assert raw["ATT.Roll"][2] == {}  # no FMTU: no unit claimed
    for sel, pat in [("DVL.VelX", "no record 'DVL'.*has .*ATT"),
                     ("ATT.Rol", "record 'ATT' has no field 'Rol'"),
                     ("IMU[3].GyrX", "record 'IMU' has one instance")]:
        with pytest.raises(InputError, match=pat) as exc:
            read_log(p, [], [sel])
        assert "\n" not in str(exc.value)
    data = p.read_bytes()  # 50 zero bytes inside the records: skipped with one warning
    junk = tmp_path / "junk.bin"
    junk.write_bytes(data[:2000] + b"\x00" * 50 + data[2000:])
    with pytest.warns(UserWarning, match="corrupted DataFlash records skipped"):
        raw = mav_io.read(junk, ["IMU.GyrX"])
    assert raw["IMU.GyrX"][1].size >= N - 1
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not a log at all")
    with pytest.raises(InputError, match="not a DataFlash log"):
        read_log(bad, [], ["ATT.Roll"])
