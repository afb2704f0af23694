"""Every model file written by release 0.1.0 loads and reproduces that release's outputs.

The fixtures in ``tests/fixtures/models/v0_1_0`` were written by the 0.1.0 code
(``tests/fixtures/models/make_fixtures.py`` says how): one JSON of every model kind it could
write, and an ``.npz`` of what that code computed from it — the free run from rest, a
k-step prediction and the separated nonlinearity curves. The current code must give the same
numbers to 1e-10 relative (of each array's scale), and re-save the model in the current
versioned format so that it loads again to the same numbers.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import auvsid
from auvsid.model import load_model, model_from_dict

FIXTURES = Path(__file__).parent / "fixtures" / "models" / "v0_1_0"
META = json.loads((FIXTURES / "README.json").read_text())
NAMES = sorted(p.stem for p in FIXTURES.glob("*.json") if p.stem != "README")
RTOL = 1e-10


def _close(got, want, what):
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, f"{what}: shape {got.shape} != {want.shape}"
    assert np.array_equal(np.isnan(got), np.isnan(want)), f"{what}: NaN pattern differs"
    ok = ~np.isnan(want)
    scale = max(float(np.abs(want[ok]).max(initial=0.0)), 1e-300)
    err = float(np.abs(got[ok] - want[ok]).max(initial=0.0))
    assert err <= RTOL * scale, f"{what}: max error {err:.3g} > {RTOL:g} x {scale:.3g}"


def _outputs(model, ref):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = {"y_sim": model.simulate(ref["u_sim"]),
               "y_pred": model.predict(ref["u_pred"], ref["y_meas"], steps=META["k_steps"])}
        for part, entries in model.nonlinearities(META["n_grid"]).items():
            for j, c in enumerate(entries):
                out[f"curve_{part}_{j}"] = c["curve"]
    return out


def test_every_model_kind_has_a_fixture():
    assert len(NAMES) == 13
    kinds = {json.loads((FIXTURES / f"{n}.json").read_text())["type"] for n in NAMES}
    assert kinds == {"HammersteinModel", "AUVLiftedModel"}


@pytest.mark.parametrize("name", NAMES)
def test_release_0_1_0_file_reproduces_its_outputs(name):
    ref = np.load(FIXTURES / f"{name}.npz")
    model = load_model(FIXTURES / f"{name}.json")
    assert type(model).__name__ == json.loads((FIXTURES / f"{name}.json").read_text())["type"]
    out = _outputs(model, ref)
    want = {k for k in ref.files if k.startswith(("y_", "curve_")) and k != "y_meas"}
    assert set(out) == want
    for key in sorted(want):
        _close(out[key], ref[key], f"{name}:{key}")


@pytest.mark.parametrize("name", NAMES)
def test_release_0_1_0_file_resaves_in_the_current_format(name, tmp_path):
    ref = np.load(FIXTURES / f"{name}.npz")
    model = load_model(FIXTURES / f"{name}.json")
    d = model.to_dict()
    assert d["format_version"] == auvsid.model.FORMAT_VERSION
    model.save(tmp_path / "m.json")
    again = load_model(tmp_path / "m.json")
    assert again.to_dict() == {**d, "library_version": again.to_dict()["library_version"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        y_sim = again.simulate(ref["u_sim"])
    _close(y_sim, ref["y_sim"], f"{name}:resaved y_sim")
    assert type(model_from_dict(d)) is type(model)
