"""The rimless wheel with torso (Asano, seed 002, sections II-IV) plugged into the spine.

Parameters (``--param NAME=VALUE``, SI units), all read back from the compiled MJCF:
hub_mass (kg), leg_length (m, hub to ground with a vertical spoke), torso_inertia (kg m^2,
about the hub joint), wheel_inertia (kg m^2), foot_radius (m), slope (rad, downhill to +x),
gravity (m/s^2), timestep (s), friction (-), contact_timeconst (s, solref[0]),
contact_dampratio (-, solref[1]).

Scenario options: ``tset`` (s, default the controller file's), ``passive`` (torso welded,
u = 0; needs a downhill ``slope``), ``model`` (MJCF path). ``init_perturbation``:
``dv_plus`` (rad/s) added to the starting post-impact speed, which is the nonlinear
reference's own fixed point for the nominal geometry (closed form when passive). A rollout's
JSON ``steps`` are ``{t_impact, vminus, vplus}``; the full per-impact records (stance angle,
ratio, tracking error, slip, penetration, energy) are under ``details``.
"""

from __future__ import annotations

import functools
import itertools
import math

import mujoco
import numpy as np

from ballwalk_sim import plant as P
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.plant import Parameter, Plant, load_plant, parameter
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory.rimless_wheel import WheelParams

NAME = "rimless-wheel"
MODEL = "rimless_wheel_torso.xml"
TRACK_BODY = "hub"
N_SPOKES = 8
FEET = tuple(f"foot{k}" for k in range(N_SPOKES))
CONTACT_GEOMS = (*FEET, "floor")
# Scenario options, init_perturbation names (checked by ballwalk_sim.scenario_check)
OPTIONS: dict[str, type] = {"tset": float, "passive": bool, "model": str}
INIT_PERTURBATION = ("dv_plus",)


def _n_spokes(m: mujoco.MjModel) -> int:
    return sum(1 for i in range(m.ngeom) if m.geom(i).name.startswith("foot"))


def _leg_length() -> tuple[P.Reader, P.Writer]:
    """Hub to ground with a vertical spoke: |foot centre| + foot radius (m)."""

    def read(m: mujoco.MjModel) -> float:
        g = m.geom("foot0")
        return float(np.linalg.norm(g.pos) + g.size[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        P._positive(v, "leg_length")
        r = float(s.geom("foot0").size[0])
        if v <= 2 * r:
            raise BallwalkError(f"leg_length {v} must exceed twice the foot radius {r}")
        _place_feet(s, v, r)

    return read, write


def _foot_radius() -> tuple[P.Reader, P.Writer]:
    """Radius of the sphere feet (m); the leg length is kept."""

    def read(m: mujoco.MjModel) -> float:
        return float(m.geom("foot0").size[0])

    def write(s: mujoco.MjSpec, v: float) -> None:
        P._positive(v, "foot_radius")
        g = s.geom("foot0")
        l = float(np.linalg.norm(g.pos) + g.size[0])
        if v >= l / 2:
            raise BallwalkError(f"foot_radius {v} too large for leg length {l}")
        _place_feet(s, l, v)

    return read, write


def _place_feet(s: mujoco.MjSpec, l: float, r: float) -> None:
    k = 0
    while True:
        try:
            foot = s.geom(f"foot{k}")
        except Exception:
            foot = None
        if foot is None:
            break
        pos = np.array(foot.pos, dtype=float)
        unit = pos / np.linalg.norm(pos)
        d = l - r
        foot.pos = unit * d
        size = np.array(foot.size, dtype=float)
        size[0] = r
        foot.size = size
        spoke = s.geom(f"spoke{k}")
        spoke.fromto = np.concatenate([np.zeros(3), unit * d])
        k += 1


def _solref_dampratio(geoms: tuple[str, ...]) -> tuple[P.Reader, P.Writer]:
    def read(m: mujoco.MjModel) -> float:
        return float(m.geom(geoms[0]).solref[1])

    def write(s: mujoco.MjSpec, v: float) -> None:
        P._positive(v, "contact_dampratio")
        for name in geoms:
            g = s.geom(name)
            ref = np.array(g.solref, dtype=float)
            ref[1] = v
            g.solref = ref

    return read, write


PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        parameter("hub_mass", "kg", "point mass at the hub (M)", P.body_mass("hub", "hub")),
        parameter("leg_length", "m", "hub to ground with a vertical spoke (l)", _leg_length()),
        parameter(
            "torso_inertia",
            "kg m^2",
            "torso inertia about the hub joint (I)",
            P.body_inertia_y("torso"),
        ),
        parameter(
            "wheel_inertia", "kg m^2", "wheel inertia about the hub (J)", P.body_inertia_y("hub")
        ),
        parameter("foot_radius", "m", "sphere foot radius (r)", _foot_radius()),
        parameter("slope", "rad", "ground incline, downhill towards +x", P.slope()),
        parameter("gravity", "m/s^2", "magnitude of gravity (g)", P.gravity()),
        parameter("timestep", "s", "physics timestep", P.timestep()),
        parameter("friction", "-", "foot/floor sliding friction", P.geom_friction(CONTACT_GEOMS)),
        parameter(
            "contact_timeconst",
            "s",
            "contact solref time constant",
            P.geom_solref_timeconst(CONTACT_GEOMS),
        ),
        parameter(
            "contact_dampratio",
            "-",
            "contact solref damping ratio",
            _solref_dampratio(CONTACT_GEOMS),
        ),
    )
}


