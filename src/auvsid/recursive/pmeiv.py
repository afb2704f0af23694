"""PM-EIV, corrected: recursive errors-in-variables propagator identification (``algorithms.md``
§4.9), the implementable form of the seed's recursion (seed eqs. 23-34, errata §4.8).

Per sample (§4.9 steps 1-6), on the lifted, centred, scaled data of the frozen bases:

1. shift registers give the Hankel column tau = t - f - p + 1: future e_f, y_f and the past
   instrument phi = [e_p; y_p] (§0.2, §3.2);
2. observation vector z = y_f - H(t-1) e_f (a priori, seed eq. 23/28) with H the extended-IV
   regression of y_f on e_f with instrument phi (O2, §4.2), updated by the rank-2 recursion of
   §4.4.3; or, with ``observation="po"``, the LS regression (O1 as RLS) and the projected
   instrument (the "PO-type" variant of the §4.9 tracking table, for clean white inputs);
3. the propagator Prop^T (Gamma_2 = Prop^T Gamma_1) in fixed state coordinates (row selection
   by pivoted QR at initialisation, §4.3), by the extended-IV propagator recursion (EIVPM,
   §4.4.3, default), the exactly determined IV law of seed eq. 34 with forgetting restored
   (§4.4.2, ``propagator="basic_iv"``), or the exact SVD of the correlation statistic
   (O3, ``propagator="correlation"``: at forgetting 1 it equals batch EIV exactly);
4. Gamma = Pi^T [I; Prop^T] -> (A, C) every sample (§4.5);
5. (M, N) by the null-space route with H every ``bd_every`` samples (§4.6 (i), §2.4 Route 1).

Centring is the exponentially weighted mean of every Hankel row (Welford form, exact: at
forgetting 1 it is the batch's centred Hankel rows), so the a-priori deviations fed to the
rank-one kernels keep "recursion at forgetting 1 = batch" a property of the code.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import qr as scipy_qr

from auvsid._validation import InputError
from auvsid.identify._base import IdentificationWarning
from auvsid.kernels.bd import bd_nullspace
from auvsid.kernels.hankel import hankel_rows, n_columns
from auvsid.recursive import kernels as K
from auvsid.recursive._base import RecursiveEstimator, weighted_columns

__all__ = ["PMEIV", "OBSERVATIONS", "PROPAGATORS", "select_rows", "gamma_from_propagator"]

OBSERVATIONS = ("iv", "po")
PROPAGATORS = ("eivpm", "basic_iv", "correlation")
BD_ROUTES = ("nullspace", "output_error")


def select_rows(U_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row selection of the propagator partition by QR with column pivoting of U_n^T (§4.3).

    Returns (sel, comp): the n selected rows (sorted; Gamma_1 = Gamma[sel] invertible and well
    conditioned) and the other lf - n rows.

    >>> sel, comp = select_rows(np.eye(4)[:, :2])
    >>> sel.tolist(), comp.tolist()
    ([0, 1], [2, 3])
    """
    n = U_n.shape[1]
    _, _, piv = scipy_qr(U_n.T, mode="economic", pivoting=True)
    sel = np.sort(piv[:n])
    comp = np.setdiff1d(np.arange(U_n.shape[0]), sel)
    return sel, comp


def gamma_from_propagator(prop_t: np.ndarray, sel: np.ndarray, comp: np.ndarray) -> np.ndarray:
    """Gamma = Pi^T [I_n; Prop^T] in the fixed coordinates x_s = Gamma_1 x (§4.3, §4.5).

    >>> gamma_from_propagator(np.array([[2.0]]), np.array([0]), np.array([1]))
    array([[1.],
           [2.]])
    """
    n = sel.shape[0]
    g = np.empty((n + comp.shape[0], n))
    g[sel] = np.eye(n)
    g[comp] = prop_t
    return g


