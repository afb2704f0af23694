"""Prediction-error (PEM) and output-error refinement of state-space / Hammerstein models.

:func:`refine` starts from an identified :class:`~auvsid.model.HammersteinModel` (a linear
model, a Hammerstein model, or one with nonlinear output feedback; typically a subspace
estimate) and minimises its simulation error (``focus="simulation"``, output error, the
feedback closed by the simulated output) or its one-step prediction error with an innovation
gain K estimated too (``focus="prediction"``) by ``scipy.optimize.least_squares``
(trust-region reflective) with analytic Jacobians from the forward sensitivity recursion
(:mod:`auvsid.kernels.pem`).  Theory, parametrisation, stability handling and stopping:
docs/theory/pem.md (Ljung 1999, ch. 7 and 10; McKelvey, Helmersson & Ribarits 2004;
Verhaegen & Verdult 2007, ch. 8).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from auvsid._validation import InputError
from auvsid.basis import RangeWarning
from auvsid.identify._base import (
    _single_thread,
    stabilize,
    unpack_experiments,
    validate_experiments,
)
from auvsid.kernels.pem import (
    KIND_FOURIER,
    KIND_HALFCOS,
    KIND_POLY,
    feedback_rows,
    n_model_params,
    prediction_residuals,
    simulation_residuals,
)
from auvsid.model.base import StabilityWarning, json_safe
from auvsid.model.parametrisation import from_theta, to_theta

__all__ = [
    "FEEDBACK_CONFIGURATIONS",
    "FOCUSES",
    "add_feedback",
    "add_feedback_lags",
    "refine",
    "refinement_problem",
    "stability_bound",
]

FOCUSES = ("simulation", "prediction")
#: eigenvalue radius the end point is projected inside when ``stable=True``; also the
#: smallest radius bound of the search from a stable start (:func:`stability_bound`)
STABLE_RADIUS = 0.999
#: free runs whose output leaves GUARD times the largest measured deviation are rejected
GUARD = 100.0
PARAMETRISATION = "hammerstein-full"
#: the parametrisation with the feedthrough N2 of the feedback basis (``feedthrough=True``)
PARAMETRISATION_N2 = "hammerstein-feedthrough"
#: named structures of output feedback that ``refine(..., feedback=NAME)`` builds on a start
#: and refines stage by stage (docs/theory/pem.md, "Sampled output feedback"):
#: ``"sampled-cubic"``: the feedback basis s², s³ (``FeedbackBasis(kind="poly")``, one
#: harmonic, range the training outputs with a margin of the span on each side) added at
#: zero coefficients and refined, then its feedthrough N2, then one sample of its past
#: (``add_feedback_lags``, n + r2 states) -- a continuous-time system with a cubic output
#: feedback (a Duffing oscillator) sampled
FEEDBACK_CONFIGURATIONS = {
    "sampled-cubic": {"kind": "poly", "harmonics": 1, "margin": 1.0, "feedthrough": True,
                      "lags": 1},
}


# ----------------------------------------------------------------------------- problem
class _Problem:
    """The refinement criterion of one model structure over several experiments.

    θ = [θ_m, x0_0, ..., x0_{E-1}] with θ_m the ``"hammerstein-full"`` vector of the model
    (vec A, vec M, vec C, vec N1 (, vec K), y_offset), or with ``with_n2`` the
    ``"hammerstein-feedthrough"`` one (vec N2 after vec N1); residuals weighted per output by
    1/std(y_j) (fixed at the start) and stacked experiment by experiment, sample-major.
    ``yd`` and ``e`` hold the start's deviations; :meth:`evaluate` recomputes them at θ's
    output offset.
    """

    def __init__(self, model, us, ys, focus, skip, estimate_x0, stable=False, with_n2=False):
        self.model = model
        self.with_n2 = bool(with_n2)
        self.stable = bool(stable)
        # radius bounds of A and A - K C while the search is kept stable (set by refine)
        self.bound, self.bound_p = STABLE_RADIUS, STABLE_RADIUS
        self.n_barrier = 0  # trial points rejected by the radius bound
        self.focus = focus
        self.n, self.l = model.n_states, model.n_outputs
        self.r1 = model.N1.shape[1]
        self.r2 = model.M.shape[1] - self.r1
        self.with_k = focus == "prediction"
        self.p_m = n_model_params(self.n, self.l, self.r1, self.r2, self.with_k, self.with_n2)
        self.N2_fixed = np.ascontiguousarray(model.N2, dtype=float)
        self.skip = [int(s) for s in skip]
        self.estimate_x0 = bool(estimate_x0)
        self.n_exp = len(us)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RangeWarning)
            self.xi = [np.ascontiguousarray(model._xi(u)) for u in us]
        self.ys = [np.ascontiguousarray(y, dtype=float) for y in ys]
        self.yd = [np.ascontiguousarray(y - model.y_offset) for y in ys]
        pooled = np.concatenate([y[s:] for y, s in zip(self.yd, self.skip, strict=True)])
        std = pooled.std(axis=0)
        self.w = 1.0 / np.where(std > 0, std, 1.0)
        self.limit = GUARD * np.abs(pooled).max(axis=0) + 1e-300
        self.n_res = sum((y.shape[0] - s) * self.l for y, s in zip(self.yd, self.skip,
                                                                     strict=True))
        fb = model.feedback_basis
        if fb is not None:
            self.fb = (fb.lo.astype(float), fb.hi.astype(float), int(fb.harmonics),
                       {"fourier": KIND_FOURIER, "halfcos": KIND_HALFCOS,
                        "poly": KIND_POLY}[fb.kind], bool(fb.seed_literal),
                       np.ascontiguousarray(fb.T_ if fb.T_ is not None
                                            else np.zeros((1 + self.l, fb.n_features))))
        else:
            self.fb = (np.zeros(self.l), np.ones(self.l), 1, KIND_FOURIER, False,
                       np.zeros((1 + self.l, 0)))
        self.e, self.Gm = None, None
        if self.with_k:
            rows = [self.measured_feedback(yd) for yd in self.yd]
            self.e = [np.ascontiguousarray(np.hstack([xi, z]))
                      for xi, (z, _) in zip(self.xi, rows, strict=True)]
            self.Gm = [g for _, g in rows]

    def measured_feedback(self, yd):
        """ζ⊥ (N, r2) and ∂ζ⊥/∂y (N, r2, l) at measured deviations ``yd`` (N, l)."""
        return feedback_rows(np.ascontiguousarray(yd), *self.fb)

    def n2(self, theta):
        """The feedthrough N2 (l, r2): from θ with ``with_n2``, else the start's (zero)."""
        if not self.with_n2:
            return self.N2_fixed
        o = self.n * self.n + self.n * (self.r1 + self.r2) + self.l * self.n + self.l * self.r1
        return np.ascontiguousarray(
            np.asarray(theta, float)[o:o + self.l * self.r2].reshape(self.l, self.r2))

    def offset(self, theta):
        """The output offset y_offset (l,) in θ (the last l entries of θ_m)."""
        return np.asarray(theta, float)[self.p_m - self.l:self.p_m]

    @property
    def p(self):
        return self.p_m + (self.n * self.n_exp if self.estimate_x0 else 0)

    def unpack(self, theta):
        """(A, M, C, N1, K or None, list of x0) from θ (the full vector); N2: :meth:`n2`."""
        n, l, r1, r2 = self.n, self.l, self.r1, self.r2
        re = r1 + r2
        o = 0
        A = theta[o:o + n * n].reshape(n, n)
        o += n * n
        M = theta[o:o + n * re].reshape(n, re)
        o += n * re
        C = theta[o:o + l * n].reshape(l, n)
        o += l * n
        N1 = theta[o:o + l * r1].reshape(l, r1)
        o += l * r1
        if self.with_n2:
            o += l * r2  # N2 (:meth:`n2`)
        K = None
        if self.with_k:
            K = theta[o:o + n * l].reshape(n, l)
            o += n * l
        o += l  # y_offset (:meth:`offset`)
        if self.estimate_x0:
            x0s = [theta[o + i * n:o + (i + 1) * n] for i in range(self.n_exp)]
        else:
            x0s = [np.zeros(n) for _ in range(self.n_exp)]
        return (np.ascontiguousarray(A), np.ascontiguousarray(M), np.ascontiguousarray(C),
                np.ascontiguousarray(N1), None if K is None else np.ascontiguousarray(K),
                [np.ascontiguousarray(x) for x in x0s])

    def evaluate(self, theta, want_jac=False):
        """Weighted residuals (n_res,) and, with ``want_jac``, the Jacobian (n_res, p).

        Returns ``(r, J, stop)``; ``stop`` is False when a run diverged (r is then NaN).
        """
        A, M, C, N1, K, x0s = self.unpack(np.asarray(theta, float))
        if self.stable and not _inside(A, K, C, self.bound, self.bound_p):
            # the search stays in the stable set: a step out of it is rejected like a
            # diverging run (the trust region shrinks; docs/theory/pem.md)
            self.n_barrier += 1
            return np.full(self.n_res, np.nan), None, False
        rs, Js = [], []
        pm, n = self.p_m, self.n
        y_off = self.offset(theta)
        for i in range(self.n_exp):
            yd = np.ascontiguousarray(self.ys[i] - y_off)
            N_i = yd.shape[0]
            J = np.zeros((N_i, self.l, pm + n) if want_jac else (1, 1, 1))
            if self.with_k:
                z, Gm = self.measured_feedback(yd)
                e = np.ascontiguousarray(np.hstack([self.xi[i], z]))
                E, stop = prediction_residuals(A, M, C, N1, K, x0s[i], e, Gm, yd,
                                               self.limit, want_jac, J)
            else:
                E, stop = simulation_residuals(A, M, C, N1, self.n2(theta), self.with_n2,
                                               x0s[i], self.xi[i], yd, *self.fb,
                                               self.limit, want_jac, J)
            if stop >= 0:
                return np.full(self.n_res, np.nan), None, False
            s = self.skip[i]
            rs.append((E[s:] * self.w).ravel())
            if want_jac:
                Jw = J[s:] * self.w[None, :, None]
                Jw = Jw.reshape(-1, pm + n)
                full = np.zeros((Jw.shape[0], self.p))
                full[:, :pm] = Jw[:, :pm]
                if self.estimate_x0:
                    full[:, pm + i * n:pm + (i + 1) * n] = Jw[:, pm:]
                Js.append(full)
        r = np.concatenate(rs)
        return r, (np.vstack(Js) if want_jac else None), True

    def cost(self, theta):
        """Criterion V = mean of the squared weighted residuals (inf when a run diverges)."""
        r, _, ok = self.evaluate(theta)
        return float(r @ r / r.size) if ok else np.inf

    def tangent(self, theta):
        """Tangent of the similarity orbit at θ, shape (p, n²): x' = (I + X)⁻¹ x.

        dA = A X - X A, dM = -X M, dC = C X, dN1 = dN2 = 0, dK = -X K, dy_offset = 0,
        dx0 = -X x0 (McKelvey, Helmersson & Ribarits 2004).
        """
        A, M, C, N1, K, x0s = self.unpack(np.asarray(theta, float))
        n = self.n
        out = np.zeros((self.p, n * n))
        for a in range(n):
            for b in range(n):
                X = np.zeros((n, n))
                X[a, b] = 1.0
                parts = [(A @ X - X @ A).ravel(), (-X @ M).ravel(), (C @ X).ravel(),
                         np.zeros(N1.size + (self.l * self.r2 if self.with_n2 else 0))]
                if K is not None:
                    parts.append((-X @ K).ravel())
                parts.append(np.zeros(self.l))
                if self.estimate_x0:
                    parts += [-X @ x0 for x0 in x0s]
                out[:, a * n + b] = np.concatenate(parts)
        return out

    def model_from(self, theta):
        """The refined model (a new HammersteinModel) from θ."""
        A, M, C, N1, K, _ = self.unpack(np.asarray(theta, float))
        template = self.model
        if self.with_k and template.K is None:
            d = template.to_dict()
            d.pop("uncertainty", None)
            d["K"] = np.zeros((self.n, self.l)).tolist()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", StabilityWarning)
                template = type(template).from_dict({**d, "known_unstable": True})
            template.known_unstable = self.model.known_unstable
        if not self.with_k and template.K is not None:
            d = template.to_dict()
            d.pop("uncertainty", None)
            d["K"] = None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", StabilityWarning)
                template = type(template).from_dict({**d, "known_unstable": True})
            template.known_unstable = self.model.known_unstable
        parts = [A.ravel(), M.ravel(), C.ravel(), N1.ravel()]
        if self.with_n2:
            parts.append(self.n2(theta).ravel())
        if self.with_k:
            parts.append(K.ravel())
        parts.append(self.offset(theta))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StabilityWarning)
            return from_theta(template, np.concatenate(parts), self.parametrisation)

    @property
    def parametrisation(self):
        """The registered parametrisation of θ_m."""
        return PARAMETRISATION_N2 if self.with_n2 else PARAMETRISATION


