"""A ball-walker plan cyclic on the nominal MuJoCo contact step (``plan_model`` "mujoco").

Gait (33) of Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion
on a Rolling Ball", with MuJoCo's contact swing in place of the rigid model and the collision
model (17)-(29): find the plan (x0, qc-) whose contact-swing walk (servoed real swing foot,
MuJoCo's own impact, the LQR balance law (3), the Section V reset off) repeats x0 and rolls at
the plan's speed (32). Always on the variant's NOMINAL model (``--param`` perturbs the plant
only, never the plan).

The unknowns z = [x0 (8), alphadot-, theta2dot-, ldot-]: the plan's x0 is also the IK guess
of the touchdown pose (its two free directions, e.g. the step length), and of qc- only
[alphadot, theta2dot, ldot] reach the swing servo (``ContactStepMap``); xdot-, ydot- are
reported as MuJoCo measures them at touchdown. The residual is that of the walk, not of one
step from rest: in a walk the swing leg starts each step with the old stance leg's
post-impact motion (measured: the cycle of a 20-step walk rolls 4 % faster than the fixed
point of the one-step map from rest), so the residual is taken over the last two steps (a
stance-a and a stance-b step) of a ``WALK_STEPS``-step walk from x0:
R(z) = [mean x+ - x0, mean roll / duration - speed]. Nine equations in eleven unknowns:
Levenberg-Marquardt minimum-norm steps (scaled), central differences, continuation in the
speed from the walk's natural speed at the seed (the rigid plan's x0 held) to the target.
Seed: the bounded realizable linear plan (its qc- and the fixed point x* of the one-step map
with that plan held).

Units: rad, m, s; state [theta0, theta1, theta2, l, rates] (spec coordinates).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.sim.ball_walker_step_map import SERVO_QC, ContactStepMap
from ballwalk_sim.sim.result import OK
from ballwalk_sim.theory.ball_walker.collision import IMPACT_MODELS
from ballwalk_sim.theory.ball_walker.gait import GaitPlan, Optimum
from ballwalk_sim.theory.ball_walker.params import BallWalkerParams
from ballwalk_sim.theory.ball_walker.spec import BallWalkerSpec

WALK_STEPS = 6  # steps walked per residual (the cycle error after them ~0.4^4 of the start's)
SPEED_STEP = 0.005  # rad/s, first continuation step in the speed
SPEED_STEP_MIN = 0.00125  # rad/s, the continuation gives up below this step
MAX_ITER = 12  # Levenberg-Marquardt iterations per continuation stage
FIX_TOL = 5e-3  # max |x+ - x0| (section units) accepted as cyclic
SPEED_TOL = 5e-3  # |speed / target - 1| accepted
CONVERGED = 1e-6  # scaled residual at which a stage stops early
# central-difference steps and variable scales of z; residual weights (x+ - x0 and speed)
FD_STEP = np.r_[np.full(4, 1e-4), np.full(4, 1e-3), np.full(3, 1e-3)]
SCALE = np.r_[np.full(4, 0.05), np.full(4, 0.5), np.full(3, 1.0)]
WEIGHT = np.r_[np.full(4, 1 / 0.01), np.full(4, 1 / 0.1), [1 / 0.002]]


# committed warm starts z = [x0, qc-[2:5]] of MuJoCo plans, written by
# scripts/make_mujoco_plan_start.py (never by hand): a plan whose inputs (variant, nominal
# parameters, speed, step time) match starts its final stage there (seconds, not minutes); the
# plan is still this code's answer (the walk residual is re-checked), and a start that no longer
# converges falls back to the continuation
STARTS_FILE = Path(__file__).resolve().parent / "mujoco_plan_starts.json"


def start_inputs(variant: str, p: BallWalkerParams, speed: float, step_time: float) -> dict:
    """What a committed start is matched on (JSON-ready)."""
    params = {k: round(float(v), 12) for k, v in dataclasses.asdict(p).items()}
    return {"variant": variant, "params": params, "speed": float(speed), "T": float(step_time)}


def read_starts(path: Path = STARTS_FILE) -> list[dict]:
    return json.loads(path.read_text()) if path.is_file() else []


def find_start(inputs: dict, path: Path = STARTS_FILE) -> np.ndarray | None:
    """The committed start z for exactly these inputs, or None."""
    for entry in read_starts(path):
        if entry["inputs"] == inputs:
            return np.asarray(entry["z"], float)
    return None


@dataclass(frozen=True)
class MujocoPlan:
    """The plan: x0 (8,), qc- (5,) and the report (JSON-ready: residuals, speed, forces,
    sole margin, ``realizable`` (MuJoCo's stance normal force >= gait.normal_force_min,
    friction within gait.friction_use, theta1 inside the sole), evaluations, wall time)."""

    x0: np.ndarray
    qc_minus: np.ndarray
    report: dict


@dataclass(frozen=True)
class CycleEval:
    """One walk of the residual: R (9,; x+ - x0 and speed - target, unweighted), the walk's
    mean pre-impact swing velocity (xdot, ydot measured), and its last steps."""

    r: np.ndarray
    qc_measured: np.ndarray
    speed: float


class WalkCycle:
    """The walk residual R(z) of the module docstring on a ContactStepMap."""

    def __init__(self, sm: ContactStepMap, qc_seed: np.ndarray, steps: int = WALK_STEPS):
        self.sm, self.qc_seed, self.steps = sm, np.asarray(qc_seed, float), int(steps)

    def qc(self, z: np.ndarray) -> np.ndarray:
        q = self.qc_seed.copy()
        q[list(SERVO_QC)] = z[8:]
        return q

    def eval(self, z: np.ndarray, target: float) -> CycleEval | None:
        """R(z) for speed ``target`` (rad/s), or None when the walk fails."""
        x = z[:8]
        w = self.sm.walk(x, self.qc(z), self.steps)
        if w.status != OK or len(w.steps) < self.steps:
            return None
        last = w.steps[-2:]
        if any(st.x_plus is None or st.impact is None for st in last):
            return None
        xp = np.mean([st.x_plus for st in last], axis=0)
        v = sum(st.roll for st in last) / sum(st.duration for st in last)
        qcm = np.mean([st.impact.qc_minus_measured for st in last], axis=0)
        return CycleEval(np.r_[xp - x, v - target], qcm, float(v))

    def scaled(self, z: np.ndarray, target: float) -> np.ndarray | None:
        e = self.eval(z, target)
        return None if e is None else WEIGHT * e.r

    def jacobian(self, z: np.ndarray, target: float, r0: np.ndarray) -> np.ndarray | None:
        """d(scaled R)/d(z / SCALE) by central differences (one-sided where one side's walk
        fails; None where both do)."""
        J = np.zeros((9, z.size))
        for k in range(z.size):
            e = np.zeros(z.size)
            e[k] = FD_STEP[k]
            hi, lo = self.scaled(z + e, target), self.scaled(z - e, target)
            if hi is not None and lo is not None:
                J[:, k] = (hi - lo) / (2 * FD_STEP[k])
            elif hi is not None or lo is not None:
                J[:, k] = (hi - r0) / FD_STEP[k] if hi is not None else (r0 - lo) / FD_STEP[k]
            else:
                return None
            J[:, k] *= SCALE[k]
        return J


def within_bounds(qc: np.ndarray, spec: BallWalkerSpec) -> bool:
    """qc- = [.., alphadot, theta2dot, ldot] within the bounded plans' rate and ldot bounds."""
    b = spec.bounds
    return bool(abs(qc[2]) <= b.rate_max and abs(qc[3]) <= b.rate_max and abs(qc[4]) <= b.ldot_max)


