"""Figures of a model's separated static curves (Agg-safe: no pyplot, a new ``Figure``)."""

from __future__ import annotations

import numpy as np

from auvsid._validation import InputError

__all__ = ["plot_nonlinearities"]

_LETTER = {"inputs": "f", "feedback": "g"}


def plot_nonlinearities(model, ax=None, n_grid=200):
    """Plot the curves of ``model.nonlinearities(n_grid)``, one axes per curve.

    A Hammerstein model shows each scalar curve with the range its fitting data did not
    cover shaded; the AUV lifted model shows each curve's full contribution to y(k+1) (its
    ``response``, one line per output).

    Parameters
    ----------
    model : HammersteinModel or AUVLiftedModel
    ax : sequence of matplotlib Axes, optional
        One per curve (inputs first); a new Figure is made when omitted.
    n_grid : int

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    cur = model.nonlinearities(n_grid)
    items = [(kind, c) for kind in ("inputs", "scheduled", "attitude", "feedback")
             for c in cur.get(kind, [])]
    if not items:
        raise InputError("a linear model has no nonlinearities to plot")
    response = all("response" in c for _, c in items)
    if ax is None:
        if response:
            cols = min(len(items), 5)
            fig = Figure(figsize=(3.0 * cols, 2.6 * -(-len(items) // 5)), layout="constrained")
            axes = fig.subplots(-(-len(items) // 5), cols, squeeze=False).ravel()
            for a in axes[len(items):]:  # the unused cells of the last row
                a.remove()
        else:
            fig = Figure(figsize=(3.2 * len(items), 2.8), layout="constrained")
            axes = fig.subplots(1, len(items), squeeze=False)[0]
    else:
        axes = np.atleast_1d(ax).ravel()
        if len(axes) != len(items):
            raise InputError(f"ax must hold {len(items)} axes, got {len(axes)}")
        fig = axes[0].figure
    for a, (kind, c) in zip(axes, items, strict=False):
        if response:
            a.plot(c["x"], c["response"])
            a.set_title(f"{kind}: {c['name']}", fontsize=8)
        else:
            a.plot(c["x"], c["curve"])
            if c["data_range"] is not None:  # shade where the fit saw no data
                a.axvspan(c["x"][0], c["data_range"][0], color="0.85", lw=0)
                a.axvspan(c["data_range"][1], c["x"][-1], color="0.85", lw=0)
            a.set_title(f"{_LETTER[kind]}: {c['name']}  (σ2/σ1 = {c['sigma_ratio']:.2g})")
            a.set_xlabel(c["name"] + (f" [{model.units[c['name']]}]"
                                      if c["name"] in model.units else ""))
        a.grid(True, alpha=0.3)
    return fig
