"""The semicircular-foot biped (Asano, seed 002, section V) plugged into the spine.

Parameters (``--param NAME=VALUE``, SI units), all read back from the compiled MJCF:
leg_mass (kg), hip_mass (kg), a (m, leg CoM above the foot end), b (m, below the hip),
foot_radius (m), alpha (rad, impact posture), slope (rad, downhill towards +x), leg_inertia
(kg m^2), friction (-), timestep (s), solref_timeconst (s).

Sources compared (``stability biped``): analytic (22)/(33) with the paper's I' = 1^T M(alpha) 1
and with the linear inertia 1^T M0 1; the "LTI plus switching rule" numeric model (40) with
xi1; the nonlinear model (36) under exact output following; MuJoCo. Numeric Q-bar: the
derivative of each model's own stance map v+ -> v-_next at its own fixed point.
"""

from __future__ import annotations

import functools
import itertools
import math
from pathlib import Path

import numpy as np

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.plant import Plant, load_plant
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.walkers.semicircular_biped_params import PARAMETERS, params_from_model

NAME = "biped"
MODEL = "semicircular_biped.xml"
TRACK_BODY = "leg1"  # its frame is the hip
# Scenario options, init_perturbation names (checked by ballwalk_sim.scenario_check)
OPTIONS: dict[str, type] = {"tset": float, "passive": bool, "model": str}
INIT_PERTURBATION = ("dv_plus",)

CHECK_TSETS = (0.5, 0.7, 0.9)
DEADBEAT_TSETS = (1.0, 1.05, 1.1)  # MuJoCo Q-bar here in the full validation (deadbeat)
PASSIVE_SLOPE = 0.0524  # rad (3 degrees)
PASSIVE_FOOT_RADIUS = 0.005  # m: point-like feet; the hybrid model includes this radius
PASSIVE_GUESS = (0.27, 1.09, 0.38)  # (phi, stance rate, swing rate) near the 3-degree gait

ROW_KEYS = (
    "tset",
    "valid",
    "rbar",
    "vminus_eq_analytic",
    "qbar_analytic",
    "qbar_analytic_linear_inertia",
    "vminus_eq_linear",
    "qbar_linear",
    "vminus_eq_nonlinear",
    "qbar_nonlinear",
    "vminus_eq_mujoco",
    "qbar_mujoco",
    "rbar_mujoco",
)

__all__ = [
    "MODEL",
    "NAME",
    "PARAMETERS",
    "TRACK_BODY",
    "make_plant",
    "register_cli",
    "run_scenario",
    "validate",
]


def load(overrides: dict[str, float] | None = None, model: str | None = None) -> Plant:
    """Load the (possibly perturbed) plant and check the impact posture is reachable."""
    plant = load_plant(model or MODEL, PARAMETERS, overrides)
    params_from_model(plant.model).check()
    return plant


def make_plant(scenario: Scenario) -> Plant:
    """The plant a scenario runs on (plant-only overrides applied)."""
    return load(scenario.params, scenario.options.get("model"))


# --- building runs ------------------------------------------------------------------------


def build_sim(plant: Plant, spec, alpha: float, passive: bool = False, **kw):
    """A BipedSim on ``plant``; the controller uses the nominal ``alpha`` (rad)."""
    from ballwalk_sim.control.semicircular_biped import BipedOutputFollowing
    from ballwalk_sim.sim.semicircular_biped import BipedSim

    ctrl = BipedOutputFollowing(spec, alpha)
    return BipedSim(plant.model, params_from_model(plant.model), ctrl, passive=passive, **kw)


