"""Recursive PO-MOESP, Lovera-style: Givens update of the data factor + (EIV-)PAST tracking.

The classic baseline of recursive MOESP (Lovera, Gustafsson & Verhaegen 2000):

1. the first r f rows of the triangular factor of the exponentially weighted, centred data
   rows [e_f, z_p, y_f] are updated by Givens rotations (a square-root update,
   :func:`~auvsid.recursive.kernels.givens_append`); the rotated remainder gives the
   observation vector z3_bar and the projected instrument z2_bar with
   (L32 L22^T)(t) = lam (L32 L22^T)(t-1) + z3_bar z2_bar^T;
2. the column space of Gamma_f is tracked by EIV-PAST on (z3_bar, z2_bar) (``tracker="eiv-past"``,
   PO instruments, :func:`~auvsid.recursive.kernels.eivpast_step`) or by plain PAST on z3_bar
   (``tracker="past"``, ordinary-MOESP level: white isotropic noise only);
3. (A, C) from the PAST basis by shift invariance every sample; (B, D) by the null-space route
   with H = L31 L11^{-1} read from the factor, on demand (the PAST basis is not fixed, so
   M and N are re-extracted whenever the model is read).

Numerics: the data factor is updated by rotations only (square-root form: no covariance is
propagated); the PAST basis is re-orthonormalised every :data:`REORTH_EVERY` samples.

Not consistent under input noise (the LS H is biased): that is what PM-EIV is for.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from auvsid._params import StrOptions
from auvsid._validation import InputError
from auvsid.kernels.bd import bd_nullspace
from auvsid.kernels.hankel import hankel_rows, n_columns
from auvsid.recursive import kernels as K
from auvsid.recursive._base import RecursiveEstimator, weighted_columns

__all__ = ["RecursivePOMOESP", "PASTState", "TRACKERS", "REORTH_EVERY"]

TRACKERS = ("eiv-past", "past")

#: period (samples) of the re-orthonormalisation of the PAST basis W = Q R -> Q, P -> R P R^T
#: (:func:`~auvsid.recursive.kernels.reorthonormalize`, 2 lf n^2 + 2 n^3 flops each time):
#: PAST's W is orthonormal only asymptotically (Yang 1995), and with forgetting < 1 and poor
#: excitation it drifts; the eigenvalues of A are unchanged by it (a similarity)
REORTH_EVERY = 1000


@dataclass
class PASTState:
    """Everything RecursivePOMOESP carries from one sample to the next (O(1) in the samples).

    With r the lifted input width, l the outputs, f the future and p the past horizon:
    rf = r f, nz = (r + l) p, lf = l f, n the order.

    Attributes
    ----------
    R : ndarray, shape (rf, rf + nz + lf)
        First rf rows of the upper-triangular factor of the weighted, centred data rows
        [e_f, z_p, y_f] (positive diagonal; [L11; L21; L31]^T), updated by Givens rotations.
    w : float
        Sum of the exponential weights (Welford form of the centring).
    mean : ndarray, shape (rf + nz + lf,)
        Exponentially weighted mean of the data rows.
    rf, nz : int
        Widths of the future-input block and of the PO instrument z_p.
    t : int
        Samples since the last re-orthonormalisation of the PAST basis.
    Wb : ndarray, shape (lf, n)
        PAST basis W of col(Gamma_f).
    P : ndarray, shape (n, n)
        PAST's inverse correlation (W^T C W)^{-1}.
    A : ndarray, shape (n, n)
        A from ``Wb`` by shift invariance (updated every sample).
    C : ndarray, shape (l, n)
        C = the first block row of ``Wb``.
    Rzx : ndarray, shape (lf, nz), or None
        PO statistic L32 L22^T tracked by EIV-PAST (``tracker="eiv-past"``); None for PAST.
    """

    R: np.ndarray
    w: float
    mean: np.ndarray
    rf: int
    nz: int
    Wb: np.ndarray
    P: np.ndarray
    A: np.ndarray
    C: np.ndarray
    t: int = 0
    Rzx: np.ndarray | None = None


class RecursivePOMOESP(RecursiveEstimator):
    """Recursive PO-MOESP with Givens data-factor update and PAST (Lovera et al. 2000).

    Parameters
    ----------
    order : int, optional
        State dimension n (None: the batch PO-MOESP warm start chooses it).
    horizon : int
        Future horizon f.
    past : int, optional
        Past horizon p of the PO instruments z_p = [e_p; y_p] (default ``horizon``).
    forgetting : float
        lambda in (0, 1]; PAST uses lambda^2 for the squared criterion of EIV-PAST and
        lambda for plain PAST.
    tracker : {"eiv-past", "past"}
        Subspace tracker: EIV-PAST (Gustafsson 1998) or PAST (Yang 1995).
    harmonics, feedback_harmonics, seed_literal, basis_kind, margin, input_limits,
    feedthrough, scale, center, bd_every
        As in :class:`~auvsid.recursive.PMEIV`.

    change_detection : ChangeDetection, optional
        Residual CUSUM with restart from a batch fit on the samples after an alarm
        (:class:`~auvsid.recursive.ChangeDetection`); None (default) is plain forgetting.

    Attributes
    ----------
    model_, eigenvalues_, A_, C_, order_, horizon_, past_, initial_model_,
    n_samples_seen_, model_version_

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((1500, 1))
    >>> y = np.empty((1500, 1)); x = 0.0
    >>> for k in range(1500):
    ...     y[k] = x; x = 0.8 * x + u[k, 0]
    >>> rec = RecursivePOMOESP(order=1, horizon=3, forgetting=0.99).initialize(u[:300], y[:300])
    >>> _ = rec.update_block(u[300:], y[300:])
    >>> np.round(rec.eigenvalues_.real, 6)
    array([0.8])
    """

    _label = "RecursivePOMOESP"
    _parameter_constraints: dict = {
        **RecursiveEstimator._parameter_constraints,
        "tracker": [StrOptions(TRACKERS)],
    }

    def __init__(self, order=None, *, horizon=3, past=None, forgetting=0.999, tracker="eiv-past",
                 harmonics=None, feedback_harmonics=None, bd_every=50, seed_literal=False,
                 basis_kind="fourier", margin=0.2, input_limits=None, feedthrough="auto",
                 scale=True, center=True, change_detection=None):
        self.order = order
        self.horizon = horizon
        self.past = past
        self.forgetting = forgetting
        self.tracker = tracker
        self.harmonics = harmonics
        self.feedback_harmonics = feedback_harmonics
        self.bd_every = bd_every
        self.seed_literal = seed_literal
        self.basis_kind = basis_kind
        self.margin = margin
        self.input_limits = input_limits
        self.feedthrough = feedthrough
        self.scale = scale
        self.center = center
        self.change_detection = change_detection

    def _init_state(self, ctx):
        from auvsid.identify import MOESP

        f = int(self.horizon)
        p = int(self.past if self.past is not None else f)
        self.horizon_, self.past_ = f, p
        e, y = ctx["e_s"], ctx["y_s"]
        N, r = e.shape
        l = y.shape[1]
        lam = float(self.forgetting)
        nc = n_columns(N, p, f)
        rf, lf, nz = r * f, l * f, (r + l) * p
        if nc < 2 * (rf + nz + lf):
            raise InputError(f"initial window too short: {N} samples give {nc} Hankel columns, "
                             f"need at least {2 * (rf + nz + lf)})")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            batch = MOESP(self.order, horizon=f, past=p, variant="po", harmonics=self.harmonics,
                          feedback_harmonics=self.feedback_harmonics,
                          seed_literal=self.seed_literal, basis_kind=self.basis_kind,
                          margin=self.margin, input_limits=self.input_limits,
                          feedthrough=self.feedthrough, scale=self.scale, center=self.center,
                          bd="nullspace").fit(ctx["u"], ctx["y"], dt=self._tf["dt"])
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=4)
        self.initial_model_ = batch.model_
        n = int(batch.order_)
        self.order_ = n
        if f * (lf - n) < l + n:
            raise InputError(f"horizon {f} too short for the null-space B/D route at order {n}")
        # weighted, centred data rows [e_f, z_p, y_f] of the window
        X = np.hstack([hankel_rows(e, p, f, 0, nc), hankel_rows(e, 0, p, 0, nc),
                       hankel_rows(y, 0, p, 0, nc), hankel_rows(y, p, f, 0, nc)])
        w, W, mean = weighted_columns(X, lam)
        R = np.linalg.qr((X - mean) * np.sqrt(w)[:, None], mode="r")
        R *= np.where(np.diag(R) < 0, -1.0, 1.0)[:, None]  # positive diagonal (Givens sign)
        Rzx = R[rf : rf + nz, rf + nz :].T @ R[rf : rf + nz, rf : rf + nz]  # L32 L22^T
        if np.linalg.svd(R[:rf, :rf], compute_uv=False)[-1] <= 1e-12 * abs(R[0, 0]):
            raise InputError("the future-input block is singular on the initial window: the "
                             "input is not persistently exciting (richer or longer data)")
        if self.tracker == "eiv-past":
            U, sv, _ = np.linalg.svd(Rzx, full_matrices=False)
        else:
            L22 = R[rf:, rf + nz :].T  # ordinary statistic: Sum z3 z3^T = [L32 L33][L32 L33]^T
            U, sv, _ = np.linalg.svd(L22, full_matrices=False)
        Wb = U[:, :n].copy()  # PAST basis W (lf x n)
        P = np.diag(1.0 / np.maximum(sv[:n] ** 2, 1e-300))  # (W^T C W)^-1
        K.reorthonormalize(Wb, P)  # the same basis (it is orthonormal): the
        # periodic step's form from the start (and compiled here, not in the stream)
        A, C = K.ac_from_basis(Wb, l)
        self._st = PASTState(R=R[:rf].copy(), w=W, mean=mean, rf=rf, nz=nz, Wb=Wb, P=P, A=A,
                             C=C, t=0, Rzx=Rzx if self.tracker == "eiv-past" else None)

    def _step(self, be, by):
        st = self._st
        p = self.past_
        lam = self._lam_now()  # forgetting (raised after an alarm with action="forget")
        x = np.concatenate((be[p:].ravel(), be[:p].ravel(), by[:p].ravel(), by[p:].ravel()))
        w_new, sc, iw = K.welford_weights(st.w, lam)
        d = x - st.mean
        st.mean += iw * d
        st.w = w_new
        d *= sc
        rf, nz = st.rf, st.nz
        rem = K.givens_append(st.R, d, np.sqrt(lam), rf)  # Givens update (Lovera et al. 2000)
        z2, z3 = rem[:nz].copy(), rem[nz:].copy()
        if self.tracker == "eiv-past":
            K.eivpast_step(st.Wb, st.P, st.Rzx, z3, z2, lam)  # EIV-PAST (Gustafsson 1998)
        else:
            K.past_step(st.Wb, st.P, z3, lam)  # PAST (Yang 1995)
        st.t += 1
        if st.t >= REORTH_EVERY:  # periodic re-orthonormalisation of the PAST basis
            st.t = 0
            K.reorthonormalize(st.Wb, st.P)
        if self._detecting:  # the part of z3_bar outside the tracked subspace
            Wb = st.Wb
            self._last_residual = z3 - Wb @ np.linalg.lstsq(Wb, z3, rcond=None)[0]
        st.A, st.C = K.ac_from_basis(st.Wb, self._tf["l"])  # shift invariance

    def _ac(self):
        return self._st.A, self._st.C

    def _bd_stale(self):
        return True  # the PAST basis moves: re-extract M, N in the current coordinates

    def _compute_bd(self):
        st = self._st
        gamma = st.Wb
        n = gamma.shape[1]
        rf = st.rf
        R = st.R
        H = np.linalg.solve(R[:, :rf], R[:, rf + st.nz :]).T  # L31 L11^{-1}
        Q = np.linalg.qr(gamma, mode="complete")[0]
        B, D = bd_nullspace(Q, n, H, gamma, self._tf["l"], rf // self.horizon_,
                            self._tf["d_free"])
        return B, D, None

    def _provenance(self):
        return {"method": "RecursivePOMOESP", "tracker": self.tracker,
                "horizon": self.horizon_, "past": self.past_,
                "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics}
