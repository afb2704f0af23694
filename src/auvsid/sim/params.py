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
``[hull]``          length, width, height (m): the box about the CO the actuators must lie
                    in (times 1.1)
``[[actuators]]``   the actuator list, in command order: each a propeller, thruster or fin
                    with its position, direction or axis, map, lag and limits
                    (``docs/theory/vehicle-file.md``)
``[limits]``        depth_max_m
``[calibration]``   sigma and provenance of calibrated numbers by coefficient name
                    (:mod:`auvsid.sim.coefficients`, ``docs/theory/vehicle-export.md``)

Required sections: vehicle, environment, rigid_body, hull, actuators. The others
(added_mass, damping, hydrodynamics, lift_drag, cross_flow, limits) may be left out; their
terms are then zero (no depth limit).

A file in the earlier fixed format (``[conventions]`` rudder_sign, ``[propeller]``,
``[fins]`` and an ``[actuators]`` table of limits and lags; ``docs/theory/vehicle-file.md``,
"Earlier format") is still read: it becomes the list propeller ``n``, rudder ``delta_r``,
stern plane ``delta_s`` with the same numbers.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from auvsid._actuated import ActuatorCommands
from auvsid._validation import InputError
from auvsid.sim.layout import (
    A_G,
    A_H,
    A_HI,
    A_KIND,
    A_LO,
    A_MODE,
    A_NEUTRAL,
    A_PAR,
    A_T,
    A_TERMS,
    DOF_NAMES,
    KIND_FIN,
    KIND_THRUST,
    MAP_QUADRATIC,
    MAP_SHAFT,
    MAP_TABLE,
    NP,
    OFF,
    PAIRS,
    Q_U2,
    Q_U2_PLUS_NORMAL,
    TERM_DRAG,
    TERM_LIFT,
    TERM_THRUST,
    TERM_TORQUE,
    VEL_NAMES,
    Ix,
    empty_params,
    quadratic_list,
)

__all__ = ["KNOWN_VEHICLES", "Actuator", "Vehicle", "VehicleLimits", "load_vehicle"]

_VEH_DIR = Path(__file__).with_name("vehicles")
KNOWN_VEHICLES = ("remus100-fossen", "remus100-prestero", "torpedo-fossen", "bluerov2-heavy")

