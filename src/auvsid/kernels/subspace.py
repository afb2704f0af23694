"""Subspace statistics read from the compressed R factor.

Every method first compresses its block-Hankel data with :func:`auvsid.kernels.qr.compress`
(column order given by the ``*_blocks`` helpers below), then reads its statistics from R:

- MOESP ordinary / PI / PO (Verhaegen & Dewilde 1992, Verhaegen 1994; docs/theory/moesp.md):
  LQ blocks L = R^T;
- Chou-Verhaegen EIV (Chou & Verhaegen 1997; docs/theory/eiv.md): products with the past
  instruments, read from R and compressed again (Delft ``dordeiv``);
- PBSID (predictor-based, Chiuso 2007 / van Wingerden PBSIDopt ``dordvarx``/``dmodx``;
  docs/theory/pbsid.md): a VARX regression and a state sequence, all as linear maps of one
  past window.

The functions only take R and dimensions, so a recursive estimator that maintains R (or the
same products) reuses them unchanged (docs/theory/recursive.md).
Columns: r inputs (r = r_e for a lifted Hammerstein model), l outputs, future horizon f,
past horizon p.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "VARIANTS",
    "moesp_blocks",
    "moesp_statistics",
    "eiv_statistics",
    "pbsid_blocks",
    "pbsid_statistics",
    "pbsid_system",
    "pbsid_fit_from_r",
    "ls_from_r",
    "canonical_correlations",
    "iv_from_r",
]

VARIANTS = ("ordinary", "pi", "po")


def _regress(R11: np.ndarray, R12: np.ndarray) -> np.ndarray:
    """X with R11 X = R12 for an upper-triangular R11 (least squares if it is singular)."""
    d = np.abs(np.diag(R11))
    if d.size and d.min() > 1e-13 * d.max():
        from scipy.linalg import lapack  # here, not at import (scipy.linalg is slow to load)

        X, info = lapack.dtrtrs(R11, R12, lower=0)[:2]
        if info == 0:
            return X
    return np.linalg.lstsq(R11, R12, rcond=None)[0]


def moesp_blocks(e: np.ndarray, y: np.ndarray, f: int, p: int, variant: str):
    """Blocks (for :func:`~auvsid.kernels.qr.compress`) and N_c of a MOESP-family method.

    Column order of R: [E_f, E_p, Y_p, Y_f] for PO (also used by EIV), [E_f, E_p, Y_f] for PI,
    [E_f, Y_f] for ordinary (p = 0).  Hankel column tau has past samples tau..tau+p-1 and
    future samples tau+p..tau+p+f-1.

    Examples
    --------
    >>> e = np.zeros((20, 1)); y = np.zeros((20, 2))
    >>> blocks, nc = moesp_blocks(e, y, 3, 3, "po")
    >>> nc, [b[1:] for b in blocks]
    (15, [(3, 3), (0, 3), (0, 3), (3, 3)])
    """
    N = e.shape[0]
    if variant == "ordinary":
        return [(e, 0, f), (y, 0, f)], N - f + 1
    if variant == "pi":
        return [(e, p, f), (e, 0, p), (y, p, f)], N - p - f + 1
    if variant == "po":
        return [(e, p, f), (e, 0, p), (y, 0, p), (y, p, f)], N - p - f + 1
    raise ValueError(f"unknown MOESP variant {variant!r}; choose one of {VARIANTS}")


def moesp_statistics(R: np.ndarray, r: int, l: int, f: int, p: int, variant: str) -> dict:
    """Column-space statistic and H_hat of ordinary / PI / PO-MOESP from the R factor.

    Parameters
    ----------
    R : ndarray, shape (K, K)
        From :func:`~auvsid.kernels.qr.compress` of :func:`moesp_blocks` (same variant).
    r, l, f, p : int
        Inputs, outputs, future and past horizon.
    variant : {"ordinary", "pi", "po"}

    Returns
    -------
    dict with
        ``U`` (l f, l f): left singular vectors (first n span col(Gamma_f));
        ``sv`` (k,): singular values;
        ``H`` (l f, r f): regression matrix of Y_f on E_f (the input of B/D Route 1).

    Notes
    -----
    Ordinary: SVD of L22 (Verhaegen & Dewilde 1992).  PI/PO: SVD of L32, since
    Y_f Pi^perp_{E_f} Z_p^T = L32 L22^T (Verhaegen 1994).  H_hat = L21 L11^{-1} (ordinary); for
    PI and PO the E_f block of the joint regression of Y_f on [E_f; Z_p] (the note's
    L31 L11^{-1} less the part Z_p explains), which is far less sensitive to the error of
    U_n^perp with coloured inputs (measured on the DaISy CD-player data).
    """
    rf, lf = r * f, l * f
    yf = slice(R.shape[0] - lf, R.shape[0])
    if variant == "ordinary":
        stat = R[rf:, yf].T  # L22 = R22^T
    elif variant in ("pi", "po"):
        stat = R[rf : R.shape[0] - lf, yf].T  # L32 = (R[Z, Y_f])^T, lf x dim Z
    else:
        raise ValueError(f"unknown MOESP variant {variant!r}; choose one of {VARIANTS}")
    U, sv, _ = np.linalg.svd(stat, full_matrices=True)
    if not rf:
        H = np.zeros((lf, 0))
    elif variant == "ordinary":
        H = _regress(R[:rf, :rf], R[:rf, yf]).T  # L21 L11^{-1}
    else:
        # E_f coefficient of the joint regression of Y_f on [E_f; Z_p]: L31 L11^{-1} minus the
        # part explained by Z_p.  The state X_f is (nearly) a linear function of Z_p, so the
        # Gamma T term of L31 L11^{-1}, which L^T annihilates only up to the error of U_n^perp,
        # is left out; noise-free both are exact for route 1.
        k = R.shape[0] - lf
        H = _regress(R[:k, :k], R[:k, yf])[:rf].T
    return {"U": U, "sv": sv, "H": H}


def eiv_statistics(R: np.ndarray, r: int, l: int, f: int, p: int, n_cols: int) -> dict:
    """Chou-Verhaegen EIV statistics (Chou & Verhaegen 1997) from the PO-ordered R factor.

    Parameters
    ----------
    R : ndarray, shape (K, K)
        From :func:`moesp_blocks` with ``variant="po"``: columns [E_f, E_p, Y_p, Y_f].
    r, l, f, p : int
    n_cols : int
        N_c, for the 1/N_c normalisation of the products.

    Returns
    -------
    dict with ``U`` (l f, l f), ``sv``, ``H`` (l f, r f) = R21 R11^{-1}, and
    ``input_rank_ratio``: sigma_min/sigma_max of R11, and ``input_predictability``: the
    largest canonical correlation between E_f and Z_p -- O(N_c^{-1/2}) for a white input,
    which the method cannot use (docs/theory/eiv.md).

    Notes
    -----
    P_u = E_f Z_p^T / N_c and P_y = Y_f Z_p^T / N_c (step 2) are read from R:
    X Z^T = R[:, X]^T R[:, Z].  The LQ [P_u; P_y] = [R11 0; R21 R22][Q1; Q2] (step 3, seed
    eq. 22) is the QR of the transpose; col(R22) -> col(Gamma_f) (step 4).
    """
    rf, lf = r * f, l * f
    K = R.shape[0]
    Z = slice(rf, K - lf)  # [E_p, Y_p]
    F = np.r_[0:rf, K - lf : K]  # [E_f, Y_f]
    P = (R[:, F].T @ R[:, Z]) / max(n_cols, 1)  # [P_u; P_y], (rf + lf) x dim Z
    Rt = np.linalg.qr(P.T, mode="r")  # P = Rt^T Q^T, i.e. L = Rt^T
    L = Rt.T  # (rf + lf) x min(dim Z, rf + lf)
    R11, R21, R22 = L[:rf, :rf], L[rf:, :rf], L[rf:, rf:]
    U, sv, _ = np.linalg.svd(R22, full_matrices=True)
    if rf:
        H = np.linalg.lstsq(R11.T, R21.T, rcond=None)[0].T  # R21 R11^{-1}
        s11 = np.linalg.svd(R11, compute_uv=False)
        ratio = float(s11[-1] / s11[0]) if s11[0] > 0 else 0.0
    else:
        H, ratio = np.zeros((lf, 0)), 1.0
    cc = canonical_correlations(R, np.arange(rf), np.arange(rf, K - lf)) if rf else np.ones(1)
    return {"U": U, "sv": sv, "H": H, "input_rank_ratio": ratio,
            "input_predictability": float(cc[0])}


def canonical_correlations(R: np.ndarray, a, b) -> np.ndarray:
    """Canonical correlations (cosines of the principal angles) between data columns a and b.

    Read from the R factor: the data columns are Q R[:, a] and Q R[:, b] with orthonormal Q,
    so the angles are those between the column spaces of R[:, a] and R[:, b].

    >>> X = np.random.default_rng(0).standard_normal((200, 3))
    >>> R = np.linalg.qr(np.hstack([X, X[:, :1]]), mode="r")
    >>> bool(abs(canonical_correlations(R, [0, 1, 2], [3])[0] - 1) < 1e-12)
    True
    """
    def basis(X):  # orthonormal basis of the numerical column space (rank-revealing SVD)
        u, s, _ = np.linalg.svd(X, full_matrices=False)
        return u[:, s > (s[0] if s.size else 0.0) * 1e-10]

    qa, qb = basis(R[:, a]), basis(R[:, b])
    if qa.shape[1] == 0 or qb.shape[1] == 0:
        return np.zeros(1)
    return np.linalg.svd(qa.T @ qb, compute_uv=False)


# --------------------------------------------------------------------------- PBSID


def pbsid_blocks(e: np.ndarray, y: np.ndarray, p: int):
    """Blocks and N_c for PBSID: one window W(k) = [z(k-p); ...; z(k)], z = [e; y].

    Column order of R: z(k-p), ..., z(k-1) (the past), then e(k), then y(k).
    """
    z = np.hstack([e, y])
    return [(z, 0, p + 1)], e.shape[0] - p


def pbsid_statistics(R: np.ndarray, r: int, l: int, f: int, p: int, d_free) -> dict:
    """VARX step and the singular values of Gamma_f K_p Z_p (predictor-based SID).

    The one-step predictor y(k) = sum_b Theta_b z(k-p+b) + D e(k) + eps(k) (Theta_b =
    C Abar^{p-1-b} Btilde, Abar = A - K C, Btilde = [B - K D, K]) is regressed on the past
    window only, so output feedback enters only through the past (closed loop allowed).
    With ``d_free`` False for a column, its current value is left out (D[:, j] = 0, the N2 = 0
    constraint for feedback features, docs/theory/hammerstein.md).

    Returns
    -------
    dict with ``Theta`` (l, (r+l) p), ``GK`` (l f, (r+l) p) = Gamma_f K_p (Abar^p ~ 0),
    ``U`` (l f, l f) and ``sv`` of GK Z_p, and ``mask`` (d_free as array).
    """
    from auvsid.kernels.bd import _free_mask

    mask = _free_mask(d_free, r)
    q = r + l
    dz = q * p
    reg = np.r_[0:dz, dz + np.flatnonzero(mask)]
    tgt = np.arange(dz + r, dz + q)
    theta = np.linalg.lstsq(R[:, reg], R[:, tgt], rcond=None)[0].T  # l x (dz + r_free)
    Th = theta[:, :dz]
    GK = np.zeros((l * f, dz))
    for i in range(f):  # row block i: C Abar^i [Abar^{p-1} Bt, ..., Bt], powers >= p dropped
        for j in range(i, p):
            b = j - i
            GK[i * l : (i + 1) * l, j * q : (j + 1) * q] = Th[:, b * q : (b + 1) * q]
    U, sv, _ = np.linalg.svd(GK @ R[:, :dz].T, full_matrices=True)  # (GK Z)(GK Z)^T
    return {"Theta": theta, "GK": GK, "U": U, "sv": sv, "mask": mask}


def pbsid_system(R: np.ndarray, stats: dict, n: int, r: int, l: int, p: int):
    """(A, B, C, D, K) from the PBSID state sequence x(k) = S_n^{-1/2} U_n^T GK z_p(k).

    All regressions (y on [x, e_free], x(k+1) on [x, e, eps]) are least squares on linear maps
    of the compressed window, solved on R (no N-column matrix).

    Returns
    -------
    A (n, n), B (n, r), C (l, n), D (l, r), K (n, l)
    """
    q = r + l
    dz = q * p
    Kw = dz + q
    mask = stats["mask"]
    U, sv = stats["U"], stats["sv"]
    scale = 1.0 / np.sqrt(np.maximum(sv[:n], sv[0] * 1e-14))
    Kx = scale[:, None] * (U[:, :n].T @ stats["GK"])  # n x dz, x(k) = Kx z_p(k)
    Sx = np.zeros((n, Kw))
    Sx[:, :dz] = Kx
    Sx1 = np.zeros((n, Kw))
    Sx1[:, q : q + dz] = Kx  # x(k+1) uses z(k-p+1..k)
    Se = np.zeros((r, Kw))
    Se[:, dz : dz + r] = np.eye(r)
    Sy = np.zeros((l, Kw))
    Sy[:, dz + r :] = np.eye(l)
    Sef = Se[mask]
    reg = np.vstack([Sx, Sef])
    cd = np.linalg.lstsq(R @ reg.T, R @ Sy.T, rcond=None)[0].T  # y(k) = C x + D e_free
    C = cd[:, :n]
    D = np.zeros((l, r))
    D[:, mask] = cd[:, n:]
    Seps = Sy - C @ Sx - D[:, mask] @ Sef  # innovation eps(k)
    reg2 = np.vstack([Sx, Se, Seps])
    abk = np.linalg.lstsq(R @ reg2.T, R @ Sx1.T, rcond=None)[0].T  # x(k+1) = A x + B e + K eps
    A, B, Kg = abk[:, :n], abk[:, n : n + r], abk[:, n + r :]
    return A, B, C, D, Kg


def pbsid_fit_from_r(R, r, l, f, p, n, d_free=True):
    """Convenience: :func:`pbsid_statistics` then :func:`pbsid_system`; returns (A,B,C,D,K,sv)."""
    st = pbsid_statistics(R, r, l, f, p, d_free)
    return (*pbsid_system(R, st, n, r, l, p), st["sv"])


# --------------------------------------------------------------------------- regression


def ls_from_r(R: np.ndarray, reg, tgt, ridge: float = 0.0, ridge_weights=None) -> np.ndarray:
    """Least squares Theta (len(reg), len(tgt)) of data columns ``tgt`` on ``reg``, from R.

    ``ridge`` adds ridge * n_rows_equiv * diag(ridge_weights) to the normal equations; here
    the caller passes the scaled penalty directly (penalty rows sqrt(ridge * w) I).
    """
    X = R[:, reg]
    Y = R[:, tgt]
    if ridge > 0:
        w = np.ones(X.shape[1]) if ridge_weights is None else np.asarray(ridge_weights, float)
        X = np.vstack([X, np.diag(np.sqrt(ridge * w))])
        Y = np.vstack([Y, np.zeros((X.shape[1], Y.shape[1]))])
    return np.linalg.lstsq(X, Y, rcond=None)[0]


def iv_from_r(R: np.ndarray, inst, reg, tgt) -> np.ndarray:
    """(Extended) instrumental-variable estimate: argmin ||Z^T Phi Theta - Z^T Y||, from R."""
    Gzp = R[:, inst].T @ R[:, reg]
    Gzy = R[:, inst].T @ R[:, tgt]
    return np.linalg.lstsq(Gzp, Gzy, rcond=None)[0]
