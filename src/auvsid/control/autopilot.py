"""The motion-control computer: propeller-speed, heading and depth autopilots.

Thin stateful wrappers around :mod:`auvsid.control.kernels`. Every ``step`` is plain float
math (no NumPy allocation) so that a 35 000-step closed-loop run stays cheap. The call order
inside each step is Fossen's (PVS ``depthHeadingAutopilot``, ``docs/theory/control.md``):
compute the command from the current references and the integrals *before* the call, then
update the integrals (with anti-windup, see :func:`~auvsid.control.kernels.aw_integrate`),
then advance the reference models. With ``anti_windup=False`` and ``theta_max = inf`` the
heading and depth autopilots reproduce PVS's ``depthHeadingAutopilot`` call by call.

Sign conventions are the platform's (``docs/conventions.md``): +delta_r turns to starboard
(r > 0), +delta_s gives a nose-down moment (theta decreasing); z is positive down.
"""

from __future__ import annotations

import math

from auvsid._validation import InputError, check_positive
from auvsid.control.gains import AutopilotGains, load_gains
from auvsid.control.kernels import (
    aw_integrate,
    clip,
    depth_successive,
    ismc_heading,
    lowpass_step,
    pid_heading,
    ref_model3_step,
    speed_pi,
    ssa,
)

__all__ = ["SpeedAutopilot", "HeadingAutopilot", "DepthAutopilot", "Autopilot",
           "STATE_NAMES"]

#: Names of the controller states :meth:`Autopilot.states` returns, in order.
STATE_NAMES = ("psi_d", "r_d", "a_d", "e_psi_int", "sigma", "z_d", "theta_d", "z_int",
               "theta_int", "u_int")


class SpeedAutopilot:
    """Propeller-speed control: a constant rpm set point, or PI on surge speed.

    Parameters
    ----------
    gains : SpeedGains
    n_max : float
        Propeller limit (rpm); the command is clipped to ``[0, n_max]`` and the integral
        stops while it is clipped (anti-windup).

    Examples
    --------
    >>> from auvsid.control.gains import load_gains
    >>> sp = SpeedAutopilot(load_gains("remus100-fossen").speed, n_max=1525.0)
    >>> sp.step(u=2.0, u_ref=None, rpm_ref=1200.0, h=0.1)
    1200.0
    """

    def __init__(self, gains, n_max: float):
        self.g = gains
        self.n_max = check_positive("n_max", n_max)
        self.u_int = 0.0

    def step(self, u: float, u_ref: float | None, rpm_ref: float | None, h: float) -> float:
        """Return the rpm command; ``rpm_ref`` wins when given, else PI on ``u_ref`` (m/s)."""
        if rpm_ref is not None:
            return clip(rpm_ref, -self.n_max, self.n_max)
        if u_ref is None:
            u_ref = self.g.rpm / self.g.rpm_per_mps
        g = self.g
        n = speed_pi(u, u_ref, self.u_int, g.rpm_per_mps, g.Kp, g.Ki)
        n_c = clip(n, 0.0, self.n_max)
        # anti-windup: int(u_ref - u) stops while n is clipped and the error pushes further
        if not ((n >= self.n_max and u_ref > u) or (n <= 0.0 and u_ref < u)):
            self.u_int += h * (u_ref - u)
        return n_c