_REQUIRED_SECTIONS = ("vehicle", "environment", "rigid_body", "actuators")
_OPTIONAL_SECTIONS = (
    "conventions", "added_mass", "damping", "hydrodynamics", "lift_drag", "cross_flow", "limits",
    "hull", "propeller", "fins", "calibration",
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
    """Operating limits of a vehicle: rpm, per-fin angle (rad), depth (m).

    ``n_max_rpm`` is the limit of the propeller ``n`` (else of the first rpm propeller or
    thruster), ``delta_r_max_rad`` and ``delta_s_max_rad`` those of the fins ``delta_r`` and
    ``delta_s``; NaN where the vehicle has no such actuator (every actuator's limits are in
    :attr:`Vehicle.actuators`). ``fin_max_rad`` is the smallest limit of all its fins.
    """

    n_max_rpm: float
    delta_r_max_rad: float
    delta_s_max_rad: float
    depth_max_m: float
    fin_max_rad: float = math.nan

    @property
    def delta_max_rad(self) -> float:
        """Per-fin angle limit (rad); the smaller of rudder and stern plane if they differ
        (for a vehicle without both, the smallest limit of its fins)."""
        if math.isnan(self.delta_r_max_rad) or math.isnan(self.delta_s_max_rad):
            return self.fin_max_rad
        return min(self.delta_r_max_rad, self.delta_s_max_rad)

    def __getitem__(self, key: str) -> float:
        return getattr(self, key)

    def as_dict(self) -> dict[str, float]:
        return {"n_max_rpm": self.n_max_rpm, "delta_max_rad": self.delta_max_rad,
                "delta_r_max_rad": self.delta_r_max_rad,
                "delta_s_max_rad": self.delta_s_max_rad, "depth_max_m": self.depth_max_m}


@dataclass(frozen=True, eq=False)
class Vehicle(ActuatorCommands):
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
    params : ndarray (NP + actuator table,)
        Read-only flat parameter vector of the kernel (layout in :mod:`auvsid.sim.layout`).
    terms : Mapping[str, float]
        The generic model terms by name after sign conversion (for inspection and reports);
        an actuator's as ``NAME.KEY`` (a fin's force and moment per q delta ``delta_r.Y``,
        ..., its drag ``delta_r.X_dd``; a shaft map's ``n.c_T0``, ...).
    time_constants : tuple of float
        Actuator lags in s, in command order ((T_n, T_delta_r, T_delta_s) for REMUS 100).
    rho, g : float
        Water density and gravity of the set.
    actuators : tuple of Actuator
        The actuator list in command order: names, kinds, units, limits, lags, geometry.
    source_dict : Mapping
        The parsed vehicle file it was built from, read-only (tables as mappings, arrays as
        tuples), ``[calibration]`` included; :mod:`auvsid.sim.coefficients` names, changes
        and writes its numbers.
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
    actuators: tuple = ()
    source_dict: MappingProxyType = field(default_factory=lambda: MappingProxyType({}), repr=False)

    def __reduce__(self):
        """Pickle (and deepcopy) through plain containers: the read-only mappings are
        rebuilt on loading, the parameter vector is the same bit for bit."""
        state = {f.name: getattr(self, f.name) for f in fields(self)}
        state["terms"] = dict(self.terms)
        state["source_dict"] = _thaw(self.source_dict)
        return (_vehicle_from_state, (state,))

    def matrix(self, which: str) -> np.ndarray:
        """A copy of ``"MRB"``, ``"MA"`` or ``"M"`` (6x6) or ``"MINV"``."""
        if which == "M":
            return self.matrix("MRB") + self.matrix("MA")
        if which not in ("MRB", "MA", "MINV"):
            raise InputError(f"matrix: unknown name {which!r} (use 'MRB', 'MA', 'M' or 'MINV')")
        o = OFF[which]
        return self.params[o : o + 36].reshape(6, 6).copy()


def _thaw(x):
    """A mutable deep copy of a read-only parsed TOML value (the inverse of _freeze)."""
    if isinstance(x, MappingProxyType | dict):
        return {k: _thaw(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_thaw(v) for v in x]
    return x


def _vehicle_from_state(state: dict) -> Vehicle:
    """A :class:`Vehicle` from its pickled state (:meth:`Vehicle.__reduce__`)."""
    params = np.array(state["params"], dtype=float)
    params.setflags(write=False)
    return Vehicle(**{**state, "params": params, "terms": MappingProxyType(dict(state["terms"])),
                      "source_dict": _freeze(state["source_dict"])})


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load a vehicle parameter set by name or from a TOML file.

    Parameters
    ----------
    name_or_path : str or path
        ``"remus100-fossen"`` (Fossen's REMUS 100 of the Python Vehicle Simulator, Fossen
        2021 §8.4.2), ``"remus100-prestero"`` (Prestero 2001, MIT thesis, adjusted
        coefficients; ``docs/theory/vehicle-models.md``), the name of another vehicle file
        shipped in ``auvsid/sim/vehicles/``, or the path of a TOML file in the same format
        (module docstring, ``docs/theory/vehicle-file.md``).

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
        shipped = (re.fullmatch(r"[a-z0-9][a-z0-9_.-]*", text) is not None
                   and (_VEH_DIR / f"{text}.toml").is_file())
        if text not in KNOWN_VEHICLES and not shipped:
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


def _check_keys(sec: str, d: dict, required: set, optional: set = frozenset(),
                where: str = "vehicle file") -> None:
    """Refuse a section ``sec`` that lacks a required key or holds an unknown one; the
    message starts with ``where`` (the file)."""
    for k in sorted(required):
        if k not in d:
            raise InputError(f"{where}: missing coefficient '{sec}.{k}'")
    for k in d:
        if k not in required and k not in optional:
            raise InputError(f"{where}: unknown key '{sec}.{k}'")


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


def _freeze(x):
    """A read-only deep copy of a parsed TOML value: tables become mappings, arrays tuples."""
    if isinstance(x, dict):
        return MappingProxyType({k: _freeze(v) for k, v in x.items()})
    if isinstance(x, list | tuple):
        return tuple(_freeze(v) for v in x)
    return x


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


def _check_sections(data: dict, new_format: bool, fname: str) -> None:
    """Every section known, every required one present, every key of the fixed ones known."""
    for sec in data:
        if sec not in _REQUIRED_SECTIONS and sec not in _OPTIONAL_SECTIONS:
            raise InputError(f"vehicle file: unknown section '[{sec}]'")
    for sec in _REQUIRED_SECTIONS:
        if sec not in data:
            raise InputError(f"vehicle file: missing section '[{sec}]'")
    if new_format:
        for sec in ("propeller", "fins"):
            if sec in data:
                raise InputError(
                    f"vehicle {fname!r}: '[{sec}]' belongs to the earlier format; with "
                    "[[actuators]] every propeller and fin is an entry of the list "
                    "(docs/theory/vehicle-file.md)")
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


# --------------------------------------------------------------------------- actuators


_ACT_COMMON = {"name", "kind", "position", "time_constant_s"}
_ACT_KEYS = {
    "propeller": (_ACT_COMMON | {"direction", "unit", "limit", "map"}, {"neutral", "torque_ratio"}),
    "fin": (_ACT_COMMON | {"axis", "limit_deg", "dynamic_pressure"},
            {"area", "C_L_delta", "C_D_delta2", "coefficients", "native_sign"}),
}
_ACT_KEYS["thruster"] = _ACT_KEYS["propeller"]
_MAP_KEYS = {
    "wageningen_linear": _PROP_KEYS["wageningen_linear"],
    "nn_scaled": _PROP_KEYS["nn_scaled"],
    "quadratic": {"k_forward", "k_reverse"},
    "table": {"command", "thrust_N"},
}
_MAP_OPTIONAL = {"quadratic": {"dead_zone"}}
_COEF_KEYS = ("X_dd", "X", "Y", "Z", "K", "M", "N")
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
#: names an actuator may not take: the log's other columns
_RESERVED = frozenset({"t", *VEL_NAMES, "x", "y", "z", "phi", "theta", "psi"})
_UNITS = {"rpm": "rpm", "pwm_us": "us", "rad": "rad"}


@dataclass(frozen=True)
class Actuator:
    """One actuator of a vehicle's list (its command is the vehicle's command ``index``).

    Attributes
    ----------
    name : str
        The command's name (log columns ``cmd_NAME``, ``NAME``).
    kind : {"propeller", "thruster", "fin"}
    index : int
        Position in the command vector (the file's order).
    unit : {"rpm", "pwm_us", "rad"}
        Unit of the command and the applied value (fins: rad).
    lower, upper : float
        Limits of the applied value, in ``unit``.
    neutral : float
        Command at rest, the lag's initial state (0 for rpm and fins).
    time_constant : float
        First-order lag T (s).
    position : tuple of 3 float
        Point of action (m, body axes about the CO; a fin's centre of pressure).
    direction : tuple of 3 float or None
        Thrust direction (propellers, thrusters).
    axis : tuple of 3 float or None
        Rotation axis of +delta (fins); the lift for +delta acts along ``axis x e_x``.
    model : str
        The thrust map (``wageningen_linear``, ``nn_scaled``, ``quadratic``, ``table``) or
        the fin's form (``lift_slope``, ``coefficients``).
    """

    name: str
    kind: str
    index: int
    unit: str
    lower: float
    upper: float
    neutral: float
    time_constant: float
    position: tuple
    direction: tuple | None
    axis: tuple | None
    model: str

    @property
    def limit(self) -> float:
        """The symmetric limit max(|lower|, |upper|) (rpm, us or rad)."""
        return max(abs(self.lower), abs(self.upper))

    @property
    def log_unit(self) -> str:
        """Unit string of the log columns (``rpm``, ``us``, ``rad``)."""
        return _UNITS[self.unit]

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "index": self.index, "unit": self.unit,
                "lower": self.lower, "upper": self.upper, "neutral": self.neutral,
                "time_constant_s": self.time_constant, "position": list(self.position),
                "direction": None if self.direction is None else list(self.direction),
                "axis": None if self.axis is None else list(self.axis), "model": self.model}


class _Entry:
    """Reads the keys of ``actuators[i]`` with one-line errors naming the entry."""

    def __init__(self, fname: str, i: int, d: dict):
        self.fname, self.i, self.d = fname, i, d
        nm = d.get("name") if isinstance(d, dict) else None
        self.name = nm if isinstance(nm, str) else None

    def fail(self, what: str):
        who = f"actuators[{self.i}]" + (f" ({self.name!r})" if self.name else "")
        raise InputError(f"vehicle {self.fname!r}: {who}: {what}")

    def keys(self, kind: str, required: set, optional: set) -> None:
        for k in sorted(required):
            if k not in self.d:
                self.fail(f"{kind} has no '{k}'")
        for k in self.d:
            if k not in required and k not in optional:
                self.fail(f"unknown key '{k}' for a {kind}")

    def num(self, key: str, d: dict | None = None, *, positive=False, where=None) -> float:
        v = (self.d if d is None else d)[key]
        k = f"{where}.{key}" if where else key
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.fail(f"'{k}' must be a finite number, got {v!r}")
        if positive and v <= 0:
            self.fail(f"'{k}' must be > 0, got {v}")
        return float(v)

    def numbers(self, key: str, n: int | None = None, d: dict | None = None,
                where=None) -> np.ndarray:
        v = (self.d if d is None else d)[key]
        k = f"{where}.{key}" if where else key
        if (not isinstance(v, list) or (n is not None and len(v) != n)
                or any(isinstance(x, bool) or not isinstance(x, int | float)
                       or not math.isfinite(x) for x in v)):
            self.fail(f"'{k}' must be a list of {n if n is not None else 'finite'} numbers, "
                      f"got {v!r}")
        return np.array([float(x) for x in v])

    def unit_vector(self, key: str) -> np.ndarray:
        v = self.numbers(key, 3)
        if abs(1.0 - math.sqrt(float(v @ v))) > 1e-6:
            self.fail(f"'{key}' must be a unit vector, got {v.tolist()} (norm "
                      f"{math.sqrt(float(v @ v)):.6g})")
        return v

    def choice(self, key: str, choices, d: dict | None = None, where=None) -> str:
        v = (self.d if d is None else d)[key]
        k = f"{where}.{key}" if where else key
        if not isinstance(v, str) or v not in choices:
            self.fail(f"'{k}' = {v!r}; expected one of {tuple(choices)}")
        return v


def _cross(r: np.ndarray, c: np.ndarray) -> list[float]:
    """r x c, componentwise in this fixed order (the kernels' coefficients)."""
    return [r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2], r[0] * c[1] - r[1] * c[0]]


