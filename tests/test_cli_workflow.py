"""The engineer's workflow on the command line (issue 7): inspect -> identify -> validate ->
track on CSV logs made at test time, TOML configs with flag override, bad input.

The end-to-end acceptance test is the issue's: a 10 Hz CSV log of the REMUS 100 simulator
with the Case 2 EIV noise, identified with the library's defaults on the first 60 %,
simulated free-run from rest over the whole record, scores >= 80 % fit on u, q and r over the
last 40 % (measured with seed 3: u 93.9, q 94.2, r 92.6; the roll rate p is not in the
criterion and scores 14.5 in free run).
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

import auvsid
from auvsid.cli import main

COLUMNS = ["t", "n_cmd", "delta_r_cmd", "delta_s_cmd", "u", "v", "w", "p", "q", "r"]
IO = ["--inputs", "n_cmd,delta_r_cmd,delta_s_cmd", "--outputs", "u,v,w,p,q,r", "--time", "t"]


def write_log(path, duration, seed):
    """A 10 Hz CSV log of the simulator with Case 2 noise (measured commands and velocities)."""
    from auvsid.experiments.case2 import default_noise
    from auvsid.experiments.data import open_loop_record

    rec = open_loop_record("remus100-fossen", duration, noise=default_noise(), seed=seed)
    np.savetxt(path, np.column_stack([rec.t, rec.u, rec.y]), delimiter=",",
               header=",".join(COLUMNS), comments="", fmt="%.10g")
    return rec


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("long") / "rec.csv"
    return path, write_log(path, 1500.0, seed=3)


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("short") / "short.csv"
    return path, write_log(path, 300.0, seed=5)


def run(argv, capsys):
    """Run the CLI in-process; returns (exit code, stdout, stderr)."""
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def fit_all(model, rec, n):
    """Free-run fit % of every output over the first n samples, by the library directly."""
    return auvsid.metrics.fit_percent(rec.y[:n], model.simulate(rec.u[:n]))


def siblings(path):
    """Everything next to ``path`` whose name starts with it or with its hidden temp prefix."""
    return sorted(p.name for p in path.parent.iterdir()
                  if p.name == path.name or p.name.startswith(f".{path.name}."))


# ---------------------------------------------------------------- acceptance test
def test_end_to_end_identify_validate_csv(long_log, tmp_path, capsys):
    log, rec = long_log
    rc, out, err = run(["identify", log, *IO, "--train", "0.6", "--out", tmp_path / "id",
                        "--json"], capsys)
    assert rc == 0, err
    summary = json.loads(out)
    ident = tmp_path / "id"
    assert sorted(p.name for p in ident.iterdir()) == [
        ".auvsid-manifest.json", "config.resolved.toml", "free_run.png", "metrics.json",
        "model.json", "report.html"]
    n = summary["n_samples"]  # every row of the log is on the 10 Hz grid: none dropped
    assert n == len(rec.t) and summary["n_train"] == round(0.6 * n)
    assert summary["model"]["type"] == "AUVLiftedModel"  # identify's AUV strategy chose it
    assert summary["model"]["reason"]  # the provenance's reason is reported
    html = (ident / "report.html").read_text()
    assert "<svg" in html and "Why:" in html and "held-out" in html

    rc, out, err = run(["validate", ident / "model.json", log, *IO, "--steps", "1,10",
                        "--score-from", "0.6", "--out", tmp_path / "val", "--json"], capsys)
    assert rc == 0, err
    val = json.loads(out)
    free = val["free_run"]["fit_percent"]
    for name in ("u", "q", "r"):  # the criterion
        assert free[name] >= 80.0, (name, free)
    # the same numbers by a second route: the library directly on the simulator's arrays
    model = auvsid.load_model(ident / "model.json")
    y_sim = model.simulate(rec.u[:n])
    i0 = round(0.6 * n)
    direct = auvsid.metrics.fit_percent(rec.y[i0:n], y_sim[i0:])
    np.testing.assert_allclose([free[k] for k in "uvwpqr"], direct, atol=0.05)
    # identify's held-out score is the same free run
    np.testing.assert_allclose(
        [summary["free_run_from_rest"]["test_fit_percent"][k] for k in "uvwpqr"],
        [free[k] for k in "uvwpqr"], atol=1e-9)
    # k-step predictions use the measured outputs: at least as good as the free run on u, q, r
    for name in ("u", "q", "r"):
        assert val["k_step"]["1"]["fit_percent"][name] >= free[name] - 1.0
    res = val["residuals"]
    assert set(res["whiteness"]) == set("uvwpqr")
    assert set(res["cross_correlation"]["u"]) == {"n_cmd", "delta_r_cmd", "delta_s_cmd"}
    assert all(0.0 <= w["p_value"] <= 1.0 for w in res["whiteness"].values())
    vdir = tmp_path / "val"
    assert {"metrics.json", "report.html", "fit.png", "residuals.png",
            "config.resolved.toml"} <= {p.name for p in vdir.iterdir()}
    assert json.loads((vdir / "metrics.json").read_text())["free_run"] == val["free_run"]


# ---------------------------------------------------------------- config with flag override
def test_config_file_flags_override_and_resolved_config_reruns(short_log, tmp_path, capsys):
    log, rec = short_log
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        "[data]\n"
        f'log = "{log}"\n'
        'inputs = ["n_cmd", "delta_r_cmd", "delta_s_cmd"]\n'
        'outputs = "u,v,w,p,q,r"\n'
        'time = "t"\n'
        "[identify]\ntrain = 0.5\n"
        "[track]\nunused = 1\n")  # other commands' sections are ignored
    rc, out, err = run(["identify", "--config", cfg, "--train", "0.7", "--out", tmp_path / "a",
                        "--json"], capsys)
    assert rc == 0, err
    first = json.loads(out)
    n = len(rec.t)
    assert first["n_train"] == round(0.7 * n)  # the flag won over the file's 0.5
    resolved = tomllib.loads((tmp_path / "a" / "config.resolved.toml").read_text())
    assert resolved["identify"]["train"] == 0.7
    assert resolved["data"]["inputs"] == ["n_cmd", "delta_r_cmd", "delta_s_cmd"]
    assert resolved["data"]["outputs"] == ["u", "v", "w", "p", "q", "r"]
    assert resolved["output"]["out"] == str(tmp_path / "a")
    # rerun from the resolved file alone (to another directory): the same model and numbers
    rc, out, err = run(["identify", "--config", tmp_path / "a" / "config.resolved.toml",
                        "--out", tmp_path / "b", "--json"], capsys)
    assert rc == 0, err
    second = json.loads(out)
    assert second["free_run_from_rest"] == first["free_run_from_rest"]
    ma, mb = (auvsid.load_model(tmp_path / d / "model.json") for d in "ab")
    np.testing.assert_array_equal(ma.A, mb.A)
    np.testing.assert_array_equal(ma.M, mb.M)
    # validate takes the channels from the model when --inputs/--outputs are not given
    rc, out, err = run(["validate", tmp_path / "a" / "model.json", log, "--steps", "5",
                        "--out", tmp_path / "v", "--json"], capsys)
    assert rc == 0, err
    val = json.loads(out)
    assert val["inputs"] == ["n_cmd", "delta_r_cmd", "delta_s_cmd"]
    assert val["outputs"] == list("uvwpqr")
    assert val["free_run"]["fit_percent"]["u"] == pytest.approx(
        fit_all(auvsid.load_model(tmp_path / "a" / "model.json"), rec, n)[0], abs=0.05)
    assert set(val["k_step"]) == {"5"}
    # a typo in the file is an error, not silently ignored
    bad = tmp_path / "bad.toml"
    bad.write_text("[identify]\ntrian = 0.5\n")
    rc, _, err = run(["identify", log, *IO, "--config", bad, "--out", tmp_path / "c"], capsys)
    assert rc == 2 and "unknown key(s) trian" in err and not (tmp_path / "c").exists()


# ---------------------------------------------------------------- track
def test_track_lifted_rls_snapshots_and_csv(short_log, tmp_path, capsys):
    log, rec = short_log
    out_dir = tmp_path / "tr"
    cfg = tmp_path / "track.toml"
    cfg.write_text('[recursive]\nmethod = "lifted-rls"\ninit = 0.5\nsnapshot_every = 600\n')
    rc, out, err = run(["track", log, *IO, "--config", cfg, "--init", "0.2", "--out", out_dir,
                        "--json"], capsys)
    assert rc == 0, err
    s = json.loads(out)
    resolved = tomllib.loads((out_dir / "config.resolved.toml").read_text())
    assert resolved["recursive"] == {"method": "lifted-rls", "init": 0.2,  # flag over file
                                     "snapshot_every": 600}  # forgetting, order: defaults
    n = len(rec.t)
    assert s["method"] == "lifted-rls" and s["n_init"] == 600 and n == 3000
    assert s["snapshots"] == [f"snapshots/model_{k}.json" for k in (1200, 1800, 2400, 3000)]
    for name in s["snapshots"]:
        assert type(auvsid.load_model(out_dir / name)).__name__ == "AUVLiftedModel"
    # the last snapshot is the final model
    assert ((out_dir / "snapshots" / "model_3000.json").read_text()
            == (out_dir / "model.json").read_text())
    table = np.genfromtxt(out_dir / "track.csv", delimiter=",", names=True)
    assert table["k"].tolist() == [1200, 1800, 2400, 3000]
    np.testing.assert_allclose(table["t"], rec.t[[1199, 1799, 2399, 2999]], atol=1e-6)
    final = auvsid.load_model(out_dir / "model.json")
    ev = np.sort(np.abs(final.eigenvalues()))[::-1]
    np.testing.assert_allclose(np.hypot(table["eig0_re"][-1], table["eig0_im"][-1]), ev[0],
                               rtol=1e-9)
    np.testing.assert_allclose(s["final"]["spectral_radius"], ev[0], rtol=1e-9)
    # one-step prediction on the last 600-sample block, 30 dB measurement noise (measured:
    # u 79.3, r 91.6 with seed 5; a 600-sample block of u varies little against its noise)
    assert table["fit_u"][-1] > 70.0 and table["fit_r"][-1] > 85.0, table[-1]
    assert (out_dir / "track.png").stat().st_size > 0


def test_track_pmeiv_on_generic_channels(short_log, tmp_path, capsys):
    log, _ = short_log
    rc, out, err = run(["track", log, "--inputs", "delta_r_cmd", "--outputs", "r",
                        "--time", "t", "--method", "pmeiv", "--order", "2",
                        "--forgetting", "0.999", "--out", tmp_path / "pm", "--json"],
                       capsys)
    assert rc == 0, err
    s = json.loads(out)
    assert s["method"] == "pmeiv" and s["checkpoints"] == 20
    assert len(s["final"]["eigenvalues_re"]) == 2
    rc, _, err = run(["track", log, "--inputs", "delta_r_cmd", "--outputs", "r", "--time",
                      "t", "--method", "lifted-rls", "--out", tmp_path / "x"], capsys)
    assert rc == 2 and "needs 3 inputs and 6 outputs" in err


# ---------------------------------------------------------------- inspect
def test_inspect_lists_channels_rates_and_span(short_log, capsys):
    log, rec = short_log
    rc, out, err = run(["inspect", log, "--json"], capsys)
    assert rc == 0, err
    info = json.loads(out)
    assert list(info["channels"]) == COLUMNS[1:]
    ch = info["channels"]["q"]
    assert ch["n"] == len(rec.t)
    assert ch["rate_hz"] == pytest.approx(10.0, rel=1e-9)
    assert ch["t1"] == pytest.approx(rec.t[-1])
    rc, out, _ = run(["inspect", log], capsys)
    assert rc == 0 and "delta_s_cmd" in out and "299.9" in out


def test_inspect_example_log(capsys):
    rc, out, err = run(["inspect", auvsid.io.example_log_path(), "--json"], capsys)
    assert rc == 0, err
    assert {"n_cmd", "u", "r"} <= set(json.loads(out)["channels"])


# ---------------------------------------------------------------- bad input
def test_bad_input_one_line_errors_and_no_half_written_output(short_log, tmp_path, capsys):
    log, _ = short_log
    out_dir = tmp_path / "out"
    cases = [
        (["identify", tmp_path / "missing.csv", *IO], "no such log file"),
        (["identify", log, "--inputs", "n_cmd,delta_r_cmd,XX", "--outputs", "u,v,w,p,q,r",
          "--time", "t"], "no column 'XX'"),
        (["identify", log, *IO, "--train", "1.5"], "--train must be in (0, 1]"),
        (["identify", log, *IO, "--method", "bogus"], "--method 'bogus'"),
        (["identify", log, *IO, "--t-range", "5,1"], "T0 < T1"),
        (["identify", log, *IO, "--config", tmp_path / "nope.toml"], "no such file"),
        (["track", log, *IO, "--init", "0"], "--init must be in (0, 1)"),
        (["validate", tmp_path / "nomodel.json", log, *IO], "no such model file"),
        (["validate", tmp_path / "nomodel.json", log, *IO, "--steps", "0"], "--steps"),
    ]
    for argv, message in cases:
        rc, _, err = run([*argv, "--out", out_dir], capsys)
        assert rc == 2, (argv, err)
        assert err.startswith("auvsid: error: ") and err.count("\n") == 1, err
        assert message in err, (message, err)
        assert siblings(out_dir) == [], argv  # nothing written, not even a temp dir
    rc, _, err = run(["identify", log, *IO], capsys)
    assert rc == 2 and "no output directory" in err


def test_failure_inside_the_run_leaves_no_output(short_log, tmp_path, capsys, monkeypatch):
    """A failure after the estimation (here the model cannot be saved) removes the temporary
    directory and leaves an existing --out untouched."""
    log, _ = short_log
    from auvsid._outputs import claim

    out_dir = tmp_path / "out"
    claim(out_dir, "identify", ["previous.txt"])  # an earlier run's output
    (out_dir / "previous.txt").write_text("keep")

    def broken_save(self, path):
        raise OSError(f"disk full writing {path}")

    monkeypatch.setattr(auvsid.AUVLiftedModel, "save", broken_save)
    rc, _, err = run(["identify", log, *IO, "--out", out_dir, "--force"], capsys)
    assert rc == 2 and "disk full" in err
    assert siblings(out_dir) == ["out"]
    assert sorted(p.name for p in out_dir.iterdir()) == [".auvsid-manifest.json",
                                                         "previous.txt"]


def test_never_overwrites_without_force(short_log, tmp_path, capsys):
    """A user's file in --out is never replaced, --force or not; earlier outputs of auvsid
    are replaced only with --force."""
    log, _ = short_log
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "previous.txt").write_text("keep")
    argv = ["identify", log, *IO, "--method", "regression", "--order", "6", "--out", out_dir]
    for extra in ([], ["--force"]):
        rc, _, err = run([*argv, *extra], capsys)
        assert rc == 2 and "previous.txt, which auvsid did not write" in err, err
        assert [p.name for p in out_dir.iterdir()] == ["previous.txt"]
    (out_dir / "previous.txt").unlink()
    rc, out, err = run([*argv, "--json"], capsys)
    assert rc == 0, err
    rc, _, err = run(argv, capsys)
    assert rc == 2 and "pass --force to replace them" in err
    rc, out, err = run([*argv, "--force", "--json"], capsys)
    assert rc == 0, err
    assert json.loads(out)["model"]["method"] is not None
    assert siblings(out_dir) == ["out"]


@pytest.mark.parametrize("command", ["inspect", "identify", "validate", "track"])
def test_help(command, capsys):
    rc, out, _ = run([command, "--help"], capsys)
    assert rc == 0 and "--json" in out


@pytest.mark.parametrize("damage", ["non-monotonic", "nan-burst", "empty-range", "truncated"])
def test_damaged_logs_one_line_error_naming_the_file(damage, short_log, tmp_path, capsys):
    """The reader's errors (IO-CORE) reach the user as one line naming the file; nothing is
    written (issue 7, "Bad input")."""
    src, _ = short_log
    lines = src.read_text().splitlines()
    log = tmp_path / f"{damage}.csv"
    extra = []
    if damage == "non-monotonic":
        lines[100], lines[101] = lines[101], lines[100]
    elif damage == "nan-burst":
        for i in range(200, 206):
            cells = lines[i].split(",")
            cells[COLUMNS.index("q")] = "nan"
            lines[i] = ",".join(cells)
    elif damage == "empty-range":
        extra = ["--t-range", "1000,2000"]
    else:
        lines[-1] = lines[-1][:7]  # a row cut in the middle
    log.write_text("\n".join(lines) + "\n")
    out_dir = tmp_path / "out"
    rc, out, err = run(["identify", log, *IO, *extra, "--out", out_dir], capsys)
    assert rc == 2 and out == ""
    assert err.startswith("auvsid: error: ") and err.count("\n") == 1, err
    assert log.name in err, err
    assert siblings(out_dir) == []
