"""The biped's validation table: named checks of the paper's predictions (F. Asano, "Stability
Analysis Method Independent of Numerical Integration for Limit Cycle Walking with Constraint on
Impact Posture", section V) against independent theory and against MuJoCo."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ballwalk_sim.analysis.biped_stability import (
    CHECK_TSETS,
    DEADBEAT_TSETS,
    passive_check,
    stability_row,
    zero_crossing,
)
from ballwalk_sim.analysis.checks import THEORY_VS_THEORY, Check, Rows
from ballwalk_sim.params.semicircular_biped import PARAMETERS, load, params_from_model
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory.semicircular_biped import BipedParams
from ballwalk_sim.theory.semicircular_biped_gait_summary import gait_summary

WALKER = "biped"

XI1 = Check(
    quantity="xi1 (impact map)",
    source="angular momentum about the new contact vs impulse equations (38)",
    tolerance=1e-10,
    tolerance_kind="abs",
    unit="-",
    kind=THEORY_VS_THEORY,
)
QBAR_LINEAR_INERTIA_VS_LTI = Check(
    quantity="Q-bar at T_set={tset:g}",
    source="analytic (33) with 1^T M0 1 vs LTI-plus-switching finite difference",
    tolerance=1e-6,
    tolerance_kind="abs",
    unit="-",
    kind=THEORY_VS_THEORY,
)
DEADBEAT = Check(
    quantity="deadbeat T_set (Q-bar = 0) vs the paper's analytic",
    source="{label}",
    tolerance_kind="abs",
    unit="s",
)
GAIT_RANGE_UPPER = Check(
    quantity="gait range upper T_set vs the paper's analytic",
    source="{label}",
    tolerance_kind="abs",
    unit="s",
)
FRICTION_TMIN = Check(
    quantity="friction-limited lower T_set (stance foot, MJCF friction)",
    source="nonlinear (36), friction {friction:g}",
    tolerance_kind="abs",
    unit="s",
)
SLIPS = Check(
    quantity="MuJoCo stance foot slips at T_set={tset:g} (1 = slip)",
    source="friction demand of the nonlinear model vs MJCF friction",
    tolerance=0.0,
    tolerance_kind="abs",
    unit="-",
)
IMPACT_RATIO = Check(
    quantity="impact ratio v+/v- (worst impact) at T_set={tset:g}",
    source="xi1 (38), hip locked",
    tolerance=0.002,
    unit="-",
)
VMINUS_NONLINEAR = Check(
    quantity="limit-cycle v- at T_set={tset:g}",
    source="nonlinear reference (MJCF geometry)",
    tolerance=0.002,
    unit="rad/s",
)
QBAR_NONLINEAR = Check(
    quantity="Q-bar (finite diff.) at T_set={tset:g}",
    source="nonlinear reference (MJCF geometry)",
    tolerance=0.003,
    tolerance_kind="abs",
    unit="-",
)
VMINUS_ANALYTIC = Check(
    quantity="limit-cycle v- at T_set={tset:g}", source="paper analytic (22)", unit="rad/s"
)
QBAR_ANALYTIC = Check(
    quantity="Q-bar at T_set={tset:g}",
    source="paper analytic (33)",
    tolerance_kind="abs",
    unit="-",
)
PASSIVE_STATE = Check(
    quantity="passive fixed point {name}",
    source="hybrid-ODE compass gait (same feet)",
    tolerance=0.01,
    unit="{unit}",
)
PASSIVE_PERIOD = Check(
    quantity="passive step period",
    source="hybrid-ODE compass gait (same feet)",
    tolerance=0.01,
    unit="s",
)
PASSIVE_EIGENVALUE = Check(
    quantity="passive eigenvalue |lambda_{i}|",
    source="hybrid-ODE compass gait, finite diff.",
    tolerance_kind="abs",
    unit="-",
)
VARIANTS = (
    ("analytic", "analytic, I' = 1^T M(alpha) 1"),
    ("analytic_linear_inertia", "analytic, 1^T M0 1"),
    ("linear", "LTI plus switching, finite diff."),
    ("nonlinear", "nonlinear (36), finite diff."),
)


@dataclass
class Validation:
    """The rows and the data behind them (tables for the figures and stability.json)."""

    rows: Rows
    params: BipedParams
    table: list[dict] = field(default_factory=list)
    extras: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    passive: dict = field(default_factory=dict)


def validation(quick: bool, run_scenario) -> Validation:
    """Every check on the nominal model (quick: a coarser T_set grid, no deadbeat MuJoCo
    runs); ``run_scenario`` is the walker's rollout (the slip check runs two)."""
    nominal = load()
    p = params_from_model(nominal.model)
    rows = Rows(WALKER)
    out = Validation(rows, p)
    rows.add(XI1, sb.xi1_angular_momentum(p), sb.xi1_impulse(p))
    grid = [0.3, 0.5, 0.7, 0.9, 1.05] if quick else [0.3 + 0.05 * i for i in range(17)]
    tsets = sorted(set(round(t, 6) for t in grid) | set(CHECK_TSETS))
    mj_tsets = set(CHECK_TSETS) | (set() if quick else set(DEADBEAT_TSETS))
    for t in tsets:
        r, e = stability_row(nominal, t, with_mujoco=any(abs(t - c) < 1e-9 for c in mj_tsets))
        out.table.append(r)
        out.extras.append(e)
    for r in out.table:
        if r["qbar_analytic_linear_inertia"] is not None and r["qbar_linear"] is not None:
            rows.add(
                QBAR_LINEAR_INERTIA_VS_LTI,
                r["qbar_analytic_linear_inertia"],
                r["qbar_linear"],
                tset=r["tset"],
            )
    mu = float(PARAMETERS["friction"].read(nominal.model))
    out.summary = summary = gait_summary(p, mu, numeric=True, tol=2e-3 if quick else 1e-4)
    ref_db = summary["analytic"]["deadbeat_tset"]
    ref_rng = summary["analytic"]["gait_range"]
    for key, label in VARIANTS:
        s = summary.get(key, {})
        rng = s.get("gait_range")
        rows.add(DEADBEAT, ref_db, s.get("deadbeat_tset"), label=label)
        rows.add(
            GAIT_RANGE_UPPER,
            None if ref_rng is None else ref_rng[1],
            None if rng is None else rng[1],
            label=label,
        )
    if not quick:
        rows.add(
            DEADBEAT,
            ref_db,
            zero_crossing(out.table, "qbar_mujoco"),
            label="MuJoCo, finite diff. (linear interpolation on the T_set grid)",
        )
    tmin_mu = summary["nonlinear"].get("friction_limited_tmin")
    rows.add(FRICTION_TMIN, None, tmin_mu, friction=summary["nonlinear"].get("friction"))
    if tmin_mu is not None:
        for dt_, expect in ((-0.03, 1.0), (0.03, 0.0)):
            t = round(tmin_mu + dt_, 3)
            res = run_scenario(Scenario(walker=WALKER, steps=2, options={"tset": t}))
            rows.add(SLIPS, expect, 1.0 if res.status == "slip" else 0.0, tset=t)
    for r, e in zip(out.table, out.extras):
        t = r["tset"]
        if not any(abs(t - c) < 1e-9 for c in CHECK_TSETS):
            continue
        ratios = e.get("ratios_mujoco") or []
        worst = max(ratios, key=lambda x: abs(x - r["rbar"])) if ratios else None
        rows.add(IMPACT_RATIO, r["rbar"], worst, tset=t)
        rows.add(VMINUS_NONLINEAR, r["vminus_eq_nonlinear"], r["vminus_eq_mujoco"], tset=t)
        rows.add(QBAR_NONLINEAR, r["qbar_nonlinear"], r["qbar_mujoco"], tset=t)
        rows.add(VMINUS_ANALYTIC, r["vminus_eq_analytic"], r["vminus_eq_mujoco"], tset=t)
        rows.add(QBAR_ANALYTIC, r["qbar_analytic"], r["qbar_mujoco"], tset=t)
    out.passive = pas = passive_check(
        settle_steps=6 if quick else 10, timestep=None if quick else 5e-5
    )
    mz = pas["mujoco_z"] or [None, None, None]
    for i, name in enumerate(("phi+", "stance rate+", "swing rate+")):
        unit = "rad" if i == 0 else "rad/s"
        rows.add(PASSIVE_STATE, pas["model_z"][i], mz[i], name=name, unit=unit)
    rows.add(PASSIVE_PERIOD, pas["model_period"], pas["mujoco_period"])
    me, ce = pas["model_eigenvalues"], pas["mujoco_eigenvalues"]
    for i in range(3):
        rows.add(
            PASSIVE_EIGENVALUE,
            math.hypot(*me[i]),
            None if ce is None else math.hypot(*ce[i]),
            i=i + 1,
        )
    return out
