"""Semicircular-foot biped benchmarks, printed as ratios against a baseline run alongside.

1. The analytic Q-bar sweep (C2, C1, C0 by one augmented matrix exponential per T_set, (22),
   (33); one call per T_set, batched over the grid, and with the integration-free existence
   check) against the nonlinear numeric
   sweep on the same grid (solve_ivp step maps: own fixed point, finite-difference Q-bar,
   (34)-(35)).
2. MuJoCo throughput of the compiled closed loop (``BipedSim``: the contact-aware
   output-following controller, two mj_forwardSkip probes per step, and impact detection)
   against raw ``mj_step`` on the same model, same number of physics steps, in a compiled
   loop (numba, the same ``ballwalk_sim.native`` calls) and in a Python loop; and where the
   time goes: the same loop's MuJoCo calls alone, compiled (mj_step1, the two probes,
   mj_step2: three acceleration stages and elliptic-cone Newton solves where raw mj_step has
   one, so their ratio is this algorithm's ceiling), one probe's cost (a third probe added),
   and the rest (controller law, events, loop).
3. The computed torque's affine dependence on the torque three exact ways, each in the same
   Python loop (mj_step1, torque, step; no events) with its end state compared to the
   two probes' (issue 15, item 3): two probes +
   mj_step2 (the controller's); one probe + the Newton solver's sensitivity H^-1 e_hip,
   H = M + J' D J (quadratic-zone rows, MuJoCo's dense kernels; the second probe where a row is
   off that zone) + mj_step2; two probes + the step at the torque along the probes' affine
   line (qacc, qfrc_constraint, actuator force) + mj_implicit, without a third solve.

Each timing is the best of ``--repeat`` runs in CPU time (the machine is shared).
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
import numba
import numpy as np

from ballwalk_sim import native
from ballwalk_sim.cli_common import parse_range
from ballwalk_sim.control.semicircular_biped import HIP_DOF, load_controller_spec
from ballwalk_sim.control.sensitivity import NewtonSensitivity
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
    """Best of ``repeat`` runs of ``fn`` in CPU time (s): the process's own time, which the
    other jobs on the shared machine disturb less than the wall clock."""
    out = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        out = min(out, time.process_time() - t0)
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

    mujoco_loop(args.physics_steps, args.repeat)


VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
STANCE_STEPS = 4000  # physics steps inside the first stance (touch-down at ~5200)


@numba.njit(cache=True)
def _raw_compiled(m, d, n):
    """n raw mj_step calls in machine code."""
    for _ in range(n):
        native.mj_step(m, d)


@numba.njit(cache=True)
def _calls_compiled(m, d, n, ctrl, qacc, extra):
    """The closed loop's MuJoCo calls alone, in machine code: mj_step1, the two probes,
    mj_step2 (the probes' torque holds the hip angle); ``extra``: a third probe."""
    for _ in range(n):
        native.mj_step1(m, d)
        ctrl[0] = 0.0
        native.mj_forwardSkip(m, d, VEL, 1)
        a0 = qacc[HIP_DOF]
        ctrl[0] = 1.0
        native.mj_forwardSkip(m, d, VEL, 1)
        if extra:
            native.mj_forwardSkip(m, d, VEL, 1)
        ctrl[0] = -a0 / (qacc[HIP_DOF] - a0)
        native.mj_step2(m, d)


class FirstProbe:
    """The controller's commanded hip acceleration and its first probe (u = 0)."""

    def __init__(self, ctl, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        self.ctl = ctl
        self.ctrl, self.qacc_mv = memoryview(d.ctrl), memoryview(d.qacc)

    def first_probe(self, m: mujoco.MjModel, d: mujoco.MjData) -> tuple[float, float, float]:
        """(sigma, target, a0): the stance sign, the commanded hip acceleration and the hip
        acceleration at u = 0 (rad/s^2, paper's sign)."""
        s, target = self.ctl.commanded_acceleration(d)
        self.ctrl[0] = 0.0
        mujoco.mj_forwardSkip(m, d, VEL, 1)
        return s, target, s * self.qacc_mv[HIP_DOF]


class TwoProbes(FirstProbe):
    """The controller's way, in Python: two probes (u = 0, 1), then mj_step2."""

    def act(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        s, target, a0 = self.first_probe(m, d)
        self.ctrl[0] = 1.0
        mujoco.mj_forwardSkip(m, d, VEL, 1)
        self.ctrl[0] = (target - a0) / (s * self.qacc_mv[HIP_DOF] - a0)

    def step2(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        mujoco.mj_step2(m, d)


class HessianGain(TwoProbes):
    """One probe at u = 0 and the Newton solver's exact sensitivity d qacc / d u = H^-1 e_hip
    (control.sensitivity; the second probe where a contact is in its cone's middle zone)."""

    def __init__(self, ctl, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        super().__init__(ctl, m, d)
        b = np.zeros(m.nv)
        b[HIP_DOF] = 1.0  # the hip motor's moment arm (gear 1)
        self.sensitivity = NewtonSensitivity(m, b)
        self.fallbacks = 0

    def act(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        s, target, a0 = self.first_probe(m, d)
        g = self.sensitivity(m, d)
        if g is not None:
            gain = s * float(g[HIP_DOF])
        else:
            self.fallbacks += 1
            self.ctrl[0] = 1.0
            mujoco.mj_forwardSkip(m, d, VEL, 1)
            gain = s * self.qacc_mv[HIP_DOF] - a0
        self.ctrl[0] = (target - a0) / gain


class AffineStep(FirstProbe):
    """Two probes (u = 0, 1), then the step at the torque u without a third solve: qacc,
    qfrc_constraint and the actuator force moved along the probes' line, ``mj_implicit``
    (replaces ``mj_step2``; exact while the constraint rows stay in one zone)."""

    def __init__(self, ctl, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        super().__init__(ctl, m, d)
        self.qacc, self.qfc = d.qacc, d.qfrc_constraint
        self.smooth, self.actuator = memoryview(d.qfrc_smooth), memoryview(d.qfrc_actuator)
        self.force = memoryview(d.actuator_force)
        self.acc0, self.frc0, self.diff = np.zeros(m.nv), np.zeros(m.nv), np.zeros(m.nv)
        self.u = 0.0

    def act(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        s, target, a0 = self.first_probe(m, d)
        mujoco.mju_copy(self.acc0, self.qacc)
        mujoco.mju_copy(self.frc0, self.qfc)
        self.ctrl[0] = 1.0
        mujoco.mj_forwardSkip(m, d, VEL, 1)
        self.u = (target - a0) / (s * self.qacc_mv[HIP_DOF] - a0)

    def step2(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        u = self.u
        du = u - 1.0
        mujoco.mju_sub(self.diff, self.qacc, self.acc0)
        mujoco.mju_addToScl(self.qacc, self.diff, du)
        mujoco.mju_sub(self.diff, self.qfc, self.frc0)
        mujoco.mju_addToScl(self.qfc, self.diff, du)
        self.smooth[HIP_DOF] += du
        self.actuator[HIP_DOF] = self.force[0] = self.ctrl[0] = u
        mujoco.mj_implicit(m, d)


def mujoco_loop(n: int, repeat: int) -> None:
    """Part 2: the compiled closed loop against raw mj_step (compiled and Python loops),
    where its time goes, and the computed torque's affine dependence three exact ways, each in
    the same Python loop (mj_step1, the torque, the step; no events: item 3 of issue 15)."""
    p = params_from_model(BP.load().model)
    plant = BP.load()
    spec = load_controller_spec(None, {"tset": 0.7})
    sim = BS.build_sim(plant, spec)
    v0 = sb.xi1_impulse(p) * BT.start_vminus(p, 0.7)
    m, d, ctl = sim.m, sim.d, sim.ctrl
    addr = native.addresses(m, d)

    def controlled() -> np.ndarray:
        """The closed loop (compiled: events, controller, records). Returns the end state."""
        sim.start(v0)
        while sim.k < n:
            sim.step_physics(n - sim.k)
        return np.concatenate([d.qpos, d.qvel])

    raw_model = BP.load().model
    raw_data = mujoco.MjData(raw_model)
    raw_addr = native.addresses(raw_model, raw_data)

    def raw_start() -> None:
        sim.start(v0)
        raw_data.qpos[:] = sim.d.qpos
        raw_data.qvel[:] = sim.d.qvel

    def raw() -> None:
        raw_start()
        _raw_compiled(*raw_addr, n)

    def raw_python() -> None:
        raw_start()
        for _ in range(n):
            mujoco.mj_step(raw_model, raw_data)

    def calls_only(extra: bool = False) -> None:
        sim.start(v0)
        _calls_compiled(*addr, n, d.ctrl, d.qacc, extra)

    def python_loop(way, steps: int = n) -> np.ndarray:
        """mj_step1, ``way``'s torque, ``way``'s step, in Python (no events): end state."""
        sim.start(v0)
        act, step2 = way.act, way.step2
        for _ in range(steps):
            mujoco.mj_step1(m, d)
            act(m, d)
            step2(m, d)
        return np.concatenate([d.qpos, d.qvel])

    ways = {"probes": TwoProbes(ctl, m, d), "hessian": HessianGain(ctl, m, d)}
    ways["affine"] = AffineStep(ctl, m, d)
    controlled()  # compiles (or loads) the kernels outside the timing
    _raw_compiled(*raw_addr, 1)
    calls_only()
    # the end states compared over the first stance (no events here: past the touch-down the
    # swing foot would pass through the floor and the fall amplify rounding)
    stance = min(n, STANCE_STEPS)
    ref = python_loop(ways["probes"], stance)
    dev_h = float(np.abs(python_loop(ways["hessian"], stance) - ref).max())
    dev_a = float(np.abs(python_loop(ways["affine"], stance) - ref).max())
    fallback_share = ways["hessian"].fallbacks / stance
    fns = {
        "controlled": controlled,
        "raw": raw,
        "raw_python": raw_python,
        "calls": calls_only,
        "calls_extra_probe": lambda: calls_only(True),
        **{name: (lambda w=w: python_loop(w)) for name, w in ways.items()},
    }
    t = dict.fromkeys(fns, math.inf)
    for _ in range(repeat):  # interleaved: the machine's load hits every variant alike
        for name, fn in fns.items():
            t[name] = min(t[name], best(fn, 1) / n * 1e6)  # us per physics step
    probe = t["calls_extra_probe"] - t["calls"]
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores shared); {n} physics steps")
    print(f"MuJoCo with controller     {1e6 / t['controlled']:9.0f} steps/s   (compiled loop)")
    print(f"MuJoCo raw mj_step         {1e6 / t['raw']:9.0f} steps/s   (compiled loop)")
    print(f"MuJoCo raw mj_step, Python {1e6 / t['raw_python']:9.0f} steps/s")
    print(
        f"MuJoCo calls alone         {1e6 / t['calls']:9.0f} steps/s   (mj_step1 + two probes"
        f" + mj_step2, compiled: ratio {t['raw'] / t['calls']:.3f} is this algorithm's ceiling)"
    )
    print(
        f"time per step: controlled {t['controlled']:.2f} us = MuJoCo calls {t['calls']:.2f} us"
        f" (of which one probe {probe:.2f} us) + controller, events and loop "
        f"{t['controlled'] - t['calls']:.2f} us; raw mj_step {t['raw']:.2f} us"
    )
    print(
        f"throughput ratio controlled/raw {t['raw'] / t['controlled']:.3f} (target >= 0.5; "
        f"against raw in a Python loop {t['raw_python'] / t['controlled']:.3f})"
    )
    print("the torque's affine dependence three exact ways, each in the same Python loop:")
    rows = (
        ("two probes + mj_step2 (the controller's)", "probes", 0.0),
        ("one probe + Hessian gain + mj_step2", "hessian", dev_h),
        ("two probes + affine step + mj_implicit", "affine", dev_a),
    )
    for label, key, err in rows:
        print(
            f"  {label:41s} {t[key]:6.2f} us/step  ratio to raw {t['raw'] / t[key]:.3f}  "
            f"state after {stance} steps vs two probes' {err:.1e}"
        )
    print(f"  (Hessian gain: {fallback_share:.1%} of the steps had a row off the quadratic zone)")


if __name__ == "__main__":
    main()
