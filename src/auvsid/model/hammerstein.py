"""The identified model: a Hammerstein system with nonlinear feedback (seed eq. 8).

    x(k+1) = A x(k) + M e(k),   y(k) = C x(k) + N e(k),   e(k) = [ξ(u(k)); ζ⊥(y(k))]

(``algorithms.md`` §1.3, §9). ``M = [M1 M2]`` and ``N = [N1 N2]`` split after the
``input_basis.n_features`` columns; the last ``feedback_basis.n_features`` columns belong to
the feedback basis. A linear model is the same class with no bases (e = u).

Signals are raw at the boundary: ``simulate``/``predict``/``estimate_x0`` subtract
``u_offset`` from u and ``y_offset`` from y, work in these deviation coordinates (the bases'
ranges are in deviation units too) and add ``y_offset`` back to the outputs.

The math is in small pure functions (:func:`closed_loop`, :func:`observer_taps`,
:func:`separate_rank1`, :func:`similarity`); the class validates, orchestrates and stores.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError, as_matrix, as_vector, check_positive
from auvsid.basis import (
    FeedbackBasis,
    FourierBasis,
    RangeWarning,
    basis_from_dict,
    fourier_derivative,
    fourier_features,
)

__all__ = [
    "SCHEMA_VERSION",
    "model_from_dict",
    "model_types",
    "register_model_type",
    "DivergenceWarning",
    "HammersteinModel",
    "StabilityWarning",
    "closed_loop",
    "linear_response",
    "load_model",
    "observability",
    "observability_index",
    "observer_taps",
    "separate_rank1",
    "similarity",
    "x0_least_squares",
]

#: Version of the JSON layout written by :meth:`HammersteinModel.to_dict`.
SCHEMA_VERSION = 1
#: Free-run divergence guard: |y - centre| > DIVERGENCE_FACTOR * (hi - lo) stops (§10.3 step 7).
DIVERGENCE_FACTOR = 5.0


class StabilityWarning(UserWarning):
    """The model's A has an eigenvalue on or outside the unit circle."""


class DivergenceWarning(UserWarning):
    """A free run left the model's domain and was stopped (``algorithms.md`` §10.3 step 7)."""


# ----------------------------------------------------------------------------- kernels


@njit
def _feedback_row(y, lo, hi, harmonics, halfcos, literal, T, out):
    """ζ⊥ of one output vector (clipped, deflated) into ``out`` (§9, §1.4d)."""
    l = y.shape[0]
    q = 2 * harmonics + (1 if literal else 0)
    yc = np.empty(l)
    for j in range(l):
        v = y[j]
        if v < lo[j]:
            v = lo[j]
        elif v > hi[j]:
            v = hi[j]
        yc[j] = v
        c0 = j * q
        if literal:
            out[c0] = 1.0
            c0 += 1
        if halfcos:
            base = np.pi * (v - lo[j]) / (hi[j] - lo[j])
            for k in range(1, 2 * harmonics + 1):
                out[c0 + k - 1] = np.cos(k * base)
        else:
            xm = 0.5 * (hi[j] + lo[j])
            xd = 0.5 * (hi[j] - lo[j])
            base = np.pi * (v - xm) / xd  # θ_1, algorithms.md §1.2
            for k in range(1, harmonics + 1):
                out[c0 + 2 * (k - 1)] = np.cos(k * base)
                out[c0 + 2 * (k - 1) + 1] = np.sin(k * base)
    if not literal:
        r = out.shape[0]
        for c in range(r):  # ζ⊥ = ζ - T0 - yᵀ T1, algorithms.md §9
            acc = T[0, c]
            for j in range(l):
                acc += yc[j] * T[j + 1, c]
            out[c] -= acc


