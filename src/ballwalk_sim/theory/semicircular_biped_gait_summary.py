"""Gait range, deadbeat T_set and friction limit of every biped model variant (F. Asano,
"Stability Analysis Method Independent of Numerical Integration for Limit Cycle Walking with
Constraint on Impact Posture", section V: analytic (33) with either inertia, the LTI model
plus switching rule (40) and the nonlinear model (36))."""

from __future__ import annotations

import math

from scipy.optimize import brentq

from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory import semicircular_biped_energy as sb_energy
from ballwalk_sim.theory import semicircular_biped_reference as ref


def gait_summary(p: sb.BipedParams, mu: float, numeric: bool = True, tol: float = 1e-3) -> dict:
    """Gait range [T_min, T_max] and deadbeat T_set (Q-bar = 0) of every model variant (s).

    Analytic variants: grid plus bisection on the integration-free existence check and brentq
    on (33). Numeric variants (LTI plus switching, nonlinear): brentq on the finite-difference
    Q-bar near the analytic deadbeat and bisection of the upper gait edge (the lower edge of
    the models themselves is below 0.1 s: reported as the search bound). Outside the paper's
    models: the nonlinear model's friction-limited lower edge for the MJCF's friction ``mu``.
    """

    out: dict = {}
    for variant in ("paper", "linear"):
        key = "analytic" if variant == "paper" else "analytic_linear_inertia"
        out[key] = {
            "gait_range": sb_energy.gait_range(p, variant, lo=0.1, hi=2.0, n=39, xtol=tol * 1e-2),
            "deadbeat_tset": sb_energy.deadbeat_tset(p, variant, lo=0.1, hi=2.0, n=39),
        }
    if not numeric:
        return out
    tdb = out["analytic"]["deadbeat_tset"] or 1.0
    hi0 = (out["analytic"]["gait_range"] or (0.1, 1.2))[1]
    for model, key in (("linear", "linear"), ("nonlinear", "nonlinear")):

        def q(t: float, model=model) -> float:
            r = ref.reference(p, t, model)
            return r.qbar_fd if r.valid else math.nan

        try:
            db = float(brentq(q, tdb - 0.05, tdb + 0.05, xtol=tol))
        except ValueError:
            db = None
        lo_t, hi_t = hi0 - 0.1, hi0 + 0.1
        if ref.reference(p, lo_t, model).valid and not ref.reference(p, hi_t, model).valid:
            while hi_t - lo_t > tol:
                mid = 0.5 * (lo_t + hi_t)
                if ref.reference(p, mid, model).valid:
                    lo_t = mid
                else:
                    hi_t = mid
            rng = (0.1, 0.5 * (lo_t + hi_t))
        else:
            rng = None
        out[key] = {"gait_range": rng, "deadbeat_tset": db}
    out["nonlinear"]["friction_limited_tmin"] = friction_limited_tmin(p, mu, tol=max(tol, 2e-3))
    out["nonlinear"]["friction"] = mu
    return out


def friction_demand(p: sb.BipedParams, tset: float) -> float | None:
    """Largest |F_t| / F_n on the stance foot along the nonlinear model's limit cycle."""

    r = ref.reference(p, tset, "nonlinear")
    if not r.valid:
        return None
    d = ref.contact_demand(p, tset, r.xi1 * r.vminus_eq)
    return d.max_friction_ratio if d.min_normal > 0 else math.inf


def friction_limited_tmin(
    p: sb.BipedParams, mu: float, lo: float = 0.1, hi: float = 0.5, tol: float = 1e-3
) -> float | None:
    """Smallest T_set whose nonlinear limit cycle needs at most friction ``mu`` (and keeps the
    stance foot loaded): below it MuJoCo's foot slips (bisection; None if not bracketed)."""

    def ok(t: float) -> bool:
        d = friction_demand(p, t)
        return d is not None and d <= mu

    if ok(lo) or not ok(hi):
        return None
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)
