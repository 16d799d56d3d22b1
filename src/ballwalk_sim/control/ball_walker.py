"""Ball walker in MuJoCo: observer, inverse map, stance LQR law, swing-leg servo, exchange.

Frames and conventions (Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped
Locomotion on a Rolling Ball", Section III-A): the walker is planar in MuJoCo's x-z plane; the
paper's y (up) is MuJoCo's z. Angles are clockwise positive, which is a positive rotation
about MuJoCo's +y axis. Each leg's linear state is

    x = [theta0, theta1, theta2, l, theta0dot, theta1dot, theta2dot, ldot]   (rad, m, /s)

with a = theta0 + theta1 the foot angle (= contact angle from the cylinder top),
ankle pA = c + r0 (sin a - theta1 cos a, cos a + theta1 sin a), leg angle b = a + theta2,
lump mass pM = pA + (L0 + l) (sin b, cos b).

Everything here reads the MuJoCo model through named bodies/joints (contract names:
``cylinder``, ``torso``, ``foot_a``/``foot_b``, ``hip_*``, ``leg_*``, ``ankle_*``, ``sole_*``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.numerics import quintic_zero_accel

LEGS = ("a", "b")


def named_id(accessor: Callable[[str], Any], kind: str, name: str) -> int:
    """Index of a named MuJoCo element through named access (``model.joint(name)`` etc.);
    a one-line error naming the missing element instead of MuJoCo's KeyError."""
    try:
        return int(accessor(name).id)
    except KeyError:
        raise BallwalkError(f"ball-walker model has no {kind} '{name}'") from None


@dataclass(frozen=True)
class LegIds:
    """Indices of one leg: its three joints (qpos/dof addresses), foot body, sole geom."""

    name: str
    hip_q: int
    hip_v: int
    leg_q: int
    leg_v: int
    ankle_q: int
    ankle_v: int
    foot: int
    sole: int
    # theta2 = ankle_sign * q_ankle; L increases with q_leg * leg_sign
    ankle_sign: float
    leg_sign: float
    hip_joint: int


@dataclass(frozen=True)
class Layout:
    """Named parts of the ball-walker MJCF, resolved once per model."""

    cylinder: int
    torso: int
    cylinder_geom: int
    floor: int
    legs: tuple[LegIds, LegIds]
    free_dofs: tuple[int, ...]  # cylinder (3) + torso (3) dof addresses

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> Layout:
        legs = []
        data = mujoco.MjData(model)
        for s in LEGS:
            hip, leg, ankle = (
                named_id(model.joint, "joint", f"{j}_{s}") for j in ("hip", "leg", "ankle")
            )
            foot = named_id(model.body, "body", f"foot_{s}")
            if model.jnt_type[ankle] != mujoco.mjtJoint.mjJNT_HINGE:
                raise BallwalkError(f"ankle_{s} must be a hinge")
            if model.jnt_type[leg] != mujoco.mjtJoint.mjJNT_SLIDE:
                raise BallwalkError(f"leg_{s} must be a slide joint")
            # foot angle alpha = b + axis_y * q_ankle  =>  theta2 = b - alpha = -axis_y q_ankle
            ankle_sign = -float(np.sign(model.jnt_axis[ankle][1]))
            leg_sign = _slide_sign(model, data, leg, foot)
            legs.append(
                LegIds(
                    s,
                    int(model.jnt_qposadr[hip]),
                    int(model.jnt_dofadr[hip]),
                    int(model.jnt_qposadr[leg]),
                    int(model.jnt_dofadr[leg]),
                    int(model.jnt_qposadr[ankle]),
                    int(model.jnt_dofadr[ankle]),
                    foot,
                    named_id(model.geom, "geom", f"sole_{s}"),
                    ankle_sign,
                    leg_sign,
                    hip,
                )
            )
        cyl = named_id(model.body, "body", "cylinder")
        torso = named_id(model.body, "body", "torso")
        free = []
        for body in (cyl, torso):
            start, num = model.body_dofadr[body], model.body_dofnum[body]
            if num != 3:
                raise BallwalkError("cylinder and torso need three planar joints each")
            free += list(range(start, start + num))
        return cls(
            cyl,
            torso,
            named_id(model.geom, "geom", "cylinder_geom"),
            named_id(model.geom, "geom", "floor"),
            tuple(legs),
            tuple(free),
        )