def stability_bound(rho_start):
    """Radius bound of the stable search from a start of spectral radius ``rho_start``.

    max(0.999, ρ₀ + (1 - ρ₀)/2) for a stable start (ρ₀ < 1): never below the start's own
    radius, so a near-integrating start (ρ₀ ≥ 0.999) is searched inside the unit circle
    too, halfway between its radius and 1 (docs/theory/pem.md, Stability); None for ρ₀ ≥ 1.
    """
    rho_start = float(rho_start)
    if not np.isfinite(rho_start) or rho_start >= 1.0:
        return None
    return max(STABLE_RADIUS, rho_start + 0.5 * (1.0 - rho_start))


def _rho(A):
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def _inside(A, K, C, bound=STABLE_RADIUS, bound_p=STABLE_RADIUS):
    """Spectral radius of A below ``bound`` (and of the predictor's A - K C below ``bound_p``)."""
    if _rho(A) >= bound:
        return False
    return K is None or _rho(A - K @ C) < bound_p


def _check_model(model, feedthrough=False, focus="simulation"):
    from auvsid.model.hammerstein import HammersteinModel

    if not isinstance(model, HammersteinModel):
        raise InputError(f"refine takes a HammersteinModel (state-space, Hammerstein or with "
                         f"feedback), got {type(model).__name__}")
    if feedthrough and (model.feedback_basis is None or focus != "simulation"):
        raise InputError("feedthrough=True refines the feedthrough N2 of a feedback basis "
                         "with focus='simulation': the model needs a feedback basis")
    if np.any(model.N2 != 0) and not feedthrough:
        raise InputError("refine needs N2 = 0 unless feedthrough=True (focus='simulation'): "
                         "with feedthrough of the feedback basis the output equation is an "
                         "algebraic loop")
    fb = model.feedback_basis
    if fb is not None and fb.kind not in ("fourier", "halfcos", "poly"):
        raise InputError(f"refine does not know the feedback basis kind {fb.kind!r}")


