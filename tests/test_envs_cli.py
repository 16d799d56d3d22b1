"""`ballwalk rollout WALKER --policy` and `ballwalk validate --policy`: a user's controller end
to end, and every kind of wrong --policy as a one-line error or a recorded status."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ballwalk_sim.cli import main

TOYS = str(Path(__file__).resolve().parent / "policy_toys.py")
EXAMPLE = str(Path(__file__).resolve().parents[1] / "scripts" / "my_controller_example.py")


def _rollout(capsys, policy: str, *extra: str) -> tuple[int, str, str]:
    rc = main(["rollout", "rimless-wheel", "--policy", policy, "--steps", "1", *extra])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        ("no_such_module_xyz:policy", "cannot import 'no_such_module_xyz'"),
        (f"{TOYS}:missing", "has no attribute 'missing'"),
        (f"{TOYS}:NOT_CALLABLE", "is not callable"),
        (f"{TOYS}:wrong_shape", "returned an action of shape (3,), need (1,)"),
        ("no-colon", "expects MODULE:CALLABLE"),
        ("missing/file.py:policy", "no file missing/file.py"),
    ],
)
def test_wrong_policy_is_a_one_line_error(capsys, policy, message):
    rc, out, err = _rollout(capsys, policy)
    assert rc == 2 and out == ""
    assert (err.count("\n") == 1 and err.startswith("ballwalk: error: --policy")) or (
        "policy returned" in err
    )
    assert message in err


@pytest.mark.parametrize(
    ("policy", "message"),
    [("nan_action", "non-finite action"), ("raises", "policy raised RuntimeError: controller bug")],
)
def test_nan_action_or_raising_policy_is_a_recorded_status(capsys, policy, message):
    rc, out, _ = _rollout(capsys, f"{TOYS}:{policy}", "--json")
    result = json.loads(out)
    assert rc == 0 and result["status"] == "error" and message in result["message"]
    assert result["steps_survived"] == 0


def test_zero_torque_policy_falls_with_the_fall_status(capsys):
    _, out, _ = _rollout(capsys, f"{TOYS}:zero", "--json")
    result = json.loads(out)
    assert result["status"] == "fall" and "rear spoke" in result["message"]


def test_example_controller_walks_through_rollout(capsys):
    """scripts/my_controller_example.py (a PD law on the torso) walks one step; the JSON has
    the step log with the native record's keys."""
    rc, out, _ = _rollout(capsys, f"{EXAMPLE}:policy", "--json")
    result = json.loads(out)
    assert rc == 0 and result["status"] == "ok" and result["steps_survived"] == 1
    step = result["steps"][0]
    assert {"t_impact", "vminus", "vplus", "ratio"} <= set(step)
    assert 0.6 < step["ratio"] < 0.8  # the impact ratio of this 8-spoke wheel (R-bar ~0.7)


