"""Any shipped vehicle, loaded and simulated: the missions' and the platform's view of the
vehicle files.

:func:`load_any_vehicle` reads a 6-DOF vehicle file (:func:`auvsid.sim.load_vehicle`) or an
MMG ship file (:func:`auvsid.sim.mmg.load_mmg`, as a
:class:`~auvsid.control.drivers.ShipVehicle` with its Nomoto model and turning radius measured
on its simulator); :func:`plant_for` builds the simulator a mission session steps:
:class:`auvsid.sim.Simulator`, or for the ship :class:`ShipPlant`, which wraps
:class:`auvsid.sim.ship.ShipSimulator` (a 3-DOF model with its own state) in the API the
session uses (``vehicle``, ``dt``, ``initial_state``, ``step``, ``applied``; the pose and
velocities as the 6-vectors ``[x, y, 0, 0, 0, psi]`` and ``[u, v, 0, 0, 0, r]``).

>>> load_any_vehicle("kvlcc2-mmg").command_names
('delta', 'n')
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.control.drivers import SHIP_SPEED_M_S, ShipActuator, ShipVehicle

__all__ = ["load_any_vehicle", "plant_for", "shipped_vehicles", "ShipPlant", "ShipSimState"]

_VEH_DIR = Path(__file__).resolve().parent.parent / "sim" / "vehicles"


def shipped_vehicles() -> tuple[str, ...]:
    """Names of the vehicle files shipped in ``auvsid/sim/vehicles/``.

    >>> "bluerov2-heavy" in shipped_vehicles() and "kvlcc2-mmg" in shipped_vehicles()
    True
    """
    return tuple(sorted(p.stem for p in _VEH_DIR.glob("*.toml")))


def _ship_vehicle(ship) -> ShipVehicle:
    from auvsid.sim import VehicleLimits
    from auvsid.sim.mmg import self_propulsion_rps

    n_sp = float(self_propulsion_rps(ship, SHIP_SPEED_M_S))
    K, T, radius = _ship_figures(str(ship.path))
    dmax = float(ship.delta_max)
    acts = (ShipActuator("delta", "fin", 0, "rad", -dmax, dmax, 0.0, math.nan),
            ShipActuator("n", "propeller", 1, "rps", 0.0, 2.0 * n_sp, 0.0, 0.0))
    lim = VehicleLimits(n_max_rpm=120.0 * n_sp, delta_r_max_rad=dmax,
                        delta_s_max_rad=math.nan, depth_max_m=0.0, fin_max_rad=dmax)
    return ShipVehicle(ship.name, ship.path, ship, n_sp, lim, acts, nomoto=(K, T),
                       turning_radius_m=radius,
                       rps_for_speed=functools.partial(self_propulsion_rps, ship))


@dataclass(frozen=True, eq=False)
class ShipSimState:
    """A :class:`auvsid.sim.ship.ShipState` with the propeller rate applied (``n``) and the
    pose and velocities as 6-vectors (module docstring)."""

    ship: object
    n: float

    @property
    def t(self) -> float:
        return self.ship.t

    @property
    def eta(self) -> np.ndarray:
        x = self.ship.x
        e = np.array([x[0], x[1], 0.0, 0.0, 0.0, x[2]])
        e.setflags(write=False)
        return e

    @property
    def nu(self) -> np.ndarray:
        x = self.ship.x
        v = np.array([x[3], x[4], 0.0, 0.0, 0.0, x[5]])
        v.setflags(write=False)
        return v

    @property
    def act(self) -> np.ndarray:
        return np.array([self.ship.x[6], self.n])


class ShipPlant:
    """A :class:`~auvsid.sim.ship.ShipSimulator` behind the simulator API of a mission
    session: ``vehicle`` (a :class:`ShipVehicle`), ``dt``, ``initial_state``, ``step``,
    ``applied`` (module docstring). A run starts in straight running at
    :data:`SHIP_SPEED_M_S` with the propeller at its self-propulsion rate.

    >>> p = ShipPlant("kvlcc2-mmg", dt=0.1)
    >>> s = p.initial_state()
    >>> round(float(s.nu[0]), 2), p.vehicle.command_names
    (1.18, ('delta', 'n'))
    """

    def __init__(self, ship="kvlcc2-mmg", dt: float = 0.02):
        from auvsid.sim.ship import ShipSimulator

        self.sim = ShipSimulator(ship, dt=dt)
        self.dt = self.sim.dt
        self.vehicle = _ship_vehicle(self.sim.ship)
        self.n_act = 2

    def initial_state(self, eta0=None, nu0=None, act0=None, noise=None, t0: float = 0.0):
        if noise is not None:
            raise InputError(f"{self.vehicle.name}: the ship simulator has no process noise")
        e = None if eta0 is None else [float(eta0[0]), float(eta0[1]), float(eta0[5])]
        v = None if nu0 is None else [float(nu0[0]), float(nu0[1]), float(nu0[5])]
        s = self.sim.initial_state(speed=None if v is not None else SHIP_SPEED_M_S,
                                   eta0=e, nu0=v, t0=t0)
        n0 = self.vehicle.n_sp if act0 is None else float(act0[1])
        return ShipSimState(s, n0)

    def step(self, state: ShipSimState, command) -> ShipSimState:
        c = np.asarray(command, dtype=float)
        n = min(max(float(c[1]), 0.0), self.vehicle.actuators[1].upper)
        return ShipSimState(self.sim.step(state.ship, (float(c[0]), n)), n)

    def applied(self, state: ShipSimState) -> np.ndarray:
        """[rudder angle the gear has reached (rad), propeller rate (rps)]."""
        return np.array([float(state.ship.x[6]), float(state.n)])


def load_any_vehicle(name_or_path):
    """A vehicle by name or path: a 6-DOF vehicle file (:func:`auvsid.sim.load_vehicle`) or
    an MMG ship file (a :class:`ShipVehicle`); an object already loaded is returned."""
    if not isinstance(name_or_path, (str, Path)):
        return name_or_path
    from auvsid.sim.mmg import MMGShip, load_vehicle_or_ship

    veh = load_vehicle_or_ship(name_or_path)
    return _ship_vehicle(veh) if isinstance(veh, MMGShip) else veh


def plant_for(vehicle, dt: float = 0.02, seed=None):
    """The simulator of ``vehicle``: :class:`auvsid.sim.Simulator`, or a :class:`ShipPlant`."""
    veh = load_any_vehicle(vehicle)
    if isinstance(veh, ShipVehicle):
        return ShipPlant(veh.ship, dt=dt)
    from auvsid.sim import Simulator

    return Simulator(veh, dt=dt, seed=seed)


@functools.lru_cache(maxsize=8)
def _ship_figures(path: str) -> tuple[float, float, float]:
    """Nomoto K (1/s), T (s) from a 5° rudder step and the steady turning radius (m) at 35°
    rudder, both at the approach speed, simulated on the ship itself."""
    from auvsid.control.ship import nomoto_from_step
    from auvsid.sim.ship import ShipSimulator

    sim = ShipSimulator(path, dt=0.1)
    n_sp = sim.self_propulsion_rps(SHIP_SPEED_M_S)
    n = 1200
    cmd = np.column_stack([np.where(np.arange(n) < 10, 0.0, math.radians(5.0)),
                           np.full(n, n_sp)])
    log = sim.run(cmd, speed=SHIP_SPEED_M_S)
    K, T = nomoto_from_step(log.t, log.nu[:, 5], math.radians(5.0), start=10)
    n = 4000
    turn = sim.run(np.column_stack([np.full(n, sim.ship.delta_max), np.full(n, n_sp)]),
                   speed=SHIP_SPEED_M_S)
    u, v, r = turn.nu[-1, 0], turn.nu[-1, 1], turn.nu[-1, 5]
    return float(K), float(T), float(math.hypot(u, v) / abs(r))


