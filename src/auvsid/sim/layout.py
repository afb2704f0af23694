"""Layout of the flat parameter vector shared by the vehicle loader and the kernels.

A loaded vehicle is one float vector ``p`` of length :data:`NP` (numba kernels take flat
float arrays). Its layout is written once, in :data:`FIELDS`: an ordered list of named
blocks. From it come :class:`Ix`, the index of every named entry (``p[Ix.W]`` is the weight,
``p[Ix.MINV + 6 * i + j]`` the entry (i, j) of M^-1), :data:`OFF`, the start of each group
of entries, and :data:`NP`. Entries a parameter set does not use stay zero, which switches
their force term off (:mod:`auvsid.sim.dynamics`).

>>> from auvsid.sim.layout import FIELDS, Ix, NP, OFF
>>> Ix.W == OFF["RS"], Ix.Z_B - Ix.W, NP == sum(size for _, _, size, _ in FIELDS)
(True, 7, True)
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["DOF_NAMES", "FIELDS", "Ix", "NP", "OFF", "PAIRS", "ParamIndex", "VEL_NAMES",
           "empty_params"]

VEL_NAMES = ("u", "v", "w", "p", "q", "r")
DOF_NAMES = ("X", "Y", "Z", "K", "M", "N")
# the 21 unordered velocity pairs (j <= k) of the quadratic coefficient table
PAIRS = tuple((j, k) for j in range(6) for k in range(j, 6))

#: The parameter vector, in order: (group, entry name, size, meaning). A group is a term of
#: the model; an entry of size 1 is a scalar, a larger one a row-major array.
FIELDS: tuple[tuple[str, str, int, str], ...] = (
    ("MRB", "MRB", 36, "rigid-body mass matrix M_RB about the body origin CO (6x6)"),
    ("MA", "MA", 36, "added-mass matrix M_A, symmetrised (6x6)"),
    ("MINV", "MINV", 36, "inverse of M = M_RB + M_A (6x6)"),
    ("CAMASK", "CA_MASK", 36, "1 where an entry of C_A(nu_r) is kept, 0 where zeroed (6x6)"),
    ("DLIN", "D_LIN", 6, "linear damping D_ii (>= 0 damps)"),
    ("DFADE", "D_FADE", 6, "speed fade-out exponents k_i of D_ii exp(-k_i U_r), 1/(m/s)"),
    ("QP", "Q_PAIR", 6 * 21, "F_ab of F_ab nu_a nu_b, [dof, pair of PAIRS] (6x21)"),
    ("QA", "Q_ABS", 36, "F_a|a| of F_a|a| nu_a |nu_a|, [dof, a] (6x6)"),
    ("LD", "LIFT_HALF_RHO_S", 1, "hull lift/drag: (1/2) rho S, S the planform area"),
    ("LD", "LIFT_CD0", 1, "hull parasitic drag coefficient C_D0"),
    ("LD", "LIFT_CL_ALPHA", 1, "hull lift slope C_L_alpha"),
    ("LD", "LIFT_K_INDUCED", 1, "induced-drag factor 1 / (pi e AR)"),
    ("CF", "CF_X0", 1, "cross-flow: first strip station x_0 = -L/2, m"),
    ("CF", "CF_DX", 1, "cross-flow: strip length dx, m"),
    ("CF", "CF_N", 1, "cross-flow: number of intervals (stations: n + 1)"),
    ("CF", "CF_COEF", 1, "cross-flow: (1/2) rho T C_d2D dx per station"),
    ("RS", "W", 1, "weight W, N"),
    ("RS", "B", 1, "buoyancy B, N"),
    ("RS", "X_G", 1, "centre of gravity r_g, m"),
    ("RS", "Y_G", 1, ""),
    ("RS", "Z_G", 1, ""),
    ("RS", "X_B", 1, "centre of buoyancy r_b, m"),
    ("RS", "Y_B", 1, ""),
    ("RS", "Z_B", 1, ""),
    ("PR", "PROP_CT0", 1, "thrust c_T0 of c_T0 n|n| + c_TJ V_a |n| (n in rev/s)"),
    ("PR", "PROP_CTJ", 1, "thrust c_TJ (advance-ratio slope)"),
    ("PR", "PROP_CQ0", 1, "torque c_Q0 of c_Q0 n|n| + c_QJ V_a |n|"),
    ("PR", "PROP_CQJ", 1, "torque c_QJ"),
    ("PR", "PROP_THRUST_FACTOR", 1, "1 - t, t the thrust deduction"),
    ("PR", "PROP_TORQUE_SCALE", 1, "scale of the propeller roll moment"),
    ("PR", "PROP_WAKE_FACTOR", 1, "1 - w, w the wake fraction: V_a = (1 - w) U"),
    ("FN", "FIN_X_DRDR", 1, "rudder drag X_drdr of X = X_drdr q_r delta_r^2"),
    ("FN", "FIN_Y_DR", 1, "rudder sway force Y_dr of Y = Y_dr q_r delta_r"),
    ("FN", "FIN_N_DR", 1, "rudder yaw moment N_dr"),
    ("FN", "FIN_X_DSDS", 1, "stern-plane drag X_dsds"),
    ("FN", "FIN_Z_DS", 1, "stern-plane heave force Z_ds"),
    ("FN", "FIN_M_DS", 1, "stern-plane pitch moment M_ds"),
    ("FN", "FIN_K_RV", 1, "rudder dynamic pressure q_r = u_r^2 + k_rv v_r^2 (1 or 0)"),
    ("FN", "FIN_K_SW", 1, "stern-plane dynamic pressure q_s = u_r^2 + k_sw w_r^2 (1 or 0)"),
    ("AC", "T_N", 1, "propeller lag time constant, s"),
    ("AC", "T_DR", 1, "rudder lag time constant, s"),
    ("AC", "T_DS", 1, "stern-plane lag time constant, s"),
    ("AC", "N_MAX", 1, "propeller limit, rpm"),
    ("AC", "DR_MAX", 1, "rudder angle limit, rad"),
    ("AC", "DS_MAX", 1, "stern-plane angle limit, rad"),
)


def _offsets() -> tuple[dict[str, int], dict[str, int], int]:
    entries: dict[str, int] = {}
    groups: dict[str, int] = {}
    n = 0
    for group, name, size, _meaning in FIELDS:
        groups.setdefault(group, n)
        entries[name] = n
        n += size
    return entries, groups, n


_ENTRIES, _GROUPS, NP = _offsets()

#: The type of :data:`Ix`: one integer field per named entry of :data:`FIELDS`.
ParamIndex = namedtuple("ParamIndex", list(_ENTRIES))
ParamIndex.__doc__ = "Index of every named entry of the flat parameter vector (FIELDS)."

#: Index of every named entry of the parameter vector (the first index of an array entry).
#: A named tuple of plain ints: numba freezes it into constants, and the NumPy fallback
#: indexes with ints (an ``IntEnum`` member costs an ``__index__`` call per access).
Ix = ParamIndex(**_ENTRIES)

#: Offset of each group of entries (``"MRB"``, ..., ``"RS"``, ``"PR"``, ``"FN"``, ``"AC"``).
OFF: dict[str, int] = dict(_GROUPS)


def empty_params() -> np.ndarray:
    """A zero parameter vector of the kernel layout (actuator time constants set to 1 s)."""
    p = np.zeros(NP)
    p[Ix.T_N : Ix.T_DS + 1] = 1.0
    return p
