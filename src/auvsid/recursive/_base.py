"""The shared contract of the recursive estimators (river / MATLAB / filterpy conventions).

- The constructor stores hyperparameters only; ``get_params`` / ``set_params`` / :func:`clone`
  come from the signature; learned state ends in ``_``.
- ``initialize(u0, y0)`` fixes everything the data path needs (offsets, bases with their
  ranges and deflation, channel scaling: all frozen at initialisation) and warm-starts the
  recursive statistics by batch identification on the window.
- ``update(u_k, y_k)`` folds in one sample in O(1) memory; ``update_block(U, Y)`` gives the
  same result as a loop of ``update`` (one lift of the block, BLAS pinned to one thread).
- ``reset()`` returns to the state right after ``initialize``.
- ``model_`` is the current model (re-extracted lazily and cached until the next update);
  ``eigenvalues_`` the current eig(A).
- History only through a callback: ``update(..., callback=rec)`` calls ``rec(estimator)``
  after the sample; :class:`Recorder` is a bounded-or-not history kept *outside* the estimator
  (filterpy's ``Saver``).
- Optional change detection with restart (:class:`ChangeDetection`, off by default): a
  one-sided CUSUM on the normalised energy of each estimator's residual; when it fires, the
  estimator collects ``window`` new samples and re-initialises from a batch fit on them.

:class:`RecursiveContract` holds what every recursive estimator shares (validation of a
sample, update / update_block / partial_fit / reset, callbacks, change detection) and is the
base of :class:`RecursiveEstimator` (the subspace estimators, which add the lifting) and of
:class:`auvsid.auv.LiftedRLS` and :class:`auvsid.auv.FinEffectivenessRLS`.
Subclasses implement ``_prepare_samples(U, Y)`` (per-sample rows, e.g. the lifted data),
``_advance(row)``, ``_state_names`` (the attributes that make up the state) and, for the
change detection, ``_residual()`` and ``_restart(U, Y)``.
"""

from __future__ import annotations

import collections
import copy
import warnings
from dataclasses import dataclass

import numpy as np

from auvsid._params import Integral, Interval, Real
from auvsid._threads import single_threaded_blas
from auvsid._validation import InputError, as_matrix
from auvsid.identify._base import _fingerprint, _LiftedEstimator, check_dt
from auvsid.kernels.basis import deattenuate
from auvsid.recursive import kernels as K

__all__ = ["ChangeDetection", "RecursiveContract", "RecursiveEstimator", "Recorder", "clone"]


def clone(estimator, **params):
    """A new, uninitialised estimator with the same hyperparameters (``params`` override).

    >>> from auvsid.recursive import PMEIV
    >>> clone(PMEIV(order=3, forgetting=0.99), order=4)
    PMEIV(order=4, forgetting=0.99)
    """
    p = estimator.get_params()
    p.update(params)
    return type(estimator)(**p)


class Recorder:
    """History kept outside a recursive estimator: call it as ``update(..., callback=rec)``.

    Every ``every`` samples it appends ``(n_samples_seen_, eigenvalues_)``; with ``what`` it
    also stores named attributes (e.g. ``("A_", "C_")``).  ``maxlen`` bounds the memory.

    Examples
    --------
    >>> rec = Recorder(every=10, maxlen=100)
    >>> rec.samples, rec.eigenvalues
    ([], [])
    """

    def __init__(self, every: int = 1, what=(), maxlen: int | None = None):
        if int(every) < 1:
            raise InputError(f"every must be a positive integer, got {every!r}")
        self.every = int(every)
        self.what = tuple(what)
        self.maxlen = maxlen
        self.samples: list[int] = []
        self.eigenvalues: list[np.ndarray] = []
        self.values: dict[str, list] = {k: [] for k in self.what}

    def __call__(self, est) -> None:
        if est.n_samples_seen_ % self.every:
            return
        self.samples.append(int(est.n_samples_seen_))
        self.eigenvalues.append(est.eigenvalues_)
        for k in self.what:
            self.values[k].append(np.array(getattr(est, k), copy=True))
        if self.maxlen is not None and len(self.samples) > self.maxlen:
            del self.samples[0], self.eigenvalues[0]
            for k in self.what:
                del self.values[k][0]

    def as_arrays(self):
        """(samples (k,), eigenvalues (k, n)) as arrays (eigenvalues sorted by real part)."""
        ev = [np.sort_complex(e) for e in self.eigenvalues]
        return np.asarray(self.samples), np.asarray(ev)


