"""The README's measured numbers are the ones the code wrote, to the digits shown.

Each check renders a README phrase from a result file (``docs/results/*.json`` from
``scripts/update_results.py``, i.e. ``make demo``'s and ``auvsid reproduce``'s
``metrics.json``; ``bench/results/*.json`` from ``make bench``) and asserts that the README
contains it.  When a rerun changes a number, the file is refreshed by the code and the
README follows; a number typed into the README without a file behind it has no place there.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _readme() -> str:
    return re.sub(r"\s+", " ", (ROOT / "README.md").read_text())


def _calibration_doc() -> str:
    """docs/theory/calibration.md with its whitespace runs collapsed, as _readme()."""
    return re.sub(r"\s+", " ", (ROOT / "docs" / "theory" / "calibration.md").read_text())


def _load(rel: str) -> dict:
    path = ROOT / rel
    if not path.is_file():
        pytest.fail(f"{rel} is missing: rerun the code that writes it")
    return json.loads(path.read_text())


def _minus(s: str) -> str:
    return s.replace("-", "\u2212")   # the README writes negative numbers with U+2212


def _fits(fit: dict, digits: int = 1) -> str:
    return " / ".join(_minus(f"{fit[c]:.{digits}f}") if fit[c] is not None else "diverges"
                      for c in ("u", "q", "r"))


def _literal(fit: dict) -> str:
    """A seed-literal column: its fits (0 decimals), or "diverges" when it has none."""
    if all(v is None for v in fit.values()):
        return "diverges"
    return f"{_fits(fit, 0)} %"


# ----------------------------------------------------------------------- the reproduction
def demo_phrases(m: dict) -> list[str]:
    """The `make demo` table (README "Quick start")."""
    tr = m["case3"]["trajectory_error_m"]
    return [f"fit u / q / r {_fits(m['case1']['fit_percent'])} %",
            f"fit u / q / r {_fits(m['case2']['fit_percent'])} %",
            f"PM-EIV (eq. 34), 6 harmonics: {_literal(m['case2']['literal']['fit_percent'])}",
            f"mean distance {tr['mean_after_calibration']:.1f} m, final {tr['final']:.1f} m"]


def full_phrases(m: dict) -> list[str]:
    """The full run's sentence under the table."""
    tr = m["case3"]["trajectory_error_m"]
    return [f"gives {_fits(m['case1']['fit_percent'])} % (Case 1), "
            f"{_fits(m['case2']['fit_percent'])} % (Case 2) and "
            f"{tr['mean_after_calibration']:.1f} m mean, {tr['final']:.1f} m final (Case 3)"]


def test_demo_table_is_make_demos_output():
    m = _load("docs/results/demo-metrics.json")
    assert m["config"]["quick"] is True and m["config"]["seed"] == 0
    text = _readme()
    for phrase in demo_phrases(m):
        assert phrase in text, f"README lacks {phrase!r} (docs/results/demo-metrics.json)"
    # the seed-literal columns that say "diverges" are runs without a finite fit
    lit1 = m["case1"]["literal"]["fit_percent"]
    assert "O-MOESP, 4 harmonics: free run diverges" not in text or all(
        v is None for v in lit1.values())
    assert all(m["targets_met"].values())


def test_full_reproduction_sentence():
    m = _load("docs/results/reproduce-metrics.json")
    assert m["config"]["quick"] is False and m["config"]["seed"] == 0
    text = _readme()
    for phrase in full_phrases(m):
        assert phrase in text, f"README lacks {phrase!r} (docs/results/reproduce-metrics.json)"


# ----------------------------------------------------------------------- benchmarks
def _range(lo: float, hi: float, digits: int = 1) -> str:
    a, b = f"{lo:.{digits}f}", f"{hi:.{digits}f}"
    return a if a == b else f"{a}\u2013{b}"


def diagnosis_phrases(d: dict) -> list[str]:
    """The fault-diagnosis table and the lawnmower sentence."""
    s = d["summary"]

    def found(k):
        return f"{s[k]['detected_within_30s']}/{s[k]['n']}"

    def delays(k):
        return f"{_range(s[k]['delay_min_s'], s[k]['delay_max_s'])} s"

    pf, st, pt, fr = (s[k] for k in ("pf_stuck", "stuck", "pf_thrust", "frozen"))
    assert pf["classified"] == pf["n"] and pt["classified"] == pt["n"] == pt["detected_within_30s"]
    mow = [r for r in d["rows"] if r["study"] == "mow_stuck"]
    leg = [r["delay_s"] for r in mow if r["delay_s"] is not None and r["delay_s"] <= 30.0]
    turn = [r["delay_s"] for r in mow if r["delay_s"] is not None and r["delay_s"] > 30.0]
    assert all(r["classified"] for r in mow)
    assert s["pf_healthy"]["n"] == s["healthy"]["n"] == 10   # "in 10 fault-free runs"
    return [
        f"| {found('pf_stuck')} found, delay {delays('pf_stuck')}, all classified | "
        f"{found('stuck')}, {delays('stuck')}, {st['classified']} classified |",
        f"fault-free runs (450 / 400 s) | {s['pf_healthy']['false_alarms']} | "
        f"{s['healthy']['false_alarms']} |",
        f"| {found('pf_thrust')} found and classified, {delays('pf_thrust')} | "
        f"{found('thrust')}, {delays('thrust')} |",
        f"| — | {found('frozen')}, {fr['delay_median_s']:.1f} s |",
        f"all {len(mow)} stuck fins were found and classified. The {len(leg)} that started on "
        f"a leg took {_range(min(leg), max(leg))} s. The {len(turn)} that started in a turn "
        f"were found only once the turn's untested window ended, "
        f"{_range(min(turn), max(turn), 0)} s later.",
    ]


def montecarlo_phrases(d: dict, loaded: dict) -> list[str]:
    """The Dask speed-up sentence."""
    p = max(d["pairs"], key=lambda q: q["speedup"])
    lo = min(q["speedup"] for q in loaded["pairs"])
    hi = max(q["speedup"] for q in loaded["pairs"])
    return [f"the wall-clock speed-up was **{d['speedup_best']:.2f}** in the run recorded in "
            f"`bench/results/montecarlo.json` ({p['synchronous_s']:.1f} s \u2192 "
            f"{p['cluster_s']:.1f} s, workers busy {100 * p['busy_fraction']:.0f} % of the "
            f"time; {d['speedup_best_with_startup']:.2f} with the cluster start-up of "
            f"{d['cluster_startup_s']:.1f} s)",
            f"(load average {min(q['loadavg_before'] for q in loaded['pairs']):.0f}–"
            f"{max(q['loadavg_before'] for q in loaded['pairs']):.0f}), the same bench gave "
            f"{_range(lo, hi, 2)}"]


