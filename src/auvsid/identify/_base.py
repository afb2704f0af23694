"""Shared orchestration of the batch estimators: validation, lifting, scaling, model assembly.

The estimators are thin (scikit-learn's conventions, Buitinck et al. 2013): the constructor
stores hyperparameters only, ``fit(u, y, dt=...)`` checks them against the class's
``_parameter_constraints`` (:mod:`auvsid._params`) and the data at the boundary, lifts the
inputs through the bases of :mod:`auvsid.basis`, scales every channel, calls the pure kernels
of :mod:`auvsid.kernels`, undoes the scaling and returns ``self`` with fitted attributes
ending in ``_`` (``model_``, ``singular_values_``, ...).  The methods: docs/theory/moesp.md,
docs/theory/eiv.md, docs/theory/pbsid.md, docs/theory/state-regression.md.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import sys
import warnings

import numpy as np

from auvsid._params import (
    Integral,
    Interval,
    Real,
    SequenceOf,
    StrOptions,
    check_param,
    validate_params,
)
from auvsid._validation import InputError, as_matrix
from auvsid.basis import KINDS, shift_feedback_basis

__all__ = [
    "check_experiments",
    "compress_centred",
    "compress_centred_experiments",
    "is_experiment_list",
    "ExcitationError",
    "IdentificationWarning",
    "default_horizon",
    "stabilize",
]


#: actuator or output limits (lo, hi), each a number or one value per channel (raw units)
LIMITS = SequenceOf(["array-like"], length=2)
#: the sample time argument of ``fit`` and ``initialize``
DT = [Interval(Real, 0, None, closed="neither")]


def check_dt(dt, owner: str) -> float:
    """``dt`` as a float if it is a finite number > 0 (not a string, not a bool), else raise."""
    return float(check_param("dt", dt, DT, owner))


class IdentificationWarning(UserWarning):
    """The data or the settings make the identified model doubtful (reason in the message)."""


class ExcitationError(InputError):
    """The input cannot excite the asked-for model (constant, too few frequencies)."""


def default_horizon(n_ref: int, n_outputs: int, lifted: bool = False) -> int:
    """Default future (= past) horizon for an order of about ``n_ref``.

    It satisfies (s - 1) l >= n and s > n/l + 1 (docs/theory/moesp.md, "Order selection"),
    and otherwise grows with the order: s = max(ceil(n/l) + 1, min(10, 2 n)); lifted
    (Hammerstein) models use at most 6, since their stacked data grow with the number of
    basis functions (docs/theory/hammerstein.md, "The lifted linear model").

    >>> default_horizon(6, 6), default_horizon(3, 2), default_horizon(10, 1)
    (10, 6, 11)
    """
    base = math.ceil(n_ref / n_outputs) + 1
    cap = 6 if lifted else 10
    return int(max(base, min(cap, 2 * n_ref), 2))


def stabilize(A: np.ndarray, radius: float = 0.999) -> np.ndarray:
    """A with every eigenvalue outside ``radius`` reflected inside (lambda -> 1/conj(lambda),
    capped at ``radius``); real matrices stay real (conjugate pairs are treated alike).

    Used by the ``stable=True`` option of methods without a shift-invariance step (PBSID,
    state regression); the MOESP family uses the Maciejowski LS instead
    (:func:`auvsid.kernels.extract.ac_from_gamma`).

    >>> bool(np.max(np.abs(np.linalg.eigvals(stabilize(np.diag([1.2, 0.5]))))) < 1)
    True
    """
    lam, V = np.linalg.eig(A)
    bad = np.abs(lam) >= radius
    if not bad.any():
        return A
    lam2 = lam.copy()
    mod = np.abs(lam[bad])
    lam2[bad] = lam[bad] / mod * np.minimum(1.0 / mod, radius)
    A2 = V @ np.diag(lam2) @ np.linalg.inv(V)
    return np.real_if_close(A2, tol=1e6).real


def compress_centred(blocks, n_cols, chunk, centre=True):
    """R factor of the block-Hankel data with every row centred (a leading constant column
    projected out), and the full factor with that column first.

    The subspace relations Y_f = Gamma X + H E_f hold for the centred Hankel rows even when
    the deviation data carry a constant (the affine remainder of mean removal), so the
    noise-free recovery stays exact.  ``centre=False`` (seed-literal mode) returns the plain
    factor and None.  Returns (R_centred, R_full); the column means of the
    data are R_full[0, 1:] / R_full[0, 0].
    """
    from auvsid.kernels.qr import compress

    if not centre:  # seed-literal mode: the paper's uncentred data
        R = compress(blocks, n_cols, chunk=chunk)
        return R, None
    N = blocks[0][0].shape[0]
    Rf = compress([(np.ones((N, 1)), 0, 1), *blocks], n_cols, chunk=chunk)
    return Rf[1:, 1:], Rf


def compress_centred_experiments(segments, chunk, centre=True):
    """:func:`compress_centred` over several experiments, their data matrices stacked.

    ``segments`` holds one ``(blocks, n_cols)`` per experiment, each built from that
    experiment's samples only (:func:`auvsid.kernels.hankel.compress_experiments`), so no
    Hankel or regression row straddles two experiments.  One intercept is common to all
    experiments (the means are pooled over them, as the offsets of ``center``).  With one
    experiment this is exactly :func:`compress_centred`.  Returns (R_centred, R_full).
    """
    from auvsid.kernels.hankel import compress_experiments

    if len(segments) == 1:
        return compress_centred(segments[0][0], segments[0][1], chunk, centre)
    if not centre:
        return compress_experiments(segments, chunk=chunk), None
    Rf = compress_experiments(segments, chunk=chunk, intercept=True)
    return Rf[1:, 1:], Rf


def experiment_pairs(bounds) -> list[tuple[int, int]]:
    """[(start, stop), ...] of each experiment from its bounds (see ``ctx["bounds"]``)."""
    b = [int(v) for v in bounds]
    return list(zip(b[:-1], b[1:], strict=True))


def check_experiment_lengths(owner: str, bounds, least: int, why: str) -> None:
    """Raise a one-line :class:`InputError` naming the first experiment with fewer than
    ``least`` samples (``why`` says what for); nothing for a single record, whose
    length the estimator checks with its own message."""
    pairs = experiment_pairs(bounds)
    if len(pairs) < 2:
        return
    for i, (a, b) in enumerate(pairs):
        if b - a < least:
            raise InputError(f"{owner}: experiment {i} has {b - a} samples, fewer than the "
                             f"{least} needed in every experiment for {why}; drop it or use a "
                             "shorter horizon")


def is_experiment_list(x) -> bool:
    """True when ``x`` is a list or tuple of experiments: every element an array (anything
    with ``ndim >= 1``: ndarray, pandas) or an :class:`auvsid.io.IOData`.

    A nested list of numbers stays one array-like record, as before.

    >>> import numpy as np
    >>> is_experiment_list([np.zeros((5, 1)), np.zeros((7, 1))]), is_experiment_list([[1.0], [2.0]])
    (True, False)
    """
    if not isinstance(x, (list, tuple)) or not x:
        return False
    mod = sys.modules.get("auvsid.io.iodata")
    return all((mod is not None and isinstance(el, mod.IOData))
               or getattr(el, "ndim", 0) >= 1 for el in x)


def unpack_experiments(owner: str, u, y, kwargs: dict, accepted=("dt", "u_names", "y_names")):
    """``(u, y, kwargs)`` of a call given experiments: one IOData, a list of IOData, or lists
    of arrays ``u = [u_0, u_1, ...]``, ``y = [y_0, y_1, ...]``.

    One IOData gives its arrays (:func:`unpack_iodata`).  A list of IOData gives the lists of
    their ``u`` and ``y`` and their common ``dt`` and channel names (those in ``accepted``);
    experiments with different ``dt`` or names are an :class:`InputError` naming the
    experiment.  Lists of arrays are checked by :func:`check_experiments`.  A list of one
    experiment is returned as that experiment's arrays, so that its fit is the plain fit.
    Anything else is returned unchanged.
    """
    if not is_experiment_list(u):
        if is_experiment_list(y):
            raise InputError(f"{owner}: y is a list of experiments, so u must be one too "
                             "(one input array per experiment)")
        return unpack_iodata(owner, u, y, kwargs, accepted)
    mod = sys.modules.get("auvsid.io.iodata")
    is_io = [mod is not None and isinstance(el, mod.IOData) for el in u]
    if any(is_io):
        if not all(is_io):
            raise InputError(f"{owner}: give a list of IOData or lists of arrays, not both "
                             f"(experiment {is_io.index(False)} is not an IOData)")
        if y is not None:
            raise InputError(f"{owner}: give the list of IOData or the arrays (u, y), not both")
        given = sorted(k for k in accepted if kwargs.get(k) is not None)
        if given:
            raise InputError(f"{owner}: the IOData carry {', '.join(given)}; do not pass it "
                             "again")
        first = u[0]
        for i, d in enumerate(u[1:], 1):
            if not math.isclose(d.dt, first.dt, rel_tol=1e-9):
                raise InputError(f"{owner}: experiment {i} has dt = {d.dt:g} s, experiment 0 "
                                 f"has {first.dt:g} s; resample them to one sample time "
                                 "(auvsid.io.read_log(..., dt=...))")
            for what in ("u_names", "y_names"):
                if list(getattr(d, what)) != list(getattr(first, what)):
                    raise InputError(f"{owner}: experiment {i} has {what} "
                                     f"{list(getattr(d, what))}, experiment 0 has "
                                     f"{list(getattr(first, what))}")
        carried = {"dt": first.dt, "u_names": list(first.u_names),
                   "y_names": list(first.y_names)}
        kwargs = {**kwargs, **{k: carried[k] for k in accepted}}
        u, y = [d.u for d in u], [d.y for d in u]
    if y is None:
        raise InputError(f"{owner} needs the outputs y: a list of output arrays, one per "
                         "experiment of u")
    us, ys = check_experiments(owner, u, y)
    if len(us) == 1:
        return us[0], ys[0], kwargs
    return us, ys, kwargs


def check_experiments(owner: str, u, y):
    """Check experiments given as lists ``u = [u_0, ...]``, ``y = [y_0, ...]``.

    Returns two lists of float ``(n_samples_i, m)`` and ``(n_samples_i, l)`` arrays (1-D
    arrays become one channel).  Every problem is a one-line :class:`InputError` that names
    the experiment: a count of y arrays different from u's, NaN or inf, a sample count of
    u_i different from y_i's, a channel count different from experiment 0's.

    >>> import numpy as np
    >>> us, ys = check_experiments("fit", [np.zeros(4), np.ones(3)], [np.ones(4), np.zeros(3)])
    >>> [a.shape for a in us]
    [(4, 1), (3, 1)]
    """
    if not is_experiment_list(y):
        raise InputError(f"{owner}: u is a list of {len(u)} experiments, so y must be a list "
                         "of as many output arrays")
    if len(u) != len(y):
        raise InputError(f"{owner}: u holds {len(u)} experiments and y {len(y)}; give one "
                         "(u_i, y_i) pair per experiment")
    us, ys = [], []
    for i, (ui, yi) in enumerate(zip(u, y, strict=True)):
        ui = as_matrix(f"u of experiment {i}", ui, allow_1d=True)
        yi = as_matrix(f"y of experiment {i}", yi, allow_1d=True)
        if ui.shape[0] != yi.shape[0]:
            raise InputError(f"{owner}: experiment {i} has {ui.shape[0]} input samples and "
                             f"{yi.shape[0]} output samples; they must be equal")
        if us and ui.shape[1] != us[0].shape[1]:
            raise InputError(f"{owner}: experiment {i} has {ui.shape[1]} input channel(s), "
                             f"experiment 0 has {us[0].shape[1]}; every experiment needs the "
                             "same channels")
        if ys and yi.shape[1] != ys[0].shape[1]:
            raise InputError(f"{owner}: experiment {i} has {yi.shape[1]} output channel(s), "
                             f"experiment 0 has {ys[0].shape[1]}; every experiment needs the "
                             "same channels")
        us.append(ui)
        ys.append(yi)
    return us, ys


def validate_io(u, y, check_inputs: bool = True):
    """Check one record: float ``(n_samples, m)`` and ``(n_samples, l)`` arrays, equal
    lengths, no constant channel (``check_inputs=False`` skips the inputs, for a model
    without input terms). One-line :class:`InputError` / :class:`ExcitationError`.

    >>> import numpy as np
    >>> [a.shape for a in validate_io(np.arange(3.0), np.arange(3.0) ** 2)]
    [(3, 1), (3, 1)]
    """
    u = as_matrix("u", u, allow_1d=True)
    y = as_matrix("y", y, allow_1d=True)
    if u.shape[0] != y.shape[0]:
        raise InputError(f"u and y must have the same number of samples, got "
                         f"{u.shape[0]} and {y.shape[0]}")
    for j in range(u.shape[1] if check_inputs else 0):
        if np.ptp(u[:, j]) == 0:
            raise ExcitationError(
                f"input channel u[:, {j}] is constant: it excites nothing, so no model "
                "of its effect can be identified (drop the channel or use a varying input)")
    for j in range(y.shape[1]):
        if np.ptp(y[:, j]) == 0:
            raise ExcitationError(f"output channel y[:, {j}] is constant: nothing to identify")
    return u, y


def validate_experiments(owner: str, u, y, check_inputs: bool = True):
    """One record or a list of experiments -> two lists of checked arrays.

    A list goes through :func:`check_experiments` (errors name the experiment); the pooled
    data then through :func:`validate_io` (a channel constant over every experiment).
    """
    if not is_experiment_list(u):
        u, y = validate_io(u, y, check_inputs)
        return [u], [y]
    us, ys = check_experiments(owner, u, y)
    validate_io(np.concatenate(us), np.concatenate(ys), check_inputs)
    return us, ys


def _single_thread(fit):
    """Run ``fit`` with single-threaded BLAS (the chunk loops issue many mid-size LAPACK
    calls, whose OpenBLAS threading costs more than it gains on a few shared cores).
    """
    import functools

    from auvsid._threads import single_threaded_blas

    @functools.wraps(fit)
    def wrapper(*args, **kwargs):
        with single_threaded_blas():
            return fit(*args, **kwargs)

    return wrapper


def unpack_iodata(owner: str, u, y, kwargs: dict, accepted=("dt", "u_names", "y_names")):
    """``(u, y, kwargs)`` of a call given one :class:`auvsid.io.IOData` in place of ``u, y``.

    With ``u`` an IOData and ``y`` None, returns its ``u`` and ``y`` and adds its ``dt``,
    ``u_names`` and ``y_names`` (those in ``accepted``) to ``kwargs``; any other call is
    returned unchanged. Giving an IOData together with ``y``, or with one of the values it
    carries, is an :class:`InputError`. (An IOData exists only once ``auvsid.io.iodata`` is
    imported, so this test imports nothing.)
    """
    mod = sys.modules.get("auvsid.io.iodata")
    if mod is None or not isinstance(u, mod.IOData):
        return u, y, kwargs
    if y is not None:
        raise InputError(f"{owner}: give one IOData or the arrays (u, y), not both")
    given = sorted(k for k in accepted if kwargs.get(k) is not None)
    if given:
        raise InputError(f"{owner}: the IOData carries {', '.join(given)}; do not pass it "
                         "again")
    carried = {"dt": u.dt, "u_names": list(u.u_names), "y_names": list(u.y_names)}
    return u.u, u.y, {**kwargs, **{k: carried[k] for k in accepted}}


def _accepts_iodata(fit):
    """``fit(u, y, dt=..., ...)`` that also takes ``fit(data)`` with ``data`` an IOData, and
    several experiments: ``fit([u_0, u_1, ...], [y_0, y_1, ...])`` or ``fit([data_0, ...])``
    (:func:`unpack_experiments`; the fit then receives the lists, or the arrays of a list of
    one)."""
    import functools

    params = inspect.signature(fit).parameters
    accepted = tuple(k for k in ("dt", "u_names", "y_names") if k in params)

    @functools.wraps(fit)
    def wrapper(self, u, y=None, *args, **kwargs):
        owner = f"{type(self).__name__}.fit"
        u, y, kwargs = unpack_experiments(owner, u, y, kwargs, accepted)
        if is_experiment_list(u) and not getattr(self, "_accepts_experiments", False):
            raise InputError(f"{owner} takes one record, not a list of {len(u)} experiments; "
                             "fit them with the subspace or regression estimators (or "
                             "auvsid.identify)")
        if y is None:
            raise InputError(f"{owner} needs the outputs y (or one IOData holding u and y)")
        return fit(self, u, y, *args, **kwargs)

    wrapper._accepts_iodata = True
    return wrapper


def _scaled(x, scale, original):
    """x / scale, in place when x is a private copy (not the caller's ``original``)."""
    if np.shares_memory(x, original):
        return x / scale
    x /= scale
    return x


def _fingerprint(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


class BaseEstimator:
    """get_params/set_params/repr from the constructor signature (scikit-learn's estimator
    conventions: Pedregosa et al. 2011; Buitinck et al. 2013, "API design for machine learning
    software").  Hyperparameters are stored unchanged by ``__init__`` and checked by ``fit``
    against the class's ``_parameter_constraints`` (:mod:`auvsid._params`)."""

    #: parameter name -> allowed forms (see :mod:`auvsid._params`)
    _parameter_constraints: dict = {}

    def __init_subclass__(cls, **kwargs):
        """Every estimator's own ``fit(u, y, dt, ...)`` also takes one IOData (``fit(data)``)."""
        super().__init_subclass__(**kwargs)
        fit = cls.__dict__.get("fit")
        if callable(fit) and not getattr(fit, "_accepts_iodata", False):
            cls.fit = _accepts_iodata(fit)

    @classmethod
    def _param_names(cls) -> list[str]:
        """Named constructor parameters (``self`` and ``*args``/``**kwargs`` excluded)."""
        sig = inspect.signature(cls.__init__)
        return [k for k, p in sig.parameters.items() if k != "self"
                and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    def get_params(self, deep: bool = True) -> dict:
        """Hyperparameters as a dict (scikit-learn convention)."""
        return {k: getattr(self, k) for k in self._param_names()}

    def set_params(self, **params):
        """Set hyperparameters; unknown names raise ``ValueError``. Returns self."""
        valid = self.get_params()
        for k, v in params.items():
            if k not in valid:
                raise ValueError(f"{type(self).__name__} has no parameter {k!r}; "
                                 f"valid: {sorted(valid)}")
            setattr(self, k, v)
        return self

    def __repr__(self):
        """Class name and the parameters that differ from the constructor's defaults."""
        sig = inspect.signature(type(self).__init__).parameters
        parts = []
        for k, v in self.get_params().items():
            p = sig.get(k)
            if p is None or p.default is p.empty or v is not p.default:
                parts.append(f"{k}={v!r}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def _check_fitted(self):
        if not hasattr(self, "model_"):
            raise InputError(f"{type(self).__name__} is not fitted: call fit(u, y) first")


class _LiftedEstimator(BaseEstimator):
    """Common data path: validate -> offsets -> bases -> lift -> scale (and back).

    Several experiments (``fit([u_0, ...], [y_0, ...])``) are concatenated for everything
    that is pointwise or pooled: the offsets of ``center`` are the means over all experiments
    (one operating point, so one model; the per-experiment remainder is carried by each
    experiment's own initial state), the basis ranges and the channel scales are taken over
    all experiments.  ``ctx["bounds"]`` marks where each experiment starts, and the
    estimators build their Hankel and regression rows experiment by experiment.
    """

    _lifted_default_feedthrough = False
    _accepts_experiments = True

    #: the parameters every lifted estimator shares (see :mod:`auvsid._params`); a
    #: subclass declares its own dict, starting from this one
    _parameter_constraints: dict = {
        "order": [Interval(Integral, 1, None), None],
        "harmonics": [Interval(Integral, 1, None), None],
        "feedback_harmonics": [Interval(Integral, 1, None), None],
        "seed_literal": ["boolean"],
        "basis_kind": [StrOptions(KINDS)],
        "margin": [Interval(Real, 0, None)],
        "input_limits": [LIMITS, None],
        "output_limits": [LIMITS, None],
        "feedthrough": ["boolean", StrOptions({"auto"})],
        "scale": ["boolean"],
        "center": ["boolean"],
        "chunk": [Interval(Integral, 1, None)],
    }

    # -- validation ---------------------------------------------------------------
    def _validate_common(self):
        """Check the declared hyperparameters (:func:`auvsid._params.validate_params`)."""
        validate_params(self)

    @staticmethod
    def _validate_data(u, y):
        return validate_io(u, y)

    def _feedthrough_mask(self, r1: int, r2: int) -> np.ndarray:
        """Which lifted columns have free feedthrough: N2 = 0 always (docs/theory/hammerstein.md,
        "The lifted linear model")."""
        ft = self.feedthrough
        if ft == "auto":
            ft = self.harmonics is None and self.feedback_harmonics is None  # AUV default N=0
        return np.r_[np.full(r1, bool(ft)), np.zeros(r2, dtype=bool)]

    # -- lifting ---------------------------------------------------------------------
    def _prepare(self, u, y):
        """Offsets, bases fitted on the deviations, lifted e, per-channel scaling.

        ``u`` and ``y`` are one record's arrays or lists of experiments (checked by
        :func:`check_experiments`), concatenated here; ``ctx["bounds"]`` (shape
        (n_experiments + 1,)) says where each experiment starts.
        """
        from auvsid.basis import FeedbackBasis, FourierBasis, lift
        from auvsid.kernels.hankel import experiment_bounds

        self._validate_common()
        if is_experiment_list(u):
            us, ys = check_experiments(f"{type(self).__name__}.fit", u, y)
            bounds = experiment_bounds([a.shape[0] for a in us])
            u, y = np.concatenate(us), np.concatenate(ys)
        else:
            bounds = None
        u, y = self._validate_data(u, y)
        if bounds is None:
            bounds = experiment_bounds([u.shape[0]])
        # the paper's literal construction (the seed-literal baseline): no mean removal either
        center = getattr(self, "center", True) and not self.seed_literal
        u_off = u.mean(axis=0) if center else np.zeros(u.shape[1])
        y_off = y.mean(axis=0) if center else np.zeros(y.shape[1])
        ud, yd = u - u_off, y - y_off
        ib = fb = None
        kind = getattr(self, "basis_kind", "fourier")
        margin = getattr(self, "margin", 0.2)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if self.harmonics is not None:
                lim = getattr(self, "input_limits", None)
                if lim is not None:
                    lo = np.asarray(lim[0], float) - u_off
                    hi = np.asarray(lim[1], float) - u_off
                    ib = FourierBasis.from_limits(lo, hi, self.harmonics, kind=kind,
                                                  seed_literal=self.seed_literal).fit(ud)
                else:
                    ib = FourierBasis.from_data(ud, self.harmonics, margin=margin, kind=kind,
                                                seed_literal=self.seed_literal)
            if self.feedback_harmonics is not None:
                olim = getattr(self, "output_limits", None)
                if olim is not None:
                    lo = np.asarray(olim[0], float) - y_off
                    hi = np.asarray(olim[1], float) - y_off
                    fb = FeedbackBasis.from_limits(lo, hi, self.feedback_harmonics, kind=kind,
                                                   seed_literal=self.seed_literal).fit(yd)
                else:
                    fb = FeedbackBasis.from_data(yd, self.feedback_harmonics, margin=margin,
                                                 kind=kind, seed_literal=self.seed_literal)
            e = lift(ud, yd, ib, fb)
        for w in caught:  # re-issue the basis warnings from the caller's frame
            warnings.warn(w.message, w.category, stacklevel=3)
        r2 = 0 if fb is None else fb.n_features
        r1 = e.shape[1] - r2
        se = e.std(axis=0)
        if self.seed_literal and ib is not None:
            se[se == 0] = 1.0  # the literal constants: kept (rank-deficient on purpose)
        dead = np.flatnonzero(se == 0)
        if dead.size:
            raise ExcitationError(f"lifted input column(s) {dead.tolist()} are constant over "
                                  "the data: the input does not excite the basis")
        sy = y.std(axis=0)
        if not getattr(self, "scale", True):
            se = np.ones_like(se)
            sy = np.ones_like(sy)
        ctx = {
            "u": u, "y": y, "u_offset": u_off, "y_offset": y_off,
            "input_basis": ib, "feedback_basis": fb, "r1": r1, "r2": r2,
            # scaled in place when e and yd are our own copies (memory: 2 signal copies, not 4)
            "se": se, "sy": sy, "e_s": _scaled(e, se, u), "y_s": _scaled(yd, sy, y),
            "d_free": self._feedthrough_mask(r1, r2),
            "bounds": bounds,
        }
        return ctx

    # -- assembly --------------------------------------------------------------------
    def _make_model(self, ctx, A, Ms, Cs, Ns, Ks=None, dt=1.0, provenance=None,
                    u_names=None, y_names=None, d0=None):
        """Undo the scaling (e_s = e/se, y_s = y/sy) and build the HammersteinModel.

        ``d0`` (scaled, (l,)) is the constant output offset of the deviation data left by mean
        removal (an affine term; see :func:`auvsid.kernels.bd.bd_output_error`).  It is folded
        into ``y_offset``; a feedback basis is shifted along (:func:`shift_feedback_basis`) so
        that it still sees the identification-time deviations.
        """
        from auvsid.model import HammersteinModel

        se, sy = ctx["se"], ctx["sy"]
        y_offset = ctx["y_offset"].copy()
        fb = ctx["feedback_basis"]
        extra = {}
        if d0 is not None:
            delta = sy * d0
            y_offset = y_offset + delta
            if fb is not None:  # the feedback basis must see the same deviations as before
                fb = shift_feedback_basis(fb, delta)
            extra["output_offset_correction"] = [float(v) for v in delta]
        M = Ms / se[None, :]  # x+ = A x + Ms e/se
        C = sy[:, None] * Cs  # y = sy (Cs x + Ns e/se)
        N = sy[:, None] * Ns / se[None, :]
        N[:, ~ctx["d_free"]] = 0.0  # structural zeros exactly zero (N = 0 / N2 = 0)
        K = None if Ks is None else Ks / sy[None, :]
        prov = {
            "method": type(self).__name__,
            "params": {k: v for k, v in self.get_params().items()
                       if isinstance(v, (int, float, str, bool, type(None)))},
            "n_samples": int(ctx["u"].shape[0]),
            "data_fingerprint": _fingerprint(ctx["u"], ctx["y"]),
            "library": "auvsid " + _version(),
        }
        bounds = ctx.get("bounds")
        if bounds is not None and len(bounds) > 2:
            prov["n_experiments"] = len(bounds) - 1
            prov["experiment_samples"] = [int(v) for v in np.diff(bounds)]
        prov.update(provenance or {})
        prov.update(extra)
        rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = HammersteinModel(
                A, M, C, N, dt=dt, input_basis=ctx["input_basis"],
                feedback_basis=fb, u_offset=ctx["u_offset"],
                y_offset=y_offset, u_names=u_names, y_names=y_names,
                provenance=prov, K=K,
            )
        for w in caught:
            warnings.warn(f"{type(self).__name__}: {w.message}"
                          + ("" if rho < 1 else "; refit with stable=True for a guaranteed "
                             "stable A (Maciejowski 1995)"),
                          w.category, stacklevel=3)
        return model


def _version() -> str:
    try:
        from auvsid import __version__
    except ImportError:  # pragma: no cover
        return "unknown"
    return __version__
