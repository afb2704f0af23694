"""Layout of the flat parameter vector shared by the loader and the kernels.

A loaded vehicle is one float vector ``p`` of length :data:`NP`; :data:`OFF` gives the offset
of each block. Blocks a parameter set does not use stay zero (``dynamics.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["DOF_NAMES", "NP", "OFF", "PAIRS", "VEL_NAMES", "empty_params"]

VEL_NAMES = ("u", "v", "w", "p", "q", "r")
DOF_NAMES = ("X", "Y", "Z", "K", "M", "N")
# the 21 unordered velocity pairs (j <= k) of the quadratic coefficient table
PAIRS = tuple((j, k) for j in range(6) for k in range(j, 6))

# offsets of the flat parameter vector
OFF = {}
_n = 0
for _name, _size in (
    ("MRB", 36),  # rigid-body mass matrix about CO, row-major
    ("MA", 36),  # added-mass matrix, symmetrised
    ("MINV", 36),  # inverse of M = M_RB + M_A
    ("CAMASK", 36),  # 1 where C_A(nu_r) is kept, 0 where zeroed
    ("DLIN", 6),  # linear damping D_ii (>= 0 damps)
    ("DFADE", 6),  # fade-out exponent k_i of exp(-k_i U_r)
    ("QP", 6 * 21),  # quadratic products, [dof, pair]
    ("QA", 36),  # abs terms nu_j |nu_j|, [dof, j]
    ("LD", 4),  # lift/drag: 0.5 rho S, C_D0, C_L_alpha, 1/(pi e AR)
    ("CF", 4),  # cross flow: x_0, step, n_intervals, 0.5 rho T C_d2D dx
    ("RS", 8),  # restoring: W, B, x_g, y_g, z_g, x_b, y_b, z_b
    ("PR", 7),  # propeller: cT0, cTJ, cQ0, cQJ, 1-t, torque scale, 1-w
    ("FN", 8),  # fins: X_drdr, Y_dr, N_dr, X_dsds, Z_ds, M_ds, k_rv, k_sw
    ("AC", 6),  # actuators: T_n, T_dr, T_ds, n_max, dr_max, ds_max
):
    OFF[_name] = _n
    _n += _size
NP = _n


def empty_params() -> np.ndarray:
    """A zero parameter vector of the kernel layout (actuator time constants set to 1 s)."""
    p = np.zeros(NP)
    p[OFF["AC"] : OFF["AC"] + 3] = 1.0
    return p