def eiv_study_phrases(summary: dict) -> list[str]:
    """The EIV consistency study's paragraph (sigma_u = 0.5; N = 2000 and 60000)."""
    cells = {(c["method"], c["n_samples"]): c for c in summary["cells"]
             if c.get("input_std") == 0.5 and c.get("runs_ok")}

    def eig(meth, n):
        return "(" + ", ".join(f"{v:.2f}" for v in cells[meth, n]["eig_mean"]) + ")"

    lo, hi = 2000, 60000
    mo, po, ev = ("moesp", "po-moesp", "eiv")
    assert eig(mo, lo) == eig(mo, hi)   # "stay at"
    runs = {c["runs_ok"] + c["runs_failed"] for c in summary["cells"]}
    return [
        f"M = {runs.pop()} runs per cell, {format(summary['n_runs'], ',').replace(',', ' ')} "
        "runs",
        f"the ordinary MOESP eigenvalues stay at {eig(mo, lo)} from N = 2 000 to 60 000 "
        f"(a complex pair, bias {cells[mo, hi]['eig_bias_max']:.2f}), PO-MOESP's "
        f"{eig(po, lo)} \u2192 {eig(po, hi)} (bias {cells[po, hi]['eig_bias_max']:.2f}, std "
        f"{cells[po, lo]['eig_std_max']:.3f} \u2192 {cells[po, hi]['eig_std_max']:.3f}), while "
        f"EIV's are {eig(ev, lo)} \u2192 {eig(ev, hi)} against the true "
        f"({', '.join(f'{v:g}' for v in summary['true_eigenvalues'])})",
        f"std {cells[ev, lo]['eig_std_max']:.2f} \u2192 {cells[ev, hi]['eig_std_max']:.2f}",
    ]


@pytest.mark.parametrize("check", ["diagnosis", "montecarlo", "eiv-study"])
def test_bench_numbers_are_the_recorded_ones(check):
    if check == "diagnosis":
        phrases = diagnosis_phrases(_load("bench/results/diagnosis.json"))
        src = "bench/results/diagnosis.json"
    elif check == "montecarlo":
        phrases = montecarlo_phrases(_load("bench/results/montecarlo.json"),
                                     _load("bench/results/montecarlo_loaded.json"))
        src = "bench/results/montecarlo*.json"
    else:
        phrases = eiv_study_phrases(_load("docs/results/montecarlo-eiv-summary.json"))
        src = "docs/results/montecarlo-eiv-summary.json"
    text = _readme()
    for phrase in phrases:
        assert phrase in text, f"README lacks {phrase!r} ({src})"


def test_a_changed_number_is_caught():
    m = {"case1": {"fit_percent": {"u": 99.5, "q": 99.1, "r": 94.7},
                   "literal": {"fit_percent": {"u": None, "q": None, "r": None}}},
         "case2": {"fit_percent": {"u": 96.0, "q": 96.3, "r": 93.34},
                   "literal": {"fit_percent": {"u": -835.2, "q": 0.2, "r": 0.0}}},
         "case3": {"trajectory_error_m": {"mean_after_calibration": 1.04, "final": 3.1}}}
    phrases = demo_phrases(m)
    assert phrases[1] == "fit u / q / r 96.0 / 96.3 / 93.3 %"
    assert phrases[2] == "PM-EIV (eq. 34), 6 harmonics: \u2212835 / 0 / 0 %"
    m["case2"]["literal"]["fit_percent"] = {"u": None, "q": None, "r": None}
    assert demo_phrases(m)[2] == "PM-EIV (eq. 34), 6 harmonics: diverges"
    m["case2"]["fit_percent"]["r"] = 93.36
    assert demo_phrases(m)[1] == "fit u / q / r 96.0 / 96.3 / 93.4 %"


# ----------------------------------------------------------------------- the CLI example
def _readme_comment(prefix: str) -> str:
    lines = [ln for ln in (ROOT / "README.md").read_text().splitlines()
             if ln.startswith(prefix)]
    assert len(lines) == 1, f"README: expected one line starting {prefix!r}, got {lines}"
    return lines[0]


def test_cli_example_prints_what_the_readme_shows(tmp_path, monkeypatch):
    """The README's `auvsid identify` / `auvsid validate` block on the shipped example log:
    the fits in its comments are what the commands print."""
    from typer.testing import CliRunner

    import auvsid.io
    from auvsid.cli import app
    from test_docs import check_printed

    monkeypatch.chdir(tmp_path)
    log = str(auvsid.io.example_log_path())
    runner = CliRunner()
    ident = runner.invoke(app, ["identify", log, "--inputs", "n_cmd,delta_r_cmd,delta_s_cmd",
                                "--outputs", "u,v,w,p,q,r", "--train", "0.6",
                                "--out", "runs/identify"])
    assert ident.exit_code == 0, ident.output
    shown = _readme_comment("# AUVLiftedModel; held-out free-run fit %:")
    line = next(ln for ln in ident.output.splitlines() if "held-out free-run fit %" in ln)
    assert line.startswith("AUVLiftedModel")
    assert check_printed(shown.split(":", 1)[1], line.split(":", 1)[1]) is None, (shown, line)
    val = runner.invoke(app, ["validate", "runs/identify/model.json", log, "--steps", "1,10",
                              "--score-from", "0.6", "--out", "runs/validate"])
    assert val.exit_code == 0, val.output
    shown = _readme_comment("# 10-step fit %:").split("(")[0]
    line = next(ln for ln in val.output.splitlines() if ln.startswith("10-step fit %"))
    for part in shown.split(":", 1)[1].split(","):       # "u 94.5", "q 93.5", "r 93.0"
        name, value = part.split()
        printed = dict(p.split() for p in line.split(":", 1)[1].split(","))
        assert check_printed(value, printed[name]) is None, (shown, line)


def _near(shown: str, stored: float) -> bool:
    """``shown`` (README digits) is ``stored`` (a JSON value already rounded to 2 decimals)
    to the digits shown: within half a unit of the last digit, plus the stored rounding."""
    d = len(shown.split(".")[1]) if "." in shown else 0
    return abs(float(shown) - stored) <= 0.5 * 10.0 ** -d + 0.005 + 1e-9