def _experiments(model, u, y, dt):
    kw = {"dt": dt}
    u, y, kw = unpack_experiments("refine", u, y, kw, accepted=("dt",))
    if kw.get("dt") is not None and not np.isclose(float(kw["dt"]), model.dt, rtol=1e-9):
        raise InputError(f"refine: the data have dt = {float(kw['dt']):g} s, the model "
                         f"{model.dt:g} s")
    us, ys = validate_experiments("refine", u, y, check_inputs=False)
    out_u, out_y = [], []
    for i, (ui, yi) in enumerate(zip(us, ys, strict=True)):
        if ui.shape[1] != model.n_inputs or yi.shape[1] != model.n_outputs:
            raise InputError(f"refine: experiment {i} has {ui.shape[1]} inputs and "
                             f"{yi.shape[1]} outputs, the model {model.n_inputs} and "
                             f"{model.n_outputs}")
        out_u.append(ui)
        out_y.append(yi)
    return out_u, out_y


def _skips(y_init, ys, n, l):
    """Samples at the start of each experiment left out of the criterion."""
    if y_init is None:
        return [0] * len(ys)
    if isinstance(y_init, bool):
        raise InputError(f"y_init must be a window length or arrays, got {y_init!r}")
    if isinstance(y_init, (int, np.integer)):
        w = [int(y_init)] * len(ys)
    else:
        arrs = y_init if isinstance(y_init, (list, tuple)) and len(ys) > 1 else [y_init]
        if len(arrs) != len(ys):
            raise InputError(f"y_init holds {len(arrs)} windows for {len(ys)} experiments")
        w = []
        for i, (a, y) in enumerate(zip(arrs, ys, strict=True)):
            a = np.asarray(a, float).reshape(-1, l) if np.ndim(a) else None
            if a is None or not np.allclose(a, y[:a.shape[0]], rtol=0, atol=0):
                raise InputError(f"y_init of experiment {i} must be the first measured "
                                 "outputs of that experiment (y[:w])")
            w.append(a.shape[0])
    for i, (wi, y) in enumerate(zip(w, ys, strict=True)):
        if not 0 <= wi < y.shape[0] - 1:
            raise InputError(f"y_init window of experiment {i} is {wi} samples, the "
                             f"experiment has {y.shape[0]}")
    return w