@njit
def closed_loop(A, C, M2, N2, x0, drive_x, drive_y, lo, hi, harmonics, halfcos, literal, T,
                centre, limit, max_iter, tol):
    """Free run of seed eq. 8 with the feedback loop closed by the model's own output.

    x(k+1) = A x(k) + drive_x(k) + M2 ζ⊥(y(k)),  y(k) = C x(k) + drive_y(k) + N2 ζ⊥(y(k)),
    where drive_x = ξ(u) M1ᵀ and drive_y = ξ(u) N1ᵀ are precomputed. With N2 = 0 (the
    default structure, §1.4c) there is no algebraic loop; otherwise y(k) is found by
    fixed-point iteration (a contraction when ‖N2‖ Lip(ζ) < 1, §1.4c).

    Parameters
    ----------
    A (n, n), C (l, n), M2 (n, r2), N2 (l, r2), x0 (n,)
    drive_x : (N, n);  drive_y : (N, l)
    lo, hi : (l,) feedback ranges;  harmonics : int;  halfcos, literal : bool
    T : (1 + l, r2) deflation matrix (ignored when ``literal``)
    centre, limit : (l,) divergence guard |y - centre| > limit (§10.3 step 7)
    max_iter, tol : fixed-point iteration controls (used only when N2 != 0)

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
    n_samp = drive_x.shape[0]
    n = A.shape[0]
    l = C.shape[0]
    r2 = M2.shape[1]
    has_n2 = False
    for i in range(N2.shape[0]):
        for c in range(N2.shape[1]):
            if N2[i, c] != 0.0:
                has_n2 = True
    Y = np.full((n_samp, l), np.nan)
    X = np.full((n_samp, n), np.nan)
    clipped = np.zeros(l, dtype=np.int64)
    z = np.zeros(r2)
    x = x0.copy()
    stop = -1
    for k in range(n_samp):
        y = C @ x + drive_y[k]
        if r2 > 0:
            _feedback_row(y, lo, hi, harmonics, halfcos, literal, T, z)
            if has_n2:  # algebraic loop y = Cx + N1ξ + N2 ζ(y), §1.4c
                ok = False
                ylin = y.copy()
                for _ in range(max_iter):
                    ynew = ylin + N2 @ z
                    d = 0.0
                    s = 0.0
                    for j in range(l):
                        d = max(d, abs(ynew[j] - y[j]))
                        s = max(s, abs(ynew[j]))
                    y = ynew
                    _feedback_row(y, lo, hi, harmonics, halfcos, literal, T, z)
                    if d <= tol * (1.0 + s):
                        ok = True
                        break
                if not ok:
                    stop = k
                    break
        bad = False
        for j in range(l):
            if not np.isfinite(y[j]) or abs(y[j] - centre[j]) > limit[j]:
                bad = True
        if bad:
            stop = k
            break
        if r2 > 0:
            for j in range(l):
                if y[j] < lo[j] or y[j] > hi[j]:
                    clipped[j] += 1
        Y[k] = y
        X[k] = x
        x = A @ x + drive_x[k]
        if r2 > 0:
            x = x + M2 @ z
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
    z2 = np.zeros((l, 0))
    empty = np.zeros(0)
    Y, _, _, _ = closed_loop(
        A, C, np.zeros((A.shape[0], 0)), z2, x0, e @ B.T, e @ D.T, empty, empty, 1,
        False, True, np.zeros((1, 0)), np.zeros(l), np.full(l, np.inf), 1, 0.0,
    )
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
    """Rank-1 separation of one block Θ_j = [M1; N1](:, cols_j) (``algorithms.md`` §1.5 A).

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


# ----------------------------------------------------------------------------- helpers


def _array(name, x, shape):
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array ({exc})") from None
    if a.ndim == 1 and len(shape) == 2 and shape[1] == 1:
        a = a[:, None]
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape,
                                                                              strict=True)):
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or inf")
    return a


def _jsonable(obj, where="provenance"):
    """Convert numpy scalars/arrays in ``obj`` to plain JSON types, or raise InputError."""
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if np.isfinite(v) else str(v)  # JSON has no NaN/inf: "nan", "inf", "-inf"
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist(), where)
    if isinstance(obj, dict):
        return {str(k): _jsonable(v, where) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, where) for v in obj]
    raise InputError(f"{where} must hold only JSON types (numbers, strings, lists, dicts), "
                     f"got {type(obj).__name__}")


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
    """+1/-1 so that the curve's slope at x_m is positive (§1.5), fallback: largest coef > 0."""
    if abs(slope_at_centre) > 1e-8 * scale:
        return 1.0 if slope_at_centre > 0 else -1.0
    return 1.0 if k[np.argmax(np.abs(k))] > 0 else -1.0


