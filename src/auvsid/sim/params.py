"""Vehicle models as data: TOML parameter files -> a frozen :class:`Vehicle`.

A vehicle file describes one parameter set in its source's native terms; this module checks
every key (a missing or unknown coefficient is an :class:`~auvsid._validation.InputError`
naming it), converts native sign conventions to the platform's
(``docs/theory/vehicle-models.md``), translates each native parametrization into the generic
terms of the one model structure of :mod:`auvsid.sim.dynamics`, and flattens them into the
kernel's parameter vector (its entries named in :data:`auvsid.sim.layout.FIELDS`).

Sections of a vehicle file (all numbers SI, angles as the key says):

``[vehicle]``       name, description, source
``[environment]``   rho (kg/m^3), g (m/s^2)
``[conventions]``   rudder_sign: +1, or -1 when the source's +delta_r turns to port
``[rigid_body]``    mass, weight, buoyancy, r_g, r_b (m, w.r.t. the body origin CO),
                    inertia (diagonal, kg m^2), inertia_about = "cg" | "co"
``[added_mass]``    diagonal = [6] (kg, kg m^2) and/or derivatives "F_adot" (Prestero's
                    X_udot, Y_rdot, ...; M_A = -derivative); coriolis = "kirchhoff" | "none";
                    coriolis_zero = [[i, j], ...] (1-based entries of C_A set to zero)
``[damping]``       linear = [6] (N s/m, N m s), speed_fade = [6] (1/(m/s)) for D_ii e^(-k U_r)
``[hydrodynamics]`` coefficients "F_ab" (F_ab nu_a nu_b) and "F_a|a|" (F_a|a| nu_a |nu_a|)
``[lift_drag]``     model = "beard_mclain": length, diameter, planform_factor, C_d, oswald
``[cross_flow]``    model = "strips": length, draft, C_d2D, n_intervals
``[propeller]``     model = "wageningen_linear" (diameter, thrust_deduction, wake_fraction,
                    K_T0, K_Tmax, K_Q0, K_Qmax, J_max, torque_scale) or model = "nn_scaled"
                    (thrust_N, torque_Nm, n_ref_rpm: thrust, torque = value * n|n| / n_ref^2)
``[fins]``          model = "lift_coefficient" (rudder_area, stern_area, C_L_delta_r,
                    C_L_delta_s, x_rudder, x_stern) or model = "derivatives" (Y_uudr, N_uudr,
                    Z_uuds, M_uuds, native signs)
``[actuators]``     n_max_rpm, delta_r_max_deg, delta_s_max_deg, T_n_s, T_delta_r_s, T_delta_s_s
``[limits]``        depth_max_m

Required sections: vehicle, environment, rigid_body, propeller, fins, actuators. The others
(conventions, added_mass, damping, hydrodynamics, lift_drag, cross_flow, limits) may be left
out; their terms are then zero (rudder_sign +1, no depth limit).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from auvsid._validation import InputError
from auvsid.sim.layout import DOF_NAMES, NP, OFF, PAIRS, VEL_NAMES, Ix, empty_params

__all__ = ["KNOWN_VEHICLES", "Vehicle", "VehicleLimits", "load_vehicle"]

_VEH_DIR = Path(__file__).with_name("vehicles")
KNOWN_VEHICLES = ("remus100-fossen", "remus100-prestero")

_REQUIRED_SECTIONS = ("vehicle", "environment", "rigid_body", "propeller", "fins", "actuators")
_OPTIONAL_SECTIONS = (
    "conventions", "added_mass", "damping", "hydrodynamics", "lift_drag", "cross_flow", "limits",
)
_KEYS = {
    "vehicle": ({"name"}, {"description", "source"}),
    "environment": ({"rho", "g"}, set()),
    "conventions": ({"rudder_sign"}, set()),
    "rigid_body": ({"mass", "weight", "buoyancy", "r_g", "r_b", "inertia", "inertia_about"},
                   set()),
    "damping": ({"linear"}, {"speed_fade"}),
    "lift_drag": ({"model", "length", "diameter", "planform_factor", "C_d", "oswald"}, set()),
    "cross_flow": ({"model", "length", "draft", "C_d2D", "n_intervals"}, set()),
    "actuators": ({"n_max_rpm", "delta_r_max_deg", "delta_s_max_deg", "T_n_s", "T_delta_r_s",
                   "T_delta_s_s"}, set()),
    "limits": ({"depth_max_m"}, set()),
}
_PROP_KEYS = {
    "wageningen_linear": {"diameter", "thrust_deduction", "wake_fraction", "K_T0", "K_Tmax",
                          "K_Q0", "K_Qmax", "J_max", "torque_scale"},
    "nn_scaled": {"thrust_N", "torque_Nm", "n_ref_rpm"},
}
_FIN_KEYS = {
    "lift_coefficient": {"rudder_area", "stern_area", "C_L_delta_r", "C_L_delta_s", "x_rudder",
                         "x_stern"},
    "derivatives": {"Y_uudr", "N_uudr", "Z_uuds", "M_uuds"},
}
_HYDRO_RE = re.compile(r"^([XYZKMN])_([uvwpqr])(?:\|([uvwpqr])\||([uvwpqr]))$")
_DOT_RE = re.compile(r"^([XYZKMN])_([uvwpqr])dot$")


@dataclass(frozen=True)
class VehicleLimits:
    """Operating limits of a vehicle: rpm, per-fin angle (rad), depth (m)."""

    n_max_rpm: float
    delta_r_max_rad: float
    delta_s_max_rad: float
    depth_max_m: float

    @property
    def delta_max_rad(self) -> float:
        """Per-fin angle limit (rad); the smaller of rudder and stern plane if they differ."""
        return min(self.delta_r_max_rad, self.delta_s_max_rad)

    def __getitem__(self, key: str) -> float:
        return getattr(self, key)

    def as_dict(self) -> dict[str, float]:
        return {"n_max_rpm": self.n_max_rpm, "delta_max_rad": self.delta_max_rad,
                "delta_r_max_rad": self.delta_r_max_rad,
                "delta_s_max_rad": self.delta_s_max_rad, "depth_max_m": self.depth_max_m}


@dataclass(frozen=True, eq=False)
class Vehicle:
    """A loaded, validated parameter set of the one 6-DOF model structure.

    Attributes
    ----------
    name : str
        Parameter-set name (``"remus100-fossen"``, ...), recorded in every log.
    description, source : str
        What it is and where its numbers come from.
    path : str
        The TOML file it was read from.
    limits : VehicleLimits
        n_max_rpm, delta_r_max_rad, delta_s_max_rad (per fin), delta_max_rad, depth_max_m.
    params : ndarray (NP,)
        Read-only flat parameter vector of the kernel (layout in :mod:`auvsid.sim.layout`).
    terms : Mapping[str, float]
        The generic model terms by name after sign conversion (for inspection and reports).
    time_constants : tuple of float
        Actuator lags (T_n, T_delta_r, T_delta_s) in s.
    rho, g : float
        Water density and gravity of the set.
    """

    name: str
    description: str
    source: str
    path: str
    limits: VehicleLimits
    params: np.ndarray = field(repr=False)
    terms: MappingProxyType = field(repr=False)
    time_constants: tuple[float, float, float]
    rho: float
    g: float

    def matrix(self, which: str) -> np.ndarray:
        """A copy of ``"MRB"``, ``"MA"`` or ``"M"`` (6x6) or ``"MINV"``."""
        if which == "M":
            return self.matrix("MRB") + self.matrix("MA")
        if which not in ("MRB", "MA", "MINV"):
            raise InputError(f"matrix: unknown name {which!r} (use 'MRB', 'MA', 'M' or 'MINV')")
        o = OFF[which]
        return self.params[o : o + 36].reshape(6, 6).copy()


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load a vehicle parameter set by name or from a TOML file.

    Parameters
    ----------
    name_or_path : str or path
        ``"remus100-fossen"`` (Fossen's REMUS 100 of the Python Vehicle Simulator, Fossen
        2021 §8.4.2), ``"remus100-prestero"`` (Prestero 2001, MIT thesis, adjusted
        coefficients; ``docs/theory/vehicle-models.md``), or the path of
        a TOML file in the same format (module docstring).

    Returns
    -------
    Vehicle

    Raises
    ------
    InputError
        Unknown name (the known ones are listed), unreadable TOML, or a missing, unknown or
        invalid coefficient (named).

    Examples
    --------
    >>> from auvsid.sim import load_vehicle
    >>> veh = load_vehicle("remus100-fossen")
    >>> veh.name, veh.limits.n_max_rpm
    ('remus100-fossen', 1525.0)
    """
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text:
        path = Path(text)
        if not path.is_file():
            raise InputError(f"vehicle file {text!r} does not exist")
    else:
        if text not in KNOWN_VEHICLES:
            raise InputError(
                f"unknown vehicle {text!r}; known vehicles: {', '.join(KNOWN_VEHICLES)} "
                "(or give the path of a TOML file)"
            )
        path = _VEH_DIR / f"{text}.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"vehicle file {str(path)!r} is not valid TOML ({exc})") from None
    return _build(data, str(path))


