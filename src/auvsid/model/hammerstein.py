"""The Hammerstein model with nonlinear feedback (Yan et al. 2014, eq. 8).

    x(k+1) = A x(k) + M e(k),   y(k) = C x(k) + N e(k),   e(k) = [ξ(u(k)); ζ⊥(y(k))]

(docs/theory/hammerstein.md). ``M = [M1 M2]`` and ``N = [N1 N2]`` split after the
``input_basis.n_features`` columns; the last ``feedback_basis.n_features`` columns belong to
the deflated feedback basis. A linear model is the same class with no bases (e = u).

Signals are raw at the boundary: simulation, prediction and ``estimate_x0`` subtract
``u_offset`` from u and ``y_offset`` from y, work in these deviation coordinates (the bases'
ranges are in deviation units too) and add ``y_offset`` back to the outputs.

The class validates, orchestrates and stores; the math is in kernels
(:mod:`auvsid.kernels.freerun`, :mod:`auvsid.kernels.basis`) and in the free functions of
:mod:`auvsid.model.simulation`; JSON, exports and plots live in :mod:`auvsid.model.io`,
:mod:`auvsid.model.interop` and :mod:`auvsid.model.plots`.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._validation import InputError, as_vector, check_positive
from auvsid.basis import (
    FeedbackBasis,
    FourierBasis,
    RangeWarning,
    basis_from_dict,
    fourier_derivative,
    fourier_features,
)
from auvsid.kernels.basis import FeedbackArgs, deattenuate
from auvsid.kernels.freerun import Guard, hammerstein_free_run, linear_states
from auvsid.model.base import (
    DIVERGENCE_FACTOR,
    LiftedLinearPart,
    StabilityWarning,
    as_array,
    json_safe,
    signal_names,
    uncertainty_from_dict,
)
from auvsid.model.io import check_header, header
from auvsid.model.simulation import (
    estimate_x0,
    linear_response,
    observability_index,
    observer_taps,
    predict,
    separate_rank1,
    similarity,
    x0_least_squares,
)

__all__ = ["HammersteinModel"]


# ----------------------------------------------------------------------------- helpers


def _basis_jacobian(basis, x0):
    """d basis(x)/dx at one deviation point x0 (m,), shape (r, m); 0 where clipped."""
    q = basis.q
    lit = 1 if basis.seed_literal else 0
    J = np.zeros((basis.n_features, basis.n_inputs))
    for j in range(basis.n_inputs):
        if basis.lo[j] <= x0[j] <= basis.hi[j]:
            d = fourier_derivative(x0[j:j + 1][None], basis.lo[j:j + 1], basis.hi[j:j + 1],
                                   basis.harmonics, basis.kind)[0]
            J[j * q + lit:(j + 1) * q, j] = d
    return J


def _sign_by_slope(k, slope_at_centre, scale):
    """+1/-1 making the curve's slope at x_m positive; fallback: the largest coefficient > 0."""
    if abs(slope_at_centre) > 1e-8 * scale:
        return 1.0 if slope_at_centre > 0 else -1.0
    return 1.0 if k[np.argmax(np.abs(k))] > 0 else -1.0


# ----------------------------------------------------------------------------- the model


# ----------------------------------------------------------------------------- the model