@functools.lru_cache(maxsize=64)
def start_vminus(p, tset: float) -> float:
    """Pre-impact speed to start from (rad/s): the nonlinear reference's own fixed point
    (cached per process: a sweep's cases share a few T_set values; ~0.3 s each).

    Raises NoGaitError (one line, with the reason) when the analytic model or the nonlinear
    reference has no gait at this T_set.
    """
    from ballwalk_sim.theory import semicircular_biped as sb
    from ballwalk_sim.theory import semicircular_biped_reference as ref

    a = sb.predict(p, tset, "paper")
    if not a.valid:
        raise NoGaitError(f"no biped gait at T_set = {tset:g} s: {a.reason}")
    nl = ref.reference(p, tset, "nonlinear", v_guess=a.vminus_eq)
    if not nl.valid:
        raise NoGaitError(f"no biped gait at T_set = {tset:g} s (nonlinear model): {nl.reason}")
    return float(nl.vminus_eq)


def passive_start(p) -> np.ndarray:
    """Post-impact section state (phi, rates) of the hybrid compass-gait model's fixed point."""
    from ballwalk_sim.analysis.step_map import StepMapError
    from ballwalk_sim.theory import compass_gait as cg

    if not p.slope > 0:
        raise NoGaitError(
            f"passive walking needs a downhill slope (--param slope=...), got {p.slope:g}"
        )
    try:
        return cg.fixed_point(p, np.array(PASSIVE_GUESS), settle=4).z
    except StepMapError as exc:
        raise NoGaitError(f"no passive gait on slope {p.slope:g} rad: {exc}") from None


def controller_spec(scenario: Scenario):
    """The controller spec of a scenario (file, dotted overrides, options tset and passive)."""
    from ballwalk_sim.control.semicircular_biped import load_controller_spec

    overrides = dict(scenario.controller_overrides)
    if scenario.options.get("tset") is not None:
        overrides["tset"] = float(scenario.options["tset"])
    if scenario.options.get("passive"):
        overrides["passive"] = True
    return load_controller_spec(scenario.controller, overrides)


