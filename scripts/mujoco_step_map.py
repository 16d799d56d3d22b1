"""The ball walker's MuJoCo step map in the contact swing (issue: real MuJoCo impacts): is there
a gait of the real contact mode, a fixed point s = F(s; qc-) of one MuJoCo step (servoed real
swing foot, MuJoCo's own impact, LQR balance, reset off)? One JSON line per command.

  python scripts/mujoco_step_map.py walk S QC [--start X] [--steps N] [--walker JSON] [--xref S]
      [--plant JSON] [--noise SIGMA] [--seed K] [--reset off|linear|nonlinear] [--speed V]
  python scripts/mujoco_step_map.py floquet S QC [--start X] [--walker JSON] [--xref S]
  python scripts/mujoco_step_map.py fixed-point S QC [--start X] [--iters N]
  python scripts/mujoco_step_map.py sensitivity S QC [--walker JSON] [--h 1e-8]
  python scripts/mujoco_step_map.py solve S QC [--walker JSON] [--speed V] [--nfev N]
  python scripts/mujoco_step_map.py search S QC [--walker JSON] [--n N] [--steps N] [--seed K]

S (8 values), QC (5 values): JSON lists (the start / plan x0 and the plan's qc-); --walker:
walker parameters on top of the long-sole variant (e.g. '{"l_heel": 0.25, "l_toe": 0.3}');
--xref: the reference of the affine end-state prediction (default S); --start: the start state
(default S; the plan stays S, QC); --plant: plant-only parameters (model error, e.g. cases
(a) '{"m2": 70, "I2": 15}' --noise 0.2); --reset: the Section V reset for walk (default off;
--speed is then its speed constraint (36)). walk: the run (status,
steps, speed, post-impact states, stance normal force, impulses MuJoCo vs collision model);
floquet: |eigenvalues| of the central-difference dF/dx at the start (a fixed point: from
fixed-point; `ballwalk floquet ball-walker --swing contact --no-reset` does both) beside the
rigid nonlinear and the linear model's same step (stance, same IK touchdown, collision model);
fixed-point: Newton on the start with the plan held;
sensitivity: max |F(s + h e_k) - F(s)| / h per k; solve: least squares on
[F(s) - s, 10 (speed - V)] over s and the servo's qc- (scipy trf, FD Jacobian); search: random
starts around (S, QC), walked --steps steps, the longest walk kept.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares

from ballwalk_sim.analysis.floquet_ball_walker_contact import rigid_model_floquet
from ballwalk_sim.sim.ball_walker_step_map import SERVO_QC, ContactStepMap


def walk_row(
    sm: ContactStepMap, s: np.ndarray, qc: np.ndarray, start: np.ndarray, steps: int
) -> dict:
    t0 = time.perf_counter()
    r, normal = sm.walk_measured(s, qc, steps, start)
    xs = [st.x_plus for st in r.steps if st.x_plus is not None]
    imp = [st.impact for st in r.steps if st.x_plus is not None]
    f1 = np.array([i.impulses["F1"] for i in imp]) if imp else np.zeros((0, 2))
    f1m = np.array([i.impulses_model["F1"] for i in imp]) if imp else np.zeros((0, 2))
    rel = np.linalg.norm(f1 - f1m, axis=1) / np.linalg.norm(f1m, axis=1) if imp else []
    last = xs[-1] if xs else None
    lo, hi = sm.p.theta1_limits
    s_ = r.summary
    return {
        "status": r.status,
        "message": r.message,
        "steps": s_.get("steps_completed"),
        "mean_speed": s_.get("mean_speed"),
        "theta1_range": [s_.get("theta1_min"), s_.get("theta1_max")],
        "theta1_limits": [lo, hi],
        "sole_margin_min": None
        if s_.get("theta1_min") is None
        else min(s_["theta1_min"] - lo, hi - s_["theta1_max"]),
        "normal_force_min": float(normal.min()) if normal.size else None,
        "x_plus_last": None if last is None else last.tolist(),
        "x_plus_minus_start_max": None if not xs else float(np.max(np.abs(np.array(xs) - start))),
        "x_plus_last_change": None if len(xs) < 2 else float(np.max(np.abs(xs[-1] - xs[-2]))),
        "F1_mujoco_mean": f1.mean(0).tolist() if len(f1) else None,
        "F1_model_mean": f1m.mean(0).tolist() if len(f1m) else None,
        "F1_rel_err_median": float(np.median(rel)) if len(rel) else None,
        "wall_s": time.perf_counter() - t0,
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "cmd", choices=("walk", "floquet", "fixed-point", "sensitivity", "solve", "search")
    )
    ap.add_argument("s")
    ap.add_argument("qc")
    ap.add_argument("--walker", default="{}")
    ap.add_argument("--xref")
    ap.add_argument("--start")
    ap.add_argument("--iters", type=int, default=4)
    ap.add_argument("--plant", default="{}")
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--reset", choices=("off", "linear", "nonlinear"), default="off")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--speed", type=float, default=0.2)
    ap.add_argument("--step-time", type=float, default=0.5)
    ap.add_argument("--h", type=float, default=1e-8)
    ap.add_argument("--nfev", type=int, default=60)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    s, qc = np.array(json.loads(a.s), float), np.array(json.loads(a.qc), float)
    xref = s if a.xref is None else np.array(json.loads(a.xref), float)
    start = s if a.start is None else np.array(json.loads(a.start), float)
    sm = ContactStepMap(
        xref,
        json.loads(a.walker),
        a.speed,
        a.step_time,
        plant_params=json.loads(a.plant),
        noise_sigma=a.noise,
        seed=a.seed,
        reset=a.reset != "off",
        reset_model="linear" if a.reset == "off" else a.reset,
    )
    row: dict = {
        "cmd": a.cmd,
        "variant": "long-sole",
        "plan_model": "mujoco step map (contact swing)",
        "s": s.tolist(),
        "qc": qc.tolist(),
        "walker": sm.walker,
        "plant": sm.plant_params,
        "noise_sigma": a.noise,
        "seed": a.seed,
        "reset": a.reset,
    }
    if a.cmd == "walk":
        row |= walk_row(sm, s, qc, start, a.steps)
    elif a.cmd == "floquet":
        J = sm.jacobian_at(s, qc, start)
        rec = sm.step(s, qc, start)
        mu = np.linalg.eigvals(J) if np.all(np.isfinite(J)) else None
        row["residual_max"] = None if rec is None else float(np.max(np.abs(rec.x_plus - start)))
        row["multipliers"] = None if mu is None else sorted(np.abs(mu).tolist(), reverse=True)
        for model, m in rigid_model_floquet(sm, s, qc, start).items():
            mult = m["multipliers"]
            row[f"{model}_model_residual_max"] = m["residual_max"]
            row[f"{model}_model_multipliers"] = None if mult is None else np.abs(mult).tolist()
    elif a.cmd == "fixed-point":
        t0 = time.perf_counter()
        fp = sm.fixed_point(s, qc, start, a.iters)
        row |= {
            "x_star": fp.x.tolist(),
            "residuals": fp.residuals,
            "multipliers": fp.multipliers.tolist() if np.all(np.isfinite(fp.jacobian)) else None,
            "wall_s": time.perf_counter() - t0,
        }
    elif a.cmd == "sensitivity":
        row |= {"h": a.h, "gain": [sm.sensitivity(s, qc, k, a.h, start) for k in range(8)]}
    elif a.cmd == "solve":
        idx = [*range(8), *(8 + k for k in SERVO_QC)]
        z0 = np.concatenate([s, qc])

        def full(y: np.ndarray) -> np.ndarray:
            z = z0.copy()
            z[idx] = y
            return z

        t0 = time.perf_counter()
        res = least_squares(
            lambda y: sm.residual(full(y), fail=3.0),
            z0[idx],
            method="trf",
            diff_step=1e-3,
            x_scale=np.r_[np.full(4, 0.1), np.ones(7)],
            max_nfev=a.nfev,
        )
        z = full(res.x)
        row |= {
            "residual_norm": float(np.linalg.norm(res.fun)),
            "residual": res.fun.tolist(),
            "status": res.message,
            "s_out": z[:8].tolist(),
            "qc_out": z[8:].tolist(),
            "evaluations": sm.evaluations,
            "wall_s": time.perf_counter() - t0,
        }
    else:
        rng = np.random.default_rng(a.seed)
        best, hist = None, {}
        for i in range(a.n):
            si, qi = s.copy(), qc.copy()
            if i:
                si[:4] += rng.normal(0, [0.02, 0.05, 0.05, 0.01])
                si[4:] += rng.normal(0, [0.05, 0.3, 0.3, 0.05])
                qi[list(SERVO_QC)] += rng.normal(0, [0.5, 0.5, 0.1])
            r = sm.walk(si, qi, a.steps)
            k = r.summary.get("steps_completed", 0)
            hist[k] = hist.get(k, 0) + 1
            if best is None or k > best["steps"]:
                best = {
                    "steps": k,
                    "s": si.tolist(),
                    "qc": qi.tolist(),
                    "speed": r.summary.get("mean_speed"),
                }
        row |= {"best": best, "steps_histogram": dict(sorted(hist.items()))}
    print(json.dumps(row, default=lambda v: np.asarray(v).tolist()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