def _shaft_params(e: _Entry, mp: dict, model: str, rho: float) -> list[float]:
    """PAR of a shaft map: [c_T0, c_TJ, c_Q0, c_QJ, 1 - t, torque scale, 1 - w].

    ``wageningen_linear``: K_T(J), K_Q(J) linear from K_T0 at J = 0 to K_Tmax at J_max
    (Fossen's REMUS 100 propeller, PVS ``remus100.py``), so
    X_p = rho D^4 (K_T0 |n| n + (K_Tmax - K_T0) / J_max (V_a / D) |n|).
    ``nn_scaled``: a thrust and torque measured at n_ref, scaled with n|n| / n_ref^2
    (Prestero 2001, §4.6).
    """
    w = "map"
    if model == "wageningen_linear":
        Dp = e.num("diameter", mp, positive=True, where=w)
        jmax = e.num("J_max", mp, positive=True, where=w)
        kt0, ktm = e.num("K_T0", mp, where=w), e.num("K_Tmax", mp, where=w)
        kq0, kqm = e.num("K_Q0", mp, where=w), e.num("K_Qmax", mp, where=w)
        return [rho * Dp**4 * kt0, rho * Dp**4 * (ktm - kt0) / jmax / Dp,
                rho * Dp**5 * kq0, rho * Dp**5 * (kqm - kq0) / jmax / Dp,
                1.0 - e.num("thrust_deduction", mp, where=w),
                e.num("torque_scale", mp, where=w),
                1.0 - e.num("wake_fraction", mp, where=w)]
    nref = e.num("n_ref_rpm", mp, positive=True, where=w) / 60.0
    return [e.num("thrust_N", mp, where=w) / nref**2, 0.0,
            e.num("torque_Nm", mp, where=w) / nref**2, 0.0, 1.0, 1.0, 1.0]


