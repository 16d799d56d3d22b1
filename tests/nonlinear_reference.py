"""Reference for the ball walker's compiled nonlinear step: the same zero-order-hold LQR step
integrated by DOP853 (scipy) on ``dynamics.nonlinear_rhs``."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ballwalk_sim.theory.ball_walker.dynamics import nonlinear_rhs


def adaptive_step(p, K, x0, T=0.5, period=1e-3, rtol=1e-11, atol=1e-13):
    """x(T) from x0 under u = -K x held for each control period (rad, m, s)."""
    x = np.array(x0, float)
    for _ in range(round(T / period)):
        u = -K @ x
        x = solve_ivp(
            lambda t, y, u=u: nonlinear_rhs(p, y, u),
            (0.0, period),
            x,
            method="DOP853",
            rtol=rtol,
            atol=atol,
        ).y[:, -1]
    return x
