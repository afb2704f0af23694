"""The compiled-kernel cache is keyed by the source the kernels depend on (auvsid._numba)."""

from __future__ import annotations

from pathlib import Path

import pytest

from auvsid import _numba


def _package(tmp_path: Path) -> Path:
    root = tmp_path / "auvsid"
    (root / "sim").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "sim" / "__init__.py").write_text("")
    (root / "sim" / "layout.py").write_text("A_T = 2\n")            # constants, no kernel
    (root / "sim" / "dynamics.py").write_text(
        "from auvsid._numba import njit\nfrom auvsid.sim.layout import A_T\n\n"
        "@njit\ndef f(p):\n    return p[A_T]\n")
    (root / "_numba.py").write_text("def njit(f):\n    return f\n")
    (root / "cli.py").write_text("HELP = 'text'\n")                 # nothing compiled uses it
    return root


def test_fingerprint_follows_the_kernels_and_what_they_import(tmp_path):
    root = _package(tmp_path)
    f0 = _numba.source_fingerprint(root)
    assert len(f0) == 16 and _numba.source_fingerprint(root) == f0
    (root / "cli.py").write_text("HELP = 'other text'\n")
    assert _numba.source_fingerprint(root) == f0          # an unrelated file: same cache
    (root / "sim" / "layout.py").write_text("A_T = 3\n")    # a constant frozen into f
    f1 = _numba.source_fingerprint(root)
    assert f1 != f0
    (root / "sim" / "dynamics.py").write_text(
        (root / "sim" / "dynamics.py").read_text() + "\n# a comment\n")
    assert _numba.source_fingerprint(root) not in (f0, f1)
    files = {p.relative_to(root).as_posix() for p in _numba._kernel_sources(root)}
    assert files == {"_numba.py", "sim/dynamics.py", "sim/layout.py"}


def test_cache_dir_roots(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "nc"))
    assert _numba.cache_dir("0123456789abcdef") == tmp_path / "nc" / "auvsid-0123456789abcdef"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    want = tmp_path / "xdg" / "auvsid" / "numba" / f"auvsid-{'f' * 16}"
    assert _numba.cache_dir("f" * 16) == want


@pytest.mark.skipif(not _numba.HAVE_NUMBA, reason="numba not installed")
def test_compiled_kernels_use_the_fingerprinted_cache():
    import numpy as np

    from auvsid.kernels.basis import trig_channel

    out = np.zeros(2)
    trig_channel(0.5, -1.0, 1.0, 1, False, out, 0)   # compiles (or loads) a kernel
    import numba

    assert numba.config.CACHE_DIR == str(_numba.cache_dir())
    assert _numba.source_fingerprint() in numba.config.CACHE_DIR
