"""Diagnosis (not product): how the contact swing's real swing foot makes the contact mode lose
speed. Measures, per single support, the swing foot's reaction on the stance chain as a
generalized force Q on the nominal model's coordinates [theta0, theta1, theta2, l] (virtual
work of the hip wrench through the nominal Jacobians of the lump point pM and angle b), the
touchdown time against T, the servo's tracking error and qc- at touchdown, and the speed with
diagnostic-only cancellations applied by xfrc_applied (``analysis.ball_walker_swing_reaction``:
none, gravity, reaction, inertial; residual with --swing-mass lumped: only the part of the
reaction the lumped swing model lacks, i.e. what a swing-PATH-aware model would add). One
JSON line per cancel, with the F1 impulse's median relative error MuJoCo vs the collision model.

  python scripts/swing_reaction_diagnosis.py [--speed 0.1] [--step-time 0.6] [--steps 20]
      [--impact-model paper] [--cancel none,gravity,reaction,inertial,residual]
      [--swing-compensation M] [--swing-mass none|lumped]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from ballwalk_sim.analysis.ball_walker_contact_points import impulse_relative_errors
from ballwalk_sim.analysis.ball_walker_swing_reaction import SwingReactionProbe
from ballwalk_sim.analysis.ball_walker_validation import (
    CASES,
    CONTACT_POINT,
    OperatingPoint,
    point_scenario,
)
from ballwalk_sim.sim.ball_walker import BallWalkerRun
from ballwalk_sim.sim.ball_walker_setup import setup_for


class Diagnosis:
    """Per-step records of one run beside a ``SwingReactionProbe`` (its Q per physics step)."""

    def __init__(self, run: BallWalkerRun, probe: SwingReactionProbe) -> None:
        self.run, self.probe = run, probe
        self.seen = 0
        self.touch: list[dict] = []
        self._exchange = run.contact.exchange
        run.contact.exchange = self.exchange
        self._plan = run.contact.plan_swing
        run.contact.plan_swing = self.plan_swing
        self.x_start = None

    def plan_swing(self, x_start):
        self.x_start = x_start.copy()
        self.seen = len(self.probe.Q)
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
                "Q_mean": np.mean(self.probe.Q[self.seen :], axis=0).tolist()
                if len(self.probe.Q) > self.seen
                else None,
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
    ap.add_argument("--swing-mass", default="none")
    ap.add_argument("--reset", default="on")
    a = ap.parse_args()
    point = OperatingPoint(a.variant, a.speed, a.step_time, CONTACT_POINT.starts)
    for cancel in a.cancel.split(","):
        sc = point_scenario(point, CASES[0], a.reset == "on", a.steps)
        opts = {**sc.options, "impact_model": a.impact_model, "swing_mass": a.swing_mass}
        if a.swing_compensation:
            opts["swing_compensation"] = a.swing_compensation
        sc = dataclasses.replace(sc, options=opts)
        setup = setup_for(sc)
        run = BallWalkerRun(setup.plant, setup.theory, setup.options)
        probe = SwingReactionProbe(run, cancel)
        diag = Diagnosis(run, probe)
        t0 = time.perf_counter()
        with probe:
            res = run.run()
        s = res.summary
        tt = diag.touch
        qs = np.array([t["Q_mean"] for t in tt if t["Q_mean"] is not None])
        qc = np.array([t["qc_err"] for t in tt if "qc_err" in t])
        f1 = impulse_relative_errors(res.to_json()["steps"])
        q_res = np.subtract(probe.Q, probe.Q_held) if probe.Q_held else None
        print(
            json.dumps(
                {
                    "cancel": cancel,
                    "impact_model": a.impact_model,
                    "swing_mass": a.swing_mass,
                    "speed_plan": a.speed,
                    "T": a.step_time,
                    "status": res.status,
                    "message": res.message,
                    "steps": s.get("steps_completed"),
                    "speed_ratio": (s.get("mean_speed") or 0.0) / a.speed,
                    "post_impact_error_max": s.get("post_impact_error_max"),
                    "post_impact_error_median": s.get("post_impact_error_median"),
                    "F1_rel_error_median": float(np.median(f1)) if f1.size else None,
                    "F1_rel_error_max": float(np.max(f1)) if f1.size else None,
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
                    "Q_l_per_step": [round(t["Q_mean"][3], 1) for t in tt if t["Q_mean"]][:10],
                    "Q_rms": np.sqrt(np.mean(np.square(probe.Q), axis=0)).round(2).tolist()
                    if probe.Q
                    else None,
                    "Q_residual_rms": np.sqrt(np.mean(np.square(q_res), axis=0)).round(2).tolist()
                    if q_res is not None
                    else None,
                    "wall_s": round(time.perf_counter() - t0, 1),
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
