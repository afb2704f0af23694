"""The REMUS 100 simulation platform (the seed paper's "model computer").

One 6-DOF model structure M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau with eta_dot = J(eta) nu
(Fossen 2021; ``docs/theory/vehicle-models.md``), two shipped parameter sets
(``remus100-fossen``, ``remus100-prestero``) or any TOML file of the same format (the
vehicle file, with its list of actuators: ``docs/theory/vehicle-file.md``), first-order
actuators with saturation, an ocean current, the seed paper's errors-in-variables
noise, and logs with CSV/Parquet I/O (:meth:`Log.to_iodata` gives the identification data,
an :class:`auvsid.io.IOData`).

>>> import numpy as np
>>> from auvsid.sim import Simulator, load_vehicle
>>> sim = Simulator(load_vehicle("remus100-prestero"), dt=0.02, seed=0)
>>> log = sim.run(np.tile([1500.0, 0.0, 0.0], (100, 1)))
>>> log.u_applied.shape
(100, 3)
"""

from __future__ import annotations

from auvsid.sim.coefficients import (
    coefficient_names,
    coefficient_values,
    with_coefficients,
    write_vehicle_toml,
)
from auvsid.sim.current import Current
from auvsid.sim.log import Log
from auvsid.sim.noise import NoiseSpec, NoiseStreams, apply_measurement_noise, make_streams
from auvsid.sim.params import KNOWN_VEHICLES, Actuator, Vehicle, VehicleLimits, load_vehicle
from auvsid.sim.record import Record, simulated_record
from auvsid.sim.simulator import SimState, Simulator, SurfaceWarning

__all__ = [
    "KNOWN_VEHICLES",
    "Actuator",
    "Current",
    "Log",
    "NoiseSpec",
    "NoiseStreams",
    "Record",
    "SimState",
    "Simulator",
    "SurfaceWarning",
    "Vehicle",
    "VehicleLimits",
    "apply_measurement_noise",
    "coefficient_names",
    "coefficient_values",
    "load_vehicle",
    "make_streams",
    "simulated_record",
    "with_coefficients",
    "write_vehicle_toml",
]