class PMEIV(RecursiveEstimator):
    """Recursive PM-EIV (``algorithms.md`` §4.9): EIV subspace identification sample by sample.

    Parameters
    ----------
    order : int, optional
        State dimension n; None takes the order the batch warm start chooses (§2.5).
    horizon : int
        Future horizon f (block rows of the observation vector, lf = l f).
    past : int, optional
        Past horizon p of the instruments phi = [e_p; y_p] (default ``horizon``); needs
        p (r + l) >= r f + n (§3.2).
    forgetting : float
        Forgetting factor lambda in (0, 1]; memory 1/(1 - lambda) must be several times the
        instrument dimension (§4.7).
    harmonics, feedback_harmonics : int, optional
        Hammerstein bases (input basis, deflated feedback basis, §1, §9), fixed at initialisation.
    observation : {"iv", "po"}
        "iv": O2, IV-based observation vector (consistent under input noise, needs a coloured
        input); "po": O1 as RLS with the projected instrument (clean, possibly white inputs).
    propagator : {"eivpm", "basic_iv", "correlation"}
        Propagator update: extended IV (§4.4.3), exactly determined IV (seed eq. 34, §4.4.2,
        n instruments W^T phi with W fixed at initialisation), or the exact SVD of the IV
        statistic mapped to the fixed coordinates (O3, the reference: equals batch EIV at
        forgetting 1).
    bd : {"nullspace", "output_error"}
        M/N route: the null-space equations with H (§4.6 (i), consistent under EIV, but
        ill-posed with weak instruments, e.g. Hammerstein bases under input noise), or the
        recursive output-error regression given the current (A, C) (§4.6 (ii), every sample,
        ~3 l (n r_e)^2 flops, slightly biased under input noise), with a constant output offset.
    bd_every : int
        Refresh (M, N) by the null-space route every this many samples (§4.6 (i), §8.3: 50).
    refactor_every : int
        Recompute the inverse correlation matrices from the stored products every this many
        samples (periodic refactorisation, §4.4.3); 0 disables it.
    stable : bool
        Guarantee a stable A every sample: Maciejowski's LS Gamma A = [Gamma_down; 0] on an
        orthonormal basis Q of the current Gamma (§2.2 step 4, ``dmodpo`` 'stable'), mapped to
        the fixed coordinates by the similarity Gamma = Q R_q.
    input_noise_std : float or array_like (m,), optional
        Input-noise std: de-attenuate the input-basis columns of M and N (§1.4e).
    seed_literal, basis_kind, margin, input_limits, feedthrough, scale, center
        As in :class:`~auvsid.identify.EIVMOESP` (all frozen at initialisation).

    Attributes
    ----------
    model_ : HammersteinModel
        Current model: A, C from this sample; M, N as of the last null-space refresh (every
        ``bd_every`` samples, §4.6 (i)) or, with ``bd="output_error"``, from this sample.
    eigenvalues_ : ndarray (n,)
    A_, C_ : current matrices in the fixed state coordinates
    order_, horizon_, past_ : int
    selection_ : ndarray (n,)
        Rows of Gamma_f that define the state coordinates (x_s = Gamma_1 x, §4.3).
    initial_model_ : HammersteinModel
        The batch EIV (or PO-MOESP) model of the initial window.
    n_samples_seen_, model_version_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(0)
    >>> u = lfilter([1.0], [1.0, -0.7], rng.standard_normal((1500, 1)), axis=0)
    >>> y = np.empty((1500, 1)); x = 0.0
    >>> for k in range(1500):
    ...     y[k] = x; x = 0.8 * x + u[k, 0]
    >>> rec = PMEIV(order=1, horizon=3, forgetting=0.995).initialize(u[:500], y[:500])
    >>> rec.update_block(u[500:], y[500:])
    PMEIV(order=1, forgetting=0.995)
    >>> np.round(rec.eigenvalues_.real, 8)
    array([0.8])
    """

    _label = "PMEIV"

    def __init__(self, order=None, *, horizon=3, past=None, forgetting=0.999, harmonics=None,
                 feedback_harmonics=None, observation="iv", propagator="eivpm", bd="nullspace",
                 bd_every=50,
                 refactor_every=500, stable=False, input_noise_std=None, seed_literal=False,
                 basis_kind="fourier", margin=0.2, input_limits=None, feedthrough="auto",
                 scale=True, center=True):
        self.order = order
        self.horizon = horizon
        self.past = past
        self.forgetting = forgetting
        self.harmonics = harmonics
        self.feedback_harmonics = feedback_harmonics
        self.observation = observation
        self.propagator = propagator
        self.bd = bd
        self.bd_every = bd_every
        self.refactor_every = refactor_every
        self.stable = stable
        self.input_noise_std = input_noise_std
        self.seed_literal = seed_literal
        self.basis_kind = basis_kind
        self.margin = margin
        self.input_limits = input_limits
        self.feedthrough = feedthrough
        self.scale = scale
        self.center = center

    # ------------------------------------------------------------------ set-up
    def _validate_hyper(self):
        super()._validate_hyper()
        if self.observation not in OBSERVATIONS:
            raise InputError(f"observation must be one of {OBSERVATIONS}, got "
                             f"{self.observation!r}")
        if self.bd not in BD_ROUTES:
            raise InputError(f"bd must be one of {BD_ROUTES}, got {self.bd!r}")
        if self.propagator not in PROPAGATORS:
            raise InputError(f"propagator must be one of {PROPAGATORS}, got {self.propagator!r}")
        re = self.refactor_every
        if not isinstance(re, (int, np.integer)) or re < 0:
            raise InputError(f"refactor_every must be a non-negative integer, got {re!r}")

    def _batch(self):
        from auvsid.identify import EIVMOESP, MOESP

        common = dict(horizon=self.horizon, past=self.past_, harmonics=self.harmonics,
                      feedback_harmonics=self.feedback_harmonics,
                      seed_literal=self.seed_literal, basis_kind=self.basis_kind,
                      margin=self.margin, input_limits=self.input_limits,
                      feedthrough=self.feedthrough, scale=self.scale, center=self.center,
                      bd="nullspace")
        if self.observation == "iv":
            return EIVMOESP(self.order, input_noise_std=self.input_noise_std, **common)
        return MOESP(self.order, variant="po", **common)

    def _init_state(self, ctx):
        f = int(self.horizon)
        p = int(self.past if self.past is not None else f)
        self.horizon_, self.past_ = f, p
        e, y = ctx["e_s"], ctx["y_s"]
        N, r = e.shape
        l = y.shape[1]
        lam = float(self.forgetting)
        nc = n_columns(N, p, f)
        rf, lf, nxi = r * f, l * f, (r + l) * p
        if self.observation == "iv" and nxi < rf + 1:
            raise InputError(f"past horizon {p} too short for the IV instruments: need "
                             f"past*(r+l) > r*horizon (r={r}, l={l}, §3.2)")
        if nc < 2 * (rf + nxi):
            raise InputError(
                f"initial window too short: {N} samples give {nc} Hankel columns, need at "
                f"least {2 * (rf + nxi)} (rule of thumb 10*(r f + dim phi) = "
                f"{10 * (rf + nxi)}, algorithms.md §4.7)")
        # batch warm start on the window (§4.7 steps 2-3): order and the initial model
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            batch = self._batch().fit(ctx["u"], ctx["y"], dt=self._tf["dt"],
                                      u_names=self._tf["u_names"], y_names=self._tf["y_names"])
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=4)
        self.initial_model_ = batch.model_
        n = int(batch.order_)
        self.order_ = n
        if f * (lf - n) < l + n:
            raise InputError(f"horizon {f} too short for the null-space M/N route at order {n}:"
                             f" need horizon*(l*horizon - n) >= l + n")
        # exponentially weighted window sums (§4.7 step 5), centred Hankel rows
        Ef = hankel_rows(e, p, f, 0, nc)
        Yf = hankel_rows(y, p, f, 0, nc)
        Ph = np.hstack([hankel_rows(e, 0, p, 0, nc), hankel_rows(y, 0, p, 0, nc)])
        w, W, m_e = weighted_columns(Ef, lam)
        m_y = (w @ Yf) / W
        m_p = (w @ Ph) / W
        De, Dy, Dp = Ef - m_e, Yf - m_y, Ph - m_p
        st = self._st
        st.update(w=W, m_e=m_e, m_y=m_y, m_p=m_p)
        if self.observation == "iv":
            Se = (De * w[:, None]).T @ Dp  # S_e phi (rf x nxi), §4.2 O2
            Sy = (Dy * w[:, None]).T @ Dp
            G = Se @ Se.T
            what = ("S_e phi S_e phi^T (future inputs vs the past instruments: is the input "
                    "coloured?)")
            if self.seed_literal:  # algorithms.md §1.4a: the literal bases repeat a constant
                what += (" -- with seed_literal=True every basis keeps its constant term, so "
                         "the lifted input has identical constant rows (algorithms.md §1.4a)")
            MinvH = _inv_spd(G, what)  # clear error instead of numpy's 'Singular matrix'
            H = (MinvH @ (Se @ Sy.T)).T  # H_IV = S_y S_e^T (S_e S_e^T)^-1
            st.update(H=H, MinvH=MinvH, Se=Se, Sy=Sy)
            Zs = Sy - H @ Se  # R22 Q2 (x N_c), §3.3 step 4
            Xi = Dp  # instrument columns
            Zc = Dy - De @ H.T  # window observation vectors (a posteriori)
        else:
            Pinv = (De * w[:, None]).T @ De
            Th = np.linalg.solve(Pinv, (De * w[:, None]).T @ np.hstack([Dy, Dp])).T
            st.update(Th=Th, P=_inv_spd(Pinv, "future-input covariance"))
            res = np.hstack([Dy, Dp]) - De @ Th.T
            Zc, Xi = res[:, :lf], res[:, lf:]
            Zs = (Zc * w[:, None]).T @ Xi  # L32 L22^T (PO statistic), §4.2 O1
            st["Rzx"] = Zs.copy()
        U, sv, Vt = np.linalg.svd(Zs, full_matrices=False)
        sel, comp = select_rows(U[:, :n])  # §4.3: fixed once
        self.selection_ = sel
        st.update(sel=sel, comp=comp)
        g1 = U[sel, :n]
        if np.linalg.cond(g1) > 1e8:
            warnings.warn(f"PMEIV: the selected rows of Gamma are nearly singular (cond "
                          f"{np.linalg.cond(g1):.2g}); the propagator will be noisy (§4.3)",
                          IdentificationWarning, stacklevel=4)
        if self.propagator == "eivpm":
            Fp = (Zc[:, sel] * w[:, None]).T @ Xi  # F = sum z_1 xi^T, §4.4.3
            Gp = (Zc[:, comp] * w[:, None]).T @ Xi
            Gm = Fp @ Fp.T
            st.update(Fp=Fp, Gp=Gp, MinvP=_inv_spd(Gm, "F F^T of the propagator"),
                      Prop=np.linalg.solve(Gm, Fp @ Gp.T).T)
        elif self.propagator == "basic_iv":
            Wc = Vt[:n].T.copy()  # n leading right singular vectors (§4.4.2 recommendation)
            gam = Xi @ Wc
            Fx = (Zc[:, sel] * w[:, None]).T @ gam  # sum z_1 gamma^T
            Gx = (Zc[:, comp] * w[:, None]).T @ gam
            st.update(Wc=Wc, Rinv=np.linalg.inv(Fx), Prop=Gx @ np.linalg.inv(Fx))
        st["gamma"] = self._gamma()
        st["A"], st["C"] = self._ac_now(st["gamma"])
        st["t_refactor"] = 0
        if self.bd == "output_error":
            self._init_oe(e, y, lam)

    # ------------------------------------------------------------------ per sample
    def _step(self, be, by):
        st = self._st
        p = self.past_
        lam = float(self.forgetting)
        ef = be[p:].ravel()
        yf = by[p:].ravel()
        phi = np.concatenate((be[:p].ravel(), by[:p].ravel()))
        w_new, sc, iw = K.welford_weights(st["w"], lam)
        de, dy, dp = ef - st["m_e"], yf - st["m_y"], phi - st["m_p"]
        st["m_e"] += iw * de  # weighted means (centring, exact streaming form)
        st["m_y"] += iw * dy
        st["m_p"] += iw * dp
        st["w"] = w_new
        de *= sc
        dy *= sc
        dp *= sc
        if self.observation == "iv":
            z = dy - st["H"] @ de  # §4.9 step 2: z = y_f - H_IV(t-1) e_f
            xi = dp
            K.oriv_step(st["H"], st["MinvH"], st["Se"], st["Sy"], de, dy, dp, lam)  # step 3
        else:
            res = K.rls_step(st["Th"], st["P"], de, np.concatenate((dy, dp)), lam)  # O1 (RLS)
            lf = dy.shape[0]
            z, xi = res[:lf], res[lf:]
            st["Rzx"] *= lam
            st["Rzx"] += np.outer(z, xi)
        sel, comp = st["sel"], st["comp"]
        if self.propagator == "eivpm":  # §4.9 step 4, §4.4.3
            K.oriv_step(st["Prop"], st["MinvP"], st["Fp"], st["Gp"], z[sel], z[comp], xi, lam)
        elif self.propagator == "basic_iv":  # seed eq. 34 with forgetting, §4.4.2
            K.basic_iv_step(st["Prop"], st["Rinv"], z[sel], z[comp], st["Wc"].T @ xi, lam)
        st["t_refactor"] += 1
        if self.refactor_every and st["t_refactor"] >= self.refactor_every:
            self._refactor()
        st["gamma"] = self._gamma()
        st["A"], st["C"] = self._ac_now(st["gamma"])  # §4.9 step 5
        if self.bd == "output_error":  # §4.6 (ii), sample t = newest of the window
            K.oe_step(st["theta"], st["Poe"], st["Woe"], st["A"], st["C"], be[-1], by[-1],
                      self._tf["d_free"], lam)

    def _init_oe(self, e, y, lam):
        """Output-error normal equations over the window with the initial (A, C) (§2.4 Route 2,
        Delft ``dac2bd``), exponentially weighted; x0 is not estimated (its transient decays)."""
        from auvsid.kernels.bd import oe_regressors

        st = self._st
        A, C = st["A"], st["C"]
        n, l = A.shape[0], C.shape[0]
        N, r = e.shape
        mask = self._tf["d_free"]
        nd = int(mask.sum())
        nr = n * r
        p = nr + l * nd + l
        W = np.zeros((n, nr))
        O = C.copy()
        G = np.zeros((p, p))
        b = np.zeros(p)
        eye = np.eye(l)
        for k0 in range(0, N, 1024):
            k1 = min(N, k0 + 1024)
            c = k1 - k0
            buf = np.empty((c, l, nr + n))
            W, O = oe_regressors(A, C, np.ascontiguousarray(e[k0:k1]), W, O, buf)
            parts = [buf[:, :, :nr]]
            if nd:
                parts.append(np.einsum("kj,ab->kajb", e[k0:k1][:, mask], eye).reshape(c, l,
                                                                                     nd * l))
            parts.append(np.broadcast_to(eye, (c, l, l)))
            Phi = np.concatenate(parts, axis=2)
            sw = np.sqrt(lam ** (N - 1 - np.arange(k0, k1, dtype=float)))
            Phi = (Phi * sw[:, None, None]).reshape(c * l, p)
            G += Phi.T @ Phi
            b += Phi.T @ (y[k0:k1] * sw[:, None]).ravel()
        G += 1e-10 * np.trace(G) / p * np.eye(p)
        st["Poe"] = _inv_spd(G, "output-error normal matrix")
        st["theta"] = st["Poe"] @ b
        st["Woe"] = np.ascontiguousarray(W)

    def _ac_now(self, gamma):
        l = self._tf["l"]
        if not self.stable:
            return K.ac_from_basis(gamma, l)  # §4.5, normal equations
        Q, Rq = np.linalg.qr(gamma)  # Gamma = Q R_q, Q orthonormal
        Aq = Q[:-l].T @ Q[l:]  # argmin ||Q A - [Q_down; 0]|| = Q_up^T Q_down (dmodpo 'stable')
        return np.linalg.solve(Rq, Aq @ Rq), gamma[:l].copy()  # A = R_q^-1 A_Q R_q

    def _refactor(self):
        """Periodic refactorisation: inverses recomputed from the stored products (§4.4.3)."""
        st = self._st
        st["t_refactor"] = 0
        if self.observation == "iv":
            G = st["Se"] @ st["Se"].T
            st["MinvH"] = _inv_spd(G, "S_e phi S_e phi^T")
            st["H"] = (st["Sy"] @ st["Se"].T) @ st["MinvH"]
        else:
            st["P"] = 0.5 * (st["P"] + st["P"].T)
        if self.propagator == "eivpm":
            G = st["Fp"] @ st["Fp"].T
            st["MinvP"] = _inv_spd(G, "F F^T of the propagator")
            st["Prop"] = (st["Gp"] @ st["Fp"].T) @ st["MinvP"]

    def _statistic(self):
        st = self._st
        if self.observation == "iv":
            return st["Sy"] - st["H"] @ st["Se"]  # R22 Q2 (O3), §4.2
        return st["Rzx"]

    def _gamma(self):
        st = self._st
        if self.propagator == "correlation":  # O3: exact SVD, mapped to fixed coordinates
            U = np.linalg.svd(self._statistic(), full_matrices=False)[0][:, : self.order_]
            return U @ np.linalg.inv(U[st["sel"]])  # Gamma <- Gamma (S_sel Gamma)^-1, §4.3
        return gamma_from_propagator(st["Prop"], st["sel"], st["comp"])

    # ------------------------------------------------------------------ extraction
    def _ac(self):
        return self._st["A"], self._st["C"]

    def _compute_bd(self):
        st = self._st
        if self.bd == "output_error":
            n, l = st["A"].shape[0], st["C"].shape[0]
            mask = self._tf["d_free"]
            r = mask.shape[0]
            th = st["theta"]
            B = th[: n * r].reshape(r, n).T.copy()  # vec(B): index j n + i is B[i, j]
            D = np.zeros((l, r))
            nd = int(mask.sum())
            if nd:
                D[:, mask] = th[n * r : n * r + l * nd].reshape(nd, l).T
            return B, D, None
        gamma = st["gamma"]
        n = gamma.shape[1]
        Q = np.linalg.qr(gamma, mode="complete")[0]  # L = Gamma^perp, §4.6 (i)
        H = st["H"] if self.observation == "iv" else st["Th"][: gamma.shape[0]]
        B, D = bd_nullspace(Q, n, H, gamma, self._tf["l"], H.shape[1] // self.horizon_,
                            self._tf["d_free"])  # §2.4 Route 1
        return B, D, None

    def _bd_stale(self):
        return self.bd == "output_error"  # theta moves every sample

    def _offset(self):
        if self.bd == "output_error":
            return self._st["theta"][-self._tf["l"]:].copy()
        return None

    @property
    def singular_values_(self):
        """Singular values of the tracked IV statistic (online order monitoring, §8.2)."""
        self._require_init("reading singular_values_")
        return np.linalg.svd(self._statistic(), compute_uv=False)

    def _provenance(self):
        return {"method": "PMEIV", "observation": self.observation,
                "propagator": self.propagator, "horizon": self.horizon_, "past": self.past_,
                "selection": [int(i) for i in self.selection_],
                "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics}


def _inv_spd(G: np.ndarray, what: str) -> np.ndarray:
    """Inverse of a symmetric positive definite matrix by Cholesky, with a clear error.

    If G is not numerically positive definite (weak instruments: the high harmonics of a
    Hammerstein basis under EIV noise, §1.4e), a ridge 1e-10 trace(G)/d is added with a warning
    (the delta-regularised start of §4.7 step 6, whose effect decays with the forgetting).
    """
    G = 0.5 * (G + G.T)
    try:
        L = np.linalg.cholesky(G)
    except np.linalg.LinAlgError:
        d = G.shape[0]
        ridge = 1e-10 * max(float(np.trace(G)), 1e-300) / d
        try:
            L = np.linalg.cholesky(G + ridge * np.eye(d))
        except np.linalg.LinAlgError:
            raise InputError(f"{what} is singular on the initial window: the data do not "
                             "excite the model (richer or longer initial data, shorter "
                             "horizon)") from None
        warnings.warn(f"PMEIV: {what} is numerically singular (weak instruments); a ridge "
                      f"{ridge:.3g} was added (algorithms.md §4.7 step 6, §1.4e: fewer "
                      "harmonics or longer memory strengthen the instruments)",
                      IdentificationWarning, stacklevel=4)
    Li = np.linalg.inv(L)
    return Li.T @ Li
