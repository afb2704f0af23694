"""The 6-DOF right-hand side M nu_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau, as kernels.

One model structure serves every parameter set (Fossen 2021, *Handbook of Marine Craft
Hydrodynamics and Motion Control*, 2nd ed., in the relative velocity nu_r = nu - nu_c; the
REMUS 100 of its §8.4.2; ``docs/theory/vehicle-models.md``). A loaded vehicle is one float
vector ``p`` whose entries are named in :data:`auvsid.sim.layout.FIELDS` (``p[Ix.W]``, ...);
every term is present in the structure and a parameter set switches a term off by leaving
its coefficients at zero. The generalized force is the sum of named terms, each a small
kernel that adds its part to one accumulator ``f`` (6,), in this order (the order is part
of the numbers: floating-point sums are not associative). The term kernels are inlined into
:func:`rhs_nu` when compiled (numba ``inline="always"``), so naming them costs no calls:

- :func:`forces_actuator` -- the actuators of the vehicle file's list, in file order
  (:mod:`auvsid.sim.actuators`, ``docs/theory/vehicle-file.md``): each propeller or
  thruster adds its thrust T along its direction d at its position r and its torque Q about
  d, ``T [d, r x d] + Q [0, d]`` (a force F at r gives [F, r x F]; the shaft map
  ``c0 n|n| + cJ V_a |n|`` in rev/s is a linear fit of the Wageningen B-series K_T(J),
  K_Q(J) curves, as in Fossen's ``remus100.py`` of the Python Vehicle Simulator, PVS;
  Prestero's 1500-rpm values scaled with n|n| are the case cJ = 0, Prestero 2001, MIT
  thesis, §4.6); then the fins, each
  ``F_delta q delta`` (force and moment r x F per q delta) and the drag
  ``X_deltadelta q delta^2``, with the dynamic pressure ``q = u_r^2`` or
  ``u_r^2 + (n_y v_r)^2 + (n_z w_r)^2`` (n the fin's lift direction), summed per degree of
  freedom over the fins before they are added;
- :func:`coriolis_centripetal` -- rigid body ``C_RB(nu_r) nu_r`` and added mass
  ``C_A(nu_r) nu_r`` in Kirchhoff form (Fossen 2021 eqs. 3.46 and 6.43, PVS ``m2c``), the
  latter with a 0/1 mask of the kept entries (Fossen zeroes eight of them; Prestero gives
  the added-mass cross terms as coefficients instead and masks all of ``C_A``);
- :func:`linear_damping` -- ``D_ii exp(-k_i U_r)`` (Fossen's time-constant damping whose
  surge and sway parts fade out with speed, PVS ``remus100.py``);
- :func:`quadratic_hydrodynamics` -- ``F_ab nu_a nu_b`` and ``F_a|a| nu_a |nu_a|`` on the
  relative velocities (Prestero 2001, §4.8 force sums);
- :func:`hull_lift_drag` -- lift and drag of the hull as a low aspect-ratio wing (Beard and
  McLain 2012, *Small Unmanned Aircraft*; PVS ``forceLiftDrag``);
- :func:`cross_flow_drag` -- strip-theory cross-flow drag (PVS ``crossFlowDrag``);
- :func:`restoring_forces` -- g(eta) (Fossen 2021 eq. 4.6; PVS ``gvect``).

Sign conventions are the platform's: +delta_r gives +r, +delta_s gives a nose-down moment;
parameter sets with other native signs are converted by the loader (:mod:`auvsid.sim.params`).
"""

from __future__ import annotations

import math

import numpy as np

from auvsid._numba import njit
from auvsid.sim.actuators import actuator_rates, sat, thrust_torque
from auvsid.sim.layout import (
    A_H,
    A_HI,
    A_KIND,
    A_LO,
    A_MODE,
    A_TERMS,
    KIND_THRUST,
    NP,
    Q_U2_PLUS_NORMAL,
    TERM_DRAG,
    TERM_THRUST,
    Ix,
)

__all__ = [
    "coriolis_centripetal", "cross_flow_drag", "current_in_body", "deriv", "forces_actuator",
    "hull_lift_drag", "kinematics", "linear_damping", "quadratic_hydrodynamics",
    "restoring_forces", "rhs_nu", "rhs_nu_w", "deriv_w",
]


