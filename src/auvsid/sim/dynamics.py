"""The 6-DOF right-hand side M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau, as pure kernels.

One model structure serves every parameter set (``vehicle.md`` §1.2 and §3.2). A loaded
vehicle is flattened into one float vector ``p`` (layout below); every term is present in
the structure and a parameter set switches a term off by leaving its coefficients at zero:

- rigid body: ``M_RB`` (6x6) and its Coriolis ``C_RB(nu_r) nu_r`` in Kirchhoff form (m2c);
- added mass: ``M_A`` (6x6, off-diagonals allowed) and ``C_A(nu_r) nu_r`` in Kirchhoff form
  with a 0/1 mask of the kept entries (Fossen zeroes eight of them, §1.2; Prestero gives its
  added-mass cross terms as coefficients instead and masks all of ``C_A``);
- linear damping ``D_ii exp(-k_i U_r)`` (Fossen's time-constant damping with the surge/sway
  fade-out, §1.2, §1.6.1);
- quadratic hydrodynamic coefficients ``F_ab nu_a nu_b`` and ``F_a|a| nu_a |nu_a|`` on the
  relative velocities (Prestero's §4.8 force sums, ``vehicle.md`` §3.2);
- hull lift and drag of a low aspect-ratio wing (Beard & McLain, PVS ``forceLiftDrag``);
- strip-theory cross-flow drag (PVS ``crossFlowDrag``);
- restoring forces g(eta) (Fossen 2021 eq. 4.6, PVS ``gvect``);
- propeller thrust/torque ``c0 n|n| + cJ V_a |n|`` in rev/s (linear Wageningen fit, §1.2 and
  §1.6.5; Prestero's n|n|-scaled 1500-rpm values are the case cJ = 0);
- fin forces ``F_delta q delta`` and drag ``X_deltadelta q delta^2`` with the dynamic-pressure
  speed ``q = u_r^2 + k v_r^2`` (rudder) or ``u_r^2 + k w_r^2`` (stern planes).

Sign conventions are the platform's (``api.md``): +delta_r gives +r, +delta_s gives a
nose-down moment; parameter sets with other native signs are converted by the loader.
"""

from __future__ import annotations

import math

import numpy as np

from auvsid._numba import njit
from auvsid.sim.actuators import actuator_rates, applied_values
from auvsid.sim.layout import OFF, PAIRS

__all__ = ["deriv", "forces_actuator", "kinematics", "rhs_nu"]

_MRB = OFF["MRB"]
_MA = OFF["MA"]
_MINV = OFF["MINV"]
_CAM = OFF["CAMASK"]
_DL = OFF["DLIN"]
_DF = OFF["DFADE"]
_QP = OFF["QP"]
_QA = OFF["QA"]
_LD = OFF["LD"]
_CF = OFF["CF"]
_RS = OFF["RS"]
_PR = OFF["PR"]
_FN = OFF["FN"]


@njit
def forces_actuator(p, n_rpm, dr, ds, ur, vr, wr, U, out):
    """Add propeller and fin generalized forces to ``out`` (6,), all signs in platform convention.

    ``n_rpm, dr, ds`` are the applied (saturated) actuator values; ``ur, vr, wr`` relative
    velocities; ``U`` the over-ground speed used for the propeller advance (vehicle.md §1.6.1).
    """
    # propeller, vehicle.md §1.2 "Propeller" and §1.6.5: n in rev/s, V_a = (1 - w) U
    n = n_rpm / 60.0
    va = p[_PR + 6] * U
    if n > 0.0:
        thrust = p[_PR + 0] * abs(n) * n + p[_PR + 1] * va * abs(n)
        torque = p[_PR + 2] * abs(n) * n + p[_PR + 3] * va * abs(n)
    else:  # reverse branch: K_T0, K_Q0 only (§1.6.5)
        thrust = p[_PR + 0] * abs(n) * n
        torque = p[_PR + 2] * abs(n) * n
    out[0] += p[_PR + 4] * thrust  # (1 - t) X_p
    out[3] += p[_PR + 5] * torque  # K_p scaled (PVS: 1/10)
    # fins, vehicle.md §1.2 "Fins": Y = Y_d q_r delta_r, X drag = X_dd q delta^2
    qr = ur * ur + p[_FN + 6] * vr * vr  # U_rh^2 (Fossen) or u_r^2 (Prestero)
    qs = ur * ur + p[_FN + 7] * wr * wr  # U_rv^2 (Fossen) or u_r^2 (Prestero)
    out[0] += p[_FN + 0] * qr * dr * dr + p[_FN + 3] * qs * ds * ds
    out[1] += p[_FN + 1] * qr * dr
    out[5] += p[_FN + 2] * qr * dr
    out[2] += p[_FN + 4] * qs * ds
    out[4] += p[_FN + 5] * qs * ds