def _slide_sign(model: mujoco.MjModel, data: mujoco.MjData, joint: int, foot: int) -> float:
    """+1 if increasing the slide lengthens the torso-ankle distance, else -1."""
    torso = named_id(model.body, "body", "torso")
    q = int(model.jnt_qposadr[joint])
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    d0 = np.linalg.norm(data.xpos[foot] - data.xipos[torso])
    data.qpos[q] += 1e-3
    mujoco.mj_kinematics(model, data)
    d1 = np.linalg.norm(data.xpos[foot] - data.xipos[torso])
    return 1.0 if d1 > d0 else -1.0


def planar_angle(xmat: np.ndarray) -> float:
    """Rotation about +y (clockwise positive in the x-z view) of a 3x3 (flattened) xmat."""
    return math.atan2(xmat[2], xmat[0])


class Observer:
    """MuJoCo state -> each leg's linear state (the kinematics above), at the foot's angle."""

    def __init__(self, model: mujoco.MjModel, layout: Layout, r0: float, L0: float) -> None:
        self.model = model
        self.lay = layout
        self.r0 = r0
        self.L0 = L0
        self._v = np.zeros(6)

    def leg_state(self, data: mujoco.MjData, leg: int) -> np.ndarray:
        """The 8-vector x of leg ``leg`` (0 = a, 1 = b) from the current MuJoCo data
        (``leg_state``, compiled)."""
        lay = self.lay
        x = np.empty(8)
        leg_state(
            *native.addresses(self.model, data),
            data.xpos,
            data.xipos,
            data.xmat,
            lay.cylinder,
            lay.torso,
            lay.legs[leg].foot,
            self.r0,
            self.L0,
            self._v,
            x,
        )
        return x


@numba.njit(cache=True)
def leg_state(m, d, xpos, xipos, xmat, cyl, torso, foot, r0, L0, v, x):
    """A leg's linear state x (8,) from its planar kinematics (world x, z): positions from
    xpos/xipos/xmat of the cylinder, the foot (ankle frame, angle alpha) and the torso (lump
    CoM), velocities from ``mj_objectVelocity`` (cylinder and ankle frames, torso CoM) into the
    scratch v (6,). m, d: the model's and data's addresses."""
    cx, cz = xpos[cyl, 0], xpos[cyl, 2]
    ax_, az_ = xpos[foot, 0], xpos[foot, 2]
    mx, mz = xipos[torso, 0], xipos[torso, 2]
    alpha = math.atan2(xmat[foot, 2], xmat[foot, 0])
    vp = v.ctypes.data
    native.mj_objectVelocity(m, d, native.OBJ_XBODY, cyl, vp, 0)
    cvx, cvz = v[3], v[5]
    native.mj_objectVelocity(m, d, native.OBJ_XBODY, foot, vp, 0)
    adot, avx, avz = v[1], v[3], v[5]
    native.mj_objectVelocity(m, d, native.OBJ_BODY, torso, vp, 0)
    mvx, mvz = v[3], v[5]
    ca, sa = math.cos(alpha), math.sin(alpha)
    rx, rz = ax_ - cx, az_ - cz
    th1 = (-rx * ca + rz * sa) / r0
    th1d = (-(avx - cvx) * ca + (avz - cvz) * sa + (rx * sa + rz * ca) * adot) / r0
    dx, dz = mx - ax_, mz - az_
    ddx, ddz = mvx - avx, mvz - avz
    L2 = dx * dx + dz * dz
    L = math.sqrt(L2)
    b = math.atan2(dx, dz)
    bd = (dz * ddx - dx * ddz) / L2
    x[0] = alpha - th1
    x[1] = th1
    x[2] = b - alpha
    x[3] = L - L0
    x[4] = adot - th1d
    x[5] = th1d
    x[6] = bd - adot
    x[7] = (dx * ddx + dz * ddz) / L


