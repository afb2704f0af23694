"""The functional entry point ``auvsid.identify(u, y, ...)`` and its automatic selection.

With every option given it builds the named estimator and fits it.  With options left out
(``method=None``, ``order=None``, ``harmonics="auto"``) it chooses them by validation on
held-back data, a change accepted only if it gains more than one point, and refits the choice
on all the data; it records the choice, the reason and the validation used in
``model.provenance["selection"]``.  One record is split 75/25 (free-run score of the last
quarter); several experiments are validated by holding out whole experiments
(leave-one-experiment-out, at most :data:`MAX_FOLDS` folds), each held-out experiment run free
from the initial state estimated on its first :data:`INIT_WINDOW` samples and scored after
them (:func:`experiment_score`).

Strategies for structured data (the AUV-aware lifted model of :mod:`auvsid.auv`) are listed
by name in :data:`STRATEGIES`, the one registry of this package, and imported only when
``identify`` runs: ``import auvsid.identify`` imports no strategy, and no strategy registers
itself by being imported.  A strategy is tried before the generic search and declines
(returns None) when the data lack the structure it needs or when the caller gave an option
it cannot honour; the generic search then runs and honours every option given.
"""

from __future__ import annotations

import importlib
import inspect
import warnings
from collections.abc import Callable

import numpy as np

from auvsid._validation import InputError, as_matrix, check_dt
from auvsid.identify._base import IdentificationWarning, is_experiment_list, unpack_experiments
from auvsid.identify.eiv import EIVMOESP
from auvsid.identify.moesp import MOESP
from auvsid.identify.narx import NARX
from auvsid.identify.pbsid import PBSID
from auvsid.identify.polynomial import ARX
from auvsid.identify.regression import StateRegression

__all__ = ["METHODS", "STRATEGIES", "experiment_folds", "experiment_score", "identify",
           "make_estimator", "register_strategy", "resolve_strategies", "selection_summary",
           "validation_score"]

#: method name -> (estimator class, fixed constructor arguments)
METHODS = {
    "moesp": (MOESP, {"variant": "ordinary"}),
    "pi-moesp": (MOESP, {"variant": "pi"}),
    "po-moesp": (MOESP, {"variant": "po"}),
    "eiv": (EIVMOESP, {}),
    "pbsid": (PBSID, {}),
    "regression": (StateRegression, {}),
    "narx": (NARX, {}),
    "arx": (ARX, {"center": True}),
}

#: methods tried by the automatic selection (ordinary MOESP and PI are dominated by PO-MOESP
#: under coloured noise: Verhaegen 1994)
AUTO_METHODS = ("po-moesp", "eiv", "pbsid", "regression")
#: harmonics tried by the automatic selection (None = linear), and feedback harmonics
AUTO_HARMONICS = (None, 2, 3)
AUTO_FEEDBACK = (None, 2)
#: a candidate must beat the incumbent by this many fit points to be accepted
ACCEPT_MARGIN = 1.0
#: fraction of the record used for estimation during selection (one record)
SPLIT = 0.75
#: several experiments: at most this many validation folds (leave-one-experiment-out up to
#: this many experiments; beyond, experiment i is held out in fold i mod MAX_FOLDS)
MAX_FOLDS = 5
#: samples at the start of a held-out experiment used to estimate its initial state (the
#: benchmark protocol's initialisation window); they are not scored
INIT_WINDOW = 50
#: state-space candidates of the chosen method refined by ``identify(..., refine=True)``
#: (the best by their unrefined validation score)
REFINE_CANDIDATES = 6
#: evaluations of each refinement run inside the search (the final refit has the default)
REFINE_SEARCH_NFEV = 100
#: ``refine="auto"`` refines when the data hold at most this many output samples (N l)
REFINE_AUTO_SIZE = 20_000

#: Strategies ``identify`` tries, in this order, before the generic search: callables or
#: ``"module:function"`` names, the latter imported when ``identify`` first needs them.
#: The AUV-aware selection (:func:`auvsid.auv.select.auv_strategy`) is the package's own.
STRATEGIES: list[str | Callable] = ["auvsid.auv.select:auv_strategy"]
#: the strategy of ``identify(..., vehicle=...)``: the vehicle's own AUV-aware model, by name
#: so that this package imports no strategy (``(model or None, layout name)``)
VEHICLE_STRATEGY = "auvsid.auv.select:vehicle_strategy"


def register_strategy(fn: str | Callable) -> str | Callable:
    """Add an identification strategy to :data:`STRATEGIES` (idempotent).

    ``fn(u, y, dt, *, method, order, harmonics, feedback_harmonics, seed_literal, stable,
    **options)`` returns a fitted model, or None to decline: when the data do not have the
    structure it needs, or when an option was given that it cannot honour (``identify``
    then runs the generic search, which honours them).  ``fn`` may be a callable or a
    ``"module:function"`` name.  Usable as a decorator; returns ``fn``.
    """
    if not (callable(fn) or (isinstance(fn, str) and fn.count(":") == 1)):
        raise TypeError(f"a strategy is a callable or a 'module:function' name, got {fn!r}")
    if fn not in STRATEGIES:
        STRATEGIES.append(fn)
    return fn


def resolve_strategies() -> list[Callable]:
    """The callables of :data:`STRATEGIES`, importing the ones given by name.

    >>> [f.__name__ for f in resolve_strategies()][:1]
    ['auv_strategy']
    """
    return [_resolve(entry) for entry in STRATEGIES]


