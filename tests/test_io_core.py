"""auvsid.io core: registry, resampling kernels, gaps, NaN, units, time checks, meta
(issue 7; ``docs/io.md``: ZOH for commands, interpolation for measurements, gaps split or
refused, never bridged)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import auvsid.io as aio
from auvsid._validation import InputError
from auvsid.io import core


def write_csv(path: Path, cols: dict, comments=()) -> Path:
    names = list(cols)
    data = np.column_stack([np.asarray(cols[c], dtype=float) for c in names])
    with path.open("w") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, fmt="%.17g", delimiter=",")
    return path


@pytest.fixture
def uniform(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(200) * 0.1
    cols = {"t": t, "a": rng.normal(size=200), "b": rng.normal(size=200),
            "c": rng.normal(size=200)}
    return write_csv(tmp_path / "log.csv", cols), cols


# ---------------------------------------------------------------- kernels
def test_zoh_holds_last_sample_and_linear_interpolates():
    ts = np.array([0.0, 1.0, 3.0])
    x = np.array([10.0, 20.0, 40.0])
    grid = np.array([0.0, 0.5, 1.0, 2.0, 2.999, 3.0])
    np.testing.assert_array_equal(core.resample_zoh(ts, x, grid), [10, 10, 20, 20, 20, 40])
    np.testing.assert_allclose(core.resample_linear(ts, x, grid),
                               [10, 15, 20, 30, 39.99, 40], rtol=0, atol=1e-12)


def test_zoh_is_robust_to_rounding_of_the_grid():
    ts = np.arange(10) * 0.1
    grid = ts - 1e-15  # a grid one ulp before the samples still picks them
    np.testing.assert_array_equal(core.resample_zoh(ts, np.arange(10.0), grid), np.arange(10))


def test_find_gaps_and_nan_runs():
    t = np.array([0.0, 0.1, 0.2, 1.2, 1.3])
    np.testing.assert_array_equal(core.find_gaps(t, 0.5), [[0.2, 1.2]])
    runs = core.nan_runs(np.array([1, np.nan, np.nan, 2, np.nan]))
    np.testing.assert_array_equal(runs, [[1, 3], [4, 5]])


def test_parse_index():
    assert core.parse_index("nu[:,0]") == ("nu", (0,))
    assert core.parse_index("g/v[1, 2]") == ("g/v", (1, 2))
    assert core.parse_index("/cmd:data[1]") == ("/cmd:data", (1,))
    with pytest.raises(InputError, match="integers"):
        core.parse_index("u[a]")


def test_convert_units():
    assert core.convert_units([180.0], "deg")[0][0] == pytest.approx(math.pi)
    assert core.convert_units([90.0], "deg/s")[1] == "rad/s"
    assert core.convert_units([2.0], "rps")[0][0] == 120.0
    with pytest.raises(InputError, match="unknown unit 'furlong'"):
        core.convert_units([1.0], "furlong")


# ---------------------------------------------------------------- read_log on CSV
def test_uniform_csv_reads_back_exactly(uniform):
    path, cols = uniform
    d = aio.read_log(path, inputs=["a"], outputs=["b", "c"])
    np.testing.assert_array_equal(d.t, cols["t"])
    np.testing.assert_array_equal(d.u[:, 0], cols["a"])
    np.testing.assert_array_equal(d.y, np.column_stack([cols["b"], cols["c"]]))
    assert d.dt == pytest.approx(0.1, abs=1e-15)
    assert d.u_names == ["a"] and d.y_names == ["b", "c"]
    assert d.meta["source"] == str(path) and d.meta["format"] == "csv"
    assert d.meta["resampling"]["a"].startswith("none")
    assert d.meta["dt_source"] == "mean interval of the evenly logged outputs"


def test_resampling_zoh_inputs_linear_outputs(tmp_path):
    # irregular timestamps: the grid is t0 + k dt and the methods are the recorded ones
    t = np.array([0.0, 0.1, 0.25, 0.3, 0.4, 0.5, 0.6])
    a = np.arange(7.0)
    b = 2.0 * t + 1.0  # linear: interpolation is exact
    path = write_csv(tmp_path / "irr.csv", {"t": t, "a": a, "b": b})
    d = aio.read_log(path, ["a"], ["b"], dt=0.1)
    np.testing.assert_allclose(d.t, np.arange(7) * 0.1, atol=1e-12)
    np.testing.assert_array_equal(d.u[:, 0], [0, 1, 1, 3, 4, 5, 6])
    np.testing.assert_allclose(d.y[:, 0], 2.0 * d.t + 1.0, atol=1e-12)
    assert d.meta["resampling"] == {"a": "zero-order hold", "b": "linear interpolation"}
    assert d.meta["dt_source"] == "given"


def test_gap_refused_split_and_segments(tmp_path):
    t = np.concatenate([np.arange(50) * 0.1, 10.0 + np.arange(80) * 0.1])
    x = np.sin(t)
    path = write_csv(tmp_path / "gap.csv", {"t": t, "a": x, "b": x})
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["a"], ["b"])
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and "gap" in msg and "4.9..10" in msg
    d = aio.read_log(path, ["a"], ["b"], gaps="split")
    assert len(d) == 80 and d.t[0] == 10.0  # the longest segment
    assert d.meta["segments"] == [[0.0, 4.9], [10.0, pytest.approx(17.9)]]
    assert d.meta["gaps"][0][:2] == [pytest.approx(4.9), 10.0]
    segs = aio.read_segments(path, ["a"], ["b"])
    assert [len(s) for s in segs] == [50, 80]
    assert segs[0].meta["dropped_short_runs"] == []
    np.testing.assert_array_equal(segs[0].y[:, 0], x[:50])  # nothing bridged


def test_nan_burst_refused_with_time_or_dropped(tmp_path):
    t = np.arange(100) * 0.1
    b = np.cos(t)
    b[40:43] = np.nan
    path = write_csv(tmp_path / "nan.csv", {"t": t, "a": t, "b": b})
    with pytest.raises(InputError, match=r"NaN burst in channel 'b': 3 sample\(s\) at t=4..4.2"):
        aio.read_log(path, ["a"], ["b"])
    d = aio.read_log(path, ["a"], ["b"], nan="drop")
    assert d.meta["nan_dropped"]["b"] == [[4.0, pytest.approx(4.2), 3]]
    assert np.all(np.isfinite(d.y))
    # a burst longer than max_gap after dropping becomes a gap: refused, not bridged
    with pytest.raises(InputError, match="gap"):
        aio.read_log(path, ["a"], ["b"], nan="drop", max_gap=0.25)


def test_non_monotonic_time(tmp_path):
    t = np.arange(20) * 0.1
    t[10] = 0.5
    path = write_csv(tmp_path / "back.csv", {"t": t, "a": t, "b": t})
    with pytest.raises(InputError, match="non-monotonic time.*goes back at sample 10"):
        aio.read_log(path, ["a"], ["b"])
    t = np.arange(20) * 0.1
    t[5] = t[4]
    path = write_csv(tmp_path / "rep.csv", {"t": t, "a": t, "b": t})
    with pytest.raises(InputError, match="repeats"):
        aio.read_log(path, ["a"], ["b"])


def test_units_convert_declared_mismatch_and_heuristic(tmp_path):
    t = np.arange(100) * 0.1
    deg = 20.0 * np.sin(t)
    path = write_csv(tmp_path / "deg.csv", {"t": t, "delta_r_cmd": deg, "r": 30.0 * np.cos(t)})
    with pytest.warns(UserWarning, match="looks like deg/s"):
        d = aio.read_log(path, ["delta_r_cmd"], ["r"], units={"delta_r_cmd": "deg"})
    np.testing.assert_allclose(d.u[:, 0], np.deg2rad(deg), rtol=1e-15)
    assert d.units == {"delta_r_cmd": "rad", "r": "rad/s"}
    assert d.meta["unit_conversions"]["delta_r_cmd"]["from"] == "deg"
    assert d.meta["unit_source"]["r"] == "assumed from the name"
    d = aio.read_log(path, ["delta_r_cmd"], ["r"], units={"delta_r_cmd": "deg", "r": "deg/s"})
    np.testing.assert_allclose(d.y[:, 0], np.deg2rad(30.0 * np.cos(t)), rtol=1e-15)
    # a unit that contradicts the file's declaration
    declared = write_csv(tmp_path / "decl.csv", {"t": t, "a": t, "b": t},
                         comments=["auvsid log 1", "units: s,rad,rad"])
    with pytest.raises(InputError, match="unit mismatch for 'a': the file says 'rad'"):
        aio.read_log(declared, ["a"], ["b"], units={"a": "deg"})
    with pytest.raises(InputError, match="units= names channels not read"):
        aio.read_log(declared, ["a"], ["b"], units={"zz": "deg"})


def test_empty_time_range_and_t_range(uniform):
    path, cols = uniform
    d = aio.read_log(path, ["a"], ["b"], t_range=(5.0, 10.0))
    assert d.t[0] == 5.0 and d.t[-1] == pytest.approx(10.0) and len(d) == 51
    np.testing.assert_array_equal(d.u[:, 0], cols["a"][50:101])
    with pytest.raises(InputError, match=r"empty time range \(30.0, 40.0\)"):
        aio.read_log(path, ["a"], ["b"], t_range=(30.0, 40.0))


def test_missing_column_lists_what_exists(uniform):
    path, _ = uniform
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["zz"], ["b"])
    assert str(e.value) == f"{path}: no column 'zz' (available: t, a, b, c)"
    with pytest.raises(FileNotFoundError, match="no such file"):
        aio.read_log(path.with_name("nope.csv"), ["a"], ["b"])


def test_iodata_helpers(uniform):
    path, cols = uniform
    d = aio.read_log(path, ["a"], ["b"])
    head, tail = d.split(0.6)
    assert len(head) == 120 and len(tail) == 80
    np.testing.assert_array_equal(np.concatenate([head.y, tail.y]), d.y)
    s = d.slice(1.0, 2.0)
    assert len(s) == 11 and s.meta["history"] == [{"slice": [1.0, 2.0]}]
    assert d.to_dict()["u"][3] == [cols["a"][3]]
    with pytest.raises(InputError, match="empty"):
        d.slice(100.0, 200.0)


def test_register_reader_plugin_and_lazy_modules(tmp_path):
    calls = []

    def read(path, selectors, time):
        calls.append((path.name, list(selectors), time))
        t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
        return {s: (t, t * (i + 1)) for i, s in enumerate(selectors)}

    def inspect(path):
        return {"format": "fake", "channels": {"x": core.channel_summary(np.arange(5) * 0.5)}}

    aio.register_reader("fake", lambda p: p.suffix == ".fake", read, inspect)
    try:
        p = tmp_path / "a.fake"
        p.write_text("")
        d = aio.read_log(p, ["x"], ["y"], time="clock")
        assert calls == [("a.fake", ["x", "y"], "clock")]
        np.testing.assert_array_equal(d.y[:, 0], [0, 1, 2, 3, 4])
        assert d.meta["format"] == "fake"
        info = aio.inspect_log(p)
        assert info["channels"]["x"]["rate_hz"] == 2.0 and info["path"] == str(p)
    finally:
        core._READERS.pop("fake")
    # the bag/ulog readers are known by suffix only: importing auvsid.io imports neither
    table = {fmt: mod for fmt, mod, _s, _e in core._LAZY}
    assert table["rosbag1"] == "auvsid.io.rosbag" and table["ulog"] == "auvsid.io.ulog"


def test_import_does_not_load_optional_backends():
    import subprocess

    code = ("import sys, auvsid.io; bad = [m for m in ('rosbags', 'pyulog', 'h5py', 'pyarrow',"
            " 'pymavlink') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_reader_crash_becomes_one_line_error(tmp_path):
    def read(path, selectors, time):
        raise KeyError("deep\ninside")

    aio.register_reader("boom", lambda p: p.suffix == ".boom", read, lambda p: {})
    try:
        p = tmp_path / "x.boom"
        p.write_text("")
        with pytest.raises(InputError) as e:
            aio.read_log(p, ["a"], ["b"])
        assert "\n" not in str(e.value) and str(p) in str(e.value)
        assert "corrupted or unreadable boom file" in str(e.value)
    finally:
        core._READERS.pop("boom")


def _zoh_loop(ts, x, grid):
    out = np.empty(grid.size)
    for i, g in enumerate(grid):  # last sample at or before g, by a plain scan
        k = 0
        while k + 1 < ts.size and ts[k + 1] <= g:
            k += 1
        out[i] = x[k]
    return out


def _linear_loop(ts, x, grid):
    out = np.empty(grid.size)
    for i, g in enumerate(grid):
        k = min(int(np.searchsorted(ts, g, side="right")) - 1, ts.size - 2)
        out[i] = x[k] + (g - ts[k]) * (x[k + 1] - x[k]) / (ts[k + 1] - ts[k])
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_resampling_kernels_equal_plain_loops(seed):
    rng = np.random.default_rng(seed)
    ts = np.cumsum(rng.uniform(0.01, 0.3, size=80))
    x = rng.normal(size=80)
    grid = ts[0] + 0.07 * np.arange(int((ts[-1] - ts[0]) / 0.07))
    np.testing.assert_array_equal(core.resample_zoh(ts, x, grid), _zoh_loop(ts, x, grid))
    np.testing.assert_allclose(core.resample_linear(ts, x, grid), _linear_loop(ts, x, grid),
                               rtol=0, atol=1e-12)


def test_channels_with_different_spans_use_the_common_span(tmp_path):
    t = np.arange(100) * 0.1
    a = np.arange(100.0)
    path = write_csv(tmp_path / "x.csv", {"t": t, "a": a, "b": np.where(t < 2.0, np.nan, t)})
    d = aio.read_log(path, ["a"], ["b"], nan="drop", t_range=(None, None))
    assert d.t[0] == pytest.approx(2.0) and d.u[0, 0] == 20.0


def test_unit_of_the_wrong_kind_is_a_mismatch(tmp_path):
    t = np.arange(30) * 0.1
    path = write_csv(tmp_path / "q.csv", {"t": t, "n_cmd": 1000 + t, "q": 0.01 * t})
    with pytest.raises(InputError) as e:
        aio.read_log(path, ["n_cmd"], ["q"], units={"q": "deg"})
    assert str(e.value) == f"{path}: unit mismatch for 'q': 'deg' is a unit of rad, the " \
        "channel is in rad/s"
    d = aio.read_log(path, ["n_cmd"], ["q"], units={"n_cmd": "rps"})
    np.testing.assert_allclose(d.u[:, 0], 60.0 * (1000 + t), rtol=1e-15)


def test_meta_and_inspect_are_json_serialisable(tmp_path):
    import json

    t = np.concatenate([np.arange(30) * 0.1, 5.0 + np.arange(30) * 0.1])
    path = write_csv(tmp_path / "g.csv", {"t": t, "a": t, "b": t})
    d = aio.read_log(path, ["a"], ["b"], gaps="split", t_range=(0.0, None))
    back = json.loads(json.dumps(d.to_dict()))
    assert back["meta"]["segments"] == [[0.0, pytest.approx(2.9)], [5.0, pytest.approx(7.9)]]
    info = json.loads(json.dumps(aio.inspect_log(path)))
    assert info["channels"]["a"]["gaps"] == [[pytest.approx(2.9), 5.0]]
    assert info["channels"]["a"]["n"] == 60 and info["format"] == "csv"


def test_iodata_validates_shapes():
    t = np.arange(4) * 0.1
    with pytest.raises(InputError, match=r"u must have shape \(4, n_channels\), got \(3, 1\)"):
        aio.IOData(t, np.zeros((3, 1)), np.zeros((4, 1)), 0.1, ["a"], ["b"])
    with pytest.raises(InputError, match="y has 1 columns but 2 names"):
        aio.IOData(t, np.zeros((4, 1)), np.zeros((4, 1)), 0.1, ["a"], ["b", "c"])
    with pytest.raises(InputError, match="dt must be positive"):
        aio.IOData(t, np.zeros((4, 1)), np.zeros((4, 1)), 0.0, ["a"], ["b"])


def test_missing_backend_names_the_extra(tmp_path, monkeypatch):
    # a lazy module whose backend is absent: ImportError naming the extra to install
    monkeypatch.setattr(core, "_LAZY", [("ghost", "auvsid.io._no_such_module", (".ghost",),
                                         "ros")])
    p = tmp_path / "x.ghost"
    p.write_text("")
    with pytest.raises(ImportError) as e:
        aio.read_log(p, ["a"], ["b"])
    assert "needs rosbags: pip install 'auvsid[ros]'" in str(e.value) and str(p) in str(e.value)
    # pyarrow absent: the Parquet reader says which extra
    from auvsid.io import tabular

    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    q = tmp_path / "x.parquet"
    q.write_bytes(b"PAR1")
    with pytest.raises(ImportError, match=r"pip install 'auvsid\[io\]'"):
        tabular.read_parquet(q, ["a"], None)


def test_slow_channel_is_held_not_a_gap_but_its_dropout_is(tmp_path):
    # commands at 2 Hz, measurements at 10 Hz: the default limit is 5 of each channel's own
    # intervals (2.5 s for the command), so the command is held; a 4 s dropout is refused
    tc = np.arange(0.0, 20.01, 0.5)
    ty = np.arange(0.0, 20.01, 0.1)
    from auvsid.io import register_reader

    def make(drop):
        keep = ~((tc > 8.0) & (tc < 12.0)) if drop else np.ones(tc.size, bool)

        def read(path, selectors, time):
            return {"cmd": (tc[keep], np.arange(tc.size, dtype=float)[keep]),
                    "meas": (ty, np.sin(ty))}
        return read

    p = tmp_path / "x.rate"
    p.write_text("")
    try:
        register_reader("rate", lambda q: q.suffix == ".rate", make(False), lambda q: {})
        d = aio.read_log(p, ["cmd"], ["meas"])
        assert d.dt == pytest.approx(0.1) and len(d) == 201
        np.testing.assert_array_equal(d.u[:6, 0], [0, 0, 0, 0, 0, 1])  # held between posts
        assert d.meta["max_gap"] == {"cmd": pytest.approx(2.5), "meas": pytest.approx(0.5)}
        register_reader("rate", lambda q: q.suffix == ".rate", make(True), lambda q: {})
        with pytest.raises(InputError, match=r"gap of 4 s in channel 'cmd' at t=8..12 s"):
            aio.read_log(p, ["cmd"], ["meas"])
        segs = aio.read_segments(p, ["cmd"], ["meas"])
        assert [(s.t[0], round(s.t[-1], 6)) for s in segs] == [(0.0, 8.0), (12.0, 20.0)]
    finally:
        core._READERS.pop("rate")


def test_infinite_value_is_refused(tmp_path):
    t = np.arange(20) * 0.1
    b = t.copy()
    b[7] = np.inf
    path = write_csv(tmp_path / "inf.csv", {"t": t, "a": t, "b": b})
    with pytest.raises(InputError, match=r"channel 'b' is infinite at t=0.7 s"):
        aio.read_log(path, ["a"], ["b"])


@pytest.mark.parametrize(("col", "values", "text"), [
    ("delta_r_cmd", 5.0, "beyond any fin's travel"),
    ("n_cmd", 25.0, "looks like rps"),
    ("psi", 90.0, "looks like degrees"),
])
def test_unit_heuristics_warn(tmp_path, col, values, text):
    t = np.arange(30) * 0.1
    path = write_csv(tmp_path / "h.csv", {"t": t, col: values * np.sin(t), "u": 1.5 + 0 * t})
    with pytest.warns(UserWarning, match=text):
        d = aio.read_log(path, [col], ["u"])
    assert text in d.meta["unit_warnings"][col]


def test_time_column_unit(tmp_path):
    t_ms = np.arange(40) * 100.0
    path = write_csv(tmp_path / "ms.csv", {"t": t_ms, "a": t_ms, "b": t_ms})
    d = aio.read_log(path, ["a"], ["b"], units={"t": "ms"})
    np.testing.assert_allclose(d.t, np.arange(40) * 0.1, rtol=1e-15)
    assert d.dt == pytest.approx(0.1) and d.meta["time_unit"] == "ms"
    np.testing.assert_array_equal(d.u[:, 0], t_ms)
    with pytest.raises(InputError, match="time unit 'deg' is not a unit of time"):
        aio.read_log(path, ["a"], ["b"], units={"t": "deg"})


def test_segments_split_exactly_at_random_dropouts(tmp_path):
    # property: samples on a 0.1 s grid with random dropouts longer than max_gap come back as
    # one segment per gap-free run, each with exactly the samples of that run (nothing bridged)
    from hypothesis import given, settings
    from hypothesis import strategies as st

    log = tmp_path / "x.prop"
    log.write_text("")

    @settings(max_examples=25, deadline=None)
    @given(st.lists(st.tuples(st.integers(3, 30), st.integers(6, 20)), min_size=1, max_size=4))
    def run(blocks):
        k, keep_idx, runs = 0, [], []
        for length, hole in blocks:
            runs.append(np.arange(k, k + length))
            keep_idx.extend(range(k, k + length))
            k += length + hole
        runs.append(np.arange(k, k + 5))
        keep_idx.extend(range(k, k + 5))
        idx = np.asarray(keep_idx)
        t = idx * 0.1
        x = np.sin(idx * 0.37)

        def read(path, selectors, time):
            return {s: (t, x) for s in selectors}

        aio.register_reader("prop", lambda p: p.suffix == ".prop", read, lambda p: {})
        try:
            segs = aio.read_segments(log, ["a"], ["b"], dt=0.1)
        finally:
            core._READERS.pop("prop")
        assert len(segs) == len(runs)
        for seg, r in zip(segs, runs, strict=True):
            np.testing.assert_array_equal(seg.y[:, 0], np.sin(r * 0.37))
            np.testing.assert_array_equal(seg.u[:, 0], np.sin(r * 0.37))

    run()


def test_a_lone_sample_between_gaps_is_listed_not_hidden(tmp_path):
    t = np.concatenate([np.arange(30) * 0.1, [5.0], 8.0 + np.arange(30) * 0.1])
    path = write_csv(tmp_path / "lone.csv", {"t": t, "a": t, "b": t})
    segs = aio.read_segments(path, ["a"], ["b"])
    assert len(segs) == 2 and segs[0].meta["dropped_short_runs"] == [[5.0, 5.0]]


# ---------------------------------------------------------------- the one data container
def _iodata(n=10, dt=0.1, extra=None):
    t = np.arange(n) * dt
    u = np.column_stack([t, -t])
    y = (np.arange(n) ** 2.0)[:, None]
    return aio.IOData(t, u, y, dt, ["a", "b"], ["c"], {"a": "rpm"}, {"source": "test"},
                      extra or {"eta": np.arange(n * 6.0).reshape(n, 6)})


def test_split_has_one_semantics_head_and_tail():
    d = _iodata(10)
    k = d.split_index(0.6)
    head, tail = d.split(0.6)
    assert k == 6 and len(head) == 6 and len(tail) == 4
    np.testing.assert_array_equal(head.u, d.u[:k])
    np.testing.assert_array_equal(tail.y, d.y[k:])
    np.testing.assert_array_equal(tail.extra["eta"], d.extra["eta"][k:])  # side signals follow
    assert tail.t[0] == d.t[k] and head.dt == tail.dt == d.dt
    assert head.meta["history"] == [{"split": [0.6, "head"]}] and "history" not in d.meta
    assert d.split_index(0.25) == 2                                   # round(2.5) = 2
    for bad in (0.0, 1.0, -0.2, math.nan):
        with pytest.raises(InputError, match="split fraction must be in"):
            d.split(bad)
    with pytest.raises(InputError, match="leaves an empty part"):
        _iodata(3).split(0.1)


def test_slicing_decimation_and_side_signals():
    d = _iodata(10)
    s = d[2:8:2]
    np.testing.assert_array_equal(s.t, d.t[2:8:2])
    assert s.dt == pytest.approx(0.2) and s.meta["history"] == [{"rows": [2, 8, 2]}]
    dec = d.decimate(3)
    np.testing.assert_array_equal(dec.y[:, 0], [0.0, 9.0, 36.0, 81.0])
    assert dec.dt == pytest.approx(0.3) and dec.eta.shape == (4, 6)
    assert (d.n_samples, d.n_inputs, d.n_outputs) == (10, 2, 1)
    with pytest.raises(InputError, match="no 'u_clean' signal"):
        _ = d.u_clean
    with pytest.raises(InputError, match="empty"):
        _ = d[5:5]
    with pytest.raises(InputError, match="by a slice"):
        d[3]
    with pytest.raises(InputError, match="decimate factor"):
        d.decimate(0)


def test_iodata_refuses_nan_time_order_and_bad_extra():
    t = np.arange(4) * 0.1
    y = np.zeros((4, 1))
    y[2, 0] = np.nan
    with pytest.raises(InputError, match=r"y has 1 NaN/inf value\(s\), the first at sample 2 "
                                         r"\(t = 0.2 s\), column 0"):
        aio.IOData(t, np.zeros((4, 1)), y, 0.1)
    with pytest.raises(InputError, match="t must be strictly increasing"):
        aio.IOData(t[::-1], np.zeros((4, 1)), np.zeros((4, 1)), 0.1)
    with pytest.raises(InputError, match=r"extra\['eta'\] must have shape \(4,\)"):
        aio.IOData(t, np.zeros((4, 1)), np.zeros((4, 1)), 0.1, extra={"eta": np.zeros(3)})
    d = aio.IOData(t, np.zeros((4, 2)), np.zeros((4, 1)), 0.1)   # default names
    assert d.u_names == ["u0", "u1"] and d.y_names == ["y0"]


def _noisy_log():
    from auvsid.sim import NoiseSpec, Simulator

    cmd = np.column_stack([np.full(300, 1200.0), 0.1 * np.sin(np.arange(300) * 0.05),
                           0.05 * np.cos(np.arange(300) * 0.03)])
    return Simulator("remus100-fossen", dt=0.05, seed=3).run(
        cmd, noise=NoiseSpec(input_snr_db=30.0, output_snr_db=25.0))


def test_log_to_iodata_round_trip(tmp_path):
    log = _noisy_log()
    d = log.to_iodata()
    assert d.u_names == ["n", "delta_r", "delta_s"] and d.y_names == list("uvwpqr")
    np.testing.assert_array_equal(d.u, log.u_meas)
    np.testing.assert_array_equal(d.y, log.nu_meas)
    np.testing.assert_array_equal(d.u_clean, log.u_applied)
    np.testing.assert_array_equal(d.y_clean, log.nu)
    np.testing.assert_array_equal(d.eta, log.eta)
    assert d.dt == log.dt == 0.05 and d.units["n"] == "rpm" and d.units["q"] == "rad/s"
    assert d.meta["vehicle"] == "remus100-fossen" and d.meta["measured"] is True
    clean = log.to_iodata(measured=False)
    np.testing.assert_array_equal(clean.y, log.nu)
    assert "y_clean" not in clean.extra
    # a second route: the log written as CSV and read back by the reader
    path = log.to_csv(tmp_path / "sim.csv")
    back = aio.read_log(path, inputs=["n_meas", "delta_r_meas", "delta_s_meas"],
                        outputs=[f"{c}_meas" for c in "uvwpqr"])
    assert isinstance(back, aio.IOData)
    np.testing.assert_array_equal(back.t, d.t)
    np.testing.assert_allclose(back.u, d.u, rtol=0, atol=1e-12 * np.abs(d.u).max())
    np.testing.assert_allclose(back.y, d.y, rtol=0, atol=1e-12 * np.abs(d.y).max())
    # and the log decimated first is the container decimated
    np.testing.assert_array_equal(log.decimate(4).to_iodata().y, d.decimate(4).y)
    other = log.to_iodata(inputs=["cmd_n"], outputs=["z", "theta"])
    np.testing.assert_array_equal(other.y, log.eta[:, [2, 4]])
    with pytest.raises(InputError, match="unknown column 'speed'"):
        log.to_iodata(outputs=["speed"])


def test_readers_return_the_container(tmp_path, uniform):
    path, cols = uniform
    np.savez(tmp_path / "log.npz", **cols)
    for p in (path, tmp_path / "log.npz"):
        d = aio.read_log(p, ["a"], ["b", "c"])
        assert type(d) is aio.IOData and d.y.shape == (200, 2) and d.dt == pytest.approx(0.1)
        np.testing.assert_array_equal(d.u[:, 0], cols["a"])
    segs = aio.read_segments(path, ["a"], ["b"])
    assert all(type(s) is aio.IOData for s in segs)
    d = aio.read_log(aio.example_log_path(), inputs=["n_cmd", "delta_r_cmd", "delta_s_cmd"],
                     outputs=["u", "v", "w", "p", "q", "r"])
    assert type(d) is aio.IOData


def test_simulated_records_are_the_container_and_record_is_deprecated():
    from auvsid.experiments.data import open_loop_record
    from auvsid.sim import Record

    rec = open_loop_record("remus100-fossen", duration=20.0)
    assert type(rec) is aio.IOData and rec.u.shape == (200, 3) and rec.eta.shape == (200, 6)
    np.testing.assert_array_equal(rec.u, rec.u_clean)             # noise-free: the same
    with pytest.warns(DeprecationWarning, match="auvsid.sim.Record is deprecated"):
        old = Record(rec.t, rec.u, rec.y, rec.u_clean, rec.y_clean, rec.eta, rec.dt, {})
    assert type(old) is aio.IOData and old.split_index(0.6) == 6 * 20


def test_estimators_fit_on_the_container_as_on_arrays():
    import auvsid
    from auvsid.auv.fit import AUVLifted
    from auvsid.experiments.records import remus_record
    from auvsid.identify import MOESP, PBSID, StateRegression

    data = remus_record(seed=1, duration=500.0, snr_db=30.0)
    train, _ = data.split(0.6)
    for est in (MOESP(order=6, horizon=10), PBSID(order=6, horizon=10),
                StateRegression(order=6), AUVLifted()):
        a = type(est)(**est.get_params()).fit(train).model_
        b = type(est)(**est.get_params()).fit(train.u, train.y, dt=train.dt,
                                                u_names=train.u_names,
                                                y_names=train.y_names).model_
        np.testing.assert_array_equal(a.simulate(data.u), b.simulate(data.u))
        assert a.dt == b.dt == 0.1
    with pytest.raises(InputError, match="MOESP.fit: the IOData carries dt; do not pass it"):
        MOESP(order=2).fit(train, dt=0.1)
    with pytest.raises(InputError, match="MOESP.fit needs the outputs y"):
        MOESP(order=2).fit(train.u)
    m1 = auvsid.identify(train, method="po-moesp", order=4, horizon=8)
    m2 = auvsid.identify(train.u, train.y, dt=train.dt, method="po-moesp", order=4, horizon=8)
    np.testing.assert_array_equal(m1.simulate(data.u), m2.simulate(data.u))
    with pytest.raises(InputError, match="identify: give one IOData or the arrays"):
        auvsid.identify(train, train.y)