# --------------------------------------------------------------------------- actuator forces


@njit(inline="always")
def forces_actuator(p, act, ur, vr, wr, U, f, acc):
    """Add the actuators' generalized forces to ``f`` (6,), in the platform's signs.

    ``act`` (n_act,) are the actuator states in file order; the forces use their saturated
    values. ``ur, vr, wr`` are the relative velocities (fins) and ``U`` the over-ground
    speed of the shaft maps' advance speed V_a = (1 - w) U. The propellers and thrusters
    add their terms in file order; the fins' terms are summed per degree of freedom first
    (in file order, into the scratch ``acc`` (6,)) and each sum is added once.
    """
    n_act = int(p[Ix.N_ACT])
    # per-dof sums over the fins (the first term assigned, later ones added: a sum of one
    # fin is that fin's term exactly); ``used`` flags the dofs a fin acts on
    used = 0
    uu = ur * ur
    for a in range(n_act):
        o = int(p[NP + a])
        t = o + int(p[o + A_TERMS])
        m = int(p[t])
        if p[o + A_KIND] == KIND_THRUST:
            v = sat(act[a], p[o + A_LO], p[o + A_HI])
            thrust, torque = thrust_torque(p, o, v, U)
            for j in range(m):
                e = t + 1 + 3 * j
                i = int(p[e + 1])
                if p[e] == TERM_THRUST:
                    f[i] += thrust * p[e + 2]  # T [d, r x d]
                else:
                    f[i] += torque * p[e + 2]  # Q [0, d]
            continue
        d = sat(act[a], p[o + A_LO], p[o + A_HI])
        if p[o + A_MODE] == Q_U2_PLUS_NORMAL:
            sy = p[o + A_H + 1] * vr
            sz = p[o + A_H + 2] * wr
            q = uu + (sy * sy + sz * sz)  # Fossen's U_rh^2, U_rv^2 for n along -y, -z
        else:
            q = uu
        for j in range(m):
            e = t + 1 + 3 * j
            i = int(p[e + 1])
            if p[e] == TERM_DRAG:
                term = p[e + 2] * q * d * d  # X_dd q delta^2
            else:
                term = p[e + 2] * q * d  # F_delta q delta
            bit = 1 << i
            if used & bit:
                acc[i] += term
            else:
                acc[i] = term
                used |= bit
    if used:
        for i in range(6):
            if used & (1 << i):
                f[i] += acc[i]


# --------------------------------------------------------------------------- hydrodynamics


@njit(inline="always")
def _m2c_times(p, off, nr, use_mask, out):
    """Subtract C(nu_r) nu_r of the Kirchhoff form m2c(M, nu_r) from ``out``.

    m2c(M, nu) = [[0, -S(a)], [-S(a), -S(b)]] with a = M11 nu1 + M12 nu2, b = M21 nu1 + M22 nu2
    (Fossen 2021 eqs. 3.46 and 6.43; PVS ``m2c``), M the 6x6 matrix at ``p[off:off + 36]``.
    With ``use_mask`` each entry C[i, j] is multiplied by the stored 0/1 mask ``CA_MASK``.
    """
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    for j in range(6):
        a0 += p[off + 0 * 6 + j] * nr[j]
        a1 += p[off + 1 * 6 + j] * nr[j]
        a2 += p[off + 2 * 6 + j] * nr[j]
        b0 += p[off + 3 * 6 + j] * nr[j]
        b1 += p[off + 4 * 6 + j] * nr[j]
        b2 += p[off + 5 * 6 + j] * nr[j]
    # -S(a) = [[0, a2, -a1], [-a2, 0, a0], [a1, -a0, 0]]
    if not use_mask:
        # C nu = [-S(a) nu2 ; -S(a) nu1 - S(b) nu2]
        out[0] -= a2 * nr[4] - a1 * nr[5]
        out[1] -= -a2 * nr[3] + a0 * nr[5]
        out[2] -= a1 * nr[3] - a0 * nr[4]
        out[3] -= (a2 * nr[1] - a1 * nr[2]) + (b2 * nr[4] - b1 * nr[5])
        out[4] -= (-a2 * nr[0] + a0 * nr[2]) + (-b2 * nr[3] + b0 * nr[5])
        out[5] -= (a1 * nr[0] - a0 * nr[1]) + (b1 * nr[3] - b0 * nr[4])
        return
    m = Ix.CA_MASK
    # rows 0..2: C[i, 3+j] = -S(a)[i, j]
    out[0] -= p[m + 4] * a2 * nr[4] - p[m + 5] * a1 * nr[5]
    out[1] -= -p[m + 9] * a2 * nr[3] + p[m + 11] * a0 * nr[5]
    out[2] -= p[m + 15] * a1 * nr[3] - p[m + 16] * a0 * nr[4]
    # rows 3..5: C[3+i, j] = -S(a)[i, j], C[3+i, 3+j] = -S(b)[i, j]
    out[3] -= (p[m + 19] * a2 * nr[1] - p[m + 20] * a1 * nr[2]
               + p[m + 22] * b2 * nr[4] - p[m + 23] * b1 * nr[5])
    out[4] -= (-p[m + 24] * a2 * nr[0] + p[m + 26] * a0 * nr[2]
               - p[m + 27] * b2 * nr[3] + p[m + 29] * b0 * nr[5])
    out[5] -= (p[m + 30] * a1 * nr[0] - p[m + 31] * a0 * nr[1]
               + p[m + 33] * b1 * nr[3] - p[m + 34] * b0 * nr[4])


