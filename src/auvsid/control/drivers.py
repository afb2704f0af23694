"""Motion controllers by vehicle: the mission's set points to the vehicle's command vector.

A mission gives set points (heading, depth and a propeller rate or a speed for a vehicle that
flies a path; a pose x, y, z, psi for a hovering ROV). :func:`driver_for` returns, for a
vehicle, the object that turns them into the vehicle's commands in the order of its vehicle
file (``vehicle.command_names``):

=====================  ==========  ===================================================
layout                 driver      controller used
=====================  ==========  ===================================================
REMUS 100 (n, δr, δs)  ``"auv"``   :class:`auvsid.control.autopilot.Autopilot` (unchanged)
propeller + fins       ``"auv"``   :class:`auvsid.control.fin_mixing.FinAutopilot`
thrusters only         ``"rov"``   :class:`auvsid.control.rov.ROVController` + allocation
MMG ship (δ, n)        ``"ship"``  :class:`auvsid.control.ship.ShipHeadingAutopilot`,
                                   propeller at a constant rate
=====================  ==========  ===================================================

Every driver has ``kind``, ``command_names``, ``missions`` (the missions it can fly),
``rest`` (the commands of a vehicle at rest: zero, or a thruster's neutral PWM),
``reset(eta, nu)``, ``step(eta, nu, h, psi_ref=, z_ref=, rpm_ref=, u_ref=, target=,
applied=)`` (the command list) and ``states()`` (the controller states logged in the columns
of :data:`auvsid.control.autopilot.STATE_NAMES`; a state a controller does not have is 0).

The drivers take a loaded vehicle (this layer does not load or run the simulator): a 6-DOF
vehicle file's :class:`auvsid.sim.Vehicle`, or a :class:`ShipVehicle`, which
:func:`auvsid.missions.vehicles.load_any_vehicle` builds for an MMG ship with its Nomoto
model and turning radius measured on the ship's simulator; the ship runs on
:class:`auvsid.missions.vehicles.ShipPlant`.

>>> from auvsid.sim import load_vehicle
>>> d = driver_for(load_vehicle("torpedo-fossen"))
>>> d.kind, d.command_names[:2], d.missions
('auv', ('n', 'delta_top'), ('circle', 'waypoints', 'lawnmower'))
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from auvsid._actuated import ActuatorCommands
from auvsid._validation import InputError

__all__ = ["driver_for", "vehicle_kind", "is_remus_layout", "gains_for", "ShipVehicle",
           "ShipActuator", "AUVDriver", "ROVDriver", "ShipDriver", "PATH_MISSIONS",
           "ROV_MISSIONS", "SHIP_SPEED_M_S"]

#: Missions of a vehicle that flies a path (REMUS, the torpedo, the ship).
PATH_MISSIONS = ("circle", "waypoints", "lawnmower")
#: Missions of a hovering ROV.
ROV_MISSIONS = ("station", "waypoints")
#: Approach speed of the KVLCC2 model (m/s): Fn = 0.142, 15.5 kn at full scale (SIMMAN 2020
#: instructions, KVLCC2 case 1.2), the speed of the MARIN manoeuvring tests.
SHIP_SPEED_M_S = 1.18
#: The ROV's waypoint set-point speed (m/s) and turn rate (rad/s) when the mission gives no
#: speed: those of the BlueROV2 waypoint test (``docs/vehicles/bluerov2.md``).
ROV_SPEED_M_S = 0.3
ROV_TURN_RATE = 0.3

_REMUS = ("n", "delta_r", "delta_s")


def is_remus_layout(vehicle) -> bool:
    """True for a vehicle whose commands are REMUS 100's ``n, delta_r, delta_s``."""
    return tuple(getattr(vehicle, "command_names", ())) == _REMUS


def vehicle_kind(vehicle) -> str:
    """``"ship"`` (an MMG ship), ``"rov"`` (thrusters only) or ``"auv"`` (one propeller and
    fins); anything else is refused with one line."""
    if getattr(vehicle, "is_ship", False):
        return "ship"
    acts = tuple(getattr(vehicle, "actuators", ()))
    kinds = [a.kind for a in acts]
    if acts and all(k == "thruster" for k in kinds):
        return "rov"
    if kinds.count("propeller") == 1 and "fin" in kinds and set(kinds) <= {"propeller", "fin"}:
        return "auv"
    raise InputError(f"vehicle {getattr(vehicle, 'name', '?')!r}: no motion controller for "
                     f"actuators {', '.join(kinds) or 'none'} (one propeller and fins, or "
                     "thrusters only, or an MMG ship)")


# --------------------------------------------------------------------------- the ship


@dataclass(frozen=True)
class ShipActuator:
    """An actuator of a :class:`ShipVehicle` (the attributes of :class:`auvsid.sim.Actuator`
    the missions and the platform read)."""

    name: str
    kind: str
    index: int
    unit: str
    lower: float
    upper: float
    neutral: float
    time_constant: float

    @property
    def log_unit(self) -> str:
        return self.unit

    @property
    def limit(self) -> float:
        return max(abs(self.lower), abs(self.upper))


