"""Line-of-sight path following: LOS, integral LOS (ILOS) and adaptive LOS (ALOS).

:class:`PathFollower` turns the vehicle's horizontal position into a heading set point for
the heading autopilot, on any path of :mod:`auvsid.guidance.paths`. The integral (ILOS) or
adaptive (ALOS) state removes the steady cross-track offset that plain LOS leaves on a
circle and under a current (Fossen 2021, §12.4; ``docs/theory/control.md``).

>>> from auvsid.guidance import CirclePath, PathFollower
>>> f = PathFollower(CirclePath((500.0, 500.0), 300.0, depth=10.0), law="ilos", delta=50.0)
>>> psi_ref, z_ref = f.step(0.0, 0.0, 0.1)
>>> round(psi_ref, 4), z_ref
(0.6632, 10.0)
"""

from __future__ import annotations

import math

from auvsid._validation import InputError, check_positive
from auvsid.guidance.kernels import (
    alos_heading,
    alos_rate,
    ilos_heading,
    ilos_rate,
    los_heading,
)

__all__ = ["PathFollower", "LAWS"]

LAWS = ("los", "ilos", "alos")


class PathFollower:
    """Heading (and depth) set points that make the vehicle follow ``path``.

    Parameters
    ----------
    path : LinePath, CirclePath or WaypointPath
    law : {"los", "ilos", "alos"}
        Plain lookahead LOS (Fossen 2021 eq. 12.61), integral LOS (eqs. 12.108-12.109) or
        adaptive LOS (eqs. 12.111-12.112).
    delta : float
        Lookahead distance Delta (m).
    kappa : float
        ILOS integral gain (K_i = kappa / Delta).
    gamma : float
        ALOS adaptation gain (rad/s per unit of normalised cross-track error).
    beta_max : float
        ALOS projection bound on the crab-angle estimate (rad): |beta_hat| <= beta_max, so it
        does not wind up while the vehicle is still far from the path (Fossen 2021 §12.4.2
        uses a projection operator for the same reason).

    Attributes
    ----------
    y_e, s, pi_p : float
        Cross-track error (m, + to starboard), along-track progress (m), path angle (rad) at
        the last call.
    y_int : float
        ILOS integral state (m), or the ALOS crab-angle estimate beta_hat (rad); reset to 0
        when a waypoint path switches to its next leg.
    """

    def __init__(self, path, law: str = "ilos", delta: float = 50.0, kappa: float = 0.2,
                 gamma: float = 6e-4, beta_max: float = 0.35):
        if law not in LAWS:
            raise InputError(f"guidance law must be one of {', '.join(LAWS)}; got {law!r}")
        self.path = path
        self.law = law
        self.delta = check_positive("delta", delta)
        self.kappa = check_positive("kappa", kappa, allow_zero=True)
        self.gamma = check_positive("gamma", gamma, allow_zero=True)
        self.beta_max = check_positive("beta_max", beta_max)
        self.y_int = 0.0
        self._leg = getattr(path, "active", 0)
        self.y_e = 0.0
        self.s = 0.0
        self.pi_p = 0.0

    def step(self, x: float, y: float, h: float, t: float = 0.0) -> tuple[float, float]:
        """One guidance update at position ``(x, y)``; returns ``(psi_ref, z_ref)``.

        ``h`` is the time since the last call (s), used by the ILOS/ALOS integrator (Euler,
        updated after the set point is computed); ``t`` is the time stamp used to record
        when a waypoint is reached.
        """
        upd = getattr(self.path, "update", None)
        if upd is not None:
            upd(x, y, t)
            leg = self.path.active
            if leg != self._leg:  # a new leg: its integral starts from zero (no carried windup)
                self._leg = leg
                self.y_int = 0.0
        pi_p, y_e, s, z_ref = self.path.errors(x, y)
        self.pi_p, self.y_e, self.s = pi_p, y_e, s
        d = self.delta
        if self.law == "ilos":
            psi = ilos_heading(pi_p, y_e, self.y_int, d, self.kappa)
            self.y_int += h * ilos_rate(y_e, self.y_int, d, self.kappa)
        elif self.law == "alos":
            psi = alos_heading(pi_p, y_e, self.y_int, d)
            b = self.y_int + h * alos_rate(y_e, d, self.gamma)
            self.y_int = min(max(b, -self.beta_max), self.beta_max)  # projection
        else:
            psi = los_heading(pi_p, y_e, d)
        return math.atan2(math.sin(psi), math.cos(psi)), z_ref
