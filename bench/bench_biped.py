"""Semicircular-foot biped benchmarks, printed as ratios against a baseline run alongside.

1. The analytic Q-bar sweep (C2, C1, C0 by one augmented matrix exponential per T_set, (22),
   (33); one call per T_set, batched over the grid, and with the integration-free existence
   check) against the nonlinear numeric
   sweep on the same grid (solve_ivp step maps: own fixed point, finite-difference Q-bar,
   (34)-(35)).
2. MuJoCo throughput with the contact-aware output-following controller (two mj_forwardSkip
   probes per step) and impact detection against raw ``mj_step`` on the same model, same
   number of physics steps, and the same loop's MuJoCo calls alone (where the time goes: each
   probe re-runs the acceleration stage and the elliptic-cone Newton solve, so a controlled
   step costs three of them against raw mj_step's one).

Each timing is the best of ``--repeat`` runs (the machine is shared).
Usage: python bench/bench_biped.py [--grid 0.3:1.1:17] [--repeat 3]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import math
import time

import mujoco

from ballwalk_sim.cli_common import parse_range
from ballwalk_sim.control.semicircular_biped import load_controller_spec
from ballwalk_sim.params import semicircular_biped as BP
from ballwalk_sim.params.semicircular_biped import params_from_model
from ballwalk_sim.sim import semicircular_biped_rollout as BS
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory import semicircular_biped_energy as sb_energy
from ballwalk_sim.theory import semicircular_biped_reference as BT
from ballwalk_sim.theory import semicircular_biped_reference as ref


def analytic_qbar(p: sb.BipedParams, tset: float) -> float:
    """(22) and (33) only: C2, C1, C0 from one matrix exponential, no existence check."""
    c = sb_energy.energy_coefficients(p, tset)
    v = (-c.C1 + math.sqrt(c.C1**2 - 4 * c.C2_paper * c.C0)) / (2 * c.C2_paper)
    return c.xi1 - c.C1 / (c.inertia_paper * c.xi1 * v)


def best(fn, repeat: int) -> float:
    out = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="0.3:1.1:17")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--physics-steps", type=int, default=20000)
    args = ap.parse_args()
    grid = parse_range(args.grid)
    p = params_from_model(BP.load().model)

    t_q = best(lambda: [analytic_qbar(p, t) for t in grid], args.repeat)
    t_b = best(lambda: sb_energy.analytic_sweep(p, grid), args.repeat)
    t_a = best(lambda: [sb_energy.predict(p, t) for t in grid], args.repeat)
    t_n = best(lambda: [ref.reference(p, t, "nonlinear") for t in grid], 1)
    print(f"grid: {len(grid)} T_set values")
    print(
        f"analytic Q-bar only        {t_q * 1e3:9.2f} ms   speed-up vs nonlinear {t_n / t_q:9.0f}x"
    )
    print(
        f"analytic Q-bar, batched    {t_b * 1e3:9.2f} ms   speed-up vs nonlinear {t_n / t_b:9.0f}x"
    )
    print(
        f"analytic + existence check {t_a * 1e3:9.2f} ms   speed-up vs nonlinear {t_n / t_a:9.0f}x"
    )
    print(f"nonlinear numeric sweep    {t_n * 1e3:9.2f} ms")

    n = args.physics_steps
    plant = BP.load()
    spec = load_controller_spec(None, {"tset": 0.7})
    sim = BS.build_sim(plant, spec)
    v0 = BT.start_vminus(p, 0.7)

    def controlled() -> None:
        sim.start(sb.xi1_impulse(p) * v0)
        for _ in range(n):
            sim.step_physics()

    raw_model = BP.load().model
    raw_data = mujoco.MjData(raw_model)

    def raw() -> None:
        sim.start(sb.xi1_impulse(p) * v0)
        raw_data.qpos[:] = sim.d.qpos
        raw_data.qvel[:] = sim.d.qvel
        for _ in range(n):
            mujoco.mj_step(raw_model, raw_data)

    def calls_only() -> None:
        """The controlled loop's MuJoCo calls alone: mj_step1, the two probes, mj_step2 (the
        torque from the probes holds the hip angle; no events, no Python controller)."""
        sim.start(sb.xi1_impulse(p) * v0)
        m, d = sim.m, sim.d
        ctrl, qacc, vel = d.ctrl, d.qacc, mujoco.mjtStage.mjSTAGE_VEL
        step1, step2, fwd = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_forwardSkip
        for _ in range(n):
            step1(m, d)
            ctrl[0] = 0.0
            fwd(m, d, vel, 0)
            a0 = qacc[3]
            ctrl[0] = 1.0
            fwd(m, d, vel, 0)
            ctrl[0] = -a0 / (qacc[3] - a0)
            step2(m, d)

    t_c = best(controlled, args.repeat)
    t_r = best(raw, args.repeat)
    t_m = best(calls_only, args.repeat)
    print(f"MuJoCo with controller     {n / t_c:9.0f} steps/s")
    print(f"MuJoCo raw mj_step         {n / t_r:9.0f} steps/s")
    print(
        f"MuJoCo calls alone         {n / t_m:9.0f} steps/s   (mj_step1 + two probes + "
        f"mj_step2: ratio {t_r / t_m:.3f} is this algorithm's ceiling)"
    )
    print(
        f"time per step: controlled {t_c / n * 1e6:.1f} us = MuJoCo calls {t_m / n * 1e6:.1f} us "
        f"+ Python {(t_c - t_m) / n * 1e6:.1f} us; raw mj_step {t_r / n * 1e6:.1f} us"
    )
    print(f"throughput ratio controlled/raw {t_r / t_c:.3f}")


if __name__ == "__main__":
    main()
