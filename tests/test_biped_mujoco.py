"""Semicircular-foot biped in MuJoCo against the nonlinear reference of the same geometry,
passive compass gait, parameters, CLI contract and bad input."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from ballwalk_sim import cli
from ballwalk_sim.analysis import biped_stability as BA
from ballwalk_sim.params import semicircular_biped as BP
from ballwalk_sim.params.semicircular_biped import PARAMETERS, params_from_model
from ballwalk_sim.sim.scenario import Push, Scenario
from ballwalk_sim.theory import compass_gait as BC
from ballwalk_sim.theory import compass_gait as cg
from ballwalk_sim.theory import semicircular_biped as sb
from ballwalk_sim.theory import semicircular_biped_gait_summary as BG
from ballwalk_sim.walkers import semicircular_biped as W

CHECK = (0.5, 0.7, 0.9)


def test_parameters_read_back_from_the_mjcf_and_overrides_round_trip() -> None:
    plant = BP.load()
    p = params_from_model(plant.model)
    assert (p.m, p.mH, p.a, p.b, p.r, p.alpha, p.slope) == pytest.approx(
        (5.0, 10.0, 0.5, 0.5, 0.2, 0.2, 0.0)
    )
    over = {
        "a": 0.6,
        "b": 0.45,
        "foot_radius": 0.1,
        "alpha": 0.25,
        "leg_mass": 4.0,
        "hip_mass": 12.0,
        "slope": 0.03,
    }
    q = params_from_model(BP.load(over).model)
    assert (q.a, q.b, q.r, q.alpha, q.m, q.mH, q.slope) == pytest.approx(
        (0.6, 0.45, 0.1, 0.25, 4.0, 12.0, 0.03)
    )
    assert set(PARAMETERS) >= {"leg_mass", "hip_mass", "a", "b", "foot_radius", "alpha", "slope"}


@pytest.fixture(scope="module")
def table() -> dict[float, tuple[dict, dict]]:
    nominal = BP.load()
    return {t: BA.stability_row(nominal, t, with_mujoco=True) for t in CHECK}


@pytest.mark.slow
@pytest.mark.parametrize("tset", CHECK)
def test_mujoco_matches_the_nonlinear_reference(table, tset: float) -> None:
    """Finite-difference Q-bar within 0.003, equilibrium speed within 0.2 %, every impact's
    v+/v- within 0.2 % of xi1 (issue 5)."""
    row, extra = table[tset]
    assert extra["mujoco_status"] == "ok", extra["mujoco_message"]
    assert abs(row["qbar_mujoco"] - row["qbar_nonlinear"]) < 0.003
    assert row["vminus_eq_mujoco"] == pytest.approx(row["vminus_eq_nonlinear"], rel=2e-3)
    for ratio in extra["ratios_mujoco"]:
        assert ratio == pytest.approx(row["rbar"], rel=2e-3)
    assert row["rbar_mujoco"] == pytest.approx(row["rbar"], rel=2e-3)


@pytest.mark.slow
def test_passive_mujoco_settles_on_the_hybrid_model_cycle() -> None:
    """u = 0, feet r = 5 mm, slope 3 degrees: MuJoCo's fixed point and period within 1 % of the
    hybrid-ODE compass gait with the same feet; its step map is a contraction there."""
    pas = BA.passive_check(settle_steps=6)
    assert pas["status"] == "ok", pas["message"]
    assert np.allclose(pas["mujoco_z"], pas["model_z"], rtol=0.01)
    assert pas["mujoco_period"] == pytest.approx(pas["model_period"], rel=0.01)
    mags = [np.hypot(*e) for e in pas["mujoco_eigenvalues"]]
    assert max(mags) < 1.0
    ref_mags = [np.hypot(*e) for e in pas["model_eigenvalues"]]
    assert mags[0] == pytest.approx(ref_mags[0], abs=0.05)
    # the sections settle: the last steps agree to a fraction of a percent
    last = np.array(pas["mujoco_sections"][-3:])
    assert np.ptp(last, axis=0).max() < 5e-3


def test_passive_hybrid_model_is_stable_for_small_feet() -> None:
    p = sb.BipedParams(r=0.005, slope=0.0524, J=1e-4)
    g = cg.fixed_point(p, np.array(BC.PASSIVE_GUESS))
    assert g.stable and g.period == pytest.approx(0.734, abs=0.01)


def test_rollout_is_bit_reproducible_with_noise_and_push() -> None:
    sc = Scenario(walker="biped", steps=3, seed=7, noise_sigma=0.5, push=Push(1, 0.5))
    a = W.run_scenario(sc)
    b = W.run_scenario(sc)
    assert a.status == "ok" and a.steps == b.steps
    c = W.run_scenario(sc.with_(seed=8))
    assert c.steps != a.steps


def test_a_large_push_is_a_status_not_an_exception() -> None:
    res = W.run_scenario(Scenario(walker="biped", steps=4, push=Push(1, -60.0)))
    assert res.status in ("fall", "diverged", "slip")
    assert res.message


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_rollout_json_contract(capsys) -> None:
    code, out, _ = _run(capsys, ["rollout", "biped", "--steps", "4", "--json"])
    assert code == 0
    obj = json.loads(out)
    assert obj["status"] == "ok"
    assert obj["period"] == pytest.approx(1.037, rel=5e-3)
    assert len(obj["steps"]) == 4
    for s in obj["steps"]:
        assert set(s) == {"t_impact", "theta_plus", "thetadot_plus"}
        # just after the impact the new stance leg is at -alpha, the swing leg at +alpha
        assert s["theta_plus"] == pytest.approx([-0.2, 0.2], abs=2e-3)
        assert s["thetadot_plus"][0] == pytest.approx(s["thetadot_plus"][1], rel=5e-3)


def test_stability_json_rows(capsys) -> None:
    code, out, _ = _run(capsys, ["stability", "biped", "--tset", "0.5:1.3:3", "--json"])
    assert code == 0
    rows = json.loads(out)["rows"]
    assert [r["tset"] for r in rows] == pytest.approx([0.5, 0.9, 1.3])
    for r in rows:
        assert set(r) == set(BA.ROW_KEYS)
        assert "qbar_analytic_linear_inertia" in r
    assert rows[0]["valid"] and not rows[2]["valid"]
    assert rows[2]["qbar_analytic"] is None and rows[0]["qbar_mujoco"] is None


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["rollout", "biped", "--tset", "1.4"], "no biped gait"),
        (["stability", "biped", "--tset", "1.3:1.5:2", "--json"], "no biped gait"),
        (["rollout", "biped", "--param", "alpha=1.7"], "alpha"),
        (["rollout", "biped", "--param", "foot_radius=1.5"], "foot_radius"),
        (["rollout", "biped", "--param", "knee=1"], "unknown parameter"),
        (["rollout", "biped", "--passive"], "slope"),
        (["rollout", "biped", "--model", "/nonexistent/biped.xml"], "not found"),
        (["rollout", "biped", "--controller", "BAD_TOML"], "unknown key"),
        (["stability", "biped", "--tset", "0.5:x:3"], "START:STOP:N"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, needle) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("tset = 0.7\nkq = 1.0\n")
    argv = [str(bad) if a == "BAD_TOML" else a for a in argv]
    code, _out, err = _run(capsys, argv)
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1


def test_friction_demand_predicts_where_mujoco_slips() -> None:
    """Outside the paper's model: short T_set needs more friction than the MJCF's 1; the
    nonlinear model's ground reaction predicts the slip MuJoCo shows."""
    p = params_from_model(BP.load().model)
    assert BG.friction_demand(p, 0.2) > 1.0 > BG.friction_demand(p, 0.25)
    assert W.run_scenario(Scenario(walker="biped", steps=2, options={"tset": 0.2})).status == (
        "slip"
    )
    assert W.run_scenario(Scenario(walker="biped", steps=2, options={"tset": 0.25})).ok


