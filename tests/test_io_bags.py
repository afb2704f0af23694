"""ROS 1 / ROS 2 (sqlite3, MCAP) bag and PX4 ULog readers (issue 7, ``docs/io.md``).

Every fixture is written at test time: the bags with rosbags' own writers, the ULog with a
small writer of the ULog binary format below (header, flag bits, format, add-logged and data
messages; PX4 ULog file format spec), which pyulog must then parse. Values and times are read
back exactly.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from auvsid._validation import InputError

pytest.importorskip("rosbags")
pytest.importorskip("pyulog")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

import auvsid  # noqa: E402
from auvsid import io  # noqa: E402
from auvsid.io import rosbag, ulog  # noqa: E402

T0_NS = 1_700_000_000_000_000_000  # bag start, ns since the epoch
DT_NS = 100_000_000  # 10 Hz


# --------------------------------------------------------------------------- bag writers


def _typestore(kind: str):
    return get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.LATEST)


def write_bag(path: Path, kind: str, nu: np.ndarray, cmd: np.ndarray, stamp_offset_ns: int = 0,
              t0_ns: int = T0_NS, cmd_lag_ns: int = 1000, version: int = 9):
    """Write ``nu`` (n, 6) as TwistStamped on /nu and ``cmd`` (n, 3) as Float64MultiArray on
    /cmd, sample k at record time t0 + k DT (+ ``cmd_lag_ns`` for /cmd) and header stamp
    shifted by ``stamp_offset_ns``. Returns the record times in ns of both topics."""
    ts = _typestore(kind)
    ty = ts.types
    twist_stamped, header = ty["geometry_msgs/msg/TwistStamped"], ty["std_msgs/msg/Header"]
    stamp_t, vec, twist = (ty["builtin_interfaces/msg/Time"], ty["geometry_msgs/msg/Vector3"],
                           ty["geometry_msgs/msg/Twist"])
    f64, layout = ty["std_msgs/msg/Float64MultiArray"], ty["std_msgs/msg/MultiArrayLayout"]
    if kind == "ros1":
        writer, ser = Writer1(path), ts.serialize_ros1
    else:
        plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
        writer, ser = Writer2(path, version=version, storage_plugin=plugin), ts.serialize_cdr
    t_nu = t0_ns + DT_NS * np.arange(len(nu), dtype=np.int64)
    t_cmd = t_nu + cmd_lag_ns
    with writer:
        c_nu = writer.add_connection("/nu", twist_stamped.__msgtype__, typestore=ts)
        c_cmd = writer.add_connection("/cmd", f64.__msgtype__, typestore=ts)
        for k in range(len(nu)):
            st = int(t_nu[k]) + stamp_offset_ns
            hkw = {"seq": k} if kind == "ros1" else {}
            hdr = header(stamp=stamp_t(sec=st // 10**9, nanosec=st % 10**9), frame_id="base",
                         **hkw)
            msg = twist_stamped(header=hdr, twist=twist(linear=vec(*map(float, nu[k, :3])),
                                                        angular=vec(*map(float, nu[k, 3:]))))
            writer.write(c_nu, int(t_nu[k]), ser(msg, msg.__msgtype__))
            arr = f64(layout=layout(dim=[], data_offset=0), data=np.asarray(cmd[k], float))
            writer.write(c_cmd, int(t_cmd[k]), ser(arr, arr.__msgtype__))
    return t_nu, t_cmd


def _bag_path(tmp_path: Path, kind: str) -> Path:
    return tmp_path / ("trial.bag" if kind == "ros1" else f"trial_{kind}")


NU_SEL = [f"/nu:twist.{g}.{a}" for g in ("linear", "angular") for a in "xyz"]
CMD_SEL = [f"/cmd:data[{i}]" for i in range(3)]


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_bag_round_trip_exact(tmp_path, kind):
    rng = np.random.default_rng(7)
    nu, cmd = rng.normal(size=(12, 6)), rng.normal(size=(12, 3))
    path = _bag_path(tmp_path, kind)
    t_nu, t_cmd = write_bag(path, kind, nu, cmd, stamp_offset_ns=-2_500_000)
    ch = rosbag.read(path, NU_SEL + CMD_SEL)
    for j, s in enumerate(NU_SEL):
        np.testing.assert_array_equal(ch[s][1], nu[:, j])  # float64 fields: bit exact
        np.testing.assert_array_equal(ch[s][0], t_nu * 1e-9)  # record time, ns -> s
    for j, s in enumerate(CMD_SEL):
        np.testing.assert_array_equal(ch[s][1], cmd[:, j])
        np.testing.assert_array_equal(ch[s][0], t_cmd * 1e-9)
    # header.stamp, globally and per selector, is sec + 1e-9 nanosec of the written stamp
    st = t_nu - 2_500_000
    expect = (st // 10**9).astype(float) + 1e-9 * (st % 10**9).astype(float)
    by_opt = rosbag.read(path, ["/nu:twist.linear.x"], time="header.stamp")
    by_sel = rosbag.read(path, ["/nu:twist.linear.x@header.stamp"])
    np.testing.assert_array_equal(by_opt["/nu:twist.linear.x"][0], expect)
    np.testing.assert_array_equal(by_sel["/nu:twist.linear.x@header.stamp"][0], expect)
    # the .db3 / .mcap file itself resolves to its rosbag2 directory
    if kind != "ros1":
        (inner,) = path.glob("*.db3" if kind == "sqlite3" else "*.mcap")
        again = rosbag.read(inner, ["/cmd:data[2]"])
        np.testing.assert_array_equal(again["/cmd:data[2]"][1], cmd[:, 2])


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_bag_inspect_counts_spans_rates(tmp_path, kind):
    path = _bag_path(tmp_path, kind)
    write_bag(path, kind, np.zeros((11, 6)), np.zeros((11, 3)))
    info = rosbag.inspect(path)
    assert info["format"] == {"ros1": "ros1", "mcap": "ros2-mcap"}[kind]
    assert info["topics"] == {"/nu": "geometry_msgs/msg/TwistStamped",
                              "/cmd": "std_msgs/msg/Float64MultiArray"}
    assert set(NU_SEL + CMD_SEL + ["/nu:header.stamp"]) <= set(info["channels"])
    c = info["channels"]["/nu:twist.angular.z"]
    assert c["n"] == 11
    assert c["t0"] == T0_NS * 1e-9 and c["t1"] == (T0_NS + 10 * DT_NS) * 1e-9
    assert c["rate_hz"] == pytest.approx(10.0, rel=1e-6)  # 10 intervals of 0.1 s


def test_bag_missing_topic_and_field_list_what_exists(tmp_path):
    path = _bag_path(tmp_path, "ros1")
    write_bag(path, "ros1", np.zeros((3, 6)), np.zeros((3, 3)))
    with pytest.raises(InputError, match=r"no topic '/thrust'.*has /cmd, /nu") as e:
        rosbag.read(path, ["/thrust:data[0]"])
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputError, match=r"no field 'linar' in twist; has linear, angular"):
        rosbag.read(path, ["/nu:twist.linar.x"])
    with pytest.raises(InputError, match=r"index 5 out of range, data has 3 items"):
        rosbag.read(path, ["/cmd:data[5]"])
    with pytest.raises(InputError, match=r"data is an array of 3; select one"):
        rosbag.read(path, ["/cmd:data"])
    with pytest.raises(InputError, match=r"must be 'topic:field\[index\]'"):
        rosbag.read(path, ["/cmd"])


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
@pytest.mark.parametrize("damage", ["truncate", "garble"])
def test_bag_damaged_file_is_one_line_error(tmp_path, kind, damage):
    path = _bag_path(tmp_path, kind)
    write_bag(path, kind, np.ones((20, 6)), np.ones((20, 3)))
    target = path if kind == "ros1" else next(path.glob("*.db3" if kind == "sqlite3" else
                                                       "*.mcap"))
    data = bytearray(target.read_bytes())
    if damage == "truncate":
        data = data[: len(data) * 2 // 3]
    else:  # overwrite the middle third with a fixed byte pattern
        a, b = len(data) // 3, 2 * len(data) // 3
        data[a:b] = bytes(range(256)) * ((b - a) // 256) + bytes((b - a) % 256)
    target.write_bytes(bytes(data))
    with pytest.raises(InputError) as e:
        rosbag.read(path, NU_SEL + CMD_SEL)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg
    assert "corrupted or truncated ROS bag" in msg


def _drop_definitions(bag_dir: Path) -> None:
    """Empty the message_definitions table, as in a pre-Iron (Humble) .db3 bag."""
    import sqlite3

    con = sqlite3.connect(next(bag_dir.glob("*.db3")))
    con.execute("delete from message_definitions")
    con.commit()
    con.close()


def test_db3_without_definitions_uses_the_typestore(tmp_path):
    # docs/io.md: pre-Iron .db3 bags carry no message definitions; standard types
    # decode through rosbags' ROS 2 typestore, custom ones are a one-line error
    from rosbags.typesys import get_types_from_msg

    rng = np.random.default_rng(3)
    nu, cmd = rng.normal(size=(6, 6)), rng.normal(size=(6, 3))
    path = _bag_path(tmp_path, "sqlite3")
    write_bag(path, "sqlite3", nu, cmd, version=8)
    _drop_definitions(path)
    ch = rosbag.read(path, ["/cmd:data[2]", "/nu:twist.angular.y"])
    np.testing.assert_array_equal(ch["/cmd:data[2]"][1], cmd[:, 2])
    np.testing.assert_array_equal(ch["/nu:twist.angular.y"][1], nu[:, 4])

    ts = get_typestore(Stores.LATEST)
    ts.register(get_types_from_msg("float64 rpm\nfloat64 rudder\n", "remus_msgs/msg/Cmd"))
    cmd_t = ts.types["remus_msgs/msg/Cmd"]
    custom = tmp_path / "custom"
    with Writer2(custom, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/c", cmd_t.__msgtype__, typestore=ts)
        for k in range(3):
            w.write(c, 10**9 + k * DT_NS, ts.serialize_cdr(cmd_t(rpm=float(k), rudder=0.5),
                                                           cmd_t.__msgtype__))
    np.testing.assert_array_equal(rosbag.read(custom, ["/c:rpm"])["/c:rpm"][1], [0.0, 1.0, 2.0])
    _drop_definitions(custom)
    with pytest.raises(InputError, match=r"'remus_msgs/msg/Cmd' of topic '/c' has no "
                                         r"definition") as e:
        rosbag.read(custom, ["/c:rpm"])
    assert "\n" not in str(e.value)


def test_bag_not_a_bag(tmp_path):
    with pytest.raises(FileNotFoundError):
        rosbag.read(tmp_path / "nothing.bag", CMD_SEL)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no metadata.yaml"):
        rosbag.read(tmp_path / "empty", CMD_SEL)
    lone = tmp_path / "lone.mcap"
    lone.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(InputError, match="without metadata.yaml"):
        rosbag.read(lone, CMD_SEL)
    assert rosbag.is_ros_bag(tmp_path / "x.bag") and not rosbag.is_ros_bag(tmp_path / "x.csv")


# --------------------------------------------------------------------------- ULog writer

_CODES = {"float": "f", "double": "d", "uint64_t": "Q", "int32_t": "i", "uint8_t": "B"}


def _ulog_msg(kind: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(kind)) + payload  # ULog message header


def write_ulog(path: Path, topics: list) -> int:
    """Write ``topics = [(name, multi_id, [(ctype, field, array_len)], t_us, rows)]`` as a ULog
    v1 file (file header, 'B' flag bits, one 'F' format per name, 'A' add-logged per
    instance, 'D' data sorted by time). Returns the file size."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _ulog_msg("B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    seen: set[str] = set()
    for name, _, fields, _, _ in topics:
        if name not in seen:
            seen.add(name)
            spec = "uint64_t timestamp;" + "".join(
                f"{c}[{n}] {f};" if n else f"{c} {f};" for c, f, n in fields)
            out += _ulog_msg("F", f"{name}:{spec}".encode())
    items = []
    for msg_id, (name, multi, fields, t_us, rows) in enumerate(topics):
        out += _ulog_msg("A", struct.pack("<BH", multi, msg_id) + name.encode())
        fmt = "<Q" + "".join(_CODES[c] * (n or 1) for c, _, n in fields)
        for t, row in zip(t_us, rows, strict=True):
            items.append((int(t), _ulog_msg("D", struct.pack("<H", msg_id)
                                            + struct.pack(fmt, int(t), *row))))
    items.sort(key=lambda x: x[0])
    for _, b in items:
        out += b
    path.write_bytes(bytes(out))
    return len(out)