# ----------------------------------------------------------------------------- the model


class HammersteinModel:
    """Hammerstein model with nonlinear feedback, seed eq. 8 (``algorithms.md`` §1.3, §9).

    Parameters
    ----------
    A : array_like, shape (n, n)
    M : array_like, shape (n, r_e)
        ``[M1 M2]``; r_e = r1 + r2, r1 = ``input_basis.n_features`` (or m for a linear
        model), r2 = ``feedback_basis.n_features`` (or 0).
    C : array_like, shape (l, n)
    N : array_like, shape (l, r_e)
        ``[N1 N2]``. N2 should be 0 (no algebraic loop, §1.4c); if it is not, simulation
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
        A = _array("A", A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise InputError(f"A must be square, got shape {A.shape}")
        M = _array("M", M, (n, None))
        C = _array("C", C, (None, n))
        l = C.shape[0]
        N = _array("N", N, (l, M.shape[1]))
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
        self.K = None if K is None else _array("K", K, (n, l))
        self.dt = check_positive("dt", dt)
        self.input_basis = input_basis
        self.feedback_basis = feedback_basis
        self.u_offset = np.zeros(m) if u_offset is None else as_vector("u_offset", u_offset, m)
        self.y_offset = np.zeros(l) if y_offset is None else as_vector("y_offset", y_offset, l)
        self.u_names = [f"u{j}" for j in range(m)] if u_names is None else [str(s) for s in
                                                                            u_names]
        self.y_names = [f"y{j}" for j in range(l)] if y_names is None else [str(s) for s in
                                                                            y_names]
        if len(self.u_names) != m or len(self.y_names) != l:
            raise InputError(f"u_names/y_names must have {m}/{l} entries, got "
                             f"{len(self.u_names)}/{len(self.y_names)}")
        self.units = dict(units or {})
        self.provenance = _jsonable(dict(provenance or {}))
        self.known_unstable = bool(known_unstable)
        self._r1 = r1
        if not self.is_stable and not self.known_unstable:
            warnings.warn(
                f"model is unstable: spectral radius of A is {self.spectral_radius:.6g} >= 1; "
                "its free run grows without bound (pass known_unstable=True if intended)",
                StabilityWarning,
                stacklevel=2,
            )

    # ------------------------------------------------------------------ shape info
    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.u_offset.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @property
    def n_lifted(self) -> int:
        """r_e = dim e(k)."""
        return self.M.shape[1]

    @property
    def is_linear(self) -> bool:
        return self.input_basis is None and self.feedback_basis is None

    @property
    def has_feedback(self) -> bool:
        return self.feedback_basis is not None

    @property
    def M1(self):
        return self.M[:, : self._r1]

    @property
    def M2(self):
        return self.M[:, self._r1:]

    @property
    def N1(self):
        return self.N[:, : self._r1]

    @property
    def N2(self):
        return self.N[:, self._r1:]

    @property
    def lifted_names(self) -> list[str]:
        """Names of the columns of e(k), e.g. ``u0_cos1`` ... ``y1_sin4``."""
        names = self.input_basis.feature_names if self.input_basis is not None else list(
            self.u_names)
        if self.feedback_basis is not None:
            names = names + self.feedback_basis.feature_names
        return names

    def eigenvalues(self):
        """Eigenvalues of A, shape (n,), sorted by decreasing modulus."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A)))) if self.n_states else 0.0

    @property
    def is_stable(self) -> bool:
        """All eigenvalues of A strictly inside the unit circle."""
        return self.spectral_radius < 1.0

    # ------------------------------------------------------------------ signals
    def _check_u(self, u):
        return as_matrix("u", u, self.n_inputs, allow_1d=self.n_inputs == 1)

    def _check_y(self, y, n_rows):
        y = as_matrix("y", y, self.n_outputs, allow_1d=self.n_outputs == 1)
        if y.shape[0] != n_rows:
            raise InputError(f"u and y must have the same number of samples, got {n_rows} "
                             f"and {y.shape[0]}")
        return y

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
        """Copy with M1 <- M1 diag(ρ), N1 <- N1 diag(ρ) for input noise std σ (§1.4e).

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
        m.M = self.M.copy()
        m.N = self.N.copy()
        m.M[:, : self._r1] *= rho  # M1 = M̂1 diag(ρ), algorithms.md §1.4e
        m.N[:, : self._r1] *= rho
        m.provenance = {**self.provenance, "deattenuated_input_noise_std":
                        _jsonable(np.broadcast_to(np.asarray(noise_std, float),
                                                  (self.n_inputs,)).copy())}
        return m

    def _lifted(self, u, y):
        """e(k) with the measured outputs in the feedback part; (N, r_e)."""
        xi = self._xi(u)
        if self.feedback_basis is None:
            return xi
        return np.hstack([xi, self.feedback_basis.transform(y - self.y_offset)])

    def _fb_args(self):
        fb = self.feedback_basis
        l = self.n_outputs
        if fb is None:
            return (np.zeros(l), np.ones(l), 1, False, True, np.zeros((1, 0)))
        T = fb.T_ if fb.T_ is not None else np.zeros((1 + l, fb.n_features))
        return (fb.lo, fb.hi, fb.harmonics, fb.kind == "halfcos", fb.seed_literal, T)

    def _x0(self, x0):
        if x0 is None:
            return np.zeros(self.n_states)
        return as_vector("x0", x0, self.n_states)

    def simulate(self, u, x0=None, *, return_states=False, divergence_limit=None):
        """Free run (N, l) with the feedback loop closed by the model's own output.

        Divergence guard (``algorithms.md`` §10.3 step 7): the run stops at the first step
        where an output is not finite or leaves ``|y - centre| > limit`` (default
        5 (hi - lo) of the feedback range; no finite limit for a model without feedback).
        The rows from that step on are NaN and a :class:`DivergenceWarning` names the step,
        so a diverged run can never pass for a fit. Outputs clipped to the feedback range
        give one :class:`RangeWarning`.

        Parameters
        ----------
        u : array_like, shape (n_samples, m)
            Raw inputs.
        x0 : array_like, shape (n,), optional
            Initial state (default 0: the model's rest at the offsets).
        return_states : bool
            Also return the states x(k), shape (n_samples, n).
        divergence_limit : float or array_like, shape (l,), optional
            Override the guard (deviation units).

        Returns
        -------
        ndarray, shape (n_samples, l)
            Raw outputs (``y_offset`` added); with ``return_states``, ``(y, x)``.

        Examples
        --------
        >>> import numpy as np
        >>> m = HammersteinModel([[0.9]], [[0.1]], [[1.0]], [[0.0]])
        >>> float(m.simulate(np.ones((200, 1)))[-1, 0].round(6))
        1.0
        """
        u = self._check_u(u)
        x0 = self._x0(x0)
        xi = self._xi(u)
        lo, hi, harm, halfcos, literal, T = self._fb_args()
        l = self.n_outputs
        if self.feedback_basis is not None:
            centre = 0.5 * (lo + hi)
            limit = DIVERGENCE_FACTOR * (hi - lo)
        else:
            centre = np.zeros(l)
            limit = np.full(l, np.inf)
        if divergence_limit is not None:
            limit = np.broadcast_to(np.asarray(divergence_limit, dtype=float), (l,)).copy()
            if np.any(~(limit > 0)):
                raise InputError(f"divergence_limit must be > 0, got {divergence_limit!r}")
        Y, X, clipped, stop = closed_loop(
            self.A, self.C, np.ascontiguousarray(self.M2), np.ascontiguousarray(self.N2), x0,
            xi @ self.M1.T, xi @ self.N1.T, lo, hi, harm, halfcos, literal,
            np.ascontiguousarray(T), centre, limit, 200, 1e-13,
        )
        if stop >= 0:
            warnings.warn(
                f"free run diverged at sample {stop} of {u.shape[0]} (output non-finite, "
                "beyond the divergence limit, or no fixed point of the algebraic loop); "
                "samples from there on are NaN",
                DivergenceWarning,
                stacklevel=2,
            )
        if clipped.any():
            frac = clipped / max(u.shape[0], 1)
            warnings.warn(
                "simulated outputs left the feedback range and were clipped in the basis: "
                + ", ".join(f"{self.y_names[j]} ({100 * frac[j]:.2g} %)"
                            for j in np.flatnonzero(clipped)),
                RangeWarning,
                stacklevel=2,
            )
        Y = Y + self.y_offset
        return (Y, X) if return_states else Y

    def _require_no_n2(self, what):
        if np.any(self.N2 != 0):
            raise InputError(f"{what} needs N2 = 0: with feedback feedthrough the measured-"
                             "output equations have an algebraic loop (algorithms.md §1.4c)")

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

        For C = I, N = 0 and ``steps=1`` this is ŷ(t) = A y(t-1) + M e(t-1).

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
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise InputError(f"steps must be an integer >= 1, got {steps!r}")
        steps = int(steps)
        u = self._check_u(u)
        y = self._check_y(y, u.shape[0])
        self._require_no_n2("predict")
        n_samp, n, l = u.shape[0], self.n_states, self.n_outputs
        xi = self._xi(u)
        e = self._lifted(u, y)
        yd = y - self.y_offset
        S = np.full((n_samp, n), np.nan)  # S[t] = x̂(t) from data up to t-1
        if self.K is not None:
            Ak = self.A - self.K @ self.C
            Bk = np.hstack([self.M - self.K @ self.N, self.K])
            S = self._states(Ak, Bk, np.hstack([e, yd]))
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
        fb = self.feedback_basis
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RangeWarning)
            self._propagate(x, xi, out, steps, fb)
        if any(issubclass(rec.category, RangeWarning) for rec in caught):
            warnings.warn("predicted outputs left the feedback range and were clipped in the "
                          "basis (algorithms.md §1.4d)", RangeWarning, stacklevel=2)
        for rec in caught:
            if not issubclass(rec.category, RangeWarning):
                warnings.warn(rec.message, rec.category, stacklevel=2)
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

    def _states(self, A, B, drive, x0=None):
        """States of x(k+1) = A x + B d(k) from x0 (default 0); shape (N, n)."""
        n = A.shape[0]
        x0 = np.zeros(n) if x0 is None else x0
        _, X, _, _ = closed_loop(
            A, np.zeros((0, n)), np.zeros((n, 0)), np.zeros((0, 0)), x0, drive @ B.T,
            np.zeros((drive.shape[0], 0)), np.zeros(0), np.zeros(0), 1, False, True,
            np.zeros((1, 0)), np.zeros(0), np.zeros(0), 1, 0.0,
        )
        return X

    def estimate_x0(self, u, y):
        """Least-squares initial state (DaISy protocol, ``peers.md`` §3; MATLAB ``compare``).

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
        u = self._check_u(u)
        y = self._check_y(y, u.shape[0])
        self._require_no_n2("estimate_x0")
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
            direction, k, sv = separate_rank1(Theta[:, cols])  # §1.5 case A
            lo, hi = basis.lo[j:j + 1], basis.hi[j:j + 1]
            grid = np.linspace(lo[0], hi[0], n_grid)[:, None]
            phi = fourier_features(grid, lo, hi, basis.harmonics, basis.kind)
            dphi = fourier_derivative(np.array([[0.5 * (lo[0] + hi[0])]]), lo, hi,
                                      basis.harmonics, basis.kind)[0]
            scale = float(np.abs(fourier_derivative(grid, lo, hi, basis.harmonics,
                                                    basis.kind)).max())
            if feedback:
                # linear part of g is absorbed into A (§9): show the nonlinear part, i.e. the
                # curve minus its least-squares affine fit on the grid
                reg = np.column_stack([np.ones(n_grid), grid[:, 0]])
                proj = reg @ np.linalg.lstsq(reg, phi, rcond=None)[0]
                phi = phi - proj
                sign = 1.0 if k[np.argmax(np.abs(k))] > 0 else -1.0
            else:
                means = basis.means_[cols] if basis.means_ is not None else 0.0
                phi = phi - means  # Φ_c, the centred basis (§1.5)
                sign = _sign_by_slope(k, float(dphi @ k), scale)
            k = sign * k
            direction = sign * direction
            xoff = (self.y_offset if feedback else self.u_offset)[j]
            if x_ref is not None:
                # gain normalisation ŝ(x_ref) - ŝ(x_m) = x_ref - x_m (§1.5), direction inverse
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
        """Separated static curves f_j and g_j (``algorithms.md`` §1.5, case A).

        For every input channel j, Θ_j = [M1; N1](:, cols_j) is split by its rank-1 SVD:
        direction σ1 a1 (the column j of [B1; D1], first n entries B1, last l entries D1),
        shape k = b1 normalised to ‖k‖ = 1 with the sign making the slope at the range
        centre positive; the curve is kᵀ Φ_c(x) with the centred basis Φ_c. The ratio
        σ2/σ1 tests the assumed rank-1 structure (≪ 1 supports it). Feedback channels are
        treated the same way on [M2; N2]; since the linear part of g is absorbed into A
        (§9), their curves are shown with the least-squares affine part on the grid
        removed, and the sign makes the largest coefficient positive. Curves are identified
        up to scale (and feedback curves up to an affine term).

        Parameters
        ----------
        n_grid : int
            Grid points over each channel's range.
        x_ref : array_like, shape (m,), optional
            Raw reference inputs for the gain normalisation of §1.5 instead of ‖k‖ = 1:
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

    def plot_nonlinearities(self, ax=None, n_grid=200):
        """Plot the separated curves of :meth:`nonlinearities` (Agg-safe, no pyplot).

        Parameters
        ----------
        ax : sequence of matplotlib Axes, optional
            One per curve (inputs first); a new Figure is made when omitted.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        cur = self.nonlinearities(n_grid)
        items = [("f", c) for c in cur["inputs"]] + [("g", c) for c in cur["feedback"]]
        if not items:
            raise InputError("a linear model has no nonlinearities to plot")
        if ax is None:
            fig = Figure(figsize=(3.2 * len(items), 2.8), layout="constrained")
            axes = fig.subplots(1, len(items), squeeze=False)[0]
        else:
            axes = np.atleast_1d(ax)
            if len(axes) != len(items):
                raise InputError(f"ax must hold {len(items)} axes, got {len(axes)}")
            fig = axes[0].figure
        for a, (kind, c) in zip(axes, items, strict=True):
            a.plot(c["x"], c["curve"])
            if c["data_range"] is not None:  # shade where the fit saw no data
                a.axvspan(c["x"][0], c["data_range"][0], color="0.85", lw=0)
                a.axvspan(c["data_range"][1], c["x"][-1], color="0.85", lw=0)
            a.set_title(f"{kind}: {c['name']}  (σ2/σ1 = {c['sigma_ratio']:.2g})")
            a.set_xlabel(c["name"] + (f" [{self.units[c['name']]}]"
                                      if c["name"] in self.units else ""))
            a.grid(True, alpha=0.3)
        return fig

    # ------------------------------------------------------------------ transforms
    def similarity_transform(self, S) -> HammersteinModel:
        """The same input-output model in state coordinates x' = S⁻¹ x."""
        S = _array("S", S, (self.n_states, self.n_states))
        if np.linalg.cond(S) > 1e12:
            raise InputError("S must be invertible (condition number > 1e12)")
        A, M, C, K = similarity(self.A, self.M, self.C, S, self.K)
        d = self.to_dict()
        m = HammersteinModel.from_dict(d)
        m.A, m.M, m.C, m.K = A, M, C, K
        return m

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        """Plain-JSON description with ``schema_version``; round-trips exactly."""
        from auvsid import __version__

        return {
            "schema_version": SCHEMA_VERSION,
            "type": "HammersteinModel",
            "library_version": __version__,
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
            "provenance": _jsonable(self.provenance),  # also safe after direct mutation
            "known_unstable": self.known_unstable,
        }

    @classmethod
    def from_dict(cls, d) -> HammersteinModel:
        """Inverse of :meth:`to_dict`; rejects unknown schema versions."""
        if not isinstance(d, dict) or d.get("type") != "HammersteinModel":
            raise InputError("not a HammersteinModel description (missing type)")
        ver = d.get("schema_version")
        if not isinstance(ver, int) or ver < 1 or ver > SCHEMA_VERSION:
            raise InputError(f"unsupported schema_version {ver!r} (this library reads "
                             f"1..{SCHEMA_VERSION})")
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
        if not m.is_stable and not m.known_unstable:
            warnings.warn(f"loaded model is unstable (spectral radius "
                          f"{m.spectral_radius:.6g})", StabilityWarning, stacklevel=2)
        return m

    def save(self, path):
        """Write the model as JSON (``ecosystem.md`` §2.1); read back with :func:`load_model`."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1, allow_nan=False))

    def input_jacobian(self, u0):
        """dξ/du at the raw input u0, shape (r1, m) (identity for a linear model).

        Zero in a channel clipped at the range ends (the basis is held there, §1.4d).
        """
        u0 = as_vector("u0", u0, self.n_inputs) - self.u_offset
        ib = self.input_basis
        if ib is None:
            return np.eye(self.n_inputs)
        return _basis_jacobian(ib, u0)

    def feedback_jacobian(self, y0):
        """dζ⊥/dy at the raw output y0, shape (r2, l): blockdiag(dζ_j/dy_j) - T[1:]ᵀ (§9)."""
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
        seed eq. 8 is δx+ = (A + M2 J_y C) δx + (M1 J_u + M2 J_y N1 J_u) δu,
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

    def to_scipy(self, linearize_at=None):
        """Linear part as ``scipy.signal.StateSpace(A, M, C, N, dt=dt)`` (inputs: e(k)).

        For a Hammerstein model this drops the static nonlinearities and the feedback loop
        (the input is the lifted e(k), :attr:`lifted_names`) and warns so. With
        ``linearize_at=u0`` it returns instead the small-signal model in the physical
        inputs around the equilibrium for u0 (:meth:`linearize`; δu, δy deviations).

        Examples
        --------
        >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)
        >>> m.to_scipy().dt
        0.1
        """
        from scipy import signal

        if linearize_at is not None:
            return signal.StateSpace(*self.linearize(linearize_at), dt=self.dt)
        self._warn_linear_part("to_scipy")
        return signal.StateSpace(self.A, self.M, self.C, self.N, dt=self.dt)

    def _warn_linear_part(self, what):
        if not self.is_linear:
            warnings.warn(
                f"{what}: exporting the linear part only; its inputs are the lifted signals "
                "e(k) = [ξ(u); ζ⊥(y)] (names in lifted_names), the static nonlinearities and "
                "the feedback loop are not part of the exported system",
                UserWarning,
                stacklevel=3,
            )

    def to_control(self, linearize_at=None):
        """Linear part as a python-control ``StateSpace`` with named signals (discrete, dt).

        python-control is optional (``pip install control``) and never stored in the
        model. For a Hammerstein model the inputs are the lifted e(k) and a warning says so;
        ``linearize_at=u0`` gives the small-signal model in the physical inputs instead
        (:meth:`linearize`).
        """
        try:
            import control
        except ImportError:
            raise ImportError("to_control() needs python-control: pip install control") from None
        states = [f"x{i}" for i in range(self.n_states)]
        if linearize_at is not None:
            return control.ss(*self.linearize(linearize_at), self.dt, inputs=list(self.u_names),
                              outputs=list(self.y_names), states=states)
        self._warn_linear_part("to_control")
        return control.ss(self.A, self.M, self.C, self.N, self.dt, inputs=self.lifted_names,
                          outputs=list(self.y_names), states=states)

    def to_mat(self, path):
        """MATLAB v5 file: A, B (= M), C, D (= N), Ts, InputName, OutputName, bases, JSON.

        Names follow MATLAB ``idss`` (``ss(A, B, C, D, Ts)``); the exact model is also
        stored as the JSON string ``model_json``.
        """
        from scipy.io import savemat

        def clean(v):
            if v is None:
                return np.zeros((0, 0))
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list) and v and all(isinstance(s, str) for s in v):
                return np.array(v, dtype=object)
            if isinstance(v, bool):
                return int(v)
            return v

        data = {
            "A": self.A, "B": self.M, "C": self.C, "D": self.N, "Ts": self.dt,
            "InputName": np.array(self.lifted_names, dtype=object),
            "OutputName": np.array(self.y_names, dtype=object),
            "StateName": np.array([f"x{i}" for i in range(self.n_states)], dtype=object),
            "u_offset": self.u_offset, "y_offset": self.y_offset,
            "u_names": np.array(self.u_names, dtype=object),
            "schema_version": SCHEMA_VERSION,
            "model_json": json.dumps(self.to_dict(), allow_nan=False),
        }
        if self.input_basis is not None:
            data["input_basis"] = clean(self.input_basis.to_dict())
        if self.feedback_basis is not None:
            data["feedback_basis"] = clean(self.feedback_basis.to_dict())
        if self.K is not None:
            data["K"] = self.K
        savemat(str(path), data, do_compression=True)

    def markov_parameters(self, k=20):
        """[N, CM, CAM, ..., C A^{k-2} M], shape (k, l, r_e) (see ``metrics.markov_parameters``)."""
        from auvsid.metrics import markov_parameters

        return markov_parameters(self.A, self.M, self.C, self.N, k)

    def __repr__(self):
        kind = "linear" if self.is_linear else "Hammerstein" + (
            " with feedback" if self.has_feedback else "")
        return (f"HammersteinModel({kind}, n={self.n_states}, m={self.n_inputs}, "
                f"l={self.n_outputs}, r_e={self.n_lifted}, dt={self.dt:g})")


#: JSON ``type`` -> class of every registered model type (see :func:`register_model_type`)
_MODEL_TYPES: dict[str, type] = {}
#: types whose module registers them on import (so a file loads without importing it first)
_LAZY_TYPES = {"AUVLiftedModel": "auvsid.auv.model"}


def register_model_type(name: str, cls: type) -> type:
    """Register a :class:`HammersteinModel` subclass under its JSON ``type``; returns ``cls``.

    :func:`load_model` and :func:`model_from_dict` then restore files of that type.
    """
    if not (isinstance(cls, type) and issubclass(cls, HammersteinModel)):
        raise InputError(f"{cls!r} is not a HammersteinModel subclass")
    _MODEL_TYPES[str(name)] = cls
    return cls


def model_types() -> dict[str, type]:
    """The registered model types (``type`` field -> class), ``HammersteinModel`` included."""
    return {"HammersteinModel": HammersteinModel, **_MODEL_TYPES}


def model_from_dict(d) -> HammersteinModel:
    """Rebuild any registered model type from its ``to_dict`` description.

    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> type(model_from_dict(m.to_dict())).__name__
    'HammersteinModel'
    """
    if not isinstance(d, dict) or "type" not in d:
        raise InputError("not a model description (missing type)")
    kind = d["type"]
    if kind not in model_types() and kind in _LAZY_TYPES:
        import importlib

        importlib.import_module(_LAZY_TYPES[kind])
    cls = model_types().get(kind)
    if cls is None:
        raise InputError(f"unknown model type {kind!r}; known: {sorted(model_types())}")
    return cls.from_dict(d)


def load_model(path) -> HammersteinModel:
    """Read a model written by :meth:`HammersteinModel.save`.

    Examples
    --------
    >>> import tempfile, os, numpy as np
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> p = os.path.join(tempfile.mkdtemp(), "m.json"); m.save(p)
    >>> load_model(p).A.tolist()
    [[0.5]]
    """
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"no model file at {p}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{p} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return model_from_dict(d)

