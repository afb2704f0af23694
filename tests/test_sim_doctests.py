"""The examples in the docstrings of auvsid.sim run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["auvsid.sim", "auvsid.sim.params", "auvsid.sim.simulator", "auvsid.sim.noise",
           "auvsid.sim.layout", "auvsid.sim.record",
           "auvsid.sim.current", "auvsid.sim.log"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0
    if name != "auvsid.sim.noise":
        assert res.attempted > 0
