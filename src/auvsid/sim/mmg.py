"""The MMG standard method: a 3-DOF (surge, sway, yaw) manoeuvring model of a single-screw,
single-rudder ship (KVLCC2 shipped as ``kvlcc2-mmg``).

H. Yasukawa and Y. Yoshimura, "Introduction of MMG standard method for ship maneuvering
predictions", J. Mar. Sci. Technol. 20 (2015) 37-52 ("Y&Y"). Origin at midship, x forward,
y starboard; u, v_m (sway velocity at midship), r; U = sqrt(u^2 + v_m^2), drift angle
beta = atan(-v_m/u), v' = v_m/U, r' = r L/U. The equations, term by term
(``docs/vehicles/kvlcc2.md`` has them with the table each coefficient comes from):

Equations of motion (Y&Y, motion equations at midship):

    (m + m_x) du/dt - (m + m_y) v_m r - x_G m r^2 = X_H + X_R + X_P
    (m + m_y) dv_m/dt + (m + m_x) u r + x_G m dr/dt = Y_H + Y_R
    (I_zG + x_G^2 m + J_z) dr/dt + x_G m (dv_m/dt + u r) = N_H + N_R

Hull: X_H = 1/2 rho L d U^2 X'_H, Y_H = 1/2 rho L d U^2 Y'_H, N_H = 1/2 rho L^2 d U^2 N'_H with

    X'_H = -R'_0 + X'_vv v'^2 + X'_vr v' r' + X'_rr r'^2 + X'_vvvv v'^4
    Y'_H = Y'_v v' + Y'_R r' + Y'_vvv v'^3 + Y'_vvr v'^2 r' + Y'_vrr v' r'^2 + Y'_rrr r'^3
    N'_H = N'_v v' + N'_R r' + N'_vvv v'^3 + N'_vvr v'^2 r' + N'_vrr v' r'^2 + N'_rrr r'^3

Propeller: X_P = (1 - t_P) rho n^2 D_P^4 K_T(J_P), K_T = k_0 + k_1 J_P + k_2 J_P^2,
J_P = u (1 - w_P)/(n D_P), 1 - w_P = (1 - w_P0)[1 + (1 - exp(-C_1 |beta_P|))(C_2 - 1)],
beta_P = beta - x'_P r' (C_2 by the sign of beta_P).

Rudder: X_R = -(1 - t_R) F_N sin(delta), Y_R = -(1 + a_H) F_N cos(delta),
N_R = -(x_R + a_H x_H) F_N cos(delta), F_N = 1/2 rho A_R U_R^2 f_alpha sin(alpha_R),
alpha_R = delta - atan(v_R/u_R), U_R^2 = u_R^2 + v_R^2,
u_R = epsilon u (1 - w_P) sqrt(eta {1 + kappa (sqrt(1 + 8 K_T/(pi J_P^2)) - 1)}^2 + 1 - eta),
eta = D_P/H_R, v_R = U gamma_R beta_R, beta_R = beta - l'_R r' (gamma_R by the sign of beta_R).

u_R is evaluated in the algebraically identical form
u_R = epsilon sqrt(eta (u_P + kappa (sqrt(u_P^2 + 8 K_T n^2 D_P^2/pi) - u_P))^2 + (1 - eta) u_P^2)
with u_P = u (1 - w_P), which stays finite at n = 0 and u_P = 0.

Steering gear: the rudder moves towards its command (clipped to +-limit) at the steering rate
at most (a rate-limited servo); over a step the rudder angle is linear in time, and the
hull-propeller-rudder equations are integrated by classical RK4 with that rudder angle. The
propeller rate n (rps) is a command held over the step (the MMG method takes n as given).

Every kernel is numba-compiled when numba is installed (:func:`auvsid._numba.njit`) and is
plain NumPy/Python otherwise (:func:`auvsid._numba.python_version` gives the uncompiled one).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError
from auvsid.sim.params import _check_keys

__all__ = [
    "KNOWN_SHIPS",
    "MMGShip",
    "PARAM_NAMES",
    "load_mmg",
    "load_vehicle_or_ship",
    "mmg_accelerations",
    "mmg_deriv",
    "mmg_forces",
    "mmg_simulate",
    "mmg_step",
    "rudder_update",
    "self_propulsion_rps",
    "straight_run_speed",
]

_VEH_DIR = Path(__file__).resolve().parent / "vehicles"
KNOWN_SHIPS = ("kvlcc2-mmg",)

#: the flat parameter vector of the kernels, in order (dimensional values, SI)
PARAM_NAMES = (
    "rho", "L", "d", "m", "I_zG", "x_G", "m_x", "m_y", "J_z",
    "R_0", "X_vv", "X_vr", "X_rr", "X_vvvv",
    "Y_v", "Y_r", "Y_vvv", "Y_vvr", "Y_vrr", "Y_rrr",
    "N_v", "N_r", "N_vvv", "N_vvr", "N_vrr", "N_rrr",
    "D_P", "x_P", "t_P", "w_P0", "k_0", "k_1", "k_2", "C_1", "C_2_pos", "C_2_neg",
    "A_R", "eta", "f_alpha", "t_R", "a_H", "x_H", "x_R", "epsilon", "kappa",
    "gamma_R_neg", "gamma_R_pos", "l_R", "delta_max", "delta_rate",
)
_I = {n: i for i, n in enumerate(PARAM_NAMES)}
(RHO, LPP, DRAFT, MASS, IZG, XG, MX, MY, JZ,
 R0, XVV, XVR, XRR, XVVVV, YV, YR, YVVV, YVVR, YVRR, YRRR,
 NV, NR, NVVV, NVVR, NVRR, NRRR,
 DP, XP, TP, WP0, K0, K1, K2, C1, C2P, C2N,
 AR, ETA, FALPHA, TR, AH, XH, XRUD, EPS, KAPPA, GRN, GRP, LR, DMAX, DRATE) = range(
    len(PARAM_NAMES))
N_PARAMS = len(PARAM_NAMES)


# --------------------------------------------------------------------------- kernels
@njit
def mmg_forces(p, u, vm, r, delta, n, out):
    """Total surge force X, sway force Y and yaw moment N about midship (Y&Y), into ``out`` (3,).

    Parameters
    ----------
    p : ndarray (N_PARAMS,)
        The flat parameter vector (:attr:`MMGShip.params`).
    u, vm, r : float
        Surge velocity, sway velocity at midship (m/s), yaw rate (rad/s).
    delta : float
        Rudder angle (rad), > 0 turns to starboard.
    n : float
        Propeller rate (rps), >= 0.
    out : ndarray (3,)
        X, Y (N), N (N m) = hull + propeller + rudder.
    """
    L = p[LPP]
    rho = p[RHO]
    U = math.sqrt(u * u + vm * vm)
    if U > 1e-12:
        vd = vm / U
        rd = r * L / U
        beta = math.atan2(-vm, u)  # drift angle
    else:
        vd = 0.0
        rd = 0.0
        beta = 0.0
    # hull (non-dimensional polynomials times 1/2 rho L d U^2)
    qh = 0.5 * rho * L * p[DRAFT] * U * U
    vd2 = vd * vd
    rd2 = rd * rd
    Xh = qh * (-p[R0] + p[XVV] * vd2 + p[XVR] * vd * rd + p[XRR] * rd2 + p[XVVVV] * vd2 * vd2)
    Yh = qh * (p[YV] * vd + p[YR] * rd + p[YVVV] * vd2 * vd + p[YVVR] * vd2 * rd
               + p[YVRR] * vd * rd2 + p[YRRR] * rd2 * rd)
    Nh = qh * L * (p[NV] * vd + p[NR] * rd + p[NVVV] * vd2 * vd + p[NVVR] * vd2 * rd
                   + p[NVRR] * vd * rd2 + p[NRRR] * rd2 * rd)
    # propeller: wake in manoeuvring, advance ratio, thrust
    beta_p = beta - p[XP] / L * rd
    c2 = p[C2P] if beta_p > 0.0 else p[C2N]
    one_wp = (1.0 - p[WP0]) * (1.0 + (1.0 - math.exp(-p[C1] * abs(beta_p))) * (c2 - 1.0))
    up = u * one_wp  # inflow speed to the propeller
    D = p[DP]
    if n > 0.0:
        J = up / (n * D)
        KT = p[K0] + p[K1] * J + p[K2] * J * J
    else:
        KT = 0.0
    Xp = (1.0 - p[TP]) * rho * n * n * D ** 4 * KT
    # rudder: effective inflow
    load = up * up + 8.0 * KT * n * n * D * D / math.pi  # u_P^2 (1 + 8 K_T / (pi J^2))
    slip = math.sqrt(load) if load > 0.0 else 0.0
    a = up + p[KAPPA] * (slip - up)
    eta = p[ETA]
    uR = p[EPS] * math.sqrt(eta * a * a + (1.0 - eta) * up * up)
    beta_r = beta - p[LR] / L * rd
    gam = p[GRN] if beta_r < 0.0 else p[GRP]
    vR = U * gam * beta_r
    alpha = delta - math.atan2(vR, uR)
    FN = 0.5 * rho * p[AR] * (uR * uR + vR * vR) * p[FALPHA] * math.sin(alpha)
    out[0] = Xh + Xp - (1.0 - p[TR]) * FN * math.sin(delta)
    out[1] = Yh - (1.0 + p[AH]) * FN * math.cos(delta)
    out[2] = Nh - (p[XRUD] + p[AH] * p[XH]) * FN * math.cos(delta)


@njit
def mmg_accelerations(p, u, vm, r, X, Y, N, out):
    """du/dt, dv_m/dt, dr/dt from the forces, solving Y&Y's equations of motion; ``out`` (3,)."""
    m = p[MASS]
    xg = p[XG]
    out[0] = (X + (m + p[MY]) * vm * r + xg * m * r * r) / (m + p[MX])
    # [[m + m_y, x_G m], [x_G m, I_zG + x_G^2 m + J_z]] [v_dot, r_dot] = [b1, b2]
    a11 = m + p[MY]
    a12 = xg * m
    a22 = p[IZG] + xg * xg * m + p[JZ]
    b1 = Y - (m + p[MX]) * u * r
    b2 = N - xg * m * u * r
    det = a11 * a22 - a12 * a12
    out[1] = (a22 * b1 - a12 * b2) / det
    out[2] = (a11 * b2 - a12 * b1) / det


