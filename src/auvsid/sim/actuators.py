"""First-order actuator lags with amplitude saturation (``docs/theory/vehicle-models.md``).

The actuator state ``act = x[12:15]`` is in command order [n (rpm), delta_r, delta_s (rad)].
The forces of a step use the saturated values; the stored state is clipped at the start of
each step (no wind-up), so it exceeds a limit by at most h/T |cmd - limit|.
"""

from __future__ import annotations

from auvsid._numba import njit
from auvsid.sim.layout import Ix

__all__ = ["actuator_rates", "applied_values", "sat", "saturate_actuators"]


@njit
def sat(x, lim):
    """Amplitude saturation sat(x, +-lim)."""
    if x > lim:
        return lim
    if x < -lim:
        return -lim
    return x



@njit
def applied_values(p, x):
    """Saturated actuator values (n, delta_r, delta_s) used for the forces."""
    return sat(x[12], p[Ix.N_MAX]), sat(x[13], p[Ix.DR_MAX]), sat(x[14], p[Ix.DS_MAX])


@njit
def actuator_rates(p, x, cmd, xdot):
    """First-order lags act_dot = (cmd - act) / T into xdot[12:15]."""
    xdot[12] = (cmd[0] - x[12]) / p[Ix.T_N]
    xdot[13] = (cmd[1] - x[13]) / p[Ix.T_DR]
    xdot[14] = (cmd[2] - x[14]) / p[Ix.T_DS]


@njit
def saturate_actuators(p, x):
    """Clip the stored actuator states to the limits, in place."""
    x[12] = sat(x[12], p[Ix.N_MAX])
    x[13] = sat(x[13], p[Ix.DR_MAX])
    x[14] = sat(x[14], p[Ix.DS_MAX])
