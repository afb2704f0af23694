"""KVLCC2 MARIN zig-zags, leave one zig-zag out: what ``auvsid.identify`` with its defaults
reaches on each held-out zig-zag (free run from the measured first 50 samples), and the
acceptance line of the measured-data issue (r >= 93 %, v >= 88 % on every held-out zig-zag),
which the defaults do not reach on the 10/10 zig-zags (kept as a strict xfail: it fails
loudly the day it is met). The data are read where they lie (``$AUVSID_DATASETS``, default
``../shared/datasets``); without them every test is skipped.

The folds are those of ``bench/realdata.py`` (decimated x4, dt = 0.54 s); the figures it
records are in ``bench/results/realdata.json`` (``kvlcc2.leave_one_out``).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

import auvsid
import auvsid.identify.auto as auto
from auvsid import datasets as ds
from auvsid.identify.narx import NARX
from auvsid.metrics import fit_percent

REPO = Path(__file__).resolve().parents[1]
ROOT = Path(os.environ.get(ds.ENV_VAR) or REPO.parent / "shared" / "datasets")
WINDOW = 50


@pytest.fixture(scope="module")
def zigzags():
    if not (ROOT / "kvlcc2_marin").is_dir():
        pytest.skip(f"KVLCC2 data not found in {ROOT} (set {ds.ENV_VAR})")
    return ds.kvlcc2_marin(ROOT, decimate=4).zigzags


def _held_out_fit(model, run):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        y = model.simulate(run.u, y_init=run.y[:WINDOW])
    return dict(zip(run.y_names, fit_percent(run.y, y, skip=WINDOW), strict=True))


def test_experiment_validation_takes_the_median_over_the_folds(monkeypatch):
    """Three folds scoring 10, -100 (a held-out experiment outside the others' regime) and
    80: the search's score is their median, 10, not their mean (-3.3); a fold that diverges
    (-inf) still rules the candidate out."""
    us = [np.full((60, 1), float(i)) for i in range(3)]
    ys = [np.zeros((60, 1)) for _ in range(3)]
    per_experiment = {0: 10.0, 1: -100.0, 2: 80.0}

    class Fitted:
        model_ = None

    monkeypatch.setattr(auto, "_try_fit", lambda *a, **k: Fitted())
    monkeypatch.setattr(auto, "experiment_score",
                        lambda model, u, y: per_experiment[int(u[0, 0])])
    val = auto._ExperimentValidation(us, ys)
    assert val.folds == [[0], [1], [2]]
    assert val.score("narx", {}, 1.0) == 10.0
    per_experiment[1] = -np.inf
    assert val.score("narx", {}, 1.0) == -np.inf
    assert "median" in val.record["scored"]


def test_modulus_candidate_predicts_the_held_out_20_20_zig_zag(zigzags):
    """The second-order modulus candidate of the search (mirror-symmetric, quadratic terms
    only, its default refinement), fitted on zz_10, zz_-10 and zz_-20: the held-out zz_20
    free-runs at r >= 93 %, v >= 90 % (measured 95.0 / 93.4 %)."""
    parities = auto.mirror_parities(zigzags[0].u_names, zigzags[0].y_names)
    assert parities == ([1], [0, 1, 1])
    cand = [c for c in auto.narx_candidates(3, 1, parities)
            if c.get("input_degree") == 2 and c.get("cross")]
    assert len(cand) == 1 and cand[0]["degree"] == 2
    train = [z for z in zigzags if z.meta["run"] != "zz_20"]
    est = NARX(**{**auto.NARX_DEFAULTS, **cand[0]}).fit(train)
    fit = _held_out_fit(est.model_, zigzags[2])
    assert fit["r"] >= 93.0 and fit["v"] >= 90.0, fit


@pytest.fixture(scope="module")
def defaults_folds(zigzags):
    out = {}
    for i, run in enumerate(zigzags):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = auvsid.identify([z for j, z in enumerate(zigzags) if j != i])
        out[run.meta["run"]] = (model, _held_out_fit(model, run))
    return out


#: what the defaults reach on each held-out zig-zag (fit %, with margin below the measured)
REACHED = {"zz_10": {"v": 72.0, "r": 70.0}, "zz_-10": {"v": 60.0, "r": 65.0},
           "zz_20": {"v": 85.0, "r": 88.0}, "zz_-20": {"v": 80.0, "r": 80.0}}


@pytest.mark.slow
def test_defaults_leave_one_zig_zag_out(defaults_folds):
    """identify() with defaults on three zig-zags, the fourth free-run from its measured
    start: every fold picks a NARX model (the subspace candidates lose on the held-out
    zig-zags), and reaches REACHED on r and v."""
    for name, (model, fit) in defaults_folds.items():
        assert model.provenance["selection"]["method"] == "narx", name
        assert model.provenance["selection"]["validation"]["kind"] == "leave-one-experiment-out"
        for c, bound in REACHED[name].items():
            assert fit[c] >= bound, (name, fit)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the defaults reach r 73-92 %, v 69-89 % on the held-out "
                   "zig-zags (bench/results/realdata.json): the 10/10 zig-zags are not "
                   "predicted from the other three runs to r >= 93 %")
def test_acceptance_line_r93_v88_on_every_held_out_zig_zag(defaults_folds):
    for name, (_, fit) in defaults_folds.items():
        assert fit["r"] >= 93.0 and fit["v"] >= 88.0, (name, fit)
