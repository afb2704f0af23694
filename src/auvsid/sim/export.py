"""A vehicle's coefficients for other simulators: gz-sim's Hydrodynamics system and a
Fossen-style parameter set (``docs/theory/vehicle-export.md``).

**gz-sim.** :func:`gazebo_hydrodynamics` writes the SDF element

``<plugin filename="gz-sim-hydrodynamics-system" name="gz::sim::systems::Hydrodynamics">``

with the parameter names and the force law of gz-sim's ``src/systems/hydrodynamics/
Hydrodynamics.cc`` (github.com/gazebosim/gz-sim, read at commit
6a4d78602e8ff2669d42af539276f93fd77036ea; parameter list in ``Hydrodynamics.hh`` at commit
2e8d6eab22e8985b693ee8791b29cc022e7973f4): the form with the 6x6 added mass
``<{x|y|z|k|m|n}Dot{U|V|W|P|Q|R}>``, linear damping ``<{x..n}{U..R}>``, quadratic damping
``<{x..n}{U..R}abs{U..R}>`` (the coefficient of nu_j |nu_k|) and ``<{x..n}{U..R}{U..R}>``
(of nu_j nu_k), in use since gz-sim pull request #1784 / #1888 (2023), which renamed the
earlier ``<xUU>`` to ``<xUabsU>``. gz takes every parameter as the *derivative with its
sign* (SNAME 1950 notation; Fossen 2021, ch. 6): the force on the link is

    tau = Ma nu_dot + C(nu) nu + sum_j (L_ij + sum_k (A_ijk |nu_k| + Q_ijk nu_k)) nu_j,

``Ma`` = the ``Dot`` parameters, so ``xDotU = X_udot = -M_A[0, 0]`` (an added mass of
0.84 kg is ``<xDotU>-0.84</xDotU>``), ``xU = X_u = -D_11``, ``xUabsU = X_u|u|``. C(nu) is
the Coriolis matrix gz forms from the diagonal of ``Ma`` (``Cmat`` in ``PreUpdate``); it is
compared with the vehicle's own C_A(nu_r) nu_r at export (below). Since gz-sim 9 (Ionic)
the added mass may go instead into the link's ``<inertial><fluid_added_mass>`` (positive
M_A entries ``xx, xy, ..., rr``; gz-sim ``tutorials/migration_hydrodynamics_addedmass.md``
at commit 0648c2b1bf48519c4d440b61bf8f4dd228cd2585): ``added_mass="fluid_added_mass"``.

gz's link axes are SDF's (x forward, y left, z up; ``frame="flu"``, the default) or the
vehicle's own (x forward, y starboard, z down; ``frame="frd"``). FRD -> FLU is the rotation
by pi about x, nu' = S nu with S = diag(1, -1, -1, 1, -1, -1), so a coefficient of force i
on nu_j (nu_k) is multiplied by s_i s_j (s_k).

What the element cannot hold is never dropped silently: each such term (a speed fade of the
linear damping, the hull's lift and drag, the cross-flow strips, a masked or differing
Coriolis term, the restoring forces, the fins, a thruster's command map, a propeller's
advance-speed term, torque and lag) is an entry of :attr:`GazeboExport.unrepresented` and a
comment in the XML. The rigid body comes as the link's ``<inertial>``
(:attr:`GazeboExport.inertial_xml`), each shaft propeller as gz's Thruster system
(:attr:`GazeboExport.thruster_xml`).

**Fossen-style set.** :func:`fossen_parameters` gives the matrices and constants of the
vehicle in the form of Fossen's MSS toolbox and Python Vehicle Simulator (``remus100.py``:
``M_RB``, ``M_A``, ``M``, the linear damping ``D``, the quadratic coefficients, the
restoring ``W``, ``B``, ``r_bg``, ``r_bb``, the hull lift/drag and cross-flow constants, and
per actuator its lag, limits and the constants of its fin or propeller), exactly the numbers
of the vehicle's kernel; :func:`write_fossen_py` and :func:`write_fossen_m` write them as a
Python dict literal and a MATLAB struct.

Sigma (given, or the vehicle's ``[calibration]`` sigma) is carried into every export as
comments: propagated to each exported number to first order, d(export)/d(coefficient) by
central differences through :func:`auvsid.sim.coefficients.with_coefficients`, the
coefficients taken as uncorrelated.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.sim.coefficients import _index, _unknown, source_data, with_coefficients
from auvsid.sim.layout import (
    A_G,
    A_H,
    A_KIND,
    A_MODE,
    A_PAR,
    A_TERMS,
    DOF_NAMES,
    KIND_FIN,
    MAP_QUADRATIC,
    MAP_SHAFT,
    MAP_TABLE,
    NP,
    PAIRS,
    Q_U2,
    VEL_NAMES,
    Ix,
)

__all__ = [
    "GZ_SOURCE",
    "GZ_THRUSTER_SOURCE",
    "GazeboExport",
    "fossen_parameters",
    "gazebo_hydrodynamics",
    "gz_hydrodynamics_wrench",
    "write_fossen_m",
    "write_fossen_py",
]

GZ_THRUSTER_SOURCE = ("gazebosim/gz-sim src/systems/thruster/Thruster.hh at commit "
                      "061b93b14bc8be6c2d48c6f865bc8d903810ec53")
GZ_SOURCE = ("gazebosim/gz-sim src/systems/hydrodynamics/Hydrodynamics.cc at commit "
             "6a4d78602e8ff2669d42af539276f93fd77036ea")
_GZ_FORCE = "xyzkmn"  # SNAME letters of the force / moment (gz's prefix)
_GZ_VEL = "UVWPQR"    # and of the velocity
#: FRD -> FLU: nu' = S nu (rotation by pi about x)
_S_FLU = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
_FAM = ("x", "y", "z", "p", "q", "r")  # SDF <fluid_added_mass> letters


def _vehicle(vehicle):
    from auvsid.sim.params import Vehicle

    if not isinstance(vehicle, Vehicle):
        raise InputError(f"expected a 6-DOF Vehicle (auvsid.sim.load_vehicle), got "
                         f"{type(vehicle).__name__}")
    return vehicle


# --------------------------------------------------------------------------- sigma


def _sigma_of(vehicle, sigma) -> dict[str, float]:
    """The sigma by coefficient name: given, else the vehicle's [calibration] sigma."""
    if sigma is None:
        cal = source_data(vehicle).get("calibration", {})
        sigma = cal.get("sigma", {}) if isinstance(cal, dict) else {}
    if not isinstance(sigma, Mapping):
        raise InputError(f"sigma must be a mapping {{coefficient name: sigma}}, got "
                         f"{type(sigma).__name__}")
    index, skipped = _index(source_data(vehicle))
    out = {}
    for nm, s in sigma.items():
        if nm not in index:
            raise InputError(f"sigma: {_unknown(nm, index, skipped)}")
        if isinstance(s, bool) or not isinstance(s, numbers.Real) or not (
                math.isfinite(float(s)) and float(s) >= 0):
            raise InputError(f"sigma of {nm!r} must be a finite number >= 0, got {s!r}")
        if float(s) > 0:
            out[nm] = float(s)
    return out


