"""What a reader of the ``auvsid reproduce`` report sees: every figure with labelled axes and
a legend where it draws more than one line, no empty panel, user-facing words only.

The figures are built by the report's own functions on small inputs (a short simulated log,
small fitted models, synthetic method results), then the report is rendered from them by
``write_outputs`` and its text checked; the checks read the matplotlib objects (axis labels,
legends, artists), not pixels."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from matplotlib.figure import Figure

from auvsid.experiments.common import (
    SCORED,
    CaseResult,
    MethodResult,
    curves_caption,
    evaluate,
    failure_in_words,
    plot_curves,
    plot_predictions,
    plot_singular_values,
)
from auvsid.report.figures import figure_problems, plot_log, plot_static_curves

OUTPUTS = ("u", "v", "w", "p", "q", "r")


@pytest.fixture(scope="module")
def record():
    """An AUV record of 120 s (open-loop multisines) at 10 Hz."""
    from auvsid.experiments.records import remus_record

    return remus_record(seed=0, duration=120.0)


@pytest.fixture(scope="module")
def models(record):
    """A lifted AUV model and a Hammerstein model of the seed's structure on the record."""
    from auvsid.auv import AUVLifted
    from auvsid.identify import MOESP

    auv = AUVLifted(siv=False).fit(record.u, record.y, dt=record.dt).model_
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ham = MOESP(6, horizon=8, harmonics=3, feedback_harmonics=3).fit(
            record.u, record.y, dt=record.dt).model_
    return auv, ham


def _lines_per_panel(fig):
    return [len(ax.lines) for ax in fig.axes]


def test_figure_problems_finds_what_a_reader_misses():
    fig = Figure()
    ax = fig.add_subplot(1, 2, 1)
    ax.plot([0, 1], label="a")
    ax.plot([1, 0], label="b")
    fig.add_subplot(1, 2, 2)
    assert figure_problems(fig) == ["panel 1: no x label", "panel 1: no y label",
                                    "panel 1: 2 lines and no legend", "panel 2: empty"]
    ax.set_xlabel("t [s]")
    ax.set_ylabel("u [m/s]")
    ax.legend()
    fig.delaxes(fig.axes[1])
    assert figure_problems(fig) == []


def test_static_curves_are_labelled_readable_and_have_no_empty_panel(models):
    auv, ham = models
    for model in (auv, ham):
        fig = plot_static_curves(model, "curves")
        assert fig is not None
        assert figure_problems(fig) == []
        n = len(fig.axes)
        # at most 3 panels a row: a strip of many panels is unreadable at page width
        w, h = fig.get_size_inches()
        assert w <= 3 * 4.3 + 1e-9 and n <= 3 * round(h / 3.1)
        for ax in fig.axes:
            assert ax.get_legend() is not None
            assert re.search(r"\[.+\]", ax.get_xlabel()), ax.get_xlabel()   # a unit
            assert ax.get_ylabel().strip()
    # the Hammerstein panels shade the range without data, and the caption says so
    ham_fig = plot_static_curves(ham)
    shaded = [ax for ax in ham_fig.axes if ax.patches]
    assert shaded and all("outside the data" in [t.get_text() for t in
                                                 ax.get_legend().get_texts()] for ax in shaded)
    assert "shaded" in curves_caption(ham, "x")
    # the lifted model's panels draw responses, one line per output: no shading promised
    assert all(not ax.patches for ax in plot_static_curves(auv).axes)
    assert "shaded" not in curves_caption(auv, "x")
    # a linear model has no curves: no figure (not an empty one)
    from auvsid.model import HammersteinModel

    lin = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    assert plot_static_curves(lin) is None and plot_curves(lin, "t") is None


def test_log_figure_is_labelled(record):
    from auvsid.missions import circle, run_mission
    from auvsid.platform.components import platform_noise
    from auvsid.sim import Simulator

    log = run_mission(Simulator("remus100-fossen", seed=0), circle(radius=100.0), 20.0,
                      noise=platform_noise(), seed=0)
    fig = plot_log(log, "a circle")
    assert figure_problems(fig) == []
    assert max(_lines_per_panel(fig)) >= 2


def _results(t, y, n_id):
    rng = np.random.default_rng(1)
    good = MethodResult("auv", "AUV-aware lifted model", True,
                        y_sim=y + 0.01 * rng.standard_normal(y.shape))
    bad = MethodResult("literal", "seed-literal MOESP", False,
                       reason=failure_in_words(ValueError("lo contains NaN")))
    corrected = MethodResult("seed_corrected", "MOESP corrected", True,
                             y_sim=y + 0.05 * rng.standard_normal(y.shape))
    return [good, bad, corrected]