def test_batch_table_is_the_benchmarks_output():
    """The identification table: SIPPY speed-ups (bench/batch.py) and the REMUS rows
    (bench/auv_lifting.py, the full recipe's mean over seeds)."""
    text = _readme()
    batch = _load("bench/results/batch.json")["summary"]
    sp = [v["speedup_vs_sippy_moesp"] for k, v in batch.items() if k.endswith("/100000")]
    assert f"N = 10⁵: time vs SIPPY MOESP | {min(sp):.0f}\u2013{max(sp):.0f}× faster" in text
    assert all(v["eig_err_ours"] < v["eig_err_sippy"] for k, v in batch.items()
               if k.endswith("/100000"))                     # "smaller eigenvalue error"
    auv = _load("bench/results/auv_lifting.json")["settings"]
    rows = {"clean": r"AUV-aware protocol\), u / q / r, clean \| ([\d.]+) / ([\d.]+) / ([\d.]+) %",
            "20 dB EIV": r"the same with 20 dB EIV noise \| ([\d.]+) / ([\d.]+) / ([\d.]+) %"}
    for setting, pattern in rows.items():
        m = re.search(pattern, text)
        assert m, f"README lacks the REMUS {setting} row"
        mean = auv[setting]["full recipe (LS + gated SIV)"]["mean"]
        for shown, i in zip(m.groups(), (0, 4, 5), strict=True):
            assert _near(shown, mean[i]), (setting, shown, mean[i])
    seed_q = max(r["mean"][4] for name, r in auv["clean"].items() if name.startswith("seed:"))
    assert "seed structure: q < 40 %" in text and seed_q < 40.0


# ----------------------------------------------------------------------- bench/readme_results.py
def _upto(x: float, digits: int, unit: str = " m") -> str:
    """A small error as the README shows it: its digits, or "< 0.01 m" below the last one."""
    tiny = 0.5 * 10.0 ** -digits
    return f"< {10.0 ** -digits:.{digits}f}{unit}" if x < tiny else f"{x:.{digits}f}{unit}"


def daisy_phrases(d: dict) -> list[str]:
    """The DaISy rows of the identification table: ours and SIPPY's best stable model."""
    cd, rob = d["daisy"]["cd_player_arm"], d["daisy"]["robot_arm"]
    assert cd["stable"] and rob["stable"]
    assert (cd["method"], cd["order"], rob["method"], rob["order"]) == ("po-moesp", 4, "pbsid", 10)
    peer = d["daisy_sippy"]

    def sippy(name):
        meth, n = peer[name]["best"].split("/")
        assert peer[name]["best_fit_percent"] == max(
            v for v in peer[name]["fits"].values() if v is not None)
        return f"{peer[name]['best_fit_percent']:.1f} % (SIPPY {meth}, n = {n})"

    assert cd["validation_fit_percent"] > peer["cd_player_arm"]["best_fit_percent"]
    assert rob["validation_fit_percent"] > peer["robot_arm"]["best_fit_percent"]
    return [f"last 1/3 validate) | {cd['validation_fit_percent']:.1f} % (PO-MOESP, n = 4) | "
            f"{sippy('cd_player_arm')} |",
            f"| DaISy robot arm, validation fit | {rob['validation_fit_percent']:.1f} % "
            f"(PBSID, n = 10) | {sippy('robot_arm')} |"]


def circle_phrases(d: dict) -> list[str]:
    """The circle-mission table (t > 500 s of 700 s)."""
    c = d["circle"]
    assert all(r["t_run_s"] == 700.0 and r["t_min_s"] == 500.0 for r in c.values())
    assert c["fossen"]["rpm"] == c["fossen_current"]["rpm"] == 1525.0
    assert c["prestero"]["rpm"] == 1500.0 and c["fossen_current"]["current"] == [0.3, 0.7]

    def row(r, ct_digits):
        return f"| {_upto(r['cross_track_rms'], ct_digits)} | {_upto(r['depth_rms'], 2)} |"

    return [f"| `remus100-fossen`, 1525 rpm {row(c['fossen'], 2)}",
            f"| `remus100-fossen` with a 0.3 m/s current (direction 0.7 rad) "
            f"{row(c['fossen_current'], 1)}",
            f"| `remus100-prestero`, 1500 rpm {row(c['prestero'], 1)}"]


def other_simulator_phrases(d: dict) -> list[str]:
    """The "logs from other simulators" paragraph: the PVS log's held-out free run and the
    Prestero logs' 1 s-ahead prediction (three seeds) and true-simulator replay."""
    pvs, pre = d["other_simulators"]["pvs"], d["other_simulators"]["prestero"]
    assert pvs["duration_s"] == 1500.0 and pvs["model"] == "AUVLiftedModel"
    assert [r["seed"] for r in pre] == [3, 4, 5]
    assert all(r["model"] == "AUVLiftedModel" for r in pre)
    assert all(r["free_run_finite"] for r in pre)                 # "stays bounded"
    assert max(r["replay_fit_percent"]["u"] for r in pre) < -900.0  # "below −900 % on u"
    f = pvs["free_run_fit_percent"]

    def rng(c):
        v = [r["predict_1s_fit_percent"][c] for r in pre]
        return f"{c} {_range(min(v), max(v), 0)} %"

    return [f"The held-out free run scores u {f['u']:.1f} %, q {f['q']:.1f} % and "
            f"r {f['r']:.1f} %.",
            "its fit falls below −900 % on u",
            f"a 1 s-ahead prediction of {rng('u')}, {rng('q')} and {rng('r')} (three seeds)"]


@pytest.mark.parametrize("check", ["daisy", "circle", "other-simulators"])
def test_readme_results_numbers(check):
    d = _load("docs/results/readme-extra.json")
    phrases = {"daisy": daisy_phrases, "circle": circle_phrases,
               "other-simulators": other_simulator_phrases}[check](d)
    text = _readme()
    for phrase in phrases:
        assert phrase in text, f"README lacks {phrase!r} (docs/results/readme-extra.json)"


def test_small_errors_are_shown_as_below_the_last_digit():
    assert _upto(0.0021, 2) == "< 0.01 m" and _upto(0.0081, 2) == "0.01 m"
    assert _upto(0.6496, 1) == "0.6 m" and _upto(0.68, 1) == "0.7 m"


# ----------------------------------------------------------------------- bench/realdata.py
def _benchmarks_md() -> str:
    return re.sub(r"\s+", " ", (ROOT / "docs" / "benchmarks.md").read_text())


def _mv(x, digits: int = 2) -> str:
    """An RMS as the pages show it (mV), or "diverges" for a run without a finite error."""
    return "diverges" if x is None else f"{x:.{digits}f}"


