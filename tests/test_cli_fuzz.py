"""A CLI fuzz suite generated over every command and option of the ``auvsid`` app.

The cases are built by introspecting the app (its registered commands, the parser's option
names, the Python types of the command functions), not listed by hand, so a new option is
fuzzed the day it is added.  For every option: a typo of its name, and by type a value of
the wrong type, an empty value, NaN, a negative and a huge value (flags: a value given to
a flag); for every command: an unknown command and a surplus argument.  Every case must
answer with exit status 2, nothing on stdout and exactly one line ``auvsid: error: ...`` on
stderr in under 5 s, never a traceback.  Each case starts from a valid invocation (a real
log, model and study in the working directory), so a value the command wrongly accepted
would run the command (and fail the exit-status and time checks) rather than fail for an
unrelated reason.

Most cases run in-process through :func:`auvsid.cli.main` (the console script's entry
point); a few run the installed ``auvsid`` script in a subprocess.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import typing
from pathlib import Path

import pytest

import auvsid
from auvsid.cli import app, main

IO = ["--inputs", "n_cmd,delta_r_cmd,delta_s_cmd", "--outputs", "u,v,w,p,q,r"]
HUGE_INT = "1" + "0" * 30

#: a valid invocation of each command (placeholders LOG, MODEL, STUDY, OUT)
BASE = {
    "simulate": ["--out", "OUT"],
    "reproduce": ["--quick", "--out", "OUT"],
    "inspect": ["LOG"],
    "identify": ["LOG", *IO, "--out", "OUT"],
    "validate": ["MODEL", "LOG", "--out", "OUT"],
    "track": ["LOG", *IO, "--out", "OUT"],
    "montecarlo": ["STUDY", "--scheduler", "synchronous", "--out", "OUT"],
    "identify-many": ["LOG", *IO, "--scheduler", "synchronous", "--out", "OUT"],
    "platform serve": ["--dry-run"],
    "calibrate": ["LOG", "--vehicle", "remus100-fossen", "--free", "damping.linear[5]",
                  "--out", "OUT"],
}
#: (command, option) pairs where a value is a legitimate choice, not an error
LEGIT = {("*", "--out", "@@bogus@@")}  # a new directory of that name is a valid --out


def _commands():
    """(command words, callback) of every command of the app, sub-apps included."""
    out = [((c.name,), c.callback) for c in app.registered_commands]
    for g in app.registered_groups:
        out += [((g.name, c.name), c.callback) for c in g.typer_instance.registered_commands]
    return out


def _parser_params(words):
    """The parser's parameters of a command: name -> (opts, is option, is flag)."""
    from typer.main import get_command

    cmd = get_command(app)
    for w in words:
        cmd = cmd.commands[w]
    return {p.name: (list(p.opts), p.param_type_name == "option",
                     bool(getattr(p, "is_flag", False))) for p in cmd.params}


def _kind(hint) -> str:
    if typing.get_origin(hint) is typing.Annotated:
        hint = typing.get_args(hint)[0]
    if typing.get_origin(hint) in (list, tuple):
        return "list"
    if typing.get_origin(hint) is typing.Union:
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    return {int: "int", float: "float", bool: "bool", str: "str", Path: "path"}.get(hint, "str")


VALUES = {
    "int": ["abc", "", "2.5", "nan", "-7", HUGE_INT],
    "float": ["abc", "", "nan", "-1", "1e300", "inf"],
    "str": ["", "@@bogus@@"],
    "list": ["", "@@bogus@@"],
    "path": ["", "@@bogus@@"],
}


def _typo(opt: str, taken: set) -> str:
    for cand in (opt[:-1], opt + "x", opt[:2] + opt[3:], opt.replace("-", "_")):
        if cand not in taken and cand.startswith("--") and len(cand) > 2:
            return cand
    return opt + "-zz"


