"""Rimless wheel with torso in MuJoCo against the nonlinear reference of the same geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballwalk_sim.analysis import rimless_wheel_stability as RA
from ballwalk_sim.analysis.rimless_wheel_stability import measure_stability
from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.params import rimless_wheel as RP
from ballwalk_sim.sim import rimless_wheel_rollout as RS
from ballwalk_sim.sim.scenario import Scenario
from ballwalk_sim.theory import rimless_wheel_reference as rw_ref
from ballwalk_sim.walkers import rimless_wheel as W

TSETS = (0.5, 0.7, 1.0)


@pytest.fixture(scope="module")
def plant():
    return RP.load()


@pytest.fixture(scope="module")
def measured(plant):
    """MuJoCo limit cycle and Q-bar, and the nonlinear reference, at each checked T_set."""
    p = RP.wheel_params(plant)
    out = {}
    for t in TSETS:
        ref = rw_ref.numeric(p, t, linear=False)
        sim = RS.build_sim(plant, load_controller_spec(None, tset=t))
        out[t] = (ref, measure_stability(sim, ref.vplus_eq, settle_steps=8))
    return out


def test_parameters_read_back_from_mjcf(plant):
    p = RP.wheel_params(plant)
    assert p.M == pytest.approx(2.0, rel=1e-5)  # hub 2 kg + torso 1e-6 kg
    assert p.l == pytest.approx(1.0, rel=1e-12)
    assert p.I == pytest.approx(1.0)
    assert p.n_spokes == 8 and p.alpha == pytest.approx(math.pi / 4)
    assert p.slope == 0.0
    q = RP.wheel_params(RP.load({"leg_length": 1.2, "torso_inertia": 0.5, "slope": 0.02}))
    assert (q.l, q.I) == pytest.approx((1.2, 0.5))
    assert q.slope == pytest.approx(0.02, rel=1e-12)
    assert q.foot_radius == pytest.approx(p.foot_radius)


@pytest.mark.slow
@pytest.mark.parametrize("tset", TSETS)
def test_impact_ratio_within_0p2_percent_of_rbar(measured, tset):
    ref, ms = measured[tset]
    assert ms.status == "ok", ms.message
    assert len(ms.ratios) >= 5
    for ratio in ms.ratios:
        assert ratio == pytest.approx(ref.rbar, rel=2e-3)


@pytest.mark.slow
@pytest.mark.parametrize("tset", TSETS)
def test_limit_cycle_speed_within_0p1_percent(measured, tset):
    ref, ms = measured[tset]
    assert ms.vminus_eq == pytest.approx(ref.vminus_eq, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("tset", TSETS)
def test_finite_difference_qbar_within_0p003(measured, tset):
    ref, ms = measured[tset]
    assert ms.qbar_fd == pytest.approx(ref.qbar_fd, abs=3e-3)
    assert ms.qbar_34 is not None and math.isfinite(ms.qbar_34)


@pytest.mark.slow
def test_impacts_at_the_impact_posture_and_torso_locked(measured):
    _, ms = measured[0.7]
    alpha = math.pi / 4
    for rec in ms.steps:
        assert rec.stance_angle == pytest.approx(alpha / 2, abs=2e-4)
        assert rec.tracking_error < 1e-3
        assert abs(rec.slip) < 1e-4
        assert rec.penetration_max < 1e-3
    # energy at impact (posture fixed) follows the speed: K- = I'(th) v-^2 / 2 + const
    e = np.array([r.energy for r in ms.steps])
    v = np.array([r.vminus for r in ms.steps])
    assert np.ptp(e - 0.5 * 3.0 * v * v) < 1e-2 * e.mean()


def test_passive_walking_matches_closed_form():
    pas = RA.passive_check(steps=16)  # starts 2 % above the fixed point
    assert pas["status"] == "ok", pas["message"]
    assert pas["mujoco"] == pytest.approx(pas["closed_form"], rel=1e-2)
    assert pas["rbar_mujoco"] == pytest.approx(pas["rbar_closed"], rel=2e-3)


def test_stance_spoke_relabelled_from_contacts(plant):
    from ballwalk_sim.sim.events import active_contacts

    p = RP.wheel_params(plant)
    sim = RS.build_sim(plant, load_controller_spec(None, tset=0.7))
    sim.set_post_impact(rw_ref.numeric(p, 0.7, linear=False).vplus_eq, stance=2)
    res = sim.run(3)
    assert res.ok
    k = sim.controller.state.stance
    assert k == (2 - 3) % 8  # walking forward: spoke k -> k - 1 at every impact
    mujoco_contacts = active_contacts(sim.model, sim.data, sim.feet, sim.floor)
    assert int(sim.feet[k]) in mujoco_contacts
    assert sim.theta1(k) == pytest.approx(-p.alpha / 2, abs=0.05)  # just after the impact


def test_noise_runs_are_bit_reproducible():
    sc = Scenario(walker=W.NAME, steps=2, seed=3, noise_sigma=0.2, options={"tset": 0.7})
    a, b = W.run_scenario(sc), W.run_scenario(sc)
    assert a.status == b.status == "ok"
    assert a.steps == b.steps
    c = W.run_scenario(sc.with_(seed=4))
    assert c.steps != a.steps


def test_backward_push_is_a_fall_status_not_an_exception():
    from ballwalk_sim.sim.scenario import Push

    sc = Scenario(walker=W.NAME, steps=4, push=Push(1, -6.0), options={"tset": 0.7})
    res = W.run_scenario(sc)
    assert res.status != "ok"
    assert res.to_json()["status"] == res.status


def test_model_error_plant_keeps_nominal_controller():
    sc = Scenario(walker=W.NAME, steps=3, params={"hub_mass": 2.2}, options={"tset": 0.7})
    res = W.run_scenario(sc)
    assert res.status == "ok", res.message
    nominal = W.run_scenario(sc.with_(params={}))
    # a heavier hub walks at a different speed; the controller still tracks y_d
    assert res.steps[-1].vminus != pytest.approx(nominal.steps[-1].vminus, rel=1e-4)
    assert max(d["tracking_error"] for d in res.summary["details"]) < 1e-3


def test_friction_demand_beyond_the_cone_ends_in_slip():
    """T_set = 0.3 s needs |F_t/F_n| ~ 2.3 (> friction 1.5): MuJoCo reports 'slip'."""
    plant = RP.load()
    p = RP.wheel_params(plant)
    ref = rw_ref.numeric(p, 0.3, linear=False)
    fn, ratio = rw_ref.contact_demand(p, 0.3, ref.vplus_eq)
    assert fn > 0 and ratio > RP.PARAMETERS["friction"].read(plant.model)
    res = W.run_scenario(Scenario(walker=W.NAME, steps=2, options={"tset": 0.3}))
    assert res.status == "slip"
    # within the cone (T_set = 0.7 s) the demand is modest
    ref7 = rw_ref.numeric(p, 0.7, linear=False)
    assert rw_ref.contact_demand(p, 0.7, ref7.vplus_eq)[1] < 0.5


@pytest.mark.slow
def test_limit_cycle_error_is_first_order_in_the_timestep(measured):
    """The small v- bias is MuJoCo's O(h) integration error: doubling h doubles it."""
    ref2, ms2 = measured[0.7]  # bundled h = 2e-4 s
    plant = RP.load({"timestep": 4e-4, "contact_timeconst": 8e-4})
    p = RP.wheel_params(plant)
    ref4 = rw_ref.numeric(p, 0.7, linear=False)
    spec = load_controller_spec(None, {"period_steps": 3}, 0.7)
    ms4 = measure_stability(RS.build_sim(plant, spec), ref4.vplus_eq, settle_steps=6)
    assert ms4.status == "ok"
    e2 = ms2.vminus_eq / ref2.vminus_eq - 1
    e4 = ms4.vminus_eq / ref4.vminus_eq - 1
    assert e2 < 0 and e4 < 0
    assert 1.6 < e4 / e2 < 2.5