def _pct(x, digits: int = 1) -> str:
    return "diverges" if x is None else _minus(f"{x:.{digits}f}")


def _uvr(fit: dict) -> str:
    return " / ".join(_pct(fit[c]) for c in ("u", "v", "r"))


def _rel(x) -> str:
    return "—" if x is None else _minus(f"{x:+.1f}") + " %"


SB_TESTS = ("test_multisine", "test_arrow_full", "test_arrow_no_extrapolation")
SB_ARROWS = ("test_arrow_full", "test_arrow_no_extrapolation")


def realdata_doc_phrases(d: dict) -> list[str]:
    """The rows of docs/benchmarks.md, "Measured data sets", from bench/results/realdata.json."""
    assert d["config"]["quick"] is False
    sb, wh, em, kv = d["silverbox"], d["wiener_hammerstein"], d["emps"], d["kvlcc2"]
    out = []
    # Silverbox: the standard split, the named configuration, the published figures
    for key, what in (("defaults", "auvsid defaults"), ("named", "named")):
        r = sb["standard_split"][key]
        out.append(f"| {what}: {r['label']} | "
                   + " | ".join(_mv(r["rms_mv"][t]) for t in SB_TESTS) + " |")
    cfg = sb["standard_split"]["named"]["config"]
    assert cfg == {"method": "narx", "na": 3, "nb": 4, "nk": 0, "degree": 3,
                   "nonlinear_lags": 3}                          # the configuration the page names
    for p in sb["published"]:                  # as published, with the source's digits
        if p.get("verified", True):
            out.append(f"| {p['model']} ({p['cite']}) | "
                       + " | ".join(f"{p['rms_mv'][t]:g}" if t in p["rms_mv"] else "—"
                                    for t in SB_TESTS) + " |")
    amount = sb["training_amount"]
    for pct, r in amount["percent_of_estimation_multisines"].items():
        a, b = r["samples"]
        out.append(f"| {pct} % (samples {a}:{b}) | {r['label']} | "
                   + " | ".join(_mv(r["rms_mv"][t]) for t in SB_ARROWS) + " |")
    ratio = amount["max_over_min"]
    out.append("| max / min | | " + " | ".join(
        "—" if ratio[t] is None else f"{ratio[t]:.2f}" for t in SB_ARROWS) + " |")
    # Wiener-Hammerstein
    n_wh = format(wh["train_samples_used"], ",").replace(",", " ")
    for key, what in (("defaults", "auvsid defaults"), ("named", "named")):
        r = wh[key]
        out.append(f"| {what}: {r['label']} | {n_wh} | {_mv(r['test_rms_mv'])} | "
                   f"{_pct(r['test_fit_percent'])} % |")
    assert wh["named"]["chosen_on"] == "last 20 % of the training part"   # as the page says
    grid = sorted({(g["config"]["order"], g["config"]["harmonics"]) for g in wh["named"]["grid"]})
    out.append(f"orders {', '.join(str(n) for n in sorted({g[0] for g in grid}))} and "
               f"harmonics {', '.join(str(h) for h in sorted({g[1] for g in grid}))}")
    # EMPS
    m = em["defaults"]["metrics"]
    est, val = m["estimation"], m["validation"]
    ref = em["published"]["relative_position_error_in_loop_percent"]
    out += [f"| auvsid defaults ({em['defaults']['label']}) in the known loop: relative "
            f"position error | {est['in_loop_relative_position_error_percent']:.4f} % | "
            f"{val['in_loop_relative_position_error_percent']:.4f} % |",
            f"| the same model in the known loop: RMS | {est['in_loop_rms_mm']:.3f} mm | "
            f"{val['in_loop_rms_mm']:.3f} mm |",
            f"| the same model, open-loop free run: RMS | {est['free_run_open_loop_rms_mm']:.2f}"
            f" mm | {val['free_run_open_loop_rms_mm']:.2f} mm |",
            f"| the same model, one-step prediction: RMS | {1e3 * est['one_step_rms_mm']:.2f} µm"
            f" | {1e3 * val['one_step_rms_mm']:.2f} µm |",
            f"| reference model (IDIM-LS) in the known loop: relative position error | "
            f"{ref['estimation']:.4f} % | {ref['validation']:.4f} % |"]
    law = em["controller_law_relative_residual_percent"]
    out.append(f"reproduces the recorded `vir` to {law['estimation']:.1f} % (estimation) and "
               f"{law['validation']:.1f} % (validation)")
    # KVLCC2: leave one zig-zag out, then the turning circles
    for name, f in kv["leave_one_out"].items():
        out.append(f"| {name} | {f['label']} | {_uvr(f['defaults_fit_percent'])} | "
                   f"{_uvr(f['ls5_fit_percent'])} |")
    for name, r in kv["in_sample"]["runs"].items():   # the ceiling: fitted on all four
        out.append(f"| {name} | {_uvr(r['defaults'])} | {_uvr(r['ls5'])} | {_uvr(r['vehicle'])} |")
    ceil = kv["in_sample"]["summary"]
    # the page's claim, checked against the file
    assert all(ceil[m]["r"]["min"] < 93 or ceil[m]["v"]["min"] < 88 for m in ceil)
    out.append("None of them fits every zig-zag to r ≥ 93 % and v ≥ 88 % even on the data "
               "it was fitted on")
    tc = kv["turning_circles"]
    for name, r in tc["runs"].items():
        for fig, unit, scale, digits in (("tactical_diameter", "m", 1.0, 0),
                                         ("steady_turning_rate", "deg/s", 180 / 3.141592653589793,
                                          3)):
            e = r["relative_error_percent"][fig]

            def val_(lab, r=r, fig=fig, scale=scale, digits=digits):
                if "error" in r[lab]:        # a free run the divergence guard stopped
                    return "diverges"
                v = r[lab].get(fig)
                return "—" if v is None else _minus(f"{scale * v:.{digits}f}")

            def cell(lab, e=e, val_=val_):
                v = val_(lab)
                return v if v == "diverges" else f"{v} ({_rel(e[lab])})"

            out.append(f"| {name} | {fig.replace('_', ' ')} ({unit}) | {val_('recorded')} | "
                       f"{cell('integrated_recorded_uvr')} | {cell('defaults')} | "
                       f"{cell('ls5')} |")
    out.append(f"identified on the four zig-zags ({tc['label']})")
    return out