def _propagate(vehicle, fn: Callable, sigma: dict[str, float]) -> dict[str, float]:
    """First-order sigma of each number of ``fn(vehicle)`` (a flat {path: float}) from
    uncorrelated coefficient sigmas: sqrt(sum_k (d fn / d theta_k sigma_k)^2), the
    derivatives by central differences through the loader."""
    if not sigma:
        return {}
    from auvsid.sim.coefficients import coefficient_values

    base = fn(vehicle)
    acc = dict.fromkeys(base, 0.0)
    for nm, s in sigma.items():
        theta = float(coefficient_values(vehicle, [nm])[0])
        h = 1e-6 * max(abs(theta), 1e-3)
        up = fn(with_coefficients(vehicle, {nm: theta + h}))
        dn = fn(with_coefficients(vehicle, {nm: theta - h}))
        for k in acc:
            d = (up[k] - dn[k]) / (2.0 * h)
            acc[k] += (d * s) ** 2
    scale = {k: max(abs(v), 1e-300) for k, v in base.items()}
    # differences at rounding level of a number that does not depend on theta are not sigma
    return {k: math.sqrt(v) for k, v in acc.items()
            if v > 0 and math.sqrt(v) > 1e-9 * scale[k]}


# --------------------------------------------------------------------------- gz-sim


@dataclass(frozen=True)
class GazeboExport:
    """The gz-sim Hydrodynamics export of a vehicle.

    Attributes
    ----------
    xml : str
        The ``<plugin>`` element (an XML document: paste the element into the ``<model>``),
        with the unrepresented terms and the sigmas as comments.
    parameters : dict
        Plugin parameter name -> value (the numbers of the element).
    sigma : dict
        Parameter name -> first-order sigma, where the coefficients have one.
    unrepresented : tuple of str
        Every term of the vehicle the element does not hold, one line each.
    frame : {"flu", "frd"}
    fluid_added_mass : dict
        ``xx`` ... ``rr`` -> M_A entry (empty unless requested).
    inertial_xml : str
        The link's ``<inertial>`` element: mass, the CG's pose in the link frame, the
        inertia about the CG (from M_RB) and, with ``added_mass="fluid_added_mass"``, the
        ``<fluid_added_mass>``.
    thruster_xml : dict
        Actuator name -> gz-sim's Thruster system element, for each shaft propeller
        (``wageningen_linear``, ``nn_scaled``); what it cannot hold is listed too.
    """

    xml: str
    parameters: dict
    sigma: dict
    unrepresented: tuple
    frame: str
    fluid_added_mass: dict = field(default_factory=dict)
    inertial_xml: str = ""
    thruster_xml: dict = field(default_factory=dict)

    def write(self, path, *, overwrite: bool = False) -> Path:
        """Write :attr:`xml` to ``path`` (refused if it exists, unless ``overwrite``)."""
        return _write_text(path, self.xml, overwrite)


def _write_text(path, text: str, overwrite: bool) -> Path:
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(f"{str(path)!r} exists (pass overwrite=True to replace it)")
    path.write_text(text, encoding="utf-8")
    return path


def _gz_terms(p: np.ndarray) -> dict[str, float]:
    """The gz parameters of a kernel vector, in the vehicle's FRD axes."""
    MA = p[Ix.MA : Ix.MA + 36].reshape(6, 6)
    out: dict[str, float] = {}
    for i in range(6):  # the six diagonal added masses always (gz's defaults were not 0)
        out[f"{_GZ_FORCE[i]}Dot{_GZ_VEL[i]}"] = -float(MA[i, i])
    for i in range(6):
        for j in range(6):
            if i != j and MA[i, j] != 0.0:
                out[f"{_GZ_FORCE[i]}Dot{_GZ_VEL[j]}"] = -float(MA[i, j])  # X_vdot = -M_A
    for i in range(6):
        out[f"{_GZ_FORCE[i]}{_GZ_VEL[i]}"] = -float(p[Ix.D_LIN + i])  # X_u = -D_11
    for i in range(6):
        for a in range(6):
            c = float(p[Ix.Q_ABS + 6 * i + a])
            if c != 0.0 or a == i:
                out[f"{_GZ_FORCE[i]}{_GZ_VEL[a]}abs{_GZ_VEL[a]}"] = c  # nu_a |nu_a|
        for idx, (a, b) in enumerate(PAIRS):
            c = float(p[Ix.Q_PAIR + 21 * i + idx])
            if c != 0.0:
                out[f"{_GZ_FORCE[i]}{_GZ_VEL[a]}{_GZ_VEL[b]}"] = c  # nu_a nu_b
    return out