@njit
def mmg_deriv(p, x, delta, n, out):
    """State derivative of x = [x0, y0, psi, u, v_m, r] (6,) with the rudder and rate given.

    x0, y0 is the midship position in the earth-fixed horizontal frame (x0 north, y0 east),
    psi the heading; out (6,) = [dx0, dy0, dpsi, du, dv_m, dr].
    """
    f = np.empty(3)
    acc = np.empty(3)
    mmg_forces(p, x[3], x[4], x[5], delta, n, f)
    mmg_accelerations(p, x[3], x[4], x[5], f[0], f[1], f[2], acc)
    c = math.cos(x[2])
    s = math.sin(x[2])
    out[0] = x[3] * c - x[4] * s
    out[1] = x[3] * s + x[4] * c
    out[2] = x[5]
    out[3] = acc[0]
    out[4] = acc[1]
    out[5] = acc[2]


@njit
def rudder_update(p, delta, cmd, h):
    """The rudder angle after one step h of the steering gear: towards the command (clipped to
    +-delta_max) by at most delta_rate h."""
    lim = p[DMAX]
    c = min(max(cmd, -lim), lim)
    dmax = p[DRATE] * h
    step = min(max(c - delta, -dmax), dmax)
    return delta + step


@njit
def mmg_step(p, h, x, delta0, delta1, n, out):
    """One RK4 step of the 6 motion states from x; the rudder goes linearly from delta0 to delta1.

    ``out`` (6,) receives the new state (it may be ``x`` itself).
    """
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    xt = np.empty(6)
    dm = 0.5 * (delta0 + delta1)
    mmg_deriv(p, x, delta0, n, k1)
    for i in range(6):
        xt[i] = x[i] + 0.5 * h * k1[i]
    mmg_deriv(p, xt, dm, n, k2)
    for i in range(6):
        xt[i] = x[i] + 0.5 * h * k2[i]
    mmg_deriv(p, xt, dm, n, k3)
    for i in range(6):
        xt[i] = x[i] + h * k3[i]
    mmg_deriv(p, xt, delta1, n, k4)
    for i in range(6):
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit
def mmg_simulate(p, h, x0, cmds, states, rudder):
    """A whole open-loop run: row k of ``states`` (N, 6) and ``rudder`` (N,) is the state and
    the rudder angle before command k; cmds (N, 2) = [delta_cmd (rad), n (rps)]. x0 (7,) is
    the initial [x0, y0, psi, u, v_m, r, delta]. Returns the state after the last step (7,)."""
    x = np.empty(6)
    for i in range(6):
        x[i] = x0[i]
    d = x0[6]
    for k in range(cmds.shape[0]):
        for i in range(6):
            states[k, i] = x[i]
        rudder[k] = d
        d1 = rudder_update(p, d, cmds[k, 0], h)
        mmg_step(p, h, x, d, d1, cmds[k, 1], x)
        d = d1
    end = np.empty(7)
    for i in range(6):
        end[i] = x[i]
    end[6] = d
    return end


