"""Pure scalar kernels of the autopilots (plain float math, no arrays, no state).

Each function implements one update of Fossen's REMUS autopilots exactly in the per-call order
of Fossen's code (Fossen 2021, §16.3 and eq. 16.479; PVS ``depthHeadingAutopilot``;
``docs/theory/control.md``), plus the anti-windup rule the platform adds on top. They take and
return floats so that the closed-loop runner pays no NumPy allocation per step.

>>> from auvsid.control.kernels import ssa
>>> round(ssa(3.5), 6)
-2.783185
"""

from __future__ import annotations

import math

__all__ = [
    "ssa",
    "sat_unit",
    "clip",
    "ref_model3_step",
    "lowpass_step",
    "ismc_heading",
    "pid_heading",
    "depth_successive",
    "speed_pi",
    "aw_integrate",
    "weak_pitch_depth_hold",
]

_TWO_PI = 2.0 * math.pi


def ssa(x: float) -> float:
    """Smallest signed angle, ``((x + pi) mod 2 pi) - pi`` in ``[-pi, pi)`` (PVS ``ssa``)."""
    return (x + math.pi) % _TWO_PI - math.pi


def sat_unit(x: float) -> float:
    """``sat(x) = x`` for ``|x| <= 1``, else ``sign(x)`` (PVS ``sat``)."""
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


def clip(x: float, lo: float, hi: float) -> float:
    """Clamp ``x`` to ``[lo, hi]``."""
    return lo if x < lo else (hi if x > hi else x)


def aw_integrate(integral: float, h: float, err: float, out: float, limit: float,
                 push_sign: float) -> float:
    """One Euler step of an integrator with conditional-integration anti-windup.

    The integral ``I`` is advanced by ``h*err`` (``I_{k+1} = I_k + h e_k``) unless the
    controller output ``out`` is at (or beyond) its actuator ``limit`` *and* the error would
    push it further out. ``push_sign`` is the sign of d(out)/d(I): the output grows with the
    integral when it is +1, shrinks when it is -1. This is the clamping scheme of Åström &
    Hägglund (PID Controllers, 1995, §3.5): integration stops only while saturation persists.
    """
    if limit > 0.0 and abs(out) >= limit and out * push_sign * err > 0.0:
        return integral
    return integral + h * err


def ref_model3_step(x_d: float, v_d: float, a_d: float, ref: float, wn: float, zeta: float,
                    v_max: float, h: float) -> tuple[float, float, float]:
    """Advance Fossen's third-order reference model by one explicit Euler step.

    jerk = wn^3 (ref - x_d) - (2 zeta + 1) wn^2 v_d - (2 zeta + 1) wn a_d  (docs/theory/control.md);
    x_d += h v_d; v_d += h a_d; a_d += h jerk (old values on the right); then
    ``|v_d| <= v_max`` (Fossen 2021 eq. 12.13, PVS ``refModel3``).

    Returns
    -------
    (x_d, v_d, a_d) : tuple of float
    """
    k = 2.0 * zeta + 1.0
    jerk = wn * wn * wn * (ref - x_d) - k * wn * wn * v_d - k * wn * a_d
    x_new = x_d + h * v_d
    v_new = v_d + h * a_d
    a_new = a_d + h * jerk
    if v_new > v_max:
        v_new = v_max
    elif v_new < -v_max:
        v_new = -v_max
    return x_new, v_new, a_new


def lowpass_step(x_d: float, ref: float, wn: float, h: float) -> float:
    """Set-point low-pass ``x_d <- e^{-h wn} x_d + (1 - e^{-h wn}) ref`` (PVS)."""
    a = math.exp(-h * wn)
    return a * x_d + (1.0 - a) * ref