@dataclass(frozen=True, eq=False)
class ShipVehicle(ActuatorCommands):
    """A 3-DOF MMG ship seen as a vehicle: ``name``, ``path``, ``limits``, ``actuators``
    (``delta`` rad, ``n`` rps), ``command_names``, ``command_units``, ``neutral``.

    The rudder limit is the steering gear's; the propeller range [0, 2 n_sp] (n_sp the
    self-propulsion rate at :data:`SHIP_SPEED_M_S`) is the range the operator may command
    (the MMG method has no propeller limit; its propeller model is for ahead running);
    ``limits.depth_max_m`` is 0: a ship sails at the surface. ``nomoto`` (K 1/s, T s) and
    ``turning_radius_m`` are measured on the ship's simulator, ``rps_for_speed(u)`` is its
    self-propulsion rate; :func:`auvsid.missions.vehicles.load_any_vehicle` builds one.
    """

    is_ship = True

    name: str
    path: str
    ship: object
    n_sp: float
    limits: object
    actuators: tuple
    nomoto: tuple = (math.nan, math.nan)
    turning_radius_m: float = math.nan
    rps_for_speed: object = None

    @property
    def time_constants(self) -> tuple:
        return tuple(a.time_constant for a in self.actuators)


def gains_for(vehicle):
    """The speed, heading, depth and guidance gains a vehicle's missions use.

    REMUS 100: its gains file (:func:`auvsid.control.load_gains`). A propeller-and-fins AUV
    without a gains file: REMUS 100 (Fossen)'s, the values PVS ``torpedo.py`` uses for its
    own autopilot (:class:`~auvsid.control.fin_mixing.FinAutopilot`'s default). The ship:
    cruise rate = the self-propulsion rate at :data:`SHIP_SPEED_M_S`, the turning radius of
    its steady 35° turn (simulated), ILOS guidance with a look-ahead of 3 ship lengths
    (Fossen 2021 §12.4 recommends 1.5-2.5 L and more for a slow-turning ship) and an
    acceptance radius of 2 L. The ROV: None (its set points are poses).
    """
    from auvsid.control.gains import (
        AutopilotGains,
        GuidanceGains,
        PlanLimits,
        SpeedGains,
        available_gains,
        load_gains,
    )

    veh = vehicle
    kind = vehicle_kind(veh)
    if kind == "rov":
        return None
    if kind == "auv":
        return load_gains(veh.name if veh.name in available_gains() else "remus100-fossen")
    base = load_gains("remus100-fossen")
    radius = float(veh.turning_radius_m)
    L = float(veh.ship.length)
    rpm = 60.0 * veh.n_sp
    return AutopilotGains(
        vehicle=veh.name,
        speed=SpeedGains(rpm=rpm, rpm_per_mps=rpm / SHIP_SPEED_M_S, Kp=0.0, Ki=0.0),
        heading=base.heading, depth=base.depth,
        guidance=GuidanceGains(law="ilos", delta=3.0 * L, kappa=0.2, gamma=0.0,
                               acceptance_radius=2.0 * L, ref_wn=base.guidance.ref_wn),
        plan=PlanLimits(turning_radius_m=radius),
        source=f"derived from {veh.path} (auvsid.control.drivers.gains_for)")


# --------------------------------------------------------------------------- drivers

def _auv_states(ap) -> tuple[float, ...]:
    hd, dp = ap.heading, ap.depth
    return (hd.psi_d, hd.r_d, hd.a_d, hd.e_int, hd.sigma, dp.z_d, dp.theta_d, dp.z_int,
            dp.theta_int, ap.speed.u_int)


class AUVDriver:
    """Speed, heading and depth for a propeller-and-fins AUV: REMUS 100's
    :class:`~auvsid.control.autopilot.Autopilot` (the same calls as before drivers
    existed), or :class:`~auvsid.control.fin_mixing.FinAutopilot` for any other fins."""

    kind = "auv"
    missions = PATH_MISSIONS

    def __init__(self, vehicle, gains, *, anti_windup: bool = True,
                 heading_law: str | None = None):
        self.vehicle, self.gains = vehicle, gains
        self.command_names = tuple(vehicle.command_names)
        self.rest = [0.0] * len(self.command_names)
        if is_remus_layout(vehicle):
            from auvsid.control.autopilot import Autopilot

            self.ap = Autopilot.for_vehicle(vehicle, gains=gains, anti_windup=anti_windup,
                                            heading_law=heading_law)
        else:
            from auvsid.control.fin_mixing import FinAutopilot

            g = gains if heading_law is None else dataclasses.replace(
                gains, heading=dataclasses.replace(gains.heading, law=heading_law))
            self.ap = FinAutopilot(vehicle, g, n_max=float(vehicle.limits.n_max_rpm),
                                   anti_windup=anti_windup)

    @property
    def heading_law(self) -> str:
        return self.ap.heading.law

    def reset(self, eta, nu) -> None:
        self.ap.reset(psi=float(eta[5]), z=float(eta[2]))

    def step(self, eta, nu, h: float, *, psi_ref: float, z_ref: float, rpm_ref=None,
             u_ref=None, target=None, applied=None) -> list:
        return list(self.ap.step(eta, nu, psi_ref, z_ref, h, rpm_ref=rpm_ref, u_ref=u_ref))

    def states(self) -> tuple[float, ...]:
        return self.ap.states() if hasattr(self.ap, "states") else _auv_states(self.ap)


