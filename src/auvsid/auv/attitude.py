"""Attitude (φ, θ) reconstructed from the measured body rates.

Step 2 of the AUV-aware model (``docs/theory/auv-model.md``).

The restoring moments of an AUV act through roll φ and pitch θ, which the body-velocity
outputs y = [u v w p q r] do not contain.  They follow from the rates by the Euler
kinematics (Fossen 2021, eq. 2.29, the first two rows of T(Θ))

    φ̇ = p + (q sin φ + r cos φ) tan θ,      θ̇ = q cos φ − r sin φ,

integrated from rest (φ̂ = θ̂ = 0) with 5 forward-Euler sub-steps per sample, the rates
interpolated linearly at the sub-step midpoints, |cos θ| clamped at 1e-3.  An optional leak
φ̂ ← φ̂ exp(−dt/τ_φ) per sample bounds the drift of the roll integral under noise (θ is not
leaked).  The same kernel runs inside the model's simulation, on the simulated rates.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError, as_matrix, check_positive

__all__ = ["SUBSTEPS", "Kinematics", "attitude_step", "euler_attitude", "leak_factor"]

#: forward-Euler sub-steps per sample (step 2)
SUBSTEPS = 5
#: clamp of |cos θ| in tan θ (step 2)
COS_MIN = 1e-3


@njit
def _kin(phi, theta, p, q, r):
    """Euler kinematics: (φ̇, θ̇) = (p + (q sin φ + r cos φ) tan θ, q cos φ − r sin φ)."""
    s, c = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < COS_MIN:  # clamp |cos θ| >= 1e-3 (step 2)
        ct = COS_MIN if ct >= 0 else -COS_MIN
    return p + (q * s + r * c) * math.sin(theta) / ct, q * c - r * s


@njit
def attitude_step(phi, theta, p0, q0, r0, p1, q1, r1, dt, substeps, leak, midpoint):
    """Advance (φ, θ) over one sample from the rates at k (p0, q0, r0) to k+1 (p1, q1, r1).

    ``substeps`` equal sub-steps with the rates interpolated linearly in time; forward Euler
    at the sub-step midpoint rates (``midpoint=False``, the literal step 2) or the
    explicit midpoint rule (``midpoint=True``, second order).  ``leak`` is the per-sample
    factor exp(−dt/τ_φ) applied to φ after the step (1: none).  Returns the new (φ, θ).
    """
    h = dt / substeps
    for i in range(substeps):
        f = (i + 0.5) / substeps  # rates interpolated at the sub-step midpoint
        pm, qm, rm = p0 + f * (p1 - p0), q0 + f * (q1 - q0), r0 + f * (r1 - r0)
        if midpoint:
            f0 = i / substeps
            a, b = _kin(phi, theta, p0 + f0 * (p1 - p0), q0 + f0 * (q1 - q0),
                        r0 + f0 * (r1 - r0))
            dphi, dth = _kin(phi + 0.5 * h * a, theta + 0.5 * h * b, pm, qm, rm)
        else:
            dphi, dth = _kin(phi, theta, pm, qm, rm)
        phi = phi + h * dphi
        theta = theta + h * dth
    return phi * leak, theta  # roll leak φ ← φ e^{−dt/τ_φ} (noise mode)


@njit
def _attitude_series(rates, dt, substeps, leak, midpoint, phi0, theta0, out):
    n = rates.shape[0]
    phi, theta = phi0, theta0
    if n == 0:
        return
    out[0, 0] = phi
    out[0, 1] = theta
    for k in range(n - 1):
        phi, theta = attitude_step(phi, theta, rates[k, 0], rates[k, 1], rates[k, 2],
                                   rates[k + 1, 0], rates[k + 1, 1], rates[k + 1, 2], dt,
                                   substeps, leak, midpoint)
        out[k + 1, 0] = phi
        out[k + 1, 1] = theta


class Kinematics(NamedTuple):
    """The sub-step settings of :func:`attitude_step` as one kernel argument.

    Attributes
    ----------
    dt : float
        Sample time (s).
    substeps : int
        Sub-steps per sample.
    leak : float
        Per-sample roll-leak factor (:func:`leak_factor`; 1.0: none).
    midpoint : bool
        Explicit midpoint rule (else forward Euler).
    """

    dt: float
    substeps: int
    leak: float
    midpoint: bool

    @classmethod
    def of(cls, dt: float, roll_leak: float | None, midpoint: bool) -> Kinematics:
        """The settings for sample time ``dt``, a roll-leak time constant (None: no leak) and
        the sub-step rule, with :data:`SUBSTEPS` sub-steps."""
        return cls(dt, SUBSTEPS, leak_factor(dt, roll_leak), bool(midpoint))


def leak_factor(dt: float, tau: float | None) -> float:
    """Per-sample roll-leak factor exp(−dt/τ_φ); 1.0 when ``tau`` is None (no leak).

    >>> leak_factor(0.1, None), round(leak_factor(0.1, 5.0), 6)
    (1.0, 0.980199)
    """
    if tau is None:
        return 1.0
    return float(np.exp(-dt / check_positive("roll_leak", tau)))


def euler_attitude(rates, dt, roll_leak=None, substeps=SUBSTEPS, phi0=0.0, theta0=0.0,
                   midpoint=True):
    """Roll and pitch reconstructed from body rates by the Euler kinematics (step 2).

    Parameters
    ----------
    rates : array_like, shape (n_samples, 3)
        Body rates [p, q, r] in rad/s.
    dt : float
        Sample time (s).
    roll_leak : float, optional
        Leak time constant τ_φ (s) of the roll integral; None: no leak.
    substeps : int
        Forward-Euler sub-steps per sample.
    phi0, theta0 : float
        Attitude at sample 0 (default rest).

    Returns
    -------
    ndarray, shape (n_samples, 2)
        [φ̂, θ̂] in rad; row k uses the rates up to sample k.

    Examples
    --------
    >>> import numpy as np
    >>> rates = np.tile([0.0, 0.1, 0.0], (11, 1))          # pure pitch rate 0.1 rad/s
    >>> float(euler_attitude(rates, 0.1)[-1, 1].round(12))  # θ after 1 s
    0.1
    """
    rates = as_matrix("rates", rates, 3, min_rows=1)
    dt = check_positive("dt", dt)
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise InputError(f"substeps must be a positive integer, got {substeps!r}")
    out = np.empty((rates.shape[0], 2))
    _attitude_series(np.ascontiguousarray(rates), dt, int(substeps),
                     leak_factor(dt, roll_leak), bool(midpoint), float(phi0), float(theta0), out)
    return out
