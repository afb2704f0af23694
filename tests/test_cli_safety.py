"""auvsid never loses a user's file (issue 15): output manifests, --force, atomic outputs.

Each output directory holds ``.auvsid-manifest.json`` naming what auvsid wrote there.
``--force`` replaces only those files; an ``--out`` holding an input or anything else is
refused, ``--force`` or not; a process killed at any point leaves either the old outputs
or the new ones; no temporary directory survives a failure; directories get the umask.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import auvsid
from auvsid._outputs import (
    MANIFEST,
    atomic_output_dir,
    check_output_dir,
    read_manifest,
    recover,
)
from auvsid._validation import InputError
from auvsid.cli import main

IO = ["--inputs", "n_cmd,delta_r_cmd,delta_s_cmd", "--outputs", "u,v,w,p,q,r"]
FAST = ["--method", "regression", "--order", "6"]  # a fully specified, quick identification


def run(argv, capsys):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def digest(d: Path) -> dict:
    """relative path -> sha256 of every file under ``d`` (symlinks by their target)."""
    out = {}
    for p in sorted(d.rglob("*")):
        rel = p.relative_to(d).as_posix()
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir() and not any(p.iterdir()):
            out[rel + "/"] = "empty dir"
    return out


def leftovers(parent: Path) -> list[str]:
    """auvsid's temporary names anywhere under ``parent``."""
    return sorted(p.name for p in parent.rglob("*")
                  if ".auvsid-tmp-" in p.name or ".auvsid-staging-" in p.name
                  or ".auvsid-old-" in p.name or p.name == ".auvsid-commit"
                  or ".tmp-" in p.name)


@pytest.fixture()
def user_data(tmp_path):
    """A user's folder: the only copy of a sea-trial log, notes, a sub-folder, a link."""
    d = tmp_path / "data"
    d.mkdir()
    shutil.copy(auvsid.io.example_log_path(), d / "mylog.csv")
    (d / "notes.txt").write_text("trial 3: rough sea")
    (d / "plots").mkdir()
    (d / "plots" / "mine.png").write_bytes(b"\x89PNG user")
    (d / "empty").mkdir()
    (d / "link.csv").symlink_to(d / "mylog.csv")
    return d


