"""Sweep throughput of every shipped spec against raw ``mj_step`` of the same model.

For each spec in scripts/sweeps/ (or those named) this runs the sweep as ``ballwalk sweep``
does (local pool, ``--workers``, the default engine) into a temporary folder and prints

  cases/s            finished cases per wall-clock second
  steps/s per core   physics steps of all cases (their summaries' ``physics_steps``) per
                     wall-clock second per worker
  raw mj_step        single-thread ``mj_step`` of the spec's base plant from the walker's start
                     state, in 500-step chunks, timed right before and right after the sweep
  ratio              steps/s per core over the mean raw rate (target >= 0.5)
  CPU-time ratio     the same in CPU time: physics steps per CPU second of the workers
                     (getrusage of the reaped pool processes) over raw ``mj_step`` per CPU
                     second of this process (on a loaded machine wall time counts the waits)

Specs on the paper's linear model (no MuJoCo) print cases/s only. ``--cases N`` runs the first
N cases of each spec (a quick check; the README's figures are whole sweeps).

    python bench/bench_sweep.py [SPEC.toml ...] [--workers 2] [--cases N] [--engine auto]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import dataclasses
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from ballwalk_sim.sweep import results_dir, run_sweep
from ballwalk_sim.sweep_spec import SweepSpec, load_sweep_spec

ROOT = Path(__file__).resolve().parents[1]
RAW_STEPS = 20_000
CHUNK = 500


def start_state(spec: SweepSpec) -> tuple[mujoco.MjModel, mujoco.MjData] | None:
    """The base scenario's plant and MjData at the walker's start state (None: no MuJoCo).
    A ball-walker base without a gait (the contact-speed spec's paper 0.2 rad/s plan) times
    the first case that has one."""
    base = spec.base
    if base.walker == "rimless-wheel":
        from ballwalk_sim.control.rimless_wheel import load_controller_spec
        from ballwalk_sim.params import rimless_wheel as rw
        from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
        from ballwalk_sim.theory.rimless_wheel_reference import start_speed

        passive = bool(base.options.get("passive", False))
        spec = load_controller_spec(
            base.controller, base.controller_overrides, base.options.get("tset")
        )
        plant = rw.make_plant(base)
        sim = build_sim(plant, spec, passive=passive)
        sim.set_post_impact(start_speed(rw.wheel_params(plant), spec.tset, passive))
        return sim.model, sim.data
    if base.walker == "biped":
        from ballwalk_sim.control.semicircular_biped import load_controller_spec
        from ballwalk_sim.params.semicircular_biped import make_plant, params_from_model
        from ballwalk_sim.sim.semicircular_biped_rollout import build_sim
        from ballwalk_sim.theory.semicircular_biped import xi1_impulse
        from ballwalk_sim.theory.semicircular_biped_reference import start_vminus

        spec = load_controller_spec(base.controller, {"tset": base.options.get("tset", 0.7)})
        plant = make_plant(base)
        p = params_from_model(plant.model)
        sim = build_sim(plant, spec)
        sim.start(xi1_impulse(p) * start_vminus(p, spec.tset))
        return sim.m, sim.d
    if base.walker == "ball-walker":
        if base.options.get("linear"):
            return None
        sys.path.insert(0, str(ROOT / "bench"))
        from bench_ball_walker import raw_start

        from ballwalk_sim.sim.ball_walker_setup import setup_for

        for scenario in (base, *(case.scenario for case in spec.expand())):
            setup = setup_for(scenario)
            if setup.theory.x0 is not None:
                run = raw_start(setup.plant, setup.theory, setup.options)
                return run.m, run.d
        raise SystemExit("ball walker: no case of the spec has a gait to time raw mj_step from")
    raise SystemExit(f"{base.walker}: no start state known to this benchmark")


def raw_rate(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, float]:
    """Single-thread mj_step rate (steps per wall second, per CPU second) from the state in
    ``data`` (restored every chunk)."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    d = mujoco.MjData(model)
    elapsed, cpu = 0.0, 0.0
    for _ in range(RAW_STEPS // CHUNK):
        mujoco.mj_setState(model, d, state, spec)
        mujoco.mj_forward(model, d)
        t0, c0 = time.perf_counter(), time.process_time()
        mujoco.mj_step(model, d, CHUNK)
        elapsed += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return RAW_STEPS / elapsed, RAW_STEPS / cpu


def children_cpu() -> float:
    """CPU seconds (user + system) of this process's reaped child processes."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def reduced(spec: SweepSpec, n: int | None) -> SweepSpec:
    """The spec cut to its first n cases (one seed, the first axis values taken in order)."""
    if n is None or n >= len(spec.expand()):
        return spec
    out = dataclasses.replace(spec, axes=list(spec.axes), seeds=spec.seeds[:1])
    while len(out.expand()) > n and any(len(a.values) > 1 for a in out.axes):
        i = max(range(len(out.axes)), key=lambda j: len(out.axes[j].values))
        out.axes[i] = dataclasses.replace(out.axes[i], values=out.axes[i].values[:-1])
        out.axes = [
            dataclasses.replace(a, values=a.values[: len(out.axes[i].values)])
            if a.group and a.group == out.axes[i].group
            else a
            for a in out.axes
        ]
    return out


def measure(path: Path, workers: int, cases: int | None, engine: str) -> dict:
    spec = reduced(load_sweep_spec(path), cases)
    state = start_state(spec)
    raw0 = raw_rate(*state) if state else None
    cpu0 = children_cpu()
    with tempfile.TemporaryDirectory() as tmp:
        out = run_sweep(spec, Path(tmp) / "out", workers=workers, engine=engine,
                        show_progress=False, plots=False)  # fmt: skip
        records = [json.loads(p.read_text()) for p in results_dir(out.out_dir).glob("*.json")]
    cpu = children_cpu() - cpu0  # the pool's workers (shut down, reaped)
    raw1 = raw_rate(*state) if state else None
    steps = sum(int(r["summary"].get("physics_steps") or 0) for r in records)
    row = {
        "spec": path.name,
        "cases": len(records),
        "wall_s": out.wall_s,
        "cases_per_s": len(records) / out.wall_s,
        "statuses": out.status_counts,
        "engines": sorted({r.get("engine", "?") for r in records}),
        "physics_steps": steps,
    }
    if state:
        per_core = steps / out.wall_s / workers
        raw = 0.5 * (raw0[0] + raw1[0])
        raw_cpu = 0.5 * (raw0[1] + raw1[1])
        row.update(
            steps_per_s_per_core=per_core,
            raw_before=raw0[0],
            raw_after=raw1[0],
            ratio=per_core / raw,
            workers_cpu_s=cpu,
            cpu_ratio=steps / cpu / raw_cpu if cpu > 0 else float("nan"),
        )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="*", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cases", type=int, default=None, help="first N cases of each spec")
    ap.add_argument("--engine", default="auto", choices=("auto", "batch", "single"))
    args = ap.parse_args()
    specs = args.specs or sorted((ROOT / "scripts" / "sweeps").glob("*.toml"))
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores shared)")
    for path in specs:
        r = measure(path, args.workers, args.cases, args.engine)
        print(
            f"{r['spec']}: {r['cases']} cases in {r['wall_s']:.1f} s "
            f"({r['cases_per_s']:.2f} cases/s, --workers {args.workers}, "
            f"engine {'/'.join(r['engines'])}), statuses {r['statuses']}"
        )
        if "ratio" in r:
            print(
                f"  physics steps/s per core {r['steps_per_s_per_core']:10.0f}   raw mj_step "
                f"{r['raw_before']:.0f} before / {r['raw_after']:.0f} after   "
                f"ratio {r['ratio']:.3f} (target >= 0.5)"
            )
            print(f"  workers' CPU {r['workers_cpu_s']:.1f} s: CPU-time ratio {r['cpu_ratio']:.3f}")
        else:
            print("  (the paper's linear model: no MuJoCo steps)")
        print(f"  load average now {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
