"""The rimless wheel with torso on the lockstep batched path (sim/batch.py).

A line-by-line vectorized mirror of ``sim/rimless_wheel.WheelSim.run`` and of
``control/rimless_wheel.OutputFollowingController.act``, built from the same pieces as
``walkers.rimless_wheel.run_scenario`` (``params.rimless_wheel.load`` and ``make_plant``,
``theory.rimless_wheel.start_speed``, ``sim.rimless_wheel_rollout.build_sim``), so that a
scenario's step log and summary are bit-identical to ``run_scenario``'s
(tests/test_sweep_rimless.py checks this; keep the two in step).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ballwalk_sim.control.rimless_wheel import probe_torque_range
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.result import ERROR, OK, RolloutResult
from ballwalk_sim.sim.rimless_wheel_record import RimlessImpact, impact_from_pending, summarize
from ballwalk_sim.sim.rimless_wheel_rollout import build_sim
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.rimless_wheel_reference import start_speed

# --- rimless wheel with torso: the lockstep version of sim/rimless_wheel.WheelSim.run ----------


class RimlessWheelVector:
    """VectorWalker of the rimless wheel (written against the walker's public functions).

    The same loop as ``WheelSim.run`` (events after the position/velocity stage of each new
    state, then the output-following torque from two forward probes, then the step), with the
    per-physics-step work vectorized over the batch: the torque law and the output in numpy,
    both probes as ``Batch.forward`` calls, foot contacts from the foot heights (a sphere foot
    touches the plane exactly when its centre height minus its radius, MuJoCo's contact
    distance, is negative), the stance-foot slip speed from the hub's rigid-body velocity.
    At an impact (a few times per simulated second) the row is materialized with
    ``get_data`` and the walker's own helpers give the crossing time and the energy.
    """

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        from ballwalk_sim.control.rimless_wheel import load_controller_spec
        from ballwalk_sim.params import rimless_wheel as rw
        from ballwalk_sim.sim.rimless_wheel import SimConfig

        self.rw = rw
        self.scenarios = list(scenarios)
        n = self.n = len(scenarios)
        options = [AsanoOptions.of(s) for s in scenarios]
        passive = {o.passive for o in options}
        if len(passive) > 1:
            raise ValueError("passive and actuated wheels cannot share a batch")
        self.passive = passive.pop()
        specs = [
            load_controller_spec(s.controller, s.controller_overrides, o.tset)
            for s, o in zip(scenarios, options)
        ]
        self.specs = specs
        # as walkers.rimless_wheel.run_scenario: the nominal plant (the controller's model),
        # the plant (perturbed where params are given), the start speed of the nominal model
        nominal: dict[str | None, Any] = {}
        for o in options:
            if o.model not in nominal:
                nominal[o.model] = rw.load(None, o.model, self.passive)
        self.nominal_plants = [nominal[o.model] for o in options]
        plants = [
            rw.make_plant(s) if s.params else nom for s, nom in zip(scenarios, self.nominal_plants)
        ]
        self.plants = plants
        self.models = [p.model for p in plants]
        m = self.models[0]
        self.walker_periods = True
        self.period_steps = np.array([sp.period_steps for sp in specs], dtype=int)
        self.transient = np.array([getattr(sp, "transient", 0.0) for sp in specs])
        self.countdown = np.zeros(n, dtype=int)
        self.ncon = np.full(n, -1)  # contacts at the last torque evaluation
        self.probe_s = 0.0  # time in the forward probes (benchmarks)
        # rows whose qacc holds mj_forward of their current state under the held torque (the
        # step's ACC stage); not after a push step (the push force was still applied then)
        self.acc_fresh = np.zeros(n, dtype=bool)
        self.push_step = np.array([s.push.step if s.push else -1 for s in scenarios])
        self.push_fired = self.push_step < 0
        # model error: the controller probes a nominal copy compiled from the unmodified file
        self.use_nominal = np.array([bool(s.params) and not self.passive for s in scenarios])
        self.nominal_batch: mjbatch.Batch | None = None
        if self.use_nominal.any():
            self.nominal_models = [p.model for p in self.nominal_plants]
            self.nominal_batch = mjbatch.Batch(
                self.nominal_models[0], n, nthread=0, persistent=True
            )
            self.nominal_batch.set_models(self.nominal_models)
        self.noise_mask = np.ones(m.nu)
        self.push_body = m.body("hub").id
        # the step ends with the position and velocity stages at the new state (the next step
        # continues from them at no cost); rows that will recompute their torque at the next
        # control call end it with mj_forward instead (acc_rows): its qacc under the held
        # torque is the controller's first probe (act probes at u0 = the held torque) for the
        # rows that probe their own plant. The step's own acceleration is read from
        # qacc_warmstart (mj_step leaves it there) either way.
        self.step_stage = int(mujoco.mjtStage.mjSTAGE_VEL)
        self.acc_next = np.zeros(n, dtype=bool)  # rows the last step gave mjSTAGE_ACC
        self.cfg = SimConfig()
        wp = [rw.wheel_params(mm) for mm in self.models]
        self.n_spokes = wp[0].n_spokes
        self.alpha = 2 * math.pi / self.n_spokes
        self.leg = np.array([p.l for p in wp])
        self.radius = np.array([p.foot_radius for p in wp])
        self.dt = np.array([mm.opt.timestep for mm in self.models])
        # probe torques inside the actuator's ctrlrange, as OutputFollowingController does
        self.probe_lo, self.probe_hi = np.array(
            [probe_torque_range(mm, self.passive) for mm in self.models]
        ).T
        self.feet = np.array([m.geom(f"foot{k}").id for k in range(self.n_spokes)])
        self.hub = m.body("hub").id
        self.i_wheel = int(m.jnt_dofadr[m.joint("wheel").id])
        self.q_wheel = int(m.jnt_qposadr[m.joint("wheel").id])
        self.q_z = int(m.jnt_qposadr[m.joint("z").id])
        self.has_torso = not self.passive
        if self.has_torso:
            self.i_torso = int(m.jnt_dofadr[m.joint("torso").id])
            self.q_torso = int(m.jnt_qposadr[m.joint("torso").id])
        self.tset = np.array([sp.tset for sp in specs])
        self.kp = np.array([sp.kp for sp in specs])
        self.kd = np.array([sp.kd for sp in specs])
        from ballwalk_sim.theory.rimless_wheel import quintic_coefficients

        a = np.array([quintic_coefficients(self.alpha, T) for T in self.tset])  # (n, 6)
        self.cp = a
        self.cv = np.stack([(k + 1) * a[:, k + 1] for k in range(5)], axis=1)
        self.ca = np.stack([(k + 2) * (k + 1) * a[:, k + 2] for k in range(4)], axis=1)
        from types import MethodType, SimpleNamespace

        from ballwalk_sim.control.rimless_wheel import OutputFollowingController

        self._desired_of = []
        for sp, coeffs in zip(specs, a):
            ns = SimpleNamespace(
                spec=sp,
                alpha=self.alpha,
                _c_pos=list(coeffs),
                _c_vel=[(k + 1) * coeffs[k + 1] for k in range(5)],
                _c_acc=[(k + 2) * (k + 1) * coeffs[k + 2] for k in range(4)],
            )
            self._desired_of.append(MethodType(OutputFollowingController.desired, ns))
        self.nsteps = np.array([s.steps for s in scenarios])
        self.v0 = [self._initial_speed(i) for i in range(n)]
        # per-row loop state (WheelSim.run's locals)
        self.stance = np.zeros(n, dtype=int)
        self.t_impact = np.zeros(n)
        self.pending: list[dict | None] = [None] * n
        self.pend = np.zeros(n, dtype=bool)
        self._rows = np.arange(n)
        self._false = np.zeros(n, dtype=bool)
        self._next = (np.arange(self.n_spokes) + 1) % self.n_spokes
        self._prev = (np.arange(self.n_spokes) - 1) % self.n_spokes
        self.max_track = np.zeros(n)
        self.last_error = np.zeros(n)
        self.max_pen = np.zeros(n)
        self.counter = np.zeros(n, dtype=int)
        self.x_start = np.zeros(n)
        self.phi_start = np.zeros(n)
        self.hub_min = self.cfg.min_hub_height * self.leg
        self.floor = np.array([m.geom("floor").id])
        self.prev_acc = np.zeros(n)
        self.t_stance_start = np.zeros(n)
        self.rear_clear = np.zeros(n, dtype=bool)
        self.count = np.zeros(n, dtype=int)
        self.records: list[list[RimlessImpact]] = [[] for _ in range(n)]
        self.status = [OK] * n
        self.message = [""] * n
        self._data = mujoco.MjData(m)

    def _initial_speed(self, i: int) -> float:
        """run_scenario's start: the nominal model's fixed point (the plant's slope), + dv_plus."""
        from dataclasses import replace

        s, sp = self.scenarios[i], self.specs[i]
        p_start = replace(
            self.rw.wheel_params(self.nominal_plants[i]),
            slope=self.rw.wheel_params(self.plants[i]).slope,
        )
        v = float(start_speed(p_start, sp.tset, self.passive))
        return v + float(s.init_perturbation.get("dv_plus", 0.0))

    # --- the VectorWalker protocol ---------------------------------------------------------

    def initialize(self, batch: mjbatch.Batch) -> None:
        from ballwalk_sim.sim.rimless_wheel import WheelSim

        spec_state = mujoco.mjtState.mjSTATE_INTEGRATION
        names = (
            "time",
            "qpos",
            "qvel",
            "qacc",
            "qacc_warmstart",
            "ctrl",
            "ncon",
            "geom_xpos",
            "xpos",
        )
        self._b = {name: batch.bind(name) for name in names}
        self.batch_warning = batch.warning
        if self.nominal_batch is not None:
            self._nb = {name: self.nominal_batch.bind(name) for name in names}
        for i, s in enumerate(self.scenarios):
            sim = build_sim(
                self.plants[i],
                self.specs[i],
                nominal=self.nominal_plants[i] if self.use_nominal[i] else None,
                passive=self.passive,
                noise_sigma=s.noise_sigma,
                seed=s.seed,
            )
            assert isinstance(sim, WheelSim)
            sim.set_post_impact(self.v0[i], stance=0)
            row = np.empty(batch.nstate)
            mujoco.mj_getState(sim.model, sim.data, row, spec_state)
            batch.state[i] = row
            self.prev_acc[i] = float(sim.data.qacc[self.i_wheel])
            self.t_stance_start[i] = sim.data.time
            st = sim.controller.state
            self.stance[i], self.t_impact[i] = st.stance, st.t_impact
            self.x_start[i] = float(sim.data.geom_xpos[self.feet[st.stance], 0])
            self.phi_start[i] = float(sim.data.qpos[self.q_wheel])
        batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
        # WheelSim.run looks at the initial state too
        self.initially_done = self._events(batch, np.arange(self.n))

    def desired(self, ids: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, ...]:
        """(y_d, y_d_dot, y_d_ddot) at times s since impact, eq. (10), rows ``ids``."""
        s = np.maximum(s, 0.0)
        cp, cv, ca = self.cp[ids], self.cv[ids], self.ca[ids]
        y = cp[:, 0] + s**3 * (cp[:, 3] + s * (cp[:, 4] + s * cp[:, 5]))
        yd = s**2 * (cv[:, 2] + s * (cv[:, 3] + s * cv[:, 4]))
        ydd = s * (ca[:, 1] + s * (ca[:, 2] + s * ca[:, 3]))
        done = s >= self.tset[ids]
        return (
            np.where(done, self.alpha / 2, y),
            np.where(done, 0.0, yd),
            np.where(done, 0.0, ydd),
        )

    def output(self, batch: mjbatch.Batch, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qpos, qvel = self._b["qpos"][ids], self._b["qvel"][ids]
        phi = qpos[:, self.q_wheel]
        th1 = phi + self.stance[ids] * self.alpha
        th1 = th1 - 2 * math.pi * np.round(th1 / (2 * math.pi))
        th2 = phi + qpos[:, self.q_torso]
        return th1 - th2, -qvel[:, self.i_torso]

    def control(self, batch: mjbatch.Batch, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """OutputFollowingController.act for the rows ``ids``: (rows recomputed, their u).

        A row holds its torque for ``period_steps`` physics steps, except within
        ``transient`` s after an impact, where it is recomputed every step.
        """
        nu = self._b["ctrl"].shape[1]
        if self.passive or len(ids) == 0:
            return ids, np.zeros((len(ids), nu))
        rows, u = self._torque(batch, ids)
        # WheelSim.run: the stance's tracking error is the largest |y_d - y| the controller saw
        self.max_track[ids] = np.maximum(self.max_track[ids], self.last_error[ids])
        return rows, u

    def _torque(self, batch: mjbatch.Batch, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nu = self._b["ctrl"].shape[1]
        t = self._b["time"][ids]
        s = t - self.t_impact[ids]
        ncon = self._b["ncon"][ids]
        hold = (self.countdown[ids] > 0) & (s > self.transient[ids]) & (ncon == self.ncon[ids])
        self.countdown[ids[hold]] -= 1
        rows = ids[~hold]
        if rows.size == 0:
            return rows, np.zeros((0, nu))
        s = s[~hold]
        # y_d by the walker's own scalar code: numpy's power differs from libm's in the last
        # bit for some arguments, and bit-identity with the single path is the point
        des = np.array([self._desired_of[i](float(si)) for i, si in zip(rows, s)])
        yd, yd_dot, yd_ddot = des[:, 0], des[:, 1], des[:, 2]
        y, y_dot = self.output(batch, rows)
        self.last_error[rows] = np.abs(yd - y)
        self.ncon[rows] = ncon[~hold]
        target = -(yd_ddot + self.kd[rows] * (yd_dot - y_dot) + self.kp[rows] * (yd - y))
        held = self._b["ctrl"][rows, 0].copy()  # the torque held so far (noise included)
        u0 = np.minimum(np.maximum(held, self.probe_lo[rows]), self.probe_hi[rows])
        self.acc_fresh[rows[u0 != held]] = False  # the step's qacc was for the held torque
        a0, a1 = self._probes(batch, rows, u0)
        self.countdown[rows] = self.period_steps[rows] - 1
        return rows, (u0 + (target - a0) / a1)[:, None]

    def _probes(
        self, batch: mjbatch.Batch, rows: np.ndarray, u0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Torso acceleration at the held torque u0 and its change for u0 + 1 N m: two forward
        passes, on the plant's own rows or, for a perturbed plant, on the nominal model."""
        t0 = time.perf_counter()
        i = self.i_torso
        a0 = np.empty(rows.size)
        a1 = np.empty(rows.size)
        own = ~self.use_nominal[rows]
        for sel, b in ((own, batch), (~own, self.nominal_batch)):
            r = rows[sel]
            if r.size == 0:
                continue
            if b is not batch:
                for name in ("qpos", "qvel", "time"):
                    self._nb[name][r] = self._b[name][r]
            bound = self._b if b is batch else self._nb
            ctrl, qacc = bound["ctrl"], bound["qacc"]
            if b is batch:
                fresh = self.acc_fresh[r]
                a0[sel] = qacc[r, i]  # the step's forward at this state under u0
                stale = r[~fresh]
                if stale.size:
                    ctrl[stale, 0] = u0[sel][~fresh]
                    b.forward(stale)
                    a0[np.flatnonzero(sel)[~fresh]] = qacc[stale, i]
            else:
                ctrl[r, 0] = u0[sel]
                b.forward(r)
                a0[sel] = qacc[r, i]
            ctrl[r, 0] = u0[sel] + 1.0
            b.forward(r)
            a1[sel] = qacc[r, i] - a0[sel]
        self.probe_s += time.perf_counter() - t0
        return a0, a1

    def acc_rows(self, ids: np.ndarray) -> np.ndarray:
        """Rows of ``ids`` whose next control call will (most likely) recompute the torque from
        their own plant: no countdown left, or within the post-impact transient. A guess costs
        only time: a row that recomputes without the step's mj_forward gets a forward probe."""
        if self.passive:
            return self._false[: len(ids)]
        s_next = self._b["time"][ids] + self.dt[ids] - self.t_impact[ids]
        acc = ((self.countdown[ids] == 0) | (s_next <= self.transient[ids])) & ~self.use_nominal[
            ids
        ]
        self.acc_next[ids] = acc
        return acc

    def step_count(self, ids: np.ndarray) -> np.ndarray:
        """Impacts so far; -1 for a push at step 0, which WheelSim.run never applies (it arms
        the push right after recording impact number push.step >= 1)."""
        return np.where(self.push_step[ids] == 0, -1, self.count[ids])

    def abort(self, ids: np.ndarray, message: str) -> None:
        for i in ids:
            self.status[i], self.message[i] = ERROR, f"MuJoCo error: {message}"

    def after_step(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray:
        """The acceleration of the step just taken, then the events of the new state."""
        self.prev_acc[ids] = self._b["qacc_warmstart"][ids, self.i_wheel]
        pushed = ~self.push_fired[ids] & (self.step_count(ids) >= self.push_step[ids])
        self.push_fired[ids[pushed]] = True
        self.acc_fresh[ids] = self.acc_next[ids] & ~pushed
        return self._events(batch, ids)

    def _events(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray:
        """Failure checks and contact events of the new state (the body of WheelSim.run's
        loop between ``mj_step1`` and the controller), vectorized over the rows ``ids``."""
        from ballwalk_sim.sim.result import DIVERGED, FALL, SLIP

        cfg = self.cfg
        self.counter[ids] += 1
        t = self._b["time"][ids]
        w = self._b["qvel"][ids, self.i_wheel]
        fz = self._b["geom_xpos"][ids[:, None], self.feet, 2]  # (k, n_spokes) foot heights
        r = self.radius[ids]
        below = fz < r[:, None]  # sphere-plane contact test with zero margin
        rows = self._rows[: len(ids)]
        k = self.stance[ids]
        bad = ~np.isfinite(w)
        rear_on = below[rows, self._next[k]]
        pend = self.pend[ids]
        rolled_back = rear_on & self.rear_clear[ids] & ~pend
        failed = bad | rolled_back
        warn = low = stalled = self._false[: len(ids)]
        if self.counter[ids[0]] % 64 == 0:  # rows step together: one counter for all
            warn = self.batch_warning[ids, :, 1].sum(axis=1) > 0
            low = self._b["xpos"][ids, self.hub, 2] < self.hub_min[ids]
            stalled = t - self.t_stance_start[ids] > cfg.max_stance_time
            failed = failed | warn | low | stalled
        self.rear_clear[ids[~rear_on & ~failed]] = True
        self.max_pen[ids] = np.maximum(self.max_pen[ids], r - fz[rows, k])
        impact = ~failed & ~pend & below[rows, self._prev[k]]
        done = np.zeros(len(ids), dtype=bool)
        for j in np.flatnonzero(failed | impact | pend):
            i = int(ids[j])
            if bad[j]:
                self._end(i, DIVERGED, f"non-finite state at t = {t[j]:.4f} s")
            elif warn[j]:
                self._end(i, DIVERGED, f"MuJoCo warning at t = {t[j]:.4f} s")
            elif low[j]:
                self._end(i, FALL, f"hub below {self.hub_min[i]:.3g} m at t = {t[j]:.4f} s")
            elif stalled[j]:
                self._end(i, FALL, f"no impact within {cfg.max_stance_time:g} s (stopped)")
            elif rolled_back[j]:
                self._end(i, FALL, f"rolled back onto the rear spoke at t = {t[j]:.4f} s")
            elif impact[j]:
                gx = self._b["geom_xpos"][i, self.feet]
                phi = float(self._b["qpos"][i, self.q_wheel])
                slip = self._impact(batch, i, int(k[j]), float(w[j]), gx, phi)
                if slip is not None:
                    self._end(
                        i, SLIP, f"stance foot slipped {slip:.4g} m in step {len(self.records[i])}"
                    )
            else:
                p = self.pending[i]
                if fz[j, p["old_foot_index"]] >= r[j] and t[j] - p["t_impact"] >= cfg.settle:
                    elapsed = float(t[j]) - p["t_impact"]
                    vplus = float(w[j]) - self.prev_acc[i] * elapsed
                    self.records[i].append(impact_from_pending(p, vplus))
                    self.pending[i] = None
                    self.pend[i] = False
                    self.count[i] = len(self.records[i])
                    if self.count[i] >= self.nsteps[i]:
                        self._end(i, None, "")
            done[j] = self._ended(i)
        return done

    def _impact(
        self, batch: mjbatch.Batch, i: int, k: int, w: float, gx: np.ndarray, phi: float
    ) -> float | None:
        """Touch-down of the front spoke in row i: the pending record, relabelling; returns
        the stance-foot slip if it exceeds the limit (the row then ends), else None."""
        from ballwalk_sim.sim.events import active_contacts, contact_info, crossing_time_back

        m = self.models[i]
        d = batch.get_data(i, self._data)  # same sizes for every row's model
        front = (k - 1) % self.n_spokes
        foot = int(self.feet[front])
        found = active_contacts(m, d, np.array([foot]), self.floor).get(foot)
        if not found:  # relabel only once MuJoCo's collision reports the foot on the floor
            return None
        info = contact_info(m, d, found[0], foot)
        tau = crossing_time_back(info.dist, info.normal_speed, float(self.dt[i]))
        vminus = w - self.prev_acc[i] * tau
        t_cross = float(d.time) - tau
        r = float(self.radius[i])
        slip = (float(gx[k, 0]) - self.x_start[i]) - r * (phi - self.phi_start[i])
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        th1 = phi + k * self.alpha
        th1 -= 2 * math.pi * round(th1 / (2 * math.pi))
        self.pend[i] = True
        self.pending[i] = {
            "t_impact": t_cross,
            "vminus": vminus,
            "stance_angle": th1 - vminus * tau,
            "tracking_error": float(self.max_track[i]),
            "slip": slip,
            "penetration_max": float(self.max_pen[i]),
            "energy": float(d.energy[0] + d.energy[1]),
            "old_foot": int(self.feet[k]),
            "old_foot_index": k,
        }
        if abs(slip) > self.cfg.max_slip:
            return slip
        self.stance[i] = front
        self.t_impact[i] = t_cross
        self.countdown[i] = 0
        self.x_start[i], self.phi_start[i] = float(gx[front, 0]), phi
        self.rear_clear[i] = False
        self.max_pen[i] = self.max_track[i] = 0.0
        self.t_stance_start[i] = t_cross
        return None

    def _end(self, i: int, status: str | None, message: str) -> None:
        if status is not None:
            self.status[i], self.message[i] = status, message
        self.count[i] = max(self.count[i], 0)
        self._finished = getattr(self, "_finished", set())
        self._finished.add(int(i))

    def _ended(self, i: int) -> bool:
        return int(i) in getattr(self, "_finished", set())

    def results(self) -> list[RolloutResult]:
        out = []
        for i in range(self.n):
            steps = self.records[i]
            summary = {
                **summarize(steps),
                "physics_steps": int(self.counter[i]) - 1,  # events run once before stepping
                "tset": self.specs[i].tset,
                "passive": self.passive,
                "vplus_start": self.v0[i],
                "details": [r.details() for r in steps],
            }
            out.append(
                RolloutResult("rimless-wheel", self.status[i], self.message[i], steps, summary)
            )
        return out


def vector_walker(scenarios: Sequence[Scenario]) -> RimlessWheelVector:
    """The rimless wheel's lockstep hook (sim/batch.py's factory protocol)."""
    return RimlessWheelVector(scenarios)
