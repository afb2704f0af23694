"""The report of a calibration (:func:`auvsid.calibrate.calibrate`): a self-contained
``report.html`` a vehicle engineer hands on with the calibrated file.

Sections: the coefficients (estimate against prior, σ, identifiable or held at the prior),
the identifiability analysis (singular values of the scaled Jacobian, the undetermined
combinations and the manoeuvre that would determine each), the correlations of the
estimates, the free-run fits of every log (calibrated and prior, with the 95 % band of the
coefficients' uncertainty), and the residual tests (whiteness, and independence of the
commands), then the provenance.

>>> import numpy as np
>>> from auvsid.sim import Simulator
>>> from auvsid.calibrate import calibrate
>>> from auvsid.report.calibration import calibration_report
>>> cmd = np.tile([1200.0, 0.1, 0.0], (400, 1)); cmd[200:, 1] = -0.1
>>> log = Simulator("remus100-fossen", dt=0.05).run(cmd)
>>> cal = calibrate(log, "remus100-fossen", ["damping.linear[5]"], jacobian="fd")
>>> rep = calibration_report(cal)
>>> rep.n_tables, rep.n_figures  # coefficients, fits, residual tests; three figures
(3, 3)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from auvsid.calibrate.result import window_text
from auvsid.metrics import cross_correlation_test, whiteness_test
from auvsid.report.figures import channel_label
from auvsid.report.html import Report

__all__ = ["calibration_report", "write_calibration_report"]

#: two-sided 95 % normal quantile: the band of the free runs
_Z95 = 1.959963984540054
#: residual-test lags (at most; fewer on a short log)
_MAX_LAG = 25
#: the scaled singular value a direction needs to count as determined (the engine's rule)
_DETERMINED = 10.0


def _pct(a: float, b: float) -> float | None:
    """100 (a / b - 1), None where b is 0."""
    return None if b == 0 else 100.0 * (a / b - 1.0)


def coefficient_rows(cal) -> list[dict]:
    """One table row per free coefficient: prior, estimate, change, σ, identifiable."""
    rows = []
    for n in cal.names:
        est, pri, sig = cal.estimates[n], cal.prior_values[n], cal.sigma[n]
        rows.append({
            "coefficient": n, "prior": f"{pri:.6g}", "estimate": f"{est:.6g}",
            "change %": _pct(est, pri),
            "σ": f"{sig:.3g}" if math.isfinite(sig) else "inf",
            "σ / |estimate| %": (100.0 * sig / abs(est) if est != 0 and math.isfinite(sig)
                                 else None),
            "identifiable": bool(cal.identifiable[n]),
            "undetermined part": float(cal.loading[n]),
        })
    return rows


def fit_rows(cal) -> list[dict]:
    """One row per (log, channel): free-run fit of the calibrated vehicle and of the prior,
    the noise level and the mean half-width of the 95 % coefficient band."""
    from auvsid.metrics import fit_percent

    rows = []
    for name, run in cal.runs.items():
        with np.errstate(all="ignore"):
            f_pri = np.atleast_1d(fit_percent(run["y"], run["y_prior"]))
        for j, c in enumerate(run["channels"]):
            _, unit, scale = channel_label(c)
            fp = float(f_pri[j])
            half = scale * _Z95 * float(run["std"][:, j].mean())
            rows.append({
                "log": name, "channel": c, "unit": unit,
                "fit % calibrated": cal.fit[name][c],  # the calibration's own
                "fit % prior": fp if math.isfinite(fp) else None,
                "noise level": f"{scale * float(run['noise_level'][j]):.3g}",
                "95 % band half-width (mean)": f"{half:.3g}",
            })
    return rows


def residual_tests(cal, max_lag: int = _MAX_LAG) -> dict:
    """Whiteness and command-independence tests of each log's free-run residuals.

    Returns
    -------
    dict log -> (whiteness_test dict, cross_correlation_test dict)
    """
    out = {}
    for name, run in cal.runs.items():
        e = np.asarray(run["y"]) - np.asarray(run["y_hat"])
        n = e.shape[0]
        lag = min(int(max_lag), n // 2 - 1)
        if lag < 1 or not np.all(np.isfinite(e)):
            continue
        out[name] = (whiteness_test(e, lag), cross_correlation_test(run["commands"], e, lag))
    return out


def residual_rows(tests: dict, cal) -> list[dict]:
    rows = []
    for name, (white, cross) in tests.items():
        run = cal.runs[name]
        for j, c in enumerate(run["channels"]):
            row = {"log": name, "channel": c,
                   "Ljung-Box p": float(white["p_value"][j]),
                   "white": bool(white["white"][j])}
            for a, an in enumerate(run["command_names"]):
                row[f"independent of {an} (p)"] = float(cross["p_value"][j, a])
            rows.append(row)
    return rows


def plot_singular_values(cal) -> Figure:
    """The scaled Jacobian's singular values against the threshold of a determined
    direction (log scale)."""
    s = np.asarray(cal.singular_values, dtype=float)
    fig = Figure(figsize=(7.0, 3.0), layout="constrained")
    ax = fig.subplots()
    idx = np.arange(1, s.size + 1)
    ok = s >= _DETERMINED
    ax.semilogy(idx[ok], np.maximum(s[ok], 1e-16), "o", color="C0", label="determined")
    if (~ok).any():
        ax.semilogy(idx[~ok], np.maximum(s[~ok], 1e-16), "x", color="C3",
                    label="held at the prior")
    ax.axhline(_DETERMINED, color="k", ls="--", lw=0.8, label=f"threshold {_DETERMINED:g}")
    ax.set_xlabel("direction (strongest first)")
    ax.set_ylabel("scaled singular value")
    ax.legend(fontsize=8)
    return fig


def plot_correlation(cal) -> Figure | None:
    """The estimates' correlation matrix (None for a single coefficient)."""
    p = len(cal.names)
    if p < 2:
        return None
    R = np.array([[cal.correlation[a][b] for b in cal.names] for a in cal.names])
    size = min(9.0, 2.5 + 0.35 * p)
    fig = Figure(figsize=(size, size * 0.85), layout="constrained")
    ax = fig.subplots()
    im = ax.imshow(np.nan_to_num(R), vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(p), cal.names, rotation=90, fontsize=7)
    ax.set_yticks(range(p), cal.names, fontsize=7)
    ax.set_xlabel("coefficient")
    ax.set_ylabel("coefficient")
    fig.colorbar(im, ax=ax, label="correlation")
    return fig