@njit(inline="always")
def coriolis_centripetal(p, nr, f):
    """Subtract C_RB(nu_r) nu_r + C_A(nu_r) nu_r from ``f`` (6,), in that order.

    Both in Kirchhoff form (Fossen 2021 eqs. 3.46 and 6.43) on the relative velocity; the
    added-mass one keeps the entries of ``CA_MASK`` (Fossen zeroes eight of them).
    """
    _m2c_times(p, Ix.MRB, nr, False, f)
    _m2c_times(p, Ix.MA, nr, True, f)


@njit(inline="always")
def linear_damping(p, nr, Ur, f):
    """Subtract D(U_r) nu_r with D = diag(D_ii exp(-k_i U_r)) from ``f`` (6,).

    Fossen's REMUS 100 damping: D_ii from time constants, with the surge and sway parts
    fading out as the quadratic drag takes over (k_i > 0); U_r is the 3-D relative speed.
    """
    for i in range(6):
        d = p[Ix.D_LIN + i]
        if d != 0.0:
            k = p[Ix.D_FADE + i]
            if k != 0.0:
                d = d * math.exp(-k * Ur)
            f[i] -= d * nr[i]


@njit(inline="always")
def quadratic_hydrodynamics(p, nr, f):
    """Add the coefficient sums F_ab nu_a nu_b + F_a|a| nu_a |nu_a| to ``f`` (6,).

    One sum per degree of freedom over the 21 velocity pairs (``PAIRS``) and the six
    ``nu_a |nu_a|`` terms of the relative velocity (Prestero 2001, §4.8), running over the
    nonzero coefficients only (their list at ``p[Ix.Q_LIST]``, :mod:`auvsid.sim.layout`).
    """
    o = int(p[Ix.Q_LIST])
    e = o + 6
    for i in range(6):
        acc = 0.0
        for _ in range(int(p[o + i])):  # the nonzero F of dof i, in the table's order
            j = int(p[e + 1])
            if p[e] == 0.0:
                acc += p[e + 3] * nr[j] * nr[int(p[e + 2])]
            else:
                acc += p[e + 3] * nr[j] * abs(nr[j])
            e += 4
        f[i] += acc


