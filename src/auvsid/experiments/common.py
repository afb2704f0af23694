"""Pieces shared by the three cases: the compared methods, scoring, figures.

Every case compares the same kinds of method on the same record:

- ``literal`` — the seed's construction as printed (raw trigonometric bases with their
  constant terms, ζ(y) containing the output itself, ``seed_literal=True``);
- ``seed_corrected`` — the seed's Hammerstein structure with the corrections of
  ``docs/theory/hammerstein.md`` (constants removed, deflated feedback basis, N2 = 0);
- ``auv`` — auvsid's default for AUV body-velocity data, the AUV-aware lifted model of
  ``docs/theory/auv-model.md`` chosen by ``auvsid.identify(u, y, dt)``: the headline method.

A method that fails (an error, or a free run that diverges) is reported as such with its
reason; it never stops the reproduction.
"""

from __future__ import annotations

import copy
import re
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure

from auvsid.metrics import fit_percent

__all__ = ["CaseResult", "MethodResult", "OUTPUTS", "SCORED", "evaluate", "plot_predictions",
           "plot_singular_values", "plot_curves", "curves_caption", "failure_in_words"]

OUTPUTS = ("u", "v", "w", "p", "q", "r")
#: the outputs the seed shows (surge speed, pitch rate, yaw rate; Figs. 4–9)
SCORED = ("u", "q", "r")
_IDX = [OUTPUTS.index(c) for c in SCORED]
_UNIT = {"u": ("m/s", 1.0), "v": ("m/s", 1.0), "w": ("m/s", 1.0),
         "p": ("deg/s", 180 / np.pi), "q": ("deg/s", 180 / np.pi), "r": ("deg/s", 180 / np.pi)}


@dataclass
class MethodResult:
    """One method on one record."""

    key: str
    label: str
    ok: bool
    fit_percent: dict = field(default_factory=dict)
    fit_percent_all: dict = field(default_factory=dict)
    y_sim: np.ndarray | None = None
    model: object = None
    estimator: object = None
    seconds: float = 0.0
    reason: str = ""
    warnings: list = field(default_factory=list)

    def summary(self) -> dict:
        out = {"label": self.label, "ok": self.ok, "seconds": round(self.seconds, 2)}
        if self.fit_percent:
            out["fit_percent"] = self.fit_percent
        if self.reason:
            out["reason"] = self.reason
        if self.warnings:
            out["warnings"] = self.warnings[:5]
        return out


@dataclass
class CaseResult:
    """What a case hands to the report: metrics, tables, figures, notes and configuration."""

    name: str
    title: str
    metrics: dict
    methods: dict
    figures: list = field(default_factory=list)     # (id, Figure, caption)
    tables: list = field(default_factory=list)      # (id, rows, caption)
    notes: list = field(default_factory=list)
    config: dict = field(default_factory=dict)


def evaluate(key: str, label: str, fit: Callable, u_val, y_true, n_id: int) -> MethodResult:
    """Fit with ``fit()`` (returns an object with ``simulate(u)``, and optionally ``model_``)
    and score the free run from rest over the record on the samples from ``n_id`` on.

    ``y_true`` are the noise-free outputs (the score measures the model, not the noise).
    """
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            fitted = fit()
            y_sim = np.asarray(fitted.simulate(u_val), dtype=float)
        except Exception as exc:  # a failing method is a result, not a crash
            return MethodResult(key, label, False, {c: None for c in SCORED},
                                seconds=time.perf_counter() - t0,
                                reason=failure_in_words(exc),
                                warnings=_messages(caught))
    seconds = time.perf_counter() - t0
    model = getattr(fitted, "model_", fitted)
    res = MethodResult(key, label, True, y_sim=y_sim, model=model, estimator=fitted,
                       seconds=seconds, warnings=_messages(caught))
    tail = y_sim[n_id:]
    if not np.all(np.isfinite(tail)):
        first = int(np.argmax(~np.all(np.isfinite(y_sim), axis=1)))
        res.ok = False
        res.reason = (f"the free run from rest diverged at sample {first} (the identified "
                      "model's closed feedback loop is unstable on these inputs)")
        res.fit_percent = {c: None for c in SCORED}
        return res
    f = fit_percent(np.asarray(y_true)[n_id:], tail)
    res.fit_percent = {c: round(float(f[OUTPUTS.index(c)]), 2) for c in SCORED}
    res.fit_percent_all = {c: round(float(f[i]), 2) for i, c in enumerate(OUTPUTS)}
    return res


def failure_in_words(exc: Exception) -> str:
    """Why a method failed, for a reader: what went wrong in the method, not the exception's
    class (the records themselves are finite and checked before any method runs).

    >>> failure_in_words(ValueError("lo contains NaN"))[:61]
    'the method failed: a value it computed became NaN or infinite'
    >>> failure_in_words(np.linalg.LinAlgError("Singular matrix"))[:52]
    'the method failed: a matrix it has to invert is sing'
    """
    msg = " ".join(str(exc).split())
    if isinstance(exc, np.linalg.LinAlgError):
        return ("the method failed: a matrix it has to invert is singular (the data do not "
                "determine its parameters)")
    if re.search(r"\bnan\b|\binf\b|non-finite|not finite", msg, re.IGNORECASE):
        return (f"the method failed: a value it computed became NaN or infinite ({msg}); the "
                "record itself is finite")
    if isinstance(exc, MemoryError):
        return "the method failed: it ran out of memory"
    return f"the method failed: {msg}"