def _thrust_entry(e: _Entry, rho: float) -> dict:
    """Normalised propeller/thruster: direction, limits, neutral and its map's PAR."""
    d = e.d
    unit = e.choice("unit", ("rpm", "pwm_us"))
    lim = d["limit"]
    if unit == "rpm" and not isinstance(lim, list):
        hi = e.num("limit", positive=True)
        lo = -hi
    else:
        lo, hi = e.numbers("limit", 2)
        if not lo < hi:
            e.fail(f"'limit' must be [lower, upper] with lower < upper, got {lim!r}")
    if unit == "pwm_us" and "neutral" not in d:
        e.fail("a pwm_us actuator has no 'neutral' (the command at rest, e.g. 1500.0)")
    neutral = e.num("neutral") if "neutral" in d else 0.0
    if not lo <= neutral <= hi:
        e.fail(f"'neutral' = {neutral} lies outside the limit [{lo}, {hi}]")
    mp = d["map"]
    if not isinstance(mp, dict) or "model" not in mp:
        e.fail("'map' must be a table with a 'model'")
    model = e.choice("model", tuple(_MAP_KEYS), mp, where="map")
    for k in sorted(_MAP_KEYS[model]):
        if k not in mp:
            e.fail(f"map '{model}' has no '{k}'")
    for k in mp:
        if k != "model" and k not in _MAP_KEYS[model] and k not in _MAP_OPTIONAL.get(model, ()):
            e.fail(f"unknown key 'map.{k}' for map '{model}'")
    ratio = e.num("torque_ratio") if "torque_ratio" in d else 0.0
    if model in ("wageningen_linear", "nn_scaled"):
        if unit != "rpm":
            e.fail(f"map '{model}' needs unit = 'rpm'")
        if "torque_ratio" in d:
            e.fail(f"map '{model}' gives its own torque; 'torque_ratio' is for the quadratic "
                   "and table maps")
        mode, par = MAP_SHAFT, _shaft_params(e, mp, model, rho)
    elif model == "quadratic":
        dz = (e.numbers("dead_zone", 2, mp, where="map") if "dead_zone" in mp
              else np.array([math.inf, -math.inf]))
        if "dead_zone" in mp and not dz[0] <= dz[1]:
            e.fail(f"'map.dead_zone' must be [lo, hi] with lo <= hi, got {dz.tolist()}")
        mode = MAP_QUADRATIC
        par = [e.num("k_forward", mp, where="map"), e.num("k_reverse", mp, where="map"),
               float(dz[0]), float(dz[1]), ratio]
    else:
        xp = e.numbers("command", None, mp, where="map")
        fp = e.numbers("thrust_N", None, mp, where="map")
        if xp.size < 2 or xp.size != fp.size:
            e.fail(f"'map.command' and 'map.thrust_N' must have the same length >= 2, got "
                   f"{xp.size} and {fp.size}")
        if np.any(np.diff(xp) <= 0):
            e.fail("'map.command' must be strictly increasing")
        slope = (fp[1:] - fp[:-1]) / (xp[1:] - xp[:-1])  # numpy.interp's slopes
        mode = MAP_TABLE
        par = [ratio, float(xp.size), *xp, *fp, *slope]
    direction = e.unit_vector("direction")
    return {"mode": mode, "par": par, "lo": lo, "hi": hi, "neutral": neutral, "unit": unit,
            "direction": direction, "model": model}


