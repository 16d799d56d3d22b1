"""Semicircular-foot biped benchmarks, printed as ratios against a baseline run alongside.

1. The analytic Q-bar sweep (C2, C1, C0 by one augmented matrix exponential per T_set, (22),
   (33); one call per T_set, batched over the grid, and with the integration-free existence
   check) against the nonlinear numeric
   sweep on the same grid (solve_ivp step maps: own fixed point, finite-difference Q-bar,
   (34)-(35)).
2. MuJoCo throughput with the contact-aware output-following controller (two mj_forwardSkip
   probes per step) and impact detection against raw ``mj_step`` on the same model, same
   number of physics steps, and where the time goes: the same loop's MuJoCo calls alone
   (mj_step1, the two probes, mj_step2: three acceleration stages and elliptic-cone Newton
   solves where raw mj_step has one, so their ratio is this algorithm's ceiling), one probe's
   cost (a third probe added), the controller's Python (mj_step1 + act + mj_step2 less the
   calls) and the events and loop (the rest).
3. The computed torque's affine dependence on the torque three exact ways, each in the full
   closed loop with its end state compared to the controller's (issue 15, item 3): two probes +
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
import numpy as np

from ballwalk_sim.cli_common import parse_range
from ballwalk_sim.control.semicircular_biped import HIP_DOF, load_controller_spec
from ballwalk_sim.control.sensitivity import NewtonSensitivity
from ballwalk_sim.params import semicircular_biped as BP
from ballwalk_sim.params.semicircular_biped import params_from_model
from ballwalk_sim.sim import semicircular_biped as BSIM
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


class HessianGain(FirstProbe):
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
    """Part 2: the closed loop against raw mj_step, where its time goes, and the computed
    torque's affine dependence three exact ways, each in the full closed loop (item 3 of
    issue 15)."""
    p = params_from_model(BP.load().model)
    plant = BP.load()
    spec = load_controller_spec(None, {"tset": 0.7})
    sim = BS.build_sim(plant, spec)
    v0 = sb.xi1_impulse(p) * BT.start_vminus(p, 0.7)
    m, d, ctl = sim.m, sim.d, sim.ctrl
    step1, step2, fwd = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_forwardSkip
    ctrl, qacc = memoryview(d.ctrl), memoryview(d.qacc)
    ctl.act(m, d)  # binds the controller's views to d
    hessian, affine = HessianGain(ctl, m, d), AffineStep(ctl, m, d)
    probes_act = ctl.act

    def controlled(act=probes_act, second=step2) -> np.ndarray:
        """The closed loop (events, controller, records); ``act``/``second``: the torque's
        evaluation and the call that finishes the step. Returns the end state."""
        sim.start(v0)
        ctl.act, BSIM._STEP2 = act, second
        try:
            for _ in range(n):
                sim.step_physics()
        finally:
            del ctl.act
            BSIM._STEP2 = step2
        return np.concatenate([d.qpos, d.qvel])

    def controller_only() -> None:
        """mj_step1, the controller (its two probes included), mj_step2: no events."""
        sim.start(v0)
        for _ in range(n):
            step1(m, d)
            probes_act(m, d)
            step2(m, d)

    raw_model = BP.load().model
    raw_data = mujoco.MjData(raw_model)

    def raw() -> None:
        sim.start(v0)
        raw_data.qpos[:] = sim.d.qpos
        raw_data.qvel[:] = sim.d.qvel
        for _ in range(n):
            mujoco.mj_step(raw_model, raw_data)

    def same_states() -> tuple[float, float]:
        """Median us of one mj_step on the controlled run's own state (a copy, set before the
        timer) and of one step of ``raw``'s run, interleaved step by step so both see the same
        machine: is raw mj_step's (falling, unpowered) trajectory as costly as the gait's?"""
        sim.start(v0)
        raw_data.qpos[:] = sim.d.qpos
        raw_data.qvel[:] = sim.d.qvel
        copy, spec_state = mujoco.MjData(m), mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.zeros(mujoco.mj_stateSize(m, spec_state))
        clock = time.perf_counter_ns
        own, fall = np.zeros(n), np.zeros(n)
        for k in range(n):
            sim.step_physics()  # the copy takes the state and torque after this step's events
            mujoco.mj_getState(m, d, state, spec_state)
            mujoco.mj_setState(m, copy, state, spec_state)
            t0 = clock()
            mujoco.mj_step(m, copy)
            t1 = clock()
            mujoco.mj_step(raw_model, raw_data)
            own[k], fall[k] = t1 - t0, clock() - t1
        return float(np.median(own)) / 1e3, float(np.median(fall)) / 1e3

    def calls_only(extra: bool = False) -> None:
        """The controlled loop's MuJoCo calls alone: mj_step1, the two probes, mj_step2 (the
        torque from the probes holds the hip angle; no events, no Python controller);
        ``extra``: a third probe (its cost)."""
        sim.start(v0)
        for _ in range(n):
            step1(m, d)
            ctrl[0] = 0.0
            fwd(m, d, VEL, 1)
            a0 = qacc[3]
            ctrl[0] = 1.0
            fwd(m, d, VEL, 1)
            if extra:
                fwd(m, d, VEL, 1)
            ctrl[0] = -a0 / (qacc[3] - a0)
            step2(m, d)

    ref = controlled()
    dev_h = float(np.abs(controlled(hessian.act) - ref).max())
    dev_a = float(np.abs(controlled(affine.act, affine.step2) - ref).max())
    fallback_share = hessian.fallbacks / n
    fns = {
        "controlled": controlled,
        "controller_only": controller_only,
        "raw": raw,
        "calls": calls_only,
        "calls_extra_probe": lambda: calls_only(True),
        "hessian": lambda: controlled(hessian.act),
        "affine": lambda: controlled(affine.act, affine.step2),
    }
    t = dict.fromkeys(fns, math.inf)
    for _ in range(repeat):  # interleaved: the machine's load hits every variant alike
        for name, fn in fns.items():
            t[name] = min(t[name], best(fn, 1) / n * 1e6)  # us per physics step
    probe = t["calls_extra_probe"] - t["calls"]
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores shared); {n} physics steps")
    print(f"MuJoCo with controller     {1e6 / t['controlled']:9.0f} steps/s")
    print(f"MuJoCo raw mj_step         {1e6 / t['raw']:9.0f} steps/s")
    print(
        f"MuJoCo calls alone         {1e6 / t['calls']:9.0f} steps/s   (mj_step1 + two probes"
        f" + mj_step2: ratio {t['raw'] / t['calls']:.3f} is this algorithm's ceiling)"
    )
    print(
        f"time per step: controlled {t['controlled']:.1f} us = MuJoCo calls {t['calls']:.1f} us"
        f" (of which one probe {probe:.1f} us) + controller Python "
        f"{t['controller_only'] - t['calls']:.1f} us + events and loop "
        f"{t['controlled'] - t['controller_only']:.1f} us; raw mj_step {t['raw']:.1f} us"
    )
    print(f"throughput ratio controlled/raw {t['raw'] / t['controlled']:.3f}")
    own, fall = same_states()
    print(
        f"one mj_step, median, interleaved step by step: on the gait's own states {own:.2f} us,"
        f" on raw's (unpowered) run {fall:.2f} us"
    )
    print("the torque's affine dependence three exact ways, each in the full closed loop:")
    rows = (
        ("two probes + mj_step2 (the controller's)", "controlled", 0.0),
        ("one probe + Hessian gain + mj_step2", "hessian", dev_h),
        ("two probes + affine step + mj_implicit", "affine", dev_a),
    )
    for label, key, err in rows:
        print(
            f"  {label:41s} {t[key]:6.2f} us/step  ratio to raw {t['raw'] / t[key]:.3f}  "
            f"end state vs the controller's {err:.1e}"
        )
    print(f"  (Hessian gain: {fallback_share:.1%} of the steps had a row off the quadratic zone)")


if __name__ == "__main__":
    main()
