"""The reproduction on shortened cases: the seed's three targets are met, the metrics have
their structure, and the report is complete."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from auvsid.experiments import run_case1, run_case2, run_case3
from auvsid.experiments.reproduce import TARGETS, write_outputs


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    cases = [run_case1(600.0, seed=1), run_case2(600.0, seed=1), run_case3(450.0, seed=1)]
    metrics = write_outputs(out, cases, {"quick": True, "seed": 1}, 0.0)
    return out, metrics, cases


def test_metrics_structure(reproduction):
    out, metrics, _ = reproduction
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["case1"]["fit_percent"] == metrics["case1"]["fit_percent"]
    for case in ("case1", "case2"):
        for variant in (on_disk[case], on_disk[case]["literal"]):
            assert set(variant["fit_percent"]) == {"u", "q", "r"}
        assert "validation_segment" in on_disk[case]
    tr = on_disk["case3"]["trajectory_error_m"]
    assert set(tr) >= {"mean_after_calibration", "final"}
    assert tr["final"] >= 0.0
    assert set(on_disk["case3"]["literal"]["trajectory_error_m"]) >= {"mean_after_calibration",
                                                                      "final"}


def test_the_three_targets_are_met(reproduction):
    # the seed's targets (Yan et al. 2014, section 4), as the report judges them
    assert TARGETS == {"case1": ("fit_percent", 90.0, ">="),
                       "case2": ("fit_percent", 85.0, ">="),
                       "case3": ("trajectory_error_m.mean_after_calibration", 15.0, "<=")}
    out, _, _ = reproduction
    m = json.loads((out / "metrics.json").read_text())
    fit1, fit2 = m["case1"]["fit_percent"], m["case2"]["fit_percent"]
    assert set(fit1) == set(fit2) == {"u", "q", "r"}
    assert min(fit1.values()) >= 90.0, fit1      # Case 1, noise-free, open loop
    assert min(fit2.values()) >= 85.0, fit2      # Case 2, EIV noise, recursive
    assert m["case3"]["trajectory_error_m"]["mean_after_calibration"] <= 15.0   # Case 3 (m)
    assert m["targets_met"] == {"case1": True, "case2": True, "case3": True}
    # the closed loop followed the circle while the data were taken
    assert m["case3"]["tracking"]["cross_track_rms"] < 2.0


def test_report_has_every_figure_and_table(reproduction):
    out, _, _ = reproduction
    html = (out / "report.html").read_text()
    figures = set(re.findall(r'<figure class="figure" id="([^"]+)">', html))
    tables = set(re.findall(r'<table class="metrics" id="([^"]+)">', html))
    assert {"case1-predictions", "case1-literal-design", "case2-predictions", "case2-over-time",
            "case3-trajectory", "case3-distance", "case3-velocities"} <= figures
    assert {"headline-table", "case1-table", "case2-table", "case3-table"} <= tables
    # self-contained: every figure is inline SVG, nothing is fetched
    assert html.count("<svg") >= len(figures)
    assert not re.search(r'(src|href)="(https?:)?//', html)
    for fid in figures:
        for ext in ("svg", "png"):
            assert (out / "figures" / f"{fid}.{ext}").exists()
    assert "Resolved configuration" in html and "Library versions" in html


def test_cli_refuses_to_overwrite(tmp_path):
    (tmp_path / "old.txt").write_text("keep")
    res = subprocess.run([sys.executable, "-c", "import sys; from auvsid.cli import main; "
                          "sys.exit(main())", "reproduce", "--quick", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "--force" in res.stderr
    assert (tmp_path / "old.txt").read_text() == "keep"


def test_every_figure_of_the_report_reads_on_its_own(reproduction):
    """Every figure the three cases put in the report has its axes labelled (with units),
    a legend where a panel holds several lines and no empty panel (the matplotlib objects
    are checked, not pixels)."""
    from auvsid.report.figures import figure_problems

    _, _, cases = reproduction
    figures = [(fid, fig) for c in cases for fid, fig, _ in c.figures if fig is not None]
    assert len(figures) >= 10
    problems = {fid: figure_problems(fig) for fid, fig in figures}
    assert {fid: p for fid, p in problems.items() if p} == {}