_GZ_NAME = re.compile(r"^([xyzkmn])(Dot)?([UVWPQR])(abs)?([UVWPQR])?$")


def _gz_parse(name: str) -> tuple[str, int, int, int | None]:
    m = _GZ_NAME.match(name)
    if not m or (m.group(2) and (m.group(4) or m.group(5))) or (m.group(4) and not m.group(5)):
        raise InputError(f"not a gz Hydrodynamics coefficient: {name!r}")
    i, j = _GZ_FORCE.index(m.group(1)), _GZ_VEL.index(m.group(3))
    k = _GZ_VEL.index(m.group(5)) if m.group(5) else None
    kind = "dot" if m.group(2) else "abs" if m.group(4) else "quad" if k is not None else "lin"
    return kind, i, j, k


def _to_flu(params: dict[str, float]) -> dict[str, float]:
    """FRD -> FLU: a coefficient of force i on nu_j (and nu_k) times s_i s_j (s_k)."""
    out = {}
    for nm, v in params.items():
        kind, i, j, k = _gz_parse(nm)
        s = _S_FLU[i] * _S_FLU[j] * (_S_FLU[k] if kind == "quad" else 1.0)
        out[nm] = float(s * v) if v != 0.0 else 0.0
    return out


def gz_hydrodynamics_wrench(parameters: Mapping[str, float], nu, nu_dot, *,
                            disable_coriolis: bool = False,
                            disable_added_mass: bool = False) -> np.ndarray:
    """The wrench gz-sim's Hydrodynamics system applies, transcribed from its source.

    ``Hydrodynamics::PreUpdate`` of :data:`GZ_SOURCE`, in the link frame, with the state
    derivative given (gz differences the state over its time step).

    Parameters
    ----------
    parameters : Mapping[str, float]
        Plugin parameters by gz name (missing ones are 0, as gz reads them).
    nu, nu_dot : array (6,)
        Velocity relative to the water [u, v, w, p, q, r] and its time derivative.

    Returns
    -------
    ndarray (6,)
        Force and moment on the link.
    """
    nu = np.asarray(nu, dtype=float)
    nu_dot = np.asarray(nu_dot, dtype=float)
    Ma = np.zeros((6, 6))
    lin = np.zeros((6, 6))
    absq = np.zeros((6, 6, 6))
    quad = np.zeros((6, 6, 6))
    for nm, v in parameters.items():
        kind, i, j, k = _gz_parse(nm)
        if kind == "dot":
            Ma[i, j] = v
        elif kind == "lin":
            lin[i, j] = v
        elif kind == "abs":
            absq[i, j, k] = v
        else:
            quad[i, j, k] = v
    amass = -Ma @ nu_dot
    d = np.diag(Ma)
    C = np.zeros((6, 6))  # Cmat of PreUpdate, entry by entry
    C[0, 4] = -d[2] * nu[2]
    C[0, 5] = -d[1] * nu[1]
    C[1, 3] = d[2] * nu[2]
    C[1, 5] = -d[0] * nu[0]
    C[2, 3] = -d[1] * nu[1]
    C[2, 4] = d[0] * nu[0]
    C[3, 1] = -d[2] * nu[2]
    C[3, 2] = d[1] * nu[1]
    C[3, 4] = -d[5] * nu[5]
    C[3, 5] = d[4] * nu[4]
    C[4, 0] = d[2] * nu[2]
    C[4, 2] = -d[0] * nu[0]
    C[4, 3] = d[5] * nu[5]
    C[4, 5] = -d[3] * nu[3]
    C[5, 0] = d[2] * nu[2]
    C[5, 1] = d[0] * nu[0]
    C[5, 3] = -d[4] * nu[4]
    C[5, 4] = d[3] * nu[3]
    cvec = -C @ nu
    D = -lin - absq @ np.abs(nu) - quad @ nu  # Dmat(i, j)
    total = D @ nu
    if not disable_added_mass:
        total = total + amass
    if not disable_coriolis:
        total = total + cvec
    return -total


