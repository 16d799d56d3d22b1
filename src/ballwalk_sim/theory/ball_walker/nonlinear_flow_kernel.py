"""Compiled (numba) closed-loop RK4 step of the rigid nonlinear single-support model: the inner
loop of ``nonlinear_flow.flow_batch``.

Same model and arithmetic as ``nonlinear_flow.accelerations`` (planar Lagrangian of cylinder,
foot rolling on it, ankle, prismatic leg, lump mass, and a swing leg rigid with the lump where
m_swing > 0; no slip), written per state: the mass
matrix M = m2 JM^T JM + m1 JA^T JA + M_const and the velocity-product terms, then M qdd = rhs
by Gaussian elimination without pivoting (M is symmetric positive definite; no pivot choice,
so every operation is analytic and complex-step derivatives pass through exactly).
Control: u = -K x held for one control period (zero-order hold), the leg force adding the
static m2 g (eq. (1)). The numpy version stays the reference (``rhs_batch``); the kernel agrees
with it to rounding (tests/test_ball_walker_nonlinear_plan.py).

Units: rad, m, s; state x = [theta0, theta1, theta2, l, rates] (spec coordinates).
"""

from __future__ import annotations

import numba
import numpy as np

# prm layout: r0, m1, m2, L0, g, m_swing, d_swing, m_carried (``kernel_params``)
_R0, _M1, _M2, _L0, _G, _MS, _DS, _MC = range(8)


def kernel_params(p) -> np.ndarray:
    """The kernel's parameter vector of a ``BallWalkerParams`` (SI units)."""
    return np.array([p.r0, p.m1, p.m2, p.L0, p.g, p.m_swing, p.d_swing, p.m_carried])


@numba.njit(cache=True)
def _xdot(x, u0, u1, prm, Mc, out):
    """out = xdot at x under u = (tau2, f) (one state; x, out complex (8,))."""
    r0, m1, m2, g = prm[_R0], prm[_M1], prm[_M2], prm[_G]
    t1, t2, l = x[1], x[2], x[3]
    w0, w1, w2, wl = x[4], x[5], x[6], x[7]
    L = prm[_L0] + l
    a = x[0] + t1
    b = a + t2
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    ad = w0 + w1
    bd = ad + w2
    a00, a01 = r0 * (1.0 + ca + t1 * sa), r0 * t1 * sa
    a10, a11 = r0 * (t1 * ca - sa), r0 * t1 * ca
    Lcb, Lsb = L * cb, L * sb
    JA = np.zeros((2, 4), dtype=np.complex128)
    JA[0, 0], JA[0, 1], JA[1, 0], JA[1, 1] = a00, a01, a10, a11
    JM = np.empty((2, 4), dtype=np.complex128)
    JM[0, 0], JM[0, 1], JM[0, 2], JM[0, 3] = a00 + Lcb, a01 + Lcb, Lcb, sb
    JM[1, 0], JM[1, 1], JM[1, 2], JM[1, 3] = a10 - Lsb, a11 - Lsb, -Lsb, cb
    ad2 = ad * ad
    hA0 = r0 * (sa * ad * (w1 - w0) + t1 * ca * ad2)
    hA1 = r0 * (ca * ad * (w1 - w0) - t1 * sa * ad2)
    bd2 = bd * bd
    hM0 = hA0 + 2.0 * wl * bd * cb - Lsb * bd2
    hM1 = hA1 - 2.0 * wl * bd * sb - Lcb * bd2
    M = np.empty((4, 4), dtype=np.complex128)
    r = np.empty(4, dtype=np.complex128)
    for i in range(4):
        for j in range(4):
            M[i, j] = (
                m2 * (JM[0, i] * JM[0, j] + JM[1, i] * JM[1, j])
                + m1 * (JA[0, i] * JA[0, j] + JA[1, i] * JA[1, j])
                + Mc[i, j]
            )
        r[i] = (
            -m2 * (JM[0, i] * hM0 + JM[1, i] * hM1)
            - m1 * (JA[0, i] * hA0 + JA[1, i] * hA1)
            - g * m1 * JA[1, i]
            - g * m2 * JM[1, i]
        )
    ms = prm[_MS]
    if ms != 0.0:  # the swing leg, rigid with the lump (``dynamics`` module docstring)
        e = L - prm[_DS]
        ecb, esb = e * cb, e * sb
        JS = np.empty((2, 4), dtype=np.complex128)
        JS[0, 0], JS[0, 1], JS[0, 2], JS[0, 3] = a00 + ecb, a01 + ecb, ecb, sb
        JS[1, 0], JS[1, 1], JS[1, 2], JS[1, 3] = a10 - esb, a11 - esb, -esb, cb
        hS0 = hA0 + 2.0 * wl * bd * cb - esb * bd2
        hS1 = hA1 - 2.0 * wl * bd * sb - ecb * bd2
        for i in range(4):
            for j in range(4):
                M[i, j] += ms * (JS[0, i] * JS[0, j] + JS[1, i] * JS[1, j])
            r[i] -= ms * (JS[0, i] * hS0 + JS[1, i] * hS1) + g * ms * JS[1, i]
    r[2] += u0
    r[3] += u1 + prm[_MC] * g
    # Gaussian elimination, no pivoting (M symmetric positive definite)
    for k in range(4):
        for i in range(k + 1, 4):
            f = M[i, k] / M[k, k]
            for j in range(k + 1, 4):
                M[i, j] -= f * M[k, j]
            r[i] -= f * r[k]
    for i in range(3, -1, -1):
        s = r[i]
        for j in range(i + 1, 4):
            s -= M[i, j] * r[j]
        r[i] = s / M[i, i]
    for i in range(4):
        out[i] = x[4 + i]
        out[4 + i] = r[i]


@numba.njit(cache=True)
def flow_kernel(prm, Mc, K, X, n, h, substeps):
    """States at the control instants (n+1, B, 8) of the closed-loop steps from X (B, 8)
    (complex), RK4 with ``substeps`` steps of h per control period."""
    B = X.shape[0]
    traj = np.empty((n + 1, B, 8), dtype=np.complex128)
    k1 = np.empty(8, dtype=np.complex128)
    k2 = np.empty(8, dtype=np.complex128)
    k3 = np.empty(8, dtype=np.complex128)
    k4 = np.empty(8, dtype=np.complex128)
    y = np.empty(8, dtype=np.complex128)
    for b in range(B):
        x = X[b].copy()
        traj[0, b] = x
        for k in range(n):
            u0 = 0.0j
            u1 = 0.0j
            for j in range(8):
                u0 -= x[j] * K[0, j]
                u1 -= x[j] * K[1, j]
            for _ in range(substeps):
                _xdot(x, u0, u1, prm, Mc, k1)
                for j in range(8):
                    y[j] = x[j] + 0.5 * h * k1[j]
                _xdot(y, u0, u1, prm, Mc, k2)
                for j in range(8):
                    y[j] = x[j] + 0.5 * h * k2[j]
                _xdot(y, u0, u1, prm, Mc, k3)
                for j in range(8):
                    y[j] = x[j] + h * k3[j]
                _xdot(y, u0, u1, prm, Mc, k4)
                for j in range(8):
                    x[j] = x[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            traj[k + 1, b] = x
    return traj