class ROVDriver:
    """4-DOF pose control of a thruster-driven ROV: :class:`~auvsid.control.rov.
    ROVController` (PID per degree of freedom, thrust allocation, PWM through the thruster
    tables). ``step`` takes the pose set point ``target`` = (x, y, z, psi)."""

    kind = "rov"
    missions = ROV_MISSIONS
    heading_law = "pose-pid"

    def __init__(self, vehicle):
        from auvsid.control.rov import ROVController

        self.vehicle, self.gains = vehicle, None
        self.command_names = tuple(vehicle.command_names)
        self.ap = ROVController.from_vehicle(vehicle)
        self.rest = [float(v) for v in vehicle.neutral]

    def reset(self, eta, nu) -> None:
        self.ap.reset()

    def step(self, eta, nu, h: float, *, psi_ref=None, z_ref=None, rpm_ref=None, u_ref=None,
             target=None, applied=None) -> list:
        return [float(v) for v in self.ap.step(eta, nu, target, h)]

    def states(self) -> tuple[float, ...]:
        e = self.ap.e_int   # x, y, z, psi integrals; the AUV columns' other states are 0
        return (0.0, 0.0, 0.0, float(e[3]), 0.0, 0.0, 0.0, float(e[2]), 0.0, 0.0)


class ShipDriver:
    """Heading autopilot of a ship (:class:`~auvsid.control.ship.ShipHeadingAutopilot`,
    placed on the Nomoto model measured from a 5° rudder step of the ship itself) and the
    propeller at a constant rate: ``rpm_ref`` / 60 rps, or for a speed set point the
    self-propulsion rate of that speed (feed-forward: the MMG propeller has no speed loop
    here). Depth set points are ignored (a ship has none; the plan check refuses a depth)."""

    kind = "ship"
    missions = PATH_MISSIONS
    heading_law = "nomoto-pid"

    def __init__(self, vehicle, gains, control_dt: float):
        from auvsid.control.ship import ShipHeadingAutopilot

        self.vehicle, self.gains = vehicle, gains
        self.command_names = tuple(vehicle.command_names)
        self.rest = [0.0, 0.0]
        K, T = vehicle.nomoto
        ship = vehicle.ship
        self.ap = ShipHeadingAutopilot(K, T, delta_max=float(ship.delta_max),
                                       delta_rate=float(ship.delta_rate), dt=float(control_dt))
        self._n_hi = float(vehicle.actuators[1].upper)

    def reset(self, eta, nu) -> None:
        self.ap.reset()

    def step(self, eta, nu, h: float, *, psi_ref: float, z_ref=None, rpm_ref=None,
             u_ref=None, target=None, applied=None) -> list:
        d_app = float(applied[0]) if applied is not None else 0.0
        delta = self.ap.command(float(eta[5]), float(nu[5]), float(psi_ref), d_app)
        if u_ref is not None:
            n = float(self.vehicle.rps_for_speed(float(u_ref)))
        else:
            n = float(rpm_ref if rpm_ref is not None else self.gains.speed.rpm) / 60.0
        return [delta, min(max(n, 0.0), self._n_hi)]

    def states(self) -> tuple[float, ...]:
        pd, rd = self.ap._ref if self.ap._ref is not None else (0.0, 0.0)
        return (float(pd), float(rd), 0.0, float(self.ap.integral), 0.0, 0.0, 0.0, 0.0, 0.0,
                0.0)


def driver_for(vehicle, gains=None, *, control_dt: float = 0.1, anti_windup: bool = True,
               heading_law: str | None = None):
    """The motion controller of ``vehicle`` (module docstring).

    Parameters
    ----------
    vehicle : Vehicle or ShipVehicle
        A loaded vehicle (:func:`auvsid.missions.vehicles.load_any_vehicle`).
    gains : AutopilotGains, optional
        Default :func:`gains_for`.
    control_dt : float
        Control period (s); the ship's autopilot integrates at it.
    anti_windup, heading_law
        As for :class:`~auvsid.control.autopilot.Autopilot` (AUVs).
    """
    veh = vehicle
    kind = vehicle_kind(veh)
    if kind == "rov":
        return ROVDriver(veh)
    g = gains if gains is not None else gains_for(veh)
    if kind == "ship":
        return ShipDriver(veh, g, control_dt)
    return AUVDriver(veh, g, anti_windup=anti_windup, heading_law=heading_law)