@pytest.mark.slow
def test_validate_policy_rows_beside_the_papers_controller(tmp_path, capsys, monkeypatch):
    """`ballwalk validate --walker rimless-wheel --policy ...` (sweep cut to one push and one
    noise level of one step): the rows exist for the policy, the papers' controller and the
    paper; the papers' controller's impact ratio matches the paper's R-bar (eq. (5)) within
    0.5 %, as the native validation does; files are written."""
    from ballwalk_sim.envs import validate as pv

    monkeypatch.setattr(pv, "WALK_STEPS", 3)
    monkeypatch.setattr(pv, "SWEEP_STEPS", 1)
    monkeypatch.setattr(pv, "PUSH_SWEEP", {"rimless-wheel": (0.5,)})
    monkeypatch.setattr(pv, "NOISE_SWEEP", (0.5,))
    argv = ["validate", "--walker", "rimless-wheel", "--policy", f"{EXAMPLE}:policy"]
    rc = main([*argv, "--out", str(tmp_path), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert rc == 0 and report["policy_status"] == report["papers_controller_status"] == "ok"
    rows = {r["key"]: r for r in report["rows"]}
    assert rows["steps_survived"]["policy"] == rows["steps_survived"]["papers_controller"] == 3
    ratio = rows["ratio_mean"]
    assert ratio["papers_controller"] == pytest.approx(ratio["paper_prediction"], rel=5e-3)
    # the central-difference Q-bar of the papers' controller through the environment agrees
    # with the nonlinear reference of the same geometry (MuJoCo's own agrees to ~4e-4)
    from ballwalk_sim.params.rimless_wheel import load, wheel_params
    from ballwalk_sim.theory.rimless_wheel_reference import numeric

    reference = numeric(wheel_params(load()), 0.7, linear=False, v_guess=1.0).qbar_fd
    assert rows["qbar_fd"]["papers_controller"] == pytest.approx(reference, abs=2e-3)
    # the speed direction's Floquet multiplier (v- -> v-, two-step walks) agrees with
    # R-bar Q-bar of the independent one-stance difference (measured 0.084 against 0.078,
    # `ballwalk floquet rimless-wheel` 0.079): within 0.01
    lam = ratio["papers_controller"] * rows["qbar_fd"]["papers_controller"]
    assert rows["floquet"]["papers_controller"] == pytest.approx(lam, abs=1e-2)
    assert (tmp_path / "policy_validation.json").is_file()
    assert "| quantity |" in (tmp_path / "policy_validation.md").read_text()


@pytest.mark.parametrize(
    "extra", [["--noise", "nan"], ["--steps", "0"], ["--push", "1:inf"], ["--passive"]]
)
def test_bad_rollout_numbers_with_a_policy_are_one_line_errors(capsys, extra):
    """--policy runs are checked like the walker's own rollout, before anything runs."""
    rc = main(["rollout", "rimless-wheel", "--policy", f"{TOYS}:zero", *extra])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and err.startswith("ballwalk: error:")


# --- the ball walker through --policy ------------------------------------------------------------


def test_ball_walker_rollout_with_its_own_policy_equals_the_native_rollout(capsys):
    """`ballwalk rollout ball-walker --policy ballwalk_sim.policies:BallWalkerLQR` walks the
    same steps as the native `ballwalk rollout ball-walker` (JSON step records equal, the
    reset's own keys aside), and reports the mean rolling speed near the plan's 0.2 rad/s."""
    from ballwalk_sim.envs.ball_walker import CONTROLLER_KEYS

    argv = ["rollout", "ball-walker", "--steps", "1", "--seed", "2", "--json"]
    assert main([*argv, "--policy", "ballwalk_sim.policies:BallWalkerLQR"]) == 0
    mine = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    native = json.loads(capsys.readouterr().out)
    assert mine["status"] == native["status"] == "ok" and mine["steps_survived"] == 1
    assert mine["mean_speed"] == native["mean_speed"]
    assert abs(mine["mean_speed"] - 0.2) < 0.01
    expected = {k: v for k, v in native["steps"][0].items() if k not in CONTROLLER_KEYS}
    assert mine["steps"][0] == expected


@pytest.mark.parametrize(
    ("policy", "message"),
    [(f"{TOYS}:zero", "returned an action of shape (1,), need (15,)")],
)
def test_ball_walker_wrong_policy_is_a_one_line_error(capsys, policy, message):
    rc = main(["rollout", "ball-walker", "--policy", policy, "--steps", "1"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and message in err


def test_ball_walker_nan_touchdown_is_a_recorded_status(capsys):
    """A policy whose touchdown is NaN at the impact step ends the run with 'error' there."""
    rc = main(["rollout", "ball-walker", "--policy", f"{TOYS}:ball_walker_nan_touchdown",
               "--steps", "2", "--json"])  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert rc == 0 and result["status"] == "error"
    assert "non-finite touchdown" in result["message"] and result["steps_survived"] == 0


@pytest.mark.slow
def test_validate_ball_walker_policy_rows(tmp_path, capsys, monkeypatch):
    """`ballwalk validate --walker ball-walker --policy ...` (walk cut to 2 steps, one push and
    one noise level of one step, the Floquet search replaced by its 'no gait nearby' answer:
    the multipliers themselves are checked by tests/test_envs_floquet.py): the testbed's own
    policy gives the papers' controller's rows exactly, its mean rolling speed is the linear
    model's within 2 %, and the Floquet rows are empty, not invented."""
    from ballwalk_sim.envs import validate as pv

    monkeypatch.setattr(pv, "WALK_STEPS", 2)
    monkeypatch.setattr(pv, "SWEEP_STEPS", 1)
    monkeypatch.setattr(pv, "PUSH_SWEEP", {"ball-walker": (1.0,)})
    monkeypatch.setattr(pv, "NOISE_SWEEP", (0.5,))
    monkeypatch.setattr(pv, "policy_floquet", lambda factory, seed: None)
    argv = ["validate", "--walker", "ball-walker", "--policy"]
    rc = main([*argv, "ballwalk_sim.policies:BallWalkerLQR", "--out", str(tmp_path), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert rc == 0 and report["policy_status"] == report["papers_controller_status"] == "ok"
    rows = {r["key"]: r for r in report["rows"]}
    for row in rows.values():
        assert row["policy"] == row["papers_controller"], row["key"]
    assert rows["steps_survived"]["policy"] == 2 and rows["push_survived"]["policy"] == 1.0
    speed = rows["mean_speed"]
    assert speed["policy"] == pytest.approx(speed["paper_prediction"], rel=2e-2)
    assert rows["floquet_radius"]["policy"] is None
    assert rows["floquet_radius"]["paper_prediction"] == pytest.approx(0.8, abs=1e-4)
    assert (tmp_path / "policy_validation.md").is_file()
