"""The rimless wheel's MuJoCo return map at a late-stance section and its Floquet multipliers
beside the paper's lambda = Q-bar R-bar (F. Asano, "Stability Analysis Method Independent of
Numerical Integration for Limit Cycle Walking with Constraint on Impact Posture",
eqs. (31)-(33))."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import mujoco
import numpy as np

from ballwalk_sim.analysis.floquet import FloquetResult, floquet
from ballwalk_sim.control.rimless_wheel import ControllerState, load_controller_spec
from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.params.rimless_wheel import load, make_plant, wheel_params
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
from ballwalk_sim.theory.rimless_wheel import analytic
from ballwalk_sim.theory.rimless_wheel_reference import numeric, start_speed

RIMLESS_LABELS = ["y", "theta1_dot", "y_dot"]


class _Crossed(Exception):
    """Raised from inside WheelSim.run's loop when the section is reached (ends the run)."""

    def __init__(self, coords: np.ndarray, state: np.ndarray, ctrl_state, time: float) -> None:
        super().__init__("section reached")
        self.coords, self.state, self.ctrl_state, self.time = coords, state, ctrl_state, time


class _SectionWatch:
    """A stand-in for the run's TraceRecorder: called after every physics step, it finds
    the crossing of theta1 = theta_s in a stance that began after an impact (step >= 1) and
    interpolates the section coordinates linearly between the two bracketing steps."""

    def __init__(self, section: RimlessWheelSection) -> None:
        self.section = section
        self.prev: tuple[int, float, np.ndarray] | None = None

    def maybe_record(self, t: float, qpos: np.ndarray, step: int) -> None:
        sec = self.section
        stance = sec.sim.controller.state.stance
        th1, x = sec.state_coords()
        prev = self.prev
        self.prev = (stance, th1, x)
        if step < 1 or prev is None or prev[0] != stance:
            return
        if prev[1] < sec.theta_s <= th1:
            f = (sec.theta_s - prev[1]) / (th1 - prev[1])
            m, d = sec.sim.model, sec.sim.data
            state = np.zeros(mujoco.mj_stateSize(m, sec.sim.spec_state))
            mujoco.mj_getState(m, d, state, sec.sim.spec_state)
            c = sec.sim.controller.state
            raise _Crossed(
                prev[2] + f * (x - prev[2]),
                state,
                (c.stance, c.t_impact, c.u, c.countdown),
                float(d.time),
            )

    def trace(self):  # pragma: no cover - the run never ends normally with a watch
        return None


