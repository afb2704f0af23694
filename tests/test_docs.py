"""The documentation runs: every docstring example in the package and every Python block
of the README execute and give what they show.

README blocks state what a ``print(...)`` line prints in that line's trailing comment: every
number in the comment must be what the line printed, to the digits shown (``~`` in the
comment: within one unit of the last digit shown).  When the comment holds as many numbers
as the line printed, they are compared in order; otherwise each must be among those
printed.  A comment without numbers is a description and is not checked.
"""

from __future__ import annotations

import builtins
import doctest
import importlib
import io
import pkgutil
import re
import sys
import tokenize
from pathlib import Path

import pytest

import auvsid

ROOT = Path(__file__).resolve().parents[1]
# the CLI modules are exercised by their own tests; their docstrings are --help texts
SKIP = ("auvsid.cli",)


def _modules() -> list[str]:
    names = ["auvsid"]
    for info in pkgutil.walk_packages(auvsid.__path__, prefix="auvsid."):
        if not info.name.startswith(SKIP):
            names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize("module", _modules())
def test_docstring_examples(module):
    mod = importlib.import_module(module)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples failed in {module}"


def _readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


_NUMBER = re.compile(r"[-−]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _shown_outputs(code: str) -> dict[int, str]:
    """Line number -> trailing comment, for the lines of ``code`` that call ``print``."""
    out = {}
    for tok in tokenize.generate_tokens(io.StringIO(code).readline):
        if tok.type == tokenize.COMMENT:
            line = tok.line
            if re.match(r"\s*print\(", line):
                out[tok.start[0]] = tok.string
    return out


def _numbers(text: str) -> list[tuple[float, int]]:
    """(value, decimals shown) of each number in ``text``."""
    found = []
    for m in _NUMBER.finditer(text):
        s = m.group().replace("−", "-")
        decimals = len(s.split(".")[1]) if "." in s and "e" not in s.lower() else 0
        found.append((float(s), decimals))
    return found


def check_printed(comment: str, printed: str) -> str | None:
    """None when ``printed`` shows the numbers of ``comment`` (see the module docstring),
    else what differs.

    >>> check_printed("# fits ~99 97", "[99.4 96.2]"), check_printed("# 0.85", "0.854 x")
    (None, None)
    >>> check_printed("# 0.86", "0.854")
    '0.86 not printed (printed: 0.854)'
    """
    shown = _numbers(comment)
    if not shown:
        return None
    approx = "~" in comment
    got = [v for v, _ in _numbers(printed)]

    def same(s, d, p):
        unit = 10.0 ** -d
        return abs(p - s) <= unit * (1.0 + 1e-9) if approx else abs(round(p, d) - s) < unit / 2

    if len(got) == len(shown):
        bad = [f"{s:.{d}f} != {p}" for (s, d), p in zip(shown, got, strict=True)
               if not same(s, d, p)]
        return "; ".join(bad) or None
    missing = [f"{s:.{d}f}" for s, d in shown if not any(same(s, d, p) for p in got)]
    return (f"{', '.join(missing)} not printed (printed: {printed.strip()[:300]})"
            if missing else None)


@pytest.mark.parametrize("index", range(len(_readme_blocks())))
def test_readme_python_blocks_run(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples write files relative to the working directory
    code = _readme_blocks()[index]
    name = f"README.md block {index}"
    printed: dict[int, list[str]] = {}

    def recording_print(*args, sep=" ", end="\n", file=None, flush=False):
        frame = sys._getframe(1)
        if frame.f_code.co_filename == name and file is None:
            printed.setdefault(frame.f_lineno, []).append(sep.join(map(str, args)) + end)
        builtins.print(*args, sep=sep, end=end, file=file, flush=flush)

    exec(compile(code, name, "exec"), {"__name__": "__readme__", "print": recording_print})
    for line, comment in _shown_outputs(code).items():
        if not _numbers(comment):
            continue
        assert line in printed, f"{name}, line {line}: the print never ran"
        diff = check_printed(comment, "".join(printed[line]))
        assert diff is None, f"{name}, line {line}: README shows {comment!r}; {diff}"


def test_the_printed_output_check_can_fail():
    assert check_printed("# u v w: ~99 97 93", "[99.4 96.2 93.9]") is None
    assert check_printed("# |λ| = 0.854 before, 0.949 after", "1 [0.854]\n2 [0.9494]") is None
    assert check_printed("# 0.854", "[0.856]") == "0.854 != 0.856"
    assert check_printed("# ~99 97", "[99.4 95.8]") == "97 != 95.8"
    assert "0.949 not printed" in check_printed("# 0.854, 0.949", "[0.854] [0.95] [1.0]")
    assert check_printed("# what was tried, and why", "anything 12") is None