def solve_stage(
    cyc: WalkCycle,
    z: np.ndarray,
    target: float,
    spec: BallWalkerSpec,
    J: np.ndarray | None = None,
    final: bool = False,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, int]:
    """Levenberg-Marquardt on R(z) = 0 at speed ``target`` from z (minimum-norm steps in the
    scaled variables, qc- kept within its bounds), the Jacobian J (scaled; central differences
    when None or after a rejected step, Broyden updates after accepted ones). Stops when the
    plan is ``accepted`` (``final``: at CONVERGED or MAX_ITER). Returns (z, scaled residual or
    None, J, iterations)."""
    r = cyc.scaled(z, target)
    if r is None:
        return z, None, None, 0
    lam, fresh = 1e-2, False
    for it in range(1, MAX_ITER + 1):
        done = np.max(np.abs(r / WEIGHT)) < CONVERGED if final else accepted(r, target)
        if done:
            return z, r, J, it - 1
        if J is None:
            J, fresh = cyc.jacobian(z, target, r), True
            if J is None:
                return z, r, None, it
        step = None
        for _ in range(8):
            dy = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(9), r)
            zn = z + SCALE * dy
            rn = cyc.scaled(zn, target) if within_bounds(cyc.qc(zn), spec) else None
            if rn is not None and np.linalg.norm(rn) < np.linalg.norm(r):
                step = dy
                break
            lam *= 4
            if not fresh:  # a Broyden Jacobian that fails: recompute before damping further
                break
        if step is None:
            if fresh:
                return z, r, J, it
            J = None
            continue
        J = J + np.outer((rn - r) - J @ step, step) / float(step @ step)
        z, r, fresh, lam = zn, rn, False, max(lam / 3, 1e-6)
    return z, r, J, MAX_ITER