@njit(inline="always")
def hull_lift_drag(p, ur, wr, Ur, f):
    """Add the hull's lift and drag in the x-z plane to ``f`` (6,).

    Angle of attack alpha = atan2(w_r, u_r), C_L = C_L_alpha alpha,
    C_D = C_D0 + C_L^2 / (pi e AR); F = (1/2) rho S U_r^2 C, rotated from the flow to the
    body axes (Beard and McLain 2012; PVS ``forceLiftDrag``).
    """
    hs = p[Ix.LIFT_HALF_RHO_S]
    if hs != 0.0:
        alpha = math.atan2(wr, ur)
        cl = p[Ix.LIFT_CL_ALPHA] * alpha
        cd = p[Ix.LIFT_CD0] + p[Ix.LIFT_K_INDUCED] * cl * cl
        fd = hs * Ur * Ur * cd
        fl = hs * Ur * Ur * cl
        ca = math.cos(alpha)
        sa = math.sin(alpha)
        f[0] += -ca * fd + sa * fl
        f[2] += -sa * fd - ca * fl


@njit(inline="always")
def cross_flow_drag(p, vr, r, f):
    """Add the strip-theory cross-flow drag in sway and yaw to ``f`` (6,).

    Y_h = -sum_x c (v_r + x r)|v_r + x r|, N_h = -sum_x c x (v_r + x r)|v_r + x r| over the
    n + 1 stations x = -L/2, -L/2 + dx, ... (strip theory, PVS ``crossFlowDrag``).
    """
    cf = p[Ix.CF_COEF]
    if cf != 0.0:
        x0 = p[Ix.CF_X0]
        step = p[Ix.CF_DX]
        nint = int(p[Ix.CF_N])
        yh = 0.0
        nh = 0.0
        x = x0
        for _ in range(nint + 1):  # PVS: xL += dx
            vx = vr + x * r
            uh = abs(vx) * vx
            yh -= cf * uh
            nh -= cf * x * uh
            x += step
        f[1] += yh
        f[5] += nh


@njit(inline="always")
def restoring_forces(p, phi, theta, f):
    """Subtract the restoring forces g(eta) of weight and buoyancy from ``f`` (6,).

    Fossen 2021 eq. 4.6 (PVS ``gvect``) for the roll and pitch angles ``phi``, ``theta``.
    """
    W = p[Ix.W]
    B = p[Ix.B]
    sth = math.sin(theta)
    cth = math.cos(theta)
    sph = math.sin(phi)
    cph = math.cos(phi)
    xw = p[Ix.X_G] * W - p[Ix.X_B] * B
    yw = p[Ix.Y_G] * W - p[Ix.Y_B] * B
    zw = p[Ix.Z_G] * W - p[Ix.Z_B] * B
    f[0] -= (W - B) * sth
    f[1] -= -(W - B) * cth * sph
    f[2] -= -(W - B) * cth * cph
    f[3] -= -yw * cth * cph + zw * cth * sph
    f[4] -= zw * sth + xw * cth * cph
    f[5] -= -xw * cth * sph - yw * sth


# --------------------------------------------------------------------------- kinetics


@njit(inline="always")
def current_in_body(vc, beta_c, psi):
    """The horizontal current (speed ``vc`` towards ``beta_c``) in body axes: (u_c, v_c)."""
    return vc * math.cos(beta_c - psi), vc * math.sin(beta_c - psi)


@njit
def rhs_nu(p, eta, nu, act, vc, beta_c, tau_d, nu_dot):
    """:func:`rhs_nu_w` with its own scratch memory (the integrators pass theirs)."""
    rhs_nu_w(p, eta, nu, act, vc, beta_c, tau_d, nu_dot, np.empty(18))


