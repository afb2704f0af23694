"""KVLCC2 MARIN zig-zags, leave one zig-zag out: what ``auvsid.identify`` with its defaults
reaches on each held-out zig-zag (free run from the measured first 50 samples), and the
acceptance line of the measured-data issue (r >= 93 %, v >= 88 % on every held-out zig-zag),
which the defaults do not reach on the 10/10 zig-zags (kept as a strict xfail: it fails
loudly the day it is met). The data are read where they lie (``$AUVSID_DATASETS``, default
``../shared/datasets``); without them every test is skipped.

The folds are those of ``bench/realdata.py`` (decimated x4, dt = 0.54 s); the figures it
records are in ``bench/results/realdata.json`` (``kvlcc2.leave_one_out``). Refinement on
held-out zig-zags (unrefined against refined, fitted afresh here, and the bench's
``refinement`` block per fold): the output-error refinement of the defaults' NARX
(analytic Jacobian; each output weighted by its least-squares start's error,
``balance=True``) raises the held-out r over the least-squares model of the same structure
on every fold. Weighted equally, the refinement trades the yaw rate for the surge speed,
the output the least-squares start predicts worst, and lowered the held-out r on two
folds.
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
    only, refined with the outputs weighted equally, ``balance=False``), fitted on zz_10,
    zz_-10 and zz_-20: the held-out zz_20 free-runs at r >= 93 %, v >= 90 % (measured 94.2 /
    93.5 %)."""
    parities = auto.mirror_parities(zigzags[0].u_names, zigzags[0].y_names)
    assert parities == ([1], [0, 1, 1])
    cand = [c for c in auto.narx_candidates(3, 1, parities)
            if c.get("input_degree") == 2 and c.get("cross")]
    assert len(cand) == 1 and cand[0]["degree"] == 2
    train = [z for z in zigzags if z.meta["run"] != "zz_20"]
    est = NARX(**{**auto.NARX_DEFAULTS, **cand[0], "balance": False}).fit(train)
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


#: what the defaults reach on each held-out zig-zag (fit %, with margin below the measured
#: v / r: 64.8 / 70.6, 85.4 / 87.2, 90.3 / 93.4, 88.9 / 91.6)
REACHED = {"zz_10": {"v": 60.0, "r": 67.0}, "zz_-10": {"v": 80.0, "r": 83.0},
           "zz_20": {"v": 86.0, "r": 90.0}, "zz_-20": {"v": 85.0, "r": 88.0}}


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
def test_defaults_refinement_improves_held_out_r_on_every_fold(zigzags, defaults_folds):
    """The refinement acceptance line, leave one zig-zag out with the defaults: on every
    fold the returned (refined) model's held-out r fit is above that of the least-squares
    model of the same structure (focus='prediction') by >= 2 points (measured +3.8, +28.0,
    +3.4, +3.8 on zz_10, zz_-10, zz_20, zz_-20), and the refinement lowered the criterion
    it minimises."""
    for i, run in enumerate(zigzags):
        model, fit = defaults_folds[run.meta["run"]]
        params = model.provenance["params"]
        assert params["balance"] is True
        ref = model.provenance["refinement"]
        assert ref["kept"] == "refined" and ref["criterion"] < ref["criterion_start"]
        train = [z for j, z in enumerate(zigzags) if j != i]
        ls = NARX(**{**params, "focus": "prediction"}).fit(train)
        f_ls = _held_out_fit(ls.model_, run)
        assert fit["r"] >= f_ls["r"] + 2.0, (run.meta["run"], f_ls, fit)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the defaults reach r 70-94 %, v 64-91 % on the held-out "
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
    "zz_-10": dict(na=1, nb=1, nk=1, degree=3, input_degree=1, cross=False, abs_terms=True),
    "zz_-20": dict(na=1, nb=1, nk=1, degree=3, input_degree=1, cross=False, abs_terms=True),
}


def _narx_pair(zigzags, name, **options):
    """The fold's NARX structure by least squares only (focus='prediction') and refined by
    output error (the defaults, ``options`` overriding them), both on the three other
    zig-zags; held-out fits."""
    parities = auto.mirror_parities(zigzags[0].u_names, zigzags[0].y_names)
    params = {**auto.NARX_DEFAULTS, **FOLD_STRUCTURES[name],
              "output_parity": parities[1], "input_parity": parities[0]}
    i = [z.meta["run"] for z in zigzags].index(name)
    train = [z for j, z in enumerate(zigzags) if j != i]
    ls = NARX(**{**params, "focus": "prediction"}).fit(train)
    oe = NARX(**{**params, **options}).fit(train)
    return ls, oe, _held_out_fit(ls.model_, zigzags[i]), _held_out_fit(oe.model_, zigzags[i])


