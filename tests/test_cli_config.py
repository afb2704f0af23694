"""TOML configuration of the CLI: the writer reads back equal, defaults <- file <- flags,
atomic run directories (``docs/conventions.md``)."""

from __future__ import annotations

import math
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auvsid._validation import InputError
from auvsid.cli.config import (
    atomic_out_dir,
    dumps_toml,
    load_config,
    parse_list,
    parse_range,
    parse_units,
    resolve,
    write_toml,
)

# ---------------------------------------------------------------- writer round trip
_keys = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1,
                max_size=8)
_scalars = (st.booleans() | st.integers(-2**63, 2**63 - 1)
            | st.floats(allow_nan=False) | st.text(
                st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12))
_values = _scalars | st.lists(_scalars, max_size=4)
_tables = st.recursive(st.dictionaries(_keys, _values, max_size=4),
                       lambda inner: st.dictionaries(_keys, _values | inner, max_size=4),
                       max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(_tables)
def test_toml_writer_reads_back_equal(data):
    assert tomllib.loads(dumps_toml(data)) == data


def test_toml_writer_special_values_and_none(tmp_path):
    data = {"a": {"x": math.inf, "y": -math.inf, "z": None, "s": 'quote " back\\ \n tab\t',
                  "nested": {"deep": [1, 2.5, "three", True]}},
            "key with space": 1}
    path = write_toml(tmp_path / "c.toml", data, header="two\nlines")
    text = path.read_text()
    assert text.startswith("# two\n# lines\n")
    back = load_config(path)
    assert back["a"]["x"] == math.inf and back["a"]["y"] == -math.inf
    assert "z" not in back["a"]  # None is a comment: absent when read back
    assert back["a"]["s"] == data["a"]["s"]
    assert back["a"]["nested"] == {"deep": [1, 2.5, "three", True]}
    assert back["key with space"] == 1
    # a key that a line-anchored pattern would take for bare (regression: '0\n')
    assert tomllib.loads(dumps_toml({"0\n": False, "a.b": 1})) == {"0\n": False, "a.b": 1}
    assert math.isnan(tomllib.loads(dumps_toml({"n": math.nan}))["n"])


def test_toml_writer_refuses_unknown_types():
    with pytest.raises(TypeError, match="cannot write"):
        dumps_toml({"a": object()})


# ---------------------------------------------------------------- resolution
DEFAULTS = {"data": {"inputs": None, "dt": None, "gaps": "refuse"},
            "identify": {"method": None, "train": 0.6, "order": None}}


def test_flags_override_file_override_defaults():
    file_cfg = {"data": {"inputs": ["a"], "gaps": "split"},
                "identify": {"train": 0.5, "method": "eiv"}, "track": {"ignored": 1}}
    flags = {"data": {"inputs": ["b", "c"], "dt": None}, "identify": {"train": 0.75}}
    cfg = resolve(DEFAULTS, file_cfg, flags)
    assert cfg == {"data": {"inputs": ["b", "c"], "dt": None, "gaps": "split"},
                   "identify": {"method": "eiv", "train": 0.75, "order": None}}


def test_resolve_rejects_unknown_keys_and_wrong_types():
    with pytest.raises(InputError, match=r"\[identify\]: unknown key\(s\) trian"):
        resolve(DEFAULTS, {"identify": {"trian": 0.5}}, {})
    with pytest.raises(InputError, match=r"train = 'x': expected a float"):
        resolve(DEFAULTS, {"identify": {"train": "x"}}, {})
    with pytest.raises(InputError, match="must be a table"):
        resolve(DEFAULTS, {"identify": 3}, {})
    # an int is a valid float
    assert resolve(DEFAULTS, {"identify": {"train": 1}}, {})["identify"]["train"] == 1


def test_load_config_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[data\ninputs = 1\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(bad)


def test_parsers():
    assert parse_list(" a, b ,c", "--inputs") == ["a", "b", "c"]
    assert parse_list(None, "--inputs") is None
    with pytest.raises(InputError, match="named twice"):
        parse_list("a,a", "--inputs")
    with pytest.raises(InputError, match="empty channel"):
        parse_list("a,,b", "--inputs")
    with pytest.raises(InputError, match="comma-separated"):
        parse_list([1, 2], "inputs")
    assert parse_units("a=deg,b=rpm") == {"a": "deg", "b": "rpm"}
    with pytest.raises(InputError, match="CHANNEL=UNIT"):
        parse_units("a:deg")
    assert parse_range("1,2.5") == [1.0, 2.5]
    with pytest.raises(InputError, match="T0 < T1"):
        parse_range([3, 1])


# ---------------------------------------------------------------- atomic output directory
def test_atomic_out_dir_leaves_nothing_on_failure(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError):
        with atomic_out_dir(out, force=False) as tmp:
            (tmp / "model.json").write_text("{}")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_atomic_out_dir_keeps_old_results_until_success(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(FileExistsError, match="old.txt, which auvsid did not write"):
        with atomic_out_dir(out, force=True):
            pass
    (out / "old.txt").unlink()
    with atomic_out_dir(out, force=False) as tmp:
        (tmp / "old.txt").write_text("old")
    with pytest.raises(FileExistsError, match="not empty .* pass --force"):
        with atomic_out_dir(out, force=False):
            pass
    with pytest.raises(RuntimeError):
        with atomic_out_dir(out, force=True) as tmp:
            (tmp / "new.txt").write_text("new")
            raise RuntimeError("boom")
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert sorted(p.name for p in out.iterdir()) == [".auvsid-manifest.json", "old.txt"]
    with atomic_out_dir(out, force=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert sorted(p.name for p in out.iterdir()) == [".auvsid-manifest.json", "new.txt"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError, match="not a directory"):
        with atomic_out_dir(tmp_path / "file", force=True):
            pass