def test_case_figures_are_labelled(record):
    from auvsid.experiments import case2, case3

    t, y = record.t, record.y
    n_id = t.size // 2
    res = _results(t, y, n_id)
    figs = [plot_predictions(t, y, res, n_id, "predictions"),
            plot_singular_values({"MOESP": (np.logspace(0, -6, 20), 6),
                                  "EIV-MOESP": (np.logspace(0, -5, 20), 4)}, "sv")]

    class Snap:
        def __init__(self, k):
            self.times = [100, 200, 300]
            self.fits = [[80.0 + k, 70.0, 60.0]] * 3
            self.eigs = [np.array([0.9, 0.5 + 0.1j, 0.5 - 0.1j])] * 3

    by_key = {r.key: r for r in res}
    figs.append(case2._plot_over_time({"auv": Snap(0), "seed_corrected": Snap(5)}, by_key, 0.1))
    eta = np.column_stack([300 * np.sin(t / 50), 300 * (1 - np.cos(t / 50)),
                           np.zeros((t.size, 4))])
    tracks = {"auv": (eta + 1.0, np.full(t.size, 1.0)),
              "seed_corrected": (eta + 5.0, np.full(t.size, 5.0))}
    figs.append(case3._plot_tracks(eta, tracks, by_key, n_id))
    figs.append(case3._plot_distance(t, tracks, by_key, n_id))
    for fig in figs:
        assert figure_problems(fig) == [], fig.axes[0].get_title()
    # every panel of the predictions figure names the methods it draws
    for ax in figs[0].axes:
        texts = [x.get_text() for x in ax.get_legend().get_texts()]
        assert "AUV-aware lifted model" in texts and "start of validation" in texts


def test_failures_are_said_in_words():
    text = failure_in_words(ValueError("lo contains NaN (first at index (0, 2))"))
    assert not text.startswith(("ValueError", "InputError"))
    assert "computed" in text and "the record itself is finite" in text
    assert failure_in_words(np.linalg.LinAlgError("Singular matrix")).startswith(
        "the method failed: a matrix")

    def boom():
        from auvsid._validation import InputError

        raise InputError("lo contains NaN")

    r = evaluate("x", "a method", boom, np.zeros((10, 3)), np.zeros((10, 6)), 5)
    assert not r.ok and "InputError" not in r.reason and "NaN" in r.reason


def test_rendered_report_has_user_facing_words_only(tmp_path, record, models):
    """The report rendered by write_outputs from small cases: every figure passes the
    reader's check, the text holds no markup, no internal key and no exception class."""
    from auvsid.experiments.reproduce import write_outputs

    auv, ham = models
    t, y = record.t[::4], record.y[::4]      # figures light enough to render quickly
    n_id = t.size // 2
    res = _results(t, y, n_id)
    fit = {c: 95.0 for c in SCORED}
    cases = []
    for name, metrics in [
            ("case1", {"fit_percent": fit, "method": res[0].label}),
            ("case2", {"fit_percent": {**fit, "q": None}, "method": res[0].label}),
            ("case3", {"trajectory_error_m": {"mean_after_calibration": 9.5},
                       "method": res[0].label})]:
        figs = []
        if name == "case1":   # (rendering is slow: one figure of each kind)
            figs = [("case1-predictions", plot_predictions(t, y, res, n_id, "p"), "caption"),
                    ("case1-curves-seed_corrected", plot_curves(ham, "curves"),
                     curves_caption(ham, "the model"))]
        rows = [{"method": r.label, **{c: r.fit_percent.get(c) for c in SCORED},
                 "status": "ok" if r.ok else r.reason} for r in res]
        notes = [f"{r.label}: {r.reason}." for r in res if not r.ok]
        cases.append(CaseResult(name, f"{name} title", metrics, {}, figs,
                                [(f"{name}-table", rows, "table")], notes, {}))
    for c in cases:
        for fid, fig, _ in c.figures:
            assert figure_problems(fig) == [], fid
    write_outputs(tmp_path, cases, {"quick": True}, 1.0)
    html = (tmp_path / "report.html").read_text()
    text = re.sub(r"<svg.*?</svg>", "", html, flags=re.S)       # the words, not the figures
    text = re.sub(r"<[^>]+>", " ", text)                         # nor the tags' ids
    for leak in ("``", "fit_percent", "seed_corrected", "trajectory_error_m", "InputError",
                 "ValueError", "algorithms" + ".md", "\n- "):
        assert leak not in text, leak
    assert "not reached" in text            # case 2's missing q is said, in words
    assert (tmp_path / "figures" / "case1-curves-seed_corrected.svg").exists()


def test_case1_design_note_is_plain_words():
    from auvsid import signals
    from auvsid.experiments.case1 import design_in_words

    text = design_in_words(signals.case1_design(False))
    assert text.startswith("propeller 1150 rpm ± (150, 90, 50) rpm, periods 151, 47, 19 s")
    assert "rudder ± (7, 4, 2) °" in text and "``" not in text


def test_experiment_curves_of_an_array_fitted_model_carry_quantities_and_units():
    """A model fitted on bare arrays has generic names (u0, y0 ...): the experiments draw it
    under their channels, so no axis reads '[–]' and the caller's model keeps its names."""
    from auvsid.experiments.common import plot_curves
    from auvsid.experiments.data import open_loop_record
    from auvsid.identify import MOESP

    rec = open_loop_record("remus100-fossen", duration=200.0)
    model = MOESP(order=6, variant="po", harmonics=2, feedback_harmonics=1).fit(
        rec.u, rec.y).model_
    fig = plot_curves(model, "curves")
    labels = [a.get_xlabel() for a in fig.axes]
    assert labels[:3] == ["propeller n [rpm]", "rudder δr [deg]", "stern plane δs [deg]"]
    assert all("[–]" not in s and s for s in labels)
    assert model.u_names == ["u0", "u1", "u2"]
