"""Exact forward sensitivities of the simulator's discrete state sequence.

:func:`simulate_sensitivity` runs the same steps as :func:`auvsid.sim.integrate.simulate`
(the values are computed by the same kernels, so they are bitwise the simulator's) and, beside
them, the derivative of the *discrete* map the integrator computes along k directions in the
space of (kernel parameters, initial state, constant current):

    S_0 = d sat(x_0),   S_{j+1} = dPhi_h(sat(x_j)) (d sat(x_j) S_j) + dPhi_h/dp dp + ...

where Phi_h is one RK4 (or Euler) step with the command held, and sat the clip of the stored
actuator state to its limits at the start of each step (derivative 1 inside, 0 on a saturated
actuator, or the derivative of the limit itself when a limit is a parameter). Differentiating
the integrator's own stages, rather than integrating the continuous sensitivity equations,
makes S the exact Jacobian of the logged sequence (to rounding), which is what a
Gauss-Newton or Levenberg-Marquardt step on an output-error criterion needs (forward
sensitivity of a discretised ODE: Hairer, Norsett and Wanner, *Solving Ordinary Differential
Equations I*, §I.14 on the variational equation and the derivative of a Runge-Kutta step; the
tangent (forward) mode of the discrete computation, Griewank and Walther 2008, *Evaluating
Derivatives*, 2nd ed., ch. 3).

Method. Each stage evaluates the right-hand side with the term kernels of
:func:`auvsid.sim.dynamics.rhs_nu_w` (inlined, the same expressions in the same order: the
values are bitwise :func:`auvsid.sim.dynamics.deriv_w`'s) and, from the intermediate values
they leave in the scratch memory (the relative velocity nu_r and the generalized force sum
f), the hand-derived local Jacobian of every term: a small dense matrix A = df/dz with
z = [nu_r (6), U, phi, theta, sat(act) (n_act)], and the force Jacobian Fp = df/dp of the
parameter entries that have a direction (dp is stored by its nonzero entries, since a
coefficient's direction is usually nonzero in one lane; the force lanes G_f = Fp dp are
formed once per stage). The state Jacobian of nu_dot is then M^-1 A composed with dz/dx
(scalar work, independent of k, over the nonzeros of M^-1), and the k lanes advance by a few
passes over contiguous lane rows per stage (the nonzero columns of each row of the stage
Jacobian, eight per pass while eight remain, else four: each pass loads and stores its
output row once): every transcendental function and every branch of the model is
evaluated once per stage for all directions. The run is compiled without reference
counting (every array, scratch included, is allocated by the caller), which a profile showed
to take about half the kernel's time when views of the state were counted. Multi-lane dual
numbers through the term kernels were not chosen: they carry k lanes through every
elementary operation of the right-hand side (the cross-flow strips alone are about a hundred
per evaluation), about as many lane operations per direction as one more run of the
simulator costs, where the Jacobian route's lane work is the nonzero entries of
the stage Jacobian. The measurement is ``bench/sensitivity.py``
(``bench/results/sensitivity.json``): the time of these sensitivities against the
forward-difference Jacobian (k + 1 runs of :func:`auvsid.sim.integrate.simulate`) of the
same log, and the time with a single direction, which separates the per-stage Jacobian
(fixed) cost from the per-direction cost; each term's local Jacobian is also timed alone
against the right-hand side's values. The per-direction cost is a small fraction of a
simulator run; the fixed cost, spread over the term Jacobians and the scalar composition
and lane bookkeeping of every stage (no single piece dominates), is several runs, and it
sets the ratio to forward differences at a few tens of directions.

Directions. ``dp`` (len(p), k) is in the space of the flat kernel parameter vector
(:mod:`auvsid.sim.layout`): a direction along a vehicle-file coefficient is the derivative of
the loader, which :func:`parameter_directions` computes (every derived entry, M^-1 included,
moves with it). Entries the kernel reads as integers (counts, offsets, indices, kinds, modes)
and the 0/1 added-mass mask must have zero directions. ``dx0`` (12 + n_act, k) is in the
initial-state space and ``dcurrent`` (2, k) in the (north, east) components (c_N, c_E) of a
constant horizontal current (the kernel's V_c = hypot(c_N, c_E), beta_c = atan2(c_E, c_N));
the current's body components u_c = c_N cos psi + c_E sin psi, v_c = -c_N sin psi +
c_E cos psi are differentiated in that Cartesian form, which is smooth at zero current.
"""

from __future__ import annotations

import math

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError
from auvsid.sim.actuators import actuator_rates, quadratic_reference
from auvsid.sim.dynamics import (
    coriolis_centripetal,
    cross_flow_drag,
    current_in_body,
    forces_actuator,
    hull_lift_drag,
    kinematics,
    kinematics_trig,
    linear_damping,
    quadratic_hydrodynamics,
    restoring_forces,
)
from auvsid.sim.integrate import EULER, RK4
from auvsid.sim.layout import (
    A_H,
    A_HI,
    A_KIND,
    A_LO,
    A_MODE,
    A_PAR,
    A_T,
    A_TERMS,
    KIND_THRUST,
    MAP_QUADRATIC,
    MAP_SHAFT,
    NP,
    Q_U2_PLUS_NORMAL,
    TERM_DRAG,
    TERM_THRUST,
    Ix,
)

__all__ = ["EULER", "RK4", "parameter_directions", "simulate_sensitivity", "structure_mask"]

# columns of the local force Jacobian A = df/dz
_C_U = 6  # over-ground speed U (the shaft maps' advance speed)
_C_PHI = 7
_C_TH = 8
_C_ACT = 9  # applied (saturated) actuator values follow


# --------------------------------------------------------------------------- lane helpers


@njit(inline="always")
def _fp(Fp, i, c, amap, idx):
    """df_i/dp[idx] += c into the force-parameter Jacobian Fp (6, n_rows) of the stage, when
    parameter entry ``idx`` has a direction (``amap[idx]`` its row among the active rows, or
    -1). The lanes G_f = Fp dp of the generalized force are formed once per stage from it."""
    r = amap[idx]
    if r >= 0:
        Fp[i, r] += c


@njit(inline="always")
def _tpar(tix, tdT, tdQ, nt, amap, idx, dT, dQ):
    """Record (row of ``idx``, dT/dp, dQ/dp) of a thrust-map parameter with a direction in
    the scratch (tix, tdT, tdQ) at position nt; returns the new count."""
    r = amap[idx]
    if r >= 0:
        tix[nt] = r
        tdT[nt] = dT
        tdQ[nt] = dQ
        return nt + 1
    return nt


# --------------------------------------------------------------------------- force Jacobian