def _resolve(entry: str | Callable) -> Callable:
    """A strategy given as ``"module:name"`` (imported now) or as the callable itself."""
    if not isinstance(entry, str):
        return entry
    module, _, name = entry.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ImportError(f"identify strategy {entry!r} cannot be loaded: {exc}") from exc


def _parameters(method: str) -> set[str]:
    cls, _ = METHODS[method]
    return set(inspect.signature(cls.__init__).parameters) - {"self"}


def make_estimator(method: str, **params):
    """Estimator instance for a method name of :data:`METHODS` with the given parameters.

    >>> make_estimator("po-moesp", order=4)
    MOESP(order=4)
    """
    try:
        cls, fixed = METHODS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; valid methods: {sorted(METHODS)}") from None
    valid = _parameters(method)
    kw = {k: v for k, v in {**fixed, **params}.items() if k in valid}
    bad = set(params) - valid
    if bad:
        raise ValueError(f"method {method!r} does not take {sorted(bad)}")
    return cls(**kw)


def validation_score(model, u, y, n_est: int) -> float:
    """Mean free-run fit % on samples n_est.. (clamped at -100 per output).

    The initial state is the least-squares x0 over the estimation part only; the model runs
    free over the whole record and only the held-back tail is scored.  A diverged or
    unstable model scores -inf.
    """
    from auvsid.metrics import fit_percent

    if not model.is_stable and not getattr(model, "guarded_by_free_run", False):
        return -np.inf  # (a NARX model's local linearisation says little: its run decides)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # the state from the estimation part (the model's own rule: a least-squares
            # x0 for the state-space models, the measured past for a NARX model)
            ysim = model.simulate(u, y_init=y[:n_est])
    except (InputError, FloatingPointError, np.linalg.LinAlgError):
        return -np.inf
    tail = ysim[n_est:]
    if not np.all(np.isfinite(tail)):
        return -np.inf
    fits = fit_percent(y[n_est:], tail)
    return float(np.mean(np.maximum(fits, -100.0)))