def load(
    overrides: dict[str, float] | None = None, model: str | None = None, passive: bool = False
) -> Plant:
    """Load the (possibly perturbed) plant; ``passive`` welds the torso to the wheel."""
    plant = load_plant(model or MODEL, PARAMETERS, overrides)
    if passive:
        spec = plant.spec
        for act in list(spec.actuators):
            spec.delete(act)
        spec.delete(spec.joint("torso"))
        plant.model = P.compile_spec(spec, plant.source)
    return plant


def make_plant(scenario: Scenario) -> Plant:
    """The plant a scenario runs on (plant-only overrides applied)."""
    return load(
        scenario.params, scenario.options.get("model"), bool(scenario.options.get("passive", False))
    )


def wheel_params(plant_or_model: Plant | mujoco.MjModel) -> WheelParams:
    """The theory's parameters read from a compiled model (the MJCF is the only source).

    M is the total mass carried at the hub (hub + torso); the torso inertia is read from
    the torso body (also in a passive plant where it is welded to the hub).
    """
    m = plant_or_model.model if isinstance(plant_or_model, Plant) else plant_or_model
    hub, torso = m.body("hub"), m.body("torso")
    M = float(hub.subtreemass[0])
    g = float(np.linalg.norm(m.opt.gravity))
    return WheelParams(
        M=M,
        l=PARAMETERS["leg_length"].read(m),
        I=float(torso.inertia[1]),
        g=g,
        n_spokes=_n_spokes(m),
        foot_radius=PARAMETERS["foot_radius"].read(m),
        wheel_inertia=float(hub.inertia[1]),
        slope=PARAMETERS["slope"].read(m),
    )


def alpha_of(p: WheelParams) -> float:
    return 2 * math.pi / p.n_spokes


# --- building runs ------------------------------------------------------------------------


def build_sim(
    plant: Plant,
    spec,
    passive: bool = False,
    noise_sigma: float = 0.0,
    seed: int = 0,
    nominal: mujoco.MjModel | None = None,
):
    """A WheelSim on ``plant`` with the output-following controller (or passive)."""
    from ballwalk_sim.control.rimless_wheel import OutputFollowingController
    from ballwalk_sim.sim.rimless_wheel import WheelSim

    p = wheel_params(plant)
    ctrl = OutputFollowingController(
        spec,
        plant.model,
        p.n_spokes,
        passive=passive,
        noise_sigma=noise_sigma,
        seed=seed,
        nominal=nominal,
    )
    return WheelSim(plant.model, ctrl, p.n_spokes, p.l, p.foot_radius)