def realdata_readme_phrases(d: dict) -> list[str]:
    """The README's paragraph on the measured data sets."""
    sb = d["silverbox"]["standard_split"]["defaults"]["rms_mv"]
    ratio = d["silverbox"]["training_amount"]["max_over_min"]["test_arrow_full"]
    kv = d["kvlcc2"]["leave_one_out_summary"]
    em = d["emps"]["defaults"]["metrics"]["validation"]
    ref = d["emps"]["published"]["relative_position_error_in_loop_percent"]["validation"]

    narx = next(p for p in d["silverbox"]["published"] if p["model"] == "polynomial NARX")
    wh = d["wiener_hammerstein"]["defaults"]["test_rms_mv"]

    def span(key, c):
        return f"{_range(kv[key][c]['min'], kv[key][c]['max'], 0)} %"

    return [f"Silverbox (standard split) free-runs the full arrow at {_mv(sb['test_arrow_full'])}"
            f" mV RMS and the arrow without extrapolation at "
            f"{_mv(sb['test_arrow_no_extrapolation'])} mV (published polynomial NARX: "
            f"{narx['rms_mv']['test_arrow_full']:g} / "
            f"{narx['rms_mv']['test_arrow_no_extrapolation']:g} mV)",
            f"the Wiener–Hammerstein 2009 test part at {_mv(wh)} mV RMS",
            f"trained on 50 %, 75 % or 100 % of the estimation multisines its full-arrow RMS "
            f"varies by a factor {ratio:.2f}",
            f"the held-out zig-zag at r {span('defaults_fit_percent', 'r')} and v "
            f"{span('defaults_fit_percent', 'v')} (the five-term least-squares manoeuvring "
            f"model: r {span('ls5_fit_percent', 'r')}, v {span('ls5_fit_percent', 'v')})",
            f"a relative position error of {em['in_loop_relative_position_error_percent']:.4f} %"
            f" on the validation record (the benchmark's reference model: {ref:.4f} %)"]


@pytest.mark.parametrize("page", ["docs/benchmarks.md", "README.md"])
def test_realdata_numbers_are_the_recorded_ones(page):
    d = _load("bench/results/realdata.json")
    if page == "README.md":
        text, phrases = _readme(), realdata_readme_phrases(d)
        assert "docs/benchmarks.md#measured-data-sets" in text
    else:
        text, phrases = _benchmarks_md(), realdata_doc_phrases(d)
    for phrase in phrases:
        assert phrase in text, f"{page} lacks {phrase!r} (bench/results/realdata.json)"


def test_realdata_rows_follow_the_file():
    """A changed number in the file changes the rendered row (the check can fail)."""
    r = {"label": "NARX na=3 nb=4 nk=0 degree 3",
         "rms_mv": {"test_multisine": 0.286, "test_arrow_full": 0.3998,
                    "test_arrow_no_extrapolation": None}}
    row = "| x: {} | ".format(r["label"]) + " | ".join(_mv(r["rms_mv"][t]) for t in SB_TESTS)
    assert row == "| x: NARX na=3 nb=4 nk=0 degree 3 | 0.29 | 0.40 | diverges"
    assert _uvr({"u": -137.214, "v": 41.39, "r": 93.04}) == "\u2212137.2 / 41.4 / 93.0"
    assert _rel(-3.26) == "\u22123.3 %" and _rel(35.32) == "+35.3 %" and _rel(None) == "—"


# ------------------------------------------------------------- identification of any vehicle
def vehicle_identification_rows(d: dict) -> list[str]:
    """The README table of `identify(..., vehicle=NAME)` (Other vehicles): per vehicle the
    lowest fit over the seeds on each excited velocity, clean and at 20 dB."""
    rows: dict = {}
    for c in d["cases"]:
        r = rows.setdefault(c["vehicle"], {"clean": {}, "eiv20db": {}, "excited": c["excited"],
                                           "minutes": c["duration_s"] / 60})
        for k in c["excited"]:
            r[c["noise"]][k] = min(r[c["noise"]].get(k, np.inf), c["fit_percent"][k])

    def cell(r, noise):
        return " / ".join(f"{r[noise][k]:.1f}" for k in r["excited"]) + " %"

    return [f"| `{v}` ({r['minutes']:.0f} min) | {' / '.join(r['excited'])} | "
            f"{cell(r, 'clean')} | {cell(r, 'eiv20db')} |" for v, r in rows.items()]


def test_vehicle_identification_table_follows_the_file():
    d = _load("bench/results/vehicle_identification.json")
    assert {c["seed"] for c in d["cases"]} == {0, 1}   # "seeds 0 and 1"
    text = _readme()
    for row in vehicle_identification_rows(d):
        assert row in text, f"README lacks {row!r} (bench/results/vehicle_identification.json)"


# ----------------------------------------- the classic families against SIPPY; uncertainty
def polynomial_uncertainty_phrases(poly: dict, unc: dict) -> list[str]:
    """The README sentence under the uncertainty paragraph (Identification)."""
    same = [c for c in poly["cases"] if c["same_estimator"]]
    other = {c["family"]: c for c in poly["cases"] if not c["same_estimator"]}
    speed = [c["speedup"] for c in poly["cases"]]
    cases = unc["cases"] + unc["refined"]
    eig = [c["eigenvalue_coverage_all"] for c in cases if c["eigenvalue_coverage_all"]
           is not None]
    free = [c["free_run_coverage_pointwise"] for c in cases]
    runs = {c["runs"] for c in cases}
    assert len(runs) == 1 and set(other) == {"ARMAX", "BJ"}
    sw = unc["sandwich_vs_white"]
    return [
        f"On the same data as SIPPY {poly['config']['sippy_unipi']} (`bench/polynomial.py`), "
        f"ARX and SIPPY's `OPT` ARMAX and OE agree with it to "
        f"{max(c['max_abs_coefficient_difference'] for c in same):.0e} in the largest "
        f"coefficient ({len(same)} cases), and auvsid is {min(speed):.0f}–{max(speed):.0f}× "
        f"faster in the same run; SIPPY's default ARMAX (iterated least squares, stopped "
        f"before the prediction-error optimum) and its BJ are other estimators "
        f"({other['ARMAX']['max_abs_coefficient_difference']:.0e} and "
        f"{other['BJ']['max_abs_coefficient_difference']:.0e} apart).",
        f"In M = {runs.pop()} simulated runs per case (`bench/uncertainty.py`: state "
        f"regressions, a Hammerstein regression, NARX, ARX, OE and a model refined by "
        f"`auvsid.refine`), the 95 % eigenvalue regions hold every true eigenvalue in "
        f"{100 * min(eig):.1f}–{100 * max(eig):.1f} % of the runs and the free-run bands the "
        f"noise-free output at {100 * min(free):.1f}–{100 * max(free):.1f} % of the samples; "
        f"with coloured residuals the sandwich's interval covers "
        f"{100 * sw['coverage_sandwich']:.1f} % where the white formula's covers "
        f"{100 * sw['coverage_white']:.1f} %.",
    ]


