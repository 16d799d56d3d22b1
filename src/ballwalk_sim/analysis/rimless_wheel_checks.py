"""The rimless wheel's validation table: named checks of the paper's predictions (F. Asano,
"Stability Analysis Method Independent of Numerical Integration for Limit Cycle Walking with
Constraint on Impact Posture", sections II-IV) against independent theory and against MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from scipy.optimize import brentq

from ballwalk_sim.analysis.checks import THEORY_VS_THEORY, Check, Rows
from ballwalk_sim.analysis.rimless_wheel_stability import (
    CHECK_TSETS,
    PASSIVE_SLOPE,
    mujoco_deadbeat,
    passive_check,
    stability_row,
)
from ballwalk_sim.params.rimless_wheel import PARAMETERS, load, wheel_params
from ballwalk_sim.theory import rimless_wheel as rw
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref
from ballwalk_sim.theory.rimless_wheel import WheelParams, deadbeat_tset

WALKER = "rimless-wheel"

# theory against independent theory
C1 = Check(
    quantity="C1 at T_set={tset:g}",
    source="quadrature vs exponential",
    tolerance=1e-9,
    unit="J s/rad",
    kind=THEORY_VS_THEORY,
)
C0 = Check(
    quantity="C0 at T_set={tset:g}",
    source="quadrature vs exponential",
    tolerance=1e-9,
    unit="J",
    kind=THEORY_VS_THEORY,
)
QBAR_ANALYTIC_VS_LINEAR = Check(
    quantity="Q-bar at T_set={tset:g}",
    source="analytic (33) vs linear model finite difference",
    tolerance=1e-6,
    tolerance_kind="abs",
    unit="-",
    kind=THEORY_VS_THEORY,
)
DEADBEAT_NONLINEAR = Check(
    quantity="deadbeat T_set (Q-bar = 0)",
    source="analytic (33) vs nonlinear reference (MJCF geometry)",
    tolerance_kind="abs",
    unit="s",
)
# MuJoCo against the predictions
DEADBEAT_MUJOCO = Check(
    quantity="deadbeat T_set (Q-bar = 0)",
    source="analytic (33) vs MuJoCo (linear interpolation of its finite-difference Q-bar)",
    tolerance_kind="abs",
    unit="s",
)
IMPACT_RATIO = Check(
    quantity="impact ratio v+/v- (worst impact) at T_set={tset:g}",
    source="nonlinear R-bar (MJCF geometry)",
    tolerance=0.002,
    unit="-",
)
VMINUS_NONLINEAR = Check(
    quantity="limit-cycle v- at T_set={tset:g}",
    source="nonlinear reference (MJCF geometry)",
    tolerance=0.001,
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
    quantity="limit-cycle v- at T_set={tset:g}",
    source="paper analytic (22), point feet",
    unit="rad/s",
)
QBAR_ANALYTIC = Check(
    quantity="Q-bar at T_set={tset:g}",
    source="paper analytic (33), point feet",
    tolerance_kind="abs",
    unit="-",
)
VMINUS_POINT_FOOT = Check(
    quantity="limit-cycle v- at T_set={tset:g}",
    source="paper nonlinear model (1), point feet",
    unit="rad/s",
)
QBAR_POINT_FOOT = Check(
    quantity="Q-bar at T_set={tset:g}",
    source="paper nonlinear model (1), point feet, finite diff.",
    tolerance_kind="abs",
    unit="-",
)
PASSIVE_VMINUS = Check(
    quantity="passive v- on slope {slope:g} rad",
    source="closed-form passive rimless wheel (hub inertia, MJCF feet)",
    tolerance=0.01,
    unit="rad/s",
)
PASSIVE_VMINUS_POINT_FOOT = Check(
    quantity="passive v- on slope {slope:g} rad",
    source="closed-form passive wheel, point feet",
    unit="rad/s",
)


@dataclass
class Validation:
    """The rows and the data behind them (tables for the figures and stability.json)."""

    rows: Rows
    params: WheelParams
    table: list[dict] = field(default_factory=list)
    extras: list[dict] = field(default_factory=list)
    deadbeat_tset_analytic: float | None = None
    deadbeat_tset_mujoco: float | None = None
    passive: dict = field(default_factory=dict)
    contact_demand: dict[float, tuple[float, float]] = field(default_factory=dict)
    friction: float = 0.0


def _is_check_tset(t: float, tsets) -> bool:
    return any(abs(t - m) < 1e-9 for m in tsets)


def validation(quick: bool = False) -> Validation:
    """Every check on the nominal model (quick: a coarser T_set grid)."""
    nominal = load()
    p = wheel_params(nominal)
    pp = p.point_foot()
    rows = Rows(WALKER)
    out = Validation(rows, p)
    for t in (0.4, 0.7, 1.0):
        c = rw.stance_coefficients(pp, t)
        q1, q0 = rw_ref.coefficients_by_quadrature(pp, t)
        rows.add(C1, c.C1, q1, tset=t)
        rows.add(C0, c.C0, q0, tset=t)
    grid = [0.5, 0.7, 1.0] if quick else [round(0.35 + 0.05 * i, 10) for i in range(15)]
    # full: MuJoCo also around the deadbeat T_set, to locate its own zero of Q-bar
    mj_grid = set(CHECK_TSETS) if quick else {0.5, 0.6, 0.7, 0.75, 0.76, 0.77, 0.8, 0.9, 1.0}
    grid = sorted(set(grid) | mj_grid)
    for t in sorted(set(grid) | set(CHECK_TSETS)):
        r, e = stability_row(nominal, t, with_mujoco=_is_check_tset(t, mj_grid))
        out.table.append(r)
        out.extras.append(e)
    for r in out.table:
        if r["valid"] and r["qbar_linear"] is not None:
            rows.add(QBAR_ANALYTIC_VS_LINEAR, r["qbar_analytic"], r["qbar_linear"], tset=r["tset"])
    try:
        tdb = deadbeat_tset(p)

        def qnl(t: float) -> float:
            return float(rw_ref.numeric(p, t, linear=False).qbar_fd)

        rows.add(DEADBEAT_NONLINEAR, tdb, brentq(qnl, tdb - 0.05, tdb + 0.05, xtol=1e-6))
    except (ValueError, TypeError):
        tdb = None
    tdb_mj = mujoco_deadbeat(out.table)
    if tdb is not None and tdb_mj is not None:
        rows.add(DEADBEAT_MUJOCO, tdb, tdb_mj)
    out.deadbeat_tset_analytic, out.deadbeat_tset_mujoco = tdb, tdb_mj
    # MuJoCo against the nonlinear reference of the same geometry (and the paper's analytic)
    for r, e in zip(out.table, out.extras):
        t = r["tset"]
        if not _is_check_tset(t, CHECK_TSETS):
            continue
        ratios = e.get("ratios_mujoco") or []
        rb = e["rbar_nonlinear"]
        worst = max(ratios, key=lambda x: abs(x - rb)) if ratios else None
        rows.add(IMPACT_RATIO, rb, worst, tset=t)
        rows.add(VMINUS_NONLINEAR, r["vminus_eq_nonlinear"], r["vminus_eq_mujoco"], tset=t)
        rows.add(QBAR_NONLINEAR, r["qbar_nonlinear"], r["qbar_mujoco"], tset=t)
        rows.add(VMINUS_ANALYTIC, r["vminus_eq_analytic"], r["vminus_eq_mujoco"], tset=t)
        rows.add(QBAR_ANALYTIC, r["qbar_analytic"], r["qbar_mujoco"], tset=t)
        pf = rw_ref.numeric(pp, t, linear=False)
        rows.add(VMINUS_POINT_FOOT, pf.vminus_eq, r["vminus_eq_mujoco"], tset=t)
        rows.add(QBAR_POINT_FOOT, pf.qbar_fd, r["qbar_mujoco"], tset=t)
    out.passive = pas = passive_check(16)
    rows.add(PASSIVE_VMINUS, pas["closed_form"], pas["mujoco"], slope=PASSIVE_SLOPE)
    rows.add(
        PASSIVE_VMINUS_POINT_FOOT, pas["closed_form_point_foot"], pas["mujoco"], slope=PASSIVE_SLOPE
    )
    # limits outside the paper's model: friction demand and lift-off (nonlinear reference)
    out.friction = PARAMETERS["friction"].read(nominal.model)
    for t in (0.3, 0.35, 0.4, 0.5, 0.7, 1.0):
        ref = rw_ref.numeric(p, t, linear=False)
        if ref.valid:
            out.contact_demand[t] = rw_ref.contact_demand(p, t, ref.vplus_eq)
    return out