@functools.lru_cache(maxsize=64)
def start_speed(p: WheelParams, tset: float, passive: bool = False) -> float:
    """Post-impact speed to start from (rad/s): the nonlinear reference's own fixed point of
    the given (nominal) geometry; passive: the closed-form passive fixed point times R-bar.
    Cached per process (a sweep's cases share a few T_set values; ~0.3 s each).

    Raises NoGaitError (one line, with the reason) when there is no gait.
    """
    from ballwalk_sim.errors import NoGaitError
    from ballwalk_sim.theory import rimless_wheel as rw

    if passive:
        if not p.slope > 0:
            raise NoGaitError(
                f"passive walking needs a downhill slope (--param slope=...), got {p.slope}"
            )
        return rw.nonlinear_rbar(p) * rw.passive_fixed_point(p)
    # the existence of the simulated gait is decided by the model of what MuJoCo simulates
    # (nonlinear, MJCF geometry); the paper's analytic verdict is quoted when it agrees
    a = rw.analytic(p, tset)
    ref = rw.numeric(p, tset, linear=False, v_guess=a.vminus_eq or 1.0)
    if not ref.valid or ref.vplus_eq is None:
        why = ref.reason if a.valid else f"{a.reason}; nonlinear reference: {ref.reason}"
        raise NoGaitError(f"no gait at T_set = {tset:g} s: {why}")
    return float(ref.vplus_eq)


def controller_spec(scenario: Scenario):
    """The controller spec of a scenario (file, dotted overrides, options.tset)."""
    from ballwalk_sim.control.rimless_wheel import load_controller_spec

    return load_controller_spec(
        scenario.controller, scenario.controller_overrides, scenario.options.get("tset")
    )


def run_scenario(scenario: Scenario, record_trace: bool = False):
    """Run a rollout scenario; options: tset (s), passive (bool), model (path)."""
    from ballwalk_sim.sim.result import TraceRecorder

    opts = scenario.options
    passive = bool(opts.get("passive", False))
    spec = controller_spec(scenario)
    nominal = load(None, opts.get("model"), passive)
    plant = make_plant(scenario) if scenario.params else nominal
    # the ground (slope) is the experiment's, not the controller's belief: take it from the plant
    from dataclasses import replace as _replace

    p_start = _replace(wheel_params(nominal), slope=wheel_params(plant).slope)
    vplus = start_speed(p_start, spec.tset, passive)
    vplus += float(scenario.init_perturbation.get("dv_plus", 0.0))
    sim = build_sim(
        plant,
        spec,
        passive,
        scenario.noise_sigma,
        scenario.seed,
        nominal.model if (scenario.params and not passive) else None,
    )
    sim.set_post_impact(vplus)
    trace = TraceRecorder() if record_trace else None
    res = sim.run(scenario.steps, push=scenario.push, trace=trace)
    details = res.steps
    res.steps = [{k: r[k] for k in ("t_impact", "vminus", "vplus")} for r in details]
    res.summary = {
        **res.summary,
        "tset": spec.tset,
        "passive": passive,
        "vplus_start": vplus,
        "details": details,
    }
    return res


# --- stability table ------------------------------------------------------------------------

ROW_KEYS = (
    "tset",
    "valid",
    "rbar",
    "vminus_eq_analytic",
    "qbar_analytic",
    "vminus_eq_linear",
    "qbar_linear",
    "vminus_eq_nonlinear",
    "qbar_nonlinear",
    "vminus_eq_mujoco",
    "qbar_mujoco",
    "rbar_mujoco",
)