def _initial_states(model, us, ys, skip, mode):
    """x0 of every experiment: least squares on the experiment's first samples (measured
    outputs in the feedback), or zero."""
    n = model.n_states
    out = []
    for u, y, s in zip(us, ys, skip, strict=True):
        if mode == "zero":
            out.append(np.zeros(n))
            continue
        w = min(u.shape[0], max(s, 20 * n, 200))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out.append(np.asarray(model.estimate_x0(u[:w], y[:w]), float))
        except (InputError, np.linalg.LinAlgError):
            out.append(np.zeros(n))
    return out


def add_feedback(model, feedback_basis):
    """The model with a (fitted) feedback basis added at zero coefficients, a start for
    :func:`refine`: M2 = 0, N2 = 0, so the start's free run is the model's own.

    Parameters
    ----------
    model : HammersteinModel
        Without a feedback basis.
    feedback_basis : FeedbackBasis
        Fitted on the output deviations y - model.y_offset (e.g. ``kind="poly"``).

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.basis import FeedbackBasis
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> fb = FeedbackBasis.from_data(np.linspace(-1, 1, 50)[:, None], 1, kind="poly")
    >>> add_feedback(m, fb).M.tolist()
    [[1.0, 0.0, 0.0]]
    """
    from auvsid.basis import FeedbackBasis
    from auvsid.model.hammerstein import HammersteinModel

    if not isinstance(model, HammersteinModel) or model.feedback_basis is not None:
        raise InputError("add_feedback takes a HammersteinModel without a feedback basis")
    if not isinstance(feedback_basis, FeedbackBasis) or not feedback_basis.is_fitted:
        raise InputError("feedback_basis must be a fitted FeedbackBasis")
    r2 = feedback_basis.n_features
    d = model.to_dict()
    d.pop("uncertainty", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        out = HammersteinModel(
            model.A, np.hstack([model.M, np.zeros((model.n_states, r2))]), model.C,
            np.hstack([model.N, np.zeros((model.n_outputs, r2))]), dt=model.dt,
            input_basis=model.input_basis, feedback_basis=feedback_basis,
            u_offset=model.u_offset, y_offset=model.y_offset, u_names=model.u_names,
            y_names=model.y_names, units=model.units, provenance=d["provenance"],
            known_unstable=True)
    out.known_unstable = model.known_unstable
    return out


def add_feedback_lags(model, lags=1):
    """The model with ``lags`` past samples of its feedback basis as extra states, at zero
    coefficients (the free run is the model's own): an FIR of the fed-back term.

    x' = [x; ζ⊥(y(k-1)); ...; ζ⊥(y(k-lags))] (n + lags r2 states): A' = [[A, 0], [0, S]]
    with S the shift of the lag blocks, M' = [[M1, M2], [0, I; 0, 0]], C' = [C, 0]; the
    refinement then frees every entry.  A continuous-time feedback sampled reaches the
    state over the whole sample interval, which the present and past samples of ζ⊥
    approximate (a quadrature; docs/theory/pem.md).

    Parameters
    ----------
    model : HammersteinModel
        With a feedback basis (r2 features).
    lags : int
        Past samples, >= 1.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.basis import FeedbackBasis
    >>> from auvsid.model import HammersteinModel
    >>> fb = FeedbackBasis.from_data(np.linspace(-1, 1, 50)[:, None], 1, kind="poly")
    >>> m = add_feedback(HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]]), fb)
    >>> add_feedback_lags(m).A.shape
    (3, 3)
    """
    from auvsid.model.hammerstein import HammersteinModel

    if not isinstance(model, HammersteinModel) or model.feedback_basis is None:
        raise InputError("add_feedback_lags takes a HammersteinModel with a feedback basis")
    if isinstance(lags, bool) or not isinstance(lags, (int, np.integer)) or lags < 1:
        raise InputError(f"lags must be an integer >= 1, got {lags!r}")
    n, r1 = model.n_states, model.N1.shape[1]
    r2 = model.M.shape[1] - r1
    q = int(lags) * r2
    A = np.zeros((n + q, n + q))
    A[:n, :n] = model.A
    for i in range(1, int(lags)):
        A[n + i * r2:n + (i + 1) * r2, n + (i - 1) * r2:n + i * r2] = np.eye(r2)
    M = np.zeros((n + q, r1 + r2))
    M[:n] = model.M
    M[n:n + r2, r1:] = np.eye(r2)
    C = np.hstack([model.C, np.zeros((model.n_outputs, q))])
    d = model.to_dict()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        out = HammersteinModel(
            A, M, C, model.N, dt=model.dt, input_basis=model.input_basis,
            feedback_basis=model.feedback_basis, u_offset=model.u_offset,
            y_offset=model.y_offset, u_names=model.u_names, y_names=model.y_names,
            units=model.units, provenance=d["provenance"], known_unstable=True)
    out.known_unstable = model.known_unstable
    return out


def _refine_configuration(model, u, y, dt, name, *, x0, x0_start, **options):
    """:func:`refine` with ``feedback=name``: the stages of FEEDBACK_CONFIGURATIONS[name]."""
    from auvsid.basis import FeedbackBasis

    if not isinstance(name, str) or name not in FEEDBACK_CONFIGURATIONS:
        raise InputError(f"feedback must be one of {sorted(FEEDBACK_CONFIGURATIONS)}, got "
                         f"{name!r}")
    if options.get("focus", "simulation") != "simulation":
        raise InputError(f"feedback={name!r} refines by the simulation error: focus must be "
                         "'simulation'")
    cfg = FEEDBACK_CONFIGURATIONS[name]
    _check_model(model, feedthrough=bool(np.any(np.asarray(model.N2) != 0)))
    us, ys = _experiments(model, u, y, dt)
    t0 = time.perf_counter()
    stages = []
    m = model
    fb = model.feedback_basis
    if fb is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RangeWarning)
            fb = FeedbackBasis.from_data(np.concatenate(ys) - model.y_offset,
                                         cfg["harmonics"], margin=cfg["margin"],
                                         kind=cfg["kind"])
        m = add_feedback(model, fb)
    elif fb.kind != cfg["kind"]:
        raise InputError(f"feedback={name!r} uses a feedback basis of kind {cfg['kind']!r}; "
                         f"the start has one of kind {fb.kind!r}")
    plan = [("feedback basis", False, 0)]
    if cfg["feedthrough"]:
        plan.append(("feedthrough N2", True, 0))
    if cfg["lags"]:
        plan.append((f"{cfg['lags']} past sample(s) of the feedback", cfg["feedthrough"],
                     cfg["lags"]))
    x0s = x0_start
    first = None
    for i, (what, ft, lag) in enumerate(plan):
        if ft is False and np.any(np.asarray(m.N2) != 0):
            continue  # the start already carries its feedthrough
        if lag:
            m = add_feedback_lags(m, lag)
            if x0s is not None:  # the lag states start at zero (their coefficients are zero)
                x0s = [np.concatenate([np.asarray(x, float), np.zeros(m.n_states - len(x))])
                       for x in x0s]
        last = i == len(plan) - 1
        with warnings.catch_warnings():
            if not last:
                warnings.simplefilter("ignore")
            m = refine(m, us, ys, x0=x0, x0_start=x0s, feedthrough=ft,
                       **{**options, "uncertainty": options["uncertainty"] and last})
        rec = m.provenance["refinement"]
        first = rec["start_criterion"] if first is None else first
        x0s = [np.asarray(v, float) for v in rec["x0"]] if x0 == "estimate" else None
        stages.append({"stage": what, "n_states": int(m.n_states), "feedthrough": bool(ft),
                       "start_criterion": rec["start_criterion"],
                       "end_criterion": rec["end_criterion"], "accepted": rec["accepted"],
                       "nfev": rec["nfev"], "njev": rec["njev"], "seconds": rec["seconds"],
                       "stop_reason": rec["stop_reason"]})
    rec = m.provenance["refinement"]
    rec["configuration"] = {"name": name, **cfg}
    rec["stages"] = stages
    rec["start_criterion"] = first
    rec["accepted"] = bool(rec["end_criterion"] < first)
    rec["nfev"] = int(sum(st["nfev"] for st in stages))
    rec["njev"] = int(sum(st["njev"] for st in stages))
    rec["seconds"] = round(time.perf_counter() - t0, 3)
    rec["start_provenance_method"] = (model.provenance or {}).get("method")
    m.provenance = json_safe(m.provenance)
    return m