@njit(inline="always")
def _jac_actuators(p, x, nr, U, A, Fp, amap, gv, tix, tdT, tdQ):
    """Actuator forces (``forces_actuator``): A[:, U], A[:, nu_r], A[:, act] and Fp."""
    n_act = int(p[Ix.N_ACT])
    ur = nr[0]
    vr = nr[1]
    wr = nr[2]
    uu = ur * ur
    for a in range(n_act):
        o = int(p[NP + a])
        t = o + int(p[o + A_TERMS])
        m = int(p[t])
        raw = x[12 + a]
        lo = p[o + A_LO]
        hi = p[o + A_HI]
        # v = sat(raw, lo, hi): dv = d raw inside, d hi / d lo when clipped
        if raw > hi:
            v = hi
            lim = o + A_HI
        elif raw < lo:
            v = lo
            lim = o + A_LO
        else:
            v = raw
            lim = -1
        for i in range(6):
            gv[i] = 0.0  # df_i/dv of this actuator
        if p[o + A_KIND] == KIND_THRUST:
            nt = 0  # thrust-map parameters with a direction: (row, dT/dp, dQ/dp)
            q = o + A_PAR
            mode = p[o + A_MODE]
            th_U = 0.0
            tq_U = 0.0
            if mode == MAP_SHAFT:
                # T = ft (c0 n|n| + c1 V_a |n|) (n > 0), ft c0 n|n| (n <= 0); n = v/60,
                # V_a = fw U; Q the same with c2, c3, fq (actuators.thrust_torque)
                c0 = p[q]
                c1 = p[q + 1]
                c2 = p[q + 2]
                c3 = p[q + 3]
                ft = p[q + 4]
                fq = p[q + 5]
                fw = p[q + 6]
                n = v / 60.0
                an = abs(n)
                va = fw * U
                if n > 0.0:
                    t0 = c0 * an * n + c1 * va * an
                    q0 = c2 * an * n + c3 * va * an
                    dt_n = 2.0 * c0 * an + c1 * va  # d(n|n|)/dn = 2|n|, d(V_a|n|)/dn = V_a
                    dq_n = 2.0 * c2 * an + c3 * va
                    th_U = ft * c1 * an * fw  # dT/dU = ft c1 |n| fw
                    tq_U = fq * c3 * an * fw
                    nt = _tpar(tix, tdT, tdQ, nt, amap, q + 1, ft * va * an, 0.0)  # dT/dc1
                    nt = _tpar(tix, tdT, tdQ, nt, amap, q + 3, 0.0, fq * va * an)  # dQ/dc3
                    nt = _tpar(tix, tdT, tdQ, nt, amap, q + 6, ft * c1 * an * U,
                               fq * c3 * an * U)  # dT/dfw, dQ/dfw
                else:
                    t0 = c0 * an * n
                    q0 = c2 * an * n
                    dt_n = 2.0 * c0 * an
                    dq_n = 2.0 * c2 * an
                thrust = ft * t0
                torque = fq * q0
                th_v = ft * dt_n / 60.0
                tq_v = fq * dq_n / 60.0
                nt = _tpar(tix, tdT, tdQ, nt, amap, q, ft * an * n, 0.0)  # dT/dc0 = ft n|n|
                nt = _tpar(tix, tdT, tdQ, nt, amap, q + 2, 0.0, fq * an * n)  # dQ/dc2
                nt = _tpar(tix, tdT, tdQ, nt, amap, q + 4, t0, 0.0)  # dT/dft
                nt = _tpar(tix, tdT, tdQ, nt, amap, q + 5, 0.0, q0)  # dQ/dfq
            elif mode == MAP_QUADRATIC:
                # T = k m|m|, k = k_fwd (m >= 0) or k_rev; m = v - neutral, or with a dead
                # zone 0 inside it and m = v - hi above, v - lo below (Tao & Kokotovic 1994);
                # Q = ratio T (actuators._other_map): dQ = ratio dT + T dratio
                ratio = p[q + 4]
                if p[q + 2] <= v <= p[q + 3]:
                    thrust = 0.0
                    th_v = 0.0
                else:
                    ref = quadratic_reference(p, o, v)  # dm/dp[ref] = -1
                    mm = v - p[ref]
                    kq = q if mm >= 0.0 else q + 1
                    kk = p[kq]
                    thrust = kk * mm * abs(mm)
                    th_v = 2.0 * kk * abs(mm)  # d(m|m|)/dm = 2|m|
                    dk = mm * abs(mm)  # dT/dk
                    nt = _tpar(tix, tdT, tdQ, nt, amap, kq, dk, ratio * dk)
                    nt = _tpar(tix, tdT, tdQ, nt, amap, ref, -th_v,
                               -ratio * th_v)  # dT/d(neutral or the dead zone's edge)
                torque = ratio * thrust
                tq_v = ratio * th_v
                nt = _tpar(tix, tdT, tdQ, nt, amap, q + 4, 0.0, thrust)
            else:
                # table: T = numpy.interp(v, command, thrust) (actuators.table_thrust),
                # Q = ratio T
                ratio = p[q]
                tb = q + 1
                mt = int(p[tb])
                xp = tb + 1
                fp = tb + 1 + mt
                sl = tb + 1 + 2 * mt
                if v < p[xp]:
                    thrust = p[fp]
                    th_v = 0.0
                    nt = _tpar(tix, tdT, tdQ, nt, amap, fp, 1.0, ratio)
                elif v >= p[xp + mt - 1]:
                    thrust = p[fp + mt - 1]
                    th_v = 0.0
                    nt = _tpar(tix, tdT, tdQ, nt, amap, fp + mt - 1, 1.0, ratio)
                else:
                    j = 0
                    while p[xp + j + 1] <= v:
                        j += 1
                    # T = s_j (v - c_j) + T_j (at a knot v = c_j: T_j, the right slope)
                    dv_ = v - p[xp + j]
                    thrust = p[sl + j] * dv_ + p[fp + j]
                    th_v = p[sl + j]
                    nt = _tpar(tix, tdT, tdQ, nt, amap, sl + j, dv_, ratio * dv_)  # dT/ds_j
                    nt = _tpar(tix, tdT, tdQ, nt, amap, xp + j, -p[sl + j],
                               -ratio * p[sl + j])  # dT/dc_j
                    nt = _tpar(tix, tdT, tdQ, nt, amap, fp + j, 1.0, ratio)  # dT/dT_j
                torque = ratio * thrust
                tq_v = ratio * th_v
                nt = _tpar(tix, tdT, tdQ, nt, amap, q, 0.0, thrust)
            for j in range(m):
                e = t + 1 + 3 * j
                i = int(p[e + 1])
                c = p[e + 2]
                if p[e] == TERM_THRUST:  # f_i += T c
                    gv[i] += c * th_v
                    A[i, _C_U] += c * th_U
                    _fp(Fp, i, thrust, amap, e + 2)
                    for s_ in range(nt):
                        Fp[i, tix[s_]] += c * tdT[s_]
                else:  # f_i += Q c
                    gv[i] += c * tq_v
                    A[i, _C_U] += c * tq_U
                    _fp(Fp, i, torque, amap, e + 2)
                    for s_ in range(nt):
                        Fp[i, tix[s_]] += c * tdQ[s_]
        else:
            # fin: q = u_r^2 (+ (n_y v_r)^2 + (n_z w_r)^2); f_i += c q d (lift), c q d^2 (drag)
            q_ur = 2.0 * ur
            q_vr = 0.0
            q_wr = 0.0
            q_ny = 0.0
            q_nz = 0.0
            if p[o + A_MODE] == Q_U2_PLUS_NORMAL:
                ny = p[o + A_H + 1]
                nz = p[o + A_H + 2]
                sy = ny * vr
                sz = nz * wr
                qd = uu + (sy * sy + sz * sz)
                q_vr = 2.0 * sy * ny  # d(n_y v_r)^2/dv_r
                q_wr = 2.0 * sz * nz
                q_ny = 2.0 * sy * vr  # d(n_y v_r)^2/dn_y
                q_nz = 2.0 * sz * wr
            else:
                qd = uu
            for j in range(m):
                e = t + 1 + 3 * j
                i = int(p[e + 1])
                c = p[e + 2]
                if p[e] == TERM_DRAG:
                    f_q = c * v * v  # d(c q d^2)/dq
                    gv[i] += 2.0 * c * qd * v  # d(c q d^2)/dd
                    _fp(Fp, i, qd * v * v, amap, e + 2)  # d/dc
                else:
                    f_q = c * v  # d(c q d)/dq
                    gv[i] += c * qd  # d(c q d)/dd
                    _fp(Fp, i, qd * v, amap, e + 2)
                A[i, 0] += f_q * q_ur
                A[i, 1] += f_q * q_vr
                A[i, 2] += f_q * q_wr
                if q_ny != 0.0:
                    _fp(Fp, i, f_q * q_ny, amap, o + A_H + 1)
                if q_nz != 0.0:
                    _fp(Fp, i, f_q * q_nz, amap, o + A_H + 2)
        if lim < 0:
            for i in range(6):
                A[i, _C_ACT + a] += gv[i]
        else:  # clipped: the applied value moves with its limit only
            for i in range(6):
                _fp(Fp, i, gv[i], amap, lim)