@dataclass
class WorldPose:
    """Planar world poses/velocities implied by one leg's linear state on a cylinder."""

    c: np.ndarray  # cylinder centre (x, z), m
    cdot: np.ndarray
    phi: float  # cylinder rotation (rad) and rate
    phidot: float
    pa: np.ndarray  # ankle (x, z)
    padot: np.ndarray
    alpha: float  # foot angle and rate
    alphadot: float
    pm: np.ndarray  # lump mass (x, z)
    pmdot: np.ndarray
    b: float  # leg angle and rate
    bdot: float


def world_pose(
    x: np.ndarray, c: np.ndarray, phi: float, r0: float, L0: float, cdot: np.ndarray | None = None
) -> WorldPose:
    """Forward kinematics of the paper's single-support model (rolling cylinder, Section III-A).

    ``c``/``phi``: cylinder centre and rotation; cylinder velocity defaults to rolling,
    cdot = (r0 theta0dot, 0), and its rotation rate is theta0dot.
    """
    th0, th1, th2, l, th0d, th1d, th2d, ld = (float(v) for v in x)
    a, ad = th0 + th1, th0d + th1d
    sa, ca = math.sin(a), math.cos(a)
    cdot = np.array([r0 * th0d, 0.0]) if cdot is None else np.asarray(cdot, float)
    pa = c + r0 * np.array([sa - th1 * ca, ca + th1 * sa])
    padot = cdot + r0 * np.array(
        [ca * ad - th1d * ca + th1 * sa * ad, -sa * ad + th1d * sa + th1 * ca * ad]
    )
    b, bd, L = a + th2, ad + th2d, L0 + l
    sb, cb = math.sin(b), math.cos(b)
    pm = pa + L * np.array([sb, cb])
    pmdot = padot + ld * np.array([sb, cb]) + L * bd * np.array([cb, -sb])
    return WorldPose(np.asarray(c, float), cdot, phi, th0d, pa, padot, a, ad, pm, pmdot, b, bd)


class Placer:
    """Linear state -> MuJoCo qpos/qvel (the observer's inverse), by a small Newton solve.

    Targets: cylinder frame (x, z, rotation), torso CoM (x, z), stance ankle (x, z) and foot
    angle; the stance hip is held at ``hip_q`` (the lock angle) and the swing leg's joints are
    given. Unknowns: cylinder (3), torso (3), stance slide and ankle (2).
    """

    def __init__(self, model: mujoco.MjModel, layout: Layout) -> None:
        self.model = model
        self.lay = layout
        self.data = mujoco.MjData(model)
        self._jp = np.zeros((3, model.nv))
        self._jr = np.zeros((3, model.nv))

    def _unknowns(self, stance: int) -> list[int]:
        leg = self.lay.legs[stance]
        return [*self.lay.free_dofs, leg.leg_v, leg.ankle_v]

    def _jac_rows(self, d: mujoco.MjData, body: int, point: np.ndarray, rot: bool) -> np.ndarray:
        mujoco.mj_jac(self.model, d, self._jp, self._jr, point, body)
        rows = [self._jp[0].copy(), self._jp[2].copy()]
        if rot:
            rows.append(self._jr[1].copy())
        return np.array(rows)

    def _residual_and_jac(self, d, stance, pose) -> tuple[np.ndarray, np.ndarray]:
        lay = self.lay
        foot = lay.legs[stance].foot
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        res = np.array(
            [
                pose.c[0] - d.xpos[lay.cylinder][0],
                pose.c[1] - d.xpos[lay.cylinder][2],
                _wrap(pose.phi - planar_angle(d.xmat[lay.cylinder])),
                pose.pm[0] - d.xipos[lay.torso][0],
                pose.pm[1] - d.xipos[lay.torso][2],
                pose.pa[0] - d.xpos[foot][0],
                pose.pa[1] - d.xpos[foot][2],
                _wrap(pose.alpha - planar_angle(d.xmat[foot])),
            ]
        )
        jac = np.vstack(
            [
                self._jac_rows(d, lay.cylinder, d.xpos[lay.cylinder], True),
                self._jac_rows(d, lay.torso, d.xipos[lay.torso], False),
                self._jac_rows(d, foot, d.xpos[foot], True),
            ]
        )
        return res, jac

    def place(
        self,
        data: mujoco.MjData,
        stance: int,
        pose: WorldPose,
        hip_q: float,
        swing_q: np.ndarray,
        swing_qd: np.ndarray,
    ) -> None:
        """Write qpos/qvel of ``data`` so the stance leg has ``pose`` (others as given)."""
        lay, m = self.lay, self.model
        d = self.data
        d.qpos[:] = data.qpos
        st, sw = lay.legs[stance], lay.legs[1 - stance]
        d.qpos[st.hip_q] = hip_q
        d.qpos[[sw.hip_q, sw.leg_q, sw.ankle_q]] = swing_q
        dofs = self._unknowns(stance)
        qadr = [_dof_to_qpos(m, v) for v in dofs]
        for _ in range(30):
            res, jac = self._residual_and_jac(d, stance, pose)
            if np.max(np.abs(res)) < 1e-12:
                break
            d.qpos[qadr] += np.linalg.solve(jac[:, dofs], res)
        else:
            raise BallwalkError("ball-walker state placement did not converge")
        res, jac = self._residual_and_jac(d, stance, pose)
        qvel = np.zeros(m.nv)
        qvel[[sw.hip_v, sw.leg_v, sw.ankle_v]] = swing_qd
        target = np.array(
            [
                pose.cdot[0],
                pose.cdot[1],
                pose.phidot,
                pose.pmdot[0],
                pose.pmdot[1],
                pose.padot[0],
                pose.padot[1],
                pose.alphadot,
            ]
        )
        qvel[dofs] = np.linalg.solve(jac[:, dofs], target - jac @ qvel)
        data.qpos[:] = d.qpos
        data.qvel[:] = qvel


