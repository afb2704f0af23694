"""Case 1 (seed §4.2): open loop, no noise, sums of sinusoids, O-MOESP with 4 harmonics.

Protocol (stated in the report): the Case 1 design of :func:`auvsid.signals.case1_design`
drives ``remus100-fossen`` from rest for ``duration`` s (commands designed with a weak
pitch/depth hold, then replayed open loop, :mod:`auvsid.experiments.data`), logged at 10 Hz.
The first 60 % identifies; every model then runs free from rest over the whole record on
the commands alone, and the fit % is scored on the last 40 %, which identification never
saw. The same is done for the seed's literal reading of the design (one sinusoid per
actuator).
"""

from __future__ import annotations

import numpy as np

from auvsid.experiments.common import (
    SCORED,
    CaseResult,
    curves_caption,
    evaluate,
    plot_curves,
    plot_predictions,
    plot_singular_values,
)
from auvsid.experiments.data import open_loop_record

__all__ = ["run_case1", "batch_methods", "singular_values"]

ID_FRACTION = 0.6


def batch_methods(harmonics: int, order: int = 6, horizon: int = 10) -> list[tuple]:
    """(key, label, fit(u, y, dt)) of the compared batch methods (module docstring of
    :mod:`auvsid.experiments.common`)."""
    from auvsid.identify import MOESP, identify  # identify includes the AUV strategy

    def moesp(literal):
        def fit(u, y, dt):
            return MOESP(order=order, horizon=horizon, variant="ordinary", harmonics=harmonics,
                         feedback_harmonics=harmonics, seed_literal=literal).fit(u, y, dt=dt)
        return fit

    def default(u, y, dt):
        return identify(u, y, dt=dt)

    return [
        ("literal", f"seed-literal O-MOESP, {harmonics} harmonics", moesp(True)),
        ("seed_corrected", f"O-MOESP, deflated feedback basis, {harmonics} harmonics",
         moesp(False)),
        ("auv", "auvsid default: AUV-aware lifted model", default),
    ]


class Fitted:
    """Adapter: an estimator's model simulated from rest on the commands."""

    def __init__(self, est):
        self.est = est

    @property
    def model_(self):
        return getattr(self.est, "model_", self.est)

    def simulate(self, u):
        return self.model_.simulate(u)


