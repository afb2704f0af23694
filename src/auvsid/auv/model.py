"""``AUVLiftedModel``: the AUV-aware lifted model, a sibling of the Hammerstein model.

Structurally it is the Hammerstein model with nonlinear feedback (Yan et al. 2014, eq. 8)
with N = 0 and C = I on the layout's l body velocities (docs/theory/auv-model.md; REMUS 100:
all six):

    y(k+1) = A y(k) + Mx ξ(ũ(k)) + Mf ζ(y(k), ũ(k), φ̂(k), θ̂(k)) + b,

with the known command lags ũ (m states), the kinematic attitude (φ̂, θ̂) integrated from the
model's own rates (2 states), and the feedback nonlinearity extended to g(y, ũ, φ, θ).
``M = [Mx Mf]`` splits after ``n_xi`` columns (M1 = Mx, M2 = Mf).  State coordinates are the
raw outputs (no offsets; the record starts at rest, so rest is y = 0).

Both models implement the protocol :class:`auvsid.model.Model` and share the linear-part
helpers of :class:`auvsid.model.LiftedLinearPart` (eigenvalues, exports, files); neither
subclasses the other. The free run (:func:`free_run`) is one numba kernel calling the same
row kernels as the identification (:mod:`auvsid.auv.lifting`, :mod:`auvsid.auv.attitude`).
:func:`auvsid.model.load_model` reads both model types.
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError, as_matrix, as_vector, check_positive
from auvsid.auv.attitude import (
    SUBSTEPS,
    Kinematics,
    attitude_step,
    euler_attitude,
    fit_start_attitude,
    leak_factor,
)
from auvsid.auv.lifting import (
    AUVLifting,
    LiftingArrays,
    command_lags,
    lag_coefficients,
    rate,
    xi_of,
    zeta_of,
)
from auvsid.kernels.freerun import Guard
from auvsid.model.base import (
    DIVERGENCE_FACTOR,
    LiftedLinearPart,
    as_array,
    json_safe,
    signal_names,
    uncertainty_from_dict,
)
from auvsid.model.io import (
    check_header,
    header,
    load_model,
    model_from_dict,
    model_types,
    register_model_type,
)
from auvsid.model.simulation import separate_rank1

__all__ = [
    "AUVLiftedModel",
    "free_run",
    "load_model",
    "model_from_dict",
    "model_types",
    "register_model_type",
]

# ---------------------------------------------------------------------- kernels
@njit(inline="always")
def _zeta(x, phi, theta, ut, L, z):
    zeta_of(x, phi, theta, ut, L, z)


@njit(inline="always")
def _attitude(phi, theta, prev, x, kin, L):
    """(φ̂, θ̂) one step on from the rates of ``prev`` and ``x`` (positions ``L.ip``,
    ``L.iq``, ``L.ir``; 0 where absent), held in their ranges."""
    phi, theta = attitude_step(phi, theta, rate(prev, L.ip), rate(prev, L.iq),
                               rate(prev, L.ir), rate(x, L.ip), rate(x, L.iq), rate(x, L.ir),
                               kin.dt, kin.substeps, kin.leak, kin.midpoint)
    ia = L.ia
    return min(max(phi, L.lo[ia]), L.hi[ia]), min(max(theta, L.lo[ia + 1]), L.hi[ia + 1])


@njit
def _held_attitude(rates, kin, lo, hi, ia, phi0, theta0, out):
    """(φ̂, θ̂) integrated from (φ0, θ0) on the rates (N, 3), held in their ranges (indices
    ``ia``, ``ia + 1``) after each step, as :func:`free_run` integrates them; ``out`` (N, 2)
    is filled."""
    phi, theta = phi0, theta0
    out[0, 0], out[0, 1] = phi, theta
    for k in range(1, rates.shape[0]):
        phi, theta = attitude_step(phi, theta, rates[k - 1, 0], rates[k - 1, 1],
                                   rates[k - 1, 2], rates[k, 0], rates[k, 1], rates[k, 2],
                                   kin.dt, kin.substeps, kin.leak, kin.midpoint)
        phi, theta = min(max(phi, lo[ia]), hi[ia]), min(max(theta, lo[ia + 1]), hi[ia + 1])
        out[k, 0], out[k, 1] = phi, theta


@njit
def free_run(A, C, y_off, Mf, z_off, drive, ut, za, kin, x0, att0, guard, Y, ATT):
    """Free run of a model on the AUV lifting; returns the first diverged sample (−1: none).

    y(k) = C x(k) + y_off,  x(k+1) = A x(k) + drive(k) + Mf (ζ(k) − z_off), drive = Mx ξ + b
    precomputed (ξ does not depend on the output). The lifted model has C = I and zero
    offsets; a linear model identified on the lifted regressors (:mod:`auvsid.auv.subspace`)
    has its own C and offsets. (φ̂, θ̂) advanced from the simulated rates of samples k−1 and k and
    held inside their identification ranges (a roll integral that drifts past its range no
    longer feels the clipped restoring term and would run away); ζ(k) from the clipped
    simulated output (docs/theory/auv-model.md).
    Divergence guard (``guard``, a :class:`~auvsid.kernels.freerun.Guard`): a non-finite
    output or |y − centre| > limit stops the run, the remaining rows are NaN. ``za`` is the
    lifting's :class:`~auvsid.auv.lifting.LiftingArrays`, ``kin`` a
    :class:`~auvsid.auv.attitude.Kinematics`; Y (N, l) and ATT (N, 2) are filled.
    """
    n = drive.shape[0]
    ns = A.shape[0]
    l = C.shape[0]
    nz = Mf.shape[1]
    x = x0.copy()
    y = np.empty(l)
    phi, theta = att0[0], att0[1]
    z = np.empty(nz)
    for k in range(n):
        for i in range(l):
            s = y_off[i]
            for j in range(ns):
                s += C[i, j] * x[j]
            y[i] = s
        bad = False
        for i in range(l):
            if not np.isfinite(y[i]) or abs(y[i] - guard.centre[i]) > guard.limit[i]:
                bad = True
        if bad:
            for kk in range(k, n):
                for i in range(l):
                    Y[kk, i] = np.nan
                ATT[kk, 0] = np.nan
                ATT[kk, 1] = np.nan
            return k
        if k > 0:  # kinematics on the model's own rates, held in their ranges
            phi, theta = _attitude(phi, theta, Y[k - 1], y, kin, za)
        for i in range(l):
            Y[k, i] = y[i]
        ATT[k, 0] = phi
        ATT[k, 1] = theta
        _zeta(y, phi, theta, ut[k], za, z)
        xn = drive[k].copy()
        for i in range(ns):
            for j in range(ns):
                xn[i] += A[i, j] * x[j]
            for j in range(nz):
                xn[i] += Mf[i, j] * (z[j] - z_off[j])
        x = xn
    return -1


@njit
def _predict_steps(A, Mf, drive, ut, Ymeas, ATTmeas, za, kin, steps, out):
    """k-step prediction: from the measured y(t−k) and attitude, run the model k steps."""
    n = drive.shape[0]
    l = A.shape[0]
    nz = Mf.shape[1]
    z = np.empty(nz)
    for t0 in range(n - steps):
        x = Ymeas[t0].copy()
        phi, theta = ATTmeas[t0, 0], ATTmeas[t0, 1]
        prev = x.copy()
        ok = True
        for j in range(steps):
            k = t0 + j
            if j > 0:
                phi, theta = _attitude(phi, theta, prev, x, kin, za)
            for i in range(l):
                if not np.isfinite(x[i]):
                    ok = False
            if not ok:
                break
            _zeta(x, phi, theta, ut[k], za, z)
            xn = drive[k].copy()
            for i in range(l):
                for jj in range(l):
                    xn[i] += A[i, jj] * x[jj]
                for jj in range(nz):
                    xn[i] += Mf[i, jj] * z[jj]
            prev = x
            x = xn
        for i in range(l):
            out[t0 + steps, i] = x[i] if ok else np.nan


@njit
def _xi_series(ut, L, X):
    for k in range(ut.shape[0]):
        xi_of(ut[k], L, X[k])


# ---------------------------------------------------------------------- the model
class AUVLiftedModel(LiftedLinearPart):
    """The AUV-aware lifted Hammerstein model (docs/theory/auv-model.md).

    Parameters
    ----------
    A : array_like, shape (l, l)
        Linear part on the raw outputs (C = I); l outputs of the lifting's layout
        (:class:`~auvsid.auv.layout.VehicleLayout`, REMUS 100: 6).
    M : array_like, shape (l, n_xi + n_zeta)
        ``[Mx Mf]`` on the standardised features ξ and ζ.
    b : array_like, shape (l,)
        Intercept of the regression (rest at the origin is y = 0 only approximately).
    lifting : AUVLifting
        The fitted lifting (ranges, deflation, standardisation, options, layout).
    dt : float
        Sample time (s); the command lags and the kinematics use it.
    u_names, y_names : list of str, optional
        Default ``["n_cmd", "delta_r", "delta_s"]`` and ``["u", "v", "w", "p", "q", "r"]``
        (the layout's command and output names).
    units, provenance : dict, optional

    Notes
    -----
    ``A`` may have |λ| slightly above 1 while the free run is stable: the bounded u²·trig
    features carry the surge damping.  Stability is therefore judged on the free run
    (the divergence guard), and the model is flagged ``known_unstable`` when ρ(A) ≥ 1.

    Examples
    --------
    >>> from auvsid.auv import AUVLifted
    >>> from auvsid.experiments.records import remus_record
    >>> rec = remus_record(seed=0, duration=120.0)
    >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
    >>> m.simulate(rec.u).shape, m.M1.shape, m.M2.shape
    ((1200, 6), (6, 27), (6, 43))
    """

    def __init__(self, A, M, b, lifting, dt, u_names=None, y_names=None, units=None,
                 provenance=None):
        if not isinstance(lifting, AUVLifting) or not lifting.is_fitted:
            raise InputError("lifting must be a fitted AUVLifting")
        sp = lifting.spec
        lay = sp.layout
        m, l = lay.n_in, lay.n_out
        r_e = sp.n_xi + sp.n_zeta
        A = as_array("A", A, (l, l))
        M = as_array("M", M, (l, r_e))
        if not np.all(np.isfinite(A)) or not np.all(np.isfinite(M)):
            raise InputError("A and M must be finite")
        self.A, self.M = A, M
        self.C, self.N = np.eye(l), np.zeros((l, r_e))
        self.K = None
        self.dt = check_positive("dt", dt)
        self.b = as_vector("b", b, l)
        self.lifting = lifting
        self._r1 = sp.n_xi
        self.u_offset = np.zeros(m)
        self.y_offset = np.zeros(l)
        self.u_names, self.y_names = signal_names(u_names or list(lay.command_names),
                                                  y_names or list(lay.outputs), m, l)
        self.units = dict(units or lay.default_units())
        self.provenance = json_safe(dict(provenance or {}))
        self.known_unstable = self.spectral_radius >= 1.0  # judged on the free run instead

    # ------------------------------------------------------------------ structure
    @property
    def spec(self):
        """The :class:`~auvsid.auv.lifting.LiftingSpec` (every option of the model)."""
        return self.lifting.spec

    @property
    def is_linear(self) -> bool:
        return False

    @property
    def has_feedback(self) -> bool:
        return True

    @property
    def lifted_names(self) -> list[str]:
        xi, zeta = self.lifting.feature_names()
        return xi + zeta

    # ------------------------------------------------------------------ signals
    @property
    def layout(self):
        """The :class:`~auvsid.auv.layout.VehicleLayout` of the model's commands and outputs."""
        return self.lifting.spec.layout

    def lagged_commands(self, u):
        """ũ: the commands (relative to the layout's rest) through the model's actuator lags
        (docs/theory/auv-model.md), (N, m)."""
        return command_lags(self.layout.centre(self._check_u(u)), self.dt, self.spec.lags)

    def attitude(self, y):
        """(φ̂, θ̂) reconstructed from the rates of y by the Euler kinematics, (N, 2) (zero
        for a layout without the rates p, q, r)."""
        y = as_matrix("y", y, self.layout.n_out)
        return euler_attitude(self.layout.rates(y), self.dt, self.spec.roll_leak,
                              midpoint=self._midpoint)

    @property
    def _midpoint(self) -> bool:
        return self.spec.kinematics == "midpoint"

    def _drive(self, ut):
        X = np.empty((ut.shape[0], self.spec.n_xi))
        _xi_series(np.ascontiguousarray(ut), self.lifting.arrays(), X)
        return X @ self.M1.T + self.b

    def _zargs(self) -> LiftingArrays:
        return self.lifting.arrays()

    def _kinematics(self) -> Kinematics:
        return Kinematics.of(float(self.dt), self.spec.roll_leak, self._midpoint)

    def lifted_inputs(self, u, y=None):
        """e(k) = [ξ(ũ(k)); ζ(y(k), ũ(k), φ̂(k), θ̂(k))] from measured signals, (N, r_e).

        The attitude is reconstructed from the measured rates.

        Examples
        --------
        >>> from auvsid.auv import AUVLifted
        >>> from auvsid.experiments.records import remus_record
        >>> rec = remus_record(seed=0, duration=120.0)
        >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
        >>> m.lifted_inputs(rec.u, rec.y).shape
        (1200, 70)
        """
        u = self._check_u(u)
        if y is None:
            raise InputError("y is required: the model has a feedback basis")
        y = self._check_y(y, u.shape[0])
        X, Z = self.lifting.features(self.lagged_commands(u), y, self.attitude(y))
        return np.hstack([X, Z])

    def simulate(self, u, x0=None, *, y_init=None, return_states=False, divergence_limit=None,
                 attitude0=None, lag0=None):
        """Free run from rest (or from measured outputs), the attitude integrated from the
        model's rates.

        Parameters
        ----------
        u : array_like, shape (n_samples, m)
            Commands of the layout ([n_cmd, δr_cmd, δs_cmd] for REMUS 100; the lags start at
            ``lag0``, default rest: 0, or the layout's neutral commands).
        x0 : array_like, shape (l,), optional
            Initial outputs (default 0, rest).
        y_init : array_like, shape (n_init, l), optional
            Measured outputs over the first n_init samples of u, for a log that does not
            start at rest: the state is the measured y(0) (:meth:`estimate_x0`) and the
            lagged commands start settled at the first command, ũ(0) = u(0); the attitude
            starts at the angle estimated on the window (:meth:`estimate_attitude0`, 0 for a
            window that starts at rest), unless ``attitude0`` is given. Not together with
            ``x0``.
        return_states : bool
            Also return the states (N, l + m + 2): [y (l), ũ (m), φ̂, θ̂] (REMUS 100: 11),
            ũ relative to the layout's rest.
        divergence_limit : float or array_like (l,), optional
            Guard |y − centre| > limit (default 5 (hi − lo) of each output's range).
        attitude0 : array_like, shape (2,), optional
            Initial (φ̂, θ̂), default 0 (the estimate on the window with ``y_init``).
        lag0 : array_like, shape (m,), optional
            Initial lagged commands ũ(0), in the commands' units (default rest; u(0) with
            ``y_init``); a channel without a lag ignores it.

        Returns
        -------
        ndarray, shape (n_samples, l)
            NaN from the first diverged sample on (with a :class:`DivergenceWarning`).

        Examples
        --------
        >>> from auvsid.auv import AUVLifted
        >>> from auvsid.experiments.records import remus_record
        >>> rec = remus_record(seed=0, duration=120.0)
        >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
        >>> y_sim = m.simulate(rec.u)
        >>> y_sim[0].tolist()   # from rest
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        >>> part = rec[600:]                       # a record that starts under way
        >>> y_meas = m.simulate(part.u, y_init=part.y[:50])
        >>> bool(np.allclose(y_meas[0], part.y[0]))
        True
        """
        from auvsid.model.simulation import simulate

        r = simulate(self, u, x0, y_init=y_init, divergence_limit=divergence_limit,
                     attitude0=attitude0, lag0=lag0, states=return_states, _stacklevel=3)
        return (r.y, r.x) if return_states else r.y

    def _start_options(self, u_init, y_init):
        """Start values of a run from measured data beyond x0: ũ(0) = u(0), settled lags,
        and the start attitude estimated on the window (:meth:`estimate_attitude0`)."""
        return {"lag0": u_init[0].copy(), "attitude0": self.estimate_attitude0(u_init, y_init)}

    def estimate_attitude0(self, u, y):
        """Start attitude (φ0, θ0) of a measured window, in rad, shape (2,).

        The attitude is not among the outputs, and a log that starts under way starts at
        an angle the rates do not tell; the restoring forces act through it (Fossen 2011,
        §4.1).  (φ0, θ0) minimises the model's one-step prediction error on the restoring
        equations v, w, p, q over the window, each output divided by its identification
        range, with the attitude integrated from that start as the free run integrates it
        (held in the model's attitude ranges) and the lags settled at the first command
        (:func:`auvsid.auv.attitude.fit_start_attitude`), inside those ranges.  A window
        that starts at rest (:func:`auvsid.auv.fit.starts_at_rest`), a model without the
        attitude block, or a window of fewer than 3 samples gives 0, as in the
        identification (a window at rest is estimated too when the model was fitted on
        experiments all under way, whose angles are relative to the first one's start).

        Parameters
        ----------
        u : array_like, shape (n_init, m)
            Commands over the window.
        y : array_like, shape (n_init, l)
            Measured outputs over the window.

        Returns
        -------
        ndarray, shape (2,)
        """
        from auvsid.auv.fit import starts_at_rest

        u = self._check_u(u)
        y = self._check_y(y, u.shape[0])
        # a window at rest starts level, unless the model's angles are relative to an
        # experiment that was not at rest (fitted on experiments all under way)
        absolute = self.provenance.get("start_attitude", {}).get("reference_at_rest", True)
        if not self.spec.attitude or y.shape[0] < 3 or (
                absolute and starts_at_rest(y, layout=self.layout)):
            return np.zeros(2)
        L = self.lifting
        lay = self.layout
        ut = self._lagged(u, u[0].copy())
        cols = list(lay.restoring_outputs)
        m, ia = lay.n_in, lay.n_in + lay.n_out
        span = (L.hi_[m:ia] - L.lo_[m:ia])[cols]
        rates = np.ascontiguousarray(lay.rates(y))

        kin = self._kinematics()

        def residual(phi0, theta0):
            att = np.empty((y.shape[0], 2))
            _held_attitude(rates, kin, L.lo_, L.hi_, ia, phi0, theta0, att)  # as the free run
            X, Z = L.features(ut, y, att)
            pred = (y[:-1] @ self.A.T + X[:-1] @ self.M1.T + Z[:-1] @ self.M2.T
                    + self.b)  # one step: y(k+1) = A y + Mx ξ + Mf ζ + b
            return ((y[1:, cols] - pred[:, cols]) / span).ravel()

        return fit_start_attitude(residual, L.lo_[ia:ia + 2], L.hi_[ia:ia + 2])

    def _lagged(self, u, lag0):
        """ũ from ũ(0) = lag0: the lag filter's zero-state response plus a^k ũ(0) (both
        relative to the layout's rest)."""
        lay = self.layout
        ut = command_lags(lay.centre(u), self.dt, self.spec.lags)
        if lag0 is None:
            return ut
        lag0 = lay.centre(lag0)
        a = lag_coefficients(self.dt, self.spec.lags, lay.n_in)
        lagged = ~np.isnan(a)
        k = np.arange(u.shape[0])[:, None]
        free = np.where(lagged, np.where(lagged, a, 0.0) ** k, 0.0)  # ũ(k) ← a^k ũ(0)
        return ut + free * np.where(lagged, lag0, 0.0)

    def _free_run(self, u, x0, limit, states=True, attitude0=None, lag0=None):
        """Protocol hook of :func:`auvsid.simulate`: (Y, states (N, l + m + 2), None, stop)."""
        lay = self.layout
        m, ia = lay.n_in, lay.n_in + lay.n_out
        x0 = np.zeros(lay.n_out) if x0 is None else x0
        a0 = np.zeros(2) if attitude0 is None else as_vector("attitude0", attitude0, 2)
        ut = self._lagged(u, None if lag0 is None else as_vector("lag0", lag0, m))
        L = self.lifting
        centre = 0.5 * (L.lo_[m:ia] + L.hi_[m:ia])
        if limit is None:
            limit = DIVERGENCE_FACTOR * (L.hi_[m:ia] - L.lo_[m:ia])
        n = u.shape[0]
        Y, ATT = np.empty((n, lay.n_out)), np.empty((n, 2))
        stop = free_run(self.A, self.C, self.y_offset, np.ascontiguousarray(self.M2),
                        np.zeros(self.M2.shape[1]), self._drive(ut),
                        np.ascontiguousarray(ut), self._zargs(), self._kinematics(), x0, a0,
                        Guard(centre, limit), Y, ATT)
        return Y, (np.hstack([Y, ut, ATT]) if states else None), None, stop

    def step(self, x, u):
        """One step of the model: state x = [y (l), ũ (m), φ̂, θ̂] (l + m + 2,; REMUS 100:
        11), ũ relative to the layout's rest, raw command u (m,).

        Returns ``(x_next, y)``; a loop of steps from x = 0 reproduces :meth:`simulate`
        (its returned states) to rounding.

        Examples
        --------
        >>> from auvsid.auv import AUVLifted
        >>> from auvsid.experiments.records import remus_record
        >>> rec = remus_record(seed=0, duration=120.0)
        >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
        >>> x1, y0 = m.step(np.zeros(11), rec.u[0])
        >>> x1.shape, y0.tolist()
        ((11,), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        """
        lay = self.layout
        m, l = lay.n_in, lay.n_out
        ia = m + l
        x = as_vector("x", x, ia + 2)
        u = lay.centre(as_vector("u", u, m))
        a = lag_coefficients(self.dt, self.spec.lags, m)
        free = np.isnan(a)
        ut = np.where(free, u, x[l:ia])  # a channel without lag passes u(k) through
        L = self.lifting
        y = x[:l].copy()
        za = self._zargs()
        xi = np.empty(self.spec.n_xi)
        xi_of(ut, za, xi)
        z = np.empty(self.spec.n_zeta)
        _zeta(y, x[ia], x[ia + 1], ut, za, z)
        y_next = self.A @ y + self.M1 @ xi + self.b + self.M2 @ z
        ut_next = np.where(free, u, a * x[l:ia] + (1.0 - a) * u)  # ũ(k+1) = a ũ + (1 − a) u
        r0, r1 = lay.rates(y[None])[0], lay.rates(y_next[None])[0]
        phi, theta = attitude_step(x[ia], x[ia + 1], r0[0], r0[1], r0[2], r1[0], r1[1], r1[2],
                                   self.dt, SUBSTEPS,
                                   leak_factor(self.dt, self.spec.roll_leak), self._midpoint)
        phi = min(max(phi, L.lo_[ia]), L.hi_[ia])  # attitude state held in its range
        theta = min(max(theta, L.lo_[ia + 1]), L.hi_[ia + 1])
        return np.concatenate([y_next, ut_next, [phi, theta]]), y

    def predict(self, u, y, steps=1):
        """k-step-ahead prediction ŷ(t | t − k) from the measured y(t − k) and attitude.

        Row t holds ŷ(t | t − steps); the first ``steps`` rows are NaN.  For steps = 1 this
        is the regression's one-step prediction A y + Mx ξ + Mf ζ + b.

        Examples
        --------
        >>> from auvsid.auv import AUVLifted
        >>> from auvsid.experiments.records import remus_record
        >>> rec = remus_record(seed=0, duration=120.0)
        >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
        >>> y10 = m.predict(rec.u, rec.y, steps=10)
        >>> bool(np.isnan(y10[:10]).all() and np.isfinite(y10[10:]).all())
        True
        """
        from auvsid.model.simulation import predict

        return predict(self, u, y, steps, _stacklevel=3)

    def _predict(self, u, y, steps):
        """Protocol hook of :func:`auvsid.model.predict` (validated raw arrays)."""
        ut = command_lags(self.layout.centre(u), self.dt, self.spec.lags)
        att = self.attitude(y)
        out = np.full((u.shape[0], self.layout.n_out), np.nan)
        _predict_steps(self.A, np.ascontiguousarray(self.M2), self._drive(ut),
                       np.ascontiguousarray(ut), np.ascontiguousarray(y), att, self._zargs(),
                       self._kinematics(), int(steps), out)
        return out

    def estimate_x0(self, u, y):
        """The state is the measured output: x0 = y(0) (C = I), shape (l,).

        (The lagged commands and the attitude are not part of x0: a run from measured data,
        ``simulate(u, y_init=...)``, starts the lags at the first command.)
        """
        from auvsid.model.simulation import estimate_x0

        return estimate_x0(self, u, y)

    def _estimate_x0(self, u, y):
        return y[0].copy()

    # ------------------------------------------------------------------ curves
    def nonlinearities(self, n_grid=200, x_ref=None):
        """Static curves of the lifted model, separated by rank-1 SVD (Bai 1998).

        ``inputs``: f_j(ũ_j) = Mx[:, cols_j] [ũ_j, trig(ũ_j)] (standardised columns);
        ``feedback``: the deflated trig curve of each output (its affine part is in A);
        ``scheduled``: the fin curves u_ref² f(δ̃) at the mean surge speed u_ref of the
        identification range; ``attitude``: the restoring response to θ (φ = 0) and to φ
        (θ = 0).  Each entry has ``name``, ``x``, ``curve`` (scalar shape, unit-norm
        coefficients), ``response`` (n_grid, 6) (the full contribution to y(k+1)),
        ``direction``, ``singular_values``, ``sigma_ratio`` and ``data_range``.

        Examples
        --------
        >>> from auvsid.auv import AUVLifted
        >>> from auvsid.experiments.records import remus_record
        >>> rec = remus_record(seed=0, duration=120.0)
        >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
        >>> sorted(m.nonlinearities(50))
        ['attitude', 'feedback', 'inputs', 'scheduled']
        """
        if isinstance(n_grid, bool) or not isinstance(n_grid, (int, np.integer)) or n_grid < 2:
            raise InputError(f"n_grid must be an integer >= 2, got {n_grid!r}")
        if x_ref is not None:
            raise InputError("x_ref gain normalisation is not defined for AUVLiftedModel")
        L, sp = self.lifting, self.spec
        lo, hi = L.lo_, L.hi_
        res = {"inputs": [], "feedback": [], "scheduled": [], "attitude": []}

        def entry(name, grid, Phi, W, drange):
            resp = Phi @ W.T
            direction, k, sv = separate_rank1(W)
            shape = Phi @ k
            return {"name": name, "x": grid, "curve": shape, "response": resp,
                    "coefficients": k, "direction": direction, "singular_values": sv,
                    "sigma_ratio": float(sv[1] / sv[0]) if sv.size > 1 and sv[0] > 0 else 0.0,
                    "data_range": drange}

        def dr(j):
            w = hi[j] - lo[j]
            m = sp.margin / (1 + 2 * sp.margin)
            return (float(lo[j] + m * w), float(hi[j] - m * w))

        lay = sp.layout
        m, l = lay.n_in, lay.n_out
        ia = m + l
        base_u = 0.5 * (lo[:m] + hi[:m])
        base_y = np.zeros(l)
        iu = lay.index("u")
        uref = 0.5 * (lo[m + iu] + hi[m + iu]) if iu >= 0 else 0.0
        thr_col = {t: m + 2 * m * sp.hu + k for k, t in enumerate(lay.thrusters)}
        for j in range(m):  # inputs: the ξ columns of channel j, others held at mid-range
            grid = np.linspace(lo[j], hi[j], n_grid)
            ut = np.tile(base_u, (n_grid, 1))
            ut[:, j] = grid
            X, Z = L.features(ut, np.tile(base_y, (n_grid, 1)), np.zeros((n_grid, 2)))
            cols = [j] + list(range(m + 2 * sp.hu * j, m + 2 * sp.hu * (j + 1)))
            if lay.thrust_features and j in thr_col:
                cols.append(thr_col[j])  # ñ|ñ|
            res["inputs"].append(entry(self.u_names[j], grid, X[:, cols],
                                       self.M1[:, cols], dr(j)))
        for i in range(l) if sp.hy else []:
            grid = np.linspace(lo[m + i], hi[m + i], n_grid)
            y = np.tile(base_y, (n_grid, 1))
            y[:, i] = grid
            ut = np.tile(base_u, (n_grid, 1))
            _, Z = L.features(ut, y, np.zeros((n_grid, 2)))
            cols = list(range(2 * sp.hy * i, 2 * sp.hy * (i + 1)))
            res["feedback"].append(entry(self.y_names[i], grid, Z[:, cols], self.M2[:, cols],
                                         dr(m + i)))
        if sp.sched and lay.fins:
            c0 = 2 * l * sp.hy
            nf = len(lay.fins)
            for k, j in enumerate(lay.fins):
                name = self.u_names[j]
                grid = np.linspace(lo[j], hi[j], n_grid)
                ut = np.tile(base_u, (n_grid, 1))
                ut[:, j] = grid
                y = np.tile(base_y, (n_grid, 1))
                y[:, iu] = uref
                _, Z = L.features(ut, y, np.zeros((n_grid, 2)))
                k0 = c0 + nf + 2 * sp.hs * k
                cols = [c0 + k] + list(range(k0, k0 + 2 * sp.hs))
                res["scheduled"].append(entry(f"u_ref^2*{name} (u_ref={uref:.3g})", grid,
                                              Z[:, cols], self.M2[:, cols], dr(j)))
        if sp.attitude:
            a0 = sp.n_part1
            cols = list(range(a0, a0 + 5))
            for j, name in ((1, "theta"), (0, "phi")):
                grid = np.linspace(lo[ia + j], hi[ia + j], n_grid)
                att = np.zeros((n_grid, 2))
                att[:, j] = grid
                _, Z = L.features(np.tile(base_u, (n_grid, 1)), np.tile(base_y, (n_grid, 1)),
                                  att)
                res["attitude"].append(entry(name, grid, Z[:, cols], self.M2[:, cols],
                                             dr(ia + j)))
        return res

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        """Plain-JSON description (``type: AUVLiftedModel``) recording every option."""
        d = {
            **header("AUVLiftedModel"),
            "dt": self.dt,
            "A": self.A.tolist(),
            "M": self.M.tolist(),
            "b": self.b.tolist(),
            "lifting": self.lifting.to_dict(),
            "u_names": list(self.u_names),
            "y_names": list(self.y_names),
            "units": dict(self.units),
            "provenance": json_safe(self.provenance),
        }
        if self.uncertainty is not None:  # written only when known
            d["uncertainty"] = self.uncertainty.to_dict()
        return d

    @classmethod
    def from_dict(cls, d) -> AUVLiftedModel:
        """Inverse of :meth:`to_dict`; reads every format version (:mod:`auvsid.model.io`)."""
        d = check_header(d, "AUVLiftedModel")
        try:
            m = cls(d["A"], d["M"], d["b"], AUVLifting.from_dict(d["lifting"]),
                    check_positive("dt", d["dt"]), u_names=d.get("u_names"),
                    y_names=d.get("y_names"), units=d.get("units"),
                    provenance=d.get("provenance"))
        except KeyError as exc:
            raise InputError(f"model description lacks the key {exc.args[0]!r}") from None
        m.uncertainty = uncertainty_from_dict(d)
        return m

    def __repr__(self):
        return (f"AUVLiftedModel({self.spec.label()}, r_e={self.n_lifted}, dt={self.dt:g})")


register_model_type("AUVLiftedModel", AUVLiftedModel)
