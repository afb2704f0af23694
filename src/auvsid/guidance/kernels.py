"""Pure scalar kernels of line-of-sight path following (plain float math, no state).

Conventions: NED horizontal plane, x north, y east, angles like the heading psi (0 = north,
positive clockwise seen from above). The cross-track error ``y_e`` is positive when the
vehicle is to the *right* (starboard side) of the path direction, so every law steers with
``psi_d = pi_p - atan(...)`` (Fossen 2021, §12.4, eqs. 12.56-12.61).

>>> from auvsid.guidance.kernels import line_errors
>>> line_errors(5.0, 2.0, 0.0, 0.0, 10.0, 0.0)   # path due north, vehicle 2 m east of it
(0.0, 2.0, 5.0)
"""

from __future__ import annotations

import math

__all__ = [
    "line_errors",
    "circle_errors",
    "los_heading",
    "ilos_heading",
    "ilos_rate",
    "alos_heading",
    "alos_rate",
]


def line_errors(x: float, y: float, x0: float, y0: float, x1: float,
                y1: float) -> tuple[float, float, float]:
    """Path angle, cross-track and along-track error of (x, y) against the line p0 -> p1.

    pi_p = atan2(y1 - y0, x1 - x0);
    [s, y_e]^T = R(pi_p)^T [x - x0, y - y0]^T  (Fossen 2021 eq. 12.57):
    s = (x - x0) cos pi_p + (y - y0) sin pi_p,  y_e = -(x - x0) sin pi_p + (y - y0) cos pi_p.

    Returns
    -------
    (pi_p, y_e, s) : tuple of float
        Path angle (rad), cross-track error (m, + to starboard), along-track distance (m).
    """
    pi_p = math.atan2(y1 - y0, x1 - x0)
    c, s_ = math.cos(pi_p), math.sin(pi_p)
    dx, dy = x - x0, y - y0
    return pi_p, -dx * s_ + dy * c, dx * c + dy * s_


def circle_errors(x: float, y: float, xc: float, yc: float, radius: float,
                  direction: float) -> tuple[float, float, float]:
    """Tangent angle, cross-track error and polar angle of (x, y) against a circle.

    The closest path point lies on the ray from the centre at polar angle
    ``phi = atan2(y - yc, x - xc)``. Travelling clockwise (``direction = +1``, psi increasing,
    starboard turn) the tangent is ``pi_p = phi + pi/2`` and the centre lies to starboard,
    so ``y_e = R - d``; counter-clockwise (``direction = -1``) ``pi_p = phi - pi/2`` and
    ``y_e = d - R``, with ``d`` the distance to the centre (Fossen 2021 §12.4.3, circle as a
    curved path with its Serret-Frenet frame).

    Returns
    -------
    (pi_p, y_e, phi) : tuple of float
    """
    dx, dy = x - xc, y - yc
    d = math.hypot(dx, dy)
    phi = math.atan2(dy, dx)
    pi_p = phi + direction * 0.5 * math.pi
    return pi_p, direction * (radius - d), phi


def los_heading(pi_p: float, y_e: float, delta: float) -> float:
    """Lookahead-based LOS: ``psi_d = pi_p - atan(y_e / Delta)`` (Fossen 2021 eq. 12.61)."""
    return pi_p - math.atan(y_e / delta)


def ilos_heading(pi_p: float, y_e: float, y_int: float, delta: float, kappa: float) -> float:
    """Integral LOS: ``psi_d = pi_p - atan((y_e + kappa y_int) / Delta)``.

    Fossen 2021 eq. 12.108 with K_p = 1/Delta and K_i = kappa K_p (Børhaug, Pavlov & Pettersen
    2008).
    """
    return pi_p - math.atan((y_e + kappa * y_int) / delta)


def ilos_rate(y_e: float, y_int: float, delta: float, kappa: float) -> float:
    """ILOS integrator: ``dy_int/dt = Delta y_e / (Delta^2 + (y_e + kappa y_int)^2)`` (eq. 12.109).

    The denominator slows the integration when the error is large (integrator anti-windup).
    """
    v = y_e + kappa * y_int
    return delta * y_e / (delta * delta + v * v)


def alos_heading(pi_p: float, y_e: float, beta_hat: float, delta: float) -> float:
    """Adaptive LOS: ``psi_d = pi_p - beta_hat - atan(y_e / Delta)`` (Fossen, Pettersen &
    Galeazzi 2015; Fossen 2021 eq. 12.111)."""
    return pi_p - beta_hat - math.atan(y_e / delta)


def alos_rate(y_e: float, delta: float, gamma: float) -> float:
    """ALOS crab-angle adaptation: ``dbeta_hat/dt = gamma Delta y_e / sqrt(Delta^2 + y_e^2)``
    (Fossen 2021 eq. 12.112)."""
    return gamma * delta * y_e / math.sqrt(delta * delta + y_e * y_e)
