"""No silent wrong answers (issue 15): dtype and dt checks at the library's boundary, names
matched by name, time faults flagged, warnings on the terminal, unusable results said."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import auvsid
from auvsid._validation import (
    AUV_DT_RANGE,
    InputError,
    as_matrix,
    as_vector,
    check_dt,
    check_int,
    check_positive,
)
from auvsid.cli import main

IN = ["n_cmd", "delta_r_cmd", "delta_s_cmd"]
OUT = ["u", "v", "w", "p", "q", "r"]
IO = ["--inputs", ",".join(IN), "--outputs", ",".join(OUT)]
FAST = ["--method", "regression", "--order", "6"]


def run(argv, capsys):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def example():
    return auvsid.io.read_log(auvsid.io.example_log_path(), IN, OUT)


@pytest.fixture()
def log(tmp_path):
    p = tmp_path / "log.csv"
    shutil.copy(auvsid.io.example_log_path(), p)
    return p


def _rewrite(src, dst, fn):
    """Copy a CSV log, applying ``fn(cells, i)`` to each data row (header kept)."""
    lines = src.read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    out = lines[:head + 1]
    for i, ln in enumerate(lines[head + 1:]):
        cells = ln.split(",")
        fn(cells, i)
        out.append(",".join(cells))
    dst.write_text("\n".join(out) + "\n")
    return lines[head].split(",")


# ---------------------------------------------------------------- dtype
@pytest.mark.parametrize("x, match", [
    (np.ones((5, 2)) + 1j, "complex"),
    (np.ones((5, 2), dtype=bool), "boolean"),
    ([["1", "2"], ["3", "4"]], "text"),
    (np.array([[1.0, 1j]], dtype=object), "complex"),
    (np.array([[1.0, True]], dtype=object), "bool"),
])
def test_non_real_data_are_refused_not_cast(x, match):
    with pytest.raises(InputError, match=match):
        as_matrix("u", x)
    with pytest.raises(InputError, match=match):
        as_vector("u", np.ravel(x))


def test_real_numeric_data_are_accepted_exactly():
    a = as_matrix("u", np.arange(6, dtype=np.int32).reshape(3, 2))
    assert a.dtype == float and a.tolist() == [[0, 1], [2, 3], [4, 5]]
    assert as_vector("v", [1, 2.5]).tolist() == [1.0, 2.5]


@pytest.mark.parametrize("value", ["0.1", True, np.True_, 1 + 0j, b"1"])
def test_numbers_given_as_text_or_bool_are_refused(value):
    with pytest.raises(InputError, match="must be a number"):
        check_positive("dt", value)


@pytest.mark.parametrize("value", [True, 2.5, "3", None, float("nan")])
def test_check_int_refuses_non_integers(value):
    with pytest.raises(InputError, match="integer"):
        check_int("order", value)
    assert check_int("order", np.int64(4)) == 4 and check_int("order", 5.0) == 5


def test_identify_refuses_complex_data_and_text_dt(example):
    u, y = example.u[:600], example.y[:600, :2]
    with pytest.raises(InputError, match="complex"):
        auvsid.identify(u + 1j, y, method="po-moesp", order=2)
    with pytest.raises(InputError, match="must be a number"):
        auvsid.identify(u, y, method="po-moesp", order=2, dt="0.1")


# ---------------------------------------------------------------- dt on AUV data
def test_identify_without_dt_on_auv_data_is_refused_in_one_line(example):
    with pytest.raises(InputError) as exc:
        auvsid.identify(example.u[:2000], example.y[:2000])
    msg = str(exc.value)
    assert "dt is required on AUV data" in msg and "\n" not in msg


def test_dt_default_where_no_physical_time_constants(example):
    u, y = example.u, example.y
    assert check_dt(None, u, y, physical=False) == 1.0  # a named subspace method
    assert check_dt(None, u, y[:, :3], physical=True) == 1.0  # not AUV-shaped
    # the doctest system of identify: generic data, dt left out, unchanged result
    rng = np.random.default_rng(0)
    uu = rng.standard_normal((600, 1))
    x, yy = 0.0, np.empty((600, 1))
    for k in range(600):
        yy[k] = x
        x = 0.8 * x + uu[k, 0]
    m = auvsid.identify(uu, yy, method="po-moesp", order=1, horizon=4)
    assert m.dt == 1.0 and np.allclose(m.eigenvalues().real, 0.8, atol=1e-6)


@pytest.mark.parametrize("dt, hint", [(100.0, "milliseconds"), (1e-5, "minutes or hours")])
def test_implausible_auv_sample_time_names_the_likely_unit(example, dt, hint):
    lo, hi = AUV_DT_RANGE
    assert lo <= example.dt <= hi  # the example's 0.1 s passes
    with pytest.raises(InputError, match=hint):
        check_dt(dt, example.u, example.y, physical=True)
    with pytest.raises(InputError, match=hint):
        auvsid.identify(example.u[:2000], example.y[:2000], dt=dt)


def test_a_log_with_time_in_milliseconds_is_refused_on_the_cli(log, tmp_path, capsys):
    ms = tmp_path / "ms.csv"
    header = _rewrite(log, ms, lambda c, i: c.__setitem__(0, repr(float(c[0]) * 1000.0)))
    assert header[0] == "t"
    rc, out, err = run(["identify", ms, *IO, "--out", tmp_path / "o"], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "milliseconds" in err and "dt = 100 s" in err
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- names matched by name
@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("model")
    log = d / "log.csv"
    shutil.copy(auvsid.io.example_log_path(), log)
    assert main(["identify", str(log), *IO, *FAST, "--out", str(d / "id")]) == 0
    return d / "id" / "model.json", log


def test_validate_matches_reordered_outputs_by_name(model_file, tmp_path, capsys):
    model, log = model_file
    rc, out, err = run(["validate", model, log, "--out", tmp_path / "a", "--json"], capsys)
    assert rc == 0, err
    ref = json.loads(out)
    order = ["v", "u", "w", "r", "q", "p"]
    rc, out, err = run(["validate", model, log, "--inputs", ",".join(IN), "--outputs",
                        ",".join(order), "--out", tmp_path / "b", "--json"], capsys)
    assert rc == 0, err
    got = json.loads(out)
    assert "matched by name" in err and err.startswith("auvsid: warning: ")
    assert got["outputs"] == OUT  # scored in the model's order
    for key in ("free_run", "k_step"):
        assert json.dumps(got[key], sort_keys=True) == json.dumps(ref[key], sort_keys=True)
    # a channel the model does not have is refused, not scored by position
    renamed = tmp_path / "renamed.csv"
    renamed.write_text(log.read_text().replace("t,n_cmd,delta_r_cmd,delta_s_cmd,u,v,w,p,q,r",
                                               "t,n_cmd,delta_r_cmd,delta_s_cmd,u,v,w,p,q,yaw"))
    rc, _, err = run(["validate", model, renamed, "--inputs", ",".join(IN), "--outputs",
                      "u,v,w,p,q,yaw", "--out", tmp_path / "c"], capsys)
    assert rc == 2 and "matched by name" in err and "u, v, w, p, q, r" in err, err


def test_validate_refuses_a_log_at_another_sample_time(model_file, tmp_path, capsys):
    model, log = model_file
    ms = tmp_path / "ms.csv"
    _rewrite(log, ms, lambda c, i: c.__setitem__(0, repr(float(c[0]) * 1000.0)))
    rc, _, err = run(["validate", model, ms, "--out", tmp_path / "a"], capsys)
    assert rc == 2 and "milliseconds" in err and "model's is 0.1 s" in err, err
    rc, _, err = run(["validate", model, log, "--dt", "0.2", "--out", tmp_path / "b"], capsys)
    assert rc == 2 and "--dt gives dt = 0.2 s" in err, err
    rc, _, err = run(["validate", model, log, "--dt", "0.1", "--out", tmp_path / "c"], capsys)
    assert rc == 0, err


def test_gaps_split_says_which_segment_is_used(log, tmp_path, capsys):
    gap = tmp_path / "gap.csv"
    lines = log.read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    gap.write_text("\n".join(lines[:head + 1] + lines[head + 1:head + 2001]
                             + lines[head + 2101:]) + "\n")  # 10 s missing at t = 200 s
    rc, _, err = run(["identify", gap, *IO, *FAST, "--out", tmp_path / "a"], capsys)
    assert rc == 2 and "gap" in err
    rc, _, err = run(["identify", gap, *IO, *FAST, "--gaps", "split", "--out",
                      tmp_path / "b"], capsys)
    assert rc == 0, err
    assert "auvsid: warning: --gaps split: the log has 2 gap-free segments" in err
    assert "t = 210 … 599.9 s (3900 samples" in err


def test_validate_prints_the_k_step_fits_it_computed(model_file, tmp_path, capsys):
    model, log = model_file
    rc, out, err = run(["validate", model, log, "--steps", "1,10", "--out", tmp_path / "v"],
                       capsys)
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("free-run fit %: u ")
    assert lines[1].startswith("1-step fit %: u ") and lines[2].startswith("10-step fit %: u ")
    m = json.loads((tmp_path / "v" / "metrics.json").read_text())
    q10 = m["k_step"]["10"]["fit_percent"]["q"]
    assert f"q {q10:.1f}" in lines[2]


def test_track_refuses_a_log_with_time_in_milliseconds(log, tmp_path, capsys):
    ms = tmp_path / "ms.csv"
    _rewrite(log, ms, lambda c, i: c.__setitem__(0, repr(float(c[0]) * 1000.0)))
    rc, _, err = run(["track", ms, *IO, "--out", tmp_path / "t", "--quiet"], capsys)
    assert rc == 2 and "milliseconds" in err, err


def test_a_track_model_validates_on_its_own_log(log, tmp_path, capsys):
    short = tmp_path / "short.csv"
    _rewrite(log, short, lambda c, i: None)
    text = short.read_text().splitlines()
    head = next(i for i, ln in enumerate(text) if not ln.startswith("#"))
    short.write_text("\n".join(text[:head + 1 + 1500]) + "\n")  # 150 s
    rc, _, err = run(["track", short, *IO, "--out", tmp_path / "t", "--quiet"], capsys)
    assert rc == 0, err
    saved = json.loads((tmp_path / "t" / "model.json").read_text())
    assert saved["u_names"] == IN and saved["y_names"] == OUT
    rc, out, err = run(["validate", tmp_path / "t" / "model.json", short, "--out",
                        tmp_path / "v"], capsys)
    assert rc == 0, err
    assert out.startswith("free-run fit %: u ")


# ---------------------------------------------------------------- NaN policy, time faults
def test_nan_refuse_or_drop_on_the_cli_and_in_the_config(log, tmp_path, capsys):
    bad = tmp_path / "nan.csv"
    header = _rewrite(log, bad, lambda c, i: c.__setitem__(7, "nan") if i == 3000 else None)
    assert header[7] == "p"
    rc, _, err = run(["identify", bad, *IO, *FAST, "--out", tmp_path / "a"], capsys)
    assert rc == 2 and "NaN" in err and "nan" in err
    rc, _, err = run(["identify", bad, *IO, *FAST, "--nan", "drop", "--out", tmp_path / "b"],
                     capsys)
    assert rc == 0, err
    cfg = tmp_path / "c.toml"
    cfg.write_text('[data]\nnan = "drop"\n')
    rc, _, err = run(["identify", bad, *IO, *FAST, "--config", cfg, "--out", tmp_path / "c"],
                     capsys)
    assert rc == 0, err
    assert 'nan = "drop"' in (tmp_path / "c" / "config.resolved.toml").read_text()
    rc, _, err = run(["identify", bad, *IO, *FAST, "--nan", "ignore", "--out",
                      tmp_path / "d"], capsys)
    assert rc == 2 and "--nan must be 'refuse' or 'drop'" in err


@pytest.mark.parametrize("fault, expect", [("backwards", "going backwards 1 time(s)"),
                                           ("nan", "NaN or infinite 1 time(s)")])
def test_inspect_flags_time_faults(log, tmp_path, capsys, fault, expect):
    bad = tmp_path / f"{fault}.csv"
    rows = {}

    def damage(c, i):
        rows[i] = list(c)
        if fault == "nan" and i == 200:
            c[0] = "nan"
        if fault == "backwards" and i == 201:
            c[0] = rows[199][0]

    _rewrite(log, bad, damage)
    rc, out, err = run(["inspect", bad], capsys)
    assert rc == 0
    assert err.startswith("auvsid: warning: ") and expect in err, err
    rc, out, err = run(["inspect", bad, "--json"], capsys)
    info = json.loads(out)
    assert info["channels"]["u"]["time_faults"][fault] == 1
    rc, out, err = run(["inspect", log, "--json"], capsys)
    assert err == "" and "time_faults" not in json.loads(out)["channels"]["u"]


# ---------------------------------------------------------------- unusable results said
def test_a_diverged_free_run_is_said_on_the_terminal_and_exits_1(log, tmp_path, capsys):
    rc, out, err = run(["identify", log, *IO, "--method", "po-moesp", "--order", "100",
                        "--out", tmp_path / "o"], capsys)
    assert rc == 1
    assert "auvsid: warning: " in err and "diverged" in err
    assert err.splitlines()[-1].startswith("auvsid: error: the model is not usable")
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["usable"] is False and "diverges" in m["problem"]
    assert m["warnings"]  # also kept in metrics.json


def test_no_held_out_part_is_said(log, tmp_path, capsys):
    rc, out, err = run(["identify", log, *IO, *FAST, "--train", "1", "--out", tmp_path / "o"],
                       capsys)
    assert rc == 0, err
    assert "auvsid: warning: no held-out score" in err
    assert "none (no held-out part)" in out


# ---------------------------------------------------------------- budgets before work
@pytest.mark.parametrize("argv, needle", [
    (["identify", "LOG", *IO, "--method", "po-moesp", "--order", "1000"],
     "--order 1000 has 9018 free parameters"),
    (["identify", "LOG", *IO, "--dt", "1e-6"], "6e+08 samples"),
    (["identify", "LOG", *IO, "--method", "po-moesp", "--order", "20", "--horizon", "3000"],
     "Hankel rows"),
    (["simulate", "--duration", "1e9"], "5e+10 samples"),
])
def test_oversized_requests_are_refused_with_the_estimate(argv, needle, log, tmp_path,
                                                          capsys):
    import time

    t0 = time.perf_counter()
    rc, out, err = run([log if a == "LOG" else a for a in argv]
                       + ["--out", tmp_path / "o"], capsys)
    assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert time.perf_counter() - t0 < 5.0
    assert not (tmp_path / "o").exists()


def test_qr_cost_estimate_matches_the_hankel_dimensions():
    from auvsid.cli._common import subspace_flops

    flops, s = subspace_flops(6000, 3, 6, 4, None)
    assert s == 8  # max(ceil(4 / 6) + 1, min(10, 8), 2)
    rows, cols = 2 * 8 * 9, 6000 - 16 + 1
    assert flops == 2.0 * cols * rows**2 + 2.0 * 6000 * 6 * (4 * 3 + 18) ** 2
