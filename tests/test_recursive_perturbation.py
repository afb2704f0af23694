"""No recursive estimator's result depends on rounding: a relative 1e-12 perturbation of the
measured u and y moves no eigenvalue by more than 1e-6 and no fit by more than 0.5 points.

Two problems: the linear pole-jump system of ``test_recursive_tracking`` (25 dB EIV noise, no
jump here) and the AUV-size Hammerstein problem (REMUS 100 record, 3 commands, 6 body
velocities; PM-EIV with 2 input and 2 feedback harmonics, r_e = 36, and the AUV-aware
``LiftedRLS``).  Run it also with ``OPENBLAS_CORETYPE=Haswell``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from auvsid.metrics import fit_percent
from auvsid.recursive import PMEIV, RPBSID, RecursivePOMOESP
from test_recursive_tracking import jump_data

REL = 1e-12


def _perturb(a, seed):
    rng = np.random.default_rng(seed)
    return a * (1.0 + REL * rng.standard_normal(a.shape))


def _eig_dist(a, b):
    c = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    i, j = linear_sum_assignment(c)
    return float(c[i, j].max())


def _fit(model, u, y):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ys = model.simulate(u)
    return fit_percent(y, ys)


LINEAR = {
    "PMEIV": lambda: PMEIV(order=4, horizon=4, past=4, forgetting=0.999),
    "PMEIV-po": lambda: PMEIV(order=4, horizon=4, past=4, forgetting=0.999, observation="po"),
    "RecursivePOMOESP": lambda: RecursivePOMOESP(order=4, horizon=4, forgetting=0.999),
    "RPBSID": lambda: RPBSID(order=4, horizon=4, past=8, forgetting=0.999),
}


@pytest.mark.parametrize("name", list(LINEAR))
def test_linear_perturbation(name):
    u, y = jump_data(7, 5000, jump=10**9)
    uv, yv = jump_data(8, 1500, jump=10**9)
    out = []
    for uu, yy in ((u, y), (_perturb(u, 1), _perturb(y, 2))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = LINEAR[name]().initialize(uu[:1000], yy[:1000])
            est.update_block(uu[1000:], yy[1000:])
        out.append((est.eigenvalues_, _fit(est.model_, uv, yv)))
    assert _eig_dist(out[0][0], out[1][0]) <= 1e-6
    assert np.max(np.abs(out[0][1] - out[1][1])) <= 0.5
    assert np.all(np.isfinite(out[0][1]))


@pytest.fixture(scope="module")
def remus():
    from auvsid.experiments.records import remus_record

    return remus_record(seed=3, duration=400.0, snr_db=30.0)


def test_hammerstein_auv_size_perturbation(remus):
    from auvsid.auv import LiftedRLS

    rec = remus
    u, y = rec.u, rec.y
    n0 = 2500
    makers = {
        "PMEIV": lambda: PMEIV(order=6, horizon=3, past=3, forgetting=0.9995, harmonics=2,
                               feedback_harmonics=2),
        "LiftedRLS": lambda: LiftedRLS(forgetting=0.999),
    }
    for name, mk in makers.items():
        out = []
        for uu, yy in ((u, y), (_perturb(u, 3), _perturb(y, 4))):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est = mk()
                if name == "LiftedRLS":
                    est.initialize(uu[:n0], yy[:n0], dt=rec.dt)
                else:
                    est.initialize(uu[:n0], yy[:n0], dt=rec.dt)
                est.update_block(uu[n0:], yy[n0:])
            out.append((est.eigenvalues_, _fit(est.model_, u, y)))
        assert _eig_dist(out[0][0], out[1][0]) <= 1e-6, name
        f0, f1 = out[0][1], out[1][1]
        ok = np.isfinite(f0) & np.isfinite(f1)
        assert np.array_equal(np.isfinite(f0), np.isfinite(f1)), name
        assert np.max(np.abs(f0[ok] - f1[ok]), initial=0.0) <= 0.5, (name, f0, f1)