def _tiny_ulog(path: Path) -> dict:
    t_us = 1_000 + 20_000 * np.arange(8)  # 50 Hz
    out = np.arange(8)[:, None] * np.array([0.5, -0.25, 1.0, 2.0])  # exact in float32
    gyro = np.arange(8)[:, None] * np.array([0.125, 0.5, -1.0])
    topics = [
        ("actuator_outputs", 0, [("uint8_t", "noutputs", 0), ("float", "output", 4)], t_us,
         [[4, *row] for row in out]),
        ("actuator_outputs", 1, [("uint8_t", "noutputs", 0), ("float", "output", 4)], t_us,
         [[4, *(-row)] for row in out]),
        ("vehicle_angular_velocity", 0, [("uint64_t", "timestamp_sample", 0),
                                         ("double", "xyz", 3)], t_us + 7,
         [[int(t), *row] for t, row in zip(t_us, gyro, strict=True)]),
    ]
    size = write_ulog(path, topics)
    return {"t_us": t_us, "out": out, "gyro": gyro, "size": size}


def test_ulog_round_trip_exact(tmp_path):
    path = tmp_path / "flight.ulg"
    ref = _tiny_ulog(path)
    sels = ["actuator_outputs:output[2]", "actuator_outputs.1:output[2]",
            "actuator_outputs.0:output[0]", "vehicle_angular_velocity:xyz[1]"]
    ch = ulog.read(path, sels)
    np.testing.assert_array_equal(ch[sels[0]][1], ref["out"][:, 2])
    np.testing.assert_array_equal(ch[sels[1]][1], -ref["out"][:, 2])
    np.testing.assert_array_equal(ch[sels[2]][1], ref["out"][:, 0])
    np.testing.assert_array_equal(ch[sels[3]][1], ref["gyro"][:, 1])
    np.testing.assert_array_equal(ch[sels[0]][0], ref["t_us"] * 1e-6)  # µs -> s
    np.testing.assert_array_equal(ch[sels[3]][0], (ref["t_us"] + 7) * 1e-6)
    by_sample = ulog.read(path, [sels[3]], time="timestamp_sample")
    np.testing.assert_array_equal(by_sample[sels[3]][0], ref["t_us"] * 1e-6)
    info = ulog.inspect(path)
    assert info["format"] == "ulog"
    c = info["channels"]["actuator_outputs.1:output[3]"]
    assert (c["n"], c["t0"], c["t1"]) == (8, 1e-3, (1_000 + 7 * 20_000) * 1e-6)
    assert c["rate_hz"] == pytest.approx(50.0)
    assert "vehicle_angular_velocity:xyz[2]" in info["channels"]
    assert ulog.is_ulog(path)


