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
import time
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
    SwingServo,
    leg_coordinates,
    planar_angle,
    world_pose,
)
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Plant, compile_spec, load_plant
from ballwalk_sim.sim.result import (
    DIVERGED,
    ERROR,
    FALL,
    NO_GAIT,
    OK,
    SLIP,
    RolloutResult,
    TraceRecorder,
)
from ballwalk_sim.sim.scenario import Scenario

WALKER = "ball-walker"
STATE_NAMES = ("theta0", "theta1", "theta2", "l", "theta0dot", "theta1dot", "theta2dot", "ldot")
SWING_MODES = ("kinematic", "contact")
PLAN_MODELS = ("linear", "nonlinear")

MASSLESS_MASS = 1e-5  # kg, kinematic swing foot
MASSLESS_INERTIA = 1e-7  # kg m^2
FALL_LUMP_HEIGHT = 0.5  # fall: lump mass less than r0 + this * L0 above the cylinder centre
OFF_SOLE_TIME = 0.02  # s the rolling contact may sit beyond the sole before it is a fall
NO_CONTACT_TIME = 0.01  # s without a stance sole-cylinder contact before it is a fall
SLIP_TOL = 5e-3  # m of accumulated slip per step at either contact before it is a slip
DIVERGE_STATE = 1.5  # |theta_i| (rad) beyond which the run diverged
DIVERGE_LEG = 0.3  # |l| (m) beyond which the run diverged
MONITOR_EVERY = 5  # control periods between contact / finiteness checks
BIAS_WINDOW = 5  # steps averaged by the reset's speed correction
# friction use |f_t| / (mu f_n) of a contact pair is recorded only above this normal force (N):
# a contact that is just forming or about to open has a meaningless ratio (the stance sole
# carries ~640 N, the floor ~2200 N)
MIN_NORMAL_FORCE = 20.0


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
    # reset's speed constraint (36) corrected by the measured per-step roll bias of the linear
    # prediction (mean over the last steps); False = the paper's reset
    speed_correction: bool = False
    starts: int | None = None  # random starts of the plan (None: the plan cache's default)
    # bounds on qc- and the impulses in the reset (41) and the impact: None = as the plan;
    # True with an unbounded plan = the paper-literal x0 reached by bounded swing velocities
    reset_bounded: bool | None = None
    control_period: float | None = None  # s (None: the controller spec's walk.control_period)
    # model the plan (33) is cyclic on, and that predicts the stance end state for the swing
    # leg: "linear" (the paper's Phi(T)) or "nonlinear" (the rigid nonlinear single-support
    # model under the same LQR, theory nonlinear_gait, continued from the linear optima).
    # The Section V reset (reset on) still predicts with the linear model either way.
    plan_model: str = "linear"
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
        plan_model = str(o.get("plan_model", "linear"))
        if plan_model not in PLAN_MODELS:
            raise BallwalkError(
                f"--plan-model must be one of {', '.join(PLAN_MODELS)}, got '{plan_model}'"
            )
        speed, step_time = float(o.get("speed", 0.2)), float(o.get("step_time", 0.5))
        if not step_time > 0:
            raise BallwalkError(f"step time must be positive, got {step_time}")
        return cls(
            swing=swing,
            speed=speed,
            step_time=step_time,
            reset=bool(o.get("reset", True)),
            speed_correction=bool(o.get("speed_correction", False)),
            reset_bounded=None if o.get("reset_bounded") is None else bool(o["reset_bounded"]),
            starts=None if o.get("starts") is None else int(o["starts"]),
            control_period=None if o.get("control_period") is None else float(o["control_period"]),
            bounded=bool(o.get("bounded", True)),
            plan_model=plan_model,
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
        """Record one control period; returns a failure message (fall) or None.

        theta1, the energy and the contact point's position on the sole (r0 theta1) every
        period; the MuJoCo contacts are sampled by ``sample_contacts``."""
        self.samples += 1
        th1 = float(x[1])
        if th1 < self.theta1_min:
            self.theta1_min = th1
        if th1 > self.theta1_max:
            self.theta1_max = th1
        self.energy += tau2 * tau2 * period
        # rolling contact point on the sole (spec: r0 theta1 ahead of the ankle)
        t = float(data.time)
        s = self.r0 * th1
        if s < -self.l_heel or s > self.l_toe:
            self.on_sole = False
            if self.off_sole_since is None:
                self.off_sole_since = t
            elif t - self.off_sole_since > OFF_SOLE_TIME:
                return f"contact point off the sole (r0 theta1 = {s:.3f} m) at t = {t:.3f} s"
        else:
            self.off_sole_since = None
        return None

    def sample_contacts(
        self, model: mujoco.MjModel, data: mujoco.MjData, stance: int
    ) -> str | None:
        """Contacts of the last physics step (call before ``mj_step1``: after it the contact
        list is new but ``efc_force`` still belongs to the previous one): friction-cone use,
        contact point on the sole, loss of the stance contact."""
        lay = self.lay
        t = float(data.time)
        sole = lay.legs[stance].foot
        sole_geom = lay.legs[stance].sole
        cyl = lay.cylinder_geom
        floor = lay.floor
        n_sole = 0
        xm = data.xmat[sole]
        ax = (xm[0], xm[6])  # foot x axis (world x, z components)
        pf = data.xpos[sole]
        f = self._f
        # per pair (floor-cylinder, sole-cylinder): sums of normal and tangential force in the
        # contact frame (the points of one pair share the normal, so their frames coincide)
        fl = [0.0, 0.0, 0.0]
        so = [0.0, 0.0, 0.0]
        mu_fl = mu_so = 1.0
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if cyl != g1 and cyl != g2:
                continue
            mujoco.mj_contactForce(model, data, i, f)
            if floor == g1 or floor == g2:
                acc, mu_fl = fl, float(c.friction[0])
            elif sole_geom == g1 or sole_geom == g2:
                acc, mu_so = so, float(c.friction[0])
                n_sole += 1
                local = (c.pos[0] - pf[0]) * ax[0] + (c.pos[2] - pf[2]) * ax[1]
                self.contact_min = min(self.contact_min, local)
                self.contact_max = max(self.contact_max, local)
            else:
                continue
            acc[0] += f[0]
            acc[1] += f[1]
            acc[2] += f[2]
        # friction-cone use |f_t| / (mu f_n) of each contact pair
        if fl[0] > MIN_NORMAL_FORCE:
            self.use_floor = max(self.use_floor, math.hypot(fl[1], fl[2]) / (mu_fl * fl[0]))
        if so[0] > MIN_NORMAL_FORCE:
            self.use_sole = max(self.use_sole, math.hypot(so[1], so[2]) / (mu_so * so[0]))
        if n_sole == 0:
            if self.no_contact_since is None:
                self.no_contact_since = t
            elif t - self.no_contact_since > NO_CONTACT_TIME:
                return f"stance foot left the cylinder at t = {t:.3f} s"
        else:
            self.no_contact_since = None
        return None


def _check_state(
    data: mujoco.MjData, lay: Layout, x: np.ndarray, r0: float, L0: float, full: bool = True
) -> tuple[str, str] | None:
    """(status, message) for a divergence or a fallen lump mass, else None.

    The cheap part (the observed state, NaN-safe) runs every control period, the rest
    (every qpos/qvel finite, MuJoCo's instability warning, lump height) when ``full``."""
    t0, t1, t2, l = float(x[0]), float(x[1]), float(x[2]), float(x[3])
    if not (
        abs(t0) <= DIVERGE_STATE
        and abs(t1) <= DIVERGE_STATE
        and abs(t2) <= DIVERGE_STATE
        and abs(l) <= DIVERGE_LEG
    ):
        if not all(math.isfinite(v) for v in x):
            return DIVERGED, f"non-finite state at t = {data.time:.3f} s"
        return DIVERGED, f"state left the linear model's range at t = {data.time:.3f} s"
    if not full:
        return None
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        return DIVERGED, f"non-finite state at t = {data.time:.3f} s"
    if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
        return DIVERGED, f"MuJoCo reported an unstable acceleration at t = {data.time:.3f} s"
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
    plan_model: str = "linear"  # "linear" | "nonlinear" (RunOptions.plan_model)
    step_time: float = 0.5  # s
    period: float = 1e-3  # s, control period of the nonlinear prediction (zero-order hold)

    def end_state(self, x: np.ndarray) -> np.ndarray:
        """The stance leg's predicted state one step time T after x, by the plan's model:
        Phi(T) x (linear) or the nonlinear single-support step (nominal model, u = -K x)."""
        if self.plan_model == "linear":
            return self.phi_T @ x
        from ballwalk_sim.theory.ball_walker.nonlinear_flow import step_flow

        return step_flow(self.p_nom, self.K, x, self.step_time, self.period, deriv=False).xf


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
        period = float(opts.control_period or theory.cspec.walk.control_period)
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
        self.t_step_start = 0.0
        self.roll_bias: list[float] = []
        self._partial: tuple[float, float] = (math.inf, -math.inf)
        self.servo = SwingServo(self.lay, self.act, pp.m1, pp.I1, pp.L0)
        self._sole_of = {self.lay.legs[i].sole: i for i in (0, 1)}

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
        xf = self.th.end_state(x_start)
        b_f = float(np.sum(xf[:3]))
        psi = b_f - self.hip_lock
        x0 = self.th.x0
        L = self.lay.legs[1 - self.stance]
        return np.array([float(np.sum(x0[:3])) - psi, x0[3] * L.leg_sign, x0[2] / L.ankle_sign])

    def place(
        self,
        stance: int,
        x: np.ndarray,
        c: np.ndarray,
        phi: float,
        cdot: np.ndarray | None = None,
        swing_q: np.ndarray | None = None,
    ) -> None:
        """Put leg ``stance`` in linear state ``x`` on the cylinder (centre c, rotation phi);
        the swing leg keeps its joints (or takes ``swing_q``) at rest relative to the torso."""
        p = self.th.p_plant
        pose = world_pose(x, c, phi, p.r0, p.L0, cdot)
        q = self._leg_q(1 - stance) if swing_q is None else np.asarray(swing_q, float)
        self.placer.place(self.d, stance, pose, self.hip_lock, q, np.zeros(3))

    def _previous_foot_joints(self, x0: np.ndarray) -> np.ndarray:
        """Swing joints at a step start in the planned gait: the old leg at the planned
        pre-impact state (Phi(T) x0, or the nonlinear step with plan_model nonlinear; the
        cyclic gait puts both legs' lump at one point)."""
        xf = self.th.end_state(x0)
        L = self.lay.legs[1 - self.stance]
        return np.array(
            [
                float(np.sum(xf[:3]) - np.sum(x0[:3])) + self.hip_lock,
                xf[3] * L.leg_sign,
                xf[2] / L.ankle_sign,
            ]
        )

    # -- support exchange ---------------------------------------------------------------------

    def swing_plan(
        self, x_now: np.ndarray, t_in_step: float, x_step_start: np.ndarray
    ) -> dict[str, Any]:
        """Touchdown configuration theta_c and pre-impact swing velocity qc- for this impact.

        Reset on: Section V (``swing_reset``: IK (34)-(35), QP (41)) with the nominal model from
        the measured state x_now at t_in_step into the step (the stance end state is predicted
        by Phi(T - t)). Reset off: the plan's qc- and the touchdown pose reached by IK from the
        plan's x0 (the leg must reach from the lump mass to the cylinder).
        """
        from ballwalk_sim.theory.ball_walker.dynamics import com_position
        from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition
        from ballwalk_sim.theory.ball_walker.reset import inverse_kinematics, swing_reset

        th = self.th
        T = self.opts.step_time
        if self.opts.reset:
            t0 = time.perf_counter()
            rr = swing_reset(
                th.p_nom,
                x_now,
                t_in_step,
                self._reset_plan(),
                th.K,
                th.cspec,
                x_step_start=x_step_start,
                bounded=self.opts.reset_bounded,
            )
            wall = time.perf_counter() - t0
            if rr.status == "ok" and np.all(np.isfinite(rr.qc_minus)):
                return {
                    "theta_c": np.asarray(rr.predicted_x_plus[:4], float),
                    "qc_minus": np.asarray(rr.qc_minus, float),
                    "predicted_x_plus": np.asarray(rr.predicted_x_plus, float),
                    "reset_status": rr.status,
                    "reset_wall_s": wall,
                    "error": None,
                }
            # as the linear walk: a failed reset ends the run (no silent fallback)
            return {
                "theta_c": None,
                "qc_minus": None,
                "predicted_x_plus": None,
                "reset_status": str(rr.status),
                "reset_wall_s": wall,
                "error": f"reset failed: {rr.status}",
            }
        status, wall = "off", 0.0
        if abs(t_in_step) < 1e-12:
            x_sf = th.end_state(np.asarray(x_now, float))
        elif abs(T - t_in_step) > 1e-12:
            lm_A = self._lm_AB
            x_sf = closed_loop_transition(lm_A[0], lm_A[1], th.K, T - t_in_step) @ x_now
        else:
            x_sf = np.asarray(x_now, float)
        rs = th.cspec.reset
        theta_c, _, ok = inverse_kinematics(
            th.p_nom,
            com_position(th.p_nom, x_sf[:4]),
            th.x0[:4],
            rs.ik_damping,
            rs.ik_tol,
            rs.ik_max_iter,
        )
        return {
            "error": None if ok else "swing-leg IK failed",
            "theta_c": np.asarray(theta_c, float),
            "qc_minus": np.asarray(th.qc_minus, float),
            "predicted_x_plus": None,
            "reset_status": status,
            "reset_wall_s": wall,
        }

    def _reset_plan(self):
        """The plan the reset aims at; with speed correction, its speed lowered by the mean
        bias (measured roll - linear prediction) per step over the last steps."""
        plan = self.th.plan
        if not self.opts.speed_correction or not self.roll_bias:
            return plan
        import dataclasses

        bias = float(np.mean(self.roll_bias[-BIAS_WINDOW:]))
        return dataclasses.replace(plan, speed=plan.speed - bias / self.opts.step_time)

    @functools.cached_property
    def _lm_AB(self) -> tuple[np.ndarray, np.ndarray]:
        from ballwalk_sim.theory.ball_walker.dynamics import linear_model

        lm = linear_model(self.th.p_nom)
        return lm.A, lm.B

    def exchange_kinematic(
        self, x_minus: np.ndarray, x_step_start: np.ndarray
    ) -> tuple[dict[str, Any], str | None]:
        """Impact from the collision model on the measured state; place the new stance leg.

        Returns the impact record and an error message (None if the impact succeeded).
        """
        from ballwalk_sim.theory.ball_walker.collision import solve_impact

        sp = self.swing_plan(x_minus, self.opts.step_time, x_step_start)
        if sp["error"] is not None:
            return {"reset_status": sp["reset_status"]}, sp["error"]
        imp = solve_impact(
            self.th.p_plant,
            x_minus,
            sp["qc_minus"],
            _impact_options(self.th, sp["theta_c"], self.opts.reset_bounded),
        )
        rec: dict[str, Any] = {
            "reset_status": sp["reset_status"],
            "reset_wall_s": sp["reset_wall_s"],
            "impact_status": imp.status,
            "qc_minus": imp.qc_minus,
            "impulses": {k: getattr(imp, k) for k in ("F0", "F1", "F2", "F3")},
            "impact_cones_ok": imp.cone_ok,
            "x_plus_collision": imp.x_plus,
        }
        if sp["predicted_x_plus"] is not None:
            rec["x_plus_reset_prediction"] = sp["predicted_x_plus"]
        if imp.status != "ok" or not np.all(np.isfinite(imp.x_plus)):
            return rec, f"collision model failed: {imp.status}"
        c, phi = self.cylinder_state()
        new = 1 - self.stance
        self.swing_from = self._leg_q(self.stance)
        self.hip_lock = float(np.sum(imp.x_plus[:3])) - self._torso_angle()
        self._set_model(new)
        cdot = np.asarray(imp.qo_plus[:2], float)
        self.place(new, imp.x_plus, c, phi, cdot)
        mujoco.mj_step1(self.m, self.d)
        self.swing_to = self._nominal_touchdown_joints(self.obs.leg_state(self.d, new))
        return rec, None

    # -- contact mode ---------------------------------------------------------------------------

    def _swing_joint_target(
        self, x_sf: np.ndarray, theta_c: np.ndarray, qc_minus: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Swing joints (hip, slide, ankle) and rates at touchdown from the touchdown pose and
        pre-impact velocity qc- = [xdot, ydot, alphadot, theta2dot, ldot], given the stance
        leg's (predicted) end state x_sf (the torso is locked to the stance leg)."""
        L = self.lay.legs[1 - self.stance]
        b_s, bd_s = float(np.sum(x_sf[:3])), float(np.sum(x_sf[4:7]))
        b_c = float(np.sum(theta_c[:3]))
        bd_c = float(qc_minus[2] + qc_minus[3])
        q1 = np.array(
            [b_c - b_s + self.hip_lock, theta_c[3] * L.leg_sign, theta_c[2] / L.ankle_sign]
        )
        qd1 = np.array([bd_c - bd_s, qc_minus[4] * L.leg_sign, qc_minus[3] / L.ankle_sign])
        return q1, qd1

    def plan_swing(self, x_start: np.ndarray) -> dict[str, Any]:
        """Once per step (contact mode): predict the stance end state x_sf = Phi(T) x_start
        (or the nonlinear step, plan_model nonlinear) with the nominal closed loop, run the
        reset (or take the plan's qc-) and plan the servo's path to that touchdown pose and
        velocity at the step time."""
        x_sf = self.th.end_state(x_start)
        sp = self.swing_plan(x_start, 0.0, x_start)
        if sp["error"] is not None:
            return sp
        q1, qd1 = self._swing_joint_target(x_sf, sp["theta_c"], sp["qc_minus"])
        sw = 1 - self.stance
        L = self.lay.legs[sw]
        q0 = self._leg_q(sw)
        qd0 = self.d.qvel[[L.hip_v, L.leg_v, L.ankle_v]].copy()
        t0 = float(self.d.time)
        self.servo.plan(sw, t0, q0, qd0, self.t_step_start + self.opts.step_time, q1, qd1)
        return sp

    def _touchdown(self) -> bool:
        """True when the swing sole touches the cylinder (contacts of the current step1)."""
        d, sw_sole, cyl = self.d, self.lay.legs[1 - self.stance].sole, self.lay.cylinder_geom
        for i in range(d.ncon):
            g = d.contact[i].geom
            if (g[0] == sw_sole and g[1] == cyl) or (g[1] == sw_sole and g[0] == cyl):
                return True
        return False

    def contact_phase(self, step: int) -> tuple[str, str] | None:
        """Single support until the swing sole touches the cylinder (real MuJoCo contact).

        Coarse (one control period per call) until 40 ms before T, then physics step by
        physics step so the touchdown is caught in the step it happens (control still ZOH)."""
        m, d = self.m, self.d
        T = self.opts.step_time
        self.monitor.start(float(d.time))
        k = 0
        fine_from = self.t_step_start + T - 0.04
        earliest = self.t_step_start + 0.5 * T
        while d.time < fine_from:
            fail = self._control_period(step, k, 0.0)
            k += 1
            if fail is not None:
                return fail
        n = 0
        while True:
            if d.time > self.t_step_start + 1.5 * T:
                return FALL, f"swing foot did not touch down by t = {d.time:.3f} s"
            if n % (self.nsub * MONITOR_EVERY) == self.nsub * MONITOR_EVERY - 1:
                msg = self.monitor.sample_contacts(m, d, self.stance)
                if msg is not None:
                    return FALL, msg
            mujoco.mj_step1(m, d)
            if d.time >= earliest and self._touchdown():
                return None
            if n % self.nsub == 0:
                x = self.obs.leg_state(d, self.stance)
                noise = (
                    self.opts.noise_sigma * self.rng.standard_normal()
                    if self.opts.noise_sigma > 0
                    else 0.0
                )
                u = self.lqr.command(x, noise)
                msg = self.monitor.sample(m, d, self.stance, x, float(u[0]), self.period)
                if msg is not None:
                    return FALL, msg
                fail = _check_state(
                    d,
                    self.lay,
                    x,
                    self.th.p_plant.r0,
                    self.th.p_plant.L0,
                    (n // self.nsub) % MONITOR_EVERY == 0,
                )
                if fail is not None:
                    if self.monitor.off_sole_since is not None:
                        return FALL, f"contact point off the sole, then {fail[1]}"
                    return fail
                self.lqr.apply(d, self.stance, u)
            self.servo.apply(d, float(d.time))
            mujoco.mj_step2(m, d)
            if self.recorder is not None:
                self.recorder.maybe_record(float(d.time), d.qpos, step)
            n += 1

    def _contact_impulses(self, acc: dict[str, np.ndarray]) -> None:
        """Add this physics step's contact forces times dt (world x, z; on the cylinder's
        partner from the cylinder, F0 on the cylinder from the floor) to ``acc``."""
        m, d, lay = self.m, self.d, self.lay
        f = np.zeros(6)
        new_sole = lay.legs[1 - self.stance].sole
        old_sole = lay.legs[self.stance].sole
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if lay.cylinder_geom not in (g1, g2):
                continue
            mujoco.mj_contactForce(m, d, i, f)
            fr = np.asarray(c.frame).reshape(3, 3)
            w = fr.T @ f[:3]  # force on geom2 from geom1 (world)
            other = g1 if g2 == lay.cylinder_geom else g2
            on_other = w if g2 == other else -w
            key = {lay.floor: "F0", new_sole: "F1", old_sole: "F2"}.get(other)
            if key is None:
                continue
            vec = -on_other if key == "F0" else on_other  # F0: floor -> cylinder
            acc[key] += np.array([vec[0], vec[2]]) * self.dt

    def exchange_contact(self, x_minus: np.ndarray, window: int = 10) -> dict[str, Any]:
        """Real MuJoCo impact: the new leg's joints go free, the contacts resolve for
        ``window`` physics steps, then the hip lock moves to the new stance leg (its current
        angle, so no jump; the lump's rotation re-joins the new leg: an impulse the lumped model
        does not have, measured as the change of I2 * psidot), then ``window`` more steps."""
        from ballwalk_sim.theory.ball_walker.collision import solve_impact

        m, d, lay = self.m, self.d, self.lay
        old, new = self.stance, 1 - self.stance
        _, qd_c = leg_coordinates(m, d, lay, new, self.th.p_plant.L0)
        x_c = self.obs.leg_state(d, new)
        pred = solve_impact(
            self.th.p_plant,
            x_minus,
            qd_c,
            _impact_options(self.th, x_c[:4], self.opts.reset_bounded),
        )
        self.servo.active = False
        self.servo.apply(d, float(d.time))
        acc = {k: np.zeros(2) for k in ("F0", "F1", "F2")}
        for j in range(window):
            if j:
                mujoco.mj_step1(m, d)
            mujoco.mj_step2(m, d)
            self._contact_impulses(acc)
        mujoco.mj_step1(m, d)
        v = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, lay.torso, v, 0)
        psid_before = float(v[1])
        Lnew = lay.legs[new]
        self.hip_lock = float(d.qpos[Lnew.hip_q])
        self.swing_from = self._leg_q(old)
        self._set_model(new)
        for j in range(window):
            if j:
                mujoco.mj_step1(m, d)
            x = self.obs.leg_state(d, new)
            self.lqr.apply(d, new, self.lqr.command(x))
            mujoco.mj_step2(m, d)
        mujoco.mj_step1(m, d)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, lay.torso, v, 0)
        rejoin = self.th.p_plant.I2 * (float(v[1]) - psid_before)
        return {
            "qc_minus_measured": qd_c,
            "x_plus_collision": pred.x_plus,
            "impact_status": pred.status,
            "impulses_model": {k: getattr(pred, k) for k in ("F0", "F1", "F2", "F3")},
            "impulses": acc,
            "rejoin_impulse": rejoin,
        }

    # -- phases ---------------------------------------------------------------------------------

    def _control_period(self, step: int, k: int, tau: float) -> tuple[str, str] | None:
        """One control period: observe, check, command, step the physics (nsub steps)."""
        m, d, st = self.m, self.d, self.stance
        if k % MONITOR_EVERY == MONITOR_EVERY - 1:
            msg = self.monitor.sample_contacts(m, d, st)
            if msg is not None:
                return FALL, msg
        mujoco.mj_step1(m, d)
        x = self.obs.leg_state(d, st)
        noise = (
            self.opts.noise_sigma * self.rng.standard_normal() if self.opts.noise_sigma > 0 else 0.0
        )
        u = self.lqr.command(x, noise)
        # a foot rolling off the sole is a fall even when the state then runs away
        msg = self.monitor.sample(m, d, st, x, float(u[0]), self.period)
        if msg is not None:
            return FALL, msg
        fail = _check_state(
            d, self.lay, x, self.th.p_plant.r0, self.th.p_plant.L0, k % MONITOR_EVERY == 0
        )
        if fail is not None:
            if self.monitor.off_sole_since is not None:
                return FALL, f"contact point off the sole, then {fail[1]}"
            return fail
        self.lqr.apply(d, st, u)
        if self.opts.swing == "kinematic":
            if k % MONITOR_EVERY == 0:  # the massless leg's path is cosmetic: 200 Hz is plenty
                self._swing_targets(tau)
        else:
            self.servo.apply(d, float(d.time))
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

    # -- the whole rollout ------------------------------------------------------------------

    def initial_state(self) -> np.ndarray:
        x0 = np.array(self.th.x0, dtype=float)
        for k, v in self.opts.init_perturbation.items():
            x0[STATE_NAMES.index(k)] += v
        return x0

    def run(self) -> RolloutResult:
        """Walk ``opts.steps`` steps; never raises for a physical failure (status instead)."""
        wall0 = time.perf_counter()
        th, opts, p = self.th, self.opts, self.th.p_plant
        x_start = self.initial_state()
        self.hip_lock = 0.0
        self._set_model(0)
        self.place(
            0, x_start, np.array([0.0, p.r0]), 0.0, swing_q=self._previous_foot_joints(x_start)
        )
        self.swing_from = self._leg_q(1)
        self.swing_to = self._nominal_touchdown_joints(x_start)
        mujoco.mj_step1(self.m, self.d)
        x_start = self.obs.leg_state(self.d, 0)
        steps: list[dict[str, Any]] = []
        status, message = OK, ""
        total_roll = total_time = 0.0
        for i in range(opts.steps):
            c0, phi0 = self.cylinder_state()
            t0 = float(self.d.time)
            self.t_step_start = t0
            stance = self.stance
            contact = self.opts.swing == "contact"
            if contact:
                sp = self.plan_swing(x_start)
                if sp["error"] is not None:
                    status, message = ERROR, f"step {i}: {sp['error']}"
                    break
                fail = self.contact_phase(i)
            else:
                fail = self.stance_phase(i)
            if fail is not None:
                status, message = fail
                self._partial = (self.monitor.theta1_min, self.monitor.theta1_max)
                break
            x_minus = self.obs.leg_state(self.d, stance)
            c1, phi1 = self.cylinder_state()
            roll_stance = phi1 - phi0
            predicted_roll = float(th.end_state(x_start)[0] - x_start[0])
            self.roll_bias.append(roll_stance - predicted_roll)
            mon = self.monitor
            rec: dict[str, Any] = {
                "step": i,
                "stance": LEGS[stance],
                "time": float(self.d.time),
                "x0": x_start,
                "x_minus": x_minus,
                "roll_prediction": predicted_roll,  # by the plan_model (summary)
                "theta1_min": mon.theta1_min,
                "theta1_max": mon.theta1_max,
                "contact_min": mon.contact_min if math.isfinite(mon.contact_min) else None,
                "contact_max": mon.contact_max if math.isfinite(mon.contact_max) else None,
                "contact_on_sole": bool(mon.on_sole),
                "friction_use_floor": mon.use_floor,
                "friction_use_sole": mon.use_sole,
                "slip_floor_m": (c1[0] - c0[0]) - p.r0 * roll_stance,
                "slip_sole_m": p.r0 * ((x_minus[0] - x_start[0]) - roll_stance),
                "energy": mon.energy,
                "mech_energy": self.mechanical_energy(),
            }
            slip = max(abs(rec["slip_floor_m"]), abs(rec["slip_sole_m"]))
            rec["slip"] = bool(slip > SLIP_TOL)
            if contact:
                imp, err = self.exchange_contact(x_minus), None
                imp.update({k: sp[k] for k in ("reset_status", "reset_wall_s")})
                imp["qc_minus_planned"] = sp["qc_minus"]
            else:
                imp, err = self.exchange_kinematic(x_minus, x_start)
            rec.update(imp)
            _, phi2 = self.cylinder_state()
            rec["roll"] = phi2 - phi0  # step start to the next step's start (after the impact)
            rec["duration"] = float(self.d.time) - t0
            total_roll += rec["roll"]
            total_time += rec["duration"]
            if err is None:
                x_start = self.obs.leg_state(self.d, self.stance)
                rec["x_plus"] = x_start
                rec["x_plus_error"] = float(np.max(np.abs(x_start - th.x0)))
            steps.append(rec)
            if err is not None:
                status, message = ERROR, f"step {i}: {err}"
                break
            if rec.get("impact_cones_ok") is False:
                rec["slip"] = True
                status = SLIP
                message = f"step {i}: impact impulse outside the friction cone (foot would slip)"
                break
            if rec["slip"]:
                status = SLIP
                message = (
                    f"step {i}: contact slipped {slip * 1e3:.1f} mm "
                    f"(tolerance {SLIP_TOL * 1e3:g} mm)"
                )
                break
        wall = time.perf_counter() - wall0
        physics_steps = round(float(self.d.time) / self.dt)
        result = RolloutResult(
            WALKER,
            status,
            message,
            steps,
            self._summary(steps, total_roll, total_time, wall, physics_steps),
        )
        if self.recorder is not None:
            result.trace = self.recorder.trace()
        return result

    def _summary(
        self,
        steps: list[dict[str, Any]],
        roll: float,
        duration: float,
        wall: float,
        physics_steps: int,
    ) -> dict[str, Any]:
        th, opts, p = self.th, self.opts, self.th.p_plant
        errs = [s["x_plus_error"] for s in steps if "x_plus_error" in s]
        cmin = [s["contact_min"] for s in steps if s["contact_min"] is not None]
        cmax = [s["contact_max"] for s in steps if s["contact_max"] is not None]
        # theta1 over the completed steps and the step the run failed in (if any)
        lo = [s["theta1_min"] for s in steps] + [v for v in self._partial[:1] if math.isfinite(v)]
        hi = [s["theta1_max"] for s in steps] + [v for v in self._partial[1:] if math.isfinite(v)]
        t1min = min(lo, default=None)
        t1max = max(hi, default=None)
        return {
            "sim": "mujoco",
            "swing": opts.swing,
            "reset": opts.reset,
            "speed_correction": opts.speed_correction,
            "reset_bounded": opts.reset_bounded,
            "bounded": opts.bounded,
            "plan_model": opts.plan_model,
            "speed_target": opts.speed,
            "step_time": opts.step_time,
            "noise_sigma": opts.noise_sigma,
            "seed": opts.seed,
            "params": dict(self.plant.overrides),
            "steps_requested": opts.steps,
            "steps_completed": len(steps),
            "mean_speed": roll / duration if duration > 0 else None,
            "total_roll": roll,
            "total_time": duration,
            "plan_x0": th.x0,
            "post_impact_error_max": max(errs) if errs else None,
            "post_impact_error_median": float(np.median(errs)) if errs else None,
            "theta1_min": t1min,
            "theta1_max": t1max,
            "contact_min": min(cmin) if cmin else None,
            "contact_max": max(cmax) if cmax else None,
            "sole_use_heel": (-r0t1 / p.l_heel) if (r0t1 := (t1min or 0.0) * p.r0) < 0 else 0.0,
            "sole_use_toe": (t1max or 0.0) * p.r0 / p.l_toe,
            "contact_on_sole": all(s["contact_on_sole"] for s in steps),
            "friction_use_floor_max": max((s["friction_use_floor"] for s in steps), default=None),
            "friction_use_sole_max": max((s["friction_use_sole"] for s in steps), default=None),
            "slip_max_m": max(
                (max(abs(s["slip_floor_m"]), abs(s["slip_sole_m"])) for s in steps), default=None
            ),
            "energy_mean": float(np.mean([s["energy"] for s in steps])) if steps else None,
            "control_period": self.period,
            "timestep": self.dt,
            "wall_s": wall,
            "physics_steps": physics_steps,
            "physics_steps_per_s": physics_steps / wall if wall > 0 else None,
        }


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


def _impact_options(theory: Theory, theta_c: np.ndarray, bounded: bool | None = None):
    from ballwalk_sim.theory.ball_walker.collision import ImpactOptions

    if bounded is None:
        bounded = theory.plan is None or theory.plan.bounded
    bounds = theory.cspec.bounds if bounded else None
    return ImpactOptions(
        theta_c=np.asarray(theta_c, float),
        target_rates=np.asarray(theory.x0[4:], float),
        collision=theory.cspec.collision,
        bounds=bounds,
    )


# --- entry points --------------------------------------------------------------------------------


def _model_name(scenario: Scenario) -> str:
    from ballwalk_sim.theory.ball_walker.params import MODEL

    return str(scenario.options.get("model") or MODEL)


def plant_for(scenario: Scenario) -> Plant:
    """The (possibly perturbed) plant the scenario runs on."""
    from ballwalk_sim.theory.ball_walker.params import PARAMETERS

    return load_plant(_model_name(scenario), PARAMETERS, scenario.params)


def plan_for(
    p_nom, cspec, speed: float, step_time: float, bounded: bool, starts: int | None = None
):
    """The gait plan of the nominal model, from the theory's shared cache (memory and disk),
    so the MuJoCo run and the linear prediction walk the same optimum."""
    from ballwalk_sim.theory.ball_walker.plan_cache import DEFAULT_STARTS, get_plan

    return get_plan(
        p_nom, cspec, float(speed), float(step_time), bool(bounded), int(starts or DEFAULT_STARTS)
    )


def theory_for(scenario: Scenario, plant: Plant, opts: RunOptions) -> Theory:
    """Nominal parameters (unmodified MJCF), controller spec, K, Phi(T) and the plan."""
    from ballwalk_sim.theory.ball_walker.dynamics import linear_model
    from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
    from ballwalk_sim.theory.ball_walker.params import PARAMETERS, BallWalkerParams
    from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

    nominal = load_plant(_model_name(scenario), PARAMETERS, {})
    p_nom = BallWalkerParams.from_model(nominal.model)
    p_plant = BallWalkerParams.from_model(plant.model)
    cspec = load_controller_spec(scenario.controller, scenario.controller_overrides)
    K = design_lqr(p_nom, cspec)
    lm = linear_model(p_nom)
    phi_T = closed_loop_transition(lm.A, lm.B, K, opts.step_time)
    plan = plan_for(p_nom, cspec, opts.speed, opts.step_time, opts.bounded, opts.starts)
    if opts.plan_model == "nonlinear" and plan.best is not None:
        from ballwalk_sim.theory.ball_walker.nonlinear_gait import get_nonlinear_plan

        plan = get_nonlinear_plan(p_nom, cspec, plan)
    best = plan.best
    x0 = None if best is None else np.asarray(best.x0, float)
    qc = None if best is None else np.asarray(best.qc_minus, float)
    period = float(opts.control_period or cspec.walk.control_period)
    return Theory(
        p_nom, p_plant, cspec, K, plan, x0, qc, phi_T, opts.plan_model, opts.step_time, period
    )


def run_mujoco(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    """Run one ball-walker scenario in MuJoCo (options: swing, speed, step_time, reset,
    bounded). Physical failures are statuses; bad input raises BallwalkError."""
    opts = RunOptions.from_scenario(scenario)
    plant = plant_for(scenario)
    theory = theory_for(scenario, plant, opts)
    if theory.x0 is None:
        msg = getattr(theory.plan, "message", "") or "no exact cyclic gait"
        summary = {"sim": "mujoco", "swing": opts.swing, "plan_model": opts.plan_model}
        return RolloutResult(WALKER, NO_GAIT, msg, [], summary)
    if opts.swing == "contact" and not opts.bounded and not opts.reset_bounded:
        raise BallwalkError(
            "--swing contact needs the bounded plan (the unbounded optimum's swing velocity "
            "cannot be produced by a servoed leg); use --swing kinematic with --unbounded"
        )
    try:
        return BallWalkerRun(plant, theory, opts, record_trace).run()
    except mujoco.FatalError as exc:  # pragma: no cover - MuJoCo aborts are statuses
        return RolloutResult(WALKER, ERROR, f"MuJoCo: {exc}", [], {"sim": "mujoco"})


# --- validation: MuJoCo against the linear model -------------------------------------------------


@dataclass(frozen=True)
class Case:
    """A validation case: plan speed, plant-only model error, ankle-torque noise."""

    name: str
    speed: float
    params: dict[str, float]
    noise: float


CASES = (
    Case("nominal", 0.2, {}, 0.0),
    Case("a", 0.2, {"m2": 70.0, "I2": 15.0}, 0.2),
    Case("b", 0.4, {"m2": 80.0, "I2": 20.0}, 0.5),
)


def case_scenario(
    case: Case, swing: str, reset: bool, steps: int, seed: int = 0, **options: Any
) -> Scenario:
    """The Scenario of one validation run (bounded plan, T = 0.5 s)."""
    opts = {
        "speed": case.speed,
        "step_time": 0.5,
        "reset": reset,
        "bounded": True,
        "swing": swing,
        **options,
    }
    return Scenario(
        WALKER,
        steps=steps,
        seed=seed,
        params=dict(case.params),
        noise_sigma=case.noise,
        options=opts,
    )


def linear_prediction(scenario: Scenario) -> RolloutResult:
    """The linear model's walk (theory ``walk_linear``) for the same plan, plant, noise, seed
    and reset setting as a MuJoCo scenario."""
    from ballwalk_sim.theory.ball_walker.linear_walk import walk_linear

    opts = RunOptions.from_scenario(scenario)
    plant = plant_for(scenario)
    th = theory_for(scenario, plant, opts)
    return walk_linear(
        th.p_plant,
        th.p_nom,
        th.plan,
        th.K,
        opts.steps,
        opts.noise_sigma,
        opts.seed,
        opts.reset,
        th.cspec.walk.control_period,
        th.cspec,
        opts.bounded,
    )


def _rows_for(
    label: str, case: Case, swing: str, mj: RolloutResult, lin: RolloutResult, steps: int
):
    from ballwalk_sim.analysis.compare import ComparisonRow

    ms, ls = mj.summary, lin.summary
    nominal = case.name == "nominal"
    # asserted targets (issue): kinematic nominal 1 %, contact nominal 2 %; the rest reported
    target = nominal and (
        bool(ms.get("speed_correction")) if swing == "kinematic" else bool(ms.get("reset"))
    )
    speed_tol = (0.01 if swing == "kinematic" else 0.02) if target else None
    src = f"linear model, same plan/seed ({lin.status})"
    note = f"MuJoCo status {mj.status}" + (f": {mj.message}" if mj.message else "")
    w = WALKER
    rows = [
        ComparisonRow(
            w,
            f"{label}: mean rolling speed",
            case.speed if nominal else ls.get("mean_speed"),
            ms.get("mean_speed"),
            speed_tol,
            "rel",
            "rad/s",
            "plan" if nominal else src,
            note,
        ),
        ComparisonRow(
            w,
            f"{label}: steps survived",
            float(ls.get("steps_completed", 0)),
            float(ms.get("steps_completed", 0)),
            0.0 if nominal else None,
            "abs",
            "steps",
            src,
            note,
        ),
        ComparisonRow(
            w,
            f"{label}: post-impact state error max|x+ - x0*|",
            0.0,
            ms.get("post_impact_error_max"),
            None,
            "abs",
            "rad, rad/s",
            "plan x0",
            "max over steps and components",
        ),
        ComparisonRow(
            w,
            f"{label}: theta1 min",
            ls.get("theta1_min"),
            ms.get("theta1_min"),
            None,
            "abs",
            "rad",
            src,
            "sole heel at -l_h/r0",
        ),
        ComparisonRow(
            w,
            f"{label}: theta1 max",
            ls.get("theta1_max"),
            ms.get("theta1_max"),
            None,
            "abs",
            "rad",
            src,
            "sole toe at l_t/r0",
        ),
    ]
    return rows


def _f(v: Any, fmt: str = ".4g") -> str:
    return "-" if v is None else format(v, fmt)


def comparison_table(runs: list[dict[str, Any]]) -> str:
    """Markdown table of the validation runs: linear prediction beside MuJoCo."""
    head = (
        "| run | linear: status, steps, speed (rad/s), theta1 range | MuJoCo: status, steps, "
        "speed (rad/s), theta1 range | post-impact max err | sole used (heel, toe) | "
        "friction use (floor, sole) | MuJoCo failure |\n|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in runs:
        m, lin = r["mujoco"], r["linear"]
        lines.append(
            f"| {r['label']} | {lin['status']}, {lin.get('steps_completed')}, "
            f"{_f(lin.get('mean_speed'), '.5f')}, [{_f(lin.get('theta1_min'), '.3f')}, "
            f"{_f(lin.get('theta1_max'), '.3f')}] | {m['status']}, {m.get('steps_completed')}, "
            f"{_f(m.get('mean_speed'), '.5f')}, [{_f(m.get('theta1_min'), '.3f')}, "
            f"{_f(m.get('theta1_max'), '.3f')}] | {_f(m.get('post_impact_error_max'), '.3g')} | "
            f"{_f(m.get('sole_use_heel'), '.2f')}, {_f(m.get('sole_use_toe'), '.2f')} | "
            f"{_f(m.get('friction_use_floor_max'), '.2f')}, "
            f"{_f(m.get('friction_use_sole_max'), '.2f')} | {m.get('message', '')} |"
        )
    return head + "\n".join(lines) + "\n"


def validation_runs(quick: bool) -> list[tuple[Case, str, bool, dict[str, Any]]]:
    """(case, swing, reset, extra options) of the MuJoCo validation.

    The kinematic swing walks the paper-literal (unbounded) plan, whose impact it applies from
    the collision model, and the bounded plan; the contact swing needs the bounded plan.
    quick: the nominal kinematic run (paper-literal plan, speed-corrected reset) and the
    nominal contact run, both on the default 100-start plans (measured: the best optimum of a
    16-start plan is a different exact gait, which MuJoCo walks for 3 steps only).
    """
    if quick:
        return [
            (
                CASES[0],
                "kinematic",
                True,
                {"bounded": False, "speed_correction": True},
            ),
            (CASES[0], "contact", True, {}),
        ]
    out = []
    for case in CASES:
        out.append((case, "kinematic", True, {"bounded": False, "speed_correction": True}))
        for reset in (True, False):
            out.append((case, "kinematic", reset, {"bounded": False}))
        out.append((case, "kinematic", True, {}))
        for reset in (True, False):
            out.append((case, "contact", reset, {}))
    return out


def validate_mujoco(out_dir, quick: bool = False):
    """MuJoCo ball walker against the linear model: (rows, figures).

    quick: the model read-back (M, G), one single-support step against the rigid nonlinear
    model, and 10 kinematic-swing steps (nominal, reset on). Full: every case (nominal, a, b)
    in both swing modes with the reset on and off, 100 steps each, beside the linear model's
    walk for the same plan, plant, noise and seed; plus the nominal kinematic run with the
    reset's speed correction.
    """
    from pathlib import Path

    from ballwalk_sim.analysis.compare import ComparisonRow
    from ballwalk_sim.jsonio import write_json_atomic
    from ballwalk_sim.plots.ball_walker_mujoco import plot_runs
    from ballwalk_sim.theory.ball_walker.dynamics import linear_model

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows: list = []
    nominal = plant_for(Scenario(WALKER))
    p = _params_from_model(nominal.model)
    M, G = linear_model_from_mujoco(nominal)
    lm = linear_model(p)
    rows.append(
        ComparisonRow(
            WALKER,
            "M from MuJoCo's mass matrix (max rel. deviation)",
            0.0,
            float(np.max(np.abs(M - lm.M)) / np.max(np.abs(lm.M))),
            1e-6,
            "abs",
            "-",
            "linear model (1)",
            "J^T M_mj J at the upright state",
        )
    )
    rows.append(
        ComparisonRow(
            WALKER,
            "G from MuJoCo's gravity Hessian (max rel. deviation)",
            0.0,
            float(np.max(np.abs(G - lm.G)) / np.max(np.abs(lm.G))),
            1e-6,
            "abs",
            "-",
            "corrected G (1)",
            "G22 = -(k - G1)",
        )
    )
    one = single_step_comparison(nominal, SINGLE_STEP_X0)
    rows.append(
        ComparisonRow(
            WALKER,
            "one LQR step: MuJoCo vs rigid nonlinear model",
            0.0,
            one["err_nonlinear"],
            1e-3,
            "abs",
            "rad",
            "nonlinear single-support model",
            "soft contacts vs rigid rolling",
        )
    )
    rows.append(
        ComparisonRow(
            WALKER,
            "one LQR step: MuJoCo vs linear prediction",
            0.0,
            one["err_linear"],
            5e-3,
            "abs",
            "rad",
            "Phi(T) x0",
            "mostly the model's own nonlinearity",
        )
    )
    steps = 10 if quick else 100
    runs = []
    plan_cases = validation_runs(quick)
    for case, swing, reset, extra in plan_cases:
        sc = case_scenario(case, swing, reset, steps, **extra)
        plan_kind = "paper-literal plan" if extra.get("bounded") is False else "bounded plan"
        label = f"{case.name} / {swing} / {plan_kind} / reset {'on' if reset else 'off'}" + (
            " / speed-corrected" if extra.get("speed_correction") else ""
        )
        try:
            mj = run_mujoco(sc)
            lin = linear_prediction(sc)
        except BallwalkError as exc:
            rows.append(ComparisonRow(WALKER, f"{label}: run", None, None, None, note=str(exc)))
            continue
        rows += _rows_for(label, case, swing, mj, lin, steps)
        runs.append(
            {
                "label": label,
                "case": case.name,
                "swing": swing,
                "reset": reset,
                **extra,
                "mujoco": mj.to_json(),
                "linear": lin.to_json(),
            }
        )
    write_json_atomic(out / "mujoco_runs.json", runs)
    (out / "mujoco_table.md").write_text(comparison_table(runs))
    figures = plot_runs(runs, out)
    return rows, figures


def single_step_comparison(plant: Plant, x0: np.ndarray, T: float = 0.5) -> dict[str, Any]:
    """One LQR single-support step in MuJoCo (kinematic swing, real rolling contacts) from
    ``x0`` against the rigid nonlinear model (theory ``nonlinear_rhs``, DOP853, same
    zero-order-hold law) and the linear prediction Phi(T) x0. Errors: max over
    (theta0, theta1, theta2, l) at T (rad, m); floor slip of the cylinder (m)."""
    from scipy.integrate import solve_ivp

    from ballwalk_sim.theory.ball_walker.dynamics import linear_model, nonlinear_rhs
    from ballwalk_sim.theory.ball_walker.lqr import closed_loop_transition, design_lqr
    from ballwalk_sim.theory.ball_walker.spec import load_controller_spec

    p = _params_from_model(plant.model)
    cs = load_controller_spec()
    K = design_lqr(p, cs)
    lm = linear_model(p)
    x0 = np.asarray(x0, float)
    th = Theory(p, p, cs, K, None, x0, np.zeros(5), closed_loop_transition(lm.A, lm.B, K, T))
    run = BallWalkerRun(plant, th, RunOptions(step_time=T))
    run._set_model(0)
    run.place(0, x0, np.array([0.0, p.r0]), 0.0, swing_q=run._previous_foot_joints(x0))
    fail = run.stance_phase(0)
    if fail is not None:
        raise BallwalkError(f"single-support check failed: {fail[1]}")
    c, phi = run.cylinder_state()
    xf = run.obs.leg_state(run.d, 0)
    x = x0.copy()
    for _ in range(run.n_ctrl):
        u = -K @ x
        sol = solve_ivp(
            lambda t, y, u=u: nonlinear_rhs(p, y, u),
            (0.0, run.period),
            x,
            rtol=1e-10,
            atol=1e-12,
            method="DOP853",
        )
        x = sol.y[:, -1]
    x_lin = th.phi_T @ x0
    return {
        "x_mujoco": xf,
        "x_nonlinear": x,
        "x_linear": x_lin,
        "err_nonlinear": float(np.max(np.abs(xf[:4] - x[:4]))),
        "err_linear": float(np.max(np.abs(xf[:4] - x_lin[:4]))),
        "slip_floor": float(c[0] - p.r0 * phi),
    }


SINGLE_STEP_X0 = np.array([-0.03, 0.01, 0.0, 0.0, 0.08, -0.02, 0.0, 0.0])


def impact_check(plant: Plant, approach: float = 0.3, window: int = 10) -> dict[str, Any]:
    """One real MuJoCo impact (contact swing mode) against the collision model.

    Single support on the paper-literal plan's x0 (which MuJoCo carries through the step);
    the servoed 4 kg swing leg is sent to the touchdown pose that IK (34)-(35) gives for the
    predicted stance end state, with a bounded pre-impact velocity: ``approach`` m/s into the
    cylinder at the ankle, made consistent with the hip constraint (22a). Returns the touchdown
    time, the planned and measured qc-, and MuJoCo's post-impact state of the new stance leg
    beside ``solve_impact`` applied to the measured pre-impact state and qc-.
    """
    from ballwalk_sim.theory.ball_walker import collision as col

    sc = case_scenario(CASES[0], "contact", False, 1, bounded=False)
    opts = RunOptions.from_scenario(sc)
    th = theory_for(sc, plant, opts)
    run = BallWalkerRun(plant, th, opts)
    p = th.p_plant
    run._set_model(0)
    run.place(0, th.x0, np.array([0.0, p.r0]), 0.0, swing_q=run._previous_foot_joints(th.x0))
    mujoco.mj_step1(run.m, run.d)
    x_start = run.obs.leg_state(run.d, 0)
    sp = run.swing_plan(x_start, 0.0, x_start)  # reset off: IK touchdown pose
    x_sf = th.phi_T @ x_start
    sysm = col.collision_system(th.p_nom, sp["theta_c"], x_sf, th.cspec.collision.beta)
    g = col.leg_geometry(th.p_nom, sp["theta_c"])
    normal = np.array([g["sa"], g["ca"]])  # outward normal of the cylinder at the foot
    qc = col.project_qc_minus(sysm, np.concatenate([-approach * normal, np.zeros(3)]))
    q1, qd1 = run._swing_joint_target(x_sf, sp["theta_c"], qc)
    L = run.lay.legs[1]
    run.servo.plan(1, 0.0, run._leg_q(1), np.zeros(3), opts.step_time, q1, qd1)
    run.t_step_start = 0.0
    fail = run.contact_phase(0)
    if fail is not None:
        raise BallwalkError(f"impact check: {fail[1]}")
    t_touch = float(run.d.time)
    x_minus = run.obs.leg_state(run.d, 0)
    rec = run.exchange_contact(x_minus, window)
    x_plus = run.obs.leg_state(run.d, 1)
    del L
    return {
        "t_touchdown": t_touch,
        "qc_minus_planned": qc,
        "qc_minus_measured": rec["qc_minus_measured"],
        "x_minus": x_minus,
        "x_plus_mujoco": x_plus,
        "x_plus_collision": rec["x_plus_collision"],
        "impulses_mujoco": rec["impulses"],
        "impulses_model": rec["impulses_model"],
        "rejoin_impulse": rec["rejoin_impulse"],
    }
