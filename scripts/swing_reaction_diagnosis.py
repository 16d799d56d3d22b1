"""Diagnosis (not product): how the contact swing's real swing foot makes the contact mode lose
speed. Measures, per single support, the swing foot's reaction on the stance chain as a
generalized force Q on the nominal model's coordinates [theta0, theta1, theta2, l] (virtual
work of the hip wrench through the nominal Jacobians of the lump point pM and angle b), the
touchdown time against T, the servo's tracking error and qc- at touchdown, and the speed with
diagnostic-only cancellations applied by xfrc_applied:

  none      the product run
  gravity   the swing foot's weight cancelled (+m1 g at its CoM; the servo's gravity
            feed-forward removed with it, so the hip feels no gravity torque either)
  reaction  the swing foot's whole wrench on the lump cancelled at the hip (MuJoCo's cfrc_int
            of the foot, one physics step old): the stance chain feels no swing leg at all
  inertial  the reaction minus its static-gravity part (force m1 g and its moment about the hip)

  python scripts/swing_reaction_diagnosis.py [--speed 0.1] [--step-time 0.6] [--steps 20]
      [--impact-model paper] [--cancel none,gravity,reaction,inertial] [--swing-compensation M]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import mujoco
import numpy as np

from ballwalk_sim.analysis.ball_walker_validation import (
    CASES,
    CONTACT_POINT,
    OperatingPoint,
    point_scenario,
)
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_setup import setup_for
from ballwalk_sim.theory.ball_walker.dynamics import INPUT_SELECT, jacobians, mass_matrix


def hip_wrench_on_lump(
    run: BallWalkerRun, foot: int, with_ext: bool = False
) -> tuple[np.ndarray, float]:
    """The swing foot's force (world x, z; N) and torque about the hip (+y; N m) on the lump,
    from MuJoCo's cfrc_int (needs mj_rnePostConstraint), as the paper's (x, y, clockwise).
    with_ext: cfrc_int + cfrc_ext of the (leaf) foot, its free-body demand, so that a contact
    force on the foot is not counted as the swing leg's reaction."""
    d, lay = run.d, run.lay
    c = d.subtree_com[run.m.body_rootid[foot]]
    w = d.cfrc_int[foot].copy()
    if with_ext:  # add the contact part of cfrc_ext (cfrc_ext less the com-based xfrc_applied)
        fx = d.xfrc_applied[foot]
        w += d.cfrc_ext[foot]
        w[3:] -= fx[:3]
        w[:3] -= fx[3:] + np.cross(d.xipos[foot] - c, fx[:3])
    tau_c, f = w[:3], w[3:]
    r = d.xipos[lay.torso] - c  # hip (the torso's CoM) from the com-based point
    tau_h_y = tau_c[1] - (r[2] * f[0] - r[0] * f[2])  # torso -> foot torque about the hip
    return -np.array([f[0], f[2]]), -float(tau_h_y)


def gravity_wrench_on_lump(run: BallWalkerRun, foot: int) -> tuple[np.ndarray, float]:
    """The static-gravity part of the foot's wrench on the lump: m1 g down at the hip and its
    moment (S - h) x m1 g about the hip (paper frame)."""
    d, m = run.d, run.m
    mg = float(m.body_mass[foot]) * -float(m.opt.gravity[2])
    r = d.xipos[foot] - d.xipos[run.lay.torso]
    return np.array([0.0, -mg]), float(r[0] * mg)  # (r x F)_y = r_z F_x - r_x F_z, F_z = -mg


def generalized(run: BallWalkerRun, F: np.ndarray, tau: float) -> np.ndarray:
    """Q = JM^T F + Jb tau on [theta0, theta1, theta2, l] (nominal Jacobians, observed theta)."""
    x = run.obs.leg_state(run.d, run.stance)
    J = jacobians(run.th.p_nom, x[:4])
    return J["M"].T @ F + J["b"] * tau


