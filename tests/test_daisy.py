"""Measured data: DaISy CD-player arm and flexible robot arm under the protocol of
``docs/benchmarks.md`` -- first 2/3 to identify, last 1/3 to validate, means of the estimation part
removed (the model offsets), horizon s = 20, validation fit (NRMSE %, mean over outputs) from
the least-squares initial state (MATLAB ``compare``).  Targets: at least the best peer numbers
there, 71.1 % (CD player, SIPPY MOESP n = 2) and 97.5 % (robot arm, SIPPY N4SID/CVA/PARSIM-K
n = 10); and no unstable model without an explicit warning.

Data are read from ``/work/shared/datasets`` (never copied into the repository); the tests are
skipped where the folder is absent.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from auvsid.identify import EIVMOESP, MOESP, PBSID, identify
from auvsid.metrics import fit_percent
from auvsid.model import StabilityWarning

ROOT = Path(__file__).resolve().parents[2] / "shared" / "datasets"
if not ROOT.is_dir():  # the main checkout lives at /work/main, the data at /work/shared
    ROOT = Path("/work/shared/datasets")
SETS = {
    "cd_player_arm": ("CD_player_arm.dat", 2, 71.1),
    "robot_arm": ("robot_arm.dat", 1, 97.5),
}


def _load(name):
    fname, m, _ = SETS[name]
    path = ROOT / name / fname
    if not path.is_file():
        pytest.skip(f"DaISy data set {path} not available")
    d = np.loadtxt(path)
    u, y = d[:, :m], d[:, m:]
    n_est = 2 * u.shape[0] // 3
    return u[:n_est], y[:n_est], u[n_est:], y[n_est:]


def _validation_fit(model, u_val, y_val):
    x0 = model.estimate_x0(u_val, y_val)  # least-squares initial state (MATLAB compare)
    return float(np.mean(fit_percent(y_val, model.simulate(u_val, x0=x0))))


@pytest.mark.parametrize("name, est, measured", [
    ("cd_player_arm", MOESP(order=4, horizon=20), 76.9),
    ("robot_arm", PBSID(order=10, horizon=20), 97.59),
])
def test_daisy_fit_at_least_best_peer(name, est, measured):
    u, y, uv, yv = _load(name)
    model = est.fit(u, y).model_
    assert model.is_stable
    fit = _validation_fit(model, uv, yv)
    assert fit >= SETS[name][2]
    assert fit == pytest.approx(measured, abs=0.05)


@pytest.mark.parametrize("name, measured", [("cd_player_arm", 75.1), ("robot_arm", 97.59)])
def test_daisy_automatic_identify(name, measured):
    # identify() with no options: its own 75/25 split inside the estimation part only
    u, y, uv, yv = _load(name)
    model = identify(u, y)
    sel = model.provenance["selection"]
    assert sel["searched"] and sel["reason"]
    fit = _validation_fit(model, uv, yv)
    assert fit >= SETS[name][2]
    assert fit == pytest.approx(measured, abs=0.05)


@pytest.mark.parametrize("name", sorted(SETS))
def test_no_unstable_model_without_a_warning(name):
    u, y, _, _ = _load(name)
    for n in (2, 4, 6, 8, 10):
        for est in (MOESP(order=n, horizon=20), EIVMOESP(order=n, horizon=20),
                    PBSID(order=n, horizon=20)):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                model = est.fit(u, y).model_
            warned = any(issubclass(w.category, StabilityWarning) for w in caught)
            assert model.is_stable or warned
            assert model.is_stable == (not warned)
            with warnings.catch_warnings():
                warnings.simplefilter("error", StabilityWarning)
                assert est.set_params(stable=True).fit(u, y).model_.is_stable