def generate_cases() -> list[tuple[str, list[str]]]:
    """(id, argv) of every fuzz case."""
    cases = [("unknown-command", ["identifyy"]), ("unknown-command-2", ["@@bogus@@"]),
             ("unknown-subcommand", ["platform", "servee"]),
             ("unknown-root-option", ["--verbose", "identify"])]
    for words, callback in _commands():
        name = " ".join(words)
        base = BASE[name]
        params = _parser_params(words)
        hints = typing.get_type_hints(callback, include_extras=True)
        taken = {o for opts, _, _ in params.values() for o in opts}
        cases.append((f"{name}:surplus-argument", [*words, *base, "surplus-1", "surplus-2"]))
        for pname, (opts, is_option, is_flag) in params.items():
            if pname == "help" or not opts:
                continue
            kind = _kind(hints.get(pname, str))
            if not is_option:  # a positional argument: replace its placeholder
                slot = {"log": "LOG", "model_path": "MODEL", "config": "STUDY",
                        "logs": "LOG"}[pname]
                for v in VALUES["path"]:
                    argv = [v if a == slot else a for a in base]
                    cases.append((f"{name}:{pname}={v!r}", [*words, *argv]))
                continue
            opt = opts[-1] if opts[-1].startswith("--") else opts[0]
            cases.append((f"{name}:{opt}:typo", [*words, *base, _typo(opt, taken), "1"]))
            if is_flag or kind == "bool":
                cases.append((f"{name}:{opt}=value", [*words, *base, f"{opt}=maybe"]))
                continue
            for v in VALUES[kind]:
                if ("*", opt, v) in LEGIT or (name, opt, v) in LEGIT:
                    continue
                # the fuzzed option replaces the base's own value of it
                argv, i = list(base), 0
                while i < len(argv):
                    if argv[i] == opt:
                        del argv[i:i + 2]
                    else:
                        i += 1
                cases.append((f"{name}:{opt}={v!r}", [*words, *argv, f"{opt}={v}"]))
    return cases


CASES = generate_cases()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A working directory holding a log, a model identified from it and a study file."""
    d = tmp_path_factory.mktemp("fuzz")
    log = d / "log.csv"
    shutil.copy(auvsid.io.example_log_path(), log)
    data = auvsid.io.read_log(log, IO[1].split(","), IO[3].split(","))
    model = auvsid.identify(data.u[:3000], data.y[:3000], dt=data.dt, method="regression",
                            order=6)
    model.u_names, model.y_names = list(data.u_names), list(data.y_names)
    model.save(d / "model.json")
    from auvsid.parallel.study import example_path

    shutil.copy(example_path("quick"), d / "study.toml")
    return d


def _fill(argv, d: Path):
    sub = {"LOG": str(d / "log.csv"), "MODEL": str(d / "model.json"),
           "STUDY": str(d / "study.toml"), "OUT": str(d / "out")}
    return [sub.get(a, a) for a in argv]


def test_the_suite_covers_every_command_and_option():
    names = {c.split(":")[0] for c, _ in CASES}
    assert names >= set(BASE) | {"unknown-command"}
    for words, _ in _commands():
        for pname, (opts, is_option, _) in _parser_params(words).items():
            if pname != "help" and is_option:
                assert any(c.startswith(f"{' '.join(words)}:{opts[-1]}") for c, _ in CASES), \
                    (words, opts)
    assert len(CASES) > 300


@pytest.mark.parametrize("case_id, argv", CASES, ids=[c for c, _ in CASES])
def test_fuzz_case_is_one_line_exit_2(case_id, argv, workdir, capsys, monkeypatch):
    monkeypatch.chdir(workdir)  # --out "" is the working directory, which holds the inputs
    before = sorted(p.name for p in workdir.iterdir())
    capsys.readouterr()
    t0 = time.perf_counter()
    try:
        rc = main(_fill(argv, workdir))
    finally:  # a case that wrongly wrote must not change what the next case sees
        wall = time.perf_counter() - t0
        after = sorted(p.name for p in workdir.iterdir())
        for name in set(after) - set(before):
            p = workdir / name
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    cap = capsys.readouterr()
    assert rc == 2, (case_id, rc, cap.err[-2000:])
    assert cap.out == "", (case_id, cap.out[:500])
    assert cap.err.startswith("auvsid: error: ") and cap.err.count("\n") == 1, \
        (case_id, cap.err[:2000])
    assert "Traceback" not in cap.err
    assert wall < 5.0, (case_id, wall)
    assert after == before, case_id  # nothing written


@pytest.mark.parametrize("argv", [
    ["identify", "LOG", *IO, "--train", "abc", "--out", "OUT"],
    ["identify", "LOG", *IO, "--order", "2.5", "--out", "OUT"],
    ["identify", "LOG", *IO, "--bogus-flag", "--out", "OUT"],
    ["nosuchcommand"],
    ["platform", "serve", "--port", "abc"],
    ["simulate", "--duration", "1e9", "--out", "OUT"],
], ids=["train-abc", "order-2.5", "unknown-flag", "unknown-command", "port-abc", "duration"])
def test_installed_entry_point_answers_in_one_line(argv, workdir):
    """The console script a fresh install puts on PATH (the venv's bin/auvsid)."""
    exe = Path(sys.executable).with_name("auvsid")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "auvsid"]
    t0 = time.perf_counter()
    res = subprocess.run([*cmd, *_fill(argv, workdir)], capture_output=True, text=True,
                         timeout=60, cwd=workdir)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("auvsid: error: ") and res.stderr.count("\n") == 1, res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert time.perf_counter() - t0 < 30  # includes the interpreter's start-up


def test_bare_command_group_shows_help_not_an_error(capsys):
    assert main([]) == 0
    assert "identify" in capsys.readouterr().out