def test_polynomial_and_uncertainty_sentence_follows_the_files():
    phrases = polynomial_uncertainty_phrases(_load("bench/results/polynomial.json"),
                                             _load("bench/results/uncertainty.json"))
    text = _readme()
    for phrase in phrases:
        assert re.sub(r"\s+", " ", phrase) in text, f"README lacks {phrase!r}"


# ------------------------------------------------------------------ prediction-error refinement
def refine_row(d: dict) -> str:
    """The README table's row of `identify(refine=True)` on the DaISy CD player arm."""
    r, base = d["identify_cd_player"]["refine"], d["identify_cd_player"]["defaults"]
    assert r["refined"] and not base["refined"]
    names = {"pbsid": "PBSID", "po-moesp": "PO-MOESP", "eiv": "EIV", "moesp": "MOESP"}
    return (f"| the same with `identify(refine=True)` (orders chosen on the first 2/3 only) | "
            f"{r['validation_fit_percent']:.1f} % ({names.get(r['method'], r['method'])}, "
            f"n = {r['order']}, refined by its simulation error; defaults "
            f"{base['validation_fit_percent']:.1f} %) | |")


def test_refine_row_follows_the_file():
    row = refine_row(_load("bench/results/refine.json"))
    assert row in _readme(), f"README lacks {row!r} (bench/results/refine.json)"


def refine_silverbox_sentence(d: dict) -> str:
    """The README sentence on the refined Silverbox models (bench/refine.py)."""
    pf, pn = d["silverbox"]["polynomial_feedback"]["rms_mv"], d["silverbox"]["pnlss"]["rms_mv"]
    sf = d["silverbox"]["sampled_feedback"]
    assert sf["rms_mv"]["test_arrow_full"] <= 0.3 and sf["refinement"]["accepted"]
    return (f"Refined by their own simulation error (`bench/refine.py`), a polynomial nonlinear "
            f"state-space model (`auvsid.identify.PNLSS`, two states, monomials of degree 2–3 "
            f"in both equations; Paduart et al. 2010) free-runs the Silverbox full arrow at "
            f"{pn['test_arrow_full']:.2f} mV and the arrow without extrapolation at "
            f"{pn['test_arrow_no_extrapolation']:.2f} mV, and the Hammerstein model with "
            f"polynomial output feedback refined by `auvsid.refine` at "
            f"{pf['test_arrow_full']:.2f} / {pf['test_arrow_no_extrapolation']:.2f} mV. "
            f"With the feedback's same-sample feedthrough and one past sample of it "
            f"(`auvsid.refine(model, u, y, feedback=\"sampled-cubic\")`, {sf['n_states']} states), "
            f"the same Hammerstein-with-feedback model reaches "
            f"{sf['rms_mv']['test_arrow_full']:.2f} / "
            f"{sf['rms_mv']['test_arrow_no_extrapolation']:.2f} mV.")


def test_refine_silverbox_sentence_follows_the_file():
    phrase = refine_silverbox_sentence(_load("bench/results/refine.json"))
    assert phrase in _readme(), f"README lacks {phrase!r} (bench/results/refine.json)"


# ------------------------------------------------------------------ calibration (auvsid.calibrate)
def calibrate_sentence(cal: dict, sens: dict) -> str:
    """The README sentences on calibrating REMUS 100 (bench/calibrate.py, bench/sensitivity.py)."""
    rt, no, cv, lg = cal["round_trip"], cal["noisy"], cal["coverage"], cal["long_log"]
    assert not cal["config"]["quick"] and rt["exact"]["all_identifiable"]
    assert cv["scheduler"] == "dask" and cv["n_ok"] == cv["runs"] and not cv["failed"]
    prior = no["prior_unseen_fit_percent"]
    return (f"noise-free, the six come back to {rt['exact']['max_relative_error']:.0e} of "
            f"their values; with 30 dB errors-in-variables noise on inputs and outputs and "
            f"process noise on two 60 s logs (seven coefficients), to "
            f"{100 * no['max_relative_error']:.1f} %, and the calibrated simulator free-runs an "
            f"unseen log at {no['unseen_fit_excited_min']:.1f} % or better on u, v, w, q and r "
            f"(the prior: u {prior['u']:.1f} %, q {prior['q']:.1f} %). Over {cv['runs']} logs of "
            f"{cv['log_s']:.0f} s with the same noise ({len(cv['free'])} coefficients), run one "
            f"per task on a {cv['n_workers']}-worker Dask cluster, the 95 % intervals cover the "
            f"true coefficients in {100 * cv['coverage']:.1f} % of the "
            f"{cv['runs'] * len(cv['free'])} cases (Wilson 95 % interval "
            f"{100 * cv['coverage_interval'][0]:.1f}–{100 * cv['coverage_interval'][1]:.1f} %). "
            f"A {lg['minutes']:.0f}-minute 10 Hz log "
            f"with {lg['n_free']} free coefficients calibrates in {lg['seconds']:.0f} s; "
            f"{lg['n_identifiable']} of them are determined, to "
            f"{100 * lg['max_relative_error_identifiable']:.1f} %, the others held at the "
            f"prior and named. The exact Jacobian is {sens['ratio_fd_over_exact']:.1f}× "
            f"faster than forward differences at {sens['config']['k']} directions on a "
            f"{sens['config']['minutes']:.0f}-minute log")


def test_calibrate_sentence_follows_the_files():
    cal, sens = _load("bench/results/calibrate.json"), _load("bench/results/sensitivity.json")
    assert sens["values_bitwise_simulate"]
    phrase = calibrate_sentence(cal, sens)
    assert phrase in _readme(), f"README lacks {phrase!r} (bench/results/calibrate.json)"