# --------------------------------------------------------------------------- vehicle file
@dataclass(frozen=True, eq=False)
class MMGShip:
    """A loaded MMG ship (``[vehicle] model = "mmg3"`` file).

    Attributes
    ----------
    name, path : str
    params : ndarray (N_PARAMS,)
        Dimensional parameters in :data:`PARAM_NAMES` order (read-only).
    coefficients : dict
        The file's values by section and key (as read).
    scale : float
        The model's scale ratio (for Froude scaling of full-scale data), or NaN.
    """

    name: str
    path: str
    params: np.ndarray = field(repr=False)
    coefficients: dict = field(repr=False)
    scale: float = math.nan

    def __getitem__(self, key: str) -> float:
        if key not in _I:
            raise InputError(f"MMG ship: unknown parameter {key!r} (known: "
                             f"{', '.join(PARAM_NAMES)})")
        return float(self.params[_I[key]])

    @property
    def length(self) -> float:
        """L_pp (m)."""
        return self["L"]

    @property
    def delta_max(self) -> float:
        """Rudder angle limit (rad)."""
        return self["delta_max"]

    @property
    def delta_rate(self) -> float:
        """Steering rate (rad/s)."""
        return self["delta_rate"]


_SECTIONS = {
    "vehicle": ({"name", "model"}, {"description", "source", "scale"}),
    "environment": ({"rho"}, set()),
    "hull": ({"length", "breadth", "draft", "displacement", "x_G", "gyration_z"}, set()),
    "added_mass": ({"m_x_dash", "m_y_dash", "J_z_dash"}, set()),
    "hull_forces": ({"R_0_dash", "X_vv_dash", "X_vr_dash", "X_rr_dash", "X_vvvv_dash",
                     "Y_v_dash", "Y_r_dash", "Y_vvv_dash", "Y_vvr_dash", "Y_vrr_dash",
                     "Y_rrr_dash", "N_v_dash", "N_r_dash", "N_vvv_dash", "N_vvr_dash",
                     "N_vrr_dash", "N_rrr_dash"}, set()),
    "propeller": ({"diameter", "x_P_dash", "t_P", "w_P0", "k_0", "k_1", "k_2", "C_1",
                   "C_2_pos", "C_2_neg"}, set()),
    "rudder": ({"area", "height", "f_alpha", "t_R", "a_H", "x_H_dash", "x_R_dash", "epsilon",
                "kappa", "gamma_R_neg", "gamma_R_pos", "l_R_dash", "limit_deg", "rate_deg_s"},
               set()),
}
_POSITIVE = {("environment", "rho"), ("hull", "length"), ("hull", "breadth"), ("hull", "draft"),
             ("hull", "displacement"), ("hull", "gyration_z"), ("propeller", "diameter"),
             ("rudder", "area"), ("rudder", "height"), ("rudder", "f_alpha"),
             ("rudder", "limit_deg"), ("rudder", "rate_deg_s"), ("rudder", "epsilon")}