def run_scenario(scenario: Scenario, record_trace: bool = False):
    """Run a rollout; options: tset (s), passive (bool), model (path)."""
    from ballwalk_sim.sim.result import NO_GAIT, RolloutResult, TraceRecorder

    opts = scenario.options
    passive = bool(opts.get("passive", False))
    spec = controller_spec(scenario)
    nominal = load(None, opts.get("model"))
    plant = load(scenario.params, opts.get("model")) if scenario.params else nominal
    p_nom = params_from_model(nominal.model)
    p_true = params_from_model(plant.model)
    try:
        if passive:
            z0 = passive_start(p_true)
        else:
            v0 = start_vminus(p_nom, spec.tset)
    except NoGaitError as exc:
        return RolloutResult(NAME, NO_GAIT, str(exc))
    trace = TraceRecorder() if record_trace else None
    sim = build_sim(
        plant,
        spec,
        p_nom.alpha,
        passive,
        noise_sigma=scenario.noise_sigma,
        seed=scenario.seed,
        push=scenario.push,
        recorder=trace,
    )
    dv = float(scenario.init_perturbation.get("dv_plus", 0.0))
    if passive:
        sim.start(z0[1] + dv, theta=(-z0[0], z0[0]), swing_rate=z0[2])
    else:
        from ballwalk_sim.theory.semicircular_biped import xi1_impulse

        sim.start(xi1_impulse(p_true) * v0 + dv)
    recs = sim.run(scenario.steps)
    half = recs[len(recs) // 2 :]
    summary = {
        "period": float(np.mean([r.step_time for r in half])) if half else None,
        "tset": None if passive else spec.tset,
        "passive": passive,
        "impacts": len(recs),
        "physics_steps": sim.k,
    }
    if half:
        summary["vminus_limit"] = float(np.mean([r.vminus for r in half[-4:]]))
        summary["ratio_mean"] = float(np.mean([r.ratio for r in half]))
    res = RolloutResult(
        NAME,
        sim.status,
        sim.message,
        [r.to_json(p_true.slope) for r in recs],
        summary,
        trace.trace() if trace else None,
    )
    res.records = recs  # type: ignore[attr-defined]  # full per-step records for callers
    return res


# --- stability table ------------------------------------------------------------------------


def stability_row(
    nominal: Plant,
    tset: float,
    with_mujoco: bool = False,
    plant: Plant | None = None,
    controller: str | None = None,
    settle: int = 6,
) -> tuple[dict, dict]:
    """One row (keys ROW_KEYS) and the extras behind it (reasons, (34)-(35), periods)."""
    from ballwalk_sim.control.semicircular_biped import load_controller_spec
    from ballwalk_sim.sim.semicircular_biped import mujoco_stability
    from ballwalk_sim.theory import semicircular_biped as sb
    from ballwalk_sim.theory import semicircular_biped_reference as ref

    p = params_from_model(nominal.model)
    a = sb.predict(p, tset, "paper")
    al = sb.predict(p, tset, "linear")
    lin = ref.reference(p, tset, "linear", v_guess=al.vminus_eq)
    nl = ref.reference(p, tset, "nonlinear", v_guess=a.vminus_eq)
    row = dict.fromkeys(ROW_KEYS)
    row.update(tset=tset, valid=a.valid, rbar=a.rbar)
    if a.valid:
        row.update(vminus_eq_analytic=a.vminus_eq, qbar_analytic=a.qbar)
    if al.valid:
        row.update(qbar_analytic_linear_inertia=al.qbar)
    if lin.valid:
        row.update(vminus_eq_linear=lin.vminus_eq, qbar_linear=lin.qbar_fd)
    if nl.valid:
        row.update(vminus_eq_nonlinear=nl.vminus_eq, qbar_nonlinear=nl.qbar_fd)
    extra: dict = {
        "reason": a.reason,
        "reason_linear_inertia": al.reason,
        "reason_linear": lin.reason,
        "reason_nonlinear": nl.reason,
        "vminus_eq_analytic_linear_inertia": al.vminus_eq if al.valid else None,
        "qbar_analytic_raw": a.qbar,
        "qbar34_linear": lin.qbar_paper,
        "qbar34_nonlinear": nl.qbar_paper,
        "period_nonlinear": nl.period,
        "period_linear": lin.period,
    }
    if with_mujoco and nl.valid:
        spec = load_controller_spec(controller, {"tset": float(tset)})
        sim = build_sim(plant or nominal, spec, p.alpha)
        ms = mujoco_stability(sim, nl.vminus_eq, sb.xi1_impulse(p), settle=settle)
        ratios = [r.ratio for r in ms.records]
        extra.update(
            mujoco_status=ms.status,
            mujoco_message=ms.message,
            ratios_mujoco=ratios,
            period_mujoco=ms.period,
            qbar34_mujoco=ms.qbar_paper,
        )
        if ms.status == "ok":
            row.update(vminus_eq_mujoco=ms.vminus_eq, qbar_mujoco=ms.qbar_fd, rbar_mujoco=ms.rbar)
    return row, extra


def stability_table(
    tsets: list[float],
    with_mujoco: bool = False,
    overrides: dict[str, float] | None = None,
    model: str | None = None,
    controller: str | None = None,
    show_progress: bool = True,
):
    """Rows and extras over a T_set grid (plant overrides only reach the MuJoCo plant)."""
    from ballwalk_sim.analysis.step_map import tset_grid

    return tset_grid(
        load, stability_row, tsets, with_mujoco, overrides, model, controller, show_progress
    )


def gait_summary(p, numeric: bool = True, tol: float = 1e-3, mu: float | None = None) -> dict:
    """Gait range [T_min, T_max] and deadbeat T_set (Q-bar = 0) of every model variant (s).

    Analytic variants: grid plus bisection on the integration-free existence check and brentq
    on (33). Numeric variants (LTI plus switching, nonlinear): brentq on the finite-difference
    Q-bar near the analytic deadbeat and bisection of the upper gait edge (the lower edge of
    the models themselves is below 0.1 s: reported as the search bound). Outside the paper's
    models: the nonlinear model's friction-limited lower edge for the MJCF's friction ``mu``.
    """
    from scipy.optimize import brentq

    from ballwalk_sim.theory import semicircular_biped as sb
    from ballwalk_sim.theory import semicircular_biped_reference as ref

    out: dict = {}
    for variant in ("paper", "linear"):
        key = "analytic" if variant == "paper" else "analytic_linear_inertia"
        out[key] = {
            "gait_range": sb.gait_range(p, variant, lo=0.1, hi=2.0, n=39, xtol=tol * 1e-2),
            "deadbeat_tset": sb.deadbeat_tset(p, variant, lo=0.1, hi=2.0, n=39),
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
    mu = float(PARAMETERS["friction"].read(load().model)) if mu is None else mu
    out["nonlinear"]["friction_limited_tmin"] = friction_limited_tmin(p, mu, tol=max(tol, 2e-3))
    out["nonlinear"]["friction"] = mu
    return out


def friction_demand(p, tset: float) -> float | None:
    """Largest |F_t| / F_n on the stance foot along the nonlinear model's limit cycle."""
    from ballwalk_sim.theory import semicircular_biped_reference as ref

    r = ref.reference(p, tset, "nonlinear")
    if not r.valid:
        return None
    d = ref.contact_demand(p, tset, r.xi1 * r.vminus_eq)
    return d.max_friction_ratio if d.min_normal > 0 else math.inf


def friction_limited_tmin(
    p, mu: float, lo: float = 0.1, hi: float = 0.5, tol: float = 1e-3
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


# --- passive compass gait -------------------------------------------------------------------


def passive_check(
    settle: int = 8,
    timestep: float | None = None,
    slope: float = PASSIVE_SLOPE,
    foot_radius: float = PASSIVE_FOOT_RADIUS,
) -> dict:
    """MuJoCo passive walking (u = 0, point-like feet) vs the hybrid-ODE compass gait."""
    from ballwalk_sim.control.semicircular_biped import load_controller_spec
    from ballwalk_sim.sim.semicircular_biped import mujoco_passive
    from ballwalk_sim.theory import compass_gait as cg

    over = {"slope": slope, "foot_radius": foot_radius}
    if timestep is not None:  # contact time constant 2 timesteps (shared/spec/asano.md)
        over["timestep"] = timestep
        over["solref_timeconst"] = 2 * timestep
    plant = load(over)  # the slope and feet are the experiment, not a model error
    p = params_from_model(plant.model)
    gait = cg.fixed_point(p, np.array(PASSIVE_GUESS), settle=4)
    sim = build_sim(plant, load_controller_spec(None, {"passive": True}), p.alpha, passive=True)
    mj = mujoco_passive(sim, gait.z, settle=settle, eps=(0.01, 0.02, 0.02))
    return {
        "slope": slope,
        "foot_radius": foot_radius,
        "timestep": float(plant.model.opt.timestep),
        "model_z": gait.z.tolist(),
        "model_period": gait.period,
        "model_eigenvalues": _eigs_json(gait.eigenvalues),
        "status": mj.status,
        "message": mj.message,
        "mujoco_z": None if mj.z is None else mj.z.tolist(),
        "mujoco_period": mj.period,
        "mujoco_eigenvalues": None if mj.eigenvalues is None else _eigs_json(mj.eigenvalues),
        "mujoco_jacobian": None if mj.jacobian is None else mj.jacobian.tolist(),
        "mujoco_sections": [r.section.tolist() for r in mj.records],
    }


# --- CLI --------------------------------------------------------------------------------------


def _stability_cli(args) -> int:
    from ballwalk_sim.cli_common import print_json, print_stability_table, stability_rows
    from ballwalk_sim.jsonio import write_json_atomic

    rows, extras = stability_rows(args, stability_table, "biped gait")
    if args.out is not None:
        from ballwalk_sim.plots.biped import plot_fig7, plot_fig8

        p = params_from_model(load(None, args.model).model)
        args.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.out / "stability.json", {"rows": rows, "extras": extras})
        plot_fig8(rows, extras, args.out / "fig8_qbar_vs_tset.png")
        plot_fig7(p, 0.7, args.out / "fig7_energy.png")
    if args.json:
        print_json({"rows": rows})
        return 0
    headers = ["tset", "valid", "R", "v-_ana", "Q_ana", "Q_ana_lin", "v-_lin", "Q_lin"]
    headers += ["v-_nl", "Q_nl", "v-_mj", "Q_mj", "R_mj"]
    print_stability_table(rows, extras, headers, list(ROW_KEYS))
    return 0


def _rollout_cli(args) -> int:
    from ballwalk_sim.cli_common import finish_rollout, tset_rollout_scenario
    from ballwalk_sim.sim.result import NO_GAIT

    scenario = tset_rollout_scenario(NAME, args)
    result = run_scenario(scenario, record_trace=args.out is not None or args.video is not None)
    if result.status == NO_GAIT:
        raise NoGaitError(result.message)
    s = result.summary
    lines = [
        f"status: {result.status}" + (f" ({result.message})" if result.message else ""),
        f"T_set {s.get('tset')} s, passive {s.get('passive')}, impacts {s.get('impacts', 0)}",
    ]
    if s.get("period") is not None:
        lines.append(
            f"mean step period (last half) {s['period']:.6g} s, limit-cycle v- "
            f"{s['vminus_limit']:.6g} rad/s, mean v+/v- {s['ratio_mean']:.6g}"
        )
    return finish_rollout(args, scenario, result, "\n".join(lines))


def register_cli(commands) -> None:
    """`ballwalk stability biped` and `ballwalk rollout biped`."""
    from ballwalk_sim.cli_common import add_stability_parser, add_tset_rollout_parser

    add_stability_parser(
        commands,
        NAME,
        "biped Q-bar and equilibrium speed vs T_set: analytic, LTI, nonlinear, MuJoCo",
        "0.3:1.1:17",
        "also measure in MuJoCo (~2 s each)",
        "write JSON and Fig. 7/8 PNGs here",
        _stability_cli,
    )
    add_tset_rollout_parser(
        commands,
        NAME,
        "simulate the semicircular-foot biped",
        20,
        "u = 0, passive walking (needs --param slope=...; e.g. foot_radius=0.005)",
        _rollout_cli,
    )


# --- validation ---------------------------------------------------------------------------------


def validate(out_dir, quick: bool = False):
    """This walker's section of `ballwalk validate`: rows with the issue's tolerances, figures."""
    from ballwalk_sim.analysis.compare import ComparisonRow
    from ballwalk_sim.jsonio import write_json_atomic
    from ballwalk_sim.plots.biped import plot_fig7, plot_fig8
    from ballwalk_sim.theory import semicircular_biped as sb
    from ballwalk_sim.walkers import ValidationSection

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    nominal = load()
    p = params_from_model(nominal.model)
    rows: list[ComparisonRow] = []

    def row(*args, **kw) -> None:
        rows.append(ComparisonRow(NAME, *args, **kw))

    row(
        "xi1 (impact map)",
        sb.xi1_angular_momentum(p),
        sb.xi1_impulse(p),
        1e-10,
        "abs",
        "-",
        "angular momentum about the new contact vs impulse equations (38)",
    )
    grid = [0.3, 0.5, 0.7, 0.9, 1.05] if quick else [0.3 + 0.05 * i for i in range(17)]
    tsets = sorted(set(round(t, 6) for t in grid) | set(CHECK_TSETS))
    table, extras = [], []
    mj_tsets = set(CHECK_TSETS) | (set() if quick else set(DEADBEAT_TSETS))
    for t in tsets:
        with_mj = any(abs(t - c) < 1e-9 for c in mj_tsets)
        r, e = stability_row(nominal, t, with_mujoco=with_mj)
        table.append(r)
        extras.append(e)
    for r in table:
        if r["qbar_analytic_linear_inertia"] is not None and r["qbar_linear"] is not None:
            row(
                f"Q-bar at T_set={r['tset']:g}",
                r["qbar_analytic_linear_inertia"],
                r["qbar_linear"],
                1e-6,
                "abs",
                "-",
                "analytic (33) with 1^T M0 1 vs LTI-plus-switching finite difference",
            )
    summary = gait_summary(p, numeric=True, tol=2e-3 if quick else 1e-4)
    ref_db = summary["analytic"]["deadbeat_tset"]
    ref_rng = summary["analytic"]["gait_range"]
    for key, label in (
        ("analytic", "analytic, I' = 1^T M(alpha) 1"),
        ("analytic_linear_inertia", "analytic, 1^T M0 1"),
        ("linear", "LTI plus switching, finite diff."),
        ("nonlinear", "nonlinear (36), finite diff."),
    ):
        s = summary.get(key, {})
        rng = s.get("gait_range")
        row(
            "deadbeat T_set (Q-bar = 0) vs the paper's analytic",
            ref_db,
            s.get("deadbeat_tset"),
            None,
            "abs",
            "s",
            label,
        )
        row(
            "gait range upper T_set vs the paper's analytic",
            None if ref_rng is None else ref_rng[1],
            None if rng is None else rng[1],
            None,
            "abs",
            "s",
            label,
        )
    if not quick:
        row(
            "deadbeat T_set (Q-bar = 0) vs the paper's analytic",
            ref_db,
            _zero_crossing(table, "qbar_mujoco"),
            None,
            "abs",
            "s",
            "MuJoCo, finite diff. (linear interpolation on the T_set grid)",
        )
    tmin_mu = summary["nonlinear"].get("friction_limited_tmin")
    row(
        "friction-limited lower T_set (stance foot, MJCF friction)",
        None,
        tmin_mu,
        None,
        "abs",
        "s",
        f"nonlinear (36), friction {summary['nonlinear'].get('friction'):g}",
    )
    if tmin_mu is not None:
        for dt_, expect in ((-0.03, 1.0), (0.03, 0.0)):
            t = round(tmin_mu + dt_, 3)
            res = run_scenario(Scenario(walker=NAME, steps=2, options={"tset": t}))
            row(
                f"MuJoCo stance foot slips at T_set={t:g} (1 = slip)",
                expect,
                1.0 if res.status == "slip" else 0.0,
                0.0,
                "abs",
                "-",
                "friction demand of the nonlinear model vs MJCF friction",
            )
    for r, e in zip(table, extras):
        t = r["tset"]
        if not any(abs(t - c) < 1e-9 for c in CHECK_TSETS):
            continue
        ratios = e.get("ratios_mujoco") or []
        worst = max(ratios, key=lambda x: abs(x - r["rbar"])) if ratios else None
        row(
            f"impact ratio v+/v- (worst impact) at T_set={t:g}",
            r["rbar"],
            worst,
            0.002,
            "rel",
            "-",
            "xi1 (38), hip locked",
        )
        row(
            f"limit-cycle v- at T_set={t:g}",
            r["vminus_eq_nonlinear"],
            r["vminus_eq_mujoco"],
            0.002,
            "rel",
            "rad/s",
            "nonlinear reference (MJCF geometry)",
        )
        row(
            f"Q-bar (finite diff.) at T_set={t:g}",
            r["qbar_nonlinear"],
            r["qbar_mujoco"],
            0.003,
            "abs",
            "-",
            "nonlinear reference (MJCF geometry)",
        )
        row(
            f"limit-cycle v- at T_set={t:g}",
            r["vminus_eq_analytic"],
            r["vminus_eq_mujoco"],
            None,
            "rel",
            "rad/s",
            "paper analytic (22)",
        )
        row(
            f"Q-bar at T_set={t:g}",
            r["qbar_analytic"],
            r["qbar_mujoco"],
            None,
            "abs",
            "-",
            "paper analytic (33)",
        )
    pas = passive_check(settle=6 if quick else 10, timestep=None if quick else 5e-5)
    mz = pas["mujoco_z"] or [None, None, None]
    for i, name in enumerate(("phi+", "stance rate+", "swing rate+")):
        row(
            f"passive fixed point {name}",
            pas["model_z"][i],
            mz[i],
            0.01,
            "rel",
            "rad" if i == 0 else "rad/s",
            "hybrid-ODE compass gait (same feet)",
        )
    row(
        "passive step period",
        pas["model_period"],
        pas["mujoco_period"],
        0.01,
        "rel",
        "s",
        "hybrid-ODE compass gait (same feet)",
    )
    me, ce = pas["model_eigenvalues"], pas["mujoco_eigenvalues"]
    for i in range(3):
        row(
            f"passive eigenvalue |lambda_{i + 1}|",
            math.hypot(*me[i]),
            None if ce is None else math.hypot(*ce[i]),
            None,
            "abs",
            "-",
            "hybrid-ODE compass gait, finite diff.",
        )
    figs = [
        plot_fig8(table, extras, out_dir / "fig8_qbar_vs_tset.png"),
        plot_fig7(p, 0.7, out_dir / "fig7_energy.png"),
    ]
    write_json_atomic(
        out_dir / "stability.json",
        {"rows": table, "extras": extras, "gait_summary": summary, "passive": pas},
    )
    db = summary["analytic"]["deadbeat_tset"]
    notes = (
        f"Model (shared/spec/asano.md defaults): m = {p.m:g} kg, mH = {p.mH:g} kg, a = {p.a:g} m, "
        f"b = {p.b:g} m, r = {p.r:g} m, alpha = {p.alpha:g} rad, leg inertia {p.J:g} kg m^2 "
        f"(MJCF; included everywhere). xi1 = {sb.xi1_impulse(p):.9f}; I' = 1^T M(alpha) 1 = "
        f"{sb.inertia_impact(p):.6g}, 1^T M0 1 = {sb.inertia_linear(p):.6g} kg m^2. "
        + (f"Analytic deadbeat T_set {db:.6g} s. " if db else "")
        + "Numeric Q-bar: derivative of each model's own stance map at its own fixed point "
        "((34)-(35) in stability.json). Passive: slope "
        f"{pas['slope']:g} rad, feet r = {pas['foot_radius']:g} m, MuJoCo timestep "
        f"{pas['timestep']:g} s; MuJoCo eigenvalues {_fmt_eigs(ce)} vs hybrid model "
        f"{_fmt_eigs(me)} (MuJoCo's soft impact spreads the impulse over a fraction of a "
        "millisecond while the hip is free, which moves the post-impact swing rate by ~0.3 %, "
        "and its return map jitters with the up-to-one-step-late impact). Friction-limited "
        "lower T_set: the nonlinear model's ground reaction needs more than the MJCF friction "
        "below it, and MuJoCo's stance foot slips there."
    )
    return ValidationSection(
        NAME, "Semicircular-foot biped (Asano, section V)", rows, figs, [], notes
    )


def _zero_crossing(rows: list[dict], key: str) -> float | None:
    """T_set where rows[key] changes sign (linear interpolation between neighbours)."""
    pts = [(r["tset"], r[key]) for r in rows if r.get(key) is not None]
    for (t0, q0), (t1, q1) in itertools.pairwise(pts):
        if q0 == 0:
            return float(t0)
        if q0 * q1 < 0:
            return float(t0 + (t1 - t0) * q0 / (q0 - q1))
    return None


def _eigs_json(e) -> list[list[float]]:
    """Eigenvalues as [re, im] pairs (JSON has no complex numbers)."""
    return [[float(complex(v).real), float(complex(v).imag)] for v in e]


def _fmt_eigs(e) -> str:
    if e is None:
        return "-"
    return "[" + ", ".join(f"{re:.4f}{im:+.4f}j" for re, im in e) + "]"