class HammersteinModel(LiftedLinearPart):
    """Hammerstein model with nonlinear feedback (Yan et al. 2014, eq. 8).

    See docs/theory/hammerstein.md.

    Parameters
    ----------
    A : array_like, shape (n, n)
    M : array_like, shape (n, r_e)
        ``[M1 M2]``; r_e = r1 + r2, r1 = ``input_basis.n_features`` (or m for a linear
        model), r2 = ``feedback_basis.n_features`` (or 0).
    C : array_like, shape (l, n)
    N : array_like, shape (l, r_e)
        ``[N1 N2]``. N2 should be 0 (no algebraic loop); if it is not, simulation
        solves the fixed point y = Cx + N1ξ + N2ζ⊥(y) at every step.
    dt : float
        Sample time in seconds.
    input_basis : FourierBasis, optional
        Fitted basis ξ(u); None for a linear model (e = u - u_offset).
    feedback_basis : FeedbackBasis, optional
        Fitted (deflated) feedback basis ζ⊥(y) over all l outputs; None: no feedback.
    u_offset, y_offset : array_like, shape (m,) / (l,), optional
        Means removed from the data before identification (default 0).
    u_names, y_names : list of str, optional
    units : dict, optional
        Channel name -> unit string.
    provenance : dict, optional
        JSON-serialisable record of method, parameters, data fingerprint, choices.
    K : array_like, shape (n, l), optional
        Innovation (Kalman) gain; when given, :meth:`predict` uses the Kalman predictor.
    known_unstable : bool
        Suppress the :class:`StabilityWarning` for a model that is unstable on purpose.

    Examples
    --------
    >>> import numpy as np
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)
    >>> m.simulate(np.ones((3, 1))).ravel().tolist()
    [0.0, 1.0, 1.5]
    """

    def __init__(self, A, M, C, N, dt=1.0, input_basis=None, feedback_basis=None,
                 u_offset=None, y_offset=None, u_names=None, y_names=None, units=None,
                 provenance=None, K=None, known_unstable=False):
        A = as_array("A", A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise InputError(f"A must be square, got shape {A.shape}")
        M = as_array("M", M, (n, None))
        C = as_array("C", C, (None, n))
        l = C.shape[0]
        N = as_array("N", N, (l, M.shape[1]))
        r_e = M.shape[1]
        if input_basis is not None and not isinstance(input_basis, FourierBasis):
            raise InputError(f"input_basis must be a FourierBasis, got {type(input_basis)}")
        if feedback_basis is not None and not isinstance(feedback_basis, FeedbackBasis):
            raise InputError(f"feedback_basis must be a FeedbackBasis, got {type(feedback_basis)}")
        r2 = 0
        if feedback_basis is not None:
            if not feedback_basis.is_fitted:
                raise InputError("feedback_basis is not fitted (call fit(y) first)")
            if feedback_basis.n_inputs != l:
                raise InputError(f"feedback_basis takes {feedback_basis.n_inputs} outputs, "
                                 f"the model has {l}")
            r2 = feedback_basis.n_features
        r1 = r_e - r2
        if input_basis is not None:
            if not input_basis.is_fitted:
                raise InputError("input_basis is not fitted (call fit(u) first)")
            if input_basis.n_features != r1:
                raise InputError(f"M has {r_e} columns but the bases need "
                                 f"{input_basis.n_features} + {r2}")
            m = input_basis.n_inputs
        else:
            if r1 < 1:
                raise InputError(f"M has {r_e} columns, the feedback basis alone needs {r2}")
            m = r1
        self.A, self.M, self.C, self.N = A, M, C, N
        self.K = None if K is None else as_array("K", K, (n, l))
        self.dt = check_positive("dt", dt)
        self.input_basis = input_basis
        self.feedback_basis = feedback_basis
        self.u_offset = np.zeros(m) if u_offset is None else as_vector("u_offset", u_offset, m)
        self.y_offset = np.zeros(l) if y_offset is None else as_vector("y_offset", y_offset, l)
        self.u_names, self.y_names = signal_names(u_names, y_names, m, l)
        self.units = dict(units or {})
        self.provenance = json_safe(dict(provenance or {}))
        self.known_unstable = bool(known_unstable)
        self._r1 = r1
        if not self.is_stable and not self.known_unstable:
            warnings.warn(
                f"model is unstable: spectral radius of A is {self.spectral_radius:.6g} >= 1; "
                "its free run grows without bound (pass known_unstable=True if intended)",
                StabilityWarning,
                stacklevel=2,
            )

    # ------------------------------------------------------------------ structure
    @property
    def is_linear(self) -> bool:
        return self.input_basis is None and self.feedback_basis is None

    @property
    def has_feedback(self) -> bool:
        return self.feedback_basis is not None

    @property
    def lifted_names(self) -> list[str]:
        """Names of the columns of e(k), e.g. ``u0_cos1`` ... ``y1_sin4``."""
        names = self.input_basis.feature_names if self.input_basis is not None else list(
            self.u_names)
        if self.feedback_basis is not None:
            names = names + self.feedback_basis.feature_names
        return names

    # ------------------------------------------------------------------ signals
    def _xi(self, u):
        """ξ(u - u_offset), or u - u_offset for a linear model; (N, r1)."""
        ud = u - self.u_offset
        if self.input_basis is None:
            return ud
        return self.input_basis.transform(ud)

    def lifted_inputs(self, u, y=None):
        """The lifted e(k) = [ξ(u - u_offset); ζ⊥(y - y_offset)] from raw signals, (N, r_e).

        This is the "input" of the linear part; ``y`` (measured outputs) is required when
        the model has a feedback basis.

        Examples
        --------
        >>> import numpy as np
        >>> HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]]).lifted_inputs(np.ones((2, 1)))
        array([[1.],
               [1.]])
        """
        u = self._check_u(u)
        if self.feedback_basis is not None:
            if y is None:
                raise InputError("y is required: the model has a feedback basis")
            y = self._check_y(y, u.shape[0])
        return self._lifted(u, y)

    def deattenuate_inputs(self, noise_std) -> HammersteinModel:
        """Copy with M1 <- M1 diag(ρ), N1 <- N1 diag(ρ) for input noise std σ.

        A consistent EIV estimate converges to M1 diag(ρ)⁻¹ when the measured input carries
        Gaussian noise of std σ; this undoes it. The deflated feedback part is left as is:
        ζ⊥(ỹ) = ζ(ỹ) - T[1; ỹ] mixes attenuated and unattenuated terms, so no diagonal
        factor exists for it.

        Parameters
        ----------
        noise_std : float or array_like, shape (m,)
            Input measurement-noise std per channel (deviation units).
        """
        if self.input_basis is None:
            raise InputError("a model without input basis has no trigonometric coefficients "
                             "to de-attenuate")
        rho = self.input_basis.attenuation(noise_std)
        m = HammersteinModel.from_dict(self.to_dict())
        m.M = deattenuate(self.M, rho)  # M1 = M̂1 diag(ρ)
        m.N = deattenuate(self.N, rho)
        m.provenance = {**self.provenance, "deattenuated_input_noise_std":
                        json_safe(np.broadcast_to(np.asarray(noise_std, float),
                                                  (self.n_inputs,)).copy())}
        return m

    def _lifted(self, u, y):
        """e(k) with the measured outputs in the feedback part; (N, r_e)."""
        xi = self._xi(u)
        if self.feedback_basis is None:
            return xi
        return np.hstack([xi, self.feedback_basis.transform(y - self.y_offset)])

    def _fb_args(self) -> FeedbackArgs:
        """The feedback basis as the kernels' :class:`~auvsid.kernels.basis.FeedbackArgs`."""
        fb = self.feedback_basis
        l = self.n_outputs
        if fb is None:
            return FeedbackArgs(np.zeros(l), np.ones(l), 1, False, True, np.zeros((1, 0)))
        T = fb.T_ if fb.T_ is not None else np.zeros((1 + l, fb.n_features))
        return FeedbackArgs(fb.lo, fb.hi, fb.harmonics, fb.kind == "halfcos", fb.seed_literal,
                            np.ascontiguousarray(T), fb.kind == "poly")

    def _x0(self, x0):
        if x0 is None:
            return np.zeros(self.n_states)
        return as_vector("x0", x0, self.n_states)

    def _guard(self, limit):
        l = self.n_outputs
        fb = self.feedback_basis
        if fb is not None:
            centre, default = 0.5 * (fb.lo + fb.hi), DIVERGENCE_FACTOR * (fb.hi - fb.lo)
        else:
            centre, default = np.zeros(l), np.full(l, np.inf)
        return Guard(centre, default if limit is None else limit, 200, 1e-13)

    def _drives(self, u):
        xi = self._xi(u)
        return xi @ self.M1.T, xi @ self.N1.T

    def _free_run(self, u, x0, limit, states=True):
        """Protocol hook of :func:`auvsid.simulate`: (Y raw, X, clipped, stop)."""
        x0 = self._x0(x0)
        drive_x, drive_y = self._drives(u)
        Y, X, clipped, stop, _ = hammerstein_free_run(
            self.A, self.C, np.ascontiguousarray(self.M2), np.ascontiguousarray(self.N2), x0,
            drive_x, drive_y, self._fb_args(), self._guard(limit))
        return Y + self.y_offset, X, clipped, stop

    def step(self, x, u):
        """One step of the model from state x with raw input u: ``(x_next, y)``.

        With N2 != 0 the output solves the algebraic loop as in :func:`auvsid.simulate`.

        Parameters
        ----------
        x : array_like, shape (n,)
        u : array_like, shape (m,)

        Returns
        -------
        x_next : ndarray, shape (n,);  y : ndarray, shape (l,) raw output

        Examples
        --------
        >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
        >>> [a.tolist() for a in m.step([2.0], [1.0])]
        [[2.0], [2.0]]
        """
        x = self._x0(x)
        u = as_vector("u", u, self.n_inputs)[None]
        drive_x, drive_y = self._drives(u)
        Y, _, _, stop, x_next = hammerstein_free_run(
            self.A, self.C, np.ascontiguousarray(self.M2), np.ascontiguousarray(self.N2), x,
            drive_x, drive_y, self._fb_args(),
            self._guard(np.full(self.n_outputs, np.inf)))
        if stop >= 0:
            raise InputError("no output for this state: non-finite or no fixed point of the "
                             "algebraic loop")
        return x_next, Y[0] + self.y_offset

    def _require_no_n2(self, what):
        if np.any(self.N2 != 0):
            raise InputError(f"{what} needs N2 = 0: with feedback feedthrough the measured-"
                             "output equations have an algebraic loop")

    def observer_window(self) -> int:
        """Samples of past data :meth:`predict` needs to reconstruct the state (w)."""
        w = observability_index(self.A, self.C)
        if w is None:
            raise InputError("(A, C) is not observable: the state cannot be reconstructed "
                             "from outputs; use simulate() instead of predict()")
        return w

    def predict(self, u, y, steps=1):
        """k-step-ahead prediction ŷ(t | t - k) using the measured outputs up to t - k.

        The state at t - k + 1 comes from the measured data: with an innovation gain ``K``
        by the Kalman predictor x̂(t+1) = A x̂ + M e + K (y - C x̂ - N e) from x̂(0) = 0;
        otherwise by exact least-squares reconstruction from the last w measured samples
        (w = :meth:`observer_window`, w = 1 when C has full column rank), where the model
        is exact on noise-free data. The measured y(t - k) enters the feedback; the next
        k - 1 steps run the model with its own predicted outputs in the feedback.
        Rows with too little past data are NaN: the first w + k - 1 without ``K``, the first
        k - 1 with it.

        For C = I, N = 0 and ``steps=1`` this is ŷ(t) = A y(t-1) + M e(t-1). With ``K``
        the one-step error is the innovation, white and of least covariance, when the model
        and its gain are the data's (docs/theory/kalman.md; ``K`` from data:
        :func:`auvsid.model.kalman.estimate_kalman_gain`).

        Parameters
        ----------
        u : array_like, shape (n_samples, m)
        y : array_like, shape (n_samples, l)
        steps : int >= 1

        Returns
        -------
        ndarray, shape (n_samples, l)
            Row t holds ŷ(t | t - steps).

        Examples
        --------
        >>> import numpy as np
        >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
        >>> m.predict(np.ones((3, 1)), np.array([[0.0], [2.0], [0.0]])).ravel().tolist()
        [nan, 1.0, 2.0]
        """
        return predict(self, u, y, steps, _stacklevel=3)

    def _predict(self, u, y, steps):
        """Protocol hook of :func:`auvsid.model.predict` (validated raw arrays)."""
        self._require_no_n2("predict")
        n_samp, n, l = u.shape[0], self.n_states, self.n_outputs
        xi = self._xi(u)
        e = self._lifted(u, y)
        yd = y - self.y_offset
        S = np.full((n_samp, n), np.nan)  # S[t] = x̂(t) from data up to t-1
        if self.K is not None:
            Ak = self.A - self.K @ self.C
            Bk = np.hstack([self.M - self.K @ self.N, self.K])
            S = linear_states(Ak, Bk, np.hstack([e, yd]))
        else:
            w = self.observer_window()
            G, Q = observer_taps(self.A, self.M, self.C, self.N, w)
            xw = np.zeros((n_samp - w + 1, n)) if n_samp >= w else np.zeros((0, n))
            for i in range(w):  # x(τ) = Σ_i G_i y(τ-w+1+i) + Q_i e(τ-w+1+i), τ = w-1..N-1
                sl = slice(i, n_samp - w + 1 + i)
                xw += yd[sl] @ G[i].T + e[sl] @ Q[i].T
            # S(τ+1) = A x(τ) + M e(τ)
            S[w:] = xw[:-1] @ self.A.T + e[w - 1:-1] @ self.M.T
        out = np.full((n_samp, l), np.nan)
        if steps > n_samp:
            return out + self.y_offset
        x = S[: n_samp - steps + 1]  # x̂(t) for t = 0..N-k, predicting y(t + k - 1)
        self._propagate(x, xi, out, steps, self.feedback_basis)
        return out + self.y_offset

    def _propagate(self, x, xi, out, steps, fb):
        """Run the model ``steps`` steps from the states x (rows), own outputs in feedback."""
        n_samp = out.shape[0]
        for j in range(steps):
            sl = slice(j, n_samp - steps + 1 + j)
            yp = x @ self.C.T + xi[sl] @ self.N1.T
            if j == steps - 1:
                out[steps - 1:] = yp
                break
            x = x @ self.A.T + xi[sl] @ self.M1.T
            if fb is not None:
                ok = np.all(np.isfinite(yp), axis=1)
                z = np.full((yp.shape[0], fb.n_features), np.nan)
                if ok.any():
                    z[ok] = fb.transform(yp[ok])
                x = x + z @ self.M2.T

    def estimate_x0(self, u, y):
        """Least-squares initial state (as MATLAB ``compare`` and the DaISy benchmark protocol).

        Solves min ‖y_dev(k) - C A^k x0 - y_e(k)‖ over all samples, where y_e is the
        zero-state response to e(k) built with the *measured* outputs in the feedback part.
        Exact for models without feedback, and for models with feedback on noise-free data.

        Parameters
        ----------
        u : array_like, shape (n_samples, m)
        y : array_like, shape (n_samples, l)

        Returns
        -------
        ndarray, shape (n,)

        Examples
        --------
        >>> import numpy as np
        >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
        >>> u = np.ones((20, 1))
        >>> bool(np.allclose(m.estimate_x0(u, m.simulate(u, x0=[3.0])), [3.0]))
        True
        """
        return estimate_x0(self, u, y)

    def _estimate_x0(self, u, y):
        """Protocol hook of :func:`auvsid.model.estimate_x0` (validated raw arrays).

        With the measured outputs in the feedback the output equation is linear in x0 also
        with a feedthrough N2 (y = C x + N1 ξ + N2 ζ⊥(y_measured)).
        """
        e = self._lifted(u, y)
        ye = linear_response(self.A, self.M, self.C, self.N, np.zeros(self.n_states), e)
        return x0_least_squares(self.A, self.C, (y - self.y_offset) - ye)

    # ------------------------------------------------------------------ curves
    def _curves(self, basis, Theta, n_grid, feedback, x_ref=None):
        out = []
        q = basis.q
        lit = 1 if basis.seed_literal else 0
        for j in range(basis.n_inputs):
            cols = slice(j * q + lit, (j + 1) * q)  # the constant column is not identifiable
            direction, k, sv = separate_rank1(Theta[:, cols])  # rank-1 SVD (Bai 1998)
            lo, hi = basis.lo[j:j + 1], basis.hi[j:j + 1]
            grid = np.linspace(lo[0], hi[0], n_grid)[:, None]
            phi = fourier_features(grid, lo, hi, basis.harmonics, basis.kind)
            dphi = fourier_derivative(np.array([[0.5 * (lo[0] + hi[0])]]), lo, hi,
                                      basis.harmonics, basis.kind)[0]
            scale = float(np.abs(fourier_derivative(grid, lo, hi, basis.harmonics,
                                                    basis.kind)).max())
            if feedback:
                # linear part of g is absorbed into A: show the nonlinear part, i.e. the
                # curve minus its least-squares affine fit on the grid
                reg = np.column_stack([np.ones(n_grid), grid[:, 0]])
                proj = reg @ np.linalg.lstsq(reg, phi, rcond=None)[0]
                phi = phi - proj
                sign = 1.0 if k[np.argmax(np.abs(k))] > 0 else -1.0
            else:
                means = basis.means_[cols] if basis.means_ is not None else 0.0
                phi = phi - means  # Φ_c, the centred basis
                sign = _sign_by_slope(k, float(dphi @ k), scale)
            k = sign * k
            direction = sign * direction
            xoff = (self.y_offset if feedback else self.u_offset)[j]
            if x_ref is not None:
                # gain normalisation ŝ(x_ref) - ŝ(x_m) = x_ref - x_m, direction inverse
                xm = 0.5 * (lo[0] + hi[0])
                xr = x_ref[j] - xoff
                pts = fourier_features(np.array([[xr], [xm]]), lo, hi, basis.harmonics,
                                       basis.kind)
                ds = float((pts[0] - pts[1]) @ k)
                if not lo[0] <= xr <= hi[0] or xr == xm:
                    raise InputError(f"x_ref[{j}] = {x_ref[j]!r} must lie in the range of "
                                     f"channel {j} and differ from its centre {xm + xoff!r}")
                if abs(ds) < 1e-12 * max(np.abs(k).max(), 1e-300):
                    raise InputError(f"the curve of channel {j} is flat between x_ref and the "
                                     "centre: gain normalisation is undefined there")
                gain = (xr - xm) / ds
                k = gain * k
                direction = direction / gain
            names = self.y_names if feedback else self.u_names
            drange = None
            if basis.data_lo_ is not None and basis.data_hi_ is not None:
                drange = (float(basis.data_lo_[j] + xoff), float(basis.data_hi_[j] + xoff))
            out.append({
                "name": names[j],
                "data_range": drange,
                "x": grid[:, 0] + xoff,
                "curve": phi @ k,
                "coefficients": k,
                "direction": direction,
                "singular_values": sv,
                "sigma_ratio": float(sv[1] / sv[0]) if sv.size > 1 and sv[0] > 0 else 0.0,
            })
        return out

    def nonlinearities(self, n_grid=200, x_ref=None):
        """Separated static curves f_j and g_j (rank-1 SVD, Bai 1998; docs/theory/hammerstein.md).

        For every input channel j, Θ_j = [M1; N1](:, cols_j) is split by its rank-1 SVD:
        direction σ1 a1 (the column j of [B1; D1], first n entries B1, last l entries D1),
        shape k = b1 normalised to ‖k‖ = 1 with the sign making the slope at the range
        centre positive; the curve is kᵀ Φ_c(x) with the centred basis Φ_c. The ratio
        σ2/σ1 tests the assumed rank-1 structure (≪ 1 supports it). Feedback channels are
        treated the same way on [M2; N2]; since the linear part of g is absorbed into A
        (the deflation), their curves are shown with the least-squares affine part on the grid
        removed, and the sign makes the largest coefficient positive. Curves are identified
        up to scale (and feedback curves up to an affine term).

        Parameters
        ----------
        n_grid : int
            Grid points over each channel's range.
        x_ref : array_like, shape (m,), optional
            Raw reference inputs for the gain normalisation instead of ‖k‖ = 1:
            ŝ_j(x_ref) - ŝ_j(x_m) = x_ref - x_m (the direction is scaled inversely, so
            direction·kᵀ still equals Θ_j).

        Returns
        -------
        dict
            ``{"inputs": [...], "feedback": [...]}``; each entry a dict with ``name``,
            ``x`` (n_grid,) in raw units, ``curve`` (n_grid,), ``coefficients`` (q0,),
            ``data_range`` (lo, hi) of the fitting data in raw units (or None; outside it the
            curve is not supported by data, and the periodic basis returns to its end value),
            ``direction`` (n + l,), ``singular_values``, ``sigma_ratio``. Lists are empty
            for the parts the model does not have.

        Examples
        --------
        >>> import numpy as np
        >>> from auvsid.basis import FourierBasis
        >>> b = FourierBasis.from_data(np.linspace(-1, 1, 50)[:, None], 2)
        >>> m = HammersteinModel([[0.5]], [[0.0, 1.0, 0.0, 0.0]], [[1.0]], np.zeros((1, 4)),
        ...                      input_basis=b)
        >>> c = m.nonlinearities(5)["inputs"][0]
        >>> c["coefficients"].tolist(), round(c["sigma_ratio"], 12)
        ([0.0, 1.0, 0.0, 0.0], 0.0)
        """
        if isinstance(n_grid, bool) or not isinstance(n_grid, (int, np.integer)) or n_grid < 2:
            raise InputError(f"n_grid must be an integer >= 2, got {n_grid!r}")
        res = {"inputs": [], "feedback": []}
        if x_ref is not None:
            if self.input_basis is None:
                raise InputError("x_ref needs an input basis (a linear model has no curves)")
            x_ref = as_vector("x_ref", x_ref, self.n_inputs)
        if self.input_basis is not None:
            res["inputs"] = self._curves(self.input_basis, np.vstack([self.M1, self.N1]),
                                         int(n_grid), feedback=False, x_ref=x_ref)
        if self.feedback_basis is not None:
            res["feedback"] = self._curves(self.feedback_basis, np.vstack([self.M2, self.N2]),
                                           int(n_grid), feedback=True)
        return res

    # ------------------------------------------------------------------ transforms
    def similarity_transform(self, S) -> HammersteinModel:
        """The same input-output model in state coordinates x' = S⁻¹ x."""
        S = as_array("S", S, (self.n_states, self.n_states))
        if np.linalg.cond(S) > 1e12:
            raise InputError("S must be invertible (condition number > 1e12)")
        A, M, C, K = similarity(self.A, self.M, self.C, S, self.K)
        d = self.to_dict()
        m = HammersteinModel.from_dict(d)
        m.A, m.M, m.C, m.K = A, M, C, K
        return m

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        """Plain-JSON description led by ``format_version``; round-trips exactly."""
        d = {
            **header("HammersteinModel"),
            "dt": self.dt,
            "A": self.A.tolist(),
            "M": self.M.tolist(),
            "C": self.C.tolist(),
            "N": self.N.tolist(),
            "K": None if self.K is None else self.K.tolist(),
            "input_basis": None if self.input_basis is None else self.input_basis.to_dict(),
            "feedback_basis": (None if self.feedback_basis is None
                               else self.feedback_basis.to_dict()),
            "u_offset": self.u_offset.tolist(),
            "y_offset": self.y_offset.tolist(),
            "u_names": list(self.u_names),
            "y_names": list(self.y_names),
            "units": dict(self.units),
            "provenance": json_safe(self.provenance),  # also safe after direct mutation
            "known_unstable": self.known_unstable,
        }
        if self.uncertainty is not None:  # written only when known
            d["uncertainty"] = self.uncertainty.to_dict()
        return d

    @classmethod
    def from_dict(cls, d) -> HammersteinModel:
        """Inverse of :meth:`to_dict`; reads every format version (:mod:`auvsid.model.io`)."""
        d = check_header(d, "HammersteinModel")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", StabilityWarning)
                m = cls(
                    d["A"], d["M"], d["C"], d["N"], dt=d["dt"],
                    input_basis=basis_from_dict(d.get("input_basis")),
                    feedback_basis=basis_from_dict(d.get("feedback_basis")),
                    u_offset=d.get("u_offset"), y_offset=d.get("y_offset"),
                    u_names=d.get("u_names"), y_names=d.get("y_names"),
                    units=d.get("units"), provenance=d.get("provenance"), K=d.get("K"),
                    known_unstable=True,
                )
        except KeyError as exc:
            raise InputError(f"model description lacks the key {exc.args[0]!r}") from None
        m.known_unstable = bool(d.get("known_unstable", False))
        m.uncertainty = uncertainty_from_dict(d)
        if not m.is_stable and not m.known_unstable:
            warnings.warn(f"loaded model is unstable (spectral radius "
                          f"{m.spectral_radius:.6g})", StabilityWarning, stacklevel=2)
        return m

    def input_jacobian(self, u0):
        """dξ/du at the raw input u0, shape (r1, m) (identity for a linear model).

        Zero in a channel clipped at the range ends (the basis is held there).
        """
        u0 = as_vector("u0", u0, self.n_inputs) - self.u_offset
        ib = self.input_basis
        if ib is None:
            return np.eye(self.n_inputs)
        return _basis_jacobian(ib, u0)

    def feedback_jacobian(self, y0):
        """dζ⊥/dy at the raw output y0, shape (r2, l): blockdiag(dζ_j/dy_j) - T[1:]ᵀ."""
        y0 = as_vector("y0", y0, self.n_outputs) - self.y_offset
        fb = self.feedback_basis
        if fb is None:
            return np.zeros((0, self.n_outputs))
        J = _basis_jacobian(fb, y0)
        if not fb.seed_literal:
            inside = (y0 >= fb.lo) & (y0 <= fb.hi)  # d clip(y)/dy
            J = J - fb.T_[1:].T * inside[None, :]
        return J

    def operating_point(self, u0):
        """Equilibrium (x*, y*) of the model for the constant raw input u0.

        Solves x = A x + M1 ξ(u0) + M2 ζ⊥(C x + N1 ξ(u0)) (N2 = 0) by ``scipy.optimize.root``
        from the equilibrium of the model without feedback; closed form without feedback.

        Returns
        -------
        x_star : ndarray, shape (n,);  y_star : ndarray, shape (l,) raw outputs
        """
        from scipy import optimize

        self._require_no_n2("operating_point")
        u0 = as_vector("u0", u0, self.n_inputs)
        xi = self._xi(u0[None])[0]
        n = self.n_states
        try:
            x_lin = np.linalg.solve(np.eye(n) - self.A, self.M1 @ xi)
        except np.linalg.LinAlgError:
            raise InputError("I - A is singular (eigenvalue 1): no unique equilibrium") from None
        if self.feedback_basis is None:
            return x_lin, self.C @ x_lin + self.N1 @ xi + self.y_offset
        fb = self.feedback_basis

        def resid(x):
            yd = self.C @ x + self.N1 @ xi
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RangeWarning)
                z = fb.transform(yd[None])[0]
            return self.A @ x + self.M1 @ xi + self.M2 @ z - x

        sol = optimize.root(resid, x_lin, method="hybr", tol=1e-13)
        if not sol.success or np.abs(resid(sol.x)).max() > 1e-9 * (1 + np.abs(sol.x).max()):
            raise InputError(f"no equilibrium found for u0 = {u0.tolist()} ({sol.message})")
        x = sol.x
        return x, self.C @ x + self.N1 @ xi + self.y_offset

    def linearize(self, u0, y0=None):
        """Linearisation (A_l, B_l, C_l, D_l) in the physical inputs around an operating point.

        With J_u = dξ/du(u0), J_y = dζ⊥/dy(y0) and N2 = 0, the small-signal model of
        Yan et al. 2014, eq. 8, is δx+ = (A + M2 J_y C) δx + (M1 J_u + M2 J_y N1 J_u) δu,
        δy = C δx + N1 J_u δu, with δu = u - u0, δy = y - y0, δx = x - x*.

        Parameters
        ----------
        u0 : array_like, shape (m,)
            Raw operating input.
        y0 : array_like, shape (l,), optional
            Raw operating output; default: the equilibrium for u0 (:meth:`operating_point`).

        Returns
        -------
        tuple of ndarray
            ``(A_l (n, n), B_l (n, m), C_l (l, n), D_l (l, m))``.

        Examples
        --------
        >>> import numpy as np
        >>> m = HammersteinModel([[0.5]], [[2.0]], [[1.0]], [[0.0]])
        >>> [a.item() for a in m.linearize([0.3])]
        [0.5, 2.0, 1.0, 0.0]
        """
        self._require_no_n2("linearize")
        u0 = as_vector("u0", u0, self.n_inputs)
        if y0 is None:
            _, y0 = self.operating_point(u0)
        Ju = self.input_jacobian(u0)
        Jy = self.feedback_jacobian(y0)
        A = self.A + self.M2 @ Jy @ self.C
        B = self.M1 @ Ju + self.M2 @ Jy @ self.N1 @ Ju
        return A, B, self.C.copy(), self.N1 @ Ju

    def __repr__(self):
        kind = "linear" if self.is_linear else "Hammerstein" + (
            " with feedback" if self.has_feedback else "")
        return (f"HammersteinModel({kind}, n={self.n_states}, m={self.n_inputs}, "
                f"l={self.n_outputs}, r_e={self.n_lifted}, dt={self.dt:g})")
