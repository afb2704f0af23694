"""Mission figures: the trajectory with its planned path (the seed's Fig. 10) and the errors.

Agg-safe: the functions build a :class:`matplotlib.figure.Figure` directly (no pyplot state,
no display needed) and return it; save it with ``fig.savefig(path)``.

>>> import numpy as np
>>> from types import SimpleNamespace as NS
>>> t = np.linspace(0, 100, 101)
>>> eta = np.zeros((101, 6)); eta[:, 0] = 300 * np.cos(t / 50); eta[:, 1] = 300 * np.sin(t / 50)
>>> lg = NS(t=t, eta=eta, meta={"mission": {"name": "circle", "center": (0.0, 0.0),
...         "radius": 300.0, "depth": 0.0}},
...         extra={"cross_track": np.zeros(101), "z_ref": np.zeros(101), "mode": np.zeros(101)})
>>> fig = plot_trajectory(lg)
>>> len(fig.axes)
2
"""

from __future__ import annotations

import numpy as np

from auvsid._validation import InputError

__all__ = ["plot_trajectory", "plot_errors", "planned_path"]


def planned_path(meta: dict) -> np.ndarray | None:
    """The planned path ``(n, 3)`` = [x y z] from a mission log's ``meta`` (None if unknown)."""
    m = meta.get("mission", {})
    if m.get("name") == "circle":
        a = np.linspace(0.0, 2.0 * np.pi, 361)
        cx, cy = m["center"]
        r = m["radius"]
        return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a),
                                np.full(a.size, m["depth"])])
    if "waypoints" in meta:
        return np.asarray(meta["waypoints"], dtype=float)
    return None


def _check(log):
    for name in ("t", "eta", "extra"):
        if not hasattr(log, name):
            raise InputError(f"log must be a mission Log (from run_mission); it lacks {name!r}")


def plot_trajectory(log, *, title: str | None = None, figsize=(12.0, 5.5)):
    """Horizontal projection and 3-D trajectory with the planned path (seed Fig. 10).

    Parameters
    ----------
    log : Log
        A mission log (:func:`auvsid.missions.run_mission`).
    title : str, optional
        Figure title; default names the mission and the vehicle.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes: the x-y plane (north up, east right) and a 3-D view with depth down.

    Examples
    --------
    >>> from auvsid.sim import Simulator, load_vehicle
    >>> from auvsid.missions import circle, run_mission
    >>> log = run_mission(Simulator(load_vehicle("remus100-fossen")), circle(), 20.0)
    >>> fig = plot_trajectory(log)
    >>> fig.axes[0].get_xlabel(), fig.get_suptitle()
    ('east y (m)', 'circle mission, remus100-fossen')
    >>> # fig.savefig("circle.png", dpi=120)   # the seed's Fig. 10
    """
    from matplotlib.figure import Figure

    _check(log)
    eta = np.asarray(log.eta)
    x, y, z = eta[:, 0], eta[:, 1], eta[:, 2]
    plan = planned_path(getattr(log, "meta", {}) or {})
    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    if plan is not None:
        ax.plot(plan[:, 1], plan[:, 0], "--", color="0.5", lw=1.2, label="planned path")
        if len(plan) < 100:
            ax.plot(plan[:, 1], plan[:, 0], "o", color="0.5", ms=4)
    ax.plot(y, x, color="C0", lw=1.4, label="AUV")
    ax.plot(y[:1], x[:1], "^", color="C2", label="start")
    ax.set_xlabel("east y (m)")
    ax.set_ylabel("north x (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    if plan is not None:
        ax3.plot(plan[:, 1], plan[:, 0], plan[:, 2], "--", color="0.5", lw=1.0)
    ax3.plot(y, x, z, color="C0", lw=1.2)
    ax3.set_xlabel("east y (m)")
    ax3.set_ylabel("north x (m)")
    ax3.set_zlabel("depth z (m)")
    ax3.invert_zaxis()
    meta = getattr(log, "meta", {}) or {}
    name = meta.get("mission", {}).get("name", "mission")
    fig.suptitle(title or f"{name} mission, {meta.get('vehicle', '')}".strip(", "))
    return fig


def plot_errors(log, *, figsize=(10.0, 6.0)):
    """Cross-track error and depth error ``z - z_ref`` over time, with mode changes marked.

    Returns
    -------
    matplotlib.figure.Figure
        Two stacked axes sharing the time axis.

    Examples
    --------
    >>> from auvsid.sim import Simulator, load_vehicle
    >>> from auvsid.missions import run_mission, waypoints
    >>> log = run_mission(Simulator(load_vehicle("remus100-fossen")),
    ...                   waypoints([[60, 0, 2]]), 40.0)
    >>> fig = plot_errors(log)
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['cross-track error (m)', 'depth error z - z_ref (m)']
    """
    from matplotlib.figure import Figure

    _check(log)
    t = np.asarray(log.t)
    ex = log.extra
    try:
        ye = np.asarray(ex["cross_track"])
        zr = np.asarray(ex["z_ref"])
    except KeyError:
        raise InputError("log lacks the cross_track / z_ref columns of run_mission") from None
    ez = np.asarray(log.eta)[:, 2] - zr
    fig = Figure(figsize=figsize, layout="constrained")
    a1 = fig.add_subplot(2, 1, 1)
    a2 = fig.add_subplot(2, 1, 2, sharex=a1)
    a1.plot(t, ye, color="C0")
    a1.set_ylabel("cross-track error (m)")
    a2.plot(t, ez, color="C1")
    a2.set_ylabel("depth error z - z_ref (m)")
    a2.set_xlabel("time (s)")
    for e in (getattr(log, "meta", {}) or {}).get("events", []):
        for a in (a1, a2):
            a.axvline(e["t"], color="C3", lw=0.8, alpha=0.6)
        a1.annotate(e["event"], (e["t"], 1.0), xycoords=("data", "axes fraction"),
                    fontsize=7, rotation=90, va="top", color="C3")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    return fig