@njit
def _m2c_times(p, off, nr, use_mask, out):
    """Subtract C(nu_r) nu_r of the Kirchhoff form m2c(M, nu_r) from ``out``.

    m2c(M, nu) = [[0, -S(a)], [-S(a), -S(b)]] with a = M11 nu1 + M12 nu2, b = M21 nu1 + M22 nu2
    (vehicle.md §1.6 item 3; Fossen 2021 eq. 3.46 / 6.43). With ``use_mask`` each entry
    C[i, j] is multiplied by the stored 0/1 mask (Fossen's zeroed C_A entries, §1.2).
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
    m = _CAM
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


@njit
def rhs_nu(p, eta, nu, n_rpm, dr, ds, vc, beta_c, tau_d, nu_dot):
    """Kinetics: write nu_dot (6,) for the applied actuator values (vehicle.md §1.2, §1.6).

    nu_dot = nu_c_dot + M^-1 [tau_act + tau_hydro(nu_r) - C_RB(nu_r) nu_r - C_A(nu_r) nu_r
                               - D(U_r) nu_r - g(eta) + tau_d]

    Parameters
    ----------
    p : ndarray (NP,)
        Flat parameter vector of a loaded vehicle.
    eta, nu : ndarray (6,)
        Pose [x y z phi theta psi] and body velocity [u v w p q r] (over ground).
    n_rpm, dr, ds : float
        Applied (saturated) propeller speed (rpm), rudder and stern-plane angles (rad).
    vc, beta_c : float
        Current speed (m/s) and direction towards which it flows (rad), §1.6.2.
    tau_d : ndarray (6,)
        Process-noise generalized force (N, N m), held over the step.
    nu_dot : ndarray (6,)
        Output.
    """
    psi = eta[5]
    # current in body axes, vehicle.md §1.1 / §1.6.2 (horizontal only)
    uc = vc * math.cos(beta_c - psi)
    vcb = vc * math.sin(beta_c - psi)
    nr = np.empty(6)
    nr[0] = nu[0] - uc
    nr[1] = nu[1] - vcb
    for i in range(2, 6):
        nr[i] = nu[i]
    ur = nr[0]
    vr = nr[1]
    wr = nr[2]
    Ur = math.sqrt(ur * ur + vr * vr + wr * wr)  # §1.6.1: 3-D relative speed
    U = math.sqrt(nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2])  # over ground (propeller)

    f = np.zeros(6)
    for i in range(6):
        f[i] = tau_d[i]  # process noise d(k) as a generalized force (noise.py)
    forces_actuator(p, n_rpm, dr, ds, ur, vr, wr, U, f)

    # rigid-body and added-mass Coriolis, §1.2 and §1.6.3
    _m2c_times(p, _MRB, nr, False, f)
    _m2c_times(p, _MA, nr, True, f)

    # linear damping D = diag(D_ii exp(-k_i U_r)), §1.2 "Damping"
    for i in range(6):
        d = p[_DL + i]
        if d != 0.0:
            k = p[_DF + i]
            if k != 0.0:
                d = d * math.exp(-k * Ur)
            f[i] -= d * nr[i]

    # quadratic coefficient terms (Prestero §4.8 sums; vehicle.md §3.2)
    for i in range(6):
        acc = 0.0
        for idx in range(21):
            c = p[_QP + i * 21 + idx]
            if c != 0.0:
                j, k = PAIRS[idx]
                acc += c * nr[j] * nr[k]
        for j in range(6):
            c = p[_QA + i * 6 + j]
            if c != 0.0:
                acc += c * nr[j] * abs(nr[j])
        f[i] += acc

    # hull lift and drag (PVS forceLiftDrag), §1.2 and §1.6.1
    hs = p[_LD + 0]
    if hs != 0.0:
        alpha = math.atan2(wr, ur)
        cl = p[_LD + 2] * alpha
        cd = p[_LD + 1] + p[_LD + 3] * cl * cl
        fd = hs * Ur * Ur * cd
        fl = hs * Ur * Ur * cl
        ca = math.cos(alpha)
        sa = math.sin(alpha)
        f[0] += -ca * fd + sa * fl
        f[2] += -sa * fd - ca * fl

    # strip-theory cross-flow drag (PVS crossFlowDrag), §1.2
    cf = p[_CF + 3]
    if cf != 0.0:
        x0 = p[_CF + 0]
        step = p[_CF + 1]
        nint = int(p[_CF + 2])
        r = nr[5]
        yh = 0.0
        nh = 0.0
        x = x0
        for _ in range(nint + 1):  # stations x = -L/2, -L/2 + dx, ... (PVS: xL += dx)
            vx = vr + x * r
            uh = abs(vx) * vx
            yh -= cf * uh
            nh -= cf * x * uh
            x += step
        f[1] += yh
        f[5] += nh

    # restoring forces g(eta), Fossen 2021 eq. 4.6 (PVS gvect), §1.2
    W = p[_RS + 0]
    B = p[_RS + 1]
    sth = math.sin(eta[4])
    cth = math.cos(eta[4])
    sph = math.sin(eta[3])
    cph = math.cos(eta[3])
    xw = p[_RS + 2] * W - p[_RS + 5] * B
    yw = p[_RS + 3] * W - p[_RS + 6] * B
    zw = p[_RS + 4] * W - p[_RS + 7] * B
    f[0] -= (W - B) * sth
    f[1] -= -(W - B) * cth * sph
    f[2] -= -(W - B) * cth * cph
    f[3] -= -yw * cth * cph + zw * cth * sph
    f[4] -= zw * sth + xw * cth * cph
    f[5] -= -xw * cth * sph - yw * sth

    # nu_dot = nu_c_dot + M^-1 f, nu_c_dot = [r v_c, -r u_c, 0, 0, 0, 0] (§1.1)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += p[_MINV + i * 6 + j] * f[j]
        nu_dot[i] = acc
    nu_dot[0] += nu[5] * vcb
    nu_dot[1] -= nu[5] * uc


@njit
def kinematics(eta, nu, eta_dot):
    """eta_dot = [R(eta) nu_1 ; T(eta) nu_2], zyx Euler angles (Fossen 2021 eq. 2.40)."""
    cph = math.cos(eta[3])
    sph = math.sin(eta[3])
    cth = math.cos(eta[4])
    sth = math.sin(eta[4])
    cps = math.cos(eta[5])
    sps = math.sin(eta[5])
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
    """Time derivative of the full state x = [eta (6), nu (6), act (3)] -> xdot (15,).

    ``act`` holds the actuator states in command order [n, delta_r, delta_s]; the forces use
    their saturated values and the lags are first order, act_dot = (cmd - act) / T
    (vehicle.md §1.2 "Actuators" and §1.6.4).
    """
    n_app, dr_app, ds_app = applied_values(p, x)
    rhs_nu(p, x[0:6], x[6:12], n_app, dr_app, ds_app, vc, beta_c, tau_d, xdot[6:12])
    kinematics(x[0:6], x[6:12], xdot[0:6])
    actuator_rates(p, x, cmd, xdot)