def test_passive_rollout_json_angles_are_from_the_vertical(capsys) -> None:
    """On a slope theta_plus is measured from the gravity direction: floor-normal angles
    [-phi, phi] of the compass gait shifted by the slope."""
    code, out, _ = _run(
        capsys,
        [
            "rollout",
            "biped",
            "--passive",
            "--steps",
            "3",
            "--json",
            "--param",
            "slope=0.0524",
            "--param",
            "foot_radius=0.005",
        ],
    )
    assert code == 0
    obj = json.loads(out)
    assert obj["status"] == "ok" and obj["period"] == pytest.approx(0.7345, rel=5e-3)
    th = obj["steps"][-1]["theta_plus"]
    assert 0.5 * (th[0] + th[1]) == pytest.approx(0.0524, abs=2e-3)
    assert 0.5 * (th[1] - th[0]) == pytest.approx(0.2725, abs=2e-3)


def test_perturbed_plant_controller_probes_the_nominal_model() -> None:
    """With --param the controller keeps the nominal model: at the same measured state its
    torque is the exact output-following torque of the nominal model, not of the plant."""
    from ballwalk_sim.control.semicircular_biped import load_controller_spec
    from ballwalk_sim.sim.semicircular_biped_rollout import build_sim

    nominal, plant = BP.load(), BP.load({"hip_mass": 12.0})
    spec = load_controller_spec()
    sim = build_sim(plant, spec, nominal=nominal)
    assert sim.ctrl.nominal is not None
    sim.start(0.9)
    for _ in range(500):  # 0.1 s into the stance, away from the start transient
        sim.step_physics()

    def torque_on(model_plant) -> float:
        """The exact output-following torque of ``model_plant`` at the sim's state."""
        ref = build_sim(model_plant, spec)
        assert ref.ctrl.nominal is None
        ref.start(0.9)
        ref.d.qpos[:], ref.d.qvel[:], ref.d.time = sim.d.qpos, sim.d.qvel, sim.d.time
        ref.m.geom_contype[:] = sim.m.geom_contype
        ref.ctrl.stance, ref.ctrl.t0 = sim.ctrl.stance, sim.ctrl.t0
        mujoco.mj_step1(ref.m, ref.d)
        return float(ref.ctrl.act(ref.m, ref.d)[0])

    mujoco.mj_step1(sim.m, sim.d)
    u = float(sim.ctrl.act(sim.m, sim.d)[0])
    u_nominal, u_plant = torque_on(BP.load()), torque_on(BP.load({"hip_mass": 12.0}))
    assert u == pytest.approx(u_nominal, rel=1e-9, abs=1e-9)
    assert abs(u - u_plant) > 1e-3 * abs(u_plant)  # the model error is felt


