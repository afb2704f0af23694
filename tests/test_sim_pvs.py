"""Two independent routes: auvsid's generic kernel + the Fossen TOML against a direct
transcription of PVS's ``remus100.dynamics`` and ``attitudeEuler`` (PVS commit
c717e073; docs/theory/vehicle-models.md), built here from PVS's primary constants only."""

from __future__ import annotations

import math

import numpy as np

from auvsid.sim import Simulator

RHO, G = 1026.0, 9.81
L, DIAM = 1.6, 0.19


def _S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _m2c(M, nu):
    M = 0.5 * (M + M.T)
    a = M[0:3, 0:3] @ nu[0:3] + M[0:3, 3:6] @ nu[3:6]
    b = M[3:6, 0:3] @ nu[0:3] + M[3:6, 3:6] @ nu[3:6]
    C = np.zeros((6, 6))
    C[0:3, 3:6] = -_S(a)
    C[3:6, 0:3] = -_S(a)
    C[3:6, 3:6] = -_S(b)
    return C


def _Rzyx(phi, th, psi):
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(th), math.sin(th),
                              math.cos(psi), math.sin(psi))
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


def _Tzyx(phi, th):
    sf, cf, ct, st = math.sin(phi), math.cos(phi), math.cos(th), math.sin(th)
    return np.array([[1, sf * st / ct, cf * st / ct], [0, cf, -sf], [0, sf / ct, cf / ct]])


class PVSRemus:
    """PVS's remus100 class, transcribed (vehicles/remus100.py, lib/gnc.py)."""

    def __init__(self, V_c=0.0, beta_c=0.0):
        a, b = L / 2, DIAM / 2
        self.V_c, self.beta_c = V_c, beta_c
        m = 4 / 3 * math.pi * RHO * a * b**2
        Ix, Iy = 2 / 5 * m * b**2, 1 / 5 * m * (a**2 + b**2)
        r_g = np.array([0, 0, 0.02])
        MCG = np.diag([m, m, m, Ix, Iy, Iy])
        H = np.block([[np.eye(3), _S(r_g).T], [np.zeros((3, 3)), np.eye(3)]])
        self.MRB = H.T @ MCG @ H
        e = math.sqrt(1 - (b / a) ** 2)
        al = 2 * (1 - e**2) / e**3 * (0.5 * math.log((1 + e) / (1 - e)) - e)
        be = 1 / e**2 - (1 - e**2) / (2 * e**3) * math.log((1 + e) / (1 - e))
        k1, k2 = al / (2 - al), be / (2 - be)
        kp = e**4 * (be - al) / ((2 - e**2) * (2 * e**2 - (2 - e**2) * (be - al)))
        self.MA = np.diag([m * k1, m * k2, m * k2, 0.3 * Ix, kp * Iy, kp * Iy])
        self.M = self.MRB + self.MA
        self.Minv = np.linalg.inv(self.M)
        self.W = self.B = m * G
        self.zg = 0.02
        w4 = math.sqrt(self.W * 0.02 / self.M[3, 3])
        w5 = math.sqrt(self.W * 0.02 / self.M[4, 4])
        self.Dd = [self.M[0, 0] / 20, self.M[1, 1] / 20, self.M[2, 2] / 20,
                   self.M[3, 3] * 2 * 0.3 * w4, self.M[4, 4] * 2 * 0.8 * w5, self.M[5, 5] / 1]
        self.S = 0.7 * L * DIAM
        self.CD_0 = 0.42 * math.pi * b**2 / self.S
        self.A_fin = 2 * 0.00665
        # Hoerner's curve at B/2T = 0.5 (PVS gnc.Hoerner, linear interpolation)
        self.Cd_2D = 1.2108 + (0.5 - 0.4933) * (1.0836 - 1.2108) / (0.5585 - 0.4933)

    def lift_drag(self, alpha, U_r):
        AR = DIAM**2 / self.S
        CL_alpha = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2))
        CL = CL_alpha * alpha
        CD = self.CD_0 + CL**2 / (math.pi * 0.7 * AR)
        F_drag = 0.5 * RHO * U_r**2 * self.S * CD
        F_lift = 0.5 * RHO * U_r**2 * self.S * CL
        return np.array([-math.cos(alpha) * F_drag + math.sin(alpha) * F_lift, 0,
                         -math.sin(alpha) * F_drag - math.cos(alpha) * F_lift, 0, 0, 0])

    def cross_flow(self, nu_r):
        dx = L / 20
        Yh = Nh = 0.0
        xL = -L / 2
        for _ in range(21):
            Ucf = abs(nu_r[1] + xL * nu_r[5]) * (nu_r[1] + xL * nu_r[5])
            Yh -= 0.5 * RHO * DIAM * self.Cd_2D * Ucf * dx
            Nh -= 0.5 * RHO * DIAM * self.Cd_2D * xL * Ucf * dx
            xL += dx
        return np.array([0, Yh, 0, 0, 0, Nh])

    def dynamics(self, eta, nu, u_actual, u_control, h):
        u_c = self.V_c * math.cos(self.beta_c - eta[5])
        v_c = self.V_c * math.sin(self.beta_c - eta[5])
        Dnu_c = np.array([nu[5] * v_c, -nu[5] * u_c, 0, 0, 0, 0])
        nu_r = nu - np.array([u_c, v_c, 0, 0, 0, 0])
        alpha = math.atan2(nu_r[2], nu_r[0])
        U = math.sqrt(nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2)
        U_r = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        dmax = 15 * math.pi / 180
        delta_r, delta_s, n = u_actual
        if abs(delta_r) >= dmax:
            delta_r = np.sign(delta_r) * dmax
        if abs(delta_s) >= dmax:
            delta_s = np.sign(delta_s) * dmax
        if abs(n) >= 1525:
            n = np.sign(n) * 1525
        D_prop, t_prop, n_rps, Va, Ja_max = 0.14, 0.1, n / 60, 0.944 * U, 0.6632
        KT_0, KQ_0, KT_max, KQ_max = 0.4566, 0.0700, 0.1798, 0.0312
        if n_rps > 0:
            X_prop = RHO * D_prop**4 * (KT_0 * abs(n_rps) * n_rps + (KT_max - KT_0) / Ja_max
                                        * (Va / D_prop) * abs(n_rps))
            K_prop = RHO * D_prop**5 * (KQ_0 * abs(n_rps) * n_rps + (KQ_max - KQ_0) / Ja_max
                                        * (Va / D_prop) * abs(n_rps))
        else:
            X_prop = RHO * D_prop**4 * KT_0 * abs(n_rps) * n_rps
            K_prop = RHO * D_prop**5 * KQ_0 * abs(n_rps) * n_rps
        CA = _m2c(self.MA, nu_r)
        for i, j in ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)):
            CA[i][j] = 0
        C = _m2c(self.MRB, nu_r) + CA
        D = np.diag(self.Dd)
        D[0][0] *= math.exp(-3 * U_r)
        D[1][1] *= math.exp(-3 * U_r)
        sth, cth, sph = math.sin(eta[4]), math.cos(eta[4]), math.sin(eta[3])
        g = np.array([0, 0, 0, self.zg * self.W * cth * sph, self.zg * self.W * sth, 0])
        U_rh = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2)
        U_rv = math.sqrt(nu_r[0] ** 2 + nu_r[2] ** 2)
        X_r = -0.5 * RHO * U_rh**2 * self.A_fin * 0.5 * delta_r**2
        X_s = -0.5 * RHO * U_rv**2 * self.A_fin * 0.7 * delta_s**2
        Y_r = -0.5 * RHO * U_rh**2 * self.A_fin * 0.5 * delta_r
        Z_s = -0.5 * RHO * U_rv**2 * self.A_fin * 0.7 * delta_s
        tau = np.array([(1 - t_prop) * X_prop + X_r + X_s, Y_r, Z_s, K_prop / 10,
                        0.8 * Z_s, -0.8 * Y_r])
        tau_sum = (tau + self.lift_drag(alpha, U_r) + self.cross_flow(nu_r)
                   - (C + D) @ nu_r - g)
        nu = nu + h * (Dnu_c + self.Minv @ tau_sum)
        delta_r += h * (u_control[0] - delta_r) / 0.1
        delta_s += h * (u_control[1] - delta_s) / 0.1
        n += h * (u_control[2] - n) / 1.0
        return nu, np.array([delta_r, delta_s, n])


