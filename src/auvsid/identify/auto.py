"""The functional entry point ``auvsid.identify(u, y, ...)`` and its automatic selection.

With every option given it builds the named estimator and fits it.  With options left out
(``method=None``, ``order=None``, ``harmonics="auto"``) it chooses them by validation on a
held-back part of the data, in the spirit of ``algorithms.md`` §10.4 (split 75/25 inside the
record, free-run score of the held-back part, a change accepted only if it gains more than one
point, refit on the whole record), and records the choice and the reason in
``model.provenance["selection"]``.

AUV-aware strategies (the §10 recipe: command lags, attitude reconstruction, scheduled fin
terms) plug in through :func:`register_strategy`: a strategy is tried first and may decline
(return None) when the data do not have the structure it needs; the generic selection then
runs.  No strategy is registered by this module.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from auvsid._validation import InputError, as_matrix
from auvsid.identify.eiv import EIVMOESP
from auvsid.identify.moesp import MOESP
from auvsid.identify.pbsid import PBSID
from auvsid.identify.regression import StateRegression

__all__ = ["METHODS", "identify", "make_estimator", "register_strategy", "validation_score"]

#: method name -> (estimator class, fixed constructor arguments)
METHODS = {
    "moesp": (MOESP, {"variant": "ordinary"}),
    "pi-moesp": (MOESP, {"variant": "pi"}),
    "po-moesp": (MOESP, {"variant": "po"}),
    "eiv": (EIVMOESP, {}),
    "pbsid": (PBSID, {}),
    "regression": (StateRegression, {}),
}

#: methods tried by the automatic selection (ordinary MOESP and PI are dominated by PO, §2.3)
AUTO_METHODS = ("po-moesp", "eiv", "pbsid", "regression")
#: harmonics tried by the automatic selection (None = linear), and feedback harmonics
AUTO_HARMONICS = (None, 2, 3)
AUTO_FEEDBACK = (None, 2)
#: a candidate must beat the incumbent by this many fit points to be accepted (§10.4 step 2)
ACCEPT_MARGIN = 1.0
#: fraction of the record used for estimation during selection (§10.4 step 1)
SPLIT = 0.75

_STRATEGIES: list[Callable] = []


def register_strategy(fn: Callable) -> Callable:
    """Register an identification strategy tried by ``identify`` before the generic search.

    ``fn(u, y, dt, **options)`` returns a fitted ``HammersteinModel`` or None to decline
    (e.g. the §10.4 AUV recipe declines unless the outputs are the six body velocities).
    Usable as a decorator; returns ``fn``.
    """
    _STRATEGIES.append(fn)
    return fn


def make_estimator(method: str, **params):
    """Estimator instance for a method name of :data:`METHODS` with the given parameters.

    >>> make_estimator("po-moesp", order=4)
    MOESP(order=4)
    """
    try:
        cls, fixed = METHODS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; valid methods: {sorted(METHODS)}") from None
    import inspect

    valid = set(inspect.signature(cls.__init__).parameters) - {"self"}
    kw = {k: v for k, v in {**fixed, **params}.items() if k in valid}
    bad = set(params) - valid
    if bad:
        raise ValueError(f"method {method!r} does not take {sorted(bad)}")
    return cls(**kw)


def validation_score(model, u, y, n_est: int) -> float:
    """Mean free-run fit % on samples n_est.. (clamped at -100 per output, §10.4 step 1).

    The initial state is the least-squares x0 over the estimation part only; the model runs
    free over the whole record and only the held-back tail is scored.  A diverged or
    unstable model scores -inf.
    """
    from auvsid.metrics import fit_percent

    if not model.is_stable:
        return -np.inf
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x0 = model.estimate_x0(u[:n_est], y[:n_est])
            ysim = model.simulate(u, x0=x0)
    except (InputError, FloatingPointError, np.linalg.LinAlgError):
        return -np.inf
    tail = ysim[n_est:]
    if not np.all(np.isfinite(tail)):
        return -np.inf
    fits = fit_percent(y[n_est:], tail)
    return float(np.mean(np.maximum(fits, -100.0)))


def _try_fit(method, params, u, y, dt):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return make_estimator(method, **params).fit(u, y, dt=dt)
    except (InputError, np.linalg.LinAlgError, FloatingPointError, ValueError):
        return None


def identify(u, y, method=None, order=None, horizon=None, harmonics="auto",
             feedback_harmonics="auto", dt=1.0, seed_literal=False, stable=False, **options):
    """Identify a (Hammerstein) state-space model from input/output data.

    Parameters
    ----------
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l)
    method : {"moesp", "pi-moesp", "po-moesp", "eiv", "pbsid", "regression"}, optional
        None: chosen by validation among PO-MOESP, EIV, PBSID and state regression.
    order : int, optional
        None: for each method, orders around the singular-value gap (and 1..max_order for
        small problems) are compared by validation.
    horizon : int, optional
        Future (= past) horizon; default per method
        (:func:`~auvsid.identify._base.default_horizon`).
    harmonics : int, None or "auto"
        Input-basis harmonics; None = linear model; "auto" (the default when ``method`` or
        ``order`` is also left to the search) tries None, 2, 3.  With ``method`` and ``order``
        given, "auto" means None (linear), so a fully specified call does no search.
    feedback_harmonics : int, None or "auto"
        Deflated feedback-basis harmonics (§9); "auto" tries None and 2 once the input part is
        chosen, and keeps the feedback only if validation accepts it (§10.4).
    dt : float
        Sample time (s).
    seed_literal : bool
        The paper's literal bases (for comparison, §9).
    stable : bool
        Guarantee a stable A (see each estimator).
    **options
        Further estimator parameters (``past``, ``bd``, ``feedthrough``, ``max_order``, ...).

    Returns
    -------
    HammersteinModel
        ``model.provenance["selection"]`` records what was chosen and why.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((600, 1))
    >>> x = 0.0; y = np.empty((600, 1))
    >>> for k in range(600):
    ...     y[k] = x; x = 0.8 * x + u[k, 0]
    >>> m = identify(u, y, method="po-moesp", order=1, horizon=4)
    >>> np.round(m.eigenvalues().real, 6)
    array([0.8])
    """
    if method is not None and method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid methods: {sorted(METHODS)}")
    u = as_matrix("u", u, allow_1d=True)
    y = as_matrix("y", y, allow_1d=True)
    if u.shape[0] != y.shape[0]:
        raise InputError(f"u and y must have the same number of samples, got {u.shape[0]} "
                         f"and {y.shape[0]}")
    base = dict(options)
    base.update(seed_literal=seed_literal, stable=stable)
    if horizon is not None:
        base["horizon"] = horizon
    search = method is None or order is None
    if not search:
        h = None if harmonics == "auto" else harmonics
        fh = None if feedback_harmonics == "auto" else feedback_harmonics
        est = make_estimator(method, order=order, harmonics=h, feedback_harmonics=fh, **base)
        model = est.fit(u, y, dt=dt).model_
        model.provenance["selection"] = {"searched": False, "reason": "all options given"}
        return model
    for strat in _STRATEGIES:
        model = strat(u, y, dt, method=method, order=order, harmonics=harmonics,
                      feedback_harmonics=feedback_harmonics, **base)
        if model is not None:
            return model
    return _search(u, y, dt, method, order, harmonics, feedback_harmonics, base)


def _orders_for(method, params, u, y, dt, order):
    """Candidate orders: the user's, or the SV-gap order and its neighbours (all of 1..6 and
    the gap's neighbourhood up to max_order for small problems)."""
    if order is not None:
        return [int(order)]
    if method == "regression":
        return [None]
    est = _try_fit(method, {**params, "order": None}, u, y, dt)
    if est is None:
        return []
    n_gap = est.order_
    n_top = min(int(params.get("max_order") or 10), est.singular_values_.size - 1,
                (est.horizon_ - 1) * y.shape[1])
    cands = set(range(max(1, n_gap - 2), min(n_top, n_gap + 2) + 1))
    cands |= set(range(1, min(n_top, 6) + 1))
    return sorted(cands)