# ---------------------------------------------------------------- the acceptance cases
@pytest.mark.parametrize("force", [[], ["--force"]])
def test_force_onto_the_directory_holding_the_input_log(user_data, capsys, force):
    before = digest(user_data)
    rc, out, err = run(["identify", user_data / "mylog.csv", *IO, *FAST, "--out", user_data,
                        *force], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "holds the input" in err and "mylog.csv" in err
    assert digest(user_data) == before
    assert leftovers(user_data.parent) == []


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_force_onto_dot_holding_the_log_or_user_files(user_data, capsys, monkeypatch, force):
    monkeypatch.chdir(user_data)
    before = digest(user_data)
    rc, _, err = run(["identify", "mylog.csv", *IO, *FAST, "--out", ".", *force], capsys)
    assert rc == 2 and "holds the input mylog.csv" in err, err
    # the log elsewhere: '.' still holds the user's files, refused the same way
    other = user_data.parent / "elsewhere.csv"
    shutil.copy(user_data / "mylog.csv", other)
    rc, _, err = run(["identify", other, *IO, *FAST, "--out", ".", *force], capsys)
    assert rc == 2 and "which auvsid did not write" in err and "mylog.csv" in err, err
    assert "Device or resource busy" not in err
    assert digest(user_data) == before
    assert leftovers(user_data.parent) == []


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_force_onto_a_directory_with_user_files(user_data, tmp_path, capsys, force):
    log = tmp_path / "log.csv"
    shutil.copy(user_data / "mylog.csv", log)
    (user_data / "mylog.csv").unlink()
    (user_data / "link.csv").unlink()
    before = digest(user_data)
    for cmd in (["identify", log, *IO, *FAST], ["simulate", "--duration", "20"]):
        rc, _, err = run([*cmd, "--out", user_data, *force], capsys)
        assert rc == 2 and "which auvsid did not write" in err, err
        assert "--force or not" in err
    assert digest(user_data) == before
    assert leftovers(tmp_path) == []


def test_user_file_added_to_earlier_outputs_blocks_force(tmp_path, capsys):
    log = tmp_path / "log.csv"
    shutil.copy(auvsid.io.example_log_path(), log)
    out = tmp_path / "run"
    argv = ["identify", log, *IO, *FAST, "--out", out]
    assert run(argv, capsys)[0] == 0
    names = set(read_manifest(out)["files"])
    assert names == {"config.resolved.toml", "free_run.png", "metrics.json", "model.json",
                     "report.html"}
    rc, _, err = run(argv, capsys)
    assert rc == 2 and "pass --force to replace them" in err
    first = digest(out)
    rc, _, err = run([*argv, "--force"], capsys)
    assert rc == 0, err
    assert set(digest(out)) == set(first)  # the same files, replaced
    (out / "my-analysis.ipynb").write_text("{}")
    kept = digest(out)
    rc, _, err = run([*argv, "--force"], capsys)
    assert rc == 2 and "my-analysis.ipynb, which auvsid did not write" in err
    assert digest(out) == kept
    assert leftovers(tmp_path) == []


def test_out_dot_in_an_empty_working_directory_writes_in_place(tmp_path, capsys,
                                                               monkeypatch):
    """``--out .`` cannot be renamed: the outputs are staged inside it and moved in."""
    log = tmp_path / "log.csv"
    shutil.copy(auvsid.io.example_log_path(), log)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = ["identify", log, *IO, *FAST, "--out", "."]
    rc, _, err = run(argv, capsys)
    assert rc == 0, err
    assert {"model.json", "metrics.json", MANIFEST} <= {p.name for p in work.iterdir()}
    rc, _, err = run([*argv, "--force"], capsys)
    assert rc == 0, err
    assert os.getcwd() == str(work) and Path.cwd().exists()
    assert leftovers(tmp_path) == []
    assert set(digest(work)) == {MANIFEST, *read_manifest(work)["files"]}


def test_replacing_removes_only_earlier_outputs_the_manifest_names(tmp_path):
    out = tmp_path / "run"
    with atomic_output_dir(out, force=False, command="track") as tmp:
        (tmp / "snapshots").mkdir()
        (tmp / "snapshots" / "model_10.json").write_text("old")
        (tmp / "model.json").write_text("old")
    with atomic_output_dir(out, force=True, command="identify") as tmp:
        (tmp / "model.json").write_text("new")
        (tmp / "metrics.json").write_text("new")
    assert digest(out).keys() == {MANIFEST, "model.json", "metrics.json"}
    assert read_manifest(out)["command"] == "identify"
    assert leftovers(tmp_path) == []


def test_no_temporary_directory_survives_a_failure(tmp_path, monkeypatch):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError):
        with atomic_output_dir(out, force=False, command="t") as tmp:
            (tmp / "a").write_text("x")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    # in place (the working directory), the staging directory goes too
    out.mkdir()
    monkeypatch.chdir(out)
    with pytest.raises(RuntimeError):
        with atomic_output_dir(".", force=False, command="t") as tmp:
            assert tmp.parent == out
            (tmp / "a").write_text("x")
            raise RuntimeError("boom")
    assert list(out.iterdir()) == []


def test_stale_temporary_directories_of_killed_runs_are_removed(tmp_path):
    out = tmp_path / "run"
    dead = tmp_path / ".run.auvsid-tmp-999999999-abcd"  # no such pid
    dead.mkdir()
    (dead / "model.json").write_text("half")
    alien = tmp_path / ".run.auvsid-tmp-notapid"
    alien.mkdir()
    check_output_dir(out, force=False, command="t")
    assert not dead.exists() and alien.exists()