def pvs_step(veh, eta, nu, ua, c, h):
    """One PVS step with auvsid's command order c = [n, dr, ds]: (eta, nu, ua) at k + 1."""
    nu_new, ua = veh.dynamics(eta, nu, ua, [c[1], c[2], c[0]], h)  # PVS order [dr, ds, n]
    eta = np.concatenate([eta[0:3] + h * _Rzyx(*eta[3:6]) @ nu_new[0:3],
                          eta[3:6] + h * _Tzyx(*eta[3:5]) @ nu_new[3:6]])
    return eta, nu_new, ua


def _pvs_run(veh, cmds, h):
    eta, nu, ua = np.zeros(6), np.zeros(6), np.zeros(3)
    out = np.empty((len(cmds), 12))
    for k, c in enumerate(cmds):
        out[k, :6], out[k, 6:] = eta, nu
        eta, nu, ua = pvs_step(veh, eta, nu, ua, c, h)
    return out


def test_euler_integrator_reproduces_pvs_with_current_and_saturation():
    h, n = 0.02, 3000
    t = np.arange(n) * h
    # 20/20-style zig-zag that saturates the rudder (25 deg > 15 deg) and a stern sine
    rud = np.where(np.sin(2 * np.pi * t / 30) >= 0, 1.0, -1.0) * math.radians(25)
    cmds = np.column_stack([np.full(n, 1525.0), rud, math.radians(5) * np.sin(0.2 * t)])
    ref = _pvs_run(PVSRemus(V_c=0.3, beta_c=1.0), cmds, h)
    log = Simulator("remus100-fossen", dt=h, integrator="euler", current=(0.3, 1.0)).run(cmds)
    got = np.hstack([log.eta, log.nu])
    np.testing.assert_allclose(got[:, 6:], ref[:, 6:], rtol=0, atol=1e-12)  # measured 4e-16
    np.testing.assert_allclose(got[:, :6], ref[:, :6], rtol=0, atol=1e-10)  # ~100 m, 4e-14
    assert np.abs(log.u_applied[:, 1]).max() == math.radians(15)
