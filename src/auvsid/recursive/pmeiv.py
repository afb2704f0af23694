"""PM-EIV, corrected: recursive errors-in-variables propagator identification.

The implementable form of the seed's recursion (Yan, Wu, Zhou & Hao 2014, eqs. 23-34; the
corrections are set out in ``docs/theory/recursive.md``).  Per sample, on the lifted, centred,
scaled data of the bases frozen at initialisation:

1. shift registers give the Hankel column tau = t - f - p + 1: future e_f, y_f and the past
   instrument phi = [e_p; y_p] (Chou & Verhaegen 1997);
2. observation vector z = y_f - H(t-1) e_f (a priori, seed eq. 23/28) with H the extended-IV
   regression of y_f on e_f with instrument phi (:class:`IVObservation`); or, with
   ``observation="po"``, the square-root RLS regression on e_f and the projected instrument
   (:class:`POObservation`, the PO-MOESP type of Lovera, Gustafsson & Verhaegen 2000);
3. the propagator Prop^T (Gamma_2 = Prop^T Gamma_1, Mercere, Lecoeuche & Lovera 2004) in fixed
   state coordinates (row selection by pivoted QR at initialisation):
   :class:`EIVPMPropagator` (default) solves the extended-IV criterion exactly every sample by
   Householder QR of the stored products; :class:`BasicIVPropagator` is the exactly determined
   IV law of seed eq. 34 with forgetting; :class:`CorrelationPropagator` takes the exact SVD of
   the IV statistic (at forgetting 1 it equals batch EIV);
4. Gamma = Pi^T [I; Prop^T] -> (A, C) every sample (shift invariance, QR least squares);
5. (M, N) by the null-space route with H every ``bd_every`` samples, or recursively by
   output-error RLS (``bd="output_error"``).

Numerics.  The only propagated inverse is that of H's extended-IV recursion (rank-2 update with
an indefinite middle matrix, for which no Cholesky square-root form exists without hyperbolic
rotations, Sayed 2003 ch. 13): it is re-computed exactly from the stored products by
Householder QR every ``refactor_every`` samples (default 500; cost of one refactorisation
about 2 nxi (r f)^2 flops, i.e. ~4 (r f)^2 nxi / 500 per sample amortised).  The propagator has
no propagated inverse at all.  Centring is the exponentially weighted mean of every Hankel
row (Welford form, exact: at forgetting 1 it is the batch's centred Hankel rows).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import qr as scipy_qr

from auvsid._params import ArrayLike, Integral, Interval, Real, StrOptions
from auvsid._validation import InputError
from auvsid.identify._base import IdentificationWarning
from auvsid.kernels.bd import bd_nullspace
from auvsid.kernels.hankel import hankel_rows, n_columns
from auvsid.recursive import kernels as K
from auvsid.recursive._base import RecursiveEstimator, weighted_columns

__all__ = ["PMEIV", "OBSERVATIONS", "PROPAGATORS", "BD_ROUTES", "select_rows",
           "gamma_from_propagator", "PMEIVState", "IVObservation", "POObservation",
           "EIVPMPropagator", "BasicIVPropagator", "CorrelationPropagator", "OutputErrorBD"]

OBSERVATIONS = ("iv", "po")
PROPAGATORS = ("eivpm", "basic_iv", "correlation")
BD_ROUTES = ("nullspace", "output_error")


def select_rows(U_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row selection of the propagator partition by QR with column pivoting of U_n^T.

    Returns (sel, comp): the n selected rows (sorted; Gamma_1 = Gamma[sel] invertible and well
    conditioned, Mercere et al. 2004) and the other lf - n rows.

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
    """Gamma = Pi^T [I_n; Prop^T] in the fixed coordinates x_s = Gamma_1 x.

    >>> gamma_from_propagator(np.array([[2.0]]), np.array([0]), np.array([1]))
    array([[1.],
           [2.]])
    """
    n = sel.shape[0]
    g = np.empty((n + comp.shape[0], n))
    g[sel] = np.eye(n)
    g[comp] = prop_t
    return g


# ---------------------------------------------------------------------------- state objects


@dataclass
class Centring:
    """Exponentially weighted means of the Hankel rows (Welford form) and the weight sum."""

    w: float
    m_e: np.ndarray
    m_y: np.ndarray
    m_p: np.ndarray

    def deviations(self, ef, yf, phi, lam):
        """Update the means with one column; return the scaled a-priori deviations."""
        w_new, sc, iw = K.welford_weights(self.w, lam)
        de, dy, dp = ef - self.m_e, yf - self.m_y, phi - self.m_p
        self.m_e += iw * de
        self.m_y += iw * dy
        self.m_p += iw * dp
        self.w = w_new
        return de * sc, dy * sc, dp * sc


@dataclass
class IVObservation:
    """O2: z = y_f - H_IV e_f, H_IV = S_y S_e^T (S_e S_e^T)^{-1} by the extended-IV recursion.

    ``Se`` (rf, nxi), ``Sy`` (lf, nxi): the IV products; ``H`` (lf, rf); ``MinvH`` (rf, rf) =
    (S_e S_e^T + delta I)^{-1}, refactored exactly by :meth:`refactor`; ``ridge`` = delta.

    The ridge is a Tikhonov prior centred at the previous estimate, not at zero:
    H = (S_y S_e^T + delta H_old)(S_e S_e^T + delta I)^{-1} with H_old the H of the last
    refactorisation (the role of the initial theta_0, P_0 of RLS, Ljung & Soderstrom 1983
    §2.2).  It bounds the condition number of the propagated inverse, and on noise-free data
    (S_y = H S_e) it leaves H exact; between refactorisations the recursion carries it with
    weight lam^2 per sample.
    """

    H: np.ndarray
    MinvH: np.ndarray
    Se: np.ndarray
    Sy: np.ndarray
    ridge: float = 0.0

    def step(self, de, dy, dp, lam):
        z = dy - self.H @ de  # seed eq. 23/28 with H(t-1): a priori
        K.oriv_step(self.H, self.MinvH, self.Se, self.Sy, de, dy, dp, lam)
        return z, dp

    def refactor(self):
        """Exact H and (S_e S_e^T + delta I)^{-1} from the products: Householder QR of
        [S_e^T; sqrt(delta) I] = Q R, so S_e S_e^T + delta I = R^T R and H^T is the LS
        solution R^{-1} Q^T [S_y^T; sqrt(delta) H_old^T] (conditioning kappa, not kappa^2)."""
        rf, nxi = self.Se.shape
        X, Y = self.Se.T, self.Sy.T
        if self.ridge > 0.0:
            sd = np.sqrt(self.ridge)
            X = np.vstack([X, sd * np.eye(rf)])
            Y = np.vstack([Y, sd * self.H.T])
        Q, R = np.linalg.qr(X)
        d = np.abs(np.diag(R))
        if np.min(d) <= 1e-14 * np.max(d):
            return  # rank-deficient products without ridge: keep the recursion's values
        Ri = np.linalg.solve(R, np.eye(rf))
        self.MinvH = Ri @ Ri.T
        self.H = (Ri @ (Q.T @ Y)).T

    def statistic(self):
        return self.Sy - self.H @ self.Se  # R22 Q2 (Chou & Verhaegen 1997)

    def h_for_bd(self, lf):
        return self.H


@dataclass
class POObservation:
    """O1 as square-root RLS: the LS regression of [y_f; phi] on e_f (Theta (lf+nxi, rf),
    S the Cholesky factor of its inverse correlation) and the PO statistic Rzx = L32 L22^T."""

    Th: np.ndarray
    S: np.ndarray
    Rzx: np.ndarray
    lf: int

    def step(self, de, dy, dp, lam):
        res = K.rls_step(self.Th, self.S, de, np.concatenate((dy, dp)), lam)
        z, xi = res[: self.lf], res[self.lf :]
        K.rank1_update(self.Rzx, z, xi, lam)
        return z, xi

    def refactor(self):
        return None  # nothing propagated as an inverse

    def statistic(self):
        return self.Rzx

    def h_for_bd(self, lf):
        return self.Th[:lf]


@dataclass
class EIVPMPropagator:
    """Extended-IV propagator: F = sum z_1 xi^T, G = sum z_2 xi^T and Prop^T = G F^T (F F^T)^-1
    solved exactly every sample (:func:`~auvsid.recursive.kernels.propagator_solve`)."""

    F: np.ndarray
    G: np.ndarray
    Prop: np.ndarray

    def step(self, z1, z2, xi, lam):
        K.rank1_update(self.F, z1, xi, lam)
        K.rank1_update(self.G, z2, xi, lam)
        self.Prop = K.propagator_solve(self.F, self.G)

    def gamma(self, est):
        st = est._st
        return gamma_from_propagator(self.Prop, st.sel, st.comp)

    def refactor(self):
        return None


@dataclass
class BasicIVPropagator:
    """Exactly determined IV propagator (seed eq. 34 with forgetting), n instruments W^T phi."""

    Wc: np.ndarray
    Rinv: np.ndarray
    Prop: np.ndarray
    Fx: np.ndarray
    Gx: np.ndarray

    def step(self, z1, z2, xi, lam):
        gam = self.Wc.T @ xi
        K.basic_iv_step(self.Prop, self.Rinv, z1, z2, gam, lam)
        K.rank1_update(self.Fx, z1, gam, lam)
        K.rank1_update(self.Gx, z2, gam, lam)

    def gamma(self, est):
        st = est._st
        return gamma_from_propagator(self.Prop, st.sel, st.comp)

    def refactor(self):
        """Exact Rinv = (sum z_1 gamma^T)^{-1} and Prop^T from the stored products (LU)."""
        try:
            self.Rinv = np.linalg.inv(self.Fx)
        except np.linalg.LinAlgError:
            return
        self.Prop = self.Gx @ self.Rinv


@dataclass
class CorrelationPropagator:
    """O3: the exact SVD of the IV statistic every sample, mapped to the fixed coordinates."""

    def step(self, z1, z2, xi, lam):
        return None

    def gamma(self, est):
        st = est._st
        U = np.linalg.svd(st.obs.statistic(), full_matrices=False)[0][:, : est.order_]
        return U @ np.linalg.inv(U[st.sel])  # Gamma <- Gamma (S_sel Gamma)^-1

    def refactor(self):
        return None


@dataclass
class OutputErrorBD:
    """Recursive output-error (B, D, d0) given the current (A, C): theta, its covariance and
    the filter bank W (:func:`~auvsid.recursive.kernels.oe_step`)."""

    theta: np.ndarray
    P: np.ndarray
    W: np.ndarray


@dataclass
class PMEIVState:
    """Everything PM-EIV carries from one sample to the next (O(1) in the samples)."""

    centring: Centring
    obs: IVObservation | POObservation
    prop: EIVPMPropagator | BasicIVPropagator | CorrelationPropagator
    sel: np.ndarray
    comp: np.ndarray
    gamma: np.ndarray | None = None
    A: np.ndarray | None = None
    C: np.ndarray | None = None
    t_refactor: int = 0
    oe: OutputErrorBD | None = None


class PMEIV(RecursiveEstimator):
    """Recursive PM-EIV: errors-in-variables subspace identification sample by sample.

    Parameters
    ----------
    order : int, optional
        State dimension n; None takes the order the batch warm start chooses.
    horizon : int
        Future horizon f (block rows of the observation vector, lf = l f).
    past : int, optional
        Past horizon p of the instruments phi = [e_p; y_p] (default ``horizon``); needs
        p (r + l) >= r f + n (Chou & Verhaegen 1997).
    forgetting : float
        Forgetting factor lambda in (0, 1]; memory 1/(1 - lambda) must be several times the
        instrument dimension.
    harmonics, feedback_harmonics : int, optional
        Hammerstein bases (input basis, deflated feedback basis), fixed at initialisation.
    observation : {"iv", "po"}
        "iv": O2, IV-based observation vector (consistent under input noise, needs a coloured
        input); "po": O1 as RLS with the projected instrument (clean, possibly white inputs).
    propagator : {"eivpm", "basic_iv", "correlation"}
        Propagator update: extended IV, solved exactly by QR every sample (default),
        exactly determined IV (seed eq. 34,
        n instruments W^T phi with W fixed at initialisation), or the exact SVD of the IV
        statistic mapped to the fixed coordinates (O3, the reference: equals batch EIV at
        forgetting 1).
    bd : {"nullspace", "output_error"}
        M/N route: the null-space equations with H (consistent under EIV, but
        ill-posed with weak instruments, e.g. Hammerstein bases under input noise), or the
        recursive output-error regression given the current (A, C) (every sample,
        ~3 l (n r_e)^2 flops, slightly biased under input noise), with a constant output offset.
    bd_every : int
        Refresh (M, N) by the null-space route every this many samples.
    refactor_every : int
        Recompute the inverse correlation matrices from the stored products every this many
        samples: H_IV and (S_e S_e^T)^{-1} by Householder QR of S_e^T (cost about
        2 nxi (r f)^2 flops each time); 0 disables it.
    regularization : float
        Explicit ridge of the IV regression H_IV (``observation="iv"``):
        H = (S_y S_e^T + delta H_old)(S_e S_e^T + delta I)^{-1}, a Tikhonov prior centred
        at the H of the last refactorisation, with delta = regularization *
        trace(S_e S_e^T) / (r f) on the initial window (default 1e-5).  It bounds the
        condition number of the propagated inverse at about r f / regularization, so that
        the rank-2 recursion does not amplify rounding where the instruments are weak (the
        high harmonics of a Hammerstein basis: there the unregularised products reach
        condition ~1e12); it acts only on directions the instruments barely see and leaves
        noise-free data exact.  0 gives the plain extended-IV estimate (forgetting 1 then
        equals batch EIV exactly).
    stable : bool
        Guarantee a stable A every sample: Maciejowski's LS Gamma A = [Gamma_down; 0] on an
        orthonormal basis Q of the current Gamma (Maciejowski 1995; ``dmodpo`` 'stable'), mapped to
        the fixed coordinates by the similarity Gamma = Q R_q.
    input_noise_std : float or array_like (m,), optional
        Input-noise std: de-attenuate the input-basis columns of M and N.
    seed_literal, basis_kind, margin, input_limits, feedthrough, scale, center
        As in :class:`~auvsid.identify.EIVMOESP` (all frozen at initialisation).

    change_detection : ChangeDetection, optional
        Residual CUSUM with restart from a batch fit on the samples after an alarm
        (:class:`~auvsid.recursive.ChangeDetection`); None (default) is plain forgetting.

    Attributes
    ----------
    model_ : HammersteinModel
        Current model: A, C from this sample; M, N as of the last null-space refresh (every
        ``bd_every`` samples) or, with ``bd="output_error"``, from this sample.
    eigenvalues_ : ndarray (n,)
    A_, C_ : current matrices in the fixed state coordinates
    order_, horizon_, past_ : int
    selection_ : ndarray (n,)
        Rows of Gamma_f that define the state coordinates (x_s = Gamma_1 x).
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
    _parameter_constraints: dict = {
        **RecursiveEstimator._parameter_constraints,
        "observation": [StrOptions(OBSERVATIONS)],
        "propagator": [StrOptions(PROPAGATORS)],
        "bd": [StrOptions(BD_ROUTES)],
        "refactor_every": [Interval(Integral, 0, None)],
        "regularization": [Interval(Real, 0, None)],
        "stable": ["boolean"],
        "input_noise_std": [Interval(Real, 0, None), ArrayLike(nonnegative=True, ndim=1), None],
    }

    def __init__(self, order=None, *, horizon=3, past=None, forgetting=0.999, harmonics=None,
                 feedback_harmonics=None, observation="iv", propagator="eivpm", bd="nullspace",
                 bd_every=50,
                 refactor_every=500, regularization=1e-5, stable=False, input_noise_std=None,
                 seed_literal=False,
                 basis_kind="fourier", margin=0.2, input_limits=None, feedthrough="auto",
                 scale=True, center=True, change_detection=None):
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
        self.regularization = regularization
        self.stable = stable
        self.input_noise_std = input_noise_std
        self.seed_literal = seed_literal
        self.basis_kind = basis_kind
        self.margin = margin
        self.input_limits = input_limits
        self.feedthrough = feedthrough
        self.scale = scale
        self.center = center
        self.change_detection = change_detection

    # ------------------------------------------------------------------ set-up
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
                             f"past*(r+l) > r*horizon (r={r}, l={l})")
        if nc < 2 * (rf + nxi):
            raise InputError(
                f"initial window too short: {N} samples give {nc} Hankel columns, need at "
                f"least {2 * (rf + nxi)} (rule of thumb 10*(r f + dim phi) = "
                f"{10 * (rf + nxi)})")
        # batch warm start on the window: order and the initial model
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
        # exponentially weighted window sums (the state the recursion would reach), centred
        Ef = hankel_rows(e, p, f, 0, nc)
        Yf = hankel_rows(y, p, f, 0, nc)
        Ph = np.hstack([hankel_rows(e, 0, p, 0, nc), hankel_rows(y, 0, p, 0, nc)])
        w, W, m_e = weighted_columns(Ef, lam)
        m_y = (w @ Yf) / W
        m_p = (w @ Ph) / W
        De, Dy, Dp = Ef - m_e, Yf - m_y, Ph - m_p
        centring = Centring(W, m_e, m_y, m_p)
        if self.observation == "iv":
            Se = (De * w[:, None]).T @ Dp  # S_e phi (rf x nxi)
            Sy = (Dy * w[:, None]).T @ Dp
            what = ("S_e phi S_e phi^T (future inputs vs the past instruments: is the input "
                    "coloured?)")
            if self.seed_literal:  # the literal bases repeat a constant
                what += (" -- with seed_literal=True every basis keeps its constant term, so "
                         "the lifted input has identical constant rows")
            Gm = Se @ Se.T
            MinvH = _inv_spd(Gm, what)  # clear error instead of 'Singular matrix'
            obs = IVObservation(H=(MinvH @ (Se @ Sy.T)).T, MinvH=MinvH, Se=Se, Sy=Sy)
            obs.refactor()  # the window's H by QR (conditioning kappa(S_e), not its square)
            obs.ridge = float(self.regularization) * float(np.trace(Gm)) / Gm.shape[0]
            obs.refactor()  # the prior at that H: same H, (S_e S_e^T + delta I)^{-1}
            Zs = obs.statistic()
            Xi = Dp  # instrument columns
            Zc = Dy - De @ obs.H.T  # window observation vectors (a posteriori)
        else:
            Gm = (De * w[:, None]).T @ De
            Th = np.linalg.lstsq(De * np.sqrt(w)[:, None],
                                 np.hstack([Dy, Dp]) * np.sqrt(w)[:, None], rcond=None)[0].T
            try:
                S = K.sqrt_factor(Gm)
            except np.linalg.LinAlgError:
                raise InputError("the future-input covariance is singular on the initial "
                                 "window: the input is not persistently exciting") from None
            res = np.hstack([Dy, Dp]) - De @ Th.T
            Zc, Xi = res[:, :lf], res[:, lf:]
            Zs = (Zc * w[:, None]).T @ Xi  # L32 L22^T (PO statistic)
            obs = POObservation(Th=Th, S=S, Rzx=Zs.copy(), lf=lf)
        U, sv, Vt = np.linalg.svd(Zs, full_matrices=False)
        sel, comp = select_rows(U[:, :n])  # fixed once
        self.selection_ = sel
        g1 = U[sel, :n]
        if np.linalg.cond(g1) > 1e8:
            warnings.warn(f"PMEIV: the selected rows of Gamma are nearly singular (cond "
                          f"{np.linalg.cond(g1):.2g}); the propagator will be noisy",
                          IdentificationWarning, stacklevel=4)
        if self.propagator == "eivpm":
            Fp = (Zc[:, sel] * w[:, None]).T @ Xi  # F = sum z_1 xi^T
            Gp = (Zc[:, comp] * w[:, None]).T @ Xi
            _inv_spd(Fp @ Fp.T, "F F^T of the propagator")  # identifiability check
            prop = EIVPMPropagator(F=Fp, G=Gp, Prop=K.propagator_solve(Fp, Gp))
        elif self.propagator == "basic_iv":
            Wc = Vt[:n].T.copy()  # n leading right singular vectors
            gam = Xi @ Wc
            Fx = (Zc[:, sel] * w[:, None]).T @ gam  # sum z_1 gamma^T
            Gx = (Zc[:, comp] * w[:, None]).T @ gam
            Rinv = np.linalg.inv(Fx)
            prop = BasicIVPropagator(Wc=Wc, Rinv=Rinv, Prop=Gx @ Rinv, Fx=Fx, Gx=Gx)
        else:
            prop = CorrelationPropagator()
        self._st = st = PMEIVState(centring=centring, obs=obs, prop=prop, sel=sel, comp=comp)
        st.gamma = prop.gamma(self)
        st.A, st.C = self._ac_now(st.gamma)
        if self.bd == "output_error":
            self._init_oe(e, y, lam)

    # ------------------------------------------------------------------ per sample
    def _step(self, be, by):
        st = self._st
        p = self.past_
        lam = self._lam_now()  # forgetting (raised after an alarm with action="forget")
        ef = be[p:].ravel()
        yf = by[p:].ravel()
        phi = np.concatenate((be[:p].ravel(), by[:p].ravel()))
        de, dy, dp = st.centring.deviations(ef, yf, phi, lam)
        z, xi = st.obs.step(de, dy, dp, lam)  # observation vector and instrument
        self._last_residual = z - st.gamma @ np.linalg.lstsq(st.gamma, z, rcond=None)[0] \
            if self._detecting else None
        st.prop.step(z[st.sel], z[st.comp], xi, lam)  # propagator
        st.t_refactor += 1
        if self.refactor_every and st.t_refactor >= self.refactor_every:
            st.t_refactor = 0
            st.obs.refactor()
            st.prop.refactor()
        st.gamma = st.prop.gamma(self)
        st.A, st.C = self._ac_now(st.gamma)
        if st.oe is not None:  # recursive output error; sample t = newest of the window
            K.oe_step(st.oe.theta, st.oe.P, st.oe.W, st.A, st.C, be[-1], by[-1],
                      self._tf["d_free"], lam)

    def _init_oe(self, e, y, lam):
        """Output-error normal equations over the window with the initial (A, C)
        (Verhaegen & Verdult 2007, §9.2.4.4), exponentially weighted; x0 is not estimated
        (its transient decays)."""
        from auvsid.kernels.bd import oe_regressors

        st = self._st
        A, C = st.A, st.C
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
        G += 1e-10 * np.trace(G) / p * np.eye(p)  # explicit ridge 1e-10 trace/p
        Poe = _inv_spd(G, "output-error normal matrix")
        st.oe = OutputErrorBD(theta=Poe @ b, P=Poe, W=np.ascontiguousarray(W))

    def _ac_now(self, gamma):
        l = self._tf["l"]
        if not self.stable:
            return K.ac_from_basis(gamma, l)  # shift invariance, QR least squares
        Q, Rq = np.linalg.qr(gamma)  # Gamma = Q R_q, Q orthonormal
        Aq = Q[:-l].T @ Q[l:]  # argmin ||Q A - [Q_down; 0]|| = Q_up^T Q_down (Maciejowski)
        return np.linalg.solve(Rq, Aq @ Rq), gamma[:l].copy()  # A = R_q^-1 A_Q R_q

    # ------------------------------------------------------------------ extraction
    def _ac(self):
        return self._st.A, self._st.C

    def _compute_bd(self):
        st = self._st
        if st.oe is not None:
            n, l = st.A.shape[0], st.C.shape[0]
            mask = self._tf["d_free"]
            r = mask.shape[0]
            th = st.oe.theta
            B = th[: n * r].reshape(r, n).T.copy()  # vec(B): index j n + i is B[i, j]
            D = np.zeros((l, r))
            nd = int(mask.sum())
            if nd:
                D[:, mask] = th[n * r : n * r + l * nd].reshape(nd, l).T
            return B, D, None
        gamma = st.gamma
        n = gamma.shape[1]
        Q = np.linalg.qr(gamma, mode="complete")[0]  # L = Gamma^perp
        H = st.obs.h_for_bd(gamma.shape[0])
        B, D = bd_nullspace(Q, n, H, gamma, self._tf["l"], H.shape[1] // self.horizon_,
                            self._tf["d_free"])  # Verhaegen & Verdult 2007, §9.6
        return B, D, None

    def _bd_stale(self):
        return self._st.oe is not None  # theta moves every sample

    def _offset(self):
        if self._st.oe is not None:
            return self._st.oe.theta[-self._tf["l"]:].copy()
        return None

    @property
    def singular_values_(self):
        """Singular values of the tracked IV statistic (online order monitoring)."""
        self._require_init("reading singular_values_")
        return np.linalg.svd(self._st.obs.statistic(), compute_uv=False)

    def _provenance(self):
        return {"method": "PMEIV", "observation": self.observation,
                "propagator": self.propagator, "horizon": self.horizon_, "past": self.past_,
                "selection": [int(i) for i in self.selection_],
                "harmonics": self.harmonics, "feedback_harmonics": self.feedback_harmonics}


def _inv_spd(G: np.ndarray, what: str) -> np.ndarray:
    """Inverse of a symmetric positive definite matrix by Cholesky, with a clear error.

    If G is not numerically positive definite (weak instruments: the high harmonics of a
    Hammerstein basis under EIV noise), a ridge 1e-10 trace(G)/d is added with a warning
    (the delta-regularised start of RLS, Ljung & Soderstrom 1983, whose effect decays with
    the forgetting).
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
                      f"{ridge:.3g} was added (fewer harmonics or a longer memory strengthen the "
                      "instruments)",
                      IdentificationWarning, stacklevel=4)
    Li = np.linalg.inv(L)
    return Li.T @ Li