def _number(where: str, sec: str, key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(f"vehicle {where}: '{sec}.{key}' must be a finite number, got {v!r}")
    v = float(v)
    if (sec, key) in _POSITIVE and v <= 0:
        raise InputError(f"vehicle {where}: '{sec}.{key}' must be > 0, got {v}")
    return v


def _build(data: dict, path: str) -> MMGShip:
    where = repr(Path(path).name)
    for sec, (req, opt) in _SECTIONS.items():
        if sec not in data or not isinstance(data[sec], dict):
            raise InputError(f"vehicle {where}: missing section [{sec}]")
        _check_keys(sec, data[sec], req, opt, where=f"vehicle {where}")
    extra = sorted(set(data) - set(_SECTIONS) - {"calibration"})
    if extra:
        raise InputError(f"vehicle {where}: unknown section [{extra[0]}]")
    if "calibration" in data:  # sigma and provenance by coefficient name (auvsid.sim.coefficients)
        from auvsid.sim.coefficients import check_calibration

        check_calibration(data, Path(path).name)
    veh = data["vehicle"]
    if veh["model"] != "mmg3":
        raise InputError(f"vehicle {where}: [vehicle] model must be 'mmg3' for an MMG ship, "
                         f"got {veh['model']!r}")
    if not isinstance(veh["name"], str) or not veh["name"]:
        raise InputError(f"vehicle {where}: [vehicle] name must be a non-empty string")
    v = {sec: {k: (_number(where, sec, k, x) if sec != "vehicle" else x)
               for k, x in data[sec].items()} for sec in _SECTIONS}
    h, am, hf, pr, ru = v["hull"], v["added_mass"], v["hull_forces"], v["propeller"], v["rudder"]
    rho = v["environment"]["rho"]
    L, d = h["length"], h["draft"]
    m = rho * h["displacement"]
    qm = 0.5 * rho * L * L * d  # mass scale of the non-dimensionalisation
    vals = {
        "rho": rho, "L": L, "d": d, "m": m, "I_zG": m * (h["gyration_z"] * L) ** 2,
        "x_G": h["x_G"], "m_x": am["m_x_dash"] * qm, "m_y": am["m_y_dash"] * qm,
        "J_z": am["J_z_dash"] * qm * L * L,
        "R_0": hf["R_0_dash"],
        **{k: hf[f"{k}_dash"] for k in ("X_vv", "X_vr", "X_rr", "X_vvvv", "Y_v", "Y_r", "Y_vvv",
                                         "Y_vvr", "Y_vrr", "Y_rrr", "N_v", "N_r", "N_vvv",
                                         "N_vvr", "N_vrr", "N_rrr")},
        "D_P": pr["diameter"], "x_P": pr["x_P_dash"] * L, "t_P": pr["t_P"], "w_P0": pr["w_P0"],
        "k_0": pr["k_0"], "k_1": pr["k_1"], "k_2": pr["k_2"], "C_1": pr["C_1"],
        "C_2_pos": pr["C_2_pos"], "C_2_neg": pr["C_2_neg"],
        "A_R": ru["area"], "eta": pr["diameter"] / ru["height"], "f_alpha": ru["f_alpha"],
        "t_R": ru["t_R"], "a_H": ru["a_H"], "x_H": ru["x_H_dash"] * L,
        "x_R": ru["x_R_dash"] * L, "epsilon": ru["epsilon"], "kappa": ru["kappa"],
        "gamma_R_neg": ru["gamma_R_neg"], "gamma_R_pos": ru["gamma_R_pos"],
        "l_R": ru["l_R_dash"] * L, "delta_max": math.radians(ru["limit_deg"]),
        "delta_rate": math.radians(ru["rate_deg_s"]),
    }
    params = np.array([vals[k] for k in PARAM_NAMES], dtype=float)
    params.setflags(write=False)
    scale = veh.get("scale", math.nan)
    if not isinstance(scale, int | float) or isinstance(scale, bool):
        raise InputError(f"vehicle {where}: '[vehicle] scale' must be a number, got {scale!r}")
    return MMGShip(veh["name"], path, params, data, float(scale))


def load_mmg(name_or_path) -> MMGShip:
    """Load an MMG ship by name (``"kvlcc2-mmg"``) or from a TOML file (``model = "mmg3"``).

    Raises
    ------
    InputError
        Unknown name, missing file, bad TOML, a missing or unknown section or coefficient
        (named), a non-positive size, or another ``model``.

    Examples
    --------
    >>> from auvsid.sim.mmg import load_mmg
    >>> ship = load_mmg("kvlcc2-mmg")
    >>> ship.length, round(ship["eta"], 3)
    (7.0, 0.626)
    """
    if isinstance(name_or_path, MMGShip):
        return name_or_path
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text:
        path = Path(text)
        if not path.is_file():
            raise InputError(f"vehicle file {text!r} does not exist")
    else:
        if text not in KNOWN_SHIPS:
            raise InputError(f"unknown MMG ship {text!r}; known: {', '.join(KNOWN_SHIPS)} (or "
                             "give the path of a TOML file)")
        path = _VEH_DIR / f"{text}.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"vehicle file {str(path)!r} is not valid TOML ({exc})") from None
    return _build(data, str(path))


def load_vehicle_or_ship(name_or_path):
    """A shipped name or a vehicle file path, loaded: a 6-DOF vehicle
    (:func:`auvsid.sim.load_vehicle`) or, where that refuses it, an MMG ship
    (:func:`load_mmg`); an object that is neither a name nor a path is returned as it is.

    Raises
    ------
    InputError
        The 6-DOF loader's error, when neither loader accepts the file.

    Examples
    --------
    >>> type(load_vehicle_or_ship("kvlcc2-mmg")).__name__
    'MMGShip'
    >>> load_vehicle_or_ship("torpedo-fossen").n_act
    5
    """
    if not isinstance(name_or_path, str | Path):
        return name_or_path
    from auvsid.sim.params import load_vehicle

    try:
        return load_vehicle(name_or_path)
    except InputError as first:
        try:
            return load_mmg(name_or_path)
        except InputError:
            raise first from None


def self_propulsion_rps(ship, speed: float) -> float:
    """The propeller rate (rps) at which the ship runs straight at ``speed`` (m/s) in
    equilibrium: X_H + X_P = 0 with v_m = r = delta = 0 (the model's self-propulsion point).

    Examples
    --------
    >>> from auvsid.sim.mmg import load_mmg, self_propulsion_rps
    >>> 5.0 < self_propulsion_rps(load_mmg("kvlcc2-mmg"), 1.18) < 20.0
    True
    """
    from scipy.optimize import brentq

    ship = load_mmg(ship)
    if isinstance(speed, bool) or not np.isfinite(speed) or speed <= 0:
        raise InputError(f"speed must be a positive number (m/s), got {speed!r}")
    p = ship.params
    f = np.empty(3)

    def surge(n):
        mmg_forces(p, float(speed), 0.0, 0.0, 0.0, n, f)
        return f[0]

    hi = 1.0
    while surge(hi) < 0.0:
        hi *= 2.0
        if hi > 1e4:
            raise InputError(f"no propeller rate holds {speed} m/s (thrust never balances the "
                             "resistance)")
    return float(brentq(surge, 0.0, hi, xtol=1e-13, rtol=1e-14))


def straight_run_speed(ship, n: float) -> float:
    """The speed (m/s) of steady straight running at propeller rate ``n`` (rps): the root of
    X_H + X_P = 0 in u with v_m = r = delta = 0 (the inverse of :func:`self_propulsion_rps`).

    Examples
    --------
    >>> from auvsid.sim.mmg import load_mmg, self_propulsion_rps, straight_run_speed
    >>> ship = load_mmg("kvlcc2-mmg")
    >>> round(straight_run_speed(ship, self_propulsion_rps(ship, 1.18)), 9)
    1.18
    """
    from scipy.optimize import brentq

    ship = load_mmg(ship)
    if isinstance(n, bool) or not np.isfinite(n) or n <= 0:
        raise InputError(f"n must be a positive propeller rate (rps), got {n!r}")
    p = ship.params
    f = np.empty(3)

    def surge(u):
        mmg_forces(p, u, 0.0, 0.0, 0.0, float(n), f)
        return f[0]

    hi = 0.1
    while surge(hi) > 0.0:
        hi *= 2.0
        if hi > 1e3:
            raise InputError(f"no finite speed balances the thrust at n = {n} rps")
    return float(brentq(surge, 0.0, hi, xtol=1e-14, rtol=1e-14))
