"""What the data determine: noise levels, the scaled Fisher information and its SVD, named
combinations, the choice of an identifiable free set, and the manoeuvre that would determine
the rest (``docs/theory/calibration.md``).

All functions are pure (arrays in, arrays and plain data out). The Jacobian they take is the
noise-scaled, parameter-scaled one: row = one measured sample of one channel divided by that
channel's noise level, column = d/dz of a coefficient theta = theta_prior + s z with s the
prior's magnitude, so a singular value s_i says that the data fix the relative change along
v_i to about 1/s_i (one standard deviation, white noise at the stated level; Ljung 1999,
*System Identification*, §9.2).
"""

from __future__ import annotations

import re

import numpy as np

__all__ = [
    "DETERMINED",
    "LOADING_TOL",
    "combination_text",
    "identifiability",
    "noise_levels",
    "project_out",
    "select_free",
    "suggest_manoeuvre",
]

#: a direction is determined when its singular value is at least this: the data fix the
#: relative change of the coefficients along it to 1/DETERMINED = 10 % (one sigma) or better
DETERMINED = 10.0
#: a coefficient is identifiable when the norm of its unit vector's part in the undetermined
#: directions is at most this (holding those directions at the prior then moves it by at most
#: LOADING_TOL times the norm of the relative deviation)
LOADING_TOL = 1e-3
#: singular values below this fraction of the largest are numerically zero
RCOND = 1e-9