def _walking_sim():
    """A BipedSim of the nominal plant at the T_set = 0.7 s gait's post-impact state."""
    from ballwalk_sim.control.semicircular_biped import load_controller_spec
    from ballwalk_sim.sim.semicircular_biped_rollout import build_sim
    from ballwalk_sim.theory.semicircular_biped_reference import start_vminus

    plant = BP.load()
    p = params_from_model(plant.model)
    sim = build_sim(plant, load_controller_spec())
    sim.start(sb.xi1_impulse(p) * start_vminus(p, 0.7))
    return sim


def test_computed_torque_gives_the_commanded_hip_acceleration_through_impacts() -> None:
    """Exact output following: at the torque the controller returns (two probes; the
    acceleration is affine in the torque at a fixed contact set), MuJoCo's own forward
    dynamics gives the hip angle the commanded acceleration yddot_d + kp e + kd edot to 1e-8
    rad/s^2 at every physics step of two steps, the touch-downs and their ~1000 N m locking
    transients included (measured: 1.6e-9 at the impact, ~1e-13 in stance)."""
    from ballwalk_sim.control.semicircular_biped import HIP_DOF

    sim = _walking_sim()
    ctl, act = sim.ctrl, sim.ctrl.act
    worst, peak = [0.0], [0.0]

    def checked(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        out = act(model, data)
        s, target = ctl.commanded_acceleration(data)
        mujoco.mj_forwardSkip(model, data, mujoco.mjtStage.mjSTAGE_VEL, 1)  # at ctrl = u
        worst[0] = max(worst[0], abs(s * data.qacc[HIP_DOF] - target) / max(1.0, abs(target)))
        peak[0] = max(peak[0], abs(float(data.ctrl[0])))
        return out

    ctl.act = checked  # the check's solve leaves the step's own (mj_step2) unchanged
    assert len(sim.run(2)) == 2 and sim.status == "ok"
    assert peak[0] > 500.0  # the impacts' locking torque was part of the check
    assert worst[0] < 1e-8


def test_stance_contact_samples_equal_the_generic_contact_motion() -> None:
    """BipedSim's slip samples (the tangent rows of MuJoCo's constraint velocity efc_vel)
    equal events.contact_motion's kinematic slip (the foot's contact point velocity from
    mj_jac, less its normal part) to rounding, and the penetrations exactly, along a stance."""
    from ballwalk_sim.sim.events import active_contacts, contact_motion

    sim = _walking_sim()
    m, d = sim.m, sim.d
    checked = 0
    for k in range(3000):
        sim.step_physics()
        if k % 97:
            continue
        mujoco.mj_step1(m, d)  # the state the loop samples (after mj_step1)
        foot = sim.foot[sim.ctrl.stance]
        rows = active_contacts(m, d, np.array([foot]), sim.floor).get(foot, [])
        slips = [contact_motion(m, d, r, foot)[5] for r in rows]
        pens = [-contact_motion(m, d, r, foot)[1] for r in rows]
        sim.slip = sim.pen = -1.0
        sim._sample_stance_contact()
        if rows:
            checked += 1
            assert sim.slip == pytest.approx(max(slips), rel=1e-9, abs=1e-15)
            assert sim.pen == max(pens)
        mujoco.mj_step2(m, d)
    assert checked > 20


def test_newton_sensitivity_equals_the_probe_gain_over_a_gait() -> None:
    """The solver's exact slope d qacc / d u = H^-1 b (control.sensitivity, H = M + J_q' D_q
    J_q) equals the two probes' (u = 0, 1) at every physics step of two steps with their
    impacts, as the controller sees them, to 1e-9 relative, wherever no contact is in its cone's
    middle zone: two independent routes to the torque's affine dependence."""
    from ballwalk_sim.control.semicircular_biped import HIP_DOF
    from ballwalk_sim.control.sensitivity import NewtonSensitivity

    sim = _walking_sim()
    ctl, act = sim.ctrl, sim.ctrl.act
    b = np.zeros(sim.m.nv)
    b[HIP_DOF] = 1.0
    sensitivity = NewtonSensitivity(sim.m, b)
    vel = mujoco.mjtStage.mjSTAGE_VEL
    worst, counts = [0.0], {"compared": 0, "cone": 0}

    def checked(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        data.ctrl[0] = 0.0
        mujoco.mj_forwardSkip(model, data, vel, 1)
        a0 = data.qacc.copy()
        g = sensitivity(model, data)
        g = None if g is None else g.copy()
        data.ctrl[0] = 1.0
        mujoco.mj_forwardSkip(model, data, vel, 1)
        slope = data.qacc - a0
        if g is None:
            counts["cone"] += 1
        else:
            counts["compared"] += 1
            worst[0] = max(worst[0], float(np.abs(g - slope).max() / np.abs(slope).max()))
        return act(model, data)  # the probes above leave the step unchanged

    ctl.act = checked
    assert len(sim.run(2)) == 2 and sim.status == "ok"
    assert counts["compared"] > 9000 and counts["cone"] <= 0.01 * counts["compared"]
    assert worst[0] < 1e-9
