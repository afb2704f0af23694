"""Model-aided dead reckoning: integrate body velocities through the 6-DOF kinematics.

The seed's closed-loop experiment (§4.4, Fig. 11) judges an identified model by the
trajectory its velocities predict: η̇ = J(η) ν (Fossen 2021 eq. 2.40, the same kinematics
the simulator integrates), started from a known pose and re-calibrated when a position fix
arrives.

>>> import numpy as np
>>> nu = np.tile([1.0, 0, 0, 0, 0, 0.01], (1000, 1))    # 1 m/s, 0.01 rad/s turn rate
>>> eta = dead_reckon(nu, dt=0.1)
>>> radius = np.hypot(*(eta[:, :2] - [0.0, 100.0]).T)   # a circle of radius u/r = 100 m
>>> bool(np.allclose(radius, 100.0, atol=0.05))
True
"""

from __future__ import annotations

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError, as_matrix, as_vector, check_positive
from auvsid.sim.dynamics import kinematics

__all__ = ["dead_reckon", "calibrated_dead_reckoning"]


@njit
def _integrate(eta0, nu, dt, out):
    """RK4 of η̇ = J(η) ν with ν held over each step (zero-order hold); out (N, 6)."""
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    tmp = np.empty(6)
    out[0, :] = eta0
    for k in range(nu.shape[0] - 1):
        e = out[k]
        v = nu[k]
        kinematics(e, v, k1)
        for i in range(6):
            tmp[i] = e[i] + 0.5 * dt * k1[i]
        kinematics(tmp, v, k2)
        for i in range(6):
            tmp[i] = e[i] + 0.5 * dt * k2[i]
        kinematics(tmp, v, k3)
        for i in range(6):
            tmp[i] = e[i] + dt * k3[i]
        kinematics(tmp, v, k4)
        for i in range(6):
            out[k + 1, i] = e[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])


def dead_reckon(nu, dt: float, eta0=None) -> np.ndarray:
    """Pose ``(N, 6)`` = [x y z φ θ ψ] from body velocities ``nu`` ``(N, 6)`` = [u v w p q r].

    Row k is the pose at sample k; ``nu[k]`` is held from sample k to k+1 (the
    convention of the simulator's logs). ``eta0`` (6,) is the starting pose (default 0).
    """
    nu = as_matrix("nu", nu, 6, min_rows=1)
    dt = check_positive("dt", dt)
    e0 = np.zeros(6) if eta0 is None else as_vector("eta0", eta0, 6)
    out = np.empty((nu.shape[0], 6))
    _integrate(e0, np.ascontiguousarray(nu), dt, out)
    return out


def calibrated_dead_reckoning(nu_model, eta_true, dt: float, t, t_fix: float) -> np.ndarray:
    """Dead reckoning of the model's velocities, re-calibrated to the true pose at ``t_fix``.

    Before ``t_fix`` the prediction starts from the true pose at ``t[0]``; at the first
    sample with ``t >= t_fix`` it restarts from the true pose there (a position and
    attitude fix), and continues on the model's velocities alone.

    Parameters
    ----------
    nu_model : (N, 6) predicted body velocities
    eta_true : (N, 6) true pose
    dt : float
    t : (N,) sample times
    t_fix : float
        Time of the calibration fix.

    Returns
    -------
    ndarray, shape (N, 6)
    """
    nu_model = as_matrix("nu_model", nu_model, 6, finite=False)
    eta_true = as_matrix("eta_true", eta_true, 6)
    t = as_vector("t", t, n=nu_model.shape[0])
    if eta_true.shape[0] != nu_model.shape[0]:
        raise InputError(f"eta_true has {eta_true.shape[0]} rows, nu_model {nu_model.shape[0]}")
    k_fix = int(np.searchsorted(t, t_fix))
    if not 0 < k_fix < t.size:
        raise InputError(f"t_fix = {t_fix:g} s is outside the record [{t[0]:g}, {t[-1]:g}] s")
    dt = check_positive("dt", dt)
    out = np.empty_like(nu_model)
    # a diverged model (NaN velocities) gives NaN poses from there on, never a silent value
    _integrate(eta_true[0].copy(), np.ascontiguousarray(nu_model[:k_fix + 1]), dt,
               out[:k_fix + 1])
    tail = np.empty((t.size - k_fix, 6))
    _integrate(eta_true[k_fix].copy(), np.ascontiguousarray(nu_model[k_fix:]), dt, tail)
    out[k_fix:] = tail
    return out