class Diagnosis:
    def __init__(self, run: BallWalkerRun, cancel: str) -> None:
        self.run, self.cancel = run, cancel
        self.q_acc: list[np.ndarray] = []
        self.sw_contact: list[float] = []
        self.q_sq: list[np.ndarray] = []
        self.step_contact: list[list[float]] = []
        self.tau_check: list[float] = []
        self.step_q: list[np.ndarray] = []
        self.touch: list[dict] = []
        self._servo_apply = run.servo.apply
        run.servo.apply = self.servo_apply
        self._exchange = run.contact.exchange
        run.contact.exchange = self.exchange
        self._plan = run.contact.plan_swing
        run.contact.plan_swing = self.plan_swing
        self.x_start = None
        self.last = None
        self.ff_written: dict[int, float] = {}
        self.ff_added: dict[int, float] = {}

    def swing_foot(self) -> int:
        return self.run.lay.legs[1 - self.run.stance].foot

    def servo_apply(self, d: mujoco.MjData, t: float) -> None:
        self._servo_apply(d, t)
        run = self.run
        if self.cancel == "gravity" and run.servo.active:
            # remove the gravity feed-forward of the swing foot from the servo (it has none now)
            m, foot = run.m, self.swing_foot()
            jac = np.zeros((3, m.nv))
            mujoco.mj_jacBodyCom(m, d, jac, None, foot)
            g_gen = float(m.body_mass[foot]) * (jac.T @ m.opt.gravity)  # generalized gravity
            L, act, leg = run.lay.legs[run.servo.leg], run.act, run.servo.leg
            for dof, a, gear in (
                (L.hip_v, act.hip[leg], act.gear_hip[leg]),
                (L.leg_v, act.leg[leg], act.gear_leg[leg]),
                (L.ankle_v, act.ankle[leg], act.gear_ankle[leg]),
            ):
                d.ctrl[a] += g_gen[dof] / gear  # bias = -gravity: subtract it back out

    def install(self) -> None:
        """Wrap mujoco.mj_step2 / mj_step (the run calls them through the module): the cancel
        is applied from the last physics step's measurement (one step old); the measurement is
        taken right after each mj_step2, where contacts, forces and qacc agree."""
        self._step2, self._step = mujoco.mj_step2, mujoco.mj_step
        mujoco.mj_step2 = self.step2

        def step(m, d, nstep=1):
            for _ in range(nstep):
                mujoco.mj_step1(m, d)
                self.step2(m, d)

        mujoco.mj_step = step

    def uninstall(self) -> None:
        mujoco.mj_step2, mujoco.mj_step = self._step2, self._step

    def step2(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        run = self.run
        active = run.servo.active
        foot = self.swing_foot()
        torso = run.lay.torso
        d.xfrc_applied[foot] = 0.0
        d.xfrc_applied[torso] = 0.0  # (the diagnosis has no push)
        if active and self.cancel == "gravity":
            d.xfrc_applied[foot, 2] = float(m.body_mass[foot]) * -float(m.opt.gravity[2])
        elif active and self.cancel in ("reaction", "inertial") and self.last is not None:
            (F, tau), (Fg, taug) = self.last
            Fc, tc = (F - Fg, tau - taug) if self.cancel == "inertial" else (F, tau)
            d.xfrc_applied[torso, 0] = -Fc[0]
            d.xfrc_applied[torso, 2] = -Fc[1]
            d.xfrc_applied[torso, 4] = -tc
        if active and self.cancel in ("ff-actuated", "ff-lsq") and self.last is not None:
            self.feedforward(d)
        self._step2(m, d)
        self.last = None
        if not active:
            return
        mujoco.mj_rnePostConstraint(m, d)
        # the foot's own demand m (a - g) (+ inertia), less what xfrc and contacts supply:
        # the torso -> foot wrench when the foot is free; its reaction is on the lump
        ext = d.cfrc_ext[foot, 3:] - d.xfrc_applied[foot, :3]
        self.sw_contact.append(float(np.linalg.norm(ext)))
        F, tau = hip_wrench_on_lump(run, foot, with_ext=True)
        Fg, taug = gravity_wrench_on_lump(run, foot)
        self.last = ((F, tau), (Fg, taug))
        self.q_acc.append(generalized(run, F, tau))
        self.q_sq.append(self.q_acc[-1] ** 2)
        self.tau_check.append(tau + float(d.ctrl[run.act.hip[run.servo.leg]]))

    def feedforward(self, d: mujoco.MjData) -> None:
        """Stance actuators' feed-forward from the last measured Q (ideal knowledge of the
        swing reaction): ff-actuated u = -Q[2:4]; ff-lsq u = argmin |M^-1 (S u + Q)|."""
        run = self.run
        (F, tau), _ = self.last
        x = run.obs.leg_state(d, run.stance)
        J = jacobians(run.th.p_nom, x[:4])
        Q = J["M"].T @ F + J["b"] * tau
        if self.cancel == "ff-actuated":
            u = -Q[2:4]
        else:
            Minv = np.linalg.inv(mass_matrix(run.th.p_nom, x[:4]))
            u = -np.linalg.lstsq(Minv @ INPUT_SELECT, Minv @ Q, rcond=None)[0]
        ia, sa, il, sl = run.lqr._map[run.stance]
        for idx, scale, val in ((ia, sa, u[0]), (il, sl, u[1])):
            base = d.ctrl[idx]
            if self.ff_written.get(idx) == base:
                base -= self.ff_added[idx]
            self.ff_added[idx] = val * scale
            d.ctrl[idx] = base + val * scale
            self.ff_written[idx] = d.ctrl[idx]

    def plan_swing(self, x_start):
        self.x_start = x_start.copy()
        if self.q_acc:
            self.step_q.append(np.mean(self.q_acc, axis=0))
        self.q_acc = []
        if self.sw_contact:
            c = np.array(self.sw_contact)
            self.step_contact.append([round(float(np.mean(c > 1e-6)), 4), round(float(np.mean(c)), 1)])
        self.sw_contact = []
        return self._plan(x_start)

    def exchange(self, x_minus, sp, *a, **k):
        run = self.run
        d = run.d
        t_td = float(d.time) - run.t_step_start
        q_ref, qd_ref, _ = run.servo.reference(float(d.time))
        L = run.lay.legs[run.servo.leg]
        q = d.qpos[[L.hip_q, L.leg_q, L.ankle_q]]
        qd = d.qvel[[L.hip_v, L.leg_v, L.ankle_v]]
        xf_plan = run.th.end_state(self.x_start)
        self.touch.append(
            {
                "t_touchdown": t_td,
                "servo_q_err": (q - q_ref).tolist(),
                "servo_qd_err": (qd - qd_ref).tolist(),
                "servo_q_err_at_T": None,
                "x_minus_err": (x_minus - xf_plan).tolist(),
                "Q_mean": np.mean(self.q_acc, axis=0).tolist() if self.q_acc else None,
            }
        )
        imp = self._exchange(x_minus, sp, *a, **k)
        self.touch[-1]["qc_err"] = (imp.qc_minus_measured - imp.qc_minus_planned).tolist()
        x0 = run.th.x0
        self.touch[-1]["x_plus_collision_err"] = (imp.x_plus_collision - x0).tolist()
        self.touch[-1]["x_plus_impact_err"] = (imp.x_plus_impact - x0).tolist()
        pred = sp.predicted_x_plus if sp.predicted_x_plus is not None else x0
        self.touch[-1]["collision_vs_reset"] = (imp.x_plus_collision - pred).tolist()
        self.touch[-1]["impact_vs_collision"] = (imp.x_plus_impact - imp.x_plus_collision).tolist()
        self.touch[-1]["reset_pred_err"] = (pred - x0).tolist()
        return imp


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default=CONTACT_POINT.variant)
    ap.add_argument("--speed", type=float, default=CONTACT_POINT.speed)
    ap.add_argument("--step-time", type=float, default=CONTACT_POINT.step_time)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--impact-model", default="paper")
    ap.add_argument("--cancel", default="none,gravity,reaction,inertial")
    ap.add_argument("--swing-compensation", default=None)
    ap.add_argument("--reset", default="on")
    a = ap.parse_args()
    point = OperatingPoint(a.variant, a.speed, a.step_time, CONTACT_POINT.starts)
    for cancel in a.cancel.split(","):
        sc = point_scenario(point, CASES[0], a.reset == "on", a.steps)
        opts = {**sc.options, "impact_model": a.impact_model}
        if a.swing_compensation:
            opts["swing_compensation"] = a.swing_compensation
        sc = dataclasses.replace(sc, options=opts)
        setup = setup_for(sc)
        run = BallWalkerRun(setup.plant, setup.theory, setup.options)
        diag = Diagnosis(run, cancel)
        diag.install()
        t0 = time.perf_counter()
        try:
            res = run.run()
        finally:
            diag.uninstall()
        s = res.summary
        tt = diag.touch
        qs = np.array([t["Q_mean"] for t in tt if t["Q_mean"] is not None])
        qc = np.array([t["qc_err"] for t in tt if "qc_err" in t])
        print(
            json.dumps(
                {
                    "cancel": cancel,
                    "impact_model": a.impact_model,
                    "speed_plan": a.speed,
                    "T": a.step_time,
                    "status": res.status,
                    "message": res.message,
                    "steps": s.get("steps_completed"),
                    "speed_ratio": (s.get("mean_speed") or 0.0) / a.speed,
                    "post_impact_error_max": s.get("post_impact_error_max"),
                    "post_impact_error_median": s.get("post_impact_error_median"),
                    "t_touchdown_minus_T_ms": [
                        round((t["t_touchdown"] - a.step_time) * 1e3, 2) for t in tt[:6]
                    ],
                    "Q_step_mean_median": np.median(qs, axis=0).round(2).tolist()
                    if qs.size
                    else None,
                    "qc_err_abs_median": np.median(np.abs(qc), axis=0).round(3).tolist()
                    if qc.size
                    else None,
                    "servo_q_err_first": tt[0]["servo_q_err"] if tt else None,
                    "servo_qd_err_first": tt[0]["servo_qd_err"] if tt else None,
                    "x_minus_err_median_abs": np.median(
                        np.abs([t["x_minus_err"] for t in tt]), axis=0
                    )
                    .round(4)
                    .tolist()
                    if tt
                    else None,
                    "hip_torque_check_median": float(np.median(np.abs(diag.tau_check)))
                    if diag.tau_check
                    else None,
                    "x_plus_collision_err_median": np.median(
                        [t["x_plus_collision_err"] for t in tt], axis=0
                    )
                    .round(3)
                    .tolist()
                    if tt
                    else None,
                    "x_plus_impact_err_median": np.median(
                        [t["x_plus_impact_err"] for t in tt], axis=0
                    )
                    .round(3)
                    .tolist()
                    if tt
                    else None,
                    **{
                        k + "_median": np.median([t[k] for t in tt], axis=0).round(3).tolist()
                        for k in ("collision_vs_reset", "impact_vs_collision", "reset_pred_err")
                        if tt
                    },
                    "x_plus_err_median": np.median(
                        [np.asarray(st.x_plus) - run.th.x0 for st in res.steps], axis=0
                    )
                    .round(3)
                    .tolist()
                    if res.steps
                    else None,
                    "swing_contact_frac_meanFz": diag.step_contact[:8],
                    "Q_l_per_step": [round(t["Q_mean"][3], 1) for t in tt if t["Q_mean"]][:10],
                    "Q_rms": np.sqrt(np.mean(diag.q_sq, axis=0)).round(2).tolist()
                    if diag.q_sq
                    else None,
                    "wall_s": round(time.perf_counter() - t0, 1),
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
