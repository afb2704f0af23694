"""Simulation, prediction and state estimation as free functions over the model protocol.

After python-control's ``forced_response``: ``simulate(model, u, x0)`` returns a
:class:`~auvsid.model.base.Response` with ``t, u, y, x``; ``predict(model, u, y, steps)`` the
k-step-ahead prediction; ``estimate_x0(model, u, y)`` the least-squares initial state. Each
validates the signals, calls the model's kernel hook and issues the warnings; the methods
``model.simulate`` etc. are thin wrappers of these.

``simulate(model, u, y_init=y[:w])`` starts the free run from measured data, as MATLAB's
``compare``/``findstates`` and the nonlinear benchmarks' initialisation window do: the state
at sample 0 is ``estimate_x0(model, u[:w], y[:w])`` and the run then goes free over all of
``u``. :func:`choose_initial_state` decides between that and a start from rest for a log
(docs/theory/hammerstein.md#free-run-from-measured-data).

The linear-algebra helpers of the Hammerstein model (observability matrix, window observer,
chunked least-squares x0, similarity transform, rank-1 separation) are small pure functions
here too.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from auvsid._threads import single_threaded_blas
from auvsid._validation import InputError, as_matrix, as_vector
from auvsid.basis import RangeWarning
from auvsid.kernels.basis import FeedbackArgs
from auvsid.kernels.freerun import Guard, hammerstein_free_run, no_feedback
from auvsid.model.base import DivergenceWarning, Response

__all__ = [
    "INIT_WINDOW",
    "REST_SAMPLES",
    "REST_TOL",
    "InitialState",
    "choose_initial_state",
    "closed_loop",
    "estimate_x0",
    "linear_response",
    "observability",
    "observability_index",
    "observer_taps",
    "predict",
    "separate_rank1",
    "similarity",
    "simulate",
    "x0_least_squares",
]


# ----------------------------------------------------------------------------- free functions


def check_steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"steps must be an integer >= 1, got {steps!r}")
    return int(steps)


def simulate(model, u, x0=None, *, y_init=None, divergence_limit=None, states=True,
             _stacklevel=2, **options) -> Response:
    """Free run of ``model`` on the raw inputs u with its own outputs in the feedback.

    The run starts from ``x0`` (default: rest) or, with ``y_init``, from the state estimated
    from measured data: ``y_init`` holds the measured outputs over the first n_init samples
    of ``u``, the state at sample 0 is ``estimate_x0(model, u[:n_init], y_init)`` (the
    model's own estimator: least squares over the window for the Hammerstein model, the
    measured output for the AUV-aware model, whose lag states start at the first command),
    and the run then goes free from sample 0 over all of ``u``. The first n_init samples
    are therefore a fitted reconstruction, not a prediction: score after them (the
    ``skip`` argument of :func:`auvsid.metrics.fit_percent`). This is MATLAB's
    ``compare(data, sys, 'InitialCondition', 'estimate')`` on a window, and the state
    initialisation of the nonlinear benchmarks (their 50-sample window).

    Divergence guard: the run stops at the first step where an output is not finite or
    leaves ``|y - centre| > limit`` (default 5 (hi - lo) of the feedback range; no finite
    limit for a model without feedback). The rows from that step on are NaN and a
    :class:`~auvsid.model.DivergenceWarning` names the step, so a diverged run can never pass
    for a fit. Outputs clipped to the feedback range give one
    :class:`~auvsid.basis.RangeWarning`.

    Parameters
    ----------
    model : Model
        A :class:`~auvsid.model.HammersteinModel`, :class:`~auvsid.auv.model.AUVLiftedModel`
        or any other implementation of the protocol.
    u : array_like, shape (n_samples, m)
        Raw inputs.
    x0 : array_like, shape (n,), optional
        Initial state (default 0: the model's rest at the offsets).
    y_init : array_like, shape (n_init, l), optional
        Measured outputs over the first n_init samples of ``u`` (1 <= n_init <= n_samples,
        finite, at least ceil(n / l) samples); the initial state is estimated from them.
        Not together with ``x0``.
    divergence_limit : float or array_like, shape (l,), optional
        Override the guard's limit (deviation units).
    states : bool
        Also return the states (``Response.x``; None otherwise, which saves a copy for
        models whose state is more than their kernel's output).
    **options
        Model-specific (``attitude0`` for the AUV model).

    Returns
    -------
    Response
        ``t`` (n_samples,), ``u``, ``y`` (n_samples, l) raw outputs, ``x`` the states and
        ``diverged_at``.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> r = simulate(HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1),
    ...              np.ones((3, 1)))
    >>> r.t.tolist(), r.y.ravel().tolist(), r.x.ravel().tolist()
    ([0.0, 0.1, 0.2], [0.0, 1.0, 1.5], [0.0, 1.0, 1.5])

    A log that starts away from rest: the state is estimated from its first samples.

    >>> m = HammersteinModel([[0.9]], [[0.1]], [[1.0]], [[0.0]])
    >>> u = np.ones((40, 1))
    >>> y = m.simulate(u, x0=[4.0])                     # "measured": starts at y = 4
    >>> y_hat = simulate(m, u, y_init=y[:5]).y
    >>> float(np.abs(y_hat - y).max()) < 1e-12, float(np.abs(m.simulate(u) - y).max()) > 1
    (True, True)
    """
    u = model._check_u(u)
    if y_init is not None:
        if x0 is not None:
            raise InputError("give x0 or y_init, not both: y_init estimates the initial state")
        x0, start = measured_start(model, u, y_init)
        options = {**start, **{k: v for k, v in options.items() if v is not None}}
    x0 = None if x0 is None else as_vector("x0", x0, model.n_states)
    limit = None
    if divergence_limit is not None:
        limit = np.broadcast_to(np.asarray(divergence_limit, dtype=float),
                                (model.n_outputs,)).copy()
        if np.any(~(limit > 0)):
            raise InputError(f"divergence_limit must be > 0, got {divergence_limit!r}")
    Y, X, clipped, stop = model._free_run(u, x0, limit, states=states, **options)
    n = u.shape[0]
    if stop >= 0:
        warnings.warn(
            f"free run diverged at sample {stop} of {n} (output non-finite, beyond the "
            "divergence limit, or no fixed point of the algebraic loop); samples from there "
            "on are NaN",
            DivergenceWarning,
            stacklevel=_stacklevel,
        )
    if clipped is not None and clipped.any():
        frac = clipped / max(n, 1)
        warnings.warn(
            "simulated outputs left the feedback range and were clipped in the basis: "
            + ", ".join(f"{model.y_names[j]} ({100 * frac[j]:.2g} %)"
                        for j in np.flatnonzero(clipped)),
            RangeWarning,
            stacklevel=_stacklevel,
        )
    return Response(t=model.dt * np.arange(n), u=u, y=Y, x=X,
                    diverged_at=None if stop < 0 else int(stop),
                    u_names=list(model.u_names), y_names=list(model.y_names))


def measured_start(model, u, y_init):
    """Initial state and start options of a free run from measured outputs.

    ``x0 = estimate_x0(model, u[:n_init], y_init)`` through the model's own estimator; a
    model whose free run has more start values than its ``x0`` (the AUV-aware model's
    command lags) gives them by an optional hook ``_start_options(u_init, y_init)``
    returning keyword options of its ``_free_run``.

    Parameters
    ----------
    model : Model
    u : ndarray, shape (n_samples, m)
        Validated raw inputs.
    y_init : array_like, shape (n_init, l)
        Measured outputs over the first n_init samples of u.

    Returns
    -------
    x0 : ndarray, shape (n,);  options : dict

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> u = np.ones((10, 1))
    >>> x0, opts = measured_start(m, u, m.simulate(u, x0=[3.0])[:4])
    >>> x0.round(12).tolist(), opts
    ([3.0], {})
    """
    l = model.n_outputs
    y_init = as_matrix("y_init", y_init, l, allow_1d=l == 1)
    n_init, n = y_init.shape[0], u.shape[0]
    if n_init > n:
        raise InputError(f"y_init has {n_init} samples but u only {n}: y_init holds the "
                         "measured outputs over the first samples of u")
    need = min_init_samples(model)
    if n_init < need:
        raise InputError(f"y_init has {n_init} samples of {l} outputs: at least {need} are "
                         f"needed to determine the model's {model.n_states} states")
    x0 = estimate_x0(model, u[:n_init], y_init)
    hook = getattr(model, "_start_options", None)
    return x0, (dict(hook(u[:n_init], y_init)) if hook is not None else {})


def min_init_samples(model) -> int:
    """Fewest measured samples that determine the model's state: its own
    ``min_init_samples`` when it has one (a NARX model's past is its last max(na, nk+nb-1)
    outputs), else ceil(n / l) (a state-space model's observability bound)."""
    own = getattr(model, "min_init_samples", None)
    if own is not None:
        return max(1, int(own))
    return max(1, math.ceil(model.n_states / max(model.n_outputs, 1)))


#: default initialisation window (samples), as the nonlinear benchmarks' protocol
INIT_WINDOW = 50
#: a log starts at rest when its first samples stay within this fraction of each output's
#: range of the model's free run from rest
REST_TOL = 0.1
#: samples at the start of a log that the "at rest" rule compares (their median distance)
REST_SAMPLES = 10


@dataclass(frozen=True)
class InitialState:
    """How a free run on a log starts: the decision of :func:`choose_initial_state`.

    Attributes
    ----------
    mode : {"rest", "measured"}
    window : int
        Samples of the log the decision looked at; with ``mode="measured"`` the state is
        estimated from them and scores start after them.
    requested : {"auto", "rest", "measured"}
    offset : dict
        Output name -> distance of the log's first samples from the model's free run from
        rest (:func:`rest_offset`), as a fraction of the output's range over the log.
    tol : float
        The fraction above which "auto" takes the measured state.
    note : str
        Why "auto" kept rest for a log that is not at rest (the model cannot estimate its
        state from the window), else empty.
    """

    mode: str
    window: int
    requested: str = "auto"
    offset: dict = field(default_factory=dict)
    tol: float = REST_TOL
    note: str = ""

    @property
    def measured(self) -> bool:
        return self.mode == "measured"

    @property
    def skip(self) -> int:
        """Samples a score leaves out: the window when the state was fitted on it."""
        return self.window if self.measured else 0

    def describe(self) -> str:
        """One line: ``"estimated from the first 50 samples"`` or ``"rest"`` (and why)."""
        what = (f"estimated from the first {self.window} samples" if self.measured
                else "rest")
        if self.requested != "auto":
            return f"{what} (requested)"
        worst = max(self.offset.items(), key=lambda kv: kv[1], default=None)
        if worst is None:
            return what
        rel = "above" if worst[1] > self.tol else "within"
        why = f"; {self.note}" if self.note else ""
        return (f"{what} (auto: the log starts {100 * worst[1]:.3g} % of {worst[0]}'s "
                f"range from the model's rest, {rel} {100 * self.tol:g} %{why})")

    def to_dict(self) -> dict:
        return {"mode": self.mode, "requested": self.requested, "window": self.window,
                "description": self.describe(), "offset_fraction": dict(self.offset),
                "tol": self.tol, "note": self.note}


def rest_offset(model, u, y, window=REST_SAMPLES):
    """How far a log starts from the model's rest, per output, as a fraction of its range.

    The median over the first ``window`` samples of |y(k) - y_rest(k)|, y_rest the model's
    free run from rest on the same inputs, divided by the output's range over the whole log
    (1st to 99th percentile). The median of a few samples at the very start is robust to
    measurement noise and spikes, and is not yet affected by the model's own error, which
    a free run from rest accumulates later; a log recorded away from rest (under way, at
    an operating point, cut from a longer record) is off by its whole offset from the first
    sample on.

    Parameters
    ----------
    model : Model
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l)
    window : int
        Samples compared (default :data:`REST_SAMPLES`).

    Returns
    -------
    ndarray, shape (l,)
        inf where an output's range is zero but its start is off the model's rest.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.9]], [[0.1]], [[1.0]], [[0.0]])
    >>> u = np.ones((200, 1))
    >>> rest_offset(m, u, m.simulate(u), 20).tolist()
    [0.0]
    >>> bool(rest_offset(m, u, m.simulate(u, x0=[5.0]), 20)[0] > 0.1)
    True
    """
    u = model._check_u(u)
    y = model._check_y(y, u.shape[0])
    w = int(window)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a diverging start is judged by its numbers
        rest = simulate(model, u[:w], states=False).y
    d = np.median(np.abs(y[:w] - rest), axis=0)
    d = np.where(np.isfinite(d), d, np.inf)
    lo, hi = np.percentile(y, [1.0, 99.0], axis=0)
    span = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(span > 0, d / np.where(span > 0, span, 1.0),
                        np.where(d > 0, np.inf, 0.0))


def choose_initial_state(model, u, y, mode="auto", window=None, tol=REST_TOL):
    """Start a free run on a log from rest or from its measured first samples.

    ``"auto"`` takes the measured state when the log does not start at the model's rest:
    when the first samples (:data:`REST_SAMPLES`, or the window if shorter) of any output
    are further than ``tol`` of that output's range from the model's free run from rest
    (:func:`rest_offset`: a ship logged at 1.2 m/s, an AUV at 1.5 m/s, a record cut from a
    longer one). A record that starts at rest stays within the noise of that run and is
    simulated from rest. A model that cannot estimate its state from the window (e.g. one
    with feedthrough of its feedback basis, N2 != 0) is run from rest, and the choice says
    why; with ``mode="measured"`` that is an error.

    Parameters
    ----------
    model : Model
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l)
    mode : {"auto", "rest", "measured"}
    window : int, optional
        Initialisation window (default :data:`INIT_WINDOW`, at most a quarter of the log,
        at least the ceil(n / l) samples the state needs).
    tol : float
        Fraction of each output's range (default :data:`REST_TOL`).

    Returns
    -------
    InitialState
        Simulate with ``y_init=y[:s.window]`` when ``s.measured``, score from ``s.skip``.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.9]], [[0.1]], [[1.0]], [[0.0]])
    >>> u = np.ones((400, 1))
    >>> choose_initial_state(m, u, m.simulate(u)).mode
    'rest'
    >>> s = choose_initial_state(m, u, m.simulate(u, x0=[5.0]))
    >>> s.mode, s.window, s.describe().split(" (")[0]
    ('measured', 50, 'estimated from the first 50 samples')
    """
    if mode not in ("auto", "rest", "measured"):
        raise InputError(f"initial state must be 'auto', 'rest' or 'measured', got {mode!r}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        raise InputError(f"tol must be a number > 0, got {tol!r}")
    u = model._check_u(u)
    y = model._check_y(y, u.shape[0])
    n = u.shape[0]
    need = min_init_samples(model)
    if window is None:
        w = max(need, min(INIT_WINDOW, n // 4))
    else:
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)):
            raise InputError(f"the initialisation window must be an integer, got {window!r}")
        w = int(window)
        if not need <= w < n:
            raise InputError(f"the initialisation window must be in [{need}, {n - 1}] "
                             f"samples (the model's {model.n_states} states from "
                             f"{model.n_outputs} outputs, a log of {n}), got {w}")
    if w >= n:
        raise InputError(f"the log has {n} samples: too short to estimate the model's "
                         f"{model.n_states} states and score after them")
    if mode != "auto":
        return InitialState(mode, w, mode, {}, float(tol))
    frac = rest_offset(model, u, y, min(w, REST_SAMPLES))
    names = list(getattr(model, "y_names", []) or [f"y{j}" for j in range(len(frac))])
    offset = {nm: float(f) for nm, f in zip(names, frac, strict=True)}
    if not np.any(frac > tol):
        return InitialState("rest", w, "auto", offset, float(tol))
    try:
        measured_start(model, u, y[:w])
    except InputError as exc:
        return InitialState("rest", w, "auto", offset, float(tol),
                            f"the state cannot be estimated: {exc}")
    return InitialState("measured", w, "auto", offset, float(tol))


def predict(model, u, y, steps=1, *, _stacklevel=2):
    """k-step-ahead prediction ŷ(t | t - k) from the measured data up to t - k.

    Row t holds ŷ(t | t - steps); rows without enough past data are NaN. The model's
    ``predict`` method documents how its state is reconstructed.

    Parameters
    ----------
    model : Model
    u : array_like, shape (n_samples, m)
    y : array_like, shape (n_samples, l)
    steps : int >= 1

    Returns
    -------
    ndarray, shape (n_samples, l)

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> predict(m, np.ones((3, 1)), np.array([[0.0], [2.0], [0.0]])).ravel().tolist()
    [nan, 1.0, 2.0]
    """
    steps = check_steps(steps)
    u = model._check_u(u)
    y = model._check_y(y, u.shape[0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RangeWarning)
        out = model._predict(u, y, steps)
    if any(issubclass(rec.category, RangeWarning) for rec in caught):
        warnings.warn("predicted outputs left the feedback range and were clipped in the "
                      "basis (the basis is never extrapolated)", RangeWarning,
                      stacklevel=_stacklevel)
    for rec in caught:
        if not issubclass(rec.category, RangeWarning):
            warnings.warn(rec.message, rec.category, stacklevel=_stacklevel)
    return out


def estimate_x0(model, u, y):
    """Least-squares initial state from measured data (as MATLAB's ``compare``), shape (n,).

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> u = np.ones((20, 1))
    >>> bool(np.allclose(estimate_x0(m, u, m.simulate(u, x0=[3.0])), [3.0]))
    True
    """
    u = model._check_u(u)
    y = model._check_y(y, u.shape[0])
    return model._estimate_x0(u, y)


# ----------------------------------------------------------------------------- linear algebra


def closed_loop(A, C, M2, N2, x0, drive_x, drive_y, lo, hi, harmonics, halfcos, literal, T,
                centre, limit, max_iter, tol):
    """Free run of Yan et al. 2014, eq. 8 (positional form of the free-run kernel).

    x(k+1) = A x(k) + drive_x(k) + M2 ζ⊥(y(k)),  y(k) = C x(k) + drive_y(k) + N2 ζ⊥(y(k)).
    Kept for callers of release 0.1.0; the kernel itself is
    :func:`auvsid.kernels.freerun.hammerstein_free_run`, which takes the feedback basis as a
    :class:`~auvsid.kernels.basis.FeedbackArgs` and the guard as a
    :class:`~auvsid.kernels.freerun.Guard`.

    Returns
    -------
    Y : (N, l) outputs, NaN from the stop step on;  X : (N, n) states x(k)
    clipped : (l,) number of clipped output samples;  stop : int, first bad step or -1

    Examples
    --------
    >>> import numpy as np
    >>> e0 = np.zeros(0)
    >>> Y, X, clipped, stop = closed_loop(
    ...     np.array([[0.5]]), np.array([[1.0]]), np.zeros((1, 0)), np.zeros((1, 0)),
    ...     np.zeros(1), np.ones((3, 1)), np.zeros((3, 1)), e0, e0, 1, False, True,
    ...     np.zeros((1, 0)), np.zeros(1), np.full(1, np.inf), 1, 0.0)
    >>> Y.ravel().tolist(), stop
    ([0.0, 1.0, 1.5], -1)
    """
    l = C.shape[0]
    if lo.shape[0] != l:  # a model without feedback may pass empty ranges
        fb = no_feedback(l)._replace(T=np.ascontiguousarray(T, dtype=float))
    else:
        fb = FeedbackArgs(lo, hi, int(harmonics), bool(halfcos), bool(literal),
                          np.ascontiguousarray(T))
    Y, X, clipped, stop, _ = hammerstein_free_run(
        A, C, M2, N2, x0, drive_x, drive_y, fb,
        Guard(centre, limit, int(max_iter), float(tol)))
    return Y, X, clipped, stop


def linear_response(A, B, C, D, x0, e):
    """Outputs of x(k+1) = A x + B e, y = C x + D e (no feedback), shape (N, l).

    Examples
    --------
    >>> import numpy as np
    >>> one = np.ones((1, 1))
    >>> linear_response(0.5 * one, one, one, 0 * one, np.zeros(1), np.ones((3, 1))).ravel()
    array([0. , 1. , 1.5])
    """
    l = C.shape[0]
    Y, _, _, _, _ = hammerstein_free_run(
        A, C, np.zeros((A.shape[0], 0)), np.zeros((l, 0)), x0, e @ B.T, e @ D.T,
        no_feedback(l), Guard(np.zeros(l), np.full(l, np.inf), 1, 0.0))
    return Y


def observability(A, C, w):
    """Γ_w = [C; CA; ...; C A^{w-1}], shape (w l, n).

    Examples
    --------
    >>> import numpy as np
    >>> observability(np.array([[0.5]]), np.array([[2.0]]), 3).ravel().tolist()
    [2.0, 1.0, 0.5]
    """
    blocks = [C]
    for _ in range(w - 1):
        blocks.append(blocks[-1] @ A)
    return np.vstack(blocks)


def observability_index(A, C, tol=1e-10):
    """Smallest w with rank Γ_w = n, or None if (A, C) is unobservable.

    Examples
    --------
    >>> import numpy as np
    >>> observability_index(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[1.0, 0.0]]))
    2
    """
    n = A.shape[0]
    for w in range(1, n + 1):
        g = observability(A, C, w)
        s = np.linalg.svd(g, compute_uv=False)
        if s.size >= n and s[n - 1] > tol * max(s[0], 1e-300):
            return w
    return None


def observer_taps(A, M, C, N, w):
    """Window state reconstruction x(t) = Σ_i G_i y(t-w+1+i) + Q_i e(t-w+1+i).

    From Y_w = Γ_w x(s) + H_w E_w (s = t - w + 1, H_w block lower-triangular Toeplitz with
    blocks N, CM, CAM, ...) and x(t) = A^{w-1} x(s) + R E_w, R = [A^{w-2}M ... M 0]:
    G = A^{w-1} Γ_w⁺ and Q = R - G H_w. Exact on noise-free data when rank Γ_w = n.

    Returns
    -------
    G : (w, n, l), Q : (w, n, r_e)

    Examples
    --------
    >>> import numpy as np
    >>> G, Q = observer_taps(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), np.zeros((2, 1)), 1)
    >>> G[0].tolist(), Q[0].ravel().tolist()
    ([[1.0, 0.0], [0.0, 1.0]], [0.0, 0.0])
    """
    n = A.shape[0]
    l, r = N.shape
    gam = observability(A, C, w)
    H = np.zeros((w * l, w * r))
    markov = [N] + [gam[i * l:(i + 1) * l] @ M for i in range(w - 1)]  # N, CM, CAM, ...
    for i in range(w):
        for j in range(i + 1):
            H[i * l:(i + 1) * l, j * r:(j + 1) * r] = markov[i - j]
    R = np.zeros((n, w * r))
    p = np.eye(n)
    for j in range(w - 2, -1, -1):  # block j multiplies e(s + j): A^{w-2-j} M
        R[:, j * r:(j + 1) * r] = p @ M
        p = p @ A
    G = np.linalg.matrix_power(A, w - 1) @ np.linalg.pinv(gam)
    Q = R - G @ H
    return G.reshape(n, w, l).transpose(1, 0, 2), Q.reshape(n, w, r).transpose(1, 0, 2)


def x0_least_squares(A, C, resid, chunk=2048):
    """argmin_x0 Σ_k ‖resid(k) - C A^k x0‖² by chunked QR (bounded memory, no normal eqs).

    Rows C A^k are generated chunk by chunk and folded into an n × n triangular factor
    [R; Γ_chunk] -> QR, so memory is O(chunk·l·n) for any record length. Once ‖C A^k‖
    falls below 1e-15 ‖C‖ the remaining rows cannot change the solution and are skipped.

    Parameters
    ----------
    A (n, n), C (l, n), resid (N, l)

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> import numpy as np
    >>> r = np.array([[3.0], [1.5], [0.75]])  # C A^k x0 with A = 0.5, C = 1, x0 = 3
    >>> x0_least_squares(np.array([[0.5]]), np.array([[1.0]]), r).round(12).tolist()
    [3.0]
    """
    with single_threaded_blas():  # a loop of small QR factorisations
        return _x0_least_squares(A, C, resid, chunk)


def _x0_least_squares(A, C, resid, chunk):
    n = A.shape[0]
    l = C.shape[0]
    n_samp = resid.shape[0]
    R = np.zeros((0, n))
    qtb = np.zeros(0)
    p = C.copy()
    c_norm = max(np.linalg.norm(C), 1e-300)
    k = 0
    while k < n_samp:
        m = min(chunk, n_samp - k)
        gam = np.empty((m, l, n))
        for i in range(m):  # rows C A^(k+i)
            gam[i] = p
            p = p @ A
        if not np.all(np.isfinite(gam)):
            raise InputError("A is too unstable to estimate x0 over this record "
                             f"(C A^k overflows before k = {k + m})")
        Q, R = np.linalg.qr(np.vstack([R, gam.reshape(m * l, n)]))
        qtb = Q.T @ np.concatenate([qtb, resid[k:k + m].reshape(-1)])
        k += m
        if np.linalg.norm(p) < 1e-15 * c_norm:
            break
    sol, *_ = np.linalg.lstsq(R, qtb, rcond=None)
    return sol


def similarity(A, M, C, S, K=None):
    """State transform x' = S⁻¹ x: (S⁻¹AS, S⁻¹M, CS, S⁻¹K). N is unchanged.

    Examples
    --------
    >>> import numpy as np
    >>> A2, M2, C2, _ = similarity(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]),
    ...                            np.array([[2.0]]))
    >>> A2.item(), M2.item(), C2.item()
    (0.5, 0.5, 2.0)
    """
    Si = np.linalg.inv(S)
    return Si @ A @ S, Si @ M, C @ S, None if K is None else Si @ K


def separate_rank1(theta):
    """Rank-1 separation of one block Θ_j = [M1; N1](:, cols_j) (Bai 1998 SVD step).

    Θ_j = b_j kᵀ for a Hammerstein system, so the leading singular pair gives the linear
    direction and the curve's coefficients (E.-W. Bai, "An optimal two-stage identification
    algorithm for Hammerstein-Wiener nonlinear systems", Automatica 34(3), 1998;
    docs/theory/hammerstein.md).

    Returns
    -------
    direction : (n + l,)  σ1 a1;  shape : (q,)  b1 (unit norm);  sv : singular values

    Examples
    --------
    >>> import numpy as np
    >>> d, k, sv = separate_rank1(np.outer([2.0, 0.0], [0.6, 0.8]))
    >>> bool(np.allclose(np.outer(d, k), np.outer([2.0, 0.0], [0.6, 0.8]))), float(sv[1])
    (True, 0.0)
    """
    U, s, Vt = np.linalg.svd(theta, full_matrices=False)
    return s[0] * U[:, 0], Vt[0], s