def _fin_entry(e: _Entry, rho: float) -> dict:
    """Normalised fin: limits (rad), lift direction n = axis x e_x, force/moment per q delta,
    drag per q delta^2 and the dynamic-pressure mode."""
    d = e.d
    axis = e.unit_vector("axis")
    n = np.array([0.0, axis[2], -axis[1]])  # axis x e_x
    if not np.any(n != 0.0):
        e.fail(f"'axis' {axis.tolist()} is along x: the fin makes no lift")
    hi = math.radians(e.num("limit_deg", positive=True))
    qmode = e.choice("dynamic_pressure", ("u2", "u2_plus_normal"))
    r = e.numbers("position", 3)
    has_lift = "area" in d or "C_L_delta" in d
    if has_lift and "coefficients" in d:
        e.fail("give either area and C_L_delta or [coefficients], not both")
    if has_lift:
        for k in ("area", "C_L_delta"):
            if k not in d:
                e.fail(f"fin has no '{k}' (give area and C_L_delta, or [coefficients])")
        if "native_sign" in d:
            e.fail("'native_sign' applies to [coefficients] only")
        area = e.num("area", positive=True)
        lift = 0.5 * rho * area * e.num("C_L_delta")
        c = np.array([lift * n[0], lift * n[1], lift * n[2]])
        g = [*c, *_cross(r, c)]  # F = 1/2 rho A C_L q delta n, moment r x F
        cd = e.num("C_D_delta2") if "C_D_delta2" in d else 0.0
        xdd = -0.5 * rho * area * cd
        model = "lift_slope"
    elif "coefficients" in d:
        co = d["coefficients"]
        if not isinstance(co, dict):
            e.fail("'coefficients' must be a table")
        for k in co:
            if k not in _COEF_KEYS:
                e.fail(f"unknown key 'coefficients.{k}' (expected {', '.join(_COEF_KEYS)})")
        if "C_D_delta2" in d:
            e.fail("'C_D_delta2' needs area; give the drag as coefficients.X_dd")
        sign = 1.0
        if "native_sign" in d:
            sign = e.num("native_sign")
            if sign not in (1.0, -1.0):
                e.fail(f"'native_sign' must be +1 or -1, got {sign}")
        vals = {k: e.num(k, co, where="coefficients") for k in co}
        g = [sign * vals[k] if k in vals else 0.0 for k in ("X", "Y", "Z", "K", "M", "N")]
        xdd = vals.get("X_dd", 0.0)
        model = "coefficients"
    else:
        e.fail("fin has no lift: give area and C_L_delta, or [coefficients]")
    return {"lo": -hi, "hi": hi, "neutral": 0.0, "unit": "rad", "g": g, "xdd": xdd,
            "n": n, "axis": axis, "qmode": Q_U2 if qmode == "u2" else Q_U2_PLUS_NORMAL,
            "model": model}


