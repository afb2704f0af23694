"""Figures of simulation logs: inputs, velocities and the trajectory.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot state,
so it works headless and in parallel workers.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_log"]

_DEG = 180.0 / np.pi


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
    names = [("propeller [rpm]", 1.0), ("rudder δr [deg]", _DEG), ("stern plane δs [deg]", _DEG)]
    for j, (label, scale) in enumerate(names):
        ax = fig.add_subplot(grid[j, 0])
        ax.plot(t, log.commands[:, j] * scale, "--", lw=0.8, color="0.5", label="command")
        ax.plot(t, log.u_applied[:, j] * scale, lw=1.0, color="C0", label="applied")
        ax.set_ylabel(label)
        if j == 0:
            ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("t [s]")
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
        if i == 0 and nu_meas is not None and not np.array_equal(nu_meas, log.nu):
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