@njit
def rhs_nu_w(p, eta, nu, act, vc, beta_c, tau_d, nu_dot, work):
    """Kinetics: write nu_dot (6,) for the actuator states ``act``.

    nu_dot = nu_c_dot + M^-1 [tau_d + tau_act - C_RB(nu_r) nu_r - C_A(nu_r) nu_r
                               - D(U_r) nu_r + tau_quad + tau_lift + tau_crossflow - g(eta)]

    (on the relative velocity nu_r = nu - nu_c of an irrotational horizontal current; the
    terms are the kernels of this module, added in this order).

    Parameters
    ----------
    p : ndarray
        Flat parameter vector of a loaded vehicle (:mod:`auvsid.sim.layout`).
    eta, nu : ndarray (6,)
        Pose [x y z phi theta psi] and body velocity [u v w p q r] (over ground).
    act : ndarray (n_act,)
        Actuator states in the vehicle file's order; the forces use their saturated values.
    vc, beta_c : float
        Current speed (m/s) and direction towards which it flows (rad).
    tau_d : ndarray (6,)
        Process-noise generalized force (N, N m), held over the step.
    nu_dot : ndarray (6,)
        Output.
    work : ndarray (18,)
        Scratch memory (relative velocity, force sum, fin sums).
    """
    uc, vcb = current_in_body(vc, beta_c, eta[5])
    nr = work[0:6]
    nr[0] = nu[0] - uc
    nr[1] = nu[1] - vcb
    for i in range(2, 6):
        nr[i] = nu[i]
    ur = nr[0]
    vr = nr[1]
    wr = nr[2]
    Ur = math.sqrt(ur * ur + vr * vr + wr * wr)  # 3-D relative speed
    U = math.sqrt(nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2])  # over ground (propeller)

    f = work[6:12]
    for i in range(6):
        f[i] = tau_d[i]  # process noise d(k) as a generalized force (noise.py)
    forces_actuator(p, act, ur, vr, wr, U, f, work[12:18])
    coriolis_centripetal(p, nr, f)
    linear_damping(p, nr, Ur, f)
    quadratic_hydrodynamics(p, nr, f)
    hull_lift_drag(p, ur, wr, Ur, f)
    cross_flow_drag(p, vr, nr[5], f)
    restoring_forces(p, eta[3], eta[4], f)

    # nu_dot = nu_c_dot + M^-1 f with nu_c_dot = [r v_c, -r u_c, 0, 0, 0, 0] (the current is
    # constant in the NED frame, so it turns in body axes)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += p[Ix.MINV + i * 6 + j] * f[j]
        nu_dot[i] = acc
    nu_dot[0] += nu[5] * vcb
    nu_dot[1] -= nu[5] * uc


@njit
def kinematics(eta, nu, eta_dot):
    """eta_dot = [R(eta) nu_1 ; T(eta) nu_2], zyx Euler angles (Fossen 2021 eq. 2.40)."""
    kinematics_trig(math.sin(eta[3]), math.cos(eta[3]), math.sin(eta[4]), math.cos(eta[4]),
                    math.sin(eta[5]), math.cos(eta[5]), nu, eta_dot)


@njit(inline="always")
def kinematics_trig(sph, cph, sth, cth, sps, cps, nu, eta_dot):
    """:func:`kinematics` on the sines and cosines of the Euler angles (a caller that has
    them already, as the sensitivity stage); writes eta_dot[0:6]."""
    u = nu[0]
    v = nu[1]
    w = nu[2]
    eta_dot[0] = (cps * cth * u + (-sps * cph + cps * sth * sph) * v
                  + (sps * sph + cps * cph * sth) * w)
    eta_dot[1] = (sps * cth * u + (cps * cph + sph * sth * sps) * v
                  + (-cps * sph + sth * sps * cph) * w)
    eta_dot[2] = -sth * u + cth * sph * v + cth * cph * w
    p = nu[3]
    q = nu[4]
    r = nu[5]
    eta_dot[3] = p + sph * sth / cth * q + cph * sth / cth * r
    eta_dot[4] = cph * q - sph * r
    eta_dot[5] = sph / cth * q + cph / cth * r


@njit
def deriv(p, x, cmd, vc, beta_c, tau_d, xdot):
    """:func:`deriv_w` with its own scratch memory (the integrators pass theirs)."""
    deriv_w(p, x, cmd, vc, beta_c, tau_d, xdot, np.empty(18))


@njit
def deriv_w(p, x, cmd, vc, beta_c, tau_d, xdot, work):
    """Time derivative of the full state x = [eta (6), nu (6), act (n_act)] -> xdot.

    ``act`` holds the actuator states in command (= vehicle file) order; the forces use
    their saturated values and the lags are first order, act_dot = (cmd - act) / T
    (:mod:`auvsid.sim.actuators`).
    """
    rhs_nu_w(p, x[0:6], x[6:12], x[12:], vc, beta_c, tau_d, xdot[6:12], work)
    kinematics(x[0:6], x[6:12], xdot[0:6])
    actuator_rates(p, x, cmd, xdot)