class HeadingAutopilot:
    """Heading control: integral sliding mode (Fossen) or PID, behind a 3rd-order reference model.

    Parameters
    ----------
    gains : HeadingGains
    delta_max : float
        Rudder limit (rad); the command is clipped to it.
    anti_windup : bool
        Stop the heading integral while the rudder is saturated (default). ``False`` is
        Fossen's PVS law exactly.
    law : {"ismc", "pid"}, optional
        Overrides ``gains.law``.

    Examples
    --------
    >>> from auvsid.control.gains import load_gains
    >>> hd = HeadingAutopilot(load_gains("remus100-fossen").heading, delta_max=0.26)
    >>> round(hd.step(psi=0.0, r=0.0, psi_ref=0.5, h=0.02), 6)   # reference model starts at rest
    0.0
    """

    def __init__(self, gains, delta_max: float, *, anti_windup: bool = True,
                 law: str | None = None):
        self.g = gains
        self.law = law or gains.law
        if self.law not in ("ismc", "pid"):
            raise InputError(f"heading law must be 'ismc' or 'pid', got {self.law!r}")
        self.delta_max = check_positive("delta_max", delta_max)
        self.anti_windup = anti_windup
        self.r_max = math.radians(gains.r_max_deg)
        self.ref_wn = gains.ref_wn  # the runner raises it while following a path
        self.psi_d = 0.0
        self.r_d = 0.0
        self.a_d = 0.0
        self.e_int = 0.0
        self.sigma = 0.0

    def reset(self, psi: float) -> None:
        """Start the reference model at rest at heading ``psi`` (rad)."""
        self.psi_d, self.r_d, self.a_d, self.e_int, self.sigma = psi, 0.0, 0.0, 0.0, 0.0

    def step(self, psi: float, r: float, psi_ref: float, h: float) -> float:
        """One call: rudder command (rad, clipped) from measured ``psi``, ``r`` and ``psi_ref``."""
        g = self.g
        if self.law == "ismc":
            delta, self.sigma = ismc_heading(psi, r, self.psi_d, self.r_d, self.a_d, self.e_int,
                                             g.K_nomoto, g.T_nomoto, g.lam, g.K_d, g.K_sigma,
                                             g.phi_b)
        else:
            delta = pid_heading(psi, r, self.psi_d, self.r_d, self.a_d, self.e_int,
                                g.K_nomoto, g.T_nomoto, g.Kp, g.Ki, g.Kd)
            self.sigma = 0.0
        e = ssa(psi - self.psi_d)
        # integral update after the command (Fossen's order); d(delta)/d(int) < 0
        if self.anti_windup:
            self.e_int = aw_integrate(self.e_int, h, e, delta, self.delta_max, -1.0)
        else:
            self.e_int += h * e
        # reference model on the unwrapped set point: no 2 pi jump when psi_ref wraps
        ref = self.psi_d + ssa(psi_ref - self.psi_d)
        self.psi_d, self.r_d, self.a_d = ref_model3_step(self.psi_d, self.r_d, self.a_d, ref,
                                                         self.ref_wn, g.ref_zeta, self.r_max, h)
        return clip(delta, -self.delta_max, self.delta_max)


class DepthAutopilot:
    """Depth control by successive loops: depth -> pitch set point -> stern plane.

    Parameters
    ----------
    gains : DepthGains
    delta_max : float
        Stern-plane limit (rad).
    anti_windup : bool
        Stop the depth and pitch integrals while the stern plane (or the pitch set point) is
        saturated in the direction of the error (default). ``False`` with
        ``theta_max_deg = inf`` is Fossen's PVS law exactly.

    Examples
    --------
    >>> from auvsid.control.gains import load_gains
    >>> dp = DepthAutopilot(load_gains("remus100-fossen").depth, delta_max=0.26)
    >>> round(dp.step(z=0.0, theta=0.0, w=0.0, q=0.0, z_ref=10.0, h=0.02), 6)  # z_d from 0
    0.002
    """

    def __init__(self, gains, delta_max: float, *, anti_windup: bool = True):
        self.g = gains
        self.delta_max = check_positive("delta_max", delta_max)
        self.anti_windup = anti_windup
        self.theta_max = math.radians(gains.theta_max_deg)
        self.z_d = 0.0
        self.z_int = 0.0
        self.theta_int = 0.0
        self.theta_d = 0.0

    def reset(self, z: float) -> None:
        """Start the depth set-point filter at ``z`` (m) with empty integrals."""
        self.z_d, self.z_int, self.theta_int, self.theta_d = z, 0.0, 0.0, 0.0

    def step(self, z: float, theta: float, w: float, q: float, z_ref: float, h: float) -> float:
        """One call: stern-plane command (rad, clipped), in Fossen's order of operations."""
        g = self.g
        self.z_d = lowpass_step(self.z_d, z_ref, g.ref_wn, h)  # (1) set-point filter
        ds, th_d = depth_successive(z, theta, w, q, self.z_d, self.z_int, self.theta_int,  # (2-3)
                                    g.Kp_z, g.T_z, g.Kp_theta, g.Kd_theta, g.Ki_theta, g.K_w,
                                    self.theta_max)
        self.theta_d = th_d
        ez = z - self.z_d
        eth = ssa(theta - th_d)
        if self.anti_windup:                                                     # (4)
            # d(ds)/d(theta_int) = +Ki;  d(ds)/d(z_int) = -Kp_theta Kp_z / T_z < 0
            self.theta_int = aw_integrate(self.theta_int, h, eth, ds, self.delta_max, 1.0)
            # d(theta_d)/d(z_int) = +Kp_z / T_z: also stop while theta_d sits at its limit
            if aw_integrate(0.0, h, ez, ds, self.delta_max, -1.0) != 0.0:
                self.z_int = aw_integrate(self.z_int, h, ez, th_d, self.theta_max, 1.0)
        else:
            self.z_int += h * ez
            self.theta_int += h * eth
        return clip(ds, -self.delta_max, self.delta_max)


