"""The package's layers hold: the import-linter contracts of pyproject.toml pass, and the
identification layer loads neither the simulator nor the autopilots nor the missions."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

# import-linter comes with the dev extra (make install); without it this module fails, it
# does not skip: the layers are an acceptance check of `make test`
import importlinter  # noqa: F401
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint(config: Path) -> tuple[int, str]:
    """Run import-linter on ``config`` in a fresh interpreter; (exit code, report)."""
    code = ("import sys\nfrom importlinter import cli\n"
            "sys.exit(cli.lint_imports(config_filenames=(sys.argv[1],), no_cache=True, "
            "no_logo=True))")
    out = subprocess.run([sys.executable, "-c", code, str(config)], capture_output=True,
                         text=True, cwd=ROOT, timeout=300)
    return out.returncode, out.stdout + out.stderr


def test_import_contracts_are_kept():
    code, report = _lint(ROOT / "pyproject.toml")
    assert code == 0, "lint-imports found a broken contract:\n" + report[-4000:]


def test_a_broken_layer_is_caught(tmp_path):
    # the same contracts with two layers swapped (sim above missions) must fail: the check is
    # not vacuous
    text = (ROOT / "pyproject.toml").read_text()
    swapped = text.replace('"missions | navigation | calibrate",\n    "sim | control | guidance",',
                           '"sim | control | guidance",\n    "missions | navigation | calibrate",')
    assert swapped != text, "the layers of pyproject.toml changed; update this test"
    cfg = tmp_path / "pyproject.toml"
    cfg.write_text(swapped)
    code, report = _lint(cfg)
    assert code != 0 and "auvsid.missions" in report


def _loaded_after(statement: str) -> list[str]:
    code = (f"import sys, json\n{statement}\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('auvsid'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_identify_loads_no_simulator():
    loaded = _loaded_after("import auvsid.identify")
    above = [m for m in loaded if m.split(".")[1:2] and m.split(".")[1] in
             ("sim", "control", "guidance", "missions", "experiments", "auv", "platform",
              "parallel", "cli")]
    assert "auvsid.identify.auto" in loaded
    assert above == [], f"import auvsid.identify loaded {above}"


def test_identify_imports_no_numba_or_matplotlib():
    code = ("import sys, auvsid.identify\n"
            "print([m for m in ('numba', 'matplotlib') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_subpackages_are_attributes_of_the_package():
    code = ("import auvsid, sys\n"
            "assert 'auvsid.io' not in sys.modules\n"
            "print(auvsid.io.read_log.__name__, auvsid.sim.Simulator.__name__,\n"
            "      callable(auvsid.identify), 'auvsid.sim' in dir(auvsid) or 'sim' in dir(auvsid))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.split() == ["read_log", "Simulator", "True", "True"]
    import auvsid

    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        auvsid.nonexistent  # noqa: B018


def test_the_auv_strategy_is_listed_not_imported():
    from auvsid.identify import auto

    assert "auvsid.auv.select:auv_strategy" in auto.STRATEGIES
    loaded = _loaded_after("import auvsid.identify.auto")
    assert "auvsid.auv" not in loaded and "auvsid.auv.select" not in loaded
    fns = auto.resolve_strategies()
    from auvsid.auv.select import auv_strategy

    assert auv_strategy in fns
    with pytest.raises(TypeError, match="module:function"):
        auto.register_strategy("not a name")


def test_moved_record_generator_is_reachable_with_a_deprecation_warning():
    import auvsid.auv
    from auvsid.experiments import records

    with pytest.warns(DeprecationWarning, match="moved to auvsid.experiments.records"):
        fn = auvsid.auv.remus_record
    assert fn is records.remus_record
    with pytest.raises(AttributeError, match="no attribute 'AUVRecord'"):
        auvsid.auv.AUVRecord  # noqa: B018
