"""Actuators of the vehicle file's list: first-order lags, saturation, thrust maps, fins.

The actuator state ``act = x[12:12 + n_act]`` is in the vehicle file's (= command) order;
each actuator's parameters are one block of the parameter vector's actuator table
(:mod:`auvsid.sim.layout`, ``docs/theory/vehicle-file.md``). The forces of a step use the
saturated values; the stored state is clipped at the start of each step (no wind-up), so it
exceeds a limit by at most h/T |cmd - limit| (``docs/theory/vehicle-models.md``).

Thrust maps (T the thrust along the actuator's direction, Q the torque about it):

- shaft (``wageningen_linear``, ``nn_scaled``): T = (1 - t) (c_T0 n|n| + c_TJ V_a |n|),
  Q = s (c_Q0 n|n| + c_QJ V_a |n|) with n in rev/s and V_a = (1 - w) U, only the bollard
  terms in reverse (n <= 0) (Fossen's REMUS 100, Fossen 2021 §8.4.2; PVS ``remus100.py``);
- ``quadratic``: T = k_forward m|m| (m >= 0) or k_reverse m|m| (m < 0), m = cmd - neutral;
  with a dead zone [lo, hi] of the command, zero inside it and m measured from its edge
  outside (m = cmd - hi above, cmd - lo below: the dead-zone nonlinearity of Tao &
  Kokotovic 1994, *IEEE Trans. Automatic Control* 39, 59-68), so the thrust is continuous
  and the edges are coefficients; Q = torque_ratio T;
- ``table``: T piecewise linear in the command (``numpy.interp``: clamped to the end values
  outside the table); Q = torque_ratio T.
"""

from __future__ import annotations

from auvsid._numba import njit
from auvsid.sim.layout import (
    A_HI,
    A_LO,
    A_MODE,
    A_NEUTRAL,
    A_PAR,
    A_T,
    MAP_QUADRATIC,
    MAP_SHAFT,
    NP,
    Ix,
)

__all__ = ["actuator_rates", "applied_values", "block", "n_actuators", "quadratic_reference",
           "sat", "saturate_actuators", "table_thrust", "thrust_torque"]


@njit(inline="always")
def sat(x, lo, hi):
    """Amplitude saturation of x to [lo, hi]."""
    if x > hi:
        return hi
    if x < lo:
        return lo
    return x


@njit(inline="always")
def n_actuators(p):
    """Number of actuators of the parameter vector ``p``."""
    return int(p[Ix.N_ACT])


@njit(inline="always")
def block(p, a):
    """Offset of actuator ``a``'s block in ``p``."""
    return int(p[NP + a])


@njit
def applied_values(p, x, out):
    """Saturated actuator values sat(act) (n_act,) used for the forces, into ``out``."""
    for a in range(n_actuators(p)):
        o = block(p, a)
        out[a] = sat(x[12 + a], p[o + A_LO], p[o + A_HI])
    return out


@njit(inline="always")
def actuator_rates(p, x, cmd, xdot):
    """First-order lags act_dot = (cmd - act) / T into xdot[12:12 + n_act]."""
    for a in range(n_actuators(p)):
        xdot[12 + a] = (cmd[a] - x[12 + a]) / p[block(p, a) + A_T]


@njit(inline="always")
def saturate_actuators(p, x):
    """Clip the stored actuator states to the limits, in place."""
    for a in range(n_actuators(p)):
        o = block(p, a)
        x[12 + a] = sat(x[12 + a], p[o + A_LO], p[o + A_HI])


@njit(inline="always")
def table_thrust(p, q, v):
    """``numpy.interp(v, command, thrust)`` of the table at ``p[q:]`` = [m, command (m),
    thrust (m), slope (m - 1)], with numpy's expression (bitwise the same numbers)."""
    m = int(p[q])
    xp = q + 1
    fp = q + 1 + m
    sl = q + 1 + 2 * m
    if v < p[xp]:
        return p[fp]
    if v >= p[xp + m - 1]:
        return p[fp + m - 1]
    j = 0
    while p[xp + j + 1] <= v:
        j += 1
    if v == p[xp + j]:
        return p[fp + j]
    return p[sl + j] * (v - p[xp + j]) + p[fp + j]


@njit(inline="always")
def quadratic_reference(p, o, v):
    """Index in p of the command the quadratic map measures m from, for a command v outside
    its dead zone: the upper edge above it, the lower edge below it (Tao & Kokotovic 1994),
    or the neutral command when the map has no dead zone (stored as lo = +inf, hi = -inf)."""
    q = o + A_PAR
    if p[q + 2] <= p[q + 3]:
        return q + 3 if v > p[q + 3] else q + 2
    return o + A_NEUTRAL


@njit
def _other_map(p, o, v):
    """Thrust and torque of the quadratic and table maps (kept out of the shaft map's
    inlined path)."""
    q = o + A_PAR
    if p[o + A_MODE] == MAP_QUADRATIC:
        if p[q + 2] <= v <= p[q + 3]:
            return 0.0, 0.0
        m = v - p[quadratic_reference(p, o, v)]
        k = p[q] if m >= 0.0 else p[q + 1]
        t = k * m * abs(m)
        return t, p[q + 4] * t
    t = table_thrust(p, q + 1, v)
    return t, p[q] * t


@njit(inline="always")
def thrust_torque(p, o, v, U):
    """Thrust T (N) and torque Q (N m) of the propeller/thruster block at ``o`` for the
    applied command ``v`` and the over-ground speed ``U`` (module docstring)."""
    mode = p[o + A_MODE]
    q = o + A_PAR
    if mode == MAP_SHAFT:
        n = v / 60.0
        va = p[q + 6] * U
        if n > 0.0:
            thrust = p[q] * abs(n) * n + p[q + 1] * va * abs(n)
            torque = p[q + 2] * abs(n) * n + p[q + 3] * va * abs(n)
        else:
            thrust = p[q] * abs(n) * n
            torque = p[q + 2] * abs(n) * n
        return p[q + 4] * thrust, p[q + 5] * torque  # (1 - t) X_p; K_p scaled (PVS: 1/10)
    return _other_map(p, o, v)