def _hull_box(data: dict, fname: str) -> np.ndarray:
    """Half-extents (x, y, z) of the hull box about the CO, times 1.1."""
    if "hull" not in data:
        raise InputError(f"vehicle {fname!r}: missing section '[hull]' (length, width, height "
                         "in m: the box the actuators must lie in)")
    h = _section(data, "hull")
    _check_keys("hull", h, {"length", "width", "height"})
    return 1.1 * 0.5 * np.array([_num("hull", h, k, positive=True)
                                 for k in ("length", "width", "height")])


def _actuator_entries(data: dict, fname: str, rho: float) -> list[dict]:
    """The ``[[actuators]]`` array of tables, checked and normalised (file order)."""
    lst = data["actuators"]
    if not lst or not all(isinstance(x, dict) for x in lst):
        raise InputError(f"vehicle {fname!r}: 'actuators' must be a non-empty array of tables "
                         "([[actuators]])")
    box = _hull_box(data, fname)
    out, seen = [], {}
    for i, d in enumerate(lst):
        e = _Entry(fname, i, d)
        if "kind" not in d:
            e.fail("missing key 'kind' (propeller, thruster or fin)")
        kind = d["kind"]
        if not isinstance(kind, str) or kind not in _ACT_KEYS:
            e.fail(f"unknown kind {kind!r} (expected propeller, thruster or fin)")
        e.keys(kind, *_ACT_KEYS[kind])
        name = d["name"]
        if not isinstance(name, str) or not _NAME_RE.match(name):
            e.fail(f"'name' must match [a-z][a-z0-9_]*, got {name!r}")
        if name in _RESERVED or name.endswith("_meas") or name.startswith("cmd_"):
            e.fail(f"name {name!r} clashes with a log column (t, u..r, x..psi, cmd_*, *_meas)")
        if name in seen:
            e.fail(f"duplicate name {name!r} (also actuators[{seen[name]}])")
        seen[name] = i
        pos = e.numbers("position", 3)
        if np.any(np.abs(pos) > box):
            e.fail(f"position {pos.tolist()} lies outside the hull box (|x|, |y|, |z| <= "
                   f"{box.round(6).tolist()} m: 1.1 x [hull] half-extents about the CO)")
        spec = _fin_entry(e, rho) if kind == "fin" else _thrust_entry(e, rho)
        spec.update(name=name, kind=kind, position=pos,
                    T=e.num("time_constant_s", positive=True))
        out.append(spec)
    return out


