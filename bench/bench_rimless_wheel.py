"""Rimless wheel benchmarks, printed as ratios against a baseline run alongside.

1. The analytic Q-bar sweep (eqs. 20-22, 33 with the existence check; the 11 x 11 matrix
   exponentials batched over the grid) against the nonlinear numeric sweep on the same grid
   (solve_ivp step maps: own fixed point, finite-difference Q-bar, (34)-(35)). Target >= 1000x.
2. MuJoCo throughput with the output-following controller and impact detection (physics
   steps per second; the compiled loop of ``WheelSim.run``) against raw ``mj_step`` (a Python
   loop of the bindings' call) and open-loop ``mujoco.rollout`` (1 thread) on the same model
   from the same state, same number of steps, timed in the same run. Target >= 0.5 of raw
   ``mj_step``.

Each timing is the best of ``--repeat`` interleaved runs (the machine is shared); with
``--clock cpu`` the MuJoCo throughputs are timed in process CPU time (all three run on this
thread; on a loaded machine it leaves out the waits).
Usage: python bench/bench_rimless_wheel.py [--grid 0.3:1.0:36] [--repeat 3] [--clock wall|cpu]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: avoid thread contention
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

from ballwalk_sim.cli_common import parse_range
from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.params import rimless_wheel as RP
from ballwalk_sim.sim import rimless_wheel_rollout as RS
from ballwalk_sim.theory import rimless_wheel as rw
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref


def sweep_ratio(grid: list[float], repeat: int) -> tuple[float, float, float]:
    plant = RP.load()
    p = RP.wheel_params(plant)
    pp = p.point_foot()
    best_a, best_n, best_loop = float("inf"), float("inf"), float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(20):  # the analytic sweep is too fast to time once
            rw.analytic_sweep(pp, grid)
        best_a = min(best_a, (time.perf_counter() - t0) / 20)
        t0 = time.perf_counter()
        for _ in range(20):
            for t in grid:
                rw.analytic(pp, t)
        best_loop = min(best_loop, (time.perf_counter() - t0) / 20)
        t0 = time.perf_counter()
        for t in grid:
            rw_ref.numeric(p, t, linear=False)
        best_n = min(best_n, time.perf_counter() - t0)
    return best_a, best_n, best_loop


CLOCK = time.perf_counter  # the MuJoCo throughputs' clock (--clock cpu: time.process_time)


def throughput(tset: float, impacts: int, repeat: int) -> tuple[float, float, float]:
    """Physics steps per second: (controller + events, raw mj_step, raw mujoco.rollout)."""
    plant = RP.load()
    p = RP.wheel_params(plant)
    vplus = rw_ref.numeric(p, tset, linear=False).vplus_eq
    sim = RS.build_sim(plant, load_controller_spec(None, tset=tset))
    m = plant.model
    best_c, best_r, best_o = float("inf"), float("inf"), float("inf")
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    n_steps = 0
    for _ in range(repeat):
        sim.set_post_impact(vplus)
        t0 = CLOCK()
        res = sim.run(impacts)
        el = CLOCK() - t0
        assert res.ok, res.message
        n_steps = round(sim.data.time / m.opt.timestep)
        best_c = min(best_c, el / n_steps)
        sim.set_post_impact(vplus)
        d = sim.data
        d.ctrl[:] = 0.0
        t0 = CLOCK()
        for _ in range(n_steps):
            mujoco.mj_step(m, d)
        best_r = min(best_r, (CLOCK() - t0) / n_steps)
        sim.set_post_impact(vplus)
        state0 = np.zeros((1, mujoco.mj_stateSize(m, spec)))
        mujoco.mj_getState(m, sim.data, state0[0], spec)
        control = np.zeros((1, n_steps, m.nu))
        t0 = CLOCK()
        rollout.rollout(m, mujoco.MjData(m), state0, control)
        best_o = min(best_o, (CLOCK() - t0) / n_steps)
    return 1.0 / best_c, 1.0 / best_r, 1.0 / best_o


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="0.3:1.0:36", help="T_set grid START:STOP:N (s)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--impacts", type=int, default=4)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = ap.parse_args()
    if args.clock == "cpu":
        global CLOCK
        CLOCK = time.process_time
    grid = parse_range(args.grid)
    a, n, loop = sweep_ratio(grid, args.repeat)
    print(
        f"Q-bar sweep over {len(grid)} T_set values: analytic {a * 1e3:.3f} ms (batched), "
        f"nonlinear numeric {n * 1e3:.1f} ms -> analytic is {n / a:.0f}x faster "
        "(target >= 1000x)"
    )
    print(f"  (analytic one T_set at a time: {loop * 1e3:.3f} ms, {n / loop:.0f}x)")
    c, r, o = throughput(0.7, args.impacts, args.repeat)
    print(
        f"MuJoCo throughput at T_set 0.7: controller + events {c:,.0f} steps/s, raw mj_step "
        f"{r:,.0f} steps/s -> ratio {c / r:.2f} (target >= 0.5); raw mujoco.rollout (1 thread) "
        f"{o:,.0f} steps/s -> ratio {c / o:.2f}"
    )
    spec1 = load_controller_spec(None, {"period_steps": 1}, 0.7)
    plant = RP.load()
    p = RP.wheel_params(plant)
    sim = RS.build_sim(plant, spec1)
    vplus = rw_ref.numeric(p, 0.7, linear=False).vplus_eq
    per = float("inf")
    for _ in range(args.repeat):
        sim.set_post_impact(vplus)
        t0 = CLOCK()
        sim.run(2)
        per = min(per, (CLOCK() - t0) / (sim.data.time / plant.model.opt.timestep))
    print(
        f"  (with the torque re-evaluated every physics step: {1 / per:,.0f} steps/s, "
        f"ratio {(1 / per) / r:.2f})"
    )


if __name__ == "__main__":
    main()