def test_ulog_missing_topic_field_instance(tmp_path):
    path = tmp_path / "flight.ulg"
    _tiny_ulog(path)
    with pytest.raises(InputError, match=r"no topic 'battery'.*has actuator_outputs, "
                                         r"actuator_outputs.1, vehicle_angular_velocity"):
        ulog.read(path, ["battery:voltage_v"])
    with pytest.raises(InputError, match=r"no topic 'actuator_outputs.2'"):
        ulog.read(path, ["actuator_outputs.2:output[0]"])
    with pytest.raises(InputError, match=r"no field 'output\[4\]'.*has noutputs, output\[0\]"):
        ulog.read(path, ["actuator_outputs:output[4]"])
    with pytest.raises(InputError, match="must be 'topic:field'"):
        ulog.read(path, ["actuator_outputs"])


@pytest.mark.parametrize("cut", [-3, -40, 200, 30, 10])
def test_ulog_truncated_is_one_line_error(tmp_path, cut):
    path = tmp_path / "flight.ulg"
    size = _tiny_ulog(path)["size"]
    path.write_bytes(path.read_bytes()[: cut if cut > 0 else size + cut])
    with pytest.raises(InputError, match="truncated ULog|not a ULog") as e:
        ulog.read(path, ["actuator_outputs:output[2]"])
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_ulog_garbled_is_one_line_error(tmp_path):
    path = tmp_path / "flight.ulg"
    _tiny_ulog(path)
    data = bytearray(path.read_bytes())
    data[300:340] = bytes(range(40))
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match="corrupted ULog") as e:
        ulog.read(path, ["actuator_outputs:output[2]"])
    assert "\n" not in str(e.value)


