"""Layout of the flat parameter vector shared by the vehicle loader and the kernels.

A loaded vehicle is one float vector ``p`` (numba kernels take flat float arrays). Its
first :data:`NP` entries hold the hull terms, written once in :data:`FIELDS`: an ordered list
of named blocks. From it come :class:`Ix`, the index of every named entry (``p[Ix.W]`` is
the weight, ``p[Ix.MINV + 6 * i + j]`` the entry (i, j) of M^-1), :data:`OFF`, the start of
each group of entries, and :data:`NP`. Entries a parameter set does not use stay zero, which
switches their force term off (:mod:`auvsid.sim.dynamics`).

The quadratic coefficients' nonzero entries are also kept as a list the kernel runs over,
at ``p[Ix.Q_LIST]`` (after the actuator table): six counts, one per degree of freedom, then
for each degree of freedom its terms (type, a, b, F) in the order of ``Q_PAIR`` then
``Q_ABS``, type 0 for F_ab nu_a nu_b and 1 for F_a|a| nu_a |nu_a| (:func:`quadratic_list`).

The actuator table follows the hull entries: ``p[Ix.N_ACT]`` actuators, the absolute offset
of actuator ``a``'s block at ``p[NP + a]``, then the blocks, in the vehicle file's
(= command) order.
A block starts with the fixed entries ``A_*`` of this module and continues with its map's
parameters from ``A_PAR`` and its term list, the nonzero coefficients the kernel uses
(:data:`ACT_FIELDS`; ``docs/theory/vehicle-file.md``):

- a propeller or thruster adds ``T g_T + Q g_Q`` to the generalized force, with ``g_T =
  [d, r x d]`` (direction d at position r) and ``g_Q = [0, d]``, T and Q its thrust and
  torque from the map;
- a fin adds ``g_T q delta`` (force and moment per q delta) and the drag
  ``X_dd q delta^2``, with the dynamic pressure q of its mode.

>>> from auvsid.sim.layout import FIELDS, Ix, NP, OFF
>>> Ix.W == OFF["RS"], Ix.Z_B - Ix.W, NP == sum(size for _, _, size, _ in FIELDS)
(True, 7, True)
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["ACT_FIELDS", "A_G", "A_H", "A_HI", "A_KIND", "A_LO", "A_MODE", "A_NEUTRAL", "A_PAR",
           "A_T", "A_TERMS", "DOF_NAMES", "FIELDS", "Ix", "KIND_FIN", "KIND_THRUST",
           "MAP_QUADRATIC", "MAP_SHAFT", "MAP_TABLE", "NP", "OFF", "PAIRS", "ParamIndex", "Q_U2",
           "Q_U2_PLUS_NORMAL", "TERM_DRAG", "TERM_LIFT", "TERM_THRUST", "TERM_TORQUE", "VEL_NAMES",
           "empty_params", "quadratic_list"]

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
    ("QL", "Q_LIST", 1, "offset of the list of the nonzero F_ab, F_a|a| (the kernel's)"),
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
    ("ACT", "N_ACT", 1, "number of actuators; their table follows at NP"),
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

#: Offset of each group of entries (``"MRB"``, ..., ``"RS"``, ``"ACT"``).
OFF: dict[str, int] = dict(_GROUPS)


#: Entries of an actuator block, relative to its offset: (name, size, meaning).
ACT_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("A_KIND", 1, "KIND_THRUST (propeller, thruster) or KIND_FIN"),
    ("A_MODE", 1, "thrust map (MAP_*) or fin dynamic pressure (Q_*)"),
    ("A_T", 1, "first-order lag time constant T, s"),
    ("A_LO", 1, "lower limit of the applied value (command units; fin: rad)"),
    ("A_HI", 1, "upper limit of the applied value"),
    ("A_NEUTRAL", 1, "command at rest (the lag's initial state)"),
    ("A_G", 6, "g_T: generalized force per unit thrust (thrust), per q delta (fin)"),
    ("A_H", 6, "thrust: g_Q per unit torque; fin: [X_dd, n_y, n_z, 0, 0, 0]"),
    ("A_TERMS", 1, "offset (from the block's start) of its term list"),
    ("A_PAR", 0, "the map's parameters (variable length), then the term list"),
)

# these constants are frozen into the kernels of dynamics.py, actuators.py, integrate.py and
# simulator.py; the kernel cache is keyed by this file too (auvsid._numba.source_fingerprint)
A_KIND, A_MODE, A_T, A_LO, A_HI, A_NEUTRAL = 0, 1, 2, 3, 4, 5
A_G = 6
A_H = 12
A_TERMS = 18
A_PAR = 19
#: The term list of a block: [m, (type, dof, coefficient) x m], the nonzero entries of g_T,
#: g_Q and the drag in the order the kernel adds them (a fin's drag before its lift)
TERM_THRUST, TERM_TORQUE, TERM_LIFT, TERM_DRAG = 0, 1, 2, 3
#: shaft map (Wageningen linear fit, or a scaled n|n|): PAR = [c_T0, c_TJ, c_Q0, c_QJ,
#: 1 - t, torque scale, 1 - w], n in rev/s from rpm
MAP_SHAFT = 0
#: quadratic: PAR = [k_forward, k_reverse, dead_lo, dead_hi, torque_ratio], on cmd - neutral
#: (no dead zone: dead_lo = +inf, dead_hi = -inf) or on cmd - dead_hi / cmd - dead_lo outside it
MAP_QUADRATIC = 1
#: table: PAR = [torque_ratio, m, command (m), thrust (m), slope (m - 1)]
MAP_TABLE = 2
KIND_THRUST = 0
KIND_FIN = 1
Q_U2 = 0
Q_U2_PLUS_NORMAL = 1


def quadratic_list(p: np.ndarray) -> np.ndarray:
    """The list of the nonzero quadratic coefficients of the hull vector ``p`` (module
    docstring): [count per dof (6), (type, a, b, F) per term]."""
    counts, terms = [], []
    for i in range(6):
        row = [(0.0, float(j), float(k), p[Ix.Q_PAIR + 21 * i + idx])
               for idx, (j, k) in enumerate(PAIRS) if p[Ix.Q_PAIR + 21 * i + idx] != 0.0]
        row += [(1.0, float(j), float(j), p[Ix.Q_ABS + 6 * i + j])
                for j in range(6) if p[Ix.Q_ABS + 6 * i + j] != 0.0]
        counts.append(float(len(row)))
        terms += [x for t in row for x in t]
    return np.array(counts + terms)


def empty_params() -> np.ndarray:
    """A zero hull parameter vector (NP,): no terms, no actuators (the table is appended)."""
    return np.zeros(NP)