def ismc_heading(psi: float, r: float, psi_d: float, r_d: float, a_d: float, e_int: float,
                 K: float, T: float, lam: float, K_d: float, K_sigma: float,
                 phi_b: float) -> tuple[float, float]:
    """Integral sliding-mode heading law (Fossen 2021 eq. 16.479; docs/theory/control.md).

    e = ssa(psi - psi_d);  sigma = (r - r_d) + 2 lam e + lam^2 int(e)
    v_r = r_d - 2 lam e - lam^2 int(e);  dv_r = a_d - 2 lam (r - r_d) - lam^2 e
    delta_r = (T dv_r + v_r - K_d sigma - K_sigma sat(sigma / phi_b)) / K

    ``e_int`` is the integral *before* this call (Fossen's order); the caller updates it
    afterwards.
    Fossen's PVS code writes ``v_r = r_d - 2 lam e - lam^2 int(e)`` with e = ssa(psi - psi_d)
    and the *measured* sign convention +delta_r -> +r, which is the platform's
    (docs/conventions.md).

    Returns
    -------
    (delta_r, sigma) : tuple of float
        Unsaturated rudder command (rad) and the sliding variable.
    """
    e = ssa(psi - psi_d)
    e_r = r - r_d
    sigma = e_r + 2.0 * lam * e + lam * lam * e_int
    v_r = r_d - 2.0 * lam * e - lam * lam * e_int
    dv_r = a_d - 2.0 * lam * e_r - lam * lam * e
    delta = (T * dv_r + v_r - K_d * sigma - K_sigma * sat_unit(sigma / phi_b)) / K
    return delta, sigma


def pid_heading(psi: float, r: float, psi_d: float, r_d: float, a_d: float, e_int: float,
                K: float, T: float, Kp: float, Ki: float, Kd: float) -> float:
    """PID heading law with Nomoto feed-forward from the reference model (Fossen 2021 §15.3.7).

    delta_r = (T a_d + r_d) / K - Kp ssa(psi - psi_d) - Kd (r - r_d) - Ki int(e)

    The feed-forward term inverts the first-order Nomoto model T r_dot + r = K delta_r, so the
    PID part only corrects the residual error.
    """
    e = ssa(psi - psi_d)
    return (T * a_d + r_d) / K - Kp * e - Kd * (r - r_d) - Ki * e_int


def depth_successive(z: float, theta: float, w: float, q: float, z_d: float, z_int: float,
                     theta_int: float, Kp_z: float, T_z: float, Kp_th: float, Kd_th: float,
                     Ki_th: float, K_w: float, theta_max: float) -> tuple[float, float]:
    """Successive-loop depth law (Fossen 2021 §16.3; docs/theory/control.md), in the
    platform's fin sign.

    Outer:  theta_d = Kp_z ((z - z_d) + int(z - z_d) / T_z), limited to ``|theta_d| <= theta_max``
    (``theta_max = inf`` reproduces Fossen, who does not saturate it).
    Inner (Fossen): ds_F = -Kp_th ssa(theta - theta_d) - Kd_th q - Ki_th int(ssa(.)) - K_w w.
    PVS sends ``-ds_F`` to the model and the platform's convention is PVS's (+delta_s gives a
    nose-down moment), so the command returned here is ``delta_s = -ds_F``.

    Returns
    -------
    (delta_s, theta_d) : tuple of float
    """
    theta_d = Kp_z * ((z - z_d) + z_int / T_z)
    if theta_d > theta_max:
        theta_d = theta_max
    elif theta_d < -theta_max:
        theta_d = -theta_max
    delta_s = Kp_th * ssa(theta - theta_d) + Kd_th * q + Ki_th * theta_int + K_w * w
    return delta_s, theta_d


def speed_pi(u: float, u_ref: float, u_int: float, rpm_per_mps: float, Kp: float,
             Ki: float) -> float:
    """Propeller-speed law: steady-state feed-forward plus PI on surge speed.

    n = rpm_per_mps u_ref + Kp (u_ref - u) + Ki int(u_ref - u)   [rpm]

    The feed-forward is the calibrated steady speed-to-rpm ratio (Fossen set: 2.5 m/s at
    1525 rpm, Allen, Vorus & Prestero 2000).
    """
    return rpm_per_mps * u_ref + Kp * (u_ref - u) + Ki * u_int


def weak_pitch_depth_hold(theta: float, z: float, k_theta: float, k_depth: float,
                          depth: float) -> float:
    """Stern-plane term of the weak pitch/depth hold used while exciting the vehicle
    (``docs/theory/control.md``): k_θ (θ − θ_ref), θ_ref = clip(k_z (z − depth), ±0.5 rad).

    +δs pitches nose down (``docs/conventions.md``), so a nose-up θ > θ_ref gives +δs. Added to an
    excitation signal, it keeps the vehicle in its depth band while it pitches far.

    >>> weak_pitch_depth_hold(0.1, 10.0, 0.3, 0.02, 10.0)
    0.03
    """
    theta_ref = clip(k_depth * (z - depth), -0.5, 0.5)
    return k_theta * (theta - theta_ref)