def refinement_problem(model, u, y=None, dt=None, *, focus="simulation", x0="estimate",
                       y_init=None, stable=False, feedthrough=None, x0_start=None):
    """The criterion of :func:`refine` as an object (residuals, Jacobian, tangent): for tests.

    Returns ``(problem, theta0)``: ``problem.evaluate(theta, want_jac)`` gives the weighted
    residuals (n_res,) and the Jacobian (n_res, p) at θ = [θ_m, x0_0, ...].
    """
    if focus not in FOCUSES:
        raise InputError(f"focus must be one of {FOCUSES}, got {focus!r}")
    if x0 not in ("estimate", "zero"):
        raise InputError(f"x0 must be 'estimate' or 'zero', got {x0!r}")
    feedthrough = _feedthrough(model, feedthrough)
    _check_model(model, feedthrough, focus)
    us, ys = _experiments(model, u, y, dt)
    skip = _skips(y_init, ys, model.n_states, model.n_outputs)
    prob = _Problem(model, us, ys, focus, skip, x0 == "estimate", stable, feedthrough)
    theta_m = [model.A.ravel(), model.M.ravel(), model.C.ravel(), model.N1.ravel()]
    if feedthrough:
        theta_m.append(np.asarray(model.N2, float).ravel())
    if focus == "prediction":
        theta_m.append((model.K if model.K is not None
                        else np.zeros((model.n_states, model.n_outputs))).ravel())
    theta_m.append(np.asarray(model.y_offset, float).ravel())
    theta0 = np.concatenate(theta_m)
    if x0 == "estimate":
        if x0_start is None:
            starts = _initial_states(model, us, ys, skip, x0)
        else:
            starts = list(x0_start) if len(us) > 1 or np.ndim(x0_start) == 2 else [x0_start]
            if len(starts) != len(us):
                raise InputError(f"x0_start holds {len(starts)} states for {len(us)} "
                                 "experiments")
            starts = [np.asarray(x, float).reshape(-1) for x in starts]
            if any(x.shape != (model.n_states,) or not np.all(np.isfinite(x))
                   for x in starts):
                raise InputError(f"x0_start: each initial state must be {model.n_states} "
                                 "finite values")
        theta0 = np.concatenate([theta0] + starts)
    return prob, theta0


