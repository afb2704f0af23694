"""``identify`` honours every option it is given, on every path, or refuses it in one line.

On AUV-shaped data the automatic path is the AUV-aware lifted model, which has no state
order, horizon, seed-model harmonics, literal bases or stability constraint: an option of the
subspace family given there selects the generic search, which uses it (and records it).
"""

from __future__ import annotations

import tomllib
import warnings

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.auv.select import subspace_options_given
from auvsid.experiments.records import remus_record
from auvsid.identify import identify
from auvsid.identify.auto import selection_summary


@pytest.fixture(scope="module")
def auv_data():
    rec = remus_record(seed=4, duration=400.0)   # 4000 samples at 10 Hz, AUV-shaped
    return rec.u, rec.y, rec.dt


def _identify(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return identify(*args, **kw)


def test_order_and_horizon_are_used_on_auv_data(auv_data):
    u, y, dt = auv_data
    m = _identify(u, y, dt=dt, order=4, horizon=8)
    assert type(m).__name__ == "HammersteinModel"
    assert m.n_states == 4
    s = selection_summary(m)
    assert s["searched"] and s["order"] == 4 and s["horizon"] == 8
    # every candidate of the search had the order given
    assert {c["order"] for c in m.provenance["selection"]["candidates"]} == {4}
    # state regression has no horizon: left out of the search, and said so
    assert "regression" not in {c["method"] for c in m.provenance["selection"]["candidates"]}
    assert "regression left out: it does not take horizon" in m.provenance["selection"]["reason"]


def test_stable_and_seed_literal_are_used_on_auv_data(auv_data):
    u, y, dt = auv_data
    m = _identify(u, y, dt=dt, method="po-moesp", stable=True, seed_literal=True,
                  harmonics=2, feedback_harmonics=2)
    assert type(m).__name__ == "HammersteinModel"
    assert np.all(np.abs(m.eigenvalues()) < 1.0)
    s = selection_summary(m)
    assert s["stable"] is True and s["seed_literal"] is True and s["method"] == "po-moesp"
    assert s["harmonics"] == 2 and s["feedback_harmonics"] == 2


def test_fully_specified_call_records_what_it_used():
    rng = np.random.default_rng(0)
    u = rng.standard_normal((500, 1))
    y = np.zeros((500, 1))
    for k in range(499):
        y[k + 1] = 0.7 * y[k] + u[k]
    m = identify(u, y, method="po-moesp", order=1, horizon=5, stable=True)
    sel = m.provenance["selection"]
    assert sel["searched"] is False and sel["method"] == "po-moesp" and sel["order"] == 1
    assert sel["options"]["horizon"] == 5 and sel["options"]["stable"] is True
    # the option changes the estimate: stable=True uses the stability-constrained A, which
    # differs from the exact one that stable=False recovers on these noise-free data
    exact = identify(u, y, method="po-moesp", order=1, horizon=5)
    assert np.allclose(exact.eigenvalues().real, 0.7, atol=1e-9)
    assert abs(m.eigenvalues()[0]) < 1.0
    assert abs(m.eigenvalues()[0] - 0.7) > 1e-3


def test_an_option_the_method_does_not_take_is_refused():
    rng = np.random.default_rng(1)
    u, y = rng.standard_normal((300, 1)), rng.standard_normal((300, 1))
    with pytest.raises(ValueError, match="method 'regression' does not take horizon"):
        identify(u, y, method="regression", horizon=5)
    with pytest.raises(ValueError, match="does not take not_an_option"):
        identify(u, y, method="po-moesp", not_an_option=3)
    with pytest.raises(ValueError, match="no method takes every option given"):
        identify(u, y, not_an_option=3)


def test_auv_strategy_declines_exactly_on_subspace_options():
    free = {"method": None, "order": None, "horizon": None, "harmonics": "auto",
            "feedback_harmonics": "auto", "seed_literal": False, "stable": False,
            "u_names": ["a", "b", "c"]}
    assert subspace_options_given(free) == []
    for name, value in [("method", "eiv"), ("order", 4), ("horizon", 8), ("harmonics", None),
                        ("harmonics", 3), ("feedback_harmonics", None), ("seed_literal", True),
                        ("stable", True), ("past", 10), ("stable", 1)]:
        assert subspace_options_given({**free, name: value}) == [name], (name, value)


def test_cli_config_records_the_options_used(tmp_path):
    from typer.testing import CliRunner

    import auvsid.io
    from auvsid.cli import app

    log = auvsid.io.example_log_path()
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["identify", str(log), "--inputs",
                                   "n_cmd,delta_r_cmd,delta_s_cmd", "--outputs", "u,v,w,p,q,r",
                                   "--order", "4", "--horizon", "8", "--out", str(out)])
    assert res.exit_code == 0, res.output
    cfg = tomllib.loads((out / "config.resolved.toml").read_text())
    assert cfg["identify"]["order"] == 4 and cfg["identify"]["horizon"] == 8
    assert cfg["chosen"]["model"] == "HammersteinModel"
    assert cfg["chosen"]["order"] == 4 and cfg["chosen"]["horizon"] == 8
    from auvsid.model import load_model

    assert load_model(out / "model.json").n_states == 4


def test_channel_names_do_not_lift_the_dt_requirement_on_auv_data(auv_data):
    """Names are options the AUV-aware model takes, so giving them still lets it be chosen:
    dt must still be given (identify's dt rule and the strategy's rule are one function)."""
    u, y, _ = auv_data
    with pytest.raises(InputError, match="dt is required on AUV data"):
        identify(u, y, u_names=["n", "dr", "ds"])