def experiment_score(model, u, y, window: int = INIT_WINDOW) -> float:
    """Free-run score of one held-out experiment, from its measured initial state.

    The initial state is estimated (:meth:`estimate_x0`) on the experiment's first
    ``min(window, n_samples // 2)`` samples; the model then runs free over the experiment and
    the samples after that window are scored as by :func:`validation_score` (mean fit %,
    clamped at -100 per output; -inf for a diverged or unstable model).

    Parameters
    ----------
    model : HammersteinModel
    u : ndarray, shape (n_samples, m)
    y : ndarray, shape (n_samples, l)
    window : int

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((400, 1)); y = np.zeros((400, 1)); y[0] = 3.0
    >>> for k in range(399):
    ...     y[k + 1] = 0.5 * y[k] + u[k]
    >>> m = identify(u[:300], y[:300], method="po-moesp", order=1, horizon=3)
    >>> round(experiment_score(m, u[300:], y[300:]), 6)
    100.0
    """
    return validation_score(model, u, y, max(1, min(int(window), u.shape[0] // 2)))


def experiment_folds(n_experiments: int, max_folds: int = MAX_FOLDS) -> list[list[int]]:
    """The held-out experiments of each validation fold.

    Leave-one-experiment-out for up to ``max_folds`` experiments; beyond, ``max_folds`` folds
    with experiment i held out in fold i mod ``max_folds`` (every experiment is held out
    once, the cost stays bounded).

    >>> experiment_folds(3), experiment_folds(7, 3)
    ([[0], [1], [2]], [[0, 3, 6], [1, 4], [2, 5]])
    """
    k = min(int(n_experiments), int(max_folds))
    return [list(range(i, n_experiments, k)) for i in range(k)]


class _SplitValidation:
    """One record: estimate on the first SPLIT, score the free run of the rest (x0 from the
    estimation part)."""

    def __init__(self, u, y):
        self.u, self.y = u, y
        self.n_est = int(SPLIT * u.shape[0])
        self.order_data = (u[: self.n_est], y[: self.n_est])
        self.label = f"mean free-run fit on the last {100 - int(100 * SPLIT)} %"
        self.record = {"kind": "split", "split": SPLIT,
                       "scored": "free run over the record, x0 from the estimation part, "
                                 "the held-back part scored"}

    def score(self, meth, params, dt):
        fitted = _try_fit(meth, params, *self.order_data, dt)
        if fitted is None:
            return -np.inf
        return validation_score(fitted.model_, self.u, self.y, self.n_est)


class _ExperimentValidation:
    """Several experiments: hold out whole experiments (:func:`experiment_folds`); each fold
    fits on the other experiments and scores every held-out one (:func:`experiment_score`);
    the score is the median over the folds (-inf if any fold fails or diverges).

    The median, not the mean: with few experiments one fold may hold out an experiment
    outside the regime the others cover (a zig-zag of a rudder angle no remaining run
    reached), where every candidate fails and the clamp at -100 decides; the median judges
    by the typical held-out experiment (the final model is refitted on all of them). A
    candidate that diverges on any held-out experiment stays out. Up to two folds the
    median is the mean."""

    def __init__(self, us, ys):
        self.us, self.ys = us, ys
        self.folds = experiment_folds(len(us))
        self.order_data = (us, ys)  # orders around the SV gap of all experiments
        kind = ("leave-one-experiment-out" if all(len(f) == 1 for f in self.folds)
                else f"{len(self.folds)}-fold by experiments")
        self.label = (f"mean free-run fit over {len(self.folds)} folds of held-out "
                      f"experiments ({kind})")
        self.record = {"kind": kind, "n_experiments": len(us), "folds": self.folds,
                       "init_window": INIT_WINDOW,
                       "scored": "each held-out experiment run free from x0 estimated on its "
                                 f"first {INIT_WINDOW} samples (at most half of it), scored "
                                 "after them; mean over its experiments, then the median over "
                                 "the folds"}

    def score(self, meth, params, dt):
        scores = []
        for held in self.folds:
            train = [i for i in range(len(self.us)) if i not in held]
            fitted = _try_fit(meth, params, [self.us[i] for i in train],
                              [self.ys[i] for i in train], dt)
            if fitted is None:
                return -np.inf
            s = [experiment_score(fitted.model_, self.us[i], self.ys[i]) for i in held]
            if not np.all(np.isfinite(s)):
                return -np.inf
            scores.append(float(np.mean(s)))
        return float(np.median(scores))


def _validation(u, y):
    """The validation of the search: split of one record, or held-out experiments."""
    if is_experiment_list(u):
        return _ExperimentValidation(u, y)
    return _SplitValidation(u, y)


def _n_outputs(y) -> int:
    return (y[0] if is_experiment_list(y) else y).shape[1]


def _refusal(method, params, u, y, dt) -> str | None:
    """The one-line reason an estimator refuses the data (None if it fits them): for the
    search's error when every candidate failed (e.g. an experiment too short for the
    horizon, named by the estimator)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            make_estimator(method, **params).fit(u, y, dt=dt)
    except (InputError, ValueError) as exc:
        return str(exc)
    except (np.linalg.LinAlgError, FloatingPointError):
        return None
    return None


def _try_fit(method, params, u, y, dt):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return make_estimator(method, **params).fit(u, y, dt=dt)
    except (InputError, np.linalg.LinAlgError, FloatingPointError, ValueError):
        return None



#: the options of ``identify`` and their values when left free; a different value given asks
#: for the subspace family, which the lifted AUV model is not (it has no state order,
#: horizon, seed-model harmonics, literal bases or stability constraint)
FREE_OPTIONS = {"method": None, "order": None, "horizon": None, "harmonics": "auto",
                "feedback_harmonics": "auto", "seed_literal": False, "stable": False}
#: options the lifted AUV model takes (channel names for the model)
AUV_OPTIONS = ("u_names", "y_names")


def subspace_options_given(options: dict) -> list[str]:
    """The options of an ``identify`` call that the lifted AUV model cannot honour.

    >>> subspace_options_given({"order": 4, "horizon": None, "stable": False, "past": 3})
    ['order', 'past']
    """
    given = []
    for name, value in options.items():
        if name in AUV_OPTIONS:
            continue
        if name in FREE_OPTIONS:
            free = FREE_OPTIONS[name]
            if value is free or (type(value) is type(free) and value == free):
                continue
        given.append(name)
    return sorted(given)


def identify(u, y=None, method=None, order=None, horizon=None, harmonics="auto",
             feedback_harmonics="auto", dt=None, seed_literal=False, stable=False, **options):
    """Identify a (Hammerstein) state-space model from input/output data.

    Parameters
    ----------
    u : array_like, shape (n_samples, m), IOData, or a list of either
        The inputs, or one :class:`auvsid.io.IOData` holding ``u``, ``y`` and ``dt``
        (then ``y`` and ``dt`` are not given).  Several experiments (separate runs of the
        same system) as a list (or tuple) of arrays, one per experiment, with ``y`` the list
        of their outputs, or as a list of IOData (one ``dt`` for all): see Notes.
    y : array_like, shape (n_samples, l), or a list of arrays
    method : str, optional
        "moesp", "pi-moesp", "po-moesp", "eiv", "pbsid", "regression", "narx" or "arx".
        None: chosen by validation among PO-MOESP, EIV, PBSID and state regression (those
        that take every option given), after the strategies of :data:`STRATEGIES`; then ARX
        (:class:`auvsid.identify.ARX`, orders na = nb in 1, 2, 3, 5, 8, nk 0 or 1) and NARX
        replace the choice only when they validate better.  "arx" searches the ARX orders.
    order : int, optional
        None: for each method, orders around the singular-value gap (and 1..max_order for
        small problems) are compared by validation.
    horizon : int, optional
        Future (= past) horizon; default per method
        (:func:`~auvsid.identify._base.default_horizon`).  State regression has no horizon,
        so a horizon leaves it out of the search (and ``method="regression"`` refuses it).
    harmonics : int, None or "auto"
        Input-basis harmonics; None = linear model; "auto" (the default when ``method`` or
        ``order`` is also left to the search) tries None, 2, 3.  With ``method`` and ``order``
        given, "auto" means None (linear), so a fully specified call does no search.
    feedback_harmonics : int, None or "auto"
        Deflated feedback-basis harmonics; "auto" tries None and 2 once the input part is
        chosen, and keeps the feedback only if validation accepts it.
    dt : float, optional
        Sample time (s).  Required on AUV data (three commands, six body velocities) when
        the structure is left to the search, since the AUV-aware model's actuator lags are
        in seconds; there it must also be a plausible AUV sample time
        (:func:`auvsid._validation.check_dt`).  Otherwise None means 1.0 (the sample is the
        time unit).
    seed_literal : bool
        The paper's literal bases (for comparison with the deflated ones).
    stable : bool
        Guarantee a stable A (see each estimator).
    **options
        Further estimator parameters (``past``, ``bd``, ``feedthrough``, ``max_order``, ...);
        an option that the named method does not take is refused (``ValueError``).
        ``vehicle=`` (a vehicle name such as ``"remus100-fossen"`` or ``"kvlcc2-mmg"``, the
        path of a vehicle file, a loaded vehicle, or a
        :class:`~auvsid.auv.layout.VehicleLayout`) names the vehicle the data come from:
        the AUV-aware lifted model is then built from its actuator list
        (:func:`auvsid.auv.layout.layout_from_vehicle`: each actuator's lag, thrust
        features for propellers and thrusters, u²-scheduled features for fins, the attitude
        block for a submerged vehicle) and searched as on REMUS-shaped data.  The commands
        are the vehicle's, in its order; the outputs its body velocities (all six, a ship's
        u, v, r), or those named by ``y_names`` when they are body-velocity names.  Data
        without those channels, or an option the lifted model does not take, are refused.

    Returns
    -------
    HammersteinModel or AUVLiftedModel
        ``model.provenance["selection"]`` records what was chosen and why.

    Notes
    -----
    Every option given is honoured or refused, never dropped.  On AUV data (three commands,
    six body velocities) with everything left free, the AUV-aware lifted model is searched
    (:func:`auvsid.auv.select.auv_strategy`).  That model has no state order, horizon,
    Fourier harmonics of the seed's bases, literal construction or stability constraint: a
    call that gives any of ``method``, ``order``, ``horizon``, ``harmonics``,
    ``feedback_harmonics``, ``seed_literal=True``, ``stable=True`` or an estimator option asks
    for the subspace family, and the generic search runs with those options.

    Several experiments are fitted as one data set (docs/io.md, "Several experiments"):
    Hankel and regression rows are formed inside each experiment and stacked, so no row
    spans two of them; the offsets are the means pooled over all experiments and basis
    ranges are taken over all of them; each experiment has its own initial state.  The
    search then holds out whole experiments (leave-one-experiment-out, at most
    :data:`MAX_FOLDS` folds), each held-out free run starting from the state estimated on
    its first :data:`INIT_WINDOW` samples; ``provenance["selection"]["validation"]`` says
    which validation was used.  The AUV-aware strategy takes several experiments too (its
    search holds out experiments the same way); a registered strategy that does not
    (no ``accepts_experiments`` attribute) is passed over, and the reason says so.  A list
    of one experiment is exactly the plain call.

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
    >>> m.provenance["selection"]["options"]["horizon"]
    4

    Two separate runs of the same system, one fit:

    >>> us, ys = [u[:300], u[300:]], [y[:300], y[300:]]
    >>> m2 = identify(us, ys, method="po-moesp", order=1, horizon=4)
    >>> np.round(m2.eigenvalues().real, 6), m2.provenance["n_experiments"]
    (array([0.8]), 2)
    """
    if method is not None and method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid methods: {sorted(METHODS)}")
    vehicle = options.pop("vehicle", None)
    refine = options.pop("refine", False)
    if refine not in (False, True, "auto"):
        raise InputError(f"refine must be True, False or 'auto', got {refine!r}")
    u, y, given = unpack_experiments("identify", u, y,
                                     {"dt": dt, "u_names": None, "y_names": None},
                                     accepted=("dt", "u_names", "y_names"))
    dt = given["dt"]
    # channel names (from IOData, or the AUV model's options) tell the NARX stage a
    # vehicle's mirror symmetry; they are not estimator options
    names = (given.get("u_names") or options.get("u_names"),
             given.get("y_names") or options.get("y_names"))
    if y is None:
        raise InputError("identify needs the outputs y (or one IOData holding u and y)")
    multi = is_experiment_list(u)  # checked lists of >= 2 experiments (one: plain arrays)
    if not multi:
        u = as_matrix("u", u, allow_1d=True)
        y = as_matrix("y", y, allow_1d=True)
    # the AUV-aware model (seconds-valued lags) may be tried: the same rule its strategy uses
    physical = not subspace_options_given(
        {"method": method, "order": order, "horizon": horizon, "harmonics": harmonics,
         "feedback_harmonics": feedback_harmonics, "seed_literal": seed_literal,
         "stable": stable, **options})
    dt = check_dt(dt, *((np.concatenate(u), np.concatenate(y)) if multi else (u, y)),
                  physical=physical)
    if not multi and u.shape[0] != y.shape[0]:
        raise InputError(f"u and y must have the same number of samples, got {u.shape[0]} "
                         f"and {y.shape[0]}")
    if refine == "auto":  # refinement only where it is cheap (docs/theory/pem.md)
        refine = (sum(a.size for a in y) if multi else y.size) <= REFINE_AUTO_SIZE
    base = dict(options)
    base.update(seed_literal=seed_literal, stable=stable)
    if horizon is not None:
        base["horizon"] = horizon
    if vehicle is not None:  # the vehicle's own AUV-aware model (auvsid.auv.layout)
        model, layout_name = _resolve(VEHICLE_STRATEGY)(
            u, y, dt, vehicle, y_names=names[1], method=method, order=order,
            harmonics=harmonics, feedback_harmonics=feedback_harmonics, **base)
        if model is not None:
            return model
        return _search(u, y, dt, method, order, harmonics, feedback_harmonics, base,
                       notes=[f"vehicle {layout_name}: every AUV-aware candidate "
                              "diverged in free run"], names=names)
    if method is not None:
        # NARX has no seed_literal/stable: their defaults (False) are not options given
        given = base if method not in ("narx", "arx") else {
            k: v for k, v in base.items() if not (k in ("seed_literal", "stable") and v is False)}
        bad = sorted(set(given) - _parameters(method))
        if bad:
            raise ValueError(f"method {method!r} does not take {', '.join(bad)}")
    if method == "narx" and order is not None:
        raise ValueError("method 'narx' has no state order: give its lags na, nb, nk (and "
                         "degree) instead of order")
    search = method is None or order is None
    if not search:
        h = None if harmonics == "auto" else harmonics
        fh = None if feedback_harmonics == "auto" else feedback_harmonics
        est = make_estimator(method, order=order, harmonics=h, feedback_harmonics=fh, **base)
        model = est.fit(u, y, dt=dt).model_
        if refine:
            from auvsid.identify.pem import refine as _refine

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = _refine(model, u, y)
        model.provenance["selection"] = {"searched": False, "reason": "all options given",
                                         "refined": bool(refine),
                                         "method": method, "order": int(est.order_),
                                         "harmonics": h, "feedback_harmonics": fh,
                                         "options": _used_options(est, base)}
        return model
    passed = []
    for strat in resolve_strategies():
        if multi and not getattr(strat, "accepts_experiments", False):
            passed.append(f"strategy {getattr(strat, '__name__', strat)} passed over: it takes "
                          "one record, not several experiments")
            continue
        model = strat(u, y, dt, method=method, order=order, harmonics=harmonics,
                      feedback_harmonics=feedback_harmonics, **base)
        if model is not None:
            if refine and isinstance(model.provenance.get("selection"), dict):
                model.provenance["selection"]["refined"] = False
                model.provenance["selection"]["refine_note"] = (
                    f"refine=True does not apply to {type(model).__name__} (auvsid.refine "
                    "takes a HammersteinModel)")
            return model
    return _search(u, y, dt, method, order, harmonics, feedback_harmonics, base, notes=passed,
                   names=names, refine=refine)


def _used_options(est, base: dict) -> dict:
    """The options given to the estimator, with the horizon it used (given or default)."""
    used = {k: v for k, v in base.items()}
    if hasattr(est, "horizon_"):
        used["horizon"] = int(est.horizon_)
    return used


def selection_summary(model) -> dict:
    """What ``identify`` used for ``model``: a flat table of plain values (for reports and
    the CLI's ``config.resolved.toml``), from ``model.provenance["selection"]``.

    Keys: ``model`` (class name), ``searched``, ``method``, ``order`` (state dimension),
    ``horizon``, ``harmonics``, ``feedback_harmonics``, ``seed_literal``, ``stable`` for the
    subspace family; ``model``, ``searched``, ``strategy``, ``label`` (the chosen lifting) for
    the AUV-aware model.  A value not set is None.

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((400, 1)); y = np.zeros((400, 1))
    >>> for k in range(399):
    ...     y[k + 1] = 0.5 * y[k] + u[k]
    >>> s = selection_summary(identify(u, y, method="po-moesp", order=1, horizon=3))
    >>> s["method"], s["order"], s["horizon"], s["searched"]
    ('po-moesp', 1, 3, False)
    """
    sel = (getattr(model, "provenance", None) or {}).get("selection", {}) or {}
    out = {"model": type(model).__name__, "searched": bool(sel.get("searched", False))}
    if "strategy" in sel:
        out.update(strategy=sel["strategy"], label=sel.get("label"))
        return out
    opts = sel.get("options", {}) or {}
    out.update(method=sel.get("method"), order=sel.get("order"), horizon=opts.get("horizon"),
               harmonics=sel.get("harmonics"), feedback_harmonics=sel.get("feedback_harmonics"),
               seed_literal=opts.get("seed_literal"), stable=opts.get("stable"))
    return out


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
                (est.horizon_ - 1) * _n_outputs(y))
    cands = set(range(max(1, n_gap - 2), min(n_top, n_gap + 2) + 1))
    cands |= set(range(1, min(n_top, 6) + 1))
    return sorted(cands)


def _search(u, y, dt, method, order, harmonics, feedback_harmonics, base, notes=(),
            names=None, refine=False):
    """The generic search: stage 1 method and order, stage 2 input harmonics, stage 3
    feedback harmonics, every candidate scored by the validation of :func:`_validation`
    (one record: 75/25 split; several experiments: held-out experiments)."""
    val = _validation(u, y)
    u_e, y_e = val.order_data  # the data the candidate orders are read from
    l = _n_outputs(y)
    table = []

    def evaluate(meth, params):
        score = val.score(meth, params, dt)
        entry = {"method": meth, **{k: params.get(k) for k in
                                    ("order", "harmonics", "feedback_harmonics")},
                 "score": None if not np.isfinite(score) else round(score, 3)}
        if meth == "regression":
            entry["order"] = l
        table.append(entry)
        return score

    narx_opts = _narx_options(base)
    if method == "narx":
        if narx_opts is None:
            raise ValueError(f"method 'narx' does not take "
                             f"{', '.join(sorted(set(base) - _parameters('narx')))}")
        reasons = list(notes)
        best = _narx_stage(val, dt, l, _n_inputs(u), (-np.inf, None, None), evaluate,
                           reasons, narx_opts, always=True, names=names)
        if best[1] is None:
            raise InputError("no NARX candidate produced a usable (stable, finite) model on "
                             "these data; check the excitation of the input and the data "
                             "length")
        return _finish(u, y, dt, best, base, val, reasons, table)
    if method == "arx":
        reasons = list(notes)
        best = _arx_stage(val, base, evaluate, reasons, (-np.inf, None, None), always=True)
        if best[1] is None:
            raise InputError("no ARX candidate produced a usable (stable, finite) model on "
                             "these data; check the excitation of the input and the data "
                             "length")
        return _finish(u, y, dt, best, base, val, reasons, table)
    methods = [method] if method is not None else [m for m in AUTO_METHODS if m != "narx"]
    if l > 12 and method is None:
        methods.remove("regression")
    skipped = list(notes)
    if method is None:
        # a method that cannot take an option given is not a candidate (never a silent drop)
        for meth in list(methods):
            bad = sorted(set(base) - _parameters(meth))
            if bad:
                methods.remove(meth)
                skipped.append(f"{meth} left out: it does not take {', '.join(bad)}")
        if not methods:
            raise ValueError(f"no method takes every option given ({', '.join(sorted(base))})")
    h_list = [harmonics] if harmonics != "auto" else [None]
    best = (-np.inf, None, None)
    # stage 1: method and order with the input part fixed (linear unless given)
    for meth in methods:
        params = {**base, "harmonics": h_list[0], "feedback_harmonics":
                  None if feedback_harmonics == "auto" else feedback_harmonics}
        orders = _orders_for(meth, params, u_e, y_e, dt, order)
        if not orders and isinstance(val, _ExperimentValidation):
            # several experiments: say why a method cannot take them (e.g. one experiment
            # too short for its horizon), never a silent drop
            why = _refusal(meth, {**params, "order": None}, u_e, y_e, dt)
            if why:
                skipped.append(f"{meth} left out: {why}")
                warnings.warn(f"identify: {meth} left out of the search: {why}",
                              IdentificationWarning, stacklevel=3)
        for n in orders:
            p = {**params, "order": n}
            s = evaluate(meth, p)
            if s > best[0]:
                best = (s, meth, p)
    if best[1] is None:
        why = _refusal(methods[0], {**base, "order": order}, u, y, dt)
        raise InputError("no method produced a usable (stable, finite) model on these data; "
                         + (f"{methods[0]} on all the data says: {why}" if why else
                            "check the excitation of the input and the data length"))
    reasons = skipped + [f"stage 1: {best[1]} order {best[2].get('order')} scored "
                         f"{best[0]:.2f} % ({val.label})"]
    # stage 2: input harmonics, accepted only with a gain > ACCEPT_MARGIN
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
    # stage 3b: linear ARX (docs/theory/polynomial.md), accepted with a gain > ACCEPT_MARGIN;
    # not when a state order or input/feedback harmonics were asked for
    if method is None and order is None and harmonics in ("auto", None) \
            and feedback_harmonics in ("auto", None):
        best = _arx_stage(val, base, evaluate, reasons, best)
    # stage 4: polynomial NARX refined by output error, accepted only when it shrinks the
    # held-out error (100 - fit) by NARX_GAIN
    if method is None and narx_opts is not None:
        best = _narx_stage(val, dt, l, _n_inputs(u), best, evaluate, reasons, narx_opts,
                           names=names)
    # stage 5: prediction-error refinement of the best state-space candidates
    # (auvsid.refine, docs/theory/pem.md), accepted with a gain > ACCEPT_MARGIN
    if refine:
        best = _refine_stage(val, dt, table, best, reasons)
    return _finish(u, y, dt, best, base, val, reasons, table)


def _refined_score(val, meth, params, dt):
    """Validation score of a candidate refined (simulation focus) on the estimation data."""
    from auvsid.identify.pem import refine

    def fit_refined(u, y):
        fitted = _try_fit(meth, params, u, y, dt)
        if fitted is None:
            return None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return refine(fitted.model_, u, y, max_nfev=REFINE_SEARCH_NFEV,
                              uncertainty=False)
        except (InputError, np.linalg.LinAlgError, FloatingPointError):
            return None

    if isinstance(val, _SplitValidation):
        model = fit_refined(*val.order_data)
        return -np.inf if model is None else validation_score(model, val.u, val.y, val.n_est)
    scores = []
    for held in val.folds:
        train = [i for i in range(len(val.us)) if i not in held]
        model = fit_refined([val.us[i] for i in train], [val.ys[i] for i in train])
        if model is None:
            return -np.inf
        s = [experiment_score(model, val.us[i], val.ys[i]) for i in held]
        if not np.all(np.isfinite(s)):
            return -np.inf
        scores.append(float(np.mean(s)))
    return float(np.mean(scores))


def _refine_stage(val, dt, table, best, reasons):
    """Refine the best REFINE_CANDIDATES state-space candidates; keep the best refined one
    when it scores above the incumbent by ACCEPT_MARGIN."""
    cands = [e for e in table if e["method"] not in ("narx", "arx") and e["score"] is not None
             and not e.get("refine")]
    cands.sort(key=lambda e: -e["score"])
    seen, chosen = set(), []
    for e in cands:
        key = (e["method"], e.get("order"), e.get("harmonics"), e.get("feedback_harmonics"))
        if key not in seen:
            seen.add(key)
            chosen.append(e)
    top = (-np.inf, None, None)
    base_params = best[2] if best[1] not in (None, "narx", "arx") else {}
    for e in chosen[:REFINE_CANDIDATES]:
        params = {**{k: v for k, v in base_params.items()
                     if k not in ("order", "harmonics", "feedback_harmonics")},
                  "order": e.get("order"), "harmonics": e.get("harmonics"),
                  "feedback_harmonics": e.get("feedback_harmonics")}
        if e["method"] == "regression":
            params.pop("order")
        s = _refined_score(val, e["method"], params, dt)
        table.append({"method": e["method"], "order": e.get("order"),
                      "harmonics": e.get("harmonics"),
                      "feedback_harmonics": e.get("feedback_harmonics"), "refine": True,
                      "score": None if not np.isfinite(s) else round(s, 3)})
        if s > top[0]:
            top = (s, e["method"], {**params, "refine": True})
    if top[1] is not None and top[0] > best[0] + ACCEPT_MARGIN:
        reasons.append(f"stage 5: {top[1]} order {top[2].get('order')} refined by its "
                       f"simulation error: {top[0]:.2f} % > {best[0]:.2f} % + {ACCEPT_MARGIN}")
        return top
    reasons.append("stage 5: refinement not accepted (best refined candidate "
                   + (f"{top[0]:.2f} %" if np.isfinite(top[0]) else "none") + ")")
    return best


#: a NARX candidate replaces the incumbent when its held-out error (100 - fit %) is at most
#: this fraction of the incumbent's (and lower by ACCEPT_MARGIN / 10 points at least)
NARX_GAIN = 0.8
#: NARX candidates with more parameters than this are not tried by the automatic search
NARX_MAX_PARAMETERS = 400


#: signals that change sign under a vehicle's port-starboard reflection (SNAME body-frame
#: names: sway v, roll p, yaw r, the rudder), and those that keep it (surge u, heave w,
#: pitch q, propeller, stern planes); a name in neither set leaves the symmetry unknown
ODD_NAMES = {"v", "p", "r", "phi", "psi", "sway", "roll", "yaw", "delta", "delta_r", "dr",
             "rudder", "rudder_angle"}
EVEN_NAMES = {"u", "w", "q", "theta", "surge", "heave", "pitch", "rpm", "n", "thrust",
              "propeller", "delta_s", "ds", "stern", "stern_plane"}


def mirror_parities(u_names, y_names):
    """Parities of the channels under a port-starboard reflection, from their names.

    Returns ``(input_parity, output_parity)`` (1 = odd, 0 = even), or None when a name is
    not a known body-frame quantity or no channel is odd (no symmetry to use).

    >>> mirror_parities(["delta"], ["u", "v", "r"])
    ([1], [0, 1, 1])
    >>> mirror_parities(["V1"], ["V2"]) is None
    True
    """
    if not u_names or not y_names:
        return None
    out = []
    for names in (u_names, y_names):
        par = []
        for name in names:
            key = str(name).strip().lower()
            if key in ODD_NAMES:
                par.append(1)
            elif key in EVEN_NAMES:
                par.append(0)
            else:
                return None
        out.append(par)
    return (out[0], out[1]) if any(out[0]) or any(out[1]) else None


def narx_candidates(l: int, m: int, parities=None) -> list[dict]:
    """The NARX structures the automatic search tries for l outputs and m inputs.

    One output: the input-output form of a low-order Hammerstein model with polynomial
    output feedback (the class of the Duffing-type benchmarks), orders 2 and 3 with the
    inputs' taps from u(k). Several outputs: the full-state form (the outputs are the state,
    as the body velocities of a vehicle are) with products of the channels and the
    sign-preserving quadratics of cross-flow drag; when the channels' names say how they
    behave under the vehicle's port-starboard reflection (:func:`mirror_parities`), the same
    structures restricted to the terms that symmetry allows are tried first, and then the
    second-order modulus manoeuvring form (Abkowitz 1964; Fossen 2011, §6.7): quadratic
    terms only, |v| v, |r| r and their products, u v, u r and u δ (forces growing with the
    speed), v r, v², r² and the rudder drag δ² in surge, without the cubics, which
    extrapolate beyond the identification range as their highest power.

    >>> [c["na"] for c in narx_candidates(1, 1)], narx_candidates(3, 1)[0]["cross"]
    ([2, 3], True)
    >>> narx_candidates(3, 1, ([1], [0, 1, 1]))[0]["output_parity"]
    [0, 1, 1]
    """
    if l == 1:
        return [dict(na=2, nb=3, nk=0, degree=3, nonlinear_lags=2),
                dict(na=3, nb=4, nk=0, degree=3, nonlinear_lags=3)]
    out = [dict(na=1, nb=1, nk=1, degree=3, cross=True, abs_terms=True),
           dict(na=1, nb=1, nk=1, degree=3, cross=False, abs_terms=True)]
    if parities is not None:  # the vehicle's mirror symmetry: half the terms of each
        sym = {"input_parity": list(parities[0]), "output_parity": list(parities[1])}
        out = [dict(na=1, nb=1, nk=1, degree=3, cross=False, abs_terms=True, **sym),
               dict(na=1, nb=1, nk=1, degree=2, cross=True, abs_terms=True, **sym),
               dict(na=1, nb=1, nk=1, degree=2, cross=True, abs_terms=True, input_degree=2,
                    **sym),
               dict(na=1, nb=1, nk=1, degree=2, cross=False, abs_terms=True, input_degree=2,
                    **sym)] + out
    return out


def _narx_size(c, l, m):
    from auvsid.kernels.narx import narx_term_matrix

    P, _ = narx_term_matrix(l, m, c["na"], c["nb"], degree=c.get("degree", 3),
                            nonlinear_lags=c.get("nonlinear_lags", 1),
                            cross=c.get("cross", False), abs_terms=c.get("abs_terms", False),
                            input_degree=c.get("input_degree", 1))
    return P.shape[0] * l


def _narx_options(base):
    """The options of ``base`` for NARX (None when one is given that NARX does not take)."""
    opts = {k: v for k, v in base.items()
            if not (k in ("seed_literal", "stable") and v is False)}
    return None if set(opts) - _parameters("narx") else opts


def _narx_stage(val, dt, l, m, best, evaluate, reasons, opts, always=False, names=None):
    """Score the NARX candidates (options given override theirs); return the new best."""
    structural = {"na", "nb", "nk", "degree", "nonlinear_lags", "input_degree", "cross",
                  "abs_terms", "output_parity", "input_parity"}
    parities = mirror_parities(*names) if names else None
    cands = ([{}] if structural & set(opts) else narx_candidates(l, m, parities))
    top = (-np.inf, None, None)
    for c in cands:
        p = {**NARX_DEFAULTS, **c, **opts}
        if not always and _narx_size(p, l, m) > NARX_MAX_PARAMETERS:
            continue
        s = evaluate("narx", p)
        if s > top[0]:
            top = (s, "narx", p)
    if top[1] is None:
        reasons.append("stage 4: no NARX candidate gave a finite held-out free run")
        return best
    if always or best[1] is None or (
            (100.0 - top[0]) <= NARX_GAIN * (100.0 - best[0])
            and top[0] > best[0] + ACCEPT_MARGIN / 10):
        reasons.append(f"stage 4: narx na={top[2]['na']} nb={top[2]['nb']} nk={top[2]['nk']} "
                       f"degree {top[2]['degree']} scored {top[0]:.2f} %"
                       + ("" if best[1] is None else
                          f", its held-out error at most {NARX_GAIN} of {best[0]:.2f} %'s"))
        return top
    reasons.append(f"stage 4: narx scored {top[0]:.2f} %, not enough below the error of "
                   f"{best[0]:.2f} % (needs {NARX_GAIN} of it)")
    return best


#: the ARX structures the automatic search tries: na = nb, with and without feedthrough
ARX_CANDIDATES = tuple({"na": n, "nb": n, "nk": k} for n in (1, 2, 3, 5, 8) for k in (1, 0))


def _arx_options(base):
    """The options of ``base`` for ARX (None when one is given that ARX does not take)."""
    opts = {k: v for k, v in base.items()
            if not (k in ("seed_literal", "stable") and v is False)}
    return None if set(opts) - _parameters("arx") else opts


def _arx_stage(val, base, evaluate, reasons, best, always=False):
    """Score the ARX candidates (:data:`ARX_CANDIDATES`; orders given override theirs) and
    return the new best: ARX replaces the incumbent only when it validates better by
    ACCEPT_MARGIN (or ``always``, for ``method="arx"``)."""
    opts = _arx_options(base)
    if opts is None:
        reasons.append("stage 3b: arx left out: it does not take "
                       + ", ".join(sorted(set(base) - _parameters("arx")
                                          - {"seed_literal", "stable"})))
        return best
    cands = [{}] if {"na", "nb", "nk"} & set(opts) else ARX_CANDIDATES
    top = (-np.inf, None, None)
    for c in cands:
        p = {**{"na": 2, "nb": 2, "nk": 1}, **c, **opts}
        sc = evaluate("arx", p)
        if sc > top[0]:
            top = (sc, "arx", p)
    if top[1] is None:
        reasons.append("stage 3b: no ARX candidate gave a finite held-out free run")
        return best
    label = f"arx na={top[2]['na']} nb={top[2]['nb']} nk={top[2]['nk']}"
    if always or best[1] is None or top[0] > best[0] + ACCEPT_MARGIN:
        reasons.append(f"stage 3b: {label} scored {top[0]:.2f} %")
        return top
    reasons.append(f"stage 3b: {label} scored {top[0]:.2f} %, not above {best[0]:.2f} % + "
                   f"{ACCEPT_MARGIN}")
    return best


#: the NARX parameters of a candidate not set by it
#: (``balance``: several outputs are refined with each weighted by its start error, so the
#: refinement does not trade the yaw rate for the surge speed; see :class:`NARX`)
NARX_DEFAULTS = {"na": 2, "nb": 2, "nk": 0, "degree": 3, "max_nfev": 40, "balance": True}


def _n_inputs(u) -> int:
    return (u[0] if is_experiment_list(u) else u).shape[1]


def _finish(u, y, dt, best, base, val, reasons, table):
    """Refit the chosen candidate on all the data and record the selection."""
    score, meth, params = best
    refined = bool(params.pop("refine", False)) if isinstance(params, dict) else False
    if meth == "narx":
        base = _narx_options(base) or {}
    if meth == "arx":
        base = _arx_options(base) or {}
    est = make_estimator(meth, **params).fit(u, y, dt=dt)  # refit on all the data
    model = est.model_
    if refined:  # the chosen candidate was validated refined: refine the refit too
        from auvsid.identify.pem import refine

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = refine(model, u, y)
    model.provenance["selection"] = {
        "searched": True, "method": meth, "order": int(est.order_),
        "harmonics": params.get("harmonics"), "feedback_harmonics":
        params.get("feedback_harmonics"), "validation_score": round(float(score), 3),
        "split": val.record.get("split"), "validation": val.record,
        "reason": "; ".join(reasons), "candidates": table,
        "options": _used_options(est, base),
        "refined": refined,
    }
    return model