@dataclass(frozen=True)
class ChangeDetection:
    """Residual CUSUM with restart: the option for abrupt changes (off unless given).

    Each sample gives a residual vector that is small while the model holds (PM-EIV and
    RecursivePOMOESP: the part of the observation vector outside the tracked col(Gamma);
    RPBSID and the RLS estimators: the a-priori one-step prediction error).  With s(t) its
    squared norm over a baseline b (the mean of s over ``calibration`` samples after every
    start, then an exponentially weighted mean with the estimator's forgetting), the
    one-sided CUSUM (Page 1954; Gustafsson 2000, *Adaptive Filtering and Change Detection*,
    §3.4) with winsorised increments

        g(t) = max(0, g(t-1) + min(s(t)/b, 10 (1 + drift)) - 1 - drift),
        alarm when g(t) > threshold

    fires on a lasting rise of the residual energy (a single outlier adds at most
    10 (1 + drift)).  On an alarm the estimator keeps updating,
    collects the next ``window`` samples (a bounded buffer: memory O(window), not O(N)) and
    then re-initialises from a batch fit on exactly those samples, i.e. on data after the
    alarm only: the old regime leaves the statistics at once instead of decaying as
    lambda^k.  Alarms and restarts are listed in ``alarms_`` and ``restarts_``.

    With ``action="forget"`` the alarm instead lowers the forgetting factor to
    1 - 1/``boost_memory`` for the next ``window`` samples (a variable forgetting factor
    driven by the detector, in the spirit of Fortescue, Kershenbaum & Ydstie 1981), then
    returns to the estimator's own; nothing is re-initialised.

    Off by default: a restart replaces every statistic by a warm start on ``window``
    samples, so a false alarm costs the variance of a fit on that window; turn it on where
    abrupt changes are expected (faults, payload drops, a change of regime).

    Parameters
    ----------
    threshold : float
        CUSUM threshold h in units of the baseline (default 100).
    drift : float
        Allowed relative rise of the residual energy before evidence accumulates (default 1:
        the energy must at least double).
    window : int, optional
        Samples collected after an alarm for the re-initialisation (default: the length of
        the initial window given to ``initialize``).
    calibration : int, optional
        Samples after every (re)start that set the baseline (default ``window``).
    action : {"restart", "forget"}
        What an alarm does (default "restart").
    boost_memory : int, optional
        Memory 1/(1 - lambda) of the raised forgetting of ``action="forget"`` (default
        ``window // 5``, so the old regime keeps about e^-5 of its weight after ``window``).

    >>> ChangeDetection(threshold=20.0)  # doctest: +NORMALIZE_WHITESPACE
    ChangeDetection(threshold=20.0, drift=1.0, window=None, calibration=None,
                    action='restart', boost_memory=None)
    """

    threshold: float = 100.0
    drift: float = 1.0
    window: int | None = None
    calibration: int | None = None
    action: str = "restart"
    boost_memory: int | None = None

    def __post_init__(self):
        for name in ("threshold", "drift"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.floating)) or not np.isfinite(v) or v <= 0:
                raise InputError(f"ChangeDetection.{name} must be a positive number, got {v!r}")
        if self.action not in ("restart", "forget"):
            raise InputError(f"ChangeDetection.action must be 'restart' or 'forget', got "
                             f"{self.action!r}")
        for name in ("window", "calibration", "boost_memory"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, (int, np.integer)) or v < 1):
                raise InputError(f"ChangeDetection.{name} must be a positive integer or None, "
                                 f"got {v!r}")