def stability_row(
    nominal: Plant,
    tset: float,
    with_mujoco: bool = False,
    plant: Plant | None = None,
    controller: str | None = None,
    settle_steps: int = 8,
) -> tuple[dict, dict]:
    """One row of the comparison table (keys ROW_KEYS) and the extras behind it.

    analytic: the paper's point-foot model with M, l, I read from the MJCF (eqs. 5, 22, 33);
    linear: numeric step map of the linearized model (13), finite-difference Q-bar;
    nonlinear: numeric step map of model (1) with the MJCF's foot radius and wheel inertia;
    mujoco: the MuJoCo rollout's own limit cycle and finite-difference Q-bar (on ``plant``,
    default the nominal plant). Extras: validity reason, (34)-(35) estimates, ratio spread.
    """
    from ballwalk_sim.control.rimless_wheel import load_controller_spec
    from ballwalk_sim.sim.rimless_wheel import measure_stability
    from ballwalk_sim.theory import rimless_wheel as rw

    p = wheel_params(nominal)
    pp = p.point_foot()
    a = rw.analytic(pp, tset)
    lin = rw.numeric(pp, tset, linear=True, v_guess=a.vminus_eq)
    nl = rw.numeric(p, tset, linear=False, v_guess=a.vminus_eq)
    row = dict.fromkeys(ROW_KEYS)
    row.update(tset=tset, valid=a.valid, rbar=a.rbar)
    if a.valid:
        row.update(vminus_eq_analytic=a.vminus_eq, qbar_analytic=a.qbar)
    if lin.valid:
        row.update(vminus_eq_linear=lin.vminus_eq, qbar_linear=lin.qbar_fd)
    if nl.valid:
        row.update(vminus_eq_nonlinear=nl.vminus_eq, qbar_nonlinear=nl.qbar_fd)
    extra: dict = {
        "reason": a.reason,
        "qbar_analytic_raw": a.qbar,
        "vminus_eq_analytic_raw": a.vminus_eq,
        "qbar34_linear": lin.qbar_34,
        "qbar34_nonlinear": nl.qbar_34,
        "reason_linear": lin.reason,
        "reason_nonlinear": nl.reason,
        "rbar_nonlinear": nl.rbar,
        "step_period_analytic": a.step_period,
    }
    if with_mujoco and nl.valid:
        spec = load_controller_spec(controller, None, tset)
        sim = build_sim(
            plant or nominal, spec, nominal=nominal.model if plant is not None else None
        )
        ms = measure_stability(sim, nl.vplus_eq, settle_steps=settle_steps)
        extra.update(
            mujoco_status=ms.status,
            mujoco_message=ms.message,
            qbar34_mujoco=ms.qbar_34,
            ratio_max_dev_mujoco=ms.ratio_max_dev,
            ratios_mujoco=ms.ratios,
            vplus_eq_mujoco=ms.vplus_eq,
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


def deadbeat_tset(p: WheelParams, lo: float = 0.5, hi: float = 1.0) -> float:
    """T_set where the analytic Q-bar (33) crosses zero (deadbeat), by Brent's method."""
    from scipy.optimize import brentq

    from ballwalk_sim.theory import rimless_wheel as rw

    def q(t: float) -> float:
        a = rw.analytic(p.point_foot(), t)
        return float(a.qbar) if a.qbar is not None else math.nan

    return float(brentq(q, lo, hi, xtol=1e-12))


# --- CLI --------------------------------------------------------------------------------------


def _stability_cli(args) -> int:
    from ballwalk_sim.cli_common import print_json, print_stability_table, stability_rows
    from ballwalk_sim.jsonio import write_json_atomic

    rows, extras = stability_rows(args, stability_table, "gait")
    if args.out is not None:
        from ballwalk_sim.plots.rimless_wheel import plot_fig4, plot_fig5

        args.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.out / "stability.json", {"rows": rows, "extras": extras})
        plot_fig4(rows, extras, args.out / "fig4_qbar_vs_tset.png")
        plot_fig5(rows, extras, args.out / "fig5_vminus_vs_tset.png")
    if args.json:
        print_json({"rows": rows})
        return 0
    headers = ["tset", "valid", "Q_ana", "Q_lin", "Q_nl", "Q_mj"]
    headers += ["v-_ana", "v-_lin", "v-_nl", "v-_mj", "R_mj"]
    keys = ["tset", "valid", "qbar_analytic", "qbar_linear", "qbar_nonlinear", "qbar_mujoco"]
    keys += ["vminus_eq_analytic", "vminus_eq_linear", "vminus_eq_nonlinear"]
    keys += ["vminus_eq_mujoco", "rbar_mujoco"]
    print(f"R-bar (5) = {rows[0]['rbar']:.6g}")
    print_stability_table(rows, extras, headers, keys)
    return 0


