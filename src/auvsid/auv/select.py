"""Automatic selection of the lifted AUV model inside ``identify``.

:func:`auv_strategy` is listed in :data:`auvsid.identify.auto.STRATEGIES`.  It runs when
``identify(u, y, dt)`` is left to choose everything (see :func:`auv_strategy` for the
options that make it decline):

1. **Structural checks** (:func:`check_auv_structure`), when no vehicle is named: six
   outputs that look like body
   velocities [u v w p q r] with the rates in rad/s, surge first, three inputs with the control
   surfaces (rudder, stern plane) in columns 1 and 2.  Outputs that are not six velocities, or
   inputs not [rpm, δr, δs]: the strategy declines with an
   :class:`~auvsid.identify.IdentificationWarning` saying why, and ``identify`` falls back to the
   subspace search.  Rates (or fins) that look like degrees raise ``InputError``: a unit mistake
   is never silently "identified" by another method.  With a vehicle
   (``identify(u, y, dt, vehicle=...)``, a :class:`~auvsid.auv.layout.VehicleLayout`) the
   data must have the layout's channels (else ``InputError``), and the search runs with
   that layout.
2. **Split**: estimate on the first 75 %, free run from rest over the whole window (for a
   layout other than REMUS 100's from the record's own start, :func:`split_free_run_score`:
   a ship logged under way), score the last 25 % (mean fit of the 6 outputs, each clamped
   at −100; divergence −inf).  A layout whose whole state is measured (no attitude block,
   no lags: a ship) holds out each of four contiguous segments instead (:func:`_segments`).
   Several experiments: whole experiments are held out
   instead (leave-one-experiment-out, at most 5 folds,
   :func:`auvsid.identify.auto.experiment_folds`), each run free from its own start
   (:func:`auvsid.auv.fit.experiment_free_run_score`); the score is the mean over the folds.
3. **Greedy search**, one option at a time (ridge, roll leak, rpm lag, Hu, Hy, Hs), a change
   kept only if it gains more than 1 point; at most 2 passes (:func:`search_grid`: for
   another layout the thrust commands' lags are scaled together, the roll leak is searched
   only with the attitude block and Hs only with fins; with the attitude block the
   complementary attitude (``attitude_filter``) is tried with its prefilter; the velocity
   products, their cross-flow terms and the propeller-wash fin block are tried, alone and
   together).
4. **SIV gate**: SIV kept if its score ≥ the LS score − 0.5.
5. **Refit** of the chosen configuration on the whole window.

``model.provenance["selection"]`` lists every candidate with its score and the reasons.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from auvsid._validation import InputError, as_matrix
from auvsid.auv.fit import (
    SIV_TOLERANCE,
    VALIDATION_SPLIT,
    _validate_experiments,
    check_units,
    check_validation_window,
    experiment_free_run_score,
    fit_lifted,
    free_run_score,
)
from auvsid.auv.layout import REMUS_LAYOUT, VehicleLayout
from auvsid.auv.lifting import LiftingSpec
from auvsid.identify._base import IdentificationWarning, is_experiment_list
from auvsid.identify.auto import experiment_folds, subspace_options_given

__all__ = ["ACCEPT_MARGIN", "ATTITUDE_BUNDLE", "SEARCH_GRID", "NoUsableCandidate", "auv_strategy",
           "check_auv_structure", "experiments_score", "search_grid", "select_auv",
           "split_free_run_score",
           "subspace_options_given", "vehicle_strategy"]

#: a change is accepted only with a gain of more than this many points (step 3 above)
ACCEPT_MARGIN = 1.0
#: maximum number of passes over the grid
MAX_PASSES = 2
#: option -> candidate values, in the search order of step 3 above
SEARCH_GRID = (
    ("ridge", (1e-4, 1e-3, 1e-2)),
    ("roll_leak", (None, 5.0)),
    ("lags", (None, (0.5, 0.1, 0.1), (1.0, 0.1, 0.1), (2.0, 0.1, 0.1))),
    ("hu", (3, 4)),
    ("hy", (1, 2)),
    ("hs", (2, 3)),
)


#: factors of the thrust commands' lags tried by the search (REMUS 100: rpm lag 0.5, 1, 2 s)
LAG_FACTORS = (0.5, 1.0, 2.0)
#: input harmonics tried for layouts other than REMUS 100's
HU_WIDE = (3, 4, 6)
#: identification prefilters tried for layouts other than REMUS 100's (cutoff / Nyquist;
#: ``LiftingSpec.prefilter``): at 10 Hz, none, 2, 0.5 and 0.2 Hz
PREFILTERS = (None, 0.4, 0.1, 0.04)
#: the search's complementary-attitude candidates (layouts with the attitude block, not REMUS
#: 100's): (``attitude_filter`` τ in s, ``prefilter``) set together, the roll leak off; the
#: first fit of step 2b runs at a low cutoff, the refits at this one, which keeps a fast roll
ATTITUDE_BUNDLE = "attitude_filter+prefilter"
ATTITUDE_CANDIDATES = ((5.0, 0.4), (5.0, 0.2))


def search_grid(layout=REMUS_LAYOUT):
    """The search grid for a layout: :data:`SEARCH_GRID` for REMUS 100; otherwise the same
    options with the lag candidates None and the layout's lags with every thrust command's
    time constant scaled by :data:`LAG_FACTORS` (fins' kept), the roll leak only where the
    layout has the attitude block, Hs only where it has fins, Hu among :data:`HU_WIDE`, first
    the identification prefilters :data:`PREFILTERS` (errors-in-variables noise), then where
    the layout has the attitude block the complementary attitude with its prefilter
    (:data:`ATTITUDE_BUNDLE`, :data:`ATTITUDE_CANDIDATES`), and
    after the ridge the velocity
    products (``LiftingSpec.products``: Coriolis and quadratic-damping terms), their
    cross-flow terms (``crossflow``) and, where the layout has thrust commands and fins, the
    propeller-wash fin block (``wash``), each alone and then all three together
    (:data:`HYDRO_BUNDLE`).

    >>> ship = VehicleLayout((("delta", "fin", 0.5), ("n", "thrust", 4.0)), ("u", "v", "r"),
    ...                      submerged=False)
    >>> dict(search_grid(ship))["lags"]
    (None, (0.5, 2.0), (0.5, 4.0), (0.5, 8.0))
    >>> [name for name, _ in search_grid(ship)][:6]
    ['prefilter', 'ridge', 'products', 'crossflow', 'wash', 'products+crossflow+wash']
    >>> [name for name, _ in search_grid(ship)][6:]
    ['lags', 'hu', 'hy', 'hs']
    """
    if layout == REMUS_LAYOUT:
        return SEARCH_GRID
    base = layout.lags
    lags = [None]
    if any(base[j] is not None for j in layout.thrusters):
        for f in LAG_FACTORS:
            cand = tuple(t * f if (t is not None and j in layout.thrusters) else t
                         for j, t in enumerate(base))
            if cand not in lags:
                lags.append(cand)
    elif any(t is not None for t in base):
        lags.append(base)
    grid = [("prefilter", PREFILTERS)]  # noise first: it changes every other comparison
    if layout.has_attitude:  # the complementary attitude of step 2b, with its prefilter
        grid.append((ATTITUDE_BUNDLE, ATTITUDE_CANDIDATES))
    for name, values in SEARCH_GRID:
        if name == "lags":
            values = tuple(lags)
        elif name == "hu":
            values = HU_WIDE  # thruster maps with a dead zone (a PWM table) need more
        elif name == "roll_leak" and not layout.has_attitude:
            continue
        elif name == "hs" and not layout.fins:
            continue
        grid.append((name, values))
        if name == "ridge":
            grid.append(("products", (False, True)))
            grid.append(("crossflow", (False, True)))
            if layout.fins and layout.thrusters:
                grid.append(("wash", (False, True)))
                grid.append((HYDRO_BUNDLE, (True,)))
    return tuple(grid)


#: the search's starting options for a surface vessel (a layout that is not submerged): the
#: velocity products and the propeller-wash fin block on, since a 3-DOF manoeuvring model
#: always carries the Coriolis and centripetal terms u r, v r and the hull's quadratic
#: damping (Fossen 2021, §§6.3-6.4), and its rudder sits in the propeller's slipstream (the
#: MMG rudder inflow, Yasukawa & Yoshimura 2015); the search may still take them off (a
#: greedy search from the defaults must otherwise find two terms that gain only together)
SURFACE_BASE = {"products": True, "wash": True}

#: the search's candidate with the velocity products, their cross-flow terms and the
#: propeller-wash block on together: a short validation window may show them gaining
#: together what none gains alone (a ship needs the hull's and the rudder's terms at once)
HYDRO_BUNDLE = "products+crossflow+wash"


def _candidate(spec, name, value):
    """``spec`` with option ``name`` set to ``value``; the cross-flow terms extend the
    products, so products off takes them off and cross-flow on puts the products on;
    :data:`HYDRO_BUNDLE` sets all three."""
    if name == HYDRO_BUNDLE:
        return spec.replace(products=value, crossflow=value, wash=value)
    if name == ATTITUDE_BUNDLE:
        return spec.replace(attitude_filter=value[0], prefilter=value[1], roll_leak=None)
    if name == "roll_leak" and spec.attitude_filter is not None:
        return spec  # the complementary attitude replaces the leak: nothing to try
    if name == "products" and not value:
        return spec.replace(products=False, crossflow=False)
    if name == "crossflow" and value:
        return spec.replace(products=True, crossflow=True)
    return spec.replace(**{name: value})


class NoUsableCandidate(InputError):
    """Raised by :func:`select_auv` when no candidate of the search has a finite free run."""


def check_auv_structure(u, y):
    """Check that (u, y) look like AUV commands and body velocities (step 1 above).

    Returns None when they do, or a one-line reason when they do not (the strategy then
    declines): six outputs, three inputs, output 0 positive and dominant over v and w (surge),
    input 0 dominating inputs 1-2 (propeller vs. control surfaces).  Data that pass these but
    are in the wrong unit raise ``InputError``: rates whose 99.5th percentile exceeds 3 rad/s
    (deg/s), fin commands beyond 90° (degrees).  Small rates in deg/s (below 3°/s) cannot be
    told from rad/s.

    Parameters
    ----------
    u : ndarray, shape (n_samples, m)
    y : ndarray, shape (n_samples, l)

    Examples
    --------
    >>> import numpy as np
    >>> check_auv_structure(np.zeros((10, 2)), np.zeros((10, 6)))
    'the inputs are not the three commands [n_rpm, delta_r, delta_s] (got 2 columns)'
    """
    if y.shape[1] != 6:
        return (f"the outputs are not the six body velocities [u v w p q r] (got {y.shape[1]} "
                "columns)")
    if u.shape[1] != 3:
        return (f"the inputs are not the three commands [n_rpm, delta_r, delta_s] (got "
                f"{u.shape[1]} columns)")
    surge = y[:, 0]
    if not (np.median(surge) > 0.05 and np.mean(np.abs(surge)) > 2.0 * max(
            np.mean(np.abs(y[:, 1])), np.mean(np.abs(y[:, 2])))):
        return ("output 0 does not look like the surge speed (positive and dominant over v, w), "
                "which the u² scheduling needs")
    fins = np.abs(u[:, 1:3])
    if np.median(np.abs(u[:, 0])) < 10.0 * max(np.max(fins), 1e-12):
        return ("input 0 does not look like a propeller command dominating the control-surface "
                "angles of inputs 1 and 2")
    check_units(u, y)  # AUV-shaped data in the wrong unit: an error, not a fallback
    return None


def split_free_run_score(model, u, y, n_est):
    """Free-run score of the split (step 2) from the record's own start: from rest when the
    record starts at the model's rest, else from the state estimated on its first samples
    (:func:`auvsid.model.simulation.choose_initial_state`, "auto": a ship logged under
    way); mean fit % over samples n_est.. (:func:`auvsid.auv.fit.free_run_score`'s clamp),
    −inf on divergence.  Used for layouts other than REMUS 100's, whose search scores from
    rest (its records start at rest).  Returns (score, per-output fits or None).
    """
    from auvsid.auv.fit import FIT_CLAMP
    from auvsid.metrics import fit_percent
    from auvsid.model.simulation import choose_initial_state

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = choose_initial_state(model, u, y, "auto")
        ys = (model.simulate(u, y_init=y[:start.window]) if start.measured
              else model.simulate(u))
    tail = ys[n_est:]
    if not np.all(np.isfinite(tail)):
        return -np.inf, None
    fits = fit_percent(y[n_est:], tail)
    return float(np.mean(np.maximum(fits, FIT_CLAMP))), fits


#: contiguous segments of one record held out in turn, for a layout whose state is all
#: measured (:func:`_segments`), and the shortest segment (samples)
N_SEGMENTS = 4
MIN_SEGMENT = 1000


def _segments(layout, n):
    """Segment bounds [(a, b), ...] of a record of n samples for the leave-one-segment-out
    validation, or None for the tail split.

    A layout without the attitude block and without command lags (a ship: u, v, r, commands
    that act at once) has its whole state in the measured outputs, so any segment of the
    record is an experiment that starts from a measured state; holding out each of
    :data:`N_SEGMENTS` segments in turn scores every candidate over the whole window, where
    one tail of a slow vehicle's record holds a few of its time constants.  REMUS 100, a
    layout with the attitude block or a lag, or a record shorter than :data:`N_SEGMENTS`
    :data:`MIN_SEGMENT` samples: None.
    """
    if (layout == REMUS_LAYOUT or layout.has_attitude or any(t is not None for t in layout.lags)
            or n < N_SEGMENTS * MIN_SEGMENT):
        return None
    edges = np.linspace(0, n, N_SEGMENTS + 1).astype(int)
    return list(zip(edges[:-1].tolist(), edges[1:].tolist(), strict=True))


def _split_score(spec, u, y, dt, n_est, siv=False):
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = fit_lifted(u[:n_est], y[:n_est], dt, spec, siv=siv)
            if siv and not m.provenance["siv_applied"]:
                return -np.inf, time.perf_counter() - t0
            if spec.layout == REMUS_LAYOUT:
                score, _ = free_run_score(m, u, y, n_est)
            else:  # a record under way (a ship) is run from its measured start
                score, _ = split_free_run_score(m, u, y, n_est)
    except (InputError, np.linalg.LinAlgError, FloatingPointError):
        score = -np.inf
    return score, time.perf_counter() - t0


def experiments_score(spec, us, ys, dt, siv=False, folds=None):
    """Held-out-experiment score of one configuration: for each fold of
    :func:`auvsid.identify.auto.experiment_folds`, fit on the other experiments and score
    each held-out one from its own start (:func:`auvsid.auv.fit.experiment_free_run_score`);
    the mean over the folds, −inf if any fit fails or diverges.

    Parameters
    ----------
    spec : LiftingSpec
    us, ys : list of ndarray, shapes (n_i, m) and (n_i, l)
    dt : float
    siv : bool
    folds : list of list of int, optional
    """
    folds = experiment_folds(len(us)) if folds is None else folds
    scores = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for held in folds:
                train = [i for i in range(len(us)) if i not in held]
                tu, ty = [us[i] for i in train], [ys[i] for i in train]
                m = fit_lifted(tu if len(tu) > 1 else tu[0], ty if len(ty) > 1 else ty[0],
                               dt, spec, siv=siv)
                if siv and not m.provenance["siv_applied"]:
                    return -np.inf
                s = [experiment_free_run_score(m, us[i], ys[i])[0] for i in held]
                if not np.all(np.isfinite(s)):
                    return -np.inf
                scores.append(float(np.mean(s)))
    except (InputError, np.linalg.LinAlgError, FloatingPointError):
        return -np.inf
    return float(np.mean(scores))


def _value_label(v):
    if isinstance(v, tuple):
        return "/".join("-" if t is None else f"{t:g}" for t in v)
    return "none" if v is None else f"{v:g}" if isinstance(v, float) else str(v)


def select_auv(u, y, dt, base=None, grid=None, passes=MAX_PASSES, u_names=None,
               y_names=None, layout=None):
    """The automatic selection of the lifted AUV model: greedy search, SIV gate, refit.

    Parameters
    ----------
    u : array_like, shape (n_samples, m), or a list of them (several experiments)
    y : array_like, shape (n_samples, l), or a list of them
        Commands and outputs of the layout (REMUS 100: 3 and 6).  With several experiments
        every candidate is scored on held-out experiments (step 2 of the module docstring)
        and the choice is refitted on all of them.
    dt : float
    base : LiftingSpec, optional
        Starting configuration (default: :class:`LiftingSpec`'s defaults with ``layout``,
        and :data:`SURFACE_BASE` for a surface vessel).
    grid : sequence of (option, candidates), optional
        Default :func:`search_grid` of the layout (:data:`SEARCH_GRID` for REMUS 100).
    passes : int
    layout : VehicleLayout, optional
        The vehicle's commands and outputs (default: ``base``'s, REMUS 100's without a
        base); a base of another layout is refused.

    Returns
    -------
    AUVLiftedModel
        Refitted on the whole window; ``provenance["selection"]`` records the search. If
        that refit diverges in free run, the validated fit on the first
        ``VALIDATION_SPLIT`` is returned instead (``selection["fitted_on"]`` says which).

    Raises
    ------
    NoUsableCandidate
        When every candidate's free run diverges (``auv_strategy`` then falls back to the
        generic search with a warning): a model whose simulation is NaN is never returned.

    Examples
    --------
    >>> from auvsid.experiments.records import remus_record
    >>> rec = remus_record(seed=0, duration=300.0)
    >>> m = select_auv(rec.u, rec.y, rec.dt, grid=(("hy", (1, 2)),))
    >>> [c["change"] for c in m.provenance["selection"]["candidates"]]
    ['default', 'hy=1', 'siv']
    """
    t_start = time.perf_counter()
    if layout is not None and not isinstance(layout, VehicleLayout):
        raise InputError(f"layout must be a VehicleLayout, got {type(layout).__name__}")
    if base is not None and layout is not None and base.layout != layout:
        raise InputError("base and layout name different layouts")
    if base is None:
        lay0 = layout or REMUS_LAYOUT
        base = LiftingSpec(layout=lay0, **(SURFACE_BASE if not lay0.submerged else {}))
    spec = base.replace(siv=False)
    lay = spec.layout
    grid = search_grid(lay) if grid is None else grid
    multi = is_experiment_list(u)
    if multi:  # several experiments: held out whole (leave-one-experiment-out)
        u, y, dt = _validate_experiments(u, y, dt, lay)
        folds = experiment_folds(len(u))
        flat = []
        validation = {"kind": ("leave-one-experiment-out" if all(len(f) == 1 for f in folds)
                               else f"{len(folds)}-fold by experiments"),
                      "n_experiments": len(u), "folds": folds,
                      "scored": "each held-out experiment from its own start (rest, or the "
                                "state estimated on its first samples), after that window"}

        def score(spec, siv=False):
            t0 = time.perf_counter()
            return experiments_score(spec, u, y, dt, siv, folds), time.perf_counter() - t0
    else:
        if lay != REMUS_LAYOUT:
            lay.check_channels(np.asarray(u), np.asarray(y))
        u = as_matrix("u", u, lay.n_in, min_rows=100)
        y = as_matrix("y", y, lay.n_out, min_rows=100)
        n_est = int(VALIDATION_SPLIT * u.shape[0])
        flat = check_validation_window(y, n_est, "selection's validation window")
        validation = {"kind": "split", "split": VALIDATION_SPLIT}
        segments = _segments(lay, u.shape[0])
        if segments is not None:  # every state measured: leave one segment out
            us, ys = [u[a:b] for a, b in segments], [y[a:b] for a, b in segments]
            folds = [[i] for i in range(len(segments))]
            validation = {"kind": f"{len(segments)} contiguous segments, leave one out",
                          "segments": [[int(a), int(b)] for a, b in segments],
                          "scored": "each held-out segment from its state estimated on its "
                                    "first samples, after that window"}

            def score(spec, siv=False):
                t0 = time.perf_counter()
                return (experiments_score(spec, us, ys, dt, siv, folds),
                        time.perf_counter() - t0)
        else:
            def score(spec, siv=False):
                return _split_score(spec, u, y, dt, n_est, siv=siv)
    table = []
    best, t = score(spec)
    table.append({"change": "default", "options": spec.label(), "score": _r(best),
                  "seconds": round(t, 2)})
    reasons = [f"default {spec.label()}: {best:.2f} %"]
    seen = {spec}  # configurations already scored (LiftingSpec is hashable)
    for pas in range(passes):
        changed = False
        for name, values in grid:
            for v in values:
                cur = ((spec.attitude_filter, spec.prefilter) if name == ATTITUDE_BUNDLE
                       else getattr(spec, name, None))
                if v == cur:
                    continue
                cand = _candidate(spec, name, v)
                if cand in seen or cand == spec:
                    continue
                seen.add(cand)
                s, t = score(cand)
                keep = bool(s > best + ACCEPT_MARGIN)  # step 3 threshold
                table.append({"pass": pas + 1, "change": f"{name}={_value_label(v)}",
                              "score": _r(s), "kept": keep, "seconds": round(t, 2)})
                if keep:
                    reasons.append(f"{name} {_value_label(cur)} -> {_value_label(v)}: "
                                   f"{s:.2f} % > {best:.2f} % + {ACCEPT_MARGIN}")
                    spec, best, changed = cand, s, True
        if not changed:
            break
    s_iv, t = score(spec, siv=True)
    use_siv = bool(np.isfinite(s_iv) and s_iv >= best - SIV_TOLERANCE)  # step 4
    table.append({"change": "siv", "score": _r(s_iv), "kept": use_siv, "seconds": round(t, 2)})
    reasons.append(f"SIV {'kept' if use_siv else 'rejected'}: {s_iv:.2f} % vs LS {best:.2f} % "
                   f"(gate: >= LS - {SIV_TOLERANCE})")
    if not np.isfinite(best) and not np.isfinite(s_iv):
        # every candidate diverged in free run: no lifted model to return (never a NaN model)
        raise NoUsableCandidate("every candidate's free run diverged on the selection's "
                                "validation window")
    final = spec.replace(siv=use_siv)
    model = fit_lifted(u, y, dt, final, siv=use_siv, u_names=u_names, y_names=y_names)
    if multi:
        whole = min(experiment_free_run_score(model, ui, yi)[0] for ui, yi in
                    zip(u, y, strict=True))
        refit = f"all {len(u)} experiments"
        if not np.isfinite(whole):
            # the refit diverges on an experiment: keep the first fold's validated fit
            keep = [i for i in range(len(u)) if i not in folds[0]]
            tu, ty = [u[i] for i in keep], [y[i] for i in keep]
            model = fit_lifted(tu if len(tu) > 1 else tu[0], ty if len(ty) > 1 else ty[0], dt,
                               final, siv=use_siv, u_names=u_names, y_names=y_names)
            refit = f"experiments {keep} (the refit on all diverged on one of them)"
            reasons.append(f"refit on all experiments diverged in free run; kept the fit on "
                           f"experiments {keep}, which validated")
            warnings.warn("auvsid.identify: the AUV model refitted on all experiments diverged "
                          f"in free run; returning the validated fit on experiments {keep}",
                          IdentificationWarning, stacklevel=3)
    else:
        whole, _ = (free_run_score(model, u, y, 0) if lay == REMUS_LAYOUT
                    else split_free_run_score(model, u, y, 0))
        refit = "whole window"
    if not multi and not np.isfinite(whole):
        # the refit on the whole window diverges where the validated split fit did not:
        # keep the model that was validated (fitted on the first VALIDATION_SPLIT)
        model = fit_lifted(u[:n_est], y[:n_est], dt, final, siv=use_siv, u_names=u_names,
                           y_names=y_names)
        refit = f"first {VALIDATION_SPLIT:g} of the window (the whole-window refit diverged)"
        reasons.append(f"refit on the whole window diverged in free run; kept the fit on the "
                       f"first {VALIDATION_SPLIT:g}, which validated")
        warnings.warn("auvsid.identify: the AUV model refitted on the whole window diverged in "
                      "free run; returning the validated fit on the first "
                      f"{100 * VALIDATION_SPLIT:.0f} % instead", IdentificationWarning,
                      stacklevel=3)
    model.provenance["selection"] = {
        "searched": True, "strategy": "auv-lifted",
        "chosen": final.to_dict(), "label": final.label(),
        "validation_score": _r(s_iv if use_siv else best),
        "split": None if multi else VALIDATION_SPLIT, "validation": validation,
        "accept_margin": ACCEPT_MARGIN, "siv": use_siv, "reason": "; ".join(reasons),
        "candidates": table, "flat_validation_outputs": flat,
        "seconds": round(time.perf_counter() - t_start, 2), "fitted_on": refit,
    }
    return model


def _r(s):
    return round(float(s), 3) if np.isfinite(s) else None


def vehicle_strategy(u, y, dt, vehicle, y_names=None, **options):
    """``identify(..., vehicle=...)``: the AUV-aware search with the vehicle's layout.

    ``vehicle`` is a :class:`~auvsid.auv.layout.VehicleLayout`, a shipped name, a file or a
    loaded vehicle (:func:`~auvsid.auv.layout.layout_from_vehicle`); the outputs are the
    ``y_names`` when they are body-velocity names. Returns ``(model or None, layout name)``;
    None when every candidate diverged (``identify`` then runs its generic search).
    """
    from auvsid.auv.layout import VELOCITIES, VehicleLayout, layout_from_vehicle

    outputs = (list(y_names) if y_names and not isinstance(vehicle, VehicleLayout)
               and all(n in VELOCITIES for n in y_names) else None)
    layout = layout_from_vehicle(vehicle, outputs=outputs)
    return auv_strategy(u, y, dt, layout=layout, **options), layout.name or "layout"


def auv_strategy(u, y, dt, method=None, order=None, harmonics="auto", feedback_harmonics="auto",
                 layout=None, **options):
    """``identify`` strategy: the automatic AUV selection when (u, y) are AUV commands and
    body velocities and nothing else was asked for.

    Declines (returns None) when the call gives an option the lifted AUV model cannot honour
    (:func:`subspace_options_given`: ``method``, ``order``, ``horizon``, ``harmonics``,
    ``feedback_harmonics``, ``seed_literal=True``, ``stable=True`` or an estimator option);
    ``identify``'s generic search then honours them.  Declines with an
    :class:`IdentificationWarning` naming the reason when the structural checks fail or every
    candidate diverges, so the fallback to the subspace methods is never silent.

    With ``layout`` (a :class:`~auvsid.auv.layout.VehicleLayout`: ``identify(...,
    vehicle=...)``) the vehicle is known: such options are refused (``ValueError``), data
    without the layout's channels raise ``InputError`` (one line), the REMUS-shaped
    structural checks are replaced by the layout, and the search runs with it.
    """
    given = subspace_options_given({"method": method, "order": order, "harmonics": harmonics,
                                    "feedback_harmonics": feedback_harmonics, **options})
    if given:
        if layout is not None:
            raise ValueError(f"vehicle=... selects the AUV-aware lifted model, which does not "
                             f"take {', '.join(given)}")
        return None
    if is_experiment_list(u):  # several experiments: the structure of all of them
        u_all, y_all = np.concatenate(u), np.concatenate(y)
    else:
        u = u_all = np.asarray(u, dtype=float)
        y = y_all = np.asarray(y, dtype=float)
    if layout is not None:
        layout.check_channels(u_all, y_all)
        check_units(u_all, y_all, layout)  # a unit mistake is an error, not a fallback
        reason = None
    else:
        reason = check_auv_structure(u_all, y_all)
    if reason is not None:
        warnings.warn(f"AUV lifted model not used: {reason}; falling back to the generic "
                      "subspace/regression search", IdentificationWarning, stacklevel=3)
        return None
    try:
        return select_auv(u, y, dt, u_names=options.get("u_names"),
                          y_names=options.get("y_names"), layout=layout)
    except NoUsableCandidate as exc:
        warnings.warn(f"AUV lifted model not used: {exc}; falling back to the generic "
                      "subspace/regression search", IdentificationWarning, stacklevel=3)
        return None


#: ``identify`` passes several experiments (lists) to this strategy
auv_strategy.accepts_experiments = True