def _messages(caught) -> list[str]:
    seen: list[str] = []
    for w in caught:
        msg = f"{w.category.__name__}: {' '.join(str(w.message).split())}"
        if msg not in seen:
            seen.append(msg)
    return seen


def plot_predictions(t, y_true, results: list[MethodResult], n_id: int, title: str) -> Figure:
    """Predicted vs true u, q, r and the prediction errors (the seed's Figs. 4–9)."""
    fig = Figure(figsize=(12, 8), layout="constrained")
    axes = fig.subplots(len(SCORED), 2, sharex=True)
    for row, c in enumerate(SCORED):
        j = OUTPUTS.index(c)
        unit, scale = _UNIT[c]
        ax, ax_e = axes[row]
        ax.plot(t, y_true[:, j] * scale, color="k", lw=1.2, label="true")
        for i, res in enumerate(results):
            if res.y_sim is None:
                continue
            ax.plot(t, res.y_sim[:, j] * scale, lw=0.9, color=f"C{i}", label=res.label)
            ax_e.plot(t, (res.y_sim[:, j] - y_true[:, j]) * scale, lw=0.8, color=f"C{i}",
                      label=res.label)
        for a in (ax, ax_e):
            a.axvline(t[n_id], color="0.4", ls=":", lw=1, label="start of validation")
            a.set_xlabel("t [s]")
            a.legend(fontsize=6, loc="upper right")
        ax.set_ylabel(f"{c} [{unit}]")
        ax_e.set_ylabel(f"error in {c} [{unit}]")
        if row == 0:
            ax.set_title("free run from rest (dotted line: start of validation)")
            ax_e.set_title("prediction error")
    # keep the scale readable when a method runs away
    for row, c in enumerate(SCORED):
        j = OUTPUTS.index(c)
        lo, hi = np.min(y_true[:, j]), np.max(y_true[:, j])
        pad = 0.5 * (hi - lo) + 1e-9
        axes[row][0].set_ylim((lo - pad) * _UNIT[c][1], (hi + pad) * _UNIT[c][1])
        axes[row][1].set_ylim(-(hi - lo) * _UNIT[c][1], (hi - lo) * _UNIT[c][1])
    fig.suptitle(title)
    return fig


def plot_singular_values(series: dict, title: str) -> Figure:
    """Normalised singular values (log scale) used to choose the order, per method."""
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    for i, (label, (sv, order)) in enumerate(series.items()):
        sv = np.asarray(sv, dtype=float)
        k = np.arange(1, sv.size + 1)
        ax.semilogy(k, sv / sv[0], "o-", ms=3, color=f"C{i}", label=f"{label} (order {order})")
        if order:
            ax.axvline(order + 0.5, color=f"C{i}", ls=":", lw=1)
    ax.set_xlabel("singular value index k")
    ax.set_ylabel("σ_k / σ_1 [–]")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


#: the experiments' channels, as the figures name them (commands, then body velocities)
_CHANNEL_NAMES = (("n_rpm", "delta_r", "delta_s"), ("u", "v", "w", "p", "q", "r"))


def plot_curves(model, title: str, names=_CHANNEL_NAMES) -> Figure | None:
    """The separated static nonlinearity curves of a model
    (:func:`auvsid.report.figures.plot_static_curves`); None for a model without curves.

    A model fitted on bare arrays carries generic channel names (``u0``, ``y0`` ...); the
    experiments know their channels, so such a model is drawn under ``names`` (input names,
    output names), which gives every axis its quantity and unit (rpm, deg, m/s, deg/s).
    """
    from auvsid.report.figures import plot_static_curves

    if model is None or not hasattr(model, "nonlinearities"):
        return None
    u_names, y_names = (list(getattr(model, a, None) or []) for a in ("u_names", "y_names"))
    if (names is not None and u_names == [f"u{j}" for j in range(len(names[0]))]
            and y_names == [f"y{j}" for j in range(len(names[1]))]):
        model = copy.copy(model)  # the caller's model keeps its own names
        model.u_names, model.y_names = list(names[0]), list(names[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return plot_static_curves(model, title)


def curves_caption(model, what: str) -> str:
    """The caption of :func:`plot_curves` for ``model`` (what its panels draw)."""
    if hasattr(model, "lifting"):
        return (f"Separated static curves of {what} (rank-1 separation, "
                "docs/theory/hammerstein.md): each line is the curve's contribution to the "
                "next value of one output, in that output's unit (mean removed).")
    return (f"Separated static curves of {what} (rank-1 separation, "
            "docs/theory/hammerstein.md): each curve's shape (its scale is arbitrary); "
            "shaded: outside the range of the identification data.")