def _rollout_cli(args) -> int:
    from ballwalk_sim.cli_common import finish_rollout, tset_rollout_scenario

    scenario = tset_rollout_scenario(NAME, args)
    result = run_scenario(scenario, record_trace=args.out is not None or args.video is not None)
    s = result.summary
    lines = [
        f"status: {result.status}" + (f" ({result.message})" if result.message else ""),
        f"T_set {s.get('tset')} s, passive {s.get('passive')}, start v+ "
        f"{s.get('vplus_start', float('nan')):.6g} rad/s, impacts {s.get('impacts', 0)}",
    ]
    if "vminus_limit" in s:
        lines.append(
            f"limit cycle v- = {s['vminus_limit']:.6g} rad/s, mean v+/v- = {s['ratio_mean']:.6g}"
        )
    return finish_rollout(args, scenario, result, "\n".join(lines))


def register_cli(commands) -> None:
    """`ballwalk stability rimless-wheel` and `ballwalk rollout rimless-wheel`."""
    from ballwalk_sim.cli_common import add_stability_parser, add_tset_rollout_parser

    add_stability_parser(
        commands,
        NAME,
        "Q-bar and equilibrium speed vs T_set: analytic, linear, nonlinear, MuJoCo",
        "0.3:1.5:25",
        "also measure in MuJoCo (slow)",
        "write JSON and Fig. 4/5 PNGs here",
        _stability_cli,
    )
    add_tset_rollout_parser(
        commands,
        NAME,
        "simulate the rimless wheel with torso",
        30,
        "torso welded, u = 0 (needs --param slope=...)",
        _rollout_cli,
    )


# --- validation ---------------------------------------------------------------------------------

CHECK_TSETS = (0.5, 0.7, 1.0)
PASSIVE_SLOPE = 0.05  # rad, for the passive-walking check


def passive_check(steps: int = 12, slope: float = PASSIVE_SLOPE) -> dict:
    """MuJoCo passive walking (torso welded, u = 0) vs the closed-form passive fixed point."""
    from ballwalk_sim.theory import rimless_wheel as rw

    scenario = Scenario(
        walker=NAME, steps=steps, params={"slope": slope}, options={"passive": True}
    )
    # the slope is part of the experiment (not a model error): the nominal model has it too
    plant = load({"slope": slope}, passive=True)
    p = wheel_params(plant)
    closed = rw.passive_fixed_point(p)
    closed_point = rw.passive_fixed_point(replace_point_foot(p))
    from ballwalk_sim.control.rimless_wheel import load_controller_spec

    sim = build_sim(plant, load_controller_spec(None), passive=True)
    sim.set_post_impact(rw.nonlinear_rbar(p) * closed * 1.02)
    res = sim.run(scenario.steps)
    return {
        "status": res.status,
        "message": res.message,
        "closed_form": closed,
        "closed_form_point_foot": closed_point,
        "mujoco": res.summary.get("vminus_limit"),
        "steps": res.steps,
        "rbar_mujoco": res.summary.get("ratio_mean"),
        "rbar_closed": rw.nonlinear_rbar(p),
    }


def replace_point_foot(p: WheelParams) -> WheelParams:
    """Point feet, keeping the wheel inertia and slope (closed-form passive wheel of the paper's
    geometry with the hub inertia in the impact factor)."""
    from dataclasses import replace

    return replace(p, foot_radius=0.0)


def _mujoco_deadbeat(table: list[dict], max_gap: float = 0.051) -> float | None:
    """Zero of MuJoCo's finite-difference Q-bar by linear interpolation between grid points."""
    pts = [(r["tset"], r["qbar_mujoco"]) for r in table if r["qbar_mujoco"] is not None]
    for (t0, q0), (t1, q1) in itertools.pairwise(pts):
        if q0 > 0 >= q1 and t1 - t0 <= max_gap:
            return t0 + (t1 - t0) * q0 / (q0 - q1)
    return None