def test_a_kill_between_the_fallback_renames_gets_the_old_outputs_back(tmp_path,
                                                                        monkeypatch):
    """Without renameat2 the swap is two renames; killed between them, ``--out`` is absent
    and the old outputs wait beside it, to be put back by the next command."""
    out = tmp_path / "run"
    with atomic_output_dir(out, force=False, command="t") as tmp:
        (tmp / "a.txt").write_text("old")
    old = tmp_path / ".run.auvsid-old-999999999-abcdef"  # what the killed process left
    os.rename(out, old)
    check_output_dir(out, force=True, command="t")
    assert (out / "a.txt").read_text() == "old" and not old.exists()
    # and the fallback itself, forced: the same result as the swap
    monkeypatch.setattr("auvsid._outputs.exchange_dirs", lambda a, b: False)
    with atomic_output_dir(out, force=True, command="t") as tmp:
        (tmp / "a.txt").write_text("new")
    assert (out / "a.txt").read_text() == "new" and leftovers(tmp_path) == []


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_output_directories_get_the_users_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        for name, force in (("new", False), ("new", True)):
            with atomic_output_dir(tmp_path / name / "deeper", force=force,
                                   command="t") as tmp:
                (tmp / "f.txt").write_text("x")
    finally:
        os.umask(old)
    for d in (tmp_path / "new", tmp_path / "new" / "deeper"):
        assert d.stat().st_mode & 0o777 == 0o777 & ~mask, oct(d.stat().st_mode)
    f = tmp_path / "new" / "deeper" / "f.txt"
    assert f.stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_non_directory_out_and_a_damaged_manifest_are_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError, match="not a directory"):
        check_output_dir(tmp_path / "file", force=True, command="t")
    d = tmp_path / "d"
    d.mkdir()
    (d / MANIFEST).write_text("{not json")
    with pytest.raises(InputError, match="damaged"):
        check_output_dir(d, force=True, command="t")


# ---------------------------------------------------------------- SIGKILL at any point
WRITER = textwrap.dedent("""
    import os, sys, time
    from auvsid import _outputs
    out, gen, delay = sys.argv[1], sys.argv[2], float(sys.argv[3])
    slow_replace = os.replace
    def replace(a, b):  # slow moves: a kill lands inside an in-place commit too
        time.sleep(delay)
        slow_replace(a, b)
    _outputs.os.replace = replace
    with _outputs.atomic_output_dir(out, force=True, command="kill-test") as tmp:
        for i in range(8):
            (tmp / f"f{i}.txt").write_text(f"{gen}-{i}")
            time.sleep(delay)
        if gen == "new":
            (tmp / "only-new.txt").write_text("new")
    print("done", flush=True)
""")


def _state(out: Path) -> str:
    files = {p.relative_to(out).as_posix(): p.read_text() for p in out.rglob("*")
             if p.is_file() and p.name != MANIFEST}
    old = {f"f{i}.txt": f"old-{i}" for i in range(8)}
    new = {**{f"f{i}.txt": f"new-{i}" for i in range(8)}, "only-new.txt": "new"}
    named = set(read_manifest(out)["files"])
    if files == old and named == set(old):
        return "old"
    if files == new and named == set(new):
        return "new"
    return f"MIXED {files} manifest {sorted(named)}"