# --------------------------------------------------------------------------- helpers


def _check_keys(sec: str, d: dict, required: set, optional: set = frozenset()) -> None:
    for k in sorted(required):
        if k not in d:
            raise InputError(f"vehicle file: missing coefficient '{sec}.{k}'")
    for k in d:
        if k not in required and k not in optional:
            raise InputError(f"vehicle file: unknown key '{sec}.{k}'")


def _num(sec: str, d: dict, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"vehicle file: '{sec}.{key}' must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise InputError(f"vehicle file: '{sec}.{key}' must be finite, got {v}")
    if positive and v <= 0:
        raise InputError(f"vehicle file: '{sec}.{key}' must be > 0, got {v}")
    if nonneg and v < 0:
        raise InputError(f"vehicle file: '{sec}.{key}' must be >= 0, got {v}")
    return v


def _vec(sec: str, d: dict, key: str, n: int) -> np.ndarray:
    v = d[key]
    if not isinstance(v, list) or len(v) != n:
        raise InputError(f"vehicle file: '{sec}.{key}' must be a list of {n} numbers, got {v!r}")
    out = np.empty(n)
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise InputError(f"vehicle file: '{sec}.{key}[{i}]' must be a finite number, got {x!r}")
        out[i] = float(x)
    return out


def _str(sec: str, d: dict, key: str, choices: tuple[str, ...] | None = None) -> str:
    v = d[key]
    if not isinstance(v, str):
        raise InputError(f"vehicle file: '{sec}.{key}' must be a string, got {v!r}")
    if choices is not None and v not in choices:
        raise InputError(f"vehicle file: '{sec}.{key}' = {v!r}; expected one of {choices}")
    return v


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _section(data: dict, sec: str) -> dict:
    d = data.get(sec, {})
    if not isinstance(d, dict):
        raise InputError(f"vehicle file: '{sec}' must be a table")
    return d


# --------------------------------------------------------------------------- builder


def _put(p: np.ndarray, first: int, values) -> None:
    """Write ``values`` into consecutive entries of ``p`` from the named entry ``first``."""
    values = np.ravel(np.asarray(values, dtype=float))
    p[first : first + values.size] = values


def _check_sections(data: dict) -> None:
    """Every section known, every required one present, every key of the fixed ones known."""
    for sec in data:
        if sec not in _REQUIRED_SECTIONS and sec not in _OPTIONAL_SECTIONS:
            raise InputError(f"vehicle file: unknown section '[{sec}]'")
    for sec in _REQUIRED_SECTIONS:
        if sec not in data:
            raise InputError(f"vehicle file: missing section '[{sec}]'")
    for sec, (req, opt) in _KEYS.items():
        if sec in data:
            _check_keys(sec, _section(data, sec), req, opt)


def _rudder_sign(data: dict) -> float:
    """The source's rudder sign: +1, or -1 when its +delta_r turns to port (converted here to
    the platform's +delta_r -> +r)."""
    if "conventions" not in data:
        return 1.0
    rsign = _num("conventions", data["conventions"], "rudder_sign")
    if rsign not in (1.0, -1.0):
        raise InputError(f"vehicle file: 'conventions.rudder_sign' must be +1 or -1, got {rsign}")
    return rsign


def _rigid_body(rb: dict, p: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """M_RB about the body origin CO and the restoring entries (W, B, r_g, r_b).

    M_RB = H^T M_CG H (Fossen 2021 eq. 3.42), i.e. the parallel-axis theorem for an inertia
    given about the CG, or the inertia as given about the CO. Returns (M_RB, m, W, B).
    """
    m = _num("rigid_body", rb, "mass", positive=True)
    W = _num("rigid_body", rb, "weight", positive=True)
    B = _num("rigid_body", rb, "buoyancy", positive=True)
    rg = _vec("rigid_body", rb, "r_g", 3)
    rbv = _vec("rigid_body", rb, "r_b", 3)
    inertia = _vec("rigid_body", rb, "inertia", 3)
    if np.any(inertia <= 0):
        raise InputError("vehicle file: 'rigid_body.inertia' must be positive")
    about = _str("rigid_body", rb, "inertia_about", ("cg", "co"))
    S = _skew(rg)
    if about == "cg":
        Ico = np.diag(inertia) - m * S @ S  # parallel-axis theorem, = H^T M_CG H lower block
    else:
        Ico = np.diag(inertia)
    MRB = np.block([[m * np.eye(3), -m * S], [m * S, Ico]])
    _put(p, Ix.W, [W, B, *rg, *rbv])
    return MRB, m, W, B


def _added_mass(am: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """M_A (symmetrised) and the 0/1 mask of the kept C_A(nu_r) entries.

    M_A is the diagonal (Lamb's spheroid added masses, Fossen's set) plus minus each
    derivative ``F_adot`` (Prestero 2001 eq. 6.9: M_A = -derivatives), symmetrised before
    its Kirchhoff Coriolis matrix is formed.
    """
    MA = np.zeros((6, 6))
    mask = np.zeros((6, 6))
    if am is not None:
        for key in am:
            if key in ("diagonal", "coriolis", "coriolis_zero"):
                continue
            mt = _DOT_RE.match(key)
            if not mt:
                raise InputError(f"vehicle file: unknown key 'added_mass.{key}'")
            i = DOF_NAMES.index(mt.group(1))
            j = VEL_NAMES.index(mt.group(2))
            MA[i, j] -= _num("added_mass", am, key)
        if "diagonal" in am:
            MA += np.diag(_vec("added_mass", am, "diagonal", 6))
        if "coriolis" not in am:
            raise InputError("vehicle file: missing coefficient 'added_mass.coriolis'")
        mode = _str("added_mass", am, "coriolis", ("kirchhoff", "none"))
        if mode == "kirchhoff":
            mask[:] = 1.0
            for pair in am.get("coriolis_zero", []):
                if (not isinstance(pair, list) or len(pair) != 2
                        or not all(isinstance(x, int) and 1 <= x <= 6 for x in pair)):
                    raise InputError(
                        f"vehicle file: 'added_mass.coriolis_zero' entries must be [i, j] with "
                        f"1 <= i, j <= 6, got {pair!r}")
                mask[pair[0] - 1, pair[1] - 1] = 0.0
        elif "coriolis_zero" in am:
            raise InputError(
                "vehicle file: 'added_mass.coriolis_zero' needs coriolis = 'kirchhoff'")
    return 0.5 * (MA + MA.T), mask


def _mass_matrices(p: np.ndarray, MRB: np.ndarray, MA: np.ndarray, mask: np.ndarray) -> None:
    """Write M_RB, M_A, M^-1 and the C_A mask; M = M_RB + M_A must be positive definite."""
    M = MRB + MA
    if np.any(np.linalg.eigvalsh(0.5 * (M + M.T)) <= 0):
        raise InputError("vehicle file: the mass matrix M_RB + M_A is not positive definite")
    _put(p, Ix.MRB, MRB)
    _put(p, Ix.MA, MA)
    _put(p, Ix.MINV, np.linalg.inv(M))
    _put(p, Ix.CA_MASK, mask)


def _linear_damping(dm: dict, p: np.ndarray) -> None:
    """D_ii and the speed fade-out k_i of D_ii exp(-k_i U_r)."""
    _put(p, Ix.D_LIN, _vec("damping", dm, "linear", 6))
    if "speed_fade" in dm:
        _put(p, Ix.D_FADE, _vec("damping", dm, "speed_fade", 6))


def _hydrodynamic_coefficients(hd: dict, p: np.ndarray, terms: dict) -> None:
    """The coefficients ``F_ab`` (of nu_a nu_b) and ``F_a|a|`` (of nu_a |nu_a|) by name,
    Prestero's (2001, §4.8) notation: ``Y_uv``, ``N_r|r|``, ..."""
    for key in hd:
        mt = _HYDRO_RE.match(key)
        if not mt or (mt.group(3) is not None and mt.group(3) != mt.group(2)):
            raise InputError(
                f"vehicle file: unknown key 'hydrodynamics.{key}' (expected e.g. 'Y_uv' "
                "or 'Y_v|v|')")
        val = _num("hydrodynamics", hd, key)
        i = DOF_NAMES.index(mt.group(1))
        a = VEL_NAMES.index(mt.group(2))
        if mt.group(3) is not None:
            p[Ix.Q_ABS + 6 * i + a] += val
        else:
            b = VEL_NAMES.index(mt.group(4))
            idx = PAIRS.index((min(a, b), max(a, b)))
            p[Ix.Q_PAIR + 21 * i + idx] += val
        terms[key] = val


def _hull_lift_drag(ld: dict, rho: float, p: np.ndarray, terms: dict) -> None:
    """The hull as a low aspect-ratio wing (Beard and McLain 2012; PVS ``forceLiftDrag``):
    planform S = k L D, AR = D^2 / S, C_L_alpha = pi AR / (1 + sqrt(1 + (AR/2)^2))."""
    _str("lift_drag", ld, "model", ("beard_mclain",))
    Lh = _num("lift_drag", ld, "length", positive=True)
    Dh = _num("lift_drag", ld, "diameter", positive=True)
    Sp = _num("lift_drag", ld, "planform_factor", positive=True) * Lh * Dh  # S = 0.7 L D
    ar = Dh**2 / Sp  # AR = b^2 / S with span b = D
    cd0 = _num("lift_drag", ld, "C_d", nonneg=True) * math.pi * (Dh / 2) ** 2 / Sp
    cla = math.pi * ar / (1.0 + math.sqrt(1.0 + (ar / 2.0) ** 2))
    kind = 1.0 / (math.pi * _num("lift_drag", ld, "oswald", positive=True) * ar)
    _put(p, Ix.LIFT_HALF_RHO_S, [0.5 * rho * Sp, cd0, cla, kind])
    terms.update(lift_drag_half_rho_S=0.5 * rho * Sp, lift_drag_CD0=cd0,
                 lift_drag_CL_alpha=cla)


def _cross_flow(cf: dict, rho: float, p: np.ndarray) -> None:
    """Strip-theory cross-flow drag (PVS ``crossFlowDrag``): n_intervals strips of the
    length L, each with (1/2) rho T C_d2D dx."""
    _str("cross_flow", cf, "model", ("strips",))
    Lc = _num("cross_flow", cf, "length", positive=True)
    nint = cf["n_intervals"]
    if not isinstance(nint, int) or isinstance(nint, bool) or nint < 1:
        raise InputError(f"vehicle file: 'cross_flow.n_intervals' must be an integer >= 1, "
                         f"got {nint!r}")
    dx = Lc / nint
    coef = (0.5 * rho * _num("cross_flow", cf, "draft", positive=True)
            * _num("cross_flow", cf, "C_d2D", nonneg=True) * dx)
    _put(p, Ix.CF_X0, [-Lc / 2.0, dx, float(nint), coef])


def _propeller(pr: dict, rho: float, p: np.ndarray, terms: dict) -> None:
    """Thrust and torque coefficients of c0 n|n| + cJ V_a |n| (n in rev/s).

    ``wageningen_linear``: K_T(J), K_Q(J) linear from K_T0 at J = 0 to K_Tmax at J_max
    (Fossen's REMUS 100 propeller, PVS ``remus100.py``), so
    X_p = rho D^4 (K_T0 |n| n + (K_Tmax - K_T0) / J_max (V_a / D) |n|).
    ``nn_scaled``: a thrust and torque measured at n_ref, scaled with n|n| / n_ref^2
    (Prestero 2001, §4.6).
    """
    if "model" not in pr:
        raise InputError("vehicle file: missing coefficient 'propeller.model'")
    pmodel = _str("propeller", pr, "model", tuple(_PROP_KEYS))
    _check_keys("propeller", pr, _PROP_KEYS[pmodel] | {"model"})
    if pmodel == "wageningen_linear":
        Dp = _num("propeller", pr, "diameter", positive=True)
        jmax = _num("propeller", pr, "J_max", positive=True)
        kt0, ktm = _num("propeller", pr, "K_T0"), _num("propeller", pr, "K_Tmax")
        kq0, kqm = _num("propeller", pr, "K_Q0"), _num("propeller", pr, "K_Qmax")
        prop = [rho * Dp**4 * kt0, rho * Dp**4 * (ktm - kt0) / jmax / Dp,
                rho * Dp**5 * kq0, rho * Dp**5 * (kqm - kq0) / jmax / Dp,
                1.0 - _num("propeller", pr, "thrust_deduction"),
                _num("propeller", pr, "torque_scale"),
                1.0 - _num("propeller", pr, "wake_fraction")]
    else:
        nref = _num("propeller", pr, "n_ref_rpm", positive=True) / 60.0
        prop = [_num("propeller", pr, "thrust_N") / nref**2, 0.0,
                _num("propeller", pr, "torque_Nm") / nref**2, 0.0, 1.0, 1.0, 1.0]
    _put(p, Ix.PROP_CT0, prop)
    terms.update(prop_cT0=prop[0], prop_cTJ=prop[1], prop_cQ0=prop[2], prop_cQJ=prop[3])


def _fins(fn: dict, rho: float, rsign: float, p: np.ndarray, terms: dict) -> None:
    """Fin force, moment and drag coefficients in the platform's signs.

    ``lift_coefficient``: Y = -(1/2) rho A C_L delta q, moments through the fins' x
    positions and a drag X = -(1/2) rho A C_L delta^2 q (Fossen's REMUS 100);
    ``derivatives``: Prestero's (2001) Y_uudr, N_uudr, Z_uuds, M_uuds, with the rudder
    sign converted.
    """
    if "model" not in fn:
        raise InputError("vehicle file: missing coefficient 'fins.model'")
    fmodel = _str("fins", fn, "model", tuple(_FIN_KEYS))
    _check_keys("fins", fn, _FIN_KEYS[fmodel] | {"model"})
    if fmodel == "lift_coefficient":
        yd = -0.5 * rho * _num("fins", fn, "rudder_area", positive=True) * _num(
            "fins", fn, "C_L_delta_r")
        zd = -0.5 * rho * _num("fins", fn, "stern_area", positive=True) * _num(
            "fins", fn, "C_L_delta_s")
        # tau = [X_r + X_s, Y_r, Z_s, ., -x_s Z_s, x_r Y_r]
        fins = [yd, rsign * yd, rsign * _num("fins", fn, "x_rudder") * yd,
                zd, zd, -_num("fins", fn, "x_stern") * zd, 1.0, 1.0]
    else:
        fins = [0.0, rsign * _num("fins", fn, "Y_uudr"), rsign * _num("fins", fn, "N_uudr"),
                0.0, _num("fins", fn, "Z_uuds"), _num("fins", fn, "M_uuds"), 0.0, 0.0]
    _put(p, Ix.FIN_X_DRDR, fins)
    terms.update(X_drdr=fins[0], Y_dr=fins[1], N_dr=fins[2], X_dsds=fins[3], Z_ds=fins[4],
                 M_ds=fins[5])


def _actuators(ac: dict, p: np.ndarray) -> tuple[float, ...]:
    """Lag time constants and limits: (T_n, T_dr, T_ds, n_max, dr_max, ds_max), angles in rad."""
    values = (_num("actuators", ac, "T_n_s", positive=True),
              _num("actuators", ac, "T_delta_r_s", positive=True),
              _num("actuators", ac, "T_delta_s_s", positive=True),
              _num("actuators", ac, "n_max_rpm", positive=True),
              math.radians(_num("actuators", ac, "delta_r_max_deg", positive=True)),
              math.radians(_num("actuators", ac, "delta_s_max_deg", positive=True)))
    _put(p, Ix.T_N, values)
    return values


def _build(data: dict[str, Any], path: str) -> Vehicle:
    """Check a parsed vehicle file and translate it, term by term, into a :class:`Vehicle`."""
    _check_sections(data)
    p = empty_params()
    terms: dict[str, float] = {}

    vd = data["vehicle"]
    name = _str("vehicle", vd, "name")
    env = data["environment"]
    rho = _num("environment", env, "rho", positive=True)
    g = _num("environment", env, "g", positive=True)
    rsign = _rudder_sign(data)

    MRB, m, W, B = _rigid_body(data["rigid_body"], p)
    MA, mask = _added_mass(data.get("added_mass"))
    _mass_matrices(p, MRB, MA, mask)
    if "damping" in data:
        _linear_damping(data["damping"], p)
    if "hydrodynamics" in data:
        _hydrodynamic_coefficients(data["hydrodynamics"], p, terms)
    if "lift_drag" in data:
        _hull_lift_drag(data["lift_drag"], rho, p, terms)
    if "cross_flow" in data:
        _cross_flow(data["cross_flow"], rho, p)
    _propeller(data["propeller"], rho, p, terms)
    _fins(data["fins"], rho, rsign, p, terms)
    tn, tr, ts, nmax, drmax, dsmax = _actuators(data["actuators"], p)
    depth_max = math.inf
    if "limits" in data:
        depth_max = _num("limits", data["limits"], "depth_max_m", positive=True)

    terms.update(mass=m, weight=W, buoyancy=B)
    assert p.shape == (NP,)
    p.setflags(write=False)
    return Vehicle(
        name=name,
        description=str(vd.get("description", "")),
        source=str(vd.get("source", "")),
        path=path,
        limits=VehicleLimits(nmax, drmax, dsmax, depth_max),
        params=p,
        terms=MappingProxyType(terms),
        time_constants=(tn, tr, ts),
        rho=rho,
        g=g,
    )
