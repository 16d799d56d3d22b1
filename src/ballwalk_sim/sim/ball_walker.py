"""The ball walker in full MuJoCo: the planned cyclic gait with the LQR stance law, the swing
leg and the impact-time reset, against the linear model's prediction.

Two swing-leg modes (every result says which):

``kinematic``
    The swing leg is massless (foot mass 1e-5 kg) and driven kinematically by joint equalities;
    its sole does not collide. MuJoCo carries the contact-rich single support (cylinder rolling
    on the floor, the stance sole rolling on the cylinder, the stance hip locked); at the step
    time T the impact is applied from the collision model (``solve_impact``) on the measured
    pre-impact state and the new stance leg is placed at the touchdown pose with the post-impact
    velocities. This is exactly the paper's model assumption, simulated with real contacts.
``contact``
    A real swing foot (m1), a servoed swing leg that reaches the reset's touchdown pose and
    velocity at T, and a real MuJoCo impact; support exchange when the swing sole's contact
    appears.

Frames: MuJoCo x forward, z up (the spec's y); clockwise angles = positive about +y.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from ballwalk_sim.control.ball_walker import (
    LEGS,
    Actuation,
    Layout,
    Observer,
    Placer,
    StanceLQR,
    planar_angle,
    world_pose,
)
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Plant, compile_spec
from ballwalk_sim.sim.result import (
    DIVERGED,
    FALL,
    TraceRecorder,
)
from ballwalk_sim.sim.scenario import Scenario

WALKER = "ball-walker"
STATE_NAMES = ("theta0", "theta1", "theta2", "l", "theta0dot", "theta1dot", "theta2dot", "ldot")
SWING_MODES = ("kinematic", "contact")

MASSLESS_MASS = 1e-5  # kg, kinematic swing foot
MASSLESS_INERTIA = 1e-7  # kg m^2
FALL_LUMP_HEIGHT = 0.5  # fall: lump mass less than r0 + this * L0 above the cylinder centre
OFF_SOLE_TIME = 0.02  # s the rolling contact may sit beyond the sole before it is a fall
NO_CONTACT_TIME = 0.01  # s without a stance sole-cylinder contact before it is a fall
SLIP_TOL = 5e-3  # m of accumulated slip per step at either contact before it is a slip
DIVERGE_STATE = 1.5  # |theta_i| (rad) beyond which the run diverged
DIVERGE_LEG = 0.3  # |l| (m) beyond which the run diverged


@dataclass(frozen=True)
class RunOptions:
    """What one MuJoCo rollout of the ball walker needs beyond the plant."""

    swing: str = "kinematic"
    speed: float = 0.2  # rad/s desired mean rolling speed of the plan
    step_time: float = 0.5  # s
    reset: bool = True  # Section V reset at every impact
    bounded: bool = True  # bounded-qc- plan
    steps: int = 100
    noise_sigma: float = 0.0  # N m ankle-torque noise per control period
    seed: int = 0
    push: tuple[int, float] | None = None  # (step, impulse N s on the torso, +x)
    init_perturbation: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_scenario(cls, s: Scenario) -> RunOptions:
        o = dict(s.options)
        swing = str(o.get("swing", "kinematic"))
        if swing not in SWING_MODES:
            raise BallwalkError(f"--swing must be one of {', '.join(SWING_MODES)}, got '{swing}'")
        for k in s.init_perturbation:
            if k not in STATE_NAMES:
                raise BallwalkError(
                    f"unknown init perturbation '{k}' (known: {', '.join(STATE_NAMES)})"
                )
        if s.steps < 1:
            raise BallwalkError(f"--steps must be >= 1, got {s.steps}")
        if s.noise_sigma < 0:
            raise BallwalkError(f"--noise must be >= 0, got {s.noise_sigma}")
        speed, step_time = float(o.get("speed", 0.2)), float(o.get("step_time", 0.5))
        if not step_time > 0:
            raise BallwalkError(f"step time must be positive, got {step_time}")
        return cls(
            swing=swing,
            speed=speed,
            step_time=step_time,
            reset=bool(o.get("reset", True)),
            bounded=bool(o.get("bounded", True)),
            steps=int(s.steps),
            noise_sigma=float(s.noise_sigma),
            seed=int(s.seed),
            push=None if s.push is None else (int(s.push.step), float(s.push.impulse)),
            init_perturbation={k: float(v) for k, v in s.init_perturbation.items()},
        )


# --- model variants ------------------------------------------------------------------------------


def prepare_spec(spec: mujoco.MjSpec, swing_mode: str, massless_leg: int | None) -> mujoco.MjSpec:
    """A copy of the plant spec made ready for a run (the MJCF's parameters are untouched).

    Adds what the controller needs if the MJCF lacks it (hip motors for the swing servo;
    for the kinematic mode, joint equalities ``swing_leg_*`` / ``swing_ankle_*`` that drive the
    swing leg's slide and ankle, the hip being driven by ``lock_hip_*``); makes the hip locks
    as stiff as the contacts (solref = (2 timestep, 1)); in the kinematic variant for stance leg
    ``1 - massless_leg`` the swing foot gets a negligible mass and its sole no collision.
    """
    s = spec.copy()
    dt = float(s.option.timestep)
    names = {a.name for a in s.actuators}
    for leg in LEGS:
        if f"hip_{leg}_motor" not in names:
            s.add_actuator(
                name=f"hip_{leg}_motor", target=f"hip_{leg}", trntype=mujoco.mjtTrn.mjTRN_JOINT
            )
        s.equality(f"lock_hip_{leg}").solref = [2.0 * dt, 1.0]
    if swing_mode == "kinematic":
        eq_names = {e.name for e in s.equalities}
        for leg in LEGS:
            for joint in ("leg", "ankle"):
                name = f"swing_{joint}_{leg}"
                if name in eq_names:
                    continue
                e = s.add_equality()
                e.name = name
                e.type = mujoco.mjtEq.mjEQ_JOINT
                e.name1 = f"{joint}_{leg}"
                e.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
                e.active = False
                e.solref = [2.0 * dt, 1.0]
        if massless_leg is not None:
            foot = s.body(f"foot_{LEGS[massless_leg]}")
            foot.mass = MASSLESS_MASS
            foot.inertia = [MASSLESS_INERTIA] * 3
            foot.explicitinertial = True
            sole = s.geom(f"sole_{LEGS[massless_leg]}")
            sole.contype = 0
            sole.conaffinity = 0
    return s


def build_models(plant: Plant, swing_mode: str) -> list[mujoco.MjModel]:
    """Compiled models indexed by stance leg (0 = a, 1 = b); one shared model in contact mode."""
    if swing_mode == "kinematic":
        return [
            compile_spec(prepare_spec(plant.spec, swing_mode, 1 - st), plant.source)
            for st in (0, 1)
        ]
    model = compile_spec(prepare_spec(plant.spec, swing_mode, None), plant.source)
    return [model, model]


# --- per-step monitoring ---------------------------------------------------------------------


class StepMonitor:
    """Accumulates one step's records at the control rate (contacts, sole use, energy)."""

    def __init__(
        self, model: mujoco.MjModel, layout: Layout, r0: float, l_heel: float, l_toe: float
    ) -> None:
        self.model = model
        self.lay = layout
        self.r0 = r0
        self.l_heel = l_heel
        self.l_toe = l_toe
        self._f = np.zeros(6)
        self.start(0.0)

    def start(self, t: float) -> None:
        self.t_start = t
        self.theta1_min = math.inf
        self.theta1_max = -math.inf
        self.contact_min = math.inf
        self.contact_max = -math.inf
        self.use_floor = 0.0
        self.use_sole = 0.0
        self.energy = 0.0
        self.off_sole_since: float | None = None
        self.no_contact_since: float | None = None
        self.on_sole = True
        self.samples = 0

    def sample(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        stance: int,
        x: np.ndarray,
        tau2: float,
        period: float,
    ) -> str | None:
        """Record one control period; returns a failure message (fall) or None."""
        self.samples += 1
        lay = self.lay
        t = float(data.time)
        th1 = float(x[1])
        self.theta1_min = min(self.theta1_min, th1)
        self.theta1_max = max(self.theta1_max, th1)
        self.energy += tau2 * tau2 * period
        # rolling contact point on the sole (spec: r0 theta1 ahead of the ankle)
        s = self.r0 * th1
        if s < -self.l_heel or s > self.l_toe:
            self.on_sole = False
            if self.off_sole_since is None:
                self.off_sole_since = t
            elif t - self.off_sole_since > OFF_SOLE_TIME:
                return f"contact point off the sole (r0 theta1 = {s:.3f} m) at t = {t:.3f} s"
        else:
            self.off_sole_since = None
        sole = lay.legs[stance].foot
        sole_geom = lay.legs[stance].sole
        cyl = lay.cylinder_geom
        floor = lay.floor
        fz = fx = 0.0  # floor: normal (z) and tangential (x) force sums
        sn = st = 0.0  # stance sole: along the foot's z and x axes
        mu_floor = mu_sole = 1.0
        n_sole = 0
        xm = data.xmat[sole]
        ax, az = (xm[0], xm[6]), (xm[2], xm[8])  # foot x and z axes (world x, z comps)
        pf = data.xpos[sole]
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            pair = {g1, g2}
            if cyl not in pair:
                continue
            mujoco.mj_contactForce(model, data, i, self._f)
            fr = c.frame
            # world force (up to sign; the ratios use magnitudes)
            wx = fr[0] * self._f[0] + fr[3] * self._f[1] + fr[6] * self._f[2]
            wz = fr[2] * self._f[0] + fr[5] * self._f[1] + fr[8] * self._f[2]
            if floor in pair:
                fz += wz
                fx += wx
                mu_floor = float(c.friction[0])
            elif sole_geom in pair:
                n_sole += 1
                sn += wx * az[0] + wz * az[1]
                st += wx * ax[0] + wz * ax[1]
                mu_sole = float(c.friction[0])
                local = (c.pos[0] - pf[0]) * ax[0] + (c.pos[2] - pf[2]) * ax[1]
                self.contact_min = min(self.contact_min, local)
                self.contact_max = max(self.contact_max, local)
        if abs(fz) > 1e-9:
            self.use_floor = max(self.use_floor, abs(fx) / (mu_floor * abs(fz)))
        if abs(sn) > 1e-9:
            self.use_sole = max(self.use_sole, abs(st) / (mu_sole * abs(sn)))
        if n_sole == 0:
            if self.no_contact_since is None:
                self.no_contact_since = t
            elif t - self.no_contact_since > NO_CONTACT_TIME:
                return f"stance foot left the cylinder at t = {t:.3f} s"
        else:
            self.no_contact_since = None
        return None


def _check_state(
    data: mujoco.MjData, lay: Layout, x: np.ndarray, r0: float, L0: float
) -> tuple[str, str] | None:
    """(status, message) for a divergence or a fallen lump mass, else None."""
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        return DIVERGED, f"non-finite state at t = {data.time:.3f} s"
    if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
        return DIVERGED, f"MuJoCo reported an unstable acceleration at t = {data.time:.3f} s"
    if np.any(np.abs(x[:3]) > DIVERGE_STATE) or abs(x[3]) > DIVERGE_LEG:
        return DIVERGED, f"state left the linear model's range at t = {data.time:.3f} s"
    h = data.xipos[lay.torso][2] - data.xpos[lay.cylinder][2]
    if h < r0 + FALL_LUMP_HEIGHT * L0:
        return (
            FALL,
            f"lump mass fell ({h:.3f} m above the cylinder centre) at t = {data.time:.3f} s",
        )
    return None


# --- the run ---------------------------------------------------------------------------------


@dataclass
class Theory:
    """The controller's nominal model and what it derives: K, Phi(T), the plan."""

    p_nom: Any  # BallWalkerParams of the unmodified MJCF
    p_plant: Any  # BallWalkerParams of the (possibly perturbed) plant
    cspec: Any  # BallWalkerSpec
    K: np.ndarray
    plan: Any  # GaitPlan
    x0: np.ndarray  # the plan's initial state (best exact optimum)
    qc_minus: np.ndarray  # its pre-impact swing velocity
    phi_T: np.ndarray  # Phi(T) of the nominal closed loop


class BallWalkerRun:
    """One MuJoCo rollout of the ball walker (either swing mode)."""

    def __init__(
        self, plant: Plant, theory: Theory, opts: RunOptions, record_trace: bool = False
    ) -> None:
        self.plant = plant
        self.th = theory
        self.opts = opts
        self.models = build_models(plant, opts.swing)
        self.m = self.models[0]
        self.d = mujoco.MjData(self.m)
        self.lay = Layout.from_model(self.m)
        self.act = Actuation.from_model(self.m)
        pn, pp = theory.p_nom, theory.p_plant
        self.obs = Observer(self.m, self.lay, pp.r0, pp.L0)
        self.placer = Placer(self.m, self.lay)
        self.lqr = StanceLQR(theory.K, pn.m2 * pn.g, self.lay, self.act)
        self.monitor = StepMonitor(self.m, self.lay, pp.r0, pp.l_heel, pp.l_toe)
        self.dt = float(self.m.opt.timestep)
        period = float(theory.cspec.walk.control_period)
        self.nsub = max(1, round(period / self.dt))
        self.period = self.nsub * self.dt
        self.n_ctrl = round(opts.step_time / self.period)
        self.rng = np.random.default_rng(opts.seed)
        self.recorder = TraceRecorder() if record_trace else None
        self.swing_eq = {
            (leg, j): mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_EQUALITY, f"swing_{j}_{s}")
            for leg, s in enumerate(LEGS)
            for j in ("leg", "ankle")
        }
        self.stance = 0
        self.hip_lock = 0.0
        self.swing_from = np.zeros(3)
        self.swing_to = np.zeros(3)

    # -- state helpers --------------------------------------------------------------------------

    def _leg_q(self, leg: int) -> np.ndarray:
        L = self.lay.legs[leg]
        return self.d.qpos[[L.hip_q, L.leg_q, L.ankle_q]].copy()

    def _torso_angle(self) -> float:
        return planar_angle(self.d.xmat[self.lay.torso])

    def _set_model(self, stance: int) -> None:
        """Switch to the variant for this stance leg and set the equalities (locks)."""
        self.stance = stance
        self.m = self.models[stance]
        m, d, act = self.m, self.d, self.act
        sw = 1 - stance
        d.eq_active[:] = 0
        d.eq_active[act.lock_hip[stance]] = 1
        m.eq_data[act.lock_hip[stance], 0] = self.hip_lock
        if self.opts.swing == "kinematic":
            d.eq_active[act.lock_hip[sw]] = 1
            for j in ("leg", "ankle"):
                d.eq_active[self.swing_eq[(sw, j)]] = 1
        d.ctrl[:] = 0.0

    def _swing_targets(self, tau: float) -> None:
        """Kinematic swing leg: joint targets blended from lift-off to touchdown, with a lift."""
        if self.opts.swing != "kinematic":
            return
        s = 0.5 - 0.5 * math.cos(math.pi * min(max(tau, 0.0), 1.0))
        q = (1.0 - s) * self.swing_from + s * self.swing_to
        q[1] -= (
            0.05
            * math.sin(math.pi * min(max(tau, 0.0), 1.0))
            * self.lay.legs[1 - self.stance].leg_sign
        )
        sw = 1 - self.stance
        m = self.m
        m.eq_data[self.act.lock_hip[sw], 0] = q[0]
        m.eq_data[self.swing_eq[(sw, "leg")], 0] = q[1]
        m.eq_data[self.swing_eq[(sw, "ankle")], 0] = q[2]

    def _nominal_touchdown_joints(self, x_start: np.ndarray) -> np.ndarray:
        """Swing joints (hip, slide, ankle) at the planned touchdown (plan x0 on the predicted
        end state of this step): only shapes the massless leg's path in kinematic mode."""
        xf = self.th.phi_T @ x_start
        b_f = float(np.sum(xf[:3]))
        psi = b_f - self.hip_lock
        x0 = self.th.x0
        L = self.lay.legs[1 - self.stance]
        return np.array([float(np.sum(x0[:3])) - psi, x0[3] * L.leg_sign, x0[2] / L.ankle_sign])

    def place(
        self, stance: int, x: np.ndarray, c: np.ndarray, phi: float, cdot: np.ndarray | None = None
    ) -> None:
        """Put leg ``stance`` in linear state ``x`` on the cylinder (centre c, rotation phi)."""
        p = self.th.p_plant
        pose = world_pose(x, c, phi, p.r0, p.L0, cdot)
        swing_q = self._leg_q(1 - stance)
        self.placer.place(self.d, stance, pose, self.hip_lock, swing_q, np.zeros(3))

    # -- phases ---------------------------------------------------------------------------------

    def _control_period(self, step: int, k: int, tau: float) -> tuple[str, str] | None:
        """One control period: observe, check, command, step the physics (nsub steps)."""
        m, d, st = self.m, self.d, self.stance
        mujoco.mj_step1(m, d)
        x = self.obs.leg_state(d, st)
        fail = _check_state(d, self.lay, x, self.th.p_plant.r0, self.th.p_plant.L0)
        if fail is not None:
            return fail
        noise = self.rng.normal(0.0, self.opts.noise_sigma) if self.opts.noise_sigma > 0 else 0.0
        u = self.lqr.command(x, noise)
        msg = self.monitor.sample(m, d, st, x, float(u[0]), self.period)
        if msg is not None:
            return FALL, msg
        self.lqr.apply(d, st, u)
        self._swing_targets(tau)
        push = self.opts.push
        kick = push is not None and push[0] == step and k == 0
        if kick:
            d.xfrc_applied[self.lay.torso, 0] = push[1] / self.dt
        mujoco.mj_step2(m, d)
        if kick:
            d.xfrc_applied[self.lay.torso, 0] = 0.0
        if self.nsub > 1:
            mujoco.mj_step(m, d, self.nsub - 1)
        if self.recorder is not None:
            self.recorder.maybe_record(float(d.time), d.qpos, step)
        return None

    def stance_phase(self, step: int) -> tuple[str, str] | None:
        """Single support for the step time T (kinematic) under the LQR law."""
        self.monitor.start(float(self.d.time))
        for k in range(self.n_ctrl):
            fail = self._control_period(step, k, (k + 1) / self.n_ctrl)
            if fail is not None:
                return fail
        mujoco.mj_step1(self.m, self.d)  # fresh kinematics of the end-of-step state
        return None

    def cylinder_state(self) -> tuple[np.ndarray, float]:
        """Cylinder centre (x, z) and rotation (rad, clockwise positive)."""
        d, lay = self.d, self.lay
        c = d.xpos[lay.cylinder]
        return np.array([c[0], c[2]]), float(d.qpos[self._cyl_rot_q])

    @functools.cached_property
    def _cyl_rot_q(self) -> int:
        m = self.m
        body = self.lay.cylinder
        for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                return int(m.jnt_qposadr[j])
        raise BallwalkError("cylinder has no hinge joint")

    @functools.cached_property
    def _cyl_x_q(self) -> int:
        m = self.m
        body = self.lay.cylinder
        for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and abs(m.jnt_axis[j][0]) > 0.5:
                return int(m.jnt_qposadr[j])
        raise BallwalkError("cylinder has no x slide joint")

    def mechanical_energy(self) -> float:
        """Kinetic + gravitational potential energy of the whole MuJoCo system (J)."""
        mujoco.mj_energyPos(self.m, self.d)
        mujoco.mj_energyVel(self.m, self.d)
        return float(self.d.energy[0] + self.d.energy[1])


# --- the linear model read back from MuJoCo ------------------------------------------------------


def linear_model_from_mujoco(plant: Plant, h: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """M and G of eq. (1) pulled back from MuJoCo at the upright state (kinematic variant).

    theta -> qpos is the spec's rolling kinematics (``Placer``), J = dqvel/dthetadot;
    M = J^T M_mj J with MuJoCo's mass matrix; G = d/dtheta (J^T g_mj) - the static leg force's
    term, g_mj = qfrc_bias at zero velocity (gravity), by central differences (step h).
    """
    m = build_models(plant, "kinematic")[0]
    d = mujoco.MjData(m)
    lay = Layout.from_model(m)
    p = _params_from_model(m)
    placer = Placer(m, lay)
    c = np.array([0.0, p.r0])

    def put(theta: np.ndarray, rates: np.ndarray) -> None:
        x = np.concatenate([theta, rates])
        placer.place(d, 0, world_pose(x, c, 0.0, p.r0, p.L0), 0.0, np.zeros(3), np.zeros(3))

    def jac(theta: np.ndarray) -> np.ndarray:
        cols = []
        for i in range(4):
            e = np.zeros(4)
            e[i] = 1.0
            put(theta, e)
            cols.append(d.qvel.copy())
        return np.array(cols).T

    def grad_v(theta: np.ndarray) -> np.ndarray:
        J = jac(theta)
        put(theta, np.zeros(4))
        mujoco.mj_forward(m, d)
        # dV/dtheta minus the work of the static leg force m2 g on l
        return J.T @ d.qfrc_bias - np.array([0.0, 0.0, 0.0, p.m2 * p.g])

    zero = np.zeros(4)
    J = jac(zero)
    put(zero, np.zeros(4))
    mujoco.mj_forward(m, d)
    Mmj = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, Mmj)
    M = J.T @ Mmj @ J
    G = np.zeros((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        G[:, i] = (grad_v(e) - grad_v(-e)) / (2.0 * h)
    return M, 0.5 * (G + G.T)


def _params_from_model(model: mujoco.MjModel):
    from ballwalk_sim.theory.ball_walker.params import BallWalkerParams

    return BallWalkerParams.from_model(model)