def noise_levels(y, groups=None, *, floor_fraction=0.01, abs_floor=1e-6):
    """Robust noise level of each channel from its second differences.

    sigma_j = 1.4826 MAD(Delta^2 y_j) / sqrt(6): for white noise of standard deviation sigma
    the second difference has standard deviation sqrt(6) sigma, and the MAD ignores the
    smooth part and outliers (Rousseeuw & Croux 1993). It is floored at ``floor_fraction``
    of the largest standard deviation among the channels of its group (channels of one
    sensor and unit: a noise-free log then weighs its channels like a sensor of that
    resolution would) and at ``abs_floor``.

    Parameters
    ----------
    y : ndarray (N, l)
    groups : sequence of hashable, length l, optional
        Group of each channel (default: each channel its own group).

    Returns
    -------
    ndarray (l,)
    """
    y = np.asarray(y, dtype=float)
    d2 = np.diff(y, n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    sig = 1.4826 * mad / np.sqrt(6.0)
    sd = y.std(axis=0)
    groups = list(range(y.shape[1])) if groups is None else list(groups)
    top = {g: max(sd[j] for j in range(y.shape[1]) if groups[j] == g) for g in set(groups)}
    floor = np.array([floor_fraction * top[g] for g in groups])
    return np.maximum(np.maximum(sig, floor), abs_floor)


def project_out(Jc, Jn):
    """Jc with the span of the nuisance columns Jn removed: (I - Q Q^T) Jc, Q an orthonormal
    basis of range(Jn) (the coefficients' information with the nuisance parameters
    estimated along; Schur complement of the Fisher information).

    Parameters
    ----------
    Jc : ndarray (n, p)
    Jn : ndarray (n, q)

    Returns
    -------
    ndarray (n, p)
    """
    if Jn.shape[1] == 0:
        return Jc.copy()
    U, s, _ = np.linalg.svd(Jn, full_matrices=False)
    keep = s > RCOND * max(s[0], 1e-300)
    Q = U[:, keep]
    return Jc - Q @ (Q.T @ Jc)


def identifiability(J, names):
    """SVD of the scaled Jacobian: the determined and undetermined directions.

    Parameters
    ----------
    J : ndarray (n, p)
        Noise- and parameter-scaled Jacobian of the coefficients (nuisance projected out).
    names : list of str, length p

    Returns
    -------
    dict
        ``singular_values`` (p,), ``V`` (p, p) right singular vectors in columns,
        ``determined`` (p,) bool per direction, ``null`` (p, k) the undetermined directions,
        ``loading`` (p,) norm of each coefficient's part in them, ``identifiable`` (p,) bool,
        ``combinations`` list of dicts (``singular_value``, ``weights`` name -> weight,
        ``text``) for the undetermined directions, weakest first.
    """
    J = np.asarray(J, dtype=float)
    p = J.shape[1]
    Rq = np.linalg.qr(J, mode="r") if J.shape[0] > p else J
    _, s, Vt = np.linalg.svd(Rq, full_matrices=True)
    s = np.r_[s, np.zeros(p - s.size)]
    V = Vt.T
    smax = s[0] if s.size and s[0] > 0 else 0.0
    det = (s >= DETERMINED) & (s > RCOND * smax)
    null = V[:, ~det]
    loading = np.sqrt(np.sum(null**2, axis=1)) if null.shape[1] else np.zeros(p)
    ident = loading <= LOADING_TOL
    combos = []
    for i in np.flatnonzero(~det)[::-1]:
        w = _normalised(V[:, i])
        weights = {names[j]: float(w[j]) for j in np.argsort(-np.abs(w)) if abs(w[j]) >= 0.05}
        combos.append({"singular_value": float(s[i]), "weights": weights,
                       "text": combination_text(weights)})
    return {"singular_values": s, "V": V, "determined": det, "null": null,
            "loading": loading, "identifiable": ident, "combinations": combos}


def _normalised(v):
    k = int(np.argmax(np.abs(v)))
    return v / v[k]


def combination_text(weights: dict) -> str:
    """``"+1.00 dθ/θ[a] -0.98 dθ/θ[b]"``: the relative changes the data cannot see."""
    return " ".join(f"{w:+.2f} d({n})/|{n}|" for n, w in weights.items())


def select_free(J, names, *, threshold=DETERMINED):
    """The identifiable subset of candidate coefficients by column-pivoted QR.

    Columns are taken in the order of the pivoted QR factorisation (Businger & Golub 1965)
    while each new column's information beyond the ones already taken, |R_kk|, is at least
    ``threshold``; the rest are left at the prior.

    Parameters
    ----------
    J : ndarray (n, p)
        Noise- and parameter-scaled Jacobian of the candidates (nuisance projected out).
    names : list of str, length p

    Returns
    -------
    chosen : list of str
        In the candidates' order.
    info : dict
        ``pivot_order`` (names in pivot order) and ``r_diag`` (|R_kk| in that order).
    """
    from scipy.linalg import qr

    J = np.asarray(J, dtype=float)
    if J.shape[1] == 0:
        return [], {"pivot_order": [], "r_diag": []}
    _, R, piv = qr(J, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    d = np.r_[d, np.zeros(J.shape[1] - d.size)]
    smax = d[0] if d[0] > 0 else 1.0
    k = 0
    while k < len(d) and d[k] >= threshold and d[k] > RCOND * smax:
        k += 1
    take = set(int(j) for j in piv[:k])
    chosen = [n for j, n in enumerate(names) if j in take]
    return chosen, {"pivot_order": [names[int(j)] for j in piv],
                    "r_diag": [float(x) for x in d]}


_DOF = ("surge", "sway", "heave", "roll", "pitch", "yaw")
_DOF_TEXT = (
    "speed steps: propeller-speed steps between several levels (the acceleration after each "
    "step separates surge added mass from drag and thrust, the steady speeds drag from the "
    "thrust map)",
    "turns with sway logged: rudder zig-zags or turning circles with large rudder at two "
    "speeds (sway is excited only through the turn)",
    "pitch manoeuvres with heave logged: stern-plane zig-zags (depth changes) at two speeds",
    "roll excitation: propeller-speed steps (the propeller torque rolls the vehicle) and "
    "turns, with the roll rate logged",
    "stern-plane zig-zag in pitch at two or more speeds (the speed dependence separates the "
    "u^2-scaled stern-plane lift from the pitch damping)",
    "rudder zig-zag in yaw at two or more speeds (the speed dependence separates the "
    "u^2-scaled rudder lift from the linear yaw damping)",
)
_DOF_KEYS = {"X": 0, "Y": 1, "Z": 2, "K": 3, "M": 4, "N": 5}


def suggest_manoeuvre(name: str, fin_dof: dict | None = None) -> str:
    """The manoeuvre that would determine coefficient ``name`` (a dotted coefficient name).

    Parameters
    ----------
    name : str
    fin_dof : dict, optional
        Actuator name -> index of the degree of freedom its lift mainly drives (a rudder 5,
        a stern plane 4), for the fin coefficients.

    Returns
    -------
    str
    """
    m = re.fullmatch(r"(added_mass\.diagonal|damping\.linear|damping\.speed_fade)\[(\d)\]",
                     name)
    if m:
        i = int(m.group(2))
        extra = ""
        if m.group(1).startswith("added_mass"):
            extra = ("; rigid-body inertia and added mass enter as their sum, so free only "
                     "one of the pair")
        return f"{_DOF[i]}: {_DOF_TEXT[i]}{extra}"
    m = re.fullmatch(r"hydrodynamics\.([XYZKMN])_.*", name)
    if m:
        i = _DOF_KEYS[m.group(1)]
        return f"{_DOF[i]}: {_DOF_TEXT[i]}, with larger amplitudes (quadratic terms)"
    if name.startswith("rigid_body."):
        return ("rigid-body mass and inertia enter with the added mass as their sum and with "
                "the weight through the restoring forces: weigh the vehicle (or take the CAD "
                "model) and calibrate the added mass")
    if name.startswith("lift_drag."):
        return ("hull lift and drag: speed steps (drag) and pitch manoeuvres at several "
                "angles of attack and two speeds (lift)")
    if name.startswith("cross_flow."):
        return "cross-flow drag: tight turning circles (large sway and yaw rate) at two speeds"
    m = re.fullmatch(r"actuators\.([^.]+)\.(.+)", name)
    if m:
        act, key = m.group(1), m.group(2)
        if key.startswith("time_constant"):
            return (f"{act} lag: fast command steps of {act} (faster than its time constant) "
                    "with the response logged at ten or more samples per time constant")
        if key.startswith("map."):
            return (f"{act} thrust map: steps of {act} between several levels, held until the "
                    "speed is steady (the steady speeds give the map, the transients the "
                    "added mass)")
        if fin_dof and act in fin_dof:
            i = fin_dof[act]
            return f"{act} ({_DOF[i]}): {_DOF_TEXT[i]}"
        return (f"{act}: zig-zag of {act} at two or more speeds (its u^2-scaled force against "
                "the damping of the motion it drives)")
    return ("a manoeuvre that excites it: steps or multisines on every actuator at several "
            "speeds")
