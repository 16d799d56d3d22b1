"""A test-only walker for the render and report tests: a free physical pendulum.

Not a walker of the testbed (it lives in tests/ and is registered only by the tests). A "step"
is a zero crossing of the hinge angle (a half swing). Its prediction is exact: the period of a
physical pendulum released from rest at theta0,
    T = 4 sqrt(I_O / (m g d)) K(sin^2(theta0 / 2))        (K: complete elliptic integral, m = k^2)
with I_O (hinge inertia), m and d (pivot-to-CoM distance) read from the compiled model. The
small-angle period 2 pi sqrt(I_O / (m g d)) is a second, deliberately approximate prediction that
MuJoCo does NOT confirm at theta0 = 0.6 rad (about 2.3 % off), so the report shows both verdicts.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.integrate import quad
from scipy.special import ellipk

from ballwalk_sim import plant as plant_mod
from ballwalk_sim.analysis.compare import THEORY_VS_THEORY, ComparisonRow, ValidationSection
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.sim.prediction import Prediction
from ballwalk_sim.sim.result import OK, FieldsRecord, RolloutResult, Trace, TraceRecorder
from ballwalk_sim.sim.scenario import Scenario

NAME = "toy-pendulum"
XML = """
<mujoco model="report-toy">
  <option timestep="0.0005" integrator="RK4"/>
  <visual><headlight ambient="0.4 0.4 0.4"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".15 .2 .25"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="6 6"/>
  </asset>
  <worldbody>
    <light pos="0 -2 4" dir="0 0.4 -1"/>
    <geom name="floor" type="plane" size="5 5 0.1" material="grid"/>
    <body name="arm" pos="0 0 1.2">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -1" size="0.015" mass="0.2"
            rgba=".8 .8 .8 1"/>
      <body name="bob" pos="0 0 -1">
        <geom name="bob" type="sphere" size="0.1" mass="2" rgba=".9 .2 .2 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
MODEL = str(Path(tempfile.gettempdir()) / "ballwalk_report_toy.xml")
Path(MODEL).write_text(XML)
TRACK_BODY = "bob"
THETA0 = 0.6  # rad, release angle


def _length_rw():
    def read(m: mujoco.MjModel) -> float:
        return float(-m.body("bob").pos[2])

    def write(s: mujoco.MjSpec, v: float) -> None:
        s.body("bob").pos = [0.0, 0.0, -v]
        s.geom("rod").fromto = [0.0, 0.0, 0.0, 0.0, 0.0, -v]

    return read, write


PARAMETERS = {
    "length": plant_mod.parameter("length", "m", "pivot to bob centre", _length_rw()),
    "bob_mass": plant_mod.parameter("bob_mass", "kg", "bob mass", plant_mod.body_mass("bob", "")),
}
# The tests set this to change the plant that validate() runs (and predicts for).
VALIDATE_PARAMS: dict[str, float] = {}
RAISE_IN_VALIDATE = False
OWN_VIDEO = False  # validate() renders its own short video (else the report renders one)


def make_plant(scenario: Scenario) -> plant_mod.Plant:
    return plant_mod.load_plant(MODEL, PARAMETERS, scenario.params)


def video_scenario(quick: bool) -> Scenario | None:
    return None  # the report films a default rollout


def register_cli(commands) -> None:  # the toy has no CLI
    return None


def predicted_period(model: mujoco.MjModel, theta0: float) -> tuple[float, float]:
    """(exact, small-angle) period in s, from the compiled model's inertia, mass and CoM."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    arm = model.body("arm").id
    mass = float(model.body_subtreemass[arm])
    d = float(np.linalg.norm(data.subtree_com[arm] - data.xanchor[0]))
    g = float(np.linalg.norm(model.opt.gravity))
    omega0 = math.sqrt(mass * g * d / inertia[0, 0])
    exact = 4.0 / omega0 * float(ellipk(math.sin(theta0 / 2) ** 2))
    return exact, 2 * math.pi / omega0


@dataclass(frozen=True)
class Crossing(FieldsRecord):
    """One zero crossing of the hinge angle at t_cross (s)."""

    t_cross: float


def quadrature_period(model: mujoco.MjModel, theta0: float) -> float:
    """The period from the energy integral T = 4 int_0^theta0 dtheta / sqrt(2 omega0^2
    (cos theta - cos theta0)) by scipy's quad (the (theta0 - theta)^-1/2 end as its weight)."""
    _, small = predicted_period(model, theta0)
    omega0 = 2 * math.pi / small

    def smooth(th: float) -> float:  # the integrand times sqrt(theta0 - theta)
        gap = theta0 - th
        return (
            math.sqrt(gap / (2 * omega0**2 * (math.cos(th) - math.cos(theta0))))
            if gap
            else (1.0 / math.sqrt(2 * omega0**2 * math.sin(theta0)))
        )

    value, _ = quad(smooth, 0.0, theta0, weight="alg", wvar=(0.0, -0.5), epsabs=1e-13)
    return 4.0 * value