def _dof_to_qpos(model: mujoco.MjModel, dof: int) -> int:
    joint = model.dof_jntid[dof]
    return int(model.jnt_qposadr[joint] + (dof - model.jnt_dofadr[joint]))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# --- controller pieces -------------------------------------------------------------------------


@dataclass(frozen=True)
class Actuation:
    """Actuator and equality indices per leg: ankle motor, leg-force motor, hip motor, locks."""

    ankle: tuple[int, int]
    leg: tuple[int, int]
    hip: tuple[int, int]
    lock_hip: tuple[int, int]
    gear_ankle: tuple[float, float]
    gear_leg: tuple[float, float]
    gear_hip: tuple[float, float]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> Actuation:
        def ids(accessor: Callable[[str], Any], kind: str, pattern: str) -> tuple[int, int]:
            a, b = (named_id(accessor, kind, pattern.format(s)) for s in LEGS)
            return a, b

        ankle = ids(model.actuator, "actuator", "ankle_{}_motor")
        leg = ids(model.actuator, "actuator", "leg_{}_force")
        hip = ids(model.actuator, "actuator", "hip_{}_motor")
        lock = ids(model.equality, "equality", "lock_hip_{}")

        def gear(pair: tuple[int, int]) -> tuple[float, float]:
            return float(model.actuator_gear[pair[0]][0]), float(model.actuator_gear[pair[1]][0])

        return cls(ankle, leg, hip, lock, gear(ankle), gear(leg), gear(hip))


class StanceLQR:
    """Stance law u = K (x* - x), x* = 0 (eq. (3)) with the nominal K; u = [tau2, f].

    The leg actuator adds the static support force m2 g of the nominal model to f (with a
    swing leg in the model, ``--swing-mass lumped``: (m2 + m_swing) g; the caller's m2_g), as the
    linear model's f is the deviation from it. tau2 acts on theta2 = b - alpha.
    """

    def __init__(self, K: np.ndarray, m2_g: float, layout: Layout, act: Actuation) -> None:
        self.K = np.asarray(K, dtype=float)
        self.m2_g = float(m2_g)
        self.lay = layout
        self.act = act
        # per stance leg: (ankle actuator, scale), (leg actuator, scale)
        self._map = [
            (
                act.ankle[s],
                layout.legs[s].ankle_sign / act.gear_ankle[s],
                act.leg[s],
                layout.legs[s].leg_sign / act.gear_leg[s],
            )
            for s in (0, 1)
        ]

    def command(self, x: np.ndarray, noise: float = 0.0) -> np.ndarray:
        """u = [tau2 (N m), f (N)] = -K x, plus ankle-torque noise (N m)."""
        u = self.K @ x
        np.negative(u, out=u)
        u[0] += noise
        return u

    def apply(self, data: mujoco.MjData, stance: int, u: np.ndarray) -> None:
        """Write the stance leg's ankle torque and leg force (static support added) to ctrl.

        The generalized force on q_ankle is tau2 d theta2 / d q_ankle (theta2 = sign q_ankle)."""
        ia, sa, il, sl = self._map[stance]
        ctrl = data.ctrl
        ctrl[ia] = u[0] * sa
        ctrl[il] = (self.m2_g + u[1]) * sl