def run_case1(duration: float = 1500.0, seed: int = 0, harmonics: int = 4,
              vehicle: str = "remus100-fossen", progress=None) -> CaseResult:
    """Run Case 1 and return its metrics, figures and tables.

    Parameters
    ----------
    duration : float
        Record length in s (the quick reproduction uses a shorter one).
    seed : int
    harmonics : int
        Harmonics of the seed-structure bases (the seed's N = 4).
    vehicle : str
    progress : callable, optional
        ``progress(text)`` is called before each long step.

    Returns
    -------
    CaseResult
    """
    say = progress or (lambda text: None)
    designs = {"rich": False, "literal": True}
    records, results = {}, {}
    from auvsid import signals

    for dname, literal in designs.items():
        say(f"case 1: simulating the {dname} sinusoid design")
        rec = open_loop_record(vehicle, duration, design=signals.case1_design(literal),
                               seed=seed)
        records[dname] = rec
        n_id = rec.split_index(ID_FRACTION)
        results[dname] = {}
        for key, label, fit in batch_methods(harmonics):
            say(f"case 1 ({dname} design): {label}")
            results[dname][key] = evaluate(
                key, label,
                lambda fit=fit, rec=rec, n_id=n_id: Fitted(fit(rec.u[:n_id], rec.y[:n_id],
                                                                rec.dt)),
                rec.u, rec.y_clean, n_id)
    main = results["rich"]
    metrics = {
        "fit_percent": main["auv"].fit_percent,
        "method": main["auv"].label,
        "literal": {"fit_percent": main["literal"].fit_percent, "method": main["literal"].label},
        "methods": {k: r.summary() for k, r in main.items()},
        "single_sine_design": {k: r.summary() for k, r in results["literal"].items()},
        "validation_segment": _segment(records["rich"]),
    }
    rec = records["rich"]
    n_id = rec.split_index(ID_FRACTION)
    figs = [("case1-predictions",
             plot_predictions(rec.t, rec.y_clean, list(main.values()), n_id,
                              "Case 1: open loop, noise-free (seed Figs. 4–6)"),
             "Case 1: surge speed u, pitch rate q and yaw rate r, free run from rest, and the "
             "prediction errors (seed Figs. 4–6). Identification on the samples left of the "
             "dotted line, validation right of it.")]
    lit = records["literal"]
    figs.append(("case1-literal-design",
                 plot_predictions(lit.t, lit.y_clean, list(results["literal"].values()),
                                  lit.split_index(ID_FRACTION),
                                  "Case 1, seed-literal design: one sinusoid per actuator"),
                 "The paper's most literal reading of the Case 1 inputs (one sinusoid per "
                 "actuator): each channel is excited at one frequency and amplitude."))
    sv = singular_values(main.values())
    if sv:
        figs.append(("case1-singular-values",
                     plot_singular_values(sv, "Case 1: singular values behind the order"),
                     "Normalised singular values of the MOESP variants; the dotted line marks "
                     "the order used."))
    for key in ("auv", "seed_corrected"):
        curve = plot_curves(main[key].model,
                            f"Case 1: separated static curves of {main[key].label}")
        if curve is not None:
            figs.append((f"case1-curves-{key}", curve,
                         curves_caption(main[key].model, f"the {main[key].label} model")))
    rows = _table(main) + [{"method": f"[single-sine design] {r.label}", **_row(r)}
                           for r in results["literal"].values()]
    notes = [
        "Case 1 design (sums of sinusoids, the seed gives no numbers): "
        + design_in_words(signals.case1_design(False)),
        f"Validation: {metrics['validation_segment']}; free run from rest on the commands alone.",
    ]
    for r in main.values():
        if not r.ok:
            notes.append(f"{r.label}: {r.reason}.")
    return CaseResult("case1", "Case 1 — open loop, no noise (seed §4.2)", metrics,
                      results, figs, [("case1-table", rows, "Case 1: free-run fit % on the "
                                       "validation segment")], notes,
                      {"duration_s": duration, "seed": seed, "harmonics": harmonics,
                       "vehicle": vehicle, "identification_fraction": ID_FRACTION,
                       "design": signals.case1_design(False)})


def design_in_words(design: dict) -> str:
    """One sentence per actuator of a sum-of-sinusoids design (rpm and degrees).

    >>> design_in_words({"n_rpm": {"offset": 1150.0, "amplitudes": [150.0],
    ...                            "periods": [151.0]}})
    'propeller 1150 rpm ± (150) rpm, periods 151 s.'
    """
    names = {"n_rpm": ("propeller", "rpm", 1.0), "delta_r": ("rudder", "°", 180.0 / np.pi),
             "delta_s": ("stern plane", "°", 180.0 / np.pi)}
    parts = []
    for ch, d in design.items():
        name, unit, sc = names.get(ch, (ch, "", 1.0))
        amps = ", ".join(f"{a * sc:g}" for a in d["amplitudes"])
        per = ", ".join(f"{p:g}" for p in d["periods"])
        off = f"{d['offset'] * sc:g} {unit} " if d.get("offset") else ""
        parts.append(f"{name} {off}± ({amps}) {unit}, periods {per} s")
    return "; ".join(parts) + "."


def singular_values(results) -> dict:
    """{label: (singular values, order)} of the subspace methods among ``results``."""
    out = {}
    for r in results:
        est = getattr(r.estimator, "est", None)
        sv = getattr(est, "singular_values_", None)
        if sv is not None and r.model is not None:
            out[r.label] = (np.asarray(sv)[:30], r.model.n_states)
    return out


def _segment(rec) -> str:
    n_id = rec.split_index(ID_FRACTION)
    return (f"t = {rec.t[n_id]:.1f}–{rec.t[-1]:.1f} s (last {100 * (1 - ID_FRACTION):.0f} % of "
            f"the record, {rec.t.size - n_id} samples at {1 / rec.dt:g} Hz)")


def _row(r) -> dict:
    out = {c: r.fit_percent.get(c) for c in SCORED}
    out["status"] = "ok" if r.ok else r.reason
    out["time s"] = round(r.seconds, 1)
    return out


def _table(results: dict) -> list[dict]:
    return [{"method": r.label, **_row(r)} for r in results.values()]

