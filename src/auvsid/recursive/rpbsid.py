"""Recursive predictor-based subspace identification (RPBSID).

Houtzager, van Wingerden & Verhaegen (2009; ``rpbsid.m`` of the PBSID toolbox, VARX option
with ``weight = 1``, the setting of the toolbox's LTV examples ex10-ex13):

1. exponentially weighted RLS on the VARX one-step predictor
   y(k) = Theta z_p(k) + D e(k) + c + eps(k), z_p(k) = [z(k-p); ...; z(k-1)], z = [e; y]
   (feedthrough only where allowed: none for feedback features).  The intercept c (and those
   of step 3) makes every regression the exponentially weighted *centred* one, the streaming
   form of the batch PBSID's centred regressions; the channel means frozen at initialisation
   are only an estimate;
2. the future-output predictor rows O_f z_p(k) (:func:`gk_rows`, ``weight = 1``): block i is
   the i-step prediction of y(k+i) from the past with the future inputs set to zero, obtained
   by feeding the predicted outputs back through the VARX, O_f ~ Gamma_f(A) K_p.  The state
   x_hat(k) = S O_f z_p(k) takes a **fixed** row selection S chosen once at initialisation
   (pivoted QR of the initial estimate), so x_hat = S Gamma_f(A) x;
3. RLS for [C D c1] (y(k) on x_hat(k), e(k), 1) and for [A B K b] (x_hat(k+1) on x_hat(k),
   e(k), the innovation estimate eps(k) = y(k) - C x_hat(k) - D e(k) - c1, and 1); x_hat(k) and
   x_hat(k+1) are formed with the same, current Theta.

Why the weighted rows and the intercepts: the plain Gamma_f K_p rows C Abar^i [...]
(``weighted=False``) put the state in coordinates S Gamma_f(Abar), Abar = A - K C; on nearly
noise-free data the VARX predictor, hence K and Abar, is barely determined (past outputs are
almost a linear function of the past inputs and the state), so with short memories every
x_hat pair comes in other coordinates and the [A B K] RLS mixes them.  The i-step predictions
do not depend on which exact predictor the VARX picked (noise free they are C A^i x(k)), so
with ``weighted=True`` the coordinates are those of the true A.  Without intercepts the VARX
has to explain the initial-window means' error with the same weak directions.

Numerics: all three regressions use the square-root (inverse QR) RLS
:func:`~auvsid.recursive.kernels.rls_step` (Sayed 2003): the inverse correlations are carried
as Cholesky factors, symmetric positive definite under any rounding, which matters here
because the VARX normal matrix is ill conditioned on nearly noise-free data.  The warm start
has the toolbox's explicit ridge ``regularization`` (``ireg``, default 1e-6 of the mean
diagonal) on the VARX and :data:`RIDGE_STATE` on the two state regressions.

Consistent in open and closed loop with clean inputs as p grows (bias ~ ||(A - K C)^p||); not
EIV-consistent.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from auvsid._params import Interval, Real
from auvsid._validation import InputError
from auvsid.kernels.hankel import hankel_rows
from auvsid.recursive import kernels as K
from auvsid.recursive._base import RecursiveEstimator
from auvsid.recursive.pmeiv import select_rows

__all__ = ["RPBSID", "RPBSIDState", "gk_rows", "RIDGE_STATE"]

#: relative ridge of the [C D c1] and [A B K b] warm-start normal matrices (times their mean
#: diagonal): keeps the square-root factors finite when a state direction is unexcited
RIDGE_STATE = 1e-12


@dataclass
class RPBSIDState:
    """Everything RPBSID carries from one sample to the next (O(1) in the samples).

    With r the lifted input width, l the outputs, q = r + l the width of z = [e; y], p the
    past window, n the order, rf the number of inputs with feedthrough and c in {0, 1} the
    intercept column: the three square-root RLS (:func:`~auvsid.recursive.kernels.rls_step`),
    each a coefficient matrix and the Cholesky factor S of its inverse correlation
    (S S^T = G^{-1}).

    Attributes
    ----------
    Th : ndarray, shape (l, q p + rf + c)
        VARX coefficients [Theta, D, c] of the one-step predictor.
    S : ndarray, shape (q p + rf + c, q p + rf + c)
        Square-root factor of the VARX RLS.
    T1 : ndarray, shape (l, n + rf + c)
        [C D c1] (y(k) on x_hat(k), e(k), 1).
    S1 : ndarray, shape (n + rf + c, n + rf + c)
        Square-root factor of the [C D c1] RLS.
    T2 : ndarray, shape (n, n + r + l + c)
        [A B K b] (x_hat(k+1) on x_hat(k), e(k), eps(k), 1).
    S2 : ndarray, shape (n + r + l + c, n + r + l + c)
        Square-root factor of the [A B K b] RLS.
    sel : ndarray of int, shape (n,)
        Fixed row selection of O_f (chosen at initialisation).
    mask : ndarray of bool, shape (r,)
        Lifted inputs with feedthrough.
    q, n : int
        Width of z = [e; y] and the order.
    one : ndarray, shape (c,)
        The intercept regressor (ones; empty without intercepts).
    """

    Th: np.ndarray
    S: np.ndarray
    T1: np.ndarray
    S1: np.ndarray
    T2: np.ndarray
    S2: np.ndarray
    sel: np.ndarray
    mask: np.ndarray
    q: int
    n: int
    one: np.ndarray


def gk_rows(theta_past: np.ndarray, rows: np.ndarray, l: int, q: int, p: int,
            weighted: bool = True) -> np.ndarray:
    """Selected rows of the future-output predictor O_f from the VARX coefficients (``rpbsid.m``).

    Theta_b (l x q) is the VARX block of z(k-p+b), b = 0..p-1; the outputs sit in the last l
    columns of every block (z = [e; y]).  Row block i of the result, applied to z_p(k), is

    - ``weighted=True`` (the toolbox's ``weight = 1``): the i-step prediction of y(k+i) with
      the future inputs set to zero, O_i = [0_{l x iq}, Theta_0 .. Theta_{p-1-i}]
      + sum_{j<i} Theta_{p-i+j}[:, y] O_j (the predicted outputs fed back through the VARX);
      on noise-free data O_i z_p(k) = C A^i x(k) whichever exact predictor the VARX is;
    - ``weighted=False`` (``weight = 0``): C Abar^i [Abar^{p-1} Bt, ..., Bt] with powers >= p
      dropped, i.e. block (i, j) = Theta_{j-i} for j >= i, as the batch
      :func:`auvsid.kernels.subspace.pbsid_statistics` (Abar = A - K C: coordinates that move
      with the barely determined K, see the module notes).

    Parameters
    ----------
    theta_past : ndarray, shape (l, q p)
    rows : ndarray of int
        Rows wanted (row i*l + a is output a of block i); only blocks up to max(rows) are built.
    l, q, p : int
        Outputs, width of z = [e; y], past horizon.
    weighted : bool

    Returns
    -------
    ndarray, shape (len(rows), q p)

    >>> th = np.arange(4.0).reshape(1, 4)   # l = 1, q = 2 (e and y), p = 2
    >>> gk_rows(th, np.array([0, 1]), 1, 2, 2, weighted=False)
    array([[0., 1., 2., 3.],
           [0., 0., 0., 1.]])
    >>> gk_rows(th, np.array([0, 1]), 1, 2, 2)   # block 1 += Theta_1[:, y] * block 0
    array([[ 0.,  1.,  2.,  3.],
           [ 0.,  3.,  6., 10.]])
    """
    rows = np.asarray(rows, dtype=int)
    nb = int(rows.max()) // l + 1 if rows.size else 0
    O = np.zeros((nb * l, q * p))
    r = q - l
    for i in range(min(nb, p)):
        blk = O[i * l : (i + 1) * l]
        blk[:, i * q :] = theta_past[:, : (p - i) * q]
        if weighted:
            for j in range(i):  # y(k+j) of the window is not measured yet: its prediction
                b = (p - i + j) * q + r
                blk += theta_past[:, b : b + l] @ O[j * l : (j + 1) * l]
    return O[rows]


class RPBSID(RecursiveEstimator):
    """Recursive PBSID with square-root VARX RLS and a fixed state selection.

    Parameters
    ----------
    order : int, optional
        State dimension n (None: the batch PBSID warm start chooses it).
    horizon : int
        Future horizon f of the predictor rows O_f (f <= p).
    past : int, optional
        Past window p of the VARX predictor (default ``horizon + 2``, the toolbox's p = n + 2
        habit for small systems).
    forgetting : float
        lambda of all three RLS (toolbox default 0.999; ex10-ex13 use 0.98).
    regularization : float
        Ridge added to the initial-window normal equations (toolbox ``ireg`` = 1e-6), relative
        to their mean diagonal.
    harmonics, feedback_harmonics, seed_literal, basis_kind, margin, input_limits,
    feedthrough, scale, center, bd_every
        As in :class:`~auvsid.recursive.PMEIV`.

    change_detection : ChangeDetection, optional
        Residual CUSUM with restart from a batch fit on the samples after an alarm
        (:class:`~auvsid.recursive.ChangeDetection`); None (default) is plain forgetting.

    Attributes
    ----------
    model_, eigenvalues_, A_, C_, order_, horizon_, past_, selection_, initial_model_,
    n_samples_seen_, model_version_
    K_ : ndarray (n, l)
        Current Kalman (innovation) gain in the scaled coordinates.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal((3000, 1)); v = 0.1 * rng.standard_normal(3000)
    >>> y = np.empty((3000, 1)); x = 0.0
    >>> for k in range(3000):
    ...     y[k] = x + v[k]; x = 0.8 * x + u[k, 0]
    >>> rec = RPBSID(order=1, horizon=2, past=6, forgetting=0.999).initialize(u[:500], y[:500])
    >>> _ = rec.update_block(u[500:], y[500:])
    >>> bool(abs(rec.eigenvalues_[0].real - 0.8) < 0.02)
    True
    """

    _label = "RPBSID"
    _parameter_constraints: dict = {
        **RecursiveEstimator._parameter_constraints,
        "regularization": [Interval(Real, 0, None)],
    }

    def __init__(self, order=None, *, horizon=3, past=None, forgetting=0.999,
                 regularization=1e-6, harmonics=None, feedback_harmonics=None, bd_every=1,
                 seed_literal=False, basis_kind="fourier", margin=0.2, input_limits=None,
                 feedthrough="auto", scale=True, center=True, change_detection=None):
        self.order = order
        self.horizon = horizon
        self.past = past
        self.forgetting = forgetting
        self.regularization = regularization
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

    def _validate_hyper(self):
        super()._validate_hyper()
        p = self.past if self.past is not None else self.horizon + 2
        if p < self.horizon:
            raise InputError(f"past ({p}) must be >= horizon ({self.horizon}) for PBSID")

    @property
    def _window(self):
        return self.past_ + 1

    def _init_state(self, ctx):
        from auvsid.identify import PBSID

        f = int(self.horizon)
        p = int(self.past if self.past is not None else f + 2)
        self.horizon_, self.past_ = f, p
        e, y = ctx["e_s"], ctx["y_s"]
        N, r = e.shape
        l = y.shape[1]
        q = r + l
        lam = float(self.forgetting)
        mask = ctx["d_free"]
        rf = int(mask.sum())
        # intercepts (centred regressions, module note 1) unless the seed-literal bases carry
        # their own constant columns (they would be collinear with it), as in batch PBSID
        c = 0 if self.seed_literal else 1
        nw = N - p  # windows k = p..N-1
        dim = q * p + rf + c
        if nw < 3 * dim:
            raise InputError(f"initial window too short: {N} samples give {nw} VARX equations, "
                             f"need at least {3 * dim})")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            batch = PBSID(self.order, horizon=f, past=p, harmonics=self.harmonics,
                          feedback_harmonics=self.feedback_harmonics,
                          seed_literal=self.seed_literal, basis_kind=self.basis_kind,
                          margin=self.margin, input_limits=self.input_limits,
                          feedthrough=self.feedthrough, scale=self.scale,
                          center=self.center).fit(ctx["u"], ctx["y"], dt=self._tf["dt"])
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=4)
        self.initial_model_ = batch.model_
        n = int(batch.order_)
        self.order_ = n
        z = np.hstack([e, y])
        Zp = hankel_rows(z, 0, p, 0, nw + 1)  # z_p(k) for k = p..N (last one: next sample)
        wts = lam ** np.arange(nw - 1, -1, -1.0)
        sw = np.sqrt(wts)[:, None]
        one = np.ones((nw, c))
        # exponentially weighted LS on the window = the state the RLS would reach
        Phi = np.hstack([Zp[:nw], e[p:][:, mask], one])  # VARX regressor [z_p; e_free; 1]
        G = (Phi * sw).T @ (Phi * sw)
        G += float(self.regularization) * np.trace(G) / dim * np.eye(dim)  # ireg
        Th = np.linalg.solve(G, (Phi * sw).T @ (y[p:] * sw)).T  # (l, dim)
        S0 = K.sqrt_factor(G)  # square-root RLS state: S0 S0^T = G^{-1}
        # initial predictor rows O_f z_p (centred) and the fixed selection
        GK = gk_rows(Th[:, : q * p], np.arange(l * f), l, q, p)
        Zc = Zp[:nw] - (wts @ Zp[:nw]) / wts.sum() if c else Zp[:nw]
        U = np.linalg.svd(GK @ (Zc * sw).T, full_matrices=False)[0]
        sel, _ = select_rows(U[:, :n])
        self.selection_ = sel
        S = gk_rows(Th[:, : q * p], sel, l, q, p)
        X = Zp @ S.T  # x_hat(k) for k = p..N, all with the same Theta
        ek = e[p:]
        R1 = np.hstack([X[:nw], ek[:, mask], one])  # [C D c1] regressor
        G1 = (R1 * sw).T @ (R1 * sw)
        G1 += RIDGE_STATE * np.trace(G1) / G1.shape[0] * np.eye(G1.shape[0])
        T1 = np.linalg.solve(G1, (R1 * sw).T @ (y[p:] * sw)).T
        S1 = K.sqrt_factor(G1)
        eps = y[p:] - R1 @ T1.T
        R2 = np.hstack([X[:nw], ek, eps, one])  # [A B K b] regressor
        G2 = (R2 * sw).T @ (R2 * sw)
        G2 += RIDGE_STATE * np.trace(G2) / G2.shape[0] * np.eye(G2.shape[0])
        T2 = np.linalg.solve(G2, (R2 * sw).T @ (X[1:] * sw)).T
        S2 = K.sqrt_factor(G2)
        self._st = RPBSIDState(Th=Th, S=S0, T1=T1, S1=S1, T2=T2, S2=S2, sel=sel, mask=mask,
                               q=q, n=n, one=np.ones(c))

    def _step(self, be, by):
        st = self._st
        p = self.past_
        lam = self._lam_now()  # forgetting (raised after an alarm with action="forget")
        q, mask, one = st.q, st.mask, st.one
        l = by.shape[1]
        zw = np.hstack((be, by))  # (p+1, q): z(k-p) .. z(k)
        zp = zw[:p].ravel()
        zp1 = zw[1:].ravel()
        ek = be[p]
        yk = by[p]
        ev = K.rls_step(st.Th, st.S, np.concatenate((zp, ek[mask], one)), yk, lam)  # VARX
        self._last_residual = ev  # a-priori VARX error: the change detector's residual
        S = gk_rows(st.Th[:, : q * p], st.sel, l, q, p)  # fixed selection of O_f
        x0 = S @ zp  # x_hat(k)
        x1 = S @ zp1  # x_hat(k+1), same Theta (module note 3)
        r1 = np.concatenate((x0, ek[mask], one))
        K.rls_step(st.T1, st.S1, r1, yk, lam)  # [C D c1]
        eps = yk - st.T1 @ r1  # innovation estimate (a posteriori)
        K.rls_step(st.T2, st.S2, np.concatenate((x0, ek, eps, one)), x1, lam)  # [A B K b]

    def _ac(self):
        st = self._st
        n = st.n
        return st.T2[:, :n], st.T1[:, :n]

    def _compute_bd(self):
        st = self._st
        n, mask = st.n, st.mask
        r = mask.shape[0]
        l = st.T1.shape[0]
        rf = int(mask.sum())
        B = st.T2[:, n : n + r].copy()
        D = np.zeros((l, r))
        D[:, mask] = st.T1[:, n : n + rf]
        Kg = st.T2[:, n + r : n + r + l].copy()
        return B, D, Kg

    def _offset(self):
        """Output offset d0 = c1 + C (I - A)^{-1} b of the intercepts (scaled, module note 1).

        x = x' + (I - A)^{-1} b turns x+ = A x + B e + K eps + b, y = C x + D e + c1 into the
        offset-free model in x' with y = C x' + D e + d0.  None without intercepts or when
        I - A is (nearly) singular (a pole at 1: no steady state to fold the offset into).
        """
        st = self._st
        if st.one.size == 0:
            return None
        A, C = self._ac()
        n = st.n
        IA = np.eye(n) - A
        if np.linalg.cond(IA) > 1e8:
            return None
        return st.T1[:, -1] + C @ np.linalg.solve(IA, st.T2[:, -1])

    @property
    def K_(self):
        """Current innovation gain K (n, l), scaled coordinates."""
        self._require_init("reading K_")
        st = self._st
        n, r, l = st.n, st.mask.shape[0], st.T1.shape[0]
        return st.T2[:, n + r : n + r + l].copy()

    def _provenance(self):
        return {"method": "RPBSID", "horizon": self.horizon_, "past": self.past_,
                "selection": [int(i) for i in self.selection_],
                "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics}
