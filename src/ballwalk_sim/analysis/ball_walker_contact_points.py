"""The ball walker's contact swing mode at its operating points (plan speed, step time T,
variant): what one MuJoCo run with real impacts achieved against its plan.

Yu Zheng and Katsu Yamane, "Optimization and Control of Cyclic Biped Locomotion on a Rolling
Ball": the plan is gait (33), the impact the collision model (17)-(29), the reset Section V. In
the contact swing the impact is MuJoCo's own (servoed real swing foot); each step's record holds
the impulses integrated from MuJoCo's contact forces beside the collision model's on the
measured pre-impact state. Works on a rollout's JSON (``RolloutResult.to_json()``) or a sweep
record (the same keys: status, message, summary, steps). Units: rad, rad/s, N s.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ballwalk_sim.formatting import cell
from ballwalk_sim.sim.ball_walker_prediction import nonlinear_walk, start_state
from ballwalk_sim.sim.ball_walker_setup import Setup
from ballwalk_sim.sim.result import DIVERGED, ERROR, FALL

IMPULSE = "F1"  # the swing foot-cylinder impulse (tangential, normal), eq. (17)-(29)


def impulse_errors(steps: list[dict[str, Any]], name: str = IMPULSE) -> np.ndarray:
    """Per step with a MuJoCo impact: (|F_mujoco - F_model|, |F_model|) of impulse ``name``
    (2-vectors, N s), shape (n, 2); steps without both (kinematic swing, a failed touchdown)
    are skipped."""
    out = []
    for s in steps:
        mj, model = s.get("impulses", {}).get(name), s.get("impulses_model", {}).get(name)
        if mj is None or model is None:
            continue
        mj, model = np.asarray(mj, float), np.asarray(model, float)
        out.append((float(np.linalg.norm(mj - model)), float(np.linalg.norm(model))))
    return np.asarray(out).reshape(-1, 2)


def impulse_relative_errors(steps: list[dict[str, Any]], name: str = IMPULSE) -> np.ndarray:
    """|F_mujoco - F_model| / |F_model| per step (``impulse_errors``; a zero model impulse is
    skipped). Near an impulse-free touchdown the ratio is large however small the miss: read
    it beside the absolute error."""
    e = impulse_errors(steps, name)
    keep = e[:, 1] > 0
    return e[keep, 0] / e[keep, 1]


def point_summary(run: dict[str, Any]) -> dict[str, Any]:
    """One contact-mode run as an operating point: variant, plan speed, T, status, steps,
    mean speed and its ratio to the plan's, post-impact error (max, median), F1 impulse error
    MuJoCo vs collision model (median: N s and relative) and sole use (heel, toe: fraction of
    the sole's length reached)."""
    s = run.get("summary", run)  # a sweep record nests the summary, a rollout JSON does not
    # a run without a gait has no plan fields in its summary: a sweep record's scenario has them
    opts = run.get("scenario", {}).get("options", {})
    speed = s.get("speed_target", opts.get("speed"))
    step_time = s.get("step_time", opts.get("step_time"))
    mean = s.get("mean_speed")
    steps = run.get("steps", [])
    rel, err = impulse_relative_errors(steps), impulse_errors(steps)[:, 0]
    return {
        "variant": s.get("variant"),
        "speed": speed,
        "step_time": step_time,
        "reset": s.get("reset", opts.get("reset")),
        "status": run["status"],
        "message": run.get("message", ""),
        "steps": s.get("steps_completed") or 0,
        "steps_requested": s.get("steps_requested"),
        "mean_speed": mean,
        "speed_ratio": mean / speed if mean is not None and speed else None,
        "post_impact_error_max": s.get("post_impact_error_max"),
        "post_impact_error_median": s.get("post_impact_error_median"),
        "impulse_error_median": float(np.median(err)) if err.size else None,  # N s
        "impulse_rel_error_median": float(np.median(rel)) if rel.size else None,
        "sole_use_heel": s.get("sole_use_heel"),
        "sole_use_toe": s.get("sole_use_toe"),
    }


def _closeness(point: dict[str, Any]) -> tuple[float, float, float]:
    """Sort key: full walks first, then |1 - mean speed / plan speed|, then the median
    post-impact error."""
    full = point["steps"] >= (point["steps_requested"] or 0) and point["status"] == "ok"
    ratio = point["speed_ratio"]
    miss = abs(1.0 - ratio) if ratio is not None else np.inf
    err = point["post_impact_error_median"]
    return (0.0 if full else 1.0, miss, err if err is not None else np.inf)


def closest_points(points: list[dict[str, Any]], n: int = 3) -> list[dict[str, Any]]:
    """The ``n`` points closest to the issue's contact-mode targets (all steps walked, mean
    speed near the plan's, post-impact state near the plan's x0), best first."""
    return sorted(points, key=_closeness)[:n]


def points_table(points: list[dict[str, Any]]) -> str:
    """Markdown table of operating points (sorted by variant, T, speed)."""
    head = (
        "| variant | T (s) | plan speed (rad/s) | status, steps | mean speed (rad/s) | "
        "of plan | post-impact err max / median | F1 impulse err median: N s, rel. | "
        "sole used (heel, toe) | failure |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = sorted(points, key=lambda p: (str(p["variant"]), p["step_time"], p["speed"]))
    lines = [
        f"| {p['variant']} | {p['step_time']:g} | {p['speed']:g} | {p['status']}, {p['steps']} | "
        f"{cell(p['mean_speed'], '.4f')} | {cell(p['speed_ratio'], '.2f')} | "
        f"{cell(p['post_impact_error_max'], '.2f')} / "
        f"{cell(p['post_impact_error_median'], '.2f')} | "
        f"{cell(p['impulse_error_median'], '.2f')}, {cell(p['impulse_rel_error_median'], '.2f')} | "
        f"{cell(p['sole_use_heel'], '.2f')}, {cell(p['sole_use_toe'], '.2f')} | "
        f"{p['message']} |"
        for p in rows
    ]
    return head + "\n".join(lines) + "\n"


def nonlinear_prediction(setup: Setup, steps: int | None = None) -> dict[str, Any]:
    """The rigid nonlinear single-support model's walk of the setup (same plan, K, plant
    parameters, touchdown, collision model and reset; no ankle-torque noise: the nonlinear
    walk has none), summarized as the linear walk is: status, steps completed, mean speed
    (rad/s), theta1 range (rad), and the post-impact error max |x+ - x0| to the plan's x0 over
    its impacts (x+: the next step's first state). A step whose contact point leaves the sole
    ends it (fall). steps: the walk's length (default the setup's)."""
    if steps is not None:
        setup = dataclasses.replace(
            setup, options=dataclasses.replace(setup.options, steps=int(steps))
        )
    states, status = nonlinear_walk(setup, start_state(setup))
    lo, hi = setup.theory.p_plant.theta1_limits
    T = setup.options.step_time
    by_step: dict[int, list[np.ndarray]] = {}
    for k, x in states:
        by_step.setdefault(k, []).append(np.asarray(x, float))
    done, roll, message = 0, 0.0, ""
    t1 = [np.inf, -np.inf]
    for k in sorted(by_step):
        xs = np.array(by_step[k])
        t1 = [min(t1[0], float(xs[:, 1].min())), max(t1[1], float(xs[:, 1].max()))]
        if xs[:, 1].min() < lo - 1e-12 or xs[:, 1].max() > hi + 1e-12:
            status, message = FALL, f"contact point left the sole in step {k}"
            break
        if status == ERROR and k == max(by_step):  # this step's touchdown or impact failed
            message = f"touchdown or impact failed in step {k}"
            break
        done += 1
        roll += float(xs[-1, 0] - xs[0, 0])
    if status == DIVERGED:  # the diverged step's states are not in the walk
        message = f"state diverged in step {done}"
    x0 = np.asarray(setup.theory.x0, float)
    post = [float(np.max(np.abs(by_step[k][0] - x0))) for k in sorted(by_step)[1 : done + 1]]
    return {
        "sim": "nonlinear",
        "status": status,
        "message": message,
        "steps_completed": done,
        "mean_speed": roll / (done * T) if done else None,
        "theta1_min": t1[0] if np.isfinite(t1[0]) else None,
        "theta1_max": t1[1] if np.isfinite(t1[1]) else None,
        "post_impact_error_max": max(post) if post else None,
    }
