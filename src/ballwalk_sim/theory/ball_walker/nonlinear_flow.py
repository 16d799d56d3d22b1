"""One single-support step of the rigid NONLINEAR ball-walker model under the nominal LQR law,
fast and differentiable: the step map x0 -> x(T) and theta1(t) on a time grid, with their
exact x0-derivatives by complex steps.

Model: ``dynamics.nonlinear_rhs`` (planar Lagrangian of cylinder, foot rolling on it, ankle,
prismatic leg, lump mass; no slip), written here with analytic velocity-product terms and
batched over leading axes so that complex inputs pass through (complex-step derivatives).
Control: u = -K x held for one control period (zero-order hold, as the MuJoCo run loop and the
linear walk apply it), the leg force adding the static m2 g (eq. (1): f is the deviation).
Integration: classical RK4 with ``substeps`` steps per control period (the closed loop's
fastest mode is ~ 45-80 rad/s: h = 2.5e-4 s gives |h lambda| < 0.02).

Units: rad, m, s; state x = [theta0, theta1, theta2, l, rates] (spec coordinates).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ballwalk_sim.theory.ball_walker.nonlinear_flow_kernel import flow_kernel, kernel_params
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams

H_CS = 1e-20  # complex step


def complex_step_points(x: np.ndarray, tangents: np.ndarray | None = None) -> np.ndarray:
    """Batch of complex-step evaluation points (n+1, m): x itself, then x + i H_CS t_k for each
    row t_k of ``tangents`` (default: the unit vectors, n = m). A function f analytic in x
    evaluated on the batch gives f(x) in row 0 and the directional derivatives
    imag(f(row k)) / H_CS, exact to rounding."""
    x = np.asarray(x)
    t = np.eye(x.shape[-1]) if tangents is None else tangents
    return x[None, :] + 1j * H_CS * np.vstack([np.zeros(x.shape[-1]), t])


def rhs_batch(p: BallWalkerParams, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """xdot of the nonlinear single-support model, batched: x (..., 8), u (..., 2).

    M(theta) theta'' + C(theta, thetadot) + dV/dtheta = [0, 0, tau2, f + m2 g]; same model as
    ``dynamics.nonlinear_rhs`` (the velocity-product terms m J^T (Jdot thetadot) analytic)."""
    return np.concatenate([x[..., 4:], accelerations(p, x, u)["qdd"]], -1)


def accelerations(p: BallWalkerParams, x: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
    """Batched single-support accelerations: theta'' ('qdd', (..., 4)) and the world
    accelerations (m/s^2, x forward, y up) of the ankle ('aA'), the lump mass ('aM') and, with a
    swing leg (m_swing > 0, ``dynamics``), its CoM ('aS') (..., 2), a = J theta'' + Jdot
    thetadot; 'a' is the contact angle theta0 + theta1 (rad)."""
    t0, t1, t2, l = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    w0, w1, w2, wl = x[..., 4], x[..., 5], x[..., 6], x[..., 7]
    r0, L = p.r0, p.L0 + l
    a = t0 + t1
    b = a + t2
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    ad = w0 + w1
    bd = ad + w2
    # ankle Jacobian JA (2 x 4), lump Jacobian JM (2 x 4); columns 2, 3 of JA are zero
    JM = np.zeros((*np.shape(t0), 2, 4), dtype=x.dtype)
    a00, a01 = r0 * (1.0 + ca + t1 * sa), r0 * t1 * sa
    a10, a11 = r0 * (t1 * ca - sa), r0 * t1 * ca
    Lcb, Lsb = L * cb, L * sb
    JM[..., 0, 0], JM[..., 0, 1], JM[..., 0, 2], JM[..., 0, 3] = a00 + Lcb, a01 + Lcb, Lcb, sb
    JM[..., 1, 0], JM[..., 1, 1], JM[..., 1, 2], JM[..., 1, 3] = a10 - Lsb, a11 - Lsb, -Lsb, cb
    JA = np.zeros_like(JM)
    JA[..., 0, 0], JA[..., 0, 1], JA[..., 1, 0], JA[..., 1, 1] = a00, a01, a10, a11
    # velocity-product terms Jdot thetadot of the ankle and the lump
    ad2 = ad * ad
    hA0 = r0 * (sa * ad * (w1 - w0) + t1 * ca * ad2)
    hA1 = r0 * (ca * ad * (w1 - w0) - t1 * sa * ad2)
    bd2 = bd * bd
    hA = np.stack([hA0, hA1], -1)
    hM = np.stack([hA0 + 2.0 * wl * bd * cb - Lsb * bd2, hA1 - 2.0 * wl * bd * sb - Lcb * bd2], -1)
    JAt, JMt = np.swapaxes(JA, -1, -2), np.swapaxes(JM, -1, -2)
    M = p.m2 * (JMt @ JM) + p.m1 * (JAt @ JA) + _const_inertia(p)
    rhs = -p.m2 * (JMt @ hM[..., None])[..., 0] - p.m1 * (JAt @ hA[..., None])[..., 0]
    rhs -= p.g * p.m1 * JA[..., 1, :]  # gravity (the cylinder's height is fixed)
    rhs -= p.g * p.m2 * JM[..., 1, :]
    if p.m_swing:  # the swing leg, rigid with the lump (dynamics module docstring)
        e = L - p.d_swing
        ecb, esb = e * cb, e * sb
        JS = np.zeros_like(JM)
        JS[..., 0, 0], JS[..., 0, 1], JS[..., 0, 2], JS[..., 0, 3] = a00 + ecb, a01 + ecb, ecb, sb
        JS[..., 1, 0], JS[..., 1, 1], JS[..., 1, 2], JS[..., 1, 3] = a10 - esb, a11 - esb, -esb, cb
        hS = np.stack(
            [hA0 + 2.0 * wl * bd * cb - esb * bd2, hA1 - 2.0 * wl * bd * sb - ecb * bd2], -1
        )
        JSt = np.swapaxes(JS, -1, -2)
        M = M + p.m_swing * (JSt @ JS)
        rhs -= p.m_swing * (JSt @ hS[..., None])[..., 0] + p.g * p.m_swing * JS[..., 1, :]
    rhs[..., 2] += u[..., 0]
    rhs[..., 3] += u[..., 1] + p.m_carried * p.g
    qdd = np.linalg.solve(M, rhs[..., None])[..., 0]
    aA = (JA @ qdd[..., None])[..., 0] + hA
    aM = (JM @ qdd[..., None])[..., 0] + hM
    out = {"qdd": qdd, "aA": aA, "aM": aM, "a": a}
    if p.m_swing:
        out["aS"] = (JS @ qdd[..., None])[..., 0] + hS
    return out


@functools.lru_cache(maxsize=64)
def _const_inertia(p: BallWalkerParams) -> np.ndarray:
    """The configuration-independent part of M: cylinder (m0 r0^2 + I0) on theta0, the foot
    inertia I1 on a = theta0 + theta1 and the lump's I2 (and a swing leg's I_swing) on
    b = a + theta2 (4x4; cached per parameter set, read-only, instead of once per RK4 stage)."""
    e0, ea, eb = np.eye(4)[0], np.array([1.0, 1, 0, 0]), np.array([1.0, 1, 1, 0])
    out = (
        (p.m0 * p.r0**2 + p.I0) * np.outer(e0, e0)
        + p.I1 * np.outer(ea, ea)
        + p.I2 * np.outer(eb, eb)
    )
    if p.m_swing:
        out += p.I_swing * np.outer(eb, eb)
    out.setflags(write=False)
    return out


def flow_batch(
    p: BallWalkerParams,
    K: np.ndarray,
    x0: np.ndarray,
    T: float,
    period: float,
    substeps: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop step from x0 (..., 8) for T (a whole number of control periods).

    Returns x(T) (..., 8) and the state at every control instant k period, k = 0..n (n+1, ..., 8),
    complex where x0 is. The loop is compiled (``nonlinear_flow_kernel``, the model of
    ``accelerations`` per state); ``rhs_batch`` stays its numpy reference."""
    n = round(T / period)
    x = np.asarray(x0)
    X = np.ascontiguousarray(x.reshape(-1, 8), dtype=np.complex128)
    prm = kernel_params(p)
    K = np.ascontiguousarray(K, dtype=float)
    traj = flow_kernel(prm, _const_inertia(p), K, X, n, period / substeps, int(substeps))
    traj = traj.reshape((n + 1, *x.shape))
    if not np.iscomplexobj(x):
        traj = np.ascontiguousarray(traj.real)
    return traj[-1], traj