def _vehicle_coriolis(p: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """-C_A(nu) nu of the vehicle (its Kirchhoff form and mask, auvsid.sim.dynamics)."""
    from auvsid.sim.dynamics import _m2c_times

    out = np.zeros(6)
    m2c = getattr(_m2c_times, "py_func", _m2c_times)  # the same code, without compiling it
    m2c(np.asarray(p, dtype=float), Ix.MA, np.asarray(nu, dtype=float), True, out)
    return out


_PROBES = np.array([[1.5, 0.2, -0.1, 0.05, -0.08, 0.12],
                    [0.3, -0.5, 0.4, -0.2, 0.1, -0.3],
                    [-0.8, 0.1, 0.3, 0.3, 0.25, 0.05]])


def gazebo_hydrodynamics(vehicle, *, link_name: str = "base_link", frame: str = "flu",
                         added_mass: str = "plugin", coriolis: str = "auto",
                         sigma: Mapping[str, float] | None = None) -> GazeboExport:
    """The gz-sim Hydrodynamics system element of a vehicle (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
    link_name : str
        The model's link the system acts on (its frame's origin must be the vehicle's body
        origin CO, its axes those of ``frame``).
    frame : {"flu", "frd"}
        The link's axes: SDF's x forward, y left, z up, or the vehicle's x forward,
        y starboard, z down.
    added_mass : {"plugin", "fluid_added_mass"}
        The added mass as the element's ``Dot`` parameters, or (gz-sim >= 9) as the link's
        ``<fluid_added_mass>`` (:attr:`GazeboExport.inertial_xml`).
    coriolis : {"auto", "gz", "off"}
        ``"auto"``: keep gz's Coriolis term where it reproduces the vehicle's C_A(nu_r) nu_r
        (to 1e-9 at probe velocities), else ``<disable_coriolis>`` and the term listed as
        unrepresented; ``"gz"``: keep gz's (the difference listed); ``"off"``: disable it.
    sigma : Mapping[str, float], optional
        Coefficient sigmas by name (default: the vehicle's ``[calibration]`` sigma).

    Returns
    -------
    GazeboExport

    Examples
    --------
    >>> from auvsid.sim import load_vehicle
    >>> gz = gazebo_hydrodynamics(load_vehicle("remus100-fossen"), frame="frd")
    >>> round(gz.parameters["xDotU"], 4), round(gz.parameters["xU"], 4)
    (-0.8389, -1.5934)
    """
    veh = _vehicle(vehicle)
    if frame not in ("flu", "frd"):
        raise InputError(f"frame must be 'flu' or 'frd', got {frame!r}")
    if added_mass not in ("plugin", "fluid_added_mass"):
        raise InputError(f"added_mass must be 'plugin' or 'fluid_added_mass', got {added_mass!r}")
    if coriolis not in ("auto", "gz", "off"):
        raise InputError(f"coriolis must be 'auto', 'gz' or 'off', got {coriolis!r}")
    if not isinstance(link_name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]*", link_name):
        raise InputError(f"link_name must be an SDF name, got {link_name!r}")
    p = veh.params
    sig = _sigma_of(veh, sigma)

    def flat(v):
        t = _gz_terms(v.params)
        return _to_flu(t) if frame == "flu" else t

    params = flat(veh)
    psig = _propagate(veh, flat, sig)
    unrep: list[str] = []

    # the Coriolis term: gz's Cmat from the diagonal against the vehicle's C_A(nu) nu
    frd = _gz_terms(p)
    dots = {k: v for k, v in frd.items() if "Dot" in k}
    mask = p[Ix.CA_MASK : Ix.CA_MASK + 36]
    worst = 0.0
    for nu in _PROBES:
        mine = _vehicle_coriolis(p, nu)
        theirs = (gz_hydrodynamics_wrench(dots, nu, np.zeros(6))
                  - gz_hydrodynamics_wrench(dots, nu, np.zeros(6), disable_coriolis=True))
        ref = max(np.max(np.abs(mine)), np.max(np.abs(theirs)), 1e-300)
        worst = max(worst, float(np.max(np.abs(mine - theirs)) / ref))
    matches = worst <= 1e-9
    vehicle_has_ca = bool(np.any(mask != 0.0)) and bool(np.any(p[Ix.MA : Ix.MA + 36] != 0.0))
    keep_gz = coriolis == "gz" or (coriolis == "auto" and matches)
    if added_mass == "fluid_added_mass":
        keep_gz = False  # no Dot parameters: gz's Cmat is zero; the physics engine's own
    if not matches and vehicle_has_ca and added_mass == "plugin":
        what = ("kept as gz forms it" if keep_gz else
                "disabled (<disable_coriolis>): the vehicle's added-mass Coriolis and Munk "
                "terms are missing in gz")
        zeroed = int(np.sum(mask == 0.0))
        unrep.append(
            f"added-mass Coriolis C_A(nu_r) nu_r: gz's term (Cmat of Hydrodynamics.cc, from the "
            f"diagonal Dot parameters only) differs from the vehicle's (Kirchhoff form of the "
            f"full M_A, {zeroed} of 36 entries masked) by up to {worst:.3g} of its size at "
            f"probe velocities; {what}")
    elif not matches and not vehicle_has_ca and keep_gz:
        unrep.append("added-mass Coriolis: the vehicle has none (coriolis = 'none' or no "
                     "added mass), gz's term is kept as requested")
    if added_mass == "fluid_added_mass" and np.any(p[Ix.MA : Ix.MA + 36] != 0.0):
        if not np.any(mask != 0.0):
            unrep.append("added mass as <fluid_added_mass>: the physics engine takes M_A into "
                         "the link's spatial inertia with its velocity terms, but this vehicle "
                         "has no Kirchhoff C_A (coriolis = 'none': its added-mass cross terms "
                         "are the quadratic coefficients exported above), so they would count "
                         "twice; use added_mass='plugin' with this vehicle")
        elif np.any(mask == 0.0):
            unrep.append(f"added mass as <fluid_added_mass>: the physics engine takes M_A into "
                         f"the link's spatial inertia with its velocity terms; the vehicle "
                         f"zeroes {int(np.sum(mask == 0.0))} of the 36 entries of its C_A, "
                         "the engine does not")
    fade = p[Ix.D_FADE : Ix.D_FADE + 6]
    for i in np.flatnonzero(fade):
        unrep.append(f"damping.speed_fade[{i}] = {float(fade[i])!r}: gz's linear damping "
                     f"{_GZ_FORCE[i]}{_GZ_VEL[i]} has no fade D exp(-k U_r); the value at rest "
                     f"-D = {params[f'{_GZ_FORCE[i]}{_GZ_VEL[i]}']!r} is exported")
    if p[Ix.LIFT_HALF_RHO_S] != 0.0:
        hs, cd0, cla = (float(p[k]) for k in (Ix.LIFT_HALF_RHO_S, Ix.LIFT_CD0, Ix.LIFT_CL_ALPHA))
        unrep.append(f"hull lift and drag (lift_drag: 1/2 rho S = {hs!r}, C_D0 = {cd0!r}, "
                     f"C_L_alpha = {cla!r}): no term of this element (gz's LiftDrag system "
                     "models one lifting surface)")
    if p[Ix.CF_COEF] != 0.0:
        unrep.append(f"cross-flow strip drag (cross_flow: {int(p[Ix.CF_N]) + 1} stations, "
                     f"coefficient {float(p[Ix.CF_COEF])!r} per station): no term of this element")
    m, r_g, _ = _rigid_body(p)
    W, B = float(p[Ix.W]), float(p[Ix.B])
    r_b = [float(x) + 0.0 for x in p[Ix.X_B : Ix.X_B + 3] * (_S_FLU[:3] if frame == "flu"
                                                            else 1.0)]  # + 0.0: no -0.0
    unrep.append(f"restoring forces: not parameters of this element. gz takes the weight m g "
                 f"from the link's <inertial> (inertial_xml: m = {m!r} kg; the vehicle's "
                 f"W = {W!r} N) and the buoyancy from the link's collision volume (gz's Buoyancy "
                 f"system): B = {B!r} N needs {B / (veh.rho * veh.g)!r} m^3 at water density "
                 f"{veh.rho!r} and g = {veh.g!r}, centred at r_b = {r_b} m")
    thrusters: dict[str, str] = {}
    for a in veh.actuators:
        b = _block(p, a.index)
        if a.kind != "fin" and int(b[A_MODE]) == MAP_SHAFT:
            thrusters[a.name] = _gz_thruster(veh, a, b, unrep)
            continue
        via = ("LiftDrag system (one per fin)" if a.kind == "fin" else
               "Thruster system, which takes thrust commands in N: the command-to-thrust map "
               f"({a.model}) stays with the controller")
        unrep.append(f"actuators.{a.name} ({a.kind}, {a.model}): gz's {via}; not exported")

    fam: dict[str, float] = {}
    if added_mass == "fluid_added_mass":
        MA = p[Ix.MA : Ix.MA + 36].reshape(6, 6).copy()
        if frame == "flu":
            MA = _S_FLU[:, None] * MA * _S_FLU[None, :]
        for i in range(6):
            for j in range(i, 6):
                fam[f"{_FAM[i]}{_FAM[j]}"] = float(MA[i, j]) if MA[i, j] != 0.0 else 0.0
        params = {k: v for k, v in params.items() if "Dot" not in k}
    inertial = _inertial_xml(veh, frame, fam)
    disable = not keep_gz
    xml = _gz_xml(veh, link_name, frame, params, psig, unrep, disable, added_mass)
    return GazeboExport(xml=xml, parameters=params, sigma=psig, unrepresented=tuple(unrep),
                        frame=frame, fluid_added_mass=fam, inertial_xml=inertial,
                        thruster_xml=thrusters)


def _gz_thruster(veh, a, b: np.ndarray, unrep: list[str]) -> str:
    """gz-sim's Thruster system element of a shaft propeller (:data:`GZ_THRUSTER_SOURCE`).

    gz's thrust is F = rho C_T D^4 |omega| omega (omega in rad/s); the vehicle's bollard
    thrust is (1 - t) c_T0 n |n| (n = omega / 2 pi in rev/s), so
    C_T = (1 - t) c_T0 / ((2 pi)^2 rho D^4).
    """
    par = b[A_PAR:]
    c_t0, c_tj, c_q0, c_qj, one_t = (float(par[i]) for i in range(5))
    native = {}
    src = source_data(veh)
    for e in src.get("actuators", []) if isinstance(src.get("actuators"), list) else []:
        if isinstance(e, dict) and e.get("name") == a.name:
            native = e.get("map", {})
    diameter = float(native["diameter"]) if "diameter" in native else 1.0
    ct = one_t * c_t0 / ((2.0 * math.pi) ** 2 * veh.rho * diameter**4)
    n_max = a.upper / 60.0  # rpm -> rev/s
    t_max = one_t * c_t0 * n_max * n_max
    t_min = -one_t * c_t0 * (a.lower / 60.0) ** 2
    who = f"actuators.{a.name} (gz Thruster system)"
    if "diameter" not in native:
        unrep.append(f"{who}: the map ({a.model}) gives no diameter; propeller_diameter = 1 m, "
                     "with the thrust coefficient scaled to it")
    if c_tj != 0.0:
        unrep.append(f"{who}: the advance-speed term c_TJ V_a |n| = {c_tj!r} V_a |n| of the "
                     "thrust is not in gz's law rho C_T D^4 |omega| omega; the bollard thrust is "
                     "exported")
    if c_q0 != 0.0 or c_qj != 0.0:
        unrep.append(f"{who}: the shaft torque (c_Q0 = {c_q0!r}) is not a parameter of gz's "
                     "Thruster system")
    unrep.append(f"{who}: the first-order lag T = {a.time_constant!r} s and the thrust "
                 f"direction {list(a.direction)} at {list(a.position)} m are the model's: the "
                 f"joint '{a.name}_joint' must turn about that axis at that point")
    lines = ['<?xml version="1.0"?>',
             _xml_comment(f"{veh.name}: actuator {a.name} as gz-sim's Thruster system "
                          f"({GZ_THRUSTER_SOURCE}); F = fluid_density thrust_coefficient "
                          "propeller_diameter^4 |omega| omega, omega in rad/s, thrust "
                          "commands in N"),
             '<plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">',
             f"  <joint_name>{a.name}_joint</joint_name>",
             f"  <fluid_density>{float(veh.rho)!r}</fluid_density>",
             f"  <propeller_diameter>{diameter!r}</propeller_diameter>",
             f"  <thrust_coefficient>{ct!r}</thrust_coefficient>",
             f"  <max_thrust_cmd>{t_max!r}</max_thrust_cmd>",
             f"  <min_thrust_cmd>{t_min!r}</min_thrust_cmd>",
             "</plugin>"]
    return "\n".join(lines) + "\n"


def _rigid_body(p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, r_g, I_CG) from M_RB = [[m I, -m S(r_g)], [m S(r_g), I_CO]] (Fossen 2021,
    ch. 3), with I_CG = I_CO + m S(r_g)^2 (the parallel-axis theorem)."""
    MRB = p[Ix.MRB : Ix.MRB + 36].reshape(6, 6)
    m = float(MRB[0, 0])
    S = MRB[3:, :3] / m
    r_g = np.array([S[2, 1], S[0, 2], S[1, 0]])
    return m, r_g, MRB[3:, 3:] + m * S @ S


def _inertial_xml(veh, frame: str, fam: dict) -> str:
    """The link's SDF ``<inertial>``: mass, the CG's position in the link frame, the
    inertia about the CG, and (if given) the ``<fluid_added_mass>``."""
    m, r_g, I = _rigid_body(veh.params)
    if frame == "flu":
        s3 = _S_FLU[:3]
        r_g, I = s3 * r_g, s3[:, None] * I * s3[None, :]
    r_g = [float(x) if x != 0.0 else 0.0 for x in r_g]
    I = [[float(x) if x != 0.0 else 0.0 for x in row] for row in I]
    lines = ['<?xml version="1.0"?>',
             _xml_comment(f"{veh.name}: the link's rigid body in {frame.upper()} axes, the link "
                          "origin at the vehicle's body origin CO (auvsid.sim.export)"),
             "<inertial>", f"  <mass>{m!r}</mass>",
             f"  <pose>{r_g[0]!r} {r_g[1]!r} {r_g[2]!r} 0 0 0</pose>", "  <inertia>"]
    for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        tag = "i" + "xyz"[a] + "xyz"[b]
        lines.append(f"    <{tag}>{I[a][b]!r}</{tag}>")
    lines.append("  </inertia>")
    if fam:
        lines.append("  <fluid_added_mass>")
        lines += [f"    <{k}>{v!r}</{k}>" for k, v in fam.items()]
        lines.append("  </fluid_added_mass>")
    lines.append("</inertial>")
    return "\n".join(lines) + "\n"


def _xml_comment(text: str) -> str:
    return "<!-- " + text.replace("--", "- -") + " -->"


def _gz_xml(veh, link, frame, params, psig, unrep, disable_coriolis, added_mass) -> str:
    axes = ("x forward, y left, z up (SDF)" if frame == "flu"
            else "x forward, y starboard, z down (the vehicle's)")
    lines = ['<?xml version="1.0"?>',
             _xml_comment(f"{veh.name}: gz-sim Hydrodynamics parameters written by "
                          f"auvsid.sim.export.gazebo_hydrodynamics from {veh.path}"),
             _xml_comment(f"names and force law: {GZ_SOURCE}; every parameter is the "
                          "derivative with its sign (xDotU = -M_A[0,0], xU = -D_11, xUabsU = "
                          "X_u|u|)"),
             _xml_comment(f"link axes: {axes}; the link origin is the vehicle's body origin "
                          "CO; docs/theory/vehicle-export.md")]
    for u in unrep:
        lines.append(_xml_comment(f"NOT REPRESENTED: {u}"))
    lines.append('<plugin filename="gz-sim-hydrodynamics-system" '
                 'name="gz::sim::systems::Hydrodynamics">')
    lines.append(f"  <link_name>{link}</link_name>")
    lines.append(f"  <water_density>{veh.rho!r}</water_density>")
    for k, v in params.items():
        line = f"  <{k}>{v!r}</{k}>"
        if k in psig:
            line += " " + _xml_comment(f"sigma {psig[k]:.6g}")
        lines.append(line)
    if disable_coriolis:
        lines.append("  <disable_coriolis>true</disable_coriolis>")
    if added_mass == "fluid_added_mass":
        lines.append("  " + _xml_comment("added mass: the link's <fluid_added_mass>"))
    lines.append("</plugin>")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- Fossen-style


def _block(p: np.ndarray, idx: int) -> np.ndarray:
    o = int(p[NP + idx])
    return p[o : o + int(p[o + A_TERMS])]


def _quadratic_names(p: np.ndarray) -> dict[str, float]:
    out = {}
    for i in range(6):
        for idx, (a, b) in enumerate(PAIRS):
            c = float(p[Ix.Q_PAIR + 21 * i + idx])
            if c != 0.0:
                out[f"{DOF_NAMES[i]}_{VEL_NAMES[a]}{VEL_NAMES[b]}"] = c
        for a in range(6):
            c = float(p[Ix.Q_ABS + 6 * i + a])
            if c != 0.0:
                out[f"{DOF_NAMES[i]}_{VEL_NAMES[a]}|{VEL_NAMES[a]}|"] = c
    return out


def fossen_parameters(vehicle) -> dict:
    """The vehicle as a Fossen-style parameter set (MSS / Python Vehicle Simulator form).

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    dict
        ``M_RB``, ``M_A``, ``M``, ``M_inv`` (6x6 lists, about the body origin CO, FRD axes),
        ``C_A_mask`` (1 where an entry of the Kirchhoff C_A(nu_r) is kept), ``D`` (6x6, the
        linear damping diag(D_ii), force -D nu_r), ``D_speed_fade`` (k_i of
        D_ii exp(-k_i U_r)), ``quadratic`` (F_ab of F_ab nu_a nu_b and F_a|a|, Prestero's
        names), ``W``, ``B``, ``r_bg``, ``r_bb``, ``lift_drag`` and ``cross_flow`` (where the
        vehicle has them), ``actuators`` (per actuator: lag ``T``, limits, position, and for a
        fin ``B_delta`` = its force and moment per q delta with ``X_dd``; for a propeller or
        thruster ``g_T``, ``g_Q`` and its map's constants), ``rho``, ``g``, ``name``,
        ``source``. Every number is the vehicle kernel's.

    Examples
    --------
    >>> from auvsid.sim import load_vehicle
    >>> fp = fossen_parameters(load_vehicle("remus100-fossen"))
    >>> round(fp["M_A"][1][1], 4), fp["actuators"][1]["name"]
    (29.4376, 'delta_r')
    """
    veh = _vehicle(vehicle)
    p = veh.params
    mat = {k: veh.matrix(k) for k in ("MRB", "MA", "MINV")}
    out: dict = {
        "name": veh.name, "source": veh.source, "rho": float(veh.rho), "g": float(veh.g),
        "M_RB": mat["MRB"].tolist(), "M_A": mat["MA"].tolist(),
        "M": (mat["MRB"] + mat["MA"]).tolist(), "M_inv": mat["MINV"].tolist(),
        "C_A_mask": p[Ix.CA_MASK : Ix.CA_MASK + 36].reshape(6, 6).tolist(),
        "D": np.diag(p[Ix.D_LIN : Ix.D_LIN + 6]).tolist(),
        "D_speed_fade": p[Ix.D_FADE : Ix.D_FADE + 6].tolist(),
        "quadratic": _quadratic_names(p),
        "W": float(p[Ix.W]), "B": float(p[Ix.B]),
        "r_bg": p[Ix.X_G : Ix.X_G + 3].tolist(), "r_bb": p[Ix.X_B : Ix.X_B + 3].tolist(),
    }
    if p[Ix.LIFT_HALF_RHO_S] != 0.0:
        hs = float(p[Ix.LIFT_HALF_RHO_S])
        out["lift_drag"] = {"half_rho_S": hs, "S": 2.0 * hs / float(veh.rho),
                            "CD_0": float(p[Ix.LIFT_CD0]), "CL_alpha": float(p[Ix.LIFT_CL_ALPHA]),
                            "k_induced": float(p[Ix.LIFT_K_INDUCED])}
    if p[Ix.CF_COEF] != 0.0:
        out["cross_flow"] = {"x0": float(p[Ix.CF_X0]), "dx": float(p[Ix.CF_DX]),
                             "n_intervals": int(p[Ix.CF_N]), "coef": float(p[Ix.CF_COEF])}
    src = source_data(veh)
    entries = src["actuators"] if isinstance(src.get("actuators"), list) else []
    by_name = {e.get("name"): e for e in entries if isinstance(e, dict)}
    acts = []
    for a in veh.actuators:
        b = _block(p, a.index)
        d: dict = {"name": a.name, "kind": a.kind, "model": a.model, "unit": a.unit,
                   "T": float(a.time_constant), "lower": float(a.lower),
                   "upper": float(a.upper), "neutral": float(a.neutral),
                   "position": list(a.position)}
        native = by_name.get(a.name, {})
        if b[A_KIND] == KIND_FIN:
            d["axis"] = list(a.axis)
            d["B_delta"] = b[A_G : A_G + 6].tolist()  # force, moment per q delta
            d["X_dd"] = float(b[A_H])
            d["dynamic_pressure"] = "u2" if b[A_MODE] == Q_U2 else "u2_plus_normal"
            for k in ("area", "C_L_delta", "C_D_delta2"):
                if k in native:
                    d[k] = float(native[k])
        else:
            d["direction"] = list(a.direction)
            d["g_T"] = b[A_G : A_G + 6].tolist()
            d["g_Q"] = b[A_H : A_H + 6].tolist()
            par = b[A_PAR:]
            mode = int(b[A_MODE])
            if mode == MAP_SHAFT:
                d.update(zip(("c_T0", "c_TJ", "c_Q0", "c_QJ", "one_minus_t", "torque_scale",
                              "one_minus_w"), par[:7].tolist(), strict=True))
            elif mode == MAP_QUADRATIC:
                d.update(zip(("k_forward", "k_reverse", "dead_zone_lo", "dead_zone_hi",
                              "torque_ratio"), par[:5].tolist(), strict=True))
            elif mode == MAP_TABLE:
                m = int(par[1])
                d["torque_ratio"] = float(par[0])
                d["command"] = par[2 : 2 + m].tolist()
                d["thrust_N"] = par[2 + m : 2 + 2 * m].tolist()
            mp = native.get("map", {})
            d["map"] = {k: v for k, v in mp.items() if k not in ("command", "thrust_N")}
        acts.append(d)
    out["actuators"] = acts
    return out


def _flatten(x, path: str, out: dict) -> dict:
    if isinstance(x, dict):
        for k, v in x.items():
            _flatten(v, f"{path}.{k}" if path else str(k), out)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            _flatten(v, f"{path}[{i}]", out)
    elif isinstance(x, float | int) and not isinstance(x, bool):
        out[path] = float(x)
    return out


def _fossen_sigma(veh, sigma) -> tuple[dict[str, float], dict[str, float]]:
    """(coefficient sigmas, propagated sigma of each exported number by path)."""
    sig = _sigma_of(veh, sigma)
    return sig, _propagate(veh, lambda v: _flatten(fossen_parameters(v), "", {}), sig)


def _py_value(v) -> str:
    if isinstance(v, float):
        if math.isinf(v):
            return "INF" if v > 0 else "-INF"
        if math.isnan(v):
            return "NAN"
        return repr(v)
    if isinstance(v, bool | int | str) or v is None:
        return repr(v)
    raise InputError(f"cannot write {v!r}")


def _py_lines(x, path: str, sig: dict, indent: int, out: list[str], lead: str) -> None:
    pad = "    " * indent
    if isinstance(x, dict):
        out.append(f"{pad}{lead}{{")
        for k, v in x.items():
            _py_lines(v, f"{path}.{k}" if path else k, sig, indent + 1, out, f"{k!r}: ")
        out.append(f"{pad}}},")
    elif isinstance(x, list) and x and all(isinstance(r, list) for r in x):
        out.append(f"{pad}{lead}[")
        for i, row in enumerate(x):
            s = [sig.get(f"{path}[{i}][{j}]", 0.0) for j in range(len(row))]
            note = f"  # sigma {[float(f'{t:.6g}') for t in s]}" if any(s) else ""
            out.append(f"{pad}    [{', '.join(_py_value(v) for v in row)}],{note}")
        out.append(f"{pad}],")
    elif isinstance(x, list) and x and all(isinstance(r, dict) for r in x):
        out.append(f"{pad}{lead}[")
        for i, r in enumerate(x):
            _py_lines(r, f"{path}[{i}]", sig, indent + 1, out, "")
        out.append(f"{pad}],")
    elif isinstance(x, list):
        s = [sig.get(f"{path}[{i}]", 0.0) for i in range(len(x))]
        note = f"  # sigma {[float(f'{t:.6g}') for t in s]}" if any(s) else ""
        out.append(f"{pad}{lead}[{', '.join(_py_value(v) for v in x)}],{note}")
    else:
        note = f"  # sigma {sig[path]:.6g}" if path in sig else ""
        out.append(f"{pad}{lead}{_py_value(x)},{note}")


def _header(veh, what: str, given: dict, sig: dict, c: str) -> list[str]:
    lines = [f"{c} {veh.name}: Fossen-style parameter set ({what}) written by auvsid.sim.export",
             f"{c} from the vehicle loaded from {veh.path}.",
             f"{c} Axes x forward, y starboard, z down, about the body origin CO; SI units;",
             f"{c} the equations these numbers enter: docs/theory/vehicle-models.md,",
             f"{c} docs/theory/vehicle-export.md."]
    if sig:
        lines.append(f"{c} 'sigma' comments: first-order standard deviations propagated from the "
                     "coefficient sigmas (uncorrelated).")
    for nm, s in given.items():
        lines.append(f"{c}   coefficient {nm}: sigma {s:.6g}")
    return lines


def write_fossen_py(vehicle, path, *, sigma: Mapping[str, float] | None = None,
                    overwrite: bool = False) -> Path:
    """Write :func:`fossen_parameters` as a Python module holding the dict ``VEHICLE``.

    The numbers are written as their shortest exact repr (infinite dead-zone bounds as the
    module's ``INF``), so ``VEHICLE`` equals :func:`fossen_parameters` exactly; sigmas as
    comments. Refuses an existing file unless ``overwrite``.
    """
    veh = _vehicle(vehicle)
    path = Path(path)
    if path.suffix != ".py":
        raise InputError(f"{str(path)!r} must end in .py")
    given, sig = _fossen_sigma(veh, sigma)
    body: list[str] = []
    _py_lines(fossen_parameters(veh), "", sig, 0, body, "VEHICLE = ")
    body[-1] = body[-1].rstrip(",")
    head = _header(veh, "Python dict", given, sig, "#")
    text = "\n".join([*head, "", 'INF = float("inf")', 'NAN = float("nan")', "", *body]) + "\n"
    return _write_text(path, text, overwrite)


def _m_field(k: str) -> str:
    k = re.sub(r"\|([a-z])\|", r"abs\1", str(k))
    k = re.sub(r"[^A-Za-z0-9_]", "_", k)
    return k if re.match(r"[A-Za-z]", k) else f"f_{k}"


def _m_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "[]"
    if isinstance(v, str):
        return "'" + v.replace("'", "''") + "'"
    if isinstance(v, float):
        return "Inf" if v == math.inf else "-Inf" if v == -math.inf else (
            "NaN" if math.isnan(v) else repr(v))
    if isinstance(v, int):
        return repr(v)
    if isinstance(v, list) and v and all(isinstance(r, list) for r in v):
        return "[" + "; ".join(", ".join(_m_value(x) for x in r) for r in v) + "]"
    if isinstance(v, list):
        return "[" + ", ".join(_m_value(x) for x in v) + "]"
    raise InputError(f"cannot write {v!r} as MATLAB")


def _m_lines(x, target: str, path: str, sig: dict, out: list[str]) -> None:
    if isinstance(x, dict):
        for k, v in x.items():
            _m_lines(v, f"{target}.{_m_field(k)}", f"{path}.{k}" if path else k, sig, out)
        return
    if isinstance(x, list) and x and all(isinstance(r, dict) for r in x):
        out.append(f"{target} = cell(1, {len(x)});")
        for i, r in enumerate(x):
            out.append(f"{target}{{{i + 1}}} = struct();")
            _m_lines(r, f"{target}{{{i + 1}}}", f"{path}[{i}]", sig, out)
        return
    flat = _flatten(x, path, {}) if isinstance(x, list) else {path: x}
    s = {k: sig[k] for k in flat if k in sig}
    note = ""
    if s:
        note = "  % sigma " + ", ".join(f"{k[len(path):] or '='} {v:.6g}" for k, v in s.items())
    out.append(f"{target} = {_m_value(x)};{note}")


def write_fossen_m(vehicle, path, *, sigma: Mapping[str, float] | None = None,
                   overwrite: bool = False, var: str = "vehicle") -> Path:
    """Write :func:`fossen_parameters` as a MATLAB script defining the struct ``var``.

    Matrices as MATLAB matrices, the actuators as a cell array of structs, ``F_a|a|`` field
    names as ``F_aabsa``; numbers as their shortest exact decimal; sigmas as comments.
    Refuses an existing file unless ``overwrite``.
    """
    veh = _vehicle(vehicle)
    path = Path(path)
    if path.suffix != ".m":
        raise InputError(f"{str(path)!r} must end in .m")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", var):
        raise InputError(f"var must be a MATLAB identifier, got {var!r}")
    given, sig = _fossen_sigma(veh, sigma)
    body = [f"{var} = struct();"]
    _m_lines(fossen_parameters(veh), var, "", sig, body)
    text = "\n".join([*_header(veh, "MATLAB struct", given, sig, "%"), "", *body]) + "\n"
    return _write_text(path, text, overwrite)