class RimlessWheelSection:
    """MuJoCo's full-state return map of the rimless wheel at a late-stance section.

    Section: theta1 = theta_s (the stance spoke's angle from vertical, rad) late in the
    stance, after T_set, where y_d is constant, so that the controller's clock is no state
    and no contact transient is near. Section coordinates: y = theta1 - theta2 (rad),
    theta1_dot and y_dot (rad/s); the hub's position and velocity follow from theta1 and
    theta1_dot by rolling on the stance foot (x is translation-invariant), so these three are
    the wheel-and-torso state. Crossings are interpolated linearly between physics steps.
    One evaluation = one stance and one impact simulated by the walker's own ``WheelSim.run``.
    """

    def __init__(self, scenario, theta_s: float | None = None, settle_steps: int = 3) -> None:

        opts = AsanoOptions.of(scenario)
        self.spec = load_controller_spec(
            scenario.controller, scenario.controller_overrides, opts.tset
        )
        self.nominal = load(None, opts.model, False)
        self.plant = make_plant(scenario) if scenario.params else self.nominal
        self.sim = build_sim(
            self.plant, self.spec, nominal=self.nominal if scenario.params else None
        )
        self.params = wheel_params(self.plant)
        alpha = 2 * math.pi / self.params.n_spokes
        self.theta_s = 0.35 * alpha if theta_s is None else float(theta_s)
        p = replace(wheel_params(self.nominal), slope=self.params.slope)
        self.sim.set_post_impact(start_speed(p, self.spec.tset, False))
        res = self.sim.run(settle_steps, save_states=True)
        if res.status != "ok":
            raise NoGaitError(f"rimless wheel did not walk {settle_steps} steps: {res.message}")
        self.sim.restore(self.sim.saved[-1])
        hit = self._run_to_section(require_impact=False)
        if hit is None:
            raise NoGaitError("the limit cycle never reached the section")
        self.base = hit
        if hit.time - hit.ctrl_state[1] < self.spec.tset:
            raise NoGaitError(
                f"section theta1 = {self.theta_s:.3g} rad comes before T_set; choose a later one"
            )

    def state_coords(self) -> tuple[float, np.ndarray]:
        """(theta1, [y, theta1_dot, y_dot]) of the simulation's current state."""
        sim, d = self.sim, self.sim.data
        th1 = sim.theta1(sim.controller.state.stance)
        phi, qt = d.qpos[sim.q_wheel], d.qpos[3]
        return th1, np.array([th1 - (phi + qt), d.qvel[sim.i_wheel], -d.qvel[3]])

    def _run_to_section(self, require_impact: bool = True) -> _Crossed | None:
        watch = _SectionWatch(self)
        if not require_impact:  # already past the impact: any crossing counts
            watch.maybe_record = _any_step(watch.maybe_record)
        try:
            self.sim.run(2, trace=watch)
        except _Crossed as hit:
            return hit
        return None

    def _set(self, x: np.ndarray) -> None:
        """The base section state moved to coordinates x (theta1 = theta_s exactly)."""
        sim, b = self.sim, self.base
        m, d = sim.model, sim.data
        mujoco.mj_setState(m, d, b.state, sim.spec_state)
        sim.controller.state = ControllerState(*b.ctrl_state)
        r, dd = self.params.foot_radius, self.params.l - self.params.foot_radius
        th1_now = sim.theta1(b.ctrl_state[0])
        th1 = self.theta_s
        e = th1 - th1_now  # roll the wheel back onto the section about its stance foot
        d.qpos[0] += r * e + dd * (math.sin(th1) - math.sin(th1_now))
        d.qpos[1] += dd * (math.cos(th1) - math.cos(th1_now))
        d.qpos[sim.q_wheel] += e
        phi = d.qpos[sim.q_wheel]
        d.qpos[3] = th1 - x[0] - phi
        w = x[1]
        d.qvel[0] = w * (r + dd * math.cos(th1))
        d.qvel[1] = -w * dd * math.sin(th1)
        d.qvel[sim.i_wheel] = w
        d.qvel[3] = -x[2]
        mujoco.mj_forward(m, d)

    def coords(self) -> np.ndarray:
        return self.base.coords.copy()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """One stance and impact from section state x -> the next section state."""
        self._set(np.asarray(x, dtype=float))
        hit = self._run_to_section()
        return np.full(3, np.nan) if hit is None else hit.coords

    def predicted(self) -> dict:
        """The paper's prediction: lambda = Q-bar R-bar (eqs. 31-32) and two zeros (exact
        output following leaves the stance speed as the only state); also lambda of the
        nonlinear reference model of the MJCF's own geometry (foot radius, wheel inertia)."""
        a = analytic(self.params.point_foot(), self.spec.tset)
        nl = numeric(self.params, self.spec.tset, linear=False, v_guess=a.vminus_eq)
        lam_nl = nl.qbar_fd * nl.rbar if nl.valid and nl.qbar_fd is not None else None
        return {
            "qbar_analytic": a.qbar,
            "rbar": a.rbar,
            "lambda_analytic": a.multiplier,
            "lambda_nonlinear": lam_nl,
            "multipliers": [a.multiplier, 0.0, 0.0],
        }


def _any_step(record):
    def wrapped(t: float, qpos: np.ndarray, step: int) -> None:
        return record(t, qpos, step + 1)

    return wrapped


def rimless_wheel_floquet(
    scenario,
    delta: Sequence[float] = (1e-3, 1e-2, 1e-2),
    theta_s: float | None = None,
    max_iter: int = 3,
) -> FloquetResult:
    """Floquet multipliers of the rimless wheel's MuJoCo limit cycle beside the theory's.

    delta (y rad, theta1_dot and y_dot rad/s): the discrete-time parts of the MuJoCo loop
    (impact detected at a physics step, the torque held for ``period_steps``) make the map
    rough on the scale of a physics step, so the steps must be well above ~1e-3 rad/s for
    the speed; the delta/2 spectrum is reported beside as the finite-difference check.
    """
    section = RimlessWheelSection(scenario, theta_s)
    res = floquet(
        section,
        section.coords(),
        labels=RIMLESS_LABELS,
        delta=np.asarray(delta),
        tol=1e-9,
        max_iter=max_iter,
    )
    res.extra.update(
        {"tset": section.spec.tset, "theta_s": section.theta_s, "prediction": section.predicted()}
    )
    return res