def _feedthrough(model, feedthrough):
    """``feedthrough`` as a bool: None -> whether the start carries a nonzero N2."""
    if feedthrough is None:
        return bool(getattr(model, "feedback_basis", None) is not None
                    and np.any(np.asarray(model.N2) != 0))
    if not isinstance(feedthrough, (bool, np.bool_)):
        raise InputError(f"feedthrough must be True, False or None, got {feedthrough!r}")
    return bool(feedthrough)


def _local_basis(prob, theta):
    """Orthonormal basis Q (p, p - rank) of the complement of the similarity tangent: the
    data-driven local coordinates θ = θ_c + Q β (McKelvey, Helmersson & Ribarits 2004)."""
    Tg = prob.tangent(theta)
    U, s, _ = np.linalg.svd(Tg, full_matrices=True)
    rank = int(np.sum(s > 1e-10 * max(s[0], 1e-300))) if s.size else 0
    return U[:, rank:]


def _radius(prob, theta):
    A, M, C, N1, K, _ = prob.unpack(theta)
    rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    rho_p = None
    if K is not None:
        rho_p = float(np.max(np.abs(np.linalg.eigvals(A - K @ C))))
    return rho, rho_p


def _project(prob, theta):
    """θ with A's eigenvalues (and those of A - K C) projected inside STABLE_RADIUS."""
    n = prob.n
    th = np.array(theta, float)
    A = th[:n * n].reshape(n, n)
    th[:n * n] = stabilize(A, STABLE_RADIUS).ravel()
    return th


