"""The computed torque's affine dependence on the torque: two forward probes vs one probe and
the solver's Hessian, for the rimless wheel and the biped.

Both controllers need d(qacc)/du at the current state and contact set. Today: a second
``mj_forwardSkip`` from the velocity stage at u + probe. Exact alternative: with every active
constraint row in the Newton solver's quadratic zone (elliptic cones: a contact in its bottom
zone), the solution qacc(u) solves (M + J_q' D_q J_q) qacc = qfrc_smooth(u) + J_q' D_q aref,
so d(qacc)/du = H^-1 b with H = M + J_q' D_q J_q (rows with efc_state QUADRATIC) and b the
actuator's moment arm (gear), read after the first probe; a contact in the cone's middle zone
(efc_state CONE) needs the cone Hessian and falls back to the probe. ``M^-1 b`` alone
(``mj_solveM`` on the moment arm) ignores the contact's response and is printed to show how
far off it is. States are sampled along each walker's closed-loop run (after ``mj_step1``).

Prints per walker: agreement of the Hessian gain with the probe gain (max relative difference
over the sampled states), the share of states that would fall back, the M^-1 b error, and the
time of one evaluation of each (best of --repeat; same run, same machine load).

    python bench/bench_probes.py [--states 200] [--repeat 5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse

import mujoco
import numpy as np
from bench_biped import best  # best-of-repeat wall time (bench/ is on sys.path as a script)

from ballwalk_sim.control.sensitivity import NewtonSensitivity

VEL = mujoco.mjtStage.mjSTAGE_VEL


def moment_arm(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Generalized force of 1 unit of ctrl on actuator 0 (dense, nv): qfrc_actuator's slope."""
    b = np.zeros(m.nv)
    save = d.ctrl.copy()
    d.ctrl[:] = 0.0
    d.ctrl[0] = 1.0
    mujoco.mj_fwdActuation(m, d)
    b[:] = d.qfrc_actuator
    d.ctrl[:] = save
    mujoco.mj_fwdActuation(m, d)
    return b


def probe_gain(m: mujoco.MjModel, d: mujoco.MjData, u0: float) -> np.ndarray:
    d.ctrl[0] = u0
    mujoco.mj_forwardSkip(m, d, VEL, 0)
    a0 = d.qacc.copy()
    d.ctrl[0] = u0 + 1.0
    mujoco.mj_forwardSkip(m, d, VEL, 0)
    return d.qacc - a0


def sampled_states(walker: str, n: int) -> tuple[mujoco.MjModel, mujoco.MjData, list, int]:
    """(model, data, states after mj_step1 with the torque held, dof of the controlled output)."""
    if walker == "rimless-wheel":
        from ballwalk_sim.control.rimless_wheel import load_controller_spec
        from ballwalk_sim.params import rimless_wheel as rw
        from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
        from ballwalk_sim.theory.rimless_wheel_reference import start_speed

        plant = rw.load()
        spec = load_controller_spec(None, None, 0.7)
        sim = build_sim(plant, spec)
        sim.set_post_impact(start_speed(rw.wheel_params(plant), spec.tset))
        m, d = sim.model, sim.data
        dof = sim.controller.i_torso

        def step() -> None:
            mujoco.mj_step1(m, d)
            sim.controller.act(m, d)
            mujoco.mj_step2(m, d)

    else:
        from ballwalk_sim.control.semicircular_biped import HIP_DOF, load_controller_spec
        from ballwalk_sim.params.semicircular_biped import load, params_from_model
        from ballwalk_sim.sim.semicircular_biped_rollout import build_sim
        from ballwalk_sim.theory.semicircular_biped import xi1_impulse
        from ballwalk_sim.theory.semicircular_biped_reference import start_vminus

        plant = load()
        p = params_from_model(plant.model)
        sim = build_sim(plant, load_controller_spec(None, {"tset": 0.7}))
        sim.start(xi1_impulse(p) * start_vminus(p, 0.7))
        m, d, dof = sim.m, sim.d, HIP_DOF
        step = sim.step_physics
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states = []
    k = 0
    while len(states) < n:
        step()
        k += 1
        if k % 37 == 0:  # spread over stance, swing and impacts
            s = np.zeros(mujoco.mj_stateSize(m, spec))
            mujoco.mj_getState(m, d, s, spec)
            states.append(s)
    return m, d, states, dof


def report(walker: str, n_states: int, repeat: int) -> None:
    """Print the gains' agreement and the evaluation times for one walker."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    m, d, states, dof = sampled_states(walker, n_states)
    rel, minv_rel, fallback = [], [], 0
    for s in states:
        mujoco.mj_setState(m, d, s, spec)
        mujoco.mj_step1(m, d)
        u0 = float(d.ctrl[0])
        b = moment_arm(m, d)
        g_probe = probe_gain(m, d, u0)
        d.ctrl[0] = u0
        mujoco.mj_forwardSkip(m, d, VEL, 0)  # the first probe: solver state at u0
        g = NewtonSensitivity(m, b)(m, d)
        if g is None:
            fallback += 1
            continue
        scale = abs(g_probe[dof])
        rel.append(abs(g[dof] - g_probe[dof]) / scale)
        x = np.zeros(m.nv)
        mujoco.mj_solveM(m, d, x[None], b[None])
        minv_rel.append(abs(x[dof] - g_probe[dof]) / scale)

    # timing of one evaluation at a stance state (first probe already done)
    mujoco.mj_setState(m, d, states[len(states) // 2], spec)
    mujoco.mj_step1(m, d)
    b = moment_arm(m, d)
    mujoco.mj_forwardSkip(m, d, VEL, 0)
    n = 20000

    def second_probe() -> None:
        for _ in range(n):
            mujoco.mj_forwardSkip(m, d, VEL, 0)

    sensitivity = NewtonSensitivity(m, b)

    def hessian() -> None:  # None at once where a cone is in its middle zone: a lower bound
        for _ in range(n):
            sensitivity(m, d)

    def solve_m() -> None:
        x = np.zeros((1, m.nv))
        for _ in range(n):
            mujoco.mj_solveM(m, d, x, b[None])

    t_p = best(second_probe, repeat) / n
    t_h = best(hessian, repeat) / n
    t_m = best(solve_m, repeat) / n
    print(f"{walker}: nv {m.nv}, {len(states)} states sampled along the closed loop")
    worst = f"{max(rel):.2e}" if rel else "n/a"
    print(
        f"  Hessian gain vs probe gain: max rel diff {worst} over {len(rel)} states; "
        f"{fallback} with a contact in the cone's middle zone (probe needed)"
    )
    if minv_rel:
        print(f"  M^-1 b alone (mj_solveM): rel error {min(minv_rel):.2f}..{max(minv_rel):.2f}")
    print(
        f"  one evaluation: second forward probe {t_p * 1e6:6.2f} us, Hessian gain "
        f"(control.sensitivity, MuJoCo's dense kernels) {t_h * 1e6:6.2f} us "
        f"(ratio {t_h / t_p:.2f}), mj_solveM {t_m * 1e6:.2f} us"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores shared)")
    for walker in ("rimless-wheel", "biped"):
        report(walker, args.states, args.repeat)


if __name__ == "__main__":
    main()
