"""The ball walker (Zheng & Yamane, "Optimization and Control of Cyclic Biped Locomotion on a
Rolling Ball") on the lockstep batched path (sim/batch.py), kinematic swing leg.

Every scenario is one ``sim.ball_walker.BallWalkerRun`` (the single path's plant half: its two
stance models, observer, placer, monitor, touchdown planner and seeded generator) whose MjData
lives in a batch row between support exchanges. The fixed step time T makes every row exchange
support after the same number of physics steps, so the rows stay in lockstep.

Vectorized over the rows, once per control period: the observer (``Observer.leg_state``'s
arithmetic on the bound xpos/xipos/xmat/cvel/subtree_com, with ``mj_objectVelocity``'s shift of
the spatial velocity written out), the LQR law u = -K x (eq. (3), one ``np.matmul`` over the
rows), the monitor's per-period sample, the divergence / fall pre-checks and the ctrl writes.
Per row, on the row's MjData materialized with ``Batch.get_data`` and with the single path's
own code: the contact sample every ``MONITOR_EVERY`` periods, a check that flags the row (its
message), and the support exchange with the Section V reset (``BallWalkerRun.finish_step``:
the same QP solver calls). The swing leg's equality targets are written where the single path
writes them (after the period's first physics step), into each row's own model.

Noise is the run's: ``sigma * run.rng.standard_normal()`` per control period, drawn in blocks
(the engine's noise is masked off). A push is the engine's (an impulse on the torso in the first
physics step of step ``push.step``), as ``BallWalkerRun.advance`` applies it. Step logs and
summaries are bit-identical to ``BallWalkerRun.run`` (tests/test_batch_ball_walker.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ballwalk_sim.control.ball_walker import leg_state_components
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.sim.ball_walker import (
    WALKER,
    BallWalkerRun,
    StepStart,
    swing_blend,
    swing_targets,
)
from ballwalk_sim.sim.ball_walker_monitor import (
    DIVERGE_LEG,
    DIVERGE_STATE,
    FALL_LUMP_HEIGHT,
    MONITOR_EVERY,
)
from ballwalk_sim.sim.ball_walker_options import BallWalkerOptions
from ballwalk_sim.sim.ball_walker_record import StepRecord
from ballwalk_sim.sim.ball_walker_setup import Setup, no_gait_result, setup_for
from ballwalk_sim.sim.result import ERROR, OK, RolloutResult
from ballwalk_sim.sim.scenario import Scenario

NOISE_BLOCK = 512  # control periods of noise drawn at once per row (values do not depend on it)
_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def _velocity(
    cvel: np.ndarray, pos: np.ndarray, com: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(wy, vx, vz) of ``mj_objectVelocity`` (world frame) per row: the body's cvel (k, 6),
    angular then linear, shifted from its root's subtree CoM ``com`` (k, 3) to the point ``pos``
    (k, 3), as mju_transformSpatial does."""
    d0, d1, d2 = pos[:, 0] - com[:, 0], pos[:, 1] - com[:, 1], pos[:, 2] - com[:, 2]
    w0, w1, w2 = cvel[:, 0], cvel[:, 1], cvel[:, 2]
    vx = cvel[:, 3] - (d1 * w2 - d2 * w1)
    vz = cvel[:, 5] - (d0 * w1 - d1 * w0)
    return w1, vx, vz


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Row-wise ``math.atan2`` (libm, as the single path; numpy's may use other code)."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), float, y.size)


def unsupported(scenario: Scenario) -> str | None:
    """Why a ball-walker scenario cannot run on the lockstep path (None: it can)."""
    try:
        o = BallWalkerOptions.from_scenario(scenario)
    except (BallwalkError, TypeError, ValueError):
        return None  # bad input: the lockstep path records it as the single path does
    if o.linear:
        return "the linear model (option linear) runs on its own path"
    if o.swing != "kinematic":
        return f"the lockstep path has the kinematic swing only (swing '{o.swing}')"
    return None


class BallWalkerVector:
    """VectorWalker of the ball walker (sim/batch.py's protocol), kinematic swing."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        for s in scenarios:
            why = unsupported(s)
            if why is not None:
                raise BallwalkError(f"ball-walker lockstep batch: {why}")
        self.setups: list[Setup] = [setup_for(s) for s in scenarios]
        n = self.n = len(scenarios)
        self.no_gait = [no_gait_result(su) for su in self.setups]
        runs = [BallWalkerRun(su.plant, su.theory, su.options) for su in self.setups]
        self.runs = runs
        r = runs[0]
        if any(x.nsub != r.nsub or x.lay != r.lay for x in runs):
            raise ValueError("ball-walker rows of one batch need the same model and control rate")
        self.control_every = r.nsub
        self.models = [x.models[0] for x in runs]
        self.lay = lay = r.lay
        self.noise_mask = np.zeros(r.m.nu)  # the run draws its own noise (see the docstring)
        self.push_body = lay.torso
        self.initially_done = np.array([ng is not None for ng in self.no_gait])
        # per row: the plant's r0, L0, sole and the nominal K, static force, ctrl map
        pp = [x.th.p_plant for x in runs]
        self.r0 = np.array([p.r0 for p in pp])
        self.L0 = np.array([p.L0 for p in pp])
        self.l_heel = np.array([p.l_heel for p in pp])
        self.l_toe = np.array([p.l_toe for p in pp])
        self.K = np.array([x.lqr.K for x in runs])  # (n, 2, 8)
        self.m2_g = np.array([x.lqr.m2_g for x in runs])
        # per stance leg s: (ankle actuator, scale, leg actuator, scale), as StanceLQR.apply
        cmap = [x.lqr._map for x in runs]
        self.ia = np.array([[c[s][0] for s in (0, 1)] for c in cmap])
        self.sa = np.array([[c[s][1] for s in (0, 1)] for c in cmap])
        self.il = np.array([[c[s][2] for s in (0, 1)] for c in cmap])
        self.sl = np.array([[c[s][3] for s in (0, 1)] for c in cmap])
        self.sigma = np.array([x.opts.noise_sigma for x in runs])
        self.period = np.array([x.period for x in runs])
        self.n_ctrl = np.array([x.n_ctrl for x in runs])
        self.n_steps = np.array([x.opts.steps for x in runs])
        m = r.m
        self.foot = np.array([leg.foot for leg in lay.legs])
        self.leg_sign = np.array([leg.leg_sign for leg in lay.legs])
        self.q_from = np.zeros((n, 3))  # the swing leg's lift-off and touchdown joints
        self.q_to = np.zeros((n, 3))
        self.root = m.body_rootid  # the same tree structure in every row's model
        self.thr_lump = self.r0 + FALL_LUMP_HEIGHT * self.L0  # check_state's lump height
        # eq_data views of each row's two stance models (an MjModel attribute is slow to read)
        self.eq_data = [[mm.eq_data for mm in x.models] for x in runs]
        self.swing_eq = [[x.swing_equalities(st) for st in (0, 1)] for x in runs]
        # per-row loop state
        self.stance = np.zeros(n, dtype=int)
        self.kk = np.zeros(n, dtype=int)  # control period within the step
        self.step_stage = _VEL  # sim/batch.py reads it and substeps before every step
        self.substeps = 1
        self.fresh = np.zeros(n, dtype=bool)  # bound fields are mj_step1's of the row's state
        self.k = 0  # lockstep physics steps taken
        self.count = np.zeros(n, dtype=int)  # completed steps
        self.ended = np.zeros(n, dtype=bool)
        self.status = [OK] * n
        self.message = [""] * n
        self.steps: list[list[StepRecord]] = [[] for _ in range(n)]
        self.start: list[StepStart | None] = [None] * n
        self.noise_buf = np.zeros((n, NOISE_BLOCK))
        self.noise_pos = np.full(n, NOISE_BLOCK)
        # the monitor's per-period sample (StepMonitor.sample), vectorized
        self.th1_min = np.full(n, math.inf)
        self.th1_max = np.full(n, -math.inf)
        self.energy = np.zeros(n)
        self.on_sole = np.ones(n, dtype=bool)
        self.off_since = np.full(n, math.nan)  # NaN: the contact point is on the sole
        self._row = np.empty(mujoco.mj_stateSize(m, _STATE))
        # where the loop's time goes beside Batch.step (s, benchmarks): the forward stages
        # the steps did not compute, the contact samples, the support exchanges (the Section
        # V resets among them)
        self.timings = dict.fromkeys(("forward_s", "contacts_s", "exchange_s", "reset_s"), 0.0)
        self.wall0 = time.perf_counter()

    # --- the VectorWalker protocol ---------------------------------------------------------

    def initialize(self, batch: mjbatch.Batch) -> None:
        names = ("time", "qpos", "qvel", "ctrl", "xpos", "xipos", "xmat", "cvel", "subtree_com")
        self._b = {name: batch.bind(name) for name in names}
        self._warning = batch.warning
        for i, run in enumerate(self.runs):
            if self.no_gait[i] is not None:
                continue
            x_start = run.begin()
            self._start_step(i, x_start)
            self._write_row(batch, i)
        batch.set_models([x.m for x in self.runs])

    def control(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray:
        """One control period of the rows ``ids`` (BallWalkerRun.control_period up to the
        physics): contact sample, mj_step1, observe, LQR, checks; their ctrl rows."""
        kk = self.kk[ids]
        t0 = time.perf_counter()
        for i in ids[kk % MONITOR_EVERY == MONITOR_EVERY - 1]:
            run = self.runs[i]
            d = batch.get_data(int(i), run.d)  # the last physics step's contacts (stage 0)
            msg = run.monitor.sample_contacts(run.m, d, run.stance)
            if msg is not None:
                self._end(i, "fall", msg)
        t1 = time.perf_counter()
        self.timings["contacts_s"] += t1 - t0
        live = ids[~self.ended[ids]]
        ctrl = self._b["ctrl"][ids].copy()
        # the period's physics in one call, or its first step alone where the swing targets
        # follow it (every MONITOR_EVERY periods; a push fires there too: step start)
        split = (self.kk[live] % MONITOR_EVERY == 0).any() and self.control_every > 1
        self.substeps = 1 if split else self.control_every
        self.step_stage = _VEL
        if not split:  # the call ends the period
            self._plan_stage(live)
        if live.size == 0:
            return ctrl
        stale = live[~self.fresh[live]]
        if stale.size:  # mj_step1 (the other rows' last step computed it: step_stage)
            batch.forward(stale, stage=_VEL)
            self.fresh[stale] = True
        self.timings["forward_s"] += time.perf_counter() - t1
        x = self.observe(live)
        u = self._command(live, x)
        ok = self._state_checks(batch, live, x, u)
        rows = live[ok]
        st = self.stance[rows]
        j = np.flatnonzero(ok)
        pos = np.searchsorted(ids, rows)
        ctrl[pos, self.ia[rows, st]] = u[j, 0] * self.sa[rows, st]
        ctrl[pos, self.il[rows, st]] = (self.m2_g[rows] + u[j, 1]) * self.sl[rows, st]
        return ctrl

    def after_step(self, batch: mjbatch.Batch, ids: np.ndarray) -> np.ndarray:
        """After each Batch.step call: the swing targets after a period's first physics step,
        the step's end after its last period (the support exchange); the next call's length
        (the rest of the period in one call) and stage."""
        every = self.control_every
        self.k += self.substeps
        sub = self.k % every
        self.fresh[ids] = self.step_stage == _VEL
        if sub == 1 % every and self.substeps == 1:
            live = ids[~self.ended[ids]]
            self._swing_targets(batch, live[self.kk[live] % MONITOR_EVERY == 0])
        if sub == 0:
            live = ids[~self.ended[ids]]
            self.kk[live] += 1
            ending = live[self.kk[live] == self.n_ctrl[live]]
            if ending.size:
                t0 = time.perf_counter()
                self._exchange(batch, ending)
                self.timings["exchange_s"] += time.perf_counter() - t0
        else:
            self.substeps = every - sub
            self._plan_stage(ids[~self.ended[ids]])
        return self.ended[ids]

    def _plan_stage(self, live: np.ndarray) -> None:
        """The stage of the call that ends the period: mj_step1 of the new state (VEL,
        continued by the next step), except before a period that samples the contacts, which
        reads the last physics step's own contact list and forces (stage none)."""
        sample = ((self.kk[live] + 1) % MONITOR_EVERY == MONITOR_EVERY - 1).any()
        self.step_stage = 0 if sample else _VEL

    def step_count(self, ids: np.ndarray) -> np.ndarray:
        """Completed steps (BallWalkerRun.advance pushes in the first physics step of step
        push.step)."""
        return self.count[ids]

    def abort(self, ids: np.ndarray, message: str) -> None:
        for i in ids:
            if not self.ended[i]:
                self._end(i, ERROR, f"MuJoCo: {message}")
                self.steps[i] = []  # as mujoco_rollout's result for a MuJoCo error

    def results(self) -> list[RolloutResult]:
        wall = (time.perf_counter() - self.wall0) / max(1, self.n)
        out = []
        for i, run in enumerate(self.runs):
            ng = self.no_gait[i]
            if ng is not None:
                out.append(ng)
            elif self.status[i] == ERROR and self.message[i].startswith("MuJoCo: "):
                summary = {"sim": "mujoco", "variant": run.opts.variant}
                out.append(RolloutResult(WALKER, ERROR, self.message[i], [], summary))
            else:
                out.append(run.result(self.steps[i], self.status[i], self.message[i], wall))
        return out

    # --- vectorized pieces of the single path ----------------------------------------------

    def observe(self, rows: np.ndarray) -> np.ndarray:
        """``Observer.leg_state`` of the stance leg for the rows (k, 8), from the bound fields
        of the position / velocity stages (the same floating-point operations)."""
        lay, b = self.lay, self._b
        st = self.stance[rows]
        # gather each field's rows once; then the bodies are plain (or per-row) indices
        xpos, xipos, xmat = b["xpos"][rows], b["xipos"][rows], b["xmat"][rows]
        cvel, com = b["cvel"][rows], b["subtree_com"][rows]
        if (st == st[0]).all():
            foot: np.ndarray | int = int(self.foot[st[0]])
            at = slice(None)
        else:
            foot, at = self.foot[st], np.arange(rows.size)
        cyl, torso = lay.cylinder, lay.torso
        cx, cz = xpos[:, cyl, 0], xpos[:, cyl, 2]
        ax_, az_ = xpos[at, foot, 0], xpos[at, foot, 2]
        mx, mz = xipos[:, torso, 0], xipos[:, torso, 2]
        xm = xmat[at, foot]
        k = rows.size
        alpha = _atan2(xm[:, 2], xm[:, 0])
        root = self.root
        _, cvx, cvz = _velocity(cvel[:, cyl], xpos[:, cyl], com[:, root[cyl]])
        adot, avx, avz = _velocity(cvel[at, foot], xpos[at, foot], com[at, root[foot]])
        _, mvx, mvz = _velocity(cvel[:, torso], xipos[:, torso], com[:, root[torso]])
        al = alpha.tolist()
        ca = np.fromiter(map(math.cos, al), float, k)
        sa = np.fromiter(map(math.sin, al), float, k)
        comps = leg_state_components(
            (cx, cz, cvx, cvz),
            (ax_, az_, avx, avz, alpha, adot, ca, sa),
            (mx, mz, mvx, mvz),
            self.r0[rows],
            self.L0[rows],
            np.sqrt,
            _atan2,
        )
        return np.stack(comps, axis=1)

    def _command(self, rows: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``StanceLQR.command`` for the rows: u = -K x plus this period's ankle noise."""
        u = np.matmul(self.K[rows], x[:, :, None])[:, :, 0]
        np.negative(u, out=u)
        u[:, 0] += self._noise(rows)
        return u

    def _noise(self, rows: np.ndarray) -> np.ndarray:
        """``BallWalkerRun.noise`` of the rows: sigma times the run's next standard normal."""
        out = np.zeros(rows.size)
        noisy = self.sigma[rows] > 0
        if not noisy.any():
            return out
        r = rows[noisy]
        for i in r[self.noise_pos[r] == NOISE_BLOCK]:
            self.noise_buf[i] = self.runs[i].rng.standard_normal(NOISE_BLOCK)
            self.noise_pos[i] = 0
        out[noisy] = self.sigma[r] * self.noise_buf[r, self.noise_pos[r]]
        self.noise_pos[r] += 1
        return out

    def _state_checks(
        self, batch: mjbatch.Batch, rows: np.ndarray, x: np.ndarray, u: np.ndarray
    ) -> np.ndarray:
        """``BallWalkerRun.state_checks`` of the rows; True where the row goes on.

        The common case (contact point on the sole, state in range, nothing non-finite) is
        the monitor's sample in numpy; a row a pre-check flags runs the single path's own
        ``state_checks`` on its materialized MjData, with the monitor synchronized around it."""
        th1 = x[:, 1]
        s = self.r0[rows] * th1
        off = (s < -self.l_heel[rows]) | (s > self.l_toe[rows])
        in_range = (
            (np.abs(x[:, 0]) <= DIVERGE_STATE)
            & (np.abs(x[:, 1]) <= DIVERGE_STATE)
            & (np.abs(x[:, 2]) <= DIVERGE_STATE)
            & (np.abs(x[:, 3]) <= DIVERGE_LEG)
        )
        flag = off | ~in_range
        full = self.kk[rows] % MONITOR_EVERY == 0
        if full.any():
            f = rows[full]
            b, lay = self._b, self.lay
            bad = ~(np.isfinite(b["qpos"][f]).all(axis=1) & np.isfinite(b["qvel"][f]).all(axis=1))
            bad |= self._warning[f, _BADQACC, 1] > 0
            h = b["xipos"][f, lay.torso, 2] - b["xpos"][f, lay.cylinder, 2]
            bad |= h < self.thr_lump[f]
            flag[full] |= bad
        fast = ~flag
        r = rows[fast]
        t1, tau2 = th1[fast], u[fast, 0]
        self.th1_min[r] = np.where(t1 < self.th1_min[r], t1, self.th1_min[r])
        self.th1_max[r] = np.where(t1 > self.th1_max[r], t1, self.th1_max[r])
        self.energy[r] += tau2 * tau2 * self.period[r]
        self.off_since[r] = math.nan
        ok = fast.copy()
        for j in np.flatnonzero(flag):
            i = int(rows[j])
            run = self.runs[i]
            batch.get_data(i, run.d)
            self._sync_monitor(i)
            fail = run.state_checks(int(self.kk[i]), x[j], float(u[j, 0]))
            mon = run.monitor
            self.th1_min[i], self.th1_max[i] = mon.theta1_min, mon.theta1_max
            self.energy[i], self.on_sole[i] = mon.energy, mon.on_sole
            self.off_since[i] = math.nan if mon.off_sole_since is None else mon.off_sole_since
            if fail is None:
                ok[j] = True
            else:
                self._end(i, *fail)
        return ok

    def _sync_monitor(self, i: int) -> None:
        """Write row i's vectorized monitor sample into its run's StepMonitor."""
        mon = self.runs[i].monitor
        mon.theta1_min, mon.theta1_max = float(self.th1_min[i]), float(self.th1_max[i])
        mon.energy, mon.on_sole = float(self.energy[i]), bool(self.on_sole[i])
        since = float(self.off_since[i])
        mon.off_sole_since = None if math.isnan(since) else since

    def _swing_targets(self, batch: mjbatch.Batch, rows: np.ndarray) -> None:
        """``BallWalkerRun._swing_targets`` of the rows (after a period's first physics step,
        where ``advance`` writes them between mj_step1 and mj_step2)."""
        if rows.size == 0:
            return
        kk, n_ctrl = self.kk[rows].tolist(), self.n_ctrl[rows].tolist()
        blend = {(k, n): swing_blend((k + 1) / n) for k, n in set(zip(kk, n_ctrl))}
        s, lift = np.array([blend[kn] for kn in zip(kk, n_ctrl)]).T
        stance = self.stance[rows].tolist()
        leg_sign = self.leg_sign[1 - self.stance[rows]]
        q = swing_targets(s[:, None], lift, self.q_from[rows], self.q_to[rows], leg_sign)
        for i, st, qi in zip(rows.tolist(), stance, q.tolist()):
            eq_data = self.eq_data[i][st]
            for eq, v in zip(self.swing_eq[i][st], qi):
                eq_data[eq, 0] = v
        batch.set_models([x.m for x in self.runs])

    # --- per-row events ---------------------------------------------------------------------

    def _exchange(self, batch: mjbatch.Batch, rows: np.ndarray) -> None:
        """The end of the rows' single support: mj_step1, then per row the single path's own
        record, Section V reset, impact and placement; the new state goes back to the row."""
        stale = rows[~self.fresh[rows]]
        if stale.size:
            batch.forward(stale, stage=_VEL)
        for i in rows:
            i = int(i)
            run = self.runs[i]
            batch.get_data(i, run.d)
            self._sync_monitor(i)
            rec, end = run.finish_step(self.start[i])
            self.timings["reset_s"] += getattr(rec.impact, "reset_wall_s", 0.0)
            self.steps[i].append(rec)
            self.count[i] = len(self.steps[i])
            if end is not None:
                self._end(i, *end)
            elif self.count[i] == self.n_steps[i]:
                self._end(i, OK, "")
            else:
                self._start_step(i, rec.x_plus)
                self._write_row(batch, i)
                self.fresh[i] = False
        batch.set_models([x.m for x in self.runs])

    def _start_step(self, i: int, x_start: np.ndarray) -> None:
        """Row i starts its next step from the measured state x_start (stance_phase's start)."""
        run = self.runs[i]
        self.start[i] = run.start_step(int(self.count[i]), x_start)
        run.monitor.start(float(run.d.time))
        self.stance[i] = run.stance
        self.q_from[i], self.q_to[i] = run.swing_from, run.swing_to
        self.kk[i] = 0
        self.th1_min[i], self.th1_max[i] = math.inf, -math.inf
        self.energy[i], self.on_sole[i], self.off_since[i] = 0.0, True, math.nan

    def _write_row(self, batch: mjbatch.Batch, i: int) -> None:
        run = self.runs[i]
        mujoco.mj_getState(run.m, run.d, self._row, _STATE)
        batch.state[i] = self._row

    def _end(self, i: int, status: str, message: str) -> None:
        """Row i's run ends (its MjData's time is the single path's at that point)."""
        i = int(i)
        run = self.runs[i]
        run.d.time = float(self._b["time"][i])
        if status != OK and self.kk[i] < self.n_ctrl[i]:
            run._partial = (float(self.th1_min[i]), float(self.th1_max[i]))
        self.status[i], self.message[i] = status, message
        self.ended[i] = True


def vector_walker(scenarios: Sequence[Scenario]) -> BallWalkerVector:
    """The ball walker's lockstep hook (sim/batch.py's factory protocol)."""
    return BallWalkerVector(scenarios)