@_single_thread  # many mid-size SVDs: a threaded OpenBLAS costs more than it gains
def refine(model, u, y=None, dt=None, *, focus="simulation", x0="estimate", y_init=None,
           max_nfev=None, stable=True, ddlc=True, restarts=3, ftol=None, xtol=1e-10,
           gtol=1e-10, uncertainty=True, lags=None, feedthrough=None, feedback=None,
           x0_start=None, verbose=0):
    """Refine a model by minimising its simulation or one-step prediction error.

    Parameters
    ----------
    model : HammersteinModel
        The start (typically a subspace estimate); linear, Hammerstein, or with nonlinear
        output feedback (N2 = 0).  The bases and the input offset stay fixed; A,
        M = [M1 M2], C, N1, the output offset y_offset (and K with ``focus="prediction"``)
        are refined; the feedback basis sees output deviations (the simulated ŷ, or the
        measured y - y_offset with the prediction focus).
    u : array_like, shape (n_samples, m), list of such arrays, IOData or list of IOData
        Raw inputs (several experiments: one array each, as :func:`auvsid.identify`).
    y : array_like, shape (n_samples, l) or list of such arrays
        Raw measured outputs (None with IOData).
    dt : float, optional
        Sample time of the data; must equal the model's when given.
    focus : {"simulation", "prediction"}
        ``"simulation"``: output error, the free run with the feedback closed by the
        simulated output; ``"prediction"``: one-step prediction error of the innovation
        form, the Kalman gain K (n, l) estimated too (the returned model carries it; the
        simulation focus returns no K, since a start's gain belongs to its old parameters).
    x0 : {"estimate", "zero"}
        Initial state of every experiment estimated jointly with the model (start: least
        squares on the first samples with the start model), or rest.
    y_init : int or array_like or list of arrays, optional
        The measured-start window: the first w samples of each experiment (``y[:w]``, or
        the integer w) are left out of the criterion, as a free run started with
        ``simulate(u, y_init=y[:w])`` is scored after them.
    max_nfev : int, optional
        Evaluations of the residuals per trust-region run (default 50 + 10 × free
        parameters, at most 400).
    stable : bool
        Keep A's eigenvalues (and A - K C's with the prediction focus) inside the unit
        circle: from a stable start, steps to a diverging run or to a spectral radius at or
        above max(0.999, ρ₀ + (1 - ρ₀)/2) (ρ₀ the start's) are rejected; from an unstable
        start (ρ₀ ≥ 1) the end point is projected inside radius 0.999 and the search
        restarted from there (docs/theory/pem.md).
    ddlc : bool
        Search in data-driven local coordinates (the complement of the similarity orbit's
        tangent, recentred at each restart) instead of the full, non-identifiable
        parametrisation.
    restarts : int
        Trust-region runs at most (each from the previous end, new local coordinates).
    ftol, xtol, gtol : float
        Tolerances of :func:`scipy.optimize.least_squares`; ``ftol`` (relative decrease of
        the criterion) defaults to max(0.1 / N_r, 1e-10) for N_r residuals: a decrease
        far below the criterion's own sampling spread (relative std about sqrt(2 / N_r) for
        white residuals) changes nothing the data can tell.
    uncertainty : bool
        Set ``model.uncertainty`` from the Gauss-Newton covariance at the optimum
        (:func:`auvsid.kernels.covariance.gauss_newton_covariance`, residual colour by the
        Newey-West sandwich with ``lags``; the initial states are nuisance parameters and
        marginalised).
    lags : int, optional
        Lag window of the covariance (default: Andrews' rule).
    feedthrough : bool, optional
        Refine the feedthrough N2 of the feedback basis too (simulation focus): the output
        then solves ŷ = C x + N1 ξ + N2 ζ⊥(ŷ) at every step, the structure of a
        continuous-time system with output feedback sampled (its input reaches the output
        within the sample, and so does the fed-back term; docs/theory/pem.md).  Default:
        whether the start carries a nonzero N2; parametrisation
        ``"hammerstein-feedthrough"``.
    feedback : str, optional
        A named feedback structure (:data:`FEEDBACK_CONFIGURATIONS`, e.g.
        ``"sampled-cubic"``) built on the start (which then has no feedback basis, or the
        configuration's) and refined stage by stage, each stage from the previous one's end
        (free run and initial states): the criterion never rises along the chain.
        ``provenance["refinement"]["stages"]`` records every stage; ``start_criterion`` is
        the first stage's start.
    x0_start : array_like or list of arrays, optional
        Initial states (n,) of the experiments to start from with ``x0="estimate"``
        (default: least squares on the first samples with the start model).
    verbose : int
        Passed to ``least_squares``.

    Returns
    -------
    HammersteinModel
        A new model; ``provenance["refinement"]`` records the criterion at the start and
        end, evaluations, the stop reason, whether the refinement was accepted (it never
        returns a model with a larger criterion than the start: then it returns the start's
        parameters and says so), the initial states and the parametrisation.

    Examples
    --------
    >>> import numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> true = HammersteinModel([[0.8]], [[0.5]], [[1.0]], [[0.0]])
    >>> u = np.random.default_rng(0).standard_normal((300, 1))
    >>> start = HammersteinModel([[0.7]], [[0.6]], [[1.0]], [[0.0]])
    >>> m = refine(start, u, true.simulate(u))
    >>> round(float(m.A[0, 0]), 8), m.provenance["refinement"]["accepted"]
    (0.8, True)
    """
    from scipy import optimize

    t_start = time.perf_counter()
    if feedback is not None:
        return _refine_configuration(
            model, u, y, dt, feedback, focus=focus, x0=x0, y_init=y_init, max_nfev=max_nfev,
            stable=stable, ddlc=ddlc, restarts=restarts, ftol=ftol, xtol=xtol, gtol=gtol,
            uncertainty=uncertainty, lags=lags, x0_start=x0_start, verbose=verbose)
    prob, theta0 = refinement_problem(model, u, y, dt, focus=focus, x0=x0, y_init=y_init,
                                      feedthrough=feedthrough, x0_start=x0_start)
    A0, _, C0, _, K0, _ = prob.unpack(theta0)
    # a stable start (radius < 1) keeps the search in the stable set, inside a bound not
    # below its own radius; only an unstable one is projected at the end instead
    rho0, rho0_p = _radius(prob, theta0)
    bound = stability_bound(rho0)
    bound_p = STABLE_RADIUS if rho0_p is None else stability_bound(rho0_p)
    prob.stable = bool(stable) and bound is not None and bound_p is not None
    if prob.stable:
        prob.bound, prob.bound_p = bound, bound_p
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 1:
        raise InputError(f"restarts must be an integer >= 1, got {restarts!r}")
    r0, _, ok = prob.evaluate(theta0)
    if not ok or not np.all(np.isfinite(r0)):
        raise InputError("the start model's free run diverges on these data: refine needs a "
                         "start whose criterion is finite")
    v0 = float(r0 @ r0 / r0.size)
    if ftol is None:
        ftol = max(0.1 / prob.n_res, 1e-10)
    theta, v = theta0.copy(), v0
    runs = []
    for _ in range(int(restarts)):
        Q = _local_basis(prob, theta) if ddlc else np.eye(prob.p)
        centre = theta.copy()
        nfree = Q.shape[1]
        prob.n_barrier = 0
        run_bound = [prob.bound, prob.bound_p]
        nfev = max_nfev if max_nfev is not None else min(400, 50 + 10 * nfree)

        def fun(beta, centre=centre, Q=Q):
            return prob.evaluate(centre + Q @ beta)[0]

        def jac(beta, centre=centre, Q=Q):
            _, J, ok = prob.evaluate(centre + Q @ beta, want_jac=True)
            if not ok:
                return np.zeros((prob.n_res, Q.shape[1]))
            return J @ Q

        res = optimize.least_squares(fun, np.zeros(nfree), jac=jac, method="trf",
                                     x_scale="jac", ftol=ftol, xtol=xtol, gtol=gtol,
                                     max_nfev=nfev, verbose=verbose)
        th = centre + Q @ res.x
        v_new = float(2.0 * res.cost / prob.n_res)
        rho, rho_p = _radius(prob, th)
        projected = False
        if stable and (rho >= 1.0 or (rho_p is not None and rho_p >= 1.0)):
            th = _project(prob, th)  # eigenvalues of A reflected inside STABLE_RADIUS
            v_new = prob.cost(th)
            projected = True
        # the bound stopped trial steps: the next run's bound is recentred halfway between
        # the best point's radius and 1 (never below the current one, always below 1)
        barrier = bool(prob.stable and prob.n_barrier > 0)
        runs.append({"nfev": int(res.nfev), "njev": int(res.njev or 0),
                     "status": int(res.status), "message": str(res.message),
                     "criterion": v_new, "n_free": int(nfree), "projected": projected,
                     "radius_bound": run_bound, "bound_rejections": int(prob.n_barrier)})
        gain = (v - v_new) / max(v, 1e-300)
        if v_new < v:
            theta, v = th, v_new
        if barrier:
            rho_b, rho_bp = _radius(prob, theta)
            prob.bound = max(prob.bound, stability_bound(rho_b))
            if rho_bp is not None:
                prob.bound_p = max(prob.bound_p, stability_bound(rho_bp))
        # another run (new local coordinates) only while it pays
        if gain < 1e-6 or (res.status != 0 and not projected and not barrier):
            break
    accepted = v < v0
    reason = runs[-1]["message"]
    if not accepted:
        # never worse than the start: the optimiser's best end point was not below it
        best = min(r["criterion"] for r in runs)
        theta, v = theta0, v0
        reason = (f"the optimiser ended {'above' if best > v0 else 'at'} the start "
                  f"(criterion {best:.6g} against {v0:.6g}); the start is returned ({reason})")
    out = prob.model_from(theta)
    rho, rho_p = _radius(prob, theta)
    A_, M_, C_, N1_, K_, x0s = prob.unpack(theta)
    rec = {
        "focus": focus,
        "criterion": "mean of squared residuals weighted per output by 1/std(y)",
        "start_criterion": v0,
        "end_criterion": v,
        "accepted": bool(accepted),
        "stop_reason": reason,
        "nfev": int(sum(r["nfev"] for r in runs)),
        "njev": int(sum(r["njev"] for r in runs)),
        "runs": runs,
        "parametrisation": prob.parametrisation,
        "local_coordinates": "ddlc" if ddlc else "full",
        "initial_state": x0,
        "x0": [x.tolist() for x in x0s],
        "skip": prob.skip,
        "n_experiments": prob.n_exp,
        "n_residuals": int(prob.n_res),
        "spectral_radius": rho,
        "predictor_spectral_radius": rho_p,
        "stable": bool(stable),
        "stability_bound": ([prob.bound, prob.bound_p if rho_p is not None else None]
                            if prob.stable else None),
        "seconds": round(time.perf_counter() - t_start, 3),
        "start_provenance_method": (model.provenance or {}).get("method"),
    }
    out.provenance = json_safe({**(model.provenance or {}), "refinement": rec})
    if uncertainty:
        out.uncertainty, cond = _uncertainty(prob, theta, out, lags)
        out.provenance["refinement"]["jacobian_condition"] = json_safe(cond)
    return out


