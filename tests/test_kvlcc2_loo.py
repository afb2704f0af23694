"""KVLCC2 MARIN zig-zags, leave one zig-zag out: what ``auvsid.identify`` with its defaults
reaches on each held-out zig-zag (free run from the measured first 50 samples), and the
acceptance line of the measured-data issue (r >= 93 %, v >= 88 % on every held-out zig-zag),
which the defaults do not reach on the 10/10 zig-zags (kept as a strict xfail: it fails
loudly the day it is met). The data are read where they lie (``$AUVSID_DATASETS``, default
``../shared/datasets``); without them every test is skipped.

The folds are those of ``bench/realdata.py`` (decimated x4, dt = 0.54 s); the figures it
records are in ``bench/results/realdata.json`` (``kvlcc2.leave_one_out``). Refinement on
held-out zig-zags (unrefined against refined, fitted afresh here, and the bench's
``refinement`` block per fold): the output-error refinement of the defaults' NARX raises
the held-out r on some folds and lowers it on others, though it always lowers the training
criterion.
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


# ------------------------------------------------------------------ refinement, held out
#: the structures the search picks when zz_10 / zz_-10 are held out (bench/realdata.py,
#: ``kvlcc2.leave_one_out.<run>.refinement.narx.structure``), fitted here afresh
FOLD_STRUCTURES = {
    "zz_10": dict(na=1, nb=1, nk=1, degree=2, input_degree=2, cross=False, abs_terms=True),
    "zz_-10": dict(na=1, nb=1, nk=1, degree=2, input_degree=2, cross=True, abs_terms=True),
}


def _narx_pair(zigzags, name):
    """The fold's NARX structure by least squares only (focus='prediction') and refined by
    output error (the defaults), both on the three other zig-zags; held-out fits."""
    parities = auto.mirror_parities(zigzags[0].u_names, zigzags[0].y_names)
    params = {**auto.NARX_DEFAULTS, **FOLD_STRUCTURES[name],
              "output_parity": parities[1], "input_parity": parities[0]}
    i = [z.meta["run"] for z in zigzags].index(name)
    train = [z for j, z in enumerate(zigzags) if j != i]
    ls = NARX(**{**params, "focus": "prediction"}).fit(train)
    oe = NARX(**params).fit(train)
    return ls, oe, _held_out_fit(ls.model_, zigzags[i]), _held_out_fit(oe.model_, zigzags[i])


def test_output_error_refinement_improves_held_out_r_on_zz_10(zigzags):
    """Held-out zz_10: the output-error refinement of the defaults' NARX lowers its training
    criterion and raises the held-out r fit over its least-squares start by >= 5 points
    (measured 66.8 -> 77.3 %), u and v as well."""
    ls, oe, f_ls, f_oe = _narx_pair(zigzags, "zz_10")
    ref = oe.model_.provenance["refinement"]
    assert ref["kept"] == "refined" and ref["criterion"] < 0.5 * ref["criterion_start"]
    assert abs(ref["criterion_start"] - ls.cost_ls_) < 1e-9 * ls.cost_ls_
    assert f_oe["r"] >= f_ls["r"] + 5.0, (f_ls, f_oe)
    assert f_oe["u"] > f_ls["u"] and f_oe["v"] > f_ls["v"], (f_ls, f_oe)


def test_output_error_refinement_worsens_held_out_r_on_zz_minus_10(zigzags):
    """The fold where it does not: held out zz_-10 (the only other 10/10 run is on the
    other side, and the ship is not symmetric at small rudder angles), the refinement cuts
    the training criterion by > 10x but the held-out r falls by >= 8 points (measured
    89.0 -> 73.2 %): it fits the three training runs' asymmetry, which zz_-10 does not share."""
    _, oe, f_ls, f_oe = _narx_pair(zigzags, "zz_-10")
    ref = oe.model_.provenance["refinement"]
    assert ref["kept"] == "refined" and ref["criterion"] < 0.1 * ref["criterion_start"]
    assert f_oe["r"] <= f_ls["r"] - 8.0, (f_ls, f_oe)
    assert f_oe["u"] > f_ls["u"], (f_ls, f_oe)


def test_state_space_refinement_on_zz_minus_10_lowers_criterion_not_held_out_r(zigzags):
    """The fold's best subspace candidate (EIV, order 2, by the search's inner score) refined
    by ``auvsid.refine`` (simulation focus, scored after the first 50 samples): the training
    criterion falls (measured 0.135 -> 0.100) and the held-out r does not rise (measured
    52.9 -> 44.5 %; bench/results/realdata.json, ``refinement.state_space``)."""
    train = [z for z in zigzags if z.meta["run"] != "zz_-10"]
    held = zigzags[[z.meta["run"] for z in zigzags].index("zz_-10")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m0 = auvsid.identify(train, method="eiv", order=2)
        m1 = auvsid.refine(m0, [z.u for z in train], [z.y for z in train], y_init=WINDOW)
    rec = m1.provenance["refinement"]
    assert rec["accepted"] and rec["end_criterion"] < 0.8 * rec["start_criterion"], rec
    f0, f1 = _held_out_fit(m0, held), _held_out_fit(m1, held)
    assert f1["r"] <= f0["r"] - 5.0, (f0, f1)


def test_recorded_refinement_block_states_each_fold():
    """bench/results/realdata.json, kvlcc2: every fold records unrefined and refined held-out
    fits of the defaults' NARX and of the fold's best subspace candidate; each refinement
    never raised its training criterion; the claim "refinement improves the held-out r" is
    recorded per fold (improves_r, r_gain) and the summary names the folds where it holds
    and where it does not; the two folds fitted afresh above agree with it."""
    import json

    path = REPO / "bench" / "results" / "realdata.json"
    if not path.is_file():
        pytest.skip("bench/results/realdata.json not written (python bench/realdata.py)")
    kv = json.loads(path.read_text()).get("kvlcc2", {})
    folds = kv.get("leave_one_out", {})
    if not folds or "refinement" not in next(iter(folds.values())):
        pytest.skip("realdata.json predates the refinement block")
    assert set(folds) == {"zz_10", "zz_-10", "zz_20", "zz_-20"}
    summary = kv["refinement_summary"]
    for key in ("narx", "state_space"):
        improving, worsening, same = [], [], []
        for name, f in folds.items():
            rec = f["refinement"][key]
            a, b = rec["unrefined_fit_percent"], rec["refined_fit_percent"]
            assert rec["criterion_end"] <= rec["criterion_start"], (key, name)
            gain = round(b["r"] - a["r"], 2)
            assert abs(rec["r_gain"] - gain) < 0.02, (key, name)
            (improving if gain > 0 else worsening if gain < 0 else same).append(name)
            assert rec["improves_r"] == (None if gain == 0 else gain > 0), (key, name)
        assert summary[key]["folds_improving_r"] == improving, key
        assert summary[key]["folds_worsening_r"] == worsening, key
        assert summary[key]["folds_unchanged_r"] == same, key
    assert "zz_10" in summary["narx"]["folds_improving_r"]
    assert "zz_-10" in summary["narx"]["folds_worsening_r"]
    assert "zz_-10" in summary["state_space"]["folds_worsening_r"]