def accepted(r: np.ndarray | None, target: float) -> bool:
    """A cyclic plan at the target: max |x+ - x0| <= FIX_TOL, |speed / target - 1| <= SPEED_TOL."""
    if r is None:
        return False
    u = r / WEIGHT
    return bool(np.max(np.abs(u[:8])) <= FIX_TOL and abs(u[8]) <= SPEED_TOL * target)


def plan_on_mujoco(
    sm: ContactStepMap,
    seed_x0: np.ndarray,
    seed_qc: np.ndarray,
    speed: float,
    spec: BallWalkerSpec,
    start: np.ndarray | None = None,
) -> MujocoPlan:
    """The MuJoCo plan at ``speed`` (rad/s) on the step map ``sm`` (nominal model, reset off,
    prediction "nonlinear"), seeded from the rigid plan (seed_x0, seed_qc): continuation in the
    speed from the seed's natural walk speed (or from ``start``, a z = [x0, qc-[2:5]] near the
    answer). NoGaitError (one line) with the residual and speed reached when none is found."""
    t0 = time.perf_counter()
    n0 = sm.evaluations
    seed_x0, seed_qc = np.asarray(seed_x0, float), np.asarray(seed_qc, float)
    cyc = WalkCycle(sm, seed_qc)
    if start is None:
        fp = sm.fixed_point(seed_x0, seed_qc, seed_x0, 4, 1e-8)
        z = np.r_[fp.x, seed_qc[list(SERVO_QC)]]
    else:
        z = np.asarray(start, float).copy()
    first = cyc.eval(z, speed)
    if first is None:
        raise NoGaitError(f"no MuJoCo cyclic gait: the walk from the seed falls ({sm.variant})")
    v, ds, stages = first.speed, SPEED_STEP, 0
    r, J = None, None
    while True:
        goal = speed if abs(speed - v) <= ds else v + np.sign(speed - v) * ds
        zn, rn, Jn, _ = solve_stage(cyc, z, goal, spec, J, final=goal == speed)
        stages += 1
        if accepted(rn, goal):
            z, r, v, J = zn, rn, goal, Jn
            if goal == speed:
                break
            ds = min(ds * 1.5, SPEED_STEP * 2)
            continue
        ds = min(ds, abs(speed - v)) / 2
        if ds < SPEED_STEP_MIN:
            u = cyc.eval(zn, speed)
            reached = "no walk" if u is None else f"{u.speed:.4g} rad/s"
            fix = np.inf if rn is None else float(np.max(np.abs(rn[:8] / WEIGHT[:8])))
            raise NoGaitError(
                f"no MuJoCo cyclic gait at {speed} rad/s ({sm.variant}, T {sm.step_time} s): "
                f"the continuation stalled at {v:.4g} rad/s (next stage {goal:.4g}: "
                f"max |x+ - x0| {fix:.3g}, walk speed {reached})"
            )
    final = cyc.eval(z, speed)
    assert final is not None and r is not None
    qc = cyc.qc(z)
    qc[:2] = final.qc_measured[:2]  # xdot-, ydot-: as MuJoCo's touchdown produces them
    report = {
        "plan_model": "mujoco",
        "variant": sm.variant,
        "speed_target": float(speed),
        "walk_speed": final.speed,
        "cycle_residual_max": float(np.max(np.abs(final.r[:8]))),
        "walk_steps": cyc.steps,
        "continuation_stages": stages,
        "x0": z[:8].copy(),
        "qc_minus": qc,
        "seed_x0": seed_x0,
        "seed_qc_minus": seed_qc,
        "x0_minus_seed_max": float(np.max(np.abs(z[:8] - seed_x0))),
    }
    report.update(plan_checks(sm, z[:8], qc))
    g = spec.gait
    force = report["stance_normal_force_min"]
    report["realizable"] = bool(
        force is not None
        and force >= g.normal_force_min
        and max(report["friction_ratio_sole_max"], report["friction_ratio_floor_max"])
        <= g.friction_use
        and report["sole_margin_achieved"] > 0
    )
    report["mujoco_evaluations"] = int(sm.evaluations - n0)
    report["wall_s"] = float(time.perf_counter() - t0)
    return MujocoPlan(z[:8].copy(), qc, report)