def _legacy_entries(data: dict, fname: str, rho: float, rsign: float) -> list[dict]:
    """The actuators of a file in the earlier fixed format ([propeller], [fins] and the
    [actuators] table): a propeller ``n`` on the x axis, a rudder ``delta_r`` and a stern
    plane ``delta_s`` (``docs/theory/vehicle-file.md``, "Earlier format")."""
    for sec in ("propeller", "fins"):
        if sec not in data:
            raise InputError(f"vehicle file: missing section '[{sec}]'")
    ac = _section(data, "actuators")
    _check_keys("actuators", ac, {"n_max_rpm", "delta_r_max_deg", "delta_s_max_deg", "T_n_s",
                                  "T_delta_r_s", "T_delta_s_s"})
    pr = _section(data, "propeller")
    if "model" not in pr:
        raise InputError("vehicle file: missing coefficient 'propeller.model'")
    pmodel = _str("propeller", pr, "model", tuple(_PROP_KEYS))
    _check_keys("propeller", pr, _PROP_KEYS[pmodel] | {"model"})
    fn = _section(data, "fins")
    if "model" not in fn:
        raise InputError("vehicle file: missing coefficient 'fins.model'")
    fmodel = _str("fins", fn, "model", tuple(_FIN_KEYS))
    _check_keys("fins", fn, _FIN_KEYS[fmodel] | {"model"})
    # the numbers are checked as the earlier loader did (its messages), then converted
    for k in _PROP_KEYS[pmodel]:
        _num("propeller", pr, k)
    for k in _FIN_KEYS[fmodel]:
        _num("fins", fn, k, positive=k.endswith("_area"))
    tn = _num("actuators", ac, "T_n_s", positive=True)
    tr = _num("actuators", ac, "T_delta_r_s", positive=True)
    ts = _num("actuators", ac, "T_delta_s_s", positive=True)
    nmax = _num("actuators", ac, "n_max_rpm", positive=True)
    drm = _num("actuators", ac, "delta_r_max_deg", positive=True)
    dsm = _num("actuators", ac, "delta_s_max_deg", positive=True)
    prop = {"name": "n", "kind": "propeller", "position": [0.0, 0.0, 0.0],
            "time_constant_s": tn, "direction": [1.0, 0.0, 0.0], "unit": "rpm",
            "limit": nmax, "map": dict(pr)}
    if fmodel == "lift_coefficient":
        rud = {"area": fn["rudder_area"], "C_L_delta": fn["C_L_delta_r"],
               "C_D_delta2": fn["C_L_delta_r"], "position": [fn["x_rudder"], 0.0, 0.0],
               "dynamic_pressure": "u2_plus_normal", "axis": [0.0, 0.0, -rsign]}
        stn = {"area": fn["stern_area"], "C_L_delta": fn["C_L_delta_s"],
               "C_D_delta2": fn["C_L_delta_s"], "position": [fn["x_stern"], 0.0, 0.0],
               "dynamic_pressure": "u2_plus_normal", "axis": [0.0, 1.0, 0.0]}
    else:
        rud = {"coefficients": {"Y": fn["Y_uudr"], "N": fn["N_uudr"]}, "native_sign": rsign,
               "position": [0.0, 0.0, 0.0], "dynamic_pressure": "u2",
               "axis": [0.0, 0.0, -1.0]}
        stn = {"coefficients": {"Z": fn["Z_uuds"], "M": fn["M_uuds"]},
               "position": [0.0, 0.0, 0.0], "dynamic_pressure": "u2", "axis": [0.0, 1.0, 0.0]}
    rud.update(name="delta_r", kind="fin", time_constant_s=tr, limit_deg=drm)
    stn.update(name="delta_s", kind="fin", time_constant_s=ts, limit_deg=dsm)
    out = []
    for i, d in enumerate((prop, rud, stn)):
        e = _Entry(fname, i, d)
        spec = _fin_entry(e, rho) if d["kind"] == "fin" else _thrust_entry(e, rho)
        spec.update(name=d["name"], kind=d["kind"], position=np.array(d["position"], float),
                    T=float(d["time_constant_s"]))
        out.append(spec)
    return out


def _terms(b: np.ndarray, kind: str) -> np.ndarray:
    """The block's term list [m, (type, dof, coefficient) x m]: its nonzero coefficients."""
    out = []
    if kind == "fin":
        if b[A_H] != 0.0:
            out.append((TERM_DRAG, 0, b[A_H]))
        out += [(TERM_LIFT, i, b[A_G + i]) for i in range(6) if b[A_G + i] != 0.0]
    else:
        for i in range(6):
            if b[A_G + i] != 0.0:
                out.append((TERM_THRUST, i, b[A_G + i]))
            if b[A_H + i] != 0.0:
                out.append((TERM_TORQUE, i, b[A_H + i]))
    return np.array([float(len(out)), *(float(x) for t in out for x in t)])


