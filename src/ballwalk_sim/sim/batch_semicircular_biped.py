"""The semicircular-foot biped on the lockstep batched path (sim/batch.py).

A vectorized mirror of ``sim/semicircular_biped.BipedSim.run`` for many scenarios at once, set
up by the single path's own functions (``sim.semicircular_biped_rollout.scenario_parts``,
``biped_sim``, ``start_sim``, ``rollout_result``), so that a scenario's step log and summary
are bit-identical to ``walkers.semicircular_biped.run_scenario``'s
(tests/test_sweep_biped.py checks this; keep the two in step).

Per physics step, over all live rows at once:

- the controller (``BipedOutputFollowing.act``): the same law, ``control.semicircular_biped``'s
  ``desired_output`` / ``hip_acceleration_target`` / ``probe_gain`` on numpy arrays, and its
  two forward probes (torque 0 and ``probe``) as two ``Batch.forward`` calls, on the plant's
  own rows or, for a perturbed plant, on a second batch of the nominal models at the measured
  state with the plant's current foot contact types;
- the events (``BipedSim.events``): a row whose events can do nothing this step (no impact
  record pending, no slip sample due, the swing foot's collision rule not met, the swing foot
  farther from the floor than the contact prefilter) is passed over by a vectorized test; any
  other row is materialized into its own ``BipedSim`` (``Batch.get_data``) and that
  ``BipedSim.events`` runs on it: the same code decides (touch-down, support exchange, the
  post-impact fit, the swing foot's collision switch on the row's own MjModel, which the batch
  reads live), and its loop state is read back;
- the failure checks every 50 steps (``BipedSim._check``), the same way: a vectorized test,
  then the walker's own check on the rows it flags.

Noise and the push are the engine's (sim/batch.py): one draw per physics step (the control
period), the push ``round(0.1 / dt)`` steps after impact number ``push.step`` is recorded, as
``BipedSim.step_physics`` applies it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ballwalk_sim.control.semicircular_biped import (
    HIP_DOF,
    desired_output,
    hip_acceleration_target,
    probe_gain,
)
from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.sim import semicircular_biped as biped
from ballwalk_sim.sim import semicircular_biped_rollout as sim_rollout
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.result import ERROR, NO_GAIT, RolloutResult
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.sim.semicircular_biped_record import ImpactRecord

CHECK_EVERY = 50  # physics steps between BipedSim._check calls (BipedSim.run_to_impact)
BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class SemicircularBipedVector:
    """VectorWalker of the semicircular-foot biped (see the module docstring)."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        self.scenarios = list(scenarios)
        n = self.n = len(scenarios)
        self.status = [""] * n
        self.message = [""] * n
        self.sims: list[biped.BipedSim] = []
        self.parts = []
        no_gait = np.zeros(n, dtype=bool)
        for i, s in enumerate(scenarios):
            try:
                nominal, plant, controller, start = sim_rollout.scenario_parts(s)
            except NoGaitError as exc:  # run_scenario records it: so does the batch
                no_gait[i] = True
                self.status[i], self.message[i] = NO_GAIT, str(exc)
                nominal = plant = sim_rollout.nominal_plant(s)
                controller = sim_rollout.scenario_controller(s, nominal, plant)
                start = None
            passive = AsanoOptions.of(s).passive
            sim = sim_rollout.biped_sim(plant, controller, passive, s.noise_sigma, s.seed, s.push)
            if start is not None:
                sim_rollout.start_sim(sim, start)
            self.sims.append(sim)
            self.parts.append((plant, controller, passive))
        self.no_gait = no_gait
        self.models = [sim.m for sim in self.sims]
        m = self.models[0]
        self.noise_mask = np.ones(m.nu)
        self.push_body = m.body("hip").id
        self.step_stage = int(mujoco.mjtStage.mjSTAGE_VEL)  # events read the new state
        self.steps = np.array([s.steps for s in scenarios])
        self.initially_done = no_gait | (self.steps <= 0)  # run(0) takes no physics step
        self.probe_s = 0.0  # time in the forward probes (benchmarks)
        self.event_s = 0.0  # time in the rows' own BipedSim event code (benchmarks)
        ctrls = [sim.ctrl for sim in self.sims]
        # the controller's constants
        self.spec_passive = np.array([c.spec.passive for c in ctrls])
        self.any_spec_passive = bool(self.spec_passive.any())
        self.alpha = np.array([c.alpha for c in ctrls])
        self.tset = np.array([c.spec.tset for c in ctrls])
        self.kp = np.array([c.spec.kp for c in ctrls])
        self.kd = np.array([c.spec.kd for c in ctrls])
        self.probe = np.array([c.spec.probe for c in ctrls])
        # model error: the controller probes a nominal copy at the measured state
        self.use_nominal = np.array([c.nominal is not None for c in ctrls])
        self.nominal_batch: mjbatch.Batch | None = None
        if self.use_nominal.any():
            nominal_models = [
                c.nominal if c.nominal is not None else sim.m for c, sim in zip(ctrls, self.sims)
            ]
            self.nominal_batch = mjbatch.Batch(nominal_models[0], n, nthread=1, persistent=True)
            self.nominal_batch.set_models(nominal_models)
        # the event logic's constants (BipedSim's, per row)
        self.sim_passive = np.array([sim.passive for sim in self.sims])
        self.any_passive = bool(self.sim_passive.any())
        self.feet = np.array(self.sims[0].foot)
        self.foot_size = np.array([[sim.m.geom_size[f][0] for f in sim.foot] for sim in self.sims])
        self.floor_normal = np.array([sim._floor_normal for sim in self.sims])
        self.floor_offset = np.array([sim._floor_offset for sim in self.sims])
        self.foot_reach = np.array([sim._foot_reach for sim in self.sims])
        self.hip_min = np.array(
            [sim.p.r + 0.5 * (sim.p.l - sim.p.r) * math.cos(math.pi / 3) for sim in self.sims]
        )
        # per-row loop state mirrored from the BipedSims (they hold the truth)
        self.k = 0
        self.kk = np.zeros(n, dtype=int)  # physics steps taken (BipedSim.k)
        self.track = np.zeros(n)
        self.records: list[list[ImpactRecord]] = [[] for _ in range(n)]
        self.got = np.zeros(n, dtype=bool)  # a record finished in this step's events
        self.count = np.zeros(n, dtype=int)  # records so far
        self.stance = np.zeros(n, dtype=int)
        self.sign = np.ones(n)  # y = sign * hip angle: +1 with leg1 in stance
        self.t0 = np.zeros(n)
        self.swing_on = np.zeros(n, dtype=bool)
        self.pend = np.zeros(n, dtype=bool)
        self.slip = np.zeros(n)
        self.t_last = np.zeros(n)
        self.countdown = np.full(n, -1)
        self.push_armed = False  # some row's push countdown has started
        self.push_step = np.array([s.push.step if s.push else -1 for s in scenarios])
        self.deferred: dict[int, np.ndarray] = {}  # row -> contact types from the next state on
        for i in np.flatnonzero(~no_gait):
            self._pull(int(i))

    # --- the VectorWalker protocol -----------------------------------------------------

    def initialize(self, batch: mjbatch.Batch) -> None:
        names = ("time", "qpos", "qvel", "qacc", "ctrl", "geom_xpos")
        self._b = {name: batch.bind(name) for name in names}
        self.batch = batch
        self.batch_warning = batch.warning
        if self.nominal_batch is not None:
            self._nb = {name: self.nominal_batch.bind(name) for name in names}
            for i in np.flatnonzero(self.use_nominal):
                self._sync_nominal(int(i))
        row = np.empty(batch.nstate)
        for i, sim in enumerate(self.sims):
            mujoco.mj_getState(sim.m, sim.d, row, STATE)
            batch.state[i] = row
        batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)  # mj_step1 of the start state
        live = np.flatnonzero(~self.initially_done)
        if live.size:
            self._events(batch, live)

    def control(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray:
        """BipedOutputFollowing.act for the rows ``ids``: (len(ids), nu) hip torques; then
        the contact types switched by this step's events take effect (for the next state)."""
        u = self._torques(ids)
        for i, contype in self.deferred.items():
            self.models[i].geom_contype[:] = contype
        self.deferred.clear()
        return u

    def _torques(self, ids: np.ndarray) -> np.ndarray:
        act = ids[~self.spec_passive[ids]] if self.any_spec_passive else ids
        if act.size == 0:
            return np.zeros((len(ids), 1))
        # all rows live and active (the common case): slices instead of gathers
        rows = slice(None) if act.size == self.n else act
        sign = self.sign[rows]
        T = self.tset[rows]
        tau = np.minimum(np.maximum(self._b["time"][rows] - self.t0[rows], 0.0) / T, 1.0)
        e, target = hip_acceleration_target(
            desired_output(self.alpha[rows], T, tau),
            sign * self._b["qpos"][rows, HIP_DOF],
            sign * self._b["qvel"][rows, HIP_DOF],
            self.kp[rows],
            self.kd[rows],
        )
        a0, a1 = self._probes(act, rows, sign)
        gain = probe_gain(a0, a1, self.probe[rows])
        with np.errstate(divide="ignore", invalid="ignore"):
            torque = np.where(gain != 0, (target - a0) / gain, 0.0)
        if act.size == len(ids):
            u = torque[:, None]
        else:
            u = np.zeros((len(ids), 1))
            u[~self.spec_passive[ids], 0] = torque
        # BipedSim.step_physics: the stance's tracking error is the largest |y_d - y| seen
        err = np.abs(e)
        track = self.track[rows]
        self.track[rows] = np.where(err > track, err, track)
        return u

    def _probes(
        self, act: np.ndarray, rows: np.ndarray | slice, sign: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed hip accelerations at torque 0 and ``probe`` of the rows ``act`` (``rows``:
        the same as an index): two forward passes, on the plant's own rows or, for a perturbed
        plant, on its nominal model's row at the measured state."""
        t0 = time.perf_counter()
        if not self.use_nominal.any():
            parts = [(rows, slice(None), self.batch, self._b)]
        else:
            own = ~self.use_nominal[act]
            parts = [
                (act[own], own, self.batch, self._b),
                (act[~own], ~own, self.nominal_batch, self._nb),
            ]
        a0 = np.empty(act.size)
        a1 = np.empty(act.size)
        for r, sel, b, bound in parts:
            ids = None if isinstance(r, slice) else r.astype(np.int32)
            if ids is not None and ids.size == 0:
                continue
            if b is not self.batch:
                for name in ("qpos", "qvel", "time"):
                    bound[name][r] = self._b[name][r]
            ctrl, qacc = bound["ctrl"], bound["qacc"]
            ctrl[r, 0] = 0.0
            b.forward(ids)
            a0[sel] = sign[sel] * qacc[r, HIP_DOF]
            ctrl[r, 0] = self.probe[r]
            b.forward(ids)
            a1[sel] = sign[sel] * qacc[r, HIP_DOF]
        self.probe_s += time.perf_counter() - t0
        return a0, a1

    def step_count(self, ids: np.ndarray) -> np.ndarray:
        """push.step when the row's push is due in this step (BipedSim's countdown at 0),
        else -1 (a push at step 0 is never applied: BipedSim counts impacts from 1)."""
        return np.where(self.countdown[ids] == 0, self.push_step[ids], -1)

    def abort(self, ids: np.ndarray, message: str) -> None:
        for i in ids:
            self.sims[i]._fail(ERROR, f"MuJoCo error: {message}")

    def after_step(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray:
        """The end of BipedSim.step_physics and run_to_impact, then the events of the new
        state (the next step_physics' mj_step1 is the step's VEL stage)."""
        self.k += 1
        self.kk[ids] = self.k
        if self.push_armed:  # BipedSim's push countdown runs down after every step
            cd = self.countdown[ids]
            self.countdown[ids] = np.where(cd >= 0, cd - 1, cd)
        if self.got.any():
            got = self.got[ids]
            self.got[ids] = False
            done = got & (self.count[ids] >= self.steps[ids])
        else:
            got = done = np.zeros(len(ids), dtype=bool)
        if self.k % CHECK_EVERY == 0:
            done |= ~got & self._failed(batch, ids, got)
        rest = ids[~done] if done.any() else ids
        if rest.size:
            self._events(batch, rest)
        return done

    def _failed(self, batch: mjbatch.Batch, ids: np.ndarray, got: np.ndarray) -> np.ndarray:
        """BipedSim._check on the new state of the rows ``ids`` (True: the row failed)."""
        qpos, qvel = self._b["qpos"][ids], self._b["qvel"][ids]
        maybe = (
            ~np.isfinite(qpos).all(axis=1)
            | ~np.isfinite(qvel).all(axis=1)
            | (self.batch_warning[ids, BADQACC, 1] > 0)
            | (qpos[:, 1] < self.hip_min[ids])
            | (self.slip[ids] > biped.SLIP_LIMIT)
            | (self._b["time"][ids] - self.t_last[ids] > biped.MAX_STEP_TIME)
        ) & ~got
        out = np.zeros(len(ids), dtype=bool)
        for j in np.flatnonzero(maybe):
            i = int(ids[j])
            sim = self.sims[i]
            batch.get_data(i, sim.d)
            out[j] = not sim._check()
        return out

    def _events(self, batch: mjbatch.Batch, ids: np.ndarray) -> None:
        """BipedSim.events on the rows ``ids`` whose events can act in this state: every row
        when its stance foot's slip is sampled, else the rows with an impact record pending,
        those whose swing foot's collision switches on (BipedSim._enable_rule, written as it
        is there) and those whose swing foot is within the contact prefilter of the floor
        (BipedSim._swing_touches)."""
        if self.k % biped.SLIP_CHECK_EVERY == 0:
            for i in ids.tolist():
                self._scalar_events(batch, i)
            return
        rows = slice(None) if ids.size == self.n else ids
        stance = self.stance[rows]
        swing = 1 - stance
        on = self.swing_on[rows]
        passive = self.sim_passive[rows]
        phase = self._b["time"][rows] - self.t0[rows]
        rule = ~passive & (phase >= self.tset[rows])
        if self.any_passive:
            qpos = self._b["qpos"][rows]
            t1 = qpos[:, 2]
            t2 = t1 - qpos[:, 3]
            th_st = np.where(stance == 0, t1, t2)
            th_sw = np.where(stance == 0, t2, t1)
            foot = self.feet[swing]
            bottom = self._b["geom_xpos"][ids, foot, 2] - self.foot_size[ids, swing]
            early = (phase < 0.05) | (th_sw >= 0.0) | (th_st <= 0.0)
            rule |= passive & ~early & (bottom > 0.0)
        x = self._b["geom_xpos"][ids, self.feet[swing]]  # (k, 3) swing-foot centres
        nrm = self.floor_normal[rows]
        height = nrm[:, 0] * x[:, 0] + nrm[:, 1] * x[:, 1] + nrm[:, 2] * x[:, 2]
        height = height - self.floor_offset[rows]
        far = height - self.foot_reach[ids, swing] > biped.CONTACT_PREFILTER
        need = self.pend[rows] | np.where(on, ~far, rule)
        for i in ids[need].tolist():
            self._scalar_events(batch, i)

    def _scalar_events(self, batch: mjbatch.Batch, i: int) -> None:
        """The walker's own BipedSim.events on row i (materialized), its state read back."""
        t0 = time.perf_counter()
        sim = self.sims[i]
        batch.get_data(i, sim.d)
        sim.k = self.k
        sim.track = float(self.track[i])
        sim.push_countdown = int(self.countdown[i])
        t_det, was_on = sim.t_det, sim.swing_enabled
        rec = sim.events()
        self.track[i] = sim.track
        if rec is not None:
            self.records[i].append(rec)
            self.count[i] += 1
            self.got[i] = True
        self._pull(i)
        self.event_s += time.perf_counter() - t0
        if self.use_nominal[i]:
            self._sync_nominal(i)  # act copies the plant's contact types, new ones included
        if sim.t_det != t_det:
            # a touch-down: its mj_forward re-ran collision without the old stance foot;
            # the row's next step continues from that state
            batch.forward(np.array([i]), stage=mujoco.mjtStage.mjSTAGE_VEL)
        elif sim.swing_enabled and not was_on:
            # the swing foot's collision switched on: BipedSim's probes and mj_step2 still use
            # the contacts mj_step1 found, so the batch's probes (which re-run collision) see
            # the old contact types; the new ones are set after them (``control``)
            self.deferred[i] = sim.m.geom_contype.copy()
            sim.m.geom_contype[self.feet[1 - sim.ctrl.stance]] = 0

    def _pull(self, i: int) -> None:
        sim = self.sims[i]
        self.stance[i] = sim.ctrl.stance
        self.sign[i] = 1.0 if sim.ctrl.stance == 0 else -1.0
        self.t0[i] = sim.ctrl.t0
        self.swing_on[i] = sim.swing_enabled
        self.pend[i] = sim.pending is not None
        self.slip[i] = sim.slip
        self.t_last[i] = sim.t_last
        self.countdown[i] = sim.push_countdown
        self.push_armed |= sim.push_countdown >= 0

    def _sync_nominal(self, i: int) -> None:
        """The controller's nominal copy sees the plant's foot contact types (as act does)."""
        nominal = self.sims[i].ctrl.nominal
        nominal.geom_contype[:] = self.sims[i].m.geom_contype

    def results(self) -> list[RolloutResult]:
        out = []
        for i, sim in enumerate(self.sims):
            if self.no_gait[i]:
                out.append(RolloutResult(sim_rollout.WALKER, NO_GAIT, self.message[i]))
                continue
            sim.k = int(self.kk[i])
            plant, controller, passive = self.parts[i]
            out.append(sim_rollout.rollout_result(sim, self.records[i], plant, controller, passive))
        return out


def vector_walker(scenarios: Sequence[Scenario]) -> SemicircularBipedVector:
    """The biped's lockstep hook (sim/batch.py's factory protocol)."""
    return SemicircularBipedVector(scenarios)
