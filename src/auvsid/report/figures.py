"""Figures of the report: simulation logs (inputs, velocities, trajectory) and the separated
static curves of an identified model; :func:`figure_problems` checks a figure for a reader
(every panel with axis labels, a legend where it draws more than one line, no empty panel).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot state,
so it works headless and in parallel workers.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_log", "plot_static_curves", "figure_problems", "channel_label"]

_DEG = 180.0 / np.pi

#: Display name, unit and scale (raw -> displayed) of the channels the models use.
_CHANNELS = {
    "n": ("propeller n", "rpm", 1.0), "n_rpm": ("propeller n", "rpm", 1.0),
    "delta_r": ("rudder δr", "deg", _DEG), "delta_s": ("stern plane δs", "deg", _DEG),
    "u": ("surge u", "m/s", 1.0), "v": ("sway v", "m/s", 1.0), "w": ("heave w", "m/s", 1.0),
    "p": ("roll rate p", "deg/s", _DEG), "q": ("pitch rate q", "deg/s", _DEG),
    "r": ("yaw rate r", "deg/s", _DEG), "phi": ("roll φ", "deg", _DEG),
    "theta": ("pitch θ", "deg", _DEG),
}
_OUTPUT_UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "p": "deg/s", "q": "deg/s", "r": "deg/s"}
_KIND = {"inputs": "input curve", "scheduled": "u²-scheduled fin curve",
         "attitude": "restoring curve", "feedback": "output-feedback curve"}


def channel_label(name: str, units=None) -> tuple[str, str, float]:
    """(axis label with unit, unit, scale from raw to displayed units) of a channel.

    >>> channel_label("delta_r")[:2]
    ('rudder δr [deg]', 'deg')
    >>> channel_label("x1", {"x1": "V"})
    ('x1 [V]', 'V', 1.0)
    """
    if name in _CHANNELS:
        text, unit, scale = _CHANNELS[name]
    else:
        text, unit, scale = name, (units or {}).get(name, "–"), 1.0
    return f"{text} [{unit}]", unit, scale


def plot_static_curves(model, title: str | None = None, n_grid: int = 200,
                       max_cols: int = 3) -> Figure | None:
    """The separated static curves of ``model.nonlinearities()``, one panel each, at most
    ``max_cols`` panels a row (readable at page width), no empty panel.

    A Hammerstein model's panel shows the curve's shape (unit-norm coefficients, so its
    scale is arbitrary) with the range its identification data did not cover shaded; an
    AUV lifted model's panel shows the curve's contribution to each output's next value
    (one line per output that it moves, in that output's unit).

    Parameters
    ----------
    model : HammersteinModel or AUVLiftedModel
    title : str, optional
    n_grid : int
    max_cols : int

    Returns
    -------
    matplotlib.figure.Figure or None
        None for a model without static curves (a linear one).
    """
    try:
        cur = model.nonlinearities(n_grid)
    except Exception:  # a linear model (or one without curves) has nothing to show
        return None
    items = [(kind, c) for kind in ("inputs", "scheduled", "attitude", "feedback")
             for c in cur.get(kind, [])]
    if not items:
        return None
    bands = _curve_bands(model, n_grid)
    seen: dict = {}
    cols = min(max_cols, len(items))
    rows = -(-len(items) // cols)
    fig = Figure(figsize=(4.3 * cols, 3.1 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for a in axes[len(items):]:
        fig.delaxes(a)                          # no empty panels
    units = getattr(model, "units", None) or {}
    y_names = list(getattr(model, "y_names", None) or [])
    for a, (kind, c) in zip(axes, items, strict=False):
        xlabel, _, scale = channel_label(str(c["name"]), units)
        x = np.asarray(c["x"], dtype=float) * scale
        if "response" in c:
            resp = np.asarray(c["response"], dtype=float)
            peak = np.max(np.abs(resp), axis=0)
            shown = [i for i in range(resp.shape[1]) if peak[i] >= 1e-3 * max(peak.max(), 1e-300)]
            for i in shown:
                name = y_names[i] if i < len(y_names) else f"y{i + 1}"
                _, unit, sc = channel_label(name, units)
                a.plot(x, (resp[:, i] - resp[:, i].mean()) * sc, lw=1.0,
                       label=f"{name} [{unit}]")
            a.set_ylabel("change of the next output\n(output's unit, mean removed)")
        else:
            a.plot(x, np.asarray(c["curve"], dtype=float), lw=1.2, color="C0",
                   label="identified shape")
            i = seen[kind] = seen.get(kind, -1) + 1
            band = (bands.get(kind) or [None] * (i + 1))[i] if bands else None
            if band is not None:  # the parameter covariance's band (model.uncertainty)
                a.fill_between(x, band["lower"], band["upper"], color="C0", alpha=0.25, lw=0,
                               label=f"{100 * bands['level']:g} % band")
            dr = c.get("data_range")
            if dr is not None:  # shade where the fit saw no data
                lo, hi = dr[0] * scale, dr[1] * scale
                a.axvspan(x[0], lo, color="0.85", lw=0, label="outside the data")
                a.axvspan(hi, x[-1], color="0.85", lw=0)
            a.set_ylabel("curve shape [–] (scale arbitrary)")
        a.set_xlabel(xlabel)
        ratio = c.get("sigma_ratio")
        a.set_title(f"{_KIND.get(kind, kind)}: {c['name']}"
                    + (f" (σ2/σ1 = {ratio:.2g})" if ratio is not None else ""), fontsize=9)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=6, loc="upper left")
    if title:
        fig.suptitle(title)
    return fig


def _curve_bands(model, n_grid):
    """:func:`auvsid.model.uncertainty.curve_band` (delta method) of a model that carries
    ``uncertainty``; None otherwise or where it cannot be propagated."""
    if getattr(model, "uncertainty", None) is None:
        return None
    from auvsid.model.uncertainty import curve_band

    try:
        return curve_band(model, n_grid=n_grid)
    except Exception:  # a figure is drawn without its band rather than not at all
        return None


def figure_problems(fig) -> list[str]:
    """What a reader would miss in ``fig``: per panel, a missing x or y label, a missing
    legend where more than one line is drawn, or an empty panel (nothing drawn).

    >>> fig = Figure(); ax = fig.add_subplot(); _ = ax.plot([0, 1]); _ = ax.plot([1, 0])
    >>> figure_problems(fig)
    ['panel 1: no x label', 'panel 1: no y label', 'panel 1: 2 lines and no legend']
    """
    out = []
    for i, ax in enumerate(fig.axes, start=1):
        if not ax.axison:
            continue
        drawn = len(ax.lines) + len(ax.collections) + len(ax.patches) + len(ax.images)
        if drawn == 0:
            out.append(f"panel {i}: empty")
            continue
        if not ax.get_xlabel().strip():
            out.append(f"panel {i}: no x label")
        if not ax.get_ylabel().strip():
            out.append(f"panel {i}: no y label")
        if len(ax.lines) > 1 and ax.get_legend() is None:
            out.append(f"panel {i}: {len(ax.lines)} lines and no legend")
    return out


def plot_log(log, title: str | None = None) -> Figure:
    """Inputs (commanded and applied), body velocities and the trajectory of a run.

    Parameters
    ----------
    log : auvsid.sim.Log
        A simulation log (``t``, ``commands``, ``u_applied``, ``nu``, ``eta``; measured
        ``nu_meas`` is drawn faintly when present).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(log.t)
    fig = Figure(figsize=(13, 9), layout="constrained")
    grid = fig.add_gridspec(4, 3)
    # column 1: actuators, commanded (dashed) and applied (solid)
    act = tuple(getattr(log, "actuator_names", ("n", "delta_r", "delta_s")))
    if act == ("n", "delta_r", "delta_s"):
        names = [("propeller [rpm]", 1.0), ("rudder δr [deg]", _DEG),
                 ("stern plane δs [deg]", _DEG)]
        for j, (label, scale) in enumerate(names):
            ax = fig.add_subplot(grid[j, 0])
            ax.plot(t, log.commands[:, j] * scale, "--", lw=0.8, color="0.5", label="command")
            ax.plot(t, log.u_applied[:, j] * scale, lw=1.0, color="C0", label="applied")
            ax.set_ylabel(label)
            ax.set_xlabel("t [s]")
            ax.legend(loc="upper right", fontsize=8)
    else:  # any other actuator list: one panel per command unit, applied values by name
        units = tuple(log.actuator_units)
        for j, unit in enumerate(dict.fromkeys(units).keys()):
            if j == 3:
                break
            ax = fig.add_subplot(grid[j, 0])
            scale, shown = (_DEG, "deg") if unit == "rad" else (1.0, unit)
            for i in (i for i, u in enumerate(units) if u == unit):
                ax.plot(t, log.u_applied[:, i] * scale, lw=0.8, label=act[i])
            ax.set_ylabel(f"applied [{shown}]")
            ax.set_xlabel("t [s]")
            if len(ax.lines) > 1:
                ax.legend(loc="upper right", fontsize=7, ncol=2)
            else:
                ax.set_title(act[units.index(unit)], fontsize=9)
    # columns 2-3 top: velocities
    vel = [("u [m/s]", 1.0), ("v [m/s]", 1.0), ("w [m/s]", 1.0),
           ("p [deg/s]", _DEG), ("q [deg/s]", _DEG), ("r [deg/s]", _DEG)]
    nu_meas = getattr(log, "nu_meas", None)
    for i, (label, scale) in enumerate(vel):
        ax = fig.add_subplot(grid[i % 3, 1 + i // 3])
        if nu_meas is not None and not np.array_equal(nu_meas, log.nu):
            ax.plot(t, nu_meas[:, i] * scale, lw=0.5, color="C1", alpha=0.6, label="measured")
        ax.plot(t, log.nu[:, i] * scale, lw=1.0, color="C0", label="true")
        ax.set_ylabel(label)
        ax.set_xlabel("t [s]")
        if len(ax.lines) > 1:
            ax.legend(loc="upper right", fontsize=8)
    # bottom row: horizontal path, depth, attitude
    ax = fig.add_subplot(grid[3, 0])
    ax.plot(log.eta[:, 1], log.eta[:, 0], lw=1.0)
    ax.plot(log.eta[0, 1], log.eta[0, 0], "o", color="C2", label="start")
    ax.set_xlabel("y (east) [m]")
    ax.set_ylabel("x (north) [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(grid[3, 1])
    ax.plot(t, log.eta[:, 2], lw=1.0)
    ax.invert_yaxis()
    ax.set_xlabel("t [s]")
    ax.set_ylabel("depth z [m]")
    ax = fig.add_subplot(grid[3, 2])
    for k, lab in zip((3, 4, 5), ("φ", "θ", "ψ"), strict=True):
        ax.plot(t, log.eta[:, k] * _DEG, lw=1.0, label=lab)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("attitude [deg]")
    ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
