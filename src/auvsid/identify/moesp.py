"""MOESP family: ordinary, PI and PO-MOESP (Verhaegen & Dewilde 1992; Verhaegen 1993, 1994;
docs/theory/moesp.md), as a thin estimator.

The math is in :mod:`auvsid.kernels`: :func:`~auvsid.kernels.qr.compress` (chunked R factor),
:func:`~auvsid.kernels.subspace.moesp_statistics` (L22 or L32 and H_hat),
:func:`~auvsid.kernels.extract.ac_from_gamma` and the two B/D routes of :mod:`auvsid.kernels.bd`.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._params import Integral, Interval, StrOptions
from auvsid._validation import InputError
from auvsid.identify._base import (
    ExcitationError,
    IdentificationWarning,
    _LiftedEstimator,
    _single_thread,
    check_dt,
    check_experiment_lengths,
    compress_centred_experiments,
    default_horizon,
    experiment_pairs,
)
from auvsid.kernels.bd import bd_nullspace, bd_output_error, lsim, x0_and_offset
from auvsid.kernels.experiments import (
    bd_output_error_experiments,
    lsim_experiments,
    x0_and_offset_experiments,
)
from auvsid.kernels.extract import AC_METHODS, ac_from_gamma
from auvsid.kernels.order import order_from_singular_values
from auvsid.kernels.qr import DEFAULT_CHUNK
from auvsid.kernels.subspace import VARIANTS, moesp_blocks, moesp_statistics

__all__ = ["MOESP"]

BD_ROUTES = ("auto", "nullspace", "output_error")
#: relative singular value of the future-input block below which the input is deemed
#: not persistently exciting (sigma_min / sigma_max of R11, i.e. cond(E_f E_f^T) > 1e12)
PE_TOL = 1e-6
#: sigma_n / sigma_1 below which order n is above the rank the data support
RANK_TOL = 1e-12


class _SubspaceEstimator(_LiftedEstimator):
    """Shared fit flow of the Gamma-based methods (MOESP family and EIV)."""

    _default_route = "output_error"
    _pe_variant = "po"

    _parameter_constraints: dict = {
        **_LiftedEstimator._parameter_constraints,
        "horizon": [Interval(Integral, 2, None), None],
        "past": [Interval(Integral, 1, None), None],
        "bd": [StrOptions(BD_ROUTES)],
        "ac": [StrOptions(AC_METHODS)],
        "stable": ["boolean"],
        "max_order": [Interval(Integral, 1, None), None],
        "kalman": ["boolean"],
    }

    def _horizons(self, n_out: int, lifted: bool):
        n_ref = self.order if self.order is not None else (self.max_order or 10)
        f = self.horizon if self.horizon is not None else default_horizon(n_ref, n_out, lifted)
        p = self.past if self.past is not None else f
        if self._variant() == "ordinary":
            p = 0
        return int(f), int(p)

    def _variant(self) -> str:
        return self.variant

    def _statistics(self, R, r, l, f, p, nc):
        return moesp_statistics(R, r, l, f, p, self.variant)

    def _check_length(self, N, r, l, f, p, bounds=None):
        K = r * (f + p) + l * (f + (p if self._variant() == "po" else 0))
        n_min = K + f + p
        if bounds is not None and len(bounds) > 2:
            # every experiment gives at least one Hankel column; together at least K + 1
            check_experiment_lengths(type(self).__name__ + ".fit", bounds, f + p,
                                     f"the horizons (future {f}, past {p})")
            n_cols = sum(b - a - f - p + 1 for a, b in experiment_pairs(bounds))
            if n_cols < K + 1:
                raise InputError(
                    f"data too short for the horizons (future {f}, past {p}): the {K} stacked "
                    f"Hankel rows need at least {K + 1} Hankel columns over all experiments, "
                    f"got {n_cols}; give more data or a shorter horizon")
            return K
        if N < n_min:
            raise InputError(
                f"data too short for the horizons (future {f}, past {p}): the {K} stacked "
                f"Hankel rows need at least {n_min} samples, got {N}; give more data or a "
                "shorter horizon")
        return K

    def _check_excitation(self, R, r, f, p, lifted, order):
        """Persistent excitation: rank [X; E_f] = n + r f (Verhaegen & Verdult 2007, ch. 9).

        The input rows [E_f; E_p] lead the R factor, so their numerical rank is read from its
        leading block.  Needed: E_f of full rank r f (the projection), and [E_f; E_p] of rank
        at least r f + n (or full), else the order-n state is not excited: a sum of k
        sinusoids gives rank 2k per channel, a constant none.
        """
        if r * f == 0:
            return
        k = r * (f + (p if self._variant() != "ordinary" else 0))
        s_all = np.linalg.svd(R[:k, :k], compute_uv=False)
        s_f = np.linalg.svd(R[: r * f, : r * f], compute_uv=False)
        tol = PE_TOL * max(s_all[0], 1e-300)
        rank_f = int(np.sum(s_f > tol))
        rank_all = int(np.sum(s_all > tol))
        n = int(order) if order is not None else 1
        need = min(k, r * f + n)
        if rank_f >= r * f and rank_all >= need:
            return
        what = (f"the future-input Hankel block has numerical rank {rank_f} < {r * f}"
                if rank_f < r * f else
                f"the input Hankel rows [E_f; E_p] have numerical rank {rank_all} < {need} "
                f"(= inputs*horizon + order)")
        msg = (f"the input is not persistently exciting enough: {what}; a sum of k sinusoids "
               "excites at most 2k dimensions per channel (too few frequencies), a constant "
               f"none, so a model of order {order if order is not None else 'n'} with horizon "
               f"{f} cannot be identified; use a richer input (multisine, filtered noise, "
               "multi-level), a lower order or a shorter horizon")
        if lifted:
            warnings.warn(msg, IdentificationWarning, stacklevel=4)
        else:
            raise ExcitationError(msg)

    def _choose_order(self, sv, f, l):
        n_max_h = min((f - 1) * l, sv.size - 1)
        if self.order is not None:
            n = int(self.order)
            if n > n_max_h:
                raise InputError(
                    f"order {n} is above what horizon {f} allows with {l} output(s): need "
                    f"(horizon-1)*l >= order and order < {sv.size} singular values, so at most "
                    f"{n_max_h}; increase horizon")
            if sv[n - 1] <= RANK_TOL * sv[0]:
                k = int(np.sum(sv > RANK_TOL * sv[0]))
                raise InputError(
                    f"order {n} is above what the data support: sigma_{n}/sigma_1 = "
                    f"{sv[n - 1] / sv[0]:.2g}, numerical rank {k}; use order <= {k}")
            return n, f"order {n} given by the user"
        n_max = n_max_h if self.max_order is None else min(int(self.max_order), n_max_h)
        return order_from_singular_values(sv, n_max)

    @_single_thread
    def fit(self, u, y, dt: float = 1.0, *, u_names=None, y_names=None, reference=None):
        """Identify the model from input ``u`` and output ``y``.

        Parameters
        ----------
        u : array_like, shape (n_samples, m), or list of them, or IOData, or list of IOData
            The inputs; several experiments as a list (or tuple) of arrays, one per
            experiment, with ``y`` the list of their outputs (docs/io.md, "Several
            experiments"): Hankel rows are built per experiment and stacked, so none spans
            two experiments; offsets are the means pooled over all experiments, basis ranges
            and scales are taken over all of them, and each experiment has its own initial
            state.
        y : array_like, shape (n_samples, l), or list of them
        dt : float
            Sample time (s), stored in the model.
        u_names, y_names : list of str, optional
        reference : array_like, shape (n_samples, q), or list of them, optional
            External excitation (closed-loop set-point) used as extra instruments, past and
            future (EIVMOESP only, as the Delft toolbox's ``dordeiv``; docs/theory/eiv.md);
            one array per experiment with several experiments.

        Returns
        -------
        self

        Examples
        --------
        Two records of the same system fitted together:

        >>> import numpy as np
        >>> rng = np.random.default_rng(1)
        >>> us, ys = [], []
        >>> for N, x in ((300, 0.0), (200, 2.0)):
        ...     u = rng.standard_normal((N, 1)); y = np.empty((N, 1))
        ...     for k in range(N):
        ...         y[k] = x; x = 0.8 * x + u[k, 0]
        ...     us.append(u); ys.append(y)
        >>> est = MOESP(order=1, horizon=4).fit(us, ys)
        >>> np.round(est.model_.eigenvalues().real, 8), est.x0_.shape
        (array([0.8]), (2, 1))
        """
        self._validate_common()
        dt = check_dt(dt, f"{type(self).__name__}.fit")
        route = self.bd if self.bd != "auto" else self._default_route
        ac = "stable" if self.stable else self.ac
        ctx = self._prepare(u, y)
        e, ys = ctx["e_s"], ctx["y_s"]
        N, r = e.shape
        l = ys.shape[1]
        lifted = ctx["input_basis"] is not None or ctx["feedback_basis"] is not None
        f, p = self._horizons(l, lifted)
        bounds = ctx["bounds"]
        multi = len(bounds) > 2
        self._check_length(N, r, l, f, p, bounds)
        ref = None if reference is None else self._reference_signal(reference, bounds)
        segments = []  # one (blocks, n_cols) per experiment: no Hankel row spans two
        for a, b in experiment_pairs(bounds):
            blocks, nc_i = moesp_blocks(e[a:b], ys[a:b], f, p, self._variant())
            if ref is not None:
                blocks = blocks[:-1] + [(ref[a:b], p, f), (ref[a:b], 0, p)] + blocks[-1:]
            segments.append((blocks, nc_i))
        nc = sum(c for _, c in segments)
        # chunked QR: no N-column matrix kept; rows centred (exact with mean removal)
        R, _ = compress_centred_experiments(segments, self.chunk, not self.seed_literal)
        self._check_excitation(R, r, f, p, lifted, self.order)
        st = self._statistics(R, r, l, f, p, nc)
        sv = st["sv"]
        n, reason = self._choose_order(sv, f, l)
        U = st["U"]
        gamma = U[:, :n]  # basis of col(Gamma_f) (Verhaegen & Dewilde 1992)
        A, C = ac_from_gamma(gamma, l, ac)  # shift invariance of Gamma_f
        x0 = d0 = None
        route_reason = "given" if self.bd != "auto" else "default of the method"
        if route == "auto-eiv":
            route, route_reason = self._auto_route(st)
        if route == "nullspace":
            if f * (l * f - n) < l + n:
                raise InputError(f"horizon {f} too short for the null-space B/D route at order "
                                 f"{n}: need horizon*(l*horizon - n) >= l + n")
            B, D = bd_nullspace(U, n, st["H"], gamma, l, r, ctx["d_free"])  # Route 1
        else:
            try:
                if multi:  # one initial state per experiment, B, D and d0 common
                    B, D, x0, d0 = bd_output_error_experiments(A, C, e, ys, bounds,
                                                               ctx["d_free"], offset=True,
                                                               chunk=self.chunk)
                else:
                    B, D, x0, d0 = bd_output_error(A, C, e, ys, ctx["d_free"], offset=True,
                                                   chunk=self.chunk)
            except FloatingPointError:
                warnings.warn("A is strongly unstable: output-error B/D overflowed, using the "
                              "null-space route instead", IdentificationWarning, stacklevel=2)
                B, D = bd_nullspace(U, n, st["H"], gamma, l, r, ctx["d_free"])
                route = "nullspace"
        B, D = self._post_bd(ctx, B, D)
        if d0 is None and np.max(np.abs(np.linalg.eigvals(A))) < 1:
            # constant output offset (and x0) given the model, resid = y - zero-state response
            if multi:
                x0, d0 = x0_and_offset_experiments(
                    A, C, ys - lsim_experiments(A, B, C, D, e, bounds), bounds, chunk=self.chunk)
            else:
                x0, d0 = x0_and_offset(A, C, ys - lsim(A, B, C, D, e, np.zeros(n)),
                                       chunk=self.chunk)
        self.singular_values_ = sv
        self.order_ = n
        self.order_reason_ = reason
        self.horizon_ = f
        self.past_ = p
        self.x0_ = x0
        self.R_ = R
        self.bd_route_ = route
        prov = {
            "variant": self._variant(), "order": n, "order_reason": reason,
            "horizon": f, "past": p, "bd_route": route, "bd_route_reason": route_reason,
            "ac": ac,
            "singular_values": [float(v) for v in sv[: min(sv.size, 3 * n + 5)]],
            "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics,
            "seed_literal": bool(self.seed_literal),
        }
        prov.update(self._extra_provenance(st))
        self.model_ = self._make_model(ctx, A, B, C, D, dt=dt, provenance=prov,
                                       u_names=u_names, y_names=y_names, d0=d0)
        if self.kalman:
            self.model_ = self._attach_kalman(ctx, bounds)
        self.kalman_gain_ = self.model_.K
        return self

    def _attach_kalman(self, ctx, bounds):
        """The model with its innovation gain K from the residuals (docs/theory/kalman.md),
        or unchanged with the reason in ``provenance["kalman"]`` where the data do not allow
        it (an unstable model, noise-free data, too few samples)."""
        from auvsid.model.kalman import estimate_kalman_gain

        model = self.model_
        u, y = ctx["u"], ctx["y"]
        if len(bounds) > 2:  # one initial state per experiment, no row across two
            u = [u[a:b] for a, b in experiment_pairs(bounds)]
            y = [y[a:b] for a, b in experiment_pairs(bounds)]
        try:
            return estimate_kalman_gain(model, u, y)
        except InputError as exc:
            reason = str(exc)
        model.provenance = {**model.provenance, "kalman": {"estimated": False,
                                                           "reason": reason}}
        return model

    def _post_bd(self, ctx, B, D):
        return B, D

    def _reference_signal(self, reference, bounds):
        raise InputError(f"{type(self).__name__} does not use a reference signal; "
                         "EIVMOESP takes reference= as instruments")

    def _extra_provenance(self, st) -> dict:
        return {}

    def predict(self, u, y, steps: int = 1):
        """k-step-ahead prediction with the fitted model (see ``HammersteinModel.predict``)."""
        self._check_fitted()
        return self.model_.predict(u, y, steps=steps)

    def simulate(self, u, x0=None):
        """Free-run simulation with the fitted model (see ``HammersteinModel.simulate``)."""
        self._check_fitted()
        return self.model_.simulate(u, x0=x0)


class MOESP(_SubspaceEstimator):
    """Ordinary, PI or PO-MOESP subspace identification (docs/theory/moesp.md).

    Parameters
    ----------
    order : int, optional
        State dimension n; None chooses it at the largest singular-value gap, the
        reason is stored in ``order_reason_`` and in the model's provenance.
    horizon : int, optional
        Future horizon f (block rows); default :func:`~auvsid.identify._base.default_horizon`.
    past : int, optional
        Past horizon p of the instruments (PI, PO); default ``horizon``.
    variant : {"po", "pi", "ordinary"}
        Instruments: past inputs and outputs (PO, default), past inputs (PI), none (ordinary).
    harmonics : int, optional
        N_h of the input basis xi(u) (Hammerstein); None: linear model (e = u).
    feedback_harmonics : int, optional
        N_h of the deflated feedback basis zeta_perp(y) (docs/theory/hammerstein.md); None:
        no feedback part.
    seed_literal : bool
        The paper's literal bases (constants, raw zeta(y)); the baseline that fails.
    basis_kind : {"fourier", "halfcos"}
    margin : float
        Range margin of the bases, a fraction of the data span on each side.
    input_limits : (lo, hi), optional
        Actuator limits for the input basis range (raw units), instead of the data range.
    output_limits : (lo, hi), optional
        Output range of the feedback basis (raw units), instead of the data range.
    feedthrough : bool or "auto"
        Estimate D (N1).  "auto": True for a linear model, False (N = 0, the AUV default of
        docs/theory/auv-model.md) with a basis.  N2 = 0 always.
    bd : {"auto", "output_error", "nullspace"}
        B/D route (docs/theory/moesp.md, "B and D: two routes"); "auto" = output-error least
        squares with x0 (Route 2).
    ac : {"ls", "tls"}
        Shift-invariance solver for A; "stable" is the Maciejowski (1995) least squares.
    stable : bool
        Guarantee a stable A by the Maciejowski LS Gamma A = [Gamma_down; 0] (dmodpo 'stable');
        without it an unstable A is returned with a ``StabilityWarning``.
    max_order : int, optional
        Largest order considered when ``order`` is None (default 10).
    scale : bool
        Scale every channel by its standard deviation before identification.
    center : bool
        Remove the means of u and y (stored as the model's offsets).  Mean removal leaves a
        constant offset in the deviation data (the mean response to the mean input), an
        extra unit-eigenvalue mode in exact terms; pass False for data already around an
        equilibrium (zero-mean by design, e.g. noise-free tests from rest).  With several
        experiments the means are pooled over all of them (one operating point, one
        offset; each experiment's own initial state carries the rest).
    chunk : int
        Hankel columns per QR update (memory bound).
    kalman : bool
        Also estimate the innovation gain K from the residuals
        (:func:`auvsid.model.kalman.estimate_kalman_gain`, docs/theory/kalman.md) and attach
        it to the model, whose ``predict`` then is the Kalman predictor; where the data do
        not allow it, ``K`` stays None and ``provenance["kalman"]["reason"]`` says why.

    Attributes
    ----------
    model_ : HammersteinModel
    singular_values_ : ndarray
    kalman_gain_ : ndarray, shape (n, l), or None
        ``model_.K``.
    order_, order_reason_, horizon_, past_ : fitted choices
    x0_ : ndarray or None
        Initial state from the output-error route, shape (n,); with several experiments
        one row per experiment, shape (n_experiments, n).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((400, 1))
    >>> x = 0.0; y = np.empty((400, 1))
    >>> for k in range(400):
    ...     y[k] = x; x = 0.8 * x + u[k, 0]
    >>> est = MOESP(order=1, horizon=4).fit(u, y)
    >>> np.round(est.model_.eigenvalues().real, 8)
    array([0.8])
    """

    _parameter_constraints: dict = {
        **_SubspaceEstimator._parameter_constraints,
        "variant": [StrOptions(VARIANTS)],
    }

    def __init__(self, order=None, *, horizon=None, past=None, variant="po", harmonics=None,
                 feedback_harmonics=None, seed_literal=False, basis_kind="fourier", margin=0.2,
                 input_limits=None, output_limits=None, feedthrough="auto", bd="auto", ac="ls",
                 stable=False,
                 max_order=None, scale=True, center=True, chunk=DEFAULT_CHUNK, kalman=False):
        self.order = order
        self.horizon = horizon
        self.past = past
        self.variant = variant
        self.harmonics = harmonics
        self.feedback_harmonics = feedback_harmonics
        self.seed_literal = seed_literal
        self.basis_kind = basis_kind
        self.margin = margin
        self.input_limits = input_limits
        self.output_limits = output_limits
        self.feedthrough = feedthrough
        self.bd = bd
        self.ac = ac
        self.stable = stable
        self.max_order = max_order
        self.scale = scale
        self.center = center
        self.chunk = chunk
        self.kalman = kalman