def leg_coordinates(
    model: mujoco.MjModel, data: mujoco.MjData, layout: Layout, leg: int, L0: float
) -> tuple[np.ndarray, np.ndarray]:
    """Collision-model coordinates of a leg, q = [x, y, alpha, theta2, l] (ankle relative to
    the cylinder centre, foot angle, ankle angle, leg change) and its world rates qdot."""
    v = np.zeros(6)
    foot, torso, cyl = layout.legs[leg].foot, layout.torso, layout.cylinder
    pa, pm, c = data.xpos[foot], data.xipos[torso], data.xpos[cyl]
    alpha = planar_angle(data.xmat[foot])
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, foot, v, 0)
    adot, avx, avz = v[1], v[3], v[5]
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, torso, v, 0)
    dx, dz = pm[0] - pa[0], pm[2] - pa[2]
    ddx, ddz = v[3] - avx, v[5] - avz
    L2 = dx * dx + dz * dz
    L = math.sqrt(L2)
    b = math.atan2(dx, dz)
    bd = (dz * ddx - dx * ddz) / L2
    q = np.array([pa[0] - c[0], pa[2] - c[2], alpha, b - alpha, L - L0])
    qd = np.array([avx, avz, adot, bd - adot, (dx * ddx + dz * ddz) / L])
    return q, qd


# SwingServo.spec: (t0, t1) of the plan (s), the lift (m), the swing leg's slide sign, the
# exponent 2 of the lift's (1 - s)^2 (read from data so LLVM keeps Python's pow call), gears
SERVO_T0, SERVO_T1, SERVO_LIFT, SERVO_SIGN, SERVO_TWO = range(5)
SERVO_GEAR = 5  # hip, slide, ankle motor gears at SERVO_GEAR + 0..2


@numba.njit(cache=True)
def servo_reference(coef, spec, t, ref):
    """``SwingServo.reference`` into ref (3, 3): rows q, qd, qdd of the swing joints (hip,
    slide, ankle) at time t (s) from the quintic coefficients coef (3, 6) in
    s = (t - t0) / (t1 - t0) (clamped to [0, 1]; ``numerics.quintic_derivatives``' Horner
    sums), the slide shortened by lift * 16 s^2 (1 - s)^2 (zero rate at both ends)."""
    t0 = spec[SERVO_T0]
    D = spec[SERVO_T1] - t0
    s = min(max((t - t0) / D, 0.0), 1.0)
    for j in range(3):
        c0, c1, c2, c3, c4, c5 = (
            coef[j, 0],
            coef[j, 1],
            coef[j, 2],
            coef[j, 3],
            coef[j, 4],
            coef[j, 5],
        )
        ref[0, j] = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
        ref[1, j] = (c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))) / D
        ref[2, j] = (2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))) / (D * D)
    bump = 16.0 * s * s * (1 - s) ** spec[SERVO_TWO]
    dbump = 32.0 * s * (1 - s) * (1 - 2 * s) / D
    ddbump = 32.0 * (1 - 6 * s + 6 * s * s) / (D * D)
    lift = spec[SERVO_SIGN] * spec[SERVO_LIFT]
    ref[0, 1] -= lift * bump
    ref[1, 1] -= lift * dbump
    ref[2, 1] -= lift * ddbump