def plan_checks(sm: ContactStepMap, x0: np.ndarray, qc: np.ndarray) -> dict:
    """What the plan's walk (``WALK_STEPS`` steps from x0) carries: the stance sole's minimum
    normal force (N) and worst friction ratios, the theta1 range and its margin inside the
    sole limits (rad), the one-step residual from rest max |F(x0) - x0| (``ContactStepMap``)
    and the rigid models' step from x0 with qc- (max |G(x0) - x0| with the plan's collision
    map, the paper's, and with each other map, e.g. residual_max_rigid_lump; their
    single-support speed, rad/s)."""
    w, normal = sm.walk_measured(x0, qc, WALK_STEPS)
    lo, hi = sm.p.theta1_limits
    th_min = min(st.theta1_min for st in w.steps)
    th_max = max(st.theta1_max for st in w.steps)
    rest = sm.step(x0, qc)
    out = {
        "walk_status": w.status,
        "stance_normal_force_min": float(np.min(normal)) if normal.size else None,
        "friction_ratio_sole_max": float(max(st.friction_use_sole for st in w.steps)),
        "friction_ratio_floor_max": float(max(st.friction_use_floor for st in w.steps)),
        "theta1_range": [float(th_min), float(th_max)],
        "sole_limits": [float(lo), float(hi)],
        "sole_margin_achieved": float(min(th_min - lo, hi - th_max)),
        "step_from_rest_residual_max": None
        if rest is None
        else float(np.max(np.abs(rest.x_plus - x0))),
    }
    th = sm._theory(x0, qc)
    maps = {}
    for impact_model in IMPACT_MODELS:  # the rigid step under each collision map
        coll = dataclasses.replace(sm.cspec.collision, impact_model=impact_model)
        maps[impact_model] = dataclasses.replace(sm.cspec, collision=coll)
    spec = sm.cspec
    for model in ("nonlinear", "linear"):
        xf = th.phi_T @ x0 if model == "linear" else th.end_state(x0)
        entry: dict = {"speed": float((xf[0] - x0[0]) / sm.step_time)}
        for impact_model, mspec in maps.items():
            sm.cspec = mspec
            xp = sm.model_step(x0, qc, x0, model)
            key = (
                "residual_max"
                if impact_model == spec.collision.impact_model
                else (f"residual_max_{impact_model.replace('-', '_')}")
            )
            entry[key] = float(np.max(np.abs(xp - x0)))
        sm.cspec = spec
        out[f"{model}_model"] = entry
    return out


def mujoco_gait_plan(
    p: BallWalkerParams,
    spec: BallWalkerSpec,
    seed: GaitPlan,
    variant: str,
    walker: dict[str, float] | None = None,
) -> GaitPlan:
    """The MuJoCo plan as a GaitPlan (one exact optimum; stats = the report) at the seed's
    speed and step time, seeded from the rigid plan ``seed`` (its best optimum); a plan with no
    optimum (``best`` None, ``message`` why) when none is found. ``p`` is the nominal model
    (``walker``: the nominal values on top of ``variant``)."""
    t0 = time.perf_counter()
    speed, T = float(seed.speed), float(seed.step_time)
    if seed.best is None:
        return GaitPlan([], None, 0.0, 0.0, T, speed, True, p, spec, {}, seed.message)
    sx, sq = np.asarray(seed.best.x0, float), np.asarray(seed.best.qc_minus, float)
    sm = ContactStepMap(sx, walker, speed, T, variant=variant, prediction="nonlinear", cspec=spec)
    start = find_start(start_inputs(variant, p, speed, T))
    try:
        try:
            if start is None:
                raise NoGaitError("no committed start")
            mp = plan_on_mujoco(sm, sx, sq, speed, spec, start)
            mp.report["start"] = "committed warm start"
        except NoGaitError:
            mp = plan_on_mujoco(sm, sx, sq, speed, spec)
            mp.report["start"] = "continuation from the rigid plan"
    except NoGaitError as exc:
        stats = {"plan_model": "mujoco", "mujoco_evaluations": sm.evaluations}
        wall = time.perf_counter() - t0
        return GaitPlan([], None, 0.0, wall, T, speed, True, p, spec, stats, str(exc))
    opt = Optimum(mp.x0, mp.report["cycle_residual_max"], np.nan, True, mp.qc_minus, {}, True, [])
    wall = time.perf_counter() - t0
    return GaitPlan([opt], opt, 1.0, wall, T, speed, True, p, spec, mp.report, "")