def run_scenario(scenario: Scenario, record_trace: bool = False) -> RolloutResult:
    """Release from THETA0 and log ``scenario.steps`` zero crossings (linear interpolation)."""
    plant = make_plant(scenario)
    m = plant.model
    d = mujoco.MjData(m)
    d.qpos[0] = THETA0
    mujoco.mj_forward(m, d)
    rec = TraceRecorder(60.0) if record_trace else None
    steps: list[Crossing] = []
    prev_q, prev_t = float(d.qpos[0]), float(d.time)
    while len(steps) < scenario.steps and d.time < 60.0:
        if rec is not None:
            rec.maybe_record(d.time, d.qpos, len(steps))
        mujoco.mj_step(m, d)
        q, t = float(d.qpos[0]), float(d.time)
        if prev_q * q < 0:
            steps.append(Crossing(prev_t + (t - prev_t) * prev_q / (prev_q - q)))
        prev_q, prev_t = q, t
    if rec is not None:
        rec.maybe_record(d.time, d.qpos, len(steps))
    crossings = [s.t_cross for s in steps]
    period = 2 * float(np.mean(np.diff(crossings))) if len(crossings) > 1 else None
    return RolloutResult(
        NAME,
        OK,
        steps=steps,
        summary={"period": period},
        trace=rec.trace() if rec is not None else None,
    )


def prediction(scenario: Scenario, kind: str, times: np.ndarray) -> Prediction:
    """The video's ghost: theta(t) released from THETA0 by the small-angle model ('linear':
    theta0 cos(omega0 t)) or the pendulum equation ('nonlinear', solve_ivp), as qpos."""
    from scipy.integrate import solve_ivp

    _, small = predicted_period(make_plant(scenario).model, THETA0)
    omega0 = 2 * math.pi / small
    times = np.asarray(times, dtype=float)
    if kind == "linear":
        theta = THETA0 * np.cos(omega0 * times)
    else:
        sol = solve_ivp(
            lambda t, z: [z[1], -(omega0**2) * math.sin(z[0])],
            (0.0, float(times.max(initial=0.0))),
            [THETA0, 0.0],
            t_eval=times,
            rtol=1e-10,
            atol=1e-12,
        )
        theta = sol.y[0]
    crossings = np.concatenate([[0], np.cumsum(theta[1:] * theta[:-1] < 0)])
    trace = Trace(times, theta[:, None], crossings.astype(int))
    return Prediction(kind, f"{kind} pendulum model", trace)


def validate(out_dir: Path, quick: bool) -> ValidationSection:
    """Exact and small-angle period predictions against MuJoCo, plus a figure."""
    from ballwalk_sim.plots import new_figure, save_figure

    if RAISE_IN_VALIDATE:
        raise RuntimeError("toy failure requested")
    print("toy validate: chatter on stdout")  # the report must keep stdout clean
    scenario = Scenario(walker=NAME, steps=5, params=dict(VALIDATE_PARAMS))
    plant = make_plant(scenario)
    exact, small = predicted_period(plant.model, THETA0)
    result = run_scenario(scenario, record_trace=True)
    measured = result.summary["period"]

    def row(quantity, predicted, measured, tolerance, unit, source) -> ComparisonRow:
        return ComparisonRow(
            walker=NAME,
            quantity=quantity,
            predicted=predicted,
            measured=measured,
            tolerance=tolerance,
            unit=unit,
            source=source,
        )

    rows = [
        row("period", exact, measured, 1e-4, "s", "elliptic K"),
        ComparisonRow(
            walker=NAME,
            quantity="period: elliptic K vs quadrature",
            predicted=exact,
            measured=quadrature_period(plant.model, THETA0),
            tolerance=1e-8,
            unit="s",
            source="energy integral, scipy quad",
            kind=THEORY_VS_THEORY,
        ),
        row("period (small angle)", small, measured, 1e-3, "s", "linearized"),
        row("length", None, plant.param("length"), None, "m", "model"),
    ]
    fig, ax = new_figure()
    trace = result.trace
    ax.plot(trace.time, trace.qpos[:, 0])
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("hinge angle theta (rad)")
    figure = save_figure(
        fig, Path(out_dir) / "angle.png", {"t": trace.time, "theta": trace.qpos[:, 0]}
    )
    videos = []
    if OWN_VIDEO:
        import report_toy  # this module as the walker the video is filmed with

        from ballwalk_sim.render import RenderOptions, render_result_video

        opts = RenderOptions(width=160, height=120, fps=10, max_seconds=1.0)
        videos.append(
            render_result_video(report_toy, scenario, result, Path(out_dir) / "own.mp4", opts)
        )
    data = Path(out_dir) / "toy.json"
    write_json_atomic(data, {"period": measured, "exact": exact})
    section = ValidationSection(
        NAME,
        "Toy pendulum (test only)",
        rows,
        [figure],
        videos,
        notes=f"Released from **{THETA0} rad**.\n\n- exact: `elliptic`",
        key_figure=figure,
        data=data,
    )
    section.link(figure, lambda r: r.quantity.startswith("period"))
    return section
