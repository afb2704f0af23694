"""Run the three cases and write ``metrics.json``, the figures and ``report.html``.

>>> from auvsid.experiments.reproduce import CASE_SETTINGS
>>> sorted(CASE_SETTINGS)
['full', 'quick']
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path

import numpy as np

import auvsid
from auvsid.report.html import Report

__all__ = ["CASE_SETTINGS", "TARGETS", "reproduce", "write_outputs"]

#: record lengths (s) of each case; quick keeps every protocol, with shorter records
CASE_SETTINGS = {
    "full": {"case1": 1500.0, "case2": 1500.0, "case3": 700.0},
    "quick": {"case1": 1000.0, "case2": 1000.0, "case3": 600.0},
}

#: the numbers the reproduction must reach (issue "Reproduce the paper's three experiments")
TARGETS = {
    "case1": ("fit_percent", 90.0, ">="),
    "case2": ("fit_percent", 85.0, ">="),
    "case3": ("trajectory_error_m.mean_after_calibration", 15.0, "<="),
}


def reproduce(out, quick: bool = False, seed: int = 0, progress=None) -> dict:
    """Run Cases 1–3 and write every output to ``out``; returns the metrics.

    Parameters
    ----------
    out : path-like
        Existing, writable directory.
    quick : bool
        Shorter records (the protocols are unchanged); about a third of the full run time.
    seed : int
        Seed of every simulation and noise stream.
    progress : callable, optional
        ``progress(text)`` before each long step.
    """
    from auvsid.experiments.case1 import run_case1
    from auvsid.experiments.case2 import run_case2
    from auvsid.experiments.case3 import run_case3

    settings = CASE_SETTINGS["quick" if quick else "full"]
    t0 = time.perf_counter()
    cases = [
        run_case1(settings["case1"], seed=seed, progress=progress),
        run_case2(settings["case2"], seed=seed, progress=progress),
        run_case3(settings["case3"], seed=seed, progress=progress),
    ]
    elapsed = time.perf_counter() - t0
    return write_outputs(Path(out), cases, {"quick": quick, "seed": seed, **settings},
                         elapsed)


def _get(d: dict, dotted: str):
    for part in dotted.split("."):
        d = d.get(part, {}) if isinstance(d, dict) else {}
    return d


#: what each target measures, in the report's words, and the unit of its numbers
TARGET_WORDS = {
    "case1": ("free-run fit of u, q, r on the validation segment", "%"),
    "case2": ("free-run fit of u, q, r of the final recursive model on the validation segment",
              "%"),
    "case3": ("mean distance between predicted and actual positions after the calibration",
              "m"),
}


def _verdict(case: str, metrics: dict) -> tuple[bool, str]:
    path, target, op = TARGETS[case]
    what, unit = TARGET_WORDS[case]
    value = _get(metrics, path)
    names = list(value) if isinstance(value, dict) else []
    values = list(value.values()) if isinstance(value, dict) else [value]
    if not values or any(v is None or not math.isfinite(v) for v in values):
        return False, f"{what}: not reached (the method gave no result: see its status below)"
    ok = all(v >= target for v in values) if op == ">=" else all(v <= target for v in values)
    shown = ", ".join((f"{n} " if n else "") + f"{v:.1f}"
                      for n, v in zip(names or [""] * len(values), values, strict=True))
    word = "at least" if op == ">=" else "at most"
    return ok, f"{what}: {shown} {unit} (target: {word} {target:g} {unit})"


def _environment() -> dict:
    import matplotlib
    import scipy

    from auvsid._numba import HAVE_NUMBA

    env = {"auvsid": auvsid.__version__, "python": platform.python_version(),
           "numpy": np.__version__, "scipy": scipy.__version__,
           "matplotlib": matplotlib.__version__, "numba": None, "platform": platform.platform()}
    if HAVE_NUMBA:
        import numba

        env["numba"] = numba.__version__
    return env


def write_outputs(out: Path, cases: list, config: dict, elapsed: float) -> dict:
    """metrics.json, figures/*.svg and *.png, report.html in ``out``."""
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    metrics: dict = {"auvsid_version": auvsid.__version__, "config": config,
                     "elapsed_s": round(elapsed, 1)}
    verdicts = {}
    for case in cases:
        metrics[case.name] = case.metrics
        verdicts[case.name] = _verdict(case.name, case.metrics)
    metrics["targets_met"] = {k: v[0] for k, v in verdicts.items()}

    rep = Report("auvsid — reproduction of Yan et al. (2014), §4")
    rep.paragraph(
        "The three identification experiments of the seed paper (Zheping Yan, Di Wu, Jiajia "
        "Zhou and Lichao Hao, \"Recursive subspace identification of AUV dynamic model under "
        "general noise assumption\", Mathematical Problems in Engineering, vol. 2014, "
        "Article ID 547539, 2014, §4) reproduced on auvsid's REMUS 100 simulator, with the "
        "numbers the paper shows only as figures. Each case compares the paper's construction as "
        "printed (seed-literal), the paper's structure with auvsid's corrections "
        "(docs/theory/hammerstein.md and docs/theory/recursive.md), and auvsid's AUV-aware "
        "lifted model (docs/theory/auv-model.md), which is the headline method.")
    rep.paragraph(
        "Why the seed's structure fails on an AUV (docs/theory/experiments.md, measured again "
        "here): "
        "the separable Hammerstein form f(u) + g(y) cannot represent the vehicle — fin forces "
        "scale with the square of the surge speed, the restoring moments act through the "
        "unmeasured attitude, and the propeller lags its command — so its identified models "
        "either fit poorly or run away in free run, corrected or not. The seed-literal "
        "construction adds its own failure: constant terms repeated in every basis make the "
        "data matrices rank deficient, and ζ(y) containing the output itself removes "
        "the state information MOESP reads (docs/theory/hammerstein.md). The AUV-aware model "
        "keeps the seed's idea (a linear system driven by static nonlinear features) with "
        "three physical ingredients: known actuator lags, attitude reconstructed from the "
        "rates, and u²-scheduled fin features.")
    rows = []
    for case in cases:
        ok, text = verdicts[case.name]
        rows.append({"case": case.title, "headline method": case.metrics.get("method"),
                     "result": text, "target met": ok})
    rep.heading("Headline numbers", anchor="headline")
    rep.table(rows, caption="Targets and results", table_id="headline-table")
    for case in cases:
        ok, text = verdicts[case.name]
        if not ok:
            rep.paragraph(f"{case.title}: the target is not reached ({text}). The per-method "
                          "table below gives each method's status and reason.", note=True)
    for case in cases:
        rep.heading(case.title, anchor=case.name)
        for note in case.notes:
            rep.paragraph(note)
        for tid, trows, caption in case.tables:
            rep.table(trows, caption=caption, table_id=tid)
        for fid, fig, caption in case.figures:
            rep.figure(fig, caption, figure_id=fid)
            fig.savefig(figdir / f"{fid}.svg", bbox_inches="tight")
            fig.savefig(figdir / f"{fid}.png", dpi=100, bbox_inches="tight")
    rep.heading("Configuration, seeds and versions", anchor="config")
    rep.config({"run": config, **{c.name: c.config for c in cases}}, "Resolved configuration")
    rep.config(_environment(), "Library versions")
    rep.paragraph(f"Run time: {elapsed:.0f} s.")
    metrics["environment"] = _environment()
    _write_json(out / "metrics.json", metrics)
    rep.write(out / "report.html")
    return metrics


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_clean(data), indent=2, sort_keys=False) + "\n")
    tmp.replace(path)