@dataclass
class StepFlow:
    """The nonlinear step from x0: end state xf = F(x0), its Jacobian dxf = dF/dx0 (8x8),
    theta1 at every control instant (n+1,) and its Jacobian (n+1, 8); traj: the states at the
    control instants (n+1, batch, 8), complex with deriv (batch 9: x0, then the complex-step
    directions e_k), else real with batch 1."""

    x0: np.ndarray
    xf: np.ndarray
    dxf: np.ndarray
    theta1: np.ndarray
    dtheta1: np.ndarray
    traj: np.ndarray | None = None


def step_flow(
    p: BallWalkerParams,
    K: np.ndarray,
    x0: np.ndarray,
    T: float,
    period: float,
    substeps: int = 4,
    deriv: bool = True,
) -> StepFlow:
    """F(x0) and (deriv) dF/dx0 by complex steps (one batched integration of 9 states)."""
    x0 = np.asarray(x0, float)
    if deriv:
        X = complex_step_points(x0)
    else:
        X = x0[None, :]
    xf, traj = flow_batch(p, K, X, T, period, substeps)
    th1 = traj[:, :, 1]  # (n+1, batch)
    if deriv:
        dxf = (np.imag(xf[1:]) / H_CS).T
        dth1 = np.imag(th1[:, 1:]) / H_CS
    else:
        dxf = np.full((8, 8), np.nan)
        dth1 = np.full((th1.shape[0], 8), np.nan)
    return StepFlow(x0.copy(), np.real(xf[0]), dxf, np.real(th1[:, 0]), dth1, traj)
