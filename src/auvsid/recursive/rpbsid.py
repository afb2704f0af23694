"""Recursive predictor-based subspace identification (RPBSID; ``algorithms.md`` §5, §7 item 1).

Houtzager, van Wingerden & Verhaegen (``rpbsid.m`` of the PBSID toolbox, VARX option):

1. exponentially weighted RLS on the VARX one-step predictor
   y(k) = Theta z_p(k) + D e(k) + eps(k), z_p(k) = [z(k-p); ...; z(k-1)], z = [e; y]
   (feedthrough only where allowed: N2 = 0 for feedback features, §1.4c);
2. the product Gamma_f K_p assembled from the predictor Markov parameters (the same block
   pattern as :func:`auvsid.kernels.subspace.pbsid_statistics`), and the state
   x_hat(k) = S (Gamma_f K_p) z_p(k) with a **fixed** row selection S chosen once at
   initialisation (pivoted QR of the initial Gamma estimate, §4.3), so the state coordinates
   do not rotate (x_hat = Gamma_1 x);
3. RLS for [C D] (y(k) on x_hat(k), e(k)) and for [A B K] (x_hat(k+1) on x_hat(k), e(k) and the
   innovation estimate eps(k) = y(k) - C x_hat(k) - D e(k)).

Consistent in open and closed loop with clean inputs as p grows (bias ~ ||(A - K C)^p||); not
EIV-consistent.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._validation import InputError
from auvsid.kernels.hankel import hankel_rows
from auvsid.recursive import kernels as K
from auvsid.recursive._base import RecursiveEstimator
from auvsid.recursive.pmeiv import select_rows

__all__ = ["RPBSID", "gk_rows"]


def gk_rows(theta_past: np.ndarray, rows: np.ndarray, l: int, q: int, p: int) -> np.ndarray:
    """Selected rows of Gamma_f K_p from the VARX coefficients (PBSID, ``rpbsid.m``).

    Row block i of Gamma_f K_p is C Abar^i [Abar^{p-1} Bt, ..., Bt] with powers >= p dropped,
    i.e. block (i, j) = Theta_{j-i} for j >= i (Theta_b = C Abar^{p-1-b} Bt, the VARX block of
    z(k-p+b)).

    Parameters
    ----------
    theta_past : ndarray, shape (l, q p)
    rows : ndarray of int
        Rows of Gamma_f K_p wanted (row i*l + a is output a of block i).
    l, q, p : int
        Outputs, width of z = [e; y], past horizon.

    Returns
    -------
    ndarray, shape (len(rows), q p)

    >>> th = np.arange(4.0).reshape(1, 4)   # l = 1, q = 2, p = 2
    >>> gk_rows(th, np.array([0, 1]), 1, 2, 2)
    array([[0., 1., 2., 3.],
           [0., 0., 0., 1.]])
    """
    out = np.zeros((rows.shape[0], q * p))
    for k, row in enumerate(rows):
        i, a = divmod(int(row), l)
        if i < p:
            out[k, i * q :] = theta_past[a, : (p - i) * q]
    return out


class RPBSID(RecursiveEstimator):
    """Recursive PBSID with VARX RLS and a fixed state selection (``algorithms.md`` §5).

    Parameters
    ----------
    order : int, optional
        State dimension n (None: the batch PBSID warm start chooses it).
    horizon : int
        Future horizon f of Gamma_f K_p (f <= p).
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

    def __init__(self, order=None, *, horizon=3, past=None, forgetting=0.999,
                 regularization=1e-6, harmonics=None, feedback_harmonics=None, bd_every=1,
                 seed_literal=False, basis_kind="fourier", margin=0.2, input_limits=None,
                 feedthrough="auto", scale=True, center=True):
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

    def _validate_hyper(self):
        super()._validate_hyper()
        if self.horizon is None or self.horizon < 2:
            raise InputError(f"horizon must be an integer >= 2, got {self.horizon!r}")
        p = self.past if self.past is not None else self.horizon + 2
        if p < self.horizon:
            raise InputError(f"past ({p}) must be >= horizon ({self.horizon}) for PBSID")
        reg = self.regularization
        if not isinstance(reg, (int, float, np.floating)) or reg < 0:
            raise InputError(f"regularization must be a non-negative number, got {reg!r}")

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
        nw = N - p  # windows k = p..N-1
        dim = q * p + int(mask.sum())
        if nw < 3 * dim:
            raise InputError(f"initial window too short: {N} samples give {nw} VARX equations, "
                             f"need at least {3 * dim} (algorithms.md §4.7)")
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
        Phi = np.hstack([Zp[:nw], e[p:][:, mask]])  # VARX regressor [z_p(k); e_free(k)]
        G = (Phi * sw).T @ (Phi * sw)
        G += float(self.regularization) * np.trace(G) / dim * np.eye(dim)  # ireg
        P = np.linalg.inv(G)
        Th = ((y[p:] * sw).T @ (Phi * sw)) @ P  # (l, dim)
        # initial Gamma (rows of Gamma_f K_p Z_p) and the fixed selection (§4.3)
        GK = gk_rows(Th[:, : q * p], np.arange(l * f), l, q, p)
        U = np.linalg.svd(GK @ Zp[:nw].T, full_matrices=False)[0]
        sel, _ = select_rows(U[:, :n])
        self.selection_ = sel
        S = gk_rows(Th[:, : q * p], sel, l, q, p)
        X = Zp @ S.T  # x_hat(k) for k = p..N
        ek = e[p:]
        R1 = np.hstack([X[:nw], ek[:, mask]])  # [C D] regressor
        G1 = (R1 * sw).T @ (R1 * sw)
        G1 += 1e-12 * np.trace(G1) / G1.shape[0] * np.eye(G1.shape[0])
        P1 = np.linalg.inv(G1)
        T1 = ((y[p:] * sw).T @ (R1 * sw)) @ P1
        eps = y[p:] - R1 @ T1.T
        R2 = np.hstack([X[:nw], ek, eps])  # [A B K] regressor
        G2 = (R2 * sw).T @ (R2 * sw)
        G2 += 1e-12 * np.trace(G2) / G2.shape[0] * np.eye(G2.shape[0])
        P2 = np.linalg.inv(G2)
        T2 = ((X[1:] * sw).T @ (R2 * sw)) @ P2
        self._st.update(Th=Th, P=P, T1=T1, P1=P1, T2=T2, P2=P2, sel=sel, mask=mask,
                        q=q, n=n)

    def _step(self, be, by):
        st = self._st
        p = self.past_
        lam = float(self.forgetting)
        q, mask = st["q"], st["mask"]
        l = by.shape[1]
        zw = np.hstack((be, by))  # (p+1, q): z(k-p) .. z(k)
        zp = zw[:p].ravel()
        zp1 = zw[1:].ravel()
        ek = be[p]
        yk = by[p]
        K.rls_step(st["Th"], st["P"], np.concatenate((zp, ek[mask])), yk, lam)  # VARX RLS
        S = gk_rows(st["Th"][:, : q * p], st["sel"], l, q, p)  # fixed selection of Gamma K
        x0 = S @ zp  # x_hat(k)
        x1 = S @ zp1  # x_hat(k+1)
        r1 = np.concatenate((x0, ek[mask]))
        K.rls_step(st["T1"], st["P1"], r1, yk, lam)  # [C D]
        eps = yk - st["T1"] @ r1  # innovation estimate
        K.rls_step(st["T2"], st["P2"], np.concatenate((x0, ek, eps)), x1, lam)  # [A B K]

    def _ac(self):
        st = self._st
        n = st["n"]
        return st["T2"][:, :n], st["T1"][:, :n]

    def _compute_bd(self):
        st = self._st
        n, mask = st["n"], st["mask"]
        r = mask.shape[0]
        B = st["T2"][:, n : n + r].copy()
        D = np.zeros((st["T1"].shape[0], r))
        D[:, mask] = st["T1"][:, n:]
        Kg = st["T2"][:, n + r :].copy()
        return B, D, Kg

    @property
    def K_(self):
        """Current innovation gain K (n, l), scaled coordinates."""
        self._require_init("reading K_")
        n, r = self._st["n"], self._st["mask"].shape[0]
        return self._st["T2"][:, n + r :].copy()

    def _provenance(self):
        return {"method": "RPBSID", "horizon": self.horizon_, "past": self.past_,
                "selection": [int(i) for i in self.selection_],
                "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics}