class Autopilot:
    """Speed, heading and depth autopilots of one vehicle, with its stored gains.

    Parameters
    ----------
    gains : AutopilotGains or str
        Gains, or a vehicle name to load them for (:func:`auvsid.control.load_gains`).
    n_max : float
        Propeller limit, rpm.
    delta_max : float
        Rudder limit (and stern-plane limit unless ``delta_s_max`` is given), rad.
    delta_s_max : float, optional
        Stern-plane limit, rad.
    anti_windup : bool
        See :class:`HeadingAutopilot` and :class:`DepthAutopilot`.
    heading_law : {"ismc", "pid"}, optional
        Overrides the law in the gains file.

    Examples
    --------
    >>> ap = Autopilot("remus100-fossen", n_max=1525.0, delta_max=0.2618)
    >>> n, dr, ds = ap.step(eta=(0, 0, 0, 0, 0, 0), nu=(0, 0, 0, 0, 0, 0), psi_ref=0.0,
    ...                     z_ref=10.0, h=0.02, rpm_ref=1525.0)
    >>> n, dr, round(ds, 6)
    (1525.0, 0.0, 0.002)
    """

    def __init__(self, gains: AutopilotGains | str, *, n_max: float, delta_max: float,
                 delta_s_max: float | None = None, anti_windup: bool = True,
                 heading_law: str | None = None):
        if not isinstance(gains, AutopilotGains):
            gains = load_gains(gains)
        self.gains = gains
        self.speed = SpeedAutopilot(gains.speed, n_max)
        self.heading = HeadingAutopilot(gains.heading, delta_max, anti_windup=anti_windup,
                                        law=heading_law)
        self.depth = DepthAutopilot(gains.depth, delta_max if delta_s_max is None
                                    else delta_s_max, anti_windup=anti_windup)

    @classmethod
    def for_vehicle(cls, vehicle, gains: AutopilotGains | None = None, **kwargs) -> Autopilot:
        """Autopilot with the gains stored for ``vehicle.name`` and the vehicle's limits
        (``limits.n_max_rpm``, ``delta_r_max_rad``, ``delta_s_max_rad``)."""
        lim = vehicle.limits
        d = float(lim.delta_max_rad)
        return cls(load_gains(vehicle.name) if gains is None else gains,
                   n_max=float(lim.n_max_rpm),
                   delta_max=float(getattr(lim, "delta_r_max_rad", d)),
                   delta_s_max=float(getattr(lim, "delta_s_max_rad", d)), **kwargs)

    def reset(self, psi: float = 0.0, z: float = 0.0) -> None:
        """Re-initialise reference models and integrals at heading ``psi`` and depth ``z``."""
        self.heading.reset(psi)
        self.depth.reset(z)
        self.speed.u_int = 0.0

    def step(self, eta, nu, psi_ref: float, z_ref: float, h: float, *,
             rpm_ref: float | None = None, u_ref: float | None = None
             ) -> tuple[float, float, float]:
        """Commands ``(n_rpm, delta_r, delta_s)`` from the (measured) pose and velocities.

        Parameters
        ----------
        eta, nu : sequence of 6 floats
            ``[x y z phi theta psi]`` and ``[u v w p q r]``.
        psi_ref, z_ref : float
            Heading (rad) and depth (m, down) set points.
        h : float
            Time since the last call (s); the integrators use it.
        rpm_ref, u_ref : float, optional
            Propeller set point (rpm) or speed set point (m/s); neither: the cruise rpm.
        """
        if rpm_ref is None and u_ref is None:
            rpm_ref = self.gains.speed.rpm
        n = self.speed.step(nu[0], u_ref, rpm_ref, h)
        dr = self.heading.step(eta[5], nu[5], psi_ref, h)
        ds = self.depth.step(eta[2], eta[4], nu[2], nu[4], z_ref, h)
        return n, dr, ds

    def states(self) -> tuple[float, ...]:
        """Controller states in the order of :data:`STATE_NAMES`."""
        hd, dp = self.heading, self.depth
        return (hd.psi_d, hd.r_d, hd.a_d, hd.e_int, hd.sigma, dp.z_d, dp.theta_d, dp.z_int,
                dp.theta_int, self.speed.u_int)