def _actuator_table(specs: list[dict]) -> tuple[np.ndarray, dict, tuple]:
    """The actuator table appended to the hull vector: offsets, then one block each."""
    n_act = len(specs)
    blocks, offsets, acts, terms = [], [], [], {}
    o = NP + n_act
    for idx, s in enumerate(specs):
        b = np.zeros(A_PAR)
        b[A_T], b[A_LO], b[A_HI], b[A_NEUTRAL] = s["T"], s["lo"], s["hi"], s["neutral"]
        nm = s["name"]
        if s["kind"] == "fin":
            b[A_KIND], b[A_MODE] = KIND_FIN, s["qmode"]
            b[A_G : A_G + 6] = s["g"]
            b[A_H], b[A_H + 1], b[A_H + 2] = s["xdd"], s["n"][1], s["n"][2]
            terms[f"{nm}.X_dd"] = s["xdd"]
            terms.update({f"{nm}.{k}": v for k, v in zip(DOF_NAMES, s["g"], strict=True)})
            direction, axis = None, tuple(s["axis"].tolist())
        else:
            b[A_KIND], b[A_MODE] = KIND_THRUST, s["mode"]
            dvec, r = s["direction"], s["position"]
            b[A_G : A_G + 6] = [*dvec, *_cross(r, dvec)]  # T [d, r x d]
            b[A_H + 3 : A_H + 6] = dvec  # Q [0, d]
            b = np.concatenate([b, np.asarray(s["par"], dtype=float)])
            if s["mode"] == MAP_SHAFT:
                terms.update({f"{nm}.{k}": v for k, v in
                              zip(("c_T0", "c_TJ", "c_Q0", "c_QJ"), s["par"][:4], strict=True)})
            direction, axis = tuple(dvec.tolist()), None
        b[A_TERMS] = b.size
        b = np.concatenate([b, _terms(b, s["kind"])])
        offsets.append(float(o))
        blocks.append(b)
        o += b.size
        acts.append(Actuator(
            name=nm, kind=s["kind"], index=idx, unit=s["unit"], lower=float(s["lo"]),
            upper=float(s["hi"]), neutral=float(s["neutral"]), time_constant=float(s["T"]),
            position=tuple(float(x) for x in s["position"]), direction=direction, axis=axis,
            model=s["model"]))
    table = np.concatenate([np.array(offsets), *blocks]) if blocks else np.zeros(0)
    return table, terms, tuple(acts)


def _limits(acts: tuple, depth_max: float) -> VehicleLimits:
    """The operating limits the autopilots read, from the actuators by name: the rpm limit
    of ``n`` (else of the first rpm propeller/thruster), the angle limits of ``delta_r`` and
    ``delta_s``; NaN where the vehicle has no such actuator."""
    by = {a.name: a for a in acts}
    rpm = [a for a in acts if a.unit == "rpm"]
    nmax = (by["n"].upper if "n" in by and by["n"].unit == "rpm"
            else rpm[0].upper if rpm else math.nan)
    fins = [a.upper for a in acts if a.kind == "fin"]

    def angle(nm):
        return by[nm].upper if nm in by and by[nm].kind == "fin" else math.nan

    return VehicleLimits(nmax, angle("delta_r"), angle("delta_s"), depth_max,
                         min(fins) if fins else math.nan)


def _build(data: dict[str, Any], path: str) -> Vehicle:
    """Check a parsed vehicle file and translate it, term by term, into a :class:`Vehicle`."""
    fname = Path(path).name
    if isinstance(data.get("vehicle"), dict) and data["vehicle"].get("model") == "mmg3":
        raise InputError(f"vehicle file {fname!r} is a 3-DOF MMG ship model, not a 6-DOF "
                         "vehicle: load it with auvsid.sim.mmg.load_mmg and run it with "
                         "auvsid.sim.ship.ShipSimulator")
    new_format = isinstance(data.get("actuators"), list)
    _check_sections(data, new_format, fname)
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
    if new_format:
        if "conventions" in data:
            raise InputError(f"vehicle {fname!r}: '[conventions]' belongs to the earlier format; "
                             "give a fin's source sign as its 'native_sign'")
        specs = _actuator_entries(data, fname, rho)
    else:
        specs = _legacy_entries(data, fname, rho, rsign)
    table, aterms, acts = _actuator_table(specs)
    p[Ix.N_ACT] = float(len(acts))
    p[Ix.Q_LIST] = float(NP + table.size)
    p = np.concatenate([p, table, quadratic_list(p)])
    terms.update(aterms)
    depth_max = math.inf
    if "limits" in data:
        depth_max = _num("limits", data["limits"], "depth_max_m", positive=True)

    if "calibration" in data:
        from auvsid.sim.coefficients import check_calibration  # it reads this module

        check_calibration(data, fname)
    terms.update(mass=m, weight=W, buoyancy=B)
    p.setflags(write=False)
    return Vehicle(
        name=name,
        description=str(vd.get("description", "")),
        source=str(vd.get("source", "")),
        path=path,
        limits=_limits(acts, depth_max),
        params=p,
        terms=MappingProxyType(terms),
        time_constants=tuple(a.time_constant for a in acts),
        rho=rho,
        g=g,
        actuators=acts,
        source_dict=_freeze(data),
    )