def _search(u, y, dt, method, order, harmonics, feedback_harmonics, base):
    N = u.shape[0]
    n_est = int(SPLIT * N)
    u_e, y_e = u[:n_est], y[:n_est]
    table = []

    def evaluate(meth, params):
        fitted = _try_fit(meth, params, u_e, y_e, dt)
        if fitted is None:
            score = -np.inf
        else:
            score = validation_score(fitted.model_, u, y, n_est)
        entry = {"method": meth, **{k: params.get(k) for k in
                                    ("order", "harmonics", "feedback_harmonics")},
                 "score": None if not np.isfinite(score) else round(score, 3)}
        if meth == "regression":
            entry["order"] = y.shape[1]
        table.append(entry)
        return score

    methods = [method] if method is not None else list(AUTO_METHODS)
    if y.shape[1] > 12 and method is None:
        methods.remove("regression")
    h_list = [harmonics] if harmonics != "auto" else [None]
    best = (-np.inf, None, None)
    # stage 1: method and order with the input part fixed (linear unless given)
    for meth in methods:
        params = {**base, "harmonics": h_list[0], "feedback_harmonics":
                  None if feedback_harmonics == "auto" else feedback_harmonics}
        for n in _orders_for(meth, params, u_e, y_e, dt, order):
            p = {**params, "order": n}
            s = evaluate(meth, p)
            if s > best[0]:
                best = (s, meth, p)
    if best[1] is None:
        raise InputError("no method produced a usable (stable, finite) model on these data; "
                         "check the excitation of the input and the data length")
    reasons = [f"stage 1: {best[1]} order {best[2].get('order')} scored {best[0]:.2f} % "
               f"(mean free-run fit on the last {100 - int(100 * SPLIT)} %)"]
    # stage 2: input harmonics, accepted only with a gain > ACCEPT_MARGIN (§10.4)
    if harmonics == "auto":
        for h in AUTO_HARMONICS[1:]:
            p = {**best[2], "harmonics": h}
            s = evaluate(best[1], p)
            if s > best[0] + ACCEPT_MARGIN:
                reasons.append(f"harmonics {h}: {s:.2f} % > {best[0]:.2f} % + {ACCEPT_MARGIN}")
                best = (s, best[1], p)
    # stage 3: feedback harmonics
    if feedback_harmonics == "auto":
        for fh in AUTO_FEEDBACK[1:]:
            p = {**best[2], "feedback_harmonics": fh}
            s = evaluate(best[1], p)
            if s > best[0] + ACCEPT_MARGIN:
                reasons.append(f"feedback_harmonics {fh}: {s:.2f} % > {best[0]:.2f} % + "
                               f"{ACCEPT_MARGIN}")
                best = (s, best[1], p)
    score, meth, params = best
    est = make_estimator(meth, **params).fit(u, y, dt=dt)  # refit on the whole record
    model = est.model_
    model.provenance["selection"] = {
        "searched": True, "method": meth, "order": int(est.order_),
        "harmonics": params.get("harmonics"), "feedback_harmonics":
        params.get("feedback_harmonics"), "validation_score": round(float(score), 3),
        "split": SPLIT, "reason": "; ".join(reasons), "candidates": table,
    }
    return model