@numba.njit(cache=True)
def servo_command(coef, spec, gains, ids, qpos, qvel, qfrc_bias, ctrl, t, ref):
    """``SwingServo.apply`` of an active plan: the swing leg's hip, slide and ankle ctrl at
    time t (s), PD on the reference (``servo_reference`` into the scratch ref (3, 3)) with
    MuJoCo's bias force and the reference acceleration as feedforward. gains (3, 3): rows
    kp, kd, inertia; ids: qpos addresses (3), dof addresses (3), actuators (3)."""
    servo_reference(coef, spec, t, ref)
    for j in range(3):
        q, v = qpos[ids[j]], qvel[ids[3 + j]]
        tau = gains[0, j] * (ref[0, j] - q) + gains[1, j] * (ref[1, j] - v)
        tau = tau + qfrc_bias[ids[3 + j]] + gains[2, j] * ref[2, j]
        ctrl[ids[6 + j]] = tau / spec[SERVO_GEAR + j]


class SwingServo:
    """Swing-leg servo: quintic joint references (hip, slide, ankle) from the lift-off state to
    the touchdown pose and velocity at time t1, with a lift of the foot mid-swing; PD with
    MuJoCo's bias force and the reference acceleration as feedforward (``servo_command``,
    compiled: the contact swing's compiled loop runs the same code).

    Gains: Kp = I w^2, Kd = 2 I w per joint with I the leg's inertia about that joint
    (m1 L0^2 + I1 at the hip, m1 on the slide, I1 at the ankle), w in rad/s.
    """

    def __init__(
        self,
        layout: Layout,
        act: Actuation,
        m1: float,
        I1: float,
        L0: float,
        omega: float = 60.0,
        lift: float = 0.04,
    ) -> None:
        self.lay = layout
        self.act = act
        self.inertia = np.array([m1 * L0 * L0 + I1, m1, I1])
        self.kp = self.inertia * omega * omega
        self.kd = 2.0 * self.inertia * omega
        self.gains = np.array([self.kp, self.kd, self.inertia])
        self.lift = lift
        self.coef = np.zeros((3, 6))  # per joint: c0..c5 in s = (t - t0) / (t1 - t0)
        self.spec = np.zeros(SERVO_GEAR + 3)
        self.ids = np.zeros(9, dtype=np.int64)
        self._ref = np.zeros((3, 3))
        self.leg = 1
        self.t0, self.t1 = 0.0, 1.0
        self.active = False

    def plan(
        self,
        leg: int,
        t0: float,
        q0: np.ndarray,
        qd0: np.ndarray,
        t1: float,
        q1: np.ndarray,
        qd1: np.ndarray,
    ) -> None:
        """Quintic per joint with zero end accelerations (times in s, joint units)."""
        self.leg, self.t0, self.t1 = leg, float(t0), float(max(t1, t0 + 1e-3))
        D = self.t1 - self.t0
        for j, (a, ad, b, bd) in enumerate(zip(q0, qd0, q1, qd1)):
            self.coef[j] = quintic_zero_accel(a, ad * D, b, bd * D)
        L, act = self.lay.legs[leg], self.act
        sign = L.leg_sign
        gears = (act.gear_hip[leg], act.gear_leg[leg], act.gear_ankle[leg])
        self.spec[:] = (self.t0, self.t1, self.lift, sign, 2.0, *gears)
        self.ids[:] = (
            L.hip_q,
            L.leg_q,
            L.ankle_q,
            L.hip_v,
            L.leg_v,
            L.ankle_v,
            act.hip[leg],
            act.leg[leg],
            act.ankle[leg],
        )
        self.active = True

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) of the swing joints at time t (clamped to the plan's interval)."""
        ref = np.zeros((3, 3))
        servo_reference(self.coef, self.spec, float(t), ref)
        return ref[0], ref[1], ref[2]

    def apply(self, data: mujoco.MjData, t: float) -> None:
        """Write the swing leg's hip, slide and ankle commands to ctrl."""
        act, leg = self.act, self.leg
        if not self.active:
            data.ctrl[act.hip[leg]] = data.ctrl[act.leg[leg]] = data.ctrl[act.ankle[leg]] = 0.0
            return
        servo_command(
            self.coef,
            self.spec,
            self.gains,
            self.ids,
            data.qpos,
            data.qvel,
            data.qfrc_bias,
            data.ctrl,
            float(t),
            self._ref,
        )
