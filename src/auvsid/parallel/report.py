"""Summary of a Monte Carlo study: bias and spread of the eigenvalues and of the fit vs N.

Per cell (method, noise level σ_u or input SNR, N) over its M_ok successful runs, with
λ̂_(i) the estimates sorted by real part and λ_(i) the true ones:

* eigenvalue bias  b_i = mean_r Re λ̂_(i) - Re λ_(i);  ``eig_bias_max`` = max_i |b_i|;
* eigenvalue spread s_i = std_r Re λ̂_(i) (ddof 1);  ``eig_std_max`` = max_i s_i;
* ``eig_err_max_mean`` = mean_r max|Δλ| (optimal matching);
* fit: mean and std of the validation fit %, and the fit deficit 100 - mean fit.

The figure plots, log-log against N, the eigenvalue bias (solid) and spread (dashed) per
method, and the fit deficit and spread, one column per σ_u, with an N^-1/2 reference line
(the rate of a consistent estimator's spread).  A vehicle study has no true eigenvalues: its
summary and figure have the fit only.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["level", "plot_summary", "summarize"]


def level(row) -> tuple[str, float]:
    """The noise axis of a row or cell: ("input_std", σ_u) or ("input_snr_db", dB)."""
    if row.get("input_std") is not None:
        return "input_std", row["input_std"]
    return "input_snr_db", row.get("input_snr_db")


def _label(kind: str, value) -> str:
    return f"input noise σ_u = {value:g}" if kind == "input_std" else \
        f"input SNR {value:g} dB"


def _cells(rows):
    cells: dict = {}
    for r in rows:
        cells.setdefault((r["method"], level(r), r["n_samples"]), []).append(r)
    return cells


def summarize(rows, true_eigs=None) -> dict:
    """Per-cell statistics of a study's rows (``ResultStore.table().to_pylist()``).

    Parameters
    ----------
    rows : list of dict
    true_eigs : array_like, shape (n,), optional
        True eigenvalues, recorded in the summary.

    Returns
    -------
    dict
        ``{"n_runs", "n_ok", "n_failed", "cells": [...], "true_eigenvalues"}``; each cell
        has method, input_std, n_samples, runs_ok, runs_failed, eig_bias (per sorted
        eigenvalue), eig_std, eig_bias_max, eig_std_max, eig_err_max_mean, fit_mean,
        fit_std, fit_deficit.

    Examples
    --------
    >>> rows = [dict(method="eiv", input_std=0.5, n_samples=100, status="ok",
    ...              eig_real=[0.3 + d, 0.8], eig_bias=[d, 0.0], eig_err_max=abs(d),
    ...              fit_percent=90.0 + 10 * d) for d in (-0.1, 0.1, 0.3)]
    >>> c = summarize(rows)["cells"][0]
    >>> round(c["eig_bias_max"], 6), round(c["eig_std_max"], 6), c["runs_ok"]
    (0.1, 0.2, 3)
    """
    cells = []
    n_ok = n_failed = 0
    for (meth, (kind, su), n), rs in sorted(_cells(rows).items(),
                                            key=lambda kv: (kv[0][1], kv[0][0], kv[0][2])):
        ok = [r for r in rs if r["status"] == "ok"]
        n_ok += len(ok)
        n_failed += len(rs) - len(ok)
        cell = {"method": meth, "input_std": None, "input_snr_db": None, kind: su,
                "n_samples": n, "runs_ok": len(ok), "runs_failed": len(rs) - len(ok)}
        if ok and all(r.get("eig_bias") is not None for r in ok):
            bias = np.array([r["eig_bias"] for r in ok], dtype=float)
            b = bias.mean(axis=0)  # b_i = mean_r Re λ̂_(i) - Re λ_(i)
            s = bias.std(axis=0, ddof=1) if len(ok) > 1 else np.full(b.shape, np.nan)
            cell.update(
                eig_mean=np.array([r["eig_real"] for r in ok], float).mean(axis=0).tolist(),
                eig_bias=b.tolist(), eig_std=s.tolist(),
                eig_bias_max=float(np.abs(b).max()), eig_std_max=float(np.max(s)),
                eig_err_max_mean=float(np.mean([r["eig_err_max"] for r in ok])))
        if ok:
            fit = np.array([r["fit_percent"] for r in ok], dtype=float)
            fit = fit[np.isfinite(fit)]
            cell.update(
                fit_mean=float(fit.mean()) if fit.size else math.nan,
                fit_std=float(fit.std(ddof=1)) if fit.size > 1 else math.nan,
                fit_deficit=float(100.0 - fit.mean()) if fit.size else math.nan,
                fit_diverged=int(len(ok) - fit.size))
        cells.append(cell)
    out = {"n_runs": n_ok + n_failed, "n_ok": n_ok, "n_failed": n_failed, "cells": cells}
    if true_eigs is not None:
        lam = np.asarray(true_eigs, dtype=complex)
        lam = lam[np.lexsort((lam.imag, lam.real))]
        out["true_eigenvalues"] = lam.real.tolist()
    return out


def _ref_line(ax, ns, anchor):
    """N^-1/2 through ``anchor`` at the smallest N."""
    ns = np.array(sorted(ns), dtype=float)
    if not (np.isfinite(anchor) and anchor > 0):
        return
    ax.plot(ns, anchor * np.sqrt(ns[0] / ns), color="0.5", lw=1, ls=":",
            label=r"$\propto N^{-1/2}$")  # a N0^(1/2) N^(-1/2)


def plot_summary(summary: dict, title: str = ""):
    """Figure of bias and spread vs N per method (2 rows x one column per σ_u).

    Parameters
    ----------
    summary : dict
        From :func:`summarize`.
    title : str

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> cells = [dict(method=m, input_std=0.5, n_samples=n, runs_ok=2, eig_bias_max=b / n**.5,
    ...               eig_std_max=1 / n**.5, fit_deficit=5.0, fit_std=1.0)
    ...          for m, b in (("eiv", 0.1), ("po-moesp", 9.0)) for n in (1000, 4000)]
    >>> fig = plot_summary({"cells": cells})
    >>> len(fig.axes)
    2
    """
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    cells = [c for c in summary["cells"] if c.get("runs_ok")]
    levels = sorted({level(c) for c in cells}, key=lambda kv: kv[1]) or [("input_std", 0.0)]
    methods = list(dict.fromkeys(c["method"] for c in cells))
    eig = any("eig_bias_max" in c for c in cells)  # a vehicle study has no eigenvalue rows
    fig, axes = plt.subplots(2 if eig else 1, len(levels),
                             figsize=(4.2 * len(levels), 6.4 if eig else 3.4), squeeze=False,
                             sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, lev in enumerate(levels):
        top, bot = (axes[0, j], axes[1, j]) if eig else (None, axes[0, j])
        ns_all = []
        for k, meth in enumerate(methods):
            cs = sorted((c for c in cells if c["method"] == meth and level(c) == lev),
                        key=lambda c: c["n_samples"])
            if not cs:
                continue
            ns = [c["n_samples"] for c in cs]
            ns_all += ns
            col = colours[k % len(colours)]
            if eig:
                top.plot(ns, [c.get("eig_bias_max", np.nan) for c in cs], "o-", color=col,
                         label=f"{meth} bias")
                top.plot(ns, [c.get("eig_std_max", np.nan) for c in cs], "s--", color=col,
                         mfc="none", label=f"{meth} std")
            bot.plot(ns, [c["fit_deficit"] for c in cs], "o-", color=col,
                     label=f"{meth} 100 − mean fit")
            bot.plot(ns, [c["fit_std"] for c in cs], "s--", color=col, mfc="none",
                     label=f"{meth} std fit")
        if ns_all and eig:
            n0 = min(ns_all)
            stds = [c["eig_std_max"] for c in cells if level(c) == lev
                    and c["n_samples"] == n0 and np.isfinite(c.get("eig_std_max", np.nan))]
            _ref_line(top, set(ns_all), float(np.median(stds)) if stds else np.nan)
        for ax in (top, bot) if eig else (bot,):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            ticks = sorted(set(ns_all))
            ax.set_xticks(ticks, [f"{n:,}".replace(",", " ") for n in ticks])
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axes[0, j].set_title(_label(*lev))
        bot.set_xlabel("N (samples)")
        if j == 0:
            if eig:
                top.set_ylabel("eigenvalue: max |bias|, max std")
            bot.set_ylabel("fit %: 100 − mean, std")
    for row in axes:
        row[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