def sensitivity_cost_sentence(sens: dict) -> str:
    """docs/theory/calibration.md's paragraph on what the exact Jacobian costs
    (bench/sensitivity.py)."""
    st, pc, cfg = sens["stage_ns"], sens["piece_ns"], sens["config"]
    k, F, c1, cd = cfg["k"], st["one_run"], st["exact_k1"], st["exact_per_direction"]
    target = sens["target_ratio"]
    assert sens["values_bitwise_simulate"] and not sens["meets_target"]
    # the cost model of the bench, and the fixed cost 10x would need at k directions
    assert abs((k + 1) * F / (c1 + (k - 1) * cd) - sens["ratio_fd_over_exact"]) < 0.25 * sens[
        "ratio_fd_over_exact"]
    need = (k + 1) * F / target - (k - 1) * cd
    terms = {x: pc[x] for x in ("actuators", "coriolis_rigid_and_added",
                                "damping_lift_crossflow", "kinematics", "restoring")}
    tsum = sum(terms.values())
    return (f"On the {cfg['minutes']:.0f}-minute log of `bench/sensitivity.py` ({cfg['n_steps']} "
            f"RK4 steps, k = {k} directions) the exact Jacobian takes {sens['exact_s']:.2f} s "
            f"and forward differences {sens['fd_s']:.2f} s (k + 1 runs of "
            f"{sens['one_run_s']:.3f} s): {sens['ratio_fd_over_exact']:.1f}× faster. Per RK4 "
            f"stage, one simulator stage costs {F:.0f} ns; the exact route {c1:.0f} ns with one "
            f"direction ({c1 / F:.1f} simulator stages: the values, the term Jacobians — "
            f"actuators {terms['actuators']:.0f}, Coriolis and centripetal "
            f"{terms['coriolis_rigid_and_added']:.0f}, damping, lift and cross-flow "
            f"{terms['damping_lift_crossflow']:.0f}, kinematics {terms['kinematics']:.0f}, "
            f"restoring {terms['restoring']:.0f} ns — and the composition with M⁻¹ and the "
            f"lane passes, {sens['framework_k1_ns']:.0f} ns) and {cd:.0f} ns for each further "
            f"direction ({cd / F:.3f} of a stage). The ratio at k directions is about "
            f"(k + 1) · {F:.0f} / ({c1:.0f} + (k − 1) · {cd:.0f}), {target:g}× from k ≈ "
            f"{sens['k_for_target_ratio']}. At k = {k}, {target:g}× would need the fixed cost "
            f"at {need:.0f} ns ({need / F:.1f} simulator stages): all the Jacobian adds to the "
            f"values within {need - F:.0f} ns, where the term Jacobians alone take "
            f"{tsum:.0f} ns ({tsum / F:.1f} right-hand-side evaluations) and no piece more than "
            f"{max(terms.values()) / F:.1f}. A {target:g}× ratio at {k} directions is not "
            f"reached")


def test_sensitivity_cost_sentence_follows_the_file():
    phrase = sensitivity_cost_sentence(_load("bench/results/sensitivity.json"))
    doc = _calibration_doc()
    assert phrase in doc, f"docs/theory/calibration.md lacks {phrase!r}"
    sens = _load("bench/results/sensitivity.json")
    short = (f"{sens['target_ratio']:g}× only from about {sens['k_for_target_ratio']} "
             "directions")
    assert short in _readme(), f"README lacks {short!r} (bench/results/sensitivity.json)"


def vehicles_calibration_sentence(d: dict) -> str:
    """The README sentence on the other vehicles' calibration round trips
    (bench/calibrate_vehicles.py)."""
    names = {"torpedo-fossen": "the four-fin torpedo", "bluerov2-heavy": "the BlueROV2 Heavy",
             "kvlcc2-mmg": "the KVLCC2 MMG ship"}
    parts = []
    for v, r in d["vehicles"].items():
        assert r["route"].startswith("auvsid.calibrate") and r["noisy"]["all_identifiable"]
        parts.append(f"{names[v]} ({len(r['free'])} coefficients): noise-free "
                     f"{r['noise_free']['max_relative_error']:.0e}, noisy "
                     f"{100 * r['noisy']['max_relative_error']:.1f} %, unseen free run "
                     f"{r['unseen']['fit_excited_min']:.1f} % or better on "
                     f"{', '.join(r['excited'])}")
    return "The same round trip on the other layouts: " + "; ".join(parts)


def test_vehicles_calibration_sentence_follows_the_file():
    phrase = vehicles_calibration_sentence(_load("bench/results/calibrate_vehicles.json"))
    assert phrase in _readme(), f"README lacks {phrase!r} (bench/results/calibrate_vehicles.json)"


def mismatch_sentence(d: dict) -> str:
    """The README sentences on calibrating Fossen's REMUS file on Prestero's logs
    (bench/calibrate_mismatch.py)."""
    t, p, c = d["true"], d["prior"], d["calibrated"]
    sp = d["steady_speed_1500rpm"]
    assert not d["acceptance"]["met_reflight"] and not d["acceptance"]["true_met_replay"]
    return (f"Prestero's file flies at {sp['true']:.2f} m/s at 1500 rpm where Fossen's flies at "
            f"{sp['prior']:.2f} m/s, and it is unstable in pitch, so its logs are flown under "
            f"the autopilots. Replaying an unseen log open loop in 15 s windows, even the true "
            f"file reaches only u / q / r {_fits(t['replay_15s'])} %; re-flying the mission "
            f"under the same autopilot it reaches {_fits(t['reflight'])} %, Fossen's file "
            f"{_fits(p['reflight'])} %. Calibrated from Fossen's file by multiple shooting "
            f"({c['n_free']} free coefficients, {c['n_windows']} windows of 3 s with their "
            f"measured initial states), the data residual falls from "
            f"{p['scaled_rms_train']:.0f} to {c['scaled_rms_train']:.1f} noise levels "
            f"(the true file: {t['scaled_rms_train']:.1f}), but the re-flight reaches only "
            f"{_fits(c['reflight'])} %")


def test_mismatch_sentence_follows_the_file():
    phrase = mismatch_sentence(_load("bench/results/calibrate_mismatch.json"))
    assert phrase in _readme(), f"README lacks {phrase!r} (bench/results/calibrate_mismatch.json)"


def start_sentence(d: dict) -> str:
    """The README and docs/theory/calibration.md sentences on the start of a calibration
    where the prior is poor (bench/calibrate_start.py)."""
    c3, c10 = d["cases"]["x3"], d["cases"]["x10"]
    s = c10["starts"]
    for k in ("shooting", "auv-aware", "subspace"):
        assert "error" not in s[k]

    def det(r):
        return (f"{r['unseen_fit_excited_min']:.1f} % and determines {r['n_identifiable']} "
                f"coefficients to within {100 * r['max_relative_error_identifiable']:.1f} %")

    plain = f"{s['prior']['unseen_fit_excited_min']:.1f}".replace("-", "\u2212")
    return (f"A prior ten times off on {len(d['config']['free'])} REMUS 100 coefficients (two "
            f"{d['config']['log_s']:.0f} s logs with 30 dB errors-in-variables and process "
            f"noise; `bench/calibrate_start.py`): output error from the prior does not get away "
            f"from it (the calibrated simulator free-runs an unseen log at {plain} % on the "
            f"worst of u, v, w, q and r). Started by multiple shooting on "
            f"{d['config']['start_window_s']:g} s windows of the logs it reaches "
            f"{det(s['shooting'])}; started from the prediction of the AUV-aware model "
            f"identified on the same logs, {det(s['auv-aware'])}; from a PBSID subspace "
            f"model's, {det(s['subspace'])}. Three times off, the plain fit already reaches "
            f"{c3['starts']['prior']['unseen_fit_excited_min']:.1f} %")