@pytest.mark.parametrize("in_place", [False, True], ids=["swap", "in-place"])
def test_sigkill_at_any_point_leaves_old_or_new_outputs(tmp_path, in_place):
    seen = set()
    for k, kill_at in enumerate([0.02, 0.1, 0.2, 0.3, 0.36, 0.4, 0.45, 0.5, 0.6, 5.0]):
        root = tmp_path / f"k{k}"
        out = root / "out"
        root.mkdir()
        cwd = out if in_place else root
        out.mkdir()
        target = "." if in_place else str(out)
        subprocess.run([sys.executable, "-c", WRITER, target, "old", "0"], cwd=cwd,
                       check=True, capture_output=True)
        assert _state(out) == "old"
        proc = subprocess.Popen([sys.executable, "-c", WRITER, target, "new", "0.03"],
                                cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        time.sleep(kill_at)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if in_place:
            recover(out)  # what the next auvsid command on this directory does first
        state = _state(out)
        assert state in ("old", "new"), (kill_at, state)
        seen.add(state)
        check_output_dir(out, force=True, command="kill-test")  # cleans what the kill left
        assert leftovers(root) == [], (kill_at, leftovers(root))
    assert seen == {"old", "new"}  # the kills landed both before and after the commit


# six real processes (~20 s): slow; the in-process kills above cover every point in-suite
@pytest.mark.slow
def test_sigkill_of_a_real_command_leaves_old_or_new_outputs(tmp_path):
    """``auvsid simulate --force`` killed at several points over its earlier outputs (the
    points are fractions of a complete run's time, so most land in the writing phase)."""
    exe = [sys.executable, "-c", "import sys; from auvsid.cli import main; sys.exit(main())"]
    out = tmp_path / "sim"

    def sim(seed):
        return [*exe, "simulate", "--duration", "20", "--seed", str(seed), "--out", str(out),
                "--force"]

    subprocess.run(sim(1), check=True, capture_output=True, timeout=120)
    old = digest(out)
    t0 = time.perf_counter()
    subprocess.run(sim(2), check=True, capture_output=True, timeout=120)
    t_full = time.perf_counter() - t0
    new = digest(out)
    assert old["log.csv"] != new["log.csv"]
    for frac in (0.6, 0.9):
        subprocess.run(sim(1), check=True, capture_output=True, timeout=120)
        assert digest(out) == old
        proc = subprocess.Popen(sim(2), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc.wait(timeout=frac * t_full)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        assert digest(out) in (old, new), frac
        check_output_dir(out, force=True, command="simulate")  # cleans what the kill left
        assert leftovers(tmp_path) == []


# ---------------------------------------------------------------- fleets and studies
@pytest.fixture()
def two_logs(tmp_path):
    src = auvsid.io.example_log_path()
    logs = [tmp_path / "logs" / "a.csv", tmp_path / "logs" / "b.csv"]
    logs[0].parent.mkdir()
    for p in logs:
        shutil.copy(src, p)
    return logs


def test_identify_many_never_writes_over_what_is_not_a_fleet(two_logs, tmp_path, capsys):
    argv = ["identify-many", *two_logs, *IO, "--method", "po-moesp", "--scheduler",
            "synchronous", "--json"]
    # the logs' own directory, and a directory of the user's
    rc, _, err = run([*argv, "--order", "4", "--out", two_logs[0].parent, "--force"], capsys)
    assert rc == 2 and "holds the input" in err
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "fleet.json").write_text("my own notes")
    (mine / "a").mkdir()
    (mine / "a" / "model.json").write_text("my own model")
    before = digest(mine)
    for force in ([], ["--force"]):
        rc, _, err = run([*argv, "--order", "4", "--out", mine, *force], capsys)
        assert rc == 2 and "which auvsid did not write" in err, err
    assert digest(mine) == before


def test_identify_many_rerun_with_other_settings_is_refused_not_skipped(two_logs, tmp_path,
                                                                        capsys):
    out = tmp_path / "fleet"
    argv = ["identify-many", *two_logs, *IO, "--method", "po-moesp", "--scheduler",
            "synchronous", "--out", out, "--json"]
    rc, stdout, err = run([*argv, "--order", "4"], capsys)
    assert rc == 0, err
    assert all(e["summary"]["model"]["order"] == 4 for e in json.loads(stdout)["logs"])
    rc, stdout, _ = run([*argv, "--order", "4"], capsys)  # same settings: resumed
    assert rc == 0 and json.loads(stdout)["n_skipped"] == 2
    rc, _, err = run([*argv, "--order", "5"], capsys)
    assert rc == 2 and "other settings" in err and "order 4 -> 5" in err, err
    rc, stdout, err = run([*argv, "--order", "5", "--force"], capsys)
    assert rc == 0, err
    res = json.loads(stdout)
    assert res["n_skipped"] == 0
    assert all(e["summary"]["model"]["order"] == 5 for e in res["logs"])
    for nm in ("a", "b"):
        assert json.loads((out / nm / "summary.json").read_text())["model"]["order"] == 5
    assert leftovers(tmp_path) == []


def test_montecarlo_force_removes_only_the_study(tmp_path, capsys):
    from auvsid.parallel.study import example_path

    study = tmp_path / "study.toml"
    shutil.copy(example_path("quick"), study)
    out = tmp_path / "mc"
    argv = ["montecarlo", study, "--scheduler", "synchronous", "--runs", "1", "--out", out]
    rc, _, err = run(argv, capsys)
    assert rc == 0, err
    (out / "my-notes.txt").write_text("keep")
    rc, _, err = run([*argv, "--force"], capsys)
    assert rc == 2 and "my-notes.txt, which auvsid did not write" in err
    assert (out / "my-notes.txt").read_text() == "keep"
    (out / "my-notes.txt").unlink()
    rc, _, err = run([*argv, "--force", "--seed", "5"], capsys)
    assert rc == 0, err
    assert json.loads((out / "study.json").read_text())["seed"] == 5
    # the study file's own directory is refused
    rc, _, err = run(["montecarlo", study, "--scheduler", "synchronous", "--out", tmp_path,
                      "--force"], capsys)
    assert rc == 2 and "holds the input" in err
    assert study.exists()