def test_output_error_refinement_improves_held_out_r_on_zz_10(zigzags):
    """Held-out zz_10: the balanced output-error refinement of the fold's NARX lowers the
    criterion it minimises from its least-squares start and raises the held-out r fit over
    that start by >= 2 points (measured 66.8 -> 70.6 %), u and v as well; the refinement
    used the analytic Jacobian, one sensitivity run per criterion evaluation."""
    ls, oe, f_ls, f_oe = _narx_pair(zigzags, "zz_10")
    ref = oe.model_.provenance["refinement"]
    assert ref["kept"] == "refined" and ref["balanced"] is True
    assert ref["criterion"] < 0.5 * ref["criterion_start"]
    assert ref["jacobian"].startswith("analytic") and ref["sensitivity_runs"] <= ref["nfev"] + 1
    assert abs(oe.cost_ls_ - ls.cost_ls_) < 1e-9 * ls.cost_ls_  # the same start
    assert f_oe["r"] >= f_ls["r"] + 2.0, (f_ls, f_oe)
    assert f_oe["u"] > f_ls["u"] and f_oe["v"] > f_ls["v"], (f_ls, f_oe)


def test_output_error_refinement_improves_held_out_r_on_zz_minus_10(zigzags):
    """Held-out zz_-10 (the only other 10/10 run is on the other side), the fold's structure
    (cubic, no products): the least-squares model free-runs at r 59.3 %, the refined one at
    87.2 % (asserted >= 15 points up), v likewise (49.4 -> 85.4 %)."""
    _, oe, f_ls, f_oe = _narx_pair(zigzags, "zz_-10")
    assert oe.model_.provenance["refinement"]["kept"] == "refined"
    assert f_oe["r"] >= f_ls["r"] + 15.0 and f_oe["v"] >= f_ls["v"] + 15.0, (f_ls, f_oe)


def test_equal_weights_trade_yaw_rate_for_surge_on_zz_minus_20(zigzags):
    """Why the equally weighted refinement lowered the held-out r (held out zz_-20, the
    fold's structure): the least-squares start predicts u worst (57.5 %), so the criterion
    with the outputs weighted equally spends the coefficients on u (77.3 %) and r falls
    below the start's (87.8 -> 85.4 %); weighted by the start's errors (``balance``, the
    default) r rises (91.6 %) with u nearly as good (75.7 %)."""
    _, eq, f_ls, f_eq = _narx_pair(zigzags, "zz_-20", balance=False)
    _, bal, _, f_bal = _narx_pair(zigzags, "zz_-20")
    assert f_eq["u"] >= f_ls["u"] + 10.0 and f_eq["r"] < f_ls["r"], (f_ls, f_eq)
    assert f_bal["r"] >= f_ls["r"] + 2.0 and f_bal["u"] >= f_ls["u"] + 10.0, (f_ls, f_bal)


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
    (the defaults' NARX: every fold) and where it does not (the subspace candidates); the
    analytic Jacobian reaches the finite-difference refinement's criterion in less time;
    the per-structure table (``narx_by_structure``) and its counts agree."""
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
    assert summary["narx"]["folds_improving_r"] == list(folds)  # every fold
    assert "zz_-10" in summary["state_space"]["folds_worsening_r"]
    for f in folds.values():  # the analytic Jacobian: the same optimum, faster
        rec = f["refinement"]["narx"]
        assert rec["jacobian"].startswith("analytic") and rec["balanced"] is True
        assert rec["refined_fit_s_analytic"] < rec["refined_fit_s_fd"]
        assert abs(rec["fd_criterion_end"] - rec["criterion_end"]) < 0.05 * rec["criterion_end"]
    # every mirror-symmetric structure on every fold, both weightings: the counts follow
    rows = [r for f in folds.values() for r in f["narx_by_structure"]]
    assert len(rows) == 16
    for key in ("balanced", "equal_weights"):
        gains = [r[f"{key}_r_gain"] for r in rows]
        for r in rows:
            a, b = r["least_squares"]["r"], r[key]["r"]
            assert r[f"{key}_r_gain"] == (None if a is None or b is None else
                                          pytest.approx(b - a, abs=0.02))
        rec = summary["narx_by_structure"][key]
        assert rec["r_rises"] == sum(1 for g in gains if g is not None and g > 0)
        assert rec["r_rises"] + rec["r_falls_or_diverges"] == 16