def _uncertainty(prob, theta, model, lags):
    """Gauss-Newton covariance of the model parameters (initial states marginalised)."""
    from auvsid.kernels.covariance import gauss_newton_covariance
    from auvsid.model.uncertainty import ParameterUncertainty

    stable, prob.stable = prob.stable, False  # the optimum itself is always evaluated
    r, J, ok = prob.evaluate(theta, want_jac=True)
    prob.stable = stable
    if not ok:
        return None, None
    # conditioning of the search coordinates (docs/theory/pem.md): the full
    # parametrisation's Jacobian has n² null directions; the local coordinates remove them
    s_full = np.linalg.svd(J, compute_uv=False)
    s_loc = np.linalg.svd(J @ _local_basis(prob, theta), compute_uv=False)
    cond = {"full": float(s_full[0] / s_full[-1]) if s_full[-1] > 0 else float("inf"),
            "ddlc": float(s_loc[0] / s_loc[-1]) if s_loc[-1] > 0 else float("inf"),
            "null_directions_full": int(np.sum(s_full <= 1e-10 * s_full[0]))}
    # the weights 1/std(y_j) are fixed: the covariance of the weighted problem is θ's
    cov, info = gauss_newton_covariance(J, r, lags=lags, n_outputs=prob.l)
    pm = prob.p_m
    theta_m, names = to_theta(model, prob.parametrisation)
    return ParameterUncertainty(
        theta_m, cov[:pm, :pm], names, prob.parametrisation,
        "gauss-newton" if info["method"] == "white" else "sandwich",
        {"rank": int(info["rank"]), "n_params": int(prob.p), "lags": int(info["lags"]),
         "sigma2": float(info["sigma2"]), "dof": int(info["dof"]),
         "n_residuals": int(prob.n_res), "null_dimension": int(prob.p - info["rank"]),
         "includes_initial_states": bool(prob.estimate_x0)}), cond
