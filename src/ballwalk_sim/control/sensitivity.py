"""The exact sensitivity of MuJoCo's constrained acceleration to a generalized force.

MuJoCo's Newton solver finds qacc minimizing the Gauss cost plus the constraint cost s(J qacc -
aref). At its solution every constraint row sits in one zone: quadratic (cost D/2 jar^2, an
elliptic contact in its bottom zone), linear (friction loss, zero curvature), satisfied (no
cost) or, for an elliptic contact, the cone's middle zone. While the rows keep their zones the
solution is affine in the applied force f along b, (M + J_q' D_q J_q) qacc = qfrc_smooth + b f
+ J_q' D_q aref over the quadratic rows q, so d qacc / d f = H^-1 b with H = M + J_q' D_q J_q:
the slope that the computed-torque controllers get from a second forward probe. The cone's
middle zone has a curvature of its own that MuJoCo 4.1 keeps inside its solver, so a state
with such a row has no answer here (the probe is then the way).

Used by bench/bench_biped.py and bench/bench_probes.py (the probe against this, timed) and by
tests/test_biped_mujoco.py (the two agree over a gait).
"""

from __future__ import annotations

import mujoco
import numpy as np

QUADRATIC = int(mujoco.mjtConstraintState.mjCNSTRSTATE_QUADRATIC)
CONE = int(mujoco.mjtConstraintState.mjCNSTRSTATE_CONE)


class NewtonSensitivity:
    """H^-1 b for one model (buffers preallocated; MuJoCo's dense kernels)."""

    def __init__(self, model: mujoco.MjModel, b: np.ndarray) -> None:
        """``b``: the generalized force of a unit control (nv), e.g. a motor's moment arm."""
        nv = model.nv
        self.b = np.array(b, dtype=float)
        self.H, self.JDJ, self.x = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros(nv)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray | None:
        """d qacc / d f (nv) at the solver state in ``data`` (after a forward call that ran the
        constraint solver); None when a row is in an elliptic cone's middle zone. The returned
        array is reused by the next call."""
        nefc = data.nefc
        if data.efc_J.size != nefc * model.nv:
            raise ValueError("NewtonSensitivity needs the dense constraint Jacobian (nv < 60)")
        state = data.efc_state.tolist()
        if CONE in state:
            return None
        H = self.H
        mujoco.mj_fullM(model, data, H)
        n_quadratic = state.count(QUADRATIC)
        if n_quadratic:
            J = data.efc_J.reshape(nefc, model.nv)
            D = data.efc_D
            if n_quadratic < nefc:
                rows = [i for i, s in enumerate(state) if s == QUADRATIC]
                J, D = np.ascontiguousarray(J[rows]), np.ascontiguousarray(D[rows])
            mujoco.mju_sqrMatTD(self.JDJ, J, D)
            H += self.JDJ
        mujoco.mju_cholFactor(H, 0.0)
        mujoco.mju_cholSolve(self.x, H, self.b)
        return self.x