def plot_run(name: str, run: dict) -> Figure:
    """A log's measured channels, the prior's and the calibrated vehicle's free runs, the
    latter with its 95 % coefficient band."""
    t, y = run["t"], run["y"]
    chans = run["channels"]
    stride = max(1, len(t) // 2000)  # display only: keeps the inlined SVG small
    fig = Figure(figsize=(9.0, 1.6 * len(chans) + 0.8), layout="constrained")
    axes = fig.subplots(len(chans), 1, sharex=True, squeeze=False)[:, 0]
    for j, (ax, c) in enumerate(zip(axes, chans, strict=True)):
        label, _, scale = channel_label(c)
        ts = t[::stride]
        ax.plot(ts, scale * y[::stride, j], color="0.6", lw=0.8, label="measured")
        ax.plot(ts, scale * run["y_prior"][::stride, j], color="C1", lw=0.8, ls="--",
                label="prior")
        yh = scale * run["y_hat"][::stride, j]
        half = scale * _Z95 * run["std"][::stride, j]
        ax.plot(ts, yh, color="C0", lw=0.9, label="calibrated")
        ax.fill_between(ts, yh - half, yh + half, color="C0", alpha=0.3, lw=0,
                        label="95 % band")
        ax.set_ylabel(label, fontsize=8)
    axes[0].legend(loc="upper right", fontsize=7, ncols=4)
    axes[-1].set_xlabel("t [s]")
    title = f"{name}: free runs"
    if stride > 1:
        title += f" (every {stride}th sample plotted)"
    fig.suptitle(title)
    return fig


def plot_residual_acf(tests: dict, cal) -> Figure:
    """Residual autocorrelation of every log and channel, with the 95 % band of white
    noise."""
    fig = Figure(figsize=(9.0, 3.2), layout="constrained")
    ax = fig.subplots()
    bound = 0.0
    for name, (white, _) in tests.items():
        acf = white["acf"]
        lags = np.arange(acf.shape[1])
        for j, c in enumerate(cal.runs[name]["channels"]):
            lab = c if len(tests) == 1 else f"{name}: {c}"
            ax.plot(lags[1:], acf[j, 1:], marker=".", lw=0.7, label=lab)
        bound = max(bound, white["bound"])
    ax.axhspan(-bound, bound, color="0.85", label="white-noise 95 % band")
    ax.set_xlabel("lag [samples]")
    ax.set_ylabel("autocorrelation")
    ax.legend(fontsize=7, ncols=3)
    return fig


def calibration_report(cal, *, max_lag: int = _MAX_LAG) -> Report:
    """The report of a calibration, as a :class:`auvsid.report.html.Report`.

    Parameters
    ----------
    cal : Calibration
        The result of :func:`auvsid.calibrate.calibrate`.
    max_lag : int
        Most lags of the residual tests (fewer on a log shorter than 2 max_lag samples).

    Returns
    -------
    Report
        ``.write(path)`` writes the page; ``.render()`` returns it.
    """
    prov = cal.provenance
    n_id = sum(bool(v) for v in cal.identifiable.values())
    logs = ", ".join(f"{d['name']} ({d['samples']} samples at {d['dt']:g} s)"
                     for d in prov["logs"])
    rep = Report(f"auvsid calibrate: {cal.prior.name}")
    opt = prov["optimiser"]
    rep.paragraph(
        f"Prior {cal.prior.name}; logs {logs}; {len(cal.names)} free coefficients, "
        f"{cal.n_determined} directions of their space determined, {n_id} coefficients "
        f"identifiable on their own; output error through the simulator with the "
        f"{prov['options']['jacobian']} Jacobian, {opt['nfev']} evaluations in the last fit "
        f"({opt['message']}); {prov['seconds']:.1f} s.")
    rep.heading("Coefficients", anchor="coefficients")
    win = prov.get("covariance", {}).get("window")
    colour = "" if not win else f" ({window_text(win)})"
    rep.table(coefficient_rows(cal), table_id="coefficients",
              caption="estimate against prior; σ from the Gauss-Newton covariance with the "
                      f"residuals' colour{colour}; a coefficient not identifiable is held at "
                      "the prior along its undetermined part, with the prior's σ")
    if cal.at_sign_bound:
        rep.paragraph("At the sign bound (1 % of the prior's magnitude on its side of zero): "
                      + ", ".join(cal.at_sign_bound) + ". The logs push these coefficients "
                      "across zero, which the vehicle file's structure forbids; their values "
                      "are the bound, not estimates, and the structure may lack a term the "
                      "data need.")
    rep.heading("Identifiability", anchor="identifiability")
    rep.paragraph(prov["identifiability_rule"] + ".")
    rep.figure(plot_singular_values(cal), figure_id="singular-values",
               caption="singular values of the noise- and parameter-scaled Jacobian, "
                       "nuisance (initial states, currents) projected out")
    if cal.combinations:
        rep.table([{"combination of relative changes": c["text"],
                    "singular value": float(c["singular_value"]),
                    "suggested manoeuvre": c["suggestion"]} for c in cal.combinations],
                  caption="poorly determined combinations (weakest first), held at the prior",
                  table_id="combinations")
    else:
        rep.paragraph("The logs determine every direction of the free set.")
    if cal.suggestions:
        rep.table([{"coefficient": n, "suggested manoeuvre": s}
                   for n, s in cal.suggestions.items()],
                  caption="what would determine each coefficient that is not identifiable",
                  table_id="suggestions")
    fig = plot_correlation(cal)
    if fig is not None:
        rep.heading("Correlations", anchor="correlations")
        R = cal.correlation
        strong = [{"coefficient": a, "with": b, "correlation": R[a][b]}
                  for i, a in enumerate(cal.names) for b in cal.names[i + 1:]
                  if math.isfinite(R[a][b]) and abs(R[a][b]) > 0.9]
        if strong:
            rep.table(strong, caption="pairs correlated beyond 0.9: the logs tell their "
                                      "combination better than each", table_id="strong")
        rep.figure(fig, caption="correlation of the estimates", figure_id="correlation")
    rep.heading("Free runs", anchor="fits")
    rep.table(fit_rows(cal), table_id="fits",
              caption="free-run fit % (100 (1 - |y - ŷ| / |y - mean y|)) from the estimated "
                      "initial state and current; the band holds the coefficients' "
                      "uncertainty, not the measurement or process noise")
    for name, run in cal.runs.items():
        rep.figure(plot_run(name, run), caption=f"{name}: measured, prior and calibrated "
                                                "free runs (shaded: 95 % coefficient band)")
    tests = residual_tests(cal, max_lag)
    if tests:
        rep.heading("Residual tests", anchor="residuals")
        rep.paragraph(
            "Free-run (output-error) residuals are coloured whenever the vehicle has process "
            "noise — the model is not asked to predict the disturbance — so a failed "
            "whiteness test alone is no fault; the covariance accounts for the colour "
            "(Newey-West). Dependence on the commands is: it points at a structure the "
            "vehicle file lacks.")
        rep.table(residual_rows(tests, cal), table_id="residual-tests",
                  caption="Ljung-Box whiteness test and input-residual cross-correlation "
                          "test (p-values; 5 % level)")
        rep.figure(plot_residual_acf(tests, cal), figure_id="residual-acf",
                   caption="autocorrelation of the free-run residuals")
    rep.heading("Provenance", anchor="provenance")
    rep.config({k: v for k, v in prov.items() if k != "selection"}, caption="provenance")
    if prov.get("selection"):
        sel = prov["selection"]
        rep.config({"rule": sel.get("rule"), "chosen": sel.get("chosen"),
                    "candidates": sel.get("candidates")}, caption="choice of the free set")
    return rep


def write_calibration_report(cal, path, *, max_lag: int = _MAX_LAG) -> Path:
    """Write :func:`calibration_report` to ``path`` (``report.html``); returns the path."""
    return calibration_report(cal, max_lag=max_lag).write(Path(path))