#: each CUSUM increment is capped at CUSUM_CLIP (1 + drift) baselines, so one outlier of the
#: (heavy-tailed, Hankel-correlated) residual energy cannot raise an alarm on its own
CUSUM_CLIP = 10.0


class _Detector:
    """State of a :class:`ChangeDetection` run (bounded buffer of the raw samples)."""

    def __init__(self, spec: ChangeDetection, window: int):
        self.spec = spec
        self.window = int(spec.window or window)
        self.calibration = int(spec.calibration or self.window)
        self.lam_boost = 1.0 - 1.0 / max(2, int(spec.boost_memory or self.window // 5))
        self.boost = 0  # samples left with the raised forgetting (action "forget")
        self.buf_u: collections.deque = collections.deque(maxlen=self.window)
        self.buf_y: collections.deque = collections.deque(maxlen=self.window)
        self.start()

    def start(self):
        self.g = 0.0
        self.base = 0.0
        self.n = 0
        self.pending = -1  # samples still to collect after an alarm (-1: none)

    def observe(self, u, y, res, lam):
        """Fold in one sample; returns "alarm", "restart" or None."""
        if self.boost > 0:
            self.boost -= 1
            if self.boost == 0:
                self.start()  # back to the own forgetting: calibrate the baseline again
            return None
        if self.pending >= 0:
            self.buf_u.append(u)
            self.buf_y.append(y)
            self.pending -= 1
            return "restart" if self.pending == 0 else None
        if res is None:
            return None
        s = float(res @ res)
        if not np.isfinite(s):
            return None
        self.n += 1
        if self.n <= self.calibration:
            self.base += (s - self.base) / self.n
            return None
        if self.base <= 0.0:
            self.base = s
            return None
        ratio = min(s / self.base, CUSUM_CLIP * (1.0 + self.spec.drift))  # winsorised
        self.g = max(0.0, self.g + ratio - 1.0 - self.spec.drift)
        self.base = lam * self.base + (1.0 - lam) * s  # slow baseline (memory 1/(1 - lam))
        if self.g > self.spec.threshold:
            self.g = 0.0
            if self.spec.action == "forget":
                self.boost = self.window
                return "alarm"
            self.buf_u.clear()
            self.buf_y.clear()
            self.pending = self.window
            return "alarm"
        return None


class RecursiveContract:
    """What every recursive estimator shares: the sample path, callbacks, reset, restarts.

    Subclasses provide ``_m``/``_l`` (input / output widths, set by ``initialize``),
    ``_prepare_samples(U, Y)`` -> sequence of rows fed to ``_advance(row)``, ``_state_names``
    (attributes copied by the snapshot that :meth:`reset` restores), and for
    :class:`ChangeDetection` ``_residual()`` (the last sample's residual vector or None) and
    ``_restart(U, Y)`` (re-initialise on a window, keeping the sample count).
    """

    _state_names: tuple = ()
    _name_u = "u_k"
    _name_y = "y_k"

    def _require_init(self, what: str):
        if not getattr(self, "initialized_", False):
            raise InputError(f"{type(self).__name__} is not initialized: call "
                             f"initialize(u0, y0) on a first window before {what}")

    # ---------------------------------------------------------------- validation
    def _check_sample(self, u, y, block: bool):
        m, l = self._m, self._l
        if block:
            u = as_matrix("U", u, m, allow_1d=m == 1, min_rows=0)
            y = as_matrix("Y", y, l, allow_1d=l == 1, min_rows=0)
            if u.shape[0] != y.shape[0]:
                raise InputError(f"U and Y must have the same number of samples, got "
                                 f"{u.shape[0]} and {y.shape[0]}")
        else:
            try:
                u = np.asarray(u, dtype=float)
                y = np.asarray(y, dtype=float)
            except (TypeError, ValueError):
                raise InputError("u_k and y_k must be numeric vectors (one sample each)") from None
            if u.ndim == 0:
                u = u.reshape(1)
            if y.ndim == 0:
                y = y.reshape(1)
            if u.shape != (m,):
                raise InputError(f"u_k must have shape ({m},) (one sample of the {m} inputs), "
                                 f"got {u.shape}")
            if y.shape != (l,):
                raise InputError(f"y_k must have shape ({l},) (one sample of the {l} outputs), "
                                 f"got {y.shape}")
            u, y = u[None, :], y[None, :]
        for name, a in (("u", u), ("y", y)):
            if not np.all(np.isfinite(a)):
                bad = np.argwhere(~np.isfinite(a))[0]
                raise InputError(f"{name} contains NaN or inf (sample {int(bad[0])}, channel "
                                 f"{int(bad[1])}); the sample was rejected and the estimator "
                                 "is unchanged")
        return u, y

    # ---------------------------------------------------------------- start / snapshot
    def _start_contract(self, n0: int):
        """Called at the end of ``initialize``: counters, detector, the reset snapshot."""
        self.n_samples_seen_ = int(n0)
        self.n_init_ = int(n0)
        self.model_version_ = 0
        self.initialized_ = True
        self.alarms_ = []
        self.restarts_ = []
        cd = getattr(self, "change_detection", None)
        if cd is not None and not isinstance(cd, ChangeDetection):
            raise InputError(f"change_detection must be a ChangeDetection or None, got {cd!r}")
        self._detector = None if cd is None else _Detector(cd, n0)
        self._snapshot = copy.deepcopy(self._snapshot_state())

    def _snapshot_state(self):
        return {k: getattr(self, k) for k in self._state_names if hasattr(self, k)}

    @property
    def _detecting(self) -> bool:
        return getattr(self, "_detector", None) is not None

    # ---------------------------------------------------------------- public API
    def update(self, u_k, y_k, callback=None):
        """Fold in one sample (u_k, y_k); O(1) memory, returns None (hot path).

        Parameters
        ----------
        u_k : array_like, shape (m,)
        y_k : array_like, shape (l,)
        callback : callable, optional
            Called as ``callback(self)`` after the update (e.g. a :class:`Recorder`).

        Raises
        ------
        InputError
            Before ``initialize``, on a wrong shape, or on NaN/inf (state unchanged).

        Notes
        -----
        BLAS is not pinned here (entering ``threadpoolctl`` costs ~0.1 ms, more than an
        update at the linear size): wrap a loop of ``update`` in
        :func:`auvsid._threads.single_threaded_blas`, or use :meth:`update_block`.
        """
        self._require_init("update()")
        u, y = self._check_sample(u_k, y_k, block=False)
        rows = self._prepare_samples(u, y)
        self._one(rows[0], u[0], y[0])
        if callback is not None:
            callback(self)

    def update_block(self, U, Y, callback=None):
        """Fold in a block of samples; identical to a loop of :meth:`update`.

        The block is validated first: with a NaN anywhere nothing is applied.

        Parameters
        ----------
        U : array_like, shape (k, m)
        Y : array_like, shape (k, l)
        callback : callable, optional
            Called after every sample, as in :meth:`update`.

        Returns
        -------
        self
        """
        self._require_init("update_block()")
        U, Y = self._check_sample(U, Y, block=True)
        rows = self._prepare_samples(U, Y)
        with single_threaded_blas():  # small BLAS calls: one thread
            k = 0
            while k < U.shape[0]:
                restarted = self._one(rows[k], U[k], Y[k])
                if callback is not None:
                    callback(self)
                k += 1
                if restarted and k < U.shape[0]:  # new frozen transforms: lift the rest anew
                    rows = [None] * k + list(self._prepare_samples(U[k:], Y[k:]))
        return self

    def partial_fit(self, U, Y):
        """scikit-learn alias of :meth:`update_block`; returns self."""
        return self.update_block(U, Y)

    def reset(self):
        """Back to the state right after ``initialize`` (MATLAB ``reset``); returns self."""
        self._require_init("reset()")
        for k, v in copy.deepcopy(self._snapshot).items():
            setattr(self, k, v)
        self.n_samples_seen_ = self.n_init_
        self.model_version_ = 0
        self.alarms_, self.restarts_ = [], []
        if self._detector is not None:
            self._detector = _Detector(self._detector.spec, self.n_init_)
        self._after_reset()
        return self

    def _after_reset(self):
        return None

    # ---------------------------------------------------------------- core loop
    def _one(self, row, u, y) -> bool:
        """One sample through the estimator and the detector; True after a restart."""
        self._advance(row)
        self.n_samples_seen_ += 1
        self.model_version_ += 1
        det = self._detector
        if det is None:
            return False
        ev = det.observe(u.copy(), y.copy(), self._residual(), self._lambda())
        if ev == "alarm":
            self.alarms_.append(int(self.n_samples_seen_))
        elif ev == "restart":
            n = self.n_samples_seen_
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._restart(np.array(det.buf_u), np.array(det.buf_y))
            self.n_samples_seen_ = n
            self.restarts_.append(int(n))
            det.buf_u.clear()
            det.buf_y.clear()
            det.start()
            return True
        return False

    def _lambda(self) -> float:
        return float(self.forgetting)

    def _lam_now(self) -> float:
        """The forgetting factor of this sample: the estimator's own, or the detector's raised
        one for ``window`` samples after an alarm with ``action="forget"``."""
        det = getattr(self, "_detector", None)
        if det is not None and det.boost > 0:
            return det.lam_boost
        return float(self.forgetting)

    def _residual(self):  # pragma: no cover - overridden where detection is supported
        return None

    def _restart(self, U, Y):  # pragma: no cover - overridden
        raise NotImplementedError


class RecursiveEstimator(RecursiveContract, _LiftedEstimator):
    """Base class of the recursive subspace estimators: lifting with the frozen bases, shift
    registers, the Hankel column, model extraction.

    Not used directly; see :class:`~auvsid.recursive.PMEIV`,
    :class:`~auvsid.recursive.RecursivePOMOESP`, :class:`~auvsid.recursive.RPBSID`.
    """

    #: method label of the models
    _label = "recursive"
    _state_names = ("_st", "_buf_e", "_buf_y", "_bd", "_bd_at", "_since_bd", "_tf", "order_",
                    "selection_", "initial_model_", "_last_residual")

    #: declared hyperparameters (:mod:`auvsid._params`), checked by ``initialize``
    _parameter_constraints: dict = {
        **_LiftedEstimator._parameter_constraints,
        "horizon": [Interval(Integral, 2, None)],  # every recursive subspace method
        "past": [Interval(Integral, 1, None), None],
        "forgetting": [Interval(Real, 0, 1, closed="right")],
        "bd_every": [Interval(Integral, 1, None)],
        "change_detection": [ChangeDetection, None],
    }

    # ---------------------------------------------------------------- validation
    def _validate_hyper(self):
        self._validate_common()  # the declared constraints

    @property
    def _m(self):
        return self._tf["m"]

    @property
    def _l(self):
        return self._tf["l"]

    # ---------------------------------------------------------------- lifting
    def _lift(self, u, y):
        """Scaled lifted inputs e_s (k, r) and outputs y_s (k, l) with the frozen transforms.

        Row-wise kernels (:func:`~auvsid.recursive.kernels.trig_features`) give the same
        values as :func:`auvsid.basis.lift` (to an ulp) and the same bits for one row as for a
        block, so ``update_block`` equals a loop of ``update``.
        """
        from auvsid.basis import clip_to_range

        t = self._tf
        ud = u - t["u_offset"]
        yd = y - t["y_offset"]
        parts = []
        ib, fb = t["input_basis"], t["feedback_basis"]
        if ib is None:
            parts.append(ud)
        else:
            x = clip_to_range(ud, ib.lo, ib.hi, ib.names, what="input values")
            z = K.trig_features(np.ascontiguousarray(x), ib.lo, ib.hi, ib.harmonics,
                                ib.kind == "halfcos", ib.seed_literal,
                                np.empty((x.shape[0], ib.n_features)))
            if not ib.seed_literal:
                z -= ib.means_  # centring of the basis functions
            parts.append(z)
        if fb is not None:
            if fb.kind not in ("fourier", "halfcos"):
                raise InputError(f"the recursive estimators take trigonometric feedback bases, "
                                 f"not {fb.kind!r}")
            yc = np.ascontiguousarray(clip_to_range(yd, fb.lo, fb.hi, fb.names,
                                                    what="output values"))
            z = K.trig_features(yc, fb.lo, fb.hi, fb.harmonics, fb.kind == "halfcos",
                                fb.seed_literal, np.empty((yc.shape[0], fb.n_features)))
            if not fb.seed_literal:
                K.deflate_rows(z, yc, fb.T_)  # zeta_perp = zeta - [1, y] T (deflation)
            parts.append(z)
        e = parts[0] if len(parts) == 1 else np.hstack(parts)
        return e / t["se"], yd / t["sy"]

    def _prepare_samples(self, U, Y):
        E, Ys = self._lift(U, Y)
        return list(zip(E, Ys, strict=True))

    # ---------------------------------------------------------------- public API
    def initialize(self, u0, y0, dt: float = 1.0, *, u_names=None, y_names=None):
        """Warm start on a first window by batch identification.

        The recursive statistics are set to the exponentially weighted window sums, i.e. the
        state the recursion would reach on the window from a zero start, so that "forgetting
        1 equals batch" holds exactly (Ljung & Soderstrom 1983, §2.2 on the initial values).

        Parameters
        ----------
        u0 : array_like, shape (n0, m)
        y0 : array_like, shape (n0, l)
        dt : float
            Sample time (s), stored in the models.
        u_names, y_names : list of str, optional

        Returns
        -------
        self
        """
        self._warm_start(u0, y0, dt, u_names, y_names, None)
        self._start_contract(self._tf["n0"])
        return self

    def _warm_start(self, u0, y0, dt, u_names, y_names, at):
        self._validate_hyper()
        dt = check_dt(dt, f"{type(self).__name__}.initialize")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ctx = self._prepare(u0, y0)
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=3)
        u, y = ctx["u"], ctx["y"]
        self._tf = {
            "u_offset": ctx["u_offset"], "y_offset": ctx["y_offset"],
            "input_basis": ctx["input_basis"], "feedback_basis": ctx["feedback_basis"],
            "se": ctx["se"], "sy": ctx["sy"], "d_free": ctx["d_free"],
            "r1": ctx["r1"], "r2": ctx["r2"], "m": u.shape[1], "l": y.shape[1],
            "dt": float(dt), "u_names": u_names, "y_names": y_names,
            "fingerprint": _fingerprint(u, y), "n0": int(u.shape[0]),
        }
        # the window lifted by the same row-wise kernels as the stream (bit-consistent)
        ctx["e_s"], ctx["y_s"] = self._lift(u, y)
        self._st = None
        self._last_residual = None
        self._init_state(ctx)
        W = self._window
        r = ctx["e_s"].shape[1]
        # shift registers: the last W-1 lifted samples, so the next sample closes a column
        self._buf_e = np.zeros((W, r))
        self._buf_y = np.zeros((W, y.shape[1]))
        self._buf_e[1:] = ctx["e_s"][-(W - 1):] if W > 1 else 0.0
        self._buf_y[1:] = ctx["y_s"][-(W - 1):] if W > 1 else 0.0
        self._since_bd = 0
        self._cache = {}
        self._refresh_bd(int(u.shape[0]) if at is None else at)

    def _restart(self, U, Y):
        """Re-initialise from a batch fit on the window (bases and scaling frozen anew)."""
        t = self._tf
        self._warm_start(U, Y, t["dt"], t["u_names"], t["y_names"], self.n_samples_seen_)

    def _residual(self):
        return self._last_residual

    def _after_reset(self):
        self._cache = {}

    # ---------------------------------------------------------------- core loop
    def _advance(self, row):
        e, y = row
        be, by = self._buf_e, self._buf_y
        be[:-1] = be[1:]  # shift register (W x r), O(W r)
        be[-1] = e
        by[:-1] = by[1:]
        by[-1] = y
        self._step(be, by)
        self._cache = {}
        self._since_bd += 1
        if self._since_bd >= self.bd_every:
            self._refresh_bd(self.n_samples_seen_ + 1)

    def _refresh_bd(self, at=None):
        self._bd = self._compute_bd()
        self._bd_at = self.n_samples_seen_ if at is None else at
        self._since_bd = 0

    # ---------------------------------------------------------------- fitted values
    @property
    def A_(self):
        """Current A (n, n) in the estimator's state coordinates (scaled lifted data)."""
        self._require_init("reading A_")
        return self._ac()[0]

    @property
    def C_(self):
        """Current C (l, n) (scaled outputs)."""
        self._require_init("reading C_")
        return self._ac()[1]

    @property
    def eigenvalues_(self):
        """Current eigenvalues of A, shape (n,), complex, sorted by decreasing modulus."""
        self._require_init("reading eigenvalues_")
        if "eig" not in self._cache:
            ev = np.linalg.eigvals(self._ac()[0])
            self._cache["eig"] = ev[np.argsort(-np.abs(ev), kind="stable")]
        return self._cache["eig"]

    @property
    def model_(self):
        """Current :class:`~auvsid.model.HammersteinModel` (cached until the next update)."""
        self._require_init("reading model_")
        if "model" in self._cache:
            return self._cache["model"]
        if self._bd_at != self.n_samples_seen_ and self._bd_stale():
            self._refresh_bd()
        A, C = self._ac()
        Ms, Ns, Ks = self._bd
        t = self._tf
        ctx = {"se": t["se"], "sy": t["sy"], "y_offset": t["y_offset"],
               "u_offset": t["u_offset"], "d_free": t["d_free"],
               "input_basis": t["input_basis"], "feedback_basis": t["feedback_basis"],
               "u": np.zeros((0, t["m"])), "y": np.zeros((0, t["l"]))}
        Ms, Ns = self._post_bd(Ms, Ns)
        prov = {"n_samples": int(self.n_samples_seen_), "n_init": t["n0"],
                "data_fingerprint": t["fingerprint"], "recursive": True,
                "forgetting": float(self.forgetting), "order": int(A.shape[0]),
                "bd_refreshed_at": int(self._bd_at)}
        prov.update(self._provenance())
        self._cache["model"] = self._make_model(
            ctx, A, Ms, C, Ns, Ks=Ks, dt=t["dt"], provenance=prov,
            u_names=t["u_names"], y_names=t["y_names"], d0=self._offset())
        return self._cache["model"]

    def _bd_stale(self) -> bool:
        """Whether the cached M/N are invalid for the current coordinates (basis moved)."""
        return False

    def _post_bd(self, Ms, Ns):
        """De-attenuation M1 <- M1_hat diag(rho) when the input noise is given."""
        ib = self._tf["input_basis"]
        std = getattr(self, "input_noise_std", None)
        if std is None or ib is None:
            return Ms, Ns
        rho = np.asarray(ib.attenuation(std), float)  # rho_k per column (scale-free)
        Ms, Ns = deattenuate(Ms, rho), deattenuate(Ns, rho)  # M1 = M1_hat diag(rho)
        return Ms, Ns

    def _provenance(self) -> dict:
        return {}

    def _offset(self):
        """Constant output offset d0 (scaled) of the deviation data, if estimated."""
        return None

    # ---------------------------------------------------------------- to implement
    @property
    def _window(self):
        """Samples per Hankel column: future + past horizons (RPBSID: past + 1)."""
        return self.horizon_ + self.past_

    def _init_state(self, ctx):  # pragma: no cover - abstract
        raise NotImplementedError

    def _step(self, e_win, y_win):  # pragma: no cover - abstract
        raise NotImplementedError

    def _ac(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def _compute_bd(self):  # pragma: no cover - abstract
        raise NotImplementedError


def weighted_columns(X: np.ndarray, lam: float):
    """Weights lam^{N-1-k} of the rows of X and the weighted mean (exponential window)."""
    N = X.shape[0]
    w = lam ** np.arange(N - 1, -1, -1.0)
    W = float(w.sum())
    mean = (w @ X) / W
    return w, W, mean