def test_start_sentence_follows_the_file():
    d = _load("bench/results/calibrate_start.json")
    phrase = start_sentence(d)
    assert phrase in _readme(), f"README lacks {phrase!r} (bench/results/calibrate_start.json)"
    doc = _calibration_doc()
    assert phrase in doc, "docs/theory/calibration.md lacks the start sentence"


def test_readme_kvlcc2_twin_follows_the_file():
    """The README's sentence on the calibrated MMG twin (bench/kvlcc2_twin.py's phrases)."""
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    import kvlcc2_twin

    ph = kvlcc2_twin.doc_phrases(_load("bench/results/kvlcc2_twin.json"),
                                 _load("bench/results/realdata.json"))
    text = _readme()
    for k in (0, 3, 4, 5):
        assert ph[k] in text, f"README lacks {ph[k]!r} (bench/results/kvlcc2_twin.json)"


def coverage_vehicles_sentence(d: dict) -> str:
    """docs/theory/calibration.md's sentence on the Monte Carlo coverage beyond REMUS 100
    (bench/calibrate_coverage_vehicles.py)."""
    v = d["vehicles"]
    t, b, r = v["torpedo-fossen"], v["bluerov2-heavy"], v["remus100-fossen"]
    assert not (t["under_covers"] or b["under_covers"] or r["under_covers"])
    assert min(t["coverage"], b["coverage"], r["coverage"]) >= 0.90

    def cov(x):
        lo, hi = x["coverage_interval"]
        return (f"{100 * x['coverage']:.1f} % of {x['intervals']} intervals (Wilson "
                f"{100 * lo:.1f}–{100 * hi:.1f} %; {x['runs']} logs of {x['log_s']:.0f} s)")

    def data(x):
        return f"{100 * x['diagnosis']['lag_rules']['data']['coverage']:.1f} %"

    def sd(x):
        return f"{x['diagnosis']['lag_rules']['data']['std_normalised_error']:.2f}"

    def pv(x, k):
        return f"{100 * x['verdict']['paired_variants'][k]['coverage_variant']:.1f} %"

    def pm(x, k):
        return f"{100 * x['verdict']['paired_variants'][k]['coverage_main']:.1f} %"

    worst = max(t["verdict"]["max_abs_mean_z_over_standard_error"],
                b["verdict"]["max_abs_mean_z_over_standard_error"])
    npn = "no_process_noise"
    return (f"the four-fin torpedo {cov(t)}, the BlueROV2 Heavy {cov(b)}, REMUS 100 on the same "
            f"runner {cov(r)}. On the same runs the data's window alone at 1.96, the rule "
            f"before the fixed-b one, covers {data(t)}, {data(b)} and {data(r)}: the shortfall "
            f"is spread, not bias — the normalised errors (estimate − truth) / σ then have "
            f"standard deviations {sd(t)} and {sd(b)} (REMUS {sd(r)}) and means within "
            f"{worst:.1f} standard errors of 0 — from the colour the process noise gives a free "
            f"run's error, which the short window misses. Switching the process noise off on "
            f"the first {t['verdict']['paired_variants'][npn]['runs']} and "
            f"{b['verdict']['paired_variants'][npn]['runs']} seeds, the fixed-b intervals cover "
            f"{pv(t, npn)} and {pv(b, npn)} (with it: {pm(t, npn)} and {pm(b, npn)}). REMUS's "
            f"fixed-b intervals over-cover: they are conservative where the data's window "
            f"already sufficed")


def test_coverage_vehicles_sentence_follows_the_file():
    phrase = coverage_vehicles_sentence(_load("bench/results/calibrate_coverage_vehicles.json"))
    doc = _calibration_doc()
    assert phrase in doc, f"docs/theory/calibration.md lacks {phrase!r}"
    v = _load("bench/results/calibrate_coverage_vehicles.json")["vehicles"]
    dl = {k: 100 * v[k]["diagnosis"]["lag_rules"]["data"]["coverage"]
          for k in ("torpedo-fossen", "bluerov2-heavy")}
    readme = (f"the same study covers {100 * v['torpedo-fossen']['coverage']:.1f} % and "
              f"{100 * v['bluerov2-heavy']['coverage']:.1f} % (with the data's lag window alone "
              f"at 1.96: {dl['torpedo-fossen']:.1f} % and {dl['bluerov2-heavy']:.1f} %)")
    assert readme in _readme(), f"README lacks {readme!r}"
    # the fixed-b window's share, as the engine has it
    from auvsid.calibrate.result import FIXED_B

    share = f"a Bartlett window of at least {100 * FIXED_B:.0f} % of a log"
    assert share in _readme(), f"README lacks {share!r} (auvsid.calibrate.result.FIXED_B)"
    for phrase in (f"or {100 * FIXED_B:.0f} % of a log's samples, whichever is wider",
                   f"L = max(L_data, ⌊{FIXED_B:g} N/m⌋)"):
        assert phrase in doc, f"docs/theory/calibration.md lacks {phrase!r} (FIXED_B)"


def glider_sentence(d: dict) -> str:
    """The README sentence on the Slocum glider (bench/glider.py)."""
    a = d["acceptance"]
    fold = d["splits"]["chronological"]["folds"][0]
    assert a["met"]
    return (f"calibrating the steady flight model's parasitic drag and mass on dive cycles "
            f"{fold['train_cycles'][0]}–{fold['train_cycles'][-1]} predicts the vertical speed "
            f"of cycles {fold['test_cycles'][0]}–{fold['test_cycles'][-1]} at "
            f"{100 * a['auvsid_test_rms_w']:.2f} cm/s RMS, as `gliderflight` "
            f"{d['config']['gliderflight']} does on the same split "
            f"({100 * a['gliderflight_test_rms_w']:.2f} cm/s)")


def test_glider_sentence_follows_the_file():
    phrase = glider_sentence(_load("bench/results/glider.json"))
    assert phrase in _readme(), f"README lacks {phrase!r} (bench/results/glider.json)"