# --------------------------------------------------------------------------- through read_log


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_read_log_bag_on_its_own_grid(tmp_path, kind):
    # both topics at the same record times 1 s + k 0.1 s: the grid is those times, so the
    # outputs (linear interpolation) and inputs (zero-order hold) come back unchanged
    rng = np.random.default_rng(11)
    nu, cmd = rng.normal(size=(30, 6)), rng.normal(size=(30, 3))
    path = _bag_path(tmp_path, kind)
    t_nu, _ = write_bag(path, kind, nu, cmd, t0_ns=10**9, cmd_lag_ns=0)
    d = io.read_log(path, inputs=CMD_SEL, outputs=NU_SEL, dt=0.1)
    assert d.meta["format"] == ("rosbag1" if kind == "ros1" else "rosbag2")
    assert d.u_names == CMD_SEL and d.y_names == NU_SEL and d.dt == 0.1
    assert d.u.shape == (30, 3) and d.y.shape == (30, 6)
    np.testing.assert_allclose(d.t, t_nu * 1e-9, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.y, nu, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(d.u, cmd)


def test_read_log_ulog_against_numpy_resampling(tmp_path):
    path = tmp_path / "flight.ulg"
    ref = _tiny_ulog(path)
    d = io.read_log(path, inputs=["actuator_outputs:output[1]"],
                    outputs=["vehicle_angular_velocity:xyz[0]"], dt=0.02)
    assert d.meta["format"] == "ulog"
    t_in, t_out = ref["t_us"] * 1e-6, (ref["t_us"] + 7) * 1e-6
    # independent route: np.interp for the output, last-sample-at-or-before for the input
    np.testing.assert_allclose(d.y[:, 0], np.interp(d.t, t_out, ref["gyro"][:, 0]), atol=1e-12)
    k = np.searchsorted(t_in, d.t + 1e-12, side="right") - 1
    np.testing.assert_array_equal(d.u[:, 0], ref["out"][k, 1])
    assert d.t[0] >= t_out[0] and d.t[-1] <= t_out[-1] + 1e-12


def test_identify_from_a_remus_bag(tmp_path):
    from auvsid.experiments.data import open_loop_record

    # 10 Hz, u (n_rpm, δr, δs), y (u..r). 400 s: on the 200 s record identify's defaults
    # (stable=True too) give a model whose free run diverges, a finding of the identifier.
    rec = open_loop_record("remus100-fossen", 400.0)
    path = _bag_path(tmp_path, "mcap")
    write_bag(path, "mcap", rec.y, rec.u, t0_ns=10**9, cmd_lag_ns=0)
    d = io.read_log(path, inputs=CMD_SEL, outputs=NU_SEL)
    assert d.dt == pytest.approx(rec.dt, rel=1e-9)  # median interval of the outputs
    np.testing.assert_array_equal(d.u, rec.u)
    np.testing.assert_allclose(d.y, rec.y, rtol=0, atol=1e-9)
    model = auvsid.identify(d.u, d.y, dt=d.dt)
    y_sim = np.asarray(model.simulate(d.u))
    assert y_sim.shape == d.y.shape and np.all(np.isfinite(y_sim))
    # free-run fit on the noise-free record: measured 95.6-99.7 % per output
    fit = 100 * (1 - np.linalg.norm(y_sim - d.y, axis=0)
                 / np.linalg.norm(d.y - d.y.mean(axis=0), axis=0))
    assert np.all(fit > 90.0), fit


def test_read_log_bag_errors_are_one_line(tmp_path):
    path = _bag_path(tmp_path, "ros1")
    write_bag(path, "ros1", np.zeros((5, 6)), np.zeros((5, 3)))
    with pytest.raises(InputError, match=r"no topic '/rpm'.*has /cmd, /nu") as e:
        io.read_log(path, inputs=["/rpm:data[0]"], outputs=NU_SEL[:1])
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    path.write_bytes(path.read_bytes()[:700])
    with pytest.raises(InputError, match="corrupted or truncated") as e:
        io.read_log(path, inputs=CMD_SEL, outputs=NU_SEL)
    assert "\n" not in str(e.value)
    with pytest.raises(FileNotFoundError):
        io.read_log(tmp_path / "none.bag", inputs=CMD_SEL, outputs=NU_SEL)


def test_inspect_log_through_the_core(tmp_path):
    path = _bag_path(tmp_path, "sqlite3")
    write_bag(path, "sqlite3", np.zeros((11, 6)), np.zeros((11, 3)), t0_ns=10**9)
    info = io.inspect_log(path)
    c = info["channels"]["/cmd:data[1]"]
    assert c["n"] == 11 and c["rate_hz"] == pytest.approx(10.0)
    assert c["t0"] == pytest.approx(1.000001) and c["t1"] == pytest.approx(2.000001)
    ul = tmp_path / "flight.ulg"
    _tiny_ulog(ul)
    assert io.inspect_log(ul)["channels"]["actuator_outputs:output[3]"]["n"] == 8


def test_missing_backend_names_the_extra(tmp_path, monkeypatch):
    import sys

    path = _bag_path(tmp_path, "ros1")
    write_bag(path, "ros1", np.zeros((3, 6)), np.zeros((3, 3)))
    ul = tmp_path / "flight.ulg"
    _tiny_ulog(ul)
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)  # import now raises
    monkeypatch.setitem(sys.modules, "pyulog", None)
    with pytest.raises(ImportError, match=r"pip install 'auvsid\[ros\]'"):
        rosbag.read(path, CMD_SEL)
    with pytest.raises(ImportError, match=r"pip install 'auvsid\[px4\]'"):
        ulog.read(ul, ["actuator_outputs:output[0]"])