def validate(out_dir, quick: bool = False):
    """This walker's section of `ballwalk validate`: prediction vs MuJoCo, Fig. 4 and 5."""
    from pathlib import Path

    from ballwalk_sim.analysis.compare import ComparisonRow
    from ballwalk_sim.jsonio import write_json_atomic
    from ballwalk_sim.plots.rimless_wheel import plot_fig4, plot_fig5
    from ballwalk_sim.theory import rimless_wheel as rw
    from ballwalk_sim.walkers import ValidationSection

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    nominal = load()
    p = wheel_params(nominal)
    pp = p.point_foot()
    rows: list[ComparisonRow] = []

    def row(*args, **kw) -> None:
        rows.append(ComparisonRow(NAME, *args, **kw))

    # theory: C1, C0 vs independent quadrature; analytic Q-bar vs linear finite differences
    for t in (0.4, 0.7, 1.0):
        c = rw.stance_coefficients(pp, t)
        q1, q0 = rw.coefficients_by_quadrature(pp, t)
        row(f"C1 at T_set={t:g}", c.C1, q1, 1e-9, "rel", "J s/rad", "quadrature vs exponential")
        row(f"C0 at T_set={t:g}", c.C0, q0, 1e-9, "rel", "J", "quadrature vs exponential")
    grid = [0.5, 0.7, 1.0] if quick else [round(0.35 + 0.05 * i, 10) for i in range(15)]
    # full: MuJoCo also around the deadbeat T_set, to locate its own zero of Q-bar
    mj_grid = set(CHECK_TSETS) if quick else {0.5, 0.6, 0.7, 0.75, 0.76, 0.77, 0.8, 0.9, 1.0}
    grid = sorted(set(grid) | mj_grid)
    tsets = sorted(set(grid) | set(CHECK_TSETS))
    table, extras = [], []
    for t in tsets:
        r, e = stability_row(nominal, t, with_mujoco=any(abs(t - m) < 1e-9 for m in mj_grid))
        table.append(r)
        extras.append(e)
    for r in table:
        if r["valid"] and r["qbar_linear"] is not None:
            row(
                f"Q-bar at T_set={r['tset']:g}",
                r["qbar_analytic"],
                r["qbar_linear"],
                1e-6,
                "abs",
                "-",
                "analytic (33) vs linear model finite difference",
            )
    try:
        tdb = deadbeat_tset(p)
        from scipy.optimize import brentq

        def qnl(t: float) -> float:
            return float(rw.numeric(p, t, linear=False).qbar_fd)

        tdb_nl = brentq(qnl, tdb - 0.05, tdb + 0.05, xtol=1e-6)
        row(
            "deadbeat T_set (Q-bar = 0)",
            tdb,
            tdb_nl,
            None,
            "abs",
            "s",
            "analytic (33) vs nonlinear reference (MJCF geometry)",
        )
    except (ValueError, TypeError):
        tdb = None
    tdb_mj = _mujoco_deadbeat(table)
    if tdb is not None and tdb_mj is not None:
        row(
            "deadbeat T_set (Q-bar = 0)",
            tdb,
            tdb_mj,
            None,
            "abs",
            "s",
            "analytic (33) vs MuJoCo (linear interpolation of its finite-difference Q-bar)",
        )
    # MuJoCo against the nonlinear reference of the same geometry (and the paper's analytic)
    for r, e in zip(table, extras):
        t = r["tset"]
        if not any(abs(t - m) < 1e-9 for m in CHECK_TSETS):
            continue
        ratios = e.get("ratios_mujoco") or []
        rb = e["rbar_nonlinear"]
        worst = max(ratios, key=lambda x: abs(x - rb)) if ratios else None
        row(
            f"impact ratio v+/v- (worst impact) at T_set={t:g}",
            rb,
            worst,
            0.002,
            "rel",
            "-",
            "nonlinear R-bar (MJCF geometry)",
        )
        row(
            f"limit-cycle v- at T_set={t:g}",
            r["vminus_eq_nonlinear"],
            r["vminus_eq_mujoco"],
            0.001,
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
            "paper analytic (22), point feet",
        )
        row(
            f"Q-bar at T_set={t:g}",
            r["qbar_analytic"],
            r["qbar_mujoco"],
            None,
            "abs",
            "-",
            "paper analytic (33), point feet",
        )
        pf = rw.numeric(pp, t, linear=False)
        row(
            f"limit-cycle v- at T_set={t:g}",
            pf.vminus_eq,
            r["vminus_eq_mujoco"],
            None,
            "rel",
            "rad/s",
            "paper nonlinear model (1), point feet",
        )
        row(
            f"Q-bar at T_set={t:g}",
            pf.qbar_fd,
            r["qbar_mujoco"],
            None,
            "abs",
            "-",
            "paper nonlinear model (1), point feet, finite diff.",
        )
    pas = passive_check(16)
    row(
        f"passive v- on slope {PASSIVE_SLOPE:g} rad",
        pas["closed_form"],
        pas["mujoco"],
        0.01,
        "rel",
        "rad/s",
        "closed-form passive rimless wheel (hub inertia, MJCF feet)",
    )
    row(
        f"passive v- on slope {PASSIVE_SLOPE:g} rad",
        pas["closed_form_point_foot"],
        pas["mujoco"],
        None,
        "rel",
        "rad/s",
        "closed-form passive wheel, point feet",
    )
    # limits outside the paper's model: friction demand and lift-off (nonlinear reference)
    mu = PARAMETERS["friction"].read(nominal.model)
    demand = {}
    for t in (0.3, 0.35, 0.4, 0.5, 0.7, 1.0):
        ref = rw.numeric(p, t, linear=False)
        if ref.valid:
            demand[t] = rw.contact_demand(p, t, ref.vplus_eq)
    demand_txt = ", ".join(
        f"{t:g} s: {fr:.2f} (min normal force {fn:.1f} N)" for t, (fn, fr) in demand.items()
    )
    figs = [
        plot_fig4(table, extras, out_dir / "fig4_qbar_vs_tset.png"),
        plot_fig5(table, extras, out_dir / "fig5_vminus_vs_tset.png"),
    ]
    write_json_atomic(
        out_dir / "stability.json",
        {
            "rows": table,
            "extras": extras,
            "deadbeat_tset_analytic": tdb,
            "deadbeat_tset_mujoco": tdb_mj,
            "passive": pas,
            "contact_demand": {
                str(t): {"min_normal_force": fn, "friction_ratio": fr}
                for t, (fn, fr) in demand.items()
            },
        },
    )
    notes = (
        f"Paper's model: M = {pp.M:g} kg, l = {pp.l:g} m, I = {pp.I:g} kg m^2, 8 spokes; "
        f"R-bar (5) = {rw.rbar(pp):.6g}. MuJoCo model: sphere feet r = {p.foot_radius:g} m, "
        f"wheel inertia J = {p.wheel_inertia:g} kg m^2 (nonlinear reference includes both; "
        f"its R-bar = {rw.nonlinear_rbar(p):.6g}). "
        + (f"Deadbeat T_set (analytic Q-bar = 0): {tdb:.6f} s" if tdb else "")
        + (f"; MuJoCo: {tdb_mj:.4f} s. " if tdb_mj else ". ")
        + "Q-bar of the numeric models and MuJoCo by finite differences of the stance map at "
        "each model's own fixed point; (34)-(35) estimates are in stability.json and Fig. 4 "
        "(biased by the finite perturbation, 0/0 near deadbeat). Friction demand "
        f"max |F_t/F_n| of the reference gait (MuJoCo friction {mu:g}; a larger demand ends "
        f"in status 'slip'): {demand_txt}."
    )
    return ValidationSection(
        NAME, "Rimless wheel with torso (Asano, sections II-IV)", rows, figs, [], notes
    )