@njit(inline="always")
def _jac_m2c(p, off, nr, use_mask, elist, A, Fp, P):
    """C(nu_r) nu_r of the Kirchhoff form (``dynamics._m2c_times``, Fossen 2021 eqs. 3.46
    and 6.43), subtracted from f: A[:, nu_r] -= dE/dnu_r, lanes of the matrix entries.

    E = C nu_r is bilinear in (a, b) = (M[0:3] nu_r, M[3:6] nu_r) and nu_r, so
    dE/dnu_r = dE/dnu_r|_(a, b) + dE/d(a, b) M; ``elist`` (n, 3): the entries (r, j, row of
    the direction) of this M that have a direction (their force columns are added, with the
    scratch P (6, 6)).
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
    if use_mask:
        mk = Ix.CA_MASK
        c4 = p[mk + 4]
        c5 = p[mk + 5]
        c9 = p[mk + 9]
        c11 = p[mk + 11]
        c15 = p[mk + 15]
        c16 = p[mk + 16]
        c19 = p[mk + 19]
        c20 = p[mk + 20]
        c22 = p[mk + 22]
        c23 = p[mk + 23]
        c24 = p[mk + 24]
        c26 = p[mk + 26]
        c27 = p[mk + 27]
        c29 = p[mk + 29]
        c30 = p[mk + 30]
        c31 = p[mk + 31]
        c33 = p[mk + 33]
        c34 = p[mk + 34]
    else:
        c4 = c5 = c9 = c11 = c15 = c16 = c19 = c20 = c22 = c23 = 1.0
        c24 = c26 = c27 = c29 = c30 = c31 = c33 = c34 = 1.0
    n0 = nr[0]
    n1 = nr[1]
    n2 = nr[2]
    n3 = nr[3]
    n4 = nr[4]
    n5 = nr[5]
    # dE/d(a, b), the nonzero entries e{row}{col} (col 0-2: a, 3-5: b) of
    # E0 = c4 a2 n4 - c5 a1 n5             E1 = -c9 a2 n3 + c11 a0 n5
    # E2 = c15 a1 n3 - c16 a0 n4           E3 = c19 a2 n1 - c20 a1 n2 + c22 b2 n4 - c23 b1 n5
    # E4 = -c24 a2 n0 + c26 a0 n2 - c27 b2 n3 + c29 b0 n5
    # E5 = c30 a1 n0 - c31 a0 n1 + c33 b1 n3 - c34 b0 n4
    e02 = c4 * n4
    e01 = -c5 * n5
    e12 = -c9 * n3
    e10 = c11 * n5
    e21 = c15 * n3
    e20 = -c16 * n4
    e32 = c19 * n1
    e31 = -c20 * n2
    e35 = c22 * n4
    e34 = -c23 * n5
    e42 = -c24 * n0
    e40 = c26 * n2
    e45 = -c27 * n3
    e43 = c29 * n5
    e51 = c30 * n0
    e50 = -c31 * n1
    e54 = c33 * n3
    e53 = -c34 * n4
    # f -= E: df/dnu_r = -(dE/dnu_r explicit + dE/d(a, b) M)
    for j in range(6):
        m0 = p[off + j]
        m1 = p[off + 6 + j]
        m2 = p[off + 12 + j]
        m3 = p[off + 18 + j]
        m4 = p[off + 24 + j]
        m5 = p[off + 30 + j]
        A[0, j] -= e02 * m2 + e01 * m1
        A[1, j] -= e12 * m2 + e10 * m0
        A[2, j] -= e21 * m1 + e20 * m0
        A[3, j] -= e32 * m2 + e31 * m1 + e35 * m5 + e34 * m4
        A[4, j] -= e42 * m2 + e40 * m0 + e45 * m5 + e43 * m3
        A[5, j] -= e51 * m1 + e50 * m0 + e54 * m4 + e53 * m3
    # the explicit dependence on nu_r (E_i's factors n_j)
    A[0, 4] -= c4 * a2
    A[0, 5] -= -c5 * a1
    A[1, 3] -= -c9 * a2
    A[1, 5] -= c11 * a0
    A[2, 3] -= c15 * a1
    A[2, 4] -= -c16 * a0
    A[3, 1] -= c19 * a2
    A[3, 2] -= -c20 * a1
    A[3, 4] -= c22 * b2
    A[3, 5] -= -c23 * b1
    A[4, 0] -= -c24 * a2
    A[4, 2] -= c26 * a0
    A[4, 3] -= -c27 * b2
    A[4, 5] -= c29 * b0
    A[5, 0] -= c30 * a1
    A[5, 1] -= -c31 * a0
    A[5, 3] -= c33 * b1
    A[5, 4] -= -c34 * b0
    if elist.shape[0] == 0:
        return
    # df/dM[r, j] = -dE/d(a, b)[:, r] nu_r[j]: the columns of dE/d(a, b) into P (6, 6)
    for i in range(6):
        for r in range(6):
            P[i, r] = 0.0
    P[0, 2] = e02
    P[0, 1] = e01
    P[1, 2] = e12
    P[1, 0] = e10
    P[2, 1] = e21
    P[2, 0] = e20
    P[3, 2] = e32
    P[3, 1] = e31
    P[3, 5] = e35
    P[3, 4] = e34
    P[4, 2] = e42
    P[4, 0] = e40
    P[4, 5] = e45
    P[4, 3] = e43
    P[5, 1] = e51
    P[5, 0] = e50
    P[5, 4] = e54
    P[5, 3] = e53
    for q in range(elist.shape[0]):
        r = elist[q, 0]
        j = elist[q, 1]
        rr = elist[q, 2]
        for i in range(6):
            Fp[i, rr] -= P[i, r] * nr[j]


@njit(inline="always")
def _jac_hydro(p, nr, Ur, A, Fp, amap, gUr):
    """Linear damping, quadratic terms, hull lift/drag and cross-flow drag (the kernels of
    :mod:`auvsid.sim.dynamics`): A[:, nu_r], df/dU_r into ``gUr`` (6,), lanes G."""
    # linear damping f_i -= D_i exp(-k_i U_r) nu_r,i
    for i in range(6):
        d = p[Ix.D_LIN + i]
        kf = p[Ix.D_FADE + i]
        ri_d = amap[Ix.D_LIN + i]
        if d != 0.0 or ri_d >= 0:
            ex = math.exp(-kf * Ur) if kf != 0.0 else 1.0
            dd = d * ex
            A[i, i] -= dd  # df_i/dnu_r,i = -D_i e^{-k U_r}
            gUr[i] += kf * dd * nr[i]  # df_i/dU_r = k D_i e^{-k U_r} nu_r,i
            _fp(Fp, i, -ex * nr[i], amap, Ix.D_LIN + i)  # df_i/dD_i
            _fp(Fp, i, Ur * dd * nr[i], amap, Ix.D_FADE + i)  # df_i/dk_i
    # quadratic f_i += F nu_a nu_b, F nu_a |nu_a| (Prestero 2001, §4.8)
    o = int(p[Ix.Q_LIST])
    e = o + 6
    for i in range(6):
        for _ in range(int(p[o + i])):
            j = int(p[e + 1])
            c = p[e + 3]
            if p[e] == 0.0:
                b = int(p[e + 2])
                A[i, j] += c * nr[b]  # d(F nu_j nu_b)/dnu_j
                A[i, b] += c * nr[j]  # ... /dnu_b (j == b: 2 F nu_j)
                _fp(Fp, i, nr[j] * nr[b], amap, e + 3)
            else:
                A[i, j] += 2.0 * c * abs(nr[j])  # d(F nu|nu|)/dnu = 2 F |nu|
                _fp(Fp, i, nr[j] * abs(nr[j]), amap, e + 3)
            e += 4
    # hull lift and drag (Beard and McLain 2012): alpha = atan2(w_r, u_r), C_L = C_La alpha,
    # C_D = C_D0 + K C_L^2, F_D = hs U_r^2 C_D, F_L = hs U_r^2 C_L,
    # f_0 += -cos(a) F_D + sin(a) F_L, f_2 += -sin(a) F_D - cos(a) F_L
    hs = p[Ix.LIFT_HALF_RHO_S]
    if hs != 0.0 or amap[Ix.LIFT_HALF_RHO_S] >= 0:
        ur = nr[0]
        wr = nr[2]
        alpha = math.atan2(wr, ur)
        cla = p[Ix.LIFT_CL_ALPHA]
        kin = p[Ix.LIFT_K_INDUCED]
        cl = cla * alpha
        cd = p[Ix.LIFT_CD0] + kin * cl * cl
        q2 = Ur * Ur
        fd = hs * q2 * cd
        fl = hs * q2 * cl
        ca = math.cos(alpha)
        sa = math.sin(alpha)
        fd_a = hs * q2 * 2.0 * kin * cl * cla  # dF_D/dalpha
        fl_a = hs * q2 * cla  # dF_L/dalpha
        f0_a = sa * fd - ca * fd_a + ca * fl + sa * fl_a
        f2_a = -ca * fd - sa * fd_a + sa * fl - ca * fl_a
        r2 = ur * ur + wr * wr
        if r2 > 0.0:  # dalpha/du_r = -w_r / r2, dalpha/dw_r = u_r / r2
            A[0, 0] += f0_a * (-wr / r2)
            A[0, 2] += f0_a * (ur / r2)
            A[2, 0] += f2_a * (-wr / r2)
            A[2, 2] += f2_a * (ur / r2)
        # dF_D/dU_r = 2 hs U_r C_D, dF_L/dU_r = 2 hs U_r C_L
        fd_u = 2.0 * hs * Ur * cd
        fl_u = 2.0 * hs * Ur * cl
        gUr[0] += -ca * fd_u + sa * fl_u
        gUr[2] += -sa * fd_u - ca * fl_u
        # parameters: hs (F_D/hs, F_L/hs), C_D0 (hs U^2), K (hs U^2 C_L^2), C_La (alpha)
        _fp(Fp, 0, -ca * q2 * cd + sa * q2 * cl, amap, Ix.LIFT_HALF_RHO_S)
        _fp(Fp, 2, -sa * q2 * cd - ca * q2 * cl, amap, Ix.LIFT_HALF_RHO_S)
        _fp(Fp, 0, -ca * hs * q2, amap, Ix.LIFT_CD0)
        _fp(Fp, 2, -sa * hs * q2, amap, Ix.LIFT_CD0)
        _fp(Fp, 0, -ca * hs * q2 * cl * cl, amap, Ix.LIFT_K_INDUCED)
        _fp(Fp, 2, -sa * hs * q2 * cl * cl, amap, Ix.LIFT_K_INDUCED)
        fd_c = hs * q2 * 2.0 * kin * cl * alpha  # dF_D/dC_La
        fl_c = hs * q2 * alpha  # dF_L/dC_La
        _fp(Fp, 0, -ca * fd_c + sa * fl_c, amap, Ix.LIFT_CL_ALPHA)
        _fp(Fp, 2, -sa * fd_c - ca * fl_c, amap, Ix.LIFT_CL_ALPHA)
    # cross-flow (strip theory): Y = -c sum (v_r + x r)|v_r + x r|, N = -c sum x (...)|...|,
    # x_i = x_0 + i dx
    cf = p[Ix.CF_COEF]
    if cf != 0.0 or amap[Ix.CF_COEF] >= 0:
        x0 = p[Ix.CF_X0]
        step = p[Ix.CF_DX]
        nint = int(p[Ix.CF_N])
        vr = nr[1]
        r = nr[5]
        s1 = 0.0  # sum 2|vx|
        sx = 0.0  # sum 2|vx| x
        sxx = 0.0  # sum 2|vx| x^2
        u0 = 0.0  # sum |vx| vx
        ux = 0.0  # sum x |vx| vx
        x = x0
        for _ in range(nint + 1):
            vx = vr + x * r
            g = 2.0 * abs(vx)  # d(|vx| vx)/dvx
            uh = abs(vx) * vx
            s1 += g
            sx += g * x
            sxx += g * x * x
            u0 += uh
            ux += x * uh
            x += step
        if amap[Ix.CF_DX] >= 0:  # the station weights i of dx_i/ddx = i
            si = 0.0  # sum i 2|vx|
            sxi = 0.0  # sum i x 2|vx|
            ui = 0.0  # sum i |vx| vx
            x = x0
            for s in range(nint + 1):
                vx = vr + x * r
                si += s * 2.0 * abs(vx)
                sxi += s * 2.0 * abs(vx) * x
                ui += s * abs(vx) * vx
                x += step
            _fp(Fp, 1, -cf * r * si, amap, Ix.CF_DX)
            _fp(Fp, 5, -cf * (ui + r * sxi), amap, Ix.CF_DX)
        A[1, 1] -= cf * s1
        A[1, 5] -= cf * sx
        A[5, 1] -= cf * sx
        A[5, 5] -= cf * sxx
        _fp(Fp, 1, -u0, amap, Ix.CF_COEF)
        _fp(Fp, 5, -ux, amap, Ix.CF_COEF)
        _fp(Fp, 1, -cf * r * s1, amap, Ix.CF_X0)  # dvx_i/dx_0 = r
        _fp(Fp, 5, -cf * (u0 + r * sx), amap, Ix.CF_X0)


@njit(inline="always")
def _jac_restoring(p, sph, cph, sth, cth, A, Fp, amap):
    """g(eta) (Fossen 2021 eq. 4.6), subtracted from f: A[:, phi], A[:, theta], lanes of
    W, B and the centres."""
    W = p[Ix.W]
    B = p[Ix.B]
    wb = W - B
    xw = p[Ix.X_G] * W - p[Ix.X_B] * B
    yw = p[Ix.Y_G] * W - p[Ix.Y_B] * B
    zw = p[Ix.Z_G] * W - p[Ix.Z_B] * B
    # f = [-wb sth, wb cth sph, wb cth cph, yw cth cph - zw cth sph,
    #      -zw sth - xw cth cph, xw cth sph + yw sth]
    A[1, _C_PHI] += wb * cth * cph
    A[2, _C_PHI] += -wb * cth * sph
    A[3, _C_PHI] += -yw * cth * sph - zw * cth * cph
    A[4, _C_PHI] += xw * cth * sph
    A[5, _C_PHI] += xw * cth * cph
    A[0, _C_TH] += -wb * cth
    A[1, _C_TH] += -wb * sth * sph
    A[2, _C_TH] += -wb * sth * cph
    A[3, _C_TH] += -yw * sth * cph + zw * sth * sph
    A[4, _C_TH] += -zw * cth + xw * sth * cph
    A[5, _C_TH] += -xw * sth * sph + yw * cth
    # df/d(wb, xw, yw, zw) times their derivatives in W, B and the centres
    for ent in range(8):
        idx = Ix.W + ent
        r = amap[idx]
        if r < 0:
            continue
        if ent == 0:  # W: wb' = 1, xw' = x_g, yw' = y_g, zw' = z_g
            dwb, dxw, dyw, dzw = 1.0, p[Ix.X_G], p[Ix.Y_G], p[Ix.Z_G]
        elif ent == 1:  # B
            dwb, dxw, dyw, dzw = -1.0, -p[Ix.X_B], -p[Ix.Y_B], -p[Ix.Z_B]
        elif ent == 2:
            dwb, dxw, dyw, dzw = 0.0, W, 0.0, 0.0
        elif ent == 3:
            dwb, dxw, dyw, dzw = 0.0, 0.0, W, 0.0
        elif ent == 4:
            dwb, dxw, dyw, dzw = 0.0, 0.0, 0.0, W
        elif ent == 5:
            dwb, dxw, dyw, dzw = 0.0, -B, 0.0, 0.0
        elif ent == 6:
            dwb, dxw, dyw, dzw = 0.0, 0.0, -B, 0.0
        else:
            dwb, dxw, dyw, dzw = 0.0, 0.0, 0.0, -B
        _fp(Fp, 0, -dwb * sth, amap, idx)
        _fp(Fp, 1, dwb * cth * sph, amap, idx)
        _fp(Fp, 2, dwb * cth * cph, amap, idx)
        _fp(Fp, 3, dyw * cth * cph - dzw * cth * sph, amap, idx)
        _fp(Fp, 4, -dzw * sth - dxw * cth * cph, amap, idx)
        _fp(Fp, 5, dxw * cth * sph + dyw * sth, amap, idx)


@njit(inline="always")
def _kin_jacobian(sph, cph, sth, cth, sps, cps, x, K):
    """d eta_dot / d[phi, theta, psi, nu (6)] into K (6, 9) (Fossen 2021 eq. 2.40, zyx), from
    the sines and cosines of the Euler angles and the velocities nu = x[6:12]."""
    u = x[6]
    v = x[7]
    w = x[8]
    # R(Theta) entries and their angle derivatives
    r00 = cps * cth
    r01 = -sps * cph + cps * sth * sph
    r02 = sps * sph + cps * cph * sth
    r10 = sps * cth
    r11 = cps * cph + sph * sth * sps
    r12 = -cps * sph + sth * sps * cph
    r20 = -sth
    r21 = cth * sph
    r22 = cth * cph
    # d/dphi
    K[0, 0] = (sps * sph + cps * sth * cph) * v + (sps * cph - cps * sph * sth) * w
    K[1, 0] = (-cps * sph + cph * sth * sps) * v + (-cps * cph - sth * sps * sph) * w
    K[2, 0] = cth * cph * v - cth * sph * w
    # d/dtheta
    K[0, 1] = -cps * sth * u + cps * cth * sph * v + cps * cph * cth * w
    K[1, 1] = -sps * sth * u + sph * cth * sps * v + cth * sps * cph * w
    K[2, 1] = -cth * u - sth * sph * v - sth * cph * w
    # d/dpsi: row 0 of dR/dpsi is -row 1 of R, row 1 is row 0
    K[0, 2] = -(r10 * u + r11 * v + r12 * w)
    K[1, 2] = r00 * u + r01 * v + r02 * w
    K[2, 2] = 0.0
    K[0, 3] = r00
    K[0, 4] = r01
    K[0, 5] = r02
    K[1, 3] = r10
    K[1, 4] = r11
    K[1, 5] = r12
    K[2, 3] = r20
    K[2, 4] = r21
    K[2, 5] = r22
    for i in range(3):
        for j in range(6, 9):
            K[i, j] = 0.0
    # T(Theta): phi_dot = p + sph tth q + cph tth r, theta_dot = cph q - sph r,
    # psi_dot = (sph q + cph r) / cth
    q = x[10]
    r = x[11]
    tth = sth / cth
    K[3, 0] = cph * tth * q - sph * tth * r
    K[3, 1] = (sph * q + cph * r) / (cth * cth)
    K[4, 0] = -sph * q - cph * r
    K[4, 1] = 0.0
    K[5, 0] = (cph * q - sph * r) / cth
    K[5, 1] = (sph * q + cph * r) * sth / (cth * cth)
    for i in range(3, 6):
        K[i, 2] = 0.0
        for j in range(3, 6):
            K[i, j] = 0.0
    K[3, 6] = 1.0
    K[3, 7] = sph * tth
    K[3, 8] = cph * tth
    K[4, 6] = 0.0
    K[4, 7] = cph
    K[4, 8] = -sph
    K[5, 6] = 0.0
    K[5, 7] = sph / cth
    K[5, 8] = cph / cth


@njit(inline="always")
def _row_lanes(dx, rc, rw, n, out):
    """out (k,) = sum_t rw[t] dx[rc[t]] over the contiguous lanes, for the n terms (source
    row rc[t], coefficient rw[t]; n a multiple of four) of one row of the stage Jacobian:
    eight source rows per pass over the lanes while eight remain, then four. Each pass loads
    and stores ``out`` once, so fewer, wider passes cost less per direction."""
    nl = out.shape[0]
    g = 0
    while g < n:
        ca = rc[g]
        cb = rc[g + 1]
        cc = rc[g + 2]
        cd = rc[g + 3]
        ja = rw[g]
        jb = rw[g + 1]
        jc = rw[g + 2]
        jd = rw[g + 3]
        if n - g >= 8:
            ce = rc[g + 4]
            cf = rc[g + 5]
            cg = rc[g + 6]
            ch = rc[g + 7]
            je = rw[g + 4]
            jf = rw[g + 5]
            jg = rw[g + 6]
            jh = rw[g + 7]
            if g == 0:
                for l in range(nl):
                    out[l] = ((ja * dx[ca, l] + jb * dx[cb, l]) + (jc * dx[cc, l] + jd * dx[cd, l])
                              + ((je * dx[ce, l] + jf * dx[cf, l])
                                 + (jg * dx[cg, l] + jh * dx[ch, l])))
            else:
                for l in range(nl):
                    out[l] += ((ja * dx[ca, l] + jb * dx[cb, l]) + (jc * dx[cc, l] + jd * dx[cd, l])
                               + ((je * dx[ce, l] + jf * dx[cf, l])
                                  + (jg * dx[cg, l] + jh * dx[ch, l])))
            g += 8
        else:
            if g == 0:
                for l in range(nl):
                    out[l] = (ja * dx[ca, l] + jb * dx[cb, l]) + (jc * dx[cc, l] + jd * dx[cd, l])
            else:
                for l in range(nl):
                    out[l] += ((ja * dx[ca, l] + jb * dx[cb, l])
                               + (jc * dx[cc, l] + jd * dx[cd, l]))
            g += 4


@njit(inline="always")
def _kin_lanes(K, dx, out):
    """out[0:6] (6, k) = K [d phi, d theta, d psi, d nu] for the lanes dx (nx, k)."""
    nl = out.shape[1]
    for i in range(3):
        k0 = K[i, 0]
        k1 = K[i, 1]
        k2 = K[i, 2]
        k3 = K[i, 3]
        k4 = K[i, 4]
        k5 = K[i, 5]
        for l in range(nl):
            out[i, l] = (k0 * dx[3, l] + k1 * dx[4, l] + k2 * dx[5, l]
                         + k3 * dx[6, l] + k4 * dx[7, l] + k5 * dx[8, l])
    for i in range(3, 6):
        k0 = K[i, 0]
        k1 = K[i, 1]
        k6 = K[i, 6]
        k7 = K[i, 7]
        k8 = K[i, 8]
        for l in range(nl):
            out[i, l] = (k0 * dx[3, l] + k1 * dx[4, l]
                         + k6 * dx[9, l] + k7 * dx[10, l] + k8 * dx[11, l])


# --------------------------------------------------------------------------- one stage


@njit(inline="always")
def _deriv_values(p, x, cmd, vc, bc, td, xdot, work, sph, cph, sth, cth, sps, cps):
    """xdot = f(x), bitwise :func:`auvsid.sim.dynamics.deriv_w`: the body of
    :func:`auvsid.sim.dynamics.rhs_nu_w` with the same term kernels (inlined), expressions
    and order, then :func:`auvsid.sim.dynamics.kinematics`'s expressions on the sines and
    cosines of the Euler angles (computed once per stage for the values and the Jacobian)
    and the actuator lags. Inlined here, in a kernel compiled without reference counting,
    its views of ``x`` and ``work`` cost nothing (the called ``deriv_w`` spent about a quarter
    of its time counting references of its views)."""
    uc, vcb = current_in_body(vc, bc, x[5])
    nr = work[0:6]
    nr[0] = x[6] - uc
    nr[1] = x[7] - vcb
    for i in range(2, 6):
        nr[i] = x[6 + i]
    ur = nr[0]
    vr = nr[1]
    wr = nr[2]
    Ur = math.sqrt(ur * ur + vr * vr + wr * wr)  # 3-D relative speed
    U = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8])  # over ground (propeller)
    f = work[6:12]
    for i in range(6):
        f[i] = td[i]
    forces_actuator(p, x[12:], ur, vr, wr, U, f, work[12:18])
    coriolis_centripetal(p, nr, f)
    linear_damping(p, nr, Ur, f)
    quadratic_hydrodynamics(p, nr, f)
    hull_lift_drag(p, ur, wr, Ur, f)
    cross_flow_drag(p, vr, nr[5], f)
    restoring_forces(p, x[3], x[4], f)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += p[Ix.MINV + i * 6 + j] * f[j]
        xdot[6 + i] = acc
    xdot[6] += x[11] * vcb
    xdot[7] -= x[11] * uc
    kinematics_trig(sph, cph, sth, cth, sps, cps, x[6:12], xdot)  # Fossen 2021 eq. 2.40
    actuator_rates(p, x, cmd, xdot)
    return uc, vcb, Ur, U


@njit(inline="always")
def _stage(p, x, dx, cmd, vc, bc, dcur, clanes, hascur, td, csr, xdot, D, scr):
    """Right-hand side xdot = f(x) (bitwise :func:`auvsid.sim.dynamics.deriv_w`, which
    computes it) and its derivative D (nx, k) = f_x dx + f_p dp + f_c dcurrent for the
    lanes dx (nx, k).

    The scalar part (independent of k): the local force Jacobian A = df/dz, the force
    Jacobian of the parameters with a direction Fp = df/dp (6, n_rows), the state Jacobian
    Jn = M^-1 df/dx of nu_dot and the kinematics' K. The lane part: one pass per output row
    over the contiguous lanes, nu_dot's rows from the nonzero columns of Jn four at a time,
    plus M^-1 G_f on the lanes that move a force parameter or the current (G_f = Fp dp +
    df/dc dcurrent, accumulated from the nonzero entries of dp). Compiled without fast-math:
    the values must stay bitwise the simulator's, and the compiler could otherwise fuse the
    inlined arithmetic of ``deriv_w``'s callers differently.

    ``csr`` = (amap, ptr, lane, val, frows, glanes, erb, ema, eminv, mnz, mcnt): the
    directions' compressed rows, the entries (r, j, row) of M_RB, M_A and M^-1 with a
    direction and the nonzero columns of each row of M^-1 (:func:`simulate_sensitivity`);
    ``scr`` the scratch arrays (work, A, Jn, P, K, gv, gUr, Fp, tix, tdT, tdQ, rc, rw). The
    lane array dx has six rows more than the state, the scratch of G_f."""
    amap, ptr, lane, val, frows, glanes, erb, ema, eminv, mnz, mcnt = csr
    work, A, Jn, P, K, gv, gUr, Fp, tix, tdT, tdQ, rc, rw = scr
    nx = x.shape[0]
    na = nx - 12
    nl = dx.shape[1]
    sph = math.sin(x[3])
    cph = math.cos(x[3])
    sth = math.sin(x[4])
    cth = math.cos(x[4])
    sps = math.sin(x[5])
    cps = math.cos(x[5])
    uc, vcb, Ur, U = _deriv_values(p, x, cmd, vc, bc, td, xdot, work, sph, cph, sth, cth, sps,
                                   cps)
    # work[0:6] is the relative velocity nu_r and work[6:12] the generalized force sum f
    # (before M^-1) as the kernel computed them; ``work`` is passed as nu_r (indices 0-5)
    ur = work[0]
    vr = work[1]
    wr = work[2]
    nf = frows.shape[0]
    for i in range(6):
        gUr[i] = 0.0
        for c in range(A.shape[1]):
            A[i, c] = 0.0
        for q in range(nf):
            Fp[i, frows[q]] = 0.0
    # ---- df/dz and df/dp, term by term (rhs_nu_w's order)
    _jac_actuators(p, x, work, U, A, Fp, amap, gv, tix, tdT, tdQ)
    _jac_m2c(p, Ix.MRB, work, False, erb, A, Fp, P)
    _jac_m2c(p, Ix.MA, work, True, ema, A, Fp, P)
    _jac_hydro(p, work, Ur, A, Fp, amap, gUr)
    _jac_restoring(p, sph, cph, sth, cth, A, Fp, amap)
    if Ur > 0.0:  # dU_r/dnu_r,j = nu_r,j / U_r
        for i in range(6):
            g = gUr[i]
            if g != 0.0:
                A[i, 0] += g * ur / Ur
                A[i, 1] += g * vr / Ur
                A[i, 2] += g * wr / Ur
    # ---- force lanes G_f (6, k) on the lanes ``glanes``: Fp dp (the nonzero entries of the
    # force rows of dp) + df/dc dcurrent. The current: nu_r = nu - [u_c, v_c, 0...],
    # u_c = c_N cos psi + c_E sin psi, v_c = -c_N sin psi + c_E cos psi, so
    # df/dc_N = -A[:, 0] cos psi + A[:, 1] sin psi, df/dc_E = -A[:, 0] sin psi - A[:, 1] cos psi
    ng = glanes.shape[0]
    if ng > 0:
        for i in range(6):
            for l in range(nl):
                dx[nx + i, l] = 0.0  # G_f, dense over the lanes (rows nx..nx+5 of dx)
    for q in range(nf):
        r = frows[q]
        f0 = Fp[0, r]
        f1 = Fp[1, r]
        f2 = Fp[2, r]
        f3 = Fp[3, r]
        f4 = Fp[4, r]
        f5 = Fp[5, r]
        for t in range(ptr[r], ptr[r + 1]):  # a parameter moves one to three dofs' forces
            l = lane[t]
            v = val[t]
            if f0 != 0.0:
                dx[nx, l] += f0 * v
            if f1 != 0.0:
                dx[nx + 1, l] += f1 * v
            if f2 != 0.0:
                dx[nx + 2, l] += f2 * v
            if f3 != 0.0:
                dx[nx + 3, l] += f3 * v
            if f4 != 0.0:
                dx[nx + 4, l] += f4 * v
            if f5 != 0.0:
                dx[nx + 5, l] += f5 * v
    if hascur:
        for i in range(6):
            gN = -A[i, 0] * cps + A[i, 1] * sps
            gE = -A[i, 0] * sps - A[i, 1] * cps
            for q in range(clanes.shape[0]):
                l = clanes[q]
                dx[nx + i, l] += gN * dcur[0, l] + gE * dcur[1, l]
    # ---- nu_dot = M^-1 f + [r v_c, -r u_c, 0, 0, 0, 0]: state Jacobian Jn (6, nx) of the
    # columns 3.. (positions feed nothing). First df/dx = A dz/dx in place of A, its columns
    # becoming the state's 3.. (phi, theta, psi, nu (6), act: the same count, 9 + n_act)
    minv = Ix.MINV
    r_ = x[11]
    for j in range(6):
        n0 = A[j, 0]
        n1 = A[j, 1]
        n2 = A[j, 2]
        aU = A[j, _C_U]
        A[j, 0] = A[j, _C_PHI]
        A[j, 1] = A[j, _C_TH]
        A[j, 2] = -vcb * n0 + uc * n1  # dnu_r,0/dpsi = -v_c, dnu_r,1/dpsi = u_c
        A[j, 6] = A[j, 3]
        A[j, 7] = A[j, 4]
        A[j, 8] = A[j, 5]
        A[j, 3] = n0
        A[j, 4] = n1
        A[j, 5] = n2
        if U > 0.0 and aU != 0.0:  # dU/dnu_c = nu_c / U, c < 3
            au = aU / U
            A[j, 3] += au * x[6]
            A[j, 4] += au * x[7]
            A[j, 5] += au * x[8]
    # then Jn = M^-1 df/dx, over the nonzeros of M^-1 (mostly block-sparse: a vehicle
    # symmetric about its x-z plane couples only surge-heave-pitch and sway-roll-yaw)
    for i in range(6):
        for c in range(3, nx):
            Jn[i, c] = 0.0
        for t in range(mcnt[i]):
            j = mnz[i, t]
            m = p[minv + 6 * i + j]
            for c in range(nx - 3):
                Jn[i, 3 + c] += m * A[j, c]
    Jn[0, 11] += vcb  # d(r v_c)/dr
    Jn[0, 5] += -r_ * uc  # r dv_c/dpsi
    Jn[1, 11] -= uc  # d(-r u_c)/dr
    Jn[1, 5] -= r_ * vcb
    # ---- lanes of nu_dot: D[6:12] = Jn dx + M^-1 G_f + dM^-1 f. G_f sits in the rows
    # nx..nx+5 of the lane array dx, so each row of nu_dot is one list of (source row,
    # coefficient): the nonzero columns of its row of Jn (structural zeros skipped) and of
    # M^-1, padded to a multiple of four with zero coefficients (_row_lanes: eight or four per
    # pass over the lanes)
    for i in range(6):
        n_ = 0
        for c in range(3, nx):
            v = Jn[i, c]
            if v != 0.0:
                rc[i, n_] = c
                rw[i, n_] = v
                n_ += 1
        if ng > 0:
            for t in range(mcnt[i]):
                j = mnz[i, t]
                rc[i, n_] = nx + j
                rw[i, n_] = p[minv + 6 * i + j]
                n_ += 1
        while n_ == 0 or n_ % 4 != 0:
            rc[i, n_] = 3
            rw[i, n_] = 0.0
            n_ += 1
        _row_lanes(dx, rc[i], rw[i], n_, D[6 + i])
    for q in range(eminv.shape[0]):  # d(M^-1)_ij f_j on the entries of M^-1 with a direction
        i = eminv[q, 0]
        fj = work[6 + eminv[q, 1]]
        rr = eminv[q, 2]
        for t in range(ptr[rr], ptr[rr + 1]):
            D[6 + i, lane[t]] += fj * val[t]
    if hascur:
        # the turn of the current: r v_c: dv_c/dc_N = -sin psi, dv_c/dc_E = cos psi;
        # -r u_c: du_c/dc_N = cos psi, du_c/dc_E = sin psi
        for q in range(clanes.shape[0]):
            l = clanes[q]
            D[6, l] += r_ * (-sps * dcur[0, l] + cps * dcur[1, l])
            D[7, l] -= r_ * (cps * dcur[0, l] + sps * dcur[1, l])
    # ---- kinematics
    _kin_jacobian(sph, cph, sth, cth, sps, cps, x, K)
    _kin_lanes(K, dx, D)
    # ---- actuator lags act_dot = (cmd - act) / T: d = -d act / T - (cmd - act) / T^2 dT
    for a in range(na):
        o = int(p[NP + a])
        T = p[o + A_T]
        inv = -1.0 / T
        for l in range(nl):
            D[12 + a, l] = inv * dx[12 + a, l]
        r = amap[o + A_T]
        if r >= 0:
            cT = -(cmd[a] - x[12 + a]) / (T * T)
            for t in range(ptr[r], ptr[r + 1]):
                D[12 + a, lane[t]] += cT * val[t]


@njit(inline="always")
def _saturate(p, x, dx, amap, ptr, lane, val):
    """Clip the actuator states to their limits (integrate's saturate_actuators) and their
    lanes: 0 on a clipped actuator, or the lanes of the limit it sits on."""
    nl = dx.shape[1]
    for a in range(int(p[Ix.N_ACT])):
        o = int(p[NP + a])
        lo = p[o + A_LO]
        hi = p[o + A_HI]
        v = x[12 + a]
        if v > hi:
            lim = o + A_HI
            x[12 + a] = hi
        elif v < lo:
            lim = o + A_LO
            x[12 + a] = lo
        else:
            continue
        for l in range(nl):
            dx[12 + a, l] = 0.0
        r = amap[lim]
        if r >= 0:
            for t in range(ptr[r], ptr[r + 1]):
                dx[12 + a, lane[t]] = val[t]


@njit(_nrt=False)
def _run(p, method, h, substeps, x, dx, cmds, vc, bc, cN, cE, dcur, clanes, hascur, taud,
         amap, ptr, lane, val, frows, glanes, erb, ema, eminv, mnz, mcnt, x_out, s_out, xt, dxt,
         KV, D, Dacc, dkin, kin, work, A, Jn, P, K, gv, gUr, Fp, tix, tdT, tdQ, rc, rw):
    """The whole run from x, dx (advanced in place): values into x_out (n, nx), lanes into
    s_out (n, nx, k). Every array is allocated by the caller (scratch included: KV (4, nx)
    the stage derivatives, D (nx, k) the stage's lanes, Dacc (nx, k) their RK4 sum), so the
    kernel is compiled without reference counting (``_nrt=False``: no array is created or
    released inside, and views cost nothing); the one stage call site is inlined."""
    nx = x.shape[0]
    nl = dx.shape[1]
    k = s_out.shape[2]
    csr = (amap, ptr, lane, val, frows, glanes, erb, ema, eminv, mnz, mcnt)
    scr = (work, A, Jn, P, K, gv, gUr, Fp, tix, tdT, tdQ, rc, rw)
    h2 = 0.5 * h
    h6 = h / 6.0
    nst = 1 if method == EULER else 4
    for kk in range(cmds.shape[0]):
        cmd = cmds[kk]
        td = taud[kk]
        for sub in range(substeps):
            _saturate(p, x, dx, amap, ptr, lane, val)
            if sub == 0:
                for i in range(nx):
                    x_out[kk, i] = x[i]
                    for l in range(k):
                        s_out[kk, i, l] = dx[i, l]
            for s in range(nst):
                xs = x if s == 0 else xt
                dxs = dx if s == 0 else dxt
                _stage(p, xs, dxs, cmd, vc, bc, dcur, clanes, hascur, td, csr, KV[s], D, scr)
                if method == EULER:
                    # Fossen's PVS step: nu, act by Euler; eta by Euler with R, T at eta_k on
                    # nu_{k+1} (integrate._euler)
                    for i in range(6, nx):
                        x[i] += h * KV[0, i]
                        for l in range(nl):
                            dx[i, l] += h * D[i, l]
                    _kin_jacobian(math.sin(x[3]), math.cos(x[3]), math.sin(x[4]),
                                  math.cos(x[4]), math.sin(x[5]), math.cos(x[5]), x, K)
                    _kin_lanes(K, dx, dkin)
                    kinematics(x[0:6], x[6:12], kin)
                    for i in range(6):
                        x[i] += h * kin[i]
                        for l in range(nl):
                            dx[i, l] += h * dkin[i, l]
                elif s == 0:
                    # RK4 (integrate._rk4), the same expressions for the values; lane rows
                    # 0-2 of the stage states are not needed (positions feed nothing)
                    for i in range(nx):
                        xt[i] = x[i] + 0.5 * h * KV[0, i]
                    for i in range(nx):
                        for l in range(nl):
                            d = D[i, l]
                            Dacc[i, l] = d
                            dxt[i, l] = dx[i, l] + h2 * d
                elif s < 3:
                    if s == 1:
                        for i in range(nx):
                            xt[i] = x[i] + 0.5 * h * KV[1, i]
                    else:
                        for i in range(nx):
                            xt[i] = x[i] + h * KV[2, i]
                    c = h2 if s == 1 else h
                    for i in range(nx):
                        for l in range(nl):
                            d = D[i, l]
                            Dacc[i, l] += 2.0 * d
                            dxt[i, l] = dx[i, l] + c * d
                else:
                    for i in range(nx):
                        x[i] += h / 6.0 * (KV[0, i] + 2.0 * KV[1, i] + 2.0 * KV[2, i]
                                           + KV[3, i])
                        for l in range(nl):
                            dx[i, l] += h6 * (Dacc[i, l] + D[i, l])


# --------------------------------------------------------------------------- Python API

_STRUCT_CACHE: dict = {}


def structure_mask(p) -> np.ndarray:
    """Entries of the parameter vector ``p`` the kernels read as integers or flags (counts,
    offsets, indices, kinds, modes, term types and degrees of freedom, the number of strips,
    the table sizes) and the 0/1 added-mass mask: (len(p),) bool.

    These entries have no derivative; a direction along them is refused.
    """
    p = np.asarray(p, dtype=float)
    m = np.zeros(p.shape[0], dtype=bool)
    m[Ix.CA_MASK:Ix.CA_MASK + 36] = True
    m[Ix.Q_LIST] = True
    m[Ix.CF_N] = True
    m[Ix.N_ACT] = True
    o = int(p[Ix.Q_LIST])
    m[o:o + 6] = True
    e = o + 6
    for i in range(6):
        for _ in range(int(p[o + i])):
            m[e:e + 3] = True
            e += 4
    na = int(p[Ix.N_ACT])
    m[NP:NP + na] = True
    for a in range(na):
        b = int(p[NP + a])
        m[b + A_KIND] = m[b + A_MODE] = m[b + A_TERMS] = True
        t = b + int(p[b + A_TERMS])
        m[t] = True
        for j in range(int(p[t])):
            m[t + 1 + 3 * j] = m[t + 2 + 3 * j] = True
        if p[b + A_KIND] == KIND_THRUST and p[b + A_MODE] not in (MAP_SHAFT, MAP_QUADRATIC):
            m[b + A_PAR + 1] = True  # the table's size
    return m


def _as2(name, a, shape):
    a = np.asarray(a, dtype=float)
    if a.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} has non-finite entries")
    return np.ascontiguousarray(a)


def _entries(amap, off):
    """(r, j, row of the direction) of the entries of the 6 x 6 matrix at p[off:off + 36]
    that have a direction: (n, 3) int64."""
    idx = np.flatnonzero(amap[off:off + 36] >= 0)
    return np.ascontiguousarray(np.stack([idx // 6, idx % 6, amap[off + idx]], axis=1),
                                dtype=np.int64)


def simulate_sensitivity(p, dp, x0, dx0, cmds, h, *, current=None, dcurrent=None,
                         substeps=1, method=RK4, taud=None):
    """The simulator's logged states and their exact derivatives along k directions.

    Parameters
    ----------
    p : ndarray (n_p,)
        Parameter vector of a loaded vehicle (``vehicle.params``).
    dp : ndarray (n_p, k) or None
        Directions in parameter space (:func:`parameter_directions`); None: zero.
    x0 : ndarray (nx,)
        Initial state [eta (6), nu (6), act (n_act)], nx = 12 + n_act.
    dx0 : ndarray (nx, k) or None
        Directions in initial-state space; None: zero.
    cmds : ndarray (n, n_act)
        Commands in the vehicle file's actuator order, each held over ``substeps`` steps.
    h : float
        Time between commands (s); the integrator's step is ``h / substeps``.
    current : array-like (2,), optional
        Constant horizontal current (c_N, c_E), m/s (default zero).
    dcurrent : ndarray (2, k), optional
        Directions in (c_N, c_E).
    substeps : int
        Integrator steps per command (rows are logged at the command instants).
    method : int
        :data:`RK4` (default) or :data:`EULER` (:mod:`auvsid.sim.integrate`).
    taud : ndarray (n, 6), optional
        Process-noise generalized force per command, held (no derivative).

    Returns
    -------
    x : ndarray (n, nx)
        Row i the state before command i with the actuator part saturated: bitwise
        ``simulate``'s logged eta, nu and applied actuator values (with the commands repeated
        ``substeps`` times and the step h / substeps).
    S : ndarray (n, nx, k)
        dx / d(direction) of each row.
    """
    p = np.ascontiguousarray(np.asarray(p, dtype=float))
    if p.ndim != 1 or p.shape[0] < NP + 1:
        raise InputError("p must be a vehicle's parameter vector (vehicle.params)")
    na = int(p[Ix.N_ACT])
    nx = 12 + na
    cmds = np.asarray(cmds, dtype=float)
    if cmds.ndim != 2 or cmds.shape[1] != na:
        raise InputError(f"cmds must have shape (n, {na}) (the vehicle's actuators), "
                         f"got {cmds.shape}")
    cmds = _as2("cmds", cmds, cmds.shape)
    n = cmds.shape[0]
    x0 = _as2("x0", x0, (nx,))
    ks = [a.shape[1] for a in (dp, dx0, dcurrent)
          if a is not None and np.ndim(a) == 2]
    if not ks:
        raise InputError("give at least one of dp, dx0, dcurrent as a 2-D array of directions")
    k = ks[0]
    dp = np.zeros((p.shape[0], k)) if dp is None else _as2("dp", dp, (p.shape[0], k))
    dx0 = np.zeros((nx, k)) if dx0 is None else _as2("dx0", dx0, (nx, k))
    hascur = dcurrent is not None and np.any(np.asarray(dcurrent) != 0.0)
    dcur = np.zeros((2, k)) if dcurrent is None else _as2("dcurrent", dcurrent, (2, k))
    cur = np.zeros(2) if current is None else _as2("current", current, (2,))
    clanes = np.flatnonzero(np.any(dcur != 0.0, axis=0)).astype(np.int64)
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise InputError(f"substeps must be a positive integer, got {substeps!r}")
    if not (np.isfinite(h) and h > 0):
        raise InputError(f"h must be a positive time step in seconds, got {h!r}")
    if method not in (RK4, EULER):
        raise InputError(f"method must be RK4 ({RK4}) or EULER ({EULER}), got {method!r}")
    bad = structure_mask(p) & np.any(dp != 0.0, axis=1)
    if np.any(bad):
        raise InputError(f"dp has nonzero directions on structural entries of p (counts, "
                         f"indices, flags, the added-mass mask): {np.flatnonzero(bad)[:5]}")
    if taud is None:
        taud = np.zeros((n, 6))
    else:
        taud = _as2("taud", taud, (n, 6))
    rows = np.flatnonzero(np.any(dp != 0.0, axis=1))
    amap = np.full(p.shape[0], -1, dtype=np.int64)
    amap[rows] = np.arange(rows.size)
    sub = dp[rows]
    nz = sub != 0.0
    ptr = np.zeros(rows.size + 1, dtype=np.int64)
    ptr[1:] = np.cumsum(nz.sum(axis=1))
    lane = np.ascontiguousarray(np.nonzero(nz)[1].astype(np.int64))  # by row, lanes ascending
    val = np.ascontiguousarray(sub[nz])
    # the rows that can enter the generalized force (all but M^-1's: dM^-1 f is added in
    # nu_dot directly) and the lanes they or the current move
    force = (rows < Ix.MINV) | (rows >= Ix.MINV + 36)
    frows = np.flatnonzero(force).astype(np.int64)
    glanes = np.flatnonzero(np.any(nz[force], axis=0) | (hascur & np.any(dcur != 0.0, axis=0)))
    erb, ema, eminv = (_entries(amap, off) for off in (Ix.MRB, Ix.MA, Ix.MINV))
    minv = p[Ix.MINV:Ix.MINV + 36].reshape(6, 6)
    mcnt = np.count_nonzero(minv, axis=1).astype(np.int64)
    mnz = np.zeros((6, 6), dtype=np.int64)
    for i in range(6):
        mnz[i, :mcnt[i]] = np.flatnonzero(minv[i])
    cN, cE = float(cur[0]), float(cur[1])
    vc = math.hypot(cN, cE)
    bc = math.atan2(cE, cN)
    x_out = np.empty((n, nx))
    s_out = np.empty((n, nx, k))
    e = np.empty
    # the lanes padded to a multiple of four (zero lanes stay zero: every lane operation is
    # linear), with six rows below the state's for the stage's force lanes G_f
    nlp = -(-k // 4) * 4
    dxl = np.zeros((nx + 6, nlp))
    dxl[:nx, :k] = dx0
    dcl = np.zeros((2, nlp))
    dcl[:, :k] = dcur
    _run(p, int(method), float(h) / int(substeps), int(substeps), x0.copy(), dxl, cmds,
         vc, bc, cN, cE, dcl, clanes, bool(hascur), taud, amap, ptr, lane, val, frows,
         glanes.astype(np.int64), erb, ema, eminv, mnz, mcnt, x_out, s_out,
         e(nx), np.zeros((nx + 6, nlp)), e((4, nx)), e((nx, nlp)),  # xt dxt KV D
         e((nx, nlp)),  # Dacc
         e((6, nlp)), e(6), e(18), e((6, _C_ACT + max(na, 1))), np.zeros((6, nx)),  # dkin kin work
         e((6, 6)), e((6, 9)), e(6), e(6), np.zeros((6, max(rows.size, 1))),  # P K gv gUr Fp
         np.zeros(16, dtype=np.int64), e(16), e(16),  # tix tdT tdQ
         np.zeros((6, nx + 12), dtype=np.int64), np.zeros((6, nx + 12)))  # rc rw
    return x_out, s_out


def parameter_directions(vehicle, names, rel_step=1e-5):
    """dp/dtheta (len(p), len(names)) of the vehicle loader along coefficients ``names``.

    Central differences of :func:`auvsid.sim.coefficients.with_coefficients` (the loader is
    algebraic: most entries are linear in a coefficient, the rest -- M^-1, derived damping --
    smooth), step ``rel_step * max(|theta|, 1e-3)`` (absolute ``rel_step`` at theta = 0 scaled
    the same way); one-sided where the loader refuses one side (a coefficient at the edge of
    its range, e.g. a drag coefficient at 0).

    Parameters
    ----------
    vehicle : Vehicle
        The loaded vehicle whose coefficients are differentiated.
    names : sequence of str
        Dotted coefficient names (:func:`auvsid.sim.coefficients.coefficient_names`).
    rel_step : float
        Relative step.

    Returns
    -------
    dp : ndarray (len(vehicle.params), len(names))
    """
    from auvsid.sim.coefficients import coefficient_values, with_coefficients

    names = list(names)
    if not names:
        raise InputError("names must list at least one coefficient")
    if not (np.isfinite(rel_step) and 0 < rel_step < 0.1):
        raise InputError(f"rel_step must be in (0, 0.1), got {rel_step!r}")
    p = np.asarray(vehicle.params, dtype=float)
    struct = structure_mask(p)
    theta = np.asarray(coefficient_values(vehicle, names), dtype=float)
    dp = np.zeros((p.shape[0], len(names)))
    for j, (name, th) in enumerate(zip(names, theta, strict=True)):
        step = rel_step * max(abs(th), 1e-3)
        sides = []
        for sgn in (1.0, -1.0):
            try:
                sides.append(np.asarray(with_coefficients(vehicle, {name: th + sgn * step})
                                        .params, dtype=float))
            except InputError:  # the loader's range (a drag >= 0 at its bound): one-sided
                sides.append(None)
        if sides[0] is None and sides[1] is None:
            raise InputError(f"coefficient {name!r}: the loader refuses both {th + step:g} "
                             f"and {th - step:g}; it has no direction at {th:g}")
        for q in sides:
            if q is not None and (q.shape != p.shape or np.any(q[struct] != p[struct])):
                raise InputError(f"coefficient {name!r} changes the kernel's structure when "
                                 f"perturbed (a zero term becomes nonzero): it has no "
                                 f"direction at this value; start it away from zero")
        pp = p if sides[0] is None else sides[0]
        pm = p if sides[1] is None else sides[1]
        width = (1.0 if sides[0] is not None else 0.0) + (1.0 if sides[1] is not None else 0.0)
        dp[:, j] = (pp - pm) / (width * step)  # central, else one-sided from p itself
    return dp
