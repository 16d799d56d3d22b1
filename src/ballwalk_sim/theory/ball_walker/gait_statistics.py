"""Statistics of a set of gait optima (``gait.Optimum``): fractions below cost thresholds, distinct
minima, and the rank correlation of |theta0 + theta1| with the step energy."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.stats import spearmanr

if TYPE_CHECKING:  # the optimum's type only: gait imports this module
    from ballwalk_sim.theory.ball_walker.gait import Optimum


def distinct_minima(optima: list[Optimum], tol: float = 1e-4) -> int:
    """Number of distinct x0 among optima (greedy clustering, max-norm distance tol)."""
    centres: list[np.ndarray] = []
    for o in optima:
        if not any(np.max(np.abs(o.x0 - c)) < tol for c in centres):
            centres.append(o.x0)
    return len(centres)


def plan_statistics(optima: list[Optimum]) -> dict[str, Any]:
    """Fractions below thresholds, distinct minima, rank correlation |theta0+theta1| ~ energy."""
    costs = np.array([o.cost if o.feasible else np.inf for o in optima])
    exact = [o for o in optima if o.exact]
    n = max(len(optima), 1)
    out: dict[str, Any] = {
        "starts": len(optima),
        "fraction_below_1e-8": float(np.sum(costs < 1e-8) / n),
        "fraction_below_1e-10": float(np.sum(costs < 1e-10) / n),
        "fraction_below_1e-12": float(np.sum(costs < 1e-12) / n),
        "distinct_minima": distinct_minima(optima),
        "distinct_exact": distinct_minima(exact),
        "spearman_abs_theta01_energy": None,
    }
    if len(exact) >= 3:
        a = np.abs([o.x0[0] + o.x0[1] for o in exact])
        e = np.array([o.energy for o in exact])
        out["spearman_abs_theta01_energy"] = float(spearmanr(a, e).statistic)
    if exact:
        qmax = np.max([np.max(np.abs(o.qc_minus)) for o in exact])
        out["max_abs_qc_minus_exact"] = float(qmax)
    return out
